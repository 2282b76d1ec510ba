"""A camera pipeline from a raw capture to a picture: black level, white balance, demosaic, a colour-correction
matrix fitted from the sensor's own quantum-efficiency curves, an output colour space and its encoding.

Steps, in order (each with its parameters in ``plan.pipeline``):

1. **raw** — the capture's expected photoelectrons (``raw: "electrons"``, noise-free) or its DN
   (``raw: "dn"``, with every noise of the EMVA 1288 chain) turned back into electrons, (DN − offset)/K.
2. **white balance** — one gain per colour class: from the illuminant (the perfect reflector's camera response
   made neutral), grey world (every class's mean equal to green's), or given gains.  Green's gain is 1.
3. **demosaic** — colour-demosaicing's bilinear, Malvar et al. (2004) or Menon et al. (2007) interpolation of
   the Bayer mosaic to three camera channels per photosite.
4. **colour correction** — a 3 × 3 matrix M, white-balanced camera RGB → CIE XYZ, fitted by least squares on the
   24 patches of the ColorChecker (colour-science's ``ColorChecker N Ohta`` reflectances) under the illuminant:
   camera responses c_k = Σ E(λ) ρ(λ) η_k(λ) λ Δλ (photoelectrons, so weighted by λ), targets
   XYZ = Σ E ρ x̄ Δλ normalised to the perfect reflector's Y = 1 and chromatically adapted (CAT02) to the
   output's white point (D65 for all three outputs).  The fit error (ΔE2000 of the fitted patches, RMS XYZ
   residual) is in the plan.
5. **output** — linear sRGB or Display P3 (IEC 61966-2-1 primaries / DCI-P3 primaries, D65) or linear XYZ,
   scaled so ``white_level_e`` electrons (of the white-balanced green channel) give Y = 1, then encoded with
   the colour space's transfer function for PNG (the sRGB curve for both RGB spaces; XYZ previews as sRGB).

The std_error of the rendered image is the raw std_error propagated through the linear steps at once (white
balance, demosaicing, the matrices): Σ_j J_pj² σ_j² with J the Jacobian of the linear pipeline measured by unit
impulses, exact for bilinear and Malvar demosaicing with independent photosite errors (mirror images at the border
folded in), and through Malvar's weights as an approximation for Menon (not linear).

References
----------
Malvar, H. S., He, L. & Cutler, R. (2004). High-quality linear interpolation for demosaicing of Bayer-patterned
color images. *ICASSP 2004*, iii-485. https://doi.org/10.1109/ICASSP.2004.1326587
Menon, D., Andriani, S. & Calvagno, G. (2007). Demosaicing with directional filtering and a posteriori decision.
*IEEE Transactions on Image Processing*, 16(1), 132–141. https://doi.org/10.1109/TIP.2006.884928
McCamy, C. S., Marcus, H. & Davidson, J. G. (1976). A color-rendition chart. *Journal of Applied Photographic
Engineering*, 2(3), 95–99 (spectral data: N. Ohta, via colour-science ``SDS_COLOURCHECKERS``).
Sharma, G., Wu, W. & Dalal, E. N. (2005). The CIEDE2000 color-difference formula. *Color Research &
Application*, 30(1), 21–30. https://doi.org/10.1002/col.20070
Mansencal, T. et al. (2024). Colour 0.4.7 (colour-science) and Colour - Demosaicing 0.2.7. Zenodo.
https://doi.org/10.5281/zenodo.17837391
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator
from scipy.ndimage import convolve

from service.engine.errors import InputError
from service.engine.spectra import Spectrum, colour_science

__all__ = [
    "BAYER_PATTERNS",
    "COLORCHECKER",
    "ColourFit",
    "OUTPUT_SPACES",
    "PipelineSpec",
    "Rendered",
    "bayer_pattern",
    "camera_responses",
    "chart_data",
    "delta_e_2000",
    "fit_colour_correction",
    "output_to_xyz",
    "render",
    "true_chart_xyz",
    "xyz_to_lab",
]

COLORCHECKER = "ColorChecker N Ohta"
BAYER_PATTERNS = ("RGGB", "BGGR", "GRBG", "GBRG")
#: output colour spaces: colour-science colourspace name (None: CIE XYZ itself)
OUTPUT_SPACES = {"srgb": "sRGB", "display_p3": "Display P3", "xyz": None}
DEMOSAIC = {
    "bilinear": "demosaicing_CFA_Bayer_bilinear",
    "malvar2004": "demosaicing_CFA_Bayer_Malvar2004",
    "menon2007": "demosaicing_CFA_Bayer_Menon2007",
}
_CMFS = "CIE 1931 2 Degree Standard Observer"
_CAT = "CAT02"


class PipelineSpec(BaseModel):
    """The camera pipeline from a raw capture to a rendered picture (``output_quantity: "rendered"``)."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    raw: Literal["dn", "electrons"] = Field(
        "dn",
        description="what the pipeline starts from: dn (every noise of the sensor chain, then (DN − offset)/K "
        "electrons) or electrons (expected photoelectrons, noise-free)",
    )
    illuminant: str = Field(
        "D65",
        description="colour-science illuminant name (D65, A, FL2, …) the white balance and the colour-correction "
        "matrix are computed for",
    )
    white_balance: Literal["illuminant", "grey_world", "gains"] = Field(
        "illuminant",
        description="illuminant: gains that make the perfect reflector neutral; grey_world: every class's mean "
        "equal to green's; gains: the given wb_gains",
    )
    wb_gains: dict[Literal["R", "G", "B"], float] | None = Field(
        None, description="gain per colour class R, G, B (dimensionless, > 0), with white_balance: gains"
    )
    demosaic: Literal["bilinear", "malvar2004", "menon2007"] = Field(
        "malvar2004", description="demosaicing algorithm (colour-demosaicing)"
    )
    colour_correction: bool = Field(
        True, description="apply the 3 × 3 matrix fitted on the ColorChecker (false: camera RGB taken as XYZ-like)"
    )
    output: Literal["srgb", "display_p3", "xyz"] = Field(
        "srgb", description="output: linear sRGB, linear Display P3 (both D65, sRGB-encoded in PNG) or linear CIE XYZ"
    )
    white_level_e: float | None = Field(
        None,
        gt=0.0,
        le=1e12,
        description="photoelectrons of the white-balanced green channel rendered as Y = 1 (diffuse white); "
        "null = auto: the 99th percentile of the rendered Y becomes 1",
    )

    @model_validator(mode="after")
    def _gains(self) -> PipelineSpec:
        if self.white_balance == "gains":
            if self.wb_gains is None or set(self.wb_gains) != {"R", "G", "B"}:
                raise ValueError("white_balance 'gains' needs wb_gains with R, G and B")
            if min(self.wb_gains.values()) <= 0:
                raise ValueError("wb_gains must be positive")
        elif self.wb_gains is not None:
            raise ValueError("wb_gains are used only with white_balance 'gains'")
        return self


