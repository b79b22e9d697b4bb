# End-to-end F12/animation renders through bpy.ops.render.render with the native core.
import math
import re

import bpy
import numpy as np
import pytest

from restir_addon import engine as engine_mod
from restir_addon import native
from restir_test_helpers import (add_camera, add_light, add_mesh, add_plane, black_world,
                                 diffuse_material, read_exr, requires_native, setup_render)

pytestmark = requires_native
PI = math.pi


def _lit_plane(scene, tmp_path, name="img", **light):
    black_world()
    add_plane(material=diffuse_material())
    if light:
        add_light(**light)
    add_camera(location=(0, 0, 1), ortho_scale=0.05)
    path = tmp_path / f"{name}.exr"
    setup_render(scene, 8, 8, samples=32, path=path)
    return path


def _render_still(path):
    bpy.ops.render.render(write_still=True)
    return read_exr(path)


@pytest.mark.parametrize("light,expected", [
    # White diffuse plane seen head-on: pixel = E / pi (docs/units.md).
    (dict(kind="POINT", energy=1000.0, location=(0, 0, 2), shadow_soft_size=0.0),
     1000 / (4 * PI ** 2 * 4)),
    (dict(kind="SPOT", energy=1000.0, location=(0, 0, 2), shadow_soft_size=0.0,
          spot_size=math.radians(90)), 1000 / (4 * PI ** 2 * 4)),
    (dict(kind="SUN", energy=3.0, angle=0.0), 3 / PI),
    (dict(kind="AREA", energy=100.0, size=0.1, location=(0, 0, 4)), 100 / (PI ** 2 * 16)),
    (dict(kind="POINT", energy=100.0, location=(0, 0, 2), exposure=1.0, normalize=False),
     2 * 100 / (PI ** 2 * 4)),
], ids=["point", "spot", "sun", "area", "point-exposure-unnormalized"])
def test_analytic_light_units(scene, tmp_path, light, expected):
    px = _render_still(_lit_plane(scene, tmp_path, **light))["RGBA"]
    assert np.isfinite(px).all()
    assert px[..., :3].mean() == pytest.approx(expected, rel=0.02)
    assert px[..., 3].min() == pytest.approx(1.0)


def test_world_and_emission(scene, tmp_path):
    path = _lit_plane(scene, tmp_path)
    black_world(color=(1, 1, 1), strength=0.7)
    assert _render_still(path)["RGBA"][..., 0].mean() == pytest.approx(0.7, rel=0.02)
    m = _emission_material(2.5)
    black_world()
    bpy.data.objects["Plane"].data.materials[0] = m
    assert _render_still(path)["RGBA"][..., 0].mean() == pytest.approx(2.5, rel=1e-3)


def test_multilayer_passes(scene, tmp_path):
    path = _lit_plane(scene, tmp_path, kind="SUN", energy=1.0)
    setup_render(scene, 8, 8, samples=8, path=path, fmt="MULTILAYER")
    vl = scene.view_layers[0]
    vl.use_pass_z = True
    vl.use_pass_normal = True
    ch = _render_still(path)
    prefix = vl.name + "."
    combined = ch[prefix + "Combined"]
    assert combined.shape == (8, 8, 4) and np.isfinite(combined).all()
    depth = ch[prefix + "Depth.Z"]
    np.testing.assert_allclose(depth, 1.0, rtol=1e-3)
    normal = np.stack([ch[prefix + f"Normal.{c}"] for c in "XYZ"], axis=-1)
    np.testing.assert_allclose(normal, np.broadcast_to([0, 0, 1], normal.shape), atol=1e-4)
    np.testing.assert_allclose(ch[prefix + "Denoising Albedo"], 1.0, rtol=1e-3)
    dn = np.stack([ch[prefix + f"Denoising Normal.{c}"] for c in "XYZ"], axis=-1)
    np.testing.assert_allclose(dn, normal, atol=1e-6)


def test_denoising_passes_optional(scene, tmp_path):
    path = _lit_plane(scene, tmp_path, kind="SUN", energy=1.0)
    setup_render(scene, 8, 8, samples=2, path=path, fmt="MULTILAYER")
    scene.restir.use_denoising_passes = False
    ch = _render_still(path)
    assert not any("Denoising" in k for k in ch)


