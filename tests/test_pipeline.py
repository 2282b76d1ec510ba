"""The camera pipeline (output_quantity "rendered"): noisy captures average to the noise-free picture, the
colour-correction fit against colour-science's ColorChecker data, white balance, output spaces, the propagated
std_error, the PNG/EXR/JSON outputs and the refusals."""

from __future__ import annotations

import io
import json

import numpy as np
import OpenEXR
import pytest
from fastapi.testclient import TestClient
from PIL import Image

from api.app import create_app
from service import capture
from service.app.codecs import encode
from service.app.metrics import color_checker
from service.app.pipeline import PipelineSpec, fit_colour_correction, output_to_xyz, render
from service.engine.errors import InputError
from service.engine.limits import Limits
from service.engine.spectra import Spectrum, colour_science

D65_EDGE = {
    "kind": "slanted_edge",
    "angle_deg": 5,
    "contrast": 0.5,
    "mean_radiance": 1,
    "spectrum": {"kind": "illuminant", "name": "D65", "luminance_cd_m2": 100},
}
# the sensor's fixed patterns and dark charge are not noise: off, so that E[noisy] = the expected picture
NOISE_ONLY = {"prnu": False, "dsnu": False, "dark_current": False}


def _rendered(seed, raw, demosaic, rows=16, cols=16):
    return capture(
        {
            "scene": D65_EDGE,
            "sensor": {"preset": "imx363", "rows": rows, "columns": cols, "electronics": NOISE_ONLY},
            "exposure_s": 0.02,
            "sampling": {"seed": seed},
            "output_quantity": "rendered",
            "pipeline": {"raw": raw, "demosaic": demosaic, "white_level_e": 2000.0},
        }
    )


@pytest.mark.parametrize("demosaic", ["bilinear", "malvar2004"])
def test_mean_of_noisy_rendered_captures_approaches_the_noise_free_picture(demosaic):
    expected = _rendered(0, "electrons", demosaic)
    assert expected.plan["dimensions"]["area"]["status"] == "exact"  # no Monte Carlo error: noise is the sensor's
    n = 48
    frames = np.array([_rendered(s, "dn", demosaic).mean for s in range(n)])
    mean, sd = frames.mean(0), frames.std(0, ddof=1)
    assert sd.min() > 0  # the captures are noisy
    z = (mean - expected.mean) / (sd / np.sqrt(n))
    # every pixel and channel within 5 standard errors of the mean, and no bias overall
    assert np.max(np.abs(z)) < 5.0, np.max(np.abs(z))
    assert abs(z.mean()) < 4.0 / np.sqrt(z.size) * 3
    # the picture is neither blank nor clipped: the edge's two sides differ and stay below white
    assert 0.05 < expected.mean[..., 1].min() < expected.mean[..., 1].max() < 1.0


def _cmf_sensor():
    """QE curves proportional to the CIE 1931 colour-matching functions divided by λ: photoelectron counts are
    then exactly proportional to X, Y, Z."""
    colour = colour_science()
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    wl = np.arange(380.0, 781.0)
    v = np.stack([np.interp(wl, cmfs.wavelengths, cmfs.values[:, i]) for i in range(3)], axis=1) / wl[:, None]
    v = v / v.max() * 0.8
    return {
        "kind": "ccd",
        "rows": 16,
        "columns": 16,
        "cfa": "RGGB",
        "qe_curves": {c: {"wavelengths_nm": wl.tolist(), "values": v[:, i].tolist()} for i, c in enumerate("RGB")},
    }, [Spectrum(wl, v[:, i]) for i in range(3)]


def test_colour_correction_is_exact_for_a_sensor_seeing_through_the_colour_matching_functions():
    spec, curves = _cmf_sensor()
    for illuminant in ("D65", "A"):
        fit = fit_colour_correction(curves, illuminant, "srgb")
        # camera RGB is linear in XYZ and CAT02 is linear: a 3 × 3 matrix fits the 24 patches exactly
        assert fit.delta_e.max() < 1e-6
    # and through the whole capture path (capture integrals, mosaic, demosaic, matrix) the chart renders true
    res = color_checker(
        {"sensor": spec, "exposure_s": 0.02, "pipeline": {"raw": "electrons", "illuminant": "A"}}, Limits()
    )
    assert res.body["delta_e2000_max"] < 0.05, res.body["delta_e2000_max"]


def test_colorchecker_delta_e_of_a_real_sensor_equals_its_fit_error_without_noise():
    res = color_checker({"sensor": {"preset": "imx363"}, "exposure_s": 0.05}, Limits())
    b = res.body
    fit = b["pipeline"]["colour_correction"]
    # uniform noise-free patches: the rendered chart's error is the matrix's own fit error
    assert abs(b["delta_e2000_mean"] - fit["fit_delta_e2000_mean"]) < 0.02
    assert 0.3 < b["delta_e2000_mean"] < 3.0  # Nikon D5100 curves (colour-science): 1.25 measured
    assert len(b["patches"]) == 24 and b["patches"][18]["name"] == "white 9.5 (.05 D)"
    png = res.to_png()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


