"""IES profiles in the core (scene/ies.h) against the exporter's Python twin of the lookup
(restir_addon/export/ies.py, itself Cycles' kernel lookup): a delta point light with a profile
over the white plane of test_analytic, the camera looking at small patches around the plane, so
that each patch's radiance is RHO / pi x I x profile(direction) x cos / d^2.
"""
import math

import numpy as np
import pytest

import _restir_native as rn

from _native_scene import add_plane, delta_point_light, material, ortho_camera_down, render
from restir_addon.export import ies as ies_py

RHO = 0.5
H = 1.0
I0 = 5.0
TEXT = """IESNA:LM-63-2002
TILT=NONE
1 1000 1.0 7 4 1 2 0.1 0.1 0.0
1.0 1.0 40
0 15 30 45 60 75 90
0 30 60 90
100 140 220 260 150 60 10
100 150 240 280 160 70 12
100 160 250 300 180 80 14
100 170 270 330 200 90 16
"""


def _profile():
    return ies_py.parse(TEXT)


def _scene(profile, centre, axes=np.eye(3)):
    s = rn.Scene()
    add_plane(s, s.add_material(material(base=(RHO, RHO, RHO))))
    h, v, rows = profile
    idx = s.add_ies(np.asarray(h, np.float32), np.asarray(v, np.float32),
                    np.ascontiguousarray(rows, np.float32).ravel())
    ix, iy, iz = (tuple(float(c) for c in axes[:, k]) for k in range(3))
    s.add_light(delta_point_light(H, I0, ies_profile=idx, ies_x=ix, ies_y=iy, ies_z=iz))
    s.set_camera(ortho_camera_down(height=0.5, half=0.002, centre=centre))
    s.commit()
    return s


@pytest.mark.parametrize("centre", [(0.0, 0.0), (0.3, 0.1), (-0.4, 0.5), (0.8, -0.9), (-1.2, -0.3)])
@pytest.mark.parametrize("tilted", [False, True])
def test_point_light_profile_matches_the_lookup(centre, tilted):
    axes = np.eye(3)
    if tilted:  # the light object rotated 30 degrees about X, then 40 about Z
        a, b = math.radians(30), math.radians(40)
        rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
        rz = np.array([[math.cos(b), -math.sin(b), 0], [math.sin(b), math.cos(b), 0], [0, 0, 1]])
        axes = rz @ rx
    prof = _profile()
    img = render(_scene(prof, centre, axes), w=4, h=4, spp=4).rgb().astype(np.float64)
    d = np.array([centre[0], centre[1], -H])
    dist = np.linalg.norm(d)
    local = axes.T @ (d / dist)
    expected = RHO / math.pi * I0 * ies_py.lookup(prof, tuple(local)) * (H / dist) / dist ** 2
    assert np.isfinite(img).all()
    assert img[..., 0].mean() == pytest.approx(expected, rel=2e-3, abs=1e-7)


def test_profile_passes_through_its_table_and_is_zero_past_it():
    prof = _profile()
    h, v, rows = prof
    # At a table node the cubic passes through the value (h = 0 column after the layout).
    for j, va in enumerate(v[:-1]):
        # h angle 0 is the direction atan2(x, y) = -pi: (x, y) = (-0, -1) in the light's plane.
        d = (-1e-7 * math.sin(va), -math.sin(va), -math.cos(va))
        assert ies_py.lookup(prof, d) == pytest.approx(rows[0][j], rel=1e-4)
    # Above the table's last vertical angle (90 degrees: the horizon) there is no light.
    assert ies_py.lookup(prof, (0.0, 0.3, 0.2)) == 0.0
    s = _scene(prof, (0.0, 0.0))  # a valid profile builds
    assert s is not None


def test_bad_profiles_are_refused():
    s = rn.Scene()
    f = np.float32
    with pytest.raises(ValueError):
        s.add_ies(np.array([0, 1], f), np.array([0], f), np.zeros(2, f))  # one v angle
    with pytest.raises(ValueError):
        s.add_ies(np.array([1, 0], f), np.array([0, 1], f), np.zeros(4, f))  # decreasing
    with pytest.raises(ValueError):
        s.add_ies(np.array([0, 1], f), np.array([0, 1], f), np.array([1, np.nan, 1, 1], f))
    with pytest.raises(ValueError):
        s.add_ies(np.array([0, 1], f), np.array([0, 1], f), np.zeros(3, f))  # wrong count
    l = rn.Light()
    l.ies_profile = 3  # no such profile
    with pytest.raises(ValueError):
        s.add_light(l)
