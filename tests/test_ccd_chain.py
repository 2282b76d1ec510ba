"""The CCD photon-to-DN chain: fixed patterns, blooming, the EMVA 1288 linear model for every preset,
and the numerical hard cases (zero signal, saturation, huge means, 1- and 32-bit ADCs, float32 limits)."""

import dataclasses
import math

import numpy as np
import pytest
from scipy.stats import norm

from sensor_models.ccd import CCD, Electronics, bloom_columns, from_spec
from sensor_models.presets import PRESET_NAMES
from sensor_models.spec import CCDSensor
from service import app as engine

OFF = Electronics(
    shot_noise=False,
    dark_current=False,
    prnu=False,
    dsnu=False,
    full_well=False,
    blooming=False,
    read_noise=False,
    quantization=False,
)


def _only(**on) -> Electronics:
    return dataclasses.replace(OFF, **on)


def _sensor(**kw) -> CCD:
    base = dict(
        rows=64,
        columns=64,
        pitch_m=5e-6,
        read_noise_e=0.0,
        conversion_gain_dn_per_e=1.0,
        offset_dn=0.0,
        bit_depth=32,
        full_well_e=1e12,
    )
    base.update(kw)
    return CCD(**base)


def _preset(name: str, rows: int, cols: int) -> CCD:
    return from_spec(CCDSensor.model_validate({"preset": name, "rows": rows, "columns": cols}))


# ---------------------------------------------------------------- fixed patterns
def test_fixed_patterns_depend_on_the_serial_seed_only_and_crop_consistently():
    a = _sensor(rows=96, columns=80, serial_seed=7)
    small = dataclasses.replace(a, rows=40, columns=33)
    np.testing.assert_array_equal(small.fixed_pattern("prnu", (40, 33)), a.fixed_pattern("prnu", (96, 80))[:40, :33])
    assert not np.array_equal(a.fixed_pattern("prnu", (8, 8)), a.fixed_pattern("dsnu", (8, 8)))
    other = dataclasses.replace(a, serial_seed=8)
    assert not np.array_equal(a.fixed_pattern("dsnu", (8, 8)), other.fixed_pattern("dsnu", (8, 8)))
    p = a.fixed_pattern("prnu", (96, 80))
    assert abs(p.mean()) < 5 / math.sqrt(p.size) and p.std() == pytest.approx(1.0, abs=5 / math.sqrt(2 * p.size))


def test_prnu_and_dsnu_are_the_stated_rms_patterns():
    s = _sensor(rows=256, columns=256, prnu_percent=1.5, dsnu_e=3.0)
    rng = np.random.default_rng(0)
    e = np.full((256, 256), 1000.0)
    gain = s.collect(e, 0.0, rng, _only(prnu=True)) / 1000.0
    n = gain.size
    assert gain.std() == pytest.approx(0.015, rel=5 / math.sqrt(2 * n))
    offs = s.collect(np.zeros((256, 256)), 0.0, rng, _only(dsnu=True))
    assert offs.std() == pytest.approx(3.0, rel=5 / math.sqrt(2 * n))
    # the same pattern in every capture: noise-free DN does not depend on the capture's random stream
    a = s.read_out(s.collect(e, 0.0, np.random.default_rng(1), _only(prnu=True, dsnu=True)), rng, OFF)
    b = s.read_out(s.collect(e, 0.0, np.random.default_rng(2), _only(prnu=True, dsnu=True)), rng, OFF)
    np.testing.assert_array_equal(a, b)


def test_engine_capture_keeps_the_pattern_across_sampling_seeds():
    def dn(sampling_seed, serial_seed):
        return engine.capture(
            {
                "scene": {"kind": "uniform", "radiance": 1e-3},
                "sensor": {
                    "kind": "ccd",
                    "rows": 16,
                    "columns": 16,
                    "prnu_percent": 2.0,
                    "dsnu_e": 5.0,
                    "serial_seed": serial_seed,
                    "offset_dn": 100.0,
                    "full_well_e": 1e9,
                    "bit_depth": 16,
                    "electronics": {"shot_noise": False, "read_noise": False, "quantization": False},
                },
                "sampling": {"seed": sampling_seed},
                "exposure_s": 0.01,
                "output_quantity": "dn",
            }
        ).mean

    a, b, c = dn(1, 42), dn(2, 42), dn(1, 43)
    np.testing.assert_allclose(a, b, rtol=1e-9)  # only the Monte Carlo estimate of a uniform scene differs
    assert np.std(a) > 0
    assert np.max(np.abs(a - c)) > 1.0


