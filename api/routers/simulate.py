"""POST /v1/captures and POST /v1/displays: simulated images as JSON, float32 OpenEXR or an 8-bit PNG."""

from __future__ import annotations

import tempfile
from typing import Any, Literal

from fastapi import APIRouter, Query, Request
from fastapi.responses import Response

from service.app.capture import capture
from service.app.codecs import encode
from service.app.display import display
from service.app.pictures import View, picture_png
from service.app.results import Result

from ..responses import ERRORS, documented, file_response, inline, media_response, timing
from ..schemas import CaptureRequest, CaptureResponse, DisplayRequest, DisplayResponse

__all__ = ["router"]

router = APIRouter(prefix="/v1")

Format = Literal["json", "exr", "png"]
ExrCompression = Literal["zip", "zips", "piz", "zstd", "rle", "none"]


def _compression() -> Any:
    return Query(
        "zip",
        description="exr only: the lossless compression — zip (default; every OpenEXR reader), zips, piz, rle, none "
        "(the fastest to write; Monte Carlo float32 noise barely compresses), zstd (the smallest and fast; needs "
        "OpenEXR ≥ 3.4 to read)",
    )


_IMAGE = ("image/x-exr", "image/png")
_DESCRIPTION = "the result: JSON (default), float32 OpenEXR or 8-bit PNG preview"
#: OpenEXR results of this many pixels or more go through a temporary file
EXR_FILE_MIN_PIXELS = 2**22


def _respond(
    result: Result, fmt: str, name: str, view: str = "preview", axes: bool = False, compression: str = "zip"
) -> Response:
    headers = timing(result.timing_s)
    if fmt != "json":
        headers.update(inline(f"{name}.{fmt}"))
    if fmt == "exr" and result.mean.size >= EXR_FILE_MIN_PIXELS:
        # written strip by strip to a temporary file and streamed from it: the file never sits in memory
        f = tempfile.TemporaryFile()
        try:
            size = result.write_exr(f, compression)
        except BaseException:
            f.close()
            raise
        return file_response(f, size, fmt, headers)
    body = picture_png(result, view, axes) if fmt == "png" else encode(result, fmt, compression)
    return media_response(body, fmt, headers)


@router.post(
    "/captures", responses=documented(CaptureResponse, _DESCRIPTION, _IMAGE, ERRORS), summary="Simulate a capture"
)
def create_capture(
    body: CaptureRequest,
    request: Request,
    format: Format = Query("json", description="json, exr or png"),
    view: View = Query(
        "preview",
        description="png only: preview (the 8-bit image), figure (true colour or false colour with a colour bar, "
        "scale bar in µm; the retina with an L/M/S legend) or std_error (the standard-error map)",
    ),
    axes: bool = Query(False, description="png figures: axes in µm on the sensor instead of a scale bar"),
    exr_compression: ExrCompression = _compression(),
) -> Response:
    """Image a scene with a sensor: the Monte Carlo imager integral per photosite, its standard error,
    and the sensor chain to the requested quantity."""
    with request.app.state.slots:
        result = capture(body, request.app.state.limits, output_format=format)
        if format == "png" and view != "preview":
            return _respond(result, format, "capture", view, axes)
    return _respond(result, format, "capture", compression=exr_compression)


@router.post(
    "/displays",
    responses=documented(DisplayResponse, _DESCRIPTION, _IMAGE, ERRORS),
    summary="Simulate a displayed image",
)
def create_display(
    body: DisplayRequest,
    request: Request,
    format: Format = Query("json", description="json, exr or png"),
    exr_compression: ExrCompression = _compression(),
) -> Response:
    """Reconstruct a digital image as a display's continuous emitted light, sampled on an oversampled grid."""
    with request.app.state.slots:
        result = display(body, request.app.state.limits, output_format=format)
    return _respond(result, format, "display", compression=exr_compression)
