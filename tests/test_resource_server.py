"""The real service as a child process (uvicorn): the worst request at each limit under an address-space cap,
health during large uploads, and what the server's headers reveal (issue 16, defects 3 and 9 and "Done when").

The memory cap is ``RLIMIT_AS`` of the service process, :data:`ADDRESS_SPACE_CAP` (3 GiB): measured, the service
reserves about 0.75 GiB of address space when it starts and about 1.05 GiB once Mitsuba's LLVM variant has
loaded a scene (VmPeak), so the cap leaves about 2 GiB for a request's own allocations.  Each request must be
answered with 200, 201, 413 or 422 and the process must still be running afterwards (a MemoryError would be a
500 and an allocation the kernel cannot back would kill it).  Peak figures are printed (``pytest -s``) and
recorded in docs/api.md.
"""

from __future__ import annotations

import base64
import io
import json
import threading
import time

import httpx
import numpy as np
import pytest
from service_process import peak_address_space_bytes, peak_rss_bytes, serve

pytestmark = pytest.mark.slow

ADDRESS_SPACE_CAP = 3 << 30
MiB = 1 << 20


def _exr(channels: dict[str, np.ndarray]) -> bytes:
    import OpenEXR  # noqa: PLC0415

    out = io.BytesIO()
    OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION}, channels).write(out)
    return out.getvalue()


def _png(width: int, height: int) -> bytes:
    from PIL import Image  # noqa: PLC0415

    buf = io.BytesIO()
    Image.fromarray((np.arange(width * height, dtype=np.uint32) % 251).astype(np.uint8).reshape(height, width)).save(
        buf, "PNG"
    )
    return buf.getvalue()


