"""Memory at scale: peak RSS of a capture written to OpenEXR, and its time against photosites and samples.

Each run is a fresh subprocess (``--child``) that captures a zone plate (jittered, method monte_carlo,
filtered radiance) at SIDE² × SPP with the limits raised to fit, as ``POST /v1/captures?format=exr`` does
(``output_format="exr"``: float32 results, integrated in bands of rows), writes it to OpenEXR (ZIP; from 2²²
pixels on strip by strip to a temporary file, as the route streams it, else in memory) and reports its peak resident set (``ru_maxrss``), its RSS after the imports, and the capture and encode times.
A (``compiled_kernels`` true: the banded path) and B (false: the numpy reference integrator, whole-image
float64 accumulators) alternate, B only up to ``--numpy-max-side``; memory does not depend on background load,
so one run each is reported unless ``--repeats`` says otherwise (times: medians).  Goals: 8192² × 4 spp
< 1.5 GiB, 16384² × 1 spp < 3 GiB.  The second table fits the capture time of A by least squares,
t = a + b·photosites + c·samples, and gives each job's time over the fit (1 = linear).

Usage: python benchmarks/bench_perf_memory.py [--jobs 2048x4,4096x4,8192x4] [--repeats 1] [--numpy-max-side 4096]
       python benchmarks/bench_perf_memory.py --child SIDE SPP KERNELS
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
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
    if side * side >= 2**22:  # as the HTTP route writes it: strip by strip to a temporary file
        with tempfile.TemporaryFile() as f:
            size = res.write_exr(f)
    else:
        size = len(encode(res, "exr"))
    t2 = time.perf_counter()
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    print(json.dumps({"before_mib": before / 1024, "peak_mib": peak / 1024, "capture_s": t1 - t0,
                      "encode_s": t2 - t1, "exr_mib": size / 2**20}))  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--child", nargs=3)
    ap.add_argument("--jobs", default="2048x4,4096x4,8192x4,2048x16,4096x16,8192x1,16384x1")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--numpy-max-side", type=int, default=4096)
    args = ap.parse_args()
    if args.child:
        child(int(args.child[0]), int(args.child[1]), args.child[2] == "1")
        return
    print("\n".join(environment_lines()))
    rows: list[list] = []
    fit_rows: list[tuple[int, int, float]] = []
    for job in args.jobs.split(","):
        side, spp = (int(v) for v in job.split("x"))
        res: dict[bool, list[dict]] = {True: [], False: []}
        paths = (True, False) if side <= args.numpy_max_side else (True,)
        for _ in range(max(1, args.repeats)):
            for kernels in paths:
                out = subprocess.run(
                    [sys.executable, __file__, "--child", str(side), str(spp), "1" if kernels else "0"],
                    cwd=str(ROOT), capture_output=True, text=True, timeout=1800,
                )  # fmt: skip
                if out.returncode:
                    res[kernels].append({"error": out.stderr.strip().splitlines()[-1]})
                else:
                    res[kernels].append(json.loads(out.stdout.strip().splitlines()[-1]))
        for kernels in paths:
            ok = [r for r in res[kernels] if "error" not in r]
            name = "compiled kernel, bands" if kernels else "numpy path"
            if not ok:
                rows.append([f"{side}² × {spp}", name, res[kernels][0]["error"][:60], "", "", "", ""])
                continue
            rows.append([
                f"{side}² × {spp}", name, max(r["peak_mib"] for r in ok), ok[0]["before_mib"],
                statistics.median(r["capture_s"] for r in ok), statistics.median(r["encode_s"] for r in ok),
                ok[0]["exr_mib"],
            ])  # fmt: skip
            if kernels:
                fit_rows.append((side * side, side * side * spp, statistics.median(r["capture_s"] for r in ok)))
        print(f"done {job}", file=sys.stderr)
    print("\n## Capture to OpenEXR: peak RSS (goals: 8192² × 4 < 1536 MiB, 16384² × 1 < 3072 MiB)\n")
    print(md_table(["job", "path", "peak RSS MiB", "after imports MiB", "capture s", "EXR encode s", "EXR MiB"], rows))
    if len(fit_rows) >= 3:
        import numpy as np

        X = np.array([[1.0, p, n] for p, n, _ in fit_rows])
        t = np.array([r[2] for r in fit_rows])
        coef, *_ = np.linalg.lstsq(X, t, rcond=None)
        pred = X @ coef
        r2 = 1.0 - float(np.sum((t - pred) ** 2) / max(1e-30, np.sum((t - t.mean()) ** 2)))
        print(
            f"\n## Capture time, compiled kernel in bands: t = {coef[0]:.3g} s + {coef[1] * 1e9:.3g} ns · photosites"
            f" + {coef[2] * 1e9:.3g} ns · samples (R² {r2:.4f})\n"
        )
        table = [[f"{p:,}", f"{n:,}", s_, s_ / q] for (p, n, s_), q in zip(fit_rows, pred, strict=True)]
        print(md_table(["photosites", "samples", "capture s", "÷ fit"], table))


if __name__ == "__main__":
    main()
