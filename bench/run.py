"""ReSTIR DI benchmark: one command (`make bench`), a few minutes, writes docs/benchmarks.md.

For the park scene (bench/scene.py) at 640x360 with 1k, 10k, 100k and 1M emissive triangles it
measures, in one run and therefore as comparable ratios:
  - frame time per pass and in total, and rays per pixel, for every render mode;
  - the error (relMSE) of a steady-state frame against a converged reference;
  - the speed-up of initial sampling from presampled light tiles over the full light list;
  - frame time over the Embree ray floor for the same rays (performance.md §B);
  - at 10k and 1M emitters, ReSTIR against Cycles (CPU, light tree on, direct light only) at equal
    CPU time.
Targets are reported, never asserted (the machine is shared; see the load column).

Usage: .venv/bin/python bench/run.py [--lights 1000,10000,100000,1000000] [--quick]
"""

import argparse
import os
import platform
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import _restir_native as rn  # noqa: E402  (benchmark talks to the core directly)

from bench.scene import HEIGHT, WIDTH, build_arrays, to_bpy, to_native  # noqa: E402

EPS = 1e-2  # relMSE epsilon, as performance.md §C1
# Primary rays through pixel centres in every renderer (no pixel jitter, a 0.01 px filter in Cycles):
# the error then measures lighting noise only, not the anti-aliasing noise of the directly visible
# emitters, which no light-sampling method reduces.
FILTER_PX = 0.01


MASK = None  # pixels whose error counts: lit surfaces away from directly visible emitters


def relmse(img, ref):
    e = (img - ref) ** 2 / (ref ** 2 + EPS)
    return float(np.mean(e[MASK]) if MASK is not None else np.mean(e))


def surface_mask(sess):
    """Pixels whose centre sees a shadable surface, shrunk by one pixel around anything else
    (emitters, sky): renderers that sample inside the pixel footprint (Cycles at several spp) see
    partial emitter coverage there, which is anti-aliasing noise, not lighting noise."""
    alb = np.zeros(sess.width * sess.height * 3, np.float32)
    sess.read_albedo(alb)
    ok = alb.reshape(sess.height, sess.width, 3).max(-1) > 0
    shrunk = ok.copy()
    shrunk[1:, :] &= ok[:-1, :]
    shrunk[:-1, :] &= ok[1:, :]
    shrunk[:, 1:] &= ok[:, :-1]
    shrunk[:, :-1] &= ok[:, 1:]
    return shrunk


def loadavg():
    try:
        return os.getloadavg()[0]
    except OSError:
        return float("nan")


def session_params(mode, resampling=None, **overrides):
    p = rn.RestirParams()
    p.frame.mode = mode
    p.frame.pixel_jitter = False
    p.frame.filter_width = FILTER_PX
    if resampling is not None:
        p.frame.resampling = resampling
    for key, value in overrides.items():
        group, field = key.split("__")
        setattr(getattr(p, group), field, value)
    return p


MODES = [
    ("BRDF only", dict(mode=rn.RenderMode.BRDF)),
    ("RIS (no reuse)", dict(mode=rn.RenderMode.RIS)),
    ("ReSTIR temporal", dict(mode=rn.RenderMode.RESTIR, resampling=rn.ResamplingMode.TEMPORAL)),
    ("ReSTIR spatial", dict(mode=rn.RenderMode.RESTIR, resampling=rn.ResamplingMode.SPATIAL)),
    ("ReSTIR temporal+spatial (Medium)", dict(mode=rn.RenderMode.RESTIR)),
    ("ReSTIR T+S, temporal ray-traced (sample-app Medium)", dict(
        mode=rn.RenderMode.RESTIR, temporal__bias_correction=rn.BiasCorrection.RAY_TRACED)),
    ("ReSTIR T+S, no permutation sampling", dict(
        mode=rn.RenderMode.RESTIR, temporal__enable_permutation_sampling=False)),
    ("ReSTIR T+S ray-traced (unbiased)", dict(
        mode=rn.RenderMode.RESTIR, temporal__bias_correction=rn.BiasCorrection.RAY_TRACED,
        spatial__bias_correction=rn.BiasCorrection.RAY_TRACED, temporal__enable_boiling_filter=False,
        shading__reuse_final_visibility=False, shading__discard_invisible_samples=False)),
    ("ReSTIR T+S checkerboard (Fast-like)", dict(
        mode=rn.RenderMode.RESTIR, frame__checkerboard=rn.CheckerboardMode.BLACK,
        initial__num_local_light_samples=4, initial__num_brdf_samples=0,
        temporal__bias_correction=rn.BiasCorrection.OFF, spatial__bias_correction=rn.BiasCorrection.OFF)),
]

