"""CCD electronics: shot-noise statistics, full well, ADC, and the EMVA 1288 linear model."""

import numpy as np
import pytest

from sensor_models.ccd import CCD, Electronics, poisson
from service import app as engine


def _sensor(**kw):
    base = dict(
        rows=100,
        columns=100,
        pitch_m=5e-6,
        read_noise_e=0.0,
        conversion_gain_dn_per_e=1.0,
        offset_dn=0.0,
        bit_depth=32,
        full_well_e=1e12,
    )
    base.update(kw)
    return CCD(**base)


def test_shot_noise_mean_equals_variance():
    s = _sensor()
    rng = np.random.default_rng(1)
    mu = np.full(200_000, 37.5)
    q = s.collect(mu, 0.01, rng)
    assert q.mean() == pytest.approx(37.5, rel=0.005)
    assert q.var() == pytest.approx(37.5, rel=0.02)
    assert np.all(q == np.round(q))  # whole electrons


def test_dn_variance_follows_emva_1288():
    # σy² = K²(σd² + η μp) + 1/12 DN², μy = K(η μp + μd) + offset
    K, read, mu_e, dark_rate, t, off = 0.5, 3.0, 400.0, 1000.0, 0.05, 20.0
    s = _sensor(
        conversion_gain_dn_per_e=K, read_noise_e=read, dark_current_e_per_s=dark_rate, offset_dn=off, bit_depth=16
    )
    rng = np.random.default_rng(7)
    dn = s.read_out(s.collect(np.full(400_000, mu_e), t, rng), rng)
    mu_d = dark_rate * t
    assert dn.mean() == pytest.approx(K * (mu_e + mu_d) + off, rel=2e-3)
    var_expected = K**2 * (read**2 + mu_d + mu_e) + 1 / 12
    assert dn.var() == pytest.approx(var_expected, rel=0.02)


def test_full_well_clips_and_adc_clips_both_ends():
    s = _sensor(full_well_e=1000.0, conversion_gain_dn_per_e=2.0, bit_depth=10, read_noise_e=5.0)
    rng = np.random.default_rng(2)
    q = s.collect(np.full(1000, 5000.0), 0.01, rng)
    assert np.all(q == 1000.0)
    dn = s.read_out(q, rng)
    assert np.all(dn == 1023.0)  # 2·1000 = 2000 > 2^10 − 1
    dark = s.read_out(np.zeros(10000), rng)
    assert dark.min() == 0.0 and dark.max() > 0  # negative read noise clipped at 0, not wrapped


def test_stages_switch_off_to_noise_free_dn():
    s = _sensor(conversion_gain_dn_per_e=0.3, offset_dn=10.0, read_noise_e=4.0, bit_depth=12)
    off = Electronics(shot_noise=False, dark_current=False, full_well=False, read_noise=False, quantization=False)
    e = np.array([0.0, 1.5, 1000.0, 1e6])
    dn = s.read_out(s.collect(e, 1.0, np.random.default_rng(0), off), np.random.default_rng(0), off)
    np.testing.assert_allclose(dn, 0.3 * e + 10.0, rtol=1e-15)


@pytest.mark.parametrize("lam", [0.0, 1e-12, 0.3, 1e9, 1e16, 1e20])
def test_poisson_from_zero_to_huge_means(lam):
    rng = np.random.default_rng(3)
    x = poisson(rng, np.full(20_000, lam))
    assert np.all(np.isfinite(x)) and np.all(x >= 0)
    if lam == 0:
        assert np.all(x == 0)
    else:
        assert x.mean() == pytest.approx(lam, rel=max(5 * np.sqrt(1 / (lam * 20_000)), 1e-12))
        if lam >= 1:
            assert x.std() == pytest.approx(np.sqrt(lam), rel=0.05)


def test_capture_dn_through_the_engine_is_reproducible_and_noisy():
    req = {
        "scene": {"kind": "uniform", "radiance": 1e-4},
        "sensor": {
            "kind": "ccd",
            "rows": 64,
            "columns": 64,
            "conversion_gain_dn_per_e": 1.0,
            "read_noise_e": 0.0,
            "bit_depth": 16,
            "full_well_e": 1e9,
        },
        "exposure_s": 0.001,
        "output_quantity": "collected_electrons",
        "sampling": {"seed": 12},
    }
    a = engine.capture(req)
    b = engine.capture(req)
    assert a.mean.tobytes() == b.mean.tobytes()
    mu = engine.capture({**req, "output_quantity": "electrons"}).mean[0, 0]
    assert 5 < mu < 1e4
    assert a.mean.mean() == pytest.approx(mu, rel=5 * (mu * a.mean.size) ** -0.5)
    assert a.mean.var() == pytest.approx(mu, rel=0.15)


