"""Where a compiled capture's time goes, per sampler: the kernel alone, the error model, and the rest.

For a zone plate (``--side``² × ``--spp``, method monte_carlo) and each sampler, in one run with the parts
interleaved (medians of ``--repeats`` ≥ 5):

* capture — ``service.capture`` end to end (validation, plan, kernel, error model, CCD chain, result);
* kernel — :func:`service.engine.kernels.area_moments_plan` alone (the compiled moments: sampling, scene,
  accumulation), on the capture's own plan;
* error model — :func:`service.engine.integrator.pooled_error` on those moments (5 × 5 pooled variance);
* bare — ``bench_perf_kernels.bare_kernel``: a numba ``prange`` loop drawing its own uniform points
  (SplitMix64), evaluating sin(k r²) with glibc's ``math.sin`` (which numpy's float64 sin matches bit for bit
  and which the kernel must call to keep the bytes) and averaging per photosite: the arithmetic floor;

and the kernel's cost per sample beyond that floor.  With ``--optics`` it adds the thin-lens, moving-scene and
planner-off cases (the other dimensions the kernel samples), kernel against the numpy path.

Usage: python benchmarks/bench_perf_kernels_profile.py [--side 512] [--spp 16] [--repeats 5] [--optics]
"""

from __future__ import annotations

import argparse
import statistics
import time

import _common  # noqa: F401  (puts the repository root on sys.path)
import numba
import numpy as np
from _common import LoadMonitor, environment_lines, load_line, md_table
from bench_perf_kernels import bare_kernel

from service import capture
from service.app.build import build_ccd, build_optics, build_scene
from service.engine import kernels
from service.engine.imaging import plan_imaging
from service.engine.integrator import pooled_error
from service.engine.limits import Limits
from service.engine.pooling import neighbour_sum_for
from service.engine.samplers import SAMPLER_NAMES, make_sampler
from service.engine.shutter import Shutter

PITCH = 5e-6
K = 3e9


def request(side: int, spp: int, sampler: str, **extra) -> dict:
    sampling = {"sampler": sampler, "samples_per_pixel": spp, "seed": 1, "method": "monte_carlo"}
    sampling.update(extra.pop("sampling", {}))
    scene = {"kind": "zone_plate", "k": K, "amplitude": 1.0, "offset": 0.0, **extra.pop("scene", {})}
    return {
        "scene": scene,
        "sensor": {"kind": "ccd", "rows": side, "columns": side, "pitch_m": PITCH, "fill_factor": 1.0},
        "sampling": sampling,
        "output_quantity": "filtered_radiance",
        **extra,
    }


def median_times(fns: dict, repeats: int) -> dict[str, float]:
    times: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(repeats):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
    return {k: statistics.median(v) for k, v in times.items()}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--side", type=int, default=512)
    ap.add_argument("--spp", type=int, default=16)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--samplers", default=",".join(SAMPLER_NAMES))
    ap.add_argument("--optics", action="store_true")
    args = ap.parse_args()
    reps, side, spp = max(5, args.repeats), args.side, args.spp
    t_start = time.perf_counter()
    monitor = LoadMonitor()
    kernels.warm_up()
    numba.set_num_threads(2)
    print("\n".join(environment_lines()))
    print(f"- numba {numba.__version__}, {numba.get_num_threads()} threads")
    n = side * side * spp
    limits = Limits(max_samples=max(2**27, n))
    ref_limits = Limits(max_samples=max(2**27, n), compiled_kernels=False)
    out = np.empty(side * side)
    bare_kernel(4, 4, PITCH, K, np.empty(16))
    from service.app.requests import CaptureRequest  # noqa: PLC0415  (spec → engine objects, as capture does)

    rows = []
    for name in args.samplers.split(","):
        req = CaptureRequest.model_validate(request(side, spp, name))
        ccd = build_ccd(req.sensor)
        sites = ccd.photosites()
        responses = ccd.quantum_efficiency_curves()
        scene = build_scene(req.scene, limits)
        shutter = Shutter(req.exposure_s)
        optics = build_optics(req.optics, ccd)
        plan = plan_imaging(scene, sites, optics, shutter, responses, method="monte_carlo")
        sampler = make_sampler(name)
        R = sampler.default_replicates(spp)
        ns = neighbour_sum_for(sites) if not sampler.deterministic else None
        mom = kernels.area_moments_plan(scene, sites, optics, responses, plan, sampler, spp, R, 1, shutter=shutter)
        assert mom is not None

        def error_model(mom=mom, R=R, ns=ns):
            mean = mom["dmean"] + mom["shift"]
            pooled_error(mean, mom["m2"], mom["ssw"], mom["k"], spp // R, ns)

        med = median_times(
            {
                "capture": lambda nm=name: capture(request(side, spp, nm), limits),
                "kernel": lambda s=scene, p=plan, sm=sampler, r=R: kernels.area_moments_plan(
                    s, sites, optics, responses, p, sm, spp, r, 1, shutter=shutter
                ),
                "error model": error_model,
                "bare": lambda: bare_kernel(side, spp, PITCH, K, out),
            },
            reps,
        )
        rest = med["capture"] - med["kernel"] - med["error model"]
        beyond = (med["kernel"] - med["bare"]) / n * 2e9  # ns per sample per core (2 threads)
        rows.append(
            [
                name,
                n / med["capture"] / 1e6,
                n / med["kernel"] / 1e6,
                med["kernel"] / med["capture"],
                med["error model"] / med["capture"],
                rest / med["capture"],
                n / med["bare"] / 1e6,
                med["capture"] / med["bare"],
                beyond,
            ]
        )
    print(f"\n## Profile of a compiled capture, zone plate {side}² × {spp} spp (medians of {reps} interleaved runs)\n")
    print(
        md_table(
            [
                "sampler",
                "capture M/s",
                "kernel alone M/s",
                "kernel share",
                "error model share",
                "rest share",
                "bare numba M/s",
                "capture ÷ bare",
                "kernel ns/sample/core beyond bare",
            ],
            rows,
        )
    )
    if args.optics:
        lens = {"kind": "thin_lens", "focal_length_m": 0.01, "f_number": 2.0, "scene_distance_m": 0.5}
        cases = {
            "thin lens (4 dims)": {"optics": lens},
            "moving, trapezoid shutter (3 dims)": {
                "scene": {"velocity_m_s": [0.01, 0.0]},
                "shutter": {"open_s": 0.001},
            },
            "planner off (4 dims)": {"sampling": {"planner": False}},
        }
        rows = []
        for label, extra in cases.items():
            for name in ("jittered", "sobol"):
                med = median_times(
                    {
                        "kernel": lambda nm=name, e=extra: capture(request(side, spp, nm, **dict(e)), limits),
                        "numpy": lambda nm=name, e=extra: capture(request(side, spp, nm, **dict(e)), ref_limits),
                    },
                    reps,
                )
                rows.append(
                    [label, name, n / med["kernel"] / 1e6, n / med["numpy"] / 1e6, med["numpy"] / med["kernel"]]
                )
        print(f"\n## Other dimensions, {side}² × {spp} spp, service.capture (medians of {reps} interleaved runs)\n")
        print(md_table(["case", "sampler", "kernel M/s", "numpy path M/s", "speed-up"], rows))
    print("\n" + load_line(None, monitor.foreign_cores()))
    print(f"(total {time.perf_counter() - t_start:.0f} s)")


if __name__ == "__main__":
    main()
