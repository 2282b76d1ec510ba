"""Subpixel panels (LCD/OLED): each pixel's primaries come from separate subpixels, each a box aperture at
its own position.

Layouts (cell positions in units of the pixel pitch p, from the pixel centre; x right):

- ``rgb_stripe``: three vertical cells p/3 wide, R at −p/3, G at 0, B at +p/3.
- ``bgr_stripe``: the same with B and R exchanged.
- ``delta``: the RGB stripe cells, even rows shifted −p/4 and odd rows +p/4 (half a pixel between rows),
  so R, G, B form triangles across neighbouring rows.
- ``pentile_rgbg``: two cells p/2 wide per pixel, a red or blue cell on the left (red where row + column
  is even, blue where odd: the RGBG checkerboard) and a green cell on the right.  Each pixel's missing
  primary is rendered by the nearest cell of that colour in its row — the one on its left, or on its right
  at the left edge (box-filter subpixel rendering), so each red or blue cell carries about two pixels'
  worth of that primary and no light is lost.

The emitting aperture of a cell is a centred box of (aperture_x·cell width) × (aperture_y·cell height).
A cell emits (Σ of the drives it renders)·p²/(aperture area) inside its aperture, so a pixel's light of
each primary (∫ c_k dA = drive·p²) is independent of the apertures, and a uniform full-white field has
mean luminance equal to the peak luminance.

References
----------
Elliott, C. H. B., Credelle, T. L., Han, S., Im, M. H., Higgins, M. F. & Higgins, P. (2003).
Development of the PenTile Matrix™ color AMLCD subpixel architecture and rendering algorithms.
*Journal of the Society for Information Display*, 11(1), 89–98.

Platt, J. C. (2000). Optimal filtering for patterned displays. *IEEE Signal Processing Letters*, 7(7),
179–181. https://doi.org/10.1109/97.847362

Farrell, J. E., Ng, G., Ding, X., Larson, K. & Wandell, B. A. (2008). A display simulation toolbox for
image quality evaluation. *Journal of Display Technology*, 4(2), 262–270.
https://doi.org/10.1109/JDT.2008.918819
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, cast

import numpy as np

from .colour_model import Basis
from .emission import DisplayModel, EmitterType
from .kernels import BoxKernel
from .timing import HoldTiming

__all__ = ["LAYOUTS", "SubpixelPanel"]

#: Which pixels have a cell: None (all), ("row", parity) or ("checker", parity of row + column).
_Where = tuple[str, int] | None

LAYOUTS = ("rgb_stripe", "bgr_stripe", "delta", "pentile_rgbg")


@dataclass
class SubpixelPanel(DisplayModel):
    """A subpixel panel (hold display); see the module docs for the layouts."""

    rows: int
    columns: int
    pitch_m: float
    basis: Basis
    layout: str = "rgb_stripe"
    aperture: tuple[float, float] = (0.8, 0.9)
    refresh_hz: float = 60.0
    strobe_duty: float = 1.0
    kind = "subpixel"
    hold: HoldTiming = field(init=False)

    def __post_init__(self) -> None:
        if self.layout not in LAYOUTS:
            raise ValueError(f"unknown layout {self.layout!r}; known: {', '.join(LAYOUTS)}")
        self.frame_period_s = 1.0 / self.refresh_hz
        self.hold = HoldTiming(self.frame_period_s, self.strobe_duty)
        p = self.pitch_m
        ax, ay = self.aperture
        self._emitters: list[EmitterType] = []
        self._rules: list[tuple[int, _Where, float]] = []  # per emitter: (primary, where, amplitude scale)
        if self.layout in ("rgb_stripe", "bgr_stripe"):
            order = (0, 1, 2) if self.layout == "rgb_stripe" else (2, 1, 0)
            for pos, k in enumerate(order):
                self._add(k, ((pos - 1) * p / 3.0, 0.0), p / 3.0, p, None)
        elif self.layout == "delta":
            for parity, shift in ((0, -0.25 * p), (1, 0.25 * p)):
                for pos, k in enumerate((0, 1, 2)):
                    self._add(k, ((pos - 1) * p / 3.0 + shift, 0.0), p / 3.0, p, ("row", parity))
        else:  # pentile_rgbg
            self._add(0, (-0.25 * p, 0.0), p / 2.0, p, ("checker", 0))
            self._add(2, (-0.25 * p, 0.0), p / 2.0, p, ("checker", 1))
            self._add(1, (0.25 * p, 0.0), p / 2.0, p, None)

    def _add(self, k: int, offset: tuple[float, float], cell_w: float, cell_h: float, where: _Where) -> None:
        w, h = self.aperture[0] * cell_w, self.aperture[1] * cell_h
        self._emitters.append(EmitterType(k, offset, BoxKernel(w), BoxKernel(h)))
        self._rules.append((k, where, self.pitch_m**2 / (w * h)))

    def emitters(self) -> list[EmitterType]:
        return self._emitters

    def _where(self, where: _Where) -> np.ndarray:
        r = np.arange(self.rows)[:, None]
        c = np.arange(self.columns)[None, :]
        if where is None:
            return np.ones((self.rows, self.columns), dtype=bool)
        if where[0] == "row":
            return np.broadcast_to((r % 2) == where[1], (self.rows, self.columns))
        result: np.ndarray = ((r + c) % 2) == where[1]
        return result

    @staticmethod
    def pentile_render(d: np.ndarray, has: np.ndarray) -> np.ndarray:
        """Drives of one primary (rows, columns) gathered onto the cells that exist (``has``): each pixel
        without a cell adds its drive to the cell on its left, or on its right in column 0."""
        out = np.where(has, d, 0.0)
        missing = ~has
        left = np.zeros_like(missing)
        left[:, 1:] = missing[:, 1:]
        out[:, :-1] += np.where(left[:, 1:], d[:, 1:], 0.0)  # to the left neighbour
        first = missing[:, 0]
        if d.shape[1] > 1:
            out[first, 1] += d[first, 0]  # column 0 goes right
        else:
            out[first, 0] += d[first, 0]  # a one-column panel keeps it
        return out

    def render(self, drives: np.ndarray) -> list[np.ndarray]:
        out = []
        for k, where, scale in self._rules:
            d = drives[..., k]
            if self.layout == "pentile_rgbg" and where is not None:
                a = self.pentile_render(d, self._where(where))
            else:
                a = np.where(self._where(where), d, 0.0)
            out.append(a * scale)
        return out

    def describe(self) -> dict[str, Any]:
        return {
            **super().describe(),
            "layout": self.layout,
            "aperture": list(self.aperture),
            "strobe_duty": self.strobe_duty,
            "persistence_s": self.hold.persistence_s,
            "subpixels": [
                {
                    "primary": "RGB"[e.primary],
                    "offset_px": [e.offset_m[0] / self.pitch_m, e.offset_m[1] / self.pitch_m],
                    "size_px": [
                        cast(BoxKernel, e.kx).width_m / self.pitch_m,
                        cast(BoxKernel, e.ky).width_m / self.pitch_m,
                    ],
                }
                for e in self._emitters[:6]
            ],
        }
