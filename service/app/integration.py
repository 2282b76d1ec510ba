"""The imaging path every imager and display shares: cost checks, the plan, the integration, the plan summary.

``run_imaging`` plans the imager integral R = ∫time ∫solid angle ∫area ∫spectrum L·P·S·Q·cos θ per
dimension (:func:`service.engine.imaging.plan_imaging`) and integrates what is left to sample
(:func:`service.engine.integrator.integrate_function`); ``plan_summary`` says what was done and which
error model the standard errors follow.
"""

from __future__ import annotations

import contextlib
import functools
import threading
import time
from collections.abc import Callable, Iterator
from contextvars import ContextVar

import numpy as np

from service.engine.bands import BAND_PHOTOSITES, BandedEstimate, integrate_plan_area_banded
from service.engine.errors import InputError, LimitError
from service.engine.imaging import make_integrand, plan_imaging
from service.engine.integrator import Moments, integrate_function
from service.engine.kernels import area_moments_plan, fallback_reason, integrate_plan_area, warm_up
from service.engine.limits import Limits
from service.engine.pooling import neighbour_sum_for
from service.engine.samplers import make_sampler

__all__ = [
    "POISSON_PATTERN_MAX",
    "QUANTITY_UNITS",
    "check_cost",
    "check_radiance_sign",
    "integrator_override",
    "error_floor",
    "integrate_plan",
    "optics_summary",
    "plan_summary",
    "run_imaging",
    "warm_kernels_in_background",
]

POISSON_PATTERN_MAX = 4096  # dart throwing of the cached periodic pattern is O(m²): bound its cost

QUANTITY_UNITS = {
    "filtered_radiance": "W·sr⁻¹·m⁻²·nm⁻¹ (aperture-weighted mean spectral radiance)",
    "photons": "photons per photosite per exposure (expected)",
    "electrons": "e⁻ per photosite per exposure (expected photoelectrons, noise-free)",
    "collected_electrons": "e⁻ per photosite per exposure (after shot noise, dark current, full well)",
    "dn": "DN (digital numbers after read noise, gain, offset and ADC)",
    "isomerizations": "R* per cone per integration time (expected photoisomerizations, noise-free)",
    "noisy_isomerizations": "R* per cone per integration time (with Poisson noise)",
}


def check_cost(
    photosites: int, sampling, limits: Limits, field_size: str, output_values: int, output_format: str | None
) -> None:
    """Refuse (LimitError, before any allocation) requests beyond the configured limits."""
    if photosites > limits.max_photosites:
        raise LimitError(field_size, f"{photosites} output samples exceed the limit of {limits.max_photosites}")
    if sampling.method != "exact":
        spp = sampling.samples_per_pixel
        if getattr(sampling, "target_rel_error", None):
            spp = max(spp, sampling.max_samples_per_pixel)
        if spp > limits.max_samples_per_pixel:
            raise LimitError(
                "sampling.samples_per_pixel",
                f"{spp} exceeds the limit of {limits.max_samples_per_pixel} samples per pixel",
            )
        if sampling.sampler == "poisson_disk":
            per = spp // (sampling.replicates or make_sampler("poisson_disk").default_replicates(spp))
            if per > POISSON_PATTERN_MAX:
                raise LimitError(
                    "sampling.samples_per_pixel",
                    f"poisson_disk patterns are limited to {POISSON_PATTERN_MAX} points per replicate "
                    f"(asked {per}); use more replicates or the jittered/sobol samplers",
                )
        total = photosites * spp
        if total > limits.max_samples:
            raise LimitError(
                "sampling.samples_per_pixel",
                f"{photosites} photosites × {spp} samples = {total} samples exceed the limit of {limits.max_samples}",
            )
    if output_format == "json" and output_values > limits.max_json_values:
        raise LimitError(
            "format", f"{output_values} values are too many for JSON (limit {limits.max_json_values}); use format=exr"
        )


#: the integrator integrate_plan calls (None: the engine's integrate_function); set by integrator_override
_INTEGRATOR: ContextVar[Callable | None] = ContextVar("sensorium_integrator", default=None)


