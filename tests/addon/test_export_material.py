# Material and world node-tree extraction, including the warned fallbacks.
import dataclasses

import bpy
import pytest

from restir_addon.export.material import convert_material
from restir_addon.export.world import export_world
from restir_addon.utils import Warnings
from restir_test_helpers import add_camera, add_cube, black_world, export


def _principled_material(name="P"):
    m = bpy.data.materials.new(name)
    return m, m.node_tree.nodes["Principled BSDF"]


def _convert(m):
    w = Warnings()
    return convert_material(m, w), w


def test_principled_values():
    m, p = _principled_material()
    p.inputs["Base Color"].default_value = (0.2, 0.4, 0.6, 1)
    p.inputs["Metallic"].default_value = 0.7
    p.inputs["Roughness"].default_value = 0.3
    p.inputs["IOR"].default_value = 1.33
    p.inputs["Specular IOR Level"].default_value = 0.8
    p.inputs["Specular Tint"].default_value = (1, 0.5, 0.25, 1)
    p.inputs["Emission Color"].default_value = (1, 0.5, 0, 1)
    p.inputs["Emission Strength"].default_value = 4.0
    md, w = _convert(m)
    assert md.kind == "PRINCIPLED" and md.name == "P"
    assert md.base_color == pytest.approx((0.2, 0.4, 0.6))
    assert (md.metallic, md.roughness, md.ior, md.specular_ior_level) == pytest.approx(
        (0.7, 0.3, 1.33, 0.8))
    assert md.specular_tint == pytest.approx((1, 0.5, 0.25))
    assert md.emission == pytest.approx((4, 2, 0))
    assert not w


def test_principled_distribution_reaches_the_native_material():
    # GGX (Blender 2.8-3.x files) drops the energy compensation; Multiscatter GGX is the default.
    from restir_addon.native import _material, module
    rn = module()
    m, p = _principled_material("Dist")
    assert _convert(m)[0].distribution == "MULTI_GGX"
    assert _material(rn, _convert(m)[0]).microfacet == rn.MicrofacetModel.MULTI_GGX
    p.distribution = "GGX"
    md, w = _convert(m)
    assert md.distribution == "GGX" and not w
    assert _material(rn, md).microfacet == rn.MicrofacetModel.GGX


def test_default_new_material_is_principled_grey():
    md, w = _convert(bpy.data.materials.new("New"))
    assert md.kind == "PRINCIPLED"
    assert md.base_color == pytest.approx((0.8, 0.8, 0.8))
    assert md.emission == (0, 0, 0) and not w


def test_diffuse_and_emission_shaders():
    m = bpy.data.materials.new("D")
    nt = m.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    d = nt.nodes.new("ShaderNodeBsdfDiffuse")
    d.inputs["Color"].default_value = (0.1, 0.2, 0.3, 1)
    nt.links.new(d.outputs[0], out.inputs["Surface"])
    md, _ = _convert(m)
    assert md.kind == "DIFFUSE" and md.base_color == pytest.approx((0.1, 0.2, 0.3))
    e = nt.nodes.new("ShaderNodeEmission")
    e.inputs["Color"].default_value = (1, 0.5, 0.25, 1)
    e.inputs["Strength"].default_value = 2.5
    nt.links.new(e.outputs[0], out.inputs["Surface"])
    md, w = _convert(m)
    assert md.kind == "EMISSION" and md.emission == pytest.approx((2.5, 1.25, 0.625))
    assert not w


