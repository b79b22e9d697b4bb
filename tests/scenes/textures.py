# RESTIR test scenes with image textures on surfaces (docs/textures.md), registered in SCENES.
"""Small scenes whose materials read generated images through Image Texture nodes:

- tex_surfaces: a ground with an 8-bit sRGB checker (external PNG, Closest, Mapping scale 3,
  Repeat); a Principled ball with an sRGB gradient on Base Color (Linear) and a packed Non-Color
  gradient on Roughness; a metallic ball whose Roughness and Metallic come from the G and B
  channels of one Non-Color image (Separate Color) and whose Base Color is Cubic; a box whose
  image file is missing (magenta in Cycles).
- tex_clip_extend: two walls showing the checker through a Mapping that scales it to half size
  about the centre, one with Clip (black around it), one with Extend (border texels stretched).
- tex_emission: lit only by textured emitters: a panel whose Emission shader's Color is the sRGB
  checker (Closest, Mapping scale 2), a Principled ball with an sRGB gradient on Emission Color,
  and a Mix of a Diffuse and an Emission shader (strength 6) on a Non-Color ramp (Linear, Repeat:
  the wrap seam blends the two ends). Float images are left out: Cycles 5.0 interpolates them
  differently from its 8-bit images near steps of the texel values (docs/textures.md).

Every image is written to a fresh temporary directory by the builder (the RESTIR render runs in a
child process that builds the scene again).
"""

from __future__ import annotations

import math
import os
import tempfile

import bmesh
import bpy
import numpy as np

from .common import _mesh_object, add_light, add_persp_camera, new_scene
from .library import scene

MISSING_PATH = "/nonexistent/restir-missing-texture.png"


def _save_png(name, rgba_u8, directory):
    """An 8-bit RGBA PNG on disk, loaded back as a FILE image (rows bottom to top)."""
    h, w, _ = rgba_u8.shape
    im = bpy.data.images.new(name + "_gen", w, h, alpha=True)
    im.pixels.foreach_set((rgba_u8.astype(np.float32) / 255.0).reshape(-1))
    path = os.path.join(directory, name + ".png")
    im.filepath_raw = path
    im.file_format = "PNG"
    im.save()
    bpy.data.images.remove(im)
    return bpy.data.images.load(path)


def checker_rgba(n=8):
    y, x = np.mgrid[0:n, 0:n]
    odd = ((x + y) % 2).astype(bool)
    img = np.zeros((n, n, 4), np.uint8)
    img[..., 3] = 255
    img[odd] = (200, 60, 40, 255)
    img[~odd] = (40, 120, 200, 255)
    img[0, 0] = (250, 250, 250, 255)  # one marked corner texel (orientation)
    return img


def gradient_rgba(w=16, h=4, lo=30, hi=230, channels=(0, 1, 2)):
    img = np.zeros((h, w, 4), np.uint8)
    img[..., 3] = 255
    ramp = np.linspace(lo, hi, w).round().astype(np.uint8)
    for c in channels:
        img[..., c] = ramp[None, :]
    return img


def _uv_quad(name, size, location, rotation, material):
    """A quad with UVs (0, 0)..(1, 1) from its -x-y corner to its +x+y corner."""
    bm = bmesh.new()
    uv = bm.loops.layers.uv.new("UVMap")
    sx, sy = size[0] / 2.0, size[1] / 2.0
    vs = [bm.verts.new(v) for v in ((-sx, -sy, 0), (sx, -sy, 0), (sx, sy, 0), (-sx, sy, 0))]
    f = bm.faces.new(vs)
    for loop, t in zip(f.loops, ((0, 0), (1, 0), (1, 1), (0, 1))):
        loop[uv].uv = t
    ob = _mesh_object(name, bm, material)
    ob.location = location
    ob.rotation_euler = rotation
    return ob


