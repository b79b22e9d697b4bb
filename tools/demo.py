"""Renders the bundled demo scene with the RESTIR engine through bpy, writes out/demo.exr and
out/demo.png, and prints resolution, time, samples and rays per second.

Usage: .venv/bin/python tools/demo.py [--emitters N] [--samples S] [--width W --height H]
(`make demo` runs it with the defaults)."""

import argparse
import os
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "tools"))

import bpy  # noqa: E402

import restir_addon  # noqa: E402
from demo_scene import build_demo_scene  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--emitters", type=int, default=4000)
    ap.add_argument("--frames", type=int, default=16, help="ReSTIR frames averaged into the image")
    ap.add_argument("--mode", default="RESTIR", choices=("RESTIR", "RIS", "BRDF", "REFERENCE"))
    ap.add_argument("--samples", type=int, default=16, help="samples per pixel in REFERENCE mode")
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=360)
    ap.add_argument("--out", default=os.path.join(ROOT, "out"))
    args = ap.parse_args()

    restir_addon.register()
    scene = build_demo_scene(n_emitters=args.emitters, width=args.width, height=args.height)
    scene.render.engine = "RESTIR"
    if scene.render.engine != "RESTIR":
        sys.exit("RESTIR engine is not registered")
    scene.restir.render_mode = args.mode
    scene.restir.samples = args.samples
    scene.restir.frames = args.frames
    os.makedirs(args.out, exist_ok=True)

    t0 = time.perf_counter()
    scene.render.image_settings.file_format = "OPEN_EXR"
    scene.render.image_settings.color_depth = "32"
    scene.render.filepath = os.path.join(args.out, "demo.exr")
    bpy.ops.render.render(write_still=True)
    elapsed = time.perf_counter() - t0
    img = bpy.data.images["Render Result"]
    png = os.path.join(args.out, "demo.png")
    scene.render.image_settings.file_format = "PNG"
    scene.render.image_settings.color_depth = "8"
    img.save_render(png)

    stats = restir_addon.last_render_stats() if args.mode != "REFERENCE" else {}
    rays = int(stats.get("total_rays", 0))
    render_s = float(stats.get("seconds", 0.0)) or elapsed
    print(f"resolution   {args.width}x{args.height}")
    print(f"emitters     {args.emitters} emissive triangles + Blender lights")
    if args.mode == "REFERENCE":
        print(f"samples      {args.samples} per pixel (reference integrator)")
    else:
        frames = int(stats.get("frames", args.frames))
        print(f"samples      {frames} {args.mode} frames of 1 sample per pixel each, averaged "
              f"(+{scene.restir.warmup_frames} warm-up)")
    print(f"time         {elapsed:.2f} s total (export + render + write), {render_s:.2f} s rendering")
    if rays:
        print(f"rays         {rays} ({rays / render_s / 1e6:.2f} Mrays/s)")
    print(f"wrote        {scene.render.filepath} and {png}")


if __name__ == "__main__":
    main()
