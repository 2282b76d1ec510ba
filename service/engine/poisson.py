"""Poisson-disk (blue-noise) point sets in the unit square, four ways.

:func:`poisson_disk_points` makes a set of points in [0, 1)² no two of which are closer than
``radius`` r (toroidal distance when ``periodic``), by one of

``"cells"`` (default, compiled with numba)
    Grid dart throwing in random order: the background grid of cells r/√2 is visited twice,
    in 8 × 8-cell blocks taken in random order and cells within a block in random order; each
    empty cell gets up to 4 uniform darts inside it and keeps the first clear of its 21
    neighbour cells (the sequential form of Wei 2008's parallel darts, with a random instead of
    a fixed phase order, so no phase artefact). θ ≈ 0.49; about 1.1·10⁶ points per second at
    10⁶ points (benchmarks/bench_poisson.py).

``"parallel"`` (maximal)
    Parallel dart throwing on a background grid processed in phase groups (Wei 2008,
    "Parallel Poisson disk sampling", SIGGRAPH) followed by the cell refinement of Ebeida et
    al. (2012, "A simple algorithm for maximal Poisson-disk sampling in high dimensions",
    Eurographics) so that the result is *maximal*: no point of the square is farther than r
    from the set.  Grid cells have side c ≤ r/√2, so a cell holds at most one point; cells
    whose indices agree modulo 3 in both axes are ≥ 2c ≥ r apart, so one candidate per cell of
    such a phase group can be tested against the accepted points and accepted all at once,
    without testing candidates against each other.  One full-grid round of the nine phase
    groups (strided slices) places about 72 % of the points.  Then, level by level, every empty
    cell gets a float32 table of the disks that meet it; (sub-)cells lying inside one disk
    (farthest corner closer than r) are discarded, each remaining cell receives 12 uniform darts
    in its remaining sub-cells, the first one clear of its table's disks is kept (rejection
    sampling: uniform over the cell's uncovered area) and accepted, phase group by phase group,
    if it is also clear of the points added since (float64, exact); the remaining sub-cells are
    split in four and the loop repeats until none are left (or they are smaller than c/2¹⁶, not
    observed).  Measured on this project's 2-core machine: about 2·10⁵ points per second
    (10⁶ points in about 5 s), θ ≈ 0.564.  Known artefact: the fixed 3 × 3 phase order leaves
    a weak density modulation with a period of 3 cells, visible as isolated spectral spikes at
    multiples of g/3 cycles per unit (g cells per side; the strongest, at 2g/3 ≈ 0.94/r, about
    4× the white level); the blue-noise ring and the low-frequency gap are unaffected.
``"bridson"``
    A faithful implementation of Bridson 2007 ("Fast Poisson disk sampling in arbitrary
    dimensions", SIGGRAPH sketches): one random initial point; repeatedly pick a random active
    point, draw up to k = 30 candidates uniformly (in area) from the annulus r ≤ d < 2r around
    it, accept the first at distance ≥ r from every point (background grid of cells r/√2),
    or retire the active point if none is.  O(N), sequential; compiled with numba
    (:func:`bridson_compiled`), with the vectorised-Python loop as the fallback.  Not maximal:
    it stops when every point has been retired, leaving a few small gaps.
``"dart"``
    Classic dart throwing (Cook 1986; Dippé & Wold 1985) with a fixed
    r: uniform darts, each accepted if at distance ≥ r from all accepted ones, until
    ``patience`` darts in a row have been rejected.  Darts are thrown in vectorised batches and
    the survivors of a batch are resolved in dart order, so the result is exactly that of the
    sequential process (random sequential adsorption).  Not maximal.

With ``count`` instead of ``radius`` the radius is chosen so that the *expected* number of
points is ``count``: N·πr²/4 = θ with θ the method's packing fraction of disks of radius r/2
(for maximal sets θ → 0.547, the jamming coverage of random sequential adsorption of disks,
Hinrichsen, Feder & Jøssang 1986; the values of :data:`PACKING_FRACTION` were measured here on
10⁵-point sets).  A maximal Poisson-disk set has a random size, so the result has about
``count`` points (typically within 1 %); the ``radius`` used is returned with the points.

The per-photosite ``poisson_disk`` sampler (:mod:`service.samplers`) does not use this module:
it keeps a precomputed periodic dart-throwing pattern of exactly ``per_replicate`` points
(radius shrunk until that many fit) and a random toroidal shift per photosite and replicate.

Units: positions and radii are in units of the square's side (dimensionless).

References
----------
Wei, L.-Y. (2008). Parallel Poisson disk sampling. *ACM Transactions on Graphics (SIGGRAPH 2008)*,
27(3), 20:1–20:9. https://doi.org/10.1145/1360612.1360619

Ebeida, M. S., Mitchell, S. A., Patney, A., Davidson, A. A. & Owens, J. D. (2012). A simple algorithm for
maximal Poisson-disk sampling in high dimensions. *Computer Graphics Forum (Eurographics 2012)*, 31(2),
785–794. https://doi.org/10.1111/j.1467-8659.2012.03059.x

Bridson, R. (2007). Fast Poisson disk sampling in arbitrary dimensions. *ACM SIGGRAPH 2007 Sketches*,
22. https://doi.org/10.1145/1278780.1278807

Cook, R. L. (1986). Stochastic sampling in computer graphics. *ACM Transactions on Graphics*, 5(1),
51–72. https://doi.org/10.1145/7529.8927

Dippé, M. A. Z. & Wold, E. H. (1985). Antialiasing through stochastic sampling. *Computer Graphics
(SIGGRAPH '85)*, 19(3), 69–78. https://doi.org/10.1145/325165.325182

Hinrichsen, E. L., Feder, J. & Jøssang, T. (1986). Geometry of random sequential adsorption. *Journal of
Statistical Physics*, 44(5–6), 793–827. https://doi.org/10.1007/BF01011908
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from service.engine.errors import InputError

__all__ = [
    "MAX_RADIUS",
    "METHODS",
    "PACKING_FRACTION",
    "PoissonDiskSet",
    "bridson_compiled",
    "cells_compiled",
    "poisson_disk_points",
    "radius_for_count",
    "work_units",
]

METHODS = ("cells", "parallel", "bridson", "dart")

#: θ = N·π r²/4 (area fraction covered by disks of radius r/2) of each method, measured on
#: periodic sets of 3·10⁴ (bridson, dart) and 10⁶ (parallel) points; benchmarks/bench_poisson.py prints them.
PACKING_FRACTION = {"cells": 0.495, "parallel": 0.564, "bridson": 0.484, "dart": 0.537}

#: Cost model of the generators: time of one set of N points in units of one point of "cells" (about 1 µs on
#: one core), work(N) = COST_PER_POINT[method]·N·max(1, N/DART_KNEE)^(exponent − 1); measured by
#: benchmarks/bench_poisson.py (10⁴–10⁶ points; dart 3·10³–3·10⁴: 0.30 / 1.48 / 10.2 s, time ∝ N^1.75,
#: because its rejection rate grows as the set fills).
COST_PER_POINT = {"cells": 1.0, "parallel": 6.0, "bridson": 4.0, "dart": 150.0}
COST_EXPONENT = {"cells": 1.0, "parallel": 1.0, "bridson": 1.0, "dart": 1.75}
DART_KNEE = 10_000


def work_units(method: str, n: float) -> float:
    """Estimated cost of a set of about ``n`` points by ``method``, in "cells"-point units (:data:`COST_PER_POINT`)."""
    return float(COST_PER_POINT[method] * n * max(1.0, n / DART_KNEE) ** (COST_EXPONENT[method] - 1.0))


#: Largest radius accepted (the grid needs several cells per side).
MAX_RADIUS = 0.19

_CHUNK = 16384  # entries per vectorised block: temporaries stay in cache
_SENTINEL = -10.0  # coordinate of an empty cell: farther than any r from every point


@dataclass(frozen=True)
class PoissonDiskSet:
    """Result of :func:`poisson_disk_points`.

    Attributes
    ----------
    points : ndarray (N, 2) float64 in [0, 1)², in units of the square's side.
    radius : minimum distance r between points (toroidal if ``periodic``), same units.
    method : "parallel", "bridson" or "dart".
    periodic : whether distances wrap around the unit torus.
    maximal : whether the generator guarantees that every point of the square lies within r of
        the set (only "parallel").
    """

    points: np.ndarray
    radius: float
    method: str
    periodic: bool
    maximal: bool

    @property
    def count(self) -> int:
        """Number of points N."""
        return int(self.points.shape[0])


def radius_for_count(count: int, method: str = "cells") -> float:
    """Radius r that gives ``count`` points on average: r = sqrt(4θ/(π·count)), θ the method's
    :data:`PACKING_FRACTION`."""
    return math.sqrt(4.0 * PACKING_FRACTION[method] / (math.pi * count))


def poisson_disk_points(
    count: int | None = None,
    radius: float | None = None,
    seed: int = 0,
    method: str = "cells",
    periodic: bool = True,
    k: int = 30,
    patience: int | None = None,
) -> PoissonDiskSet:
    """A Poisson-disk set in the unit square (see the module docs for the three methods).

    Parameters
    ----------
    count : target number of points (exclusive with ``radius``); the radius is
        :func:`radius_for_count`.
    radius : minimum distance r between points, in units of the side (0 < r ≤ 0.19).
    seed : random seed (same arguments and seed → same points).
    method : "cells" (default, compiled: over 10⁶ points/s), "parallel", "bridson" (compiled when numba is
        present) or "dart".
    periodic : distances on the unit torus (True, a tileable set) or in the plain square.
    k : Bridson's candidates per active point (30 in the paper).
    patience : "dart" stops after this many consecutive rejections (default 20·(expected N)).

    Raises
    ------
    InputError naming ``count``, ``radius``, ``method`` or ``k``.
    """
    if method not in METHODS:
        raise InputError("method", f"unknown Poisson-disk method {method!r}; expected one of {', '.join(METHODS)}")
    if (count is None) == (radius is None):
        raise InputError("count", "give exactly one of count and radius")
    if count is not None:
        if isinstance(count, bool) or int(count) != count or count < 16:
            raise InputError("count", f"count must be an integer ≥ 16, got {count!r}")
        radius = radius_for_count(int(count), method)
    assert radius is not None  # exactly one of count and radius was given
    r = float(radius)
    if not (math.isfinite(r) and 0.0 < r <= MAX_RADIUS):
        raise InputError("radius", f"radius must lie in (0, {MAX_RADIUS}] (units of the square's side), got {radius!r}")
    if int(k) != k or not 1 <= k <= 1000:
        raise InputError("k", f"k must be an integer in [1, 1000], got {k!r}")
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([int(seed), 0x5D15C, METHODS.index(method)])))
    kseed = int(rng.integers(0, 2**32))
    if method == "cells":
        pts = cells_compiled(r, kseed, periodic)
    elif method == "parallel":
        pts = _parallel(r, rng, periodic)
    elif method == "bridson":
        pts = bridson_compiled(r, kseed, periodic, int(k))
    else:
        expected = 4.0 * PACKING_FRACTION["dart"] / (math.pi * r * r)
        pts = _dart(r, rng, periodic, int(patience) if patience is not None else max(1000, int(20 * expected)))
    return PoissonDiskSet(points=pts, radius=r, method=method, periodic=bool(periodic), maximal=method == "parallel")


# ------------------------------------------------------------------------------ background grid
class _Grid:
    """Background grid of g × g cells of side c = 1/g ≤ r/√2 (at most one point per cell),
    stored padded by 2 cells on each side so that the 5 × 5 neighbourhood of every cell is a
    slice.  Empty cells hold :data:`_SENTINEL`; with ``periodic`` the pads are copies of the
    opposite interior cells shifted by ±1 (so plain Euclidean distances are toroidal)."""

    def __init__(self, r: float, periodic: bool) -> None:
        g = int(math.ceil(math.sqrt(2.0) / r * (1.0 + 1e-12)))
        if periodic:
            g = 3 * int(math.ceil(g / 3))  # phase groups must tile the torus
        self.g = g
        self.c = 1.0 / g
        self.r = r
        self.r2 = r * r
        self.periodic = periodic
        P = g + 4
        self.P = P
        self.px = np.full((P, P), _SENTINEL)
        self.py = np.full((P, P), _SENTINEL)
        # Conflicts reach ceil(r/c) cells; r·g ≤ √2 + 3r ≤ 2 for r ≤ 0.19, so ±2 cells suffice.
        # The (±2, ±2) corner cells only matter when c√2 < r (g rounded up).
        corners = r * g > math.sqrt(2.0) * (1.0 + 1e-12)
        self.offsets = [
            (di, dj)
            for di in range(-2, 3)
            for dj in range(-2, 3)
            if (di, dj) != (0, 0) and (corners or abs(di) + abs(dj) < 4)
        ]
        self.flat_offsets = np.array([di * P + dj for di, dj in self.offsets], dtype=np.int64)

    def refresh_pads(self) -> None:
        """Copy the interior's edge cells into the opposite pads (periodic grids)."""
        if not self.periodic:
            return
        g = self.g
        for a, shift in ((self.px, 0.0), (self.py, 1.0)):
            a[0:2, 2 : g + 2] = a[g : g + 2, 2 : g + 2] - shift
            a[g + 2 : g + 4, 2 : g + 2] = a[2:4, 2 : g + 2] + shift
        for a, shift in ((self.px, 1.0), (self.py, 0.0)):
            a[:, 0:2] = a[:, g : g + 2] - shift
            a[:, g + 2 : g + 4] = a[:, 2:4] + shift

    def points(self) -> np.ndarray:
        """The stored points (N, 2), row by row."""
        g = self.g
        x = self.px[2 : g + 2, 2 : g + 2]
        y = self.py[2 : g + 2, 2 : g + 2]
        full = x != _SENTINEL
        return np.stack([x[full], y[full]], axis=-1)

    def conflict_free(self, flat: np.ndarray, cx: np.ndarray, cy: np.ndarray) -> np.ndarray:
        """True where candidate (cx, cy) in padded cell ``flat`` is ≥ r from every stored point
        (float64; processed in chunks that fit in cache)."""
        pxf = self.px.reshape(-1)
        pyf = self.py.reshape(-1)
        out = np.empty(flat.size, dtype=bool)
        for s in range(0, flat.size, _CHUNK):
            e = min(flat.size, s + _CHUNK)
            f = flat[s:e]
            x = cx[s:e]
            y = cy[s:e]
            acc = np.full(e - s, np.inf)
            for off in self.flat_offsets:
                dx = pxf[f + off] - x
                dx *= dx
                dy = pyf[f + off] - y
                dy *= dy
                dx += dy
                np.minimum(acc, dx, out=acc)
            out[s:e] = acc >= self.r2
        return out


