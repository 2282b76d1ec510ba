"""The job service: submission (validated and cost-checked first), the bounded queue, execution on the Dask
cluster, progress, cancellation, sweeps, idempotency and result reuse, retention, and recovery after a crash.

One :class:`JobService` per service process.  Records live in SQLite (:class:`~service.app.jobs.store.JobStore`)
and results in files (:class:`~service.app.jobs.store.ResultStore`); the queue of job ids and the progress of
running jobs are kept in memory as well (the database is the truth: at start-up it is read back, and
``running`` jobs — interrupted by a crash — are queued again, or failed after ``MAX_ATTEMPTS``).

``runners`` threads (one per Dask worker by default) take jobs off the queue.  A CCD capture of an analytic
scene is integrated in ranges of whole integrator tiles on the workers (:mod:`service.app.jobs.tiles`: the
same bytes as in one piece) with its progress and cancellation checked between ranges; every other job runs
as one Dask task on a worker (cancelled by restarting that worker process).
"""

from __future__ import annotations

import copy
import itertools
import logging
import os
import pickle
import sqlite3
import threading
import time
import uuid
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

from service.app.integration import integrator_override
from service.app.jobs.errors import JobNotFound, ResultUnavailable, ServiceBusy
from service.app.jobs.kinds import KINDS, canonical_hash, encode_result, kind_of, preflight, run_kind
from service.app.jobs.store import TERMINAL, JobRecord, JobStore, ResultLost, ResultStore
from service.app.jobs.tasks import PROGRESS_TOPIC, error_body, pack_result, run_batch, run_task
from service.app.jobs.tiles import Cancelled, CancelToken, TiledIntegrator
from service.app.settings import Settings
from service.engine.errors import InputError, LimitError
from service.engine.integrator import tile_photosites
from service.engine.limits import Limits

__all__ = ["MAX_ATTEMPTS", "JobService"]

log = logging.getLogger("sensorium.jobs")

#: a job interrupted (by a crash or a stop) this many times is failed instead of queued again
MAX_ATTEMPTS = 3
_SHUTDOWN = "service stopping"
_DELETED = "cancelled by DELETE /v1/jobs/{id}"

#: a sweep child of at most this many samples is small: small children of one sweep run in batches, one Dask
#: task each (about 1 M samples: 10–30 ms of compute, against some 20 ms of a task's round trip and records)
SMALL_JOB_SAMPLES = 1 << 20
#: the most samples in one batch of small children (about 0.1–0.2 s on one core: a DELETE or a stop waits
#: at most that long for the batch's worker, which is then restarted)
BATCH_SAMPLES = 1 << 22
#: a sweep's small children are split into about this many batches per Dask worker (one: 64 children of 64² ×
#: 16 spp on 2 workers took 0.33–0.36 s against 0.37–0.42 s with two, fewer round trips; more batches come from
#: BATCH_SAMPLES where a sweep is large)
BATCHES_PER_WORKER = 1


@dataclass
class _Live:
    token: CancelToken
    started: float
    progress: dict = field(default_factory=dict)
    saved: float = 0.0


