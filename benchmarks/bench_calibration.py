"""Calibration of the per-photosite standard error: sampler × spp × scene.

For every randomised sampler, N = 16, 64, 256 samples per pixel and three scenes on 5 µm photosites
(fill factor 1) — the issue's 5° slanted edge (contrast 0.5, 256 × 32 photosites, edge photosites
only), a checkerboard of 3.7 µm squares (64 × 64, photosites the squares' edges cross) and an aliased
zone plate sin(k r²), k = 3·10⁹ m⁻² (48 × 48, all photosites) — it runs ``service.app.capture``
(``method = monte_carlo``, the sampler's default replicates) with 4 seeds and measures, against the
scenes' exact box integrals:

* true RMSE of the estimate, and the RMS of the reported std_error;
* coverage: the fraction of photosites with |error| ≤ 2·std_error and ≤ 4·std_error, next to what
  Student's t with the reported per-photosite degrees of freedom promises;
* the fraction of photosites with std_error 0 and a non-zero error.

The "own" columns are the previous error model, each photosite's own replicate spread (Student t with
R − 1 dof), computed from the same samples (``integrate(..., neighbour_sum=None)``).
Writes benchmarks/CALIBRATION.md.

Usage: python benchmarks/bench_calibration.py [--quick]
"""

from __future__ import annotations

import argparse
import time

import _common  # noqa: F401
import numpy as np
from _common import HERE, environment_lines, md_table
from scipy import stats

from service import app as engine
from service.engine.integrator import integrate
from service.engine.photosites import BoxAperture, GridPhotosites
from service.engine.samplers import SAMPLER_NAMES, make_sampler
from service.engine.scenes import Checkerboard, SlantedEdge, ZonePlate

PITCH = 5e-6
RANDOMISED = [n for n in SAMPLER_NAMES if n != "grid"]


def cases():
    edge = SlantedEdge(angle_deg=5.0, contrast=0.5, center_m=(3e-7, -2e-7))
    return [
        (
            "slanted edge 5°",
            {"kind": "slanted_edge", "angle_deg": 5.0, "contrast": 0.5, "center_m": [3e-7, -2e-7]},
            edge,
            (256, 32),
            (edge.low, edge.high),
        ),
        (
            "checkerboard 3.7 µm",
            {"kind": "checkerboard", "square_m": 3.7e-6, "low": 0.25, "high": 4.0},
            Checkerboard(square_m=3.7e-6, low=0.25, high=4.0),
            (64, 64),
            (0.25, 4.0),
        ),
        ("zone plate k = 3e9", {"kind": "zone_plate", "k": 3e9}, ZonePlate(k=3e9), (48, 48), None),
    ]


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


