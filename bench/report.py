"""docs/benchmarks.md and the settings section of docs/settings.md, from one run's numbers only."""

import numpy as np

from bench import settings_effect
from bench import tools as T
from bench import PRESETS

GOAL_SURF, GOAL_ALL, GOAL_MEAN, GOAL_ANIM = 5.0, 2.0, 0.02, 10.0
MANY = 1000  # the goals apply to scenes with at least this many emitters


def _f(x, d=3):
    if x is None:
        return "n/a"
    if x == 0:
        return "0"
    return f"{x:.{d}f}" if abs(x) >= 10 ** -(d - 1) else f"{x:.2e}"


def _x(ratio):
    return "no equal-time number" if ratio is None else f"{ratio:.2f}x"


def _spread(vals, d=3):
    m, lo, hi = T.median_spread(vals)
    return f"{_f(m, d)} [{_f(lo, d)}-{_f(hi, d)}]"


def emitters(res):
    c = res.get("restir_counts", {})
    return int(c.get("lights", 0))


def f12(res, preset):
    """Median and spread of a preset's F12 repeats and its equal-time comparisons."""
    reps = res["presets"][preset]["f12"]
    ct = [c["wall"] for c in res["cycles"]]
    out = {"reps": reps, "wall": [r["wall"] for r in reps]}
    for key in ("relmse_surf", "relmse_all", "mean_surf"):
        out[key] = [r[key] for r in reps]
    t_med = float(np.median(out["wall"]))
    for key in ("relmse_surf", "relmse_all"):
        ce = [c[key] for c in res["cycles"]]
        out["eq_" + key] = T.equal_time(ct, ce, t_med, float(np.median(out[key])))
        per = [T.equal_time(ct, ce, r["wall"], r[key]) for r in reps]
        out["ratios_" + key] = [p["ratio"] for p in per if p["ratio"] is not None]
        out["status_" + key] = sorted({p["status"] for p in per})
    return out


def _eq_cell(eq):
    if eq["status"] == "interpolated":
        return _f(eq["cycles"])
    if eq["status"] == "cycles_cannot":
        return f"Cycles cannot render in that time; 1 spp ({_f(eq['at'], 2)} s): {_f(eq['cycles'])}"
    return "beyond Cycles' ladder (not extrapolated)"


def _ratio_cell(eq, ratios):
    if eq["ratio"] is None:
        return "n/a"
    s = f"**{eq['ratio']:.2f}x**"
    if len(ratios) > 1:
        s += f" [{min(ratios):.2f}-{max(ratios):.2f}]"
    return s


def anim_compare(res):
    """Per animation mode and evaluated frame: RESTIR's error and frame time against Cycles'
    ladder rendered at that frame."""
    a = res["animation"]
    rows = []
    for m in a["modes"]:
        for f in a["evaluated"]:
            fe = a["frames_eval"][str(f)] if str(f) in a["frames_eval"] else a["frames_eval"][f]
            sc = m["scores"][str(f)] if str(f) in m["scores"] else m["scores"][f]
            t = m["per_frame"][f - 1]
            cyc = fe["cycles"]
            eq = {k: T.equal_time([c["wall"] for c in cyc], [c[k] for c in cyc], t, sc[k])
                  for k in ("relmse_surf", "relmse_all")}
            rows.append({"mode": m["label"], "frame": f, "t": t, "scores": sc, "eq": eq, "ref": fe["reference"]})
    return rows