def test_reroute_and_rgb_value_nodes_are_followed():
    m, p = _principled_material()
    nt = m.node_tree
    rgb = nt.nodes.new("ShaderNodeRGB")
    rgb.outputs[0].default_value = (0.9, 0.1, 0.2, 1)
    r1 = nt.nodes.new("NodeReroute")
    r2 = nt.nodes.new("NodeReroute")
    nt.links.new(rgb.outputs[0], r1.inputs[0])
    nt.links.new(r1.outputs[0], r2.inputs[0])
    nt.links.new(r2.outputs[0], p.inputs["Base Color"])
    val = nt.nodes.new("ShaderNodeValue")
    val.outputs[0].default_value = 0.9
    nt.links.new(val.outputs[0], p.inputs["Roughness"])
    # Shader through a reroute, too.
    out = nt.get_output_node("CYCLES")
    r3 = nt.nodes.new("NodeReroute")
    nt.links.new(p.outputs[0], r3.inputs[0])
    nt.links.new(r3.outputs[0], out.inputs["Surface"])
    md, w = _convert(m)
    assert md.base_color == pytest.approx((0.9, 0.1, 0.2)) and md.roughness == pytest.approx(0.9)
    assert not w


def test_group_node_is_entered():
    m = bpy.data.materials.new("G")
    nt = m.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    g = bpy.data.node_groups.new("Shader", "ShaderNodeTree")
    g.interface.new_socket("Tint", in_out="INPUT", socket_type="NodeSocketColor")
    g.interface.new_socket("Shader", in_out="OUTPUT", socket_type="NodeSocketShader")
    gi, go = g.nodes.new("NodeGroupInput"), g.nodes.new("NodeGroupOutput")
    d = g.nodes.new("ShaderNodeBsdfDiffuse")
    g.links.new(gi.outputs["Tint"], d.inputs["Color"])
    g.links.new(d.outputs[0], go.inputs["Shader"])
    gn = nt.nodes.new("ShaderNodeGroup")
    gn.node_tree = g
    gn.inputs["Tint"].default_value = (0.3, 0.6, 0.9, 1)
    nt.links.new(gn.outputs["Shader"], out.inputs["Surface"])
    md, w = _convert(m)
    assert md.kind == "DIFFUSE" and md.base_color == pytest.approx((0.3, 0.6, 0.9))
    assert not w


def test_texture_falls_back_with_one_warning():
    m, p = _principled_material("Textured")
    nt = m.node_tree
    p.inputs["Base Color"].default_value = (0.5, 0.25, 0.125, 1)
    t1 = nt.nodes.new("ShaderNodeTexNoise")
    t2 = nt.nodes.new("ShaderNodeTexChecker")
    nt.links.new(t1.outputs["Color"], p.inputs["Base Color"])
    nt.links.new(t2.outputs["Color"], p.inputs["Emission Color"])
    p.inputs["Emission Strength"].default_value = 0.0
    md, w = _convert(m)
    assert md.base_color == pytest.approx((0.5, 0.25, 0.125))  # the socket's default_value
    assert len(w) == 1
    msg = w.messages[0]
    assert "Textured" in msg and "Noise Texture" in msg and "Checker Texture" in msg


def test_one_warning_per_material_across_objects(scene):
    add_camera()
    m, p = _principled_material("Tex")
    m.node_tree.links.new(m.node_tree.nodes.new("ShaderNodeTexNoise").outputs[0],
                          p.inputs["Base Color"])
    for k in range(3):
        ob = add_cube(f"C{k}", location=(3 * k, 0, 0))
        ob.data.materials.append(m)
    sd = export()
    assert len(sd.materials) == 1
    assert sum("Tex" in w for w in sd.warnings) == 1


def test_unsupported_shader_keeps_colour():
    m = bpy.data.materials.new("Toon")
    nt = m.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    g = nt.nodes.new("ShaderNodeBsdfToon")
    g.inputs["Color"].default_value = (0.9, 0.8, 0.7, 1)
    nt.links.new(g.outputs[0], out.inputs["Surface"])
    md, w = _convert(m)
    assert md.kind == "PRINCIPLED" and md.base_color == pytest.approx((0.9, 0.8, 0.7))
    assert len(w) == 1 and "Toon" in w.messages[0]


def _single_node_material(name, idname):
    m = bpy.data.materials.new(name)
    nt = m.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    node = nt.nodes.new(idname)
    nt.links.new(node.outputs[0], out.inputs["Surface"])
    return m, node


