# RESTIR test harness: measure Cycles' time and noise per test scene (the table in docs/testing.md).
"""Run: .venv/bin/python -m tests.harness.measure_cycles [--scenes a,b] [--json out.json]

Per scene: 2 renders at the scene's test spp (seeds 1, 2), then a reference of 4 seeds x 4*spp
(16x the test spp in total). Reports seconds per render, relMSE of one test render against the
reference (the noise level of a single render; eps = 0.01), median/95th-percentile relative
standard deviation of lit pixels, and -- for analytic scenes -- the reference against the closed
form (relative bias of the image mean and the stats.compare verdict).
"""

import argparse
import json
import sys
import time

import numpy as np

from tests.harness.cycles import render_seeds
from tests.harness.stats import Estimate, compare, relmse, tile_stats
from tests.scenes import SCENE_INFO, SCENES


def measure(name, ref_factor=4, ref_k=4):
    info = SCENE_INFO[name]
    t0 = time.perf_counter()
    sc = SCENES[name]()
    build_s = time.perf_counter() - t0
    spp = info.spp
    test, secs = render_seeds(sc, "CYCLES", spp, [1, 2])
    ref, rsecs = render_seeds(sc, "CYCLES", spp * ref_factor, range(1000, 1000 + ref_k))
    eref = Estimate.from_stack(ref)
    refimg = eref.mean
    rm = [relmse(t[..., :3], refimg) for t in test]
    # Per-render per-pixel relative std from the reference stack (ref_k renders of 4x spp):
    var1 = eref.var_mean * ref_k * ref_factor  # variance of ONE render at the test spp
    lit = refimg > 0.02
    rel_sd = np.sqrt(var1[lit]) / refimg[lit]
    row = dict(scene=name, spp=spp, res=f"{sc.render.resolution_x}x{sc.render.resolution_y}",
               build_s=round(build_s, 3), render_s=round(float(np.median(secs)), 3),
               ref_render_s=round(float(np.median(rsecs)), 3),
               mean=round(float(refimg.mean()), 4), max=round(float(refimg.max()), 3),
               relmse_1render=float(np.mean(rm)),
               relmse_expected=float(np.mean(var1 / (refimg ** 2 + 1e-2))),
               rel_sd_median=float(np.median(rel_sd)) if rel_sd.size else 0.0,
               rel_sd_p95=float(np.percentile(rel_sd, 95)) if rel_sd.size else 0.0)
    # Sensitivity of the K=8 vs K=8 comparison: sigma of the difference of the two image means
    # (relative), and the median relative sigma of a 4x4-tile difference (lit tiles).
    k = 8
    e8 = Estimate(refimg, var1 / k, float(k - 1))
    gm, gv, _, _ = tile_stats(e8, max(refimg.shape[:2]))
    row["mean_sigma_rel_k8"] = float(np.sqrt(2 * gv.sum()) / max(gm.sum(), 1e-12))
    tm, tv, _, _ = tile_stats(e8, 4)
    lit_t = tm > 0.02
    row["tile_sigma_rel_k8_median"] = float(np.median(np.sqrt(2 * tv[lit_t]) / tm[lit_t])) \
        if lit_t.any() else 0.0
    if info.expected is not None:
        exp = info.expected(sc)
        exact = Estimate.exact(np.repeat(exp[..., None], 3, axis=2))
        r = compare(eref, exact)
        row["analytic_rel_bias"] = float(refimg.mean() / exp.mean() - 1.0)
        row["analytic_rel_bias_sigma"] = r.info["rel_bias_sigma"]
        row["analytic_max_rel_err"] = float(np.max(np.abs(refimg.mean(-1) / exp - 1.0)))
        row["analytic_compare"] = r.summary()
        row["analytic_pass"] = r.passed
    return row


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", default="")
    ap.add_argument("--json", default="")
    a = ap.parse_args(argv)
    names = a.scenes.split(",") if a.scenes else list(SCENES)
    rows = []
    for n in names:
        row = measure(n)
        rows.append(row)
        print(json.dumps(row), flush=True)
    print("\n| scene | res | spp | s/render | mean | max | relMSE 1 render | rel sd median/p95 "
          "| sigma(mean diff) K=8 | sigma(tile diff) K=8 |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['scene']} | {r['res']} | {r['spp']} | {r['render_s']:.2f} | {r['mean']:.3f} "
              f"| {r['max']:.2f} | {r['relmse_1render']:.2e} | "
              f"{r['rel_sd_median']:.3f} / {r['rel_sd_p95']:.3f} | "
              f"{r['mean_sigma_rel_k8']:.4%} | {r['tile_sigma_rel_k8_median']:.3%} |")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
