"""End-to-end checks of the native reference integrator against closed-form direct lighting.

A large white-ish Diffuse plane at z = 0 (albedo RHO), an orthographic camera at z = 0.5 looking
straight down at a 2 cm patch (16 x 16 px, so the irradiance is constant over it to < 1e-4), and one
light. Expected pixel value: RHO * E / pi, with E from the light's closed form. The camera is below
every light, so no light shape is seen directly. Each test renders in well under 2 s.
"""
import math

import numpy as np
import pytest

import _restir_native as rn

from _native_scene import (add_mesh, add_plane, lambert_polygon, look_at, material, ortho_camera_down, params,
                           render, uv_sphere)

RHO = 0.5
W = H = 16


def plane_scene():
    s = rn.Scene()
    add_plane(s, s.add_material(material(base=(RHO, RHO, RHO))))
    s.set_camera(ortho_camera_down())
    return s


def light(kind, **kw):
    l = rn.Light()
    l.type = kind
    l.visible_camera = False
    for k, v in kw.items():
        setattr(l, k, v)
    return l


def check_mean(img, expected, rel=0.01, what=""):
    v = img.rgb().astype(np.float64)
    assert np.isfinite(v).all()
    # Grey scene: the three channels agree.
    assert np.allclose(v[..., 0], v[..., 1], rtol=1e-5, atol=1e-7) and np.allclose(v[..., 0], v[..., 2], rtol=1e-5,
                                                                                     atol=1e-7)
    px = v[..., 0].ravel()
    mean = px.mean()
    se = px.std(ddof=1) / math.sqrt(px.size)
    assert 4.0 * se < rel * expected, f"{what}: too noisy to test (se {se:.3g})"
    assert abs(mean - expected) <= rel * expected, (
        f"{what}: rendered {mean:.6g} +- {se:.2g}, analytic {expected:.6g} ({(mean / expected - 1) * 100:+.2f} %)")
    assert img.stats["nonfinite_samples"] == 0
    return mean


@pytest.mark.parametrize("x0", [0.0, 1.0])
def test_point_light(x0):
    s = plane_scene()
    h, intensity = 2.0, 10.0
    s.add_light(light(rn.LightType.POINT, position=(x0, 0.0, h), emission=(intensity,) * 3, radius=0.0))
    s.commit()
    e = intensity * h / (x0 * x0 + h * h) ** 1.5  # I cos(theta) / d^2
    check_mean(render(s, W, H, spp=4), RHO * e / math.pi, what=f"point x0={x0}")


def test_sphere_light():
    # A uniformly emitting sphere above the horizon: E = pi L sin^2(theta) cos(alpha) = I cos(alpha) / d^2.
    s = plane_scene()
    c, intensity = (0.8, 0.0, 1.5), 10.0
    s.add_light(light(rn.LightType.POINT, position=c, emission=(intensity,) * 3, radius=0.3, soft_falloff=False))
    s.commit()
    d2 = c[0] ** 2 + c[2] ** 2
    e = intensity * (c[2] / math.sqrt(d2)) / d2
    check_mean(render(s, W, H, spp=256), RHO * e / math.pi, what="sphere light")


def test_soft_falloff_point_light():
    s = plane_scene()
    r, d, intensity = 0.5, 2.0, 10.0
    s.add_light(light(rn.LightType.POINT, position=(0.0, 0.0, d), emission=(intensity,) * 3, radius=r,
                      soft_falloff=True))
    s.commit()
    check_mean(render(s, W, H, spp=256), RHO * intensity / (r * r + d * d) / math.pi, what="soft falloff")


def test_disk_light():
    s = plane_scene()
    r, d, L = 0.5, 1.0, 2.0
    s.add_light(light(rn.LightType.DISK, position=(0.0, 0.0, d), direction=(0.0, 0.0, -1.0), axis_u=(r, 0.0, 0.0),
                      axis_v=(0.0, r, 0.0), emission=(L,) * 3))
    s.commit()
    e = math.pi * L * r * r / (r * r + d * d)
    check_mean(render(s, W, H, spp=256), RHO * e / math.pi, what="disk light")


def test_square_light():
    s = plane_scene()
    c, a, L = (0.3, -0.2, 1.0), 0.5, 2.0
    s.add_light(light(rn.LightType.RECT, position=c, direction=(0.0, 0.0, -1.0), axis_u=(a, 0.0, 0.0),
                      axis_v=(0.0, a, 0.0), emission=(L,) * 3))
    s.commit()
    quad = [(c[0] - a, c[1] - a, c[2]), (c[0] + a, c[1] - a, c[2]), (c[0] + a, c[1] + a, c[2]),
            (c[0] - a, c[1] + a, c[2])]
    e = L * lambert_polygon(quad, (0, 0, 0), (0, 0, 1))
    check_mean(render(s, W, H, spp=256), RHO * e / math.pi, what="square light")


@pytest.mark.parametrize("incidence_deg,half_angle", [(0.0, 0.0), (60.0, 0.0), (0.0, 0.05), (60.0, 0.05)])
def test_sun(incidence_deg, half_angle):
    s = plane_scene()
    th = math.radians(incidence_deg)
    strength = 3.0
    s.add_light(light(rn.LightType.SUN, direction=(-math.sin(th), 0.0, -math.cos(th)), emission=(strength,) * 3,
                      sun_half_angle=half_angle))
    s.commit()
    check_mean(render(s, W, H, spp=16 if half_angle == 0 else 128), RHO * strength * math.cos(th) / math.pi,
               what=f"sun {incidence_deg} deg half-angle {half_angle}")


def test_constant_world():
    s = plane_scene()
    L = 0.8
    s.set_world((L, L, L))
    s.commit()
    # E = pi L for an unoccluded plane: radiance = albedo * L.
    check_mean(render(s, W, H, spp=256), RHO * L, what="constant world")