METHOD = """\
## Method

- **Scenes**: built by script in bpy (`bench/scenes.py`), plus public .blend files read at run time from the
  directory given by `--scenes-dir` (or `RESTIR_BENCH_SCENES`); a missing file is reported below and its scene
  skipped. Each scene is measured in its own process (`bench/measure.py`).
- **Wall time** is what a user waits for after F12: `bpy.ops.render.render(write_still=True)` around export,
  every frame (warm-up + accumulated), read-back and the EXR write, for RESTIR (engine `RESTIR`, a quality
  preset applied with `restir.apply_preset`, the shipped render budget: `frames`, `warmup_frames`, pixel
  filter and jitter at their defaults) and for Cycles alike. Persistent data is off for both.
- **Cycles** is configured as the project's render tests do (`tests/harness/cycles.py`): CPU, direct light only
  (all bounce limits 0), light tree on, no denoising, no adaptive sampling, no clamping. It is rendered at real
  sample counts 1, 2, 4, ... spp, each a separate timed F12 with its own seed, until one render takes longer than
  every RESTIR render of the scene. Cycles' error at RESTIR's wall time is interpolated log-log between the two
  ladder renders that bracket it, never extrapolated: when RESTIR finishes before Cycles' 1-spp render, the table
  says "Cycles cannot render in that time" and compares with the 1-spp render at its own, longer time.
- **Reference**: a converged Cycles render (the spp in the scene table), made of two independent halves with
  the Emission and Environment passes. The **noise floor** is the relMSE the reference's own noise adds to every
  error measured against it, estimated from the two halves; every error below includes it, so errors near the
  floor are upper bounds and ratios between two such errors are pulled towards 1.
- **Metrics**: both images are scaled so that the reference's mean over surfaces is 1 and clipped at 32 (five
  stops above that mean: white on any display; otherwise the few pixels where a finite reference caught a lamp of
  1e5 times the surface mean less often than the image did decide the all-pixel error alone), then relMSE =
  mean((x - ref)^2 / (ref^2 + 0.01)) over RGB and pixels. *All pixels* counts every pixel. *Surfaces* are the
  pixels with no visible emitter: the reference's emission + environment passes are below 0.1 % of the pixel
  there and in the 8 neighbouring pixels (an emitter smaller than a pixel can be missed by every sample, and the
  pixel filter reaches into the neighbours); black pixels are not surfaces. *Mean ratio* = mean of the image /
  mean of the reference over surfaces (1 = the right brightness).
- **Repeats**: each preset's F12 is rendered 3 times with seeds 0, 1, 2; tables give the median and, in brackets,
  the minimum and maximum. The equal-time ratio in brackets is the range of the per-repeat ratios (each repeat
  against Cycles at that repeat's own time). Cycles' ladder and the reference are rendered once.
- **Curves**: besides the F12 (shipped `frames`), each preset is rendered once with 1, 2, 4, 8 and 32 accumulated
  frames; the plots put these and Cycles' ladder on the same axes.
- **Animation**: `bench.scenes.animate` keyframes the camera (a sideways dolly of 0.5 % of its distance to the
  scene centre per frame, turning 0.25 degrees per frame) and every light-carrying object (lights and emissive
  meshes drift by 0.2 % of that distance per frame), the same rule for every scene. RESTIR renders the animation
  with `bpy.ops.render.render(animation=True)` (one ReSTIR session across frames, Medium preset), once with the
  shipped budget per frame and once with one ReSTIR frame per output frame. The time of a frame is the wall time
  between two consecutive frame writes. At the evaluated frames, Cycles renders its own ladder at that frame and a
  converged reference (half the still's spp); the comparison is at the same time per frame.
- **Memory**: the resident set size growth of a fresh process (`bench/memory.py`) when the core builds the park
  at two emitter counts (bytes per emitter: mesh, BVH and light tables) and when a ReSTIR session renders one
  frame at two resolutions (bytes per pixel: reservoirs, G-buffer, film).
- **Not measured**: a ray floor (the Embree cost of the same rays). The old floor timed single rays where the
  renderer traces 8-ray packets, so it is not used for any claim here.
- The machine is shared; the load average at the start of each scene is in the scene table. Compare within this
  run, not across runs.
"""


