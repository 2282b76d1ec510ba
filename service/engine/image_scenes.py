"""Scenes from data: a sampled radiance map on the scene plane, reconstructed by a filter.

An :class:`ImageScene` holds levels ``c[i, j, k]`` on a square grid of pixels (rows top first, pitch p
metres, centred on ``center_m``) and, optionally, a spectral basis B_k (W·sr⁻¹·m⁻²·nm⁻¹ per unit level):

    L(x, λ) = Σ_k c_k(x) B_k(λ),    c_k(x) = Σ_ij c[i, j, k] · h((u − j − ½)) · h((v − i − ½))

with u, v the position in pixels from the image's top-left corner and h a reconstruction filter of
:mod:`service.engine.filters` (lengths in pixels).  Outside the image the radiance is 0.  Without a basis
the scene is grey (one channel: spectral radiance, flat over the sensor's band).

The image is a set of samples, so it needs a reconstruction.  With the **box** of radius ½ (pixels as
squares, the default) the integral over any axis-aligned rectangle is exact: the cumulative integral
F(u, v) = ∫₀ᵘ∫₀ᵛ c is bilinear in each pixel cell and equals the summed-area table S[i, j] = Σ_{i'<i, j'<j}
c[i', j'] at the pixel corners (Crow 1984), so F at any point is the bilinear interpolation of S, and a
rectangle's mean is four values of F.  The table is never built whole: :meth:`ImageScene.box_mean` streams
the image in bands of rows, reducing each band's row prefix sums to the rectangles' own corner columns
before summing down the rows, so memory is bounded by ``band_values`` whatever the image size (a 16384 ×
16384 image needs no 2 GiB table).  Levels are offset by their mean before summation, so the rounding error
of a mean over n pixels is about 10⁻¹⁶·(image size / n) of the levels' spread.  Other filters are evaluated
tap by tap at the sample points (the area is then sampled).

The levels may be stored as integer codes with a lookup table (``lut``: code → level, e.g. the sRGB
decoding of an 8- or 16-bit image), so a large 8-bit image is held at one byte per value.

References
----------
Crow, F. C. (1984). Summed-area tables for texture mapping. *Computer Graphics (SIGGRAPH '84)*, 18(3),
207–212. https://doi.org/10.1145/964965.808600

Mitchell, D. P. & Netravali, A. N. (1988). Reconstruction filters in computer graphics. *Computer Graphics
(SIGGRAPH '88)*, 22(4), 221–228. https://doi.org/10.1145/378456.378514
"""

from __future__ import annotations

import copy
import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from service.engine.filters import Box, Filter
from service.engine.scenes import Scene
from service.engine.spectra import Spectrum

__all__ = ["ImageScene"]

#: levels per streamed band of rows (float64 working arrays of this size, 32 MiB)
BAND_VALUES = 1 << 22


