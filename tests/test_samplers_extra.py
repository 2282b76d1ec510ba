"""The added samplers (halton, owen_sobol, multijittered): structure, uniformity, calibration."""

import numpy as np
import pytest
from exact import fresnel_box_mean_sin, pixel_boxes
from scipy import stats

from service.engine.integrator import integrate
from service.engine.photosites import BoxAperture, GridPhotosites
from service.engine.samplers import (
    grid_factors,
    laine_karras_permutation,
    make_sampler,
    nested_uniform_scramble,
    reverse_bits32,
)
from service.engine.scenes import ZonePlate


def test_reverse_bits_matches_string_reversal():
    rng = np.random.default_rng(0)
    x = rng.integers(0, 2**32, size=200, dtype=np.uint32)
    ref = np.array([int(format(int(v), "032b")[::-1], 2) for v in x], dtype=np.uint32)
    np.testing.assert_array_equal(reverse_bits32(x), ref)
    assert reverse_bits32(np.array([1], dtype=np.uint32))[0] == 2**31


def _common_prefix(a, b):
    d = np.bitwise_xor(a, b).astype(np.uint64)
    out = np.full(d.shape, 32)
    nz = d > 0
    out[nz] = 31 - np.floor(np.log2(d[nz].astype(np.float64))).astype(int)
    return out


def test_hash_scramble_is_a_nested_permutation():
    # Owen scrambling permutes the children of every elementary interval: two fractions with
    # their leading j bits in common keep exactly j common leading bits (and values stay distinct)
    rng = np.random.default_rng(1)
    seed = np.uint32(0x1234567)
    x = rng.integers(0, 2**32, size=5000, dtype=np.uint32)
    j = rng.integers(0, 32, size=5000)
    flip = (np.uint64(1) << (31 - j).astype(np.uint64)).astype(np.uint32)
    low = rng.integers(0, 2**32, size=5000, dtype=np.uint64) & (
        (np.uint64(1) << (31 - j).astype(np.uint64)) - np.uint64(1)
    )
    y = (x ^ flip) ^ low.astype(np.uint32)
    sx, sy = nested_uniform_scramble(x, seed), nested_uniform_scramble(y, seed)
    np.testing.assert_array_equal(_common_prefix(sx, sy), _common_prefix(x, y))
    # a bijection on 16-bit prefixes
    v = np.arange(2**16, dtype=np.uint32) << np.uint32(16)
    assert np.unique(nested_uniform_scramble(v, seed) >> np.uint32(16)).size == 2**16
    # and each output bit is a fair coin over seeds
    seeds = rng.integers(0, 2**32, size=4000, dtype=np.uint32)
    out = nested_uniform_scramble(np.full(4000, 0x9E3779B9, dtype=np.uint32), seeds)
    bits = (out[:, None] >> np.arange(32, dtype=np.uint32)) & np.uint32(1)
    assert np.all(np.abs(bits.mean(axis=0) - 0.5) < 0.05)
    assert laine_karras_permutation(np.uint32(5), np.uint32(0)).dtype == np.uint32


def test_owen_sobol_keeps_the_net_and_differs_per_replicate():
    m = 16
    u = make_sampler("owen_sobol").samples(0, 64, m, 4, 2, 7)
    for d in range(2):
        cells = np.floor(u[..., d] * m).astype(int)
        assert np.all(np.sort(cells, axis=-1) == np.arange(m))
    cells = np.floor(u[..., 0] * 4) * 4 + np.floor(u[..., 1] * 4)  # (0, 4, 2)-net
    assert np.all(np.sort(cells, axis=-1) == np.arange(m))
    # replicates are different nets, not digital shifts of one net (the XOR of paired points varies)
    a = np.floor(u[0, 0] * 2**32).astype(np.uint64)
    b = np.floor(u[0, 1] * 2**32).astype(np.uint64)
    order_a, order_b = np.argsort(a[:, 0]), np.argsort(b[:, 0])
    assert np.unique(a[order_a, 0] ^ b[order_b, 0]).size > 1


@pytest.mark.parametrize("name", ["halton", "owen_sobol"])
def test_every_point_is_uniform(name):
    u = make_sampler(name).samples(0, 4000, 8, 2, 3, 5)
    for d in range(3):
        for idx in (0, 5):  # a fixed point of the pattern, across photosites
            assert stats.kstest(u[:, 1, idx, d], "uniform").pvalue > 1e-3


