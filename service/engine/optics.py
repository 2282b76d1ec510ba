"""Optics: how a point on the sensor sees the scene (the solid-angle dimension).

Three models, all mapping sensor-plane points (metres) and, where there is a pupil,
pupil samples to scene-plane points and a geometric weight:

- :class:`Contact` — no optics: the scene plane is the sensor plane; the photosite
  collects from a cone of projected solid angle G = π/(1 + 4N²) sr (EMVA 1288).
- :class:`Pinhole` — an infinitesimal pupil of f-number N at distance f from the sensor:
  each sensor point sees one scene point; throughput π a²/f² · cos⁴θ (a = f/2N).
- :class:`ThinLens` — a thin lens of focal length f and f-number N focused at distance
  s_o, the sensor at s_i = 1/(1/f − 1/s_o).  Pupil points are sampled uniformly on the
  lens disk of radius a = f/(2N); the ray from the sensor point p through the lens point
  ℓ has cos θ = s_i/|p − ℓ|, and the irradiance is ∫ L cos⁴θ / s_i² dA_lens, so cos⁴
  fall-off and defocus blur emerge from the integral.

Image orientation: captures are presented upright (the optical inversion is undone, as
camera readouts do), so scene x right / y up maps to sensor x right / y up; a point in
focus at sensor position p images the scene point p·d/s_i.

Weights are normalised by the on-axis throughput G₀ (sr), so a uniform scene of radiance L
gives filtered radiance L at the optical axis and L·(relative illumination) off axis.

References
----------
European Machine Vision Association (2021). EMVA Standard 1288: Standard for Characterization of Image
Sensors and Cameras, Release 4.0 Linear. https://www.emva.org/standards-technology/emva-1288/

Shirley, P. & Chiu, K. (1997). A low distortion map between disk and square. *Journal of Graphics
Tools*, 2(3), 45–52. https://doi.org/10.1080/10867651.1997.10487479

Modest, M. F. (2013). *Radiative Heat Transfer*, 3rd ed., Appendix D (configuration factors). Academic
Press. https://doi.org/10.1016/C2010-0-65874-3

Born, M. & Wolf, E. (1999). *Principles of Optics*, 7th ed.
Cambridge University Press. https://doi.org/10.1017/CBO9781139644181
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = ["CameraPose", "Contact", "Pinhole", "ThinLens", "concentric_disk", "disk_irradiance_factor"]


def concentric_disk(u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Shirley–Chiu concentric map of the unit square to the unit disk (area-preserving).

    Returns (x, y) on the unit disk; uniform u, v give uniform points (pdf 1/π).
    """
    a = 2.0 * u - 1.0
    b = 2.0 * v - 1.0
    big = np.abs(a) > np.abs(b)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.where(big, a, b)
        phi = np.where(big, (math.pi / 4) * (b / a), math.pi / 2 - (math.pi / 4) * (a / b))
    phi = np.where((a == 0) & (b == 0), 0.0, phi)
    return r * np.cos(phi), r * np.sin(phi)


def disk_irradiance_factor(h: npt.ArrayLike, s: float, a: float) -> np.ndarray:
    """Exact ∫_disk cos θ_s cos θ_l / r² dA for a disk of radius a parallel to, and at distance s from,
    a point offset h from the disk's axis (all metres): the configuration factor × π of a disk to a parallel
    element (Modest 2013, Appendix D, differential element to parallel coaxial-offset disk),
    (π/2)·[1 − (s² + h² − a²)/sqrt((s² + h² + a²)² − 4h²a²)], in steradians.
    """
    h = np.asarray(h, dtype=np.float64)
    num = s * s + h * h - a * a
    den = np.sqrt((s * s + h * h + a * a) ** 2 - 4.0 * h * h * a * a)
    out: np.ndarray = 0.5 * math.pi * (1.0 - num / den)
    return out


@dataclass(frozen=True)
class Contact:
    """No optics: contact imaging with a collection cone of f-number N (None: hemisphere)."""

    f_number: float | None = 2.8
    has_pupil = False
    kind = "contact"

    @property
    def throughput_sr(self) -> float:
        """Projected solid angle G₀ = π/(1 + 4N²) sr (π for the hemisphere)."""
        if self.f_number is None:
            return math.pi
        return math.pi / (1.0 + 4.0 * self.f_number**2)

    def map(
        self, xs: np.ndarray, ys: np.ndarray, u_pupil: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, None]:
        """Scene points and relative weights for sensor points (identity, weight None = 1)."""
        return xs, ys, None

    def airy_f_number(self) -> float | None:
        """The collection cone's f-number (None: the hemisphere)."""
        return self.f_number