def test_film_transparent_and_partial_coverage(scene, tmp_path):
    black_world(color=(1, 1, 1), strength=1.0)
    add_mesh("Half", [(-1, -1, 0), (0, -1, 0), (0, 1, 0), (-1, 1, 0)], [(0, 1, 2, 3)],
             materials=[diffuse_material()])
    add_camera(location=(0, 0, 1), ortho_scale=1.0)
    path = tmp_path / "t.exr"
    setup_render(scene, 16, 8, samples=16, path=path)
    scene.render.film_transparent = True
    px = _render_still(path)["RGBA"]
    assert px[:, :6, 3].min() == pytest.approx(1.0)   # plane (left half)
    assert px[:, 10:, 3].max() == pytest.approx(0.0)  # background
    assert px[:, 10:, :3].max() == pytest.approx(0.0)


def test_resolution_percentage(scene, tmp_path):
    path = _lit_plane(scene, tmp_path, kind="SUN", energy=1.0)
    setup_render(scene, 40, 20, samples=1, path=path)
    scene.render.resolution_percentage = 50
    assert _render_still(path)["RGBA"].shape == (10, 20, 4)


BORDER = (0.25, 0.7, 0.1, 0.5)  # min_x, max_x, min_y, max_y


def _border_scene(scene, tmp_path, mode, light):
    black_world()
    # Tilted plane: depth changes linearly across the image, a deterministic check of offsets.
    ob = add_plane(size=20, material=diffuse_material())
    ob.rotation_euler = (0.4, 0.3, 0)
    add_light(**light)
    add_camera(location=(0, 0, 5), ortho_scale=4.0)
    path = tmp_path / "b.exr"
    setup_render(scene, 40, 30, samples=16, path=path, fmt="MULTILAYER")
    scene.restir.render_mode = mode
    scene.view_layers[0].use_pass_z = True
    # Depth is averaged over the filter-jittered samples, whose random numbers depend on the
    # pixel's place in the rendered window: a (nearly) point filter makes the depth exact, so the
    # crop offsets are checked to 0.2%.
    scene.render.filter_size = 0.01
    return path


def _set_border(scene):
    rd = scene.render
    rd.use_border = rd.use_crop_to_border = True
    rd.border_min_x, rd.border_max_x, rd.border_min_y, rd.border_max_y = BORDER
    x0, x1 = int(BORDER[0] * 40), int(BORDER[1] * 40)
    y0, y1 = int(BORDER[2] * 30), int(BORDER[3] * 30)
    return x0, x1, y0, y1


def _window(full, x0, x1, y0, y1):
    # EXR rows are top-first; the border is given bottom-up.
    return full[::-1][y0:y1, x0:x1][::-1]


def test_border_crop_matches_full_frame(scene, tmp_path):
    path = _border_scene(scene, tmp_path, "REFERENCE", dict(kind="SUN", energy=1.0))
    full = read_exr_depth(path)
    x0, x1, y0, y1 = _set_border(scene)
    crop = read_exr_depth(path)
    assert crop.shape == (y1 - y0, x1 - x0)
    np.testing.assert_allclose(crop, _window(full, x0, x1, y0, y1), rtol=2e-3)


