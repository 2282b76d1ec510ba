"""Display models (display_models/): EOTFs, primaries, energy, spots, masks, holds, phosphors, subpixels.

Expected values are independent of the code under test: closed forms written out here, colour-science's
own functions, physics.md's reference numbers, conservation laws and numerical quadrature.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from scipy import integrate

from display_models import colour_model as cm
from display_models.crt import CRT
from display_models.emission import DisplayEmission
from display_models.ideal import FilterDisplay
from display_models.masks import ApertureGrille, ShadowMask
from display_models.sample_and_hold import SampleAndHold, zero_order_hold, zoh_frequency_response, zoh_magnitude
from display_models.subpixel import SubpixelPanel
from display_models.timing import HoldTiming, PhosphorResponse
from service import app as engine

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    import colour

P = 2.5e-4  # pixel pitch used throughout, metres


def _basis(name="srgb", peak=100.0):
    return cm.display_basis(name, peak)


def _big_box_mean(scene, half):
    """Exact ∫ c_k dA over [−half, half]² (m²) from one closed-form box mean."""
    m = scene.box_mean(np.array([-half]), np.array([half]), np.array([-half]), np.array([half]))
    return m[0] * (2 * half) ** 2


# ---------------------------------------------------------------- EOTFs
def test_srgb_eotf_matches_closed_form_and_reference():
    v = np.linspace(0, 1, 1001)
    ref = np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)  # IEC 61966-2-1
    np.testing.assert_allclose(cm.eotf(v, "srgb", peak_cd_m2=100), ref, rtol=1e-6, atol=1e-12)
    np.testing.assert_array_equal(cm.eotf(v, "srgb", peak_cd_m2=100), colour.models.eotf_sRGB(v))
    assert cm.eotf(0.5, "srgb", peak_cd_m2=100) == pytest.approx(0.21404, abs=5e-6)  # physics.md


def test_bt1886_matches_closed_form_colour_science_and_reference():
    lw, lb = 100.0, 0.1
    v = np.linspace(0, 1, 101)
    g = 2.4
    a = (lw ** (1 / g) - lb ** (1 / g)) ** g
    b = lb ** (1 / g) / (lw ** (1 / g) - lb ** (1 / g))
    ref = a * np.maximum(v + b, 0) ** g  # ITU-R BT.1886 Annex 1
    out = cm.eotf(v, "bt1886", peak_cd_m2=lw, black_cd_m2=lb) * lw
    np.testing.assert_allclose(out, ref, rtol=1e-12)
    np.testing.assert_allclose(out, colour.models.eotf_BT1886(v, L_B=lb, L_W=lw), rtol=1e-12)
    assert out[50] == pytest.approx(21.60, abs=0.005)  # physics.md: V 0.5 → 21.60
    assert out[0] == pytest.approx(lb, rel=1e-12) and out[-1] == pytest.approx(lw, rel=1e-12)


def test_pq_matches_closed_form_colour_science_and_reference():
    m1, m2, c1, c2, c3 = 2610 / 16384, 78.84375, 3424 / 4096, 18.8515625, 18.6875  # SMPTE ST 2084
    e = np.linspace(0, 1, 201)
    p = e ** (1 / m2)
    ref = 10000.0 * (np.maximum(p - c1, 0) / (c2 - c3 * p)) ** (1 / m1)
    out = cm.eotf(e, "pq", peak_cd_m2=10000.0) * 10000.0
    np.testing.assert_allclose(out, ref, rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(out, colour.models.eotf_ST2084(e), rtol=1e-12, atol=1e-12)
    assert cm.eotf(0.508078, "pq", peak_cd_m2=10000.0) * 10000.0 == pytest.approx(100.0, abs=0.01)  # physics.md
    # a 1000 cd/m² display clips everything above its peak (no tone mapping)
    assert cm.eotf(1.0, "pq", peak_cd_m2=1000.0) == 1.0
    assert cm.eotf(0.508078, "pq", peak_cd_m2=1000.0) == pytest.approx(0.1, abs=1e-5)


def test_gamma_linear_and_black_offset():
    v = np.array([0.0, 0.25, 0.5, 1.0])
    np.testing.assert_allclose(cm.eotf(v, "gamma", peak_cd_m2=200, gamma=2.6), v**2.6, rtol=1e-14)
    np.testing.assert_array_equal(cm.eotf(v, "linear", peak_cd_m2=200), v)
    # black level: L = Lb + (Lw − Lb)·EOTF(V)
    out = cm.eotf(v, "srgb", peak_cd_m2=200, black_cd_m2=0.5) * 200
    np.testing.assert_allclose(out, 0.5 + 199.5 * colour.models.eotf_sRGB(v), rtol=1e-13)
    with pytest.raises(ValueError, match="unknown EOTF"):
        cm.eotf(v, "hlg", peak_cd_m2=100)


def test_spec_literals_match_the_code():
    from display_models import spec, subpixel

    assert spec.EOTF_NAMES == cm.EOTF_NAMES
    assert spec.PRIMARY_PRESETS == cm.PRIMARY_PRESETS
    assert spec.LAYOUTS == subpixel.LAYOUTS
    assert set(cm.PRIMARY_PRESETS[1:]) <= set(colour.MSDS_DISPLAY_PRIMARIES)


# ---------------------------------------------------------------- primaries, XYZ, ambient
def test_synthetic_srgb_primaries_have_exact_bt709_colorimetry():
    b = _basis("srgb", 120.0)
    m = np.asarray(colour.RGB_COLOURSPACES["sRGB"].matrix_RGB_to_XYZ)
    m = m / m[1].sum() * 120.0
    np.testing.assert_allclose(b.xyz_matrix(), m, rtol=1e-10, atol=1e-10)
    for s in b.spectra:
        assert np.all(s.values >= 0)
    for k, (x, y) in enumerate([(0.64, 0.33), (0.30, 0.60), (0.15, 0.06)]):  # physics.md, BT.709
        X, Y, Z = b.xyz_matrix()[:, k]
        assert (X / (X + Y + Z), Y / (X + Y + Z)) == pytest.approx((x, y), abs=1e-4)


@pytest.mark.parametrize("name", ["Typical CRT Brainard 1997", "Apple Studio Display"])
def test_measured_primaries_agree_with_colour_science_sd_to_xyz(name):
    b = _basis(name, 80.0)
    assert b.xyz_matrix()[1].sum() == pytest.approx(80.0, rel=1e-12)  # white at the peak
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    msds = colour.MSDS_DISPLAY_PRIMARIES[name]
    ref = []
    for k in range(3):
        sd = colour.SpectralDistribution(dict(zip(msds.wavelengths, msds.values[:, k])))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            ref.append(colour.sd_to_XYZ(sd, cmfs, k=683, method="Integration"))
    ref = np.array(ref).T
    ref *= 80.0 / ref[1].sum()
    # colour-science integrates on 1 nm after interpolation; ours is exact for the piecewise-linear table
    np.testing.assert_allclose(b.xyz_matrix(), ref, rtol=5e-3)
    xy_ours = b.xyz_matrix()[:2] / b.xyz_matrix().sum(axis=0)
    xy_ref = ref[:2] / ref.sum(axis=0)
    np.testing.assert_allclose(xy_ours, xy_ref, atol=1e-3)


def test_ambient_reflection_luminance_and_chromaticity():
    amb = cm.ambient_reflection("D65", 200.0, 0.02)
    xyz = cm.xyz_of(amb)
    assert xyz[1] == pytest.approx(0.02 * 200.0 / math.pi, rel=1e-12)  # Lambertian: L = ρE/π
    assert xyz[0] / xyz.sum() == pytest.approx(0.3127, abs=2e-4)
    assert xyz[1] / xyz.sum() == pytest.approx(0.3290, abs=2e-4)
    from service.engine.spectra import Spectrum

    half = cm.ambient_reflection("D65", 200.0, Spectrum(np.array([300.0, 900.0]), np.array([0.01, 0.01])))
    assert cm.xyz_of(half)[1] == pytest.approx(0.5 * xyz[1], rel=1e-9)
    b = cm.display_basis("srgb", 100.0, amb)
    assert b.K == 4 and b.names[-1] == "ambient"


# ---------------------------------------------------------------- energy: ∫ L dA = Σ L_i A_i
def _models(rows, cols):
    b = _basis()
    yield "sah ff1", SampleAndHold(rows, cols, P, b)
    yield "sah ff.3", SampleAndHold(rows, cols, P, b, fill_factor=0.3)
    yield "crt tiny σ", CRT(rows, cols, P, b, spot_sigma_x=0.02, spot_sigma_y=0.03, mask_kind="none")
    yield "crt σ", CRT(rows, cols, P, b, spot_sigma_x=0.5, spot_sigma_y=0.7, mask_kind="none")
    yield "crt huge σ", CRT(rows, cols, P, b, spot_sigma_x=6.0, spot_sigma_y=9.0, mask_kind="none")
    for lay in ("rgb_stripe", "bgr_stripe", "delta", "pentile_rgbg"):
        yield lay, SubpixelPanel(rows, cols, P, b, layout=lay, aperture=(0.7, 0.85))
    for f, kw in [
        ("box", {}),
        ("tent", {}),
        ("mitchell_netravali", {}),
        ("catmull_rom", {}),
        ("lanczos", {}),
        ("kaiser_sinc", {"half_width": 15, "beta": 6}),
        ("gaussian", {"sigma": 0.4}),
    ]:
        yield "filter " + f, FilterDisplay(rows, cols, P, b, filter_name=f, filter_params=kw)


@pytest.mark.parametrize("name,model", list(_models(5, 7)), ids=lambda v: v if isinstance(v, str) else "")
def test_total_emitted_light_is_sum_of_pixel_luminance_times_area(name, model):
    rng = np.random.default_rng(3)
    drives = rng.uniform(0, 1, (5, 7, 3))
    scene = DisplayEmission(model, drives).frame_average()  # light per frame, time-averaged
    half = 40 * P + 12 * max(e.kx.radius_m for e in scene._emitters)
    total = _big_box_mean(scene, half)  # ∫ c_k dA, m²
    expected = drives.sum(axis=(0, 1)) * model.pixel_emission_area_m2
    np.testing.assert_allclose(total, expected, rtol=1e-9)
    # in luminance: ∫ L dA = Σ L_i · A_i with L_i the pixel luminance from the primaries
    lum = model.basis.xyz_matrix()[1]
    assert total @ lum == pytest.approx((drives @ lum).sum() * model.pixel_emission_area_m2, rel=1e-9)


def test_energy_through_the_display_output_with_a_margin():
    values = [[[255, 0, 40], [10, 200, 90]], [[0, 0, 0], [255, 255, 255]]]
    for d in (
        {
            "kind": "crt",
            "mask": "none",
            "spot_sigma_x": 0.8,
            "spot_sigma_y": 0.6,
            "eotf": "srgb",
            "primaries": "srgb",
            "pitch_m": P,
        },
        {"kind": "filter", "filter": "lanczos", "pitch_m": P},
        {"kind": "subpixel", "layout": "delta", "pitch_m": P},
    ):
        r = engine.display(
            {"image": {"values": values, "dtype": "uint8"}, "display": d, "oversampling": 4, "margin_pixels": 8}
        )
        cell = P / 4
        code = np.asarray(values, float) / 255
        lin = np.where(code <= 0.04045, code / 12.92, ((code + 0.055) / 1.055) ** 2.4)
        m = np.asarray(colour.RGB_COLOURSPACES["sRGB"].matrix_RGB_to_XYZ)
        pixel_lum = 100 * lin @ (m[1] / m[1].sum())
        assert r.mean.sum() * cell**2 == pytest.approx(pixel_lum.sum() * P**2, rel=1e-8), d["kind"]


# ---------------------------------------------------------------- uniform fields
def test_uniform_input_gives_uniform_field():
    b = _basis()
    ones = np.ones((12, 12, 3))
    x = np.linspace(-2 * P, 2 * P, 41)
    X, Y = np.meshgrid(x, x)
    # box pixels (fill 1), partition-of-unity filters: exactly uniform inside the panel
    for model in (
        SampleAndHold(12, 12, P, b),
        FilterDisplay(12, 12, P, b, filter_name="tent"),
        FilterDisplay(12, 12, P, b, filter_name="bspline"),
        FilterDisplay(12, 12, P, b, filter_name="mitchell_netravali"),
    ):
        c = DisplayEmission(model, ones).radiance(X, Y)
        np.testing.assert_allclose(c, 1.0, rtol=1e-9)
    # Gaussian spots: uniform up to the raster ripple 2·exp(−2π²σ²) per axis (Poisson summation)
    big = np.ones((40, 40, 3))
    for s in (0.5, 0.7, 0.9):
        crt = CRT(40, 40, P, b, spot_sigma_x=s, spot_sigma_y=s, mask_kind="none")
        c = DisplayEmission(crt, big).frame_average().radiance(X, Y)
        ripple = 2 * math.exp(-2 * math.pi**2 * s**2)
        assert np.max(np.abs(c - 1)) <= 2.05 * ripple + 3e-8  # + the 6σ truncation
        assert np.max(np.abs(c - 1)) >= 0.9 * ripple  # and the ripple is really there
    # subpixels: every pixel cell holds exactly its pixel's light
    for lay in ("rgb_stripe", "bgr_stripe", "delta", "pentile_rgbg"):
        sc = DisplayEmission(SubpixelPanel(12, 12, P, b, layout=lay), ones)
        e = (np.arange(-4, 4) + 0.5) * P
        x0, y0 = np.meshgrid(e - P / 2, e - P / 2)
        if lay == "delta":  # cells shifted by ±p/4: a whole row keeps its light
            mean = sc.box_mean(np.full(8, -4 * P), np.full(8, 4 * P), e - P / 2, e + P / 2)
        elif lay == "pentile_rgbg":  # a red/blue cell renders two pixels: any two-pixel cell holds them
            mean = sc.box_mean(x0, x0 + 2 * P, y0, y0 + P)
        else:
            mean = sc.box_mean(x0, x0 + P, y0, y0 + P)
        np.testing.assert_allclose(mean, 1.0, rtol=1e-12)


def test_shadow_mask_geometry_and_mean():
    m = ShadowMask(2.5e-4, 0.6)
    a = m.spacing_m
    # lattice: dot (i, j) at (i·a + j·a/2, j·a√3/2); the six neighbours of a dot have the other colours
    centre = m.colour_at(np.array(0.0), np.array(0.0))
    nb = [
        (a, 0),
        (-a, 0),
        (a / 2, a * math.sqrt(3) / 2),
        (-a / 2, a * math.sqrt(3) / 2),
        (a / 2, -a * math.sqrt(3) / 2),
        (-a / 2, -a * math.sqrt(3) / 2),
    ]
    cols = [int(m.colour_at(np.array(x), np.array(y))) for x, y in nb]
    assert int(centre) == 0 and sorted(cols) == [1, 1, 1, 2, 2, 2]
    # nearest same-colour dots are one dot pitch apart
    assert int(m.colour_at(np.array(1.5 * a), np.array(a * math.sqrt(3) / 2))) == 0
    assert math.hypot(1.5 * a, a * math.sqrt(3) / 2) == pytest.approx(2.5e-4, rel=1e-12)
    # colour fractions over whole periods (3a × a√3): open_fraction/3 each, so M_k has mean 1
    n = 600
    xs = (np.arange(n) + 0.5) / n * 3 * a
    ys = (np.arange(n) + 0.5) / n * a * math.sqrt(3)
    X, Y = np.meshgrid(xs, ys)
    w = m.weights(X, Y)
    np.testing.assert_allclose(w.mean(axis=(0, 1)), 1.0, atol=3e-3)
    with pytest.raises(ValueError):
        ShadowMask(2.5e-4, 0.95)


def test_aperture_grille_coverage():
    g = ApertureGrille(2.5e-4, 0.8)
    x = np.linspace(-1e-3, 1e-3, 200001)
    c = g.colour_at(x, np.zeros_like(x))
    for k in range(3):
        frac = np.mean(c == k)
        assert frac == pytest.approx(0.8 / 3, abs=2e-3)
        # exact coverage helper against counting
        assert g.stripe_coverage(-1e-3, 1e-3, k) == pytest.approx(frac * 2e-3, rel=2e-3)


def test_crt_with_mask_uniform_field_mean_matches():
    """A uniform white field behind each mask: Monte Carlo mean over many mask periods = peak."""
    for mask in ("shadow_mask", "aperture_grille"):
        r = engine.display(
            {
                "image": {"values": [[255] * 24] * 24, "dtype": "uint8"},
                "display": {"kind": "crt", "mask": mask, "spot_sigma_x": 1.0, "spot_sigma_y": 1.0},
                "oversampling": 2,
                "sampling": {"samples_per_pixel": 64, "seed": 4},
            }
        )
        inner = r.mean[8:-8, 8:-8]  # away from the panel edges (spot σ = 1 px)
        se = np.sqrt(np.sum(r.std_error[8:-8, 8:-8] ** 2)) / inner.size
        assert abs(inner.mean() - 100.0) < 4 * se + 0.01, (mask, inner.mean(), se)
        assert inner.std() > 5.0  # the phosphor structure is resolved


# ---------------------------------------------------------------- the Gaussian spot's Fourier transform
def test_gaussian_spot_fourier_transform_matches_analytic():
    sx, sy, s = 0.7, 1.3, 8
    r = engine.display(
        {
            "image": {"values": [[255]], "dtype": "uint8"},
            "display": {"kind": "crt", "mask": "none", "spot_sigma_x": sx, "spot_sigma_y": sy, "pitch_m": P},
            "oversampling": s,
            "margin_pixels": 11,
        }
    )
    lum = r.mean
    cell = P / s
    for axis, sig in ((0, sx), (1, sy)):
        profile = lum.sum(axis=axis)  # marginal along x (axis 0 summed) or y
        F = np.abs(np.fft.rfft(profile))
        F /= F[0]
        f = np.fft.rfftfreq(profile.size, d=cell)  # cycles/m
        analytic = np.exp(-2 * (math.pi * sig * P * f) ** 2) * np.abs(np.sinc(f * cell))  # spot × cell average
        keep = analytic > 1e-8
        assert keep.sum() > 10
        # the spot is truncated at 6σ (2e-9 of its light redistributed): agreement to ~1e-8 absolute
        np.testing.assert_allclose(F[keep], analytic[keep], rtol=1e-6, atol=1e-8)


# ---------------------------------------------------------------- the zero-order hold
def test_dac_zero_order_hold_response_is_sinc():
    fs, N = 1000.0, 200
    for ratio in (0.05, 0.2, 0.35, 0.45):
        f = ratio * fs
        x = np.cos(2 * math.pi * f * np.arange(N) / fs)
        # measure the held waveform's Fourier coefficient at f by quadrature (8192 points per sample)
        t = (np.arange(N * 8192) + 0.5) / (8192 * fs)
        y = zero_order_hold(x, fs, t)
        c = np.mean(y * np.exp(-2j * math.pi * f * t))  # input cos has coefficient 1/2 at +f
        H = 2 * c
        assert abs(H) == pytest.approx(abs(np.sinc(ratio)), abs=2e-4)
        assert np.angle(H) == pytest.approx(-math.pi * ratio, abs=2e-3)  # half-sample delay
        assert abs(H - zoh_frequency_response(f, fs)) < 3e-4
    assert zoh_magnitude(fs / 2, fs) == pytest.approx(2 / math.pi, rel=1e-15)  # physics.md: 0.637
    assert 20 * math.log10(zoh_magnitude(fs / 2, fs)) == pytest.approx(-3.92, abs=0.005)
    # at Nyquist the sampled +f and the image of −f coincide: a held (−1)^n has coefficient 2·(2/π)·(1/2)
    t = (np.arange(N * 256) + 0.5) / (256 * fs)
    y = zero_order_hold(np.cos(math.pi * np.arange(N)), fs, t)
    c = np.mean(y * np.exp(-2j * math.pi * (fs / 2) * t))
    assert abs(c) == pytest.approx(2 / math.pi, abs=1e-4)


def test_panel_box_pixel_response_is_sinc():
    """A sampled cosine on a 100 %-fill sample-and-hold panel: the emitted light's response is |sinc(f)|."""
    n, s = 64, 16
    b = _basis()
    for cycles in (4, 10, 20, 31, 32):
        f = cycles / n  # cycles per pixel
        row = 0.5 + 0.4 * np.cos(2 * math.pi * f * np.arange(n))
        both = 2.0 if cycles == n // 2 else 1.0  # at Nyquist the ±f images coincide (see the DAC)
        # the continuous emission, evaluated at 2048 points per pixel: |sinc(f)|, 2/π at Nyquist
        scene = SampleAndHold(1, n, P, b).scene(np.repeat(row[None, :, None], 3, axis=2))
        x = ((np.arange(n * 2048) + 0.5) / 2048 - n / 2) * P
        c = scene.radiance(x, np.zeros_like(x))[:, 1]
        amp = 2 * abs(np.mean(c * np.exp(-2j * math.pi * f * (x / P + (n - 1) / 2)))) / 0.4
        assert amp == pytest.approx(both * abs(np.sinc(f)), rel=1e-6)
        # the engine's output grid (cells 1/s px) sees the Dirichlet kernel sin(πf)/(s·sin(πf/s)) → sinc(f)
        r = engine.display(
            {
                "image": {"values": [row.tolist()], "dtype": "float", "encoding": "linear"},
                "display": {"kind": "sample_and_hold"},
                "oversampling": s,
            }
        )
        prof = r.mean.mean(axis=0) / 100.0
        amp_grid = 2 * abs(np.fft.rfft(prof)[cycles] / prof.size) / 0.4
        assert amp_grid == pytest.approx(both * math.sin(math.pi * f) / (s * math.sin(math.pi * f / s)), rel=1e-9)
    assert abs(np.sinc(0.5)) == pytest.approx(0.637, abs=5e-4)  # physics.md


