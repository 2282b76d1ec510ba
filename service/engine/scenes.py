"""Scenes: radiance oracles on the scene plane.

Coordinates are metres from the sensor centre (x right, y up); with contact imaging
(no optics) the scene plane is the sensor plane.  ``radiance`` returns spectral
radiance in W·sr⁻¹·m⁻²·nm⁻¹.  A *grey* scene (one that does not declare
``"wavelength"`` in ``varies_in``) has the same spectral radiance at every
wavelength of the sensor's band.

Every scene declares which of ``time``, ``direction`` and ``wavelength`` it varies
in, a bound on its local spatial frequency, its radiance range, and where one exists
an exact mean over axis-aligned rectangles (``box_mean``), the closed form of the
integral of a box aperture over it.  Any object with these members is a scene
(:class:`service.engine.protocols.Scene`); :class:`Scene` is a convenient base.

Test scenes: the zone plate sin(k r²), whose local frequency grows linearly with radius, the classic
aliasing test image (Glassner 1995), with its box integral in Fresnel integrals (Abramowitz & Stegun
1964, §7.3); the slanted edge of ISO 12233's e-SFR; checkerboards and sinusoidal gratings.

References
----------
Glassner, A. S. (1995). *Principles of Digital Image Synthesis*. Morgan Kaufmann.

Abramowitz, M. & Stegun, I. A. (Eds.) (1964). *Handbook of Mathematical Functions*, §7.3 (Fresnel
integrals). National Bureau of Standards, Applied Mathematics Series 55.

ISO (2017). ISO 12233:2017, Photography — Electronic still picture imaging — Resolution and spatial
frequency responses. International Organization for Standardization.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import fresnel

from service.engine import protocols
from service.engine.spectra import Spectrum

__all__ = [
    "Checkerboard",
    "Flicker",
    "Grating",
    "Moving",
    "Scene",
    "SceneWrapper",
    "SlantedEdge",
    "Spectral",
    "Uniform",
    "ZonePlate",
    "spectral_basis",
]


class Scene:
    """Base class: a vectorised radiance oracle."""

    units: str = "W·sr⁻¹·m⁻²·nm⁻¹"

    @property
    def varies_in(self) -> frozenset[str]:
        """Dimensions among "time", "direction", "wavelength" the radiance depends on (none: static, grey)."""
        return frozenset()

    @property
    def channels(self) -> int:
        """Values per point returned by :meth:`radiance`."""
        return 1

    def radiance(
        self,
        x: np.ndarray,
        y: np.ndarray,
        t: np.ndarray | float | None = None,
        wavelength_nm: np.ndarray | None = None,
        direction: np.ndarray | None = None,
    ) -> np.ndarray:  # pragma: no cover - abstract
        """Spectral radiance (W·sr⁻¹·m⁻²·nm⁻¹) at points x, y (metres)."""
        raise NotImplementedError

    def radiance_range(self) -> tuple[float, float]:  # pragma: no cover - abstract
        """(min, max) radiance the scene can take."""
        raise NotImplementedError

    def max_frequency_cycles_per_m(self, half_extent_m: tuple[float, float]) -> float | None:
        """Highest local spatial frequency (cycles/m) within |x|,|y| ≤ half extents; None if unbounded."""
        return None

    def box_mean(self, x0: np.ndarray, x1: np.ndarray, y0: np.ndarray, y1: np.ndarray) -> np.ndarray | None:
        """Exact mean radiance over rectangles [x0, x1] × [y0, y1] (metres); None if no closed form."""
        return None


@dataclass(frozen=True)
class Uniform(Scene):
    """Uniform field of spectral radiance ``radiance`` (W·sr⁻¹·m⁻²·nm⁻¹)."""

    radiance_value: float

    def radiance(
        self,
        x: np.ndarray,
        y: np.ndarray,
        t: np.ndarray | float | None = None,
        wavelength_nm: np.ndarray | None = None,
        direction: np.ndarray | None = None,
    ) -> np.ndarray:
        return np.full(np.broadcast(x, y).shape, self.radiance_value)

    def radiance_range(self) -> tuple[float, float]:
        return (self.radiance_value, self.radiance_value)

    def max_frequency_cycles_per_m(self, half_extent_m: tuple[float, float]) -> float | None:
        return 0.0

    def box_mean(self, x0: np.ndarray, x1: np.ndarray, y0: np.ndarray, y1: np.ndarray) -> np.ndarray | None:
        return np.full(np.broadcast(x0, x1, y0, y1).shape, self.radiance_value)


def _fresnel_factor(a0: np.ndarray, a1: np.ndarray, k: float) -> np.ndarray:
    """∫_{a0}^{a1} exp(i k s²) ds for k > 0 (s in metres), via scipy.special.fresnel.

    ∫ e^{iks²} ds = sqrt(π/(2k)) [C(t) + i S(t)], t = s·sqrt(2k/π) (Abramowitz & Stegun 7.3).
    """
    scale = math.sqrt(2.0 * k / math.pi)
    s1, c1 = fresnel(a1 * scale)
    s0, c0 = fresnel(a0 * scale)
    out: np.ndarray = math.sqrt(math.pi / (2.0 * k)) * ((c1 - c0) + 1j * (s1 - s0))
    return out


@dataclass(frozen=True)
class ZonePlate(Scene):
    """Zone plate L = offset + amplitude · sin(k (x² + y²)), the classic aliasing test image (Glassner 1995).

    Parameters
    ----------
    k : float
        Chirp rate in rad/m² (≥ 0); the local frequency at radius r is k·r/π cycles/m.
    amplitude, offset : float
        W·sr⁻¹·m⁻²·nm⁻¹.
    """

    k: float
    amplitude: float = 1.0
    offset: float = 0.0

    def radiance(
        self,
        x: np.ndarray,
        y: np.ndarray,
        t: np.ndarray | float | None = None,
        wavelength_nm: np.ndarray | None = None,
        direction: np.ndarray | None = None,
    ) -> np.ndarray:
        result: np.ndarray = self.offset + self.amplitude * np.sin(self.k * (x * x + y * y))
        return result

    def radiance_range(self) -> tuple[float, float]:
        a = abs(self.amplitude)
        return (self.offset - a, self.offset + a)

    def max_frequency_cycles_per_m(self, half_extent_m: tuple[float, float]) -> float | None:
        hx, hy = half_extent_m
        return self.k * math.hypot(hx, hy) / math.pi

    def box_mean(self, x0: np.ndarray, x1: np.ndarray, y0: np.ndarray, y1: np.ndarray) -> np.ndarray | None:
        """Exact box mean: Im of the product of two Fresnel factors (see module docs)."""
        x0, x1, y0, y1 = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (x0, x1, y0, y1)))
        area = (x1 - x0) * (y1 - y0)
        if self.k == 0.0:
            return np.full(area.shape, self.offset)
        fx = _fresnel_factor(x0, x1, self.k)
        fy = _fresnel_factor(y0, y1, self.k)
        result: np.ndarray = self.offset + self.amplitude * np.imag(fx * fy) / area
        return result


def _square_wave_integral(u: np.ndarray) -> np.ndarray:
    """∫₀ᵘ q(s) ds for the ±1 square wave q(s) = +1 on [2n, 2n+1), −1 on [2n+1, 2n+2).

    A triangle wave of period 2 between 0 and 1; exact and bounded for any u.
    """
    m = np.mod(u, 2.0)
    result: np.ndarray = np.where(m < 1.0, m, 2.0 - m)
    return result


@dataclass(frozen=True)
class Checkerboard(Scene):
    """Checkerboard of squares of side ``square_m`` (metres).

    The square whose lower-left corner is at ``phase_m`` = (px, py) has radiance ``high``;
    its edge neighbours have ``low``.  L = (high+low)/2 + (high−low)/2 · q(u) q(v) with
    u = (x − px)/square, v = (y − py)/square and q the ±1 square wave, so the exact
    box integral is separable (a product of triangle waves).
    """

    square_m: float
    phase_m: tuple[float, float] = (0.0, 0.0)
    low: float = 0.0
    high: float = 1.0

    def radiance(
        self,
        x: np.ndarray,
        y: np.ndarray,
        t: np.ndarray | float | None = None,
        wavelength_nm: np.ndarray | None = None,
        direction: np.ndarray | None = None,
    ) -> np.ndarray:
        u = np.floor((x - self.phase_m[0]) / self.square_m)
        v = np.floor((y - self.phase_m[1]) / self.square_m)
        even = np.mod(u + v, 2.0) == 0.0
        return np.where(even, self.high, self.low)

    def radiance_range(self) -> tuple[float, float]:
        return (min(self.low, self.high), max(self.low, self.high))

    def box_mean(self, x0: np.ndarray, x1: np.ndarray, y0: np.ndarray, y1: np.ndarray) -> np.ndarray | None:
        s = self.square_m
        px, py = self.phase_m
        gx = _square_wave_integral((x1 - px) / s) - _square_wave_integral((x0 - px) / s)
        gy = _square_wave_integral((y1 - py) / s) - _square_wave_integral((y0 - py) / s)
        q = (gx * gy) * (s * s) / ((x1 - x0) * (y1 - y0))
        result: np.ndarray = 0.5 * (self.high + self.low) + 0.5 * (self.high - self.low) * q
        return result


def _mean_ramp(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Mean of max(s, 0) as s runs linearly from a to b; stable for a ≈ b (no division by a − b there)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    both_pos = (a >= 0) & (b >= 0)
    crossing = (a < 0) != (b < 0)
    hi = np.maximum(a, b)
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = np.where(crossing, hi * hi / (2.0 * np.abs(b - a)), 0.0)
    return np.where(both_pos, 0.5 * (a + b), np.where(crossing, cross, 0.0))


def _half_plane_fraction(
    na: float, nb: float, ca: float, cb: float, a0: np.ndarray, a1: np.ndarray, b0: np.ndarray, b1: np.ndarray
) -> np.ndarray:
    """Fraction of [a0, a1] × [b0, b1] where na·(a − ca) + nb·(b − cb) > 0, for |na| ≥ |nb|.

    At each b the covered length along a is clamp(g(b), 0, w), g linear in b (the edge
    crosses a at ca − (nb/na)(b − cb)); its mean over [b0, b1] is a difference of two
    clamped-ramp means.
    """
    w = a1 - a0

    def g(b: np.ndarray) -> np.ndarray:
        edge = ca - (nb / na) * (b - cb)
        return a1 - edge if na > 0 else edge - a0

    lo, hi = g(b0), g(b1)
    result: np.ndarray = np.clip((_mean_ramp(lo, hi) - _mean_ramp(lo - w, hi - w)) / w, 0.0, 1.0)
    return result


@dataclass(frozen=True)
class SlantedEdge(Scene):
    """A straight edge through ``center_m``, tilted ``angle_deg`` clockwise from vertical (ISO 12233).

    The bright side, radiance mean·(1 + contrast), is to the right of the edge
    ((x − cx)·cos a − (y − cy)·sin a > 0); the dark side is mean·(1 − contrast).
    ``contrast`` is Michelson contrast (high − low)/(high + low).
    """

    angle_deg: float = 5.0
    contrast: float = 0.5
    mean_radiance: float = 1.0
    center_m: tuple[float, float] = (0.0, 0.0)

    @property
    def high(self) -> float:
        """Radiance of the bright side, mean·(1 + contrast)."""
        return self.mean_radiance * (1.0 + self.contrast)

    @property
    def low(self) -> float:
        """Radiance of the dark side, mean·(1 − contrast)."""
        return self.mean_radiance * (1.0 - self.contrast)

    def _normal(self) -> tuple[float, float]:
        a = math.radians(self.angle_deg)
        return math.cos(a), -math.sin(a)

    def radiance(
        self,
        x: np.ndarray,
        y: np.ndarray,
        t: np.ndarray | float | None = None,
        wavelength_nm: np.ndarray | None = None,
        direction: np.ndarray | None = None,
    ) -> np.ndarray:
        nx, ny = self._normal()
        s = (x - self.center_m[0]) * nx + (y - self.center_m[1]) * ny
        return np.where(s > 0, self.high, self.low)

    def radiance_range(self) -> tuple[float, float]:
        return (min(self.low, self.high), max(self.low, self.high))

    def bright_fraction(self, x0: np.ndarray, x1: np.ndarray, y0: np.ndarray, y1: np.ndarray) -> np.ndarray:
        """Exact fraction of each rectangle on the bright side (exact area coverage).

        The edge is written as a clamped linear function along the axis it is most
        nearly parallel to, and the clamped ramp is averaged in closed form
        (:func:`_mean_ramp`), which stays exact as the angle goes to 0 or 90°.
        """
        nx, ny = self._normal()
        cx, cy = self.center_m
        x0, x1, y0, y1 = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (x0, x1, y0, y1)))
        if abs(nx) >= abs(ny):
            return _half_plane_fraction(nx, ny, cx, cy, x0, x1, y0, y1)
        return _half_plane_fraction(ny, nx, cy, cx, y0, y1, x0, x1)

    def box_mean(self, x0: np.ndarray, x1: np.ndarray, y0: np.ndarray, y1: np.ndarray) -> np.ndarray | None:
        f = self.bright_fraction(x0, x1, y0, y1)
        return self.low + (self.high - self.low) * f


@dataclass(frozen=True)
class Grating(Scene):
    """Sinusoidal grating L = offset + amplitude·cos(2πf (x cos θ + y sin θ) + φ).

    ``frequency_cycles_per_m`` f, ``angle_deg`` θ of the wave vector from +x, ``phase_rad`` φ.  Its box mean
    is exact: the integral of cos(a x + b y + φ) over a rectangle is a product of sinc factors.
    """

    frequency_cycles_per_m: float
    angle_deg: float = 0.0
    amplitude: float = 1.0
    offset: float = 1.0
    phase_rad: float = 0.0

    def _ab(self) -> tuple[float, float]:
        t = math.radians(self.angle_deg)
        w = 2 * math.pi * self.frequency_cycles_per_m
        return w * math.cos(t), w * math.sin(t)

    def radiance(
        self,
        x: np.ndarray,
        y: np.ndarray,
        t: np.ndarray | float | None = None,
        wavelength_nm: np.ndarray | None = None,
        direction: np.ndarray | None = None,
    ) -> np.ndarray:
        a, b = self._ab()
        return self.offset + self.amplitude * np.cos(a * x + b * y + self.phase_rad)

    def radiance_range(self) -> tuple[float, float]:
        return (self.offset - abs(self.amplitude), self.offset + abs(self.amplitude))

    def max_frequency_cycles_per_m(self, half_extent_m: tuple[float, float]) -> float | None:
        return self.frequency_cycles_per_m

    def box_mean(self, x0: np.ndarray, x1: np.ndarray, y0: np.ndarray, y1: np.ndarray) -> np.ndarray | None:
        """mean of cos(a x + b y + φ) = cos(a x̄ + b ȳ + φ)·sinc(a w/2π)·sinc(b h/2π) (np.sinc normalised)."""
        a, b = self._ab()
        x0, x1, y0, y1 = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (x0, x1, y0, y1)))
        xm, ym = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        fac = np.sinc(a * (x1 - x0) / (2 * math.pi)) * np.sinc(b * (y1 - y0) / (2 * math.pi))
        result: np.ndarray = self.offset + self.amplitude * np.cos(a * xm + b * ym + self.phase_rad) * fac
        return result


# ---------------------------------------------------------------- wrappers: time and spectrum
class SceneWrapper(Scene):
    """A scene built on a ``base`` scene: delegates channels, spectral basis, range and frequency bound."""

    base: protocols.Scene

    @property
    def channels(self) -> int:
        """The base scene's channels."""
        return self.base.channels

    @property
    def spectral_basis(self) -> tuple[Spectrum, ...] | None:
        """The base scene's spectral basis (None: grey)."""
        return spectral_basis(self.base)

    def radiance_range(self) -> tuple[float, float]:
        return self.base.radiance_range()

    def max_frequency_cycles_per_m(self, half_extent_m: tuple[float, float]) -> float | None:
        return self.base.max_frequency_cycles_per_m(half_extent_m)