RAY_KEYS = ("camera_rays", "initial_visibility_rays", "brdf_rays", "temporal_bias_rays", "spatial_bias_rays",
            "final_visibility_rays")
PASS_KEYS = ("ms_presample", "ms_gbuffer", "ms_initial", "ms_temporal", "ms_spatial", "ms_shading", "ms_total")


def read(sess, accumulated=False):
    out = np.zeros(sess.width * sess.height * 4, np.float32)
    (sess.read_accumulated if accumulated else sess.read_frame)(out)
    return out.reshape(sess.height, sess.width, 4)[..., :3]


def reference(scene, budget_s, min_frames):
    """Converged reference: unbiased RIS with 32 local candidates, accumulated (jittered)."""
    p = session_params(rn.RenderMode.RIS, initial__num_local_light_samples=32, initial__num_brdf_samples=1)
    p.frame.seed = 12345
    sess = rn.RestirSession(WIDTH, HEIGHT, p)
    sess.set_scene(scene)
    t0 = time.perf_counter()
    frames = []
    while True:
        sess.render_frame()
        frames.append(read(sess))
        if len(frames) >= min_frames and time.perf_counter() - t0 > budget_s:
            break
        if len(frames) >= 2048:
            break
    global MASK
    MASK = surface_mask(sess)
    stack = np.stack(frames)
    ref = stack.mean(0)
    # Noise left in the reference: per-pixel variance of the mean.
    ref_noise = float(np.mean((stack.var(0) / len(frames) / (ref ** 2 + EPS))[MASK]))
    return ref, len(frames), time.perf_counter() - t0, ref_noise


def bench_mode(scene, params, ref, warmup, frames):
    sess = rn.RestirSession(WIDTH, HEIGHT, params)
    sess.set_scene(scene)
    for _ in range(warmup):
        sess.render_frame()
    sess.reset_accumulation()
    stats, errs = [], []
    for _ in range(frames):
        stats.append(sess.render_frame())
        errs.append(relmse(read(sess), ref))
    px = WIDTH * HEIGHT
    med = {k: float(np.median([s[k] for s in stats])) for k in PASS_KEYS}
    rays = {k: float(np.mean([s[k] for s in stats])) / px for k in RAY_KEYS}
    acc = read(sess, accumulated=True)
    # Bias indicator: mean of the accumulated frames over the reference mean (lit pixels).
    med["bias_ratio"] = float(acc[MASK].mean() / max(ref[MASK].mean(), 1e-12))
    return med, rays, float(np.mean(errs))


def candidate_cost(scene, sampling, frames):
    """Initial-sampling time with only light candidates (no BSDF rays, no visibility ray)."""
    p = session_params(rn.RenderMode.RIS, initial__num_brdf_samples=0, initial__enable_initial_visibility=False,
                       presampling__local_light_sampling=sampling)
    sess = rn.RestirSession(WIDTH, HEIGHT, p)
    sess.set_scene(scene)
    sess.render_frame()
    ms = [sess.render_frame()["ms_initial"] for _ in range(frames)]
    return float(np.median(ms))


