"""3-D captures along the sensor's rays against ``mi.render`` at equal samples per pixel, as a time ratio.

For each scene — the Cornell box (``mitsuba.cornell_box()``, path tracer max_depth 8), the textured plane (an
emitting 8 × 8 checkerboard texture, max_depth 2: the cheapest paths, so what surrounds the tracing weighs most)
and the textured Cornell box (its floor and back wall under a 512² bitmap texture) — one run interleaves, ``--repeats`` times (≥ 5):

* ``drjit``: ``service.capture`` as shipped (rays, hero wavelengths, Mitsuba's paths and the replicate moments in
  Dr.Jit, then the pooled error model), warm (scene loaded, kernels cached, the traced body frozen:
  ``drjit.freeze`` replays its recorded kernels);
* ``traced`` (with ``--unfrozen``): the same with ``drjit_freeze`` off (the body traced again per capture);
* ``mi.render``: the same scene through a ``perspective`` sensor of the same pose and 40° field, ``box`` filter,
  ``independent`` sampler and a ``specfilm`` of the sensor's Q·λ/∫Q·λ, at the same spp and resolution;
* ``numpy`` (with ``--numpy``): the numpy reference path (``compiled_kernels`` false: rays in numpy, a copy to
  and from Mitsuba per batch), the "before" figure.

It prints the medians and the median of the per-repeat ratios (so background load inflates both sides alike),
and checks the images agree: Σ ours / Σ (mi.render × pixel-mean cos⁴θ) − 1 (ours includes the pinhole's fall-off),
beside its Monte Carlo standard error from ours.

Usage: python benchmarks/bench_perf_mitsuba.py [--n 128] [--spp 64] [--repeats 5] [--numpy] [--unfrozen] [--profile]
(about 1.5 minutes quiet for the defaults with --numpy; --profile prints Dr.Jit's per-kernel times of one capture
of each scene against one mi.render.)
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import _common  # noqa: F401  (puts the repository root on sys.path)
import numpy as np
from _common import LoadMonitor, environment_lines, load_line, md_table

from service import capture
from service.app.settings import get_settings
from service.engine.limits import Limits
from service.scenes3d import assets
from service.scenes3d.builtin_scenes import BUILTINS
from service.scenes3d.checking import check_description
from service.scenes3d.config import overridden
from service.scenes3d.loading import to_mitsuba
from service.scenes3d.renderer import MI_LOCK, active_mitsuba, batch_rays, renderer

PITCH = 5e-6
FOV = 40.0
SCENES = ("cornell_box", "textured_plane", "textured_cornell")


def scene_desc(scene: str) -> dict:
    """The scene description: a built-in, or ``textured_cornell`` — the Cornell box with its floor and back wall
    diffuse under a bitmap texture (the service's 512² zone-plate EXR, ``builtin:zone_plate``)."""
    if scene in BUILTINS:
        return BUILTINS[scene].make()
    d = BUILTINS["cornell_box"].make()
    d["textured"] = {"type": "diffuse", "reflectance": {"type": "bitmap", "filename": "builtin:zone_plate"}}
    for part in ("floor", "back"):
        d[part]["bsdf"] = {"type": "ref", "id": "textured"}
    return d


def camera(scene: str) -> dict:
    return BUILTINS[scene if scene in BUILTINS else "cornell_box"].camera


def focal(n: int) -> float:
    return n * PITCH / 2 / math.tan(math.radians(FOV) / 2)


def request(scene: str, n: int, spp: int, seed: int = 1) -> dict:
    spec = (
        {"kind": "mitsuba", "builtin": scene}
        if scene in BUILTINS
        else {"kind": "mitsuba", "scene_dict": scene_desc(scene)}
    )
    return {
        "scene": spec,
        "camera": camera(scene),
        "sensor": {"kind": "ccd", "rows": n, "columns": n, "pitch_m": PITCH},
        "optics": {"kind": "pinhole", "focal_length_m": focal(n), "f_number": 8},
        "sampling": {"samples_per_pixel": spp, "seed": seed},
    }


def cos4(n: int, sub: int = 4) -> np.ndarray:
    f = focal(n)
    c = (np.arange(n) - (n - 1) / 2) * PITCH
    s = ((np.arange(sub) + 0.5) / sub - 0.5) * PITCH
    x = c[None, :, None, None] + s[None, None, None, :]
    y = c[::-1][:, None, None, None] + s[None, None, :, None]
    return ((f * f / (x * x + y * y + f * f)) ** 2).mean(axis=(2, 3))


def reference_scene(scene: str, n: int):
    from sensor_models.spec import CCDSensor
    from service.app.build import build_ccd

    mi = active_mitsuba()
    q = build_ccd(CCDSensor.model_validate({"kind": "ccd"})).quantum_efficiency_curves()[0]
    wl = np.linspace(q.support_nm[0] + 1e-6, q.support_nm[1] - 1e-6, 301)
    band = q(wl) * wl
    band /= np.trapezoid(band, wl)
    cam = camera(scene)
    checked = check_description(scene_desc(scene), "x")
    resolved = {ref: assets.resolve(ref, "x") for ref in checked.assets}
    d = to_mitsuba(mi, checked.desc, resolved)
    d["sensor"] = {
        "type": "perspective",
        "fov": FOV,
        "fov_axis": "x",
        "to_world": mi.ScalarTransform4f().look_at(origin=cam["origin"], target=cam["target"], up=cam["up"]),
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


def timed(fn):
    t0 = time.perf_counter()
    v = fn()
    return time.perf_counter() - t0, v


def profile(name: str, fn) -> None:
    import drjit as dr

    with MI_LOCK:
        dr.set_flag(dr.JitFlag.KernelHistory, True)
        dr.kernel_history()
    try:
        wall, _ = timed(fn)
        with MI_LOCK:
            hist = dr.kernel_history()
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    ex = [k.get("execution_time", 0.0) for k in hist]
    big = sorted(hist, key=lambda k: -k.get("execution_time", 0.0))[:3]
    print(
        f"  profile {name}: wall {wall:.3f} s, {len(hist)} kernels, Σ execution {sum(ex) / 1e3:.3f} s; largest: "
        + ", ".join(f"{k['size']} lanes {k.get('execution_time', 0.0):.0f} ms" for k in big),
        flush=True,
    )


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=128, help="photosites per side")
    ap.add_argument("--spp", type=int, default=64)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--numpy", action="store_true", help="also time the numpy reference path (the 'before')")
    ap.add_argument("--unfrozen", action="store_true", help="also time the Dr.Jit path without drjit.freeze")
    ap.add_argument("--profile", action="store_true", help="Dr.Jit per-kernel times of one run of each")
    ap.add_argument("--scenes", default=",".join(SCENES))
    args = ap.parse_args()
    get_settings()  # reading the settings configures the 3-D scene layer before the renderer is chosen
    r0 = renderer()
    n, spp = args.n, args.spp
    print(f"variant {r0.variant} ({r0.reason}); {n} × {n} × {spp} spp, batch {batch_rays()} rays", flush=True)
    mon = LoadMonitor()
    rows = []
    for name in args.scenes.split(","):
        req = request(name, n, spp)
        mi, ref_scene = reference_scene(name, n)
        t_first, _ = timed(lambda: capture(req))  # scene load + kernel compile (or Dr.Jit's disk cache)
        render(mi, ref_scene, spp, 0)
        if args.numpy:
            capture(req, Limits(compiled_kernels=False))
        if args.unfrozen:
            with overridden(drjit_freeze=False):
                capture(req)
        if args.profile:
            profile(f"{name} drjit", lambda: capture(req))
            profile(f"{name} mi.render", lambda: render(mi, ref_scene, spp, 1))
        t_ours, t_mi, t_np, ratios, ratios_np, bias, bias_se = [], [], [], [], [], [], []
        t_tr, ratios_tr = [], []
        c4 = cos4(n)
        for i in range(args.repeats):
            a, res = timed(lambda: capture(req))
            b, img = timed(lambda: render(mi, ref_scene, spp, 100 + i))
            t_ours.append(a)
            t_mi.append(b)
            ratios.append(a / b)
            ref_sum = float((img * c4).sum())
            bias.append(float(res.mean.sum()) / ref_sum - 1)
            bias_se.append(float(np.sqrt(np.sum(res.std_error**2))) / ref_sum)
            if args.numpy:
                c, _ = timed(lambda: capture(req, Limits(compiled_kernels=False)))
                t_np.append(c)
                ratios_np.append(c / b)
            if args.unfrozen:
                with overridden(drjit_freeze=False):
                    e, _ = timed(lambda: capture(req))
                t_tr.append(e)
                ratios_tr.append(e / b)
            print(
                f"  {name} repeat {i}: drjit {a:.3f} s, mi.render {b:.3f} s"
                + (f", numpy {c:.3f} s" if t_np else "")
                + (f", traced {e:.3f} s" if t_tr else "")
            )
        med = statistics.median
        rows.append(
            [
                name,
                med(t_ours),
                med(t_mi),
                med(ratios),
                med(ratios_tr) if ratios_tr else None,
                med(t_np) if t_np else None,
                med(ratios_np) if ratios_np else None,
                f"{statistics.mean(bias):+.2%} ± {statistics.mean(bias_se) / math.sqrt(args.repeats):.2%}",
                t_first,
            ]
        )
    during = mon.foreign_cores()
    print()
    print("\n".join(environment_lines()))
    print(load_line(None, during))
    print()
    print(
        md_table(
            [
                "scene",
                "drjit s",
                "mi.render s",
                "drjit ÷ mi.render",
                "traced (unfrozen) ÷ mi.render",
                "numpy-path s",
                "numpy-path ÷ mi.render",
                "Σ ours / Σ mi − 1 (± s.e.)",
                "first capture s",
            ],
            rows,
        )
    )
    print(f"\n{n} × {n} × {spp} spp, medians of {args.repeats} interleaved repeats; goal drjit ÷ mi.render ≤ 1.1")


if __name__ == "__main__":
    main()
