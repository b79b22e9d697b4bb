"""Renders the gallery (docs/gallery.md): a few scenes as RESTIR F12 (default Medium preset, shipped
render budget), Cycles direct light at the same wall time, and converged Cycles, as small PNGs in
docs/gallery/ with the times and errors it measured.

Renders and scores exactly as the benchmark does (bench/measure.py: F12 wall time around
bpy.ops.render.render(write_still=True), Cycles configured by tests/harness/cycles.configure_cycles,
the errors of bench/tools.py against a two-half converged reference); only the equal-time Cycles
image is a real render at an interpolated sample count instead of an interpolated error
(bench/gallery_page.equal_time_spp), because a picture has to be rendered.

Usage: .venv/bin/python bench/gallery.py [--scenes demo,fair,...] [--width 384] [--ref-spp 512]
       [--repeats 3] [--out-dir docs] [--page-only]
"""

import argparse
import json
import os
import platform
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "tools"))

import bpy  # noqa: E402

import restir_addon  # noqa: E402
from bench import gallery_page as G  # noqa: E402
from bench import measure as M  # noqa: E402
from bench import scenes as BS  # noqa: E402
from bench import tools as T  # noqa: E402
from restir_addon import operators  # noqa: E402

# name -> (title, one line, aspect height / width). Order = page order.
SCENES = {
    "demo": ("Demo scene (`make demo`)",
             "The bundled demo (`tools/demo_scene.py`): 4,000 small emissive triangles on 24 strings, 8 point "
             "lights, a spot and an area light over 60 stone, metal and glossy boxes on a ground plane; a dark "
             "blue world.", 9 / 16),
    "fair": ("Night fair (benchmark)", None, 9 / 16),
    "showroom": ("Showroom, glossy and metal (benchmark)", None, 9 / 16),
    "interior": ("Interior, 38 area and spot lights (benchmark)", None, 9 / 16),
    "tex_surfaces": ("Image textures (test scene)",
                     "`tests/scenes/textures.py` `tex_surfaces`: an sRGB checker ground through a Mapping node "
                     "(Closest), a ball with an sRGB gradient on Base Color and a packed Non-Color gradient on "
                     "Roughness, a metallic ball with Roughness and Metallic from two channels of one image, and a "
                     "box whose image file is missing (magenta, as in Cycles); lit by Blender lights.", 3 / 4),
    "world_env_map": ("HDRI world (test scene)",
                      "`tests/scenes/library.py` `world_env_map`: a world Environment Texture (a synthetic 64x32 "
                      "EXR HDRI with a small sun 300 times the sky, rotated 40 degrees by a Mapping node, "
                      "strength 1.5) lighting diffuse and glossy-metal objects, with the sky in view; no other "
                      "light.", 3 / 4),
}
DEMO_EMITTERS = 4000
# Equal-time Cycles render: accepted within this fraction of RESTIR's time, else rendered again.
EQUAL_TIME_SLACK = 0.2
EQUAL_TIME_TRIES = 3


def build(name, width):
    """Builds the scene in this session; returns (scene, description)."""
    title, what, aspect = SCENES[name]
    height = max(1, int(round(width * aspect)))
    if name == "demo":
        from demo_scene import build_demo_scene
        scene = build_demo_scene(n_emitters=DEMO_EMITTERS, width=width, height=height)
    elif name in BS.SYNTHETIC:
        bs = BS.build(name, width, height, "")
        scene, what = bs.scene, bs.what[0].upper() + bs.what[1:] + "."
    else:
        from tests.scenes import SCENES as TEST_SCENES
        scene = TEST_SCENES[name]()
        scene.render.resolution_x, scene.render.resolution_y = width, height
        scene.render.resolution_percentage = 100
    restir_addon.register()  # a factory reset keeps the classes; as bench/measure.py, to be sure
    scene.render.use_persistent_data = False
    return scene, what


