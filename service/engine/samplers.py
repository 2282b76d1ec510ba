"""Samplers: canonical sample points u ∈ [0, 1)^d for every photosite.

One interface (in the spirit of ``scipy.stats.qmc``'s ``random(n)``)::

    sampler.samples(first, count, per_replicate, replicates, dims, seed)
        -> array (count, replicates, per_replicate, dims)

for photosites ``first .. first+count-1``.  The n = replicates × per_replicate
samples of each photosite are organised as independent *replicates*: each is a
complete pattern of ``per_replicate`` points (jittered strata, a scrambled Sobol
net, a Poisson-disk set) randomised independently, so the spread of replicate means
is an unbiased estimate of the estimator's variance (randomised quasi-Monte Carlo,
Owen 1997; L'Ecuyer & Lemieux 2002).  ``random`` has per_replicate = 1.

Determinism: random numbers come from counter-keyed streams, one per block of
:data:`BLOCK` photosites, keyed by (seed, stream, block index).  The same request and
seed therefore give the same bytes on any machine, whatever the tiling, as long as
tiles start on block boundaries (the integrator guarantees it).  Every class satisfies
:class:`service.engine.protocols.Sampler`.

References
----------
Owen, A. B. (1997). Scrambled net variance for integrals of smooth functions. *The Annals of
Statistics*, 25(4), 1541–1562. https://doi.org/10.1214/aos/1031594731

L'Ecuyer, P. & Lemieux, C. (2002). Recent advances in randomized quasi-Monte Carlo methods. In
M. Dror, P. L'Ecuyer & F. Szidarovszky (Eds.), *Modeling Uncertainty*, 419–474. Springer.
https://doi.org/10.1007/0-306-48102-2_20

Mitchell, D. P. (1987). Generating antialiased images at low sampling densities. *Computer Graphics
(SIGGRAPH '87)*, 21(4), 65–72. https://doi.org/10.1145/37402.37410

Cook, R. L. (1986). Stochastic sampling in computer graphics. *ACM Transactions on Graphics*, 5(1),
51–72. https://doi.org/10.1145/7529.8927

Dippé, M. A. Z. & Wold, E. H. (1985). Antialiasing through stochastic sampling. *Computer Graphics
(SIGGRAPH '85)*, 19(3), 69–78. https://doi.org/10.1145/325165.325182

Mitchell, D. P. (1996). Consequences of stratified sampling in graphics. *Proceedings of SIGGRAPH '96*,
277–280. https://doi.org/10.1145/237170.237265

Cranley, R. & Patterson, T. N. L. (1976). Randomization of number theoretic methods for multiple
integration. *SIAM Journal on Numerical Analysis*, 13(6), 904–914. https://doi.org/10.1137/0713071

Sobol', I. M. (1967). On the distribution of points in a cube and the approximate evaluation of
integrals. *USSR Computational Mathematics and Mathematical Physics*, 7(4), 86–112.
https://doi.org/10.1016/0041-5553(67)90144-9

Joe, S. & Kuo, F. Y. (2008). Constructing Sobol sequences with better two-dimensional projections.
*SIAM Journal on Scientific Computing*, 30(5), 2635–2654. https://doi.org/10.1137/070709359

Halton, J. H. (1960). On the efficiency of certain quasi-random sequences of points in evaluating
multi-dimensional integrals. *Numerische Mathematik*, 2, 84–90. https://doi.org/10.1007/BF01386213

Owen, A. B. (2017). A randomized Halton algorithm in R. arXiv:1706.02808.
https://doi.org/10.48550/arXiv.1706.02808

Burley, B. (2020). Practical hash-based Owen scrambling. *Journal of Computer Graphics Techniques*,
9(4), 1–20. http://jcgt.org/published/0009/04/01/

Kensler, A. (2013). Correlated multi-jittered sampling. Pixar Technical Memo 13-01.
https://graphics.pixar.com/library/MultiJitteredSampling/

Chiu, K., Shirley, P. & Wang, C. (1994). Multi-jittered sampling. In P. S. Heckbert (Ed.), *Graphics
Gems IV*, 370–374. Academic Press.

Pharr, M., Jakob, W. & Humphreys, G. (2016). *Physically Based Rendering: From Theory to Implementation*,
3rd ed., ch. 7 (sampling and reconstruction). Morgan Kaufmann. https://pbr-book.org/
"""

