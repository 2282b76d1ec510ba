"""Compiled sample kernels for the analytic scene families: the same estimate as the numpy path, fused.

For the commonest request — a grid of box photosites under contact imaging, an analytic scene (zone plate,
slanted edge, checkerboard, grating, uniform; optionally with a separable spectrum), only the area sampled —
the numpy path (:func:`service.engine.integrator.integrate_function` over
:func:`service.engine.imaging.make_integrand`) makes full-tile temporaries for the canonical samples, the sample
points, the radiances, the deviations and the replicate means.  :func:`integrate_area` does the same work in one
numba kernel, parallel over blocks of :data:`service.engine.samplers.BLOCK` photosites, per photosite and in
registers:

1. the sampler's canonical points from the very same counter-keyed streams (numpy's SeedSequence + PCG64
   re-implemented bit for bit in :mod:`service.engine.kernels_rng`), for every sampler of
   :mod:`service.engine.samplers` (the cached base patterns — scrambled Sobol, Halton, Poisson-disk, grid —
   are computed by the samplers themselves and passed in);
2. the box aperture's offsets, the scene's radiance with the same floating-point operations in the same
   order as the scene classes, and the plan's spectral weight of the photosite's class;
3. the per-replicate moments of :class:`service.engine.integrator._Moments` (shifted data, replicate means,
   Chan–Golub–LeVeque M2, within-replicate sum of squares), with each sum formed in the order numpy's
   ``einsum`` forms it (two interleaved partial sums, as its baseline SIMD loop), so that the moments are the
   same bits;

and then hands the moments to the one error model, :func:`service.engine.integrator.pooled_error`.  The result
is therefore identical, byte for byte, to the numpy path's (tests/test_kernels.py compares both on every sampler
and scene family; fastmath is off).  Anything else — other optics, photosites, apertures, time, wavelength or
direction sampled, adaptive rounds, more than one channel — returns None from :func:`integrate_area` and the
caller uses the numpy path.

References
----------
Chan, T. F., Golub, G. H. & LeVeque, R. J. (1983). Algorithms for computing the sample variance: analysis and
recommendations. *The American Statistician*, 37(3), 242–247. https://doi.org/10.1080/00031305.1983.10483115

Lam, S. K., Pitrou, A. & Seibert, S. (2015). Numba: a LLVM-based Python JIT compiler. *Proceedings of the
Second Workshop on the LLVM Compiler Infrastructure in HPC*, 1–6. https://doi.org/10.1145/2833157.2833162
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from typing import Any

import numba
import numpy as np

from service.engine.imaging import ImagingPlan, spectral_weights
from service.engine.integrator import Estimate, pooled_error
from service.engine.kernels_rng import block_states, draw_double, draw_uint64
from service.engine.optics import Contact
from service.engine.photosites import BoxAperture, GridPhotosites
from service.engine.pooling import NeighbourSum
from service.engine.samplers import (
    BLOCK,
    GridSampler,
    HaltonSampler,
    JitteredSampler,
    MultiJitteredSampler,
    OwenSobolSampler,
    PoissonDiskSampler,
    RandomSampler,
    Sampler,
    SobolSampler,
    _halton_base,
    _sobol_base,
    _sobol_reversed_ints,
    grid_factors,
    periodic_poisson_disk,
)
from service.engine.scenes import Checkerboard, Grating, SlantedEdge, Spectral, Uniform, ZonePlate, spectral_basis
from service.engine.spectra import Spectrum

__all__ = [
    "area_moments",
    "integrate_area",
    "integrate_plan_area",
    "kernel_scene",
    "plan_applies",
    "warm_up",
    "warm_up_seconds",
]

_U64 = np.uint64
_M32 = _U64(0xFFFFFFFF)
_LK0 = _U64(0x6C50B47C)
_LK1 = _U64(0xB82F1E52)
_LK2 = _U64(0xC7AFE638)
_LK3 = _U64(0x8D22F6E6)

# sampler codes
_GRID, _RANDOM, _JITTERED, _POISSON, _SOBOL, _HALTON, _OWEN, _MJ = range(8)
_SAMPLER_CODE = {
    GridSampler: _GRID,
    RandomSampler: _RANDOM,
    JitteredSampler: _JITTERED,
    PoissonDiskSampler: _POISSON,
    SobolSampler: _SOBOL,
    HaltonSampler: _HALTON,
    OwenSobolSampler: _OWEN,
    MultiJitteredSampler: _MJ,
}
# scene codes
_UNIFORM, _ZONE, _EDGE, _CHECKER, _GRATING = range(5)


def kernel_scene(scene: object) -> tuple[int, np.ndarray] | None:
    """(scene code, float64 parameters) of a scene the kernels evaluate, or None.  A :class:`Spectral`
    wrapper is looked through (its spectrum enters as the plan's class weights)."""
    while isinstance(scene, Spectral):
        scene = scene.base
    if type(scene) is ZonePlate:
        return _ZONE, np.array([scene.k, scene.amplitude, scene.offset], dtype=np.float64)
    if type(scene) is SlantedEdge:
        nx, ny = scene._normal()
        cx, cy = scene.center_m
        return _EDGE, np.array([nx, ny, cx, cy, scene.high, scene.low], dtype=np.float64)
    if type(scene) is Checkerboard:
        px, py = scene.phase_m
        return _CHECKER, np.array([scene.square_m, px, py, scene.low, scene.high], dtype=np.float64)
    if type(scene) is Grating:
        a, b = scene._ab()
        return _GRATING, np.array([a, b, scene.amplitude, scene.offset, scene.phase_rad], dtype=np.float64)
    if type(scene) is Uniform:
        return _UNIFORM, np.array([scene.radiance_value], dtype=np.float64)
    return None


@numba.njit(cache=True, inline="always")
def _radiance(code: int, p: np.ndarray, x: float, y: float) -> float:  # pragma: no cover - compiled
    """The scene classes' radiance, operation for operation (see service.engine.scenes)."""
    if code == 1:  # offset + amplitude · sin(k (x² + y²))
        return float(p[2] + p[1] * math.sin(p[0] * (x * x + y * y)))
    if code == 2:  # where((x − cx)·nx + (y − cy)·ny > 0, high, low)
        s = (x - p[2]) * p[0] + (y - p[3]) * p[1]
        return float(p[4] if s > 0 else p[5])
    if code == 3:  # even = mod(floor((x − px)/s) + floor((y − py)/s), 2) == 0
        u = math.floor((x - p[1]) / p[0])
        v = math.floor((y - p[2]) / p[0])
        return float(p[4] if (u + v) % 2.0 == 0.0 else p[3])
    if code == 4:  # offset + amplitude · cos(a x + b y + φ)
        return float(p[3] + p[2] * math.cos(p[0] * x + p[1] * y + p[4]))
    return float(p[0])


@numba.njit(cache=True, inline="always")
def _sum2(buf: np.ndarray, start: int, count: int) -> float:  # pragma: no cover - compiled
    """Σ buf[start:start+count] in numpy einsum's order (``sum_of_arr``, two lanes, blocks of 8)."""
    l0 = 0.0
    l1 = 0.0
    i = start
    c = count
    while c >= 8:
        a0 = buf[i] + buf[i + 2]
        a1 = buf[i + 1] + buf[i + 3]
        b0 = buf[i + 4] + buf[i + 6]
        b1 = buf[i + 5] + buf[i + 7]
        l0 = (a0 + b0) + l0
        l1 = (a1 + b1) + l1
        i += 8
        c -= 8
    while c > 0:
        l0 = buf[i] + l0
        if c > 1:
            l1 = buf[i + 1] + l1
        i += 2
        c -= 2
    return l0 + l1


@numba.njit(cache=True, inline="always")
def _dot2(buf: np.ndarray, start: int, count: int) -> float:  # pragma: no cover - compiled
    """Σ buf² in numpy einsum's order (``contig_contig_outstride0_two``: two lanes, blocks of 8 backwards)."""
    l0 = 0.0
    l1 = 0.0
    i = start
    c = count
    while c >= 8:
        l0 = buf[i + 6] * buf[i + 6] + l0
        l1 = buf[i + 7] * buf[i + 7] + l1
        l0 = buf[i + 4] * buf[i + 4] + l0
        l1 = buf[i + 5] * buf[i + 5] + l1
        l0 = buf[i + 2] * buf[i + 2] + l0
        l1 = buf[i + 3] * buf[i + 3] + l1
        l0 = buf[i] * buf[i] + l0
        l1 = buf[i + 1] * buf[i + 1] + l1
        i += 8
        c -= 8
    while c > 0:
        l0 = buf[i] * buf[i] + l0
        if c > 1:
            l1 = buf[i + 1] * buf[i + 1] + l1
        i += 2
        c -= 2
    return l0 + l1


@numba.njit(cache=True, inline="always")
def _rev32(x: np.uint64) -> np.uint64:  # pragma: no cover - compiled
    """Bit reversal of a 32-bit value held in a uint64 (swaps of halves, bytes, nibbles, pairs, bits)."""
    x = ((x >> _U64(16)) | (x << _U64(16))) & _M32
    x = ((x & _U64(0xFF00FF00)) >> _U64(8)) | ((x & _U64(0x00FF00FF)) << _U64(8))
    x = ((x & _U64(0xF0F0F0F0)) >> _U64(4)) | ((x & _U64(0x0F0F0F0F)) << _U64(4))
    x = ((x & _U64(0xCCCCCCCC)) >> _U64(2)) | ((x & _U64(0x33333333)) << _U64(2))
    x = ((x & _U64(0xAAAAAAAA)) >> _U64(1)) | ((x & _U64(0x55555555)) << _U64(1))
    return x


@numba.njit(cache=True, inline="always")
def _argsort_small(keys: np.ndarray, start: int, n: int, out: np.ndarray) -> None:  # pragma: no cover
    """out[0:n] = argsort(keys[start:start+n]) (insertion sort; distinct keys give numpy's permutation)."""
    for i in range(n):
        out[i] = i
    for i in range(1, n):
        j = i
        v = out[i]
        kv = keys[start + v]
        while j > 0 and keys[start + out[j - 1]] > kv:
            out[j] = out[j - 1]
            j -= 1
        out[j] = v


@numba.njit(cache=True, parallel=True)
def _area_kernel(  # pragma: no cover - compiled
    sampler: int,
    R: int,
    m: int,
    gx: int,
    gy: int,
    st_a: np.ndarray,
    st_b: np.ndarray,
    st_c: np.ndarray,
    base_f: np.ndarray,
    base_u: np.ndarray,
    scene: int,
    sp: np.ndarray,
    count: int,
    columns: int,
    rows: int,
    pitch_x: float,
    pitch_y: float,
    width: float,
    height: float,
    classes: np.ndarray,
    wcls: np.ndarray,
    shift: np.ndarray,
    dmean: np.ndarray,
    m2: np.ndarray,
    ssw: np.ndarray,
    start: int,
) -> None:
    # photosites start … count − 1 (start a multiple of 1024), written to shift[i − start] etc.
    n = R * m
    nblocks = (count - start + 1023) // 1024
    pr = classes.shape[0]
    pc = classes.shape[1]
    inv_m = 1.0 / m
    inv_r = 1.0 / R
    inv_gx = 1.0 / gx
    inv_gy = 1.0 / gy
    half_c = 0.5 * (columns - 1)
    half_r = 0.5 * (rows - 1)
    for b in numba.prange(nblocks):
        a_hi, a_lo, a_ih, a_il = st_a[b, 0], st_a[b, 1], st_a[b, 2], st_a[b, 3]
        b_hi, b_lo, b_ih, b_il = st_b[b, 0], st_b[b, 1], st_b[b, 2], st_b[b, 3]
        c_hi, c_lo, c_ih, c_il = st_c[b, 0], st_c[b, 1], st_c[b, 2], st_c[b, 3]
        cx = np.empty(m)
        cy = np.empty(m)
        for j in range(m):
            cx[j] = (j % gx) / gx
            cy[j] = (j // gx) / gy
        u = np.empty(2 * n)
        d = np.empty(n)
        rep = np.empty(R)
        dev = np.empty(R)
        keys = np.empty((gx + gy) * R)
        px = np.empty(gx, dtype=np.int64)
        py = np.empty(gy, dtype=np.int64)
        sh = np.empty(2 * R)
        ush = np.empty(2 * R, dtype=np.uint64)
        lo = start + b * 1024
        hi = min(count, lo + 1024)
        for i in range(lo, hi):
            # --- canonical points u[2·(r·m + j) + {0, 1}]
            if sampler == 0:  # grid: the same (R, m, 2) pattern everywhere
                for q in range(2 * n):
                    u[q] = base_f[q]
            elif sampler == 1:  # random: (R, m, 2) uniform doubles
                for q in range(2 * n):
                    u[q], a_hi, a_lo = draw_double(a_hi, a_lo, a_ih, a_il)
            elif sampler == 2:  # jittered: jit · size + corner
                for r in range(R):
                    for j in range(m):
                        q = 2 * (r * m + j)
                        jx, a_hi, a_lo = draw_double(a_hi, a_lo, a_ih, a_il)
                        jy, a_hi, a_lo = draw_double(a_hi, a_lo, a_ih, a_il)
                        u[q] = jx * inv_gx + cx[j]
                        u[q + 1] = jy * inv_gy + cy[j]
            elif sampler == 3 or sampler == 5:  # poisson_disk / halton: base + shift, wrapped
                for q in range(2 * R):
                    sh[q], a_hi, a_lo = draw_double(a_hi, a_lo, a_ih, a_il)
                for r in range(R):
                    for j in range(m):
                        q = 2 * (r * m + j)
                        for c in range(2):
                            v = base_f[2 * j + c] + sh[2 * r + c]
                            u[q + c] = v - 1.0 if v >= 1.0 else v
            elif sampler == 4 or sampler == 6:  # sobol (XOR shift) / owen_sobol (hashed scramble)
                for q in range(R):  # full-range uint32: the low half of a 64-bit draw, then its high half
                    v64, a_hi, a_lo = draw_uint64(a_hi, a_lo, a_ih, a_il)
                    ush[2 * q] = v64 & _M32
                    ush[2 * q + 1] = v64 >> _U64(32)
                for r in range(R):
                    for j in range(m):
                        q = 2 * (r * m + j)
                        for c in range(2):
                            if sampler == 4:
                                bits = base_u[2 * j + c] ^ ush[2 * r + c]
                            else:
                                x = (base_u[2 * j + c] + ush[2 * r + c]) & _M32
                                x ^= (x * _LK0) & _M32
                                x ^= (x * _LK1) & _M32
                                x ^= (x * _LK2) & _M32
                                x ^= (x * _LK3) & _M32
                                bits = _rev32(x)
                            u[q + c] = (float(bits) + 0.5) * (1.0 / 4294967296.0)
            else:  # multijittered (Kensler 2013): keys → permutations, then the correlated pattern
                for q in range(R * gx):
                    keys[q], b_hi, b_lo = draw_double(b_hi, b_lo, b_ih, b_il)
                for q in range(R * gy):
                    keys[R * gx + q], c_hi, c_lo = draw_double(c_hi, c_lo, c_ih, c_il)
                for r in range(R):
                    _argsort_small(keys, r * gx, gx, px)
                    _argsort_small(keys, R * gx + r * gy, gy, py)
                    for j in range(m):
                        q = 2 * (r * m + j)
                        ci = j % gx
                        cj = j // gx
                        jx, a_hi, a_lo = draw_double(a_hi, a_lo, a_ih, a_il)
                        jy, a_hi, a_lo = draw_double(a_hi, a_lo, a_ih, a_il)
                        x0 = (ci + (py[cj] + jx) / gy) / gx
                        y0 = (cj + (px[ci] + jy) / gx) / gy
                        u[q] = min(x0, 0.9999999999999999)
                        u[q + 1] = min(y0, 0.9999999999999999)
            # --- sample points, radiance, class weight
            row = i // columns
            col = i - row * columns
            xc = (col - half_c) * pitch_x
            yc = (half_r - row) * pitch_y
            w = wcls[classes[row % pr, col % pc]]
            first = 0.0
            for q in range(n):
                xs = (u[2 * q] - 0.5) * width + xc
                ys = (0.5 - u[2 * q + 1]) * height + yc
                val = _radiance(scene, sp, xs, ys) * w
                if q == 0:
                    first = val
                d[q] = val - first
            # --- moments (integrator._Moments.add, first batch)
            if m > 1:
                for r in range(R):
                    rep[r] = (_sum2(d, r * m, m) + 0.0) * inv_m
            else:
                for r in range(R):
                    rep[r] = d[r]
            bmean = (_sum2(rep, 0, R) + 0.0) * inv_r
            for r in range(R):
                dev[r] = rep[r] - bmean
            shift[i - start] = first
            dmean[i - start] = bmean
            m2[i - start] = 0.0 + _dot2(dev, 0, R)
            if m > 1:
                for r in range(R):
                    rm = rep[r]
                    for j in range(m):
                        d[r * m + j] -= rm
                ssw[i - start] = 0.0 + _dot2(d, 0, n)


def _states(seed: int, stream: int, nblocks: int) -> np.ndarray:
    return block_states(seed, stream, 0, nblocks)


def integrate_area(
    scene: object,
    photosites: object,
    optics: object,
    sampler: Sampler,
    samples_per_photosite: int,
    replicates: int,
    seed: int,
    class_weights: np.ndarray,
    neighbour_sum: NeighbourSum | None = None,
    workers: int | None = None,
) -> Estimate | None:
    """The estimate :func:`service.engine.integrator.integrate_function` gives for the area-only integrand of a
    grid of box photosites under contact optics, computed by the compiled kernel; None where the kernel does
    not apply, or while it is still being loaded by a background :func:`warm_up` (the caller then takes the
    numpy path, which gives the same bytes).

    ``class_weights`` (classes,) is the plan's spectral weight W[c, 0] of each spectral class (1 for a grey
    scene); the integrand is radiance × W[class]."""
    mom = area_moments(
        scene, photosites, optics, sampler, samples_per_photosite, replicates, seed, class_weights, workers=workers
    )
    if mom is None:
        return None
    mean, m2, ssw, shift = mom
    n, R = int(samples_per_photosite), int(replicates)
    count = mean.shape[0]
    # every photosite has R replicates of m samples: read-only broadcast views, no per-photosite memory
    k = np.broadcast_to(np.int64(R), (count,))
    mean, se, dof = pooled_error(mean, m2, ssw, k, n // R, neighbour_sum, out=shift)
    del m2, ssw
    used = np.broadcast_to(np.int64(n), (count,))
    return Estimate(mean=mean, std_error=se, samples_per_photosite=n, replicates=R, samples_used=used, dof=dof)


def area_moments(
    scene: object,
    photosites: object,
    optics: object,
    sampler: Sampler,
    samples_per_photosite: int,
    replicates: int,
    seed: int,
    class_weights: np.ndarray,
    start: int = 0,
    stop: int | None = None,
    workers: int | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray] | None:
    """The replicate moments of photosites ``start`` … ``stop`` − 1 (``start`` a multiple of
    :data:`service.engine.samplers.BLOCK`; default all): ``(mean, m2, ssw, spare)`` as
    :func:`service.engine.integrator.pooled_error` takes them (``ssw`` None for one sample per replicate;
    ``spare`` a buffer of the same shape), the same bits as the whole image's moments of those photosites;
    None where the kernel does not apply (see :func:`integrate_area`)."""
    sc = kernel_scene(scene)
    code = _SAMPLER_CODE.get(type(sampler))
    if sc is None or code is None or not isinstance(optics, Contact):
        return None
    if type(photosites) is not GridPhotosites or type(photosites.aperture) is not BoxAperture:
        return None
    n, R = int(samples_per_photosite), int(replicates)
    if n < 1 or R < 1 or n % R:
        raise ValueError("samples_per_photosite must be a positive multiple of replicates")
    stop = photosites.count if stop is None else min(int(stop), photosites.count)
    start = int(start)
    if start % BLOCK or not 0 <= start <= stop:
        raise ValueError(f"start must be a multiple of {BLOCK} photosites in [0, stop]")
    if "seconds" not in _WARM:
        # still loading in the background (any numba call now would wait for it): the numpy path gives the
        # same bytes without waiting
        if _WARM_LOCK.locked():
            return None
        warm_up()
    m = n // R
    count = stop - start
    nblocks = max(1, -(-count // BLOCK))
    gx, gy = grid_factors(m)
    dummy_s = np.zeros((nblocks, 4), dtype=np.uint64)
    st_a = st_b = st_c = dummy_s
    base_f = np.zeros(2)
    base_u = np.zeros(2, dtype=np.uint64)
    if code == _GRID:
        base_f = np.ascontiguousarray(sampler.samples(0, 1, m, R, 2, seed)[0], dtype=np.float64).reshape(-1)
    elif code == _POISSON:
        base_f = np.ascontiguousarray(periodic_poisson_disk(m, int(seed) & 0xFFFF), dtype=np.float64).reshape(-1)
    elif code == _HALTON:
        base_f = np.ascontiguousarray(_halton_base(m, 2, int(seed) & 0xFFFFFFFF), dtype=np.float64).reshape(-1)
    elif code == _SOBOL:
        base_u = _sobol_base(m, 2, int(seed) & 0xFFFFFFFF).astype(np.uint64).reshape(-1)
    elif code == _OWEN:
        base_u = _sobol_reversed_ints(m, 2).astype(np.uint64).reshape(-1)
    b0 = start // BLOCK
    if code != _GRID:
        st_a = block_states(seed, sampler.stream, b0, nblocks)
    if code == _MJ:
        st_b = block_states(seed, sampler.stream + 10, b0, nblocks)
        st_c = block_states(seed, sampler.stream + 20, b0, nblocks)
    classes = photosites.classes if photosites.classes is not None else np.zeros((1, 1), dtype=np.int64)
    classes = np.ascontiguousarray(classes, dtype=np.int64)
    wcls = np.ascontiguousarray(class_weights, dtype=np.float64)
    shift = np.empty(count)
    dmean = np.empty(count)
    m2 = np.empty(count)
    ssw = np.empty(count if m > 1 else 1)
    code_s, sp = sc
    if workers is not None:  # numba's threads for this call (after the warm-up: it may hold numba's locks)
        numba.set_num_threads(max(1, min(int(workers), int(getattr(numba.config, "NUMBA_NUM_THREADS", 1)))))
    lock = _RUN_LOCK if not _WARM.get("threadsafe") else _NO_LOCK
    with lock:
        _run(
            code,
            R,
            m,
            gx,
            gy,
            st_a,
            st_b,
            st_c,
            base_f,
            base_u,
            code_s,
            sp,
            stop,
            photosites.columns,
            photosites.rows,
            float(photosites.pitch_x_m),
            float(photosites.pitch_y_m),
            float(photosites.aperture.width_m),
            float(photosites.aperture.height_m),
            classes,
            wcls,
            shift,
            dmean,
            m2,
            ssw,
            start,
        )
    mean = dmean
    mean += shift
    return mean, m2, (ssw if m > 1 else None), shift


def plan_applies(plan: ImagingPlan, optics: object, output_matrix: np.ndarray | None = None, channels: int = 1) -> bool:
    """True where the plan samples the area only (two columns of u), the rest exact or dropped without a
    per-sample factor: no time, wavelength or direction columns, no PSF, no closed-form area, no flicker
    factor, contact optics, one channel and no output matrix."""
    return (
        plan.dims == 2
        and set(plan.columns) == {"area"}
        and plan.columns["area"] == slice(0, 2)
        and not plan.area_closed_form
        and not plan.flicker_exact
        and not plan.diffraction
        and plan.psf is None
        and not plan.direction_closed_form
        and isinstance(optics, Contact)
        and output_matrix is None
        and int(channels) == 1
    )


def integrate_plan_area(
    scene: object,
    photosites: object,
    optics: object,
    responses: list[Spectrum] | tuple[Spectrum, ...],
    plan: ImagingPlan,
    sampler: Sampler,
    samples_per_photosite: int,
    replicates: int,
    seed: int,
    *,
    output_matrix: np.ndarray | None = None,
    channels: int = 1,
    neighbour_sum: NeighbourSum | None = None,
    workers: int = 2,
) -> Estimate | None:
    """:func:`integrate_area` for a made plan (the request path's hook), or None where the kernel does not
    apply.  The class weights are the plan's own (:func:`service.engine.imaging.spectral_weights`, as
    :func:`service.engine.imaging.make_integrand` computes them); ``workers`` bounds numba's threads."""
    if not plan_applies(plan, optics, output_matrix, channels) or kernel_scene(scene) is None:
        return None
    basis = spectral_basis(scene)
    if basis is not None and len(basis) != 1:
        return None
    W, _ = spectral_weights(list(responses), basis)
    return integrate_area(
        scene, photosites, optics, sampler, samples_per_photosite, replicates, seed, W[:, 0], neighbour_sum, workers
    )


_WARM: dict[str, float] = {}
_WARM_LOCK = threading.Lock()
_RUN_LOCK = threading.Lock()  # numba's workqueue layer must not run two parallel kernels at once
_NO_LOCK = contextlib.nullcontext()


def _run(*args: Any) -> None:
    _area_kernel(*args)


def warm_up() -> float:
    """Compile (or load from numba's on-disk cache) the kernels on a tiny problem; returns the seconds spent.
    Safe to call from a background thread at start-up; later calls return at once."""
    with _WARM_LOCK:
        if "seconds" in _WARM:
            return _WARM["seconds"]
        t0 = time.perf_counter()
        sites = GridPhotosites(2, 2, 1e-6, 1e-6, BoxAperture(1e-6, 1e-6))
        _WARM["threadsafe"] = 0.0
        with _RUN_LOCK:
            for sampler in (JitteredSampler(), MultiJitteredSampler()):
                _warm_one(sites, sampler)
        _WARM["threadsafe"] = 1.0 if numba.threading_layer() in ("tbb", "omp") else 0.0
        _WARM["seconds"] = time.perf_counter() - t0
        return _WARM["seconds"]


def _warm_one(sites: GridPhotosites, sampler: Sampler) -> None:
    """One tiny run of the kernel (compiles it, or loads it from numba's cache)."""
    states = _states(1, sampler.stream, 1)
    out = [np.empty(4) for _ in range(4)]
    _area_kernel(
        _SAMPLER_CODE[type(sampler)],
        2,
        2,
        2,
        1,
        states,
        states,
        states,
        np.zeros(2),
        np.zeros(2, dtype=np.uint64),
        _ZONE,
        np.array([1e9, 1.0, 0.0]),
        4,
        2,
        2,
        1e-6,
        1e-6,
        1e-6,
        1e-6,
        np.zeros((1, 1), dtype=np.int64),
        np.ones(1),
        out[0],
        out[1],
        out[2],
        out[3],
        0,
    )


def warm_up_seconds() -> float | None:
    """Seconds the warm-up took (None before it finished)."""
    return _WARM.get("seconds")
