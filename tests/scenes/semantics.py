# RESTIR test scenes: scene semantics (film exposure, no material, holdout, volume-only).
"""Scenes for the scene-level settings real files use (issue 9, section 5); registered in SCENES
like the library's, so tests/render compares each with Cycles (docs/scene-support.md).

- film_exposure: Cycles' Film > Exposure 3 (a linear multiplier) with a transparent film, so
  the alpha of the background (0) and of surfaces (1) shows that exposure scales RGB only.
- mat_none_default_surface: the standard stage without materials (one empty slot), rendered
  with Cycles' default surface, a Principled BSDF (a Diffuse 0.8 is 7.5 % darker here).
- mat_volume_only: a box whose material has only a Volume output (density 0): Cycles treats the
  surface as transparent, so the box is not seen and casts no shadow.
- mat_holdout: a box with a Holdout shader and a sphere whose object is a holdout: Cycles
  renders RGB 0 and alpha 0 there (even with an opaque film), RESTIR RGB 0 and alpha 1 (warned);
  the RGB is compared, the alpha difference is asserted (tests/render/test_vs_cycles.py).
"""

from __future__ import annotations

import math

import bpy

from .common import (add_box, add_light, add_plane, add_sphere, look_at_matrix, mat_diffuse,
                     mat_emission, new_scene,
                     standard_stage)
from .library import scene


@scene("film_exposure", spp=32, tags=("film", "alpha", "exposure"))
def film_exposure():
    """Film exposure 3 (linear), transparent film: surfaces' RGB x3, alpha as is (0 and 1)."""
    # Black world: the image is the area light's alone (exposure is all that is tested here).
    sc = new_scene(film_transparent=True)
    standard_stage(sc)
    sc.objects["Ground"].scale = (0.35, 0.35, 1.0)  # so the background shows around it
    add_light("AREA", energy=60.0, location=(0.3, 0.5, 2.0), shape="SQUARE", size=0.8)
    sc.cycles.film_exposure = 3.0
    return sc


@scene("mat_none_default_surface", spp=32, tags=("material", "default"))
def mat_none_default_surface():
    """Standard stage with no materials (the ball: an empty slot), lit at a low angle."""
    sc = new_scene()
    standard_stage(sc)
    for ob in sc.objects:
        if ob.type == "MESH":
            ob.data.materials.clear()
    sc.objects["Ball"].data.materials.append(None)  # a slot whose material is None
    # Grazing light on the ground, where the Principled's Fresnel differs most from a Diffuse
    # 0.8 (Cycles: +7.5 % over the image, measured with this scene).
    add_light("AREA", energy=150.0, shape="SQUARE", size=0.8,
              matrix=look_at_matrix((0.0, 2.6, 0.9), (0.0, 0.0, 0.0)))
    add_light("POINT", energy=100.0, location=(1.5, -0.6, 1.2), shadow_soft_size=0.1)
    return sc


def _volume_only_material(name="VolumeOnly"):
    m = bpy.data.materials.new(name)
    nt = m.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    vol = nt.nodes.new("ShaderNodeVolumePrincipled")
    vol.inputs["Density"].default_value = 0.0
    nt.links.new(vol.outputs["Volume"], out.inputs["Volume"])
    return m


@scene("mat_volume_only", spp=32, tags=("material", "volume"))
def mat_volume_only():
    """A box with a Volume-only material (density 0) between the light and the ground."""
    sc = new_scene()
    standard_stage(sc)
    # Above the ground (its bottom face coplanar with the ground would z-fight in Cycles).
    add_box("VolumeBox", size=(0.7, 0.7, 0.6), location=(0.1, 0.3, 0.9),
            rotation=(0, 0, math.radians(15)), material=_volume_only_material())
    add_light("AREA", energy=60.0, location=(0.3, 0.5, 2.0), shape="SQUARE", size=0.8)
    return sc


def _holdout_material(name="Holdout"):
    m = bpy.data.materials.new(name)
    nt = m.node_tree
    nt.nodes.clear()
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    h = nt.nodes.new("ShaderNodeHoldout")
    nt.links.new(h.outputs["Holdout"], out.inputs["Surface"])
    return m


@scene("mat_holdout", spp=32, tags=("material", "holdout"))
def mat_holdout():
    """A Holdout-shader box and a holdout object (sphere): black holes that still cast shadows."""
    sc = new_scene()
    standard_stage(sc)
    sc.objects["Occluder"].data.materials[0] = _holdout_material()
    add_sphere("HoldoutBall", radius=0.25, location=(-0.1, -0.6, 0.6),
               material=mat_diffuse("HoldoutBallMat", (0.8, 0.2, 0.2))).is_holdout = True
    add_light("AREA", energy=60.0, location=(0.3, 0.5, 2.0), shape="SQUARE", size=0.8)
    return sc


