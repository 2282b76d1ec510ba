"""HTTP contract of the Sensorium API: POST /v1/captures, POST /v1/displays, GET /v1/health, docs.

Runs against the real app (``create_app``) through TestClient.  Expected physical values
are computed independently here (closed forms, sRGB EOTF, D65 chromaticity), never with
the engine's own helpers.
"""

from __future__ import annotations

import base64
import copy
import io
import json
import math

import numpy as np
import OpenEXR
import pytest
from PIL import Image
from scipy.constants import c as SPEED_OF_LIGHT
from scipy.constants import h as PLANCK

SAMPLERS = ["grid", "random", "jittered", "poisson_disk", "sobol"]

SCENES = {
    "zone_plate": {"kind": "zone_plate", "k": 3e9, "amplitude": 1, "offset": 0},
    "uniform": {"kind": "uniform", "radiance": 2.5},
    "checkerboard": {"kind": "checkerboard", "square_m": 7e-6},
    "slanted_edge": {"kind": "slanted_edge", "angle_deg": 5, "contrast": 0.5},
}


def srgb_decode(code: np.ndarray) -> np.ndarray:
    """IEC 61966-2-1 EOTF of code values in [0, 1], written out here independently."""
    v = np.asarray(code, dtype=np.float64)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def read_exr(content: bytes, tmp_path, name: str = "out.exr"):
    path = tmp_path / name
    path.write_bytes(content)
    f = OpenEXR.File(str(path), separate_channels=True)
    channels = {k: np.array(v.pixels) for k, v in f.channels().items()}
    return f.header(), channels


def png_b64(arr: np.ndarray, mode: str) -> str:
    buf = io.BytesIO()
    Image.fromarray(arr, mode=mode).save(buf, format="PNG")
    return base64.b64encode(buf.getvalue()).decode()


# ---------------------------------------------------------------- service endpoints
def test_health(client):
    r = client.get("/v1/health")
    assert r.status_code == 200
    body = r.json()
    assert body["status"] == "ok"
    assert "version" not in body and "mitsuba_version" not in body  # only with SENSORIUM_EXPOSE_VERSIONS (16.9)


def test_openapi_lists_simulation_routes(client):
    r = client.get("/openapi.json")
    assert r.status_code == 200
    spec = r.json()
    paths = spec["paths"]
    assert "post" in paths["/v1/captures"]
    assert "post" in paths["/v1/displays"]
    assert "get" in paths["/v1/health"]
    # the format query parameter is documented on both simulation routes
    for route in ("/v1/captures", "/v1/displays"):
        names = [p["name"] for p in paths[route]["post"].get("parameters", [])]
        assert "format" in names, (route, names)


def test_docs_page_is_html(client):
    r = client.get("/docs")
    assert r.status_code == 200
    assert r.headers["content-type"].startswith("text/html")
    assert "<html" in r.text.lower()
    assert "openapi.json" in r.text


# ---------------------------------------------------------------- captures: JSON shape
@pytest.mark.parametrize("scene", list(SCENES))
def test_capture_json_keys_and_shapes(client, capture_body, assert_ok, scene):
    body = capture_body(scene=SCENES[scene])
    rows, cols = body["sensor"]["rows"], body["sensor"]["columns"]
    data = assert_ok(client.post("/v1/captures", json=body)).json()
    for key in ("shape", "quantity", "units", "mean", "std_error", "plan", "timing_s", "estimated_rmse"):
        assert key in data, key
    assert data["shape"] == [rows, cols]
    assert data["quantity"] == "filtered_radiance"
    assert isinstance(data["units"], str) and data["units"]
    mean = np.array(data["mean"], dtype=float)
    se = np.array(data["std_error"], dtype=float)
    assert mean.shape == (rows, cols)
    assert se.shape == mean.shape
    assert np.all(np.isfinite(mean))
    assert np.all(se >= 0)
    plan = data["plan"]
    for key in (
        "dimensions",
        "sampled_dimensions",
        "samples_per_pixel",
        "samples_used",
        "sampler",
        "replicates",
        "method",
        "error_model",
    ):
        assert key in plan, key
    assert plan["samples_per_pixel"] == 16
    assert plan["sampler"] == "sobol"
    assert plan["method"] == "monte_carlo"
    assert set(plan["dimensions"]) == {"area", "direction", "time", "wavelength"}
    assert plan["dimensions"]["area"]["status"] == "sampled" and plan["sampled_dimensions"] == ["area"]
    for dim in ("direction", "time", "wavelength"):  # static grey scene, contact imaging
        assert plan["dimensions"][dim]["status"] in ("dropped", "exact") and plan["dimensions"][dim]["reason"]
    assert plan["replicates"] >= 2 and 16 % plan["replicates"] == 0
    assert isinstance(data["timing_s"], float) and data["timing_s"] >= 0
    # estimated_rmse = sqrt(mean(std_error²))
    assert data["estimated_rmse"] == pytest.approx(math.sqrt(float(np.mean(se * se))), rel=1e-9, abs=1e-300)
    if scene != "uniform":
        assert np.ptp(mean) > 0  # a non-uniform scene gives a non-constant image


