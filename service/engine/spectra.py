"""Spectra: tabulated functions of wavelength (nm), with optional Dirac lines, and their integrals.

A :class:`Spectrum` is piecewise linear between its samples and zero outside them, plus
a list of spectral lines (wavelength nm, integrated value).  Products of spectra are
integrated exactly for the piecewise-linear model: on the union of both sample grids
each product is a quadratic per interval, integrated by Simpson's rule (exact for
quadratics); a line contributes its weight times the other factor at its wavelength,
so lines are never missed.  The photon weight λ/(hc) is linear in λ, so products of
two spectra times λ are cubic per interval, which Simpson's rule also integrates exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.constants import c as SPEED_OF_LIGHT_M_S
from scipy.constants import h as PLANCK_J_S
from scipy.constants import k as BOLTZMANN_J_K

HC_J_NM = PLANCK_J_S * SPEED_OF_LIGHT_M_S * 1e9  # h·c in J·nm: photon energy = HC_J_NM / λ_nm


@dataclass(frozen=True)
class Spectrum:
    """A spectral function: samples (nm, value) joined linearly, zero outside, plus lines.

    Parameters
    ----------
    wavelengths_nm : array (n,)
        Strictly increasing sample wavelengths in nm (n ≥ 2, or 0 with lines only).
    values : array (n,)
        Function values (units of the quantity per nm for a spectral density).
    lines : tuple of (wavelength_nm, weight)
        Dirac components; ``weight`` is the integral of the line (quantity, not per nm).
    name : str
    """

    wavelengths_nm: np.ndarray
    values: np.ndarray
    lines: tuple = ()
    name: str = ""

    def __post_init__(self):
        w = np.asarray(self.wavelengths_nm, dtype=np.float64)
        v = np.asarray(self.values, dtype=np.float64)
        object.__setattr__(self, "wavelengths_nm", w)
        object.__setattr__(self, "values", v)
        if w.shape != v.shape or w.ndim != 1:
            raise ValueError("wavelengths_nm and values must be 1-D arrays of equal length")
        if w.size == 1:
            raise ValueError("a tabulated spectrum needs at least two samples")
        if w.size and np.any(np.diff(w) <= 0):
            raise ValueError("wavelengths_nm must be strictly increasing")
        if not (np.all(np.isfinite(w)) and np.all(np.isfinite(v))):
            raise ValueError("spectrum contains NaN or Inf")
        object.__setattr__(self, "lines", tuple((float(a), float(b)) for a, b in self.lines))

    def __call__(self, wavelength_nm) -> np.ndarray:
        """Continuous part at ``wavelength_nm`` (zero outside the table; lines excluded)."""
        if self.wavelengths_nm.size == 0:
            return np.zeros(np.shape(wavelength_nm))
        return np.interp(wavelength_nm, self.wavelengths_nm, self.values, left=0.0, right=0.0)

    @property
    def support_nm(self) -> tuple[float, float]:
        """(min, max) wavelength where the spectrum can be non-zero, lines included."""
        lo, hi = math.inf, -math.inf
        if self.wavelengths_nm.size:
            nz = np.nonzero(self.values)[0]
            if nz.size:
                lo = self.wavelengths_nm[max(nz[0] - 1, 0)]
                hi = self.wavelengths_nm[min(nz[-1] + 1, self.wavelengths_nm.size - 1)]
        for wl, wt in self.lines:
            if wt != 0:
                lo, hi = min(lo, wl), max(hi, wl)
        return lo, hi

    def scaled(self, factor: float) -> Spectrum:
        return Spectrum(
            self.wavelengths_nm, self.values * factor, tuple((w, a * factor) for w, a in self.lines), self.name
        )

    def is_grey_over(self, band) -> bool:
        """True if constant (no lines) over ``band`` = (λ₁, λ₂)."""
        if self.lines:
            return False
        w, v = self.wavelengths_nm, self.values
        inside = (w >= band[0]) & (w <= band[1])
        vals = np.concatenate([v[inside], self([band[0], band[1]])])
        return bool(np.all(vals == vals[0]))


def _grid(*spectra: Spectrum) -> np.ndarray:
    pts = [s.wavelengths_nm for s in spectra if s.wavelengths_nm.size]
    if not pts:
        return np.zeros(0)
    return np.unique(np.concatenate(pts))


def integrate_product(*spectra: Spectrum, photon: bool = False) -> float:
    """∫ Π_k s_k(λ) dλ (times λ/(hc) if ``photon``), exact for the piecewise-linear model.

    With ``photon=True`` the result converts W to photons/s: a spectral radiance in W·sr⁻¹·m⁻²·nm⁻¹
    times a QE gives photoelectrons·s⁻¹·sr⁻¹·m⁻².  Lines: a line of one factor is weighted by the
    continuous parts of the others at its wavelength (a line meeting a line counts zero: two Diracs
    at one wavelength have no finite product).
    """
    total = 0.0
    grid = _grid(*spectra)
    if grid.size >= 2 and all(s.wavelengths_nm.size for s in spectra):
        a, b = grid[:-1], grid[1:]
        mid = 0.5 * (a + b)

        def f(x):
            out = np.ones_like(x)
            for s in spectra:
                out = out * s(x)
            return out * (x / HC_J_NM if photon else 1.0)

        total += float(np.sum((b - a) / 6.0 * (f(a) + 4.0 * f(mid) + f(b))))
    for i, s in enumerate(spectra):
        for wl, wt in s.lines:
            other = 1.0
            for j, t in enumerate(spectra):
                if j != i:
                    other *= float(t(wl)) if t.wavelengths_nm.size else 0.0
            total += wt * other * (wl / HC_J_NM if photon else 1.0)
    return total


def flat(band_nm, value: float = 1.0, name: str = "flat") -> Spectrum:
    """value on [λ₁, λ₂] nm and zero outside (ramps one ulp wide keep the table piecewise linear)."""
    l1, l2 = float(band_nm[0]), float(band_nm[1])
    return Spectrum(
        np.array([np.nextafter(l1, -np.inf), l1, l2, np.nextafter(l2, np.inf)]),
        np.array([0.0, value, value, 0.0]),
        name=name,
    )


def blackbody(temperature_k: float, band_nm=(360.0, 830.0), step_nm: float = 1.0) -> Spectrum:
    """Planck spectral radiance in W·sr⁻¹·m⁻²·nm⁻¹ at ``temperature_k`` (Planck 1901).

    B(λ, T) = 2hc²/λ⁵ / (exp(hc/(λ k T)) − 1), evaluated with expm1 for accuracy at long λ·T.
    """
    lam_nm = np.arange(band_nm[0], band_nm[1] + 0.5 * step_nm, step_nm)
    lam = lam_nm * 1e-9
    x = PLANCK_J_S * SPEED_OF_LIGHT_M_S / (lam * BOLTZMANN_J_K * temperature_k)
    with np.errstate(over="ignore"):
        b = 2 * PLANCK_J_S * SPEED_OF_LIGHT_M_S**2 / lam**5 / np.expm1(x)  # per metre of wavelength
    return Spectrum(lam_nm, b * 1e-9, name=f"blackbody {temperature_k:g} K")


def from_colour(sd, name: str | None = None) -> Spectrum:
    """A colour-science SpectralDistribution as a Spectrum (its own sample grid)."""
    return Spectrum(
        np.asarray(sd.wavelengths, dtype=np.float64),
        np.asarray(sd.values, dtype=np.float64),
        name=name or getattr(sd, "name", ""),
    )


def colour_science():
    """colour-science, imported without its optional-plotting warning."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import colour
    return colour


