"""Measured effect of every ReSTIR setting and quality preset on the benchmark scene.

Part of `make bench`. Starting from the defaults (= the Medium preset), each setting is changed alone
to one or two other values; every configuration renders warm-up frames, then measured frames of the
park scene (bench/scene.py, 10k emitters, 640x360), and the result is written into the generated
section of docs/settings.md: cost (ms per frame, rays per pixel) and error (relMSE of one frame
against the converged reference, and the accumulated mean over the reference mean: the bias).

Usage: .venv/bin/python bench/settings_effect.py [--lights 10000] [--quick]
"""

import argparse
import os
import re
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import _restir_native as rn  # noqa: E402

from bench import run as br  # noqa: E402
from bench.scene import build_arrays, to_native  # noqa: E402

# Quality presets, read from the add-on's single source of truth without importing bpy.
sys.path.insert(0, os.path.join(ROOT, "restir_addon"))

_ENUMS = {"local_light_sampling": "LocalLightSampling", "bias_correction": "BiasCorrection",
          "checkerboard": "CheckerboardMode"}
_TOP = {"render_mode": ("mode", "RenderMode"), "resampling_mode": ("resampling", "ResamplingMode"),
        "checkerboard": ("checkerboard", "CheckerboardMode"), "pixel_jitter": ("pixel_jitter", None),
        "seed": ("seed", None)}


def quality_presets():
    """QUALITY_PRESETS from restir_addon/operators.py, parsed without importing bpy."""
    import ast

    src = open(os.path.join(ROOT, "restir_addon", "operators.py")).read()
    tree = ast.parse(src)
    for node in ast.walk(tree):
        if isinstance(node, ast.Assign) and any(getattr(t, "id", "") == "QUALITY_PRESETS" for t in node.targets):
            return ast.literal_eval(node.value)
    raise RuntimeError("QUALITY_PRESETS not found")


def apply(p, path, value):
    """Sets a scene.restir property path (as the add-on names it) on native RestirParams."""
    if path in _TOP:
        field, enum = _TOP[path]
        if path == "render_mode" and value == "BRDF":
            value = "BRDF"
        setattr(p.frame, field, getattr(getattr(rn, enum), value) if enum else value)
        return
    group, field = path.split(".")
    target = getattr(p, group)
    if field in _ENUMS:
        value = getattr(getattr(rn, _ENUMS[field]), value)
    setattr(target, field, value)
    setattr(p, group, target)


def variations():
    v = [("(defaults = Medium)", {})]
    def add(path, *values):
        for x in values:
            v.append((f"`{path}` = {x}", {path: x}))
    add("presampling.local_light_sampling", "UNIFORM", "POWER")
    add("presampling.tile_count", 16)
    add("presampling.tile_size", 128)
    add("presampling.tile_block_size", 8)
    add("initial.num_local_light_samples", 4, 16, 32)
    add("initial.num_brdf_samples", 0, 2)
    add("initial.brdf_cutoff", 0.0)
    add("initial.enable_initial_visibility", False)
    add("temporal.max_history_length", 5, 50)
    add("temporal.enable_permutation_sampling", False)
    add("temporal.bias_correction", "OFF", "RAY_TRACED")
    add("temporal.enable_boiling_filter", False)
    add("temporal.boiling_filter_strength", 0.5)
    add("temporal.depth_threshold", 0.01)
    add("temporal.normal_threshold", 0.9)
    add("temporal.light_change_sensitivity", 0.0)
    add("temporal.changed_light_history_length", 0)
    add("spatial.num_samples", 2, 4)
    add("spatial.num_disocclusion_boost_samples", 1, 16)
    add("spatial.sampling_radius", 8.0, 16.0)
    add("spatial.bias_correction", "OFF", "PAIRWISE", "RAY_TRACED")
    add("spatial.enable_material_similarity_test", False)
    add("spatial.discount_naive_samples", True)
    add("spatial.depth_threshold", 0.01)
    add("spatial.normal_threshold", 0.9)
    add("shading.enable_final_visibility", False)
    add("shading.discard_invisible_samples", False)
    add("shading.reuse_final_visibility", False)
    add("shading.final_visibility_max_distance", 4.0)
    add("shading.final_visibility_max_age", 1)
    add("shading.decoupled_shading", True)
    add("checkerboard", "BLACK")
    add("seed", 1)
    add("pixel_jitter", True)
    add("resampling_mode", "NONE", "TEMPORAL", "SPATIAL", "FUSED")
    add("render_mode", "RIS", "BRDF")
    for name, values in quality_presets().items():
        if name == "REFERENCE":
            continue
        v.append((f"**preset {name.title()}**", dict(values)))
    return v