def test_capture_values_follow_scene(client, capture_body, assert_ok):
    """Slanted edge: bright side to the right, values between the dark and bright radiance."""
    body = capture_body(scene={"kind": "slanted_edge", "angle_deg": 5, "contrast": 0.5, "mean_radiance": 1.0})
    mean = np.array(assert_ok(client.post("/v1/captures", json=body)).json()["mean"])
    assert np.all(mean >= 0.5 - 1e-12) and np.all(mean <= 1.5 + 1e-12)
    assert mean[:, 0].max() == pytest.approx(0.5)
    assert mean[:, -1].min() == pytest.approx(1.5)


@pytest.mark.parametrize("sampler", SAMPLERS)
def test_uniform_filtered_radiance_is_exact_for_every_sampler(client, capture_body, assert_ok, sampler):
    body = capture_body(
        scene={"kind": "uniform", "radiance": 2.5},
        sampling={"method": "monte_carlo", "sampler": sampler, "samples_per_pixel": 16, "seed": 5},
    )
    data = assert_ok(client.post("/v1/captures", json=body)).json()
    mean = np.array(data["mean"])
    assert mean.shape == (12, 20)
    assert np.all(mean == 2.5)
    if sampler == "grid":  # deterministic: no statistical error, null with the reason in the plan
        assert all(v is None for row in data["std_error"] for v in row)
        assert "no error estimate" in data["plan"]["error_model"]
        assert data["estimated_rmse"] is None
    else:
        assert np.all(np.array(data["std_error"], dtype=float) == 0.0)
    assert data["plan"]["sampler"] == sampler


def test_single_replicate_std_error_is_null(client, capture_body, assert_ok):
    body = capture_body(sampling={"method": "monte_carlo", "sampler": "random", "samples_per_pixel": 1, "seed": 2})
    data = assert_ok(client.post("/v1/captures", json=body)).json()
    assert np.array(data["mean"]).shape == (12, 20)
    assert len(data["std_error"]) == 12 and all(len(r) == 20 for r in data["std_error"])
    assert all(v is None for row in data["std_error"] for v in row)
    assert data["estimated_rmse"] is None


def _electrons_closed_form(L, sensor, exposure_s):
    pitch = sensor["pitch_m"]
    area = pitch * pitch * sensor.get("fill_factor", 1.0)
    n = sensor.get("f_number", 2.8)
    solid = math.pi if n is None else math.pi / (1.0 + 4.0 * n * n)
    l1, l2 = sensor.get("wavelength_range_nm", (400.0, 700.0))
    qe = sensor.get("quantum_efficiency", 0.6)
    return L * area * solid * exposure_s * qe * (l2 * l2 - l1 * l1) / 2.0 * 1e-9 / (PLANCK * SPEED_OF_LIGHT)


@pytest.mark.parametrize(
    "sensor_extra",
    [
        {},
        {"f_number": 4.0, "quantum_efficiency": 0.8, "wavelength_range_nm": [450, 650], "fill_factor": 0.6},
        {"f_number": None, "pitch_m": 3.3e-6},
    ],
    ids=["defaults", "custom", "hemisphere"],
)
def test_uniform_electrons_closed_form(client, capture_body, assert_ok, sensor_extra):
    body = capture_body(scene={"kind": "uniform", "radiance": 2.5}, output_quantity="electrons", exposure_s=0.02)
    body["sensor"].update(sensor_extra)
    data = assert_ok(client.post("/v1/captures", json=body)).json()
    assert data["quantity"] == "electrons"
    expected = _electrons_closed_form(2.5, body["sensor"], 0.02)
    mean = np.array(data["mean"])
    assert mean.shape == (12, 20)
    np.testing.assert_allclose(mean, expected, rtol=1e-12, atol=0)


