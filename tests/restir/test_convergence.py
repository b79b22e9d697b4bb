"""Convergence of temporal reuse on a static view (docs/convergence.png, docs/restir-validation.md).

The per-frame relMSE of the CURRENT frame (read_frame) against the converged reference must fall
frame after frame when temporal reuse accumulates history (M grows to max_history_length = 20),
while RIS (no reuse) stays flat. Mean over 6 seeds; standard scene at 48x32, fixed G-buffer.

Measured (tests/restir/make_convergence_plot.py): RIS 0.15 at every frame; temporal, ray-traced,
permutation sampling off: 0.15, 0.078, 0.040, 0.019, 0.010 at frames 1, 2, 4, 8, 16.
"""

import numpy as np
import pytest

import _restir_native as rn
import rt_scenes as S
import rt_stats as T

FRAMES = 16
SEEDS = 6


def curve(scenes, kw, seeds=SEEDS, frames=FRAMES, scene="standard"):
    s, w, h = scenes.scene(scene)
    ref = scenes.ref(scene)

    def one(seed):
        P = S.restir_params(seed=seed, **kw)
        P.frame.threads = 1
        sess = rn.RestirSession(w, h, P)
        sess.set_scene(s)
        buf = np.empty(w * h * 4, dtype=np.float32)
        out = []
        for _ in range(frames):
            sess.render_frame()
            sess.read_frame(buf)
            out.append(T.rel_mse(S.luminance(buf), ref.mean))
        return out

    return np.mean(S.parallel_map(one, range(1, seeds + 1)), axis=0)


def _fmt(c):
    return " ".join(f"f{i}={c[i - 1]:.4f}" for i in (1, 2, 4, 8, 16))


@pytest.mark.parametrize("discard", [True, False])
def test_temporal_reuse_converges(scenes, discard):
    """Ray-traced temporal reuse, permutation sampling off (the previous pixel is the same surface,
    so OFF, BASIC and RAY_TRACED give identical images here)."""
    c = curve(scenes, dict(resampling="TEMPORAL", discard=discard, permutation=False))
    print(f"\n[temporal discard={discard}] {_fmt(c)} late/first={c[9:16].mean() / c[0]:.3f}")
    assert c[9:16].mean() < 0.6 * c[0]
    # Robust monotone trend at the sampled frames (the M cap of 20 is not reached by frame 16).
    assert c[15] < c[7] < c[3] < c[1] < c[0]


def test_ris_stays_flat(scenes):
    c = curve(scenes, dict(mode="RIS", resampling="NONE"))
    print(f"\n[ris] {_fmt(c)} late/first={c[9:16].mean() / c[0]:.3f}")
    assert 0.7 * c[0] < c[9:16].mean() < 1.3 * c[0]


def test_reset_history_restarts_convergence(scenes):
    """After reset_history() the next frame is a fresh RIS frame again (relMSE back to frame 1)."""
    s, w, h = scenes.scene("standard")
    ref = scenes.ref("standard")
    errs = []
    for seed in range(1, SEEDS + 1):
        P = S.restir_params(resampling="TEMPORAL", seed=seed, permutation=False)
        P.frame.threads = 1
        sess = rn.RestirSession(w, h, P)
        sess.set_scene(s)
        buf = np.empty(w * h * 4, dtype=np.float32)
        e = []
        for f in range(12):
            if f == 8:
                sess.reset_history()
            sess.render_frame()
            sess.read_frame(buf)
            e.append(T.rel_mse(S.luminance(buf), ref.mean))
        errs.append(e)
    e = np.mean(errs, axis=0)
    print(f"\n[reset] f1={e[0]:.4f} f8={e[7]:.4f} after reset={e[8]:.4f}")
    assert e[7] < 0.5 * e[0]
    assert 0.7 * e[0] < e[8] < 1.3 * e[0]


PERMUTATION_DEFECT = (
    "Permutation sampling (SDK default on) reuses the history of a mirrored neighbour pixel, another "
    "surface, with the full history confidence M (up to 20). Since pass_temporal weights every "
    "candidate with the generalized balance heuristic (instead of RTXDI's pi/piSum after selection) "
    "the growth is much smaller (relMSE f1 0.14 -> f16 0.47, was 3.0) and the image is unbiased, but "
    "the per-frame noise still rises with M instead of falling; with permutation off it falls as "
    "1/M (f16 0.01). Falcor ships it off; High turns it off.")


@pytest.mark.xfail(strict=True, reason=PERMUTATION_DEFECT)
def test_temporal_reuse_converges_with_permutation_sampling(scenes):
    c = curve(scenes, dict(resampling="TEMPORAL", permutation=True), seeds=4)
    print(f"\n[temporal RT + permutation] {_fmt(c)} late/first={c[9:16].mean() / c[0]:.3f}")
    assert c[9:16].mean() < 0.6 * c[0]
