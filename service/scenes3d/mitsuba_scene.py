"""Three-dimensional scenes through Mitsuba 3: spectral radiance along the sensor's own rays.

A 3-D scene is a radiance oracle of another kind: it cannot answer ``radiance(x, y)`` on a plane, only
the spectral radiance arriving along a ray.  It declares ``needs_rays = True`` and offers
:meth:`RayScene.ray_radiance`; the imaging integrand (:mod:`service.imaging`) draws, per sample, a
point on the photosite aperture, a point on the lens pupil and a wavelength, turns them into a ray with
the optics (``rays()``: camera coordinates) and the camera pose (:class:`service.engine.optics.CameraPose`:
world coordinates) and asks Mitsuba for the radiance along it:
``scene.integrator().sample(scene, sampler, ray)``, in the ``llvm_ad_spectral`` variant (or
``scalar_spectral`` where LLVM 19 cannot be loaded: the same numbers' statistics, about 30× slower; the
plan says which ran).  Mitsuba's camera, film and reconstruction filter are not used.

Scene descriptions
    ``builtin`` (:data:`BUILTINS`), ``scene_dict`` (a Mitsuba scene dictionary in JSON) or ``xml``
    (Mitsuba 3 XML, parsed here with expat — no DOCTYPE, entities, processing of ``<include>`` — and
    converted to the dictionary form).  Every description is checked before Mitsuba sees it
    (:func:`check_description`): nesting depth, object count, list and string sizes, finite numbers,
    an allow-list of plugin types, and file names: a ``filename`` must be a service asset
    (:mod:`service.assets`), and no other string may look like a path.  Sensors in the description
    only give the default camera pose; they are removed before loading (no film is allocated).

Units
    Lengths in metres (world units); emitted spectral radiance in W·sr⁻¹·m⁻²·nm⁻¹, wavelengths in nm.
    Spectra given as tables (``{"type": "spectrum", "value": [[λ, v], ...]}``, ``irregular``,
    ``regular``, ``uniform``, ``blackbody``) are used as given; RGB values are upsampled by Mitsuba
    (Jakob & Hanika 2019), emitter RGB additionally multiplied by its D65 illuminant spectrum.

Wavelengths (hero wavelength, Wilkie et al. 2014)
    Mitsuba's spectral variants carry 4 wavelengths per ray.  One canonical u gives
    λ_j = CDF⁻¹((u + j/4) mod 1), j = 0..3, with CDF that of Q_c(λ)·λ (the photon-weighted sensitivity
    of the photosite's class): each λ_j has the density Q_c λ / ∫Q_c λ, so each radiance enters with the
    weight 1/4, and the 4 are stratified over the sensitivity.

Time
    Mitsuba has no animated transforms: a 3-D scene is static, time is dropped (∫S(t)dt applied
    exactly) and a rolling shutter's line delay has no effect.

Batches, determinism and caching
    Rays go to Mitsuba in batches of a fixed size B (``SENSORIUM_MITSUBA_BATCH``, 2¹⁸ rays), padded with
    inactive lanes, so the kernel is compiled once per scene and batch shape.  Batches are canonical: ray
    g = photosite·n + sample goes to lane g mod B of batch g div B, and its Mitsuba random stream is
    seeded from its own canonical samples, so results do not depend on the tiling or on the threads.
    Loaded scenes are cached by the SHA-256 of their canonical description (LRU,
    ``SENSORIUM_MITSUBA_CACHE`` scenes).
"""

from __future__ import annotations

import glob
import hashlib
import json
import math
import os
import re
import subprocess
import sys
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np

from service.engine.errors import InputError, LimitError
from service.engine.imaging import splitmix64
from service.scenes3d import assets

LLVM_VARIANT = "llvm_ad_spectral"
SCALAR_VARIANT = "scalar_spectral"
WAVELENGTHS_PER_RAY = 4

# ---------------------------------------------------------------- limits of a scene description
MAX_DEPTH = 16  # nesting of objects and properties
MAX_NODES = 20000  # objects and properties together
MAX_LIST = 65536  # numbers in one list
MAX_STRING = 1024  # characters in one string
MAX_XML_BYTES = 4 * 1024 * 1024
MAX_PATH_DEPTH = 64  # Mitsuba max_depth
MAX_ABS = 1e12  # magnitude of any number


def _env_int(name: str, default: int) -> int:
    raw = os.environ.get(name)
    return int(raw) if raw is not None else default


# ---------------------------------------------------------------- allowed plugins
PLUGINS = {
    "shape": {"sphere", "rectangle", "disk", "cube", "cylinder", "obj", "ply", "shapegroup", "instance"},
    "bsdf": {
        "diffuse",
        "dielectric",
        "thindielectric",
        "roughdielectric",
        "conductor",
        "roughconductor",
        "plastic",
        "roughplastic",
        "twosided",
        "mask",
        "blendbsdf",
        "null",
        "principled",
        "bumpmap",
        "normalmap",
    },
    "emitter": {"area", "point", "spot", "directional", "constant", "envmap"},
    "texture": {"bitmap", "checkerboard"},
    "spectrum": {"uniform", "regular", "irregular", "blackbody", "d65"},
    "integrator": {"path", "direct", "volpath", "volpathmis"},
    "medium": {"homogeneous"},
    "phase": {"isotropic", "hg"},
    "sensor": {"perspective", "thinlens"},
    "film": {"hdrfilm", "specfilm"},
    "rfilter": {"box", "tent", "gaussian"},
    "sampler": {"independent", "stratified", "multijitter", "orthogonal", "ldsampler"},
}
TYPE_CATEGORY = {t: c for c, ts in PLUGINS.items() for t in ts}
#: plugins that read a file named by their ``filename`` property (it must be an asset)
FILE_PLUGINS = {"obj", "ply", "bitmap", "envmap", "spectrum"}
#: categories allowed only inside a sensor (the sensor is removed before loading)
SENSOR_ONLY = {"film", "rfilter", "sampler"}
#: asset formats each file-reading plugin accepts
ASSET_FORMATS = {
    "obj": ("obj",),
    "ply": ("ply",),
    "bitmap": ("png", "jpeg", "exr"),
    "envmap": ("png", "jpeg", "exr"),
    "spectrum": ("spd",),
}
SPECIAL_TYPES = {"rgb", "spectrum", "ref", "transform"}
KEY_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_.\-]{0,63}$")
PATHLIKE_RE = re.compile(r"[/\\~\x00$%]|\.\.|:")
TRANSFORM_OPS = ("translate", "rotate", "scale", "matrix", "lookat")

# ---------------------------------------------------------------- built-in scenes (canonical JSON form)
WHITE, GREEN, RED = [0.885809, 0.698859, 0.666422], [0.105421, 0.37798, 0.076425], [0.570068, 0.0430135, 0.0443706]


def _tf(*ops):
    return {"type": "transform", "ops": list(ops)}


