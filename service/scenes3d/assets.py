"""Assets that 3-D scenes may reference: files uploaded to the service, and built-in ones.

A scene received over HTTP may name no file of the host.  It names assets instead:

- ``"asset:<sha256>"`` — a file uploaded with ``POST /v1/assets``, stored under the service's own
  directory (``asset_dir`` of :class:`service.scenes3d.config.Scene3DConfig`: ``SENSORIUM_ASSET_DIR`` in
  the service's settings, default ``<tmp>/sensorium-assets-<uid>``) as ``<sha256>.<ext>``.
  The id is the SHA-256 of the content, so a scene that names it is cached by content.
- ``"builtin:<name>"`` — a file the service generates itself (:data:`BUILTIN_ASSETS`).

Uploads are checked before they are kept: the bytes must be one of the accepted formats (by content,
not by name), within ``max_asset_bytes`` (16 MiB), images within ``max_asset_pixels`` (4 194 304
pixels) and meshes within ``max_asset_elements`` (2 000 000 vertices or faces); the directory as a whole
within ``max_assets_total_bytes`` (1 GiB) — fields of the configuration
(:func:`service.scenes3d.config.current`), ``SENSORIUM_MAX_ASSET_BYTES`` etc. in the service's settings.
Images are read with OpenEXR (https://openexr.com) and Pillow (https://python-pillow.org), headers only;
an EXR's channels × width × height is bounded too (4 × ``max_asset_pixels``: what a renderer decodes is every
channel, not only the pixels).

Files being written are ``*.part`` files named by the writing process (``<pid>-<random>.part``) in the asset
directory or its ``tmp/`` scratch directory, never in the system's temporary directory; only committed assets
(``<sha256>.<ext>`` with their ``<sha256>.json``) count towards ``max_assets_total_bytes``, and
:func:`clean_leftovers` (run when the service starts) removes the ``*.part`` files of processes that are gone.
"""

from __future__ import annotations

import hashlib
import io
import json
import math
import os
import re
import secrets
import threading
import zipfile
from dataclasses import asdict, dataclass

import numpy as np

from service.engine.errors import InputError, LimitError
from service.scenes3d.config import current, default_asset_dir

__all__ = [
    "BUILTIN_ASSETS",
    "EXTENSIONS",
    "FORMATS",
    "AssetInfo",
    "asset_dir",
    "clean_leftovers",
    "committed_bytes",
    "info",
    "is_reference",
    "list_assets",
    "max_asset_bytes",
    "part_path",
    "resolve",
    "scratch_path",
    "store",
    "store_file",
]

FORMATS = {
    "png": "image",
    "jpeg": "image",
    "exr": "image",
    "tiff": "image",
    "npy": "array",
    "npz": "array",
    "obj": "mesh",
    "ply": "mesh",
    "spd": "spectrum",
}
EXTENSIONS = {
    "png": ".png",
    "jpeg": ".jpg",
    "exr": ".exr",
    "tiff": ".tif",
    "npy": ".npy",
    "npz": ".npz",
    "obj": ".obj",
    "ply": ".ply",
    "spd": ".spd",
}
ASSET_RE = re.compile(r"^asset:([0-9a-f]{64})$")
BUILTIN_RE = re.compile(r"^builtin:([a-z0-9_]{1,64})$")
_LOCK = threading.Lock()
_PART_RE = re.compile(r"^(\d+)-[0-9a-f]{16}(\.[a-z]+)?\.part$")


def max_asset_bytes() -> int:
    """Largest uploaded asset, bytes (the configuration's ``max_asset_bytes``)."""
    return current().max_asset_bytes


def asset_dir() -> str:
    """The service-controlled directory uploads live in (created, mode 0700)."""
    d = current().asset_dir or default_asset_dir()
    os.makedirs(d, mode=0o700, exist_ok=True)
    return os.path.realpath(d)


