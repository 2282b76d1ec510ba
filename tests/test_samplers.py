"""Sampler properties: range, determinism, tiling independence, stratification."""

import math

import numpy as np
import pytest

from service.engine.samplers import BLOCK, SAMPLER_NAMES, block_draw, grid_factors, make_sampler, periodic_poisson_disk


@pytest.mark.parametrize("name", SAMPLER_NAMES)
@pytest.mark.parametrize("m,r", [(1, 1), (16, 4), (9, 2), (7, 3)])
def test_range_shape_and_determinism(name, m, r):
    s = make_sampler(name)
    a = s.samples(0, 2 * BLOCK + 5, m, r, 2, 11)
    b = s.samples(0, 2 * BLOCK + 5, m, r, 2, 11)
    assert a.shape == (2 * BLOCK + 5, r, m, 2)
    assert a.min() >= 0.0 and a.max() < 1.0
    assert np.array_equal(a, b)


@pytest.mark.parametrize("name", [n for n in SAMPLER_NAMES if n != "grid"])
def test_tiles_anywhere_give_the_same_samples(name):
    s = make_sampler(name)
    whole = s.samples(0, 3 * BLOCK, 8, 2, 2, 5)
    tail = s.samples(BLOCK, 2 * BLOCK, 8, 2, 2, 5)
    assert np.array_equal(whole[BLOCK:], tail)
    other_seed = s.samples(0, BLOCK, 8, 2, 2, 6)
    assert not np.array_equal(whole[:BLOCK], other_seed)


@pytest.mark.parametrize("kind", ["random", "uint32"])
def test_block_draw_anywhere_equals_the_whole_blocks_draw(kind):
    # tiles may start inside a block (the stream jumps ahead) and draw a sub-range of replicates (rows)
    whole = block_draw(0, 2100, (4, 3, 1), 5, 2, kind)
    np.testing.assert_array_equal(block_draw(3, 10, (4, 3, 1), 5, 2, kind), whole[3:13])
    np.testing.assert_array_equal(block_draw(1020, 9, (4, 3, 1), 5, 2, kind), whole[1020:1029])
    np.testing.assert_array_equal(block_draw(2047, 3, (4, 3, 1), 5, 2, kind, rows=(1, 3)), whole[2047:2050, 1:3])
    with pytest.raises(ValueError):
        block_draw(0, 1, (4, 3, 1), 5, 2, kind, rows=(3, 5))


@pytest.mark.parametrize("m", [16, 12, 5])
def test_jittered_one_point_per_stratum(m):
    u = make_sampler("jittered").samples(0, 64, m, 2, 2, 1)
    nx, ny = grid_factors(m)
    cell = (np.floor(u[..., 0] * nx) + nx * np.floor(u[..., 1] * ny)).astype(int)
    assert np.all(np.sort(cell, axis=-1) == np.arange(m))


def test_grid_is_cell_centres_and_replicates_partition_it():
    u = make_sampler("grid").samples(0, 3, 4, 4, 2, 0)  # 16 samples, 4 interleaved sub-grids
    pts = u[0].reshape(-1, 2)
    expect = {((i + 0.5) / 4, (j + 0.5) / 4) for i in range(4) for j in range(4)}
    assert {tuple(p) for p in pts} == expect
    for rep in u[0]:  # each sub-grid is spread over the whole square
        assert rep[:, 0].max() - rep[:, 0].min() >= 0.5


def test_sobol_digital_shift_keeps_elementary_intervals():
    m = 16
    u = make_sampler("sobol").samples(0, 50, m, 3, 2, 4)
    for d in range(2):
        cells = np.floor(u[..., d] * m).astype(int)
        assert np.all(np.sort(cells, axis=-1) == np.arange(m))
    # 2-D (0, 4, 2)-net: every 4 × 4 elementary box holds one point
    cells = np.floor(u[..., 0] * 4) * 4 + np.floor(u[..., 1] * 4)
    assert np.all(np.sort(cells, axis=-1) == np.arange(m))


def test_poisson_disk_pattern_has_toroidal_minimum_distance():
    m = 64
    p = periodic_poisson_disk(m, 3)
    d = np.abs(p[:, None, :] - p[None, :, :])
    d = np.minimum(d, 1 - d)
    dist = np.sqrt((d**2).sum(-1)) + np.eye(m) * 10
    r_hex = math.sqrt(2 / (math.sqrt(3) * m))
    assert dist.min() >= 0.5 * r_hex  # dart throwing keeps points apart
    shifted = make_sampler("poisson_disk").samples(0, 4, m, 2, 2, 3)
    q = shifted[0, 0]
    d = np.abs(q[:, None, :] - q[None, :, :])
    d = np.minimum(d, 1 - d)
    assert (np.sqrt((d**2).sum(-1)) + np.eye(m) * 10).min() == pytest.approx(dist.min())


def test_unknown_sampler():
    with pytest.raises(ValueError, match="unknown sampler"):
        make_sampler("halton2")


def test_extra_dimensions_are_stratified():
    u = make_sampler("jittered").samples(0, 8, 8, 2, 4, 0)
    for d in (2, 3):
        cells = np.floor(u[..., d] * 8).astype(int)
        assert np.all(np.sort(cells, axis=-1) == np.arange(8))
