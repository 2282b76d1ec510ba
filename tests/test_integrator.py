"""The Monte Carlo integrator against exact answers: uniform, aligned checkerboard, zone plate (Fresnel)."""

import numpy as np
import pytest
from exact import fresnel_box_mean_sin, grey_photons, pixel_boxes
from scipy import stats

from service import app as engine
from service.engine.errors import InputError
from service.engine.integrator import integrate, integrate_function
from service.engine.limits import Limits
from service.engine.photosites import BoxAperture, GridPhotosites
from service.engine.samplers import SAMPLER_NAMES, make_sampler
from service.engine.scenes import ZonePlate

RANDOMISED = [n for n in SAMPLER_NAMES if n != "grid"]


def _capture(
    scene,
    sampler="jittered",
    spp=16,
    rows=48,
    columns=48,
    pitch=5e-6,
    quantity="filtered_radiance",
    seed=0,
    method="monte_carlo",
    **sensor,
):
    return engine.capture(
        {
            "scene": scene,
            "sensor": {"kind": "ccd", "rows": rows, "columns": columns, "pitch_m": pitch, **sensor},
            "sampling": {"sampler": sampler, "samples_per_pixel": spp, "seed": seed, "method": method},
            "output_quantity": quantity,
            "exposure_s": 0.004,
        }
    )


@pytest.mark.parametrize("sampler", SAMPLER_NAMES)
@pytest.mark.parametrize("spp", [1, 4, 9, 16])
def test_uniform_scene_is_exact_for_every_sampler(sampler, spp):
    r = _capture({"kind": "uniform", "radiance": 2.5}, sampler=sampler, spp=spp, rows=5, columns=7)
    assert r.mean.shape == (5, 7)
    np.testing.assert_array_equal(r.mean, 2.5)
    if sampler == "grid":
        assert np.all(np.isnan(r.std_error))  # deterministic: no statistical error (null), see the plan
    elif r.plan["replicates"] > 1:
        np.testing.assert_array_equal(r.std_error, 0.0)
    else:
        assert np.all(np.isnan(r.std_error))  # one replicate: no error estimate, reported as null


@pytest.mark.parametrize("radiance", [0.0, 1e-30, 0.1, 1e12])
def test_uniform_extremes_stay_exact(radiance):
    r = _capture({"kind": "uniform", "radiance": radiance}, rows=3, columns=3)
    np.testing.assert_allclose(r.mean, radiance, rtol=4e-16, atol=0)


def test_uniform_electrons_equal_the_photon_count_times_qe():
    kw = dict(fill_factor=0.6, quantum_efficiency=0.7, f_number=2.0, wavelength_range_nm=(450.0, 650.0))
    r = _capture({"kind": "uniform", "radiance": 0.03}, rows=4, columns=4, quantity="electrons", **kw)
    expected = 0.7 * grey_photons(0.03, 5e-6, 0.6, 2.0, 0.004, 450.0, 650.0)
    np.testing.assert_allclose(r.mean, expected, rtol=1e-12)
    p = _capture({"kind": "uniform", "radiance": 0.03}, rows=4, columns=4, quantity="photons", **kw)
    np.testing.assert_allclose(p.mean, expected / 0.7, rtol=1e-12)


@pytest.mark.parametrize("sampler", SAMPLER_NAMES)
def test_checkerboard_aligned_to_pixels_is_exact(sampler):
    pitch = 5e-6
    r = _capture(
        {"kind": "checkerboard", "square_m": pitch, "low": 0.25, "high": 4.0},
        sampler=sampler,
        spp=16,
        rows=6,
        columns=8,
        pitch=pitch,
    )
    rows, cols = np.indices((6, 8))
    # columns 0..7 have x from -4p..4p; the square with lower-left corner at the origin is bright
    ix = cols - 4
    iy = 2 - rows
    expect = np.where((ix + iy) % 2 == 0, 4.0, 0.25)
    np.testing.assert_array_equal(r.mean, expect)


def _zone_reference(k, rows, cols, pitch):
    x0, x1, y0, y1 = pixel_boxes(rows, cols, pitch)
    return fresnel_box_mean_sin(k, x0, x1, y0, y1).reshape(rows, cols)


