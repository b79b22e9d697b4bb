# The RTXDI sample app's scene overrides (Roughness/Metalness Override, Normal Map Scale, Enable
# Textures), applied at export (export/material.py, docs/settings.md).
import bpy
import numpy as np
import pytest

from restir_addon.export.material import MaterialOptions, apply_overrides
from restir_test_helpers import (add_camera, add_light, add_plane, black_world, diffuse_material,
                                 read_exr, requires_native, setup_render)
from restir_test_helpers import export as _export


def export():
    # Add-on property changes do not tag the depsgraph (F12 builds a fresh one; the quality
    # presets touch a built-in property for the viewport): tag the scene before exporting.
    bpy.context.scene.update_tag()
    bpy.context.view_layer.update()
    return _export()


def _principled(name="P", roughness=0.2, metallic=0.0):
    m = bpy.data.materials.new(name)
    p = m.node_tree.nodes["Principled BSDF"]
    p.inputs["Roughness"].default_value = roughness
    p.inputs["Metallic"].default_value = metallic
    return m, p


def _scene_with(*materials):
    for i, m in enumerate(materials):
        add_plane(name=f"Plane{i}", z=float(i), material=m)
    add_camera()


def _by_name(sd):
    return {m.name: m for m in sd.materials}


def test_overrides_off_by_default(scene):
    m, _ = _principled("P", roughness=0.2, metallic=0.1)
    _scene_with(m)
    md = _by_name(export())["P"]
    assert (md.roughness, md.metallic) == pytest.approx((0.2, 0.1))


def test_roughness_and_metalness_override_principled_only(scene):
    m, _ = _principled("P", roughness=0.2, metallic=0.1)
    _scene_with(m, diffuse_material(name="D"))
    s = scene.restir
    s.use_roughness_override, s.roughness_override = True, 0.9
    s.use_metalness_override, s.metalness_override = True, 1.0
    mats = _by_name(export())
    assert (mats["P"].roughness, mats["P"].metallic) == pytest.approx((0.9, 1.0))
    # A Diffuse BSDF has no roughness/metallic inputs: unchanged (Lambert).
    assert mats["D"].kind == "DIFFUSE" and mats["D"].metallic == 0.0
    s.use_roughness_override = False
    mats = _by_name(export())
    assert (mats["P"].roughness, mats["P"].metallic) == pytest.approx((0.2, 1.0))


def test_apply_overrides_copies():
    # Cached conversions (the viewport's export cache) must never be mutated.
    from restir_addon.export.data import MaterialData
    a = MaterialData(name="a", roughness=0.3)
    out = apply_overrides([a], MaterialOptions(roughness=0.7))
    assert out[0].roughness == 0.7 and a.roughness == 0.3 and out[0] is not a


def _textured(name):
    m, p = _principled(name)
    m.node_tree.links.new(m.node_tree.nodes.new("ShaderNodeTexNoise").outputs[0],
                          p.inputs["Base Color"])
    p.inputs["Base Color"].default_value = (0.1, 0.2, 0.3, 1)
    return m


def test_enable_textures_off_uses_socket_values_silently(scene):
    _scene_with(_textured("Tex"))
    sd = export()
    assert any("Noise Texture" in w for w in sd.warnings)
    color_on = _by_name(sd)["Tex"].base_color
    scene.restir.enable_textures = False
    sd = export()
    assert not any("Tex" in w for w in sd.warnings), list(sd.warnings)
    # Same value either way (procedural textures are not evaluated): the socket's own colour.
    assert _by_name(sd)["Tex"].base_color == pytest.approx(color_on)
    assert color_on == pytest.approx((0.1, 0.2, 0.3))


def test_enable_textures_off_still_warns_about_other_nodes(scene):
    m, p = _principled("F")
    m.node_tree.links.new(m.node_tree.nodes.new("ShaderNodeFresnel").outputs[0],
                          p.inputs["Roughness"])
    _scene_with(m)
    scene.restir.enable_textures = False
    assert any("Fresnel" in w for w in export().warnings)


def test_normal_map_scale_zero_declares_normal_maps_off(scene):
    # A Bump node (not supported) is warned about, unless Normal Map Scale declares maps off.
    m, p = _principled("N")
    bump = m.node_tree.nodes.new("ShaderNodeBump")
    m.node_tree.links.new(bump.outputs[0], p.inputs["Normal"])
    _scene_with(m)
    assert any("Bump on the Normal not supported" in w for w in export().warnings)
    scene.restir.normal_map_scale = 0.0
    scene.update_tag()
    assert not any("Bump" in w for w in export().warnings)


@requires_native
def test_metalness_override_changes_the_render(scene, tmp_path):
    # A rough white dielectric under a sun vs the same forced to metal: the exported override
    # reaches the core (metal has no diffuse lobe: darker at this head-on view and 45 deg sun).
    black_world()
    m, p = _principled("P", roughness=0.5, metallic=0.0)
    p.inputs["Base Color"].default_value = (1, 1, 1, 1)
    add_plane(material=m)
    add_light(kind="SUN", energy=3.0, rotation=(0.8, 0, 0))
    add_camera(location=(0, 0, 1), ortho_scale=0.05)
    path = tmp_path / "m.exr"
    setup_render(scene, 8, 8, samples=16, path=path)
    scene.restir.render_mode = "REFERENCE"
    bpy.ops.render.render(write_still=True)
    dielectric = read_exr(path)["RGBA"][..., :3].mean()
    scene.restir.use_metalness_override, scene.restir.metalness_override = True, 1.0
    bpy.ops.render.render(write_still=True)
    metal = read_exr(path)["RGBA"][..., :3].mean()
    assert np.isfinite([dielectric, metal]).all()
    assert metal < 0.8 * dielectric, (dielectric, metal)
