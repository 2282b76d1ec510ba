"""The Dask distributed cluster jobs run on: an existing scheduler (``SENSORIUM_DASK_SCHEDULER``) or, by
default, an in-process ``LocalCluster`` of worker processes sized to the machine.

:func:`dask_mapper` sends the ranges of a tiled capture to the workers (what they need scattered once per
capture), keeps a bounded number in flight, and cancels what is left when the job's token is set.
"""

from __future__ import annotations

import os
import time
from collections.abc import Iterator

import dask
from distributed import Client, LocalCluster, WorkerPlugin

from service.app.jobs.tasks import range_task, warm_worker
from service.app.jobs.tiles import CancelToken, Mapper, RangeWork, TileRange, unpack_moments
from service.engine.integrator import Moments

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

    return mapper