def _link_collection(name, members):
    """A collection holding `members` (object, "INCLUDE" | "EXCLUDE"), for light linking. It is
    not linked into the scene: linking reads it, rendering does not."""
    coll = bpy.data.collections.new(name)
    for ob, _ in members:
        coll.objects.link(ob)
    for (ob, state), entry in zip(members, coll.collection_objects):
        entry.light_linking.link_state = state
    return coll


@scene("light_linking", spp=32, tags=("light", "linking"))
def light_linking():
    """Light linking: an area light that lights only the ball (included), a point light that
    lights everything but the box (excluded), and an emissive panel that lights only the box and
    the ground (a nested collection, included through its parent's entry)."""
    sc = new_scene()
    objs = standard_stage(sc)
    key = add_light("AREA", name="Key", energy=90.0, location=(0.3, 0.5, 2.0), shape="SQUARE",
                    size=0.8)
    key.light_linking.receiver_collection = _link_collection("KeyReceivers",
                                                             [(objs["ball"], "INCLUDE")])
    fill = add_light("POINT", name="Fill", energy=60.0, location=(-1.4, -0.8, 1.6),
                     shadow_soft_size=0.15)
    fill.light_linking.receiver_collection = _link_collection("FillReceivers",
                                                              [(objs["box"], "EXCLUDE")])
    panel = add_plane("Panel", size=(0.6, 0.4), location=(1.2, 1.0, 1.3),
                      rotation=(math.radians(-120), 0, math.radians(20)),
                      material=mat_emission("PanelEmission", (1.0, 0.8, 0.5), 8.0))
    outer = bpy.data.collections.new("PanelReceivers")
    inner = bpy.data.collections.new("PanelInner")
    inner.objects.link(objs["box"])
    inner.objects.link(objs["ground"])
    outer.children.link(inner)
    outer.collection_children[0].light_linking.link_state = "INCLUDE"
    panel.light_linking.receiver_collection = outer
    return sc


@scene("shadow_linking", spp=32, tags=("light", "linking", "shadow"))
def shadow_linking():
    """Shadow linking: the box casts no shadow from the area light (excluded blocker), only the
    ball shadows the spot light (the one included blocker), and the point light keeps every
    shadow (no blocker collection)."""
    sc = new_scene()
    objs = standard_stage(sc)
    # A large, near light: BSDF samples towards it are as likely as light samples, so a renderer
    # that stopped its BSDF rays at the unlinked box (and kept their MIS weight) would be dark.
    area = add_light("AREA", name="Key", energy=200.0, location=(-1.3, 1.5, 2.0), shape="SQUARE",
                     size=2.0, rotation=(math.radians(35), math.radians(-30), 0))
    area.light_linking.blocker_collection = _link_collection("KeyBlockers",
                                                             [(objs["box"], "EXCLUDE")])
    spot = add_light("SPOT", name="Spot", energy=120.0, location=(0.9, -1.6, 2.2),
                     rotation=(math.radians(35), 0, math.radians(20)), spot_size=math.radians(70),
                     shadow_soft_size=0.1)
    spot.light_linking.blocker_collection = _link_collection("SpotBlockers",
                                                             [(objs["ball"], "INCLUDE")])
    add_light("POINT", name="Fill", energy=25.0, location=(1.6, 1.4, 1.5), shadow_soft_size=0.2)
    return sc


@scene("light_world_portal", spp=32, tags=("light", "world", "portal"))
def light_world_portal():
    """A world colour seen through an area-light portal over the stage: Cycles samples the world
    through the portal, and the portal (Power 500 W, had it emitted) adds no light of its own."""
    sc = new_scene(world_color=(0.5, 0.6, 0.8), world_strength=1.0)
    standard_stage(sc)
    portal = add_light("AREA", name="Portal", energy=500.0, location=(0.0, 0.4, 2.2),
                       shape="RECTANGLE", size=2.0, size_y=1.5)
    portal.data.cycles.is_portal = True
    return sc


def _ies_text(name, v_angles, h_angles, candela):
    """An LM-63 (type C) profile as a Text datablock; candela(h, v) in degrees (one value at the
    pole v = 0, as a real luminaire has: the area light reads the profile there)."""
    lines = ["IESNA:LM-63-2002", f"[TEST] {name}", "TILT=NONE",
             f"1 1000 1.0 {len(v_angles)} {len(h_angles)} 1 2 0.1 0.1 0.0",
             "1.0 1.0 40"]
    lines.append(" ".join(f"{a:g}" for a in v_angles))
    lines.append(" ".join(f"{a:g}" for a in h_angles))
    for h in h_angles:
        lines.append(" ".join(f"{candela(h, v):.3f}" for v in v_angles))
    t = bpy.data.texts.new(name)
    t.write("\n".join(lines) + "\n")
    return t


def _ies_light(ob, text, strength=1.0):
    """Light node tree: IES Texture (internal text) Fac -> Emission Strength."""
    ld = ob.data
    ld.use_nodes = True
    nt = ld.node_tree
    em = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeEmission")
    ies = nt.nodes.new("ShaderNodeTexIES")
    ies.mode = "INTERNAL"
    ies.ies = text
    ies.inputs["Strength"].default_value = strength
    nt.links.new(ies.outputs["Fac"], em.inputs["Strength"])
    return ob


