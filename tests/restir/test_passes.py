"""Pass-level checks of the ReSTIR session on small synthetic scenes, with edge cases.

Each test names the pass and the property; statistical checks reuse rt_stats.Comparison
(per-pixel Sidak z-test + image-mean test against the reference).
"""

import numpy as np
import pytest

import _restir_native as rn
import rt_scenes as S
import rt_stats as T

W, H = 48, 32
ALL_MODES = [("REFERENCE", "NONE"), ("BRDF", "NONE"), ("RIS", "NONE"), ("RESTIR", "NONE"), ("RESTIR", "TEMPORAL"),
             ("RESTIR", "SPATIAL"), ("RESTIR", "TEMPORAL_SPATIAL"), ("RESTIR", "FUSED")]


def session(scene, P, w=W, h=H):
    sess = rn.RestirSession(w, h, P)
    sess.set_scene(scene)
    return sess


def frame(sess, w=W, h=H):
    buf = np.empty(w * h * 4, dtype=np.float32)
    sess.read_frame(buf)
    return buf


def defaults(mode="RESTIR", resampling="TEMPORAL_SPATIAL", seed=1, **fields):
    """SDK defaults (RestirParams()) plus mode and "pass.field" overrides."""
    P = rn.RestirParams()
    P.frame.mode = getattr(rn.RenderMode, mode)
    P.frame.resampling = getattr(rn.ResamplingMode, resampling)
    P.frame.seed = seed
    P.frame.threads = 1
    for k, v in fields.items():
        S.set_field(P, k.replace("__", "."), v)
    return P


def finite_frames(scene, P, frames, w=W, h=H):
    sess = session(scene, P, w, h)
    out = []
    for _ in range(frames):
        st = sess.render_frame()
        f = frame(sess, w, h)
        assert np.all(np.isfinite(f)), "non-finite pixel"
        assert st["nonfinite"] == 0
        out.append(f)
    return sess, out, st


# ---- Scenes without usable light ----------------------------------------------------------------

@pytest.mark.parametrize("mode,resampling", ALL_MODES)
def test_no_lights_black_and_finite(mode, resampling):
    s = S.build_scene(n_emissive=0, rect=False, sphere=False, sun=False, world=None)
    _, frames, st = finite_frames(s, defaults(mode, resampling), 3)
    assert np.all(frames[-1].reshape(-1, 4)[:, :3] == 0.0)
    assert np.all(frames[-1].reshape(-1, 4)[:, 3] == 1.0)
    if mode != "REFERENCE":
        assert st["light_candidates"] == 0 and st["final_visibility_rays"] == 0


def _lights_away():
    """Every light points away from every visible surface: a rect emitting upwards above the
    ground, a sun shining from below the horizon, a spot aimed at the sky."""
    rect = rn.Light()
    rect.type = rn.LightType.RECT
    rect.position = (0.0, 0.5, 1.2)
    rect.direction = (0.0, 0.0, 1.0)
    rect.axis_u = (0.5, 0.0, 0.0)
    rect.axis_v = (0.0, 0.5, 0.0)
    rect.emission = (5.0, 5.0, 5.0)
    rect.visible_camera = False
    rect.key = 1
    sun = rn.Light()
    sun.type = rn.LightType.SUN
    sun.direction = (0.0, 0.0, 1.0)  # travels upwards: the sun is below the horizon
    sun.sun_half_angle = 0.05
    sun.emission = (3.0, 3.0, 3.0)
    sun.key = 2
    spot = rn.Light()
    spot.type = rn.LightType.SPOT
    spot.position = (0.0, 0.0, 0.5)
    spot.direction = (0.0, 0.0, 1.0)
    spot.spot_half_angle = 0.3
    spot.radius = 0.05
    spot.emission = (10.0, 10.0, 10.0)
    spot.visible_camera = False
    spot.key = 3
    # No box: its top face would see the spot's bulb from the side.
    return S.build_scene(n_emissive=0, rect=False, sphere=False, sun=False, world=None, box=False,
                         extra_lights=(rect, sun, spot))