@contextlib.contextmanager
def integrator_override(integrator: Callable) -> Iterator[None]:
    """Within the block (this thread or task), integrate with ``integrator`` — a callable with the signature of
    :func:`service.engine.integrator.integrate_function`, e.g. the tiled, cancellable one of
    :mod:`service.app.jobs.tiles` — instead of the engine's function; where the compiled kernel applies it
    still runs first unless the integrator is ``exclusive`` (a job's tiles spread over the Dask workers): an
    exclusive integrator is also given ``compiled``, the kernel's moments of a range of photosites
    (``compiled(first, stop, threads)``), or None where it does not apply."""
    token = _INTEGRATOR.set(integrator)
    try:
        yield
    finally:
        _INTEGRATOR.reset(token)


def _error_model(sampler, n, r, plan_dims, pooled: bool = True):
    if plan_dims == 0:
        return "every dimension exact or dropped: exact to floating-point rounding; std_error is 0"
    if sampler.deterministic:
        return (
            "grid: no error estimate (std_error is null). The grid's points are the same in every photosite and "
            "every run, so its error is a fixed (aliasing) bias that no spread of its points measures; use a "
            "randomised sampler for a standard error"
        )
    if r < 2:
        return "one replicate: no error estimate (std_error is NaN / null)"
    own = (
        "sample standard deviation of the n independent samples"
        if r == n
        else f"spread of the {r} independently randomised replicate means"
    )
    if not pooled:
        return f"{own} / sqrt({r}); |estimate − truth|/std_error follows Student's t with {r - 1} degrees of freedom"
    return (
        f"{own}, pooled over the photosite's neighbourhood (5 × 5 same-class photosites on a grid, 19 nearest "
        "same-class sites in a mosaic) with each neighbour weighted by its sample variance, less where that exceeds "
        "the photosite's own upper bound (non-local-means weights, Rousselle et al. 2012); at least the plain pool "
        "up to the rule-of-three bound for what its samples may have missed, / sqrt(replicates); floor: sample std "
        "/ n^1.5, so varying samples never "
        "give 0. |estimate − truth|/std_error follows Student's t with the degrees of freedom in "
        "error_degrees_of_freedom (per photosite: Kish-effective number of pooled estimates × (replicates − 1))"
    )


def _dof_summary(est, plan_dims, sampler):
    dof = getattr(est, "dof", None)
    if plan_dims == 0 or sampler.deterministic:
        return None
    if dof is None:  # integrated in bands: summarised there, the per-photosite values not kept
        return est.dof_summary if isinstance(est, BandedEstimate) else None
    d = np.asarray(dof, dtype=np.float64)
    se = np.asarray(est.std_error, dtype=np.float64)
    d = d[np.isfinite(d) & (se > 0)]  # where the error is exactly 0 its dof says nothing
    if d.size == 0:
        return None
    return {"min": float(d.min()), "median": float(np.median(d, overwrite_input=True)), "max": float(d.max())}


