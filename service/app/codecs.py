"""Writers shared by every result type: JSON (NaN → null), float32 OpenEXR (ZIP) and 8-bit sRGB PNG.

Each result type (:mod:`service.app.results`) decides what it writes; this module only knows how.  JSON is
written by orjson (numpy arrays natively, float64 as the shortest repr that reads back to the same double,
float32 arrays as the shortest repr of the float32; NaN and ±Inf as null); OpenEXR by the OpenEXR library
(ZIP: 16-scanline zlib blocks), large images in strips compressed by :data:`EXR_THREADS` threads and joined
into the file the library writes in one call (the bytes do not depend on the thread count).

References
----------
International Electrotechnical Commission (1999). *IEC 61966-2-1: Multimedia systems and equipment —
Colour measurement and management — Part 2-1: Default RGB colour space — sRGB.*
Kainz, F., Bogart, R. & Stanczyk, P. (2013). *Technical Introduction to OpenEXR.* Industrial Light & Magic.
"""

from __future__ import annotations

import io
import json
import os
import re
from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING, Any, BinaryIO

import numpy as np
import orjson

from service.engine.errors import InputError

if TYPE_CHECKING:
    from service.app.results import Result

__all__ = [
    "EXR_COMPRESSIONS",
    "EXR_THREADS",
    "FORMATS",
    "MEDIA_TYPES",
    "encode",
    "exr_bytes",
    "json_bytes",
    "jsonable",
    "png_bytes",
    "rows",
    "srgb_encode",
    "write_exr",
]

FORMATS = ("json", "exr", "png")
#: the lossless OpenEXR compressions offered (OpenEXR's names, lower case; "none" for NO_COMPRESSION)
EXR_COMPRESSIONS = ("zip", "zips", "piz", "zstd", "rle", "none")
MEDIA_TYPES = {"json": "application/json", "exr": "image/x-exr", "png": "image/png"}
#: OpenEXR worker threads per file written (its compression runs in parallel over scanline blocks)
EXR_THREADS = max(1, min(4, os.cpu_count() or 1))
_NON_ASCII = re.compile(r"[^\x00-\x7f]")
_ORJSON = orjson.OPT_SERIALIZE_NUMPY | orjson.OPT_NON_STR_KEYS


def _escape(match: re.Match[str]) -> str:
    """JSON's \\uXXXX escape of one non-ASCII character (a surrogate pair above U+FFFF), as json.dumps writes it."""
    cp = ord(match.group())
    if cp < 0x10000:
        return f"\\u{cp:04x}"
    cp -= 0x10000
    return f"\\u{0xD800 | (cp >> 10):04x}\\u{0xDC00 | (cp & 0x3FF):04x}"


def rows(a: Any) -> Any:
    """An array for the JSON body: float32 stays float32 (written as the shortest repr of each float32), any
    other type becomes float64; C-contiguous, so orjson writes it natively as nested lists, NaN and ±Inf
    as null.  A 0-d array gives a float (None where not finite)."""
    a = np.asarray(a)
    if a.ndim == 0:
        v = float(a)
        return v if np.isfinite(v) else None
    return np.ascontiguousarray(a, dtype=np.float32 if a.dtype == np.float32 else np.float64)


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
    """Compact UTF-8 JSON of a JSON-ready body (lists, dicts, numbers, strings and numpy arrays; NaN and ±Inf
    are written as null), by orjson.

    ``ascii_only`` escapes every non-ASCII character (``\\u00b2``), as the capture and display bodies
    always have; false writes them as UTF-8, as the bodies of the other request kinds always have.  A body
    orjson cannot write (an integer beyond 64 bits) goes through the standard library instead.
    """
    try:
        out = orjson.dumps(body, option=_ORJSON)
    except TypeError:  # orjson.JSONEncodeError: e.g. an int beyond 64 bits
        return json.dumps(
            body, ensure_ascii=ascii_only, allow_nan=False, separators=(",", ":"), default=_stdlib_default
        ).encode("utf-8")
    if ascii_only and not out.isascii():
        out = _ascii_escaped(out)
    return out


def _stdlib_default(obj: Any) -> Any:
    """Arrays and numpy scalars for the standard library's encoder (NaN and ±Inf → None)."""
    if isinstance(obj, np.ndarray):
        if np.all(np.isfinite(obj)):
            return obj.tolist()
        o = obj.astype(object)
        o[~np.isfinite(obj)] = None
        return o.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"{type(obj).__name__} is not JSON serialisable")


def _ascii_escaped(out: bytes) -> bytes:
    """``out`` with every non-ASCII character written as json.dumps' \\uXXXX escape.  Only the runs of bytes
    ≥ 0x80 are decoded (found by numpy: the numbers are ASCII, the few non-ASCII characters sit in strings)."""
    idx = np.flatnonzero(np.frombuffer(out, dtype=np.uint8) >= 0x80)
    cut = np.flatnonzero(np.diff(idx) > 1)
    starts = np.concatenate([idx[:1], idx[cut + 1]])
    ends = np.concatenate([idx[cut] + 1, idx[-1:] + 1])
    parts, prev = [], 0
    for a, b in zip(starts.tolist(), ends.tolist(), strict=True):
        parts.append(out[prev:a])
        parts.append(_NON_ASCII.sub(_escape, out[a:b].decode("utf-8")).encode("ascii"))
        prev = b
    parts.append(out[prev:])
    return b"".join(parts)


