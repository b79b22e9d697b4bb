"""Measures bias per mode against the reference and prints the table of docs/restir-validation.md.

    .venv/bin/python tests/restir/validation_report.py [--seeds 256]
    .venv/bin/python tests/restir/validation_report.py --bias-spread 16

--bias-spread N measures the bounds of test_unbiased.py::test_biased_normalisation_fails: the
image-mean ratio of OFF / BASIC / PAIRWISE on N disjoint sets of that test's seed count and frame
count (set 0 = the test's own seeds), against the test's reference and against a finer one, and
prints their mean and spread (docs/testing.md, "Bias bounds from measurement").

Same procedure as test_unbiased.py (rt_stats.Comparison): K independent seeds x 4 frames (1 for
RIS/BRDF), last frame, per-pixel Sidak z-test (alpha 0.01 family-wise) and image-mean z-test
against a 16 x 256 spp reference at the pixel centres, 48x32 px.
"""

import argparse
import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import _restir_native as rn  # noqa: E402
import rt_scenes as S  # noqa: E402
import rt_stats as T  # noqa: E402

# (label, scene, restir_params kwargs, frames, claims unbiased)
ROWS = [
    ("RIS", "standard", dict(mode="RIS", resampling="NONE"), 1, True),
    ("BRDF (cutoff 0)", "brdf_overlap", dict(mode="BRDF", resampling="NONE", **{"initial.brdf_cutoff": 0.0}), 1, True),
    ("BRDF (cutoff 1e-4)", "standard", dict(mode="BRDF", resampling="NONE"), 1, True),
    ("T, ray traced, discard", "standard", dict(resampling="TEMPORAL"), 4, True),
    ("T, ray traced, keep", "standard", dict(resampling="TEMPORAL", discard=False), 4, True),
    ("S, ray traced, discard", "standard", dict(resampling="SPATIAL"), 4, True),
    ("S, ray traced, keep", "standard", dict(resampling="SPATIAL", discard=False), 4, True),
    ("T+S, ray traced, discard", "standard", dict(), 4, True),
    ("T+S, ray traced, keep", "standard", dict(discard=False), 4, True),
    ("T+S, ray traced (glossy, delta lights)", "glossy_delta", dict(), 4, True),
    ("T, OFF", "standard", dict(resampling="TEMPORAL", bias="OFF"), 4, False),
    ("S, OFF", "standard", dict(resampling="SPATIAL", bias="OFF"), 4, False),
    ("T+S, OFF", "standard", dict(bias="OFF"), 4, False),
    ("T, BASIC", "standard", dict(resampling="TEMPORAL", bias="BASIC"), 4, False),
    ("S, BASIC", "standard", dict(resampling="SPATIAL", bias="BASIC"), 4, False),
    ("T+S, BASIC", "standard", dict(bias="BASIC"), 4, False),
    ("T+S, BASIC, keep invisible", "standard", dict(bias="BASIC", discard=False), 4, False),
    ("T+S, OFF (no occlusion)", "open", dict(bias="OFF"), 4, False),
    ("T+S, BASIC (no occlusion)", "open", dict(bias="BASIC"), 4, False),
    ("S, PAIRWISE", "standard", dict(resampling="SPATIAL", bias="PAIRWISE"), 4, False),
    ("T+S, PAIRWISE", "standard", dict(bias="PAIRWISE"), 4, False),
    ("S, PAIRWISE (no occlusion)", "open", dict(resampling="SPATIAL", bias="PAIRWISE"), 4, False),
    ("T+S, PAIRWISE (no occlusion)", "open", dict(bias="PAIRWISE"), 4, False),
    ("Fused, ray traced, keep", "standard", dict(resampling="FUSED", discard=False), 4, True),
    ("Fused, BASIC", "standard", dict(resampling="FUSED", bias="BASIC"), 4, False),
    ("Fused, BASIC (no occlusion)", "open", dict(resampling="FUSED", bias="BASIC"), 4, False),
    ("T+S, ray traced, discount naive samples", "standard", dict(**{"spatial.discount_naive_samples": True}), 4, True),
    ("T+S RT + boiling filter 0.2", "standard", dict(boiling=True), 4, False),
    ("T+S RT + final visibility reuse", "standard", dict(reuse_vis=True), 4, False),
    ("T+S RT + checkerboard", "standard", dict(checkerboard="BLACK"), 4, False),
    ("SDK defaults (T+S BASIC, boiling, vis. reuse, discard)", "standard",
     dict(bias="BASIC", boiling=True, reuse_vis=True), 4, False),
]


