"""The Dr.Jit ray path of 3-D captures (service/scenes3d/drjit_rays.py) against the numpy reference path.

Both estimate the same expected image with independent random numbers, so they are compared within their
combined Monte Carlo error; their error estimates are compared against the spread over seeds.  The exact
parts — the permutation of the padded dimensions, the inverse-CDF table of the hero wavelengths, the kernel
cache — are checked exactly.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from service import capture
from service.app.settings import get_settings
from service.engine.limits import Limits
from service.scenes3d.builtin_scenes import BUILTINS
from service.scenes3d.renderer import MI_LOCK, SCALAR_VARIANT, active_mitsuba, renderer

get_settings()  # reading the settings configures the 3-D scene layer before the renderer is chosen
pytestmark = pytest.mark.skipif(renderer().variant == SCALAR_VARIANT, reason="the Dr.Jit path needs the LLVM variant")
PITCH = 5e-6
NUMPY = Limits(compiled_kernels=False)


def textured_cornell() -> dict:
    """The Cornell box with its floor and back wall diffuse under the service's zone-plate bitmap texture."""
    d = BUILTINS["cornell_box"].make()
    d["textured"] = {"type": "diffuse", "reflectance": {"type": "bitmap", "filename": "builtin:zone_plate"}}
    for part in ("floor", "back"):
        d[part]["bsdf"] = {"type": "ref", "id": "textured"}
    return d


def body(scene: str, n: int, spp: int, *, optics=None, sampler="jittered", seed=3, sensor=None, replicates=None):
    f = n * PITCH / 2 / math.tan(math.radians(40.0) / 2)
    spec = (
        {"kind": "mitsuba", "builtin": scene}
        if scene in BUILTINS
        else {"kind": "mitsuba", "scene_dict": textured_cornell()}
    )
    req = {
        "scene": spec,
        "camera": BUILTINS[scene if scene in BUILTINS else "cornell_box"].camera,
        "sensor": sensor or {"kind": "ccd", "rows": n, "columns": n, "pitch_m": PITCH},
        "optics": optics or {"kind": "pinhole", "focal_length_m": f, "f_number": 8},
        "sampling": {"samples_per_pixel": spp, "seed": seed, "sampler": sampler},
    }
    if replicates:
        req["sampling"]["replicates"] = replicates
    return req


def agree(a, b):
    """Per-photosite z of two independent estimates of the same image; the plan says which path ran."""
    z = (a.mean - b.mean) / (np.hypot(a.std_error, b.std_error) + 1e-12)
    assert np.all(np.isfinite(z))
    assert np.mean(np.abs(z) < 3) >= 0.95, np.round(z, 1)
    assert abs(z.mean()) < 0.3 and np.mean(z * z) < 2.0, (z.mean(), np.mean(z * z))


@pytest.mark.parametrize(
    "scene,sampler,thin",
    [
        ("cornell_box", "jittered", False),
        ("cornell_box", "random", True),
        ("textured_plane", "jittered", True),
        ("sphere_envmap", "random", False),
        ("textured_cornell", "jittered", False),
    ],
)
def test_drjit_path_agrees_with_the_numpy_reference(scene, sampler, thin):
    n, spp = 24, 64
    optics = None
    if thin:
        f = n * PITCH / 2 / math.tan(math.radians(40.0) / 2)
        cam = BUILTINS[scene].camera
        focus = float(np.linalg.norm(np.subtract(cam["target"], cam["origin"])))
        optics = {"kind": "thin_lens", "focal_length_m": f, "f_number": 1.0, "focus_distance_m": 0.7 * focus}
    req = body(scene, n, spp, optics=optics, sampler=sampler, replicates=8)
    a = capture(req)
    b = capture(req, NUMPY)
    # the fused path traces one batch for the whole capture, the reference path many
    assert a.plan["renderer"]["mitsuba_calls"] == 1
    assert a.plan["renderer"]["rays_traced"] == n * n * spp
    agree(a, b)


