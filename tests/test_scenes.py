"""Closed forms of the analytic scenes, checked against independent computations."""

import math

import numpy as np
import pytest
from scipy import integrate
from scipy.special import fresnel

from service.engine.scenes import Checkerboard, SlantedEdge, Uniform, ZonePlate, _mean_ramp


def fresnel_box_sin(k, x0, x1, y0, y1):
    """Independent reference: ∫∫ sin(k(x²+y²)) over the box, from scipy.special.fresnel."""
    a = math.sqrt(2 * k / math.pi)

    def f(s0, s1):
        S1, C1 = fresnel(s1 * a)
        S0, C0 = fresnel(s0 * a)
        return (C1 - C0, S1 - S0)

    cx, sx = f(x0, x1)
    cy, sy = f(y0, y1)
    # Im[(cx + i sx)(cy + i sy)] · π/(2k)
    return (cx * sy + sx * cy) * math.pi / (2 * k)


@pytest.mark.parametrize("box", [(0.1, 0.4, -0.3, 0.2), (-1.0, -0.7, 0.5, 0.55), (0.0, 1e-3, 0.0, 1e-3)])
def test_zone_plate_box_mean_matches_dblquad(box):
    k = 7.0
    z = ZonePlate(k=k, amplitude=2.0, offset=0.5)
    x0, x1, y0, y1 = box
    ref, _ = integrate.dblquad(lambda y, x: math.sin(k * (x * x + y * y)), x0, x1, y0, y1, epsabs=1e-13)
    area = (x1 - x0) * (y1 - y0)
    assert z.box_mean(x0, x1, y0, y1) == pytest.approx(0.5 + 2.0 * ref / area, rel=1e-9, abs=1e-12)
    assert fresnel_box_sin(k, *box) == pytest.approx(ref, rel=1e-9, abs=1e-15)


def test_zone_plate_k_zero_is_offset_and_small_box_limit():
    assert ZonePlate(k=0.0, amplitude=3.0, offset=1.25).box_mean(0.0, 1.0, 0.0, 1.0) == 1.25
    # a tiny box tends to the point value
    z = ZonePlate(k=3e9, amplitude=1.0, offset=0.0)
    x, y, h = 3e-4, -2e-4, 1e-12
    assert z.box_mean(x - h, x + h, y - h, y + h) == pytest.approx(math.sin(3e9 * (x * x + y * y)), abs=1e-6)


def test_uniform_box_mean_and_range():
    u = Uniform(2.5)
    assert np.all(u.box_mean(np.zeros(3), np.ones(3), np.zeros(3), np.ones(3)) == 2.5)
    assert u.radiance_range() == (2.5, 2.5)


def test_checkerboard_box_mean_against_dense_grid():
    c = Checkerboard(square_m=0.3, phase_m=(0.05, 0.1), low=0.2, high=1.0)
    x0, x1, y0, y1 = 0.1, 0.93, -0.31, 0.52
    n = 4000
    xs = x0 + (np.arange(n) + 0.5) * (x1 - x0) / n
    ys = y0 + (np.arange(n) + 0.5) * (y1 - y0) / n
    dense = c.radiance(xs[None, :], ys[:, None]).mean()
    assert c.box_mean(x0, x1, y0, y1) == pytest.approx(dense, abs=2e-3)
    # the square whose corner is the phase is bright
    assert c.radiance(np.array(0.051), np.array(0.101)) == 1.0
    assert c.radiance(np.array(0.051 + 0.3), np.array(0.101)) == 0.2


def _clip_area(poly, nx, ny, d):
    """Area of polygon ∩ {nx x + ny y + d > 0} by Sutherland–Hodgman clipping (independent of the scene code)."""
    out = []
    for i in range(len(poly)):
        p, q = poly[i], poly[(i + 1) % len(poly)]
        fp, fq = nx * p[0] + ny * p[1] + d, nx * q[0] + ny * q[1] + d
        if fp > 0:
            out.append(p)
        if (fp > 0) != (fq > 0):
            t = fp / (fp - fq)
            out.append((p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1])))
    if len(out) < 3:
        return 0.0
    xs, ys = np.array(out).T
    return 0.5 * abs(np.dot(xs, np.roll(ys, -1)) - np.dot(ys, np.roll(xs, -1)))


@pytest.mark.parametrize(
    "angle", [0.0, 1e-12, 1e-6, 5.0, 30.0, 44.999, 45.0, 60.0, 89.9, 90.0, 135.0, 180.0, -5.0, -90.0, 270.0]
)
def test_slanted_edge_exact_coverage(angle):
    rng = np.random.default_rng(abs(int(angle * 1000)) + 1)
    edge = SlantedEdge(angle_deg=angle, contrast=0.6, mean_radiance=2.0, center_m=(0.05, -0.02))
    a = math.radians(angle)
    nx, ny = math.cos(a), -math.sin(a)
    d = -(nx * 0.05 + ny * -0.02)
    for _ in range(40):
        x0, y0 = rng.uniform(-0.3, 0.3, 2)
        w, h = rng.uniform(0.01, 0.2, 2)
        rect = [(x0, y0), (x0 + w, y0), (x0 + w, y0 + h), (x0, y0 + h)]
        ref = _clip_area(rect, nx, ny, d) / (w * h)
        got = edge.bright_fraction(x0, x0 + w, y0, y0 + h)
        assert got == pytest.approx(ref, abs=1e-9)
        assert 0.0 <= got <= 1.0


def test_slanted_edge_levels_and_orientation():
    e = SlantedEdge(angle_deg=0.0, contrast=0.5, mean_radiance=1.0)
    assert e.radiance(np.array(1e-9), np.array(0.0)) == 1.5  # right of a vertical edge is bright
    assert e.radiance(np.array(-1e-9), np.array(0.0)) == 0.5
    assert e.box_mean(-1.0, 1.0, -1.0, 1.0) == pytest.approx(1.0)


def test_mean_ramp_is_stable_near_equal_ends():
    # a ≈ b must not divide by b − a; exact answers in each branch
    assert _mean_ramp(1.0, 1.0 + 1e-300) == pytest.approx(1.0)
    assert _mean_ramp(-1e-300, 1e-300) == pytest.approx(0.25e-300)
    assert _mean_ramp(-2.0, -1.0) == 0.0
    assert _mean_ramp(-1.0, 3.0) == pytest.approx(9.0 / 8.0)
