"""POST /v1/analysis/aliasing: prealiasing and postaliasing of sampling + reconstruction of a zone plate."""

from __future__ import annotations

import math
from typing import Literal

from fastapi import APIRouter, Query, Request
from fastapi.responses import JSONResponse, Response

from service.app import plots
from service.engine import analysis
from service.engine.errors import LimitError

from ..schemas_sampling import AliasingRequest, AliasingResponse
from .simulate import _ERRORS

router = APIRouter(prefix="/v1")


@router.post("/analysis/aliasing", response_model=AliasingResponse, responses=_ERRORS, summary="Aliasing analysis")
def aliasing(
    body: AliasingRequest,
    request: Request,
    format: Literal["json", "png"] = Query("json", description="json or png (a figure)"),
) -> Response:
    """Sample the zone plate on ``sample_grid``, reconstruct on ``output_grid`` with ``filter``, and split the
    error against the ideally band-limited zone plate into prealiasing, postaliasing and passband parts."""
    limits = request.app.state.limits
    zp = body.zone_plate
    k = None if zp.k is None else zp.k * zp.pitch_m**2  # rad/m² → rad/sample²
    mx, my = body.output_grid
    if body.images and format == "json" and mx * my > limits.max_json_values:
        raise LimitError(
            "output_grid",
            f"{mx}×{my} values per image exceed the JSON limit of {limits.max_json_values}; "
            "set images false or use format=png",
        )
    with request.app.state.slots:
        res = analysis.zone_plate_aliasing(
            body.sample_grid,
            body.output_grid,
            k=k,
            relative_frequency=zp.relative_frequency,
            filter_name=body.filter.name,
            filter_params=body.filter.params,
            amplitude=zp.amplitude,
            limits=limits,
        )
        if format == "png":
            return Response(plots.aliasing_figure_png(res), media_type="image/png")
    filt = {k2: (v if not isinstance(v, float) or math.isfinite(v) else None) for k2, v in res.filter.items()}
    return JSONResponse(
        {
            "energies": res.energies,
            "sample_grid": list(res.sample_grid),
            "output_grid": list(res.output_grid),
            "filter": filt,
            "notes": res.notes,
            "images": {name: img.tolist() for name, img in res.images.items()} if body.images else None,
        }
    )
