"""Scenes from data (issue 14): image scenes with exact box integrals, RGB → spectrum, multispectral OpenEXR and
cubes, the ColorChecker — against direct enumeration of pixel overlaps and colour-science."""

from __future__ import annotations

import base64
import io
import math

import colour
import numpy as np
import OpenEXR
import pytest
from colour.constants import CONSTANT_K_M
from fastapi.testclient import TestClient
from PIL import Image

from api.app import create_app
from display_models.outputs import spectral_exr_name
from service import capture
from service.app.scene_data import color_checker_spectra, luminance_cd_m2
from service.app.scene_specs import ColorCheckerScene
from service.engine.errors import InputError
from service.engine.filters import make_filter
from service.engine.image_scenes import ImageScene
from service.engine.limits import Limits
from service.engine.spectra import cmfs
from service.scenes3d.config import overridden


def direct_box_mean(img, pitch, centre, x0, x1, y0, y1):
    """Mean over [x0, x1] × [y0, y1] by enumerating every pixel's overlap (the independent reference)."""
    h, w = img.shape[:2]
    xl = centre[0] - w * pitch / 2
    yt = centre[1] + h * pitch / 2
    px0 = xl + np.arange(w) * pitch
    py1 = yt - np.arange(h) * pitch
    ox = np.clip(np.minimum(x1, px0 + pitch) - np.maximum(x0, px0), 0, None)
    oy = np.clip(np.minimum(y1, py1) - np.maximum(y0, py1 - pitch), 0, None)
    return np.tensordot(oy[:, None] * ox[None, :], img, axes=([0, 1], [0, 1])) / ((x1 - x0) * (y1 - y0))


def site_boxes(rows, columns, pitch, fill=1.0):
    side = pitch * math.sqrt(fill)
    xc = (np.arange(columns) - (columns - 1) / 2) * pitch
    yc = ((rows - 1) / 2 - np.arange(rows)) * pitch
    X, Y = np.meshgrid(xc, yc)
    return X - side / 2, X + side / 2, Y - side / 2, Y + side / 2


# ---------------------------------------------------------------- the engine's exact box integral
@pytest.mark.parametrize("band_values", [1 << 22, 97])
def test_box_mean_equals_direct_enumeration_any_rectangle(band_values):
    rng = np.random.default_rng(3)
    img = rng.random((37, 53, 2))
    s = ImageScene(img, 1e-6, center_m=(2e-6, -3e-6), basis=_two(), band_values=band_values)
    r = rng.uniform(-40e-6, 40e-6, (200, 4))
    x0, x1 = np.minimum(r[:, 0], r[:, 1]), np.maximum(r[:, 0], r[:, 1])
    y0, y1 = np.minimum(r[:, 2], r[:, 3]), np.maximum(r[:, 2], r[:, 3])
    got = s.box_mean(x0, x1, y0, y1)
    ref = np.array([direct_box_mean(img, 1e-6, (2e-6, -3e-6), *a) for a in zip(x0, x1, y0, y1)])
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-13)


def _two():
    from service.engine.spectra import Spectrum

    return (Spectrum(np.array([400.0, 700.0]), np.ones(2)), Spectrum(np.array([400.0, 700.0]), np.array([0.0, 1.0])))


def test_image_finer_than_photosites_is_integrated_exactly():
    # 7.3 image pixels per photosite side, fill factor 0.6, off-centre: aliasing-prone, still the exact mean
    rng = np.random.default_rng(5)
    img = rng.random((300, 290))
    pitch_img, pitch = 5e-6 / 7.3, 5e-6
    r = capture(
        {
            "scene": {
                "kind": "image",
                "values": img.tolist(),
                "pixel_pitch_m": pitch_img,
                "center_m": [1.1e-6, -0.7e-6],
                "mean_luminance_cd_m2": None,
            },
            "sensor": {"kind": "ccd", "rows": 24, "columns": 30, "pitch_m": pitch, "fill_factor": 0.6},
            "output_quantity": "filtered_radiance",
        }
    )
    assert r.plan["method"] == "exact" and r.plan["dimensions"]["area"]["status"] == "exact"
    assert r.plan["scene"]["box_integral"].startswith("exact")
    assert "summed-area table" in r.plan["dimensions"]["area"]["reason"]
    boxes = zip(*(b.ravel() for b in site_boxes(24, 30, pitch, 0.6)))
    ref = np.array([direct_box_mean(img, pitch_img, (1.1e-6, -0.7e-6), *b) for b in boxes]).reshape(24, 30)
    np.testing.assert_allclose(r.mean, ref, rtol=1e-12, atol=1e-14)
    assert np.all(r.std_error == 0)