# ---------------------------------------------------------------- blooming
def _bloom_reference(col: np.ndarray, cap: float) -> np.ndarray:
    """Pixel-by-pixel loop of the documented model: each over-full pixel sends ⌊e/2⌋ up and the rest down;
    up-going charge first (from the bottom row up), then down-going (top row down); moving charge fills
    the first pixel with room, passes full ones, and drains off the column's end."""
    q = col.astype(float).copy()
    excess = np.maximum(q - cap, 0.0)
    q = np.minimum(q, cap)
    up, down = np.floor(excess / 2), excess - np.floor(excess / 2)
    carry = 0.0
    for i in range(q.size - 1, -1, -1):
        carry += up[i]
        take = min(cap - q[i], carry)
        q[i] += take
        carry -= take
    carry = 0.0
    for i in range(q.size):
        carry += down[i]
        take = min(cap - q[i], carry)
        q[i] += take
        carry -= take
    return q


def test_blooming_matches_a_pixel_loop_and_conserves_charge():
    rng = np.random.default_rng(4)
    cap = 100.0
    q = np.round(rng.uniform(0, 95, size=(200, 50)))
    hot = rng.integers(0, 200, size=(30, 2))
    for r, c in hot:
        q[r, c % 50] += rng.choice([150.0, 900.0, 5000.0])
    out = bloom_columns(q, cap)
    for c in range(50):
        np.testing.assert_array_equal(out[:, c], _bloom_reference(q[:, c], cap))
    assert np.all(out <= cap)
    # columns do not exchange charge; a column is conserved unless charge drains off its ends
    col = np.zeros(101)
    col[50] = 1000.0
    one = bloom_columns(np.stack([col, np.full(101, 10.0)], axis=1), cap)
    assert one[:, 1].tolist() == [10.0] * 101
    assert one[:, 0].sum() == 1000.0
    np.testing.assert_array_equal(one[46:55, 0], np.full(9, 100.0))  # 100 kept + 450 up + 450 down
    assert one[45, 0] == 50.0 and one[55, 0] == 50.0 and one[:45, 0].sum() == 0 and one[56:, 0].sum() == 0


def test_blooming_drains_at_the_column_ends_and_saturates_a_full_column():
    cap = 100.0
    col = np.zeros((10, 1))
    col[1] = 1000.0
    out = bloom_columns(col, cap)
    # up: 450 e⁻ fill row 0 (100) and 350 drain; down: 450 fill rows 2..5 and 50 in row 6
    assert out[:, 0].tolist() == [100.0, 100.0, 100.0, 100.0, 100.0, 100.0, 50.0, 0.0, 0.0, 0.0]
    huge = np.zeros((4000, 3))
    huge[2000, 1] = 1e20
    out = bloom_columns(huge, 7e4)
    assert np.all(out[:, 1] == 7e4) and np.all(out[:, [0, 2]] == 0.0)


def test_blooming_only_where_the_sensor_blooms_and_the_stage_is_on():
    e = np.zeros((20, 3))
    e[10, 1] = 5000.0
    stages = _only(full_well=True, blooming=True)
    rng = np.random.default_rng(0)
    blooms = _sensor(rows=20, columns=3, full_well_e=1000.0, blooming=True).collect(e, 0.0, rng, stages)
    assert blooms.sum() == 5000.0 and np.count_nonzero(blooms == 1000.0) == 5
    clipped = _sensor(rows=20, columns=3, full_well_e=1000.0, blooming=False).collect(e, 0.0, rng, stages)
    assert clipped.sum() == 1000.0
    off = _sensor(rows=20, columns=3, full_well_e=1000.0, blooming=True).collect(e, 0.0, rng, _only(full_well=True))
    assert off.sum() == 1000.0


# ---------------------------------------------------------------- EMVA 1288 linear model, every preset
@pytest.mark.parametrize("name", PRESET_NAMES)
def test_emva_mean_and_temporal_variance_for_every_preset(name):
    """μy = K(η μp + μd) + offset, σy² = K²(σd² + η μp) + 1/12 — from pairs of frames (A − B cancels the
    fixed patterns), per colour class, within sampling error (6σ), at dark, 25 % and 60 % of saturation."""
    s = _preset(name, 192, 192)
    rng = np.random.default_rng(11)
    t = 0.01
    K, mu_d = s.conversion_gain_dn_per_e, s.dark_electrons(t)
    cls = s.class_map()
    gain = 1.0 + 0.01 * s.prnu_percent * s.fixed_pattern("prnu", cls.shape)
    offs = s.dsnu_e * s.fixed_pattern("dsnu", cls.shape)
    for frac in (0.0, 0.25, 0.6):
        mu_e = frac * s.saturation_e  # η μp, photoelectrons
        e = np.full(cls.shape, mu_e)
        a = s.read_out(s.collect(e, t, rng), rng)
        b = s.read_out(s.collect(e, t, rng), rng)
        for c in range(len(s.class_names)):
            m = cls == c
            n = int(m.sum())
            # conditional on this sensor's patterns (their sample means are not exactly 0 and 1)
            mean_expected = K * (mu_e * gain[m].mean() + mu_d + offs[m].mean()) + s.offset_dn
            var_expected = K * K * (s.read_noise_e**2 + mu_d + mu_e * gain[m].mean()) + 1.0 / 12.0
            mean = 0.5 * (a[m].mean() + b[m].mean())
            var = np.var(a[m] - b[m], ddof=1) / 2
            assert abs(mean - mean_expected) < 6 * math.sqrt(var_expected / (2 * n)) + 1e-9, (name, frac, c)
            assert var == pytest.approx(var_expected, rel=6 * math.sqrt(2 / (n - 1))), (name, frac, c)


