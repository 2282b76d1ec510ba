"""Issue 16 (defects 2–9): limits checked before decoding, bounded expansion and error bodies, crash leftovers,
physical ranges, no NaN in a 200, cost models, the contract's gaps and what responses reveal.

Each test is a reproducer of the issue that failed before the fix.  The real app (FastAPI TestClient), the real
OpenEXR and Pillow codecs and the real asset store; memory is measured with tracemalloc (NumPy's buffers are
traced), not assumed.  Server-level tests (uvicorn in a subprocess, a memory cap) are in
tests/test_resource_server.py.
"""

from __future__ import annotations

import base64
import gzip
import io
import json
import os
import tempfile
import tracemalloc

import numpy as np
import pytest
from fastapi.testclient import TestClient

from api.app import create_app
from display_models.spec import ImageSpec
from service.app.images import image_code_values
from service.app.settings import get_settings
from service.engine import poisson
from service.engine.limits import Limits
from service.scenes3d import assets
from service.scenes3d.config import overridden
from service.scenes3d.xml_scene import xml_to_dict

JSON = {"content-type": "application/json"}
get_settings()  # configures the 3-D layer before it is overridden below


def _exr(channels: dict[str, np.ndarray]) -> bytes:
    import OpenEXR  # noqa: PLC0415  (the real codec, as the service uses it)

    out = io.BytesIO()
    OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION}, channels).write(out)
    return out.getvalue()


@pytest.fixture
def store(tmp_path):
    """A fresh asset directory for the block (the 3-D layer's configuration, restored after)."""
    with overridden(asset_dir=str(tmp_path / "assets")) as cfg:
        yield cfg


@pytest.fixture
def app_client(store):
    return TestClient(create_app(limits=Limits()), raise_server_exceptions=False)


# ---------------------------------------------------------------- 2: headers before decoding
def test_exr_display_image_over_the_pixel_limit_is_refused_from_its_header(assert_problem):
    """A 0.03 MiB EXR of 1024² pixels against a 256² limit: 413 before the pixels are decoded (before the fix
    the whole image was decoded to float64 first, +8 MiB here; +512 MiB for the issue's 16384² file)."""
    data = _exr({"Y": np.zeros((1024, 1024), np.float16)})
    spec = ImageSpec(data_base64=base64.b64encode(data).decode(), format="exr")
    tracemalloc.start()
    try:
        with pytest.raises(Exception) as exc:
            image_code_values(spec, Limits(max_display_pixels=256 * 256))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert getattr(exc.value, "status", None) == 413, exc.value
    assert peak < 2 * 1024 * 1024, f"{peak} bytes traced while refusing"


def test_exr_display_image_with_many_channels_is_refused_from_its_header():
    """128 channels of 64² pixels (within the pixel limit 128²): 413 from channels × pixels, nothing decoded."""
    data = _exr({f"c{i:03d}": np.zeros((64, 64), np.float16) for i in range(128)})
    spec = ImageSpec(data_base64=base64.b64encode(data).decode(), format="exr")
    tracemalloc.start()
    try:
        with pytest.raises(Exception) as exc:
            image_code_values(spec, Limits(max_display_pixels=128 * 128))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert getattr(exc.value, "status", None) == 413 and "channels" in exc.value.message, exc.value
    assert peak < 1024 * 1024, f"{peak} bytes traced while refusing"


def test_exr_display_image_still_decodes():
    """The header check does not refuse an ordinary RGB image, and the values come through (exact in half)."""
    rgb = {c: np.full((4, 6), v, np.float16) for c, v in zip("RGB", (0.25, 0.5, 0.75))}
    spec = ImageSpec(data_base64=base64.b64encode(_exr(rgb)).decode(), format="exr", dtype="float")
    arr = image_code_values(spec, Limits())
    assert arr.shape == (4, 6, 3) and np.allclose(arr[0, 0], [0.25, 0.5, 0.75])