# Moving lights (temporal.light_change_sensitivity acts only when lights change between frames).
MOVING_FRAMES = 4
MOVING_VARIANTS = [
    ("`temporal.light_change_sensitivity` = 0 (RTXDI)", {"temporal.light_change_sensitivity": 0.0}),
    ("(defaults: sensitivity 12, changed-light history 3)", {}),
    ("`temporal.light_change_sensitivity` = 50", {"temporal.light_change_sensitivity": 50.0}),
    ("`temporal.changed_light_history_length` = 0", {"temporal.changed_light_history_length": 0}),
    ("`temporal.changed_light_history_length` = 10", {"temporal.changed_light_history_length": 10}),
    ("no temporal reuse (`temporal.max_history_length` = 0)", {"temporal.max_history_length": 0}),
    ("sensitivity 0, Ray Traced bias correction", {"temporal.light_change_sensitivity": 0.0,
                                                    "temporal.bias_correction": "RAY_TRACED",
                                                    "spatial.bias_correction": "RAY_TRACED"}),
    ("sensitivity 12, Ray Traced bias correction", {"temporal.bias_correction": "RAY_TRACED",
                                                     "spatial.bias_correction": "RAY_TRACED"}),
]


def moving_scenarios(arrays):
    """(name, [native scene per frame 0..MOVING_FRAMES]): frame 0 is the warm-up pose."""
    # A lamp carried along the street in front of the camera, 2 m up, 1.5 m per frame; its
    # intensity gives it about the power of 1,500 of the 10k string emitters.
    lamp = lambda f: [((-4.0 + 1.5 * f, -80.0, 2.0), (120.0, 110.0, 90.0), 77)]
    return [
        ("a lamp carried along the street (1.5 m per frame)",
         [to_native(rn, arrays, point_lights=lamp(f)) for f in range(MOVING_FRAMES + 1)]),
        ("all strings swaying in the wind (0.15 m per frame)",
         [to_native(rn, arrays, emitter_offset=(0.15 * (f % 2), 0.0, 0.0)) for f in range(MOVING_FRAMES + 1)]),
    ]


def moving_light_rows(arrays, warmup, ref_budget):
    """Per scenario and variant: mean relMSE of the moving frames (each against its own
    reference), mean/ref, and the ms per frame."""
    out = []
    for name, scenes in moving_scenarios(arrays):
        refs = [br.reference(sc, ref_budget, 8)[0] for sc in scenes[1:]]
        rows = []
        for label, changes in MOVING_VARIANTS:
            p = br.session_params(rn.RenderMode.RESTIR)
            for path, value in changes.items():
                apply(p, path, value)
            sess = rn.RestirSession(br.WIDTH, br.HEIGHT, p)
            sess.set_scene(scenes[0])
            for _ in range(warmup):
                sess.render_frame()
            errs, ratios, ms, reduced = [], [], [], []
            for sc, ref in zip(scenes[1:], refs):
                sess.set_scene(sc)
                st = sess.render_frame()
                img = br.read(sess)
                errs.append(br.relmse(img, ref))
                ratios.append(float(img[br.MASK].mean() / max(ref[br.MASK].mean(), 1e-12)))
                ms.append(st["ms_total"])
                reduced.append(st["history_reduced"] / (br.WIDTH * br.HEIGHT))
            rows.append((label, float(np.median(ms)), errs, float(np.mean(ratios)), float(np.mean(reduced))))
            print(f"{name[:30]:30s} {label:55s} {np.median(ms):7.1f} ms  relMSE "
                  + " ".join(f"{e:.4f}" for e in errs) + f"  mean/ref {np.mean(ratios):.3f}", flush=True)
        out.append((name, rows))
    return out


