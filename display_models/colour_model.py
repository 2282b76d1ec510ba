"""Colour and tone for displays: EOTFs, spectral primaries, ambient reflection, XYZ.

A display's emitted spectral radiance is a sum over a *spectral basis*:

    L(x, t, λ) = Σ_k c_k(x, t) · B_k(λ)      [W·sr⁻¹·m⁻²·nm⁻¹]

where B_0..B_2 are the red, green and blue primaries at full drive (absolute spectral radiance,
scaled so that full white (1, 1, 1) has luminance ``peak_luminance_cd_m2``), and, when the screen
reflects ambient light, B_3 is the reflected ambient spectral radiance (its own spectrum, not a mix of
the primaries).  The coefficients c_k are dimensionless drives (linear light relative to full drive).

Code values V ∈ [0, 1] → relative linear drive D ∈ [0, 1] per channel (the EOTF, from colour-science),
then the black level: D' = b + (1 − b)·D with b = L_black / L_peak (BT.1886 has its own black term).

Sources: IEC 61966-2-1 (sRGB), ITU-R BT.1886 (2011), SMPTE ST 2084 (PQ); colour-science 0.4.7
(``colour.models.eotf_sRGB``, ``eotf_BT1886``, ``eotf_ST2084``, ``colour.MSDS_DISPLAY_PRIMARIES``,
``colour.MSDS_CMFS``, ``colour.SDS_ILLUMINANTS``).  Luminance uses K_m = ``colour.constants.CONSTANT_K_M``
lm/W (CIE 015:2018), as service.app.build does.

References
----------
IEC (1999). IEC 61966-2-1:1999, Multimedia systems and equipment — Colour measurement and management —
Part 2-1: Colour management — Default RGB colour space — sRGB. International Electrotechnical Commission.

ITU-R (2011). Recommendation ITU-R BT.1886: Reference electro-optical transfer function for flat panel
displays used in HDTV studio production. International Telecommunication Union.

SMPTE (2014). SMPTE ST 2084:2014, High Dynamic Range Electro-Optical Transfer Function of Mastering
Reference Displays. https://doi.org/10.5594/SMPTE.ST2084.2014

CIE (2018). *Colorimetry*, 4th ed. CIE 015:2018. https://doi.org/10.25039/TR.015.2018

Machado, G. M. (2010). *A model for simulation of color vision deficiency and a color contrast
enhancement technique for dichromats* (MSc thesis, UFRGS). http://www.lume.ufrgs.br/handle/10183/26950
(the source colour-science gives for its "Typical CRT Brainard 1997" primaries).

Mansencal, T., Mauderer, M., Parsons, M. et al. (2024). Colour 0.4.7. Zenodo.
https://doi.org/10.5281/zenodo.17837391
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import numpy.typing as npt

from service.engine import spectra
from service.engine.spectra import Spectrum, colour_science, luminous_efficacy_lm_per_w

__all__ = [
    "EOTF_NAMES",
    "PRIMARY_PRESETS",
    "Basis",
    "ambient_reflection",
    "decode",
    "display_basis",
    "eotf",
    "preset_primaries",
    "rgb_to_xyz_matrix",
    "xyz_matrix",
    "xyz_of",
]

EOTF_NAMES = ("srgb", "gamma", "bt1886", "pq", "linear")
#: preset primaries: "srgb" (synthetic, exact BT.709/D65 colorimetry) and colour-science's measured sets
PRIMARY_PRESETS = ("srgb", "Typical CRT Brainard 1997", "Apple Studio Display")


# ---------------------------------------------------------------- EOTFs
def decode(code_values: npt.ArrayLike, encoding: str) -> np.ndarray:
    """Linear drive from code values in [0, 1] (kept for the original two encodings).

    ``srgb``: the IEC 61966-2-1 piecewise EOTF (colour.models.eotf_sRGB: V/12.92 for
    V ≤ 0.04045, ((V + 0.055)/1.055)^2.4 otherwise); ``linear``: unchanged.
    """
    v = np.asarray(code_values, dtype=np.float64)
    if encoding == "linear":
        return v
    if encoding == "srgb":
        return np.asarray(colour_science().models.eotf_sRGB(v), dtype=np.float64)
    raise ValueError(f"unknown encoding {encoding!r}")


def eotf(
    code_values: npt.ArrayLike, name: str, *, peak_cd_m2: float, black_cd_m2: float = 0.0, gamma: float = 2.2
) -> np.ndarray:
    """Relative linear drive D' ∈ [0, 1] (1 = full drive of the primary) from code values V ∈ [0, 1].

    ``srgb``    IEC 61966-2-1 (colour.models.eotf_sRGB), then D' = b + (1 − b)·D, b = black/peak.
    ``gamma``   D = V^gamma (a pure power law), then the black offset.
    ``bt1886``  ITU-R BT.1886: L = a·max(V + b₀, 0)^2.4 with a = (Lw^(1/2.4) − Lb^(1/2.4))^2.4,
                b₀ = Lb^(1/2.4)/(Lw^(1/2.4) − Lb^(1/2.4)) (colour.models.eotf_BT1886, Lw = peak,
                Lb = black); D' = L/Lw (the black level is part of the curve).
    ``pq``      SMPTE ST 2084 absolute luminance L = eotf_ST2084(V) (cd/m², 10 000 at V = 1), shown
                with a hard clip at the display's peak: D = min(L/peak, 1), then the black offset
                (no BT.2390 tone mapping).
    ``linear``  D = V, then the black offset.
    """
    v = np.asarray(code_values, dtype=np.float64)
    colour = colour_science()
    b = black_cd_m2 / peak_cd_m2
    if name == "bt1886":
        return np.asarray(colour.models.eotf_BT1886(v, L_B=black_cd_m2, L_W=peak_cd_m2), dtype=np.float64) / peak_cd_m2
    if name == "srgb":
        d = np.asarray(colour.models.eotf_sRGB(v), dtype=np.float64)
    elif name == "gamma":
        d = np.power(v, gamma)
    elif name == "pq":
        d = np.minimum(np.asarray(colour.models.eotf_ST2084(v), dtype=np.float64) / peak_cd_m2, 1.0)
    elif name == "linear":
        d = v
    else:
        raise ValueError(f"unknown EOTF {name!r}; known: {', '.join(EOTF_NAMES)}")
    return b + (1.0 - b) * d if b else d


@lru_cache(maxsize=8)
def rgb_to_xyz_matrix(colourspace: str = "sRGB") -> np.ndarray:
    """Normalised RGB→XYZ matrix (white (1, 1, 1) → Y = 1) of a colour-science RGB colourspace."""
    m = np.asarray(colour_science().RGB_COLOURSPACES[colourspace].matrix_RGB_to_XYZ, dtype=np.float64)
    result: np.ndarray = m / m[1].sum()
    return result


# ---------------------------------------------------------------- spectra → XYZ
def xyz_of(spectrum: Spectrum) -> np.ndarray:
    """CIE 1931 XYZ (cd/m² for spectral radiance in W·sr⁻¹·m⁻²·nm⁻¹): K_m ∫ cmf(λ) S(λ) dλ (exact, Simpson)."""
    k_m = luminous_efficacy_lm_per_w()
    return np.array([k_m * spectra.integrate_product(c, spectrum) for c in spectra.cmfs()])


def xyz_matrix(basis: Sequence[Spectrum]) -> np.ndarray:
    """M[c, k] = K_m ∫ cmf_c(λ) B_k(λ) dλ: XYZ (cd/m²) per unit coefficient of each basis element."""
    return np.stack([xyz_of(b) for b in basis], axis=1)


@lru_cache(maxsize=1)
def _synthetic_srgb_relative() -> tuple[Spectrum, ...]:
    """Three spectra with exactly the BT.709 primaries and D65 white (Y_white = 1).

    Each primary is a non-negative mixture of three Gaussians (460, 540, 620 nm, σ 15 nm, sampled at
    1 nm on 360–830 nm) whose weights solve K_m ∫cmf·B_k = M_sRGB[:, k] (colour-science's sRGB matrix,
    normalised to Y_white = 1).  Synthetic: the colorimetry is exact, the spectral shapes are not measured.
    """
    lam = np.arange(360.0, 831.0, 1.0)
    g = [np.exp(-0.5 * ((lam - c) / 15.0) ** 2) for c in (460.0, 540.0, 620.0)]
    G = np.stack([xyz_of(Spectrum(lam, gi)) for gi in g], axis=1)  # (3 xyz, 3 gaussians)
    w = np.linalg.solve(G, rgb_to_xyz_matrix("sRGB"))  # (3 gaussians, 3 primaries)
    if np.any(w < 0):  # pragma: no cover - checked by the tests
        raise RuntimeError("synthetic sRGB primaries need negative weights")
    out = []
    for k, lab in enumerate(("red", "green", "blue")):
        out.append(Spectrum(lam, sum(w[j, k] * g[j] for j in range(3)), name=f"srgb {lab}"))
    return tuple(out)


def preset_primaries(name: str) -> tuple[Spectrum, ...]:
    """Relative spectra (R, G, B) of a preset (any scale; :func:`display_basis` normalises)."""
    if name == "srgb":
        return _synthetic_srgb_relative()
    colour = colour_science()
    try:
        m = colour.MSDS_DISPLAY_PRIMARIES[name]
    except KeyError:
        raise ValueError(
            f"unknown primaries {name!r}; known: {', '.join(PRIMARY_PRESETS)} "
            "or a table {wavelengths_nm, red, green, blue}"
        ) from None
    w = np.asarray(m.wavelengths, dtype=np.float64)
    v = np.nan_to_num(np.asarray(m.values, dtype=np.float64))
    return tuple(Spectrum(w, np.maximum(v[:, k], 0.0), name=f"{name} [{lab}]") for k, lab in enumerate(m.labels))


@dataclass(frozen=True)
class Basis:
    """A display's spectral basis: absolute spectra (W·sr⁻¹·m⁻²·nm⁻¹ per unit coefficient) and names."""

    spectra: tuple[Spectrum, ...]
    names: tuple[str, ...]
    white_luminance_cd_m2: float  # luminance of full drive (1, 1, 1) of the primaries
    primaries_name: str

    @property
    def K(self) -> int:
        """Number of basis elements (3, or 4 with ambient)."""
        return len(self.spectra)

    def xyz_matrix(self) -> np.ndarray:
        """(3, K) XYZ (cd/m²) per unit coefficient (:func:`xyz_matrix`)."""
        return xyz_matrix(self.spectra)

    def white_xy(self) -> tuple[float, float]:
        """CIE 1931 chromaticity (x, y) of the primaries' full-drive white."""
        X, Y, Z = self.xyz_matrix()[:, :3].sum(axis=1)
        return float(X / (X + Y + Z)), float(Y / (X + Y + Z))

    def sample(self, wavelengths_nm: npt.ArrayLike) -> np.ndarray:
        """(K, n) spectral radiance of each basis element at the wavelengths (continuous parts)."""
        lam = np.asarray(wavelengths_nm, dtype=np.float64)
        return np.stack([b(lam) for b in self.spectra])