def test_exr_asset_with_many_channels_is_refused_at_upload(app_client, assert_problem):
    """An EXR asset's channels count: 128 channels × 256² pixels against a 256² pixel limit → 413 (before the
    fix it was stored, and a bitmap naming it decoded every channel: +1019 MiB for the issue's 2048² file)."""
    with overridden(max_asset_pixels=256 * 256):
        data = _exr({f"c{i:03d}": np.zeros((256, 256), np.float16) for i in range(128)})
        body = assert_problem(app_client.post("/v1/assets", content=data), 413, "body")
    assert "channels" in body["detail"][0]["message"]
    ok = _exr({c: np.zeros((256, 256), np.float16) for c in "RGBA"})
    with overridden(max_asset_pixels=256 * 256):
        assert app_client.post("/v1/assets", content=ok).status_code == 201


def _xml_with_defaults(value_chars: int, references: int) -> str:
    refs = "".join(f'<string name="s{i}" value="$big"/>' for i in range(references))
    return (
        f'<scene version="3.0.0"><default name="big" value="{"a" * value_chars}"/>'
        f'<shape type="sphere">{refs}</shape></scene>'
    )


def test_xml_default_expansion_is_bounded_before_expanding():
    """A 1 MiB default named 1000 times would expand to 1 GiB: 413 naming the attribute, and tracemalloc sees
    less than the document's own size more (before the fix: +2 GiB for the issue's case, and a MemoryError →
    500 with 1 M references)."""
    text = _xml_with_defaults(1 << 20, 1000)
    tracemalloc.start()
    try:
        with pytest.raises(Exception) as exc:
            xml_to_dict(text)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert getattr(exc.value, "status", None) == 413 and "expanding" in exc.value.message, exc.value
    assert peak < 8 * len(text), f"{peak} bytes traced for a {len(text)}-character document"


def test_xml_defaults_within_the_bound_still_expand():
    d = xml_to_dict(_xml_with_defaults(8, 3))
    shape = next(v for v in d.values() if isinstance(v, dict) and v.get("type") == "sphere")
    assert shape["s0"] == shape["s2"] == "a" * 8


def test_oversized_xml_is_413_as_documented(client, assert_problem, capture_body):
    """4 MiB + 1 of XML: 413 too_large (the docs' limit), not a 422 from the schema's string length."""
    xml = '<scene version="3.0.0">' + " " * (4 * 1024 * 1024) + "</scene>"
    body = capture_body(scene={"kind": "mitsuba", "xml": xml}, optics={"kind": "pinhole"})
    assert_problem(client.post("/v1/captures", json=body), 413, "scene.xml")


def test_a_million_keys_are_refused_before_validation(client, assert_problem):
    """1 M unknown keys (11 MiB): 413 before pydantic builds one error per key (before: 15 s and a 60 MiB 422;
    with only the error list capped, the resource test measured 38 s and +1 GiB RSS)."""
    keys = b",".join(b'"k%d":0' % i for i in range(1 << 20))
    body = b'{"scene": {"kind": "uniform"}, "sensor": {"kind": "ccd"}, ' + keys + b"}"
    out = assert_problem(client.post("/v1/captures", content=body, headers=JSON), 413, "body")
    assert "keys" in out["detail"][0]["message"]


def test_error_items_are_capped_and_the_rest_counted(client, capture_body):
    """10 000 unknown keys: 20 items and ``omitted`` (before: one item per key — 60 MiB for 1 M keys)."""
    body = capture_body(**{f"unknown_{i}": i for i in range(10_000)})
    r = client.post("/v1/captures", json=body)
    assert r.status_code == 422
    out = r.json()
    assert len(out["detail"]) == 20 and out["omitted"] == 10_000 - 20, (len(out["detail"]), out.get("omitted"))
    assert len(r.content) < 10_000


# ---------------------------------------------------------------- 4: crash leftovers
def _dead_pid() -> int:
    pid = os.fork()
    if pid == 0:
        os._exit(0)
    os.waitpid(pid, 0)
    return pid


def test_part_files_of_dead_processes_are_removed_at_start_up(store):
    d = assets.asset_dir()
    dead = os.path.join(d, f"{_dead_pid()}-{'0' * 16}.part")
    legacy = os.path.join(d, "tmpab12cd.obj.part")  # the old mkstemp names of a killed upload
    live = os.path.join(d, f"1-{'1' * 16}.part")  # pid 1 exists: its upload may be in flight
    scratch = os.path.join(assets.scratch_dir(), f"{_dead_pid()}-{'2' * 16}.exr.part")
    for p in (dead, legacy, live, scratch):
        with open(p, "wb") as fh:
            fh.write(b"x" * 100)
    create_app(limits=Limits())
    assert not os.path.exists(dead) and not os.path.exists(legacy) and not os.path.exists(scratch)
    assert os.path.exists(live)


