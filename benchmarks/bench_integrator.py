"""Integrator speed against error on a 512 × 512 zone plate, for every sampler.

For each case (smooth: local frequency below Nyquist everywhere; aliased: k = 3e9 rad/m²,
the spec's default) and each sampler at 4, 16, 64, 256 samples per pixel (default replicates,
``sampler.default_replicates(n)``), it reports:

* best-of-3 wall time of ``service.engine.integrator.integrate`` and the first (cold-cache) call,
* samples per second,
* the true RMSE against the exact box integral (``ZonePlate.box_mean`` over each pixel),
* the reported error sqrt(mean(std_error²)) and its ratio to the true RMSE,
* calibration: the fraction of pixels with |err| < 2·std_error, next to what Student's t
  with replicates − 1 degrees of freedom predicts (2·t.cdf(2, df) − 1),

then the log-log convergence slope of RMSE (and of the reported error) against N, and the
headline check: 64 spp on 512 × 512 in under 1 s (≥ 20 M samples/s).

Usage: python benchmarks/bench_integrator.py [--quick]
"""

from __future__ import annotations

import argparse
import math
import time

import _common  # noqa: F401  (puts the repository root on sys.path)
import numpy as np
from _common import (
    CLEAN_LOAD,
    LoadMonitor,
    environment_lines,
    load_line,
    md_table,
    timed_clean,
    wait_for_quiet,
    write_section,
)
from scipy import stats

from service import app as engine
from service.engine.integrator import integrate
from service.engine.limits import Limits
from service.engine.photosites import BoxAperture, GridPhotosites
from service.engine.samplers import SAMPLER_NAMES, make_sampler
from service.engine.scenes import ZonePlate

SIDE = 512
PITCH = 5e-6
SPP = (4, 16, 64, 256)
REPEATS = 3
MAX_SECONDS_FOR_256 = 15.0
SEED = 1
HEADLINE_SPP = 64
HEADLINE_S = 1.0
HEADLINE_RATE = 20e6
BUDGET_S = 300.0  # after this, no more retries of timings taken under background load
REQUIRED = ("grid", "random", "jittered", "poisson_disk", "sobol")  # the brief's samplers, always first


def sampler_list() -> list[str]:
    """The required samplers that exist, then any others the service offers (marked 'extra')."""
    return [n for n in REQUIRED if n in SAMPLER_NAMES] + [n for n in SAMPLER_NAMES if n not in REQUIRED]


def photosites() -> GridPhotosites:
    side = PITCH * math.sqrt(1.0)  # fill factor 1
    return GridPhotosites(SIDE, SIDE, PITCH, PITCH, BoxAperture(side, side))


def cases(sites: GridPhotosites):
    hx, hy = sites.extent_m()
    r_max = math.hypot(hx, hy)  # corner radius
    nyquist = 1.0 / (2.0 * PITCH)  # cycles/m
    k_nyq = math.pi * nyquist / r_max  # k with k·r_max/π = Nyquist
    k_smooth = 1.5e8
    assert k_smooth * r_max / math.pi < nyquist
    return (
        r_max,
        nyquist,
        [
            ("smooth", k_smooth, k_smooth / k_nyq),
            ("aliased", 3e9, 3e9 / k_nyq),
        ],
    )


def exact_means(scene: ZonePlate, sites: GridPhotosites) -> np.ndarray:
    x, y = sites.centres(0, sites.count)
    hx, hy = sites.aperture.bounds()
    return scene.box_mean(x - hx, x + hx, y - hy, y + hy)


