"""Three-dimensional scenes through Mitsuba 3: spectral radiance along the sensor's own rays.

A 3-D scene is a radiance oracle of another kind: it cannot answer ``radiance(x, y)`` on a plane, only
the spectral radiance arriving along a ray.  :class:`RayScene` declares ``needs_rays = True`` and offers
:meth:`RayScene.ray_radiance`; the imaging integrand (:mod:`service.engine.imaging`) draws, per sample, a
point on the photosite aperture, a point on the lens pupil and a wavelength, turns them into a ray with
the optics (``rays()``: camera coordinates) and the camera pose (:class:`service.engine.optics.CameraPose`:
world coordinates) and asks Mitsuba for the radiance along it (:meth:`LoadedScene.trace
<service.scenes3d.loading.LoadedScene.trace>`), in the variant :mod:`service.scenes3d.renderer` selected
(the plan says which ran).  Mitsuba's camera, film and reconstruction filter are not used (Mitsuba 3:
Jakob, W. et al. (2022), *Mitsuba 3 renderer*, https://mitsuba-renderer.org).

Scene descriptions
    ``builtin`` (:data:`service.scenes3d.builtin_scenes.BUILTINS`), ``scene_dict`` (a Mitsuba scene
    dictionary in JSON) or ``xml`` (Mitsuba 3 XML, :mod:`service.scenes3d.xml_scene`).  Every description
    is checked before Mitsuba sees it (:mod:`service.scenes3d.checking`), then loaded and cached
    (:mod:`service.scenes3d.loading`).  Sensors in the description only give the default camera pose.

Units
    Lengths in metres (world units); emitted spectral radiance in W·sr⁻¹·m⁻²·nm⁻¹, wavelengths in nm.
    Spectra given as tables (``{"type": "spectrum", "value": [[λ, v], ...]}``, ``irregular``,
    ``regular``, ``uniform``, ``blackbody``) are used as given; RGB values are upsampled by Mitsuba
    (Jakob, W. & Hanika, J. (2019), "A Low-Dimensional Function Space for Efficient Spectral
    Upsampling", Computer Graphics Forum 38(2), 147–155, https://doi.org/10.1111/cgf.13626), emitter RGB
    additionally multiplied by its D65 illuminant spectrum.

Wavelengths (hero wavelength: Wilkie, A., Nawaz, S., Droske, M., Weidlich, A. & Hanika, J. (2014),
"Hero Wavelength Spectral Sampling", Computer Graphics Forum 33(4), 123–131)
    Mitsuba's spectral variants carry 4 wavelengths per ray.  One canonical u gives
    λ_j = CDF⁻¹((u + j/4) mod 1), j = 0..3, with CDF that of Q_c(λ)·λ (the photon-weighted sensitivity
    of the photosite's class): each λ_j has the density Q_c λ / ∫Q_c λ, so each radiance enters with the
    weight 1/4, and the 4 are stratified over the sensitivity.

Time
    Mitsuba has no animated transforms: a 3-D scene is static, time is dropped (∫S(t)dt applied
    exactly) and a rolling shutter's line delay has no effect.

Batches and determinism
    Ray g = photosite·n + sample is traced in lane g mod B of batch g div B (B: ``batch_rays`` of the
    configuration, 2¹⁸ rays by default) with a random stream seeded from its own canonical samples, so
    results do not depend on the tiling or on the threads.
"""

from __future__ import annotations

import math
import threading
import time

import numpy as np

from service.engine.errors import InputError, LimitError
from service.engine.imaging import splitmix64
from service.engine.optics import CameraPose
from service.scenes3d.builtin_scenes import BUILTINS
from service.scenes3d.checking import check_description
from service.scenes3d.drjit_rays import applies, integrate_rays
from service.scenes3d.loading import LoadedScene, load
from service.scenes3d.renderer import (
    LLVM_VARIANT,
    SCALAR_VARIANT,
    WAVELENGTHS_PER_RAY,
    batch_rays,
    renderer,
    scalar_max_rays,
)
from service.scenes3d.xml_scene import xml_to_dict

