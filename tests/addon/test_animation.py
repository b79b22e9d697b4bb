# Animation renders in RESTIR mode: one ReSTIR session is kept across the frames of
# render(animation=True) (frame N reuses frame N-1's reservoirs), and each output frame's error
# against a converged reference of that frame is measured with and without temporal reuse.
#
# Scene: 24 coloured point lights over a white floor with three boxes; one light flies across
# the floor and the camera pans (both keyframed). frames=1 per output frame, warm-up 2.
import math

import bpy
import numpy as np
import pytest

from restir_addon import engine as engine_mod
from restir_test_helpers import add_camera, add_light, add_mesh, add_plane, black_world, \
    diffuse_material, read_exr, requires_native, run_subprocess, setup_render

pytestmark = requires_native

W, H = 64, 48
N = 5  # frames 1..N
BOX_FACES = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]


def build_animation(scene):
    black_world()
    white = diffuse_material()
    add_plane(size=12.0, material=white)
    for i, (x, y) in enumerate([(0, 0), (-2, 1), (1.5, -1.2)]):
        add_mesh(f"Box{i}", [(a, b, c) for a in (-.4, .4) for b in (-.4, .4) for c in (0, 1)],
                 BOX_FACES, location=(x, y, 0), materials=[white])
    rng = np.random.default_rng(1)
    lights = []
    for i in range(24):
        p = (rng.uniform(-4, 4), rng.uniform(-3, 3), rng.uniform(2.5, 4.2))
        lo = add_light("POINT", energy=float(rng.uniform(20, 120)), location=p,
                       shadow_soft_size=0.1, name=f"L{i:02d}")
        lo.data.color = tuple(rng.uniform(0.3, 1.0, 3))
        lights.append(lo)
    mover = lights[0]
    cam = add_camera(location=(0, 0, 10))
    for f in range(1, N + 1):
        mover.location = (-3 + 1.2 * f, 0.5, 1.5)
        mover.keyframe_insert("location", frame=f)
        cam.location = (0.15 * f, 0.05 * f, 10)
        cam.keyframe_insert("location", frame=f)
    setup_render(scene, W, H)
    scene.frame_start, scene.frame_end = 1, N
    s = scene.restir
    s.render_mode = "RESTIR"
    s.frames = 1
    s.warmup_frames = 2
    s.seed = 3
    # RTXDI's 32 px radius is meant for ~1080p; at 64x48 it spans the image (docs/viewport.md).
    s.spatial.sampling_radius = 4.0
    return mover, cam


class FrameLog:
    """render_post handler: per output frame, the engine's last ReSTIR stats and kept session."""

    def __init__(self):
        self.rows = []
        self.sessions = []  # the kept sessions themselves: held, their ids cannot be reused

    def __call__(self, scene, *args):
        cache = engine_mod._SESSIONS
        self.sessions.append(cache.session)
        self.rows.append(dict(frame=scene.frame_current,
                              stats=engine_mod.last_render_stats(),
                              session=id(cache.session) if cache.session is not None else None,
                              kept_frame=cache.frame))

    def __enter__(self):
        bpy.app.handlers.render_post.append(self)
        return self

    def __exit__(self, *exc):
        bpy.app.handlers.render_post.remove(self)


def render_animation(scene, tmp_path, tag):
    scene.render.filepath = str(tmp_path / f"{tag}_####")
    with FrameLog() as log:
        bpy.ops.render.render(animation=True)
    images = [read_exr(tmp_path / f"{tag}_{f:04d}.exr")["RGBA"][..., :3] for f in range(1, N + 1)]
    return images, log.rows


def rel_rmse(img, ref):
    return float(np.sqrt(((img - ref) ** 2).mean()) / ref.mean())


def _check_one_session(rows):
    assert [r["frame"] for r in rows] == list(range(1, N + 1))
    # One native session, handed from frame to frame ...
    assert len({r["session"] for r in rows}) == 1 and rows[0]["session"] is not None
    assert [r["kept_frame"] for r in rows] == list(range(1, N + 1))
    # ... and frame N reuses frame N-1 (frames after the first get no warm-up of their own).
    for r in rows[1:]:
        assert r["stats"]["temporal_reused"] > 0.5 * W * H
        assert r["stats"]["frames"] == 1


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """Converged REFERENCE render of every frame (256 spp), shared by the tests here."""
    tmp = tmp_path_factory.mktemp("anim_ref")
    bpy.ops.wm.read_factory_settings(use_empty=True)
    sc = bpy.context.scene
    build_animation(sc)
    sc.restir.render_mode = "REFERENCE"
    sc.restir.samples = 256
    images, _ = render_animation(sc, tmp, "ref")
    return images


SEEDS = tuple(range(3, 11))  # 8 seeds; the whole module takes ~20 s


