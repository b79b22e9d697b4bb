"""Bad input and extreme cases through the native API (docs/robustness-notes.md): every scene must commit,
render a finite image with bounded values, and report what it dropped; wrongly typed buffers must raise
TypeError instead of being silently copied (.noconvert())."""
import math

import numpy as np
import pytest

import _restir_native as rn

from _native_scene import (add_mesh, add_plane, look_at, material, ortho_camera_down, params, render, translation,
                           uv_sphere)

NAN, INF = float("nan"), float("inf")


def point(pos=(0.0, 0.0, 2.0), strength=10.0, radius=0.0, **kw):
    l = rn.Light()
    l.type = rn.LightType.POINT
    l.position = pos
    l.emission = (strength,) * 3
    l.radius = radius
    for k, v in kw.items():
        setattr(l, k, v)
    return l


def base_scene(with_light=True, camera=None):
    s = rn.Scene()
    add_plane(s, s.add_material(material(base=(0.5, 0.5, 0.5))))
    if with_light:
        s.add_light(point())
    s.set_camera(camera if camera is not None else ortho_camera_down(height=0.5, half=1.0))
    return s


def check_image(img, max_value=1e6):
    for name in ("combined", "depth", "normal", "albedo"):
        a = getattr(img, name)
        assert np.isfinite(a).all(), f"non-finite values in {name}"
    assert np.abs(img.combined).max() <= max_value
    # NaN/Inf must not even be produced (and then sanitised) by the integrator.
    assert img.stats["nonfinite_samples"] == 0, img.stats
    return img


def good_triangle_mesh(s, mat, extra_positions, extra_indices):
    """One good triangle (lit, visible) followed by the given bad ones."""
    pos = [(-1.0, -1.0, 0.01), (1.0, -1.0, 0.01), (0.0, 1.0, 0.01)] + list(extra_positions)
    idx = [(0, 1, 2)] + list(extra_indices)
    return add_mesh(s, pos, idx, mat)


@pytest.mark.parametrize("bad", [NAN, INF, -INF, 1e30, -1e19])
def test_non_finite_and_huge_vertices_are_dropped(bad):
    s = base_scene()
    m = s.add_material(material())
    good_triangle_mesh(s, m, [(bad, 0.0, 0.5), (0.5, 0.5, 0.5), (0.0, 0.3, 0.5), (0.2, bad, bad)],
                       [(3, 4, 5), (4, 5, 6), (3, 6, 4)])
    rep = s.commit()
    assert rep["dropped_nonfinite"] == 3
    assert any("non-finite" in w for w in rep["warnings"]), rep["warnings"]
    img = check_image(render(s, 8, 8, spp=8))
    assert img.rgb().max() > 0.0


def test_mesh_whose_vertices_are_all_non_finite():
    s = base_scene()
    add_mesh(s, [(NAN, NAN, NAN)] * 3, [(0, 1, 2)], s.add_material(material()))
    rep = s.commit()
    assert rep["dropped_nonfinite"] == 1
    check_image(render(s, 8, 8, spp=4))


def test_out_of_range_and_negative_indices_are_dropped():
    s = base_scene()
    m = s.add_material(material())
    good_triangle_mesh(s, m, [], [(0, 1, 100), (-1, 0, 1), (2, 2**31 - 1, 0)])
    rep = s.commit()
    assert rep["dropped_nonfinite"] == 3, rep
    assert rep["warnings"]
    check_image(render(s, 8, 8, spp=8))


def test_zero_area_triangles_including_emissive_ones():
    s = base_scene()
    emit = s.add_material(material(kind=rn.MaterialKind.EMISSION, emission=(5.0, 5.0, 5.0)))
    pos = [(0.0, 0.0, 0.5), (1.0, 0.0, 0.5), (2.0, 0.0, 0.5), (0.3, 0.3, 0.5)]
    # collinear, duplicate vertex, all three the same
    add_mesh(s, pos, [(0, 1, 2), (0, 0, 3), (3, 3, 3)], emit)
    rep = s.commit()
    assert rep["dropped_degenerate"] == 3
    assert rep["emissive_triangles"] == 0
    assert any("zero-area" in w for w in rep["warnings"]), rep["warnings"]
    assert rep["lights"] == 1
    check_image(render(s, 8, 8, spp=8))


def test_empty_scene():
    s = rn.Scene()
    s.set_camera(ortho_camera_down())
    rep = s.commit()
    assert rep["triangles"] == 0 and rep["lights"] == 0
    img = check_image(render(s, 8, 8, spp=4))
    assert (img.rgb() == 0.0).all()
    assert (img.depth == 1e10).all()


def test_empty_scene_without_camera():
    s = rn.Scene()
    s.commit()
    check_image(render(s, 4, 4, spp=2))