def _cornell_box() -> dict:
    """Mitsuba's own Cornell box (mitsuba.cornell_box(), 2 m across), without its sensor."""
    ref = lambda i: {"type": "ref", "id": i}  # noqa: E731
    return {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 8},
        "white": {"type": "diffuse", "reflectance": {"type": "rgb", "value": WHITE}},
        "green": {"type": "diffuse", "reflectance": {"type": "rgb", "value": GREEN}},
        "red": {"type": "diffuse", "reflectance": {"type": "rgb", "value": RED}},
        "light": {
            "type": "rectangle",
            "to_world": _tf(
                {"scale": [0.23, 0.19, 0.19]},
                {"rotate": {"axis": [1, 0, 0], "angle": 90}},
                {"translate": [0.0, 0.99, 0.01]},
            ),
            "bsdf": ref("white"),
            "emitter": {"type": "area", "radiance": {"type": "rgb", "value": [18.387, 13.9873, 6.75357]}},
        },
        "floor": {
            "type": "rectangle",
            "to_world": _tf({"rotate": {"axis": [1, 0, 0], "angle": -90}}, {"translate": [0.0, -1.0, 0.0]}),
            "bsdf": ref("white"),
        },
        "ceiling": {
            "type": "rectangle",
            "to_world": _tf({"rotate": {"axis": [1, 0, 0], "angle": 90}}, {"translate": [0.0, 1.0, 0.0]}),
            "bsdf": ref("white"),
        },
        "back": {"type": "rectangle", "to_world": _tf({"translate": [0.0, 0.0, -1.0]}), "bsdf": ref("white")},
        "green-wall": {
            "type": "rectangle",
            "to_world": _tf({"rotate": {"axis": [0, 1, 0], "angle": -90}}, {"translate": [1.0, 0.0, 0.0]}),
            "bsdf": ref("green"),
        },
        "red-wall": {
            "type": "rectangle",
            "to_world": _tf({"rotate": {"axis": [0, 1, 0], "angle": 90}}, {"translate": [-1.0, 0.0, 0.0]}),
            "bsdf": ref("red"),
        },
        "small-box": {
            "type": "cube",
            "to_world": _tf(
                {"scale": 0.3}, {"rotate": {"axis": [0, 1, 0], "angle": -17}}, {"translate": [0.335, -0.7, 0.38]}
            ),
            "bsdf": ref("white"),
        },
        "large-box": {
            "type": "cube",
            "to_world": _tf(
                {"scale": [0.3, 0.61, 0.3]},
                {"rotate": {"axis": [0, 1, 0], "angle": 18.25}},
                {"translate": [-0.33, -0.4, -0.28]},
            ),
            "bsdf": ref("white"),
        },
    }


def _textured_plane() -> dict:
    """An emitting 1 m × 1 m plane z = 0 (facing +z) carrying a checkerboard chart of 8 × 8 squares of
    0.125 m: spectral radiance 0.9 and 0.1 W·sr⁻¹·m⁻²·nm⁻¹ (flat spectra); the square whose lower-left
    corner is (−0.5, −0.5) m is bright.  Nothing else: rays that miss it see 0."""
    return {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 2},
        "chart": {
            "type": "rectangle",
            "to_world": _tf({"scale": [0.5, 0.5, 1.0]}),
            "emitter": {
                "type": "area",
                "radiance": {
                    "type": "checkerboard",
                    "color0": {"type": "uniform", "value": 0.9},
                    "color1": {"type": "uniform", "value": 0.1},
                    "to_uv": _tf({"scale": [4.0, 4.0, 1.0]}),
                },
            },
            "bsdf": {"type": "diffuse", "reflectance": {"type": "uniform", "value": 0.0}},
        },
    }


def _sphere_envmap() -> dict:
    """A diffuse sphere (radius 0.5 m at the origin, reflectance 0.5, flat) under a uniform environment of
    spectral radiance 1 W·sr⁻¹·m⁻²·nm⁻¹: a convex body sees only the sky, so its radiance is exactly
    0.5 and the background exactly 1 (a closed form for the renderer)."""
    return {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": 8},
        "sky": {"type": "constant", "radiance": {"type": "uniform", "value": 1.0}},
        "ball": {
            "type": "sphere",
            "center": [0.0, 0.0, 0.0],
            "radius": 0.5,
            "bsdf": {"type": "diffuse", "reflectance": {"type": "uniform", "value": 0.5}},
        },
    }


@dataclass(frozen=True)
class Builtin:
    name: str
    description: str
    make: object
    camera: dict
    fov_deg: float  # the field of view the scene is framed for (full angle along the smaller sensor side)


BUILTINS = {
    "cornell_box": Builtin(
        "cornell_box",
        "Mitsuba's Cornell box (mitsuba.cornell_box()): 2 m box, area light "
        "(RGB radiance 18.4, 14.0, 6.75 upsampled × D65), path tracer max_depth 8",
        _cornell_box,
        {"origin": [0.0, 0.0, 3.9], "target": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0]},
        39.3077,
    ),
    "textured_plane": Builtin(
        "textured_plane",
        _textured_plane.__doc__.split("\n")[0] + " 8 × 8 checkerboard "
        "chart (0.9 / 0.1 W·sr⁻¹·m⁻²·nm⁻¹), the analytic checkerboard scene in 3-D",
        _textured_plane,
        {"origin": [0.0, 0.0, 1.0], "target": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0]},
        53.13,
    ),
    "sphere_envmap": Builtin(
        "sphere_envmap",
        "diffuse sphere (r = 0.5 m, reflectance 0.5) under a uniform "
        "environment of 1 W·sr⁻¹·m⁻²·nm⁻¹: sphere radiance exactly 0.5, background 1",
        _sphere_envmap,
        {"origin": [0.0, 0.0, 3.0], "target": [0.0, 0.0, 0.0], "up": [0.0, 1.0, 0.0]},
        30.0,
    ),
}


def builtin_entry(name: str) -> dict:
    """A built-in scene as listed by GET /v1/scenes: description, default camera, framing, the dictionary."""
    b = BUILTINS[name]
    return {
        "name": b.name,
        "description": b.description,
        "camera": b.camera,
        "framed_fov_deg": b.fov_deg,
        "units": {"length": "m", "spectral_radiance": "W·sr⁻¹·m⁻²·nm⁻¹"},
        "scene": {"kind": "mitsuba", "builtin": b.name},
        "scene_dict": b.make(),
    }


# ---------------------------------------------------------------- transforms (numpy, Mitsuba's conventions)
def _rotation(axis, angle_deg) -> np.ndarray:
    a = np.asarray(axis, dtype=np.float64)
    n = np.linalg.norm(a)
    if not n > 0:
        raise ValueError("rotation axis is zero")
    x, y, z = a / n
    t = math.radians(angle_deg)
    c, s = math.cos(t), math.sin(t)
    C = 1 - c
    m = np.eye(4)
    m[:3, :3] = [
        [c + x * x * C, x * y * C - z * s, x * z * C + y * s],
        [y * x * C + z * s, c + y * y * C, y * z * C - x * s],
        [z * x * C - y * s, z * y * C + x * s, c + z * z * C],
    ]
    return m


def _look_at(origin, target, up) -> np.ndarray:
    """Mitsuba's look_at: columns (left, up, forward, origin)."""
    o, t, u = (np.asarray(v, dtype=np.float64) for v in (origin, target, up))
    d = t - o
    if not np.linalg.norm(d) > 0:
        raise ValueError("lookat target coincides with origin")
    d /= np.linalg.norm(d)
    left = np.cross(u, d)
    if not np.linalg.norm(left) > 0:
        raise ValueError("lookat up is parallel to the view direction")
    left /= np.linalg.norm(left)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = left, np.cross(d, left), d, o
    return m


