"""Reference integrator: power vs light-tree light selection, noise at equal samples and time per
sample (docs/light-tree.md).

    PYTHONPATH=build/dev .venv/bin/python bench/light_tree_noise.py [--spp 8] [--seeds 6] [--ref-spp 512]

Scenes: the standard test scene (tests/restir/rt_scenes.py build_scene) and a many-light scene
(10k sphere lights over a 200 m ground, powers over two decades, camera looking across it).
Noise = relMSE of one `--spp` image against a converged reference (tree, `--ref-spp`), averaged
over `--seeds` independent images; pixels clipped at 32x the reference mean first (as bench/).
"""
import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests" / "restir"))

import _restir_native as rn  # noqa: E402
import rt_scenes  # noqa: E402


def many_light_scene(n=10000, width=96, height=64, seed=5):
    s = rn.Scene()
    m = rn.Material()
    m.kind = rn.MaterialKind.DIFFUSE
    m.base_color = (0.5, 0.5, 0.5)
    g = s.add_material(m)
    h = 100.0
    p = np.array([(-h, -h, 0), (h, -h, 0), (h, h, 0), (-h, h, 0)], np.float32)
    mesh = s.add_mesh(p, np.array([(0, 1, 2), (0, 2, 3)], np.int32), None, None, None)
    s.add_instance(mesh, np.eye(4, dtype=np.float32), np.array([g], np.int32), 1)
    # A few boxes so that visibility matters too.
    rng = np.random.default_rng(seed)
    for k in range(40):
        c = rng.uniform(-40, 40, 2)
        lo, hi = (c[0] - 1, c[1] - 1, 0.0), (c[0] + 1, c[1] + 1, rng.uniform(1, 4))
        v = np.array([(x, y, z) for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])], np.float32)
        faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
        tris = np.array([t for a, b, c_, d in faces for t in ((a, b, c_), (a, c_, d))], np.int32)
        mb = s.add_mesh(v, tris, None, None, None)
        s.add_instance(mb, np.eye(4, dtype=np.float32), np.array([g], np.int32), 100 + k)
    for i in range(n):
        l = rn.Light()
        l.type = rn.LightType.POINT
        l.position = (float(rng.uniform(-h, h)), float(rng.uniform(-h, h)), float(rng.uniform(0.3, 3.0)))
        l.emission = (float(10 ** rng.uniform(0, 2)),) * 3
        l.radius = 0.05
        l.visible_camera = False  # sub-pixel lamps seen directly add the same noise to both
        l.key = 1000 + i
        s.add_light(l)
    s.set_camera(rt_scenes.make_camera(eye=(0.0, -60.0, 6.0), target=(0.0, 0.0, 0.0), width=width, height=height))
    s.commit()
    return s


def render(scene, w, h, spp, seed, sel):
    p = rn.ReferenceParams()
    p.seed = seed
    p.threads = 2
    p.light_selection = sel
    r = rn.ReferenceRenderer(scene, w, h, p)
    t0 = time.perf_counter()
    r.render(0, spp, 0, r.num_tiles)
    dt = time.perf_counter() - t0
    buf = np.zeros(w * h * 4, np.float32)
    r.read_combined(buf)
    return buf.reshape(h, w, 4)[..., :3].astype(np.float64), dt


def rel_mse(img, ref):
    cap = 32.0 * ref.mean()
    a, b = np.minimum(img, cap), np.minimum(ref, cap)
    return float(((a - b) ** 2).mean() / (b ** 2).mean())


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--spp", type=int, default=8)
    ap.add_argument("--seeds", type=int, default=6)
    ap.add_argument("--ref-spp", type=int, default=512)
    a = ap.parse_args(argv)
    w, h = 96, 64
    scenes = {
        "standard (build_scene)": rt_scenes.build_scene(width=w, height=h),
        "many lights (10k on a 200 m ground)": many_light_scene(width=w, height=h),
    }
    print(f"| scene | selection | relMSE at {a.spp} spp | time per sample (us) | relMSE x time |")
    print("|---|---|---|---|---|")
    for name, sc in scenes.items():
        ref, _ = render(sc, w, h, a.ref_spp, 99, rn.LightSelection.TREE)
        for sel in (rn.LightSelection.POWER, rn.LightSelection.TREE):
            errs, ts = [], []
            for k in range(a.seeds):
                img, dt = render(sc, w, h, a.spp, 1000 + k, sel)
                errs.append(rel_mse(img, ref))
                ts.append(dt / (w * h * a.spp) * 1e6)
            e, t = float(np.mean(errs)), float(np.median(ts))
            print(f"| {name} | {sel.name} | {e:.4g} | {t:.2f} | {e * t:.4g} |")


if __name__ == "__main__":
    main()
