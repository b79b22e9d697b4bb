# Image textures on surfaces (docs/textures.md): what the exporter reads, and the rendered images.
"""The comparisons with Cycles themselves (Reference mode and ReSTIR mode, the statistical
harness) run in test_vs_cycles.py, which renders every scene of tests.scenes, the texture scenes
(tests/scenes/textures.py) included, and lists them in RESTIR_MODE. Here:

- the export of the texture scenes: slots, UV maps, channels, colour handling, one texel array per
  image, packed and external files, the missing-image warning, texture memory in the report;
- the rendered images (the same cached renders as test_vs_cycles when both run): finite and
  bounded, the missing image exactly magenta where Cycles' is, the clipped border exactly black
  where Cycles' is.
"""

import numpy as np
import pytest

import bpy
import restir_addon
from restir_addon import native
from restir_addon.export import export_scene
from tests.render.test_vs_cycles import SCENE_INFO, _cycles_stack, _restir_stack
from tests.scenes import SCENES
from tests.scenes.textures import checker_rgba


def _export(name, **restir):
    sc = SCENES[name]()
    for k, v in restir.items():
        setattr(sc.restir, k, v)
    return export_scene(bpy.context.evaluated_depsgraph_get(), 64, 48)


@pytest.fixture(scope="module", autouse=True)
def _registered():
    restir_addon.register()
    yield
    restir_addon.unregister()


def test_export_reads_every_textured_input():
    sd = _export("tex_surfaces")
    mats = {m.name: m for m in sd.materials}
    g = mats["Ground"].base_color_tex
    assert g is not None and g.interpolation == "CLOSEST" and g.extension == "REPEAT"
    assert g.uv_map == pytest.approx((3.0, 0.0, 0.0, 0.0, 3.0, 0.0))  # Mapping scale 3
    # The external 8-bit sRGB PNG, byte for byte (rows bottom to top, as written).
    assert g.texture.srgb and g.texture.texels.dtype == np.uint8
    assert np.array_equal(g.texture.texels, checker_rgba().reshape(-1))
    a = mats["BallA"]
    assert a.base_color_tex.interpolation == "LINEAR" and a.base_color_tex.texture.srgb
    assert a.roughness_tex is not None and not a.roughness_tex.texture.srgb  # packed, Non-Color
    assert a.roughness_tex.channel == -1
    assert bpy.data.images["rough.png"].packed_file is not None
    b = mats["BallB"]
    assert b.base_color_tex.interpolation == "CUBIC"
    # Separate Color: G -> roughness, B -> metallic, one texel array for both.
    assert (b.roughness_tex.channel, b.metallic_tex.channel) == (1, 2)
    assert b.roughness_tex.texture is b.metallic_tex.texture
    # The same gradient image on two materials is read once.
    assert a.base_color_tex.texture is b.base_color_tex.texture
    # Missing file: Cycles' magenta, no slot, one warning naming the image.
    m = mats["Missing"]
    assert m.base_color_tex is None and m.base_color == (1.0, 0.0, 1.0)
    texts = list(sd.warnings)
    assert any("'missing' not found" in w and "magenta" in w for w in texts), texts
    assert len(texts) == 1, texts


def test_texture_memory_is_reported():
    sd = _export("tex_surfaces")
    _, report = native.build_native_scene(sd)
    images = native.unique_textures(sd.materials)
    assert report["textures"] == len(images) == 4
    # 8-bit RGBA: the 8x8 checker and three 16x4 gradients, 4 bytes per texel.
    assert report["texture_bytes"] == sum(t.nbytes for t in images) == (8 * 8 + 3 * 16 * 4) * 4


def test_textures_off_use_the_socket_values_silently():
    sd = _export("tex_surfaces", enable_textures=False)
    for m in sd.materials:
        assert m.base_color_tex is None and m.roughness_tex is None and m.metallic_tex is None
    assert not any("magenta" in w for w in sd.warnings)


def test_clip_and_extend_are_exported():
    sd = _export("tex_clip_extend")
    mats = {m.name: m for m in sd.materials}
    for name, ext in (("Clip", "CLIP"), ("Extend", "EXTEND")):
        slot = mats[name].base_color_tex
        assert slot.extension == ext
        assert slot.uv_map == pytest.approx((2.0, 0.0, -0.5, 0.0, 2.0, -0.5))
    assert not list(sd.warnings)