def transform_matrix(node: dict) -> np.ndarray:
    """4 × 4 matrix of a canonical transform: ``matrix`` or ``ops`` applied in order (M = op_n ⋯ op_1)."""
    if "matrix" in node:
        return np.asarray(node["matrix"], dtype=np.float64).reshape(4, 4)
    m = np.eye(4)
    for op in node.get("ops", []):
        ((kind, arg),) = op.items()
        if kind == "translate":
            step = np.eye(4)
            step[:3, 3] = arg
        elif kind == "scale":
            step = np.diag(list(np.broadcast_to(np.asarray(arg, dtype=np.float64), (3,))) + [1.0])
        elif kind == "rotate":
            step = _rotation(arg["axis"], arg["angle"])
        elif kind == "matrix":
            step = np.asarray(arg, dtype=np.float64).reshape(4, 4)
        else:
            step = _look_at(arg["origin"], arg["target"], arg.get("up", [0.0, 1.0, 0.0]))
        m = step @ m
    return m


# ---------------------------------------------------------------- checking a description
@dataclass
class Checked:
    """A checked canonical description: what loading needs and what the plan reports."""

    desc: dict  # canonical, with sensors removed and the integrator set
    sensor_pose: dict | None  # origin/target/up of the description's first sensor
    assets: dict = field(default_factory=dict)  # reference -> [(field, plugin type), ...]
    uses_rgb: bool = False
    integrator: dict = field(default_factory=dict)