@pytest.mark.parametrize("sampler", RANDOMISED)
def test_zone_plate_within_reported_error_and_calibrated(sampler):
    k, rows, cols, pitch, spp = 3e9, 48, 48, 5e-6, 32
    r = _capture(
        {"kind": "zone_plate", "k": k, "amplitude": 1.0, "offset": 0.0},
        sampler=sampler,
        spp=spp,
        rows=rows,
        columns=cols,
        pitch=pitch,
        seed=3,
    )
    exact = _zone_reference(k, rows, cols, pitch)
    err = r.mean - exact
    se = r.std_error
    assert np.all(se > 0)
    z = np.abs(err) / se
    df = r.std_error_dof  # pooled over 5 × 5 neighbourhoods: about 70 dof here (3 per photosite alone)
    assert np.all(df >= r.plan["replicates"] - 1 - 1e-9)
    # nearly all pixels within a few standard errors (Student t with 3 dof promises 98.5 % within 5;
    # digitally shifted Sobol has heavier tails, about 96 %: see README, "Error model")
    assert np.mean(z < 5) > 0.95
    # calibration: coverage of ±2 se matches the t distribution the plan states
    promised = np.mean(2 * stats.t.cdf(2.0, df) - 1)
    assert np.mean(z < 2) == pytest.approx(promised, abs=0.05)
    # the reported rmse matches the true rmse
    assert r.estimated_rmse == pytest.approx(np.sqrt(np.mean(err**2)), rel=0.2)


def test_grid_sampler_converges_to_the_box_integral_without_aliasing():
    k, rows, cols, pitch = 3e8, 24, 24, 5e-6
    exact = _zone_reference(k, rows, cols, pitch)
    errs = [
        np.sqrt(
            np.mean(
                (
                    _capture(
                        {"kind": "zone_plate", "k": k, "amplitude": 1.0, "offset": 0.0},
                        sampler="grid",
                        spp=n,
                        rows=rows,
                        columns=cols,
                        pitch=pitch,
                    ).mean
                    - exact
                )
                ** 2
            )
        )
        for n in (4, 16, 64)
    ]
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 2e-3


def _rmse_slope(sampler, ns, k=3e8, rows=32, cols=32, pitch=5e-6, trials=3):
    exact = _zone_reference(k, rows, cols, pitch)
    rms = []
    for n in ns:
        e2 = [
            np.mean(
                (
                    _capture(
                        {"kind": "zone_plate", "k": k, "amplitude": 1.0, "offset": 0.0},
                        sampler=sampler,
                        spp=n,
                        rows=rows,
                        columns=cols,
                        pitch=pitch,
                        seed=s,
                    ).mean
                    - exact
                )
                ** 2
            )
            for s in range(trials)
        ]
        rms.append(np.sqrt(np.mean(e2)))
    return np.polyfit(np.log(ns), np.log(rms), 1)[0]


def test_convergence_rates_random_half_jittered_one():
    # smooth integrand (below Nyquist everywhere): random N^-1/2, jittered N^-1 (Mitchell 1996)
    assert _rmse_slope("random", [4, 16, 64]) == pytest.approx(-0.5, abs=0.1)
    assert _rmse_slope("jittered", [16, 64, 256]) < -0.85


def test_results_do_not_depend_on_tiling_or_threads():
    sites = GridPhotosites(70, 50, 5e-6, 5e-6, BoxAperture(5e-6, 5e-6))
    scene = ZonePlate(k=3e9)
    for name in SAMPLER_NAMES:
        s = make_sampler(name)
        a = integrate(scene, sites, s, 16, 4, seed=9, tile_samples=2**12, workers=2)
        b = integrate(scene, sites, s, 16, 4, seed=9, tile_samples=2**22, workers=1)
        np.testing.assert_array_equal(a.mean, b.mean)
        np.testing.assert_array_equal(a.std_error, b.std_error)


def test_same_seed_same_bytes_different_seed_differs():
    scene = {"kind": "zone_plate", "k": 3e9}
    a = _capture(scene, sampler="random", seed=4)
    b = _capture(scene, sampler="random", seed=4)
    c = _capture(scene, sampler="random", seed=5)
    assert a.mean.tobytes() == b.mean.tobytes()
    assert a.std_error.tobytes() == b.std_error.tobytes()
    assert a.mean.tobytes() != c.mean.tobytes()


