"""Calibration of the per-photosite standard error: sampler × spp × scene.

For every randomised sampler, N = 16, 64, 256 samples per pixel, the sampler's default replicates,
``method = monte_carlo`` and 4 seeds (``service.app.capture``), on 5 µm photosites (fill factor 1):

* slanted edges at 2°, 5°, 12°, 30° and 45° with sub-photosite offsets (contrast 0.5; edge photosites);
* checkerboards of 3.7 µm squares, 5 µm squares offset by (1.3, 0.7) µm, 11 µm squares offset by
  (2.0, −3.1) µm (the photosites an edge crosses);
* an aliased zone plate sin(k r²), k = 3·10⁹ m⁻² (all photosites);
  — references: the scenes' exact box integrals;
* a CRT behind a shadow mask as a scene (contact imaging, frame average; every photosite whose reference is
  not flat), a thin lens defocused edge (f = 50 mm f/2.8 focused at 1 m, edge at 0.99 m: a 10 µm blur disk;
  photosites in the blur) and the Cornell box (Mitsuba 3, pinhole; every photosite)
  — references: the same capture at a high sample count (owen_sobol; its RMS std_error is in the table, ≪ the
  cases' errors).

It measures true RMSE and the RMS of the reported std_error, and coverage — the fraction of photosites
with |error| ≤ 2·std_error and ≤ 4·std_error — next to what Student's t with the reported per-photosite
degrees of freedom promises, and the fraction with std_error 0 and a non-zero error.  The "own" columns
are the previous error model, each photosite's own replicate spread (t with R − 1 dof), on the same samples
(``integrate(..., neighbour_sum=None)``; analytic contact scenes only).

Writes benchmarks/CALIBRATION.md.

Usage: python benchmarks/bench_calibration.py [--quick] [--only SUBSTRING] [--part analytic|referenced] [--cost]
(--quick: 16 and 64 spp, 2 seeds, the fast development subset; --cost: only the error model's time, with and
without its similarity pass, in one interleaved run)
"""

from __future__ import annotations

import argparse
import time

import _common  # noqa: F401
import numpy as np
from _common import HERE, environment_lines, md_table
from scipy import stats

from service import app as engine
from service.engine.integrator import integrate, pooled_error
from service.engine.photosites import BoxAperture, GridPhotosites
from service.engine.pooling import GridNeighbourSum
from service.engine.samplers import SAMPLER_NAMES, make_sampler
from service.engine.scenes import Checkerboard, SlantedEdge, ZonePlate

PITCH = 5e-6
RANDOMISED = [n for n in SAMPLER_NAMES if n != "grid"]
TOLERANCE = 0.03  # the target: coverage within 0.03 of the promise


def _edge(angle, centre, rows, cols):
    scene = SlantedEdge(angle_deg=angle, contrast=0.5, center_m=centre)
    spec = {"kind": "slanted_edge", "angle_deg": angle, "contrast": 0.5, "center_m": list(centre), "mean_radiance": 1.0}
    return (f"slanted edge {angle:g}°", {"scene": spec}, scene, (rows, cols), (scene.low, scene.high))


def _checker(square, phase, rows, cols):
    scene = Checkerboard(square_m=square, low=0.25, high=4.0, phase_m=phase)
    spec = {"kind": "checkerboard", "square_m": square, "low": 0.25, "high": 4.0, "phase_m": list(phase)}
    return (f"checkerboard {square * 1e6:g} µm", {"scene": spec}, scene, (rows, cols), (0.25, 4.0))


def analytic_cases():
    return [
        _edge(2.0, (1.1e-6, -0.7e-6), 256, 32),
        _edge(5.0, (3e-7, -2e-7), 256, 32),
        _edge(12.0, (-1.7e-6, 0.9e-6), 96, 48),
        _edge(30.0, (0.4e-6, 2.3e-6), 64, 64),
        _edge(45.0, (2.1e-6, -1.3e-6), 64, 64),
        _checker(3.7e-6, (0.0, 0.0), 64, 64),
        _checker(5e-6, (1.3e-6, 0.7e-6), 48, 48),
        _checker(11e-6, (2.0e-6, -3.1e-6), 64, 64),
        (
            "zone plate k = 3e9",
            {"scene": {"kind": "zone_plate", "k": 3e9, "amplitude": 1.0, "offset": 0.0}},
            ZonePlate(k=3e9),
            (48, 48),
            None,
        ),
    ]


