"""Temporal models of displays (time t in seconds; t = 0 is the start of frame 0).

Hold displays (LCD, OLED, the ideal filter display): frame n (n = floor(t/T), T = 1/refresh) is held
for the whole frame; an optional backlight strobe lights it only during [0, d·T) of each frame
(duty d), d⁻¹ times brighter, so ``peak_luminance_cd_m2`` is always the *time-averaged* luminance of
full white.  Persistence d·T: a tracked object moving at v px/s smears over v·d·T pixels
(the hold-type motion blur of Kurita 2001 and Pan, Feng & Daly 2005: 16.7 ms at 60 Hz; 1 ms at
1000 px/s = 1 px).  Liquid-crystal
transition times are not modelled (the hold is instantaneous at the frame boundary).

Scanned displays (CRT): the beam excites pixel (r, c) at t_rc = r·T_line + c·T_pix of every frame
(T_line = T(1 − vertical_blanking)/rows, T_pix = T_line(1 − horizontal_blanking)/columns), dwelling
T_pix, and each phosphor responds with an exponential decay of time constant τ (the phosphor impulse
response (1/τ)e^{−s/τ}: the emitted light is the beam's excitation convolved with it, Keller 1997).  The response
to one dwell (a box of length T_pix) is, with ∫h = 1,

    h(s) = (1 − e^{−s/τ})/T_pix                              0 ≤ s < T_pix
    h(s) = e^{−(s − T_pix)/τ}·(1 − e^{−T_pix/τ})/T_pix         s ≥ T_pix

and in the periodic steady state (the same content every frame) the light is T·h_per(s),
h_per(s) = Σ_{n≥0} h(s + nT), s = (t − t_rc) mod T, whose mean over a frame is exactly 1: the
frame-averaged image is the spatial spot image, whatever τ.  All exponentials are written with
expm1 so τ ≪ T_pix (a box of light during the dwell) and τ ≫ T (an almost steady glow) are both exact.

References
----------
Kurita, T. (2001). Moving picture quality improvement for hold-type AM-LCDs. *SID Symposium Digest of
Technical Papers*, 32(1), 986–989.

Pan, H., Feng, X.-F. & Daly, S. (2005). LCD motion blur modeling and analysis. *Proceedings of the IEEE
International Conference on Image Processing (ICIP 2005)*, vol. 2, 21–24.

Keller, P. A. (1997). *The Cathode-Ray Tube: Technology, History, and Applications*. Palisades Press.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = ["HoldTiming", "PhosphorResponse", "ScanTiming"]


@dataclass(frozen=True)
class HoldTiming:
    """Frame period (s) and backlight strobe duty cycle (0 < d ≤ 1; 1 = full hold)."""

    frame_period_s: float
    strobe_duty: float = 1.0

    @property
    def persistence_s(self) -> float:
        """Time each frame is visible: d·T (the hold time of the motion-blur formula)."""
        return self.strobe_duty * self.frame_period_s

    @property
    def varies_in_time(self) -> bool:
        return self.strobe_duty < 1.0

    def factor(self, t: npt.ArrayLike) -> np.ndarray:
        """Instantaneous light relative to the time average: 1/d during [nT, nT + dT), 0 otherwise."""
        if self.strobe_duty >= 1.0:
            return np.ones(np.shape(t))
        T = self.frame_period_s
        phase = np.mod(np.asarray(t, dtype=np.float64), T)
        out: np.ndarray = np.where(phase < self.strobe_duty * T, 1.0 / self.strobe_duty, 0.0)
        return out

    def frame_index(self, t: npt.ArrayLike) -> np.ndarray:
        """Frame n = floor(t/T) shown at times t (s)."""
        return np.floor(np.asarray(t, dtype=np.float64) / self.frame_period_s).astype(np.int64)


def _one_minus_exp_over(x: npt.ArrayLike, scale: float) -> np.ndarray:
    """(1 − e^{−x/τ})/x with the limit 1/τ at x = 0 (``scale`` = τ)."""
    xa = np.asarray(x, dtype=np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        v = -np.expm1(-xa / scale) / xa
    out: np.ndarray = np.where(xa > 0, v, 1.0 / scale)
    return out


@dataclass(frozen=True)
class PhosphorResponse:
    """Exponential phosphor (time constant τ, s) excited by a dwell of T_pix seconds each frame period T."""

    tau_s: float
    dwell_s: float
    frame_period_s: float

    def single(self, s: npt.ArrayLike) -> np.ndarray:
        """h(s): light (per unit excitation energy, 1/s) at time s after the start of one dwell; ∫h ds = 1."""
        sa = np.asarray(s, dtype=np.float64)
        tau, tp = self.tau_s, self.dwell_s
        rise = -np.expm1(-np.maximum(sa, 0.0) / tau) / tp if tp > 0 else np.zeros_like(sa)
        decay = np.exp(-np.maximum(sa - tp, 0.0) / tau) * _one_minus_exp_over(tp, tau)
        out: np.ndarray = np.where(sa < 0, 0.0, np.where(sa < tp, rise, decay))
        return out

    def periodic(self, s: npt.ArrayLike) -> np.ndarray:
        """T·h_per(s) for s = (t − t_rc) mod T ∈ [0, T): light relative to its frame average (mean 1)."""
        T, tau, tp = self.frame_period_s, self.tau_s, self.dwell_s
        sm = np.mod(np.asarray(s, dtype=np.float64), T)
        # Σ_{n≥1} h(s + nT) = e^{−(s + T − T_pix)/τ}·(1 − e^{−T_pix/τ})/T_pix / (1 − e^{−T/τ})
        tail = np.exp(-(sm + T - tp) / tau) * _one_minus_exp_over(tp, tau) / (-math.expm1(-T / tau))
        result: np.ndarray = T * (self.single(sm) + tail)
        return result

    def past_frames(self, s: npt.ArrayLike, j: int) -> np.ndarray:
        """T·h(s + jT): the light now from the excitation j frames ago (s ∈ [0, T), j ≥ 0)."""
        return self.frame_period_s * self.single(np.asarray(s, dtype=np.float64) + j * self.frame_period_s)

    def tail_after(self, s: npt.ArrayLike, J: int) -> np.ndarray:
        """T·Σ_{j≥J} h(s + jT) (J ≥ 1): light from excitations J or more frames ago (periodic content)."""
        T, tau, tp = self.frame_period_s, self.tau_s, self.dwell_s
        sa = np.asarray(s, dtype=np.float64)
        out: np.ndarray = T * np.exp(-(sa + J * T - tp) / tau) * _one_minus_exp_over(tp, tau) / (-math.expm1(-T / tau))
        return out

    def frames_needed(self, tol: float = 1e-12) -> int:
        """Frames J after which the remaining light e^{−JT/τ} is below ``tol`` (at least 1)."""
        return max(1, int(math.ceil(self.tau_s * math.log(1.0 / tol) / self.frame_period_s)))


@dataclass(frozen=True)
class ScanTiming:
    """Raster scan of a CRT: line and pixel times from the frame period and the blanking fractions."""

    frame_period_s: float
    rows: int
    columns: int
    vertical_blanking: float = 0.05
    horizontal_blanking: float = 0.2

    @property
    def line_time_s(self) -> float:
        """T(1 − vertical_blanking)/rows, seconds."""
        return self.frame_period_s * (1.0 - self.vertical_blanking) / self.rows

    @property
    def pixel_time_s(self) -> float:
        """T_line(1 − horizontal_blanking)/columns, seconds."""
        return self.line_time_s * (1.0 - self.horizontal_blanking) / self.columns

    def excitation_times(self) -> np.ndarray:
        """(rows, columns) start of the beam's dwell on each pixel within a frame, seconds."""
        r = np.arange(self.rows)[:, None]
        c = np.arange(self.columns)[None, :]
        return r * self.line_time_s + c * self.pixel_time_s
