# The light passes from Blender (docs/passes.md): every pass the View Layer panel offers, written to
# a multilayer EXR under Cycles' names, recombines to Combined the way Cycles documents it.
import bpy
import numpy as np
import pytest

from restir_addon import engine as engine_mod
from restir_test_helpers import (add_camera, add_cube, add_light, add_plane, black_world, read_exr,
                                 requires_native, setup_render)

pytestmark = requires_native

LIGHT = ["Diffuse Direct", "Diffuse Color", "Glossy Direct", "Glossy Color", "Emission", "Environment",
         "Shadow"]


def _principled(name, color, roughness, metallic):
    m = bpy.data.materials.new(name)
    b = m.node_tree.nodes["Principled BSDF"]
    b.inputs["Base Color"].default_value = (*color, 1.0)
    b.inputs["Roughness"].default_value = roughness
    b.inputs["Metallic"].default_value = metallic
    return m


def _emission(name, color, strength):
    m = bpy.data.materials.new(name)
    nt = m.node_tree
    nt.nodes.clear()
    e = nt.nodes.new("ShaderNodeEmission")
    e.inputs["Color"].default_value = (*color, 1.0)
    e.inputs["Strength"].default_value = strength
    nt.links.new(e.outputs[0], nt.nodes.new("ShaderNodeOutputMaterial").inputs["Surface"])
    return m


def _scene(scene, tmp_path, mode, exposure=0.0):
    """A glossy floor, a diffuse cube, an emissive cube, a visible area lamp, a point light and a
    blue sky seen above the horizon."""
    black_world(color=(0.2, 0.3, 0.6), strength=0.5)
    add_plane(size=12.0, material=_principled("Floor", (0.7, 0.45, 0.25), 0.3, 0.4))
    cube = add_cube(location=(-0.8, 0.6, 0.5))
    cube.scale = (0.5, 0.5, 0.5)
    cube.data.materials.append(_principled("Box", (0.2, 0.5, 0.8), 0.5, 0.0))
    glow = add_cube("Glow", location=(1.2, 0.2, 0.15))
    glow.scale = (0.15, 0.15, 0.15)
    glow.data.materials.append(_emission("Glow", (1.0, 0.6, 0.2), 6.0))
    add_light("AREA", energy=60.0, location=(0.8, 1.8, 1.6), rotation=(0.9, 0, 0), size=0.5)
    add_light("POINT", energy=150.0, location=(-1.5, -1.0, 2.0), shadow_soft_size=0.05)
    add_camera(location=(0, -5.0, 1.4), rotation=(1.45, 0, 0))
    path = tmp_path / "passes.exr"
    setup_render(scene, 48, 32, samples=16, path=path, fmt="MULTILAYER")
    scene.restir.render_mode = mode
    scene.restir.frames = 8
    scene.view_settings.exposure = 0.0
    scene.view_settings.view_transform = "Standard"
    vl = scene.view_layers[0]
    for toggle, _ in engine_mod.LIGHT_PASSES.values():
        setattr(vl, toggle, True)
    return path, vl


def _passes(path, vl):
    ch = read_exr(path)
    p = vl.name + "."
    out = {"Combined": ch[p + "Combined"]}
    for name in LIGHT:
        out[name] = ch[p + name]
        assert out[name].shape == (32, 48, 3), name
    for k, v in out.items():
        assert np.isfinite(v).all(), k
    return out


@pytest.mark.parametrize("mode", ["RESTIR", "REFERENCE"])
def test_light_passes_recombine_to_combined(scene, tmp_path, mode):
    path, vl = _scene(scene, tmp_path, mode)
    bpy.ops.render.render(write_still=True)
    p = _passes(path, vl)
    comb = p["Combined"][..., :3].astype(np.float64)
    parts = (p["Emission"] + p["Environment"] + p["Diffuse Direct"] * p["Diffuse Color"]
             + p["Glossy Direct"] * p["Glossy Color"]).astype(np.float64)
    assert comb.mean() > 0.05
    np.testing.assert_allclose(parts, comb, rtol=1e-3, atol=1e-4 * comb.max())
    # Each part is really there: sky, the emissive cube and the lamp, and both lobes.
    for name in ("Emission", "Environment", "Diffuse Direct", "Glossy Direct", "Diffuse Color", "Glossy Color"):
        assert p[name].max() > 0.0, name
        assert p[name].min() >= 0.0, name
    assert p["Shadow"].min() >= 0.0  # ReSTIR: about 1 in the open, a little either side (docs/passes.md)
    # The cube's shadow darkens part of the floor: some Shadow pixels well below 1.
    assert (p["Shadow"][..., 0] < 0.5).sum() > 5