# ---------------------------------------------------------------- determinism
def test_same_seed_same_json_arrays(client, capture_body, assert_ok):
    body = capture_body(
        scene=SCENES["checkerboard"],
        sampling={"method": "monte_carlo", "sampler": "random", "samples_per_pixel": 8, "seed": 11},
    )
    a = assert_ok(client.post("/v1/captures", json=body)).json()
    b = assert_ok(client.post("/v1/captures", json=body)).json()
    assert a["mean"] == b["mean"]
    assert a["std_error"] == b["std_error"]
    assert a["plan"] == b["plan"]


def test_different_seed_different_values(client, capture_body, assert_ok):
    body = capture_body(
        scene=SCENES["zone_plate"],
        sampling={"method": "monte_carlo", "sampler": "random", "samples_per_pixel": 8, "seed": 11},
    )
    other = copy.deepcopy(body)
    other["sampling"]["seed"] = 12
    a = np.array(assert_ok(client.post("/v1/captures", json=body)).json()["mean"])
    b = np.array(assert_ok(client.post("/v1/captures", json=other)).json()["mean"])
    assert a.shape == b.shape
    assert not np.array_equal(a, b)


@pytest.mark.parametrize("route", ["captures", "displays"])
def test_same_seed_byte_identical_exr(client, capture_body, display_body, assert_ok, route, tmp_path):
    """Contract: same request + seed → byte-identical EXR (so the header must not carry wall time)."""
    body = (
        capture_body(sampling={"method": "monte_carlo", "sampler": "jittered", "samples_per_pixel": 8, "seed": 3})
        if route == "captures"
        else display_body()
    )
    a = assert_ok(client.post(f"/v1/{route}?format=exr", json=body), "image/x-exr").content
    b = assert_ok(client.post(f"/v1/{route}?format=exr", json=body), "image/x-exr").content
    ha, ca = read_exr(a, tmp_path, "a.exr")
    hb, cb = read_exr(b, tmp_path, "b.exr")
    assert set(ca) == set(cb)
    for name in ca:
        np.testing.assert_array_equal(ca[name], cb[name], err_msg=name)
    differing = sorted(k for k in set(ha) | set(hb) if str(ha.get(k)) != str(hb.get(k)))
    assert differing == [], f"EXR header attributes differ between identical requests: {differing}"
    assert a == b


@pytest.mark.parametrize("route", ["captures", "displays"])
def test_same_seed_byte_identical_png(client, capture_body, display_body, assert_ok, route):
    body = (
        capture_body(sampling={"method": "monte_carlo", "sampler": "jittered", "samples_per_pixel": 8, "seed": 3})
        if route == "captures"
        else display_body()
    )
    a = assert_ok(client.post(f"/v1/{route}?format=png", json=body), "image/png").content
    b = assert_ok(client.post(f"/v1/{route}?format=png", json=body), "image/png").content
    assert a == b


# ---------------------------------------------------------------- captures: EXR
def test_capture_exr_matches_json(client, capture_body, assert_ok, tmp_path):
    body = capture_body(
        scene=SCENES["slanted_edge"],
        sampling={"method": "monte_carlo", "sampler": "jittered", "samples_per_pixel": 8, "seed": 4},
    )
    js = assert_ok(client.post("/v1/captures", json=body)).json()
    r = assert_ok(client.post("/v1/captures?format=exr", json=body), "image/x-exr")
    header, ch = read_exr(r.content, tmp_path)
    assert {"mean", "std_error"} <= set(ch)
    rows, cols = body["sensor"]["rows"], body["sensor"]["columns"]
    for name, key in (("mean", "mean"), ("std_error", "std_error")):
        arr = ch[name]
        assert arr.dtype == np.float32, (name, arr.dtype)
        assert arr.shape == (rows, cols), (name, arr.shape)
        expected = np.array(js[key], dtype=np.float64).astype(np.float32)
        np.testing.assert_array_equal(arr, expected)
    assert header["quantity"] == "filtered_radiance" == js["quantity"]
    assert header["units"] == js["units"]
    plan = json.loads(header["plan"])
    assert plan == js["plan"]


