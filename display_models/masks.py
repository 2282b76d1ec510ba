"""CRT phosphor patterns behind a shadow mask or an aperture grille (display-plane metres, origin at centre).

Each pattern gives, per primary k, a weight M_k(x, y) = 1/f_k on the phosphor of colour k and 0
elsewhere, where f_k is the fraction of the screen covered by colour k; so the mean of M_k over the
screen is exactly 1 and a uniform beam keeps its mean luminance (the mask's light loss is part of the
calibrated peak luminance).  The beam of colour k only lights its own phosphor (perfect convergence
and purity).

- :class:`ShadowMask` — delta triads: round phosphor dots on a triangular lattice of spacing a, the
  3-colouring colour = (i + 2j) mod 3 of lattice point (i·a + j·a/2, j·a·√3/2), so every dot's six
  neighbours alternate between the other two colours.  ``pitch_m`` is the quoted dot pitch, the distance
  between nearest dots of the same colour (along the diagonal): a = pitch/√3; the horizontal repeat of
  the pattern is (√3/2)·pitch (the dot pitch of a delta-gun tube is quoted along the diagonal: Keller 1997).
- :class:`ApertureGrille` — vertical R, G, B phosphor stripes; ``pitch_m`` is measured stripe to stripe
  of the same colour (one R-G-B triad), each stripe is open_fraction·pitch/3 wide.

Dot (or stripe) (0, 0) — red — is centred on the screen centre plus ``offset_m``.

References
----------
Law, H. B. (1951). A three-gun shadow-mask color kinescope. *Proceedings of the IRE*, 39(10), 1186–1194.
https://doi.org/10.1109/JRPROC.1951.273604

Keller, P. A. (1997). *The Cathode-Ray Tube: Technology, History, and Applications*. Palisades Press.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

__all__ = ["MAX_DOT_FRACTION", "ApertureGrille", "ShadowMask"]

MAX_DOT_FRACTION = math.pi / (2.0 * math.sqrt(3.0))  # touching dots on a triangular lattice: 0.9069


@dataclass(frozen=True)
class ShadowMask:
    """Delta-triad phosphor dots of quoted dot pitch ``pitch_m`` (metres); see the module docs."""

    pitch_m: float
    open_fraction: float = 0.6  # fraction of the screen covered by phosphor dots (all colours)
    offset_m: tuple[float, float] = (0.0, 0.0)
    kind = "shadow_mask"

    def __post_init__(self) -> None:
        if not 0 < self.open_fraction <= MAX_DOT_FRACTION:
            raise ValueError(f"shadow-mask open_fraction must lie in (0, {MAX_DOT_FRACTION:.4f}] (touching dots)")

    @property
    def spacing_m(self) -> float:
        """Nearest-neighbour dot spacing a = pitch/√3 (metres)."""
        return self.pitch_m / math.sqrt(3.0)

    @property
    def dot_radius_m(self) -> float:
        """Dot radius r from open_fraction = πr²/(a²√3/2)."""
        a = self.spacing_m
        return a * math.sqrt(self.open_fraction * math.sqrt(3.0) / (2.0 * math.pi))

    @property
    def horizontal_period_m(self) -> float:
        """Period of the pattern's projection onto x (its column average): (√3/2)·pitch."""
        return 0.5 * math.sqrt(3.0) * self.pitch_m

    def colour_at(self, x: npt.ArrayLike, y: npt.ArrayLike) -> np.ndarray:
        """(colour index 0..2, or −1 off the phosphor) at display-plane points (metres)."""
        a = self.spacing_m
        hr = a * math.sqrt(3.0) / 2.0
        xs = np.asarray(x, dtype=np.float64) - self.offset_m[0]
        ys = np.asarray(y, dtype=np.float64) - self.offset_m[1]
        j0 = np.floor(ys / hr)
        best = np.full(np.broadcast(xs, ys).shape, np.inf)
        colour = np.zeros(best.shape, dtype=np.int64)
        for dj in (0.0, 1.0):
            j = j0 + dj
            i = np.round((xs - j * a / 2.0) / a)
            d2 = (xs - (i * a + j * a / 2.0)) ** 2 + (ys - j * hr) ** 2
            better = d2 < best
            best = np.where(better, d2, best)
            colour = np.where(better, np.mod(i + 2 * j, 3).astype(np.int64), colour)
        out: np.ndarray = np.where(best < self.dot_radius_m**2, colour, -1)
        return out

    def weights(self, x: npt.ArrayLike, y: npt.ArrayLike) -> np.ndarray:
        """(..., 3) M_k(x, y): 1/f_k = 3/open_fraction on colour k's dots, 0 elsewhere."""
        c = self.colour_at(x, y)
        result: np.ndarray = (c[..., None] == np.arange(3)) * (3.0 / self.open_fraction)
        return result


@dataclass(frozen=True)
class ApertureGrille:
    """Vertical R, G, B phosphor stripes of triad pitch ``pitch_m`` (metres); see the module docs."""

    pitch_m: float
    open_fraction: float = 0.8  # stripe width / (pitch/3)
    offset_m: tuple[float, float] = (0.0, 0.0)
    kind = "aperture_grille"

    def __post_init__(self) -> None:
        if not 0 < self.open_fraction <= 1.0:
            raise ValueError("aperture-grille open_fraction must lie in (0, 1]")

    @property
    def horizontal_period_m(self) -> float:
        """Period of the pattern along x: the triad pitch (metres)."""
        return self.pitch_m

    def colour_at(self, x: npt.ArrayLike, y: npt.ArrayLike) -> np.ndarray:
        """(colour index 0..2, or −1 between stripes) at display-plane points (metres)."""
        s = self.pitch_m / 3.0
        xs = np.asarray(x, dtype=np.float64) - self.offset_m[0]
        m = np.round(xs / s)
        inside = np.abs(xs - m * s) < 0.5 * self.open_fraction * s
        c = np.mod(m, 3).astype(np.int64)
        out = np.where(inside, c, -1)
        return np.broadcast_to(out, np.broadcast(xs, np.asarray(y)).shape)

    def weights(self, x: npt.ArrayLike, y: npt.ArrayLike) -> np.ndarray:
        """(..., 3) M_k(x, y): 3/open_fraction on colour k's stripes, 0 elsewhere."""
        c = self.colour_at(x, y)
        result: np.ndarray = (c[..., None] == np.arange(3)) * (3.0 / self.open_fraction)
        return result

    def stripe_coverage(self, x0: npt.ArrayLike, x1: npt.ArrayLike, colour: int) -> np.ndarray:
        """Exact length of colour-``colour`` phosphor within [x0, x1] (metres), for test references."""
        s = self.pitch_m / 3.0
        w = self.open_fraction * s
        a0 = np.asarray(x0, dtype=np.float64) - self.offset_m[0]
        a1 = np.asarray(x1, dtype=np.float64) - self.offset_m[0]
        # stripe m (colour m mod 3) covers [m s − w/2, m s + w/2]; the covered length of a periodic
        # box train up to u is F(u) = q·w + clip(v − q·P, 0, w), v = u + w/2 − c·s, q = floor(v/P)
        P = self.pitch_m

        def F(u: np.ndarray) -> np.ndarray:
            v = u + 0.5 * w - colour * s
            q = np.floor(v / P)
            return q * w + np.clip(v - q * P, 0.0, w)  # floor and remainder from one division (consistent)

        result: np.ndarray = F(a1) - F(a0)
        return result
