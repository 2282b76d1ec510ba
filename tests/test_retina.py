"""Cone mosaics: density, spacing, cone types, excitation against closed forms, aliasing vs disorder."""

import math

import numpy as np
import pytest
from scipy.constants import c as C_LIGHT
from scipy.constants import h as H_PLANCK
from scipy.spatial import cKDTree

from sensor_models.retina import (
    EyePath,
    WestheimerPSF,
    cone_density_mm2,
    deg_to_mm,
    expected_cone_count,
    generate_mosaic,
    hex_spacing_mm,
    mm_to_deg,
)
from service import app as engine
from service.engine.scenes import Grating


def test_watson_conversion_and_inverse():
    assert deg_to_mm(1.0) == pytest.approx(0.268 + 3.427e-4 - 8.3309e-6)
    d = np.array([0.0, 0.5, 5.0, 20.0, 40.0])
    np.testing.assert_allclose(mm_to_deg(deg_to_mm(d)), d, atol=1e-9)


def test_density_table_endpoints_follow_curcio():
    assert cone_density_mm2(0.0) == pytest.approx(197000)
    assert cone_density_mm2(1.0) == pytest.approx(18750)  # about tenfold lower by 1 mm
    assert hex_spacing_mm(199000) * 1e3 == pytest.approx(2.41, abs=0.01)  # physics.md: 2.41 µm


@pytest.mark.parametrize(("ecc_deg", "field_deg"), [(0.0, 0.6), (1.0, 0.6), (3.0, 1.5), (8.0, 3.0)])
def test_mosaic_density_matches_the_density_function(ecc_deg, field_deg):
    # within 3 % of Curcio's (windows of ≥ 300 cones, so counting noise stays under 1 %)
    m = generate_mosaic((ecc_deg, 0.0), (field_deg, field_deg), seed=2)
    # count cones in a central window of the field (away from the cropped border)
    x, y = m.x_m * 1e3, m.y_m * 1e3
    cx = float(deg_to_mm(ecc_deg))
    q = field_deg / 4
    half = float(deg_to_mm(ecc_deg + q) - deg_to_mm(ecc_deg - q)) / 2 if ecc_deg else float(deg_to_mm(q))
    inside = (np.abs(x - cx) < half) & (np.abs(y) < half)
    measured = inside.sum() / (2 * half) ** 2
    xs = np.linspace(cx - half, cx + half, 41)
    X, Y = np.meshgrid(xs, np.linspace(-half, half, 41))
    expected = float(np.mean(cone_density_mm2(np.hypot(X, Y))))
    assert measured == pytest.approx(expected, rel=0.03)


def test_foveal_nearest_neighbour_spacing_is_hexagonal():
    m = generate_mosaic((0.0, 0.0), (0.4, 0.4), seed=1)
    pts = np.column_stack([m.x_m, m.y_m]) * 1e3
    d, _ = cKDTree(pts).query(pts, k=7)
    ecc = np.hypot(pts[:, 0], pts[:, 1])
    core = ecc < 0.03
    nn6 = d[core, 1:].mean(axis=1)
    expect = hex_spacing_mm(cone_density_mm2(ecc[core]))
    assert np.median(nn6 / expect) == pytest.approx(1.0, abs=0.06)
    # hexagonal order: six neighbours at nearly equal distances in the foveal core
    assert np.median(d[core, 6] / d[core, 1]) < 1.25


def test_cone_types_ratio_s_fraction_and_s_free_zone():
    m = generate_mosaic((0.0, 0.0), (1.5, 1.5), seed=4, lm_ratio=2.0, s_fraction=0.07, s_free_diameter_deg=0.3)
    ecc_deg = mm_to_deg(m.eccentricity_mm())
    s = m.types == 2
    assert not np.any(s & (ecc_deg < 0.15))
    outside = ecc_deg > 0.15
    assert np.mean(s[outside]) == pytest.approx(0.07, abs=0.01)
    lm = np.sum(m.types == 0) / np.sum(m.types == 1)
    assert lm == pytest.approx(2.0, rel=0.08)
    # S cones keep apart: no two S cones closer than 1.5 local spacings
    sp = np.column_stack([m.x_m[s], m.y_m[s]])
    d, _ = cKDTree(sp).query(sp, k=2)
    assert np.min(d[:, 1] / m.spacing_m[s]) > 1.5


