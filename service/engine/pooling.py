"""Neighbourhoods for pooling per-photosite variance estimates.

The integrator's error model (:mod:`service.engine.integrator`) pools each photosite's replicate variance
with its neighbours'.  A *neighbour sum* is a callable ``a -> b`` that maps a per-photosite array ``a`` of
shape (count,) or (count, C) to ``b[i] = Σ_{j ∈ N(i)} a[j]``, where the neighbourhood N(i) holds i itself
and nearby photosites **of the same spectral class** (photosites of different classes integrate different
responses, so their variances are on different scales):

* a grid (:class:`~service.engine.photosites.GridPhotosites`): the 5 × 5 block of same-class photosites
  centred on i (on the class sub-lattice; fewer at the borders);
* a point set (:class:`~service.engine.photosites.PointPhotosites`, e.g. a cone mosaic): i and its
  same-class nearest neighbours, 19 in all (two hexagonal rings).

Sums of non-negative values are formed by plain additions, so a neighbourhood of zeros sums to exactly 0.
"""

from __future__ import annotations

import numpy as np
from scipy.sparse import csr_matrix
from scipy.spatial import cKDTree

GRID_RADIUS = 2  # 5 × 5
POINT_NEIGHBOURS = 19  # the site and two hexagonal rings


def _box_sum_2d(a: np.ndarray, radius: int) -> np.ndarray:
    """Sum of a (rows, cols, ...) array over (2·radius + 1)² blocks, zero outside (separable, by additions)."""
    rows, cols = a.shape[:2]
    pad = [(radius, radius), (radius, radius)] + [(0, 0)] * (a.ndim - 2)
    p = np.pad(a, pad)
    w = 2 * radius + 1
    t = p[:, 0:cols].copy()
    for k in range(1, w):
        t += p[:, k : k + cols]
    out = t[0:rows].copy()
    for k in range(1, w):
        out += t[k : k + rows]
    return out


def grid_neighbour_sum(rows: int, columns: int, period: tuple[int, int] = (1, 1), radius: int = GRID_RADIUS):
    """Neighbour sum over (2·radius + 1)² same-class blocks of a rows × columns grid whose spectral classes
    repeat with ``period`` (rows_period, cols_period)."""
    pr, pc = (int(period[0]), int(period[1]))

    def neighbour_sum(a: np.ndarray) -> np.ndarray:
        img = np.asarray(a, dtype=np.float64).reshape((rows, columns) + a.shape[1:])
        if pr == 1 and pc == 1:
            return _box_sum_2d(img, radius).reshape(a.shape)
        out = np.empty_like(img)
        for r0 in range(pr):
            for c0 in range(pc):
                out[r0::pr, c0::pc] = _box_sum_2d(img[r0::pr, c0::pc], radius)
        return out.reshape(a.shape)

    return neighbour_sum


def point_neighbour_sum(x_m, y_m, classes=None, k: int = POINT_NEIGHBOURS):
    """Neighbour sum over each site and its nearest same-class sites (``k`` in all, fewer if the class is
    smaller), by a k-d tree (scipy.spatial.cKDTree) and a sparse matrix."""
    x = np.asarray(x_m, dtype=np.float64)
    y = np.asarray(y_m, dtype=np.float64)
    n = x.shape[0]
    cls = np.zeros(n, dtype=np.int64) if classes is None else np.asarray(classes).astype(np.int64)
    rows_i, cols_j = [], []
    for c in np.unique(cls):
        members = np.flatnonzero(cls == c)
        kk = int(min(k, members.size))
        tree = cKDTree(np.stack([x[members], y[members]], axis=1))
        _, nb = tree.query(np.stack([x[members], y[members]], axis=1), k=kk)
        nb = np.asarray(nb).reshape(members.size, kk)
        rows_i.append(np.repeat(members, kk))
        cols_j.append(members[nb].ravel())
    r = np.concatenate(rows_i)
    cidx = np.concatenate(cols_j)
    mat = csr_matrix((np.ones(r.size), (r, cidx)), shape=(n, n))

    def neighbour_sum(a: np.ndarray) -> np.ndarray:
        return np.asarray(mat @ np.asarray(a, dtype=np.float64))

    return neighbour_sum


def neighbour_sum_for(sites):
    """The neighbour sum of a photosite set (a grid or a point set), or None when it has no layout."""
    if hasattr(sites, "rows") and hasattr(sites, "columns"):
        period = (1, 1) if getattr(sites, "classes", None) is None else np.shape(sites.classes)
        return grid_neighbour_sum(int(sites.rows), int(sites.columns), period)
    if hasattr(sites, "x_m") and hasattr(sites, "y_m"):
        return point_neighbour_sum(sites.x_m, sites.y_m, getattr(sites, "classes", None))
    return None
