# Bad input (docs/robustness-notes.md, Bad input): never an exception from the exporter except for a missing
# camera; lights that contribute nothing are skipped, with a warning when it is not obvious.
import math

import bpy
import numpy as np
import pytest

from restir_addon.export import ExportError
from restir_test_helpers import (add_camera, add_cube, add_light, add_mesh, add_plane, black_world,
                                 diffuse_material, export, read_exr, requires_native,
                                 setup_render)

NAN = float("nan")


def test_nonfinite_vertices_drop_their_faces_with_warning(scene):
    add_camera()
    ob = add_cube()
    co = np.zeros(len(ob.data.vertices) * 3, np.float32)
    ob.data.vertices.foreach_get("co", co)
    co[0], co[4] = np.nan, np.inf  # vertices 0 and 1; 1e30 (finite) is left to the core
    co[8] = 1e30
    ob.data.vertices.foreach_set("co", co)
    ob.data.update()
    sd = export()
    md = sd.meshes[0]
    # Vertices 0 and 1 share an edge and touch 4 of the 6 quads: 8 triangles dropped; the
    # +X and +Y quads remain, on the old vertices 2..7 renumbered to 0..5.
    assert md.num_triangles == 4 and md.dropped_nonfinite == 8
    assert np.isfinite(md.positions).all() and md.positions.shape == (6, 3)
    np.testing.assert_array_equal(np.unique(md.indices), np.arange(6))
    np.testing.assert_array_equal(md.positions, co.reshape(-1, 3)[2:])
    assert [w for w in sd.warnings if "non-finite" in w] == [
        "Mesh 'Cube': 8 triangles with non-finite (NaN/Inf) vertex positions dropped"]


def test_dropped_faces_keep_corner_data_aligned(scene):
    # Two quads with UVs, split normals and two material slots; a NaN in the first quad's
    # own vertex drops it, and the second quad keeps its own UVs, normals and slot.
    add_camera()
    verts = [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0), (2, 0, 0), (2, 1, 0)]
    me = bpy.data.meshes.new("Two")
    me.from_pydata(verts, [], [(0, 1, 2, 3), (1, 4, 5, 2)])
    uv = me.uv_layers.new(name="UV")
    uv.data.foreach_set("uv", np.arange(16, dtype=np.float32) / 16.0)
    me.polygons.foreach_set("material_index", np.array([0, 1], np.int32))
    me.materials.append(bpy.data.materials.new("A"))
    me.materials.append(bpy.data.materials.new("B"))
    me.normals_split_custom_set([(0, 0, 1)] * 4 + [(0.6, 0, 0.8)] * 4)
    me.update()
    ob = bpy.data.objects.new("Two", me)
    bpy.context.scene.collection.objects.link(ob)
    ref = export().meshes[0]
    co = np.array(verts, np.float32)
    co[0, 2] = np.nan  # vertex 0 is used by the first quad only
    me.vertices.foreach_set("co", co.ravel())
    me.update()
    md = export().meshes[0]
    assert md.dropped_nonfinite == 2 and md.num_triangles == 2
    second = ref.material_indices == 1
    corners = np.repeat(second, 3)
    np.testing.assert_array_equal(md.material_indices, [1, 1])
    np.testing.assert_array_equal(md.corner_uvs, ref.corner_uvs[corners])
    np.testing.assert_array_equal(md.corner_normals, ref.corner_normals[corners])
    # Same triangles, vertex indices renumbered by one (vertex 0 removed).
    np.testing.assert_array_equal(md.indices, ref.indices[second] - 1)


def test_all_vertices_nan_exports_no_mesh(scene):
    add_camera()
    ob = add_cube()
    ob.data.vertices.foreach_set("co", np.full(24, np.nan, np.float32))
    ob.data.update()
    sd = export()
    assert sd.meshes == [] and sd.instances == []
    assert any("12 triangles with non-finite" in w for w in sd.warnings)


def test_nonfinite_object_matrix_skips_object_with_warning(scene):
    add_camera()
    add_cube("Good")
    bad = add_cube("Bad", location=(float("nan"), 0, 0))
    sd = export()
    assert not np.isfinite(np.array(bad.evaluated_get(
        bpy.context.evaluated_depsgraph_get()).matrix_world)).all()
    assert [i.name for i in sd.instances] == ["Good"]
    assert "Object 'Bad': non-finite transform (NaN/Inf), skipped" in sd.warnings


@pytest.mark.parametrize("field,value", [("energy", float("nan")), ("energy", float("inf")),
                                         ("exposure", float("nan"))])