def test_capture_exr_header_request_has_defaults_filled(client, capture_body, assert_ok, tmp_path):
    from service.app.requests import CaptureRequest

    body = capture_body()
    r = assert_ok(client.post("/v1/captures?format=exr", json=body), "image/x-exr")
    header, _ = read_exr(r.content, tmp_path)
    req = json.loads(header["request"])
    # what was sent comes back
    for section in ("scene", "sensor", "sampling"):
        for k, v in body[section].items():
            assert req[section][k] == v, (section, k, req[section][k], v)
    assert req["exposure_s"] == body["exposure_s"]
    assert req["output_quantity"] == body["output_quantity"]
    # defaults are filled in (values from the documented schema defaults)
    s = req["sensor"]
    assert s["quantum_efficiency"] == 0.6
    assert list(s["wavelength_range_nm"]) == [400.0, 700.0]
    assert s["f_number"] == 2.8
    assert s["bit_depth"] == 12
    for stage in ("shot_noise", "dark_current", "full_well", "read_noise", "quantization", "prnu", "dsnu"):
        assert s["electronics"][stage] is True, stage
    assert req["sampling"]["method"] == "monte_carlo"  # as sent (the default is "auto")
    assert req["sampling"]["planner"] is True
    assert "replicates" in req["sampling"]
    # and it validates back to the same request
    assert CaptureRequest.model_validate(req).model_dump(mode="json") == req


@pytest.mark.parametrize("quantity", ["electrons", "photons"])
def test_capture_exr_quantity_header(client, capture_body, assert_ok, tmp_path, quantity):
    body = capture_body(scene={"kind": "uniform", "radiance": 1.0}, output_quantity=quantity)
    js = assert_ok(client.post("/v1/captures", json=body)).json()
    header, ch = read_exr(assert_ok(client.post("/v1/captures?format=exr", json=body), "image/x-exr").content, tmp_path)
    assert header["quantity"] == quantity
    assert header["units"] == js["units"]
    np.testing.assert_allclose(ch["mean"], np.array(js["mean"]), rtol=1e-7)


# ---------------------------------------------------------------- captures: PNG
def test_capture_png(client, capture_body, assert_ok):
    body = capture_body(scene=SCENES["slanted_edge"])
    rows, cols = body["sensor"]["rows"], body["sensor"]["columns"]
    r = assert_ok(client.post("/v1/captures?format=png", json=body), "image/png")
    im = Image.open(io.BytesIO(r.content))
    im.load()
    assert im.format == "PNG"
    assert im.mode == "L"
    assert im.size == (cols, rows)
    px = np.asarray(im, dtype=float)
    # orientation: the bright side of the edge is on the right
    assert px[:, -1].mean() > px[:, 0].mean()


def test_uniform_capture_png_is_white(client, capture_body, assert_ok):
    body = capture_body(scene={"kind": "uniform", "radiance": 2.5})
    r = assert_ok(client.post("/v1/captures?format=png", json=body), "image/png")
    im = Image.open(io.BytesIO(r.content))
    assert im.mode == "L" and im.size == (20, 12)
    assert np.all(np.asarray(im) == 255)


