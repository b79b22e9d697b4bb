"""Benchmark scene ("park", docs/benchmarks.md, Scenes): a 200 m ground, box occluders and L small
emissive triangles on sagging strings 3-12 m up, seen from street level. Generated with numpy
(deterministic for a seed) and turned into either a native scene or a bpy scene for Cycles, so
both renderers see exactly the same triangles, materials and camera."""

import math

import numpy as np

WIDTH, HEIGHT = 640, 360
CAM_POS = np.array([0.0, -95.0, 1.7])
CAM_TARGET = np.array([0.0, 0.0, 4.0])
VFOV = math.radians(50.0)
TOTAL_STRENGTH = 2000.0 * 1000.0  # emission strength x count: total power independent of L
GROUND_ALBEDO = 0.8


def _boxes(rng, n):
    verts, tris = [], []
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    for i in range(n):
        cx, cy = rng.uniform(-60, 60), rng.uniform(-60, 80)
        sx, sy, h = rng.uniform(0.5, 3), rng.uniform(0.5, 3), rng.uniform(1, 8)
        v = np.array([[x, y, z] for z in (0.0, h) for y in (cy - sy, cy + sy) for x in (cx - sx, cx + sx)])
        for a, b, c, d in quads:
            tris += [(a + 8 * i, b + 8 * i, c + 8 * i), (a + 8 * i, c + 8 * i, d + 8 * i)]
        verts.append(v)
    return np.concatenate(verts).astype(np.float32), np.array(tris, np.int32)


