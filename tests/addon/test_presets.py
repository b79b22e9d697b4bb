# Quality presets: restir.apply_preset, the shipped preset files (Blender's preset menu) and
# user presets from AddPresetBase all come from operators.QUALITY_PRESETS.
import os

import bpy
import numpy as np
import pytest

from restir_addon import native, operators
from restir_test_helpers import (add_camera, add_cube, add_light, add_plane, black_world,
                                 diffuse_material, read_exr, requires_native, setup_render)

PRESETS = list(operators.PRESET_LABELS)


def _state(settings):
    out = {}
    for path in operators.quality_paths():
        obj, name = operators._get(settings, path)
        out[path] = getattr(obj, name)
    return out


def _same(a, b):
    assert a.keys() == b.keys()
    for k in a:
        if isinstance(a[k], float):
            assert a[k] == pytest.approx(b[k], rel=1e-6), k
        else:
            assert a[k] == b[k], k


# What each preset must set (the sample app's presets, docs/rtxdi-notes.md, mapped onto the core).
EXPECTED = {
    "FAST": {"checkerboard": "BLACK", "presampling.local_light_sampling": "POWER_TILES",
             "initial.num_local_light_samples": 4, "initial.num_brdf_samples": 0,
             "temporal.bias_correction": "OFF", "spatial.bias_correction": "OFF",
             "temporal.enable_boiling_filter": True, "spatial.num_disocclusion_boost_samples": 2,
             "shading.discard_invisible_samples": True, "shading.reuse_final_visibility": True,
             "render_mode": "RESTIR"},
    # The defaults: RTXDI's, except Ray Traced bias correction and no final-visibility reuse
    # (docs/settings.md lists the departures and why).
    "MEDIUM": {"checkerboard": "OFF", "initial.num_local_light_samples": 8,
               "initial.num_brdf_samples": 1, "temporal.bias_correction": "RAY_TRACED",
               "spatial.bias_correction": "RAY_TRACED", "temporal.enable_boiling_filter": True,
               "shading.reuse_final_visibility": False,
               "render_mode": "RESTIR", "resampling_mode": "TEMPORAL_SPATIAL"},
    "HIGH": {"checkerboard": "OFF", "temporal.bias_correction": "RAY_TRACED",
             "spatial.bias_correction": "RAY_TRACED", "temporal.enable_boiling_filter": False,
             "shading.reuse_final_visibility": False, "shading.discard_invisible_samples": False,
             "initial.num_local_light_samples": 16, "spatial.num_samples": 4,
             # Permutation sampling on: off raised High's F12 error 1.5x (docs/settings.md).
             "temporal.enable_permutation_sampling": True,
             "render_mode": "RESTIR"},
    "REFERENCE": {"render_mode": "REFERENCE", "resampling_mode": "NONE",
                  "presampling.local_light_sampling": "UNIFORM",
                  "initial.num_local_light_samples": 16, "initial.num_infinite_light_samples": 16},
}


@pytest.mark.parametrize("preset", PRESETS)
def test_apply_preset_operator_sets_expected_values(scene, preset):
    s = scene.restir
    # Start from another preset so every value has to be written.
    bpy.ops.restir.apply_preset(preset="FAST" if preset != "FAST" else "HIGH")
    assert bpy.ops.restir.apply_preset(preset=preset) == {"FINISHED"}
    state = _state(s)
    for path, value in EXPECTED[preset].items():
        assert state[path] == value, (preset, path)
    _same(state, operators.preset_values(preset))
    assert bpy.types.RESTIR_PT_quality_presets.bl_label == operators.PRESET_LABELS[preset]


def test_presets_leave_budget_and_scene_settings_alone(scene):
    s = scene.restir
    s.frames, s.warmup_frames, s.samples, s.seed, s.time_limit = 7, 3, 99, 5, 12.5
    s.debug_view, s.use_roughness_override = "AGE", True
    for preset in PRESETS:
        bpy.ops.restir.apply_preset(preset=preset)
    assert (s.frames, s.warmup_frames, s.samples, s.seed, s.time_limit) == (7, 3, 99, 5, 12.5)
    assert s.debug_view == "AGE" and s.use_roughness_override


@requires_native
def test_medium_is_the_native_default(scene):
    # Medium = the property defaults = the native defaults (rn.RestirParams()).
    s = scene.restir
    _same(_state(s), operators.preset_values("MEDIUM"))  # a fresh scene is at Medium
    assert operators.QUALITY_PRESETS["MEDIUM"] == {}
    bpy.ops.restir.apply_preset(preset="HIGH")
    bpy.ops.restir.apply_preset(preset="MEDIUM")
    p = native.restir_params(s)
    d = native.module().RestirParams()
    for group in ("presampling", "initial", "temporal", "spatial", "shading", "frame"):
        a, b = getattr(p, group), getattr(d, group)
        for field in native.native_fields(type(b).__name__):
            if group == "frame" and field in {"seed", "threads", "filter_width", "film_transparent"}:
                continue
            assert getattr(a, field) == pytest.approx(getattr(b, field)) \
                if isinstance(getattr(b, field), float) else getattr(a, field) == getattr(b, field), \
                (group, field)


