# RESTIR test scenes: helpers that build small scenes by script in the current bpy session.
"""Low-level building blocks for the scripted test scenes.

Everything here works on the *current* bpy session and needs no context override (meshes are built
with bmesh, not with ``bpy.ops.mesh.*``), so the builders run the same way from pytest, from a
``python -c`` one-liner or from ``blender -b --python``.

Conventions (all scenes):
- Z is up, metres, the ground plane is z = 0.
- Render resolution is small (48x36 .. 96x72) and ``resolution_percentage`` is 100.
- The world is black unless a scene says otherwise.
- Materials are node materials built from scratch (the Principled BSDF that
  ``bpy.data.materials.new`` adds is removed first), so node defaults of future Blender versions
  cannot leak in silently.
"""

from __future__ import annotations

import math

import bmesh
import bpy
from mathutils import Matrix, Vector

# Pixel filter every scene uses unless it says otherwise (Cycles' default, measured:
# docs/testing.md "Cycles facts measured").
DEFAULT_FILTER = ("BLACKMAN_HARRIS", 1.5)


# --------------------------------------------------------------------------------------------
# Scene
# --------------------------------------------------------------------------------------------

def new_scene(res=(64, 48), world_color=(0.0, 0.0, 0.0), world_strength=1.0,
              pixel_filter=DEFAULT_FILTER, film_transparent=False):
    """Reset to an empty factory scene and set render, film, colour management and world."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    sc = bpy.context.scene
    r = sc.render
    r.resolution_x, r.resolution_y = int(res[0]), int(res[1])
    r.resolution_percentage = 100
    r.pixel_aspect_x = r.pixel_aspect_y = 1.0
    r.film_transparent = bool(film_transparent)
    r.use_persistent_data = False
    # Pixel filter: Cycles reads scene.cycles.{pixel_filter_type, filter_width}; other engines
    # (and our add-on, by convention) read scene.render.filter_size. Keep both in sync.
    ftype, fwidth = pixel_filter
    r.filter_size = float(fwidth)
    if hasattr(sc, "cycles"):
        sc.cycles.pixel_filter_type = ftype
        sc.cycles.filter_width = float(fwidth)
    # Colour management: Standard so PNG previews are plain sRGB. EXR output is linear anyway.
    sc.view_settings.view_transform = "Standard"
    sc.view_settings.look = "None"
    sc.view_settings.exposure = 0.0
    sc.view_settings.gamma = 1.0
    set_world(sc, world_color, world_strength)
    sc["restir_test_meta"] = {}
    return sc


def set_world(sc, color=(0.0, 0.0, 0.0), strength=1.0):
    w = bpy.data.worlds.new("World")
    sc.world = w
    nt = w.node_tree
    nt.nodes.clear()
    bg = nt.nodes.new("ShaderNodeBackground")
    out = nt.nodes.new("ShaderNodeOutputWorld")
    bg.inputs["Color"].default_value = (*color, 1.0)
    bg.inputs["Strength"].default_value = float(strength)
    nt.links.new(bg.outputs["Background"], out.inputs["Surface"])
    return w


def link(obj, collection=None):
    (collection or bpy.context.scene.collection).objects.link(obj)
    return obj


# --------------------------------------------------------------------------------------------
# Cameras
# --------------------------------------------------------------------------------------------

def look_at_matrix(location, target, up=(0.0, 0.0, 1.0)):
    """World matrix of a camera/light at `location` whose -Z looks at `target`."""
    loc = Vector(location)
    fwd = (Vector(target) - loc).normalized()
    up = Vector(up)
    if abs(fwd.dot(up)) > 0.999:
        up = Vector((0.0, 1.0, 0.0))
    right = fwd.cross(up).normalized()
    true_up = right.cross(fwd).normalized()
    rot = Matrix((right, true_up, -fwd)).transposed()  # columns: X=right, Y=up, Z=-fwd
    return Matrix.Translation(loc) @ rot.to_4x4()


def add_persp_camera(sc, location=(0.0, -4.6, 3.0), target=(0.0, 0.0, 0.35), lens=35.0,
                     sensor_width=36.0, sensor_fit="AUTO", sensor_height=24.0,
                     shift=(0.0, 0.0), clip=(0.05, 100.0), name="Camera"):
    cd = bpy.data.cameras.new(name)
    cd.type = "PERSP"
    cd.lens_unit = "MILLIMETERS"
    cd.lens = lens
    cd.sensor_width = sensor_width
    cd.sensor_height = sensor_height
    cd.sensor_fit = sensor_fit
    cd.shift_x, cd.shift_y = shift
    cd.clip_start, cd.clip_end = clip
    cam = link(bpy.data.objects.new(name, cd))
    cam.matrix_world = look_at_matrix(location, target)
    sc.camera = cam
    return cam


def add_ortho_camera(sc, location=(0.0, 0.0, 1.0), target=None, ortho_scale=4.0,
                     sensor_fit="AUTO", shift=(0.0, 0.0), clip=(0.01, 100.0), name="OrthoCamera"):
    cd = bpy.data.cameras.new(name)
    cd.type = "ORTHO"
    cd.ortho_scale = ortho_scale
    cd.sensor_fit = sensor_fit
    cd.shift_x, cd.shift_y = shift
    cd.clip_start, cd.clip_end = clip
    cam = link(bpy.data.objects.new(name, cd))
    if target is None:  # straight down, image +x = world +x, image +y = world +y
        cam.matrix_world = Matrix.Translation(Vector(location))
    else:
        cam.matrix_world = look_at_matrix(location, target, up=(0.0, 1.0, 0.0))
    sc.camera = cam
    return cam


# --------------------------------------------------------------------------------------------
# Materials
# --------------------------------------------------------------------------------------------

def _empty_material(name):
    m = bpy.data.materials.new(name)
    m.node_tree.nodes.clear()
    out = m.node_tree.nodes.new("ShaderNodeOutputMaterial")
    out.target = "ALL"
    return m, out


def mat_diffuse(name="Diffuse", color=(0.8, 0.8, 0.8), roughness=0.0):
    m, out = _empty_material(name)
    n = m.node_tree.nodes.new("ShaderNodeBsdfDiffuse")
    n.inputs["Color"].default_value = (*color, 1.0)
    n.inputs["Roughness"].default_value = roughness  # 0: Lambert, else Oren-Nayar
    m.node_tree.links.new(n.outputs["BSDF"], out.inputs["Surface"])
    m.diffuse_color = (*color, 1.0)
    return m


def mat_principled(name="Principled", base=(0.8, 0.8, 0.8), roughness=0.45, metallic=0.0,
                   ior=1.5, emission=(0.0, 0.0, 0.0), emission_strength=0.0,
                   distribution="MULTI_GGX", diffuse_roughness=0.0):
    m, out = _empty_material(name)
    n = m.node_tree.nodes.new("ShaderNodeBsdfPrincipled")
    n.distribution = distribution
    n.inputs["Diffuse Roughness"].default_value = diffuse_roughness
    n.inputs["Base Color"].default_value = (*base, 1.0)
    n.inputs["Roughness"].default_value = roughness
    n.inputs["Metallic"].default_value = metallic
    n.inputs["IOR"].default_value = ior
    n.inputs["Emission Color"].default_value = (*emission, 1.0)
    n.inputs["Emission Strength"].default_value = emission_strength
    m.node_tree.links.new(n.outputs["BSDF"], out.inputs["Surface"])
    return m


def mat_glossy(name="Glossy", color=(0.8, 0.8, 0.8), roughness=0.5, distribution="MULTI_GGX"):
    m, out = _empty_material(name)
    n = m.node_tree.nodes.new("ShaderNodeBsdfGlossy")  # ShaderNodeBsdfAnisotropic since 4.0
    n.distribution = distribution
    n.inputs["Color"].default_value = (*color, 1.0)
    n.inputs["Roughness"].default_value = roughness
    m.node_tree.links.new(n.outputs["BSDF"], out.inputs["Surface"])
    return m


def mat_diffuse_glossy(name="DiffuseGlossy", diffuse=(0.8, 0.8, 0.8), glossy=(1.0, 1.0, 1.0), fac=0.3,
                       roughness=0.3, distribution="MULTI_GGX", add=False, glossy_first=False,
                       diffuse_roughness=0.0):
    """The pre-Principled classic: a Mix Shader (Fac = the Glossy's share) or an Add Shader of a
    Diffuse and a Glossy BSDF node."""
    m, out = _empty_material(name)
    nt = m.node_tree
    d = nt.nodes.new("ShaderNodeBsdfDiffuse")
    d.inputs["Color"].default_value = (*diffuse, 1.0)
    d.inputs["Roughness"].default_value = diffuse_roughness
    g = nt.nodes.new("ShaderNodeBsdfGlossy")
    g.distribution = distribution
    g.inputs["Color"].default_value = (*glossy, 1.0)
    g.inputs["Roughness"].default_value = roughness
    if add:
        mix = nt.nodes.new("ShaderNodeAddShader")
        first, second = mix.inputs[0], mix.inputs[1]
    else:
        mix = nt.nodes.new("ShaderNodeMixShader")
        mix.inputs["Fac"].default_value = 1.0 - fac if glossy_first else fac
        first, second = mix.inputs[1], mix.inputs[2]
    a, b = (g, d) if glossy_first else (d, g)
    nt.links.new(a.outputs["BSDF"], first)
    nt.links.new(b.outputs["BSDF"], second)
    nt.links.new(mix.outputs[0], out.inputs["Surface"])
    return m


def mat_emission(name="Emission", color=(1.0, 1.0, 1.0), strength=1.0, sampling=None):
    m, out = _empty_material(name)
    n = m.node_tree.nodes.new("ShaderNodeEmission")
    n.inputs["Color"].default_value = (*color, 1.0)
    n.inputs["Strength"].default_value = strength
    m.node_tree.links.new(n.outputs["Emission"], out.inputs["Surface"])
    if sampling is not None:
        m.emission_sampling = sampling
    return m


# --------------------------------------------------------------------------------------------
# Meshes (bmesh; no operators, no context)
# --------------------------------------------------------------------------------------------

def _canonical_arrays(bm):
    """Vertices sorted by position and faces by their vertex lists (each starting at its lowest
    vertex), with the active UV layer's coordinates per corner. bmesh.ops' element order differs
    from one process to the next (measured: create_cube and create_uvsphere), and with it the
    triangulation and every render's noise; the RESTIR side of a Cycles comparison builds the scene
    again in a child process, so both sides must get the same mesh."""
    bm.verts.ensure_lookup_table()
    order = sorted(range(len(bm.verts)), key=lambda i: tuple(bm.verts[i].co))
    new_index = {bm.verts[i]: k for k, i in enumerate(order)}
    verts = [tuple(bm.verts[i].co) for i in order]
    uv_layer = bm.loops.layers.uv.active
    faces = []
    for f in bm.faces:
        loops = list(f.loops)
        idx = [new_index[lp.vert] for lp in loops]
        r = idx.index(min(idx))
        loops = loops[r:] + loops[:r]
        uvs = [tuple(lp[uv_layer].uv) for lp in loops] if uv_layer is not None else None
        faces.append((idx[r:] + idx[:r], uvs))
    faces.sort(key=lambda fv: fv[0])
    return verts, faces, (uv_layer.name if uv_layer is not None else None)


def _mesh_object(name, bm, material=None, smooth=False, collection=None):
    verts, faces, uv_name = _canonical_arrays(bm)
    bm.free()
    me = bpy.data.meshes.new(name)
    me.from_pydata(verts, [], [f for f, _ in faces])
    if uv_name is not None:
        uvl = me.uv_layers.new(name=uv_name)
        for poly, (_, uvs) in zip(me.polygons, faces):
            for k, li in enumerate(poly.loop_indices):
                uvl.data[li].uv = uvs[k]
    me.update()
    if smooth:
        me.shade_smooth()
    if material is not None:
        me.materials.append(material)
    return link(bpy.data.objects.new(name, me), collection)


def add_plane(name="Ground", size=(6.0, 6.0), location=(0.0, 0.0, 0.0), rotation=(0, 0, 0),
              material=None, collection=None):
    """Quad in the local XY plane, normal +Z (two triangles after triangulation)."""
    bm = bmesh.new()
    sx, sy = size[0] / 2.0, size[1] / 2.0
    vs = [bm.verts.new(v) for v in ((-sx, -sy, 0), (sx, -sy, 0), (sx, sy, 0), (-sx, sy, 0))]
    bm.faces.new(vs)
    ob = _mesh_object(name, bm, material, collection=collection)
    ob.location = location
    ob.rotation_euler = rotation
    return ob


def add_box(name="Box", size=(0.5, 0.5, 0.5), location=(0.0, 0.0, 0.25), rotation=(0, 0, 0),
            material=None, collection=None):
    bm = bmesh.new()
    bmesh.ops.create_cube(bm, size=1.0)
    bmesh.ops.scale(bm, vec=Vector(size), verts=bm.verts)
    ob = _mesh_object(name, bm, material, collection=collection)
    ob.location = location
    ob.rotation_euler = rotation
    return ob


def add_sphere(name="Sphere", radius=0.5, location=(0.0, 0.0, 0.5), segments=32, rings=16,
               material=None, smooth=True, collection=None, scale=(1, 1, 1), rotation=(0, 0, 0)):
    bm = bmesh.new()
    bmesh.ops.create_uvsphere(bm, u_segments=segments, v_segments=rings, radius=radius)
    ob = _mesh_object(name, bm, material, smooth=smooth, collection=collection)
    ob.location = location
    ob.scale = scale
    ob.rotation_euler = rotation
    return ob


def add_icosphere(name="Ico", radius=0.2, subdiv=2, location=(0, 0, 0), material=None,
                  smooth=True, collection=None):
    bm = bmesh.new()
    bmesh.ops.create_icosphere(bm, subdivisions=subdiv, radius=radius)
    ob = _mesh_object(name, bm, material, smooth=smooth, collection=collection)
    ob.location = location
    return ob


def add_grid_points(name="Points", nx=3, ny=2, spacing=1.0, z=0.0, collection=None):
    """A mesh of loose vertices (no faces) on a grid: the point source for instancing."""
    bm = bmesh.new()
    for i in range(nx):
        for j in range(ny):
            bm.verts.new(((i - (nx - 1) / 2) * spacing, (j - (ny - 1) / 2) * spacing, z))
    return _mesh_object(name, bm, None, collection=collection)


# --------------------------------------------------------------------------------------------
# Lights
# --------------------------------------------------------------------------------------------

def add_light(kind, name=None, energy=100.0, color=(1.0, 1.0, 1.0), location=(0, 0, 2.5),
              rotation=(0.0, 0.0, 0.0), matrix=None, scale=(1, 1, 1), collection=None, **props):
    """Add a light object. `props` are set on the light datablock (e.g. shadow_soft_size=0.2).

    Default orientation: identity, so spots, areas and suns point straight down (-Z).
    """
    ld = bpy.data.lights.new(name or kind.title(), kind)
    ld.energy = energy
    ld.color = color
    for k, v in props.items():
        setattr(ld, k, v)
    ob = link(bpy.data.objects.new(name or kind.title(), ld), collection)
    if matrix is not None:
        ob.matrix_world = matrix
    else:
        ob.location = location
        ob.rotation_euler = rotation
        ob.scale = scale
    return ob


# --------------------------------------------------------------------------------------------
# Standard layouts
# --------------------------------------------------------------------------------------------

def standard_stage(sc, ground_color=(0.8, 0.8, 0.8), occluder=True, camera=True):
    """Ground plane + a box occluder + a diffuse sphere + the standard perspective camera."""
    objs = {"ground": add_plane("Ground", size=(8.0, 8.0), material=mat_diffuse("Ground",
                                                                                 ground_color))}
    if occluder:
        objs["box"] = add_box("Occluder", size=(0.6, 0.6, 0.9), location=(-0.55, 0.3, 0.45),
                              rotation=(0, 0, math.radians(25)),
                              material=mat_diffuse("OccluderMat", (0.75, 0.45, 0.3)))
        objs["ball"] = add_sphere("Ball", radius=0.35, location=(0.7, -0.2, 0.35),
                                  material=mat_diffuse("BallMat", (0.3, 0.55, 0.75)))
    if camera:
        objs["camera"] = add_persp_camera(sc)
    return objs


def set_meta(sc, **kw):
    """Attach small JSON-able metadata to the scene (read back by the harness/tests)."""
    meta = dict(sc.get("restir_test_meta", {}))
    meta.update(kw)
    sc["restir_test_meta"] = meta


# --------------------------------------------------------------------------------------------
# Environment maps (synthetic HDRIs generated by the tests, docs/environment.md)
# --------------------------------------------------------------------------------------------

def synthetic_hdri(w=64, h=32, sun_uv=(0.3, 0.69), sun_value=300.0):
    """float32 (h, w, 3), row 0 = bottom (v = 0): a strongly asymmetric sky. Sky above the horizon
    going from warm (u < 0.5) to blue (u > 0.5) and brighter towards the zenith, a dim brown
    ground below, and a 3x2-texel 'sun' of `sun_value` at image uv `sun_uv`."""
    import numpy as np
    v = (np.arange(h) + 0.5) / h
    u = (np.arange(w) + 0.5) / w
    uu, vv = np.meshgrid(u, v)
    img = np.zeros((h, w, 3), np.float32)
    sky = vv >= 0.5
    t = np.clip((vv - 0.5) * 2.0, 0.0, 1.0)
    img[..., 0] = np.where(sky, (0.9 - 0.6 * uu) * (0.4 + 0.6 * t), 0.12)
    img[..., 1] = np.where(sky, 0.5 * (0.4 + 0.6 * t), 0.08)
    img[..., 2] = np.where(sky, (0.3 + 0.8 * uu) * (0.4 + 0.6 * t), 0.05)
    sx, sy = int(sun_uv[0] * w), int(sun_uv[1] * h)
    img[sy:sy + 2, sx:sx + 3, :] = (sun_value, 0.9 * sun_value, 0.75 * sun_value)
    return img


def write_exr(path, rgb):
    """(h, w, 3) float32, row 0 = bottom -> a 32-bit float RGB EXR (EXR row 0 = top)."""
    import numpy as np
    import OpenEXR
    data = np.ascontiguousarray(rgb[::-1].astype(np.float32))
    header = {"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage}
    with OpenEXR.File(header, {"RGB": data}) as f:
        f.write(str(path))


def set_world_environment(sc, image, strength=1.0, projection="EQUIRECTANGULAR",
                          interpolation="Linear", rotation=None, mapping_type="POINT"):
    """World = Background(Environment Texture(image)) x strength; rotation (Euler XYZ, radians)
    adds Texture Coordinate (Generated) -> Mapping in front of the texture."""
    w = bpy.data.worlds.new("EnvWorld")
    sc.world = w
    nt = w.node_tree
    nt.nodes.clear()
    env = nt.nodes.new("ShaderNodeTexEnvironment")
    env.image = image
    env.projection = projection
    env.interpolation = interpolation
    bg = nt.nodes.new("ShaderNodeBackground")
    out = nt.nodes.new("ShaderNodeOutputWorld")
    bg.inputs["Strength"].default_value = float(strength)
    nt.links.new(env.outputs["Color"], bg.inputs["Color"])
    nt.links.new(bg.outputs["Background"], out.inputs["Surface"])
    if rotation is not None:
        tc = nt.nodes.new("ShaderNodeTexCoord")
        mp = nt.nodes.new("ShaderNodeMapping")
        mp.vector_type = mapping_type
        mp.inputs["Rotation"].default_value = tuple(float(r) for r in rotation)
        nt.links.new(tc.outputs["Generated"], mp.inputs["Vector"])
        nt.links.new(mp.outputs["Vector"], env.inputs["Vector"])
    return w
