"""Error contract of the Sensorium API.

Every bad request is a 4xx (never 500) with a JSON body
``{"error": ..., "detail": [{"field": ..., "message": ...}]}`` naming the offending field;
internal errors are 500 with the same shape and no traceback.  Real app, no mocks.
"""

from __future__ import annotations

import base64
import json
import time

import numpy as np
import OpenEXR
import pytest

from service.engine.limits import Limits

JSON = {"content-type": "application/json"}


def set_path(body: dict, dotted: str, value) -> dict:
    node = body
    keys = dotted.split(".")
    for k in keys[:-1]:
        node = node[k]
    node[keys[-1]] = value
    return body


# ---------------------------------------------------------------- schema validation (422)
@pytest.mark.parametrize(
    "path,value,field",
    [
        ("scene", {"kind": "spiral"}, "scene.kind"),
        ("scene", {"radiance": 1.0}, "scene.kind"),
        ("sensor.kind", "cmos", "sensor.kind"),
        ("sensor.rows", 0, "sensor.rows"),
        ("sensor.rows", -3, "sensor.rows"),
        ("sensor.columns", 0, "sensor.columns"),
        ("sensor.columns", -1, "sensor.columns"),
        ("sensor.pitch_m", 0, "sensor.pitch_m"),
        ("sensor.pitch_m", -5e-6, "sensor.pitch_m"),
        ("sensor.rows", 2.5, "sensor.rows"),
        ("exposure_s", 0, "exposure_s"),
        ("exposure_s", -0.01, "exposure_s"),
        ("sampling.samples_per_pixel", 0, "sampling.samples_per_pixel"),
        ("sampling.samples_per_pixel", -4, "sampling.samples_per_pixel"),
        ("sampling.sampler", "halton_typo", "sampling.sampler"),
        ("sampling.seed", -1, "sampling.seed"),
        ("sensor.colums", 48, "sensor.colums"),
        ("scene.radiance", 1.0, "scene.radiance"),  # zone_plate has no radiance field
        ("exposure", 0.01, "exposure"),
        ("output_quantity", "volts", "output_quantity"),
        ("sensor.fill_factor", 1.5, "sensor.fill_factor"),
        ("sensor.wavelength_range_nm", [700, 400], "sensor"),
    ],
    ids=lambda v: str(v) if not isinstance(v, dict) else v.get("kind", "nokind"),
)
def test_capture_invalid_field(client, capture_body, assert_problem, path, value, field):
    body = set_path(capture_body(), path, value)
    assert_problem(client.post("/v1/captures", json=body), 422, field)


def test_capture_unknown_scene_kind(client, capture_body, assert_problem):
    body = capture_body(scene={"kind": "mandelbrot", "radiance": 1})
    problem = assert_problem(client.post("/v1/captures", json=body), 422, "scene.kind")
    assert problem["error"] == "invalid_request"


@pytest.mark.parametrize("token", ["NaN", "Infinity", "-Infinity"])
def test_nan_and_infinity_refused(client, capture_body, assert_problem, raw, token):
    body = capture_body(scene={"kind": "uniform", "radiance": 1.5})
    content = raw(body, {'"radiance": 1.5': f'"radiance": {token}'})
    assert_problem(client.post("/v1/captures", content=content, headers=JSON), 422, "scene.radiance")


@pytest.mark.parametrize(
    "path,literal,field",
    [
        ("exposure_s", '"exposure_s": 0.01', "exposure_s"),
        ("sensor.pitch_m", '"pitch_m": 5e-06', "sensor.pitch_m"),
        ("scene.amplitude", '"amplitude": 1', "scene.amplitude"),
    ],
)
def test_nan_in_other_numbers_refused(client, capture_body, assert_problem, raw, path, literal, field):
    key = literal.split(":")[0]
    content = raw(capture_body(), {literal: f"{key}: NaN"})
    assert_problem(client.post("/v1/captures", content=content, headers=JSON), 422, field)


@pytest.mark.parametrize("content", [b'{"scene": ', b"not json at all", b'{"scene": {"kind": "uniform"},}'])
def test_malformed_json(client, assert_problem, content):
    assert_problem(client.post("/v1/captures", content=content, headers=JSON), 422, "body")


def test_empty_body(client, assert_problem):
    assert_problem(client.post("/v1/captures", content=b"", headers=JSON), 422, "body")


def test_body_not_an_object(client, assert_problem):
    assert_problem(client.post("/v1/captures", json=[1, 2, 3]), 422, "body")


