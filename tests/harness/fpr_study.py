# RESTIR test harness: empirical false-positive rate and power of stats.compare on Cycles renders.
"""Run: .venv/bin/python -m tests.harness.fpr_study [--pairs 6] [--k 4] [--scenes a,b,...]

For each scene, renders 2*K*pairs independent Cycles seeds, compares disjoint groups of K seeds
(Cycles vs Cycles: every rejection is a false positive), and the same groups with one side scaled
by 1.05 (every acceptance is a miss). Prints per-check rejection counts and statistic summaries.
"""

import argparse
import json
import sys
import time


from tests.harness.cycles import render_seeds
from tests.harness.stats import Estimate, compare
from tests.scenes import SCENE_INFO, SCENES


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--pairs", type=int, default=6)
    ap.add_argument("--k", type=int, default=4)
    ap.add_argument("--spp-scale", type=float, default=1.0)
    ap.add_argument("--scenes", default="")
    ap.add_argument("--json", default="")
    a = ap.parse_args(argv)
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
