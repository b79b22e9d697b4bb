# Temporal reuse under moving lights (restir_session.cpp, pass_temporal: history confidence).
#
# 24 coloured point lights over a white floor, one of them flying low across it (1.2 m per frame
# at 1.5 m height); static camera, a new Scene per frame with the lights matched by key. Per-frame
# relative RMSE against a converged reference, averaged over seeds. RTXDI's behaviour (full
# history confidence, light_change_sensitivity = 0) makes the error of temporal reuse grow frame
# after frame above that of no reuse; with the default sensitivity it stays below it and the
# image stays unbiased.
import numpy as np
import pytest

import _restir_native as rn

W, H = 64, 48
N_LIGHTS = 24
FRAMES = 6
SEEDS = range(12)
WARMUP = 2


def _lights():
    rng = np.random.default_rng(1)
    pos = [tuple(rng.uniform((-4, -3, 2.5), (4, 3, 4.2))) for _ in range(N_LIGHTS)]
    emission = [tuple(float(rng.uniform(20, 120)) / (4 * np.pi) * rng.uniform(0.3, 1.0, 3))
                for _ in range(N_LIGHTS)]
    return pos, emission


def make_scene(frame, move=1.2):
    pos, emission = _lights()
    s = rn.Scene()
    m = rn.Material()
    m.kind = rn.MaterialKind.DIFFUSE
    m.base_color = (0.8, 0.8, 0.8)
    mid = s.add_material(m)
    mesh = s.add_mesh(np.array([[-6, -6, 0], [6, -6, 0], [6, 6, 0], [-6, 6, 0]], np.float32),
                      np.array([[0, 1, 2], [0, 2, 3]], np.int32), None, None, None)
    s.add_instance(mesh, np.eye(4, dtype=np.float32), np.array([mid], np.int32), 1)
    for i in range(N_LIGHTS):
        light = rn.Light()
        light.type = rn.LightType.POINT
        p = (-3.0 + move * frame, 0.5, 1.5) if i == 0 else pos[i]
        light.position = tuple(float(v) for v in p)
        light.emission = tuple(float(v) for v in emission[i])
        light.radius = 0.1
        light.visible_camera = False
        light.key = 100 + i
        s.add_light(light)
    c = rn.Camera()
    c.type = rn.CameraType.PERSPECTIVE
    cam = np.eye(4, dtype=np.float32)
    cam[2, 3] = 10.0
    c.world_from_camera = cam
    c.half_width, c.half_height = 0.5, 0.375
    s.set_camera(c)
    s.commit()
    return s


@pytest.fixture(scope="module")
def animation():
    scenes = [make_scene(f) for f in range(1, FRAMES + 1)]
    refs = []
    for s in scenes:
        r = rn.ReferenceRenderer(s, W, H, rn.ReferenceParams())
        r.render(0, 512, 0, r.num_tiles)
        out = np.zeros(W * H * 4, np.float32)
        r.read_combined(out)
        refs.append(out.reshape(H, W, 4)[..., :3].astype(np.float64))
    return scenes, refs


def params(resampling, sensitivity=None):
    p = rn.RestirParams()
    p.frame.resampling = resampling
    p.temporal.bias_correction = rn.BiasCorrection.RAY_TRACED
    p.spatial.bias_correction = rn.BiasCorrection.RAY_TRACED
    p.temporal.enable_permutation_sampling = False
    p.temporal.enable_boiling_filter = False
    p.shading.discard_invisible_samples = False
    p.shading.reuse_final_visibility = False
    p.spatial.sampling_radius = 4.0
    # Power light tiles, as when these figures were set: with light cells (the default) the
    # initial samples are good enough that no reuse beats temporal reuse of this fast light from
    # frame 3 on (relative RMSE 0.31 against 0.34-0.38; docs/light-cells.md), which is what the
    # history confidence below is not about.
    p.presampling.local_light_sampling = rn.LocalLightSampling.POWER_TILES
    if sensitivity is not None:
        p.temporal.light_change_sensitivity = sensitivity
    return p