@pytest.fixture(scope="module")
def runs(tmp_path_factory, reference):
    """The animation rendered with temporal reuse, without it (spatial still on) and RIS only,
    once per seed; per-frame errors against the reference (root of the mean squared error over
    the seeds: one 64x48 frame is a noisy estimate of a frame's error), printed once."""
    tmp = tmp_path_factory.mktemp("anim_runs")
    out = {}
    # The history-confidence variants use power light tiles (the default until light cells): with
    # light cells the initial samples near the flying light are good enough that no temporal reuse
    # beats reuse on RMSE (mean of frames 2-5: 0.423 against 0.476; MAE 0.299 against 0.304;
    # light_change_sensitivity 50 or 200: 0.461 / 0.459), which is not what these tests are about.
    # The "cells" variants record what the default does (docs/light-cells.md).
    variants = [("reuse", {}),  # Ray traced bias correction, permutation sampling on
                ("no temporal", {"max_history_length": 0}),  # temporal off, spatial on
                ("RIS only", {"resampling_mode": "NONE"}),
                # The unbiased configuration (the High preset's reuse settings).
                ("reuse RT", {"ray_traced": True}),
                # RTXDI's SDK defaults (Basic bias correction, final-visibility reuse).
                ("reuse Basic", {"basic": True}),
                ("no temporal RT", {"ray_traced": True, "max_history_length": 0}),
                ("cells reuse", {"cells": True}), ("cells no temporal", {"cells": True, "max_history_length": 0})]
    for name, kw in variants:
        mse, mae, bias, first = np.zeros(N), np.zeros(N), np.zeros(N), None
        for seed in SEEDS:
            bpy.ops.wm.read_factory_settings(use_empty=True)
            sc = bpy.context.scene
            build_animation(sc)
            sc.restir.seed = seed
            if not kw.get("cells"):
                sc.restir.presampling.local_light_sampling = "POWER_TILES"
            if "max_history_length" in kw:
                sc.restir.temporal.max_history_length = kw["max_history_length"]
            if "resampling_mode" in kw:
                sc.restir.resampling_mode = kw["resampling_mode"]
            if kw.get("ray_traced"):
                sc.restir.temporal.bias_correction = "RAY_TRACED"
                sc.restir.spatial.bias_correction = "RAY_TRACED"
                sc.restir.temporal.enable_permutation_sampling = False
                sc.restir.shading.reuse_final_visibility = False
            if kw.get("basic"):
                sc.restir.temporal.bias_correction = "BASIC"
                sc.restir.spatial.bias_correction = "BASIC"
                sc.restir.shading.reuse_final_visibility = True
            images, rows = render_animation(sc, tmp, f"{name.replace(' ', '_')}_{seed}")
            if first is None:
                first = dict(images=images, rows=rows)
            for f, (i, r) in enumerate(zip(images, reference)):
                mse[f] += ((i - r) ** 2).mean() / r.mean() ** 2 / len(SEEDS)
                mae[f] += rel_mae(i, r) / len(SEEDS)
                bias[f] += float(i.mean() / r.mean()) / len(SEEDS)
        out[name] = dict(first, rmse=list(np.sqrt(mse)), mae=list(mae), bias=list(bias))
    print(f"\nper-frame error vs. 256 spp reference (frames=1, warm-up 2, seeds {SEEDS}): "
          "relative RMSE / relative MAE / mean ratio")
    print("frame " + "".join(f"{k:>26}" for k in out))
    for f in range(N):
        print(f"{f + 1:5d} " + "".join(
            f"{v['rmse'][f]:10.3f}{v['mae'][f]:8.3f}{v['bias'][f]:8.3f}" for v in out.values()))
    print("mean 2..N " + "  ".join(
        f"{k}: rmse {np.mean(v['rmse'][1:]):.3f} mae {np.mean(v['mae'][1:]):.3f}"
        for k, v in out.items()))
    return out


def rel_mae(img, ref):
    return float(np.abs(img - ref).mean() / ref.mean())


def test_animation_keeps_one_session(runs):
    _check_one_session(runs["reuse"]["rows"])
    # The core saw the moved light in every reused frame (and nothing changed within frame 1).
    rows = runs["reuse"]["rows"]
    assert rows[0]["stats"]["history_reduced"] == 0
    assert all(r["stats"]["history_reduced"] > 0 for r in rows[1:])
    assert all(r["stats"]["temporal_reused"] == 0 for r in runs["no temporal"]["rows"])
    for v in runs.values():
        assert all(np.isfinite(i).all() for i in v["images"])


def test_temporal_reuse_lowers_mean_absolute_error(runs):
    with_, without = runs["reuse"]["mae"][1:], runs["no temporal"]["mae"][1:]
    assert np.mean(with_) < np.mean(without)
    assert np.mean(runs["no temporal"]["mae"][1:]) < np.mean(runs["RIS only"]["mae"][1:])


