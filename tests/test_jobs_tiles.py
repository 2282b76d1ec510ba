"""The same bytes in every configuration: a capture integrated in one piece by the engine, in ranges of
tiles in this process (1 or 2 threads, ranges of 1 or 3 tiles, ranges completed out of order), and as
Dask tasks on the session's LocalCluster of 2 worker processes."""

from __future__ import annotations

import copy
import random

import numpy as np
import pytest

from service.app.capture import capture
from service.app.codecs import encode
from service.app.display import display
from service.app.integration import integrator_override
from service.app.jobs import Cancelled, CancelToken, TiledIntegrator, local_map
from service.engine.integrator import tile_photosites
from service.engine.kernels import warm_up
from service.engine.limits import Limits

LIMITS = Limits(tile_samples=4096)  # the smallest tiles (one sampler block, 1024 photosites): many ranges

#: a diffraction-limited thin lens: the numpy path (the compiled kernel has no PSF), tile by tile
LENS = {
    "scene": {"kind": "slanted_edge", "angle_deg": 5, "contrast": 0.6, "mean_radiance": 0.01},
    "sensor": {"kind": "ccd", "rows": 80, "columns": 72, "pitch_m": 5e-6, "fill_factor": 0.8},
    "optics": {
        "kind": "thin_lens",
        "focal_length_m": 0.01,
        "f_number": 2.8,
        "scene_distance_m": 1.0,
        "diffraction": True,
    },
    "exposure_s": 0.01,
    "sampling": {"sampler": "sobol", "samples_per_pixel": 32, "seed": 7, "method": "monte_carlo"},
    "output_quantity": "dn",
}
#: contact imaging of a zone plate: the compiled area kernel applies (whole for the synchronous capture, range
#: by range for the tiled one); 3 × 1024-photosite blocks and a partial one
CONTACT = {
    "scene": {"kind": "zone_plate", "k": 3e9, "amplitude": 1, "offset": 0.5},
    "sensor": {"kind": "ccd", "rows": 50, "columns": 70, "pitch_m": 5e-6},
    "sampling": {"sampler": "multijittered", "samples_per_pixel": 16, "seed": 5, "method": "monte_carlo"},
    "output_quantity": "filtered_radiance",
}
EXACT = copy.deepcopy(LENS)
EXACT.pop("optics")
EXACT["scene"] = {"kind": "uniform", "radiance": 0.01}
EXACT["sampling"] = {"seed": 3}
DISPLAY = {
    "image": {"values": [[0, 128, 30], [255, 64, 90]], "dtype": "uint8", "encoding": "srgb"},
    "display": {"kind": "crt", "mask": "shadow_mask"},
    "oversampling": 6,
    "sampling": {"samples_per_pixel": 16, "seed": 2},
}


def shuffled(mapper, seed=0):
    """A mapper returning the ranges in a random order (as Dask may)."""

    def m(work, ranges):
        out = list(mapper(work, ranges))
        random.Random(seed).shuffle(out)
        return iter(out)

    return m


def _bytes(run, request, integrator=None):
    if integrator is None:
        return [encode(run(request, LIMITS), f) for f in ("exr", "png")]
    with integrator_override(integrator):
        out = [encode(run(request, LIMITS), f) for f in ("exr", "png")]
    assert integrator.used
    return out


@pytest.mark.parametrize(
    ("run", "request_"),
    [(capture, LENS), (capture, EXACT), (display, DISPLAY), (capture, CONTACT)],
    ids=["lens_dn", "exact", "display", "contact_compiled"],
)
def test_same_bytes_under_any_tiling(run, request_, dask_cluster):
    from service.app.jobs.cluster import Cluster, dask_mapper

    warm_up()  # the compiled kernel loaded (while it loads, ranges take the numpy path: same bytes, not compiled)
    reference = _bytes(run, request_)
    configurations = {
        "1 tile per range, 1 thread": TiledIntegrator(local_map(), exclusive=True),
        "3 tiles per range, 2 threads": TiledIntegrator(local_map(workers=2), tiles_per_range=3, exclusive=True),
        "out of order": TiledIntegrator(shuffled(local_map(), 1), tiles_per_range=2, exclusive=True),
    }
    for name, integ in configurations.items():
        assert _bytes(run, request_, integ) == reference, name
        assert (integ.compiled_ranges == integ.ranges) == (request_ is CONTACT), name
        assert integ.compiled_ranges == 0 or request_ is CONTACT, name
    cluster = Cluster(dask_cluster.scheduler_address)
    try:
        integ = TiledIntegrator(dask_mapper(cluster, CancelToken(), in_flight=4), tiles_per_range=2, exclusive=True)
        assert _bytes(run, request_, integ) == reference, "Dask, 2 worker processes"
        assert (integ.compiled_ranges == integ.ranges > 1) == (request_ is CONTACT), "compiled on the workers"
    finally:
        cluster.close()


def test_tiles_report_progress_and_stop_when_cancelled():
    seen = []
    token = CancelToken()

    def progress(done, tiles, samples):
        seen.append((done, tiles, samples))
        if done >= 3:
            token.cancel("stop here")

    big = copy.deepcopy(LENS)
    big["sensor"].update(rows=128, columns=96)
    with pytest.raises(Cancelled, match="stop here"):
        with integrator_override(TiledIntegrator(local_map(token), progress=progress, exclusive=True)):
            capture(big, LIMITS)
    tiles = seen[0][1]
    assert tiles > 3 and seen[0][0] == 0
    assert [d for d, _, _ in seen] == [0, 1, 2, 3]  # one range past the cancellation, no more
    assert seen[-1][2] == 3 * tile_photosites(32, 4096) * 32  # the samples of 3 tiles


