"""Shared helpers for the benchmark scripts (not part of the service).

* :func:`environment_lines` - date, machine and library versions, printed above each table.
* :func:`write_section` - replace (or append) one marked section of ``benchmarks/RESULTS.md``,
  so each script can be re-run on its own without touching the others' results.
* :func:`md_table` - a Markdown table from a header and rows.
"""

from __future__ import annotations

import datetime
import os
import platform
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "RESULTS.md"

if str(ROOT) not in sys.path:  # run from anywhere: `python benchmarks/bench_x.py`
    sys.path.insert(0, str(ROOT))

TITLE = (
    "# Sensorium benchmark results\n\n"
    "Written by the scripts in `benchmarks/` (`benchmarks/run_all.sh`). Every time is wall-clock on the "
    "machine named in each section; nothing here is asserted by the test suite.\n"
)


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def environment_lines() -> list[str]:
    import numpy
    import scipy

    now = datetime.datetime.now().astimezone()
    return [
        f"- date: {now:%Y-%m-%d %H:%M %Z}",
        f"- machine: {cpu_model()}, {os.cpu_count()} logical cores, {platform.system()} {platform.release()}",
        f"- python {platform.python_version()}, numpy {numpy.__version__}, scipy {scipy.__version__}",
        code_snapshot(),
    ]


def fmt(v, digits: int = 3) -> str:
    """Compact number formatting for tables."""
    if v is None:
        return "–"
    if isinstance(v, str):
        return v
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if v != v:  # NaN
        return "nan"
    if v == 0:
        return "0"
    a = abs(v)
    if 1e-3 <= a < 1e5:
        return f"{v:.{digits}g}" if a < 1 else f"{v:.{max(digits, len(str(int(a))))}g}"
    return f"{v:.{digits - 1}e}"


def md_table(header: list[str], rows: list[list]) -> str:
    cells = [[fmt(c) for c in r] for r in rows]
    out = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    out += ["| " + " | ".join(r) + " |" for r in cells]
    return "\n".join(out)


def write_section(name: str, body: str) -> None:
    """Put ``body`` between ``<!-- BEGIN name -->`` / ``<!-- END name -->`` markers in RESULTS.md."""
    begin, end = f"<!-- BEGIN {name} -->", f"<!-- END {name} -->"
    block = f"{begin}\n{body.rstrip()}\n{end}\n"
    text = RESULTS.read_text() if RESULTS.exists() else TITLE
    if begin in text and end in text:
        pre, rest = text.split(begin, 1)
        _, post = rest.split(end, 1)
        text = pre + block + post.lstrip("\n")
        if post.strip():
            text = pre + block + "\n" + post.lstrip("\n")
    else:
        text = text.rstrip() + "\n\n" + block
    RESULTS.write_text(text)


# ---------------------------------------------------------------- machine load
def _proc_stat_jiffies():
    """(busy, total) jiffies summed over CPUs from /proc/stat; None where unavailable."""
    try:
        with open("/proc/stat") as f:
            parts = f.readline().split()
    except OSError:
        return None
    vals = [int(v) for v in parts[1:]]
    idle = vals[3] + (vals[4] if len(vals) > 4 else 0)  # idle + iowait
    total = sum(vals[:8])  # user nice system idle iowait irq softirq steal (guest is inside user)
    return total - idle, total


def _own_cpu_s() -> float:
    import resource

    s = resource.getrusage(resource.RUSAGE_SELF)
    c = resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime


def foreign_load(interval: float = 1.0) -> float | None:
    """Average CPU cores used by processes other than this one (and its reaped children) over ``interval`` s."""
    mon = LoadMonitor()
    time.sleep(interval)
    return mon.foreign_cores()


def wait_for_quiet(
    threshold: float = 0.2, max_wait_s: float = 90.0, interval: float = 1.0, verbose: bool = True
) -> float | None:
    """Wait (up to max_wait_s) until other processes use under ``threshold`` cores; returns the last reading.

    The machine is shared (other sessions run tests on the same 2 cores), so every script calls this
    before measuring and reports the load it saw.
    """
    t_end = time.time() + max_wait_s
    load = foreign_load(interval)
    while load is not None and load > threshold and time.time() < t_end:
        if verbose:
            print(f"  (waiting: other processes are using {load:.2f} cores)", flush=True)
        time.sleep(2.0)
        load = foreign_load(interval)
    return load