def run(animation, p):
    """Per-frame relative RMSE (over seeds), mean ratio, and the frames' stats of seed 0."""
    scenes, refs = animation
    mse, ratio, stats = np.zeros(FRAMES), np.zeros(FRAMES), []
    for seed in SEEDS:
        p.frame.seed = seed
        sess = rn.RestirSession(W, H, p)
        sess.set_scene(scenes[0])
        for _ in range(WARMUP):
            sess.render_frame()
        for f in range(FRAMES):
            sess.set_scene(scenes[f])
            # One pass per animation frame, each shown on its own: the engine restarts the
            # average per frame, so max_history_length (not the averaging cap) applies.
            sess.reset_accumulation()
            st = sess.render_frame()
            if seed == 0:
                stats.append(st)
            out = np.zeros(W * H * 4, np.float32)
            sess.read_frame(out)
            img = out.reshape(H, W, 4)[..., :3]
            assert np.isfinite(img).all()
            mse[f] += ((img - refs[f]) ** 2).mean() / refs[f].mean() ** 2 / len(SEEDS)
            ratio[f] += img.mean() / refs[f].mean() / len(SEEDS)
    return np.sqrt(mse), ratio, stats


@pytest.fixture(scope="module")
def results(animation):
    RM = rn.ResamplingMode
    out = {name: run(animation, p) for name, p in [
        ("none", params(RM.NONE)),
        ("temporal", params(RM.TEMPORAL)),
        ("temporal, sensitivity 0", params(RM.TEMPORAL, 0.0)),
        ("spatial", params(RM.SPATIAL)),
        ("temporal+spatial", params(RM.TEMPORAL_SPATIAL)),
        ("fused", params(RM.FUSED)),
        ("fused, sensitivity 0", params(RM.FUSED, 0.0)),
    ]}
    print("\nper-frame relative RMSE (mean over seeds) | mean/ref")
    for name, (e, b, _) in out.items():
        print(f"{name:26s}" + " ".join(f"{x:.3f}" for x in e) + "  | " + " ".join(f"{x:.3f}" for x in b))
    return out


def test_rtxdi_history_confidence_lets_the_error_grow(results):
    # The problem being solved: at full confidence the history's error climbs above no reuse.
    e, _, _ = results["temporal, sensitivity 0"]
    none, _, _ = results["none"]
    assert e[-1] > e[1] and e[-1] > none[-1], (e, none)


def test_temporal_reuse_beats_no_reuse_on_every_frame(results):
    e, _, stats = results["temporal"]
    none, _, _ = results["none"]
    assert all(a < 0.97 * b for a, b in zip(e, none)), (e, none)
    # The confidence was lowered near the moving light once the history is longer than
    # changed_light_history_length (3 x M) there.
    assert stats[-1]["history_reduced"] > 0
    assert all(s["temporal_reused"] > 0.9 * W * H for s in stats)


def test_spatiotemporal_reuse_not_worse_than_spatial(results):
    e, _, _ = results["temporal+spatial"]
    s, _, _ = results["spatial"]
    assert all(a < 1.03 * b for a, b in zip(e, s)), (e, s)
    assert e.mean() < s.mean(), (e, s)


def test_fused_reuse_gets_the_same_history_confidence(results):
    # The fused pass scales every previous-frame domain the same way (measured over 12 seeds
    # 0.27-0.40 against 0.27-0.51 at sensitivity 0 and 0.39-0.40 without reuse; its frame 4 is
    # within 1 % of no reuse, which 4 seeds could not resolve).
    e, _, _ = results["fused"]
    e0, _, _ = results["fused, sensitivity 0"]
    none, _, _ = results["none"]
    assert all(a < b for a, b in zip(e, none)), (e, none)
    assert all(a < 0.9 * b for a, b in zip(e[3:], e0[3:])), (e, e0)


@pytest.mark.parametrize("name", ["temporal", "temporal+spatial", "fused"])
def test_history_confidence_keeps_ray_traced_reuse_unbiased(results, name):
    _, ratio, _ = results[name]
    assert np.all(np.abs(ratio - 1.0) < 0.025), ratio


def test_unchanged_lights_keep_full_confidence():
    # A new Scene object per frame with identical content: no light counts as changed.
    scenes = [make_scene(1, move=0.0) for _ in range(3)]
    sess = rn.RestirSession(W, H, params(rn.ResamplingMode.TEMPORAL))
    for s in scenes:
        sess.set_scene(s)
        st = sess.render_frame()
        assert st["history_reduced"] == 0
    assert st["temporal_reused"] > 0.9 * W * H
