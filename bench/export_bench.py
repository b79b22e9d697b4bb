"""Light-export benchmark: seconds spent in the Python exporter and in the native scene build for
scenes with many lights (issue 10, "slow light export").

Scenes, built in a fresh factory scene each:
  verts    one point light instanced N times by a mesh with instance_type = VERTS (dupli-verts);
  nodes    one point light instanced N times by Geometry Nodes (Points -> Instance on Points with
           an Object Info of the light);
  objects  M separate point-light objects (each with its own light datablock).

For each scene it times export_scene() as the add-on runs it (the bulk light path since it
exists) and, when the exporter has it, with the per-light reference path
(collect_objects(per_light=True)), then native.build_native_scene() (add_light per light +
commit). Timings are best-of-repeats wall seconds on a shared machine: compare ratios measured
in one run or at a similar load, not absolute numbers. To time the code before the bulk path,
run with --addon on an extracted older commit.

Usage: .venv/bin/python bench/export_bench.py [--instances 100000] [--objects 10000] [--repeat 3]
       [--addon DIR]   benchmark the restir_addon package found in DIR instead (e.g. an older
                       commit: git archive <commit> restir_addon | tar -x -C DIR)
"""

import argparse
import inspect
import os
import platform
import sys
import tempfile
import time

os.environ.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="restir-bench-user-"))
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
if "--addon" in sys.argv:  # before the first import of restir_addon
    sys.path.insert(0, os.path.abspath(sys.argv[sys.argv.index("--addon") + 1]))

import bpy  # noqa: E402
import numpy as np  # noqa: E402

import restir_addon  # noqa: E402
from restir_addon import export as rexport  # noqa: E402
from restir_addon import native  # noqa: E402
from restir_addon.export import depsgraph as rdepsgraph  # noqa: E402


def _grid(n):
    side = int(np.ceil(np.sqrt(n)))
    k = np.arange(n)
    return np.stack([k % side, k // side, np.zeros(n)], 1).astype(np.float32) * 0.5


def _camera(scene):
    cd = bpy.data.cameras.new("Camera")
    ob = bpy.data.objects.new("Camera", cd)
    ob.location = (0.0, 0.0, 50.0)
    scene.collection.objects.link(ob)
    scene.camera = ob


def _light(scene, name="Lamp"):
    ld = bpy.data.lights.new(name, "POINT")
    ld.energy = 10.0
    ld.shadow_soft_size = 0.05
    ob = bpy.data.objects.new(name, ld)
    scene.collection.objects.link(ob)
    return ob


def scene_verts(n):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    _camera(scene)
    me = bpy.data.meshes.new("Points")
    me.vertices.add(n)
    me.vertices.foreach_set("co", _grid(n).ravel())
    me.update()
    parent = bpy.data.objects.new("Points", me)
    scene.collection.objects.link(parent)
    parent.instance_type = "VERTS"
    _light(scene).parent = parent
    return scene


def scene_nodes(n):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    _camera(scene)
    lamp = _light(scene)
    me = bpy.data.meshes.new("Points")
    me.vertices.add(n)
    me.vertices.foreach_set("co", _grid(n).ravel())
    me.update()
    holder = bpy.data.objects.new("Instancer", me)
    scene.collection.objects.link(holder)
    tree = bpy.data.node_groups.new("Instancer", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    nodes, links = tree.nodes, tree.links
    gin = nodes.new("NodeGroupInput")
    gout = nodes.new("NodeGroupOutput")
    to_points = nodes.new("GeometryNodeMeshToPoints")
    info = nodes.new("GeometryNodeObjectInfo")
    info.inputs["Object"].default_value = lamp
    # An instance reference to the light object (a light has no geometry to copy).
    info.inputs["As Instance"].default_value = True
    inst = nodes.new("GeometryNodeInstanceOnPoints")
    links.new(gin.outputs[0], to_points.inputs["Mesh"])
    links.new(to_points.outputs["Points"], inst.inputs["Points"])
    links.new(info.outputs["Geometry"], inst.inputs["Instance"])
    links.new(inst.outputs["Instances"], gout.inputs[0])
    mod = holder.modifiers.new("Instancer", "NODES")
    mod.node_group = tree
    return scene


def scene_objects(m):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    _camera(scene)
    pos = _grid(m)
    for i in range(m):
        _light(scene, f"Lamp{i:05d}").location = tuple(float(x) for x in pos[i])
    return scene


_HAS_PER_LIGHT = "per_light" in inspect.signature(rdepsgraph.collect_objects).parameters


def _export(depsgraph, per_light):
    if not per_light:
        return rexport.export_scene(depsgraph, 64, 64)
    real = rdepsgraph.collect_objects
    rexport.collect_objects = lambda dg, sd, cache=None, **kw: real(dg, sd, cache, per_light=True,
                                                                    **kw)
    try:
        return rexport.export_scene(depsgraph, 64, 64)
    finally:
        rexport.collect_objects = real


def _best(fn, repeat):
    best, out = None, None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        dt = time.perf_counter() - t0
        best = dt if best is None else min(best, dt)
    return best, out


def run(name, build, count, repeat):
    build(count)
    depsgraph = bpy.context.evaluated_depsgraph_get()
    row = {"scene": name, "count": count}
    t_bulk, sd = _best(lambda: _export(depsgraph, False), repeat)
    row["lights"] = len(sd.lights)
    row["bulk"] = t_bulk
    if _HAS_PER_LIGHT:
        t_old, sd_old = _best(lambda: _export(depsgraph, True), max(1, repeat // 2))
        row["per_light"] = t_old
        row["same"] = len(sd_old.lights) == len(sd.lights)
    if native.available():
        row["native"], (_, report) = _best(lambda: native.build_native_scene(sd), repeat)
        row["native_lights"] = int(report.get("lights", -1))
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--instances", type=int, default=100000)
    ap.add_argument("--objects", type=int, default=10000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--addon", default=None, help="directory holding the restir_addon to time")
    args = ap.parse_args()
    restir_addon.register()
    rows = [run("verts", scene_verts, args.instances, args.repeat),
            run("nodes", scene_nodes, args.instances, args.repeat),
            run("objects", scene_objects, args.objects, args.repeat)]
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"# export_bench: {platform.node()}, {os.cpu_count()} cores, load {load:.2f}, "
          f"best of {args.repeat}, add-on {os.path.dirname(restir_addon.__file__)}")
    print("| scene | lights | export s | export, per-light path s | ratio | native build s |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        old = r.get("per_light")
        sp = f"{old / r['bulk']:.1f}x" if old else "-"
        old_s = "-" if old is None else f"{old:.3f}"
        print(f"| {r['scene']} | {r['lights']} | {r['bulk']:.3f} | {old_s} | {sp} | "
              f"{r.get('native', float('nan')):.3f} |")
    restir_addon.unregister()


if __name__ == "__main__":
    main()
