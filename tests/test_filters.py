"""Tests for service.engine.filters (reconstruction filters)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import fft as sfft
from scipy import special

from service.engine.filters import (
    FILTER_NAMES,
    Box,
    Filter,
    Gaussian,
    KaiserSinc,
    Lanczos,
    Mitchell,
    Sinc,
    Tent,
    kaiser_window,
    make_filter,
)

# A representative set of instances: every registry default plus variants.
FILTERS = [make_filter(n) for n in FILTER_NAMES] + [
    Box(1.0),
    Tent(1.5),
    Gaussian(0.7, radius=2.5),
    Gaussian(1.0),
    Mitchell(0.5, 0.25),
    Lanczos(2),
    Lanczos(2.5),
    KaiserSinc(3.5, 0.0),
    KaiserSinc(4.0, 20.0),
    Sinc(4.5),
]
IDS = [repr(f) for f in FILTERS]

BC_GRID = [(b, c) for b in np.linspace(0.0, 1.0, 6) for c in np.linspace(0.0, 1.0, 6)]


def mitchell_reference(x, B, C):
    """The Mitchell-Netravali formula exactly as printed (expanded form)."""
    ax = np.abs(np.asarray(x, dtype=np.float64))
    p0 = ((12 - 9 * B - 6 * C) * ax**3 + (-18 + 12 * B + 6 * C) * ax**2 + (6 - 2 * B)) / 6
    p1 = ((-B - 6 * C) * ax**3 + (6 * B + 30 * C) * ax**2 + (-12 * B - 48 * C) * ax + (8 * B + 24 * C)) / 6
    return np.where(ax < 1, p0, np.where(ax < 2, p1, 0.0))


def midpoint_grid(filt: Filter, n: int):
    """Cell mid-points and cell width of n equal cells covering [-R, R].

    The mid-point rule never samples the edge |x| = R, so kernels that jump
    to zero there (box, truncated Gaussian / sinc) are integrated without an
    O(dx) edge error; n is chosen so that the integers are cell edges.
    """
    R = filt.radius
    dx = 2.0 * R / n
    return -R + (np.arange(n) + 0.5) * dx, dx


# --------------------------------------------------------------------------
# sinc at and near 0
# --------------------------------------------------------------------------
def test_sinc_at_zero_and_tiny_offsets():
    s = Sinc(8.0)
    expected_norm = 2.0 * special.sici(math.pi * 8.0)[0] / math.pi
    assert s.norm == pytest.approx(expected_norm, rel=1e-14)
    h0 = s(0.0)
    assert np.isfinite(h0)
    assert h0 == pytest.approx(1.0 / expected_norm, rel=1e-14)
    for x in (1e-12, -1e-12):
        v = s(x)
        assert np.isfinite(v)
        assert abs(v * s.norm - 1.0) <= 1e-15
    assert np.sinc(1e-12) == pytest.approx(1.0, abs=1e-15)


def test_sinc_warning_and_other_filters_have_none():
    assert Sinc().warnings == ("ideal sinc truncated at radius 8 samples; true sinc has infinite extent",)
    assert Sinc(4.5).warnings == ("ideal sinc truncated at radius 4.5 samples; true sinc has infinite extent",)
    for f in FILTERS:
        if not isinstance(f, Sinc):
            assert f.warnings == ()
        assert isinstance(f.warnings, tuple)


# --------------------------------------------------------------------------
# Kaiser window
# --------------------------------------------------------------------------
@pytest.mark.parametrize("beta", [0.0, 6.0, 20.0, 50.0, 100.0, 1000.0])
def test_kaiser_window_finite_and_unit_centre(beta):
    x = np.linspace(-4.0, 4.0, 801)
    w = kaiser_window(x, 4.0, beta)
    assert np.all(np.isfinite(w))
    assert kaiser_window(0.0, 4.0, beta) == 1.0
    assert np.all((w >= 0.0) & (w <= 1.0))
    # monotone non-increasing away from the centre
    assert np.all(np.diff(w[400:]) <= 1e-300)
    assert kaiser_window(4.0 + 1e-9, 4.0, beta) == 0.0
    f = KaiserSinc(4.0, beta)
    v = f(x)
    assert np.all(np.isfinite(v))
    assert f.integral() == pytest.approx(1.0, abs=1e-10)
    assert f(0.0) * f.norm == pytest.approx(1.0, abs=1e-15)
    if beta <= 100:
        # direct (overflow-prone in general) formula is still fine here
        direct = special.i0(beta * np.sqrt(np.clip(1 - (x / 4.0) ** 2, 0, None))) / special.i0(beta)
        np.testing.assert_allclose(w, direct, rtol=1e-12, atol=1e-300)


@pytest.mark.parametrize("M,beta", [(9, 0.0), (9, 6.0), (16, 8.6), (33, 14.0), (64, 5.0)])
def test_kaiser_window_matches_numpy_kaiser(M, beta):
    hw = (M - 1) / 2.0
    n = np.arange(M)
    ours = kaiser_window(n - hw, hw, beta)
    np.testing.assert_allclose(ours, np.kaiser(M, beta), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(KaiserSinc(hw, beta).window(n - hw), np.kaiser(M, beta), rtol=1e-12, atol=1e-15)


# --------------------------------------------------------------------------
# Mitchell family
# --------------------------------------------------------------------------
@pytest.mark.parametrize("B,C", BC_GRID)
def test_mitchell_matches_printed_formula(B, C):
    x = np.linspace(-2.5, 2.5, 2001)
    np.testing.assert_allclose(Mitchell(B, C)(x), mitchell_reference(x, B, C), rtol=0, atol=1e-14)


@pytest.mark.parametrize("B,C", BC_GRID)
def test_mitchell_continuity_and_c1(B, C):
    h = Mitchell(B, C)
    eps = 1e-13
    for knot in (1.0, 2.0, -1.0, -2.0):
        left, right = h(knot - eps), h(knot + eps)
        assert abs(left - right) <= 1e-12, (knot, left, right)
        assert abs(h(knot) - right) <= 1e-12
    # value at the knot |x| = 1 is B/6, at 2 it is 0
    assert h(1.0) == pytest.approx(B / 6.0, abs=1e-15)
    assert h(2.0) == 0.0 and h(-2.0) == 0.0
    # C1: one-sided slopes agree at 1 and 2 (and the slope is 0 at 0 and 2)
    d = 1e-6
    for knot in (1.0, 2.0):
        slope_left = (h(knot - d) - h(knot - 2 * d)) / d
        slope_right = (h(knot + 2 * d) - h(knot + d)) / d
        assert abs(slope_left - slope_right) <= 1e-4, (knot, slope_left, slope_right)
    assert abs((h(1.0 + d) - h(1.0 - d)) / (2 * d) - (-3 * B - 6 * C) / 6) <= 2e-5
    assert abs((h(d) - h(0.0)) / d) <= 1e-4
    assert abs((h(2.0 - d) - h(2.0 - 2 * d)) / d) <= 1e-4


@pytest.mark.parametrize("B,C", BC_GRID)
def test_mitchell_partition_of_unity(B, C):
    h = Mitchell(B, C)
    x = np.linspace(-1.0, 1.0, 257)
    n = np.arange(-4, 5)
    total = h(x[:, None] - n[None, :]).sum(axis=1)
    np.testing.assert_allclose(total, 1.0, rtol=0, atol=1e-12)


def test_bspline_non_negative():
    h = Mitchell.bspline()
    assert (h.B, h.C) == (1.0, 0.0)
    x = np.linspace(-2.5, 2.5, 100001)
    assert np.all(h(x) >= 0.0)
    assert h(0.0) == pytest.approx(2.0 / 3.0, abs=1e-15)


def test_catmull_rom_interpolates():
    h = Mitchell.catmull_rom()
    assert (h.B, h.C) == (0.0, 0.5)
    assert h.norm == 1.0
    assert h(0.0) * h.norm == pytest.approx(1.0, rel=1e-15)
    for x in (1.0, -1.0, 2.0, -2.0, 3.0):
        assert abs(h(x)) <= 1e-15
    assert h.integral() == pytest.approx(1.0, abs=1e-12)


def test_mitchell_reference_values():
    h = Mitchell.mitchell_netravali()
    assert h == Mitchell() == make_filter("mitchell_netravali")
    assert h(0.0) == pytest.approx(0.8889, abs=5e-5)
    assert h(1.0) == pytest.approx(0.0556, abs=5e-5)
    x = np.linspace(0.0, 2.0, 200001)
    assert h(x).min() == pytest.approx(-0.036, abs=1e-3)
    assert Mitchell.catmull_rom()(x).min() == pytest.approx(-0.074, abs=1e-3)
    assert Mitchell.catmull_rom()(4.0 / 3.0) == pytest.approx(-2.0 / 27.0, abs=1e-15)


# --------------------------------------------------------------------------
# Lanczos, box, tent edges
# --------------------------------------------------------------------------
@pytest.mark.parametrize("a", [1.0, 2.0, 3.0, 2.5])
def test_lanczos_edge(a):
    h = Lanczos(a)
    assert h.radius == a
    assert h(a) == 0.0 and h(-a) == 0.0 and h(a + 1e-12) == 0.0
    for eps in (1e-3, 1e-6, 1e-9):
        assert abs(h(a - eps)) <= 2 * eps  # -> 0 continuously
    inner = h(np.arange(1, math.ceil(a)))
    np.testing.assert_allclose(inner, 0.0, atol=1e-15)  # zeros at integers
    assert h(0.0) * h.norm == pytest.approx(1.0, rel=1e-15)


def test_box_edge_convention_and_tent_edge():
    b = Box(0.5)
    assert b(0.0) == 1.0 and b(0.4999) == 1.0
    assert b(0.5) == 0.5 and b(-0.5) == 0.5
    assert b(0.5000001) == 0.0
    b2 = Box(2.0)
    assert b2(0.0) == 0.25 and b2(2.0) == 0.125 and b2(2.1) == 0.0
    t = Tent(2.0)
    assert t(0.0) == 0.5 and t(2.0) == 0.0 and t(1.0) == 0.25 and t(3.0) == 0.0


def test_gaussian_truncation_no_edge_subtraction():
    g = Gaussian(0.5)
    assert g.radius == 2.0
    z = 0.5 * math.sqrt(2 * math.pi) * math.erf(2.0 / (0.5 * math.sqrt(2)))
    assert g.norm == pytest.approx(z, rel=1e-14)
    assert g(2.0) == pytest.approx(math.exp(-8.0) / z, rel=1e-13)  # edge not subtracted
    assert g(2.0 + 1e-9) == 0.0


def test_nan_propagates_and_inf_is_zero():
    for f in (Box(), Mitchell(), Sinc()):
        v = f(np.array([np.nan, np.inf, -np.inf, 0.0]))
        assert np.isnan(v[0]) and v[1] == 0.0 and v[2] == 0.0 and v[3] > 0


# --------------------------------------------------------------------------
# dtype handling
# --------------------------------------------------------------------------
@pytest.mark.parametrize("filt", FILTERS, ids=IDS)
def test_float32_in_float32_out(filt):
    x64 = np.linspace(-filt.radius - 0.5, filt.radius + 0.5, 301)
    x32 = x64.astype(np.float32)
    out32 = filt(x32)
    assert out32.dtype == np.float32
    ref = filt(x32.astype(np.float64))
    assert ref.dtype == np.float64
    np.testing.assert_allclose(out32, ref, rtol=1e-6, atol=1e-7)
    assert filt(np.float32(0.25)).dtype == np.float32
    assert filt(np.arange(3)).dtype == np.float64
    assert filt(0.25).dtype == np.float64
    assert filt.evaluate_2d(x32, x32).dtype == np.float32
    assert filt.evaluate_2d(x32, x64).dtype == np.float64


# --------------------------------------------------------------------------
# integrals
# --------------------------------------------------------------------------
@pytest.mark.parametrize("filt", FILTERS, ids=IDS)
def test_integral_is_one(filt):
    assert filt.integral() == pytest.approx(1.0, abs=1e-10)
    # independent check: dense mid-point rule (no quadrature, no norm reuse)
    x, dx = midpoint_grid(filt, int(round(2 * filt.radius * 4e4)))
    dense = filt(x).sum() * dx
    assert dense == pytest.approx(1.0, abs=1e-8)


def test_analytic_normalisation_constants():
    assert Box(0.75).norm == 1.5
    assert Tent(1.5).norm == 1.5
    assert Mitchell(0.2, 0.9).norm == 1.0
    g = Gaussian(0.7, radius=2.5)
    assert g.norm == pytest.approx(0.7 * math.sqrt(2 * math.pi) * math.erf(2.5 / (0.7 * math.sqrt(2))), rel=1e-14)


# --------------------------------------------------------------------------
# frequency responses
# --------------------------------------------------------------------------
def test_box_zero_order_hold_at_nyquist():
    b = Box(0.5)
    assert b.frequency_response_method == "analytic"
    assert b.frequency_response(0.5) == pytest.approx(2.0 / math.pi, abs=1e-15)
    assert b.numerical_frequency_response(0.5) == pytest.approx(2.0 / math.pi, abs=1e-10)
    assert float(b.frequency_response(0.5)) == pytest.approx(0.637, abs=5e-4)
    assert b.frequency_response(1.0) == pytest.approx(0.0, abs=1e-15)


def test_tent_analytic_matches_fft_of_kernel():
    t = Tent(1.0)
    assert t.frequency_response_method == "analytic"
    dx = 1.0 / 1024
    n = 16384  # period 16 samples
    x = (np.arange(n) - n // 2) * dx
    samples = t(x)
    spectrum = dx * sfft.rfft(sfft.ifftshift(samples))
    freqs = sfft.rfftfreq(n, d=dx)
    keep = freqs <= 4.0
    assert np.max(np.abs(spectrum[keep].imag)) < 1e-12
    np.testing.assert_allclose(spectrum[keep].real, t.frequency_response(freqs[keep]), atol=1e-6)
    np.testing.assert_allclose(
        t.numerical_frequency_response(freqs[keep][::8]), t.frequency_response(freqs[keep][::8]), atol=1e-10
    )


@pytest.mark.parametrize("filt", FILTERS, ids=IDS)
def test_unit_dc_gain(filt):
    assert filt.frequency_response(0.0) == pytest.approx(1.0, abs=1e-10)
    assert filt.numerical_frequency_response(0.0) == pytest.approx(1.0, abs=1e-10)
    assert filt.frequency_response_method in ("analytic", "numerical")


@pytest.mark.parametrize("filt", FILTERS, ids=IDS)
def test_frequency_response_against_dense_sum(filt):
    f = np.array([0.0, 0.1, 0.25, 0.4, 0.5, 0.75, 1.0, 1.7, -0.3])
    H = filt.frequency_response(f)
    assert H.shape == f.shape and H.dtype == np.float64
    x, dx = midpoint_grid(filt, int(round(2 * filt.radius * 4e3)))
    hx = filt(x)
    dense = np.array([np.sum(hx * np.cos(2 * np.pi * fi * x)) * dx for fi in f])
    np.testing.assert_allclose(H, dense, rtol=0, atol=1e-6)
    # evenness and float32 passthrough
    assert filt.frequency_response(-0.3) == pytest.approx(filt.frequency_response(0.3), abs=1e-14)
    assert filt.frequency_response(np.float32(0.3)).dtype == np.float32


def test_sinc_analytic_response_matches_quadrature():
    for s in (Sinc(8.0), Sinc(4.5)):
        f = np.array([0.0, 0.2, 0.45, 0.5, 0.55, 1.0, 2.3])
        np.testing.assert_allclose(s.frequency_response(f), s.numerical_frequency_response(f), atol=1e-10)
    # Gibbs: ~0.5 at the cut-off, passband ripple overshoots 1
    s = Sinc(8.0)
    assert s.frequency_response(0.5) == pytest.approx(0.5, abs=0.01)
    assert s.frequency_response(np.linspace(0, 0.5, 501)).max() > 1.0


def test_truncated_gaussian_response_exact_closed_form():
    # H(f) = exp(-2 pi^2 s^2 f^2) Re[erf(R/(s sqrt2) + i pi sqrt2 s f)] / erf(R/(s sqrt2))
    g = Gaussian(0.5, radius=1.0)  # heavy truncation so the untruncated form is wrong
    f = np.linspace(0.0, 1.5, 16)
    a = 1.0 / (0.5 * math.sqrt(2))
    exact = (
        np.exp(-2 * np.pi**2 * 0.25 * f**2) * special.erf(a + 1j * np.pi * math.sqrt(2) * 0.5 * f).real / special.erf(a)
    )
    H = g.frequency_response(f)
    np.testing.assert_allclose(H, exact, atol=1e-9)
    untruncated = np.exp(-2 * np.pi**2 * 0.25 * f**2)
    assert np.max(np.abs(H - untruncated)) > 1e-3


# --------------------------------------------------------------------------
# 2-D forms
# --------------------------------------------------------------------------
RADIAL_CASES = [
    (Box(0.5), 1e-3),
    (Tent(1.0), 1e-5),
    (Gaussian(0.5), 1e-4),
    (Mitchell(), 1e-5),
    (Mitchell.catmull_rom(), 1e-5),
    (Mitchell.bspline(), 1e-5),
    (Lanczos(3), 1e-4),
    (KaiserSinc(), 1e-4),
]


@pytest.mark.parametrize("filt,tol", RADIAL_CASES, ids=[repr(c[0]) for c in RADIAL_CASES])
def test_radial_form_integrates_to_one(filt, tol):
    n = 800
    R = filt.radius
    d = 2 * R / n
    c = -R + (np.arange(n) + 0.5) * d  # cell mid-points
    X, Y = np.meshgrid(c, c, sparse=True)
    total = filt.evaluate_2d(X, Y, form="radial").sum() * d * d
    assert total == pytest.approx(1.0, abs=tol)
    # separable form also integrates to 1 over the plane
    sep = filt.evaluate_2d(X, Y).sum() * d * d
    assert sep == pytest.approx(1.0, abs=max(tol, 1e-3))


def test_radial_box_is_pillbox_and_separable_is_product():
    b = Box(0.5)
    assert b.evaluate_2d(0.1, 0.2, form="radial") == pytest.approx(1.0 / (math.pi * 0.25), rel=1e-12)
    assert b.evaluate_2d(0.4, 0.4, form="radial") == 0.0  # outside the disc
    assert b.evaluate_2d(0.4, 0.4) == 1.0  # inside the square
    m = Mitchell()
    x, y = np.array([0.3, -1.2]), np.array([0.7, 0.1])
    np.testing.assert_allclose(m.evaluate_2d(x, y), m(x) * m(y), rtol=1e-15)


def test_radial_sinc_normalisation():
    with pytest.raises(ValueError, match="radial form undefined"):
        Sinc(8.0).evaluate_2d(0.0, 0.0, form="radial")
    s = Sinc(7.5)
    analytic = 2 * (1 - math.cos(math.pi * 7.5)) / math.pi / s.norm
    assert s.radial_norm == pytest.approx(analytic, rel=1e-9)


def test_bad_2d_form():
    with pytest.raises(ValueError, match="polar"):
        Tent().evaluate_2d(0.0, 0.0, form="polar")


# --------------------------------------------------------------------------
# registry
# --------------------------------------------------------------------------
def test_registry_names_and_aliases():
    assert FILTER_NAMES == (
        "box",
        "tent",
        "gaussian",
        "mitchell",
        "bspline",
        "catmull_rom",
        "mitchell_netravali",
        "lanczos",
        "kaiser_sinc",
        "sinc",
    )
    assert make_filter("bspline") == Mitchell(1.0, 0.0)
    assert make_filter("catmull_rom") == Mitchell(0.0, 0.5)
    assert make_filter("Catmull-Rom") == Mitchell(0.0, 0.5)
    assert make_filter("gaussian", sigma=1.0) == Gaussian(1.0, 4.0)
    assert make_filter("lanczos", a=2) == Lanczos(2.0)
    assert make_filter("kaiser_sinc", half_width=3, beta=8) == KaiserSinc(3.0, 8.0)
    for name in FILTER_NAMES:
        assert isinstance(make_filter(name), Filter)
    # frozen
    with pytest.raises(Exception):
        Box().radius = 2.0  # type: ignore[misc]


@pytest.mark.parametrize(
    "name,params,pattern",
    [
        ("cubic", {}, "unknown filter name 'cubic'"),
        ("box", {"radius": 0}, "radius"),
        ("tent", {"radius": -1.0}, "radius"),
        ("gaussian", {"sigma": 0.0}, "sigma"),
        ("gaussian", {"sigma": 1.0, "radius": -2.0}, "radius"),
        ("lanczos", {"a": 0.5}, "a must be >= 1"),
        ("kaiser_sinc", {"half_width": 0.0}, "half_width"),
        ("kaiser_sinc", {"beta": -0.1}, "beta"),
        ("kaiser_sinc", {"beta": float("nan")}, "beta must be finite"),
        ("sinc", {"radius": float("inf")}, "radius must be finite"),
        ("mitchell", {"B": float("nan")}, "B must be finite"),
        ("mitchell", {"C": "0.5"}, "C must be a real number"),
        ("box", {"radius": True}, "radius must be a real number"),
        ("gaussian", {"sigmaa": 1.0}, "unknown parameter.*'sigmaa'"),
        ("bspline", {"B": 0.5}, "fixed parameters"),
    ],
)
def test_make_filter_errors(name, params, pattern):
    with pytest.raises(ValueError, match=pattern):
        make_filter(name, **params)


def test_make_filter_non_string_name():
    with pytest.raises(ValueError, match="string"):
        make_filter(3)  # type: ignore[arg-type]
