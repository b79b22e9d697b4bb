"""The ray floor (native/src/restir/render/ray_floor.h): one frame's Embree queries recorded per
thread and replayed alone. Recording does not change what the session renders; the record holds at
least the primary rays of every pixel; timings are finite (their ratio is reported by make bench,
docs/benchmarks.md, never asserted here: the machine is shared)."""
import numpy as np
import pytest

import _restir_native as rn
import rt_scenes as S

W, H = 48, 32


def session(scene):
    P = rn.RestirParams()
    P.frame.threads = 2
    P.frame.seed = 5
    s = rn.RestirSession(W, H, P)
    s.set_scene(scene)
    return s


def frame(s):
    out = np.empty(W * H * 4, np.float32)
    s.read_frame(out)
    return out


def test_recording_does_not_change_the_frames():
    scene = S.build_scene(glossy=True)
    a, b = session(scene), session(scene)
    for _ in range(4):
        a.render_frame()
    b.render_frame()
    f = b.measure_ray_floor(2)  # the recorded frame + 2 timed ones: 4 frames in all
    assert np.array_equal(frame(a), frame(b))
    assert f["threads"] >= 1 and f["calls"] > 0
    assert f["rays"] >= W * H  # at least one primary ray per pixel
    assert 0 <= f["packet_rays"] <= f["rays"]
    assert np.isfinite(f["frame_ms"]) and f["frame_ms"] > 0.0
    assert np.isfinite(f["floor_ms"]) and f["floor_ms"] > 0.0


def test_needs_a_scene():
    s = rn.RestirSession(W, H, rn.RestirParams())
    with pytest.raises(Exception):
        s.measure_ray_floor(1)
