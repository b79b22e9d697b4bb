"""Measures one benchmark scene in this process and writes its numbers as JSON (bench/run.py runs
one child process per scene, so a crash or the memory of one scene cannot touch the others).

Everything a user waits for is timed the way F12 does it: bpy.ops.render.render(write_still=True)
around export + every frame + read-back + EXR write, for RESTIR (each preset) and for Cycles
(direct light only, light tree on, tests/harness/cycles.configure_cycles) alike.

Usage: .venv/bin/python bench/measure.py --scene NAME --width W --ref-spp N --out FILE.json
       [--quick] [--settings] [--scenes-dir DIR]
"""

import argparse
import json
import os
import resource
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import bpy  # noqa: E402

import restir_addon  # noqa: E402
from bench import PRESETS, REPEATS, scenes  # noqa: E402
from bench import settings_effect  # noqa: E402
from bench import tools as T  # noqa: E402
from restir_addon import operators  # noqa: E402
from tests.harness.cycles import _configure_output, configure_cycles, read_exr  # noqa: E402

TMP = tempfile.mkdtemp(prefix="restir_bench_")


class Progress:
    def __init__(self, scene):
        self.scene, self.n, self.t0 = scene, 0, time.perf_counter()

    def __call__(self, what, seconds=None, extra=""):
        self.n += 1
        s = f" {seconds:7.2f} s" if seconds is not None else ""
        print(f"[{self.scene} {time.perf_counter() - self.t0:6.0f}s] #{self.n:3d} {what}{s} {extra}", flush=True)


def _output(scene, path, multilayer=False):
    """32-bit EXR output as the render tests write it, and no persistent data (every F12 exports)."""
    _configure_output(scene, path, multilayer)
    scene.render.use_persistent_data = False


def _passes(scene, emission):
    vl = scene.view_layers[0]
    vl.use_pass_emit = emission
    vl.use_pass_environment = emission


def _render_still(scene, path):
    """One F12: returns (wall seconds, combined RGB float32 (H, W, 3) row 0 = bottom, all passes)."""
    if os.path.exists(path):
        os.remove(path)
    # Touch a property with an update callback so settings changes are always synced.
    scene.render.resolution_percentage = scene.render.resolution_percentage
    t0 = time.perf_counter()
    bpy.ops.render.render(write_still=True, scene=scene.name)
    dt = time.perf_counter() - t0
    if not os.path.exists(path):
        raise RuntimeError(f"{scene.render.engine} wrote no image")
    arrays = read_exr(path)
    return dt, arrays["Combined"][..., :3].copy(), arrays


def render_cycles(scene, spp, seed, emission=False):
    scene.render.engine = "CYCLES"
    configure_cycles(scene, spp, seed)
    _passes(scene, emission)
    path = os.path.join(TMP, f"cycles_{spp}_{seed}.exr")
    _output(scene, path, multilayer=emission)
    return _render_still(scene, path)


def reset_settings(settings):
    """Every property of scene.restir and its groups back to its default. apply_preset and the
    budget reset only what presets and budgets set: a settings row such as `freeze_random` = True
    otherwise stayed on for every later row (the tables of 2026-12-17 19:59 and before had it on
    from that row to the closing defaults row). Twice: an update callback of the first pass (Denoise
    off restores the passes it had turned on) may change a property already reset."""
    for _ in range(2):
        _reset_once(settings)


def _reset_once(settings):
    for owner in [settings] + [getattr(settings, g) for g in ("presampling", "initial", "temporal", "spatial", "shading")]:
        for prop in owner.bl_rna.properties:
            if prop.identifier == "rna_type" or prop.is_readonly or prop.type in ("POINTER", "COLLECTION"):
                continue
            if getattr(prop, "is_array", False) and prop.array_length > 0:
                owner.property_unset(prop.identifier)
            elif prop.type == "ENUM" and prop.is_enum_flag:
                owner.property_unset(prop.identifier)
            else:
                setattr(owner, prop.identifier, prop.default)


def render_restir(scene, preset, seed, frames=None, changes=None):
    scene.render.engine = "RESTIR"
    if scene.render.engine != "RESTIR":
        raise RuntimeError("the RESTIR engine is not registered")
    s = scene.restir
    reset_settings(s)
    operators.apply_preset(s, preset)
    s.seed = seed
    for path, value in settings_effect.budget_defaults().items():
        setattr(s, path, value)
    if frames is not None:
        s.frames = frames
    for path, value in (changes or {}).items():
        settings_effect.set_path(s, path, value)
    _passes(scene, False)
    path = os.path.join(TMP, "restir.exr")
    _output(scene, path)
    dt, img, _ = _render_still(scene, path)
    # Reference mode keeps no ReSTIR counters (the last ones would be stale).
    return dt, img, restir_addon.last_render_stats() if s.render_mode != "REFERENCE" else {}


