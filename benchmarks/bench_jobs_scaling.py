"""Speed-ups of jobs on Dask (issue 13), as ratios taken in one run:

1. one 4096² zone-plate capture at 16 spp (2²⁸ samples) as a job, its tiles on a LocalCluster of 1 worker
   process and of 2 (the target: ≥ 1.6× with 2);
2. a sweep of 64 small captures as one job on 2 workers against the same 64 captures run one after the
   other in this process (the target: ≥ 1.7×).

The bytes are checked equal in every configuration (tests/test_jobs_tiles.py is the test of that).

    PYTHONPATH=. python benchmarks/bench_jobs_scaling.py [--size 4096] [--spp 16] [--sweep 64]
"""

from __future__ import annotations

import argparse
import copy
import hashlib
import os
import tempfile
import time

from service.app.capture import capture
from service.app.codecs import encode
from service.app.jobs import JobService
from service.app.jobs.cluster import local_cluster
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
        view = jobs.view(view["id"])
        if view["state"] in ("succeeded", "failed", "cancelled"):
            break
        time.sleep(0.02)
    assert view["state"] == "succeeded", view
    return time.perf_counter() - t0, view


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--size", type=int, default=4096)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--sweep", type=int, default=64)
    args = ap.parse_args()
    limits = Limits(max_samples=1 << 30, max_photosites=1 << 26)
    big = copy.deepcopy(BASE)
    big["sensor"].update(rows=args.size, columns=args.size)
    big["sampling"]["samples_per_pixel"] = args.spp
    times, digests = {}, {}
    for workers in (1, 2):
        cluster = local_cluster(workers)
        try:
            settings = Settings(data_dir=tempfile.mkdtemp(), dask_scheduler=cluster.scheduler_address)
            jobs = JobService(settings, limits)
            run_job(jobs, {"kind": "capture", "request": BASE, "reuse": False})  # warm the workers
            times[workers], view = run_job(jobs, {"kind": "capture", "request": big, "reuse": False})
            digests[workers] = hashlib.sha256(jobs.result(view["id"], "exr")[0]).hexdigest()
            if workers == 2:
                pitches = [3e-6 + 1e-7 * i for i in range(args.sweep)]
                t_sweep, parent = run_job(
                    jobs, {"kind": "capture", "request": BASE, "sweep": {"sensor.pitch_m": pitches}, "reuse": False}
                )
            jobs.close(10)
        finally:
            cluster.close(timeout=10)
    t0 = time.perf_counter()
    for p in pitches:
        one = copy.deepcopy(BASE)
        one["sensor"]["pitch_m"] = p
        encode(capture(one, limits), "exr")
    t_serial = time.perf_counter() - t0
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.1f}")
    print()
    print("| what | 1 worker / serial (s) | 2 workers (s) | speed-up | target |")
    print("|---|---|---|---|---|")
    print(
        f"| {args.size}² zone plate, {args.spp} spp, one job | {times[1]:.1f} | {times[2]:.1f} | "
        f"{times[1] / times[2]:.2f}× | ≥ 1.6× |"
    )
    print(
        f"| sweep of {args.sweep} captures of 64², 16 spp | {t_serial:.1f} (in process, serial) | {t_sweep:.1f} | "
        f"{t_serial / t_sweep:.2f}× | ≥ 1.7× |"
    )
    print()
    print(f"same EXR bytes with 1 and 2 workers: {digests[1] == digests[2]}")


if __name__ == "__main__":
    main()