def test_only_committed_assets_count_towards_the_quota(app_client, store, assert_problem):
    """A 10 kB partial upload (of a live process) and a 1 kB quota: a 32-byte upload is still accepted (before
    the fix the partial bytes counted and it got 413 "the asset store is full"); committed bytes do count."""
    with open(os.path.join(assets.asset_dir(), f"1-{'3' * 16}.part"), "wb") as fh:
        fh.write(b"x" * 10_000)
    spd = b"400 1\n500 2\n" + b"#" * 20
    with overridden(max_assets_total_bytes=1000):
        r = app_client.post("/v1/assets?format=spd", content=spd)
        assert r.status_code == 201, r.text
        assert assets.committed_bytes() == len(spd)
        big = b"400 1\n500 2\n" + b"#" * 990
        assert_problem(app_client.post("/v1/assets?format=spd", content=big), 413, "body")
    assert [a["bytes"] for a in app_client.get("/v1/assets").json()["assets"]] == [len(spd)]


def test_no_temporary_file_outside_the_service_directory(app_client, tmp_path, monkeypatch, client):
    """EXR display decodes, EXR encodes and uploads never use the system temp dir: they work with it missing
    (before the fix both EXR paths wrote the data there, and a kill -9 left the user's upload behind)."""
    sys_tmp = tmp_path / "system-tmp-that-does-not-exist"
    monkeypatch.setattr(tempfile, "tempdir", str(sys_tmp))
    rgb = {c: np.full((8, 8), 0.5, np.float16) for c in "RGB"}
    body = {
        "image": {"data_base64": base64.b64encode(_exr(rgb)).decode(), "format": "exr", "dtype": "float"},
        "display": {"kind": "sample_and_hold"},
        "oversampling": 2,
    }
    r = client.post("/v1/displays?format=exr", json=body)
    assert r.status_code == 200, r.text[:300]
    assert r.content.startswith(b"\x76\x2f\x31\x01")
    assert app_client.post("/v1/assets", content=_exr(rgb)).status_code == 201
    assert not sys_tmp.exists()
    assert not any(n.endswith(".part") for n in os.listdir(assets.asset_dir()))


# ---------------------------------------------------------------- 5 and 6: physical ranges, no NaN in a 200
@pytest.mark.parametrize(
    "patch,field",
    [
        ({"optics": {"kind": "pinhole", "focal_length_m": 5e-324}}, "optics.focal_length_m"),  # was a 500
        ({"optics": {"kind": "pinhole", "focal_length_m": 1e-7}}, "optics.focal_length_m"),
        ({"optics": {"kind": "thin_lens", "focal_length_m": 5e-324}}, "optics.focal_length_m"),
        ({"scene": {"kind": "checkerboard", "square_m": 1e-315}}, "scene.square_m"),  # was NaN in a 200
        ({"scene": {"kind": "checkerboard", "square_m": 1e-13}}, "scene.square_m"),
        ({"exposure_s": 5e-324}, "exposure_s"),
        ({"scene": {"kind": "uniform", "radiance": 5e-324}}, "scene.radiance"),
    ],
)
def test_meaningless_magnitudes_are_422(client, assert_problem, capture_body, patch, field):
    assert_problem(client.post("/v1/captures", json=capture_body(**patch)), 422, field)


def test_characterization_with_a_subnormal_exposure_is_422(client, assert_problem):
    """exposure_s 5e-324 gave 81 nulls in a 200 before the fix."""
    body = {"sensor": {"kind": "ccd", "rows": 16, "columns": 16}, "exposure_s": 5e-324}
    assert_problem(client.post("/v1/sensors/characterize", json=body), 422, "exposure_s")


