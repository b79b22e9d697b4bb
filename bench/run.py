"""RESTIR against Cycles the way a user meets it (`make bench`): one run writes docs/benchmarks.md,
the plots docs/bench/*.png and the generated settings section of docs/settings.md.

Per scene (bench/scenes.py), in a child process (bench/measure.py): each preset's F12 wall time
(3 repeats) and error against a converged Cycles render, an error-against-time curve per preset,
Cycles at real sample counts on the same axes, an animation whose camera and lights move every
frame, and (on the park) the settings table. Plus memory per emitter and per pixel
(bench/memory.py) and the viewport's orbit frame rate and edit latency (bench/viewport_bench.py,
the generated section of docs/viewport.md). Targets are reported, never asserted.

Usage: .venv/bin/python bench/run.py [--quick] [--scenes park,fair,...] [--scenes-dir DIR] [--viewport-only]
                                     [--from-json]
  --scenes-dir (or $RESTIR_BENCH_SCENES): the public .blend files (bench/__init__.py names them;
  docs/benchmarks.md gives their sources and licences); default build/public_scenes/ in the
  repository (not committed: download the files there, or link the directory). Missing files are
  reported and their scenes skipped.
  --quick: tiny images and sample counts (a smoke run of a few minutes); writes to
  build/bench_quick/ unless --out-dir is given.
  --from-json: measures nothing; rewrites the docs from the last run's build/bench_json/run.json
  (the report's text or layout changed, the figures did not).
"""

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

from bench import plots, report  # noqa: E402
from bench import ORDER, PUBLIC_FILES  # noqa: E402

# (image width, converged-reference spp) per scene. Chosen so the whole run fits ~45 min on 2
# cores: Cycles is the slow part (10k point lights cost it ~20x more per sample than the park).
FULL = {"park": (240, 1024), "fair": (240, 1024), "showroom": (240, 1024), "interior": (240, 1024),
        "lanterns": (112, 256), "city": (160, 512), "cornell": (192, 1024)}
QUICK = {k: (64, 32) for k in FULL}
SETTINGS_SCENE = "park"


def loadavg():
    try:
        return os.getloadavg()[0]
    except OSError:
        return float("nan")


def run_child(cmd):
    """Runs cmd, streaming its progress lines; returns (rc, last lines of output)."""
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1)
    tail = []
    for line in proc.stdout:
        # Blender's own log lines ("Saved: ...", frame counters) are noise here.
        if line.startswith("[") or "Error" in line or "Traceback" in line or tail and tail[-1].startswith("Traceback"):
            print(line, end="", flush=True)
        tail = (tail + [line.rstrip()])[-30:]
    return proc.wait(), tail


def run_viewport(work, quick):
    """bench/viewport_bench.py in a child process: its figures, or None if it failed."""
    print("[viewport] orbit and edits", flush=True)
    out = os.path.join(work, "viewport.json")
    if os.path.exists(out):
        os.remove(out)
    proc = subprocess.run([sys.executable, os.path.join(ROOT, "bench", "viewport_bench.py"), "--json", out]
                          + (["--quick"] if quick else []), capture_output=True, text=True)
    if proc.returncode != 0 or not os.path.exists(out):
        print(f"[viewport] FAILED (rc {proc.returncode}): {proc.stderr[-2000:]}", flush=True)
        return None
    print("\n".join(line for line in proc.stdout.splitlines() if not line.startswith("{")), flush=True)
    with open(out) as f:
        return json.load(f)