# ------------------------------------------------------------------------------------------------ colour data
def _linear(sd: Any, wl: np.ndarray) -> np.ndarray:
    """A colour-science spectral distribution joined linearly between its samples (as the capture's spectra are)."""
    return np.interp(wl, np.asarray(sd.wavelengths, dtype=np.float64), np.asarray(sd.values, dtype=np.float64))


def chart_data(
    illuminant: str, reflectances: str = COLORCHECKER, field: str = "pipeline.illuminant"
) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str]]:
    """Wavelengths (nm, every 1 nm from 380 to 780), the illuminant's relative SPD on them, the 24 reflectances
    (24, n) of the ColorChecker (colour-science set ``reflectances``) and the patch names, in chart order:
    colour-science's data joined linearly, so that sums over the 1 nm grid are the integrals the capture computes
    of the same tables."""
    colour = colour_science()
    if illuminant not in colour.SDS_ILLUMINANTS:
        raise InputError(field, f"unknown illuminant {illuminant!r}; use a colour-science name: D65, A, FL2…")
    sds = colour.SDS_COLOURCHECKERS[reflectances]
    wl = np.arange(380.0, 781.0, 1.0)
    refl = np.array([_linear(sd, wl) for sd in sds.values()])
    return wl, _linear(colour.SDS_ILLUMINANTS[illuminant], wl), refl, list(sds.keys())