def render_denoised(scene, seed):
    """RESTIR Medium F12 denoised the way the add-on offers it: the Denoise checkbox
    (scene.restir.use_denoising) where the add-on has it, else Sampling > Set Up Denoising."""
    scene.render.engine = "RESTIR"
    s = scene.restir
    operators.apply_preset(s, "MEDIUM")
    s.seed = seed
    M._passes(scene, False)
    checkbox = hasattr(s, "use_denoising")
    if checkbox:
        s.use_denoising = True
    else:
        operators.setup_denoising(scene, scene.view_layers[0])
    path = os.path.join(M.TMP, "restir_denoised.exr")
    M._output(scene, path)
    scene.render.use_compositing = True   # _output turns it off; the written still is the composite
    dt, img, _ = M._render_still(scene, path)
    scene.render.use_compositing = False
    if checkbox:
        s.use_denoising = False
    return dt, img, ("the Denoise checkbox" if checkbox else "Sampling › Set Up Denoising")


def measure_scene(name, args, out_dir, prog):
    scene, what = build(name, args.width)
    w, h = scene.render.resolution_x, scene.render.resolution_y
    prog(f"built {name} {w}x{h}")
    # RESTIR F12 with the shipped budget, as a user presses F12 (median wall time of the repeats).
    walls, img0 = [], None
    for rep in range(args.repeats):
        dt, img, st = M.render_restir(scene, "MEDIUM", seed=rep)
        walls.append(dt)
        img0 = img if img0 is None else img0
        frames = int(st.get("frames", 0))
        prog(f"RESTIR Medium repeat {rep + 1}", dt)
    t_restir = float(np.median(walls))
    # Cycles: 1, 2, 4, ... spp until one render takes longer than RESTIR, then the interpolated count.
    ladder, images, spp = [], {}, 1
    while spp <= args.ref_spp // 4:
        dt, img, _ = M.render_cycles(scene, spp, 1000 + spp)
        prog(f"Cycles {spp} spp", dt)
        ladder.append((spp, dt))
        images[spp] = (dt, img)
        if dt > t_restir:
            break
        spp *= 2
    spp_eq, status = G.equal_time_spp(ladder, t_restir)
    if spp_eq in images:
        c_wall, c_img = images[spp_eq]
    else:
        # The machine is shared: a render slowed by another job is not "the same time". Up to
        # EQUAL_TIME_TRIES renders (new seeds), keeping the one whose time is closest to RESTIR's.
        c_wall, c_img = None, None
        for k in range(EQUAL_TIME_TRIES):
            dt, img, _ = M.render_cycles(scene, spp_eq, 2000 + spp_eq + 7919 * k)
            prog(f"Cycles {spp_eq} spp (equal time, try {k + 1})", dt)
            if c_wall is None or abs(dt - t_restir) < abs(c_wall - t_restir):
                c_wall, c_img = dt, img
            if abs(dt - t_restir) <= EQUAL_TIME_SLACK * t_restir:
                break
    scorer, ref_info = M.reference(scene, args.ref_spp, 1, prog, name)
    denoised = None
    if name == "demo":
        d_wall, d_img, how = render_denoised(scene, seed=0)
        prog(f"RESTIR Medium denoised ({how})", d_wall)
        denoised = {"wall": d_wall, "how": how, **scorer(d_img)}
    counts = M._scene_counts(scene)
    scale = G.exposure_scale(scorer.ref, scorer.mask)
    imgs = {"restir": img0, "cycles": c_img, "reference": scorer.ref}
    if denoised is not None:
        imgs["denoised"] = d_img
    paths = {}
    for kind, img in imgs.items():
        fname = f"{name}_{kind}.png"
        T.write_png(os.path.join(out_dir, "gallery", fname), G.to_display(img, scale))
        paths[kind] = f"gallery/{fname}"
    # The core's light count: Blender lights, emissive triangles and the world light (a world that
    # is not black), as bench/report.py counts emitters.
    n_em = counts.get("lights", 0)
    row = {
        "name": name, "title": SCENES[name][0], "what": what, "images": paths,
        "resolution": f"{w}x{h} pixels",
        "counts": f"{counts.get('triangles', 0):,} triangles and {n_em:,} light source{'s' if n_em != 1 else ''} "
                  "in RESTIR's export "
                  f"({counts.get('emissive_triangles', 0):,} emissive triangles; the world counts as one "
                  "when it is not black)",
        "restir": {"wall": t_restir, "walls": walls, "frames": frames, **scorer(img0)},
        "cycles": {"spp": spp_eq, "wall": c_wall, "status": status, "ladder": ladder, **scorer(c_img)},
        "reference": {**ref_info},
        "denoised": denoised,
    }
    prog(f"{name}: RESTIR {t_restir:.2f} s relMSE {row['restir']['relmse_surf']:.4f}; Cycles {spp_eq} spp "
         f"{c_wall:.2f} s relMSE {row['cycles']['relmse_surf']:.4f}")
    return row


