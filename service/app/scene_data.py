"""Scenes from data: decode an image scene's file or numbers into levels and a spectral basis, and lay out the
ColorChecker.  File formats live here (the engine takes arrays: :class:`service.engine.image_scenes.ImageScene`).

Decoding:

- **PNG / JPEG / TIFF** (Pillow): 8-bit (grey, RGB, RGBA — alpha dropped — and palette images) and 16-bit grey.
  Code values stay integers and a lookup table holds the transfer function's decoding to linear (sRGB,
  IEC 61966-2-1, unless stated; colour-science's ``cctf_decoding``), so an 8-bit image costs one byte a value.
  Pillow decodes 16-bit colour PNG/TIFF to 8 bits, so those are refused (send OpenEXR or .npy).
- **OpenEXR**: a ``Y`` channel (grey), ``R``, ``G``, ``B`` (linear RGB), or spectral channels ``S0.<λ>nm``
  (the layout of Fichet et al. 2021, as colour-science's ``read_spectral_image_Fichet2021`` reads it:
  ``,`` as decimal separator; emissive values in W·m⁻²·sr⁻¹ per nm).  The standard ``whiteLuminance``
  attribute (cd/m² of RGB (1, 1, 1)) gives absolute RGB units.
- **.npy / .npz**: a (rows, columns[, channels]) array; a spectral cube's band centres come from the request's
  ``wavelengths_nm`` or the .npz's own ``wavelengths_nm`` array (the levels in ``levels``, or the one other
  array).

RGB → spectrum: **Mallett & Yuksel (2019)**, colour-science's ``MSDS_BASIS_FUNCTIONS_sRGB_MALLETT2019``.  Its
reflectance is *linear* in RGB — ρ(λ) = R·b_R(λ) + G·b_G(λ) + B·b_B(λ) — so an RGB image is three level
maps on three basis spectra b_c(λ)·E(λ) (E the illuminant): the box integral over a photosite stays exact
(summed-area tables of R, G and B) and so does the wavelength integral against any QE curve.  Jakob &
Hanika (2019) fit a sigmoid-polynomial spectrum per colour, which is smoother but not linear in RGB: every
pixel would need its own spectrum and neither integral would stay in closed form.  Mallett & Yuksel's
reflectances lie in [0, 1] for every RGB in the sRGB gamut's [0, 1]³ (energy-conserving), and round-trip to
the sRGB colour under D65.

Scale: by default the image is scaled so that its mean luminance K_m ∫ L ȳ dλ (K_m = 683 lm/W) is
``mean_luminance_cd_m2`` (100 cd/m²); with ``mean_luminance_cd_m2: null`` the levels are absolute (× scale).

References
----------
Mallett, I. & Yuksel, C. (2019). Spectral primary decomposition for rendering with sRGB reflectance.
*Eurographics Symposium on Rendering — DL-only and Industry Track*, 7–16.
https://doi.org/10.2312/sr.20191216

Jakob, W. & Hanika, J. (2019). A low-dimensional function space for efficient spectral upsampling.
*Computer Graphics Forum (Eurographics 2019)*, 38(2), 147–155. https://doi.org/10.1111/cgf.13626

Fichet, A., Pacanowski, R. & Wilkie, A. (2021). An OpenEXR layout for spectral images. *Journal of Computer
Graphics Techniques*, 10(3), 1–18. http://jcgt.org/published/0010/03/01/

IEC (1999). IEC 61966-2-1: Multimedia systems and equipment — Colour measurement and management — Part 2-1:
Default RGB colour space — sRGB.

McCamy, C. S., Marcus, H. & Davidson, J. G. (1976). A color-rendition chart. *Journal of Applied
Photographic Engineering*, 2(3), 95–99.
"""

from __future__ import annotations

import base64
import binascii
import io
import math
import os
import re
import zipfile

import colour
import numpy as np
from colour.constants import CONSTANT_K_M
from colour.io.fichet2021 import PATTERN_FICHET2021, match_groups_to_nm

from service.app.scene_specs import ColorCheckerScene, ImageScene
from service.app.settings import get_settings
from service.engine import spectra
from service.engine.errors import InputError, LimitError
from service.engine.filters import make_filter
from service.engine.image_scenes import ImageScene as EngineImage
from service.engine.limits import Limits
from service.scenes3d import assets

__all__ = ["build_color_checker", "build_image_scene", "decode_image"]