def exr_bytes(channels: dict[str, np.ndarray], header: dict[str, Any], compression: str = "zip") -> bytes:
    """A scanline OpenEXR file of named float32 channels with string attributes, in memory.  ``compression``:
    "zip" (default: zlib over 16-scanline blocks), "zips" (one scanline per block), "piz" (wavelet + Huffman),
    "zstd", "rle" or "none" — all lossless for float32; benchmarks/bench_perf_encode.py compares their speed
    and size.  Large images are compressed by :data:`EXR_THREADS` threads in strips (:func:`write_exr`)."""
    buf = io.BytesIO()
    write_exr(buf, channels, header, compression)
    return buf.getvalue()


#: scanlines per compressed block of each compression (OpenEXR's own: the strips are multiples of them all)
_LINES_PER_BLOCK = {"zip": 16, "zips": 1, "piz": 32, "zstd": 1, "rle": 1, "none": 1}
#: images of fewer pixels are written by one call of the library
_STRIP_MIN_PIXELS = 2**20
_STRIP_ROWS = 32


def _exr_file(data: dict[str, np.ndarray], header: dict[str, Any], compression: str) -> bytes:
    import OpenEXR  # noqa: PLC0415  (binary extension, loaded when the first EXR is written)

    comp = getattr(OpenEXR, ("NO" if compression == "none" else compression.upper()) + "_COMPRESSION")
    head = {"compression": comp, "type": OpenEXR.scanlineimage, **header}
    buf = io.BytesIO()
    OpenEXR.File(head, data, 1).write(buf)
    return buf.getvalue()


def _header_end(f: bytes) -> tuple[int, int]:
    """(end of the header = start of the offset table, byte offset of the dataWindow's value) of a single-part
    scanline OpenEXR file (Kainz, Bogart & Stanczyk 2013: magic, version, attributes name\0type\0size value,
    a null byte)."""
    p, window = 8, -1
    while f[p] != 0:
        e = f.index(b"\0", p)
        e2 = f.index(b"\0", e + 1)
        size = int.from_bytes(f[e2 + 1 : e2 + 5], "little")
        if f[p:e] == b"dataWindow":
            window = e2 + 5
        p = e2 + 5 + size
    return p + 1, window


def write_exr(out: BinaryIO, channels: dict[str, np.ndarray], header: dict[str, Any], compression: str = "zip") -> int:
    """Write the OpenEXR file of :func:`exr_bytes` to the binary stream ``out`` (seekable); returns its size.

    The OpenEXR Python binding writes a file with one thread whatever its thread settings, but releases the
    GIL while it compresses.  So an image of :data:`_STRIP_MIN_PIXELS` pixels or more is cut into strips of
    whole compressed blocks, each written by the library (with its data window) on one of
    :data:`EXR_THREADS` threads; their blocks, which carry their own scanline numbers, are copied in order
    behind the whole image's header (the first strip's, with the full data window) and a new offset table —
    byte for byte the file the library writes in one call (tests/test_codecs_exr.py).  A strip is written
    to ``out`` as soon as it and those before it are done, so at most a few strips wait in memory."""
    data = {k: np.ascontiguousarray(v, dtype=np.float32) for k, v in channels.items()}
    shapes = {a.shape for a in data.values()}
    lines = _LINES_PER_BLOCK[compression]
    if (
        len(shapes) != 1
        or len(next(iter(shapes))) != 2
        or next(iter(shapes))[0] * next(iter(shapes))[1] < _STRIP_MIN_PIXELS
    ):
        f = _exr_file(data, header, compression)
        out.write(f)
        return len(f)
    rows, cols = next(iter(shapes))
    strip = max(_STRIP_ROWS, -(-rows // (4 * EXR_THREADS)) // _STRIP_ROWS * _STRIP_ROWS)
    starts = list(range(0, rows, strip))
    display = ((0, 0), (cols - 1, rows - 1))

    def one(y0: int) -> bytes:
        y1 = min(rows, y0 + strip)
        head = {**header, "dataWindow": ((0, y0), (cols - 1, y1 - 1)), "displayWindow": display}
        return _exr_file({k: a[y0:y1] for k, a in data.items()}, head, compression)

    nblocks = -(-rows // lines)
    base = out.tell()
    table = np.empty(nblocks, dtype="<u8")
    with ThreadPoolExecutor(max_workers=EXR_THREADS) as pool:
        done = 0
        pos = 0
        for i, f in enumerate(pool.map(one, starts)):
            end, window = _header_end(f)
            n = -(-(min(rows, starts[i] + strip) - starts[i]) // lines)
            offs = np.frombuffer(f, dtype="<u8", count=n, offset=end)
            if i == 0:
                head = bytearray(f[:end])
                head[window + 12 : window + 16] = int(rows - 1).to_bytes(4, "little", signed=True)
                pos = len(head) + 8 * nblocks
                out.write(bytes(head))
                out.write(table.tobytes())  # placeholder, rewritten below
            table[done : done + n] = offs - offs[0] + pos
            body = memoryview(f)[int(offs[0]) :]
            out.write(body)
            pos += len(body)
            done += n
            del f, body
    stop = out.tell()
    out.seek(base + len(head))
    out.write(table.tobytes())
    out.seek(stop)
    return stop - base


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


def encode(result: Result, fmt: str, exr_compression: str = "zip") -> bytes:
    """Bytes of ``result`` in ``fmt`` (json, exr or png), by the result type's own encoders; OpenEXR with
    ``exr_compression`` (default ZIP)."""
    if fmt == "json":
        return result.to_json()
    if fmt == "exr":
        return result.to_exr(exr_compression)
    if fmt == "png":
        return result.to_png()
    raise InputError("format", f"unsupported format {fmt!r}; expected json, exr or png")