def scratch_dir() -> str:
    """``tmp/`` inside the asset directory: where the service's temporary files go (created, mode 0700)."""
    d = os.path.join(asset_dir(), "tmp")
    os.makedirs(d, mode=0o700, exist_ok=True)
    return d


def _part_name(suffix: str = "") -> str:
    return f"{os.getpid()}-{secrets.token_hex(8)}{suffix}.part"


def part_path() -> str:
    """A fresh ``*.part`` path in the asset directory for an upload being received (see :func:`store_file`)."""
    return os.path.join(asset_dir(), _part_name())


def scratch_path(suffix: str = "") -> str:
    """A fresh ``*.part`` path in :func:`scratch_dir` for a temporary file (the caller removes it)."""
    return os.path.join(scratch_dir(), _part_name(suffix))


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return False  # at start-up this process has no upload in flight
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def clean_leftovers() -> list[str]:
    """Remove the ``*.part`` files that a process which is gone (killed during an upload or a decode) left in
    the asset directory and its scratch directory; returns the names removed."""
    removed = []
    for d in (asset_dir(), scratch_dir()):
        for e in os.scandir(d):
            m = _PART_RE.match(e.name)
            if (m and not _alive(int(m.group(1)))) or (not m and e.name.endswith(".part")):
                try:
                    os.unlink(e.path)
                    removed.append(e.name)
                except FileNotFoundError:
                    pass
    return removed


@dataclass
class AssetInfo:
    """What the service knows of a stored asset."""

    id: str
    format: str
    category: str
    bytes: int
    details: dict

    def to_dict(self) -> dict:
        return asdict(self)


# ---------------------------------------------------------------- content checks
def _sniff(data: bytes) -> str | None:
    if data.startswith(b"\x89PNG\r\n\x1a\n"):
        return "png"
    if data.startswith(b"\xff\xd8\xff"):
        return "jpeg"
    if data.startswith(b"\x76\x2f\x31\x01"):
        return "exr"
    if data.startswith(b"ply\n") or data.startswith(b"ply\r\n"):
        return "ply"
    if data.startswith(b"II*\x00") or data.startswith(b"MM\x00*"):
        return "tiff"
    if data.startswith(b"\x93NUMPY"):
        return "npy"
    if data.startswith(b"PK\x03\x04"):
        return "npz"
    return None


def _text(data: bytes, fmt: str) -> str:
    try:
        text = data.decode("ascii")
    except UnicodeDecodeError:
        raise InputError("body", f"a {fmt} asset must be ASCII text") from None
    if "\x00" in text:
        raise InputError("body", f"a {fmt} asset must not contain NUL bytes")
    return text


def _check_image(data: bytes, fmt: str, path: str) -> dict:
    limit = current().max_asset_pixels
    if fmt == "exr":
        # OpenEXR is an optional heavy dependency: imported only to read an uploaded EXR
        import OpenEXR  # noqa: PLC0415

        try:
            header = OpenEXR.File(path, header_only=True).header()
        except Exception as exc:  # noqa: BLE001 - any decoder failure is bad input
            raise InputError("body", f"not a readable OpenEXR file ({type(exc).__name__})") from None
        box = header.get("dataWindow")
        (x0, y0), (x1, y1) = (np.asarray(box[0]).tolist(), np.asarray(box[1]).tolist())
        w, h = int(x1 - x0 + 1), int(y1 - y0 + 1)
        n_channels = len(header.get("channels") or [])
        if w >= 1 and h >= 1 and n_channels * w * h > 4 * limit:
            raise LimitError(
                "body",
                f"{n_channels} channels × {w} × {h} pixels exceed the asset limit of 4 × {limit} channel values "
                "(an image's decoded size counts every channel)",
            )
    else:
        # Pillow is an optional heavy dependency: imported only to read an uploaded image
        from PIL import Image  # noqa: PLC0415

        try:
            with Image.open(io.BytesIO(data)) as im:  # reads the header only
                w, h = im.size
        except Image.DecompressionBombError:
            raise LimitError("body", f"the image's pixels exceed the asset limit of {limit} pixels") from None
        except Exception as exc:  # noqa: BLE001
            raise InputError("body", f"not a readable {fmt} image ({type(exc).__name__})") from None
    if w < 1 or h < 1:
        raise InputError("body", "the image is empty")
    if w * h > limit:
        raise LimitError("body", f"{w} × {h} = {w * h} pixels exceed the asset limit of {limit} pixels")
    return {"width": w, "height": h}