def integrate_plan(
    scene,
    sites,
    optics,
    shutter,
    responses,
    sampling,
    limits: Limits,
    iplan,
    *,
    output_matrix=None,
    channels: int = 1,
    rel_floor: float | None = None,
    seed_offset: int = 0,
    dtype=np.float64,
):
    """Integrate a made plan with the generic integrator.

    ``dtype`` float32 asks for float32 ``mean`` and ``std_error`` where the compiled kernel integrates in bands
    (a request whose output is float32 anyway); the other paths return float64.

    Returns ``(estimate, info)``; ``info`` has n (samples per photosite per round), r (replicates), adaptive,
    sampler and the seconds spent integrating.  Where every dimension is exact the std_error is set to 0.
    """
    sampler = make_sampler(sampling.sampler)
    if iplan.dims == 0:
        n, r = 1, 1
    else:
        n = sampling.samples_per_pixel
        r = sampling.replicates or sampler.default_replicates(n)
    adaptive = sampling.target_rel_error is not None and iplan.dims > 0
    if adaptive and sampler.deterministic:
        raise InputError(
            "sampling.target_rel_error",
            "the grid sampler has no statistical error to stop on (it is deterministic); use a randomised sampler",
        )
    rounds = max(1, sampling.max_samples_per_pixel // n) if adaptive else 1
    integrand = make_integrand(scene, sites, optics, shutter, responses, iplan, output_matrix=output_matrix)
    pooled = iplan.dims > 0 and not sampler.deterministic
    neighbour_sum = neighbour_sum_for(sites) if pooled else None
    t1 = time.perf_counter()
    est = None
    override = _INTEGRATOR.get()
    # the kernel forms each photosite's moments in one step: where the numpy path would split a photosite's
    # samples over several steps (more than tile_samples) its sums are formed in another order
    fused = limits.compiled_kernels and not adaptive and iplan.dims > 0 and n <= limits.tile_samples
    exclusive = getattr(override, "exclusive", False)
    banded = np.dtype(dtype) == np.float32 or sites.count > BAND_PHOTOSITES
    check = getattr(override, "check", None)  # a cancellable override's check (deadline, disconnect)
    if fused and banded and not exclusive:  # large grids: in bands of rows
        est = integrate_plan_area_banded(
            scene, sites, optics, responses, iplan, sampler, n, r, sampling.seed + seed_offset, shutter=shutter,
            output_matrix=output_matrix, channels=channels, neighbour_sum=neighbour_sum, workers=limits.workers,
            dtype=dtype, check=check,
        )  # fmt: skip
    elif fused and not exclusive:  # the fused kernel where it applies
        est = integrate_plan_area(
            scene, sites, optics, responses, iplan, sampler, n, r, sampling.seed + seed_offset, shutter=shutter,
            output_matrix=output_matrix, channels=channels, neighbour_sum=neighbour_sum, workers=limits.workers,
            check=check,
        )  # fmt: skip
    if est is None and fused and hasattr(scene, "integrate_plan") and not exclusive:
        est = scene.integrate_plan(  # a 3-D scene: rays traced and reduced in Dr.Jit
            sites, optics, responses, iplan, sampler, n, r, sampling.seed + seed_offset,
            channels=channels, output_matrix=output_matrix, neighbour_sum=neighbour_sum,
        )  # fmt: skip
    extra = {}
    if exclusive:  # a tiled integrator: each range by the compiled kernel where it applies
        seed = sampling.seed + seed_offset
        why = "compiled kernels off, adaptive or nothing sampled" if not fused else None
        why = why or fallback_reason(
            scene, sites, optics, responses, iplan, sampler, n, r, seed,
            shutter=shutter, output_matrix=output_matrix, channels=channels,
        )  # fmt: skip
        extra["compiled"] = (
            None
            if why is not None
            else functools.partial(
                _compiled_range, scene, sites, optics, responses, iplan, shutter, sampler, n, r, seed
            )
        )
    if est is None:
        est = (override or integrate_function)(
            integrand,
            sites.count,
            sampler,
            n,
            r,
            iplan.dims,
            sampling.seed + seed_offset,
            channels=channels,
            tile_samples=limits.tile_samples,
            workers=limits.workers,
            target_rel_error=sampling.target_rel_error if adaptive else None,
            max_rounds=rounds,
            rel_floor=error_floor(scene) if rel_floor is None else rel_floor,
            neighbour_sum=neighbour_sum,
            **extra,
        )
    elapsed = time.perf_counter() - t1
    if iplan.dims == 0:
        est.std_error = np.zeros_like(est.mean)
        est.samples_used = np.zeros(sites.count, dtype=np.int64)
        est.dof = None
    elif sampler.deterministic:
        est.std_error = np.full_like(est.mean, np.nan)  # no statistical error: see _error_model
        est.dof = None
    return est, {
        "n": n,
        "r": r,
        "adaptive": adaptive,
        "sampler": sampler,
        "seconds": elapsed,
        "pooled": neighbour_sum is not None,
    }


def _compiled_range(
    scene, sites, optics, responses, iplan, shutter, sampler, n, r, seed, first, stop, threads
) -> Moments | None:
    """The compiled kernel's moments of photosites ``first`` .. ``stop − 1`` (a range of a tiled integration),
    or None where it does not apply or is still loading."""
    mom = area_moments_plan(
        scene, sites, optics, responses, iplan, sampler, n, r, seed,
        first=first, stop=stop, shutter=shutter, workers=threads,
    )  # fmt: skip
    if mom is None:
        return None
    mean = mom["dmean"]
    assert mean is not None and mom["shift"] is not None and mom["m2"] is not None
    mean += mom["shift"]
    return Moments(first, np.broadcast_to(np.int64(r), (stop - first,)), mean, mom["m2"], mom["ssw"])


def plan_summary(iplan, est, info, sampling) -> dict:
    """The ``plan`` fields every result shares (dimensions, samples, sampler, method, error model)."""
    n, r, sampler, used = info["n"], info["r"], info["sampler"], est.samples_used
    return {
        "dimensions": iplan.describe(),
        "sampled_dimensions": iplan.sampled,
        "samples_per_pixel": int(n if iplan.dims else 0),
        "samples_used": {"mean": float(used.mean()), "max": int(used.max()), "total": int(used.sum())},
        "sampler": sampler.name if iplan.dims else None,
        "replicates": int(r if iplan.dims else 0),
        "method": "exact" if iplan.dims == 0 else ("adaptive" if info["adaptive"] else "monte_carlo"),
        "planner": sampling.planner,
        "error_model": _error_model(sampler, n, r, iplan.dims, info.get("pooled", False)),
        "error_degrees_of_freedom": _dof_summary(est, iplan.dims, sampler),
    }


def run_imaging(
    scene,
    sites,
    optics,
    shutter,
    responses,
    sampling,
    limits: Limits,
    *,
    psf=None,
    diffraction: bool = False,
    contact: bool = True,
    dtype=np.float64,
):
    """Plan and integrate the imager integral for any photosite set: the one path every imager takes.

    Returns ``(estimate, plan_dict, seconds_integrating)``; the estimate's mean is the filtered radiance
    per photosite (W·sr⁻¹·m⁻²·nm⁻¹) and its std_error is 0 where every dimension was exact.  ``dtype``: see
    :func:`integrate_plan`.
    """
    try:
        iplan = plan_imaging(
            scene,
            sites,
            optics,
            shutter,
            responses,
            planner=sampling.planner,
            method=sampling.method,
            diffraction=diffraction,
            psf=psf,
        )
    except ValueError as exc:
        raise InputError("sampling.method", str(exc)) from None
    est, info = integrate_plan(scene, sites, optics, shutter, responses, sampling, limits, iplan, dtype=dtype)
    plan = {
        **plan_summary(iplan, est, info, sampling),
        "optics": optics_summary(optics),
        "shutter": {"kind": shutter.kind, "effective_exposure_s": shutter.effective_exposure_s},
        "notes": [],
        "warnings": [],
    }
    if not contact:
        plan["notes"].append(
            "filtered_radiance is normalised to the on-axis throughput: off axis it includes "
            "the relative illumination (cos⁴ fall-off)"
        )
    return est, plan, info["seconds"]


def check_radiance_sign(scene, quantity):
    lo, _ = scene.radiance_range()
    if quantity != "filtered_radiance" and lo < 0:
        raise InputError(
            "scene",
            f"scene radiance reaches {lo:g} W·sr⁻¹·m⁻²·nm⁻¹ < 0; photon and electron "
            "quantities need non-negative radiance (raise the offset)",
        )


def error_floor(scene) -> float:
    """Absolute floor for the adaptive stopping rule: 1 % of the scene's radiance range (dark pixels stop)."""
    lo, hi = scene.radiance_range()
    return 0.01 * max(abs(lo), abs(hi), 1e-300)


def optics_summary(optics) -> dict:
    out = {"kind": optics.kind, "throughput_sr": optics.throughput_sr}
    for name in ("focal_length_m", "f_number", "scene_distance_m", "image_distance_m", "magnification"):
        if hasattr(optics, name):
            out[name] = getattr(optics, name)
    if hasattr(optics, "blur_diameter_m"):
        out["defocus_blur_diameter_m"] = optics.blur_diameter_m()
    return out


def warm_kernels_in_background() -> threading.Thread:
    """Compile, or load from numba's on-disk cache, the compiled kernels in a daemon thread (started once per
    process; later calls return the same thread), so the first capture does not wait for them."""
    global _WARM_THREAD
    with _WARM_LOCK:
        if _WARM_THREAD is None:
            _WARM_THREAD = threading.Thread(target=warm_up, name="sensorium-kernel-warm-up", daemon=True)
            _WARM_THREAD.start()
        return _WARM_THREAD


_WARM_THREAD: threading.Thread | None = None
_WARM_LOCK = threading.Lock()