# channel names of a spectral OpenEXR, matched as colour-science's reader matches them (Fichet et al. 2021)
_EMISSIVE = re.compile(rf"^S0\.*{PATTERN_FICHET2021}$")
_REFLECTIVE = re.compile(rf"^T\.*{PATTERN_FICHET2021}$")
_TRANSFER = {"srgb": "sRGB", "gamma_2.2": "Gamma 2.2", "bt1886": "ITU-R BT.1886"}


class Decoded:
    """Levels (H, W, K) or integer codes with a lut, what the channels are, and header facts."""

    def __init__(self, levels, kind: str, lut=None, wavelengths_nm=None, white_luminance=None, note: str = ""):
        self.levels = levels
        self.kind = kind  # "grey", "rgb" or "spectral"
        self.lut = lut
        self.wavelengths_nm = wavelengths_nm
        self.white_luminance = white_luminance
        self.note = note


# ---------------------------------------------------------------- decoding
def _field(spec: ImageScene) -> str:
    return "scene." + ("source" if spec.source else "data_base64" if spec.data_base64 else "values")


def _check_size(shape, field: str, limits: Limits) -> None:
    n = int(np.prod(shape))
    if n > limits.max_scene_image_values:
        raise LimitError(
            field, f"{' × '.join(map(str, shape))} = {n} values exceed the limit of {limits.max_scene_image_values}"
        )


def _lut(bits: int, transfer: str) -> np.ndarray:
    codes = np.arange(2**bits, dtype=np.float64) / (2**bits - 1)
    if transfer == "linear":
        return codes
    return np.asarray(colour.cctf_decoding(codes, function=_TRANSFER[transfer]), dtype=np.float64)


def _decode_raster(data: bytes, fmt: str, spec: ImageScene, field: str, limits: Limits) -> Decoded:
    # Pillow is an optional heavy dependency: imported only to decode an image scene
    from PIL import Image  # noqa: PLC0415

    transfer = spec.transfer_function or "srgb"
    try:
        im = Image.open(io.BytesIO(data))
        w, h = im.size
    except Exception as exc:  # noqa: BLE001 - any decoder failure is bad input
        raise InputError(field, f"not a readable {fmt} image ({type(exc).__name__})") from None
    with im:
        mode = im.mode
        if mode in ("I;16", "I;16B", "I;16L", "I"):
            _check_size((h, w), field, limits)
            codes = np.asarray(im).astype(np.uint16 if mode != "I" else np.int64)
            if mode == "I" and (codes.min() < 0 or codes.max() > 65535):
                raise InputError(field, "32-bit integer images are not supported (16-bit at most)")
            return Decoded(codes.astype(np.uint16), "grey", _lut(16, transfer), note=f"16-bit grey, {transfer}")
        if mode == "F":
            _check_size((h, w), field, limits)
            return Decoded(np.asarray(im, dtype=np.float64), "grey", note="32-bit float grey (linear)")
        info = im.info
        if fmt in ("png", "tiff") and _sixteen_bit_colour(data, fmt, info):
            raise InputError(
                field,
                "16-bit colour PNG/TIFF: Pillow decodes these to 8 bits; send OpenEXR or .npy for more than 8 bits",
            )
        if mode in ("1", "L", "LA"):
            _check_size((h, w), field, limits)
            return Decoded(np.asarray(im.convert("L")), "grey", _lut(8, transfer), note=f"8-bit grey, {transfer}")
        _check_size((h, w, 3), field, limits)
        rgb = np.asarray(im.convert("RGB"))
        dropped = " (alpha dropped)" if "A" in mode or "transparency" in info else ""
        return Decoded(rgb, "rgb", _lut(8, transfer), note=f"8-bit RGB, {transfer}{dropped}")


def _sixteen_bit_colour(data: bytes, fmt: str, info: dict) -> bool:
    if fmt == "png" and len(data) > 26 and data[12:16] == b"IHDR":
        return data[24] == 16 and data[25] in (2, 6)
    return False


