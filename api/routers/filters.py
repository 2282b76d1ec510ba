"""GET /v1/filters and GET /v1/filters/{name}: the reconstruction filters."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import JSONResponse, Response

from service.app import plots
from service.engine import analysis
from service.engine.errors import InputError

from ..schemas_sampling import FilterDescription, FilterList
from .simulate import _ERRORS

router = APIRouter(prefix="/v1")

_CONTROL = {"points": int, "frequencies": int, "f_max": float}


@router.get("/filters", response_model=FilterList, summary="All reconstruction filters")
def list_filters() -> FilterList:
    """Every filter name with its default parameters (lengths in samples) and the accepted parameter ranges."""
    return FilterList(
        filters=analysis.filter_defaults(), parameter_ranges={k: list(v) for k, v in analysis.PARAM_RANGES.items()}
    )


@router.get("/filters/{name}", response_model=FilterDescription, responses=_ERRORS, summary="One filter")
def get_filter(name: str, request: Request) -> Response:
    """The filter ``name`` with its parameters as query parameters (e.g. ``?B=0.3&C=0.35``; lengths in
    samples), plus ``points`` (positions, default 201), ``frequencies`` (default 101), ``f_max``
    (cycles per sample, default 2) and ``format`` (json or png).  Returns h(x), ∫h, H(f), warnings."""
    params: dict = {}
    control: dict = {}
    fmt = "json"
    for key, raw in request.query_params.multi_items():
        if key == "format":
            if raw not in ("json", "png"):
                raise InputError("format", "format must be json or png")
            fmt = raw
            continue
        conv = _CONTROL.get(key, float)
        try:
            value = conv(raw)
        except ValueError:
            raise InputError(key, f"{key} must be a {'an integer' if conv is int else 'number'}, got {raw!r}") from None
        (control if key in _CONTROL else params)[key] = value
    desc = analysis.describe_filter(name, params, **control)
    if fmt == "png":
        return Response(plots.filter_figure_png(desc), media_type="image/png")
    body = {k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in desc.items()}
    return JSONResponse(body)