def test_image_coarser_than_photosites_is_blocky():
    img = np.array([[0.1, 0.4], [0.9, 0.2]])
    r = capture(
        {
            "scene": {"kind": "image", "values": img.tolist(), "width_m": 8e-5, "mean_luminance_cd_m2": None},
            "sensor": {"kind": "ccd", "rows": 8, "columns": 8, "pitch_m": 1e-5},
            "output_quantity": "filtered_radiance",
        }
    )
    np.testing.assert_allclose(r.mean, np.kron(img, np.ones((4, 4))), rtol=1e-14)


def test_one_by_one_image():
    r = capture(
        {
            "scene": {"kind": "image", "values": [[0.25]], "width_m": 1e-5, "mean_luminance_cd_m2": None},
            "sensor": {"kind": "ccd", "rows": 4, "columns": 4, "pitch_m": 5e-6},
            "output_quantity": "filtered_radiance",
        }
    )
    # the 10 µm pixel covers the central 2 × 2 photosites; the rest see the black outside
    expected = np.zeros((4, 4))
    expected[1:3, 1:3] = 0.25
    np.testing.assert_array_equal(r.mean, expected)


def test_other_filters_sample_and_converge_to_the_filtered_image():
    img = np.random.default_rng(1).random((6, 6))
    spec = {"kind": "image", "values": img.tolist(), "width_m": 6e-5, "mean_luminance_cd_m2": None}
    tent = {**spec, "reconstruction": {"name": "tent"}}
    r = capture(
        {
            "scene": tent,
            "sensor": {"kind": "ccd", "rows": 3, "columns": 3, "pitch_m": 2e-5},
            "sampling": {"samples_per_pixel": 4096, "seed": 2},
            "output_quantity": "filtered_radiance",
        }
    )
    assert r.plan["dimensions"]["area"]["status"] == "sampled"
    # reference: the tent-reconstructed image averaged over each photosite on a fine midpoint grid
    scene = ImageScene(img, 1e-5, reconstruction=make_filter("tent"))
    n = 200
    ref = np.empty((3, 3))
    for i, j in np.ndindex(3, 3):
        xc, yc = (j - 1) * 2e-5, (1 - i) * 2e-5
        g = ((np.arange(n) + 0.5) / n - 0.5) * 2e-5
        X, Y = np.meshgrid(xc + g, yc + g)
        ref[i, j] = scene.radiance(X, Y).mean()
    assert np.all(np.abs(r.mean - ref) < 5 * r.std_error + 1e-9)


# ---------------------------------------------------------------- bad input
@pytest.fixture(scope="module")
def client(tmp_path_factory):
    with overridden(asset_dir=str(tmp_path_factory.mktemp("assets"))):
        yield TestClient(create_app(limits=Limits()), raise_server_exceptions=False)


def _capture_body(scene, **kw):
    return {
        "scene": scene,
        "sensor": {"kind": "ccd", "rows": 8, "columns": 8, "pitch_m": 5e-6},
        "output_quantity": kw.pop("quantity", "dn"),
        **kw,
    }


@pytest.mark.parametrize("bad", ["NaN", "Infinity", "-1.0"])
def test_nan_inf_negative_inline_are_422_naming_the_field(client, bad):
    content = '{"scene": {"kind": "image", "width_m": 4e-5, "values": [[0.5, ' + bad + ']]}, "sensor": {"kind": "ccd"}}'
    resp = client.post("/v1/captures", content=content, headers={"content-type": "application/json"})
    assert resp.status_code == 422, resp.text
    assert any(d["field"].startswith("scene.values") for d in resp.json()["detail"]), resp.json()