# ------------------------------------------------------------------------------ parallel (Wei 2008 + Ebeida 2012)
def _parallel(r: float, rng: np.random.Generator, periodic: bool) -> np.ndarray:
    G = _Grid(r, periodic)
    _full_grid_round(G, rng)
    _refine(G, rng)
    return G.points()


def _full_grid_round(G: _Grid, rng: np.random.Generator) -> None:
    """One dart in every cell, phase group after phase group (Wei 2008).  Cells of one group are
    ≥ 2c ≥ r apart, so their darts are tested only against earlier groups' points (strided
    slices of the padded grid, in blocks of rows that keep the temporaries in cache)."""
    g, c, r2 = G.g, G.c, G.r2
    px, py = G.px, G.py
    filled: set[tuple[int, int]] = set()
    block = 48
    for a in range(3):
        for b in range(3):
            rows = np.arange(a, g, 3)
            cols = np.arange(b, g, 3)
            nr, nc = rows.size, cols.size
            u = rng.random((2, nr, nc))
            offs = [(di, dj) for di, dj in G.offsets if ((a + di) % 3, (b + dj) % 3) in filled]
            for r0 in range(0, nr, block):
                r1 = min(nr, r0 + block)
                m = r1 - r0
                cx = (cols[None, :] + u[0, r0:r1]) * c
                cy = (rows[r0:r1, None] + u[1, r0:r1]) * c
                d2min = np.full((m, nc), np.inf)
                tmp = np.empty((m, nc))
                tmp2 = np.empty((m, nc))
                for di, dj in offs:
                    y0 = 2 + a + di + 3 * r0
                    x0 = 2 + b + dj
                    sr = slice(y0, y0 + 3 * (m - 1) + 1, 3)
                    sc = slice(x0, x0 + 3 * (nc - 1) + 1, 3)
                    np.subtract(px[sr, sc], cx, out=tmp)
                    np.multiply(tmp, tmp, out=tmp)
                    np.subtract(py[sr, sc], cy, out=tmp2)
                    np.multiply(tmp2, tmp2, out=tmp2)
                    tmp += tmp2
                    np.minimum(d2min, tmp, out=d2min)
                ok = d2min >= r2
                y0 = 2 + a + 3 * r0
                sr = slice(y0, y0 + 3 * (m - 1) + 1, 3)
                sc = slice(2 + b, 2 + b + 3 * (nc - 1) + 1, 3)
                np.copyto(px[sr, sc], cx, where=ok)
                np.copyto(py[sr, sc], cy, where=ok)
            filled.add((a, b))
            G.refresh_pads()