def bias_spread(sets):
    """Mean and spread of the biased normalisations' image-mean ratio over disjoint seed sets, with
    exactly the configuration of test_biased_normalisation_fails."""
    import numpy as np
    sys.path.insert(0, os.path.dirname(HERE))
    import test_unbiased as U
    t0 = time.time()
    s, w, h = S.named_scene("standard")
    ref = S.reference_stats(s, w, h, batches=16, spp=128)       # = conftest.SceneCache.ref default
    fine = S.reference_stats(s, w, h, batches=32, spp=512, seed=90_000)
    k, frames = U.BIASED_SEEDS, U.BIASED_FRAMES
    print(f"{sets} disjoint sets x {k} seeds x {frames} frames, 48x32; test reference 16 x 128 spp, "
          f"fine reference 32 x 512 spp (fine / test reference = "
          f"{fine.mean.mean() / ref.mean.mean():.4f})\n")
    print("| bias correction | rel. bias, mean over sets | sd over sets | min .. max | set 0 (the test) "
          "| rel. bias vs fine reference | per-run se (mean) |")
    print("|---|---|---|---|---|---|---|")
    for bias in ("OFF", "BASIC", "PAIRWISE"):
        rb, rbf, se = [], [], []
        for j in range(sets):
            x = U.sweep(s, w, h, dict(bias=bias, **U.BIASED_KW), seeds=range(1 + j * k, 1 + (j + 1) * k),
                        frames=frames)[0]
            c = T.Comparison(x, ref, w, h)
            rb.append(c.rel_bias)
            se.append(c.rel_bias_se)
            rbf.append(T.Comparison(x, fine, w, h).rel_bias)
        rb, rbf = np.array(rb), np.array(rbf)
        print(f"| {bias} | {100 * rb.mean():+.2f} % | {100 * rb.std(ddof=1):.2f} % | "
              f"{100 * rb.min():+.2f} .. {100 * rb.max():+.2f} % | {100 * rb[0]:+.2f} % | "
              f"{100 * rbf.mean():+.2f} % | {100 * np.mean(se):.2f} % |", flush=True)
    print(f"\n({time.time() - t0:.0f} s)")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=256)
    ap.add_argument("--bias-spread", type=int, default=0, metavar="SETS")
    args = ap.parse_args()
    if args.bias_spread:
        return bias_spread(args.bias_spread)
    cache = {}
    t0 = time.time()
    print(f"K = {args.seeds} seeds (x4 for the 1-frame modes), 48x32, reference 16 x 256 spp\n")
    print("| mode | scene | image mean / reference | global z | pixels rejected | max abs z | verdict |")
    print("|---|---|---|---|---|---|---|")
    for label, scene, kw, frames, unbiased in ROWS:
        if scene not in cache:
            s, w, h = S.named_scene(scene)
            cache[scene] = (s, w, h, S.reference_stats(s, w, h, batches=16, spp=256))
        s, w, h, ref = cache[scene]
        k = args.seeds * (4 if frames == 1 else 1)
        x = S.seed_sweep(s, w, h, kw, seeds=range(1, k + 1), frames=frames)
        c = T.Comparison(x, ref, w, h)
        ok = c.per_pixel_ok and c.global_ok
        verdict = ("passes" if ok else "**FAILS**") if unbiased else ("consistent with 0" if ok else "biased")
        zz = abs(c.z[c.mask]).max()
        print(f"| {label} | {scene} | {c.global_ratio:.4f} +- {c.rel_bias_se:.4f} | {c.global_z:+.1f} | "
              f"{c.failures.size} / {c.n_tests} | {zz:.1f} | {verdict} |", flush=True)
    print(f"\n({time.time() - t0:.0f} s; z_crit per pixel {T.sidak_z(W_H := 48 * 32):.2f}, global {T.norm_isf(0.005):.2f})")


if __name__ == "__main__":
    main()
