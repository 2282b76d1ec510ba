"""The sensor's rays, hero wavelengths and per-replicate moments of a 3-D capture, all in Dr.Jit.

The reference path (:func:`service.engine.imaging.make_ray_integrand` over
:func:`service.engine.integrator.integrate_function`) draws the canonical samples in numpy, builds rays and
wavelengths in numpy, copies each batch into Mitsuba and the radiances back, and forms the moments in numpy:
a round trip per batch.  :func:`integrate_rays` traces one Dr.Jit kernel per batch that, per lane, does all of
it: the sample, the ray, the Mitsuba path, the weight; and a few small reductions after it form the replicate
moments in Dr.Jit arrays that stay on the Dr.Jit side until the last batch (Jakob, W., Speierer, S.,
Roussel, N., Nimier-David, M., Vicini, D., Zeltner, T., Nicolet, B., Crespo, M., Leroy, V. & Zhang, Z.
(2022), "Dr.Jit: A Just-In-Time Compiler for Differentiable Rendering", ACM Transactions on Graphics 41(4),
https://doi.org/10.1145/3528223.3530099).  The moments then go to the one error model,
:func:`service.engine.integrator.pooled_error`, exactly as the reference path's do.

Batches
    A batch holds P = max(1, min(photosites, B div n)) whole photosites (B = ``drjit_batch_rays`` of the
    configuration, 2²⁰ by default; n samples per photosite), lane ℓ = local photosite·n + replicate·m +
    sample; the last batch is padded with inactive lanes.  Every request-dependent number (seed, first
    photosite, grid, samples per photosite and replicate, pitch, aperture, optics, camera, wavelength
    tables) enters the kernel as an opaque Dr.Jit variable, never as a literal, so the traced kernel is the
    same for every request with the same scene, optics kind (pinhole, thin lens focused at a distance or
    at infinity) and sampler, and Dr.Jit's kernel cache serves it; only the small reductions of the moments
    are specialised on the samples per replicate.

Samples (one counter-keyed PCG32 stream per sample, O'Neill, M. E. (2014), "PCG: A Family of Simple Fast
Space-Efficient Statistically Good Algorithms for Random Number Generation", HMC-CS-2014-0905)
    The stream of sample g = photosite·n + replicate·m + sample is keyed by SplitMix64(g ⊕ SplitMix64(seed))
    (Steele, G. L., Lea, D. & Flood, C. H. (2014), "Fast splittable pseudorandom number generators", OOPSLA
    '14, https://doi.org/10.1145/2660193.2660195), so the same request and seed give the same bytes under any
    batch size.  ``random``: every dimension uniform.  ``jittered`` (as :class:`service.engine.samplers.
    JitteredSampler`): the aperture point jittered in the nx × ny strata of each replicate, the pupil and
    wavelength dimensions 1-D stratified and permuted per photosite, replicate and dimension (pbrt's padding)
    with Kensler's hashed permutation (Kensler, A. (2013), "Correlated Multi-Jittered Sampling", Pixar
    Technical Memo 13-01).  Replicates are independently randomised, as the error model needs.  Other
    samplers use the reference path.

Wavelengths
    λ_j = CDF⁻¹((u + j/4) mod 1), j = 0..3, CDF that of Q_c(λ)·λ of the photosite's class, as in the reference
    path, inverted as ``np.interp`` inverts it there (the interval found in the same 0.25-nm CDF table of
    :class:`service.engine.imaging.WavelengthSampler` from a guide table, linear within it), in float32.

Moments
    Per photosite, in float64: the replicate means, M2 = Σ_r (mean_r − mean)², and the within-replicate sum of
    squares Σ (f − mean_r)², each by two passes over values held in the batch (no E[x²] − E[x]² cancellation).
"""

from __future__ import annotations

import hashlib
import math
import threading
import time
from collections import OrderedDict
from typing import Any

import numpy as np

from service.engine.imaging import WavelengthSampler
from service.engine.integrator import Estimate, pooled_error
from service.engine.optics import Pinhole, ThinLens
from service.engine.photosites import BoxAperture, GridPhotosites
from service.engine.samplers import grid_factors
from service.scenes3d.config import current
from service.scenes3d.renderer import LLVM_VARIANT, MI_LOCK, MIN_BATCH_RAYS, active_mitsuba

__all__ = ["CDF_NODES_MIN", "SAMPLERS", "applies", "drjit_batch_rays", "integrate_rays"]