def check_truth(scene: ZonePlate, sites: GridPhotosites, n: int = 4000) -> float:
    """Largest |box_mean − independent quadrature| over a few pixels (centre, edges, corner).

    The zone plate is separable: mean of sin(k(x²+y²)) over a box = Im(Ex·Ey) with Ex the mean of
    exp(i k x²) over the box's x range, here by an n-point midpoint rule per axis (error ~ 1e-7 at
    k = 3e9 and n = 4000, far below any Monte Carlo error in the table).
    """
    hx, hy = sites.aperture.bounds()
    t = (np.arange(n) + 0.5) / n - 0.5
    picks = [
        0,
        sites.columns - 1,
        sites.count // 2 + sites.columns // 2,
        sites.count - 1,
        (sites.rows // 2) * sites.columns + sites.columns - 1,
        sites.count // 3 + 7,
    ]
    worst = 0.0
    for i in picks:
        x, y = sites.centres(i, 1)
        ex = np.exp(1j * scene.k * (x[0] + t * 2 * hx) ** 2).mean()
        ey = np.exp(1j * scene.k * (y[0] + t * 2 * hy) ** 2).mean()
        ref = scene.offset + scene.amplitude * np.imag(ex * ey)
        got = float(scene.box_mean(x - hx, x + hx, y - hy, y + hy)[0])
        worst = max(worst, abs(got - ref))
    return worst


def expected_coverage(df: int) -> float:
    return float(2.0 * stats.t.cdf(2.0, df) - 1.0) if df >= 1 else math.nan


def run_one(scene, sites, sampler, n, truth, deadline):
    R = sampler.default_replicates(n)

    def job():
        return integrate(scene, sites, sampler, n, R, SEED)

    # one cold call first (caches: Poisson-disk pattern, Sobol base), then best of REPEATS clean runs
    t0 = time.perf_counter()
    est = job()
    first = time.perf_counter() - t0
    if first > MAX_SECONDS_FOR_256:  # too slow to repeat
        best, load, clean = first, None, 0
    else:
        best, _, load, clean, est = timed_clean(job, repeats=REPEATS, deadline=deadline)
    err = est.mean - truth
    se = est.std_error
    rmse = float(np.sqrt(np.mean(err * err)))
    se_rms = float(np.sqrt(np.mean(se * se)))
    cover = float(np.mean(np.abs(err) < 2.0 * se))
    return dict(
        R=R,
        best=best,
        first=first,
        rate=sites.count * n / best,
        rmse=rmse,
        se_rms=se_rms,
        ratio=se_rms / rmse if rmse > 0 else math.nan,
        cover=cover,
        expected=expected_coverage(R - 1),
        bias=float(np.mean(err)),
        bg=load,
        clean=clean,
    )


def capture_time(k: float, sampler: str, n: int, deadline) -> tuple[float, float | None]:
    """Total wall time of engine.capture (validation, planning, integrate) for the same job."""
    req = {
        "scene": {"kind": "zone_plate", "k": k, "amplitude": 1.0, "offset": 0.0},
        "sensor": {"kind": "ccd", "rows": SIDE, "columns": SIDE, "pitch_m": PITCH, "fill_factor": 1.0},
        # method monte_carlo: the planner would otherwise use the zone plate's closed form (no samples)
        "sampling": {"sampler": sampler, "samples_per_pixel": n, "seed": SEED, "method": "monte_carlo"},
        "output_quantity": "filtered_radiance",
    }
    best, _, load, _, res = timed_clean(lambda: engine.capture(req, Limits()), repeats=REPEATS, deadline=deadline)
    used = res.plan.get("samples_used", {}).get("total") if isinstance(res.plan.get("samples_used"), dict) else None
    if used is not None and used != SIDE * SIDE * n:
        raise RuntimeError(f"capture used {used} samples, expected {SIDE * SIDE * n}: plan {res.plan}")
    return best, load


def slope(ns, values) -> float:
    ns, values = np.asarray(ns, float), np.asarray(values, float)
    ok = values > 0
    if ok.sum() < 2:
        return math.nan
    return float(np.polyfit(np.log(ns[ok]), np.log(values[ok]), 1)[0])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="only 4 and 16 spp (smoke test)")
    args = ap.parse_args()
    spp_list = SPP[:2] if args.quick else SPP

    sites = photosites()
    r_max, nyquist, case_list = cases(sites)
    lim = Limits()
    env = environment_lines()
    print("\n".join(env))
    quiet = wait_for_quiet()
    mon = LoadMonitor()
    deadline = time.time() + BUDGET_S

    rows, results, errors, truth_checks = [], {}, [], []
    for case, k, frac_nyq in case_list:
        scene = ZonePlate(k=k, amplitude=1.0, offset=0.0)
        t0 = time.perf_counter()
        truth = exact_means(scene, sites)
        t_exact = time.perf_counter() - t0
        truth_checks.append((case, check_truth(scene, sites)))
        print(
            f"\n{case}: k = {k:.3g} rad/m², corner frequency {k * r_max / math.pi:.4g} cycles/m = "
            f"{frac_nyq:.3g} × Nyquist; exact box means in {t_exact:.3f} s",
            flush=True,
        )
        for name in sampler_list():
            sampler = make_sampler(name)
            prev_best = None
            for n in spp_list:
                if n == 256 and prev_best is not None and prev_best * 4 > MAX_SECONDS_FOR_256:
                    print(f"  {name} {n}: skipped (expected > {MAX_SECONDS_FOR_256} s)")
                    continue
                tag = name + (" †" if sampler.deterministic else "") + ("" if name in REQUIRED else " (extra)")
                try:
                    r = run_one(scene, sites, sampler, n, truth, deadline)
                except Exception as exc:  # the engine is edited concurrently: report, do not stop
                    print(f"  {name} {n}: FAILED {type(exc).__name__}: {exc}", flush=True)
                    rows.append([case, tag, n, "–", f"FAILED: {type(exc).__name__}"] + ["–"] * 9)
                    errors.append(f"{case}/{name}/{n}: {type(exc).__name__}: {exc}")
                    continue
                prev_best = r["best"]
                results[(case, name, n)] = r
                rows.append(
                    [
                        case,
                        tag,
                        n,
                        r["R"],
                        r["best"],
                        r["first"],
                        r["rate"] / 1e6,
                        r["rmse"],
                        r["se_rms"],
                        r["ratio"],
                        r["cover"],
                        r["expected"],
                        r["bg"],
                        r["clean"],
                    ]
                )
                print(
                    f"  {name:12s} n={n:4d} R={r['R']:3d} best {r['best']:.3f} s  first {r['first']:.3f} s  "
                    f"{r['rate'] / 1e6:6.1f} M/s  rmse {r['rmse']:.3e}  se {r['se_rms']:.3e}  "
                    f"se/rmse {r['ratio']:.3f}  cover {r['cover']:.4f} (t: {r['expected']:.4f})  "
                    f"bias {r['bias']:+.2e}  bg {r['bg']}  clean {r['clean']}",
                    flush=True,
                )

    header = [
        "case",
        "sampler",
        "spp",
        "R",
        "best clean s",
        "1st call s",
        "M samples/s",
        "true RMSE",
        "reported se (rms)",
        "se/RMSE",
        "frac abs(err)<2se",
        "expected (t, R−1 df)",
        "bg load",
        "clean runs",
    ]
    table1 = md_table(header, rows)

    # convergence slopes
    srows = []
    for name in sampler_list():
        row = [name]
        for case, _, _ in case_list:
            ns = [n for n in spp_list if (case, name, n) in results]
            row.append(slope(ns, [results[(case, name, n)]["rmse"] for n in ns]))
            row.append(slope(ns, [results[(case, name, n)]["se_rms"] for n in ns]))
        srows.append(row)
    table2 = md_table(
        [
            "sampler",
            "smooth: RMSE slope",
            "smooth: reported-se slope",
            "aliased: RMSE slope",
            "aliased: reported-se slope",
        ],
        srows,
    )

    # headline
    hrows = []
    if HEADLINE_SPP in spp_list:
        for case, k, _ in case_list:
            for name in sampler_list():
                r = results.get((case, name, HEADLINE_SPP))
                if r is None:
                    hrows.append([case, name, "–", "–", "–", "not measured"])
                    continue
                try:
                    cap, cap_load = capture_time(k, name, HEADLINE_SPP, deadline)
                except Exception as exc:
                    cap, cap_load = f"FAILED: {type(exc).__name__}", None
                    errors.append(f"capture {case}/{name}: {type(exc).__name__}: {exc}")
                met = r["best"] < HEADLINE_S and r["rate"] >= HEADLINE_RATE
                verdict = "met" if met else "MISSED"
                if not met and r["bg"] is not None and r["bg"] >= CLEAN_LOAD:
                    verdict += f" (timed under {r['bg']:.2f} cores of background load)"
                hrows.append([case, name, r["best"], r["rate"] / 1e6, r["bg"], cap, cap_load, verdict])
    table3 = (
        md_table(
            [
                "case",
                "sampler",
                "integrate s",
                "M samples/s",
                "bg load",
                "engine.capture total s",
                "bg load (capture)",
                "target < 1 s and ≥ 20 M/s",
            ],
            hrows,
        )
        if hrows
        else "(skipped with --quick)"
    )

    during = mon.foreign_cores()
    k_s, k_a = case_list[0][1], case_list[1][1]
    body = "\n".join(
        [
            "## Integrator: speed against error (`bench_integrator.py`)",
            "",
            *env,
            load_line(quiet, during),
            f"- job: zone plate sin(k(x²+y²)) (offset 0, amplitude 1) on a {SIDE}×{SIDE} CCD grid, pitch "
            f"{PITCH * 1e6:g} µm, fill factor 1, seed {SEED}; `integrate` with Limits() defaults "
            f"(tile_samples {lim.tile_samples}, {lim.workers} worker threads) and the default replicates R",
            f"- smooth: k = {k_s:.3g} rad/m², corner frequency k·r_max/π = {k_s * r_max / math.pi:.4g} cycles/m = "
            f"{case_list[0][2]:.3g} × Nyquist ({nyquist:.3g} cycles/m, r_max = {r_max * 1e3:.4g} mm)",
            f"- aliased: k = {k_a:.3g} rad/m², corner frequency {k_a * r_max / math.pi:.4g} cycles/m = "
            f"{case_list[1][2]:.3g} × Nyquist",
            "- exact box means cross-checked against an independent separable 4000-point-per-axis quadrature at 6 "
            "pixels (centre, edges, corners): max abs difference " + ", ".join(f"{c} {d:.1e}" for c, d in truth_checks),
            "- true RMSE: against `ZonePlate.box_mean` (Fresnel integrals) over each pixel; reported se (rms) = "
            "sqrt(mean(std_error²)); se/RMSE = 1 is a calibrated error estimate",
            "- calibration: fraction of pixels with abs(err) < 2·std_error; expected 2·t.cdf(2, R−1) − 1 "
            "(random: R = n, so df = n − 1, close to the normal's 0.9545 for large n)",
            "- † grid is deterministic: its std_error is the spread of interleaved sub-grid means, documented as an "
            "error indication, not a statistical error, so the t expectation is only a reference",
            "- samplers: the five required (grid, random, jittered, poisson_disk, sobol) and, marked (extra), any "
            "others in `service.engine.samplers.SAMPLER_NAMES` at run time",
            f'- timing: one cold call ("1st call"), then repeated until {REPEATS} runs were timed with under '
            f"{CLEAN_LOAD} cores of background load (at most 6 runs, waiting for quiet in between, no retries after "
            f"{BUDGET_S:.0f} s); best of the clean runs (or of all, if none was clean). bg load: cores used by other "
            "processes during the reported run; clean runs: how many runs were clean",
            "- 1st call includes building cached patterns (Poisson-disk dart throwing, scrambled Sobol base) when not "
            "yet cached in the process",
            "",
            table1,
            "",
            "Convergence: least-squares slope of log RMSE (and log reported se) against log N over the spp values "
            "above (random: −0.5 expected; jittered and grid: about −1 for smooth integrands in 2-D).",
            "",
            table2,
            "",
            f"Headline: {SIDE}×{SIDE} zone plate at {HEADLINE_SPP} spp in under {HEADLINE_S:g} s (≥ "
            f"{HEADLINE_RATE / 1e6:g} M samples/s). `integrate` is the best clean run as above; `engine.capture` (validation, "
            "planning, integrate, reshape; sampling.method = monte_carlo, since the default planner would use the "
            "closed-form box integral and draw no samples) timed the same way.",
            "",
            table3,
            *([""] + ["Errors:"] + [f"- {e}" for e in errors] if errors else []),
        ]
    )
    print()
    print(body)
    write_section("integrator", body)


if __name__ == "__main__":
    main()
