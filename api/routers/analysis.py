"""POST /v1/analysis/aliasing: prealiasing and postaliasing of sampling + reconstruction of a zone plate;
POST /v1/analysis/sfr, /snr and /color_checker: image-quality metrics (e-SFR, SNR and photon transfer, ΔE2000)."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Query, Request
from fastapi.responses import Response

from service.app import metrics, sampling

from ..responses import ERRORS, documented, json_response, media_response
from ..schemas_metrics import ColorCheckerResponse, SFRResponse, SNRResponse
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


@router.post(
    "/analysis/sfr",
    responses=documented(
        SFRResponse,
        "ESF, LSF, MTF, MTF50 and MTF at Nyquist (JSON), or their figure (format=png)",
        ("image/png",),
        ERRORS,
    ),
    summary="Slanted-edge e-SFR (ISO 12233)",
)
def edge_sfr(
    body: metrics.SFRRequest,
    request: Request,
    format: Literal["json", "png"] = Query("json", description="json or png (ESF, LSF and MTF figure)"),
) -> Response:
    """The ISO 12233 slanted-edge spatial frequency response of a capture (run here) or of an image (a capture's
    mean): frequencies in cycles per pixel (and cycles/mm given the pitch); for a capture the closed-form MTF of
    its box photosites is returned beside it."""
    with request.app.state.slots:
        result = metrics.sfr(body, request.app.state.limits)
        if format == "png":
            return media_response(result.to_png(), "png")
    return json_response(result.to_json())


@router.post(
    "/analysis/snr",
    responses=documented(
        SNRResponse,
        "SNR per patch and exposure and the photon-transfer fit (JSON), or their figure",
        ("image/png",),
        ERRORS,
    ),
    summary="SNR per uniform patch and photon transfer",
)
def patch_snr(
    body: metrics.SNRRequest,
    request: Request,
    format: Literal["json", "png"] = Query("json", description="json or png (photon transfer and SNR figure)"),
) -> Response:
    """Mean and temporal noise of uniform patches over repeated captures with different seeds (the sensor's
    temporal noise drawn on the capture's expected photoelectrons), SNR, the EMVA 1288 model SNR and the
    photon-transfer gain K."""
    with request.app.state.slots:
        result = metrics.snr(body, request.app.state.limits)
        if format == "png":
            return media_response(result.to_png(), "png")
    return json_response(result.to_json())


@router.post(
    "/analysis/color_checker",
    responses=documented(
        ColorCheckerResponse,
        "ΔE2000 per ColorChecker patch (JSON), or the rendered chart beside the truth",
        ("image/png",),
        ERRORS,
    ),
    summary="ColorChecker ΔE2000 through the camera pipeline",
)
def color_checker(
    body: metrics.ColorCheckerRequest,
    request: Request,
    format: Literal["json", "png"] = Query("json", description="json or png (rendered chart and ΔE figure)"),
) -> Response:
    """The 24 ColorChecker patches under the pipeline's illuminant, captured by the sensor, rendered by the
    pipeline and compared (CIEDE2000) with their true colours."""
    with request.app.state.slots:
        result = metrics.color_checker(body, request.app.state.limits)
        if format == "png":
            return media_response(result.to_png(), "png")
    return json_response(result.to_json())