def test_nonfinite_light_strength_skipped_with_warning(scene, field, value):
    add_camera()
    ob = add_light("POINT")
    setattr(ob.data, field, value)
    sd = export()
    assert sd.lights == []
    assert any("non-finite" in w and ob.name in w for w in sd.warnings)


def test_nan_light_colour_skipped(scene):
    add_camera()
    ob = add_light("AREA")
    ob.data.color = (float("nan"), 1, 1)
    sd = export()
    assert sd.lights == [] and len(sd.warnings) == 1


def test_zero_energy_skipped_silently(scene):
    add_camera()
    add_light("POINT", energy=0.0)
    add_light("SUN", energy=1.0, color=(0, 0, 0))
    sd = export()
    assert sd.lights == [] and not sd.warnings


def test_negative_energy_skipped_with_warning(scene):
    add_camera()
    add_light("SPOT", energy=-100.0)
    sd = export()
    assert sd.lights == [] and any("negative" in w for w in sd.warnings)


@pytest.mark.parametrize("kw", [dict(size=0.0), dict(scale=(0, 1, 1)), dict(scale=(1, 0, 1)),
                                dict(shape="RECTANGLE", size=1.0, size_y=0.0)])
def test_degenerate_area_light_skipped(scene, kw):
    add_camera()
    add_light("AREA", **kw)
    sd = export()
    assert sd.lights == []
    assert any("zero area" in w for w in sd.warnings)


def test_zero_scale_sun_and_spot_skipped(scene):
    add_camera()
    add_light("SUN", scale=(1, 1, 0))
    add_light("SPOT", scale=(0, 0, 0))
    sd = export()
    assert sd.lights == [] and len(sd.warnings) == 2


def test_zero_radius_point_is_a_delta_light(scene):
    add_camera()
    add_light("POINT", shadow_soft_size=0.0, scale=(0, 0, 0))
    sd = export()
    assert len(sd.lights) == 1 and sd.lights[0].radius == 0.0


def test_huge_strength_is_clamped_to_float32(scene):
    add_camera()
    add_light("POINT", energy=3e38, exposure=32.0)
    sd = export()
    assert len(sd.lights) == 1
    assert all(np.isfinite(np.float32(x)) for x in sd.lights[0].emission)
    assert any("clamped" in w for w in sd.warnings)


def test_spot_extreme_angles(scene):
    add_camera()
    add_light("SPOT", spot_size=math.radians(1), spot_blend=0.0, name="Narrow")
    add_light("SPOT", spot_size=math.pi, spot_blend=1.0, name="Wide")
    sd = export()
    halves = sorted(light.spot_half_angle for light in sd.lights)
    assert halves == pytest.approx([math.radians(0.5), math.pi / 2], rel=1e-5)


def test_missing_camera(scene):
    add_cube()
    with pytest.raises(ExportError, match="camera"):
        export()


def test_camera_degenerate_lens_and_clip(scene):
    cam = add_camera(type="ORTHO")
    cam.data.ortho_scale = 0.001  # the RNA minimum
    cam.data.clip_start, cam.data.clip_end = 5.0, 1.0
    c = export().camera
    assert c.half_width > 0 and c.half_height > 0 and c.clip_end >= c.clip_start


def test_world_nan_strength(scene):
    add_camera()
    black_world(color=(1, 1, 1), strength=float("nan"))
    sd = export()
    assert sd.world == (0.0, 0.0, 0.0)


def test_empty_scene_with_camera(scene):
    add_camera()
    sd = export()
    assert sd.meshes == [] and sd.lights == [] and sd.world == (0, 0, 0)


def test_invalid_resolution(scene):
    add_camera()
    with pytest.raises(ExportError):
        export(0, 10)


def test_unsupported_object_types_warn_once(scene):
    add_camera()
    for k in range(2):
        pc = bpy.data.pointclouds.new(f"PC{k}")
        scene.collection.objects.link(bpy.data.objects.new(f"PC{k}", pc))
    sd = export()
    assert sum("Pointcloud" in w for w in sd.warnings) == 1


# ---- Non-finite camera: a clear ExportError instead of a silently black image -------------------

@pytest.mark.parametrize("kind,attr,value,needle", [
    ("PERSP", "lens", NAN, "focal length = nan"),
    ("PERSP", "sensor_width", NAN, "sensor width = nan"),
    ("PERSP", "clip_start", NAN, "clip start = nan"),
    ("PERSP", "clip_end", NAN, "clip end = nan"),
    ("PERSP", "shift_x", NAN, "shift X = nan"),
    ("PERSP", "shift_y", -float("inf"), "shift Y = -inf"),
    ("ORTHO", "ortho_scale", NAN, "orthographic scale = nan"),
])
def test_nonfinite_camera_setting_is_an_export_error(scene, kind, attr, value, needle):
    cam = add_camera()
    cam.data.type = kind
    setattr(cam.data, attr, value)
    with pytest.raises(ExportError, match="Camera 'Camera' is not finite") as err:
        export()
    assert needle in str(err.value)