def test_film_exposure_scales_the_light_passes_like_combined(scene, tmp_path):
    """Cycles applies Film exposure (scene.cycles.film_exposure) to the light passes, not to the
    colour passes or Shadow; so does RESTIR (utils.film_exposure)."""
    path, vl = _scene(scene, tmp_path, "RESTIR")
    bpy.ops.render.render(write_still=True)
    a = _passes(path, vl)
    scale = 2.0
    orig = engine_mod.film_exposure
    engine_mod.film_exposure = lambda sc: scale
    try:
        bpy.ops.render.render(write_still=True)
    finally:
        engine_mod.film_exposure = orig
    b = _passes(path, vl)
    for name in ("Emission", "Environment", "Diffuse Direct", "Glossy Direct"):
        np.testing.assert_allclose(b[name], scale * a[name], rtol=1e-5, atol=1e-7, err_msg=name)
    for name in ("Diffuse Color", "Glossy Color", "Shadow"):
        np.testing.assert_array_equal(b[name], a[name], err_msg=name)
    np.testing.assert_allclose(b["Combined"][..., :3], scale * a["Combined"][..., :3], rtol=1e-5, atol=1e-7)


def test_no_light_pass_is_registered_unless_asked(scene, tmp_path):
    path, vl = _scene(scene, tmp_path, "RESTIR")
    for toggle, _ in engine_mod.LIGHT_PASSES.values():
        setattr(vl, toggle, False)
    bpy.ops.render.render(write_still=True)
    ch = read_exr(path)
    assert not any(name in k for k in ch for name in LIGHT)


@pytest.mark.parametrize("mode", ["RESTIR", "REFERENCE"])
def test_every_pass_and_two_light_groups_in_one_exr(scene, tmp_path, mode):
    """The issue's check: all light passes and two light groups written to one multilayer EXR; the
    passes recombine to Combined and the groups sum to it (every emitter is in a group)."""
    path, vl = _scene(scene, tmp_path, mode)
    vl.use_pass_z = True
    vl.use_pass_normal = True
    vl.use_pass_vector = True
    vl.lightgroups.add(name="key")
    vl.lightgroups.add(name="fill")
    bpy.data.objects["Area"].lightgroup = "key"
    bpy.data.objects["Glow"].lightgroup = "key"
    bpy.data.objects["Point"].lightgroup = "fill"
    scene.world.lightgroup = "fill"
    bpy.ops.render.render(write_still=True)
    p = _passes(path, vl)
    ch = read_exr(path)
    key, fill = ch[vl.name + ".Combined_key"], ch[vl.name + ".Combined_fill"]
    vec = np.stack([ch[vl.name + ".Vector." + c] for c in "XYZW"], axis=-1)
    assert vec.shape == (32, 48, 4) and (vec == 0).all()  # nothing moves in this scene
    comb = p["Combined"][..., :3].astype(np.float64)
    assert np.isfinite(key).all() and np.isfinite(fill).all()
    np.testing.assert_allclose(key.astype(np.float64) + fill, comb, rtol=1e-3, atol=1e-5 * comb.max())
    assert key.sum() > 0.05 * comb.sum() and fill.sum() > 0.05 * comb.sum()
    # The sky (world: fill) is in the fill group only.
    top = comb[0].sum(axis=-1) > 0  # EXR row 0 is the top: sky
    assert (key[0][top] == 0).all() and (fill[0][top] > 0).all()
    parts = (p["Emission"] + p["Environment"] + p["Diffuse Direct"] * p["Diffuse Color"]
             + p["Glossy Direct"] * p["Glossy Color"]).astype(np.float64)
    np.testing.assert_allclose(parts, comb, rtol=1e-3, atol=1e-4 * comb.max())


def test_an_ungrouped_light_is_in_no_group(scene, tmp_path):
    path, vl = _scene(scene, tmp_path, "RESTIR")
    vl.lightgroups.add(name="key")
    bpy.data.objects["Area"].lightgroup = "key"
    bpy.data.objects["Point"].lightgroup = "no such group"
    bpy.ops.render.render(write_still=True)
    ch = read_exr(path)
    key = ch[vl.name + ".Combined_key"].astype(np.float64)
    comb = ch[vl.name + ".Combined"][..., :3].astype(np.float64)
    assert 0 < key.sum() < 0.9 * comb.sum()
    assert (key[0] == 0).all()  # the world is in no group
