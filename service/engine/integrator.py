"""The integrator: the one hot loop that turns samples into per-photosite estimates.

For every photosite i it estimates an integral written as the expectation of an
*integrand* over canonical samples u ∈ [0, 1)^d,

    F_i = E_u[ f_i(u) ],

by Monte Carlo, with its standard error from the spread of independent replicate
means (see :mod:`service.engine.samplers`; Owen 1997, L'Ecuyer & Lemieux 2002).  The
integrand (built by :mod:`service.engine.imaging`)
maps u to a point on the photosite aperture, a point on the pupil, a time and a
wavelength, evaluates the scene and applies the weights; the integrator knows none of
that.  Photosites are processed in tiles of a bounded number of samples, so memory
stays bounded whatever the sensor size, and tiles run on a small thread pool (numpy
releases the GIL inside its kernels).  Tiles start on sampler block boundaries, so
results do not depend on the tiling or on the number of threads.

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

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np

from service.engine.protocols import Integrand, Photosites, Sampler, Scene
from service.engine.samplers import BLOCK

__all__ = ["Estimate", "aperture_integrand", "integrate", "integrate_function", "tile_photosites"]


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
    """

    mean: np.ndarray
    std_error: np.ndarray
    samples_per_photosite: int
    replicates: int
    samples_used: np.ndarray | None = None


def tile_photosites(samples_per_photosite: int, tile_samples: int) -> int:
    """Photosites per tile: a multiple of the sampler block holding about ``tile_samples`` samples."""
    per = max(1, tile_samples // max(1, samples_per_photosite))
    return max(BLOCK, (per // BLOCK) * BLOCK)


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
        Memory bound (samples per tile, about 100 bytes each) and threads.
    target_rel_error : float, optional
        Adaptive stopping: a photosite stops once std_error ≤ target × max(|mean|, rel_floor).
    max_rounds : int
        Most rounds of n samples (adaptive only).
    rel_floor : float
        Absolute floor (integrand units) under |mean| in the stopping rule, so dark photosites stop.
    """
    n = int(samples_per_photosite)
    R = int(replicates)
    if n < 1 or R < 1 or n % R:
        raise ValueError("samples_per_photosite must be a positive multiple of replicates")
    m = n // R
    C = int(channels)
    shape = (count,) if C == 1 else (count, C)
    tile = tile_photosites(n, tile_samples)
    rounds = max(1, int(max_rounds)) if target_rel_error else 1
    # running sums of replicate means (and their squares) per photosite
    s1 = np.zeros(shape)
    s2 = np.zeros(shape)
    nrep = np.zeros(count, dtype=np.int64)
    active = np.ones(count, dtype=bool)

    for rnd in range(rounds):
        rseed = _round_seed(seed, rnd)

        def work(first: int, rseed: int = rseed, active: np.ndarray = active) -> None:
            cnt = min(tile, count - first)
            act = active[first : first + cnt]
            if not act.any():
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
            rep = vals.mean(axis=2)  # (k, R[, C])
            where = slice(first, first + cnt) if dense else idx
            s1[where] += rep.sum(axis=1)
            s2[where] += np.einsum("kr...,kr...->k...", rep, rep)
            nrep[where] += R

        starts = range(0, count, tile)
        if workers > 1 and count > tile:
            with ThreadPoolExecutor(max_workers=workers) as pool:
                for _ in pool.map(work, starts):
                    pass
        else:
            for s in starts:
                work(s)
        if rounds > 1:
            mean, se = _moments(s1.copy(), s2.copy(), nrep, C)
            err = se if C == 1 else se.max(axis=1)
            ref = np.abs(mean) if C == 1 else np.abs(mean).max(axis=1)
            active = ~(err <= target_rel_error * np.maximum(ref, rel_floor))
            if not active.any():
                break
    mean, se = _moments(s1, s2, nrep, C)
    return Estimate(mean=mean, std_error=se, samples_per_photosite=n, replicates=R, samples_used=nrep * m)


def _moments(
    s1: np.ndarray, s2: np.ndarray, nrep: np.ndarray, C: int, block: int = 2**18
) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard error from the sums of replicate means, computed in place in ``s1`` (→ mean) and
    ``s2`` (→ std error), block by block: this runs once over the whole sensor, and every fresh full-size
    temporary would cost a first touch of its memory.  Photosites with fewer than two replicates get NaN."""
    k = nrep if C == 1 else nrep[:, None]
    with np.errstate(invalid="ignore", divide="ignore"):
        for i in range(0, s1.shape[0], block):
            m, q, kk = s1[i : i + block], s2[i : i + block], k[i : i + block]
            m /= kk  # mean of the replicate means
            q /= kk  # mean of their squares
            q -= m * m
            np.maximum(q, 0.0, out=q)  # population variance of the replicate means
            q /= kk - 1  # variance of the mean: Σ(x − x̄)²/(k(k − 1))
            np.sqrt(q, out=q)
    if np.any(nrep < 2):
        s2[nrep < 2] = np.nan
    return s1, s2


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
) -> Estimate:
    """Aperture-weighted mean radiance per photosite (area dimension only)."""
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
    )