class ImageScene(Scene):
    """A sampled radiance map on the scene plane (see the module docs).

    Parameters
    ----------
    levels : array (H, W) or (H, W, K)
        Rows top first.  Levels (grey: spectral radiance W·sr⁻¹·m⁻²·nm⁻¹; with ``basis``: dimensionless
        coefficients of B_k), or integer codes when ``lut`` is given.  Any array supporting row slicing
        (a ``numpy.memmap`` included); it is read band by band and never copied whole.
    pixel_pitch_m : float
        Side of one pixel on the scene plane, metres.
    center_m : (float, float)
        Scene-plane position (x, y) of the image centre, metres.
    basis : sequence of Spectrum, optional
        B_k, W·sr⁻¹·m⁻²·nm⁻¹ per unit level, one per channel; None: grey (one channel).
    reconstruction : Filter, optional
        Separable reconstruction filter in pixels (default: :class:`~service.engine.filters.Box` of radius ½).
    lut : array, optional
        Level of each integer code (levels = lut[codes]).
    band_values : int
        Values per streamed band (memory bound of :meth:`box_mean`).
    level_scale : float
        Factor applied to the levels as they are read (e.g. to spectral radiance units).
    """

    def __init__(
        self,
        levels: npt.ArrayLike,
        pixel_pitch_m: float,
        center_m: tuple[float, float] = (0.0, 0.0),
        basis: Sequence[Spectrum] | None = None,
        reconstruction: Filter | None = None,
        lut: npt.ArrayLike | None = None,
        band_values: int = BAND_VALUES,
        level_scale: float = 1.0,
    ) -> None:
        arr = levels if isinstance(levels, np.ndarray) else np.asarray(levels)
        if arr.ndim not in (2, 3):
            raise ValueError("levels must be (rows, columns) or (rows, columns, channels)")
        if arr.ndim == 2:
            arr = arr[..., None]
        if min(arr.shape) < 1:
            raise ValueError("the image is empty")
        if not (pixel_pitch_m > 0 and math.isfinite(pixel_pitch_m)):
            raise ValueError("pixel_pitch_m must be positive and finite")
        self._levels = arr
        self._lut = None if lut is None else np.asarray(lut, dtype=np.float64) * float(level_scale)
        self._scale = 1.0 if lut is not None else float(level_scale)
        if self._lut is not None and not np.issubdtype(arr.dtype, np.integer):
            raise ValueError("a lut needs integer codes")
        self.rows, self.columns, self._k = (int(s) for s in arr.shape)
        self.pixel_pitch_m = float(pixel_pitch_m)
        self.center_m = (float(center_m[0]), float(center_m[1]))
        self._basis = None if basis is None else tuple(basis)
        if self._basis is None and self._k != 1:
            raise ValueError("a multi-channel image needs a spectral basis (one spectrum per channel)")
        if self._basis is not None and len(self._basis) != self._k:
            raise ValueError(f"{self._k} channels but {len(self._basis)} basis spectra")
        self.reconstruction = reconstruction if reconstruction is not None else Box()
        #: what the application layer decoded (file, colour model, scaling), reported in the plan
        self.info: dict[str, object] = {}
        self.band_rows = max(1, int(band_values) // max(1, self.columns * self._k))
        lo, hi, mean = self._statistics()
        self._lo, self._hi, self._mean = lo, hi, mean
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
            raise ValueError("the image holds NaN or Inf")

    # ------------------------------------------------------------ geometry and levels
    @property
    def exact_box(self) -> bool:
        """True when the reconstruction is the box of radius ½ (pixels as squares): box means are exact."""
        return isinstance(self.reconstruction, Box) and self.reconstruction.radius == 0.5

    #: how the planner's exact area integral is done (plan.dimensions.area.reason)
    box_integral_reason = (
        "exact area mean of the box-reconstructed image over each aperture: four values of its summed-area "
        "table (Crow 1984), streamed in bands of rows"
    )

    @property
    def extent_m(self) -> tuple[float, float]:
        """(width, height) of the image on the scene plane, metres."""
        return self.columns * self.pixel_pitch_m, self.rows * self.pixel_pitch_m

    def _band(self, r0: int, r1: int) -> np.ndarray:
        """Levels of rows r0..r1−1 as float64 (r1 − r0, W, K)."""
        raw = np.asarray(self._levels[r0:r1])
        out: np.ndarray
        if self._lut is not None:
            out = self._lut[raw]
        elif self._scale != 1.0:
            out = raw.astype(np.float64) * self._scale
        else:
            out = raw.astype(np.float64, copy=False)
        return out

    def _statistics(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        lo = np.full(self._k, np.inf)
        hi = np.full(self._k, -np.inf)
        total = np.zeros(self._k)
        for r0 in range(0, self.rows, self.band_rows):
            b = self._band(r0, min(self.rows, r0 + self.band_rows))
            lo = np.minimum(lo, b.min(axis=(0, 1)))
            hi = np.maximum(hi, b.max(axis=(0, 1)))
            total += b.sum(axis=(0, 1))
        return lo, hi, total / (self.rows * self.columns)

    def with_basis(self, basis: Sequence[Spectrum] | None) -> ImageScene:
        """The same image on another spectral basis (same channel count; the levels are not re-read)."""
        out = copy.copy(self)
        out._basis = None if basis is None else tuple(basis)
        if out._basis is not None and len(out._basis) != self._k:
            raise ValueError(f"{self._k} channels but {len(out._basis)} basis spectra")
        return out

    @property
    def level_range(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-channel (min, max) of the levels."""
        return self._lo.copy(), self._hi.copy()

    @property
    def mean_levels(self) -> np.ndarray:
        """Per-channel mean level over the image."""
        return self._mean.copy()

    def _pixel_coords(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(u, v): pixels from the top-left corner, u right, v down."""
        p = self.pixel_pitch_m
        w, h = self.extent_m
        u = (np.asarray(x, dtype=np.float64) - (self.center_m[0] - 0.5 * w)) / p
        v = ((self.center_m[1] + 0.5 * h) - np.asarray(y, dtype=np.float64)) / p
        return u, v

    # ------------------------------------------------------------ the Scene protocol
    @property
    def channels(self) -> int:
        """K: levels per point."""
        return self._k

    @property
    def spectral_basis(self) -> tuple[Spectrum, ...] | None:
        """B_k (W·sr⁻¹·m⁻²·nm⁻¹ per unit level) or None (grey)."""
        return self._basis

    def _finish(self, out: np.ndarray) -> np.ndarray:
        return out[..., 0] if self._k == 1 else out

    def radiance(
        self,
        x: np.ndarray,
        y: np.ndarray,
        t: np.ndarray | float | None = None,
        wavelength_nm: np.ndarray | None = None,
        direction: np.ndarray | None = None,
    ) -> np.ndarray:
        """Reconstructed levels (..., K) (K = 1: (...)) at scene points (metres); with ``wavelength_nm`` and
        a basis, the spectral radiance Σ_k c_k B_k(λ) (W·sr⁻¹·m⁻²·nm⁻¹).  Negative filter lobes are clipped
        at 0 (radiance is non-negative)."""
        xb, yb = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
        shape = xb.shape
        u, v = self._pixel_coords(xb.reshape(-1), yb.reshape(-1))
        if self.exact_box:
            j = np.floor(u).astype(np.int64)
            i = np.floor(v).astype(np.int64)
            inside = (j >= 0) & (j < self.columns) & (i >= 0) & (i < self.rows)
            out: np.ndarray = np.zeros((u.size, self._k))
            if inside.any():
                out[inside] = self._gather(i[inside], j[inside])
        else:
            out = self._filtered(u, v)
        out = out.reshape(shape + (self._k,))
        if wavelength_nm is not None and self._basis is not None:
            lam = np.broadcast_to(np.asarray(wavelength_nm, dtype=np.float64), shape)
            vals = np.stack([b(lam) for b in self._basis], axis=-1)
            result: np.ndarray = np.sum(out * vals, axis=-1)
            return result
        return self._finish(out)

    def _gather(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """Levels (n, K) at pixel indices (rows i, columns j), read row band by row band when large."""
        if isinstance(self._levels, np.memmap) or self._levels.size > BAND_VALUES:
            # index sorted by row so that a memory-mapped image is read in order
            order = np.argsort(i, kind="stable")
            raw = np.asarray(self._levels[i[order], j[order]])
            vals = self._lut[raw] if self._lut is not None else raw.astype(np.float64) * self._scale
            out = np.empty_like(vals)
            out[order] = vals
            return out
        raw = np.asarray(self._levels[i, j])
        got: np.ndarray = self._lut[raw] if self._lut is not None else raw.astype(np.float64) * self._scale
        return got

    def _filtered(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Σ_ij c_ij h(u − j − ½) h(v − i − ½) at pixel coordinates (n,), clipped at 0."""
        h = self.reconstruction
        r = float(h.radius)
        taps = np.arange(-math.ceil(r) - 1, math.ceil(r) + 1)
        out = np.zeros((u.size, self._k))
        j0 = np.floor(u - 0.5).astype(np.int64)
        i0 = np.floor(v - 0.5).astype(np.int64)
        for di in taps:
            i = i0 + di
            wy = np.asarray(h(v - i - 0.5), dtype=np.float64)
            iok = (i >= 0) & (i < self.rows) & (wy != 0)
            if not iok.any():
                continue
            for dj in taps:
                j = j0 + dj
                wx = np.asarray(h(u - j - 0.5), dtype=np.float64)
                ok = iok & (j >= 0) & (j < self.columns) & (wx != 0)
                if ok.any():
                    out[ok] += (wx[ok] * wy[ok])[:, None] * self._gather(i[ok], j[ok])
        result: np.ndarray = np.maximum(out, 0.0)
        return result

    def radiance_range(self) -> tuple[float, float]:
        """(min, max) of the reconstructed levels over all channels (box: of the levels; other filters: bounded
        by the filter's tap sums, negative lobes clipped at 0)."""
        lo, hi = float(self._lo.min()), float(self._hi.max())
        if self.exact_box:
            return (min(lo, 0.0) if lo < 0 else lo, hi)
        h = self.reconstruction
        shifts = np.linspace(0.0, 1.0, 65)
        taps = np.arange(-math.ceil(h.radius) - 1, math.ceil(h.radius) + 2)
        w = np.asarray(h(shifts[:, None] - taps[None, :]), dtype=np.float64)
        pos = float(np.max(np.sum(np.maximum(w, 0), axis=1)))
        neg = float(np.max(np.sum(np.maximum(-w, 0), axis=1)))
        m = max(abs(lo), abs(hi))
        top = max(hi, 0.0) * (pos * pos + neg * neg) + m * 2 * pos * neg
        return (0.0 if lo >= 0 else lo * pos * pos - m * 2 * pos * neg, top)

    def max_frequency_cycles_per_m(self, half_extent_m: tuple[float, float]) -> float | None:
        """The image's sampling Nyquist frequency 1/(2p), cycles/m: the finest detail its pixels declare."""
        return 0.5 / self.pixel_pitch_m

    # ------------------------------------------------------------ exact box means (summed-area table)
    def box_mean(self, x0: np.ndarray, x1: np.ndarray, y0: np.ndarray, y1: np.ndarray) -> np.ndarray | None:
        """Exact mean levels (..., K) (K = 1: (...)) over rectangles [x0, x1] × [y0, y1] (metres) for the box
        reconstruction (None for other filters); 0 outside the image, so a rectangle partly outside has the
        mean of its covered part × its covered fraction."""
        if not self.exact_box:
            return None
        x0, x1, y0, y1 = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (x0, x1, y0, y1)))
        shape = x0.shape
        ua, vb = self._pixel_coords(x0.reshape(-1), y1.reshape(-1))  # left, top
        ub, va = self._pixel_coords(x1.reshape(-1), y0.reshape(-1))  # right, bottom
        area = (ub - ua) * (va - vb)
        u0, u1 = np.clip(ua, 0, self.columns), np.clip(ub, 0, self.columns)
        v0, v1 = np.clip(vb, 0, self.rows), np.clip(va, 0, self.rows)
        us, ui = np.unique(np.concatenate([u0, u1]), return_inverse=True)
        vs, vi = np.unique(np.concatenate([v0, v1]), return_inverse=True)
        table = self._cumulative(us, vs)  # F(vs, us) of the mean-offset levels, (nv, nu, K)
        n = u0.size
        iu0, iu1 = ui[:n], ui[n:]
        iv0, iv1 = vi[:n], vi[n:]
        integral = table[iv1, iu1] - table[iv0, iu1] - table[iv1, iu0] + table[iv0, iu0]
        covered = ((u1 - u0) * (v1 - v0))[:, None]
        with np.errstate(divide="ignore", invalid="ignore"):
            mean = (integral + covered * self._mean[None, :]) / area[:, None]
        mean = np.where(area[:, None] > 0, mean, 0.0)
        return self._finish(mean.reshape(shape + (self._k,)))

    def _cumulative(self, us: np.ndarray, vs: np.ndarray) -> np.ndarray:
        """F(v, u) = ∫₀ᵛ∫₀ᵘ (c − mean) for sorted pixel coordinates us ∈ [0, W], vs ∈ [0, H]: (nv, nu, K).

        Streams the image in bands of rows: each band's row prefix sums are reduced to the columns us
        (exact: F(·, row) is piecewise linear in u), then summed down the rows with a carry."""
        W, H, K = self.columns, self.rows, self._k
        ju = np.minimum(np.floor(us).astype(np.int64), W - 1)
        fu = us - ju  # in [0, 1]; u = W gives j = W − 1, f = 1
        iv = np.minimum(np.floor(vs).astype(np.int64), H - 1)
        fv = vs - iv
        out = np.zeros((vs.size, us.size, K))
        carry = np.zeros((us.size, K))  # Σ over the rows above of the reduced row integrals P_i(us)
        for r0 in range(0, H, self.band_rows):
            r1 = min(H, r0 + self.band_rows)
            b = self._band(r0, r1) - self._mean  # (h, W, K)
            cs = np.cumsum(b, axis=1)
            left = cs[:, ju] - b[:, ju]  # Σ_{j' < ju}
            P = left + fu[None, :, None] * b[:, ju]  # (h, nu, K): ∫₀ᵘ of each row
            Q = carry[None] + np.cumsum(P, axis=0) - P  # Σ over rows above each row
            sel = (iv >= r0) & (iv < r1)
            if sel.any():
                rr = iv[sel] - r0
                out[sel] = Q[rr] + fv[sel][:, None, None] * P[rr]
            carry = carry + P.sum(axis=0)
        return out
