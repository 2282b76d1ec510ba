"""POST /v1/retina/mosaics: a cone mosaic, its cone table and its power spectrum (no scene)."""

from __future__ import annotations

from typing import Literal

from fastapi import APIRouter, Query, Request
from fastapi.responses import JSONResponse, Response
from pydantic import Field

from sensor_models.spec_retina import RetinaSensor
from service.engine.errors import InputError, LimitError

from .simulate import _ERRORS

router = APIRouter(prefix="/v1")


class MosaicRequest(RetinaSensor):
    kind: Literal["retina"] = "retina"
    f_max: int | None = Field(
        None, ge=1, le=4096, description="highest periodogram frequency, cycles per mosaic extent"
    )


@router.post("/retina/mosaics", responses=_ERRORS, summary="Generate a cone mosaic and its power spectrum")
def mosaic(
    body: MosaicRequest,
    request: Request,
    format: Literal["json", "png"] = Query("json", description="json, or png (mosaic and spectrum)"),
) -> Response:
    """The mosaic of a retina sensor definition: cone positions (metres on the retina), types, apertures, and
    the periodogram of the positions (a ring without lattice spikes where the mosaic is disordered)."""
    from sensor_models.retina import expected_cone_count, generate_mosaic, mosaic_power_spectrum
    from sensor_models.retina_output import TYPE_NAMES
    from service.app.plots import mosaic_figure_png

    limits = request.app.state.limits
    expected = expected_cone_count(body.center_ecc_deg, body.field_deg)
    if expected > limits.max_cones:
        raise LimitError("field_deg", f"about {expected:.0f} cones exceed the limit of {limits.max_cones}")
    with request.app.state.slots:
        m = generate_mosaic(
            body.center_ecc_deg,
            body.field_deg,
            seed=body.seed,
            jitter_fovea=body.jitter_fovea,
            jitter_periphery=body.jitter_periphery,
            lm_ratio=body.lm_ratio,
            s_fraction=body.s_fraction,
            s_free_diameter_deg=body.s_free_diameter_deg,
            aperture_ratio=body.aperture_ratio,
        )
        if m.count == 0:
            raise InputError("field_deg", "the field holds no cones; make it larger")
        f_max = body.f_max or min(512, int(2 * m.count**0.5) + 1)
        spec, span = mosaic_power_spectrum(m, f_max, limits=limits)
        if format == "png":
            return Response(mosaic_figure_png(m, spec, span), media_type="image/png")
    if 4 * m.count > limits.max_json_values:
        raise LimitError("field_deg", f"{m.count} cones are too many for JSON; use format=png")
    return JSONResponse(
        {
            "count": m.count,
            "L": int((m.types == 0).sum()),
            "M": int((m.types == 1).sum()),
            "S": int((m.types == 2).sum()),
            "cones": {
                "x_m": m.x_m.tolist(),
                "y_m": m.y_m.tolist(),
                "type": [TYPE_NAMES[t] for t in m.types],
                "aperture_diameter_m": m.aperture_diameter_m.tolist(),
            },
            "spectrum": {
                "frequencies_cycles_per_mm": (spec.frequencies / span).tolist(),
                "radial_mean": spec.radial_mean.tolist(),
                "f_max": spec.f_max,
                "extent_mm": span,
            },
        }
    )