@pytest.mark.parametrize("bad", [np.nan, np.inf, -0.5])
def test_nan_inf_negative_in_an_asset_are_422_naming_the_source(client, bad):
    arr = np.full((4, 4), 0.5, dtype=np.float32)
    arr[2, 3] = bad
    buf = io.BytesIO()
    np.save(buf, arr)
    up = client.post("/v1/assets", content=buf.getvalue())
    assert up.status_code == 201, up.text
    resp = client.post(
        "/v1/captures", json=_capture_body({"kind": "image", "source": up.json()["id"], "width_m": 4e-5})
    )
    assert resp.status_code == 422, resp.text
    (d,) = resp.json()["detail"]
    assert d["field"] == "scene.source" and "row 2, column 3" in d["message"], d


def test_unknown_asset_and_too_large_image_are_refused(client):
    resp = client.post(
        "/v1/captures", json=_capture_body({"kind": "image", "source": "asset:" + "0" * 64, "width_m": 1})
    )
    assert resp.status_code == 422 and resp.json()["detail"][0]["field"] == "scene.source"
    small = TestClient(create_app(limits=Limits(max_scene_image_values=3)), raise_server_exceptions=False)
    resp = small.post("/v1/captures", json=_capture_body({"kind": "image", "values": [[1, 2], [3, 4]], "width_m": 1}))
    assert resp.status_code == 413 and resp.json()["detail"][0]["field"] == "scene.values"