def _check_array(data: bytes, fmt: str) -> dict:
    """Shapes of a .npy array or of the arrays of a .npz (headers only; no pickles), within the pixel limit."""
    limit = current().max_asset_pixels

    def header(fh) -> tuple[int, ...]:
        try:
            version = np.lib.format.read_magic(fh)
            read = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
            shape, _, dtype = read(fh)
        except (ValueError, OSError, EOFError) as exc:
            raise InputError("body", f"not a readable {fmt} array ({type(exc).__name__})") from None
        if dtype.hasobject:
            raise InputError("body", "object arrays (pickles) are refused")
        return tuple(int(s) for s in shape)

    if fmt == "npy":
        shapes = {"array": header(io.BytesIO(data))}
    else:
        try:
            with zipfile.ZipFile(io.BytesIO(data)) as z:
                names = [n for n in z.namelist() if n.endswith(".npy")]
                if not names or len(names) > 16:
                    raise InputError("body", "a .npz asset needs 1 to 16 arrays")
                shapes = {}
                for n in names:
                    with z.open(n) as fh:
                        shapes[n[:-4]] = header(fh)
        except zipfile.BadZipFile:
            raise InputError("body", "not a readable npz archive") from None
    for name, shape in shapes.items():
        pixels = shape[0] * shape[1] if len(shape) >= 2 else (shape[0] if shape else 1)
        if pixels > limit:
            raise LimitError("body", f"array {name!r} of shape {shape}: {pixels} pixels exceed the limit of {limit}")
    return {"arrays": {k: list(v) for k, v in shapes.items()}}


def _check_mesh(data: bytes, fmt: str) -> dict:
    limit = current().max_asset_elements
    if fmt == "ply":
        end = data.find(b"end_header")
        if end < 0 or end > 65536:
            raise InputError("body", "PLY header without end_header in its first 64 KiB")
        header = _text(data[:end], "PLY header")
        counts = {m.group(1): int(m.group(2)) for m in re.finditer(r"^element\s+(\w+)\s+(\d+)\s*$", header, re.M)}
        if "vertex" not in counts:
            raise InputError("body", "PLY header declares no vertex element")
        nv, nf = counts.get("vertex", 0), counts.get("face", 0)
    else:
        text = _text(data, "OBJ")
        nv = nf = 0
        for line in text.splitlines():
            key = line.split(None, 1)[0] if line.strip() else ""
            if key == "v":
                nv += 1
            elif key == "f":
                nf += 1
            elif key not in ("", "vt", "vn", "o", "g", "s", "usemtl", "l") and not key.startswith("#"):
                raise InputError("body", f"unexpected OBJ statement {key[:16]!r}")
        if nv == 0 or nf == 0:
            raise InputError("body", "the OBJ mesh has no vertices or no faces")
    if max(nv, nf) > limit:
        raise LimitError("body", f"{nv} vertices / {nf} faces exceed the asset limit of {limit}")
    return {"vertices": nv, "faces": nf}


def _check_spectrum(data: bytes) -> dict:
    text = _text(data, "spectrum (.spd)")
    wl = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.replace(",", " ").split()
        if len(parts) != 2:
            raise InputError("body", "each spectrum line must hold 'wavelength_nm value'")
        try:
            a, b = float(parts[0]), float(parts[1])
        except ValueError:
            raise InputError("body", f"not a number in spectrum line {line[:40]!r}") from None
        if not (math.isfinite(a) and math.isfinite(b)):
            raise InputError("body", "spectrum values must be finite")
        wl.append(a)
    if len(wl) < 2 or any(b <= a for a, b in zip(wl, wl[1:])):
        raise InputError("body", "a spectrum needs at least two strictly increasing wavelengths")
    return {"samples": len(wl), "wavelength_range_nm": [wl[0], wl[-1]]}