def test_smallest_accepted_magnitudes_give_finite_results(client, capture_body):
    """At the new minima (1 µm focal length, 1 pm squares) the 200 carries no NaN."""
    for patch in (
        {"optics": {"kind": "pinhole", "focal_length_m": 1e-6, "scene_distance_m": 1e-6}},
        {"scene": {"kind": "checkerboard", "square_m": 1e-12}, "sampling": {"method": "monte_carlo"}},
    ):
        r = client.post("/v1/captures", json=capture_body(**patch))
        assert r.status_code == 200, r.text[:300]
        mean = np.array(r.json()["mean"], dtype=float)
        assert np.all(np.isfinite(mean)), patch


# ---------------------------------------------------------------- 7: cost models
def test_dart_pattern_of_a_million_points_is_refused_before_running(client, assert_problem):
    """Accepted before the fix (about 75 min); now 413 naming count and the setting."""
    body = {"sampler": "poisson_disk", "method": "dart", "count": 1 << 20, "include_points": False}
    out = assert_problem(client.post("/v1/sampling/patterns", json=body), 413, "count")
    assert "SENSORIUM_MAX_PATTERN_WORK" in out["detail"][0]["message"]
    body = {"sampler": "poisson_disk", "method": "dart", "radius": 1e-3, "include_points": False}
    assert_problem(client.post("/v1/sampling/patterns", json=body), 413, "radius")


def test_aliasing_with_a_huge_chirp_rate_is_refused_at_once(client, assert_problem):
    """k = 1e16 rad/m² at a 1 m pitch: the refinement search counted up to ~10¹⁶ before the limit check (found by
    Schemathesis: a request still running after 9 minutes); now 413 naming output_grid."""
    body = {"zone_plate": {"k": 1e16, "pitch_m": 1.0}, "images": False}
    assert_problem(client.post("/v1/analysis/aliasing", json=body), 413, "output_grid")


def test_cost_model_admits_what_the_fast_generators_can_do():
    lim = Limits()
    assert poisson.work_units("cells", lim.max_pattern_points) <= lim.max_pattern_work
    assert poisson.work_units("bridson", 1_000_000) <= lim.max_pattern_work
    assert poisson.work_units("dart", 20_000) <= lim.max_pattern_work < poisson.work_units("dart", 40_000)


# ---------------------------------------------------------------- 8: the contract
@pytest.mark.parametrize(
    "patch,field",
    [
        ({"sampling": {"samples_per_pixel": True}}, "sampling.samples_per_pixel"),
        ({"sampling": {"planner": 0}}, "sampling.planner"),
        ({"sampling": {"samples_per_pixel": 4.0}}, "sampling.samples_per_pixel"),
        ({"sampling": {"seed": "3"}}, "sampling.seed"),
        ({"sensor": {"kind": "ccd", "rows": 8.0, "columns": 8}}, "sensor.rows"),
        ({"scene": {"kind": "uniform", "radiance": True}}, "scene.radiance"),
        ({"scene": {"kind": "uniform", "radiance": "1.5"}}, "scene.radiance"),
        ({"scene": {"kind": "checkerboard", "phase_m": [0.0, False]}}, "scene.phase_m"),
    ],
)
def test_strict_types(client, assert_problem, capture_body, patch, field):
    assert_problem(client.post("/v1/captures", json=capture_body(**patch)), 422, field)


def test_integers_for_numbers_stay_accepted(client, capture_body):
    r = client.post("/v1/captures", json=capture_body(scene={"kind": "uniform", "radiance": 2}, exposure_s=1))
    assert r.status_code == 200, r.text[:300]


def test_strict_types_elsewhere(client, assert_problem):
    body = {"sensor": {"kind": "ccd", "rows": 16, "columns": 16}, "steps": 20.0}
    assert_problem(client.post("/v1/sensors/characterize", json=body), 422, "steps")
    body = {"sampler": "random", "count": True}
    assert_problem(client.post("/v1/sampling/patterns", json=body), 422, "count")
    body = {"image": {"values": [[0]]}, "display": {"kind": "sample_and_hold"}, "oversampling": 2.0}
    assert_problem(client.post("/v1/displays", json=body), 422, "oversampling")