# ---------------------------------------------------------------- hard cases
def test_zero_signal_gives_the_offset_and_a_dark_frame_never_wraps():
    s = _sensor(offset_dn=37.0, bit_depth=8, conversion_gain_dn_per_e=2.0)
    dn = s.read_out(s.collect(np.zeros((32, 32)), 1.0, np.random.default_rng(0)), np.random.default_rng(0))
    assert np.all(dn == 37.0)
    s = _sensor(offset_dn=0.0, read_noise_e=3.0, bit_depth=8)
    dn = s.read_out(s.collect(np.zeros(20000), 1.0, np.random.default_rng(0)), np.random.default_rng(1))
    assert dn.min() == 0.0 and dn.max() < 20 and np.mean(dn == 0) > 0.4  # half the noise clipped at 0


def test_saturation_clips_at_the_well_then_at_the_adc():
    s = _sensor(full_well_e=5000.0, conversion_gain_dn_per_e=0.5, offset_dn=10.0, bit_depth=12)
    dn = s.read_out(s.collect(np.full(1000, 1e7), 0.01, np.random.default_rng(0)), np.random.default_rng(0))
    assert np.all(dn == 2510.0)
    s = dataclasses.replace(s, bit_depth=11)  # 2047 < 2510: the ADC clips first
    dn = s.read_out(s.collect(np.full(1000, 1e7), 0.01, np.random.default_rng(0)), np.random.default_rng(0))
    assert np.all(dn == 2047.0)
    assert s.saturation_e == pytest.approx((2047 - 10) / 0.5)


@pytest.mark.parametrize("lam", [1e9, 3.7e12, 1e16, 1e20, 1e30])
def test_huge_means_stay_finite_fast_and_statistically_right(lam):
    s = _sensor(conversion_gain_dn_per_e=1e-20, bit_depth=32)
    rng = np.random.default_rng(9)
    with np.errstate(over="raise", invalid="raise"):
        q = s.collect(np.full(50_000, lam), 1.0, rng, _only(shot_noise=True))
        dn = s.read_out(q, rng)
    assert np.all(np.isfinite(q)) and np.all(q >= 0) and np.all(np.isfinite(dn))
    assert q.mean() == pytest.approx(lam, rel=6 / math.sqrt(lam * 50_000) + 1e-15)
    assert q.std() == pytest.approx(math.sqrt(lam), rel=0.05)
    assert np.all(np.isfinite(q.astype(np.float32)))  # the EXR channels: float32 holds up to 3.4e38


def test_one_bit_adc_thresholds_at_half_a_dn():
    s = _sensor(read_noise_e=1.0, conversion_gain_dn_per_e=1.0, bit_depth=1)
    n = 200_000
    dn = s.read_out(np.zeros(n), np.random.default_rng(3))
    assert set(np.unique(dn)) <= {0.0, 1.0}
    p = 1.0 - norm.cdf(0.5)  # P(N(0, 1) + 0 ≥ 0.5): rounds to 1 (and anything above clips to 1)
    assert np.mean(dn) == pytest.approx(p, abs=6 * math.sqrt(p * (1 - p) / n))
    assert s.max_dn == 1


def test_thirty_two_bit_adc_is_exact_to_its_top_code():
    s = _sensor(conversion_gain_dn_per_e=1.0, bit_depth=32)
    charge = np.array([0.0, 1.0, 4_000_000_001.0, 4294967295.0, 4294967296.0, 1e12])
    dn = s.read_out(charge, np.random.default_rng(0))
    assert dn.tolist() == [0.0, 1.0, 4_000_000_001.0, 4294967295.0, 4294967295.0, 4294967295.0]
    assert s.max_dn == 2**32 - 1