from __future__ import annotations

import math
import warnings
from functools import lru_cache

import numpy as np
from scipy.stats import qmc

__all__ = [
    "BLOCK",
    "SAMPLER_NAMES",
    "GridSampler",
    "HaltonSampler",
    "JitteredSampler",
    "MultiJitteredSampler",
    "OwenSobolSampler",
    "PoissonDiskSampler",
    "RandomSampler",
    "Sampler",
    "SobolSampler",
    "block_draw",
    "cmj_points",
    "grid_factors",
    "laine_karras_permutation",
    "make_sampler",
    "nested_uniform_scramble",
    "periodic_poisson_disk",
    "reverse_bits32",
]

BLOCK = 1024

SAMPLER_NAMES = ("grid", "random", "jittered", "poisson_disk", "sobol", "halton", "owen_sobol", "multijittered")


def _block_bits(seed: int, stream: int, block: int) -> np.random.PCG64:
    """The counter-keyed PCG64 stream of one block of photosites, keyed by (seed, stream, block index)."""
    return np.random.PCG64(np.random.SeedSequence([int(seed), int(stream), int(block)]))


def _block_rng(seed: int, stream: int, block: int) -> np.random.Generator:
    return np.random.Generator(_block_bits(seed, stream, block))


def block_draw(
    first: int,
    count: int,
    shape: tuple[int, ...],
    seed: int,
    stream: int,
    kind: str = "random",
    rows: tuple[int, int] | None = None,
) -> np.ndarray:
    """Per-photosite random draws of ``shape`` for photosites first..first+count-1.

    ``kind`` is ``"random"`` (uniform [0, 1) float64) or ``"uint32"``.  Each block of :data:`BLOCK`
    photosites has its own counter-based PCG64 stream, keyed by (seed, stream, block), which fills the
    block's photosites one after the other in C order.  Any ``first`` and ``count`` give the same values as
    the whole block: a tile that starts inside a block jumps ahead in the stream (PCG64's ``advance``,
    O(log n)) instead of drawing the skipped values.  ``rows`` = (r0, r1) draws only rows r0..r1−1 of the
    leading axis of ``shape`` (the replicates) of every photosite: the result is ``[:, r0:r1]`` of the full
    draw, at its cost in memory.
    """
    shape = tuple(shape)
    per = math.prod(shape)
    r0, r1 = (0, shape[0]) if rows is None else (int(rows[0]), int(rows[1]))
    if not 0 <= r0 <= r1 <= shape[0]:
        raise ValueError("rows must lie within the leading axis")
    whole = r0 == 0 and r1 == shape[0]
    row = math.prod(shape[1:])
    sub = (r1 - r0,) + shape[1:]
    out = np.empty((count,) + sub, dtype=np.float64 if kind == "random" else np.uint32)
    flat = out.reshape(count, -1)
    p, stop = int(first), int(first) + int(count)
    while p < stop:
        b, q = divmod(p, BLOCK)
        n = min(BLOCK - q, stop - p) if whole else 1  # photosites drawn from this block in one go
        offset = q * per + r0 * row  # values of the block's stream before this draw
        dst = flat[p - first : p - first + n].reshape(-1)
        bits = _block_bits(seed, stream, b)
        rng = np.random.Generator(bits)
        if kind == "random":
            if offset:
                bits.advance(offset)  # one 64-bit step per double
            rng.random(out=dst)
        else:
            # uint32 draws use both halves of each 64-bit step, low first (numpy's buffered next_uint32)
            if offset // 2:
                bits.advance(offset // 2)
            if offset % 2:
                rng.integers(0, 2**32, size=1, dtype=np.uint32)
            dst[...] = rng.integers(0, 2**32, size=dst.size, dtype=np.uint32)
        p += n
    return out


def grid_factors(n: int) -> tuple[int, int]:
    """Factor n = nx·ny with nx ≥ ny as close to square as possible."""
    ny = int(math.isqrt(n))
    while n % ny:
        ny -= 1
    return n // ny, ny


def _strata_2d(m: int) -> tuple[np.ndarray, np.ndarray]:
    """Lower-left corners and sizes of an nx × ny stratification of the unit square."""
    nx, ny = grid_factors(m)
    i = np.arange(m)
    ix, iy = i % nx, i // nx
    return np.stack([ix / nx, iy / ny], axis=-1), np.array([1.0 / nx, 1.0 / ny])


def _pad_dims(
    u2: np.ndarray,
    first: int,
    count: int,
    replicates: int,
    m: int,
    dims: int,
    seed: int,
    stream: int,
    rows: tuple[int, int] | None = None,
) -> np.ndarray:
    """Extra dimensions beyond 2: 1-D stratified, randomly permuted per photosite and replicate (pbrt's padding)."""
    if dims <= 2:
        return u2[..., :dims]
    extra = dims - 2
    jit = block_draw(first, count, (replicates, m, extra), seed, stream + 100, rows=rows)
    keys = block_draw(first, count, (replicates, m, extra), seed, stream + 200, rows=rows)
    perm = np.argsort(keys, axis=2)
    strata = (perm + jit) / m
    return np.concatenate([u2, strata], axis=-1)


class Sampler:
    """Base class.  ``name`` identifies it in plans; ``deterministic`` is True for the grid."""

    name = "base"
    deterministic = False
    stream = 0

    def default_replicates(self, n: int) -> int:
        """Replicates used when the request does not say: 4 where n allows, else the largest of 3, 2 dividing n."""
        for r in (4, 3, 2):
            if n % r == 0 and n >= r:
                return r
        return n if n > 1 else 1

    def samples(
        self,
        first: int,
        count: int,
        per_replicate: int,
        replicates: int,
        dims: int,
        seed: int,
        replicate_range: tuple[int, int] | None = None,
    ) -> np.ndarray:  # pragma: no cover - abstract
        """u of shape (count, replicates, per_replicate, dims); with ``replicate_range`` = (r0, r1) only
        replicates r0..r1−1 (exactly ``[:, r0:r1]`` of the full result, drawn without the others)."""
        raise NotImplementedError


class RandomSampler(Sampler):
    """Independent uniform samples (plain Monte Carlo): error ∝ N^-1/2."""

    name = "random"
    stream = 1

    def default_replicates(self, n: int) -> int:
        return n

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
        return block_draw(first, count, (replicates, per_replicate, dims), seed, self.stream, rows=replicate_range)


class GridSampler(Sampler):
    """Uniform supersampling: cell centres of an nx × ny grid, the same in every photosite.

    Deterministic (no randomisation), so it aliases (Mitchell 1987; Dippé & Wold 1985).  Its
    replicates are interleaved sub-grids (cells split by the parity of their indices);
    their spread is reported as an error indication, not a statistical error.
    """

    name = "grid"
    deterministic = True
    stream = 2

    def default_replicates(self, n: int) -> int:
        nx, ny = grid_factors(n)
        r = (2 if nx % 2 == 0 else 1) * (2 if ny % 2 == 0 else 1)
        return r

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
        n = per_replicate * replicates
        nx, ny = grid_factors(n)
        i = np.arange(n)
        ix, iy = i % nx, i // nx
        pts = np.stack([(ix + 0.5) / nx, (iy + 0.5) / ny], axis=-1)
        # group cells into replicates: by index parity where both counts allow, else by linear index
        gx = 2 if (nx % 2 == 0 and replicates in (2, 4)) else 1
        gy = 2 if (ny % 2 == 0 and replicates == 4) or (gx == 1 and ny % 2 == 0 and replicates == 2) else 1
        if gx * gy == replicates:
            group = (ix % gx) * gy + (iy % gy)
        else:
            group = i % replicates
        order = np.argsort(group, kind="stable")
        pts = pts[order].reshape(replicates, per_replicate, 2)
        r0, r1 = (0, replicates) if replicate_range is None else replicate_range
        u2 = np.broadcast_to(pts[r0:r1], (count, r1 - r0, per_replicate, 2))
        if dims <= 2:
            return np.ascontiguousarray(u2[..., :dims])
        extra = (np.arange(per_replicate)[None, :, None] + 0.5) / per_replicate
        extra = np.broadcast_to(extra, (count, r1 - r0, per_replicate, dims - 2))
        return np.concatenate([u2, extra], axis=-1)


class JitteredSampler(Sampler):
    """Stratified (jittered) sampling: one uniform point in each of nx × ny strata per replicate.

    Error ∝ N^-1 for smooth integrands and N^-3/4 across edges (Mitchell 1996).
    """

    name = "jittered"
    stream = 3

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
        corners, size = _strata_2d(per_replicate)
        jit = block_draw(first, count, (replicates, per_replicate, 2), seed, self.stream, rows=replicate_range)
        jit *= size
        jit += corners
        u2 = jit
        return _pad_dims(u2, first, count, replicates, per_replicate, dims, seed, self.stream, replicate_range)


@lru_cache(maxsize=64)
def periodic_poisson_disk(m: int, seed: int) -> np.ndarray:
    """A periodic (toroidal) Poisson-disk pattern of m points in [0, 1)², by dart throwing.

    Darts are accepted when their toroidal distance to every accepted point is at least
    r; r starts at 0.75 of the hexagonal-packing distance sqrt(2/(√3 m)) and shrinks by 5 %
    whenever 200·m darts in a row are rejected (the dart throwing of Cook 1986 and Dippé & Wold
    1985).  Cached: each photosite then uses a random toroidal shift of it.
    """
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x9D15C]))
    r = 0.75 * math.sqrt(2.0 / (math.sqrt(3.0) * m))
    pts = np.empty((m, 2))
    k = 0
    fails = 0
    batch = 64
    while k < m:
        cand = rng.random((batch, 2))
        for c in cand:
            if k:
                d = np.abs(pts[:k] - c)
                d = np.minimum(d, 1.0 - d)
                if np.any(d[:, 0] ** 2 + d[:, 1] ** 2 < r * r):
                    fails += 1
                    if fails > 200 * m:
                        r *= 0.95
                        fails = 0
                    continue
            pts[k] = c
            k += 1
            fails = 0
            if k == m:
                break
    return pts


