"""Defaults that are physically sensible and warnings that tell the truth (issue 14): default scene levels
near an indoor scene, a default exposure that does not clip, the thin lens focused on the scene, the usual
magnification, and each plan warning with the figure behind it, checked against closed forms."""

from __future__ import annotations

import math

import colour
import numpy as np
import pytest
from colour.constants import CONSTANT_K_M

from service import capture
from service.app.scene_specs import DEFAULT_GREY_RADIANCE
from service.engine.optics import Pinhole, ThinLens


def codes(r) -> dict:
    return {w["code"]: w for w in r.plan["warnings"]}


# ---------------------------------------------------------------- defaults
def test_default_grey_level_is_about_100_cd_m2():
    # a flat spectral radiance over the visible, luminance by colour-science's CIE 1931 2° ȳ
    shape = colour.SpectralShape(360, 830, 1)
    sd = colour.SpectralDistribution(np.full(471, DEFAULT_GREY_RADIANCE), shape.wavelengths)
    y = colour.sd_to_XYZ(sd, method="Integration", k=CONSTANT_K_M)[1]
    assert y == pytest.approx(100.0, rel=2e-3)


@pytest.mark.parametrize(
    "scene",
    [
        {"kind": "uniform"},
        {"kind": "slanted_edge"},
        {"kind": "zone_plate"},
        {"kind": "grating"},
        {"kind": "checkerboard"},
        {"kind": "color_checker"},
    ],
)
def test_defaults_neither_clip_nor_vanish_in_dn(scene):
    r = capture({"scene": scene, "sensor": {"kind": "ccd"}, "output_quantity": "dn"})
    full = 2**12 - 1
    assert not codes(r).get("clipped") and np.mean(r.mean >= full) == 0
    # well above the floor: 5 ms at ≈ 100 cd/m² is ~8000 e⁻ of 20 000 (the ColorChecker's mean reflectance ≈ 0.2)
    assert r.mean.mean() > 0.03 * full
    assert np.ptp(r.mean) > 0 or scene["kind"] == "uniform"


def test_thin_lens_focuses_on_the_scene_by_default_and_reports_the_usual_magnification():
    optics = {"kind": "thin_lens", "focal_length_m": 0.05, "f_number": 2.8, "scene_distance_m": 1.0}
    r = capture(
        {
            "scene": {"kind": "slanted_edge"},
            "sensor": {"kind": "ccd", "rows": 8, "columns": 8},
            "optics": optics,
            "output_quantity": "electrons",
            "sampling": {"samples_per_pixel": 4},
        }
    )
    o = r.plan["optics"]
    assert o["defocus_blur_diameter_m"] == pytest.approx(0.0, abs=1e-15)
    assert o["image_distance_m"] == pytest.approx(1 / (1 / 0.05 - 1 / 1.0))
    assert o["magnification"] == pytest.approx(0.05 / (1.0 - 0.05))  # f/(s_o − f) = s_i/s_o < 1
    assert "defocus_blur" not in codes(r)
    assert Pinhole(0.05, 8, 2.0).magnification == pytest.approx(0.025)


def test_magnification_is_image_over_object_size():
    # an edge at scene x = 1 mm images at sensor x = m · 1 mm
    lens = ThinLens(0.05, 2.8, 1.0, 1.0)
    qx, _, _ = lens.map(np.array([1e-3 * lens.magnification]), np.array([0.0]), np.array([[0.5, 0.5]]))
    assert qx[0] == pytest.approx(1e-3, rel=1e-12)
    assert lens.magnification < 1


# ---------------------------------------------------------------- warnings
def test_defocus_warning_figure_is_the_blur_circle_in_photosites():
    f, n, d, pitch = 0.05, 2.0, 1.0, 5e-6
    optics = {
        "kind": "thin_lens",
        "focal_length_m": f,
        "f_number": n,
        "scene_distance_m": d,
        "focus_distance_m": "infinity",
    }
    r = capture(
        {
            "scene": {"kind": "uniform"},
            "sensor": {"kind": "ccd", "rows": 4, "columns": 4, "pitch_m": pitch},
            "optics": optics,
            "output_quantity": "electrons",
        }
    )
    w = codes(r)["defocus_blur"]
    # focused at infinity, an object at d blurs to f²/(N·d) on the sensor
    assert w["figure"] == pytest.approx(f * f / (n * d) / pitch, rel=1e-12)
    assert w["threshold"] == 1.0 and "photosites" in w["message"]