def test_adaptive_requests_run_in_one_piece():
    adaptive = copy.deepcopy(LENS)
    adaptive["sampling"].update(target_rel_error=0.05, max_samples_per_pixel=128)
    integ = TiledIntegrator(local_map(), exclusive=True)
    with integrator_override(integ):
        mine = encode(capture(adaptive, LIMITS), "exr")
    assert not integ.used
    assert mine == encode(capture(adaptive, LIMITS), "exr")


@pytest.mark.parametrize("channels", [1, 3])
@pytest.mark.parametrize("tile_samples", [64, 4096])
def test_ranges_of_tiles_merge_to_the_integrators_estimate(channels, tile_samples):
    """integrate_tiles + estimate_from_moments against integrate_function: ranges in any order, photosites whose
    samples do not fit one tile (tile_samples 64 < 256 samples: split over steps of replicates), 3 channels."""
    from service.engine.integrator import estimate_from_moments, integrate_function, integrate_tiles
    from service.engine.pooling import GridNeighbourSum
    from service.engine.samplers import make_sampler

    rows, cols, n, R = 9, 7, 256, 8
    count = rows * cols

    def f(idx, u):
        v = np.sin(40 * u[..., 0] + idx[:, None, None] * 0.1) + u[..., 1] ** 2
        return v if channels == 1 else np.stack([v, 2 * v, v * v], axis=-1)

    sampler = make_sampler("owen_sobol")
    nsum = GridNeighbourSum(rows, cols)
    ref = integrate_function(f, count, sampler, n, R, 2, 11, channels, tile_samples, 1, neighbour_sum=nsum)
    tile = tile_photosites(n, tile_samples)
    bounds = list(range(0, count, 2 * tile)) + [count]
    parts = [integrate_tiles(f, sampler, a, b, n, R, 2, 11, channels, tile_samples) for a, b in zip(bounds, bounds[1:])]
    random.Random(3).shuffle(parts)
    est = estimate_from_moments(parts, count, n, R, channels, nsum)
    for name in ("mean", "std_error", "dof", "samples_used"):
        assert np.array_equal(getattr(est, name), getattr(ref, name)), name
    if tile > 1:  # (a one-photosite tile starts anywhere)
        with pytest.raises(ValueError, match="tile boundary"):
            integrate_tiles(f, sampler, 1, count, n, R, 2, 11, channels, tile_samples)
    with pytest.raises(ValueError, match="cover"):
        estimate_from_moments(parts[:-1], count, n, R, channels, nsum)


#: a Bayer RGGB sensor (class period 2 × 2: a halo of 4 rows) tall enough for several error bands
BAYER = {
    "scene": {"kind": "zone_plate", "k": 3e9, "amplitude": 0.004, "offset": 0.005},
    "sensor": {"preset": "imx363", "rows": 300, "columns": 40},
    "sampling": {"sampler": "jittered", "samples_per_pixel": 16, "seed": 11, "method": "monte_carlo"},
    "exposure_s": 0.01,
    "output_quantity": "dn",
}


def test_error_bands_on_the_workers_give_the_whole_images_bytes(dask_cluster):
    """The tiled job's error model on the workers, in bands of row blocks whose halos cross band boundaries
    (a Bayer grid: same-class neighbours two rows apart), gives the synchronous capture's bytes."""
    from service.app.jobs.cluster import Cluster, dask_mapper

    warm_up()
    reference = _bytes(capture, BAYER)
    cluster = Cluster(dask_cluster.scheduler_address)
    try:
        integ = TiledIntegrator(dask_mapper(cluster, CancelToken(), in_flight=4), tiles_per_range=1, exclusive=True)
        assert _bytes(capture, BAYER, integ) == reference
        assert integ.ranges > 4
    finally:
        cluster.close()


@pytest.mark.parametrize("channels", [1, 3])
@pytest.mark.parametrize("period", [(1, 1), (2, 2)])
def test_pooled_error_rows_is_the_whole_grids_error_model(channels, period):
    """pooled_error_rows over bands of row blocks (each from moments covering only the band and its halo)
    reproduces pooled_error over the whole grid bit for bit."""
    from service.engine.integrator import pooled_error, pooled_error_rows
    from service.engine.pooling import GridNeighbourSum

    rows, cols, R, m = 150, 23, 4, 2
    grid = GridNeighbourSum(rows, cols, period, block_rows=16)
    rng = np.random.default_rng(channels + 10 * period[0])
    shape = (rows * cols,) if channels == 1 else (rows * cols, channels)
    mean, m2, ssw = rng.random(shape), rng.random(shape) * 1e-3, rng.random(shape) * 1e-3
    m2[::17] = 0.0  # photosites whose replicates agreed
    k = np.full(rows * cols, R)
    _, se, dof = pooled_error(mean, m2, ssw, k, m, grid)
    h = grid.radius * grid.pr
    for r0, r1 in [(0, 16), (16, 64), (64, 144), (144, 150)]:
        h0, h1 = max(0, r0 - h), min(rows, r1 + h)
        sl = slice(h0 * cols, h1 * cols)
        se_b, dof_b = pooled_error_rows(mean[sl], m2[sl], ssw[sl], R, m, grid, r0, r1, h0)
        assert np.array_equal(se_b, se[r0 * cols : r1 * cols], equal_nan=True)
        assert np.array_equal(dof_b, dof[r0 * cols : r1 * cols], equal_nan=True)
    with pytest.raises(ValueError, match="do not cover the halo"):
        pooled_error_rows(mean[16 * cols :], m2[16 * cols :], ssw[16 * cols :], R, m, grid, 16, 64, 16)
