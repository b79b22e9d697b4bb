"""Receivers and cameras inside a point light's radius (issue 10, items 3 and 4), against closed forms.

Cycles (intern/cycles/kernel/light/point.h) treats the two cases so:
- soft falloff (Blender's default point light): the light is a disk of the light's radius through its
  centre, facing the shading point, sampled by area and hit by rays wherever the shading point is,
  including inside the radius (point_light_intersect intersects the disk for any ray origin);
- sphere light (soft falloff off): from inside, point_light_sample draws a cosine-hemisphere
  direction around the normal (uniform over the sphere with transmission) and takes the sphere's
  far intersection; sphere_light_pdf returns that density; rays from inside hit the far side, so a
  camera inside sees the emission.
We do the same (uniform over the sphere where there is no normal). Before this, BSDF rays from inside
the soft light's radius never hit it while light_pdf_sa still credited them (0.54x at r = 1.5, d = 1),
and a sphere light was black from inside.

Closed forms, for a light of intensity I and radius r (radiance L = I / (pi r^2)), a diffuse receiver
of albedo rho, radiance rho E / pi:
- soft falloff, receiver on the axis at distance d, facing the light: the disk subtends a cone of
  half angle atan(r/d), E = pi L sin^2 = I / (d^2 + r^2), also for d < r;
- inside a sphere light: every direction of the receiver's hemisphere sees radiance L, E = pi L, so
  the receiver's radiance is rho L; a camera ray from inside sees L.
"""
import math

import numpy as np
import pytest

import _restir_native as rn

from _native_scene import add_plane, look_at, material, ortho_camera_down, params, render

RHO = 0.8
STRATEGIES = {
    "mis": dict(),
    "light": dict(use_bsdf_sampling=False),
    "bsdf": dict(use_light_sampling=False),
}


def point_scene(radius, soft, centre, intensity=10.0, visible=False, cam=None):
    s = rn.Scene()
    m = s.add_material(material(base=(RHO, RHO, RHO)))
    add_plane(s, m, half=20.0)
    l = rn.Light()
    l.type = rn.LightType.POINT
    l.position = tuple(float(c) for c in centre)
    l.emission = (intensity, intensity, intensity)
    l.radius = radius
    l.soft_falloff = soft
    l.visible_camera = visible
    l.key = 1
    s.add_light(l)
    s.set_camera(cam if cam is not None else ortho_camera_down(height=0.25, half=0.005))
    s.commit()
    return s


def mean_and_err(img):
    y = img.rgb().mean(axis=2).ravel()
    return float(y.mean()), float(y.std(ddof=1) / math.sqrt(y.size))


@pytest.mark.parametrize("strategy", sorted(STRATEGIES))
@pytest.mark.parametrize("radius", [1.5, 3.0])
def test_soft_falloff_receiver_inside_radius(radius, strategy):
    d, intensity = 1.0, 10.0
    s = point_scene(radius, True, (0.0, 0.0, d), intensity)
    img = render(s, 16, 16, spp=256, p=params(filter_width=1.0, **STRATEGIES[strategy]))
    want = RHO / math.pi * intensity / (d * d + radius * radius)
    got, err = mean_and_err(img)
    assert abs(got - want) < 4 * err + 0.01 * want, (radius, strategy, got / want)


@pytest.mark.parametrize("strategy", sorted(STRATEGIES))
@pytest.mark.parametrize("centre_z", [0.5, 1.5])
def test_receiver_inside_sphere_light_gets_pi_L(centre_z, strategy):
    """Sphere of radius 2 around the receiver (centre 0.5 or 1.5 above it): E = pi L exactly."""
    radius, intensity = 2.0, 10.0
    s = point_scene(radius, False, (0.0, 0.0, centre_z), intensity)
    img = render(s, 16, 16, spp=128, p=params(filter_width=1.0, **STRATEGIES[strategy]))
    L = intensity / (math.pi * radius * radius)
    got, err = mean_and_err(img)
    assert abs(got - RHO * L) < 4 * err + 0.01 * RHO * L, (centre_z, strategy, got / (RHO * L))


def test_camera_inside_sphere_light_sees_its_radiance():
    radius, intensity = 2.0, 10.0
    c = rn.Camera()
    c.type = rn.CameraType.PERSPECTIVE
    c.world_from_camera = look_at((0.0, 0.0, 5.0), (1.0, 0.3, 5.2))
    c.half_width = c.half_height = 0.8
    c.clip_start, c.clip_end = 0.01, 100.0
    s = rn.Scene()
    l = rn.Light()
    l.type = rn.LightType.POINT
    l.position = (0.2, 0.0, 5.0)
    l.emission = (intensity, intensity, intensity)
    l.radius = radius
    l.soft_falloff = False
    l.visible_camera = True
    s.add_light(l)
    s.set_camera(c)
    s.commit()
    img = render(s, 8, 8, spp=4)
    L = intensity / (math.pi * radius * radius)
    np.testing.assert_allclose(img.rgb(), L, rtol=1e-4)
