"""The full imager integral: optics, time, spectrum and the planner, against closed forms."""

import math

import numpy as np
import pytest
from exact import grey_photons
from scipy.constants import c as C_LIGHT
from scipy.constants import h as H_PLANCK
from scipy.integrate import quad

from service import app as engine
from service.engine.imaging import AiryPSF
from service.engine.optics import Pinhole, ThinLens, concentric_disk, disk_irradiance_factor
from service.engine.shutter import Shutter, _trapezoid_inverse_cdf, flicker_exposure_factor
from service.engine.spectra import Spectrum, cmfs, flat, illuminant, integrate_product


def cap(
    scene,
    rows=16,
    columns=16,
    pitch=5e-6,
    optics=None,
    spp=16,
    sampler="jittered",
    quantity="filtered_radiance",
    exposure=0.01,
    shutter=None,
    seed=0,
    **sampling,
):
    req = {
        "scene": scene,
        "sensor": {"kind": "ccd", "rows": rows, "columns": columns, "pitch_m": pitch},
        "exposure_s": exposure,
        "optics": optics,
        "output_quantity": quantity,
        "sampling": {"sampler": sampler, "samples_per_pixel": spp, "seed": seed, **sampling},
    }
    if shutter:
        req["shutter"] = shutter
    return engine.capture(req)


# ---------------------------------------------------------------- optics
def test_concentric_disk_is_area_preserving_and_inside():
    u = np.random.default_rng(0).random((200000, 2))
    x, y = concentric_disk(u[:, 0], u[:, 1])
    r2 = x * x + y * y
    assert r2.max() <= 1.0 + 1e-12
    assert np.mean(r2 < 0.25) == pytest.approx(0.25, abs=0.005)  # uniform: P(r < 1/2) = 1/4
    x0, y0 = concentric_disk(np.array([0.5]), np.array([0.5]))
    assert x0[0] == 0 and y0[0] == 0


@pytest.mark.parametrize("h", [0.0, 1e-3, 5e-3, 2e-2])
def test_disk_view_factor_matches_quadrature(h):
    from scipy import integrate

    s, a = 0.05, 0.01
    f = lambda r, phi: r * s * s / ((r * r + h * h - 2 * r * h * math.cos(phi)) + s * s) ** 2
    ref, _ = integrate.dblquad(lambda phi, r: f(r, phi), 0, a, 0, 2 * math.pi, epsabs=1e-14)
    assert disk_irradiance_factor(h, s, a) == pytest.approx(ref, rel=1e-9)


def test_thin_lens_on_axis_throughput_is_pi_sin2():
    lens = ThinLens(0.05, 2.0, math.inf, 10.0)
    a = 0.05 / 4
    assert lens.throughput_sr == pytest.approx(math.pi * a * a / (0.05**2 + a * a), rel=1e-14)
    assert lens.throughput_sr == pytest.approx(disk_irradiance_factor(0.0, 0.05, a), rel=1e-12)


