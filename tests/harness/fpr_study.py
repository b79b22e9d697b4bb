# RESTIR test harness: empirical false-positive rate and power of stats.compare on Cycles renders.
"""Run: .venv/bin/python -m tests.harness.fpr_study [--pairs 6] [--k 4] [--scenes a,b,...]
     .venv/bin/python -m tests.harness.fpr_study --synthetic 2000 [--k 8]

For each scene, renders 2*K*pairs independent Cycles seeds, compares disjoint groups of K seeds
(Cycles vs Cycles: every rejection is a false positive), and the same groups with one side scaled
by 1.05 (every acceptance is a miss). Prints per-check rejection counts and statistic summaries.

--synthetic N: the same false-positive count on N pairs per noise model of synthetic renders
drawn from known distributions (``synthetic_stack``; no bpy, seconds instead of minutes), at the
suite's level and at a calibration level where each levelled check must reject at most its
nominal rate (``calibrate``; tests/harness/test_fpr_calibration.py runs a small version).
"""

import argparse
import json
import math
import sys
import time

import numpy as np

from tests.harness.stats import Estimate, compare, sidak_alpha

# ============================================================================================
# Synthetic renders from known distributions
# ============================================================================================

# Noise models of one render's pixel given its expectation mu (all unbiased: E[x] = mu):
#   gaussian  x = mu (1 + 0.1 Z): a smooth estimator, 10 % per-render noise;
#   lattice   x = mu B / (n p), B ~ Binomial(n = 8, p), p from 0.1 to 0.9 over the image: a
#             penumbra whose value takes a few discrete levels (Cycles' QMC shadows, section 3 of
#             docs/testing.md: the case that broke K = 4);
#   lognormal x = mu exp(0.35 Z - 0.35^2 / 2): skewed, heavier upper tail (highlights).
# The three channels share one draw (they share their samples in a renderer) scaled by a
# colour. Every image also has an exactly black region (background: zero variance, only the
# variance floors act) and a constant bright region (a directly seen emitter).
NOISE_MODELS = ("gaussian", "lattice", "lognormal")
_COLOUR = np.array([1.0, 0.8, 0.6])


