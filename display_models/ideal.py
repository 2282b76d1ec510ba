"""An ideal display: each pixel reconstructed with a named filter of service.engine.filters (separable 2-D).

c_k(x, y) = Σ_{r,c} D_k[r, c]·h((x − x_c)/p)·h((y − y_r)/p): the reconstruction of a sampled signal
Σ f(nT) h(x − nT) (Shannon 1949; Mitchell & Netravali 1988) with h normalised (∫h = 1,
service.engine.filters), so each pixel's light is drive·p² exactly.  A partition-of-unity filter (box,
tent, the Mitchell–Netravali line B + 2C = 1) gives a uniform field from a uniform image; others ripple at
the pixel frequency.  Filters with negative lobes (sinc,
Lanczos, Kaiser-windowed sinc, Catmull-Rom) emit negative "light" next to edges: a mathematical display,
not a physical one (``clip_negative`` clips it to zero, which then adds light).  E.g. a 30-wide
Kaiser-windowed sinc (Kaiser 1974): ``filter = "kaiser_sinc", filter_params = {"half_width": 15, "beta": 6}``.
Time: a hold display (display_models.timing.HoldTiming).

References
----------
Shannon, C. E. (1949). Communication in the presence of noise. *Proceedings of the IRE*, 37(1), 10–21.
https://doi.org/10.1109/JRPROC.1949.232969

Mitchell, D. P. & Netravali, A. N. (1988). Reconstruction filters in computer graphics. *Computer
Graphics (SIGGRAPH '88)*, 22(4), 221–228. https://doi.org/10.1145/378456.378514

Kaiser, J. F. (1974). Nonrecursive digital filter design using the I₀-sinh window function.
*Proceedings of the IEEE International Symposium on Circuits and Systems (ISCAS '74)*, 20–23.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from service.engine.filters import make_filter

from .colour_model import Basis
from .emission import DisplayModel, EmitterType
from .kernels import FilterKernel
from .timing import HoldTiming

__all__ = ["FilterDisplay"]


@dataclass
class FilterDisplay(DisplayModel):
    """An ideal display: every pixel's light spread by the separable filter ``filter_name`` (pixel units)."""

    rows: int
    columns: int
    pitch_m: float
    basis: Basis
    filter_name: str = "mitchell_netravali"
    filter_params: dict[str, float] = field(default_factory=dict)
    clip_negative: bool = False
    refresh_hz: float = 60.0
    strobe_duty: float = 1.0
    kind = "filter"
    hold: HoldTiming = field(init=False)

    def __post_init__(self) -> None:
        self.filt = make_filter(self.filter_name, **dict(self.filter_params))  # ValueError names the problem
        self.frame_period_s = 1.0 / self.refresh_hz
        self.hold = HoldTiming(self.frame_period_s, self.strobe_duty)
        k = FilterKernel(self.filt, self.pitch_m)
        self._emitters = [EmitterType(j, (0.0, 0.0), k, k) for j in range(3)]
        x = np.linspace(-float(self.filt.radius), float(self.filt.radius), 4001)
        self._negative = bool(np.any(np.asarray(self.filt(x)) < -1e-15))

    def emitters(self) -> list[EmitterType]:
        return self._emitters

    def render(self, drives: np.ndarray) -> list[np.ndarray]:
        p2 = self.pitch_m**2
        return [drives[..., k] * p2 for k in range(3)]

    def has_negative_lobes(self) -> bool:
        return self._negative

    def describe(self) -> dict[str, Any]:
        return {
            **super().describe(),
            "filter": self.filt.name,
            "filter_params": dict(self.filter_params),
            "filter_radius_px": float(self.filt.radius),
            "negative_lobes": self._negative,
            "clip_negative": self.clip_negative,
        }
