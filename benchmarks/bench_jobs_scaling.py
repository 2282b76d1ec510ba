"""Speed-ups of jobs on Dask, as ratios taken in one interleaved run (medians of ``--reps`` repetitions):

1. one 4096² zone-plate capture at 16 spp (2²⁸ samples) as a job, its tiles on a LocalCluster of 1 worker
   process and on one of 2 (the target: ≥ 1.6× with 2);
2. a sweep of 64 small captures (64², 16 spp) as one job on 2 workers against the same 64 captures run one
   after the other in this process, and against the sweep on 1 worker (the target: ≥ 1.7× against the
   serial run).  The serial run does the same work a job does, one child after another: validation and
   cost check (``preflight``), the capture by the synchronous path (with its default threads, i.e. the
   whole machine, as the 2 workers have it), the pickled result and its atomic write with its SHA-256
   (``ResultStore.write``: temporary file, fsync, rename, fsync of the directory).  It does not encode an
   EXR, since a job stores its result and encodes it only when fetched.  What it leaves out is exactly
   the job bookkeeping (SQLite records, the sweep's refresh, the Dask round trip), which is what the
   ratio measures.

Both clusters stay up for the whole run and the configurations alternate within every repetition, so a
change in the machine's load affects them alike.  The bytes are checked equal in every configuration
(tests/test_jobs_tiles.py is the test of that).

    PYTHONPATH=. python benchmarks/bench_jobs_scaling.py [--size 4096] [--spp 16] [--sweep 64] [--reps 5]
        [--no-big]   (the sweep ratios alone)
"""

from __future__ import annotations

import argparse
import copy
import hashlib
import os
import statistics
import tempfile
import time

from service.app.jobs import JobService
from service.app.jobs.cluster import local_cluster
from service.app.jobs.kinds import preflight, run_kind
from service.app.jobs.store import ResultStore
from service.app.jobs.tasks import pack_result
from service.app.settings import Settings
from service.engine.limits import Limits

BASE = {
    "scene": {"kind": "zone_plate", "k": 3e9, "amplitude": 1, "offset": 0},
    "sensor": {"kind": "ccd", "rows": 64, "columns": 64, "pitch_m": 5e-6},
    "sampling": {"sampler": "jittered", "samples_per_pixel": 16, "seed": 1, "method": "monte_carlo"},
    "output_quantity": "filtered_radiance",
}


def run_job(jobs: JobService, body: dict) -> tuple[float, dict]:
    t0 = time.perf_counter()
    view, _ = jobs.submit(body)
    while True:
        rec = jobs.store.get(view["id"])  # the record alone: cheap to poll, unlike a sweep's whole view
        if rec is not None and rec.state in ("succeeded", "failed", "cancelled"):
            break
        time.sleep(0.01)
    elapsed = time.perf_counter() - t0
    view = jobs.view(view["id"])
    assert view["state"] == "succeeded", view
    return elapsed, view


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=4096)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--sweep", type=int, default=64)
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--no-big", action="store_true", help="skip the one big job (the sweep ratios alone)")
    args = ap.parse_args()
    limits = Limits(max_samples=1 << 30, max_photosites=1 << 26)
    big = copy.deepcopy(BASE)
    big["sensor"].update(rows=args.size, columns=args.size)
    big["sampling"]["samples_per_pixel"] = args.spp
    pitches = [3e-6 + 1e-7 * i for i in range(args.sweep)]
    sweep = {"kind": "capture", "request": BASE, "sweep": {"sensor.pitch_m": pitches}, "reuse": False}
    clusters = {w: local_cluster(w) for w in (1, 2)}
    services = {}
    times: dict[str, list[float]] = {k: [] for k in ("big1", "big2", "sweep1", "sweep2", "serial")}
    digests = set()
    try:
        for w, cluster in clusters.items():
            settings = Settings(data_dir=tempfile.mkdtemp(), dask_scheduler=cluster.scheduler_address)
            services[w] = JobService(settings, limits)
            run_job(services[w], {"kind": "capture", "request": BASE, "reuse": False})  # warm the workers

        serial_store = ResultStore(tempfile.mkdtemp())

        def serial() -> float:
            t0 = time.perf_counter()
            for i, p in enumerate(pitches):
                one = copy.deepcopy(BASE)
                one["sensor"]["pitch_m"] = p
                canonical, _ = preflight("capture", one, limits)
                serial_store.write(
                    f"serial-{i}", pack_result("capture", run_kind("capture", canonical, limits))["data"]
                )
            return time.perf_counter() - t0

        serial()  # warm this process
        for rep in range(args.reps):
            order = (1, 2) if rep % 2 == 0 else (2, 1)
            for w in () if args.no_big else order:
                t, view = run_job(services[w], {"kind": "capture", "request": big, "reuse": False})
                times[f"big{w}"].append(t)
                digests.add(hashlib.sha256(services[w].result(view["id"], "exr")[0]).hexdigest())
            for w in order:
                times[f"sweep{w}"].append(run_job(services[w], sweep)[0])
            times["serial"].append(serial())
            print(f"rep {rep + 1}: " + ", ".join(f"{k} {v[-1]:.2f} s" for k, v in times.items() if v), flush=True)
    finally:
        for jobs in services.values():
            jobs.close(10)
        for cluster in clusters.values():
            cluster.close(timeout=10)
    med = {k: statistics.median(v) if v else float("nan") for k, v in times.items()}
    print()
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}; medians of {args.reps}")
    print()
    print("| what | baseline (s) | 2 workers (s) | speed-up | target |")
    print("|---|---|---|---|---|")
    if not args.no_big:
        print(
            f"| {args.size}² zone plate, {args.spp} spp, one job: 1 worker → 2 | {med['big1']:.2f} | "
            f"{med['big2']:.2f} | **{med['big1'] / med['big2']:.2f}×** | ≥ 1.6× |"
        )
    print(
        f"| sweep of {args.sweep} captures of 64², 16 spp: serial in process → 2 workers | {med['serial']:.2f} | "
        f"{med['sweep2']:.2f} | **{med['serial'] / med['sweep2']:.2f}×** | ≥ 1.7× |"
    )
    print(
        f"| the same sweep: 1 worker → 2 | {med['sweep1']:.2f} | {med['sweep2']:.2f} | "
        f"{med['sweep1'] / med['sweep2']:.2f}× | — |"
    )
    print()
    if not args.no_big:
        print(f"same EXR bytes with 1 and 2 workers in every repetition: {len(digests) == 1}")


if __name__ == "__main__":
    main()