def referenced_cases(quick):
    """(label, request parts, (rows, cols), reference spp, mask rule)."""
    crt = {
        "scene": {
            "kind": "display",
            "display": {"kind": "crt", "mask": "shadow_mask", "pitch_m": 4e-5, "mask_pitch_m": 1.3e-5},
            "image": {"values": [[0, 255, 128, 255, 0, 64], [255, 64, 255, 0, 200, 255]] * 3},
            "temporal": "frame_average",
        },
        "sensor_extra": {},
    }
    lens = {
        "scene": {"kind": "slanted_edge", "angle_deg": 5.0, "contrast": 0.5, "center_m": [1e-5, 0.0]},
        "optics": {"kind": "thin_lens", "f_number": 2.8, "focus_distance_m": 1.0, "scene_distance_m": 0.99},
        "sensor_extra": {},
    }
    cornell = {
        "scene": {"kind": "mitsuba", "builtin": "cornell_box"},
        "camera": {"origin": [0, 0, 3.9], "target": [0, 0, 0], "up": [0, 1, 0]},
        "optics": {"kind": "pinhole", "focal_length_m": 4.4e-4, "f_number": 8},
        "sensor_extra": {"pitch_m": 1e-5},
    }
    out = [
        ("CRT shadow mask (display scene)", crt, (48, 48), 16384),
        ("thin lens, defocused edge", lens, (24, 48), 16384),
    ]
    return [*out, ("Cornell box (Mitsuba)", cornell, (32, 32), 4096 if quick else 16384)]


def _request(parts, rows, cols, sampler, spp, seed, replicates=None):
    body = {k: v for k, v in parts.items() if k != "sensor_extra"}
    body["sensor"] = {"kind": "ccd", "rows": rows, "columns": cols, "pitch_m": PITCH, "fill_factor": 1}
    body["sensor"].update(parts.get("sensor_extra", {}))
    body["sampling"] = {"sampler": sampler, "samples_per_pixel": spp, "seed": seed, "method": "monte_carlo"}
    if replicates is not None:
        body["sampling"]["replicates"] = replicates
    body["output_quantity"] = "filtered_radiance"
    return body


def exact_and_mask(scene, rows, cols, levels):
    sites = GridPhotosites(rows, cols, PITCH, PITCH, BoxAperture(PITCH, PITCH))
    xc, yc = sites.centres_at(np.arange(sites.count))
    h = PITCH / 2
    exact = scene.box_mean(xc - h, xc + h, yc - h, yc + h).reshape(rows, cols)
    if levels is None:
        mask = np.ones_like(exact, dtype=bool)
    else:
        lo, hi = levels
        tol = 1e-9 * (hi - lo)
        mask = (exact > lo + tol) & (exact < hi - tol)
    return sites, exact, mask


def _single_pattern(acc, parts, rows, cols, sampler, spp, seed, exact, mask):
    """The uncalibrated price reference: the same capture with ``replicates: 1`` (the full pattern, no error)."""
    r1 = engine.capture(_request(parts, rows, cols, sampler, spp, seed, replicates=1))
    acc["e1"].append((np.abs(r1.mean - exact)[mask]) ** 2)


def _accumulate(acc, r, exact, mask):
    err = np.abs(r.mean - exact)[mask]
    se = r.std_error[mask]
    nu = r.std_error_dof[mask]
    acc["e"].append(err**2)
    acc["se"].append(se**2)
    acc["c2"].append(err <= 2 * se)
    acc["c4"].append(err <= 4 * se)
    acc["p2"].append(2 * stats.t.cdf(2.0, nu) - 1)
    acc["p4"].append(2 * stats.t.cdf(4.0, nu) - 1)
    acc["z"].append((se == 0) & (err > 1e-12 * max(1.0, float(np.max(np.abs(exact))))))