_COMMITTED_RE = re.compile(r"^([0-9a-f]{64})(\.[a-z]+)$")


def committed_bytes(d: str | None = None) -> int:
    """Bytes of the committed assets in the asset directory (``<sha256>.<ext>`` beside its ``.json``; partial
    uploads and metadata do not count)."""
    d = d or asset_dir()
    names = {e.name: e for e in os.scandir(d) if e.is_file()}
    total = 0
    for name, e in names.items():
        m = _COMMITTED_RE.match(name)
        if m and m.group(2) != ".json" and m.group(1) + ".json" in names:
            total += e.stat().st_size
    return total


def store(data: bytes, fmt: str | None = None) -> AssetInfo:
    """Check and keep an uploaded asset given as bytes (:func:`store_file` of a part file holding them)."""
    limit = max_asset_bytes()
    if len(data) > limit:
        raise LimitError("body", f"{len(data)} bytes exceed the asset limit of {limit} bytes")
    part = part_path()
    with open(part, "wb") as fh:
        fh.write(data)
    return store_file(part, fmt)


def store_file(part: str, fmt: str | None = None) -> AssetInfo:
    """Check and keep the upload in the part file ``part`` (from :func:`part_path`; removed in every case);
    returns its info (id ``asset:<sha256 of the bytes>``).  Blocking: the HTTP layer runs it off the event loop.

    ``fmt`` (png, jpeg, exr, tiff, npy, npz, obj, ply, spd) is required for the text formats and must agree with the
    content for the binary ones.  Raises InputError (422) / LimitError (413) naming ``body`` or ``format``.
    """
    try:
        return _store_file(part, fmt)
    finally:
        if os.path.exists(part):
            os.unlink(part)


def _store_file(tmp: str, fmt: str | None) -> AssetInfo:
    limit = max_asset_bytes()
    size = os.path.getsize(tmp)
    if size > limit:
        raise LimitError("body", f"{size} bytes exceed the asset limit of {limit} bytes")
    if not size:
        raise InputError("body", "the asset is empty")
    with open(tmp, "rb") as fh:
        data = fh.read()
    sniffed = _sniff(data)
    if fmt is None:
        if sniffed is None:
            raise InputError("format", "give format (obj, spd, ...): the content is not a recognised binary format")
        fmt = sniffed
    if fmt not in FORMATS:
        raise InputError("format", f"unknown asset format {fmt!r}; accepted: {', '.join(FORMATS)}")
    if FORMATS[fmt] in ("image", "array") and sniffed != fmt:
        raise InputError("body", f"the content is not a {fmt} file")
    if fmt == "ply" and sniffed != "ply":
        raise InputError("body", "the content is not a PLY file")
    sha = hashlib.sha256(data).hexdigest()
    d = asset_dir()
    path = os.path.join(d, sha + EXTENSIONS[fmt])
    if FORMATS[fmt] == "image":
        details = _check_image(data, fmt, tmp)
    elif FORMATS[fmt] == "mesh":
        details = _check_mesh(data, fmt)
    elif FORMATS[fmt] == "array":
        details = _check_array(data, fmt)
    else:
        details = _check_spectrum(data)
    info = AssetInfo(id="asset:" + sha, format=fmt, category=FORMATS[fmt], bytes=len(data), details=details)
    meta = os.path.join(d, sha + ".json")
    with _LOCK:  # the quota check and the commit together
        total_limit = current().max_assets_total_bytes
        if not (os.path.exists(path) and os.path.exists(meta)) and committed_bytes(d) + len(data) > total_limit:
            raise LimitError("body", f"the asset store is full ({total_limit} bytes of committed assets)")
        os.replace(tmp, path)
        meta_part = os.path.join(d, _part_name(".json"))
        with open(meta_part, "w") as fh:
            json.dump(info.to_dict(), fh)
        os.replace(meta_part, meta)  # the asset counts (and is listed) once its metadata exists
    return info


