# Self-check of the comparison harness on Cycles alone: false positives, power, read-back, gotchas.
"""Validates tests/harness before it is trusted with our engine:

* Cycles vs Cycles with disjoint seeds PASSES stats.compare on every scene (no false positive),
  and so does Cycles with the light tree vs without it (a different estimator, same expectation);
* the same images scaled by 1.05 FAIL (power against a global 5 % bias), and so does a local
  +25 % defect on one 8x8 block, a NaN pixel, and a handful of fireflies;
* analytic scenes match their closed forms with zero tolerance;
* EXR read-back orientation (row 0 = bottom), determinism per seed, and that a changed sample
  count is honoured even with persistent data on (the gotcha of docs/testing.md, section 1).
"""

import numpy as np
import pytest

from tests.harness.cycles import render_cycles, render_seeds
from tests.harness.stats import Estimate, compare
from tests.scenes import SCENE_INFO, SCENES

K = 8                       # independent renders per side (4 was too few: docs/testing.md)
SEEDS_A = tuple(range(1, 1 + K))
SEEDS_B = tuple(range(101, 101 + K))


def _stack(cache, name, seeds, spp=None, light_tree=True):
    spp = spp or SCENE_INFO[name].spp
    key = (name, spp, seeds) if light_tree else (name, spp, seeds, "no_tree")
    if key not in cache:
        sc = SCENES[name]()
        cache[key], _ = render_seeds(sc, "CYCLES", spp, seeds, light_tree=light_tree)
    return cache[key]


@pytest.mark.parametrize("name", list(SCENES))
def test_cycles_vs_cycles_passes_and_bias_fails(name, cycles_cache):
    ch = SCENE_INFO[name].channels
    a = Estimate.from_stack(_stack(cycles_cache, name, SEEDS_A), ch)
    b = Estimate.from_stack(_stack(cycles_cache, name, SEEDS_B), ch)
    same = compare(a, b)
    assert same.passed, f"{name}: false positive: {same.summary()}"
    biased = compare(a.scaled(1.05), b)
    assert not biased.passed, f"{name}: x1.05 not detected: {biased.summary()}"
    assert not biased.checks["mean"], f"{name}: global bias test missed x1.05"


TREE_SCENES = ["light_area_square", "light_mesh_emission", "light_mesh_principled",
               "light_mesh_nonuniform", "light_visible", "mat_emission", "inst_collection",
               "inst_geonodes"]


@pytest.mark.parametrize("name", TREE_SCENES)
def test_light_tree_on_vs_off_passes(name, cycles_cache):
    """Two different unbiased estimators (different noise levels) must also pass: Welch, not a
    same-variance test. (Measured on all 32 scenes: all pass.)"""
    a = Estimate.from_stack(_stack(cycles_cache, name, SEEDS_A))
    b = Estimate.from_stack(_stack(cycles_cache, name, SEEDS_B, light_tree=False))
    r = compare(a, b)
    assert r.passed, f"{name}: light tree on vs off: {r.summary()}"


@pytest.mark.parametrize("name", ["light_area_square", "mat_principled_metal", "inst_geonodes",
                                  "light_world"])
def test_local_defects_fail(name, cycles_cache):
    sa = _stack(cycles_cache, name, SEEDS_A)
    b = Estimate.from_stack(_stack(cycles_cache, name, SEEDS_B))
    h, w = sa.shape[1:3]
    lum = b.mean.mean(-1)
    # brightest 8x8 block that is not directly seen emission (a lit surface)
    best, by, bx = -1.0, 0, 0
    for y in range(0, h - 7, 4):
        for x in range(0, w - 7, 4):
            m = lum[y:y + 8, x:x + 8]
            if m.max() < 2.0 and m.mean() > best:
                best, by, bx = m.mean(), y, x
    blk = sa.copy()
    blk[:, by:by + 8, bx:bx + 8, :3] *= 1.25
    r = compare(Estimate.from_stack(blk), b)
    assert not r.passed and not r.checks["tiles"], f"{name}: block defect missed: {r.summary()}"

    nan = sa.copy()
    nan[0, h // 2, w // 2, 0] = np.nan
    r = compare(Estimate.from_stack(nan), b)
    assert not r.passed and not r.checks["a_finite"]

    ff = sa.copy()
    rng = np.random.default_rng(7)
    ys, xs = rng.integers(0, h, 8), rng.integers(0, w, 8)
    ff[0, ys, xs, :3] = 50.0 * K  # 8 fireflies of +50 in the mean image
    r = compare(Estimate.from_stack(ff), b)
    assert not r.passed and not r.checks["outliers"], r.summary()


@pytest.mark.parametrize("name", [n for n in SCENES if SCENE_INFO[n].expected is not None])
def test_analytic_scenes_match_closed_form(name, cycles_cache):
    """Cycles = closed form within noise, zero tolerance (needs Cycles' real filter widths)."""
    stack = _stack(cycles_cache, name, SEEDS_A, spp=4 * SCENE_INFO[name].spp)
    sc = SCENES[name]()
    exp = SCENE_INFO[name].expected(sc)
    exact = Estimate.exact(np.repeat(exp[..., None], 3, axis=2))
    est = Estimate.from_stack(stack)
    r = compare(est, exact)
    assert r.passed, f"{name}: {r.summary()}"
    assert abs(r.info["rel_bias"]) < 2e-4
    # ... and a 0.5 % error in a formula would be caught
    assert not compare(est, exact.scaled(1.005)).passed


def test_exr_orientation_and_alpha():
    """Row 0 is the bottom: a plane lit only in the lower half of the view."""
    sc = SCENES["analytic_point"]()
    sc.objects["Light"].location = (0.0, -1.2, 2.0)   # light over the lower (-y) half
    img = render_cycles(sc, 4, 1)["Combined"]
    assert img.dtype == np.float32 and img.shape == (36, 48, 4)
    assert img[:6, :, 0].mean() > 2.0 * img[-6:, :, 0].mean()
    assert np.all(img[..., 3] == 1.0)


def test_same_seed_is_deterministic_and_seeds_differ():
    sc = SCENES["light_area_disk"]()
    a = render_cycles(sc, 16, 7)["Combined"]
    b = render_cycles(sc, 16, 7)["Combined"]
    c = render_cycles(sc, 16, 8)["Combined"]
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)


@pytest.mark.parametrize("persistent", [False, True])
def test_samples_are_honoured(persistent):
    """With persistent data a changed sample count used to be ignored (docs/testing.md, section 1)."""
    sc = SCENES["light_area_square"]()
    ref = render_cycles(sc, 512, 99, persistent_data=persistent)["Combined"][..., :3]
    e1 = [np.mean((render_cycles(sc, 1, s, persistent_data=persistent)["Combined"][..., :3]
                   - ref) ** 2) for s in (1, 2)]
    e64 = [np.mean((render_cycles(sc, 64, s, persistent_data=persistent)["Combined"][..., :3]
                    - ref) ** 2) for s in (1, 2)]
    e1b = np.mean((render_cycles(sc, 1, 3, persistent_data=persistent)["Combined"][..., :3]
                   - ref) ** 2)
    # MSE ~ 1/spp: 64x fewer -> expect ~64x; demand > 16x, and that going back to 1 spp works.
    assert np.mean(e1) > 16.0 * np.mean(e64)
    assert e1b > 16.0 * np.mean(e64)