# ---------------------------------------------------------------- RGB photographs → spectra
def _png(rgb: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(rgb.astype(np.uint8), "RGB").save(buf, format="PNG")
    return buf.getvalue()


def test_srgb_png_becomes_mallett_spectra_with_the_right_colour_and_luminance(client):
    rgb = np.array([[[200, 30, 40], [20, 180, 60]], [[30, 60, 220], [128, 128, 128]]], dtype=np.uint8)
    up = client.post("/v1/assets", content=_png(rgb))
    assert up.status_code == 201
    spec = {"kind": "image", "source": up.json()["id"], "width_m": 2e-5}
    from service.app.scene_data import build_image_scene
    from service.app.scene_specs import ImageScene as Spec

    with overridden():
        scene, info = build_image_scene(Spec(**spec), Limits())
    assert info["mean_luminance_cd_m2"] == pytest.approx(100.0, rel=1e-9)
    linear = colour.cctf_decoding(rgb / 255.0, function="sRGB")
    wl = np.arange(380.0, 781.0, 1.0)
    basis = np.stack([b(wl) for b in scene.spectral_basis], axis=-1)
    for i, j in np.ndindex(2, 2):
        sd = colour.SpectralDistribution(basis @ linear[i, j], wl)
        xyz = colour.sd_to_XYZ(sd, method="Integration", k=CONSTANT_K_M)  # absolute, cd/m²
        # chromaticity of the emitted light equals that of the pixel's sRGB colour (Mallett's round trip)
        target = colour.sRGB_to_XYZ(linear[i, j], apply_cctf_decoding=False)
        np.testing.assert_allclose(xyz / xyz.sum(), target / target.sum(), atol=2e-3)


def test_photograph_captured_by_the_imx363(client):
    yy, xx = np.mgrid[0:64, 0:96]
    rgb = np.stack([xx * 255 // 95, yy * 255 // 63, np.full_like(xx, 90)], axis=-1).astype(np.uint8)
    up = client.post("/v1/assets", content=_png(rgb))
    body = {
        "scene": {"kind": "image", "source": up.json()["id"], "width_m": 0.02},  # fills the 90 µm crop at 1 m
        "sensor": {"preset": "imx363", "rows": 48, "columns": 64},
        "optics": {"kind": "thin_lens", "focal_length_m": 4.38e-3, "f_number": 1.7, "scene_distance_m": 1.0},
        "sampling": {"samples_per_pixel": 8, "seed": 1},
        "exposure_s": 0.01,
        "output_quantity": "dn",
    }
    r = client.post("/v1/captures", json=body)
    assert r.status_code == 200, r.text
    out = r.json()
    dn = np.asarray(out["mean"])
    assert 64 < dn.mean() < 1023 and np.mean(dn >= 1023) == 0  # neither blank nor saturated
    assert not [w for w in out["plan"]["warnings"] if w["code"] in ("clipped", "defocus_blur")]
    # R photosites (RGGB: row 0, column 0) brighten left to right as the red ramp does
    red = dn[0::2, 0::2] - 64  # black level
    assert red[:, -4:].mean() > 3 * red[:, :4].mean()


# ---------------------------------------------------------------- multispectral
def _spectral_exr(path, cube, wl):
    chans = {"S0." + spectral_exr_name(w): cube[..., j].astype(np.float32) for j, w in enumerate(wl)}
    header = {"spectralLayoutVersion": "1.0", "emissiveUnits": "W.m^-2.sr^-1"}
    OpenEXR.File(header, chans).write(str(path))


def test_spectral_exr_through_a_mono_sensor_matches_direct_integration(client, tmp_path):
    wl = np.array([400.0, 450.5, 500.0, 550.0, 600.0, 650.0, 700.0])
    spd = np.array([1.0, 2.0, 4.0, 3.0, 2.5, 1.0, 0.5]) * 1e-3
    cube = np.broadcast_to(spd, (6, 6, wl.size)).copy()
    cube[:3] *= 2.0  # top half twice as bright
    path = tmp_path / "s.exr"
    _spectral_exr(path, cube, wl)
    up = client.post("/v1/assets", content=path.read_bytes())
    assert up.status_code == 201, up.text
    body = {
        "scene": {"kind": "image", "source": up.json()["id"], "width_m": 3e-5, "mean_luminance_cd_m2": None},
        "sensor": {"kind": "ccd", "rows": 6, "columns": 6, "pitch_m": 5e-6, "wavelength_range_nm": [420, 680]},
        "output_quantity": "filtered_radiance",
    }
    r = client.post("/v1/captures", json=body).json()
    # photon-weighted mean over 420–680 nm of the piecewise-linear spectrum, on a fine grid (trapezoid)
    g = np.linspace(420, 680, 260001)
    ref = np.trapezoid(np.interp(g, wl, spd) * g, g) / np.trapezoid(g, g)
    m = np.asarray(r["mean"])
    np.testing.assert_allclose(m[3:], ref, rtol=1e-6)
    np.testing.assert_allclose(m[:3], 2 * ref, rtol=1e-6)
    assert r["plan"]["method"] == "exact" and r["plan"]["scene"]["channels"] == wl.size


def test_npz_cube_with_its_wavelengths(client):
    wl = np.linspace(400, 700, 31)
    cube = np.random.default_rng(2).random((5, 4, 31))
    buf = io.BytesIO()
    np.savez(buf, levels=cube, wavelengths_nm=wl)
    up = client.post("/v1/assets", content=buf.getvalue())
    assert up.status_code == 201, up.text
    body = _capture_body({"kind": "image", "source": up.json()["id"], "pixel_pitch_m": 5e-6}, quantity="electrons")
    r = client.post("/v1/captures", json=body)
    assert r.status_code == 200, r.text
    assert r.json()["plan"]["scene"]["mean_luminance_cd_m2"] == pytest.approx(100.0, rel=1e-9)


# ---------------------------------------------------------------- the ColorChecker
def test_color_checker_patch_luminances_match_colour_science():
    # a mono sensor whose QE ∝ ȳ(λ)/λ makes filtered radiance ∝ luminance: F = ∫Lȳ/∫ȳ
    ybar = cmfs()[1]
    wl = np.arange(380.0, 781.0, 1.0)
    q = ybar(wl) / wl
    q = q / q.max() * 0.9
    r = capture(
        {
            "scene": {"kind": "color_checker", "illuminant": "D65", "illuminance_lux": 300.0, "width_m": 6e-5},
            "sensor": {
                "kind": "ccd",
                "rows": 4,
                "columns": 6,
                "pitch_m": 1e-5,
                "fill_factor": 0.5,
                "qe_curves": {"mono": {"wavelengths_nm": wl.tolist(), "values": q.tolist()}},
            },
            "output_quantity": "filtered_radiance",
        }
    )
    lum = r.mean * CONSTANT_K_M * np.trapezoid(ybar(np.arange(380.0, 781.0, 0.01)), dx=0.01)
    d65 = colour.SDS_ILLUMINANTS["D65"]
    expected = []
    shape = colour.SpectralShape(380, 780, 1)
    for name, sd in colour.SDS_COLOURCHECKERS["BabelColor Average"].items():
        # our spectra are piecewise linear between their samples: interpolate the 5-nm data linearly too
        sd = sd.copy().interpolate(shape, interpolator=colour.LinearInterpolator)
        y = colour.sd_to_XYZ(sd, illuminant=d65, method="Integration")[1] / 100.0  # luminance factor
        expected.append(y * 300.0 / math.pi)
    np.testing.assert_allclose(lum.ravel(), expected, rtol=2e-3)
    assert r.plan["method"] == "exact"


def test_color_checker_white_patch_luminance():
    names, spds = color_checker_spectra(ColorCheckerScene(kind="color_checker", illuminance_lux=500.0))
    assert names[18] == "white 9.5 (.05 D)" and len(spds) == 24
    rho = (
        colour.sd_to_XYZ(
            colour.SDS_COLOURCHECKERS["BabelColor Average"][names[18]],
            illuminant=colour.SDS_ILLUMINANTS["D65"],
            method="Integration",
        )[1]
        / 100
    )
    assert luminance_cd_m2(spds[18]) == pytest.approx(500.0 / math.pi * rho, rel=2e-3)


def test_inline_base64_exr_rgb_absolute_white_luminance():
    rgb = np.ones((2, 2, 3), dtype=np.float32)
    import tempfile

    with tempfile.NamedTemporaryFile(suffix=".exr") as fh:
        OpenEXR.File({"whiteLuminance": 80.0}, {c: rgb[..., i] for i, c in enumerate("RGB")}).write(fh.name)
        data = open(fh.name, "rb").read()
    from service.app.scene_data import build_image_scene
    from service.app.scene_specs import ImageScene as Spec

    scene, info = build_image_scene(
        Spec(
            kind="image",
            data_base64=base64.b64encode(data).decode(),
            format="exr",
            width_m=1e-5,
            mean_luminance_cd_m2=None,
        ),
        Limits(),
    )
    assert info["mean_luminance_cd_m2"] == pytest.approx(80.0, rel=1e-9)


# ---------------------------------------------------------------- a 16384 × 16384 image, bounded memory
@pytest.mark.slow
def test_16384_squared_image_streams_with_bounded_memory(tmp_path):
    import tracemalloc

    n = 16384
    path = tmp_path / "big.npy"
    mm = np.lib.format.open_memmap(path, mode="w+", dtype=np.float32, shape=(n, n))
    rng = np.random.default_rng(0)
    for r0 in range(0, n, 1024):
        mm[r0 : r0 + 1024] = rng.random((1024, n), dtype=np.float32)
    mm.flush()
    del mm
    img = np.load(path, mmap_mode="r")
    tracemalloc.start()
    scene = ImageScene(img, 1e-7)  # 1.6384 mm wide; the full summed-area table would be 2 GiB
    x0, x1, y0, y1 = site_boxes(16, 16, 1e-4)
    got = scene.box_mean(x0, x1, y0, y1)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak < 400 * 2**20, peak / 2**20  # bands of 2²² values, not the image or its table
    # every photosite covers exactly 1000 × 1000 image pixels: direct sums of the memory-mapped image
    for i, j in [(0, 0), (7, 9), (15, 15)]:
        r0, c0 = 192 + 1000 * i, 192 + 1000 * j
        ref = float(np.asarray(img[r0 : r0 + 1000, c0 : c0 + 1000], dtype=np.float64).mean())
        assert got[i, j] == pytest.approx(ref, rel=1e-12)


# ---------------------------------------------------------------- raster decoding
def _upload(client, data: bytes) -> str:
    up = client.post("/v1/assets", content=data)
    assert up.status_code == 201, up.text
    return up.json()["id"]


def test_sixteen_bit_grey_png_and_tiff_decode_by_their_transfer_function(client):
    from service.app.scene_data import decode_image
    from service.app.scene_specs import ImageScene as Spec

    codes = np.array([[0, 1000], [30000, 65535]], dtype=np.uint16)
    for fmt in ("PNG", "TIFF"):
        buf = io.BytesIO()
        Image.fromarray(codes).save(buf, format=fmt)
        ref = _upload(client, buf.getvalue())
        for tf, expected in (
            ("srgb", colour.cctf_decoding(codes / 65535.0, function="sRGB")),
            ("linear", codes / 65535.0),
        ):
            dec = decode_image(Spec(kind="image", source=ref, width_m=1e-5, transfer_function=tf), Limits())
            np.testing.assert_allclose(dec.lut[dec.levels], expected, rtol=1e-12, atol=1e-15)


def test_sixteen_bit_colour_png_is_refused_not_truncated(client):
    import struct
    import zlib

    a = np.array([[[1000, 30000, 65535], [5, 6, 7]]], dtype=">u2")
    raw = b"".join(b"\x00" + row.tobytes() for row in a)

    def chunk(t, d):
        return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d) & 0xFFFFFFFF)

    png = (
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", struct.pack(">IIBBBBB", 2, 1, 16, 2, 0, 0, 0))
        + chunk(b"IDAT", zlib.compress(raw))
        + chunk(b"IEND", b"")
    )
    resp = client.post(
        "/v1/captures", json=_capture_body({"kind": "image", "source": _upload(client, png), "width_m": 1})
    )
    assert resp.status_code == 422 and "16-bit colour" in resp.json()["detail"][0]["message"]


def test_jpeg_and_rgba_png_decode_to_linear_rgb(client):
    from service.app.scene_data import decode_image
    from service.app.scene_specs import ImageScene as Spec

    rgba = np.zeros((4, 4, 4), dtype=np.uint8)
    rgba[..., 0], rgba[..., 3] = 200, 128
    buf = io.BytesIO()
    Image.fromarray(rgba, "RGBA").save(buf, format="PNG")
    dec = decode_image(Spec(kind="image", source=_upload(client, buf.getvalue()), width_m=1e-5), Limits())
    assert dec.kind == "rgb" and "alpha dropped" in dec.note
    assert dec.lut[dec.levels][0, 0, 0] == pytest.approx(colour.cctf_decoding(200 / 255, function="sRGB"))
    buf = io.BytesIO()
    Image.fromarray(np.full((8, 8, 3), 128, dtype=np.uint8), "RGB").save(buf, format="JPEG", quality=95)
    dec = decode_image(Spec(kind="image", source=_upload(client, buf.getvalue()), width_m=1e-5), Limits())
    assert dec.kind == "rgb" and abs(int(dec.levels[4, 4, 1]) - 128) <= 2


def test_reflective_spectral_exr_is_lit_by_the_illuminant(tmp_path):
    from service.app.scene_data import build_image_scene
    from service.app.scene_specs import ImageScene as Spec

    wl = np.arange(400.0, 701.0, 10.0)
    cube = np.full((2, 2, wl.size), 0.6, dtype=np.float32)
    cube[1] = 0.2
    path = tmp_path / "t.exr"
    OpenEXR.File(
        {"spectralLayoutVersion": "1.0"}, {f"T.{w:g}nm": np.ascontiguousarray(cube[..., j]) for j, w in enumerate(wl)}
    ).write(str(path))
    data = base64.b64encode(path.read_bytes()).decode()
    scene, info = build_image_scene(Spec(kind="image", data_base64=data, format="exr", width_m=1e-5), Limits())
    assert "reflective" in info["decoded"] and info["mean_luminance_cd_m2"] == pytest.approx(100.0, rel=1e-9)
    g = np.arange(400.0, 701.0, 1.0)
    top = sum(0.6 * b(g) for b in scene.spectral_basis)
    xyz = colour.sd_to_XYZ(colour.SpectralDistribution(top, g), method="Integration", k=CONSTANT_K_M)
    # a flat reflectance under D65 has D65's chromaticity (over 400–700 nm); the two rows' luminances are 3 : 1
    np.testing.assert_allclose(
        colour.XYZ_to_xy(xyz), colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["D65"], atol=3e-3
    )
    assert xyz[1] == pytest.approx(100.0 * 0.6 / 0.4, rel=1e-3)


def test_malformed_spectral_channel_is_refused(tmp_path):
    from service.app.scene_data import build_image_scene
    from service.app.scene_specs import ImageScene as Spec

    path = tmp_path / "bad.exr"
    OpenEXR.File({}, {"S0.450.5nm": np.ones((2, 2), dtype=np.float32)}).write(str(path))
    data = base64.b64encode(path.read_bytes()).decode()
    with pytest.raises(InputError) as exc:
        build_image_scene(Spec(kind="image", data_base64=data, format="exr", width_m=1e-5), Limits())
    assert exc.value.field == "scene.data_base64" and "S0.450.5nm" in exc.value.message
