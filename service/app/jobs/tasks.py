"""The functions Dask workers run: a whole job of any kind, or one range of a tiled capture.

They are module-level so a worker imports them by name; everything they return is plain data (bytes and
JSON-able dicts, or the integrator's moment arrays).  3-D scenes are loaded once per worker process and
kept in the 3-D scene layer's cache (``SENSORIUM_MITSUBA_CACHE`` scenes), so a sweep over one Mitsuba
scene loads it once per worker.
"""

from __future__ import annotations

import pickle
import time

import numpy as np
from distributed import get_worker

from service.app.integration import integrator_override
from service.app.jobs.kinds import run_kind, summary_of
from service.app.jobs.tiles import RangeWork, TiledIntegrator, TileRange, local_map, pack_moments
from service.app.settings import get_settings
from service.engine import kernels
from service.engine.errors import InputError
from service.engine.integrator import pooled_error_rows
from service.engine.limits import Limits
from service.engine.pooling import GridNeighbourSum

__all__ = [
    "PROGRESS_TOPIC",
    "error_band_task",
    "ProgressReporter",
    "error_body",
    "pack_result",
    "range_task",
    "run_batch",
    "run_task",
    "warm_worker",
]


def error_body(exc: InputError) -> dict:
    """The HTTP error body of an InputError (the same shape as the synchronous endpoints'), with its status."""
    kind = "too_large" if exc.status == 413 else "invalid_request"
    return {"error": kind, "detail": [{"field": exc.field, "message": exc.message}], "status": exc.status}


def pack_result(kind: str, result) -> dict:
    """What a finished job stores: the pickled result and its plan, timings and summary figures."""
    return {
        "data": pickle.dumps(result, protocol=5),
        "plan": getattr(result, "plan", None),
        "timings": getattr(result, "timings_s", None) or None,
        "summary": summary_of(kind, result),
    }


#: the topic a worker's job progress is published on (:class:`ProgressReporter`; the job service subscribes)
PROGRESS_TOPIC = "sensorium-job-progress"


class ProgressReporter:
    """``progress(tiles_done, tiles, samples_done)`` of the integrations a job runs on a worker, published to
    the job service as Dask worker events (at most every ``interval_s``), with the job's fraction over its
    ``integrations`` (a display integrates its frame average and each time slice: one integration each)."""

    def __init__(self, job_id: str, integrations: int = 1, interval_s: float = 0.25) -> None:
        self.job_id, self.integrations, self.interval_s = job_id, max(1, integrations), interval_s
        self.stage = -1  # integrations begun, less one
        self.sent = 0.0

    def __call__(self, done: int, tiles: int, samples: int) -> None:
        if done == 0:
            self.stage += 1
        now = time.monotonic()
        if now - self.sent < self.interval_s and done < tiles:
            return
        self.sent = now
        total = max(self.integrations, self.stage + 1)
        fraction = min(1.0, (self.stage + (done / tiles if tiles else 1.0)) / total)
        msg = {"job": self.job_id, "fraction": fraction, "tiles_done": done, "tiles": tiles, "samples_done": samples}
        msg["integration"] = self.stage + 1
        msg["integrations"] = total
        try:
            get_worker().log_event(PROGRESS_TOPIC, msg)
        except ValueError:  # not on a worker
            pass


def _integrations(kind: str, request: dict) -> int:
    if kind == "display":
        return 1 + len(request.get("time_slices_s") or [])
    return 1