@dataclass(frozen=True)
class Moving(SceneWrapper):
    """A scene in motion: translation at ``velocity_m_s`` and rotation at ``angular_velocity_rad_s``
    (counter-clockwise) about ``rotation_center_m``; at time t the content at p came from
    R(−ωt)(p − c) + c − v t.  Time t in seconds from the start of the exposure."""

    base: protocols.Scene
    velocity_m_s: tuple[float, float] = (0.0, 0.0)
    angular_velocity_rad_s: float = 0.0
    rotation_center_m: tuple[float, float] = (0.0, 0.0)

    @property
    def varies_in(self) -> frozenset[str]:
        moving = any(self.velocity_m_s) or self.angular_velocity_rad_s != 0.0
        return self.base.varies_in | (frozenset({"time"}) if moving else frozenset())

    def radiance(
        self,
        x: np.ndarray,
        y: np.ndarray,
        t: np.ndarray | float | None = None,
        wavelength_nm: np.ndarray | None = None,
        direction: np.ndarray | None = None,
    ) -> np.ndarray:
        if t is None:
            t = 0.0
        cx, cy = self.rotation_center_m
        if self.angular_velocity_rad_s:
            a = -self.angular_velocity_rad_s * t
            ca, sa = np.cos(a), np.sin(a)
            dx, dy = x - cx, y - cy
            x, y = ca * dx - sa * dy + cx, sa * dx + ca * dy + cy
        x = x - self.velocity_m_s[0] * t
        y = y - self.velocity_m_s[1] * t
        # the base sees the same time: a moving source may also flicker
        return self.base.radiance(x, y, t, wavelength_nm, direction)

    def max_frequency_cycles_per_m(self, half_extent_m: tuple[float, float]) -> float | None:
        return None

    def box_mean(self, x0: np.ndarray, x1: np.ndarray, y0: np.ndarray, y1: np.ndarray) -> np.ndarray | None:
        return None if "time" in self.varies_in else self.base.box_mean(x0, x1, y0, y1)