@pytest.mark.parametrize(
    "content,headers",
    [
        (b"[" * 100_000 + b"]" * 100_000, JSON),  # nested deeper than the JSON parser allows
        (gzip.compress(b'{"scene": {"kind": "uniform"}}'), {**JSON, "content-encoding": "gzip"}),
    ],
)
def test_unparseable_bodies_are_documented_errors(client, assert_problem, content, headers):
    r = client.post("/v1/captures", content=content, headers=headers)
    assert r.status_code in (400, 422), r.status_code
    assert_problem(r, r.status_code, "body")
    documented = client.get("/openapi.json").json()["paths"]["/v1/captures"]["post"]["responses"]
    assert str(r.status_code) in documented


def test_every_png_endpoint_documents_png(client):
    spec = client.get("/openapi.json").json()
    for path, ops in spec["paths"].items():
        for method, op in ops.items():
            fmt = next((p for p in op.get("parameters", []) if p["name"] == "format"), None)
            if fmt is None or "png" not in json.dumps(fmt["schema"]) or path == "/v1/assets":
                continue  # (an asset's format is the upload's)
            assert "image/png" in op["responses"]["200"]["content"], (method, path)
    filt = spec["paths"]["/v1/filters/{name}"]["get"]["responses"]["200"]["content"]
    assert "image/png" in filt  # takes format as a free query parameter


def test_every_error_status_is_documented_with_the_error_schema(client):
    spec = client.get("/openapi.json").json()
    for path, ops in spec["paths"].items():
        for method, op in ops.items():
            for status, resp in op["responses"].items():
                if status.startswith(("4", "5")):
                    ref = resp["content"]["application/json"]["schema"]["$ref"]
                    assert ref.endswith("/ErrorResponse"), (method, path, status)


def test_png_decompression_bomb_is_413(client, assert_problem):
    """A 16 kB PNG declaring 20 000² pixels (over Pillow's bomb threshold): 413, not a 422 with Pillow's text."""
    from PIL import Image  # noqa: PLC0415

    buf = io.BytesIO()
    Image.new("1", (20_000, 20_000)).save(buf, "PNG")
    body = {
        "image": {"data_base64": base64.b64encode(buf.getvalue()).decode(), "format": "png"},
        "display": {"kind": "sample_and_hold"},
    }
    out = assert_problem(client.post("/v1/displays", json=body), 413, "image.data_base64")
    assert "decompression" not in json.dumps(out).lower()


def test_405_carries_allow(client, assert_problem):
    r = client.put("/v1/health")
    assert_problem(r, 405, "method")
    assert r.headers["allow"] == "GET, HEAD"
    # every method of the path, not only those of the first route Starlette matched
    assert client.options("/v1/assets").headers["allow"] == "GET, HEAD, POST"
    assert client.options("/v1/sensors/characterize").headers["allow"] == "POST"


# ---------------------------------------------------------------- 9: exposure
def test_scene_listing_names_no_version_or_library(client):
    r = client.get("/v1/scenes")
    assert r.status_code == 200
    text = r.text
    renderer = r.json()["mitsuba"]["renderer"]
    assert "version" not in renderer
    assert ".so" not in text and "libLLVM-" not in text and "llvm_path" not in text


def test_health_reports_versions_only_when_enabled(monkeypatch, client):
    body = client.get("/v1/health").json()
    assert body["status"] == "ok" and "version" not in body and "mitsuba_version" not in body
    monkeypatch.setenv("SENSORIUM_EXPOSE_VERSIONS", "true")
    get_settings.cache_clear()
    try:
        body = client.get("/v1/health").json()
    finally:
        monkeypatch.delenv("SENSORIUM_EXPOSE_VERSIONS")
        get_settings.cache_clear()
    assert body["status"] == "ok" and body["version"] and body["mitsuba_version"]


def test_memory_error_is_413_and_the_service_goes_on(make_client, assert_problem):
    """An allocation the process may not make (an address-space or container limit) is refused as too large, not
    a 500; the next request is served."""
    c = make_client()

    def greedy():
        raise MemoryError("Unable to allocate 2.00 GiB")

    c.app.add_api_route("/v1/_test_greedy", greedy, methods=["GET"])
    body = assert_problem(c.get("/v1/_test_greedy"), 413, "body")
    assert "2.00 GiB" not in json.dumps(body)
    assert c.get("/v1/health").status_code == 200
