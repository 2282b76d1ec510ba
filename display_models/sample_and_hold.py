"""Sample-and-hold displays: the zero-order hold in time (a DAC) and in space (an LCD's box pixels).

1-D (a DAC): sample n is held for 1/f_s, x(t) = x_n for n ≤ t·f_s < n + 1.  This reconstruction is the
convolution of the impulse train with a box of width 1/f_s, so its frequency response is
H(f) = sinc(f/f_s)·e^{−iπf/f_s}, |H| = |sinc(f/f_s)| (np.sinc: sin(πx)/(πx)), 2/π = 0.637 (−3.92 dB) at
the Nyquist frequency f_s/2 (the zero-order hold of D/A conversion: Oppenheim & Schafer 2010).

2-D (a panel): pixel (i, j) emits its drive uniformly over a centred square of side
pitch·√fill_factor and nothing elsewhere (coefficient = linear drive inside the square, so the square
shines at the pixel's luminance and the spatial mean is fill_factor × the pixel luminance).  In time each
frame is held for the frame period (optionally strobed: display_models.timing.HoldTiming), so content
moving at v px/s viewed by an eye that tracks it smears over v × d·T pixels (Kurita 2001).

References
----------
Oppenheim, A. V. & Schafer, R. W. (2010). *Discrete-Time Signal Processing*, 3rd ed. Pearson.

Kurita, T. (2001). Moving picture quality improvement for hold-type AM-LCDs. *SID Symposium Digest of
Technical Papers*, 32(1), 986–989.

Farrell, J. E., Ng, G., Ding, X., Larson, K. & Wandell, B. A. (2008). A display simulation toolbox for
image quality evaluation. *Journal of Display Technology*, 4(2), 262–270.
https://doi.org/10.1109/JDT.2008.918819
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from .colour_model import Basis
from .emission import DisplayEmission, DisplayModel, EmitterType
from .kernels import BoxKernel
from .timing import HoldTiming

__all__ = ["SampleAndHold", "zero_order_hold", "zoh_frequency_response", "zoh_magnitude"]


# ---------------------------------------------------------------- 1-D: the DAC's zero-order hold
def zero_order_hold(samples: npt.ArrayLike, sample_rate_hz: float, t: npt.ArrayLike) -> np.ndarray:
    """The held signal x(t) = samples[floor(t·f_s)] for 0 ≤ t < N/f_s, 0 outside (t in seconds)."""
    x = np.asarray(samples, dtype=np.float64)
    n = np.floor(np.asarray(t, dtype=np.float64) * sample_rate_hz).astype(np.int64)
    ok = (n >= 0) & (n < x.size)
    return np.where(ok, x[np.clip(n, 0, max(x.size - 1, 0))], 0.0)


def zoh_frequency_response(f: npt.ArrayLike, sample_rate_hz: float) -> np.ndarray:
    """H(f) = sinc(f/f_s)·exp(−iπ f/f_s): the hold's transfer function (complex; delay of half a sample)."""
    u = np.asarray(f, dtype=np.float64) / sample_rate_hz
    result: np.ndarray = np.sinc(u) * np.exp(-1j * math.pi * u)
    return result


def zoh_magnitude(f: npt.ArrayLike, sample_rate_hz: float) -> np.ndarray:
    """|H(f)| = |sinc(f/f_s)| (2/π at f = f_s/2)."""
    return np.abs(np.sinc(np.asarray(f, dtype=np.float64) / sample_rate_hz))


# ---------------------------------------------------------------- 2-D: box pixels held for a frame
@dataclass
class SampleAndHold(DisplayModel):
    """Box pixels of side pitch·√fill_factor, held (optionally strobed) for each frame.

    Parameters
    ----------
    rows, columns : int
    pitch_m : float
        Pixel pitch, metres.
    basis : colour_model.Basis
        Spectral primaries (+ ambient) in absolute units.
    fill_factor : float
        Emitting fraction of the pixel area (centred square).
    refresh_hz : float
        Frames per second; the frame period T = 1/refresh_hz.
    strobe_duty : float
        Backlight on-time fraction d of each frame (1 = full hold); the light is 1/d brighter while on.
    """

    rows: int
    columns: int
    pitch_m: float
    basis: Basis
    fill_factor: float = 1.0
    refresh_hz: float = 60.0
    strobe_duty: float = 1.0
    kind = "sample_and_hold"
    hold: HoldTiming = field(init=False)

    def __post_init__(self) -> None:
        self.frame_period_s = 1.0 / self.refresh_hz
        self.hold = HoldTiming(self.frame_period_s, self.strobe_duty)
        side = self.pitch_m * math.sqrt(self.fill_factor)
        self._emitters = [EmitterType(k, (0.0, 0.0), BoxKernel(side), BoxKernel(side)) for k in range(3)]

    def emitters(self) -> list[EmitterType]:
        return self._emitters

    def render(self, drives: np.ndarray) -> list[np.ndarray]:
        return [drives[..., k] for k in range(3)]

    @property
    def pixel_emission_area_m2(self) -> float:
        """The active square's area p²·fill_factor: each pixel emits its luminance over it."""
        return self.pitch_m**2 * self.fill_factor

    def describe(self) -> dict[str, Any]:
        return {
            **super().describe(),
            "fill_factor": self.fill_factor,
            "strobe_duty": self.strobe_duty,
            "persistence_s": self.hold.persistence_s,
        }

    def scene(self, linear_rgb: np.ndarray, **kw: Any) -> DisplayEmission:
        """The continuous emitted light of linear drives (rows, columns, 3) in [0, 1]."""
        return DisplayEmission(self, linear_rgb, **kw)
