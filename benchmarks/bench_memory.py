"""Peak memory and time of large captures through ``service.app.capture``.

Each capture (zone plate, jittered, output filtered_radiance) runs in its own fresh Python
subprocess, so its peak resident set size is its own: the parent reads it from the rusage
that ``os.wait4`` returns for that child (``ru_maxrss``, KiB on Linux), and the child also
reports its RSS just before the capture (after imports) so the capture's own share shows.
Sizes 1024², 2048², 4096² at 4 spp show whether time is linear in photosites at fixed spp; a few
more spp values (16, 64; 4096² at 8 spp = 2**27 samples, the default max_samples) separate the
per-photosite and per-sample costs (least-squares fit t = a + b·photosites + c·samples).
Target: peak RSS < 2 GiB for 4096² at 4 spp.

Usage: python benchmarks/bench_memory.py            (runs every size, writes RESULTS.md)
       python benchmarks/bench_memory.py --child SIDE SPP   (one capture; prints JSON)
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import _common  # noqa: F401  (puts the repository root on sys.path)
from _common import CLEAN_LOAD, ROOT, LoadMonitor, environment_lines, load_line, md_table, wait_for_quiet, write_section

JOBS = [(1024, 4), (2048, 4), (4096, 4), (1024, 16), (2048, 16), (1024, 64), (4096, 8)]
PITCH = 5e-6
K = 3e9
TARGET_MIB = 2048.0
CHILD_TIMEOUT_S = 300
REPEATS = 3  # clean fresh subprocesses per job: best time; peak RSS the largest of all runs
BUDGET_S = 240.0
MAX_TRIES = 6  # after this, no more retries of runs taken under background load


def request(side: int, spp: int) -> dict:
    return {
        "scene": {"kind": "zone_plate", "k": K, "amplitude": 1.0, "offset": 0.0},
        "sensor": {"kind": "ccd", "rows": side, "columns": side, "pitch_m": PITCH, "fill_factor": 1.0},
        # method monte_carlo: the default planner would use the zone plate's closed form and draw no samples
        "sampling": {"sampler": "jittered", "samples_per_pixel": spp, "seed": 0, "method": "monte_carlo"},
        "output_quantity": "filtered_radiance",
    }


def child(side: int, spp: int) -> None:
    import resource

    import numpy as np

    from service import app as engine
    from service.engine.limits import Limits

    limits = Limits(max_photosites=max(Limits.max_photosites, side * side), max_samples=max(2**27, side * side * spp))
    before_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    res = engine.capture(request(side, spp), limits)
    wall = time.perf_counter() - t0
    after_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(
        json.dumps(
            {
                "wall_s": wall,
                "timings_s": res.timings_s,
                "rss_before_kib": before_kib,
                "rss_after_kib": after_kib,
                "shape": list(res.mean.shape),
                "output_bytes": int(res.mean.nbytes + res.std_error.nbytes),
                "finite": bool(np.isfinite(res.mean).all()),
                "tile_samples": limits.tile_samples,
                "samples_used": (res.plan.get("samples_used") or {}).get("total"),
                "method": res.plan.get("method"),
                "workers": limits.workers,
            }
        )
    )


def run_child(side: int, spp: int) -> dict:
    """Run one capture in a subprocess; its own peak RSS comes from the rusage os.wait4 returns."""
    import signal
    import threading

    cmd = [sys.executable, os.path.abspath(__file__), "--child", str(side), str(spp)]
    r_fd, w_fd = os.pipe()
    mon = LoadMonitor()
    t0 = time.perf_counter()
    pid = os.posix_spawn(
        cmd[0], cmd, dict(os.environ), file_actions=[(os.POSIX_SPAWN_DUP2, w_fd, 1), (os.POSIX_SPAWN_CLOSE, r_fd)]
    )
    os.close(w_fd)
    timer = threading.Timer(CHILD_TIMEOUT_S, os.kill, (pid, signal.SIGKILL))
    timer.start()
    try:
        with os.fdopen(r_fd, "rb") as r:
            out = r.read()
        _, status, usage = os.wait4(pid, 0)
    finally:
        timer.cancel()
    wall = time.perf_counter() - t0
    if os.waitstatus_to_exitcode(status) != 0:
        raise RuntimeError(
            f"child {side}² × {spp} failed (exit {os.waitstatus_to_exitcode(status)}; "
            f"killed after {CHILD_TIMEOUT_S} s if -9)"
        )
    info = json.loads(out.decode().strip().splitlines()[-1])
    info["process_wall_s"] = wall
    info["peak_rss_kib"] = usage.ru_maxrss
    info["load"] = mon.foreign_cores()  # the child is reaped, so its CPU counts as ours
    return info


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--child", nargs=2, type=int, metavar=("SIDE", "SPP"), help=argparse.SUPPRESS)
    ap.add_argument("--max-side", type=int, default=4096, help="skip sizes above this (smoke test)")
    args = ap.parse_args()
    if args.child:
        os.chdir(ROOT)
        child(*args.child)
        return

    env = environment_lines()
    print("\n".join(env))
    quiet = wait_for_quiet()
    mon = LoadMonitor()
    deadline = time.time() + BUDGET_S
    rows, points = [], []
    big = None
    for side, spp in JOBS:
        if side > args.max_side:
            continue
        runs = []
        while True:  # fresh processes until REPEATS clean ones (at most MAX_TRIES; no retries after BUDGET_S)
            runs.append(run_child(side, spp))
            clean = [i for i in runs if i["load"] is None or i["load"] < CLEAN_LOAD]
            late = time.time() > deadline
            if len(clean) >= REPEATS or len(runs) >= MAX_TRIES or (late and len(runs) >= REPEATS):
                break
            if runs[-1]["load"] is not None and runs[-1]["load"] >= CLEAN_LOAD and not late:
                wait_for_quiet(threshold=CLEAN_LOAD, max_wait_s=15.0, interval=0.5, verbose=False)
        info = min(clean or runs, key=lambda i: i["timings_s"]["total"])
        info = dict(
            info,
            peak_rss_kib=max(i["peak_rss_kib"] for i in runs),
            rss_before_kib=min(i["rss_before_kib"] for i in runs),
            clean=len(clean),
            runs=len(runs),
        )
        n = side * side * spp
        if info.get("samples_used") is not None and info["samples_used"] != n:
            raise RuntimeError(
                f"{side}² × {spp}: capture used {info['samples_used']} samples, expected {n} "
                f"(method {info.get('method')})"
            )
        peak = info["peak_rss_kib"] / 1024.0
        base = info["rss_before_kib"] / 1024.0
        total = info["timings_s"]["total"]
        integ = info["timings_s"]["integrate"]
        points.append((n, total))
        rows.append(
            [
                f"{side}×{side}",
                spp,
                n,
                total,
                integ,
                info["load"],
                f"{info['clean']}/{info['runs']}",
                info["process_wall_s"],
                1e9 * total / n,
                1e9 * integ / n,
                peak,
                peak - base,
                info["output_bytes"] / 2**20,
            ]
        )
        if (side, spp) == (4096, 4):
            big = peak
        print(
            f"{side}² × {spp}: {n} samples, capture {total:.2f} s (integrate {integ:.2f} s), process "
            f"{info['process_wall_s']:.2f} s, peak RSS {peak:.0f} MiB (after imports {base:.0f} MiB)",
            flush=True,
        )

    during = mon.foreign_cores()
    fit = []
    import numpy as np

    P = np.array([r[2] / r[1] for r in rows], float)  # photosites (r[1] = spp)
    S = np.array([r[2] for r in rows], float)  # photosites × samples
    T = np.array([r[3] for r in rows], float)  # capture s
    four = np.array([r[1] == 4 for r in rows])
    if four.sum() >= 2:
        b, a = np.polyfit(S[four], T[four], 1)
        pred = a + b * S[four]
        ss = float(np.sum((T[four] - T[four].mean()) ** 2))
        r2 = 1.0 - float(np.sum((T[four] - pred) ** 2)) / ss if four.sum() > 2 and ss > 0 else 1.0
        fit.append(
            f"- 4 spp rows, capture time against photosites × samples: {b * 1e9:.1f} ns per sample + "
            f"{a * 1e3:.0f} ms fixed (R² = {r2:.4f})."
        )
    if len(rows) >= 4:
        A = np.stack([np.ones_like(P), P, S], axis=1)
        coef, *_ = np.linalg.lstsq(A, T, rcond=None)
        pred = A @ coef
        r2 = 1.0 - float(np.sum((T - pred) ** 2) / np.sum((T - T.mean()) ** 2))
        worst = float(np.max(np.abs(pred - T) / T))
        fit.append(
            f"- all rows, t = a + b·photosites + c·samples: a = {coef[0] * 1e3:.0f} ms, b = "
            f"{coef[1] * 1e9:.1f} ns per photosite, c = {coef[2] * 1e9:.1f} ns per sample "
            f"(R² = {r2:.4f}, worst relative residual {worst:.1%})."
        )
    fit = "\n".join(fit)
    verdict = (
        "–"
        if big is None
        else f"4096×4096 at 4 spp: peak RSS {big:.0f} MiB — target < {TARGET_MIB:.0f} MiB "
        f"{'met' if big < TARGET_MIB else 'MISSED'}."
    )
    table = md_table(
        [
            "photosites",
            "spp",
            "photosites×samples",
            "capture s",
            "integrate s",
            "bg load",
            "clean/runs",
            "process wall s",
            "ns/sample (capture)",
            "ns/sample (integrate)",
            "peak RSS MiB",
            "peak − RSS after imports MiB",
            "mean+std_error arrays MiB",
        ],
        rows,
    )
    body = "\n".join(
        [
            "## Memory and scaling (`bench_memory.py`)",
            "",
            *env,
            load_line(quiet, during),
            f"- job: `service.app.capture` of a zone plate (k = {K:g} rad/m², offset 0, amplitude 1), CCD pitch "
            f"{PITCH * 1e6:g} µm, fill factor 1, sampler jittered, sampling.method monte_carlo (checked: plan samples_used = photosites × spp), output filtered_radiance, Limits(max_samples ≥ 2**27, "
            "other fields default: tile_samples 2**19, 2 workers)",
            "- each size in a fresh subprocess; peak RSS = that child's ru_maxrss from os.wait4 (includes the "
            "interpreter, numpy, scipy and pydantic imports); capture s = Result.timings_s['total'], process wall "
            "includes interpreter start-up and imports",
            f"- fresh subprocesses per row until {REPEATS} ran with under {CLEAN_LOAD} cores of background load (at "
            f"most {MAX_TRIES}; no retries after {BUDGET_S:.0f} s): times are the fastest clean run (its process wall "
            "too; the fastest of all if none was clean), bg load the other processes' cores during it, peak RSS the "
            "largest of all runs",
            "",
            table,
            "",
            fit,
            "",
            verdict,
        ]
    )
    print()
    print(body)
    write_section("memory", body)


if __name__ == "__main__":
    main()
