"""GET /v1/sensors, GET /v1/sensors/{name} and POST /v1/sensors/characterize (EMVA 1288)."""

from __future__ import annotations

import time
from typing import Literal

from fastapi import APIRouter, HTTPException, Query, Request
from fastapi.responses import Response

from service.app import sensors
from service.app.characterize import characterization

from ..responses import documented, error_responses, inline, json_response, media_response, since, timing
from ..schemas_sensors import CharacterizationRequest, CharacterizationResponse, SensorList, SensorPreset

__all__ = ["router"]

router = APIRouter(prefix="/v1")

_ERRORS = error_responses(not_found="no such preset", too_large="characterization too large for the configured limits")


@router.get("/sensors", responses=documented(SensorList, errors=_ERRORS), summary="List the sensor presets")
def list_sensors() -> Response:
    """Every preset with its name, sources and every parameter (system gain as `conversion_gain_dn_per_e`).
    Use one in a capture as `sensor: {"preset": NAME, ...overrides}`."""
    t0 = time.perf_counter()
    return json_response(sensors.sensor_list().to_json(), timing(since(t0)))


@router.get("/sensors/{name}", responses=documented(SensorPreset, errors=_ERRORS), summary="One sensor preset")
def get_sensor(name: str) -> Response:
    t0 = time.perf_counter()
    try:
        preset = sensors.sensor_preset(name)
    except sensors.UnknownPresetError as exc:
        raise HTTPException(status_code=404, detail=str(exc)) from None
    return json_response(preset.to_json(), timing(since(t0)))


@router.post(
    "/sensors/characterize",
    responses=documented(
        CharacterizationResponse,
        "EMVA 1288 figures and photon-transfer data (JSON), or the photon-transfer and SNR curves (format=png)",
        ("image/png",),
        _ERRORS,
    ),
    summary="EMVA 1288 characterization of a simulated sensor",
)
def characterize(
    body: CharacterizationRequest,
    request: Request,
    format: Literal["json", "png"] = Query("json", description="json or png"),
) -> Response:
    """Simulate the EMVA 1288 (R4.0, linear) measurement series on the sensor — pairs of flat fields of
    monochromatic light from dark to saturation, dark frames at several exposure times, stacks for DSNU and
    PRNU — and return the standard figures, what the sensor was built with, and the photon-transfer data."""
    t0 = time.perf_counter()
    with request.app.state.slots:
        result = characterization(body, request.app.state.limits)
    if format == "png":
        png = result.to_png()
        return media_response(png, "png", {**inline("characterization.png"), **timing(since(t0))})
    return json_response(result.to_json(), timing(since(t0)))