@pytest.mark.parametrize("mode,resampling", ALL_MODES[1:])
def test_every_candidate_zero(mode, resampling):
    """All candidates have zero target: black, finite, every reservoir empty."""
    s = _lights_away()
    sess, frames, st = finite_frames(s, defaults(mode, resampling), 3)
    assert st["light_candidates"] > 0 or mode == "BRDF"
    assert np.all(frames[-1].reshape(-1, 4)[:, :3] == 0.0)
    r = sess.reservoir_arrays()
    assert np.all(r["light"] == -1) and np.all(r["ucw"] == 0.0)


# ---- Spatial pass ---------------------------------------------------------------------------------

def _allclose_frames(a, b):
    return np.allclose(a, b, rtol=2e-5, atol=1e-7)


@pytest.mark.parametrize("field,value", [("spatial.normal_threshold", 1.01), ("spatial.sampling_radius", 0.0)])
def test_every_neighbour_rejected_equals_no_spatial(field, value):
    """No neighbour accepted -> the spatial pass returns the centre reservoir: the same image as
    the same seed without spatial reuse (up to float rounding of W), no NaN.

    normal_threshold 1.01 is clamped to 1.0 by sanitize_params, which still accepts neighbours with
    an identical normal (every pixel of a flat face); the scene therefore has a smooth-shaded
    ground with a random normal per vertex and no box, so no two pixels share a normal. Pixel
    jitter is off: jittered pixels can sample points a fraction of a millimetre apart, whose
    normals then agree to float precision (one such pair in 4 frames happened with one seed)."""
    s = S.build_scene(bumpy=True, box=False)
    for with_temporal in (False, True):
        res = "TEMPORAL_SPATIAL" if with_temporal else "SPATIAL"
        base = "TEMPORAL" if with_temporal else "NONE"
        _, fa, st = finite_frames(s, defaults("RESTIR", res, frame__pixel_jitter=False,
                                              **{field.replace(".", "__"): value}), 4)
        _, fb, _ = finite_frames(s, defaults("RESTIR", base, frame__pixel_jitter=False), 4)
        assert st["spatial_neighbors"] == 0
        for a, b in zip(fa, fb):
            assert _allclose_frames(a, b), f"{field}={value} with_temporal={with_temporal}"


def test_normal_threshold_above_one_is_clamped():
    """On a flat ground, normal_threshold 1.01 (clamped to 1) still accepts neighbours."""
    s = S.build_scene()
    _, _, st = finite_frames(s, defaults("RESTIR", "SPATIAL", spatial__normal_threshold=1.01), 2)
    assert st["spatial_neighbors"] > 0


def test_depth_threshold_zero_disables_the_depth_test():
    """depth_threshold 0 means "no depth test" (RTXDI: threshold <= 0 disables), not "reject all"."""
    s = S.build_scene()
    _, _, st0 = finite_frames(s, defaults("RESTIR", "SPATIAL", spatial__depth_threshold=0.0), 2)
    _, _, st1 = finite_frames(s, defaults("RESTIR", "SPATIAL", spatial__depth_threshold=1e-7), 2)
    assert st0["spatial_neighbors"] > 0
    assert st1["spatial_neighbors"] < 0.1 * st0["spatial_neighbors"]


def test_discount_naive_samples_skips_short_histories():
    """discount_naive_samples: neighbours with M <= 2 are skipped. Spatial-only reservoirs have
    M = 1 (no neighbour used); after temporal reuse builds history they are used again."""
    s = S.build_scene()
    _, _, st = finite_frames(s, defaults("RESTIR", "SPATIAL", spatial__discount_naive_samples=True), 3)
    assert st["spatial_neighbors"] == 0
    _, _, st_off = finite_frames(s, defaults("RESTIR", "SPATIAL"), 3)
    assert st_off["spatial_neighbors"] > 0
    sess, _, _ = finite_frames(s, defaults("RESTIR", "TEMPORAL_SPATIAL", spatial__discount_naive_samples=True), 1)
    assert sess.render_frame()["spatial_neighbors"] == 0  # first frames: M <= 2 everywhere
    for _ in range(3):
        st = sess.render_frame()
    assert st["spatial_neighbors"] > 0


