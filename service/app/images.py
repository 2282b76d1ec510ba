"""Input images of display requests: code values in [0, 1] from inline values, PNG or OpenEXR.

Sizes are checked against the limits before any pixel array is built.
"""

from __future__ import annotations

import base64
import binascii
import io

import numpy as np

from service.engine.errors import InputError, LimitError
from service.engine.limits import Limits

__all__ = ["DTYPE_MAX", "image_code_values"]

DTYPE_MAX = {"uint8": 255.0, "uint16": 65535.0, "float": 1.0}


def image_code_values(image, limits: Limits) -> np.ndarray:
    """Code values (H, W, 3) in [0, 1] from an :class:`service.app.requests.ImageSpec`.

    Grey images are replicated to three channels.  Sizes are checked before any
    pixel array is built.
    """
    if image.values is not None:
        return _from_values(image.values, image.dtype, limits)
    return _from_file(image.data_base64, image.format, limits)


def _from_values(values, dtype: str, limits: Limits) -> np.ndarray:
    field = "image.values"
    h = len(values)
    if h == 0 or len(values[0]) == 0:
        raise InputError(field, "image is empty")
    w = len(values[0])
    if h * w > limits.max_display_pixels:
        raise LimitError(field, f"{h}×{w} pixels exceed the limit of {limits.max_display_pixels}")
    if any(len(row) != w for row in values):
        raise InputError(field, f"rows must all have {w} values")
    first = values[0][0]
    colour = isinstance(first, list)
    try:
        if colour:
            arr = np.asarray(values, dtype=np.float64)
        else:
            arr = np.asarray(values, dtype=np.float64)
    except (ValueError, TypeError):
        raise InputError(field, "mixes grey values and [R, G, B] triples, or triples of unequal length") from None
    if colour and (arr.ndim != 3 or arr.shape[2] != 3):
        raise InputError(field, "colour pixels must be [R, G, B] triples")
    if not colour and arr.ndim != 2:
        raise InputError(field, "mixes grey values and [R, G, B] triples")
    top = DTYPE_MAX[dtype]
    if not np.all(np.isfinite(arr)) or arr.min() < 0 or arr.max() > top:
        raise InputError(field, f"values must lie in [0, {top:g}] for dtype {dtype}")
    if dtype != "float" and np.any(arr != np.round(arr)):
        raise InputError(field, f"values must be integers for dtype {dtype}")
    arr = arr / top
    if not colour:
        arr = np.repeat(arr[..., None], 3, axis=2)
    return arr


def _from_file(data_b64: str, fmt: str, limits: Limits) -> np.ndarray:
    field = "image.data_base64"
    try:
        data = base64.b64decode(data_b64, validate=True)
    except (binascii.Error, ValueError):
        raise InputError(field, "not valid base64") from None
    if fmt == "png":
        return _decode_png(data, limits, field)
    return _decode_exr(data, limits, field)


def _decode_png(data: bytes, limits: Limits, field: str) -> np.ndarray:
    from PIL import Image, UnidentifiedImageError  # noqa: PLC0415  (Pillow, loaded on the first PNG input)

    try:
        im = Image.open(io.BytesIO(data))
        if im.format != "PNG":
            raise InputError(field, f"expected a PNG file, got {im.format}")
        w, h = im.size
        if w * h > limits.max_display_pixels:
            raise LimitError(field, f"{h}×{w} pixels exceed the limit of {limits.max_display_pixels}")
        im.load()
    except InputError:
        raise
    except Image.DecompressionBombError:
        raise LimitError(field, f"the PNG's pixels exceed the limit of {limits.max_display_pixels}") from None
    except (UnidentifiedImageError, OSError, ValueError) as exc:
        raise InputError(field, f"cannot decode PNG: {exc}") from None
    mode = im.mode
    if mode in ("I;16", "I;16B", "I;16L", "I"):
        arr = np.asarray(im, dtype=np.float64) / 65535.0
        arr = np.repeat(arr[..., None], 3, axis=2)
    else:
        if mode not in ("L", "RGB"):
            im = im.convert("RGB")
        arr = np.asarray(im, dtype=np.float64) / 255.0
        if arr.ndim == 2:
            arr = np.repeat(arr[..., None], 3, axis=2)
    return np.clip(arr, 0.0, 1.0)


def _decode_exr(data: bytes, limits: Limits, field: str) -> np.ndarray:
    import OpenEXR  # noqa: PLC0415  (binary extension, loaded on the first EXR input)

    # read from memory (no temporary file), the header first: pixels and channels × pixels are checked
    # before anything is decoded
    try:
        header = OpenEXR.File(io.BytesIO(data), header_only=True).header()
        (x0, y0), (x1, y1) = header["dataWindow"]
        pixels = (int(x1) - int(x0) + 1) * (int(y1) - int(y0) + 1)
        n_channels = len(header.get("channels") or [])
    except Exception as exc:  # noqa: BLE001 - the binding raises plain Exceptions for corrupt files
        raise InputError(field, f"cannot decode OpenEXR: {exc}") from None
    if pixels > limits.max_display_pixels:
        raise LimitError(field, f"EXR image of {pixels} pixels exceeds the limit of {limits.max_display_pixels}")
    if n_channels * pixels > 4 * limits.max_display_pixels:
        raise LimitError(
            field,
            f"{n_channels} channels × {pixels} pixels exceed 4 × {limits.max_display_pixels} channel values "
            "(give R, G, B or Y, and at most a few more channels)",
        )
    try:
        exr = OpenEXR.File(io.BytesIO(data), separate_channels=True)
        ch = {k: np.asarray(v.pixels, dtype=np.float64) for k, v in exr.channels().items() if k in ("R", "G", "B", "Y")}
    except Exception as exc:  # noqa: BLE001 - the binding raises plain Exceptions for corrupt files
        raise InputError(field, f"cannot decode OpenEXR: {exc}") from None
    if all(c in ch for c in "RGB"):
        arr = np.stack([ch["R"], ch["G"], ch["B"]], axis=-1)
    elif "Y" in ch:
        arr = np.repeat(ch["Y"][..., None], 3, axis=2)
    else:
        raise InputError(field, f"EXR needs R, G, B or Y channels, found {sorted(ch)}")
    if not np.all(np.isfinite(arr)):
        raise InputError(field, "EXR contains NaN or Inf")
    return np.clip(arr, 0.0, 1.0)
