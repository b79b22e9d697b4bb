"""Light groups (RestirSession and ReferenceRenderer.enable_light_groups, docs/passes.md "Light
groups"): one Combined per group. Each pixel's final sample belongs to one light, so its reflected light goes whole to that
light's group, and directly seen emission to its emitter's group.

What must hold:
- with every emitter in a group, the groups sum to Combined, per pixel;
- a group's image is an unbiased estimate of the scene lit by that group alone (its mean matches
  a Reference render of a scene holding only those emitters);
- an emitter in no group (or a group past the count) reaches no group pass;
- turning groups on leaves Combined bit for bit as it was.
"""
import numpy as np
import pytest

import _restir_native as rn

from _native_scene import add_plane, material, params  # noqa: E402
from test_light_passes import light  # noqa: E402
from test_light_tree import add_box, camera  # noqa: E402

W, H = 40, 30


def scene(groups=(0, 1, 0, 1), keep=None):
    """Floor and box under a visible rect lamp, a point light, an emissive triangle and a sky.
    groups: the light group of (rect, point, triangle, world); keep: the groups whose emitters
    exist at all (None = every emitter)."""
    g_rect, g_point, g_tri, g_world = groups
    has = (lambda g: True) if keep is None else (lambda g: g in keep)
    s = rn.Scene()
    floor = s.add_material(material(kind=rn.MaterialKind.PRINCIPLED, base=(0.7, 0.4, 0.2), roughness=0.3,
                                    metallic=0.3))
    add_plane(s, floor, half=6.0)
    add_box(s, s.add_material(material(base=(0.2, 0.5, 0.8))), (-0.4, -0.4, 0.0), (0.4, 0.4, 0.8))
    if has(g_tri):
        glow = s.add_material(material(emission=(4.0, 3.0, 1.0)))
        mesh = s.add_mesh(np.array([(1.2, 0.8, 0.05), (1.8, 0.8, 0.05), (1.5, 1.3, 0.5)], np.float32),
                          np.array([(0, 1, 2)], np.int32), None, None, None)
        s.add_instance(mesh, np.eye(4, dtype=np.float32), np.array([glow], np.int32), 7, 0.1, g_tri)
    if has(g_rect):
        s.add_light(light(rn.LightType.RECT, position=(-1.2, 0.5, 1.5), direction=(0.0, 0.0, -1.0),
                          axis_u=(0.4, 0.0, 0.0), axis_v=(0.0, 0.4, 0.0), emission=(8.0, 8.0, 8.0),
                          visible_camera=True, group=g_rect))
    if has(g_point):
        s.add_light(light(rn.LightType.POINT, position=(0.8, -1.0, 2.0), emission=(20.0, 14.0, 10.0),
                          radius=0.05, visible_camera=False, group=g_point))
    if has(g_world):
        s.set_world((0.10, 0.15, 0.25))
        s.set_world_group(g_world)
    s.set_camera(camera((0.0, -4.0, 1.6), (0.0, 0.5, 0.4), half_w=0.9))
    s.commit()
    return s


def session(sc, groups, frames=8, seed=3, resampling=None, checkerboard=False):
    P = rn.RestirParams()
    P.frame.seed = seed
    P.frame.threads = 2
    if resampling is not None:
        P.frame.resampling = getattr(rn.ResamplingMode, resampling)
    if checkerboard:
        P.frame.checkerboard = rn.CheckerboardMode.BLACK
    s = rn.RestirSession(W, H, P)
    s.enable_light_groups(groups)
    s.set_scene(sc)
    for _ in range(frames):
        s.render_frame()
    return s


def combined(s):
    out = np.empty(W * H * 4, np.float32)
    s.read_accumulated(out)
    return out.reshape(H, W, 4)[..., :3].astype(np.float64)


def group(s, g):
    out = np.empty(W * H * 3, np.float32)
    s.read_light_group(g, out)
    assert np.isfinite(out).all()
    return out.reshape(H, W, 3).astype(np.float64)


@pytest.mark.parametrize("resampling,checkerboard", [(None, False), (None, True), ("NONE", False),
                                                     ("TEMPORAL_SPATIAL", False)])
