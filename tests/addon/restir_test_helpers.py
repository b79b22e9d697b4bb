# Scene-building helpers shared by the add-on tests (plain bpy.data calls, no operators).
import math
import os
import subprocess
import sys
from pathlib import Path

import bpy
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
PYTHON = sys.executable


# Marks the tests that render through the native core. A marker only: without the core these
# tests fail (tests/conftest.py stops the session first), they are never skipped.
requires_native = pytest.mark.native


def link(obj, scene=None):
    (scene or bpy.context.scene).collection.objects.link(obj)
    return obj


def add_mesh(name, verts, faces, location=(0, 0, 0), scene=None, materials=()):
    me = bpy.data.meshes.new(name)
    me.from_pydata(verts, [], faces)
    me.update()
    for m in materials:
        me.materials.append(m)
    ob = bpy.data.objects.new(name, me)
    ob.location = location
    return link(ob, scene)


def add_plane(name="Plane", size=10.0, z=0.0, material=None, scene=None):
    h = size / 2
    return add_mesh(name, [(-h, -h, z), (h, -h, z), (h, h, z), (-h, h, z)], [(0, 1, 2, 3)],
                    scene=scene, materials=[material] if material else [])


def add_cube(name="Cube", location=(0, 0, 0), scene=None):
    v = [(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
    f = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return add_mesh(name, v, f, location=location, scene=scene)


def add_camera(location=(0, 0, 10), rotation=(0, 0, 0), ortho_scale=None, scene=None, **data):
    cd = bpy.data.cameras.new("Camera")
    if ortho_scale is not None:
        cd.type = "ORTHO"
        cd.ortho_scale = ortho_scale
    for k, v in data.items():
        setattr(cd, k, v)
    ob = bpy.data.objects.new("Camera", cd)
    ob.location = location
    ob.rotation_euler = rotation
    link(ob, scene)
    (scene or bpy.context.scene).camera = ob
    return ob


def add_light(kind="POINT", energy=1000.0, location=(0, 0, 2), rotation=(0, 0, 0),
              scale=(1, 1, 1), name=None, scene=None, **data):
    ld = bpy.data.lights.new(name or kind.title(), kind)
    ld.energy = energy
    for k, v in data.items():
        setattr(ld, k, v)
    ob = bpy.data.objects.new(name or kind.title(), ld)
    ob.location = location
    ob.rotation_euler = rotation
    ob.scale = scale
    return link(ob, scene)


def diffuse_material(color=(1, 1, 1), name="White"):
    m = bpy.data.materials.new(name)
    nt = m.node_tree
    nt.nodes.clear()
    d = nt.nodes.new("ShaderNodeBsdfDiffuse")
    d.inputs["Color"].default_value = (*color, 1.0)
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    nt.links.new(d.outputs[0], out.inputs["Surface"])
    return m


def black_world(scene=None, color=(0, 0, 0), strength=1.0):
    sc = scene or bpy.context.scene
    w = bpy.data.worlds.new("World")
    bg = w.node_tree.nodes["Background"]
    bg.inputs["Color"].default_value = (*color, 1.0)
    bg.inputs["Strength"].default_value = strength
    sc.world = w
    return w


def export(width=64, height=48, camera_object=None):
    from restir_addon.export import export_scene
    dg = bpy.context.evaluated_depsgraph_get()
    return export_scene(dg, width, height, camera_object=camera_object)


def setup_render(scene, width=16, height=16, samples=16, path=None, fmt="OPEN_EXR"):
    scene.render.engine = "RESTIR"
    scene.render.resolution_x = width
    scene.render.resolution_y = height
    scene.render.resolution_percentage = 100
    scene.restir.samples = samples
    s = scene.render.image_settings
    if fmt == "MULTILAYER":
        s.media_type = "MULTI_LAYER_IMAGE"
        s.file_format = "OPEN_EXR_MULTILAYER"
    else:
        s.file_format = fmt
    s.color_depth = "32"
    if path is not None:
        scene.render.filepath = str(path)


def read_exr(path):
    """{channel name: float32 array (H, W[, C])} over all parts, row 0 = TOP (file order).

    OpenEXR groups R,G,B(,A) of one layer into a single (H, W, C) entry; multilayer files
    from Blender 5.0 are multi-part (one part per pass)."""
    import OpenEXR
    out = {}
    with OpenEXR.File(str(path)) as f:
        for part in f.parts:
            for k, v in part.channels.items():
                out[k] = np.array(v.pixels)
    return out


def run_subprocess(code, timeout=120):
    """Run a bpy script in a fresh interpreter (crash isolation). Returns CompletedProcess."""
    env = dict(os.environ)
    env.setdefault("BLENDER_USER_RESOURCES", os.environ.get("BLENDER_USER_RESOURCES", ""))
    prelude = (
        "import sys\n"
        f"sys.path.insert(0, {str(ROOT)!r})\n"
        f"sys.path.insert(0, {str(Path(__file__).resolve().parent)!r})\n"
    )
    return subprocess.run([PYTHON, "-c", prelude + code], capture_output=True, text=True,
                          timeout=timeout, env=env)


def rotation_matrix_z(angle):
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