@dataclass(frozen=True)
class ThinLens:
    """Thin lens: focal length (m), f-number, focus distance (m; inf = infinity), scene distance (m)."""

    focal_length_m: float
    f_number: float
    focus_distance_m: float
    scene_distance_m: float
    kind = "thin_lens"
    has_pupil = True

    @property
    def image_distance_m(self) -> float:
        """s_i = 1/(1/f − 1/s_o), the lens-to-sensor distance (m)."""
        if math.isinf(self.focus_distance_m):
            return self.focal_length_m
        return 1.0 / (1.0 / self.focal_length_m - 1.0 / self.focus_distance_m)

    @property
    def pupil_radius_m(self) -> float:
        """a = f/(2N), metres."""
        return 0.5 * self.focal_length_m / self.f_number

    @property
    def throughput_sr(self) -> float:
        """On-axis ∫ cos⁴θ/s_i² dA_lens = π a²/(s_i² + a²) = π sin²θ_max (sr)."""
        a, si = self.pupil_radius_m, self.image_distance_m
        return math.pi * a * a / (si * si + a * a)

    @property
    def magnification(self) -> float:
        """Lateral magnification m = image size / object size = s_i/d of the scene plane at distance d along
        the chief rays (dimensionless; < 1 for a camera, and s_i/s_o = f/(s_o − f) when the scene is in
        focus); captures are presented upright, so it is reported positive."""
        return self.image_distance_m / self.scene_distance_m

    @property
    def scene_per_sensor(self) -> float:
        """Scene-plane metres per sensor metre along the chief rays, 1/magnification = d/s_i."""
        return self.scene_distance_m / self.image_distance_m

    def blur_diameter_m(self) -> float:
        """Geometric defocus blur-circle diameter on the sensor (m): 2a·|s_i − s_d|/s_d, s_d the scene plane's
        image distance."""
        a, si = self.pupil_radius_m, self.image_distance_m
        d = self.scene_distance_m
        if math.isinf(self.focus_distance_m):
            return 2 * a * si / d
        s_img = 1.0 / (1.0 / self.focal_length_m - 1.0 / d)  # image distance of the scene plane
        return 2 * a * abs(si - s_img) / s_img

    def map(
        self, xs: np.ndarray, ys: np.ndarray, u_pupil: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Scene points (metres on the scene plane, upright) and weights cos⁴θ·πa²/s_i² / G₀ for sensor points
        (m) and pupil samples ``u_pupil`` (..., 2) in [0, 1)² (required: ValueError without)."""
        if u_pupil is None:
            raise ValueError("a thin lens maps through pupil samples: u_pupil is required")
        a, si, d = self.pupil_radius_m, self.image_distance_m, self.scene_distance_m
        lx, ly = concentric_disk(u_pupil[..., 0], u_pupil[..., 1])
        lx *= a
        ly *= a
        # physical sensor point is (−xs, −ys) (inverted image); ray from it through the lens point
        px, py = -xs, -ys
        dx, dy = lx - px, ly - py
        r2 = dx * dx + dy * dy + si * si
        cos4 = (si * si / r2) ** 2
        w = cos4 * (math.pi * a * a / (si * si)) / self.throughput_sr
        if math.isinf(self.focus_distance_m):
            # parallel to the chief ray after the lens
            qx = lx + (-px / si) * d
            qy = ly + (-py / si) * d
        else:
            so = self.focus_distance_m
            fx, fy = -px * so / si, -py * so / si  # conjugate point on the focus plane
            t = d / so
            qx = lx + (fx - lx) * t
            qy = ly + (fy - ly) * t
        # present upright: scene coordinates with the same handedness as the sensor's
        return qx, qy, w

    def rays(
        self, xs: np.ndarray, ys: np.ndarray, u_pupil: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rays leaving the lens in camera coordinates (metres; x right, y up as presented, z forward).

        The sensor point (xs, ys) (upright presentation; physically at (−xs, −ys, −s_i)) and the lens
        point ℓ = a·concentric(u_pupil) give the refracted ray from (ℓx, ℓy, 0) towards the conjugate
        point (xs·s_o/s_i, ys·s_o/s_i, s_o) on the focus plane, or parallel to the chief ray
        (xs, ys, s_i) when focused at infinity.  Returns (origins (..., 3), unit directions (..., 3),
        weights): the same cos⁴θ·πa²/s_i² / G₀ as :meth:`map`, which this ray meets on the plane
        z = scene_distance_m.  ``u_pupil`` is required (ValueError without).
        """
        if u_pupil is None:
            raise ValueError("a thin lens traces rays through pupil samples: u_pupil is required")
        a, si = self.pupil_radius_m, self.image_distance_m
        lx, ly = concentric_disk(u_pupil[..., 0], u_pupil[..., 1])
        lx = lx * a
        ly = ly * a
        dx, dy = lx + xs, ly + ys  # from the physical sensor point (−xs, −ys, −s_i) to the lens point
        r2 = dx * dx + dy * dy + si * si
        w = (si * si / r2) ** 2 * (math.pi * a * a / (si * si)) / self.throughput_sr
        if math.isinf(self.focus_distance_m):
            d = np.stack(np.broadcast_arrays(xs, ys, np.full(np.shape(xs), si)), axis=-1)
        else:
            so = self.focus_distance_m
            d = np.stack(
                np.broadcast_arrays(xs * (so / si) - lx, ys * (so / si) - ly, np.full(np.shape(lx), so)), axis=-1
            )
        d = d / np.linalg.norm(d, axis=-1, keepdims=True)
        o = np.stack(np.broadcast_arrays(lx, ly, np.zeros(np.shape(lx))), axis=-1)
        return o, d, w

    def airy_f_number(self) -> float:
        """Working f-number s_i/(2a) for the Airy pattern."""
        return self.image_distance_m / (2 * self.pupil_radius_m)


@dataclass(frozen=True)
class Pinhole:
    """Pinhole of f-number N at distance f from the sensor; scene plane at distance d."""

    focal_length_m: float
    f_number: float
    scene_distance_m: float
    kind = "pinhole"
    has_pupil = False

    @property
    def image_distance_m(self) -> float:
        """Pinhole-to-sensor distance f, metres."""
        return self.focal_length_m

    @property
    def pupil_radius_m(self) -> float:
        """a = f/(2N), metres."""
        return 0.5 * self.focal_length_m / self.f_number

    @property
    def throughput_sr(self) -> float:
        """On-axis projected solid angle of the pinhole disk (radius a at distance f), exactly:
        ∫ cos θ dω = π sin²θ_max = π a²/(f² + a²) = π/(1 + 4N²) sr, as for the thin lens.  (π a²/f² is its
        small-aperture limit: twice too large at f/0.5.)"""
        a, f = self.pupil_radius_m, self.focal_length_m
        return math.pi * a * a / (f * f + a * a)

    @property
    def magnification(self) -> float:
        """Lateral magnification m = image size / object size = f/d (dimensionless; < 1 for a camera)."""
        return self.focal_length_m / self.scene_distance_m

    @property
    def scene_per_sensor(self) -> float:
        """Scene-plane metres per sensor metre, 1/magnification = d/f."""
        return self.scene_distance_m / self.focal_length_m

    def map(
        self, xs: np.ndarray, ys: np.ndarray, u_pupil: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Scene points (m) of the chief rays and their weights cos⁴θ (relative to on-axis)."""
        f, d = self.focal_length_m, self.scene_distance_m
        r2 = xs * xs + ys * ys + f * f
        w = (f * f / r2) ** 2  # cos⁴θ of the chief ray, relative to on-axis
        return xs * (d / f), ys * (d / f), w

    def rays(
        self, xs: np.ndarray, ys: np.ndarray, u_pupil: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Chief rays through the pinhole in camera coordinates (metres; x right, y up as presented,
        z forward): origin 0, unit direction ∝ (xs, ys, f), weight cos⁴θ (as :meth:`map`)."""
        f = self.focal_length_m
        r2 = xs * xs + ys * ys + f * f
        w = (f * f / r2) ** 2
        d = np.stack(np.broadcast_arrays(xs, ys, np.full(np.shape(xs), f)), axis=-1) / np.sqrt(r2)[..., None]
        return np.zeros_like(d), d, w

    def airy_f_number(self) -> float:
        """The pinhole's f-number."""
        return self.f_number


@dataclass(frozen=True)
class CameraPose:
    """Where a camera stands in a 3-D scene: ``origin`` (the pupil centre), ``target`` and ``up``, metres
    in world coordinates.  Camera coordinates are x right, y up (as the capture is presented) and z
    forward (towards ``target``); ``up`` need only not be parallel to the view direction."""

    origin: tuple[float, float, float]
    target: tuple[float, float, float]
    up: tuple[float, float, float] = (0.0, 1.0, 0.0)

    def basis(self) -> np.ndarray:
        """3 × 3 matrix whose columns are the world directions of camera x (right), y (up), z (forward)."""
        o, t, up = (np.asarray(v, dtype=np.float64) for v in (self.origin, self.target, self.up))
        fwd = t - o
        n = np.linalg.norm(fwd)
        if not n > 0:
            raise ValueError("camera target coincides with its origin")
        fwd /= n
        right = np.cross(fwd, up)
        n = np.linalg.norm(right)
        if not n > 1e-9 * max(1.0, float(np.linalg.norm(up))):
            raise ValueError("camera up is parallel to the view direction")
        right /= n
        return np.stack([right, np.cross(right, fwd), fwd], axis=1)

    def to_world(self, origins: npt.ArrayLike, directions: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
        """Camera-coordinate ray origins (metres) and directions (..., 3) to world coordinates."""
        m = self.basis()
        return np.asarray(origins) @ m.T + np.asarray(self.origin, dtype=np.float64), np.asarray(directions) @ m.T
