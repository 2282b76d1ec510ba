"""Photosites: where an imager samples, and with which aperture P(x).

A photosite set is any collection of positions on the sensor plane (metres,
origin at the sensor centre, x right, y up) with an aperture function per site
and a spectral class per site.  A rectangular CCD grid is one way to make it
(:class:`GridPhotosites`); an arbitrary point set (:class:`PointPhotosites`,
e.g. a hexagonal cone mosaic) is another.  The imaging integrand only sees the
narrow interface of :class:`service.engine.protocols.Photosites` (``count``,
``aperture``, ``centres_at``, ``class_at``, ``rows_at``, ``spectral_class``) and of
:class:`service.engine.protocols.Aperture`.

The box aperture is the pixel of the EMVA 1288 model (a centred light-sensitive square of
side pitch·√(fill factor)); disks are sampled by the concentric map (Shirley & Chiu 1997),
Gaussians exactly by the Box–Muller transform (Box & Muller 1958).

References
----------
European Machine Vision Association (2021). EMVA Standard 1288: Standard for Characterization of Image
Sensors and Cameras, Release 4.0 Linear. https://www.emva.org/standards-technology/emva-1288/

Shirley, P. & Chiu, K. (1997). A low distortion map between disk and square. *Journal of Graphics
Tools*, 2(3), 45–52. https://doi.org/10.1080/10867651.1997.10487479

Box, G. E. P. & Muller, M. E. (1958). A note on the generation of random normal deviates. *The Annals of
Mathematical Statistics*, 29(2), 610–611. https://doi.org/10.1214/aoms/1177706645
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from service.engine.optics import concentric_disk
from service.engine.protocols import Aperture

__all__ = ["BoxAperture", "DiskAperture", "GaussianAperture", "GridPhotosites", "PointPhotosites"]


@dataclass(frozen=True)
class BoxAperture:
    """Uniform square (rectangular) aperture P(x) = 1 inside, 0 outside.

    Parameters
    ----------
    width_m, height_m : float
        Side lengths of the light-sensitive area in metres (for a pixel of pitch p
        and fill factor F, the area is centred with side p·sqrt(F)).
    """

    width_m: float
    height_m: float

    @property
    def area_m2(self) -> float:
        """∫P(x) dA in m²."""
        return self.width_m * self.height_m

    def sample(
        self, u: np.ndarray, v: np.ndarray, idx: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, None]:
        """Map canonical u, v ∈ [0, 1) to offsets (metres) from the photosite centre.

        ``idx`` (photosite indices, shape (k,)) lets apertures vary per site; the box ignores it.
        Returns ``(dx, dy, weight)``; ``weight`` is None because the box is sampled
        exactly by its own density (P/pdf normalised to 1).
        """
        dx = (u - 0.5) * self.width_m
        dy = (0.5 - v) * self.height_m
        return dx, dy, None

    def bounds(self) -> tuple[float, float]:
        """Half-widths (metres) of the aperture's support in x and y."""
        return 0.5 * self.width_m, 0.5 * self.height_m

    def area_at(self, idx: np.ndarray) -> np.ndarray:
        """∫P dA (m²) of photosites ``idx`` (the same for every box)."""
        return np.full(np.shape(idx), self.area_m2)

    def max_radius_m(self) -> float:
        """Half the diagonal, metres."""
        return 0.5 * float(np.hypot(self.width_m, self.height_m))


@dataclass(frozen=True)
class GridPhotosites:
    """A rows × columns grid of photosites of given pitch, centred on the origin.

    Photosite (row 0, column 0) is at the top left: its centre is at
    x = −(columns − 1)/2 · pitch, y = +(rows − 1)/2 · pitch.  Index i = row·columns + column.
    """

    rows: int
    columns: int
    pitch_x_m: float
    pitch_y_m: float
    aperture: BoxAperture
    classes: np.ndarray | None = None  # (rows_period, cols_period) repeating spectral classes

    @property
    def count(self) -> int:
        """rows × columns."""
        return self.rows * self.columns

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, columns)."""
        return (self.rows, self.columns)

    def centres(self, first: int, count: int) -> tuple[np.ndarray, np.ndarray]:
        """Centres (x_m, y_m) of photosites ``first .. first+count-1`` (metres)."""
        i = np.arange(first, first + count, dtype=np.int64)
        r, c = np.divmod(i, self.columns)
        x = (c - 0.5 * (self.columns - 1)) * self.pitch_x_m
        y = (0.5 * (self.rows - 1) - r) * self.pitch_y_m
        return x, y

    def spectral_class(self, first: int, count: int) -> np.ndarray:
        """Spectral class index (int) of each photosite in the range."""
        return self.class_at(np.arange(first, first + count, dtype=np.int64))

    def centres_at(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Centres (x_m, y_m) of photosites with flat indices ``idx``."""
        r, c = np.divmod(np.asarray(idx, dtype=np.int64), self.columns)
        return ((c - 0.5 * (self.columns - 1)) * self.pitch_x_m, (0.5 * (self.rows - 1) - r) * self.pitch_y_m)

    def rows_at(self, idx: np.ndarray) -> np.ndarray:
        """Row index of photosites ``idx`` (for rolling shutters)."""
        return np.asarray(idx, dtype=np.int64) // self.columns

    def class_at(self, idx: np.ndarray) -> np.ndarray:
        """Spectral class index of photosites ``idx``."""
        idx = np.asarray(idx, dtype=np.int64)
        if self.classes is None:
            return np.zeros(idx.shape, dtype=np.int32)
        r, c = np.divmod(idx, self.columns)
        pr, pc = self.classes.shape
        cls: np.ndarray = self.classes[r % pr, c % pc].astype(np.int32)
        return cls

    def extent_m(self) -> tuple[float, float]:
        """Half extents (metres) of the region the photosites and apertures cover."""
        hx, hy = self.aperture.bounds()
        return (0.5 * (self.columns - 1) * self.pitch_x_m + hx, 0.5 * (self.rows - 1) * self.pitch_y_m + hy)