# ---------------------------------------------------------------- hold-type motion blur
def _edge_request(display, motion=(240.0, 0.0), tracking=(240.0, 0.0), spp=64):
    edge = [[0.0] * 16 + [1.0] * 16 for _ in range(2)]
    return {
        "image": {"values": edge, "dtype": "float", "encoding": "linear"},
        "display": display,
        "oversampling": 4,
        "motion_px_per_s": list(motion),
        "tracking_px_per_s": list(tracking),
        "sampling": {"samples_per_pixel": spp, "seed": 11},
    }


def _rise_10_90(profile, cell_px):
    """10–90 % rise distance (px) of a rising edge; levels from the first and last 8 values (robust to noise)."""
    lo, hi = np.mean(profile[:8]), np.mean(profile[-8:])
    p = np.maximum.accumulate((profile - lo) / (hi - lo))
    x = np.arange(p.size) * cell_px
    return np.interp(0.9, p, x) - np.interp(0.1, p, x)


@pytest.mark.parametrize("duty", [1.0, 0.25])
def test_tracked_moving_edge_on_60hz_hold_blurs_by_speed_times_persistence(duty):
    v, T = 240.0, 1 / 60
    r = engine.display(_edge_request({"kind": "sample_and_hold", "strobe_duty": duty}))
    prof = r.mean.mean(axis=0) / 100.0
    se = np.sqrt((r.std_error**2).mean(axis=0)) / math.sqrt(r.mean.shape[0]) / 100.0
    blur = v * duty * T  # pixels: 4 (full hold) or 1 (25 % strobe)
    # independent expectation: the tracked eye sees the edge at 16 − v·t px for t ∈ [0, dT): a ramp
    cells = (np.arange(prof.size) + 0.5) / 4  # cell centres, px from the left
    fine = (np.arange(400) + 0.5) / 400
    x = cells[:, None] + (fine[None, :] - 0.5) / 4
    # bright where 16 ≤ x + v·t < 32 (the content's edge and the panel's right edge), t uniform on [0, dT)
    expected = (np.clip((x - (16 - blur)) / blur, 0, 1) - np.clip((x - (32 - blur)) / blur, 0, 1)).mean(axis=1)
    assert np.all(np.abs(prof - expected) <= 5 * se + 1e-9)
    assert np.max(se) > 0
    assert _rise_10_90(prof[40:80], 0.25) == pytest.approx(0.8 * blur, abs=0.15)  # 10–90 % of a ramp: 0.8·blur
    assert r.plan["dimensions"]["time"]["status"] == "sampled"


