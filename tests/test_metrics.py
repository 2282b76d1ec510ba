"""Image-quality metrics against closed forms: the e-SFR of box photosites (|sinc|) and of a defocused thin lens
(|sinc|·|2J₁(πcf)/(πcf)|), SNR against the EMVA 1288 model and the photon-transfer gain against the sensor's K,
the HTTP endpoints and their refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fastapi.testclient import TestClient

from api.app import create_app
from service import capture
from service.app.metrics import sfr, snr
from service.app.metrics_sfr import box_pixel_mtf, defocus_disk_mtf, slanted_edge_sfr
from service.engine.errors import InputError
from service.engine.limits import Limits

EDGE = {"kind": "slanted_edge", "angle_deg": 5, "contrast": 0.5, "mean_radiance": 1}


@pytest.mark.parametrize("fill_factor", [1.0, 0.5, 0.25])
def test_esfr_of_box_photosites_is_sinc_to_003_up_to_nyquist(fill_factor):
    res = sfr(
        {
            "capture": {
                "scene": EDGE,
                "sensor": {"kind": "ccd", "rows": 64, "columns": 64, "fill_factor": fill_factor},
                "output_quantity": "filtered_radiance",
            }
        },
        Limits(),
    )
    s = res.sfr
    f = s.frequencies_cy_px
    ref = box_pixel_mtf(f, math.sqrt(fill_factor), s.edge_angle_deg)
    below = f <= 0.5
    assert np.max(np.abs(s.mtf[below] - ref[below])) < 0.03
    assert abs(s.mtf_nyquist - float(box_pixel_mtf(np.array([0.5]), math.sqrt(fill_factor), 5.0)[0])) < 0.03
    assert abs(abs(s.edge_angle_deg) - 5.0) < 0.05
    np.testing.assert_allclose(res.reference_mtf, ref)


def test_esfr_of_a_horizontal_edge_and_of_an_image():
    r = capture(
        {
            "scene": {**EDGE, "angle_deg": 85},
            "sensor": {"kind": "ccd", "rows": 64, "columns": 64},
            "output_quantity": "filtered_radiance",
        }
    )
    s = slanted_edge_sfr(r.mean, 5e-6)
    assert s.orientation == "horizontal"
    ref = box_pixel_mtf(s.frequencies_cy_px, 1.0, s.edge_angle_deg)
    below = s.frequencies_cy_px <= 0.5
    assert np.max(np.abs(s.mtf[below] - ref[below])) < 0.03
    # the same measurement from the capture's mean sent as an image
    res = sfr({"image": r.mean.tolist(), "pitch_m": 5e-6}, Limits())
    np.testing.assert_allclose(res.sfr.mtf, s.mtf)
    assert res.json_body()["mtf50_cycles_per_mm"] == pytest.approx(s.mtf50_cy_px / 5e-3)


@pytest.mark.parametrize("blur_px", [2.0, 4.0])
def test_esfr_of_a_defocused_thin_lens_matches_sinc_times_the_disk_mtf(blur_px):
    f, n, dist, pitch = 0.05, 2.8, 1.0, 5e-6
    aperture = f / n
    v = 1 / (1 / f - 1 / dist)  # image of the scene plane
    v_sensor = v + blur_px * pitch * v / aperture  # sensor behind it: blur circle c = A·|v_s − v|/v
    focus = 1 / (1 / f - 1 / v_sensor)
    r = capture(
        {
            "scene": EDGE,
            "sensor": {"kind": "ccd", "rows": 64, "columns": 64, "pitch_m": pitch},
            "optics": {
                "kind": "thin_lens",
                "focal_length_m": f,
                "f_number": n,
                "scene_distance_m": dist,
                "focus_distance_m": focus,
            },
            "sampling": {"samples_per_pixel": 256, "seed": 1},
            "output_quantity": "filtered_radiance",
        }
    )
    s = slanted_edge_sfr(r.mean, pitch)
    fr = s.frequencies_cy_px
    ref = box_pixel_mtf(fr, 1.0, s.edge_angle_deg) * np.abs(defocus_disk_mtf(fr, blur_px))
    below = fr <= 0.5
    assert np.max(np.abs(s.mtf[below] - ref[below])) < 0.03
    # and the blur is really there: well below the box photosites alone at half Nyquist
    assert s.mtf[np.searchsorted(fr, 0.25)] < box_pixel_mtf(np.array([0.25]))[0] - 0.1


def test_esfr_refusals():
    with pytest.raises(InputError, match="uniform"):
        slanted_edge_sfr(np.ones((16, 16)))
    with pytest.raises(InputError, match="8 × 8"):
        slanted_edge_sfr(np.ones((4, 16)))
    step = np.zeros((32, 32))
    step[:, 16:] = 1.0  # an edge exactly along the columns: no phase diversity
    with pytest.raises(InputError, match="1°–20°"):
        slanted_edge_sfr(step)
    bad = step.copy()
    bad[0, 0] = np.nan
    with pytest.raises(InputError, match="NaN"):
        slanted_edge_sfr(bad)


def test_snr_matches_the_emva_model_and_photon_transfer_recovers_k():
    res = snr(
        {
            "capture": {
                "scene": {"kind": "uniform", "radiance": 1e-5},
                "sensor": {"preset": "imx174", "rows": 32, "columns": 32},
            },
            "repeats": 32,
            "exposures_s": [0.001, 0.003, 0.01, 0.03, 0.1],
        },
        Limits(),
    ).body
    for p in res["points"]:
        # 1024 photosites × 31 dof: the variance estimate is good to ~1 %, the SNR to ~0.5 %
        assert p["snr"] == pytest.approx(p["model_snr"], rel=0.03)
    pt = res["photon_transfer"]
    assert pt["points_used"] == 5
    assert pt["system_gain_dn_per_e_fit"] == pytest.approx(pt["system_gain_dn_per_e_sensor"], rel=0.02)
    # SNR grows as √μe in the shot-noise regime
    s = [p["snr"] for p in res["points"]]
    assert s == sorted(s)


def test_snr_patches_and_saturation():
    body = snr(
        {
            "capture": {
                "scene": {"kind": "checkerboard", "square_m": 8e-5, "low": 1e-6, "high": 1e-5},
                "sensor": {"preset": "imx174", "rows": 32, "columns": 32, "pitch_m": 5e-6},
            },
            "repeats": 8,
            "exposures_s": [0.01, 100.0],
            "patches": [
                {"row": 2, "column": 2, "rows": 10, "columns": 10},
                {"row": 18, "column": 2, "rows": 10, "columns": 10},
            ],
        },
        Limits(),
    ).body
    pts = {(p["exposure_s"], p["patch"]): p for p in body["points"]}
    assert pts[(0.01, 0)]["expected_electrons"] != pytest.approx(pts[(0.01, 1)]["expected_electrons"], rel=0.5)
    assert not pts[(100.0, 0)]["below_70_percent_saturation"]  # saturated points are left out of the K fit
    assert body["photon_transfer"]["points_used"] == 2


def test_metric_endpoints_json_png_and_refusals():
    c = TestClient(create_app(limits=Limits()), raise_server_exceptions=False)
    cap = {"scene": EDGE, "sensor": {"kind": "ccd", "rows": 32, "columns": 32}, "output_quantity": "filtered_radiance"}
    r = c.post("/v1/analysis/sfr", json={"capture": cap})
    assert r.status_code == 200 and 0.55 < r.json()["mtf_at_nyquist"] < 0.7
    for path, body in (
        ("/v1/analysis/sfr", {"capture": cap}),
        (
            "/v1/analysis/snr",
            {
                "capture": {
                    "scene": {"kind": "uniform", "radiance": 1e-5},
                    "sensor": {"preset": "imx174", "rows": 8, "columns": 8},
                }
            },
        ),
        ("/v1/analysis/color_checker", {"sensor": {"preset": "imx363"}, "patch_photosites": 8}),
    ):
        r = c.post(path + "?format=png", json=body)
        assert r.status_code == 200 and r.headers["content-type"] == "image/png" and r.content[:4] == b"\x89PNG"
    bad = [
        ("/v1/analysis/sfr", {}, "body"),
        ("/v1/analysis/sfr", {"image": [[1.0] * 16] * 16}, "image"),
        (
            "/v1/analysis/sfr",
            {"capture": {**cap, "sensor": {"preset": "imx363", "rows": 32, "columns": 32}}},
            "capture.sensor.cfa",
        ),
        (
            "/v1/analysis/snr",
            {"capture": cap, "patches": [{"row": 30, "column": 0, "rows": 8, "columns": 8}]},
            "patches.0",
        ),
        ("/v1/analysis/color_checker", {"sensor": {"preset": "kaf3200me"}}, "sensor.cfa"),
        ("/v1/analysis/color_checker", {"sensor": {"preset": "imx363"}, "patch_photosites": 7}, "body"),
    ]
    for path, body, field in bad:
        r = c.post(path, json=body)
        assert r.status_code == 422, (path, r.text)
        fields = [e["field"] for e in r.json()["detail"]]
        assert any(f.startswith(field) for f in fields), (field, r.json())


def test_esfr_of_a_rendered_bayer_capture_measures_its_luminance():
    body = {
        "capture": {
            "scene": {**EDGE, "spectrum": {"kind": "illuminant", "name": "D65", "luminance_cd_m2": 100}},
            "sensor": {"preset": "imx363", "rows": 64, "columns": 64},
            "output_quantity": "rendered",
            "pipeline": {"raw": "electrons", "demosaic": "bilinear"},
        }
    }
    res = sfr(body, Limits())
    s = res.sfr
    assert res.reference_mtf is None  # demosaicing has no closed form here
    box = box_pixel_mtf(s.frequencies_cy_px, 1.0, s.edge_angle_deg)
    # bilinear interpolation blurs: the rendered luminance's MTF lies below the photosites' own at mid frequencies
    i = np.searchsorted(s.frequencies_cy_px, 0.25)
    assert s.mtf[i] < box[i] and s.mtf[0] == pytest.approx(1.0)
    assert 0.1 < s.mtf50_cy_px < 0.6
