"""Unbiasedness of the ReSTIR DI core, measured against the reference integrator.

Method (rt_stats.Comparison, docs/restir-validation.md): K independent seeds, each a fresh
RestirSession rendering F frames (the last frame is the sample), per-pixel luminance mean and
standard error over the seeds; the reference (ReferenceRenderer, 16 independent batches x 128 spp
at the pixel centre) adds its own measured noise. Per-pixel two-sided z-test with a Sidak
correction over the pixels (family-wise alpha = 0.01) and a z-test on the image mean.

Frame counts: the runs with temporal reuse render long enough that the temporal history cap
(temporal.max_history_length, default 20: the history's M is clamped to 20 x the current M) binds
in the sampled frame, so the steady state a user renders in is what is tested, not the first few
frames of a history. This is asserted, not assumed: every session's reservoir M is read before the
last frame (the history that frame loads) and must exceed the cap on >= 90 % of the pixels
(``_assert_history_capped``). Measured on the standard scene, one seed, 16 light tiles: with
temporal reuse alone the history's M is the frame count (1, 2, ...) until it reaches 21 (20 + the
current 1) at frame 21, so the cap first binds at frame 22; T+S spatial reuse adds the neighbours'
M and the cap binds for 91 % of the pixels at frame 4 and 96 % from frame 5; the fused pass grows M
slowly (95 % at frame 15).

Every mode that claims to be unbiased must pass both; the biased modes must fail (the test has
power) or stay within a measured bound; their measured bias is printed (run with -s) and
recorded in docs/restir-validation.md (tests/restir/validation_report.py regenerates it).
"""

import numpy as np
import pytest

import rt_scenes as S
import rt_stats as T

W, H = 48, 32

# Frames per session by resampling mode (module doc: the history cap must bind in the last frame).
F_TEMPORAL = 24
F_TS = 6
F_FUSED = 16
F_SPATIAL = 4      # no temporal history: the spatial pass reuses only this frame's reservoirs

# name -> (scene, restir_params kwargs, frames, seeds)
UNBIASED = {
    "ris": ("standard", dict(mode="RIS", resampling="NONE"), 1, 256),
    # BRDF mode on every light type BSDF rays can hit, a rect in front of the sun and the world.
    "brdf_overlap": ("brdf_overlap", dict(mode="BRDF", resampling="NONE", **{"initial.brdf_cutoff": 0.0}), 1, 1024),
    "temporal_rt_discard": ("standard", dict(resampling="TEMPORAL", discard=True), F_TEMPORAL, 128),
    "temporal_rt_keep": ("standard", dict(resampling="TEMPORAL", discard=False), F_TEMPORAL, 128),
    "spatial_rt_discard": ("standard", dict(resampling="SPATIAL", discard=True), F_SPATIAL, 128),
    "spatial_rt_keep": ("standard", dict(resampling="SPATIAL", discard=False), F_SPATIAL, 128),
    "temporal_spatial_rt_discard": ("standard", dict(resampling="TEMPORAL_SPATIAL", discard=True), F_TS, 128),
    "temporal_spatial_rt_keep": ("standard", dict(resampling="TEMPORAL_SPATIAL", discard=False), F_TS, 128),
    # Delta lights (point r = 0, sun angle 0) and a glossy ground: light sampling only.
    "glossy_delta_ris": ("glossy_delta", dict(mode="RIS", resampling="NONE"), 1, 256),
    "glossy_delta_temporal_spatial_rt": ("glossy_delta", dict(resampling="TEMPORAL_SPATIAL"), F_TS, 128),
    # Uniform and power (alias table) local-light selection instead of the light tiles.
    "uniform_lights_temporal_spatial_rt": ("standard", dict(**{"presampling.local_light_sampling":
                                                                 S.rn.LocalLightSampling.UNIFORM}), F_TS, 128),
    "power_lights_ris": ("standard", dict(mode="RIS", resampling="NONE",
                                          **{"presampling.local_light_sampling": S.rn.LocalLightSampling.POWER}), 1, 256),
    # Light cells: RIS alone with 8 px cells (pixels jitter into neighbouring cells) and tables of
    # 4..6 lights (most lights outside them: the power share must cover them), and the default
    # resampling with the default cells.
    "cells_ris": ("standard", dict(mode="RIS", resampling="NONE", **{
        "presampling.local_light_sampling": S.rn.LocalLightSampling.CELLS, "presampling.cell_size": 8,
        "presampling.cell_min_lights": 4, "presampling.cell_max_lights": 6}), 1, 256),
    "cells_temporal_spatial_rt": ("standard", dict(**{"presampling.local_light_sampling":
                                                      S.rn.LocalLightSampling.CELLS}), F_TS, 128),
    # Occlusion-free scene: 1/M (OFF) and BASIC normalisations are unbiased when every domain
    # can produce every sample (identical supports), i.e. their bias is purely a visibility bias.
    "open_off": ("open", dict(bias="OFF"), F_TS, 128),
    "open_basic": ("open", dict(bias="BASIC"), F_TS, 128),
    # Pairwise MIS in spatial reuse (temporal: Basic), alone and after temporal reuse; the
    # disocclusion boost makes these 8 neighbours (the per-candidate Basic path takes <= 3).
    "open_pairwise_spatial": ("open", dict(bias="PAIRWISE", resampling="SPATIAL"), F_SPATIAL, 128),
    "open_pairwise": ("open", dict(bias="PAIRWISE"), F_TS, 128),
    # Fused spatiotemporal: temporal and spatial candidates from the previous frame in one pass.
    "fused_rt_keep": ("standard", dict(resampling="FUSED", discard=False), F_FUSED, 128),
    "open_fused_basic": ("open", dict(resampling="FUSED", bias="BASIC"), F_FUSED, 128),
}

