"""Viewport responsiveness over 100k emitters at 480x270 (`make bench` -> docs/viewport.md).

Headless, with the add-on's real ViewportSession: everything view_draw / view_update do except the
GPU upload (no display here). The scene is the park with 100,000 emissive triangles, 300 boxes and
one point light. Measured in one run, side by side:

1. Camera orbit: the view turns 1 degree per step around the scene centre. A step is what a
   redraw during navigation costs the user: set_region_view (the resolution choice), applying the
   change, one frame. Four ways: the old path (a full native Scene rebuild per step: copy and
   BVH, the camera inside the Scene, the scene's settings), the session camera at full
   resolution with the scene's settings (Navigation = Scene Settings) and with the shipped
   Navigation = Fast, and the session camera with the resolution scaling of view_draw.
2. Edits: a light's energy, a light move and an object move, each from the property change to
   the first finished frame (depsgraph sync + new Scene reusing the unchanged meshes' BVHs +
   frame), at full resolution and with the scaling.

Usage: .venv/bin/python bench/viewport_bench.py [--steps 40] [--quick] [--json OUT]
Prints a table; with --json writes the figures for bench/run.py.
"""

import argparse
import json
import math
import os
import statistics
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)

import numpy as np  # noqa: E402

import bpy  # noqa: E402
import restir_addon  # noqa: E402
from restir_addon import native  # noqa: E402
from restir_addon import viewport as vp  # noqa: E402
from bench.scene import build_arrays, to_bpy  # noqa: E402

WIDTH, HEIGHT = 480, 270
EMITTERS = 100_000


def build(n_emitters):
    to_bpy(build_arrays(n_emitters), WIDTH, HEIGHT)
    sc = bpy.context.scene
    sc.render.engine = "RESTIR"
    ld = bpy.data.lights.new("Key", "POINT")
    ld.energy = 2000.0
    ld.shadow_soft_size = 0.25
    ob = bpy.data.objects.new("Key", ld)
    ob.location = (0.0, 10.0, 6.0)
    sc.collection.objects.link(ob)
    return sc


def orbit_view(base, step, deg=1.0):
    """base turned step * deg degrees about the vertical axis through a point 30 m ahead."""
    m = np.array(base.world_from_camera, dtype=np.float64).reshape(4, 4)
    pivot = m[:3, 3] - 30.0 * m[:3, 2]
    pivot[2] = 0.0
    a = math.radians(step * deg)
    r = np.array([[math.cos(a), -math.sin(a), 0.0], [math.sin(a), math.cos(a), 0.0], [0.0, 0.0, 1.0]])
    out = np.eye(4)
    out[:3, :3] = r @ m[:3, :3]
    out[:3, 3] = r @ (m[:3, 3] - pivot) + pivot
    return vp.ViewParams(world_from_camera=tuple(float(x) for x in out.ravel()), perspective=base.perspective,
                         half_width=base.half_width, half_height=base.half_height, shift_x=base.shift_x,
                         shift_y=base.shift_y, clip_start=base.clip_start, clip_end=base.clip_end,
                         width=base.width, height=base.height)


class Viewport:
    """A ViewportSession driven as view_update / view_draw drive it."""

    def __init__(self, rec, scaling):
        self.rec = rec
        self.scaling = scaling
        self.vs = vp.ViewportSession()
        dg = bpy.context.evaluated_depsgraph_get()
        cam = bpy.context.scene.camera
        self.base = vp.view_from_camera_object(cam, WIDTH, HEIGHT, dg)
        self.vs.update(dg, None, rec.take())
        self.draw(self.base)

    def draw(self, view):
        """One redraw that waits for its frame (the step a user sees)."""
        if self.scaling:
            self.vs.set_region_view(view, 1)
        else:
            self.vs.set_view(view)
        return self.vs.render_frame()

    def sync(self):
        dg = bpy.context.evaluated_depsgraph_get()
        return self.vs.update(dg, None, self.rec.take())


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return 1e3 * (time.perf_counter() - t0), out


