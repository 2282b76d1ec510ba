"""Spectra: tabulated functions of wavelength (nm), with optional Dirac lines, and their integrals.

A :class:`Spectrum` is piecewise linear between its samples and zero outside them, plus
a list of spectral lines (wavelength nm, integrated value).  Products of spectra are
integrated exactly for the piecewise-linear model: on the union of both sample grids
each product is a quadratic per interval, integrated by Simpson's rule (exact for
quadratics); a line contributes its weight times the other factor at its wavelength,
so lines are never missed.  The photon weight λ/(hc) is linear in λ, so products of
two spectra times λ are cubic per interval, which Simpson's rule also integrates exactly.

Tabulated data (CIE illuminants, colour-matching functions and cone fundamentals, camera sensitivities)
come from colour-science; the blackbody is colour-science's Planck's law evaluated with the exact SI
(CODATA 2018) radiation constants c₁ = 2πhc² and c₂ = hc/k instead of colour-science's defaults
(CODATA 2000 c₁ and the ITS-90 c₂ = 1.4388·10⁻² m·K of CIE 015, which differ by up to 2·10⁻³ relative in
the visible at 300 K).

References
----------
Planck, M. (1901). Ueber das Gesetz der Energieverteilung im Normalspectrum. *Annalen der Physik*,
309(3), 553–563. https://doi.org/10.1002/andp.19013090310

CIE (2018). *Colorimetry*, 4th ed. CIE 015:2018. https://doi.org/10.25039/TR.015.2018

Tiesinga, E., Mohr, P. J., Newell, D. B. & Taylor, B. N. (2021). CODATA recommended values of the
fundamental physical constants: 2018. *Reviews of Modern Physics*, 93(2), 025010.
https://doi.org/10.1103/RevModPhys.93.025010

Mansencal, T., Mauderer, M., Parsons, M. et al. (2024). Colour 0.4.7. Zenodo.
https://doi.org/10.5281/zenodo.17837391
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from types import ModuleType
from typing import Any, overload

import numpy as np
from scipy.constants import c as SPEED_OF_LIGHT_M_S
from scipy.constants import h as PLANCK_J_S
from scipy.constants import k as BOLTZMANN_J_K

__all__ = [
    "HC_J_NM",
    "PLANCK_C1_W_M2",
    "PLANCK_C2_M_K",
    "Spectrum",
    "band_indicators",
    "blackbody",
    "cmfs",
    "colour_science",
    "count_factors",
    "flat",
    "from_colour",
    "illuminant",
    "integrate_product",
    "luminous_efficacy_lm_per_w",
]

HC_J_NM: float = PLANCK_J_S * SPEED_OF_LIGHT_M_S * 1e9  # h·c in J·nm: photon energy = HC_J_NM / λ_nm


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
    lines: tuple[tuple[float, float], ...] = ()
    name: str = ""

    def __post_init__(self) -> None:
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

    @overload
    def __call__(self, wavelength_nm: float) -> np.float64 | np.ndarray: ...

    @overload
    def __call__(self, wavelength_nm: Sequence[float] | np.ndarray) -> np.ndarray: ...

    def __call__(self, wavelength_nm: float | Sequence[float] | np.ndarray) -> np.float64 | np.ndarray:
        """Continuous part at ``wavelength_nm`` (zero outside the table; lines excluded), in the units of
        ``values``: a numpy scalar for a scalar wavelength, else an array of its shape."""
        if self.wavelengths_nm.size == 0:
            return np.zeros(np.shape(wavelength_nm))
        out: np.float64 | np.ndarray = np.interp(wavelength_nm, self.wavelengths_nm, self.values, left=0.0, right=0.0)
        return out

    @property
    def support_nm(self) -> tuple[float, float]:
        """(min, max) wavelength where the spectrum can be non-zero, lines included."""
        lo: float = math.inf
        hi: float = -math.inf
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
        """The spectrum (continuous part and lines) times ``factor``."""
        return Spectrum(
            self.wavelengths_nm, self.values * factor, tuple((w, a * factor) for w, a in self.lines), self.name
        )

    def is_grey_over(self, band: tuple[float, float]) -> bool:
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

        def f(x: np.ndarray) -> np.ndarray:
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


def flat(band_nm: Sequence[float], value: float = 1.0, name: str = "flat") -> Spectrum:
    """value on [λ₁, λ₂] nm and zero outside (ramps one ulp wide keep the table piecewise linear)."""
    l1, l2 = float(band_nm[0]), float(band_nm[1])
    return Spectrum(
        np.array([np.nextafter(l1, -np.inf), l1, l2, np.nextafter(l2, np.inf)]),
        np.array([0.0, value, value, 0.0]),
        name=name,
    )


#: First and second radiation constants of Planck's law from the exact SI constants (CODATA 2018).
PLANCK_C1_W_M2: float = 2.0 * math.pi * PLANCK_J_S * SPEED_OF_LIGHT_M_S**2  # c₁ = 2πhc², W·m²
PLANCK_C2_M_K: float = PLANCK_J_S * SPEED_OF_LIGHT_M_S / BOLTZMANN_J_K  # c₂ = hc/k, m·K


def blackbody(temperature_k: float, band_nm: tuple[float, float] = (360.0, 830.0), step_nm: float = 1.0) -> Spectrum:
    """Planck spectral radiance in W·sr⁻¹·m⁻²·nm⁻¹ at ``temperature_k`` (K), sampled every ``step_nm`` nm
    over ``band_nm`` (Planck 1901).

    B(λ, T) = (c₁/π)·λ⁻⁵ / (exp(c₂/(λT)) − 1) = 2hc²/λ⁵ / (exp(hc/(λkT)) − 1): colour-science's
    ``colour.colorimetry.planck_law`` (expm1, accurate at long λ·T) with the exact SI constants
    :data:`PLANCK_C1_W_M2` and :data:`PLANCK_C2_M_K`.  Raises ValueError for wavelengths ≤ 0.
    """
    lam_nm = np.arange(band_nm[0], band_nm[1] + 0.5 * step_nm, step_nm)
    if lam_nm.size and not lam_nm[0] > 0:
        raise ValueError("blackbody wavelengths must be positive")
    planck_law = colour_science().colorimetry.planck_law
    with np.errstate(over="ignore"):  # exp(c₂/(λT)) overflows to inf far in the Wien tail: B = 0 there
        b = np.reshape(planck_law(lam_nm * 1e-9, temperature_k, c1=PLANCK_C1_W_M2, c2=PLANCK_C2_M_K), lam_nm.shape)
    return Spectrum(lam_nm, b * 1e-9, name=f"blackbody {temperature_k:g} K")  # per metre → per nm


def from_colour(sd: Any, name: str | None = None) -> Spectrum:
    """A colour-science SpectralDistribution as a Spectrum (its own sample grid)."""
    label: str = name if name else getattr(sd, "name", "")
    return Spectrum(
        np.asarray(sd.wavelengths, dtype=np.float64),
        np.asarray(sd.values, dtype=np.float64),
        name=label,
    )


def colour_science() -> ModuleType:
    """colour-science, imported on first use without its optional-plotting warning.

    The import is deferred because colour-science takes about 0.5 s to import (after numpy and scipy),
    more than the engine and the sensor and display models together; only requests that need its data pay it.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import colour  # noqa: PLC0415 - deferred: colour-science is slow to import (see above)
    return colour