def _number_ok(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and abs(v) <= MAX_ABS


class _Checker:
    def __init__(self, prefix: str):
        self.prefix = prefix
        self.nodes = 0
        self.assets: dict = {}
        self.uses_rgb = False

    def fail(self, path, msg, limit=False):
        where = ".".join([self.prefix] + [str(p) for p in path])
        raise (LimitError if limit else InputError)(where, msg)

    def count(self, path):
        self.nodes += 1
        if self.nodes > MAX_NODES:
            self.fail(path, f"the scene has more than {MAX_NODES} objects and properties", limit=True)
        if len(path) > MAX_DEPTH:
            self.fail(path, f"the scene is nested deeper than {MAX_DEPTH} levels", limit=True)

    def string(self, path, key, v, plugin=None):
        if len(v) > MAX_STRING:
            self.fail(path, f"string longer than {MAX_STRING} characters", limit=True)
        if key == "filename":
            if not assets.is_reference(v):
                self.fail(
                    path,
                    f'{v[:80]!r} is not an allowed asset: files may only be named as "asset:<id>" '
                    '(POST /v1/assets) or "builtin:<name>"; file names, paths and URLs are refused',
                )
            self.assets.setdefault(v, []).append((".".join([self.prefix] + [str(p) for p in path]), plugin))
        elif PATHLIKE_RE.search(v):
            self.fail(
                path,
                f"string {v[:80]!r} looks like a path or reference (/, \\, .., ~, :, $, %): only a "
                "'filename' may name a file, and only as a service asset",
            )

    def numbers(self, path, v, nested=1):
        if len(v) > MAX_LIST:
            self.fail(path, f"list longer than {MAX_LIST}", limit=True)
        for i, x in enumerate(v):
            if isinstance(x, list) and nested > 0:
                self.numbers(path + [i], x, nested - 1)
            elif not _number_ok(x):
                self.fail(path + [i], "expected a finite number (|x| ≤ 1e12)")

    def value(self, path, key, v, parent_type):
        self.count(path)
        if isinstance(v, bool):
            return
        if isinstance(v, (int, float)):
            if not _number_ok(v):
                self.fail(path, "numbers must be finite and |x| ≤ 1e12")
            return
        if isinstance(v, str):
            return self.string(path, key, v, parent_type)
        if isinstance(v, list):
            return self.numbers(path, v)
        if isinstance(v, dict):
            return self.obj(path, v, inside=parent_type)
        if v is None:
            self.fail(path, "null is not a Mitsuba property value")
        self.fail(path, f"unsupported value of type {type(v).__name__}")

    def transform(self, path, node):
        keys = set(node) - {"type"}
        if keys == {"matrix"}:
            m = node["matrix"]
            self.numbers(path + ["matrix"], m)
            if np.asarray(m, dtype=object).size != 16 or np.asarray(m, dtype=np.float64).size != 16:
                self.fail(path + ["matrix"], "a transform matrix has 16 numbers (4 × 4, rows)")
            return
        if keys != {"ops"} or not isinstance(node["ops"], list):
            self.fail(
                path, 'a transform is {"type": "transform", "ops": [...]} or {"type": "transform", "matrix": [[4 × 4]]}'
            )
        if len(node["ops"]) > 64:
            self.fail(path + ["ops"], "at most 64 transform operations", limit=True)
        for i, op in enumerate(node["ops"]):
            p = path + ["ops", i]
            self.count(p)
            if not isinstance(op, dict) or len(op) != 1 or next(iter(op)) not in TRANSFORM_OPS:
                self.fail(p, f'each op is one of {", ".join(TRANSFORM_OPS)}: {{"translate": [x, y, z]}}')
            ((kind, arg),) = op.items()
            if kind in ("translate",):
                ok = isinstance(arg, list) and len(arg) == 3 and all(_number_ok(x) for x in arg)
            elif kind == "scale":
                ok = _number_ok(arg) or (isinstance(arg, list) and len(arg) == 3 and all(_number_ok(x) for x in arg))
            elif kind == "rotate":
                ok = (
                    isinstance(arg, dict)
                    and set(arg) == {"axis", "angle"}
                    and _number_ok(arg["angle"])
                    and isinstance(arg["axis"], list)
                    and len(arg["axis"]) == 3
                    and all(_number_ok(x) for x in arg["axis"])
                    and any(arg["axis"])
                )
            elif kind == "matrix":
                ok = isinstance(arg, list) and np.asarray(arg, dtype=object).size == 16
                if ok:
                    self.numbers(p + [kind], arg)
            else:
                ok = (
                    isinstance(arg, dict)
                    and {"origin", "target"} <= set(arg) <= {"origin", "target", "up"}
                    and all(
                        isinstance(arg[k], list) and len(arg[k]) == 3 and all(_number_ok(x) for x in arg[k])
                        for k in arg
                    )
                )
            if not ok:
                self.fail(
                    p + [kind],
                    {
                        "translate": "[x, y, z] metres",
                        "scale": "a number or [sx, sy, sz]",
                        "rotate": '{"axis": [x, y, z] (non-zero), "angle": degrees}',
                        "matrix": "16 numbers (4 × 4, rows)",
                        "lookat": '{"origin": [..], "target": [..], "up": [..]}',
                    }[kind],
                )
        try:
            m = transform_matrix(node)
        except ValueError as exc:
            self.fail(path, str(exc))
        if not np.all(np.isfinite(m)) or not abs(np.linalg.det(m)) > 1e-30:
            self.fail(path, "the transform is not finite or not invertible (zero scale?)")

    def obj(self, path, node, inside=None):
        t = node.get("type")
        if not isinstance(t, str):
            self.fail(path + ["type"], 'every object needs a "type" (a Mitsuba plugin name)')
        if t == "scene" and path:
            self.fail(path + ["type"], "a scene may not be nested")
        if t == "transform":
            return self.transform(path, node)
        if t == "ref":
            if set(node) - {"type", "id"} or not isinstance(node.get("id"), str) or not KEY_RE.match(node["id"]):
                self.fail(path, 'a reference is {"type": "ref", "id": name}')
            return
        if t == "rgb":
            v = node.get("value")
            if set(node) - {"type", "value"} or not (
                _number_ok(v) or (isinstance(v, list) and len(v) == 3 and all(_number_ok(x) for x in v))
            ):
                self.fail(path, 'rgb is {"type": "rgb", "value": [r, g, b]}')
            self.uses_rgb = True
            return
        if t == "spectrum":
            keys = set(node) - {"type"}
            if keys == {"filename"}:
                self.count(path + ["filename"])
                return (
                    self.string(path + ["filename"], "filename", node["filename"], "spectrum")
                    if isinstance(node["filename"], str)
                    else self.fail(path + ["filename"], "a file name is a string")
                )
            v = node.get("value")
            ok = keys == {"value"} and (
                _number_ok(v)
                or (
                    isinstance(v, list)
                    and 2 <= len(v) <= MAX_LIST
                    and all(isinstance(p, list) and len(p) == 2 and all(_number_ok(x) for x in p) for p in v)
                )
            )
            if not ok:
                self.fail(
                    path, 'spectrum is {"type": "spectrum", "value": v or [[λ nm, v], ...]} (or "filename": an asset)'
                )
            if isinstance(v, list):
                wl = [p[0] for p in v]
                if any(b <= a for a, b in zip(wl, wl[1:])):
                    self.fail(path + ["value"], "wavelengths must be strictly increasing")
            return
        if t == "scene":
            category = "scene"
        elif t in TYPE_CATEGORY:
            category = TYPE_CATEGORY[t]
        else:
            self.fail(
                path + ["type"],
                f"unknown or disallowed plugin type {t[:64]!r}; allowed: "
                + "; ".join(f"{c}: {', '.join(sorted(ts))}" for c, ts in PLUGINS.items()),
            )
        if category in SENSOR_ONLY and inside not in PLUGINS["sensor"]:
            self.fail(path + ["type"], f"a {category} is only accepted inside a sensor (and is not used)")
        if category in ("sensor", "integrator") and len(path) != 1:
            self.fail(path + ["type"], f"a {category} belongs at the top level of the scene")
        if "filename" in node and t not in FILE_PLUGINS:
            self.fail(path + ["filename"], f"plugin {t!r} takes no filename")
        if t in ("obj", "ply", "bitmap", "envmap") and "filename" not in node:
            self.fail(path + ["filename"], f'plugin {t!r} needs a filename (an asset: "asset:<id>")')
        if category == "integrator":
            md = node.get("max_depth", 8)
            if not (isinstance(md, int) and not isinstance(md, bool) and 1 <= md <= MAX_PATH_DEPTH):
                self.fail(
                    path + ["max_depth"],
                    f"max_depth must be an integer in 1..{MAX_PATH_DEPTH} (unbounded paths are refused)",
                )
        for k, v in node.items():
            if k == "type":
                continue
            if not isinstance(k, str) or not KEY_RE.match(k):
                self.fail(
                    path + [str(k)[:64]],
                    "property and object names are letters, digits, _ . - (at most 64, starting with a letter or _)",
                )
            if k == "id":
                self.fail(path + [k], "ids are the keys of top-level objects; nested objects cannot carry one")
            self.value(path + [k], k, v, t)


def check_description(desc, prefix: str, max_depth: int | None = None) -> Checked:
    """Check a canonical description (no Mitsuba involved) and prepare it for loading.

    Raises InputError / LimitError naming the offending property as ``<prefix>.<key>...``.  Returns the
    description with its sensors removed (the first one's pose kept) and its integrator set
    (``max_depth`` overrides).
    """
    if not isinstance(desc, dict):
        raise InputError(prefix, "a scene dictionary is a JSON object")
    if desc.get("type") != "scene":
        raise InputError(prefix + ".type", 'the top-level object must have "type": "scene"')
    ch = _Checker(prefix)
    ch.obj([], desc)
    out = {}
    pose = None
    integrators = []
    for k, v in desc.items():
        if isinstance(v, dict) and TYPE_CATEGORY.get(v.get("type")) == "sensor":
            if pose is None and isinstance(v.get("to_world"), dict):
                m = transform_matrix(v["to_world"])
                o, f, u = m[:3, 3], m[:3, 2], m[:3, 1]
                if np.linalg.norm(f) > 0 and np.linalg.norm(u) > 0:
                    pose = {"origin": o.tolist(), "target": (o + f / np.linalg.norm(f)).tolist(), "up": u.tolist()}
            continue
        if isinstance(v, dict) and TYPE_CATEGORY.get(v.get("type")) == "integrator":
            integrators.append(k)
        out[k] = v
    if len(integrators) > 1:
        raise InputError(f"{prefix}.{integrators[1]}", "more than one integrator")
    if integrators:
        integ = dict(out.pop(integrators[0]))
    else:
        integ = {"type": "path", "max_depth": 8}
    if max_depth is not None:
        integ["max_depth"] = int(max_depth)
    out["integrator"] = integ
    return Checked(desc=out, sensor_pose=pose, assets=ch.assets, uses_rgb=ch.uses_rgb, integrator=integ)


# ---------------------------------------------------------------- XML (expat, hardened) → dictionary form
OBJECT_TAGS = {
    "shape",
    "bsdf",
    "emitter",
    "texture",
    "integrator",
    "sensor",
    "medium",
    "phase",
    "film",
    "rfilter",
    "sampler",
    "volume",
}


class _XNode:
    __slots__ = ("tag", "attrs", "children")

    def __init__(self, tag, attrs):
        self.tag, self.attrs, self.children = tag, attrs, []


def _parse_xml(text: str, field: str) -> _XNode:
    """Parse with expat, refusing DOCTYPE, entity declarations and references, and deep or huge trees."""
    from xml.parsers import expat

    if len(text.encode("utf-8", "replace")) > MAX_XML_BYTES:
        raise LimitError(field, f"XML longer than {MAX_XML_BYTES} bytes")
    if re.search(r"<!\s*(DOCTYPE|ENTITY)", text, flags=re.I):
        raise InputError(field, "DOCTYPE and ENTITY declarations are refused (no DTDs or entity expansion)")

    class Refuse(Exception):
        pass

    p = expat.ParserCreate()
    p.SetParamEntityParsing(expat.XML_PARAM_ENTITY_PARSING_NEVER)
    root: list = []
    stack: list = []
    count = [0]

    def refuse(msg, limit=False):
        raise Refuse((msg, limit))

    def start(tag, attrs):
        count[0] += 1
        if count[0] > MAX_NODES:
            refuse(f"more than {MAX_NODES} elements", True)
        if len(stack) >= MAX_DEPTH:
            refuse(f"elements nested deeper than {MAX_DEPTH} levels", True)
        node = _XNode(tag, dict(attrs))
        (stack[-1].children if stack else root).append(node)
        stack.append(node)

    def end(tag):
        stack.pop()

    def chars(data):
        if data.strip():
            refuse(f"unexpected text {data.strip()[:40]!r}")

    p.StartElementHandler = start
    p.EndElementHandler = end
    p.CharacterDataHandler = chars
    p.StartDoctypeDeclHandler = lambda *a: refuse("DOCTYPE declarations are refused")
    p.EntityDeclHandler = lambda *a: refuse("entity declarations are refused")
    p.UnparsedEntityDeclHandler = lambda *a: refuse("entity declarations are refused")
    p.ExternalEntityRefHandler = lambda *a: refuse("external entities are refused")
    p.SkippedEntityHandler = lambda *a: refuse("entity references are refused")
    p.DefaultHandler = lambda data: refuse("entity references are refused") if data.startswith("&") else None
    try:
        p.Parse(text, True)
    except Refuse as exc:
        msg, limit = exc.args[0]
        raise (LimitError if limit else InputError)(field, msg) from None
    except expat.ExpatError as exc:
        raise InputError(field, f"not well-formed XML: {exc}") from None
    if len(root) != 1 or root[0].tag != "scene":
        raise InputError(field, "the XML document must have one <scene> root element")
    return root[0]


def _floats(text: str, n: int | None, where: str) -> list[float]:
    try:
        vals = [float(v) for v in re.split(r"[,\s]+", text.strip()) if v]
    except ValueError:
        raise InputError(where, f"expected numbers, got {text[:60]!r}") from None
    if n is not None and len(vals) != n:
        raise InputError(where, f"expected {n} numbers, got {len(vals)}")
    return vals


def xml_to_dict(text: str, field: str = "scene.xml") -> dict:
    """Mitsuba 3 XML → the canonical dictionary form (then checked like any dictionary).

    Supported: objects (shape, bsdf, emitter, texture, integrator, sensor, medium, phase, film, rfilter,
    sampler, spectrum with a type), properties float, integer, boolean, string, point, vector, rgb,
    spectrum, transform (translate, rotate, scale, matrix, lookat), ref, and ``<default>`` parameters
    (``$name``).  ``<include>``, ``<path>`` and ``<alias>`` are refused.
    """
    root = _parse_xml(text, field)
    defaults: dict[str, str] = {}

    def sub(v: str, where: str) -> str:
        def rep(m):
            if m.group(1) not in defaults:
                raise InputError(where, f"undefined parameter ${m.group(1)} (declare it with <default>)")
            return defaults[m.group(1)]

        return re.sub(r"\$([A-Za-z_][A-Za-z0-9_]*)", rep, v)

    def attr(node, name, where, default=None):
        v = node.attrs.get(name)
        return default if v is None else sub(v, where)

    def transform(node, where):
        ops = []
        for c in node.children:
            w = f"{where}.{c.tag}"
            if c.tag == "translate":
                v = attr(c, "value", w)
                ops.append({"translate": _floats(v, 3, w) if v else [float(attr(c, a, w, 0)) for a in "xyz"]})
            elif c.tag == "scale":
                v = attr(c, "value", w)
                if v is not None:
                    vals = _floats(v, None, w)
                    ops.append({"scale": vals[0] if len(vals) == 1 else vals})
                else:
                    ops.append({"scale": [float(attr(c, a, w, 1)) for a in "xyz"]})
            elif c.tag == "rotate":
                v = attr(c, "value", w)
                axis = _floats(v, 3, w) if v else [float(attr(c, a, w, 0)) for a in "xyz"]
                ops.append({"rotate": {"axis": axis, "angle": float(attr(c, "angle", w, 0))}})
            elif c.tag == "matrix":
                vals = _floats(attr(c, "value", w, ""), None, w)
                if len(vals) not in (9, 16):
                    raise InputError(w, "a matrix has 16 (or 9) numbers")
                if len(vals) == 9:
                    m = np.eye(4)
                    m[:3, :3] = np.reshape(vals, (3, 3))
                    vals = m.ravel().tolist()
                ops.append({"matrix": np.reshape(vals, (4, 4)).tolist()})
            elif c.tag == "lookat":
                la = {k: _floats(attr(c, k, w, ""), 3, w) for k in ("origin", "target")}
                la["up"] = _floats(attr(c, "up", w, "0, 1, 0"), 3, w)
                ops.append({"lookat": la})
            else:
                raise InputError(w, f"unknown transform operation <{c.tag}>")
        return {"type": "transform", "ops": ops}

    def prop(node, where, auto):
        tag = node.tag
        name = attr(node, "name", where)
        w = f"{where}.{name or auto}"
        if tag in ("include", "path", "alias"):
            raise InputError(f"{where}.{tag}", f"<{tag}> is refused: scenes may not read other files or search paths")
        if tag in OBJECT_TAGS or (tag == "spectrum" and "type" in node.attrs):
            return name or attr(node, "id", w) or auto, obj(node, w)
        if tag == "ref":
            return name or auto, {"type": "ref", "id": attr(node, "id", w, "")}
        if tag in ("float", "integer", "boolean", "string", "point", "vector", "rgb", "spectrum", "transform"):
            if name is None:
                raise InputError(w, f"<{tag}> needs a name")
        if tag == "float":
            return name, _floats(attr(node, "value", w, ""), 1, w)[0]
        if tag == "integer":
            try:
                return name, int(attr(node, "value", w, ""))
            except ValueError:
                raise InputError(w, "expected an integer") from None
        if tag == "boolean":
            v = attr(node, "value", w, "").lower()
            if v not in ("true", "false"):
                raise InputError(w, "expected true or false")
            return name, v == "true"
        if tag == "string":
            return name, attr(node, "value", w, "")
        if tag in ("point", "vector"):
            v = attr(node, "value", w)
            return name, _floats(v, 3, w) if v else [float(attr(node, a, w, 0)) for a in "xyz"]
        if tag == "rgb":
            vals = _floats(attr(node, "value", w, ""), None, w)
            if len(vals) not in (1, 3):
                raise InputError(w, "rgb has 1 or 3 numbers")
            return name, {"type": "rgb", "value": vals * 3 if len(vals) == 1 else vals}
        if tag == "spectrum":
            if "filename" in node.attrs:
                return name, {"type": "spectrum", "filename": attr(node, "filename", w)}
            v = attr(node, "value", w, "")
            if ":" in v:
                pairs = []
                for item in v.split(","):
                    a, _, b = item.partition(":")
                    pairs.append(_floats(a, 1, w) + _floats(b, 1, w))
                return name, {"type": "spectrum", "value": pairs}
            return name, {"type": "spectrum", "value": _floats(v, 1, w)[0]}
        if tag == "transform":
            return name, transform(node, w)
        raise InputError(w, f"unknown element <{tag}>")

    def obj(node, where):
        if "type" not in node.attrs:
            raise InputError(where, f"<{node.tag}> needs a type")
        out = {"type": attr(node, "type", where)}
        for i, c in enumerate(node.children):
            k, v = prop(c, where, c.tag if c.tag not in out and c.tag in OBJECT_TAGS else f"{c.tag}_{i}")
            if k in out:
                raise InputError(f"{where}.{k}", "given twice")
            out[k] = v
        return out

    for c in root.children:
        if c.tag == "default":
            n, v = c.attrs.get("name"), c.attrs.get("value")
            if not n or v is None:
                raise InputError(f"{field}.default", "<default> needs name and value")
            defaults.setdefault(n, v)
    scene = {"type": "scene"}
    for i, c in enumerate(root.children):
        if c.tag == "default":
            continue
        k, v = prop(c, field, c.tag if c.tag not in scene and c.tag in ("integrator", "sensor") else f"{c.tag}_{i}")
        if k in scene:
            raise InputError(f"{field}.{k}", "given twice")
        scene[k] = v
    return scene


# ---------------------------------------------------------------- the renderer: variant selection
@dataclass(frozen=True)
class Renderer:
    """Which Mitsuba variant serves 3-D scenes, and why."""

    variant: str
    reason: str
    llvm_path: str | None
    version: str


_RENDERER: Renderer | None = None
_RENDERER_LOCK = threading.Lock()
MI_LOCK = threading.RLock()  # Mitsuba and Dr.Jit calls, one at a time (Dr.Jit threads inside each)

_LLVM_GLOBS = (
    "/usr/lib/*/libLLVM.so.19*",
    "/usr/lib/*/libLLVM-19.so*",
    "/usr/lib/llvm-19/lib/libLLVM*.so*",
    "/usr/lib64/libLLVM.so.19*",
    "/usr/lib64/libLLVM-19.so*",
    "/usr/local/lib/libLLVM*19*.so*",
)


def find_llvm19() -> str | None:
    """Path of a libLLVM 19 shared library (DRJIT_LIBLLVM_PATH first), or None."""
    env = os.environ.get("DRJIT_LIBLLVM_PATH")
    if env:
        return env if os.path.exists(env) else None
    for pattern in _LLVM_GLOBS:
        hits = sorted(glob.glob(pattern))
        if hits:
            return hits[0]
    return None


_PROBE = (
    "import mitsuba as mi, drjit as dr\nmi.set_variant('llvm_ad_spectral')\n"
    "x = dr.arange(mi.Float, 100)\nprint('OK', dr.sum(x * x))\n"
)


def _probe_llvm(path: str) -> tuple[bool, str]:
    """Run the LLVM variant in a child process first: a wrong libLLVM can abort the process."""
    env = dict(os.environ, DRJIT_LIBLLVM_PATH=path)
    try:
        r = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, timeout=180)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return False, f"LLVM probe failed ({type(exc).__name__})"
    if r.returncode == 0 and "OK" in r.stdout:
        return True, f"LLVM {os.path.basename(path)} loaded"
    tail = (r.stderr or r.stdout).strip().splitlines()[-1:] or ["exit status %d" % r.returncode]
    return False, f"{LLVM_VARIANT} unavailable with {os.path.basename(path)}: {tail[0][:200]}"