class Scorer:
    """Errors against one converged Cycles reference (mean of two independent halves)."""

    def __init__(self, half_a, half_b, emission):
        self.ref = 0.5 * (half_a + half_b)
        self.mask = T.emitter_free_mask(emission, self.ref)
        if self.mask.sum() < 16:
            raise RuntimeError("fewer than 16 pixels show no emitter")
        self.scale = T.surface_scale(self.ref, self.mask)
        self.floor_all = T.reference_noise_floor(half_a, half_b, self.scale)
        self.floor_surf = T.reference_noise_floor(half_a, half_b, self.scale, self.mask)

    def __call__(self, img):
        return {"relmse_all": T.relmse(img, self.ref, self.scale),
                "relmse_trim": T.relmse_trimmed(img, self.ref, self.scale),
                "relmse_surf": T.relmse(img, self.ref, self.scale, self.mask),
                "mean_surf": T.mean_ratio(img, self.ref, self.mask),
                "mean_all": T.mean_ratio(img, self.ref)}

    def info(self):
        return {"floor_all": self.floor_all, "floor_surf": self.floor_surf,
                "surface_fraction": float(self.mask.mean())}


def reference(scene, spp, seed0, prog, label):
    half = max(1, spp // 2)
    ta, a, pa = render_cycles(scene, half, seed0, emission=True)
    prog(f"Cycles reference {label} half 1 ({half} spp)", ta)
    tb, b, pb = render_cycles(scene, half, seed0 + 1, emission=True)
    prog(f"Cycles reference {label} half 2 ({half} spp)", tb)
    em = 0.5 * (pa["Emission"][..., :3] + pb["Emission"][..., :3])
    if "Environment" in pa:
        em = em + 0.5 * (pa["Environment"][..., :3] + pb["Environment"][..., :3])
    sc = Scorer(a, b, em)
    info = sc.info()
    info.update(spp=2 * half, seconds=ta + tb)
    prog(f"reference {label}: noise floor relMSE all {sc.floor_all:.5f} surfaces {sc.floor_surf:.5f}, "
         f"{100 * info['surface_fraction']:.0f} % surface pixels")
    return sc, info


def cycles_ladder(scene, until_s, max_spp, seed0, prog, label, min_points=4):
    """Renders 1, 2, 4, ... spp until one render takes longer than until_s (and at least
    min_points renders), or max_spp. Returns [(spp, seconds, image)]."""
    out, spp = [], 1
    while spp <= max_spp:
        dt, img, _ = render_cycles(scene, spp, seed0 + spp)
        prog(f"Cycles {label} {spp} spp", dt)
        out.append((spp, dt, img))
        if dt > until_s and len(out) >= min_points:
            break
        spp *= 2
    return out


def frames_curve(quick):
    return (1, 4) if quick else (1, 2, 4, 8, 32)


def measure_stills(bs, args, prog):
    scene = bs.scene
    res = {"presets": {}}
    restir_imgs = []   # (preset, kind, record, image): scored after the reference exists
    max_t = 0.0
    for preset in PRESETS:
        for rep in range(REPEATS):
            dt, img, st = render_restir(scene, preset, seed=rep)
            max_t = max(max_t, dt)
            prog(f"RESTIR {preset.title()} F12 repeat {rep + 1}/{REPEATS}", dt)
            rec = {"wall": dt, "frames": int(st.get("frames", 0)), "render_s": float(st.get("seconds", 0.0)),
                   "rays": int(st.get("total_rays", 0))}
            restir_imgs.append((preset, "f12", rec, img))
        for frames in frames_curve(args.quick):
            dt, img, st = render_restir(scene, preset, seed=100 + frames, frames=frames)
            max_t = max(max_t, dt)
            prog(f"RESTIR {preset.title()} curve {frames} frames", dt)
            restir_imgs.append((preset, "curve", {"wall": dt, "frames": frames}, img))
    # Up to a quarter of the reference's samples (in --quick runs 64 spp: tiny images, cheap).
    ladder = cycles_ladder(scene, max_t, 64 if args.quick else max(8, args.ref_spp // 4), 1000, prog, "still")
    scorer, ref_info = reference(scene, args.ref_spp, 1, prog, "still")
    res["reference"] = ref_info
    res["cycles"] = [dict(spp=spp, wall=dt, **scorer(img)) for spp, dt, img in ladder]
    for preset, kind, rec, img in restir_imgs:
        rec.update(scorer(img))
        res["presets"].setdefault(preset, {"f12": [], "curve": []})[kind].append(rec)
    for preset in PRESETS:
        f12 = res["presets"][preset]["f12"]
        prog(f"RESTIR {preset.title()}: median wall {np.median([r['wall'] for r in f12]):.2f} s, relMSE surfaces "
             f"{np.median([r['relmse_surf'] for r in f12]):.4f}, mean/ref {np.median([r['mean_surf'] for r in f12]):.3f}")
    return res, scorer


class FrameClock:
    """Wall-clock time at which each animation frame was written (render_write handler)."""

    def __init__(self):
        self.times = []

    def __call__(self, *_):
        self.times.append(time.perf_counter())


def render_restir_animation(scene, preset, frames_per_image, changes=None):
    scene.render.engine = "RESTIR"
    s = scene.restir
    reset_settings(s)
    operators.apply_preset(s, preset)
    for path, value in settings_effect.budget_defaults().items():
        setattr(s, path, value)
    s.seed, s.frames = 0, frames_per_image
    for path, value in (changes or {}).items():
        settings_effect.set_path(s, path, value)
    _passes(scene, False)
    pattern = os.path.join(TMP, "anim_####.exr")
    _output(scene, pattern)
    clock = FrameClock()
    bpy.app.handlers.render_write.append(clock)
    try:
        t0 = time.perf_counter()
        bpy.ops.render.render(animation=True, scene=scene.name)
        total = time.perf_counter() - t0
    finally:
        bpy.app.handlers.render_write.remove(clock)
    n = scene.frame_end - scene.frame_start + 1
    if len(clock.times) != n:
        raise RuntimeError(f"animation wrote {len(clock.times)} of {n} frames")
    per = np.diff([t0] + clock.times).tolist()
    imgs = {}
    for f in range(scene.frame_start, scene.frame_end + 1):
        imgs[f] = read_exr(os.path.join(TMP, f"anim_{f:04d}.exr"))["Combined"][..., :3].copy()
    return total, per, imgs


def measure_animation(bs, args, prog, settings_rows=False):
    scene = bs.scene
    n = 3 if args.quick else 4
    motion = scenes.animate(bs, n)
    evaluated = [n] if args.quick else [n - 1, n]
    modes = [("F12 settings per frame", settings_effect.budget_defaults()["frames"]), ("1 ReSTIR frame per frame", 1)]
    runs = []
    for label, fpi in modes:
        total, per, imgs = render_restir_animation(scene, "MEDIUM", fpi)
        prog(f"RESTIR Medium animation, {label}: {n} frames", total, "per frame " + " ".join(f"{x:.2f}" for x in per))
        runs.append({"label": label, "frames_per_image": fpi, "total": total, "per_frame": per, "imgs": imgs})
    moving_rows = []
    if settings_rows:
        for label, changes in settings_effect.MOVING_VARIANTS:
            total, per, imgs = render_restir_animation(scene, "MEDIUM", 1, changes)
            prog(f"RESTIR animation setting {label}", total)
            moving_rows.append({"label": label, "changes": changes, "per_frame": per, "imgs": imgs})
    out = {"frames": n, "evaluated": evaluated, "motion": motion, "modes": [], "frames_eval": {}}
    for f in evaluated:
        scene.frame_set(f)
        until = max(r["per_frame"][f - 1] for r in runs)
        ladder = cycles_ladder(scene, until, 64 if args.quick else max(8, args.ref_spp // 8), 5000 + 100 * f,
                               prog, f"frame {f}",
                               min_points=3)
        scorer, info = reference(scene, max(2, args.ref_spp // 2), 7000 + 10 * f, prog, f"frame {f}")
        out["frames_eval"][f] = {"reference": info,
                                 "cycles": [dict(spp=s, wall=t, **scorer(img)) for s, t, img in ladder]}
        for r in runs:
            r.setdefault("scores", {})[f] = scorer(r["imgs"][f])
        for r in moving_rows:
            r.setdefault("scores", {})[f] = scorer(r["imgs"][f])
    for r in runs:
        out["modes"].append({k: v for k, v in r.items() if k != "imgs"})
    out["moving_rows"] = [{k: v for k, v in r.items() if k != "imgs"} for r in moving_rows]
    scene.frame_set(1)
    return out


def measure_settings(bs, scorer, prog):
    """One F12 per settings variation, the unchanged baseline at the start, middle and end."""
    scene = bs.scene
    rows = []
    var = settings_effect.still_variations()
    mid = len(var) // 2
    base = ("(defaults = Medium)", {}, "baseline")
    for label, changes, kind in [base] + var[:mid] + [base] + var[mid:] + [base]:
        dt, img, st = render_restir(scene, "MEDIUM", seed=0, changes=changes)
        rec = {"label": label, "kind": kind, "wall": dt, "rays": int(st.get("total_rays", 0)),
               "frames": int(st.get("frames", 0))}
        rec.update(scorer(img))
        rows.append(rec)
        prog(f"setting {label}", dt, f"relMSE surfaces {rec['relmse_surf']:.4f} mean/ref {rec['mean_surf']:.3f}")
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--scene", required=True)
    ap.add_argument("--width", type=int, required=True)
    ap.add_argument("--ref-spp", type=int, required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--settings", action="store_true", help="also measure the settings table on this scene")
    ap.add_argument("--scenes-dir", default="")
    args = ap.parse_args()
    restir_addon.register()
    prog = Progress(args.scene)
    t0 = time.perf_counter()
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    aspect = 9 / 16
    bs = scenes.build(args.scene, args.width, int(round(args.width * aspect)), args.scenes_dir)
    restir_addon.register()  # a loaded .blend or factory reset keeps classes, re-register to be sure
    build_s = time.perf_counter() - t0
    scene = bs.scene
    result = {"scene": args.scene, "title": bs.title, "what": bs.what, "build_s": build_s,
              "width": scene.render.resolution_x, "height": scene.render.resolution_y,
              "filter": float(scene.render.filter_size), "quick": args.quick}
    prog(f"built {bs.title} {result['width']}x{result['height']}", build_s)
    stills, scorer = measure_stills(bs, args, prog)
    result.update(stills)
    result["restir_counts"] = _scene_counts(scene)
    if args.settings:
        result["settings"] = measure_settings(bs, scorer, prog)
    result["ray_floor"] = measure_ray_floor(scene, prog)
    result["animation"] = measure_animation(bs, args, prog, settings_rows=args.settings)
    result["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    result["start_rss_mb"] = rss0 / 1024.0
    result["seconds"] = time.perf_counter() - t0
    with open(args.out, "w") as f:
        json.dump(result, f, indent=1)
    prog(f"done, wrote {args.out}", result["seconds"])


RAY_FLOOR_HISTORY = 4  # frames rendered before the ray-floor frame


def measure_ray_floor(scene, prog, repetitions=5):
    """The ray floor of a Medium frame (native RestirSession.measure_ray_floor): one frame's Embree
    queries recorded and replayed alone, against the frames after it; RAY_FLOOR_HISTORY frames first
    (whatever warmup_frames is), so the measured frame has steady-state history."""
    from restir_addon import native
    from restir_addon.export import export_scene
    s = scene.restir
    reset_settings(s)
    operators.apply_preset(s, "MEDIUM")
    w, h = scene.render.resolution_x, scene.render.resolution_y
    sd = export_scene(bpy.context.evaluated_depsgraph_get(), w, h)
    nscene, _ = native.build_native_scene(sd)
    session = native.restir_session(w, h, native.restir_params(s, seed=0))
    session.set_scene(nscene)
    for _ in range(RAY_FLOOR_HISTORY):
        session.render_frame()
    f = dict(session.measure_ray_floor(repetitions))
    f["pixels"] = w * h
    prog("ray floor (Medium frame)", f["floor_ms"] / 1e3,
         f"frame {f['frame_ms']:.1f} ms, floor {f['floor_ms']:.1f} ms, {f['rays'] / (w * h):.2f} rays/px")
    return f


def _scene_counts(scene):
    """Emitters and triangles as the RESTIR export sees them (native.build_native_scene's report)."""
    from restir_addon import native
    from restir_addon.export import export_scene
    depsgraph = bpy.context.evaluated_depsgraph_get()
    sd = export_scene(depsgraph, scene.render.resolution_x, scene.render.resolution_y)
    _, report = native.build_native_scene(sd)
    keys = ("triangles", "lights", "emissive_triangles", "analytic_lights")
    return {k: int(report[k]) for k in keys if k in report} | {"report_keys": sorted(report)}


if __name__ == "__main__":
    main()