def test_preset_keys_are_real_settings(scene):
    paths = set(operators.quality_paths())
    for preset, values in operators.QUALITY_PRESETS.items():
        assert set(values) <= paths, (preset, set(values) - paths)
    for path in paths:
        obj, name = operators._get(scene.restir, path)
        assert name in obj.bl_rna.properties, path


def test_shipped_preset_files_call_the_operator(scene):
    # One source of truth: each shipped file only calls restir.apply_preset; they are exactly
    # what write_preset_files() generates.
    d = operators.preset_dir()
    assert d in [os.path.normpath(p) for p in bpy.utils.preset_paths(operators.PRESET_SUBDIR)]
    files = sorted(f for f in os.listdir(d) if f.endswith(".py"))
    assert files == sorted(f"{label}.py" for label in operators.PRESET_LABELS.values())
    for preset, label in operators.PRESET_LABELS.items():
        with open(os.path.join(d, f"{label}.py"), encoding="utf-8") as f:
            assert f.read() == operators.preset_file_text(preset)


@pytest.mark.parametrize("preset", PRESETS)
def test_preset_menu_file_applies_the_same_values(scene, preset):
    bpy.ops.restir.apply_preset(preset="HIGH" if preset == "FAST" else "FAST")
    path = bpy.utils.preset_find(operators.PRESET_LABELS[preset], operators.PRESET_SUBDIR)
    assert path
    assert bpy.ops.script.execute_preset(filepath=path, menu_idname=operators.PRESET_MENU) == \
        {"FINISHED"}
    _same(_state(scene.restir), operators.preset_values(preset))


def test_user_preset_round_trip(scene):
    # Add Preset (AddPresetBase) writes every quality setting; executing it restores them.
    s = scene.restir
    bpy.ops.restir.apply_preset(preset="FAST")
    s.spatial.sampling_radius = 12.0
    s.presampling.tile_count = 64
    want = _state(s)
    assert bpy.ops.restir.quality_preset_add(name="RTTestPreset") == {"FINISHED"}
    path = bpy.utils.preset_find("RTTestPreset", operators.PRESET_SUBDIR)
    try:
        assert path and os.path.exists(path)
        bpy.ops.restir.apply_preset(preset="HIGH")
        bpy.ops.script.execute_preset(filepath=path, menu_idname=operators.PRESET_MENU)
        _same(_state(s), want)
    finally:
        if path and os.path.exists(path):
            os.remove(path)


def _small_scene(scene, tmp_path):
    black_world(color=(0.05, 0.05, 0.05))
    add_plane(material=diffuse_material((0.8, 0.7, 0.6)))
    add_cube(location=(0, 0, 1)).scale = (0.4, 0.4, 0.4)
    add_light(kind="AREA", energy=200.0, size=1.0, location=(1, 0.5, 3))
    add_light(kind="POINT", energy=200.0, location=(-2, -1, 2), shadow_soft_size=0.3)
    add_light(kind="SUN", energy=0.5)
    add_camera(location=(0, -6, 5), rotation=(0.9, 0, 0))
    path = tmp_path / "p.exr"
    setup_render(scene, 24, 16, samples=4, path=path)
    scene.restir.frames, scene.restir.warmup_frames = 2, 1
    return path


@requires_native
@pytest.mark.parametrize("preset", PRESETS)
def test_f12_with_each_preset_writes_finite_image(scene, tmp_path, preset):
    path = _small_scene(scene, tmp_path)
    bpy.ops.restir.apply_preset(preset=preset)
    bpy.ops.render.render(write_still=True)
    px = read_exr(path)["RGBA"]
    assert px.shape == (16, 24, 4)
    assert np.isfinite(px).all()
    assert px[..., :3].mean() > 0.05, preset
    assert (px[..., :3].reshape(-1, 3).max(axis=1) > 0).mean() > 0.9, preset  # not black


@requires_native
@pytest.mark.parametrize("preset", PRESETS)
def test_animation_with_each_preset_writes_every_frame(scene, tmp_path, preset):
    _small_scene(scene, tmp_path)
    bpy.ops.restir.apply_preset(preset=preset)
    scene.frame_start, scene.frame_end = 1, 2
    scene.render.filepath = str(tmp_path / "anim_####")
    bpy.ops.render.render(animation=True)
    for f in (1, 2):
        path = tmp_path / f"anim_{f:04d}.exr"
        assert path.exists(), (preset, f)
        px = read_exr(path)["RGBA"]
        assert px.shape == (16, 24, 4)
        assert np.isfinite(px).all()
        assert px[..., :3].mean() > 0.05, (preset, f)