# Frames 2..5 each reuse the previous frame while the light flies 1.2 m per frame and the
# camera pans. Before the history confidence (temporal.light_change_sensitivity, 0 = RTXDI)
# frames 4-5 were worse with reuse and the ray-traced variant on every frame. Measured with the
# albedo-demodulated channel-mean target (2026-12-24, 8 seeds), relative RMSE of frames 2-5:
# default reuse 0.504/0.476/0.404/0.399 against 0.500/0.494/0.429/0.422 without temporal reuse,
# Ray Traced 0.482/0.448/0.367/0.360 against the same. Frame 2 of the default is a tie on RMSE (the
# box top under the light dominates it, and no history helps there); with the luminance target it
# was a little better. So per frame the RMSE may not be worse by more than 2 %, and over frames
# 2-5 it must be lower; the MAE below must be lower on every frame.
@pytest.mark.parametrize("variant", ["", " RT"])
def test_temporal_reuse_lowers_every_frames_error(runs, variant):
    with_, without = runs["reuse" + variant]["rmse"][1:], runs["no temporal" + variant]["rmse"][1:]
    assert all(a < 1.02 * b for a, b in zip(with_, without)), (with_, without)
    assert np.mean(with_) < 0.985 * np.mean(without), (with_, without)  # measured 0.967 (default), 0.90 (RT)
    # The RMSE is dominated by the box top the light passes 0.5 m above (no history helps
    # there); the mean absolute error shows the gain everywhere else.
    # Measured with the Ray traced defaults (8 seeds): MAE 0.312/0.319/0.293/0.291 against
    # 0.343/0.346/0.331/0.334 without temporal reuse (9-13 % lower); the earlier Basic defaults
    # gained more than 10 %.
    with_, without = runs["reuse" + variant]["mae"][1:], runs["no temporal" + variant]["mae"][1:]
    assert all(a < 0.95 * b for a, b in zip(with_, without)), (with_, without)


def test_light_cells_in_an_animation(runs):
    # The default light cells: unbiased with reuse, and better initial samples than power tiles
    # (no temporal reuse, mean relative RMSE of frames 2-5: 0.423 against 0.492).
    assert all(abs(b - 1.0) < 0.03 for b in runs["cells reuse"]["bias"]), runs["cells reuse"]["bias"]
    assert np.mean(runs["cells no temporal"]["rmse"][1:]) < 0.92 * np.mean(runs["no temporal"]["rmse"][1:])
    assert np.mean(runs["cells no temporal"]["mae"][1:]) < 0.92 * np.mean(runs["no temporal"]["mae"][1:])


def test_unbiased_temporal_reuse_keeps_brightness(runs):
    assert all(abs(b - 1.0) < 0.03 for b in runs["reuse RT"]["bias"]), runs["reuse RT"]["bias"]


def test_basic_bias_correction_darkening_is_bounded(runs):
    # BASIC (the SDK default) assumes visibility in its MIS weights: darker near shadows, a bias
    # that compounds through the history. Measured mean ratio 0.94-0.97 here (0.92 by frame 4
    # at full history confidence); RAY_TRACED is unbiased (docs/restir-validation.md).
    assert all(0.92 < b < 1.01 for b in runs["reuse Basic"]["bias"]), runs["reuse Basic"]["bias"]


def test_default_reuse_keeps_brightness(runs):
    # The defaults use Ray traced bias correction: within 3 % like the unbiased configuration.
    assert all(abs(b - 1.0) < 0.03 for b in runs["reuse"]["bias"]), runs["reuse"]["bias"]


def test_persistent_data_keeps_the_session_too(scene, tmp_path):
    build_animation(scene)
    a, rows_a = render_animation(scene, tmp_path, "fresh")
    scene.render.use_persistent_data = True
    b, rows_b = render_animation(scene, tmp_path, "persistent")
    _check_one_session(rows_b)
    # Same seeds, same history: the persistent-data path renders the same frames.
    for x, y in zip(a, b):
        np.testing.assert_allclose(x, y, rtol=1e-5, atol=1e-6)