def _decode_exr(path: str, spec: ImageScene, field: str, limits: Limits) -> Decoded:
    # OpenEXR is an optional heavy dependency: imported only to decode an image scene
    import OpenEXR  # noqa: PLC0415

    try:  # the header first: channels × pixels are bounded before anything is decoded
        head = OpenEXR.File(path, header_only=True).header()
        (x0, y0), (x1, y1) = head["dataWindow"]
        n_channels = len(head.get("channels") or [])
    except Exception as exc:  # noqa: BLE001
        raise InputError(field, f"not a readable OpenEXR file ({type(exc).__name__})") from None
    _check_size((int(y1) - int(y0) + 1, int(x1) - int(x0) + 1, n_channels), field, limits)
    try:
        f = OpenEXR.File(path, separate_channels=True)
        header = f.header()
        channels = f.channels()
    except Exception as exc:  # noqa: BLE001
        raise InputError(field, f"not a readable OpenEXR file ({type(exc).__name__})") from None
    white = header.get("whiteLuminance")
    emissive: dict[float, str] = {}
    reflective: dict[float, str] = {}
    for name in channels:
        for pattern, found in ((_EMISSIVE, emissive), (_REFLECTIVE, reflective)):
            m = pattern.match(name)
            if m:
                try:
                    found[float(match_groups_to_nm(m.group(1).replace(",", "."), m.group(3) or "", m.group(4)))] = name
                except ValueError:
                    raise InputError(field, f"spectral channel {name[:40]!r}: unreadable wavelength") from None
        if name.startswith(("S0.", "T.")) and name not in emissive.values() and name not in reflective.values():
            raise InputError(
                field,
                f"spectral channel {name[:40]!r} is not S0.<λ><unit> / T.<λ><unit> (Fichet et al. "
                "2021: e.g. S0.550,5nm, ',' as decimal separator)",
            )
    for found, kind in ((emissive, "spectral"), (reflective, "reflectance")):
        if found:
            wl = sorted(found)
            if wl[0] < 100 or wl[-1] > 3000:
                raise InputError(field, f"spectral channels at {wl[0]:g}–{wl[-1]:g} nm: expected 100–3000 nm")
            first = channels[found[wl[0]]].pixels
            _check_size(first.shape + (len(wl),), field, limits)
            cube = np.stack([np.asarray(channels[found[w]].pixels, dtype=np.float32) for w in wl], axis=-1)
            what = "emissive S0" if kind == "spectral" else "reflective T"
            return Decoded(
                cube,
                kind,
                wavelengths_nm=np.asarray(wl),
                note=f"spectral OpenEXR, {what} channels (Fichet et al. 2021)",
            )
    if all(c in channels for c in "RGB"):
        _check_size(channels["R"].pixels.shape + (3,), field, limits)
        rgb = np.stack([np.asarray(channels[c].pixels, dtype=np.float32) for c in "RGB"], axis=-1)
        return Decoded(rgb, "rgb", white_luminance=None if white is None else float(white), note="OpenEXR RGB")
    if "Y" in channels:
        y = np.asarray(channels["Y"].pixels, dtype=np.float32)
        _check_size(y.shape, field, limits)
        return Decoded(y, "grey", white_luminance=None if white is None else float(white), note="OpenEXR Y")
    raise InputError(
        field, f"the OpenEXR file has no Y, R/G/B, S0.<λ>nm or T.<λ>nm channels (has {', '.join(channels)[:200]})"
    )


def _decode_array(data: bytes, fmt: str, spec: ImageScene, field: str, limits: Limits) -> Decoded:
    wl = spec.wavelengths_nm
    try:
        if fmt == "npz":
            with zipfile.ZipFile(io.BytesIO(data)) as z:
                names = [n[:-4] for n in z.namelist() if n.endswith(".npy")]
            with np.load(io.BytesIO(data), allow_pickle=False) as z:
                if "wavelengths_nm" in names:
                    wl = [float(v) for v in np.asarray(z["wavelengths_nm"], dtype=np.float64).ravel()]
                others = [n for n in names if n != "wavelengths_nm"]
                key = "levels" if "levels" in others else (others[0] if len(others) == 1 else None)
                if key is None:
                    raise InputError(field, "a .npz needs one array (or 'levels') beside 'wavelengths_nm'")
                arr = z[key]
        else:
            arr = np.load(io.BytesIO(data), allow_pickle=False)
    except (ValueError, OSError, zipfile.BadZipFile, EOFError) as exc:
        raise InputError(field, f"not a readable .{fmt} array ({type(exc).__name__})") from None
    return _from_array(arr, wl, field, limits, f".{fmt} array")


