# Bad input (reliability.md §1.6): never an exception from the exporter except for a missing
# camera; lights that contribute nothing are skipped, with a warning when it is not obvious.
import math

import bpy
import numpy as np
import pytest

from restir_addon.export import ExportError
from restir_test_helpers import add_camera, add_cube, add_light, black_world, export


def test_nan_and_inf_vertices_pass_through(scene):
    add_camera()
    ob = add_cube()
    co = np.zeros(len(ob.data.vertices) * 3, np.float32)
    ob.data.vertices.foreach_get("co", co)
    co[0], co[4], co[8] = np.nan, np.inf, 1e30
    ob.data.vertices.foreach_set("co", co)
    ob.data.update()
    sd = export()
    # The core filters non-finite triangles (and counts them); the exporter must not.
    p = sd.meshes[0].positions
    assert np.isnan(p[0, 0]) and np.isinf(p[1, 1]) and p.shape == (8, 3)


def test_all_vertices_nan(scene):
    add_camera()
    ob = add_cube()
    ob.data.vertices.foreach_set("co", np.full(24, np.nan, np.float32))
    ob.data.update()
    sd = export()
    assert sd.meshes[0].num_triangles == 12 and np.isnan(sd.meshes[0].positions).all()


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
