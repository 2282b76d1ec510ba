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
