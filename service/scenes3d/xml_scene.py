"""Mitsuba 3 XML scene files → the canonical dictionary form, parsed with a hardened expat.

Mitsuba's own XML loader reads files, follows ``<include>`` and search paths; a description received
over HTTP may do none of that.  :func:`xml_to_dict` parses the document with expat (Python's
:mod:`xml.parsers.expat`), refusing DOCTYPE and ENTITY declarations, entity references, external
entities, character data outside elements, documents over :data:`~service.scenes3d.limits.MAX_XML_BYTES`
bytes and trees deeper or larger than the description limits (:mod:`service.scenes3d.limits`), and
converts the tree to the dictionary form of Mitsuba's ``load_dict``, which is then checked like any
dictionary (:func:`service.scenes3d.checking.check_description`).  Numbers keep the units of the XML
(lengths in metres, angles in degrees, wavelengths in nm).

The format is Mitsuba 3's scene format (Jakob, W. et al. (2022), *Mitsuba 3 renderer*,
https://mitsuba-renderer.org).
"""

from __future__ import annotations

import re
from xml.parsers import expat

import numpy as np

from service.engine.errors import InputError, LimitError
from service.scenes3d.limits import MAX_DEPTH, MAX_EXPANDED_CHARS, MAX_NODES, MAX_XML_BYTES

__all__ = ["OBJECT_TAGS", "xml_to_dict"]

#: XML elements that are Mitsuba objects (plugins with a ``type``)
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


_PARAM_RE = re.compile(r"\$([A-Za-z_][A-Za-z0-9_]*)")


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
    expanded = [0]  # characters that substituting parameters has produced so far, in the whole document

    def sub(v: str, where: str) -> str:
        if "$" not in v:
            return v
        names = _PARAM_RE.findall(v)
        for n in names:
            if n not in defaults:
                raise InputError(where, f"undefined parameter ${n} (declare it with <default>)")
        # the expanded size is counted before anything is expanded (a large default named many times)
        expanded[0] += len(v) + sum(len(defaults[n]) for n in names)
        if expanded[0] > MAX_EXPANDED_CHARS:
            raise LimitError(
                where,
                f"expanding <default> parameters would give more than {MAX_EXPANDED_CHARS} characters of attributes",
            )
        return _PARAM_RE.sub(lambda m: defaults[m.group(1)], v)

    def attr(node, name, where, default=None):
        v = node.attrs.get(name)
        return default if v is None else sub(v, where)

    def transform(node, where):
        ops: list[dict] = []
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