def test_grey_world_equals_illuminant_balance_on_a_neutral_scene_and_given_gains_are_applied():
    base = {
        "scene": {"kind": "uniform", "radiance": 1, "spectrum": {"kind": "illuminant", "name": "D65"}},
        "sensor": {"preset": "imx363", "rows": 8, "columns": 8},
        "output_quantity": "rendered",
    }
    ill = capture({**base, "pipeline": {"raw": "electrons"}})
    gw = capture({**base, "pipeline": {"raw": "electrons", "white_balance": "grey_world"}})
    g1 = ill.plan["pipeline"]["white_balance"]["gains"]
    g2 = gw.plan["pipeline"]["white_balance"]["gains"]
    # equal up to the quadratures (the capture: Simpson on the union grid; the fit: sums over 1 nm): 1.2e-5 measured
    assert all(abs(g1[c] - g2[c]) < 1e-4 * g1[c] for c in "RGB")
    gains = {"R": 2.0, "G": 1.0, "B": 0.5}
    given = capture({**base, "pipeline": {"raw": "electrons", "white_balance": "gains", "wb_gains": gains}})
    assert given.plan["pipeline"]["white_balance"]["gains"] == gains
    # a neutral scene under the illuminant the balance was computed for renders neutral (to the matrix's fit)
    rgb = ill.mean.reshape(-1, 3).mean(0)
    assert np.max(np.abs(rgb / rgb[1] - 1)) < 0.03


def test_output_spaces_describe_the_same_colours():
    base = {
        "scene": D65_EDGE,
        "sensor": {"preset": "imx363", "rows": 12, "columns": 12},
        "output_quantity": "rendered",
    }
    xyz = {}
    for out in ("srgb", "display_p3", "xyz"):
        r = capture({**base, "pipeline": {"raw": "electrons", "output": out, "white_level_e": 500.0}})
        m = output_to_xyz({"srgb": "sRGB", "display_p3": "Display P3", "xyz": None}[out])
        xyz[out] = r.mean @ m.T
    assert np.allclose(xyz["srgb"], xyz["xyz"], rtol=0, atol=1e-9)  # all three D65-adapted
    assert np.allclose(xyz["display_p3"], xyz["xyz"], rtol=0, atol=1e-9)


@pytest.mark.parametrize("demosaic", ["bilinear", "malvar2004"])
def test_std_error_is_the_exact_linear_propagation(demosaic):
    rng = np.random.default_rng(3)
    n = 12
    raw = rng.uniform(100, 200, (n, n))
    se = rng.uniform(1, 5, (n, n))
    spec, curves = _cmf_sensor()
    fit = fit_colour_correction(curves, "D65", "srgb")
    pipe = PipelineSpec(raw="electrons", demosaic=demosaic, white_level_e=150.0)
    out = render(raw, se, "RGGB", pipe, fit)
    # the pipeline is linear: its Jacobian column j is the picture of a unit impulse at photosite j (white
    # balance, demosaic with its mirror padding, matrices and the exposure all included)
    var = np.zeros((n, n, 3))
    for j in range(n * n):
        e = np.zeros(n * n)
        e[j] = 1.0
        col = render(e.reshape(n, n), np.zeros((n, n)), "RGGB", pipe, fit).linear
        var += col**2 * se.ravel()[j] ** 2
    assert np.allclose(out.std_error, np.sqrt(var), rtol=1e-9, atol=0)
    assert "exact" in out.steps["demosaic"]["std_error"]


def test_monochrome_sensor_renders_grey():
    r = capture(
        {
            "scene": {"kind": "slanted_edge", "mean_radiance": 1e-4},
            "sensor": {"preset": "kaf3200me", "rows": 16, "columns": 16},
            "output_quantity": "rendered",
        }
    )
    assert r.mean.shape == (16, 16, 3)
    assert np.array_equal(r.mean[..., 0], r.mean[..., 1]) and np.array_equal(r.mean[..., 1], r.mean[..., 2])
    assert r.plan["pipeline"]["demosaic"]["method"] is None


def test_rendered_outputs_png_exr_json(tmp_path):
    r = capture(
        {"scene": D65_EDGE, "sensor": {"preset": "imx363", "rows": 8, "columns": 10}, "output_quantity": "rendered"}
    )
    im = Image.open(io.BytesIO(encode(r, "png")))
    assert im.mode == "RGB" and im.size == (10, 8)
    path = tmp_path / "rendered.exr"
    path.write_bytes(encode(r, "exr"))
    exr = OpenEXR.File(str(path), separate_channels=True)
    ch = exr.channels()
    assert {"R", "G", "B", "R_std_error", "raw_e"} <= set(ch)
    assert np.allclose(ch["G"].pixels, r.mean[..., 1].astype(np.float32))
    body = json.loads(encode(r, "json"))
    assert body["quantity"] == "rendered" and body["channels"] == ["R", "G", "B"]
    assert np.array(body["mean"]).shape == (8, 10, 3)
    assert set(body["plan"]["pipeline"]) == {
        "raw",
        "white_balance",
        "demosaic",
        "colour_correction",
        "exposure",
        "output",
    }


