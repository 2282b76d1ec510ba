"""Poisson-disk generators (service.engine.poisson): minimum distance, maximality, density, blue noise."""

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from service.engine.analysis import power_spectrum
from service.engine.errors import InputError
from service.engine.poisson import PACKING_FRACTION, poisson_disk_points

RSA_JAMMING = 0.547069  # random sequential adsorption of disks (Hinrichsen, Feder & Jøssang 1986)

CASES = [("cells", 3000), ("parallel", 3000), ("bridson", 1200), ("dart", 600)]


def _tree(res):
    return cKDTree(res.points, boxsize=1.0) if res.periodic else cKDTree(res.points)


def _probe_gaps(res, step):
    g = np.arange(step / 2, 1.0, step)
    X, Y = np.meshgrid(g, g)
    d, _ = _tree(res).query(np.stack([X.ravel(), Y.ravel()], -1))
    return d


@pytest.mark.parametrize("periodic", [True, False])
@pytest.mark.parametrize("method,count", CASES)
def test_minimum_distance_holds_everywhere(method, count, periodic):
    res = poisson_disk_points(count=count, seed=3, method=method, periodic=periodic)
    p = res.points
    assert p.min() >= 0.0 and p.max() < 1.0
    d, _ = _tree(res).query(p, k=2)
    assert d[:, 1].min() >= res.radius * (1 - 1e-12)
    # the radius is tight: some pair is within a few per cent of it
    assert d[:, 1].min() < 1.05 * res.radius


@pytest.mark.parametrize("periodic", [True, False])
def test_parallel_is_maximal(periodic):
    res = poisson_disk_points(count=3000, seed=8, method="parallel", periodic=periodic)
    assert res.maximal
    gaps = _probe_gaps(res, res.radius / 8)
    assert gaps.max() < res.radius  # no probe point could take another sample
    # … and a finer probe around the worst spot agrees
    assert gaps.max() > 0.9 * res.radius


@pytest.mark.parametrize("method", ["cells", "bridson", "dart"])
def test_bridson_and_dart_leave_no_empty_disk_of_radius_2r(method):
    res = poisson_disk_points(count=1200, seed=2, method=method)
    gaps = _probe_gaps(res, res.radius / 6)
    assert gaps.max() < 2 * res.radius
    assert np.mean(gaps >= res.radius) < 0.02  # nearly maximal: under 2 % of the square is uncovered


def test_density_close_to_the_jamming_limit():
    # maximal Poisson-disk sets pack disks of radius r/2 to θ ≈ 0.55 (RSA jamming 0.547), about
    # 0.6 of the hexagonal packing π/(2√3) = 0.907; Bridson's sets are sparser
    res = poisson_disk_points(radius=0.01, seed=1, method="parallel")
    theta = res.count * math.pi * res.radius**2 / 4
    assert theta == pytest.approx(RSA_JAMMING, abs=0.025)
    assert theta / (math.pi / (2 * math.sqrt(3))) == pytest.approx(0.61, abs=0.03)
    b = poisson_disk_points(radius=0.015, seed=1, method="bridson")
    tb = b.count * math.pi * b.radius**2 / 4
    assert 0.44 < tb < theta


@pytest.mark.parametrize("method,count", CASES)
def test_count_is_a_target(method, count):
    res = poisson_disk_points(count=count, seed=4, method=method)
    assert res.count == pytest.approx(count, rel=0.08)
    assert res.radius == pytest.approx(math.sqrt(4 * PACKING_FRACTION[method] / (math.pi * count)))


def test_blue_noise_spectrum_has_a_ring_and_little_low_frequency_power():
    res = poisson_disk_points(count=2500, seed=6, method="bridson")
    s = power_spectrum(res.points, f_max=100)
    k, P = s.frequencies[1:], s.radial_mean[1:]
    smooth = np.convolve(P, np.ones(5) / 5, mode="same")
    f_ring = k[np.argmax(smooth)]
    assert 0.8 / res.radius < f_ring < 1.3 / res.radius  # the ring sits near 1/r
    low = P[k < 0.5 * f_ring]
    assert low.mean() < 0.2
    assert smooth.max() > 1.2  # a peaked ring, not white noise
    par = poisson_disk_points(count=2500, seed=6)
    pp = power_spectrum(par.points, f_max=100).radial_mean[1:]
    assert pp[k < 0.5 * f_ring].mean() < 0.2
    # control: a uniform random set of the same size is white everywhere (so the test can fail)
    rnd = np.random.default_rng(0).random((res.count, 2))
    r = power_spectrum(rnd, f_max=100).radial_mean[1:]
    assert r[k < 0.5 * f_ring].mean() > 0.7


def test_seeds_determinism_and_errors():
    a = poisson_disk_points(count=500, seed=1)
    b = poisson_disk_points(count=500, seed=1)
    c = poisson_disk_points(count=500, seed=2)
    np.testing.assert_array_equal(a.points, b.points)
    assert not np.array_equal(a.points[:10], c.points[:10])
    with pytest.raises(InputError) as e:
        poisson_disk_points(count=500, method="voronoi")
    assert e.value.field == "method"
    with pytest.raises(InputError) as e:
        poisson_disk_points(radius=0.5)
    assert e.value.field == "radius"
    with pytest.raises(InputError):
        poisson_disk_points(count=100, radius=0.01)


def test_cells_method_has_no_spectral_spikes_unlike_fixed_phase_order():
    """Beyond the ring a Poisson-disk periodogram is close to white: bins are roughly exponential, so the
    largest of n bins is about ln(n) × their mean.  Random cell order ("cells") stays near that; the fixed
    3 × 3 phase order of "parallel" leaves isolated spikes many times higher."""
    from service.engine.limits import Limits

    def peak_ratio(method):
        res = poisson_disk_points(count=6000, seed=3, method=method)
        F = int(2.2 / res.radius)
        s = power_spectrum(res.points, f_max=F, limits=Limits(max_spectrum_terms=2**34))
        fx, fy = np.meshgrid(np.arange(-F, F + 1), np.arange(-F, F + 1))
        far = np.asarray(s.image)[(np.hypot(fx, fy) > 1.4 / res.radius) & (np.hypot(fx, fy) <= F)]
        return far.max() / far.mean() / math.log(far.size)

    assert peak_ratio("cells") < 2.0
    assert peak_ratio("parallel") > 4.0