def _uv_sphere(name, radius, location, material):
    bm = bmesh.new()
    bm.loops.layers.uv.new("UVMap")
    bmesh.ops.create_uvsphere(bm, u_segments=32, v_segments=16, radius=radius, calc_uvs=True)
    ob = _mesh_object(name, bm, material, smooth=True)
    ob.location = location
    return ob


def _uv_box(name, size, location, material):
    bm = bmesh.new()
    bm.loops.layers.uv.new("UVMap")
    bmesh.ops.create_cube(bm, size=1.0, calc_uvs=True)
    bmesh.ops.scale(bm, vec=size, verts=bm.verts)
    ob = _mesh_object(name, bm, material)
    ob.location = location
    return ob


def _material(name, shader="ShaderNodeBsdfPrincipled"):
    m = bpy.data.materials.new(name)
    nt = m.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    out.target = "ALL"
    bsdf = nt.nodes.new(shader)
    if shader == "ShaderNodeBsdfDiffuse":
        bsdf.inputs["Roughness"].default_value = 0.0
    nt.links.new(bsdf.outputs[0], out.inputs["Surface"])
    return m, bsdf


def _image_node(m, image, interpolation="Linear", extension="REPEAT", mapping=None):
    """An Image Texture node; mapping = (location, scale) adds a Point Mapping fed by UV."""
    nt = m.node_tree
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = image
    tex.interpolation = interpolation
    tex.extension = extension
    if mapping is not None:
        mp = nt.nodes.new("ShaderNodeMapping")
        mp.vector_type = "POINT"
        mp.inputs["Location"].default_value = mapping[0]
        mp.inputs["Scale"].default_value = mapping[1]
        tc = nt.nodes.new("ShaderNodeTexCoord")
        nt.links.new(tc.outputs["UV"], mp.inputs["Vector"])
        nt.links.new(mp.outputs["Vector"], tex.inputs["Vector"])
    return tex


def _lights():
    add_light("AREA", energy=80.0, location=(-0.8, 0.8, 2.2), shape="SQUARE", size=0.8,
              rotation=(math.radians(-20), math.radians(-15), 0))
    add_light("POINT", energy=150.0, location=(1.5, -0.6, 1.8), shadow_soft_size=0.1)


@scene("tex_surfaces", spp=32, tags=("material", "texture"))
def tex_surfaces():
    """Image textures: sRGB checker ground (Closest, Mapping), textured Base Color / Roughness /
    Metallic balls, a missing image (magenta)."""
    sc = new_scene()
    d = tempfile.mkdtemp(prefix="restir-tex-")
    checker = _save_png("checker", checker_rgba(), d)              # external file
    grad = _save_png("gradient", gradient_rgba(), d)               # sRGB colour gradient
    rough = _save_png("rough", gradient_rgba(lo=40, hi=220), d)    # packed, Non-Color
    rough.colorspace_settings.name = "Non-Color"
    rough.pack()
    orm_px = gradient_rgba(lo=60, hi=200, channels=(1,))
    orm_px[..., 2] = np.where(np.arange(16) < 8, 0, 255)[None, :]  # metallic: left 0, right 1
    orm = _save_png("orm", orm_px, d)
    orm.colorspace_settings.name = "Non-Color"

    ground, gb = _material("Ground", "ShaderNodeBsdfDiffuse")
    t = _image_node(ground, checker, "Closest", "REPEAT", mapping=((0.0, 0.0, 0.0), (3.0, 3.0, 1.0)))
    ground.node_tree.links.new(t.outputs["Color"], gb.inputs["Color"])
    _uv_quad("Ground", (8.0, 8.0), (0.0, 0.0, 0.0), (0, 0, 0), ground)

    ball, bb = _material("BallA")
    t = _image_node(ball, grad, "Linear")
    ball.node_tree.links.new(t.outputs["Color"], bb.inputs["Base Color"])
    t = _image_node(ball, rough, "Linear")
    ball.node_tree.links.new(t.outputs["Color"], bb.inputs["Roughness"])
    _uv_sphere("BallA", 0.4, (-0.6, 0.0, 0.4), ball)

    metal, mb = _material("BallB")
    t = _image_node(metal, grad, "Cubic")
    metal.node_tree.links.new(t.outputs["Color"], mb.inputs["Base Color"])
    t = _image_node(metal, orm, "Closest")
    sep = metal.node_tree.nodes.new("ShaderNodeSeparateColor")
    metal.node_tree.links.new(t.outputs["Color"], sep.inputs["Color"])
    metal.node_tree.links.new(sep.outputs["Green"], mb.inputs["Roughness"])
    metal.node_tree.links.new(sep.outputs["Blue"], mb.inputs["Metallic"])
    _uv_sphere("BallB", 0.4, (0.4, -0.2, 0.4), metal)

    missing_img = bpy.data.images.new("missing", 4, 4)
    missing_img.source = "FILE"
    missing_img.filepath = MISSING_PATH
    miss, xb = _material("Missing", "ShaderNodeBsdfDiffuse")
    t = _image_node(miss, missing_img)
    miss.node_tree.links.new(t.outputs["Color"], xb.inputs["Color"])
    _uv_box("MissingBox", (0.5, 0.5, 0.5), (1.3, 0.8, 0.25), miss)

    _lights()
    add_persp_camera(sc)
    return sc