def test_border_crop_restir_close_to_full_frame(scene, tmp_path):
    # ReSTIR: the border gets its own session (reservoirs sized to the window); without pixel
    # jitter the G-buffer is exact, and the lighting (a point light: a gradient over the window)
    # must agree with the full frame's window up to noise.
    path = _border_scene(scene, tmp_path, "RESTIR",
                         dict(kind="POINT", energy=2000.0, location=(1, 1, 3), shadow_soft_size=0.2))
    s = scene.restir
    s.frames, s.warmup_frames, s.pixel_jitter = 32, 2, False
    full_depth, full_rgb = read_exr_depth(path, rgb=True)
    x0, x1, y0, y1 = _set_border(scene)
    crop_depth, crop_rgb = read_exr_depth(path, rgb=True)
    assert crop_rgb.shape == (y1 - y0, x1 - x0, 3)
    assert np.isfinite(crop_rgb).all() and crop_rgb.min() >= 0
    np.testing.assert_allclose(crop_depth, _window(full_depth, x0, x1, y0, y1), rtol=2e-3)
    want = _window(full_rgb, x0, x1, y0, y1)
    # Different random numbers and reuse neighbourhoods: equal up to noise (measured over seeds
    # 0-3 at 32 frames: window means within 4% of the reference, row-profile correlation > 0.996).
    assert crop_rgb.mean() == pytest.approx(want.mean(), rel=0.06)
    rows_crop, rows_full = crop_rgb.mean(axis=(1, 2)), want.mean(axis=(1, 2))
    assert np.ptp(rows_full) > 0.5 * rows_full.mean()  # the window has a real gradient
    assert np.corrcoef(rows_crop, rows_full)[0, 1] > 0.98


def read_exr_depth(path, rgb=False):
    bpy.ops.render.render(write_still=True)
    ch = read_exr(path)
    depth = ch[next(k for k in ch if k.endswith("Depth.Z"))]
    if not rgb:
        return depth
    return depth, ch[next(k for k in ch if k.endswith("Combined"))][..., :3]


@pytest.mark.parametrize("persistent", [False, True], ids=["fresh-engine", "persistent-data"])
def test_animation_two_frames(scene, tmp_path, persistent):
    # Without persistent data Blender makes a new engine per frame; with it, one engine
    # instance renders both frames.
    _lit_plane(scene, tmp_path)
    scene.render.use_persistent_data = persistent
    ob = add_light(kind="SUN", energy=1.0)
    ob.data.keyframe_insert("energy", frame=1)
    ob.data.energy = 2.0
    ob.data.keyframe_insert("energy", frame=2)
    scene.frame_start, scene.frame_end = 1, 2
    scene.render.filepath = str(tmp_path / "f_####")
    bpy.ops.render.render(animation=True)
    a = read_exr(tmp_path / "f_0001.exr")["RGBA"]
    b = read_exr(tmp_path / "f_0002.exr")["RGBA"]
    assert a[..., 0].mean() == pytest.approx(1 / PI, rel=0.02)
    assert b[..., 0].mean() == pytest.approx(2 / PI, rel=0.02)


def test_deterministic_and_chunking_independent(scene, tmp_path, monkeypatch):
    black_world(color=(0.1, 0.1, 0.1))
    add_plane(material=diffuse_material((0.8, 0.5, 0.2)))
    add_light(kind="AREA", energy=500.0, size=2.0, location=(1, 0, 2))
    add_camera(location=(0, 0, 4), rotation=(0.3, 0, 0))
    path = tmp_path / "d.exr"
    setup_render(scene, 100, 70, samples=3, path=path)  # 4x3 = 12 tiles
    a = _render_still(path)["RGBA"]
    # One tile per native call instead of whole sweeps: same image, bit for bit.
    monkeypatch.setattr(engine_mod, "TARGET_CALL_SECONDS", 1e-9)
    b = _render_still(path)["RGBA"]
    np.testing.assert_array_equal(a, b)
    scene.restir.seed = 7
    c = _render_still(path)["RGBA"]
    assert not np.array_equal(a, c)
    assert np.isfinite(a).all() and a[..., :3].max() > 0


def test_nan_geometry_renders_finite_with_warning(scene, tmp_path, capfd):
    path = _lit_plane(scene, tmp_path, kind="SUN", energy=1.0)
    ob = add_mesh("Bad", [(0, 0, 0.5), (float("nan"), 0, 0.5), (0, 1, 0.5)], [(0, 1, 2)])
    assert ob
    px = _render_still(path)["RGBA"]
    assert np.isfinite(px).all()
    assert px[..., 0].mean() == pytest.approx(1 / PI, rel=0.02)
    out = capfd.readouterr()
    assert "non-finite" in (out.out + out.err)