def camera_responses(qe: list[Spectrum], wl: np.ndarray, radiance: np.ndarray) -> np.ndarray:
    """Relative photoelectrons per class, Σ L(λ) η_k(λ) λ Δλ, of spectra ``radiance`` (n_spectra, n) on ``wl``."""
    eta = np.array([np.asarray(q(wl), dtype=np.float64) for q in qe])  # (classes, n)
    return np.asarray(radiance @ (eta * wl).T, dtype=np.float64)


def _xyz(wl: np.ndarray, radiance: np.ndarray) -> np.ndarray:
    cmfs = colour_science().MSDS_CMFS[_CMFS]
    w = np.asarray(cmfs.wavelengths, dtype=np.float64)
    bar = np.stack([np.interp(wl, w, np.asarray(cmfs.values)[:, i]) for i in range(3)], axis=1)
    return np.asarray(radiance @ bar, dtype=np.float64)


def _white_xyz(space: str | None, illuminant_white: np.ndarray) -> np.ndarray:
    """XYZ (Y = 1) of the output's white: the colourspace's white point; D65 for XYZ output (every output is
    D65-adapted, so the three describe the same colours)."""
    colour = colour_science()
    xy = colour.RGB_COLOURSPACES["sRGB" if space is None else space].whitepoint
    return np.asarray(colour.xy_to_XYZ(xy), dtype=np.float64)


def xyz_to_lab(xyz: np.ndarray, white_xyz: np.ndarray) -> np.ndarray:
    """CIE 1976 L*a*b* of XYZ (Y of the white = 1) relative to ``white_xyz``."""
    colour = colour_science()
    return np.asarray(colour.XYZ_to_Lab(xyz, colour.XYZ_to_xy(white_xyz)), dtype=np.float64)


def delta_e_2000(lab1: np.ndarray, lab2: np.ndarray) -> np.ndarray:
    """CIEDE2000 colour differences (colour-science)."""
    return np.asarray(colour_science().delta_E(lab1, lab2, method="CIE 2000"), dtype=np.float64)


def output_to_xyz(space: str | None) -> np.ndarray:
    """3 × 3 matrix from the output's linear values to XYZ (identity for XYZ output)."""
    if space is None:
        return np.eye(3)
    return np.asarray(colour_science().RGB_COLOURSPACES[space].matrix_RGB_to_XYZ, dtype=np.float64)


@dataclass
class ColourFit:
    """The colour-correction matrix of a sensor under an illuminant and how well it fits the ColorChecker.

    ``matrix`` maps white-balanced camera RGB (relative: the perfect reflector's green = 1) to XYZ (perfect
    reflector Y = 1, adapted to ``white_xyz``); ``gains`` are the illuminant white balance per class R, G, B.
    """

    illuminant: str
    matrix: np.ndarray
    gains: np.ndarray
    white_xyz: np.ndarray
    camera: np.ndarray  # (24, 3) white-balanced, relative
    target_xyz: np.ndarray  # (24, 3)
    fitted_xyz: np.ndarray  # (24, 3)
    delta_e: np.ndarray  # (24,) ΔE2000 of the fit
    patch_names: list[str] = field(default_factory=list)

    def summary(self) -> dict[str, Any]:
        resid = self.fitted_xyz - self.target_xyz
        return {
            "method": f"least squares on the 24 {COLORCHECKER} patches under {self.illuminant} "
            f"(targets CIE 1931 XYZ, perfect reflector Y = 1, {_CAT}-adapted to the output white)",
            "matrix": self.matrix.tolist(),
            "fit_delta_e2000_mean": float(self.delta_e.mean()),
            "fit_delta_e2000_max": float(self.delta_e.max()),
            "fit_rms_xyz_residual": float(np.sqrt(np.mean(resid**2))),
        }


def true_chart_xyz(wl: np.ndarray, e: np.ndarray, refl: np.ndarray, output: str) -> tuple[np.ndarray, np.ndarray]:
    """The patches' true colours: CIE 1931 XYZ of ρ·E (perfect reflector Y = 1) CAT02-adapted to the output's
    white, and that white's XYZ."""
    colour = colour_science()
    xyz_w_ill = _xyz(wl, e[None, :])[0]
    xyz = _xyz(wl, refl * e) / xyz_w_ill[1]
    white = _white_xyz(OUTPUT_SPACES[output], xyz_w_ill)
    target = np.asarray(
        colour.chromatic_adaptation(xyz, xyz_w_ill / xyz_w_ill[1], white, method="Von Kries", transform=_CAT),
        dtype=np.float64,
    )
    return target, white