@scene("tex_clip_extend", spp=32, tags=("material", "texture"))
def tex_clip_extend():
    """The checker at half size about the centre of two walls: Clip (black around) and Extend."""
    sc = new_scene()
    d = tempfile.mkdtemp(prefix="restir-tex-")
    checker = _save_png("checker", checker_rgba(), d)
    floor, fb = _material("Floor", "ShaderNodeBsdfDiffuse")
    fb.inputs["Color"].default_value = (0.5, 0.5, 0.5, 1.0)
    _uv_quad("Floor", (8.0, 8.0), (0.0, 0.0, 0.0), (0, 0, 0), floor)
    # s = 2 u - 0.5: the image covers the middle half of each wall.
    for name, ext, x in (("Clip", "CLIP", -0.8), ("Extend", "EXTEND", 0.8)):
        m, b = _material(name, "ShaderNodeBsdfDiffuse")
        t = _image_node(m, checker, "Linear", ext, mapping=((-0.5, -0.5, 0.0), (2.0, 2.0, 1.0)))
        m.node_tree.links.new(t.outputs["Color"], b.inputs["Color"])
        _uv_quad(name, (1.4, 1.4), (x, 0.3, 0.75), (math.radians(90), 0, 0), m)
    _lights()
    add_persp_camera(sc)
    return sc