def _worst_requests() -> list[tuple[str, str, dict | bytes, dict]]:
    """(name, path, JSON body or raw bytes, headers) at each limit of the default settings."""
    big_xml = (
        '<scene version="3.0.0"><default name="big" value="'
        + "a" * (2 * MiB)
        + '"/><shape type="sphere">'
        + "".join(f'<string name="s{i}" value="$big"/>' for i in range(1000))
        + "</shape></scene>"
    )
    many_channels = _exr({f"c{i:03d}": np.zeros((512, 512), np.float16) for i in range(128)})
    return [
        (
            "capture at max_photosites (4096², 8 spp, exr)",
            "/v1/captures?format=exr",
            {
                "scene": {"kind": "checkerboard"},
                "sensor": {"kind": "ccd", "rows": 4096, "columns": 4096, "pitch_m": 1e-6},
                "sampling": {"samples_per_pixel": 8, "method": "monte_carlo"},
            },
            {},
        ),
        (
            "display of a 2048² PNG at max_display_pixels (oversampling 2: 4096² outputs, max_photosites)",
            "/v1/displays?format=exr",
            {
                "image": {"data_base64": base64.b64encode(_png(2048, 2048)).decode(), "format": "png"},
                "display": {"kind": "sample_and_hold"},
                "oversampling": 2,
                "sampling": {"samples_per_pixel": 8},
            },
            {},
        ),
        (
            "EXR display image of 128 channels",
            "/v1/displays",
            {
                "image": {"data_base64": base64.b64encode(many_channels).decode(), "format": "exr"},
                "display": {"kind": "sample_and_hold"},
            },
            {},
        ),
        (
            "XML with a 2 MiB default named 1000 times",
            "/v1/captures",
            {"scene": {"kind": "mitsuba", "xml": big_xml}, "sensor": {"kind": "ccd"}, "optics": {"kind": "pinhole"}},
            {},
        ),
        (
            "1 M unknown keys (11 MiB body)",
            "/v1/captures",
            json.dumps(
                {"scene": {"kind": "uniform"}, "sensor": {"kind": "ccd"}, **{f"k{i}": 0 for i in range(1 << 20)}}
            ).encode(),
            {"content-type": "application/json"},
        ),
        (
            "Poisson dart of 1 M points",
            "/v1/sampling/patterns",
            {"sampler": "poisson_disk", "method": "dart", "count": 1 << 20, "include_points": False},
            {},
        ),
        (
            "Poisson cells of 1 M points at max_pattern_points",
            "/v1/sampling/patterns",
            {"sampler": "poisson_disk", "method": "cells", "count": 1 << 20, "include_points": False, "f_max": 4},
            {},
        ),
        (
            "retina mosaic near max_cones",
            "/v1/retina/mosaics",
            {"field_deg": [10, 10], "center_ecc_deg": [10, 0], "f_max": 64},
            {},
        ),
        (
            "characterization with the largest ROI",
            "/v1/sensors/characterize",
            {"sensor": {"kind": "ccd", "rows": 512, "columns": 512}, "roi_rows": 512, "roi_columns": 512},
            {},
        ),
        (
            "aliasing at max_analysis_pixels",
            "/v1/analysis/aliasing",
            {"sample_grid": [256, 256], "output_grid": [2048, 2048], "images": False},
            {},
        ),
        (
            "3-D scene (Cornell box, 128², 64 spp)",
            "/v1/captures",
            {
                "scene": {"kind": "mitsuba", "builtin": "cornell_box"},
                "camera": {"origin": [0, 0, 3.9], "target": [0, 0, 0], "up": [0, 1, 0]},
                "sensor": {"kind": "ccd", "rows": 128, "columns": 128, "pitch_m": 5e-6},
                "optics": {"kind": "pinhole", "focal_length_m": 4.4e-4, "f_number": 8},
                "sampling": {"samples_per_pixel": 64, "seed": 1},
            },
            {},
        ),
        (
            "16 MiB OBJ of comment lines",
            "/v1/assets?format=obj",
            (b"#" * 63 + b"\n") * ((16 * MiB) // 64 - 2) + b"v 0 0 0\nf 1 1 1\n",
            {"content-type": "application/octet-stream"},
        ),
    ]


def test_worst_request_at_each_limit_under_a_memory_cap(tmp_path):
    env = {
        # run everything synchronously in the capped process (no job cluster): the worst case for one process
        "SENSORIUM_SYNC_MAX_SAMPLES": str(1 << 27),
        "SENSORIUM_REQUEST_DEADLINE_S": "600",
        "SENSORIUM_DATA_DIR": str(tmp_path / "data"),
    }
    rows = []
    with serve(tmp_path, env, address_space_bytes=ADDRESS_SPACE_CAP) as (url, proc):
        with httpx.Client(timeout=900) as client:
            for name, path, body, headers in _worst_requests():
                t0 = time.perf_counter()
                if isinstance(body, bytes):
                    r = client.post(url + path, content=body, headers=headers)
                else:
                    r = client.post(url + path, json=body)
                dt = time.perf_counter() - t0
                rows.append((name, r.status_code, dt, peak_rss_bytes(proc.pid), len(r.content)))
                assert proc.poll() is None, (
                    f"the service died on {name!r}: {(tmp_path / 'server.log').read_text()[-3000:]}"
                )
                assert r.status_code in (200, 201, 413, 422), (name, r.status_code, r.text[:500])
                assert len(r.content) < 512 * MiB
                assert client.get(url + "/v1/health").status_code == 200
            vm_peak = peak_address_space_bytes(proc.pid)
    print(f"\naddress-space cap {ADDRESS_SPACE_CAP / MiB:.0f} MiB, VmPeak {vm_peak / MiB:.0f} MiB")
    for name, status, dt, rss, size in rows:
        print(f"{status}  {dt:7.2f} s  peak RSS {rss / MiB:6.0f} MiB  {size / 1024:9.1f} kB  {name}")
    assert any(status == 200 for _, status, *_ in rows)


MAX_SAMPLES_CAPTURE = {
    "scene": {"kind": "zone_plate"},
    "sensor": {"kind": "ccd", "rows": 32, "columns": 64},
    "optics": {"kind": "thin_lens"},
    "sampling": {"samples_per_pixel": 65536, "method": "monte_carlo", "planner": False},
}


def test_capture_at_max_samples_under_a_memory_cap(tmp_path):
    """The issue's limit case (2048 photosites × 65 536 spp through a thin lens) must be a 200 under the cap."""
    env = {"SENSORIUM_SYNC_MAX_SAMPLES": str(1 << 27), "SENSORIUM_REQUEST_DEADLINE_S": "600"}
    with serve(tmp_path, {**env, "SENSORIUM_DATA_DIR": str(tmp_path / "data")}, ADDRESS_SPACE_CAP) as (url, proc):
        r = httpx.post(url + "/v1/captures?format=exr", json=MAX_SAMPLES_CAPTURE, timeout=900)
        alive = proc.poll() is None
        print(f"\nmax-samples capture: {r.status_code}, peak RSS {peak_rss_bytes(proc.pid) / MiB:.0f} MiB")
    assert alive
    assert r.status_code == 200, r.text[:300]


def test_health_stays_responsive_during_large_uploads(tmp_path):
    """Two clients uploading 16 MiB OBJ files of comment lines in a loop: /v1/health answers within a fraction of
    one upload's time (before the fix each upload's check ran on the event loop: health stalled for 3.5 s per
    upload, p50 2.95 s with two clients)."""
    obj = (b"#" * 63 + b"\n") * ((16 * MiB) // 64 - 2) + b"v 0 0 0\nf 1 1 1\n"
    stop = threading.Event()
    upload_s: list[float] = []

    with serve(tmp_path) as (url, proc):

        def uploader():
            with httpx.Client(timeout=300) as c:
                while not stop.is_set():
                    t0 = time.perf_counter()
                    r = c.post(url + "/v1/assets?format=obj", content=obj)
                    upload_s.append(time.perf_counter() - t0)
                    assert r.status_code in (201, 413, 422), r.text[:300]

        threads = [threading.Thread(target=uploader, daemon=True) for _ in range(2)]
        for t in threads:
            t.start()
        health_s = []
        with httpx.Client(timeout=60) as c:
            deadline = time.monotonic() + 20
            while time.monotonic() < deadline or len(upload_s) < 4:
                t0 = time.perf_counter()
                assert c.get(url + "/v1/health").status_code == 200
                health_s.append(time.perf_counter() - t0)
                time.sleep(0.05)
                if time.monotonic() > deadline + 120:
                    break
        stop.set()
        for t in threads:
            t.join(timeout=300)
        assert proc.poll() is None
        r = httpx.get(url + "/v1/health")
        assert "server" not in r.headers  # issue 16.9: no "server: uvicorn"
    up = float(np.median(upload_s))
    p50, worst = float(np.median(health_s)), float(np.max(health_s))
    print(f"\nupload median {up:.2f} s ({len(upload_s)} uploads); health p50 {p50 * 1000:.1f} ms, max {worst:.2f} s")
    assert len(upload_s) >= 4
    assert p50 < 0.1 * up, (p50, up)