def test_mosaic_is_reproducible_and_seed_dependent():
    a = generate_mosaic((2.0, 1.0), (0.5, 0.5), seed=7)
    b = generate_mosaic((2.0, 1.0), (0.5, 0.5), seed=7)
    c = generate_mosaic((2.0, 1.0), (0.5, 0.5), seed=8)
    assert np.array_equal(a.x_m, b.x_m) and np.array_equal(a.types, b.types)
    assert not np.array_equal(a.types, c.types)
    assert abs(a.count - expected_cone_count((2.0, 1.0), (0.5, 0.5))) < 0.05 * a.count


def test_uniform_field_excitation_equals_the_photon_count():
    from service.engine.spectra import cmfs

    L, T, pupil = 0.02, 0.05, 3e-3
    r = engine.capture(
        {
            "scene": {"kind": "uniform", "radiance": L},
            "sensor": {
                "kind": "retina",
                "field_deg": [0.2, 0.2],
                "eccentricity_dependent_spectra": False,
                "integration_time_s": T,
                "pupil_diameter_m": pupil,
            },
            "output_quantity": "isomerizations",
        }
    )
    cones = r.cones
    # independent: Stockman–Sharpe 2° fundamentals → quantal, peak-normalised, × 0.667 (1 − 10^−OD)
    fund = cmfs("Stockman & Sharpe 2 Degree Cone Fundamentals")
    f = 0.268e-3 / (math.pi / 180)
    si = 1 / (1 / f - 1 / 1.0)
    a = pupil / 2
    G = math.pi * a * a / (si * si + a * a)
    for t, od in ((0, 0.5), (1, 0.5), (2, 0.4)):
        w = fund[t].wavelengths_nm
        q = np.nan_to_num(fund[t].values) / w
        q = q / q.max() * 0.667 * (1 - 10**-od)
        integral = np.trapezoid(q * w * 1e-9 / (H_PLANCK * C_LIGHT), w)
        sel = cones["type"] == t
        area = 2 * math.pi * (0.204 * cones["aperture_diameter_m"][sel]) ** 2
        expect = L * area * G * T * integral
        # tiny off-axis relative illumination over a 0.2° field; trapezoid vs exact piecewise-linear
        np.testing.assert_allclose(r.mean[sel], expect, rtol=2e-4)


def _aliasing_peak_ratio(jitter):
    """Peak/median of the periodogram of cone excitations to a grating above the mosaic's Nyquist limit."""
    m = generate_mosaic((0.0, 0.0), (0.25, 0.25), seed=3, jitter_fovea=jitter, jitter_periphery=jitter, s_fraction=0.0)
    x, y = m.x_m, m.y_m
    s = float(np.median(m.spacing_m))
    f = 1.35 / (s * math.sqrt(3) / 2)  # 1.35 × the row frequency: above the hexagonal Nyquist limit
    g = Grating(f, angle_deg=90.0, amplitude=1.0, offset=1.0)
    e = g.radiance(x, y)  # point sampling: the aperture is studied elsewhere
    e = e - e.mean()
    fny = 1.0 / (s * math.sqrt(3))
    k = np.linspace(-fny, fny, 65)
    KX, KY = np.meshgrid(k, k)
    ph = np.exp(-2j * math.pi * (np.outer(KX.ravel(), x) + np.outer(KY.ravel(), y)))
    P = np.abs(ph @ e) ** 2 / x.size
    return P.max() / np.median(P)


def test_grating_above_nyquist_aliases_to_moire_on_a_lattice_and_to_noise_when_disordered():
    perfect = _aliasing_peak_ratio(0.0)
    disordered = _aliasing_peak_ratio(0.3)
    assert perfect > 5 * disordered
    assert perfect > 50  # a coherent moiré: one dominant low-frequency alias