def test_untracked_moving_edge_holds_each_frame_and_crt_stays_sharp_when_tracked():
    # without tracking the frame average over [0, T) is frame 0: the sharp edge
    r = engine.display(_edge_request({"kind": "sample_and_hold"}, tracking=(0.0, 0.0)))
    prof = r.mean.mean(axis=0) / 100.0
    np.testing.assert_allclose(prof[:64], 0.0, atol=1e-12)
    np.testing.assert_allclose(prof[64:], 1.0, rtol=1e-12)
    # an impulse display (phosphor τ = 0.5 ms ≪ T) tracked at the same speed stays about as sharp as the
    # static spot: the smear is v·τ = 0.12 px instead of the hold display's v·T = 4 px.  One row, so the
    # beam takes the whole frame for the line and the tracked eye sees no row-to-row skew.
    crt = {
        "kind": "crt",
        "mask": "none",
        "phosphor_decay_s": [5e-4, 5e-4, 5e-4],
        "spot_sigma_x": 0.6,
        "spot_sigma_y": 0.6,
        "vertical_blanking": 0.0,
        "horizontal_blanking": 0.0,
    }
    row = {"values": [[0.0] * 32 + [1.0] * 32], "dtype": "float", "encoding": "linear"}
    common = {"image": row, "display": crt, "oversampling": 4, "sampling": {"samples_per_pixel": 512, "seed": 5}}
    moving = engine.display({**common, "motion_px_per_s": [240.0, 0.0], "tracking_px_per_s": [240.0, 0.0]})
    still = engine.display(common)
    w_moving = _rise_10_90(moving.mean[0, 104:152], 0.25)
    w_still = _rise_10_90(still.mean[0, 104:152], 0.25)
    hold = engine.display(_edge_request({"kind": "sample_and_hold"}))
    w_hold = _rise_10_90(hold.mean.mean(axis=0)[40:80], 0.25)
    assert w_still == pytest.approx(2.5631 * 0.6, abs=0.2)  # Gaussian edge: 10–90 % = 2.563σ
    assert abs(w_moving - w_still) < 0.3
    assert w_hold == pytest.approx(0.8 * 4.0, abs=0.15) and w_hold > w_moving + 1.5


