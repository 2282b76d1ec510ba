"""POST /v1/captures and POST /v1/displays."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Query, Request
from fastapi.responses import Response

from service.app.capture import capture
from service.app.codecs import MEDIA_TYPES, encode
from service.app.display import display

from ..schemas import CaptureRequest, CaptureResponse, DisplayRequest, DisplayResponse, ErrorResponse

router = APIRouter(prefix="/v1")

Format = Literal["json", "exr", "png"]

_ERRORS = {
    413: {"model": ErrorResponse, "description": "request too large for the configured limits"},
    422: {"model": ErrorResponse, "description": "invalid request; `field` names what is wrong"},
    500: {"model": ErrorResponse, "description": "internal error (logged; no traceback)"},
}


def _respond(result, fmt: str, name: str) -> Response:
    headers = {"X-Sensorium-Timing-s": f"{result.timing_s:.6f}"}
    if fmt != "json":
        headers["Content-Disposition"] = f'inline; filename="{name}.{fmt}"'
    return Response(content=encode(result, fmt), media_type=MEDIA_TYPES[fmt], headers=headers)


def _media(model):
    return {
        200: {
            "model": model,
            "content": {"image/x-exr": {}, "image/png": {}},
            "description": "the result: JSON (default), float32 OpenEXR or 8-bit PNG preview",
        },
        **_ERRORS,
    }


@router.post("/captures", responses=_media(CaptureResponse), summary="Simulate a capture")
def create_capture(
    body: CaptureRequest, request: Request, format: Format = Query("json", description="json, exr or png")
) -> Response:
    """Image a scene with a sensor: the Monte Carlo imager integral per photosite, its standard error,
    and the sensor chain to the requested quantity."""
    with request.app.state.slots:
        result = capture(body, request.app.state.limits, output_format=format)
    return _respond(result, format, "capture")


@router.post("/displays", responses=_media(DisplayResponse), summary="Simulate a displayed image")
def create_display(
    body: DisplayRequest, request: Request, format: Format = Query("json", description="json, exr or png")
) -> Response:
    """Reconstruct a digital image as a display's continuous emitted light, sampled on an oversampled grid."""
    with request.app.state.slots:
        result = display(body, request.app.state.limits, output_format=format)
    return _respond(result, format, "display")
