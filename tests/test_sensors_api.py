"""HTTP: GET /v1/sensors, presets in captures, POST /v1/sensors/characterize, and 4xx naming the field."""

import io

import pytest

from sensor_models.presets import PRESETS
from sensor_models.spec import CCDSensor

SMALL = {"roi_rows": 32, "roi_columns": 32, "steps": 20, "refine_steps": 4, "spatial_frames": 4}


def test_list_sensors_has_every_preset_with_every_parameter(client, assert_ok):
    body = assert_ok(client.get("/v1/sensors")).json()
    names = [s["name"] for s in body["sensors"]]
    assert names == list(PRESETS) and len(names) >= 3
    fields = set(CCDSensor.model_fields)
    for s in body["sensors"]:
        assert fields <= set(s), fields - set(s)
        assert s["kind"] == "ccd" and s["preset"] == s["name"]
        assert s["sources"] and s["description"] and s["category"]
        for key, value in PRESETS[s["name"]].parameters.items():
            got = s[key]
            assert (list(got) if isinstance(got, (list, tuple)) else got) == (
                list(value) if isinstance(value, tuple) else value
            ), key
        assert s["conversion_gain_dn_per_e"] == PRESETS[s["name"]].parameters["conversion_gain_dn_per_e"]
        assert s["derived"]["saturation_limited_by"] in ("full_well", "adc")
    categories = " ".join(s["category"] for s in body["sensors"])
    assert "scientific" in categories and "Bayer" in categories and "machine-vision" in categories


def test_one_sensor_and_an_unknown_one(client, assert_ok, assert_problem):
    s = assert_ok(client.get("/v1/sensors/imx363")).json()
    assert s["cfa"] == "RGGB" and s["derived"]["class_names"] == ["R", "G", "B"]
    assert_problem(client.get("/v1/sensors/nope"), 404, "path")


def test_capture_with_a_preset_and_overrides(client, capture_body, assert_ok):
    body = capture_body(
        sensor={"preset": "kaf3200me", "rows": 8, "columns": 10, "read_noise_e": 3.0},
        output_quantity="dn",
        scene={"kind": "uniform", "radiance": 1e-3},
    )
    r = assert_ok(client.post("/v1/captures?format=exr", json=body), "image/x-exr")
    r = assert_ok(client.post("/v1/captures", json=body)).json()
    assert r["shape"] == [8, 10]
    assert min(min(row) for row in r["mean"]) >= 1000 - 50  # the preset's 1000 DN offset


@pytest.mark.parametrize("route", ["captures", "sensors/characterize"])
def test_unknown_preset_names_sensor_preset(client, capture_body, assert_problem, route):
    body = capture_body(sensor={"preset": "kaf9999"}) if route == "captures" else {"sensor": {"preset": "kaf9999"}}
    assert_problem(client.post(f"/v1/{route}", json=body), 422, "sensor.preset")


QE = {"wavelengths_nm": [400.0, 500.0, 600.0], "values": [0.2, 0.5, 0.3]}


