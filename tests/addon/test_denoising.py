# The Denoise checkbox (scene.restir.use_denoising): Blender's OIDN Denoise node in the 5.0
# compositor, fed by the Denoising Normal / Denoising Albedo passes, inserted into the user's
# compositor tree and removed again without touching anything else (docs/settings.md, Denoising).
import bpy
import numpy as np
import pytest

from restir_addon import compositor
from restir_test_helpers import (add_camera, add_cube, add_light, add_plane, black_world,
                                 diffuse_material, read_exr, requires_native, run_subprocess,
                                 setup_render)


def _linked(tree, from_node, from_socket, to_node, to_socket):
    return any(link.from_node == from_node and link.from_socket.name == from_socket and
               link.to_node == to_node and link.to_socket.name == to_socket for link in tree.links)


def _denoise_nodes(tree):
    return [n for n in tree.nodes if n.get(compositor.TAG) == "node"]


def _snapshot(tree):
    """Everything a user sees of a tree: nodes (type, name, label, location, muted, input
    values) and links, as comparable plain data."""
    nodes = {}
    for n in tree.nodes:
        values = tuple((s.identifier, str(tuple(s.default_value)) if hasattr(s.default_value, "__len__")
                        else str(s.default_value)) for s in n.inputs if hasattr(s, "default_value"))
        nodes[n.name] = (n.bl_idname, n.label, tuple(round(c, 3) for c in n.location), n.mute,
                         values)
    links = sorted((ln.from_node.name, ln.from_socket.identifier, ln.to_node.name,
                    ln.to_socket.identifier) for ln in tree.links)
    return nodes, links


def _group_ids():
    return sorted(g.name for g in bpy.data.node_groups)


def test_checkbox_builds_a_tree_for_a_scene_without_one(scene):
    scene.render.engine = "RESTIR"
    assert scene.compositing_node_group is None
    before = _group_ids()
    scene.restir.use_denoising = True
    tree = scene.compositing_node_group
    assert tree is not None and tree.bl_idname == "CompositorNodeTree"
    assert scene.render.use_compositing and scene.restir.use_denoising_passes
    rl = next(n for n in tree.nodes if n.bl_idname == "CompositorNodeRLayers")
    out = next(n for n in tree.nodes if n.bl_idname == "NodeGroupOutput")
    (dn,) = _denoise_nodes(tree)
    assert rl.layer == bpy.context.view_layer.name
    assert _linked(tree, rl, "Image", dn, "Image")
    assert _linked(tree, rl, "Denoising Normal", dn, "Normal")
    assert _linked(tree, rl, "Denoising Albedo", dn, "Albedo")
    assert _linked(tree, dn, "Image", out, "Image")
    assert all(link.is_valid for link in tree.links)
    # Inside the group: Blender's Denoise node with HDR on, fed by the three inputs.
    group = dn.node_tree
    (den,) = [n for n in group.nodes if n.bl_idname == "CompositorNodeDenoise"]
    gin = next(n for n in group.nodes if n.bl_idname == "NodeGroupInput")
    assert den.inputs["HDR"].default_value is True
    for name in ("Image", "Normal", "Albedo"):
        assert _linked(group, gin, name, den, name)
    assert compositor.is_applied(scene)
    # Setting it again changes nothing; off removes the tree and the group it made.
    snap = _snapshot(tree)
    scene.restir.use_denoising = True
    assert _snapshot(tree) == snap and len(_denoise_nodes(tree)) == 1
    scene.restir.use_denoising = False
    assert scene.compositing_node_group is None
    assert _group_ids() == before
    assert compositor.STATE_KEY not in scene