def test_drift_is_a_random_walk_with_the_stated_diffusion():
    D, T = 20.0, 0.5
    ends = np.array([EyePath.generate(T, D, seed).at(T) for seed in range(400)])
    assert ends[:, 0].var() == pytest.approx(2 * D * T, rel=0.2)
    ms = EyePath.generate(0.1, 0.0, 0, microsaccades=[{"time_s": 0.05, "amplitude_arcmin": 10, "direction_deg": 90}])
    assert ms.at(0.04)[1] == 0 and ms.at(0.06)[1] == pytest.approx(10.0)


def test_westheimer_psf_radial_distribution():
    psf = WestheimerPSF()
    u = np.random.default_rng(0).random((2, 200000))
    dx, dy = psf.offsets(u[0], u[1])
    r_arcmin = np.hypot(dx, dy) / psf.m_per_arcmin
    r = np.linspace(0, 30, 30001)
    p = 2 * np.pi * r * (0.952 * np.exp(-2.59 * r**1.36) + 0.048 * np.exp(-2.43 * r**1.74))
    cdf = np.cumsum(p) / p.sum()
    assert np.mean(r_arcmin < 1.0) == pytest.approx(np.interp(1.0, r, cdf), abs=0.005)


def test_eye_movements_and_psf_run_through_the_capture():
    r = engine.capture(
        {
            "scene": {"kind": "grating", "frequency_cycles_per_m": 300.0, "offset": 1.0, "amplitude": 0.5},
            "sensor": {
                "kind": "retina",
                "field_deg": [0.2, 0.2],
                "drift_diffusion_arcmin2_s": 20.0,
                "eye_psf": "westheimer",
            },
            "sampling": {"samples_per_pixel": 8},
            "output_quantity": "noisy_isomerizations",
        }
    )
    assert r.plan["dimensions"]["time"]["status"] == "sampled"
    assert "Westheimer" in r.plan["dimensions"]["direction"]["reason"]
    assert np.all(r.mean >= 0) and np.all(r.mean == np.round(r.mean))


@pytest.mark.parametrize(
    "sensor,field",
    [({"center_ecc_deg": [39.0, 0.0], "field_deg": [4.0, 1.0]}, "sensor"), ({"field_deg": [0.0, 1.0]}, "sensor")],
)
def test_bad_retina_requests_name_the_field(sensor, field):
    from fastapi.testclient import TestClient

    from api.app import create_app

    c = TestClient(create_app())
    resp = c.post("/v1/captures", json={"scene": {"kind": "uniform"}, "sensor": {"kind": "retina", **sensor}})
    assert resp.status_code == 422
    assert resp.json()["detail"][0]["field"].startswith(field)


def test_cone_count_limit_is_checked_before_generating():
    from service.engine.errors import LimitError
    from service.engine.limits import Limits

    with pytest.raises(LimitError) as exc:
        engine.capture(
            {"scene": {"kind": "uniform"}, "sensor": {"kind": "retina", "field_deg": [20.0, 20.0]}},
            Limits(max_cones=10000),
        )
    assert exc.value.field == "sensor.field_deg"


def test_cone_table_in_json_and_exr():
    import json

    from service.app.codecs import encode

    r = engine.capture(
        {
            "scene": {"kind": "uniform", "radiance": 0.01},
            "sensor": {"kind": "retina", "field_deg": [0.1, 0.1]},
            "output_quantity": "isomerizations",
        }
    )
    body = json.loads(encode(r, "json"))
    t = body["cones"]
    assert len(t["x_m"]) == len(t["excitation"]) == r.mean.size and set(t["type"]) <= {"L", "M", "S"}
    assert encode(r, "png")[:4] == b"\x89PNG" and len(encode(r, "exr")) > 100


