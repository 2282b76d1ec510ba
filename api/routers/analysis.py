"""POST /v1/analysis/aliasing: prealiasing and postaliasing of sampling + reconstruction of a zone plate."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Query, Request
from fastapi.responses import Response

from service.app import sampling

from ..responses import ERRORS, documented, json_response, media_response
from ..schemas_sampling import AliasingRequest, AliasingResponse

__all__ = ["router"]

router = APIRouter(prefix="/v1")


@router.post(
    "/analysis/aliasing",
    responses=documented(
        AliasingResponse, "energies and images (JSON), or a figure of the images (format=png)", ("image/png",), ERRORS
    ),
    summary="Aliasing analysis",
)
def aliasing(
    body: AliasingRequest,
    request: Request,
    format: Literal["json", "png"] = Query("json", description="json or png (a figure)"),
) -> Response:
    """Sample the zone plate on ``sample_grid``, reconstruct on ``output_grid`` with ``filter``, and split the
    error against the ideally band-limited zone plate into prealiasing, postaliasing and passband parts."""
    with request.app.state.slots:
        result = sampling.aliasing(body, request.app.state.limits, output_format=format)
        if format == "png":
            return media_response(result.to_png(), "png")
    return json_response(result.to_json())