def illuminant(name: str) -> Spectrum:
    """A CIE illuminant SPD from colour-science (relative, as tabulated: D65 is 100 at 560 nm)."""
    colour = colour_science()
    try:
        sd = colour.SDS_ILLUMINANTS[name]
    except KeyError:
        raise ValueError(f"unknown illuminant {name!r}") from None
    return from_colour(sd, name)


def cmfs(name: str = "CIE 1931 2 Degree Standard Observer") -> list[Spectrum]:
    """The three colour-matching functions (x̄, ȳ, z̄ or cone fundamentals) from colour-science."""
    colour = colour_science()
    m = colour.MSDS_CMFS[name]
    w = np.asarray(m.wavelengths, dtype=np.float64)
    v = np.asarray(m.values, dtype=np.float64)
    v = np.nan_to_num(v, nan=0.0)
    return [Spectrum(w, v[:, i], name=f"{name} [{lab}]") for i, lab in enumerate(m.labels)]


def count_factors(responses, area_m2: float, throughput_sr: float, effective_exposure_s: float) -> np.ndarray:
    """Per-class counts per photosite per unit filtered radiance: k_c = A · G₀ · T_eff · ∫ Q_c(λ) λ/(hc) dλ.

    The filtered radiance F is the Q_c(λ)·λ-weighted mean spectral radiance (W·sr⁻¹·m⁻²·nm⁻¹), so
    F · k_c is the expected count: photons when Q_c is the band indicator, photoelectrons when Q_c = η_c.
    A in m², G₀ in sr (on-axis throughput), T_eff = ∫S(t)dt in s.
    """
    return np.asarray([integrate_product(q, photon=True) for q in responses]) * (
        area_m2 * throughput_sr * effective_exposure_s
    )


def band_indicators(responses) -> list[Spectrum]:
    """The band indicator (1 where Q_c > 0) of each response: the photon-counting sensitivity."""
    return [Spectrum(q.wavelengths_nm, (q.values > 0).astype(float), q.lines, name=q.name) for q in responses]
