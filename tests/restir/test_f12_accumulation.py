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


def big_emitter_scene():
    """Two large emissive quads of different colour side by side on the black ground, each many
    pixels wide: inside them the seen emission is the same wherever a sample falls."""
    s = rn.Scene()
    black = rn.Material()
    black.kind = rn.MaterialKind.DIFFUSE
    black.base_color = (0.0, 0.0, 0.0)
    S._quad(s, s.add_material(black), [[-6, -6, 0], [6, -6, 0], [6, 6, 0], [-6, 6, 0]], key=1)
    for k, (x0, x1, e) in enumerate(((-4.0, 0.0, (5.0, 4.0, 3.0)), (0.0, 4.0, (1.0, 2.0, 6.0)))):
        em = rn.Material()
        em.kind = rn.MaterialKind.EMISSION
        em.emission = e
        S._quad(s, s.add_material(em), [[x0, -3.0, 0.01], [x1, -3.0, 0.01], [x1, 3.0, 0.01], [x0, 3.0, 0.01]],
                key=2 + k)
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


def _gated_groups(rgb, edge_rule):
    """8-pixel groups (per row) that trace emission samples in the next frame, from what each
    pixel saw (rgb [H, W, 3] of directly seen emission; 0 = no lamp)."""
    lamp = rgb.max(-1) > 0
    n = 0
    for y in range(H):
        for xg in range(0, W, 8):
            for x in range(xg, min(xg + 8, W)):
                keys = [tuple(rgb[yy, xx]) if lamp[yy, xx] else None
                        for yy in range(max(y - 1, 0), min(y + 2, H))
                        for xx in range(max(x - 1, 0), min(x + 2, W)) if (yy, xx) != (y, x)]
                lamps = {k for k in keys if k is not None}
                if lamps and (not edge_rule or None in keys or len(lamps) > 1):
                    n += min(8, W - xg)
                    break
    return n


def test_emission_samples_skip_the_inside_of_large_emitters():
    """After the first frame only pixels whose neighbours saw a lamp next to no lamp or next to
    another emission get them: the edges, including the one between the two quads, exactly."""
    scene = big_emitter_scene()
    P = S.restir_params(seed=1, jitter=True)
    P.frame.threads = 1
    P.frame.emission_samples = 0  # the primary samples alone: what the gate's keys are made of
    sess = rn.RestirSession(W, H, P)
    sess.set_scene(scene)
    sess.render_frame()
    buf = np.empty(W * H * 4, np.float32)
    sess.read_frame(buf)
    rgb = buf.reshape(H, W, 4)[..., :3]  # frame 1 at the same filter positions: what each pixel saw
    assert (rgb.max(-1) > 0).mean() > 0.4  # the quads fill much of the view
    _, st4 = _frames(scene, 4, [1], frames=2)
    extra = st4["camera_rays"] - W * H
    new, old = _gated_groups(rgb, True), _gated_groups(rgb, False)
    assert extra == 4 * new, (extra, 4 * new)
    assert 0 < new < 0.7 * old, (new, old)  # the old rule: any lamp around


def test_emission_samples_with_edge_gate_are_unbiased():
    scene = big_emitter_scene()
    ref = _reference(scene)
    x, _ = _frames(scene, 4, range(1, 129), frames=3)  # frame 3: the gate of frame 2's keys
    c = T.Comparison(x, ref, W, H)
    assert c.per_pixel_ok and c.global_ok, c.summary()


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