def test_glossy_bsdf_values_reach_the_native_material():
    from restir_addon.native import _material, module
    rn = module()
    m, g = _single_node_material("Glossy", "ShaderNodeBsdfGlossy")
    g.inputs["Color"].default_value = (0.9, 0.8, 0.7, 1)
    g.inputs["Roughness"].default_value = 0.3
    md, w = _convert(m)
    assert md.kind == "GLOSSY" and md.distribution == "MULTI_GGX" and not w
    assert md.base_color == pytest.approx((0.9, 0.8, 0.7)) and md.roughness == pytest.approx(0.3)
    nm = _material(rn, md)
    assert nm.kind == rn.MaterialKind.GLOSSY and nm.microfacet == rn.MicrofacetModel.MULTI_GGX
    assert nm.roughness == pytest.approx(0.3)
    g.distribution = "GGX"
    md, w = _convert(m)
    assert md.distribution == "GGX" and not w
    assert _material(rn, md).microfacet == rn.MicrofacetModel.GGX


@pytest.mark.parametrize("dist", ["BECKMANN", "ASHIKHMIN_SHIRLEY"])
def test_glossy_distributions_without_a_model_warn_and_use_ggx(dist):
    m, g = _single_node_material("G" + dist, "ShaderNodeBsdfGlossy")
    g.distribution = dist
    md, w = _convert(m)
    assert md.kind == "GLOSSY" and md.distribution == "GGX"
    assert len(w) == 1 and dist in w.messages[0] and "GGX" in w.messages[0]


def test_glossy_anisotropy_and_normal_warn():
    m, g = _single_node_material("GA", "ShaderNodeBsdfGlossy")
    g.inputs["Anisotropy"].default_value = 0.5
    md, w = _convert(m)
    assert md.kind == "GLOSSY" and len(w) == 1 and "Anisotropy" in w.messages[0]
    g.inputs["Anisotropy"].default_value = 0.0
    bump = m.node_tree.nodes.new("ShaderNodeBump")
    m.node_tree.links.new(bump.outputs[0], g.inputs["Normal"])
    md, w = _convert(m)
    assert len(w) == 1 and "Bump on the Normal not supported" in w.messages[0]


def test_diffuse_roughness_reaches_the_native_material():
    from restir_addon.native import _material, module
    rn = module()
    m, d = _single_node_material("Rough", "ShaderNodeBsdfDiffuse")
    md, w = _convert(m)
    assert md.diffuse_roughness == 0.0 and not w  # Blender's default: Lambert
    d.inputs["Roughness"].default_value = 0.7
    md, w = _convert(m)
    assert md.kind == "DIFFUSE" and md.diffuse_roughness == pytest.approx(0.7) and not w
    assert _material(rn, md).diffuse_roughness == pytest.approx(0.7)
    d.inputs["Roughness"].default_value = 5.0  # the socket allows only [0, 1]; clamp anyway
    assert 0.0 <= _convert(m)[0].diffuse_roughness <= 1.0
    p_mat, p = _principled_material("PRough")
    p.inputs["Diffuse Roughness"].default_value = 0.4
    md, w = _convert(p_mat)
    assert md.kind == "PRINCIPLED" and md.diffuse_roughness == pytest.approx(0.4) and not w


def test_mix_of_emission_and_rough_diffuse_warns():
    # The Oren-Nayar multiple-scattering term is not linear in the colour: scaling it by the
    # Mix weight is an approximation, said so (Lambert stays exact, test below).
    m = bpy.data.materials.new("MixRough")
    nt = m.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    mix = nt.nodes.new("ShaderNodeMixShader")
    mix.inputs["Fac"].default_value = 0.25
    e = nt.nodes.new("ShaderNodeEmission")
    d = nt.nodes.new("ShaderNodeBsdfDiffuse")
    d.inputs["Roughness"].default_value = 0.5
    nt.links.new(d.outputs[0], mix.inputs[1])
    nt.links.new(e.outputs[0], mix.inputs[2])
    nt.links.new(mix.outputs[0], out.inputs["Surface"])
    md, w = _convert(m)
    assert md.kind == "DIFFUSE" and len(w) == 1 and "approximated" in w.messages[0]


