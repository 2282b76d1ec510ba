"""Job records in SQLite and results as files: what survives a restart.

:class:`JobStore` keeps one row per job in an SQLite database (WAL journal, ``PRAGMA user_version`` as the
schema version, migrations applied in order at open).  :class:`ResultStore` writes each result atomically —
a temporary file in the results directory, ``fsync``, ``rename`` over the final name, ``fsync`` of the
directory — and records its SHA-256; a read checks the hash and reports a mismatch as :class:`ResultLost`
(never returns the bytes).  At open both clean up what a crash can leave: temporary files, result files
without a record, records whose file is gone.

Every method opens its own short connection (SQLite connections are not shared between threads), so the
store may be used from the HTTP threads, the job threads and the event loop alike; one more connection stays
open and idle for the store's life, so that those closes do not checkpoint and delete the WAL each time.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import sqlite3
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

__all__ = ["SCHEMA_VERSION", "STATES", "TERMINAL", "JobRecord", "JobStore", "ResultLost", "ResultStore"]

STATES = ("queued", "running", "succeeded", "failed", "cancelled")
TERMINAL = ("succeeded", "failed", "cancelled")

#: migrations: MIGRATIONS[v] brings a database at schema version v to v + 1
MIGRATIONS: list[str] = [
    # 0 → 1: the jobs table
    """
    CREATE TABLE jobs (
        seq INTEGER PRIMARY KEY AUTOINCREMENT,
        id TEXT UNIQUE NOT NULL,
        kind TEXT NOT NULL,
        state TEXT NOT NULL,
        request TEXT NOT NULL,
        request_hash TEXT NOT NULL,
        idempotency_key TEXT,
        parent_id TEXT,
        sweep TEXT,
        created_s REAL NOT NULL,
        started_s REAL,
        finished_s REAL,
        progress TEXT NOT NULL DEFAULT '{}',
        plan TEXT,
        timings TEXT,
        summary TEXT,
        error TEXT,
        result_file TEXT,
        result_sha256 TEXT,
        result_bytes INTEGER,
        result_status TEXT,
        reused_from TEXT,
        attempts INTEGER NOT NULL DEFAULT 0
    );
    CREATE INDEX jobs_state ON jobs(state, seq);
    CREATE INDEX jobs_hash ON jobs(request_hash, state);
    CREATE UNIQUE INDEX jobs_idem ON jobs(idempotency_key) WHERE idempotency_key IS NOT NULL;
    CREATE INDEX jobs_parent ON jobs(parent_id, seq);
    """,
]
SCHEMA_VERSION = len(MIGRATIONS)

_JSON_FIELDS = ("request", "sweep", "progress", "plan", "timings", "summary", "error")
#: the columns of a light read: every field but the request, plan and timings (the large JSON ones), which
#: read back as {} / None — for the sweep table, retention and result bookkeeping, where a sweep's many
#: children would otherwise each parse their whole request and plan
_LIGHT = (
    "seq, id, kind, state, '{}' AS request, request_hash, idempotency_key, parent_id, sweep, created_s, started_s, "
    "finished_s, progress, summary, error, result_file, result_sha256, result_bytes, result_status, reused_from, "
    "attempts"
)


class ResultLost(Exception):
    """A stored result is missing or fails its content hash: it is reported as lost, never served."""


@dataclass
class JobRecord:
    """One job as stored.  Times are seconds since the epoch; ``progress`` has ``fraction`` (0–1, of the
    integration tiles), ``tiles_done``, ``tiles``, ``samples_done``, ``elapsed_s`` and ``eta_s``."""

    seq: int
    id: str
    kind: str
    state: str
    request: dict
    request_hash: str
    idempotency_key: str | None = None
    parent_id: str | None = None
    sweep: dict | None = None
    created_s: float = 0.0
    started_s: float | None = None
    finished_s: float | None = None
    progress: dict = field(default_factory=dict)
    plan: dict | None = None
    timings: dict | None = None
    summary: dict | None = None
    error: dict | None = None
    result_file: str | None = None
    result_sha256: str | None = None
    result_bytes: int | None = None
    result_status: str | None = None
    reused_from: str | None = None
    attempts: int = 0

    @classmethod
    def from_row(cls, row: sqlite3.Row) -> JobRecord:
        values: dict[str, Any] = dict(row)
        for name in _JSON_FIELDS:
            if values.get(name) is not None:
                values[name] = json.loads(values[name])
        if values.get("progress") is None:
            values["progress"] = {}
        return cls(**values)


class JobStore:
    """The job records in one SQLite file (created with its directory, mode 0700)."""

    def __init__(self, path: str) -> None:
        self.path = path
        self._local = threading.local()
        os.makedirs(os.path.dirname(os.path.abspath(path)), mode=0o700, exist_ok=True)
        with self._connect() as db:
            db.execute("PRAGMA journal_mode=WAL")
            self.migrate(db)
        # one connection held open for the store's life and never used: while it is open, closing a method's
        # short connection is not the last close of the database, which in WAL mode checkpoints the log into
        # the database and deletes it (an fsync and a file re-created by the next write: ~5–20 ms per call)
        self._keeper = sqlite3.connect(self.path, timeout=30.0, check_same_thread=False)

    @contextlib.contextmanager
    def _connect(self) -> Iterator[sqlite3.Connection]:
        """This thread's connection (opened on its first call and kept: opening one and setting its pragmas
        cost more than most of the statements run on it), in autocommit mode; a transaction a failed call left
        open is rolled back."""
        db = getattr(self._local, "db", None)
        if db is None:
            db = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
            db.row_factory = sqlite3.Row
            db.execute("PRAGMA synchronous=NORMAL")
            db.execute("PRAGMA busy_timeout=30000")
            self._local.db = db
        try:
            yield db
        finally:
            if db.in_transaction:
                db.rollback()

    @staticmethod
    def migrate(db: sqlite3.Connection) -> int:
        """Apply the missing migrations in one transaction each; returns the schema version."""
        version = db.execute("PRAGMA user_version").fetchone()[0]
        if version > SCHEMA_VERSION:
            raise RuntimeError(f"job database schema {version} is newer than this service's {SCHEMA_VERSION}")
        while version < SCHEMA_VERSION:
            db.execute("BEGIN IMMEDIATE")
            for statement in MIGRATIONS[version].split(";"):
                if statement.strip():
                    db.execute(statement)
            version += 1
            db.execute(f"PRAGMA user_version={version}")
            db.execute("COMMIT")
        return version

    def schema_version(self) -> int:
        with self._connect() as db:
            return int(db.execute("PRAGMA user_version").fetchone()[0])

    # ------------------------------------------------------------------ writes
    def insert(self, rec: JobRecord) -> JobRecord:
        """Insert a new record (``seq`` assigned); raises sqlite3.IntegrityError on a repeated idempotency key."""
        values = self._values(rec)
        values.pop("seq")
        names = ", ".join(values)
        marks = ", ".join("?" for _ in values)
        with self._connect() as db:
            cur = db.execute(f"INSERT INTO jobs ({names}) VALUES ({marks})", tuple(values.values()))
            rec.seq = int(cur.lastrowid or 0)
        return rec

    def insert_many(self, recs: list[JobRecord]) -> None:
        """Insert several records in one transaction (a sweep's parent and children)."""
        with self._connect() as db:
            db.execute("BEGIN IMMEDIATE")
            try:
                for rec in recs:
                    values = self._values(rec)
                    values.pop("seq")
                    names = ", ".join(values)
                    marks = ", ".join("?" for _ in values)
                    cur = db.execute(f"INSERT INTO jobs ({names}) VALUES ({marks})", tuple(values.values()))
                    rec.seq = int(cur.lastrowid or 0)
                db.execute("COMMIT")
            except BaseException:
                db.execute("ROLLBACK")
                raise

    def update(self, job_id: str, **changes: Any) -> None:
        if not changes:
            return
        sets, vals = _assignments(changes)
        with self._connect() as db:
            db.execute(f"UPDATE jobs SET {sets} WHERE id = ?", (*vals, job_id))

    def transition(self, job_id: str, from_states: tuple[str, ...], **changes: Any) -> bool:
        """Update only if the job is in one of ``from_states``; True if it was."""
        with self._connect() as db:
            return _transition(db, job_id, from_states, changes)

    def transition_many(self, items: list[tuple[str, tuple[str, ...], dict[str, Any]]]) -> list[bool]:
        """Several :meth:`transition` calls ``(job_id, from_states, changes)`` in one transaction (a batch of
        sweep children starting or finishing together); True for each job that was in one of its states."""
        done: list[bool] = []
        with self._connect() as db:
            db.execute("BEGIN IMMEDIATE")
            try:
                for job_id, from_states, changes in items:
                    done.append(_transition(db, job_id, from_states, changes))
                db.execute("COMMIT")
            except BaseException:
                db.execute("ROLLBACK")
                raise
        return done

    def delete(self, job_id: str) -> None:
        with self._connect() as db:
            db.execute("DELETE FROM jobs WHERE id = ? OR parent_id = ?", (job_id, job_id))

    # ------------------------------------------------------------------ reads
    def get(self, job_id: str) -> JobRecord | None:
        with self._connect() as db:
            row = db.execute("SELECT * FROM jobs WHERE id = ?", (job_id,)).fetchone()
        return None if row is None else JobRecord.from_row(row)

    def get_many(self, job_ids: list[str]) -> list[JobRecord | None]:
        """The records of ``job_ids``, in that order (None where there is none)."""
        marks = ", ".join("?" for _ in job_ids)
        with self._connect() as db:
            rows = db.execute(f"SELECT * FROM jobs WHERE id IN ({marks})", tuple(job_ids)).fetchall()
        found = {r["id"]: JobRecord.from_row(r) for r in rows}
        return [found.get(j) for j in job_ids]

    def by_idempotency_key(self, key: str) -> JobRecord | None:
        with self._connect() as db:
            row = db.execute("SELECT * FROM jobs WHERE idempotency_key = ?", (key,)).fetchone()
        return None if row is None else JobRecord.from_row(row)

    def finished_with_hash(self, request_hash: str) -> JobRecord | None:
        """The newest succeeded job of this canonical request whose result is stored (for reuse)."""
        with self._connect() as db:
            row = db.execute(
                "SELECT * FROM jobs WHERE request_hash = ? AND state = 'succeeded' AND result_status = 'stored' "
                "ORDER BY seq DESC LIMIT 1",
                (request_hash,),
            ).fetchone()
        return None if row is None else JobRecord.from_row(row)

    def list(
        self, state: str | None = None, limit: int = 50, after_seq: int = 0, parent_id: str | None = None
    ) -> list[JobRecord]:
        """Records in submission order after ``after_seq`` (the cursor), at most ``limit``."""
        where, args = ["seq > ?"], [after_seq]
        if state is not None:
            where.append("state = ?")
            args.append(state)
        if parent_id is not None:
            where.append("parent_id = ?")
            args.append(parent_id)
        sql = f"SELECT * FROM jobs WHERE {' AND '.join(where)} ORDER BY seq LIMIT ?"
        with self._connect() as db:
            rows = db.execute(sql, (*args, int(limit))).fetchall()
        return [JobRecord.from_row(r) for r in rows]

    def children(self, parent_id: str, light: bool = False) -> list[JobRecord]:
        """A sweep's children in order; ``light``: without their request, plan and timings."""
        cols = _LIGHT if light else "*"
        with self._connect() as db:
            rows = db.execute(f"SELECT {cols} FROM jobs WHERE parent_id = ? ORDER BY seq", (parent_id,)).fetchall()
        return [JobRecord.from_row(r) for r in rows]

    def children_tally(self, parent_id: str) -> tuple[dict[str, int], float | None, float | None, list[JobRecord]]:
        """A sweep's children summed in SQLite: counts by state, the earliest start, the latest finish, and the
        running children (light records: their progress); what a parent's refresh needs, without reading and
        decoding every child."""
        with self._connect() as db:
            rows = db.execute(
                "SELECT state, COUNT(*), MIN(started_s), MAX(finished_s) FROM jobs WHERE parent_id = ? GROUP BY state",
                (parent_id,),
            ).fetchall()
            running = db.execute(
                f"SELECT {_LIGHT} FROM jobs WHERE parent_id = ? AND state = 'running' ORDER BY seq", (parent_id,)
            ).fetchall()
        counts = {r[0]: int(r[1]) for r in rows}
        starts = [r[2] for r in rows if r[2] is not None]
        ends = [r[3] for r in rows if r[3] is not None]
        return (
            counts,
            min(starts) if starts else None,
            max(ends) if ends else None,
            [JobRecord.from_row(r) for r in running],
        )

    def count(self, state: str) -> int:
        with self._connect() as db:
            return int(db.execute("SELECT COUNT(*) FROM jobs WHERE state = ?", (state,)).fetchone()[0])

    def with_states(self, states: tuple[str, ...]) -> list[JobRecord]:
        marks = ", ".join("?" for _ in states)
        with self._connect() as db:
            rows = db.execute(f"SELECT * FROM jobs WHERE state IN ({marks}) ORDER BY seq", states).fetchall()
        return [JobRecord.from_row(r) for r in rows]

    def stored_results(self) -> list[JobRecord]:
        """Records with a stored result, oldest finished first (light: without request, plan, timings)."""
        with self._connect() as db:
            rows = db.execute(
                f"SELECT {_LIGHT} FROM jobs WHERE result_status = 'stored' ORDER BY finished_s, seq", ()
            ).fetchall()
        return [JobRecord.from_row(r) for r in rows]

    def stored_bytes(self) -> int:
        """Bytes of the stored result files (a file shared by reuse counted once), summed in SQLite."""
        with self._connect() as db:
            row = db.execute(
                "SELECT COALESCE(SUM(b), 0) FROM (SELECT MAX(COALESCE(result_bytes, 0)) AS b FROM jobs "
                "WHERE result_status = 'stored' AND result_file IS NOT NULL GROUP BY result_file)"
            ).fetchone()
        return int(row[0])

    def finished_before(self, t_s: float) -> list[JobRecord]:
        """Finished top-level jobs older than ``t_s`` (light: without request, plan, timings)."""
        with self._connect() as db:
            rows = db.execute(
                f"SELECT {_LIGHT} FROM jobs WHERE state IN ('succeeded', 'failed', 'cancelled') AND finished_s < ? "
                "AND parent_id IS NULL ORDER BY seq",
                (t_s,),
            ).fetchall()
        return [JobRecord.from_row(r) for r in rows]

    @staticmethod
    def _values(rec: JobRecord) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for name in JobRecord.__dataclass_fields__:
            v = getattr(rec, name)
            out[name] = json.dumps(v) if name in _JSON_FIELDS and v is not None else v
        return out


def _assignments(changes: dict[str, Any]) -> tuple[str, list[Any]]:
    """The ``SET`` clause of ``changes`` and its values (the JSON fields encoded)."""
    sets = ", ".join(f"{k} = ?" for k in changes)
    return sets, [json.dumps(v) if k in _JSON_FIELDS and v is not None else v for k, v in changes.items()]


def _transition(db: sqlite3.Connection, job_id: str, from_states: tuple[str, ...], changes: dict[str, Any]) -> bool:
    """Apply ``changes`` to the job only if it is in one of ``from_states``; True if it was."""
    sets, vals = _assignments(changes)
    marks = ", ".join("?" for _ in from_states)
    cur = db.execute(f"UPDATE jobs SET {sets} WHERE id = ? AND state IN ({marks})", (*vals, job_id, *from_states))
    return cur.rowcount > 0


class ResultStore:
    """Result files in one directory: written atomically, checked by SHA-256 on every read."""

    SUFFIX = ".result"
    TMP = ".tmp"

    def __init__(self, directory: str) -> None:
        self.dir = directory
        os.makedirs(directory, mode=0o700, exist_ok=True)

    def path(self, name: str) -> str:
        return os.path.join(self.dir, name)

    def write(self, name: str, data: bytes) -> tuple[str, int]:
        """Write ``data`` as ``name`` atomically; returns (sha256 hex, bytes)."""
        final = self.path(name + self.SUFFIX)
        tmp = self.path(f"{name}.{os.getpid()}.{time.monotonic_ns()}{self.TMP}")
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        try:
            view = memoryview(data)
            while view:
                n = os.write(fd, view)
                view = view[n:]
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, final)
        dfd = os.open(self.dir, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
        return hashlib.sha256(data).hexdigest(), len(data)

    def read(self, name: str, sha256: str) -> bytes:
        """The bytes of ``name`` if their hash is ``sha256``; else :class:`ResultLost`."""
        try:
            with open(self.path(name + self.SUFFIX), "rb") as f:
                data = f.read()
        except FileNotFoundError:
            raise ResultLost("the result file is missing") from None
        if hashlib.sha256(data).hexdigest() != sha256:
            raise ResultLost("the result file fails its content hash")
        return data

    def remove(self, name: str) -> None:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self.path(name + self.SUFFIX))

    def names(self) -> set[str]:
        return {f[: -len(self.SUFFIX)] for f in os.listdir(self.dir) if f.endswith(self.SUFFIX)}

    def remove_temporaries(self) -> int:
        """Delete every temporary file a crash left behind (run at start-up, before any job runs)."""
        n = 0
        for f in os.listdir(self.dir):
            if f.endswith(self.TMP):
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(self.path(f))
                    n += 1
        return n
