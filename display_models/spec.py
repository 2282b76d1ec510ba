"""Request specifications of display models, input images and display scenes (validated, unit-carrying).

Importable before service.app.requests (which imports this module to build its unions): it defines its own
``Spec`` base with the same configuration (unknown fields and NaN/Inf refused) and imports nothing from
service.app.requests.  Every display kind has working defaults: ``{"kind": "crt"}`` alone is valid.

References
----------
IEC (1999). IEC 61966-2-1:1999, Multimedia systems and equipment — Colour measurement and management —
Part 2-1: Colour management — Default RGB colour space — sRGB. International Electrotechnical Commission.

ITU-R (2011). Recommendation ITU-R BT.1886: Reference electro-optical transfer function for flat panel
displays used in HDTV studio production. International Telecommunication Union.

SMPTE (2014). SMPTE ST 2084:2014, High Dynamic Range Electro-Optical Transfer Function of Mastering
Reference Displays. https://doi.org/10.5594/SMPTE.ST2084.2014

Farrell, J. E., Ng, G., Ding, X., Larson, K. & Wandell, B. A. (2008). A display simulation toolbox for
image quality evaluation. *Journal of Display Technology*, 4(2), 262–270.
https://doi.org/10.1109/JDT.2008.918819
"""

from __future__ import annotations

from typing import Annotated, Any, Literal, Self, get_args

from pydantic import BaseModel, ConfigDict, Field, Strict, ValidationError, field_validator, model_validator

from service.engine.filters import FilterName
from service.engine.strict import strict_scalars

__all__ = [
    "DISPLAY_KINDS",
    "EOTF_NAMES",
    "LAYOUTS",
    "MASKS",
    "PRIMARY_PRESETS",
    "AmbientSpec",
    "CRTDisplay",
    "DisplayCommon",
    "DisplayRequestFields",
    "DisplayScene",
    "DisplaySpec",
    "DisplayViewing",
    "FilterDisplaySpec",
    "ImageSpec",
    "PrimariesTable",
    "ReflectanceTable",
    "SampleAndHoldDisplay",
    "Spec",
    "SubpixelDisplay",
]

#: literal copies (importing the specs must not import colour-science); tests check them against the code
EOTFName = Literal["srgb", "gamma", "bt1886", "pq", "linear"]
EOTF_NAMES: tuple[str, ...] = get_args(EOTFName)
PRIMARY_PRESETS = ("srgb", "Typical CRT Brainard 1997", "Apple Studio Display")
LayoutName = Literal["rgb_stripe", "bgr_stripe", "delta", "pentile_rgbg"]
LAYOUTS: tuple[str, ...] = get_args(LayoutName)
MaskName = Literal["shadow_mask", "aperture_grille", "none"]
MASKS: tuple[str, ...] = get_args(MaskName)
DISPLAY_KINDS = ("sample_and_hold", "crt", "subpixel", "filter")