@dataclass(frozen=True)
class PointPhotosites:
    """Photosites at arbitrary positions (metres), e.g. a hexagonal cone mosaic."""

    x_m: np.ndarray
    y_m: np.ndarray
    aperture: Aperture
    classes: np.ndarray | None = None  # (count,) spectral class per site

    @property
    def count(self) -> int:
        """Number of sites."""
        return int(self.x_m.shape[0])

    @property
    def shape(self) -> tuple[int]:
        """(count,)."""
        return (self.count,)

    def centres(self, first: int, count: int) -> tuple[np.ndarray, np.ndarray]:
        """Centres (x_m, y_m) of sites ``first .. first+count-1`` (metres)."""
        return self.x_m[first : first + count], self.y_m[first : first + count]

    def spectral_class(self, first: int, count: int) -> np.ndarray:
        """Spectral class index (int) of each site in the range."""
        return self.class_at(np.arange(first, first + count, dtype=np.int64))

    def centres_at(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Centres (x_m, y_m) of sites ``idx`` (metres)."""
        return self.x_m[idx], self.y_m[idx]

    def rows_at(self, idx: np.ndarray) -> np.ndarray:
        """Readout row of each site: a point set has no rows, so 0 (a rolling shutter reads it at once)."""
        return np.zeros(np.shape(idx), dtype=np.int64)

    def class_at(self, idx: np.ndarray) -> np.ndarray:
        """Spectral class index of sites ``idx``."""
        if self.classes is None:
            return np.zeros(np.shape(idx), dtype=np.int32)
        cls: np.ndarray = self.classes[idx].astype(np.int32)
        return cls

    def extent_m(self) -> tuple[float, float]:
        """Half extents (metres) of the region the sites and apertures cover."""
        r = self.aperture.max_radius_m()
        return (float(np.max(np.abs(self.x_m))) + r, float(np.max(np.abs(self.y_m))) + r)


def _per_site(value: float | np.ndarray, idx: np.ndarray | None) -> float | np.ndarray:
    """A scalar, or the per-site entries of an array, shaped to broadcast over (k, R, m)."""
    if np.ndim(value) == 0:
        return value
    if idx is None:
        raise ValueError("a per-site aperture needs the photosite indices")
    per: np.ndarray = np.asarray(value)[idx][:, None, None]
    return per


@dataclass(frozen=True)
class DiskAperture:
    """Uniform disk aperture (pillbox) of diameter ``diameter_m`` (scalar or per site, metres)."""

    diameter_m: float | np.ndarray

    def area_at(self, idx: np.ndarray) -> np.ndarray:
        """∫P dA = πd²/4 (m²) of photosites ``idx``."""
        d = self.diameter_m if np.ndim(self.diameter_m) == 0 else np.asarray(self.diameter_m)[idx]
        area: np.ndarray = np.pi * np.square(d) / 4.0
        return area

    def sample(
        self, u: np.ndarray, v: np.ndarray, idx: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, None]:
        """Uniform points on the disk by the concentric map (weight None: P/pdf constant)."""
        x, y = concentric_disk(u, v)
        r = 0.5 * _per_site(self.diameter_m, idx)
        return x * r, y * r, None

    def max_radius_m(self) -> float:
        """Largest radius, metres."""
        return 0.5 * float(np.max(self.diameter_m))


@dataclass(frozen=True)
class GaussianAperture:
    """Isotropic Gaussian aperture P(x) = exp(−|x|²/(2σ²)) with ``sigma_m`` (scalar or per site, metres).

    ``area_at`` is the equivalent area ∫P dA = 2πσ² (so a uniform field gives P-weighted mean L and the
    photon count uses the integral of P).
    """

    sigma_m: float | np.ndarray

    def area_at(self, idx: np.ndarray) -> np.ndarray:
        """Equivalent area 2πσ² (m²) of photosites ``idx``."""
        s = self.sigma_m if np.ndim(self.sigma_m) == 0 else np.asarray(self.sigma_m)[idx]
        area: np.ndarray = 2.0 * np.pi * np.square(s)
        return area

    def sample(
        self, u: np.ndarray, v: np.ndarray, idx: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, None]:
        """Box–Muller: r = σ·sqrt(−2 ln(1 − u)), φ = 2πv (exact importance sampling of P)."""
        s = _per_site(self.sigma_m, idx)
        r = s * np.sqrt(-2.0 * np.log1p(-u))
        phi = 2.0 * np.pi * v
        return r * np.cos(phi), r * np.sin(phi), None

    def max_radius_m(self) -> float:
        """4σ (largest σ), metres: the support used for extents."""
        return 4.0 * float(np.max(self.sigma_m))
