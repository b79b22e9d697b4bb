# Scene semantics the core does not render (holdout, volumes, shadow catcher, light and shadow
# linking): what is rendered instead and the warning that says so; film exposure; every warning
# in the render report, the stats and the Scene Support store (export/support.py).
# The images are compared with Cycles in tests/render (scenes in tests/scenes/semantics.py).
import math
import re

import bpy
import numpy as np
import pytest

from restir_addon import engine as engine_mod
from restir_addon import viewport as vp
from restir_addon.export import support
from restir_addon.export.material import HOLDOUT_NAME
from restir_addon.utils import apply_film_exposure, film_exposure
from restir_test_helpers import (add_camera, add_cube, add_light, add_plane, black_world,
                                 diffuse_material, export, requires_native, setup_render)


def _node_material(name, build):
    m = bpy.data.materials.new(name)
    nt = m.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    build(nt, out)
    return m


def _holdout(nt, out):
    nt.links.new(nt.nodes.new("ShaderNodeHoldout").outputs[0], out.inputs["Surface"])


def _volume_only(nt, out):
    nt.links.new(nt.nodes.new("ShaderNodeVolumePrincipled").outputs[0], out.inputs["Volume"])


def _surface_and_volume(nt, out):
    nt.links.new(nt.nodes.new("ShaderNodeBsdfDiffuse").outputs[0], out.inputs["Surface"])
    nt.links.new(nt.nodes.new("ShaderNodeVolumeAbsorption").outputs[0], out.inputs["Volume"])


def _emission(nt, out):
    e = nt.nodes.new("ShaderNodeEmission")
    e.inputs["Strength"].default_value = 3.0
    nt.links.new(e.outputs[0], out.inputs["Surface"])


def _only(warnings, word):
    found = [w for w in warnings if word in w]
    assert len(found) == 1, list(warnings)
    return found[0]


# ---- what each unsupported feature is rendered as, and the warning -----------------------------