def cycles_equal_time(arrays, ref, spp_list):
    """Cycles (CPU, light tree on, direct only) on the same triangles: wall time and relMSE."""
    import bpy

    scene = to_bpy(arrays)
    scene.render.engine = "CYCLES"
    cy = scene.cycles
    cy.device = "CPU"
    cy.max_bounces = 0
    cy.diffuse_bounces = cy.glossy_bounces = cy.transmission_bounces = cy.volume_bounces = 0
    cy.transparent_max_bounces = 0
    cy.caustics_reflective = cy.caustics_refractive = False
    cy.sample_clamp_direct = cy.sample_clamp_indirect = 0.0
    cy.use_denoising = False
    cy.use_adaptive_sampling = False
    cy.use_light_tree = True
    cy.seed = 1
    scene.render.filter_size = FILTER_PX
    if hasattr(cy, "filter_width"):
        cy.filter_width = FILTER_PX
    scene.render.use_persistent_data = False
    scene.render.threads_mode = "AUTO"
    scene.view_settings.view_transform = "Standard"
    out = []
    first = None
    for spp in spp_list:
        cy.samples = spp
        t0 = time.perf_counter()
        bpy.ops.render.render(write_still=False)
        dt = time.perf_counter() - t0
        img = bpy.data.images["Render Result"]
        path = os.path.join(ROOT, "build", "bench_cycles.exr")
        scene.render.image_settings.file_format = "OPEN_EXR"
        scene.render.image_settings.color_depth = "32"
        img.save_render(path)
        import OpenEXR

        with OpenEXR.File(path) as f:
            ch = f.channels()
            rgba = ch["RGBA"].pixels if "RGBA" in ch else ch["RGB"].pixels
        pix = np.flipud(np.asarray(rgba, np.float32))[..., :3]
        if first is None:
            first = dt
        out.append((spp, dt, relmse(pix, ref)))
    return first, out


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--lights", default="1000,10000,100000,1000000")
    ap.add_argument("--cycles", default="10000,1000000", help="light counts compared against Cycles")
    ap.add_argument("--quick", action="store_true", help="smaller budgets (smoke run)")
    ap.add_argument("--out", default=os.path.join(ROOT, "docs", "benchmarks.md"))
    args = ap.parse_args()
    os.makedirs(os.path.join(ROOT, "build"), exist_ok=True)
    lights = [int(x) for x in args.lights.split(",") if x]
    cycles_at = {int(x) for x in args.cycles.split(",") if x}
    warmup, frames = (4, 3) if args.quick else (8, 6)
    ref_budget = 8.0 if args.quick else 20.0
    started = time.strftime("%Y-%m-%d %H:%M")
    t_all = time.perf_counter()
    rows = []
    for n in lights:
        print(f"== {n} emitters", flush=True)
        t0 = time.perf_counter()
        arrays = build_arrays(n)
        scene = to_native(rn, arrays)
        build_s = time.perf_counter() - t0
        floor = rn.measure_ray_floor(scene, WIDTH, HEIGHT, 1, 0, 0, 3)
        ref, ref_frames, ref_s, ref_noise = reference(scene, ref_budget, 8)
        print(f"   reference {ref_frames} frames in {ref_s:.1f}s (residual relMSE {ref_noise:.4f})", flush=True)
        res = {"n": n, "build_s": build_s, "floor": floor, "ref_frames": ref_frames, "ref_noise": ref_noise,
               "load": loadavg(), "modes": []}
        for name, kw in MODES:
            med, rays, err = bench_mode(scene, session_params(**kw), ref, warmup, frames)
            res["modes"].append((name, med, rays, err))
            print(f"   {name:40s} {med['ms_total']:8.1f} ms  relMSE {err:.4f}", flush=True)
        res["tiles_ms"] = candidate_cost(scene, rn.LocalLightSampling.POWER_TILES, frames)
        res["full_ms"] = candidate_cost(scene, rn.LocalLightSampling.POWER, frames)
        if n in cycles_at:
            # 1 and 8 spp: the per-sample cost is the slope between them, so the (large, at 1M
            # emitters) sync + BVH + light-tree overhead of each render cancels out.
            res["cycles"] = cycles_equal_time(arrays, ref, [1, 8])
            print(f"   cycles {res['cycles']}", flush=True)
        rows.append(res)
        del scene
    write_report(args.out, rows, started, time.perf_counter() - t_all, args)


