"""HTTP contract of the display models: every kind over POST /v1/displays (json, exr, png), spectral and
time-slice outputs, field-naming errors, and displays as scenes for POST /v1/captures (the camera-on-CRT
moiré).  Real app, no mocks; expected values computed independently here.
"""

from __future__ import annotations

import io
import json
import math

import numpy as np
import OpenEXR
import pytest
from PIL import Image

from service.engine.limits import Limits

IMG = {"values": [[0, 128, 255], [255, 64, 10]], "dtype": "uint8"}


def _post(client, body, fmt="json"):
    return client.post(f"/v1/displays?format={fmt}", json=body)


def _read_exr(content, tmp_path):
    path = tmp_path / "d.exr"
    path.write_bytes(content)
    f = OpenEXR.File(str(path), separate_channels=True)
    return f.header(), {k: np.array(v.pixels) for k, v in f.channels().items()}


# ---------------------------------------------------------------- every kind has working defaults
@pytest.mark.parametrize(
    "display",
    [
        {"kind": "sample_and_hold"},
        {"kind": "crt"},
        {"kind": "crt", "mask": "aperture_grille"},
        {"kind": "subpixel"},
        {"kind": "subpixel", "layout": "bgr_stripe"},
        {"kind": "subpixel", "layout": "delta"},
        {"kind": "subpixel", "layout": "pentile_rgbg"},
        {"kind": "filter"},
        {"kind": "filter", "filter": "kaiser_sinc", "filter_params": {"half_width": 15, "beta": 6}},
    ],
    ids=lambda d: "-".join(str(v) for v in d.values() if not isinstance(v, dict)),
)
def test_every_kind_with_defaults(client, assert_ok, display):
    data = assert_ok(_post(client, {"image": IMG, "display": display, "oversampling": 2})).json()
    for key in (
        "shape",
        "luminance",
        "std_error",
        "xyz",
        "xyz_units",
        "plan",
        "timing_s",
        "basis",
        "basis_coefficients",
        "grid",
        "temporal",
    ):
        assert key in data, key
    assert data["shape"] == [4, 6]
    lum = np.array(data["luminance"])
    assert lum.shape == (4, 6) and np.all(np.isfinite(lum))
    assert "time-averaged" in data["temporal"] and "time-averaged" in data["units"]
    # XYZ is the basis coefficients through 683 ∫ cmf B_k dλ, computed here from the returned basis spectra
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import colour
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    lam = np.array(data["basis"]["wavelengths_nm"])
    B = np.array(data["basis"]["spectral_radiance"])  # (K, n)
    grid = np.arange(360.0, 831.0, 0.25)
    cm = np.stack([np.interp(grid, cmfs.wavelengths, cmfs.values[:, i]) for i in range(3)])
    Bg = np.stack([np.interp(grid, lam, b, left=0, right=0) for b in B])
    M = 683.0 * np.trapezoid(cm[:, None, :] * Bg[None, :, :], grid, axis=2)  # (3, K)
    coef = np.array(data["basis_coefficients"])
    np.testing.assert_allclose(coef @ M.T, np.array(data["xyz"]), rtol=2e-3, atol=1e-6)


def test_plan_says_what_is_time_averaged(client, assert_ok):
    data = assert_ok(
        _post(client, {"image": IMG, "display": {"kind": "crt"}, "oversampling": 2, "time_slices_s": [0.002]})
    ).json()
    plan = data["plan"]
    assert plan["dimensions"]["time"]["status"] == "exact"
    assert "phosphor" in plan["dimensions"]["time"]["reason"]
    assert plan["dimensions"]["wavelength"]["status"] == "exact"
    assert plan["display"]["kind"] == "crt" and plan["display"]["mask"] == "shadow_mask"
    assert plan["display"]["primaries"] == "Typical CRT Brainard 1997"
    (sl,) = data["time_slices"]
    assert sl["t_s"] == 0.002 and sl["temporal"].startswith("instantaneous")
    assert np.array(sl["luminance"]).shape == (4, 6)