def fit_colour_correction(qe: list[Spectrum], illuminant: str, output: str) -> ColourFit:
    """Least-squares 3 × 3 matrix, white-balanced camera RGB → XYZ, on the ColorChecker under ``illuminant``.

    ``qe`` are the η curves of the classes R, G, B (in that order), electrons per photon."""
    wl, e, refl, names = chart_data(illuminant)
    radiance = refl * e
    cam_white = camera_responses(qe, wl, e[None, :])[0]
    if not np.all(cam_white > 0):
        raise InputError("sensor.qe_curves", "a colour class has no response to the illuminant: no white balance")
    gains = cam_white[1] / cam_white
    cam = camera_responses(qe, wl, radiance) * gains / cam_white[1]
    target, white = true_chart_xyz(wl, e, refl, output)
    mt, *_ = np.linalg.lstsq(cam, target, rcond=None)
    fitted = cam @ mt
    de = delta_e_2000(xyz_to_lab(fitted, white), xyz_to_lab(target, white))
    return ColourFit(illuminant, mt.T, gains, white, cam, target, fitted, de, names)


# ------------------------------------------------------------------------------------------------ rendering
def bayer_pattern(cfa: tuple[tuple[str, ...], ...], class_names: list[str]) -> str | None:
    """The Bayer name (RGGB, …) of a 2 × 2 pattern of classes R, G, B; None for a monochrome sensor.

    Raises InputError for a colour filter array the demosaicing algorithms do not cover."""
    if set(class_names) == {"mono"}:
        return None
    name = "".join(c for row in cfa for c in row)
    if len(cfa) == 2 and all(len(r) == 2 for r in cfa) and name in BAYER_PATTERNS:
        return name
    raise InputError(
        "sensor.cfa",
        "the pipeline demosaics Bayer mosaics of classes R, G, B (RGGB, BGGR, GRBG, GBRG) or renders a monochrome "
        f"sensor; this colour filter array is {[list(r) for r in cfa]}",
    )


@dataclass
class Rendered:
    """A rendered picture: ``linear`` (rows, columns, 3) in the output space (Y of diffuse white = 1), its
    ``std_error``, the 8-bit encoded picture and the steps with their parameters."""

    linear: np.ndarray
    std_error: np.ndarray
    encoded: np.ndarray
    output: str
    steps: dict[str, Any]