def build_arrays(n_lights, seed=1, n_boxes=300):
    rng = np.random.default_rng(seed)
    ground_v = np.array([[-100, -100, 0], [100, -100, 0], [100, 100, 0], [-100, 100, 0]], np.float32)
    ground_t = np.array([[0, 1, 2], [0, 2, 3]], np.int32)
    box_v, box_t = _boxes(rng, n_boxes)
    # Strings of 200 emitters between random poles, sagging (catenary-like parabola).
    per = 200
    n_strings = max(1, (n_lights + per - 1) // per)
    a = np.stack([rng.uniform(-70, 70, n_strings), rng.uniform(-60, 90, n_strings), rng.uniform(6, 12, n_strings)], 1)
    b = a + np.stack([rng.uniform(-25, 25, n_strings), rng.uniform(-25, 25, n_strings), np.zeros(n_strings)], 1)
    idx = np.arange(n_lights)
    s = idx // per
    t = (idx % per + 0.5) / per
    centres = a[s] * (1 - t)[:, None] + b[s] * t[:, None]
    centres[:, 2] -= 3.0 * 4 * t * (1 - t)
    size = 0.12
    d1 = rng.normal(size=(n_lights, 3))
    d1 /= np.linalg.norm(d1, axis=1, keepdims=True)
    d2 = np.cross(d1, rng.normal(size=(n_lights, 3)))
    d2 /= np.linalg.norm(d2, axis=1, keepdims=True)
    ev = np.stack([centres, centres + size * d1, centres + size * d2], 1).reshape(-1, 3).astype(np.float32)
    et = np.arange(3 * n_lights, dtype=np.int32).reshape(n_lights, 3)
    strength = TOTAL_STRENGTH / n_lights
    return {"ground": (ground_v, ground_t), "boxes": (box_v, box_t), "emitters": (ev, et),
            "emission": np.array([1.0, 0.85, 0.6]) * strength}


def camera_matrix():
    """World-from-camera (Blender convention: camera looks down -Z, +Y up)."""
    f = CAM_TARGET - CAM_POS
    f /= np.linalg.norm(f)
    r = np.cross(f, [0.0, 0.0, 1.0])
    r /= np.linalg.norm(r)
    u = np.cross(r, f)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = r, u, -f, CAM_POS
    return m


def to_native(rn, arrays, width=WIDTH, height=HEIGHT, emitter_offset=(0.0, 0.0, 0.0), point_lights=()):
    """The native scene. emitter_offset translates the emitter strings (animation: swaying in
    the wind); point_lights: (position, intensity W/sr RGB, key) tuples, radius 0.1 m."""
    s = rn.Scene()
    diffuse = rn.Material()
    diffuse.kind = rn.MaterialKind.DIFFUSE
    diffuse.base_color = (GROUND_ALBEDO,) * 3
    mat = s.add_material(diffuse)
    emit = rn.Material()
    emit.kind = rn.MaterialKind.EMISSION
    emit.emission = tuple(float(x) for x in arrays["emission"])
    emat = s.add_material(emit)
    eye = np.eye(4, dtype=np.float32)
    moved = eye.copy()
    moved[:3, 3] = emitter_offset
    for key, name, m in ((1, "ground", mat), (2, "boxes", mat), (3, "emitters", emat)):
        v, t = arrays[name]
        s.add_instance(s.add_mesh(v, t), moved if name == "emitters" else eye, np.array([m], np.int32), key)
    for pos, intensity, key in point_lights:
        light = rn.Light()
        light.type = rn.LightType.POINT
        light.position = tuple(float(x) for x in pos)
        light.emission = tuple(float(x) for x in intensity)
        light.radius = 0.1
        light.key = int(key)
        s.add_light(light)
    cam = rn.Camera()
    cam.type = rn.CameraType.PERSPECTIVE
    cam.world_from_camera = camera_matrix().astype(np.float32)
    cam.half_height = math.tan(VFOV / 2)
    cam.half_width = cam.half_height * width / height
    cam.clip_start, cam.clip_end = 0.1, 1000.0
    s.set_camera(cam)
    s.commit()
    return s


def to_bpy(arrays, width=WIDTH, height=HEIGHT):
    """Builds the same scene in the current bpy session (for Cycles)."""
    import bpy

    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene

    def mesh(name, v, t, mat):
        me = bpy.data.meshes.new(name)
        me.vertices.add(len(v))
        me.vertices.foreach_set("co", v.ravel())
        me.loops.add(t.size)
        me.loops.foreach_set("vertex_index", t.ravel())
        me.polygons.add(len(t))
        me.polygons.foreach_set("loop_start", np.arange(0, t.size, 3, dtype=np.int32))
        me.update()
        me.materials.append(mat)
        ob = bpy.data.objects.new(name, me)
        scene.collection.objects.link(ob)

    diff = bpy.data.materials.new("Diffuse")
    nt = diff.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    d = nt.nodes.new("ShaderNodeBsdfDiffuse")
    d.inputs["Color"].default_value = (GROUND_ALBEDO,) * 3 + (1.0,)
    nt.links.new(d.outputs[0], out.inputs["Surface"])
    em = bpy.data.materials.new("Emit")
    nt = em.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    e = nt.nodes.new("ShaderNodeEmission")
    strength = float(np.max(arrays["emission"]))
    e.inputs["Color"].default_value = tuple(float(x) / strength for x in arrays["emission"]) + (1.0,)
    e.inputs["Strength"].default_value = strength
    nt.links.new(e.outputs[0], out.inputs["Surface"])
    mesh("ground", *arrays["ground"], diff)
    mesh("boxes", *arrays["boxes"], diff)
    mesh("emitters", *arrays["emitters"], em)
    world = bpy.data.worlds.new("World")
    world.node_tree.nodes["Background"].inputs["Color"].default_value = (0, 0, 0, 1)
    scene.world = world
    cam = bpy.data.cameras.new("Camera")
    cam.sensor_fit = "VERTICAL"
    cam.angle_y = VFOV
    cam.clip_start, cam.clip_end = 0.1, 1000.0
    cob = bpy.data.objects.new("Camera", cam)
    scene.collection.objects.link(cob)
    import mathutils

    cob.matrix_world = mathutils.Matrix(camera_matrix().tolist())
    scene.camera = cob
    scene.render.resolution_x, scene.render.resolution_y = width, height
    scene.render.resolution_percentage = 100
    return scene