def luminous_efficacy_lm_per_w() -> float:
    """K_m = 683 lm/W, the maximum luminous efficacy of photopic vision (CIE 015:2018;
    ``colour.constants.CONSTANT_K_M``): luminance (cd/m²) = K_m ∫ L(λ) ȳ(λ) dλ."""
    return float(colour_science().constants.CONSTANT_K_M)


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


def count_factors(
    responses: Sequence[Spectrum], area_m2: float, throughput_sr: float, effective_exposure_s: float
) -> np.ndarray:
    """Per-class counts per photosite per unit filtered radiance: k_c = A · G₀ · T_eff · ∫ Q_c(λ) λ/(hc) dλ.

    The filtered radiance F is the Q_c(λ)·λ-weighted mean spectral radiance (W·sr⁻¹·m⁻²·nm⁻¹), so
    F · k_c is the expected count: photons when Q_c is the band indicator, photoelectrons when Q_c = η_c.
    A in m², G₀ in sr (on-axis throughput), T_eff = ∫S(t)dt in s.
    """
    return np.asarray([integrate_product(q, photon=True) for q in responses]) * (
        area_m2 * throughput_sr * effective_exposure_s
    )


def band_indicators(responses: Sequence[Spectrum]) -> list[Spectrum]:
    """The band indicator (1 where Q_c > 0) of each response: the photon-counting sensitivity."""
    return [Spectrum(q.wavelengths_nm, (q.values > 0).astype(float), q.lines, name=q.name) for q in responses]
