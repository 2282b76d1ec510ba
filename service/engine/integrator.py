"""The integrator: the one hot loop that turns samples into per-photosite estimates.

For every photosite i it estimates an integral written as the expectation of an
*integrand* over canonical samples u ∈ [0, 1)^d,

    F_i = E_u[ f_i(u) ],

by Monte Carlo, with its standard error from the spread of independent replicate
means (see :mod:`service.engine.samplers`; Owen 1997, L'Ecuyer & Lemieux 2002), optionally pooled over each
photosite's neighbourhood so that it is calibrated across discontinuities too (see :func:`integrate_function`,
"Error model", and :func:`pooled_error`), with per-photosite degrees of freedom.  The integrand (built by
:mod:`service.engine.imaging`)
maps u to a point on the photosite aperture, a point on the pupil, a time and a
wavelength, evaluates the scene and applies the weights; the integrator knows none of
that.  Samples are drawn and evaluated in tiles of at most ``tile_samples`` samples (or one replicate,
if larger), whatever the split between photosites and samples: a tile is as many photosites as fit, and a
photosite whose samples do not fit is split over steps of whole replicates whose moments are merged exactly
(:func:`tile_photosites`, :func:`replicates_per_step`), so memory per worker stays bounded whatever the
sensor size and samples per pixel.  Tiles run on a small thread pool (numpy releases the GIL inside its
kernels).  The sampler's streams are counter-keyed per block of photosites and jump ahead to a tile's first
photosite or replicate, so results do not depend on the tiling or on the number of threads.

Adaptive sampling: with ``target_rel_error`` the integrator runs rounds of n samples
(each round independent, from its own seed stream) and keeps sampling only the
photosites whose standard error is still above target × max(|F_i|, floor).

References
----------
Owen, A. B. (1997). Scrambled net variance for integrals of smooth functions. *The Annals of
Statistics*, 25(4), 1541–1562. https://doi.org/10.1214/aos/1031594731

L'Ecuyer, P. & Lemieux, C. (2002). Recent advances in randomized quasi-Monte Carlo methods. In
M. Dror, P. L'Ecuyer & F. Szidarovszky (Eds.), *Modeling Uncertainty*, 419–474. Springer.
https://doi.org/10.1007/0-306-48102-2_20

Owen, A. B. (2013). *Monte Carlo Theory, Methods and Examples*. https://artowen.su.domains/mc/
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from scipy.special import chdtri

from service.engine.pooling import GridNeighbourSum, NeighbourSum
from service.engine.protocols import Integrand, Photosites, Sampler, Scene
from service.engine.samplers import BLOCK

__all__ = [
    "Estimate",
    "Moments",
    "aperture_integrand",
    "estimate_from_moments",
    "integrate",
    "integrate_function",
    "integrate_tiles",
    "pooled_error",
    "pooled_error_rows",
    "replicates_per_step",
    "tile_photosites",
]


@dataclass
class Estimate:
    """Per-photosite Monte Carlo estimate.

    Attributes
    ----------
    mean : ndarray (count,) or (count, channels)
        Estimated integral, in the integrand's units.
    std_error : ndarray, same shape
        Standard error of ``mean`` (NaN where fewer than 2 replicates).
    samples_per_photosite : int
        Samples per photosite per round.
    replicates : int
        Replicates per round.
    samples_used : ndarray (count,) of int, optional
        Samples actually used per photosite (differs between photosites when adaptive).
    dof : ndarray, same shape as ``mean``, optional
        Degrees of freedom of ``std_error``: |mean − truth|/std_error follows Student's t with ``dof``
        degrees of freedom (NaN where there is no error estimate).
    """

    mean: np.ndarray
    std_error: np.ndarray
    samples_per_photosite: int
    replicates: int
    samples_used: np.ndarray | None = None
    dof: np.ndarray | None = None


def tile_photosites(samples_per_photosite: int, tile_samples: int) -> int:
    """Photosites per tile: as many as hold ``tile_samples`` samples (at least one) — a multiple of the
    sampler block where a block fits, so its draws come from one stream without a jump ahead."""
    per = max(1, tile_samples // max(1, samples_per_photosite))
    return (per // BLOCK) * BLOCK if per >= BLOCK else per


def replicates_per_step(per_replicate: int, replicates: int, tile_samples: int) -> int:
    """Replicates of one photosite drawn and evaluated at once: all R where the photosite's n samples fit in
    ``tile_samples``, else as many whole replicates as fit (at least one), so that a step never holds more
    than max(tile_samples, per_replicate) samples."""
    return max(1, min(int(replicates), tile_samples // max(1, per_replicate)))


def _accepts_replicate_offset(integrand: Integrand) -> bool:
    try:
        return "replicate_offset" in inspect.signature(integrand).parameters
    except (TypeError, ValueError):  # builtins without a signature
        return False


def _round_seed(seed: int, rnd: int) -> int:
    if rnd == 0:
        return int(seed)
    return int(np.random.SeedSequence([int(seed), 0xADA97, rnd]).generate_state(1, np.uint64)[0] >> 1)


def integrate_function(
    integrand: Integrand,
    count: int,
    sampler: Sampler,
    samples_per_photosite: int,
    replicates: int,
    dims: int,
    seed: int,
    channels: int = 1,
    tile_samples: int = 2**19,
    workers: int = 2,
    target_rel_error: float | None = None,
    max_rounds: int = 1,
    rel_floor: float = 0.0,
    neighbour_sum: NeighbourSum | None = None,
) -> Estimate:
    """Estimate E_u[f_i(u)] for photosites i = 0 .. count−1.

    Parameters
    ----------
    integrand : callable (idx, u) -> array
        ``idx`` int array (k,) of photosite indices, ``u`` (k, R, m, dims) canonical samples; returns
        (k, R, m) or (k, R, m, channels) values.
    count : int
        Number of photosites.
    sampler : Sampler
    samples_per_photosite, replicates : int
        n samples per photosite per round, split into R replicates (n % R == 0).
    dims : int
        Dimensions of u (0 means the integrand needs no samples: it is evaluated once, exactly).
    seed : int
    channels : int
    tile_samples, workers : int
        Memory bound (most samples one worker holds at once, or one replicate if larger; about 250 bytes each
        for the heaviest integrand) and threads.
    target_rel_error : float, optional
        Adaptive stopping: a photosite stops once std_error ≤ target × max(|mean|, rel_floor).
    max_rounds : int
        Most rounds of n samples (adaptive only).
    rel_floor : float
        Absolute floor (integrand units) under |mean| in the stopping rule, so dark photosites stop.
    neighbour_sum : callable, optional
        Sum over each photosite's neighbourhood (:mod:`service.engine.pooling`): pool the variance estimates
        of neighbouring photosites (see below).  None: each photosite's own replicates only.

    Error model
    -----------
    The replicate means of a photosite are independent (each replicate is independently randomised), so
    their spread is an unbiased estimate of the estimator's variance; alone, with R = 4 replicates, it is
    not calibrated where the integrand is discontinuous.  Across an edge a replicate mean takes only a few
    values (stratified samplers put the edge in the same stratum in every replicate, so each replicate
    mean is one Bernoulli draw; a random sampler misses a sliver), so |error|/std_error is far from
    Student's t: on a 5° slanted edge at 16 spp 18–43 % of the edge photosites reported std_error 0 and
    ±2·std_error covered the truth in 57–77 % of them instead of 86 %.  No per-photosite statistic of
    those few values can fix that (when every replicate agrees, nothing in the photosite tells how far the
    truth is).  So, with ``neighbour_sum``, each photosite's replicate variance is *pooled* with its
    neighbours' (the empirical-Bayes moderated variance of Smyth 2004, "Linear models and empirical Bayes
    methods for assessing differential expression in microarray experiments", Stat. Appl. Genet. Mol. Biol.
    3(1), doi:10.2202/1544-6115.1027, with the prior taken from the neighbourhood, as Monte Carlo renderers
    filter per-pixel variance estimates spatially: Rousselle, Knaus & Zwicker 2012, "Adaptive rendering
    with non-local means filtering", ACM TOG 31(6)), weighted by each neighbour's *sample* variance: a
    photosite whose samples all agree (a plateau) carries no information about the variance of the edge
    next to it, and the weight keeps plateaus from diluting it, while a photosite on an edge that all of
    its samples missed still gets its neighbours' variance.  Neighbours much noisier than the photosite's own
    upper bound on its variance count less (non-local-means similarity weights, Buades, Coll & Morel 2005,
    as Rousselle et al. 2012 filter variance), and a rule-of-three bound keeps what the photosite's samples
    may have missed (:func:`pooled_error`).  The degrees of freedom are those of the pooled estimate
    (Satterthwaite 1946 / Kish effective count), reported per photosite in ``Estimate.dof``.  Measured
    calibration (benchmarks/CALIBRATION.md, tests/test_calibration.py): ±2 and ±4·std_error within 0.03 of
    the t promise on slanted edges, checkerboards, zone plates, a CRT shadow mask, a defocused edge and the
    Cornell box for every randomised sampler at 16, 64 and 256 spp (one case at 0.031).
    """
    acc = _accumulate(
        integrand, 0, count, sampler, samples_per_photosite, replicates, dims, seed, channels, tile_samples,
        workers, target_rel_error, max_rounds, rel_floor, neighbour_sum,
    )  # fmt: skip
    mean, se, dof = acc.result(neighbour_sum, final=True)
    return Estimate(
        mean=mean,
        std_error=se,
        samples_per_photosite=int(samples_per_photosite),
        replicates=int(replicates),
        samples_used=acc.k * acc.m,
        dof=dof,
    )


@dataclass
class Moments:
    """The finished moments of photosites ``first`` .. ``first + len(k) − 1``, a range of whole tiles, as
    :func:`integrate_tiles` (or the compiled kernel, :func:`service.engine.kernels.area_moments_plan`) computes
    them: per photosite k replicates, ``mean`` (shift + mean of the replicate means relative to it, the
    sum :func:`integrate_function` forms), ``m2`` (Σ of the replicate means' squared deviations) and ``ssw``
    (the within-replicate Σ of squares; None for one sample per replicate), in the integrand's units (squared
    for m2 and ssw) — what :func:`pooled_error` takes.  :func:`estimate_from_moments` puts ranges together and
    applies the error model once."""

    first: int
    k: np.ndarray
    mean: np.ndarray
    m2: np.ndarray
    ssw: np.ndarray | None


def integrate_tiles(
    integrand: Integrand,
    sampler: Sampler,
    first: int,
    stop: int,
    samples_per_photosite: int,
    replicates: int,
    dims: int,
    seed: int,
    channels: int = 1,
    tile_samples: int = 2**19,
    workers: int = 1,
) -> Moments:
    """The moments of photosites ``first`` .. ``stop − 1`` exactly as :func:`integrate_function` forms them (one
    round, not adaptive): the sampler's streams are keyed by photosite block and each photosite's moments
    depend on its own samples only, so ranges integrated apart (in any order, on any machine) and merged by
    :func:`estimate_from_moments` give the bytes of one call.  ``first`` must start a tile
    (:func:`tile_photosites` of ``samples_per_photosite`` and ``tile_samples``)."""
    tile = tile_photosites(int(samples_per_photosite), tile_samples)
    if first % tile or not 0 <= first < stop:
        raise ValueError(f"a range starts on a tile boundary (multiples of {tile} photosites) and is not empty")
    acc = _accumulate(
        integrand, first, stop, sampler, samples_per_photosite, replicates, dims, seed, channels, tile_samples,
        workers, None, 1, 0.0, None,
    )  # fmt: skip
    mean = acc.dmean
    mean += acc.shift  # as _Moments.result forms it
    return Moments(first, acc.k, mean, acc.m2, acc.ssw)


def estimate_from_moments(
    parts: Iterable[Moments],
    count: int,
    samples_per_photosite: int,
    replicates: int,
    channels: int = 1,
    neighbour_sum: NeighbourSum | None = None,
) -> Estimate:
    """The estimate of photosites 0 .. count − 1 from the moments of ranges covering them (each once, in any
    order): the ranges' moments are copied into place and the error model (:func:`pooled_error`) runs once over
    the whole, as :func:`integrate_function` does."""
    n, R, C = int(samples_per_photosite), int(replicates), int(channels)
    m = n // R
    shape = (count,) if C == 1 else (count, C)
    k = np.zeros(count, dtype=np.int64)
    mean, m2 = np.empty(shape), np.empty(shape)
    ssw = np.empty(shape) if m > 1 else None
    covered = 0
    for p in parts:
        sl = slice(p.first, p.first + len(p.k))
        k[sl], mean[sl], m2[sl] = p.k, p.mean, p.m2
        if ssw is not None and p.ssw is not None:
            ssw[sl] = p.ssw
        covered += len(p.k)
    if covered != count:
        raise ValueError(f"the ranges cover {covered} photosites, not {count}")
    mean, se, dof = pooled_error(mean, m2, ssw, k, m, neighbour_sum)
    return Estimate(mean=mean, std_error=se, samples_per_photosite=n, replicates=R, samples_used=k * m, dof=dof)


def _accumulate(
    integrand: Integrand,
    base: int,
    stop: int,
    sampler: Sampler,
    samples_per_photosite: int,
    replicates: int,
    dims: int,
    seed: int,
    channels: int,
    tile_samples: int,
    workers: int,
    target_rel_error: float | None,
    max_rounds: int,
    rel_floor: float,
    neighbour_sum: NeighbourSum | None,
) -> _Moments:
    """The running moments of photosites ``base`` .. ``stop − 1`` (see :func:`integrate_function`)."""
    n = int(samples_per_photosite)
    R = int(replicates)
    if n < 1 or R < 1 or n % R:
        raise ValueError("samples_per_photosite must be a positive multiple of replicates")
    m = n // R
    C = int(channels)
    count = stop - base
    shape = (count,) if C == 1 else (count, C)
    tile = tile_photosites(n, tile_samples)
    step = replicates_per_step(m, R, tile_samples)  # < R only where one photosite's n samples exceed a tile
    offset_aware = step < R and _accepts_replicate_offset(integrand)
    rounds = max(1, int(max_rounds)) if target_rel_error else 1
    acc = _Moments(count, shape, m)
    active = np.ones(count, dtype=bool)

    for rnd in range(rounds):
        rseed = _round_seed(seed, rnd)

        def work(first: int, rseed: int = rseed, active: np.ndarray = active) -> None:
            cnt = min(tile, stop - first)
            act = active[first - base : first - base + cnt]
            if not act.any():
                return
            if step < R:  # tile = one photosite: its replicates in steps, merged exactly at the end
                _split_photosite(first, rseed)
                return
            if dims > 0:
                u = sampler.samples(first, cnt, m, R, dims, rseed)
            else:
                u = np.zeros((cnt, R, m, 0))
            idx = np.arange(first, first + cnt, dtype=np.int64)
            dense = bool(act.all())
            if not dense:
                u = u[act]
                idx = idx[act]
            vals = integrand(idx, u)
            acc.add(slice(first - base, first - base + cnt) if dense else idx - base, vals)

        def _split_photosite(first: int, rseed: int) -> None:
            idx = np.array([first], dtype=np.int64)
            rep = np.empty((1, R) + shape[1:])
            ssw = np.zeros((1,) + shape[1:]) if m > 1 else None
            shift: np.ndarray | None = None
            for r0 in range(0, R, step):
                r1 = min(R, r0 + step)
                if dims > 0:
                    u = sampler.samples(first, 1, m, R, dims, rseed, replicate_range=(r0, r1))
                else:
                    u = np.zeros((1, r1 - r0, m, 0))
                if offset_aware:
                    vals = integrand(idx, u, replicate_offset=r0, replicates=R)  # type: ignore[call-arg]
                else:
                    vals = integrand(idx, u)
                if shift is None:
                    shift = acc.shift_for(slice(first - base, first - base + 1), vals)
                part, pssw = acc.replicate_sums(vals, shift)
                rep[:, r0:r1] = part
                if ssw is not None and pssw is not None:
                    ssw += pssw
                del u, vals
            assert shift is not None
            acc.merge(slice(first - base, first - base + 1), shift, rep, ssw)

        starts = range(base, stop, tile)
        if workers > 1 and count > tile:
            with ThreadPoolExecutor(max_workers=workers) as pool:
                for _ in pool.map(work, starts):
                    pass
        else:
            for s in starts:
                work(s)
        if rounds > 1:
            mean, se, _ = acc.result(neighbour_sum)
            err = se if C == 1 else se.max(axis=1)
            ref = np.abs(mean) if C == 1 else np.abs(mean).max(axis=1)
            active = ~(err <= target_rel_error * np.maximum(ref, rel_floor))
            if not active.any():
                break
    return acc


class _Moments:
    """Running per-photosite moments, numerically stable (no E[x²] − E[x]² cancellation).

    Per photosite: ``shift``, its first sample value (every later value is stored relative to it: the
    shifted-data algorithm, so a large common offset cancels exactly, by Sterbenz's lemma, before any
    sum is formed, and constant data give exact zeros); k, the replicate means seen so far; ``dmean``, their
    mean relative to ``shift``; ``m2``, Σ(x_r − mean)² over them; ``ssw``, Σ over every sample of
    (f − its replicate's mean)².  A batch of R replicate means is merged with the running moments by Chan,
    Golub & LeVeque's (1983) pairwise update M2 ← M2 + M2_b + δ²·k·R/(k + R), δ = mean_b − mean, which is
    Welford's update for R = 1.  The sample sum of squares about the photosite mean is ssw + m·m2.
    """

    def __init__(self, count: int, shape: tuple[int, ...], m: int) -> None:
        self.m = m
        self.k = np.zeros(count, dtype=np.int64)
        self.shift = np.zeros(shape)
        self.dmean = np.zeros(shape)
        self.m2 = np.zeros(shape)
        # one sample per replicate: no within spread
        self.ssw: np.ndarray | None = np.zeros(shape) if m > 1 else None

    def add(self, where: slice | np.ndarray, vals: np.ndarray) -> None:
        """Merge a batch of R complete replicates (vals (k, R, m[, C])) of the photosites ``where``."""
        shift = self.shift_for(where, vals)
        rep, bssw = self.replicate_sums(vals, shift)
        self.merge(where, shift, rep, bssw)

    def shift_for(self, where: slice | np.ndarray, vals: np.ndarray) -> np.ndarray:
        """The photosites' shift: their first sample value (set now if they have none yet)."""
        if not self.k[where].any():
            shift: np.ndarray = vals[:, 0, 0].copy()
            self.shift[where] = shift
            return shift
        stored: np.ndarray = self.shift[where]
        return stored

    def replicate_sums(self, vals: np.ndarray, shift: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
        """(replicate means relative to ``shift`` (k, R[, C]), Σ of squares about them (k[, C]) or None for m = 1).

        Each replicate mean depends only on its own m values, so the means of a photosite whose replicates
        come in several steps are bit for bit those of one step; the within sums are added step by step."""
        # sums by einsum: numpy's mean over a short axis (R = 4) is several times slower
        d = vals - (shift[:, None, None] if vals.ndim == 3 else shift[:, None, None, :])
        m = vals.shape[2]
        if m > 1:
            rep = np.einsum("krm...->kr...", d)
            rep *= 1.0 / m  # replicate means, relative to shift
            d -= rep[:, :, None]
            bssw: np.ndarray | None = np.einsum("krm...,krm...->k...", d, d)
        else:
            rep = d[:, :, 0]
            bssw = None
        return rep, bssw

    def merge(self, where: slice | np.ndarray, shift: np.ndarray, rep: np.ndarray, bssw: np.ndarray | None) -> None:
        """Merge R replicate means ``rep`` (relative to ``shift``, the photosites' stored shift) and their within
        sum of squares into the running moments (Chan, Golub & LeVeque's pairwise update)."""
        k0 = self.k[where]
        first = not k0.any()
        R = rep.shape[1]
        bmean = np.einsum("kr...->k...", rep)
        bmean *= 1.0 / R
        c = rep - bmean[:, None]
        bm2 = np.einsum("kr...,kr...->k...", c, c)
        if first:
            self.dmean[where] = bmean
            self.m2[where] = bm2
            if self.ssw is not None and bssw is not None:
                self.ssw[where] = bssw
        else:
            kk = k0 if rep.ndim == 2 else k0[:, None]
            delta = bmean - self.dmean[where]
            tot = kk + R
            self.dmean[where] += delta * (R / tot)
            self.m2[where] += bm2 + delta * delta * (kk * R / tot)
            if self.ssw is not None and bssw is not None:
                self.ssw[where] += bssw
        self.k[where] += R

    def result(
        self, neighbour_sum: NeighbourSum | None = None, final: bool = False
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(mean, std_error, dof).  ``final``: reuse the accumulators' memory for the outputs (no fresh
        full-size arrays, whose first touch costs as much as the arithmetic); the moments are spent."""
        if not final:
            return pooled_error(self.shift + self.dmean, self.m2, self.ssw, self.k, self.m, neighbour_sum)
        mean = self.dmean
        mean += self.shift
        return pooled_error(mean, self.m2, self.ssw, self.k, self.m, neighbour_sum, out=self.shift)


#: ±2 std_error = (3/N)·s̄ at most for a photosite whose own samples may have missed what varies around it
RARE_EVENT_BOUND = 1.5
#: the centre's bound on its own sample variance in the similarity weights: the one-sided 84 % upper
#: confidence limit of σ² given s² from N normal samples, σ²/s² ≤ (N − 1)/χ²_{0.16}(N − 1)
VARIANCE_BOUND_QUANTILE = 0.16


@functools.lru_cache(maxsize=64)
def _variance_bound_scalar(n: float) -> float:
    # χ²_q(ν) = chdtri(ν, 1 − q), the inverse of the χ² survival function
    return float((n - 1.0) / chdtri(n - 1.0, 1.0 - VARIANCE_BOUND_QUANTILE)) if n > 1 else 1.0


def _variance_bound(ntot: float | np.ndarray) -> float | np.ndarray:
    """(N − 1)/χ²_{0.16}(N − 1) for each photosite's sample count N (scalar or array)."""
    if not np.ndim(ntot):
        return _variance_bound_scalar(float(ntot))
    n = np.asarray(ntot, dtype=np.float64)
    u, inv = np.unique(n, return_inverse=True)
    return np.array([_variance_bound_scalar(float(x)) for x in u])[inv].reshape(n.shape)


def pooled_error(
    mean: np.ndarray,
    m2: np.ndarray,
    ssw: np.ndarray | None,
    k: np.ndarray,
    m: int,
    neighbour_sum: NeighbourSum | None = None,
    out: np.ndarray | None = None,
    workers: int = 2,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Standard error and degrees of freedom of each photosite's mean from its running moments.

    Returns ``(mean, std_error, dof)``.  Let S_i = m2_i/(k_i − 1), the variance of one replicate mean
    (unbiased from k_i independent replicates), and s_i² = (ssw_i + m·m2_i)/(N_i − 1) the variance of the
    N_i = k_i·m samples themselves.  Without ``neighbour_sum``, std_error² = S_i/k_i with k_i − 1 degrees of
    freedom (the classic replicate estimate).  With it, the replicate variances of the neighbourhood N(i)
    are pooled in two ways.  The plain pool P weights each neighbour by its sample variance, the similarity
    pool A also by how far that exceeds the centre's upper confidence bound c_N·s_i² on its own
    (c_N = (N − 1)/χ²_{0.16}(N − 1), the one-sided 84 % bound of σ² given s² from N samples):

        P_i = Σ_j s_j² S_j / Σ_j s_j²,   A_i = Σ_j w_ij S_j / Σ_j w_ij,   w_ij = s_j²·min(1, (c_N s_i²/s_j²)²)

    (non-local-means weights: Buades, Coll & Morel 2005, CVPR; Rousselle, Knaus & Zwicker 2012, ACM TOG
    31(6), doi:10.1145/2366145.2366214, weight Monte Carlo pixels and their variance estimates so).  A alone misses
    what a photosite's samples may not have hit — a sliver or the tail of a blur whose neighbours vary more —
    so the plain pool is kept up to the rule-of-three bound B_i = (1.5·s̄_i/N_i)², s̄_i² = Σ_j s_j⁴ / Σ_j s_j²
    (Hanley & Lippman-Hand 1983, JAMA 249(13): N uniform samples all miss a fraction p of the photosite with
    probability (1 − p)^N, so p < 3/N at 95 %; ±2 std_error = (3/N)·s̄, the neighbourhood's sample std as the
    missed contrast):

        std_error_i² = max(A_i / k_i, min(P_i / k_i, B_i)),   floored at s_i² / N_i³,

    with the degrees of freedom of the pool that gave it, ν_i = (Σ_j w_ij)² / Σ_j w_ij²/(k_j − 1) (Kish's
    effective number of pooled estimates times their k − 1, the Satterthwaite count for estimates of equal
    variance).  A photosite none of whose own samples varied (s_i² = 0) gets min(P_i / k_i, B_i); where no sample in
    N(i) varied, std_error_i² = S_i/k_i = 0 unless the neighbours' means differ (the rule of three on that
    jump, see :func:`_error_block`).  The constants (84 %, the square, 1.5) were chosen on the calibration
    set of ``benchmarks/bench_calibration.py``.  The floor s_i/N_i^{3/2} — the error of a linear integrand of
    the same sample spread under the best (N-strata, one-dimensional) stratification any sampler here reaches
    — keeps a photosite whose samples varied from ever reporting std_error 0.  Photosites with k_i < 2 get
    NaN (no error estimate).  See :func:`integrate_function` for why and the references.  A grid's row blocks
    are processed on ``workers`` threads (the same bits with any number).
    """
    C = 1 if mean.ndim == 1 else mean.shape[1]
    count = mean.shape[0]
    # k is the same everywhere unless adaptive: then a scalar, else a broadcastable array
    kk: float | np.ndarray
    if count and k.min() == k.max():
        kk = float(k.flat[0])
    else:
        kk = (k if C == 1 else k[:, None]).astype(np.float64)
    if neighbour_sum is None:
        se, dof = _error_block(m2, ssw, kk, m, None)
    else:
        # blocks of photosites with the halo their neighbourhoods need (one block where the layout has none),
        # so every temporary is block-sized and stays in cache
        se = np.empty_like(m2) if out is None else out  # ``out``: a spare buffer of m2's shape
        dof = np.empty_like(m2)

        def block(item: tuple[slice, slice, NeighbourSum]) -> None:
            halo, inner, local = item
            kb = kk if isinstance(kk, float) else kk[halo]
            sb, db = _error_block(m2[halo], None if ssw is None else ssw[halo], kb, m, local, mean[halo])
            dst = slice(halo.start + inner.start, halo.start + inner.stop)
            se[dst] = sb[inner]
            dof[dst] = db[inner]

        # blocks read only the inputs and write disjoint rows of the outputs, so they run on ``workers`` threads
        # (numpy and the compiled similarity pass release the GIL) with the same bits as one after another
        items = list(_blocks_of(neighbour_sum, count))
        if workers > 1 and len(items) > 1:
            with ThreadPoolExecutor(max_workers=min(workers, len(items))) as pool:
                for _ in pool.map(block, items):
                    pass
        else:
            for item in items:
                block(item)
    if np.any(np.asarray(kk) < 2):
        bad = np.broadcast_to(np.asarray(kk) < 2, se.shape)
        se[bad] = np.nan
        dof[bad] = np.nan
    return mean, se, dof


def pooled_error_rows(
    mean: np.ndarray,
    m2: np.ndarray,
    ssw: np.ndarray | None,
    k: int,
    m: int,
    grid: GridNeighbourSum,
    row0: int,
    row1: int,
    first_row: int,
) -> tuple[np.ndarray, np.ndarray]:
    """(std_error, dof) of grid rows ``row0`` .. ``row1 − 1`` alone, exactly as :func:`pooled_error` forms them
    for the whole grid (the same blocks, the same bits), from moments that cover grid rows ``first_row`` on —
    at least the halo those rows' neighbourhoods need (``grid.radius · rows period`` rows either side, within
    the grid).  ``row0`` and ``row1`` fall on the grid's row blocks (multiples of ``grid.block_rows``, or the
    last row); every photosite has ``k`` replicates (one round).  For splitting the error model over machines
    (a job's bands, :mod:`service.app.jobs.cluster`)."""
    cols = grid.columns
    base = first_row * cols
    C = 1 if mean.ndim == 1 else mean.shape[1]
    shape = ((row1 - row0) * cols,) if C == 1 else ((row1 - row0) * cols, C)
    se, dof = np.empty(shape), np.empty(shape)
    kk = float(k)
    for halo, inner, local in grid.blocks(grid.rows * cols):
        dst = slice(halo.start + inner.start, halo.start + inner.stop)
        if dst.start < row0 * cols or dst.stop > row1 * cols:
            continue
        lh = slice(halo.start - base, halo.stop - base)
        if lh.start < 0 or lh.stop > len(m2):
            raise ValueError(f"the moments (from grid row {first_row}) do not cover the halo of rows {row0}..{row1}")
        sb, db = _error_block(m2[lh], None if ssw is None else ssw[lh], kk, m, local, mean[lh])
        out = slice(dst.start - row0 * cols, dst.stop - row0 * cols)
        se[out] = sb[inner]
        dof[out] = db[inner]
    if kk < 2:
        se[:] = np.nan
        dof[:] = np.nan
    return se, dof


def _blocks_of(neighbour_sum: NeighbourSum, count: int) -> Iterator[tuple[slice, slice, NeighbourSum]]:
    """The neighbour sum's blocks (a grid's row blocks with halo), or one block of everything."""
    if isinstance(neighbour_sum, GridNeighbourSum):
        yield from neighbour_sum.blocks(count)
    else:
        yield slice(0, count), slice(0, count), neighbour_sum


def _error_block(
    m2: np.ndarray,
    ssw: np.ndarray | None,
    kk: float | np.ndarray,
    m: int,
    neighbour_sum: NeighbourSum | None,
    mean: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """(std_error, dof) of a block of photosites (see :func:`pooled_error`); fresh arrays, inputs untouched."""
    ntot = kk * m
    with np.errstate(invalid="ignore", divide="ignore"):
        s2 = m2 * m if ssw is None else ssw + m * m2  # sample variance (× (N − 1))
        s2 /= ntot - 1.0
        S = m2 / (kk - 1.0)  # variance of one replicate mean
        if np.ndim(kk) or kk < 2:
            S[np.broadcast_to(np.asarray(kk) < 2, S.shape)] = 0.0
            s2[np.broadcast_to(np.asarray(ntot) < 2, s2.shape)] = 0.0
        if neighbour_sum is None:
            S /= kk
            se = S
            dof = np.empty_like(se)
            dof[...] = kk - 1.0
            floor = s2
        else:
            # a photosite whose samples varied brings at least its floor to the pool (S ≥ k·s²/N³, the floor
            # below in replicate-mean units): where every replicate split an edge the same way (S = 0), its
            # quiet neighbours would otherwise pool nothing but zeros and report std_error 0
            np.maximum(S, s2 * (kk / (ntot * ntot * ntot)), out=S)
            wsum = neighbour_sum(s2)
            t = s2 * S
            se = neighbour_sum(t)  # Σ w S, then the pooled S̄, then the variance, then std_error
            has = wsum > 0
            np.divide(se, wsum, out=se, where=has)
            np.copyto(se, S, where=~has)
            se /= kk
            np.multiply(s2, s2, out=t)
            q = neighbour_sum(t)  # Σ s⁴: the dof (uniform k) and the quiet cap
            if np.ndim(kk):  # adaptive: per-photosite k − 1 in the dof
                t /= np.maximum(kk - 1.0, 1.0)
                w2 = neighbour_sum(t)
            else:
                w2 = q / max(kk - 1.0, 1.0)
            dof = wsum * wsum
            np.divide(dof, w2, out=dof, where=has)
            np.copyto(dof, np.broadcast_to(kk - 1.0, dof.shape), where=~has)
            del w2
            # ``se`` is now the plain pool P (every neighbour weighted by s²), ``dof`` its degrees of freedom.
            # Rare-event bound B: N samples miss a feature covering a fraction p of the photosite with
            # probability (1 − p)^N, so by the rule of three p < 3/N (95 %), and ±2 std_error = (3/N)·s̄, s̄ the
            # neighbourhood's weighted sample std (s̄² = Σ s⁴ / Σ s²) as the feature's contrast.  A photosite
            # keeps min(P, B) of the plain pool, and a quiet one (s² = 0) no more.
            np.divide(q, wsum, out=q, where=has)  # s̄²
            q *= RARE_EVENT_BOUND**2 / (ntot * ntot)
            np.minimum(se, q, out=se, where=has)
            del q
            # similarity pool A (non-local-means weights): neighbours whose sample variance exceeds the centre's
            # upper confidence bound on its own count less, w_ij = s_j²·min(1, (c_N·s_i²/s_j²)²); std_error² =
            # max(A, min(P, B)), with A's degrees of freedom where A is the larger
            sim = getattr(neighbour_sum, "similarity_sums", None)
            if sim is not None:
                cap = s2 * _variance_bound(ntot)
                g = 1.0 if not np.ndim(kk) else 1.0 / np.maximum(kk - 1.0, 1.0)
                aw, a, aw2 = sim(s2, S, cap, g)
                del cap
                ok = aw > 0
                np.divide(a, aw, out=a, where=ok)
                a[~ok] = 0.0
                a /= kk
                if not np.ndim(kk):
                    aw2 /= max(kk - 1.0, 1.0)
                use = a > se
                np.copyto(se, a, where=use)
                aw *= aw
                np.divide(aw, aw2, out=aw, where=ok & use)
                np.copyto(dof, aw, where=ok & use)
                del a, aw, aw2, use, ok
            del S
            # a neighbourhood none of whose samples varied, but whose photosites' means differ (an edge along
            # photosite boundaries that leaves every photosite only slivers no sample hit): each photosite saw
            # one level, so by the rule of three the other covers < 3/N of it (95 %) and its error is below
            # ≈ (3/N)·J, J the RMS difference of the neighbours' means from its own; take that as ±2 std_error
            if mean is not None and not np.all(has):
                c = mean.reshape(-1)[0] if mean.size else 0.0
                dm = mean - c
                np.square(dm, out=t)
                sq = neighbour_sum(t)
                sm = neighbour_sum(dm)
                cnt = neighbour_sum(np.ones_like(dm))
                j2 = sq - 2.0 * dm * sm + cnt * dm * dm  # Σ_j (mean_j − mean_i)²
                j2 /= cnt
                j2[j2 <= 1e-24 * (sq / cnt)] = 0.0  # rounding of the expansion, not a difference
                j2 *= RARE_EVENT_BOUND**2 / (ntot * ntot)
                np.maximum(se, j2, out=se, where=~has)
                del sq, sm, cnt, j2
            del wsum, has
            floor = t
            np.copyto(floor, s2)
        floor /= ntot * ntot * ntot
        np.maximum(se, floor, out=se)
        np.sqrt(se, out=se)
    return se, dof


def aperture_integrand(scene: Scene, photosites: Photosites) -> Integrand:
    """Integrand of the foundation's area-only integral: scene radiance at a uniform point of the box aperture."""
    aperture = photosites.aperture

    def f(idx: np.ndarray, u: np.ndarray) -> np.ndarray:
        xc, yc = photosites.centres_at(idx)
        dx, dy, w = aperture.sample(u[..., 0], u[..., 1], idx)
        dx += xc[:, None, None]
        dy += yc[:, None, None]
        L = scene.radiance(dx, dy)
        if w is not None:
            L = L * (w if L.ndim == w.ndim else w[..., None])
        return L

    return f


def integrate(
    scene: Scene,
    photosites: Photosites,
    sampler: Sampler,
    samples_per_photosite: int,
    replicates: int,
    seed: int,
    tile_samples: int = 2**19,
    workers: int = 2,
    neighbour_sum: NeighbourSum | None = None,
) -> Estimate:
    """Aperture-weighted mean radiance per photosite (area dimension only).

    ``neighbour_sum`` as in :func:`integrate_function`: None (default here) gives each photosite's own
    replicate error (Student t with R − 1 dof); the request path pools neighbourhoods."""
    return integrate_function(
        aperture_integrand(scene, photosites),
        photosites.count,
        sampler,
        samples_per_photosite,
        replicates,
        2,
        seed,
        channels=int(getattr(scene, "channels", 1)),
        tile_samples=tile_samples,
        workers=workers,
        neighbour_sum=neighbour_sum,
    )