# ---------------------------------------------------------------- displays
def _blocks(arr: np.ndarray, s: int) -> np.ndarray:
    """(H·s, W·s[, C]) → (H, W, s, s[, C]) blocks."""
    hs, ws = arr.shape[:2]
    rest = arr.shape[2:]
    out = arr.reshape((hs // s, s, ws // s, s) + rest)
    return np.swapaxes(out, 1, 2)


def test_display_json_luminance_blocks(client, display_body, assert_ok):
    body = display_body()
    data = assert_ok(client.post("/v1/displays", json=body)).json()
    assert data["shape"] == [8, 8]
    lum = np.array(data["luminance"])
    assert lum.shape == (8, 8)
    se = np.array(data["std_error"], dtype=float)
    assert se.shape == (8, 8)
    expected = 100.0 * srgb_decode(np.array(body["image"]["values"], dtype=float) / 255.0)
    blocks = _blocks(lum, 4)
    for i in range(2):
        for j in range(2):
            np.testing.assert_allclose(blocks[i, j], expected[i, j], rtol=1e-9, atol=1e-12, err_msg=f"pixel ({i}, {j})")
    xyz = np.array(data["xyz"])
    assert xyz.shape == (8, 8, 3)
    np.testing.assert_allclose(xyz[..., 1], lum, rtol=1e-12, atol=1e-12)
    for key in ("plan", "timing_s", "estimated_rmse", "units", "xyz_units"):
        assert key in data, key


def test_display_white_pixel_is_d65(client, display_body, assert_ok):
    body = display_body()
    xyz = np.array(assert_ok(client.post("/v1/displays", json=body)).json()["xyz"])
    white = _blocks(xyz, 4)[1, 0]  # image pixel (row 1, column 0) is 255
    x, y = 0.3127, 0.3290
    expected = 100.0 * np.array([x / y, 1.0, (1.0 - x - y) / y])
    for cell in white.reshape(-1, 3):
        np.testing.assert_allclose(cell, expected, rtol=1e-3)
    black = _blocks(xyz, 4)[0, 0]
    np.testing.assert_allclose(black, 0.0, atol=1e-12)


@pytest.mark.parametrize("mode", ["L", "RGB"])
def test_display_png_upload(client, display_body, assert_ok, mode):
    grey = np.array([[0, 128, 255], [64, 32, 200]], dtype=np.uint8)
    arr = grey if mode == "L" else np.repeat(grey[..., None], 3, axis=2)
    body = display_body(image={"data_base64": png_b64(arr, mode), "format": "png"}, oversampling=2)
    data = assert_ok(client.post("/v1/displays", json=body)).json()
    assert data["shape"] == [4, 6]
    lum = np.array(data["luminance"])
    expected = 100.0 * srgb_decode(grey / 255.0)
    np.testing.assert_allclose(
        _blocks(lum, 2), np.broadcast_to(expected[:, :, None, None], (2, 3, 2, 2)), rtol=1e-9, atol=1e-12
    )


def test_display_exr_upload_linear(client, display_body, assert_ok, tmp_path):
    path = tmp_path / "in.exr"
    y = np.array([[0.25, 0.5, 1.0]], dtype=np.float32)
    OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}, {"Y": y}).write(str(path))
    body = display_body(
        image={"data_base64": base64.b64encode(path.read_bytes()).decode(), "format": "exr", "encoding": "linear"},
        oversampling=1,
    )
    lum = np.array(assert_ok(client.post("/v1/displays", json=body)).json()["luminance"])
    np.testing.assert_allclose(lum, 100.0 * y.astype(float), rtol=1e-9)


def test_display_colour_values(client, display_body, assert_ok):
    """A pure-red sRGB pixel emits the BT.709 red primary: Y = 0.2126 of white (independent constant)."""
    body = display_body(
        image={"values": [[[255, 0, 0], [255, 255, 255]]], "dtype": "uint8", "encoding": "srgb"}, oversampling=1
    )
    data = assert_ok(client.post("/v1/displays", json=body)).json()
    lum = np.array(data["luminance"])
    assert lum.shape == (1, 2)
    assert lum[0, 0] == pytest.approx(21.26, rel=1e-3)
    assert lum[0, 1] == pytest.approx(100.0, rel=1e-9)
    xyz = np.array(data["xyz"])
    # red primary chromaticity x = 0.64, y = 0.33
    X, Y, Z = xyz[0, 0]
    assert X / (X + Y + Z) == pytest.approx(0.64, abs=1e-3)
    assert Y / (X + Y + Z) == pytest.approx(0.33, abs=1e-3)


def test_display_exr(client, display_body, assert_ok, tmp_path):
    body = display_body()
    js = assert_ok(client.post("/v1/displays", json=body)).json()
    header, ch = read_exr(assert_ok(client.post("/v1/displays?format=exr", json=body), "image/x-exr").content, tmp_path)
    assert {"X", "Y", "Z", "Y_std_error"} <= set(ch)
    for name in ("X", "Y", "Z", "Y_std_error"):
        assert ch[name].dtype == np.float32, name
        assert ch[name].shape == (8, 8), name
    xyz = np.array(js["xyz"])
    for k, name in enumerate("XYZ"):
        np.testing.assert_array_equal(ch[name], xyz[..., k].astype(np.float32))
    np.testing.assert_array_equal(ch["Y"], np.array(js["luminance"]).astype(np.float32))
    np.testing.assert_array_equal(ch["Y_std_error"], np.array(js["std_error"], dtype=float).astype(np.float32))
    assert header["quantity"] == "luminance"
    assert json.loads(header["plan"]) == js["plan"]
    req = json.loads(header["request"])
    assert req["image"]["values"] == body["image"]["values"]
    assert req["display"]["peak_luminance_cd_m2"] == 100
    assert req["sampling"]["sampler"] == "jittered"  # default filled in


