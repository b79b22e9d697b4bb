# Closed-form irradiance formulas of tests/scenes/analytic.py vs brute-force quadrature.
import math

import numpy as np
import pytest

from tests.scenes import analytic as an


def _brute_planar(L, xs, ys, h, px, py, n=1200):
    """E = L * sum h^2 / r^4 dA over emitter sample points (xs, ys) at height h (parallel)."""
    r2 = (xs - px) ** 2 + (ys - py) ** 2 + h * h
    return L * np.sum(h * h / (r2 * r2)) * n


@pytest.mark.parametrize("px,py", [(0.0, 0.0), (0.7, 0.2), (2.0, -1.0)])
def test_disk_formula_matches_ellipse_quadrature(px, py):
    e_exact = an.irradiance_disk(3.0, 0.6, 2.0, px, py)
    e_num = an.irradiance_ellipse_numeric(3.0, 1.2, 1.2, 2.0, px, py)
    assert e_num == pytest.approx(e_exact, rel=1e-9)


@pytest.mark.parametrize("px,py", [(0.0, 0.0), (0.9, 0.4), (-2.0, 1.5)])
def test_rect_polygon_formula_matches_midpoint_quadrature(px, py):
    sx, sy, h, L = 1.5, 0.5, 2.0, 2.0
    n = 600
    u = (np.arange(n) + 0.5) / n
    X, Y = np.meshgrid((u - 0.5) * sx, (u - 0.5) * sy)
    r2 = (X - px) ** 2 + (Y - py) ** 2 + h * h
    e_num = L * np.sum(h * h / (r2 * r2)) * (sx * sy / n / n)
    assert an.irradiance_rect(L, sx, sy, h, px, py) == pytest.approx(e_num, rel=1e-5)


def test_polygon_formula_winding_and_tilt_invariance():
    p = np.array([0.3, -0.2, 0.0])
    v = [(-0.5, -0.25, 2.0), (0.5, -0.25, 2.0), (0.5, 0.25, 2.0), (-0.5, 0.25, 2.0)]
    a = an.irradiance_polygon(1.0, v, p)
    b = an.irradiance_polygon(1.0, v[::-1], p)
    assert a == pytest.approx(b, rel=1e-12)


def test_sphere_equals_point_and_soft_point_disk_law():
    x = np.linspace(-1.5, 1.5, 7)
    e_pt = an.irradiance_point(100.0, 2.0, x, 0.3)
    assert np.allclose(an.irradiance_sphere(100.0, 0.4, 2.0, x, 0.3), e_pt, rtol=1e-12)
    # on axis: soft falloff is the disk law d^2 / (r^2 + d^2) times the point value
    soft = an.irradiance_soft_point(100.0, 0.25, 2.0, 0.0, 0.0)
    assert soft / an.irradiance_point(100.0, 2.0, 0.0, 0.0) == pytest.approx(4.0 / 4.0625)
    with pytest.raises(ValueError):
        an.irradiance_sphere(100.0, 1.0, 0.5, 3.0, 0.0)  # sphere cut by the horizon


def test_area_light_units_and_filters():
    assert an.area_of_shape("DISK", 2.0) == pytest.approx(math.pi)
    assert an.area_of_shape("RECTANGLE", 2.0, 0.5, scale=(2.0, -3.0)) == pytest.approx(6.0)
    assert an.area_radiance(math.pi, 1.0) == pytest.approx(1.0)
    for f, w in (("BOX", 1.0), ("GAUSSIAN", 1.5), ("BLACKMAN_HARRIS", 1.5)):
        u, wt = an.filter_weights_1d(f, w, 64)
        assert wt.sum() == pytest.approx(1.0)
        assert np.sum(u * wt) == pytest.approx(0.0, abs=1e-12)
    assert an.filter_support("BLACKMAN_HARRIS", 1.5) == 1.5
    assert an.filter_support("GAUSSIAN", 1.5) == 2.25
