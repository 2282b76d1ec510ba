"""End-to-end HTTP latency of POST /v1/captures against the real service.

Starts ``python -m service serve --host 127.0.0.1 --port <free port>`` in a subprocess, waits
for GET /v1/health, then for each format (json, exr) sends 3 warm-up requests and 30 timed
ones, sequentially, with httpx: a 256 × 256 zone-plate capture at 16 spp, jittered.  Reports
median, p90 and max client latency, the server's own simulation time (``X-Sensorium-Timing-s``)
and the response size.  The server is always stopped at the end (terminate, wait, kill).
Targets on a quiet machine: median ≤ 80 ms for json, ≤ 50 ms for exr.

Usage: python benchmarks/bench_http.py [--requests N]
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import tempfile
import time

import _common  # noqa: F401  (puts the repository root on sys.path)
import httpx
import numpy as np
from _common import CLEAN_LOAD, ROOT, LoadMonitor, environment_lines, load_line, md_table, wait_for_quiet, write_section

HOST = "127.0.0.1"
WARMUP = 3
REQUESTS = 30
TARGET_MEDIAN_MS = {"json": 80.0, "exr": 50.0}
STARTUP_TIMEOUT_S = 60.0
REQUEST_TIMEOUT_S = 120.0

BODY = {
    "scene": {"kind": "zone_plate", "k": 3e9, "amplitude": 1.0, "offset": 0.0},
    "sensor": {"kind": "ccd", "rows": 256, "columns": 256, "pitch_m": 5e-6, "fill_factor": 1.0},
    # method monte_carlo: the default planner ("auto") would use the zone plate's closed form, no samples
    "sampling": {"sampler": "jittered", "samples_per_pixel": 16, "seed": 0, "method": "monte_carlo"},
    "output_quantity": "filtered_radiance",
}
BODY_AUTO = {**BODY, "sampling": {**BODY["sampling"], "method": "auto"}}
# (label, format, body): the targets apply to the Monte Carlo json row
RUNS = [("json", "json", BODY), ("exr", "exr", BODY), ("json, method auto", "json", BODY_AUTO)]


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((HOST, 0))
        return s.getsockname()[1]


def wait_healthy(client: httpx.Client, proc: subprocess.Popen, log_path: str) -> float:
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < STARTUP_TIMEOUT_S:
        if proc.poll() is not None:
            raise RuntimeError(f"server exited with {proc.returncode}:\n{open(log_path).read()[-3000:]}")
        try:
            r = client.get("/v1/health", timeout=2.0)
            if r.status_code == 200 and r.json().get("status") == "ok":
                return time.perf_counter() - t0
        except httpx.TransportError:
            pass
        time.sleep(0.1)
    raise RuntimeError(f"server not healthy after {STARTUP_TIMEOUT_S} s:\n{open(log_path).read()[-3000:]}")


def measure(client: httpx.Client, fmt: str, body: dict, n: int, server_pid: int) -> dict:
    def once():
        mon = LoadMonitor(pids=[server_pid])  # the server's CPU is ours, not background
        t0 = time.perf_counter()
        r = client.post("/v1/captures", params={"format": fmt}, json=body, timeout=REQUEST_TIMEOUT_S)
        dt = time.perf_counter() - t0
        if r.status_code != 200:
            raise RuntimeError(f"{fmt}: HTTP {r.status_code}: {r.text[:500]}")
        return dt, float(r.headers.get("X-Sensorium-Timing-s", "nan")), len(r.content), r, mon.foreign_cores()

    for _ in range(WARMUP):
        _, _, _, r, _ = once()
    if fmt == "json":  # sanity check of the payload
        js = r.json()
        assert js["shape"] == [256, 256] and len(js["mean"]) == 256, js.get("shape")
        method = js.get("plan", {}).get("method")
        used = (js.get("plan", {}).get("samples_used") or {}).get("total")
    else:
        method = used = None
    if fmt != "json":
        assert r.content[:4] == b"\x76\x2f\x31\x01", "not an OpenEXR file"
    wait_for_quiet(threshold=CLEAN_LOAD, max_wait_s=30.0, interval=0.5, verbose=False)
    lat, server, loads, size = [], [], [], 0
    for _ in range(n):
        dt, srv, size, _, load = once()
        lat.append(dt * 1e3)
        server.append(srv * 1e3)
        loads.append(np.nan if load is None else load)
    lat, loads = np.array(lat), np.array(loads)
    clean = ~(loads >= CLEAN_LOAD)
    return dict(
        median=float(np.median(lat)),
        p90=float(np.percentile(lat, 90)),
        max=float(lat.max()),
        min=float(lat.min()),
        server_median=float(np.nanmedian(server)),
        size=size,
        method=method,
        samples=used,
        load=float(np.nanmean(loads)) if np.isfinite(loads).any() else None,
        clean=int(clean.sum()),
        clean_median=float(np.median(lat[clean])) if clean.any() else None,
    )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--requests", type=int, default=REQUESTS)
    args = ap.parse_args()

    env = environment_lines()
    print("\n".join(env))
    quiet = wait_for_quiet()
    port = free_port()
    log = tempfile.NamedTemporaryFile("w+", prefix="sensorium-bench-http-", suffix=".log", delete=False)
    cmd = [sys.executable, "-m", "service", "serve", "--host", HOST, "--port", str(port)]
    server_env = {k: v for k, v in os.environ.items() if not k.startswith("SENSORIUM_")}  # default limits
    proc = subprocess.Popen(cmd, cwd=str(ROOT), stdout=log, stderr=subprocess.STDOUT, env=server_env)
    mon = LoadMonitor(pids=[proc.pid])
    results = {}
    try:
        with httpx.Client(base_url=f"http://{HOST}:{port}", trust_env=False) as client:
            startup = wait_healthy(client, proc, log.name)
            print(f"server up on {HOST}:{port} after {startup:.2f} s", flush=True)
            for label, fmt, body in RUNS:
                results[label] = measure(client, fmt, body, args.requests, proc.pid)
                r = results[label]
                print(
                    f"{label}: median {r['median']:.1f} ms, p90 {r['p90']:.1f} ms, max {r['max']:.1f} ms, "
                    f"server {r['server_median']:.1f} ms, {r['size']} bytes",
                    flush=True,
                )
    finally:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=15)
        log.close()
    during = mon.foreign_cores()
    os.unlink(log.name)

    rows = []
    for label, r in results.items():
        goal = TARGET_MEDIAN_MS.get(label)
        verdict = "–" if goal is None else f"≤ {goal:g}: " + ("met" if r["median"] <= goal else "MISSED")
        what = "–" if r["method"] is None else f"{r['method']}, {r['samples']} samples"
        rows.append(
            [
                label,
                what,
                args.requests,
                r["median"],
                r["p90"],
                r["max"],
                r["min"],
                r["server_median"],
                r["median"] - r["server_median"],
                r["size"] / 1024.0,
                r["load"],
                r["clean"],
                r["clean_median"],
                verdict,
            ]
        )
    table = md_table(
        [
            "format",
            "plan (from the json body)",
            "requests",
            "median ms",
            "p90 ms",
            "max ms",
            "min ms",
            "server simulation median ms",
            "median − simulation ms (encode + HTTP)",
            "response KiB",
            "bg load (mean)",
            "clean requests",
            "median of clean ms",
            "goal (median ms, quiet machine)",
        ],
        rows,
    )
    body = "\n".join(
        [
            "## HTTP latency (`bench_http.py`)",
            "",
            *env,
            load_line(quiet, during),
            f"- `python -m service serve --host {HOST}` (uvicorn, default limits), client httpx on loopback, "
            f"one connection, sequential requests; {WARMUP} warm-ups then {args.requests} timed per format; "
            f"server start-up to healthy {startup:.2f} s",
            "- request: POST /v1/captures, 256×256 CCD (5 µm, fill 1), zone plate k = 3e9 rad/m² (offset 0, "
            "amplitude 1), jittered, 16 spp (1 048 576 samples), sampling.method monte_carlo, filtered_radiance; the last "
            "row sends the same request with method auto, where the planner integrates the zone plate in closed form "
            "(no samples) — for reference, no target",
            f"- bg load: mean cores used by other processes during the timed requests (the server's own CPU "
            f"excluded); clean requests: those timed under {CLEAN_LOAD} cores of background load; the script waits "
            "up to 30 s for quiet before each block",
            "- latency: client wall time from send to full body received; server simulation = "
            "`X-Sensorium-Timing-s` (engine.capture only; the rest is encoding, validation and HTTP)",
            "",
            table,
        ]
    )
    print()
    print(body)
    write_section("http", body)


if __name__ == "__main__":
    main()