def test_drjit_path_with_a_bayer_mosaic_uses_each_class_wavelengths():
    """RGGB photosites of the imx363: each class draws its hero wavelengths from its own Q_c(λ)·λ (a wrong
    class table would shift the R and B photosites of the Cornell box's coloured walls far beyond the error)."""
    sensor = {"preset": "imx363", "rows": 24, "columns": 24, "pitch_m": PITCH}
    req = body("cornell_box", 24, 64, sensor=sensor, replicates=8)
    a = capture(req)
    b = capture(req, NUMPY)
    agree(a, b)


def test_drjit_std_error_behaves_as_the_reference_paths():
    """The two paths' replicate errors go through the same error model: over 12 seeds the ratio of the mean
    reported variance to the observed variance of the estimates is the same for both, within the scatter
    of 12 seeds (textured plane: the only noise is the aperture sampling)."""
    ratios = []
    for limits in (Limits(), NUMPY):
        means, var = [], []
        for s in range(12):
            r = capture(body("textured_plane", 16, 16, seed=100 + s, sampler="random"), limits)
            means.append(r.mean)
            var.append(r.std_error**2)
        ratios.append(np.mean(var) / np.mean(np.var(np.array(means), axis=0, ddof=1)))
    assert 1 / 1.35 < ratios[0] / ratios[1] < 1.35, ratios


def test_same_request_gives_the_same_bytes_and_seeds_differ():
    req = body("cornell_box", 12, 16)
    a, b = capture(req), capture(req)
    assert np.array_equal(a.mean, b.mean) and np.array_equal(a.std_error, b.std_error)
    c = capture(body("cornell_box", 12, 16, seed=4))
    assert not np.array_equal(a.mean, c.mean)


@pytest.mark.parametrize("m", [1, 2, 5, 16, 63, 64, 100])
def test_kensler_permutation_is_a_permutation(m):
    """The padded dimensions' strata: every key gives a permutation of 0..m−1 (m = 1, powers of two and not)."""
    import drjit as dr

    from service.scenes3d.drjit_rays import _stratum

    with MI_LOCK:
        mi = active_mitsuba()
        for key in (0, 1, 0xDEADBEEF, 0x12345678):
            j = dr.arange(mi.UInt32, m)
            p = np.array(_stratum(dr, mi.UInt32, j, mi.UInt32(key) + 0 * j, dr.opaque(mi.UInt32, m)))
            assert sorted(p.tolist()) == list(range(m)), (m, key)


def test_inverse_cdf_matches_the_reference_sampler():
    """The hero wavelengths' inverse CDF of Q_c·λ in Dr.Jit gives the reference sampler's wavelengths (np.interp
    in the same table) to float32 rounding (< 0.1 nm), for every class of a Bayer sensor, u = 0 and u → 1 included."""
    import drjit as dr

    from sensor_models.spec import CCDSensor
    from service.app.build import build_ccd
    from service.engine.imaging import WavelengthSampler
    from service.scenes3d.drjit_rays import _cdf_tables, _inverse_cdf

    qs = build_ccd(CCDSensor.model_validate({"preset": "imx363"})).quantum_efficiency_curves()
    u = np.concatenate([[0.0, 1e-7, 0.5, 1 - 2**-24], np.random.default_rng(1).random(20000)]).astype(np.float32)
    ref = WavelengthSampler(qs)
    with MI_LOCK:
        mi = active_mitsuba()
        cdf, lam, guide, nodes = _cdf_tables(qs)
        inp = {"cdf": mi.Float(cdf), "lam": mi.Float(lam), "guide": mi.UInt32(guide)}
        inp["K"] = dr.opaque(mi.UInt32, nodes)
        for c in range(len(qs)):
            want = ref.sample(u.astype(np.float64), np.full(u.shape, c))
            cls = mi.UInt32(c) + 0 * mi.UInt32(np.arange(u.size))
            got = np.array(_inverse_cdf(dr, mi.Float, mi.UInt32, inp, cls, mi.Float(u)))
            # float32 (Mitsuba's wavelengths): near u = 1 the CDF steps by ~1e-7, a few ULPs of float32
            assert np.max(np.abs(got - want)) < 0.1, np.max(np.abs(got - want))
            assert np.median(np.abs(got - want)) < 1e-3


