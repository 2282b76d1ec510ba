"""Speed against error for the full imager integral, planner on and off (issue 4).

Four scenes on a 64 × 64 CCD of 5 µm pixels: a static grey zone plate (exact reference by Fresnel
integrals), a moving slanted edge (motion blur), a defocused thin-lens checkerboard and a spectral,
flickering zone plate.  Where no closed form exists the reference is the same capture at 64× the
largest sample count (its own error is reported).  For each case, planner on / off and samples per
pixel 4, 16, 64: wall time, RMSE against the reference, and the time to reach RMSE = 1e-3 of the
signal range, interpolated on the log–log line through the sweep.

Run: .venv/bin/python benchmarks/bench_planner.py
"""

from __future__ import annotations

import copy
import math
import time

import numpy as np
from _common import LoadMonitor, environment_lines, load_line, md_table, wait_for_quiet, write_section

from service import app as engine

SENSOR = {"kind": "ccd", "rows": 64, "columns": 64, "pitch_m": 5e-6}
SPPS = (4, 16, 64)

CASES = {
    "static grey zone plate": {
        "scene": {"kind": "zone_plate", "k": 1.5e9, "amplitude": 0.5, "offset": 0.5},
        "exact": True,
        "range": 1.0,
    },
    "moving edge (motion blur)": {
        "scene": {
            "kind": "slanted_edge",
            "angle_deg": 5.0,
            "contrast": 0.8,
            "mean_radiance": 1.0,
            "velocity_m_s": [0.01, 0.0],
        },
        "exposure_s": 0.004,
        "range": 1.6,
    },
    "defocused thin lens": {
        "scene": {"kind": "checkerboard", "square_m": 4e-3, "low": 0.1, "high": 1.0},
        "optics": {
            "kind": "thin_lens",
            "focal_length_m": 0.02,
            "f_number": 2.0,
            "focus_distance_m": 2.0,
            "scene_distance_m": 1.0,
        },
        "range": 0.9,
    },
    "spectral flickering zone plate": {
        "scene": {
            "kind": "zone_plate",
            "k": 1.5e9,
            "amplitude": 0.5,
            "offset": 0.5,
            "flicker": {"frequency_hz": 100.0, "modulation": 0.8},
            "spectrum": {"kind": "illuminant", "name": "A", "luminance_cd_m2": 100},
        },
        "exposure_s": 0.003,
        "range": None,
    },
}


def request(case, spp, planner, seed=0):
    req = {
        "scene": copy.deepcopy(case["scene"]),
        "sensor": dict(SENSOR),
        "exposure_s": case.get("exposure_s", 0.01),
        "optics": case.get("optics"),
        "sampling": {
            "sampler": "jittered",
            "samples_per_pixel": spp,
            "seed": seed,
            "planner": planner,
            "method": "auto" if planner else "monte_carlo",
        },
    }
    return req


def timed(req, repeats=2):
    best, res = math.inf, None
    for _ in range(repeats):
        t = time.perf_counter()
        res = engine.capture(req)
        best = min(best, time.perf_counter() - t)
    return best, res


def main():
    quiet = wait_for_quiet()
    mon = LoadMonitor()
    rows = []
    for name, case in CASES.items():
        if case.get("exact"):
            ref = engine.capture({**request(case, 1, True), "sampling": {"method": "exact"}}).mean
            ref_note = "exact (Fresnel)"
        else:
            r = engine.capture(request(case, 64 * SPPS[-1], True, seed=999))
            ref = r.mean
            ref_note = f"64×: rmse {r.estimated_rmse:.1e}"
        rng = case["range"] or float(np.ptp(ref))
        for planner in (True, False):
            times, errs = [], []
            for spp in SPPS:
                t, res = timed(request(case, spp, planner))
                e = float(np.sqrt(np.mean((res.mean - ref) ** 2)))
                times.append(t)
                errs.append(e)
                dims = ",".join(res.plan["sampled_dimensions"]) or "none"
            target = 1e-3 * rng
            if min(errs) <= target or errs[0] <= target:
                t_target = min(t for t, e in zip(times, errs) if e <= target)
            elif errs[-1] > 0 and errs[0] > errs[-1]:
                slope = np.polyfit(np.log(times), np.log(errs), 1)
                t_target = float(np.exp((np.log(target) - slope[1]) / slope[0]))
            else:
                t_target = math.inf
            rows.append(
                [name, "on" if planner else "off", dims]
                + [f"{t * 1e3:.0f} ms / {e / rng:.1e}" for t, e in zip(times, errs)]
                + [f"{t_target:.3g} s" if math.isfinite(t_target) else "–", ref_note]
            )
    header = (
        ["case", "planner", "sampled"]
        + [f"spp {n}: time / rel. RMSE" for n in SPPS]
        + ["time to RMSE 1e-3·range", "reference"]
    )
    table = md_table(header, rows)
    body = "\n".join(
        [
            "## Planner: speed against error (bench_planner.py)",
            "",
            *environment_lines(),
            load_line(quiet, mon.foreign_cores()),
            "",
            "64 × 64 CCD, 5 µm pixels, jittered sampler, 4 replicates. RMSE relative to the signal range. "
            "`time to RMSE` is read off the sweep (0 samples = closed form) or extrapolated on its "
            "log–log line.",
            "",
            table,
        ]
    )
    print(body)
    write_section("planner", body)


if __name__ == "__main__":
    main()