def test_exact_method_equals_closed_form_and_has_no_samples():
    r = engine.capture(
        {
            "scene": {"kind": "zone_plate", "k": 3e9, "amplitude": 1, "offset": 0},
            "sensor": {"kind": "ccd", "rows": 16, "columns": 16},
            "sampling": {"method": "exact"},
        }
    )
    np.testing.assert_allclose(r.mean, _zone_reference(3e9, 16, 16, 5e-6), rtol=1e-9, atol=1e-12)
    assert r.plan["sampled_dimensions"] == [] and r.plan["samples_per_pixel"] == 0
    assert r.plan["dimensions"]["area"]["status"] == "exact"
    assert np.all(r.std_error == 0)


def test_single_photosite_and_fill_factor_shrink_the_aperture():
    # fill factor 0.25 → active side p/2: an edge at x = p/4 right of the centre splits it in half
    p = 8e-6
    r = _capture(
        {"kind": "slanted_edge", "angle_deg": 0.0, "contrast": 1.0, "mean_radiance": 1.0, "center_m": [0.0, 0.0]},
        rows=1,
        columns=1,
        pitch=p,
        fill_factor=0.25,
        sampler="grid",
        spp=64,
    )
    assert r.mean.shape == (1, 1)
    assert r.mean[0, 0] == pytest.approx(1.0)  # half of 2.0


def test_memory_is_bounded_by_tiles():
    # a large sensor with a tiny tile budget runs and matches the exact answer: tiles do not change results
    limits = Limits(tile_samples=4096)
    r = engine.capture(
        {
            "scene": {"kind": "uniform", "radiance": 1.5},
            "sensor": {"kind": "ccd", "rows": 300, "columns": 301},
            "sampling": {"samples_per_pixel": 4},
        },
        limits,
    )
    np.testing.assert_array_equal(r.mean, 1.5)


# ---------------------------------------------------------------- numerically hard accumulation
@pytest.mark.parametrize("sampler", ["random", "jittered", "owen_sobol"])
def test_replicate_variance_survives_a_huge_offset(sampler):
    """f = 10¹² + 10⁻³·g(u): the variance is translation invariant, so std_error must equal the one of
    10⁻³·g(u) computed from the same (rounded) values without the offset.  E[x²] − E[x]² in float64 loses
    all of it (10²⁴ · 2⁻⁵³ ≈ 10⁸ ≫ (10⁻³)²) and the clamp returned 0 or noise."""
    offset, feature = 1e12, 1e-3
    s = make_sampler(sampler)
    n, R, count = 64, s.default_replicates(64), 32
    seen = {}

    def f(idx, u):
        g = np.where(u[..., 0] > 0.3 + 0.01 * idx[:, None, None], 1.0, 0.0) + u[..., 1]
        v = offset + feature * g
        seen.setdefault("v", []).append((idx.copy(), v.copy()))
        return v

    est = integrate_function(f, count, s, n, R, 2, seed=7, neighbour_sum=None)
    idx, v = seen["v"][0]
    assert np.array_equal(idx, np.arange(count))
    # reference: exact differences (Sterbenz), two-pass variance of the replicate means, in longdouble
    d = (v - offset).astype(np.longdouble)
    rep = d.mean(axis=2)
    var = ((rep - rep.mean(axis=1, keepdims=True)) ** 2).sum(axis=1) / (R - 1) / R
    ref_se = np.sqrt(var.astype(np.float64))
    assert np.all(ref_se > 0)
    np.testing.assert_allclose(est.std_error, ref_se, rtol=1e-9)
    np.testing.assert_allclose(est.mean - offset, rep.mean(axis=1).astype(np.float64), rtol=0, atol=2e-4)


def test_running_moments_merge_rounds_stably():
    """Adaptive rounds merge replicate batches (Chan et al.): k rounds of R replicates give the same mean and
    error as one pass over all k·R replicate means, with a 10¹² offset."""
    from service.engine.integrator import _Moments

    rng = np.random.default_rng(3)
    vals = 1e12 + 1e-3 * rng.random((5, 12, 4))  # 5 photosites, 12 replicates of 4 samples
    acc = _Moments(5, (5,), 4)
    for r0 in range(0, 12, 3):
        acc.add(slice(0, 5), vals[:, r0 : r0 + 3])
    mean, se, dof = acc.result()
    d = (vals - vals[:, :1, :1]).astype(np.longdouble)
    rep = d.mean(axis=2)
    ref = np.sqrt((((rep - rep.mean(axis=1, keepdims=True)) ** 2).sum(axis=1) / 11 / 12).astype(np.float64))
    np.testing.assert_allclose(se, ref, rtol=1e-9)
    np.testing.assert_array_equal(dof, 11.0)