def write_report(path, rows, started, total_s, args):
    L = []
    L.append("# Benchmarks (generated by `make bench` = `bench/run.py`)\n")
    L.append(f"Run {started}, {total_s:.0f} s, on {platform.node()} ({os.cpu_count()} cores), park scene "
             f"(bench/scene.py) at {WIDTH}x{HEIGHT}, all threads. Command: `.venv/bin/python bench/run.py "
             f"--lights {args.lights} --cycles {args.cycles}{' --quick' if args.quick else ''}`.\n")
    L.append("The machine is shared and noisy: the `load` column is the 1-minute load average when that "
             "scene started (2 means both cores busy with other work). Compare ratios within one run, "
             "not absolute times across runs. relMSE = mean((x-ref)^2/(ref^2+0.01)) of one steady-state "
             "frame (after warm-up) against the converged reference, over the pixels that see a lit "
             "surface (directly visible emitters and their 1-pixel border excluded: that is "
             "anti-aliasing noise no light sampler reduces); primary rays go through pixel centres in "
             "every renderer. The reference's own residual noise is listed and bounds how small a "
             "relMSE can be measured. `mean/ref` is the mean of the measured frames averaged, over the "
             "reference mean: the bias indicator of the biased modes (Basic bias correction darkens near "
             "shadow boundaries, most with permutation sampling; Ray traced is unbiased).\n")
    L.append("## Frame time per pass (median ms) and error per mode\n")
    for r in rows:
        L.append(f"### {r['n']:,} emissive triangles (scene build {r['build_s']:.1f} s, load {r['load']:.1f}, "
                 f"reference: {r['ref_frames']} RIS-32 frames, residual relMSE {r['ref_noise']:.4f})\n")
        L.append("| mode | presample | G-buffer | initial | temporal | spatial | shading | **total** | rays/px | relMSE | mean/ref |")
        L.append("|---|---|---|---|---|---|---|---|---|---|---|")
        for name, med, rays, err in r["modes"]:
            rp = sum(rays.values())
            L.append(f"| {name} | {med['ms_presample']:.1f} | {med['ms_gbuffer']:.1f} | {med['ms_initial']:.1f} | "
                     f"{med['ms_temporal']:.1f} | {med['ms_spatial']:.1f} | {med['ms_shading']:.1f} | "
                     f"**{med['ms_total']:.1f}** | {rp:.2f} | {err:.4f} | {med['bias_ratio']:.3f} |")
        L.append("")
    L.append("## Presampled light tiles against the full light list\n")
    L.append("Initial sampling alone (8 light candidates per pixel, no BSDF candidate, no visibility ray), median ms.\n")
    L.append("| emitters | full list (alias table) | tiles (128 x 1024) | speed-up | tiles cost vs 1k |")
    L.append("|---|---|---|---|---|")
    base = rows[0]["tiles_ms"] if rows else 1.0
    for r in rows:
        L.append(f"| {r['n']:,} | {r['full_ms']:.1f} | {r['tiles_ms']:.1f} | {r['full_ms'] / r['tiles_ms']:.2f}x | "
                 f"{r['tiles_ms'] / base:.2f}x |")
    if len(rows) > 1:
        g = rows[-1]["tiles_ms"] / base
        L.append(f"\nTarget: tile cost grows at most 1.3x from {rows[0]['n']:,} to {rows[-1]['n']:,} lights: "
                 f"measured {g:.2f}x -> {'met' if g <= 1.3 else 'NOT met'}.\n")
    L.append("## Frame time over the Embree ray floor\n")
    L.append("Floor = the frame's rays timed alone with the same single-ray Embree calls (`measure_ray_floor`: "
             "primary rays and power-sampled shadow rays from the primary hits), times the rays the mode traced "
             "(BSDF and bias rays counted at the shadow-ray price).\n")
    L.append("| emitters | ns/primary | ns/shadow | mode | frame ms | floor ms | frame / floor |")
    L.append("|---|---|---|---|---|---|---|")
    for r in rows:
        f = r["floor"]
        for name, med, rays, err in r["modes"]:
            px = WIDTH * HEIGHT
            floor_ms = (rays["camera_rays"] * f["ns_per_primary"] +
                        sum(rays[k] for k in RAY_KEYS if k != "camera_rays") * f["ns_per_shadow"]) * px * 1e-6
            ratio = med["ms_total"] / floor_ms if floor_ms > 0 else float("nan")
            L.append(f"| {r['n']:,} | {f['ns_per_primary']:.0f} | {f['ns_per_shadow']:.0f} | {name} | "
                     f"{med['ms_total']:.1f} | {floor_ms:.1f} | {ratio:.2f}x |")
    L.append("\nTarget: the whole frame within 3x of the ray floor (reported per mode above).\n")
    L.append("## ReSTIR against Cycles at equal time\n")
    L.append("Cycles 5.0.1 CPU, light tree on, max bounces 0, no denoising, same triangles and camera, wall time "
             "of `bpy.ops.render.render` (includes its sync and BVH build on the first render). Cycles' relMSE "
             "falls as 1/spp, so its error at the ReSTIR frame time t is relMSE(1 spp) x t(1 spp) / t.\n")
    L.append("| emitters | Cycles spp | Cycles s | Cycles relMSE | ReSTIR mode | ReSTIR s/frame | ReSTIR relMSE | "
             "Cycles relMSE at equal time | ratio |")
    L.append("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        if "cycles" not in r:
            continue
        first, runs = r["cycles"]
        # Per-spp cost from the two runs (removes the per-render overhead), relMSE*spp constant.
        (s1, t1, e1), (s4, t4, e4) = runs[0], runs[-1]
        per_spp = max((t4 - t1) / max(s4 - s1, 1), 1e-6)
        k = e4 * s4
        for name, med, rays, err in r["modes"]:
            if not name.startswith("ReSTIR temporal+spatial"):
                continue
            t = med["ms_total"] / 1000.0
            cyc = k / max(t / per_spp, 1e-9)
            L.append(f"| {r['n']:,} | {s1} / {s4} | {t1:.2f} / {t4:.2f} | {e1:.3f} / {e4:.3f} | {name} | {t:.3f} | "
                     f"{err:.4f} | {cyc:.3f} | {cyc / max(err, 1e-9):.1f}x |")
    L.append("\nTarget: at 10k and 1M emitters a steady-state ReSTIR frame has at least 10x lower relMSE than "
             "Cycles given the same time.\n")
    with open(path, "w") as fh:
        fh.write("\n".join(L) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