def _user_tree(scene):
    """A user's compositor tree: Render Layers -> Glare -> Group Output, the Image also into a
    Viewer and a File Output (with the Alpha), plus an unconnected Blur and a Mix with values."""
    tree = bpy.data.node_groups.new("My Compositing", "CompositorNodeTree")
    tree.interface.new_socket(name="Image", in_out="OUTPUT", socket_type="NodeSocketColor")
    nodes, link = tree.nodes, tree.links.new
    rl = nodes.new("CompositorNodeRLayers")
    rl.name = "My Layers"
    rl.location = (-400, 100)
    glare = nodes.new("CompositorNodeGlare")
    glare.location = (0, 200)
    out = nodes.new("NodeGroupOutput")
    out.location = (300, 200)
    viewer = nodes.new("CompositorNodeViewer")
    viewer.location = (300, 0)
    fo = nodes.new("CompositorNodeOutputFile")
    fo.location = (300, -200)
    fo.file_output_items.new("RGBA", "Beauty")
    fo.file_output_items.new("FLOAT", "Matte")
    blur = nodes.new("CompositorNodeBlur")
    blur.location = (0, -400)
    mix = nodes.new("ShaderNodeMix")
    mix.data_type = "RGBA"
    mix.inputs["Factor"].default_value = 0.25
    mix.location = (0, -600)
    link(rl.outputs["Image"], glare.inputs["Image"])
    link(glare.outputs["Image"], out.inputs["Image"])
    link(rl.outputs["Image"], viewer.inputs["Image"])
    link(rl.outputs["Image"], fo.inputs["Beauty"])
    link(rl.outputs["Alpha"], fo.inputs["Matte"])
    scene.compositing_node_group = tree
    return tree, rl, glare, viewer, fo


def test_a_user_tree_survives_on_off_round_trips(scene):
    scene.render.engine = "RESTIR"
    scene.render.use_compositing = False
    scene.restir.use_denoising_passes = False
    tree, rl, glare, viewer, fo = _user_tree(scene)
    tree.use_fake_user = False
    original, groups = _snapshot(tree), _group_ids()
    for _ in range(3):
        scene.restir.use_denoising = True
        assert scene.compositing_node_group == tree          # the user's tree, not a new one
        (dn,) = _denoise_nodes(tree)
        # Every consumer of the Image output now reads the denoised image; Alpha is untouched.
        for node, socket in ((glare, "Image"), (viewer, "Image"), (fo, "Beauty")):
            assert _linked(tree, dn, "Image", node, socket), node.name
            assert not _linked(tree, rl, "Image", node, socket), node.name
        assert _linked(tree, rl, "Image", dn, "Image")
        assert _linked(tree, rl, "Alpha", fo, "Matte")
        assert _linked(tree, rl, "Denoising Normal", dn, "Normal")
        assert scene.render.use_compositing and scene.restir.use_denoising_passes
        scene.restir.use_denoising = True                      # idempotent
        assert len(_denoise_nodes(tree)) == 1
        scene.restir.use_denoising = False
        assert _snapshot(tree) == original
        assert _group_ids() == groups
        # The settings that enabling changed are restored.
        assert not scene.render.use_compositing and not scene.restir.use_denoising_passes


def test_each_render_layers_node_gets_its_own_denoiser(scene):
    scene.render.engine = "RESTIR"
    tree, rl, *_ = _user_tree(scene)
    rl2 = tree.nodes.new("CompositorNodeRLayers")
    viewer2 = tree.nodes.new("CompositorNodeViewer")
    tree.links.new(rl2.outputs["Image"], viewer2.inputs["Image"])
    unused = tree.nodes.new("CompositorNodeRLayers")  # nothing reads it: left alone
    original = _snapshot(tree)
    scene.restir.use_denoising = True
    dns = _denoise_nodes(tree)
    assert len(dns) == 2
    assert {compositor._source_of(tree, n).name for n in dns} == {rl.name, rl2.name}
    assert not unused.outputs["Image"].is_linked
    scene.restir.use_denoising = False
    assert _snapshot(tree) == original