def _pid_cpu_s(pid: int) -> float:
    """CPU seconds (user + system, all threads) of a running process, from /proc/<pid>/stat; 0 if gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            rest = f.read().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(rest[11]) + int(rest[12])) / os.sysconf("SC_CLK_TCK")  # fields 14, 15: utime, stime


class LoadMonitor:
    """CPU used by *other* processes between construction and :meth:`foreign_cores`.

    Foreign = (all CPUs' busy time from /proc/stat) − (this process's and its reaped children's CPU
    time) − (CPU time of the running processes in ``pids``, e.g. a server under test), averaged over
    the wall time, in cores.  Resolution is the kernel tick (10 ms), so very short intervals are coarse.
    """

    def __init__(self, pids=()):
        self.pids = tuple(pids)
        self.t0 = time.perf_counter()
        self.stat0 = _proc_stat_jiffies()
        self.own0 = _own_cpu_s() + sum(_pid_cpu_s(p) for p in self.pids)

    def foreign_cores(self) -> float | None:
        stat1 = _proc_stat_jiffies()
        own1 = _own_cpu_s() + sum(_pid_cpu_s(p) for p in self.pids)
        if self.stat0 is None or stat1 is None:
            return None
        hz = os.sysconf("SC_CLK_TCK")
        busy = (stat1[0] - self.stat0[0]) / hz
        wall = time.perf_counter() - self.t0
        return max(0.0, (busy - (own1 - self.own0)) / wall) if wall > 0 else None


CLEAN_LOAD = 0.3  # cores of background load under which a timing counts as clean


def timed_clean(fn, repeats: int = 3, max_tries: int = 6, quiet_wait_s: float = 10.0, deadline: float | None = None):
    """Call ``fn`` until ``repeats`` runs were timed under CLEAN_LOAD background cores (at most max_tries;
    after ``deadline`` (a time.time() value) no more than ``repeats`` runs and no waiting).

    Returns (best_clean_or_best_s, first_s, load_of_that_run, clean_runs, last_return_value).  Between
    runs under load it waits (up to quiet_wait_s) for the machine to go quiet.
    """
    times, loads, value = [], [], None
    clean = 0
    for i in range(max_tries):
        mon = LoadMonitor()
        t0 = time.perf_counter()
        value = fn()
        dt = time.perf_counter() - t0
        load = mon.foreign_cores()
        times.append(dt)
        loads.append(load)
        if load is None or load < CLEAN_LOAD:
            clean += 1
            if clean >= repeats:
                break
        late = deadline is not None and time.time() > deadline
        if late and i + 1 >= repeats:
            break
        if load is not None and load >= CLEAN_LOAD and i + 1 < max_tries and not late:
            wait_for_quiet(threshold=CLEAN_LOAD, max_wait_s=quiet_wait_s, interval=0.5, verbose=False)
    ok = [j for j, l in enumerate(loads) if l is None or l < CLEAN_LOAD]
    pick = min(ok or range(len(times)), key=lambda j: times[j])
    return times[pick], times[0], loads[pick], len(ok), value


def load_line(before: float | None, during: float | None) -> str:
    f = lambda v: "n/a" if v is None else f"{v:.2f}"
    return (
        f"- background load from other processes (cores, of {os.cpu_count()}): {f(before)} just before, "
        f"{f(during)} averaged over the run (timings are inflated when this is not near 0)"
    )


# ---------------------------------------------------------------- which code was measured
SOURCE_DIRS = ("service", "api", "sensor_models", "display_models")


def code_snapshot() -> str:
    """A line identifying the measured sources: sha256 over the package .py files and the newest mtime.

    The tree is edited concurrently, so each section says which version of the code it measured.
    """
    import hashlib

    h = hashlib.sha256()
    newest, count = 0.0, 0
    for d in SOURCE_DIRS:
        for p in sorted((ROOT / d).rglob("*.py")):
            h.update(str(p.relative_to(ROOT)).encode())
            h.update(p.read_bytes())
            newest = max(newest, p.stat().st_mtime)
            count += 1
    when = datetime.datetime.fromtimestamp(newest).astimezone()
    return (
        f"- code: sha256 {h.hexdigest()[:12]} over {count} .py files in {', '.join(SOURCE_DIRS)} "
        f"(newest modified {when:%Y-%m-%d %H:%M:%S %Z})"
    )
