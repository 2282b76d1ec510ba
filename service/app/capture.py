"""Captures by a CCD: validate, check the cost, build scene, optics, shutter and sensor, integrate, and run
the EMVA 1288 electronics for the quantity asked (filtered radiance, photons, electrons, collected
electrons or DN).  Cone-mosaic captures go to :mod:`service.app.retina`.

References
----------
European Machine Vision Association (2021). *EMVA Standard 1288*, Release 4.0 Linear.
https://www.emva.org/standards-technology/emva-1288/
"""

from __future__ import annotations

import time

import numpy as np

from sensor_models.ccd import Electronics
from service.app.build import build_ccd, build_optics, build_scene
from service.app.integration import QUANTITY_UNITS, check_cost, check_radiance_sign, run_imaging
from service.app.pipeline_capture import pipeline_of, render_capture
from service.app.plan_warnings import counts_warnings, imaging_warnings
from service.app.requests import CaptureRequest
from service.app.results import CaptureResult, RetinaCaptureResult
from service.app.retina import capture_retina
from service.app.settings import get_settings
from service.app.validation import validated
from service.engine.bands import rms
from service.engine.errors import InputError
from service.engine.limits import Limits
from service.engine.shutter import Shutter
from service.engine.spectra import band_indicators, count_factors

__all__ = ["CCD_QUANTITIES", "capture", "check_scene_kind"]

CCD_QUANTITIES = ("filtered_radiance", "photons", "electrons", "collected_electrons", "dn")


def check_scene_kind(req: CaptureRequest, n_sites: int) -> None:
    """The checks that depend on the scene's kind, before anything is built: a 3-D scene's optics, method and
    the scalar fallback's ray limit (for ``n_sites`` photosites); a camera pose only with a 3-D scene."""
    if req.scene.kind == "mitsuba":
        # Mitsuba is an optional heavy import: loaded only for 3-D scenes
        from service.scenes3d.ray_scene import check_request  # noqa: PLC0415

        get_settings()  # reading the settings configures the 3-D scene layer (once per process)
        check_request(req, n_sites)
    elif req.camera is not None:
        raise InputError(
            "camera",
            'camera is the pose in a 3-D scene (scene.kind "mitsuba"); a planar scene '
            "is placed by the optics' scene_distance_m",
        )


