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


def _edge_case(rows=64, columns=16, angle=5.0, centre=(3e-7, -2e-7)):
    contrast = 0.5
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


def _checker_case(rows=12, columns=12, square=3.7e-6, phase=(0.0, 0.0)):
    low, high = 0.25, 4.0
    scene = {"kind": "checkerboard", "square_m": square, "low": low, "high": high, "phase_m": list(phase)}
    x0, x1, y0, y1 = pixel_boxes(rows, columns, PITCH)
    exact = checkerboard_box_mean(square, low, high, x0, x1, y0, y1, phase).reshape(rows, columns)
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


# ---------------------------------------------------------------- more scenes (issue 12: every test scene)
EDGES = {  # angle, a point on the edge (sub-photosite offsets), sensor
    "edge 2°": (2.0, (1.1e-6, -0.7e-6), 256, 32),
    "edge 12°": (12.0, (-1.7e-6, 0.9e-6), 64, 32),
    "edge 30°": (30.0, (0.4e-6, 2.3e-6), 32, 32),
    "edge 45°": (45.0, (2.1e-6, -1.3e-6), 32, 32),
}
CHECKERS = {"checker 5 µm offset": (5e-6, (1.3e-6, 0.7e-6)), "checker 11 µm offset": (11e-6, (2.0e-6, -3.1e-6))}


def _case(name):
    if name in EDGES:
        angle, centre, rows, columns = EDGES[name]
        return _edge_case(rows, columns, angle, centre)
    square, phase = CHECKERS[name]
    return _checker_case(24, 24, square, phase)


@pytest.mark.parametrize("sampler", ["random", "jittered", "sobol", "owen_sobol"])
@pytest.mark.parametrize("name", [*EDGES, *CHECKERS])
def test_std_error_is_calibrated_on_edges_at_several_angles_and_offset_checkerboards(name, sampler):
    cov2, prom2, cov4, prom4 = _coverage(_case(name), sampler, 16, range(4))
    assert cov2 == pytest.approx(prom2, abs=0.05), (cov2, prom2)
    assert cov4 >= prom4 - 0.03, (cov4, prom4)


@pytest.mark.slow
@pytest.mark.parametrize("spp", [16, 64, 256])
@pytest.mark.parametrize("sampler", RANDOMISED)
@pytest.mark.parametrize("name", [*EDGES, *CHECKERS])
def test_std_error_is_calibrated_on_every_scene_sampler_and_spp(name, sampler, spp):
    cov2, prom2, cov4, prom4 = _coverage(_case(name), sampler, spp, range(4))
    assert cov2 == pytest.approx(prom2, abs=0.05), (cov2, prom2)
    assert cov4 >= prom4 - 0.03, (cov4, prom4)


def _false_zeros(case, sampler, spp, seeds):
    scene, rows, columns, exact, low, high = case
    count = 0
    for seed in seeds:
        r = engine.capture(
            {
                "scene": scene,
                "sensor": {"kind": "ccd", "rows": rows, "columns": columns, "pitch_m": PITCH, "fill_factor": 1},
                "sampling": {"sampler": sampler, "samples_per_pixel": spp, "seed": seed, "method": "monte_carlo"},
                "output_quantity": "filtered_radiance",
            }
        )
        count += int(np.sum((r.std_error == 0) & (np.abs(r.mean - exact) > 1e-12 * high)))
    return count


@pytest.mark.parametrize("sampler", RANDOMISED)
@pytest.mark.parametrize("name", [*EDGES, *CHECKERS])
def test_no_false_zeros_in_any_test_scene(name, sampler):
    """std_error 0 only where the estimate is exact: also where an edge runs so close to the photosite
    boundaries (2°, over five rows) that no sample of the whole 5 × 5 neighbourhood hit the other side — there
    the neighbours' different means reveal the edge and the rule of three bounds the error (before: 0.3–0.8 % of
    the 2° edge photosites at 16 spp had std_error 0 and a non-zero error)."""
    assert _false_zeros(_case(name), sampler, 16, range(2)) == 0


@pytest.mark.parametrize("sampler", ["sobol", "random", "jittered"])
def test_an_edge_that_every_sample_missed_gets_the_rule_of_three_bound(sampler):
    # a vertical edge 0.1 nm right of a column boundary: the photosites right of it hold a 0.002 % sliver of the
    # other side that no sample hits, in every photosite along it; all samples in the neighbourhood agree
    scene, rows, columns, exact, low, high = _edge_case(32, 8, 0.0, (1e-10, 0.0))
    r = engine.capture(
        {
            "scene": scene,
            "sensor": {"kind": "ccd", "rows": rows, "columns": columns, "pitch_m": PITCH, "fill_factor": 1},
            "sampling": {"sampler": sampler, "samples_per_pixel": 16, "seed": 0, "method": "monte_carlo"},
            "output_quantity": "filtered_radiance",
        }
    )
    sliver = (exact > low) & (exact < high)
    level = r.mean[sliver][0]
    assert sliver.sum() == rows and level in (low, high) and np.all(r.mean[sliver] == level)  # all missed it
    err = np.abs(r.mean - exact)[sliver]
    se = r.std_error[sliver]
    assert np.all(se > 0) and np.all(err <= 2 * se)
    # bounded by the rule of three: ±2 std_error ≈ (3/N)·(the jump seen between neighbouring means)
    assert np.all(2 * se <= 3 / 16 * (high - low) * 1.01)
    # far from the edge the neighbourhood's means agree: exact plateaus keep std_error 0
    assert np.all(r.std_error[:, :2] == 0) and np.all(r.std_error[:, -2:] == 0)