def test_hold_timing_factor():
    h = HoldTiming(0.01, 0.25)
    t = np.array([0.0, 0.0024, 0.0026, 0.0099, 0.0101])
    np.testing.assert_array_equal(h.factor(t), [4.0, 4.0, 0.0, 0.0, 4.0])
    tt = np.linspace(0, 0.01, 100001)[:-1]
    assert h.factor(tt).mean() == pytest.approx(1.0, abs=1e-4)


# ---------------------------------------------------------------- CRT phosphor decay
def _h_reference(s, tau, tp):
    """Response to one dwell by quadrature: (1/tp)∫_0^tp (1/τ) e^{−(s−u)/τ} [s > u] du."""
    if s <= 0:
        return 0.0
    hi = min(s, tp)
    v, _ = integrate.quad(lambda u: math.exp(-(s - u) / tau) / tau, 0.0, hi, epsabs=0, epsrel=1e-12)
    return v / tp


@pytest.mark.parametrize("tau", [1e-7, 2e-4, 5e-3, 1.0])
def test_phosphor_instantaneous_and_time_integrated_are_consistent(tau):
    T = 1 / 60
    b = _basis()
    # 16 × 16 black image with the top-left pixel lit (excited at t = 0 each frame; dwell T_pix)
    drives = np.zeros((16, 16, 3))
    drives[0, 0] = 1.0
    model = CRT(16, 16, P, b, mask_kind="none", phosphor_decay_s=(tau, tau, tau), spot_sigma_x=0.4, spot_sigma_y=0.4)
    tp = model.scan.pixel_time_s
    scene = DisplayEmission(model, drives)
    x0 = (-(16 - 1) / 2 * P, (16 - 1) / 2 * P)
    avg = scene.frame_average().radiance(np.array(x0[0]), np.array(x0[1]))[1]
    times = np.array([0.3 * tp, 0.9 * tp, tp + 0.2 * tau, tp + 1.2 * tau, 0.5 * T, 0.99 * T])
    times = times[times < T]
    inst = np.array([scene.at_time(t).radiance(np.array(x0[0]), np.array(x0[1]))[1] for t in times])
    q = inst / avg  # light relative to the frame average
    nmax = int(min(40 * tau / T, 20000)) + 2
    ref = [T * sum(_h_reference(t + n * T, tau, tp) for n in range(nmax)) for t in times]
    np.testing.assert_allclose(q, ref, rtol=1e-7, atol=1e-12)
    # after the dwell the light decays as e^{−Δt/τ}
    after = times > tp
    if after.sum() >= 2 and q[after][-1] > 1e-200:
        i, j = np.nonzero(after)[0][:2]
        assert q[j] / q[i] == pytest.approx(math.exp(-(times[j] - times[i]) / tau), rel=1e-9)
    # the time integral of the instantaneous light over a frame is the frame average (mean 1)
    ph = PhosphorResponse(tau, tp, T)
    pts = sorted({tp, min(T, tp + 30 * tau)} - {T})
    total, _ = integrate.quad(ph.periodic, 0.0, T, points=pts, limit=500, epsabs=0, epsrel=1e-10)
    assert total / T == pytest.approx(1.0, rel=1e-7)
    if tau >= 1.0:  # τ ≫ T: an almost steady glow, within T/τ of its mean
        assert np.all(np.abs(q - 1) < T / tau)
    if tau <= 1e-7:  # τ ≪ T_pix: a box of light during the dwell
        assert q[1] == pytest.approx(T / tp, rel=1e-6) and q[-1] == 0.0


