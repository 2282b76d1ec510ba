"""Displayed images: the display's emitted light integrated over an oversampled output grid.

The display's emitted light is a scene (:class:`display_models.emission.DisplayEmission`) whose channels
are the coefficients of its spectral basis B_k (primaries, plus ambient); the output grid is an ideal
box-cell sensor in contact; the integrand's output matrix [K_m ∫cmf_c B_k dλ ; I] gives CIE XYZ (cd/m²)
and the basis coefficients in one pass, with the wavelength integral exact.  The main output is
time-averaged over one frame period [0, T); ``time_slices_s`` adds instantaneous images.
"""

from __future__ import annotations

import time

import numpy as np

from display_models.build import build_emission, output_grid
from display_models.outputs import DisplayOutputs, output_grid_description
from service.app.images import image_code_values
from service.app.integration import check_cost, integrate_plan, plan_summary
from service.app.requests import DisplayRequest
from service.app.results import DisplayResult
from service.app.settings import get_settings
from service.app.validation import validated
from service.engine.errors import InputError, LimitError
from service.engine.imaging import plan_imaging
from service.engine.limits import Limits
from service.engine.optics import Contact
from service.engine.shutter import Shutter
from service.engine.spectra import flat

__all__ = ["display"]


PQ_MAX_CD_M2 = 10000.0  # SMPTE ST 2084: L(V = 1)