def test_pigment_components_give_the_stated_product_and_macular_falloff():
    from sensor_models.retina import PigmentComponents, Retina
    from service.engine.spectra import Spectrum

    w = np.linspace(380, 720, 35)
    ab = [Spectrum(w, np.exp(-0.5 * ((w - p) / 40) ** 2)) for p in (565, 535, 440)]
    lens = Spectrum(w, 0.3 * np.exp(-(w - 380) / 40))
    mac = Spectrum(w, 0.35 * np.exp(-0.5 * ((w - 460) / 25) ** 2))
    comp = PigmentComponents(tuple(ab), lens, mac, macular_falloff_deg=2.0)
    c0, c5 = comp.curves(0.0), comp.curves(5.0)
    i = np.argmin(np.abs(w - 460))
    expect0 = (
        0.667 * (1 - 10 ** (-0.4 * ab[2].values[i] / ab[2].values.max())) * 10 ** -lens.values[i] * 10 ** -mac.values[i]
    )
    assert c0[2].values[i] == pytest.approx(expect0, rel=1e-12)
    assert c5[2].values[i] / c0[2].values[i] == pytest.approx(10 ** (mac.values[i] * (1 - math.exp(-2.5))), rel=1e-12)
    r = Retina(generate_mosaic((0, 0), (0.2, 0.2)), components=comp)
    assert len(r.quantum_efficiency_curves()) == 12


def test_mosaic_spectrum_is_a_ring_outside_the_fovea_and_spiky_on_a_perfect_lattice():
    from sensor_models.retina import mosaic_power_spectrum

    def spike_ratio(m):
        spec, span = mosaic_power_spectrum(m, f_max=int(2.2 * m.count**0.5))
        F = spec.f_max
        fx, fy = np.meshgrid(np.arange(-F, F + 1), np.arange(-F, F + 1))
        f = np.hypot(fx, fy)
        ring = float(spec.frequencies[1:][np.argmax(np.convolve(spec.radial_mean[1:], np.ones(5) / 5, "same"))])
        far = np.asarray(spec.image)[(f > 1.3 * ring) & (f <= F)]
        return far.max() / far.mean() / math.log(far.size), ring, spec

    disordered = generate_mosaic((6.0, 0.0), (1.5, 1.5), seed=2)
    lattice = generate_mosaic((6.0, 0.0), (1.5, 1.5), seed=2, jitter_fovea=0.0, jitter_periphery=0.0)
    r_dis, ring, spec = spike_ratio(disordered)
    r_lat, _, _ = spike_ratio(lattice)
    assert r_dis < 2.0 < r_lat
    low = spec.radial_mean[1:][spec.frequencies[1:] < 0.5 * ring]
    assert low.mean() < 0.3  # blue noise: little power below the ring


def test_mosaic_endpoint_json_and_png():
    from fastapi.testclient import TestClient

    from api.app import create_app

    c = TestClient(create_app())
    r = c.post("/v1/retina/mosaics", json={"field_deg": [0.3, 0.3], "center_ecc_deg": [2.0, 0.0]})
    assert r.status_code == 200
    body = r.json()
    assert body["count"] == len(body["cones"]["x_m"]) and body["spectrum"]["radial_mean"][0] == pytest.approx(
        body["count"]
    )
    png = c.post("/v1/retina/mosaics?format=png", json={"field_deg": [0.3, 0.3]})
    assert png.status_code == 200 and png.content[:4] == b"\x89PNG"
    bad = c.post("/v1/retina/mosaics", json={"field_deg": [0.3, 0.3], "center_ecc_deg": [45.0, 0.0]})
    assert bad.status_code == 422


@pytest.mark.parametrize("field", [[0.2, 1e-320], [1e-9, 0.2]])
def test_degenerate_fields_are_refused_not_crashed(field):
    from fastapi.testclient import TestClient

    from api.app import create_app

    c = TestClient(create_app(), raise_server_exceptions=False)
    for path, body in (
        ("/v1/retina/mosaics", {"field_deg": field}),
        ("/v1/captures", {"scene": {"kind": "uniform"}, "sensor": {"kind": "retina", "field_deg": field}}),
    ):
        r = c.post(path, json=body)
        assert r.status_code == 422, (path, r.text)
        assert "field_deg" in r.text or r.json()["detail"][0]["field"].startswith("sensor")


