# World Environment Texture export (docs/environment.md): the image's pixels, its colour space,
# the projection/interpolation, the Mapping rotation, and a warning with the value used for what
# is not supported. The renders against Cycles are in tests/render (world_env_* scenes).
import math
import os

import bpy
import numpy as np
import pytest
from mathutils import Euler

from restir_addon.export.world import export_world_data
from restir_addon.utils import Warnings
from restir_test_helpers import add_camera, export

import sys
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))
from tests.scenes.common import set_world_environment, synthetic_hdri, write_exr  # noqa: E402


@pytest.fixture
def exr_image(tmp_path):
    path = str(tmp_path / "sky.exr")
    rgb = synthetic_hdri(16, 8, sun_value=50.0)
    write_exr(path, rgb)
    img = bpy.data.images.load(path, check_existing=False)
    img.colorspace_settings.name = "Linear Rec.709"
    return img, rgb


def _png_image(tmp_path, name="ball.png", values=(0.5, 0.25, 1.0)):
    img = bpy.data.images.new("tmp", 4, 2, alpha=False)
    px = np.ones((2, 4, 4), np.float32)
    px[..., :3] = values
    img.pixels.foreach_set(px.ravel())
    path = str(tmp_path / name)
    img.filepath_raw = path
    img.file_format = "PNG"
    img.save()
    bpy.data.images.remove(img)
    out = bpy.data.images.load(path, check_existing=False)
    out.colorspace_settings.name = "sRGB"
    return out


def _export(world):
    warn = Warnings()
    radiance, wm = export_world_data(world, warn)
    return radiance, wm, warn


def test_equirectangular_exr_is_exported_as_linear_pixels(scene, exr_image):
    img, rgb = exr_image
    w = set_world_environment(scene, img, strength=1.5)
    radiance, wm, warn = _export(w)
    assert not warn, warn.messages
    assert radiance == pytest.approx((1.5, 1.5, 1.5))
    assert wm.projection == "EQUIRECTANGULAR" and wm.interpolation == "LINEAR" and wm.transfer == "LINEAR"
    assert wm.pixels.dtype == np.float32 and wm.pixels.flags.c_contiguous
    assert wm.pixels.shape[:2] == (8, 16)
    # Row 0 = bottom, as the core expects (the EXR stores the top row first).
    assert np.allclose(wm.pixels[..., :3], rgb, rtol=1e-6)
    assert np.array_equal(wm.rotation, np.eye(3, dtype=np.float32))


def test_scene_export_carries_the_map_and_the_core_builds_it(scene, exr_image):
    from restir_addon.native import build_native_scene
    img, _ = exr_image
    add_camera()
    set_world_environment(scene, img, strength=2.0)
    sd = export()
    assert sd.world == pytest.approx((2.0, 2.0, 2.0)) and sd.world_map is not None
    s, rep = build_native_scene(sd)
    assert rep["world_light"] and rep["world_map_bytes"] > 16 * 8 * 12
    assert s.world_map_info["width"] == 16


@pytest.mark.parametrize("vector_type", ["POINT", "VECTOR", "TEXTURE", "NORMAL"])
def test_mapping_rotation_becomes_the_map_rotation(scene, exr_image, vector_type):
    img, _ = exr_image
    rot = (math.radians(10.0), math.radians(-25.0), math.radians(40.0))
    w = set_world_environment(scene, img, rotation=rot, mapping_type=vector_type)
    _, wm, warn = _export(w)
    assert not warn, warn.messages
    r = np.array(Euler(rot, "XYZ").to_matrix())
    expected = r.T if vector_type == "TEXTURE" else r
    assert np.allclose(wm.rotation, expected, atol=1e-6)


def test_unsupported_mapping_parts_are_warned_with_the_value_used(scene, exr_image):
    img, _ = exr_image
    w = set_world_environment(scene, img, rotation=(0.0, 0.0, 0.5))
    mp = next(n for n in w.node_tree.nodes if n.bl_idname == "ShaderNodeMapping")
    mp.inputs["Location"].default_value = (1.0, 0.0, 0.0)
    mp.inputs["Scale"].default_value = (1.0, 2.0, 1.0)
    _, wm, warn = _export(w)
    text = " ".join(warn.messages)
    assert "location" in text and "ignored" in text
    assert "non-uniform Mapping scale" in text and "sign only" in text
    assert np.allclose(wm.rotation, np.array(Euler((0, 0, 0.5), "XYZ").to_matrix()), atol=1e-6)


def test_interpolation_and_projection(scene, exr_image):
    img, _ = exr_image
    w = set_world_environment(scene, img, projection="MIRROR_BALL", interpolation="Closest")
    _, wm, warn = _export(w)
    assert (wm.projection, wm.interpolation) == ("MIRROR_BALL", "CLOSEST") and not warn
    w = set_world_environment(scene, img, interpolation="Cubic")
    _, wm, warn = _export(w)
    assert wm.interpolation == "LINEAR" and "Cubic not supported (linear used)" in warn.messages[0]


def test_byte_srgb_image_gets_the_srgb_transfer(scene, tmp_path):
    img = _png_image(tmp_path)
    w = set_world_environment(scene, img)
    _, wm, warn = _export(w)
    assert wm.transfer == "SRGB" and not warn
    # Blender hands the 8-bit values as they are stored; the core applies the curve.
    assert wm.pixels[0, 0, 0] == pytest.approx(128 / 255, abs=1e-6)
    img.colorspace_settings.name = "Non-Color"
    _, wm, warn = _export(w)
    assert wm.transfer == "LINEAR" and not warn