@pytest.mark.parametrize("route", ["captures", "displays"])
@pytest.mark.parametrize("fmt", ["tiff", "JSON", ""])
def test_unsupported_format(client, capture_body, display_body, assert_problem, route, fmt):
    body = capture_body() if route == "captures" else display_body()
    assert_problem(client.post(f"/v1/{route}?format={fmt}", json=body), 422, "format")


# ---------------------------------------------------------------- displays (422)
@pytest.mark.parametrize(
    "image,field",
    [
        ({"values": [[0, 1], [2]], "dtype": "uint8"}, "image.values"),  # ragged rows
        ({"values": [[0, 300], [2, 3]], "dtype": "uint8"}, "image.values"),  # out of uint8 range
        ({"values": [[0, -1], [2, 3]], "dtype": "uint8"}, "image.values"),  # negative
        ({"values": [[0, 1.5], [2, 3]], "dtype": "uint8"}, "image.values"),  # not an integer
        ({"values": [[0, 1.5]], "dtype": "float"}, "image.values"),  # float range is [0, 1]
        ({"values": [[0, 70000]], "dtype": "uint16"}, "image.values"),
        ({"values": [], "dtype": "uint8"}, "image.values"),  # empty
        ({"values": [[0, [1, 2, 3]]], "dtype": "uint8"}, "image.values"),  # grey mixed with RGB
        ({"values": [[[1, 2], [3, 4]]], "dtype": "uint8"}, "image.values"),  # pairs, not triples
        ({"data_base64": base64.b64encode(b"certainly not a png file").decode(), "format": "png"}, "image.data_base64"),
        (
            {"data_base64": base64.b64encode(b"certainly not an exr file").decode(), "format": "exr"},
            "image.data_base64",
        ),
        ({"data_base64": "***not base64***", "format": "png"}, "image.data_base64"),
        ({"data_base64": base64.b64encode(b"x").decode()}, "image"),  # format missing
        ({"dtype": "uint8"}, "image"),  # no source
        ({"values": [[1]], "encoding": "gamma22"}, "image.encoding"),
    ],
    ids=[
        "ragged",
        "uint8-300",
        "negative",
        "non-integer",
        "float-range",
        "uint16-range",
        "empty",
        "mixed",
        "pairs",
        "garbage-png",
        "garbage-exr",
        "bad-base64",
        "no-format",
        "no-source",
        "encoding",
    ],
)
def test_display_invalid_image(client, display_body, assert_problem, image, field):
    assert_problem(client.post("/v1/displays", json=display_body(image=image)), 422, field)


def test_display_png_data_that_is_a_jpeg(client, display_body, assert_problem):
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.new("RGB", (4, 4), (10, 20, 30)).save(buf, format="JPEG")
    image = {"data_base64": base64.b64encode(buf.getvalue()).decode(), "format": "png"}
    assert_problem(client.post("/v1/displays", json=display_body(image=image)), 422, "image.data_base64")


def test_display_exr_without_colour_channels(client, display_body, assert_problem, tmp_path):
    path = tmp_path / "z.exr"
    OpenEXR.File(
        {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}, {"Z": np.ones((2, 2), np.float32)}
    ).write(str(path))
    image = {"data_base64": base64.b64encode(path.read_bytes()).decode(), "format": "exr"}
    assert_problem(client.post("/v1/displays", json=display_body(image=image)), 422, "image.data_base64")


def test_display_nan_pixel_refused(client, display_body, assert_problem, raw):
    content = raw(display_body(), {"[[0, 128]": "[[NaN, 128]"})
    body = assert_problem(client.post("/v1/displays", content=content, headers=JSON), 422, None)
    assert all(d["field"].startswith("image.values") for d in body["detail"]), body


@pytest.mark.parametrize(
    "path,value,field",
    [
        ("display.kind", "plasma", "display.kind"),  # an unknown kind (crt is a display kind since issue 7)
        ("display.pitch_m", 0, "display.pitch_m"),
        ("display.fill_factor", 0, "display.fill_factor"),
        ("display.peak_luminance_cd_m2", -100, "display.peak_luminance_cd_m2"),
        ("oversampling", 0, "oversampling"),
        ("display.pich_m", 1e-4, "display.pich_m"),
    ],
)
def test_display_invalid_field(client, display_body, assert_problem, path, value, field):
    assert_problem(client.post("/v1/displays", json=set_path(display_body(), path, value)), 422, field)


# ---------------------------------------------------------------- physics refusals (422)
@pytest.mark.parametrize("quantity", ["electrons", "photons", "collected_electrons", "dn"])
def test_negative_radiance_refused_for_photon_quantities(client, capture_body, assert_problem, quantity):
    body = capture_body(
        scene={"kind": "zone_plate", "k": 3e9, "amplitude": 1.0, "offset": 0.5}, output_quantity=quantity
    )
    assert_problem(client.post("/v1/captures", json=body), 422, "scene")


