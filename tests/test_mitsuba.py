"""3-D scenes through Mitsuba 3 (service/scenes3d): the sensor's own rays, checked against
Mitsuba's own renderer, closed forms, the planar pipeline, and hostile scenes.

Every test runs in whichever variant the service selected (llvm_ad_spectral where LLVM 19 loads, else
scalar_spectral); sizes shrink in the scalar fallback, which traces rays one by one from Python.
"""

from __future__ import annotations

import io
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient

from service import capture
from service.app.requests import CameraSpec, MitsubaScene
from service.app.settings import get_settings
from service.engine.limits import Limits
from service.scenes3d.builtin_scenes import BUILTINS
from service.scenes3d.checking import check_description
from service.scenes3d.config import overridden
from service.scenes3d.drjit_rays import drjit_batch_rays
from service.scenes3d.loading import to_mitsuba
from service.scenes3d.ray_scene import build_ray_scene
from service.scenes3d.renderer import LLVM_VARIANT, MI_LOCK, SCALAR_VARIANT, active_mitsuba, renderer
from service.scenes3d.transforms import transform_matrix
from service.scenes3d.xml_scene import xml_to_dict

ROOT = Path(__file__).resolve().parent.parent
get_settings()  # reading the settings configures the 3-D scene layer before the renderer is chosen
SCALAR = renderer().variant == SCALAR_VARIANT
PITCH = 5e-6


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    """The real app, with uploads kept in a fresh directory."""
    from api.app import create_app

    with overridden(asset_dir=str(tmp_path_factory.mktemp("assets"))):
        yield TestClient(create_app(limits=Limits()), raise_server_exceptions=False)


def pinhole_for(n: int, fov_deg: float) -> dict:
    """Pinhole optics giving an n-pixel-wide sensor of PITCH the full horizontal field fov_deg."""
    return {"kind": "pinhole", "focal_length_m": n * PITCH / 2 / math.tan(math.radians(fov_deg) / 2), "f_number": 8}


def request(scene, n, optics, spp=16, pitch=PITCH, **kw):
    body = {
        "scene": scene,
        "sensor": {"kind": "ccd", "rows": n, "columns": n, "pitch_m": pitch},
        "optics": optics,
        "sampling": {"samples_per_pixel": spp, "seed": 7, **kw.pop("sampling", {})},
    }
    body.update(kw)
    return body


def pixel_cos4(n: int, f: float, sub: int = 16, pitch: float = PITCH) -> np.ndarray:
    """Mean over each pixel of the pinhole's cos⁴θ (rows top first), on a sub × sub grid."""
    c = (np.arange(n) - (n - 1) / 2) * pitch
    s = ((np.arange(sub) + 0.5) / sub - 0.5) * pitch
    x = c[None, :, None, None] + s[None, None, None, :]
    y = c[::-1][:, None, None, None] + s[None, None, :, None]
    return ((f * f / (x * x + y * y + f * f)) ** 2).mean(axis=(2, 3))