# ---------------------------------------------------------------- spectral output
def test_spectral_radiance_output_and_luminance_from_it(client, assert_ok, tmp_path):
    lam = list(np.arange(380.0, 781.0, 1.0))
    body = {
        "image": {"values": [[[255, 255, 255], [255, 0, 0]]], "dtype": "uint8"},
        "display": {"kind": "sample_and_hold", "primaries": "Apple Studio Display", "peak_luminance_cd_m2": 150},
        "oversampling": 1,
        "spectral_wavelengths_nm": lam,
    }
    data = assert_ok(_post(client, body)).json()
    L = np.array(data["spectral_radiance"]["values"])  # (1, 2, n) W·sr⁻¹·m⁻²·nm⁻¹
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import colour
    ybar = np.interp(
        lam,
        colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"].wavelengths,
        colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"].values[:, 1],
    )
    Y = 683.0 * np.trapezoid(L * ybar, lam, axis=-1)
    np.testing.assert_allclose(Y, np.array(data["luminance"]), rtol=2e-3)
    assert data["luminance"][0][0] == pytest.approx(150.0, rel=1e-9)  # white at the peak
    # EXR: S0.<λ>nm channels (spectral OpenEXR convention), coefficients and XYZ
    body["spectral_wavelengths_nm"] = [550.0, 550.5, 600.25]
    header, ch = _read_exr(assert_ok(_post(client, body, "exr"), "image/x-exr").content, tmp_path)
    assert {"X", "Y", "Z", "Y_std_error", "coef.R", "coef.G", "coef.B", "S0.550nm", "S0.550,5nm", "S0.600,25nm"} <= set(
        ch
    )
    assert header["spectralLayoutVersion"] == "1.0"
    basis = json.loads(header["basis"])
    assert basis["names"] == ["R", "G", "B"]


def test_png_preview_of_a_crt(client, assert_ok):
    r = assert_ok(_post(client, {"image": IMG, "display": {"kind": "crt"}, "oversampling": 3}, "png"), "image/png")
    im = Image.open(io.BytesIO(r.content))
    assert im.mode == "RGB" and im.size == (9, 6)


def test_ambient_light_on_a_black_image(client, assert_ok):
    body = {
        "image": {"values": [[0, 0], [0, 0]], "dtype": "uint8"},
        "display": {
            "kind": "sample_and_hold",
            "ambient": {"illuminant": "D65", "illuminance_lux": 250, "reflectance": 0.04},
        },
        "oversampling": 2,
    }
    data = assert_ok(_post(client, body)).json()
    np.testing.assert_allclose(np.array(data["luminance"]), 0.04 * 250 / math.pi, rtol=1e-9)  # ρE/π
    assert data["basis"]["names"] == ["R", "G", "B", "ambient"]
    xyz = np.array(data["xyz"])[0, 0]
    assert xyz[0] / xyz.sum() == pytest.approx(0.3127, abs=3e-4)  # the reflected light is D65
    coef = np.array(data["basis_coefficients"])
    np.testing.assert_array_equal(coef[..., :3], 0.0)
    np.testing.assert_array_equal(coef[..., 3], 1.0)


def test_viewing_distance_gives_visual_angles(client, assert_ok):
    body = {
        "image": IMG,
        "display": {"kind": "sample_and_hold", "pitch_m": 2.5e-4, "viewing_distance_m": 0.5},
        "oversampling": 2,
    }
    grid = assert_ok(_post(client, body)).json()["grid"]
    x = np.array(grid["x_deg"])
    cell = 2.5e-4 / 2
    expect = np.degrees(np.arctan(((np.arange(6) - 2.5) * cell) / 0.5))
    np.testing.assert_allclose(x, expect, rtol=1e-12)
    assert grid["pixels_per_degree_on_axis"] == pytest.approx(1 / np.degrees(2 * np.arctan(1.25e-4 / 0.5)))
    assert grid["pixels_per_degree_on_axis"] == pytest.approx(34.9, abs=0.1)