def test_crt_instantaneous_image_shows_the_beam_position():
    b = _basis()
    ones = np.ones((32, 8, 3))
    model = CRT(32, 8, P, b, mask_kind="none", phosphor_decay_s=(1e-4, 1e-4, 1e-4), vertical_blanking=0.0)
    scene = DisplayEmission(model, ones)
    T = model.frame_period_s
    ys = (0.5 * 31 - np.arange(32)) * P
    t = 0.5 * T  # the beam is on row 16
    prof = scene.at_time(t).radiance(np.zeros(32), ys)[:, 1]
    assert int(np.argmax(prof)) in (15, 16)
    assert prof[5] < 1e-6 * prof.max()  # rows scanned 10 lines (5 ms) ago have decayed


# ---------------------------------------------------------------- subpixel layouts
@pytest.mark.parametrize("layout,expect", [("rgb_stripe", -1 / 3), ("bgr_stripe", 1 / 3)])
def test_stripe_layout_positions(layout, expect):
    b = _basis()
    drives = np.zeros((1, 1, 3))
    drives[0, 0, 0] = 1.0  # red only
    sc = DisplayEmission(SubpixelPanel(1, 1, P, b, layout=layout, aperture=(1.0, 1.0)), drives)
    x = (np.arange(3000) + 0.5) / 3000 * P - P / 2
    c = sc.radiance(x, np.zeros_like(x))[:, 0]
    centroid = np.sum(c * x) / np.sum(c) / P
    assert centroid == pytest.approx(expect, abs=1e-3)
    assert np.sum(c) * (P / 3000) * P == pytest.approx(P**2, rel=1e-3)  # the pixel's red light, all in 1/3