def _git_commit():
    import subprocess
    try:
        out = subprocess.run(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, timeout=10)
        return out.stdout.strip() if out.returncode == 0 else ""
    except (OSError, subprocess.SubprocessError):
        return ""


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", default=",".join(SCENES))
    ap.add_argument("--width", type=int, default=384)
    ap.add_argument("--ref-spp", type=int, default=512)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--out-dir", default=os.path.join(ROOT, "docs"))
    ap.add_argument("--commit", default="", help="the commit rendered, for the page (default: git HEAD of "
                    "this checkout, if it is one)")
    ap.add_argument("--page-only", action="store_true", help="rewrite gallery.md from gallery/results.json "
                    "without rendering")
    args = ap.parse_args()
    if args.page_only:
        with open(os.path.join(args.out_dir, "gallery", "results.json")) as f:
            data = json.load(f)
        with open(os.path.join(args.out_dir, "gallery.md"), "w") as f:
            f.write(G.page(data["meta"], data["rows"]))
        print(f"[gallery] rewrote {args.out_dir}/gallery.md from results.json", flush=True)
        return
    names = [n for n in args.scenes.split(",") if n]
    unknown = [n for n in names if n not in SCENES]
    if unknown:
        sys.exit(f"unknown scenes {unknown}; known: {', '.join(SCENES)}")
    os.makedirs(os.path.join(args.out_dir, "gallery"), exist_ok=True)
    restir_addon.register()
    t0 = time.perf_counter()
    load0 = os.getloadavg()[0]
    rows = []
    for name in names:
        rows.append(measure_scene(name, args, args.out_dir, M.Progress(name)))
    from restir_addon import properties
    props = properties.RestirRenderSettings.bl_rna.properties
    meta = {"date": time.strftime("%Y-%m-%d %H:%M"), "minutes": (time.perf_counter() - t0) / 60.0,
            "host": platform.node(), "cores": os.cpu_count(), "load_start": load0,
            "load_end": os.getloadavg()[0], "ref_spp": args.ref_spp, "repeats": args.repeats,
            "frames": props["frames"].default, "warmup": props["warmup_frames"].default,
            "command": f"bench/gallery.py --scenes {','.join(names)} --width {args.width} --ref-spp "
                       f"{args.ref_spp} --repeats {args.repeats}",
            "commit": args.commit or _git_commit()}
    with open(os.path.join(args.out_dir, "gallery", "results.json"), "w") as f:
        json.dump({"meta": meta, "rows": rows}, f, indent=1)
    with open(os.path.join(args.out_dir, "gallery.md"), "w") as f:
        f.write(G.page(meta, rows))
    size = sum(os.path.getsize(os.path.join(args.out_dir, "gallery", p))
               for p in os.listdir(os.path.join(args.out_dir, "gallery")) if p.endswith(".png"))
    print(f"[gallery] wrote {args.out_dir}/gallery.md and {size / 1e6:.2f} MB of PNGs in "
          f"{meta['minutes']:.1f} min", flush=True)


if __name__ == "__main__":
    main()