def renderer() -> Renderer:
    """Select the variant once per process: ``llvm_ad_spectral`` where a libLLVM 19 loads (checked in a child
    process), else ``scalar_spectral``.  ``SENSORIUM_MITSUBA_VARIANT`` = scalar_spectral | llvm_ad_spectral
    forces one (llvm_ad_spectral without the probe)."""
    global _RENDERER
    with _RENDERER_LOCK:
        if _RENDERER is not None:
            return _RENDERER
        forced = os.environ.get("SENSORIUM_MITSUBA_VARIANT", "auto").strip() or "auto"
        path = None
        if forced == SCALAR_VARIANT:
            variant, reason = SCALAR_VARIANT, "SENSORIUM_MITSUBA_VARIANT=scalar_spectral"
        elif forced in ("auto", LLVM_VARIANT):
            path = find_llvm19()
            if path is None:
                variant, reason = (
                    SCALAR_VARIANT,
                    (
                        "fallback: no libLLVM 19 found (install libllvm19 and set "
                        "DRJIT_LIBLLVM_PATH); scalar_spectral is much slower"
                    ),
                )
            elif forced == LLVM_VARIANT:
                variant, reason = LLVM_VARIANT, "SENSORIUM_MITSUBA_VARIANT=llvm_ad_spectral"
            else:
                ok, why = _probe_llvm(path)
                variant, reason = (LLVM_VARIANT, why) if ok else (SCALAR_VARIANT, "fallback: " + why)
        else:
            raise RuntimeError(f"SENSORIUM_MITSUBA_VARIANT={forced!r}: use auto, llvm_ad_spectral or scalar_spectral")
        if variant == LLVM_VARIANT:
            os.environ["DRJIT_LIBLLVM_PATH"] = path
        import mitsuba as mi

        with MI_LOCK:
            mi.set_variant(variant)
        _RENDERER = Renderer(variant, reason, path if variant == LLVM_VARIANT else None, mi.__version__)
        return _RENDERER