def _row(label, sampler, spp, acc, extra):
    m = {k: float(np.mean(np.concatenate(v))) for k, v in acc.items() if v}
    ok = abs(m["c2"] - m["p2"]) <= TOLERANCE and abs(m["c4"] - m["p4"]) <= TOLERANCE
    own = (
        [f"{m['oc2']:.3f} / {m['op2']:.3f}", f"{m['oc4']:.3f} / {m['op4']:.3f}", f"{m['oz']:.3f}"]
        if "oc2" in m
        else ["–", "–", "–"]
    )
    return [
        label,
        sampler,
        spp,
        f"{np.sqrt(m['e1']):.4g}" if "e1" in m else "–",
        f"{np.sqrt(m['e']):.4g}",
        f"{np.sqrt(m['se']):.4g}",
        f"{m['c2']:.3f} / {m['p2']:.3f}",
        f"{m['c4']:.3f} / {m['p4']:.3f}",
        "yes" if ok else f"**no** ({m['c2'] - m['p2']:+.3f}, {m['c4'] - m['p4']:+.3f})",
        f"{m['z']:.3f}",
        *own,
        extra,
    ]


def run(spps, seeds, samplers, only, quick, part="all"):
    rows_out = []
    new = lambda: {k: [] for k in ("e1", "e", "se", "c2", "c4", "p2", "p4", "z", "oc2", "oc4", "op2", "op4", "oz")}  # noqa: E731
    for label, spec, scene, (rows, cols), levels in analytic_cases() if part != "referenced" else []:
        if only and only not in label:
            continue
        sites, exact, mask = exact_and_mask(scene, rows, cols, levels)
        for sampler in samplers:
            for spp in spps:
                acc = new()
                for seed in seeds:
                    r = engine.capture(_request(spec, rows, cols, sampler, spp, seed))
                    _accumulate(acc, r, exact, mask)
                    _single_pattern(acc, spec, rows, cols, sampler, spp, seed, exact, mask)
                    R = r.plan["replicates"]
                    own = integrate(scene, sites, make_sampler(sampler), spp, R, seed)
                    ose = own.std_error.reshape(rows, cols)[mask]
                    oerr = np.abs(own.mean.reshape(rows, cols) - exact)[mask]
                    acc["oc2"].append(oerr <= 2 * ose)
                    acc["oc4"].append(oerr <= 4 * ose)
                    acc["op2"].append(np.full(ose.shape, 2 * stats.t.cdf(2.0, R - 1) - 1))
                    acc["op4"].append(np.full(ose.shape, 2 * stats.t.cdf(4.0, R - 1) - 1))
                    acc["oz"].append((ose == 0) & (oerr > 1e-12))
                rows_out.append(_row(label, sampler, spp, acc, f"exact, {int(mask.sum())} photosites"))
                print(" | ".join(str(c) for c in rows_out[-1]), flush=True)
    for label, parts, (rows, cols), ref_spp in referenced_cases(quick) if part != "analytic" else []:
        if only and only not in label:
            continue
        t0 = time.perf_counter()
        ref = engine.capture(_request(parts, rows, cols, "owen_sobol", ref_spp, 987654))
        exact = ref.mean
        spread = float(np.max(exact) - np.min(exact))
        # photosites where the integrand is not flat: the reference is not within its own 4 SE of a plateau
        if label.startswith("Cornell"):
            mask = np.ones(exact.shape, dtype=bool)
        else:
            lo, hi = float(np.min(exact)), float(np.max(exact))
            mask = (exact > lo + 1e-3 * spread) & (exact < hi - 1e-3 * spread)
        ref_rms = float(np.sqrt(np.mean(ref.std_error[mask] ** 2)))
        print(f"reference {label}: {ref_spp} spp in {time.perf_counter() - t0:.0f} s, RMS se {ref_rms:.3g}")
        for sampler in samplers:
            for spp in spps:
                acc = new()
                for seed in seeds:
                    r = engine.capture(_request(parts, rows, cols, sampler, spp, seed))
                    _accumulate(acc, r, exact, mask)
                    _single_pattern(acc, parts, rows, cols, sampler, spp, seed, exact, mask)
                extra = f"{ref_spp}-spp reference (RMS se {ref_rms:.2g}), {int(mask.sum())} photosites"
                rows_out.append(_row(label, sampler, spp, acc, extra))
                print(" | ".join(str(c) for c in rows_out[-1]), flush=True)
    return rows_out


class _PlainGrid(GridNeighbourSum):
    """The grid neighbour sum without similarity sums: ``pooled_error`` then stops at the plain pool."""

    def _local(self, row0):
        return lambda a: self._sum_rows(a, row0)