# ---------------------------------------------------------------- bad input → 4xx naming the field
@pytest.mark.parametrize(
    "display,image,field",
    [
        ({"kind": "subpixel", "layout": "rgbw"}, IMG, "display.layout"),
        ({"kind": "crt", "eotf": "hlg"}, IMG, "display.eotf"),
        ({"kind": "crt", "spot_sigma_x": 0}, IMG, "display.spot_sigma_x"),
        ({"kind": "crt", "spot_sigma_y": -1.0}, IMG, "display.spot_sigma_y"),
        ({"kind": "crt", "mask": "slot_mask"}, IMG, "display.mask"),
        ({"kind": "crt", "phosphor_decay_s": [1e-3, 0, 1e-3]}, IMG, "display.phosphor_decay_s.1"),
        ({"kind": "crt", "mask_open_fraction": 0.95}, IMG, "display"),
        ({"kind": "sample_and_hold", "primaries": "Sony Trinitron"}, IMG, "display.primaries"),
        (
            {
                "kind": "sample_and_hold",
                "primaries": {"wavelengths_nm": [400, 500], "red": [1, 1], "green": [1], "blue": [1, 1]},
            },
            IMG,
            "display.primaries",
        ),
        ({"kind": "sample_and_hold", "black_level_cd_m2": 200}, IMG, "display"),
        ({"kind": "sample_and_hold", "eotf": "pq", "peak_luminance_cd_m2": 20000}, IMG, "display.peak_luminance_cd_m2"),
        ({"kind": "filter", "filter": "hann"}, IMG, "display.filter"),
        ({"kind": "filter", "filter": "kaiser_sinc", "filter_params": {"beta": -1}}, IMG, "display.filter_params"),
        ({"kind": "sample_and_hold", "ambient": {"illuminant": "D99"}}, IMG, "display.ambient.illuminant"),
        ({"kind": "plasma"}, IMG, "display.kind"),
        ({"kind": "crt"}, {"values": [[0, 256]], "dtype": "uint8"}, "image.values"),
        ({"kind": "crt"}, {"values": [[0, 1.5]], "dtype": "float"}, "image.values"),
        ({"kind": "crt"}, {"values": [[0, 65536]], "dtype": "uint16"}, "image.values"),
    ],
    ids=lambda v: v if isinstance(v, str) else "",
)
def test_bad_display_input_names_the_field(client, assert_problem, display, image, field):
    assert_problem(_post(client, {"image": image, "display": display, "oversampling": 2}), 422, field)


def test_image_too_large_and_too_many_outputs(make_client, assert_problem):
    c = make_client(Limits(max_display_pixels=4))
    assert_problem(c.post("/v1/displays", json={"image": IMG, "display": {"kind": "crt"}}), 413, "image.values")
    c = make_client(Limits(max_photosites=100))
    body = {
        "image": IMG,
        "display": {"kind": "subpixel"},
        "oversampling": 2,
        "spectral_wavelengths_nm": list(np.arange(400.0, 700.0, 5.0)),
    }
    assert_problem(c.post("/v1/displays", json=body), 413, "spectral_wavelengths_nm")


def test_wide_spots_cost_is_bounded(make_client, assert_problem):
    c = make_client(Limits(max_samples=300_000))  # 64² × 4 outputs × 16 samples = 262 144: within it
    body = {
        "image": {"values": [[128] * 64] * 64, "dtype": "uint8"},
        "display": {"kind": "crt", "spot_sigma_x": 20, "spot_sigma_y": 20},
        "oversampling": 2,
        "sampling": {"samples_per_pixel": 16},
    }
    err = assert_problem(c.post("/v1/displays", json=body), 413, "sampling.samples_per_pixel")
    assert "emitter evaluations" in err["detail"][0]["message"]  # a 240σ-wide window of pixels per sample


def test_bad_display_scene_names_the_field(client, capture_body, assert_problem):
    scene = {"kind": "display", "display": {"kind": "crt", "spot_sigma_x": 0}, "image": IMG}
    assert_problem(client.post("/v1/captures", json=capture_body(scene=scene)), 422, "scene.display.spot_sigma_x")
    scene = {"kind": "display", "display": {"kind": "subpixel", "layout": "x"}, "image": IMG}
    assert_problem(client.post("/v1/captures", json=capture_body(scene=scene)), 422, "scene.display.layout")
    scene = {"kind": "display", "image": {"values": [[300]]}}
    assert_problem(client.post("/v1/captures", json=capture_body(scene=scene)), 422, "scene.image.values")
    scene = {"kind": "display", "image": IMG, "temporal": "frame_average", "motion_px_per_s": [10, 0]}
    assert_problem(client.post("/v1/captures", json=capture_body(scene=scene)), 422, "scene.temporal")


# ---------------------------------------------------------------- a display is a scene: camera on a CRT
# box primaries, 1e-3 W·sr⁻¹·m⁻²·nm⁻¹ on 400–500 (B), 500–600 (G), 600–700 nm (R), with 0.001 nm edges
BOX_PRIMARIES = {
    "wavelengths_nm": [399.999, 400.0, 499.999, 500.0, 599.999, 600.0, 700.0, 700.001],
    "red": [0, 0, 0, 0, 0, 1e-3, 1e-3, 0],
    "green": [0, 0, 0, 1e-3, 1e-3, 0, 0, 0],
    "blue": [0, 1e-3, 1e-3, 0, 0, 0, 0, 0],
    "absolute": True,
}