def test_a_tree_that_does_not_use_the_render_is_left_alone(scene):
    scene.render.engine = "RESTIR"
    tree = bpy.data.node_groups.new("Only Layers", "CompositorNodeTree")
    tree.nodes.new("CompositorNodeRLayers")
    scene.compositing_node_group = tree
    original = _snapshot(tree)
    scene.restir.use_denoising = True
    assert _snapshot(tree) == original and not compositor.is_applied(scene)
    scene.restir.use_denoising = False
    assert _snapshot(tree) == original


def test_a_users_own_denoise_node_is_not_doubled(scene):
    # The Image that already goes into the user's Denoise node stays raw there; other consumers
    # of the render (a Viewer) get ours.
    scene.render.engine = "RESTIR"
    tree = _plain_tree()
    rl = next(n for n in tree.nodes if n.bl_idname == "CompositorNodeRLayers")
    out = next(n for n in tree.nodes if n.bl_idname == "NodeGroupOutput")
    mine = tree.nodes.new("CompositorNodeDenoise")
    tree.links.new(rl.outputs["Image"], mine.inputs["Image"])
    tree.links.new(mine.outputs["Image"], out.inputs[0])
    scene.compositing_node_group = tree
    original = _snapshot(tree)
    scene.restir.use_denoising = True
    assert not compositor.is_applied(scene)
    assert "own Denoise node" in compositor.not_applied_reason(scene)
    assert _snapshot(tree) == original
    viewer = tree.nodes.new("CompositorNodeViewer")
    tree.links.new(rl.outputs["Image"], viewer.inputs["Image"])
    scene.restir.use_denoising = False
    scene.restir.use_denoising = True
    (dn,) = _denoise_nodes(tree)
    assert _linked(tree, dn, "Image", viewer, "Image") and _linked(tree, rl, "Image", mine, "Image")
    assert compositor.not_applied_reason(scene) is None


def test_off_leaves_another_scenes_denoiser(scene):
    scene.render.engine = "RESTIR"
    other = bpy.data.scenes.new("Other")
    other.render.engine = "RESTIR"
    other.restir.use_denoising = True
    scene.restir.use_denoising = True
    scene.restir.use_denoising = False
    assert compositor.is_applied(other) and not compositor.is_applied(scene)
    other.restir.use_denoising = False
    assert not any(g.get(compositor.TAG) for g in bpy.data.node_groups)


def test_an_outdated_group_is_rebuilt(scene):
    scene.render.engine = "RESTIR"
    scene.restir.use_denoising = True
    group = _denoise_nodes(scene.compositing_node_group)[0].node_tree
    group[compositor._VERSION_KEY] = 0
    group.nodes.clear()
    assert compositor.denoise_group() == group
    assert any(n.bl_idname == "CompositorNodeDenoise" for n in group.nodes)


def _plain_tree():
    plain = bpy.data.node_groups.new("Plain", "CompositorNodeTree")
    plain.interface.new_socket(name="Image", in_out="OUTPUT", socket_type="NodeSocketColor")
    rl = plain.nodes.new("CompositorNodeRLayers")
    plain.links.new(rl.outputs["Image"], plain.nodes.new("NodeGroupOutput").inputs[0])
    return plain


def test_an_edit_that_drops_the_denoiser_is_followed(scene):
    # Main-thread edits (UI or script) reach depsgraph_update_post: another tree assigned while
    # the checkbox is on gets the Denoise node at the next update, once (no update loop).
    scene.render.engine = "RESTIR"
    scene.restir.use_denoising = True
    plain = _plain_tree()
    scene.compositing_node_group = plain
    assert not compositor.is_applied(scene)
    bpy.context.evaluated_depsgraph_get()
    assert compositor.is_applied(scene) and len(_denoise_nodes(plain)) == 1
    snap = _snapshot(plain)
    for _ in range(3):
        bpy.context.evaluated_depsgraph_get().update()
    assert _snapshot(plain) == snap
    # A user's extra, noisy link from Render Layers (a Viewer) is not re-routed.
    rl = next(n for n in plain.nodes if n.bl_idname == "CompositorNodeRLayers")
    viewer = plain.nodes.new("CompositorNodeViewer")
    plain.links.new(rl.outputs["Image"], viewer.inputs["Image"])
    bpy.context.evaluated_depsgraph_get().update()
    assert _linked(plain, rl, "Image", viewer, "Image")
    # Off wins over the handler: nothing comes back.
    scene.restir.use_denoising = False
    bpy.context.evaluated_depsgraph_get().update()
    assert not _denoise_nodes(plain)


