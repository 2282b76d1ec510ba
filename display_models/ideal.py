"""An ideal display: each pixel reconstructed with a named filter of service.engine.filters (separable 2-D).

c_k(x, y) = Σ_{r,c} D_k[r, c]·h((x − x_c)/p)·h((y − y_r)/p): the seed lecture's reconstruction
Σ f(nT) h(x − nT) with h normalised (∫h = 1, service.engine.filters), so each pixel's light is drive·p²
exactly.  A partition-of-unity filter (box, tent, the Mitchell–Netravali line B + 2C = 1) gives a uniform
field from a uniform image; others ripple at the pixel frequency.  Filters with negative lobes (sinc,
Lanczos, Kaiser-windowed sinc, Catmull-Rom) emit negative "light" next to edges: a mathematical display,
not a physical one (``clip_negative`` clips it to zero, which then adds light).  E.g. the lecture's
30-wide Kaiser-windowed sinc: ``filter = "kaiser_sinc", filter_params = {"half_width": 15, "beta": 6}``.
Time: a hold display (display_models.timing.HoldTiming).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from service.engine.filters import make_filter

from .emission import DisplayModel, EmitterType
from .kernels import FilterKernel
from .timing import HoldTiming


@dataclass
class FilterDisplay(DisplayModel):
    rows: int
    columns: int
    pitch_m: float
    basis: object
    filter_name: str = "mitchell_netravali"
    filter_params: dict = field(default_factory=dict)
    clip_negative: bool = False
    refresh_hz: float = 60.0
    strobe_duty: float = 1.0
    kind = "filter"
    hold: HoldTiming = field(init=False)

    def __post_init__(self):
        self.filt = make_filter(self.filter_name, **dict(self.filter_params))  # ValueError names the problem
        self.frame_period_s = 1.0 / self.refresh_hz
        self.hold = HoldTiming(self.frame_period_s, self.strobe_duty)
        k = FilterKernel(self.filt, self.pitch_m)
        self._emitters = [EmitterType(j, (0.0, 0.0), k, k) for j in range(3)]
        x = np.linspace(-float(self.filt.radius), float(self.filt.radius), 4001)
        self._negative = bool(np.any(np.asarray(self.filt(x)) < -1e-15))

    def emitters(self):
        return self._emitters

    def render(self, drives):
        p2 = self.pitch_m**2
        return [drives[..., k] * p2 for k in range(3)]

    def has_negative_lobes(self) -> bool:
        return self._negative

    def describe(self):
        return {
            **super().describe(),
            "filter": self.filt.name,
            "filter_params": dict(self.filter_params),
            "filter_radius_px": float(self.filt.radius),
            "negative_lobes": self._negative,
            "clip_negative": self.clip_negative,
        }
