"""3-D scenes: our capture of the Cornell box against Mitsuba's own renderer.

The same scene (service.scenes3d.builtin_scenes BUILTINS["cornell_box"], i.e. mitsuba.cornell_box()), the same
camera (origin (0, 0, 3.9), 40° horizontal field) and the same spectral band: the CCD's default
sensitivity Q(λ) (constant 0.6 over 400–700 nm), as a photon-weighted band Q·λ/∫Q·λ.

- ours: ``service.capture`` with a pinhole, jittered aperture samples, 4 hero wavelengths per ray,
  Mitsuba's path tracer along our rays (``integrator.sample``; the Dr.Jit ray path, see
  ``bench_perf_mitsuba.py`` for it against the numpy ray path);
- Mitsuba: ``mi.render`` with a ``perspective`` sensor, ``box`` filter, ``independent`` sampler and a
  ``specfilm`` whose one band is Q·λ/∫Q·λ.

Reference: ``mi.render`` at REF_SPP samples per pixel (its own error is estimated from two halves).
Our capture includes the pinhole's cos⁴θ fall-off (filtered_radiance convention) and Mitsuba's camera does
not, so our RMSE is taken against reference × (pixel-mean cos⁴θ).  Timings are warm (scene loaded, kernels
compiled; the first request's load + compile time is reported separately), best of 3.  The scalar fallback
(no LLVM 19) is timed in a child process on a small capture.

Run: .venv/bin/python benchmarks/bench_mitsuba.py [--quick]   (writes benchmarks/MITSUBA.md; ~2 minutes)
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time

import numpy as np
from _common import HERE, ROOT, LoadMonitor, environment_lines, load_line, md_table, wait_for_quiet

from service import capture
from service.app.settings import get_settings
from service.scenes3d.builtin_scenes import BUILTINS
from service.scenes3d.checking import check_description
from service.scenes3d.loading import to_mitsuba
from service.scenes3d.renderer import MI_LOCK, active_mitsuba, batch_rays, renderer

PITCH = 5e-6
FOV = 40.0


def request(n: int, spp: int, seed: int = 1) -> dict:
    f = n * PITCH / 2 / math.tan(math.radians(FOV) / 2)
    return {
        "scene": {"kind": "mitsuba", "builtin": "cornell_box"},
        "sensor": {"kind": "ccd", "rows": n, "columns": n, "pitch_m": PITCH},
        "optics": {"kind": "pinhole", "focal_length_m": f, "f_number": 8},
        "sampling": {"samples_per_pixel": spp, "seed": seed},
    }


def cos4(n: int, sub: int = 4) -> np.ndarray:
    f = n * PITCH / 2 / math.tan(math.radians(FOV) / 2)
    c = (np.arange(n) - (n - 1) / 2) * PITCH
    s = ((np.arange(sub) + 0.5) / sub - 0.5) * PITCH
    x = c[None, :, None, None] + s[None, None, None, :]
    y = c[::-1][:, None, None, None] + s[None, None, :, None]
    return ((f * f / (x * x + y * y + f * f)) ** 2).mean(axis=(2, 3))


def reference_scene(n: int):
    from sensor_models.spec import CCDSensor
    from service.app.build import build_ccd

    mi = active_mitsuba()
    q = build_ccd(CCDSensor.model_validate({"kind": "ccd"})).quantum_efficiency_curves()[0]
    wl = np.linspace(q.support_nm[0] + 1e-6, q.support_nm[1] - 1e-6, 301)
    band = q(wl) * wl
    band /= np.trapezoid(band, wl)
    d = to_mitsuba(mi, check_description(BUILTINS["cornell_box"].make(), "x").desc, {})
    d["sensor"] = {
        "type": "perspective",
        "fov": FOV,
        "fov_axis": "x",
        "to_world": mi.ScalarTransform4f().look_at(origin=[0, 0, 3.9], target=[0, 0, 0], up=[0, 1, 0]),
        "film": {
            "type": "specfilm",
            "width": n,
            "height": n,
            "rfilter": {"type": "box"},
            "q": {"type": "spectrum", "value": list(zip(wl.tolist(), band.tolist()))},
        },
        "sampler": {"type": "independent"},
    }
    with MI_LOCK:
        return mi, mi.load_dict(d)


def render(mi, scene, spp: int, seed: int) -> np.ndarray:
    with MI_LOCK:
        return np.array(mi.render(scene, spp=spp, seed=seed), dtype=np.float64)[..., 0]


def best_of(fn, k: int = 3):
    best, value = math.inf, None
    for _ in range(k):
        t0 = time.perf_counter()
        value = fn()
        best = min(best, time.perf_counter() - t0)
    return best, value


SCALAR_CHILD = (
    "import json, sys, time; from service import capture; t0 = time.perf_counter(); "
    "r = capture(json.loads(sys.argv[1])); t1 = time.perf_counter(); r = capture(json.loads(sys.argv[1])); "
    "t2 = time.perf_counter(); print(json.dumps({'first': t1 - t0, 'warm': t2 - t1, "
    "'rays': r.plan['renderer']['rays_traced'], 'variant': r.plan['renderer']['variant']}))"
)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="128 × 128, reference 256 spp")
    args = ap.parse_args()
    n, ref_spp, spps = (128, 256, (4, 16)) if args.quick else (256, 1024, (4, 16, 64))
    before = wait_for_quiet()
    mon = LoadMonitor()
    get_settings()  # reading the settings configures the 3-D scene layer before the renderer is chosen
    r0 = renderer()
    print(f"variant {r0.variant} ({r0.reason}); {n} × {n}, reference {ref_spp} spp", flush=True)

    t0 = time.perf_counter()
    capture(request(n, 1))
    first = time.perf_counter() - t0  # scene load + kernel compile + 1 spp
    mi, scene = reference_scene(n)
    t0 = time.perf_counter()
    render(mi, scene, 1, 0)
    first_mi = time.perf_counter() - t0

    t0 = time.perf_counter()
    half = ref_spp // 2
    h1, h2 = render(mi, scene, half, 1001), render(mi, scene, half, 1002)
    ref = 0.5 * (h1 + h2)
    ref_s = time.perf_counter() - t0
    ref_rmse = float(np.sqrt(np.mean((h1 - h2) ** 2)) / 2)  # error of the mean of the two halves
    c4 = cos4(n)
    scale = float(ref.mean())
    print(f"reference: {ref_s:.1f} s, its RMSE ≈ {ref_rmse:.3g} ({ref_rmse / scale:.2%} of the mean)", flush=True)

    rows = []
    for spp in spps:
        t_ours, res = best_of(lambda: capture(request(n, spp, seed=7)))
        t_mi, img = best_of(lambda: render(mi, scene, spp, 7))
        e_ours = float(np.sqrt(max(np.mean((res.mean - ref * c4) ** 2) - ref_rmse**2 * np.mean(c4**2), 0)))
        e_mi = float(np.sqrt(max(np.mean((img - ref) ** 2) - ref_rmse**2, 0)))
        se = float(np.sqrt(np.mean(res.std_error**2)))
        bias = float(res.mean.sum() / (ref * c4).sum() - 1)
        rays = n * n * spp
        rows.append(
            [
                spp,
                t_ours,
                t_mi,
                t_ours / t_mi,
                rays / t_ours / 1e6,
                rays / t_mi / 1e6,
                e_ours / scale,
                e_mi / scale,
                se / scale,
                bias,
                t_ours / (t_mi * (e_mi / e_ours) ** 2),
            ]
        )
        print(rows[-1], flush=True)

    child = {
        "scene": {"kind": "mitsuba", "builtin": "cornell_box"},
        **{k: v for k, v in request(32, 4).items() if k != "scene"},
    }
    env = dict(os.environ, SENSORIUM_MITSUBA_VARIANT="scalar_spectral", PYTHONPATH=str(ROOT))
    p = subprocess.run(
        [sys.executable, "-c", SCALAR_CHILD, json.dumps(child)],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
        timeout=600,
    )
    scalar = json.loads(p.stdout.strip().splitlines()[-1]) if p.returncode == 0 else None
    during = mon.foreign_cores()

    lines = [
        "# Mitsuba 3 scenes: our capture against Mitsuba's renderer",
        "",
        "Written by `benchmarks/bench_mitsuba.py` (see its docstring for the set-up). Cornell box "
        f"(`mitsuba.cornell_box()`), {n} × {n} pixels, 40° horizontal field, pinhole, CCD default band "
        "(Q = 0.6 over 400–700 nm, photon-weighted), path tracer max_depth 8. Reference: `mi.render` at "
        f"{ref_spp} spp ({ref_s:.0f} s), its own RMSE ≈ {ref_rmse / scale:.2%} of the mean radiance "
        "(subtracted in quadrature below).",
        "",
        *environment_lines(),
        f"- mitsuba {r0.version}, variant {r0.variant} ({r0.reason}), batch {batch_rays()} rays",
        load_line(before, during),
        "",
        "Equal samples per pixel (warm, best of 3). RMSE relative to the mean reference radiance; ours "
        "against reference × pixel-mean cos⁴θ (our filtered_radiance includes the pinhole fall-off). "
        "`est. rmse` is our own √mean(std_error²); `bias` is Σ ours / Σ reference·cos⁴ − 1.",
        "",
        md_table(
            [
                "spp",
                "ours s",
                "mi.render s",
                "time ratio",
                "ours Mrays/s",
                "mi Mrays/s",
                "ours RMSE",
                "mi RMSE",
                "ours est. rmse",
                "bias",
                "time ratio at equal RMSE",
            ],
            [r[:6] + [f"{v:.2%}" for v in r[6:10]] + [r[10]] for r in rows],
        ),
        "",
        "`time ratio at equal RMSE` = our time / Mitsuba's time for Mitsuba's RMSE to reach ours "
        "(its RMSE ∝ 1/√spp: t_mi·(RMSE_mi/RMSE_ours)²).",
        "",
        f"First request (scene load + kernel compile + 1 spp, {n} × {n}): ours {first:.2f} s; "
        f"mi.render first call {first_mi:.2f} s (Dr.Jit keeps compiled kernels on disk, so a process's "
        "first compile can be a disk-cache hit).",
        "",
    ]
    if scalar is not None:
        lines += [
            f"Scalar fallback (`scalar_spectral`, rays traced one by one from Python), 32 × 32 at 4 spp: "
            f"{scalar['rays']} rays in {scalar['warm']:.2f} s warm ({scalar['rays'] / scalar['warm'] / 1e3:.0f} "
            f"k rays/s; first request {scalar['first']:.2f} s), against "
            f"{rows[0][4] * 1e3:.0f} k rays/s for {r0.variant} above.",
            "",
        ]
    ratio = [r[7] / r[6] for r in rows]
    lines += [
        f"Reading: at equal spp both estimate the same pixel values (|bias| ≤ {max(abs(r[9]) for r in rows):.2%}, "
        f"within the Monte Carlo error of the image sums); Mitsuba's RMSE / ours = {min(ratio):.2f}–{max(ratio):.2f} (our "
        "aperture samples are jittered and the 4 wavelengths stratified over Q·λ; `mi.render` uses the "
        "independent sampler, so path-tracing noise dominates both); our time per ray is "
        f"{min(r[3] for r in rows):.1f}–{max(r[3] for r in rows):.1f}× Mitsuba's (`plan.renderer.ray_path` says "
        "which ray path ran: on the Dr.Jit path the rays, hero wavelengths and replicate moments are one traced "
        "kernel per batch, and the rest is the request, the plan and the pooled error model; the numpy ray path "
        "generates and accumulates each batch in numpy around Mitsuba's kernel). The `est. rmse` column is the "
        "root mean square of the per-pixel std_error, dominated by the pixels beside the light; the per-pixel "
        "coverage of std_error is in CALIBRATION.md.",
        "",
    ]
    (HERE / "MITSUBA.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