def test_meshes_but_no_lights():
    s = base_scene(with_light=False)
    rep = s.commit()
    assert rep["lights"] == 0
    img = check_image(render(s, 8, 8, spp=8))
    assert (img.rgb() == 0.0).all()
    assert (img.albedo > 0.0).any()  # the surface is still there for the auxiliary passes


@pytest.mark.parametrize("strength", [NAN, -5.0, 0.0, -INF])
def test_lights_without_contribution_are_disabled(strength):
    s = base_scene(with_light=False)
    s.add_light(point(strength=strength))
    s.add_light(point(strength=strength, radius=0.2))
    rep = s.commit()
    assert rep["disabled_lights"] == 2 and rep["lights"] == 0
    assert any("lights without contribution" in w for w in rep["warnings"]), rep["warnings"]
    img = check_image(render(s, 8, 8, spp=8))
    assert (img.rgb() == 0.0).all()


def test_infinite_strength_light_is_disabled_not_nan():
    s = base_scene(with_light=False)
    s.add_light(point(strength=INF))
    s.add_light(point(strength=3e38))
    rep = s.commit()
    check_image(render(s, 8, 8, spp=8), max_value=3.5e38)
    assert rep["disabled_lights"] >= 1


@pytest.mark.parametrize("kind", ["RECT", "DISK"])
def test_area_light_with_zero_size(kind):
    s = base_scene(with_light=False)
    l = rn.Light()
    l.type = getattr(rn.LightType, kind)
    l.position = (0.0, 0.0, 1.0)
    l.direction = (0.0, 0.0, -1.0)
    l.axis_u = (0.0, 0.0, 0.0)
    l.axis_v = (0.5, 0.0, 0.0)
    l.emission = (3.0, 3.0, 3.0)
    s.add_light(l)
    rep = s.commit()
    assert rep["disabled_lights"] == 1
    check_image(render(s, 8, 8, spp=8))


def test_world_nan_is_ignored_with_warning():
    s = base_scene()
    s.set_world((NAN, 1.0, 1.0))
    rep = s.commit()
    assert any("world" in w for w in rep["warnings"]), rep["warnings"]
    check_image(render(s, 8, 8, spp=4))


def test_instance_with_singular_transform():
    s = base_scene()
    m = s.add_material(material())
    mesh = s.add_mesh(np.array([(0, 0, 0), (1, 0, 0), (0, 1, 0)], np.float32), np.array([(0, 1, 2)], np.int32))
    s.add_instance(mesh, np.zeros((4, 4), np.float32), np.array([m], np.int32), 1)
    nan_m = np.eye(4, dtype=np.float32)
    nan_m[0, 3] = NAN
    s.add_instance(mesh, nan_m, np.array([m], np.int32), 2)
    rep = s.commit()
    assert sum("transform" in w for w in rep["warnings"]) == 2, rep["warnings"]
    check_image(render(s, 8, 8, spp=4))


def test_material_id_pointing_nowhere_uses_the_default_material():
    s = base_scene()
    mesh = s.add_mesh(np.array([(-1, -1, 0.1), (1, -1, 0.1), (0, 1, 0.1)], np.float32), np.array([(0, 1, 2)], np.int32))
    s.add_instance(mesh, np.eye(4, dtype=np.float32), np.array([999, -3], np.int32), 1)
    s.commit()
    img = check_image(render(s, 8, 8, spp=4))
    assert img.rgb().max() > 0.0


@pytest.mark.parametrize("clip", [(10.0, 1.0), (0.0, 0.0), (-1.0, -5.0), (NAN, 100.0), (0.1, NAN)])
def test_camera_with_bad_clipping(clip):
    c = ortho_camera_down(height=0.5, half=1.0)
    c.clip_start, c.clip_end = clip
    s = base_scene(camera=c)
    s.commit()
    check_image(render(s, 8, 8, spp=4))


def test_degenerate_camera_matrix_and_fov_is_refused_with_a_message():
    # It used to render black with no word; the export turns this error into a report message.
    c = rn.Camera()
    c.type = rn.CameraType.PERSPECTIVE
    c.world_from_camera = np.zeros((4, 4), np.float32)
    c.half_width = 0.0
    c.half_height = NAN
    with pytest.raises(ValueError, match="camera"):
        base_scene(camera=c)


def test_one_by_one_resolution():
    s = base_scene()
    s.commit()
    img = check_image(render(s, 1, 1, spp=16))
    assert img.combined.shape == (4,)
    assert img.rgb()[0, 0, 0] > 0.0


def test_zero_resolution_raises():
    s = base_scene()
    s.commit()
    with pytest.raises((ValueError, RuntimeError)):
        rn.ReferenceRenderer(s, 0, 4, params())