def summary(ms):
    ms = sorted(ms)
    return {"median_ms": statistics.median(ms), "p10_ms": ms[len(ms) // 10], "p90_ms": ms[(9 * len(ms)) // 10],
            "fps": 1e3 / statistics.median(ms), "n": len(ms)}


def orbit(rec, steps, scaling=False, rebuild=False, navigation=None):
    """navigation: scene.restir.viewport_navigation for this orbit (None: the shipped default)."""
    s = bpy.context.scene.restir
    shipped = s.viewport_navigation
    if navigation is not None:
        s.viewport_navigation = navigation
    try:
        return _orbit(rec, steps, scaling, rebuild)
    finally:
        s.viewport_navigation = shipped


def _orbit(rec, steps, scaling, rebuild):
    v = Viewport(rec, scaling)
    for _ in range(3):  # warm: the first frames allocate and time the pixel cost
        v.draw(v.base)
    ms, scales, builds = [], [], []
    for i in range(1, steps + 1):
        view = orbit_view(v.base, i)
        if rebuild:
            # The old path: the camera lives in the Scene, so every step builds a new one from the
            # cached export data (copies, validation, every BVH) and sets it.
            def step():
                v.vs.set_view(view)
                v.vs._pending_scene = True
                v.vs._assets = native.SceneAssets()
                return v.draw(view)
        else:
            def step():
                return v.draw(view)
        t, _ = timed(step)
        ms.append(t)
        scales.append(v.vs.scale)
        builds.append(v.vs.counters["scene_builds"])
    out = summary(ms)
    out["scale_median"] = statistics.median(scales)
    out["scene_builds"] = builds[-1] - builds[0] + (1 if rebuild else 0)
    v.vs.free()
    return out


def edits(rec, n, scaling=False):
    """Edit -> first finished frame, for three kinds of edit."""
    v = Viewport(rec, scaling)
    for _ in range(3):
        v.draw(v.base)
    key = bpy.data.objects["Key"]
    boxes = bpy.data.objects["boxes"]
    # Every edit sets a value never used before (the calls share one bpy scene).
    kinds = {
        "light energy": lambda i: setattr(key.data, "energy", key.data.energy * 1.05),
        "light move": lambda i: setattr(key, "location", (key.location.x + 0.2, 10.0, 6.0)),
        "object move": lambda i: setattr(boxes, "location", (boxes.location.x + 0.05, 0.0, 0.0)),
    }
    out = {}
    for name, edit in kinds.items():
        ms, reused, frame_ms, build_ms, sync_ms, tables_ms = [], [], [], [], [], []
        for i in range(1, n + 1):
            r0 = v.vs._assets.meshes_reused
            t0 = time.perf_counter()
            edit(i)
            changed = v.sync()
            stats = v.draw(v.base)
            ms.append(1e3 * (time.perf_counter() - t0))
            assert changed, name
            reused.append(v.vs._assets.meshes_reused - r0)
            frame_ms.append(stats["ms_total"])
            tables_ms.append(stats["ms_tables"] + stats["ms_light_changes"])
            build_ms.append(v.vs.timings["ms_build"])
            sync_ms.append(v.vs.timings["ms_sync"])
            for _ in range(2):  # let it accumulate a little between edits, as a user would
                v.draw(v.base)
        s = summary(ms)
        s.update(meshes_reused=statistics.median(reused), frame_ms=statistics.median(frame_ms),
                 build_ms=statistics.median(build_ms), sync_ms=statistics.median(sync_ms),
                 tables_ms=statistics.median(tables_ms),
                 scale=v.vs.scale)
        out[name] = s
    v.vs.free()
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--edits", type=int, default=8)
    ap.add_argument("--emitters", type=int, default=EMITTERS)
    ap.add_argument("--quick", action="store_true", help="10k emitters, 8 steps (smoke run)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    if args.quick:
        args.steps, args.edits, args.emitters = 8, 2, 10_000
    restir_addon.register()
    build(args.emitters)
    res = {"width": WIDTH, "height": HEIGHT, "emitters": args.emitters, "cores": os.cpu_count(),
           "load_start": os.getloadavg()[0]}
    with vp.UpdateRecorder() as rec:
        # The old path as it was: every pass with the scene's settings.
        res["orbit_rebuild"] = orbit(rec, max(4, args.steps // 4), rebuild=True, navigation="SCENE")
        res["orbit_full_res_scene_settings"] = orbit(rec, args.steps, navigation="SCENE")
        res["orbit_full_res"] = orbit(rec, args.steps)
        res["orbit_scaled"] = orbit(rec, args.steps, scaling=True)
        res["edits_full_res"] = edits(rec, args.edits)
        res["edits_scaled"] = edits(rec, args.edits, scaling=True)
    res["load_end"] = os.getloadavg()[0]
    for k in ("orbit_rebuild", "orbit_full_res_scene_settings", "orbit_full_res", "orbit_scaled"):
        o = res[k]
        print(f"{k:16s} median {o['median_ms']:7.1f} ms ({o['p10_ms']:.1f}-{o['p90_ms']:.1f})  "
              f"{o['fps']:5.1f} fps  scale {o['scale_median']}  scene builds {o['scene_builds']}")
    for k in ("edits_full_res", "edits_scaled"):
        for name, e in res[k].items():
            print(f"{k:16s} {name:13s} median {e['median_ms']:7.1f} ms ({e['p10_ms']:.1f}-{e['p90_ms']:.1f})  "
                  f"sync {e['sync_ms']:.1f}  build {e['build_ms']:.1f}  frame {e['frame_ms']:.1f} "
                  f"(light tables {e['tables_ms']:.1f})  "
                  f"meshes reused {e['meshes_reused']}  scale {e['scale']}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=1)
    print(json.dumps(res))


if __name__ == "__main__":
    main()