def _ies_quadrant():
    """A one-quadrant type C profile (mirrored to four), a beam at 25 degrees from the nadir."""
    return _ies_text("quadrant.ies", [0, 10, 20, 30, 40, 50, 60, 70, 80, 90], [0, 30, 60, 90],
                     lambda h, v: 800.0 * math.exp(-((v - 25.0) / 18.0) ** 2)
                     * (1.0 + h / 90.0 * math.sin(math.radians(v))))


@scene("light_ies", spp=32, tags=("light", "ies"))
def light_ies():
    """IES profiles as real luminaires have them: a tilted point light and a spot with a
    one-quadrant profile (mirrored four ways), and an area light with a rotationally symmetric
    one (a single horizontal angle; Cycles reads an area light's profile towards the receiver)."""
    sc = new_scene()
    standard_stage(sc)
    quad = _ies_quadrant()
    round_ = _ies_text("round.ies", [0, 15, 30, 45, 60, 75, 90, 120, 150, 180], [0],
                       lambda h, v: 600.0 * max(0.03, math.cos(math.radians(v))) ** 1.5)
    point = add_light("POINT", name="IESPoint", energy=12.0, location=(-0.4, 0.2, 2.2),
                      rotation=(math.radians(20), 0.0, math.radians(30)), shadow_soft_size=0.1)
    _ies_light(point, quad)
    spot = add_light("SPOT", name="IESSpot", energy=10.0, location=(1.2, -0.8, 2.0),
                     rotation=(math.radians(25), 0.0, math.radians(-40)), spot_size=math.radians(80),
                     shadow_soft_size=0.05)
    _ies_light(spot, quad, strength=1.5)
    area = add_light("AREA", name="IESArea", energy=15.0, location=(0.8, 1.5, 1.8), shape="SQUARE",
                     size=0.5, rotation=(math.radians(-30), 0.0, 0.0))
    _ies_light(area, round_)
    return sc


@scene("light_ies_asymmetric", spp=32, tags=("light", "ies"))
def light_ies_asymmetric():
    """A point light with an asymmetric full-circle profile: a lobe at h = 60 degrees that is
    still strong across the h = 0/360 seam, dark above the horizon."""
    sc = new_scene()
    standard_stage(sc)
    full = _ies_text("full.ies", [0, 15, 30, 45, 60, 75, 90, 105, 120, 150, 180],
                     [0, 45, 90, 135, 180, 225, 270, 315, 360],
                     lambda h, v: (300.0 + 500.0 * math.cos(math.radians(h - 60)) ** 2
                                   * math.sin(math.radians(v)))
                     * max(0.05, math.cos(math.radians(min(v, 100.0))) * 0.9 + 0.1))
    point = add_light("POINT", name="IESPoint", energy=12.0, location=(-0.4, 0.2, 2.2),
                      rotation=(math.radians(20), 0.0, math.radians(30)), shadow_soft_size=0.1)
    _ies_light(point, full)
    return sc


def _camera_ray_split(world, camera_color, camera_strength):
    """Put Cycles' "Is Camera Ray" split in front of the world's output: Mix Shader(fac = Light
    Path > Is Camera Ray, the world's own shader for lighting, a Background for the camera)."""
    nt = world.node_tree
    out = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeOutputWorld")
    lighting = out.inputs["Surface"].links[0].from_socket
    lp = nt.nodes.new("ShaderNodeLightPath")
    mix = nt.nodes.new("ShaderNodeMixShader")
    cam = nt.nodes.new("ShaderNodeBackground")
    cam.inputs["Color"].default_value = (*camera_color, 1.0)
    cam.inputs["Strength"].default_value = camera_strength
    nt.links.new(lp.outputs["Is Camera Ray"], mix.inputs[0])
    nt.links.new(lighting, mix.inputs[1])
    nt.links.new(cam.outputs["Background"], mix.inputs[2])
    nt.links.new(mix.outputs["Shader"], out.inputs["Surface"])


@scene("world_camera_ray", spp=32, tags=("light", "world", "camera-ray"))
def world_camera_ray():
    """Cycles' "Is Camera Ray" world split: an HDRI lights the stage, the camera sees a flat
    orange backdrop (strength 2) where it sees the sky."""
    import os
    from .common import set_world_environment, synthetic_hdri, write_exr
    from .library import _env_dir
    sc = new_scene()
    path = os.path.join(_env_dir(), "world_camera_ray.exr")
    write_exr(path, synthetic_hdri())
    img = bpy.data.images.load(path, check_existing=False)
    img.colorspace_settings.name = "Linear Rec.709"
    w = set_world_environment(sc, img, strength=1.2)
    _camera_ray_split(w, (1.0, 0.45, 0.1), 2.0)
    standard_stage(sc)
    sc.objects["Ground"].scale = (0.4, 0.4, 1.0)  # the backdrop shows around it
    return sc
