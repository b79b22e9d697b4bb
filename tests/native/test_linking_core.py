"""Light and shadow linking in the core: receiver sets, light memberships, blocker sets and shadow
memberships (scene/light.h, accel/embree_scene.cpp), against closed forms.

The camera (z = 0.5) looks straight down at a 2 cm patch of a Diffuse plane (z = 0); a point light
at height 2 lights it with E = I / h^2. A quad at z = 1 covers the light from the patch (and lies
above the camera, which does not see it). Blender's sets and memberships (export/linking.py) are
given here directly: receiver and blocker sets are 0-63 per instance, memberships 64-bit masks
per light (and per instance for its emissive triangles).
"""
import numpy as np
import pytest

import _restir_native as rn

from _native_scene import delta_point_light, material, ortho_camera_down, params, render

RHO = 0.5
H = 2.0
INTENSITY = 10.0
ALL = (1 << 64) - 1
EXPECTED = RHO * INTENSITY / (H * H) / np.pi


def _quad(s, z, half, mat, **linking):
    pos = np.array([(-half, -half, z), (half, -half, z), (half, half, z), (-half, half, z)], np.float32)
    mesh = s.add_mesh(pos, np.array([(0, 1, 2), (0, 2, 3)], np.int32), None, None, None)
    return s.add_instance(mesh, np.eye(4, dtype=np.float32), np.array([mat], np.int32), **linking)


def _scene(plane_linking=None, occluder_linking=None, light_sets=ALL, shadow_sets=ALL, occluder=True,
           point=True):
    s = rn.Scene()
    _quad(s, 0.0, 50.0, s.add_material(material(base=(RHO, RHO, RHO))), **(plane_linking or {}))
    if occluder:
        _quad(s, 1.0, 0.5, s.add_material(material(base=(0.5, 0.5, 0.5))), **(occluder_linking or {}))
    if point:
        s.add_light(delta_point_light(H, INTENSITY, light_sets=light_sets, shadow_sets=shadow_sets))
    s.set_camera(ortho_camera_down())
    s.commit()
    return s


def _mean(s, spp=16):
    v = render(s, spp=spp).rgb().astype(np.float64)
    assert np.isfinite(v).all()
    return float(v[..., 0].mean())


def test_shadow_linking_lets_shadow_rays_through_unlinked_blockers():
    # No linking: the quad shadows the patch completely.
    assert _mean(_scene()) == 0.0
    # The quad is in blocker set 3; a light whose shadow membership lacks bit 3 is not shadowed.
    through = _scene(occluder_linking={"blocker_set": 3}, shadow_sets=ALL & ~(1 << 3))
    assert _mean(through) == pytest.approx(EXPECTED, rel=1e-4)
    # The same quad shadows a light whose membership has bit 3 (and nothing else).
    assert _mean(_scene(occluder_linking={"blocker_set": 3}, shadow_sets=1 << 3)) == 0.0
    # Set 0 (an object listed in no blocker collection) blocks only lights with bit 0.
    assert _mean(_scene(shadow_sets=ALL & ~1)) == pytest.approx(EXPECTED, rel=1e-4)


def test_light_linking_weighs_each_light_by_the_receivers_set():
    no_quad = {"occluder": False}
    assert _mean(_scene(**no_quad)) == pytest.approx(EXPECTED, rel=1e-4)
    # The plane receives from set 5; a light without bit 5 does not reach it at all.
    assert _mean(_scene(plane_linking={"receiver_set": 5}, light_sets=ALL & ~(1 << 5), **no_quad)) == 0.0
    assert _mean(_scene(plane_linking={"receiver_set": 5}, light_sets=1 << 5, **no_quad)) == pytest.approx(
        EXPECTED, rel=1e-4)
    # Unlinked receivers (set 0) are lit by every light whose membership has bit 0.
    assert _mean(_scene(light_sets=ALL & ~(1 << 5), **no_quad)) == pytest.approx(EXPECTED, rel=1e-4)


def test_emissive_triangles_take_their_instances_memberships():
    """An emissive quad above the patch: its triangles' light membership is its instance's. Light
    sampling and BSDF rays that hit it must agree (both are used by the Reference integrator)."""

    def scene(light_sets):
        s = rn.Scene()
        _quad(s, 0.0, 50.0, s.add_material(material(base=(RHO, RHO, RHO))), receiver_set=2)
        _quad(s, 1.0, 0.5, s.add_material(material(base=(0, 0, 0), emission=(3.0, 3.0, 3.0))),
              light_sets=light_sets)
        s.set_camera(ortho_camera_down(height=0.5))
        s.commit()
        return s

    lit = _mean(scene(ALL), spp=64)
    assert lit > 0.1
    assert _mean(scene(1 << 2), spp=64) == pytest.approx(lit, rel=1e-6)  # the same samples
    assert _mean(scene(ALL & ~(1 << 2)), spp=64) == 0.0


def test_linking_sets_are_checked():
    s = rn.Scene()
    pos = np.zeros((3, 3), np.float32)
    pos[1, 0] = pos[2, 1] = 1.0
    mesh = s.add_mesh(pos, np.array([(0, 1, 2)], np.int32), None, None, None)
    m = np.array([s.add_material(material())], np.int32)
    for bad in ({"receiver_set": 64}, {"blocker_set": 200}):
        with pytest.raises(ValueError):
            s.add_instance(mesh, np.eye(4, dtype=np.float32), m, **bad)