def accumulation_rows(scene, ref):
    """frames / warmup_frames of a render and samples of Reference mode, at their defaults and
    around them: relMSE of the image the render would write (the accumulated mean)."""
    rows = []
    for warm, frames in ((4, 1), (4, 4), (4, 16), (0, 16), (16, 16)):
        p = br.session_params(rn.RenderMode.RESTIR)
        sess = rn.RestirSession(br.WIDTH, br.HEIGHT, p)
        sess.set_scene(scene)
        t0 = time.perf_counter()
        for _ in range(warm):
            sess.render_frame()
        sess.reset_accumulation()
        for _ in range(frames):
            sess.render_frame()
        ms = 1e3 * (time.perf_counter() - t0)
        rows.append((f"`warmup_frames` = {warm}, `frames` = {frames}", ms, br.relmse(br.read(sess, accumulated=True), ref)))
        print(f"{rows[-1][0]:60s} {ms:8.0f} ms  relMSE {rows[-1][2]:.4f}", flush=True)
    rp = rn.ReferenceParams()
    rp.filter_width = br.FILTER_PX
    for spp in (4, 16):
        r = rn.ReferenceRenderer(scene, br.WIDTH, br.HEIGHT, rp)
        t0 = time.perf_counter()
        r.render(0, spp, 0, r.num_tiles)
        ms = 1e3 * (time.perf_counter() - t0)
        out = np.zeros(br.WIDTH * br.HEIGHT * 4, np.float32)
        r.read_combined(out)
        img = out.reshape(br.HEIGHT, br.WIDTH, 4)[..., :3]
        rows.append((f"`render_mode` = REFERENCE, `samples` = {spp}", ms, br.relmse(img, ref)))
        print(f"{rows[-1][0]:60s} {ms:8.0f} ms  relMSE {rows[-1][2]:.4f}", flush=True)
    return rows


