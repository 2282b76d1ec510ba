"""Issue 15, encoders: OpenEXR encode + write of a large capture's two float32 channels, and JSON of a 256² capture.

* EXR: for each lossless compression (ZIP — the service's — ZIPS, PIZ, ZSTD, RLE, none) the OpenEXR
  library in one call (one thread: the binding writes with one thread whatever its thread settings) against
  ``service.app.codecs.exr_bytes`` (strips on ``EXR_THREADS`` threads, the same bytes — checked), in memory,
  interleaved, medians of ``--repeats`` (≥ 5), with the file sizes; the channels are a zone plate's mean with
  Monte Carlo noise and its standard error at ``--side``² (default 8192²).  Goal: ≤ 2 s at 8192².
* JSON: ``CaptureResult.to_json`` (orjson) against the previous standard-library encoder on the same
  256² × 16 spp capture, interleaved; both bodies parse to the same values (checked).

Usage: python benchmarks/bench_perf_encode.py [--side 8192] [--repeats 5] [--compressions zip,zstd,none]
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import _common  # noqa: F401  (puts the repository root on sys.path)
import numpy as np
import OpenEXR
from _common import LoadMonitor, environment_lines, load_line, md_table

from service import capture
from service.app import codecs
from service.engine.limits import Limits


def old_json(body: dict) -> bytes:
    def default(o):
        if isinstance(o, np.ndarray):
            a = o.astype(object)
            a[~np.isfinite(o)] = None
            return a.tolist()
        raise TypeError

    return json.dumps(body, ensure_ascii=True, allow_nan=False, separators=(",", ":"), default=default).encode()


def med(fns: dict, reps: int) -> dict[str, float]:
    t: dict[str, list[float]] = {k: [] for k in fns}
    for _ in range(reps):
        for k, f in fns.items():
            t0 = time.perf_counter()
            f()
            t[k].append(time.perf_counter() - t0)
    return {k: statistics.median(v) for k, v in t.items()}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--side", type=int, default=8192)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--compressions", default="zip,zips,piz,zstd,rle,none")
    ap.add_argument("--no-json", action="store_true")
    args = ap.parse_args()
    reps = max(5, args.repeats)
    monitor = LoadMonitor()
    print("\n".join(environment_lines()))
    print(f"- OpenEXR {OpenEXR.__version__}, EXR_THREADS = {codecs.EXR_THREADS}")
    side = args.side
    rng = np.random.default_rng(0)
    y, x = np.mgrid[0:side, 0:side].astype(np.float32) * np.float32(5e-6)
    mean = np.sin(np.float32(3e9) * (x * x + y * y)) + rng.normal(0, 0.02, (side, side)).astype(np.float32)
    se = np.abs(rng.normal(0.02, 0.002, (side, side))).astype(np.float32)
    del x, y
    ch = {"mean": mean, "std_error": se}
    head = {"units": "W·sr⁻¹·m⁻²·nm⁻¹"}
    comps = args.compressions.split(",")
    fns = {}
    for c in comps:
        fns[(c, "library")] = lambda c=c: codecs._exr_file(dict(ch), head, c)
        fns[(c, "strips")] = lambda c=c: codecs.exr_bytes(ch, head, compression=c)
    sizes = {}
    for c in comps:
        a, b = fns[(c, "library")](), fns[(c, "strips")]()
        assert a == b, f"{c}: the strips differ from the library's file"
        sizes[c] = len(a)
        del a, b
    t = med(fns, reps)
    zip_size = sizes.get("zip", max(sizes.values()))
    rows = [
        [c, t[(c, "library")], t[(c, "strips")], t[(c, "library")] / t[(c, "strips")], sizes[c] / 2**20,
         sizes[c] / zip_size]
        for c in comps
    ]  # fmt: skip
    print(f"\n## OpenEXR encode + write, {side}² × 2 float32 channels (medians of {reps} interleaved)\n")
    head_row = ["compression", "library, 1 thread, s", f"strips, {codecs.EXR_THREADS} threads, s (goal ≤ 2 s)"]
    print(md_table([*head_row, "speed-up", "MiB", "size ÷ ZIP"], rows))

    if args.no_json:
        print("\n" + load_line(None, monitor.foreign_cores()))
        return
    req = {
        "scene": {"kind": "zone_plate", "k": 3e9, "amplitude": 1, "offset": 0},
        "sensor": {"kind": "ccd", "rows": 256, "columns": 256, "pitch_m": 5e-6, "fill_factor": 1.0},
        "sampling": {"sampler": "jittered", "samples_per_pixel": 16, "seed": 1, "method": "monte_carlo"},
        "output_quantity": "filtered_radiance",
    }
    res = capture(req, Limits())
    new_b, old_b = res.to_json(), old_json(res.json_body())
    assert json.loads(new_b) == json.loads(old_b)
    tj = med(
        {
            "orjson": res.to_json,
            "stdlib json": lambda: old_json(res.json_body()),
            "capture": lambda: capture(req, Limits()),
        },
        reps,
    )
    print(f"\n## JSON of a 256² capture ({len(new_b) / 1e6:.2f} MB; medians of {reps} interleaved)\n")
    print(md_table(["encoder", "ms", "vs stdlib"], [[k, 1e3 * v, tj["stdlib json"] / v] for k, v in tj.items()]))
    print("\n" + load_line(None, monitor.foreign_cores()))


if __name__ == "__main__":
    main()