def test_float32_input_is_computed_in_float64():
    s = _sensor(conversion_gain_dn_per_e=1e6, bit_depth=32, full_well_e=1e12)
    e = np.full(10, 3e38, dtype=np.float32)  # ×1e6 would overflow float32
    with np.errstate(over="raise"):
        q = s.collect(e, 1.0, np.random.default_rng(0), _only(shot_noise=True))
        v = s.read_out(q, np.random.default_rng(0), OFF)
    assert q.dtype == np.float64 and np.all(np.isfinite(v)) and v[0] == pytest.approx(3e44, rel=1e-6)


def test_switches_stop_the_chain_at_each_stage():
    s = _sensor(
        conversion_gain_dn_per_e=0.25,
        offset_dn=12.0,
        read_noise_e=4.0,
        dark_current_e_per_s=100.0,
        prnu_percent=3.0,
        dsnu_e=2.0,
        full_well_e=3000.0,
        bit_depth=12,
    )
    e = np.linspace(0.0, 4000.0, 64 * 64).reshape(64, 64)
    rng = np.random.default_rng(0)
    np.testing.assert_allclose(s.read_out(s.collect(e, 0.5, rng, OFF), rng, OFF), 0.25 * e + 12.0, rtol=1e-15)
    dark = s.read_out(s.collect(e, 0.5, rng, _only(dark_current=True)), rng, OFF)
    np.testing.assert_allclose(dark, 0.25 * (e + 50.0) + 12.0, rtol=1e-15)
    g = 1 + 0.03 * s.fixed_pattern("prnu", e.shape)
    prnu = s.read_out(s.collect(e, 0.5, rng, _only(prnu=True)), rng, OFF)
    np.testing.assert_allclose(prnu, 0.25 * e * g + 12.0, rtol=1e-12)
    well = s.collect(e, 0.5, rng, _only(full_well=True))
    assert well.max() == 3000.0
    quant = s.read_out(e, rng, _only(quantization=True))
    np.testing.assert_array_equal(quant, np.clip(np.floor(0.25 * e + 12.5), 0, 4095))


def test_capture_of_a_huge_radiance_is_finite_in_every_quantity():
    req = {
        "scene": {"kind": "uniform", "radiance": 1e12},
        "sensor": {
            "kind": "ccd",
            "rows": 4,
            "columns": 4,
            "pitch_m": 1e-2,
            "f_number": None,
            "wavelength_range_nm": [100.0, 3000.0],
            "quantum_efficiency": 1.0,
            "full_well_e": 1e12,
            "conversion_gain_dn_per_e": 1e6,
            "bit_depth": 32,
        },
        "exposure_s": 3600.0,
    }
    for q in ("photons", "electrons", "collected_electrons", "dn"):
        r = engine.capture({**req, "output_quantity": q})
        assert np.all(np.isfinite(r.mean)) and np.all(np.isfinite(r.mean.astype(np.float32))), q
    assert r.mean.max() == 2**32 - 1


def test_preset_capture_is_reproducible_and_uses_the_preset():
    req = {
        "scene": {"kind": "uniform", "radiance": 2e-3},
        "sensor": {"preset": "imx363", "rows": 16, "columns": 16},
        "exposure_s": 0.01,
        "sampling": {"seed": 5},
        "output_quantity": "dn",
    }
    a, b = engine.capture(req), engine.capture(req)
    assert a.mean.tobytes() == b.mean.tobytes()
    assert a.request["sensor"]["cfa"] == "RGGB" and a.request["sensor"]["bit_depth"] == 10
    assert a.mean.max() <= 1023 and a.mean.min() >= 0
    e = engine.capture({**req, "output_quantity": "electrons"}).mean
    assert e[0, 0] != e[0, 1] and e[0, 1] == pytest.approx(e[1, 0])  # R ≠ G, the two greens alike


def test_quantization_noise_is_one_twelfth_dn_squared():
    # σ_read = 2 DN ≫ 0.5 DN, so the rounding error is uniform and independent (Sheppard): σy² = 4 + 1/12
    s = _sensor(read_noise_e=2.0, conversion_gain_dn_per_e=1.0, offset_dn=1000.3, bit_depth=16)
    n = 1_000_000
    dn = s.read_out(np.zeros(n), np.random.default_rng(21))
    assert np.all(dn == np.round(dn))
    assert dn.var() == pytest.approx(4.0 + 1.0 / 12.0, rel=5 * math.sqrt(2 / n))
    assert abs(dn.var() - 4.0) > 10 * 4.0 * math.sqrt(2 / n)  # the 1/12 term is resolved (≈ 14.7σ)
    assert dn.mean() == pytest.approx(1000.3, abs=5 * 2.04 / math.sqrt(n))