def test_kernel_cached_across_cameras_seeds_and_pitches():
    """A second request on the same scene with another camera, seed, pitch, size and f-number compiles nothing."""
    import drjit as dr

    capture(body("cornell_box", 8, 16))
    req = body("cornell_box", 10, 16, seed=99)
    req["camera"] = {"origin": [0.1, 0.2, 3.5], "target": [0, 0, 0], "up": [0, 1, 0]}
    req["sensor"]["pitch_m"] = 3e-6
    req["optics"]["f_number"] = 4
    with MI_LOCK:
        dr.set_flag(dr.JitFlag.KernelHistory, True)
        dr.kernel_history()
    try:
        capture(req)
        with MI_LOCK:
            jit = [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert jit and all(k["cache_hit"] for k in jit), [(k["size"], k["cache_hit"]) for k in jit]


def test_exr_output_and_the_plan_use_the_drjit_path():
    """Float32 (OpenEXR) results take the same Dr.Jit path; the plan says which path traced the rays."""
    req = body("sphere_envmap", 8, 16)
    a = capture(req, output_format="exr")
    b = capture(req)
    c = capture(req, NUMPY)
    assert a.plan["renderer"]["ray_path"] == b.plan["renderer"]["ray_path"] == "drjit"
    assert c.plan["renderer"]["ray_path"] == "numpy"
    np.testing.assert_allclose(np.asarray(a.mean, dtype=np.float64), b.mean, rtol=1e-6)


def test_wavelength_tables_cached_by_the_sensitivities():
    """The tables are rebuilt for other sensitivities and reused for the same ones."""
    from sensor_models.spec import CCDSensor
    from service.app.build import build_ccd
    from service.scenes3d.drjit_rays import _cdf_tables, _cdf_tables_cached

    mono = build_ccd(CCDSensor.model_validate({"kind": "ccd"})).quantum_efficiency_curves()
    rgb = build_ccd(CCDSensor.model_validate({"preset": "imx363"})).quantum_efficiency_curves()
    a, b = _cdf_tables_cached(mono), _cdf_tables_cached(rgb)
    assert _cdf_tables_cached(mono) is a and _cdf_tables_cached(rgb) is b
    for got, want in zip(b, _cdf_tables(rgb)):
        np.testing.assert_array_equal(got, want)
    assert a[0].size != b[0].size


def test_frozen_body_gives_the_bits_of_the_traced_one_and_bakes_no_request_number():
    """drjit.freeze's replay equals tracing the body again, bit for bit, for requests that differ only in numbers
    (seed, camera, pitch, f-number) after the first recorded the layout — so none of those numbers is baked into
    the recording — and for a thin lens and the random sampler; once every scene is loaded, repeats record
    nothing."""
    from service.scenes3d import drjit_rays
    from service.scenes3d.config import overridden

    cam = {"origin": [0.2, 0.1, 3.6], "target": [0, 0, 0], "up": [0, 1, 0]}
    reqs = [body("cornell_box", 8, 16, seed=1), body("cornell_box", 8, 16, seed=2)]
    reqs[1]["camera"] = cam
    reqs[1]["sensor"]["pitch_m"] = 3e-6
    reqs[1]["optics"]["f_number"] = 4
    thin = {"kind": "thin_lens", "focal_length_m": 0.011, "f_number": 2.8, "focus_distance_m": 3.0}
    reqs += [body("textured_plane", 6, 8, sampler="random", optics=thin, seed=s) for s in (4, 5)]
    frozen = [capture(r) for r in reqs]
    capture(reqs[0])  # a scene loaded since a recording changes Dr.Jit's registry: recorded once more
    recorded = drjit_rays._FROZEN.n_recordings
    again = [capture(r) for r in reqs]
    assert drjit_rays._FROZEN.n_recordings == recorded
    with overridden(drjit_freeze=False):
        traced = [capture(r) for r in reqs]
    for a, b, c in zip(frozen, again, traced, strict=True):
        assert a.plan["renderer"]["ray_path"] == "drjit"
        for field in ("mean", "std_error"):
            assert np.asarray(getattr(a, field)).tobytes() == np.asarray(getattr(c, field)).tobytes()
            assert np.asarray(getattr(b, field)).tobytes() == np.asarray(getattr(c, field)).tobytes()
    assert not np.array_equal(frozen[0].mean, frozen[1].mean)
    assert not np.array_equal(frozen[2].mean, frozen[3].mean)