def test_mix_of_emission_and_diffuse():
    m = bpy.data.materials.new("Mix")
    nt = m.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    mix = nt.nodes.new("ShaderNodeMixShader")
    mix.inputs["Fac"].default_value = 0.25
    e = nt.nodes.new("ShaderNodeEmission")
    e.inputs["Strength"].default_value = 8.0
    d = nt.nodes.new("ShaderNodeBsdfDiffuse")
    d.inputs["Color"].default_value = (1, 1, 1, 1)
    nt.links.new(e.outputs[0], mix.inputs[1])
    nt.links.new(d.outputs[0], mix.inputs[2])
    nt.links.new(mix.outputs[0], out.inputs["Surface"])
    md, w = _convert(m)
    # (1 - 0.25) * emission 8 + 0.25 * diffuse(1): both parts are exact for this pair.
    assert md.kind == "DIFFUSE"
    assert md.emission == pytest.approx((6, 6, 6))
    assert md.base_color == pytest.approx((0.25, 0.25, 0.25))
    assert not w


def _diffuse_glossy_material(name, node="ShaderNodeMixShader", fac=0.3, glossy_first=False):
    m = bpy.data.materials.new(name)
    nt = m.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    mix = nt.nodes.new(node)
    d = nt.nodes.new("ShaderNodeBsdfDiffuse")
    d.inputs["Color"].default_value = (0.8, 0.2, 0.1, 1)
    d.inputs["Roughness"].default_value = 0.4
    g = nt.nodes.new("ShaderNodeBsdfGlossy")
    g.inputs["Color"].default_value = (0.9, 0.8, 0.5, 1)
    g.inputs["Roughness"].default_value = 0.25
    g.distribution = "GGX"
    slots = (mix.inputs[0], mix.inputs[1]) if node == "ShaderNodeAddShader" else (mix.inputs[1], mix.inputs[2])
    if node == "ShaderNodeMixShader":
        mix.inputs["Fac"].default_value = fac
    a, b = (g, d) if glossy_first else (d, g)
    nt.links.new(a.outputs[0], slots[0])
    nt.links.new(b.outputs[0], slots[1])
    nt.links.new(mix.outputs[0], out.inputs["Surface"])
    return m, d, g


@pytest.mark.parametrize("node, glossy_first, w_diffuse, w_glossy", [
    ("ShaderNodeMixShader", False, 0.7, 0.3),
    ("ShaderNodeMixShader", True, 0.3, 0.7),   # Glossy on input 1: it gets 1 - Fac
    ("ShaderNodeAddShader", False, 1.0, 1.0),
    ("ShaderNodeAddShader", True, 1.0, 1.0),
])
def test_mix_and_add_of_diffuse_and_glossy_are_exact(node, glossy_first, w_diffuse, w_glossy):
    from restir_addon.native import _material, module
    rn = module()
    m, _, _ = _diffuse_glossy_material(f"DG{node}{glossy_first}", node, 0.3, glossy_first)
    md, w = _convert(m)
    assert md.kind == "DIFFUSE_GLOSSY" and not w, w.messages
    assert (md.diffuse_weight, md.glossy_weight) == pytest.approx((w_diffuse, w_glossy))
    assert md.base_color == pytest.approx((0.8, 0.2, 0.1)) and md.glossy_color == pytest.approx((0.9, 0.8, 0.5))
    assert md.diffuse_roughness == pytest.approx(0.4) and md.roughness == pytest.approx(0.25)
    assert md.distribution == "GGX" and md.metallic == 0.0
    nm = _material(rn, md)
    assert nm.kind == rn.MaterialKind.DIFFUSE_GLOSSY and nm.microfacet == rn.MicrofacetModel.GGX
    assert (nm.diffuse_weight, nm.glossy_weight) == pytest.approx((w_diffuse, w_glossy))
    assert nm.glossy_color == pytest.approx((0.9, 0.8, 0.5)) and nm.base_color == pytest.approx((0.8, 0.2, 0.1))