def info(asset_id: str) -> AssetInfo | None:
    """Info of an uploaded asset ``asset:<sha256>`` (None if unknown)."""
    m = ASSET_RE.match(asset_id)
    if not m:
        return None
    try:
        with open(os.path.join(asset_dir(), m.group(1) + ".json")) as fh:
            return AssetInfo(**json.load(fh))
    except (OSError, ValueError, TypeError):
        return None


def list_assets() -> list[AssetInfo]:
    """Info of every uploaded asset, by id."""
    out = []
    for e in sorted(os.scandir(asset_dir()), key=lambda e: e.name):
        if e.name.endswith(".json") and re.fullmatch(r"[0-9a-f]{64}\.json", e.name):
            a = info("asset:" + e.name[:-5])
            if a is not None:
                out.append(a)
    return out


# ---------------------------------------------------------------- built-in assets
def _zone_plate_exr(path: str) -> None:
    """512 × 512 single-channel zone plate, L = 0.5 + 0.5·sin(k r²) on [−1, 1]², k = 200 rad per unit²."""
    # OpenEXR is an optional heavy dependency: imported only to write this built-in asset
    import OpenEXR  # noqa: PLC0415

    n = 512
    c = (np.arange(n) + 0.5) / n * 2 - 1
    x, y = np.meshgrid(c, -c)
    img = (0.5 + 0.5 * np.sin(200.0 * (x * x + y * y))).astype(np.float32)
    OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION}, {"Y": img}).write(path)


BUILTIN_ASSETS = {
    "zone_plate": (
        "exr",
        "512 × 512 grey zone plate 0.5 + 0.5·sin(200·r²) over the unit square [−1, 1]² "
        '(a bitmap texture: use as {"type": "bitmap", "filename": "builtin:zone_plate"})',
        _zone_plate_exr,
    ),
}


def resolve(ref: str, field: str, formats: tuple | None = None) -> str:
    """Absolute path of an allowed asset reference (of one of ``formats``, when given); InputError naming
    ``field`` for anything else."""

    def check(fmt):
        if formats is not None and fmt not in formats:
            raise InputError(field, f"{ref[:80]!r} is a {fmt} asset; this plugin reads {' or '.join(formats)}")

    m = ASSET_RE.match(ref)
    if m:
        a = info(ref)
        if a is None:
            raise InputError(field, f"no uploaded asset {ref!r} (POST /v1/assets returns the id to use)")
        check(a.format)
        return os.path.join(asset_dir(), m.group(1) + EXTENSIONS[a.format])
    m = BUILTIN_RE.match(ref)
    if m and m.group(1) in BUILTIN_ASSETS:
        fmt, _, make = BUILTIN_ASSETS[m.group(1)]
        check(fmt)
        d = os.path.join(asset_dir(), "builtin")
        os.makedirs(d, mode=0o700, exist_ok=True)
        path = os.path.join(d, m.group(1) + EXTENSIONS[fmt])
        with _LOCK:
            if not os.path.exists(path):
                tmp = scratch_path(EXTENSIONS[fmt])
                try:
                    make(tmp)
                    os.replace(tmp, path)
                finally:
                    if os.path.exists(tmp):
                        os.unlink(tmp)
        return path
    raise InputError(
        field,
        f'{ref[:80]!r} is not an allowed asset: scenes may only name files as "asset:<id>" '
        '(uploaded with POST /v1/assets) or "builtin:<name>" '
        f"({', '.join(BUILTIN_ASSETS)}); file names, paths and URLs are refused",
    )


def is_reference(value: str) -> bool:
    """Whether ``value`` has the form of an asset reference (``asset:<sha256>`` or ``builtin:<name>``)."""
    return bool(ASSET_RE.match(value) or BUILTIN_RE.match(value))
