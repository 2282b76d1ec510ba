"""Writers shared by every result type: JSON (NaN → null), float32 OpenEXR (ZIP) and 8-bit sRGB PNG.

Each result type (:mod:`service.app.results`) decides what it writes; this module only knows how.

References
----------
International Electrotechnical Commission (1999). *IEC 61966-2-1: Multimedia systems and equipment —
Colour measurement and management — Part 2-1: Default RGB colour space — sRGB.*
Kainz, F., Bogart, R. & Stanczyk, P. (2013). *Technical Introduction to OpenEXR.* Industrial Light & Magic.
"""

from __future__ import annotations

import io
import json
from typing import TYPE_CHECKING, Any

import numpy as np

from service.engine.errors import InputError

if TYPE_CHECKING:
    from service.app.results import Result

__all__ = [
    "FORMATS",
    "MEDIA_TYPES",
    "encode",
    "exr_bytes",
    "json_bytes",
    "jsonable",
    "png_bytes",
    "rows",
    "srgb_encode",
]

FORMATS = ("json", "exr", "png")
MEDIA_TYPES = {"json": "application/json", "exr": "image/x-exr", "png": "image/png"}


def rows(a: Any) -> Any:
    """Nested lists of float64 values with NaN and ±Inf → None (JSON null)."""
    a = np.asarray(a, dtype=np.float64)
    if np.all(np.isfinite(a)):
        return a.tolist()
    obj = a.astype(object)
    obj[~np.isfinite(a)] = None
    return obj.tolist()


def jsonable(obj: Any) -> Any:
    """Arrays → nested lists (NaN → null), recursively through dicts and lists."""
    if isinstance(obj, np.ndarray):
        return rows(obj)
    if isinstance(obj, dict):
        return {k: jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def json_bytes(body: dict, *, ascii_only: bool = True) -> bytes:
    """Compact UTF-8 JSON of a JSON-ready body (no NaN: callers turn it into null first).

    ``ascii_only`` escapes every non-ASCII character (``\\u00b2``), as the capture and display bodies
    always have; false writes them as UTF-8, as the bodies of the other request kinds always have.
    """
    return json.dumps(body, ensure_ascii=ascii_only, allow_nan=False, separators=(",", ":")).encode("utf-8")


def exr_bytes(channels: dict[str, np.ndarray], header: dict[str, Any]) -> bytes:
    """A scanline OpenEXR file (ZIP compression) of named float32 channels with string attributes."""
    import OpenEXR  # noqa: PLC0415  (binary extension, loaded when the first EXR is written)

    data = {k: np.ascontiguousarray(v, dtype=np.float32) for k, v in channels.items()}
    head = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage, **header}
    out = io.BytesIO()  # in memory: no temporary file outside the service's directory
    OpenEXR.File(head, data).write(out)
    return out.getvalue()


def srgb_encode(linear: np.ndarray) -> np.ndarray:
    """8-bit sRGB code values of linear values (clipped to [0, 1]): the inverse EOTF of IEC 61966-2-1
    (``colour.cctf_encoding(..., function="sRGB")``), rounded."""
    import colour  # noqa: PLC0415  (colour-science is slow to import; loaded on the first PNG)

    enc = colour.cctf_encoding(np.clip(linear, 0.0, 1.0), function="sRGB")
    return np.round(enc * 255.0).astype(np.uint8)


def png_bytes(code: np.ndarray) -> bytes:
    """PNG of 8-bit code values: grey (H, W) or RGB (H, W, 3)."""
    from PIL import Image  # noqa: PLC0415  (Pillow, loaded on the first PNG)

    im = Image.fromarray(code, mode="RGB" if code.ndim == 3 else "L")
    buf = io.BytesIO()
    im.save(buf, format="PNG")
    return buf.getvalue()


def encode(result: Result, fmt: str) -> bytes:
    """Bytes of ``result`` in ``fmt`` (json, exr or png), by the result type's own encoders."""
    if fmt == "json":
        return result.to_json()
    if fmt == "exr":
        return result.to_exr()
    if fmt == "png":
        return result.to_png()
    raise InputError("format", f"unsupported format {fmt!r}; expected json, exr or png")
