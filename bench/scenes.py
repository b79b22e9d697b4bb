"""The benchmark scenes, built in bpy by script (each in seconds), and their animation.

Every builder resets the session, builds the scene at the asked resolution and returns a
BenchScene. Synthetic scenes: park, fair, showroom (glossy/metal), interior (area + spot lights),
lanterns (10k point lights). Public scenes are read from .blend files at run time (their
directory is a command-line argument of bench/run.py). `animate` keyframes the camera and the
lights so that both move every frame, by the same rule for every scene.
"""

import dataclasses
import math
import os

import bpy
import mathutils
import numpy as np

from bench import ORDER, PUBLIC_FILES  # noqa: F401  (ORDER re-exported)
from bench.scene import build_arrays, to_bpy


@dataclasses.dataclass
class BenchScene:
    name: str
    title: str
    what: str                  # one line for the docs
    moving: list               # names of the objects that carry light (moved by animate)
    scene: object = None


# ---- helpers ----------------------------------------------------------------------------------

def _reset(width, height):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    sc = bpy.context.scene
    sc.render.resolution_x, sc.render.resolution_y = int(width), int(height)
    sc.render.resolution_percentage = 100
    world = bpy.data.worlds.new("World")
    bg = world.node_tree.nodes.get("Background")
    bg.inputs["Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    sc.world = world
    return sc


def _mesh(name, verts, tris, materials, mat_index=None, scene=None):
    me = bpy.data.meshes.new(name)
    v = np.ascontiguousarray(verts, np.float32)
    t = np.ascontiguousarray(tris, np.int32)
    me.vertices.add(len(v))
    me.vertices.foreach_set("co", v.ravel())
    me.loops.add(t.size)
    me.loops.foreach_set("vertex_index", t.ravel())
    me.polygons.add(len(t))
    me.polygons.foreach_set("loop_start", np.arange(0, t.size, 3, dtype=np.int32))
    if mat_index is not None:
        me.polygons.foreach_set("material_index", np.ascontiguousarray(mat_index, np.int32))
    me.update()
    for m in materials:
        me.materials.append(m)
    ob = bpy.data.objects.new(name, me)
    (scene or bpy.context.scene).collection.objects.link(ob)
    return ob


def _uv_sphere(radius, u_segments, v_segments):
    """A UV sphere as vertex and triangle arrays (poles, then rings from the top)."""
    verts = [(0.0, 0.0, radius)]
    for k in range(1, v_segments):
        th = math.pi * k / v_segments
        for j in range(u_segments):
            ph = 2.0 * math.pi * j / u_segments
            verts.append((radius * math.sin(th) * math.cos(ph), radius * math.sin(th) * math.sin(ph),
                          radius * math.cos(th)))
    verts.append((0.0, 0.0, -radius))
    ring = lambda k, j: 1 + (k - 1) * u_segments + j % u_segments  # noqa: E731
    tris = [(0, ring(1, j), ring(1, j + 1)) for j in range(u_segments)]
    for k in range(1, v_segments - 1):
        for j in range(u_segments):
            a, b, c, d = ring(k, j), ring(k, j + 1), ring(k + 1, j), ring(k + 1, j + 1)
            tris += [(a, c, d), (a, d, b)]
    south = len(verts) - 1
    tris += [(ring(v_segments - 1, j), south, ring(v_segments - 1, j + 1)) for j in range(u_segments)]
    return verts, tris


def _principled(name, color, roughness=0.5, metallic=0.0):
    m = bpy.data.materials.new(name)
    b = m.node_tree.nodes.get("Principled BSDF")
    b.inputs["Base Color"].default_value = (*color, 1.0)
    b.inputs["Roughness"].default_value = roughness
    b.inputs["Metallic"].default_value = metallic
    return m


def _diffuse(name, color):
    m = bpy.data.materials.new(name)
    nt = m.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    d = nt.nodes.new("ShaderNodeBsdfDiffuse")
    d.inputs["Color"].default_value = (*color, 1.0)
    nt.links.new(d.outputs[0], out.inputs["Surface"])
    return m


def _emission(name, color, strength):
    m = bpy.data.materials.new(name)
    nt = m.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    e = nt.nodes.new("ShaderNodeEmission")
    e.inputs["Color"].default_value = (*color, 1.0)
    e.inputs["Strength"].default_value = float(strength)
    nt.links.new(e.outputs[0], out.inputs["Surface"])
    return m


def _camera(sc, location, target, vfov_deg=50.0):
    cd = bpy.data.cameras.new("Camera")
    cd.sensor_fit = "VERTICAL"
    cd.angle_y = math.radians(vfov_deg)
    cd.clip_start, cd.clip_end = 0.05, 1000.0
    ob = bpy.data.objects.new("Camera", cd)
    sc.collection.objects.link(ob)
    loc = mathutils.Vector(location)
    ob.matrix_world = mathutils.Matrix.Translation(loc) @ \
        (mathutils.Vector(target) - loc).to_track_quat("-Z", "Y").to_matrix().to_4x4()
    sc.camera = ob
    return ob


def _light(sc, kind, name, energy, location, color=(1, 1, 1), rotation=(0, 0, 0), **data):
    ld = bpy.data.lights.new(name, kind)
    ld.energy = float(energy)
    ld.color = color
    for k, v in data.items():
        setattr(ld, k, v)
    ob = bpy.data.objects.new(name, ld)
    ob.location = location
    ob.rotation_euler = rotation
    sc.collection.objects.link(ob)
    return ob


def _boxes(rng, n, area, size, height):
    """n axis-aligned boxes: centres uniform in area=(x0, x1, y0, y1), half sizes in size, heights."""
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    vs, ts = [], []
    for i in range(n):
        cx, cy = rng.uniform(area[0], area[1]), rng.uniform(area[2], area[3])
        sx, sy, h = rng.uniform(*size), rng.uniform(*size), rng.uniform(*height)
        vs.append([[x, y, z] for z in (0.0, h) for y in (cy - sy, cy + sy) for x in (cx - sx, cx + sx)])
        for a, b, c, d in quads:
            ts += [(a + 8 * i, b + 8 * i, c + 8 * i), (a + 8 * i, c + 8 * i, d + 8 * i)]
    return np.array(vs, np.float32).reshape(-1, 3), np.array(ts, np.int32)


def _quads(centres, u, v):
    """One two-triangle quad per centre spanned by half-vectors u, v (arrays [N, 3])."""
    n = len(centres)
    corners = np.stack([centres - u - v, centres + u - v, centres + u + v, centres - u + v], 1)
    base = 4 * np.arange(n, dtype=np.int32)[:, None]
    tris = np.concatenate([base + np.array([0, 1, 2]), base + np.array([0, 2, 3])], 0)
    return corners.reshape(-1, 3).astype(np.float32), tris.astype(np.int32)


def _ground(size, mat, z=0.0):
    h = size / 2
    return _mesh("ground", [(-h, -h, z), (h, -h, z), (h, h, z), (-h, h, z)], [(0, 1, 2), (0, 2, 3)], [mat])


def _random_frames(rng, n):
    d1 = rng.normal(size=(n, 3))
    d1 /= np.linalg.norm(d1, axis=1, keepdims=True)
    d2 = np.cross(d1, rng.normal(size=(n, 3)))
    d2 /= np.linalg.norm(d2, axis=1, keepdims=True)
    return d1, d2


# ---- synthetic scenes -------------------------------------------------------------------------

def build_park(width, height):
    to_bpy(build_arrays(10000), width, height)
    return BenchScene("park", "Park", "200 m ground, 300 box occluders, 10,000 small emissive triangles on "
                      "sagging strings 3-12 m up (all the same power), street-level camera; Diffuse only",
                      ["emitters"])


def build_fair(width, height, n_lamps=20000, seed=2):
    """Night fair: strings of small visible lamps whose power spans six decades, over crates."""
    sc = _reset(width, height)
    rng = np.random.default_rng(seed)
    _ground(80.0, _diffuse("Ground", (0.45, 0.40, 0.35)))
    wood = [_principled(f"Crate{i}", c, roughness=0.7) for i, c in
            enumerate([(0.55, 0.35, 0.2), (0.4, 0.28, 0.16), (0.6, 0.5, 0.35)])]
    bv, bt = _boxes(rng, 90, (-18, 18, -10, 22), (0.3, 0.7), (0.4, 1.6))
    _mesh("crates", bv, bt, wood, mat_index=rng.integers(0, 3, len(bt)))
    # 100 strings of 200 lamps between poles 3-5 m up, sagging 1 m.
    per = 200
    n_str = (n_lamps + per - 1) // per
    a = np.stack([rng.uniform(-20, 20, n_str), rng.uniform(-8, 25, n_str), rng.uniform(3, 5, n_str)], 1)
    b = a + np.stack([rng.uniform(-10, 10, n_str), rng.uniform(-10, 10, n_str), rng.uniform(-0.5, 0.5, n_str)], 1)
    i = np.arange(n_lamps)
    t = (i % per + 0.5) / per
    c = a[i // per] * (1 - t)[:, None] + b[i // per] * t[:, None]
    c[:, 2] -= 4.0 * t * (1 - t)
    d1, d2 = _random_frames(rng, n_lamps)
    lv, lt = _quads(c, 0.03 * d1, 0.03 * d2)
    # 12 power levels, half a decade apart (1 .. 10^5.5 = six decades); brighter lamps are rarer
    # (probability ~ 10^(-k/4)): a few very bright lamps among thousands of dim ones.
    levels = 12
    p = 10.0 ** (-np.arange(levels) / 4.0)
    k = rng.choice(levels, size=n_lamps, p=p / p.sum())
    palette = [(1.0, 0.75, 0.45), (1.0, 0.45, 0.3), (0.5, 0.7, 1.0), (1.0, 0.95, 0.8), (0.7, 1.0, 0.6)]
    mats = [_emission(f"Lamp{j}", palette[j % len(palette)], 0.5 * 10.0 ** (j / 2.0)) for j in range(levels)]
    _mesh("lamps", lv, lt, mats, mat_index=np.concatenate([k, k]))
    _camera(sc, (0.0, -14.0, 1.7), (0.0, 6.0, 2.2), 55.0)
    counts = np.bincount(k, minlength=levels)
    return BenchScene("fair", "Night fair", f"{n_lamps:,} visible emissive quads (0.06 m) on 100 strings over "
                      f"90 crates and a ground plane; 12 power levels from 0.5 to {0.5 * 10 ** 5.5:,.0f} W/m2/sr "
                      f"(six decades), {counts[-1]} lamps at the top level, {counts[0]:,} at the lowest",
                      ["lamps"])


def build_showroom(width, height, seed=3):
    """Glossy and metal-heavy: metallic floor, metal and glossy spheres, neon strips, area lights."""
    sc = _reset(width, height)
    rng = np.random.default_rng(seed)
    _ground(30.0, _principled("SteelFloor", (0.8, 0.8, 0.82), roughness=0.25, metallic=1.0))
    _mesh("backwall", [(-15, 8, 0), (15, 8, 0), (15, 8, 8), (-15, 8, 8)], [(0, 1, 2), (0, 2, 3)],
          [_principled("Wall", (0.3, 0.3, 0.35), roughness=0.35)])
    metals = [((1.0, 0.78, 0.34), 0.15), ((0.95, 0.64, 0.54), 0.25), ((0.9, 0.9, 0.9), 0.1),
              ((0.56, 0.57, 0.58), 0.35), ((0.2, 0.4, 0.9), 0.2)]
    mats = [_principled(f"Metal{i}", c, roughness=r, metallic=1.0 if i < 4 else 0.0)
            for i, (c, r) in enumerate(metals)]
    for i in range(15):
        x, y = -6 + 3 * (i % 5), 0.5 + 2.5 * (i // 5)
        # Built from arrays, not bmesh.ops.create_uvsphere: its face order differs from one
        # process to the next, and with it the noise of every render of the scene.
        sv, st = _uv_sphere(0.8, 32, 16)
        ob = _mesh(f"sphere{i}", sv, st, [mats[i % len(mats)]])
        ob.data.shade_smooth()
        ob.location = (x, y, 0.8)
    bv, bt = _boxes(rng, 8, (-8, 8, 5, 7.5), (0.3, 0.8), (0.5, 2.0))
    _mesh("plinths", bv, bt, [mats[1], mats[3]], mat_index=rng.integers(0, 2, len(bt)))
    # 48 neon strips, 16 segments each (1,536 emissive triangles), on the back wall and overhead.
    segs, strips = 16, 48
    cs, us, vs = [], [], []
    for s in range(strips):
        p0 = np.array([rng.uniform(-12, 12), rng.uniform(-4, 7.9), rng.uniform(2.5, 6.5)])
        d = rng.normal(size=3)
        d[2] *= 0.3
        d /= np.linalg.norm(d)
        for j in range(segs):
            cs.append(p0 + d * (j + 0.5) * 0.12)
            us.append(d * 0.06)
            vs.append(np.cross(d, [0, 0, 1.0]) / max(np.linalg.norm(np.cross(d, [0, 0, 1.0])), 1e-6) * 0.02)
    nv, nt = _quads(np.array(cs), np.array(us), np.array(vs))
    neon = [_emission(f"Neon{i}", c, s) for i, (c, s) in
            enumerate([((1.0, 0.2, 0.5), 80.0), ((0.2, 0.6, 1.0), 150.0), ((1.0, 0.9, 0.6), 400.0)])]
    _mesh("neon", nv, nt, neon, mat_index=np.tile(np.repeat(np.arange(strips) % 3, segs), 2))
    for i, x in enumerate((-6, 0, 6)):
        _light(sc, "AREA", f"Softbox{i}", 300.0, (x, -2.0, 6.0), (1.0, 0.97, 0.9), (0.3, 0, 0),
               shape="RECTANGLE", size=2.5, size_y=0.6)
    _camera(sc, (0.0, -9.5, 2.4), (0.0, 2.0, 0.9), 45.0)
    return BenchScene("showroom", "Showroom (glossy, metal)", "metallic floor (roughness 0.25), 15 metal and "
                      "glossy spheres (roughness 0.1-0.35), metal plinths, 48 neon strips (1,536 emissive "
                      "triangles, three powers), 3 rectangular area lights", ["neon", "Softbox0", "Softbox1",
                                                                            "Softbox2"])


def build_interior(width, height, seed=4):
    """A room lit by a few dozen area and spot lights."""
    sc = _reset(width, height)
    rng = np.random.default_rng(seed)
    W, D, H = 12.0, 8.0, 3.0
    wall = _diffuse("Walls", (0.7, 0.68, 0.62))
    floor = _principled("Floor", (0.45, 0.3, 0.2), roughness=0.45)
    ceil = _diffuse("Ceiling", (0.8, 0.8, 0.8))
    v = [(-W / 2, -D / 2, 0), (W / 2, -D / 2, 0), (W / 2, D / 2, 0), (-W / 2, D / 2, 0),
         (-W / 2, -D / 2, H), (W / 2, -D / 2, H), (W / 2, D / 2, H), (-W / 2, D / 2, H)]
    _mesh("floor", v, [(0, 1, 2), (0, 2, 3)], [floor])
    _mesh("ceiling", v, [(4, 6, 5), (4, 7, 6)], [ceil])
    _mesh("walls", v, [(0, 4, 5), (0, 5, 1), (1, 5, 6), (1, 6, 2), (2, 6, 7), (2, 7, 3), (3, 7, 4), (3, 4, 0)],
          [wall])
    furn = [_principled(f"Furniture{i}", c, roughness=r) for i, (c, r) in
            enumerate([((0.6, 0.2, 0.15), 0.5), ((0.2, 0.35, 0.5), 0.3), ((0.8, 0.8, 0.75), 0.6)])]
    bv, bt = _boxes(rng, 22, (-5.3, 5.3, -3.3, 3.3), (0.25, 0.7), (0.4, 1.9))
    _mesh("furniture", bv, bt, furn, mat_index=rng.integers(0, 3, len(bt)))
    n = 0
    for ix in range(6):
        for iy in range(4):
            e = 10.0 ** rng.uniform(1.0, 2.3)
            _light(sc, "AREA", f"Panel{n}", e, (-5 + 2 * ix, -3 + 2 * iy, H - 0.02), (1.0, 0.95, 0.85),
                   shape="RECTANGLE" if (ix + iy) % 2 else "DISK", size=0.6, size_y=0.3)
            n += 1
    for i in range(14):
        side = i % 2
        x = -5.5 + 11.0 * (i // 2) / 6.0
        y = (D / 2 - 0.15) * (1 if side else -1)
        _light(sc, "SPOT", f"Spot{i}", 10.0 ** rng.uniform(1.7, 2.7), (x, y, 2.4), (1.0, 0.85, 0.6),
               (math.radians(55 if side else -55), 0, 0), spot_size=math.radians(rng.uniform(35, 70)),
               spot_blend=0.3, shadow_soft_size=0.05)
    _camera(sc, (-5.2, -3.5, 1.6), (2.5, 1.5, 0.8), 60.0)
    moving = [f"Panel{i}" for i in range(24)] + [f"Spot{i}" for i in range(14)]
    return BenchScene("interior", "Interior", "12 x 8 x 3 m room with 22 furniture boxes, 24 ceiling area lights "
                      "(rectangles and disks, powers over 1.3 decades) and 14 wall spot lights", moving)


def build_lanterns(width, height, n_lights=10240, seed=5, instanced=False):
    """10,240 point lights (vertex-instanced, 8 colour/power groups) over pillars and a plaza."""
    sc = _reset(width, height)
    rng = np.random.default_rng(seed)
    _ground(120.0, _diffuse("Plaza", (0.55, 0.55, 0.5)))
    bv, bt = _boxes(rng, 160, (-35, 35, -20, 45), (0.3, 1.2), (1.0, 7.0))
    _mesh("pillars", bv, bt, [_principled("Stone", (0.6, 0.58, 0.52), roughness=0.6)])
    groups = 8
    per = n_lights // groups
    moving = []
    for g in range(groups):
        pts = np.stack([rng.uniform(-35, 35, per), rng.uniform(-20, 45, per), rng.uniform(1.5, 8.0, per)], 1)
        colour = [(1.0, 0.6, 0.3), (1.0, 0.3, 0.2), (0.4, 0.6, 1.0), (1.0, 0.9, 0.6)][g % 4]
        if instanced:
            me = bpy.data.meshes.new(f"lanterns{g}")
            me.vertices.add(per)
            me.vertices.foreach_set("co", pts.astype(np.float32).ravel())
            me.update()
            holder = bpy.data.objects.new(f"lanterns{g}", me)
            holder.instance_type = "VERTS"
            sc.collection.objects.link(holder)
            lamp = _light(sc, "POINT", f"lantern{g}", 0.5 * 10.0 ** (g / 3.5), (0, 0, 0), colour,
                          shadow_soft_size=0.05)
            lamp.parent = holder
            moving.append(f"lanterns{g}")
        else:
            # One light datablock per group, one object per light.
            ld = bpy.data.lights.new(f"lantern{g}", "POINT")
            ld.energy, ld.color, ld.shadow_soft_size = 0.5 * 10.0 ** (g / 3.5), colour, 0.05
            for j, p in enumerate(pts):
                ob = bpy.data.objects.new(f"lantern{g}_{j}", ld)
                ob.location = p
                sc.collection.objects.link(ob)
                moving.append(ob.name)
    _camera(sc, (0.0, -30.0, 2.0), (0.0, 10.0, 3.0), 55.0)
    return BenchScene("lanterns", "Lantern plaza", f"{groups * per:,} point lights (radius 0.05 m, 8 groups "
                      "vertex-instanced, powers over two decades) over 160 pillars and a plaza", moving)


# ---- public scenes ---------------------------------------------------------------------------

PUBLIC = {
    "city": (PUBLIC_FILES["city"], "City block at night (public file)",
             "a generated city block at night: ~94k emissive window quads and 2,312 street point lights "
             "over 100k triangles, dark blue world"),
    "cornell": (PUBLIC_FILES["cornell"], "Emissive Cornell box (public file)",
                "a Cornell box built of 12,140 emissive triangles in 13 emitting meshes (imported OBJ)"),
}


def _is_emissive(mat):
    if mat is None or mat.node_tree is None:
        return False
    for n in mat.node_tree.nodes:
        if n.bl_idname == "ShaderNodeEmission" and n.inputs["Strength"].default_value > 0:
            return True
        if n.bl_idname == "ShaderNodeBsdfPrincipled":
            c = n.inputs["Emission Color"].default_value
            if n.inputs["Emission Strength"].default_value > 0 and max(c[0], c[1], c[2]) > 0:
                return True
    return False


def build_public(key, width, scenes_dir):
    filename, title, what = PUBLIC[key]
    path = os.path.join(scenes_dir, filename)
    bpy.ops.wm.open_mainfile(filepath=path, load_ui=False)
    sc = bpy.context.scene
    aspect = sc.render.resolution_y / sc.render.resolution_x
    sc.render.resolution_x, sc.render.resolution_y = int(width), max(1, int(round(width * aspect)))
    sc.render.resolution_percentage = 100
    sc.render.use_border = False
    moving = [o.name for o in sc.objects if o.type == "LIGHT" or
              (o.type == "MESH" and any(_is_emissive(s.material) for s in o.material_slots))]
    return BenchScene(key, title, what, moving)


def public_available(scenes_dir):
    return {k: os.path.exists(os.path.join(scenes_dir, v[0])) for k, v in PUBLIC.items()}


SYNTHETIC = {"park": build_park, "fair": build_fair, "showroom": build_showroom, "interior": build_interior,
             "lanterns": build_lanterns}


def build(name, width, height, scenes_dir):
    if name in SYNTHETIC:
        bs = SYNTHETIC[name](width, height)
    else:
        bs = build_public(name, width, scenes_dir)
    bs.scene = bpy.context.scene
    bs.scene.render.use_persistent_data = False
    return bs


# ---- animation ---------------------------------------------------------------------------------

def animate(bs, frames):
    """Keyframes frames 1..frames: the camera dollies sideways and turns, every light-carrying
    object drifts, every frame. Steps scale with the camera's distance to the scene centre
    (0.5 % and 0.2 % of it per frame), one rule for all scenes."""
    sc = bs.scene
    cam = sc.camera
    pts = [o.matrix_world.translation for o in sc.objects if o.type == "MESH"]
    centre = sum(pts, mathutils.Vector()) / max(len(pts), 1)
    dist = (cam.matrix_world.translation - centre).length or 1.0
    cam_step, light_step = 0.005 * dist, 0.002 * dist
    base = cam.matrix_world.copy()
    right = base.to_3x3() @ mathutils.Vector((1, 0, 0))
    sc.frame_start, sc.frame_end = 1, frames
    for f in range(1, frames + 1):
        k = f - 1
        m = mathutils.Matrix.Translation(right * cam_step * k) @ base @ \
            mathutils.Matrix.Rotation(math.radians(0.25 * k), 4, "Y")
        cam.matrix_world = m
        cam.keyframe_insert("location", frame=f)
        cam.keyframe_insert("rotation_euler", frame=f)
    objs = [sc.objects[n] for n in bs.moving if n in sc.objects]
    for o in objs:
        o0 = o.location.copy()
        for f in range(1, frames + 1):
            k = f - 1
            o.location = o0 + mathutils.Vector((light_step * k, 0.5 * light_step * k, 0.0))
            o.keyframe_insert("location", frame=f)
        o.location = o0
    sc.frame_set(1)
    return {"cam_step_m": cam_step, "light_step_m": light_step, "moving_objects": len(objs)}
