"""EMVA 1288 characterization: the analysis recovers what each preset was built with, the saturation point
matches the standard's definition computed in closed form, and the analysis is exact on model data."""

import dataclasses
import io
import json
import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar
from scipy.stats import norm

from sensor_models import characterization as ch
from sensor_models.ccd import from_spec
from sensor_models.presets import PRESET_NAMES
from sensor_models.spec import CCDSensor
from service.app.characterize import characterize
from service.app.plots import characterization_figure_png
from service.engine.errors import InputError


@pytest.fixture(scope="module")
def results():
    return {name: characterize({"sensor": {"preset": name}, "seed": 1}) for name in PRESET_NAMES}


# ---------------------------------------------------------------- recovery of the built parameters
@pytest.mark.parametrize("name", PRESET_NAMES)
def test_recovers_gain_dark_noise_saturation_and_qe(results, name):
    res = results[name]
    ccd = from_spec(CCDSensor.model_validate({"preset": name}))
    assert [c["channel"] for c in res["channels"]] == ccd.class_names
    t = res["conditions"]["exposure_s"]
    for c in res["channels"]:
        f = c["figures"]
        k = ccd.class_names.index(c["channel"])
        # expected values computed here from the parameters (independently of built_with)
        qe = float(ccd.quantum_efficiency_curves()[k](c["wavelength_nm"])) * ccd.fill_factor
        clip = min(ccd.full_well_e, (ccd.max_dn - ccd.offset_dn) / ccd.conversion_gain_dn_per_e)
        mu_d = ccd.dark_electrons(t)
        assert f["system_gain_dn_per_e"] == pytest.approx(ccd.conversion_gain_dn_per_e, rel=0.02)
        assert f["temporal_dark_noise_e"] == pytest.approx(math.sqrt(ccd.read_noise_e**2 + mu_d), rel=0.05)
        assert f["quantum_efficiency"] == pytest.approx(qe, rel=0.02)
        assert f["saturation_capacity_plateau_e"] == pytest.approx(clip - mu_d, rel=0.02)
        # EMVA's saturation point (variance maximum) lies below the clip level, by a few σ
        assert 0.9 * clip < f["saturation_capacity_e"] < clip
        assert f["snr_max"] == pytest.approx(math.sqrt(f["saturation_capacity_e"]), rel=1e-12)


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_dark_current_dsnu_and_prnu(results, name):
    ccd = from_spec(CCDSensor.model_validate({"preset": name}))
    for c in results[name]["channels"]:
        f = c["figures"]
        i_dark = ccd.dark_current_at_temperature_e_per_s
        assert f["dark_current_e_per_s"] == pytest.approx(i_dark, rel=0.1, abs=0.005)
        assert f["dsnu1288_e"] == pytest.approx(ccd.dsnu_e, rel=0.1, abs=0.3)
        assert f["prnu1288_percent"] == pytest.approx(ccd.prnu_percent, rel=0.1)
        assert set(c["relative_error"]) <= set(c["built_with"])


def _clipped_normal_variance(m, v, c):
    """Var(min(X, c)) for X ~ N(m, v) (closed form of the clipped normal)."""
    s = np.sqrt(v)
    a = (c - m) / s
    phi, cdf = norm.pdf(a), norm.cdf(a)
    ey = m * cdf - s * phi + c * (1 - cdf)
    ey2 = (m * m + v) * cdf - s * (m + c) * phi + c * c * (1 - cdf)
    return ey2 - ey**2


def _emva_saturation_closed_form(ccd, channel, wavelength_nm, exposure_s, roi):
    """η μp at the maximum of the mean temporal variance, from the model (Gaussian shot noise clipped at
    the well or at the ADC's top code), over this sensor's actual PRNU/DSNU patterns."""
    c = dataclasses.replace(ccd, rows=roi[0], columns=roi[1])
    m = c.class_map() == channel
    eta = c.emva_quantum_efficiency(wavelength_nm)[channel]
    g = np.maximum(1 + 0.01 * c.prnu_percent * c.fixed_pattern("prnu", m.shape)[m], 0)
    d = c.dsnu_e * c.fixed_pattern("dsnu", m.shape)[m]
    mu_d = c.dark_electrons(exposure_s)
    adc = (c.max_dn - c.offset_dn) / c.conversion_gain_dn_per_e

    def variance(mu_p):
        photo = eta * mu_p * g
        if c.full_well_e <= adc:
            return np.mean(_clipped_normal_variance(photo + mu_d + d, photo + mu_d, c.full_well_e))
        return np.mean(_clipped_normal_variance(photo + mu_d + d, photo + mu_d + c.read_noise_e**2, adc))

    top = c.saturation_e / eta
    best = minimize_scalar(
        lambda x: -variance(x), bounds=(0.8 * top, top), method="bounded", options={"xatol": 1e-7 * top}
    )
    return eta * best.x


@pytest.mark.parametrize("name", PRESET_NAMES)
def test_emva_saturation_point_matches_its_definition_in_closed_form(results, name):
    res = results[name]
    ccd = from_spec(CCDSensor.model_validate({"preset": name}))
    for c in res["channels"]:
        expected = _emva_saturation_closed_form(
            ccd,
            ccd.class_names.index(c["channel"]),
            c["wavelength_nm"],
            res["conditions"]["exposure_s"],
            res["conditions"]["roi"],
        )
        assert c["figures"]["saturation_capacity_e"] == pytest.approx(expected, rel=0.02)