def test_pipeline_refusals_name_the_field():
    c = TestClient(create_app(limits=Limits()), raise_server_exceptions=False)
    base = {"scene": {"kind": "uniform"}, "sensor": {"preset": "imx363", "rows": 8, "columns": 8}}
    cases = [
        ({**base, "output_quantity": "dn", "pipeline": {}}, "pipeline"),
        ({**base, "pipeline": {"illuminant": "nope"}}, "pipeline.illuminant"),
        ({**base, "pipeline": {"white_balance": "gains"}}, "pipeline"),
        (
            {
                "scene": {"kind": "uniform"},
                "sensor": {"kind": "retina", "field_deg": [0.2, 0.2]},
                "output_quantity": "isomerizations",
                "pipeline": {},
            },
            "pipeline",
        ),
        (
            {
                **base,
                "sensor": {"preset": "imx363", "rows": 8, "columns": 8, "cfa": [["R", "G", "B"], ["G", "B", "R"]]},
                "output_quantity": "rendered",
            },
            "sensor.cfa",
        ),
    ]
    for body, field in cases:
        r = c.post("/v1/captures", json=body)
        assert r.status_code == 422, (body, r.text)
        fields = [e["field"] for e in r.json()["detail"]]
        assert any(f.startswith(field) for f in fields), (field, r.json())
    with pytest.raises(ValueError, match="only with white_balance"):
        PipelineSpec(wb_gains={"R": 1, "G": 1, "B": 1})
    with pytest.raises(InputError, match="grey world"):
        fit = fit_colour_correction(_cmf_sensor()[1], "D65", "srgb")
        render(np.zeros((4, 4)), np.zeros((4, 4)), "RGGB", PipelineSpec(white_balance="grey_world"), fit)


def test_colorchecker_measured_on_a_rendered_capture_of_the_chart_scene():
    spec, _ = _cmf_sensor()
    spec.update(rows=96, columns=144, pitch_m=2e-6)
    # contact imaging and through a thin lens (chart off centre; patches located by the plan's magnification)
    # through the lens the relative illumination (cos⁴, ≈ 1 % across this chart) shades the patches against the white
    # patch the scale comes from: a few tenths of a ΔE
    for optics, width, centre, tol in (
        (None, 2.4e-4, (0.0, 0.0), 0.1),
        (
            {"kind": "thin_lens", "focal_length_m": 0.004, "f_number": 2, "scene_distance_m": 1},
            0.06,
            (0.004, -0.002),
            1.0,
        ),
    ):
        cap = {
            "scene": {"kind": "color_checker", "width_m": width, "center_m": list(centre), "illuminant": "D65"},
            "sensor": spec,
            "output_quantity": "rendered",
            "pipeline": {"raw": "electrons"},
            "sampling": {"samples_per_pixel": 16},
        }
        if optics:
            cap["optics"] = optics
        b = color_checker({"capture": cap}, Limits()).body
        # a sensor seeing XYZ renders every patch true: the patches were found where the chart put them
        assert b["delta_e2000_max"] < tol, (optics, b["delta_e2000_max"])
    c = TestClient(create_app(limits=Limits()), raise_server_exceptions=False)
    bad = {"scene": {"kind": "uniform"}, "sensor": {"preset": "imx363", "rows": 16, "columns": 16}}
    r = c.post("/v1/analysis/color_checker", json={"capture": bad})
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "capture.scene.kind"
    tiny = {
        "scene": {"kind": "color_checker", "width_m": 2e-5},
        "sensor": {"preset": "imx363", "rows": 16, "columns": 16},
    }
    r = c.post("/v1/analysis/color_checker", json={"capture": tiny})
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "capture"
    r = c.post("/v1/analysis/color_checker", json={"capture": tiny, "sensor": {"preset": "imx363"}})
    assert r.status_code == 422


def test_rendered_json_is_the_documented_capture_response():
    """A rendered capture's JSON (rows × columns × 3 colour components) validates against the response schema
    the OpenAPI document publishes for POST /v1/captures (a mismatch Schemathesis found)."""
    from api.schemas import CaptureResponse

    c = TestClient(create_app())
    req = {"sensor": {"kind": "ccd", "rows": 4, "columns": 6}, "scene": {"kind": "grating"}}
    for quantity, depth in (("rendered", 3), ("filtered_radiance", 2)):
        r = c.post("/v1/captures", json={**req, "output_quantity": quantity})
        assert r.status_code == 200, r.text
        body = r.json()
        assert np.asarray(body["mean"]).ndim == depth
        CaptureResponse.model_validate(body)
