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

Both layouts also give *similarity-weighted* sums (``similarity_sums``), whose weight of neighbour j for
photosite i depends on both (non-local-means weights, Buades, Coll & Morel 2005; for Monte Carlo variance
estimates, Rousselle, Knaus & Zwicker 2012): w_ij = s_j² · min(1, (c_i / s_j²)²), with c_i the centre's
upper bound on its own sample variance — a neighbour whose sample variance exceeds the bound counts less.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any

import numba
import numpy as np
from scipy.sparse import csr_matrix
from scipy.spatial import cKDTree

#: b = neighbour_sum(a): per-photosite sums over each neighbourhood, a and b of shape (count,) or (count, C)
NeighbourSum = Callable[[np.ndarray], np.ndarray]
#: (Σ_j w_ij, Σ_j w_ij·S_j, Σ_j w_ij²·g_j) over each neighbourhood, w_ij = s2_j·min(1, (cap_i/s2_j)²)
SimilaritySums = tuple[np.ndarray, np.ndarray, np.ndarray]

GRID_RADIUS = 2  # 5 × 5
POINT_NEIGHBOURS = 19  # the site and two hexagonal rings


@numba.njit(cache=True, nogil=True)
def _similarity_grid(
    s2: np.ndarray,
    inv: np.ndarray,
    S: np.ndarray,
    cap: np.ndarray,
    g: np.ndarray,
    pr: int,
    pc: int,
    radius: int,
    wsum: np.ndarray,
    ws: np.ndarray,
    w2: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Similarity sums on a rows × columns block (zero beyond it); same-class neighbours (dy·pr, dx·pc) away.
    w = s2_j·min(1, cap_i²/s2_j²) = min(s2_j, cap_i²·inv_j), inv_j = 1/s2_j (0 where s2_j = 0: w = 0).
    Row by row, each neighbour offset a contiguous run of columns, taken as slices indexed from 0 so that LLVM
    can prove the indices non-negative and vectorise the run (indexing ``x + offset`` kept numba's negative-index
    wraparound in the loop: 4.5× slower, the same bits)."""
    rows, cols = s2.shape
    c2 = np.empty(cols)
    a = np.empty(cols)
    b = np.empty(cols)
    d = np.empty(cols)
    for y in range(rows):
        for x in range(cols):
            c2[x] = cap[y, x] * cap[y, x]
            a[x] = 0.0
            b[x] = 0.0
            d[x] = 0.0
        for dy in range(-radius, radius + 1):
            yy = y + dy * pr
            if yy < 0 or yy >= rows:
                continue
            s2r, invr, Sr, gr = s2[yy], inv[yy], S[yy], g[yy]
            for dx in range(-radius, radius + 1):
                ox = dx * pc
                x0 = max(0, -ox)
                x1 = min(cols, cols - ox)
                sv, iv, Sv, gv = (
                    s2r[x0 + ox : x1 + ox],
                    invr[x0 + ox : x1 + ox],
                    Sr[x0 + ox : x1 + ox],
                    gr[x0 + ox : x1 + ox],
                )
                cv, av, bv, dv = c2[x0:x1], a[x0:x1], b[x0:x1], d[x0:x1]
                for i in range(x1 - x0):
                    v = sv[i]
                    w = cv[i] * iv[i]
                    w = w if w < v else v
                    av[i] += w
                    bv[i] += w * Sv[i]
                    dv[i] += w * w * gv[i]
        for x in range(cols):
            wsum[y, x] = a[x]
            ws[y, x] = b[x]
            w2[y, x] = d[x]


def _inverse(s2: np.ndarray) -> np.ndarray:
    with np.errstate(divide="ignore"):
        inv: np.ndarray = 1.0 / s2
    inv[s2 == 0] = 0.0
    return inv


@numba.njit(cache=True, nogil=True)
def _box_sum_3d(a: np.ndarray, r: int, out: np.ndarray) -> None:  # pragma: no cover - compiled
    """out[y, x, k] = Σ a[y + i, x + j, k] over |i|, |j| ≤ r, zero outside; row y's sums along axis 0 first,
    then along axis 1 through a zero-padded line.  Each 1-D sum adds the centre, then the pairs (−j, +j) from
    the outermost in: exactly the order of scipy.ndimage.correlate1d with a symmetric kernel of ones (which
    this replaces: the same bits, ``tests/test_pooling_box.py``; 6× faster on a 4096² grid)."""
    rows, cols, K = a.shape
    line = np.zeros((cols + 2 * r, K))
    for y in range(rows):
        for x in range(cols):
            for k in range(K):
                acc = a[y, x, k]
                for j in range(-r, 0):
                    lo = a[y + j, x, k] if y + j >= 0 else 0.0
                    hi = a[y - j, x, k] if y - j < rows else 0.0
                    acc += lo + hi
                line[x + r, k] = acc
        for x in range(cols):
            for k in range(K):
                acc = line[x + r, k]
                for j in range(-r, 0):
                    acc += line[x + r + j, k] + line[x + r - j, k]
                out[y, x, k] = acc


def _box_sum_2d(a: np.ndarray, radius: int) -> np.ndarray:
    """Sum of a (rows, cols, ...) float64 array over (2·radius + 1)² blocks, zero outside: two 1-D sums, each
    output a direct sum of its 2·radius + 1 inputs (so zeros stay exactly zero)."""
    a3 = np.asarray(a, dtype=np.float64).reshape(a.shape[0], a.shape[1], -1)
    out = np.empty(a3.shape)
    kernel: Any = _box_sum_3d
    kernel(a3, int(radius), out)
    return out.reshape(a.shape)


class GridNeighbourSum:
    """Neighbour sum over (2·radius + 1)² same-class blocks of a rows × columns grid whose spectral classes
    repeat with ``period`` (rows_period, cols_period).  Callable on a whole (count[, C]) array; ``blocks``
    yields row blocks with their halo, and a callable for each halo block, for block-wise use."""

    def __init__(
        self,
        rows: int,
        columns: int,
        period: tuple[int, ...] = (1, 1),
        radius: int = GRID_RADIUS,
        block_rows: int = 64,
    ) -> None:
        self.rows, self.columns = int(rows), int(columns)
        self.pr, self.pc = int(period[0]), int(period[1])
        self.radius = int(radius)
        self.block_rows = max(1, int(block_rows))

    def _sum_rows(self, a: np.ndarray, row0: int) -> np.ndarray:
        """Sums over the rows of ``a`` (flat, starting at grid row ``row0``), zero beyond them."""
        nrows = a.shape[0] // self.columns
        img = np.asarray(a, dtype=np.float64).reshape((nrows, self.columns) + a.shape[1:])
        if self.pr == 1 and self.pc == 1:
            return _box_sum_2d(img, self.radius).reshape(a.shape)
        out = np.empty_like(img)
        for r0 in range(self.pr):
            rs = (r0 - row0) % self.pr  # local row of the first grid row of this class phase
            for c0 in range(self.pc):
                out[rs :: self.pr, c0 :: self.pc] = _box_sum_2d(img[rs :: self.pr, c0 :: self.pc], self.radius)
        return out.reshape(a.shape)

    def __call__(self, a: np.ndarray) -> np.ndarray:
        return self._sum_rows(a, 0)

    def _similarity_rows(self, s2: np.ndarray, S: np.ndarray, cap: np.ndarray, g: np.ndarray | float) -> SimilaritySums:
        """Similarity sums (module docstring) over the rows of the flat arrays, zero beyond them: every
        same-class neighbour is the photosite (dy·rows_period, dx·cols_period) away on the full grid."""
        nrows = s2.shape[0] // self.columns
        img = (nrows, self.columns, -1)  # channels last, one 2-D pass each
        s2c = np.ascontiguousarray(s2.reshape(img))
        invc = _inverse(s2c)
        Sc = np.ascontiguousarray(S.reshape(img))
        capc = np.ascontiguousarray(cap.reshape(img))
        garr = np.ascontiguousarray(np.broadcast_to(g, s2.shape).reshape(img), dtype=np.float64)
        nc = s2c.shape[2]
        out = np.empty((3, nc, nrows, self.columns))
        for c in range(nc):
            arrs = [np.ascontiguousarray(x[:, :, c]) for x in (s2c, invc, Sc, capc, garr)]
            kernel: Any = _similarity_grid
            kernel(*arrs, self.pr, self.pc, self.radius, out[0, c], out[1, c], out[2, c])
        res = [np.moveaxis(o, 0, -1).reshape(s2.shape) for o in out]
        return res[0], res[1], res[2]

    def similarity_sums(
        self, s2: np.ndarray, S: np.ndarray, cap: np.ndarray, g: np.ndarray | float = 1.0
    ) -> SimilaritySums:
        """(Σ_j w_ij, Σ_j w_ij·S_j, Σ_j w_ij²·g_j) over each neighbourhood, w_ij = s2_j·min(1, (cap_i/s2_j)²)."""
        return self._similarity_rows(s2, S, cap, g)

    def blocks(self, count: int) -> Iterator[tuple[slice, slice, NeighbourSum]]:
        """(halo, inner, local sum): ``halo`` a flat slice of photosites, ``inner`` the slice of it whose
        sums are complete, ``local`` the neighbour sum of an array over the halo's photosites."""
        h = self.radius * self.pr
        for r0 in range(0, self.rows, self.block_rows):
            r1 = min(self.rows, r0 + self.block_rows)
            h0, h1 = max(0, r0 - h), min(self.rows, r1 + h)
            halo = slice(h0 * self.columns, h1 * self.columns)
            inner = slice((r0 - h0) * self.columns, (r1 - h0) * self.columns)
            yield halo, inner, self._local(h0)

    def _local(self, row0: int) -> NeighbourSum:
        return _GridBlock(self, row0)


class _GridBlock:
    """The neighbour sum (and similarity sums) of a row block of a grid that starts at grid row ``row0``."""

    def __init__(self, grid: GridNeighbourSum, row0: int) -> None:
        self.grid, self.row0 = grid, row0

    def __call__(self, a: np.ndarray) -> np.ndarray:
        return self.grid._sum_rows(a, self.row0)

    def similarity_sums(
        self, s2: np.ndarray, S: np.ndarray, cap: np.ndarray, g: np.ndarray | float = 1.0
    ) -> SimilaritySums:
        # full-grid offsets: the class phase of row0 needs no care
        return self.grid._similarity_rows(s2, S, cap, g)


def grid_neighbour_sum(
    rows: int, columns: int, period: tuple[int, ...] = (1, 1), radius: int = GRID_RADIUS
) -> GridNeighbourSum:
    """The :class:`GridNeighbourSum` of a rows × columns grid."""
    return GridNeighbourSum(rows, columns, period, radius)


def point_neighbour_sum(
    x_m: np.ndarray, y_m: np.ndarray, classes: np.ndarray | None = None, k: int = POINT_NEIGHBOURS
) -> NeighbourSum:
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
    return PointNeighbourSum(r, cidx, n)


class PointNeighbourSum:
    """Neighbour sum over explicit (site, neighbour) pairs, by a sparse matrix; similarity sums by gathers."""

    def __init__(self, sites: np.ndarray, neighbours: np.ndarray, count: int) -> None:
        self.mat = csr_matrix((np.ones(sites.size), (sites, neighbours)), shape=(count, count))
        self.sites, self.neighbours = sites, neighbours

    def __call__(self, a: np.ndarray) -> np.ndarray:
        return np.asarray(self.mat @ np.asarray(a, dtype=np.float64))

    def similarity_sums(
        self, s2: np.ndarray, S: np.ndarray, cap: np.ndarray, g: np.ndarray | float = 1.0
    ) -> SimilaritySums:
        """(Σ_j w_ij, Σ_j w_ij·S_j, Σ_j w_ij²·g_j), w_ij = s2_j·min(1, (cap_i/s2_j)²)."""
        i, j = self.sites, self.neighbours
        cap2 = cap * cap
        w = np.fmin(cap2[i] * _inverse(s2)[j], s2[j])
        gj = g[j] if isinstance(g, np.ndarray) else g
        out = []
        for vals in (w, w * S[j], w * w * gj):
            if s2.ndim == 1:
                out.append(np.bincount(i, weights=vals, minlength=s2.shape[0]))
            else:
                acc = np.zeros_like(s2)
                np.add.at(acc, i, vals)
                out.append(acc)
        return out[0], out[1], out[2]


def neighbour_sum_for(sites: Any) -> NeighbourSum | None:
    """The neighbour sum of a photosite set (a grid or a point set), or None when it has no layout."""
    if hasattr(sites, "rows") and hasattr(sites, "columns"):
        period = (1, 1) if getattr(sites, "classes", None) is None else np.shape(sites.classes)
        return grid_neighbour_sum(int(sites.rows), int(sites.columns), period)
    if hasattr(sites, "x_m") and hasattr(sites, "y_m"):
        return point_neighbour_sum(sites.x_m, sites.y_m, getattr(sites, "classes", None))
    return None