CRT_SCENE = {
    "scene": {
        "kind": "display",
        "display": {"kind": "crt", "mask": "shadow_mask", "pitch_m": 4e-5, "mask_pitch_m": 1.3e-5},
        "image": {"values": [[0, 255, 128], [255, 64, 255], [200, 0, 255]]},
        "temporal": "frame_average",
    }
}
DEFOCUSED_EDGE = {  # f = 50 mm f/2.8 focused at 1 m, the edge at 0.99 m: a 10 µm blur disk on 5 µm photosites
    "scene": {"kind": "slanted_edge", "angle_deg": 5.0, "contrast": 0.5, "center_m": [1e-5, 0.0]},
    "optics": {"kind": "thin_lens", "f_number": 2.8, "focus_distance_m": 1.0, "scene_distance_m": 0.99},
}
CORNELL_BOX = {
    "scene": {"kind": "mitsuba", "builtin": "cornell_box"},
    "camera": {"origin": [0, 0, 3.9], "target": [0, 0, 0], "up": [0, 1, 0]},
    "optics": {"kind": "pinhole", "focal_length_m": 4.4e-4, "f_number": 8},
}


_REFERENCES: dict = {}


def _referenced_coverage(parts, rows, columns, pitch, sampler, spp, seeds, ref_spp, everywhere=False):
    """Coverage against a high-spp reference (owen_sobol; its own std_error is ≪ the case's), over the
    photosites where the reference is not flat; also counts std_error 0 away from the reference."""

    def run(s, n, seed):
        body = dict(parts)
        body["sensor"] = {"kind": "ccd", "rows": rows, "columns": columns, "pitch_m": pitch, "fill_factor": 1}
        body["sampling"] = {"sampler": s, "samples_per_pixel": n, "seed": seed, "method": "monte_carlo"}
        body["output_quantity"] = "filtered_radiance"
        return engine.capture(body)

    key = (str(parts), rows, columns, pitch, ref_spp)
    if key not in _REFERENCES:  # one reference per case, shared by its samplers
        _REFERENCES[key] = run("owen_sobol", ref_spp, 987654)
    ref = _REFERENCES[key]
    lo, hi = float(ref.mean.min()), float(ref.mean.max())
    mask = np.ones(ref.mean.shape, dtype=bool) if everywhere else (ref.mean > lo + 1e-3 * (hi - lo))
    mask &= everywhere or (ref.mean < hi - 1e-3 * (hi - lo))
    hits2, hits4, prom2, prom4, zeros = [], [], [], [], 0
    for seed in seeds:
        r = run(sampler, spp, seed)
        err = np.abs(r.mean - ref.mean)
        zeros += int(np.sum((r.std_error == 0) & (err > 4 * ref.std_error + 1e-12 * hi)))
        nu = r.std_error_dof[mask]
        hits2.append(err[mask] <= 2 * r.std_error[mask])
        hits4.append(err[mask] <= 4 * r.std_error[mask])
        prom2.append(2 * stats.t.cdf(2.0, nu) - 1)
        prom4.append(2 * stats.t.cdf(4.0, nu) - 1)
    cov = tuple(float(np.mean(np.concatenate(v))) for v in (hits2, prom2, hits4, prom4))
    return (*cov, zeros)


@pytest.mark.parametrize("sampler", ["random", "sobol", "multijittered"])
@pytest.mark.parametrize("case", ["crt", "defocused_edge"])
def test_std_error_is_calibrated_on_a_crt_display_scene_and_a_defocused_edge(case, sampler):
    parts, (rows, columns) = (CRT_SCENE, (16, 16)) if case == "crt" else (DEFOCUSED_EDGE, (12, 24))
    cov2, prom2, cov4, prom4, zeros = _referenced_coverage(parts, rows, columns, PITCH, sampler, 16, range(4), 4096)
    assert cov2 == pytest.approx(prom2, abs=0.05), (cov2, prom2)
    assert cov4 >= prom4 - 0.03, (cov4, prom4)
    assert zeros == 0


@pytest.mark.slow
@pytest.mark.parametrize("spp", [16, 64, 256])
@pytest.mark.parametrize("sampler", RANDOMISED)
def test_std_error_is_calibrated_on_the_cornell_box(sampler, spp):
    pytest.importorskip("mitsuba")
    cov2, prom2, cov4, prom4, zeros = _referenced_coverage(
        CORNELL_BOX, 24, 24, 1.33e-5, sampler, spp, range(4), 16384, everywhere=True
    )
    # the bench (32 × 32, 1e-5 m pitch) measures +0.007 … +0.022 (benchmarks/CALIBRATION.md); three binomial
    # standard deviations at these ≈ 2 300 photosite-runs, plus spatial correlation: 0.05
    assert cov2 == pytest.approx(prom2, abs=0.05), (cov2, prom2)
    assert cov4 >= prom4 - 0.03, (cov4, prom4)
    assert zeros == 0


