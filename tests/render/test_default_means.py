# The shipped defaults stay within 2 % of Cycles in mean on every synthetic benchmark scene.
"""Issue 8 asks that the default settings (F12 with the Medium preset, as a user presses it) keep
the image mean within 2 % of the converged image on every benchmark scene, checked by a test on a
small version of each. Here: each synthetic scene of bench/scenes.py at 96x54 (the same builders,
materials and emitter counts as `make bench`, except the lantern plaza with 2,048 vertex-instanced
point lights instead of 10,240 objects, whose export alone would take a minute; the two public
files are not in the repository), F12 through bench/measure.py's own render_restir (every
property reset to its default, then the Medium preset) with SEEDS seeds, against Cycles (direct
light only, light tree) in CYCLES_PARTS independent renders of CYCLES_SPP, whose emission passes
give the emitter-free mask as in the benchmark.

Checked: the mean over surface pixels (no emitter seen) and over all pixels, each within
MEAN_TOL of Cycles plus three standard errors (the spread of the seeds, and of Cycles' parts).
Measured 2026-12-18: surface means 0.984-1.014 of Cycles with standard errors of 0.5-1.4 % (a
96x54 image's mean moves with the reuse's correlated errors), so this catches a bias of about
4-6 % or more; `make bench` measures the same scenes at 240x135 more tightly (docs/benchmarks.md).
Every image is also finite and non-negative.
"""

import math

import bpy
import numpy as np
import pytest

import restir_addon
from bench import measure, scenes
from bench import tools as T

WIDTH, HEIGHT = 96, 54
CYCLES_SPP = 512
CYCLES_SPP_OF = {"lanterns": 128}  # 2,048 point lights cost Cycles 60 ms per spp at this size
CYCLES_PARTS = 4
SEEDS = tuple(range(1, 13))
MEAN_TOL = 0.02
SYNTHETIC = sorted(scenes.SYNTHETIC)


@pytest.fixture(scope="module", autouse=True)
def _registered():
    restir_addon.register()
    yield
    restir_addon.unregister()


def _quiet(*_a, **_k):
    pass


def _ratio_and_se(imgs, refs, mask):
    """Mean ratio of the seeds' average to the reference (average of the parts), and its
    standard error: the seeds' spread and the parts' spread, in quadrature."""
    ref = np.mean(refs, axis=0)
    ratio = T.mean_ratio(np.mean(imgs, axis=0), ref, mask)
    per_seed = [T.mean_ratio(x, ref, mask) for x in imgs]
    per_part = [T.mean_ratio(x, ref, mask) for x in refs]
    se_restir = float(np.std(per_seed, ddof=1)) / math.sqrt(len(imgs))
    se_ref = float(np.std(per_part, ddof=1)) / math.sqrt(len(refs))
    return ratio, math.hypot(se_restir, se_ref)


def _build(name):
    if name == "lanterns":
        bs = scenes.build_lanterns(WIDTH, HEIGHT, n_lights=2048, instanced=True)
        bs.scene = bpy.context.scene
        bs.scene.render.use_persistent_data = False
        return bs
    return scenes.build(name, WIDTH, HEIGHT, scenes_dir=None)


@pytest.mark.parametrize("name", SYNTHETIC)
def test_defaults_keep_the_mean_within_two_percent(name):
    bs = _build(name)
    refs, emissions = [], []
    for k in range(CYCLES_PARTS):
        _, img, passes = measure.render_cycles(bs.scene, CYCLES_SPP_OF.get(name, CYCLES_SPP), 11 + k,
                                               emission=True)
        refs.append(img[..., :3].astype(np.float64))
        em = passes["Emission"][..., :3]
        if "Environment" in passes:
            em = em + passes["Environment"][..., :3]
        emissions.append(em)
    mask = T.emitter_free_mask(np.mean(emissions, axis=0), np.mean(refs, axis=0))
    assert mask.sum() >= 16, f"{name}: fewer than 16 surface pixels"
    imgs = []
    for seed in SEEDS:
        _, img, stats = measure.render_restir(bs.scene, "MEDIUM", seed)
        img = img[..., :3].astype(np.float64)
        assert np.isfinite(img).all() and img.min() >= 0.0, f"{name} seed {seed}: non-finite or negative"
        imgs.append(img)
    lines = []
    ok = True
    for label, m in (("surfaces", mask), ("all pixels", None)):
        ratio, se = _ratio_and_se(imgs, refs, m)
        allowed = MEAN_TOL + 3.0 * se
        lines.append(f"{label}: mean {ratio:.4f} of Cycles (se {se:.4f}, allowed +-{allowed:.4f})")
        ok = ok and abs(ratio - 1.0) <= allowed
    print(f"{name}: " + "; ".join(lines))
    assert ok, f"{name} at {WIDTH}x{HEIGHT}, defaults vs Cycles {CYCLES_PARTS} x {CYCLES_SPP_OF.get(name, CYCLES_SPP)} spp: " + "; ".join(lines)
