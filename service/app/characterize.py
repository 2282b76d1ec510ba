"""EMVA 1288 characterization requests: validate, bound the cost, measure every channel of a simulated
sensor (:mod:`sensor_models.characterization`) and report the figures beside those it was built with.

References
----------
European Machine Vision Association (2021). *EMVA Standard 1288: Standard for Characterization of Image
Sensors and Cameras*, Release 4.0 Linear. https://www.emva.org/standards-technology/emva-1288/
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from sensor_models.ccd import from_spec
from sensor_models.characterization import (
    EMVA_RELEASE,
    _default_wavelength,
    default_roi,
    frames_per_channel,
    measure_channel,
)
from sensor_models.spec import CharacterizationRequest
from service.app.results import CharacterizationResult
from service.app.settings import get_settings
from service.app.validation import validated
from service.engine.errors import InputError, LimitError
from service.engine.limits import Limits

__all__ = ["characterization", "characterization_cost", "characterize"]


def characterize(request, limits: Limits | None = None) -> dict:
    """Run the EMVA 1288 characterization of :class:`sensor_models.spec.CharacterizationRequest` (or a dict).

    Returns a JSON-ready dict (NaN as None): the conditions, and per channel the figures, the figures the
    sensor was built with, their relative errors, the photon-transfer data and the dark series.  The
    cost, ROI pixels × frames × channels, is checked against ``limits.max_samples`` (service.engine.limits.Limits,
    default from the environment) before anything is simulated (LimitError, 413).
    """
    request = validated(CharacterizationRequest, request)
    full = from_spec(request.sensor)
    ccd, channels, _cost = _checked(request, full, limits or get_settings())
    names = ccd.class_names
    curves = ccd.quantum_efficiency_curves()
    out = []
    for name in channels:
        c = names.index(name)
        if np.count_nonzero(ccd.class_map() == c) < 2:
            raise InputError("roi_rows", f"the ROI holds fewer than two {name} pixels")
        wl = request.wavelength_nm if request.wavelength_nm is not None else _default_wavelength(curves[c])
        rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([request.seed, 0x1288, c])))
        out.append(measure_channel(ccd, c, wl, request, rng))
    result = {
        "standard": EMVA_RELEASE,
        "sensor": request.sensor.model_dump(mode="json"),
        "conditions": {
            "roi": [ccd.rows, ccd.columns],
            "exposure_s": request.exposure_s,
            "illumination_f_number": request.illumination_f_number,
            "pixel_area_m2": full.pitch_m**2,
            "effective_fill_factor": full.effective_fill_factor,
            "acceptance_half_angle_deg": full.acceptance_half_angle_deg,
            "effective_projected_solid_angle_sr": full.projected_solid_angle_sr,
            "steps": request.steps,
            "refine_steps": request.refine_steps,
            "dark_pairs": request.dark_pairs,
            "spatial_frames": request.spatial_frames,
            "seed": request.seed,
        },
        "channels": out,
        "notes": [
            "photons are counted on the whole pixel area pitch² (EMVA 1288), so η includes the fill factor, "
            "the microlens and the acceptance-angle loss for the f-number of the light source",
            "saturation_capacity_e is EMVA's (the step of maximal temporal variance); it lies a few σ below the "
            "clip level, which saturation_capacity_plateau_e gives",
            "built_with: the sensor's own parameters in EMVA terms; relative_error = (measured − built)/built",
        ],
    }
    return _json_ready(result)


def characterization_cost(request, limits: Limits) -> int:
    """Validate a characterization request and check its cost (ROI pixels × frames × channels, the
    pixel-frames it simulates) against ``limits.max_samples`` without simulating anything (LimitError, 413);
    returns the cost."""
    request = validated(CharacterizationRequest, request)
    return _checked(request, from_spec(request.sensor), limits)[2]


def _checked(request, full, limits: Limits):
    r0, c0 = default_roi(full)
    rows = min(request.roi_rows or r0, full.rows)
    cols = min(request.roi_columns or c0, full.columns)
    ccd = dataclasses.replace(full, rows=rows, columns=cols)
    channels = request.channels or ccd.class_names
    cost = rows * cols * frames_per_channel(request) * len(channels)
    if cost > limits.max_samples:
        raise LimitError(
            "roi_rows",
            f"{rows}×{cols} pixels × {frames_per_channel(request)} frames × "
            f"{len(channels)} channels = {cost} pixel-frames exceed the limit of "
            f"{limits.max_samples} (SENSORIUM_MAX_SAMPLES): shrink the ROI, the steps or "
            "the channels",
        )
    return ccd, channels, cost


def characterization(request, limits: Limits | None = None) -> CharacterizationResult:
    """:func:`characterize` as a typed result, with its JSON and PNG (photon-transfer and SNR curves)
    encoders."""
    return CharacterizationResult(characterize(request, limits))


def _json_ready(obj):
    """NaN and ±Inf → None, numpy scalars → Python numbers, tuples → lists, recursively."""
    if isinstance(obj, dict):
        return {k: _json_ready(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_json_ready(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj
