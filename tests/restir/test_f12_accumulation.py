"""F12 accumulation: extra emission-only primary samples (frame.emission_samples) and the short
history cap while frames are averaged (temporal.accumulation_history_length).

Emission samples must leave the estimate of directly seen emission unbiased (a per-pixel z-test
against the Reference integrator with the same pixel filter) while lowering its variance, and
be traced only near lamps. The accumulation cap binds only between reset_accumulation() calls.
"""

import numpy as np
import pytest

import _restir_native as rn
import rt_scenes as S
import rt_stats as T

W, H = 32, 24


def lamp_scene(world=None):
    """Small emissive quads seen by the camera over a black ground: every pixel value is
    directly seen emission (no light reaches the ground: the quads face the camera, the
    ground is black)."""
    s = rn.Scene()
    black = rn.Material()
    black.kind = rn.MaterialKind.DIFFUSE
    black.base_color = (0.0, 0.0, 0.0)
    S._quad(s, s.add_material(black), [[-6, -6, 0], [6, -6, 0], [6, 6, 0], [-6, 6, 0]], key=1)
    em = rn.Material()
    em.kind = rn.MaterialKind.EMISSION
    em.emission = (5.0, 4.0, 3.0)
    pos, idx, slots = S.emissive_cloud(12, seed=3, size=0.18)
    mesh = s.add_mesh(pos, idx, None, None, np.zeros(len(idx), np.int32))
    s.add_instance(mesh, np.eye(4, dtype=np.float32), np.array([s.add_material(em)], np.int32), 3)
    if world is not None:
        s.set_world(world)
    s.set_camera(S.make_camera(width=W, height=H))
    s.commit()
    return s


def _frames(scene, n_emission, seeds, frames=1):
    out = []
    for seed in seeds:
        P = S.restir_params(seed=seed, jitter=True)
        P.frame.emission_samples = n_emission
        P.frame.threads = 1
        sess = rn.RestirSession(W, H, P)
        sess.set_scene(scene)
        for _ in range(frames):
            st = sess.render_frame()
        buf = np.empty(W * H * 4, np.float32)
        sess.read_frame(buf)
        assert np.isfinite(buf).all()
        out.append(S.luminance(buf))
    return np.array(out), st


def _reference(scene):
    def one(b):
        rp = rn.ReferenceParams()
        rp.seed = 5000 + b
        rp.threads = 1
        r = rn.ReferenceRenderer(scene, W, H, rp)  # default 1.5 px Blackman-Harris, as the session
        r.render(0, 256)
        buf = np.empty(W * H * 4, np.float32)
        r.read_combined(buf)
        return S.luminance(buf), buf.reshape(-1, 4)[:, :3].astype(np.float64)
    res = S.parallel_map(one, range(16))
    return S.RefStats([m for m, _ in res], np.mean([c for _, c in res], axis=0))


@pytest.fixture(scope="module")
def lamps():
    scene = lamp_scene()
    return scene, _reference(scene)


def test_emission_samples_are_unbiased_and_cut_variance(lamps):
    scene, ref = lamps
    x0, _ = _frames(scene, 0, range(1, 257))
    x4, _ = _frames(scene, 4, range(1, 257))
    for x in (x0, x4):
        c = T.Comparison(x, ref, W, H)
        assert c.per_pixel_ok and c.global_ok, c.summary()
    # Emitter-edge pixels: variance across seeds falls by about the sample count (1 + 4).
    edge = ref.mean > 0.05 * ref.mean.max()
    edge &= ref.mean < 0.95 * ref.mean.max()
    assert edge.sum() >= 8
    ratio = x4.var(axis=0)[edge].sum() / x0.var(axis=0)[edge].sum()
    assert ratio < 0.35, ratio


def test_emission_samples_are_traced_only_near_lamps(lamps):
    scene, _ = lamps
    _, st0 = _frames(scene, 0, [1], frames=2)
    _, st4 = _frames(scene, 4, [1], frames=2)
    assert st0["camera_rays"] == W * H
    extra = st4["camera_rays"] - W * H
    # Second frame: only 8-pixel groups next to a lamp pixel of the first frame trace them.
    assert 0 < extra < 0.6 * 4 * W * H, extra
    assert extra % 4 == 0


def test_emission_samples_need_jitter(lamps):
    scene, _ = lamps
    P = S.restir_params(jitter=False)
    P.frame.emission_samples = 8
    sess = rn.RestirSession(W, H, P)
    sess.set_scene(scene)
    assert sess.render_frame()["camera_rays"] == W * H


def test_world_background_with_emission_samples_is_unbiased():
    scene = lamp_scene(world=(0.3, 0.4, 0.5))
    ref = _reference(scene)
    x, _ = _frames(scene, 3, range(1, 129))
    c = T.Comparison(x, ref, W, H)
    assert c.per_pixel_ok and c.global_ok, c.summary()


def _m_after(reset_each_frame, frames=12, **temporal):
    scene = S.build_scene(width=W, height=H)
    P = S.restir_params(resampling="TEMPORAL")
    for k, v in temporal.items():
        setattr(P.temporal, k, v)
    sess = rn.RestirSession(W, H, P)
    sess.set_scene(scene)
    for _ in range(frames):
        if reset_each_frame:
            sess.reset_accumulation()
        sess.render_frame()
    return sess.reservoir_arrays()["m"].max()


def test_accumulation_cap_binds_only_while_accumulating():
    # Averaging frames: history capped at accumulation_history_length (M <= cap + 1).
    assert _m_after(False, max_history_length=20, accumulation_history_length=4) == 5
    # Each frame shown on its own (animation, moving viewport): max_history_length.
    assert _m_after(True, max_history_length=8, accumulation_history_length=4) == 9
    # 0 disables it; the smaller of the two always wins.
    assert _m_after(False, max_history_length=8, accumulation_history_length=0) == 9
    assert _m_after(False, max_history_length=3, accumulation_history_length=4) == 4


def test_freeze_random_repeats_the_random_numbers():
    scene = S.build_scene(width=W, height=H)
    frames = {}
    for freeze in (False, True):
        P = S.restir_params(mode="RIS", resampling="NONE", jitter=True)
        P.frame.freeze_random = freeze
        sess = rn.RestirSession(W, H, P)
        sess.set_scene(scene)
        out = []
        for _ in range(3):
            sess.render_frame()
            buf = np.empty(W * H * 4, np.float32)
            sess.read_frame(buf)
            out.append(buf)
        frames[freeze] = out
    # From the second pass on (the first traces emission samples everywhere, later passes only
    # near lamps seen before) a frozen pass repeats exactly.
    assert np.array_equal(frames[True][1], frames[True][2])
    assert not np.array_equal(frames[False][1], frames[False][2])
    # Pass 0 is the same either way: freezing pins the streams to the first pass's.
    assert np.array_equal(frames[True][0], frames[False][0])