def test_texture_warning_is_reported_once(scene, tmp_path, capfd):
    path = _lit_plane(scene, tmp_path, kind="SUN", energy=1.0)
    m = bpy.data.materials.new("Tex")
    p = m.node_tree.nodes["Principled BSDF"]
    m.node_tree.links.new(m.node_tree.nodes.new("ShaderNodeTexNoise").outputs[0],
                          p.inputs["Base Color"])
    bpy.data.objects["Plane"].data.materials[0] = m
    _render_still(path)
    out = capfd.readouterr()
    text = out.out + out.err
    assert text.count("Material 'Tex'") == 1, text


@pytest.mark.parametrize("mode", ["REFERENCE", "RESTIR"])
def test_two_view_layers(scene, tmp_path, mode):
    # render() runs once per view layer; each layer exports its own depsgraph (and in ReSTIR
    # mode gets its own session: suns are matched by key, never across layers).
    path = _lit_plane(scene, tmp_path, kind="SUN", energy=1.0)
    setup_render(scene, 8, 8, samples=4, path=path, fmt="MULTILAYER")
    scene.restir.render_mode = mode
    tol = 0.02
    if mode == "RESTIR":
        # One sun candidate per pixel and frame: unbiased but noisy (8x8 px, 16 frames: +-2.5%
        # over seeds), so more pixels; measured +-1.5% at 32x32.
        setup_render(scene, 32, 32, samples=4, path=path, fmt="MULTILAYER")
        tol = 0.03
    extra = bpy.data.collections.new("Extra")
    scene.collection.children.link(extra)
    sun2 = bpy.data.objects.new("Sun2", bpy.data.lights.new("Sun2", "SUN"))
    sun2.data.energy = 2.0
    extra.objects.link(sun2)
    second = scene.view_layers.new("Second")
    scene.view_layers[0].layer_collection.children["Extra"].exclude = True
    assert second.layer_collection.children["Extra"].exclude is False
    ch = _render_still(path)
    first_name = scene.view_layers[0].name
    a = ch[f"{first_name}.Combined"][..., 0].mean()
    b = ch["Second.Combined"][..., 0].mean()
    assert a == pytest.approx(1 / PI, rel=tol)
    assert b == pytest.approx(3 / PI, rel=tol)


def _record_stats(monkeypatch):
    texts = []
    real = engine_mod.RestirRenderEngine._stats

    def record(self, text, force=False):
        texts.append(text)
        real(self, text, force)

    monkeypatch.setattr(engine_mod.RestirRenderEngine, "_stats", record)
    # Every progress line reaches _stats (the rate limit is inside it).
    monkeypatch.setattr(engine_mod, "STATS_INTERVAL", 0.0)
    return texts


def test_stats_text(scene, tmp_path, monkeypatch):
    texts = _record_stats(monkeypatch)
    path = _lit_plane(scene, tmp_path, kind="SUN", energy=1.0)
    scene.restir.render_mode = "REFERENCE"
    scene.restir.samples = 4
    _render_still(path)
    assert any("Sample 1/4 | Time 00:" in t and " | Remaining 00:" in t for t in texts), texts
    assert re.search(r"\| Finished, sample 4/4 \| Time \d\d:\d\d\.\d\d \| 2 triangles, 1 light$",
                     texts[-1]), texts
    assert texts[0].startswith(f"{scene.name}, {scene.view_layers[0].name} | Exporting")


def test_stats_text_restir(scene, tmp_path, monkeypatch):
    texts = _record_stats(monkeypatch)
    path = _lit_plane(scene, tmp_path, kind="SUN", energy=1.0)
    s = scene.restir
    s.render_mode, s.frames, s.warmup_frames = "RESTIR", 3, 2
    _render_still(path)
    head = f"{scene.name}, {scene.view_layers[0].name} | "
    assert texts[0] == head + "Exporting scene", texts
    # ReSTIR iterations are "passes": "Frame" is Blender's animation frame.
    lines = [t for t in texts if " ms/pass" in t]
    progress = [t.split(" | ")[1] for t in lines]
    assert progress == ["Warm-up 1/2", "Warm-up 2/2", "Pass 1/3", "Pass 2/3", "Pass 3/3"], texts
    # Elapsed and remaining time, as Cycles shows them.
    assert all(re.fullmatch(r"Time \d\d:\d\d\.\d\d", t.split(" | ")[2]) for t in lines), texts
    assert all(re.fullmatch(r"Remaining \d\d:\d\d\.\d\d", t.split(" | ")[3]) for t in lines), texts
    assert lines[-1].split(" | ")[3] == "Remaining 00:00.00", texts
    assert all(t.endswith("ms/pass | 2 triangles, 1 light") for t in lines)
    assert re.fullmatch(re.escape(head) + r"Finished, 3/3 passes \| Time \d\d:\d\d\.\d\d \| "
                        r"2 triangles, 1 light", texts[-1]), texts
    assert not any("Frame" in t for t in texts), texts