def test_a_quiet_region_beside_a_noisy_one_is_not_given_the_noisy_ones_error():
    """Similarity weights: Gaussian samples (64 per photosite, every one its own replicate) of std 1 on the left
    half of a grid and 4 on the right.  Beside the boundary the plain s²-weighted pool gave the quiet photosites
    ≈ 3.9× their true error (the noisy neighbours dominate Σ s_j² S_j / Σ s_j²); now ≈ 1.4× (each noisy neighbour
    still adds about one quiet photosite's worth) (the rare-event bound 1.5·s̄/N = 0.09 is below the true 0.125), and ±2 / ±4 std_error cover what
    Student's t with the reported dof promises."""
    from service.engine.integrator import pooled_error

    rows, columns, n = 24, 24, 64
    sigma = np.where(np.arange(columns) < columns // 2, 1.0, 4.0)[None, :].repeat(rows, 0).ravel()
    pool = grid_neighbour_sum(rows, columns)
    ratios, c2, p2, c4, p4 = [], [], [], [], []
    for seed in range(8):
        x = np.random.default_rng(seed).normal(size=(rows * columns, n)) * sigma[:, None]
        mean = x.mean(axis=1)
        m2 = ((x - mean[:, None]) ** 2).sum(axis=1)
        k = np.full(rows * columns, n, dtype=np.int64)
        _, se, dof = pooled_error(mean, m2, None, k, 1, pool)
        true = sigma / np.sqrt(n)
        beside = (np.arange(rows * columns) % columns) == columns // 2 - 1  # quiet, next to the noisy half
        ratios.append(se[beside] / true[beside])
        c2.append(np.abs(mean) <= 2 * se)
        c4.append(np.abs(mean) <= 4 * se)
        p2.append(2 * stats.t.cdf(2.0, dof) - 1)
        p4.append(2 * stats.t.cdf(4.0, dof) - 1)
    assert 0.8 < float(np.median(np.concatenate(ratios))) < 1.6  # 1.39 measured (plain pool: 3.9)
    cov2, prom2 = float(np.mean(np.concatenate(c2))), float(np.mean(np.concatenate(p2)))
    cov4, prom4 = float(np.mean(np.concatenate(c4))), float(np.mean(np.concatenate(p4)))
    assert cov2 == pytest.approx(prom2, abs=0.03), (cov2, prom2)
    assert cov4 == pytest.approx(prom4, abs=0.03), (cov4, prom4)


@pytest.mark.parametrize("period", [(1, 1), (2, 2)])
def test_similarity_sums_match_a_direct_sum_over_same_class_neighbours(period):
    """The compiled grid pass (row blocks with halo, borders, Bayer class phases) against a direct double loop
    over every photosite's same-class 5 × 5 neighbours, w_ij = s2_j·min(1, (cap_i/s2_j)²), and the point-set
    pass on the same neighbourhoods; zeros (quiet photosites) included."""
    from service.engine.pooling import GridNeighbourSum, PointNeighbourSum

    rows, columns = 13, 11
    rng = np.random.default_rng(4)
    s2 = rng.random(rows * columns) * (rng.random(rows * columns) > 0.2)
    S = rng.random(rows * columns)
    cap = 1.5 * s2
    g = 1.0 / rng.integers(1, 5, rows * columns)
    pr, pc = period
    want = np.zeros((3, rows * columns))
    pairs_i, pairs_j = [], []
    for y in range(rows):
        for x in range(columns):
            i = y * columns + x
            for dy in range(-2, 3):
                for dx in range(-2, 3):
                    yy, xx = y + dy * pr, x + dx * pc
                    if 0 <= yy < rows and 0 <= xx < columns:
                        j = yy * columns + xx
                        pairs_i.append(i)
                        pairs_j.append(j)
                        w = s2[j] * min(1.0, (cap[i] / s2[j]) ** 2) if s2[j] > 0 else 0.0
                        want[:, i] += (w, w * S[j], w * w * g[j])
    grid = GridNeighbourSum(rows, columns, period, block_rows=3)  # several row blocks with their halo
    got = np.zeros_like(want)
    for halo, inner, local in grid.blocks(rows * columns):
        sums = local.similarity_sums(s2[halo], S[halo], cap[halo], g[halo])
        dst = slice(halo.start + inner.start, halo.start + inner.stop)
        for t in range(3):
            got[t, dst] = sums[t][inner]
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=0)
    points = PointNeighbourSum(np.array(pairs_i), np.array(pairs_j), rows * columns)
    np.testing.assert_allclose(np.array(points.similarity_sums(s2, S, cap, g)), want, rtol=1e-12, atol=0)
