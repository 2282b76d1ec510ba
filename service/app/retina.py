"""Captures by a retina-like cone mosaic, and mosaics on their own: the same imaging path as a CCD, through
the eye's optics, to photoisomerizations (R*) per cone; a mosaic alone with the periodogram of its cone
positions.

References
----------
Curcio, C. A., Sloan, K. R., Kalina, R. E. & Hendrickson, A. E. (1990). Human photoreceptor topography.
*Journal of Comparative Neurology*, 292(4), 497–523. https://doi.org/10.1002/cne.902920402
Stockman, A. & Sharpe, L. T. (2000). The spectral sensitivities of the middle- and long-wavelength-sensitive
cones derived from measurements in observers of known genotype. *Vision Research*, 40(13), 1711–1737.
https://doi.org/10.1016/S0042-6989(00)00021-3
"""

from __future__ import annotations

import math
import time

import numpy as np

from sensor_models.ccd import poisson
from sensor_models.retina import (
    ConeMosaic,
    EyeMovementScene,
    EyePath,
    PigmentComponents,
    Retina,
    WestheimerPSF,
    deg_to_mm,
    expected_cone_count,
    generate_mosaic,
    mosaic_power_spectrum,
)
from service.app.build import build_scene
from service.app.integration import QUANTITY_UNITS, check_cost, check_radiance_sign, run_imaging
from service.app.requests import MosaicRequest
from service.app.results import MosaicResult, RetinaCaptureResult
from service.app.settings import get_settings
from service.app.validation import validated
from service.engine.errors import InputError, LimitError
from service.engine.limits import Limits
from service.engine.optics import ThinLens
from service.engine.shutter import Shutter
from service.engine.spectra import Spectrum, band_indicators, count_factors

__all__ = ["RETINA_QUANTITIES", "capture_retina", "check_cone_count", "mosaic", "mosaic_of"]

RETINA_QUANTITIES = ("filtered_radiance", "photons", "isomerizations", "noisy_isomerizations")


def check_cone_count(spec, limits: Limits, field: str = "sensor.field_deg") -> float:
    """The expected cone count of a retina spec (or mosaic request), refused (LimitError naming ``field``)
    beyond ``limits.max_cones``: checked before a mosaic is generated."""
    expected = expected_cone_count(spec.center_ecc_deg, spec.field_deg)
    if expected > limits.max_cones:
        raise LimitError(field, f"about {expected:.0f} cones exceed the limit of {limits.max_cones}")
    return expected


def mosaic_of(spec, limits: Limits, field: str = "sensor.field_deg") -> ConeMosaic:
    """The cone mosaic a retina spec (or mosaic request) describes, its size checked first."""
    check_cone_count(spec, limits, field)
    return generate_mosaic(
        spec.center_ecc_deg,
        spec.field_deg,
        seed=spec.seed,
        jitter_fovea=spec.jitter_fovea,
        jitter_periphery=spec.jitter_periphery,
        lm_ratio=spec.lm_ratio,
        s_fraction=spec.s_fraction,
        s_free_diameter_deg=spec.s_free_diameter_deg,
        aperture_ratio=spec.aperture_ratio,
    )


