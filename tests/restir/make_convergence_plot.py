"""Writes docs/convergence.png: per-frame relMSE of the current frame (read_frame) against the
converged reference, frames 1..32, for RIS and several reuse configurations.

    .venv/bin/python tests/restir/make_convergence_plot.py [out.png]

Standard test scene (rt_scenes.NAMED["standard"]) at 48x32, pixel jitter off, reference = 16 x 256
spp at the pixel centres, relMSE = mean over pixels of (L - R)^2 / (R^2 + 1e-3) on luminance, mean
over 8 seeds. Prints the curves as a table (used in docs/restir-validation.md).
"""

import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import numpy as np  # noqa: E402

import _restir_native as rn  # noqa: E402
import rt_plot  # noqa: E402
import rt_scenes as S  # noqa: E402
import rt_stats as T  # noqa: E402

FRAMES = 32
SEEDS = 8

# label, restir_params kwargs (None = the SDK defaults RestirParams()), colour, dash
CURVES = [
    ("RIS (NO REUSE)", dict(mode="RIS", resampling="NONE"), (30, 30, 30), None),
    ("TEMPORAL RT, NO PERMUTATION", dict(resampling="TEMPORAL", permutation=False), (0, 114, 178), None),
    ("TEMPORAL RT, PERMUTATION ON", dict(resampling="TEMPORAL", permutation=True), (213, 94, 0), None),
    ("T+S RT, NO PERM., RADIUS 4", dict(permutation=False, **{"spatial.sampling_radius": 4.0}), (0, 158, 115), None),
    ("SDK DEFAULTS (T+S BASIC)", None, (204, 121, 167), (10, 6)),
]


def params(kw, seed):
    if kw is None:
        P = rn.RestirParams()
        P.frame.seed = seed
        P.frame.pixel_jitter = False   # same fixed G-buffer as the others
    else:
        P = S.restir_params(seed=seed, **kw)
    P.frame.threads = 1
    return P


def curve(scene, w, h, ref_mean, kw):
    def one(seed):
        sess = rn.RestirSession(w, h, params(kw, seed))
        sess.set_scene(scene)
        buf = np.empty(w * h * 4, dtype=np.float32)
        out = []
        for _ in range(FRAMES):
            sess.render_frame()
            sess.read_frame(buf)
            out.append(T.rel_mse(S.luminance(buf), ref_mean))
        return out

    return np.mean(S.parallel_map(one, range(1, SEEDS + 1)), axis=0)


def main(out):
    t0 = time.time()
    scene, w, h = S.named_scene("standard")
    ref = S.reference_stats(scene, w, h, batches=16, spp=256)
    series, rows = [], []
    frames = np.arange(1, FRAMES + 1)
    for label, kw, color, dash in CURVES:
        c = curve(scene, w, h, ref.mean, kw)
        series.append((label, frames, c, color, dash))
        rows.append((label, c))
    lo = min(float(c.min()) for _, c in rows)
    hi = max(float(c.max()) for _, c in rows)
    ylim = (10 ** np.floor(np.log10(lo * 0.8)), 10 ** np.ceil(np.log10(hi * 1.2)))
    rt_plot.loglog_plot(
        out, series,
        title="PER-FRAME RELMSE OF THE CURRENT FRAME VS THE REFERENCE",
        xlabel="FRAME", ylabel="RELMSE (LOG)", xticks=[1, 2, 4, 8, 16, 32], ylim=ylim,
        notes=("STANDARD TEST SCENE, 48X32, FIXED G-BUFFER, MEAN OF 8 SEEDS.",
               "RT = RAY-TRACED BIAS CORRECTION, BOILING FILTER AND VISIBILITY REUSE OFF",
               "(EXCEPT SDK DEFAULTS). TESTS/RESTIR/MAKE_CONVERGENCE_PLOT.PY"))
    print("| curve | f1 | f2 | f4 | f8 | f16 | f32 |")
    print("|---|---|---|---|---|---|---|")
    for label, c in rows:
        print(f"| {label.lower()} | " + " | ".join(f"{c[i - 1]:.4f}" for i in (1, 2, 4, 8, 16, 32)) + " |")
    print(f"wrote {out} in {time.time() - t0:.1f} s")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else os.path.join(HERE, "..", "..", "docs", "convergence.png"))