def test_nonfinite_sensor_height_only_matters_when_fitted(scene):
    cam = add_camera()
    cam.data.sensor_height = NAN
    export()  # AUTO fit uses the sensor width
    cam.data.sensor_fit = "VERTICAL"
    with pytest.raises(ExportError, match="sensor height = nan"):
        export()


@pytest.mark.parametrize("where", ["location", "rotation", "parent scale"])
def test_nonfinite_camera_transform_is_an_export_error(scene, where):
    cam = add_camera()
    if where == "location":
        cam.location = (0.0, NAN, 10.0)
    elif where == "rotation":
        cam.rotation_euler = (NAN, 0.0, 0.0)  # RNA turns an Inf angle into FLT_MAX
    else:
        parent = bpy.data.objects.new("Rig", None)
        scene.collection.objects.link(parent)
        parent.scale = (1.0, NAN, 1.0)
        cam.parent = parent
    with pytest.raises(ExportError, match=r"Camera 'Camera' is not finite: transform"):
        export()


def test_zero_scale_camera_is_an_export_error(scene):
    cam = add_camera()
    cam.scale = (1.0, 0.0, 1.0)
    with pytest.raises(ExportError, match="zero scale"):
        export()


def test_camera_overflowing_float32_is_an_export_error(scene):
    # RNA clamps an Inf sensor to FLT_MAX: finite, but with the shortest lens and a shift the
    # image plane no longer fits the core's float32.
    cam = add_camera()
    cam.data.sensor_width = float("inf")
    cam.data.lens = 1.0
    cam.data.shift_x = 2.0
    with pytest.raises(ExportError, match="too large"):
        export()
    cam.data.shift_x = 0.0
    export()  # FLT_MAX / 2 still fits


def _lit_plane(scene, tmp_path):
    black_world()
    add_plane(material=diffuse_material())
    add_light(kind="SUN", energy=1.0)
    cam = add_camera(location=(0, 0, 1), ortho_scale=0.05)
    path = tmp_path / "img.exr"
    setup_render(scene, 8, 8, samples=4, path=path)
    return cam, path


@requires_native
def test_nonfinite_camera_render_reports_error_and_finite_pixels(scene, tmp_path):
    cam, path = _lit_plane(scene, tmp_path)
    cam.data.ortho_scale = NAN
    with pytest.raises(RuntimeError, match=r"RESTIR: Camera 'Camera' is not finite: "
                                           r"orthographic scale = nan"):
        bpy.ops.render.render(write_still=True)
    assert not path.exists()  # nothing written
    saved = tmp_path / "result.exr"
    bpy.data.images["Render Result"].save_render(str(saved), scene=scene)
    px = read_exr(saved)["RGBA"]
    assert px.shape == (8, 8, 4) and np.isfinite(px).all()


@requires_native
def test_nonfinite_object_render_warns_and_skips(scene, tmp_path, capfd):
    _, path = _lit_plane(scene, tmp_path)
    add_cube("Blocker", location=(0, 0, 0.5))
    bpy.data.objects["Blocker"].scale = (NAN, 1, 1)
    bpy.ops.render.render(write_still=True)
    px = read_exr(path)["RGBA"]
    assert np.isfinite(px).all()
    assert px[..., 0].mean() == pytest.approx(1 / math.pi, rel=0.02)  # the blocker is gone
    out = capfd.readouterr()
    assert "Object 'Blocker': non-finite transform (NaN/Inf), skipped" in out.out + out.err


@requires_native
def test_nonfinite_vertices_render_warns_and_drops_faces(scene, tmp_path, capfd):
    _, path = _lit_plane(scene, tmp_path)
    # Both triangles use the NaN vertex; without the drop they would shadow the plane's centre.
    add_mesh("Shade", [(-1, -1, 0.5), (NAN, 0, 0.5), (1, -1, 0.5), (1, 1, 0.5)],
             [(0, 1, 2), (1, 2, 3)])
    bpy.ops.render.render(write_still=True)
    px = read_exr(path)["RGBA"]
    assert np.isfinite(px).all()
    assert px[..., 0].mean() == pytest.approx(1 / math.pi, rel=0.02)
    out = capfd.readouterr()
    assert "Mesh 'Shade': 2 triangles with non-finite (NaN/Inf) vertex positions dropped" in \
        out.out + out.err
