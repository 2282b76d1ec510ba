"""Outputs of a cone-mosaic capture: the cone table (JSON/EXR) and a picture of the mosaic (PNG).

The picture colours each cone's aperture by type (L, M, S) and assigns every pixel to its nearest cone
with a k-d tree (Bentley 1975; ``scipy.spatial.cKDTree``).  The arrays are returned; encoding them as
JSON, OpenEXR or PNG is the application layer's work.

References
----------
Bentley, J. L. (1975). Multidimensional binary search trees used for associative searching.
*Communications of the ACM*, 18(9), 509–517. https://doi.org/10.1145/361002.361007

Curcio, C. A., Sloan, K. R., Kalina, R. E. & Hendrickson, A. E. (1990). Human photoreceptor topography.
*Journal of Comparative Neurology*, 292(4), 497–523. https://doi.org/10.1002/cne.902920402
"""

from __future__ import annotations

from typing import Any

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

__all__ = ["TYPE_NAMES", "TYPE_RGB", "cone_channels", "cone_table", "mosaic_picture"]

TYPE_NAMES = ("L", "M", "S")
TYPE_RGB = np.array([[1.0, 0.25, 0.2], [0.2, 0.85, 0.25], [0.25, 0.35, 1.0]])


def cone_table(cones: dict[str, Any], excitation: np.ndarray, std_error: np.ndarray) -> dict[str, list[Any]]:
    """JSON-ready table: x_m, y_m (metres on the retina), type (L/M/S), aperture_diameter_m, excitation, std_error."""
    se = np.asarray(std_error, dtype=np.float64)
    return {
        "x_m": np.asarray(cones["x_m"]).tolist(),
        "y_m": np.asarray(cones["y_m"]).tolist(),
        "type": [TYPE_NAMES[t] for t in np.asarray(cones["type"])],
        "aperture_diameter_m": np.asarray(cones["aperture_diameter_m"]).tolist(),
        "excitation": np.asarray(excitation, dtype=np.float64).tolist(),
        "std_error": [None if not np.isfinite(v) else float(v) for v in se],
    }


def cone_channels(cones: dict[str, Any], excitation: np.ndarray, std_error: np.ndarray) -> dict[str, np.ndarray]:
    """EXR channels of a 1 × N image, one column per cone (float32; type 0 = L, 1 = M, 2 = S)."""

    def row(a: npt.ArrayLike) -> np.ndarray:
        return np.asarray(a, dtype=np.float32).reshape(1, -1)

    return {
        "x_m": row(cones["x_m"]),
        "y_m": row(cones["y_m"]),
        "type": row(cones["type"]),
        "aperture_diameter_m": row(cones["aperture_diameter_m"]),
        "mean": row(excitation),
        "std_error": row(std_error),
    }


def mosaic_picture(cones: dict[str, Any], excitation: np.ndarray, size_px: int = 512) -> np.ndarray:
    """Linear RGB (H, W, 3) in [0, 1]: each cone's aperture disk coloured by type, shaded by excitation / max.

    Pixels are assigned to their nearest cone (k-d tree) and lit if inside its aperture radius; the
    picture is y-up (row 0 at the top), like captures.
    """
    x = np.asarray(cones["x_m"])
    y = np.asarray(cones["y_m"])
    d = np.asarray(cones["aperture_diameter_m"])
    if x.size == 0:
        return np.zeros((1, 1, 3))
    pad = float(d.max())
    x0, x1, y0, y1 = x.min() - pad, x.max() + pad, y.min() - pad, y.max() + pad
    span = max(x1 - x0, y1 - y0)
    w = max(1, int(round(size_px * (x1 - x0) / span)))
    h = max(1, int(round(size_px * (y1 - y0) / span)))
    px = x0 + (np.arange(w) + 0.5) * (x1 - x0) / w
    py = y1 - (np.arange(h) + 0.5) * (y1 - y0) / h
    gx, gy = np.meshgrid(px, py)
    dist, idx = cKDTree(np.column_stack([x, y])).query(np.column_stack([gx.ravel(), gy.ravel()]))
    ex = np.asarray(excitation, dtype=np.float64)
    top = float(np.nanmax(ex)) if np.any(np.isfinite(ex)) and np.nanmax(ex) > 0 else 1.0
    shade = np.clip(0.15 + 0.85 * ex / top, 0.0, 1.0)
    inside = dist <= 0.5 * d[idx]
    rgb = TYPE_RGB[np.asarray(cones["type"])[idx]] * shade[idx, None] * inside[:, None]
    result: np.ndarray = rgb.reshape(h, w, 3)
    return result
