"""Compiled sample kernels for the analytic scene families: the same estimate as the numpy path, fused.

For the common requests — a grid of box photosites imaging an analytic scene (zone plate, slanted edge,
checkerboard, grating, uniform; optionally with a separable spectrum, flicker or motion) in contact, through a
pinhole or through a thin lens, with the area sampled and, where the plan says so, the lens pupil, the shutter
time and the wavelength — the numpy path (:func:`service.engine.integrator.integrate_function` over
:func:`service.engine.imaging.make_integrand`) makes full-tile temporaries for the canonical samples, the sample
points, the radiances, the deviations and the replicate means.  :func:`integrate_plan_area` does the same work
in one numba kernel, parallel over blocks of :data:`service.engine.samplers.BLOCK` photosites, per photosite and
in registers:

1. the sampler's canonical points in every dimension of the plan from the very same counter-keyed streams
   (numpy's SeedSequence + PCG64 re-implemented bit for bit in :mod:`service.engine.kernels_rng`), for every
   sampler of :mod:`service.engine.samplers`, with the same padding of dimensions beyond two (the cached base
   patterns — scrambled Sobol, Halton, Poisson-disk, grid — are computed by the samplers themselves and
   passed in);
2. the box aperture's offsets; the optics' map to the scene plane and weight (pinhole: chief ray and cos⁴θ;
   thin lens: Shirley–Chiu concentric pupil point, the ray to the conjugate point and cos⁴θ·πa²/s_i²/G₀);
   the shutter's time (box or trapezoid, rolling line delay) and the scene's motion and flicker at it; the
   scene's radiance; the wavelength drawn ∝ Q_c(λ)·λ from the class's tabulated inverse CDF (numpy's ``interp``
   re-implemented) and the spectrum at it, or the plan's exact spectral weight of the photosite's class; the
   exact per-row flicker factor of a box shutter — each with the same floating-point operations in the same
   order as the numpy path;
3. the per-replicate moments of :class:`service.engine.integrator._Moments` (shifted data, replicate means,
   Chan–Golub–LeVeque M2, within-replicate sum of squares), with each sum formed in the order numpy's
   ``einsum`` forms it (two interleaved partial sums, as its baseline SIMD loop), so that the moments are the
   same bits;

and then hands the moments to the one error model, :func:`service.engine.integrator.pooled_error`.  The result
is therefore identical, byte for byte, to the numpy path's (tests/test_kernels*.py compare both on every
sampler, scene family, optics, shutter and spectral case; fastmath is off).  Anything else — other photosites or
apertures, diffraction or a PSF, the thin lens's closed-form direction, adaptive rounds, more than one channel
or an output matrix — makes :func:`fallback_reason` name the reason, and the caller uses the numpy path.

numba's on-disk cache is keyed by the file that defines a function, so a change to
:mod:`service.engine.kernels_rng` alone (whose functions the kernel inlines) would leave a stale compiled kernel
in the cache; the kernel is therefore made by a factory whose closure holds :data:`SOURCE_VERSION`, a hash of
both sources, which numba puts into the cache key.

References
----------
Chan, T. F., Golub, G. H. & LeVeque, R. J. (1983). Algorithms for computing the sample variance: analysis and
recommendations. *The American Statistician*, 37(3), 242–247. https://doi.org/10.1080/00031305.1983.10483115

Lam, S. K., Pitrou, A. & Seibert, S. (2015). Numba: a LLVM-based Python JIT compiler. *Proceedings of the
Second Workshop on the LLVM Compiler Infrastructure in HPC*, 1–6. https://doi.org/10.1145/2833157.2833162

Shirley, P. & Chiu, K. (1997). A low distortion map between disk and square. *Journal of Graphics
Tools*, 2(3), 45–52. https://doi.org/10.1080/10867651.1997.10487479
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import math
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numba
import numpy as np

from service.engine import kernels_rng
from service.engine.imaging import ImagingPlan, WavelengthSampler, spectral_weights
from service.engine.integrator import Estimate, pooled_error
from service.engine.kernels_rng import block_states, draw_double, draw_uint64
from service.engine.optics import Contact, Pinhole, ThinLens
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
from service.engine.scenes import (
    Checkerboard,
    Flicker,
    Grating,
    Moving,
    SlantedEdge,
    Spectral,
    Uniform,
    ZonePlate,
    spectral_basis,
)
from service.engine.shutter import Shutter, flicker_exposure_factor
from service.engine.spectra import Spectrum

__all__ = [
    "CHECK_SAMPLES",
    "SOURCE_VERSION",
    "area_moments_plan",
    "fallback_reason",
    "integrate_area",
    "integrate_plan_area",
    "kernel_scene",
    "plan_applies",
    "source_version",
    "warm_up",
    "warm_up_seconds",
]

log = logging.getLogger("sensorium.kernels")

#: samples between two calls of a ``check`` callback (about 0.1 s of kernel time on two cores)
CHECK_SAMPLES = 1 << 22


def source_version(*paths: Path | str) -> int:
    """A 56-bit hash (an int numba freezes as a constant) of the bytes of the given source files."""
    h = hashlib.sha256()
    for p in paths:
        h.update(Path(p).read_bytes())
        h.update(b"\0")
    return int.from_bytes(h.digest()[:7], "little")


#: hash of this module's and :mod:`service.engine.kernels_rng`'s sources: part of the kernel's numba cache key
SOURCE_VERSION: int = source_version(__file__, kernels_rng.__file__)

_U64 = np.uint64
_M32 = _U64(0xFFFFFFFF)
_LK0 = _U64(0x6C50B47C)
_LK1 = _U64(0xB82F1E52)
_LK2 = _U64(0xC7AFE638)
_LK3 = _U64(0x8D22F6E6)
_PI4 = math.pi / 4
_PI2 = math.pi / 2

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
# optics codes
_CONTACT, _PINHOLE, _LENS, _LENS_INF = range(4)
# integer parameters (ip) and float parameters (fp) of the kernel, by index
(
    _I_SAMPLER, _I_R, _I_M, _I_GX, _I_GY, _I_D, _I_SCENE, _I_FIRST, _I_STOP, _I_COLUMNS, _I_ROWS, _I_OPTICS,
    _I_DCOL, _I_TCOL, _I_LCOL, _I_TRAP, _I_MOTION, _I_FLICK, _I_ROWFAC, _I_SPD, _I_N,
) = range(21)  # fmt: skip
(
    _F_PX, _F_PY, _F_W, _F_H, _F_A, _F_SI, _F_SO, _F_DIST, _F_K1, _F_K2, _F_G0, _F_T, _F_OPEN, _F_CLOSE,
    _F_AREA, _F_C1, _F_C2, _F_LD, _F_START, _F_OPEN2, _F_CLOSE2, _F_OPENH, _F_OMEGA, _F_RCX, _F_RCY, _F_VX,
    _F_VY, _F_FC, _F_FM, _F_FPH, _F_N,
) = range(31)  # fmt: skip


def kernel_scene(scene: object) -> tuple[int, np.ndarray] | None:
    """(scene code, float64 parameters) of the analytic base scene the kernels evaluate, or None.  A
    :class:`Spectral` wrapper is looked through (its spectrum enters as the plan's class weights, or at the
    sampled wavelength); motion and flicker wrappers are not (see :func:`_scene_chain`)."""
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


def _scene_chain(scene: object) -> tuple[Moving | None, Flicker | None, object] | str:
    """(motion, flicker, analytic base) of a scene as the request path builds it — Spectral(Moving(Flicker(
    base))), each wrapper optional — or the reason the kernel does not evaluate it."""
    while isinstance(scene, Spectral):
        scene = scene.base
    motion = flicker = None
    if type(scene) is Moving:
        motion, scene = scene, scene.base
    if type(scene) is Flicker:
        flicker, scene = scene, scene.base
    if motion is not None and flicker is not None:
        # not fused in the kernel: the numpy path evaluates the flicker at each sample's time inside the motion
        return "a moving, flickering scene"
    if kernel_scene(scene) is None:
        return f"scene {type(scene).__name__} (not an analytic test chart)"
    return motion, flicker, scene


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


@numba.njit(cache=True, inline="always")
def _interp(x: float, xp: np.ndarray, fp: np.ndarray, left: float, right: float) -> float:  # pragma: no cover
    """``np.interp(x, xp, fp, left, right)`` for one x, operation for operation (numpy's ``arr_interp``: the
    interval j with xp[j] ≤ x < xp[j+1], slope·(x − xp[j]) + fp[j], its NaN fall-backs); 0 for an empty table."""
    n = xp.shape[0]
    if n == 0:
        return 0.0
    if x != x:
        return x
    if x > xp[n - 1]:
        return right
    if x < xp[0]:
        return left
    lo = 0
    hi = n
    while lo < hi:
        mid = lo + ((hi - lo) >> 1)
        if x >= xp[mid]:
            lo = mid + 1
        else:
            hi = mid
    j = lo - 1
    if j == n - 1 or xp[j] == x:
        return float(fp[j])
    slope = (fp[j + 1] - fp[j]) / (xp[j + 1] - xp[j])
    r = slope * (x - xp[j]) + fp[j]
    if r != r:
        r = slope * (x - xp[j + 1]) + fp[j + 1]
        if r != r and fp[j] == fp[j + 1]:
            r = fp[j]
    return float(r)


@numba.njit(cache=True, inline="always")
def _argsort_any(keys: np.ndarray, n: int, out: np.ndarray) -> None:  # pragma: no cover - compiled
    """out[0:n] = argsort(keys[0:n]) (distinct keys: numpy's permutation, whatever the sort)."""
    if n <= 48:
        _argsort_small(keys, 0, n, out)
    else:
        p = np.argsort(keys[:n])
        for i in range(n):
            out[i] = p[i]


def _make_kernel(version: int, general: bool) -> Any:
    """The kernel; ``version`` (:data:`SOURCE_VERSION`) sits in its closure, so numba's cache key holds it.
    ``general`` False compiles the area-only kernel (two dimensions, contact, no time, wavelength, motion,
    flicker or row factor: the branches for them folded away at compile time)."""

    @numba.njit(cache=True, parallel=True)
    def kernel(  # pragma: no cover - compiled
        ip: np.ndarray,
        fp: np.ndarray,
        st: np.ndarray,
        base_f: np.ndarray,
        base_u: np.ndarray,
        sp: np.ndarray,
        classes: np.ndarray,
        wcls: np.ndarray,
        rowfac: np.ndarray,
        cdfs: np.ndarray,
        grid: np.ndarray,
        spd_w: np.ndarray,
        spd_v: np.ndarray,
        wline: np.ndarray,
        shift: np.ndarray,
        dmean: np.ndarray,
        m2: np.ndarray,
        ssw: np.ndarray,
    ) -> None:
        if version < 0:  # never true: keeps the sources' hash in the closure (numba's cache key)
            return
        sampler = ip[0]
        R = ip[1]
        m = ip[2]
        gx = ip[3]
        gy = ip[4]
        D = ip[5]
        scene = ip[6]
        first_i = ip[7]
        stop = ip[8]
        columns = ip[9]
        rows = ip[10]
        optics = ip[11]
        dcol = ip[12]
        tcol = ip[13]
        lcol = ip[14]
        trap = ip[15]
        motion = ip[16]
        flick = ip[17]
        use_rowfac = ip[18]
        use_spd = ip[19]
        if not general:  # compile-time constants of the area-only kernel
            D = 2
            optics = 0
            tcol = -1
            lcol = -1
            motion = 0
            flick = 0
            use_rowfac = 0
        pitch_x = fp[0]
        pitch_y = fp[1]
        width = fp[2]
        height = fp[3]
        o_a = fp[4]
        o_si = fp[5]
        o_so = fp[6]
        o_d = fp[7]
        o_k1 = fp[8]
        o_k2 = fp[9]
        o_g0 = fp[10]
        s_T = fp[11]
        s_open = fp[12]
        s_close = fp[13]
        s_area = fp[14]
        s_c1 = fp[15]
        s_c2 = fp[16]
        s_ld = fp[17]
        s_start = fp[18]
        s_open2 = fp[19]
        s_close2 = fp[20]
        s_openh = fp[21]
        mo_w = fp[22]
        mo_cx = fp[23]
        mo_cy = fp[24]
        mo_vx = fp[25]
        mo_vy = fp[26]
        fl_c = fp[27]
        fl_m = fp[28]
        fl_ph = fp[29]
        n = R * m
        extra = D - 2
        pad = extra > 0 and (sampler == 2 or sampler == 3 or sampler == 7)
        first_block = first_i // 1024
        nblocks = (stop - first_i + 1023) // 1024
        pr = classes.shape[0]
        pc = classes.shape[1]
        inv_m = 1.0 / m
        inv_r = 1.0 / R
        inv_gx = 1.0 / gx
        inv_gy = 1.0 / gy
        half_c = 0.5 * (columns - 1)
        half_r = 0.5 * (rows - 1)
        si2 = o_si * o_si
        g0_ = grid[0]
        g1_ = grid[grid.shape[0] - 1]
        for b in numba.prange(nblocks):
            a_hi, a_lo, a_ih, a_il = st[0, b, 0], st[0, b, 1], st[0, b, 2], st[0, b, 3]
            b_hi, b_lo, b_ih, b_il = st[1, b, 0], st[1, b, 1], st[1, b, 2], st[1, b, 3]
            c_hi, c_lo, c_ih, c_il = st[2, b, 0], st[2, b, 1], st[2, b, 2], st[2, b, 3]
            p_hi, p_lo, p_ih, p_il = st[3, b, 0], st[3, b, 1], st[3, b, 2], st[3, b, 3]
            k_hi, k_lo, k_ih, k_il = st[4, b, 0], st[4, b, 1], st[4, b, 2], st[4, b, 3]
            half = _U64(0)  # the buffered upper half of a 64-bit draw (numpy's next_uint32)
            has_half = False
            cx = np.empty(m)
            cy = np.empty(m)
            for j in range(m):
                cx[j] = (j % gx) / gx
                cy[j] = (j // gx) / gy
            u = np.empty(D * n)
            d = np.empty(n)
            rep = np.empty(R)
            dev = np.empty(R)
            keys = np.empty((gx + gy) * R)
            px = np.empty(gx, dtype=np.int64)
            py = np.empty(gy, dtype=np.int64)
            sh = np.empty(D * R)
            ush = np.empty(D * R, dtype=np.uint64)
            pj = np.empty(max(1, n * extra))
            pk = np.empty(max(1, n * extra))
            tk = np.empty(m)
            perm = np.empty(m, dtype=np.int64)
            lo = (first_block + b) * 1024
            if lo < first_i:
                lo = first_i
            hi = min(stop, (first_block + b + 1) * 1024)
            for i in range(lo, hi):
                # --- canonical points u[D·(r·m + j) + c]
                if sampler == 0:  # grid: the same (R, m, D) pattern everywhere
                    for q in range(D * n):
                        u[q] = base_f[q]
                elif sampler == 1:  # random: (R, m, D) uniform doubles
                    for q in range(D * n):
                        u[q], a_hi, a_lo = draw_double(a_hi, a_lo, a_ih, a_il)
                elif sampler == 2:  # jittered: jit · size + corner
                    for r in range(R):
                        for j in range(m):
                            q = D * (r * m + j)
                            jx, a_hi, a_lo = draw_double(a_hi, a_lo, a_ih, a_il)
                            jy, a_hi, a_lo = draw_double(a_hi, a_lo, a_ih, a_il)
                            u[q] = jx * inv_gx + cx[j]
                            u[q + 1] = jy * inv_gy + cy[j]
                elif sampler == 3 or sampler == 5:  # poisson_disk (2-D) / halton (D-D): base + shift, wrapped
                    db = 2 if sampler == 3 else D
                    for q in range(db * R):
                        sh[q], a_hi, a_lo = draw_double(a_hi, a_lo, a_ih, a_il)
                    for r in range(R):
                        for j in range(m):
                            q = D * (r * m + j)
                            for c in range(db):
                                v = base_f[db * j + c] + sh[db * r + c]
                                u[q + c] = v - 1.0 if v >= 1.0 else v
                elif sampler == 4 or sampler == 6:  # sobol (XOR shift) / owen_sobol (hashed scramble)
                    for q in range(D * R):  # full-range uint32: the low half of a 64-bit draw, then its high half
                        if has_half:
                            ush[q] = half
                            has_half = False
                        else:
                            v64, a_hi, a_lo = draw_uint64(a_hi, a_lo, a_ih, a_il)
                            ush[q] = v64 & _M32
                            half = v64 >> _U64(32)
                            has_half = True
                    for r in range(R):
                        for j in range(m):
                            q = D * (r * m + j)
                            for c in range(D):
                                if sampler == 4:
                                    bits = base_u[D * j + c] ^ ush[D * r + c]
                                else:
                                    x = (base_u[D * j + c] + ush[D * r + c]) & _M32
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
                            q = D * (r * m + j)
                            ci = j % gx
                            cj = j // gx
                            jx, a_hi, a_lo = draw_double(a_hi, a_lo, a_ih, a_il)
                            jy, a_hi, a_lo = draw_double(a_hi, a_lo, a_ih, a_il)
                            x0 = (ci + (py[cj] + jx) / gy) / gx
                            y0 = (cj + (px[ci] + jy) / gx) / gy
                            u[q] = min(x0, 0.9999999999999999)
                            u[q + 1] = min(y0, 0.9999999999999999)
                if pad:  # dimensions beyond 2: 1-D strata permuted per replicate and dimension (_pad_dims)
                    for q in range(n * extra):
                        pj[q], p_hi, p_lo = draw_double(p_hi, p_lo, p_ih, p_il)
                    for q in range(n * extra):
                        pk[q], k_hi, k_lo = draw_double(k_hi, k_lo, k_ih, k_il)
                    for r in range(R):
                        for e in range(extra):
                            for j in range(m):
                                tk[j] = pk[(r * m + j) * extra + e]
                            _argsort_any(tk, m, perm)
                            for j in range(m):
                                q = r * m + j
                                u[D * q + 2 + e] = (perm[j] + pj[q * extra + e]) / m
                # --- sample points, optics, time, radiance, weights
                row = i // columns
                col = i - row * columns
                xc = (col - half_c) * pitch_x
                yc = (half_r - row) * pitch_y
                cls = classes[row % pr, col % pc]
                w = wcls[cls]
                wl_add = wline[cls]
                fr = rowfac[row] if use_rowfac else 1.0
                rowf = float(row)
                first = 0.0
                for q in range(n):
                    o = D * q
                    xs = (u[o] - 0.5) * width + xc
                    ys = (0.5 - u[o + 1]) * height + yc
                    t = 0.0
                    if tcol >= 0:
                        ut = u[o + tcol]
                        if trap == 0:
                            t = ut * s_T
                        elif ut < s_c1:
                            t = math.sqrt(max(s_open2 * ut * s_area, 0.0)) if s_open > 0 else 0.0
                        elif ut <= s_c2:
                            t = s_openh + ut * s_area
                        else:
                            t = s_T - math.sqrt(max(s_close2 * (1.0 - ut) * s_area, 0.0)) if s_close > 0 else s_T
                        if s_ld != 0.0:
                            t = t + rowf * s_ld
                        if s_start != 0.0:
                            t = t + s_start
                    wo = 1.0
                    if optics == 0:
                        qx = xs
                        qy = ys
                    elif optics == 1:  # pinhole: the chief ray, cos⁴θ
                        r2 = xs * xs + ys * ys + o_k1
                        cw = o_k1 / r2
                        wo = cw * cw
                        qx = xs * o_k2
                        qy = ys * o_k2
                    else:  # thin lens: a concentric pupil point, the ray to the conjugate point
                        ua = 2.0 * u[o + dcol] - 1.0
                        vb = 2.0 * u[o + dcol + 1] - 1.0
                        if abs(ua) > abs(vb):
                            rr = ua
                            phi = _PI4 * (vb / ua)
                        else:
                            rr = vb
                            phi = 0.0 if (ua == 0.0 and vb == 0.0) else _PI2 - _PI4 * (ua / vb)
                        lx = rr * math.cos(phi) * o_a
                        ly = rr * math.sin(phi) * o_a
                        ppx = -xs
                        ppy = -ys
                        ddx = lx - ppx
                        ddy = ly - ppy
                        r2 = ddx * ddx + ddy * ddy + si2
                        cw = si2 / r2
                        wo = cw * cw * o_k1 / o_g0
                        if optics == 2:
                            fx = -ppx * o_so / o_si
                            fy = -ppy * o_so / o_si
                            qx = lx + (fx - lx) * o_k2
                            qy = ly + (fy - ly) * o_k2
                        else:
                            qx = lx + (-ppx / o_si) * o_d
                            qy = ly + (-ppy / o_si) * o_d
                    if motion != 0:
                        if motion == 2:  # rotation by −ω t about the centre
                            ang = mo_w * t
                            ca = math.cos(ang)
                            sa = math.sin(ang)
                            mdx = qx - mo_cx
                            mdy = qy - mo_cy
                            qx = ca * mdx - sa * mdy + mo_cx
                            qy = sa * mdx + ca * mdy + mo_cy
                        qx = qx - mo_vx * t
                        qy = qy - mo_vy * t
                    val = _radiance(scene, sp, qx, qy)
                    if flick != 0:
                        val = val * (1.0 + fl_m * math.sin(fl_c * t + fl_ph))
                    if lcol >= 0:
                        if use_spd != 0:
                            lam = _interp(u[o + lcol], cdfs[cls], grid, g0_, g1_)
                            val = val * (_interp(lam, spd_w, spd_v, 0.0, 0.0) + wl_add)
                    else:
                        val = val * w
                    if use_rowfac != 0:
                        val = val * fr
                    if optics != 0:
                        val = val * wo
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
                k = i - first_i
                shift[k] = first
                dmean[k] = bmean
                m2[k] = 0.0 + _dot2(dev, 0, R)
                if m > 1:
                    for r in range(R):
                        rm = rep[r]
                        for j in range(m):
                            d[r * m + j] -= rm
                    ssw[k] = 0.0 + _dot2(d, 0, n)

    return kernel


_kernel = _make_kernel(SOURCE_VERSION, True)
_area_kernel = _make_kernel(SOURCE_VERSION, False)


def _area_only(ip: np.ndarray) -> bool:
    """True where the area-only kernel computes the same (two dimensions, contact, nothing else sampled)."""
    return bool(
        ip[_I_D] == 2
        and ip[_I_OPTICS] == _CONTACT
        and ip[_I_TCOL] < 0
        and ip[_I_LCOL] < 0
        and ip[_I_MOTION] == 0
        and ip[_I_FLICK] == 0
        and ip[_I_ROWFAC] == 0
    )


def _states(seed: int, stream: int, first_block: int, nblocks: int) -> np.ndarray:
    return block_states(seed, stream, first_block, nblocks)


def _plan_reason(plan: ImagingPlan, optics: object, output_matrix: np.ndarray | None, channels: int) -> str | None:
    """Why the plan is outside the kernel (None: inside)."""
    if plan.dims == 0:
        return "nothing sampled"
    if plan.columns.get("area") != slice(0, 2) or plan.area_closed_form:
        return "the area is not sampled"
    if plan.diffraction or plan.psf is not None:
        return "a point-spread function (diffraction)"
    if plan.direction_closed_form:
        return "the thin lens's closed-form direction integral"
    if output_matrix is not None or int(channels) != 1:
        return "more than one output channel"
    if not isinstance(optics, (Contact, Pinhole, ThinLens)):
        return f"optics {type(optics).__name__}"
    direction = plan.columns.get("direction")
    if isinstance(optics, ThinLens):
        if direction is None or direction.stop - direction.start != 2:
            return "a thin lens without its two pupil columns"
    elif direction is not None:
        return "direction columns without a pupil"
    for dim, cols in plan.columns.items():
        if dim not in ("area", "direction", "time", "wavelength"):
            return f"an unknown sampled dimension {dim!r}"
        if dim in ("time", "wavelength") and cols.stop - cols.start != 1:
            return f"{dim} sampled in {cols.stop - cols.start} columns"
    return None


def plan_applies(plan: ImagingPlan, optics: object, output_matrix: np.ndarray | None = None, channels: int = 1) -> bool:
    """True where the plan's shape is one the kernel integrates: the area sampled (two columns of u), and
    optionally the thin lens's pupil (two), the shutter time (one) and the wavelength (one); no PSF, no
    closed-form area or direction; contact, pinhole or thin-lens optics; one channel, no output matrix."""
    return _plan_reason(plan, optics, output_matrix, channels) is None


def _setup(
    scene: object,
    photosites: object,
    optics: object,
    shutter: Shutter | None,
    responses: list[Spectrum] | tuple[Spectrum, ...],
    plan: ImagingPlan,
    sampler: Sampler,
    n: int,
    R: int,
    seed: int,
    first: int,
    stop: int | None,
    class_weights: np.ndarray | None = None,
) -> tuple[Any, ...] | str:
    """The kernel's arguments (all but the outputs), or the reason it does not apply."""
    code = _SAMPLER_CODE.get(type(sampler))
    if code is None:
        return f"sampler {type(sampler).__name__}"
    if type(photosites) is not GridPhotosites or type(photosites.aperture) is not BoxAperture:
        aperture = getattr(photosites, "aperture", None)
        return f"photosites {type(photosites).__name__} with a {type(aperture).__name__} aperture"
    chain = _scene_chain(scene)
    if isinstance(chain, str):
        return chain
    motion, flicker, base = chain
    sc = kernel_scene(base)
    assert sc is not None  # _scene_chain checked it
    basis = spectral_basis(scene)
    if basis is not None and len(basis) != 1:
        return "a spectral basis of more than one spectrum"
    tcol = plan.columns["time"].start if "time" in plan.columns else -1
    lcol = plan.columns["wavelength"].start if "wavelength" in plan.columns else -1
    dcol = plan.columns["direction"].start if "direction" in plan.columns else -1
    if (tcol >= 0 or plan.flicker_exact) and shutter is None:
        return "no shutter given for the sampled time"
    if motion is not None and tcol < 0:
        return "a moving scene without sampled time"
    if flicker is not None and tcol < 0 and not plan.flicker_exact:
        return "a flickering scene without sampled time"
    if n < 1 or R < 1 or n % R:
        raise ValueError("samples_per_photosite must be a positive multiple of replicates")
    count = photosites.count
    stop = count if stop is None else int(stop)
    first = int(first)
    if first % BLOCK or not 0 <= first <= stop <= count:
        raise ValueError("first must be a multiple of BLOCK and 0 ≤ first ≤ stop ≤ count")
    m = n // R
    D = int(plan.dims)
    gx, gy = grid_factors(m)
    ip = np.zeros(_I_N, dtype=np.int64)
    fp = np.zeros(_F_N, dtype=np.float64)
    ip[[_I_SAMPLER, _I_R, _I_M, _I_GX, _I_GY, _I_D, _I_SCENE]] = code, R, m, gx, gy, D, sc[0]
    ip[[_I_FIRST, _I_STOP, _I_COLUMNS, _I_ROWS]] = first, stop, photosites.columns, photosites.rows
    ip[[_I_DCOL, _I_TCOL, _I_LCOL]] = dcol, tcol, lcol
    fp[[_F_PX, _F_PY]] = float(photosites.pitch_x_m), float(photosites.pitch_y_m)
    fp[[_F_W, _F_H]] = float(photosites.aperture.width_m), float(photosites.aperture.height_m)
    # optics: the same Python-float constants the numpy path forms
    if isinstance(optics, Pinhole):
        f, dist = optics.focal_length_m, optics.scene_distance_m
        ip[_I_OPTICS] = _PINHOLE
        fp[_F_K1], fp[_F_K2] = f * f, dist / f
    elif isinstance(optics, ThinLens):
        a, si, dist = optics.pupil_radius_m, optics.image_distance_m, optics.scene_distance_m
        ip[_I_OPTICS] = _LENS_INF if math.isinf(optics.focus_distance_m) else _LENS
        fp[[_F_A, _F_SI, _F_DIST, _F_K1, _F_G0]] = a, si, dist, math.pi * a * a / (si * si), optics.throughput_sr
        if not math.isinf(optics.focus_distance_m):
            so = optics.focus_distance_m
            fp[_F_SO], fp[_F_K2] = so, dist / so
    # shutter
    rowfac = np.ones(1)
    if shutter is not None:
        T, a, b = shutter.exposure_s, shutter.open_s, shutter.close_s
        fp[[_F_T, _F_OPEN, _F_CLOSE, _F_LD, _F_START]] = T, a, b, shutter.line_delay_s, shutter.start_s
        if not (a == 0 and b == 0):
            area = T - 0.5 * (a + b)
            ip[_I_TRAP] = 1
            fp[[_F_AREA, _F_C1, _F_C2]] = area, 0.5 * a / area, (T - b - 0.5 * a) / area
            fp[[_F_OPEN2, _F_CLOSE2, _F_OPENH]] = 2.0 * a, 2.0 * b, 0.5 * a
        if plan.flicker_exact:
            if flicker is None:
                return "an exact flicker factor without a flickering scene"
            rows = np.arange(photosites.rows, dtype=np.int64)
            rowfac = np.ascontiguousarray(
                flicker_exposure_factor(
                    shutter,
                    flicker.frequency_hz,
                    flicker.modulation,
                    flicker.phase_rad,
                    shutter.start_s + rows * shutter.line_delay_s,
                ),
                dtype=np.float64,
            )
            ip[_I_ROWFAC] = 1
    if motion is not None:
        ip[_I_MOTION] = 2 if motion.angular_velocity_rad_s else 1
        fp[_F_OMEGA] = -motion.angular_velocity_rad_s
        fp[[_F_RCX, _F_RCY]] = motion.rotation_center_m
        fp[[_F_VX, _F_VY]] = motion.velocity_m_s
    if flicker is not None and not plan.flicker_exact:
        ip[_I_FLICK] = 1
        fp[[_F_FC, _F_FM, _F_FPH]] = 2 * math.pi * flicker.frequency_hz, flicker.modulation, flicker.phase_rad
    # spectrum: the plan's class weights, or (sampled λ) the inverse CDFs, the spectrum and its lines' weights
    if class_weights is not None and lcol < 0:
        wcls = np.ascontiguousarray(class_weights, dtype=np.float64)
        wline = np.zeros_like(wcls)
    else:
        W, WL = spectral_weights(list(responses), basis)
        wcls = np.ascontiguousarray(W[:, 0], dtype=np.float64)
        wline = np.ascontiguousarray(WL[:, 0], dtype=np.float64)
    cdfs = np.zeros((1, 2))
    grid = np.zeros(2)
    spd_w = np.zeros(0)
    spd_v = np.zeros(0)
    if lcol >= 0 and basis is not None:
        ws = WavelengthSampler(list(responses))
        cdfs = np.ascontiguousarray(np.stack(ws.cdfs), dtype=np.float64)
        grid = np.ascontiguousarray(ws.grid, dtype=np.float64)
        spd_w = np.ascontiguousarray(basis[0].wavelengths_nm, dtype=np.float64)
        spd_v = np.ascontiguousarray(basis[0].values, dtype=np.float64)
        ip[_I_SPD] = 1
    # the sampler's base patterns and streams
    base_f = np.zeros(2)
    base_u = np.zeros(2, dtype=np.uint64)
    if code == _GRID:
        base_f = np.ascontiguousarray(sampler.samples(0, 1, m, R, D, seed)[0], dtype=np.float64).reshape(-1)
    elif code == _POISSON:
        base_f = np.ascontiguousarray(periodic_poisson_disk(m, int(seed) & 0xFFFF), dtype=np.float64).reshape(-1)
    elif code == _HALTON:
        base_f = np.ascontiguousarray(_halton_base(m, D, int(seed) & 0xFFFFFFFF), dtype=np.float64).reshape(-1)
    elif code == _SOBOL:
        base_u = _sobol_base(m, D, int(seed) & 0xFFFFFFFF).astype(np.uint64).reshape(-1)
    elif code == _OWEN:
        base_u = _sobol_reversed_ints(m, D).astype(np.uint64).reshape(-1)
    b0 = first // BLOCK
    nblocks = max(1, -(-(stop - first) // BLOCK))
    st = np.zeros((5, nblocks, 4), dtype=np.uint64)
    if code != _GRID:
        st[0] = _states(seed, sampler.stream, b0, nblocks)
    if code == _MJ:
        st[1] = _states(seed, sampler.stream + 10, b0, nblocks)
        st[2] = _states(seed, sampler.stream + 20, b0, nblocks)
    if D > 2 and code in (_JITTERED, _POISSON, _MJ):
        st[3] = _states(seed, sampler.stream + 100, b0, nblocks)
        st[4] = _states(seed, sampler.stream + 200, b0, nblocks)
    classes = photosites.classes if photosites.classes is not None else np.zeros((1, 1), dtype=np.int64)
    classes = np.ascontiguousarray(classes, dtype=np.int64)
    _, sp = sc
    return (ip, fp, st, base_f, base_u, sp, classes, wcls, rowfac, cdfs, grid, spd_w, spd_v, wline)


def fallback_reason(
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
    shutter: Shutter | None = None,
    output_matrix: np.ndarray | None = None,
    channels: int = 1,
) -> str | None:
    """Why the compiled kernel does not integrate this plan (None: it does)."""
    why = _plan_reason(plan, optics, output_matrix, channels)
    if why is None:
        setup = _setup(
            scene, photosites, optics, shutter, responses, plan, sampler,
            int(samples_per_photosite), int(replicates), seed, 0, None,
        )  # fmt: skip
        why = setup if isinstance(setup, str) else None
    return why


def area_moments_plan(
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
    first: int = 0,
    stop: int | None = None,
    shutter: Shutter | None = None,
    output_matrix: np.ndarray | None = None,
    channels: int = 1,
    workers: int | None = 2,
    class_weights: np.ndarray | None = None,
    check: Callable[[], None] | None = None,
) -> dict[str, np.ndarray | None] | None:
    """The running moments :func:`service.engine.integrator.integrate_function` forms (round 0) for photosites
    ``first`` .. ``stop − 1`` (``first`` a multiple of BLOCK; ``stop`` None: all), computed by the kernel:
    ``{"k", "shift", "dmean", "m2", "ssw"}`` (``k`` a read-only broadcast of R, ``ssw`` None for one sample
    per replicate), or None where the kernel does not apply (:func:`fallback_reason` says why; a debug log
    line too) or while a background :func:`warm_up` still loads it (the numpy path gives the same bytes).
    ``class_weights`` (classes,), where given, replace the plan's spectral weight of each class.  ``check``,
    where given, is called before each chunk of about :data:`CHECK_SAMPLES` samples (whole blocks; the same
    bytes): an exception it raises (a cancellation, a deadline) stops the work there."""
    why = _plan_reason(plan, optics, output_matrix, channels)
    n, R = int(samples_per_photosite), int(replicates)
    setup: tuple[Any, ...] | str
    if why is not None:
        setup = why
    else:
        setup = _setup(
            scene, photosites, optics, shutter, responses, plan, sampler, n, R, seed, first, stop, class_weights
        )
    if isinstance(setup, str):
        log.debug("compiled kernel not used: %s", setup)
        return None
    if "seconds" not in _WARM:
        # still loading in the background (any numba call now would wait for it): the numpy path gives the
        # same bytes without waiting
        if _WARM_LOCK.locked():
            log.debug("compiled kernel not used: still loading")
            return None
        warm_up()
    ip = setup[0]
    cnt = int(ip[_I_STOP] - ip[_I_FIRST])
    m = n // R
    shift = np.empty(cnt)
    dmean = np.empty(cnt)
    m2 = np.empty(cnt)
    ssw = np.empty(cnt if m > 1 else 1)
    if workers is not None:  # numba's threads for this call (after the warm-up: it may hold numba's locks)
        numba.set_num_threads(max(1, min(int(workers), int(getattr(numba.config, "NUMBA_NUM_THREADS", 1)))))
    lock = _RUN_LOCK if not _WARM.get("threadsafe") else _NO_LOCK
    if check is None:
        with lock:
            _run(*setup, shift, dmean, m2, ssw)
    else:  # in chunks of whole blocks, ``check()`` before each (it raises to stop)
        ip, st, first_i = setup[0], setup[2], int(setup[0][_I_FIRST])
        step = max(1, CHECK_SAMPLES // max(1, n * BLOCK)) * BLOCK
        for a in range(first_i, int(ip[_I_STOP]), step):
            check()
            b = min(int(ip[_I_STOP]), a + step)
            ipc = ip.copy()
            ipc[_I_FIRST], ipc[_I_STOP] = a, b
            b0 = (a - first_i) // BLOCK
            stc = np.ascontiguousarray(st[:, b0 : b0 + -(-(b - a) // BLOCK)])
            lo, hi = a - first_i, b - first_i
            with lock:
                _run(
                    ipc, setup[1], stc, *setup[3:], shift[lo:hi], dmean[lo:hi], m2[lo:hi], ssw[lo:hi] if m > 1 else ssw
                )
    k = np.broadcast_to(np.int64(R), (cnt,))
    return {"k": k, "shift": shift, "dmean": dmean, "m2": m2, "ssw": ssw if m > 1 else None}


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
    shutter: Shutter | None = None,
    output_matrix: np.ndarray | None = None,
    channels: int = 1,
    neighbour_sum: NeighbourSum | None = None,
    workers: int | None = 2,
    class_weights: np.ndarray | None = None,
    check: Callable[[], None] | None = None,
) -> Estimate | None:
    """The estimate :func:`service.engine.integrator.integrate_function` gives for a made plan's integrand
    (:func:`service.engine.imaging.make_integrand`), computed by the kernel — the request path's hook — or
    None where the kernel does not apply (:func:`fallback_reason`).  The class weights are the plan's own
    (:func:`service.engine.imaging.spectral_weights`); ``shutter`` is needed where time is sampled or the
    flicker factor exact; ``workers`` bounds numba's threads; ``check`` as in :func:`area_moments_plan`."""
    mo = area_moments_plan(
        scene, photosites, optics, responses, plan, sampler, samples_per_photosite, replicates, seed,
        shutter=shutter, output_matrix=output_matrix, channels=channels, workers=workers,
        class_weights=class_weights, check=check,
    )  # fmt: skip
    if mo is None:
        return None
    n, R = int(samples_per_photosite), int(replicates)
    m = n // R
    shift, mean, m2, ssw, k = mo["shift"], mo["dmean"], mo["m2"], mo["ssw"], mo["k"]
    assert shift is not None and mean is not None and m2 is not None and k is not None
    mean += shift
    mean, se, dof = pooled_error(mean, m2, ssw, k, m, neighbour_sum, out=shift)
    del m2, ssw, mo
    used = np.broadcast_to(np.int64(n), (mean.shape[0],))
    return Estimate(mean=mean, std_error=se, samples_per_photosite=n, replicates=R, samples_used=used, dof=dof)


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
    """The area-only estimate of a grid of box photosites under contact optics (a static scene with the plan's
    class weights ``class_weights`` (classes,), 1 for a grey scene), by the kernel; None where it does not
    apply or is still loading in the background."""
    if not isinstance(optics, Contact):
        return None
    plan = ImagingPlan(columns={"area": slice(0, 2)}, dims=2)
    weights = np.ascontiguousarray(class_weights, dtype=np.float64)
    return integrate_plan_area(
        scene, photosites, optics, [_UNIT] * weights.shape[0], plan, sampler, samples_per_photosite,
        replicates, seed, neighbour_sum=neighbour_sum, workers=workers, class_weights=weights,
    )  # fmt: skip


_UNIT = Spectrum(np.array([400.0, 700.0]), np.array([1.0, 1.0]))


_WARM: dict[str, float] = {}
_WARM_LOCK = threading.Lock()
_RUN_LOCK = threading.Lock()  # numba's workqueue layer must not run two parallel kernels at once
_NO_LOCK = contextlib.nullcontext()


def _run(*args: Any) -> None:
    (_area_kernel if _area_only(args[0]) else _kernel)(*args)


def warm_up() -> float:
    """Compile (or load from numba's on-disk cache) the kernel on a tiny problem; returns the seconds spent.
    Safe to call from a background thread at start-up; later calls return at once."""
    with _WARM_LOCK:
        if "seconds" in _WARM:
            return _WARM["seconds"]
        t0 = time.perf_counter()
        sites = GridPhotosites(2, 2, 1e-6, 1e-6, BoxAperture(1e-6, 1e-6))
        plan = ImagingPlan(columns={"area": slice(0, 2)}, dims=2)
        _WARM["threadsafe"] = 0.0
        with _RUN_LOCK:
            setup = _setup(ZonePlate(1e9), sites, Contact(), None, [_UNIT], plan, JitteredSampler(), 4, 2, 1, 0, None)
            assert not isinstance(setup, str)
            _area_kernel(*setup, *(np.empty(4) for _ in range(4)))
            _kernel(*setup, *(np.empty(4) for _ in range(4)))
        _WARM["threadsafe"] = 1.0 if numba.threading_layer() in ("tbb", "omp") else 0.0
        _WARM["seconds"] = time.perf_counter() - t0
        return _WARM["seconds"]


def warm_up_seconds() -> float | None:
    """Seconds the warm-up took (None before it finished)."""
    return _WARM.get("seconds")