__all__ = ["RayScene", "build_ray_scene", "check_request", "describe_source"]


class RayScene:
    """A 3-D scene seen from one camera pose: spectral radiance along world rays (see module docs).

    Attributes
    ----------
    needs_rays : True
        Tells :mod:`service.engine.imaging` to build rays (optics ``rays()`` + ``camera``) instead of plane points.
    camera : service.engine.optics.CameraPose
    varies_in : {"direction", "wavelength"}
        Static (no time); radiance depends on the ray and the wavelength.
    """

    needs_rays = True
    varies_in = frozenset({"direction", "wavelength"})
    channels = 1
    units = "W·sr⁻¹·m⁻²·nm⁻¹"

    def __init__(self, loaded: LoadedScene, camera, source: str, camera_source: str, cache_hit: bool):
        self.loaded = loaded
        self.camera = camera
        self.source = source
        self.camera_source = camera_source
        self.cache_hit = cache_hit
        self.rays = 0
        self.batches = 0
        self.non_finite = 0
        self.trace_s = 0.0
        self.ray_path: str | None = None  # "drjit" or "numpy": which path traced this capture's rays
        self.batch_lanes = 0
        self._lock = threading.Lock()

    def radiance(self, x, y, t=None, wavelength_nm=None, direction=None):
        raise TypeError("a 3-D scene has no scene plane: it is sampled along rays (ray_radiance)")

    def ray_radiance(self, origins, directions, t, wavelength_nm, ray_ids=None, seeds=None) -> np.ndarray:
        """Spectral radiance (N, 4), W·sr⁻¹·m⁻²·nm⁻¹, arriving along world rays.

        Parameters
        ----------
        origins, directions : (N, 3) metres, unit vectors (world)
        t : ignored (a static scene; Mitsuba has no animated transforms)
        wavelength_nm : (N, 4) the 4 wavelengths each ray carries
        ray_ids : (N,) uint64, optional
            Canonical ray indices (batch and lane, see module docs); default 0..N−1.
        seeds : (N,) uint32, optional
            Seeds of each ray's random path; default derived from ``ray_ids``.
        """
        o = np.asarray(origins, dtype=np.float64).reshape(-1, 3)
        d = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
        w = np.asarray(wavelength_nm, dtype=np.float64).reshape(-1, WAVELENGTHS_PER_RAY)
        n = len(o)
        ids = np.arange(n, dtype=np.uint64) if ray_ids is None else np.asarray(ray_ids, dtype=np.uint64).reshape(-1)
        if seeds is None:
            seeds = (splitmix64(ids ^ np.uint64(0x5EED)) >> np.uint64(32)).astype(np.uint32)
        t0 = time.perf_counter()
        out, calls, bad = self.loaded.trace(o, d, w, ids, np.asarray(seeds, dtype=np.uint32).reshape(-1))
        with self._lock:
            self.ray_path = self.ray_path or "numpy"
            self.batch_lanes = batch_rays() if self.loaded.variant == LLVM_VARIANT else 1
            self.rays += n
            self.batches += calls
            self.non_finite += bad
            self.trace_s += time.perf_counter() - t0
        return out

    def account(self, rays: int, batches: int, non_finite: int, seconds: float, lanes: int) -> None:
        """Add rays traced, traced kernel launches (of ``lanes`` lanes each), rays with non-finite radiance and
        seconds of the Dr.Jit path to the plan's counts."""
        with self._lock:
            self.ray_path = "drjit"
            self.batch_lanes = lanes
            self.rays += rays
            self.batches += batches
            self.non_finite += non_finite
            self.trace_s += seconds

    def integrate_plan(
        self, photosites, optics, responses, plan, sampler, n: int, r: int, seed: int, *, channels=1,
        output_matrix=None, neighbour_sum=None,
    ):  # fmt: skip
        """The whole capture in Dr.Jit (:func:`service.scenes3d.drjit_rays.integrate_rays`: rays, hero
        wavelengths, Mitsuba's paths and the replicate moments in traced kernels), or None where that path does
        not apply (the caller then integrates :func:`service.engine.imaging.make_ray_integrand` in numpy)."""
        if not applies(self, photosites, optics, plan, sampler, channels, output_matrix):
            return None
        return integrate_rays(self, photosites, optics, responses, sampler.name, n, r, seed, neighbour_sum)

    def radiance_range(self) -> tuple[float, float]:
        """(0, peak): the peak is the largest radiance seen by a fixed probe of 4096 rays from the camera
        origin over the whole sphere at 400, 500, 600, 700 nm (cached per scene and origin) — a scale for
        the adaptive stopping floor, not a bound."""
        key = tuple(float(v) for v in self.camera.origin)
        peak = self.loaded.peaks.get(key)
        if peak is None:
            n = 4096
            i = np.arange(n) + 0.5
            z = 1 - 2 * i / n
            phi = math.pi * (1 + 5**0.5) * i
            r = np.sqrt(1 - z * z)
            d = np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)
            o = np.broadcast_to(np.asarray(self.camera.origin, dtype=np.float64), d.shape)
            w = np.broadcast_to(np.array([400.0, 500.0, 600.0, 700.0]), (n, 4))
            ids = np.arange(n, dtype=np.uint64)
            L, _, _ = self.loaded.trace(o, d, w, ids, (splitmix64(ids) >> np.uint64(32)).astype(np.uint32))
            peak = float(L.max())
            self.loaded.peaks[key] = peak
        return (0.0, max(peak, 1e-300))

    def max_frequency_cycles_per_m(self, half_extent_m):
        return None

    def box_mean(self, x0, x1, y0, y1):
        return None

    def warnings(self) -> list[str]:
        out = []
        if self.loaded.emitters == 0:
            out.append(
                "the 3-D scene has no emitter: nothing emits light, so the capture is black (add an "
                "emitter: area on a shape, point, spot, directional, constant or envmap)"
            )
        if self.non_finite:
            out.append(f"{self.non_finite} rays returned non-finite radiance from Mitsuba and were counted as 0")
        return out

    def annotate_plan(self, plan: dict, responses) -> None:
        """Add the renderer, camera, notes and warnings of a 3-D capture to the engine's plan dict."""
        plan["renderer"] = self.describe()
        lo = min(q.support_nm[0] for q in responses)
        hi = max(q.support_nm[1] for q in responses)
        plan["notes"].append(
            "3-D scene: the sensor's own rays (aperture point, pupil point, 4 hero wavelengths) "
            "are traced by Mitsuba's integrator; Mitsuba's camera, film and filter are not used"
        )
        plan["notes"].append(
            "the optics' scene_distance_m and magnification do not apply to a 3-D scene: the "
            "field of view is 2·atan(half sensor size / image distance) and rays go to whatever "
            "they hit"
        )
        if lo < 360.0 or hi > 830.0:
            plan["notes"].append(
                f"the sensitivity reaches {lo:g}–{hi:g} nm; Mitsuba's spectra are defined over "
                "360–830 nm (tables are 0 outside their range, RGB upsampling extrapolates)"
            )
        if self.loaded.checked.uses_rgb:
            plan["notes"].append(
                "the scene gives colours as RGB: Mitsuba upsamples them to spectra (Jakob & "
                "Hanika 2019; emitters × D65), so their spectral radiance is Mitsuba's, not a "
                "measured one"
            )
        warnings = self.warnings()
        if warnings:
            # the plan's warnings are {code, message, figure, threshold, unit} (service.app.plan_warnings)
            figures = {"no_emitter": (0.0, "emitters"), "non_finite_radiance": (float(self.non_finite), "rays")}
            for w in warnings:
                code = "no_emitter" if "no emitter" in w else "non_finite_radiance"
                fig, unit = figures[code]
                plan.setdefault("warnings", []).append(
                    {"code": code, "message": w, "figure": fig, "threshold": 0.0, "unit": unit}
                )
            plan["notes"].extend("warning: " + w for w in warnings)

    def describe(self) -> dict:
        """What the plan reports about the renderer and this scene."""
        r = renderer()
        c = self.loaded.checked
        return {
            "engine": "mitsuba",
            "variant": r.variant,
            "variant_reason": r.public_reason,
            "scene": self.source,
            "scene_hash": self.loaded.key,
            "cache": "hit" if self.cache_hit else "miss",
            "load_s": self.loaded.load_s,
            "integrator": c.integrator,
            "emitters": self.loaded.emitters,
            "camera": {
                "origin": list(self.camera.origin),
                "target": list(self.camera.target),
                "up": list(self.camera.up),
                "source": self.camera_source,
            },
            "rays_traced": self.rays,
            "mitsuba_calls": self.batches,
            "ray_path": self.ray_path,
            "batch_rays": self.batch_lanes or (batch_rays() if r.variant == LLVM_VARIANT else 1),
            "trace_s": self.trace_s,
            "wavelengths_per_ray": WAVELENGTHS_PER_RAY,
            "units": {"length": "m", "spectral_radiance": self.units},
        }


