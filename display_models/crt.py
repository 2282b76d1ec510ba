"""Cathode-ray tube: Gaussian phosphor spots behind a shadow mask or an aperture grille, raster-scanned,
each phosphor decaying exponentially.

Space: the beam spot of pixel (r, c) is a 2-D Gaussian of standard deviations σ_x, σ_y (given relative to
the pixel pitch) centred on the pixel centre (the usual Gaussian model of the beam spot: Keller 1997), with the
pixel's drive × p² as its integral, so each pixel's light is conserved and a uniform field is uniform up
to the raster ripple (its fundamental has relative amplitude 2·exp(−2π²σ²/p²)).  The beam of gun k lights
only phosphor k: the spot image is multiplied by the mask pattern M_k (display_models.masks; mean 1).
Because M_k is not aligned with the pixel grid, the light a single pixel delivers varies with its
position on the mask by about the mask's Fourier coefficients × exp(−2π²σ²/P²) (P the mask period in that
direction); for a spot wider than the mask pitch this is below 1e-8, and the mean over many pixels is
exact.  ``mask = "none"`` gives the bare spot (a monochrome tube, or an ideal colour tube).

Time: display_models.timing.ScanTiming (raster order, blanking) and PhosphorResponse (per-primary τ).
The frame average (display_models.emission, ``frame_average``) is the spot image itself; the
instantaneous emission peaks just behind the beam.

Default phosphor time constants are order-of-magnitude values for P22-type phosphors (fast phosphors
decay exponentially, with a persistence to 10 % of the order of 1 ms: Keller 1997; the per-colour values
are not confirmed against a primary source): red 1 ms to 10 % (τ = 1 ms/ln 10 = 434 µs), green and blue
0.1 ms to 10 % (43 µs).  The default primaries are colour-science's measured "Typical CRT Brainard 1997"
set (Machado 2010) and the default EOTF BT.1886, the CRT reference curve.

References
----------
Keller, P. A. (1997). *The Cathode-Ray Tube: Technology, History, and Applications*. Palisades Press.

Law, H. B. (1951). A three-gun shadow-mask color kinescope. *Proceedings of the IRE*, 39(10), 1186–1194.
https://doi.org/10.1109/JRPROC.1951.273604

Machado, G. M. (2010). *A model for simulation of color vision deficiency and a color contrast
enhancement technique for dichromats* (MSc thesis, UFRGS). http://www.lume.ufrgs.br/handle/10183/26950
(the source colour-science gives for its "Typical CRT Brainard 1997" primaries).

ITU-R (2011). Recommendation ITU-R BT.1886: Reference electro-optical transfer function for flat panel
displays used in HDTV studio production. International Telecommunication Union.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from .colour_model import Basis
from .emission import DisplayModel, EmitterType
from .kernels import GaussianKernel
from .masks import ApertureGrille, ShadowMask
from .timing import PhosphorResponse, ScanTiming

__all__ = ["CRT", "DEFAULT_DECAY_S"]

DEFAULT_DECAY_S = (1e-3 / math.log(10.0), 1e-4 / math.log(10.0), 1e-4 / math.log(10.0))


@dataclass
class CRT(DisplayModel):
    """A colour CRT.

    Parameters
    ----------
    rows, columns : int
    pitch_m : float
        Addressed pixel pitch (metres).
    basis : colour_model.Basis
    spot_sigma_x, spot_sigma_y : float
        Gaussian spot standard deviations in units of the pixel pitch (> 0).
    mask : "shadow_mask", "aperture_grille" or "none"
    mask_pitch_m : float
        Dot pitch (shadow mask, nearest same-colour dots) or stripe-triad pitch (aperture grille), metres.
    mask_open_fraction : float
        Phosphor coverage: fraction of the screen (shadow mask, ≤ 0.9069) or of each stripe slot (grille).
    mask_offset_m : (float, float)
        Position of the red dot/stripe nearest the centre, metres.
    refresh_hz : float
    phosphor_decay_s : (τ_R, τ_G, τ_B), seconds
    vertical_blanking, horizontal_blanking : float
        Fractions of the frame and line times spent in retrace.
    """

    rows: int
    columns: int
    pitch_m: float
    basis: Basis
    spot_sigma_x: float = 0.5
    spot_sigma_y: float = 0.5
    mask_kind: str = "shadow_mask"
    mask_pitch_m: float = 2.5e-4
    mask_open_fraction: float | None = None
    mask_offset_m: tuple[float, float] = (0.0, 0.0)
    refresh_hz: float = 60.0
    phosphor_decay_s: tuple[float, float, float] = DEFAULT_DECAY_S
    vertical_blanking: float = 0.05
    horizontal_blanking: float = 0.2
    kind = "crt"
    scan: ScanTiming = field(init=False)

    def __post_init__(self) -> None:
        if self.spot_sigma_x <= 0 or self.spot_sigma_y <= 0:
            raise ValueError("spot sigmas must be positive")
        self.frame_period_s = 1.0 / self.refresh_hz
        self.scan = ScanTiming(
            self.frame_period_s, self.rows, self.columns, self.vertical_blanking, self.horizontal_blanking
        )
        if self.mask_kind == "shadow_mask":
            self.mask = ShadowMask(
                self.mask_pitch_m,
                0.6 if self.mask_open_fraction is None else self.mask_open_fraction,
                (self.mask_offset_m[0], self.mask_offset_m[1]),
            )
        elif self.mask_kind == "aperture_grille":
            self.mask = ApertureGrille(
                self.mask_pitch_m,
                0.8 if self.mask_open_fraction is None else self.mask_open_fraction,
                (self.mask_offset_m[0], self.mask_offset_m[1]),
            )
        elif self.mask_kind == "none":
            self.mask = None
        else:
            raise ValueError(f"unknown mask {self.mask_kind!r}")
        kx = GaussianKernel(self.spot_sigma_x * self.pitch_m)
        ky = GaussianKernel(self.spot_sigma_y * self.pitch_m)
        tp = self.scan.pixel_time_s
        self._emitters = [
            EmitterType(
                k, (0.0, 0.0), kx, ky, PhosphorResponse(float(self.phosphor_decay_s[k]), tp, self.frame_period_s)
            )
            for k in range(3)
        ]

    def emitters(self) -> list[EmitterType]:
        return self._emitters

    def render(self, drives: np.ndarray) -> list[np.ndarray]:
        p2 = self.pitch_m**2
        return [drives[..., k] * p2 for k in range(3)]

    def spot_fourier(self, fx: npt.ArrayLike, fy: npt.ArrayLike) -> np.ndarray:
        """Analytic 2-D Fourier transform of one spot (normalised to 1 at f = 0); f in cycles/m."""
        e = self._emitters[0]
        assert isinstance(e.kx, GaussianKernel) and isinstance(e.ky, GaussianKernel)  # the beam spot
        result: np.ndarray = e.kx.fourier(fx) * e.ky.fourier(fy)
        return result

    def describe(self) -> dict[str, Any]:
        d = {
            **super().describe(),
            "spot_sigma_px": [self.spot_sigma_x, self.spot_sigma_y],
            "mask": self.mask_kind,
            "phosphor_decay_s": list(self.phosphor_decay_s),
            "line_time_s": self.scan.line_time_s,
            "pixel_time_s": self.scan.pixel_time_s,
        }
        if self.mask is not None:
            d.update(
                {
                    "mask_pitch_m": self.mask_pitch_m,
                    "mask_open_fraction": self.mask.open_fraction,
                    "mask_horizontal_period_m": self.mask.horizontal_period_m,
                }
            )
        return d