def _mi():
    """The mitsuba module with the service's variant active."""
    r = renderer()
    import mitsuba as mi

    if mi.variant() != r.variant:
        mi.set_variant(r.variant)
    return mi


def batch_rays() -> int:
    """Rays per Mitsuba call (fixed: the kernel is compiled once per scene and batch shape)."""
    return max(1024, _env_int("SENSORIUM_MITSUBA_BATCH", 1 << 18))


def scalar_max_rays() -> int:
    """Most rays one request may trace in the scalar fallback (about 17 µs each)."""
    return _env_int("SENSORIUM_MITSUBA_SCALAR_MAX_RAYS", 1 << 20)


# ---------------------------------------------------------------- conversion to Mitsuba and loading
def _to_mitsuba(mi, node, resolved: dict):
    if isinstance(node, dict):
        t = node.get("type")
        if t == "transform":
            return mi.ScalarTransform4f(transform_matrix(node).tolist())
        if t == "spectrum" and isinstance(node.get("value"), list):
            return {"type": "spectrum", "value": [(float(a), float(b)) for a, b in node["value"]]}
        out = {}
        for k, v in node.items():
            if k == "filename" and isinstance(v, str):
                out[k] = resolved[v]
            else:
                out[k] = _to_mitsuba(mi, v, resolved)
        return out
    if isinstance(node, list):
        return [_to_mitsuba(mi, v, resolved) for v in node]
    return node


def _sanitize(msg: str, resolved: dict) -> str:
    """Mitsuba's message without source locations or host paths (asset paths become their ids)."""
    for ref, path in resolved.items():
        msg = msg.replace(path, ref).replace(os.path.basename(path), ref)
    msg = re.sub(r"\[[A-Za-z0-9_]+\.(cpp|h|py):\d+\]\s*", "", msg)
    msg = re.sub(r"(?<![\w:])(/[^\s\"'/]+)+/", "", msg)  # directories of any remaining absolute path
    return msg.strip()[:2000]