@scene("tex_emission", spp=64, tags=("material", "texture", "emission"))
def tex_emission():
    """Lit only by textured emitters: an sRGB checker panel (Emission shader), a ball with a
    gradient on the Principled Emission Color, a Mix of Diffuse and a ramp-textured Emission."""
    sc = new_scene()
    d = tempfile.mkdtemp(prefix="restir-tex-")
    checker = _save_png("checker", checker_rgba(), d)
    grad = _save_png("gradient", gradient_rgba(), d)
    ramp_px = np.zeros((4, 8, 4), np.uint8)
    ramp_px[..., 3] = 255
    ramp_px[..., 0] = np.linspace(10, 250, 8).round().astype(np.uint8)[None, :]  # red ramps up
    ramp_px[..., 2] = np.linspace(240, 5, 8).round().astype(np.uint8)[None, :]   # blue ramps down
    ramp_px[..., 1] = 60
    ramp = _save_png("ramp", ramp_px, d)
    ramp.colorspace_settings.name = "Non-Color"

    floor, fb = _material("Floor", "ShaderNodeBsdfDiffuse")
    fb.inputs["Color"].default_value = (0.6, 0.6, 0.6, 1.0)
    _uv_quad("Floor", (8.0, 8.0), (0.0, 0.0, 0.0), (0, 0, 0), floor)

    panel, pe = _material("Panel", "ShaderNodeEmission")
    pe.inputs["Strength"].default_value = 4.0
    t = _image_node(panel, checker, "Closest", "REPEAT", mapping=((0.0, 0.0, 0.0), (2.0, 2.0, 1.0)))
    panel.node_tree.links.new(t.outputs["Color"], pe.inputs["Color"])
    _uv_quad("Panel", (1.6, 0.9), (-0.5, 0.9, 0.9), (math.radians(70), 0, math.radians(10)), panel)

    ball, bb = _material("Ball")
    bb.inputs["Base Color"].default_value = (0.5, 0.5, 0.5, 1.0)
    bb.inputs["Emission Strength"].default_value = 3.0
    t = _image_node(ball, grad, "Linear")
    ball.node_tree.links.new(t.outputs["Color"], bb.inputs["Emission Color"])
    _uv_sphere("Ball", 0.35, (0.9, 0.1, 0.45), ball)

    m = bpy.data.materials.new("MixHDR")
    nt = m.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    mix = nt.nodes.new("ShaderNodeMixShader")
    mix.inputs["Fac"].default_value = 0.6
    dif = nt.nodes.new("ShaderNodeBsdfDiffuse")
    dif.inputs["Roughness"].default_value = 0.0
    em = nt.nodes.new("ShaderNodeEmission")
    em.inputs["Strength"].default_value = 6.0
    t = _image_node(m, ramp, "Linear", "REPEAT")
    nt.links.new(t.outputs["Color"], em.inputs["Color"])
    nt.links.new(dif.outputs[0], mix.inputs[1])
    nt.links.new(em.outputs[0], mix.inputs[2])
    nt.links.new(mix.outputs[0], out.inputs["Surface"])
    _uv_quad("Strip", (1.8, 0.3), (0.2, -0.9, 0.02), (0, 0, math.radians(-15)), m)

    add_persp_camera(sc)
    return sc


__all__ = ["tex_surfaces", "tex_clip_extend", "tex_emission", "checker_rgba", "gradient_rgba"]


def bumps_normal_rgba(n=32, cells=4, slope=0.6):
    """A tangent-space normal map (8-bit, Non-Color) of a grid of smooth bumps: normal
    (-dh/du, -dh/dv, 1) normalised, stored as (n + 1) / 2."""
    y, x = (np.mgrid[0:n, 0:n] + 0.5) / n
    hx = np.sin(2 * np.pi * cells * x) * slope
    hy = np.cos(2 * np.pi * cells * y) * slope * 0.7
    nx, ny, nz = -hx, -hy, np.ones_like(hx)
    ln = np.sqrt(nx * nx + ny * ny + nz * nz)
    img = np.zeros((n, n, 4), np.uint8)
    for c, comp in enumerate((nx / ln, ny / ln, nz / ln)):
        img[..., c] = np.clip(np.round((comp + 1.0) * 0.5 * 255.0), 0, 255).astype(np.uint8)
    img[..., 3] = 255
    return img