# Properties with no row above, and why (checked against the property list by
# tests/addon/test_params_sync.py::test_docs_list_every_setting via the paths in this text).
NOT_VARIED = [
    ("initial.num_infinite_light_samples", "the park scene has no sun: no candidates are drawn (0 cost, no effect)"),
    ("initial.num_environment_samples", "the park's world is black, so the core builds no world light (0 cost, no effect)"),
    ("time_limit", "a wall-clock budget that caps the number of frames; every row here renders a fixed frame count"),
    ("threads", "the image does not depend on it (tests/restir/test_restir_determinism.py); time scales with cores"),
    ("use_denoising_passes", "adds the Denoising Normal/Albedo passes; no effect on the Combined error (docs/settings.md, Denoising)"),
    ("debug_view", "replaces the image by a view of the reservoirs or G-buffer"),
    ("enable_textures", "applied at export; the park scene has no textures"),
    ("use_roughness_override", "applied at export (tests/addon/test_scene_overrides.py); the park's materials are diffuse"),
    ("roughness_override", "see Roughness Override"),
    ("use_metalness_override", "applied at export; the park's materials are diffuse"),
    ("metalness_override", "see Metalness Override"),
    ("normal_map_scale", "applied at export; the park scene has no normal maps"),
]


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--lights", type=int, default=10000)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--doc", default=os.path.join(ROOT, "docs", "settings.md"))
    args = ap.parse_args()
    warmup, frames = (3, 2) if args.quick else (6, 4)
    t0 = time.perf_counter()
    scene = to_native(rn, build_arrays(args.lights))
    ref, ref_frames, _, ref_noise = br.reference(scene, 8.0 if args.quick else 20.0, 8)
    rows = []
    for label, changes in variations():
        p = br.session_params(rn.RenderMode.RESTIR)
        for path, value in changes.items():
            apply(p, path, value)
        med, rays, err = br.bench_mode(scene, p, ref, warmup, frames)
        rows.append((label, med["ms_total"], sum(rays.values()), err, med["bias_ratio"]))
        print(f"{label:60s} {med['ms_total']:7.1f} ms  relMSE {err:.4f}  mean/ref {med['bias_ratio']:.3f}", flush=True)
    base = rows[0]
    lines = [f"Measured by `bench/settings_effect.py` on {time.strftime('%Y-%m-%d %H:%M')} "
             f"({time.perf_counter() - t0:.0f} s): park scene, {args.lights:,} emissive triangles, "
             f"{br.WIDTH}x{br.HEIGHT}, {warmup} warm-up + {frames} measured frames per row, reference "
             f"{ref_frames} RIS-32 frames (residual relMSE {ref_noise:.4f}). Error over lit-surface pixels, "
             "primary rays through pixel centres (see docs/benchmarks.md). Each row changes one setting "
             "from the defaults; the machine is shared, so compare within this table.", "",
             "| setting | ms/frame | vs default | rays/px | relMSE (1 frame) | vs default | mean/ref (bias) |",
             "|---|---|---|---|---|---|---|"]
    for label, ms, rp, err, bias in rows:
        lines.append(f"| {label} | {ms:.0f} | {ms / base[1]:.2f}x | {rp:.2f} | {err:.4f} | {err / base[3]:.2f}x | "
                     f"{bias:.3f} |")
    acc = accumulation_rows(scene, ref)
    lines += ["", "**Frames, warm-up and Reference samples** (the image a render writes: the accumulated "
              "mean of `frames` frames after `warmup_frames`, defaults 16 and 4; wall time of the whole render):", "",
              "| setting | ms per render | relMSE (accumulated) |", "|---|---|---|"]
    lines += [f"| {label} | {ms:.0f} | {err:.4f} |" for label, ms, err in acc]
    lines += ["", "**Not varied here**, and why: " + "; ".join(f"`{path}`: {why}" for path, why in NOT_VARIED) + "."]
    moving = moving_light_rows(build_arrays(args.lights), warmup, 4.0 if args.quick else 8.0)
    lines += ["", f"**Moving lights** (`temporal.light_change_sensitivity` and `temporal.changed_light_history_length` "
              f"act only here; they have no effect on the static rows above). Same park scene; {warmup} warm-up frames of the first pose, then "
              f"{MOVING_FRAMES} frames that each reuse the previous one while the lights move. relMSE of each "
              "moving frame against its own reference; \"history lowered\" = share of pixels whose history "
              "confidence the core lowered.", ""]
    for name, rows in moving:
        base = next(r for r in rows if r[0].startswith("(defaults"))
        lines += [f"*{name}*", "",
                  "| variant | ms/frame | relMSE per moving frame | mean relMSE | vs default | mean/ref | history lowered |",
                  "|---|---|---|---|---|---|---|"]
        for label, ms, errs, ratio, reduced in rows:
            lines.append(f"| {label} | {ms:.0f} | {' / '.join(f'{e:.4f}' for e in errs)} | {np.mean(errs):.4f} | "
                         f"{np.mean(errs) / np.mean(base[2]):.2f}x | {ratio:.3f} | {100 * reduced:.0f} % |")
        lines.append("")
    text = open(args.doc).read()
    new = "<!-- BEGIN bench/settings_effect.py -->\n" + "\n".join(lines) + "\n<!-- END bench/settings_effect.py -->"
    text = re.sub(r"<!-- BEGIN bench/settings_effect.py -->.*?<!-- END bench/settings_effect.py -->", lambda m: new,
                  text, flags=re.S)
    with open(args.doc, "w") as fh:
        fh.write(text)
    print(f"wrote {args.doc}")


if __name__ == "__main__":
    main()