class JobService:
    """Jobs on a Dask cluster with their records in SQLite.  See the module docstring and docs/jobs.md."""

    def __init__(self, settings: Settings, limits: Limits | None = None) -> None:
        self.settings = settings
        limits = limits if limits is not None else settings.limits()
        # exactly the engine's Limits, not a subclass (the app passes its Settings): run_task rebuilds them on
        # a worker from model_dump(), which must carry no other field
        self.limits = Limits(**{name: getattr(limits, name) for name in Limits.model_fields})
        data_dir = settings.data_dir
        os.makedirs(data_dir, mode=0o700, exist_ok=True)
        self.store = JobStore(settings.jobs_db or os.path.join(data_dir, "jobs.sqlite3"))
        self.results = ResultStore(os.path.join(data_dir, "results"))
        self._lock = threading.RLock()
        self._retention_lock = threading.Lock()  # one retention pass at a time (runners call it as they finish)
        self._parent_lock = threading.Lock()  # one sweep refresh at a time (see _refresh_parent)
        self._wake = threading.Condition(self._lock)
        self._queue: deque[str] = deque()
        # queued small sweep children: id → (parent id, samples, most children per batch); see _take_batch
        self._small: dict[str, tuple[str, int, int]] = {}
        self._writer: ThreadPoolExecutor | None = None  # a batch's result files, written concurrently
        self._live: dict[str, _Live] = {}
        self._closing = False
        self._cluster: Any = None
        self._cluster_error: str | None = None
        self._starting = False
        self._ready = threading.Event()
        self._threads: list[threading.Thread] = []
        self.workers = 0
        self.recovered = self._recover()
        self.apply_retention()
        if self._queue:
            self.start()

    # ------------------------------------------------------------------ start-up and recovery
    def _recover(self) -> dict:
        """Clean up after a crash: remove temporary and orphaned result files, queue interrupted jobs again
        (or fail them after MAX_ATTEMPTS), mark results whose file is gone as lost."""
        removed = self.results.remove_temporaries()
        requeued = failed = 0
        for rec in self.store.with_states(("running",)):
            if rec.attempts >= MAX_ATTEMPTS:
                self.store.update(
                    rec.id,
                    state="failed",
                    finished_s=time.time(),
                    error={
                        "error": "interrupted",
                        "detail": [{"field": "job", "message": f"interrupted {rec.attempts} times (restarts)"}],
                        "status": 500,
                    },
                )
                failed += 1
            else:
                self.store.update(rec.id, state="queued", progress={})
                requeued += 1
        referenced: set[str] = set()
        for rec in self.store.stored_results():
            if rec.result_file:
                referenced.add(rec.result_file)
        on_disk = self.results.names()
        for name in on_disk - referenced:  # written but never recorded (a crash between rename and commit)
            self.results.remove(name)
        for rec in self.store.stored_results():
            if rec.result_file not in on_disk:
                self.store.update(rec.id, result_status="lost")
        for rec in self.store.with_states(("queued",)):
            if rec.sweep is None or rec.parent_id is not None:
                self._queue.append(rec.id)
        for parent in {r.parent_id for r in self.store.with_states(("queued", "running")) if r.parent_id}:
            self._refresh_parent(parent)
        return {"temporaries_removed": removed, "requeued": requeued, "failed": failed}

    def start(self) -> None:
        """Connect to (or start) the Dask cluster in the background and start the runner threads."""
        with self._lock:
            if self._starting or self._closing:
                return
            self._starting = True
        threading.Thread(target=self._start, name="sensorium-jobs-start", daemon=True).start()

    def _start(self) -> None:
        from service.app.jobs.cluster import Cluster  # noqa: PLC0415  (Dask loads on the first job)

        try:
            self._cluster = Cluster(
                self.settings.dask_scheduler, self.settings.dask_workers, self.settings.dask_worker_nice
            )
            self.workers = self._cluster.workers()
            self._cluster.client.subscribe_topic(PROGRESS_TOPIC, self._on_progress)
            self._cluster.warm()
        except Exception as exc:  # noqa: BLE001  (reported by health and in failed jobs)
            log.exception("cannot start the Dask cluster")
            self._cluster_error = f"cannot reach the Dask cluster: {exc}"
            self._ready.set()
            with self._wake:
                self._wake.notify_all()
            return
        # 0: two per worker, so each worker has the next job waiting while the API records the last one
        n = self.settings.max_running_jobs or 2 * max(1, self.workers)
        for i in range(n):
            t = threading.Thread(target=self._runner, name=f"sensorium-job-{i}", daemon=True)
            t.start()
            self._threads.append(t)
        threading.Thread(target=self._monitor, name="sensorium-jobs-monitor", daemon=True).start()
        self._ready.set()

    def _monitor(self) -> None:
        while not self._closing:
            try:
                self.workers = self._cluster.workers()
            except Exception:  # noqa: BLE001  (the cluster may be restarting workers)
                pass
            time.sleep(2.0)

    # ------------------------------------------------------------------ submission
    def submit(self, body: Any, idempotency_key: str | None = None) -> tuple[dict, bool]:
        """Validate, cost-check and queue a job (or a sweep).  Returns ``(job view, created)``; ``created`` is
        False when ``idempotency_key`` names an earlier submission of the same request."""
        if self._closing:
            raise ServiceBusy("service", "the service is stopping; retry on another instance or later", 10)
        if not isinstance(body, dict):
            raise InputError("body", "a job is an object with kind and request")
        unknown = set(body) - {"kind", "request", "sweep", "reuse"}
        if unknown:
            raise InputError(sorted(unknown)[0], "unknown field of a job submission (kind, request, sweep, reuse)")
        kind = body.get("kind")
        if not isinstance(kind, str):
            raise InputError("kind", f"kind is required: one of {', '.join(KINDS)}")
        kind_of(kind)
        request = body.get("request")
        if not isinstance(request, dict):
            raise InputError("request", "request is required: the body the synchronous endpoint takes")
        reuse = body.get("reuse", True)
        if not isinstance(reuse, bool):
            raise InputError("reuse", "reuse is true or false")
        sweep = body.get("sweep")
        if sweep is not None:
            return self._submit_sweep(kind, request, sweep, idempotency_key, reuse)
        canonical, _cost = preflight(kind, request, self.limits)
        h = canonical_hash(kind, canonical)
        with self._lock:
            if idempotency_key is not None:
                old = self._replay(idempotency_key, h)
                if old is not None:
                    return old, False
            rec = self._new_record(kind, canonical, h, idempotency_key)
            if not (reuse and self._reuse(rec)):
                self._check_queue(1)
            try:
                self.store.insert(rec)
            except sqlite3.IntegrityError:
                old = self._replay(idempotency_key or "", h)
                if old is not None:
                    return old, False
                raise
            if rec.state == "queued":
                self._enqueue([rec.id])
        return self.view(rec.id), True

    def submit_now(self, kind: str, canonical: dict) -> dict:
        """Queue an already validated request (a synchronous request above ``sync_max_samples``)."""
        return self.submit({"kind": kind, "request": canonical})[0]

    def _replay(self, key: str, h: str) -> dict | None:
        old = self.store.by_idempotency_key(key)
        if old is None:
            return None
        if old.request_hash != h:
            raise InputError("Idempotency-Key", "this key was used for a different request")
        return self.view(old.id)

    def _new_record(self, kind: str, canonical: dict, h: str, key: str | None, parent: str | None = None) -> JobRecord:
        return JobRecord(
            seq=0,
            id=uuid.uuid4().hex,
            kind=kind,
            state="queued",
            request=canonical,
            request_hash=h,
            idempotency_key=key,
            parent_id=parent,
            created_s=time.time(),
            progress={"fraction": 0.0},
        )

    def _reuse(self, rec: JobRecord) -> bool:
        """Point ``rec`` at the stored result of an identical finished request (same canonical request and
        seed), if there is one; the record says which job it reused."""
        old = self.store.finished_with_hash(rec.request_hash)
        if old is None:
            return False
        now = time.time()
        rec.state = "succeeded"
        rec.started_s = rec.finished_s = now
        rec.result_file, rec.result_sha256, rec.result_bytes = old.result_file, old.result_sha256, old.result_bytes
        rec.result_status = "stored"
        rec.plan, rec.timings, rec.summary = old.plan, old.timings, old.summary
        rec.reused_from = old.id
        rec.progress = {"fraction": 1.0, "elapsed_s": 0.0, "eta_s": 0.0}
        return True

    def _check_queue(self, n: int) -> None:
        limit = self.settings.max_queued_jobs
        if len(self._queue) + n > limit:
            raise ServiceBusy(
                "queue",
                f"the job queue is full ({len(self._queue)} queued, limit {limit}"
                + (f", this submission adds {n}" if n > 1 else "")
                + ")",
                retry_after_s=max(1, min(60, len(self._queue) // max(1, self.workers or 1))),
            )

    def _enqueue(self, ids: list[str]) -> None:
        with self._wake:
            self._queue.extend(ids)
            self._wake.notify(len(ids))
        self.start()

    # ------------------------------------------------------------------ sweeps
    def _submit_sweep(self, kind: str, request: dict, sweep: Any, key: str | None, reuse: bool) -> tuple[dict, bool]:
        if not isinstance(sweep, dict) or not sweep:
            raise InputError(
                "sweep", 'sweep maps dotted request fields to lists of values, e.g. {"sensor.pitch_m": [...]}'
            )
        for path, values in sweep.items():
            if not isinstance(values, list) or not values:
                raise InputError(f"sweep.{path}", "a non-empty list of values")
        n = 1
        for values in sweep.values():
            n *= len(values)
        if n > self.settings.max_sweep_children:
            raise LimitError(
                "sweep", f"{n} combinations exceed the limit of {self.settings.max_sweep_children} child jobs"
            )
        children: list[tuple[dict, dict, str, int]] = []
        total = 0
        paths = list(sweep)
        for combo in itertools.product(*(sweep[p] for p in paths)):
            params = dict(zip(paths, combo))
            child = copy.deepcopy(request)
            for path, value in params.items():
                _set_path(child, path, value)
            try:
                canonical, cost = preflight(kind, child, self.limits)
            except InputError as exc:
                exc.message = f"{exc.message} (sweep child {params})"
                exc.args = (f"{exc.field}: {exc.message}",)
                raise
            total += cost
            children.append((params, canonical, canonical_hash(kind, canonical), cost))
        if total > self.settings.max_sweep_samples:
            raise LimitError(
                "sweep", f"the sweep's {total} samples exceed the limit of {self.settings.max_sweep_samples}"
            )
        parent_hash = canonical_hash(kind, {"sweep": sweep, "children": [c[2] for c in children]})
        with self._lock:
            if key is not None:
                old = self._replay(key, parent_hash)
                if old is not None:
                    return old, False
            parent = self._new_record(kind, request, parent_hash, key)
            parent.sweep = {"parameters": sweep, "children": len(children)}
            recs = [parent]
            small: dict[str, tuple[str, int, int]] = {}
            for params, canonical, h, cost in children:
                rec = self._new_record(kind, canonical, h, None, parent=parent.id)
                rec.sweep = {"parameters": params}
                if reuse:
                    self._reuse(rec)
                recs.append(rec)
                if rec.state == "queued" and self._batchable(rec, cost):
                    small[rec.id] = (parent.id, cost, 0)
            queued = [r.id for r in recs[1:] if r.state == "queued"]
            self._check_queue(len(queued))
            self.store.insert_many(recs)
            # BATCHES_PER_WORKER batches per worker: every worker busy
            workers = self.workers or self.settings.dask_workers or os.cpu_count() or 1
            cap = max(1, -(-len(small) // (BATCHES_PER_WORKER * workers)))
            self._small.update({j: (p, c, cap) for j, (p, c, _) in small.items()})
            self._refresh_parent(parent.id)
            if queued:
                self._enqueue(queued)
        return self.view(parent.id), True

    def _batchable(self, rec: JobRecord, cost: int) -> bool:
        """A small sweep child that may share a Dask task with its siblings: a capture or display of at most
        :data:`SMALL_JOB_SAMPLES` samples, not a 3-D scene (whose cost is not in samples) and not tiled."""
        return (
            rec.kind in ("capture", "display")
            and 0 < cost <= SMALL_JOB_SAMPLES
            and (rec.request.get("scene") or {}).get("kind") != "mitsuba"
            and not self._tileable(rec)
        )

    def _take_batch(self, head: str) -> list[str]:
        """``head`` and, if it is a small sweep child, the queued small siblings that run with it (called with
        the lock held): up to :data:`BATCH_SAMPLES` samples and :data:`BATCHES_PER_WORKER` batches of the
        sweep's small children per worker (fixed when the sweep is submitted)."""
        info = self._small.pop(head, None)
        if info is None:
            return [head]
        parent, total, cap = info
        siblings = [j for j in self._queue if self._small.get(j, ("",))[0] == parent]
        batch = [head]
        for j in siblings:
            if len(batch) >= cap or total + self._small[j][1] > BATCH_SAMPLES:
                break
            batch.append(j)
            total += self._small.pop(j)[1]
        if len(batch) > 1:
            taken = set(batch[1:])
            rest = [j for j in self._queue if j not in taken]
            self._queue.clear()
            self._queue.extend(rest)
        return batch

    def _refresh_parent(self, parent_id: str) -> None:
        """Derive a sweep's state, progress and summary table from its children and store them.  Serialised:
        two runners finishing children at once must not interleave their read and write (a stale read written
        last would leave a finished sweep ``running``)."""
        with self._parent_lock:
            self._refresh_parent_locked(parent_id)

    def _refresh_parent_locked(self, parent_id: str) -> None:
        tally, first_start, last_finish, running = self.store.children_tally(parent_id)
        n = sum(tally.values())
        if not n:
            return
        counts = {s: tally.get(s, 0) for s in ("queued", "running", "succeeded", "failed", "cancelled")}
        terminal = sum(counts[s] for s in TERMINAL)
        if terminal == n:
            state = "succeeded" if counts["succeeded"] == n else ("failed" if counts["failed"] else "cancelled")
        elif counts["queued"] < n:
            state = "running"
        else:
            state = "queued"
        # terminal children count 1, queued 0, running ones their progress
        done = terminal + sum(self._progress(k).get("fraction", 0.0) for k in running)
        changes: dict[str, Any] = {
            "state": state,
            "progress": {"fraction": done / n, "children": counts},
            "started_s": first_start,
        }
        if state in TERMINAL:
            changes["finished_s"] = last_finish or 0.0
        self.store.update(parent_id, **changes)

    # ------------------------------------------------------------------ running
    def _runner(self) -> None:
        while True:
            with self._wake:
                while not self._queue and not self._closing:
                    self._wake.wait(1.0)
                if self._closing:
                    return
                batch = self._take_batch(self._queue.popleft())
                now = time.time()
                found = [r for r in self.store.get_many(batch) if r is not None]
                start = {"state": "running", "started_s": now}
                started = self.store.transition_many(
                    [(r.id, ("queued",), {**start, "attempts": r.attempts + 1}) for r in found]
                )
                recs = [r for r, ok in zip(found, started, strict=True) if ok]
                if not recs:
                    continue
                deadline = time.monotonic() + self.settings.job_deadline_s
                lives = {}
                for r in recs:
                    token = CancelToken(deadline_s=deadline)
                    token.deadline_reason = f"the job ran past job_deadline_s = {self.settings.job_deadline_s:g} s"
                    lives[r.id] = self._live[r.id] = _Live(
                        token=token, started=time.monotonic(), progress={"fraction": 0.0}
                    )
            try:
                if len(recs) == 1:
                    self._execute(recs[0], lives[recs[0].id])
                else:
                    self._execute_batch(recs, lives)
            except Exception:  # noqa: BLE001  (a runner must not die; the job is failed in _execute)
                log.exception("jobs %s: unexpected error", ", ".join(r.id for r in recs))
            finally:
                with self._lock:
                    for r in recs:
                        self._live.pop(r.id, None)
                for parent in dict.fromkeys(r.parent_id for r in recs if r.parent_id):
                    self._refresh_parent(parent)
                self.apply_retention()

    def _execute(self, rec: JobRecord, live: _Live) -> None:
        t0 = time.monotonic()
        try:
            if self._cluster is None:
                raise Cancelled(self._cluster_error or "no Dask cluster")
            if self._tileable(rec):
                out = self._run_tiled(rec, live)
            else:
                out = self._run_task(rec, live)
        except Cancelled as c:
            if c.reason == _SHUTDOWN:
                # re-queued at the next start (seeded requests give the same bytes)
                self.store.transition(rec.id, ("running",), state="queued", progress={})
                return
            self._cancelled(rec, c.reason)
            return
        except InputError as exc:
            self._fail(rec, error_body(exc))
            return
        except Exception as exc:  # noqa: BLE001
            if self._closing:  # the workers went first (a signal to the whole process group): run it again later
                self.store.transition(rec.id, ("running",), state="queued", progress={})
                return
            ident = uuid.uuid4().hex[:12]
            log.exception("job %s failed: internal error %s", rec.id, ident)
            self._fail(rec, _internal_error(ident, type(exc).__name__))
            return
        if "error" in out:
            self._fail(rec, out["error"])
            return
        sha, nbytes = self.results.write(rec.id, out["data"])
        elapsed = time.monotonic() - t0
        progress = {**live.progress, "fraction": 1.0, "elapsed_s": elapsed, "eta_s": 0.0}
        ok = self.store.transition(
            rec.id,
            ("running",),
            state="succeeded",
            finished_s=time.time(),
            progress=progress,
            plan=out.get("plan"),
            timings={**(out.get("timings") or {}), "job_s": elapsed},
            summary=out.get("summary"),
            result_file=rec.id,
            result_sha256=sha,
            result_bytes=nbytes,
            result_status="stored",
        )
        if not ok:  # cancelled or deleted meanwhile
            self._remove_file_if_unused(rec.id)

    def _execute_batch(self, recs: list[JobRecord], lives: dict[str, _Live]) -> None:
        """Run a batch of small sweep children as one Dask task (:func:`~service.app.jobs.tasks.run_batch`):
        each keeps its own record, result, cancellation and deadline.  A child cancelled (or past its deadline)
        while the batch runs is recorded so at once and its result discarded; once none is left the task is
        cancelled and its worker restarted.  A stop queues them all again."""
        t0 = time.monotonic()
        pending = {r.id: r for r in recs}
        if self._cluster is None:
            for r in recs:
                self._cancelled(r, self._cluster_error or "no Dask cluster")
            return
        items = [(r.kind, r.request, r.id) for r in recs]
        fut = self._cluster.client.submit(run_batch, items, self.limits.model_dump(), pure=False)
        done = threading.Event()
        fut.add_done_callback(lambda _f: done.set())
        try:
            while not fut.done():
                for job_id in list(pending):
                    live = lives[job_id]
                    try:
                        live.token.check()
                    except Cancelled as c:
                        if c.reason == _SHUTDOWN:
                            raise
                        self._cancelled(pending.pop(job_id), c.reason)
                        continue
                    elapsed = time.monotonic() - live.started
                    f = live.progress.get("fraction", 0.0)
                    live.progress = {**live.progress, "elapsed_s": elapsed, "eta_s": 0.0 if f >= 1 else None}
                if not pending:
                    raise Cancelled(_DELETED)
                done.wait(0.02)
            outs = fut.result()
        except Cancelled as c:
            fut.cancel()
            if c.reason == _SHUTDOWN:  # re-queued at the next start (seeded requests give the same bytes)
                self.store.transition_many([(j, ("running",), {"state": "queued", "progress": {}}) for j in pending])
            else:
                threading.Thread(target=self._cluster.restart_worker_running, args=(fut,), daemon=True).start()
            return
        except Exception as exc:  # noqa: BLE001
            if self._closing:
                self.store.transition_many([(j, ("running",), {"state": "queued", "progress": {}}) for j in pending])
                return
            ident = uuid.uuid4().hex[:12]
            log.exception("batch of %d jobs failed: internal error %s", len(pending), ident)
            for r in pending.values():
                self._fail(r, _internal_error(ident, type(exc).__name__))
            return
        succeeded: list[tuple[JobRecord, dict]] = []
        for r, out in zip(recs, outs, strict=True):
            if r.id not in pending:
                continue
            if "internal" in out:
                ident = uuid.uuid4().hex[:12]
                log.error("job %s failed: internal error %s: %s: %s", r.id, ident, out["internal"], out["message"])
                self._fail(r, _internal_error(ident, out["internal"]))
            elif "error" in out:
                self._fail(r, out["error"])
            else:
                succeeded.append((r, out))
        if self._writer is None:
            self._writer = ThreadPoolExecutor(max_workers=4, thread_name_prefix="sensorium-result-write")
        # fsync waits on the disk, not the CPU: the files of a batch are written concurrently
        written = list(self._writer.map(lambda ro: self.results.write(ro[0].id, ro[1]["data"]), succeeded))
        elapsed = time.monotonic() - t0
        now = time.time()
        changes = []
        for (r, out), (sha, nbytes) in zip(succeeded, written, strict=True):
            progress = {**lives[r.id].progress, "fraction": 1.0, "elapsed_s": elapsed, "eta_s": 0.0}
            progress["batch_jobs"] = len(recs)
            changes.append(
                (
                    r.id,
                    ("running",),
                    {
                        "state": "succeeded",
                        "finished_s": now,
                        "progress": progress,
                        "plan": out.get("plan"),
                        "timings": {**(out.get("timings") or {}), "job_s": elapsed},
                        "summary": out.get("summary"),
                        "result_file": r.id,
                        "result_sha256": sha,
                        "result_bytes": nbytes,
                        "result_status": "stored",
                    },
                )
            )
        for (r, _), ok in zip(succeeded, self.store.transition_many(changes), strict=True):
            if not ok:  # cancelled or deleted meanwhile
                self._remove_file_if_unused(r.id)

    def _cancelled(self, rec: JobRecord, reason: str) -> None:
        """Record ``rec`` (running) as cancelled (by a DELETE) or failed (a deadline, no cluster)."""
        state = "cancelled" if reason == _DELETED else "failed"
        err = {"error": state, "detail": [{"field": "job", "message": reason}], "status": 409}
        self.store.transition(rec.id, ("running",), state=state, finished_s=time.time(), error=err)

    def _fail(self, rec: JobRecord, err: dict) -> None:
        self.store.transition(rec.id, ("running",), state="failed", finished_s=time.time(), error=err)

    def _tileable(self, rec: JobRecord) -> bool:
        """Split into tile tasks: a CCD capture of an analytic scene, not adaptive, of more than 8 tiles' worth
        of samples (a smaller one runs whole on one worker, with the compiled kernel where it applies)."""
        req = rec.request
        sensor, sampling = req.get("sensor", {}), req.get("sampling", {})
        samples = (
            int(sensor.get("rows") or 0) * int(sensor.get("columns") or 0) * int(sampling.get("samples_per_pixel") or 0)
        )
        return (
            rec.kind == "capture"
            and sensor.get("kind") == "ccd"
            and req.get("scene", {}).get("kind") != "mitsuba"
            and not sampling.get("target_rel_error")
            and sampling.get("method") != "exact"
            and samples > 8 * self.limits.tile_samples
        )

    def _run_tiled(self, rec: JobRecord, live: _Live) -> dict:
        from service.app.jobs.cluster import dask_mapper  # noqa: PLC0415  (Dask loads on the first job)

        workers = max(1, self.workers)
        tile = tile_photosites(int(rec.request["sampling"]["samples_per_pixel"]), self.limits.tile_samples)

        def progress(done: int, tiles: int, samples: int) -> None:
            live.token.check()
            elapsed = time.monotonic() - live.started
            f = done / tiles if tiles else 1.0
            live.progress = {
                "fraction": f,
                "tiles_done": done,
                "tiles": tiles,
                "samples_done": samples,
                "elapsed_s": elapsed,
                "eta_s": (elapsed * (1 - f) / f) if f > 0 else None,
            }
            if time.monotonic() - live.saved > 1.0:
                live.saved = time.monotonic()
                self.store.update(rec.id, progress=live.progress)

        integrator = TiledIntegrator(
            dask_mapper(self._cluster, live.token, in_flight=2 * workers),
            tiles_per_range=lambda tiles: _tiles_per_range(tiles, workers, tile),
            progress=progress,
            exclusive=True,
        )
        with integrator_override(integrator):
            result = run_kind(rec.kind, rec.request, self.limits)
        live.token.check()
        return pack_result(rec.kind, result)

    def _run_task(self, rec: JobRecord, live: _Live) -> dict:
        client = self._cluster.client
        fut = client.submit(run_task, rec.kind, rec.request, self.limits.model_dump(), rec.id, pure=False)
        done = threading.Event()
        fut.add_done_callback(lambda _f: done.set())
        try:
            # polled, not fut.result(timeout=…): distributed's sync() can lose a result whose wait times out
            # just as it arrives (an UnboundLocalError under load); the wait between polls ends as soon as the
            # future is done (a small sweep child takes ~10 ms: a fixed sleep would add up to 20 ms to each)
            while not fut.done():
                elapsed = time.monotonic() - live.started
                f = live.progress.get("fraction", 0.0)  # from the worker's progress events (_on_progress)
                eta = elapsed * (1 - f) / f if f > 0 else None
                live.progress = {**live.progress, "fraction": f, "elapsed_s": elapsed, "eta_s": eta}
                live.token.check()
                done.wait(0.02)
            return fut.result()
        except Cancelled as c:
            fut.cancel()
            if c.reason != _SHUTDOWN:  # stopping: the cluster closes anyway
                threading.Thread(target=self._cluster.restart_worker_running, args=(fut,), daemon=True).start()
            raise

    def _on_progress(self, event) -> None:
        """A worker's progress event (:class:`~service.app.jobs.tasks.ProgressReporter`): merged into the
        running job's progress (runs on the Dask client's event loop: no I/O here)."""
        _, msg = event
        live = self._live.get(msg.get("job")) if isinstance(msg, dict) else None
        if live is None:
            return
        update = {k: msg[k] for k in ("tiles_done", "tiles", "samples_done", "integration", "integrations") if k in msg}
        fraction = max(live.progress.get("fraction", 0.0), float(msg["fraction"]))  # never backwards
        live.progress = {**live.progress, **update, "fraction": fraction}

    # ------------------------------------------------------------------ reading
    def _progress(self, rec: JobRecord) -> dict:
        live = self._live.get(rec.id)
        return dict(live.progress) if live is not None else dict(rec.progress or {})

    def record(self, job_id: str) -> JobRecord:
        rec = self.store.get(job_id)
        if rec is None:
            raise JobNotFound("id", f"no job {job_id!r} (never submitted, deleted, or removed by retention)")
        return rec

    def view(self, job_id: str, rec: JobRecord | None = None, children: bool = True) -> dict:
        """The job as the API shows it (docs/jobs.md)."""
        rec = rec or self.record(job_id)
        out: dict[str, Any] = {
            "id": rec.id,
            "kind": rec.kind,
            "state": rec.state,
            "created_s": rec.created_s,
            "started_s": rec.started_s,
            "finished_s": rec.finished_s,
            "progress": self._progress(rec),
            "plan": rec.plan,
            "timings_s": rec.timings,
            "summary": rec.summary,
            "error": rec.error,
            "attempts": rec.attempts,
            "reused_from": rec.reused_from,
            "idempotency_key": rec.idempotency_key,
            "parent_id": rec.parent_id,
            "links": {"self": f"/v1/jobs/{rec.id}", "events": f"/v1/jobs/{rec.id}/events"},
        }
        if rec.state == "running" and rec.id in self._live:
            out["progress"].setdefault("elapsed_s", time.monotonic() - self._live[rec.id].started)
        if rec.sweep is not None and rec.parent_id is None:
            out["sweep"] = rec.sweep
            if children:
                out["children"] = [
                    {
                        "id": k.id,
                        "parameters": (k.sweep or {}).get("parameters"),
                        "state": k.state,
                        "fraction": 1.0 if k.state in TERMINAL else self._progress(k).get("fraction", 0.0),
                        "summary": k.summary,
                        "reused_from": k.reused_from,
                        "error": k.error,
                    }
                    for k in self.store.children(rec.id, light=True)
                ]
        else:
            if rec.sweep is not None:
                out["parameters"] = rec.sweep.get("parameters")
            out["request"] = rec.request
            out["result"] = {
                "status": rec.result_status,
                "bytes": rec.result_bytes,
                "sha256": rec.result_sha256,
                "formats": list(KINDS[rec.kind].formats),
                "url": f"/v1/jobs/{rec.id}/result" if rec.result_status == "stored" else None,
            }
        return out

    def list(self, state: str | None = None, limit: int = 50, cursor: str | None = None) -> dict:
        """A page of jobs in submission order; ``next_cursor`` continues it (None at the end)."""
        if state is not None and state not in ("queued", "running", "succeeded", "failed", "cancelled"):
            raise InputError("state", "one of queued, running, succeeded, failed, cancelled")
        if not 1 <= limit <= 1000:
            raise InputError("limit", "between 1 and 1000")
        after = 0
        if cursor:
            try:
                after = int(cursor)
            except ValueError:
                raise InputError("cursor", "not a cursor this service returned") from None
        recs = self.store.list(state, limit + 1, after)
        page = recs[:limit]
        return {
            "jobs": [self.view(r.id, r, children=False) for r in page],
            "next_cursor": str(page[-1].seq) if len(recs) > limit else None,
        }

    def result(self, job_id: str, fmt: str) -> tuple[bytes, str]:
        """The encoded result (bytes, kind); the stored bytes are checked against their hash first."""
        rec = self.record(job_id)
        if rec.sweep is not None and rec.parent_id is None:
            raise ResultUnavailable("id", "a sweep has no result of its own: fetch its children's (children[].id)")
        k = kind_of(rec.kind)
        if fmt not in k.formats:
            raise InputError("format", f"a {rec.kind} result is written as {', '.join(k.formats)}, not {fmt!r}")
        if rec.state != "succeeded":
            raise ResultUnavailable("id", f"the job is {rec.state}; a result exists once it has succeeded")
        if rec.result_status != "stored" or not rec.result_file or not rec.result_sha256:
            raise ResultUnavailable("id", f"the job's result was {rec.result_status or 'not stored'}", status=410)
        try:
            data = self.results.read(rec.result_file, rec.result_sha256)
        except ResultLost as exc:
            self._mark_file(rec.result_file, "lost")
            raise ResultUnavailable("id", f"the job's result is lost: {exc}", status=410) from None
        # results are this service's own pickles, read only after their hash matched the record
        return encode_result(rec.kind, pickle.loads(data), fmt), rec.kind

    # ------------------------------------------------------------------ cancelling and deleting
    def cancel_or_delete(self, job_id: str) -> dict | None:
        """Cancel a queued or running job (returns its view) or delete a finished one (returns None)."""
        rec = self.record(job_id)
        if rec.state in TERMINAL:
            self._delete(rec)
            return None
        targets = [rec] + (self.store.children(rec.id) if rec.sweep is not None and rec.parent_id is None else [])
        for t in targets:
            if t.state == "queued":
                err = {"error": "cancelled", "detail": [{"field": "job", "message": _DELETED}], "status": 409}
                if self.store.transition(t.id, ("queued",), state="cancelled", finished_s=time.time(), error=err):
                    with self._lock:
                        self._small.pop(t.id, None)
                        if t.id in self._queue:
                            self._queue.remove(t.id)
            live = self._live.get(t.id)
            if live is not None:
                live.token.cancel(_DELETED)
        if rec.parent_id:
            self._refresh_parent(rec.parent_id)
        if rec.sweep is not None and rec.parent_id is None:
            self._refresh_parent(rec.id)
        return self.view(job_id)

    def _delete(self, rec: JobRecord) -> None:
        files = [rec.result_file] + [k.result_file for k in self.store.children(rec.id, light=True)]
        self.store.delete(rec.id)
        for f in files:
            if f:
                self._remove_file_if_unused(f)
        if rec.parent_id:
            self._refresh_parent(rec.parent_id)

    def _remove_file_if_unused(self, name: str) -> None:
        if not any(r.result_file == name for r in self.store.stored_results()):
            self.results.remove(name)

    def _mark_file(self, name: str, status: str) -> None:
        for r in self.store.stored_results():
            if r.result_file == name:
                self.store.update(r.id, result_status=status)

    # ------------------------------------------------------------------ retention
    def apply_retention(self) -> dict:
        """Delete finished jobs older than ``retention_age_s``; then, while the stored results exceed
        ``retention_max_bytes``, evict the oldest result (its record stays, saying ``evicted``). Passes are
        serialised: two runners finishing together must not both count the same result."""
        with self._retention_lock:
            return self._apply_retention()

    def _apply_retention(self) -> dict:
        deleted = evicted = 0
        for rec in self.store.finished_before(time.time() - self.settings.retention_age_s):
            self._delete(rec)
            deleted += 1
        if self.store.stored_bytes() <= self.settings.retention_max_bytes:
            return {"deleted": deleted, "evicted": evicted}  # the usual case: one aggregate query, no rows read
        stored = self.store.stored_results()
        sizes: dict[str, int] = {}
        for r in stored:
            if r.result_file:
                sizes[r.result_file] = r.result_bytes or 0
        total = sum(sizes.values())
        for r in stored:
            if total <= self.settings.retention_max_bytes:
                break
            if r.result_file in sizes:
                total -= sizes.pop(r.result_file)
                self._mark_file(r.result_file, "evicted")
                self.results.remove(r.result_file)
                evicted += 1
        return {"deleted": deleted, "evicted": evicted}

    # ------------------------------------------------------------------ health and stopping
    def health(self) -> dict:
        """The cluster as health reports it (no call to the scheduler: figures kept by a monitor thread)."""
        if self._cluster_error:
            status = "unavailable"
        elif self._cluster is not None:
            status = "ready"
        else:
            status = "starting" if self._starting else "idle (starts with the first job)"
        return {
            "cluster": status,
            "scheduler": None if self._cluster is None else self._cluster.address,
            "workers": self.workers,
            "queued": len(self._queue),
            "running": len(self._live),
        }

    def close(self, timeout_s: float | None = None) -> None:
        """Stop: refuse new jobs, stop running ones at their next tile boundary (queued again for the next
        start), and close the cluster; returns within about ``timeout_s``."""
        timeout_s = self.settings.shutdown_timeout_s if timeout_s is None else timeout_s
        with self._wake:
            self._closing = True
            for live in self._live.values():
                live.token.cancel(_SHUTDOWN)
            self._wake.notify_all()
        end = time.monotonic() + timeout_s
        for t in self._threads:
            t.join(max(0.0, end - time.monotonic()))
        for job_id in list(self._live):
            self.store.transition(job_id, ("running",), state="queued", progress={})
        if self._writer is not None:
            self._writer.shutdown(wait=False)
        if self._cluster is not None:
            try:
                self._cluster.close()
            except Exception:  # noqa: BLE001  (stopping anyway)
                log.exception("closing the Dask cluster")


#: the most photosites in one range of a tiled job (its moments, 32 bytes a photosite, travel back at once)
RANGE_PHOTOSITES = 1 << 20


def _tiles_per_range(tiles: int, workers: int, tile: int) -> int:
    """Tiles per range of a tiled job: about 8 ranges per worker (few tasks: little per-task overhead, yet
    balanced and cancellable within a range), each of at most :data:`RANGE_PHOTOSITES` photosites."""
    return max(1, min(-(-tiles // (8 * workers)), RANGE_PHOTOSITES // max(1, tile)))


def _internal_error(ident: str, exc_type: str) -> dict:
    """The error body of a job that failed by an internal error logged as ``ident``."""
    return {
        "error": "internal_error",
        "detail": [{"field": "server", "message": f"internal error, logged as {ident} ({exc_type})"}],
        "status": 500,
    }


def _set_path(request: dict, path: str, value: Any) -> None:
    """Set the dotted ``path`` of ``request`` (creating objects on the way) to ``value``."""
    parts = path.split(".")
    node = request
    for i, part in enumerate(parts[:-1]):
        nxt = node.get(part)
        if nxt is None:
            nxt = node[part] = {}
        if not isinstance(nxt, dict):
            raise InputError(f"sweep.{path}", f"{'.'.join(parts[: i + 1])} is not an object in the request")
        node = nxt
    node[parts[-1]] = value