def run_task(kind: str, request: dict, limits: dict, job_id: str | None = None) -> dict:
    """Run one job on this worker (the same function as the synchronous endpoint); see :func:`pack_result`.
    With ``job_id`` its integrations run tile range by tile range (the same bytes) and report their progress
    (:class:`ProgressReporter`)."""
    get_settings()  # configures the 3-D scene layer of this worker process (once)
    t0 = time.perf_counter()
    threads = _threads(limits.get("workers", 1))
    try:
        lim = Limits(**{**limits, "workers": threads})
        if job_id is None:
            result = run_kind(kind, request, lim)
        else:
            tiled = TiledIntegrator(
                local_map(workers=threads),
                tiles_per_range=lambda tiles: max(1, tiles // 64),
                progress=ProgressReporter(job_id, _integrations(kind, request)),
            )
            with integrator_override(tiled):
                result = run_kind(kind, request, lim)
    except InputError as exc:  # returned as data: its (field, message) constructor does not unpickle
        return {"error": error_body(exc)}
    out = pack_result(kind, result)
    out["worker_s"] = time.perf_counter() - t0
    return out


def run_batch(items: list[tuple[str, dict, str]], limits: dict) -> list[dict]:
    """Run several small jobs ``(kind, request, job_id)`` one after the other on this worker, in one Dask
    task (a sweep's small children: the per-task round trip and bookkeeping would cost more than their
    compute), each exactly as :func:`run_task` runs it — the same bytes.  One output per job, in order: what
    :func:`run_task` returns, or ``{"internal": exception type name}`` where a job raised; each job's end is
    published as its progress event (fraction 1) as it happens."""
    out: list[dict] = []
    for kind, request, job_id in items:
        try:
            one = run_task(kind, request, limits)
        except Exception as exc:  # noqa: BLE001  (one child's failure must not lose its siblings' results)
            one = {"internal": type(exc).__name__, "message": str(exc)[:500]}
        out.append(one)
        try:
            get_worker().log_event(PROGRESS_TOPIC, {"job": job_id, "fraction": 1.0})
        except ValueError:  # not on a worker
            pass
    return out


def _threads(default: int) -> int:
    """This Dask worker's threads (its share of the machine's cores: threads beyond it only compete with the
    other workers' — results do not depend on the thread count), or ``default`` outside a worker."""
    try:
        return max(1, int(get_worker().state.nthreads))
    except (ValueError, AttributeError):
        return int(default)


def range_task(work: RangeWork, r: TileRange) -> dict:
    """The integrator's moments of one range of photosites (:meth:`service.app.jobs.tiles.RangeWork.moments`:
    the compiled kernel where it applies), on this worker's one thread, as plain arrays."""
    return pack_moments(*work.moments(r, threads=1), work.replicates)


def warm_worker() -> float:
    """Compile (or load from numba's on-disk cache) the compiled kernels in this worker process before its
    first job; the cluster runs it on one worker at a time, so no two processes write numba's cache at once.
    Returns the seconds it took."""
    return kernels.warm_up()


def error_band_task(grid: GridNeighbourSum, row0: int, row1: int, m: int, replicates: int, *parts: dict) -> dict:
    """The error model of grid rows ``row0`` .. ``row1 − 1`` of a tiled capture, on this worker: the moments of
    the ranges ``parts`` (:func:`range_task`'s, together covering the rows and their halo) are put together and
    :func:`service.engine.integrator.pooled_error_rows` gives the rows' std_error and dof, bit for bit as the
    whole image's error model would.  Returns the rows' mean, std_error and dof, and each range's
    ``(first, compiled)``."""
    cols = grid.columns
    h = grid.radius * grid.pr
    h0, h1 = max(0, row0 - h), min(grid.rows, row1 + h)
    lo, hi = h0 * cols, h1 * cols
    tail = parts[0]["mean"].shape[1:]
    mean, m2 = np.empty((hi - lo, *tail)), np.empty((hi - lo, *tail))
    with_ssw = parts[0]["ssw"] is not None
    ssw = np.empty((hi - lo, *tail)) if with_ssw else None
    covered = 0
    for p in parts:
        a, b = max(lo, p["first"]), min(hi, p["first"] + len(p["mean"]))
        if a >= b:
            continue
        src, dst = slice(a - p["first"], b - p["first"]), slice(a - lo, b - lo)
        mean[dst], m2[dst] = p["mean"][src], p["m2"][src]
        if ssw is not None:
            ssw[dst] = p["ssw"][src]
        covered += b - a
    if covered != hi - lo:
        raise ValueError(f"the ranges cover {covered} of the {hi - lo} photosites of rows {h0}..{h1}")
    se, dof = pooled_error_rows(mean, m2, ssw, replicates, m, grid, row0, row1, h0)
    inner = slice((row0 - h0) * cols, (row1 - h0) * cols)
    return {
        "row0": row0,
        "mean": np.ascontiguousarray(mean[inner]),
        "std_error": se,
        "dof": dof,
        "compiled": [(int(p["first"]), bool(p["compiled"])) for p in parts],
    }