# ---------------------------------------------------------------- geometry, colour filters, QE (issue 5)
import math  # noqa: E402

from scipy.constants import c as C_M_S  # noqa: E402
from scipy.constants import h as H_J_S  # noqa: E402

from sensor_models.ccd import BAYER, from_spec  # noqa: E402
from sensor_models.spec import QE_PRESETS, CCDSensor  # noqa: E402
from service.engine.spectra import colour_science, flat  # noqa: E402

FLAT_RGB = (
    ("R", flat((600.0, 700.0), 0.2, "R")),
    ("G", flat((500.0, 600.0), 0.5, "G")),
    ("B", flat((400.0, 500.0), 0.3, "B")),
)


def test_qe_preset_names_are_colour_sciences():
    assert set(QE_PRESETS) == set(colour_science().MSDS_CAMERA_SENSITIVITIES.keys())


@pytest.mark.parametrize("name", sorted(BAYER))
def test_bayer_mosaic_top_left_and_class_indices(name):
    s = CCD(rows=5, columns=7, pitch_m=2e-6, cfa=name, qe_curves=FLAT_RGB)
    letters = [[name[0], name[1]], [name[2], name[3]]]  # independent reading of the name: rows top first
    sites = s.photosites()
    assert sites.classes.shape == (2, 2)
    got = [[s.class_names[i] for i in row] for row in sites.classes.tolist()]
    assert got == letters
    cls = sites.spectral_class(0, sites.count).reshape(5, 7)
    for r in range(5):
        for c in range(7):
            assert s.class_names[cls[r, c]] == letters[r % 2][c % 2]
    np.testing.assert_array_equal(s.class_map(), cls)
    assert [q.name for q in s.quantum_efficiency_curves()] == s.class_names


def test_arbitrary_pattern_tiles_and_bad_patterns_are_refused():
    pattern = [["R", "G", "mono"], ["B", "G", "G"]]
    s = CCD(rows=4, columns=8, pitch_m=2e-6, cfa=pattern, qe_curves=FLAT_RGB)
    assert s.class_names == ["R", "G", "mono", "B"]
    assert s.quantum_efficiency_curves()[2].name == "mono"  # constant-QE class stays available
    expect = np.tile(np.array([[0, 1, 2], [3, 1, 1]]), (2, 3))[:4, :8]
    np.testing.assert_array_equal(s.class_map(), expect)
    with pytest.raises(ValueError, match="tile"):
        CCD(rows=4, columns=4, pitch_m=2e-6, cfa=[["R", "G"], ["B"]], qe_curves=FLAT_RGB)
    with pytest.raises(ValueError, match="no quantum-efficiency"):
        CCD(rows=4, columns=4, pitch_m=2e-6, cfa=[["R", "X"]], qe_curves=FLAT_RGB)


def test_microlens_fill_factor_aperture_and_acceptance_cone():
    p = 4e-6
    s = CCD(rows=2, columns=2, pitch_m=p, fill_factor=0.4, microlens_efficiency=0.75, f_number=2.8)
    assert s.effective_fill_factor == pytest.approx(0.4 + 0.75 * 0.6)
    assert s.active_area_m2 == pytest.approx(p * p * 0.85)
    assert s.photosites().aperture.width_m == pytest.approx(p)  # P(x) becomes the whole pixel
    plain = CCD(rows=2, columns=2, pitch_m=p, fill_factor=0.4)
    assert plain.photosites().aperture.width_m == pytest.approx(p * math.sqrt(0.4))
    # acceptance narrower than the f/2.8 cone: G = π sin²θa
    a = CCD(rows=2, columns=2, pitch_m=p, f_number=2.8, microlens_efficiency=1.0, acceptance_half_angle_deg=10.0)
    assert a.projected_solid_angle_sr == pytest.approx(math.pi * math.sin(math.radians(10.0)) ** 2, rel=1e-12)
    assert a.contact_f_number == 2.8
    # acceptance wider than an f/8 cone: no loss, G = π/(1 + 4·64)
    b = CCD(rows=2, columns=2, pitch_m=p, f_number=8.0, microlens_efficiency=1.0, acceptance_half_angle_deg=10.0)
    assert b.projected_solid_angle_sr == pytest.approx(math.pi / 257.0, rel=1e-12)
    h = CCD(rows=2, columns=2, pitch_m=p, f_number=None, microlens_efficiency=1.0, acceptance_half_angle_deg=30.0)
    assert h.projected_solid_angle_sr == pytest.approx(math.pi / 4.0, rel=1e-12)
    # EMVA QE (photons on pitch²) for an f/8 source and a 3° acceptance: η·F_eff·sin²3°/sin²θ(f/8)
    e = CCD(
        rows=2,
        columns=2,
        pitch_m=p,
        fill_factor=0.5,
        quantum_efficiency=0.6,
        microlens_efficiency=0.6,
        acceptance_half_angle_deg=3.0,
    )
    frac = math.sin(math.radians(3.0)) ** 2 * 257.0
    assert e.emva_quantum_efficiency(550.0, 8.0)[0] == pytest.approx(0.6 * 0.8 * frac, rel=1e-12)


