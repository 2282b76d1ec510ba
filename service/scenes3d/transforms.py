"""Transforms of a canonical scene description as 4 × 4 matrices (numpy), with Mitsuba's conventions.

A canonical transform is ``{"type": "transform", "matrix": [[4 × 4]]}`` or ``{"type": "transform",
"ops": [...]}`` with ops ``translate`` [x, y, z] (metres), ``scale`` (a number or [sx, sy, sz]),
``rotate`` {"axis": [x, y, z], "angle": degrees} (right-handed, about the axis through the origin),
``matrix`` (4 × 4, rows) and ``lookat`` {"origin", "target", "up"} (metres), applied in order: the matrix
is M = op_n ⋯ op_1, as ``mi.ScalarTransform4f().op_n(...)...op_1(...)`` builds it (Mitsuba 3: Jakob, W. et
al. (2022), *Mitsuba 3 renderer*, https://mitsuba-renderer.org).  ``lookat`` gives the columns (left,
up, forward, origin), Mitsuba's camera-to-world convention.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["transform_matrix"]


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
