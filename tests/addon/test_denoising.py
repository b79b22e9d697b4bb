# restir.setup_denoising: Blender's OIDN Denoise node in the 5.0 compositor, fed by the
# Denoising Normal / Denoising Albedo passes (docs/settings.md, Denoising).
import bpy
import numpy as np
import pytest

from restir_addon import operators
from restir_test_helpers import (add_camera, add_cube, add_light, add_plane, black_world,
                                 diffuse_material, read_exr, requires_native, setup_render)


def _linked(tree, from_node, from_socket, to_node, to_socket):
    return any(link.from_node == from_node and link.from_socket.name == from_socket and
               link.to_node == to_node and link.to_socket.name == to_socket for link in tree.links)


def test_setup_builds_the_compositor_tree(scene):
    scene.render.engine = "RESTIR"
    scene.render.use_compositing = False
    assert bpy.ops.restir.setup_denoising() == {"FINISHED"}
    tree = scene.compositing_node_group
    assert tree is not None and tree.bl_idname == "CompositorNodeTree"
    assert scene.render.use_compositing and scene.restir.use_denoising_passes
    by_type = {}
    for n in tree.nodes:
        by_type.setdefault(n.bl_idname, []).append(n)
    rl = by_type["CompositorNodeRLayers"][0]
    dn = by_type["CompositorNodeDenoise"][0]
    out = by_type["NodeGroupOutput"][0]
    assert rl.layer == bpy.context.view_layer.name
    assert dn.inputs["HDR"].default_value is True
    assert _linked(tree, rl, "Image", dn, "Image")
    assert _linked(tree, rl, "Denoising Normal", dn, "Normal")
    assert _linked(tree, rl, "Denoising Albedo", dn, "Albedo")
    assert out.inputs[0].is_linked
    assert all(link.is_valid for link in tree.links)
    # Running it again rebuilds the same tree instead of stacking new ones.
    groups, nodes = len(bpy.data.node_groups), len(tree.nodes)
    assert bpy.ops.restir.setup_denoising() == {"FINISHED"}
    assert scene.compositing_node_group == tree
    assert len(bpy.data.node_groups) == groups and len(tree.nodes) == nodes


def test_setup_keeps_an_existing_user_tree(scene):
    scene.render.engine = "RESTIR"
    mine = bpy.data.node_groups.new("My Compositing", "CompositorNodeTree")
    scene.compositing_node_group = mine
    bpy.ops.restir.setup_denoising()
    assert scene.compositing_node_group != mine
    assert mine.use_fake_user  # not lost when the file is saved


def test_setup_enables_denoising_passes(scene):
    scene.render.engine = "RESTIR"
    scene.restir.use_denoising_passes = False
    assert bpy.ops.restir.setup_denoising() == {"FINISHED"}
    assert scene.restir.use_denoising_passes


def test_setup_needs_the_restir_engine(scene):
    scene.render.engine = "CYCLES"
    assert not bpy.ops.restir.setup_denoising.poll()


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
    assert bpy.ops.restir.setup_denoising() == {"FINISHED"}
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


@requires_native
def test_tiny_images_bypass_the_denoiser(scene, tmp_path):
    # OIDN is meaningless below ~8 px (docs/settings.md, Denoising): the tree passes them through.
    path = _noisy_scene(scene, tmp_path, operators.MIN_DENOISE_SIZE - 4)
    raw = _render(scene, path, compositing=False)
    den = _render(scene, path, compositing=True)
    assert raw.shape[0] < operators.MIN_DENOISE_SIZE
    np.testing.assert_array_equal(den, raw)
    # At the threshold the Denoise node is used.
    setup_render(scene, operators.MIN_DENOISE_SIZE, operators.MIN_DENOISE_SIZE, samples=4, path=path)
    raw = _render(scene, path, compositing=False)
    den = _render(scene, path, compositing=True)
    assert np.isfinite(den).all() and not np.array_equal(den, raw)