HISTORY_CAPPED_FRACTION = 0.9

# Significance: one Bonferroni level over the module's unbiasedness comparisons (each a per-pixel
# Sidak test and an image-mean test): test_unbiased x len(UNBIASED), the two BRDF-cutoff tests,
# the two scene-change tests, RIS additivity and the two slow 512-seed runs. A per-test 0.01 made
# a false failure somewhere in the module likely whenever the core's random streams change
# (~0.5 expected over these ~50 tests): measured after a core change on this day, two tests
# failed at image-mean z = 2.68 / 2.69 (crit 2.58) and passed with other seeds
# (z -0.54; -0.97 and +0.56). With FAMILY_ALPHA = 0.01 over the module the per-test level is
# 0.01 / (2 x 25) = 2e-4: image-mean crit 3.72 instead of 2.58, per-pixel 5.3 instead of 4.51.
# The biased modes stay far beyond it (z ~ -130); the calibration tests below measure the
# procedure at 0.01 and 0.1, where false positives are frequent enough to count.
FAMILY_ALPHA = 0.01
N_UNBIASED_COMPARISONS = len(UNBIASED) + 7
ALPHA = FAMILY_ALPHA / (2 * N_UNBIASED_COMPARISONS)


def _uses_history(kw):
    return kw.get("mode", "RESTIR") == "RESTIR" and kw.get("resampling", "TEMPORAL_SPATIAL") in (
        "TEMPORAL", "TEMPORAL_SPATIAL", "FUSED")


def sweep(scene, width, height, kw, *, seeds, frames, tile_count=16, scene_sequence=None):
    """rt_scenes.seed_sweep (same sessions, same samples) that also reads every session's reservoir
    M before the last frame (the history that frame's temporal pass loads) and after it.

    Returns (luminance [K, H*W], m_history [K, H*W], m_last [K, H*W], the history cap in force
    for the last frame: max_history_length unless an accumulation_history_length is asked for)."""
    def one(seed):
        P = S.restir_params(seed=seed, **kw)
        P.presampling.tile_count = tile_count
        P.frame.threads = 1
        if "temporal.accumulation_history_length" not in kw:
            # The short cap the session applies while frames are averaged (an F12 still) would
            # replace max_history_length from the second frame on: these runs test the long
            # history of the viewport and animations (test_f12_accumulation.py tests the short one).
            P.temporal.accumulation_history_length = 0
        sess = S.rn.RestirSession(width, height, P)
        buf = np.empty(width * height * 4, dtype=S.F32)
        m_hist = None
        for f in range(frames):
            if scene_sequence is not None:
                sess.set_scene(scene_sequence[f])
            elif f == 0:
                sess.set_scene(scene)
            if f == frames - 1:
                m_hist = np.array(sess.reservoir_arrays()["m"], dtype=np.float64)
            sess.render_frame()
        sess.read_frame(buf)
        m_last = np.array(sess.reservoir_arrays()["m"], dtype=np.float64)
        acc = int(P.temporal.accumulation_history_length)
        cap = int(P.temporal.max_history_length)
        return S.luminance(buf), m_hist, m_last, min(cap, acc) if acc > 0 else cap

    res = S.parallel_map(one, seeds)
    return (np.array([r[0] for r in res]), np.array([r[1] for r in res]),
            np.array([r[2] for r in res]), res[0][3])