def test_diffuse_glossy_textures_overrides_and_nesting():
    from restir_addon.export.material import MaterialOptions, apply_overrides
    m, d, g = _diffuse_glossy_material("DGTex")
    nt = m.node_tree
    img = bpy.data.images.new("DGTexImage", 4, 4)
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = img
    # The Diffuse colour textured: carried, exactly.
    nt.links.new(tex.outputs["Color"], d.inputs["Color"])
    md, w = _convert(m)
    assert md.kind == "DIFFUSE_GLOSSY" and md.base_color_tex is not None and not w, w.messages
    # The Glossy colour textured: its socket value, said so.
    nt.links.new(tex.outputs["Color"], g.inputs["Color"])
    md, w = _convert(m)
    assert md.kind == "DIFFUSE_GLOSSY" and md.glossy_color == pytest.approx((0.9, 0.8, 0.5))
    assert len(w) == 1 and "Glossy BSDF colour texture" in w.messages[0]
    # The roughness override reaches the glossy lobe.
    (o,) = apply_overrides([md], MaterialOptions(roughness=0.9))
    assert o.roughness == pytest.approx(0.9) and o.roughness_tex is None
    # Anything else than one Diffuse and one Glossy is still the dominant-input approximation.
    m2, d2, g2 = _diffuse_glossy_material("DGPrincipled", fac=0.8)
    nt2 = m2.node_tree
    p = nt2.nodes.new("ShaderNodeBsdfPrincipled")
    nt2.links.new(p.outputs[0], nt2.nodes["Mix Shader"].inputs[1])
    md, w = _convert(m2)
    assert md.kind == "GLOSSY" and len(w) == 1 and "dominant input" in w.messages[0]


def test_unconnected_surface_is_black_and_missing_material_default():
    m = bpy.data.materials.new("Empty")
    m.node_tree.nodes.remove(m.node_tree.nodes["Principled BSDF"])
    md, w = _convert(m)
    assert md.base_color == (0, 0, 0) and md.emission == (0, 0, 0) and not w
    # No material: Cycles' default surface, a Principled BSDF with the node's defaults (the same
    # values as a new material's Principled node; the image is compared with Cycles in
    # tests/render, scene mat_none_default_surface).
    md, w = _convert(None)
    fresh, _ = _convert(bpy.data.materials.new("Fresh"))
    assert md.kind == "PRINCIPLED" and not w
    def flat(m):
        out = []
        for f in dataclasses.fields(m):
            v = getattr(m, f.name)
            if f.name != "name":
                out += list(v) if isinstance(v, tuple) else [v]
        return out
    assert flat(md)[1:] == pytest.approx(flat(fresh)[1:]) and flat(md)[0] == flat(fresh)[0]
    assert (*md.base_color, md.metallic, md.roughness, md.ior, md.specular_ior_level) == \
        pytest.approx((0.8, 0.8, 0.8, 0.0, 0.5, 1.5, 0.5))


def test_unsupported_principled_features_warn():
    m, p = _principled_material("Glass")
    p.inputs["Transmission Weight"].default_value = 1.0
    p.inputs["Alpha"].default_value = 0.5  # supported (tests/addon/test_export_alpha.py)
    md, w = _convert(m)
    assert len(w) == 1 and "Transmission" in w.messages[0] and "Alpha" not in w.messages[0]
    assert md.alpha == pytest.approx(0.5)


def test_world_background():
    w = black_world(color=(0.2, 0.4, 0.6), strength=2.0)
    warn = Warnings()
    assert export_world(w, warn) == pytest.approx((0.4, 0.8, 1.2)) and not warn
    assert export_world(None, warn) == (0, 0, 0)


