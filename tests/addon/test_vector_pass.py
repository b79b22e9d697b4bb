# The Vector pass (docs/passes.md, Vector) against Cycles' own Vector pass of the same scene in the
# same process: object motion, camera motion and an orthographic camera, plus a border render and
# the frame being restored after the previous/next frames were evaluated.
import math

import bpy
import numpy as np
import pytest

from restir_test_helpers import add_camera, add_cube, add_light, add_plane, requires_native, setup_render
from tests.harness.cycles import configure_cycles, read_exr

pytestmark = requires_native

W, H = 64, 48


def _linear(obj):
    """Linear interpolation on every keyframe (Blender 5.0 layered actions or the legacy list)."""
    ad = obj.animation_data
    action = ad.action
    curves = []
    if hasattr(action, "layers") and action.layers:
        for layer in action.layers:
            for strip in layer.strips:
                curves += list(strip.channelbag(ad.action_slot).fcurves)
    else:
        curves = list(action.fcurves)
    for fc in curves:
        for k in fc.keyframe_points:
            k.interpolation = "LINEAR"


def _key(obj, frames):
    """frames: {frame: (location, rotation_euler)}"""
    for f, (loc, rot) in frames.items():
        obj.location = loc
        obj.rotation_euler = rot
        obj.keyframe_insert("location", frame=f)
        obj.keyframe_insert("rotation_euler", frame=f)
    _linear(obj)


def _build(scene, case):
    add_plane("Back", size=40.0).rotation_euler = (math.pi / 2, 0, 0)
    bpy.data.objects["Back"].location = (0, 3, 0)
    cube = add_cube("Mover")
    spinner = add_cube("Spinner")
    spinner.scale = (0.6, 0.6, 0.6)
    add_light("SUN", energy=3.0, rotation=(1.0, 0.2, 0.3))
    cam = add_camera(location=(0, -10, 0), rotation=(math.pi / 2, 0, 0),
                     **({"type": "ORTHO", "ortho_scale": 9.0} if case == "ortho" else {}))
    if case in ("object", "ortho"):
        _key(cube, {1: ((-1.5, 0, -0.6), (0, 0, 0)), 3: ((0.5, 0.4, 0.4), (0, 0, 0))})
        _key(spinner, {1: ((2.2, -1, 1.2), (0, 0, -0.3)), 3: ((2.2, -1, 1.2), (0, 0, 0.3))})
    else:  # the camera dollies sideways and pans; the objects stand still
        cube.location = (-0.5, 0, -0.1)
        spinner.location = (2.2, -1, 1.2)
        _key(cam, {1: ((-0.6, -10, 0.2), (math.pi / 2, 0, 0.04)),
                   3: ((0.6, -10.5, -0.2), (math.pi / 2 + 0.02, 0, -0.04))})
    scene.frame_set(2)
    vl = scene.view_layers[0]
    vl.use_pass_vector = True
    scene.render.use_motion_blur = False  # Cycles writes the Vector pass only without it
    return vl


def _render(scene, engine, path):
    scene.render.engine = engine
    s = scene.render.image_settings
    s.media_type = "MULTI_LAYER_IMAGE"
    s.file_format = "OPEN_EXR_MULTILAYER"
    s.color_depth = "32"
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    return read_exr(str(path))  # row 0 = bottom


def _spread(v, r=2):
    """Largest change of the vector field between a pixel and the pixels within r of it (px): the
    pixel filter (Blackman-Harris, 1.5 px) reaches 2 pixel centres away."""
    pad = np.pad(v, ((r, r), (r, r), (0, 0)), mode="edge")
    spread = np.zeros(v.shape[:2])
    for dy in range(2 * r + 1):
        for dx in range(2 * r + 1):
            spread = np.maximum(spread, np.abs(pad[dy:dy + v.shape[0], dx:dx + v.shape[1]] - v).max(-1))
    return spread