@scene("tex_normal_map", spp=32, tags=("material", "texture", "normal-map"))
def tex_normal_map():
    """Tangent-space normal maps (Normal Map node, Non-Color PNG): a Diffuse ground (strength 1,
    the quad rotated so that its tangent frame is not the world's), a glossy Principled smooth
    ball (strength 0.7) and a flat-shaded box whose faces see the map from six tangent frames."""
    sc = new_scene()
    d = tempfile.mkdtemp(prefix="restir-nmap-")
    bumps = _save_png("bumps", bumps_normal_rgba(), d)
    bumps.colorspace_settings.name = "Non-Color"

    def normal_mapped(m, bsdf, strength, scale):
        t = _image_node(m, bumps, "Linear", "REPEAT", mapping=((0.0, 0.0, 0.0), (scale, scale, 1.0)))
        nm = m.node_tree.nodes.new("ShaderNodeNormalMap")
        nm.inputs["Strength"].default_value = strength
        m.node_tree.links.new(t.outputs["Color"], nm.inputs["Color"])
        m.node_tree.links.new(nm.outputs["Normal"], bsdf.inputs["Normal"])

    ground, gb = _material("NGround", "ShaderNodeBsdfDiffuse")
    gb.inputs["Color"].default_value = (0.7, 0.7, 0.7, 1.0)
    normal_mapped(ground, gb, 1.0, 3.0)
    _uv_quad("Ground", (8.0, 8.0), (0.0, 0.0, 0.0), (0, 0, math.radians(30)), ground)

    ball, bb = _material("NBall")
    bb.inputs["Base Color"].default_value = (0.6, 0.3, 0.2, 1.0)
    bb.inputs["Roughness"].default_value = 0.35
    normal_mapped(ball, bb, 0.7, 2.0)
    _uv_sphere("Ball", 0.45, (-0.5, 0.1, 0.45), ball)

    box, xb = _material("NBox", "ShaderNodeBsdfDiffuse")
    xb.inputs["Color"].default_value = (0.3, 0.5, 0.7, 1.0)
    normal_mapped(box, xb, 1.0, 1.0)
    _uv_box("Box", (0.6, 0.6, 0.6), (0.7, -0.3, 0.3), box)

    _lights()
    add_persp_camera(sc)
    return sc


def leaf_mask_rgba(n=32):
    """An 8-bit RGBA leaf: green where a lobed disk is (alpha 255), transparent elsewhere (alpha 0,
    colour left red so that a renderer that ignored alpha would show it)."""
    y, x = (np.mgrid[0:n, 0:n] + 0.5) / n - 0.5
    r = np.sqrt(x * x + y * y)
    ang = np.arctan2(y, x)
    inside = r < 0.28 + 0.12 * np.cos(5 * ang)
    img = np.zeros((n, n, 4), np.uint8)
    img[..., 0] = 220
    img[inside] = (40, 170, 60, 255)
    return img


@scene("tex_alpha", spp=32, tags=("material", "texture", "alpha"))
def tex_alpha():
    """Principled Alpha: a leaf cut out of a quad by its image's alpha (binary, Closest), standing
    over the ground and casting its shape as a shadow, and a pane of constant alpha 0.4 whose
    shadow and look are a 60/40 mix (camera, shadow and BSDF rays pass it stochastically)."""
    sc = new_scene()
    sc["cycles_transparent_bounces"] = 16  # Cycles passes transparency only with these bounces
    d = tempfile.mkdtemp(prefix="restir-alpha-")
    leaf_img = _save_png("leaf", leaf_mask_rgba(), d)

    ground, gb = _material("AGround", "ShaderNodeBsdfDiffuse")
    gb.inputs["Color"].default_value = (0.75, 0.75, 0.75, 1.0)
    _uv_quad("Ground", (8.0, 8.0), (0.0, 0.0, 0.0), (0, 0, 0), ground)

    leaf, lb = _material("Leaf")
    t = _image_node(leaf, leaf_img, "Closest", "CLIP")
    leaf.node_tree.links.new(t.outputs["Color"], lb.inputs["Base Color"])
    leaf.node_tree.links.new(t.outputs["Alpha"], lb.inputs["Alpha"])
    _uv_quad("Leaf", (1.2, 1.2), (-0.5, 0.4, 0.75), (math.radians(70), 0, math.radians(15)), leaf)

    pane, pb = _material("Pane")
    pb.inputs["Base Color"].default_value = (0.2, 0.4, 0.9, 1.0)
    pb.inputs["Alpha"].default_value = 0.4
    _uv_quad("Pane", (0.9, 0.9), (0.8, -0.2, 0.6), (math.radians(-60), 0, math.radians(-20)), pane)

    _lights()
    add_persp_camera(sc)
    return sc