def test_discount_naive_samples_unbiased(scenes):
    """Skipping a neighbour removes its domain from the MIS as well: still unbiased."""
    kw = dict(resampling="TEMPORAL_SPATIAL", **{"spatial.discount_naive_samples": True})
    x = S.seed_sweep(*scenes.scene("standard"), kw, seeds=range(1, 129), frames=4)
    c = T.Comparison(x, scenes.ref("standard"), *scenes.scene("standard")[1:])
    print(f"\n[discount naive] {c.summary()}")
    assert c.per_pixel_ok and c.global_ok, c.summary()


# ---- Temporal pass --------------------------------------------------------------------------------

def test_max_history_zero_equals_ris():
    s = S.build_scene()
    _, fa, st = finite_frames(s, defaults("RESTIR", "TEMPORAL", temporal__max_history_length=0), 4)
    _, fb, _ = finite_frames(s, defaults("RIS", "NONE"), 4)
    assert st["temporal_reused"] == 0 and st["ms_temporal"] == 0.0
    for a, b in zip(fa, fb):
        assert np.array_equal(a, b)


def test_huge_history_m_is_clamped():
    """max_history_length 16383 over 40 frames with spatial reuse (M adds up over neighbours):
    M never exceeds the 14-bit cap 16383 and reaches it; images stay finite."""
    s = S.build_scene()
    P = defaults("RESTIR", "TEMPORAL_SPATIAL", temporal__max_history_length=16383,
                 temporal__accumulation_history_length=0)
    sess = session(s, P)
    max_m = 0.0
    for _ in range(40):
        st = sess.render_frame()
        assert st["nonfinite"] == 0
        m = sess.reservoir_arrays()["m"]
        assert np.all(m <= 16383.0) and np.all(m >= 0.0)
        max_m = max(max_m, float(m.max()))
        assert np.all(np.isfinite(frame(sess)))
    assert max_m == 16383.0


def test_camera_moved_reuses_and_disoccludes():
    """Camera panned by ~2.5 px: most pixels find their history, the pixels entering at the right
    border have none (M = 1 after the frame), motion vectors report the pan."""
    cam0 = S.make_camera(eye=(0.3, -3.0, 4.4), target=(0.0, 0.4, 0.2), width=W, height=H)
    cam1 = S.make_camera(eye=(0.6, -3.0, 4.4), target=(0.3, 0.4, 0.2), width=W, height=H)
    s0, s1 = S.build_scene(camera=cam0), S.build_scene(camera=cam1)
    # Boiling filter off: it empties (M = 0) a few reservoirs, which would blur the M bookkeeping.
    sess = session(s0, defaults("RESTIR", "TEMPORAL", temporal__enable_permutation_sampling=False,
                                temporal__enable_boiling_filter=False))
    sess.render_frame()
    sess.set_scene(s1)
    st = sess.render_frame()
    assert st["temporal_reused"] > 0.8 * W * H * 0.85 and st["disoccluded"] > 0
    mv = np.empty(W * H * 2, dtype=np.float32)
    sess.read_motion(mv)
    assert 1.5 < np.median(mv[0::2]) < 3.5
    m = sess.reservoir_arrays()["m"].reshape(H, W)
    # Last column: reprojects >= 2 px outside the image, beyond the +-1 px search of tries 1..8.
    right, interior = m[:, -1:], m[:, 4:-6]
    valid_r, valid_i = right > 0, interior > 0
    assert np.mean(right[valid_r] == 1.0) > 0.9          # disoccluded border: fresh reservoirs
    assert np.mean(interior[valid_i] == 2.0) > 0.9       # interior: one frame of history
    assert st["disoccluded"] == int(np.sum(m == 1.0))


def _standard(rect=True, rect_scale=1.0, emitters=True):
    return S.build_scene(rect=rect, n_emissive=240 if emitters else 0,
                         rect_emission=tuple(rect_scale * c for c in (14.0, 13.0, 11.0)))


def test_rebuilt_identical_scene_renders_the_same_frames():
    """A new Scene object per frame with the same content (an animation frame where nothing
    moved) matches feeding the same object: the power table is reused, no light counts as
    changed, the history is matched by key."""
    P = defaults("RESTIR", "TEMPORAL_SPATIAL")
    a, b = session(_standard(), P), session(_standard(), P)
    for f in range(4):
        st_b = b.render_frame()
        a.set_scene(_standard())
        st_a = a.render_frame()
        assert st_a["history_reduced"] == 0
        assert np.array_equal(frame(a), frame(b)), f"frame {f}"
    assert st_a["temporal_reused"] == st_b["temporal_reused"] > 0