def write_section(out_dir, name, tag, section):
    """Replaces the generated section of docs/<name> (between its BEGIN/END <tag> markers) in
    out_dir; quick runs start from the shipped doc and write a copy next to their benchmarks.md."""
    doc = os.path.join(out_dir, name)
    with open(doc if os.path.exists(doc) else os.path.join(ROOT, "docs", name)) as f:
        base = f.read()
    begin, end = f"<!-- BEGIN {tag} -->", f"<!-- END {tag} -->"
    if begin not in base:
        raise RuntimeError(f"docs/{name} has no {begin} marker")
    new = re.sub(re.escape(begin) + ".*?" + re.escape(end), lambda m: begin + "\n" + section + "\n" + end,
                 base, flags=re.S)
    with open(doc, "w") as f:
        f.write(new)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--scenes", default=",".join(ORDER))
    ap.add_argument("--scenes-dir", default=os.environ.get("RESTIR_BENCH_SCENES",
                                                          os.path.join(ROOT, "build", "public_scenes")))
    ap.add_argument("--out-dir", default=None, help="where benchmarks.md, bench/*.png and settings.md go")
    ap.add_argument("--from-json", action="store_true",
                    help="no measurement: rewrite the docs from the last run's figures (run.json), after a "
                         "change to the report")
    ap.add_argument("--viewport-only", action="store_true",
                    help="only bench/viewport_bench.py and the generated section of docs/viewport.md")
    args = ap.parse_args()
    out_dir = args.out_dir or (os.path.join(ROOT, "build", "bench_quick") if args.quick else os.path.join(ROOT, "docs"))
    work = os.path.join(ROOT, "build", "bench_quick_json" if args.quick else "bench_json")
    os.makedirs(os.path.join(out_dir, "bench"), exist_ok=True)
    os.makedirs(work, exist_ok=True)
    cfg = QUICK if args.quick else FULL
    names = [n for n in args.scenes.split(",") if n]
    unknown = [n for n in names if n not in cfg]
    if unknown:
        sys.exit(f"unknown scenes {unknown}; known: {ORDER}")
    run = {"started": time.strftime("%Y-%m-%d %H:%M"), "quick": args.quick, "host": platform.node(),
           "cores": os.cpu_count(), "load_start": loadavg(), "scenes": [], "absent": [], "failed": [],
           "command": "make bench" if not args.quick else ".venv/bin/python bench/run.py --quick"}
    t0 = time.perf_counter()
    if args.from_json:
        with open(os.path.join(work, "run.json")) as f:
            write_docs(json.load(f), out_dir)
        return
    if args.viewport_only:
        run["viewport"] = run_viewport(work, args.quick)
        if run["viewport"] is not None:
            write_section(out_dir, "viewport.md", "bench/viewport_bench.py",
                          report.viewport_section(run, run["viewport"]))
        return
    for name in names:
        if name in PUBLIC_FILES and not os.path.exists(os.path.join(args.scenes_dir, PUBLIC_FILES[name])):
            print(f"[{name}] public file {PUBLIC_FILES[name]} not found in {args.scenes_dir}: skipped", flush=True)
            run["absent"].append({"scene": name, "file": PUBLIC_FILES[name]})
            continue
        width, spp = cfg[name]
        out = os.path.join(work, f"{name}.json")
        if os.path.exists(out):
            os.remove(out)
        cmd = [sys.executable, os.path.join(ROOT, "bench", "measure.py"), "--scene", name, "--width", str(width),
               "--ref-spp", str(spp), "--out", out, "--scenes-dir", args.scenes_dir]
        if args.quick:
            cmd.append("--quick")
        if name == SETTINGS_SCENE:
            cmd.append("--settings")
        load = loadavg()
        rc, tail = run_child(cmd)
        if rc != 0 or not os.path.exists(out):
            print(f"[{name}] FAILED (rc {rc})", flush=True)
            run["failed"].append({"scene": name, "rc": rc, "tail": tail[-8:]})
            continue
        with open(out) as f:
            res = json.load(f)
        res["load_start"] = load
        run["scenes"].append(res)
    print("[memory] measuring", flush=True)
    mem = subprocess.run([sys.executable, os.path.join(ROOT, "bench", "memory.py")] + (["--quick"] if args.quick else []),
                         capture_output=True, text=True)
    run["memory"] = json.loads(mem.stdout.strip().splitlines()[-1]) if mem.returncode == 0 else None
    run["viewport"] = run_viewport(work, args.quick)
    run["seconds"] = time.perf_counter() - t0
    run["load_end"] = loadavg()
    with open(os.path.join(work, "run.json"), "w") as f:
        json.dump(run, f, indent=1)
    write_docs(run, out_dir)


def write_docs(run, out_dir):
    """benchmarks.md, the plots and the generated sections of settings.md and viewport.md from
    one run's figures."""
    for res in run["scenes"]:
        plots.scene_plot(res, os.path.join(out_dir, "bench", f"{res['scene']}.png"))
    text = report.benchmarks_md(run)
    with open(os.path.join(out_dir, "benchmarks.md"), "w") as f:
        f.write(text)
    park = next((r for r in run["scenes"] if r["scene"] == SETTINGS_SCENE and "settings" in r), None)
    if park is not None:
        section = report.settings_section(run, park)
        write_section(out_dir, "settings.md", "bench/settings_effect.py", section)
    if run["viewport"] is not None:
        write_section(out_dir, "viewport.md", "bench/viewport_bench.py", report.viewport_section(run, run["viewport"]))
    print(f"wrote {out_dir}/benchmarks.md and {len(run['scenes'])} plots in {run['seconds']:.0f} s", flush=True)


if __name__ == "__main__":
    main()
