"""service.engine.analysis: periodograms against the lecture's theory, filter descriptions, aliasing split."""

import math

import numpy as np
import pytest

from service.app.plots import aliasing_figure_png
from service.engine import analysis as A
from service.engine.errors import InputError, LimitError
from service.engine.filters import make_filter
from service.engine.limits import Limits


# ------------------------------------------------------------------ periodogram
def test_periodogram_equals_the_direct_sum():
    rng = np.random.default_rng(0)
    p = rng.random((37, 2))
    s = A.power_spectrum(p, f_max=6)
    for fx, fy in [(0, 0), (1, 0), (-3, 2), (6, -6), (5, 1)]:
        direct = abs(np.sum(np.exp(-2j * math.pi * (fx * p[:, 0] + fy * p[:, 1])))) ** 2 / len(p)
        assert s.image[fy + 6, fx + 6] == pytest.approx(direct, rel=1e-10)
    assert s.radial_mean[0] == pytest.approx(37.0)
    assert s.frequencies_nyquist[2] == pytest.approx(2 / (0.5 * math.sqrt(37)))


def test_uniform_grid_has_spikes_at_multiples_of_one_over_T_only():
    n = 16  # spacing T = 1/16
    pat = A.sampling_pattern("grid", grid=[n, n])
    s = A.power_spectrum(pat.points, f_max=40)
    f = np.arange(-40, 41)
    fy, fx = np.meshgrid(f, f, indexing="ij")
    lattice = (fx % n == 0) & (fy % n == 0)
    np.testing.assert_allclose(s.image[lattice], n * n, rtol=1e-9)
    assert s.image[~lattice].max() < 1e-18 * n * n


def test_jittered_periodogram_matches_one_minus_sinc_squared():
    nx = ny = 24
    f_max = 60
    seeds = range(12)
    avg = np.mean(
        [A.power_spectrum(A.sampling_pattern("jittered", seed=s, grid=[nx, ny]).points, f_max).image for s in seeds],
        axis=0,
    )
    expect = A.jitter_expected_periodogram(nx, ny, f_max)
    f = np.arange(-f_max, f_max + 1)
    fy, fx = np.meshgrid(f, f, indexing="ij")
    ring = np.rint(np.hypot(fx, fy)).astype(int)
    for k in range(3, f_max + 1, 3):  # ring means, tolerance 4 standard errors of an exponential variable
        sel = (ring == k) & ~((fx == 0) & (fy == 0))
        m, e = avg[sel].mean(), expect[sel].mean()
        tol = 4 * e / math.sqrt(sel.sum() * len(seeds)) + 1e-3
        assert abs(m - e) < tol, (k, m, e)
    # the lecture's 1-D form along an axis: (1/T)[1 − sinc²(fT)] per unit, here with f_y = 0
    axis = A.jitter_expected_periodogram(nx, ny, f_max)[f_max, f_max + 1 : f_max + 12]
    np.testing.assert_allclose(axis, 1 - np.sinc(np.arange(1, 12) / nx) ** 2)
    # and the grid spikes are gone from the jittered pattern (away from DC)
    assert avg[f_max, f_max + nx] == pytest.approx(1.0, abs=0.6)


def test_spectrum_limits_and_errors():
    with pytest.raises(LimitError):
        A.power_spectrum(np.full((1000, 2), 0.5), f_max=400, limits=Limits(max_spectrum_terms=10**6))
    with pytest.raises(InputError) as e:
        A.power_spectrum(np.array([[0.5, 1.0]]))
    assert e.value.field == "points"
    assert A.default_f_max(16384, Limits(max_spectrum_terms=1 << 28)) == 63


@pytest.mark.parametrize("sampler", ["random", "sobol", "owen_sobol", "halton", "multijittered", "poisson_disk"])
def test_patterns_lie_in_the_unit_square(sampler):
    pat = A.sampling_pattern(sampler, seed=3, count=256)
    assert pat.points.shape[1] == 2 and pat.points.min() >= 0 and pat.points.max() < 1
    if sampler != "poisson_disk":
        assert len(pat.points) == 256


def test_pattern_errors():
    with pytest.raises(InputError) as e:
        A.sampling_pattern("nope", count=5)
    assert e.value.field == "sampler"
    with pytest.raises(LimitError) as e:
        A.sampling_pattern("random", count=10**7)
    assert e.value.field == "count"
    with pytest.raises(InputError):
        A.sampling_pattern("random", count=5, grid=[2, 2])


# ------------------------------------------------------------------ filters
def test_describe_filter_values_and_warnings():
    d = A.describe_filter("mitchell", {"B": 1 / 3, "C": 1 / 3}, points=9, frequencies=3, f_max=0.5)
    assert d["integral"] == pytest.approx(1.0, abs=1e-12)
    assert d["radius"] == 2.0 and d["values"][0] == 0.0 and d["values"][4] == pytest.approx(8 / 9)
    assert d["response"][0] == pytest.approx(1.0)
    assert d["warnings"] == []
    assert A.describe_filter("sinc")["warnings"]
    with pytest.raises(InputError) as e:
        A.describe_filter("mitchell", {"B": 2.5})
    assert e.value.field == "B"
    with pytest.raises(InputError) as e:
        A.describe_filter("kaiser_sinc", {"beta": -0.5})
    assert e.value.field == "beta"
    with pytest.raises(InputError) as e:
        A.describe_filter("box", {"B": 0.5})
    assert e.value.field == "B"
    names = [f["name"] for f in A.filter_defaults()]
    assert "kaiser_sinc" in names and "catmull_rom" in names


