"""Session defects found in review, each with the case that showed it (issue: hard lighting and
robustness): a cancel issued before a frame starts, calls into a session that is rendering on
another thread, a camera that cannot make rays, reprojections far off screen, and checkerboard
history re-indexed when the light list changes."""

import threading
import time

import numpy as np
import pytest

import _restir_native as rn
import rt_scenes as S

W, H = 48, 32


def _params(**kw):
    P = S.restir_params(**kw)
    P.frame.threads = 2
    return P


def _point(pos, key, power=4.0):
    l = rn.Light()
    l.type = rn.LightType.POINT
    l.position = tuple(float(x) for x in pos)
    l.radius = 0.1
    l.emission = (power, power, power)
    l.key = key
    return l


def test_cancel_before_the_frame_starts_is_not_lost():
    scene = S.build_scene(width=W, height=H)
    sess = rn.RestirSession(W, H, _params())
    sess.set_scene(scene)
    sess.render_frame()
    sess.cancel()  # nothing is running: the next frame must honour it
    st = sess.render_frame()
    assert st["cancelled"] is True
    assert st["camera_rays"] == 0, "a cancelled frame must stop before tracing"
    assert sess.accumulated_frames == 1
    # The request is consumed: the following frame renders in full.
    st = sess.render_frame()
    assert st["cancelled"] is False and st["camera_rays"] == W * H
    assert sess.accumulated_frames == 2


def test_cancel_reaches_a_reference_mode_frame():
    scene = S.build_scene(width=W, height=H)
    sess = rn.RestirSession(W, H, _params(mode="REFERENCE"))
    sess.set_scene(scene)
    sess.cancel()
    st = sess.render_frame()
    assert st["cancelled"] is True
    st = sess.render_frame()
    assert st["cancelled"] is False and st["camera_rays"] > 0


def test_calls_while_rendering_are_refused_not_racing():
    w, h = 320, 240
    scene = S.build_scene(width=w, height=h, n_emissive=2000)
    P = _params(mode="REFERENCE")
    sess = rn.RestirSession(w, h, P)
    sess.set_scene(scene)
    other = S.build_scene(width=w, height=h, n_emissive=10)
    buf = np.empty(w * h * 4, np.float32)
    seen_busy = False
    for _ in range(5):  # a frame takes ~0.1-1 s here; retry if it ends before we look
        t = threading.Thread(target=sess.render_frame)
        t.start()
        t0 = time.monotonic()
        while not sess.busy and t.is_alive() and time.monotonic() - t0 < 5:
            time.sleep(0.001)
        if sess.busy:
            seen_busy = True
            with pytest.raises(RuntimeError, match="rendering"):
                sess.set_scene(other)
            with pytest.raises(RuntimeError, match="rendering"):
                sess.read_accumulated(buf)
            with pytest.raises(RuntimeError, match="already rendering"):
                sess.render_frame()
            with pytest.raises(RuntimeError, match="rendering"):
                sess.set_params(P)
        t.join()
        if seen_busy:
            break
    assert seen_busy, "never observed the session busy"
    assert not sess.busy
    sess.set_scene(other)  # idle again: accepted
    sess.render_frame()
    sess.read_accumulated(buf)
    assert np.isfinite(buf).all()


@pytest.mark.parametrize("field,value", [("nan_matrix", None), ("singular", None), ("half_width", float("nan")),
                                         ("half_width", 0.0), ("half_height", -1.0), ("shift_x", float("inf"))])
def test_camera_that_cannot_make_rays_is_rejected(field, value):
    cam = S.make_camera(width=W, height=H)
    if field in ("nan_matrix", "singular"):
        m = S.look_at((0.3, -3.0, 4.4), (0.0, 0.4, 0.2)).copy()
        if field == "nan_matrix":
            m[0, 3] = np.nan
        else:
            m[:3, :3] = 0.0
        cam.world_from_camera = m
    else:
        setattr(cam, field, value)
    s = rn.Scene()
    with pytest.raises(ValueError, match="camera"):
        s.set_camera(cam)


def test_reprojection_far_off_screen_is_finite():
    """A previous camera with a minute field of view puts last frame's film positions ~1e20 px
    away: converting them to int was undefined behaviour. Now: no history there, finite pixels."""
    scene = S.build_scene(width=W, height=H)
    tiny = S.make_camera(width=W, height=H)
    tiny.half_width = 1e-18
    tiny.half_height = 1e-18
    prev = S.build_scene(width=W, height=H, camera=tiny)
    sess = rn.RestirSession(W, H, _params(bias="BASIC"))
    sess.set_scene(prev)
    sess.render_frame()
    sess.set_scene(scene)
    st = sess.render_frame()
    buf = np.empty(W * H * 4, np.float32)
    sess.read_frame(buf)
    assert np.isfinite(buf).all()
    assert st["temporal_reused"] == 0