def test_mosaic_endpoint_default_body_works():
    """{"kind": "retina"} (1° × 1° foveal field, many thousand cones) used to give 413: the default f_max
    min(512, 2√N + 1) made N·(2 f_max + 1)² exceed max_spectrum_terms.  The default now fits the limit."""
    from fastapi.testclient import TestClient

    from api.app import create_app

    app = create_app()
    c = TestClient(app)
    r = c.post("/v1/retina/mosaics", json={"kind": "retina"})
    assert r.status_code == 200, r.text
    body = r.json()
    n, f = body["count"], body["spectrum"]["f_max"]
    assert n > 4000
    assert n * (2 * f + 1) ** 2 <= app.state.limits.max_spectrum_terms
    assert body["spectrum"]["radial_mean"][0] == pytest.approx(n)  # DC: |Σ 1|²/N = N
    # an explicit f_max beyond the limit is still refused with 413, naming the field
    big = c.post("/v1/retina/mosaics", json={"kind": "retina", "f_max": 4096})
    assert big.status_code == 413


def _local_order(m, inner_fraction=0.15):
    """Median nearest-neighbour distance / hexagonal spacing s = √(2/(√3 ρ)) of Curcio's density, and the mean
    bond-orientational order |ψ6| = |mean exp(6iθ)| over each cone's six nearest neighbours (1 on a perfect
    hexagonal lattice, ≈ 0.4 for a Poisson-disk set), over the interior of the field."""
    x, y = m.x_m * 1e3, m.y_m * 1e3
    d, nb = cKDTree(np.column_stack([x, y])).query(np.column_stack([x, y]), k=7)
    s = hex_spacing_mm(cone_density_mm2(np.hypot(x, y)))
    mx, my = inner_fraction * np.ptp(x), inner_fraction * np.ptp(y)
    inner = (x > x.min() + mx) & (x < x.max() - mx) & (y > y.min() + my) & (y < y.max() - my)
    theta = np.arctan2(y[nb[:, 1:]] - y[:, None], x[nb[:, 1:]] - x[:, None])
    psi6 = np.abs(np.mean(np.exp(6j * theta), axis=1))
    return float(np.median(d[inner, 1] / s[inner])), float(np.mean(psi6[inner]))


@pytest.mark.parametrize(
    ("center", "field"),
    [
        ((0.0, 0.0), (1.0, 1.0)),
        ((1.0, 0.0), (0.5, 0.5)),
        ((3.0, 0.0), (0.6, 0.6)),
        ((0.0, -6.0), (1.0, 1.0)),
        ((10.0, 0.0), (1.5, 1.5)),
        ((14.0, 14.0), (2.0, 2.0)),
    ],
)
def test_mosaic_without_jitter_is_locally_hexagonal_at_the_local_spacing(center, field):
    # issue 12 defect 4: the radially warped lattice had median NN 8–10 % below s and |ψ6| 0.35–0.66 at 1°–20°
    m = generate_mosaic(center, field, seed=5, jitter_fovea=0.0, jitter_periphery=0.0)
    nn, psi6 = _local_order(m)
    assert nn == pytest.approx(1.0, abs=0.03)
    assert psi6 > 0.9


def test_ten_degree_mosaic_is_hexagonal_at_every_eccentricity_and_follows_curcio():
    m = generate_mosaic((0.0, 0.0), (10.0, 10.0), seed=1, jitter_fovea=0.0, jitter_periphery=0.0)
    x, y = m.x_m * 1e3, m.y_m * 1e3
    pts = np.column_stack([x, y])
    d, nb = cKDTree(pts).query(pts, k=7)
    ecc = np.hypot(x, y)
    s = hex_spacing_mm(cone_density_mm2(ecc))
    psi6 = np.abs(np.mean(np.exp(6j * np.arctan2(y[nb[:, 1:]] - y[:, None], x[nb[:, 1:]] - x[:, None])), axis=1))
    edges_deg = np.array([0.0, 0.25, 0.5, 1.0, 2.0, 3.0, 4.0, 4.9])
    edges = deg_to_mm(edges_deg)
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        ring = (ecc >= a) & (ecc < b)
        assert np.median(d[ring, 1] / s[ring]) == pytest.approx(1.0, abs=0.03)
        assert psi6[ring].mean() > 0.85
        # density: cones per annulus against Curcio's ∫ D 2πr dr
        r = np.linspace(a, b, 401)
        expected = np.trapezoid(cone_density_mm2(r) * 2 * np.pi * r, r)
        assert ring.sum() == pytest.approx(expected, rel=0.03)
