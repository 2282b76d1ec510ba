"""Engine objects from validated request specs: spectra, scenes, optics and the CCD.

The one place a request's ``scene``, ``spectrum``, ``optics`` and ``sensor`` (CCD) become the engine's
scenes (:mod:`service.engine.scenes`), spectra, optics and :class:`sensor_models.ccd.CCD`.
"""

from __future__ import annotations

import math

import numpy as np
from colour.constants import CONSTANT_K_M

from display_models.build import build_scene as build_display_scene
from sensor_models.ccd import CCD, from_spec
from service.app.images import image_code_values
from service.app.scene_data import build_color_checker, build_image_scene
from service.app.scene_specs import DEFAULT_GREY_RADIANCE
from service.app.settings import get_settings
from service.engine import scenes as sc
from service.engine import spectra
from service.engine.errors import InputError
from service.engine.limits import Limits
from service.engine.optics import Contact, Pinhole, ThinLens

__all__ = ["build_ccd", "build_optics", "build_scene", "build_spectrum"]


def build_spectrum(spec) -> spectra.Spectrum:
    """Engine Spectrum (W·sr⁻¹·m⁻²·nm⁻¹ per unit scene level) from a spectrum spec; a stated
    ``luminance_cd_m2`` scales it so that K_m ∫ L(λ) ȳ(λ) dλ equals it (K_m = 683 lm/W)."""
    field = "scene.spectrum"
    if spec.kind == "table":
        cont = (
            spectra.Spectrum(spec.table.wavelengths_nm, spec.table.values)
            if spec.table is not None
            else spectra.Spectrum(np.zeros(0), np.zeros(0))
        )
        lines = tuple((ln.wavelength_nm, ln.radiance_w_sr_m2) for ln in spec.lines)
        return spectra.Spectrum(cont.wavelengths_nm, cont.values, lines, name="table")
    if spec.kind == "blackbody":
        spd = spectra.blackbody(spec.temperature_k)
        target = spec.luminance_cd_m2
    else:
        try:
            spd = spectra.illuminant(spec.name)
        except ValueError as exc:
            raise InputError(field + ".name", str(exc)) from None
        if spec.reflectance is not None:
            refl = spectra.Spectrum(spec.reflectance.wavelengths_nm, spec.reflectance.values)
            spd = spectra.Spectrum(spd.wavelengths_nm, spd.values * refl(spd.wavelengths_nm), name=spd.name)
        target = spec.luminance_cd_m2
    if target is not None:
        y = spectra.integrate_product(spd, spectra.cmfs()[1]) * CONSTANT_K_M
        if y <= 0:
            raise InputError(field, "spectrum has no luminance to scale")
        spd = spd.scaled(target / y)
    return spd


def build_scene(spec, limits: Limits, camera=None) -> sc.Scene:
    """Engine scene from its spec: the analytic base, then flicker, motion and spectrum wrappers.

    A 3-D scene (``kind`` mitsuba) becomes a :class:`service.scenes3d.ray_scene.RayScene` seen from
    ``camera`` (a CameraSpec; None: the scene's own camera); a display scene is the display's emitted light
    showing its decoded image (sizes checked against ``limits`` first)."""
    if spec.kind == "mitsuba":
        # Mitsuba is an optional heavy import: loaded only when a 3-D scene is asked for
        from service.scenes3d.ray_scene import build_ray_scene  # noqa: PLC0415

        get_settings()  # reading the settings configures the 3-D scene layer (once per process)
        return build_ray_scene(spec, camera)
    if spec.kind == "display":
        try:
            code = image_code_values(spec.image, limits)
        except InputError as exc:
            raise type(exc)("scene." + exc.field, exc.message) from None
        return build_display_scene(spec, code)
    if spec.kind in ("image", "color_checker"):
        image, info = build_image_scene(spec, limits) if spec.kind == "image" else build_color_checker(spec)
        image.info = info
        return image
    scene: sc.Scene
    # a level left out is DEFAULT_GREY_RADIANCE (≈ 100 cd/m²) for a grey scene, 1 (× the spectrum) with a spectrum
    unit = 1.0 if getattr(spec, "spectrum", None) is not None else DEFAULT_GREY_RADIANCE

    def level(value: float | None, times: float = 1.0) -> float:
        return unit * times if value is None else value

    if spec.kind == "uniform":
        scene = sc.Uniform(level(spec.radiance))
    elif spec.kind == "zone_plate":
        scene = sc.ZonePlate(k=spec.k, amplitude=level(spec.amplitude), offset=level(spec.offset))
    elif spec.kind == "checkerboard":
        scene = sc.Checkerboard(
            square_m=spec.square_m, phase_m=tuple(spec.phase_m), low=spec.low, high=level(spec.high, 2.0)
        )
    elif spec.kind == "slanted_edge":
        scene = sc.SlantedEdge(
            angle_deg=spec.angle_deg,
            contrast=spec.contrast,
            mean_radiance=level(spec.mean_radiance),
            center_m=tuple(spec.center_m),
        )
    elif spec.kind == "grating":
        scene = sc.Grating(
            spec.frequency_cycles_per_m, spec.angle_deg, level(spec.amplitude), level(spec.offset), spec.phase_rad
        )
    else:  # pragma: no cover - the schema forbids it
        raise InputError("scene.kind", f"unknown scene kind {spec.kind!r}")
    if getattr(spec, "flicker", None) is not None:
        scene = sc.Flicker(scene, spec.flicker.frequency_hz, spec.flicker.modulation, spec.flicker.phase_rad)
    if getattr(spec, "velocity_m_s", None) is not None and (any(spec.velocity_m_s) or spec.angular_velocity_rad_s):
        scene = sc.Moving(scene, tuple(spec.velocity_m_s), spec.angular_velocity_rad_s, tuple(spec.rotation_center_m))
    if getattr(spec, "spectrum", None) is not None:
        scene = sc.Spectral(scene, build_spectrum(spec.spectrum))
    return scene


def build_optics(spec, sensor) -> Contact | Pinhole | ThinLens:
    """Contact imaging (``spec`` None, the sensor's collection cone) or a pinhole / thin lens (focused on the
    scene plane unless ``focus_distance_m`` says otherwise)."""
    if spec is None:
        return Contact(sensor.f_number)
    if spec.kind == "pinhole":
        return Pinhole(spec.focal_length_m, spec.f_number, spec.scene_distance_m)
    f = spec.focus_distance_m
    focus = spec.scene_distance_m if f is None else (math.inf if f == "infinity" else float(f))
    return ThinLens(spec.focal_length_m, spec.f_number, focus, spec.scene_distance_m)


def build_ccd(spec) -> CCD:
    """The CCD (:class:`sensor_models.ccd.CCD`) a validated CCDSensor spec describes: CFA, QE curves, fixed
    patterns seeded by ``sensor.serial_seed``, microlens and the rest of the EMVA 1288 chain."""
    return from_spec(spec)