@pytest.mark.parametrize("case", ["object", "camera", "ortho"])
def test_vector_pass_matches_cycles(scene, tmp_path, case):
    vl = _build(scene, case)
    setup_render(scene, W, H, samples=4)
    scene.restir.render_mode = "RESTIR"
    scene.restir.frames = 1
    configure_cycles(scene, 16, 0)
    cyc = _render(scene, "CYCLES", tmp_path / "cycles.exr")["Vector"]
    assert scene.frame_current == 2
    ours = _render(scene, "RESTIR", tmp_path / "restir.exr")
    assert scene.frame_current == 2, "the previous/next frame evaluation must restore the frame"
    v = ours["Vector"]
    assert v.shape == (H, W, 4) and cyc.shape == (H, W, 4)
    assert np.isfinite(v).all()
    # The scene really moves: several pixels per frame somewhere, zero on the static backdrop.
    speed = np.abs(cyc).max(-1)
    assert speed.max() > 3.0, f"Cycles shows no motion ({speed.max():.3f} px)"
    # Interior pixels: no jump of the field in the 3x3 neighbourhood (no silhouette through them;
    # camera motion and rotation make it vary smoothly, by up to ~0.2 px per pixel).
    spread = _spread(cyc)
    inner = spread < 0.25
    assert inner.mean() > 0.5
    err = np.abs(v - cyc).max(-1)
    # There both average the same smooth field over the pixel filter, Cycles over 16 samples and
    # this pass over 4 stratified rays: they differ by a fraction of the local variation.
    allowed = 0.02 + 0.5 * spread
    assert (err[inner] <= allowed[inner]).all(), \
        f"interior error {err[inner].max():.4f} px (case {case}), worst excess {(err - allowed)[inner].max():.4f}"
    # Where the field is constant (translation, orthographic view): equal up to float rounding.
    flat = spread < 1e-4
    if flat.mean() > 0.2:
        assert err[flat].max() < 0.01
    # Silhouette pixels average different surfaces (Cycles over its 16 samples, ours over 4 rays):
    # most still agree to a pixel.
    assert (err[~inner] < 1.0).mean() > 0.8, f"{(err[~inner] >= 1.0).sum()} edge pixels off by > 1 px"
    # ... and on average, because both average over the same pixel filter (rays through pixel
    # centres only: 0.14 and 0.16 of the edge speed for the object and ortho cases, against 0.06
    # and 0.08 with the filter).
    assert err[~inner].mean() < 0.1 * speed[~inner].mean()
    if case == "camera":
        assert (speed > 0.5).mean() > 0.9  # a moving camera moves (nearly) everything
    else:
        static = (speed == 0) & (spread == 0)
        assert static.mean() > 0.3 and np.abs(v[static]).max() < 1e-4


def test_vector_pass_of_a_border_render_is_the_full_frame_window(scene, tmp_path):
    vl = _build(scene, "object")
    setup_render(scene, W, H, samples=4)
    scene.restir.frames = 1
    full = _render(scene, "RESTIR", tmp_path / "full.exr")["Vector"]
    rd = scene.render
    rd.use_border, rd.use_crop_to_border = True, True
    rd.border_min_x, rd.border_max_x = 0.25, 0.75
    rd.border_min_y, rd.border_max_y = 0.5, 1.0
    crop = _render(scene, "RESTIR", tmp_path / "crop.exr")["Vector"]
    x0, y0 = int(0.25 * W), int(0.5 * H)
    window = full[y0:y0 + crop.shape[0], x0:x0 + crop.shape[1]]
    assert crop.shape[:2] == (H // 2, W // 2)
    inner = _spread(window) < 1e-4
    assert inner.mean() > 0.3
    np.testing.assert_allclose(crop[inner], window[inner], atol=1e-3)


def test_previous_and_next_frames_are_evaluated_only_for_the_vector_pass(scene, tmp_path, monkeypatch):
    from restir_addon import engine as engine_mod
    vl = _build(scene, "object")
    setup_render(scene, W, H, samples=4)
    scene.restir.frames = 1
    calls = []
    real = engine_mod.RestirRenderEngine._vector_pass

    def spy(self, *args, **kw):
        calls.append(args)
        return real(self, *args, **kw)

    monkeypatch.setattr(engine_mod.RestirRenderEngine, "_vector_pass", spy)
    vl.use_pass_vector = False
    out = _render(scene, "RESTIR", tmp_path / "none.exr")
    assert "Vector" not in out and not calls
    vl.use_pass_vector = True
    out = _render(scene, "RESTIR", tmp_path / "vec.exr")
    assert "Vector" in out and len(calls) == 1
    assert scene.frame_current == 2


def test_animation_render_writes_each_frames_vectors(scene, tmp_path):
    """blender -a: every frame gets its own vectors (the cube moves at a constant speed, so each
    frame's pass is the same where the cube is) and the animation still walks its frames."""
    _build(scene, "object")
    setup_render(scene, W, H, samples=4)
    scene.restir.frames = 1
    scene.frame_start, scene.frame_end = 2, 3
    s = scene.render.image_settings
    s.media_type = "MULTI_LAYER_IMAGE"
    s.file_format = "OPEN_EXR_MULTILAYER"
    s.color_depth = "32"
    scene.render.filepath = str(tmp_path / "anim_####")
    scene.render.use_file_extension = True
    bpy.ops.render.render(animation=True)
    vs = [read_exr(str(tmp_path / f"anim_{f:04d}.exr"))["Vector"] for f in (2, 3)]
    # Frame 3 is the last keyframe: the F-curves hold after it, so its "next" half is exactly 0
    # while frame 2's is not; both came from somewhere.
    assert np.abs(vs[0][..., 2:]).max() > 3.0
    assert (vs[1][..., 2:] == 0).all()
    assert np.abs(vs[0][..., :2]).max() > 3.0 and np.abs(vs[1][..., :2]).max() > 3.0
    assert scene.frame_current == 2