# ---------------------------------------------------------------- the analysis on exact model data
def test_sensitivity_analysis_is_exact_on_model_data():
    K, eta, sd, off, sat_e = 0.37, 0.55, 7.5, 100.0, 20000.0
    mu_p = np.linspace(0.0, 1.3 * sat_e / eta, 60)
    mu_e = eta * mu_p
    mean = off + K * np.minimum(mu_e, sat_e)
    var = K * K * (sd * sd + np.where(mu_e < sat_e, mu_e, 0.0)) + 1 / 12
    dark_mean, dark_var = off, K * K * sd * sd + 1 / 12
    f = ch.analyse_sensitivity(mu_p, mean, var, dark_mean, dark_var)
    assert f["system_gain_dn_per_e"] == pytest.approx(K, rel=1e-12)
    assert f["quantum_efficiency"] == pytest.approx(eta, rel=1e-12)
    assert f["temporal_dark_noise_e"] == pytest.approx(sd, rel=1e-12)
    i = int(np.argmax(var))
    assert f["saturation_capacity_e"] == pytest.approx(mu_e[i], rel=1e-12)
    mu_e_min = math.sqrt(sd * sd + 0.25) + 0.5
    assert f["absolute_sensitivity_threshold_photons"] == pytest.approx(mu_e_min / eta, rel=1e-12)
    assert f["dynamic_range_db"] == pytest.approx(20 * math.log10(mu_p[i] * eta / mu_e_min), rel=1e-12)
    assert abs(f["linearity_error_min_percent"]) < 1e-9 and abs(f["linearity_error_max_percent"]) < 1e-9
    # 70 % rule: no point above 0.7 of the saturation signal enters the fit
    idx = f["_fit_indices"]
    assert (mean[idx[-1]] - off) <= 0.7 * (mean[i] - off) < (mean[idx[-1] + 1] - off)


def test_quantization_limited_dark_noise_uses_the_floor():
    mu_p = np.linspace(0, 1000, 20)
    f = ch.analyse_sensitivity(mu_p, 0.1 * mu_p, 0.01 * mu_p + 0.1, 0.0, 0.1)
    assert f["dark_noise_quantization_limited"] is True
    assert f["temporal_dark_noise_e"] == pytest.approx(math.sqrt(0.24 - 1 / 12) / 0.1, rel=1e-9)


def test_dark_current_and_spatial_analysis_on_model_data():
    t = np.array([0.01, 1.0, 2.0, 5.0, 10.0])
    K, i_dark = 0.5, 3.0
    d = ch.analyse_dark_current(t, 50 + K * i_dark * t, 2.0 + K * K * i_dark * t, K, max_mean_dn=1e9)
    assert d["dark_current_e_per_s"] == pytest.approx(i_dark, rel=1e-9)
    assert d["dark_current_from_variance_e_per_s"] == pytest.approx(i_dark, rel=1e-9)
    # s² = s²_measured − σ²_stack/L; DSNU = s_dark/K; PRNU = √(s² − s²_dark)/(μ − μ_dark)
    sp = ch.analyse_spatial((10.0, 4.0 + 8.0 / 16, 8.0), (1010.0, 4.0 + 100.0 + 8.0 / 16, 8.0), 16, K)
    assert sp["dsnu1288_e"] == pytest.approx(2.0 / K, rel=1e-12)
    assert sp["prnu1288_percent"] == pytest.approx(100 * 10.0 / 1000.0, rel=1e-12)


# ---------------------------------------------------------------- geometry, reproducibility, errors, plot
def test_microlens_and_acceptance_enter_the_measured_qe():
    sensor = {
        "kind": "ccd",
        "rows": 64,
        "columns": 64,
        "quantum_efficiency": 0.7,
        "fill_factor": 0.5,
        "microlens": {"efficiency": 0.6, "acceptance_half_angle_deg": 3.0},
        "read_noise_e": 3.0,
        "full_well_e": 30000,
        "conversion_gain_dn_per_e": 0.1,
        "offset_dn": 20,
    }
    res = characterize({"sensor": sensor, "steps": 30, "refine_steps": 0, "spatial_frames": 4})
    expected = 0.7 * (0.5 + 0.6 * 0.5) * min(1.0, math.sin(math.radians(3.0)) ** 2 * (1 + 4 * 64))
    assert res["channels"][0]["figures"]["quantum_efficiency"] == pytest.approx(expected, rel=0.02)


def test_same_request_and_seed_give_the_same_bytes():
    req = {"sensor": {"preset": "imx174"}, "roi_rows": 48, "roi_columns": 48, "seed": 9, "steps": 20}
    a, b = characterize(req), characterize(req)
    assert json.dumps(a) == json.dumps(b)
    assert characterization_figure_png(a) == characterization_figure_png(b)
    c = characterize({**req, "seed": 10})
    assert json.dumps(a) != json.dumps(c)


def test_png_plot_is_a_png():
    from PIL import Image

    res = characterize(
        {"sensor": {"preset": "imx363"}, "roi_rows": 32, "roi_columns": 32, "steps": 20, "channels": ["G", "B"]}
    )
    im = Image.open(io.BytesIO(characterization_figure_png(res)))
    assert im.format == "PNG" and im.size == (1100, 450)
    assert [c["channel"] for c in res["channels"]] == ["G", "B"]


def test_a_wavelength_without_response_is_refused():
    with pytest.raises(InputError) as exc:
        characterize({"sensor": {"kind": "ccd"}, "wavelength_nm": 900.0})
    assert exc.value.field == "wavelength_nm"
    with pytest.raises(InputError) as exc:
        characterize({"sensor": {"kind": "ccd"}, "channels": ["R"]})
    assert exc.value.field == "channels"