def test_delta_rows_are_offset_by_half_a_pixel():
    b = _basis()
    drives = np.zeros((2, 1, 3))
    drives[:, 0, 1] = 1.0  # green in both rows
    sc = DisplayEmission(SubpixelPanel(2, 1, P, b, layout="delta", aperture=(1.0, 1.0)), drives)
    x = (np.arange(4000) + 0.5) / 4000 * 2 * P - P
    top = sc.radiance(x, np.full_like(x, P / 2))[:, 1]
    bottom = sc.radiance(x, np.full_like(x, -P / 2))[:, 1]
    ct = np.sum(top * x) / np.sum(top) / P
    cb = np.sum(bottom * x) / np.sum(bottom) / P
    assert (ct, cb) == pytest.approx((-0.25, 0.25), abs=1e-3)


def test_pentile_rendering_conserves_light_and_shares_red_and_blue():
    d = np.arange(1, 13, dtype=float).reshape(3, 4)
    has = ((np.arange(3)[:, None] + np.arange(4)[None, :]) % 2) == 0
    out = SubpixelPanel.pentile_render(d, has)
    assert out.sum() == pytest.approx(d.sum())
    assert np.all(out[~has] == 0)
    assert out[0, 0] == d[0, 0] + d[0, 1]  # pixel (0, 1) has no red cell: its left neighbour renders it
    assert out[1, 1] == d[1, 1] + d[1, 2] + d[1, 0]  # (1, 0) has none either and no left neighbour: goes right
    b = _basis()
    model = SubpixelPanel(4, 6, P, b, layout="pentile_rgbg")
    assert len(model.emitters()) == 3  # R/B cells on the left, G on the right