@dataclass(frozen=True)
class Flicker(SceneWrapper):
    """A temporally modulated source: L(x, t) = L₀(x)·(1 + m·sin(2πft + φ)), 0 ≤ m ≤ 1, f in Hz."""

    base: protocols.Scene
    frequency_hz: float
    modulation: float = 1.0
    phase_rad: float = 0.0

    @property
    def varies_in(self) -> frozenset[str]:
        return self.base.varies_in | frozenset({"time"})

    def temporal_factor(self, t: np.ndarray | float) -> np.ndarray:
        """1 + m·sin(2πft + φ) at times t (s)."""
        out: np.ndarray = 1.0 + self.modulation * np.sin(2 * math.pi * self.frequency_hz * t + self.phase_rad)
        return out

    def radiance(
        self,
        x: np.ndarray,
        y: np.ndarray,
        t: np.ndarray | float | None = None,
        wavelength_nm: np.ndarray | None = None,
        direction: np.ndarray | None = None,
    ) -> np.ndarray:
        v = self.base.radiance(x, y, t, wavelength_nm, direction)
        if t is None:
            t = 0.0
        f = self.temporal_factor(t)
        result: np.ndarray = v * (f if np.ndim(v) == np.ndim(f) or np.ndim(f) == 0 else f[..., None])
        return result

    def radiance_range(self) -> tuple[float, float]:
        lo, hi = self.base.radiance_range()
        return (min(lo * (1 - self.modulation), lo * (1 + self.modulation)), hi * (1 + self.modulation))

    def box_mean(self, x0: np.ndarray, x1: np.ndarray, y0: np.ndarray, y1: np.ndarray) -> np.ndarray | None:
        return None  # time-dependent: the planner uses base.box_mean × the exact shutter factor


