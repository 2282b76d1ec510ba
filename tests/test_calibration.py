"""Calibration of the per-photosite std_error on discontinuous integrands (slanted edge, checkerboard).

The promise: |estimate − exact| ≤ k·std_error as often as Student's t with the reported degrees of freedom
says.  Exact answers come from tests/exact.py (polygon clipping, square-by-square overlaps), not from the
engine's closed forms.

Tolerance: each case pools P photosite-runs (about 60–70 edge photosites × 8 seeds, or 144 checkerboard
photosites × 4 seeds, ≈ 500–600).  Neighbouring photosites share their pooled variance, so the indicators
are positively correlated; taking P_eff ≈ P/2 ≈ 250 independent trials, the binomial standard deviation
of a coverage near 0.93 is sqrt(0.93·0.07/250) ≈ 0.016, and ±0.05 is three of them.  At ±4·std_error the
promise is ≈ 0.995, where the same count resolves sqrt(0.005/250) ≈ 0.0045: we allow 0.03 below it
(the t model's tails are an approximation for two-level integrands; see benchmarks/CALIBRATION.md).
Before the pooled error model, ±2·std_error covered 0.46–0.76 of the edge photosites (promise 0.861).
"""

import math

import numpy as np
import pytest
from exact import checkerboard_box_mean, half_plane_box_fraction, pixel_boxes
from scipy import stats

from service import app as engine
from service.engine.integrator import integrate, integrate_function
from service.engine.photosites import BoxAperture, PointPhotosites
from service.engine.pooling import grid_neighbour_sum, neighbour_sum_for
from service.engine.samplers import SAMPLER_NAMES, make_sampler
from service.engine.scenes import SlantedEdge

RANDOMISED = [n for n in SAMPLER_NAMES if n != "grid"]
PITCH = 5e-6


def _edge_case(rows=64, columns=16):
    angle, contrast, centre = 5.0, 0.5, (3e-7, -2e-7)
    scene = {
        "kind": "slanted_edge",
        "angle_deg": angle,
        "contrast": contrast,
        "mean_radiance": 1.0,
        "center_m": list(centre),
    }
    a = math.radians(angle)
    x0, x1, y0, y1 = pixel_boxes(rows, columns, PITCH)
    f = half_plane_box_fraction(math.cos(a), -math.sin(a), *centre, x0, x1, y0, y1)
    low, high = 1.0 - contrast, 1.0 + contrast
    return scene, rows, columns, (low + (high - low) * f).reshape(rows, columns), low, high


def _checker_case(rows=12, columns=12):
    square, low, high = 3.7e-6, 0.25, 4.0
    scene = {"kind": "checkerboard", "square_m": square, "low": low, "high": high}
    x0, x1, y0, y1 = pixel_boxes(rows, columns, PITCH)
    exact = checkerboard_box_mean(square, low, high, x0, x1, y0, y1).reshape(rows, columns)
    return scene, rows, columns, exact, low, high


def _coverage(case, sampler, spp, seeds):
    scene, rows, columns, exact, low, high = case
    tol = 1e-9 * (high - low)
    hits2, hits4, prom2, prom4 = [], [], [], []
    for seed in seeds:
        r = engine.capture(
            {
                "scene": scene,
                "sensor": {"kind": "ccd", "rows": rows, "columns": columns, "pitch_m": PITCH, "fill_factor": 1},
                "sampling": {"sampler": sampler, "samples_per_pixel": spp, "seed": seed, "method": "monte_carlo"},
                "output_quantity": "filtered_radiance",
            }
        )
        edge = (exact > low + tol) & (exact < high - tol)  # photosites the discontinuity crosses
        err, se = np.abs(r.mean - exact)[edge], r.std_error[edge]
        # an estimate strictly between the two levels came from samples that varied: its error is never 0
        varied = (r.mean > low + tol) & (r.mean < high - tol)
        assert np.all(r.std_error[varied] > 0), f"{np.sum(r.std_error[varied] == 0)} varied photosites with se 0"
        dof = r.plan["error_degrees_of_freedom"]
        assert dof is not None and dof["min"] >= r.plan["replicates"] - 1 - 1e-9
        nu = r.std_error_dof[edge]
        hits2.append(err <= 2 * se)
        hits4.append(err <= 4 * se)
        prom2.append(2 * stats.t.cdf(2.0, nu) - 1)
        prom4.append(2 * stats.t.cdf(4.0, nu) - 1)
    return tuple(float(np.mean(np.concatenate(v))) for v in (hits2, prom2, hits4, prom4))


@pytest.mark.parametrize("spp", [16, 64])
@pytest.mark.parametrize("sampler", RANDOMISED)
@pytest.mark.parametrize("kind", ["slanted_edge", "checkerboard"])
def test_std_error_is_calibrated_on_discontinuities(kind, sampler, spp):
    case = _edge_case() if kind == "slanted_edge" else _checker_case()
    seeds = range(8) if kind == "slanted_edge" else range(4)
    cov2, prom2, cov4, prom4 = _coverage(case, sampler, spp, seeds)
    assert cov2 == pytest.approx(prom2, abs=0.05), (cov2, prom2)
    assert cov4 >= prom4 - 0.03, (cov4, prom4)