def display(request, limits: Limits | None = None, output_format: str | None = None) -> DisplayResult:
    """Simulate a displayed image on the oversampled output grid.

    Parameters
    ----------
    request : DisplayRequest or dict
    limits : Limits, optional
        The service's settings by default.
    output_format : "json", "exr", "png" or None
        Used only to refuse outputs too large for the format before computing.
    """
    t0 = time.perf_counter()
    limits = limits or get_settings()
    req = validated(DisplayRequest, request)
    if req.display.eotf == "pq" and req.image.encoding != "linear" and req.display.peak_luminance_cd_m2 > PQ_MAX_CD_M2:
        # SMPTE ST 2084 is absolute and ends at 10 000 cd/m² (V = 1): a brighter peak would need a code value
        # above 1, and clipping at the peak would silently show full white at 10 000 cd/m²
        raise InputError(
            "display.peak_luminance_cd_m2",
            f"{req.display.peak_luminance_cd_m2:g} cd/m² is above the PQ (SMPTE ST 2084) range, which ends at "
            f"{PQ_MAX_CD_M2:g} cd/m²; lower the peak or use another eotf",
        )
    code = image_code_values(req.image, limits)
    h, w = code.shape[:2]
    s, margin = req.oversampling, req.margin_pixels
    rows_out, cols_out = (h + 2 * margin) * s, (w + 2 * margin) * s
    n_out = rows_out * cols_out
    n_slices = len(req.time_slices_s)
    n_lambda = len(req.spectral_wavelengths_nm or ())
    K = 4 if req.display.ambient is not None else 3
    check_cost(n_out * (1 + n_slices), req.sampling, limits, "oversampling", n_out * max(3, K, n_lambda), output_format)
    total_values = n_out * (3 + K + n_lambda + 3 * n_slices)
    if total_values > 4 * limits.max_photosites:
        raise LimitError(
            "spectral_wavelengths_nm" if n_lambda else "time_slices_s",
            f"{total_values} output values exceed the limit of {4 * limits.max_photosites}",
        )
    scene = build_emission(
        req.display, req.image, code, motion=req.motion_px_per_s, tracking=req.tracking_px_per_s, prefix="display"
    )
    model = scene.model
    basis = model.basis
    T = model.frame_period_s
    sampling = req.sampling
    spp_max = (
        1
        if sampling.method == "exact"
        else max(sampling.samples_per_pixel, sampling.max_samples_per_pixel if sampling.target_rel_error else 0)
    )
    work = n_out * (1 + n_slices) * spp_max * scene.evaluation_cost()
    if work > 16 * limits.max_samples:  # wide spots/filters cost a window of pixels per sample: bound it
        raise LimitError(
            "sampling.samples_per_pixel",
            f"{n_out * (1 + n_slices)} output samples × {spp_max} samples × {scene.evaluation_cost()} "
            f"emitter evaluations per sample (spot/filter window) = {work} exceed the limit of "
            f"{16 * limits.max_samples}; use fewer samples, less oversampling or a narrower spot/filter",
        )
    sites = output_grid(model, s, margin)
    optics = Contact(None)
    shutter = Shutter(T)
    responses = [flat((300.0, 1000.0))]  # unused by the output matrix; keeps the spectral weights defined
    M_xyz = basis.xyz_matrix()
    out_matrix = np.vstack([M_xyz, np.eye(K)])
    wavelength_reason = (
        "spectral basis (the display's primaries"
        + (", ambient" if K == 4 else "")
        + "): XYZ = 683 ∫ cmf(λ)·B_k(λ) dλ per coefficient, exact"
    )

    def run(sc_, seed_offset=0):
        try:
            ip = plan_imaging(sc_, sites, optics, shutter, responses, planner=sampling.planner, method=sampling.method)
        except ValueError as exc:
            raise InputError("sampling.method", str(exc)) from None
        ip.make_exact("wavelength", wavelength_reason)  # planner off: still exact (the basis is the spectrum)
        if ip.status["direction"] != "sampled":
            ip.set_status("direction", "dropped", "emitted radiance: no collection geometry")
        lo, hi = sc_.radiance_range()
        e, info = integrate_plan(
            sc_,
            sites,
            optics,
            shutter,
            responses,
            sampling,
            limits,
            ip,
            output_matrix=out_matrix,
            channels=3 + K,
            seed_offset=seed_offset,
            rel_floor=0.01 * float(M_xyz[1].max()) * max(abs(lo), abs(hi)),
        )
        return ip, e, info

    # main output: the average over one frame period (exact in time where the display allows it)
    if scene.moving or scene.tracked:
        avg_scene = scene
        time_note = (
            f"time-averaged over one frame [0, {T:g}) s: content motion/tracking, t drawn uniformly over the frame"
        )
    else:
        avg_scene = scene.frame_average()
        time_note = f"time-averaged over one frame (T = {T:g} s), integrated exactly: " + (
            "periodic phosphor response, mean 1 over a frame"
            if model.scan is not None
            else "hold"
            + (
                f" with strobe duty {model.hold.strobe_duty:g} (mean 1)"
                if model.hold is not None and model.hold.varies_in_time
                else ""
            )
        )
    t1 = time.perf_counter()
    iplan, est, info = run(avg_scene)
    if iplan.status["time"] != "sampled":
        iplan.set_status("time", "exact", time_note)
    elif avg_scene is scene:
        iplan.set_status("time", "sampled", time_note)
    else:
        iplan.set_status(
            "time", "sampled", "planner off: t drawn over the frame (the scene is already the exact frame average)"
        )
    slices = []
    for i, ts in enumerate(req.time_slices_s):
        _, e_i, _ = run(scene.at_time(ts), seed_offset=i + 1)
        slices.append((ts, e_i))
    t2 = time.perf_counter()
    shape = (rows_out, cols_out)
    C = 3 + K
    vals = est.mean.reshape(shape + (C,))
    errs = est.std_error.reshape(shape + (C,)) if iplan.dims else np.zeros(shape + (C,))
    xyz, xyz_se, coef = vals[..., :3], errs[..., :3], vals[..., 3:]
    temporal = f"time-averaged over one frame period [0, {T:g}) s"
    plan = {
        **plan_summary(iplan, est, info, sampling),
        "temporal": temporal,
        "display": {
            **model.describe(),
            "primaries": basis.primaries_name,
            "white_xy": list(basis.white_xy()),
            "white_luminance_cd_m2": basis.white_luminance_cd_m2,
            "black_level_cd_m2": req.display.black_level_cd_m2,
            "eotf": "linear (image.encoding)" if req.image.encoding == "linear" else req.display.eotf,
        },
        "notes": [
            f"output grid: {s} × {s} box cells per display pixel, cell side {model.pitch_m / s:g} m"
            + (f", {margin} display pixels of margin around the panel" if margin else "")
        ],
    }
    lo, _ = avg_scene.radiance_range()
    if lo < 0:
        plan["notes"].append(
            "the reconstruction filter has negative lobes: luminance may be negative near edges "
            "(an ideal, not a physical, display; display.clip_negative clips it)"
        )
    if model.scan is not None and scene.moving:
        plan["notes"].append(
            "CRT with moving content: light from up to 64 past frames is summed explicitly, "
            "older frames as a periodic continuation of the oldest"
        )
    outputs = DisplayOutputs(
        temporal=temporal,
        grid=output_grid_description(model, s, rows_out, cols_out, req.display.viewing_distance_m),
        basis=basis,
        coefficients=coef,
        spectral_wavelengths_nm=np.asarray(req.spectral_wavelengths_nm or [], dtype=np.float64),
        time_slices=[(ts, e_i.mean.reshape(shape + (C,))[..., :3]) for ts, e_i in slices],
    )
    t3 = time.perf_counter()
    return DisplayResult(
        quantity="luminance",
        units="cd/m² (time-averaged over a frame)",
        mean=xyz[..., 1].copy(),
        std_error=xyz_se[..., 1].copy(),
        plan=plan,
        timing_s=t3 - t0,
        request=req.model_dump(mode="json"),
        timings_s={"setup": t1 - t0, "integrate": t2 - t1, "output": t3 - t2, "total": t3 - t0},
        xyz=xyz.copy(),
        xyz_std_error=xyz_se.copy(),
        outputs=outputs,
    )