# ---------------------------------------------------------------- agreement with Mitsuba's renderer
def test_cornell_box_agrees_with_mitsubas_own_perspective_render():
    """Our capture of the Cornell box (pinhole rays, hero wavelengths ∝ Q·λ, jittered aperture samples) against
    mi.render of the same scene with Mitsuba's perspective sensor, box filter and a specfilm whose band is
    the sensor's Q(λ)·λ/∫Q·λ, at the same field of view.  Mitsuba's camera has no cos⁴ fall-off, so it
    renders 4 × 4 sub-pixels per photosite, each weighted by its mean cos⁴θ; the combined Monte Carlo error
    (ours from replicates, Mitsuba's from 4 seeds) decides."""
    n, spp, mspp = (8, 128, 512) if SCALAR else (16, 256, 1024)
    fov = 40.0
    optics = pinhole_for(n, fov)
    r = capture(request({"kind": "mitsuba", "builtin": "cornell_box"}, n, optics, spp, sampling={"replicates": 16}))
    assert r.plan["renderer"]["variant"] == renderer().variant

    mi = active_mitsuba()
    from sensor_models.spec import CCDSensor
    from service.app.build import build_ccd

    q = build_ccd(CCDSensor.model_validate({"kind": "ccd"})).quantum_efficiency_curves()[0]
    wl = np.linspace(q.support_nm[0] + 1e-6, q.support_nm[1] - 1e-6, 301)
    band = q(wl) * wl
    band /= np.trapezoid(band, wl)
    checked = check_description(BUILTINS["cornell_box"].make(), "x")
    d = to_mitsuba(mi, checked.desc, {})
    sub = 4  # Mitsuba renders 4 × 4 sub-pixels per photosite, each weighted by its own mean cos⁴θ
    d["sensor"] = {
        "type": "perspective",
        "fov": fov,
        "fov_axis": "x",
        "to_world": mi.ScalarTransform4f().look_at(origin=[0, 0, 3.9], target=[0, 0, 0], up=[0, 1, 0]),
        "film": {
            "type": "specfilm",
            "width": n * sub,
            "height": n * sub,
            "rfilter": {"type": "box"},
            "q": {"type": "spectrum", "value": list(zip(wl.tolist(), band.tolist()))},
        },
        "sampler": {"type": "independent"},
    }
    with MI_LOCK:
        scene = mi.load_dict(d)
        imgs = np.array([np.array(mi.render(scene, spp=mspp // sub**2, seed=s))[..., 0] for s in range(4)])
    c4 = pixel_cos4(n * sub, optics["focal_length_m"], pitch=PITCH / sub)
    imgs = (imgs * c4).reshape(4, n, sub, n, sub).mean(axis=(2, 4))
    ref, ref_se = imgs.mean(0), imgs.std(0, ddof=1) / 2
    z = (r.mean - ref) / np.hypot(r.std_error, ref_se)
    assert np.all(np.isfinite(z))
    assert np.mean(np.abs(z) < 3) >= 0.95, np.round(z, 1)
    assert abs(z.mean()) < 0.35 and np.mean(z * z) < 2.0, (z.mean(), np.mean(z * z))
    # the image sums agree within their Monte Carlo error (the path tracer's heavy tails make a fixed
    # percentage seed-dependent: at this size both ray paths' sums scatter by ±4 % over seeds)
    z_sum = (r.mean.sum() - ref.sum()) / math.sqrt(np.sum(r.std_error**2) + np.sum(ref_se**2))
    assert abs(z_sum) < 3.5, z_sum
    assert abs(r.mean.sum() / ref.sum() - 1) < 0.06


def test_sphere_under_uniform_sky_closed_form():
    """A diffuse convex sphere (ρ = 0.5) under a uniform sky L = 1 has radiance exactly ρ·L; the sky is 1."""
    n = 12 if SCALAR else 16
    fov = 30.0
    optics = pinhole_for(n, fov)
    f = optics["focal_length_m"]
    r = capture(request({"kind": "mitsuba", "builtin": "sphere_envmap"}, n, optics, 64, sampling={"replicates": 8}))
    c4 = pixel_cos4(n, f)
    # angle of each pixel's nearest and farthest corner from the axis; the sphere subtends asin(0.5/3)
    c = (np.arange(n) - (n - 1) / 2) * PITCH
    ax = np.abs(c)[None, :] + np.zeros((n, 1))
    ay = np.abs(c[::-1])[:, None] + np.zeros((1, n))
    far = np.arctan(np.hypot(ax + PITCH / 2, ay + PITCH / 2) / f)
    near = np.arctan(np.hypot(np.maximum(ax - PITCH / 2, 0), np.maximum(ay - PITCH / 2, 0)) / f)
    edge = math.asin(0.5 / 3.0)
    inside, outside = far < edge, near > edge
    assert inside.sum() >= 16 and outside.sum() >= 16
    # 60 photosites: with std_error calibrated (Student t, ν ≈ 130) one beyond 4 std_error is a ~1 % event per
    # seed (this seed has one at 4.07, its own-replicate z 3.3); beyond 4.5 is ~0.02 %
    assert np.all(np.abs(r.mean - 0.5 * c4)[inside] <= 4.5 * r.std_error[inside] + 1e-5)
    # the sky is exactly 1: what remains is the aperture sampling of cos⁴θ (≈ 0.1 %)
    sky = (r.mean / c4)[outside]
    assert np.all(np.abs(sky - 1) < 5e-3) and abs(sky.mean() - 1) < 5e-4
    # ray by ray: a miss returns exactly 1 at every wavelength, a hit 0.5 on average
    rs = build_ray_scene(MitsubaScene.model_validate({"kind": "mitsuba", "builtin": "sphere_envmap"}))
    rng = np.random.default_rng(5)
    m = 2048 if SCALAR else 16384
    d = np.column_stack([rng.uniform(-0.3, 0.3, (m, 2)), -np.ones(m)])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    o = np.tile([0.0, 0.0, 3.0], (m, 1))
    L = rs.ray_radiance(o, d, None, rng.uniform(400, 700, (m, 4))).mean(axis=1)
    b = o[:, 2] * d[:, 2]
    hit = b * b - (9.0 - 0.25) > 0  # |o + t d| = 0.5 has a real root
    assert hit.sum() > m // 10 and (~hit).sum() > m // 10
    np.testing.assert_allclose(L[~hit], 1.0, rtol=1e-6)
    assert abs(L[hit].mean() - 0.5) < 4 * L[hit].std() / math.sqrt(hit.sum())


def test_flat_emitter_returns_its_spectral_table_exactly():
    """An area emitter with a tabulated spectral radiance returns the table, linearly interpolated, at each of
    the 4 wavelengths of every ray; a capture of it is ∫L·Q·λ dλ / ∫Q·λ dλ."""
    table = [[400.0, 1.0], [480.0, 2.5], [550.0, 0.5], [620.0, 3.0], [700.0, 1.5]]
    scene = {
        "kind": "mitsuba",
        "scene_dict": {
            "type": "scene",
            "wall": {
                "type": "rectangle",
                "to_world": {"type": "transform", "ops": [{"scale": 10.0}]},
                "emitter": {"type": "area", "radiance": {"type": "spectrum", "value": table}},
            },
        },
    }
    cam = {"origin": [0.0, 0.0, 1.0], "target": [0.0, 0.0, 0.0]}
    rs = build_ray_scene(MitsubaScene.model_validate(scene), CameraSpec.model_validate(cam))
    rng = np.random.default_rng(3)
    lam = rng.uniform(400.0, 700.0, (64, 4))
    d = np.column_stack([rng.uniform(-0.3, 0.3, (64, 2)), -np.ones(64)])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    L = rs.ray_radiance(np.tile([0.0, 0.0, 1.0], (64, 1)), d, None, lam)
    w, v = np.array(table).T
    np.testing.assert_allclose(L, np.interp(lam, w, v), rtol=2e-6, atol=1e-6)

    # capture: long focal length (cos⁴ = 1 to 1e-9), only the wavelength integral is sampled
    from service.engine.spectra import Spectrum, integrate_product

    q = Spectrum(np.array([400.0, 700.0]), np.array([0.6, 0.6]))
    exact = integrate_product(q, Spectrum(w, v), photon=True) / integrate_product(q, photon=True)
    r = capture(
        request(
            scene,
            4,
            {"kind": "pinhole", "focal_length_m": 1.0, "f_number": 8},
            64,
            camera=cam,
            sampling={"replicates": 16},
        )
    )
    assert np.all(np.abs(r.mean - exact) <= 4 * r.std_error)
    assert np.all(r.std_error < 0.02 * exact)


def test_textured_plane_matches_the_planar_checkerboard_through_pinhole_and_thin_lens():
    """The built-in chart (an emitting plane at 1 m, 8 × 8 squares of 0.125 m) seen along our rays equals the
    analytic (unbounded) checkerboard on a plane at 1 m through the same optics (planar pipeline):
    a check of the ray geometry, upright presentation and thin-lens defocus."""
    n = 16
    pitch = 1e-3  # a 16 mm sensor and lens, so that the thin lens can blur a 0.125 m square visibly
    f = n * pitch / 2 / 0.4  # the sensor sees ±0.4 m of the ±0.5 m chart (blur circles stay on it)
    planar = {"kind": "checkerboard", "square_m": 0.125, "phase_m": [-0.5, -0.5], "low": 0.1, "high": 0.9}
    images = []
    for optics in (
        {"kind": "pinhole", "focal_length_m": f, "f_number": 8, "scene_distance_m": 1.0},
        {"kind": "thin_lens", "focal_length_m": f, "f_number": 0.5, "focus_distance_m": 0.3, "scene_distance_m": 1.0},
    ):
        a = capture(
            request(
                {"kind": "mitsuba", "builtin": "textured_plane"},
                n,
                optics,
                64,
                pitch=pitch,
                sampling={"replicates": 16},
            )
        )
        b = capture(request(planar, n, optics, 64, pitch=pitch, sampling={"replicates": 16}))
        z = (a.mean - b.mean) / (np.hypot(a.std_error, b.std_error) + 1e-9)
        assert np.mean(np.abs(z) < 3) >= 0.95 and np.mean(z * z) < 2.0, (optics["kind"], np.round(z, 1))
        assert abs(a.mean.mean() - b.mean.mean()) < 0.01 * b.mean.mean()
        assert a.mean.max() > 0.3  # bright squares are seen, not a black frame
        images.append(a.mean)
    # the thin-lens case really is defocused: blur circle of several pixels, contrast reduced
    assert a.plan["optics"]["defocus_blur_diameter_m"] > 2 * pitch
    assert images[1].std() < 0.8 * images[0].std()


def test_no_emitter_warns_and_is_black(client):
    body = request(
        {"kind": "mitsuba", "scene_dict": {"type": "scene", "s": {"type": "sphere"}}},
        4,
        {"kind": "pinhole", "focal_length_m": 1e-4},
        4,
        camera={"origin": [0, 0, 3], "target": [0, 0, 0]},
    )
    r = client.post("/v1/captures", json=body)
    assert r.status_code == 200
    j = r.json()
    assert np.all(np.array(j["mean"]) == 0)
    assert any("no emitter" in w["message"] and "black" in w["message"] for w in j["plan"]["warnings"])


# ---------------------------------------------------------------- determinism, batching, cache
@pytest.mark.parametrize("compiled", [False, True], ids=["numpy_rays", "drjit_rays"])
def test_same_bytes_under_any_tiling_threads_and_batch_padding(compiled):
    """Rays are numbered canonically (photosite·n + sample) and seeded from their own sample: tiles that cut
    batches, fewer threads, or a second request give identical results — on the numpy reference path (batched
    by id div B) and on the Dr.Jit path (batches of whole photosites, B div n of them, the last one padded)."""
    n, spp = (34, 2) if SCALAR else (48, 12)
    body = request({"kind": "mitsuba", "builtin": "cornell_box"}, n, pinhole_for(n, 40.0), spp)
    with overridden(batch_rays=3000, drjit_batch_rays=3000):  # not a divisor of any tile: partial, padded batches
        a = capture(body, Limits(tile_samples=1 << 12, workers=2, compiled_kernels=compiled))
        b = capture(body, Limits(tile_samples=1 << 22, workers=1, compiled_kernels=compiled))
    assert np.array_equal(a.mean, b.mean) and np.array_equal(a.std_error, b.std_error)
    if SCALAR:
        return
    calls_a, calls_b = a.plan["renderer"]["mitsuba_calls"], b.plan["renderer"]["mitsuba_calls"]
    if compiled:
        assert calls_a == calls_b == math.ceil(n * n / (3000 // spp))
    else:
        assert calls_a > calls_b >= math.ceil(n * n * spp / 3000)


@pytest.mark.skipif(SCALAR, reason="the scalar fallback has no JIT kernels to cache")
def test_kernel_compiled_once_per_scene_and_batch_shape():
    """After one capture, another of a different size (other photosite count, spp, tiles) compiles nothing."""
    import drjit as dr

    body = request({"kind": "mitsuba", "builtin": "sphere_envmap"}, 8, pinhole_for(8, 30.0), 16)
    capture(body)
    body = request({"kind": "mitsuba", "builtin": "sphere_envmap"}, 20, pinhole_for(20, 30.0), 64)
    with MI_LOCK:
        dr.set_flag(dr.JitFlag.KernelHistory, True)
        dr.kernel_history()
    try:
        r = capture(body)
        with MI_LOCK:
            jit = [k for k in dr.kernel_history() if k["type"] == dr.KernelType.JIT]
    finally:
        dr.set_flag(dr.JitFlag.KernelHistory, False)
    assert r.plan["renderer"]["cache"] == "hit"
    assert jit and all(k["cache_hit"] for k in jit)
    # the traced kernel (rays and paths) has the batch's shape: here one batch of all 20 × 20 photosites'
    # 64 rays (a request's numbers are opaque inputs, not literals); the rest are the moments' small reductions
    assert max(k["size"] for k in jit) == min(drjit_batch_rays(), 20 * 20 * 64)


def test_scene_cache_by_canonical_description_and_xml_converts_to_the_same_dict():
    xml = """<?xml version="1.0" encoding="utf-8"?>
    <scene version="3.0.0">
      <default name="rho" value="0.5"/>
      <integrator type="path"><integer name="max_depth" value="8"/></integrator>
      <emitter type="constant" id="sky"><spectrum type="uniform" name="radiance"><float name="value" value="1"/>
      </spectrum></emitter>
      <shape type="sphere" id="ball"><point name="center" x="0" y="0" z="0"/><float name="radius" value="0.5"/>
        <bsdf type="diffuse"><spectrum type="uniform" name="reflectance"><float name="value" value="$rho"/>
        </spectrum></bsdf></shape>
    </scene>"""
    assert xml_to_dict(xml) == BUILTINS["sphere_envmap"].make()
    optics = pinhole_for(4, 30.0)
    a = capture(request({"kind": "mitsuba", "builtin": "sphere_envmap"}, 4, optics, 4))
    b = capture(request({"kind": "mitsuba", "xml": xml}, 4, optics, 4, camera=BUILTINS["sphere_envmap"].camera))
    assert a.plan["renderer"]["scene_hash"] == b.plan["renderer"]["scene_hash"]
    assert b.plan["renderer"]["cache"] == "hit"
    assert np.array_equal(a.mean, b.mean)


def test_transforms_follow_mitsubas_conventions():
    mi = active_mitsuba()
    got = transform_matrix(
        {
            "type": "transform",
            "ops": [
                {"scale": [0.23, 0.19, 0.19]},
                {"rotate": {"axis": [1, 0, 0], "angle": 90}},
                {"translate": [0.0, 0.99, 0.01]},
            ],
        }
    )
    want = mi.ScalarTransform4f().translate([0.0, 0.99, 0.01]).rotate([1, 0, 0], 90).scale([0.23, 0.19, 0.19])
    np.testing.assert_allclose(got, np.array(want.matrix), atol=1e-6)
    got = transform_matrix(
        {"type": "transform", "ops": [{"lookat": {"origin": [1, 2, 3], "target": [0, 0, 0], "up": [0, 1, 0]}}]}
    )
    want = mi.ScalarTransform4f().look_at(origin=[1, 2, 3], target=[0, 0, 0], up=[0, 1, 0])
    np.testing.assert_allclose(got, np.array(want.matrix), atol=1e-6)


def test_scalar_fallback_without_llvm_agrees():
    """A child process where no libLLVM 19 can be found falls back to scalar_spectral, says so in the plan, and
    agrees with this process's capture within the Monte Carlo error."""
    body = request(
        {"kind": "mitsuba", "builtin": "cornell_box"}, 6, pinhole_for(6, 40.0), 32, sampling={"replicates": 8}
    )
    code = (
        "import json, sys; from service import capture; r = capture(json.loads(sys.argv[1])); "
        "print(json.dumps({'m': r.mean.tolist(), 's': r.std_error.tolist(), 'r': r.plan['renderer']}))"
    )
    env = dict(
        os.environ,
        DRJIT_LIBLLVM_PATH="/nonexistent/libLLVM.so.19.1",
        SENSORIUM_MITSUBA_VARIANT="auto",
        PYTHONPATH=str(ROOT),
    )
    p = subprocess.run(
        [sys.executable, "-c", code, json.dumps(body)], capture_output=True, text=True, env=env, timeout=300, cwd=ROOT
    )
    assert p.returncode == 0, p.stderr[-2000:]
    child = json.loads(p.stdout.strip().splitlines()[-1])
    assert child["r"]["variant"] == "scalar_spectral" and child["r"]["variant_reason"].startswith("fallback")
    here = capture(body)
    m, s = np.array(child["m"]), np.array(child["s"])
    z = (m - here.mean) / np.hypot(s, here.std_error)
    assert np.mean(np.abs(z) < 3.5) >= 0.9 and abs(m.sum() / here.mean.sum() - 1) < 0.05
    if SCALAR:  # same variant here: same bytes
        assert np.array_equal(m, here.mean)


# ---------------------------------------------------------------- bad and hostile input
CAM = {"origin": [0, 0, 3], "target": [0, 0, 0]}


def _dict(**objs):
    return {"kind": "mitsuba", "scene_dict": {"type": "scene", **objs}}


BILLION_LAUGHS = (
    '<?xml version="1.0"?><!DOCTYPE lolz [<!ENTITY lol "lol">'
    + "".join(f'<!ENTITY lol{i} "' + f"&lol{i - 1 if i > 1 else ''};" * 10 + '">' for i in range(1, 10))
    + ']><scene version="3.0.0"><string name="a" value="&lol9;"/></scene>'
)


def _nested(depth):
    node = {"type": "diffuse"}
    for _ in range(depth):
        node = {"type": "twosided", "bsdf": node}
    return _dict(s={"type": "sphere", "bsdf": node})


HOSTILE = [
    (
        "traversal in a bitmap filename",
        _dict(
            p={
                "type": "rectangle",
                "bsdf": {"type": "diffuse", "reflectance": {"type": "bitmap", "filename": "../../etc/passwd"}},
            }
        ),
        422,
        "scene.scene_dict.p.bsdf.reflectance.filename",
        "not an allowed asset",
    ),
    (
        "absolute mesh path",
        _dict(m={"type": "obj", "filename": "/etc/hosts"}),
        422,
        "scene.scene_dict.m.filename",
        "not an allowed asset",
    ),
    (
        "emitter with a file-based spectrum",
        _dict(
            l={
                "type": "sphere",
                "emitter": {"type": "area", "radiance": {"type": "spectrum", "filename": "/usr/share/light.spd"}},
            }
        ),
        422,
        "scene.scene_dict.l.emitter.radiance.filename",
        "not an allowed asset",
    ),
    (
        "file URL",
        _dict(e={"type": "envmap", "filename": "file:///etc/passwd"}),
        422,
        "scene.scene_dict.e.filename",
        "not an allowed asset",
    ),
    (
        "path in another string",
        _dict(b={"type": "conductor", "material": "../../x"}),
        422,
        "scene.scene_dict.b.material",
        "looks like a path",
    ),
    ("unknown plugin", _dict(x={"type": "python_exec"}), 422, "scene.scene_dict.x.type", "unknown or disallowed"),
    (
        "film outside a sensor (writes images)",
        _dict(x={"type": "hdrfilm"}),
        422,
        "scene.scene_dict.x.type",
        "only accepted inside a sensor",
    ),
    ("unbounded paths", _dict(i={"type": "path", "max_depth": -1}), 422, "scene.scene_dict.i.max_depth", "1..64"),
    (
        "singular transform",
        _dict(s={"type": "sphere", "to_world": {"type": "transform", "ops": [{"scale": 0}]}}),
        422,
        "scene.scene_dict.s.to_world",
        "not invertible",
    ),
    (
        "XML include",
        {"kind": "mitsuba", "xml": '<scene version="3.0.0"><include filename="/etc/x.xml"/></scene>'},
        422,
        "scene.xml.include",
        "refused",
    ),
    ("XML billion laughs", {"kind": "mitsuba", "xml": BILLION_LAUGHS}, 422, "scene.xml", "DOCTYPE"),
    (
        "XML external entity",
        {
            "kind": "mitsuba",
            "xml": '<?xml version="1.0"?><!DOCTYPE s [<!ENTITY x SYSTEM "file:///etc/passwd">]><scene>&x;</scene>',
        },
        422,
        "scene.xml",
        "DOCTYPE",
    ),
    (
        "XML undeclared entity",
        {"kind": "mitsuba", "xml": '<scene><string name="a" value="&x;"/></scene>'},
        422,
        "scene.xml",
        "undefined entity",
    ),
    (
        "XML deep nesting",
        {"kind": "mitsuba", "xml": "<scene>" + '<bsdf type="twosided">' * 50 + "</bsdf>" * 50 + "</scene>"},
        413,
        "scene.xml",
        "deeper",
    ),
    ("deep nesting", _nested(40), 413, "scene.scene_dict.s.bsdf", "deeper than 16"),
    (
        "too many objects",
        _dict(**{f"s{i}": {"type": "sphere", "center": [i, 0, 0]} for i in range(11000)}),
        413,
        "scene.scene_dict.s",
        "more than 20000",
    ),
    (
        "Mitsuba refuses a property",
        _dict(x={"type": "sphere", "colour": 3}),
        422,
        "scene.scene_dict.x",
        "unreferenced property",
    ),
    (
        "two sources",
        {"kind": "mitsuba", "builtin": "cornell_box", "xml": "<scene/>"},
        422,
        "scene",
        "exactly one of builtin",
    ),
]


@pytest.mark.parametrize("name,scene,status,field,words", HOSTILE, ids=[h[0] for h in HOSTILE])
def test_hostile_and_bad_scenes_are_refused_naming_the_property(client, name, scene, status, field, words):
    body = request(scene, 4, {"kind": "pinhole", "focal_length_m": 1e-4}, 4, camera=CAM)
    r = client.post("/v1/captures", json=body)
    assert r.status_code == status, r.text
    detail = r.json()["detail"][0]
    assert detail["field"].startswith(field), detail
    assert words in detail["message"], detail
    assert "parser.cpp" not in detail["message"]


def test_mitsuba_messages_do_not_show_host_paths(client):
    bad = client.post("/v1/assets?format=obj", content=b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n")
    assert bad.status_code == 201
    aid = bad.json()["id"]
    r = client.post(
        "/v1/captures",
        json=request(
            _dict(m={"type": "obj", "filename": aid}), 4, {"kind": "pinhole", "focal_length_m": 1e-4}, 4, camera=CAM
        ),
    )
    assert r.status_code == 422
    msg = r.json()["detail"][0]["message"]
    assert "invalid vertex" in msg and aid in msg
    from service.scenes3d import assets

    assert assets.asset_dir() not in msg and "/" not in msg.replace(aid, "")


def test_other_bad_requests(client):
    scene = {"kind": "mitsuba", "builtin": "cornell_box"}
    cases = [
        (request(scene, 4, None, 4), 422, "optics"),
        (request({"kind": "uniform"}, 4, None, 4, camera=CAM), 422, "camera"),
        (request(scene, 4, {"kind": "pinhole"}, 4, camera={"origin": [0, 0, 1], "target": [0, 0, 1]}), 422, "camera"),
        (
            request(
                scene, 4, {"kind": "pinhole"}, 4, camera={"origin": [0, 0, 1], "target": [0, 0, 0], "up": [0, 0, 2]}
            ),
            422,
            "camera",
        ),
        (request(scene, 4, {"kind": "pinhole"}, 4, sampling={"method": "exact"}), 422, "sampling.method"),
        (request(_dict(s={"type": "sphere"}), 4, {"kind": "pinhole"}, 4), 422, "camera"),
        (request({"kind": "mitsuba", "builtin": "no_such"}, 4, {"kind": "pinhole"}, 4), 422, "scene.builtin"),
        ({"scene": scene, "sensor": {"kind": "retina"}}, 422, "scene.kind"),
    ]
    for body, status, field in cases:
        r = client.post("/v1/captures", json=body)
        assert r.status_code == status, (body, r.text)
        assert r.json()["detail"][0]["field"].startswith(field), (field, r.json())
    r = client.post(
        "/v1/captures",
        content=json.dumps(
            request(_dict(s={"type": "sphere", "radius": 1}), 4, {"kind": "pinhole"}, 4, camera=CAM)
        ).replace('"radius": 1', '"radius": NaN'),
        headers={"content-type": "application/json"},
    )
    assert r.status_code == 422 and r.json()["detail"][0]["field"] == "scene.scene_dict.s.radius"


def test_scene_sensor_gives_the_pose_and_its_film_is_never_allocated():
    """A description's own sensor sets the default camera; its (huge) film is dropped before loading."""
    scene = _dict(
        cam={
            "type": "perspective",
            "film": {"type": "hdrfilm", "width": 10**6, "height": 10**6},
            "to_world": {
                "type": "transform",
                "ops": [{"lookat": {"origin": [0, 0, 3], "target": [0, 0, 0], "up": [0, 1, 0]}}],
            },
        },
        sky={"type": "constant", "radiance": {"type": "uniform", "value": 2.0}},
    )
    r = capture(request(scene, 4, {"kind": "pinhole", "focal_length_m": 1.0}, 4))
    cam = r.plan["renderer"]["camera"]
    assert cam["source"] == "scene sensor" and np.allclose(cam["origin"], [0, 0, 3])
    np.testing.assert_allclose(r.mean, 2.0, rtol=1e-6)


# ---------------------------------------------------------------- endpoints
def test_scenes_endpoint_lists_the_builtins(client):
    from service.app.requests import MITSUBA_BUILTINS

    assert set(MITSUBA_BUILTINS) == set(BUILTINS)
    r = client.get("/v1/scenes")
    assert r.status_code == 200
    j = r.json()
    assert "mitsuba" in j["kinds"] and "uniform" in j["kinds"]
    assert [b["name"] for b in j["mitsuba"]["builtin"]] == list(BUILTINS)
    assert j["mitsuba"]["renderer"]["variant"] in (LLVM_VARIANT, SCALAR_VARIANT)
    one = client.get("/v1/scenes/cornell_box").json()
    assert one["scene_dict"]["type"] == "scene" and one["camera"]["origin"] == [0.0, 0.0, 3.9]
    assert client.get("/v1/scenes/nope").status_code == 404
    assert "/v1/scenes" in client.get("/openapi.json").json()["paths"]


def test_asset_upload_checks_and_use(client):
    from PIL import Image

    img = np.zeros((8, 8, 3), np.uint8)
    img[:, 4:] = 255
    buf = io.BytesIO()
    Image.fromarray(img).save(buf, "PNG")
    r = client.post("/v1/assets", content=buf.getvalue())
    assert r.status_code == 201, r.text
    info = r.json()
    assert info["format"] == "png" and info["details"] == {"width": 8, "height": 8}
    assert client.get(f"/v1/assets/{info['id']}").json()["bytes"] == len(buf.getvalue())
    bad = [
        (client.post("/v1/assets?format=png", content=b"GIF89a...."), 422, "body"),
        (client.post("/v1/assets", content=b"just text"), 422, "format"),
        (client.post("/v1/assets?format=spd", content=b"400 1\n390 2\n"), 422, "body"),
        (client.post("/v1/assets?format=obj", content=b"v 0 0 0\nmtllib ../../etc/x\ncall os.system\n"), 422, "body"),
    ]
    for resp, status, field in bad:
        assert resp.status_code == status and resp.json()["detail"][0]["field"] == field, resp.text
    with overridden(max_asset_bytes=1000):
        big = client.post("/v1/assets?format=spd", content=b"400 1\n" * 400)
    assert big.status_code == 413 and big.json()["detail"][0]["field"] == "body"
    # the uploaded picture as an emitting texture: left half black, right half bright
    scene = _dict(
        p={"type": "rectangle", "emitter": {"type": "area", "radiance": {"type": "bitmap", "filename": info["id"]}}}
    )
    r = client.post(
        "/v1/captures",
        json=request(scene, 4, {"kind": "pinhole", "focal_length_m": 4 * PITCH / 2 / 0.2}, 4, camera=CAM),
    )
    assert r.status_code == 200, r.text
    m = np.array(r.json()["mean"])
    assert np.all(m[:, 0] < 1e-6) and m[:, 3].min() > 0.5  # texels left of u = 0.4375 are black (bilinear)
    missing = client.post(
        "/v1/captures",
        json=request(_dict(m={"type": "obj", "filename": "asset:" + "0" * 64}), 4, {"kind": "pinhole"}, 4, camera=CAM),
    )
    assert missing.status_code == 422 and "no uploaded asset" in missing.json()["detail"][0]["message"]
    wrong = client.post(
        "/v1/captures",
        json=request(_dict(m={"type": "obj", "filename": info["id"]}), 4, {"kind": "pinhole"}, 4, camera=CAM),
    )
    assert wrong.status_code == 422 and wrong.json()["detail"][0]["field"] == "scene.scene_dict.m.filename"
    assert "png asset" in wrong.json()["detail"][0]["message"]