def test_diffraction_warning_figure_is_the_airy_diameter_in_pitches():
    r = capture(
        {
            "scene": {"kind": "uniform"},
            "sensor": {"kind": "ccd", "rows": 4, "columns": 4, "pitch_m": 1.4e-6, "wavelength_range_nm": [500, 600]},
            "optics": {"kind": "pinhole", "focal_length_m": 0.01, "f_number": 16, "scene_distance_m": 1.0},
            "output_quantity": "electrons",
        }
    )
    w = codes(r)["diffraction_limited"]
    # photon-weighted mean wavelength of a flat QE over 500–600 nm: ∫λ² / ∫λ
    lam = (600**3 - 500**3) / 3 / ((600**2 - 500**2) / 2)
    assert w["figure"] == pytest.approx(2.44 * lam * 1e-9 * 16 / 1.4e-6, rel=1e-4)
    assert "NOT simulated" in w["message"]


def test_above_nyquist_warning_for_a_zone_plate_and_a_fine_image_not_for_a_coarse_one():
    k, pitch, n = 3e9, 5e-6, 48
    r = capture(
        {
            "scene": {"kind": "zone_plate", "k": k},
            "sensor": {"kind": "ccd", "rows": n, "columns": n},
            "output_quantity": "filtered_radiance",
        }
    )
    w = codes(r)["above_nyquist"]
    f_max = k * math.hypot(n * pitch / 2, n * pitch / 2) / math.pi  # local frequency k·r/π at the corner
    assert w["figure"] == pytest.approx(f_max / (0.5 / pitch), rel=1e-12)
    fine = {"kind": "image", "values": np.ones((40, 40)).tolist(), "pixel_pitch_m": 1e-6}
    coarse = {**fine, "pixel_pitch_m": 2e-5}
    sensor = {"kind": "ccd", "rows": 8, "columns": 8, "pitch_m": pitch}
    rf = capture({"scene": fine, "sensor": sensor, "output_quantity": "filtered_radiance"})
    assert codes(rf)["above_nyquist"]["figure"] == pytest.approx(pitch / 1e-6)
    rc = capture({"scene": coarse, "sensor": sensor, "output_quantity": "filtered_radiance"})
    assert "above_nyquist" not in codes(rc)


def test_clipped_and_noise_floor_warnings_count_photosites():
    # an edge whose bright side saturates and whose dark side is below the dark noise
    sensor = {"kind": "ccd", "rows": 10, "columns": 10, "pitch_m": 5e-6}
    base = {
        "scene": {
            "kind": "slanted_edge",
            "angle_deg": 0,
            "contrast": 0.999999,
            "mean_radiance": 0.05,
            "center_m": [0.0, 0.0],
        },
        "sensor": sensor,
        "output_quantity": "dn",
    }
    r = capture(base)
    w = codes(r)
    assert w["clipped"]["figure"] == pytest.approx(0.5) and w["noise_floor"]["figure"] == pytest.approx(0.5)
    # clipping is real in DN: the bright half sits at the well, 20 000 e⁻ × 0.2 DN/e⁻ (± 1 DN of read noise)
    assert np.all(r.mean[:, 5:] >= 4000 - 6)


def test_adaptive_cap_warning():
    r = capture(
        {
            "scene": {"kind": "zone_plate", "k": 3e10},
            "sensor": {"kind": "ccd", "rows": 8, "columns": 8},
            "sampling": {
                "samples_per_pixel": 4,
                "target_rel_error": 1e-6,
                "max_samples_per_pixel": 16,
                "method": "monte_carlo",
            },
            "output_quantity": "filtered_radiance",
        }
    )
    w = codes(r)["adaptive_cap"]
    assert w["figure"] == pytest.approx(1.0) and "16" in w["message"]
    assert r.plan["samples_used"]["max"] == 16


def test_no_warnings_on_a_benign_capture():
    r = capture(
        {"scene": {"kind": "uniform"}, "sensor": {"kind": "ccd", "rows": 8, "columns": 8}, "output_quantity": "dn"}
    )
    assert r.plan["warnings"] == []
