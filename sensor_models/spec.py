"""Request specifications of sensor models (validated, unit-carrying).

``sensor: {"preset": NAME, ...overrides}`` merges the preset's parameters (sensor_models/presets.py)
under the overrides and sets ``kind`` to "ccd"; an unknown preset is refused naming ``sensor.preset``.
Nested objects (``electronics``, ``microlens``) merge key by key; everything else is replaced.

The defaults of the CCD's parameters are those of the :class:`sensor_models.ccd.CCD` dataclass (read
with :func:`sensor_models.ccd.ccd_default`), and the electronics switches those of
:class:`sensor_models.ccd.Electronics`: one source for both.  Parameters and units follow the EMVA 1288
linear camera model.

References
----------
European Machine Vision Association (2021). EMVA Standard 1288: Standard for Characterization of Image
Sensors and Cameras, Release 4.0 Linear. https://www.emva.org/standards-technology/emva-1288/

Mansencal, T., Mauderer, M., Parsons, M. et al. (2024). Colour 0.4.7. Zenodo.
https://doi.org/10.5281/zenodo.17837391 (``colour.MSDS_CAMERA_SENSITIVITIES``).
"""

from __future__ import annotations

import copy
from typing import Annotated, Any, Literal, Self, get_args

from pydantic import BaseModel, ConfigDict, Field, StringConstraints, ValidationInfo, field_validator, model_validator

from service.engine.strict import strict_scalars

from .ccd import ccd_default, cfa_pattern, electronics_default
from .presets import PRESETS, PresetName

__all__ = [
    "CFA_NAMES",
    "MAX_CFA_PERIOD",
    "QE_PRESETS",
    "QE_PRESET_CLASSES",
    "CCDSensor",
    "CharacterizationRequest",
    "ElectronicsSpec",
    "MicrolensSpec",
    "QECurve",
    "QEPresetName",
    "Spec",
]

#: colour.MSDS_CAMERA_SENSITIVITIES keys of colour-science 0.4.7 (kept literal so importing the specs
#: does not import colour-science; tests/test_ccd.py checks them against the library).
QEPresetName = Literal["Nikon 5100 (NPL)", "Sigma SDMerill (NPL)"]
QE_PRESETS: tuple[str, ...] = get_args(QEPresetName)
QE_PRESET_CLASSES = ("R", "G", "B")
CFA_NAMES = ("mono", "RGGB", "BGGR", "GRBG", "GBRG")
MAX_CFA_PERIOD = 16


