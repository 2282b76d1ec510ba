"""POST /v1/sampling/patterns: a sample pattern over the unit square and its spectrum."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Query, Request
from fastapi.responses import JSONResponse, Response

from service.app import plots
from service.engine import analysis
from service.engine.errors import LimitError

from ..schemas_sampling import PatternRequest, PatternResponse
from .simulate import _ERRORS

router = APIRouter(prefix="/v1")


@router.post(
    "/sampling/patterns", response_model=PatternResponse, responses=_ERRORS, summary="Sample pattern and spectrum"
)
def pattern(
    body: PatternRequest,
    request: Request,
    format: Literal["json", "png"] = Query("json", description="json or png (a plot)"),
) -> Response:
    """Points of one pattern of a sampler over the unit square, with its radially averaged periodogram."""
    limits = request.app.state.limits
    with request.app.state.slots:
        pat = analysis.sampling_pattern(
            body.sampler,
            body.seed,
            count=body.count,
            grid=body.grid,
            method=body.method,
            radius=body.radius,
            limits=limits,
        )
        spec = analysis.power_spectrum(pat.points, body.f_max, limits=limits)
        if format == "png":
            return Response(plots.pattern_figure_png(pat, spec), media_type="image/png")
    n = len(pat.points)
    if body.include_points and 2 * n > limits.max_json_values:
        raise LimitError(
            "count",
            f"{2 * n} coordinates exceed the JSON limit of {limits.max_json_values}; "
            "set include_points false or use format=png",
        )
    return JSONResponse(
        {
            "sampler": pat.sampler,
            "count": n,
            "seed": pat.seed,
            "grid": list(pat.grid) if pat.grid else None,
            "radius": pat.radius,
            "method": pat.method,
            "points": pat.points.tolist() if body.include_points else None,
            "spectrum": {
                "frequencies": spec.frequencies.tolist(),
                "frequencies_nyquist": spec.frequencies_nyquist.tolist(),
                "radial_mean": spec.radial_mean.tolist(),
                "ring_counts": spec.ring_counts.tolist(),
                "f_max": spec.f_max,
            },
            "notes": pat.notes,
        }
    )