def test_checkerboard_history_is_reindexed_when_the_light_list_changes():
    """Inactive checkerboard pixels keep their history for a frame; its light indices must be
    translated to the current scene before the next frame translates them again (they were
    two scenes old, and pointed at the wrong light or past the end of the list)."""
    def scene_with(lights):
        return S.build_scene(width=W, height=H, n_emissive=0, rect=False, sphere=False, sun=False, world=None,
                             extra_lights=lights)
    four = [_point((-1.5 + k, 0.5, 1.5), key=10 + k) for k in range(4)]
    a = scene_with(four)
    b = scene_with([_point((1.5, 0.5, 1.5), key=13)])  # only the last light stays: index 3 -> 0
    sess = rn.RestirSession(W, H, _params(checkerboard="BLACK", bias="BASIC"))
    sess.set_scene(a)
    sess.render_frame()
    sess.render_frame()
    lights = sess.reservoir_arrays()["light"]
    assert set(np.unique(lights)) - {-1} == {0, 1, 2, 3}
    sess.set_scene(b)
    sess.render_frame()
    lights = sess.reservoir_arrays()["light"]
    assert set(np.unique(lights)) <= {-1, 0}, np.unique(lights)
    sess.render_frame()
    buf = np.empty(W * H * 4, np.float32)
    sess.read_frame(buf)
    assert np.isfinite(buf).all()


def test_tile_settings_at_their_maxima_fit_in_memory():
    # 4096 tiles x 65536 lights asked for 45 GB in one allocation; the slots are now capped.
    P = _params()
    P.presampling.tile_count = 4096
    P.presampling.tile_size = 65536
    sess = rn.RestirSession(W, H, P)
    p = sess.params.presampling
    assert p.tile_count * p.tile_size <= 1 << 20 and p.tile_count >= 1 and p.tile_size >= 1
    sess.set_scene(S.build_scene(width=W, height=H))
    sess.render_frame()
    buf = np.empty(W * H * 4, np.float32)
    sess.read_frame(buf)
    assert np.isfinite(buf).all()


def test_the_addon_memory_estimate_counts_what_the_session_allocates():
    # export/memory.py writes the session's per-pixel bytes down by hand (it runs before the
    # core is loaded); a buffer or field added to the session must be added there too.
    from restir_addon.export import memory
    assert rn.RestirSession.bytes_per_pixel() == memory.SESSION_BYTES_PER_PIXEL


def test_a_session_too_large_for_memory_is_refused_before_allocating():
    per_px = rn.RestirSession.bytes_per_pixel()
    assert 300 < per_px < 1000
    w, h = 46000, 46000  # ~2.1e9 pixels: hundreds of GB
    with pytest.raises(ValueError, match="GB available"):
        rn.RestirSession(w, h, _params())


def test_lights_without_shadows_are_not_bsdf_candidates():
    """A light that casts no shadow lights the floor through an occluder by light sampling; BSDF
    rays are stopped by the occluder, so counting them in the MIS weights darkened it there."""
    import math

    def scene(cast_shadow):
        rect = S.overhead_rect(height=1.3, half=2.0)
        rect.cast_shadow = cast_shadow
        return S.build_scene(width=W, height=H, n_emissive=0, rect=False, sphere=False, sun=False, world=None,
                             extra_lights=(rect,), box=True)

    light_only = dict(mode="RIS", resampling="NONE", **{"initial.num_brdf_samples": 0})
    shadowed = S.seed_sweep(scene(True), W, H, light_only, seeds=range(1, 9), frames=1).mean(axis=0)
    open_ = scene(False)
    x0 = S.seed_sweep(open_, W, H, light_only, seeds=range(1, 257), frames=1)
    # Where the box shadows the floor when shadows are on: lit only through the occluder now.
    under = (shadowed < 0.6 * x0.mean(axis=0)) & (x0.mean(axis=0) > 0)
    assert under.sum() >= 10
    x1 = S.seed_sweep(open_, W, H, dict(mode="RIS", resampling="NONE", **{"initial.num_brdf_samples": 1}),
                      seeds=range(1, 257), frames=1)
    # Paired by seed: the light candidates use the same random stream with and without the BSDF
    # candidate (it has its own), so the difference isolates the BSDF technique's MIS share.
    d = x1[:, under].mean(axis=1) - x0[:, under].mean(axis=1)
    se = d.std(ddof=1) / math.sqrt(len(d))
    # Before: -2.1 % of the lit value there (z = -8.5 over 256 seeds); now the same estimate exactly.
    assert abs(d.mean()) <= 4.0 * se + 1e-7 * x0[:, under].mean(), (d.mean(), se)
