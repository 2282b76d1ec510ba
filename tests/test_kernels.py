"""The compiled kernels (service.engine.kernels) against the numpy reference path, on the same requests.

Stated agreement: identical bytes.  The kernels draw numpy's own streams (SeedSequence + PCG64 re-implemented,
checked here against numpy), evaluate the scenes with the same operations and form the moments' sums in
numpy einsum's order, so mean, std_error and dof are the same float64 values and the encoded outputs the
same bytes — for every sampler and scene family, across block boundaries (1024 photosites), with one sample
per replicate, with colour classes and spectral weights, and at extreme magnitudes.
"""

from __future__ import annotations

import numba
import numpy as np
import pytest

from service import capture
from service.app.codecs import encode
from service.engine import kernels, kernels_rng
from service.engine.imaging import plan_imaging
from service.engine.limits import Limits
from service.engine.optics import Contact, ThinLens
from service.engine.photosites import BoxAperture, GridPhotosites
from service.engine.samplers import SAMPLER_NAMES, _block_rng
from service.engine.scenes import ZonePlate
from service.engine.shutter import Shutter
from service.engine.spectra import Spectrum

SCENES = {
    "zone_plate": {"kind": "zone_plate", "k": 3e9, "amplitude": 0.7, "offset": 0.8},
    "slanted_edge": {"kind": "slanted_edge", "angle_deg": 5, "contrast": 0.5, "mean_radiance": 0.3},
    "checkerboard": {"kind": "checkerboard", "square_m": 3.7e-6, "phase_m": [1e-7, 0], "low": 0.1, "high": 0.9},
    "grating": {"kind": "grating", "frequency_cycles_per_m": 30000, "angle_deg": 20, "amplitude": 0.5},
    "uniform": {"kind": "uniform", "radiance": 0.25},
}


def _request(scene: dict, sampler: str, spp: int = 16, rows: int = 23, columns: int = 97, **sampling) -> dict:
    return {
        "scene": scene,
        "sensor": {"kind": "ccd", "rows": rows, "columns": columns, "pitch_m": 5e-6, "fill_factor": 0.8},
        "sampling": {"sampler": sampler, "samples_per_pixel": spp, "seed": 7, "method": "monte_carlo", **sampling},
        "output_quantity": "filtered_radiance",
    }


def _both(request: dict):
    kernels.warm_up()  # waits for a background warm-up (a capture meanwhile would take the numpy path)
    runs = []
    run = kernels._run
    kernels._run = lambda *args: (runs.append(1), run(*args))
    try:
        fast = capture(request, Limits())
        assert runs, "the compiled kernel did not run"
        ref = capture(request, Limits(compiled_kernels=False))
        assert len(runs) == 1
    finally:
        kernels._run = run
    return fast, ref


def _same(fast, ref) -> None:
    for name in ("mean", "std_error"):
        a, b = np.asarray(getattr(fast, name)), np.asarray(getattr(ref, name))
        assert a.dtype == b.dtype and a.shape == b.shape
        assert a.tobytes() == b.tobytes(), name
    assert encode(fast, "exr") == encode(ref, "exr")


@numba.njit
def _doubles(st: np.ndarray, n: int) -> np.ndarray:  # pragma: no cover - compiled
    out = np.empty(n)
    s_hi, s_lo, i_hi, i_lo = st[0], st[1], st[2], st[3]
    for i in range(n):
        out[i], s_hi, s_lo = kernels_rng.draw_double(s_hi, s_lo, i_hi, i_lo)
    return out


@numba.njit
def _uint64s(st: np.ndarray, n: int) -> np.ndarray:  # pragma: no cover - compiled
    out = np.empty(n, dtype=np.uint64)
    s_hi, s_lo, i_hi, i_lo = st[0], st[1], st[2], st[3]
    for i in range(n):
        out[i], s_hi, s_lo = kernels_rng.draw_uint64(s_hi, s_lo, i_hi, i_lo)
    return out


@pytest.mark.parametrize("seed,stream", [(0, 0), (1, 3), (2**40 + 5, 7), (2**63 - 1, 105), (123456789, 28)])
def test_streams_are_numpys(seed, stream):
    """SeedSequence([seed, stream, block]) → PCG64 → random() / integers(0, 2³², uint32), bit for bit."""
    states = kernels_rng.block_states(seed, stream, 0, 70)
    for block in (0, 1, 69):
        ref = _block_rng(seed, stream, block)
        assert np.array_equal(_doubles(states[block], 500), ref.random(500))
        ref = _block_rng(seed, stream, block)
        u32 = ref.integers(0, 2**32, size=500, dtype=np.uint32)
        u64 = _uint64s(states[block], 250)
        mine = np.stack([u64 & 0xFFFFFFFF, u64 >> 32], axis=1).reshape(-1).astype(np.uint32)
        assert np.array_equal(mine, u32)


def test_seed_words_match_numpy_entropy():
    assert list(kernels_rng.seed_words((0, 5, 2**32 + 3))) == [0, 5, 3, 1]
    with pytest.raises(ValueError):
        kernels_rng.seed_words((-1,))