def benchmarks_md(run):
    L = ["# Benchmarks", "",
         "> **Generated by `make bench` (`bench/run.py`) - do not edit by hand.** Every number below was measured in "
         "the run described here; nothing is carried over from earlier runs.", ""]
    if run["quick"]:
        L += ["> **SMOKE RUN (`--quick`)**: tiny images, tiny sample counts and a noisy reference. These numbers "
              "test the benchmark code; they support no claim about RESTIR or Cycles.", ""]
    L += [f"Run {run['started']}, {run['seconds'] / 60:.1f} min, on {run['host']} ({run['cores']} cores), load "
          f"average {run['load_start']:.1f} at the start and {run['load_end']:.1f} at the end. Command: "
          f"`{run['command']}`.", ""]
    for a in run["absent"]:
        L.append(f"- Scene `{a['scene']}` skipped: the public file `{a['file']}` was not found in the scenes directory.")
    for fl in run["failed"]:
        L.append(f"- Scene `{fl['scene']}` FAILED (exit code {fl['rc']}); last output: `{' | '.join(fl['tail'][-3:])}`")
    if run["absent"] or run["failed"]:
        L.append("")
    L.append(METHOD)
    scenes = run["scenes"]
    L += ["## Scenes", "",
          "| scene | what | image | emitters (RESTIR export) | reference | noise floor (all / surfaces) | "
          "surface pixels | load |", "|---|---|---|---|---|---|---|---|"]
    for r in scenes:
        c = r.get("restir_counts", {})
        ref = r["reference"]
        L.append(f"| {r['title']} | {r['what']} | {r['width']}x{r['height']} | {c.get('lights', 0):,} "
                 f"({c.get('emissive_triangles', 0):,} emissive triangles), {c.get('triangles', 0):,} triangles | "
                 f"Cycles {ref['spp']} spp, {ref['seconds']:.0f} s | {_f(ref['floor_all'], 4)} / "
                 f"{_f(ref['floor_surf'], 4)} | {100 * ref['surface_fraction']:.0f} % | {r['load_start']:.1f} |")
    L += ["", "## F12 stills at equal wall time", "",
          "relMSE against the converged reference; *Cycles* = Cycles' error at RESTIR's median wall time; ratio = "
          "Cycles / RESTIR (above 1: RESTIR is better). Brackets: min-max of the 3 repeats.", "",
          "| scene | preset | wall s | relMSE surfaces | Cycles | ratio | relMSE all pixels | Cycles | ratio | "
          "mean ratio, surfaces |", "|---|---|---|---|---|---|---|---|---|---|"]
    stats = {}
    for r in scenes:
        for p in PRESETS:
            s = f12(r, p)
            stats[(r["scene"], p)] = s
            L.append(f"| {r['title']} | {p.title()} | {_spread(s['wall'], 2)} | {_spread(s['relmse_surf'], 4)} | "
                     f"{_eq_cell(s['eq_relmse_surf'])} | {_ratio_cell(s['eq_relmse_surf'], s['ratios_relmse_surf'])} | "
                     f"{_spread(s['relmse_all'], 4)} | {_eq_cell(s['eq_relmse_all'])} | "
                     f"{_ratio_cell(s['eq_relmse_all'], s['ratios_relmse_all'])} | {_spread(s['mean_surf'], 3)} |")
    # Cycles' own brightness check: its ladder against its reference.
    L += ["", "Cycles' ladder, for reading the table (wall s / relMSE surfaces / relMSE all / mean ratio "
          "surfaces):", ""]
    for r in scenes:
        L.append(f"- {r['title']}: " + "; ".join(
            f"{c['spp']} spp {c['wall']:.2f} s / {_f(c['relmse_surf'], 4)} / {_f(c['relmse_all'], 4)} / "
            f"{c['mean_surf']:.3f}" for c in r["cycles"]))
    L += ["", "## Goals of issue 8 (reported, not asserted)", "",
          f"On every scene with {MANY:,} or more emitters, the default preset (Medium) should have at least "
          f"{GOAL_SURF:g}x lower relMSE than Cycles at equal wall time on surfaces, {GOAL_ALL:g}x over all pixels, and "
          f"a mean within {100 * GOAL_MEAN:g} % of Cycles'; in animations, {GOAL_ANIM:g}x at equal time per frame.", "",
          "| scene | emitters | surfaces (goal 5x) | all pixels (goal 2x) | mean ratio (goal 0.98-1.02) |",
          "|---|---|---|---|---|"]
    met = {"surf": 0, "all": 0, "mean": 0, "n": 0}
    for r in scenes:
        if emitters(r) < MANY:
            continue
        s = stats[(r["scene"], "MEDIUM")]
        rs, ra = s["eq_relmse_surf"]["ratio"], s["eq_relmse_all"]["ratio"]
        m = float(np.median(s["mean_surf"]))
        ok_s, ok_a, ok_m = rs is not None and rs >= GOAL_SURF, ra is not None and ra >= GOAL_ALL, abs(m - 1) <= GOAL_MEAN
        met["n"] += 1
        met["surf"] += ok_s
        met["all"] += ok_a
        met["mean"] += ok_m
        L.append(f"| {r['title']} | {emitters(r):,} | {_x(rs)} {'met' if ok_s else 'NOT met'} | "
                 f"{_x(ra)} {'met' if ok_a else 'NOT met'} | {m:.3f} {'met' if ok_m else 'NOT met'} |")
    L += ["", f"Met on {met['surf']}/{met['n']} scenes (surfaces), {met['all']}/{met['n']} (all pixels), "
          f"{met['mean']}/{met['n']} (mean).", ""]
    L += ["## Error against time", "",
          "Per scene: relMSE against wall time, surfaces (left) and all pixels (right), log-log. Black: Cycles at 1, "
          "2, 4, ... spp; colours: each preset with 1, 2, 4, 8, the shipped 16 and 32 frames; the dot with bars is "
          "the F12 (median, min-max of 3 repeats); dashed grey: the reference's noise floor.", ""]
    for r in scenes:
        L += [f"### {r['title']}", "", f"![{r['title']}](bench/{r['scene']}.png)", ""]
    L += ["## Animation", "",
          "Camera and lights move every frame. Frame time = wall time between two frame writes of "
          "`render(animation=True)` (export + frames + write); errors at the evaluated frames against that frame's "
          "converged Cycles render; Cycles at the same time per frame from its ladder at that frame.", "",
          "| scene | RESTIR (Medium) | frame | s per frame (all frames) | relMSE surfaces | Cycles | ratio | "
          "relMSE all | Cycles | ratio | mean ratio surfaces | ref. floor surfaces |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    anim = {}
    for r in scenes:
        rows = anim_compare(r)
        anim[r["scene"]] = rows
        per = {m["label"]: m["per_frame"] for m in r["animation"]["modes"]}
        for row in rows:
            sc, eq = row["scores"], row["eq"]
            L.append(f"| {r['title']} | {row['mode']} | {row['frame']} | {row['t']:.2f} "
                     f"({' / '.join(f'{x:.2f}' for x in per[row['mode']])}) | {_f(sc['relmse_surf'], 4)} | "
                     f"{_eq_cell(eq['relmse_surf'])} | {_ratio_cell(eq['relmse_surf'], [])} | "
                     f"{_f(sc['relmse_all'], 4)} | {_eq_cell(eq['relmse_all'])} | {_ratio_cell(eq['relmse_all'], [])} | "
                     f"{sc['mean_surf']:.3f} | {_f(row['ref']['floor_surf'], 4)} |")
    L += ["", "The first frame includes the session's warm-up frames and so costs more; a single animation "
          "render per mode (no repeats).", ""]
    L += ["## Memory", ""]
    mem = run.get("memory")
    if mem:
        L += [f"- **{mem['bytes_per_emitter']:.0f} bytes per emitter** (park, native scene with BVH and light tables: "
              + ", ".join(f"{n:,} emitters +{b / 2 ** 20:.1f} MiB" for n, b in mem["emitters"]) + ").",
              f"- **{mem['bytes_per_pixel']:.0f} bytes per pixel** (ReSTIR session after one frame: "
              + ", ".join(f"{n:,} px +{b / 2 ** 20:.1f} MiB" for n, b in mem["pixels"]) + ").",
              "- Peak resident set of each scene's whole measurement process (Blender + both renderers): "
              + ", ".join(f"{r['title']} {r['peak_rss_mb']:.0f} MiB" for r in scenes) + "."]
    else:
        L.append("- The memory measurement failed in this run.")
    L += ["", "## Where RESTIR loses", ""]
    L += where_restir_loses(scenes, stats, anim) or ["- Nowhere in this run's tables."]
    L.append("")
    return "\n".join(L) + "\n"


def where_restir_loses(scenes, stats, anim):
    out = []
    for r in scenes:
        for p in PRESETS:
            s = stats[(r["scene"], p)]
            for key, what in (("relmse_surf", "surfaces"), ("relmse_all", "all pixels")):
                eq = s["eq_" + key]
                if eq["ratio"] is not None and eq["ratio"] < 1.0:
                    note = " (against Cycles' 1-spp render, which takes longer)" if eq["status"] == "cycles_cannot" else ""
                    out.append(f"- {r['title']}, {p.title()}: Cycles has {1 / eq['ratio']:.2f}x lower relMSE on {what} "
                               f"at equal wall time{note}.")
                elif eq["ratio"] is None:
                    out.append(f"- {r['title']}, {p.title()}: RESTIR took longer than every Cycles render, so there is "
                               f"no equal-time number on {what}.")
            m = float(np.median(s["mean_surf"]))
            if abs(m - 1) > GOAL_MEAN:
                out.append(f"- {r['title']}, {p.title()}: the image is {100 * abs(m - 1):.1f} % "
                           f"{'too dark' if m < 1 else 'too bright'} on surfaces (mean ratio {m:.3f}).")
        for row in anim.get(r["scene"], []):
            eq = row["eq"]["relmse_surf"]
            if eq["ratio"] is not None and eq["ratio"] < GOAL_ANIM:
                out.append(f"- {r['title']}, animation ({row['mode']}), frame {row['frame']}: {eq['ratio']:.2f}x "
                           f"Cycles on surfaces at equal time per frame, short of the {GOAL_ANIM:g}x goal.")
    return out


def settings_section(run, res):
    rows = res["settings"]
    base = [r for r in rows if r["kind"] == "baseline"]
    b_wall = float(np.median([r["wall"] for r in base]))
    b_err = float(np.median([r["relmse_surf"] for r in base]))
    px = res["width"] * res["height"]
    med = f12(res, "MEDIUM")
    L = [f"Measured by `make bench` (`bench/run.py`, rows defined in `bench/settings_effect.py`) on {run['started']}"
         + (" - **SMOKE RUN (`--quick`), no claims**" if run["quick"] else "") +
         f": {res['title']}, {res['width']}x{res['height']}. Every row is one full F12 (export, warm-up, the shipped "
         "16 frames, write; wall time) with one setting changed from the defaults (= the Medium preset), seed 0, "
         "scored like docs/benchmarks.md against the converged Cycles reference: relMSE on surfaces and over all "
         f"pixels, and the mean ratio on surfaces (reference noise floor on surfaces {_f(res['reference']['floor_surf'], 4)}). "
         f"The unchanged defaults were rendered {len(base)} times (start, middle and end of the table): wall "
         f"{_spread([r['wall'] for r in base], 2)} s, relMSE surfaces {_spread([r['relmse_surf'] for r in base], 4)}; "
         f"the Medium preset row of docs/benchmarks.md (same settings, seeds 0-2) measured wall "
         f"{_spread(med['wall'], 2)} s, relMSE surfaces {_spread(med['relmse_surf'], 4)}. 'vs default' divides by "
         "the baseline medians. The machine is shared: compare within this table.", "",
         "| setting | wall s | vs default | rays/px (all frames) | relMSE surfaces | vs default | relMSE all | "
         "mean ratio surfaces |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        rays = f"{r['rays'] / px:.1f}" if r["rays"] else "n/a"
        label = r["label"] if r["kind"] != "baseline" else "**(defaults = Medium)**"
        L.append(f"| {label} | {r['wall']:.2f} | {r['wall'] / b_wall:.2f}x | {rays} | {_f(r['relmse_surf'], 4)} | "
                 f"{r['relmse_surf'] / b_err:.2f}x | {_f(r['relmse_all'], 4)} | {r['mean_surf']:.3f} |")
    a = res["animation"]
    mov = a.get("moving_rows", [])
    if mov:
        L += ["", f"**Moving lights** (`temporal.light_change_sensitivity`, `temporal.changed_light_history_length` act "
              f"only when lights change): the scene's animation ({a['frames']} frames, camera and lights moving every "
              "frame, one ReSTIR frame per output frame, Medium), relMSE at the evaluated frames against their "
              "converged Cycles references.", "",
              "| variant | s per frame | " + " | ".join(f"relMSE surfaces, frame {f}" for f in a["evaluated"]) +
              " | mean ratio surfaces |", "|---|---|" + "---|" * len(a["evaluated"]) + "---|"]
        for m in mov:
            sc = [m["scores"].get(str(f), m["scores"].get(f)) for f in a["evaluated"]]
            L.append(f"| {m['label']} | {np.median(m['per_frame'][1:] or m['per_frame']):.2f} | "
                     + " | ".join(_f(x["relmse_surf"], 4) for x in sc) +
                     f" | {np.mean([x['mean_surf'] for x in sc]):.3f} |")
    L += ["", "**Not varied here**, and why: " + "; ".join(f"`{p}`: {why}" for p, why in settings_effect.NOT_VARIED) + "."]
    return "\n".join(L)


# ---- docs/viewport.md ------------------------------------------------------------------------

VIEWPORT_FPS, VIEWPORT_FPS_SCALED, VIEWPORT_EDIT_MS = 10.0, 20.0, 100.0


def viewport_section(run, vpres):
    """The generated part of docs/viewport.md (bench/viewport_bench.py's figures)."""
    o_old, o_full, o_sc = vpres["orbit_rebuild"], vpres["orbit_full_res"], vpres["orbit_scaled"]

    def orbit_row(label, o):
        return (f"| {label} | {o['median_ms']:.0f} [{o['p10_ms']:.0f}-{o['p90_ms']:.0f}] | {o['fps']:.1f} | "
                f"{o['scale_median']:g} | {o['scene_builds']} |")

    L = [f"Measured by `make bench` (`bench/viewport_bench.py`) on {run['started']}"
         + (" - **SMOKE RUN (`--quick`), no claims**" if run["quick"] else "") +
         f", {vpres['cores']} cores, load average {vpres['load_start']:.1f} at the start and "
         f"{vpres['load_end']:.1f} at the end: the park with {vpres['emitters']:,} emissive triangles, 300 boxes and a "
         f"point light, a {vpres['width']}x{vpres['height']} viewport, the shipped settings, headless (the GPU upload "
         "is left out). A step is one redraw that waits for its frame: the view change, applying it, one frame. "
         "Times are medians with the 10th-90th percentile of the steps.", "",
         "**Camera orbit** (1 degree per step):", "",
         "| path | ms per step | fps | resolution scale | Scene builds |", "|---|---|---|---|---|",
         orbit_row("before: a new native Scene per step (the camera in the Scene)", o_old),
         orbit_row("session camera, full resolution", o_full),
         orbit_row("session camera, resolution scaling (view_draw)", o_sc), "",
         "**Edits** (from the property change to the first finished frame: depsgraph sync, a new Scene that reuses "
         "every unchanged mesh's BVH, the frame):", "",
         "| edit | resolution | ms | sync ms | Scene build ms | frame ms | of which light tables | meshes reused |",
         "|---|---|---|---|---|---|---|---|"]
    for key, label in (("edits_full_res", "full"), ("edits_scaled", "scaled")):
        for name, e in vpres[key].items():
            L.append(f"| {name} | {label} (scale {e['scale']}) | {e['median_ms']:.0f} [{e['p10_ms']:.0f}-{e['p90_ms']:.0f}] | "
                     f"{e['sync_ms']:.1f} | {e['build_ms']:.1f} | {e['frame_ms']:.0f} | {e['tables_ms']:.0f} | "
                     f"{e['meshes_reused']:g} of 3 |")
    edit_worst = max(e["median_ms"] for e in vpres["edits_scaled"].values())
    L += ["", "Targets (issue: viewport without rebuilds), reported, never asserted:", "",
          f"- orbit at full resolution >= {VIEWPORT_FPS:g} fps: **{o_full['fps']:.1f} fps**, "
          + ("met" if o_full["fps"] >= VIEWPORT_FPS else "**not met**") + ";",
          f"- orbit with resolution scaling >= {VIEWPORT_FPS_SCALED:g} fps: **{o_sc['fps']:.1f} fps**, "
          + ("met" if o_sc["fps"] >= VIEWPORT_FPS_SCALED else "**not met**") + ";",
          f"- light edit to first updated frame < {VIEWPORT_EDIT_MS:g} ms (with scaling; worst of the three edits): "
          f"**{edit_worst:.0f} ms**, " + ("met" if edit_worst < VIEWPORT_EDIT_MS else "**not met**") + "."]
    return "\n".join(L)