def capture(
    request, limits: Limits | None = None, output_format: str | None = None
) -> CaptureResult | RetinaCaptureResult:
    """Simulate a capture.

    Parameters
    ----------
    request : CaptureRequest or dict
    limits : Limits, optional
    output_format : "json", "exr", "png" or None
        Used to refuse outputs too large for the format before computing; "exr" (float32 channels) also
        gives float32 ``mean`` and ``std_error`` — the float64 values rounded once, so the file's bytes are the
        same — and no per-photosite ``std_error_dof`` (its summary stays in the plan), which is what keeps a
        large capture's memory bounded.
    """
    t0 = time.perf_counter()
    limits = limits or get_settings()
    req = validated(CaptureRequest, request)
    pipe = pipeline_of(req)  # output_quantity "rendered": the raw quantity the pipeline starts from
    if req.sensor.kind == "retina":
        return capture_retina(req, limits, output_format, t0)
    sensor = build_ccd(req.sensor)
    n_sites = sensor.rows * sensor.columns
    check_cost(n_sites, req.sampling, limits, "sensor.rows", n_sites, output_format)
    three_d = req.scene.kind == "mitsuba"
    check_scene_kind(req, n_sites)
    scene = build_scene(req.scene, limits, camera=req.camera)
    quantity = req.output_quantity if pipe is None else pipe.raw
    if quantity not in CCD_QUANTITIES:
        raise InputError(
            "output_quantity", f"{quantity!r} is not a CCD quantity; expected one of {', '.join(CCD_QUANTITIES)}"
        )
    check_radiance_sign(scene, quantity)
    sh = req.shutter
    if sh.open_s + sh.close_s > req.exposure_s:
        raise InputError("shutter.open_s", "open_s + close_s must not exceed exposure_s")
    shutter = Shutter(req.exposure_s, sh.open_s, sh.close_s, sh.line_delay_s)
    optics = build_optics(req.optics, sensor)
    sites = sensor.photosites()
    responses = sensor.quantum_efficiency_curves()
    if quantity == "photons":
        responses = band_indicators(responses)
    diffraction = bool(getattr(req.optics, "diffraction", False))
    # float32 outputs straight from the integrator only where nothing is computed from them afterwards
    to_f32 = output_format == "exr" and pipe is None
    f32_early = to_f32 and quantity == "filtered_radiance"
    t1 = time.perf_counter()
    est, plan, t_int = run_imaging(
        scene,
        sites,
        optics,
        shutter,
        responses,
        req.sampling,
        limits,
        diffraction=diffraction,
        contact=req.optics is None,
        dtype=np.float32 if f32_early else np.float64,
    )
    if three_d:
        scene.annotate_plan(plan, responses)
    if getattr(scene, "info", None):
        plan["scene"] = scene.info
    shape = (sensor.rows, sensor.columns)
    plan["warnings"] += imaging_warnings(
        scene, optics, sensor.pitch_m, shape, responses, est, req.sampling, diffraction
    )
    t2 = time.perf_counter()
    mean = est.mean.reshape(shape)
    se = est.std_error.reshape(shape)
    if quantity != "filtered_radiance":
        mean, se = _to_counts(
            responses, sensor.active_area_m2, sites, mean, se, optics.throughput_sr, shutter.effective_exposure_s
        )
        if quantity != "photons":
            plan["warnings"] += counts_warnings(sensor, mean, req.exposure_s, quantity)
        if quantity in ("collected_electrons", "dn"):
            stages = Electronics(**req.sensor.electronics.model_dump())
            rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence([req.sampling.seed, 0xCCD])))
            # expected charge is non-negative; a closed form may round to −1e−20 (Poisson needs λ ≥ 0)
            charge = sensor.collect(np.maximum(mean, 0.0), req.exposure_s, rng, stages)
            if quantity == "dn":
                mean = sensor.read_out(charge, rng, stages)
                se = se * sensor.conversion_gain_dn_per_e
            else:
                mean = charge
            plan["notes"].append(
                "std_error is the Monte Carlo error of the expected value, not the sensor's temporal noise"
            )
    t3 = time.perf_counter()
    if not np.all(np.isfinite(mean)):  # a 200 never carries NaN in the quantity asked for
        raise InputError(
            "body",
            f"the {quantity} are not finite for this request (a product or quotient of its magnitudes over- or "
            "underflows double precision); bring lengths, times and levels to physical ranges",
        )
    dof = None if est.dof is None else np.asarray(est.dof).reshape(shape)
    rmse = getattr(est, "rmse", None) if mean.dtype == np.float32 else None
    if to_f32:
        if rmse is None:
            rmse = rms(se)  # from the float64 errors, as the float64 result computes it
        mean, se, dof = mean.astype(np.float32, copy=False), se.astype(np.float32, copy=False), None
    result = CaptureResult(
        quantity=quantity,
        units=QUANTITY_UNITS[quantity],
        mean=mean,
        std_error=se,
        plan=plan,
        timing_s=t3 - t0,
        request=req.model_dump(mode="json"),
        timings_s={"setup": t1 - t0, "integrate": t_int, "sensor": t3 - t2, "total": t3 - t0},
        std_error_dof=dof,
        std_error_rms=rmse,
    )
    return result if pipe is None else render_capture(result, sensor, pipe, t0)


def _to_counts(responses, area_m2, sites, mean, se, throughput_sr, effective_exposure_s):
    """Filtered radiance → expected photons or photoelectrons, class by class."""
    k = count_factors(responses, area_m2, throughput_sr, effective_exposure_s)[
        sites.spectral_class(0, sites.count).reshape(mean.shape)
    ]
    return mean * k, se * k
