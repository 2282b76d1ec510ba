"""GET /v1/filters and GET /v1/filters/{name}: the reconstruction filters."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import Response

from service.app import InputError, sampling

from ..responses import ERRORS, documented, json_response, media_response
from ..schemas_sampling import FilterDescription, FilterList

__all__ = ["router"]

router = APIRouter(prefix="/v1")

#: query parameters that shape the grid rather than the filter, with their types
_CONTROL = {"points": int, "frequencies": int, "f_max": float}


@router.get("/filters", responses=documented(FilterList), summary="All reconstruction filters")
def list_filters() -> Response:
    """Every filter name with its default parameters (lengths in samples) and the accepted parameter ranges."""
    return json_response(sampling.filter_list().to_json())


@router.get(
    "/filters/{name}",
    responses=documented(
        FilterDescription, "the filter's h(x) and H(f) (JSON), or a plot of both (format=png)", ("image/png",), ERRORS
    ),
    summary="One filter",
)
def get_filter(name: str, request: Request) -> Response:
    """The filter ``name`` with its parameters as query parameters (e.g. ``?B=0.3&C=0.35``; lengths in
    samples), plus ``points`` (positions, default 201), ``frequencies`` (default 101), ``f_max``
    (cycles per sample, default 2) and ``format`` (json or png).  Returns h(x), ∫h, H(f), warnings."""
    params: dict[str, float] = {}
    control: dict[str, float] = {}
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
    result = sampling.filter_description(name, params, **control)
    if fmt == "png":
        return media_response(result.to_png(), "png")
    return json_response(result.to_json())
