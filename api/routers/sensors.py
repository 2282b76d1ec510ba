"""GET /v1/sensors, GET /v1/sensors/{name} and POST /v1/sensors/characterize (EMVA 1288)."""

from __future__ import annotations

import json
import time
from typing import Literal

from fastapi import APIRouter, HTTPException, Query, Request
from fastapi.responses import Response

from sensor_models.presets import PRESETS
from service.app import plots
from service.app.characterize import characterize as run_characterization

from ..schemas import ErrorResponse
from ..schemas_sensors import CharacterizationRequest, CharacterizationResponse, SensorList, SensorPreset

router = APIRouter(prefix="/v1")

_ERRORS = {
    404: {"model": ErrorResponse, "description": "no such preset"},
    413: {"model": ErrorResponse, "description": "characterization too large for the configured limits"},
    422: {"model": ErrorResponse, "description": "invalid request; `field` names what is wrong"},
    500: {"model": ErrorResponse, "description": "internal error (logged; no traceback)"},
}


def preset_entry(name: str) -> dict:
    """A preset as listed: name, category, description, sources, assumptions, every parameter, derived."""
    from sensor_models.ccd import from_spec
    from sensor_models.spec import CCDSensor

    p = PRESETS[name]
    spec = CCDSensor.model_validate({"preset": name})
    ccd = from_spec(spec)
    adc = (ccd.max_dn - ccd.offset_dn) / ccd.conversion_gain_dn_per_e
    derived = {
        "effective_fill_factor": ccd.effective_fill_factor,
        "effective_projected_solid_angle_sr": ccd.projected_solid_angle_sr,
        "effective_f_number": ccd.f_number,
        "dark_current_at_temperature_e_per_s": ccd.dark_current_at_temperature_e_per_s,
        "saturation_e": ccd.saturation_e,
        "saturation_limited_by": "adc" if adc < ccd.full_well_e else "full_well",
        "class_names": ccd.class_names,
    }
    return {
        "name": p.name,
        "category": p.category,
        "description": p.description,
        "sources": list(p.sources),
        "assumptions": list(p.assumptions),
        **spec.model_dump(mode="json"),
        "derived": derived,
    }


def _json(obj, started: float) -> Response:
    body = json.dumps(obj, ensure_ascii=False, allow_nan=False, separators=(",", ":")).encode("utf-8")
    return Response(
        content=body,
        media_type="application/json",
        headers={"X-Sensorium-Timing-s": f"{time.perf_counter() - started:.6f}"},
    )


@router.get("/sensors", response_model=SensorList, responses=_ERRORS, summary="List the sensor presets")
def list_sensors() -> Response:
    """Every preset with its name, sources and every parameter (system gain as `conversion_gain_dn_per_e`).
    Use one in a capture as `sensor: {"preset": NAME, ...overrides}`."""
    t0 = time.perf_counter()
    return _json({"sensors": [preset_entry(n) for n in PRESETS]}, t0)


@router.get("/sensors/{name}", response_model=SensorPreset, responses=_ERRORS, summary="One sensor preset")
def get_sensor(name: str) -> Response:
    t0 = time.perf_counter()
    if name not in PRESETS:
        raise HTTPException(status_code=404, detail=f"no sensor preset {name!r}; known: {', '.join(PRESETS)}")
    return _json(preset_entry(name), t0)


@router.post(
    "/sensors/characterize",
    responses={
        200: {
            "model": CharacterizationResponse,
            "content": {"image/png": {}},
            "description": "EMVA 1288 figures and photon-transfer data (JSON), or the "
            "photon-transfer and SNR curves (format=png)",
        },
        **_ERRORS,
    },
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
        result = run_characterization(body, request.app.state.limits)
    if format == "png":
        return Response(
            content=plots.characterization_figure_png(result),
            media_type="image/png",
            headers={
                "Content-Disposition": 'inline; filename="characterization.png"',
                "X-Sensorium-Timing-s": f"{time.perf_counter() - t0:.6f}",
            },
        )
    return _json(result, t0)