@pytest.mark.parametrize("mode", ["REFERENCE", "RESTIR"])
def test_stats_do_not_count_the_world_as_a_light(scene, tmp_path, monkeypatch, mode):
    # The core turns a non-black world into a light; the user has one sun and one emissive plane
    # (2 emissive triangles, which the core counts as lights too).
    texts = _record_stats(monkeypatch)
    path = _lit_plane(scene, tmp_path, kind="SUN", energy=1.0)
    black_world(color=(0.2, 0.2, 0.2))
    add_mesh("Glow", [(0, 0, 0.5), (0.01, 0, 0.5), (0.01, 0.01, 0.5), (0, 0.01, 0.5)], [(0, 1, 2, 3)],
             materials=[_emission_material()])
    s = scene.restir
    s.render_mode, s.samples, s.frames, s.warmup_frames = mode, 1, 1, 0
    _render_still(path)
    assert texts[-1].endswith(" | 4 triangles, 3 lights"), texts
    black_world()
    _render_still(path)
    assert texts[-1].endswith(" | 4 triangles, 3 lights"), texts


def _restir_budget_scene(scene, tmp_path, frames, warmup, time_limit):
    path = _lit_plane(scene, tmp_path, kind="SUN", energy=1.0)
    setup_render(scene, 16, 16, path=path)
    s = scene.restir
    s.render_mode, s.frames, s.warmup_frames, s.time_limit = "RESTIR", frames, warmup, time_limit
    return path


def test_time_limit_stops_before_max_passes(scene, tmp_path, monkeypatch):
    texts = _record_stats(monkeypatch)
    path = _restir_budget_scene(scene, tmp_path, frames=65536, warmup=1, time_limit=0.5)
    px = _render_still(path)["RGBA"]
    stats = engine_mod.last_render_stats()
    # Counted from the render, not the clock: stopped early, after at least one averaged pass.
    assert 1 <= stats["frames"] < 65536, stats
    assert stats["time_limit_reached"] and stats["warmup_frames"] == 1, stats
    assert re.search(rf"Time limit reached, {stats['frames']}/65536 passes \| Time ", texts[-1]), texts
    assert np.isfinite(px).all()
    assert px[..., 0].mean() == pytest.approx(1 / PI, rel=0.05)


def test_time_limit_zero_renders_every_pass(scene, tmp_path):
    path = _restir_budget_scene(scene, tmp_path, frames=5, warmup=2, time_limit=0.0)
    _render_still(path)
    stats = engine_mod.last_render_stats()
    assert (stats["frames"], stats["warmup_frames"], stats["time_limit_reached"]) == (5, 2, False)


def test_time_limit_a_generous_budget_renders_every_pass(scene, tmp_path):
    path = _restir_budget_scene(scene, tmp_path, frames=3, warmup=1, time_limit=600.0)
    _render_still(path)
    stats = engine_mod.last_render_stats()
    assert (stats["frames"], stats["warmup_frames"], stats["time_limit_reached"]) == (3, 1, False)


def test_time_limit_smaller_than_one_pass_still_renders_one(scene, tmp_path):
    # The budget runs out during the warm-up: the rest of it is skipped and exactly one pass is
    # averaged, so the image is never empty.
    path = _restir_budget_scene(scene, tmp_path, frames=50, warmup=3, time_limit=1e-6)
    px = _render_still(path)["RGBA"]
    stats = engine_mod.last_render_stats()
    assert (stats["frames"], stats["warmup_frames"], stats["time_limit_reached"]) == (1, 1, True)
    assert np.isfinite(px).all() and px[..., 0].mean() > 0