def test_command_line_animation_equivalent(scene, tmp_path):
    """`blender -b anim.blend -E RESTIR -o //out/f_#### -F OPEN_EXR -s 1 -e N -a`, written with
    the bpy module (docs/viewport.md, section 6): a fresh process registers the add-on, opens the
    file and renders the range."""
    build_animation(scene)
    blend = tmp_path / "anim.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(blend), copy=True)
    code = f"""
import bpy, restir_addon
restir_addon.register()
bpy.ops.wm.open_mainfile(filepath={str(blend)!r})
sc = bpy.context.scene
assert sc.render.engine == "RESTIR", sc.render.engine
assert sc.restir.frames == 1 and sc.restir.warmup_frames == 2
sc.frame_start, sc.frame_end = 1, {N}
sc.render.filepath = "//out/f_####"
sc.render.image_settings.file_format = "OPEN_EXR"
from restir_addon import engine
seen = []
bpy.app.handlers.render_post.append(
    lambda s, *a: seen.append(engine.last_render_stats().get("temporal_reused", 0)))
bpy.ops.render.render(animation=True)
print("REUSED", seen)
print("RELEASED", engine._SESSIONS.session is None)
"""
    r = run_subprocess(code, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    # The session kept for a next frame is let go when the job ends (render_complete), so the
    # interpreter exits with no native object alive: nanobind would list each one as "leaked".
    assert "RELEASED True" in r.stdout
    assert "leaked" not in r.stdout + r.stderr, (r.stdout + r.stderr)[-2000:]
    files = sorted((tmp_path / "out").glob("f_*.exr"))
    assert [f.name for f in files] == [f"f_{i:04d}.exr" for i in range(1, N + 1)]
    for f in files:
        img = read_exr(f)["RGBA"]
        assert img.shape == (H, W, 4) and np.isfinite(img).all() and img[..., :3].mean() > 0
    reused = [int(x) for x in r.stdout.split("REUSED [")[1].split("]")[0].split(",")]
    assert all(x > 0 for x in reused[1:])
    assert math.isfinite(sum(reused))


def test_chunked_farm_render_matches_one_continuous_render(runs, reference, tmp_path):
    """A render farm splits an animation into chunks (`blender -b f.blend -E RESTIR -s 3 -e 5 -a`
    on another machine): each chunk starts without history, with the warm-up frames of a first
    frame. Frames 1-2 and 3-5 as two chunks (the kept session dropped in between, as a new process
    has none) against the same frames rendered in one go with the same settings and seeds: the same
    brightness on every frame, and the same error within the seed noise, the chunk's first frame
    included (its two warm-up frames stand in for the history it lacks). Measured (8 seeds):
    relative RMSE 0.501 / 0.433 / 0.416 on frames 3-5 chunked, 0.503 / 0.435 / 0.432 in one go."""
    mse, bias = np.zeros(N), np.zeros(N)
    for seed in SEEDS:
        bpy.ops.wm.read_factory_settings(use_empty=True)
        sc = bpy.context.scene
        build_animation(sc)
        sc.restir.seed = seed
        images, sessions = [], []
        for first, last in ((1, 2), (3, N)):
            engine_mod._SESSIONS.clear()  # a new process on the farm keeps no session
            sc.frame_start, sc.frame_end = first, last
            sc.render.filepath = str(tmp_path / f"chunk{seed}_####")
            with FrameLog() as log:
                bpy.ops.render.render(animation=True)
            assert [r["frame"] for r in log.rows] == list(range(first, last + 1))
            # One session per chunk: its first frame starts from its own warm-up, the rest reuse.
            assert len({r["session"] for r in log.rows}) == 1
            sessions.append(log.sessions[-1])  # held: its id cannot be reused
            assert engine_mod._SESSIONS.session is None  # released when the job ended
            assert all(r["stats"]["temporal_reused"] > 0.5 * W * H for r in log.rows[1:])
            images += [read_exr(tmp_path / f"chunk{seed}_{f:04d}.exr")["RGBA"][..., :3]
                       for f in range(first, last + 1)]
        assert sessions[0] is not None and sessions[1] is not sessions[0]
        for f, (i, r) in enumerate(zip(images, reference)):
            assert np.isfinite(i).all()
            mse[f] += ((i - r) ** 2).mean() / r.mean() ** 2 / len(SEEDS)
            bias[f] += float(i.mean() / r.mean()) / len(SEEDS)
    chunked, whole = np.sqrt(mse), np.array(runs["cells reuse"]["rmse"])
    print(f"\nchunks 1-2 + 3-{N} vs one render, relative RMSE per frame ({len(SEEDS)} seeds): "
          f"chunked {np.round(chunked, 3).tolist()}, continuous {np.round(whole, 3).tolist()}, "
          f"chunked mean ratio {np.round(bias, 3).tolist()}")
    assert all(abs(b - 1.0) < 0.03 for b in bias), bias
    # Frames 1-2 are the same render (the first chunk is the continuous render's start).
    np.testing.assert_allclose(chunked[:2], whole[:2], rtol=1e-6)
    # The second chunk's start (frame 3) has two frames of history less than the continuous
    # render's, made up by its warm-up; later frames reuse the chunk's own history.
    assert all(c < 1.1 * w for c, w in zip(chunked[2:], whole[2:])), (chunked, whole)
