"""Request specifications of the scenes built from data: an image (photograph, OpenEXR, multispectral cube)
and the ColorChecker.  Members of :data:`service.app.requests.SceneSpec`; decoded by
:mod:`service.app.scene_data`.  Lengths in metres, luminance in cd/m², illuminance in lux.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from service.engine.filters import FilterName

__all__ = [
    "COLORCHECKERS",
    "DEFAULT_GREY_RADIANCE",
    "DEFAULT_LUMINANCE_CD_M2",
    "ColorCheckerScene",
    "ImageScene",
    "ReconstructionSpec",
    "TRANSFER_FUNCTIONS",
]

#: default mean luminance of a scene: about an indoor scene (a lit office wall, a monitor's white)
DEFAULT_LUMINANCE_CD_M2 = 100.0

#: default spectral radiance of a grey scene, W·sr⁻¹·m⁻²·nm⁻¹: ≈ 100 cd/m² (K_m ∫ȳ dλ = 72 983 cd/m² per unit
#: flat spectral radiance, CIE 1931 2°), about an indoor scene
DEFAULT_GREY_RADIANCE = 1.37e-3

#: transfer functions (code value → linear) for PNG, JPEG and TIFF images
TRANSFER_FUNCTIONS = ("srgb", "linear", "gamma_2.2", "bt1886")

#: colour-science's ColorChecker reflectance sets (colour.SDS_COLOURCHECKERS)
COLORCHECKERS = ("BabelColor Average", "ColorChecker N Ohta")


class _Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


Coord = Annotated[float, Field(ge=-10.0, le=10.0, description="metres")]
Level = Annotated[float, Field(allow_inf_nan=False)]


class ReconstructionSpec(_Spec):
    """The filter that turns the image's samples into a continuous radiance map (GET /v1/filters)."""

    name: FilterName = Field(
        "box",
        description="box (radius 0.5: pixels as squares; exact area integrals by a summed-area table), tent, "
        "mitchell, lanczos, … (sampled)",
    )
    params: dict[str, float] = Field(default_factory=dict, description="filter parameters, lengths in pixels")


class _Placement(_Spec):
    pixel_pitch_m: float | None = Field(
        None, gt=0.0, le=1.0, description="side of one image pixel on the scene plane, metres (or give width_m)"
    )
    width_m: float | None = Field(
        None, gt=0.0, le=100.0, description="width of the whole image on the scene plane, metres (or pixel_pitch_m)"
    )
    center_m: tuple[Coord, Coord] = Field((0.0, 0.0), description="scene-plane position of the image centre, metres")

    @model_validator(mode="after")
    def _one_size(self):
        if self.pixel_pitch_m is not None and self.width_m is not None:
            raise ValueError("give one of pixel_pitch_m and width_m, not both")
        return self


class ImageScene(_Placement):
    """A radiance map from data, placed on the scene plane (rows top first; 0 outside the image).

    Exactly one of ``source`` (an uploaded asset), ``data_base64`` (the file inline) or ``values`` (numbers).
    One channel is grey, three are linear RGB (sRGB / BT.709 primaries; turned into spectra by Mallett & Yuksel
    2019 under ``illuminant``), more are spectral bands at ``wavelengths_nm`` (or a spectral OpenEXR's
    ``S0.<λ>nm`` channels, Fichet et al. 2021)."""

    kind: Literal["image"]
    source: str | None = Field(
        None,
        pattern=r"^asset:[0-9a-f]{64}$",
        description='an uploaded asset "asset:<sha256>" (POST /v1/assets): PNG, JPEG, TIFF, OpenEXR, .npy or .npz',
    )
    data_base64: str | None = Field(None, max_length=64 * 1024 * 1024, description="the file, base64 (with format)")
    format: Literal["png", "jpeg", "tiff", "exr", "npy", "npz"] | None = Field(
        None, description="format of data_base64"
    )
    values: list[list[Level]] | list[list[list[Level]]] | None = Field(
        None, description="levels, rows top first: [rows][columns] (grey) or [rows][columns][channels]"
    )
    wavelengths_nm: list[Annotated[float, Field(ge=100.0, le=3000.0)]] | None = Field(
        None,
        min_length=2,
        max_length=4096,
        description="band centres (nm, increasing) of a spectral cube given as values or .npy "
        "(a .npz carries its own 'wavelengths_nm')",
    )
    transfer_function: Literal[TRANSFER_FUNCTIONS] | None = Field(
        None, description="code value → linear for PNG/JPEG/TIFF (default srgb); OpenEXR, .npy and values are linear"
    )
    illuminant: str = Field(
        "D65", description="colour-science illuminant lighting an RGB or grey image (its spectra are reflectances)"
    )
    mean_luminance_cd_m2: float | None = Field(
        DEFAULT_LUMINANCE_CD_M2,
        gt=0.0,
        le=1e9,
        description="mean luminance the image is scaled to, cd/m² (default 100: about an indoor scene); "
        "null = absolute levels (see scale)",
    )
    scale: float = Field(
        1.0,
        gt=0.0,
        le=1e12,
        description="absolute levels only: grey and spectral levels × scale are spectral radiance "
        "W·sr⁻¹·m⁻²·nm⁻¹; RGB levels × scale × white_luminance_cd_m2 give luminance",
    )
    white_luminance_cd_m2: float | None = Field(
        None,
        gt=0.0,
        le=1e9,
        description="absolute RGB: luminance of RGB (1, 1, 1), cd/m² (default: the OpenEXR header's whiteLuminance)",
    )
    reconstruction: ReconstructionSpec = Field(default_factory=ReconstructionSpec)

    @model_validator(mode="after")
    def _one_source(self):
        given = [n for n in ("source", "data_base64", "values") if getattr(self, n) is not None]
        if len(given) != 1:
            raise ValueError("give exactly one of source, data_base64 and values")
        if self.data_base64 is not None and self.format is None:
            raise ValueError("format is required with data_base64")
        if self.pixel_pitch_m is None and self.width_m is None:
            raise ValueError("give pixel_pitch_m or width_m (the image's size on the scene plane)")
        w = self.wavelengths_nm
        if w is not None and any(b <= a for a, b in zip(w, w[1:])):
            raise ValueError("wavelengths_nm must be strictly increasing")
        return self


class ColorCheckerScene(_Spec):
    """The 24-patch ColorChecker (4 rows × 6 columns, dark skin top left, the grey row at the bottom) with
    colour-science's measured reflectances, a Lambertian chart lit by ``illuminant`` at ``illuminance_lux``:
    L(λ) = ρ(λ)·E(λ)/π.  Patches abut (no black gaps)."""

    kind: Literal["color_checker"]
    reflectances: Literal[COLORCHECKERS] = Field(
        "BabelColor Average", description="colour-science reflectance set (colour.SDS_COLOURCHECKERS)"
    )
    illuminant: str = Field("D65", description="colour-science illuminant name (D65, A, F2, …)")
    illuminance_lux: float = Field(
        300.0, gt=0.0, le=1e6, description="illuminance on the chart, lux (300: indoor; white then ≈ 95 cd/m²)"
    )
    width_m: float = Field(
        2.4e-4,
        gt=0.0,
        le=100.0,
        description="width of the chart (6 patches) on the scene plane, metres (real chart: 0.279 m)",
    )
    center_m: tuple[Coord, Coord] = Field((0.0, 0.0), description="scene-plane position of the chart centre, metres")