def test_uncommitted_scene_raises():
    s = base_scene()
    with pytest.raises((ValueError, RuntimeError)):
        rn.ReferenceRenderer(s, 4, 4, params())


def test_camera_inside_a_sphere_light():
    s = base_scene(with_light=False)
    s.add_light(point(pos=(0.0, 0.0, 1.0), strength=10.0, radius=0.5, soft_falloff=False, visible_camera=True))
    c = rn.Camera()
    c.type = rn.CameraType.PERSPECTIVE
    c.world_from_camera = look_at((0.0, 0.0, 1.0), (0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0))
    c.half_width = c.half_height = 0.5
    s.set_camera(c)
    s.commit()
    img = check_image(render(s, 8, 8, spp=16))
    # Not seen from inside, and the floor below is not lit by a light the shading points are outside of
    # with 1/d^2 blowing up: values stay modest.
    assert img.rgb().max() < 100.0


@pytest.mark.parametrize("soft", [False, True])
def test_shading_point_exactly_on_a_light(soft):
    s = base_scene(with_light=False)
    s.add_light(point(pos=(0.0, 0.0, 0.0), strength=10.0, radius=0.0))
    s.add_light(point(pos=(0.5, 0.0, 0.0), strength=10.0, radius=0.1, soft_falloff=soft))
    l = rn.Light()  # a rect lying in the plane, facing up
    l.type = rn.LightType.RECT
    l.position = (-0.5, 0.0, 0.0)
    l.direction = (0.0, 0.0, 1.0)
    l.axis_u = (0.2, 0.0, 0.0)
    l.axis_v = (0.0, 0.2, 0.0)
    l.emission = (1.0, 1.0, 1.0)
    s.add_light(l)
    s.commit()
    check_image(render(s, 16, 16, spp=16))