@dataclass
class LoadedScene:
    """A Mitsuba scene loaded once and shared by the requests that describe it."""

    key: str
    scene: object
    variant: str
    emitters: int
    load_s: float
    checked: Checked
    peaks: dict = field(default_factory=dict)  # camera origin -> probed peak radiance

    def trace(self, origins, directions, wavelengths, ray_ids, seeds) -> tuple[np.ndarray, int, int]:
        """Radiance (N, 4) in W·sr⁻¹·m⁻²·nm⁻¹ along N world rays at 4 wavelengths each (nm).

        ``ray_ids`` (N,) uint64 canonical ray indices choose the batch (id div B) and lane (id mod B);
        ``seeds`` (N,) uint32 seed each lane's random stream.  Returns (radiance, Mitsuba calls, rays with
        non-finite radiance — rare numerical failures of a path — which are returned as 0).
        """
        n = len(origins)
        out = np.zeros((n, WAVELENGTHS_PER_RAY))
        calls = 0
        if n == 0:
            return out, 0, 0
        with MI_LOCK:
            mi = _mi()
            integ = self.scene.integrator()
            sampler = mi.load_dict({"type": "independent"})
            if self.variant == SCALAR_VARIANT:
                o, d, w, s = origins.tolist(), directions.tolist(), wavelengths.tolist(), seeds.tolist()
                for i in range(n):
                    sampler.seed(int(s[i]))
                    ray = mi.Ray3f(mi.Point3f(*o[i]), mi.Vector3f(*d[i]), 0.0, mi.Spectrum(*w[i]))
                    L, _, _ = integ.sample(self.scene, sampler, ray)
                    out[i] = np.asarray(L, dtype=np.float64).reshape(-1)[:WAVELENGTHS_PER_RAY]
                calls = n
            else:
                B = batch_rays()
                chunk = ray_ids // np.uint64(B)
                lane = (ray_ids % np.uint64(B)).astype(np.int64)
                order = np.argsort(chunk, kind="stable")
                bounds = np.flatnonzero(np.diff(chunk[order])) + 1
                for sel in np.split(order, bounds):
                    ln = lane[sel]
                    buf = _Batch(B)
                    buf.fill(ln, origins[sel], directions[sel], wavelengths[sel], seeds[sel])
                    sampler.seed(mi.UInt32(buf.seed), B)
                    ray = mi.Ray3f(
                        mi.Point3f(*(mi.Float(buf.o[j]) for j in range(3))),
                        mi.Vector3f(*(mi.Float(buf.d[j]) for j in range(3))),
                        0.0,
                        mi.Spectrum(*(mi.Float(buf.w[j]) for j in range(WAVELENGTHS_PER_RAY))),
                    )
                    L, _, _ = integ.sample(self.scene, sampler, ray, None, mi.Bool(buf.active))
                    out[sel] = np.asarray(L, dtype=np.float64)[:, ln].T
                    calls += 1
        bad = ~np.isfinite(out)
        n_bad = int(bad.any(axis=1).sum())
        if n_bad:
            out[bad] = 0.0
        return out, calls, n_bad


def _aligned(shape, dtype) -> np.ndarray:
    """A zeroed array on a 64-byte boundary (Dr.Jit specialises kernels on the alignment of the memory it
    maps: unaligned numpy buffers would recompile the kernel on every call)."""
    dtype = np.dtype(dtype)
    nbytes = int(np.prod(shape)) * dtype.itemsize
    raw = np.zeros(nbytes + 64, dtype=np.uint8)
    off = (-raw.ctypes.data) % 64
    return raw[off : off + nbytes].view(dtype).reshape(shape)


class _Batch:
    """Fixed-size, 64-byte-aligned input arrays of one Mitsuba call (inactive lanes padded)."""

    def __init__(self, B: int):
        self.o = _aligned((3, B), np.float32)
        self.d = _aligned((3, B), np.float32)
        self.d[2] = 1.0
        self.w = _aligned((WAVELENGTHS_PER_RAY, B), np.float32)
        self.w[:] = 550.0
        self.seed = _aligned((B,), np.uint32)
        self.active = _aligned((B,), np.bool_)

    def fill(self, lanes, o, d, w, s):
        self.o[:, lanes] = o.T
        self.d[:, lanes] = d.T
        self.w[:, lanes] = w.T
        self.seed[lanes] = s
        self.active[lanes] = True


_CACHE: OrderedDict[str, LoadedScene] = OrderedDict()
_CACHE_LOCK = threading.Lock()


def canonical_key(desc: dict, variant: str) -> str:
    text = json.dumps({"scene": desc, "variant": variant}, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode()).hexdigest()


def load(checked: Checked, field: str) -> tuple[LoadedScene, bool]:
    """The loaded scene of a checked description (cached by the hash of its canonical form); (scene, hit)."""
    r = renderer()
    key = canonical_key(checked.desc, r.variant)
    with _CACHE_LOCK:
        hit = _CACHE.get(key)
        if hit is not None:
            _CACHE.move_to_end(key)
            return hit, True
    resolved = {}
    for ref, uses in checked.assets.items():
        for where, plugin in uses:
            resolved[ref] = assets.resolve(ref, where, ASSET_FORMATS.get(plugin))
    t0 = time.perf_counter()
    with MI_LOCK:
        mi = _mi()
        try:
            scene = mi.load_dict(_to_mitsuba(mi, checked.desc, resolved))
        except Exception as exc:  # noqa: BLE001 - Mitsuba raises RuntimeError/TypeError/ValueError on bad scenes
            msg = _sanitize(str(exc), resolved)
            m = re.search(r'dictionary node "([^"]+)"', msg)
            where = f"{field}.{m.group(1)}" if m and field.endswith("scene_dict") else field
            raise InputError(where, f"Mitsuba could not load the scene: {msg}") from None
        emitters = len(scene.emitters())
    loaded = LoadedScene(
        key=key, scene=scene, variant=r.variant, emitters=emitters, load_s=time.perf_counter() - t0, checked=checked
    )
    with _CACHE_LOCK:
        _CACHE[key] = loaded
        while len(_CACHE) > max(1, _env_int("SENSORIUM_MITSUBA_CACHE", 4)):
            _CACHE.popitem(last=False)
    return loaded, False