def test_albedo_and_normal_follow_an_engine_switch(scene):
    # Ticked while another engine renders (no Denoising outputs on Render Layers): the group
    # denoises without guides, and gets them at the first update after switching to RESTIR.
    scene.render.engine = "BLENDER_WORKBENCH"
    scene.restir.use_denoising = True
    tree = scene.compositing_node_group
    (dn,) = _denoise_nodes(tree)
    assert not dn.inputs["Normal"].is_linked and not dn.inputs["Albedo"].is_linked
    scene.render.engine = "RESTIR"
    bpy.context.evaluated_depsgraph_get().update()
    rl = compositor._source_of(tree, dn)
    assert _linked(tree, rl, "Denoising Normal", dn, "Normal")
    assert _linked(tree, rl, "Denoising Albedo", dn, "Albedo")


def test_opening_a_file_reapplies(scene, tmp_path):
    # A file saved with the checkbox on but another tree assigned (e.g. by a script without a
    # depsgraph update) gets the Denoise node when it is opened (load_post).
    scene.render.engine = "RESTIR"
    scene.restir.use_denoising = True
    compositor.unregister()          # no handler: the saved tree has no Denoise node
    try:
        scene.compositing_node_group = _plain_tree()
        blend = tmp_path / "swapped.blend"
        bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    finally:
        compositor.register()
    bpy.ops.wm.open_mainfile(filepath=str(blend))
    scene = bpy.context.scene
    assert scene.compositing_node_group.name == "Plain" and compositor.is_applied(scene)


def _noisy_scene(scene, tmp_path, size):
    black_world()
    add_plane(material=diffuse_material())
    add_cube(location=(0, 0, 1)).scale = (0.5, 0.5, 0.5)
    add_light(kind="AREA", energy=300.0, size=1.0, location=(1, 0.5, 3))
    add_light(kind="POINT", energy=300.0, location=(-2, -1, 2), shadow_soft_size=0.5)
    add_camera(location=(0, -6, 5), rotation=(0.9, 0, 0))
    path = tmp_path / "dn.exr"
    setup_render(scene, size, size, samples=512, path=path)
    s = scene.restir
    s.render_mode, s.frames, s.warmup_frames = "RESTIR", 1, 0   # one noisy frame
    s.use_denoising = True
    return path


def _render(scene, path, compositing):
    scene.render.use_compositing = compositing
    bpy.ops.render.render(write_still=True)
    return read_exr(path)["RGBA"]


def _rmse(a, b):
    return float(np.sqrt(np.mean((a[..., :3] - b[..., :3]) ** 2)))


@requires_native
def test_denoised_restir_frame_is_closer_to_the_reference(scene, tmp_path):
    path = _noisy_scene(scene, tmp_path, 48)
    raw = _render(scene, path, compositing=False)
    den = _render(scene, path, compositing=True)
    scene.restir.render_mode = "REFERENCE"  # 512 spp ground truth (unbiased)
    ref = _render(scene, path, compositing=False)
    assert np.isfinite(den).all() and den.shape == raw.shape == (48, 48, 4)
    e_raw, e_den = _rmse(raw, ref), _rmse(den, ref)
    # Reported in docs/settings.md (Denoising).
    print(f"\nDENOISE 48x48 RESTIR 1 frame vs REFERENCE 512 spp: RMSE raw {e_raw:.4f}, "
          f"denoised {e_den:.4f} (reference mean {ref[..., :3].mean():.4f})")
    assert e_den < 0.6 * e_raw
    # The denoiser keeps the energy (means within 5%) and the alpha.
    assert den[..., :3].mean() == pytest.approx(raw[..., :3].mean(), rel=0.05)
    np.testing.assert_allclose(den[..., 3], 1.0, atol=1e-4)
    # Off: the same scene renders the raw frame again (no Denoise node left behind).
    scene.restir.render_mode = "RESTIR"
    scene.restir.use_denoising = False
    np.testing.assert_array_equal(_render(scene, path, compositing=True), raw)


