"""Convergence of every sampler: RMSE against samples per pixel, and the fitted slope.

Scenes near and above the sampling Nyquist frequency 1/(2·pitch) of a 64 × 64 sensor with 5 µm
pixels (fill factor 1): the zone plate sin(k(x² + y²)) with its corner frequency at 1× and at
2.2× Nyquist (smooth integrand within each pixel), and checkerboards with squares of 7 µm
(0.71× Nyquist) and 3 µm (1.67× Nyquist), whose edges cross pixels (discontinuous integrand).
For each sampler and N = 16, 64, 256, 1024 samples per pixel (the sampler's default replicates)
it runs ``service.engine.integrator.integrate`` with 3 seeds and measures the RMSE against the scenes'
exact ``box_mean`` (Fresnel integrals / exact area coverage) and the wall time, then fits
log RMSE = a + slope·log N.  Expected (Mitchell 1996; Owen 1997): random −0.5; jittered about
−1 on smooth integrands and −0.75 across edges; scrambled Sobol at least as good as jittered.
Writes benchmarks/CONVERGENCE.md and benchmarks/out/convergence.png.

Usage: python benchmarks/bench_convergence.py [--quick]
"""

from __future__ import annotations

import argparse
import math
import time

import _common  # noqa: F401
import numpy as np
from _common import HERE, environment_lines, md_table

from service.engine.integrator import integrate
from service.engine.photosites import BoxAperture, GridPhotosites
from service.engine.samplers import SAMPLER_NAMES, make_sampler
from service.engine.scenes import Checkerboard, ZonePlate

SIDE, PITCH = 64, 5e-6
NYQ = 1.0 / (2 * PITCH)
R_CORNER = math.hypot(SIDE / 2 * PITCH, SIDE / 2 * PITCH)


def scenes():
    k1 = math.pi * NYQ / R_CORNER
    return [
        ("zone plate, corner 1× Nyquist", ZonePlate(k=k1)),
        ("zone plate, corner 2.2× Nyquist", ZonePlate(k=2.2 * k1)),
        ("checkerboard 7 µm (0.71× Nyquist)", Checkerboard(square_m=7e-6, phase_m=(1.3e-6, 0.7e-6))),
        ("checkerboard 3 µm (1.67× Nyquist)", Checkerboard(square_m=3e-6, phase_m=(1.3e-6, 0.7e-6))),
    ]


def exact(scene, sites):
    x, y = sites.centres(0, sites.count)
    h = PITCH / 2
    return scene.box_mean(x - h, x + h, y - h, y + h)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    ns = [16, 64, 256] if args.quick else [16, 64, 256, 1024]
    seeds = range(2 if args.quick else 3)
    sites = GridPhotosites(SIDE, SIDE, PITCH, PITCH, BoxAperture(PITCH, PITCH))
    rows, slopes, curves = [], [], {}
    for sname, scene in scenes():
        ref = exact(scene, sites)
        for name in SAMPLER_NAMES:
            s = make_sampler(name)
            rms, times = [], []
            for n in ns:
                R = s.default_replicates(n)
                e2, tt = [], 0.0
                for seed in seeds:
                    t = time.perf_counter()
                    est = integrate(scene, sites, s, n, R, seed)
                    tt += time.perf_counter() - t
                    e2.append(np.mean((est.mean - ref) ** 2))
                rms.append(math.sqrt(np.mean(e2)))
                times.append(tt / len(seeds))
                rows.append([sname, name, n, R, rms[-1], times[-1]])
            slope = float(np.polyfit(np.log(ns), np.log(np.maximum(rms, 1e-300)), 1)[0])
            slopes.append([sname, name, slope, rms[0], rms[-1], sum(times)])
            curves[(sname, name)] = rms
    md = ["# Sampler convergence (`benchmarks/bench_convergence.py`)", ""]
    md += environment_lines()
    md += [
        f"- sensor {SIDE}×{SIDE}, pitch 5 µm, fill factor 1; Nyquist 1/(2·pitch) = {NYQ:.3g} cycles/m",
        f"- N = {ns} samples per pixel, default replicates, {len(seeds)} seeds; RMSE over pixels against the exact "
        "box integral (`box_mean`), root-mean over seeds; slope = least-squares fit of log RMSE against log N",
        "- grid is deterministic (same points in every pixel), so its curve is a discretisation error, not noise",
        "",
        "## Slopes",
        "",
        md_table(["scene", "sampler", "slope", f"RMSE at N={ns[0]}", f"RMSE at N={ns[-1]}", "time s (all N)"], slopes),
        "",
        "## All points",
        "",
        md_table(["scene", "sampler", "N", "R", "RMSE", "time s"], rows),
        "",
    ]
    text = "\n".join(md)
    print(text)
    (HERE / "CONVERGENCE.md").write_text(text)
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(14, 10), dpi=80)
    axes = fig.subplots(2, 2).ravel()
    for ax, (sname, _) in zip(axes, scenes()):
        for name in SAMPLER_NAMES:
            ax.loglog(ns, curves[(sname, name)], "o-", label=name, ms=3)
        ax.set_title(sname)
        ax.set_xlabel("samples per pixel")
        ax.set_ylabel("RMSE")
        ax.legend(fontsize=7)
    fig.tight_layout()
    (HERE / "out").mkdir(exist_ok=True)
    fig.savefig(HERE / "out" / "convergence.png")


if __name__ == "__main__":
    main()