def _masks(shape: tuple[int, int], pattern: str) -> np.ndarray:
    """(3, rows, columns) boolean masks of R, G, B photosites."""
    m = np.zeros((3, *shape), dtype=bool)
    idx = {"R": 0, "G": 1, "B": 2}
    for k, c in enumerate(pattern):
        m[idx[c], k // 2 :: 2, k % 2 :: 2] = True
    return m


PAD = 4  # photosites of mirror padding around the mosaic before demosaicing (even: keeps the Bayer phase)


#: kernel radius (photosites) of the linear demosaicing methods; Menon 2007 is not linear
LINEAR_RADIUS = {"bilinear": 1, "malvar2004": 2}
BORDER_EXACT_MAX = 1_000_000  # border-band photosites propagated with the mirror folding; beyond, unfolded


def _impulse_kernels(pattern: str, method: str, total: np.ndarray) -> tuple[int, np.ndarray]:
    """Responses of the linear pipeline (demosaic, then the 3 × 3 ``total``) to a unit photosite of each Bayer
    phase: (radius r, K[phase_row, phase_col, 2r+1, 2r+1, 3]) with K[..., r + dy, r + dx, c] the weight of that
    photosite in output channel c of the photosite (dy, dx) away.  Measured by impulses far from the border."""
    r = LINEAR_RADIUS[method]
    n = 4 * r + 8
    out = np.zeros((2, 2, 2 * r + 1, 2 * r + 1, 3))
    for py in range(2):
        for px in range(2):
            e = np.zeros((n, n))
            y0, x0 = n // 2 + py, n // 2 + px
            e[y0, x0] = 1.0
            resp = _demosaic(e, pattern, method) @ total.T
            out[py, px] = resp[y0 - r : y0 + r + 1, x0 - r : x0 + r + 1]
    return r, out


def _linear_variance(var: np.ndarray, pattern: str, method: str, total: np.ndarray) -> tuple[np.ndarray, bool]:
    """Variance of each output channel of the linear pipeline for independent photosites of variance ``var``:
    Σ_j J_pj² var_j, with J the pipeline's Jacobian (impulse responses, so the demosaic's cross-channel weights
    and the matrix's mixing are both counted).  On the band within the kernel radius of the edge a photosite and
    its mirror images fall under one kernel; their weights add before squaring (exact up to
    :data:`BORDER_EXACT_MAX` band photosites).  Returns the variance and whether the border was exact."""
    r, k = _impulse_kernels(pattern, method, total)
    h, w = var.shape
    out = np.zeros((h, w, 3))
    for py in range(2):
        for px in range(2):
            src = np.zeros_like(var)
            src[py::2, px::2] = var[py::2, px::2]
            k2 = k[py, px] ** 2
            for c in range(3):
                # output p gets Σ_o K²(o) var(p − o) from the photosites of this phase (zero beyond the edge: the
                # band within r of it is recomputed below with the mirror images)
                out[..., c] += convolve(src, k2[..., c], mode="constant", cval=0.0)
    if 2 * r * (h + w) > BORDER_EXACT_MAX:
        return out, False
    yy, xx = np.mgrid[0:h, 0:w]
    in_band = np.minimum(np.minimum(yy, h - 1 - yy), np.minimum(xx, w - 1 - xx)) < r
    by, bx = yy[in_band], xx[in_band]
    pix = np.arange(by.size)
    keys, weights = [], []
    for dy in range(-r, r + 1):
        for dx in range(-r, r + 1):
            iy, ix = by - dy, bx - dx  # padded source positions (original coordinates)
            jy, jx = _reflect_array(iy, h), _reflect_array(ix, w)
            keys.append(pix * (h * w) + jy * w + jx)
            weights.append(k[iy % 2, ix % 2, r + dy, r + dx])
    key = np.concatenate(keys)
    wts = np.concatenate(weights)
    uniq, inv = np.unique(key, return_inverse=True)
    summed = np.zeros((uniq.size, 3))
    np.add.at(summed, inv, wts)  # a photosite and its mirror images: weights add before squaring
    src_var = var.ravel()[uniq % (h * w)]
    band_var = np.zeros((by.size, 3))
    np.add.at(band_var, uniq // (h * w), summed**2 * src_var[:, None])
    out[by, bx] = band_var
    return out, True


def _reflect_array(i: np.ndarray, n: int) -> np.ndarray:
    """numpy's "reflect" padding of indices ``i`` on an axis of length ``n`` ≥ 2 (…, 2, 1, 0, 1, 2, …)."""
    period = 2 * (n - 1)
    m = np.abs(i) % period
    return np.where(m >= n, period - m, m)


def _demosaic(wb: np.ndarray, pattern: str, method: str) -> np.ndarray:
    """colour-demosaicing's ``method`` on the mosaic mirror-padded by :data:`PAD` photosites (so every output
    photosite has full neighbourhoods of its own mosaic; the library's own boundary drops them), cropped back."""
    padded = np.pad(wb, PAD, mode="reflect")
    full = np.asarray(getattr(_demosaicing(), DEMOSAIC[method])(padded, pattern), dtype=np.float64)
    return full.reshape(*padded.shape, 3)[PAD:-PAD, PAD:-PAD]


def render(
    raw_e: np.ndarray,
    raw_se_e: np.ndarray,
    pattern: str | None,
    spec: PipelineSpec,
    fit: ColourFit | None,
) -> Rendered:
    """Render a raw mosaic of photoelectrons (rows, columns) with its std_error through the pipeline.

    ``pattern`` is the Bayer name (None: monochrome); ``fit`` the colour-correction fit (needed for colour)."""
    colour = colour_science()
    raw = np.asarray(raw_e, dtype=np.float64)
    var = np.nan_to_num(np.asarray(raw_se_e, dtype=np.float64) ** 2, nan=0.0)
    space = OUTPUT_SPACES[spec.output]
    steps: dict[str, Any] = {"raw": {"from": spec.raw, "units": "photoelectrons per photosite"}}
    if pattern is None:
        cam = np.repeat(raw[..., None], 3, axis=2)
        cam_var = np.repeat(var[..., None], 3, axis=2)
        steps["demosaic"] = {"method": None, "reason": "monochrome sensor: grey picture, no white balance or matrix"}
        if space is None:
            white = np.asarray(colour.xy_to_XYZ(colour.CCS_ILLUMINANTS[_CMFS]["D65"]), dtype=np.float64)
            lin, lin_var = cam * white, cam_var * white**2
        else:
            lin, lin_var = cam, cam_var
    else:
        assert fit is not None
        masks = _masks(raw.shape, pattern)
        if spec.white_balance == "illuminant":
            gains = fit.gains
        elif spec.white_balance == "gains":
            assert spec.wb_gains is not None
            gains = np.array([spec.wb_gains["R"], spec.wb_gains["G"], spec.wb_gains["B"]], dtype=np.float64)
        else:
            means = np.array([raw[masks[k]].mean() if masks[k].any() else 0.0 for k in range(3)])
            if not np.all(means > 0):
                raise InputError("pipeline.white_balance", "grey world needs a positive mean in every colour class")
            gains = means[1] / means
        steps["white_balance"] = {"method": spec.white_balance, "gains": dict(zip("RGB", gains.tolist()))}
        g_map = np.tensordot(gains, masks.astype(np.float64), axes=1)
        wb = raw * g_map
        wb_var = var * g_map**2
        if min(raw.shape) < 2:
            raise InputError("sensor.rows", "demosaicing a Bayer mosaic needs at least 2 rows and 2 columns")
        cam = _demosaic(wb, pattern, spec.demosaic)
        m = fit.matrix if spec.colour_correction else np.eye(3)
        total = m if space is None else np.linalg.inv(output_to_xyz(space)) @ m
        # the std_error through the linear steps (white balance, demosaic, matrices) at once: the Jacobian of the
        # whole linear pipeline; Menon's demosaicing is not linear, so its error goes through Malvar's weights
        linear_method = spec.demosaic if spec.demosaic in LINEAR_RADIUS else "malvar2004"
        lin_var, border_exact = _linear_variance(wb_var, pattern, linear_method, total)
        if spec.demosaic in LINEAR_RADIUS:
            how = "exact propagation through the linear pipeline (independent photosites)"
        else:
            how = "propagated with Malvar 2004's weights (Menon 2007 is not linear: an approximation)"
        if not border_exact:
            how += f"; the outer {LINEAR_RADIUS[linear_method]} photosites without the mirror folding"
        steps["demosaic"] = {
            "method": spec.demosaic,
            "pattern": pattern,
            "boundary": f"mosaic mirror-padded by {PAD} photosites (Bayer phase kept) before demosaicing",
            "std_error": how,
        }
        steps["colour_correction"] = fit.summary() if spec.colour_correction else {"matrix": None}
        lin = cam @ total.T
    y = (lin @ output_to_xyz(space).T)[..., 1] if space is not None else lin[..., 1]
    if spec.white_level_e is not None:
        white_e, how = spec.white_level_e, "given"
    else:
        p99 = float(np.percentile(y, 99)) if y.size else 0.0
        white_e, how = (p99 if p99 > 0 else 1.0), "auto: the 99th percentile of Y"
    lin = lin / white_e
    se = np.sqrt(lin_var) / white_e
    steps["exposure"] = {"white_level_e": white_e, "how": how, "meaning": "electrons rendered as Y = 1"}
    preview = lin if space is not None else lin @ np.linalg.inv(output_to_xyz("sRGB")).T
    encoded = np.round(
        np.asarray(colour.cctf_encoding(np.clip(preview, 0.0, 1.0), function="sRGB"), dtype=np.float64) * 255.0
    ).astype(np.uint8)
    steps["output"] = {
        "space": spec.output,
        "linear": "EXR and JSON: linear values, Y of diffuse white = 1" + ("" if space else " (CIE 1931 XYZ)"),
        "encoding": "PNG: 8-bit, IEC 61966-2-1 sRGB transfer function, values clipped to [0, 1]"
        + ("" if space else "; XYZ shown through sRGB primaries"),
    }
    return Rendered(lin, se, encoded, spec.output, steps)


def _demosaicing() -> Any:
    import colour_demosaicing  # noqa: PLC0415  (imports colour-science's plotting-free core; loaded on first use)

    return colour_demosaicing