def test_grid_sampler_reports_no_error_and_refuses_adaptive_stopping():
    """The grid's interleaved sub-grid spread is not a statistical error (the grid is the same every run): the
    error is null, the plan says why, and target_rel_error (which needs an error) is refused."""
    scene = {"kind": "zone_plate", "k": 3e9}
    r = _capture(scene, sampler="grid", spp=16, rows=8, columns=8)
    assert np.all(np.isnan(r.std_error)) and r.estimated_rmse is None
    assert r.plan["error_degrees_of_freedom"] is None
    assert "deterministic" in r.plan["error_model"] or "same in every photosite" in r.plan["error_model"]
    with pytest.raises(InputError) as exc:
        engine.capture(
            {
                "scene": scene,
                "sensor": {"kind": "ccd", "rows": 4, "columns": 4, "pitch_m": 5e-6},
                "sampling": {
                    "sampler": "grid",
                    "samples_per_pixel": 16,
                    "method": "monte_carlo",
                    "target_rel_error": 0.01,
                },
            }
        )
    assert exc.value.field == "sampling.target_rel_error"


# ---------------------------------------------------------------- tiles bounded in samples (issue 16, defect 1)
def test_tiles_are_bounded_in_samples_whatever_the_split():
    from service.engine.integrator import replicates_per_step, tile_photosites

    for n, R in [(4, 4), (16, 4), (4096, 4), (65536, 4), (65536, 65536), (64, 1)]:
        for tile_samples in [1, 1000, 4096, 2**19]:
            m = n // R
            per = tile_photosites(n, tile_samples)
            step = replicates_per_step(m, R, tile_samples)
            held = per * m * step  # samples drawn and evaluated at once by one worker
            assert held <= max(tile_samples, m)
            assert step == R or per == 1  # replicates are split only for single-photosite tiles
    assert tile_photosites(65536, 2**19) == 8  # was 1024: 1024 × 65536 samples in one tile


@pytest.mark.parametrize("name", SAMPLER_NAMES)
def test_splitting_a_photosite_over_steps_combines_its_moments_exactly(name):
    # 64 spp in 4 replicates of 16; tile_samples 16 → every photosite in 4 one-replicate steps; 40 → 2 + 2;
    # 3 photosites per tile (not a block multiple) for 192: tiles start inside sampler blocks (jump ahead)
    from service.engine.pooling import grid_neighbour_sum

    sites = GridPhotosites(23, 17, 5e-6, 5e-6, BoxAperture(5e-6, 5e-6))
    scene = ZonePlate(k=3e10)
    s = make_sampler(name)
    R = 4 if name != "random" else 64
    pool = grid_neighbour_sum(23, 17)
    whole = integrate(scene, sites, s, 64, R, seed=3, tile_samples=2**20, neighbour_sum=pool)
    for tile_samples in (16, 40, 192):
        split = integrate(scene, sites, s, 64, R, seed=3, tile_samples=tile_samples, neighbour_sum=pool)
        np.testing.assert_array_equal(split.mean, whole.mean)  # the replicate means are bit-identical
        # the within-replicate sums of squares are added step by step: rounding differences only
        np.testing.assert_allclose(split.std_error, whole.std_error, rtol=1e-12, atol=0)
        np.testing.assert_allclose(split.dof, whole.dof, rtol=1e-12)


_MEMORY_PROBE = r"""
import json, resource, sys
from service import capture
from service.engine.limits import Limits

def vm_gib(key):
    for line in open("/proc/self/status"):
        if line.startswith(key):
            return int(line.split()[1]) / 2**20

cap_gib, body = float(sys.argv[1]), json.loads(sys.argv[2])
base = vm_gib("VmSize:")
resource.setrlimit(resource.RLIMIT_AS, (int((base + cap_gib) * 2**30), resource.RLIM_INFINITY))
r = capture(body, Limits())
print(json.dumps({"base_gib": base, "peak_gib": vm_gib("VmPeak:"), "mean": float(r.mean.mean())}))
"""