def display_basis(
    primaries: str | Sequence[Spectrum],
    peak_cd_m2: float | None,
    ambient: Spectrum | None = None,
    name: str | None = None,
) -> Basis:
    """Primaries scaled so white has ``peak_cd_m2`` (None: keep the given absolute scale), plus ambient.

    ``primaries``: a preset name or a tuple of three Spectrum.  The three primaries are scaled by one common
    factor (their measured ratios, hence the white point, are kept).  ``ambient``: a Spectrum of reflected
    ambient spectral radiance (W·sr⁻¹·m⁻²·nm⁻¹) appended as a fourth basis element, or None.
    """
    if isinstance(primaries, str):
        prim = preset_primaries(primaries)
        name = primaries
    else:
        prim = tuple(primaries)
        name = name or "table"
    y_white = float(sum(xyz_of(p)[1] for p in prim))
    if y_white <= 0:
        raise ValueError("primaries have no luminance")
    if peak_cd_m2 is not None:
        prim = tuple(p.scaled(peak_cd_m2 / y_white) for p in prim)
        y_white = float(peak_cd_m2)
    basis: list[Spectrum] = list(prim)
    names = ["R", "G", "B"]
    if ambient is not None:
        basis.append(ambient)
        names.append("ambient")
    return Basis(tuple(basis), tuple(names), y_white, name)


def ambient_reflection(illuminant: str, illuminance_lux: float, reflectance: float | Spectrum) -> Spectrum:
    """Spectral radiance (W·sr⁻¹·m⁻²·nm⁻¹) reflected by a Lambertian screen under ambient light.

    The illuminant's relative SPD S(λ) (colour-science) is scaled to illuminance E_v (lux):
    E(λ) = S(λ)·E_v / (K_m ∫ S ȳ dλ) in W·m⁻²·nm⁻¹; a screen of reflectance factor ρ(λ) (a number or a
    Spectrum) reflects L(λ) = ρ(λ)·E(λ)/π (Lambertian).  Luminance of the result: ρ·E_v/π for grey ρ.
    """
    s = spectra.illuminant(illuminant)
    ev = luminous_efficacy_lm_per_w() * spectra.integrate_product(s, spectra.cmfs()[1])
    e = s.scaled(illuminance_lux / ev)
    if isinstance(reflectance, Spectrum):
        vals = e.values * reflectance(e.wavelengths_nm)
    else:
        vals = e.values * float(reflectance)
    return Spectrum(e.wavelengths_nm, vals / math.pi, name=f"ambient {illuminant} {illuminance_lux:g} lx")
