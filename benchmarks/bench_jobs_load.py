"""Load test of the service (issue 13): 16 clients for 60 s on 127.0.0.1 against ``python -m service serve``
with its own LocalCluster, a mix of small synchronous captures and displays, job submissions (polled and
fetched) and job listings, while a 17th client probes GET /v1/health every 50 ms — from a process of its own,
so that its latency is the server's, not the wait of its thread for the GIL of the 16 clients' process.

Reports: requests by status (errors are anything but 2xx and the documented 503s), health latency p50/p99/max,
and the resident memory of the service's whole process group (API + Dask workers), sampled every second.

    PYTHONPATH=. python benchmarks/bench_jobs_load.py [--clients 16] [--seconds 60] [--workers 2]
"""

from __future__ import annotations

import argparse
import collections
import copy
import multiprocessing
import os
import random
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import httpx
import numpy as np

ROOT = Path(__file__).resolve().parents[1]

CAPTURE = {
    "scene": {"kind": "zone_plate", "k": 3e9, "amplitude": 1, "offset": 0},
    "sensor": {"kind": "ccd", "rows": 32, "columns": 32, "pitch_m": 5e-6},
    "sampling": {"sampler": "jittered", "samples_per_pixel": 16, "seed": 1, "method": "monte_carlo"},
    "output_quantity": "filtered_radiance",
}
DISPLAY = {
    "image": {"values": [[0, 255, 0], [255, 64, 255], [0, 255, 0]]},
    "display": {"kind": "crt"},
    "oversampling": 8,
}


