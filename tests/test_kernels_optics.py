"""The compiled kernel (service.engine.kernels) beyond the area: pinhole and thin-lens optics, sampled shutter
time (motion, flicker, trapezoid and rolling shutters), sampled wavelength (planner off), the exact per-row
flicker factor, dimensions beyond two for every sampler, and ranges of photosites — against the numpy reference
path on the same requests.

Stated agreement: identical bytes (mean, std_error and the encoded EXR), as for the area-only cases in
tests/test_kernels.py: the kernel forms every value with the numpy path's floating-point operations in its order.
"""

from __future__ import annotations

import numpy as np
import pytest

from service import capture
from service.app.codecs import encode
from service.engine import kernels
from service.engine.imaging import plan_imaging
from service.engine.integrator import _Moments, integrate_function
from service.engine.limits import Limits
from service.engine.optics import Contact, Pinhole, ThinLens
from service.engine.photosites import BoxAperture, GridPhotosites
from service.engine.samplers import SAMPLER_NAMES, make_sampler
from service.engine.scenes import Flicker, Moving, SlantedEdge, Uniform, ZonePlate
from service.engine.shutter import Shutter
from service.engine.spectra import Spectrum

EDGE = {"kind": "slanted_edge", "angle_deg": 5, "contrast": 0.5, "mean_radiance": 0.3}
ZONE = {"kind": "zone_plate", "k": 3e9, "amplitude": 0.7, "offset": 0.8}
LENS = {"kind": "thin_lens", "focal_length_m": 0.01, "f_number": 2.0, "scene_distance_m": 0.5}


def _request(scene: dict, sampler: str, spp: int = 16, rows: int = 9, columns: int = 130, **extra) -> dict:
    sampling = {"sampler": sampler, "samples_per_pixel": spp, "seed": 11, "method": "monte_carlo"}
    sampling.update(extra.pop("sampling", {}))
    return {
        "scene": scene,
        "sensor": {"kind": "ccd", "rows": rows, "columns": columns, "pitch_m": 5e-6, "fill_factor": 0.8},
        "sampling": sampling,
        "output_quantity": "filtered_radiance",
        **extra,
    }


@pytest.fixture
def kernel_runs(monkeypatch):
    """Counts the compiled kernel's runs (so that a comparison cannot pass by both sides taking numpy)."""
    kernels.warm_up()  # waits for a background warm-up (a capture meanwhile would take the numpy path)
    calls = []
    run = kernels._run

    def counted(*args):
        calls.append(1)
        run(*args)

    monkeypatch.setattr(kernels, "_run", counted)
    return calls


def _same(request: dict, runs: list) -> None:
    before = len(runs)
    fast = capture(request, Limits())
    assert len(runs) == before + 1, "the compiled kernel did not run"
    ref = capture(request, Limits(compiled_kernels=False))
    assert len(runs) == before + 1
    for name in ("mean", "std_error"):
        a, b = np.asarray(getattr(fast, name)), np.asarray(getattr(ref, name))
        assert a.dtype == b.dtype and a.shape == b.shape
        assert a.tobytes() == b.tobytes(), name
    assert encode(fast, "exr") == encode(ref, "exr")
    assert fast.plan == ref.plan


@pytest.mark.parametrize("sampler", SAMPLER_NAMES)
def test_thin_lens_every_sampler(sampler, kernel_runs):
    """Four dimensions (area and pupil): the samplers' 4-D patterns and the padding of dimensions 3 and 4."""
    _same(_request(ZONE, sampler, optics={**LENS, "focus_distance_m": 0.45}), kernel_runs)


@pytest.mark.parametrize("focus", ["infinity", 0.5])
@pytest.mark.parametrize("sampler", ["jittered", "owen_sobol"])
def test_thin_lens_focus(sampler, focus, kernel_runs):
    _same(_request(EDGE, sampler, optics={**LENS, "focus_distance_m": focus}), kernel_runs)


@pytest.mark.parametrize("sampler", ["random", "sobol", "multijittered"])
def test_pinhole(sampler, kernel_runs):
    optics = {"kind": "pinhole", "focal_length_m": 0.004, "f_number": 8, "scene_distance_m": 1.0}
    _same(
        _request({"kind": "checkerboard", "square_m": 2e-3, "low": 0.1, "high": 0.9}, sampler, optics=optics),
        kernel_runs,
    )


