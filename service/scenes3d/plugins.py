"""The Mitsuba 3 plugins a scene description may use, and the rules on names and strings.

A description received over HTTP may only name the plugin types below (Mitsuba 3: Jakob, W. et al.
(2022), *Mitsuba 3 renderer*, https://mitsuba-renderer.org; the plugin reference there documents each
type and its properties).  A type not listed is refused; the plugins that read a file
(:data:`FILE_PLUGINS`) may only name a service asset (:mod:`service.scenes3d.assets`) of the formats in
:data:`ASSET_FORMATS`, and no other string may look like a path (:data:`PATHLIKE_RE`).
:mod:`service.scenes3d.checking` applies these rules.
"""

from __future__ import annotations

import re

__all__ = [
    "ASSET_FORMATS",
    "FILE_PLUGINS",
    "KEY_RE",
    "PATHLIKE_RE",
    "PLUGINS",
    "SENSOR_ONLY",
    "SPECIAL_TYPES",
    "TRANSFORM_OPS",
    "TYPE_CATEGORY",
]

#: allowed plugin types by category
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
#: category of each plugin type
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
#: object types that are values, not plugins
SPECIAL_TYPES = {"rgb", "spectrum", "ref", "transform"}
#: property and object names
KEY_RE = re.compile(r"^[A-Za-z_][A-Za-z0-9_.\-]{0,63}$")
#: what a string other than a filename may not contain (it would look like a path or reference)
PATHLIKE_RE = re.compile(r"[/\\~\x00$%]|\.\.|:")
#: the operations of a canonical transform (applied in order)
TRANSFORM_OPS = ("translate", "rotate", "scale", "matrix", "lookat")