def test_light_count_changes_without_local_lights():
    """Suns only (no local lights): going from one sun to two rebuilds the light tables (their
    size changes even though there is no power table)."""
    second = rn.Light()
    second.type = rn.LightType.SUN
    second.direction = (0.3, -0.2, -0.93)
    second.emission = (1.0, 0.9, 0.8)
    second.sun_half_angle = 0.05
    second.key = 77
    kw = dict(n_emissive=0, rect=False, sphere=False, world=None)
    one = S.build_scene(**kw)
    two = S.build_scene(**kw, extra_lights=(second,))
    assert two.num_lights == one.num_lights + 1
    sess = session(one, defaults("RESTIR", "TEMPORAL_SPATIAL"))
    for sc in (one, two, one, two):
        sess.set_scene(sc)
        sess.render_frame()
        assert np.all(np.isfinite(frame(sess)))


@pytest.mark.parametrize("removed", ["rect", "emitter_instance"])
def test_light_removed_between_frames(removed):
    """Frame 1..3 with all lights, then a new Scene without the rect (key 101) or without the
    emitter instance (key 3): reservoirs that pointed at it are killed, the others are
    translated (indices shift), nothing references an out-of-range light, images stay finite."""
    before = _standard()
    after = _standard(rect=removed != "rect", emitters=removed != "emitter_instance")
    assert after.num_lights < before.num_lights
    sess = session(before, defaults("RESTIR", "TEMPORAL_SPATIAL"))
    for _ in range(3):
        sess.render_frame()
    sess.set_scene(after)
    st = sess.render_frame()
    assert st["reservoirs_invalidated"] > 0
    assert st["temporal_reused"] > st["reservoirs_invalidated"]   # the other lights survive
    for _ in range(2):
        light = sess.reservoir_arrays()["light"]
        assert np.all(light < after.num_lights) and np.all(light >= -1)
        assert np.all(np.isfinite(frame(sess)))
        st = sess.render_frame()
        assert st["reservoirs_invalidated"] == 0


def test_light_removed_unbiased_afterwards():
    """After the removal the ray-traced pipeline is unbiased for the new scene (per-pixel and
    image-mean test on the 2nd frame after the change)."""
    before, after = _standard(), _standard(rect=False)
    seq = [before, before, after, after]
    ref = S.reference_stats(after, W, H, batches=16, spp=128)
    # 288 seeds: at 96 the light-cells default (new random streams) drew z = -3.01 at seeds 1-96
    # and +0.38 / +1.61 at seeds 200-295 / 400-495 (power tiles: +1.62 / +0.94 / -0.02); the
    # test's level is per test, so a wider sample rather than other seeds.
    x = S.seed_sweep(None, W, H, dict(), seeds=range(1, 289), frames=4, scene_sequence=seq)
    c = T.Comparison(x, ref, W, H)
    print(f"\n[light removed] {c.summary()}")
    assert c.per_pixel_ok and c.global_ok, c.summary()


def test_light_repowered_is_evaluated_anew():
    """Rect light x10 between frames (same key): where it dominates, the next frames are ~10x
    brighter at once (the target is evaluated with the new light data; no stale radiance is
    carried in the reservoirs), with the SDK default settings."""
    def scene(scale):
        return S.build_scene(n_emissive=0, sun=False, sphere=False, world=(0.02, 0.02, 0.02),
                             rect_emission=tuple(scale * c for c in (14.0, 13.0, 11.0)))

    lo, hi = scene(1.0), scene(10.0)
    ref_lo = S.reference_stats(lo, W, H, batches=8, spp=128)
    ref_hi = S.reference_stats(hi, W, H, batches=8, spp=128)
    gain = ref_hi.mean / np.maximum(ref_lo.mean, 1e-9)
    dominated = gain > 8.0          # the rect carries > ~78 % of the light there
    assert dominated.sum() > 50

    def one(seed):
        sess = session(lo, defaults("RESTIR", "TEMPORAL_SPATIAL", seed=seed))
        for _ in range(4):
            sess.render_frame()
        before = S.luminance(frame(sess))
        sess.set_scene(hi)
        sess.render_frame()
        return before, S.luminance(frame(sess))

    res = S.parallel_map(one, range(1, 33))
    before = np.mean([b for b, _ in res], axis=0)
    after = np.mean([a for _, a in res], axis=0)
    measured = after[dominated].sum() / before[dominated].sum()
    expected = ref_hi.mean[dominated].sum() / ref_lo.mean[dominated].sum()
    print(f"\n[repower] brightness gain {measured:.3f}, reference {expected:.3f}")
    assert abs(measured / expected - 1.0) < 0.08