def _from_array(arr, wl, field: str, limits: Limits, what: str) -> Decoded:
    arr = np.asarray(arr)
    if arr.ndim not in (2, 3) or not (np.issubdtype(arr.dtype, np.number) and not np.iscomplexobj(arr)):
        raise InputError(field, f"{what}: expected a real (rows, columns[, channels]) array, got {arr.shape}")
    _check_size(arr.shape, field, limits)
    arr = arr.astype(np.float64) if arr.dtype != np.float32 else arr
    k = 1 if arr.ndim == 2 else arr.shape[2]
    if wl is not None:
        if k != len(wl):
            raise InputError(field, f"{k} channels but {len(wl)} wavelengths_nm")
        wla = np.asarray(wl, dtype=np.float64)
        if np.any(np.diff(wla) <= 0) or wla[0] < 100 or wla[-1] > 3000:
            raise InputError(field, "wavelengths_nm must be strictly increasing within 100–3000 nm")
        return Decoded(arr if arr.ndim == 3 else arr[..., None], "spectral", wavelengths_nm=wla, note=what)
    if k == 1:
        return Decoded(arr if arr.ndim == 2 else arr[..., 0], "grey", note=what)
    if k == 3:
        return Decoded(arr, "rgb", note=what)
    raise InputError(field, f"{what}: {k} channels: give 1 (grey), 3 (linear RGB) or wavelengths_nm (spectral)")


def decode_image(spec: ImageScene, limits: Limits) -> Decoded:
    """Decode the image of an image-scene spec (asset, inline file or values); InputError / LimitError naming
    the field for anything unreadable, too large, non-finite or negative."""
    field = _field(spec)
    if spec.values is not None:
        arr = np.asarray(spec.values, dtype=np.float64) if _rectangular(spec.values) else None
        if arr is None:
            raise InputError(field, "values must be a rectangular [rows][columns] or [rows][columns][channels] array")
        dec = _from_array(arr, spec.wavelengths_nm, field, limits, "values")
    else:
        if spec.source is not None:
            get_settings()  # configures the asset store
            path = assets.resolve(spec.source, field)
            a = assets.info(spec.source)
            fmt = a.format if a is not None else ""
            with open(path, "rb") as fh:
                data = fh.read()
        else:
            try:
                data = base64.b64decode(spec.data_base64 or "", validate=True)
            except (binascii.Error, ValueError):
                raise InputError(field, "not valid base64") from None
            fmt = spec.format or ""
            path = ""
        if fmt in ("png", "jpeg", "tiff"):
            dec = _decode_raster(data, fmt, spec, field, limits)
        elif fmt == "exr":
            if path:
                dec = _decode_exr(path, spec, field, limits)
            else:
                tmp = assets.scratch_path(".exr")  # inside the service's directory
                try:
                    with open(tmp, "wb") as fh:
                        fh.write(data)
                    dec = _decode_exr(tmp, spec, field, limits)
                finally:
                    os.unlink(tmp)
        elif fmt in ("npy", "npz"):
            dec = _decode_array(data, fmt, spec, field, limits)
        else:
            raise InputError(field, f"a {fmt or 'non-image'} asset is not an image (png, jpeg, tiff, exr, npy, npz)")
    if dec.lut is None:
        _check_values(dec.levels, field)
    return dec


def _rectangular(values) -> bool:
    try:
        np.asarray(values, dtype=np.float64)
    except ValueError:
        return False
    return True