def _assert_history_capped(label, m_hist, m_last, cap, temporal_only):
    """The temporal history cap bound in the sampled frame: the history M it loaded exceeded
    cap x M_current (M_current = 1: an initial RIS reservoir counts as one sample) on >= 90 % of
    the shaded pixels of every seed. With temporal reuse alone the clamp is also visible in the
    result: where the history exceeded the cap, M after the last frame is at most cap + 1 (it
    would be the frame count without the clamp), and cap + 1 on >= 90 % of those pixels (the rest
    lost their history in the last frame: a failed reprojection test restarts at M = 1)."""
    assert cap == 20, f"the history cap is {cap}: the frame counts were chosen for max_history_length 20"
    valid = m_last > 0
    frac = np.array([np.mean(h[v] > cap) for h, v in zip(m_hist, valid)])
    print(f"[{label}] history M > {cap} before the last frame: {frac.min():.3f} .. {frac.max():.3f} "
          f"of the pixels per seed; median M {np.median(m_hist[valid]):.0f}")
    assert frac.min() >= HISTORY_CAPPED_FRACTION, (
        f"{label}: the history cap did not bind: only {frac.min():.1%} of the pixels of the worst seed "
        f"had a history M > {cap} (need {HISTORY_CAPPED_FRACTION:.0%}); render more frames")
    if temporal_only:
        after = m_last[valid & (m_hist > cap)]
        assert after.max() <= cap + 1, f"{label}: M {after.max()} after the last frame: the cap did not clamp"
        assert np.mean(after == cap + 1) >= HISTORY_CAPPED_FRACTION, (
            f"{label}: only {np.mean(after == cap + 1):.1%} of the capped pixels ended at M = cap + 1")


def run(scenes, name, kw, frames, k, seed0=1, check_history=None):
    s, w, h = scenes.scene(name)
    x, m_hist, m_last, cap = sweep(s, w, h, kw, seeds=range(seed0, seed0 + k), frames=frames)
    if check_history is None:
        check_history = _uses_history(kw)
    if check_history:
        _assert_history_capped(name, m_hist, m_last, cap, kw.get("resampling") == "TEMPORAL")
    return T.Comparison(x, scenes.ref(name), w, h, alpha=ALPHA)


@pytest.mark.parametrize("case", list(UNBIASED))
def test_unbiased(scenes, case):
    name, kw, frames, k = UNBIASED[case]
    c = run(scenes, name, kw, frames, k)
    print(f"\n[{case}] {c.summary()}")
    assert c.per_pixel_ok, f"{case}: per-pixel bias: {c.summary()} failing pixels {c.failures[:20]}"
    assert c.global_ok, f"{case}: image-mean bias: {c.summary()}"


def test_brdf_mode_with_default_cutoff(scenes):
    """BRDF mode with the default brdf_cutoff (1e-4) on the standard scene.

    The cutoff drops BSDF hits farther than sqrt((1/c - 1) p_bsdf) (the SDK's ray length limit), a
    bias that only matters at grazing angles (<0.5 deg for lights 5 m away at c = 1e-4): the
    standard scene has no such configuration, so the test must pass. Small emitters make BSDF
    hits rare, hence more seeds.
    """
    c = run(scenes, "standard", dict(mode="BRDF", resampling="NONE"), 1, 512)
    print(f"\n[brdf default cutoff] {c.summary()}")
    assert c.per_pixel_ok and c.global_ok, c.summary()


def test_ris_with_large_brdf_cutoff_is_unbiased(scenes):
    """A BSDF candidate beyond the cutoff distance gets no BSDF term in its MIS weight, so the
    BSDF technique must not produce it either (the SDK truncates the ray at tMax). Before the fix
    in restir_session.cpp pass_initial, such hits were streamed with weight p/(N_L p_L): RIS was
    +3.2 % too bright on this scene at brdf_cutoff = 0.1 (z = 38)."""
    kw = dict(mode="RIS", resampling="NONE", **{"initial.brdf_cutoff": 0.1})
    c = run(scenes, "cutoff", kw, 1, 128)
    print(f"\n[ris cutoff 0.1] {c.summary()}")
    assert c.per_pixel_ok and c.global_ok, c.summary()


# ---- Power: the deliberately biased modes must fail the same test -------------------------------

BIASED_FRAMES, BIASED_SEEDS = F_TS, 128

