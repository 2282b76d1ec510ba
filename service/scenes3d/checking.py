"""Checking a 3-D scene description before Mitsuba sees it.

Every description (built-in, ``scene_dict`` or converted from XML) passes :func:`check_description`:
nesting depth, object count, list and string sizes (:mod:`service.scenes3d.limits`), finite numbers
(|x| ≤ 1e12), the plugin allow-list (:mod:`service.scenes3d.plugins`), transforms that are finite and
invertible, an integrator with a bounded ``max_depth``, and file names: a ``filename`` must be a service
asset (:mod:`service.scenes3d.assets`), and no other string may look like a path.  Sensors only give the
default camera pose (origin, target, up in metres); they are removed before loading, so no film is
allocated.  Refusals raise :class:`service.engine.errors.InputError` (HTTP 422) or
:class:`service.engine.errors.LimitError` (HTTP 413) naming the offending property.

Plugin types and properties are Mitsuba 3's (Jakob, W. et al. (2022), *Mitsuba 3 renderer*,
https://mitsuba-renderer.org).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from service.engine.errors import InputError, LimitError
from service.scenes3d import assets
from service.scenes3d.limits import (
    MAX_ABS,
    MAX_DEPTH,
    MAX_LIST,
    MAX_NODES,
    MAX_PATH_DEPTH,
    MAX_STRING,
    MAX_TRANSFORM_OPS,
)
from service.scenes3d.plugins import (
    FILE_PLUGINS,
    KEY_RE,
    PATHLIKE_RE,
    PLUGINS,
    SENSOR_ONLY,
    TRANSFORM_OPS,
    TYPE_CATEGORY,
)
from service.scenes3d.transforms import transform_matrix

__all__ = ["Checked", "check_description"]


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
        if len(node["ops"]) > MAX_TRANSFORM_OPS:
            self.fail(path + ["ops"], f"at most {MAX_TRANSFORM_OPS} transform operations", limit=True)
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
        if isinstance(v, dict) and TYPE_CATEGORY.get(str(v.get("type"))) == "sensor":
            if pose is None and isinstance(v.get("to_world"), dict):
                m = transform_matrix(v["to_world"])
                o, f, u = m[:3, 3], m[:3, 2], m[:3, 1]
                if np.linalg.norm(f) > 0 and np.linalg.norm(u) > 0:
                    pose = {"origin": o.tolist(), "target": (o + f / np.linalg.norm(f)).tolist(), "up": u.tolist()}
            continue
        if isinstance(v, dict) and TYPE_CATEGORY.get(str(v.get("type"))) == "integrator":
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
