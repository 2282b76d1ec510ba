"""Time to RMSE 1e-3 on a 128² zone plate crossing Nyquist: the service's samplers against a naive numpy
uniform-random supersampler, with the service's error bars checked against the true error.

The scene: L = sin(k r²), k = 2·10⁹ rad/m², 128 × 128 box photosites of pitch 5 µm (fill factor 1), so the local
frequency k·r/π passes the sensor's Nyquist frequency 1/(2·pitch) at r = 157 µm, half-way to the edge, and
reaches 2× Nyquist at the edges.  Truth: the exact box mean in Fresnel integrals (``ZonePlate.box_mean``).
RMSE is over all photosites, in units of the amplitude.

* naive — numpy, one thread: N uniform points per photosite (``Generator.random``), ``np.sin``, the mean;
  its RMSE is σ/√N exactly (independent samples), so its time to RMSE 1e-3 is the measured time at N₀ times
  (RMSE(N₀)/1e-3)², N₀ = 256 (the extrapolation the ratio relies on: it is checked at N₀/4 in the same run).
* service — ``service.capture`` (method monte_carlo, the compiled kernel, its pooled error model): for each
  sampler the smallest samples per photosite of 16·2^j reaching RMSE ≤ 1e-3 (seed 1), timed there; and the
  spp where RMSE = 1e-3 interpolated log-log between the last two ladder points, its time scaled from the
  measured one in proportion to the samples (both ratios are printed: the ladder's 2× steps overshoot).
* error bars — at that spp, over 4 seeds: the fraction of photosites with |mean − truth| ≤ 2·std_error
  against Student's t promise at the reported degrees of freedom (median dof), and √mean(se²)/RMSE.

Every time is the median of ``--repeats`` (≥ 5) runs, naive and service interleaved in one run, so that
background load inflates both alike; the ratio is the figure.

Usage: python benchmarks/bench_perf_rmse.py [--repeats 5] [--samplers owen_sobol,sobol,...]
"""

from __future__ import annotations

import argparse
import statistics
import time

import _common  # noqa: F401  (puts the repository root on sys.path)
import numpy as np
from _common import LoadMonitor, environment_lines, load_line, md_table
from scipy import stats

from service import capture
from service.engine import kernels
from service.engine.limits import Limits
from service.engine.scenes import ZonePlate

SIDE = 128
PITCH = 5e-6
K = 2e9
TARGET = 1e-3
N0 = 256


def truth() -> np.ndarray:
    i = np.arange(SIDE * SIDE)
    r, c = np.divmod(i, SIDE)
    half = 0.5 * (SIDE - 1)
    xc, yc = (c - half) * PITCH, (half - r) * PITCH
    h = 0.5 * PITCH
    return ZonePlate(K).box_mean(xc - h, xc + h, yc - h, yc + h)


