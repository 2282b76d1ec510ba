"""The Dask distributed cluster jobs run on: an existing scheduler (``SENSORIUM_DASK_SCHEDULER``) or, by
default, an in-process ``LocalCluster`` of worker processes sized to the machine.

:func:`dask_mapper` sends the ranges of a tiled capture to the workers (what they need scattered once per
capture), keeps a bounded number in flight, and cancels what is left when the job's token is set.
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable, Iterator

import dask
import numpy as np
from distributed import Client, LocalCluster, WorkerPlugin

from service.app.jobs.tasks import error_band_task, range_task, warm_worker
from service.app.jobs.tiles import CancelToken, Mapper, RangeWork, TileRange, unpack_moments
from service.engine.integrator import Moments
from service.engine.pooling import GridNeighbourSum

__all__ = ["Cluster", "dask_mapper", "local_cluster"]


def local_cluster(workers: int) -> LocalCluster:
    """A LocalCluster of ``workers`` processes, one Dask thread each, whose processes keep this process's
    BLAS threading: Dask's nannies set ``OMP_NUM_THREADS=1`` (and the MKL/OpenBLAS equivalents) by default,
    and some results (the cone mosaic's periodogram) differ in their last bits with the BLAS thread count,
    so a job would not give the synchronous endpoint's bytes."""
    environ = dict(dask.config.get("distributed.nanny.pre-spawn-environ", {}))
    for name in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        if name in os.environ:
            environ[name] = os.environ[name]
        else:
            environ.pop(name, None)
    with dask.config.set({"distributed.nanny.pre-spawn-environ": environ}):
        return LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=40
        )


class Niceness(WorkerPlugin):
    """Runs each worker process (every thread of it, and so the threads it starts later) at OS niceness
    ``nice``, so that on the API's own machine the compute yields the CPU to the API's event loop (health
    checks, polls) while it is saturated.  Registered with the scheduler: applied to restarted workers too."""

    name = "sensorium-niceness"

    def __init__(self, nice: int) -> None:
        self.nice = int(nice)

    def setup(self, worker) -> None:
        renice_process(self.nice)