@pytest.mark.parametrize(
    "patch, field",
    [
        ({"fill_factor": 0.0}, "sensor.fill_factor"),
        ({"fill_factor": 1.01}, "sensor.fill_factor"),
        ({"read_noise_e": -1.0}, "sensor.read_noise_e"),
        ({"dsnu_e": -0.5}, "sensor.dsnu_e"),
        ({"prnu_percent": -0.1}, "sensor.prnu_percent"),
        ({"bit_depth": 0}, "sensor.bit_depth"),
        ({"bit_depth": 33}, "sensor.bit_depth"),
        ({"cfa": [["R", "G"], ["B"]], "qe_curves": {"R": QE, "G": QE, "B": QE}}, "sensor.cfa"),
        ({"cfa": [["R", "W"]], "qe_curves": {"R": QE}}, "sensor.cfa"),
        ({"cfa": "RGBW"}, "sensor.cfa"),
        ({"cfa": "RGGB"}, "sensor.cfa"),
        ({"cfa": [["R"]], "qe_curves": {"R": {**QE, "values": [0.2, -0.1, 0.3]}}}, "sensor.qe_curves.R.values.1"),
        ({"cfa": [["R"]], "qe_curves": {"R": {**QE, "values": [0.2, 1.5, 0.3]}}}, "sensor.qe_curves.R.values.1"),
        (
            {"cfa": [["R"]], "qe_curves": {"R": {**QE, "wavelengths_nm": [400.0, 600.0, 500.0]}}},
            "sensor.qe_curves.R.wavelengths_nm",
        ),
        ({"cfa": [["R"]], "qe_curves": {"R": {**QE, "values": [0.2, 0.5]}}}, "sensor.qe_curves.R"),
        ({"cfa": "RGGB", "qe_preset": "Nikon 5100 (NPL)"}, "sensor.qe_peak"),
        ({"qe_preset": "Canon 5D"}, "sensor.qe_preset"),
        ({"microlens": {"efficiency": 1.5}}, "sensor.microlens.efficiency"),
        (
            {"microlens": {"efficiency": 0.5, "acceptance_half_angle_deg": 95}},
            "sensor.microlens.acceptance_half_angle_deg",
        ),
        ({"temperature_c": -300}, "sensor.temperature_c"),
        ({"dark_doubling_k": 0}, "sensor.dark_doubling_k"),
        ({"electronics": {"blooming": "sometimes"}}, "sensor.electronics.blooming"),
    ],
)
def test_bad_sensor_input_is_a_422_naming_the_field(client, capture_body, assert_problem, patch, field):
    body = capture_body()
    body["sensor"].update(patch)
    assert_problem(client.post("/v1/captures", json=body), 422, field)
    assert_problem(client.post("/v1/sensors/characterize", json={"sensor": body["sensor"]}), 422, field)


def test_characterize_json_png_and_reproducible(client, assert_ok, assert_problem):
    req = {"sensor": {"preset": "imx174"}, **SMALL, "seed": 3}
    a = assert_ok(client.post("/v1/sensors/characterize", json=req))
    b = assert_ok(client.post("/v1/sensors/characterize", json=req))
    assert a.content == b.content
    body = a.json()
    assert body["standard"].startswith("EMVA 1288")
    f = body["channels"][0]["figures"]
    for key in (
        "quantum_efficiency",
        "system_gain_dn_per_e",
        "temporal_dark_noise_e",
        "saturation_capacity_e",
        "snr_max",
        "dynamic_range_db",
        "dsnu1288_e",
        "prnu1288_percent",
        "dark_current_e_per_s",
        "absolute_sensitivity_threshold_photons",
    ):
        assert isinstance(f[key], float), key
    pt = body["channels"][0]["photon_transfer"]
    assert len(pt["mu_p_photons"]) == len(pt["mean_dn"]) == len(pt["variance_dn2"]) >= 20
    png = assert_ok(client.post("/v1/sensors/characterize?format=png", json=req), "image/png").content
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert png == assert_ok(client.post("/v1/sensors/characterize?format=png", json=req), "image/png").content
    from PIL import Image

    assert Image.open(io.BytesIO(png)).size == (1100, 450)
    assert_problem(client.post("/v1/sensors/characterize?format=exr", json=req), 422, "format")


def test_characterize_a_colour_channel_and_bad_requests(client, assert_ok, assert_problem):
    req = {"sensor": {"preset": "imx363"}, **SMALL, "channels": ["G"], "wavelength_nm": 540.0}
    body = assert_ok(client.post("/v1/sensors/characterize", json=req)).json()
    assert [c["channel"] for c in body["channels"]] == ["G"] and body["channels"][0]["wavelength_nm"] == 540.0
    assert_problem(client.post("/v1/sensors/characterize", json={**req, "channels": ["W"]}), 422, "channels")
    assert_problem(client.post("/v1/sensors/characterize", json={**req, "steps": 5}), 422, "steps")
    assert_problem(client.post("/v1/sensors/characterize", json={**req, "roi_rows": 1024}), 422, "roi_rows")
    assert_problem(
        client.post("/v1/sensors/characterize", json={"sensor": {"kind": "ccd"}, "wavelength_nm": 900.0, **SMALL}),
        422,
        "wavelength_nm",
    )


def test_characterization_cost_is_refused_before_simulating(make_client, assert_problem):
    from service.engine.limits import Limits

    c = make_client(Limits(max_samples=100_000))
    r = c.post("/v1/sensors/characterize", json={"sensor": {"preset": "imx363"}})  # 256² × ~300 × 3
    assert_problem(r, 413, "roi_rows")