def test_groups_sum_to_combined(resampling, checkerboard):
    s = session(scene(), 2, resampling=resampling, checkerboard=checkerboard)
    c = combined(s)
    g0, g1 = group(s, 0), group(s, 1)
    np.testing.assert_allclose(g0 + g1, c, rtol=1e-4, atol=1e-6 * c.max())
    assert g0.min() >= 0 and g1.min() >= 0
    # Both groups really light the image: the sky (group 1) at the top, the lamp (group 0) too.
    assert g0.sum() > 0.05 * c.sum() and g1.sum() > 0.5 * c.sum()  # measured 11 % and 89 %
    assert (g1[-1] > 0).all()  # the top row is sky: world in group 1


@pytest.mark.parametrize("g", [0, 1])
def test_a_group_is_the_scene_lit_by_that_group_alone(g):
    """The group's mean against a Reference render of only its emitters (unbiased ReSTIR mode
    without reuse; the defaults add their small reuse bias on top, checked looser)."""
    ref = rn.ReferenceRenderer(scene(keep=(g,)), W, H, params(seed=5))
    ref.render(0, 256, 0, ref.num_tiles)
    rc = np.empty(W * H * 4, np.float32)
    ref.read_combined(rc)
    expected = rc.reshape(H, W, 4)[..., :3].astype(np.float64).mean()
    none = group(session(scene(), 2, frames=48, seed=11, resampling="NONE"), g).mean()
    assert none == pytest.approx(expected, rel=0.02)
    default = group(session(scene(), 2, frames=32, seed=12), g).mean()
    assert default == pytest.approx(expected, rel=0.05)


def test_emitters_outside_the_groups_reach_none():
    # The point light in no group, the world in group 5 of 2: only the rect lamp and the glowing
    # triangle (group 0) are left in any group pass.
    s = session(scene(groups=(0, -1, 0, 5)), 2, frames=8, resampling="NONE")
    g0, g1 = group(s, 0), group(s, 1)
    assert (g1 == 0).all()
    assert (g0[-1] == 0).all()  # sky pixels: the world is in no counted group
    only = session(scene(keep=(0,)), 1, frames=8, resampling="NONE")
    # Same seed, different light lists: not the same samples, so compare means.
    assert g0.mean() == pytest.approx(combined(only).mean(), rel=0.05)
    # Out-of-range reads are black, not an error.
    assert (group(s, 9) == 0).all()


def test_groups_leave_combined_unchanged():
    a = combined(session(scene(), 0, frames=3, checkerboard=True))
    b = combined(session(scene(), 2, frames=3, checkerboard=True))
    np.testing.assert_array_equal(a, b)


def test_reference_mode_splits_its_samples_by_group():
    """The Reference renderer's light-sampling and BSDF-sampling contributions (MIS-weighted) and
    the emission it sees go to their light's group: the groups sum to Combined per pixel, and each
    group's mean is that of a render of its emitters alone. 256 samples: the dim group's image
    mean then has ~0.7 % noise per render (1.3 % at 64, measured over 6 seeds), so the 3 %
    tolerance is > 3 sigma of the difference of two renders."""
    r = rn.ReferenceRenderer(scene(), W, H, params(seed=5))
    r.enable_light_groups(2)
    r.render(0, 256, 0, r.num_tiles)
    c = np.empty(W * H * 4, np.float32)
    r.read_combined(c)
    c = c.reshape(H, W, 4)[..., :3].astype(np.float64)
    g = [group(r, k) for k in (0, 1)]
    np.testing.assert_allclose(g[0] + g[1], c, rtol=1e-4, atol=1e-6 * c.max())
    for k in (0, 1):
        alone = rn.ReferenceRenderer(scene(keep=(k,)), W, H, params(seed=9))
        alone.render(0, 256, 0, alone.num_tiles)
        a = np.empty(W * H * 4, np.float32)
        alone.read_combined(a)
        assert g[k].mean() == pytest.approx(a.reshape(H, W, 4)[..., :3].mean(), rel=0.03)


def test_session_in_reference_mode_reads_the_reference_groups():
    P = rn.RestirParams()
    P.frame.mode = rn.RenderMode.REFERENCE
    P.frame.seed = 3
    P.frame.threads = 2
    s = rn.RestirSession(W, H, P)
    s.enable_light_groups(2)
    s.set_scene(scene())
    for _ in range(4):
        s.render_frame()
    c = combined(s)
    np.testing.assert_allclose(group(s, 0) + group(s, 1), c, rtol=1e-4, atol=1e-6 * c.max())
    assert group(s, 0).sum() > 0 and group(s, 1).sum() > 0
