"""The duck-typed interfaces of the imager integral, as structural types (:class:`typing.Protocol`).

The imaging planner (:mod:`service.engine.imaging`) and the integrator (:mod:`service.engine.integrator`)
never ask for a base class: any object with the members below is a scene, a photosite set, an optics
model, a sampler or a point-spread function.  The protocols name only the members those two modules (and
the application layer above them) actually use; the concrete classes live in :mod:`service.engine.scenes`,
:mod:`service.engine.photosites`, :mod:`service.engine.optics`, :mod:`service.engine.samplers`,
:mod:`service.engine.imaging` (``AiryPSF``), :mod:`sensor_models.retina` (``WestheimerPSF``),
:mod:`display_models.emission` (``DisplayEmission``) and :mod:`service.scenes3d` (``RayScene``).

Units: positions in metres (sensor or scene plane, x right, y up), times in seconds, wavelengths in nm,
spectral radiance in W·sr⁻¹·m⁻²·nm⁻¹, solid angles in sr.

References
----------
Levkivskyi, I., Lehtosalo, J. & Langa, Ł. (2017). PEP 544 — Protocols: Structural subtyping (static duck
typing). Python Enhancement Proposals. https://peps.python.org/pep-0544/
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Protocol, TypeAlias

import numpy as np

__all__ = [
    "Aperture",
    "Camera",
    "Integrand",
    "Optics",
    "PSF",
    "Photosites",
    "RayOptics",
    "RayScene",
    "Sampler",
    "Scene",
]

#: The integrand of :func:`service.engine.integrator.integrate_function`: (photosite indices (k,), canonical
#: samples u (k, R, m, dims)) → values (k, R, m) or (k, R, m, channels).
Integrand: TypeAlias = Callable[[np.ndarray, np.ndarray], np.ndarray]


class Scene(Protocol):
    """A vectorised radiance oracle on the scene plane (:class:`service.engine.scenes.Scene` and wrappers)."""

    @property
    def varies_in(self) -> frozenset[str]:
        """The dimensions among ``"time"``, ``"direction"``, ``"wavelength"`` the radiance depends on."""
        ...

    @property
    def channels(self) -> int:
        """Values per point returned by :meth:`radiance` (1, or the size of a spectral basis)."""
        ...

    def radiance(
        self,
        x: np.ndarray,
        y: np.ndarray,
        t: np.ndarray | float | None = None,
        wavelength_nm: np.ndarray | None = None,
        direction: np.ndarray | None = None,
    ) -> np.ndarray:
        """Spectral radiance (W·sr⁻¹·m⁻²·nm⁻¹, or basis coefficients) at points x, y (m), times t (s)."""
        ...

    def radiance_range(self) -> tuple[float, float]:
        """(min, max) of the radiance (a bound or a scale)."""
        ...

    def box_mean(self, x0: np.ndarray, x1: np.ndarray, y0: np.ndarray, y1: np.ndarray) -> np.ndarray | None:
        """Exact mean radiance over rectangles [x0, x1] × [y0, y1] (m); None where there is no closed form."""
        ...

    def max_frequency_cycles_per_m(self, half_extent_m: tuple[float, float]) -> float | None:
        """Highest local spatial frequency (cycles/m) within |x|, |y| ≤ half extents (m); None if unbounded."""
        ...


class Camera(Protocol):
    """A camera pose in a 3-D scene (:class:`service.engine.optics.CameraPose`)."""

    def to_world(self, origins: np.ndarray, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Camera-coordinate ray origins (m) and directions (..., 3) in world coordinates."""
        ...


class RayScene(Scene, Protocol):
    """A scene sampled along rays instead of scene-plane points (``needs_rays``; a 3-D Mitsuba scene)."""

    @property
    def needs_rays(self) -> bool: ...

    @property
    def camera(self) -> Camera: ...

    def ray_radiance(
        self,
        origins: np.ndarray,
        directions: np.ndarray,
        t: np.ndarray | None,
        wavelength_nm: np.ndarray,
        ray_ids: np.ndarray | None = None,
        seeds: np.ndarray | None = None,
    ) -> np.ndarray:
        """Spectral radiance (N, 4), W·sr⁻¹·m⁻²·nm⁻¹, along world rays (N, 3) at 4 wavelengths per ray (nm)."""
        ...