def test_negative_radiance_is_fine_for_filtered_radiance(client, capture_body, assert_ok):
    body = capture_body(scene={"kind": "zone_plate", "k": 3e9, "amplitude": 1.0, "offset": 0.5})
    mean = np.array(assert_ok(client.post("/v1/captures", json=body)).json()["mean"])
    assert mean.min() < 0  # the same scene really does go negative


# ---------------------------------------------------------------- limits (413)
def test_sample_limit_413(make_client, capture_body, assert_problem):
    c = make_client(Limits(max_samples=10_000))
    body = capture_body()  # 12 × 20 photosites
    body["sampling"]["samples_per_pixel"] = 64  # 15 360 samples > 10 000
    assert_problem(c.post("/v1/captures", json=body), 413, "sampling.samples_per_pixel")
    body["sampling"]["samples_per_pixel"] = 32  # 7 680 samples: within the limit
    assert c.post("/v1/captures", json=body).status_code == 200


def test_samples_per_pixel_limit_413(make_client, capture_body, assert_problem):
    c = make_client(Limits(max_samples_per_pixel=100))
    body = capture_body()
    body["sampling"]["samples_per_pixel"] = 128
    assert_problem(c.post("/v1/captures", json=body), 413, "sampling.samples_per_pixel")


def test_photosite_limit_413(make_client, capture_body, assert_problem):
    c = make_client(Limits(max_photosites=100))
    assert_problem(c.post("/v1/captures", json=capture_body()), 413, "sensor.rows")


@pytest.mark.parametrize("fmt", ["json", "exr"])
def test_huge_request_refused_fast(client, capture_body, assert_problem, fmt):
    """4096 × 4096 photosites × 1e4 samples with the default limits: refused before allocating."""
    body = capture_body()
    body["sensor"].update(rows=4096, columns=4096)
    body["sampling"]["samples_per_pixel"] = 10_000
    t0 = time.perf_counter()
    r = client.post(f"/v1/captures?format={fmt}", json=body)
    elapsed = time.perf_counter() - t0
    assert_problem(r, 413, "sampling.samples_per_pixel")
    assert elapsed < 2.0, elapsed


def test_huge_sensor_refused_fast(client, capture_body, assert_problem):
    body = capture_body()
    body["sensor"].update(rows=65536, columns=65536)
    t0 = time.perf_counter()
    r = client.post("/v1/captures?format=exr", json=body)
    elapsed = time.perf_counter() - t0
    assert_problem(r, 413, "sensor.rows")
    assert elapsed < 2.0, elapsed


def test_json_value_limit_413_but_exr_accepted(make_client, capture_body, assert_problem, tmp_path):
    c = make_client(Limits(max_json_values=100))
    body = capture_body()  # 240 values per array
    assert_problem(c.post("/v1/captures", json=body), 413, "format")
    r = c.post("/v1/captures?format=exr", json=body)
    assert r.status_code == 200, r.text[:300]
    path = tmp_path / "ok.exr"
    path.write_bytes(r.content)
    ch = OpenEXR.File(str(path), separate_channels=True).channels()
    assert ch["mean"].pixels.shape == (12, 20)
    assert c.post("/v1/captures?format=png", json=body).status_code == 200


def test_display_output_limit_413(make_client, display_body, assert_problem):
    c = make_client(Limits(max_photosites=100))
    assert_problem(c.post("/v1/displays", json=display_body(oversampling=8)), 413, "oversampling")
    assert c.post("/v1/displays", json=display_body(oversampling=4)).status_code == 200


def test_display_json_limit_413(make_client, display_body, assert_problem):
    c = make_client(Limits(max_json_values=50))
    assert_problem(c.post("/v1/displays", json=display_body()), 413, "format")
    assert c.post("/v1/displays?format=exr", json=display_body()).status_code == 200


def test_display_pixel_limit_413(make_client, display_body, assert_problem):
    c = make_client(Limits(max_display_pixels=3))
    assert_problem(c.post("/v1/displays", json=display_body()), 413, "image.values")


def _padded(body: dict, size: int) -> bytes:
    """Valid JSON for ``body`` padded with insignificant whitespace to ``size`` bytes."""
    text = json.dumps(body).encode()
    assert len(text) < size
    return text + b" " * (size - len(text))


def test_body_limit_413(make_client, capture_body, assert_problem):
    c = make_client(max_body_bytes=1000)
    body = capture_body()
    assert c.post("/v1/captures", content=_padded(body, 900), headers=JSON).status_code == 200
    assert_problem(c.post("/v1/captures", content=_padded(body, 5000), headers=JSON), 413, "body")