@pytest.mark.parametrize(
    "sampler,spp,replicates", [("jittered", 16, None), ("sobol", 48, 3), ("halton", 16, None), ("random", 8, None)]
)
def test_motion_under_a_rolling_trapezoid_shutter(sampler, spp, replicates, kernel_runs):
    """Sampled time: translation and rotation at t drawn from a rolling trapezoid S(t); 3 × 3 uint32 Sobol
    shifts per photosite (an odd count: the buffered half of a 64-bit draw carries over to the next one)."""
    scene = {**EDGE, "velocity_m_s": [2e-4, -1e-4], "angular_velocity_rad_s": 3.0, "rotation_center_m": [1e-5, 0]}
    sampling = {} if replicates is None else {"replicates": replicates}
    shutter = {"open_s": 0.002, "close_s": 0.001, "line_delay_s": 1e-4}
    _same(_request(scene, sampler, spp, sampling=sampling, shutter=shutter, exposure_s=0.01), kernel_runs)


def test_motion_through_a_lens_with_a_box_shutter(kernel_runs):
    scene = {**ZONE, "velocity_m_s": [0.02, 0.0]}
    _same(_request(scene, "poisson_disk", optics=LENS, exposure_s=0.004), kernel_runs)


@pytest.mark.parametrize("shutter", [{"open_s": 0.001}, {}])
def test_flicker_sampled_and_exact(shutter, kernel_runs):
    """A trapezoid shutter samples the flicker in time; a box shutter gives the exact per-row factor (with the
    area still sampled under monte_carlo)."""
    scene = {**EDGE, "flicker": {"frequency_hz": 130.0, "modulation": 0.6, "phase_rad": 0.3}}
    _same(_request(scene, "jittered", shutter={**shutter, "line_delay_s": 2e-4}, exposure_s=0.005), kernel_runs)


@pytest.mark.parametrize("sampler", ["jittered", "sobol", "random"])
def test_planner_off_grey(sampler, kernel_runs):
    """planner off: time and wavelength sampled (a grey static scene ignores both: their columns still shape the
    samplers' patterns)."""
    _same(_request(ZONE, sampler, sampling={"planner": False}), kernel_runs)


def test_planner_off_spectrum_bayer_and_lens(kernel_runs):
    """λ drawn from each Bayer class's own inverse CDF of Q_c(λ)·λ, the spectrum interpolated at it, through a
    thin lens: six dimensions."""
    scene = {**EDGE, "spectrum": {"kind": "blackbody", "temperature_k": 3200, "luminance_cd_m2": 50}}
    request = _request(scene, "owen_sobol", rows=16, columns=70, sampling={"planner": False}, optics=LENS)
    request["sensor"].update(cfa="RGGB", qe_preset="Nikon 5100 (NPL)", qe_peak=0.5)
    _same(request, kernel_runs)


def test_planner_off_spectrum_with_lines(kernel_runs):
    """A table spectrum with a line: its exact weight is added at every sampled wavelength."""
    table = {"wavelengths_nm": [400, 500, 600, 700], "values": [0.2, 1.0, 0.5, 0.1]}
    scene = {
        **ZONE,
        "spectrum": {"kind": "table", "table": table, "lines": [{"wavelength_nm": 589, "radiance_w_sr_m2": 3}]},
    }
    _same(_request(scene, "multijittered", spp=36, sampling={"planner": False}), kernel_runs)


def _grey() -> list[Spectrum]:
    return [Spectrum(np.array([400.0, 700.0]), np.array([1.0, 1.0]))]


def test_ranges_give_the_whole_images_moments():
    """The range entry point (job tiles): moments of [0, 1024), [1024, 3072), [3072, count) are the whole
    image's, and the whole image's are the numpy integrator's own."""
    sites = GridPhotosites(31, 111, 5e-6, 5e-6, BoxAperture(4e-6, 4e-6))
    scene = Moving(ZonePlate(3e9), (1e-3, 0.0))
    shutter = Shutter(0.002, open_s=5e-4)
    lens = ThinLens(0.01, 2.0, 0.5, 0.5)
    plan = plan_imaging(scene, sites, lens, shutter, _grey(), method="monte_carlo")
    assert plan.dims == 5
    sampler = make_sampler("halton")
    args = (scene, sites, lens, _grey(), plan, sampler, 16, 4, 5)
    kernels.warm_up()
    whole = kernels.area_moments_plan(*args, shutter=shutter)
    assert whole is not None
    parts = [
        kernels.area_moments_plan(*args, shutter=shutter, first=a, stop=b)
        for a, b in ((0, 1024), (1024, 3072), (3072, None))
    ]
    for key in ("shift", "dmean", "m2", "ssw"):
        joined = np.concatenate([p[key] for p in parts])  # type: ignore[index]
        assert joined.tobytes() == whole[key].tobytes(), key
    # the numpy integrator's moments for the same integrand
    from service.engine.imaging import make_integrand  # noqa: PLC0415  (test helper)

    acc = _Moments(sites.count, (sites.count,), 4)
    u = sampler.samples(0, sites.count, 4, 4, plan.dims, 5)
    acc.add(
        slice(0, sites.count), make_integrand(scene, sites, lens, shutter, _grey(), plan)(np.arange(sites.count), u)
    )
    for key in ("shift", "dmean", "m2", "ssw"):
        assert getattr(acc, key).tobytes() == whole[key].tobytes(), key
    with pytest.raises(ValueError):
        kernels.area_moments_plan(*args, shutter=shutter, first=5)