# Measured image-mean bias (ratio - 1) of the biased normalisations in exactly this test's
# configuration (standard scene, T+S, discard on, 6 frames, 128 seeds, the session reference):
# mean and standard deviation over 16 disjoint sets of 128 seeds (set 0 = this test's seeds),
#   .venv/bin/python tests/restir/validation_report.py --bias-spread 16      (~8-12 min)
# OFF -16.69 % (sd 0.07 %, sets -16.84 .. -16.53 %), BASIC -15.28 % (sd 0.07 %, -15.40 .. -15.15 %),
# PAIRWISE -16.29 % (sd 0.07 %, -16.40 .. -16.16 %); the same against a 4x finer reference
# (32 x 512 spp) to 0.02 %, so the reference adds no offset. The test's own rel_bias_se (estimator
# and reference noise): 0.11-0.13 %. The native build of an hour earlier gave -16.72 / -15.26 /
# -16.34 % with sd 0.16 / 0.16 / 0.09 %.
# Bound: measured mean +- 4 sigma, sigma = the largest of those spreads and the per-run se
# (OFF, BASIC 0.16 %, PAIRWISE 0.11 %): a redraw of the seeds falls outside with probability
# < 1e-4, while a change of the normalisation's bias by more than ~0.5 points fails (the run
# length alone moves BASIC from -12.4 % at 4 frames to -15.3 % at 6). A deliberate change to these
# passes must re-measure (command above) and update the numbers here and in docs/testing.md.
BIAS_MEASURED = {"OFF": (-0.1669, 0.0016), "BASIC": (-0.1528, 0.0016), "PAIRWISE": (-0.1629, 0.0011)}
BIAS_MARGIN_SIGMAS = 4.0
# The configuration those bounds were measured in: the 32 px spatial radius as given, not scaled
# down for the 48 px wide image (spatial.radius_reference_width; the bias of a normalisation
# depends on how far its neighbours are: PAIRWISE reads -12.9 % with the scaled 4 px radius).
BIASED_KW = {"spatial__radius_reference_width": 0.0}


@pytest.mark.parametrize("bias", ["OFF", "BASIC", "PAIRWISE"])
def test_biased_normalisation_fails(scenes, bias):
    """OFF (1/M), BASIC and PAIRWISE (MIS without visibility) with discard on, on the standard
    scene whose box and emitter cloud shadow every light: the same procedure must reject them,
    and their darkening (at shadow boundaries) must be the measured one (BIAS_MEASURED)."""
    c = run(scenes, "standard", dict(bias=bias, **BIASED_KW), BIASED_FRAMES, BIASED_SEEDS)
    mean, sigma = BIAS_MEASURED[bias]
    lo, hi = mean - BIAS_MARGIN_SIGMAS * sigma, mean + BIAS_MARGIN_SIGMAS * sigma
    print(f"\n[{bias}] {c.summary()} bias {100 * c.rel_bias:+.2f}% (bound {100 * lo:+.2f} .. {100 * hi:+.2f}%)")
    assert not c.per_pixel_ok, f"{bias} not detected per pixel: {c.summary()}"
    assert not c.global_ok, f"{bias} not detected on the image mean: {c.summary()}"
    assert lo < c.rel_bias < hi, (f"{bias}: bias {100 * c.rel_bias:+.2f} % outside the measured "
                                  f"{100 * lo:+.2f} .. {100 * hi:+.2f} %: {c.summary()}")


# name -> (restir_params kwargs, bound on |image-mean ratio - 1|, expected sign or 0)
BIASED = {
    # Boiling filter (strength 0.2): drops reservoirs whose W exceeds 41x the 8x8 group mean,
    # i.e. only rare extreme samples -> a small darkening (measured -0.9 %).
    "boiling_filter": (dict(boiling=True), 0.03, -1),
    # Reused final visibility (max age 4, 16 px): brightens shadow edges (measured +3.5 %).
    "visibility_reuse": (dict(reuse_vis=True), 0.07, +1),
    # Checkerboard: the inactive half copies the lighting of a horizontal neighbour (measured
    # -0.6 %; -3.6 % before 34279b9, when the copy also took the neighbour's emission).
    "checkerboard": (dict(checkerboard="BLACK"), 0.03, 0),
}