def test_world_texture_falls_back_with_warning():
    w = black_world(color=(0.1, 0.2, 0.3), strength=1.0)
    sky = w.node_tree.nodes.new("ShaderNodeTexSky")
    w.node_tree.links.new(sky.outputs[0], w.node_tree.nodes["Background"].inputs["Color"])
    warn = Warnings()
    assert export_world(w, warn) == pytest.approx((0.1, 0.2, 0.3))
    assert len(warn) == 1 and "Sky Texture" in warn.messages[0]


def test_scene_world_exported(scene):
    add_camera()
    black_world(color=(1, 1, 1), strength=0.5)
    assert export().world == pytest.approx((0.5, 0.5, 0.5))


def test_blackbody_table_is_blenders_colour():
    """blackbody_rgb (a table made from Blender by tools/gen_blackbody_table.py) against Blender's
    own Light.temperature_color at random temperatures, and held outside 800-12000 K as Blender does."""
    import numpy as np
    from restir_addon.export.material import blackbody_rgb
    ld = bpy.data.lights.new("bb", "POINT")
    ld.use_temperature = True
    rng = np.random.default_rng(7)
    for t in list(rng.uniform(800.0, 12000.0, 200)) + [800.0, 12000.0, 6500.0]:
        ld.temperature = float(t)
        want = np.array(ld.temperature_color)
        np.testing.assert_allclose(blackbody_rgb(t), want, rtol=0, atol=2e-3 * want.max(), err_msg=str(t))
    assert blackbody_rgb(300.0) == blackbody_rgb(800.0) and blackbody_rgb(5e4) == blackbody_rgb(12000.0)
    assert blackbody_rgb(float("nan")) == blackbody_rgb(6500.0)


def test_blackbody_node_on_emission_is_a_constant_colour():
    from restir_addon.export.material import blackbody_rgb
    m = bpy.data.materials.new("Glow")
    nt = m.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    em = nt.nodes.new("ShaderNodeEmission")
    em.inputs["Strength"].default_value = 3.0
    bb = nt.nodes.new("ShaderNodeBlackbody")
    bb.inputs["Temperature"].default_value = 1900.0
    nt.links.new(bb.outputs[0], em.inputs["Color"])
    nt.links.new(em.outputs[0], out.inputs["Surface"])
    md, w = _convert(m)
    assert md.emission == pytest.approx(tuple(3.0 * c for c in blackbody_rgb(1900.0)))
    assert not list(w)


def test_cycles_renders_the_blackbody_node_as_the_light_temperature_colour(scene, tmp_path):
    """The fact the exporter relies on, in the same process: Cycles' Blackbody node on an Emission
    shader renders exactly Light.temperature_color of that temperature."""
    import numpy as np
    from restir_test_helpers import add_mesh
    from tests.harness.cycles import render_cycles
    ld = bpy.data.lights.new("probe", "POINT")
    ld.use_temperature = True
    ld.temperature = 3300.0
    want = np.array(ld.temperature_color)
    bpy.data.lights.remove(ld)
    m = bpy.data.materials.new("BB")
    nt = m.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    em = nt.nodes.new("ShaderNodeEmission")
    bb = nt.nodes.new("ShaderNodeBlackbody")
    bb.inputs["Temperature"].default_value = 3300.0
    nt.links.new(bb.outputs[0], em.inputs["Color"])
    nt.links.new(em.outputs[0], out.inputs["Surface"])
    add_mesh("Q", [(-5, -5, 0), (5, -5, 0), (5, 5, 0), (-5, 5, 0)], [(0, 1, 2, 3)], materials=[m])
    add_camera(location=(0, 0, 3))
    scene.render.resolution_x = scene.render.resolution_y = 8
    img = render_cycles(scene, 2, 0)["Combined"][..., :3].reshape(-1, 3)
    np.testing.assert_allclose(img, np.tile(want, (64, 1)), rtol=1e-4)