def test_fallbacks_are_named():
    sites = GridPhotosites(4, 4, 5e-6, 5e-6, BoxAperture(5e-6, 5e-6))
    shutter = Shutter(0.01)
    sampler = make_sampler("jittered")
    lens = ThinLens(0.01, 4.0, 2.0, 2.0)

    kernels.warm_up()

    def why(scene, optics, **kw):
        plan = plan_imaging(scene, sites, optics, shutter, _grey(), method="monte_carlo", **kw)
        reason = kernels.fallback_reason(scene, sites, optics, _grey(), plan, sampler, 16, 4, 1, shutter=shutter)
        est = kernels.integrate_plan_area(scene, sites, optics, _grey(), plan, sampler, 16, 4, 1, shutter=shutter)
        assert (reason is None) == (est is not None)
        return reason

    assert why(ZonePlate(3e9), lens) is None
    assert why(ZonePlate(3e9), Pinhole(0.01, 4.0, 2.0)) is None
    assert why(Moving(SlantedEdge(), (1e-3, 0.0)), Contact()) is None
    assert "diffraction" in why(ZonePlate(3e9), lens, diffraction=True)
    assert "closed-form direction" in why(Uniform(1.0), lens)
    assert "moving, flickering" in why(Moving(Flicker(ZonePlate(3e9), 50.0), (1e-3, 0.0)), Contact())
    plan = plan_imaging(Moving(SlantedEdge(), (1e-3, 0.0)), sites, Contact(), shutter, _grey(), method="monte_carlo")
    assert "shutter" in kernels.fallback_reason(
        Moving(SlantedEdge(), (1e-3, 0.0)), sites, Contact(), _grey(), plan, sampler, 16, 4, 1
    )


def test_integrate_function_reference_is_what_capture_compares():
    """Guard for the comparisons above: with compiled_kernels false the capture really takes integrate_function
    (a plan the kernel handles gives the numpy path's estimate through the generic integrator)."""
    sites = GridPhotosites(3, 5, 5e-6, 5e-6, BoxAperture(5e-6, 5e-6))
    scene = ZonePlate(3e9)
    plan = plan_imaging(scene, sites, Contact(), Shutter(0.01), _grey(), method="monte_carlo", planner=False)
    from service.engine.imaging import make_integrand  # noqa: PLC0415  (test helper)

    f = make_integrand(scene, sites, Contact(), Shutter(0.01), _grey(), plan)
    ref = integrate_function(f, sites.count, make_sampler("sobol"), 16, 4, plan.dims, 3)
    est = kernels.integrate_plan_area(
        scene, sites, Contact(), _grey(), plan, make_sampler("sobol"), 16, 4, 3, shutter=Shutter(0.01)
    )
    assert est is not None
    assert est.mean.tobytes() == ref.mean.tobytes() and est.std_error.tobytes() == ref.std_error.tobytes()


def test_a_check_between_chunks_keeps_the_bytes_and_can_stop(monkeypatch):
    """``check`` runs before every chunk of whole blocks (a request's deadline or disconnect); the chunked run
    gives the same bytes, and an exception from the check stops it."""
    sites = GridPhotosites(40, 100, 5e-6, 5e-6, BoxAperture(4e-6, 4e-6))
    scene = ZonePlate(3e9)
    lens = ThinLens(0.01, 2.0, 0.5, 0.5)
    plan = plan_imaging(scene, sites, lens, Shutter(0.01), _grey(), method="monte_carlo")
    args = (scene, sites, lens, _grey(), plan, make_sampler("owen_sobol"), 16, 4, 2)
    kernels.warm_up()  # waits for a background warm-up (meanwhile the kernel would give None)
    whole = kernels.integrate_plan_area(*args)
    monkeypatch.setattr(kernels, "CHECK_SAMPLES", 16 * 1024)  # one block per chunk: 4 chunks
    calls = []
    chunked = kernels.integrate_plan_area(*args, check=lambda: calls.append(1))
    assert whole is not None and chunked is not None and len(calls) == 4
    assert chunked.mean.tobytes() == whole.mean.tobytes()
    assert chunked.std_error.tobytes() == whole.std_error.tobytes()

    class Stop(Exception):
        pass

    def stop_second():
        calls.append(1)
        if len(calls) > 5:
            raise Stop

    with pytest.raises(Stop):
        kernels.integrate_plan_area(*args, check=stop_second)