def test_camera_on_aperture_grille_shows_the_moire_beat(client, assert_ok):
    """A uniform green CRT field behind an aperture grille of pitch P = 250 µm, photographed in contact by a
    CCD of pitch p_s = 240 µm (fill factor 0.25: a 120 µm aperture): the stripes alias to a beat of period
    |1/P − 1/p_s|⁻¹ = 6 mm = 25 photosites.  Measured two ways: (1) the dominant non-DC frequency of the
    row-averaged capture is 4 cycles over 100 columns; (2) every photosite matches the exact stripe coverage
    of its aperture, Σ_k W_k·(3/f)·coverage_k/width, with W_k = ∫_band_k λ dλ / ∫_400^700 λ dλ for the
    box primaries (flat QE on 400–700 nm), within its Monte Carlo error (independent samples: a stratified
    pattern's replicates all count the same stripe fraction, so their spread would understate the error)."""
    P, ps, ff, f_open = 250e-6, 240e-6, 0.25, 0.8
    display = {
        "kind": "crt",
        "mask": "aperture_grille",
        "mask_pitch_m": P,
        "mask_open_fraction": f_open,
        "pitch_m": 300e-6,
        "spot_sigma_x": 1.0,
        "spot_sigma_y": 1.0,
        "primaries": BOX_PRIMARIES,
        "eotf": "linear",
    }
    scene = {
        "kind": "display",
        "display": display,
        "temporal": "frame_average",
        "image": {"values": [[[0.0, 1.0, 0.0]] * 96] * 16, "dtype": "float"},
    }
    body = {
        "scene": scene,
        "sensor": {
            "kind": "ccd",
            "rows": 4,
            "columns": 100,
            "pitch_m": ps,
            "fill_factor": ff,
            "wavelength_range_nm": [400, 700],
        },
        "sampling": {"sampler": "random", "samples_per_pixel": 128, "seed": 3},
        "output_quantity": "filtered_radiance",
    }
    data = assert_ok(client.post("/v1/captures", json=body)).json()
    mean, se = np.array(data["mean"]), np.array(data["std_error"])
    assert data["plan"]["dimensions"]["wavelength"]["status"] == "exact"
    assert data["plan"]["dimensions"]["area"]["status"] == "sampled"
    # (1) the beat
    prof = mean.mean(axis=0)
    spec = np.abs(np.fft.rfft(prof - prof.mean()))
    beat_period_px = 1 / abs(1 / P - 1 / ps) / ps
    assert beat_period_px == pytest.approx(25.0)
    assert int(np.argmax(spec)) == round(100 / beat_period_px) == 4
    assert spec[4] > 5 * np.max(np.delete(spec, [3, 4, 5]))
    assert prof.max() > 2 * prof.min()  # a strong, visible beat
    # (2) the exact expectation from stripe coverage (green stripes: colour 1 at x = (3m + 1)·P/3)
    a = ps * math.sqrt(ff)
    xc = (np.arange(100) - 49.5) * ps
    s, w = P / 3, f_open * P / 3

    def covered(u):  # length of green phosphor in (−∞, u], up to a constant: a periodic box train
        v = u + 0.5 * w - s
        q = np.floor(v / P)
        return q * w + np.clip(v - q * P, 0, w)  # (floor and remainder from one division)

    frac = (covered(xc + a / 2) - covered(xc - a / 2)) / a
    W_g = (600**2 - 500**2) / (700**2 - 400**2)  # ∫ λ dλ over the green band / the QE band
    expected = 1e-3 * W_g * (3 / f_open) * frac
    # (the 0.001 nm edges of the tables change W_g by < 1e-5; cells with no phosphor are exactly 0)
    z = (mean - expected[None, :]) / (se + 1e-5 * expected.max())
    assert np.mean(np.abs(z) < 3.5) > 0.98 and np.abs(z).max() < 5.5, np.abs(z).max()
    assert np.mean(se) > 0


