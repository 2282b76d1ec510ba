"""Sample-and-hold display: exact area coverage, EOTF, conservation of light."""

import numpy as np
import pytest

from display_models.colour_model import decode, rgb_to_xyz_matrix
from display_models.sample_and_hold import SampleAndHold
from service import app as engine


def _srgb_decode(v):
    v = np.asarray(v, dtype=float)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def test_srgb_eotf_reference_values_and_breakpoint():
    assert decode(np.array(0.5), "srgb") == pytest.approx(0.21404, abs=1e-5)  # IEC 61966-2-1
    v = np.array([0.0, 0.04045 - 1e-12, 0.04045, 0.04045 + 1e-12, 1.0])
    out = decode(v, "srgb")
    # colour-science puts the breakpoint at 12.92 × 0.0031308 = 0.040449936, so at V = 0.04045 it takes the
    # power branch: the spec's rounded constants leave a 2.3e-9 jump there; elsewhere the two agree exactly
    np.testing.assert_allclose(out, _srgb_decode(v), rtol=1e-6, atol=1e-15)
    np.testing.assert_allclose(out[[0, 4]], _srgb_decode(v[[0, 4]]), rtol=1e-14)
    assert abs(out[2] - out[1]) < 1e-8 and abs(out[3] - out[2]) < 1e-8  # continuous at the breakpoint
    np.testing.assert_array_equal(decode(v, "linear"), v)


def test_white_is_d65_at_peak_luminance():
    m = rgb_to_xyz_matrix("sRGB")
    X, Y, Z = m @ np.ones(3)
    assert Y == pytest.approx(1.0)
    assert X / (X + Y + Z) == pytest.approx(0.3127, abs=2e-4)
    assert Y / (X + Y + Z) == pytest.approx(0.3290, abs=2e-4)


def _request(values, ff, s, spp=16, sampler="jittered", **kw):
    return {
        "image": {"values": values, "dtype": "uint8", "encoding": "srgb"},
        "display": {"kind": "sample_and_hold", "pitch_m": 2e-4, "fill_factor": ff, "peak_luminance_cd_m2": 120.0},
        "oversampling": s,
        "sampling": {"sampler": sampler, "samples_per_pixel": spp, "seed": 2, **kw},
    }


def _exact_luminance(values, ff, s, pitch=2e-4, peak=120.0):
    """Independent exact coverage: output cell ∩ active square, summed over pixels (1-D overlaps)."""
    v = np.asarray(values, dtype=float) / 255.0
    lum = _srgb_decode(v) * peak
    h, w = lum.shape
    side = pitch * np.sqrt(ff)
    cell = pitch / s
    edges_x = -w * pitch / 2 + np.arange(w * s + 1) * cell
    edges_y = h * pitch / 2 - np.arange(h * s + 1) * cell
    px_c = (np.arange(w) - (w - 1) / 2) * pitch
    py_c = ((h - 1) / 2 - np.arange(h)) * pitch

    def overlap(a0, a1, c):  # (cells,), (pixels,) → (cells, pixels)
        return np.clip(
            np.minimum(a1[:, None], c[None, :] + side / 2) - np.maximum(a0[:, None], c[None, :] - side / 2), 0, None
        )

    ox = overlap(edges_x[:-1], edges_x[1:], px_c)  # (W·s, w)
    oy = overlap(edges_y[1:], edges_y[:-1], py_c)  # (H·s, h)
    return oy @ lum @ ox.T / cell**2


@pytest.mark.parametrize("ff", [1.0, 0.5, 0.3])
@pytest.mark.parametrize("s", [1, 3, 8])
def test_exact_path_equals_independent_area_coverage(ff, s):
    values = [[0, 128, 255], [64, 200, 10]]
    r = engine.display({**_request(values, ff, s), "sampling": {"method": "exact"}})
    np.testing.assert_allclose(r.mean, _exact_luminance(values, ff, s), rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("ff", [1.0, 0.45])
def test_monte_carlo_display_within_error_of_exact(ff):
    values = [[0, 128, 255, 30], [64, 200, 10, 255], [255, 0, 90, 180]]
    r = engine.display(_request(values, ff, 4, spp=64, method="monte_carlo"))  # auto would use the closed form
    exact = _exact_luminance(values, ff, 4)
    err = r.mean - exact
    if ff == 1.0:
        # every output cell lies inside one pixel: exact for every sample
        np.testing.assert_allclose(r.mean, exact, rtol=1e-12, atol=1e-9)
    else:
        # cells wholly inside or outside an active square are exact; cells cut by an edge carry the error
        full = _exact_luminance(np.full((3, 4), 255), ff, 4) / 120.0
        cut = (full > 1e-9) & (full < 1 - 1e-9)
        assert cut.any()
        np.testing.assert_allclose(r.mean[~cut], exact[~cut], rtol=1e-12, atol=1e-9)
        assert np.mean(np.abs(err[cut]) <= 5 * r.std_error[cut]) > 0.9
    # light is conserved: mean output = fill factor × mean pixel luminance
    assert r.mean.mean() == pytest.approx(exact.mean(), rel=0.02)
    assert exact.mean() == pytest.approx(ff * (_srgb_decode(np.array(values) / 255) * 120).mean(), rel=1e-12)


def test_rgb_image_and_black_pixels():
    values = [[[255, 0, 0], [0, 0, 0]], [[0, 255, 0], [255, 255, 255]]]
    r = engine.display({**_request(values, 1.0, 2), "image": {"values": values, "dtype": "uint8"}})
    xyz = r.xyz
    m = rgb_to_xyz_matrix("sRGB") * 120.0
    np.testing.assert_allclose(xyz[0, 0], m[:, 0], rtol=1e-12)  # red primary
    np.testing.assert_array_equal(xyz[0, 2:], 0.0)  # black pixel emits nothing
    np.testing.assert_allclose(r.mean[2:, 2:], 120.0, rtol=1e-12)  # white
    assert r.units.startswith("cd/m²")


def test_display_scene_is_zero_outside_the_panel():
    from display_models.colour_model import display_basis

    sah = SampleAndHold(2, 2, 1e-3, display_basis("srgb", 100.0))
    scene = sah.scene(np.ones((2, 2, 3)))
    far = scene.radiance(np.array([5e-3, -5e-3, 0.0]), np.array([0.0, 0.0, 1.0001e-3]))
    np.testing.assert_array_equal(far, 0.0)
    inside = scene.radiance(np.array([0.5e-3, -0.2e-3]), np.array([0.3e-3, -0.9e-3]))
    np.testing.assert_array_equal(inside, 1.0)  # basis coefficients: full drive of each primary


def test_auto_method_uses_the_closed_form_and_monte_carlo_agrees():
    """Since issue 7 the display runs on the imaging planner: method auto takes the exact box integral
    (std_error 0) where the display has one, as captures do; monte_carlo still samples the area."""
    values = [[0, 128, 255], [64, 200, 10]]
    auto = engine.display(_request(values, 0.5, 4))
    mc = engine.display(_request(values, 0.5, 4, spp=64, method="monte_carlo"))
    assert auto.plan["method"] == "exact" and mc.plan["method"] == "monte_carlo"
    np.testing.assert_array_equal(auto.std_error, 0.0)
    np.testing.assert_allclose(auto.mean, _exact_luminance(values, 0.5, 4), rtol=1e-10, atol=1e-10)
    assert mc.std_error.max() > 0
