"""Tiled integration: one capture's photosites split into ranges of whole integrator tiles, each range
integrated on its own (on a Dask worker, or in this process between cancellation checks), the running
moments put together and the error model applied once over the whole image.

The integrator's random streams are keyed by the seed and the photosite block, its tiles start on block
boundaries, and each photosite's moments depend on its own samples only; so integrating a range of whole
tiles gives, photosite by photosite, the same moments as the single call, and the pooled error (which
needs every photosite's neighbours) is computed afterwards from the assembled moments exactly as
:func:`service.engine.integrator.integrate_function` does — the same bytes under any split, any number of
workers and any order of completion (``tests/test_jobs_tiles.py``).

Adaptive requests (``target_rel_error``), whose later rounds depend on the pooled error of the earlier
ones, are integrated in one piece by the engine's own function.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from service.engine.integrator import Estimate, integrate_function, tile_photosites

# the integrator's running moments: used as they are (not re-implemented) so the assembled moments are
# the integrator's own, bit for bit
from service.engine.integrator import _Moments as Moments

__all__ = ["Cancelled", "CancelToken", "TileRange", "TiledIntegrator", "integrate_range", "local_map"]


class Cancelled(Exception):
    """The work was cancelled (by its client, a DELETE, a deadline or a shutdown); ``reason`` says which."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


@dataclass
class CancelToken:
    """Set to stop work at the next tile boundary; ``deadline_s`` (a :func:`time.monotonic` reading) stops it
    when passed."""

    event: threading.Event = field(default_factory=threading.Event)
    reason: str = "cancelled"
    deadline_s: float | None = None
    deadline_reason: str = "deadline exceeded"

    def cancel(self, reason: str) -> None:
        self.reason = reason
        self.event.set()

    def check(self) -> None:
        if self.event.is_set():
            raise Cancelled(self.reason)
        if self.deadline_s is not None and time.monotonic() > self.deadline_s:
            raise Cancelled(self.deadline_reason)


@dataclass(frozen=True)
class TileRange:
    """Photosites ``first`` .. ``stop − 1`` (whole tiles of ``tile`` photosites) of one integration."""

    first: int
    stop: int
    tile: int
    samples_per_photosite: int
    replicates: int
    dims: int
    seed: int
    channels: int


def integrate_range(integrand, sampler, r: TileRange) -> dict[str, np.ndarray | None]:
    """The integrator's running moments of photosites ``r.first`` .. ``r.stop − 1``, tile by tile as
    :func:`~service.engine.integrator.integrate_function` computes them (its round 0: the seed itself)."""
    n, R, C = r.samples_per_photosite, r.replicates, r.channels
    m = n // R
    count = r.stop - r.first
    shape = (count,) if C == 1 else (count, C)
    acc = Moments(count, shape, m)
    for s in range(r.first, r.stop, r.tile):
        cnt = min(r.tile, r.stop - s)
        u = sampler.samples(s, cnt, m, R, r.dims, r.seed) if r.dims > 0 else np.zeros((cnt, R, m, 0))
        vals = integrand(np.arange(s, s + cnt, dtype=np.int64), u)
        acc.add(slice(s - r.first, s - r.first + cnt), vals)
    return {"k": acc.k, "shift": acc.shift, "dmean": acc.dmean, "m2": acc.m2, "ssw": acc.ssw}


#: ``mapper(integrand, sampler, ranges)`` yields ``(range, moments)`` in any order
Mapper = Callable[[object, object, list[TileRange]], Iterable[tuple[TileRange, dict]]]


def local_map(token: CancelToken | None = None, workers: int = 1) -> Mapper:
    """A mapper integrating the ranges in this process on ``workers`` threads (numpy releases the GIL in
    its kernels), checking ``token`` before each range."""

    def one(integrand, sampler, r: TileRange) -> tuple[TileRange, dict]:
        if token is not None:
            token.check()
        return r, integrate_range(integrand, sampler, r)

    def mapper(integrand, sampler, ranges: list[TileRange]) -> Iterator[tuple[TileRange, dict]]:
        if workers <= 1 or len(ranges) <= 1:
            for r in ranges:
                yield one(integrand, sampler, r)
            return
        with ThreadPoolExecutor(max_workers=workers) as pool:
            yield from pool.map(lambda r: one(integrand, sampler, r), ranges)

    return mapper


class TiledIntegrator:
    """A drop-in for :func:`~service.engine.integrator.integrate_function` that integrates ranges of
    ``tiles_per_range`` tiles through ``mapper`` (:func:`local_map`, or a Dask mapper) and reports
    ``progress(tiles_done, tiles, samples_done)`` as ranges complete.  ``exclusive``: used even where the
    compiled area kernel (:mod:`service.engine.kernels`, the same bytes) would apply."""

    def __init__(
        self,
        mapper: Mapper,
        tiles_per_range: int | Callable[[int], int] = 1,
        progress: Callable[[int, int, int], None] | None = None,
        exclusive: bool = False,
    ) -> None:
        self.exclusive = exclusive  # True: used even where the compiled kernel applies (integration.py)
        self.mapper = mapper
        self.tiles_per_range = tiles_per_range
        self.progress = progress
        self.used = False  # whether a tiled integration ran (the plan reports it)

    def __call__(
        self,
        integrand,
        count: int,
        sampler,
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
        neighbour_sum=None,
    ) -> Estimate:
        n, R = int(samples_per_photosite), int(replicates)
        if target_rel_error and max_rounds > 1 or n < 1 or R < 1 or n % R:
            # adaptive rounds depend on the pooled error of the earlier ones: one piece, the engine's own path
            return integrate_function(
                integrand,
                count,
                sampler,
                n,
                R,
                dims,
                seed,
                channels=channels,
                tile_samples=tile_samples,
                workers=workers,
                target_rel_error=target_rel_error,
                max_rounds=max_rounds,
                rel_floor=rel_floor,
                neighbour_sum=neighbour_sum,
            )
        self.used = True
        m = n // R
        C = int(channels)
        tile = tile_photosites(n, tile_samples)
        tiles = -(-count // tile)
        per = self.tiles_per_range(tiles) if callable(self.tiles_per_range) else self.tiles_per_range
        step = max(1, int(per)) * tile
        ranges = [TileRange(a, min(a + step, count), tile, n, R, dims, int(seed), C) for a in range(0, count, step)]
        shape = (count,) if C == 1 else (count, C)
        acc = Moments(count, shape, m)
        done_tiles = done_samples = 0
        if self.progress is not None:
            self.progress(0, tiles, 0)
        for r, mom in self.mapper(integrand, sampler, ranges):
            sl = slice(r.first, r.stop)
            acc.k[sl] = mom["k"]
            acc.shift[sl] = mom["shift"]
            acc.dmean[sl] = mom["dmean"]
            acc.m2[sl] = mom["m2"]
            if acc.ssw is not None:
                acc.ssw[sl] = mom["ssw"]
            done_tiles += -(-(r.stop - r.first) // tile)
            done_samples += (r.stop - r.first) * n
            if self.progress is not None:
                self.progress(done_tiles, tiles, done_samples)
        mean, se, dof = acc.result(neighbour_sum, final=True)
        return Estimate(mean=mean, std_error=se, samples_per_photosite=n, replicates=R, samples_used=acc.k * m, dof=dof)