def test_time_limit_reference_mode(scene, tmp_path, monkeypatch):
    texts = _record_stats(monkeypatch)
    path = _lit_plane(scene, tmp_path, kind="SUN", energy=1.0)
    s = scene.restir
    s.render_mode, s.samples, s.time_limit = "REFERENCE", 1 << 20, 0.3
    px = _render_still(path)["RGBA"]
    stats = engine_mod.last_render_stats()
    assert 1 <= stats["samples"] < 1 << 20 and stats["time_limit_reached"], stats
    assert f"Time limit reached, sample {stats['samples']}/{1 << 20} | Time " in texts[-1], texts
    assert px[..., 0].mean() == pytest.approx(1 / PI, rel=0.02)
    s.samples, s.time_limit = 3, 0.0
    _render_still(path)
    assert engine_mod.last_render_stats()["samples"] == 3


@pytest.mark.parametrize("jitter", [False, True], ids=["fixed-pixels", "jittered"])
def test_freeze_random_repeats_every_pass(scene, tmp_path, jitter):
    # Freeze Random (sample app): the same random numbers every pass. Without reuse (RIS) every
    # pass is then the same image, so the average of 4 passes equals a 1-pass render; without it
    # they differ. A soft area light over a plane gives per-pixel noise to compare.
    path = _lit_plane(scene, tmp_path, kind="AREA", energy=200.0, size=1.0, location=(0.02, 0, 0.3))
    setup_render(scene, 16, 16, path=path)
    s = scene.restir
    s.render_mode, s.warmup_frames, s.pixel_jitter, s.freeze_random = "RIS", 0, jitter, True
    p = native.restir_params(s)
    assert p.frame.freeze_random is True
    s.frames = 1
    one = _render_still(path)["RGBA"]
    s.frames = 4
    four = _render_still(path)["RGBA"]
    assert one[..., :3].std() > 0 and np.isfinite(four).all()
    np.testing.assert_allclose(four, one, rtol=1e-5, atol=1e-7)
    s.freeze_random = False
    unfrozen = _render_still(path)["RGBA"]
    assert np.abs(unfrozen[..., :3] - one[..., :3]).max() > 1e-3
    assert unfrozen[..., 0].mean() == pytest.approx(one[..., 0].mean(), rel=0.25)


def _emission_material(strength=1.0):
    m = bpy.data.materials.new("Glow")
    nt = m.node_tree
    nt.nodes.clear()
    e = nt.nodes.new("ShaderNodeEmission")
    e.inputs["Strength"].default_value = strength
    nt.links.new(e.outputs[0], nt.nodes.new("ShaderNodeOutputMaterial").inputs["Surface"])
    return m


@pytest.mark.parametrize("view,expected", [
    # Flat white plane facing +Z seen head-on from 1 unit: exact G-buffer views.
    ("NORMAL", (0.5, 0.5, 1.0)),
    ("ALBEDO", (1.0, 1.0, 1.0)),
    ("DEPTH", (0.5, 0.5, 0.5)),
    ("VISIBILITY", (1.0, 1.0, 1.0)),
    ("MOTION_VECTORS", (0.5, 0.5, 0.0)),
])
def test_debug_view_replaces_combined(scene, tmp_path, view, expected):
    path = _lit_plane(scene, tmp_path, kind="SUN", energy=3.0, angle=0.0)
    s = scene.restir
    s.frames, s.warmup_frames, s.pixel_jitter = 2, 1, False
    s.debug_view = view
    px = _render_still(path)["RGBA"]
    assert np.isfinite(px).all()
    np.testing.assert_allclose(px[..., :3].mean(axis=(0, 1)), expected, atol=1e-3)
    assert px[..., 3].min() == pytest.approx(1.0)