@pytest.mark.parametrize("sampler", SAMPLER_NAMES)
@pytest.mark.parametrize("scene", sorted(SCENES))
def test_kernel_gives_the_numpy_bytes(sampler, scene):
    # 23 × 97 = 2231 photosites: three blocks, the last one partial
    fast, ref = _both(_request(SCENES[scene], sampler))
    _same(fast, ref)
    assert fast.plan == ref.plan


@pytest.mark.parametrize(
    "sampler,spp,replicates",
    [("random", 4, None), ("jittered", 4, 4), ("sobol", 64, 4), ("owen_sobol", 48, 3), ("multijittered", 36, 2)],
)
def test_kernel_bytes_across_replicate_shapes(sampler, spp, replicates):
    """One sample per replicate (no within-replicate moments), 16 per replicate (einsum's blocks of 8), odd
    replicate counts and non-square strata."""
    sampling = {} if replicates is None else {"replicates": replicates}
    _same(*_both(_request(SCENES["zone_plate"], sampler, spp, rows=9, columns=130, **sampling)))


def test_kernel_bytes_with_colour_classes_and_a_spectrum():
    """Bayer classes with their own spectral weights W[c] (a separable illuminant spectrum)."""
    scene = {**SCENES["slanted_edge"], "spectrum": {"kind": "blackbody", "temperature_k": 3200, "luminance_cd_m2": 50}}
    request = _request(scene, "jittered", rows=32, columns=40)
    request["sensor"].update(cfa="RGGB", qe_preset="Nikon 5100 (NPL)", qe_peak=0.5)
    fast, ref = _both(request)
    _same(fast, ref)
    # the classes really differ: the red and blue photosites of a flat region do not agree
    assert not np.allclose(fast.mean[0, 0], fast.mean[1, 1])


def test_kernel_bytes_at_extreme_magnitudes():
    """A tiny signal on a huge offset (the shifted moments must cancel it exactly) and an all-zero scene."""
    big = {"kind": "zone_plate", "k": 3e9, "amplitude": 1e-9, "offset": 1e3}
    fast, ref = _both(_request(big, "sobol", rows=16, columns=16))
    _same(fast, ref)
    assert np.all(np.isfinite(fast.std_error)) and np.all(fast.std_error > 0)
    zero = {"kind": "uniform", "radiance": 0.0}
    fast, ref = _both(_request(zero, "random", rows=8, columns=8))
    _same(fast, ref)
    assert np.all(fast.mean == 0.0) and np.all(fast.std_error == 0.0)


def test_kernel_applies_only_where_it_should():
    sites = GridPhotosites(4, 4, 5e-6, 5e-6, BoxAperture(5e-6, 5e-6))
    grey = [Spectrum(np.array([400.0, 700.0]), np.array([1.0, 1.0]))]
    shutter = Shutter(0.01)
    scene = ZonePlate(3e9)
    plan = plan_imaging(scene, sites, Contact(), shutter, grey, method="monte_carlo")
    assert kernels.plan_applies(plan, Contact())
    est = kernels.integrate_plan_area(scene, sites, Contact(), grey, plan, _sampler("sobol"), 16, 4, 1)
    assert est is not None and est.mean.shape == (16,)
    lens = ThinLens(focal_length_m=0.01, f_number=4, scene_distance_m=2.0, focus_distance_m=2.0)
    plan_lens = plan_imaging(scene, sites, lens, shutter, grey, method="monte_carlo", diffraction=True)
    assert not kernels.plan_applies(plan_lens, lens)
    assert kernels.integrate_plan_area(scene, sites, lens, grey, plan_lens, _sampler("sobol"), 16, 4, 1) is None
    closed = plan_imaging(scene, sites, Contact(), shutter, grey)  # the planner's closed form: nothing to sample
    assert not kernels.plan_applies(closed, Contact())


def test_a_capture_does_not_wait_for_a_background_warm_up(monkeypatch):
    """While the kernels load in the background (the warm-up holds its lock), a capture takes the numpy path."""
    sites = GridPhotosites(4, 4, 5e-6, 5e-6, BoxAperture(5e-6, 5e-6))
    args = (ZonePlate(3e9), sites, Contact(), _sampler("jittered"), 16, 4, 1, np.ones(1))
    kernels.warm_up()  # let any warm-up already started (e.g. by an app made in this process) finish first
    monkeypatch.setattr(kernels, "_WARM", {})
    with kernels._WARM_LOCK:
        assert kernels.integrate_area(*args) is None
    assert kernels.integrate_area(*args) is not None  # not loading: it warms up itself and runs


def test_warm_up_reports_its_time():
    seconds = kernels.warm_up()
    assert seconds >= 0.0 and kernels.warm_up_seconds() == seconds


def _sampler(name: str):
    from service.engine.samplers import make_sampler  # noqa: PLC0415  (test helper)

    return make_sampler(name)
