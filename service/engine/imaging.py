"""Imaging: the full imager integral R = ∫T ∫Ω ∫A ∫λ L P S Q cos θ as one integrand, and its plan.

:func:`plan_imaging` reads what the scene declares (time, wavelength, closed forms), what
the optics and shutter make matter, and decides per dimension ``sampled`` / ``exact`` /
``dropped`` (with the reason).  :func:`make_integrand` builds the integrand the generic
integrator (:func:`service.engine.integrator.integrate_function`) averages:

    F_i = E_u[ L(q(x, ℓ), t, λ) · w_optics · W_spectral ]

normalised so that a uniform grey scene of radiance L gives F = L on the optical axis:
F is the photon-weighted (Q_c(λ)·λ) mean spectral radiance seen by photosite i, in
W·sr⁻¹·m⁻²·nm⁻¹.  Expected photoelectrons are then F_i · A · G₀ · T_eff · ∫ Q_c λ/(hc) dλ (the EMVA 1288
linear model's μ_e = η μ_p).  Scenes, photosites, optics, samplers and PSFs are the structural types of
:mod:`service.engine.protocols`.

Diffraction is the Airy pattern of a circular pupil (Airy 1835; Born & Wolf 1999, §8.5.2).  Scenes sampled
along rays carry four hero wavelengths per ray (Wilkie et al. 2014), seeded per sample by SplitMix64
(Steele, Lea & Flood 2014).

References
----------
European Machine Vision Association (2021). EMVA Standard 1288: Standard for Characterization of Image
Sensors and Cameras, Release 4.0 Linear. https://www.emva.org/standards-technology/emva-1288/

Airy, G. B. (1835). On the diffraction of an object-glass with circular aperture. *Transactions of the
Cambridge Philosophical Society*, 5, 283–291.

Born, M. & Wolf, E. (1999). *Principles of Optics*, 7th ed. Cambridge University Press.
https://doi.org/10.1017/CBO9781139644181

Wilkie, A., Nawaz, S., Droske, M., Weidlich, A. & Hanika, J. (2014). Hero wavelength spectral sampling.
*Computer Graphics Forum (EGSR 2014)*, 33(4), 123–131. https://doi.org/10.1111/cgf.12419

Steele, G. L., Lea, D. & Flood, C. H. (2014). Fast splittable pseudorandom number generators.
*Proceedings of OOPSLA 2014*, 453–472. https://doi.org/10.1145/2660193.2660195
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TypeGuard

import numpy as np
import numpy.typing as npt
from scipy.special import j0, j1

from service.engine.optics import Contact, Pinhole, ThinLens, disk_irradiance_factor
from service.engine.protocols import PSF, Integrand, Optics, Photosites, RayOptics, RayScene, Scene
from service.engine.scenes import Flicker, Spectral, Uniform, spectral_basis
from service.engine.shutter import Shutter, flicker_exposure_factor
from service.engine.spectra import Spectrum, integrate_product

__all__ = [
    "RAY_WAVELENGTHS",
    "AiryPSF",
    "ImagingPlan",
    "WavelengthSampler",
    "airy",
    "make_integrand",
    "make_ray_integrand",
    "plan_imaging",
    "plan_rays",
    "sample_seeds",
    "spectral_weights",
    "splitmix64",
]


def _needs_rays(scene: Scene) -> TypeGuard[RayScene]:
    """True for a scene sampled along rays (it declares ``needs_rays``, e.g. a 3-D Mitsuba scene)."""
    return bool(getattr(scene, "needs_rays", False))


def _makes_rays(optics: Optics) -> TypeGuard[RayOptics]:
    """True for optics that generate camera rays (pinhole, thin lens)."""
    return hasattr(optics, "rays")


# ---------------------------------------------------------------- spectral weights
def spectral_weights(responses: Sequence[Spectrum], basis: Sequence[Spectrum] | None) -> tuple[np.ndarray, np.ndarray]:
    """W[c, k] = ∫Q_c B_k λ dλ / ∫Q_c λ dλ (dimensionless per basis unit) and its line-only part.

    ``basis`` None (grey) gives W = 1.  Lines in B_k are integrated exactly (their weight × Q_c λ).
    """
    C = len(responses)
    if basis is None:
        return np.ones((C, 1)), np.zeros((C, 1))
    W = np.empty((C, len(basis)))
    WL = np.empty((C, len(basis)))
    for c, q in enumerate(responses):
        norm = integrate_product(q, photon=True)
        if norm <= 0:
            raise ValueError(f"spectral class {c} has zero sensitivity")
        for k, b in enumerate(basis):
            W[c, k] = integrate_product(q, b, photon=True) / norm
            lines = Spectrum(np.zeros(0), np.zeros(0), b.lines)
            WL[c, k] = integrate_product(q, lines, photon=True) / norm
    return W, WL


def line_weights(responses: Sequence[Spectrum], basis: Sequence[Spectrum] | None) -> tuple[np.ndarray, np.ndarray]:
    """The line part of :func:`spectral_weights` split by wavelength: (λ_j (J,), WLJ[j, c, k]) with
    Σ_j WLJ[j] = WL, WLJ[j, c, k] = Σ_{lines of B_k at λ_j} weight·Q_c(λ_j)·λ_j / ∫Q_c λ dλ."""
    if basis is None:
        return np.zeros(0), np.zeros((0, len(responses), 1))
    lams = sorted({float(wl) for b in basis for wl, _ in b.lines})
    out = np.zeros((len(lams), len(responses), len(basis)))
    for c, q in enumerate(responses):
        norm = integrate_product(q, photon=True)
        for k, b in enumerate(basis):
            for wl, wt in b.lines:
                one = Spectrum(np.zeros(0), np.zeros(0), ((wl, wt),))
                out[lams.index(float(wl)), c, k] += integrate_product(q, one, photon=True) / norm
    return np.asarray(lams), out


class WavelengthSampler:
    """Draw λ ∝ Q_c(λ)·λ for each class from a tabulated inverse CDF (0.25-nm grid)."""

    def __init__(self, responses: Sequence[Spectrum]) -> None:
        lo = min(q.support_nm[0] for q in responses)
        hi = max(q.support_nm[1] for q in responses)
        grid = np.arange(lo, hi + 0.25, 0.25)
        self.grid = grid
        self.cdfs: list[np.ndarray] = []
        for q in responses:
            pdf = q(grid) * grid
            cdf = np.concatenate([[0.0], np.cumsum(0.5 * (pdf[1:] + pdf[:-1]) * np.diff(grid))])
            self.cdfs.append(cdf / cdf[-1])

    def sample(self, u: np.ndarray, cls: np.ndarray) -> np.ndarray:
        """λ (nm) for canonical u (k, R, m) and per-photosite classes cls (k,)."""
        out = np.empty_like(u)
        for c in np.unique(cls):
            sel = cls == c
            out[sel] = np.interp(u[sel], self.cdfs[c], self.grid)
        return out


# ---------------------------------------------------------------- Airy pattern
class AiryPSF:
    """Diffraction-limited PSF of a circular pupil (Airy 1835): offsets drawn by inverse encircled energy.

    EE(v) = 1 − J0(v)² − J1(v)² with v = π r/(λ N) (Born & Wolf §8.5.2).  The pattern is truncated at
    v = 80 (EE 0.992, i.e. 0.8 % of the energy, in the far rings, is dropped) and renormalised; the truncation
    is stated in the plan.
    """

    V_MAX = 80.0
    needs_wavelength = True
    name = "diffraction"
    description = "Airy PSF of the working f-number at each wavelength (truncated at v = 80, EE 0.992)"

    def __init__(self) -> None:
        v = np.linspace(0.0, self.V_MAX, 20001)
        ee = 1.0 - j0(v) ** 2 - j1(v) ** 2
        ee = np.maximum.accumulate(ee)
        self.v = v
        self.ee = ee / ee[-1]

    def offsets(
        self, u1: np.ndarray, u2: np.ndarray, wavelength_nm: np.ndarray | None, f_number: float | None
    ) -> tuple[np.ndarray, np.ndarray]:
        """(dx, dy) metres on the sensor for canonical u1, u2 at λ (nm) and working f-number (both required:
        ValueError without)."""
        if wavelength_nm is None or f_number is None:
            raise ValueError("the Airy pattern needs a wavelength and a working f-number")
        v = np.interp(u1, self.ee, self.v)
        r = v * (wavelength_nm * 1e-9) * f_number / math.pi
        phi = 2 * math.pi * u2
        return r * np.cos(phi), r * np.sin(phi)


_AIRY: AiryPSF | None = None


def airy() -> AiryPSF:
    """The shared :class:`AiryPSF` (its table is built once)."""
    global _AIRY
    if _AIRY is None:
        _AIRY = AiryPSF()
    return _AIRY


# ---------------------------------------------------------------- plan
@dataclass
class ImagingPlan:
    """Per-dimension decisions; ``dims`` maps sampled dimensions to their columns in u."""

    status: dict[str, str] = field(default_factory=dict)  # dim -> "sampled" | "exact" | "dropped"
    reason: dict[str, str] = field(default_factory=dict)  # dim -> why
    columns: dict[str, slice] = field(default_factory=dict)  # sampled dim -> slice into u
    dims: int = 0
    area_closed_form: bool = False
    flicker_exact: bool = False
    direction_closed_form: bool = False
    diffraction: bool = False
    psf: PSF | None = None  # offsets(u1, u2, wavelength_nm, f_number), needs_wavelength, description

    def describe(self) -> dict[str, dict[str, str]]:
        """{dim: {"status", "reason"}} for area, direction, time and wavelength."""
        return {
            d: {"status": self.status[d], "reason": self.reason[d]} for d in ("area", "direction", "time", "wavelength")
        }

    @property
    def sampled(self) -> list[str]:
        """The sampled dimensions, in the order area, direction, time, wavelength."""
        return [d for d in ("area", "direction", "time", "wavelength") if self.status[d] == "sampled"]

    def set_status(self, dim: str, status: str, reason: str) -> None:
        """Record ``status`` ("sampled", "exact" or "dropped") and why for ``dim``; the columns are unchanged
        (use :meth:`make_exact` to stop sampling a dimension)."""
        self.status[dim] = status
        self.reason[dim] = reason

    def make_exact(self, dim: str, reason: str) -> None:
        """Integrate ``dim`` exactly from now on: its columns leave u (later columns move down) and its
        status becomes "exact" with ``reason``."""
        cols = self.columns.pop(dim, None)
        if cols is not None:
            width = cols.stop - cols.start
            self.columns = {
                d: (slice(s.start - width, s.stop - width) if s.start >= cols.stop else s)
                for d, s in self.columns.items()
            }
            self.dims -= width
        self.set_status(dim, "exact", reason)


def _base(scene: Scene) -> Scene:
    while isinstance(scene, (Spectral,)):
        scene = scene.base
    return scene


def plan_imaging(
    scene: Scene,
    photosites: Photosites,
    optics: Optics,
    shutter: Shutter,
    responses: Sequence[Spectrum],
    *,
    planner: bool = True,
    method: str = "auto",
    diffraction: bool = False,
    psf: PSF | None = None,
) -> ImagingPlan:
    """Decide sampled / exact / dropped per dimension.

    ``planner=False`` samples every dimension that exists (area; direction for a lens pupil or the
    collection cone; time over the shutter; wavelength over the sensitivity) — the reference the
    planner must never be worse than.  ``method`` "exact" demands the area closed form, "monte_carlo"
    forbids it, "auto" uses it where it exists.
    """
    if diffraction and psf is None:
        psf = airy()
    if _needs_rays(scene):
        return plan_rays(optics, shutter, planner=planner, method=method, psf=psf)
    p = ImagingPlan(diffraction=psf is not None, psf=psf)
    diffraction = psf is not None
    varies = scene.varies_in
    basis = spectral_basis(scene)
    inner = _base(scene)
    flicker_separable = isinstance(inner, Flicker) and "time" not in inner.base.varies_in
    static = "time" not in varies
    box_ok = isinstance(optics, Contact) and not diffraction and hasattr(photosites.aperture, "bounds")

    # time
    if static:
        p.status["time"], p.reason["time"] = (
            "dropped",
            (f"static scene: ∫S(t)dt = {shutter.effective_exposure_s:g} s ({shutter.kind} shutter) applied exactly"),
        )
    elif planner and flicker_separable and shutter.open_s == 0 and shutter.close_s == 0:
        p.status["time"], p.reason["time"] = (
            "exact",
            ("separable flicker under a box shutter: ∫S(t)(1 + m sin(2πft + φ))dt in closed form per row"),
        )
        p.flicker_exact = True
    else:
        p.status["time"], p.reason["time"] = "sampled", f"scene varies in time; t drawn from S(t) ({shutter.kind})"
    if not planner and p.status["time"] != "sampled":
        p.status["time"], p.reason["time"] = "sampled", "planner off: t drawn from S(t)"
        p.flicker_exact = False

    # area
    closed = False
    if method != "monte_carlo" and planner and box_ok and (static or p.flicker_exact):
        probe = inner.base if p.flicker_exact and isinstance(inner, Flicker) else inner
        closed = probe.box_mean(np.array([0.0]), np.array([1e-9]), np.array([0.0]), np.array([1e-9])) is not None
    if method == "exact" and not closed:
        raise ValueError("no closed-form box integral for this scene, optics and shutter")
    if closed:
        p.status["area"], p.reason["area"] = (
            "exact",
            getattr(inner, "box_integral_reason", "closed-form box integral of the scene over each aperture"),
        )
        p.area_closed_form = True
    else:
        why = "no closed form for this scene/optics" if planner else "planner off"
        p.status["area"], p.reason["area"] = "sampled", f"Monte Carlo over the photosite aperture ({why})"

    # direction
    if isinstance(optics, Contact):
        p.status["direction"], p.reason["direction"] = (
            "dropped",
            (
                "contact imaging, scene independent of direction: projected solid angle "
                f"{optics.throughput_sr:.6g} sr exact"
            ),
        )
    elif isinstance(optics, Pinhole):
        p.status["direction"], p.reason["direction"] = (
            "dropped",
            ("pinhole: one ray per sensor point; throughput πa²/f²·cos⁴θ exact"),
        )
    elif planner and isinstance(inner, Uniform) and not diffraction:
        p.status["direction"], p.reason["direction"] = (
            "exact",
            ("uniform scene through a thin lens: exact disk view factor (cos⁴ fall-off in closed form)"),
        )
        p.direction_closed_form = True
    else:
        p.status["direction"], p.reason["direction"] = "sampled", "thin-lens pupil sampled (defocus and cos⁴ emerge)"
    if psf is not None:
        p.reason["direction"] += "; " + psf.description
        if p.status["direction"] != "sampled":
            p.status["direction"] = "sampled"

    # wavelength
    if psf is not None and psf.needs_wavelength:
        p.status["wavelength"], p.reason["wavelength"] = "sampled", "the PSF depends on λ: λ drawn ∝ Q(λ)·λ"
    elif basis is None:
        p.status["wavelength"], p.reason["wavelength"] = "dropped", "grey scene: ∫Q(λ)λ/(hc)dλ applied exactly"
    else:
        p.status["wavelength"], p.reason["wavelength"] = (
            "exact",
            ("separable spectrum: ∫Q_c(λ)·SPD(λ)·λ dλ exact (Simpson on the union grid; lines exact)"),
        )
    if not planner and p.status["wavelength"] != "sampled":
        p.status["wavelength"], p.reason["wavelength"] = "sampled", "planner off: λ drawn ∝ Q(λ)·λ (lines still exact)"

    # columns of u
    col = 0
    if p.status["area"] == "sampled":
        p.columns["area"] = slice(col, col + 2)
        col += 2
    if p.status["direction"] == "sampled":
        width = (2 if optics.has_pupil or not planner else 0) + (2 if diffraction else 0)
        if width == 0:
            width = 2  # planner off, contact: a direction in the cone (no effect on a direction-independent scene)
        p.columns["direction"] = slice(col, col + width)
        col += width
    if p.status["time"] == "sampled":
        p.columns["time"] = slice(col, col + 1)
        col += 1
    if p.status["wavelength"] == "sampled":
        p.columns["wavelength"] = slice(col, col + 1)
        col += 1
    p.dims = col
    return p


# ---------------------------------------------------------------- integrand
def make_integrand(
    scene: Scene,
    photosites: Photosites,
    optics: Optics,
    shutter: Shutter,
    responses: Sequence[Spectrum],
    plan: ImagingPlan,
    output_matrix: np.ndarray | None = None,
) -> Integrand:
    """The per-sample value f_i(u) of the plan (see module docs).

    ``output_matrix`` (C_out × K), when given, replaces the per-class spectral contraction: every photosite
    returns C_out channels Σ_k M[c, k]·coef_k (e.g. M = K_m ∫ cmf_c B_k dλ for CIE XYZ in cd/m² of a display
    whose basis B_k are its primaries, K_m = ``colour.constants.CONSTANT_K_M`` lm/W); the wavelength dimension
    must then be exact.
    """
    if _needs_rays(scene):
        if output_matrix is not None:
            raise ValueError("a 3-D scene has no spectral basis for an output matrix")
        if not _makes_rays(optics):
            raise ValueError("a 3-D scene needs optics that generate rays (pinhole or thin_lens)")
        return make_ray_integrand(scene, photosites, optics, responses, plan)
    basis = spectral_basis(scene)
    W, WL = spectral_weights(responses, basis)
    # with a wavelength-dependent PSF every spectral line is imaged with the PSF at its own wavelength
    # (not at the continuum's sampled λ): the line terms get their own sample positions below
    line_lams, WLJ = line_weights(responses, basis) if plan.diffraction else (np.zeros(0), None)
    split_lines = line_lams.size > 0
    if output_matrix is not None and plan.status["wavelength"] == "sampled":
        raise ValueError("an output matrix needs the wavelength integral in closed form")
    wl_sampler = WavelengthSampler(responses) if plan.status["wavelength"] == "sampled" else None
    inner = _base(scene)
    aperture = photosites.aperture
    hx, hy = aperture.bounds() if hasattr(aperture, "bounds") else (0.0, 0.0)

    flick = inner if plan.flicker_exact and isinstance(inner, Flicker) else None

    def spectral(rad: np.ndarray, cls: np.ndarray, lam: np.ndarray | None) -> np.ndarray:
        # rad: (k, R, m) for one basis/channel or (k, R, m, K)
        out: np.ndarray
        if output_matrix is not None:
            if rad.ndim == 3:
                rad = rad[..., None]
            out = np.einsum("krmK,cK->krmc", rad, output_matrix)
            return out
        if lam is None:
            w = W[cls]  # (k, K)
            if rad.ndim == 3:
                out = rad * w[:, 0][:, None, None]
                return out
            out = np.einsum("krmK,kK->krm", rad, w)
            return out
        # sampled λ: continuous basis value at λ plus exact line weights (the lines apart where split_lines)
        if basis is None:
            return rad
        vals = np.stack([b(lam) for b in basis], axis=-1)
        if not split_lines:
            vals = vals + WL[cls][:, None, None, :]
        if rad.ndim == 3:
            out = rad * vals[..., 0]
            return out
        out = np.einsum("krmK,krmK->krm", rad, vals)
        return out

    def f(idx: np.ndarray, u: np.ndarray) -> np.ndarray:
        k = idx.shape[0]
        xc, yc = photosites.centres_at(idx)
        cls = photosites.class_at(idx)
        if plan.area_closed_form:
            x0, x1 = xc - hx, xc + hx
            y0, y1 = yc - hy, yc + hy
            base = flick.base if flick is not None else inner
            rad = np.asarray(base.box_mean(x0, x1, y0, y1), dtype=np.float64)
            R, m = u.shape[1], u.shape[2]
            rad = np.broadcast_to(rad.reshape((k, 1, 1) + rad.shape[1:]), (k, R, m) + rad.shape[1:])
            lam = None
            if "wavelength" in plan.columns:
                assert wl_sampler is not None  # a "wavelength" column exists only while it is sampled
                lam = wl_sampler.sample(u[..., plan.columns["wavelength"]][..., 0], cls)
            val = spectral(rad, cls, lam)
            if flick is not None:
                rows = photosites.rows_at(idx)
                fac = flicker_exposure_factor(
                    shutter,
                    flick.frequency_hz,
                    flick.modulation,
                    flick.phase_rad,
                    shutter.start_s + rows * shutter.line_delay_s,
                )
                val = val * (fac[:, None, None] if val.ndim == 3 else fac[:, None, None, None])
            return np.array(val)
        ua = u[..., plan.columns["area"]]
        dx, dy, wa = aperture.sample(ua[..., 0], ua[..., 1], idx)
        xs = dx + xc[:, None, None]
        ys = dy + yc[:, None, None]
        lam = None
        if "wavelength" in plan.columns:
            assert wl_sampler is not None  # a "wavelength" column exists only while it is sampled
            lam = wl_sampler.sample(u[..., plan.columns["wavelength"]][..., 0], cls)
        ud = u[..., plan.columns["direction"]] if "direction" in plan.columns else None
        du: np.ndarray | None = None
        if plan.diffraction:
            assert plan.psf is not None and ud is not None  # diffraction samples the PSF's two columns
            du = ud[..., -2:]
            ud = ud[..., :-2] if ud.shape[-1] > 2 else None

        def to_scene(
            xs: np.ndarray, ys: np.ndarray, lam_psf: np.ndarray | None
        ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
            """Sensor points (after the PSF offset at ``lam_psf``) → scene points and optics weight."""
            if du is not None:
                assert plan.psf is not None
                ox, oy = plan.psf.offsets(du[..., 0], du[..., 1], lam_psf, optics.airy_f_number())
                xs = xs + ox
                ys = ys + oy
            if isinstance(optics, ThinLens) and plan.direction_closed_form:
                h = np.hypot(xs, ys)
                w = disk_irradiance_factor(h, optics.image_distance_m, optics.pupil_radius_m) / optics.throughput_sr
                return xs * optics.scene_per_sensor, ys * optics.scene_per_sensor, w
            if isinstance(optics, ThinLens):
                return optics.map(xs, ys, ud)
            return optics.map(xs, ys)

        t = None
        if "time" in plan.columns:
            rows = photosites.rows_at(idx)[:, None, None]
            t = shutter.sample(u[..., plan.columns["time"]][..., 0], rows)

        def radiance_at(qx: np.ndarray, qy: np.ndarray) -> np.ndarray:
            rad = scene.radiance(qx, qy, t) if flick is None else flick.base.radiance(qx, qy, None)
            return np.asarray(rad, dtype=np.float64)

        w: np.ndarray | None
        qx, qy, w = to_scene(xs, ys, lam)
        val = spectral(radiance_at(qx, qy), cls, lam)
        if split_lines:
            # each line j: the same aperture, pupil and PSF samples, the PSF scaled to λ_j
            assert WLJ is not None
            if w is not None:
                val = val * (w if val.ndim == 3 else w[..., None])
                w = None
            for j, lam_j in enumerate(line_lams):
                qxj, qyj, wj = to_scene(xs, ys, np.asarray(lam_j))
                rj = radiance_at(qxj, qyj)
                wl = WLJ[j][cls]  # (k, K)
                lv = rj * wl[:, 0][:, None, None] if rj.ndim == 3 else np.einsum("krmK,kK->krm", rj, wl)
                val = val + (lv if wj is None else lv * wj)
        if flick is not None:
            rows = photosites.rows_at(idx)
            fac = flicker_exposure_factor(
                shutter,
                flick.frequency_hz,
                flick.modulation,
                flick.phase_rad,
                shutter.start_s + rows * shutter.line_delay_s,
            )
            val = val * (fac[:, None, None] if val.ndim == 3 else fac[:, None, None, None])
        if wa is not None:
            val = val * (wa if val.ndim == 3 else wa[..., None])
        if w is not None:
            val = val * (w if val.ndim == 3 else w[..., None])
        return val

    return f


# ---------------------------------------------------------------- 3-D scenes: the sensor's own rays
#: Mitsuba's spectral variants carry this many wavelengths along every ray
RAY_WAVELENGTHS = 4


def plan_rays(
    optics: Optics, shutter: Shutter, *, planner: bool = True, method: str = "auto", psf: PSF | None = None
) -> ImagingPlan:
    """The plan for a scene that is sampled along rays (``needs_rays``, e.g. a 3-D Mitsuba scene).

    Area is sampled (no closed form for a 3-D scene); direction is the pupil for a thin lens (dropped for a
    pinhole: one chief ray per sensor point); time is dropped (static: Mitsuba has no animated
    transforms); wavelength is sampled, 4 stratified hero wavelengths per ray (see make_ray_integrand).
    ``optics`` must offer ``rays()``; ``method`` "exact" is refused (ValueError).  ``planner`` changes
    nothing here: every dimension the static scene has is already sampled.
    """
    if not hasattr(optics, "rays"):
        raise ValueError("a 3-D scene needs optics that generate rays (pinhole or thin_lens)")
    if method == "exact":
        raise ValueError("no closed form for a 3-D scene: use auto or monte_carlo")
    p = ImagingPlan(diffraction=psf is not None, psf=psf)
    p.status["area"], p.reason["area"] = (
        "sampled",
        "Monte Carlo over the photosite aperture (3-D scene: no closed form)",
    )
    if optics.has_pupil:
        p.status["direction"], p.reason["direction"] = (
            "sampled",
            (
                "thin-lens pupil sampled: each sample is a ray from its lens point towards the conjugate point on the "
                "focus plane, so defocus follows each ray's depth in the scene; weight cos⁴θ·πa²/s_i²/G₀"
            ),
        )
    else:
        p.status["direction"], p.reason["direction"] = (
            "dropped",
            ("pinhole: one chief ray per sensor point; cos⁴θ weight exact"),
        )
    if psf is not None:
        p.reason["direction"] += "; " + psf.description + " (each ray then carries one wavelength)"
        p.status["direction"] = "sampled"
    p.status["time"], p.reason["time"] = (
        "dropped",
        (
            f"static 3-D scene (Mitsuba has no animated transforms): ∫S(t)dt = {shutter.effective_exposure_s:g} s "
            f"({shutter.kind} shutter) applied exactly; a rolling shutter's line delay has no effect"
        ),
    )
    if psf is not None:
        p.status["wavelength"], p.reason["wavelength"] = (
            "sampled",
            ("λ drawn ∝ Q_c(λ)·λ; the PSF depends on λ, so each ray carries that one wavelength in all 4 lanes"),
        )
    else:
        p.status["wavelength"], p.reason["wavelength"] = (
            "sampled",
            (
                "hero wavelengths: one u gives λ_j = CDF⁻¹((u + j/4) mod 1), j = 0..3, CDF of Q_c(λ)·λ, traced along "
                "the same path (Mitsuba spectral: 4 wavelengths per ray); each λ_j has pdf Q_c λ/∫Q_c λ, so the "
                "estimate is the mean of the 4 radiances"
            ),
        )
    col = 0
    p.columns["area"] = slice(col, col + 2)
    col += 2
    width = (2 if optics.has_pupil else 0) + (2 if psf is not None else 0)
    if width:
        p.columns["direction"] = slice(col, col + width)
        col += width
    p.columns["wavelength"] = slice(col, col + 1)
    p.dims = col + 1
    return p


def splitmix64(x: npt.ArrayLike) -> np.ndarray:
    """SplitMix64 finaliser (Steele, Lea & Flood 2014) on uint64 arrays (wrapping arithmetic)."""
    z = np.asarray(x, dtype=np.uint64)
    with np.errstate(over="ignore"):
        z = z + np.uint64(0x9E3779B97F4A7C15)
        z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
        z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
        return z ^ (z >> np.uint64(31))


def sample_seeds(u: np.ndarray) -> np.ndarray:
    """uint32 seed per sample from the bits of its canonical u (k, R, m, d): the same sample always gets the
    same seed, whatever the tiling."""
    bits = np.ascontiguousarray(u, dtype=np.float64).view(np.uint64)
    h = np.full(u.shape[:-1], 0x243F6A8885A308D3, dtype=np.uint64)
    for j in range(u.shape[-1]):
        h = splitmix64(h ^ bits[..., j])
    return (h >> np.uint64(32)).astype(np.uint32)


def make_ray_integrand(
    scene: RayScene, photosites: Photosites, optics: RayOptics, responses: Sequence[Spectrum], plan: ImagingPlan
) -> Integrand:
    """Per-sample value for a scene sampled along rays: F_i = E_u[ mean_j L(ray, λ_j) · w_optics ].

    u → a point on the photosite aperture (area columns), a pupil point (direction columns, thin lens),
    one canonical u_λ → 4 wavelengths λ_j = CDF_c⁻¹((u_λ + j/4) mod 1) of the class's Q_c(λ)·λ; the optics
    give the ray in camera coordinates (``rays``), ``scene.camera`` puts it in the world, and
    ``scene.ray_radiance`` returns L (W·sr⁻¹·m⁻²·nm⁻¹) at the 4 wavelengths.  Because each λ_j has the
    density Q_c λ/∫Q_c λ, (1/4)Σ_j L(λ_j) estimates ∫L Q_c λ dλ/∫Q_c λ dλ: the filtered radiance.  Rays are
    numbered canonically (photosite·n + replicate·m + sample) and seeded from their own u, so the
    Mitsuba path of every sample is the same under any tiling.
    """
    wl = WavelengthSampler(responses)
    aperture = photosites.aperture
    offsets = np.arange(RAY_WAVELENGTHS) / RAY_WAVELENGTHS

    def f(idx: np.ndarray, u: np.ndarray, replicate_offset: int = 0, replicates: int | None = None) -> np.ndarray:
        # ``replicate_offset``/``replicates``: u holds replicates offset .. offset + R − 1 of ``replicates``
        # (the integrator's split of a photosite's samples over several steps); the ray numbering is canonical
        k, R, m = u.shape[:3]
        n = (R if replicates is None else int(replicates)) * m
        xc, yc = photosites.centres_at(idx)
        cls = photosites.class_at(idx)
        ua = u[..., plan.columns["area"]]
        dx, dy, wa = aperture.sample(ua[..., 0], ua[..., 1], idx)
        xs = dx + xc[:, None, None]
        ys = dy + yc[:, None, None]
        ul = u[..., plan.columns["wavelength"]][..., 0]
        ud = u[..., plan.columns["direction"]] if "direction" in plan.columns else None
        if plan.diffraction:
            assert plan.psf is not None and ud is not None  # diffraction samples the PSF's two columns
            lam0 = wl.sample(ul, cls)
            ox, oy = plan.psf.offsets(ud[..., -2], ud[..., -1], lam0, optics.airy_f_number())
            xs, ys = xs + ox, ys + oy
            ud = ud[..., :-2] if ud.shape[-1] > 2 else None
            lam = np.repeat(lam0[..., None], RAY_WAVELENGTHS, axis=-1)
        else:
            lam = wl.sample(np.mod(ul[..., None] + offsets, 1.0), cls)
        o, d, w = optics.rays(xs, ys, ud)
        o, d = scene.camera.to_world(o, d)
        ids = (
            idx.astype(np.uint64)[:, None, None] * np.uint64(n)
            + (np.arange(replicate_offset, replicate_offset + R, dtype=np.uint64) * np.uint64(m))[None, :, None]
            + np.arange(m, dtype=np.uint64)[None, None, :]
        )
        L = scene.ray_radiance(
            o.reshape(-1, 3),
            d.reshape(-1, 3),
            None,
            lam.reshape(-1, RAY_WAVELENGTHS),
            ray_ids=ids.reshape(-1),
            seeds=sample_seeds(u).reshape(-1),
        )
        val = L.reshape(k, R, m, RAY_WAVELENGTHS).mean(axis=-1)
        if wa is not None:
            val = val * wa
        if w is not None:
            val = val * w
        result: np.ndarray = val
        return result

    return f