def describe_source(spec) -> tuple[dict, str, str]:
    """(canonical description, source label, field prefix) of a MitsubaScene spec."""
    if spec.builtin is not None:
        return BUILTINS[spec.builtin].make(), f"builtin {spec.builtin}", "scene.builtin"
    if spec.scene_dict is not None:
        return spec.scene_dict, "scene_dict", "scene.scene_dict"
    return xml_to_dict(spec.xml, "scene.xml"), "xml", "scene.xml"


def build_ray_scene(spec, camera=None) -> RayScene:
    """The RayScene of a validated MitsubaScene spec seen from ``camera`` (a CameraSpec, or None: the
    built-in scene's camera, else the description's first sensor; refused without either)."""
    desc, source, prefix = describe_source(spec)
    checked = check_description(desc, prefix, spec.max_depth)
    if camera is not None:
        pose, camera_source = CameraPose(tuple(camera.origin), tuple(camera.target), tuple(camera.up)), "request"
    elif spec.builtin is not None:
        b = BUILTINS[spec.builtin].camera
        pose, camera_source = CameraPose(tuple(b["origin"]), tuple(b["target"]), tuple(b["up"])), "builtin default"
    elif checked.sensor_pose is not None:
        p = checked.sensor_pose
        pose, camera_source = CameraPose(tuple(p["origin"]), tuple(p["target"]), tuple(p["up"])), "scene sensor"
    else:
        raise InputError(
            "camera", "give camera {origin, target, up} (metres): the scene has no sensor to take the pose from"
        )
    try:
        pose.basis()
    except ValueError as exc:
        raise InputError("camera", str(exc)) from None
    loaded, hit = load(checked, prefix)
    return RayScene(loaded, pose, source, camera_source, hit)


def check_request(req, n_sites: int) -> None:
    """Refuse what a 3-D capture cannot do, before loading anything: contact optics (no rays), the exact
    method, and more rays than the scalar fallback allows (``scalar_max_rays`` of the configuration,
    ``SENSORIUM_MITSUBA_SCALAR_MAX_RAYS`` in the service's settings)."""
    if req.optics is None:
        raise InputError(
            "optics",
            "a 3-D scene needs optics to generate rays: pinhole or thin_lens "
            "(optics null means contact imaging, which has no rays)",
        )
    if req.sampling.method == "exact":
        raise InputError("sampling.method", "no closed form for a 3-D scene: use auto or monte_carlo")
    r = renderer()
    if r.variant == SCALAR_VARIANT:
        spp = req.sampling.samples_per_pixel
        if req.sampling.target_rel_error:
            spp = max(spp, req.sampling.max_samples_per_pixel)
        if n_sites * spp > scalar_max_rays():
            raise LimitError(
                "sampling.samples_per_pixel",
                f"{n_sites} photosites × {spp} samples = {n_sites * spp} rays exceed the "
                f"{scalar_max_rays()} rays allowed in the scalar_spectral fallback ({r.reason})",
            )
