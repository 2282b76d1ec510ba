"""Large captures in bounded memory: the banded integration gives the whole-image bytes, float32 outputs for
OpenEXR are the float64 values rounded once, and the root-mean-square error summed in chunks is numpy's."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import service.app.integration as integration
from service import capture
from service.app.codecs import encode
from service.engine import bands
from service.engine.limits import Limits

ROOT = Path(__file__).resolve().parents[1]


def _request(sampler: str, rows: int, cols: int, spp: int, sensor: dict | None = None, quantity="filtered_radiance"):
    return {
        "scene": {"kind": "zone_plate", "k": 3e9, "amplitude": 1, "offset": 0},
        "sensor": sensor or {"kind": "ccd", "rows": rows, "columns": cols, "pitch_m": 5e-6, "fill_factor": 1.0},
        "sampling": {"sampler": sampler, "samples_per_pixel": spp, "seed": 3, "method": "monte_carlo"},
        "output_quantity": quantity,
    }


def _small_bands(monkeypatch, photosites: int = 5000) -> None:
    monkeypatch.setattr(integration, "BAND_PHOTOSITES", photosites)
    monkeypatch.setattr(bands, "BAND_PHOTOSITES", photosites)


@pytest.mark.parametrize(
    ("sampler", "rows", "cols", "spp"),
    [("jittered", 200, 150, 4), ("sobol", 131, 77, 16), ("multijittered", 130, 70, 8), ("random", 140, 50, 2)],
)
def test_bands_give_the_whole_image_bytes(monkeypatch, sampler, rows, cols, spp):
    """Several bands of rows (bands of 64 rows here, halos across their edges, stream blocks split between
    bands) give the same mean, std_error, dof and plan as one whole-image call; the float32 result for OpenEXR
    writes the same file."""
    req = _request(sampler, rows, cols, spp)
    whole = capture(req, Limits())
    _small_bands(monkeypatch)
    banded = capture(req, Limits())
    f32 = capture(req, Limits(), output_format="exr")
    assert rows > 64 and rows * cols > 5000  # bands of 64 rows: more than one
    assert np.array_equal(whole.mean, banded.mean)
    assert np.array_equal(whole.std_error, banded.std_error, equal_nan=True)
    assert np.array_equal(whole.std_error_dof, banded.std_error_dof, equal_nan=True)
    assert whole.plan == banded.plan == f32.plan
    assert f32.mean.dtype == np.float32 and f32.std_error.dtype == np.float32 and f32.std_error_dof is None
    assert np.array_equal(f32.mean, whole.mean.astype(np.float32))
    assert whole.estimated_rmse == f32.estimated_rmse
    assert encode(whole, "exr") == encode(banded, "exr") == encode(f32, "exr")
    assert json.loads(encode(whole, "json"))["std_error"] == json.loads(encode(banded, "json"))["std_error"]


def test_bands_on_a_colour_mosaic_and_counts(monkeypatch):
    """A Bayer mosaic (the 5 × 5 neighbourhoods are same-class, period 2 × 2, so the halo is 4 rows) in
    electrons: float64 until the counts are formed, then rounded once for OpenEXR."""
    sensor = {"preset": "imx363", "rows": 150, "columns": 96}
    req = {**_request("jittered", 0, 0, 4, sensor=sensor, quantity="electrons"), "exposure_s": 0.01}
    req["scene"] = {"kind": "zone_plate", "k": 3e9, "amplitude": 0.001, "offset": 0.002}
    whole = capture(req, Limits())
    _small_bands(monkeypatch, 3000)
    f32 = capture(req, Limits(), output_format="exr")
    assert f32.mean.dtype == np.float32
    assert whole.plan == f32.plan
    assert encode(whole, "exr") == encode(f32, "exr")


def test_grid_sampler_in_bands_reports_no_error(monkeypatch):
    """The deterministic grid sampler: no error estimate (NaN, no RMSE) in bands as in one piece."""
    _small_bands(monkeypatch)
    res = capture(_request("grid", 120, 100, 4), Limits(), output_format="exr")
    assert np.all(np.isnan(res.std_error)) and res.estimated_rmse is None
    assert res.plan["error_degrees_of_freedom"] is None


@pytest.mark.parametrize("shape", [(24, 20), (3,), (1000, 1000), (1024, 1024), (7, 13, 3)])
def test_square_mean_is_numpys_nanmean_below_a_chunk(shape):
    rng = np.random.default_rng(1)
    x = rng.random(shape) * 1e-3
    x.reshape(-1)[::7] = np.nan
    assert bands.rms(x) == float(np.sqrt(np.nanmean(x * x)))
    x32 = x.astype(np.float32)
    assert bands.rms(x32) == float(np.sqrt(np.nanmean(np.square(x32, dtype=np.float64))))


def test_square_mean_does_not_depend_on_how_the_values_arrive():
    x = np.random.default_rng(2).random(3 * bands.CHUNK + 5)
    acc = bands.SquareMean()
    for i in range(0, x.size, 123457):
        acc.add(x[i : i + 123457])
    assert acc.value() == bands.rms(x)
    assert abs(acc.value() - float(np.sqrt(np.mean(x * x)))) < 1e-15
    assert bands.rms(np.full(4, np.nan)) is None and bands.rms(np.zeros(0)) is None


_CHILD = textwrap.dedent(
    """
    import json, resource, sys, tempfile, threading, time
    from service import capture
    from service.engine.limits import Limits
    side, spp = int(sys.argv[1]), int(sys.argv[2])
    def request(n):
        return {"scene": {"kind": "zone_plate", "k": 3e9, "amplitude": 1, "offset": 0},
                "sensor": {"kind": "ccd", "rows": n, "columns": n, "pitch_m": 5e-6, "fill_factor": 1.0},
                "sampling": {"sampler": "jittered", "samples_per_pixel": spp, "seed": 0, "method": "monte_carlo"},
                "output_quantity": "filtered_radiance"}
    with tempfile.TemporaryFile() as f:  # the same path at 64²: every kernel compiled or loaded first
        capture(request(64), Limits(), output_format="exr").write_exr(f)
    page = resource.getpagesize()
    peak, done = [0], threading.Event()
    def sample():  # resident set while the large capture runs (the compile's high-water mark excluded)
        while not done.is_set():
            with open("/proc/self/statm") as s:
                peak[0] = max(peak[0], int(s.read().split()[1]) * page)
            time.sleep(0.005)
    t = threading.Thread(target=sample); t.start()
    lim = Limits(max_photosites=side * side, max_samples=max(2**27, side * side * spp))
    with tempfile.TemporaryFile() as f:  # as POST /v1/captures?format=exr streams it
        size = capture(request(side), lim, output_format="exr").write_exr(f)
    done.set(); t.join()
    print(json.dumps({"peak_mib": peak[0] / 2**20, "bytes": size,
                      "high_water_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
    """
)


@pytest.mark.parametrize(
    ("side", "spp", "bound_mib"),
    [
        pytest.param(8192, 4, 1536, marks=pytest.mark.slow),
        pytest.param(16384, 1, 3072, marks=pytest.mark.slow),
    ],
)
def test_large_capture_to_exr_stays_within_its_memory_bound(side, spp, bound_mib):
    """8192² × 4 spp and 16384² × 1 spp captured and written to OpenEXR (strip by strip to a temporary file, as
    the HTTP route does) in a fresh process: peak resident set under 1.5 GiB and 3 GiB (the float64 result
    alone would be 1.5 GiB and 6 GiB).  The resident set is sampled while the large capture runs, after a 64²
    capture of the same request in the same process, and numba's on-disk cache is filled first by a 64²
    capture in a process of its own: the bound is the capture's, not the one-time JIT compilation's.  A
    compile in the measured process leaves LLVM's freed arenas resident (glibc keeps them): in a fresh clone,
    whose cache is empty, the 8192² case peaked above 1536 MiB with the compile in-process and at 1431 MiB with
    a filled cache (the Docker image compiles at build time)."""
    warm = subprocess.run(
        [sys.executable, "-c", _CHILD, "64", str(spp)], cwd=ROOT, capture_output=True, text=True, timeout=900
    )
    assert warm.returncode == 0, warm.stderr[-2000:]
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, str(side), str(spp)], cwd=ROOT, capture_output=True, text=True, timeout=900
    )
    assert out.returncode == 0, out.stderr[-2000:]
    got = json.loads(out.stdout.strip().splitlines()[-1])
    assert got["bytes"] > 2 * side * side  # the mean at least: float32 Monte Carlo noise barely compresses
    assert got["peak_mib"] < bound_mib, got


def test_large_bodies_are_streamed_with_the_same_bytes(monkeypatch, client):
    """OpenEXR through a temporary file and JSON in slices: the bytes encode() gives, with Content-Length."""
    import api.responses
    import api.routers.simulate

    monkeypatch.setattr(api.routers.simulate, "EXR_FILE_MIN_PIXELS", 1000)
    monkeypatch.setattr(api.responses, "STREAM_CHUNK_BYTES", 4096)
    req = _request("jittered", 48, 40, 4)
    ref = capture(req, Limits())
    r = client.post("/v1/captures?format=exr", json=req)
    assert r.status_code == 200 and r.headers["content-type"] == "image/x-exr"
    assert r.content == encode(ref, "exr") and int(r.headers["content-length"]) == len(r.content)
    monkeypatch.setattr(api.responses, "STREAM_MIN_BYTES", 1000)
    r = client.post("/v1/captures", json=req)
    body, want = r.json(), json.loads(encode(ref, "json"))
    for k in ("timing_s", "timings_s"):
        body.pop(k), want.pop(k)
    assert r.status_code == 200 and body == want and int(r.headers["content-length"]) == len(r.content)
