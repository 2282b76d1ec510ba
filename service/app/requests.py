"""Request specifications: validated, unit-carrying descriptions of what to simulate.

These pydantic models are the engine's input language, shared by the Python API, the
CLI and the HTTP layer (which adds nothing physical): captures and displays, cone mosaics
on their own, sample patterns and aliasing analyses.  Every numeric field states its
unit in its name or description; NaN and ±Inf are refused everywhere; unknown fields
are refused (a misspelt parameter is an error, not a silent default).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Discriminator, Field, Tag, model_serializer, model_validator

from display_models.spec import DisplayRequestFields, DisplayScene
from sensor_models.spec import CCDSensor, CharacterizationRequest
from sensor_models.spec_retina import RetinaSensor
from service.app.pipeline import PipelineSpec
from service.app.scene_specs import DEFAULT_GREY_RADIANCE, ColorCheckerScene, ImageScene
from service.engine.poisson import METHODS
from service.engine.samplers import SAMPLER_NAMES
from service.engine.strict import strict_scalars

__all__ = [
    "CCDSensor",
    "CharacterizationRequest",
    "AliasingRequest",
    "BlackbodySpectrum",
    "CameraSpec",
    "CaptureRequest",
    "CheckerboardScene",
    "ColorCheckerScene",
    "DisplayRequest",
    "FilterSpec",
    "FlickerSpec",
    "GratingScene",
    "IlluminantSpectrum",
    "ImageScene",
    "MITSUBA_BUILTINS",
    "MitsubaScene",
    "MosaicRequest",
    "OpticsSpec",
    "OutputQuantity",
    "PatternRequest",
    "PinholeOptics",
    "SamplingSpec",
    "SceneSpec",
    "SensorSpec",
    "ShutterSpec",
    "SlantedEdgeScene",
    "SpectralLine",
    "SpectrumSpec",
    "SpectrumTable",
    "TableSpectrum",
    "ThinLensOptics",
    "UniformScene",
    "ZonePlateScene",
    "ZonePlateSpec",
]


class Spec(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _strict(cls, data: Any) -> Any:  # bool ≠ int ≠ float (service.engine.strict)
        return strict_scalars(cls, data)


Finite = Annotated[float, Field(allow_inf_nan=False)]
Radiance = Annotated[float, Field(ge=0.0, le=1e12, description="spectral radiance, W·sr⁻¹·m⁻²·nm⁻¹")]
#: the smallest length a request may give, metres: 1 pm (no camera or chart is smaller; below it the products of
#: lengths underflow double precision)
MIN_LENGTH_M = 1e-12
#: the shortest focal length, metres (1 µm: smaller is not a camera)
MIN_FOCAL_LENGTH_M = 1e-6
#: the shortest exposure, seconds (1 ns)
MIN_EXPOSURE_S = 1e-9
Length = Annotated[float, Field(ge=MIN_LENGTH_M, le=10.0, description="metres")]
#: the description of a level whose default is DEFAULT_GREY_RADIANCE (grey) or 1 (with a spectrum)
_LEVEL = (
    f"; default {DEFAULT_GREY_RADIANCE:g} W·sr⁻¹·m⁻²·nm⁻¹ ≈ 100 cd/m² (about an indoor scene) for a grey scene, "
    "1 with a spectrum"
)
Coord = Annotated[float, Field(ge=-10.0, le=10.0, description="metres")]


# ---------------------------------------------------------------- scene spectra, motion, flicker
class SpectrumTable(Spec):
    """A tabulated spectrum: strictly increasing wavelengths (nm) and values, plus optional lines."""

    wavelengths_nm: list[float] = Field(min_length=2, max_length=100000, description="strictly increasing, nm")
    values: list[float] = Field(min_length=2, max_length=100000, description="values at wavelengths_nm")

    @model_validator(mode="after")
    def _check(self):
        if len(self.values) != len(self.wavelengths_nm):
            raise ValueError("values and wavelengths_nm must have the same length")
        w = self.wavelengths_nm
        if any(b <= a for a, b in zip(w, w[1:])):
            raise ValueError("wavelengths_nm must be strictly increasing")
        if w[0] < 100 or w[-1] > 3000:
            raise ValueError("wavelengths_nm must lie in 100–3000 nm")
        return self


class SpectralLine(Spec):
    """A Dirac line: all its radiance at one wavelength (a laser, a sodium line)."""

    wavelength_nm: float = Field(ge=100.0, le=3000.0, description="nm")
    radiance_w_sr_m2: float = Field(ge=0.0, le=1e12, description="integrated radiance of the line, W·sr⁻¹·m⁻²")


class IlluminantSpectrum(Spec):
    """A CIE illuminant from colour-science (optionally times a reflectance), scaled to a luminance."""

    kind: Literal["illuminant"]
    name: str = Field("D65", description="colour-science illuminant name, e.g. D65, A, F2")
    reflectance: SpectrumTable | None = Field(
        None, description="reflectance factor table (0–1) multiplying the illuminant"
    )
    luminance_cd_m2: float = Field(100.0, gt=0.0, le=1e9, description="luminance of the resulting radiance, cd/m²")


class BlackbodySpectrum(Spec):
    """Planck radiator at a temperature, scaled to a luminance."""

    kind: Literal["blackbody"]
    temperature_k: float = Field(5500.0, ge=100.0, le=1e6, description="kelvin")
    luminance_cd_m2: float | None = Field(
        100.0, gt=0.0, le=1e12, description="luminance to scale to, cd/m²; null = absolute Planck radiance"
    )


class TableSpectrum(Spec):
    """Absolute spectral radiance table (W·sr⁻¹·m⁻²·nm⁻¹) and lines."""

    kind: Literal["table"]
    table: SpectrumTable | None = Field(None, description="continuous part, W·sr⁻¹·m⁻²·nm⁻¹")
    lines: list[SpectralLine] = Field(default_factory=list, max_length=1000)

    @model_validator(mode="after")
    def _some(self):
        if self.table is None and not self.lines:
            raise ValueError("give a table, lines, or both")
        if self.table is not None and min(self.table.values) < 0:
            raise ValueError("spectral radiance must be non-negative")
        return self


SpectrumSpec = Annotated[IlluminantSpectrum | BlackbodySpectrum | TableSpectrum, Field(discriminator="kind")]


class FlickerSpec(Spec):
    """Temporal modulation L(x, t) = L(x)·(1 + m sin(2πft + φ))."""

    frequency_hz: float = Field(gt=0.0, le=1e9, description="Hz")
    modulation: float = Field(1.0, ge=0.0, le=1.0, description="modulation depth m")
    phase_rad: float = Field(0.0, ge=-1e3, le=1e3, description="radians")


class SceneCommon(Spec):
    """Fields every analytic scene accepts: motion, flicker and a spectrum."""

    velocity_m_s: tuple[float, float] = Field((0.0, 0.0), description="translation of the content, m/s (scene plane)")
    angular_velocity_rad_s: float = Field(0.0, ge=-1e6, le=1e6, description="rotation rate, rad/s counter-clockwise")
    rotation_center_m: tuple[Coord, Coord] = Field((0.0, 0.0), description="centre of rotation, metres")
    flicker: FlickerSpec | None = None
    spectrum: SpectrumSpec | None = Field(
        None,
        description="spectral power distribution; when given, the scene's levels are dimensionless "
        "multipliers of it (null = grey: the levels are spectral radiance, flat over the band)",
    )


# ---------------------------------------------------------------- scenes
class UniformScene(SceneCommon):
    """Uniform field."""

    kind: Literal["uniform"]
    radiance: Radiance | None = Field(
        None, description="spectral radiance, W·sr⁻¹·m⁻²·nm⁻¹ (grey: flat over the band)" + _LEVEL
    )


class ZonePlateScene(SceneCommon):
    """L(x, y) = offset + amplitude·sin(k·(x² + y²)), centred on the sensor (scene plane)."""

    kind: Literal["zone_plate"]
    k: float = Field(3e9, ge=0.0, le=1e16, description="chirp rate in rad/m²; local frequency k·r/π cycles/m")
    amplitude: float | None = Field(None, ge=-1e12, le=1e12, description="W·sr⁻¹·m⁻²·nm⁻¹" + _LEVEL)
    offset: float | None = Field(None, ge=-1e12, le=1e12, description="W·sr⁻¹·m⁻²·nm⁻¹" + _LEVEL)


class CheckerboardScene(SceneCommon):
    """Checkerboard; the square with lower-left corner at phase_m has radiance `high`."""

    kind: Literal["checkerboard"]
    square_m: Length = Field(1e-5, description="side of one square, metres")
    phase_m: tuple[Coord, Coord] = Field(
        (0.0, 0.0), description="(x, y) of a bright square's lower-left corner, metres"
    )
    low: Radiance = Field(0.0, description="dark-square spectral radiance, W·sr⁻¹·m⁻²·nm⁻¹")
    high: Radiance | None = Field(
        None, description="bright-square spectral radiance, W·sr⁻¹·m⁻²·nm⁻¹; default twice the level" + _LEVEL
    )


class SlantedEdgeScene(SceneCommon):
    """Straight edge tilted clockwise from vertical; bright side to the right."""

    kind: Literal["slanted_edge"]
    angle_deg: float = Field(5.0, ge=-360.0, le=360.0, description="tilt from vertical, degrees clockwise")
    contrast: float = Field(0.5, ge=0.0, le=1.0, description="Michelson contrast (high − low)/(high + low)")
    mean_radiance: Radiance | None = Field(None, description="(high + low)/2, W·sr⁻¹·m⁻²·nm⁻¹" + _LEVEL)
    center_m: tuple[Coord, Coord] = Field((0.0, 0.0), description="a point on the edge (x, y), metres")


class GratingScene(SceneCommon):
    """Sinusoidal grating L = offset + amplitude·cos(2πf(x cos θ + y sin θ) + φ)."""

    kind: Literal["grating"]
    frequency_cycles_per_m: float = Field(1e5, ge=0.0, le=1e10, description="spatial frequency, cycles/m")
    angle_deg: float = Field(0.0, ge=-360.0, le=360.0, description="direction of the wave vector from +x, degrees")
    amplitude: float | None = Field(None, ge=-1e12, le=1e12, description="W·sr⁻¹·m⁻²·nm⁻¹" + _LEVEL)
    offset: float | None = Field(None, ge=-1e12, le=1e12, description="W·sr⁻¹·m⁻²·nm⁻¹" + _LEVEL)
    phase_rad: float = Field(0.0, ge=-1e3, le=1e3, description="radians")


#: built-in 3-D scenes (service.scenes3d.mitsuba_scene.BUILTINS; kept literal so the specs import no renderer)
MITSUBA_BUILTINS = ("cornell_box", "textured_plane", "sphere_envmap")


class MitsubaScene(Spec):
    """A three-dimensional scene rendered by Mitsuba 3 along the sensor's own rays (GET /v1/scenes).

    Exactly one of ``builtin``, ``scene_dict`` (a Mitsuba scene dictionary in JSON form) or ``xml``
    (Mitsuba 3 XML text).  Lengths are metres; emitted spectral radiance is W·sr⁻¹·m⁻²·nm⁻¹.  Files may
    only be named as service assets ("asset:<id>" from POST /v1/assets, or "builtin:<name>").
    """

    kind: Literal["mitsuba"]
    builtin: Literal[MITSUBA_BUILTINS] | None = Field(None, description="a built-in scene (GET /v1/scenes)")
    scene_dict: dict | None = Field(
        None,
        description='Mitsuba scene dictionary in JSON: objects {"type": plugin, ...}, transforms '
        '{"type": "transform", "ops": [{"translate": [x, y, z]}, {"rotate": '
        '{"axis": [x, y, z], "angle": deg}}, {"scale": s}, {"lookat": {...}}, '
        '{"matrix": [[4 × 4]]}]} applied in order, metres',
    )
    xml: str | None = Field(
        None,
        description="Mitsuba 3 XML scene text (no DOCTYPE, entities or <include>); at most 4 MiB of UTF-8 "
        "(413 beyond, GET /v1/scenes lists the limits)",
    )
    max_depth: int | None = Field(
        None, ge=1, le=64, description="longest light path (Mitsuba max_depth; default: the scene's, else 8)"
    )

    @model_validator(mode="after")
    def _one_source(self):
        given = [n for n in ("builtin", "scene_dict", "xml") if getattr(self, n) is not None]
        if len(given) != 1:
            raise ValueError(
                "give exactly one of builtin, scene_dict or xml" + (f" (got {', '.join(given)})" if given else "")
            )
        return self


SceneSpec = Annotated[
    UniformScene
    | ZonePlateScene
    | CheckerboardScene
    | SlantedEdgeScene
    | GratingScene
    | DisplayScene
    | MitsubaScene
    | ImageScene
    | ColorCheckerScene,
    Field(discriminator="kind"),
]


Coord3 = tuple[
    Annotated[float, Field(ge=-1e6, le=1e6)],
    Annotated[float, Field(ge=-1e6, le=1e6)],
    Annotated[float, Field(ge=-1e6, le=1e6)],
]


class CameraSpec(Spec):
    """Camera pose in a 3-D scene, world coordinates in metres: the pupil centre ``origin`` looks at
    ``target`` with ``up`` towards the top of the capture (the optics give the field of view)."""

    origin: Coord3 = Field(description="pupil centre, metres")
    target: Coord3 = Field(description="a point on the optical axis, metres")
    up: Coord3 = Field(
        (0.0, 1.0, 0.0), description="direction towards the top of the image (not parallel to target − origin)"
    )

    @model_validator(mode="after")
    def _geometry(self):
        f = [t - o for t, o in zip(self.target, self.origin)]
        n = sum(c * c for c in f) ** 0.5
        if not n > 0:
            raise ValueError("target must differ from origin")
        u = self.up
        cross = (f[1] * u[2] - f[2] * u[1], f[2] * u[0] - f[0] * u[2], f[0] * u[1] - f[1] * u[0])
        if sum(c * c for c in cross) ** 0.5 <= 1e-9 * n * max(1e-300, sum(c * c for c in u) ** 0.5):
            raise ValueError("up must not be parallel to target − origin")
        return self


# ---------------------------------------------------------------- optics and shutter
class PinholeOptics(Spec):
    """A pinhole camera: one ray per sensor point, throughput πa²/(f² + a²)·cos⁴θ (exact projected solid angle)."""

    kind: Literal["pinhole"]
    focal_length_m: float = Field(
        0.05, ge=MIN_FOCAL_LENGTH_M, le=10.0, description="pinhole-to-sensor distance, metres (≥ 1 µm)"
    )
    f_number: float = Field(8.0, ge=0.5, le=1000.0, description="focal length / pinhole diameter")
    scene_distance_m: float = Field(
        1.0, ge=MIN_FOCAL_LENGTH_M, le=1e6, description="distance of the scene plane, metres"
    )
    diffraction: bool = Field(False, description="apply the Airy PSF of the f-number at each wavelength")


class ThinLensOptics(Spec):
    """A thin lens: pupil sampled, so defocus and cos⁴ fall-off emerge from the integral."""

    kind: Literal["thin_lens"]
    focal_length_m: float = Field(0.05, ge=MIN_FOCAL_LENGTH_M, le=10.0, description="metres (≥ 1 µm)")
    f_number: float = Field(2.8, ge=0.5, le=1000.0, description="focal length / entrance pupil diameter")
    focus_distance_m: float | Literal["infinity"] | None = Field(
        None, description='metres, or "infinity"; null = the scene distance (the scene plane in focus)'
    )
    scene_distance_m: float = Field(
        1.0, ge=MIN_FOCAL_LENGTH_M, le=1e9, description="distance of the scene plane, metres"
    )
    diffraction: bool = Field(False, description="apply the Airy PSF of the working f-number at each wavelength")

    @model_validator(mode="after")
    def _focus(self):
        f = self.focus_distance_m
        if isinstance(f, float) and not (0.0 < f <= 1e9):
            raise ValueError("focus_distance_m must be in (0, 1e9] metres")
        if (self.scene_distance_m if f is None else f) != "infinity" and (
            (self.scene_distance_m if f is None else f) <= self.focal_length_m
        ):
            raise ValueError(
                "focus_distance_m must exceed focal_length_m (a real image)"
                if f is not None
                else "the scene plane (focused on by default) must lie beyond focal_length_m; "
                'give focus_distance_m ("infinity" or metres)'
            )
        return self


OpticsSpec = Annotated[PinholeOptics | ThinLensOptics, Field(discriminator="kind")]


class ShutterSpec(Spec):
    """S(t): a trapezoid opening over exposure_s; rolling shutters delay each row."""

    open_s: float = Field(0.0, ge=0.0, le=3600.0, description="opening ramp duration, seconds")
    close_s: float = Field(0.0, ge=0.0, le=3600.0, description="closing ramp duration, seconds")
    line_delay_s: float = Field(0.0, ge=0.0, le=1.0, description="rolling-shutter delay per row, seconds (0 = global)")


# ---------------------------------------------------------------- sampling
class SamplingSpec(Spec):
    """How the photosite integral is estimated."""

    sampler: Literal[SAMPLER_NAMES] = Field("jittered", description="sample pattern within each photosite")
    samples_per_pixel: int = Field(16, ge=1, le=1 << 20, description="samples per photosite (all replicates together)")
    seed: int = Field(0, ge=0, le=2**63 - 1, description="random seed; same request + seed → same bytes")
    replicates: int | None = Field(
        None,
        ge=1,
        le=1 << 20,
        description="independent replicates the samples are split into for the standard error "
        "(default: 4 where samples_per_pixel allows; random: every sample)",
    )
    method: Literal["auto", "monte_carlo", "exact"] = Field(
        "auto",
        description="auto: the planner uses closed forms where they exist; monte_carlo: always sample; "
        "exact: demand the closed form (422 if none)",
    )
    planner: bool = Field(
        True,
        description="drop or integrate exactly the dimensions the scene does not need; "
        "false samples every dimension (the reference)",
    )
    target_rel_error: float | None = Field(
        None,
        gt=0.0,
        le=1.0,
        description="adaptive: keep sampling a photosite until its std_error ≤ "
        "target × |estimate| (rounds of samples_per_pixel)",
    )
    max_samples_per_pixel: int = Field(
        1024, ge=1, le=1 << 20, description="cap on samples per photosite when target_rel_error is set"
    )

    @model_validator(mode="after")
    def _replicates(self):
        if self.replicates is not None and self.samples_per_pixel % self.replicates:
            raise ValueError("replicates must divide samples_per_pixel")
        return self


OutputQuantity = Literal[
    "filtered_radiance",
    "photons",
    "electrons",
    "collected_electrons",
    "dn",
    "rendered",
    "isomerizations",
    "noisy_isomerizations",
]


# ---------------------------------------------------------------- requests
def _sensor_kind(value) -> str:
    """``kind`` of a sensor spec; a preset without ``kind`` is a CCD."""
    if isinstance(value, dict):
        return value.get("kind", "ccd")
    return getattr(value, "kind", "ccd")


SensorSpec = Annotated[
    Annotated[CCDSensor, Tag("ccd")] | Annotated[RetinaSensor, Tag("retina")], Discriminator(_sensor_kind)
]


class CaptureRequest(Spec):
    """A simulated capture: a scene imaged by a sensor."""

    scene: SceneSpec
    sensor: SensorSpec
    optics: OpticsSpec | None = Field(
        None,
        description="null: contact imaging (scene plane = sensor plane); "
        "a 3-D scene (kind mitsuba) needs pinhole or thin_lens",
    )
    camera: CameraSpec | None = Field(
        None, description="3-D scenes only: camera pose in metres (null: the scene's own camera)"
    )
    exposure_s: float = Field(
        0.005,
        ge=MIN_EXPOSURE_S,
        le=3600.0,
        description="exposure (integration) time, seconds (≥ 1 ns); the default 5 ms keeps the default sensor (20 000 "
        "e⁻ well) below full well on the default scenes (≈ 100 cd/m², peaks 200 cd/m²)",
    )
    shutter: ShutterSpec = Field(default_factory=ShutterSpec)
    sampling: SamplingSpec = Field(default_factory=SamplingSpec)
    output_quantity: OutputQuantity = Field(
        "filtered_radiance",
        description="which quantity to return; rendered: a picture through the camera pipeline (a CCD; see pipeline)",
    )
    pipeline: PipelineSpec | None = Field(
        None,
        description="camera pipeline to a picture (demosaic, white balance, colour correction, output space); "
        'given without output_quantity it implies output_quantity "rendered"',
    )

    @model_serializer(mode="wrap")
    def _without_absent_pipeline(self, handler):
        # an absent pipeline is left out of dumps, so requests without one keep the bytes (EXR headers) they had
        data = handler(self)
        if isinstance(data, dict) and data.get("pipeline", 0) is None:
            del data["pipeline"]
        return data


class DisplayRequest(DisplayRequestFields):
    """A displayed image: pixel values reconstructed into a continuous emitted image (fields in
    display_models.spec.DisplayRequestFields: image, display, oversampling, margin_pixels, motion_px_per_s,
    tracking_px_per_s, time_slices_s, spectral_wavelengths_nm)."""

    sampling: SamplingSpec = Field(default_factory=SamplingSpec)


# ---------------------------------------------------------------- cone mosaics on their own
# a retina sensor definition with the highest periodogram frequency (the schema keeps RetinaSensor's docs)
class MosaicRequest(RetinaSensor):
    kind: Literal["retina"] = "retina"
    f_max: int | None = Field(
        None, ge=1, le=4096, description="highest periodogram frequency, cycles per mosaic extent"
    )


# ---------------------------------------------------------------- sample patterns
class PatternRequest(Spec):
    """One sample pattern over the unit square and its periodogram."""

    sampler: Literal[SAMPLER_NAMES] = Field("jittered", description="sampler name")
    grid: tuple[int, int] | None = Field(
        None, description="[n_x, n_y] strata (grid, jittered, multijittered); other samplers: N = n_x·n_y points"
    )
    count: int | None = Field(None, ge=1, description="number of points (poisson_disk: a target, the set is maximal)")
    radius: float | None = Field(None, gt=0.0, description="poisson_disk only: minimum distance, units of the side")
    seed: int = Field(0, ge=0, le=2**63 - 1, description="random seed")
    method: Literal[METHODS] = Field(
        "cells", description="poisson_disk generator: cells (default), parallel, bridson or dart"
    )
    f_max: int | None = Field(
        None,
        ge=1,
        description="highest frequency of the periodogram, cycles per unit "
        "length (default ⌈2√N⌉ = 4 × the mean-spacing Nyquist)",
    )
    include_points: bool = Field(True, description="return the points (set false for the spectrum only)")

    @model_validator(mode="after")
    def _one_size(self):
        if sum(v is not None for v in (self.grid, self.count, self.radius)) != 1:
            raise ValueError("give exactly one of grid, count and radius")
        return self


# ---------------------------------------------------------------- aliasing of a zone plate
class ZonePlateSpec(Spec):
    """sin(k((x − c_x)² + (y − c_y)²)) centred on the sample grid; exactly one of k and relative_frequency."""

    k: float | None = Field(None, ge=0.0, le=1e16, description="chirp rate, rad/m² (with pitch_m)")
    pitch_m: float = Field(
        5e-6, ge=MIN_LENGTH_M, le=1.0, description="sample spacing, metres (converts k to rad/sample²)"
    )
    relative_frequency: float | None = Field(
        None,
        ge=0.0,
        le=64.0,
        description="local frequency at the middle of the nearer edge, in units of the sampling Nyquist frequency",
    )
    amplitude: float = Field(1.0, ge=-1e12, le=1e12, description="signal units")

    @model_validator(mode="after")
    def _one(self):
        if (self.k is None) == (self.relative_frequency is None):
            raise ValueError("give exactly one of k and relative_frequency")
        return self


# a reconstruction filter by name, with its parameters
class FilterSpec(Spec):
    name: str = Field("kaiser_sinc", description="a name of GET /v1/filters")
    params: dict[str, float] = Field(default_factory=dict, description="filter parameters (lengths in samples)")


# the zone plate sampled on sample_grid and reconstructed on output_grid with filter
class AliasingRequest(Spec):
    zone_plate: ZonePlateSpec = Field(default_factory=lambda: ZonePlateSpec(relative_frequency=2.0))
    sample_grid: tuple[int, int] = Field((128, 128), description="[n_x, n_y] samples")
    output_grid: tuple[int, int] = Field((512, 512), description="[M_x, M_y] reconstruction points (integer multiple)")
    filter: FilterSpec = Field(default_factory=lambda: FilterSpec(name="kaiser_sinc", params={"half_width": 15.0}))
    images: bool = Field(True, description="return the images as JSON arrays")
