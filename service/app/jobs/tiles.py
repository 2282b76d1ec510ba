"""Tiled integration: one capture's photosites split into ranges of whole integrator tiles, each range
integrated on its own (on a Dask worker, or in this process between cancellation checks), the running
moments put together and the error model applied once over the whole image.

The integrator's random streams are keyed by the seed and the photosite block, its tiles start on block
boundaries, and each photosite's moments depend on its own samples only; so integrating a range of whole
tiles gives, photosite by photosite, the same moments as the single call, and the pooled error (which
needs every photosite's neighbours) is computed afterwards from the assembled moments exactly as
:func:`service.engine.integrator.integrate_function` does — the same bytes under any split, any number of
workers and any order of completion (``tests/test_jobs_tiles.py``).

Where the compiled area kernel applies (:func:`service.engine.kernels.area_moments_plan`), each range is integrated
by it, as a synchronous capture is; elsewhere by the numpy integrator
(:func:`service.engine.integrator.integrate_tiles`) — the same moments bit for bit either way.  Adaptive
requests (``target_rel_error``), whose later rounds depend on the pooled error of the earlier ones, are
integrated in one piece by the engine's own function.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np

from service.engine.integrator import (
    Estimate,
    Moments,
    estimate_from_moments,
    integrate_function,
    integrate_tiles,
    tile_photosites,
)
from service.engine.pooling import GridNeighbourSum
from service.engine.samplers import BLOCK

__all__ = ["Cancelled", "CancelToken", "RangeWork", "TileRange", "TiledIntegrator", "local_map"]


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
    """Photosites ``first`` .. ``stop − 1`` (whole integrator tiles) of one integration."""

    first: int
    stop: int


@dataclass
class RangeWork:
    """Everything a range of one integration needs (sent once per capture to each worker): the integrand and
    sampler of the numpy path, and ``compiled(first, stop, workers)`` — the compiled kernel's moments, or None
    where it does not apply."""

    integrand: Callable
    sampler: object
    samples_per_photosite: int
    replicates: int
    dims: int
    seed: int
    channels: int
    tile_samples: int
    compiled: Callable[..., Moments | None] | None = None

    def moments(self, r: TileRange, threads: int = 1) -> tuple[Moments, bool]:
        """The moments of the range's photosites, and whether the compiled kernel computed them (where it
        applies; the same bits either way)."""
        if self.compiled is not None and r.first % BLOCK == 0:
            mom = self.compiled(r.first, r.stop, threads)
            if mom is not None:
                return mom, True
        return integrate_tiles(
            self.integrand, self.sampler, r.first, r.stop, self.samples_per_photosite, self.replicates, self.dims,
            self.seed, self.channels, self.tile_samples, threads,
        ), False  # fmt: skip


def pack_moments(mom: Moments, compiled: bool, replicates: int) -> dict:
    """A range's moments as plain arrays to send back (k is R for every photosite of a one-round
    integration: not sent)."""
    if not np.all(mom.k == replicates):
        raise ValueError("a range of a one-round integration has every photosite's replicates")
    return {"first": mom.first, "mean": mom.mean, "m2": mom.m2, "ssw": mom.ssw, "compiled": compiled}


def unpack_moments(d: dict, replicates: int) -> tuple[Moments, bool]:
    k = np.broadcast_to(np.int64(replicates), (len(d["mean"]),))
    return Moments(int(d["first"]), k, d["mean"], d["m2"], d["ssw"]), bool(d["compiled"])


#: ``mapper(work, ranges)`` yields ``(range, moments, compiled)`` in any order
Mapper = Callable[[RangeWork, list[TileRange]], Iterable[tuple[TileRange, Moments, bool]]]


def local_map(token: CancelToken | None = None, workers: int = 1) -> Mapper:
    """A mapper integrating the ranges in this process on ``workers`` threads (numpy and the compiled kernel
    release the GIL), checking ``token`` before each range."""

    def one(work: RangeWork, r: TileRange) -> tuple[TileRange, Moments, bool]:
        if token is not None:
            token.check()
        return (r, *work.moments(r))

    def mapper(work: RangeWork, ranges: list[TileRange]) -> Iterator[tuple[TileRange, Moments, bool]]:
        if workers <= 1 or len(ranges) <= 1:
            for r in ranges:
                yield one(work, r)
            return
        with ThreadPoolExecutor(max_workers=workers) as pool:
            yield from pool.map(lambda r: one(work, r), ranges)

    mapper.check = token.check if token is not None else None  # type: ignore[attr-defined]
    return mapper


class TiledIntegrator:
    """A drop-in for :func:`~service.engine.integrator.integrate_function` that integrates ranges of
    ``tiles_per_range`` tiles through ``mapper`` (:func:`local_map`, or a Dask mapper) and reports
    ``progress(tiles_done, tiles, samples_done)`` as ranges complete.  ``exclusive``: used even where the
    compiled area kernel would integrate the whole image at once (the imaging path then passes the kernel's
    range function as ``compiled``, and each range runs compiled)."""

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
        self.compiled_ranges = 0  # ranges the compiled kernel integrated (in the last call)
        self.ranges = 0  # ranges in the last call
        # the mapper's cancellation check, which the compiled kernel calls between chunks (integration.py)
        self.check: Callable[[], None] | None = getattr(mapper, "check", None)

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
        compiled: Callable[..., Moments | None] | None = None,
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
        self.compiled_ranges = 0
        C = int(channels)
        tile = tile_photosites(n, tile_samples)
        tiles = -(-count // tile)
        per = self.tiles_per_range(tiles) if callable(self.tiles_per_range) else self.tiles_per_range
        step = max(1, int(per)) * tile
        if compiled is not None:  # the kernel's ranges start on a sampler block
            unit = tile * BLOCK // math.gcd(tile, BLOCK)
            step = -(-step // unit) * unit
        ranges = [TileRange(a, min(a + step, count)) for a in range(0, count, step)]
        self.ranges = len(ranges)
        work = RangeWork(integrand, sampler, n, R, dims, int(seed), C, int(tile_samples), compiled)
        done_tiles = done_samples = 0
        if self.progress is not None:
            self.progress(0, tiles, 0)

        estimate = getattr(self.mapper, "estimate", None)
        if (
            estimate is not None
            and isinstance(neighbour_sum, GridNeighbourSum)
            and neighbour_sum.rows * neighbour_sum.columns == count
        ):
            # the error model on the workers too (a Dask mapper): the API receives the estimate, not moments

            def on_range(r: TileRange) -> None:
                nonlocal done_tiles, done_samples
                done_tiles += -(-(r.stop - r.first) // tile)
                done_samples += (r.stop - r.first) * n
                if self.progress is not None:
                    self.progress(done_tiles, tiles, done_samples)

            mean, se, dof, self.compiled_ranges = estimate(work, ranges, count, neighbour_sum, on_range)
            k = np.full(count, R, dtype=np.int64)
            return Estimate(
                mean=mean, std_error=se, samples_per_photosite=n, replicates=R, samples_used=k * (n // R), dof=dof
            )

        def parts() -> Iterator[Moments]:  # copied into place as they come (no second full-size copy)
            nonlocal done_tiles, done_samples
            for r, mom, was_compiled in self.mapper(work, ranges):
                self.compiled_ranges += was_compiled
                yield mom
                done_tiles += -(-(r.stop - r.first) // tile)
                done_samples += (r.stop - r.first) * n
                if self.progress is not None:
                    self.progress(done_tiles, tiles, done_samples)

        return estimate_from_moments(parts(), count, n, R, C, neighbour_sum)