# ---------------------------------------------------------------- the scene the imaging path sees
class RayScene:
    """A 3-D scene seen from one camera pose: spectral radiance along world rays (see module docs).

    Attributes
    ----------
    needs_rays : True
        Tells :mod:`service.imaging` to build rays (optics ``rays()`` + ``camera``) instead of plane points.
    camera : service.engine.optics.CameraPose
    varies_in : {"direction", "wavelength"}
        Static (no time); radiance depends on the ray and the wavelength.
    """

    needs_rays = True
    varies_in = frozenset({"direction", "wavelength"})
    channels = 1
    units = "W·sr⁻¹·m⁻²·nm⁻¹"

    def __init__(self, loaded: LoadedScene, camera, source: str, camera_source: str, cache_hit: bool):
        self.loaded = loaded
        self.camera = camera
        self.source = source
        self.camera_source = camera_source
        self.cache_hit = cache_hit
        self.rays = 0
        self.batches = 0
        self.non_finite = 0
        self.trace_s = 0.0
        self._lock = threading.Lock()

    def radiance(self, x, y, t=None, wavelength_nm=None, direction=None):
        raise TypeError("a 3-D scene has no scene plane: it is sampled along rays (ray_radiance)")

    def ray_radiance(self, origins, directions, t, wavelength_nm, ray_ids=None, seeds=None) -> np.ndarray:
        """Spectral radiance (N, 4), W·sr⁻¹·m⁻²·nm⁻¹, arriving along world rays.

        Parameters
        ----------
        origins, directions : (N, 3) metres, unit vectors (world)
        t : ignored (a static scene; Mitsuba has no animated transforms)
        wavelength_nm : (N, 4) the 4 wavelengths each ray carries
        ray_ids : (N,) uint64, optional
            Canonical ray indices (batch and lane, see module docs); default 0..N−1.
        seeds : (N,) uint32, optional
            Seeds of each ray's random path; default derived from ``ray_ids``.
        """
        o = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
        d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
        w = np.asarray(wavelength_nm, dtype=np.float64).reshape(-1, WAVELENGTHS_PER_RAY)
        n = len(o)
        ids = np.arange(n, dtype=np.uint64) if ray_ids is None else np.asarray(ray_ids, dtype=np.uint64).reshape(-1)
        if seeds is None:
            seeds = (splitmix64(ids ^ np.uint64(0x5EED)) >> np.uint64(32)).astype(np.uint32)
        t0 = time.perf_counter()
        out, calls, bad = self.loaded.trace(o, d, w, ids, np.asarray(seeds, dtype=np.uint32).reshape(-1))
        with self._lock:
            self.rays += n
            self.batches += calls
            self.non_finite += bad
            self.trace_s += time.perf_counter() - t0
        return out

    def radiance_range(self) -> tuple[float, float]:
        """(0, peak): the peak is the largest radiance seen by a fixed probe of 4096 rays from the camera
        origin over the whole sphere at 400, 500, 600, 700 nm (cached per scene and origin) — a scale for
        the adaptive stopping floor, not a bound."""
        key = tuple(float(v) for v in self.camera.origin)
        peak = self.loaded.peaks.get(key)
        if peak is None:
            n = 4096
            i = np.arange(n) + 0.5
            z = 1 - 2 * i / n
            phi = math.pi * (1 + 5**0.5) * i
            r = np.sqrt(1 - z * z)
            d = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
            o = np.broadcast_to(np.asarray(self.camera.origin, dtype=np.float64), d.shape)
            w = np.broadcast_to(np.array([400.0, 500.0, 600.0, 700.0]), (n, 4))
            ids = np.arange(n, dtype=np.uint64)
            L, _, _ = self.loaded.trace(o, d, w, ids, (splitmix64(ids) >> np.uint64(32)).astype(np.uint32))
            peak = float(L.max())
            self.loaded.peaks[key] = peak
        return (0.0, max(peak, 1e-300))

    def max_frequency_cycles_per_m(self, half_extent_m):
        return None

    def box_mean(self, x0, x1, y0, y1):
        return None

    def warnings(self) -> list[str]:
        out = []
        if self.loaded.emitters == 0:
            out.append(
                "the 3-D scene has no emitter: nothing emits light, so the capture is black (add an "
                "emitter: area on a shape, point, spot, directional, constant or envmap)"
            )
        if self.non_finite:
            out.append(f"{self.non_finite} rays returned non-finite radiance from Mitsuba and were counted as 0")
        return out

    def annotate_plan(self, plan: dict, responses) -> None:
        """Add the renderer, camera, notes and warnings of a 3-D capture to the engine's plan dict."""
        plan["renderer"] = self.describe()
        lo = min(q.support_nm[0] for q in responses)
        hi = max(q.support_nm[1] for q in responses)
        plan["notes"].append(
            "3-D scene: the sensor's own rays (aperture point, pupil point, 4 hero wavelengths) "
            "are traced by Mitsuba's integrator; Mitsuba's camera, film and filter are not used"
        )
        plan["notes"].append(
            "the optics' scene_distance_m and magnification do not apply to a 3-D scene: the "
            "field of view is 2·atan(half sensor size / image distance) and rays go to whatever "
            "they hit"
        )
        if lo < 360.0 or hi > 830.0:
            plan["notes"].append(
                f"the sensitivity reaches {lo:g}–{hi:g} nm; Mitsuba's spectra are defined over "
                "360–830 nm (tables are 0 outside their range, RGB upsampling extrapolates)"
            )
        if self.loaded.checked.uses_rgb:
            plan["notes"].append(
                "the scene gives colours as RGB: Mitsuba upsamples them to spectra (Jakob & "
                "Hanika 2019; emitters × D65), so their spectral radiance is Mitsuba's, not a "
                "measured one"
            )
        warnings = self.warnings()
        if warnings:
            plan["warnings"] = warnings
            plan["notes"].extend("warning: " + w for w in warnings)

    def describe(self) -> dict:
        """What the plan reports about the renderer and this scene."""
        r = renderer()
        c = self.loaded.checked
        return {
            "engine": "mitsuba",
            "version": r.version,
            "variant": r.variant,
            "variant_reason": r.reason,
            "scene": self.source,
            "scene_hash": self.loaded.key,
            "cache": "hit" if self.cache_hit else "miss",
            "load_s": self.loaded.load_s,
            "integrator": c.integrator,
            "emitters": self.loaded.emitters,
            "camera": {
                "origin": list(self.camera.origin),
                "target": list(self.camera.target),
                "up": list(self.camera.up),
                "source": self.camera_source,
            },
            "rays_traced": self.rays,
            "mitsuba_calls": self.batches,
            "batch_rays": batch_rays() if r.variant == LLVM_VARIANT else 1,
            "trace_s": self.trace_s,
            "wavelengths_per_ray": WAVELENGTHS_PER_RAY,
            "units": {"length": "m", "spectral_radiance": self.units},
        }


def describe_source(spec) -> tuple[dict, str, str]:
    """(canonical description, source label, field prefix) of a MitsubaScene spec."""
    if spec.builtin is not None:
        return BUILTINS[spec.builtin].make(), f"builtin {spec.builtin}", "scene.builtin"
    if spec.scene_dict is not None:
        return spec.scene_dict, "scene_dict", "scene.scene_dict"
    return xml_to_dict(spec.xml, "scene.xml"), "xml", "scene.xml"


def build_ray_scene(spec, camera=None) -> RayScene:
    """The RayScene of a validated MitsubaScene spec seen from ``camera`` (a CameraSpec, or None: the
    built-in scene's camera, else the description's first sensor; refused without either)."""
    from service.engine.optics import CameraPose

    desc, source, prefix = describe_source(spec)
    checked = check_description(desc, prefix, spec.max_depth)
    if camera is not None:
        pose, camera_source = CameraPose(tuple(camera.origin), tuple(camera.target), tuple(camera.up)), "request"
    elif spec.builtin is not None:
        b = BUILTINS[spec.builtin].camera
        pose, camera_source = CameraPose(tuple(b["origin"]), tuple(b["target"]), tuple(b["up"])), "builtin default"
    elif checked.sensor_pose is not None:
        p = checked.sensor_pose
        pose, camera_source = CameraPose(tuple(p["origin"]), tuple(p["target"]), tuple(p["up"])), "scene sensor"
    else:
        raise InputError(
            "camera", "give camera {origin, target, up} (metres): the scene has no sensor to take the pose from"
        )
    try:
        pose.basis()
    except ValueError as exc:
        raise InputError("camera", str(exc)) from None
    loaded, hit = load(checked, prefix)
    return RayScene(loaded, pose, source, camera_source, hit)


def check_request(req, n_sites: int) -> None:
    """Refuse what a 3-D capture cannot do, before loading anything: contact optics (no rays), the exact
    method, and more rays than the scalar fallback allows (``SENSORIUM_MITSUBA_SCALAR_MAX_RAYS``)."""
    if req.optics is None:
        raise InputError(
            "optics",
            "a 3-D scene needs optics to generate rays: pinhole or thin_lens "
            "(optics null means contact imaging, which has no rays)",
        )
    if req.sampling.method == "exact":
        raise InputError("sampling.method", "no closed form for a 3-D scene: use auto or monte_carlo")
    r = renderer()
    if r.variant == SCALAR_VARIANT:
        spp = req.sampling.samples_per_pixel
        if req.sampling.target_rel_error:
            spp = max(spp, req.sampling.max_samples_per_pixel)
        if n_sites * spp > scalar_max_rays():
            raise LimitError(
                "sampling.samples_per_pixel",
                f"{n_sites} photosites × {spp} samples = {n_sites * spp} rays exceed the "
                f"{scalar_max_rays()} rays allowed in the scalar_spectral fallback ({r.reason})",
            )
