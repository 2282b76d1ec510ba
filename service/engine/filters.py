"""Reconstruction filters for the Sensorium imaging simulation.

Conventions
-----------
* ``x`` is measured in units of the sample spacing (pixels / samples).
* Frequencies ``f`` are in cycles per sample (Nyquist is ``f = 0.5``).
* Every filter ``h`` is normalised so that its 1-D integral is exactly 1:
  ``h(x) = raw(x) / norm``.  The constant ``norm`` is analytic where a closed
  form exists (box, tent, Gaussian, Mitchell, sinc) and is otherwise computed
  once with :func:`scipy.integrate.quad` and cached on the instance
  (Lanczos, Kaiser-windowed sinc).
* Support is the closed interval ``|x| <= radius``; values are exactly 0
  beyond it.  Kernels whose formula vanishes at the radius (tent, Mitchell,
  Lanczos) return exactly 0 there.  The box is the one exception with a
  discontinuity at the edge: it takes the mid-point value ``1/(4r)`` at
  ``|x| == r`` exactly (the Fourier-series / trapezoid convention at a jump).
* ``__call__`` is vectorised.  float32 input gives float32 output (computed
  internally in float64 and cast back); every other input gives float64.
  NaN input propagates to NaN output.
* Filters are even, so the frequency response
  ``H(f) = integral h(x) exp(-2 pi i f x) dx = 2 * integral_0^R h(x) cos(2 pi f x) dx``
  is real.  ``frequency_response_method`` says whether ``frequency_response``
  uses a closed form ("analytic") or adaptive quadrature ("numerical").

References
----------
Mitchell, D. P. & Netravali, A. N. (1988). Reconstruction filters in computer graphics. *Computer
Graphics (SIGGRAPH '88)*, 22(4), 221–228. https://doi.org/10.1145/378456.378514 (the Mitchell /
Catmull-Rom / cubic B-spline family).

Kaiser, J. F. (1974). Nonrecursive digital filter design using the I₀-sinh window function.
*Proceedings of the IEEE International Symposium on Circuits and Systems (ISCAS '74)*, 20–23; and the
numpy.kaiser documentation.

Duchon, C. E. (1979). Lanczos filtering in one and two dimensions. *Journal of Applied Meteorology*,
18(8), 1016–1022. https://doi.org/10.1175/1520-0450(1979)018<1016:LFIOAT>2.0.CO;2

Turkowski, K. (1990). Filters for common resampling tasks. In A. S. Glassner (Ed.), *Graphics Gems*,
147–165. Academic Press.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Literal, TypeAlias, cast, get_args

import numpy as np
import numpy.typing as npt
from scipy import integrate, special

__all__ = [
    "FilterValue",
    "Filter",
    "Box",
    "Tent",
    "Gaussian",
    "Mitchell",
    "Lanczos",
    "KaiserSinc",
    "Sinc",
    "kaiser_window",
    "make_filter",
    "FILTER_NAMES",
    "FilterName",
]

#: What a filter returns: an array, or a numpy scalar for scalar input.
FilterValue: TypeAlias = np.ndarray | np.floating[Any]

# Quadrature tolerances used everywhere (absolute / relative).
_EPSABS = 1e-14
_EPSREL = 1e-13
_LIMIT = 200
# Oscillatory (QAWO) integrals of the frequency response: slightly looser so
# QUADPACK does not report round-off; still ~1e-12 absolute.
_EPSABS_FREQ = 1e-13
_EPSREL_FREQ = 1e-12

# Relative size below which a radial 2-D integral is treated as vanishing.
_RADIAL_DEGENERATE = 1e-9


# --------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------
def _check_param(
    filter_name: str,
    param: str,
    value: Any,
    *,
    minimum: float | None = None,
    inclusive: bool = False,
) -> float:
    """Validate one scalar filter parameter and return it as a float.

    Parameters
    ----------
    filter_name : registry name of the filter, used in the error message.
    param : parameter name, used in the error message.
    value : candidate value; must be a real, finite number (bool rejected).
    minimum : lower bound, or None for no bound.
    inclusive : whether ``value == minimum`` is allowed.

    Raises
    ------
    ValueError naming the filter and the parameter.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise ValueError(f"invalid parameter for filter {filter_name!r}: {param} must be a real number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"invalid parameter for filter {filter_name!r}: {param} must be finite, got {v!r}")
    if minimum is not None and (v < minimum or (v == minimum and not inclusive)):
        op = ">=" if inclusive else ">"
        raise ValueError(f"invalid parameter for filter {filter_name!r}: {param} must be {op} {minimum:g}, got {v!r}")
    return v


def _output_dtype(*arrays: np.ndarray) -> np.dtype:
    """float32 if the inputs' common dtype is float32, else float64."""
    if np.result_type(*arrays) == np.float32:
        return np.dtype(np.float32)
    return np.dtype(np.float64)


def _finish(values: np.ndarray, dtype: np.dtype) -> FilterValue:
    """Cast float64 ``values`` to ``dtype``; unwrap 0-d arrays to scalars."""
    out = np.asarray(values, dtype=dtype)
    if out.ndim == 0:
        return cast(np.floating[Any], out[()])
    return out


def _quad_segments(
    func: Callable[[float], float],
    breaks: Sequence[float],
    *,
    epsabs: float = _EPSABS,
    epsrel: float = _EPSREL,
    **kw: Any,
) -> float:
    """Sum of :func:`scipy.integrate.quad` over consecutive ``breaks``.

    ``breaks`` are the piecewise boundaries (sorted); each sub-interval is
    integrated separately so that kinks/jumps never sit inside one.
    """
    total = 0.0
    for a, b in zip(breaks[:-1], breaks[1:]):
        if b > a:
            val, _ = integrate.quad(func, a, b, epsabs=epsabs, epsrel=epsrel, limit=_LIMIT, **kw)
            total += val
    return total


def kaiser_window(x: npt.ArrayLike, half_width: float, beta: float) -> np.ndarray:
    """Continuous Kaiser window (Kaiser 1974; numpy.kaiser documentation).

    ``w(x) = I0(beta * sqrt(1 - (x / half_width)**2)) / I0(beta)`` for
    ``|x| <= half_width`` and 0 outside.  The window equals 1 at ``x = 0``.

    Evaluated with the exponentially scaled Bessel function
    :func:`scipy.special.i0e` as ``i0e(a) / i0e(beta) * exp(a - beta)`` with
    ``a <= beta``, so it never overflows (beta = 50, 100, 1000 are fine).

    Parameters
    ----------
    x : array_like, position in samples.
    half_width : window half-width in samples (> 0).
    beta : Kaiser shape parameter (dimensionless, >= 0).  ``beta = 0`` is the
        rectangular window.

    Notes
    -----
    ``numpy.kaiser(M, beta)[n] == kaiser_window(n - (M - 1) / 2, (M - 1) / 2, beta)``.
    Returns float64.
    """
    ax = np.abs(np.asarray(x, dtype=np.float64))
    t = ax / half_width
    inside = t <= 1.0
    s = np.where(inside, (1.0 - t) * (1.0 + t), 0.0)  # 1 - t^2 without cancellation
    a = beta * np.sqrt(np.clip(s, 0.0, None))
    w = special.i0e(a) / special.i0e(beta) * np.exp(a - beta)
    out: np.ndarray = np.where(inside, w, 0.0)
    return out


# --------------------------------------------------------------------------
# base class
# --------------------------------------------------------------------------
class Filter:
    """Base class of the 1-D, even reconstruction filters.

    Subclasses are frozen dataclasses and implement

    * ``_raw(ax)``: the un-normalised kernel at ``ax = |x|`` (float64 array;
      only ever called with ``0 <= ax <= radius``, so NaN/inf never reach it);
    * ``_normalisation()``: the constant ``norm = integral raw(x) dx``;
    * ``_breaks()``: sorted piecewise boundaries in ``[0, radius]``
      (including both ends) used by every quadrature.

    Public API: ``__call__``, ``radius``, ``warnings``, ``norm``,
    ``radial_norm``, ``evaluate_2d``, ``integral``, ``frequency_response``,
    ``numerical_frequency_response``, ``frequency_response_method``, ``name``.
    """

    name: str = "filter"
    #: "analytic" or "numerical": how :meth:`frequency_response` is computed.
    frequency_response_method: str = "numerical"

    @property
    def radius(self) -> float:  # pragma: no cover - abstract
        """Support radius in samples: a dataclass field or a property in subclasses."""
        raise NotImplementedError

    def parameters(self) -> dict[str, Any]:
        """The filter's parameters (its dataclass fields, in order) and their values."""
        return {fl.name: getattr(self, fl.name) for fl in dataclasses.fields(cast(Any, self))}

    @classmethod
    def parameter_names(cls) -> list[str]:
        """Names of the filter's parameters (its dataclass fields, in order)."""
        return [fl.name for fl in dataclasses.fields(cast(Any, cls))]

    # ---- to be provided by subclasses ----------------------------------
    def _raw(self, ax: np.ndarray) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _normalisation(self) -> float:
        """Default: ``integral raw`` by quad over the piecewise segments."""
        return 2.0 * _quad_segments(lambda t: float(self._raw(np.asarray(t))), self._breaks())

    def _breaks(self) -> list[float]:
        return [0.0, float(self.radius)]

    # ---- common behaviour ---------------------------------------------
    @property
    def warnings(self) -> tuple[str, ...]:
        """Caveats about the filter (empty for all but the truncated sinc)."""
        return ()

    @cached_property
    def norm(self) -> float:
        """Normalisation constant: ``h(x) = raw(x) / norm`` with ``integral h = 1``."""
        return float(self._normalisation())

    def _h64(self, x: np.ndarray) -> np.ndarray:
        """Normalised kernel in float64; NaN propagates."""
        ax = np.abs(np.asarray(x, dtype=np.float64))
        inside = ax <= self.radius  # False for NaN and +-inf
        out = np.zeros(ax.shape, dtype=np.float64)
        if inside.all():
            out[...] = self._raw(ax) / self.norm
        elif inside.any():
            out[inside] = self._raw(ax[inside]) / self.norm
        out[np.isnan(ax)] = np.nan
        return out

    def _h_scalar(self, t: float) -> float:
        return float(self._raw(np.asarray(abs(t), dtype=np.float64))) / self.norm

    def __call__(self, x: npt.ArrayLike) -> FilterValue:
        """Normalised kernel ``h(x)``.

        Parameters
        ----------
        x : array_like, position in samples.

        Returns
        -------
        ndarray (or numpy scalar for scalar input), float32 for float32 input
        and float64 otherwise; 0 for ``|x| > radius``.
        """
        xa = np.asarray(x)
        return _finish(self._h64(xa), _output_dtype(xa))

    def integral(self) -> float:
        """``integral_{-R}^{R} h(x) dx`` by :func:`scipy.integrate.quad`.

        Integrated segment by segment between the piecewise boundaries
        (mirrored to ``[-R, 0]``).  Should equal 1 to about 1e-12.
        """
        b = self._breaks()
        full = [-t for t in reversed(b)] + list(b[1:])
        return _quad_segments(self._h_scalar, full)

    # ---- 2-D ------------------------------------------------------------
    @cached_property
    def _radial_integrals(self) -> tuple[float, float]:
        """(2 pi int_0^R h(r) r dr, 2 pi int_0^R |h(r)| r dr), by quad."""
        b = self._breaks()
        signed = 2.0 * math.pi * _quad_segments(lambda r: self._h_scalar(r) * r, b)
        absolute = 2.0 * math.pi * _quad_segments(lambda r: abs(self._h_scalar(r)) * r, b)
        return signed, absolute

    @property
    def radial_norm(self) -> float:
        """``2 pi int_0^R h(r) r dr`` (h already 1-D normalised), computed by
        quad once and cached.  The radial 2-D kernel is ``h(rho) / radial_norm``.

        Raises ValueError when that integral vanishes (e.g. a sinc truncated
        at an even integer radius), since the radial form cannot then be
        normalised.
        """
        signed, absolute = self._radial_integrals
        if not abs(signed) > _RADIAL_DEGENERATE * absolute:
            raise ValueError(
                f"radial form undefined for {self!r}: the 2-D integral of "
                f"h(sqrt(x^2 + y^2)) vanishes ({signed:.3g}); use separable"
            )
        return signed

    def evaluate_2d(self, x: npt.ArrayLike, y: npt.ArrayLike, form: str = "separable") -> FilterValue:
        """2-D kernel at positions ``(x, y)`` (samples; broadcast together).

        Parameters
        ----------
        x, y : array_like, positions in samples.
        form : ``"separable"`` -> ``h(x) h(y)`` (integrates to 1 over the plane
            because h does in 1-D); ``"radial"`` -> ``h(sqrt(x^2 + y^2)) /
            radial_norm`` so that its 2-D integral is 1.  The radial box is the
            pillbox (disc) of radius r; a radial sinc is *not* the ideal 2-D
            low-pass (that would be a jinc).

        Returns float32 if the inputs' common dtype is float32, else float64.
        Raises ValueError for an unknown ``form`` or a radial form whose
        integral vanishes (see :attr:`radial_norm`).
        """
        xa, ya = np.asarray(x), np.asarray(y)
        dtype = _output_dtype(xa, ya)
        if form == "separable":
            out = self._h64(xa) * self._h64(ya)
        elif form == "radial":
            z2 = self.radial_norm
            rho = np.hypot(xa.astype(np.float64), ya.astype(np.float64))
            out = self._h64(rho) / z2
        else:
            raise ValueError(f"unknown 2-D form {form!r}; expected 'separable' or 'radial'")
        return _finish(out, dtype)

    # ---- frequency domain ---------------------------------------------
    def numerical_frequency_response(self, f: npt.ArrayLike) -> FilterValue:
        """``H(f) = 2 int_0^R h(x) cos(2 pi f x) dx`` by adaptive quadrature.

        Uses :func:`scipy.integrate.quad` with ``weight="cos"`` (QUADPACK
        QAWO, robust for oscillatory integrands) on each piecewise segment,
        looping over ``f``.  Accuracy is about 1e-12 absolute.

        Parameters
        ----------
        f : array_like, frequency in cycles per sample (sign irrelevant).

        Returns float32 for float32 input, else float64; NaN for non-finite f.
        """
        fa = np.asarray(f)
        flat = np.abs(fa.astype(np.float64)).ravel()
        out = np.empty_like(flat)
        breaks = self._breaks()
        for i, fi in enumerate(flat):
            if not math.isfinite(fi):
                out[i] = np.nan
            elif fi == 0.0:
                out[i] = 2.0 * _quad_segments(self._h_scalar, breaks)
            else:
                out[i] = 2.0 * _quad_segments(
                    self._h_scalar,
                    breaks,
                    epsabs=_EPSABS_FREQ,
                    epsrel=_EPSREL_FREQ,
                    weight="cos",
                    wvar=2.0 * math.pi * fi,
                )
        return _finish(out.reshape(fa.shape), _output_dtype(fa))

    def _analytic_frequency_response(self, f: np.ndarray) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    def frequency_response(self, f: npt.ArrayLike) -> FilterValue:
        """Real frequency response ``H(f)``; ``H(0) = 1``.

        Parameters
        ----------
        f : array_like, frequency in cycles per sample.

        Closed form when ``frequency_response_method == "analytic"``,
        otherwise :meth:`numerical_frequency_response`.  Returns float32 for
        float32 input, else float64; NaN for non-finite f.
        """
        if self.frequency_response_method != "analytic":
            return self.numerical_frequency_response(f)
        fa = np.asarray(f)
        f64 = fa.astype(np.float64)
        out = np.where(np.isfinite(f64), self._analytic_frequency_response(np.abs(f64)), np.nan)
        return _finish(out, _output_dtype(fa))


# --------------------------------------------------------------------------
# concrete filters
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class Box(Filter):
    """Box (sample-and-hold / zero-order hold) filter.

    ``h(x) = 1/(2r)`` for ``|x| < r``, ``1/(4r)`` at ``|x| == r`` exactly
    (mid-point of the jump), 0 beyond.  Normalisation is analytic (norm = 2r
    for unit raw height).  Frequency response (analytic): ``H(f) = sinc(2 r f)``
    with numpy's normalised sinc; for r = 0.5, ``H(0.5) = 2/pi``.

    The radial 2-D form is allowed: it is the pillbox (disc) filter of radius
    r, value ``1/(pi r^2)`` inside.

    Parameters
    ----------
    radius : half-width r in samples (> 0); default 0.5 (one pixel wide).

    Reference: Mitchell & Netravali 1988 (box as the simplest reconstruction
    filter).
    """

    radius: float = 0.5

    name = "box"
    frequency_response_method = "analytic"

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", _check_param(self.name, "radius", self.radius, minimum=0.0))

    def _raw(self, ax: np.ndarray) -> np.ndarray:
        r = self.radius
        return np.where(ax < r, 1.0, np.where(ax == r, 0.5, 0.0))

    def _normalisation(self) -> float:
        return 2.0 * self.radius

    def _analytic_frequency_response(self, f: np.ndarray) -> np.ndarray:
        return np.sinc(2.0 * self.radius * f)


@dataclass(frozen=True)
class Tent(Filter):
    """Tent (triangle, linear-interpolation) filter.

    ``h(x) = (1 - |x|/r) / r`` for ``|x| <= r``, else 0.  Normalisation is
    analytic (norm = r for unit raw peak).  Frequency response (analytic):
    ``H(f) = sinc(r f)**2``.

    Parameters
    ----------
    radius : half-width r in samples (> 0); default 1.0.

    Reference: Mitchell & Netravali 1988.
    """

    radius: float = 1.0

    name = "tent"
    frequency_response_method = "analytic"

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", _check_param(self.name, "radius", self.radius, minimum=0.0))

    def _raw(self, ax: np.ndarray) -> np.ndarray:
        return np.clip(1.0 - ax / self.radius, 0.0, None)

    def _normalisation(self) -> float:
        return self.radius

    def _analytic_frequency_response(self, f: np.ndarray) -> np.ndarray:
        return np.sinc(self.radius * f) ** 2


@dataclass(frozen=True)
class Gaussian(Filter):
    """Truncated Gaussian filter.

    ``h(x) = exp(-x^2 / (2 sigma^2)) / norm`` for ``|x| <= R``, else 0, with
    the analytic normalisation over the truncated support
    ``norm = sigma sqrt(2 pi) erf(R / (sigma sqrt 2))``.  The edge value is
    *not* subtracted, so h jumps to 0 at ``|x| = R`` (by ~exp(-8) of the peak
    for the default R = 4 sigma).

    Frequency response: numerical (quad, QAWO) of the truncated kernel; the
    untruncated ``exp(-2 pi^2 sigma^2 f^2)`` is only an approximation.

    Parameters
    ----------
    sigma : standard deviation in samples (> 0); default 0.5.
    radius : truncation radius R in samples (> 0); default ``4 * sigma``.
    """

    sigma: float = 0.5
    # None means 4σ: __post_init__ replaces it by the float, so every method sees a float
    radius: float = None  # type: ignore[assignment]

    name = "gaussian"
    frequency_response_method = "numerical"

    def __post_init__(self) -> None:
        s = _check_param(self.name, "sigma", self.sigma, minimum=0.0)
        object.__setattr__(self, "sigma", s)
        r = 4.0 * s if self.radius is None else _check_param(self.name, "radius", self.radius, minimum=0.0)
        object.__setattr__(self, "radius", r)

    def _raw(self, ax: np.ndarray) -> np.ndarray:
        return np.where(ax <= self.radius, np.exp(-0.5 * (ax / self.sigma) ** 2), 0.0)

    def _normalisation(self) -> float:
        s = self.sigma
        return s * math.sqrt(2.0 * math.pi) * math.erf(self.radius / (s * math.sqrt(2.0)))

    def _breaks(self) -> list[float]:
        n = int(math.floor(self.radius / self.sigma))
        b = [k * self.sigma for k in range(n + 1)]
        if self.radius > b[-1]:
            b.append(self.radius)
        return b


@dataclass(frozen=True)
class Mitchell(Filter):
    """Mitchell-Netravali two-parameter cubic family (radius 2 samples).

    For ``|x| < 1``:
    ``((12 - 9B - 6C)|x|^3 + (-18 + 12B + 6C)|x|^2 + (6 - 2B)) / 6``;
    for ``1 <= |x| < 2``:
    ``((-B - 6C)|x|^3 + (6B + 30C)|x|^2 + (-12B - 48C)|x| + (8B + 24C)) / 6``,
    evaluated in the algebraically equal, cancellation-free form
    ``u^2 ((B + 6C) u - 6C) / 6`` with ``u = 2 - |x|``; 0 for ``|x| >= 2``.

    Every member integrates to 1 (norm = 1, analytic), is C1 everywhere and
    satisfies the partition of unity ``sum_n h(x - n) = 1``.
    Frequency response: numerical (quad, QAWO).

    Parameters
    ----------
    B, C : dimensionless shape parameters; default (1/3, 1/3).
        Named members: :meth:`bspline` (1, 0), :meth:`catmull_rom` (0, 1/2),
        :meth:`mitchell_netravali` (1/3, 1/3).

    Reference: Mitchell & Netravali, SIGGRAPH 1988, eq. (8).
    """

    B: float = 1.0 / 3.0
    C: float = 1.0 / 3.0

    name = "mitchell"
    frequency_response_method = "numerical"

    def __post_init__(self) -> None:
        object.__setattr__(self, "B", _check_param(self.name, "B", self.B))
        object.__setattr__(self, "C", _check_param(self.name, "C", self.C))

    @property
    def radius(self) -> float:
        """Support radius: 2 samples."""
        return 2.0

    @classmethod
    def bspline(cls) -> Mitchell:
        """Cubic B-spline, (B, C) = (1, 0): smooth, non-negative, not interpolating."""
        return cls(1.0, 0.0)

    @classmethod
    def catmull_rom(cls) -> Mitchell:
        """Catmull-Rom spline, (B, C) = (0, 1/2): interpolating (h(0)=1, h(+-1)=0)."""
        return cls(0.0, 0.5)

    @classmethod
    def mitchell_netravali(cls) -> Mitchell:
        """Mitchell-Netravali recommended filter, (B, C) = (1/3, 1/3)."""
        return cls(1.0 / 3.0, 1.0 / 3.0)

    def _raw(self, ax: np.ndarray) -> np.ndarray:
        B, C = self.B, self.C
        inner = (((12.0 - 9.0 * B - 6.0 * C) * ax + (-18.0 + 12.0 * B + 6.0 * C)) * ax * ax + (6.0 - 2.0 * B)) / 6.0
        u = 2.0 - ax
        outer = u * u * ((B + 6.0 * C) * u - 6.0 * C) / 6.0
        return np.where(ax < 1.0, inner, np.where(ax < 2.0, outer, 0.0))

    def _normalisation(self) -> float:
        return 1.0

    def _breaks(self) -> list[float]:
        return [0.0, 1.0, 2.0]


@dataclass(frozen=True)
class Lanczos(Filter):
    """Lanczos-windowed sinc filter.

    ``raw(x) = sinc(x) sinc(x / a)`` for ``|x| < a``, 0 for ``|x| >= a``
    (numpy's normalised sinc).  ``norm = integral raw`` is computed once by
    quad (breakpoints at the integers) and cached, so ``h(0) = 1/norm`` is
    slightly different from 1.  h is continuous and 0 at ``|x| = a``.
    Frequency response: numerical (quad, QAWO).

    Parameters
    ----------
    a : lobes / radius in samples (real, >= 1); default 3.

    References: Duchon 1979; Turkowski 1990.
    """

    a: float = 3.0

    name = "lanczos"
    frequency_response_method = "numerical"

    def __post_init__(self) -> None:
        object.__setattr__(self, "a", _check_param(self.name, "a", self.a, minimum=1.0, inclusive=True))

    @property
    def radius(self) -> float:
        """Support radius: ``a`` samples."""
        return self.a

    def _raw(self, ax: np.ndarray) -> np.ndarray:
        return np.where(ax < self.a, np.sinc(ax) * np.sinc(ax / self.a), 0.0)

    def _breaks(self) -> list[float]:
        b = [float(k) for k in range(int(math.floor(self.a)) + 1)]
        if self.a > b[-1]:
            b.append(self.a)
        return b


@dataclass(frozen=True)
class KaiserSinc(Filter):
    """Kaiser-windowed sinc filter.

    ``raw(x) = sinc(x) w(x)`` for ``|x| <= half_width`` (0 beyond), with the
    Kaiser window ``w(x) = I0(beta sqrt(1 - (x/hw)^2)) / I0(beta)``
    (see :func:`kaiser_window`; overflow-free for any beta).  ``norm`` is
    computed once by quad and cached.  Frequency response: numerical (quad,
    QAWO).

    Parameters
    ----------
    half_width : window half-width = radius, in samples (> 0); default 4.
    beta : Kaiser shape parameter (dimensionless, >= 0); default 6.

    References: Kaiser 1974; numpy.kaiser documentation.
    """

    half_width: float = 4.0
    beta: float = 6.0

    name = "kaiser_sinc"
    frequency_response_method = "numerical"

    def __post_init__(self) -> None:
        object.__setattr__(self, "half_width", _check_param(self.name, "half_width", self.half_width, minimum=0.0))
        object.__setattr__(self, "beta", _check_param(self.name, "beta", self.beta, minimum=0.0, inclusive=True))

    @property
    def radius(self) -> float:
        """Support radius: ``half_width`` samples."""
        return self.half_width

    def window(self, x: npt.ArrayLike) -> np.ndarray:
        """Un-normalised Kaiser window at ``x`` (samples); 1 at the centre."""
        return kaiser_window(x, self.half_width, self.beta)

    def _raw(self, ax: np.ndarray) -> np.ndarray:
        result: np.ndarray = np.sinc(ax) * kaiser_window(ax, self.half_width, self.beta)
        return result

    def _breaks(self) -> list[float]:
        hw = self.half_width
        b = [float(k) for k in range(int(math.floor(hw)) + 1)]
        if hw > b[-1]:
            b.append(hw)
        return b


@dataclass(frozen=True)
class Sinc(Filter):
    """Ideal sinc ``sinc(x) = sin(pi x) / (pi x)`` truncated at ``radius``.

    ``raw(x) = sinc(x)`` for ``|x| <= R`` (0 beyond).  Analytic normalisation
    ``norm = 2 Si(pi R) / pi``; analytic frequency response
    ``H(f) = (Si(pi R (1 + 2f)) + Si(pi R (1 - 2f))) / (2 Si(pi R))`` (Si the
    sine integral), which shows the Gibbs ripple of the truncation.

    The radial 2-D form has ``2 pi int_0^R sinc(r) r dr = 2 (1 - cos pi R) / pi``
    which vanishes for even integer R (including the default 8): it then
    raises ValueError.

    Parameters
    ----------
    radius : truncation radius R in samples (> 0); default 8.
    """

    radius: float = 8.0

    name = "sinc"
    frequency_response_method = "analytic"

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", _check_param(self.name, "radius", self.radius, minimum=0.0))

    @property
    def warnings(self) -> tuple[str, ...]:
        return (f"ideal sinc truncated at radius {self.radius:g} samples; true sinc has infinite extent",)

    def _raw(self, ax: np.ndarray) -> np.ndarray:
        return np.where(ax <= self.radius, np.sinc(ax), 0.0)

    def _normalisation(self) -> float:
        si, _ = special.sici(math.pi * self.radius)
        return 2.0 * float(si) / math.pi

    def _breaks(self) -> list[float]:
        R = self.radius
        b = [float(k) for k in range(int(math.floor(R)) + 1)]
        if R > b[-1]:
            b.append(R)
        return b

    def _analytic_frequency_response(self, f: np.ndarray) -> np.ndarray:
        R = self.radius
        s1, _ = special.sici(math.pi * R * (1.0 + 2.0 * f))
        s2, _ = special.sici(math.pi * R * (1.0 - 2.0 * f))
        result: np.ndarray = (s1 + s2) / (math.pi * self.norm)
        return result


# --------------------------------------------------------------------------
# registry
# --------------------------------------------------------------------------
# name -> (class, fixed parameters or None)
_REGISTRY: dict[str, tuple[type[Filter], dict[str, float] | None]] = {
    "box": (Box, None),
    "tent": (Tent, None),
    "gaussian": (Gaussian, None),
    "mitchell": (Mitchell, None),
    "bspline": (Mitchell, {"B": 1.0, "C": 0.0}),
    "catmull_rom": (Mitchell, {"B": 0.0, "C": 0.5}),
    "mitchell_netravali": (Mitchell, {"B": 1.0 / 3.0, "C": 1.0 / 3.0}),
    "lanczos": (Lanczos, None),
    "kaiser_sinc": (KaiserSinc, None),
    "sinc": (Sinc, None),
}

#: Every name accepted by :func:`make_filter`.
FILTER_NAMES: tuple[str, ...] = tuple(_REGISTRY)

#: The registry names as a Literal (for typed request fields); checked against the registry at import.
FilterName = Literal[
    "box",
    "tent",
    "gaussian",
    "mitchell",
    "bspline",
    "catmull_rom",
    "mitchell_netravali",
    "lanczos",
    "kaiser_sinc",
    "sinc",
]
if get_args(FilterName) != FILTER_NAMES:
    raise RuntimeError("FilterName must list the registry's names in order")


def make_filter(name: str, **params: Any) -> Filter:
    """Build a filter by registry name.

    Parameters
    ----------
    name : one of :data:`FILTER_NAMES` (case-insensitive, '-' accepted for '_').
    **params : the filter's dataclass fields, e.g. ``radius`` (samples),
        ``sigma`` (samples), ``B``/``C``, ``a``, ``half_width`` (samples),
        ``beta``.  The aliases ``bspline``, ``catmull_rom`` and
        ``mitchell_netravali`` take no parameters.

    Raises
    ------
    ValueError for an unknown name, an unknown parameter, or an invalid value
    (radius <= 0, sigma <= 0, a < 1, half_width <= 0, beta < 0, non-finite or
    non-numeric values); the message names the offending name/parameter.
    """
    if not isinstance(name, str):
        raise ValueError(f"filter name must be a string, got {name!r}")
    key = name.strip().lower().replace("-", "_")
    if key not in _REGISTRY:
        raise ValueError(f"unknown filter name {name!r}; known filters: {', '.join(FILTER_NAMES)}")
    cls, fixed = _REGISTRY[key]
    if fixed is not None:
        if params:
            raise ValueError(
                f"filter {key!r} has fixed parameters "
                f"({', '.join(f'{k}={v:g}' for k, v in fixed.items())}); "
                f"unexpected parameter(s): {', '.join(sorted(params))}; "
                f"use make_filter('mitchell', B=..., C=...) instead"
            )
        return cls(**fixed)
    allowed = cls.parameter_names()
    unknown = sorted(set(params) - set(allowed))
    if unknown:
        raise ValueError(
            f"unknown parameter(s) {', '.join(map(repr, unknown))} for filter "
            f"{key!r}; valid parameters: {', '.join(allowed)}"
        )
    return cls(**params)
