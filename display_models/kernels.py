"""One-dimensional emitter profiles (metres): the light a pixel, subpixel or spot spreads along x or y.

Each kernel k(u) has a support |u| ≤ ``radius_m``, a value and a cumulative integral
K(u) = ∫_{−∞}^{u} k(s) ds, so the exact integral over any interval is K(b) − K(a).  A 2-D emitter is
the product k_x(x − x₀)·k_y(y − y₀) (separable), so its exact mean over a rectangle is a product of
two 1-D differences (closed-form box integral).

- :class:`BoxKernel` — 1 on |u| < w/2 (∫ = w): sample-and-hold pixels and subpixel apertures.
- :class:`GaussianKernel` — CRT spot, exp(−u²/2σ²)/(σ√(2π)), truncated at 6σ and renormalised so
  ∫ = 1 exactly (the tail beyond 6σ, 2·10⁻⁹ of the light, is redistributed); K via erf.
- :class:`FilterKernel` — an ideal display's reconstruction filter h(u/p)/p from service.engine.filters
  (∫ = 1); K from a tabulated cumulative integral (Simpson on a 1/2048-sample grid aligned with the
  filter's breaks, cubic Hermite between nodes using h itself as the derivative: error < 1e-12).

References
----------
Mitchell, D. P. & Netravali, A. N. (1988). Reconstruction filters in computer graphics. *Computer
Graphics (SIGGRAPH '88)*, 22(4), 221–228. https://doi.org/10.1145/378456.378514

Abramowitz, M. & Stegun, I. A. (Eds.) (1964). *Handbook of Mathematical Functions*, §7.1 (error
function). National Bureau of Standards, Applied Mathematics Series 55.

Farrell, J. E., Ng, G., Ding, X., Larson, K. & Wandell, B. A. (2008). A display simulation toolbox for
image quality evaluation. *Journal of Display Technology*, 4(2), 262–270.
https://doi.org/10.1109/JDT.2008.918819
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from scipy.special import erf

from service.engine.filters import Filter

__all__ = ["BoxKernel", "FilterKernel", "GaussianKernel", "Kernel1D"]


class Kernel1D:
    """Base class of the 1-D emitter profiles k(u), u in metres (see the module docs)."""

    closed_form: bool = True

    @property
    def radius_m(self) -> float:  # pragma: no cover - abstract
        """Support half-width, metres: k(u) = 0 for |u| > radius_m."""
        raise NotImplementedError

    @property
    def integral(self) -> float:  # pragma: no cover - abstract
        """∫ k du over the support (metres for a box, 1 for normalised profiles)."""
        raise NotImplementedError

    def value(self, u: npt.ArrayLike) -> np.ndarray:  # pragma: no cover - abstract
        """k(u) at offsets u (metres)."""
        raise NotImplementedError

    def cumulative(self, u: npt.ArrayLike) -> np.ndarray:  # pragma: no cover - abstract
        """K(u) = ∫_{−∞}^{u} k(s) ds."""
        raise NotImplementedError

    def interval(self, a: npt.ArrayLike, b: npt.ArrayLike) -> np.ndarray:
        """∫_a^b k(u) du (exact)."""
        result: np.ndarray = self.cumulative(b) - self.cumulative(a)
        return result


@dataclass(frozen=True)
class BoxKernel(Kernel1D):
    """Indicator of |u| < width/2 (metres); the value at the edge is 1/2 (irrelevant: measure zero)."""

    width_m: float

    @property
    def radius_m(self) -> float:
        return 0.5 * self.width_m

    @property
    def integral(self) -> float:
        return self.width_m

    def value(self, u: npt.ArrayLike) -> np.ndarray:
        a = np.abs(u)
        h = 0.5 * self.width_m
        out: np.ndarray = np.where(a < h, 1.0, np.where(a == h, 0.5, 0.0))
        return out

    def cumulative(self, u: npt.ArrayLike) -> np.ndarray:
        return np.clip(np.asarray(u, dtype=np.float64) + 0.5 * self.width_m, 0.0, self.width_m)


@dataclass(frozen=True)
class GaussianKernel(Kernel1D):
    """Normalised Gaussian of standard deviation ``sigma_m``, truncated at ``TRUNCATION``·σ (∫ = 1 exactly)."""

    sigma_m: float
    TRUNCATION = 6.0

    @property
    def radius_m(self) -> float:
        return self.TRUNCATION * self.sigma_m

    @property
    def integral(self) -> float:
        return 1.0

    @property
    def _norm(self) -> float:
        return math.erf(self.TRUNCATION / math.sqrt(2.0))

    def value(self, u: npt.ArrayLike) -> np.ndarray:
        s = self.sigma_m
        ua = np.asarray(u, dtype=np.float64)
        v = np.exp(-0.5 * (ua / s) ** 2) / (s * math.sqrt(2 * math.pi) * self._norm)
        out: np.ndarray = np.where(np.abs(ua) <= self.radius_m, v, 0.0)
        return out

    def cumulative(self, u: npt.ArrayLike) -> np.ndarray:
        uc = np.clip(np.asarray(u, dtype=np.float64), -self.radius_m, self.radius_m)
        out: np.ndarray = 0.5 + 0.5 * erf(uc / (self.sigma_m * math.sqrt(2.0))) / self._norm
        return out

    def fourier(self, f: npt.ArrayLike) -> np.ndarray:
        """Analytic Fourier transform exp(−2π²σ²f²) (f in cycles/m; the 6σ truncation changes it by ~2e-9)."""
        return np.exp(-2.0 * (math.pi * self.sigma_m * np.asarray(f, dtype=np.float64)) ** 2)


@dataclass(frozen=True)
class FilterKernel(Kernel1D):
    """A service.engine.filters filter h (x in samples, ∫h = 1) at pitch p: k(u) = h(u/p)/p, ∫k = 1."""

    filt: Filter
    pitch_m: float
    STEPS_PER_SAMPLE = 2048
    # (nodes, normalised cumulative integral, total, radius): built by __post_init__, never None after it
    _table: tuple[np.ndarray, np.ndarray, float, float] = field(  # type: ignore[assignment]
        default=None, compare=False, repr=False
    )

    def __post_init__(self) -> None:
        R = float(self.filt.radius)
        n = int(math.ceil(R * self.STEPS_PER_SAMPLE))
        x = np.linspace(-R, R, 2 * n + 1)
        mid = 0.5 * (x[1:] + x[:-1])
        # one-sided limits at the nodes, so a jump (the box edge) on a node is integrated exactly
        right = self._h(np.nextafter(x[:-1], np.inf))
        left = self._h(np.nextafter(x[1:], -np.inf))
        c = np.concatenate([[0.0], np.cumsum(np.diff(x) / 6.0 * (right + 4.0 * self._h(mid) + left))])
        total = float(c[-1])  # service.engine.filters normalises ∫h = 1; the table confirms it to ~1e-13
        object.__setattr__(self, "_table", (x, c / total, total, R))

    def _h(self, x: npt.ArrayLike) -> np.ndarray:
        return np.asarray(self.filt(np.asarray(x, dtype=np.float64)), dtype=np.float64)

    @property
    def radius_m(self) -> float:
        return float(self.filt.radius) * self.pitch_m

    @property
    def integral(self) -> float:
        return 1.0

    def value(self, u: npt.ArrayLike) -> np.ndarray:
        total = self._table[2]
        return self._h(np.asarray(u, dtype=np.float64) / self.pitch_m) / (self.pitch_m * total)

    def cumulative(self, u: npt.ArrayLike) -> np.ndarray:
        x, c, total, R = self._table
        s = np.clip(np.asarray(u, dtype=np.float64) / self.pitch_m, -R, R)
        h = x[1] - x[0]
        j = np.clip(np.floor((s + R) / h).astype(np.int64), 0, x.size - 2)
        t = (s - x[j]) / h
        # cubic Hermite on [x_j, x_j+1] with the (one-sided) filter values as derivatives
        d0 = self._h(np.nextafter(x[j], np.inf)) / total
        d1 = self._h(np.nextafter(x[j + 1], -np.inf)) / total
        t2, t3 = t * t, t * t * t
        out: np.ndarray = (
            (2 * t3 - 3 * t2 + 1) * c[j]
            + (t3 - 2 * t2 + t) * h * d0
            + (-2 * t3 + 3 * t2) * c[j + 1]
            + (t3 - t2) * h * d1
        )
        return out
