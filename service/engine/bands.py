"""Large grids in bands of rows: the compiled kernel's moments and the pooled error model one band at a time.

:func:`integrate_plan_area_banded` gives the estimate :func:`service.engine.kernels.integrate_plan_area` gives,
bit for bit, without full-size float64 temporaries: each band of rows (with the halo the 5 × 5 neighbourhoods
need, rounded out to whole blocks of the sampler's counter-keyed streams) gets its moments from
:func:`service.engine.kernels.area_moments_plan` and its standard errors from
:func:`service.engine.integrator.pooled_error` over the very same row blocks the whole-image call uses, and only
the band's own rows are copied into the outputs — float32 where the output is float32 anyway (OpenEXR), so an
8192² capture holds two float32 images and the float64 degrees of freedom of the photosites that have one
(packed, for their median) instead of six float64 images.  For float32 outputs the degrees of freedom
are only summarised (min, median, max, as the plan reports them), not kept.

:class:`SquareMean` is the mean of squares every result's ``estimated_rmse`` uses: NaN-skipping, summed in
chunks of :data:`CHUNK` values, so that a band-by-band sum and a whole-array sum are the same bits (for fewer
than :data:`CHUNK` values it is numpy's own ``nanmean`` of the squares).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from service.engine.imaging import ImagingPlan
from service.engine.integrator import Estimate, pooled_error
from service.engine.kernels import area_moments_plan, plan_applies
from service.engine.pooling import GridNeighbourSum, NeighbourSum
from service.engine.samplers import BLOCK, Sampler

__all__ = ["BAND_PHOTOSITES", "CHUNK", "BandedEstimate", "SquareMean", "integrate_plan_area_banded"]

#: photosites per band (about; whole row blocks of the error model): 16 MiB per float64 band array
BAND_PHOTOSITES = 2**21
#: up to this many photosites a band's error model runs on the capture's threads (the same bits with any number)
ERROR_THREADS_MAX_PHOTOSITES = 2**24
#: values per partial sum of :class:`SquareMean`
CHUNK = 2**20


@dataclass
class BandedEstimate(Estimate):
    """An :class:`Estimate` integrated in bands: ``dof`` may be None with its summary kept in ``dof_summary``
    (min, median and max over the photosites with a finite dof and std_error > 0, or None where there are
    none); ``rmse`` is sqrt of the mean of std_error² (the float64 errors, before any float32 rounding;
    None where every std_error is NaN)."""

    dof_summary: dict[str, float] | None = None
    rmse: float | None = None


class SquareMean:
    """sqrt(mean of x²) over the non-NaN values of the arrays added, in order: x² (in float64) summed by numpy
    in chunks of :data:`CHUNK` values, the chunk sums added in order, divided by the count of non-NaN values.
    For fewer than :data:`CHUNK` values this is ``sqrt(np.nanmean(x * x))`` of float64 x exactly."""

    def __init__(self) -> None:
        self._buf = np.empty(0)
        self._fill = 0
        self._total = np.float64(0.0)
        self._count = 0

    def add(self, x: np.ndarray) -> None:
        flat = np.asarray(x).reshape(-1)
        pos = 0
        while pos < flat.size:
            if self._buf.size == 0:
                self._buf = np.empty(CHUNK)
            take = min(CHUNK - self._fill, flat.size - pos)
            dst = self._buf[self._fill : self._fill + take]
            dst[...] = flat[pos : pos + take]  # float64 before squaring
            np.multiply(dst, dst, out=dst)
            self._fill += take
            pos += take
            if self._fill == CHUNK:
                self._flush()

    def _flush(self) -> None:
        part = self._buf[: self._fill]
        nan = np.isnan(part)
        self._count += int(part.size - np.count_nonzero(nan))
        np.copyto(part, 0.0, where=nan)
        self._total = self._total + np.add.reduce(part)  # squares are ≥ 0: 0.0 + s is s
        self._fill = 0

    def value(self) -> float | None:
        """The root mean square, or None where there are no values or all are NaN."""
        if self._fill:
            self._flush()
        if self._count == 0:
            return None
        return float(np.sqrt(self._total / np.intp(self._count)))


def rms(x: np.ndarray) -> float | None:
    """:class:`SquareMean` of one array."""
    acc = SquareMean()
    acc.add(x)
    return acc.value()


class _BandSum(GridNeighbourSum):
    """A grid's neighbour sum restricted to the row blocks of rows r0 … r1 − 1, on an array of the photosites
    from ``offset`` on: the same blocks, halos and sums as the whole grid's."""

    def __init__(self, base: GridNeighbourSum, r0: int, r1: int, offset: int) -> None:
        super().__init__(base.rows, base.columns, (base.pr, base.pc), base.radius, base.block_rows)
        self.r0, self.r1, self.offset = r0, r1, offset

    def blocks(self, count: int) -> Iterator[tuple[slice, slice, NeighbourSum]]:
        h = self.radius * self.pr
        for r0 in range(self.r0, self.r1, self.block_rows):
            r1 = min(self.rows, r0 + self.block_rows)
            h0, h1 = max(0, r0 - h), min(self.rows, r1 + h)
            halo = slice(h0 * self.columns - self.offset, h1 * self.columns - self.offset)
            inner = slice((r0 - h0) * self.columns, (r1 - h0) * self.columns)
            yield halo, inner, self._local(h0)


