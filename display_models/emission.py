"""A display's continuous emitted light as a :class:`service.engine.scenes.Scene`.

Display-plane coordinates follow the sensor convention: metres, origin at the panel centre, x right,
y up; pixel (row 0, column 0) is at the top left, its centre at x = −(W − 1)/2·p, y = +(H − 1)/2·p.
Time t in seconds, t = 0 at the start of frame 0 (the beam at the top-left pixel of a CRT).

The emitted spectral radiance is L(x, t, λ) = Σ_k c_k(x, t)·B_k(λ) (display_models.colour_model):
the scene's ``spectral_basis`` is (B_R, B_G, B_B[, B_ambient]) and ``radiance`` returns the
coefficients c_k (dimensionless) as its channels, so any wavelength integral against the basis is exact.

Every display model is a set of *emitter types* s — a primary k_s, an offset from the pixel centre and
a separable profile k_x(x)·k_y(y) (display_models.kernels) — with a per-pixel amplitude A_s[r, c]
rendered from the frame's linear drives, and, for a CRT, a phosphor time response and a mask:

    c_k(x, t) = M_k(x) · Σ_{s: k_s = k} Σ_{r,c} A_s[r, c](frame) · q_s(r, c, t) · k_x(x − x_c − o_x) k_y(y − y_r − o_y)

with q_s the temporal factor (hold/strobe or phosphor, mean 1 over a frame) and M_k the phosphor mask
(mean 1).  The ambient coefficient is 1 on the panel and 0 off it (a Lambertian screen reflecting the
room's light, display_models.colour_model.ambient_reflection).

Modes: ``time_varying`` (the scene varies in time where the display does: strobe, scan, motion,
tracking), ``frame_average`` (the exact average over one frame period, a static scene: the periodic
steady state makes it independent of where the frame starts), and ``instant`` (the instantaneous
emission at one time t, a static scene).  Content motion: frame n shows the image translated by
v·n·T pixels (bilinear resampling, black outside); tracking: the observer (eye or camera) moves with
velocity u px/s, so the light it sees at its coordinate x at time t is the display's at x + u·p·t.

The model follows the display simulation of ISETCam/ISETBio (spectral primaries, a transfer curve and
a per-primary subpixel intensity map: Farrell et al. 2008), extended in time (hold and strobe, Kurita
2001; raster scan and phosphor decay, Keller 1997).

References
----------
Farrell, J. E., Ng, G., Ding, X., Larson, K. & Wandell, B. A. (2008). A display simulation toolbox for
image quality evaluation. *Journal of Display Technology*, 4(2), 262–270.
https://doi.org/10.1109/JDT.2008.918819

Kurita, T. (2001). Moving picture quality improvement for hold-type AM-LCDs. *SID Symposium Digest of
Technical Papers*, 32(1), 986–989.

Keller, P. A. (1997). *The Cathode-Ray Tube: Technology, History, and Applications*. Palisades Press.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
from scipy import ndimage

from service.engine.scenes import Scene
from service.engine.spectra import Spectrum

from .colour_model import Basis
from .kernels import Kernel1D
from .masks import ApertureGrille, ShadowMask
from .timing import HoldTiming, PhosphorResponse, ScanTiming

__all__ = ["CHUNK_ELEMENTS", "MAX_PAST_FRAMES", "DisplayEmission", "DisplayModel", "EmitterType"]

CHUNK_ELEMENTS = 1 << 21  # (samples × window) elements per vectorised block: bounds working memory
MAX_PAST_FRAMES = 64  # CRT with moving content: explicit past frames before the periodic tail


@dataclass(frozen=True)
class EmitterType:
    """Geometry of one kind of emitter (a primary's box pixel, subpixel or beam spot)."""

    primary: int  # 0, 1, 2 = R, G, B
    offset_m: tuple[float, float]  # (o_x, o_y) from the pixel centre, metres
    kx: Kernel1D
    ky: Kernel1D
    phosphor: PhosphorResponse | None = None


class DisplayModel:
    """Base class of the display models: geometry, basis, timing; subclasses define emitters and render()."""

    kind = "display"
    rows: int
    columns: int
    pitch_m: float
    basis: Basis
    frame_period_s: float
    hold: HoldTiming | None = None
    scan: ScanTiming | None = None
    mask: ShadowMask | ApertureGrille | None = None
    clip_negative = False

    def emitters(self) -> list[EmitterType]:  # pragma: no cover - abstract
        """The emitter types, in the order of :meth:`render`'s amplitude arrays."""
        raise NotImplementedError

    def render(self, drives: np.ndarray) -> list[np.ndarray]:  # pragma: no cover - abstract
        """Amplitude arrays (rows, columns), one per emitter type, from linear drives (rows, columns, 3)."""
        raise NotImplementedError

    @property
    def pixel_emission_area_m2(self) -> float:
        """∫ over a pixel's emitters of c_k per unit drive (m²): p² (light conserved per pixel) unless stated."""
        return self.pitch_m**2

    @property
    def panel_half_extent_m(self) -> tuple[float, float]:
        """Half width and half height of the panel, metres."""
        return 0.5 * self.columns * self.pitch_m, 0.5 * self.rows * self.pitch_m

    def has_negative_lobes(self) -> bool:
        """True if an emitter profile takes negative values (an ideal sinc-like display)."""
        return False

    def describe(self) -> dict[str, Any]:
        """The model's parameters for responses (JSON-ready)."""
        return {
            "kind": self.kind,
            "rows": self.rows,
            "columns": self.columns,
            "pitch_m": self.pitch_m,
            "frame_period_s": self.frame_period_s,
        }


class DisplayEmission(Scene):
    """Emitted light of a display model showing drives (rows, columns, 3) — see the module docs."""

    units = "dimensionless coefficients of spectral_basis (W·sr⁻¹·m⁻²·nm⁻¹ per unit)"

    def __init__(
        self,
        model: DisplayModel,
        drives: np.ndarray,
        *,
        motion_px_s: Sequence[float] = (0.0, 0.0),
        tracking_px_s: Sequence[float] = (0.0, 0.0),
        mode: str = "time_varying",
        instant_s: float | None = None,
        ambient: bool = False,
    ) -> None:
        self.model = model
        self.drives = np.ascontiguousarray(drives, dtype=np.float64)
        self.motion = (float(motion_px_s[0]), float(motion_px_s[1]))
        self.tracking = (float(tracking_px_s[0]), float(tracking_px_s[1]))
        self.mode = mode
        self.instant_s = instant_s
        self.ambient = bool(ambient)
        self._emitters = model.emitters()
        self._frames: dict[int, list[np.ndarray]] = {}
        self._static: list[np.ndarray] | None = None
        if mode not in ("time_varying", "frame_average", "instant"):
            raise ValueError(f"unknown mode {mode!r}")
        if mode == "frame_average" and (self.moving or self.tracked):
            raise ValueError("the frame average is static only without content motion or tracking")
        if mode == "instant" and instant_s is None:
            raise ValueError("instant mode needs instant_s")
        if mode == "frame_average" or (mode == "time_varying" and not self._time_dependent()):
            self._static = self._amplitudes(0)
        elif mode == "instant" and instant_s is not None:  # (instant_s None was refused above)
            self._static = self._instant_amplitudes(float(instant_s))

    # ------------------------------------------------------------ Scene interface
    @property
    def moving(self) -> bool:
        """True when the content moves (frame n is translated by v·n·T)."""
        return any(self.motion)

    @property
    def tracked(self) -> bool:
        """True when the observer's gaze moves over the display."""
        return any(self.tracking)

    def _instant_time(self) -> float:
        """The time (s) of an "instant" mode emission."""
        if self.instant_s is None:  # pragma: no cover - refused by __init__
            raise ValueError("instant mode needs instant_s")
        return self.instant_s

    def _time_dependent(self) -> bool:
        m = self.model
        return self.moving or self.tracked or m.scan is not None or (m.hold is not None and m.hold.varies_in_time)

    @property
    def varies_in(self) -> frozenset[str]:
        if self.mode == "time_varying" and self._time_dependent():
            return frozenset({"time"})
        return frozenset()

    @property
    def spectral_basis(self) -> tuple[Spectrum, ...]:
        """(B_R, B_G, B_B[, B_ambient]) in W·sr⁻¹·m⁻²·nm⁻¹ per unit coefficient."""
        return self.model.basis.spectra if self.ambient else self.model.basis.spectra[:3]

    @property
    def channels(self) -> int:
        return 4 if self.ambient else 3

    def radiance(
        self,
        x: np.ndarray,
        y: np.ndarray,
        t: np.ndarray | float | None = None,
        wavelength_nm: np.ndarray | None = None,
        direction: np.ndarray | None = None,
    ) -> np.ndarray:
        """Basis coefficients (..., K) at display-plane points (metres) and times t (seconds; None = 0).

        With ``wavelength_nm`` the spectral radiance Σ_k c_k B_k(λ) (W·sr⁻¹·m⁻²·nm⁻¹) instead.
        """
        x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
        shape = x.shape
        xf, yf = x.reshape(-1), y.reshape(-1)
        if self._static is not None:
            tf = None
            if self.mode == "instant" and self.tracked:
                xf = xf + self.tracking[0] * self.model.pitch_m * self._instant_time()
                yf = yf + self.tracking[1] * self.model.pitch_m * self._instant_time()
            out = self._field(xf, yf, self._static)
        else:
            tf = (
                np.zeros(xf.shape) if t is None else np.broadcast_to(np.asarray(t, dtype=np.float64), shape).reshape(-1)
            )
            if self.tracked:
                xf = xf + self.tracking[0] * self.model.pitch_m * tf
                yf = yf + self.tracking[1] * self.model.pitch_m * tf
            out = self._time_field(xf, yf, tf)
        out = self._finish(out, xf, yf)
        out = out.reshape(shape + (out.shape[-1],))
        if wavelength_nm is not None:
            lam = np.broadcast_to(np.asarray(wavelength_nm, dtype=np.float64), shape)
            vals = np.stack([b(lam) for b in self.spectral_basis], axis=-1)
            result: np.ndarray = np.sum(out * vals, axis=-1)
            return result
        return out

    def radiance_range(self) -> tuple[float, float]:
        """A bound (lo, hi) on the coefficients."""
        m = self.model
        dmax = float(self.drives.max()) if self.drives.size else 0.0
        peak_k = 0.0
        for e in self._emitters:
            kx = float(np.max(np.abs(e.kx.value(np.linspace(-e.kx.radius_m, e.kx.radius_m, 257)))))
            ky = float(np.max(np.abs(e.ky.value(np.linspace(-e.ky.radius_m, e.ky.radius_m, 257)))))
            nx = 2.0 * e.kx.radius_m / m.pitch_m + 1.0
            ny = 2.0 * e.ky.radius_m / m.pitch_m + 1.0
            peak_k = max(peak_k, kx * ky * nx * ny)
        amp = max((float(np.max(np.abs(a))) for a in self._amplitudes(0)), default=0.0) if dmax > 0 else 0.0
        hi = amp * peak_k * (1.0 if m.mask is None else 3.0 / m.mask.open_fraction)
        if m.scan is not None:
            ph = [e.phosphor for e in self._emitters if e.phosphor is not None]
            hi *= max(float(np.max(p.periodic(np.linspace(0, p.frame_period_s, 4097)))) for p in ph)
        elif m.hold is not None and m.hold.strobe_duty < 1:
            hi /= m.hold.strobe_duty
        if self.ambient:
            hi = max(hi, 1.0)
        lo = -hi if (m.has_negative_lobes() and not m.clip_negative) else 0.0
        return (lo, hi * (1.0 + 1e-9) + 1e-300)

    def max_frequency_cycles_per_m(self, half_extent_m: tuple[float, float]) -> float | None:
        return None

    def box_mean(self, x0: np.ndarray, x1: np.ndarray, y0: np.ndarray, y1: np.ndarray) -> np.ndarray | None:
        """Exact mean coefficients (..., K) over rectangles (metres): static modes, no mask, no clipping."""
        m = self.model
        if self._static is None or m.mask is not None or (m.clip_negative and m.has_negative_lobes()):
            return None
        if not all(e.kx.closed_form and e.ky.closed_form for e in self._emitters):
            return None
        x0, x1, y0, y1 = np.broadcast_arrays(*(np.asarray(v, dtype=np.float64) for v in (x0, x1, y0, y1)))
        shape = x0.shape
        a = [v.reshape(-1) for v in (x0, x1, y0, y1)]
        if self.mode == "instant" and self.tracked:
            dx = self.tracking[0] * m.pitch_m * self._instant_time()
            dy = self.tracking[1] * m.pitch_m * self._instant_time()
            a = [a[0] + dx, a[1] + dx, a[2] + dy, a[3] + dy]
        out = self._box(a[0], a[1], a[2], a[3], self._static)
        if self.ambient:
            hx, hy = m.panel_half_extent_m
            cov = np.clip(np.minimum(a[1], hx) - np.maximum(a[0], -hx), 0, None) * np.clip(
                np.minimum(a[3], hy) - np.maximum(a[2], -hy), 0, None
            )
            out = np.concatenate([out, (cov / ((a[1] - a[0]) * (a[3] - a[2])))[:, None]], axis=1)
        return out.reshape(shape + (out.shape[-1],))

    # ------------------------------------------------------------ derived scenes
    def frame_average(self) -> DisplayEmission:
        """The exact average over one frame period (static)."""
        return DisplayEmission(
            self.model,
            self.drives,
            motion_px_s=self.motion,
            tracking_px_s=self.tracking,
            mode="frame_average",
            ambient=self.ambient,
        )

    def at_time(self, t_s: float) -> DisplayEmission:
        """The instantaneous emission at time ``t_s`` (static)."""
        return DisplayEmission(
            self.model,
            self.drives,
            motion_px_s=self.motion,
            tracking_px_s=self.tracking,
            mode="instant",
            instant_s=float(t_s),
            ambient=self.ambient,
        )

    def with_mode(self, mode: str) -> DisplayEmission:
        """The same emission in another mode ("time_varying", "frame_average"; "instant" needs at_time)."""
        return DisplayEmission(
            self.model,
            self.drives,
            motion_px_s=self.motion,
            tracking_px_s=self.tracking,
            mode=mode,
            ambient=self.ambient,
        )

    # ------------------------------------------------------------ frames
    def frame_drives(self, n: int) -> np.ndarray:
        """Linear drives (rows, columns, 3) shown in frame n: the content translated by v·n·T pixels."""
        if not self.moving:
            return self.drives
        T = self.model.frame_period_s
        sx, sy = self.motion[0] * n * T, self.motion[1] * n * T
        # out(r, c) = in(r + sy, c − sx): ndimage.shift computes out(i) = in(i − shift)
        shifted: np.ndarray = ndimage.shift(
            self.drives, (-sy, sx, 0.0), order=1, mode="constant", cval=0.0, prefilter=False
        )
        return shifted

    def _amplitudes(self, n: int) -> list[np.ndarray]:
        """Rendered amplitudes of frame n (cached; safe under the integrator's worker threads)."""
        key = int(n) if self.moving else 0
        amps = self._frames.get(key)
        if amps is None:
            amps = self.model.render(self.frame_drives(key))
            if len(self._frames) > 256:
                self._frames.clear()
            self._frames[key] = amps
        return amps

    def _instant_amplitudes(self, t: float) -> list[np.ndarray]:
        m = self.model
        T = m.frame_period_s
        if m.scan is None:
            n = int(np.floor(t / T))
            f = float(m.hold.factor(np.array(t))) if m.hold is not None else 1.0
            return [a * f for a in self._amplitudes(n)]
        t_rc = m.scan.excitation_times()
        since = t - t_rc  # time since the frame-0 excitation of each pixel
        n_rc = np.floor(since / T).astype(np.int64)
        s = since - n_rc * T  # ∈ [0, T)
        out = []
        for idx, e in enumerate(self._emitters):
            ph = e.phosphor
            assert ph is not None  # a scanned display gives every emitter a phosphor
            if not self.moving:
                out.append(self._amplitudes(0)[idx] * ph.periodic(s))
                continue
            J = min(ph.frames_needed(), MAX_PAST_FRAMES)
            acc = np.zeros_like(s)
            for j in range(J):
                frames = n_rc - j
                acc += self._gather_frames(idx, frames) * ph.past_frames(s, j)
            acc += self._gather_frames(idx, n_rc - (J - 1)) * ph.tail_after(s, J)
            out.append(acc)
        return out

    def _gather_frames(
        self, emitter_index: int, frames: np.ndarray, rows: np.ndarray | None = None, cols: np.ndarray | None = None
    ) -> np.ndarray:
        """Amplitude of emitter ``emitter_index`` at pixels (rows, cols) (default: all) in per-pixel frames."""
        frames = np.asarray(frames)
        out = np.empty(frames.shape)
        H, W = self.model.rows, self.model.columns
        if rows is None or cols is None:
            rows, cols = np.broadcast_arrays(np.arange(H)[:, None], np.arange(W)[None, :])
        for n in np.unique(frames):
            sel = frames == n
            out[sel] = self._amplitudes(int(n))[emitter_index][rows[sel], cols[sel]]
        return out

    # ------------------------------------------------------------ evaluation
    def _candidates(
        self,
        e: EmitterType,
        xd: tuple[np.ndarray, np.ndarray],
        yd: tuple[np.ndarray, np.ndarray],
        extra_x: float = 0.0,
        extra_y: float = 0.0,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Candidate columns/rows (N, n) whose emitter support can reach the points (or rectangles)."""
        m = self.model
        p, H, W = m.pitch_m, m.rows, m.columns
        Rx, Ry = e.kx.radius_m, e.ky.radius_m
        ox, oy = e.offset_m
        # x_c = (c − (W − 1)/2)·p + o_x; reach: |x − x_c| ≤ R
        c_lo = np.ceil((xd[0] - ox - Rx) / p + 0.5 * (W - 1)).astype(np.int64)
        c_hi = np.floor((xd[1] - ox + Rx) / p + 0.5 * (W - 1)).astype(np.int64)
        r_lo = np.ceil(0.5 * (H - 1) - (yd[1] - oy + Ry) / p).astype(np.int64)
        r_hi = np.floor(0.5 * (H - 1) - (yd[0] - oy - Ry) / p).astype(np.int64)
        c_lo, c_hi = np.maximum(c_lo, 0), np.minimum(c_hi, W - 1)
        r_lo, r_hi = np.maximum(r_lo, 0), np.minimum(r_hi, H - 1)
        nx = int(min(np.floor((2 * Rx + extra_x) / p) + 2, W))
        ny = int(min(np.floor((2 * Ry + extra_y) / p) + 2, H))
        cols = c_lo[:, None] + np.arange(nx)[None, :]
        rows = r_lo[:, None] + np.arange(ny)[None, :]
        vx = cols <= c_hi[:, None]
        vy = rows <= r_hi[:, None]
        cols = np.minimum(cols, W - 1)
        rows = np.minimum(rows, H - 1)
        xc = (cols - 0.5 * (W - 1)) * p + ox
        yr = (0.5 * (H - 1) - rows) * p + oy
        return cols, rows, vx, vy, xc, yr

    def _blocks(self, n: int, e: EmitterType, extra_x: float = 0.0, extra_y: float = 0.0) -> tuple[range, int]:
        m = self.model
        nx = min(np.floor((2 * e.kx.radius_m + extra_x) / m.pitch_m) + 2, m.columns)
        ny = min(np.floor((2 * e.ky.radius_m + extra_y) / m.pitch_m) + 2, m.rows)
        step = max(1, int(CHUNK_ELEMENTS // max(1, nx * ny)))
        return range(0, n, step), step

    def _field(self, xd: np.ndarray, yd: np.ndarray, amps: Sequence[np.ndarray]) -> np.ndarray:
        """Σ over emitters of A·k_x·k_y at points (N,) for static amplitude arrays: (N, 3) coefficients."""
        N = xd.shape[0]
        out = np.zeros((N, 3))
        for idx, e in enumerate(self._emitters):
            A = amps[idx]
            if not np.any(A):
                continue
            starts, step = self._blocks(N, e)
            for s0 in starts:
                sl = slice(s0, min(N, s0 + step))
                x, y = xd[sl], yd[sl]
                cols, rows, vx, vy, xc, yr = self._candidates(e, (x, x), (y, y))
                kx = e.kx.value(x[:, None] - xc) * vx
                ky = e.ky.value(y[:, None] - yr) * vy
                g = A[rows[:, :, None], cols[:, None, :]]
                out[sl, e.primary] += np.einsum("ny,nyx,nx->n", ky, g, kx)
        return out

    def _time_field(self, xd: np.ndarray, yd: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Coefficients (N, 3) at points and per-point times."""
        m = self.model
        N = xd.shape[0]
        out = np.zeros((N, 3))
        if m.scan is None:
            # hold: group the points by frame, scale by the strobe
            n = np.floor(t / m.frame_period_s).astype(np.int64) if self.moving else np.zeros(N, dtype=np.int64)
            for f in np.unique(n):
                sel = n == f
                out[sel] = self._field(xd[sel], yd[sel], self._amplitudes(int(f)))
            if m.hold is not None and m.hold.varies_in_time:
                out *= m.hold.factor(t)[:, None]
            return out
        T = m.frame_period_s
        t_rc_all = m.scan.excitation_times()
        for idx, e in enumerate(self._emitters):
            ph = e.phosphor
            assert ph is not None  # a scanned display gives every emitter a phosphor
            A0 = self._amplitudes(0)[idx]
            if not self.moving and not np.any(A0):
                continue
            starts, step = self._blocks(N, e)
            for s0 in starts:
                sl = slice(s0, min(N, s0 + step))
                x, y, tt = xd[sl], yd[sl], t[sl]
                cols, rows, vx, vy, xc, yr = self._candidates(e, (x, x), (y, y))
                kx = e.kx.value(x[:, None] - xc) * vx
                ky = e.ky.value(y[:, None] - yr) * vy
                R3, C3 = rows[:, :, None], cols[:, None, :]
                since = tt[:, None, None] - t_rc_all[R3, C3]
                if not self.moving:
                    g = A0[R3, C3] * ph.periodic(since)
                else:
                    n_rc = np.floor(since / T).astype(np.int64)
                    s = since - n_rc * T
                    Rb, Cb = np.broadcast_arrays(R3, C3)
                    J = min(ph.frames_needed(), MAX_PAST_FRAMES)
                    g = np.zeros(since.shape)
                    for j in range(J):
                        g += self._gather_frames(idx, n_rc - j, Rb, Cb) * ph.past_frames(s, j)
                    g += self._gather_frames(idx, n_rc - (J - 1), Rb, Cb) * ph.tail_after(s, J)
                out[sl, e.primary] += np.einsum("ny,nyx,nx->n", ky, g, kx)
        return out

    def _box(
        self, x0: np.ndarray, x1: np.ndarray, y0: np.ndarray, y1: np.ndarray, amps: Sequence[np.ndarray]
    ) -> np.ndarray:
        """Exact mean over rectangles (N,) of the static field: (N, 3)."""
        N = x0.shape[0]
        out = np.zeros((N, 3))
        wmax = float(np.max(x1 - x0)) if N else 0.0
        hmax = float(np.max(y1 - y0)) if N else 0.0
        for idx, e in enumerate(self._emitters):
            A = amps[idx]
            if not np.any(A):
                continue
            starts, step = self._blocks(N, e, wmax, hmax)
            for s0 in starts:
                sl = slice(s0, min(N, s0 + step))
                a0, a1, b0, b1 = x0[sl], x1[sl], y0[sl], y1[sl]
                cols, rows, vx, vy, xc, yr = self._candidates(e, (a0, a1), (b0, b1), wmax, hmax)
                ix = e.kx.interval(a0[:, None] - xc, a1[:, None] - xc) * vx
                iy = e.ky.interval(b0[:, None] - yr, b1[:, None] - yr) * vy
                g = A[rows[:, :, None], cols[:, None, :]]
                out[sl, e.primary] += np.einsum("ny,nyx,nx->n", iy, g, ix) / ((a1 - a0) * (b1 - b0))
        return out

    def _finish(self, out: np.ndarray, xd: np.ndarray, yd: np.ndarray) -> np.ndarray:
        """Mask, clipping and the ambient coefficient (display-plane points xd, yd)."""
        m = self.model
        if m.mask is not None:
            out = out * m.mask.weights(xd, yd)
        if m.clip_negative:
            out = np.maximum(out, 0.0)
        if self.ambient:
            hx, hy = m.panel_half_extent_m
            on = ((np.abs(xd) <= hx) & (np.abs(yd) <= hy)).astype(np.float64)
            out = np.concatenate([out, on[:, None]], axis=1)
        return out

    def evaluation_cost(self) -> int:
        """Kernel evaluations per point: Σ over emitter types of the candidate window (columns × rows)."""
        m = self.model
        total = 0
        for e in self._emitters:
            nx = min(int(np.floor(2 * e.kx.radius_m / m.pitch_m)) + 2, m.columns)
            ny = min(int(np.floor(2 * e.ky.radius_m / m.pitch_m)) + 2, m.rows)
            total += nx * ny
        return total

    # ------------------------------------------------------------ checks
    def total_emission_m2(self) -> np.ndarray:
        """∫ c_k dA over the whole plane (m²) of the static field, per primary, from the amplitudes and the
        kernels' integrals (the mask has mean 1 and is not included)."""
        amps = self._static if self._static is not None else self._amplitudes(0)
        out = np.zeros(3)
        for idx, e in enumerate(self._emitters):
            out[e.primary] += float(np.sum(amps[idx])) * e.kx.integral * e.ky.integral
        return out


if TYPE_CHECKING:  # static conformance with the engine's protocols (checked by mypy)
    from service.engine import protocols

    def _conformance(emission: DisplayEmission) -> None:
        _scene: protocols.Scene = emission