#: samplers the Dr.Jit path draws itself (others: the numpy reference path)
SAMPLERS = ("random", "jittered")
#: fewest nodes of the padded per-class CDF tables
CDF_NODES_MIN = 4096
#: u-cells of the guide table that starts the search of the inverse CDF
GUIDE_CELLS = 1 << 14
#: recordings :func:`drjit.freeze` keeps of the traced body (least recently used dropped first)
FROZEN_KEPT = 8

_GOLDEN = 0x9E3779B97F4A7C15
_MASK64 = 0xFFFFFFFFFFFFFFFF


def applies(
    scene: Any, photosites: object, optics: object, plan: Any, sampler: Any, channels: int, output_matrix
) -> bool:
    """True where :func:`integrate_rays` computes the capture: the LLVM variant, a grid of box photosites,
    pinhole or thin-lens optics, no PSF, one channel, no output matrix, a sampler of :data:`SAMPLERS`."""
    return (
        getattr(scene, "loaded", None) is not None
        and scene.loaded.variant == LLVM_VARIANT
        and isinstance(photosites, GridPhotosites)
        and isinstance(photosites.aperture, BoxAperture)
        and isinstance(optics, (Pinhole, ThinLens))
        and not plan.diffraction
        and plan.psf is None
        and int(channels) == 1
        and output_matrix is None
        and getattr(sampler, "name", None) in SAMPLERS
    )


def drjit_batch_rays() -> int:
    """Most lanes of one traced kernel (``drjit_batch_rays`` of the configuration, at least 1024)."""
    return max(MIN_BATCH_RAYS, current().drjit_batch_rays)


_TABLES: OrderedDict[str, tuple[np.ndarray, np.ndarray, np.ndarray, int]] = OrderedDict()
_TABLES_LOCK = threading.Lock()
_TABLES_KEPT = 16


def _cdf_tables_cached(responses) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """:func:`_cdf_tables`, kept for the last few sensitivities (keyed by the SHA-256 of their tables), so a
    repeated sensor does not rebuild them."""
    h = hashlib.sha256()
    for q in responses:
        w, v = getattr(q, "wavelengths_nm", None), getattr(q, "values", None)
        if not isinstance(w, np.ndarray) or not isinstance(v, np.ndarray):
            return _cdf_tables(responses)
        h.update(np.ascontiguousarray(w, dtype=np.float64).tobytes())
        h.update(np.ascontiguousarray(v, dtype=np.float64).tobytes())
        h.update(repr(getattr(q, "lines", ())).encode())
        h.update(b"|")
    key = h.hexdigest()
    with _TABLES_LOCK:
        hit = _TABLES.get(key)
        if hit is not None:
            _TABLES.move_to_end(key)
            return hit
    tables = _cdf_tables(responses)
    with _TABLES_LOCK:
        _TABLES[key] = tables
        while len(_TABLES) > _TABLES_KEPT:
            _TABLES.popitem(last=False)
    return tables


def _cdf_tables(responses) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """(CDFs, wavelengths (nm), guide, nodes per class): :class:`service.engine.imaging.WavelengthSampler`'s
    0.25-nm tables of Q_c(λ)·λ, one per class, padded to a power of two ≥ :data:`CDF_NODES_MIN` nodes (CDF 1
    at the last wavelength), float32, so that most sensors share one kernel; ``guide`` (classes ·
    :data:`GUIDE_CELLS`) holds, for each u-cell [k/K, (k+1)/K), the last node whose CDF ≤ k/K, where the
    search for u's interval starts (a guide table: Chen, H.-C. & Asau, Y. (1974), "On generating random
    variates from an empirical distribution", AIIE Transactions 6(2), 163–166)."""
    ws = WavelengthSampler(list(responses))
    G = len(ws.grid)
    nodes = max(CDF_NODES_MIN, 1 << (G - 1).bit_length())
    cdf = np.ones((len(ws.cdfs), nodes), dtype=np.float32)
    lam = np.full((len(ws.cdfs), nodes), ws.grid[-1], dtype=np.float32)
    guide = np.empty((len(ws.cdfs), GUIDE_CELLS), dtype=np.uint32)
    cells = (np.arange(GUIDE_CELLS) / GUIDE_CELLS).astype(np.float32)
    for c, table in enumerate(ws.cdfs):
        cdf[c, :G] = table
        lam[c, :G] = ws.grid
        guide[c] = np.clip(np.searchsorted(cdf[c], cells, side="right") - 1, 0, nodes - 2)
    return cdf.reshape(-1), lam.reshape(-1), guide.reshape(-1), nodes