# ---- Boiling filter -------------------------------------------------------------------------------

def _planted_scene():
    """Sun + box + a dim small sphere light: in the box shadow the unshadowed target prefers the
    (occluded) sun, so a dim-light sample selected there gets W ~ p_sun / p_dim ~ 1e4 -- the
    "highly unlikely light" firefly the boiling filter is meant to remove."""
    dim = rn.Light()
    dim.type = rn.LightType.POINT
    dim.position = (1.5, 1.0, 0.3)
    dim.radius = 0.03
    dim.emission = (0.003, 0.003, 0.003)
    dim.key = 555
    return S.build_scene(n_emissive=0, rect=False, sphere=False, world=None, extra_lights=(dim,))


def _boil_reference(res_off, strength=0.2):
    """Python model of the boiling filter on 8x8 groups (aligned; the 16x16 pass blocks are
    multiples of 8): W > (10/s - 9) * mean of the non-zero W -> empty reservoir."""
    s = float(np.float32(strength))
    mult = 10.0 / s - 9.0
    ucw = res_off["ucw"].reshape(H, W).astype(np.float64)
    keep = np.ones_like(ucw, dtype=bool)
    for gy in range(0, H, 8):
        for gx in range(0, W, 8):
            g = ucw[gy:gy + 8, gx:gx + 8]
            nz = g[g > 0]
            if nz.size == 0:
                continue
            keep[gy:gy + 8, gx:gx + 8] = ~(g > nz.mean() * mult)
    return keep.reshape(-1)


def test_boiling_filter_removes_planted_fireflies():
    """Frame 1 is the first temporal frame, so with the same seed the temporal output before the
    filter is the same with the filter on or off: the filter must remove exactly the reservoirs
    the model predicts (M = 0), and stats["reservoirs_boiled"] counts them."""
    s = _planted_scene()
    removed_total = 0
    for seed in range(1, 17):
        kw = dict(temporal__enable_permutation_sampling=False, shading__discard_invisible_samples=False,
                  shading__reuse_final_visibility=False, seed=seed)
        off = session(s, defaults("RESTIR", "TEMPORAL", temporal__enable_boiling_filter=False, **kw))
        on = session(s, defaults("RESTIR", "TEMPORAL", temporal__enable_boiling_filter=True, **kw))
        for sess in (off, on):
            sess.render_frame()
        st_off, st_on = off.render_frame(), on.render_frame()
        r_off, r_on = off.reservoir_arrays(), on.reservoir_arrays()
        keep = _boil_reference(r_off)
        assert st_off["reservoirs_boiled"] == 0
        assert st_on["reservoirs_boiled"] == int((~keep).sum())
        assert np.array_equal(r_on["light"][keep], r_off["light"][keep])
        assert np.array_equal(r_on["ucw"][keep], r_off["ucw"][keep])
        assert np.all(r_on["light"][~keep] == -1) and np.all(r_on["m"][~keep] == 0)
        removed_total += int((~keep).sum())
        # What was removed are the high-W outliers: at least 41x the image median of W.
        if (~keep).any():
            assert r_off["ucw"][~keep].min() > 41.0 * np.median(r_off["ucw"][r_off["ucw"] > 0])
    assert removed_total > 0


def test_boiling_filter_quiet_without_outliers():
    """Sun only, no occluder shadowing a second light: every W is similar, nothing is boiled."""
    s = S.build_scene(n_emissive=0, rect=False, sphere=False, world=None)
    sess = session(s, defaults("RESTIR", "TEMPORAL_SPATIAL"))
    for _ in range(6):
        assert sess.render_frame()["reservoirs_boiled"] == 0


# ---- Checkerboard, light tiles, tiny images -------------------------------------------------------