class Spec(BaseModel):
    """Same configuration as service.app.requests.Spec (unknown fields and NaN/Inf refused); defined here so that
    this module can be imported before service.app.requests, which imports it."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _strict(cls, data: Any) -> Any:  # bool ≠ int ≠ float (service.engine.strict)
        return strict_scalars(cls, data)


ClassName = Annotated[str, StringConstraints(pattern=r"^[A-Za-z0-9_+\-]{1,32}$")]
Fraction = Annotated[float, Field(ge=0.0, le=1.0)]
PeakQE = Annotated[float, Field(gt=0.0, le=1.0)]


class ElectronicsSpec(Spec):
    """Switches for each stage of the photon-to-DN chain (all on: full noisy DN)."""

    shot_noise: bool = Field(electronics_default("shot_noise"), description="Poisson photon and dark shot noise")
    dark_current: bool = Field(electronics_default("dark_current"), description="dark charge (with its shot noise)")
    prnu: bool = Field(electronics_default("prnu"), description="photo-response non-uniformity (fixed gain pattern)")
    dsnu: bool = Field(electronics_default("dsnu"), description="dark-signal non-uniformity (fixed offset pattern)")
    full_well: bool = Field(electronics_default("full_well"), description="clip charge at the well capacity")
    blooming: bool = Field(
        electronics_default("blooming"),
        description="spill excess charge along the column (sensors with blooming: true)",
    )
    read_noise: bool = Field(electronics_default("read_noise"), description="Gaussian read noise")
    quantization: bool = Field(
        electronics_default("quantization"), description="round to integer DN and clip to [0, 2^bits − 1]"
    )


class QECurve(Spec):
    """Tabulated quantum efficiency η(λ), electrons per photon, linear between samples, zero outside."""

    wavelengths_nm: list[float] = Field(min_length=2, max_length=4096, description="strictly increasing, nm")
    values: list[Fraction] = Field(min_length=2, max_length=4096, description="η in [0, 1], electrons per photon")

    @field_validator("wavelengths_nm")
    @classmethod
    def _increasing(cls, w: list[float]) -> list[float]:
        if any(b <= a for a, b in zip(w, w[1:])):
            raise ValueError("wavelengths_nm must be strictly increasing")
        if w[0] < 100.0 or w[-1] > 3000.0:
            raise ValueError("wavelengths_nm must lie in 100–3000 nm")
        return w

    @model_validator(mode="after")
    def _lengths(self) -> Self:
        if len(self.values) != len(self.wavelengths_nm):
            raise ValueError("values and wavelengths_nm must have the same length")
        return self


class MicrolensSpec(Spec):
    """A microlens: effective fill factor F + ε(1 − F) and an angular acceptance limit."""

    efficiency: float = Field(
        ge=0.0,
        le=1.0,
        description="ε: fraction of the light on the insensitive part of the pixel steered into the photodiode",
    )
    acceptance_half_angle_deg: float | None = Field(
        None, gt=0.0, le=90.0, description="maximum acceptance half-angle, degrees; light beyond it is lost"
    )
    acceptance_f_number: float | None = Field(
        None, gt=0.0, le=1000.0, description="the same limit as an f-number (sin θ = 1/√(1 + 4N²))"
    )

    @model_validator(mode="after")
    def _one_limit(self) -> Self:
        if self.acceptance_half_angle_deg is not None and self.acceptance_f_number is not None:
            raise ValueError("give acceptance_half_angle_deg or acceptance_f_number, not both")
        return self


def _merge_preset(data: Any) -> Any:
    """mode="before": the preset's parameters under the request's overrides (nested objects key by key)."""
    if not isinstance(data, dict) or data.get("preset") is None:
        return data
    out = dict(data)
    out.setdefault("kind", "ccd")
    preset = PRESETS.get(out["preset"]) if isinstance(out["preset"], str) else None
    if preset is None:
        return out  # the Literal on `preset` refuses it, naming sensor.preset
    merged = copy.deepcopy(preset.parameters)
    for key, value in out.items():
        if key in ("electronics", "microlens") and isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = {**merged[key], **value}
        else:
            merged[key] = value
    return merged


class CCDSensor(Spec):
    """A CCD: rows × columns of square box photosites behind a colour filter array, and the EMVA 1288 chain."""

    kind: Literal["ccd"]
    preset: PresetName | None = Field(
        None, description="start from a documented preset (GET /v1/sensors); the other fields override it"
    )
    rows: int = Field(48, ge=1, le=65536, description="photosite rows")
    columns: int = Field(48, ge=1, le=65536, description="photosite columns")
    pitch_m: float = Field(5e-6, ge=1e-8, le=1e-2, description="photosite pitch, metres (≥ 10 nm)")
    fill_factor: float = Field(
        ccd_default("fill_factor"), gt=0.0, le=1.0, description="light-sensitive fraction of the pixel area, (0, 1]"
    )
    microlens: MicrolensSpec | None = Field(
        None, description="microlens: effective fill factor F + ε(1 − F), whole-pixel aperture, acceptance limit"
    )
    quantum_efficiency: float = Field(
        ccd_default("quantum_efficiency"),
        ge=0.0,
        le=1.0,
        description="η of the constant-QE class 'mono', electrons per photon",
    )
    wavelength_range_nm: tuple[float, float] = Field(
        ccd_default("wavelength_range_nm"), description="band [λ₁, λ₂] in nm of the constant-QE class 'mono'"
    )
    qe_curves: dict[ClassName, QECurve] | None = Field(
        None, max_length=64, description="η_c(λ) per colour-filter class name (a 'mono' entry replaces the constant QE)"
    )
    qe_preset: QEPresetName | None = Field(
        None,
        description="classes R, G, B from colour-science's measured (relative) camera sensitivities "
        "colour.MSDS_CAMERA_SENSITIVITIES, scaled to qe_peak",
    )
    qe_peak: PeakQE | dict[ClassName, PeakQE] | None = Field(
        None,
        validate_default=True,
        description="peak η the relative qe_preset curves are scaled to (one value, "
        "or one per class R, G, B); required with qe_preset",
    )
    cfa: str | list[list[ClassName]] = Field(
        "mono",
        validate_default=True,
        description="colour filter array: mono, RGGB, BGGR, GRBG, GBRG, or rows of class names (top row first; "
        "photosite (0, 0) gets [0][0]); must tile and every class needs a QE",
    )
    f_number: float | None = Field(
        ccd_default("f_number"),
        gt=0.0,
        le=1000.0,
        description="collection cone f-number: projected solid angle π/(1+4N²) sr; "
        "null = hemisphere (π sr); a narrower microlens acceptance "
        "narrows it (GET /v1/sensors: effective_projected_solid_angle_sr)",
    )
    full_well_e: float = Field(ccd_default("full_well_e"), gt=0.0, le=1e12, description="well capacity, electrons")
    blooming: bool = Field(
        ccd_default("blooming"), description="no anti-blooming drain: charge above the well spills along the column"
    )
    read_noise_e: float = Field(ccd_default("read_noise_e"), ge=0.0, le=1e6, description="read noise, electrons rms")
    dark_current_e_per_s: float = Field(
        ccd_default("dark_current_e_per_s"),
        ge=0.0,
        le=1e9,
        description="dark current at dark_reference_temperature_c, e⁻/s per photosite",
    )
    dark_reference_temperature_c: float = Field(
        ccd_default("dark_reference_temperature_c"),
        ge=-273.15,
        le=300.0,
        description="temperature the dark current is quoted at, °C",
    )
    temperature_c: float = Field(
        ccd_default("temperature_c"), ge=-273.15, le=300.0, description="sensor temperature, °C"
    )
    dark_doubling_k: float = Field(
        ccd_default("dark_doubling_k"), gt=0.0, le=100.0, description="the dark current doubles every this many K"
    )
    prnu_percent: float = Field(
        ccd_default("prnu_percent"), ge=0.0, le=100.0, description="photo-response non-uniformity (rms gain), %"
    )
    dsnu_e: float = Field(
        ccd_default("dsnu_e"), ge=0.0, le=1e9, description="dark-signal non-uniformity (rms offset), e⁻"
    )
    serial_seed: int = Field(
        ccd_default("serial_seed"),
        ge=0,
        le=2**63 - 1,
        description="identifies one physical sensor: seeds its fixed PRNU/DSNU patterns",
    )
    conversion_gain_dn_per_e: float = Field(
        ccd_default("conversion_gain_dn_per_e"), gt=0.0, le=1e6, description="system gain K, DN per electron"
    )
    offset_dn: float = Field(ccd_default("offset_dn"), ge=0.0, le=1e9, description="black level, DN")
    bit_depth: int = Field(ccd_default("bit_depth"), ge=1, le=32, description="ADC bits (1–32)")
    electronics: ElectronicsSpec = Field(default_factory=ElectronicsSpec)

    @model_validator(mode="before")
    @classmethod
    def _preset(cls, data: Any) -> Any:
        return _merge_preset(data)

    @field_validator("qe_peak")
    @classmethod
    def _peak(cls, v: float | dict[str, float] | None, info: ValidationInfo) -> float | dict[str, float] | None:
        preset = info.data.get("qe_preset")
        if preset is None:
            if v is not None:
                raise ValueError("qe_peak scales qe_preset's relative curves; give qe_preset or drop qe_peak")
            return v
        if v is None:
            raise ValueError(
                f"the {preset} sensitivities are relative (each channel peaks at 1): state the peak "
                "quantum efficiency in qe_peak"
            )
        if isinstance(v, dict) and set(v) != set(QE_PRESET_CLASSES):
            raise ValueError(f"qe_peak needs one value for each of {', '.join(QE_PRESET_CLASSES)}")
        return v

    @field_validator("cfa")
    @classmethod
    def _cfa(cls, v: str | list[list[str]], info: ValidationInfo) -> str | list[list[str]]:
        if isinstance(v, str):
            if v not in CFA_NAMES:
                raise ValueError(
                    f"unknown colour filter array {v!r}: use one of {', '.join(CFA_NAMES)} or rows of class names"
                )
            pattern = [["mono"]] if v == "mono" else [list(v[:2]), list(v[2:])]
        else:
            pattern = v
            if not pattern or not pattern[0]:
                raise ValueError("the colour filter pattern is empty")
            if any(len(row) != len(pattern[0]) for row in pattern):
                raise ValueError(
                    f"the colour filter pattern does not tile: every row must have {len(pattern[0])} class names"
                )
            if len(pattern) > MAX_CFA_PERIOD or len(pattern[0]) > MAX_CFA_PERIOD:
                raise ValueError(f"the colour filter pattern may repeat every {MAX_CFA_PERIOD} photosites at most")
        known = {"mono"} | set(info.data.get("qe_curves") or {})
        if info.data.get("qe_preset") is not None:
            known |= set(QE_PRESET_CLASSES)
        missing = sorted({c for row in pattern for c in row} - known)
        if missing:
            raise ValueError(
                f"colour filter class(es) {', '.join(missing)} have no quantum-efficiency curve: give "
                "them in qe_curves (or use qe_preset for R, G, B)"
            )
        return v

    @model_validator(mode="after")
    def _band(self) -> Self:
        l1, l2 = self.wavelength_range_nm
        if not (100.0 <= l1 < l2 <= 3000.0):
            raise ValueError("wavelength_range_nm must satisfy 100 ≤ λ₁ < λ₂ ≤ 3000 nm")
        return self


class CharacterizationRequest(Spec):
    """An EMVA 1288 (Release 4.0, linear) measurement series simulated on a sensor, and its analysis."""

    sensor: CCDSensor
    wavelength_nm: float | None = Field(
        None, ge=100.0, le=3000.0, description="monochromatic light, nm (default: each channel's QE peak)"
    )
    channels: list[ClassName] | None = Field(
        None, min_length=1, max_length=64, description="colour-filter classes to characterise (default: all)"
    )
    exposure_s: float = Field(
        0.01, ge=1e-9, le=3600.0, description="exposure time of the flat-field series, s (≥ 1 ns)"
    )
    illumination_f_number: float = Field(
        8.0, ge=0.5, le=1000.0, description="f-number of the homogeneous disk light source (EMVA 1288: 8)"
    )
    roi_rows: int | None = Field(
        None,
        ge=2,
        le=512,
        description="rows measured (default: enough for ≥ 16384 pixels of the rarest class, at most 512)",
    )
    roi_columns: int | None = Field(None, ge=2, le=512, description="columns measured (default as roi_rows)")
    steps: int = Field(50, ge=10, le=200, description="irradiation steps from dark to past saturation")
    refine_steps: int = Field(24, ge=0, le=100, description="extra steps around the saturation point")
    dark_pairs: int = Field(4, ge=1, le=64, description="pairs of dark frames at exposure_s")
    dark_exposures_s: list[Annotated[float, Field(ge=1e-9, le=3600.0)]] | None = Field(
        None,
        min_length=2,
        max_length=64,
        description="exposure times of the dark-current series, s (default: 8 from exposure_s to 300 s)",
    )
    spatial_frames: int = Field(16, ge=2, le=64, description="frames averaged for DSNU and PRNU")
    seed: int = Field(0, ge=0, le=2**63 - 1, description="temporal-noise seed; same request + seed → same bytes")

    @field_validator("channels")
    @classmethod
    def _channels(cls, v: list[str] | None, info: ValidationInfo) -> list[str] | None:
        sensor = info.data.get("sensor")
        if v is not None and sensor is not None:
            names = {c for row in cfa_pattern(sensor.cfa) for c in row}
            bad = [c for c in v if c not in names]
            if bad:
                raise ValueError(
                    f"channels {bad} are not classes of the sensor's colour filter array ({', '.join(sorted(names))})"
                )
        return v