class PoissonDiskSampler(Sampler):
    """Poisson-disk (blue-noise) samples: a cached periodic dart-throwing pattern per
    sample count, shifted toroidally (Cranley–Patterson rotation) by an independent
    uniform offset for each photosite and replicate, so no dart throwing runs per pixel
    and every point is uniformly distributed (unbiased)."""

    name = "poisson_disk"
    stream = 4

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
        base = periodic_poisson_disk(per_replicate, int(seed) & 0xFFFF)
        shift = block_draw(first, count, (replicates, 1, 2), seed, self.stream, rows=replicate_range)
        u2 = base + shift
        u2 -= u2 >= 1.0
        return _pad_dims(u2, first, count, replicates, per_replicate, dims, seed, self.stream, replicate_range)


@lru_cache(maxsize=64)
def _sobol_base(m: int, dims: int, seed: int) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # balance warning for m not a power of 2
        eng = qmc.Sobol(d=dims, scramble=True, seed=np.random.default_rng([int(seed), 0x50B0]))
        u: np.ndarray = eng.random(m)
    return np.floor(u * 2.0**32).astype(np.uint64).astype(np.uint32)


class SobolSampler(Sampler):
    """Owen-scrambled Sobol points (scipy.stats.qmc.Sobol) with an independent random
    digital shift (XOR) per photosite and replicate, which keeps the net's stratification
    and makes every point uniform.  Powers of two give the best balance."""

    name = "sobol"
    stream = 5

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
        base = _sobol_base(per_replicate, dims, int(seed) & 0xFFFFFFFF)
        shift = block_draw(first, count, (replicates, 1, dims), seed, self.stream, kind="uint32", rows=replicate_range)
        bits = np.bitwise_xor(base, shift)
        result: np.ndarray = (bits.astype(np.float64) + 0.5) * (1.0 / 2.0**32)
        return result


