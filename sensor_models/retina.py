"""Retina: hexagonal cone mosaics that sample the retinal image the way the eye does.

Positions are metres on the retina (origin at the fovea's centre, x right = temporal
visual field to the right as the subject sees it, y up), cones are L, M or S, each with
a Gaussian or disk aperture whose diameter is 0.7 × the local cone spacing (the inner
segment aperture ISETBio assumes: Cottaris et al. 2019).

Density: the mean of Curcio et al. 1990's four meridians (J Comp Neurol 292:497, the
public PRtopo data), peak 197,000 cones/mm², interpolated log-linearly in eccentricity.
Degrees ↔ mm: Watson 2014 (J Vision 14(7):15) Eq. A5, r_mm = 0.268 d + 3.427e−4 d²
− 8.3309e−6 d³ (d in degrees).

Lattice: locally hexagonal at the local spacing s(r) = sqrt(2/(√3 D(r))) at every eccentricity.  The
field's eccentricity range is cut into annuli over which q(r) = π r² D(r)/N(r) (N: cones within r) is
nearly constant; in each a perfect hexagonal lattice is mapped by the conformal power map w = z^(1/q)
(conformal maps keep angles, so the image stays locally hexagonal, with a spacing that grows as a power
of eccentricity), then radially corrected so that the cone count within every radius is Curcio's
∫D(r)2πr dr exactly; the correction's anisotropy is the small variation of q within the annulus.  The
annulus rims are the grain boundaries; cones closer than 0.6 s there are removed and a few repulsive
spring passes even them out.  Measured without jitter (tests/test_retina.py): median nearest-neighbour
distance within 1 % of s and bond-orientational order |ψ6| 0.93–1.0 from the fovea to 20° (the former
radially warped uniform lattice was locally anisotropic: median NN 8–10 % short, |ψ6| 0.35–0.66).  A
curved mosaic cannot be a single perfect lattice (its disclinations carry the metric's curvature:
Bowick & Giomi 2009); here they sit on the annulus rims and at the foveal centre, much as real mosaics
are hexagonal domains separated by dislocations (Curcio & Sloan 1992).  Then the positions are jittered
by a fraction of s(r) that grows from ``jitter_fovea`` to ``jitter_periphery`` with eccentricity and
relaxed once more (positional disorder that keeps a minimum distance, so the periphery becomes
Poisson-disk-like: Yellott 1983).

Cone sensitivities are the Stockman & Sharpe (2000) fundamentals (or their components), the eye's
blur Westheimer's (1986) point spread, fixational drift a random walk with the diffusion constant of
Kuang et al. (2012).

References
----------
Curcio, C. A., Sloan, K. R., Kalina, R. E. & Hendrickson, A. E. (1990). Human photoreceptor topography.
*Journal of Comparative Neurology*, 292(4), 497–523. https://doi.org/10.1002/cne.902920402

Watson, A. B. (2014). A formula for human retinal ganglion cell receptive field density as a function of
visual field location. *Journal of Vision*, 14(7):15, 1–17. https://doi.org/10.1167/14.7.15

Curcio, C. A. & Sloan, K. R. (1992). Packing geometry of human cone photoreceptors: variation with
eccentricity and evidence for local anisotropy. *Visual Neuroscience*, 9(2), 169–180.
https://doi.org/10.1017/S0952523800009639

Bowick, M. J. & Giomi, L. (2009). Two-dimensional matter: order, curvature and defects. *Advances in
Physics*, 58(5), 449–563. https://doi.org/10.1080/00018730903043166

Yellott, J. I. (1983). Spectral consequences of photoreceptor sampling in the rhesus retina. *Science*,
221(4608), 382–385. https://doi.org/10.1126/science.6867716

Stockman, A. & Sharpe, L. T. (2000). The spectral sensitivities of the middle- and long-wavelength-
sensitive cones derived from measurements in observers of known genotype. *Vision Research*, 40(13),
1711–1737. https://doi.org/10.1016/S0042-6989(00)00021-3

Westheimer, G. (1986). The eye as an optical instrument. In K. R. Boff, L. Kaufman & J. P. Thomas (Eds.),
*Handbook of Perception and Human Performance*, Vol. 1, ch. 4. Wiley.

Kuang, X., Poletti, M., Victor, J. D. & Rucci, M. (2012). Temporal encoding of spatial information
during active visual fixation. *Current Biology*, 22(6), 510–514. https://doi.org/10.1016/j.cub.2012.01.050

Cottaris, N. P., Jiang, H., Ding, X., Wandell, B. A. & Brainard, D. H. (2019). A computational-observer
model of spatial contrast sensitivity: effects of wave-front-based optics, cone-mosaic structure, and
inference engine. *Journal of Vision*, 19(4):8, 1–27. https://doi.org/10.1167/19.4.8 (ISETBio).

Dartnall, H. J. A. (1972). Photosensitivity. In H. J. A. Dartnall (Ed.), *Photochemistry of Vision*,
Handbook of Sensory Physiology VII/1, 122–145. Springer.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from service.engine.analysis import Spectrum as PowerSpectrum
from service.engine.analysis import power_spectrum
from service.engine.limits import Limits
from service.engine.photosites import DiskAperture, GaussianAperture, PointPhotosites
from service.engine.protocols import Aperture, Scene
from service.engine.scenes import SceneWrapper
from service.engine.spectra import Spectrum, cmfs

__all__ = [
    "CURCIO_DENSITY_MM2",
    "CURCIO_ECC_MM",
    "ECC_BANDS_DEG",
    "ISOMERIZATION_EFFICIENCY",
    "MAX_ECC_DEG",
    "MIN_FIELD_DEG",
    "PEAK_OPTICAL_DENSITY",
    "ConeMosaic",
    "EyeMovementScene",
    "EyePath",
    "PigmentComponents",
    "Retina",
    "WestheimerPSF",
    "cone_density_mm2",
    "cone_quantal_efficiencies",
    "deg_to_mm",
    "expected_cone_count",
    "generate_mosaic",
    "hex_spacing_mm",
    "mm_to_deg",
    "mosaic_power_spectrum",
]

# Curcio et al. 1990, mean of the nasal, temporal, superior and inferior meridians (cones/mm²)
CURCIO_ECC_MM = np.array(
    [
        0.0,
        0.05,
        0.1,
        0.15,
        0.2,
        0.3,
        0.4,
        0.5,
        0.6,
        0.7,
        0.8,
        0.9,
        1.0,
        2.0,
        3.0,
        4.0,
        5.0,
        6.0,
        7.0,
        8.0,
        9.0,
        10.0,
        12.0,
        14.0,
        16.0,
        18.0,
    ]
)
CURCIO_DENSITY_MM2 = np.array(
    [
        197000,
        150750,
        112500,
        90250,
        71750,
        52250,
        40750,
        33750,
        29250,
        25000,
        21750,
        20000,
        18750,
        11125,
        8225,
        6367,
        5900,
        5425,
        5150,
        4900,
        4675,
        4450,
        4125,
        3975,
        3900,
        4000,
    ],
    dtype=np.float64,
)

MAX_ECC_DEG = 40.0
MIN_FIELD_DEG = 0.02  # ≈ 5 µm on the retina: about two foveal cone spacings


def deg_to_mm(d: npt.ArrayLike) -> np.ndarray:
    """Retinal eccentricity (mm) of a visual eccentricity d (degrees); Watson 2014 Eq. A5."""
    dd = np.asarray(d, dtype=np.float64)
    mm: np.ndarray = 0.268 * dd + 3.427e-4 * dd**2 - 8.3309e-6 * dd**3
    return mm


def mm_to_deg(r_mm: npt.ArrayLike) -> np.ndarray:
    """Inverse of :func:`deg_to_mm` (Newton iterations; monotone on 0–40°)."""
    r = np.asarray(r_mm, dtype=np.float64)
    d = r / 0.268
    for _ in range(8):
        f = deg_to_mm(d) - r
        df = 0.268 + 2 * 3.427e-4 * d - 3 * 8.3309e-6 * d**2
        d = d - f / df
    return d


def cone_density_mm2(ecc_mm: npt.ArrayLike) -> np.ndarray:
    """Cone density (cones/mm²) at retinal eccentricity ``ecc_mm`` (Curcio et al. 1990, log-linear)."""
    r = np.clip(np.abs(np.asarray(ecc_mm, dtype=np.float64)), 0.0, CURCIO_ECC_MM[-1])
    result: np.ndarray = np.exp(np.interp(r, CURCIO_ECC_MM, np.log(CURCIO_DENSITY_MM2)))
    return result


def hex_spacing_mm(density_mm2: npt.ArrayLike) -> np.ndarray:
    """Centre-to-centre spacing (mm) of a hexagonal lattice of the given density: sqrt(2/(√3 D))."""
    return np.sqrt(2.0 / (math.sqrt(3.0) * np.asarray(density_mm2, dtype=np.float64)))


class _RadialCount:
    """N(r) = ∫₀ʳ D(s) 2πs ds (cones within radius r, mm) on a fine table, and its inverse."""

    def __init__(self, r_max_mm: float) -> None:
        self.r = np.linspace(0.0, r_max_mm, 40001)
        integrand = cone_density_mm2(self.r) * 2 * math.pi * self.r
        self.n = np.concatenate([[0.0], np.cumsum(0.5 * (integrand[1:] + integrand[:-1]) * np.diff(self.r))])

    def count(self, r: float) -> float:
        """Cones within radius r (mm)."""
        n: float = np.interp(r, self.r, self.n)
        return n

    def radius(self, n: np.ndarray) -> np.ndarray:
        """Radius (mm) within which n cones lie."""
        rad: np.ndarray = np.interp(n, self.n, self.r)
        return rad


@dataclass
class ConeMosaic:
    """A generated cone mosaic.

    Attributes
    ----------
    x_m, y_m : ndarray (n,)
        Cone positions on the retina, metres from the foveal centre.
    types : ndarray (n,) int
        0 = L, 1 = M, 2 = S.
    aperture_diameter_m : ndarray (n,)
        0.7 × local spacing, metres.
    spacing_m : ndarray (n,)
        Local hexagonal spacing s(r) the lattice was built for, metres.
    """

    x_m: np.ndarray
    y_m: np.ndarray
    types: np.ndarray
    aperture_diameter_m: np.ndarray
    spacing_m: np.ndarray
    params: dict[str, Any] = field(default_factory=dict)

    TYPE_NAMES = ("L", "M", "S")

    @property
    def count(self) -> int:
        """Number of cones."""
        return int(self.x_m.size)

    def eccentricity_mm(self) -> np.ndarray:
        """Distance of each cone from the foveal centre, mm."""
        ecc: np.ndarray = np.hypot(self.x_m, self.y_m) * 1e3
        return ecc


def expected_cone_count(center_ecc_deg: Sequence[float], field_deg: Sequence[float]) -> float:
    """Cones in a field (for limits, before generation): density integrated over the field (mm²)."""
    (cx, cy), (w, h) = center_ecc_deg, field_deg
    xs = np.linspace(cx - w / 2, cx + w / 2, 41)
    ys = np.linspace(cy - h / 2, cy + h / 2, 41)
    X, Y = np.meshgrid(xs, ys)
    d = np.hypot(X, Y)
    r = deg_to_mm(d)
    # local mm per degree (radial derivative) for the area element
    mmpd = 0.268 + 2 * 3.427e-4 * d - 3 * 8.3309e-6 * d**2
    return float(np.mean(cone_density_mm2(r) * mmpd**2) * w * h)


def generate_mosaic(
    center_ecc_deg: Sequence[float] = (0.0, 0.0),
    field_deg: Sequence[float] = (1.0, 1.0),
    *,
    seed: int = 0,
    jitter_fovea: float = 0.03,
    jitter_periphery: float = 0.25,
    jitter_transition_mm: float = 0.3,
    relax_iterations: int = 3,
    lm_ratio: float = 2.0,
    s_fraction: float = 0.07,
    s_free_diameter_deg: float = 0.3,
    aperture_ratio: float = 0.7,
) -> ConeMosaic:
    """Generate a cone mosaic covering a field (degrees of visual angle) centred at an eccentricity.

    Parameters
    ----------
    center_ecc_deg : (x, y) degrees
    field_deg : (width, height) degrees
    seed : int
    jitter_fovea, jitter_periphery : float
        Positional jitter (fraction of local spacing, Gaussian σ) at the fovea and beyond
        ``jitter_transition_mm`` (smoothly in between).
    relax_iterations : int
        Spring-relaxation passes toward the local hexagonal spacing.
    lm_ratio : float
        L:M ratio (ISETBio's default 0.6:0.3 = 2).
    s_fraction : float
        Fraction of S cones outside the S-free zone (about 7 %, ISETBio).
    s_free_diameter_deg : float
        Diameter of the central S-cone-free zone (about 0.3°).
    aperture_ratio : float
        Aperture diameter / local spacing (0.7).
    """
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0xC0E5]))
    (cx, cy), (w, h) = center_ecc_deg, field_deg
    # field in mm (each corner mapped radially); margins of two spacings are cropped at the end
    corners_deg = np.array([[cx - w / 2, cy - h / 2], [cx + w / 2, cy + h / 2]])
    x0d, x1d = corners_deg[:, 0]
    y0d, y1d = corners_deg[:, 1]
    # bounding box in mm: map a dense boundary of the field
    t = np.linspace(0, 1, 101)
    bx = np.concatenate([x0d + (x1d - x0d) * t, np.full_like(t, x1d), x1d - (x1d - x0d) * t, np.full_like(t, x0d)])
    by = np.concatenate([np.full_like(t, y0d), y0d + (y1d - y0d) * t, np.full_like(t, y1d), y1d - (y1d - y0d) * t])
    bd = np.hypot(bx, by)
    scale = np.where(bd > 0, deg_to_mm(bd) / np.maximum(bd, 1e-300), 0.268)
    bxm, bym = bx * scale, by * scale
    rmin_mm = 0.0 if (x0d <= 0 <= x1d and y0d <= 0 <= y1d) else float(np.min(np.hypot(bxm, bym)))
    rmax_mm = float(np.max(np.hypot(bxm, bym)))
    counter = _RadialCount(rmax_mm * 1.05 + 0.05)
    s0 = float(hex_spacing_mm(cone_density_mm2(0.0)))
    ang = np.arctan2(bym, bxm)
    if rmin_mm == 0.0:
        theta_c, half = 0.0, math.pi
    else:
        theta_c = math.atan2(float(np.mean(np.sin(ang))), float(np.mean(np.cos(ang))))
        half = min(math.pi, float(np.max(np.abs(np.angle(np.exp(1j * (ang - theta_c)))))) + 0.05)
    s_in = float(hex_spacing_mm(cone_density_mm2(rmin_mm)))
    s_out = float(hex_spacing_mm(cone_density_mm2(rmax_mm)))
    r_lo, r_hi = max(0.0, rmin_mm - 12 * s_in), rmax_mm + 12 * s_out
    xs, ys = [], []
    phase = (float(rng.random()), float(rng.random()), float(rng.random()) * math.pi / 3.0)  # lattice offset, angle
    for ra, rb, q in _annuli(counter, r_lo, r_hi):
        xa, ya = _conformal_annulus(counter, ra, rb, q, theta_c, half, phase)
        xs.append(xa)
        ys.append(ya)
    x, y = _drop_close(np.concatenate(xs), np.concatenate(ys))

    # crop to the field with a margin, relax, jitter, relax, crop exactly
    def in_field(x: np.ndarray, y: np.ndarray, margin_mm: float) -> np.ndarray:
        dd = mm_to_deg(np.hypot(x, y))
        rr = np.hypot(x, y)
        with np.errstate(invalid="ignore", divide="ignore"):
            k = np.where(rr > 0, dd / rr, 1 / 0.268)
        xd, yd = x * k, y * k
        md = margin_mm / 0.268
        result: np.ndarray = (xd >= x0d - md) & (xd <= x1d + md) & (yd >= y0d - md) & (yd <= y1d + md)
        return result

    sel = in_field(x, y, 12 * s0)
    x, y = x[sel], y[sel]
    x, y = _relax(x, y, relax_iterations)
    ecc = np.hypot(x, y)
    s_local = hex_spacing_mm(cone_density_mm2(ecc))
    ramp = np.clip(ecc / jitter_transition_mm, 0.0, 1.0)
    ramp = ramp * ramp * (3 - 2 * ramp)
    jit = jitter_fovea + (jitter_periphery - jitter_fovea) * ramp
    x = x + rng.normal(0.0, 1.0, x.shape) * jit * s_local
    y = y + rng.normal(0.0, 1.0, y.shape) * jit * s_local
    if jitter_periphery > 0 or jitter_fovea > 0:
        x, y = _relax(x, y, 1)
    sel = in_field(x, y, 0.0)
    x, y = x[sel], y[sel]
    ecc = np.hypot(x, y)
    s_local = hex_spacing_mm(cone_density_mm2(ecc))
    types = _assign_types(x, y, s_local, rng, lm_ratio, s_fraction, float(deg_to_mm(s_free_diameter_deg / 2)))
    return ConeMosaic(
        x_m=x * 1e-3,
        y_m=y * 1e-3,
        types=types,
        aperture_diameter_m=aperture_ratio * s_local * 1e-3,
        spacing_m=s_local * 1e-3,
        params=dict(
            center_ecc_deg=list(center_ecc_deg),
            field_deg=list(field_deg),
            seed=seed,
            jitter_fovea=jitter_fovea,
            jitter_periphery=jitter_periphery,
            lm_ratio=lm_ratio,
            s_fraction=s_fraction,
            s_free_diameter_deg=s_free_diameter_deg,
            aperture_ratio=aperture_ratio,
        ),
    )


def _annuli(
    counter: _RadialCount, r0_mm: float, r1_mm: float, tol: float = 0.04, min_rows: float = 8.0
) -> list[tuple[float, float, float]]:
    """Annuli [r_a, r_b) of nearly constant q(r) = π r² D(r) / N(r), each with its mean q.

    q is the exponent that makes a power map locally isotropic (see :func:`_conformal_annulus`): q = 1
    where the density is flat (the foveal centre), about 0.7–0.8 from 1° outwards.  A new annulus
    starts where ln q has moved by more than ``tol`` (so the residual anisotropy stays within about ±tol/2)
    and the current one is at least ``min_rows`` local spacings wide (its rim is a grain boundary).
    """
    r = np.linspace(r0_mm, r1_mm, 2001)
    n = np.interp(r, counter.r, counter.n)
    with np.errstate(invalid="ignore", divide="ignore"):
        q = np.where(n > 0, math.pi * r * r * cone_density_mm2(r) / np.maximum(n, 1e-300), 1.0)
    lq = np.log(np.clip(q, 0.2, 1.0))
    edges, first = [float(r[0])], 0
    for i in range(1, r.size):
        if abs(lq[i] - lq[first]) > tol and r[i] - edges[-1] > min_rows * float(hex_spacing_mm(cone_density_mm2(r[i]))):
            edges.append(float(r[i]))
            first = i
    edges.append(float(r[-1]) + 1e-9)
    out = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        inside = (r >= a) & (r <= b)
        out.append((a, b, float(np.exp(np.mean(lq[inside])))))
    return out


def _conformal_annulus(
    counter: _RadialCount,
    ra_mm: float,
    rb_mm: float,
    q: float,
    theta_c: float,
    half: float,
    phase: tuple[float, float, float],
) -> tuple[np.ndarray, np.ndarray]:
    """Cones of the annulus [ra, rb) (mm) within ±``half`` rad of the direction ``theta_c``.

    A perfect hexagonal lattice in an auxiliary plane z (spacing σ; ``phase``: its offset in units of the
    lattice vectors and its orientation, rad, the same for every annulus) is
    mapped conformally by the power map w = z^γ, γ = 1/q: conformal maps keep angles, so the image is
    locally a perfect hexagonal lattice whose spacing σγ|w|^{1−q} grows as a power of eccentricity (the
    power and exponential maps are the only radially symmetric conformal maps whose scale varies;
    their one disclination sits at the origin, outside the annulus, or at the fovea where q = 1 and the
    map is the identity).  A radial correction r ↦ N⁻¹(N₀(r)) — N₀ the cone count within r of the power
    map, N that of Curcio's density — then makes the count within every radius exact; with q matched to
    the annulus its anisotropy is the small variation of q across the annulus (see :func:`_annuli`).
    """
    beta = 1.0 - q
    gamma = 1.0 / q
    rm = 0.5 * (ra_mm + rb_mm)
    s_m = float(hex_spacing_mm(cone_density_mm2(rm)))
    sigma = s_m / (gamma * rm**beta) if rm > 0 else s_m
    margin = 3.0 * float(hex_spacing_mm(cone_density_mm2(rb_mm)))
    rho0 = max(0.0, ra_mm - margin) ** q
    rho1 = (rb_mm + margin) ** q
    if half >= math.pi:
        ph = math.pi / gamma
    else:
        ph = min(math.pi / gamma, half / gamma + 3.0 * sigma / max(rho0, 1e-12))
    # lattice over a disc around the z-region's bounding box centre
    xmin = rho1 * math.cos(ph) if ph < math.pi / 2 else (-rho1 if ph >= math.pi else rho1 * math.cos(ph))
    xmin = min(xmin, rho0 * math.cos(ph))
    ymax = rho1 if ph >= math.pi / 2 else rho1 * math.sin(ph)
    cxb = 0.5 * (xmin + rho1)
    radius = math.hypot(rho1 - cxb, ymax) + 2.0 * sigma
    hy = sigma * math.sqrt(3.0) / 2.0
    nj, ni = int(radius / hy) + 2, int(radius / sigma) + 2
    j, i = np.mgrid[-nj : nj + 1, -ni : ni + 1]
    off, rot = phase[:2], phase[2]
    u = ((i + 0.5 * (j % 2) + off[0]) * sigma).ravel()
    v = ((j + off[1]) * hy).ravel()
    c, s = math.cos(rot), math.sin(rot)
    zx = cxb + c * u - s * v
    zy = s * u + c * v
    rho = np.hypot(zx, zy)
    phi = np.arctan2(zy, zx)
    sel = (rho >= rho0) & (rho <= rho1) & (np.abs(phi) <= ph)
    t = rho[sel] ** gamma  # |w|, the power map's radius (mm)
    k = 4.0 * math.pi / (math.sqrt(3.0) * sigma * sigma * gamma * gamma)
    e = 2.0 - 2.0 * beta
    n0 = counter.count(ra_mm) + k * (t**e - ra_mm**e) / e
    r = counter.radius(np.maximum(n0, 0.0))
    a = theta_c + gamma * phi[sel]
    keep = (n0 >= 0.0) & (r >= ra_mm) & (r < rb_mm)
    return (r * np.cos(a))[keep], (r * np.sin(a))[keep]


def _drop_close(x: np.ndarray, y: np.ndarray, fraction: float = 0.6) -> tuple[np.ndarray, np.ndarray]:
    """Remove one cone of every pair closer than ``fraction`` × the local spacing (annulus rims)."""
    s = hex_spacing_mm(cone_density_mm2(np.hypot(x, y)))
    pairs = cKDTree(np.column_stack([x, y])).query_pairs(fraction * float(s.min()), output_type="ndarray")
    if len(pairs):
        d = np.hypot(x[pairs[:, 0]] - x[pairs[:, 1]], y[pairs[:, 0]] - y[pairs[:, 1]])
        keep = np.ones(x.size, dtype=bool)
        keep[pairs[d < fraction * s[pairs[:, 0]], 1]] = False
        x, y = x[keep], y[keep]
    return x, y


def _relax(x: np.ndarray, y: np.ndarray, iterations: int, stiffness: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """Nearest-neighbour spring relaxation toward the local hexagonal spacing (6 neighbours)."""
    for _ in range(iterations):
        pts = np.column_stack([x, y])
        tree = cKDTree(pts)
        dist, nb = tree.query(pts, k=7, workers=2)
        dist, nb = dist[:, 1:], nb[:, 1:]
        target = hex_spacing_mm(cone_density_mm2(np.hypot(x, y)))[:, None]
        with np.errstate(invalid="ignore", divide="ignore"):
            ux = (x[:, None] - x[nb]) / dist
            uy = (y[:, None] - y[nb]) / dist
        push = np.where(dist < target, target - dist, 0.0)  # only repel: keeps the count, evens spacing
        x = x + stiffness * np.nansum(push * ux, axis=1) / 2
        y = y + stiffness * np.nansum(push * uy, axis=1) / 2
    return x, y


def _assign_types(
    x: np.ndarray,
    y: np.ndarray,
    s_local: np.ndarray,
    rng: np.random.Generator,
    lm_ratio: float,
    s_fraction: float,
    s_free_radius_mm: float,
) -> np.ndarray:
    """L/M/S assignment: S cones at least 0.6 × the S sub-lattice spacing apart, none in the S-free zone."""
    n = x.size
    types = np.where(rng.random(n) < lm_ratio / (1.0 + lm_ratio), 0, 1).astype(np.int8)
    if s_fraction <= 0 or n == 0:
        return types
    ecc = np.hypot(x, y)
    eligible = np.nonzero(ecc > s_free_radius_mm)[0]
    if eligible.size == 0:
        return types
    target = int(round(s_fraction * eligible.size))
    # S lattice spacing for the requested fraction; keep S cones apart by 0.8 of it
    min_d = 0.6 * s_local / math.sqrt(max(s_fraction, 1e-6))  # 0.6 × the spacing of a hexagonal S sub-lattice
    order = rng.permutation(eligible)
    cell = float(np.max(min_d[eligible]))
    grid: dict[tuple[int, int], list[int]] = {}
    chosen: list[int] = []
    for i in order:
        if len(chosen) >= target:
            break
        gx, gy = int(math.floor(x[i] / cell)), int(math.floor(y[i] / cell))
        ok = True
        for ddx in (-1, 0, 1):
            for ddy in (-1, 0, 1):
                for j in grid.get((gx + ddx, gy + ddy), ()):
                    if (x[i] - x[j]) ** 2 + (y[i] - y[j]) ** 2 < min_d[i] ** 2:
                        ok = False
                        break
                if not ok:
                    break
            if not ok:
                break
        if ok:
            grid.setdefault((gx, gy), []).append(i)
            chosen.append(i)
    types[np.asarray(chosen, dtype=np.int64)] = 2
    return types


# ---------------------------------------------------------------- spectral sensitivities
ISOMERIZATION_EFFICIENCY = 0.667  # Dartnall 1972: isomerizations per absorbed photon
PEAK_OPTICAL_DENSITY = (0.5, 0.5, 0.4)  # L, M, S photopigment (Stockman & Sharpe 2000)
# eccentricity bands (deg) at which the 2°→10° fundamentals are blended (macular pigment and
# photopigment density fall with eccentricity; the 10° fundamentals stand for ≥ 5°)
ECC_BANDS_DEG = (0.0, 1.0, 3.0, 6.0)


def _fundamentals(name: str) -> list[Spectrum]:
    return cmfs(name)


def cone_quantal_efficiencies(blend: float = 0.0) -> list[Spectrum]:
    """η_c(λ) for L, M, S at the cornea: isomerizations per incident photon (service.engine.spectra.Spectrum).

    Stockman & Sharpe (2000) cone fundamentals (colour-science; energy units, lens and macular
    pigment included) turned into quantal units (÷ λ), peak-normalised, times the peak efficiency
    0.667 × (1 − 10^(−OD)).  ``blend`` ∈ [0, 1] mixes log-linearly from the 2° (0) to the 10° (1)
    fundamentals, which stands for the fall of macular and photopigment density with eccentricity.
    """
    two = _fundamentals("Stockman & Sharpe 2 Degree Cone Fundamentals")
    ten = _fundamentals("Stockman & Sharpe 10 Degree Cone Fundamentals") if blend > 0 else two
    out = []
    for c in range(3):
        w = two[c].wavelengths_nm
        a = np.maximum(two[c].values, 0.0)
        b = np.maximum(ten[c](w), 0.0)
        with np.errstate(divide="ignore"):
            e = np.where(
                (a > 0) & (b > 0),
                np.exp((1 - blend) * np.log(np.maximum(a, 1e-300)) + blend * np.log(np.maximum(b, 1e-300))),
                (1 - blend) * a + blend * b,
            )
        q = e / w
        q = q / q.max()
        peak = ISOMERIZATION_EFFICIENCY * (1.0 - 10.0 ** (-PEAK_OPTICAL_DENSITY[c]))
        out.append(Spectrum(w, q * peak, name=f"{'LMS'[c]} cone, blend {blend:.2f}"))
    return out


@dataclass(frozen=True)
class PigmentComponents:
    """Cone sensitivities built from their parts (Stockman & Sharpe 2000's model).

    η_c(λ) = 0.667 · (1 − 10^(−OD_c · A_c(λ))) · 10^(−D_lens(λ)) · 10^(−D_mac(λ) · exp(−e / e₀))

    with A_c the photopigment absorbance spectra (peak-normalised), OD_c the peak optical densities,
    D_lens and D_mac the lens and macular optical-density spectra, e the eccentricity (deg) and e₀ the
    macular fall-off (deg; macular pigment is concentrated in the central few degrees).
    """

    absorbance: tuple[Spectrum, ...]  # three Spectrum (L, M, S), peak-normalised absorbance
    lens_density: Spectrum
    macular_density: Spectrum  # at the foveal centre
    optical_density: tuple[float, ...] = PEAK_OPTICAL_DENSITY
    macular_falloff_deg: float = 1.5

    def curves(self, ecc_deg: float) -> list[Spectrum]:
        """η_c(λ) of L, M, S at eccentricity ``ecc_deg`` (deg), isomerizations per incident photon."""
        out = []
        mac_scale = math.exp(-ecc_deg / self.macular_falloff_deg) if self.macular_falloff_deg > 0 else 0.0
        for c in range(3):
            a = self.absorbance[c]
            w = a.wavelengths_nm
            peak = np.max(a.values)
            eta = ISOMERIZATION_EFFICIENCY * (1.0 - 10.0 ** (-self.optical_density[c] * a.values / peak))
            eta = eta * 10.0 ** (-self.lens_density(w)) * 10.0 ** (-self.macular_density(w) * mac_scale)
            out.append(Spectrum(w, eta, name=f"{'LMS'[c]} cone (components), e = {ecc_deg:g}°"))
        return out


def _band_centre_deg(band: int) -> float:
    lo = ECC_BANDS_DEG[band]
    hi = ECC_BANDS_DEG[band + 1] if band + 1 < len(ECC_BANDS_DEG) else 10.0
    return 0.5 * (lo + hi)


def _band_blend(band: int) -> float:
    """2° → 10° fundamentals blend at a band's centre: 0 up to 1°, 1 from 5°, linear between."""
    return float(np.clip((_band_centre_deg(band) - 1.0) / 4.0, 0.0, 1.0))


# ---------------------------------------------------------------- eye optics
class WestheimerPSF:
    """Westheimer (1986) foveal point spread: PSF(r) = 0.952 e^(−2.59 r^1.36) + 0.048 e^(−2.43 r^1.74), r in arcmin.

    Offsets are drawn from the radial distribution 2πr·PSF(r) by a tabulated inverse CDF (to 30 arcmin) and
    converted to retinal metres with ``mm_per_deg``.  Wavelength independent.
    """

    needs_wavelength = False
    name = "westheimer"
    description = "Westheimer (1986) foveal PSF, wavelength independent (tabulated to 30 arcmin)"

    def __init__(self, mm_per_deg: float = 0.268) -> None:
        r = np.linspace(0.0, 30.0, 30001)
        psf = 0.952 * np.exp(-2.59 * r**1.36) + 0.048 * np.exp(-2.43 * r**1.74)
        pdf = 2 * math.pi * r * psf
        cdf = np.concatenate([[0.0], np.cumsum(0.5 * (pdf[1:] + pdf[:-1]) * np.diff(r))])
        self.r_arcmin = r
        self.cdf = cdf / cdf[-1]
        self.m_per_arcmin = mm_per_deg / 60.0 * 1e-3

    def offsets(
        self,
        u1: np.ndarray,
        u2: np.ndarray,
        wavelength_nm: np.ndarray | None = None,
        f_number: float | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """(dx, dy) metres on the retina for canonical u1, u2 (λ and f-number are ignored)."""
        r = np.interp(u1, self.cdf, self.r_arcmin) * self.m_per_arcmin
        phi = 2 * math.pi * u2
        return r * np.cos(phi), r * np.sin(phi)


# ---------------------------------------------------------------- fixational eye movements
@dataclass(frozen=True)
class EyePath:
    """Eye position over time: drift as a 2-D random walk (diffusion constant D, arcmin²/s) plus microsaccades.

    Positions are sampled every ``step_s`` over [0, duration_s] and linearly interpolated; the
    variance of each coordinate grows as 2·D·t (Brownian motion).  Microsaccades are steps of the
    given amplitude (arcmin) and direction at given times.
    """

    times_s: np.ndarray
    x_arcmin: np.ndarray
    y_arcmin: np.ndarray

    @classmethod
    def generate(
        cls,
        duration_s: float,
        diffusion_arcmin2_s: float,
        seed: int,
        step_s: float = 1e-3,
        microsaccades: Sequence[Mapping[str, float]] = (),
    ) -> EyePath:
        """A path over [0, ``duration_s``] s: drift of diffusion constant D (arcmin²/s) sampled every ``step_s`` s,
        plus ``microsaccades`` (dicts of time_s, amplitude_arcmin, direction_deg)."""
        n = max(2, int(math.ceil(duration_s / step_s)) + 1)
        t = np.linspace(0.0, duration_s, n)
        rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0xE7E]))
        sd = math.sqrt(2.0 * diffusion_arcmin2_s * (t[1] - t[0]))
        steps = rng.normal(0.0, sd, (2, n - 1))
        x = np.concatenate([[0.0], np.cumsum(steps[0])])
        y = np.concatenate([[0.0], np.cumsum(steps[1])])
        for ms in microsaccades:
            a = math.radians(ms["direction_deg"])
            after = t >= ms["time_s"]
            x = x + after * ms["amplitude_arcmin"] * math.cos(a)
            y = y + after * ms["amplitude_arcmin"] * math.sin(a)
        return cls(t, x, y)

    def at(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Gaze position (x, y) in arcmin at times t (s), linearly interpolated."""
        return np.interp(t, self.times_s, self.x_arcmin), np.interp(t, self.times_s, self.y_arcmin)


@dataclass(frozen=True)
class EyeMovementScene(SceneWrapper):
    """The scene as the moving eye sees it: content displaced by the gaze shift at time t.

    A gaze rotation of θ moves the retinal image by −θ; on a scene plane at distance d that is a
    scene-plane shift of d·tan θ, applied as L(x + d tan θx(t), y + d tan θy(t)).
    """

    base: Scene
    path: EyePath
    scene_distance_m: float

    @property
    def varies_in(self) -> frozenset[str]:
        return self.base.varies_in | frozenset({"time"})

    def radiance(
        self,
        x: np.ndarray,
        y: np.ndarray,
        t: np.ndarray | float | None = None,
        wavelength_nm: np.ndarray | None = None,
        direction: np.ndarray | None = None,
    ) -> np.ndarray:
        if t is None:
            t = 0.0
        ax, ay = self.path.at(t)
        k = self.scene_distance_m
        sx = k * np.tan(np.radians(ax / 60.0))
        sy = k * np.tan(np.radians(ay / 60.0))
        return self.base.radiance(x + sx, y + sy, t, wavelength_nm, direction)

    def max_frequency_cycles_per_m(self, half_extent_m: tuple[float, float]) -> float | None:
        return None


# ---------------------------------------------------------------- the sensor
@dataclass
class Retina:
    """A cone-mosaic imager: photosites are cones with Gaussian or disk apertures.

    Parameters
    ----------
    mosaic : ConeMosaic
    aperture : "gaussian" or "disk"
        Gaussian σ = 0.204 × aperture diameter (ISETBio), disk of that diameter.
    integration_time_s : float
        Default 0.05 s.
    pupil_diameter_m : float
        Eye pupil (m), default 3 mm.
    focal_length_m : float
        Eye focal length 0.268 mm/deg ÷ (π/180) = 15.36 mm, consistent with Watson's conversion near the fovea.
    """

    mosaic: ConeMosaic
    aperture: str = "gaussian"
    integration_time_s: float = 0.05
    pupil_diameter_m: float = 3e-3
    focal_length_m: float = 0.268e-3 / (math.pi / 180.0)
    classes_by_eccentricity: bool = True
    components: PigmentComponents | None = None

    def photosites(self) -> PointPhotosites:
        """The cones as point photosites with their apertures and spectral classes."""
        d = self.mosaic.aperture_diameter_m
        ap: Aperture = GaussianAperture(0.204 * d) if self.aperture == "gaussian" else DiskAperture(d)
        return PointPhotosites(self.mosaic.x_m, self.mosaic.y_m, ap, self.spectral_classes())

    def spectral_classes(self) -> np.ndarray:
        """Class = cone type × number of eccentricity bands + band (η blends 2° → 10° fundamentals)."""
        if not self.classes_by_eccentricity:
            return self.mosaic.types.astype(np.int32)
        ecc_deg = mm_to_deg(self.mosaic.eccentricity_mm())
        band = np.searchsorted(np.asarray(ECC_BANDS_DEG), ecc_deg, side="right") - 1
        band = np.clip(band, 0, len(ECC_BANDS_DEG) - 1)
        return (self.mosaic.types.astype(np.int32) * len(ECC_BANDS_DEG) + band).astype(np.int32)

    def quantum_efficiency_curves(self) -> list[Spectrum]:
        """η_c(λ) of every spectral class, in class order (type × bands + band)."""
        nb = len(ECC_BANDS_DEG) if self.classes_by_eccentricity else 1
        per_band = []
        for band in range(nb):
            if self.components is not None:
                per_band.append(self.components.curves(_band_centre_deg(band) if nb > 1 else 0.0))
            else:
                per_band.append(cone_quantal_efficiencies(_band_blend(band) if nb > 1 else 0.0))
        return [per_band[band][c] for c in range(3) for band in range(nb)]

    def aperture_area_m2(self) -> np.ndarray:
        """∫P dA per cone (m²): 2πσ² for the Gaussian, π d²/4 for the disk."""
        return self.photosites().aperture.area_at(np.arange(self.mosaic.count))


# ---------------------------------------------------------------- the mosaic as a sampling pattern
def mosaic_power_spectrum(
    mosaic: ConeMosaic, f_max: int | None = None, limits: Limits | None = None
) -> tuple[PowerSpectrum, float]:
    """Periodogram of the cone positions (service.engine.analysis.power_spectrum), the mosaic mapped into the unit
    square by its larger extent; frequencies are returned in cycles per unit and, with ``cycles_per_mm``,
    per retinal mm.  A disordered (Yellott) mosaic shows a ring at its mean spacing and no lattice spikes."""
    x, y = mosaic.x_m * 1e3, mosaic.y_m * 1e3
    x0, y0 = x.min(), y.min()
    span = max(x.max() - x0, y.max() - y0) * (1 + 1e-9)
    pts = np.column_stack([(x - x0) / span, (y - y0) / span])
    spec = power_spectrum(pts, f_max, limits=limits)
    return spec, span


if TYPE_CHECKING:  # static conformance with the engine's protocols (checked by mypy)
    from service.engine.protocols import PSF, Photosites

    def _conformance(psf: WestheimerPSF, scene: EyeMovementScene, retina: Retina) -> None:
        _psf: PSF = psf
        _scene: Scene = scene
        _photosites: Photosites = retina.photosites()