def cost(sizes=(1024, 2048), reps=7):
    """Seconds of ``pooled_error`` with and without the similarity pass, interleaved in one process."""
    rng = np.random.default_rng(0)
    for n in sizes:
        count = n * n
        k = np.full(count, 4, dtype=np.int64)
        mean = rng.random(count)
        m2 = rng.random(count) * (rng.random(count) > 0.3)
        ssw = rng.random(count) * (m2 > 0)
        pools = {"plain": _PlainGrid(n, n), "similarity": GridNeighbourSum(n, n)}
        times = {name: [] for name in pools}
        pooled_error(mean, m2, ssw, k, 4, pools["similarity"])  # compile
        for _ in range(reps):
            for name, pool in pools.items():
                t0 = time.perf_counter()
                pooled_error(mean, m2, ssw, k, 4, pool)
                times[name].append(time.perf_counter() - t0)
        p, s = (float(np.median(times[x])) for x in ("plain", "similarity"))
        print(
            f"pooled_error {n}² photosites, 16 spp as 4 × 4: plain {p:.3f} s, with similarity {s:.3f} s, ratio {s / p:.2f}"
        )


HEADER = [
    "scene",
    "sampler",
    "spp",
    "replicates 1: true RMSE (no error)",
    "true RMSE",
    "RMS std_error",
    "±2SE coverage / promised",
    "±4SE coverage / promised",
    "within 0.03",
    "se = 0, err ≠ 0",
    "own: ±2SE / promised",
    "own: ±4SE / promised",
    "own: se = 0, err ≠ 0",
    "reference, photosites",
]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="16 and 64 spp, 2 seeds")
    ap.add_argument("--only", default="", help="only the scenes whose label contains this")
    ap.add_argument("--samplers", default=",".join(RANDOMISED))
    ap.add_argument("--part", choices=("all", "analytic", "referenced"), default="all")
    ap.add_argument("--out", default=str(HERE / "CALIBRATION.md"))
    ap.add_argument("--cost", action="store_true", help="only time pooled_error with and without the similarity pass")
    args = ap.parse_args()
    if args.cost:
        cost()
        return
    spps = (16, 64) if args.quick else (16, 64, 256)
    seeds = range(2) if args.quick else range(4)
    t0 = time.perf_counter()
    rows = run(spps, seeds, args.samplers.split(","), args.only, args.quick, args.part)
    misses = [r for r in rows if r[8] != "yes"]
    text = "\n".join(
        [
            "# Calibration of std_error",
            "",
            "Written by `benchmarks/bench_calibration.py`"
            + (" (--quick)" if args.quick else "")
            + f" in {time.perf_counter() - t0:.0f} s. "
            f"Seeds per case: {len(seeds)}. Coverage is the fraction of the photosites named in the last column "
            "with |error| ≤ k·std_error; 'promised' is the mean over them of P(|t_ν| ≤ k) at the reported "
            "degrees of freedom ν; 'within 0.03' says whether both coverages are within 0.03 of their promise "
            "(else by how much they differ). 'own' is the previous error model (each photosite's own replicates, "
            "t with R − 1 dof) on the same samples, for the analytic contact scenes. 'replicates 1' is the "
            "uncalibrated price reference: the same capture with `replicates: 1` (one full pattern of N points, "
            "no error estimate) — its true RMSE beside the calibrated capture's.",
            "",
            "Error model measured (service/engine/integrator.py, `pooled_error`): each photosite's replicate "
            "variance pooled over its 5 × 5 same-class neighbourhood, std_error² = max(A/k, min(P/k, B)): P "
            "weights the neighbours by their sample variances s_j² (an empirical-Bayes moderated variance, Smyth "
            "2004), A by s_j²·min(1, (c_N s_i²/s_j²)²) (non-local-means similarity weights, Buades et al. 2005, "
            "Rousselle et al. 2012; c_N = (N − 1)/χ²_0.16(N − 1)), B = (1.5·s̄/N)² the rule-of-three bound on "
            "what the photosite's samples may have missed; dof = Kish-effective number of pooled estimates × "
            "(R − 1) of the pool used; floor s/N^1.5.",
            "",
            f"Cases outside 0.03: {len(misses)} of {len(rows)}"
            + (": " + "; ".join(f"{r[0]} {r[1]} {r[2]} spp {r[8][7:]}" for r in misses) if misses else "."),
            "",
            *environment_lines(),
            "",
            md_table(HEADER, rows),
            "",
        ]
    )
    with open(args.out, "w") as f:
        f.write(text)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