def test_uniform_scene_through_thin_lens_shows_exact_relative_illumination():
    # wide sensor (10 mm) behind a 10 mm lens: strong cos⁴-type fall-off, sampled pupil (planner off)
    pitch, n = 1e-3, 10
    optics = {"kind": "thin_lens", "focal_length_m": 0.01, "f_number": 2.0, "scene_distance_m": 5.0}
    r = cap(
        {"kind": "uniform", "radiance": 3.0},
        rows=n,
        columns=n,
        pitch=pitch,
        optics=optics,
        spp=64,
        planner=False,
        method="monte_carlo",
    )
    lens = ThinLens(0.01, 2.0, math.inf, 5.0)
    # reference: view factor averaged over each pixel (dense midpoint rule)
    k = 24
    ref = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            xc, yc = (j - (n - 1) / 2) * pitch, ((n - 1) / 2 - i) * pitch
            off = (np.arange(k) + 0.5) / k - 0.5
            xs, ys = np.meshgrid(xc + off * pitch, yc + off * pitch)
            ref[i, j] = (
                3.0
                * np.mean(disk_irradiance_factor(np.hypot(xs, ys), lens.image_distance_m, lens.pupil_radius_m))
                / lens.throughput_sr
            )
    z = np.abs(r.mean - ref) / r.std_error
    assert np.mean(z < 4) > 0.95
    assert ref[0, 0] < 0.75 * ref[n // 2, n // 2]  # the fall-off is real
    assert r.plan["dimensions"]["direction"]["status"] == "sampled"
    # planner on: direction in closed form, same answer within the sampled run's error
    r2 = cap({"kind": "uniform", "radiance": 3.0}, rows=n, columns=n, pitch=pitch, optics=optics, spp=64)
    assert r2.plan["dimensions"]["direction"]["status"] == "exact"
    assert np.mean(np.abs(r2.mean - ref) < 4 * r.std_error + 1e-12) > 0.95


def test_thin_lens_electrons_on_axis_equal_the_photon_count():
    optics = {
        "kind": "thin_lens",
        "focal_length_m": 0.05,
        "f_number": 4.0,
        "scene_distance_m": 3.0,
        "focus_distance_m": "infinity",
    }
    r = cap(
        {"kind": "uniform", "radiance": 0.02},
        rows=2,
        columns=2,
        pitch=2e-6,
        optics=optics,
        quantity="electrons",
        exposure=0.005,
    )
    a, si = 0.05 / 8, 0.05
    G = math.pi * a * a / (si * si + a * a)
    spectral = (700**2 - 400**2) / 2 * 1e-9 / (H_PLANCK * C_LIGHT)
    expected = 0.02 * (2e-6) ** 2 * G * 0.005 * spectral * 0.6
    np.testing.assert_allclose(r.mean, expected, rtol=1e-6)  # 2 µm pixels 2.5 µm off axis: cos⁴ ≈ 1 − 1e-8


def _disk_esf(d, radius):
    """Fraction of a uniform disk of radius R right of a line at signed distance d from its centre."""
    d = np.clip(d / radius, -1, 1)
    return 1 - (np.arccos(d) - d * np.sqrt(1 - d * d)) / math.pi  # one minus the circular segment beyond d


def test_defocus_blur_is_the_geometric_blur_circle():
    # a vertical edge through a lens focused at 1 m, scene at 2 m: ESF of a disk of the blur diameter
    f, N, so, d = 0.05, 2.0, 1.0, 2.0
    optics = {"kind": "thin_lens", "focal_length_m": f, "f_number": N, "focus_distance_m": so, "scene_distance_m": d}
    lens = ThinLens(f, N, so, d)
    blur = lens.blur_diameter_m()
    pitch = blur / 16
    cols = 48
    r = cap(
        {"kind": "slanted_edge", "angle_deg": 0.0, "contrast": 1.0, "mean_radiance": 1.0},
        rows=1,
        columns=cols,
        pitch=pitch,
        optics=optics,
        spp=256,
        sampler="sobol",
    )
    x = (np.arange(cols) - (cols - 1) / 2) * pitch
    expect = 2.0 * _disk_esf(x, blur / 2)
    np.testing.assert_allclose(r.mean[0], expect, atol=0.03)
    assert r.mean[0, 0] < 0.01 and r.mean[0, -1] > 1.99


@pytest.mark.parametrize("n", [0.5, 1.0, 8.0])
def test_pinhole_throughput_is_the_exact_projected_solid_angle(n):
    """∫cos θ dω over the cone the pinhole disk subtends, by quadrature: 2π ∫₀^θmax cos θ sin θ dθ."""
    f = 0.01
    a = f / (2 * n)
    exact, _ = quad(lambda t: 2 * math.pi * math.cos(t) * math.sin(t), 0.0, math.atan(a / f))
    assert Pinhole(f, n, 2.0).throughput_sr == pytest.approx(exact, rel=1e-12)
    if n == 0.5:
        assert math.pi * a * a / f**2 == pytest.approx(2 * exact)  # the old small-aperture form: twice too large


def test_pinhole_photons_of_a_uniform_field_match_the_radiometric_count():
    sensor = {"kind": "ccd", "rows": 3, "columns": 3, "pitch_m": 5e-6, "fill_factor": 1.0}
    sensor.update(quantum_efficiency=1.0, wavelength_range_nm=[450.0, 650.0])
    r = engine.capture(
        {
            "scene": {"kind": "uniform", "radiance": 0.03},
            "sensor": sensor,
            "optics": {"kind": "pinhole", "focal_length_m": 1.0, "f_number": 0.5, "scene_distance_m": 1.0},
            "output_quantity": "photons",
            "exposure_s": 0.004,
        }
    )
    expected = grey_photons(0.03, 5e-6, 1.0, 0.5, 0.004, 450.0, 650.0)  # L·A·π/(1 + 4N²)·t·∫λ/(hc)
    assert r.mean[1, 1] == pytest.approx(expected, rel=1e-9)


def test_pinhole_maps_with_magnification_and_cos4():
    p = Pinhole(0.01, 8.0, 2.0)
    qx, qy, w = p.map(np.array([0.0, 0.01]), np.array([0.0, 0.0]))
    assert qx[1] == pytest.approx(2.0) and w[0] == 1.0
    assert w[1] == pytest.approx(0.25)  # 45°: cos⁴ = 1/4


# ---------------------------------------------------------------- time
def test_trapezoid_shutter_samples_its_shape():
    u = (np.arange(200000) + 0.5) / 200000
    t = _trapezoid_inverse_cdf(u, 10.0, 2.0, 4.0)
    hist, edges = np.histogram(t, bins=50, range=(0, 10))
    centres = 0.5 * (edges[1:] + edges[:-1])
    shape = np.clip(np.minimum(centres / 2.0, (10 - centres) / 4.0), 0, 1)
    np.testing.assert_allclose(hist / hist.max(), shape / shape.max(), atol=0.03)
    assert Shutter(10.0, 2.0, 4.0).effective_exposure_s == 7.0


def test_trapezoid_effective_exposure_scales_electrons():
    a = cap({"kind": "uniform", "radiance": 1e-3}, rows=2, columns=2, quantity="electrons", exposure=0.01)
    b = cap(
        {"kind": "uniform", "radiance": 1e-3},
        rows=2,
        columns=2,
        quantity="electrons",
        exposure=0.01,
        shutter={"open_s": 0.002, "close_s": 0.004},
    )
    np.testing.assert_allclose(b.mean / a.mean, 0.007 / 0.01, rtol=1e-12)


def test_motion_blur_of_a_moving_edge_is_a_ramp_of_width_v_t():
    v, T, pitch, cols = 1e-3, 0.02, 1e-6, 40  # blur 20 µm = 20 pixels
    r = cap(
        {
            "kind": "slanted_edge",
            "angle_deg": 0.0,
            "contrast": 1.0,
            "mean_radiance": 1.0,
            "velocity_m_s": [v, 0.0],
            "center_m": [-1e-5, 0.0],
        },
        rows=1,
        columns=cols,
        pitch=pitch,
        exposure=T,
        spp=64,
        sampler="sobol",
    )
    assert r.plan["dimensions"]["time"]["status"] == "sampled"
    x = (np.arange(cols) - (cols - 1) / 2) * pitch
    # edge moves from −10 µm to +10 µm: bright fraction at x is the fraction of time the edge is left of x
    frac = np.clip((x - (-1e-5)) / (v * T), 0, 1)
    np.testing.assert_allclose(r.mean[0], 2 * frac, atol=0.05)


def test_rolling_shutter_skews_a_moving_vertical_edge():
    v, delay, pitch = 2e-3, 1e-3, 1e-6  # each row later by 1 ms: edge 2 µm further right per row
    rows, cols = 6, 40
    r = cap(
        {
            "kind": "slanted_edge",
            "angle_deg": 0.0,
            "contrast": 1.0,
            "mean_radiance": 1.0,
            "velocity_m_s": [v, 0.0],
            "center_m": [-1.5e-5, 0.0],
        },
        rows=rows,
        columns=cols,
        pitch=pitch,
        exposure=1e-5,
        spp=16,
        shutter={"line_delay_s": delay},
    )
    # edge position per row: where the bright fraction crosses 1/2
    pos = []
    x = (np.arange(cols) - (cols - 1) / 2) * pitch
    for row in r.mean:
        pos.append(np.interp(1.0, row, x))
    shifts = np.diff(pos)
    np.testing.assert_allclose(shifts, v * delay, rtol=0.05)


def test_flicker_exact_factor_and_sampled_time_agree():
    f, m, T = 130.0, 0.8, 0.004
    scene = {"kind": "uniform", "radiance": 1.0, "flicker": {"frequency_hz": f, "modulation": m, "phase_rad": 0.3}}
    exact = cap(scene, rows=4, columns=4, exposure=T, shutter={"line_delay_s": 5e-4})
    assert exact.plan["dimensions"]["time"]["status"] == "exact"
    sampled = cap(scene, rows=4, columns=4, exposure=T, shutter={"line_delay_s": 5e-4}, planner=False, spp=64)
    assert sampled.plan["dimensions"]["time"]["status"] == "sampled"
    w = 2 * math.pi * f
    rows = np.arange(4)[:, None] * 5e-4
    closed = 1 + m * (np.cos(w * rows + 0.3) - np.cos(w * (rows + T) + 0.3)) / (w * T)
    np.testing.assert_allclose(exact.mean, np.broadcast_to(closed, (4, 4)), rtol=1e-12)
    assert np.all(np.abs(sampled.mean - closed) < 5 * sampled.std_error)
    assert np.ptp(exact.mean[:, 0]) > 0.1  # rows see different phases: temporal strobing bands


def test_moving_flickering_source_keeps_its_flicker():
    """A uniform source that moves and flickers: motion changes nothing on a uniform field, so each row's mean is
    the flicker's closed-form time average over that row's exposure (the motion once hid the flicker: t = 0)."""
    f, m, T = 130.0, 0.8, 0.004
    scene = {
        "kind": "uniform",
        "radiance": 1.0,
        "flicker": {"frequency_hz": f, "modulation": m, "phase_rad": 0.3},
        "velocity_m_s": [1e-3, 0.0],
    }
    r = cap(scene, rows=4, columns=4, exposure=T, shutter={"line_delay_s": 5e-4}, spp=64)
    assert r.plan["dimensions"]["time"]["status"] == "sampled"
    w = 2 * math.pi * f
    rows = np.arange(4)[:, None] * 5e-4
    closed = np.broadcast_to(1 + m * (np.cos(w * rows + 0.3) - np.cos(w * (rows + T) + 0.3)) / (w * T), (4, 4))
    assert np.all(np.abs(r.mean - closed) < 5 * r.std_error)
    assert np.ptp(r.mean[:, 0]) > 0.1


def test_flicker_factor_limits():
    sh = Shutter(1e-9)
    assert flicker_exposure_factor(sh, 50.0, 1.0, 0.0, 0.0) == pytest.approx(1.0, abs=1e-6)
    assert flicker_exposure_factor(Shutter(0.02), 50.0, 1.0, 0.0, 0.0) == pytest.approx(1.0, abs=1e-12)  # one period


# ---------------------------------------------------------------- spectrum
def test_product_integral_reproduces_colour_sd_to_xyz():
    from service.engine.spectra import colour_science

    colour = colour_science()
    sd = colour.SDS_COLOURCHECKERS["ColorChecker N Ohta"]["dark skin"]
    d65 = illuminant("D65")
    refl = Spectrum(np.asarray(sd.wavelengths, float), np.asarray(sd.values, float))
    shape = colour.SpectralShape(360, 830, 1)
    cm = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    ill = colour.SDS_ILLUMINANTS["D65"].copy().align(shape)
    ref = colour.sd_to_XYZ(
        sd.copy().align(shape, interpolator=colour.LinearInterpolator), cm, ill, method="Integration"
    )
    x, y, z = cmfs()
    # resample the reflectance on the illuminant's grid (as sd_to_XYZ aligns everything to 1 nm)
    grid = np.arange(360.0, 831.0)
    r1 = Spectrum(grid, np.interp(grid, refl.wavelengths_nm, refl.values))
    k = 100.0 / integrate_product(d65, y)
    ours = [k * integrate_product(d65, r1, q) for q in (x, y, z)]
    np.testing.assert_allclose(ours, ref, rtol=1e-4)


def test_lines_are_integrated_exactly_on_and_between_samples():
    q = Spectrum(np.array([500.0, 600.0]), np.array([0.2, 0.8]))
    for wl in (500.0, 550.0, 587.3):
        line = Spectrum(np.zeros(0), np.zeros(0), ((wl, 2.0),))
        expect = 2.0 * float(np.interp(wl, [500, 600], [0.2, 0.8])) * wl / (H_PLANCK * C_LIGHT * 1e9)
        assert integrate_product(q, line, photon=True) == pytest.approx(expect, rel=1e-14)


@pytest.mark.parametrize("planner", [True, False])
def test_laser_line_scene_electrons_exact_with_and_without_planner(planner):
    wl, P = 532.0, 0.05  # W·sr⁻¹·m⁻² in one line
    scene = {
        "kind": "uniform",
        "radiance": 1.0,
        "spectrum": {"kind": "table", "lines": [{"wavelength_nm": wl, "radiance_w_sr_m2": P}]},
    }
    r = cap(scene, rows=2, columns=2, quantity="electrons", exposure=1e-3, planner=planner)
    G = math.pi / (1 + 4 * 2.8**2)
    expected = P * (5e-6) ** 2 * G * 1e-3 * 0.6 * wl * 1e-9 / (H_PLANCK * C_LIGHT)
    np.testing.assert_allclose(r.mean, expected, rtol=1e-9)
    assert r.plan["dimensions"]["wavelength"]["status"] == ("exact" if planner else "sampled")


def test_blackbody_luminance_scaling():
    from service.app.build import build_spectrum
    from service.app.requests import BlackbodySpectrum

    spd = build_spectrum(BlackbodySpectrum(kind="blackbody", temperature_k=3000, luminance_cd_m2=250.0))
    assert 683.0 * integrate_product(spd, cmfs()[1]) == pytest.approx(250.0, rel=1e-12)


def test_spectral_scene_filtered_radiance_is_the_q_weighted_mean():
    scene = {"kind": "uniform", "radiance": 2.0, "spectrum": {"kind": "illuminant", "name": "A", "luminance_cd_m2": 10}}
    r = cap(scene, rows=2, columns=2)
    from service.app.build import build_spectrum
    from service.app.requests import IlluminantSpectrum

    spd = build_spectrum(IlluminantSpectrum(kind="illuminant", name="A", luminance_cd_m2=10))
    q = flat((400, 700), 0.6)
    expect = 2.0 * integrate_product(q, spd, photon=True) / integrate_product(q, photon=True)
    np.testing.assert_allclose(r.mean, expect, rtol=1e-12)
    assert r.plan["dimensions"]["wavelength"]["status"] == "exact"


# ---------------------------------------------------------------- planner
def test_planner_never_worse_than_planner_off_at_equal_cost():
    from tests_exact_helpers import rmse_against

    flick = {
        "kind": "zone_plate",
        "k": 5e8,
        "amplitude": 0.5,
        "offset": 1.0,
        "flicker": {"frequency_hz": 90.0, "modulation": 1.0},
    }
    for scene in (flick, {"kind": "zone_plate", "k": 5e8, "amplitude": 0.5, "offset": 1.0}):
        on = [rmse_against(cap(scene, spp=16, seed=s, exposure=0.003)) for s in range(3)]
        off = [
            rmse_against(cap(scene, spp=16, seed=s, exposure=0.003, planner=False, method="monte_carlo"))
            for s in range(3)
        ]
        assert np.mean(on) <= np.mean(off) * 1.0000001


def test_adaptive_sampling_reaches_the_target_and_spends_where_needed():
    scene = {"kind": "slanted_edge", "angle_deg": 7.0, "contrast": 0.5, "mean_radiance": 1.0}
    r = cap(scene, rows=16, columns=16, spp=8, method="monte_carlo", target_rel_error=0.01, max_samples_per_pixel=4096)
    used = r.plan["samples_used"]
    assert used["max"] > used["mean"] > 8  # edge pixels got more samples than flat ones
    ok = r.std_error <= 0.01 * np.abs(r.mean) + 1e-12
    assert np.mean(ok) > 0.97
    assert r.plan["method"] == "adaptive"


def test_airy_encircled_energy():
    psf = AiryPSF()
    u = np.random.default_rng(1).random((2, 400000))
    dx, dy = psf.offsets(u[0], u[1], 550.0, 4.0)
    v = np.hypot(dx, dy) * math.pi / (550e-9 * 4.0)
    assert np.mean(v < 3.8317) == pytest.approx(0.838 / 0.99199, abs=0.005)  # first dark ring
    assert np.mean(v < 7.0156) == pytest.approx(0.910 / 0.99199, abs=0.005)  # second


def test_diffraction_samples_wavelength_and_blurs_an_edge():
    optics = {
        "kind": "thin_lens",
        "focal_length_m": 0.05,
        "f_number": 16.0,
        "scene_distance_m": 1e6,
        "diffraction": True,
    }
    r = cap(
        {"kind": "slanted_edge", "angle_deg": 0.0, "contrast": 1.0, "mean_radiance": 1.0},
        rows=1,
        columns=24,
        pitch=1e-6,
        optics=optics,
        spp=64,
    )
    assert r.plan["dimensions"]["wavelength"]["status"] == "sampled"
    row = r.mean[0]
    assert 0.05 < row[10] < 1.0 < row[13] < 1.95  # Airy disk radius 1.22 λN ≈ 11 µm spreads the edge


# ---------------------------------------------------------------- numerical hard cases
def test_grazing_incidence_weights_are_finite_and_non_negative():
    lens = ThinLens(1e-3, 0.5, math.inf, 1.0)
    xs = np.array([0.0, 1.0, 1e3])
    qx, qy, w = lens.map(xs[:, None], np.zeros((3, 1)), np.random.default_rng(0).random((3, 1, 2)))
    assert np.all(np.isfinite(w)) and np.all(w >= 0) and w[-1, 0] < 1e-20


@pytest.mark.parametrize("N", [0.5, 1.4, 8.0, 64.0])
def test_f_numbers_from_half_to_64(N):
    r = cap(
        {"kind": "uniform", "radiance": 1.0},
        rows=2,
        columns=2,
        optics={
            "kind": "thin_lens",
            "focal_length_m": 0.05,
            "f_number": N,
            "scene_distance_m": 2.0,
            "focus_distance_m": "infinity",
        },
        quantity="electrons",
    )
    a = 0.05 / (2 * N)
    G = math.pi * a * a / (0.05**2 + a * a)
    assert np.all(np.isfinite(r.mean)) and r.mean[0, 0] == pytest.approx(
        1.0 * 25e-12 * G * 0.01 * 0.6 * (700**2 - 400**2) / 2 * 1e-9 / (H_PLANCK * C_LIGHT), rel=1e-6
    )


@pytest.mark.parametrize("pitch", [0.5e-6, 50e-6])
def test_pixel_sizes_and_huge_zone_plate_phase(pitch):
    k = 1e6 / (64 * pitch) ** 2  # k·r² ≥ 1e6 rad at the edge of a 128-pixel sensor
    r = cap(
        {"kind": "zone_plate", "k": k, "amplitude": 1.0, "offset": 1.0},
        rows=128,
        columns=128,
        pitch=pitch,
        method="exact",
    )
    assert np.all(np.isfinite(r.mean)) and np.all(r.mean >= -1e-9) and np.all(r.mean <= 2 + 1e-9)


def test_radiances_1e_minus6_to_1e6_and_exposures_1us_to_100s():
    for L in (1e-6, 1e6):
        for t in (1e-6, 100.0):
            r = cap(
                {"kind": "checkerboard", "square_m": 5e-6, "low": L, "high": L * 10},
                rows=4,
                columns=4,
                quantity="electrons",
                exposure=t,
            )
            assert np.all(np.isfinite(r.mean)) and np.all(r.mean > 0)


@pytest.mark.parametrize("rows,columns", [(1, 10000), (10000, 1)])
def test_ten_thousand_photosites_on_a_side(rows, columns):
    from tests_exact_helpers import rmse_against

    r = cap(
        {"kind": "zone_plate", "k": 1e8, "amplitude": 0.5, "offset": 0.5},
        rows=rows,
        columns=columns,
        spp=4,
        method="monte_carlo",
    )
    assert r.mean.shape == (rows, columns)
    assert rmse_against(r) < 5 * r.estimated_rmse


def _line_mtf(nu, band, spp=256, seed=0):
    """Modulation of a 550 nm line grating imaged by an f = 10 mm, f/8 thin lens focused at 1 m (working
    f-number N_w = s_i/(2a)), at ν × the diffraction cutoff 1/(λ N_w) on the sensor, fitted by least squares
    over 8 rows of 12 pixels per period and divided by the pixels' box MTF sinc(p·f)."""
    f, n, d, lam = 0.01, 8.0, 1.0, 550.0
    si = 1 / (1 / f - 1 / d)
    fs = nu / (lam * 1e-9 * si / f * n)
    pitch, cols = 1 / fs / 12, 120
    line = {"kind": "table", "lines": [{"wavelength_nm": lam, "radiance_w_sr_m2": 1.0}]}
    r = engine.capture(
        {
            "scene": {
                "kind": "grating",
                "frequency_cycles_per_m": fs * si / d,
                "amplitude": 0.5,
                "offset": 0.5,
                "spectrum": line,
            },
            "sensor": {"kind": "ccd", "rows": 8, "columns": cols, "pitch_m": pitch, "wavelength_range_nm": list(band)},
            "optics": {
                "kind": "thin_lens",
                "focal_length_m": f,
                "f_number": n,
                "focus_distance_m": d,
                "scene_distance_m": d,
                "diffraction": True,
            },
            "sampling": {"sampler": "owen_sobol", "samples_per_pixel": spp, "seed": seed, "method": "monte_carlo"},
        }
    )
    x = (np.arange(cols) - (cols - 1) / 2) * pitch
    a = np.stack([np.ones(cols), np.cos(2 * np.pi * fs * x), np.sin(2 * np.pi * fs * x)], axis=1)
    c = np.linalg.lstsq(a, r.mean.mean(axis=0), rcond=None)[0]
    return math.hypot(c[1], c[2]) / c[0] / np.sinc(pitch * fs)


@pytest.mark.parametrize("band", [(380.0, 560.0), (400.0, 700.0), (545.0, 555.0)])
def test_a_spectral_line_is_diffracted_at_its_own_wavelength(band):
    """Before: the Airy PSF's λ was drawn ∝ Q(λ)·λ over the sensor band and the line added whatever that λ,
    so shorter wavelengths of the band passed the 550 nm cutoff (MTF 0.026 there over 400–700 nm)."""
    assert _line_mtf(1.0, band) < 0.006  # the incoherent MTF of a circular pupil is 0 from the cutoff on
    # half the cutoff: (2/π)(acos ν − ν√(1 − ν²)) = 0.391 for the full Airy pattern; the PSF is truncated at
    # v = 80 (encircled energy 0.992), which moves it by under 0.005
    nu = 0.5
    airy = 2 / math.pi * (math.acos(nu) - nu * math.sqrt(1 - nu * nu))
    assert _line_mtf(nu, band) == pytest.approx(airy, abs=0.006)