def renice_process(nice: int) -> None:
    """Set this process's threads to niceness ``nice`` (never lower than they are: raising priority needs
    privileges).  Linux applies niceness per thread, hence every task of /proc/self/task."""
    try:
        tids = [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:
        tids = [0]
    for tid in tids:
        try:
            if os.getpriority(os.PRIO_PROCESS, tid) < nice:
                os.setpriority(os.PRIO_PROCESS, tid, nice)
        except OSError:  # a thread that ended meanwhile, or no /proc
            pass


class Cluster:
    """A Dask client on ``address`` or on a LocalCluster of ``workers`` processes (0: one per CPU core), one
    thread each (numpy kernels release the GIL, but the integrand's Python does not), run at OS niceness
    ``nice`` (a LocalCluster only: it shares the API's machine)."""

    def __init__(self, address: str | None = None, workers: int = 0, nice: int = 0) -> None:
        self.local: LocalCluster | None = None
        if address:
            self.client = Client(address, set_as_default=False)
        else:
            n = workers or os.cpu_count() or 1
            self.local = local_cluster(n)
            self.client = Client(self.local, set_as_default=False)
            if nice:
                self.client.register_plugin(Niceness(nice))
        self.address = self.client.scheduler.address

    def warm(self) -> None:
        """Warm every worker's compiled kernels, one worker after the other (see
        :func:`service.app.jobs.tasks.warm_worker`)."""
        for worker in self.client.scheduler_info(n_workers=-1).get("workers", {}):
            self.client.run(warm_worker, workers=[worker])

    def workers(self) -> int:
        """Workers connected now (asks the scheduler)."""
        return len(self.client.scheduler_info(n_workers=-1).get("workers", {}))

    def restart_worker_running(self, future) -> None:
        """Stop the work of ``future`` where it runs, by restarting the worker processing it (its nanny starts
        a fresh one): Python code cannot be interrupted otherwise."""
        processing = self.client.processing()
        for worker, keys in processing.items():
            if future.key in keys:
                try:
                    self.client.restart_workers([worker], timeout=30)
                except Exception:  # noqa: BLE001  (best effort: the job is already cancelled)
                    pass

    def close(self) -> None:
        try:
            self.client.close(timeout=5)
        finally:
            if self.local is not None:
                self.local.close(timeout=5)


def dask_mapper(cluster: Cluster, token: CancelToken, in_flight: int) -> Mapper:
    """A mapper running each range as a Dask task, at most ``in_flight`` at once, checking ``token`` between
    completions (polled every 10 ms); on cancellation the pending tasks are cancelled and running ones end
    within a range."""
    client = cluster.client

    def mapper(work: RangeWork, ranges: list[TileRange]) -> Iterator[tuple[TileRange, Moments, bool]]:
        (fw,) = client.scatter([work], broadcast=True, hash=False)
        todo = list(reversed(ranges))
        running: dict = {}
        try:
            while todo or running:
                while todo and len(running) < in_flight:
                    r = todo.pop()
                    running[client.submit(range_task, fw, r, pure=False)] = r
                token.check()
                done = [f for f in running if f.done()]
                if not done:
                    time.sleep(0.005)
                for f in done:
                    r = running.pop(f)
                    yield (r, *unpack_moments(f.result(), work.replicates))
        finally:
            for f in running:
                f.cancel()
            fw.release()

    def estimate(
        work: RangeWork, ranges: list[TileRange], count: int, grid: GridNeighbourSum, on_range: Callable
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """The whole estimate on the workers: the ranges' moments stay where they were computed, and the
        error model runs there too, in bands of the grid's row blocks (:func:`error_band_task`, each band
        depending on the ranges under its rows and halo), so the API receives the mean, std_error and dof
        alone and does no pooling.  ``on_range(range)`` reports each range done.  Returns (mean,
        std_error, dof, ranges the compiled kernel integrated)."""
        R = work.replicates
        m = work.samples_per_photosite // R
        workers = max(1, in_flight // 2)
        cols, rows = grid.columns, grid.rows
        blocks = -(-rows // grid.block_rows)
        per = max(1, -(-blocks // (ERROR_BANDS_PER_WORKER * workers)))
        h = grid.radius * grid.pr
        finished: list[TileRange] = []
        lock = threading.Lock()

        def done_cb(r: TileRange) -> Callable:
            def cb(_f) -> None:
                with lock:
                    finished.append(r)

            return cb

        (fw,) = client.scatter([work], broadcast=True, hash=False)
        rfuts = []
        for r in ranges:
            f = client.submit(range_task, fw, r, pure=False)
            f.add_done_callback(done_cb(r))
            rfuts.append(f)
        bands = []
        for b0 in range(0, blocks, per):
            r0, r1 = b0 * grid.block_rows, min(rows, (b0 + per) * grid.block_rows)
            h0, h1 = max(0, r0 - h), min(rows, r1 + h)
            deps = [f for f, r in zip(rfuts, ranges, strict=True) if r.first < h1 * cols and r.stop > h0 * cols]
            bands.append(client.submit(error_band_task, grid, r0, r1, m, R, *deps, pure=False))
        del rfuts  # each range's moments are released once the bands that need them are done
        tail = () if work.channels == 1 else (work.channels,)
        mean, se, dof = (np.empty((count, *tail)) for _ in range(3))
        compiled: dict[int, bool] = {}
        reported = 0
        todo = list(bands)
        try:
            while todo:
                token.check()
                with lock:
                    new, reported = finished[reported:], len(finished)
                for r in new:
                    on_range(r)
                ready = [f for f in todo if f.done()]
                if not ready:
                    time.sleep(0.005)
                    continue
                for f in ready:
                    todo.remove(f)
                    b = f.result()
                    sl = slice(b["row0"] * cols, b["row0"] * cols + len(b["mean"]))
                    mean[sl], se[sl], dof[sl] = b["mean"], b["std_error"], b["dof"]
                    compiled.update(b["compiled"])
            with lock:
                for r in finished[reported:]:
                    on_range(r)
        finally:
            for f in todo:
                f.cancel()
            fw.release()
        return mean, se, dof, sum(compiled.values())

    mapper.estimate = estimate  # type: ignore[attr-defined]
    return mapper


#: the error model of a tiled job runs on the workers in about this many bands of rows per worker
ERROR_BANDS_PER_WORKER = 4
