"""Issue 15, rows 1–4: the capture of a zone plate against bare compiled and numpy references, and samples/s.

Every figure is a ratio (or a rate next to its reference) taken in one run, A and B interleaved, medians of
``--repeats`` (≥ 5) runs, so that background load on a shared machine inflates both sides alike.

* row 1 — zone plate 512² × 64 spp: ``service.capture`` (method monte_carlo) ÷ a bare numba ``prange`` kernel
  (2 threads) that draws its own uniform points (SplitMix64), evaluates sin(k r²) and accumulates per-photosite
  means (no replicates, no error): the cost of everything the service adds on top of the arithmetic;
  for random, jittered and sobol.  Goal ≤ 1.2.
* row 2 — the same capture ÷ bare numpy ``sin`` of 512² × 64 points (1 thread): how far the capture is from
  numpy's own speed.
* rows 3, 4 — samples per second of ``service.capture`` at 512² and 2048² × 16 spp for every sampler, the
  compiled kernels (``compiled_kernels`` true, the default) and the numpy reference path (false) interleaved,
  with their ratio.  Goal ≥ 60 M samples/s for every sampler on 2 cores.

Usage: python benchmarks/bench_perf_kernels.py [--repeats 5] [--quick]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import _common  # noqa: F401  (puts the repository root on sys.path)
import numba
import numpy as np
from _common import LoadMonitor, environment_lines, load_line, md_table

from service import capture
from service.engine import kernels
from service.engine.limits import Limits
from service.engine.samplers import SAMPLER_NAMES

PITCH = 5e-6
K = 3e9


def request(side: int, spp: int, sampler: str) -> dict:
    return {
        "scene": {"kind": "zone_plate", "k": K, "amplitude": 1.0, "offset": 0.0},
        "sensor": {"kind": "ccd", "rows": side, "columns": side, "pitch_m": PITCH, "fill_factor": 1.0},
        "sampling": {"sampler": sampler, "samples_per_pixel": spp, "seed": 1, "method": "monte_carlo"},
        "output_quantity": "filtered_radiance",
    }


@numba.njit(parallel=True, cache=True)
def bare_kernel(side: int, spp: int, pitch: float, k: float, out: np.ndarray) -> None:  # pragma: no cover
    """Per-photosite mean of sin(k r²) at spp uniform points (SplitMix64 per photosite): the arithmetic alone."""
    half = 0.5 * (side - 1)
    for i in numba.prange(side * side):
        r = i // side
        c = i - r * side
        xc = (c - half) * pitch
        yc = (half - r) * pitch
        z = np.uint64(i) * np.uint64(0x9E3779B97F4A7C15)
        acc = 0.0
        for _ in range(spp):
            z += np.uint64(0x9E3779B97F4A7C15)
            a = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
            a = (a ^ (a >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
            a ^= a >> np.uint64(31)
            ux = float(a >> np.uint64(11)) * (1.0 / 9007199254740992.0)
            uy = float(a & np.uint64(0x1FFFFFFFFFFFFF)) * (1.0 / 9007199254740992.0)
            x = xc + (ux - 0.5) * pitch
            y = yc + (0.5 - uy) * pitch
            acc += math.sin(k * (x * x + y * y))
        out[i] = acc / spp


def numpy_sin_points(side: int, spp: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    i = np.arange(side * side)
    r, c = np.divmod(i, side)
    half = 0.5 * (side - 1)
    x = ((c - half) * PITCH)[:, None] + (rng.random((side * side, spp)) - 0.5) * PITCH
    y = ((half - r) * PITCH)[:, None] + (0.5 - rng.random((side * side, spp))) * PITCH
    return x, y


def timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def interleaved(fns: dict[str, object], repeats: int) -> dict[str, float]:
    """Median wall time of each function, the functions run in turn, ``repeats`` rounds."""
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            times[name].append(timed(fn))
    return {k: statistics.median(v) for k, v in times.items()}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="rows 3–4 for random, jittered, sobol only; no 2048²")
    args = ap.parse_args()
    reps = max(5, args.repeats)
    t0 = time.perf_counter()
    monitor = LoadMonitor()
    warm = kernels.warm_up()
    print("\n".join(environment_lines()))
    print(f"- numba {numba.__version__}, threading layer {numba.threading_layer()}, {numba.get_num_threads()} threads")
    print(f"- kernel warm-up (compile or load from cache) {warm:.2f} s")
    fast, ref = Limits(), Limits(compiled_kernels=False)

    side, spp = 512, 64
    out = np.empty(side * side)
    bare_kernel(4, 4, PITCH, K, np.empty(16))
    numba.set_num_threads(2)
    x, y = numpy_sin_points(side, spp)
    rows1 = []
    for sampler in ("random", "jittered", "sobol"):
        capture(request(8, spp, sampler), fast)
        med = interleaved(
            {
                "capture": lambda s=sampler: capture(request(side, spp, s), fast),
                "reference capture": lambda s=sampler: capture(request(side, spp, s), ref),
                "bare kernel": lambda: bare_kernel(side, spp, PITCH, K, out),
                "numpy sin": lambda: np.sin(K * (x * x + y * y)),
            },
            reps,
        )
        rows1.append(
            [
                sampler,
                med["capture"],
                med["bare kernel"],
                med["capture"] / med["bare kernel"],
                med["reference capture"] / med["bare kernel"],
                med["numpy sin"],
                med["capture"] / med["numpy sin"],
            ]
        )
    print(f"\n## Zone plate {side}² × {spp} spp: capture ÷ bare references (medians of {reps} interleaved runs)\n")
    print(
        md_table(
            [
                "sampler",
                "capture s",
                "bare numba s",
                "capture ÷ bare numba (goal ≤ 1.2)",
                "numpy path ÷ bare numba (before)",
                "numpy sin s",
                "capture ÷ numpy sin",
            ],
            rows1,
        )
    )

    samplers = ("random", "jittered", "sobol") if args.quick else SAMPLER_NAMES
    for side in (512,) if args.quick else (512, 2048):
        spp = 16
        n = side * side * spp
        limits_f = Limits(max_samples=max(2**27, n))
        limits_r = Limits(max_samples=max(2**27, n), compiled_kernels=False)
        rows = []
        for sampler in samplers:
            med = interleaved(
                {
                    "kernel": lambda s=sampler: capture(request(side, spp, s), limits_f),
                    "numpy": lambda s=sampler: capture(request(side, spp, s), limits_r),
                },
                reps if side <= 512 else max(5, reps // 2 + 2),
            )
            rows.append([sampler, n / med["kernel"] / 1e6, n / med["numpy"] / 1e6, med["numpy"] / med["kernel"]])
        print(f"\n## Samples per second, {side}² × {spp} spp, service.capture ({numba.get_num_threads()} threads)\n")
        print(md_table(["sampler", "kernels M/s (goal ≥ 60)", "numpy path M/s (before)", "speed-up"], rows))
    print("\n" + load_line(None, monitor.foreign_cores()))
    print(f"(total {time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