def _disk_table(G: _Grid, upar: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For each parent cell, the stored points whose disk meets the cell, in cell-local
    coordinates ((x − x_cell)/c, float32), as a (width, n) table padded with far-away values;
    and whether one disk covers the whole cell."""
    P, c, g = G.P, G.c, G.g
    R2 = np.float32((G.r / c) ** 2)
    pxf = G.px.reshape(-1)
    pyf = G.py.reshape(-1)
    n = upar.size
    # at most 15 points r apart have disks meeting a cell of side r/√2 (packing bound)
    nk = min(16, G.flat_offsets.size)
    far = np.float32(1e4)
    tx = np.empty((nk, n), dtype=np.float32)
    ty = np.empty((nk, n), dtype=np.float32)
    covered = np.empty(n, dtype=bool)
    count = np.empty(n, dtype=np.int64)
    width = 0
    half = np.float32(0.5)
    zero = np.float32(0.0)
    for s in range(0, n, _CHUNK):
        e = min(n, s + _CHUNK)
        p = upar[s:e]
        ox = (p % P - 2).astype(np.float64)
        oy = (p // P - 2).astype(np.float64)
        kcount = np.zeros(e - s, dtype=np.int64)
        cov = np.zeros(e - s, dtype=bool)
        base = np.arange(s, e)
        for off in G.flat_offsets:
            q = p + off
            x = (pxf[q] * g - ox).astype(np.float32)
            y = (pyf[q] * g - oy).astype(np.float32)
            ax = np.abs(x - half)
            ay = np.abs(y - half)
            nx_ = np.maximum(ax - half, zero)
            ny_ = np.maximum(ay - half, zero)
            rel = nx_ * nx_ + ny_ * ny_ < R2
            ax += half
            ay += half
            cov |= ax * ax + ay * ay < R2
            i = np.nonzero(rel)[0]
            flat = kcount[i] * n + base[i]
            tx.reshape(-1)[flat] = x[i]
            ty.reshape(-1)[flat] = y[i]
            kcount[i] += 1
        covered[s:e] = cov
        count[s:e] = kcount
        width = max(width, int(kcount.max(initial=0)))
    width = max(width, 1)
    tx = tx[:width]
    ty = ty[:width]
    for w in range(width):  # pad the unused entries with far-away points
        unused = count <= w
        tx[w, unused] = far
        ty[w, unused] = far
    return tx, ty, covered


def _runs(parent: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start of each run of equal parents (the arrays are sorted by parent) and run index of each entry."""
    head = np.empty(parent.size, dtype=bool)
    head[0] = True
    np.not_equal(parent[1:], parent[:-1], out=head[1:])
    return head, np.cumsum(head) - 1


def _refine(G: _Grid, rng: np.random.Generator, max_level: int = 16, darts: int = 12) -> None:
    """Ebeida et al. 2012 with several darts per cell: keep the (sub-)cells not inside a single
    disk; give each parent cell ``darts`` uniform darts in random ones of its remaining sub-cells,
    take the first that is ≥ r from the points of the cell's disk table (rejection sampling,
    so it is uniform over the cell's uncovered area) and accept it if it is also ≥ r from every
    point stored since (checked on the live grid, phase group by phase group); split the
    remaining sub-cells in four and repeat until none are left.  Sub-cells are kept sorted by
    parent so that the runs of one parent are contiguous."""
    g, c, P = G.g, G.c, G.P
    pxf = G.px.reshape(-1)
    pyf = G.py.reshape(-1)
    R2 = np.float32((G.r / c) ** 2)
    iy, ix = np.nonzero(G.px[2 : g + 2, 2 : g + 2] == _SENTINEL)
    parent = ((iy + 2) * P + (ix + 2)).astype(np.int64)
    si = np.zeros(parent.size, dtype=np.int64)
    sj = np.zeros(parent.size, dtype=np.int64)
    level = 0
    while parent.size:
        empty = pxf[parent] == _SENTINEL
        if not empty.all():
            parent, si, sj = parent[empty], si[empty], sj[empty]
        if parent.size == 0:
            break
        head, run = _runs(parent)
        tx, ty, covered = _disk_table(G, parent[head])
        width = tx.shape[0]
        inv = 1.0 / (1 << level)
        keep = ~covered[run]
        if level > 0:  # sub-cell inside a single disk (farthest corner closer than r) → discard
            h = np.float32(0.5 * inv)
            idx = np.nonzero(keep)[0]
            for s in range(0, idx.size, _CHUNK):
                k = idx[s : s + _CHUNK]
                rk = run[k]
                xc = ((sj[k] + 0.5) * inv).astype(np.float32)
                yc = ((si[k] + 0.5) * inv).astype(np.float32)
                acc: np.ndarray | None = None
                for w in range(width):
                    dx = np.abs(tx[w, rk] - xc)
                    dx += h
                    dx *= dx
                    dy = np.abs(ty[w, rk] - yc)
                    dy += h
                    dy *= dy
                    dx += dy
                    if acc is None:
                        acc = dx
                    else:
                        np.minimum(acc, dx, out=acc)
                assert acc is not None  # width ≥ 1 (_disk_table)
                keep[k] = acc >= R2
        parent, si, sj, run = parent[keep], si[keep], sj[keep], run[keep]
        if parent.size == 0:
            break
        # --- darts
        head = np.empty(parent.size, dtype=bool)
        head[0] = True
        np.not_equal(parent[1:], parent[:-1], out=head[1:])
        starts = np.nonzero(head)[0]
        lengths = np.diff(np.append(starts, parent.size))
        prow = run[starts]  # table row of each remaining parent
        npar = starts.size
        blk = max(1, 4 * _CHUNK // darts)
        hit_x = np.full(npar, np.nan)
        hit_y = np.full(npar, np.nan)
        for s in range(0, npar, blk):
            e = min(npar, s + blk)
            u = rng.random((3, e - s, darts))
            pick = starts[s:e, None] + (u[0] * lengths[s:e, None]).astype(np.int64)
            lx = (sj[pick] + u[1]) * inv  # cell-local coordinates of the darts
            ly = (si[pick] + u[2]) * inv
            lx32 = lx.astype(np.float32)
            ly32 = ly.astype(np.float32)
            rows = prow[s:e]
            acc = None
            for w in range(width):
                dx = tx[w, rows][:, None] - lx32
                dx *= dx
                dy = ty[w, rows][:, None] - ly32
                dy *= dy
                dx += dy
                if acc is None:
                    acc = dx
                else:
                    np.minimum(acc, dx, out=acc)
            assert acc is not None  # width ≥ 1 (_disk_table)
            ok = acc >= R2
            first = np.argmax(ok, axis=1)
            j = np.arange(e - s)
            good = ok[j, first]
            hit_x[s:e] = np.where(good, lx[j, first], np.nan)
            hit_y[s:e] = np.where(good, ly[j, first], np.nan)
        hit = np.nonzero(~np.isnan(hit_x))[0]
        par = parent[starts[hit]]
        pr = par // P - 2
        pc = par % P - 2
        cx = (pc + hit_x[hit]) * c
        cy = (pr + hit_y[hit]) * c
        phase = (pr % 3) * 3 + (pc % 3)
        order = np.argsort(phase, kind="stable")
        bounds = np.searchsorted(phase[order], np.arange(10))
        for ph in range(9):
            sel = order[bounds[ph] : bounds[ph + 1]]
            if sel.size == 0:
                continue
            ok = G.conflict_free(par[sel], cx[sel], cy[sel])
            dest = par[sel][ok]
            pxf[dest] = cx[sel][ok]
            pyf[dest] = cy[sel][ok]
            G.refresh_pads()
        if level == max_level:  # pragma: no cover - not observed; would leave gaps < c/2^16
            break
        level += 1
        parent = np.repeat(parent, 4)
        si = np.repeat(2 * si, 4) + np.tile(np.array([0, 0, 1, 1]), si.size)
        sj = np.repeat(2 * sj, 4) + np.tile(np.array([0, 1, 0, 1]), sj.size)


# ------------------------------------------------------------------------------ Bridson 2007
def _bridson(r: float, rng: np.random.Generator, periodic: bool, k: int) -> np.ndarray:
    G = _Grid(r, periodic)
    g, P = G.g, G.P
    pxf = G.px.reshape(-1)
    pyf = G.py.reshape(-1)
    offs = np.concatenate([[0], G.flat_offsets])
    r2 = G.r2
    pts: list[tuple[float, float]] = []

    def insert(x: float, y: float) -> None:
        ix, iy = int(x * g), int(y * g)
        ix, iy = min(ix, g - 1), min(iy, g - 1)
        f = (iy + 2) * P + (ix + 2)
        pxf[f] = x
        pyf[f] = y
        if periodic:
            _mirror(G, f, x, y)
        pts.append((x, y))

    x0, y0 = rng.random(2)
    insert(float(x0), float(y0))
    active = [0]
    while active:
        i = int(rng.integers(len(active)))
        x, y = pts[active[i]]
        u = rng.random((2, k))
        rho = r * np.sqrt(1.0 + 3.0 * u[0])  # uniform in area on r ≤ ρ < 2r
        phi = 2.0 * math.pi * u[1]
        cx = x + rho * np.cos(phi)
        cy = y + rho * np.sin(phi)
        if periodic:
            cx %= 1.0
            cy %= 1.0
            inside = (cx < 1.0) & (cy < 1.0)  # x % 1.0 can round to 1.0
        else:
            inside = (cx >= 0.0) & (cx < 1.0) & (cy >= 0.0) & (cy < 1.0)
        ix = np.minimum((np.clip(cx, 0.0, 1.0) * g).astype(np.int64), g - 1)
        iy = np.minimum((np.clip(cy, 0.0, 1.0) * g).astype(np.int64), g - 1)
        nb = ((iy + 2) * P + (ix + 2))[:, None] + offs[None, :]
        dx = pxf[nb] - cx[:, None]
        dy = pyf[nb] - cy[:, None]
        ok = inside & ((dx * dx + dy * dy).min(axis=1) >= r2)
        if ok.any():
            j = int(np.argmax(ok))  # the first acceptable candidate, as in the sequential loop
            insert(float(cx[j]), float(cy[j]))
            active.append(len(pts) - 1)
        else:
            active[i] = active[-1]
            active.pop()
    return np.array(pts, dtype=np.float64).reshape(-1, 2)


# ------------------------------------------------------------------------------ dart throwing
def _dart(r: float, rng: np.random.Generator, periodic: bool, patience: int) -> np.ndarray:
    G = _Grid(r, periodic)
    g, P = G.g, G.P
    pxf = G.px.reshape(-1)
    pyf = G.py.reshape(-1)
    offs = np.concatenate([[0], G.flat_offsets])
    r2 = G.r2
    fails = 0
    batch = 4096
    while fails < patience:
        u = rng.random((batch, 2))
        ix = np.minimum((u[:, 0] * g).astype(np.int64), g - 1)
        iy = np.minimum((u[:, 1] * g).astype(np.int64), g - 1)
        flat = (iy + 2) * P + (ix + 2)
        nb = flat[:, None] + offs[None, :]
        dx = pxf[nb] - u[:, 0:1]
        dy = pyf[nb] - u[:, 1:2]
        ok = (dx * dx + dy * dy).min(axis=1) >= r2
        cand = np.nonzero(ok)[0]
        # resolve the survivors in dart order (exactly the sequential process)
        last = -1
        for jc in cand:
            j = int(jc)
            x, y = u[j]
            fj = int(flat[j])
            nbj = fj + offs
            ddx = pxf[nbj] - x
            ddy = pyf[nbj] - y
            if (ddx * ddx + ddy * ddy).min() < r2:
                continue
            if fails + (j - last - 1) >= patience:
                return G.points()
            fails = 0
            last = j
            pxf[fj] = x
            pyf[fj] = y
            if periodic:
                _mirror(G, fj, x, y)
        fails += batch - 1 - last
    return G.points()


def _mirror(G: _Grid, f: int, x: float, y: float) -> None:
    """Copy one stored point into the periodic pads."""
    P, g = G.P, G.g
    iy, ix = divmod(f, P)
    iy -= 2
    ix -= 2
    if 2 <= ix < g - 2 and 2 <= iy < g - 2:
        return
    pxf = G.px.reshape(-1)
    pyf = G.py.reshape(-1)
    for di in (-g, 0, g):
        for dj in (-g, 0, g):
            if di == dj == 0:
                continue
            jy, jx = iy + 2 + di, ix + 2 + dj
            if 0 <= jy < P and 0 <= jx < P:
                pxf[jy * P + jx] = x + dj / g
                pyf[jy * P + jx] = y + di / g


# ------------------------------------------------------------------------------ Bridson, compiled
def _offsets21_py(P: int) -> np.ndarray:  # pragma: no cover - compiled by numba below
    """Flat offsets of the 21 cells (5 × 5 without corners) that can hold a point closer than r to a point of
    the centre cell, on a padded grid of row length P (cells of side ≤ r/√2)."""
    offs = np.empty(21, dtype=np.int64)
    m = 0
    for dy in range(-2, 3):
        for dx in range(-2, 3):
            if abs(dx) == 2 and abs(dy) == 2:
                continue
            offs[m] = dy * P + dx
            m += 1
    return offs


def _clear_py(
    xy: np.ndarray, c: int, offs: np.ndarray, cx: float, cy: float, r2: float
) -> bool:  # pragma: no cover - compiled by numba below
    """True if (cx, cy) is at least r from every point stored around cell c (interleaved x, y per cell)."""
    for j in range(offs.shape[0]):
        q = 2 * (c + offs[j])
        ddx = xy[q] - cx
        ddy = xy[q + 1] - cy
        if ddx * ddx + ddy * ddy < r2:
            return False
    return True


def _store_py(
    xy: np.ndarray, g: int, P: int, ix: int, iy: int, cx: float, cy: float, periodic: bool
) -> None:  # pragma: no cover - compiled by numba below
    """Put (cx, cy) into interior cell (ix, iy) of the padded grid; when periodic, also into the ghost
    cells that mirror it across the opposite edges (shifted by ±1, so plain distances are toroidal)."""
    c = (iy + 2) * P + ix + 2
    xy[2 * c] = cx
    xy[2 * c + 1] = cy
    if periodic and (ix < 2 or iy < 2 or ix >= g - 2 or iy >= g - 2):
        for sy in (-1, 0, 1):
            for sx in (-1, 0, 1):
                if sx == 0 and sy == 0:
                    continue
                jy = iy + 2 + sy * g
                jx = ix + 2 + sx * g
                if 0 <= jy < P and 0 <= jx < P:
                    xy[2 * (jy * P + jx)] = cx + sx
                    xy[2 * (jy * P + jx) + 1] = cy + sy


def _bridson_kernel_py(
    r: float, seed: int, periodic: bool, k: int, max_points: int
) -> np.ndarray:  # pragma: no cover - compiled by numba below
    """Bridson 2007 in compiled form: a background grid of cells r/√2 (padded by two ghost cells per side,
    which mirror the opposite edge when ``periodic``) holding point coordinates, an active list, k candidates
    uniform in area on the annulus [r, 2r) around a random active point; the first candidate clear of every
    point in the 21 cells that can hold one closer than r (the 5 × 5 block without its corners) is accepted."""
    np.random.seed(seed)
    g = int(math.ceil(math.sqrt(2.0) / r))
    P = g + 4
    xy = np.full(2 * P * P, -10.0)
    px = np.empty(max_points)
    py = np.empty(max_points)
    active = np.empty(max_points, dtype=np.int64)
    offs = _offsets21(P)
    r2 = r * r
    n = 0
    na = 0
    x0 = np.random.random()
    y0 = np.random.random()
    while True:  # insert (x0, y0), then look for the next point
        _store(xy, g, P, min(int(x0 * g), g - 1), min(int(y0 * g), g - 1), x0, y0, periodic)
        px[n] = x0
        py[n] = y0
        active[na] = n
        na += 1
        n += 1
        placed = False
        while na > 0 and n < max_points and not placed:
            ai = int(np.random.random() * na)
            if ai >= na:
                ai = na - 1
            p = active[ai]
            for _ in range(k):
                rho = r * math.sqrt(1.0 + 3.0 * np.random.random())
                phi = 2.0 * math.pi * np.random.random()
                cx = px[p] + rho * math.cos(phi)
                cy = py[p] + rho * math.sin(phi)
                if periodic:
                    cx -= math.floor(cx)
                    cy -= math.floor(cy)
                    if cx >= 1.0:
                        cx = 0.0
                    if cy >= 1.0:
                        cy = 0.0
                elif cx < 0.0 or cx >= 1.0 or cy < 0.0 or cy >= 1.0:
                    continue
                c = (min(int(cy * g), g - 1) + 2) * P + min(int(cx * g), g - 1) + 2
                if _clear(xy, c, offs, cx, cy, r2):
                    x0 = cx
                    y0 = cy
                    placed = True
                    break
            if not placed:
                active[ai] = active[na - 1]
                na -= 1
        if not placed:
            break
    out = np.empty((n, 2))
    out[:, 0] = px[:n]
    out[:, 1] = py[:n]
    return out


def _cells_kernel_py(
    r: float, seed: int, periodic: bool, darts: int, passes: int, B: int
) -> np.ndarray:  # pragma: no cover - compiled by numba below
    """Grid dart throwing in random order: cells of side ≤ r/√2 (one point each) in blocks of B × B; each
    pass visits the blocks in a random permutation and the cells of each block in a fresh random
    permutation; each empty cell receives up to ``darts`` uniform darts inside it, the first one clear of
    the 21 neighbouring cells that can hold a point closer than r is kept.  The random order avoids the
    directional and phase artefacts of sweeping the grid in a fixed order, and the blocks keep the working
    set in cache (a fully random cell order is 2× slower at 10⁶ points with the same spectrum).
    Coordinates are interleaved (x, y) per cell; ghost cells mirror the opposite edges when ``periodic``."""
    np.random.seed(seed)
    g = int(math.ceil(math.sqrt(2.0) / r))
    cs = 1.0 / g
    P = g + 4
    xy = np.full(2 * P * P, -10.0)
    offs = _offsets21(P)
    r2 = r * r
    n = 0
    nb = (g + B - 1) // B
    local = np.arange(B * B)
    for _ in range(passes):
        border = np.random.permutation(nb * nb)
        for bi in range(nb * nb):
            b = border[bi]
            by = b // nb
            bx = b - by * nb
            for i in range(B * B - 1, 0, -1):  # Fisher–Yates shuffle of the cells of the block
                j = int(np.random.random() * (i + 1))
                tmp = local[i]
                local[i] = local[j]
                local[j] = tmp
            for t in range(B * B):
                ly = local[t] // B
                iy = by * B + ly
                ix = bx * B + local[t] - ly * B
                if iy >= g or ix >= g:
                    continue
                c = (iy + 2) * P + ix + 2
                if xy[2 * c] > -5.0:
                    continue
                for _ in range(darts):
                    cx = (ix + np.random.random()) * cs
                    cy = (iy + np.random.random()) * cs
                    if _clear(xy, c, offs, cx, cy, r2):
                        _store(xy, g, P, ix, iy, cx, cy, periodic)
                        n += 1
                        break
    out = np.empty((n, 2))
    k = 0
    for iy in range(g):
        for ix in range(g):
            c = (iy + 2) * P + ix + 2
            if xy[2 * c] > -5.0:
                out[k, 0] = xy[2 * c]
                out[k, 1] = xy[2 * c + 1]
                k += 1
    return out


_bridson_kernel: Callable[[float, int, bool, int, int], np.ndarray] | None
_cells_kernel: Callable[[float, int, bool, int, int, int], np.ndarray] | None
try:  # numba compiles the kernel once (cached on disk); without numba the vectorised Python version runs
    import numba as _numba

    _offsets21 = _numba.njit(cache=True)(_offsets21_py)
    _clear = _numba.njit(cache=True, inline="always")(_clear_py)
    _store = _numba.njit(cache=True)(_store_py)
    _bridson_kernel = _numba.njit(cache=True)(_bridson_kernel_py)
    _cells_kernel = _numba.njit(cache=True)(_cells_kernel_py)
except ImportError:  # pragma: no cover - numba is a declared dependency
    _bridson_kernel = None
    _cells_kernel = None


def bridson_compiled(r: float, seed: int, periodic: bool, k: int = 30) -> np.ndarray:
    """Bridson's algorithm compiled with numba (millions of points per second); see :func:`_bridson_kernel_py`.

    Deterministic for a given seed (numba's own Mersenne-Twister stream, seeded per call).
    """
    if _bridson_kernel is None:
        return _bridson(r, np.random.default_rng(seed), periodic, k)
    g = int(math.ceil(math.sqrt(2.0) / r))
    return _bridson_kernel(float(r), int(seed) % (2**32), bool(periodic), int(k), g * g + 1)


def cells_compiled(r: float, seed: int, periodic: bool, darts: int = 4, passes: int = 2) -> np.ndarray:
    """Grid dart throwing in random cell order, compiled (see :func:`_cells_kernel_py`): over 10⁶ points/s."""
    if _cells_kernel is None:
        raise InputError("method", "the 'cells' Poisson-disk method needs numba")
    return _cells_kernel(float(r), int(seed) % (2**32), bool(periodic), int(darts), int(passes), 8)
