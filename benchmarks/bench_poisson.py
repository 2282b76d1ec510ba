"""Poisson-disk generators: points per second of each method of service.engine.poisson and of scipy.

For each method it times ``poisson_disk_points`` (periodic, best of ``--repeats``) at the given
target counts and reports points/s, the packing fraction θ = N·πr²/4 and the relative radius
r/r_hex (r_hex = sqrt(2/(√3 N)), hexagonal packing; Lagae & Dutré 2008), the minimum distance
check and, for "parallel", the largest gap on a probe lattice (< r means maximal).  scipy's
``scipy.stats.qmc.PoissonDisk`` (Bridson-style, 30 candidates) is timed at the same radius as
the smallest case.  Printed as a Markdown table; raw numbers in benchmarks/out/bench_poisson.json.

Usage: python benchmarks/bench_poisson.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import math
import time

import _common  # noqa: F401
import numpy as np
from _common import HERE, environment_lines, md_table
from scipy.spatial import cKDTree
from scipy.stats import qmc

from service.engine.poisson import poisson_disk_points, radius_for_count


def run(method, count, repeats, seed=1):
    best = math.inf
    res = None
    for i in range(repeats):
        t = time.perf_counter()
        res = poisson_disk_points(count=count, seed=seed + i, method=method)
        best = min(best, time.perf_counter() - t)
    tree = cKDTree(res.points, boxsize=1.0)
    d, _ = tree.query(res.points, k=2)
    g = np.arange(res.radius / 16, 1.0, res.radius / 8)
    X, Y = np.meshgrid(g, g)
    gap, _ = tree.query(np.stack([X.ravel(), Y.ravel()], -1))
    n = res.count
    return {
        "method": method,
        "target": count,
        "points": n,
        "seconds": best,
        "points_per_s": n / best,
        "theta": n * math.pi * res.radius**2 / 4,
        "rel_radius": res.radius / math.sqrt(2 / (math.sqrt(3) * n)),
        "min_dist_over_r": float(d[:, 1].min() / res.radius),
        "max_gap_over_r": float(gap.max() / res.radius),
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    cases = [("cells", 100_000), ("cells", 1_000_000), ("parallel", 100_000), ("bridson", 100_000), ("dart", 10_000)]
    if args.quick:
        cases = [("parallel", 10_000), ("parallel", 100_000), ("bridson", 5_000), ("dart", 5_000)]
    poisson_disk_points(count=1000, method="cells")  # compile (or load the cached) numba kernels first
    poisson_disk_points(count=1000, method="bridson")
    rows = [run(m, n, 1 if m == "dart" else 3) for m, n in cases]
    r = radius_for_count(3000, "bridson")
    t = time.perf_counter()
    pts = qmc.PoissonDisk(d=2, radius=r, ncandidates=30, seed=1).fill_space()
    dt = time.perf_counter() - t
    rows.append(
        {
            "method": "scipy qmc.PoissonDisk",
            "target": 3000,
            "points": len(pts),
            "seconds": dt,
            "points_per_s": len(pts) / dt,
            "theta": len(pts) * math.pi * r * r / 4,
            "rel_radius": r / math.sqrt(2 / (math.sqrt(3) * len(pts))),
            "min_dist_over_r": float("nan"),
            "max_gap_over_r": float("nan"),
        }
    )
    print("## Poisson-disk generators (`bench_poisson.py`)\n")
    print("\n".join(environment_lines()))
    print("- periodic unit square, best wall time of 3 runs (1 for the slow methods), single process\n")
    print(
        md_table(
            ["method", "target N", "N", "s", "points/s", "θ = Nπr²/4", "r/r_hex", "min d / r", "max gap / r"],
            [
                [
                    x["method"],
                    x["target"],
                    x["points"],
                    x["seconds"],
                    x["points_per_s"],
                    x["theta"],
                    x["rel_radius"],
                    x["min_dist_over_r"],
                    x["max_gap_over_r"],
                ]
                for x in rows
            ],
        )
    )
    out = HERE / "out"
    out.mkdir(exist_ok=True)
    (out / "bench_poisson.json").write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