# ---------------------------------------------------------------- ideal filter display
def test_kaiser_sinc_display_has_negative_lobes_unless_clipped():
    b = _basis()
    edge = np.zeros((40, 64, 3))
    edge[:, 32:] = 1.0
    model = FilterDisplay(40, 64, P, b, filter_name="kaiser_sinc", filter_params={"half_width": 15, "beta": 6})
    sc = DisplayEmission(model, edge)
    x = np.linspace(-8 * P, 8 * P, 801)
    c = sc.radiance(x, np.zeros_like(x))[:, 1]
    assert c.min() < -0.02 and c.max() > 1.02  # Gibbs ringing at the edge
    assert sc.radiance_range()[0] < 0
    clipped = DisplayEmission(
        FilterDisplay(
            40, 64, P, b, filter_name="kaiser_sinc", filter_params={"half_width": 15, "beta": 6}, clip_negative=True
        ),
        edge,
    )
    assert clipped.radiance(x, np.zeros_like(x)).min() >= 0
    assert clipped.box_mean(np.array([0.0]), np.array([P]), np.array([0.0]), np.array([P])) is None
    with pytest.raises(ValueError, match="half_widht"):
        FilterDisplay(4, 16, P, b, filter_name="kaiser_sinc", filter_params={"half_widht": 3})


