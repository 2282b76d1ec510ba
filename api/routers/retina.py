"""POST /v1/retina/mosaics: a cone mosaic, its cone table and its power spectrum (no scene)."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Query, Request
from fastapi.responses import Response

from service.app.retina import mosaic as make_mosaic

from ..responses import ERRORS, documented, json_response, media_response
from ..schemas import MosaicRequest, MosaicResponse

__all__ = ["router"]

router = APIRouter(prefix="/v1")


@router.post(
    "/retina/mosaics",
    responses=documented(
        MosaicResponse,
        "the cone table and spectrum (JSON), or the mosaic beside its spectrum (format=png)",
        ("image/png",),
        ERRORS,
    ),
    summary="Generate a cone mosaic and its power spectrum",
)
def mosaic(
    body: MosaicRequest,
    request: Request,
    format: Literal["json", "png"] = Query("json", description="json, or png (mosaic and spectrum)"),
) -> Response:
    """The mosaic of a retina sensor definition: cone positions (metres on the retina), types, apertures, and
    the periodogram of the positions (a ring without lattice spikes where the mosaic is disordered)."""
    with request.app.state.slots:
        result = make_mosaic(body, request.app.state.limits, output_format=format)
        if format == "png":
            return media_response(result.to_png(), "png")
    return json_response(result.to_json())
