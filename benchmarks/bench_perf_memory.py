"""Issue 15, memory at scale: peak RSS of a capture written to OpenEXR, compiled kernels against the numpy path.

Each run is a fresh subprocess (``--child``) that captures a zone plate (jittered, method monte_carlo,
filtered radiance) at SIDE² × SPP with the limits raised to fit, encodes it to OpenEXR in memory and reports
its peak resident set (``ru_maxrss``), its RSS after the imports, and the capture and encode times.  A
(``compiled_kernels`` true) and B (false) alternate; memory does not depend on background load, so one run
each is reported unless ``--repeats`` says otherwise (times: medians).  Goals: 8192² × 4 spp < 1.5 GiB,
16384² × 1 spp < 3 GiB.

Usage: python benchmarks/bench_perf_memory.py [--jobs 4096x4,8192x4] [--repeats 1]
       python benchmarks/bench_perf_memory.py --child SIDE SPP KERNELS
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time

import _common  # noqa: F401  (puts the repository root on sys.path)
from _common import ROOT, environment_lines, md_table


def child(side: int, spp: int, kernels: bool) -> None:
    import resource

    from service import capture
    from service.app.codecs import encode
    from service.engine.limits import Limits

    req = {
        "scene": {"kind": "zone_plate", "k": 3e9, "amplitude": 1.0, "offset": 0.0},
        "sensor": {"kind": "ccd", "rows": side, "columns": side, "pitch_m": 5e-6, "fill_factor": 1.0},
        "sampling": {"sampler": "jittered", "samples_per_pixel": spp, "seed": 0, "method": "monte_carlo"},
        "output_quantity": "filtered_radiance",
    }
    limits = Limits(max_photosites=side * side, max_samples=max(2**27, side * side * spp), compiled_kernels=kernels)
    before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    t0 = time.perf_counter()
    res = capture(req, limits, output_format="exr")  # as POST /v1/captures?format=exr
    t1 = time.perf_counter()
    data = encode(res, "exr")
    t2 = time.perf_counter()
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(json.dumps({"before_mib": before / 1024, "peak_mib": peak / 1024, "capture_s": t1 - t0,
                      "encode_s": t2 - t1, "exr_mib": len(data) / 2**20}))  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--child", nargs=3)
    ap.add_argument("--jobs", default="2048x4,4096x4,8192x4")
    ap.add_argument("--repeats", type=int, default=1)
    args = ap.parse_args()
    if args.child:
        child(int(args.child[0]), int(args.child[1]), args.child[2] == "1")
        return
    print("\n".join(environment_lines()))
    rows = []
    for job in args.jobs.split(","):
        side, spp = (int(v) for v in job.split("x"))
        res: dict[bool, list[dict]] = {True: [], False: []}
        for _ in range(max(1, args.repeats)):
            for kernels in (True, False):
                out = subprocess.run(
                    [sys.executable, __file__, "--child", str(side), str(spp), "1" if kernels else "0"],
                    cwd=str(ROOT), capture_output=True, text=True, timeout=1800,
                )  # fmt: skip
                if out.returncode:
                    res[kernels].append({"error": out.stderr.strip().splitlines()[-1]})
                else:
                    res[kernels].append(json.loads(out.stdout.strip().splitlines()[-1]))
        for kernels in (True, False):
            ok = [r for r in res[kernels] if "error" not in r]
            name = "compiled kernels" if kernels else "numpy path (before)"
            if not ok:
                rows.append([f"{side}² × {spp}", name, res[kernels][0]["error"][:60], "", "", "", ""])
                continue
            rows.append([
                f"{side}² × {spp}", name, max(r["peak_mib"] for r in ok), ok[0]["before_mib"],
                statistics.median(r["capture_s"] for r in ok), statistics.median(r["encode_s"] for r in ok),
                ok[0]["exr_mib"],
            ])  # fmt: skip
        print(f"done {job}", file=sys.stderr)
    print("\n## Capture to OpenEXR: peak RSS (goals: 8192² × 4 < 1536 MiB, 16384² × 1 < 3072 MiB)\n")
    print(md_table(["job", "path", "peak RSS MiB", "after imports MiB", "capture s", "EXR encode s", "EXR MiB"], rows))


if __name__ == "__main__":
    main()