def rss_bytes(pgid: int) -> int:
    """Resident memory of every process in the process group ``pgid`` (Linux /proc)."""
    total = 0
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            with open(f"/proc/{pid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            if int(fields[2]) != pgid:  # field 5 of stat: process group
                continue
            with open(f"/proc/{pid}/statm") as f:
                total += int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
        except (FileNotFoundError, ProcessLookupError, IndexError, ValueError):
            continue
    return total


def client_loop(url: str, end: float, seed: int, counts: collections.Counter, errors: list, lock: threading.Lock):
    rng = random.Random(seed)
    with httpx.Client(base_url=url, timeout=120) as c:
        while time.monotonic() < end:
            x = rng.random()
            try:
                if x < 0.55:
                    body = copy.deepcopy(CAPTURE)
                    body["sampling"]["seed"] = rng.randrange(1 << 30)
                    r = c.post("/v1/captures?format=exr", json=body)
                    tag = "sync capture"
                elif x < 0.75:
                    r = c.post("/v1/displays?format=png", json=DISPLAY)
                    tag = "sync display"
                elif x < 0.95:
                    body = copy.deepcopy(CAPTURE)
                    body["sensor"].update(rows=128, columns=128)
                    body["sampling"]["seed"] = rng.randrange(1 << 30)
                    r = c.post("/v1/jobs", json={"kind": "capture", "request": body})
                    tag = "job submit"
                    if r.status_code == 202:
                        job = r.json()["id"]
                        while time.monotonic() < end + 60:
                            v = c.get(f"/v1/jobs/{job}").json()
                            if v["state"] in ("succeeded", "failed", "cancelled"):
                                break
                            time.sleep(0.2)
                        got = c.get(f"/v1/jobs/{job}/result?format=exr")
                        with lock:
                            counts[("job result", got.status_code)] += 1
                            if got.status_code != 200:
                                errors.append(("job result", got.status_code, str(v.get("error"))[:300]))
                else:
                    r = c.get("/v1/jobs?limit=20")
                    tag = "job list"
            except httpx.HTTPError as exc:
                with lock:
                    counts[("transport", type(exc).__name__)] += 1
                    errors.append(("transport", type(exc).__name__, str(exc)[:200]))
                continue
            with lock:
                counts[(tag, r.status_code)] += 1
                if r.status_code >= 300 and r.status_code != 503:
                    errors.append((tag, r.status_code, r.text[:200]))


def probe(url: str, end: float, results) -> None:
    """GET /v1/health every 50 ms until ``end`` (time.monotonic, the same clock in every process); puts the
    latencies (seconds) on ``results``."""
    out: list[float] = []
    with httpx.Client(base_url=url, timeout=30) as c:
        while time.monotonic() < end:
            t0 = time.perf_counter()
            r = c.get("/v1/health")
            out.append(time.perf_counter() - t0)
            assert r.status_code == 200
            time.sleep(0.05)
    results.put(out)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--clients", type=int, default=16)
    ap.add_argument("--seconds", type=float, default=60)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    data = tempfile.mkdtemp(prefix="sensorium-load-")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "SENSORIUM_DATA_DIR": data, "SENSORIUM_PORT": str(port)}
    env["SENSORIUM_DASK_WORKERS"] = str(args.workers)
    proc = subprocess.Popen(
        [sys.executable, "-m", "service", "serve"], cwd=ROOT, env=env, start_new_session=True,
        stdout=subprocess.DEVNULL, stderr=open(os.path.join(data, "server.log"), "wb"),
    )  # fmt: skip
    print(f"server log: {data}/server.log", file=sys.stderr)
    url = f"http://127.0.0.1:{port}"
    try:
        for _ in range(600):
            try:
                if httpx.get(url + "/v1/health", timeout=2).status_code == 200:
                    break
            except httpx.HTTPError:
                time.sleep(0.2)
        # one job first, so the cluster is up before the clock starts
        r = httpx.post(url + "/v1/jobs", json={"kind": "capture", "request": CAPTURE}, timeout=60)
        while httpx.get(url + r.headers["location"], timeout=60).json()["state"] != "succeeded":
            time.sleep(0.2)
        rss0 = rss_bytes(proc.pid)
        counts: collections.Counter = collections.Counter()
        errors: list = []
        lock = threading.Lock()
        end = time.monotonic() + args.seconds
        threads = [
            threading.Thread(target=client_loop, args=(url, end, i, counts, errors, lock)) for i in range(args.clients)
        ]
        rss: list[int] = []

        def sample_rss():
            while time.monotonic() < end:
                rss.append(rss_bytes(proc.pid))
                time.sleep(1.0)

        results = multiprocessing.get_context("spawn").Queue()
        prober = multiprocessing.get_context("spawn").Process(target=probe, args=(url, end, results))
        prober.start()
        sampler = threading.Thread(target=sample_rss)
        t0 = time.monotonic()
        for t in [*threads, sampler]:
            t.start()
        for t in [*threads, sampler]:
            t.join()
        health = results.get(timeout=120)
        prober.join(30)
        wall = time.monotonic() - t0
        h = np.asarray(health) * 1e3
        print(f"## Load: {args.clients} clients × {args.seconds:g} s, {args.workers} Dask workers ({wall:.0f} s wall)")
        print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f} at the end")
        print()
        print("| request | status | count |")
        print("|---|---|---|")
        for (tag, status), k in sorted(counts.items(), key=lambda kv: (kv[0][0], str(kv[0][1]))):
            print(f"| {tag} | {status} | {k} |")
        print()
        print(f"errors (not 2xx, not 503): {len(errors)}")
        for e in errors[:10]:
            print("   ", e)
        print(
            f"health: {h.size} probes, p50 {np.percentile(h, 50):.1f} ms, p99 {np.percentile(h, 99):.1f} ms, "
            f"max {h.max():.1f} ms"
        )
        print(
            f"RSS of the service (API + workers): {rss0 / 2**20:.0f} MiB before, max {max(rss) / 2**20:.0f} MiB "
            f"during, {rss[-1] / 2**20:.0f} MiB at the end"
        )
    finally:
        os.killpg(proc.pid, signal.SIGTERM)
        try:
            proc.wait(60)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)


if __name__ == "__main__":
    main()