@dataclass(frozen=True)
class Spectral(SceneWrapper):
    """A scene whose spectral radiance is separable: L(x, λ) = s(x) · SPD(λ).

    ``base`` gives the dimensionless spatial factor s(x) (its radiance values), ``spd`` the
    spectral radiance in W·sr⁻¹·m⁻²·nm⁻¹ per unit s (continuous part and lines).  The
    wavelength integral against any sensitivity is then exact (``spectral_basis``).
    """

    base: protocols.Scene
    spd: Spectrum

    @property
    def varies_in(self) -> frozenset[str]:
        return self.base.varies_in

    @property
    def spectral_basis(self) -> tuple[Spectrum, ...]:
        """(spd,): the one basis spectrum."""
        return (self.spd,)

    def radiance(
        self,
        x: np.ndarray,
        y: np.ndarray,
        t: np.ndarray | float | None = None,
        wavelength_nm: np.ndarray | None = None,
        direction: np.ndarray | None = None,
    ) -> np.ndarray:
        v = self.base.radiance(x, y, t, None, direction)
        if wavelength_nm is None:
            return v
        result: np.ndarray = v * self.spd(wavelength_nm)
        return result

    def box_mean(self, x0: np.ndarray, x1: np.ndarray, y0: np.ndarray, y1: np.ndarray) -> np.ndarray | None:
        return self.base.box_mean(x0, x1, y0, y1)


def spectral_basis(scene: object) -> tuple[Spectrum, ...] | None:
    """The scene's spectral basis B_k (tuple of Spectrum) or None for a grey scene."""
    basis: tuple[Spectrum, ...] | None = getattr(scene, "spectral_basis", None)
    return basis