def naive(n: int, seed: int = 0) -> np.ndarray:
    """Uniform random supersampling in numpy: n points per photosite, in chunks of about 2¹⁶ samples (they
    stay in cache; fresh multi-megabyte temporaries would spend the time in page faults)."""
    rng = np.random.default_rng(seed)
    i = np.arange(SIDE * SIDE)
    r, c = np.divmod(i, SIDE)
    half = 0.5 * (SIDE - 1)
    xc, yc = (c - half) * PITCH, (half - r) * PITCH
    out = np.empty(SIDE * SIDE)
    rows = max(1, (1 << 16) // n)
    for a in range(0, SIDE * SIDE, rows):
        b = min(SIDE * SIDE, a + rows)
        x = xc[a:b, None] + (rng.random((b - a, n)) - 0.5) * PITCH
        y = yc[a:b, None] + (0.5 - rng.random((b - a, n))) * PITCH
        out[a:b] = np.sin(K * (x * x + y * y)).mean(axis=1)
    return out


def request(sampler: str, spp: int, seed: int = 1) -> dict:
    return {
        "scene": {"kind": "zone_plate", "k": K, "amplitude": 1.0, "offset": 0.0},
        "sensor": {"kind": "ccd", "rows": SIDE, "columns": SIDE, "pitch_m": PITCH, "fill_factor": 1.0},
        "sampling": {"sampler": sampler, "samples_per_pixel": spp, "seed": seed, "method": "monte_carlo"},
        "output_quantity": "filtered_radiance",
    }


def rmse(est: np.ndarray, ref: np.ndarray) -> float:
    return float(np.sqrt(np.mean((np.asarray(est, dtype=np.float64).reshape(-1) - ref) ** 2)))


def timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--samplers", default="owen_sobol,sobol,halton,multijittered,jittered,poisson_disk,grid")
    ap.add_argument("--max-spp", type=int, default=16384)
    args = ap.parse_args()
    reps = max(5, args.repeats)
    t_start = time.perf_counter()
    monitor = LoadMonitor()
    warm = kernels.warm_up()
    print("\n".join(environment_lines()))
    print(f"- kernel warm-up {warm:.2f} s")
    ref = truth()
    limits = Limits(max_samples=1 << 31, max_samples_per_pixel=1 << 16)

    # naive: RMSE at N0 and N0/4 (checks the 1/√N law the extrapolation uses)
    r0 = statistics.median(rmse(naive(N0, s), ref) for s in range(3))
    r4 = statistics.median(rmse(naive(N0 // 4, s), ref) for s in range(3))
    print(f"\nnaive RMSE: {r4:.4g} at {N0 // 4} spp, {r0:.4g} at {N0} spp (ratio {r4 / r0:.3f}; 1/√N predicts 2)")
    scale = (r0 / TARGET) ** 2  # time multiplier from N0 to the target

    # each sampler's spp to reach the target (seed 1)
    chosen: dict[str, tuple[int, float]] = {}
    needed: dict[str, float] = {}  # spp where RMSE = target, log-log between the ladder's last two points
    for sampler in args.samplers.split(","):
        spp, prev = 16, None
        while spp <= args.max_spp:
            err = rmse(capture(request(sampler, spp), limits).mean, ref)
            if err <= TARGET:
                chosen[sampler] = (spp, err)
                if prev is not None and prev > err:
                    slope = np.log(prev / err) / np.log(2.0)
                    needed[sampler] = spp / 2 * (prev / TARGET) ** (1.0 / slope)
                else:
                    needed[sampler] = float(spp)
                break
            prev = err
            spp *= 2
        if sampler not in chosen:
            print(f"{sampler}: RMSE {err:.3g} > {TARGET} at {args.max_spp} spp (not reached)")

    # interleaved timings: the naive supersampler at N0 and each sampler's capture at its spp
    fns = {"naive": lambda: naive(N0)}
    for sampler, (spp, _) in chosen.items():
        fns[sampler] = lambda s=sampler, n=spp: capture(request(s, n), limits)
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(reps):
        for name, fn in fns.items():
            times[name].append(timed(fn))
    med = {k: statistics.median(v) for k, v in times.items()}
    t_naive = med["naive"] * scale
    print(
        f"naive at {N0} spp: {med['naive']:.3f} s → to RMSE {TARGET:g}: {t_naive:.1f} s "
        f"({N0 * scale:.3g} spp, extrapolated by (RMSE/target)²)"
    )

    rows = []
    for sampler, (spp, err) in chosen.items():
        cover = ratio = dofm = promise = float("nan")
        if sampler != "grid":  # the grid has no statistical error (std_error null)
            inside, se2, e2, dofs = [], [], [], []
            for seed in range(1, 5):
                res = capture(request(sampler, spp, seed), limits)
                e = np.asarray(res.mean, dtype=np.float64).reshape(-1) - ref
                se = np.asarray(res.std_error, dtype=np.float64).reshape(-1)
                inside.append(np.abs(e) <= 2 * se)
                se2.append(se * se)
                e2.append(e * e)
                dofs.append(res.plan["error_degrees_of_freedom"]["median"])
            cover = float(np.mean(inside))
            ratio = float(np.sqrt(np.mean(se2) / np.mean(e2)))
            dofm = float(np.median(dofs))
            promise = float(2 * stats.t.cdf(2.0, dofm) - 1)
        t_star = med[sampler] * needed[sampler] / spp  # time ∝ samples, to the interpolated spp
        common = [sampler, spp, err, med[sampler], t_naive / med[sampler], needed[sampler], t_naive / t_star]
        rows.append(common + ([cover, promise, ratio] if sampler != "grid" else ["— (no error bars)", "—", "—"]))
    print(f"\n## Time to RMSE {TARGET:g}, {SIDE}² zone plate k = {K:g} rad/m² (medians of {reps} interleaved runs)\n")
    print(
        md_table(
            [
                "sampler",
                "spp",
                "RMSE",
                "capture s",
                "naive ÷ capture at spp",
                "spp for RMSE 1e-3 (interp.)",
                "naive ÷ capture at that spp (goal ≥ 1000)",
                "coverage ±2 se",
                "t promise",
                "rms se / RMSE",
            ],
            rows,
        )
    )
    print("\n" + load_line(None, monitor.foreign_cores()))
    print(f"(total {time.perf_counter() - t_start:.0f} s)")


if __name__ == "__main__":
    main()