def expected_image(h, w):
    """The known expectation (H, W): a lit gradient, a dark band, black and emitter regions."""
    y, x = np.mgrid[0:h, 0:w]
    mu = 0.2 + 0.8 * (x / max(w - 1, 1)) * (0.5 + 0.5 * y / max(h - 1, 1))
    mu = np.where((x > w // 3) & (x < w // 2), 0.05 * mu, mu)   # a shadow
    mu[: h // 4, : w // 4] = 0.0                                  # background
    mu[: h // 4, -(w // 4):] = 30.0                               # emitter, seen directly
    return mu


def synthetic_stack(rng, model, k, h, w):
    """K independent renders (K, H, W, 4) float32 of expected_image under a noise model."""
    mu = expected_image(h, w)
    lit = (mu > 0) & (mu < 30.0)
    if model == "gaussian":
        f = 1.0 + 0.1 * rng.standard_normal((k, h, w))
    elif model == "lattice":
        p = 0.1 + 0.8 * (np.arange(w) / max(w - 1, 1))[None, :] * np.ones((h, 1))
        f = rng.binomial(8, p, size=(k, h, w)) / (8.0 * p)
    elif model == "lognormal":
        s = 0.35
        f = np.exp(s * rng.standard_normal((k, h, w)) - 0.5 * s * s)
    else:
        raise ValueError(model)
    val = np.where(lit, mu * f, mu)
    out = np.ones((k, h, w, 4), dtype=np.float32)
    out[..., :3] = (val[..., None] * _COLOUR).astype(np.float32)
    return out


LEVELLED = ("tiles", "chi2", "mean")   # the checks that take compare()'s alpha


def _rejects_at(r, alpha):
    """Which levelled checks of Comparison r reject at level alpha (from its p-values)."""
    i = r.info
    return {"tiles": i["tile_min_p"] < sidak_alpha(alpha, i["n_tests"]),
            "chi2": i["chi2_p"] < alpha,
            "mean": i["mean_p_min"] < alpha / 3.0}


def calibrate(pairs, k=8, h=24, w=32, seed=12345, models=NOISE_MODELS, levels=(1e-3, 0.05)):
    """False-positive counts of compare() on synthetic same-expectation pairs.

    Returns {model: {"pairs": n, "any": {alpha: count}, check: {alpha: count} for the levelled
    checks, "outliers": count, "max_ratio": count}}. compare() runs once per pair at the first
    level; the decisions at the other levels come from its p-values, so they are exactly what
    compare(alpha=...) would decide."""
    rng = np.random.default_rng(seed)
    out = {}
    for m in models:
        row = {"pairs": pairs, "any": {a: 0 for a in levels}, "outliers": 0, "max_ratio": 0}
        row.update({c: {a: 0 for a in levels} for c in LEVELLED})
        for _ in range(pairs):
            a = Estimate.from_stack(synthetic_stack(rng, m, k, h, w))
            b = Estimate.from_stack(synthetic_stack(rng, m, k, h, w))
            r = compare(a, b, alpha=levels[0])
            unlevelled = not (r.checks["outliers"] and r.checks.get("max_ratio", True))
            row["outliers"] += not r.checks["outliers"]
            row["max_ratio"] += not r.checks.get("max_ratio", True)
            for lvl in levels:
                rej = _rejects_at(r, lvl)
                for c in LEVELLED:
                    row[c][lvl] += rej[c]
                row["any"][lvl] += any(rej.values()) or unlevelled
            assert r.passed == (not (any(_rejects_at(r, levels[0]).values()) or unlevelled)), r.summary()
        out[m] = row
    return out


def binomial_upper(n, p, z=3.09):
    """Largest count consistent with rate p in n trials: n p + z sqrt(n p (1 - p)) + 1
    (normal approximation with a continuity allowance; z = 3.09 is one-sided 1e-3)."""
    return n * p + z * math.sqrt(n * p * (1 - p)) + 1.0


def _synthetic_main(a):
    t0 = time.time()
    res = calibrate(a.synthetic, k=a.k)
    levels = (1e-3, 0.05)
    print(f"{a.synthetic} pairs per noise model, K = {a.k} vs K = {a.k}, 24x32 px "
          f"({time.time() - t0:.0f} s)\n")
    print("| noise model | any check at 1e-3 (nominal <= 0.3 %) | tiles at 0.05 | omnibus at 0.05 "
          "| image mean at 0.05 | outliers | max ratio |")
    print("|---|---|---|---|---|---|---|")
    for m, row in res.items():
        n = row["pairs"]
        cells = [f"{row['any'][levels[0]]} ({row['any'][levels[0]] / n:.2%})"]
        cells += [f"{row[c][levels[1]] / n:.2%}" for c in LEVELLED]
        cells += [str(row["outliers"]), str(row["max_ratio"])]
        print(f"| {m} | " + " | ".join(cells) + " |")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({m: {k: (v if not isinstance(v, dict) else {str(x): y for x, y in v.items()})
                           for k, v in row.items()} for m, row in res.items()}, f, indent=1)
    return 0


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--pairs", type=int, default=6)
    ap.add_argument("--k", type=int, default=4)
    ap.add_argument("--spp-scale", type=float, default=1.0)
    ap.add_argument("--scenes", default="")
    ap.add_argument("--json", default="")
    ap.add_argument("--synthetic", type=int, default=0, metavar="PAIRS")
    a = ap.parse_args(argv)
    if a.synthetic:
        return _synthetic_main(a)
    from tests.harness.cycles import render_seeds   # bpy: only for the Cycles study
    from tests.scenes import SCENE_INFO, SCENES
    names = a.scenes.split(",") if a.scenes else list(SCENES)
    rows = []
    for n in names:
        sc = SCENES[n]()
        spp = max(1, int(SCENE_INFO[n].spp * a.spp_scale))
        t0 = time.time()
        stack, _ = render_seeds(sc, "CYCLES", spp, range(1000, 1000 + 2 * a.k * a.pairs))
        ch = SCENE_INFO[n].channels
        groups = [Estimate.from_stack(stack[i * a.k:(i + 1) * a.k], ch) for i in range(2 * a.pairs)]
        fails, misses, chi2z, meanz, minp = {}, 0, [], [], []
        for i in range(a.pairs):
            r = compare(groups[2 * i], groups[2 * i + 1])
            for k, v in r.checks.items():
                if not v:
                    fails[k] = fails.get(k, 0) + 1
            chi2z.append(r.info["chi2_z"])
            meanz.append(r.info["mean_z_max"])
            minp.append(r.info["tile_min_p"] / r.info["tile_alpha"])
            misses += bool(compare(groups[2 * i].scaled(1.05), groups[2 * i + 1]).passed)
        row = dict(scene=n, spp=spp, pairs=a.pairs, k=a.k, false_pos=fails, misses_x105=misses,
                   chi2_z=[round(x, 2) for x in chi2z], mean_z=[round(x, 2) for x in meanz],
                   tile_minp_over_level=[round(x, 1) for x in minp],
                   seconds=round(time.time() - t0, 2))
        rows.append(row)
        print(json.dumps(row), flush=True)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
