"""The resampling target's scalar (render/session_internal.h eval_target, docs/rtxdi-notes.md,
"The target's scalar"): coloured lights over a coloured surface get samples in proportion to each
channel's own share, so no channel of the image is much noisier than the others.

A red wall (albedo 0.8, 0.05, 0.05) under three point lights of the same power, pure red, green and
blue, side by side. Each pixel's one sample per frame lights one channel, so a channel whose light
is picked with probability p has relative variance about (1 - p) / p. With the demodulated channel
mean every light is picked a third of the time: measured relative variance 2.49, 2.30, 2.51 (R, G,
B). RTXDI's luminance target picked red 74 %, green 24 % and blue 2 % of the time, and over 24
frames 40 % of the pixels never saw blue. Each channel's mean also matches the Reference renderer
(the target changes the noise, never the expectation).
"""
import sys
from pathlib import Path

import numpy as np

import _restir_native as rn

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "native"))
from _native_scene import add_plane, material, params  # noqa: E402
from test_light_tree import H, W, camera  # noqa: E402


def red_wall_scene():
    """A red wall under three point lights of equal power, pure red, green and blue, 3 m up."""
    s = rn.Scene()
    add_plane(s, s.add_material(material(base=(0.8, 0.05, 0.05))), half=20.0)
    for i, (x, y) in enumerate(((-0.3, 0.0), (0.3, 0.0), (0.0, 0.4))):
        l = rn.Light()
        l.type = rn.LightType.POINT
        l.position = (x, y, 3.0)
        e = [0.0, 0.0, 0.0]
        e[i] = 30.0
        l.emission = tuple(e)
        l.radius = 0.05
        l.visible_camera = False
        s.add_light(l)
    s.set_camera(camera((0.0, -4.0, 4.0), (0.0, 0.0, 0.0), half_w=0.8))
    s.commit()
    return s


def restir_frame(scene, seed):
    P = rn.RestirParams()
    P.frame.seed = seed
    P.frame.threads = 2
    P.frame.resampling = rn.ResamplingMode.NONE
    P.presampling.local_light_sampling = rn.LocalLightSampling.POWER
    P.initial.num_local_light_samples = 8
    P.initial.num_brdf_samples = 0
    s = rn.RestirSession(W, H, P)
    s.set_scene(scene)
    s.render_frame()
    out = np.empty(W * H * 4, np.float32)
    s.read_accumulated(out)
    return out.reshape(H, W, 4)[..., :3].astype(np.float64)


def test_no_channel_is_starved_of_samples():
    scene = red_wall_scene()
    r = rn.ReferenceRenderer(scene, W, H, params(seed=5))
    r.render(0, 512, 0, r.num_tiles)
    buf = np.zeros(W * H * 4, np.float32)
    r.read_combined(buf)
    ref = buf.reshape(H, W, 4)[..., :3].astype(np.float64)
    lit = (ref > 0).all(-1)
    assert lit.mean() > 0.9

    imgs = np.array([restir_frame(scene, seed) for seed in range(24)])
    assert np.isfinite(imgs).all() and imgs.min() >= 0.0
    mean = imgs.mean(0)
    assert (mean[lit] > 0).all()
    relvar = [float((imgs[..., c].var(0)[lit] / mean[..., c][lit] ** 2).mean()) for c in range(3)]
    print("per-channel relative variance of one frame R, G, B:", relvar)
    assert max(relvar) < 1.5 * min(relvar), relvar
    for c in range(3):
        ratio = mean[..., c][lit].mean() / ref[..., c][lit].mean()
        assert abs(ratio - 1.0) < 0.05, (c, ratio)