def test_holdout_shader_is_black_and_warned(scene):
    add_camera()
    cube = add_cube()
    cube.data.materials.append(_node_material("Hold", _holdout))
    sd = export()
    (inst,) = sd.instances
    m = sd.materials[inst.materials[0]]
    assert (m.kind, m.base_color, m.emission) == ("DIFFUSE", (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    w = _only(sd.warnings, "Holdout")
    assert w.startswith("Material 'Hold': Holdout rendered as opaque black")
    assert "alpha 1" in w and "alpha 0" in w  # what is used instead of what Cycles does


@pytest.mark.parametrize("how", ["object", "collection"])
def test_holdout_object_is_black_and_warned(scene, how):
    add_camera()
    cube = add_cube("Masked")
    cube.data.materials.append(diffuse_material((0.5, 0.6, 0.7)))
    if how == "object":
        cube.is_holdout = True
    else:  # View Layer > collection "Holdout", as Cycles reads it (Object.holdout_get)
        coll = bpy.data.collections.new("Matte")
        scene.collection.children.link(coll)
        scene.collection.objects.unlink(cube)
        coll.objects.link(cube)
        bpy.context.view_layer.layer_collection.children["Matte"].holdout = True
    sd = export()
    (inst,) = sd.instances
    assert [sd.materials[i].name for i in inst.materials] == [HOLDOUT_NAME]
    assert sd.materials[inst.materials[0]].base_color == (0.0, 0.0, 0.0)
    assert _only(sd.warnings, "holdout").startswith(
        "Object 'Masked': holdout rendered as opaque black (RGB 0 as in Cycles")


def test_volume_only_object_is_left_out_with_warning(scene):
    add_camera()
    add_plane(material=diffuse_material())
    fog = add_cube("Fog")
    fog.data.materials.append(_node_material("Fog", _volume_only))
    sd = export()
    assert [i.name for i in sd.instances] == ["Plane"]  # not an opaque black box
    w = _only(sd.warnings, "volume-only")
    assert w.startswith("Material 'Fog': volume-only material (Volume output, no Surface) "
                        "rendered as nothing")


def test_volume_only_slot_of_a_mixed_mesh_renders_black(scene):
    # Only objects whose every slot is volume-only are left out; the warning says what the
    # faces of a mixed mesh get instead.
    add_camera()
    cube = add_cube("Mixed")
    cube.data.materials.append(diffuse_material((0.5, 0.5, 0.5)))
    cube.data.materials.append(_node_material("Fog", _volume_only))
    cube.data.polygons[0].material_index = 1
    sd = export()
    (inst,) = sd.instances
    assert [sd.materials[i].base_color for i in inst.materials][1] == (0.0, 0.0, 0.0)
    assert "faces of a mesh with other materials render black" in _only(sd.warnings, "Fog")


def test_surface_with_volume_keeps_the_surface(scene):
    add_camera()
    cube = add_cube("Jelly")
    cube.data.materials.append(_node_material("Jelly", _surface_and_volume))
    sd = export()
    assert [i.name for i in sd.instances] == ["Jelly"]
    assert "volume shader not supported (ignored: the surface only)" in \
        _only(sd.warnings, "Jelly")


def test_world_volume_is_warned(scene):
    add_camera()
    w = black_world(color=(0.2, 0.2, 0.2))
    out = w.node_tree.get_output_node("CYCLES")
    w.node_tree.links.new(w.node_tree.nodes.new("ShaderNodeVolumePrincipled").outputs[0],
                          out.inputs["Volume"])
    sd = export()
    assert sd.world == pytest.approx((0.2, 0.2, 0.2))  # the surface part still lights
    assert _only(sd.warnings, "volume") == (
        "World 'World': world volume not supported (ignored: no fog, scattering or absorption "
        "between surfaces)")


def test_shadow_catcher_is_warned(scene):
    add_camera()
    plane = add_plane(material=diffuse_material())
    plane.is_shadow_catcher = True
    sd = export()
    assert [i.name for i in sd.instances] == ["Plane"]
    assert _only(sd.warnings, "shadow catcher") == (
        "Object 'Plane': shadow catcher not supported (rendered as a regular object with its own "
        "material)")


def test_shadow_terminator_offsets_are_exported(scene):
    # Geometry Offset goes to the core per instance (Cycles' default 0.1 kept); Shading Offset is
    # not implemented and says so.
    add_camera()
    plane = add_plane(material=diffuse_material())
    sd = export()
    assert sd.instances[0].terminator_offset == pytest.approx(0.1)
    assert not [w for w in sd.warnings if "terminator" in w]
    plane.shadow_terminator_geometry_offset = 0.35
    plane.shadow_terminator_shading_offset = 0.2
    sd = export()
    assert sd.instances[0].terminator_offset == pytest.approx(0.35)
    assert _only(sd.warnings, "terminator") == (
        "Object 'Plane': shadow terminator shading offset not supported (ignored; the geometry "
        "offset is)")


ALL_SETS = (1 << 64) - 1


def _linked(coll, *members):
    """Put (object, "INCLUDE" | "EXCLUDE") members into a linking collection."""
    for ob, _ in members:
        coll.objects.link(ob)
    for (ob, state), entry in zip(members, coll.collection_objects):
        entry.light_linking.link_state = state
    return coll


@pytest.mark.parametrize("per_light", [False, True])
def test_light_and_shadow_linking_become_sets_and_memberships(scene, per_light):
    """Blender's rule (depsgraph_light_linking.cc): objects listed in linking collections get a
    set id per distinct (include, exclude) pair; an emitter's membership has the bits of the sets
    that include its collection, or all but the excluding ones when none includes it."""
    from restir_addon.export.data import SceneData
    from restir_addon.export.depsgraph import collect_objects
    add_camera()
    a = add_cube("A", location=(-3, 0, 0))
    b = add_cube("B", location=(0, 0, 0))
    c = add_cube("C", location=(3, 0, 0))
    for ob in (a, b, c):
        ob.data.materials.append(diffuse_material())
    only_a = add_light("POINT", name="OnlyA")
    only_a.light_linking.receiver_collection = _linked(bpy.data.collections.new("R1"), (a, "INCLUDE"))
    not_b = add_light("POINT", name="NotB", location=(0, 0, 5))
    not_b.light_linking.receiver_collection = _linked(bpy.data.collections.new("R2"), (b, "EXCLUDE"))
    shadowless = add_light("SPOT", name="NoShadowFromC", location=(0, 2, 5))
    shadowless.light_linking.blocker_collection = _linked(bpy.data.collections.new("B1"),
                                                          (c, "EXCLUDE"))
    plain = add_light("SUN", name="Plain")
    sd = SceneData(width=8, height=8)
    collect_objects(bpy.context.evaluated_depsgraph_get(), sd, per_light=per_light)
    assert not [w for w in sd.warnings if "linking" in w]
    inst = {i.name: i for i in sd.instances}
    lights = {ld.name: ld for ld in sd.lights}
    ra, rb, rc = (inst[n].receiver_set for n in "ABC")
    assert ra > 0 and rb > 0 and ra != rb and rc == 0  # C is in no receiver collection

    def lit(light, receiver_set):
        return bool((lights[light].light_sets >> receiver_set) & 1)

    assert (lit("OnlyA", ra), lit("OnlyA", rb), lit("OnlyA", rc)) == (True, False, False)
    assert (lit("NotB", ra), lit("NotB", rb), lit("NotB", rc)) == (True, False, True)
    assert all(lit("Plain", s) and lit("NoShadowFromC", s) for s in (ra, rb, rc))
    bc = inst["C"].blocker_set
    assert bc > 0 and inst["A"].blocker_set == inst["B"].blocker_set == 0
    assert not (lights["NoShadowFromC"].shadow_sets >> bc) & 1
    assert lights["NoShadowFromC"].shadow_sets & 1  # every other object still shadows it
    for name in ("OnlyA", "NotB", "Plain"):
        assert lights[name].shadow_sets == ALL_SETS
    for i in inst.values():  # no emission linking on the cubes
        assert i.light_sets == ALL_SETS and i.shadow_sets == ALL_SETS


def test_linking_of_emissive_meshes_nested_collections_and_instances(scene):
    """An emissive mesh's linking goes to its instance; objects of a child collection take the
    state of the child's entry; an instanced object takes its instancer's set."""
    add_camera()
    glow = add_cube("Glow")
    glow.data.materials.append(_node_material("Glow", _emission))
    lit = add_cube("Lit", location=(3, 0, 0))
    lit.data.materials.append(diffuse_material())
    dark = add_cube("Dark", location=(-3, 0, 0))
    dark.data.materials.append(diffuse_material())
    outer = bpy.data.collections.new("Outer")
    inner = bpy.data.collections.new("Inner")
    inner.objects.link(lit)
    outer.children.link(inner)
    outer.collection_children[0].light_linking.link_state = "INCLUDE"
    glow.light_linking.receiver_collection = outer
    # A collection instance of Dark, through an empty that is itself linked (included).
    src = bpy.data.collections.new("Src")
    src.objects.link(dark)
    empty = bpy.data.objects.new("Instancer", None)
    empty.instance_type = "COLLECTION"
    empty.instance_collection = src
    empty.location = (0, 4, 0)
    bpy.context.scene.collection.objects.link(empty)
    outer.objects.link(empty)
    sd = export()
    inst = {i.name: i for i in sd.instances}
    g = inst["Glow"]
    assert g.light_sets != ALL_SETS and g.shadow_sets == ALL_SETS
    assert (g.light_sets >> inst["Lit"].receiver_set) & 1
    assert not (g.light_sets >> inst["Dark"].receiver_set) & 1  # the original Dark: not listed
    assert inst["Dark"].receiver_set == 0
    assert inst["Instancer/Dark"].receiver_set == inst["Lit"].receiver_set != 0
    assert not [w for w in sd.warnings if "linking" in w]


def test_linking_past_blenders_limit_is_warned(scene):
    add_camera()
    cubes = []
    for i in range(66):
        ob = add_cube(f"C{i}", location=(i * 3, 0, 0))
        ob.data.materials.append(diffuse_material())
        cubes.append(ob)
    for i in range(65):  # 65 receiver collections: one more than the 64 bits
        lamp = add_light("POINT", name=f"L{i}", location=(i * 3, 0, 5))
        lamp.light_linking.receiver_collection = _linked(bpy.data.collections.new(f"R{i}"),
                                                         (cubes[i], "INCLUDE"))
    sd = export()
    assert _only(sd.warnings, "linking") == (
        "More than 64 light linking collections or 63 sets: the rest are ignored, as in Blender")


@pytest.mark.parametrize("per_light", [False, True])
def test_portal_is_not_a_light(scene, per_light):
    from restir_addon.export.data import SceneData
    from restir_addon.export.depsgraph import collect_objects
    add_camera()
    portal = add_light("AREA", name="Window")
    portal.data.cycles.is_portal = True
    add_light("POINT", name="Lamp")
    sd = SceneData(width=8, height=8)
    collect_objects(bpy.context.evaluated_depsgraph_get(), sd, per_light=per_light)
    assert [ld.name for ld in sd.lights] == ["Lamp"]
    assert _only(sd.warnings, "portal") == (
        "Light 'Window': portal not used (world light is sampled without it; the portal itself "
        "emits nothing)")


def test_no_warning_for_plain_scenes(scene):
    add_camera()
    add_plane(material=diffuse_material())
    add_cube("NoMaterial")
    add_light("SUN")
    assert not export().warnings


# ---- film exposure ----------------------------------------------------------------------------

def test_apply_film_exposure_scales_rgb_not_alpha():
    px = np.array([0.5, 1.0, 2.0, 0.25, 3.0e38, 1.0, 0.0, 1.0], np.float32)
    out = apply_film_exposure(px.copy(), 4.0)
    assert out[:3].tolist() == [2.0, 4.0, 8.0] and out[3] == 0.25  # alpha as is (Cycles)
    assert np.isfinite(out).all() and out[4] == np.finfo(np.float32).max  # clamped, not Inf
    assert apply_film_exposure(px.copy(), 0.0)[[0, 1, 2, 3]].tolist() == [0, 0, 0, 0.25]
    same = px.copy()
    assert apply_film_exposure(same, 1.0) is same and np.array_equal(same, px)


def test_film_exposure_reads_cycles_setting(scene):
    assert film_exposure(scene) == 1.0
    scene.cycles.film_exposure = 2.5
    assert film_exposure(scene) == 2.5

    class NoCycles(dict):  # a scene without the Cycles add-on: the ID properties it left
        pass
    assert film_exposure(NoCycles(cycles={"film_exposure": 3.0})) == 3.0
    assert film_exposure(NoCycles()) == 1.0
    assert film_exposure(NoCycles(cycles={"film_exposure": float("nan")})) == 1.0
    assert film_exposure(NoCycles(cycles={"film_exposure": -2.0})) == 0.0


def _any_sampler(scene):
    # Any light sampler works (exposure and warnings are applied around the frame): the power
    # tiles one is in every build of the core.
    scene.restir.presampling.local_light_sampling = "POWER_TILES"


def _lit_plane(scene, tmp_path):
    black_world()
    add_plane(material=diffuse_material())
    add_light("SUN", energy=2.0, angle=0.0)
    add_camera(location=(0, 0, 1), ortho_scale=0.05)
    path = tmp_path / "img.exr"
    setup_render(scene, 8, 8, samples=4, path=path)
    return path


@requires_native
@pytest.mark.parametrize("mode", ["REFERENCE", "RESTIR"])
def test_f12_film_exposure_scales_combined_only(scene, tmp_path, mode):
    from restir_test_helpers import read_exr
    path = _lit_plane(scene, tmp_path)
    setup_render(scene, 8, 8, samples=4, path=path, fmt="MULTILAYER")
    scene.view_layers[0].use_pass_normal = True
    scene.restir.render_mode = mode
    _any_sampler(scene)
    scene.restir.frames = 2
    scene.restir.warmup_frames = 0
    bpy.ops.render.render(write_still=True)
    one = read_exr(path)
    scene.cycles.film_exposure = 3.0
    bpy.ops.render.render(write_still=True)
    three = read_exr(path)
    key = f"{scene.view_layers[0].name}.Combined"
    a, b = one[key], three[key]
    assert a[..., :3].mean() == pytest.approx(2.0 / math.pi, rel=0.02)
    np.testing.assert_allclose(b[..., :3], 3.0 * a[..., :3], rtol=1e-6)  # same seed: exactly x3
    np.testing.assert_array_equal(b[..., 3], a[..., 3])
    data = [k for k in one if ".Normal" in k or ".Denoising" in k]
    assert len(data) == 7  # Normal, Denoising Normal (X, Y, Z each), Denoising Albedo
    for k in data:
        np.testing.assert_array_equal(three[k], one[k])  # data passes are not light


@requires_native
def test_viewport_film_exposure(scene):
    add_plane(material=diffuse_material())
    add_light("SUN", energy=2.0, angle=0.0)
    cam = add_camera(location=(0, 0, 1), ortho_scale=0.05)
    black_world()
    _any_sampler(scene)
    dg = bpy.context.evaluated_depsgraph_get()
    vs = vp.ViewportSession()
    vs.update(dg, vp.view_from_camera_object(cam, 8, 8, dg))
    vs.render_frame()
    one = vs.pixels().copy()
    scene.cycles.film_exposure = 2.0
    assert vs.update(bpy.context.evaluated_depsgraph_get())  # a change: the image restarts
    vs.render_frame()
    two = vs.pixels().reshape(-1, 4)
    np.testing.assert_allclose(two[:, :3], 2.0 * one.reshape(-1, 4)[:, :3], rtol=1e-6)
    np.testing.assert_array_equal(two[:, 3], one.reshape(-1, 4)[:, 3])
    vs.free()


# ---- every warning reaches the user ---------------------------------------------------------

def _many_warnings_scene(scene, tmp_path):
    path = _lit_plane(scene, tmp_path)
    for i in range(5):
        cube = add_cube(f"Hold{i}", location=(4 * i + 4, 0, 0))
        cube.is_holdout = True
    return path


@requires_native
def test_render_report_lists_every_warning(scene, tmp_path, capfd, monkeypatch):
    texts = []
    real = engine_mod.RestirRenderEngine._stats

    def record(self, text, force=False):
        texts.append(text)
        real(self, text, force)
    monkeypatch.setattr(engine_mod.RestirRenderEngine, "_stats", record)
    _many_warnings_scene(scene, tmp_path)
    scene.restir.render_mode = "REFERENCE"
    support.clear()
    bpy.ops.render.render(write_still=True)
    out = capfd.readouterr()
    text = out.out + out.err
    assert "more)" not in text
    for i in range(5):  # all five, where the old report stopped at three
        assert f"Object 'Hold{i}': holdout rendered as opaque black" in text, text
    assert "RESTIR: 5 warnings (ignored or approximated, value used):" in text
    assert re.search(r"\| 5 warnings$", texts[-1]), texts[-1]  # the count in the stats
    rep = support.last_report(scene.name)
    assert rep.source == support.F12 and rep.view_layer == scene.view_layers[0].name
    assert [w.split(":")[0] for w in rep.warnings] == [f"Object 'Hold{i}'" for i in range(5)]


@requires_native
def test_clean_render_records_no_warnings(scene, tmp_path):
    _lit_plane(scene, tmp_path)
    scene.restir.render_mode = "REFERENCE"
    support.record(scene.name, support.F12, ["stale"])
    bpy.ops.render.render(write_still=True)
    assert support.last_report(scene.name, support.F12).warnings == ()


def test_viewport_sync_records_its_warnings(scene):
    add_camera()
    add_plane(material=diffuse_material()).is_shadow_catcher = True
    support.clear()
    _any_sampler(scene)
    vs = vp.ViewportSession()
    vs.update(bpy.context.evaluated_depsgraph_get())
    rep = support.last_report(scene.name, support.VIEWPORT)
    assert rep is not None and len(rep.warnings) == 1 and "shadow catcher" in rep.warnings[0]
    assert support.last_report(scene.name) is rep
    vs.free()


def test_report_lines():
    assert support.report_lines(["a", "b: c"]).splitlines() == [
        "RESTIR: 2 warnings (ignored or approximated, value used):", "  - a", "  - b: c"]