@requires_native
def test_tiny_images_bypass_the_denoiser(scene, tmp_path):
    # OIDN is meaningless below ~8 px (docs/settings.md, Denoising): the group passes them through.
    path = _noisy_scene(scene, tmp_path, compositor.MIN_DENOISE_SIZE - 4)
    raw = _render(scene, path, compositing=False)
    den = _render(scene, path, compositing=True)
    assert raw.shape[0] < compositor.MIN_DENOISE_SIZE
    np.testing.assert_array_equal(den, raw)
    # At the threshold the Denoise node is used.
    setup_render(scene, compositor.MIN_DENOISE_SIZE, compositor.MIN_DENOISE_SIZE, samples=4,
                 path=path)
    raw = _render(scene, path, compositing=False)
    den = _render(scene, path, compositing=True)
    assert np.isfinite(den).all() and not np.array_equal(den, raw)


@requires_native
def test_a_scripted_render_reapplies_after_the_tree_was_replaced(scene, tmp_path):
    # The checkbox is on, then a script assigns a new tree: the render (main thread: the
    # depsgraph_update_post or render_pre handler) puts the Denoise node into it before compositing.
    path = _noisy_scene(scene, tmp_path, 24)
    raw = _render(scene, path, compositing=False)
    den0 = _render(scene, path, compositing=True)
    plain = _plain_tree()
    scene.compositing_node_group = plain
    assert not compositor.is_applied(scene)
    den = _render(scene, path, compositing=True)
    assert compositor.is_applied(scene) and scene.compositing_node_group == plain
    # Same seeds: the denoised frame again, not the raw one.
    assert _rmse(den, den0) < 0.1 * _rmse(raw, den0), (_rmse(den, den0), _rmse(raw, den0))


@requires_native
def test_a_saved_file_renders_denoised_from_the_command_line(scene, tmp_path):
    # The checkbox and the tree are stored in the .blend: a fresh process that only opens the
    # file and renders (what `blender -b file.blend -E RESTIR -f 1` does) denoises.
    path = _noisy_scene(scene, tmp_path, 32)
    raw = _render(scene, path, compositing=False)
    den = _render(scene, path, compositing=True)
    blend = tmp_path / "denoise.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend))
    out = tmp_path / "cli.exr"
    code = f"""
import bpy, restir_addon
restir_addon.register()
bpy.ops.wm.open_mainfile(filepath={str(blend)!r})
scene = bpy.context.scene
assert scene.restir.use_denoising and scene.render.use_compositing
scene.render.filepath = {str(out)!r}
bpy.ops.render.render(write_still=True)
# And as an animation (what -a does): frames 1-2.
scene.frame_start, scene.frame_end = 1, 2
scene.render.filepath = {str(tmp_path / "anim_")!r}
bpy.ops.render.render(animation=True)
print("RENDERED")
"""
    res = run_subprocess(code, timeout=240)
    assert "RENDERED" in res.stdout, res.stdout + res.stderr
    # Same file, same seeds: the other process's images are the denoised ones, not the raw frame.
    for image in (out, tmp_path / "anim_0001.exr"):
        cli = read_exr(image)["RGBA"]
        assert _rmse(cli, den) < 0.1 * _rmse(raw, den), (image, _rmse(cli, den), _rmse(raw, den))
    frame2 = read_exr(tmp_path / "anim_0002.exr")["RGBA"]
    assert np.isfinite(frame2).all() and _rmse(frame2, den) < 0.5 * _rmse(raw, den)