def test_multijittered_points_are_uniform_on_their_cells():
    # stratified like jittered: point s is uniform on cell (s mod n_x, s div n_x), which makes the
    # estimator unbiased; padded dimensions are uniform on [0, 1)
    m, (nx, ny) = 12, grid_factors(12)
    u = make_sampler("multijittered").samples(0, 4000, m, 2, 3, 5)
    for idx in (0, 7):
        assert np.all(np.floor(u[:, 0, idx, 0] * nx) == idx % nx)
        assert np.all(np.floor(u[:, 0, idx, 1] * ny) == idx // nx)
        assert stats.kstest(np.mod(u[:, 0, idx, 0] * nx, 1.0), "uniform").pvalue > 1e-3
        assert stats.kstest(np.mod(u[:, 0, idx, 1] * ny, 1.0), "uniform").pvalue > 1e-3
        assert stats.kstest(u[:, 0, idx, 2], "uniform").pvalue > 1e-3
    # the two coordinates of a point are independent within the cell
    fx, fy = np.mod(u[:, 0, 3, 0] * nx, 1.0), np.mod(u[:, 0, 3, 1] * ny, 1.0)
    assert abs(np.corrcoef(fx, fy)[0, 1]) < 0.06


def test_halton_replicates_are_toroidal_shifts_of_one_base_set():
    u = make_sampler("halton").samples(0, 3, 10, 2, 2, 4)
    diff = np.mod(u[:, 1] - u[:, 0], 1.0)
    np.testing.assert_allclose(diff, diff[:, :1, :] + 0 * diff, atol=1e-12)
    assert not np.allclose(u[0, 0], u[1, 0])


@pytest.mark.parametrize("m", [16, 12, 7])
def test_multijittered_is_jittered_and_n_rooks(m):
    u = make_sampler("multijittered").samples(0, 50, m, 3, 2, 2)
    nx, ny = grid_factors(m)
    cell = (np.floor(u[..., 0] * nx) + nx * np.floor(u[..., 1] * ny)).astype(int)
    assert np.all(np.sort(cell, axis=-1) == np.arange(m))
    for d in range(2):
        assert np.all(np.sort(np.floor(u[..., d] * m).astype(int), axis=-1) == np.arange(m))


def _z(name, spp, seeds, k=3e9, n=48, p=5e-6):
    x0, x1, y0, y1 = pixel_boxes(n, n, p)
    exact = fresnel_box_mean_sin(k, x0, x1, y0, y1).reshape(-1)
    sites = GridPhotosites(n, n, p, p, BoxAperture(p, p))
    zs = []
    for seed in seeds:
        e = integrate(ZonePlate(k=k), sites, make_sampler(name), spp, 4, seed)
        zs.append(np.abs(e.mean - exact) / e.std_error)
    return np.concatenate(zs)


def test_owen_sobol_error_tails_follow_student_t_better_than_digital_shift():
    # aliased zone plate, 4 replicates: t with 3 dof promises 1.54 % beyond 5 standard errors
    promised = 2 * stats.t.sf(5.0, 3)
    owen = np.mean(_z("owen_sobol", 64, range(4)) > 5)
    shift = np.mean(_z("sobol", 64, range(4)) > 5)
    assert abs(owen - promised) < 0.006
    assert shift > owen + 0.008  # the digitally shifted net has the heavier tails (about 3.5 %)


def test_owen_sobol_converges_faster_than_one_over_n_on_a_smooth_integrand():
    k, n, p = 3e8, 24, 5e-6
    x0, x1, y0, y1 = pixel_boxes(n, n, p)
    exact = fresnel_box_mean_sin(k, x0, x1, y0, y1).reshape(-1)
    sites = GridPhotosites(n, n, p, p, BoxAperture(p, p))
    ns = [16, 64, 256]
    rms = []
    for spp in ns:
        e2 = [
            np.mean((integrate(ZonePlate(k=k), sites, make_sampler("owen_sobol"), spp, 4, s).mean - exact) ** 2)
            for s in range(3)
        ]
        rms.append(np.sqrt(np.mean(e2)))
    assert np.polyfit(np.log(ns), np.log(rms), 1)[0] < -1.1