def test_other_colour_spaces_are_warned(scene, tmp_path):
    img = _png_image(tmp_path, "f.png")
    img.colorspace_settings.name = "Filmic sRGB"
    _, wm, warn = _export(set_world_environment(scene, img))
    assert wm.transfer == "SRGB" and "'Filmic sRGB' not converted (read as sRGB)" in warn.messages[0]


def test_float_images_are_scene_linear_in_any_colour_space(scene, tmp_path):
    """Blender converts a float image to scene linear when it loads it: an EXR of 0.5 tagged
    sRGB reads 0.214 (Cycles renders 0.214 too, docs/environment.md), so the core must not apply
    the curve again."""
    path = str(tmp_path / "half.exr")
    write_exr(path, np.full((4, 8, 3), 0.5, np.float32))
    img = bpy.data.images.load(path, check_existing=False)
    w = set_world_environment(scene, img)
    for cs, expected in (("Linear Rec.709", 0.5), ("sRGB", ((0.5 + 0.055) / 1.055) ** 2.4)):
        img.colorspace_settings.name = cs
        _, wm, warn = _export(w)
        assert wm.transfer == "LINEAR" and not warn, (cs, warn.messages)
        assert wm.pixels[0, 0, 0] == pytest.approx(expected, rel=1e-3), cs


def test_missing_image_is_magenta_like_cycles(scene, tmp_path):
    w = set_world_environment(scene, None, strength=0.5)
    radiance, wm, warn = _export(w)
    assert wm is None and radiance == pytest.approx((0.5, 0.0, 0.5))
    assert "without an image (magenta" in warn.messages[0]
    img = bpy.data.images.new("Missing", 4, 4)
    img.source = "FILE"
    img.filepath = str(tmp_path / "does_not_exist.exr")
    radiance, wm, warn = _export(set_world_environment(scene, img, strength=2.0))
    assert wm is None and radiance == pytest.approx((2.0, 0.0, 2.0))
    assert "could not be loaded (magenta" in warn.messages[0]


def test_zero_strength_drops_the_map(scene, exr_image):
    img, _ = exr_image
    radiance, wm, _ = _export(set_world_environment(scene, img, strength=0.0))
    assert radiance == (0.0, 0.0, 0.0) and wm is None


def test_render_shows_the_map_in_the_background(scene, exr_image, tmp_path):
    """F12 through the engine (nothing but the sky in view): the pixels are the map's."""
    from restir_test_helpers import read_exr, setup_render
    img, rgb = exr_image
    add_camera(location=(0, 0, 0), rotation=(math.radians(90), 0, math.radians(-90)))  # looks along +X
    set_world_environment(scene, img, strength=1.0)
    setup_render(scene, width=8, height=8, samples=4, path=tmp_path / "bg.exr")
    scene.restir.render_mode = "REFERENCE"
    bpy.ops.render.render(write_still=True)
    out = read_exr(tmp_path / "bg.exr")
    px = next(v for k, v in out.items() if v.ndim == 3)
    assert np.isfinite(px).all()
    # +X is image u = 0.5 at the horizon (v = 0.5): texel column 8, rows 3/4 (bilinear mix).
    centre = px[3:5, 3:5, :3].mean(axis=(0, 1))
    expected = rgb[3:5, 7:9].mean(axis=(0, 1))
    assert centre == pytest.approx(expected, rel=0.15)


def test_memory_estimate_counts_the_world_map(scene, exr_image):
    from restir_addon.export.memory import estimate_scene
    img, _ = exr_image
    add_camera()
    set_world_environment(scene, img)
    est = estimate_scene(export())
    assert est.parts.get("world map") == 16 * 8 * 20


def _split_world(camera_shader="ShaderNodeBackground", fac_output="Is Camera Ray"):
    from restir_addon.export.world import export_world_split
    w = bpy.data.worlds.new("Split")
    nt = w.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputWorld")
    light_bg = nt.nodes.new("ShaderNodeBackground")
    light_bg.inputs["Color"].default_value = (0.2, 0.3, 0.4, 1.0)
    light_bg.inputs["Strength"].default_value = 2.0
    cam = nt.nodes.new(camera_shader)
    if camera_shader == "ShaderNodeBackground":
        cam.inputs["Color"].default_value = (1.0, 0.5, 0.25, 1.0)
        cam.inputs["Strength"].default_value = 0.5
    lp = nt.nodes.new("ShaderNodeLightPath")
    mix = nt.nodes.new("ShaderNodeMixShader")
    nt.links.new(lp.outputs[fac_output], mix.inputs[0])
    nt.links.new(light_bg.outputs[0], mix.inputs[1])
    nt.links.new(cam.outputs[0], mix.inputs[2])
    nt.links.new(mix.outputs[0], out.inputs["Surface"])
    warn = Warnings()
    return export_world_split(w, warn), list(warn)


def test_is_camera_ray_split_gives_the_camera_its_own_world():
    (radiance, wm, camera), warnings = _split_world()
    assert radiance == pytest.approx((0.4, 0.6, 0.8)) and wm is None
    assert camera is not None and camera[0] == pytest.approx((0.5, 0.25, 0.125)) and camera[1] is None
    assert not warnings


def test_other_mix_factors_and_camera_shaders_are_not_a_split():
    (radiance, _, camera), warnings = _split_world(fac_output="Is Shadow Ray")
    assert camera is None  # not the camera-ray split: the Mix Shader itself is unsupported
    assert any("Mix Shader not supported" in w for w in warnings)
    (radiance, _, camera), warnings = _split_world(camera_shader="ShaderNodeBsdfTransparent")
    assert radiance == pytest.approx((0.4, 0.6, 0.8))
    assert camera is not None and any("Transparent BSDF not supported" in w for w in warnings)
