"""Issue 15, cold start: process start → first 200 on /v1/health, and → first capture answered.

Starts ``python -m service serve`` on a free port in a fresh process, polls ``GET /v1/health`` every 10 ms from
the moment of ``Popen`` until it answers 200, then posts one small Monte Carlo capture (64² zone plate, 16 spp,
so the compiled kernel runs) and times its answer; the server is then stopped.  A (compiled kernels on, the
default: they load in the background at start-up) and B (``SENSORIUM_COMPILED_KERNELS=false``: the numpy path)
alternate, ``--repeats`` times (≥ 5), and the table gives medians.  ``--cold-cache`` first deletes numba's
on-disk cache of the kernels (``service/engine/__pycache__/kernels*.nbi|nbc``), so A also pays the compile.

Usage: python benchmarks/bench_perf_coldstart.py [--repeats 5] [--cold-cache]
"""

from __future__ import annotations

import argparse
import glob
import os
import socket
import statistics
import subprocess
import sys
import time

import _common  # noqa: F401  (puts the repository root on sys.path)
import httpx
from _common import ROOT, LoadMonitor, environment_lines, load_line, md_table

BODY = {
    "scene": {"kind": "zone_plate", "k": 3e9, "amplitude": 1, "offset": 0},
    "sensor": {"kind": "ccd", "rows": 64, "columns": 64, "pitch_m": 5e-6, "fill_factor": 1.0},
    "sampling": {"sampler": "jittered", "samples_per_pixel": 16, "seed": 1, "method": "monte_carlo"},
    "output_quantity": "filtered_radiance",
}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def one(env_extra: dict[str, str]) -> tuple[float, float, float]:
    """(seconds to the first health 200, to the first capture's answer, the capture's own request time)."""
    port = free_port()
    env = {**os.environ, **env_extra, "PYTHONPATH": str(ROOT)}
    t0 = time.perf_counter()
    proc = subprocess.Popen(
        [sys.executable, "-m", "service", "serve", "--host", "127.0.0.1", "--port", str(port)],
        cwd=str(ROOT),
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        with httpx.Client(base_url=f"http://127.0.0.1:{port}", timeout=120) as client:
            while True:
                if proc.poll() is not None:
                    raise RuntimeError("the server exited")
                try:
                    if client.get("/v1/health").status_code == 200:
                        break
                except httpx.TransportError:
                    pass
                time.sleep(0.01)
            t_health = time.perf_counter() - t0
            t1 = time.perf_counter()
            r = client.post("/v1/captures", json=BODY)
            r.raise_for_status()
            t_cap = time.perf_counter() - t1
            return t_health, time.perf_counter() - t0, t_cap
    finally:
        proc.terminate()
        proc.wait(30)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--cold-cache", action="store_true")
    args = ap.parse_args()
    reps = max(5, args.repeats)
    monitor = LoadMonitor()
    print("\n".join(environment_lines()))
    cases = {
        "compiled kernels (default)": {},
        "numpy path (SENSORIUM_COMPILED_KERNELS=false)": {"SENSORIUM_COMPILED_KERNELS": "false"},
    }
    res: dict[str, list[tuple[float, float, float]]] = {k: [] for k in cases}
    for _ in range(reps):
        for name, extra in cases.items():
            if args.cold_cache and not extra:
                for p in glob.glob(str(ROOT / "service" / "engine" / "__pycache__" / "kernels*.nb*")):
                    os.unlink(p)
            res[name].append(one(extra))
    rows = []
    for name, v in res.items():
        rows.append([name] + [statistics.median(x[i] for x in v) for i in range(3)])
    print(
        f"\n## Cold start (medians of {reps} interleaved fresh processes{', numba cache cleared' if args.cold_cache else ''})\n"
    )
    print(md_table(["server", "start → health 200 s", "start → first capture answered s", "first capture s"], rows))
    print("\n" + load_line(None, monitor.foreign_cores()))


if __name__ == "__main__":
    main()