@pytest.mark.parametrize(
    "name,params",
    [
        ("mitchell_netravali", {}),
        ("catmull_rom", {}),
        ("lanczos", {"a": 3}),
        ("kaiser_sinc", {"half_width": 6, "beta": 6}),
    ],
)
def test_filter_display_response_is_the_filter_frequency_response(name, params):
    """A sampled cosine on the ideal display: the emitted light's component at f is H(f)·amplitude, with H
    from service.filters' own frequency response (a quadrature of h), measured over whole periods away from
    the panel edges (the post-aliased replicas at n ± f are orthogonal there)."""
    from service.engine.filters import make_filter

    b = _basis()
    n = 128
    filt = make_filter(name, **params)
    for f in (1 / 16, 1 / 4, 3 / 8):
        row = 0.5 + 0.3 * np.cos(2 * math.pi * f * np.arange(n))
        sc = DisplayEmission(
            FilterDisplay(1, n, P, b, filter_name=name, filter_params=params), np.repeat(row[None, :, None], 3, axis=2)
        )
        u = 32 + (np.arange(64 * 256) + 0.5) / 256  # pixel coordinates 32..96 (column index units)
        x = (u - (n - 1) / 2) * P
        c = sc.radiance(x, np.zeros_like(x))[:, 1]
        dc = c.mean() / 0.5
        H = 2 * abs(np.mean(c * np.exp(-2j * math.pi * f * u))) / 0.3 / dc
        assert H == pytest.approx(abs(float(filt.frequency_response(f))), abs=2e-6), (name, f)


# ---------------------------------------------------------------- hard cases
def test_black_image_emits_nothing_and_black_level_is_uniform():
    black = {"values": [[0, 0, 0], [0, 0, 0]], "dtype": "uint8"}
    for d in (
        {"kind": "sample_and_hold"},
        {"kind": "crt"},
        {"kind": "subpixel", "layout": "pentile_rgbg"},
        {"kind": "filter", "filter": "sinc"},
    ):
        r = engine.display({"image": black, "display": d, "oversampling": 2})
        np.testing.assert_array_equal(r.mean, 0.0)
        np.testing.assert_array_equal(r.std_error, 0.0)
    r = engine.display(
        {"image": black, "display": {"kind": "sample_and_hold", "black_level_cd_m2": 0.5}, "oversampling": 2}
    )
    np.testing.assert_allclose(r.mean, 0.5, rtol=1e-12)


def test_sixteen_bit_values():
    r = engine.display(
        {
            "image": {"values": [[0, 1, 32768, 65535]], "dtype": "uint16"},
            "display": {"kind": "sample_and_hold", "peak_luminance_cd_m2": 200},
            "oversampling": 1,
        }
    )
    v = np.array([0, 1, 32768, 65535]) / 65535
    ref = 200 * np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)
    np.testing.assert_allclose(r.mean[0], ref, rtol=1e-12, atol=1e-300)
    assert r.mean[0, 1] == pytest.approx(200 / 65535 / 12.92, rel=1e-12)


def test_spot_sigma_must_be_positive():
    with pytest.raises(ValueError):
        CRT(2, 2, P, _basis(), spot_sigma_x=0.0)
