"""Independent exact references used by several tests (not imported by the engine)."""

import math

import numpy as np
from scipy.constants import c, h
from scipy.special import fresnel


def fresnel_box_mean_sin(k, x0, x1, y0, y1):
    """Mean of sin(k(x² + y²)) over boxes, from scipy.special.fresnel (A&S 7.3)."""
    a = math.sqrt(2 * k / math.pi)
    S1x, C1x = fresnel(np.asarray(x1) * a)
    S0x, C0x = fresnel(np.asarray(x0) * a)
    S1y, C1y = fresnel(np.asarray(y1) * a)
    S0y, C0y = fresnel(np.asarray(y0) * a)
    cx, sx = C1x - C0x, S1x - S0x
    cy, sy = C1y - C0y, S1y - S0y
    return (cx * sy + sx * cy) * math.pi / (2 * k) / ((x1 - x0) * (y1 - y0))


def pixel_boxes(rows, columns, pitch, side=None):
    """Pixel aperture boxes (x0, x1, y0, y1), row 0 at the top, centred grid."""
    side = pitch if side is None else side
    r, col = np.divmod(np.arange(rows * columns), columns)
    xc = (col - (columns - 1) / 2) * pitch
    yc = ((rows - 1) / 2 - r) * pitch
    return (xc - side / 2, xc + side / 2, yc - side / 2, yc + side / 2)


def grey_photons(radiance, pitch, fill_factor, f_number, exposure_s, l1_nm, l2_nm):
    """Photons per photosite: L·A·π/(1+4N²)·t·∫λ/(hc)dλ (λ in nm, per-nm radiance)."""
    area = pitch * pitch * fill_factor
    geometry = math.pi / (1 + 4 * f_number**2)
    spectral = (l2_nm**2 - l1_nm**2) / 2 * 1e-9 / (h * c)
    return radiance * area * geometry * exposure_s * spectral


def _clip_polygon_half_plane(poly, nx, ny, c):
    """Sutherland–Hodgman: the part of polygon ``poly`` (list of (x, y)) where nx·x + ny·y − c > 0."""
    out = []
    for i in range(len(poly)):
        p, q = poly[i], poly[(i + 1) % len(poly)]
        fp, fq = nx * p[0] + ny * p[1] - c, nx * q[0] + ny * q[1] - c
        if fp > 0:
            out.append(p)
        if (fp > 0) != (fq > 0):
            t = fp / (fp - fq)
            out.append((p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])))
    return out


def _polygon_area(poly):
    """Shoelace formula."""
    if len(poly) < 3:
        return 0.0
    s = 0.0
    for i in range(len(poly)):
        (x0, y0), (x1, y1) = poly[i], poly[(i + 1) % len(poly)]
        s += x0 * y1 - x1 * y0
    return abs(s) / 2.0


def half_plane_box_fraction(nx, ny, cx, cy, x0, x1, y0, y1):
    """Fraction of each box [x0, x1] × [y0, y1] where (x − cx)·nx + (y − cy)·ny > 0, by clipping the box
    polygon against the half plane (independent of the engine's closed-form ramp average)."""
    c = nx * cx + ny * cy
    out = np.empty(np.shape(x0))
    for i, (a0, a1, b0, b1) in enumerate(zip(np.ravel(x0), np.ravel(x1), np.ravel(y0), np.ravel(y1), strict=True)):
        box = [(a0, b0), (a1, b0), (a1, b1), (a0, b1)]
        out.flat[i] = _polygon_area(_clip_polygon_half_plane(box, nx, ny, c)) / ((a1 - a0) * (b1 - b0))
    out[np.abs(out) < 1e-12] = 0.0  # shoelace rounding of a box wholly on one side
    out[np.abs(out - 1.0) < 1e-12] = 1.0
    return out


def checkerboard_box_mean(square, low, high, x0, x1, y0, y1, phase=(0.0, 0.0)):
    """Mean of a checkerboard (square [phase + (i, j)·square] bright where i + j is even) over boxes, by
    summing the exact overlap areas of every square the box touches (independent of the engine's square-wave
    integral)."""
    out = np.empty(np.shape(x0))
    for k, (a0, a1, b0, b1) in enumerate(zip(np.ravel(x0), np.ravel(x1), np.ravel(y0), np.ravel(y1), strict=True)):
        bright = 0.0
        for i in range(math.floor((a0 - phase[0]) / square), math.floor((a1 - phase[0]) / square) + 1):
            ox = min(a1, phase[0] + (i + 1) * square) - max(a0, phase[0] + i * square)
            if ox <= 0:
                continue
            for j in range(math.floor((b0 - phase[1]) / square), math.floor((b1 - phase[1]) / square) + 1):
                oy = min(b1, phase[1] + (j + 1) * square) - max(b0, phase[1] + j * square)
                if oy > 0 and (i + j) % 2 == 0:
                    bright += ox * oy
        f = bright / ((a1 - a0) * (b1 - b0))
        out.flat[k] = low + (high - low) * f
    return out
