"""The slanted-edge spatial frequency response (e-SFR) of ISO 12233: edge location per row, a straight-line fit,
pixels projected onto the edge normal and binned at 1/4 pixel (the edge spread function, ESF), its derivative
(the line spread function, LSF) under a Hamming window, and the modulus of its Fourier transform (the MTF).

Two corrections are applied to the MTF, both closed forms of this estimator's own filters: the central
difference over ±Δ (transfer sin(2πfΔ)/(2πfΔ)) and the binning of the projected samples into bins of width Δ
(transfer sinc(fΔ)), Δ = 1/oversampling pixel.  Frequencies are in cycles per pixel along the edge normal
(Nyquist 0.5) and, given the pitch, in cycles/mm on the sensor.

References
----------
International Organization for Standardization (2017). *ISO 12233:2017 Photography — Electronic still picture
imaging — Resolution and spatial frequency responses*, Annex D (e-SFR).
Burns, P. D. (2000). Slanted-edge MTF for digital camera and scanner analysis. *Proc. IS&T PICS Conference*,
135–138.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from service.engine.errors import InputError

__all__ = ["EdgeSFR", "box_pixel_mtf", "defocus_disk_mtf", "slanted_edge_sfr"]


@dataclass
class EdgeSFR:
    """An e-SFR measurement: ESF and LSF on the 1/oversampling-pixel grid (distance in pixels along the edge
    normal), the MTF against frequency (cycles per pixel), MTF50 and MTF at Nyquist, the edge fit."""

    distance_px: np.ndarray
    esf: np.ndarray
    lsf: np.ndarray
    frequencies_cy_px: np.ndarray
    mtf: np.ndarray
    mtf50_cy_px: float | None
    mtf_nyquist: float
    edge_angle_deg: float
    orientation: str
    pitch_m: float | None
    notes: list[str] = field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        mm = None if self.pitch_m is None else 1.0 / (self.pitch_m * 1e3)  # cycles/mm per cycle/pixel
        return {
            "mtf50_cycles_per_pixel": self.mtf50_cy_px,
            "mtf50_cycles_per_mm": None if (mm is None or self.mtf50_cy_px is None) else self.mtf50_cy_px * mm,
            "mtf_at_nyquist": self.mtf_nyquist,
            "edge_angle_deg": self.edge_angle_deg,
            "orientation": self.orientation,
            "pitch_m": self.pitch_m,
        }


def box_pixel_mtf(f_cy_px: np.ndarray, aperture_fraction: float = 1.0, angle_deg: float = 0.0) -> np.ndarray:
    """|MTF| of a square box aperture of side ``aperture_fraction`` pitches, along a direction ``angle_deg``
    from the x axis: |sinc(a f cos θ) · sinc(a f sin θ)| (numpy's normalised sinc), f in cycles per pixel."""
    t = math.radians(angle_deg)
    f = np.asarray(f_cy_px, dtype=np.float64) * aperture_fraction
    return np.abs(np.sinc(f * math.cos(t)) * np.sinc(f * math.sin(t)))


def defocus_disk_mtf(f_cy_px: np.ndarray, blur_diameter_px: float) -> np.ndarray:
    """MTF of a uniform disk blur (geometric defocus) of diameter ``blur_diameter_px`` pixels: 2 J₁(πcf)/(πcf)
    (signed; the modulus is what an e-SFR measures)."""
    from scipy.special import j1  # noqa: PLC0415  (scipy.special only for this closed form)

    x = np.pi * blur_diameter_px * np.asarray(f_cy_px, dtype=np.float64)
    out = np.ones_like(x)
    nz = np.abs(x) > 1e-12
    out[nz] = 2.0 * j1(x[nz]) / x[nz]
    return out


def _centroids(img: np.ndarray) -> np.ndarray:
    """Per row: the centroid (pixels, column coordinate) of |d/dx| under a Hamming window around its peak."""
    d = np.abs(np.diff(img, axis=1))  # between columns j and j+1: position j + 0.5
    rows, n = d.shape
    out = np.empty(rows)
    x = np.arange(n) + 0.5
    half = max(4, n // 4)
    for r in range(rows):
        c0 = int(np.argmax(d[r]))
        lo, hi = max(0, c0 - half), min(n, c0 + half + 1)
        w = np.hamming(hi - lo) if hi - lo > 2 else np.ones(hi - lo)
        v = d[r, lo:hi] * w
        s = v.sum()
        out[r] = (v * x[lo:hi]).sum() / s if s > 0 else np.nan
    return out


def slanted_edge_sfr(
    image: Any, pitch_m: float | None = None, oversampling: int = 4, field_name: str = "image"
) -> EdgeSFR:
    """e-SFR of a slanted edge in ``image`` (rows, columns; any linear units).

    The edge may be near vertical or near horizontal (the image is transposed for the latter); it must cross
    the whole image and be tilted by 1°–20° from the nearest axis (ISO 12233 recommends about 5°)."""
    img = np.asarray(image, dtype=np.float64)
    if img.ndim != 2 or min(img.shape) < 8:
        raise InputError(field_name, f"needs a 2-D image of at least 8 × 8 values, got shape {list(img.shape)}")
    if not np.all(np.isfinite(img)):
        raise InputError(field_name, "contains NaN or Inf")
    gx = np.abs(np.diff(img, axis=1)).sum()
    gy = np.abs(np.diff(img, axis=0)).sum()
    if gx == 0 and gy == 0:
        raise InputError(field_name, "is uniform: no edge to measure")
    orientation = "vertical"
    if gy > gx:
        img, orientation = img.T, "horizontal"
    rows, cols = img.shape
    cent = _centroids(img)
    good = np.isfinite(cent)
    if good.sum() < 4:
        raise InputError(field_name, "no edge found in enough rows")
    r_idx = np.arange(rows, dtype=np.float64)
    slope, icpt = np.polyfit(r_idx[good], cent[good], 1)
    angle = math.degrees(math.atan(slope))
    if not 1.0 <= abs(angle) <= 20.0:
        raise InputError(
            field_name, f"edge tilted {abs(angle):.2f}° from the {orientation} axis; the e-SFR needs 1°–20° (about 5°)"
        )
    # perpendicular distance (pixels) of each photosite centre from the edge line x = icpt + slope·row
    cos_t = math.cos(math.atan(slope))
    cc, rr = np.meshgrid(np.arange(cols, dtype=np.float64), r_idx)
    dist = (cc - (icpt + slope * rr)) * cos_t
    delta = 1.0 / oversampling
    # keep the distances every row covers, so each bin averages all rows
    lo = float(np.max(dist[:, 0])) + 1.0
    hi = float(np.min(dist[:, -1])) - 1.0
    if hi - lo < 8.0:
        raise InputError(field_name, "too few columns on each side of the edge (at least 4 pixels each side)")
    nbins = int(math.floor((hi - lo) / delta))
    k = np.floor((dist - lo) / delta).astype(np.int64)
    sel = (k >= 0) & (k < nbins)
    counts = np.bincount(k[sel], minlength=nbins).astype(np.float64)
    sums = np.bincount(k[sel], weights=img[sel], minlength=nbins)
    centres = lo + (np.arange(nbins) + 0.5) * delta
    filled = counts > 0
    notes = []
    if not filled.all():
        notes.append(f"{int((~filled).sum())} empty ESF bins filled by linear interpolation")
    esf = np.interp(centres, centres[filled], sums[filled] / counts[filled])
    lsf = np.zeros_like(esf)
    lsf[1:-1] = (esf[2:] - esf[:-2]) / (2.0 * delta)
    lsf[0], lsf[-1] = lsf[1], lsf[-2]
    if esf[-1] < esf[0]:
        lsf = -lsf
    peak = int(np.argmax(lsf))
    # Hamming window centred on the LSF peak, as wide as the shorter side allows
    half = min(peak, nbins - 1 - peak)
    win = np.zeros(nbins)
    if half >= 2:
        win[peak - half : peak + half + 1] = np.hamming(2 * half + 1)
    else:
        win[:] = 1.0
    lw = lsf * win
    spec = np.abs(np.fft.rfft(lw))
    freqs = np.fft.rfftfreq(nbins, d=delta)
    if spec[0] <= 0:
        raise InputError(field_name, "the edge has no contrast")
    mtf = spec / spec[0]
    x = 2.0 * np.pi * freqs * delta
    corr = np.ones_like(freqs)
    nz = x > 0
    corr[nz] = np.sin(x[nz]) / x[nz]
    corr *= np.sinc(freqs * delta)
    keep = freqs <= 1.0  # up to twice Nyquist, where both corrections stay above 0.57
    freqs, mtf = freqs[keep], mtf[keep] / corr[keep]
    mtf50 = None
    below = np.nonzero(mtf < 0.5)[0]
    if below.size and below[0] > 0:
        i = below[0]
        f0, f1, m0, m1 = freqs[i - 1], freqs[i], mtf[i - 1], mtf[i]
        mtf50 = float(f0 + (m0 - 0.5) * (f1 - f0) / (m0 - m1))
    return EdgeSFR(
        distance_px=centres,
        esf=esf,
        lsf=lsf,
        frequencies_cy_px=freqs,
        mtf=mtf,
        mtf50_cy_px=mtf50,
        mtf_nyquist=float(np.interp(0.5, freqs, mtf)),
        edge_angle_deg=angle,
        orientation=orientation,
        pitch_m=pitch_m,
        notes=notes,
    )
