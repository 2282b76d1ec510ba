"""Sensor presets as listed: every parameter of each preset, and figures derived from the CCD it builds.

A preset (:data:`sensor_models.presets.PRESETS`) is a named :class:`sensor_models.spec.CCDSensor`; its
entry gives the spec's parameters flat (units in their names), what the preset stands for, its sources and
the values not taken from a public source, and ``derived``: the effective fill factor, the projected solid
angle (sr) and f-number of the collection cone, the dark current at the sensor's temperature (e⁻/s) and
the charge where the output clips (e⁻), with which of full well and ADC limits it.
"""

from __future__ import annotations

from typing import Any

from sensor_models.ccd import from_spec
from sensor_models.presets import PRESETS
from sensor_models.spec import CCDSensor
from service.app.results import SensorListResult, SensorPresetResult

__all__ = ["UnknownPresetError", "preset_entry", "sensor_list", "sensor_preset"]


class UnknownPresetError(LookupError):
    """No sensor preset of that name; the message names the known ones."""


def preset_entry(name: str) -> dict[str, Any]:
    """A preset as listed: name, category, description, sources, assumptions, every parameter, derived."""
    p = PRESETS[name]
    spec = CCDSensor.model_validate({"preset": name})
    ccd = from_spec(spec)
    adc = (ccd.max_dn - ccd.offset_dn) / ccd.conversion_gain_dn_per_e  # e⁻ at the ADC's highest code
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


def sensor_list() -> SensorListResult:
    """Every preset's entry, in the order of :data:`sensor_models.presets.PRESETS`."""
    return SensorListResult([SensorPresetResult(preset_entry(n)) for n in PRESETS])


def sensor_preset(name: str) -> SensorPresetResult:
    """The entry of the preset ``name``; :class:`UnknownPresetError` if there is none."""
    if name not in PRESETS:
        raise UnknownPresetError(f"no sensor preset {name!r}; known: {', '.join(PRESETS)}")
    return SensorPresetResult(preset_entry(name))