def mosaic(request, limits: Limits | None = None, output_format: str | None = None) -> MosaicResult:
    """The cone mosaic of a :class:`service.app.requests.MosaicRequest` (or a dict) and the periodogram of
    its cone positions up to ``f_max`` cycles per mosaic extent (default min(512, ⌊2√N⌋ + 1), lowered to fit
    ``limits.max_spectrum_terms``).

    The expected cone count is checked against ``limits.max_cones`` before the mosaic is generated;
    ``output_format`` "json" also refuses mosaics whose cone table exceeds ``limits.max_json_values``
    (LimitError naming ``field_deg``).
    """
    limits = limits or get_settings()
    req = validated(MosaicRequest, request)
    m = mosaic_of(req, limits, field="field_deg")
    if m.count == 0:
        raise InputError("field_deg", "the field holds no cones; make it larger")
    if req.f_max is None:
        # 4 × the mean-spacing Nyquist frequency, at most 512, lowered so the periodogram's N·(2·f_max + 1)²
        # terms stay within the limit: the default must always be computable (it gave 413 above ~4000 cones)
        fit = int((math.sqrt(limits.max_spectrum_terms / m.count) - 1.0) // 2)
        f_max = max(1, min(512, int(2 * m.count**0.5) + 1, fit))
    else:
        f_max = req.f_max
    spectrum, extent_mm = mosaic_power_spectrum(m, f_max, limits=limits)
    if output_format == "json" and 4 * m.count > limits.max_json_values:
        raise LimitError("field_deg", f"{m.count} cones are too many for JSON; use format=png")
    return MosaicResult(m, spectrum, extent_mm)


def capture_retina(req, limits: Limits, output_format, t0) -> RetinaCaptureResult:
    """A capture by the cone mosaic: the same imaging path; isomerizations (R*) with Poisson noise."""
    spec = req.sensor
    quantity = req.output_quantity
    if req.scene.kind == "mitsuba" or req.camera is not None:
        raise InputError(
            "scene.kind" if req.scene.kind == "mitsuba" else "camera",
            '3-D scenes are imaged by the CCD sensor (sensor.kind "ccd") with pinhole or thin_lens optics',
        )
    if quantity not in RETINA_QUANTITIES:
        raise InputError(
            "output_quantity", f"{quantity!r} is not a retina quantity; expected one of {', '.join(RETINA_QUANTITIES)}"
        )
    if req.optics is not None:
        raise InputError("optics", "the retina has its own optics: set sensor.pupil_diameter_m and sensor.eye_psf")
    expected = check_cone_count(spec, limits)
    check_cost(int(expected), req.sampling, limits, "sensor.field_deg", int(expected) * 6, output_format)
    scene = build_scene(req.scene, limits)
    check_radiance_sign(scene, quantity)
    mosaic = mosaic_of(spec, limits)
    components = None
    if spec.pigments is not None:
        pg = spec.pigments
        tab = lambda t: Spectrum(t.wavelengths_nm, t.values)  # noqa: E731
        components = PigmentComponents(
            (tab(pg.absorbance_l), tab(pg.absorbance_m), tab(pg.absorbance_s)),
            tab(pg.lens_density),
            tab(pg.macular_density),
            tuple(pg.optical_density),
            pg.macular_falloff_deg,
        )
    if mosaic.count == 0:
        raise InputError("sensor.field_deg", "the field holds no cones; make it larger")
    retina = Retina(
        mosaic,
        aperture=spec.aperture,
        integration_time_s=spec.integration_time_s,
        pupil_diameter_m=spec.pupil_diameter_m,
        classes_by_eccentricity=spec.eccentricity_dependent_spectra,
        components=components,
    )
    f = retina.focal_length_m
    optics = ThinLens(f, f / spec.pupil_diameter_m, spec.scene_distance_m, spec.scene_distance_m)
    t = spec.integration_time_s
    if spec.drift_diffusion_arcmin2_s > 0 or spec.microsaccades:
        path = EyePath.generate(
            t, spec.drift_diffusion_arcmin2_s, spec.seed, microsaccades=[m.model_dump() for m in spec.microsaccades]
        )
        scene = EyeMovementScene(scene, path, spec.scene_distance_m)
    psf = {"none": None, "westheimer": WestheimerPSF(float(deg_to_mm(1.0))), "diffraction": None}[spec.eye_psf]
    sites = retina.photosites()
    responses = retina.quantum_efficiency_curves()
    if quantity == "photons":
        responses = band_indicators(responses)
    shutter = Shutter(t)
    t1 = time.perf_counter()
    est, plan, t_int = run_imaging(
        scene,
        sites,
        optics,
        shutter,
        responses,
        req.sampling,
        limits,
        psf=psf,
        diffraction=spec.eye_psf == "diffraction",
        contact=False,
    )
    t2 = time.perf_counter()
    mean, se = est.mean, est.std_error
    if quantity != "filtered_radiance":
        k = (
            count_factors(responses, 1.0, optics.throughput_sr, shutter.effective_exposure_s)[
                sites.class_at(np.arange(sites.count))
            ]
            * retina.aperture_area_m2()
        )
        mean, se = mean * k, se * k
        if quantity == "noisy_isomerizations":
            rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([req.sampling.seed, 0x1503])))
            mean = poisson(rng, mean)
            plan["notes"].append("std_error is the Monte Carlo error of the expected value, not the Poisson noise")
    plan["mosaic"] = {
        "cones": mosaic.count,
        "L": int(np.sum(mosaic.types == 0)),
        "M": int(np.sum(mosaic.types == 1)),
        "S": int(np.sum(mosaic.types == 2)),
        **mosaic.params,
    }
    t3 = time.perf_counter()
    cones = {
        "x_m": mosaic.x_m,
        "y_m": mosaic.y_m,
        "type": mosaic.types,
        "aperture_diameter_m": mosaic.aperture_diameter_m,
    }
    return RetinaCaptureResult(
        quantity=quantity,
        units=QUANTITY_UNITS[quantity],
        mean=mean,
        std_error=se,
        plan=plan,
        timing_s=t3 - t0,
        request=req.model_dump(mode="json"),
        cones=cones,
        timings_s={"setup": t1 - t0, "integrate": t_int, "sensor": t3 - t2, "total": t3 - t0},
        std_error_dof=est.dof,
    )