def test_the_reproduction_in_the_issue_has_no_false_zeros():
    """256 × 32 photosites, sobol, 16 spp, seed 1: 121 of 279 edge photosites had std_error 0 and an error."""
    scene, rows, columns, exact, low, high = _edge_case(256, 32)
    r = engine.capture(
        {
            "scene": scene,
            "sensor": {"kind": "ccd", "rows": rows, "columns": columns, "pitch_m": PITCH, "fill_factor": 1},
            "sampling": {"sampler": "sobol", "samples_per_pixel": 16, "seed": 1, "method": "monte_carlo"},
            "output_quantity": "filtered_radiance",
        }
    )
    edge = (exact > low) & (exact < high)
    assert edge.sum() == 279
    wrong = edge & (r.std_error == 0) & (np.abs(r.mean - exact) > 1e-12)
    assert wrong.sum() == 0


@pytest.mark.parametrize("sampler", RANDOMISED)
def test_varying_samples_never_give_a_zero_error(sampler):
    """Engine level, recording every sample: wherever a photosite's samples differ, std_error > 0 — also where
    every replicate agrees exactly (a vertical edge on the strata boundary x = ½ splits each replicate's 2 × 2
    strata the same way) and where the whole neighbourhood agrees."""
    rows, columns, spp = 8, 8, 16
    seen = np.zeros((rows * columns, 2))
    seen[:, 0], seen[:, 1] = np.inf, -np.inf

    def integrand(idx, u):
        col = idx % columns
        # column 3: a vertical edge at u = 1/2; column 5: a sliver at u > 0.97; elsewhere constant
        v = np.where((col == 3)[:, None, None], (u[..., 0] >= 0.5) * 1.0, 0.0)
        v = np.where((col == 5)[:, None, None], (u[..., 0] >= 0.97) * 1.0, v)
        seen[idx, 0] = np.minimum(seen[idx, 0], v.min(axis=(1, 2)))
        seen[idx, 1] = np.maximum(seen[idx, 1], v.max(axis=(1, 2)))
        return v

    s = make_sampler(sampler)
    est = integrate_function(
        integrand,
        rows * columns,
        s,
        spp,
        s.default_replicates(spp),
        2,
        seed=4,
        neighbour_sum=grid_neighbour_sum(rows, columns),
    )
    varied = seen[:, 1] > seen[:, 0]
    assert varied.any()
    assert np.all(est.std_error[varied] > 0)
    assert np.all(np.isfinite(est.dof[varied]))


@pytest.mark.parametrize("spp", [16, 64])
@pytest.mark.parametrize("sampler", RANDOMISED)
def test_std_error_is_calibrated_on_a_mosaic_with_classes(sampler, spp):
    """A hexagonal point set of box apertures with three randomly assigned classes (pooling over the 19
    nearest same-class sites, a k-d tree), a near-horizontal edge (80°); exact answers by polygon clipping."""
    i, j = np.meshgrid(np.arange(40), np.arange(24))
    x = ((i + 0.5 * (j % 2)) * PITCH - 20 * PITCH).ravel()
    y = (j * PITCH * math.sqrt(3) / 2 - 10 * PITCH).ravel()
    cls = np.random.default_rng(0).integers(0, 3, x.size)
    sites = PointPhotosites(x, y, BoxAperture(PITCH, PITCH), cls)
    a, centre, low, high = math.radians(80.0), (3e-7, -2e-7), 0.5, 1.5
    h = PITCH / 2
    exact = low + (high - low) * half_plane_box_fraction(math.cos(a), -math.sin(a), *centre, x - h, x + h, y - h, y + h)
    edge = (exact > low + 1e-9) & (exact < high - 1e-9)
    scene = SlantedEdge(angle_deg=80.0, contrast=0.5, center_m=centre)
    pool = neighbour_sum_for(sites)
    s = make_sampler(sampler)
    hits, promised = [], []
    for seed in range(8):
        e = integrate(scene, sites, s, spp, s.default_replicates(spp), seed, neighbour_sum=pool)
        hits.append(np.abs(e.mean - exact)[edge] <= 2 * e.std_error[edge])
        promised.append(2 * stats.t.cdf(2.0, e.dof[edge]) - 1)
    cov, prom = np.mean(np.concatenate(hits)), np.mean(np.concatenate(promised))
    assert cov == pytest.approx(prom, abs=0.05), (cov, prom)


@pytest.mark.parametrize("sampler", ["sobol", "jittered", "random"])
def test_adaptive_sampling_no_longer_stops_on_false_zeros(sampler):
    """target_rel_error stops a photosite once std_error ≤ target·|mean|; where std_error was a false 0 (an
    edge every replicate split the same way) it stopped after the first round with its error.  A stopped
    photosite should then be within ±2·target·|mean| about as often as ±2 std_error covers (≈ 0.93), less
    the optional-stopping bias (stopping where the estimate happens to be low); before: 0.75–0.82."""
    scene, rows, columns, exact, low, high = _edge_case()
    edge = (exact > low + 1e-9) & (exact < high - 1e-9)
    target, within = 0.01, []
    for seed in range(3):
        r = engine.capture(
            {
                "scene": scene,
                "sensor": {"kind": "ccd", "rows": rows, "columns": columns, "pitch_m": PITCH},
                "sampling": {
                    "sampler": sampler,
                    "samples_per_pixel": 16,
                    "seed": seed,
                    "method": "monte_carlo",
                    "target_rel_error": target,
                    "max_samples_per_pixel": 1024,
                },
            }
        )
        within.append(np.abs(r.mean - exact)[edge] <= 2 * target * exact[edge])
    assert np.mean(np.concatenate(within)) > 0.86