def test_acceptance_f_number_equals_half_angle_in_the_spec():
    base = {"kind": "ccd", "f_number": None, "microlens": {"efficiency": 1.0}}
    a = from_spec(CCDSensor.model_validate({**base, "microlens": {"efficiency": 1.0, "acceptance_f_number": 2.0}}))
    assert a.projected_solid_angle_sr == pytest.approx(math.pi / 17.0, rel=1e-12)
    assert a.f_number == pytest.approx(2.0, rel=1e-12)


def test_dark_current_doubles_every_stated_kelvins():
    s = _sensor(dark_current_e_per_s=0.08, dark_reference_temperature_c=0.0, temperature_c=-10.0, dark_doubling_k=5.0)
    assert s.dark_current_at_temperature_e_per_s == pytest.approx(0.02, rel=1e-12)
    assert s.dark_electrons(100.0) == pytest.approx(2.0, rel=1e-12)
    hot = _sensor(dark_current_e_per_s=3.0, dark_reference_temperature_c=20.0, temperature_c=44.0, dark_doubling_k=8.0)
    assert hot.dark_current_at_temperature_e_per_s == pytest.approx(24.0, rel=1e-12)
    # and the chain uses it: mean collected dark charge over 200 000 pixels
    q = hot.collect(np.zeros(200_000), 2.0, np.random.default_rng(5), Electronics(full_well=False))
    assert q.mean() == pytest.approx(48.0, abs=5 * math.sqrt(48.0 / 200_000))


def test_qe_preset_curves_are_scaled_to_the_stated_peak():
    spec = CCDSensor.model_validate(
        {"kind": "ccd", "cfa": "GRBG", "qe_preset": "Nikon 5100 (NPL)", "qe_peak": {"R": 0.4, "G": 0.55, "B": 0.35}}
    )
    s = from_spec(spec)
    assert s.class_names == ["G", "R", "B"]
    peaks = {n: q.values.max() for n, q in zip(s.class_names, s.quantum_efficiency_curves())}
    assert peaks == pytest.approx({"R": 0.4, "G": 0.55, "B": 0.35}, rel=1e-12)
    raw = colour_science().MSDS_CAMERA_SENSITIVITIES["Nikon 5100 (NPL)"]
    g = s.quantum_efficiency_curves()[0]
    np.testing.assert_allclose(g.values, np.nan_to_num(raw.values[:, 1]) / np.nanmax(raw.values[:, 1]) * 0.55)


def test_engine_electrons_per_colour_class_follow_the_closed_form():
    # uniform grey radiance L: electrons_c = L·A·G·t·η_c·(λ₂² − λ₁²)/(2hc)·1e-9 on the class's band
    L, t, p, N = 2e-3, 0.02, 3e-6, 2.0
    curves = {"R": ((600.0, 700.0), 0.2), "G": ((500.0, 600.0), 0.5), "B": ((400.0, 500.0), 0.3)}
    qe = {
        k: {"wavelengths_nm": [b[0], b[0] + 1e-6, b[1] - 1e-6, b[1]], "values": [0.0, v, v, 0.0]}
        for k, (b, v) in curves.items()
    }
    r = engine.capture(
        {
            "scene": {"kind": "uniform", "radiance": L},
            "sensor": {
                "kind": "ccd",
                "rows": 4,
                "columns": 6,
                "pitch_m": p,
                "f_number": N,
                "cfa": "BGGR",
                "qe_curves": qe,
            },
            "exposure_s": t,
            "output_quantity": "electrons",
        }
    )
    G = math.pi / (1 + 4 * N * N)
    letters = [["B", "G"], ["G", "R"]]
    for row in range(4):
        for col in range(6):
            (l1, l2), eta = curves[letters[row % 2][col % 2]]
            # the ramps of 1e-6 nm change the integral by < 1e-8 relative
            expected = L * p * p * G * t * eta * ((l2 * l2 - l1 * l1) / (2 * H_J_S * C_M_S)) * 1e-9
            assert r.mean[row, col] == pytest.approx(expected, rel=1e-6)