def integrate_rays(
    scene: Any,
    photosites: GridPhotosites,
    optics: Pinhole | ThinLens,
    responses,
    sampler_name: str,
    samples_per_photosite: int,
    replicates: int,
    seed: int,
    neighbour_sum=None,
    frozen: bool | None = None,
) -> Estimate:
    """Estimate every photosite's filtered radiance (W·sr⁻¹·m⁻²·nm⁻¹) of a 3-D scene (a
    :class:`service.scenes3d.ray_scene.RayScene`) along the sensor's rays, in Dr.Jit (see the module docs);
    the standard error from the R replicates by :func:`service.engine.integrator.pooled_error`.  ``frozen``:
    replay the recorded kernels of a capture of the same layout (:func:`drjit.freeze`; the same bits as tracing
    them again); None: ``drjit_freeze`` of the configuration."""
    n, R = int(samples_per_photosite), int(replicates)
    if n < 1 or R < 1 or n % R:
        raise ValueError("samples_per_photosite must be a positive multiple of replicates")
    m = n // R
    if frozen is None:
        frozen = current().drjit_freeze
    count = photosites.count
    P = max(1, min(count, drjit_batch_rays() // n))  # whole photosites per batch; a small capture is one short batch
    nbatches = -(-count // P)
    t0 = time.perf_counter()
    with MI_LOCK:
        mi = active_mitsuba()
        import drjit as dr  # noqa: PLC0415 - Dr.Jit comes with Mitsuba, imported only for 3-D scenes

        kern = _Kernel(mi, dr, scene, photosites, optics, responses, sampler_name, n, R, seed)
        out_mean = dr.zeros(mi.Float64, count)
        out_m2 = dr.zeros(mi.Float64, count)
        out_ssw = dr.zeros(mi.Float64, count)
        bad = dr.zeros(mi.UInt32, 1)
        # evaluated buffers, not literal zeros: a literal would give the first batch a kernel of its own
        dr.make_opaque(out_mean, out_m2, out_ssw, bad)
        for b in range(nbatches):
            kern.batch(b * P, P, out_mean, out_m2, out_ssw, bad, frozen)
        mean = np.array(out_mean, dtype=np.float64)
        m2 = np.array(out_m2, dtype=np.float64)
        ssw = np.array(out_ssw, dtype=np.float64)
        n_bad = int(np.array(bad)[0])
    scene.account(count * n, nbatches, n_bad, time.perf_counter() - t0, P * n)
    k = np.broadcast_to(np.int64(R), (count,))
    mean, se, dof = pooled_error(mean, m2, ssw if m > 1 else None, k, m, neighbour_sum)
    used = np.broadcast_to(np.int64(n), (count,))
    return Estimate(mean=mean, std_error=se, samples_per_photosite=n, replicates=R, samples_used=used, dof=dof)


class _Kernel:
    """The per-batch computation of one request: every request number an evaluated Dr.Jit variable of
    :attr:`inputs` (a dict, so :func:`drjit.freeze` sees each as an input, never as a constant), the layout
    (lanes per batch, samples per photosite and replicate, sampler, optics kind) as :attr:`layout`."""

    def __init__(self, mi, dr, scene, photosites, optics, responses, sampler_name, n, R, seed):
        self.mi, self.dr = mi, dr
        self.scene = scene.loaded.scene
        self.n, self.R, self.m = n, R, n // R
        thin = isinstance(optics, ThinLens)
        inf = thin and math.isinf(optics.focus_distance_m)
        self.flags = (sampler_name == "jittered", thin, inf)
        F, U, U64 = mi.Float, mi.UInt32, mi.UInt64

        def of(t, v):
            return dr.opaque(t, v)

        nx, ny = grid_factors(self.m)
        cls = photosites.classes
        pattern = np.zeros((1, 1), dtype=np.uint32) if cls is None else np.asarray(cls, dtype=np.uint32)
        cdf, lam, guide, nodes = _cdf_tables_cached(responses)
        basis = scene.camera.basis()
        inp: dict[str, Any] = {
            "n": of(U, n),
            "m": of(U, self.m),
            "R": of(U, R),
            "count": of(U, photosites.count),
            "cols": of(U, photosites.columns),
            "nx": of(U, nx),
            "nxf": of(F, float(nx)),
            "nyf": of(F, float(ny)),
            "mf": of(F, float(self.m)),
            "seedmix": of(U64, _splitmix64_int(int(seed) & 0xFFFFFFFFFFFFFFFF)),
            "c0x": of(F, -0.5 * (photosites.columns - 1) * photosites.pitch_x_m),
            "c0y": of(F, 0.5 * (photosites.rows - 1) * photosites.pitch_y_m),
            "px": of(F, photosites.pitch_x_m),
            "py": of(F, photosites.pitch_y_m),
            "aw": of(F, photosites.aperture.width_m),
            "ah": of(F, photosites.aperture.height_m),
            "pr": of(U, pattern.shape[0]),
            "pc": of(U, pattern.shape[1]),
            "pattern": U(pattern.reshape(-1)),
            "cdf": F(cdf),
            "lam": F(lam),
            "guide": U(guide),
            "K": of(U, nodes),
            "M": [of(F, float(basis[i, j])) for i in range(3) for j in range(3)],
            "origin": [of(F, float(v)) for v in scene.camera.origin],
        }
        if thin:
            a, si = optics.pupil_radius_m, optics.image_distance_m
            inp["a"], inp["si"] = of(F, a), of(F, si)
            inp["wk"] = of(F, (math.pi * a * a / (si * si)) / optics.throughput_sr)
            inp["so_si"] = of(F, 0.0 if inf else optics.focus_distance_m / si)
            inp["so"] = of(F, 0.0 if inf else optics.focus_distance_m)
        else:
            inp["f"] = of(F, optics.focal_length_m)
        self.inputs = inp
        self.sampler = mi.load_dict({"type": "independent"})

    def batch(self, p0: int, P: int, out_mean, out_m2, out_ssw, bad, frozen: bool) -> None:
        """Photosites p0 .. p0 + P − 1 into the outputs (the traced body frozen or not)."""
        mi, dr = self.mi, self.dr
        U = mi.UInt32
        inp = dict(self.inputs)
        inp["p0"] = dr.opaque(U, p0)
        layout = (P, self.n, self.R, self.m, *self.flags)
        args = (mi, inp, self.scene, self.sampler, layout)
        if frozen and id(self.scene) not in _UNFREEZABLE:
            try:
                mean, m2, ssw, nbad = _frozen_body(dr)(*args)
            except RuntimeError as exc:  # a scene Dr.Jit cannot record (e.g. a virtual call it cannot see)
                if "frozen function" not in str(exc):
                    raise
                _UNFREEZABLE.add(id(self.scene))  # an id reused later costs only the tracing; results are equal
                mean, m2, ssw, nbad = _body(*args)
        else:
            mean, m2, ssw, nbad = _body(*args)
        site = inp["p0"] + dr.arange(U, P)
        ok = site < inp["count"]
        dr.scatter(out_mean, mean, site, ok)
        dr.scatter(out_m2, m2, site, ok)
        dr.scatter(out_ssw, ssw, site, ok)
        dr.scatter_reduce(dr.ReduceOp.Add, bad, nbad, U(0))
        dr.eval(out_mean, out_m2, out_ssw, bad)


_FROZEN: Any = None
#: ids of loaded Mitsuba scenes whose body Dr.Jit could not record (traced every time instead)
_UNFREEZABLE: set[int] = set()


def _frozen_body(dr):
    """:func:`_body` under :func:`drjit.freeze` (one recording per scene, layout and tables' sizes; LRU of
    :data:`FROZEN_KEPT`): a repeated capture replays the recorded kernels without tracing them again."""
    global _FROZEN
    if _FROZEN is None:
        _FROZEN = dr.freeze(_body, limit=FROZEN_KEPT, warn_after=4 * FROZEN_KEPT)
    return _FROZEN


def _body(mi, inp, scene, sampler, layout):
    """One batch's samples, paths, weights and per-photosite moments (mean, M2, within-replicate SS; float64)
    and its count of non-finite samples; every request number comes from ``inp``, Python numbers only from
    ``layout`` = (photosites P, samples n, replicates R, samples per replicate m, jittered, thin lens, focus
    at infinity)."""
    import drjit as dr  # noqa: PLC0415 - Dr.Jit comes with Mitsuba, imported only for 3-D scenes

    P, n, R, m, jittered, thin, inf = layout
    F, F64, U, U64 = mi.Float, mi.Float64, mi.UInt32, mi.UInt64
    N = P * n
    lane = dr.arange(U, N)
    pl = lane // inp["n"]
    s = lane - pl * inp["n"]
    r = s // inp["m"]
    j = s - r * inp["m"]
    pix = inp["p0"] + pl
    active = pix < inp["count"]
    row = pix // inp["cols"]
    col = pix - row * inp["cols"]
    g = U64(pix) * U64(inp["n"]) + U64(s)
    key = _splitmix64(dr, g ^ inp["seedmix"])
    rng = mi.PCG32(N)
    rng.seed(key, g)
    # the aperture point
    if jittered:
        ix = j % inp["nx"]
        iy = j // inp["nx"]
        ua = (F(ix) + rng.next_float32()) / inp["nxf"]
        va = (F(iy) + rng.next_float32()) / inp["nyf"]
    else:
        ua, va = rng.next_float32(), rng.next_float32()

    def extra(dim: int):
        if not jittered:
            return rng.next_float32()
        salt = inp["seedmix"] + U64((_GOLDEN * (dim + 1)) & _MASK64)
        hk = U(_splitmix64(dr, (U64(pix) * U64(inp["R"]) + U64(r)) ^ salt) >> 32)
        return (F(_stratum(dr, U, j, hk, inp["m"])) + rng.next_float32()) / inp["mf"]

    xs = inp["c0x"] + F(col) * inp["px"] + (ua - 0.5) * inp["aw"]
    ys = inp["c0y"] - F(row) * inp["py"] + (0.5 - va) * inp["ah"]
    # the ray in camera coordinates and its weight
    if thin:
        si = inp["si"]
        lx, ly = _concentric_disk(dr, extra(0), extra(1))
        lx, ly = lx * inp["a"], ly * inp["a"]
        dx, dy = lx + xs, ly + ys
        r2 = dx * dx + dy * dy + si * si
        c2 = si * si / r2
        w = c2 * c2 * inp["wk"]
        if inf:
            d = [xs, ys, si + 0.0 * xs]
        else:
            d = [xs * inp["so_si"] - lx, ys * inp["so_si"] - ly, inp["so"] + 0.0 * xs]
        o = [lx, ly, 0.0 * xs]
        ul = extra(2)
    else:
        fl = inp["f"]
        r2 = xs * xs + ys * ys + fl * fl
        c2 = fl * fl / r2
        w = c2 * c2
        d = [xs, ys, fl + 0.0 * xs]
        o = [0.0 * xs, 0.0 * xs, 0.0 * xs]
        ul = extra(0)
    inv = dr.rsqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
    d = [c * inv for c in d]
    M, origin = inp["M"], inp["origin"]
    ow = [M[3 * i] * o[0] + M[3 * i + 1] * o[1] + M[3 * i + 2] * o[2] + origin[i] for i in range(3)]
    dw = [M[3 * i] * d[0] + M[3 * i + 1] * d[1] + M[3 * i + 2] * d[2] for i in range(3)]
    # 4 hero wavelengths of the photosite's class
    cls = dr.gather(U, inp["pattern"], (row % inp["pr"]) * inp["pc"] + col % inp["pc"])
    lams = []
    for q in range(4):
        uq = ul + q / 4
        uq = dr.select(uq >= 1.0, uq - 1.0, uq)
        lams.append(_inverse_cdf(dr, F, U, inp, cls, uq))
    ray = mi.Ray3f(mi.Point3f(*ow), mi.Vector3f(*dw), 0.0, mi.Spectrum(*lams))
    sampler.seed(U(_splitmix64(dr, key ^ U64(0x5EED)) >> 32), N)
    L, _, _ = scene.integrator().sample(scene, sampler, ray, None, active)
    # the sampler is an input of the frozen body, so its state is an output and would be evaluated, which
    # re-runs the path loop that advances it: replaced by a one-lane state first (nothing uses it after this)
    sampler.seed(0, 1)
    total = F(0.0)
    nonfinite = mi.Bool(False)
    for q in range(4):
        lq = L[q]
        ok = dr.isfinite(lq)
        nonfinite |= ~ok
        total += dr.select(ok, lq, 0.0)
    v = dr.select(active, total * 0.25 * w, 0.0)
    nonfinite &= active
    nbad = dr.zeros(U, 1)
    dr.scatter_reduce(dr.ReduceOp.Add, nbad, U(nonfinite), U(0), active)
    dr.eval(v, nbad)
    # moments, float64, two passes within the batch
    f = F64(v)
    rep = dr.block_sum(f, m) * (1.0 / m)
    dev = f - dr.gather(F64, rep, lane // inp["m"])
    ssw = dr.block_sum(dev * dev, n)
    mean = dr.block_sum(rep, R) * (1.0 / R)
    rl = dr.arange(U, P * R)
    dm = rep - dr.gather(F64, mean, rl // inp["R"])
    m2 = dr.block_sum(dm * dm, R)
    dr.eval(mean, m2, ssw)
    return mean, m2, ssw, nbad


def _stratum(dr, U, j, key, mo):
    """Kensler's (2013) hashed permutation of j ∈ [0, m) keyed by ``key`` (uint32), cycle-walking (m = ``mo``)."""
    w = mo - 1
    for s in (1, 2, 4, 8, 16):
        w = w | (w >> s)

    def body(i, go):
        i = _kensler_round(i, key, w)
        return i, i >= mo

    i0 = _kensler_round(U(j), key, w)
    i, _ = dr.while_loop((i0, i0 >= mo), lambda i, go: go, body)
    return (i + key) % mo


def _inverse_cdf(dr, F, U, inp, cls, u):
    """λ (nm) = CDF⁻¹(u) of class ``cls``'s table, as ``np.interp(u, cdf, λ)``: the interval [j, j + 1] with
    CDF_j ≤ u < CDF_{j+1}, found by walking from the guide table's start (one or two steps but in the
    tails of Q·λ), then linear interpolation in it."""
    cdf_t, lam_t, K = inp["cdf"], inp["lam"], inp["K"]
    base = cls * K
    cell = dr.minimum(U(u * float(GUIDE_CELLS)), GUIDE_CELLS - 1)
    j0 = dr.gather(U, inp["guide"], cls * GUIDE_CELLS + cell)
    last = K - 2

    def more(j):
        return (j < last) & (dr.gather(F, cdf_t, base + j + 1) <= u)

    (j,) = dr.while_loop((j0,), more, lambda j: (j + 1,))
    c0 = dr.gather(F, cdf_t, base + j)
    c1 = dr.gather(F, cdf_t, base + j + 1)
    l0 = dr.gather(F, lam_t, base + j)
    l1 = dr.gather(F, lam_t, base + j + 1)
    span = c1 - c0
    t = dr.select(span > 0, (u - c0) / dr.select(span > 0, span, 1.0), 0.0)
    return dr.fma(dr.clip(t, 0.0, 1.0), l1 - l0, l0)


def _splitmix64_int(x: int) -> int:
    """SplitMix64 finaliser on a Python int (mod 2⁶⁴)."""
    mask = 0xFFFFFFFFFFFFFFFF
    z = (x + _GOLDEN) & mask
    z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & mask
    z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & mask
    return z ^ (z >> 31)


def _splitmix64(dr, z):
    """SplitMix64 finaliser on a Dr.Jit UInt64 array (wrapping arithmetic)."""
    z = z + _GOLDEN
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9
    z = (z ^ (z >> 27)) * 0x94D049BB133111EB
    return z ^ (z >> 31)


def _kensler_round(i, p, w):
    """One round of Kensler's (2013) permutation hash of i (uint32) under key p, masked by w."""
    i = i ^ p
    i = i * 0xE170893D
    i = i ^ (p >> 16)
    i = i ^ ((i & w) >> 4)
    i = i ^ (p >> 8)
    i = i * 0x0929EB3F
    i = i ^ (p >> 23)
    i = i ^ ((i & w) >> 1)
    i = i * (1 | (p >> 27))
    i = i * 0x6935FA69
    i = i ^ ((i & w) >> 11)
    i = i * 0x74DCB303
    i = i ^ ((i & w) >> 2)
    i = i * 0x9E501CC3
    i = i ^ ((i & w) >> 2)
    i = i * 0xC860A3DF
    i = i & w
    i = i ^ (i >> 5)
    return i & w


def _concentric_disk(dr, u, v):
    """Shirley–Chiu concentric map of [0, 1)² to the unit disk (as :func:`service.engine.optics.concentric_disk`)."""
    a = 2.0 * u - 1.0
    b = 2.0 * v - 1.0
    big = dr.abs(a) > dr.abs(b)
    r = dr.select(big, a, b)
    safe_a = dr.select(a == 0.0, 1.0, a)
    safe_b = dr.select(b == 0.0, 1.0, b)
    phi = dr.select(big, (math.pi / 4) * (b / safe_a), math.pi / 2 - (math.pi / 4) * (a / safe_b))
    phi = dr.select((a == 0.0) & (b == 0.0), 0.0, phi)
    return r * dr.cos(phi), r * dr.sin(phi)