def test_emissive_triangle_quad():
    s = plane_scene()
    L = 1.5
    emit = s.add_material(material(kind=rn.MaterialKind.EMISSION, base=(0, 0, 0), emission=(L, L, L)))
    quad = [(-0.4, -0.6, 1.0), (0.7, -0.6, 1.0), (0.7, 0.5, 1.0), (-0.4, 0.5, 1.0)]
    add_mesh(s, quad, [(0, 1, 2), (0, 2, 3)], emit, key=7)
    rep = s.commit()
    assert rep["emissive_triangles"] == 2
    e = L * lambert_polygon(quad, (0, 0, 0), (0, 0, 1))
    check_mean(render(s, W, H, spp=256), RHO * e / math.pi, what="emissive quad")


def test_point_light_inside_closed_sphere():
    """pbrt's RadianceMatches idea: a point light of intensity I at the centre of a closed diffuse sphere
    of radius R gives direct radiance albedo * I / (pi R^2) everywhere on the inside (the 64 x 128 facets
    are within 0.2 % of the sphere)."""
    R, intensity = 2.0, 7.0
    s = rn.Scene()
    pos, idx = uv_sphere(R, 64, 128)
    add_mesh(s, pos, idx, s.add_material(material(base=(RHO, RHO, RHO))))
    s.add_light(light(rn.LightType.POINT, position=(0.0, 0.0, 0.0), emission=(intensity,) * 3, radius=0.0))
    c = rn.Camera()
    c.type = rn.CameraType.PERSPECTIVE
    c.world_from_camera = look_at((0.0, 0.0, 0.0), (1.0, 0.3, 0.4))
    c.half_width = c.half_height = 0.8
    c.clip_start = 0.01
    c.clip_end = 100.0
    s.set_camera(c)
    s.commit()
    img = render(s, W, H, spp=8)
    check_mean(img, RHO * intensity / (math.pi * R * R), rel=0.005, what="point light in a sphere")
    # Every pixel, not only the mean.
    assert np.allclose(img.rgb()[..., 0], RHO * intensity / (math.pi * R * R), rtol=0.01)
    # Depth: distance to the wall along the view axis is <= R.
    assert (img.depth > 0.5 * R).all() and (img.depth <= R * 1.0001).all()


def test_pixel_filter_footprint_matches_cycles():
    """Cycles' Blackman-Harris filter of filter_width w spans +-w px (scene/film.cpp filter_table() doubles
    the width before tabulating [0, width/2]); the add-on passes Blender's filter_size straight into
    ReferenceParams.filter_width. Edge test: a black plane covers x < 0, the world (radiance 1) shows at
    x > 0; the pixel whose centre lies 1 px inside the black side must receive the filter mass that lies
    more than 1 px from its centre on the bright side (~0.6 % for w = 1.5), as in Cycles. A filter of total
    width w (+-w/2) gives exactly 0 there."""
    s = rn.Scene()
    black = s.add_material(material(base=(0.0, 0.0, 0.0)))
    add_mesh(s, [(-10, -10, 0), (0, -10, 0), (0, 10, 0), (-10, 10, 0)], [(0, 1, 2), (0, 2, 3)], black)
    s.set_world((1.0, 1.0, 1.0))
    # 16 px of 1 cm; column j's centre is at x = -0.07 + 0.01 j, so column 6 sits 1 px left of the edge.
    s.set_camera(ortho_camera_down(height=1.0, half=0.08, centre=(0.005, 0.0)))
    s.commit()
    img = render(s, W, H, spp=1024, p=params(filter_width=1.5))
    col = img.rgb()[..., 0].astype(np.float64).mean(axis=0)
    assert col[0] == 0.0 and col[-1] == 1.0
    x = np.linspace(-1.5, 1.5, 30001)
    t = x / 3.0 + 0.5
    bh = 0.35875 - 0.48829 * np.cos(2 * np.pi * t) + 0.14128 * np.cos(4 * np.pi * t) - 0.01168 * np.cos(6 * np.pi * t)
    beyond = bh[x > 1.0].sum() / bh.sum()
    assert col[6] == pytest.approx(beyond, rel=0.25), (
        f"pixel 1 px from the edge got {col[6]:.5f}; Cycles' footprint (+-{1.5} px) gives {beyond:.5f}")


@pytest.mark.parametrize("r", [1e-2, 1e-3])
def test_small_distant_sphere_light(r):
    """A 1 cm / 1 mm sphere bulb 10 m away (r/d = 1e-3, 1e-4) must still give I cos / d^2: the sampled cone
    1 - cos(theta_max) ~ r^2 / 2 d^2 must not be computed as 1 - sqrt(1 - s2) in float (light_irradiance_test.cpp
    SmallSphereLightsKeepTheirIrradiance)."""
    s = plane_scene()
    d, intensity = 10.0, 100.0
    s.add_light(light(rn.LightType.POINT, position=(0.0, 0.0, d), emission=(intensity,) * 3, radius=r,
                      soft_falloff=False))
    s.commit()
    check_mean(render(s, W, H, spp=16), RHO * intensity / (d * d) / math.pi, what=f"sphere r={r} at {d} m")


@pytest.mark.parametrize("half_angle", [1e-3, 1e-4])
def test_tiny_sun(half_angle):
    """Blender's sun angle goes down to 0; a 0.01-0.1 degree sun must keep its irradiance."""
    s = plane_scene()
    s.add_light(light(rn.LightType.SUN, direction=(0.0, 0.0, -1.0), emission=(3.0,) * 3, sun_half_angle=half_angle))
    s.commit()
    check_mean(render(s, W, H, spp=16), RHO * 3.0 / math.pi, what=f"sun half-angle {half_angle}")
