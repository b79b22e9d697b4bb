"""Native-only study behind the defaults of docs/settings.md ("Defaults that differ from RTXDI"):
a many-light fair scene (small visible emissive quads over six decades of power, crates, ground),
F12-style averages of N passes per setting, scored against a Reference render of the same scene.

    .venv/bin/python bench/f12_strategy.py [--passes 16] [--seeds 3] [--width 192]

Prints, per variant, the surface mean / reference, relMSE over surfaces and over all pixels, and
the wall time of the passes. The Reference render takes about a minute on 2 cores (cached in
build/bench/).
"""
import argparse
import json
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests", "restir"))
import _restir_native as rn  # noqa: E402
import rt_scenes as S  # noqa: E402

F32 = np.float32


def fair_scene(width, height, n=4000, seed=3):
    rng = np.random.default_rng(seed)
    s = rn.Scene()
    g = rn.Material(); g.kind = rn.MaterialKind.DIFFUSE; g.base_color = (0.5, 0.5, 0.5)
    S._quad(s, s.add_material(g), [[-20, -20, 0], [20, -20, 0], [20, 20, 0], [-20, 20, 0]], key=1)
    c = rn.Material(); c.kind = rn.MaterialKind.PRINCIPLED; c.base_color = (0.6, 0.4, 0.25); c.roughness = 0.5
    cid = s.add_material(c)
    for k in range(30):
        x, y, sz = rng.uniform(-8, 8), rng.uniform(-2, 14), rng.uniform(0.3, 0.8)
        S._box(s, cid, (x - sz, y - sz, 0.0), (x + sz, y + sz, 2 * sz), key=100 + k)
    mats = []
    for d in range(6):
        em = rn.Material(); em.kind = rn.MaterialKind.EMISSION
        v = 10.0 ** (d - 2)
        em.emission = (v, 0.8 * v, 0.5 * v)
        mats.append(s.add_material(em))
    pos, idx, slots, half = [], [], [], 0.05
    for _ in range(n):
        cx, cy, cz = rng.uniform(-10, 10), rng.uniform(-2, 16), rng.uniform(2.0, 4.0)
        b = len(pos)
        pos += [[cx - half, cy, cz - half], [cx + half, cy, cz - half], [cx + half, cy, cz + half],
                [cx - half, cy, cz + half]]
        idx += [[b, b + 1, b + 2], [b, b + 2, b + 3]]
        sl = int(rng.integers(0, 6))
        slots += [sl, sl]
    mesh = s.add_mesh(np.array(pos, F32), np.array(idx, np.int32), None, None, np.array(slots, np.int32))
    s.add_instance(mesh, np.eye(4, dtype=F32), np.array(mats, np.int32), 7)
    s.set_camera(S.make_camera(eye=(0.0, -9.0, 2.5), target=(0.0, 6.0, 1.5), width=width, height=height,
                               fov_x_deg=70))
    s.commit()
    return s


def variants():
    B = rn.BiasCorrection

    def sdk(P):
        P.temporal.bias_correction = B.BASIC
        P.spatial.bias_correction = B.BASIC
        P.shading.reuse_final_visibility = True
        P.temporal.accumulation_history_length = 0
        P.frame.emission_samples = 0

    def field(path, value):
        def f(P):
            g, n = path.split(".")
            setattr(getattr(P, g), n, value)
        return f

    def cells(**presampling):
        """Light cells with the given presampling fields changed."""
        def f(P):
            P.presampling.local_light_sampling = rn.LocalLightSampling.CELLS
            for name, value in presampling.items():
                setattr(P.presampling, name, value)
        return f

    return {
        "defaults": lambda P: None,
        "sdk_defaults": sdk,
        "temporal_basic": field("temporal.bias_correction", B.BASIC),
        "spatial_basic": field("spatial.bias_correction", B.BASIC),
        "reuse_visibility": field("shading.reuse_final_visibility", True),
        "accumulation_history_20": field("temporal.accumulation_history_length", 0),
        "accumulation_history_8": field("temporal.accumulation_history_length", 8),
        "emission_samples_0": field("frame.emission_samples", 0),
        "emission_samples_8": field("frame.emission_samples", 8),
        "cells": cells(),
        "cells_size8": cells(cell_size=8),
        "cells_share75": cells(cell_share=0.75),
        "cells_min256": cells(cell_min_lights=256, cell_max_lights=1024),
        "cells_share30": cells(cell_share=0.3),
        "cells_share25": cells(cell_share=0.25),
        "cells_share25_size8": cells(cell_share=0.25, cell_size=8),
        "tiles": field("presampling.local_light_sampling", rn.LocalLightSampling.POWER_TILES),
        "cells_min64": cells(cell_min_lights=64),
    }


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--passes", type=int, default=16)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--width", type=int, default=192)
    ap.add_argument("--ref-spp", type=int, default=1024)
    ap.add_argument("--only", default="")
    ap.add_argument("--scene", default="fair", choices=("fair", "points10k"),
                    help="points10k: 10k sphere lights over a 200 m ground (bench/light_tree_noise.py)")
    a = ap.parse_args()
    W, H = a.width, a.width * 9 // 16
    if a.scene == "fair":
        scene = fair_scene(W, H)
    else:
        sys.path.insert(0, HERE)
        from light_tree_noise import many_light_scene
        scene = many_light_scene(width=W, height=H)
    cache = os.path.join(HERE, "..", "build", "bench", f"{a.scene}_ref_{W}x{H}_{a.ref_spp}.npy")
    if os.path.exists(cache):
        ref = np.load(cache)
    else:
        rp = rn.ReferenceParams(); rp.seed = 1000
        rp.light_selection = rn.LightSelection.TREE  # not the power selection ReSTIR's tiles use
        r = rn.ReferenceRenderer(scene, W, H, rp)
        r.render(0, a.ref_spp, 0, r.num_tiles)
        ref = np.empty(W * H * 4, F32); r.read_combined(ref)
        os.makedirs(os.path.dirname(cache), exist_ok=True)
        np.save(cache, ref)
    refl = ref.reshape(-1, 4)[:, :3].mean(-1)

    P0 = rn.RestirParams(); P0.frame.pixel_jitter = False
    s0 = rn.RestirSession(W, H, P0); s0.set_scene(scene); s0.render_frame()
    alb = np.empty(W * H * 3, F32); s0.read_albedo(alb)
    surf = alb.reshape(-1, 3).sum(-1) > 0

    names = a.only.split(",") if a.only else list(variants())
    for name in names:
        rows = []
        for seed in range(a.seeds):
            P = rn.RestirParams()
            variants()[name](P)
            P.frame.seed = seed
            sess = rn.RestirSession(W, H, P); sess.set_scene(scene)
            t0 = time.perf_counter()
            for _ in range(a.passes):
                sess.render_frame()
            dt = time.perf_counter() - t0
            out = np.empty(W * H * 4, F32); sess.read_accumulated(out)
            lum = out.reshape(-1, 4)[:, :3].mean(-1)
            rel = (lum - refl) ** 2 / (refl ** 2 + 1e-2)
            rows.append(dict(mean_surf=lum[surf].mean() / refl[surf].mean(), rel_surf=rel[surf].mean(),
                             rel_all=rel.mean(), seconds=dt))
        agg = {k: round(float(np.mean([r[k] for r in rows])), 4) for k in rows[0]}
        agg["mean_surf_se"] = round(float(np.std([r["mean_surf"] for r in rows]) / np.sqrt(len(rows))), 4)
        print(name, json.dumps(agg), flush=True)


if __name__ == "__main__":
    main()
