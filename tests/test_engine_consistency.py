"""One source for each constant and default: the blackbody and K_m come from colour-science, the CCD request
defaults from the CCD dataclass, the typed name literals from their registries; colour-science stays lazy."""

import dataclasses
import math
import subprocess
import sys
from typing import get_args

import numpy as np
import pytest
from scipy.constants import c, h, k

from sensor_models.ccd import CCD, Electronics, ccd_default, electronics_default
from sensor_models.presets import PRESETS, PresetName
from sensor_models.spec import CCDSensor, ElectronicsSpec
from service.engine import filters
from service.engine.spectra import PLANCK_C1_W_M2, PLANCK_C2_M_K, blackbody, colour_science, luminous_efficacy_lm_per_w


@pytest.mark.parametrize("temperature_k", [100.0, 300.0, 1000.0, 2856.0, 6504.0, 1e5])
def test_blackbody_is_planck_with_the_exact_si_constants(temperature_k):
    s = blackbody(temperature_k)
    lam = s.wavelengths_nm * 1e-9
    closed = 2 * h * c**2 / lam**5 / np.expm1(h * c / (lam * k * temperature_k)) * 1e-9
    np.testing.assert_allclose(s.values, closed, rtol=1e-12, atol=0)
    law = colour_science().colorimetry.planck_law(lam, temperature_k, c1=PLANCK_C1_W_M2, c2=PLANCK_C2_M_K) * 1e-9
    np.testing.assert_array_equal(s.values, law)


def test_blackbody_constants_are_the_si_ones_not_colour_sciences_defaults():
    assert PLANCK_C1_W_M2 == pytest.approx(2 * math.pi * h * c**2, rel=1e-15)
    assert PLANCK_C2_M_K == pytest.approx(h * c / k, rel=1e-15)
    # colour-science's default c2 is the ITS-90 value 1.4388e-2 m·K: 1.6e-5 relative away from hc/k
    assert abs(1.4388e-2 / PLANCK_C2_M_K - 1) > 1e-5


def test_blackbody_refuses_non_positive_wavelengths():
    with pytest.raises(ValueError):
        blackbody(3000.0, band_nm=(0.0, 10.0))


def test_luminous_efficacy_is_colour_sciences_k_m():
    assert luminous_efficacy_lm_per_w() == colour_science().constants.CONSTANT_K_M == 683


def test_ccd_request_defaults_are_the_ccd_dataclass_defaults():
    other_form = {"cfa", "qe_curves"}  # the request names them ("mono", None); the CCD holds the built tuples
    shared = [
        f.name
        for f in dataclasses.fields(CCD)
        if f.init and f.default is not dataclasses.MISSING and f.name in CCDSensor.model_fields
    ]
    shared = [name for name in shared if name not in other_form]
    assert len(shared) >= 15
    for name in shared:
        assert CCDSensor.model_fields[name].default == ccd_default(name), name
    for f in dataclasses.fields(Electronics):
        assert ElectronicsSpec.model_fields[f.name].default == electronics_default(f.name) == f.default


def test_name_literals_match_their_registries():
    assert set(get_args(PresetName)) == set(PRESETS)
    assert get_args(filters.FilterName) == filters.FILTER_NAMES


def test_importing_the_engine_and_models_does_not_import_colour_science():
    code = (
        "import sys; import service.engine.imaging, service.engine.analysis, sensor_models.ccd, "
        "sensor_models.retina, sensor_models.spec, display_models.build; assert 'colour' not in sys.modules"
    )
    subprocess.run([sys.executable, "-c", code], check=True)