def _check_values(levels: np.ndarray, field: str) -> None:
    """Refuse NaN, ±Inf and negative levels (band by band: no copy of a large image)."""
    step = max(1, (1 << 22) // max(1, int(np.prod(levels.shape[1:]))))
    for r0 in range(0, levels.shape[0], step):
        b = levels[r0 : r0 + step]
        if not np.all(np.isfinite(b)):
            bad = np.argwhere(~np.isfinite(b))[0]
            raise InputError(
                field,
                f"the image holds NaN or Inf (first at row {r0 + int(bad[0])}, column "
                f"{int(bad[1])}); radiance must be finite",
            )
        if np.any(b < 0):
            bad = np.argwhere(b < 0)[0]
            raise InputError(
                field,
                f"the image holds negative values (first at row {r0 + int(bad[0])}, column "
                f"{int(bad[1])}); radiance must be non-negative",
            )


# ---------------------------------------------------------------- spectra
def _illuminant(name: str, field: str) -> spectra.Spectrum:
    try:
        return spectra.illuminant(name)
    except ValueError as exc:
        raise InputError(field, str(exc)) from None


def luminance_cd_m2(spd: spectra.Spectrum) -> float:
    """K_m ∫ L(λ) ȳ(λ) dλ, cd/m², of a spectral radiance (W·sr⁻¹·m⁻²·nm⁻¹)."""
    return float(spectra.integrate_product(spd, spectra.cmfs()[1]) * CONSTANT_K_M)


def mallett_basis(illuminant: spectra.Spectrum) -> tuple[spectra.Spectrum, ...]:
    """b_c(λ)·E(λ) for c = R, G, B: Mallett & Yuksel's (2019) reflectance basis lit by ``illuminant``."""
    msds = colour.recovery.MSDS_BASIS_FUNCTIONS_sRGB_MALLETT2019
    wl = np.asarray(msds.wavelengths, dtype=np.float64)
    e = illuminant(wl)
    return tuple(
        spectra.Spectrum(wl, np.asarray(msds.values[:, c]) * e, name=f"Mallett2019 {n}") for c, n in enumerate("RGB")
    )


def _lit(reflectance: spectra.Spectrum, e: spectra.Spectrum) -> spectra.Spectrum:
    """reflectance(λ)·E(λ) on the union of both grids within the reflectance's support (W·sr⁻¹·m⁻²·nm⁻¹ per unit)."""
    w = reflectance.wavelengths_nm
    grid = np.union1d(w, e.wavelengths_nm[(e.wavelengths_nm > w[0]) & (e.wavelengths_nm < w[-1])])
    return spectra.Spectrum(grid, reflectance(grid) * e(grid), name=reflectance.name)


def _hat_basis(wl: np.ndarray) -> tuple[spectra.Spectrum, ...]:
    """Piecewise-linear interpolation between band centres: one hat spectrum per band (W·sr⁻¹·m⁻²·nm⁻¹ per level)."""
    out = []
    for j in range(wl.size):
        lo = wl[j - 1] if j > 0 else wl[0] - 1e-6
        hi = wl[j + 1] if j + 1 < wl.size else wl[-1] + 1e-6
        pts = np.array([lo, wl[j], hi])
        out.append(
            spectra.Spectrum(
                pts, np.array([0.0 if j > 0 else 1.0, 1.0, 0.0 if j + 1 < wl.size else 1.0]), name=f"band {wl[j]:g} nm"
            )
        )
    return tuple(out)


def build_image_scene(spec: ImageScene, limits: Limits) -> tuple[EngineImage, dict]:
    """The engine image scene of a spec, and a description of what was decoded (for the plan)."""
    dec = decode_image(spec, limits)
    field = _field(spec)
    w = int(dec.levels.shape[1])
    pitch = spec.pixel_pitch_m if spec.pixel_pitch_m is not None else spec.width_m / w
    try:
        recon = make_filter(spec.reconstruction.name, **spec.reconstruction.params)
    except (ValueError, TypeError) as exc:
        raise InputError("scene.reconstruction", str(exc)) from None
    if dec.kind == "reflectance":
        if spec.mean_luminance_cd_m2 is None:
            raise InputError("scene.mean_luminance_cd_m2", "a reflective (T) spectral image needs a mean luminance")
        e = _illuminant(spec.illuminant, "scene.illuminant")
        basis = tuple(_lit(b, e) for b in _hat_basis(np.asarray(dec.wavelengths_nm, dtype=np.float64)))
        colour_model = f"spectral reflectance: {len(basis)} bands, lit by {spec.illuminant}"
    elif dec.kind == "spectral":
        basis = _hat_basis(np.asarray(dec.wavelengths_nm, dtype=np.float64))
        colour_model = (
            f"spectral: {len(basis)} bands {dec.wavelengths_nm[0]:g}–{dec.wavelengths_nm[-1]:g} nm, "
            "linear between band centres, 0 outside"
        )
    elif dec.kind == "rgb":
        basis = mallett_basis(_illuminant(spec.illuminant, "scene.illuminant"))
        colour_model = f"linear sRGB → reflectance by Mallett & Yuksel (2019), lit by {spec.illuminant}"
    else:
        basis = (_illuminant(spec.illuminant, "scene.illuminant"),)
        colour_model = f"grey reflectance lit by {spec.illuminant}"
    grey_absolute = dec.kind == "grey" and spec.mean_luminance_cd_m2 is None
    try:
        probe = EngineImage(
            dec.levels,
            pitch,
            tuple(spec.center_m),
            None if grey_absolute else basis,
            recon,
            lut=dec.lut,
            level_scale=spec.scale if grey_absolute else 1.0,
        )
    except ValueError as exc:
        raise InputError(field, str(exc)) from None
    if grey_absolute:
        # absolute grey levels are spectral radiance, flat over the sensor's band, like the analytic scenes
        return probe, _describe(
            dec,
            probe,
            "grey (flat spectral radiance over the band)",
            f"absolute: levels × {spec.scale:g} W·sr⁻¹·m⁻²·nm⁻¹",
        )
    mean = probe.mean_levels
    y_k = np.array([luminance_cd_m2(b) for b in basis])
    if spec.mean_luminance_cd_m2 is not None:
        y_mean = float(np.dot(mean, y_k))
        if not y_mean > 0:
            raise InputError(field, "the image has no luminance to scale (all black); give mean_luminance_cd_m2 null")
        factor = spec.mean_luminance_cd_m2 / y_mean
        scaling = f"scaled to a mean luminance of {spec.mean_luminance_cd_m2:g} cd/m²"
    elif dec.kind == "rgb":
        white = spec.white_luminance_cd_m2 or dec.white_luminance
        if white is None:
            raise InputError(
                "scene.white_luminance_cd_m2",
                "absolute RGB levels need the luminance of RGB (1, 1, 1): give white_luminance_cd_m2 "
                "(or an OpenEXR whiteLuminance attribute)",
            )
        factor = spec.scale * white / float(np.sum(y_k))  # Mallett's basis sums to the illuminant: Y(1,1,1)
        scaling = f"absolute: RGB (1, 1, 1) = {white * spec.scale:g} cd/m²"
    else:
        factor = spec.scale
        scaling = f"absolute: levels × {spec.scale:g} W·sr⁻¹·m⁻²·nm⁻¹"
    scene = probe.with_basis(tuple(b.scaled(factor) for b in basis))
    return scene, _describe(dec, scene, colour_model, scaling)


def _describe(dec: Decoded, scene: EngineImage, colour_model: str, scaling: str) -> dict:
    basis = scene.spectral_basis
    mean_lum = None
    if basis is not None:
        mean_lum = float(np.dot(scene.mean_levels, [luminance_cd_m2(b) for b in basis]))
    return {
        "kind": "image",
        "decoded": dec.note,
        "pixels": [scene.rows, scene.columns],
        "channels": scene.channels,
        "pixel_pitch_m": scene.pixel_pitch_m,
        "extent_m": list(scene.extent_m),
        "colour": colour_model,
        "scaling": scaling,
        "mean_luminance_cd_m2": mean_lum,
        "reconstruction": {"name": scene.reconstruction.name, **scene.reconstruction.parameters()},
        "box_integral": "exact (summed-area table, streamed by bands)" if scene.exact_box else "sampled",
    }


# ---------------------------------------------------------------- the ColorChecker
def color_checker_spectra(spec: ColorCheckerScene) -> tuple[list[str], tuple[spectra.Spectrum, ...]]:
    """Patch names (row by row) and their spectral radiance ρ(λ)·E(λ)/π, W·sr⁻¹·m⁻²·nm⁻¹, with the illuminant
    E scaled to ``illuminance_lux`` (K_m ∫ E ȳ dλ)."""
    e = _illuminant(spec.illuminant, "scene.illuminant")
    e = e.scaled(spec.illuminance_lux / luminance_cd_m2(e))  # spectral irradiance, W·m⁻²·nm⁻¹
    sds = colour.SDS_COLOURCHECKERS[spec.reflectances]
    names = list(sds)
    out = []
    for n in names:
        sd = sds[n]
        wl = np.asarray(sd.wavelengths, dtype=np.float64)
        out.append(spectra.Spectrum(wl, np.asarray(sd.values) * e(wl) / math.pi, name=n))
    return names, tuple(out)


def build_color_checker(spec: ColorCheckerScene) -> tuple[EngineImage, dict]:
    """The chart as a 4 × 6 image whose 24 channels select the patches' spectra (box: exact area means)."""
    names, basis = color_checker_spectra(spec)
    levels = np.eye(24).reshape(4, 6, 24)
    scene = EngineImage(levels, spec.width_m / 6, tuple(spec.center_m), basis)
    return scene, {
        "kind": "color_checker",
        "reflectances": spec.reflectances,
        "patches": names,
        "patch_side_m": spec.width_m / 6,
        "illuminant": spec.illuminant,
        "illuminance_lux": spec.illuminance_lux,
        "white_patch_luminance_cd_m2": luminance_cd_m2(basis[18]),
        "box_integral": "exact (summed-area table)",
    }