@pytest.mark.parametrize("field", ["BLACK", "WHITE"])
def test_checkerboard_halves_the_work(field):
    s = S.build_scene()
    _, _, full = finite_frames(s, defaults("RESTIR", "TEMPORAL_SPATIAL", shading__reuse_final_visibility=False), 3)
    P = defaults("RESTIR", "TEMPORAL_SPATIAL", shading__reuse_final_visibility=False)
    P.frame.checkerboard = getattr(rn.CheckerboardMode, field)
    sess = session(s, P)
    stats = [sess.render_frame() for _ in range(4)]
    for st in stats[1:]:
        assert 0.4 < st["final_visibility_rays"] / full["final_visibility_rays"] < 0.6
        assert 0.4 < st["initial_visibility_rays"] / full["initial_visibility_rays"] < 0.6
        assert 0.4 < st["light_candidates"] / full["light_candidates"] < 0.6
    # The two fields alternate: together two consecutive frames did (about) the full work.
    both = stats[2]["light_candidates"] + stats[3]["light_candidates"]
    assert abs(both / full["light_candidates"] - 1.0) < 0.05
    assert np.all(np.isfinite(frame(sess)))


@pytest.mark.parametrize("count,size", [(1, 1), (1, 1024), (128, 1), (4, 16)])
def test_light_tiles_any_size_unbiased(scenes, count, size):
    """tile_count 1 / tile_size 1 (every pixel block draws all its candidates from one light):
    correlated but still unbiased; RIS against the reference."""
    s, w, h = scenes.scene("standard")
    ref = scenes.ref("standard")
    kw = dict(mode="RIS", resampling="NONE", **{"presampling.tile_size": size})
    x = S.seed_sweep(s, w, h, kw, seeds=range(1, 129), frames=1, tile_count=count)
    c = T.Comparison(x, ref, w, h)
    print(f"\n[tiles {count}x{size}] {c.summary()}")
    assert c.per_pixel_ok and c.global_ok, c.summary()


@pytest.mark.parametrize("w,h", [(1, 1), (1, 7), (7, 1), (17, 1)])
@pytest.mark.parametrize("mode,resampling,bias", [m + ("BASIC",) for m in ALL_MODES] + [
    ("RESTIR", r, b) for r in ("TEMPORAL_SPATIAL", "FUSED") for b in ("PAIRWISE", "RAY_TRACED")])
def test_tiny_images(w, h, mode, resampling, bias):
    cam = S.make_camera(width=max(w, 2), height=max(h, 2))
    s = S.build_scene(width=w, height=h, camera=cam)
    P = defaults(mode, resampling, **{"temporal.bias_correction": getattr(rn.BiasCorrection, bias),
                                      "spatial.bias_correction": getattr(rn.BiasCorrection, bias)})
    P.presampling.tile_count = 4
    sess = session(s, P, w, h)
    for _ in range(3):
        st = sess.render_frame()
        assert st["nonfinite"] == 0
    buf = frame(sess, w, h)
    assert np.all(np.isfinite(buf))
    acc = np.empty(w * h * 4, dtype=np.float32)
    sess.read_accumulated(acc)
    assert np.all(np.isfinite(acc))


def test_reference_filter_width_tiny():
    """ReferenceParams.filter_width = 0.001 samples the pixel centre (FilterSampler clamps to
    1e-3 px and tabulates a window of 2w: offsets within +-0.001 px): its depth pass matches a
    session with pixel_jitter off, which is what the per-pixel unbiasedness tests rely on."""
    s, w, h = S.named_scene("standard")
    rp = rn.ReferenceParams()
    rp.filter_width = 0.001
    rp.threads = 1
    r = rn.ReferenceRenderer(s, w, h, rp)
    r.render(0, 16)
    zr = np.empty(w * h, dtype=np.float32)
    r.read_depth(zr)
    sess = session(s, defaults("RIS", "NONE", frame__pixel_jitter=False))
    sess.render_frame()
    zs = np.empty(w * h, dtype=np.float32)
    sess.read_depth(zs)
    hit = zs < 1e9
    assert np.array_equal(hit, zr < 1e9)
    assert np.allclose(zr[hit], zs[hit], rtol=1e-4)
