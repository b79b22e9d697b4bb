"""Scripted many-light demo scene (bpy): ground, occluders, mixed materials and thousands of small
emissive triangles, plus a few Blender lights. Built from code so nothing opaque is committed;
also used by the benchmark (bench/)."""

import math

import bpy
import numpy as np


def _mesh_from_arrays(name, verts, tris):
    """Creates a mesh from float32 [V,3] vertices and int32 [T,3] triangles with foreach_set
    (no per-vertex Python loops: 1M triangles build in seconds)."""
    me = bpy.data.meshes.new(name)
    nv, nt = len(verts), len(tris)
    me.vertices.add(nv)
    me.vertices.foreach_set("co", np.ascontiguousarray(verts, np.float32).ravel())
    me.loops.add(nt * 3)
    me.loops.foreach_set("vertex_index", np.ascontiguousarray(tris, np.int32).ravel())
    me.polygons.add(nt)
    me.polygons.foreach_set("loop_start", np.arange(0, nt * 3, 3, dtype=np.int32))
    me.update()
    me.validate(verbose=False)
    return me


def _box(cx, cy, sx, sy, h):
    v = np.array([[x, y, z] for z in (0.0, h) for y in (cy - sy, cy + sy) for x in (cx - sx, cx + sx)], np.float32)
    q = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    t = []
    for a, b, c, d in q:
        t += [(a, b, c), (a, c, d)]
    return v, np.array(t, np.int32)


def _material(name, base=(0.8, 0.8, 0.8), metallic=0.0, roughness=0.5, emission=None, strength=0.0):
    mat = bpy.data.materials.new(name)
    bsdf = mat.node_tree.nodes.get("Principled BSDF")
    bsdf.inputs["Base Color"].default_value = (*base, 1.0)
    bsdf.inputs["Metallic"].default_value = metallic
    bsdf.inputs["Roughness"].default_value = roughness
    if emission is not None:
        bsdf.inputs["Emission Color"].default_value = (*emission, 1.0)
        bsdf.inputs["Emission Strength"].default_value = strength
    return mat


def _link(obj):
    bpy.context.scene.collection.objects.link(obj)
    return obj


def build_demo_scene(n_emitters=4000, width=640, height=360, seed=1, point_lights=8):
    """Resets the current bpy session to a new many-light scene and returns the scene."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    rng = np.random.default_rng(seed)
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100

    # Ground and occluders.
    ground = _mesh_from_arrays("Ground", np.array([[-40, -40, 0], [40, -40, 0], [40, 40, 0], [-40, 40, 0]], np.float32),
                               np.array([[0, 1, 2], [0, 2, 3]], np.int32))
    ground.materials.append(_material("GroundMat", (0.55, 0.55, 0.55), roughness=0.8))
    _link(bpy.data.objects.new("Ground", ground))
    mats = [_material("Stone", (0.7, 0.65, 0.55), roughness=0.7),
            _material("Metal", (0.9, 0.7, 0.4), metallic=1.0, roughness=0.3),
            _material("Glossy", (0.1, 0.2, 0.5), roughness=0.15)]
    verts, tris, mat_idx = [], [], []
    off = 0
    for i in range(60):
        cx, cy = rng.uniform(-18, 18), rng.uniform(-5, 30)
        v, t = _box(cx, cy, rng.uniform(0.3, 1.2), rng.uniform(0.3, 1.2), rng.uniform(0.5, 4.0))
        verts.append(v)
        tris.append(t + off)
        mat_idx.append(np.full(len(t), i % len(mats), np.int32))
        off += len(v)
    boxes = _mesh_from_arrays("Boxes", np.concatenate(verts), np.concatenate(tris))
    for m in mats:
        boxes.materials.append(m)
    boxes.polygons.foreach_set("material_index", np.concatenate(mat_idx))
    boxes.update()
    _link(bpy.data.objects.new("Boxes", boxes))

    # Strings of small emissive triangles ("festoon lights"), colours from a few palettes.
    n = n_emitters
    t = rng.uniform(0, 1, n)
    strand = rng.integers(0, 24, n)
    x0 = -20 + 40 * (strand / 23.0)
    centres = np.stack([x0 + rng.normal(0, 0.3, n), -5 + 38 * t, 3.0 + 2.5 * np.sin(math.pi * t) + rng.normal(0, 0.2, n)], 1)
    size = 0.06
    a = rng.normal(size=(n, 3))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b = np.cross(a, rng.normal(size=(n, 3)))
    b /= np.linalg.norm(b, axis=1, keepdims=True)
    ev = np.stack([centres, centres + size * a, centres + size * b], 1).reshape(-1, 3).astype(np.float32)
    et = np.arange(3 * n, dtype=np.int32).reshape(n, 3)
    emitters = _mesh_from_arrays("Emitters", ev, et)
    palette = [(1.0, 0.55, 0.2), (0.3, 0.6, 1.0), (1.0, 0.3, 0.5), (0.6, 1.0, 0.4)]
    total_strength = 8.0e5 / max(n, 1)  # keeps the total emitted power independent of n
    for i, col in enumerate(palette):
        emitters.materials.append(_material(f"Emit{i}", (0.0, 0.0, 0.0), emission=col, strength=total_strength))
    emitters.polygons.foreach_set("material_index", (strand % len(palette)).astype(np.int32))
    emitters.update()
    _link(bpy.data.objects.new("Emitters", emitters))

    # A few Blender lights of each kind.
    for i in range(point_lights):
        ld = bpy.data.lights.new(f"Point{i}", "POINT")
        ld.energy = 300.0
        ld.shadow_soft_size = 0.1
        ld.color = tuple(rng.uniform(0.5, 1.0, 3))
        ob = _link(bpy.data.objects.new(f"Point{i}", ld))
        ob.location = (rng.uniform(-15, 15), rng.uniform(0, 25), rng.uniform(0.5, 2.5))
    spot = bpy.data.lights.new("Spot", "SPOT")
    spot.energy, spot.spot_size, spot.spot_blend = 3000.0, math.radians(40), 0.3
    ob = _link(bpy.data.objects.new("Spot", spot))
    ob.location, ob.rotation_euler = (0, -2, 8), (math.radians(20), 0, 0)
    area = bpy.data.lights.new("Area", "AREA")
    area.energy, area.shape, area.size, area.size_y = 2000.0, "RECTANGLE", 3.0, 0.5
    ob = _link(bpy.data.objects.new("Area", area))
    ob.location = (8, 12, 5)

    world = bpy.data.worlds.new("World")
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (0.02, 0.025, 0.04, 1.0)
    scene.world = world

    cam = bpy.data.cameras.new("Camera")
    cam.lens = 28
    cam_ob = _link(bpy.data.objects.new("Camera", cam))
    cam_ob.location = (0, -14, 2.2)
    cam_ob.rotation_euler = (math.radians(84), 0, 0)
    scene.camera = cam_ob
    return scene