def _summary(d: np.ndarray, valid: int, lo: float, hi: float) -> dict[str, float] | None:
    """min (``lo``), median and max (``hi``) of the ``valid`` values ``d``, the median as ``np.median`` gives
    it; ``d`` is reordered in place."""
    if valid == 0:
        return None
    k = [(valid - 1) // 2, valid // 2]
    d.partition(sorted(set(k)))
    mid = np.array([d[k[0]], d[k[1]]]) if valid % 2 == 0 else d[k[1] : k[1] + 1].copy()
    return {"min": lo, "median": float(np.mean(mid)), "max": hi}


def integrate_plan_area_banded(
    scene: object,
    photosites: Any,
    optics: object,
    responses: Any,
    plan: ImagingPlan,
    sampler: Sampler,
    samples_per_photosite: int,
    replicates: int,
    seed: int,
    *,
    output_matrix: np.ndarray | None = None,
    channels: int = 1,
    neighbour_sum: NeighbourSum | None = None,
    workers: int = 2,
    dtype: Any = np.float64,
    band_photosites: int | None = None,
    shutter: Any = None,
    check: Any = None,
) -> BandedEstimate | None:
    """:func:`service.engine.kernels.integrate_plan_area` in bands of rows, with ``mean`` and ``std_error`` in
    ``dtype`` (float64 or float32: the float64 values rounded once); ``dof`` kept (float64) only for float64
    outputs; ``band_photosites`` (default :data:`BAND_PHOTOSITES`) sets the band height.  None where the
    kernel does not apply.  ``shutter`` and ``check`` as for :func:`service.engine.kernels.area_moments_plan`."""
    if not plan_applies(plan, optics, output_matrix, channels):
        return None
    if neighbour_sum is not None and type(neighbour_sum) is not GridNeighbourSum:
        return None
    n, R = int(samples_per_photosite), int(replicates)
    m = n // max(1, R)
    rows, cols, count = int(photosites.rows), int(photosites.columns), int(photosites.count)
    step = 64 if neighbour_sum is None else neighbour_sum.block_rows
    halo = 0 if neighbour_sum is None else neighbour_sum.radius * neighbour_sum.pr
    per = BAND_PHOTOSITES if band_photosites is None else int(band_photosites)
    band_rows = max(step, (max(1, per // max(1, cols)) // step) * step)
    dtype = np.dtype(dtype)
    mean_out = np.empty(count, dtype=dtype)
    se_out = np.empty(count, dtype=dtype)
    dof_out = np.empty(count)
    keep_dof = dtype == np.float64
    acc = SquareMean()
    valid, lo, hi = 0, np.inf, -np.inf
    for r0 in range(0, rows, band_rows):
        r1 = min(rows, r0 + band_rows)
        h0, h1 = max(0, r0 - halo), min(rows, r1 + halo)
        start = (h0 * cols) // BLOCK * BLOCK
        stop = min(count, -(-(h1 * cols) // BLOCK) * BLOCK)
        mom = area_moments_plan(
            scene, photosites, optics, responses, plan, sampler, n, R, seed,
            first=start, stop=stop, shutter=shutter, workers=workers, check=check,
        )  # fmt: skip
        if mom is None:  # not for the kernel, or it is still loading: the caller takes the numpy path
            return None
        mean_b, m2_b, ssw_b, spare = mom["dmean"], mom["m2"], mom["ssw"], mom["shift"]
        assert mean_b is not None and m2_b is not None and spare is not None
        mean_b += spare
        k = np.broadcast_to(np.int64(R), (stop - start,))
        ns = None if neighbour_sum is None else _BandSum(neighbour_sum, r0, r1, start)
        # the error model's row blocks on ``workers`` threads up to ERROR_THREADS_MAX_PHOTOSITES, one above: a
        # second thread's block temporaries (~90 MiB at 8192 columns) would cost the 8192² memory bound its margin
        threads = workers if count <= ERROR_THREADS_MAX_PHOTOSITES else 1
        mean_b, se_b, dof_b = pooled_error(mean_b, m2_b, ssw_b, k, m, ns, out=spare, workers=threads)
        del m2_b, ssw_b
        loc = slice(r0 * cols - start, r1 * cols - start)
        dst = slice(r0 * cols, r1 * cols)
        mean_out[dst] = mean_b[loc]
        se_out[dst] = se_b[loc]
        acc.add(se_b[loc])
        d = dof_b[loc]
        if keep_dof:
            dof_out[dst] = d
        else:
            ok = np.isfinite(d) & (se_b[loc] > 0)
            nv = int(np.count_nonzero(ok))
            if nv:  # packed at the front: pages never written are never resident
                dof_out[valid : valid + nv] = d[ok]
                lo = min(lo, float(dof_out[valid : valid + nv].min()))
                hi = max(hi, float(dof_out[valid : valid + nv].max()))
                valid += nv
        del mean_b, se_b, dof_b, spare
    used = np.broadcast_to(np.int64(n), (count,))
    out = BandedEstimate(
        mean=mean_out, std_error=se_out, samples_per_photosite=n, replicates=R, samples_used=used,
        dof=dof_out if keep_dof else None, rmse=acc.value() if neighbour_sum is not None else None,
    )  # fmt: skip
    if not keep_dof:
        out.dof_summary = _summary(dof_out[:valid], valid, lo, hi)
        del dof_out
    return out