def _run_capped(body, cap_gib, timeout_s):
    """Run one capture in a subprocess whose address space is capped at (its size after imports + cap_gib)."""
    import json
    import os
    import subprocess
    import sys

    env = dict(os.environ, PYTHONPATH=os.getcwd() + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = subprocess.run(
        [sys.executable, "-c", _MEMORY_PROBE, str(cap_gib), json.dumps(body)],
        capture_output=True,
        text=True,
        timeout=timeout_s,
        env=env,
    )
    assert out.returncode == 0, out.stderr[-2000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def _thin_lens_body(rows, columns, spp, diffraction=True):
    return {
        "scene": {"kind": "checkerboard"},
        "sensor": {"kind": "ccd", "rows": rows, "columns": columns},
        "optics": {"kind": "thin_lens", "f_number": 2.8, "diffraction": diffraction, "scene_distance_m": 2},
        "shutter": {"open_s": 0.01, "line_delay_s": 0.001},
        "exposure_s": 0.02,
        "output_quantity": "dn",
        "sampling": {"samples_per_pixel": spp, "planner": False},
    }


def test_high_spp_capture_runs_under_a_memory_cap():
    # 1024 photosites × 4096 spp through a thin lens with diffraction: before, one tile held all of it
    # (+1.06 GiB of address space at 2 workers); now tiles of 2¹⁹ samples need ~0.4 GiB (~250 B per sample)
    r = _run_capped(_thin_lens_body(32, 32, 4096), cap_gib=0.75, timeout_s=300)
    assert r["peak_gib"] - r["base_gib"] < 0.75 and r["mean"] > 0


@pytest.mark.slow
@pytest.mark.parametrize(
    "body",
    [
        _thin_lens_body(32, 64, 65536),  # the limit case: 2048 photosites × 65 536 spp = max_samples
        {  # issue 16's reproducer: 81.9 M samples, 13.5 GiB before
            "scene": {"kind": "checkerboard"},
            "sensor": {"kind": "ccd"},
            "output_quantity": "dn",
            "shutter": {"open_s": 0.0, "line_delay_s": 0.4538},  # 9.6e-90 in the report: now refused (issue 16.6)
            "optics": {"kind": "thin_lens", "f_number": 2.8, "diffraction": False, "scene_distance_m": 997966256.5},
            "exposure_s": 1925.78,
            "sampling": {"samples_per_pixel": 35563, "planner": False},
        },
    ],
    ids=["limit_2048x65536", "issue16_reproducer"],
)
def test_worst_captures_at_the_limits_run_under_a_memory_cap(body):
    r = _run_capped(body, cap_gib=1.0, timeout_s=1800)
    assert r["peak_gib"] - r["base_gib"] < 1.0


def test_split_photosites_keep_the_canonical_ray_numbering_of_3d_scenes():
    # rays are batched by their canonical id (photosite·n + replicate·m + sample): a photosite split into
    # steps of two replicates (tile_samples 8 < 16 spp) must give the same Mitsuba paths, hence the same means
    pytest.importorskip("mitsuba")
    body = {
        "scene": {"kind": "mitsuba", "builtin": "cornell_box"},
        "camera": {"origin": [0, 0, 3.9], "target": [0, 0, 0], "up": [0, 1, 0]},
        "sensor": {"kind": "ccd", "rows": 5, "columns": 5, "pitch_m": 5e-6},
        "optics": {"kind": "pinhole", "focal_length_m": 3.4e-5, "f_number": 8},
        "sampling": {"samples_per_pixel": 16, "seed": 1},
    }
    # the numpy reference ray path (the Dr.Jit path does not tile: tests/test_mitsuba.py checks its batches)
    a = engine.capture(body, Limits(tile_samples=1 << 22, workers=1, compiled_kernels=False))
    b = engine.capture(body, Limits(tile_samples=8, workers=2, compiled_kernels=False))
    np.testing.assert_array_equal(a.mean, b.mean)
    np.testing.assert_allclose(a.std_error, b.std_error, rtol=1e-12)
    assert b.plan["renderer"]["mitsuba_calls"] > a.plan["renderer"]["mitsuba_calls"]
