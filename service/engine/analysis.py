"""Sampling-pattern spectra, filter descriptions and aliasing analysis (plain functions, no HTTP).

Three tools of sampling and reconstruction theory (Glassner 1995; Mitchell & Netravali 1988):

* :func:`power_spectrum` — the periodogram of a point set in the unit square, the spectrum of the
  sampling pattern (Dippé & Wold 1985; Cook 1986; Ulichney 1987): a lattice of spikes for a
  uniform grid, 1 − sinc² for jitter, a ring for Poisson-disk sets, radially averaged.
* :func:`describe_filter` — a reconstruction filter of :mod:`service.engine.filters` on a grid,
  with its integral, frequency response and warnings.
* :func:`zone_plate_aliasing` / :func:`aliasing_decomposition` — sample a signal (the zone plate
  sin(k(x² + y²))), reconstruct it with a filter on a finer output grid, and split the
  reconstruction error into prealiasing, postaliasing and passband (blur) parts (Mitchell &
  Netravali 1988).

Units are stated per function: point sets live in the unit square (frequencies in cycles per
unit length); the aliasing analysis works in sample units (positions in sample spacings,
frequencies in cycles per sample, Nyquist = 1/2).

References
----------
Dippé, M. A. Z. & Wold, E. H. (1985). Antialiasing through stochastic sampling. *Computer Graphics
(SIGGRAPH '85)*, 19(3), 69–78. https://doi.org/10.1145/325165.325182

Cook, R. L. (1986). Stochastic sampling in computer graphics. *ACM Transactions on Graphics*, 5(1),
51–72. https://doi.org/10.1145/7529.8927

Ulichney, R. (1987). *Digital Halftoning*. MIT Press.

Mitchell, D. P. & Netravali, A. N. (1988). Reconstruction filters in computer graphics. *Computer
Graphics (SIGGRAPH '88)*, 22(4), 221–228. https://doi.org/10.1145/378456.378514

Glassner, A. S. (1995). *Principles of Digital Image Synthesis*. Morgan Kaufmann.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import fft as sfft
from threadpoolctl import threadpool_limits

from service.engine import filters as _filters
from service.engine import poisson, samplers
from service.engine.errors import InputError, LimitError
from service.engine.limits import Limits

__all__ = [
    "PARAM_RANGES",
    "Aliasing",
    "Pattern",
    "Spectrum",
    "aliasing_decomposition",
    "default_f_max",
    "describe_filter",
    "filter_defaults",
    "jitter_expected_periodogram",
    "make_checked_filter",
    "power_spectrum",
    "sampling_pattern",
    "zone_plate_aliasing",
    "zone_plate_k",
]

# ==================================================================================== spectra


@dataclass
class Spectrum:
    """Periodogram of N points x_j in the unit square (see :func:`power_spectrum`).

    Attributes
    ----------
    frequencies : (K,) ring radii 0, 1, …, f_max in cycles per unit length.
    frequencies_nyquist : the same in units of the mean-spacing Nyquist frequency √N/2.
    radial_mean : (K,) mean of P over the lattice frequencies f with round(|f|) = ring
        (ring 0 is the DC term alone, P(0) = N).
    ring_counts : (K,) lattice frequencies per ring.
    image : (2 f_max + 1, 2 f_max + 1) P(f) with f_y along rows and f_x along columns, both from
        −f_max to f_max (the centre is DC).
    f_max : highest frequency evaluated (cycles per unit length).
    count : N.
    """

    frequencies: np.ndarray
    frequencies_nyquist: np.ndarray
    radial_mean: np.ndarray
    ring_counts: np.ndarray
    image: np.ndarray
    f_max: int
    count: int


def default_f_max(count: int, limits: Limits | None = None) -> int:
    """4 × the mean-spacing Nyquist frequency √N/2, i.e. ⌈2√N⌉ cycles per unit length (at least 8),
    lowered where needed so that N·(2·f_max + 1)² stays within ``limits.max_spectrum_terms``."""
    limits = limits or Limits()
    f = max(8, int(math.ceil(2.0 * math.sqrt(count))))
    fit = int((math.sqrt(limits.max_spectrum_terms / max(1, count)) - 1.0) // 2)
    return max(1, min(f, fit))


def power_spectrum(points: npt.ArrayLike, f_max: int | None = None, limits: Limits | None = None) -> Spectrum:
    """Periodogram P(f) = |Σ_j exp(−2πi f·x_j)|² / N of points in [0, 1)², on the integer lattice
    |f_x|, |f_y| ≤ f_max (cycles per unit length), radially averaged.

    The sum is a non-uniform DFT evaluated exactly and separably, exp(−2πi(f_x x + f_y y)) =
    exp(−2πi f_x x)·exp(−2πi f_y y), as one complex matrix product over chunks of points
    (cost N·(2 f_max + 1)², checked against ``limits.max_spectrum_terms`` before allocating).
    Integer frequencies make P the periodogram of the pattern repeated periodically (the unit
    torus), so a periodic point set has no edge leakage.  With this normalisation a Poisson
    (uniform random) pattern has E[P] = 1 away from DC and P(0) = N (Ulichney 1987; Dippé & Wold
    1985: a single spike plus noise).

    Raises InputError("points") for an empty or malformed set or points outside [0, 1)²,
    InputError("f_max") for f_max < 1, LimitError when the cost is over the limit.
    """
    limits = limits or Limits()
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 2 or p.shape[0] < 1:
        raise InputError("points", "expected an (N, 2) array of points with N ≥ 1")
    if not np.all(np.isfinite(p)) or p.min() < 0.0 or p.max() >= 1.0:
        raise InputError("points", "points must be finite and lie in [0, 1)²")
    n = p.shape[0]
    if f_max is None:
        f_max = default_f_max(n, limits)
    if isinstance(f_max, bool) or int(f_max) != f_max or f_max < 1:
        raise InputError("f_max", f"f_max must be a positive integer, got {f_max!r}")
    f_max = int(f_max)
    F = 2 * f_max + 1
    if n * F * F > limits.max_spectrum_terms:
        raise LimitError(
            "f_max",
            f"N·(2·f_max + 1)² = {n * F * F} exceeds the limit of {limits.max_spectrum_terms}; "
            "lower f_max or the number of points",
        )
    f = np.arange(-f_max, f_max + 1, dtype=np.float64)
    S = np.zeros((F, F), dtype=np.complex128)
    chunk = max(1, min(n, (1 << 22) // F))
    # one BLAS thread: a multi-threaded BLAS sums the product in an order that depends on its thread count,
    # and the bytes must not (tests/test_jobs_blas.py)
    with threadpool_limits(limits=1, user_api="blas"):
        for s in range(0, n, chunk):
            q = p[s : s + chunk]
            ex = np.exp(-2j * math.pi * np.outer(q[:, 0], f))  # (n, F): f_x
            ey = np.exp(-2j * math.pi * np.outer(q[:, 1], f))  # (n, F): f_y
            S += ey.T @ ex  # rows f_y, columns f_x
    P = (S.real**2 + S.imag**2) / n
    fy, fx = np.meshgrid(f, f, indexing="ij")
    ring = np.rint(np.hypot(fx, fy)).astype(np.int64)
    inside = ring <= f_max
    counts = np.bincount(ring[inside], minlength=f_max + 1)
    sums = np.bincount(ring[inside], weights=P[inside], minlength=f_max + 1)
    radial = sums / np.maximum(counts, 1)
    k = np.arange(f_max + 1, dtype=np.float64)
    return Spectrum(
        frequencies=k,
        frequencies_nyquist=k / (0.5 * math.sqrt(n)),
        radial_mean=radial,
        ring_counts=counts,
        image=P,
        f_max=f_max,
        count=n,
    )


def jitter_expected_periodogram(n_x: int, n_y: int, f_max: int) -> np.ndarray:
    """Expected periodogram of 2-D jittered sampling with n_x × n_y strata of the unit square, on
    the same lattice as :func:`power_spectrum` (rows f_y, columns f_x).

    Dippé & Wold's (1985) 1 − sinc² (per axis jitter J(ω) = sinc) in 2-D: with x_j = (c_j + u_j)/n and
    u_j ~ U[0,1)², E|Σ e^{−2πi f·x_j}|² = N(1 − |J|²) + |J|²|Σ_j e^{−2πi f·c_j/n}|² with
    |J(f)|² = sinc²(f_x/n_x) sinc²(f_y/n_y); the last sum is N² on the reciprocal lattice
    (f_x ≡ 0 mod n_x and f_y ≡ 0 mod n_y) and 0 elsewhere.  So E[P] = 1 − sinc²·sinc² off the
    lattice, N at DC and 1 at the other lattice points (where sinc² = 0).
    """
    n = n_x * n_y
    f = np.arange(-f_max, f_max + 1)
    fy, fx = np.meshgrid(f, f, indexing="ij")
    j2 = np.sinc(fx / n_x) ** 2 * np.sinc(fy / n_y) ** 2
    lattice = (fx % n_x == 0) & (fy % n_y == 0)
    return 1.0 - j2 + np.where(lattice, n * j2, 0.0)


# ==================================================================================== patterns


@dataclass
class Pattern:
    """A sample pattern in the unit square: ``points`` (N, 2), and how it was made."""

    points: np.ndarray
    sampler: str
    seed: int
    grid: tuple[int, int] | None = None
    radius: float | None = None
    method: str | None = None
    notes: list[str] = field(default_factory=list)


def sampling_pattern(
    sampler: str,
    seed: int = 0,
    count: int | None = None,
    grid: Sequence[int] | None = None,
    method: str = "cells",
    radius: float | None = None,
    limits: Limits | None = None,
) -> Pattern:
    """One pattern of a sampler over the whole unit square (one "photosite", one replicate).

    ``grid`` = [n_x, n_y] strata for ``grid``, ``jittered`` and ``multijittered`` (the pattern is
    built on exactly that n_x × n_y layout); for the other samplers it only sets N = n_x·n_y.
    ``count`` = N otherwise (the layout of grid-based samplers is then
    :func:`service.engine.samplers.grid_factors`).  ``poisson_disk`` uses
    :func:`service.engine.poisson.poisson_disk_points` with ``method`` and ``count`` (a target; the set is
    maximal for "parallel", so its size is about ``count``) or ``radius``.

    Raises InputError naming ``sampler``, ``count``, ``grid``, ``radius`` or ``method``;
    LimitError when N exceeds ``limits.max_pattern_points``.
    """
    limits = limits or Limits()
    if sampler not in samplers.SAMPLER_NAMES:
        raise InputError("sampler", f"unknown sampler {sampler!r}; expected one of {', '.join(samplers.SAMPLER_NAMES)}")
    given = [name for name, v in (("count", count), ("grid", grid), ("radius", radius)) if v is not None]
    nx: int | None
    ny: int | None
    n: int | None
    if len(given) != 1:
        raise InputError("count", "give exactly one of count, grid and radius (radius: poisson_disk only)")
    if radius is not None and sampler != "poisson_disk":
        raise InputError("radius", "radius applies to the poisson_disk sampler only")
    if grid is not None:
        if len(grid) != 2 or any(isinstance(v, bool) or int(v) != v or v < 1 for v in grid):
            raise InputError("grid", "grid must be two positive integers [n_x, n_y]")
        nx, ny = int(grid[0]), int(grid[1])
        n = nx * ny
        if n > limits.max_pattern_points:
            raise LimitError("grid", f"{nx}×{ny} = {n} points exceed the limit of {limits.max_pattern_points}")
    elif count is not None:
        if isinstance(count, bool) or int(count) != count or count < 1:
            raise InputError("count", f"count must be a positive integer, got {count!r}")
        n = int(count)
        if n > limits.max_pattern_points:
            raise LimitError("count", f"{n} points exceed the limit of {limits.max_pattern_points}")
        nx, ny = samplers.grid_factors(n)
    else:
        nx = ny = None
        n = None
    seed = int(seed)
    if sampler == "poisson_disk":
        if radius is not None:
            r = float(radius)
            if not (math.isfinite(r) and 0.0 < r <= poisson.MAX_RADIUS):
                raise InputError("radius", f"radius must lie in (0, {poisson.MAX_RADIUS}], got {radius!r}")
            expected = 4.0 * poisson.PACKING_FRACTION.get(method, 0.6) / (math.pi * r * r)
            if expected > limits.max_pattern_points:
                raise LimitError(
                    "radius",
                    f"radius {r:g} gives about {expected:.0f} points, over the limit of {limits.max_pattern_points}",
                )
            res = poisson.poisson_disk_points(radius=r, seed=seed, method=method)
        else:
            assert n is not None  # count or grid was given
            if n < 16:
                raise InputError("count" if grid is None else "grid", "poisson_disk needs at least 16 points")
            res = poisson.poisson_disk_points(count=n, seed=seed, method=method)
        return Pattern(
            points=res.points,
            sampler=sampler,
            seed=seed,
            radius=res.radius,
            method=method,
            notes=[
                f"{method} Poisson-disk set on the unit torus, minimum distance {res.radius:.6g}"
                + (", maximal" if res.maximal else "")
                + ("; size is random (about the requested count)" if radius is None else "")
            ],
        )
    assert n is not None and nx is not None and ny is not None  # radius applies to poisson_disk only
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([seed, 0xA7A])))
    if sampler == "grid":
        i = np.arange(n)
        pts = np.stack([(i % nx + 0.5) / nx, (i // nx + 0.5) / ny], axis=-1)
    elif sampler == "jittered":
        i = np.arange(n)
        u = rng.random((n, 2))
        pts = np.stack([(i % nx + u[:, 0]) / nx, (i // nx + u[:, 1]) / ny], axis=-1)
    elif sampler == "multijittered":
        pts = samplers.cmj_points(nx, ny, rng.permutation(nx), rng.permutation(ny), rng.random((n, 2)))
    else:
        pts = samplers.make_sampler(sampler).samples(0, 1, n, 1, 2, seed)[0, 0]
    pts = np.minimum(pts, np.nextafter(1.0, 0.0))
    return Pattern(
        points=np.ascontiguousarray(pts),
        sampler=sampler,
        seed=seed,
        grid=(nx, ny) if sampler in ("grid", "jittered", "multijittered") else None,
    )


# ==================================================================================== filters

#: Accepted parameter ranges of the filter endpoints (the classes themselves accept any
#: finite B, C; the Mitchell–Netravali parameter plane of interest is [0, 1]², allowed here
#: with margin).  Radii and widths are bounded so that quadratures stay cheap.
PARAM_RANGES = {
    "B": (-1.0, 2.0),
    "C": (-1.0, 2.0),
    "beta": (0.0, 100.0),
    "radius": (1e-3, 64.0),
    "sigma": (1e-3, 16.0),
    "a": (1.0, 64.0),
    "half_width": (1e-3, 64.0),
}


def make_checked_filter(
    name: str, params: dict[str, Any] | None = None, field_prefix: str = "", param_prefix: str | None = None
) -> _filters.Filter:
    """:func:`service.engine.filters.make_filter` with the ranges of :data:`PARAM_RANGES`; errors become
    InputError naming ``field_prefix + "name"`` or ``param_prefix + parameter`` (default
    ``field_prefix + "params."``)."""
    params = dict(params or {})
    pp = field_prefix + "params." if param_prefix is None else param_prefix
    key = name.strip().lower().replace("-", "_") if isinstance(name, str) else name
    if key not in _filters.FILTER_NAMES:
        raise InputError(
            field_prefix + "name", f"unknown filter {name!r}; known filters: {', '.join(_filters.FILTER_NAMES)}"
        )
    for pname, v in params.items():
        if pname in PARAM_RANGES:
            lo, hi = PARAM_RANGES[pname]
            try:
                fv = float(v)
            except (TypeError, ValueError):
                raise InputError(pp + pname, f"{pname} must be a number, got {v!r}") from None
            if not (math.isfinite(fv) and lo <= fv <= hi):
                raise InputError(pp + pname, f"{pname} must lie in [{lo:g}, {hi:g}], got {v!r}")
    try:
        return _filters.make_filter(key, **params)
    except ValueError as exc:
        msg = str(exc)
        bad = next((p for p in params if p in msg), None)
        raise InputError(pp + bad if bad else (pp.rstrip(".") or field_prefix + "params"), msg) from None


def filter_defaults() -> list[dict[str, Any]]:
    """Every registered filter with its default parameters and radius (samples)."""
    out = []
    for name in _filters.FILTER_NAMES:
        f = _filters.make_filter(name)
        params = f.parameters()
        fixed = name in ("bspline", "catmull_rom", "mitchell_netravali")
        out.append(
            {
                "name": name,
                "class": type(f).__name__,
                "parameters": params,
                "fixed_parameters": fixed,
                "radius": float(f.radius),
                "frequency_response_method": f.frequency_response_method,
                "warnings": list(f.warnings),
            }
        )
    return out


def describe_filter(
    name: str,
    params: dict[str, Any] | None = None,
    points: int = 201,
    frequencies: int = 101,
    f_max: float = 2.0,
    param_prefix: str = "",
) -> dict[str, Any]:
    """A filter on a grid: values h(x) at ``points`` positions over [−radius, radius] (samples),
    the integral ∫h (quad; should be 1), the frequency response H(f) at ``frequencies`` values on
    [0, f_max] cycles per sample (Nyquist 0.5), H at Nyquist, radius and warnings."""
    if int(points) != points or not 3 <= points <= 10001:
        raise InputError("points", "points must be an integer in [3, 10001]")
    if int(frequencies) != frequencies or not 2 <= frequencies <= 1001:
        raise InputError("frequencies", "frequencies must be an integer in [2, 1001]")
    if not (math.isfinite(f_max) and 0.0 < f_max <= 16.0):
        raise InputError("f_max", "f_max must lie in (0, 16] cycles per sample")
    filt = make_checked_filter(name, params, param_prefix=param_prefix)
    R = float(filt.radius)
    x = np.linspace(-R, R, int(points))
    f = np.linspace(0.0, float(f_max), int(frequencies))
    H = np.asarray(filt.frequency_response(f), dtype=np.float64)
    return {
        "name": filt.name if name not in ("bspline", "catmull_rom", "mitchell_netravali") else name,
        "parameters": filt.parameters(),
        "radius": R,
        "integral": float(filt.integral()),
        "x": x,
        "values": np.asarray(filt(x), dtype=np.float64),
        "frequencies": f,
        "response": H,
        "response_at_nyquist": float(filt.frequency_response(0.5)),
        "frequency_response_method": filt.frequency_response_method,
        "warnings": list(filt.warnings),
        "units": {"x": "samples", "values": "1/samples", "frequencies": "cycles per sample", "response": "1"},
    }


# ==================================================================================== aliasing


@dataclass
class Aliasing:
    """Result of :func:`aliasing_decomposition` (energies are mean squares over the output grid,
    in signal units squared; images are (rows, columns) on the output grid, row i at y = i/Q_y and
    column j at x = j/Q_x samples).

    energies:
        ``total_error``  mean (g − f_BL)², g the reconstruction, f_BL the ideally band-limited signal;
        ``prealiasing``  mean (Π g_A)²: the aliased part of the samples as the filter passes it into
            the base band;
        ``postaliasing`` mean ((1 − Π) g)²: everything the filter passes outside the base band, i.e.
            the spectral replicas (``postaliasing_signal`` from the band-limited samples,
            ``postaliasing_aliased`` from the aliased ones; they sum with their cross term to it);
        ``blur``         mean (Π g_BL − f_BL)²: the base-band error on the band-limited signal
            (passband droop or ripple of the filter);
        ``cross``        2 mean(e_blur · e_pre), the only non-orthogonal pair:
            total_error = prealiasing + postaliasing + blur + cross exactly (Parseval);
        ``prealiasing_in_samples``  mean s_A² over the samples: the energy above Nyquist folded in
            by sampling, independent of the filter (equal to the energy of the ideal sinc
            reconstruction of the aliased samples);
        ``signal`` mean f_BL²; ``signal_above_nyquist`` mean (f − f_BL)² (on the fine grid).
    """

    energies: dict[str, float]
    images: dict[str, np.ndarray]
    sample_grid: tuple[int, int]
    output_grid: tuple[int, int]
    filter: dict[str, Any]
    notes: list[str]


def _periodic_kernel(filt: _filters.Filter, M: int, Q: int, n: int) -> np.ndarray:
    """h(x) at the output-grid offsets x = j/Q (samples), wrapped onto the torus of n samples."""
    j = np.arange(M)
    x = ((j + M // 2) % M - M // 2) / Q
    k = np.zeros(M)
    wraps = int(math.ceil(filt.radius / n)) + 1
    for w in range(-wraps, wraps + 1):
        k += np.asarray(filt(x + w * n), dtype=np.float64)
    return k


def _band_mask(M: int, Q: int) -> np.ndarray:
    """1 where |f| < 1/2 cycles per sample (strictly) on an M-point grid of spacing 1/Q samples."""
    f = sfft.fftfreq(M, d=1.0 / Q)
    result: np.ndarray = (np.abs(f) < 0.5 - 1e-12).astype(np.float64)
    return result


def aliasing_decomposition(
    signal: Callable[[np.ndarray, np.ndarray], npt.ArrayLike],
    sample_grid: Sequence[int] = (128, 128),
    output_grid: Sequence[int] = (512, 512),
    filter_name: str = "kaiser_sinc",
    filter_params: dict[str, Any] | None = None,
    max_frequency: float | None = None,
    limits: Limits | None = None,
    field_prefix: str = "",
) -> Aliasing:
    """Sample ``signal`` on an n_x × n_y grid, reconstruct it with a separable filter on the output
    grid, and split the error against the ideally band-limited signal (see :class:`Aliasing`).

    Model (exact, on the torus of n_x × n_y samples, everything periodic): samples s_i = f(i) at
    integer positions (sample units); reconstruction g(x) = Σ_i s_i h(x_x − i_x) h(x_y − i_y),
    evaluated at x = j/Q on the output grid (Q = output/sample per axis, an integer); Π the ideal
    low-pass |f_x|, |f_y| < 1/2 cycles per sample (the sampling Nyquist, strict).  With
    f_BL = Π f, s_BL its samples and s_A = s − s_BL the part of the samples folded in from above
    Nyquist (pre-aliasing), linearity gives g = g_BL + g_A and

        g − f_BL = (Π g_BL − f_BL) + Π g_A + (1 − Π) g = e_blur + e_pre + e_post,

    where e_post lies outside the base band and so is orthogonal to the other two (the spectral
    replicas the filter lets through: post-aliasing, Mitchell & Netravali 1988).  f_BL is computed
    by FFT of f on a grid fine enough that f has nothing above (fine Nyquist − 1/2)
    (``max_frequency``, cycles per sample, the highest frequency of f; the output grid or an integer
    refinement of it).

    ``signal(x, y)`` takes sample-unit coordinates (broadcast arrays) and returns values.
    Raises InputError / LimitError naming ``sample_grid``, ``output_grid``, ``filter.*``.
    """
    limits = limits or Limits()
    ny, nx = _grid_pair(sample_grid, field_prefix + "sample_grid")
    My, Mx = _grid_pair(output_grid, field_prefix + "output_grid")
    if Mx % nx or My % ny or Mx < nx or My < ny:
        raise InputError(
            field_prefix + "output_grid", "output_grid must be an integer multiple of sample_grid in each axis"
        )
    if nx < 4 or ny < 4:
        raise InputError(field_prefix + "sample_grid", "sample_grid needs at least 4 samples per axis")
    Qx, Qy = Mx // nx, My // ny
    fmax = 0.0 if max_frequency is None else float(max_frequency)
    # the smallest refinement p ≥ 1 with fmax < min(Q)·p − 1/2, in closed form (a loop ran ~k steps for a huge k)
    p = max(1, math.floor((fmax + 0.5) / min(Qx, Qy)) + 1) if math.isfinite(fmax) else 1 << 62
    if (Mx * p) * (My * p) > limits.max_analysis_pixels:
        raise LimitError(
            field_prefix + "output_grid",
            f"{My * p}×{Mx * p} analysis pixels (output grid × {p} refinement for frequencies up to "
            f"{fmax:.3g} cycles per sample) exceed the limit of {limits.max_analysis_pixels}",
        )
    filt = make_checked_filter(filter_name, filter_params, field_prefix + "filter.")
    # --- the signal and its ideal band-limited version
    Fx, Fy = Mx * p, My * p
    xf = np.arange(Fx) / (Qx * p)
    yf = np.arange(Fy) / (Qy * p)
    f_fine = np.asarray(signal(xf[None, :], yf[:, None]), dtype=np.float64)
    spec = sfft.rfft2(f_fine)
    mask_y = _band_mask(Fy, Qy * p)
    mask_x = _band_mask(Fx, Qx * p)[: Fx // 2 + 1]
    f_bl_fine = sfft.irfft2(spec * mask_y[:, None] * mask_x[None, :], s=(Fy, Fx))
    signal_energy_fine = float(np.mean(f_fine**2))
    f_bl = np.ascontiguousarray(f_bl_fine[::p, ::p])
    above = signal_energy_fine - float(np.mean(f_bl_fine**2))
    del f_fine, spec, f_bl_fine
    # --- samples
    xs = np.arange(nx, dtype=np.float64)
    ys = np.arange(ny, dtype=np.float64)
    s = np.asarray(signal(xs[None, :], ys[:, None]), dtype=np.float64)
    s_bl = f_bl[::Qy, ::Qx]
    s_a = s - s_bl
    # --- reconstruction (periodic convolution of the zero-stuffed samples with the sampled kernel)
    kx = sfft.rfft(_periodic_kernel(filt, Mx, Qx, nx))
    ky = sfft.fft(_periodic_kernel(filt, My, Qy, ny))
    K = ky[:, None] * kx[None, :]
    by = _band_mask(My, Qy)[:, None]
    bx = _band_mask(Mx, Qx)[: Mx // 2 + 1][None, :]
    band = by * bx

    def recon(samples: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        z = np.zeros((My, Mx))
        z[::Qy, ::Qx] = samples
        G = sfft.rfft2(z) * K
        return sfft.irfft2(G * band, s=(My, Mx)), sfft.irfft2(G * (1.0 - band), s=(My, Mx))

    g_bl_in, g_bl_out = recon(s_bl)
    g_a_in, g_a_out = recon(s_a)
    e_blur = g_bl_in - f_bl
    e_pre = g_a_in
    e_post = g_bl_out + g_a_out
    g = g_bl_in + g_bl_out + g_a_in + g_a_out
    err = g - f_bl

    def ms(a: np.ndarray) -> float:
        return float(np.mean(a * a))

    energies = {
        "total_error": ms(err),
        "prealiasing": ms(e_pre),
        "postaliasing": ms(e_post),
        "postaliasing_signal": ms(g_bl_out),
        "postaliasing_aliased": ms(g_a_out),
        "blur": ms(e_blur),
        "cross": 2.0 * float(np.mean(e_blur * e_pre)),
        "prealiasing_in_samples": ms(s_a),
        "signal": ms(f_bl),
        "signal_above_nyquist": max(0.0, above),
    }
    return Aliasing(
        energies=energies,
        images={
            "reference": f_bl,
            "reconstruction": g,
            "error": err,
            "prealiasing": e_pre,
            "postaliasing": e_post,
            "blur": e_blur,
            "samples": s,
        },
        sample_grid=(nx, ny),
        output_grid=(Mx, My),
        filter={
            "name": filter_name,
            "parameters": filt.parameters(),
            "radius": float(filt.radius),
            "warnings": list(filt.warnings),
        },
        notes=[
            f"periodic model on the torus of {nx}×{ny} samples; output grid {Mx}×{My} (Q = {Qx}×{Qy})",
            f"band-limited reference by FFT on a {Fx}×{Fy} grid (refinement {p})",
            "energies are mean squares over the output grid, in signal units squared",
        ],
    )


def _grid_pair(v: Any, fieldname: str) -> tuple[int, int]:
    """(rows, columns) from [columns, rows] = [n_x, n_y]."""
    try:
        a, b = v
    except (TypeError, ValueError):
        raise InputError(fieldname, "expected [n_x, n_y]") from None
    for t in (a, b):
        if isinstance(t, bool) or int(t) != t or t < 1:
            raise InputError(fieldname, "expected two positive integers [n_x, n_y]")
    return int(b), int(a)


def zone_plate_k(sample_grid: Sequence[int], relative_frequency: float) -> float:
    """k (rad per sample²) such that the zone plate's local frequency k·ρ/π at the middle of the
    nearer edge (ρ = min(n_x, n_y)/2 samples) is ``relative_frequency`` × Nyquist (1/2 cycle per
    sample): k = π·relative_frequency/min(n_x, n_y)."""
    return math.pi * float(relative_frequency) / min(int(sample_grid[0]), int(sample_grid[1]))


def zone_plate_aliasing(
    sample_grid: Sequence[int] = (128, 128),
    output_grid: Sequence[int] = (512, 512),
    k: float | None = None,
    relative_frequency: float | None = None,
    filter_name: str = "kaiser_sinc",
    filter_params: dict[str, Any] | None = None,
    amplitude: float = 1.0,
    limits: Limits | None = None,
    field_prefix: str = "",
) -> Aliasing:
    """The zone-plate aliasing experiment (the zone plate as in Glassner 1995; pre- and postaliasing as in
    Mitchell & Netravali 1988): the zone plate f = amplitude·sin(k((x − c_x)² + (y − c_y)²)),
    centred on the sample grid (c = (n_x/2, n_y/2) samples; continuous across the torus seam),
    sampled on ``sample_grid`` and reconstructed on ``output_grid`` (e.g. 128² → 512² with a
    30-wide Kaiser-windowed sinc, ``kaiser_sinc`` with half_width 15, or the Mitchell (1/3, 1/3)
    cubic), decomposed by :func:`aliasing_decomposition`.

    ``k`` is in rad per sample² (local frequency k·ρ/π cycles per sample at radius ρ samples);
    or ``relative_frequency`` (see :func:`zone_plate_k`).  Exactly one of the two.
    """
    if (k is None) == (relative_frequency is None):
        raise InputError(field_prefix + "zone_plate", "give exactly one of k and relative_frequency")
    ny, nx = _grid_pair(sample_grid, field_prefix + "sample_grid")
    if k is None:
        assert relative_frequency is not None  # exactly one of k and relative_frequency
        rf = float(relative_frequency)
        if not (math.isfinite(rf) and 0.0 <= rf <= 64.0):
            raise InputError(field_prefix + "zone_plate.relative_frequency", "relative_frequency must lie in [0, 64]")
        k = zone_plate_k((nx, ny), rf)
    k = float(k)
    if not (math.isfinite(k) and k >= 0.0):
        raise InputError(field_prefix + "zone_plate.k", "k must be finite and ≥ 0")
    cx, cy = nx / 2.0, ny / 2.0
    fmax = k * math.hypot(nx / 2.0, ny / 2.0) / math.pi

    def zone(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return amplitude * np.sin(k * ((x - cx) ** 2 + (y - cy) ** 2))

    res = aliasing_decomposition(
        zone,
        (nx, ny),
        output_grid,
        filter_name,
        filter_params,
        max_frequency=fmax,
        limits=limits,
        field_prefix=field_prefix,
    )
    res.notes.insert(
        0,
        f"zone plate sin(k r²), k = {k:.6g} rad/sample², corner frequency {fmax:.4g} cycles/sample "
        f"= {2 * fmax:.4g} × Nyquist",
    )
    res.filter["k_rad_per_sample2"] = k
    return res