@pytest.mark.parametrize("case", list(BIASED))
def test_biased_mode_bound(scenes, case):
    kw, bound, sign = BIASED[case]
    # 4 frames as when the bounds were measured; a bound, not an unbiasedness run.
    c = run(scenes, "standard", kw, 4, 128, check_history=False)
    print(f"\n[{case}] {c.summary()} bias {100 * c.rel_bias:+.2f}%")
    assert abs(c.rel_bias) < bound, c.summary()
    if sign:
        assert np.sign(c.rel_bias) == sign or abs(c.rel_bias) < 2 * c.rel_bias_se, c.summary()


# ---- Changing scenes: history across camera motion and a re-powered light ------------------------

def _sequence(frames, *, move=False, repower_last=None, move_box=False, width=W, height=H):
    seq = []
    for f in range(frames):
        eye = (0.3 + (0.06 * f if move else 0.0), -3.0 + (0.05 * f if move else 0.0), 4.4)
        cam = S.make_camera(eye=eye, width=width, height=height)
        kw = {}
        if move_box:  # the occluder slides 40 cm per frame: its shadow moves under the history
            kw["box_offset"] = (0.4 * f - 1.0, 0.0, 0.0)
        if repower_last is not None and f == frames - 1:
            kw["rect_emission"] = tuple(repower_last * c for c in (14.0, 13.0, 11.0))
        seq.append(S.build_scene(width=width, height=height, camera=cam, **kw))
    return seq


@pytest.mark.parametrize("change", ["camera_motion", "light_repowered", "occluder_moved"])
def test_unbiased_across_scene_changes(change):
    """Ray-traced temporal+spatial reuse stays unbiased when the previous frame's surfaces differ
    (camera moving every frame: the previous-domain target uses the previous G-buffer) and when a
    light's power changes (the previous-domain target uses the previous light data). Every frame
    is a new Scene object: lights and instances are matched by key."""
    frames = F_TS
    # occluder_moved: Ray traced correction must test previous-frame visibility in the previous
    # frame's BVH (RTXDI keeps the previous TLAS); testing it in the current one was biased
    # (measured with that build: image-mean ratio 0.980, global z = -13.6).
    seq = _sequence(frames, move=change == "camera_motion",
                    repower_last=3.0 if change == "light_repowered" else None,
                    move_box=change == "occluder_moved")
    ref = S.reference_stats(seq[-1], W, H, batches=16, spp=128)
    x, m_hist, m_last, cap = sweep(None, W, H, dict(), seeds=range(1, 129), frames=frames, scene_sequence=seq)
    _assert_history_capped(change, m_hist, m_last, cap, temporal_only=False)
    c = T.Comparison(x, ref, W, H, alpha=ALPHA)
    print(f"\n[{change}] {c.summary()}")
    assert c.per_pixel_ok and c.global_ok, c.summary()


# ---- Self-check of the procedure: its false-positive rate, measured -------------------------------

def _binomial_upper(n, p, z=3.09):
    """Most rejections consistent with a rate p in n runs: n p + 3.09 binomial sd + 1 (one-sided
    1e-3 allowance for the finite number of runs)."""
    return n * p + z * np.sqrt(n * p * (1 - p)) + 1.0


SUITE_ALPHA, CAL_ALPHA = 0.01, 0.1   # the tests' family-wise level; a level with more events


def test_false_positive_rate_synthetic():
    """The procedure (rt_stats.Comparison, K = 128, 48x32) on synthetic samples whose expectation
    is known (rt_stats.SYNTHETIC_MODELS: Gaussian, rare events, lognormal, spatially correlated),
    each run against a reference of 16 batches x 128 samples drawn the same way (one reference per
    4 runs): per-pixel (Sidak) and image-mean rejections must be at or below their nominal rate,
    per model, within the binomial allowance (_binomial_upper), at alpha 0.01 and at 0.1."""
    rng = np.random.default_rng(2024)
    runs = 100
    for model in T.SYNTHETIC_MODELS:
        rej = {a: [0, 0] for a in (SUITE_ALPHA, CAL_ALPHA)}
        for i in range(runs):
            if i % 4 == 0:
                ref = T.SyntheticReference(rng, model, W, H)
            c = T.Comparison(T.synthetic_samples(rng, model, 128, W, H), ref, W, H)
            for a in rej:
                pp, g = T.rejections_at(c, a)
                rej[a][0] += pp
                rej[a][1] += g
        print(f"\n[fpr synthetic {model}] rejections of {runs} runs (per pixel, image mean): {rej}")
        for a, (pp, g) in rej.items():
            assert pp <= _binomial_upper(runs, a), (model, a, rej)
            assert g <= _binomial_upper(runs, a), (model, a, rej)