def test_display_png(client, display_body, assert_ok):
    body = display_body()
    r = assert_ok(client.post("/v1/displays?format=png", json=body), "image/png")
    im = Image.open(io.BytesIO(r.content))
    im.load()
    assert im.format == "PNG"
    assert im.mode == "RGB"
    assert im.size == (8, 8)
    px = np.asarray(im).astype(int)
    # grey pixels come back as (about) their sRGB code values, top-left first
    codes = np.array(body["image"]["values"])
    for i in range(2):
        for j in range(2):
            block = px[4 * i : 4 * i + 4, 4 * j : 4 * j + 4]
            assert np.all(np.abs(block - codes[i, j]) <= 1), (i, j, block[0, 0], codes[i, j])


def test_display_png_non_square(client, display_body, assert_ok):
    body = display_body(image={"values": [[0, 255, 0]], "dtype": "uint8"}, oversampling=3)
    r = assert_ok(client.post("/v1/displays?format=png", json=body), "image/png")
    im = Image.open(io.BytesIO(r.content))
    assert im.mode == "RGB" and im.size == (9, 3)


def test_display_luminance_conserved_with_fill_factor(client, display_body, assert_ok):
    ff = 0.3
    values = [[0, 128, 255], [255, 64, 10]]
    body = display_body(
        image={"values": values, "dtype": "uint8", "encoding": "srgb"},
        display={"kind": "sample_and_hold", "pitch_m": 2.5e-4, "fill_factor": ff, "peak_luminance_cd_m2": 100},
        oversampling=4,
        sampling={"method": "monte_carlo", "sampler": "random", "samples_per_pixel": 1024, "seed": 9},
    )
    data = assert_ok(client.post("/v1/displays", json=body)).json()
    lum = np.array(data["luminance"])
    se = np.array(data["std_error"], dtype=float)
    assert lum.shape == (8, 12)
    pixel_lum = 100.0 * srgb_decode(np.array(values, dtype=float) / 255.0)
    target = ff * pixel_lum.mean()
    se_mean = math.sqrt(float(np.sum(se * se))) / se.size
    assert se_mean > 0
    assert abs(lum.mean() - target) <= 4.0 * se_mean + 1e-12 * target, (lum.mean(), target, se_mean)
    # emission is confined to the centred square of side pitch·sqrt(ff) ≈ 0.548 pitch: the 2×2 inner cells of
    # each 4×4 block lie wholly inside it (pixel luminance), the corner cells overlap it by (0.024/0.25)² only
    blocks = _blocks(lum, 4)
    for i in range(2):
        for j in range(3):
            np.testing.assert_allclose(blocks[i, j, 1:3, 1:3], pixel_lum[i, j], rtol=1e-9, atol=1e-12)
            corners = blocks[i, j][[0, 0, 3, 3], [0, 3, 0, 3]]
            assert np.all(corners <= 0.05 * pixel_lum[i, j] + 1e-12), (i, j, corners)


def test_display_exact_method_conserves_luminance(client, display_body, assert_ok):
    ff = 0.3
    values = [[0, 128, 255], [255, 64, 10]]
    body = display_body(
        image={"values": values, "dtype": "uint8", "encoding": "srgb"},
        display={"kind": "sample_and_hold", "pitch_m": 2.5e-4, "fill_factor": ff, "peak_luminance_cd_m2": 100},
        oversampling=4,
        sampling={"method": "exact"},
    )
    data = assert_ok(client.post("/v1/displays", json=body)).json()
    lum = np.array(data["luminance"])
    pixel_lum = 100.0 * srgb_decode(np.array(values, dtype=float) / 255.0)
    assert lum.mean() == pytest.approx(ff * pixel_lum.mean(), rel=1e-12)
    assert data["plan"]["method"] == "exact"


def test_responses_conform_to_the_published_schemas(client):
    from api.schemas import CaptureResponse, DisplayResponse

    ccd = client.post(
        "/v1/captures",
        json={
            "scene": {"kind": "zone_plate", "k": 3e9},
            "sensor": {"kind": "ccd", "rows": 4, "columns": 4},
            "sampling": {"method": "monte_carlo"},
        },
    ).json()
    CaptureResponse.model_validate(ccd)
    retina = client.post(
        "/v1/captures", json={"scene": {"kind": "uniform"}, "sensor": {"kind": "retina", "field_deg": [0.05, 0.05]}}
    ).json()
    assert CaptureResponse.model_validate(retina).cones is not None
    disp = client.post(
        "/v1/displays", json={"image": {"values": [[0, 255]]}, "display": {"kind": "crt"}, "oversampling": 2}
    ).json()
    d = DisplayResponse.model_validate(disp)
    assert d.plan.dimensions["wavelength"].status == "exact"