def closed_box(s, mat, half=1.0, centre=(0.0, 0.0, 0.0)):
    cx, cy, cz = centre
    v = [(cx + x * half, cy + y * half, cz + z * half) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    tris = []
    for a, b, c, d in faces:
        tris += [(a, b, c), (a, c, d)]
    return add_mesh(s, v, tris, mat)


def test_dim_light_in_a_closed_box_next_to_a_bright_one():
    """A 1e-9 light alone inside a closed box, a 1e9 light outside (docs/robustness-notes.md). The defensive
    mixture keeps the dim light selectable, so the inside of the box is lit (and correctly so)."""
    rho, i_dim = 0.5, 1e-9
    s = rn.Scene()
    closed_box(s, s.add_material(material(base=(rho, rho, rho))))
    s.add_light(point(pos=(0.0, 0.0, 0.5), strength=i_dim))
    s.add_light(point(pos=(0.0, 0.0, 5.0), strength=1e9))
    s.set_camera(ortho_camera_down(height=0.9, half=0.01))
    s.commit()
    assert 0.0 < s.light_pmf(0) < 1e-2 and s.light_pmf(1) > 0.99
    img = check_image(render(s, 16, 16, spp=512))
    expected = rho * i_dim / (math.pi * 1.5 ** 2)  # floor at z = -1, light 1.5 above it
    v = img.rgb()[..., 0].astype(np.float64)
    assert v.max() > 0.0, "the dim light never lit its box"
    assert v.mean() == pytest.approx(expected, rel=0.3)
    # The bright light outside must not leak in.
    assert v.max() < 1e3 * expected


def test_extreme_light_power_ratio_does_not_produce_nan():
    s = base_scene(with_light=False)
    for k, strength in enumerate([1e-30, 1e30, 1.0, 1e-12]):
        s.add_light(point(pos=(0.3 * k, 0.0, 1.0), strength=strength, key=k))
    s.commit()
    pmf = [s.light_pmf(i) for i in range(s.num_lights)]
    assert all(p > 0.0 for p in pmf) and abs(sum(pmf) - 1.0) < 1e-5
    check_image(render(s, 8, 8, spp=16), max_value=1e32)


def test_huge_coordinates_scene_far_from_origin():
    """Objects 1e6 units away with the camera next to them: offsets scale with |p| (S18)."""
    off = 1e6
    s = rn.Scene()
    m = s.add_material(material(base=(0.5, 0.5, 0.5)))
    add_mesh(s, [(-1, -1, 0), (1, -1, 0), (1, 1, 0), (-1, 1, 0)], [(0, 1, 2), (0, 2, 3)], m,
             transform=translation(off, off, 0.0))
    s.add_light(point(pos=(off, off, 2.0), strength=10.0))
    s.set_camera(ortho_camera_down(height=0.5, half=0.01, centre=(off, off)))
    s.commit()
    img = check_image(render(s, 8, 8, spp=4))
    expected = 0.5 * 10.0 / 4.0 / math.pi
    # float32 positions at 1e6 have 0.06 resolution: allow a few percent.
    assert img.rgb()[..., 0].mean() == pytest.approx(expected, rel=0.05)


def test_fine_sphere_with_camera_inside_many_triangles():
    s = rn.Scene()
    pos, idx = uv_sphere(1.0, 32, 64)
    add_mesh(s, pos, idx, s.add_material(material()))
    s.add_light(point(pos=(0.0, 0.0, 0.0), strength=1.0))
    c = rn.Camera()
    c.world_from_camera = look_at((0.0, 0.0, 0.0), (0.0, 1.0, 0.0))
    s.set_camera(c)
    s.commit()
    check_image(render(s, 8, 8, spp=2))


# ---- buffers: exact dtype and layout or TypeError ---------------------------------------------------------

def test_wrong_dtypes_and_layouts_raise_type_error():
    s = rn.Scene()
    good_p = np.zeros((3, 3), np.float32)
    good_i = np.array([(0, 1, 2)], np.int32)
    with pytest.raises(TypeError):
        s.add_mesh(good_p.astype(np.float64), good_i)
    with pytest.raises(TypeError):
        s.add_mesh(good_p, good_i.astype(np.int64))
    with pytest.raises(TypeError):
        s.add_mesh(good_p, good_i.astype(np.uint32))
    with pytest.raises(TypeError):
        s.add_mesh(np.zeros((3, 6), np.float32)[:, ::2], good_i)  # non-contiguous
    with pytest.raises(TypeError):
        s.add_mesh(np.asfortranarray(np.zeros((3, 3), np.float32) + np.arange(3, dtype=np.float32)), good_i)
    with pytest.raises(TypeError):
        s.add_mesh(np.zeros((3, 4), np.float32), good_i)  # wrong shape
    with pytest.raises(TypeError):
        s.add_mesh(good_p.tolist(), good_i)  # a list is not an array
    with pytest.raises(TypeError):
        s.add_mesh(good_p, good_i, np.zeros((3, 3), np.float64))  # corner normals
    mesh = s.add_mesh(good_p, good_i)
    with pytest.raises(TypeError):
        s.add_instance(mesh, np.eye(4), np.array([0], np.int32), 0)  # float64 matrix
    with pytest.raises(TypeError):
        s.add_instance(mesh, np.eye(4, dtype=np.float32), np.array([0], np.int64), 0)
    with pytest.raises(TypeError):
        s.add_instance(mesh, np.eye(4, dtype=np.float32).T, np.array([0], np.int32), 0)  # transposed view
    c = rn.Camera()
    with pytest.raises(TypeError):
        c.world_from_camera = np.eye(4)
    with pytest.raises(TypeError):
        c.world_from_camera = np.eye(3, dtype=np.float32)


def test_output_buffers_must_match():
    s = base_scene()
    s.commit()
    r = rn.ReferenceRenderer(s, 4, 4, params())
    r.render(0, 1, 0, r.num_tiles)
    with pytest.raises(TypeError):
        r.read_combined(np.zeros(64, np.float64))
    with pytest.raises(TypeError):
        r.read_combined(np.zeros(128, np.float32)[::2])  # strided view: a write would land in a copy
    with pytest.raises((ValueError, RuntimeError)):
        r.read_combined(np.zeros(63, np.float32))
    with pytest.raises((ValueError, RuntimeError)):
        r.read_depth(np.zeros(17, np.float32))
    out = np.zeros(64, np.float32)
    r.read_combined(out)
    assert np.isfinite(out).all() and out.max() > 0.0


def test_mismatched_corner_arrays_raise():
    s = rn.Scene()
    p = np.zeros((3, 3), np.float32)
    i = np.array([(0, 1, 2)], np.int32)
    with pytest.raises((ValueError, RuntimeError)):
        s.add_mesh(p, i, np.zeros((2, 3), np.float32))
    with pytest.raises((ValueError, RuntimeError)):
        s.add_mesh(p, i, None, np.zeros((4, 2), np.float32))
    with pytest.raises((ValueError, RuntimeError)):
        s.add_mesh(p, i, None, None, np.zeros(2, np.int32))
    mesh = s.add_mesh(p, i)
    with pytest.raises((ValueError, RuntimeError)):
        s.add_instance(mesh + 5, np.eye(4, dtype=np.float32), np.array([0], np.int32), 0)
    with pytest.raises((ValueError, RuntimeError)):
        s.add_instance(mesh, np.eye(4, dtype=np.float32), np.zeros(0, np.int32), 0)


def test_committed_scene_is_immutable():
    s = base_scene()
    s.commit()
    with pytest.raises(RuntimeError):
        s.add_light(point())
    with pytest.raises(RuntimeError):
        s.add_material(material())