# ------------------------------------------------------------------ aliasing
def _H_periodic(filt, f, Q):
    """Σ_m H(f − mQ): the response of the filter sampled at the output spacing 1/Q (Poisson summation)."""
    return sum(float(filt.frequency_response(f - m * Q)) for m in range(-6, 7))


@pytest.mark.parametrize("nu_cycles", [38, 90])  # 38/128 ≈ 0.297 below Nyquist, 90/128 ≈ 0.703 above
def test_pure_tone_parts_match_the_filter_response(nu_cycles):
    n, Q = 128, 4
    nu = nu_cycles / n
    filt = make_filter("mitchell")
    res = A.aliasing_decomposition(
        lambda x, y: np.cos(2 * math.pi * nu * x) + 0 * y, (n, 16), (n * Q, 16 * Q), "mitchell", max_frequency=nu
    )
    e = res.energies
    h0 = _H_periodic(filt, 0.0, Q)
    alias = nu if nu < 0.5 else 1.0 - nu  # where the tone lands in the base band
    base = _H_periodic(filt, alias, Q) * h0
    ys = sum(_H_periodic(filt, float(b), Q) ** 2 for b in range(-Q // 2, Q // 2))
    xs = sum(_H_periodic(filt, nu + a, Q) ** 2 for a in range(-Q // 2, Q // 2))
    total_g = 0.5 * xs * ys
    if nu < 0.5:
        assert e["prealiasing"] < 1e-20 and e["prealiasing_in_samples"] < 1e-20
        assert e["blur"] == pytest.approx(0.5 * (base - 1.0) ** 2, rel=1e-4)
        assert e["signal"] == pytest.approx(0.5, rel=1e-12)
    else:
        assert e["signal"] < 1e-20 and e["blur"] < 1e-20
        assert e["prealiasing_in_samples"] == pytest.approx(0.5, rel=1e-12)
        assert e["prealiasing"] == pytest.approx(0.5 * base**2, rel=1e-4)
        assert e["total_error"] == pytest.approx(total_g, rel=1e-4)
    assert e["postaliasing"] == pytest.approx(total_g - 0.5 * base**2, rel=1e-4)


def test_zone_plate_parts_add_up_and_prealiasing_grows_with_frequency():
    pre = []
    for rf in (1.0, 2.0, 3.0):
        r = A.zone_plate_aliasing(
            relative_frequency=rf, filter_name="mitchell", sample_grid=(64, 64), output_grid=(256, 256)
        )
        e = r.energies
        assert e["prealiasing"] + e["postaliasing"] + e["blur"] + e["cross"] == pytest.approx(
            e["total_error"], rel=1e-10
        )
        np.testing.assert_allclose(
            r.images["reconstruction"] - r.images["reference"],
            r.images["prealiasing"] + r.images["postaliasing"] + r.images["blur"],
            atol=1e-12,
        )
        assert e["prealiasing_in_samples"] > 0 and e["signal_above_nyquist"] > 0
        pre.append(e["prealiasing"])
    assert pre[0] < pre[1] < pre[2]
    below = A.zone_plate_aliasing(
        relative_frequency=0.3, filter_name="mitchell", sample_grid=(64, 64), output_grid=(256, 256)
    ).energies
    assert below["prealiasing"] < 0.1 * pre[0]  # only the kinks of the periodic seam alias


def test_sinc_has_less_postaliasing_than_box_and_tent():
    post = {}
    for name, params in [("kaiser_sinc", {"half_width": 15.0}), ("box", {}), ("tent", {}), ("mitchell", {})]:
        post[name] = A.zone_plate_aliasing(relative_frequency=2.0, filter_name=name, filter_params=params).energies[
            "postaliasing"
        ]
    assert post["kaiser_sinc"] < post["tent"] < post["box"]
    assert post["kaiser_sinc"] < post["mitchell"]


def test_aliasing_errors_and_limits():
    with pytest.raises(InputError) as e:
        A.zone_plate_aliasing(sample_grid=(128, 128), output_grid=(500, 500), relative_frequency=1.0)
    assert e.value.field == "output_grid"
    with pytest.raises(LimitError):
        A.zone_plate_aliasing(relative_frequency=1.0, limits=Limits(max_analysis_pixels=1000))
    with pytest.raises(InputError) as e:
        A.zone_plate_aliasing(relative_frequency=1.0, filter_name="mitchell", filter_params={"C": -3})
    assert e.value.field == "filter.params.C"
    with pytest.raises(InputError):
        A.zone_plate_aliasing(k=0.01, relative_frequency=1.0)
    png = aliasing_figure_png(A.zone_plate_aliasing(relative_frequency=2.0, sample_grid=(32, 32), output_grid=(64, 64)))
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