def run(spps, seeds):
    rows_out = []
    for label, spec, scene, (rows, cols), levels in cases():
        sites, exact, mask = exact_and_mask(scene, rows, cols, levels)
        for sampler in RANDOMISED:
            for spp in spps:
                acc = {k: [] for k in ("e", "se", "c2", "c4", "p2", "p4", "z", "oc2", "oc4", "op2", "op4", "oz")}
                for seed in seeds:
                    r = engine.capture(
                        {
                            "scene": spec,
                            "sensor": {"kind": "ccd", "rows": rows, "columns": cols, "pitch_m": PITCH},
                            "sampling": {
                                "sampler": sampler,
                                "samples_per_pixel": spp,
                                "seed": seed,
                                "method": "monte_carlo",
                            },
                            "output_quantity": "filtered_radiance",
                        }
                    )
                    err = np.abs(r.mean - exact)[mask]
                    se = r.std_error[mask]
                    nu = r.std_error_dof[mask]
                    acc["e"].append(err**2)
                    acc["se"].append(se**2)
                    acc["c2"].append(err <= 2 * se)
                    acc["c4"].append(err <= 4 * se)
                    acc["p2"].append(2 * stats.t.cdf(2.0, nu) - 1)
                    acc["p4"].append(2 * stats.t.cdf(4.0, nu) - 1)
                    acc["z"].append((se == 0) & (err > 1e-12))
                    # the previous model: own replicates only, same samples
                    R = r.plan["replicates"]
                    own = integrate(scene, sites, make_sampler(sampler), spp, R, seed)
                    ose = own.std_error.reshape(rows, cols)[mask]
                    oerr = np.abs(own.mean.reshape(rows, cols) - exact)[mask]
                    acc["oc2"].append(oerr <= 2 * ose)
                    acc["oc4"].append(oerr <= 4 * ose)
                    acc["op2"].append(np.full(ose.shape, 2 * stats.t.cdf(2.0, R - 1) - 1))
                    acc["op4"].append(np.full(ose.shape, 2 * stats.t.cdf(4.0, R - 1) - 1))
                    acc["oz"].append((ose == 0) & (oerr > 1e-12))
                m = {k: float(np.mean(np.concatenate(v))) for k, v in acc.items()}
                rows_out.append(
                    [
                        label,
                        sampler,
                        spp,
                        f"{np.sqrt(m['e']):.4g}",
                        f"{np.sqrt(m['se']):.4g}",
                        f"{m['c2']:.3f} / {m['p2']:.3f}",
                        f"{m['c4']:.3f} / {m['p4']:.3f}",
                        f"{m['z']:.3f}",
                        f"{m['oc2']:.3f} / {m['op2']:.3f}",
                        f"{m['oc4']:.3f} / {m['op4']:.3f}",
                        f"{m['oz']:.3f}",
                    ]
                )
                print(" | ".join(str(c) for c in rows_out[-1]), flush=True)
    return rows_out


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="16 and 64 spp, 2 seeds")
    args = ap.parse_args()
    spps = (16, 64) if args.quick else (16, 64, 256)
    seeds = range(2) if args.quick else range(4)
    t0 = time.perf_counter()
    rows = run(spps, seeds)
    header = [
        "scene",
        "sampler",
        "spp",
        "true RMSE",
        "RMS std_error",
        "±2SE coverage / promised",
        "±4SE coverage / promised",
        "se = 0, err ≠ 0",
        "own: ±2SE / promised",
        "own: ±4SE / promised",
        "own: se = 0, err ≠ 0",
    ]
    text = "\n".join(
        [
            "# Calibration of std_error",
            "",
            "Written by `benchmarks/bench_calibration.py`"
            + (" (--quick)" if args.quick else "")
            + f" in {time.perf_counter() - t0:.0f} s. "
            f"Seeds per case: {len(seeds)}. Photosites: edge photosites (slanted edge, checkerboard), all "
            "(zone plate). Coverage is the fraction with |error| ≤ k·std_error; 'promised' is the mean over "
            "those photosites of P(|t_ν| ≤ k) at the reported degrees of freedom ν. 'own' is the previous "
            "error model (each photosite's own replicates, t with R − 1 dof) on the same samples.",
            "",
            "Error model measured (service/engine/integrator.py, `pooled_error`): each photosite's replicate "
            "variance pooled over its 5 × 5 same-class neighbourhood, weighted by the neighbours' sample "
            "variances (an empirical-Bayes moderated variance, Smyth 2004, with a spatial prior as Monte Carlo "
            "renderers filter variance estimates, Rousselle et al. 2012); dof = Kish-effective number of pooled "
            "estimates × (R − 1); photosites whose own samples never varied get at most the rule-of-three bound "
            "3·s̄/N; floor s/N^1.5. The few 'se = 0, err ≠ 0' left are photosites where no sample in the whole "
            "5 × 5 neighbourhood varied (a sliver every sample missed): no estimate from the samples can see "
            "those.",
            "",
            *environment_lines(),
            "",
            md_table(header, rows),
            "",
        ]
    )
    (HERE / "CALIBRATION.md").write_text(text)
    print(f"wrote {HERE / 'CALIBRATION.md'}")


if __name__ == "__main__":
    main()