def test_body_limit_413_without_content_length(make_client, capture_body, assert_problem):
    """A chunked upload (no Content-Length) beyond the body limit must be refused too."""
    c = make_client(max_body_bytes=1000)
    data = _padded(capture_body(), 5000)

    def chunks():
        for i in range(0, len(data), 256):
            yield data[i : i + 256]

    r = c.post("/v1/captures", content=chunks(), headers=JSON)
    assert "content-length" not in {k.lower() for k in r.request.headers}
    assert_problem(r, 413, "body")


# ---------------------------------------------------------------- internal errors (500)
def _internal_problem(r):
    assert r.status_code == 500, (r.status_code, r.text[:300])
    assert r.headers["content-type"].startswith("application/json")
    assert "Traceback" not in r.text
    body = r.json()
    assert set(body) == {"error", "detail"}
    assert body["error"] == "internal_error"
    assert len(body["detail"]) == 1 and set(body["detail"][0]) == {"field", "message"}
    return body


def test_engine_crash_from_invalid_limits_is_500_problem(make_client, capture_body):
    """An invalid internal setting (a limit that is not a number) crashes the engine: 500, no traceback."""
    c = make_client(Limits.model_construct(max_photosites=None))  # bypasses validation, as a bug would
    body = _internal_problem(c.post("/v1/captures", json=capture_body()))
    assert "NoneType" not in json.dumps(body)  # the exception text is not echoed


def test_route_exception_is_500_problem(make_client):
    c = make_client()

    def boom():
        raise RuntimeError("secret internal detail 0xdeadbeef")

    c.app.add_api_route("/v1/_test_boom", boom, methods=["GET"])
    body = _internal_problem(c.get("/v1/_test_boom"))
    assert "secret internal detail" not in json.dumps(body)
    assert "RuntimeError" not in json.dumps(body)


def test_unknown_route_and_method(client, assert_problem):
    assert_problem(client.get("/v1/nowhere"), 404, "path")
    r = client.get("/v1/captures")
    assert_problem(r, 405, "method")
    assert r.headers["allow"] == "POST"  # RFC 9110 §15.5.6 (issue 16.8)


# ---------------------------------------------------------------- never a 500 on bad input
@pytest.mark.parametrize(
    "route,content",
    [
        ("captures", b'{"scene": {"kind": "uniform", "radiance": NaN}, "sensor": {"kind": "ccd"}}'),
        ("captures", b'{"scene": {"kind": "uniform"}, "sensor": {"kind": "ccd", "rows": 1e400}}'),
        ("captures", b'{"scene": {"kind": "uniform"}, "sensor": {"kind": "ccd", "rows": "many"}}'),
        ("captures", b'{"scene": {"kind": "uniform"}, "sensor": {"kind": "ccd"}, "sampling": {"seed": 1e30}}'),
        ("captures", b'{"scene": {"kind": "uniform"}, "sensor": {"kind": "ccd"}, "sampling": {"replicates": 5}}'),
        ("captures", b'{"scene": {"kind": "checkerboard", "phase_m": [0]}, "sensor": {"kind": "ccd"}}'),
        ("captures", b'{"scene": null, "sensor": {"kind": "ccd"}}'),
        ("captures", b'{"scene": {"kind": "uniform"}, "sensor": {"kind": "ccd", "wavelength_range_nm": [NaN, 700]}}'),
        ("captures", b"\xff\xfe\x00garbage"),
        ("captures", b"null"),
        ("displays", b'{"image": {"values": [[0]]}, "display": {"kind": "sample_and_hold"}, "oversampling": 1e9}'),
        ("displays", b'{"image": {"values": [["a"]]}, "display": {"kind": "sample_and_hold"}}'),
        ("displays", b'{"image": {"values": [[[]]]}, "display": {"kind": "sample_and_hold"}}'),
        ("displays", b'{"image": {"values": [[[1, 2, 3, 4]]]}, "display": {"kind": "sample_and_hold"}}'),
        ("displays", b'{"image": {"values": 5}, "display": {"kind": "sample_and_hold"}}'),
        ("displays", b'{"image": {"data_base64": "", "format": "png"}, "display": {"kind": "sample_and_hold"}}'),
    ],
)
def test_bad_input_is_4xx_problem(client, assert_problem, route, content):
    r = client.post(f"/v1/{route}", content=content, headers=JSON)
    assert 400 <= r.status_code < 500, (r.status_code, r.text[:300])
    assert_problem(r, r.status_code, None)
