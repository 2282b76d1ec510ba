"""Shutters S(t): when, and how much, each photosite integrates (the time dimension).

A shutter maps a canonical sample u ∈ [0, 1) to a time t (seconds from the start of
the exposure of row 0) distributed as S(t)/∫S, so the time weight is exactly ∫S dt
(the *effective exposure*, seconds), applied in closed form.  Rolling shutters delay
row r by r × line_delay_s (Liang, Chang & Chen 2008).  The exposure of a photosite is ∫S(t) dt, the
exposure time of the EMVA 1288 linear model; a box shutter is S = 1 during the exposure, a trapezoid
models a mechanical shutter's opening and closing (Pharr, Jakob & Humphreys 2016).

References
----------
European Machine Vision Association (2021). EMVA Standard 1288: Standard for Characterization of Image
Sensors and Cameras, Release 4.0 Linear. https://www.emva.org/standards-technology/emva-1288/

Liang, C.-K., Chang, L.-W. & Chen, H. H. (2008). Analysis and compensation of rolling shutter effect.
*IEEE Transactions on Image Processing*, 17(8), 1323–1330. https://doi.org/10.1109/TIP.2008.925384

Pharr, M., Jakob, W. & Humphreys, G. (2016). *Physically Based Rendering: From Theory to Implementation*,
3rd ed. Morgan Kaufmann. https://pbr-book.org/
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = ["Shutter", "flicker_exposure_factor"]


@dataclass(frozen=True)
class Shutter:
    """Global or rolling shutter with a trapezoidal opening.

    Parameters
    ----------
    exposure_s : float
        Time from the start of opening to the end of closing, seconds.
    open_s, close_s : float
        Durations of the linear opening and closing ramps (0 = box shutter), seconds;
        open_s + close_s ≤ exposure_s.
    line_delay_s : float
        Rolling-shutter delay per row, seconds (0 = global shutter).
    start_s : float
        Opening time of row 0, seconds (time origin of the scene's motion and modulation).
    """

    exposure_s: float
    open_s: float = 0.0
    close_s: float = 0.0
    line_delay_s: float = 0.0
    start_s: float = 0.0

    @property
    def kind(self) -> str:
        """ "global box", "rolling trapezoid", ... (for plans)."""
        shape = "box" if self.open_s == 0 and self.close_s == 0 else "trapezoid"
        return ("rolling " if self.line_delay_s > 0 else "global ") + shape

    @property
    def effective_exposure_s(self) -> float:
        """∫S(t) dt = exposure − (open + close)/2, seconds."""
        return self.exposure_s - 0.5 * (self.open_s + self.close_s)

    def sample(self, u: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """Times (s) distributed as S(t) for canonical u; rows (int array, broadcastable) add the line delay."""
        T, a, b = self.exposure_s, self.open_s, self.close_s
        if a == 0 and b == 0:
            t = u * T
        else:
            t = _trapezoid_inverse_cdf(u, T, a, b)
        if self.line_delay_s and rows is not None:
            t = t + rows * self.line_delay_s
        if self.start_s:
            t = t + self.start_s
        return t

    def window(self, row: int = 0) -> tuple[float, float]:
        """(start, end) of the exposure of a row, seconds."""
        t0 = self.start_s + row * self.line_delay_s
        return t0, t0 + self.exposure_s


def _trapezoid_inverse_cdf(u: npt.ArrayLike, T: float, a: float, b: float) -> np.ndarray:
    """Inverse CDF of the trapezoid S(t): ramp up over [0, a], flat to T − b, ramp down to T."""
    area = T - 0.5 * (a + b)
    c1 = 0.5 * a / area  # CDF at the end of the opening ramp
    c2 = (T - b - 0.5 * a) / area  # CDF at the start of the closing ramp
    u = np.asarray(u, dtype=np.float64)
    t_up = np.sqrt(np.maximum(2.0 * a * u * area, 0.0)) if a > 0 else np.zeros_like(u)
    t_flat = 0.5 * a + u * area
    if b > 0:
        t_down = T - np.sqrt(np.maximum(2.0 * b * (1.0 - u) * area, 0.0))
    else:
        t_down = np.full_like(u, T)
    return np.where(u < c1, t_up, np.where(u <= c2, t_flat, t_down))


def flicker_exposure_factor(
    shutter: Shutter, frequency_hz: float, modulation: float, phase_rad: float, row_start_s: npt.ArrayLike
) -> np.ndarray:
    """Exact ∫S(t)(1 + m sin(2πft + φ))dt / ∫S dt for a box shutter opening at ``row_start_s``.

    = 1 + m·[cos(ω t0 + φ) − cos(ω (t0 + T) + φ)]/(ω T), ω = 2πf; → 1 + m sin(ω t0 + φ) as T → 0.
    """
    T = shutter.exposure_s
    w = 2 * math.pi * frequency_hz
    t0 = np.asarray(row_start_s, dtype=np.float64)
    if w * T < 1e-6:
        return 1.0 + modulation * np.sin(w * (t0 + 0.5 * T) + phase_rad)
    return 1.0 + modulation * (np.cos(w * t0 + phase_rad) - np.cos(w * (t0 + T) + phase_rad)) / (w * T)