class Aperture(Protocol):
    """A photosite's aperture P(x) (:class:`service.engine.photosites.BoxAperture` and the others)."""

    def sample(
        self, u: np.ndarray, v: np.ndarray, idx: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Offsets (dx, dy) in metres from the photosite centre for canonical u, v ∈ [0, 1), and the weight
        P/pdf (None where it is constant)."""
        ...

    def area_at(self, idx: np.ndarray) -> np.ndarray:
        """∫P dA (m²) of photosites ``idx``."""
        ...

    def max_radius_m(self) -> float:
        """Radius (m) of a disk containing the support."""
        ...


class Photosites(Protocol):
    """Where an imager samples (:class:`service.engine.photosites.GridPhotosites`, ``PointPhotosites``)."""

    @property
    def count(self) -> int: ...

    @property
    def aperture(self) -> Aperture: ...

    def centres_at(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Centres (x_m, y_m) of photosites ``idx`` (m)."""
        ...

    def class_at(self, idx: np.ndarray) -> np.ndarray:
        """Spectral class index (int32) of photosites ``idx``."""
        ...

    def rows_at(self, idx: np.ndarray) -> np.ndarray:
        """Readout row (int64) of photosites ``idx``, for rolling shutters."""
        ...

    def spectral_class(self, first: int, count: int) -> np.ndarray:
        """Spectral class index of photosites ``first .. first + count − 1``."""
        ...


class Optics(Protocol):
    """How a sensor point sees the scene (:class:`service.engine.optics.Contact`, ``Pinhole``, ``ThinLens``)."""

    @property
    def kind(self) -> str: ...

    @property
    def has_pupil(self) -> bool:
        """True when a pupil is sampled (two more canonical dimensions)."""
        ...

    @property
    def f_number(self) -> float | None: ...

    @property
    def throughput_sr(self) -> float:
        """On-axis throughput G₀ (sr)."""
        ...

    def map(
        self, xs: np.ndarray, ys: np.ndarray, u_pupil: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Scene-plane points (m) and weights relative to G₀ (None = 1) for sensor points (m)."""
        ...

    def airy_f_number(self) -> float | None:
        """Working f-number of the Airy pattern (None for contact imaging into the hemisphere)."""
        ...


class RayOptics(Optics, Protocol):
    """Optics that generate camera rays (``Pinhole``, ``ThinLens``) for scenes sampled along rays."""

    def rays(
        self, xs: np.ndarray, ys: np.ndarray, u_pupil: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ray origins (..., 3) m, unit directions (..., 3) and weights, in camera coordinates."""
        ...


class Sampler(Protocol):
    """Canonical samples per photosite (:mod:`service.engine.samplers`)."""

    @property
    def name(self) -> str: ...

    @property
    def deterministic(self) -> bool:
        """True for the grid: replicate spread is then an error indication, not a statistical error."""
        ...

    def default_replicates(self, n: int) -> int:
        """Replicates used for n samples per photosite when the request does not say."""
        ...

    def samples(
        self,
        first: int,
        count: int,
        per_replicate: int,
        replicates: int,
        dims: int,
        seed: int,
        replicate_range: tuple[int, int] | None = None,
    ) -> np.ndarray:
        """u ∈ [0, 1)^dims of shape (count, replicates, per_replicate, dims) for photosites first .. first+count−1
        (any ``first``); with ``replicate_range`` = (r0, r1) only replicates r0..r1−1, exactly ``[:, r0:r1]``."""
        ...


class PSF(Protocol):
    """A point-spread function added to the sensor position (``AiryPSF``, ``WestheimerPSF``)."""

    @property
    def needs_wavelength(self) -> bool:
        """True if :meth:`offsets` depends on the wavelength."""
        ...

    @property
    def description(self) -> str: ...

    def offsets(
        self, u1: np.ndarray, u2: np.ndarray, wavelength_nm: np.ndarray | None, f_number: float | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Offsets (dx, dy) in metres on the sensor for canonical u1, u2."""
        ...


if TYPE_CHECKING:  # static conformance: mypy checks that the engine's classes satisfy these protocols
    from service.engine import imaging, optics, photosites, samplers, scenes

    def _conformance(
        contact: optics.Contact,
        pinhole: optics.Pinhole,
        lens: optics.ThinLens,
        pose: optics.CameraPose,
        grid: photosites.GridPhotosites,
        points: photosites.PointPhotosites,
        box: photosites.BoxAperture,
        disk: photosites.DiskAperture,
        gauss: photosites.GaussianAperture,
        scene: scenes.Scene,
        zone_plate: scenes.ZonePlate,
        moving: scenes.Moving,
        spectral: scenes.Spectral,
        sampler: samplers.Sampler,
        sobol: samplers.OwenSobolSampler,
        airy: imaging.AiryPSF,
    ) -> None:
        _optics: list[Optics] = [contact, pinhole, lens]
        _ray_optics: list[RayOptics] = [pinhole, lens]
        _camera: Camera = pose
        _photosites: list[Photosites] = [grid, points]
        _apertures: list[Aperture] = [box, disk, gauss]
        _scenes: list[Scene] = [scene, zone_plate, moving, spectral]
        _samplers: list[Sampler] = [sampler, sobol]
        _psf: PSF = airy