class Spec(BaseModel):
    """Same configuration as service.app.requests.Spec; defined here so this module imports before
    service.app.requests."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _strict(cls, data: Any) -> Any:  # bool ≠ int ≠ float (service.engine.strict)
        return strict_scalars(cls, data)


class ImageSpec(Spec):
    """A digital image: JSON rows of pixel values, or an encoded PNG/EXR file in base64."""

    values: list[list[Annotated[float, Strict()] | list[Annotated[float, Strict()]]]] | None = Field(
        None, description="rows (top first) of grey values or [R, G, B] triples"
    )
    data_base64: str | None = Field(None, description="base64 PNG or OpenEXR file (instead of values)")
    format: Literal["png", "exr"] | None = Field(None, description="format of data_base64")
    dtype: Literal["uint8", "uint16", "float"] = Field(
        "uint8", description="code-value range of `values`: uint8 0–255, uint16 0–65535, float 0–1"
    )
    encoding: Literal["srgb", "linear"] = Field(
        "srgb",
        description="srgb: non-linear code values, decoded by the display's EOTF (`display.eotf`, "
        "default the sRGB curve); linear: linear drives, the EOTF is bypassed",
    )

    @model_validator(mode="after")
    def _one_source(self) -> Self:
        if (self.values is None) == (self.data_base64 is None):
            raise ValueError("give exactly one of values or data_base64")
        if self.data_base64 is not None and self.format is None:
            raise ValueError("format is required with data_base64")
        return self


# ---------------------------------------------------------------- colour
def _check_table(w: list[float], cols: dict[str, list[float]]) -> None:
    if len(w) < 2:
        raise ValueError("wavelengths_nm needs at least two samples")
    if any(b <= a for a, b in zip(w, w[1:])):
        raise ValueError("wavelengths_nm must be strictly increasing")
    if w[0] < 100 or w[-1] > 3000:
        raise ValueError("wavelengths_nm must lie in 100–3000 nm")
    for name, v in cols.items():
        if len(v) != len(w):
            raise ValueError(f"{name} must have as many values as wavelengths_nm")
        if min(v) < 0:
            raise ValueError(f"{name} must be non-negative")


class PrimariesTable(Spec):
    """Spectral primaries at full drive: one table per primary on a common wavelength grid."""

    wavelengths_nm: list[float] = Field(max_length=100000, description="strictly increasing, nm")
    red: list[float] = Field(max_length=100000, description="red primary at full drive")
    green: list[float] = Field(max_length=100000, description="green primary at full drive")
    blue: list[float] = Field(max_length=100000, description="blue primary at full drive")
    absolute: bool = Field(
        False,
        description="true: values are spectral radiance in W·sr⁻¹·m⁻²·nm⁻¹ and "
        "peak_luminance_cd_m2 is ignored; false: any scale, white is "
        "scaled to peak_luminance_cd_m2",
    )

    @model_validator(mode="after")
    def _check(self) -> Self:
        _check_table(self.wavelengths_nm, {"red": self.red, "green": self.green, "blue": self.blue})
        return self


class ReflectanceTable(Spec):
    """Spectral reflectance factor of the screen (0–1)."""

    wavelengths_nm: list[float] = Field(max_length=100000, description="strictly increasing, nm")
    values: list[float] = Field(max_length=100000, description="reflectance factor, 0–1")

    @model_validator(mode="after")
    def _check(self) -> Self:
        _check_table(self.wavelengths_nm, {"values": self.values})
        if max(self.values) > 1:
            raise ValueError("reflectance factors must not exceed 1")
        return self


class AmbientSpec(Spec):
    """Room light reflected by the screen (Lambertian): L(λ) = ρ(λ)·E(λ)/π, its own basis element."""

    illuminant: str = Field("D65", description="colour-science illuminant name (D65, A, F2, ...)")
    illuminance_lux: float = Field(100.0, ge=0.0, le=1e6, description="illuminance on the screen, lux")
    reflectance: Annotated[float, Field(ge=0.0, le=1.0)] | ReflectanceTable = Field(
        0.02, description="reflectance factor of the screen: a number or a table"
    )


class DisplayCommon(Spec):
    """Fields every display kind accepts."""

    pitch_m: float = Field(2.5e-4, gt=0.0, le=1.0, description="pixel pitch, metres")
    peak_luminance_cd_m2: float = Field(
        100.0, gt=0.0, le=1e5, description="time-averaged luminance of full white, cd/m²"
    )
    black_level_cd_m2: float = Field(
        0.0, ge=0.0, le=1e5, description="luminance of code value 0, cd/m² (emitted by the primaries)"
    )
    primaries: str | PrimariesTable = Field(
        "srgb",
        description="preset (srgb: synthetic spectra with exact BT.709 primaries and D65 white; "
        "'Typical CRT Brainard 1997', 'Apple Studio Display': colour-science's measured "
        "primaries) or a table {wavelengths_nm, red, green, blue}",
    )
    eotf: EOTFName = Field("srgb", description="code value → light: srgb, gamma, bt1886, pq, linear")
    gamma: float = Field(2.2, gt=0.0, le=10.0, description="exponent of the `gamma` EOTF")
    refresh_hz: float = Field(60.0, gt=0.0, le=1e5, description="frames per second")
    ambient: AmbientSpec | None = Field(None, description="ambient light reflected by the screen")
    viewing_distance_m: float | None = Field(
        None,
        gt=0.0,
        le=1e4,
        description="viewer distance, metres: adds visual-angle coordinates (degrees) to the output",
    )

    @field_validator("primaries", mode="before")
    @classmethod
    def _primaries(cls, v: Any) -> Any:
        if isinstance(v, str):
            if v not in PRIMARY_PRESETS:
                raise ValueError(f"unknown primaries {v!r}; use one of {', '.join(PRIMARY_PRESETS)} or a table")
            return v
        if isinstance(v, dict):
            try:
                return PrimariesTable.model_validate(v)
            except ValidationError as exc:
                e = exc.errors()[0]
                where = ".".join(str(p) for p in e["loc"])
                raise ValueError(f"{where + ': ' if where else ''}{e['msg']}") from None
        return v

    @model_validator(mode="after")
    def _black(self) -> Self:
        if self.black_level_cd_m2 >= self.peak_luminance_cd_m2:
            raise ValueError("black_level_cd_m2 must be below peak_luminance_cd_m2")
        return self


class SampleAndHoldDisplay(DisplayCommon):
    """Box pixels (zero-order hold in space) held for each frame (zero-order hold in time)."""

    kind: Literal["sample_and_hold"]
    fill_factor: float = Field(1.0, gt=0.0, le=1.0, description="emitting fraction of the pixel area (centred square)")
    strobe_duty: float = Field(1.0, gt=0.0, le=1.0, description="backlight on-time fraction of each frame (1 = hold)")


class CRTDisplay(DisplayCommon):
    """Raster-scanned Gaussian phosphor spots behind a shadow mask or aperture grille."""

    kind: Literal["crt"]
    pitch_m: float = Field(3.0e-4, gt=0.0, le=1.0, description="addressed pixel pitch, metres")
    primaries: str | PrimariesTable = Field("Typical CRT Brainard 1997", description="as for all kinds")
    eotf: EOTFName = Field("bt1886", description="code value → light (BT.1886: the CRT reference)")
    spot_sigma_x: float = Field(0.5, gt=0.0, le=100.0, description="Gaussian spot σ along x, in pixel pitches")
    spot_sigma_y: float = Field(0.5, gt=0.0, le=100.0, description="Gaussian spot σ along y, in pixel pitches")
    mask: MaskName = Field(
        "shadow_mask", description="shadow_mask (delta dot triads), aperture_grille (vertical stripes) or none"
    )
    mask_pitch_m: float = Field(
        2.5e-4, gt=0.0, le=1.0, description="dot pitch (nearest same-colour dots) or stripe-triad pitch, metres"
    )
    mask_open_fraction: float | None = Field(
        None,
        gt=0.0,
        le=1.0,
        description="phosphor coverage: of the screen for dots "
        "(≤ 0.9069, default 0.6), of each stripe slot "
        "for the grille (default 0.8)",
    )
    mask_offset_m: tuple[Annotated[float, Field(ge=-1.0, le=1.0)], Annotated[float, Field(ge=-1.0, le=1.0)]] = Field(
        (0.0, 0.0), description="position of the red dot/stripe nearest the panel centre, metres"
    )
    phosphor_decay_s: tuple[
        Annotated[float, Field(gt=0.0, le=1e3)],
        Annotated[float, Field(gt=0.0, le=1e3)],
        Annotated[float, Field(gt=0.0, le=1e3)],
    ] = Field((4.343e-4, 4.343e-5, 4.343e-5), description="exponential decay time constants τ (R, G, B), seconds")
    vertical_blanking: float = Field(0.05, ge=0.0, le=0.9, description="fraction of the frame in vertical retrace")
    horizontal_blanking: float = Field(0.2, ge=0.0, le=0.9, description="fraction of each line in retrace")

    @model_validator(mode="after")
    def _mask(self) -> Self:
        if self.mask == "shadow_mask" and self.mask_open_fraction is not None and self.mask_open_fraction > 0.9069:
            raise ValueError("mask_open_fraction of a shadow mask must not exceed 0.9069 (touching dots)")
        return self


class SubpixelDisplay(DisplayCommon):
    """A panel of subpixel boxes (LCD/OLED), held for each frame."""

    kind: Literal["subpixel"]
    layout: LayoutName = Field("rgb_stripe", description="rgb_stripe, bgr_stripe, delta, pentile_rgbg")
    aperture: tuple[Annotated[float, Field(gt=0.0, le=1.0)], Annotated[float, Field(gt=0.0, le=1.0)]] = Field(
        (0.8, 0.9), description="emitting fraction of each subpixel cell's width and height"
    )
    strobe_duty: float = Field(1.0, gt=0.0, le=1.0, description="backlight on-time fraction of each frame")


class FilterDisplaySpec(DisplayCommon):
    """An ideal display reconstructing with a filter of service.engine.filters (separable 2-D)."""

    kind: Literal["filter"]
    filter: FilterName = Field("mitchell_netravali", description="reconstruction filter name")
    filter_params: dict[str, float] = Field(
        default_factory=dict,
        description="the filter's parameters in pixel units, e.g. {half_width: 15, beta: 6} for kaiser_sinc",
    )
    clip_negative: bool = Field(False, description="clip negative light of negative-lobed filters to 0")
    strobe_duty: float = Field(1.0, gt=0.0, le=1.0, description="on-time fraction of each frame")


DisplaySpec = Annotated[
    SampleAndHoldDisplay | CRTDisplay | SubpixelDisplay | FilterDisplaySpec, Field(discriminator="kind")
]

Velocity = Annotated[float, Field(ge=-1e7, le=1e7)]


class DisplayViewing(Spec):
    """Content motion and observer tracking (shared by display requests and display scenes)."""

    motion_px_per_s: tuple[Velocity, Velocity] = Field(
        (0.0, 0.0),
        description="content velocity (x right, y up), display pixels per second: frame n shows "
        "the image moved by v·n/refresh_hz pixels",
    )
    tracking_px_per_s: tuple[Velocity, Velocity] = Field(
        (0.0, 0.0),
        description="velocity of the observer's gaze (eye or camera) on the display, pixels per "
        "second; equal to motion_px_per_s for smooth pursuit",
    )


class DisplayScene(DisplayViewing):
    """A display as a scene: its emitted spectral radiance, photographed by a sensor (display plane = scene
    plane; t = 0 at the start of frame 0)."""

    kind: Literal["display"]
    display: DisplaySpec = Field(
        default_factory=lambda: SampleAndHoldDisplay(kind="sample_and_hold"), description="the display model"
    )
    image: ImageSpec = Field(description="the image shown")
    temporal: Literal["time_varying", "frame_average"] = Field(
        "time_varying",
        description="time_varying: the real emission in time (scan, hold, strobe, motion); "
        "frame_average: its exact average over one frame period as a static "
        "scene (equal in expectation for exposures of whole frames)",
    )


class DisplayRequestFields(DisplayViewing):
    """The fields of a display request (service.app.requests.DisplayRequest adds ``sampling``)."""

    image: ImageSpec
    display: DisplaySpec
    oversampling: int = Field(8, ge=1, le=64, description="output samples per display pixel along each axis")
    margin_pixels: int = Field(0, ge=0, le=256, description="output border beyond the panel, in display pixels")
    time_slices_s: list[Annotated[float, Field(ge=-1e6, le=1e6)]] = Field(
        default_factory=list,
        max_length=16,
        description="times (s from the start of frame 0) of instantaneous images returned besides the frame average",
    )
    spectral_wavelengths_nm: list[Annotated[float, Field(ge=100.0, le=3000.0)]] | None = Field(
        None, max_length=401, description="wavelengths (nm) at which to return the spectral radiance"
    )