def test_camera_on_shadow_mask_beats_at_the_horizontal_period(client, assert_ok):
    """Shadow mask of dot pitch 250 µm: the column-averaged pattern repeats every (√3/2)·250 = 216.5 µm, so a
    CCD of pitch 225 µm sees a beat of |1/216.5 − 1/225|⁻¹ µm ≈ 25.5 photosites (4 cycles over 102)."""
    P, ps = 250e-6, 225e-6
    Px = math.sqrt(3) / 2 * P
    display = {
        "kind": "crt",
        "mask": "shadow_mask",
        "mask_pitch_m": P,
        "pitch_m": 300e-6,
        "spot_sigma_x": 1.0,
        "spot_sigma_y": 1.0,
        "primaries": BOX_PRIMARIES,
        "eotf": "linear",
    }
    scene = {
        "kind": "display",
        "display": display,
        "temporal": "frame_average",
        "image": {"values": [[[0.0, 1.0, 0.0]] * 84] * 24, "dtype": "float"},
    }
    body = {
        "scene": scene,
        "sensor": {
            "kind": "ccd",
            "rows": 24,
            "columns": 102,
            "pitch_m": ps,
            "fill_factor": 0.25,
            "wavelength_range_nm": [400, 700],
        },
        "sampling": {"sampler": "jittered", "samples_per_pixel": 32, "seed": 5},
    }
    mean = np.array(assert_ok(client.post("/v1/captures", json=body)).json()["mean"])
    prof = mean.mean(axis=0)
    spec = np.abs(np.fft.rfft(prof - prof.mean()))
    period = 1 / abs(1 / Px - 1 / ps) / ps
    assert round(102 / period) == 4
    assert int(np.argmax(spec[1:20])) + 1 == 4


def test_time_varying_crt_capture_agrees_with_frame_average(client, assert_ok):
    """A capture over exactly one frame period sees the periodic steady state's frame average: the
    time-varying scene (t sampled by the shutter) and the static frame average agree within errors
    (the `random` sampler: with 4 replicates the error estimate of such a peaky integrand has t₃ tails)."""
    display = {
        "kind": "crt",
        "mask": "none",
        "pitch_m": 5e-6,
        "phosphor_decay_s": [3e-3, 3e-3, 3e-3],
        "spot_sigma_x": 0.6,
        "spot_sigma_y": 0.6,
    }
    img = {"values": [[0, 255, 128, 40, 200, 90]] * 6, "dtype": "uint8"}
    base = {
        "sensor": {"kind": "ccd", "rows": 6, "columns": 6, "pitch_m": 5e-6},
        "exposure_s": 1 / 60,
        "sampling": {"sampler": "random", "samples_per_pixel": 256, "seed": 2, "method": "monte_carlo"},
    }
    tv = assert_ok(
        client.post("/v1/captures", json={**base, "scene": {"kind": "display", "display": display, "image": img}})
    ).json()
    fa = assert_ok(
        client.post(
            "/v1/captures",
            json={**base, "scene": {"kind": "display", "display": display, "image": img, "temporal": "frame_average"}},
        )
    ).json()
    assert tv["plan"]["dimensions"]["time"]["status"] == "sampled"
    assert fa["plan"]["dimensions"]["time"]["status"] == "dropped"
    a, b = np.array(tv["mean"]), np.array(fa["mean"])
    sa, sb = np.array(tv["std_error"]), np.array(fa["std_error"])
    z = (a - b) / np.sqrt(sa**2 + sb**2)  # independent samples: z ≈ N(0, 1)
    assert np.mean(np.abs(z) < 3) > 0.9 and np.abs(z).max() < 5, z
    assert a.mean() == pytest.approx(b.mean(), rel=0.02)
    # a short exposure at the start of the frame catches only the top rows just scanned (fast phosphor)
    fast = {**display, "phosphor_decay_s": [2e-4, 2e-4, 2e-4]}
    short = assert_ok(
        client.post(
            "/v1/captures",
            json={**base, "exposure_s": 2e-3, "scene": {"kind": "display", "display": fast, "image": img}},
        )
    ).json()
    m = np.array(short["mean"])
    assert m[0].mean() > 1e3 * m[-1].mean()  # τ = 0.2 ms: only the rows just scanned are lit


def test_pq_peak_at_the_top_of_its_range_is_accepted_and_reaches_it(client):
    """ST 2084 full white is 10 000 cd/m² (colour-science's eotf_ST2084(1)); a 10 000 cd/m² PQ display shows it."""
    body = {
        "image": {"values": [[[1.0, 1.0, 1.0]]], "dtype": "float"},
        "display": {"kind": "sample_and_hold", "eotf": "pq", "peak_luminance_cd_m2": 10000},
        "oversampling": 1,
    }
    r = client.post("/v1/displays", json=body)
    assert r.status_code == 200, r.text
    assert np.mean(r.json()["luminance"]) == pytest.approx(10000.0, rel=1e-6)
