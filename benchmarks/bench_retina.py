"""Cone-mosaic generation and capture speed (issue 6): 2°×2° foveal patch, 10°×10° field, eccentric patches.

Run: .venv/bin/python benchmarks/bench_retina.py
"""

from __future__ import annotations

import time

from _common import LoadMonitor, environment_lines, load_line, md_table, wait_for_quiet, write_section

from sensor_models.retina import generate_mosaic
from service import app as engine

FIELDS = [((0.0, 0.0), (2.0, 2.0)), ((0.0, 0.0), (10.0, 10.0)), ((5.0, 0.0), (2.0, 2.0)), ((15.0, 5.0), (4.0, 4.0))]


def main():
    quiet = wait_for_quiet()
    mon = LoadMonitor()
    rows = []
    for centre, field in FIELDS:
        best = float("inf")
        for _ in range(2):
            t = time.perf_counter()
            m = generate_mosaic(centre, field, seed=1)
            best = min(best, time.perf_counter() - t)
        t = time.perf_counter()
        r = engine.capture(
            {
                "scene": {"kind": "grating", "frequency_cycles_per_m": 2000.0},
                "sensor": {"kind": "retina", "center_ecc_deg": list(centre), "field_deg": list(field)},
                "sampling": {"samples_per_pixel": 16},
                "output_quantity": "isomerizations",
            }
        )
        tc = time.perf_counter() - t
        rows.append(
            [
                f"{centre}",
                f"{field}",
                m.count,
                f"{best:.2f} s",
                f"{tc:.2f} s",
                f"{r.estimated_rmse / max(abs(r.mean).mean(), 1e-300):.1e}",
            ]
        )
    table = md_table(
        ["centre (deg)", "field (deg)", "cones", "mosaic generation", "capture (16 spp, grating)", "rel. RMSE"], rows
    )
    body = "\n".join(
        [
            "## Retina: mosaic generation and capture (bench_retina.py)",
            "",
            *environment_lines(),
            load_line(quiet, mon.foreign_cores()),
            "",
            table,
        ]
    )
    print(body)
    write_section("retina", body)


if __name__ == "__main__":
    main()