def test_emission_textures_are_exported_with_the_strength_as_their_scale():
    sd = _export("tex_emission")
    mats = {m.name: m for m in sd.materials}
    panel, ball, strip = mats["Panel"], mats["Ball"], mats["MixHDR"]
    # Emission shader: Color textured (Closest, Mapping scale 2), the strength is the scale.
    assert panel.kind == "EMISSION" and panel.emission == pytest.approx((4.0, 4.0, 4.0))
    assert panel.emission_tex.interpolation == "CLOSEST" and panel.emission_tex.texture.srgb
    assert panel.emission_tex.uv_map == pytest.approx((2.0, 0.0, 0.0, 0.0, 2.0, 0.0))
    # Principled Emission Color textured: its BSDF stays, the strength scales the texture.
    assert ball.kind == "PRINCIPLED" and ball.emission == pytest.approx((3.0, 3.0, 3.0))
    assert ball.emission_tex is not None and ball.base_color_tex is None
    # Mix(Diffuse, Emission) at Fac 0.6: the emission weight 0.6 x strength 6, the diffuse 0.4.
    assert strip.kind == "DIFFUSE" and strip.emission == pytest.approx((3.6, 3.6, 3.6))
    assert not strip.emission_tex.texture.srgb and strip.emission_tex.extension == "REPEAT"
    assert strip.base_color == pytest.approx((0.32, 0.32, 0.32))
    assert not list(sd.warnings)
    _, report = native.build_native_scene(sd)
    assert report["textures"] == 3
    assert report["emissive_triangles"] == 2 + 2 + 32 * 16 * 2 - 2 * 32  # quads + the UV sphere


def test_emission_texture_edge_cases_in_the_exporter():
    from restir_addon.export.material import convert_material
    from restir_addon.utils import Warnings
    SCENES["tex_emission"]()
    img = bpy.data.images["checker.png"]

    def material(strength, second_emission=None):
        m = bpy.data.materials.new("E")
        nt = m.node_tree
        nt.nodes.clear()
        out = nt.nodes.new("ShaderNodeOutputMaterial")
        em = nt.nodes.new("ShaderNodeEmission")
        em.inputs["Strength"].default_value = strength
        tex = nt.nodes.new("ShaderNodeTexImage")
        tex.image = img
        nt.links.new(tex.outputs["Color"], em.inputs["Color"])
        if second_emission is None:
            nt.links.new(em.outputs[0], out.inputs["Surface"])
        else:
            e2 = nt.nodes.new("ShaderNodeEmission")
            e2.inputs["Color"].default_value = (*second_emission, 1.0)
            add = nt.nodes.new("ShaderNodeAddShader")
            nt.links.new(em.outputs[0], add.inputs[0])
            nt.links.new(e2.outputs[0], add.inputs[1])
            nt.links.new(add.outputs[0], out.inputs["Surface"])
        return m

    w = Warnings()
    dark = convert_material(material(0.0), w)
    assert dark.emission == (0.0, 0.0, 0.0) and dark.emission_tex is None  # strength 0: not an emitter
    both = convert_material(material(2.0, second_emission=(1.0, 1.0, 1.0)), w)
    assert both.emission_tex is not None and both.emission == pytest.approx((2.0, 2.0, 2.0))
    assert any("textured emission with another emission" in x for x in w), list(w)
    # Textures off: the socket value, no texture, no warning.
    sd = _export("tex_emission", enable_textures=False)
    assert all(m.emission_tex is None for m in sd.materials)


def _stacks(name, cycles_cache, tmp_path):
    rs, _ = _restir_stack(name, SCENE_INFO[name].spp, tmp_path)
    cs = _cycles_stack(cycles_cache, name, SCENE_INFO[name].spp)
    return rs[..., :3], cs[..., :3]


def test_missing_image_renders_magenta_where_cycles_does(cycles_cache, tmp_path):
    rs, cs = _stacks("tex_surfaces", cycles_cache, tmp_path)
    assert np.isfinite(rs).all() and rs.min() >= 0.0 and rs.max() < 1e3
    r, c = rs.mean(axis=0), cs.mean(axis=0)
    # Magenta diffuse reflects no green: the box's pixels are exactly G = 0 in Cycles.
    box = (c[..., 1] == 0.0) & (c[..., 0] > 0.02) & (c[..., 2] > 0.02)
    # Inner pixels only (the 4 neighbours too): at the box's edge the pixel filter of either
    # renderer may or may not have reached the ground in 8 renders.
    box = box & np.roll(box, 1, 0) & np.roll(box, -1, 0) & np.roll(box, 1, 1) & np.roll(box, -1, 1)
    assert box.sum() >= 4, "the magenta box is not in the Cycles image"
    assert np.all(r[box, 1] == 0.0)
    assert np.all(r[box, 0] > 0.0) and np.all(r[box, 2] > 0.0)
    # ... and equal red and blue (1, 0, 1), up to the noise of the mean.
    ratio = r[box, 0].sum() / r[box, 2].sum()
    assert abs(ratio - 1.0) < 1e-5


def test_clipped_border_is_black_where_cycles_is(cycles_cache, tmp_path):
    rs, cs = _stacks("tex_clip_extend", cycles_cache, tmp_path)
    assert np.isfinite(rs).all() and rs.min() >= 0.0 and rs.max() < 1e3
    r_black = (rs.max(axis=(0, 3)) == 0.0)
    c_black = (cs.max(axis=(0, 3)) == 0.0)
    # The sky and the Clip wall's border are exactly black in both; pixels straddling the edge of
    # the border may differ (their filter footprint covers both).
    lit = ~c_black
    assert c_black.sum() > 100 and lit.sum() > 100
    agree = (r_black == c_black).mean()
    assert agree > 0.97, f"black masks agree on {agree:.3f} of the pixels"