# ---------------------------------------------------------------------------------------------
# Halton: a cached scrambled base set + per-photosite/replicate Cranley–Patterson rotation
@lru_cache(maxsize=64)
def _halton_base(m: int, dims: int, seed: int) -> np.ndarray:
    """First m points of a scrambled Halton sequence in [0, 1)^dims (scipy.stats.qmc.Halton,
    random-permutation scrambling of the radical inverses, Owen 2017), read-only."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # scipy's seed/rng keyword transition
        eng = qmc.Halton(d=dims, scramble=True, seed=np.random.default_rng([int(seed), 0x4A17]))
        u: np.ndarray = eng.random(m)
    u.setflags(write=False)
    return u


class HaltonSampler(Sampler):
    """Scrambled Halton points (bases 2, 3, 5, ...; scipy.stats.qmc.Halton) under an independent
    uniform toroidal shift (Cranley & Patterson 1976) per photosite and replicate.

    One scrambled base set of ``per_replicate`` points is built per (count, dims, seed) and
    cached; the shift u ↦ u + Δ mod 1 with Δ ~ U[0, 1)^d makes every point exactly uniform
    (so the estimator is unbiased) and the replicates independent, while the shifted set keeps
    the base set's low discrepancy on the torus.
    """

    name = "halton"
    stream = 6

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
        base = _halton_base(per_replicate, dims, int(seed) & 0xFFFFFFFF)
        shift = block_draw(first, count, (replicates, 1, dims), seed, self.stream, rows=replicate_range)
        u: np.ndarray = base + shift
        u -= u >= 1.0
        return u


# ---------------------------------------------------------------------------------------------
# Owen-scrambled Sobol by hashing (Burley 2020)
def _rev8_table() -> np.ndarray:
    t = np.arange(256, dtype=np.uint16)
    r = np.zeros(256, dtype=np.uint16)
    for b in range(8):
        r |= ((t >> b) & 1) << (7 - b)
    return r.astype(np.uint8)


_REV8 = _rev8_table()


def reverse_bits32(x: np.ndarray) -> np.ndarray:
    """Bit reversal of uint32 values (bit 0 ↔ bit 31), by a 256-entry byte lookup table.

    The bytes are reversed individually by the table and then put in the opposite order.
    Returns a new C-contiguous uint32 array of x's shape.
    """
    x = np.ascontiguousarray(x, dtype=np.uint32)
    b = x.view(np.uint8).reshape(x.shape + (4,))
    out = _REV8[b[..., ::-1]]
    return out.view(np.uint32).reshape(x.shape)


_LK = tuple(np.uint32(c) for c in (0x6C50B47C, 0xB82F1E52, 0xC7AFE638, 0x8D22F6E6))


def laine_karras_permutation(x: np.ndarray, seed: np.ndarray) -> np.ndarray:
    """Burley's (2020, listing 2) Laine–Karras-style hash permutation of uint32 values.

    x ← x + seed, then four rounds x ← x ⊕ (x · c) with even constants c (mod 2³²).  Each output
    bit depends only on the same and lower input bits, so on bit-reversed integers this is a
    nested (Owen-style) scramble.  ``x`` and ``seed`` broadcast; uint32 arithmetic wraps.
    """
    x = np.add(x, seed, dtype=np.uint32)
    with np.errstate(over="ignore"):  # wrap-around is intended (scalars warn, arrays do not)
        for c in _LK:
            x ^= x * c
    return x


def nested_uniform_scramble(x: np.ndarray, seed: np.ndarray) -> np.ndarray:
    """Hash-based approximation of base-2 nested uniform (Owen) scrambling of 32-bit fractions
    x / 2³² (Burley 2020, "Practical Hash-based Owen Scrambling", JCGT 9(4), listing 3):
    reverse the bits, apply :func:`laine_karras_permutation` with ``seed``, reverse back.

    Prefix-preserving: two inputs sharing their leading j bits give outputs sharing exactly their
    leading j bits (the scramble is a permutation of every elementary interval's children).
    """
    return reverse_bits32(laine_karras_permutation(reverse_bits32(x), seed))


@lru_cache(maxsize=64)
def _sobol_reversed_ints(m: int, dims: int) -> np.ndarray:
    """Bit-reversed 32-bit integers of the first m unscrambled Sobol points (Joe–Kuo directions,
    scipy.stats.qmc.Sobol), shape (m, dims), read-only."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # balance warning for m not a power of 2
        u = qmc.Sobol(d=dims, scramble=False, bits=32).random(m)
    ints = np.floor(u * 2.0**32).astype(np.uint64).astype(np.uint32)
    rev = reverse_bits32(ints)
    rev.setflags(write=False)
    return rev


class OwenSobolSampler(Sampler):
    """Sobol points with an independent Owen (nested uniform) scramble per photosite, replicate
    and dimension, by Burley's (2020) hash-based approximation applied vectorised on uint32.

    Owen scrambling keeps the (t, m, s)-net structure (a power-of-two count gives a (0, m, 2)-net
    in 2-D), makes every point uniform and, unlike one scramble under random digital shifts
    (:class:`SobolSampler`), gives every replicate a different net, so replicate means are
    closer to independent Gaussians and |error|/std_error closer to Student's t.  The index
    shuffle of Burley's listing 4 is not applied: every replicate uses the whole first
    ``per_replicate`` points.  Cost: about 12 uint32 operations and two byte-table bit
    reversals per coordinate (one of them cached).
    """

    name = "owen_sobol"
    stream = 7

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
        rev = _sobol_reversed_ints(per_replicate, dims)
        seeds = block_draw(first, count, (replicates, 1, dims), seed, self.stream, kind="uint32", rows=replicate_range)
        bits = reverse_bits32(laine_karras_permutation(rev, seeds))
        return (bits.astype(np.float64) + 0.5) * (1.0 / 2.0**32)


# ---------------------------------------------------------------------------------------------
# Correlated multi-jittered sampling (Kensler 2013)
def cmj_points(nx: int, ny: int, perm_x: np.ndarray, perm_y: np.ndarray, jitter: np.ndarray) -> np.ndarray:
    """Correlated multi-jittered points (Kensler 2013, "Correlated Multi-Jittered Sampling",
    Pixar Technical Memo 13-01, listing 4 without the index shuffle) for any leading batch shape.

    Cell s = i + j·nx (column i < nx, row j < ny) holds
    x = (i + (perm_y[j] + jx)/ny)/nx,  y = (j + (perm_x[i] + jy)/nx)/ny,
    with one permutation ``perm_x`` of range(nx) and one ``perm_y`` of range(ny) per pattern
    (the same for all columns / rows: "correlated").  The pattern is jittered (one point per
    nx × ny cell) and n-rooks (one point per 1/(nx·ny) column and row) at once, and every point
    is uniform on its cell.

    Shapes: perm_x (..., nx), perm_y (..., ny) integers; jitter (..., nx·ny, 2) in [0, 1).
    Returns (..., nx·ny, 2) float64.
    """
    m = nx * ny
    s = np.arange(m)
    i, j = s % nx, s // nx
    px = np.take_along_axis(perm_x, np.broadcast_to(i, perm_x.shape[:-1] + (m,)), axis=-1)
    py = np.take_along_axis(perm_y, np.broadcast_to(j, perm_y.shape[:-1] + (m,)), axis=-1)
    out = np.empty(jitter.shape)
    out[..., 0] = (i + (py + jitter[..., 0]) / ny) / nx
    out[..., 1] = (j + (px + jitter[..., 1]) / nx) / ny
    np.minimum(out, np.nextafter(1.0, 0.0), out=out)  # guard the rounding of (m − 1 + u)/m
    return out


class MultiJitteredSampler(Sampler):
    """Correlated multi-jittered samples (Kensler 2013; Chiu, Shirley & Wang 1994's multi-jittered
    pattern with one shared permutation per axis): jittered over nx × ny cells (``grid_factors``)
    and n-rooks over nx·ny columns and rows at once, independently randomised per photosite
    and replicate (random permutations by sorting random keys, uniform jitter)."""

    name = "multijittered"
    stream = 8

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
        nx, ny = grid_factors(per_replicate)
        kx = block_draw(first, count, (replicates, nx), seed, self.stream + 10, rows=replicate_range)
        ky = block_draw(first, count, (replicates, ny), seed, self.stream + 20, rows=replicate_range)
        jit = block_draw(first, count, (replicates, per_replicate, 2), seed, self.stream, rows=replicate_range)
        u2 = cmj_points(nx, ny, np.argsort(kx, axis=-1), np.argsort(ky, axis=-1), jit)
        return _pad_dims(u2, first, count, replicates, per_replicate, dims, seed, self.stream, replicate_range)


_SAMPLERS = {
    cls.name: cls
    for cls in (
        GridSampler,
        RandomSampler,
        JitteredSampler,
        PoissonDiskSampler,
        SobolSampler,
        HaltonSampler,
        OwenSobolSampler,
        MultiJitteredSampler,
    )
}


def make_sampler(name: str) -> Sampler:
    """The sampler called ``name`` (one of :data:`SAMPLER_NAMES`)."""
    try:
        return _SAMPLERS[name]()
    except KeyError:
        raise ValueError(f"unknown sampler {name!r}; expected one of {', '.join(SAMPLER_NAMES)}") from None