def test_false_positive_rate_native(scenes):
    """The whole procedure on real renders of an unbiased mode: RIS (1 frame) on the standard
    scene, 24 disjoint sets of 128 seeds against the shared reference. Rejections per test (per
    pixel, image mean) at alpha 0.01 and 0.1 must be at or below nominal within the binomial
    allowance (at 0.01: at most 2 of 24; at 0.1: at most 7 of 24)."""
    sets, k = 24, 128
    s, w, h = scenes.scene("standard")
    ref = scenes.ref("standard")
    rej = {a: [0, 0] for a in (SUITE_ALPHA, CAL_ALPHA)}
    for j in range(sets):
        x = S.seed_sweep(s, w, h, dict(mode="RIS", resampling="NONE"), seeds=range(20_000 + j * k, 20_000 + (j + 1) * k),
                         frames=1)
        c = T.Comparison(x, ref, w, h)
        for a in rej:
            pp, g = T.rejections_at(c, a)
            rej[a][0] += pp
            rej[a][1] += g
    print(f"\n[fpr native RIS] rejections of {sets} sets (per pixel, image mean): {rej}")
    for a, (pp, g) in rej.items():
        assert pp <= _binomial_upper(sets, a) and g <= _binomial_upper(sets, a), (a, rej)


@pytest.mark.slow
def test_false_positive_rate(scenes):
    """Applies the whole procedure to an unbiased mode with reuse on 6 disjoint seed sets: at
    family-wise alpha = 0.01 at most one rejection (per-pixel or global) may occur by chance
    (P(>=2 of 12) ~ 0.6 % if the tests are calibrated)."""
    rejections = 0
    for rep in range(6):
        c = run(scenes, "standard", dict(resampling="TEMPORAL_SPATIAL"), F_TS, 128, seed0=10_000 + 1000 * rep)
        print(f"\n[fpr {rep}] {c.summary()}")
        rejections += sum(T.rejections_at(c, SUITE_ALPHA))
    assert rejections <= 1


@pytest.mark.slow
@pytest.mark.parametrize("case", ["temporal_spatial_rt_discard", "temporal_spatial_rt_keep"])
def test_unbiased_big(scenes, case):
    """Larger version: 512 seeds, 8 frames, the default 128 light tiles, finer reference."""
    name, kw, _, _ = UNBIASED[case]
    s, w, h = scenes.scene(name)
    x = S.seed_sweep(s, w, h, kw, seeds=range(50_000, 50_512), frames=8, tile_count=128)
    c = T.Comparison(x, scenes.ref(name, batches=32, spp=512), w, h, alpha=ALPHA)
    print(f"\n[{case} big] {c.summary()}")
    assert c.per_pixel_ok and c.global_ok, c.summary()


# ---- Known bug: light shapes stop BSDF rays but not shadow rays ----------------------------------

class _SumRef:
    """Reference of two lights rendered separately and added (direct light is linear in them)."""

    def __init__(self, a, b):
        self.mean = a.mean + b.mean
        self.se = np.sqrt(a.se ** 2 + b.se ** 2)
        self.image_mean_se = float(np.hypot(a.image_mean_se, b.image_mean_se))


# Light shapes are transparent (Cycles): every light along a ray adds up, so the parts sum to the whole.


def test_reference_lights_add_up(scenes):
    """World + a large overhead rect light vs world alone + rect alone (-5.1 % before fe5b7ce made
    light shapes transparent to BSDF rays, as shadow rays always were)."""
    both = scenes.ref("shapes_world")
    parts = _SumRef(scenes.ref("shapes_world:world"), scenes.ref("shapes_world:rect"))
    ratio = both.mean.mean() / parts.mean.mean()
    se = np.hypot(both.image_mean_se, parts.image_mean_se) / parts.mean.mean()
    print(f"\n[reference additivity] ratio {ratio:.4f} +- {se:.4f}")
    assert abs(ratio - 1.0) < 4 * se + 1e-3


def test_ris_lights_add_up(scenes):
    """RIS on world + rect vs the sum of the two single-light references (-4.7 % before fe5b7ce)."""
    s, w, h = scenes.scene("shapes_world")
    parts = _SumRef(scenes.ref("shapes_world:world"), scenes.ref("shapes_world:rect"))
    x = S.seed_sweep(s, w, h, dict(mode="RIS", resampling="NONE"), seeds=range(1, 129), frames=1)
    c = T.Comparison(x, parts, w, h, alpha=ALPHA)
    print(f"\n[ris additivity] {c.summary()}")
    assert c.per_pixel_ok and c.global_ok, c.summary()