def test_debug_views_all_finite(scene, tmp_path):
    from restir_addon import native, properties
    path = _lit_plane(scene, tmp_path, kind="POINT", energy=100.0, location=(0, 0, 2))
    s = scene.restir
    s.frames, s.warmup_frames = 2, 2
    names = [i[0] for i in properties.DEBUG_VIEW_ITEMS if i[0] != "NONE"]
    assert set(names) == set(native.module().DebugView.__members__)
    shaded = _render_still(path)["RGBA"]
    for view in names:
        s.debug_view = view
        px = _render_still(path)["RGBA"]
        assert np.isfinite(px).all(), view
        assert not np.array_equal(px, shaded), view
    # M / max history: after 4 frames of a static view the history is long.
    s.debug_view = "RESERVOIR_M"
    assert _render_still(path)["RGBA"][..., 0].mean() > 0.1
    # Reference mode has no reservoirs: the debug view is ignored.
    s.render_mode = "REFERENCE"
    ref = _render_still(path)["RGBA"]
    assert ref[..., 0].mean() == pytest.approx(100 / (4 * PI ** 2 * 4), rel=0.05)


def _denormals_kept():
    return bool(np.array([1e-39], np.float32)[0] * np.float32(1.0) != 0)


def test_reference_render_keeps_caller_denormals(scene, tmp_path):
    path = _lit_plane(scene, tmp_path, kind="SUN", energy=1.0)
    scene.restir.render_mode = "RESTIR"
    _render_still(path)
    assert _denormals_kept()  # ReSTIR: frames run on a worker thread
    scene.restir.render_mode = "REFERENCE"
    _render_still(path)
    assert _denormals_kept()



@pytest.mark.parametrize("mode", ["REFERENCE_F12", "SESSION"])
def test_reference_light_tree_setting(scene, tmp_path, mode):
    """scene.restir.use_light_tree reaches Reference mode (F12 renderer, and the session that
    renders the viewport's Reference mode): a 10 W point light over a white plane, and 300 bright
    emissive triangles under the plane with 7e5 times its power. Power selection almost never
    picks the point light (black pixels); the tree knows the emitters are below the surface."""
    path = _lit_plane(scene, tmp_path, kind="POINT", energy=10.0, location=(0, 0, 2), shadow_soft_size=0.0)
    rng = np.random.default_rng(3)
    c = np.stack([rng.uniform(-20, 20, 300), rng.uniform(-20, 20, 300), rng.uniform(-10, -5, 300)], 1)
    v = (np.repeat(c, 3, axis=0) + rng.uniform(-0.5, 0.5, (900, 3))).tolist()
    add_mesh("Below", v, [(3 * i, 3 * i + 1, 3 * i + 2) for i in range(300)], materials=[_emission_material(1e4)])
    scene.restir.render_mode = "REFERENCE"
    scene.restir.samples = 8
    expected = 10.0 / (16 * PI ** 2)
    out = {}
    for tree in (True, False):
        scene.restir.use_light_tree = tree
        if mode == "SESSION":
            # The viewport's path: a RestirSession in Reference mode from the scene's settings.
            scene.render.engine = "RESTIR"
            from restir_addon.export import export_scene
            deps = bpy.context.evaluated_depsgraph_get()
            sd = export_scene(deps, 8, 8)
            P = native.restir_params(scene.restir, seed=0, threads=2, mode="REFERENCE")
            sess = native.restir_session(8, 8, P)
            sess.set_scene(native.build_native_scene(sd)[0])
            for _ in range(8):
                sess.render_frame()
            buf = np.empty(8 * 8 * 4, np.float32)
            sess.read_accumulated(buf)
            px = buf.reshape(8, 8, 4)
        else:
            px = _render_still(path)["RGBA"]
        assert np.isfinite(px).all()
        out[tree] = px[..., :3]
    assert scene.restir.bl_rna.properties["use_light_tree"].default is True
    assert out[True].mean() == pytest.approx(expected, rel=0.05)
    # The tree gives the point light nearly every sample: no noise to speak of. By power it has
    # a 1e-6 share and 64 pixels x 8 samples miss it.
    assert float(out[True].mean(-1).std()) < 0.01 * expected
    assert (out[True].max(-1) == 0.0).mean() == 0.0
    assert (out[False].max(-1) == 0.0).mean() > 0.9
