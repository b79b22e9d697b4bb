"""Determinism: the image is a function of (scene, params, frame index) only.

Same seed -> bit-identical read_frame / read_accumulated / reservoirs with threads = 1, 2 and 0
(all cores), for every render mode and resampling mode, with the checkerboard fields, with the
SDK defaults (pixel jitter, boiling filter, visibility reuse on). Different seeds differ.
37x23 px: not a multiple of the 16x16 pass blocks nor of the 8x8 boiling groups / 4x4
permutation groups, so partial blocks are exercised.
"""

import numpy as np
import pytest

import _restir_native as rn
import rt_scenes as S

W, H = 37, 23
FRAMES = 3


@pytest.fixture(scope="module")
def scene():
    return S.build_scene(width=W, height=H)


def render(scene, P, threads, frames=FRAMES):
    P.frame.threads = threads
    sess = rn.RestirSession(W, H, P)
    sess.set_scene(scene)
    for _ in range(frames):
        sess.render_frame()
    frame = np.empty(W * H * 4, dtype=np.float32)
    acc = np.empty(W * H * 4, dtype=np.float32)
    sess.read_frame(frame)
    sess.read_accumulated(acc)
    res = sess.reservoir_arrays()
    return frame, acc, res


CASES = {
    "reference": dict(mode="REFERENCE", resampling="NONE"),
    "brdf": dict(mode="BRDF", resampling="NONE"),
    "ris": dict(mode="RIS", resampling="NONE"),
    "restir_none": dict(mode="RESTIR", resampling="NONE"),
    "temporal": dict(resampling="TEMPORAL"),
    "spatial": dict(resampling="SPATIAL"),
    "temporal_spatial": dict(resampling="TEMPORAL_SPATIAL"),
    "fused": dict(resampling="FUSED"),
    "pairwise": dict(**{"spatial.bias_correction": rn.BiasCorrection.PAIRWISE}),
    "checkerboard_black": dict(checkerboard="BLACK"),
    "checkerboard_white": dict(checkerboard="WHITE"),
    "uniform_lights": dict(**{"presampling.local_light_sampling": rn.LocalLightSampling.UNIFORM}),
    "power_lights": dict(**{"presampling.local_light_sampling": rn.LocalLightSampling.POWER}),
}


def params(case, seed):
    """SDK defaults (RestirParams()) with the case's mode switches."""
    kw = dict(CASES[case])
    P = rn.RestirParams()
    P.frame.seed = seed
    P.frame.mode = getattr(rn.RenderMode, kw.pop("mode", "RESTIR"))
    P.frame.resampling = getattr(rn.ResamplingMode, kw.pop("resampling", "TEMPORAL_SPATIAL"))
    P.frame.checkerboard = getattr(rn.CheckerboardMode, kw.pop("checkerboard", "OFF"))
    for k, v in kw.items():
        S.set_field(P, k, v)
    return P


@pytest.mark.parametrize("case", list(CASES))
def test_bit_identical_across_thread_counts(scene, case):
    a = render(scene, params(case, 7), threads=1)
    b = render(scene, params(case, 7), threads=2)
    c = render(scene, params(case, 7), threads=0)
    for other in (b, c):
        assert np.array_equal(a[0].view(np.uint32), other[0].view(np.uint32)), f"{case}: read_frame differs"
        assert np.array_equal(a[1].view(np.uint32), other[1].view(np.uint32)), f"{case}: read_accumulated differs"
        for k in ("light", "ucw", "m", "age"):
            assert np.array_equal(np.asarray(a[2][k]), np.asarray(other[2][k])), f"{case}: reservoir {k} differs"
    assert np.all(np.isfinite(a[0])) and np.all(np.isfinite(a[1]))


@pytest.mark.parametrize("case", list(CASES))
def test_repeatable_and_seed_dependent(scene, case):
    a = render(scene, params(case, 7), threads=2)
    again = render(scene, params(case, 7), threads=2)
    other = render(scene, params(case, 8), threads=2)
    assert np.array_equal(a[0].view(np.uint32), again[0].view(np.uint32))
    assert not np.array_equal(a[0], other[0]), f"{case}: seeds 7 and 8 give the same frame"
    # Not just a few pixels: a noisy estimator differs almost everywhere it is not black.
    lit = S.luminance(a[0]) > 1e-4
    differ = np.any(a[0].reshape(-1, 4)[:, :3] != other[0].reshape(-1, 4)[:, :3], axis=1)
    assert differ[lit].mean() > 0.3, f"{case}: only {differ[lit].mean():.2f} of lit pixels differ"


def test_frames_differ_and_accumulation_is_the_mean(scene):
    """Consecutive frames use new random numbers; read_accumulated is their running mean."""
    P = params("temporal_spatial", 3)
    P.frame.threads = 2
    sess = rn.RestirSession(W, H, P)
    sess.set_scene(scene)
    frames = []
    buf = np.empty(W * H * 4, dtype=np.float32)
    for _ in range(4):
        sess.render_frame()
        sess.read_frame(buf)
        frames.append(buf.astype(np.float64).copy())
    assert not np.array_equal(frames[0], frames[1])
    sess.read_accumulated(buf)
    assert np.allclose(buf, np.mean(frames, axis=0), rtol=1e-5, atol=1e-7)
    assert sess.accumulated_frames == 4
    sess.reset_accumulation()
    sess.render_frame()
    sess.read_frame(buf)
    last = buf.copy()
    sess.read_accumulated(buf)
    assert np.array_equal(buf, last)
