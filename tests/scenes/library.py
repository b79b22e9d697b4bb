# RESTIR test scenes: the scripted scene library and its registry (SCENES).
"""Scene builders. Each builder resets the bpy session, builds one small scene and returns it.

    from tests.scenes import SCENES, SCENE_INFO
    sc = SCENES["light_point_r0"]()        # bpy.types.Scene, ready to render
    SCENE_INFO["light_point_r0"].spp       # Cycles samples per render chosen for the tests

Every scene is direct-lighting-only material (the harness renders with 0 bounces), small
(64x48 unless the scene tests the camera), and exposed so that lit pixels are ~0.05-5.
Most scenes use `standard_stage`: an 8x8 m ground plane (Diffuse 0.8), a box occluder and a
diffuse ball, seen by a 35 mm perspective camera from (0, -4.6, 3) -- so shadows are tested.

Analytic scenes (`analytic_*`) instead look straight down with an orthographic camera at a white
(albedo 1) Diffuse plane; `SCENE_INFO[name].expected(sc)` returns the expected (h, w) radiance
image computed from `tests.scenes.analytic`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Optional

import bpy
from mathutils import Vector

from . import analytic as an
from .common import (
    DEFAULT_FILTER, add_box, add_grid_points, add_icosphere, add_light, add_ortho_camera,
    add_persp_camera, add_plane, add_sphere, link, look_at_matrix, mat_diffuse, mat_emission,
    mat_diffuse_glossy, mat_glossy, mat_principled, new_scene, set_meta, set_world_environment, standard_stage, synthetic_hdri,
    write_exr,
)


@dataclass
class SceneInfo:
    name: str
    builder: Callable[[], "bpy.types.Scene"]
    spp: int = 32                      # Cycles samples per test render (<= ~2 s per render)
    tags: tuple = ()
    description: str = ""
    expected: Optional[Callable] = None  # analytic scenes: f(scene) -> (h, w) expected radiance
    notes: dict = field(default_factory=dict)

    @property
    def channels(self):
        """Channels the comparisons test: RGB, plus alpha where the film is transparent."""
        return (0, 1, 2, 3) if "alpha" in self.tags else (0, 1, 2)


SCENES: dict = {}
SCENE_INFO: dict = {}


def scene(name, spp=32, tags=(), expected=None):
    def deco(fn):
        info = SceneInfo(name, fn, spp, tuple(tags), (fn.__doc__ or "").strip().split("\n")[0],
                         expected)

        def build():
            sc = fn()
            set_meta(sc, name=name, spp=spp, tags=list(tags))
            return sc

        build.__name__ = fn.__name__
        build.__doc__ = fn.__doc__
        info.builder = build
        SCENES[name] = build
        SCENE_INFO[name] = info
        return build
    return deco


# ============================================================================================
# Light types (standard stage: ground + occluder box + ball)
# ============================================================================================

@scene("light_point_r0", spp=16, tags=("light", "point"))
def light_point_r0():
    """Point light, radius 0 (delta light: hard shadows)."""
    sc = new_scene()
    standard_stage(sc)
    add_light("POINT", energy=300.0, location=(0.4, 0.6, 2.2), shadow_soft_size=0.0)
    return sc


@scene("light_point_soft", spp=32, tags=("light", "point"))
def light_point_soft():
    """Point light, radius 0.25, use_soft_falloff=True (Blender default)."""
    sc = new_scene()
    standard_stage(sc)
    add_light("POINT", energy=300.0, location=(0.4, 0.6, 2.2), shadow_soft_size=0.25,
              use_soft_falloff=True)
    return sc


@scene("light_point_sphere", spp=32, tags=("light", "point"))
def light_point_sphere():
    """Point light, radius 0.25, use_soft_falloff=False (true sphere light)."""
    sc = new_scene()
    standard_stage(sc)
    add_light("POINT", energy=300.0, location=(0.4, 0.6, 2.2), shadow_soft_size=0.25,
              use_soft_falloff=False)
    return sc


@scene("light_spot_blend", spp=16, tags=("light", "spot"))
def light_spot_blend():
    """Spot light r=0, 70 deg cone, blend 0.4, aimed obliquely at the occluder."""
    sc = new_scene()
    standard_stage(sc)
    m = look_at_matrix((1.6, 1.4, 2.6), (-0.2, -0.1, 0.0))
    add_light("SPOT", energy=600.0, matrix=m, shadow_soft_size=0.0,
              spot_size=math.radians(70.0), spot_blend=0.4)
    return sc


@scene("light_spot_radius", spp=32, tags=("light", "spot"))
def light_spot_radius():
    """Spot light radius 0.2 (soft shadows), 60 deg cone, blend 0.15, cone edge in view."""
    sc = new_scene()
    standard_stage(sc)
    m = look_at_matrix((-1.4, 1.2, 2.4), (0.2, -0.3, 0.0))
    add_light("SPOT", energy=600.0, matrix=m, shadow_soft_size=0.2,
              spot_size=math.radians(60.0), spot_blend=0.15)
    return sc


def _area_scene(shape, size, size_y=None, energy=120.0, scale=(1, 1, 1), rot=(0, 0, 0),
                location=(0.3, 0.5, 2.0)):
    sc = new_scene()
    standard_stage(sc)
    props = dict(shape=shape, size=size)
    if size_y is not None:
        props["size_y"] = size_y
    add_light("AREA", energy=energy, location=location, rotation=rot, scale=scale, **props)
    return sc


@scene("light_area_square", spp=32, tags=("light", "area"))
def light_area_square():
    """Square area light 1.0 m, facing down."""
    return _area_scene("SQUARE", 1.0)


@scene("light_area_rect", spp=32, tags=("light", "area"))
def light_area_rect():
    """Rectangle area light 1.6 x 0.4 m, tilted 20 deg about X."""
    return _area_scene("RECTANGLE", 1.6, 0.4, rot=(math.radians(20), 0, 0))


@scene("light_area_disk", spp=32, tags=("light", "area"))
def light_area_disk():
    """Disk area light, diameter 1.0 m, facing down."""
    return _area_scene("DISK", 1.0)


@scene("light_area_ellipse", spp=32, tags=("light", "area"))
def light_area_ellipse():
    """Ellipse area light 1.4 x 0.5 m, rotated 30 deg about Z and tilted 15 deg."""
    return _area_scene("ELLIPSE", 1.4, 0.5, rot=(math.radians(15), 0, math.radians(30)))


@scene("light_area_nonuniform", spp=32, tags=("light", "area", "scale"))
def light_area_nonuniform():
    """Rectangle area light 0.8 x 0.6 with NON-UNIFORM object scale (1.8, 0.5, 1.3), rotated."""
    return _area_scene("RECTANGLE", 0.8, 0.6, scale=(1.8, 0.5, 1.3),
                       rot=(math.radians(-15), math.radians(10), math.radians(35)))


@scene("light_area_spread", spp=64, tags=("light", "area", "spread"))
def light_area_spread():
    """Area lights with Spread: a 1.2 m square at 50 deg, tilted 25 deg, and a 0.8 m disk at 20 deg
    (Cycles' soft-box falloff: the floor is lit only within the cone around each normal)."""
    sc = _area_scene("SQUARE", 1.2, rot=(math.radians(25), 0, 0))
    bpy.data.objects["Area"].data.spread = math.radians(50.0)
    add_light("AREA", name="Disk", energy=60.0, location=(-0.9, -0.3, 1.4), shape="DISK", size=0.8)
    bpy.data.objects["Disk"].data.spread = math.radians(20.0)
    return sc


@scene("light_sun_angle0", spp=8, tags=("light", "sun"))
def light_sun_angle0():
    """Sun, angle 0 (hard shadows), strength 2.5, 50 deg elevation."""
    sc = new_scene()
    standard_stage(sc)
    add_light("SUN", energy=2.5, rotation=(math.radians(40), 0, math.radians(30)), angle=0.0)
    return sc


@scene("light_sun_angle5", spp=32, tags=("light", "sun"))
def light_sun_angle5():
    """Sun, angle 5 deg (soft shadows), strength 2.5, 50 deg elevation."""
    sc = new_scene()
    standard_stage(sc)
    add_light("SUN", energy=2.5, rotation=(math.radians(40), 0, math.radians(-30)),
              angle=math.radians(5.0))
    return sc


@scene("light_mesh_emission", spp=32, tags=("light", "mesh", "emission"))
def light_mesh_emission():
    """Emissive quad (Emission shader, strength 30), 0.6 x 0.6 m, facing down, visible."""
    sc = new_scene()
    standard_stage(sc)
    add_plane("EmitQuad", size=(0.6, 0.6), location=(0.2, 0.7, 1.8),
              rotation=(math.radians(180 + 25), 0, 0),
              material=mat_emission("Emit", (1.0, 0.9, 0.75), 30.0))
    return sc


@scene("light_mesh_principled", spp=32, tags=("light", "mesh", "emission"))
def light_mesh_principled():
    """Emissive sphere via Principled BSDF emission (strength 8, dark base), floating."""
    sc = new_scene()
    standard_stage(sc)
    add_sphere("EmitBall", radius=0.2, location=(0.0, 0.6, 1.4), segments=24, rings=12,
               material=mat_principled("PrinEmit", base=(0.05, 0.05, 0.05), roughness=0.5,
                                       emission=(0.9, 0.95, 1.0), emission_strength=8.0))
    return sc


@scene("light_mesh_nonuniform", spp=32, tags=("light", "mesh", "scale"))
def light_mesh_nonuniform():
    """Emissive sphere (Emission shader, strength 6) with NON-UNIFORM scale (2.0, 0.6, 0.5)."""
    sc = new_scene()
    standard_stage(sc)
    add_sphere("EmitEllipsoid", radius=0.25, location=(0.1, 0.7, 1.5), segments=24, rings=12,
               scale=(2.0, 0.6, 0.5), rotation=(0, 0, math.radians(20)),
               material=mat_emission("EmitE", (1.0, 0.85, 0.7), 6.0))
    return sc


@scene("light_world", spp=32, tags=("light", "world"))
def light_world():
    """World colour only (uniform background 0.5/0.6/0.8): ambient occlusion-like shading."""
    sc = new_scene(world_color=(0.5, 0.6, 0.8), world_strength=1.0)
    standard_stage(sc)
    return sc


def _env_dir():
    import os
    import tempfile
    d = os.path.join(tempfile.gettempdir(), f"restir-env-{os.getpid()}")
    os.makedirs(d, exist_ok=True)
    return d


def _env_stage(sc):
    standard_stage(sc, camera=False)
    # A glossy ball too (BSDF sampling of the map through MIS), and a camera that sees the sky
    # above the horizon (the lookup convention on camera rays).
    add_sphere("GlossBall", radius=0.3, location=(-0.2, -1.0, 0.3),
               material=mat_principled("Gloss", base=(0.9, 0.9, 0.9), roughness=0.25, metallic=1.0))
    add_persp_camera(sc, location=(0.0, -4.6, 1.1), target=(0.0, 0.0, 0.6))


@scene("world_env_map", spp=32, tags=("light", "world", "environment"))
def world_env_map():
    """World Environment Texture: a synthetic asymmetric HDRI (.exr, linear) with a bright sun,
    bilinear, rotated 40 deg about Z by a Mapping node, strength 1.5."""
    import os
    sc = new_scene()
    path = os.path.join(_env_dir(), "world_env_map.exr")
    write_exr(path, synthetic_hdri())
    img = bpy.data.images.load(path, check_existing=False)
    img.colorspace_settings.name = "Linear Rec.709"
    set_world_environment(sc, img, strength=1.5, rotation=(0.0, 0.0, math.radians(40.0)))
    _env_stage(sc)
    return sc


@scene("world_env_mirror_ball", spp=32, tags=("light", "world", "environment"))
def world_env_mirror_ball():
    """World Environment Texture, mirror ball projection, closest texels, an 8-bit sRGB PNG."""
    import os

    import numpy as np
    sc = new_scene()
    n = 48
    # Ball image: colour by the ball's x/z, a bright patch off-centre; in (0, 1] for 8 bits.
    x = (np.arange(n) + 0.5) / n
    xx, zz = np.meshgrid(x, x)
    px = np.ones((n, n, 4), np.float32)
    px[..., 0] = 0.2 + 0.8 * xx
    px[..., 1] = 0.3 + 0.4 * zz
    px[..., 2] = 1.0 - 0.7 * xx
    px[30:36, 10:16, :3] = 1.0
    img = bpy.data.images.new("MirrorBall", n, n, alpha=False)
    img.pixels.foreach_set(px.ravel())
    path = os.path.join(_env_dir(), "world_env_mirror_ball.png")
    img.filepath_raw = path
    img.file_format = "PNG"
    img.save()
    bpy.data.images.remove(img)
    img = bpy.data.images.load(path, check_existing=False)
    img.colorspace_settings.name = "sRGB"
    set_world_environment(sc, img, strength=2.0, projection="MIRROR_BALL", interpolation="Closest")
    _env_stage(sc)
    return sc


@scene("geo_smooth_boxes_area", spp=32, tags=("geometry", "smooth", "area"))
def geo_smooth_boxes_area():
    """Smooth-shaded boxes (Shade Smooth: each corner normal is the diagonal of three faces) under
    a rectangle light from the side, so their lit faces see it at grazing angles: the bundled demo
    scene's case (its boxes are built with polygons.add, which Blender 5 leaves smooth)."""
    sc = new_scene()
    add_plane("Ground", size=(8.0, 8.0), material=mat_diffuse("Ground", (0.55, 0.55, 0.55)))
    stone = mat_diffuse("Stone", (0.7, 0.65, 0.55))
    for i, (x, y, h) in enumerate(((-0.9, 0.4, 1.2), (0.2, 0.0, 0.7), (1.0, 0.6, 1.6))):
        ob = add_box(f"Box{i}", size=(0.6, 0.6, h), location=(x, y, h / 2.0),
                     rotation=(0, 0, math.radians(20 * i)), material=stone)
        ob.data.shade_smooth()
    add_light("AREA", energy=300.0, location=(2.5, -1.0, 1.8), rotation=(0, math.radians(70), 0),
              shape="RECTANGLE", size=2.0, size_y=0.5)
    add_persp_camera(sc)
    return sc


@scene("geo_smooth_boxes_principled", spp=32, tags=("geometry", "smooth", "principled"))
def geo_smooth_boxes_principled():
    """geo_smooth_boxes_area with Principled boxes (a rough dielectric, a metal, a glossy
    dielectric) and a point light on the other side: the glossy lobes at a smooth normal that
    faces away from the viewer (zero in Cycles) and the diffuse base's layering weight there."""
    sc = new_scene()
    add_plane("Ground", size=(8.0, 8.0), material=mat_diffuse("Ground", (0.55, 0.55, 0.55)))
    mats = (mat_principled("Plastic", (0.7, 0.3, 0.2), roughness=0.6),
            mat_principled("Metal", (0.9, 0.7, 0.4), roughness=0.35, metallic=1.0),
            mat_principled("Glossy", (0.2, 0.4, 0.7), roughness=0.15))
    for i, (x, y, h) in enumerate(((-0.9, 0.4, 1.2), (0.2, 0.0, 0.7), (1.0, 0.6, 1.6))):
        ob = add_box(f"Box{i}", size=(0.6, 0.6, h), location=(x, y, h / 2.0),
                     rotation=(0, 0, math.radians(25 * i + 10)), material=mats[i])
        ob.data.shade_smooth()
    add_light("AREA", energy=300.0, location=(2.5, -1.0, 1.8), rotation=(0, math.radians(70), 0),
              shape="RECTANGLE", size=2.0, size_y=0.5)
    add_light("POINT", energy=200.0, location=(-2.0, -1.5, 1.2), shadow_soft_size=0.1)
    add_persp_camera(sc)
    return sc


@scene("light_visible", spp=32, tags=("light", "visibility"))
def light_visible():
    """Lights with Object.visible_camera=True (default False): a sphere light and a disk seen."""
    sc = new_scene()
    standard_stage(sc)
    pt = add_light("POINT", energy=150.0, location=(0.9, 0.8, 1.4), shadow_soft_size=0.15,
                   use_soft_falloff=False)
    # disk tilted towards the camera (area lights are one-sided: seen only from the front)
    ar = add_light("AREA", energy=40.0, shape="DISK", size=0.5,
                   matrix=look_at_matrix((-0.9, 1.0, 1.6), (0.0, -4.6, 3.0)))
    for ob in (pt, ar):
        ob.visible_camera = True
    return sc


# ============================================================================================
# Materials (lit by one area light + one point light)
# ============================================================================================

def _material_scene(make_materials):
    sc = new_scene()
    materials = make_materials()  # after the reset, which frees all datablocks
    standard_stage(sc, occluder=False)
    add_box("Occluder", size=(0.5, 0.5, 0.7), location=(-1.2, 0.9, 0.35),
            material=mat_diffuse("OccluderMat", (0.75, 0.45, 0.3)))
    xs = [-0.9, 0.0, 0.9][:len(materials)]
    for i, (x, m) in enumerate(zip(xs, materials)):
        add_sphere(f"Sphere{i}", radius=0.4, location=(x, 0.0, 0.4), material=m)
    add_light("AREA", energy=80.0, location=(-0.8, 0.8, 2.2), shape="SQUARE", size=0.8,
              rotation=(math.radians(-20), math.radians(-15), 0))
    add_light("POINT", energy=150.0, location=(1.5, -0.6, 1.8), shadow_soft_size=0.1)
    return sc


@scene("mat_diffuse", spp=32, tags=("material",))
def mat_diffuse_scene():
    """Three Diffuse BSDF spheres (white, red, green) on the ground."""
    return _material_scene(lambda: [mat_diffuse("White", (0.9, 0.9, 0.9)),
                                    mat_diffuse("Red", (0.8, 0.15, 0.1)),
                                    mat_diffuse("Green", (0.15, 0.7, 0.2))])


@scene("mat_principled_dielectric", spp=32, tags=("material", "principled"))
def mat_principled_dielectric():
    """Principled dielectric spheres, roughness 0.3 / 0.45 / 0.6 (specular highlights)."""
    return _material_scene(lambda: [
        mat_principled("Diel03", base=(0.7, 0.2, 0.15), roughness=0.3),
        mat_principled("Diel045", base=(0.2, 0.5, 0.7), roughness=0.45),
        mat_principled("Diel06", base=(0.8, 0.8, 0.8), roughness=0.6)])


@scene("mat_principled_metal", spp=32, tags=("material", "principled"))
def mat_principled_metal():
    """Principled metallic spheres: gold r0.3, copper r0.45, steel r0.6."""
    return _material_scene(lambda: [
        mat_principled("Gold", base=(1.0, 0.78, 0.34), roughness=0.3, metallic=1.0),
        mat_principled("Copper", base=(0.95, 0.64, 0.54), roughness=0.45, metallic=1.0),
        mat_principled("Steel", base=(0.56, 0.57, 0.58), roughness=0.6, metallic=1.0)])


def _rough_principled(distribution):
    # White-ish and rough, where the two distributions differ most (white furnace, docs/testing.md
    # Cycles fact 9: GGX loses ~19 % on a white metal at roughness 0.6, Multiscatter ~0 %).
    return [mat_principled("RoughMetal", base=(0.9, 0.9, 0.85), roughness=0.8, metallic=1.0,
                           distribution=distribution),
            mat_principled("RoughDiel", base=(0.8, 0.8, 0.8), roughness=0.8,
                           distribution=distribution),
            mat_principled("RoughDielRed", base=(0.7, 0.25, 0.2), roughness=1.0,
                           distribution=distribution)]


@scene("mat_principled_ggx", spp=32, tags=("material", "principled"))
def mat_principled_ggx():
    """Principled set to GGX (single scattering, Blender 2.8-3.x files): white metal r0.8, white
    dielectric r0.8, red dielectric r1.0."""
    return _material_scene(lambda: _rough_principled("GGX"))


@scene("mat_principled_multi_ggx", spp=32, tags=("material", "principled"))
def mat_principled_multi_ggx():
    """mat_principled_ggx with Multiscatter GGX (the default): the same spheres brighter."""
    return _material_scene(lambda: _rough_principled("MULTI_GGX"))


@scene("mat_principled_metal_colour", spp=32, tags=("material", "principled"))
def mat_principled_metal_colour():
    """Rough (0.8) Multiscatter GGX metals of saturated colours: gold-like, copper-like, blue. The
    bounces between microfacets multiply the colour, so Cycles' energy compensation is per channel
    (F_ms from each channel's average Fresnel); one factor from the Fresnel's luminance failed here
    (tile p 1e-62, 20 outlier pixels, max ratio 1.20)."""
    return _material_scene(lambda: [
        mat_principled("Gold", base=(0.95, 0.65, 0.2), roughness=0.8, metallic=1.0),
        mat_principled("Copper", base=(0.9, 0.45, 0.3), roughness=0.6, metallic=1.0),
        mat_principled("BlueMetal", base=(0.2, 0.35, 0.9), roughness=0.9, metallic=1.0)])


@scene("mat_principled_ggx_furnace", spp=64, tags=("material", "principled"))
def mat_principled_ggx_furnace():
    """White furnace (white world, no lights): white GGX dielectrics r1.0 and r0.6 seen from
    above. Cycles darkens the diffuse base by an energy-preserving albedo also for GGX, so these
    reflect 2.8 % / 1 % less than they receive (docs/testing.md fact 9); a base darkened by the
    GGX lobe's own albedo would come out at ~1.0."""
    sc = new_scene(res=(48, 24), world_color=(1.0, 1.0, 1.0))
    for i, rough in enumerate((1.0, 0.6)):
        add_sphere(f"Ball{i}", radius=0.5, location=(-0.55 + 1.1 * i, 0.0, 0.0), segments=64,
                   rings=32, material=mat_principled(f"White{i}", base=(1.0, 1.0, 1.0),
                                                     roughness=rough, distribution="GGX"))
    add_ortho_camera(sc, location=(0.0, 0.0, 2.0), ortho_scale=2.3)
    return sc


@scene("mat_glossy", spp=32, tags=("material", "glossy"))
def mat_glossy_scene():
    """Glossy BSDF spheres: gold Multiscatter GGX r0.25, white Multiscatter r0.8, blue GGX r0.5."""
    return _material_scene(lambda: [
        mat_glossy("GlossGold", color=(1.0, 0.78, 0.34), roughness=0.25),
        mat_glossy("GlossWhite", color=(0.9, 0.9, 0.9), roughness=0.8),
        mat_glossy("GlossBlue", color=(0.3, 0.5, 0.9), roughness=0.5, distribution="GGX")])


@scene("mat_diffuse_rough", spp=32, tags=("material",))
def mat_diffuse_rough_scene():
    """Oren-Nayar: Diffuse BSDF roughness 0.5 (white) and 1.0 (red), Principled Diffuse
    Roughness 1.0 (green dielectric r0.5)."""
    return _material_scene(lambda: [
        mat_diffuse("RoughWhite", (0.9, 0.9, 0.9), roughness=0.5),
        mat_diffuse("RoughRed", (0.8, 0.15, 0.1), roughness=1.0),
        mat_principled("RoughGreen", base=(0.15, 0.7, 0.2), roughness=0.5, diffuse_roughness=1.0)])


@scene("mat_diffuse_glossy", spp=32, tags=("material", "glossy"))
def mat_diffuse_glossy_scene():
    """Mix/Add of a Diffuse and a Glossy node: red diffuse + white Multiscatter r0.2 (Mix Fac
    0.3), Glossy first with a gold GGX r0.4 over rough blue diffuse (Fac 0.6 to the diffuse),
    and an Add of a dark green diffuse and a grey r0.3 glossy."""
    return _material_scene(lambda: [
        mat_diffuse_glossy("MixRedWhite", diffuse=(0.8, 0.15, 0.1), glossy=(0.9, 0.9, 0.9), fac=0.3,
                           roughness=0.2),
        mat_diffuse_glossy("MixGoldBlue", diffuse=(0.1, 0.2, 0.7), glossy=(1.0, 0.78, 0.34), fac=0.4,
                           roughness=0.4, distribution="GGX", glossy_first=True, diffuse_roughness=0.6),
        mat_diffuse_glossy("AddGreenGrey", diffuse=(0.1, 0.4, 0.15), glossy=(0.4, 0.4, 0.4),
                           roughness=0.3, add=True)])


@scene("mat_emission", spp=32, tags=("material", "emission"))
def mat_emission_scene():
    """Pure Emission objects: a glowing sphere (seen directly, also a light) + a diffuse one."""
    return _material_scene(lambda: [mat_emission("Glow", (1.0, 0.5, 0.2), 2.0),
                                    mat_diffuse("White", (0.9, 0.9, 0.9)),
                                    mat_emission("GlowBlue", (0.2, 0.4, 1.0), 1.5)])


# ============================================================================================
# Instancing
# ============================================================================================

@scene("inst_collection", spp=32, tags=("instancing",))
def inst_collection():
    """Three collection instances (empties) of {lamp post: box + emissive cap + point light}."""
    sc = new_scene()
    standard_stage(sc, occluder=False)
    coll = bpy.data.collections.new("LampPost")  # not linked to the scene: only instanced
    add_box("Post", size=(0.15, 0.15, 0.8), location=(0, 0, 0.4),
            material=mat_diffuse("PostMat", (0.6, 0.6, 0.6)), collection=coll)
    add_plane("Cap", size=(0.3, 0.3), location=(0, 0, 1.0), rotation=(math.pi, 0, 0),
              material=mat_emission("CapEmit", (1.0, 0.8, 0.5), 15.0), collection=coll)
    add_light("POINT", name="PostLight", energy=60.0, location=(0.25, 0, 0.9),
              shadow_soft_size=0.05, collection=coll)
    for i, (x, y, rz, s) in enumerate([(-1.2, 0.5, 0, 1.0), (0.0, 1.2, 40, 1.2),
                                       (1.1, 0.1, 100, 0.8)]):
        e = link(bpy.data.objects.new(f"LampInst{i}", None))
        e.instance_type = "COLLECTION"
        e.instance_collection = coll
        e.location = (x, y, 0)
        e.rotation_euler = (0, 0, math.radians(rz))
        e.scale = (s, s, s)
    add_light("AREA", energy=20.0, location=(0, -1.0, 3.0), shape="SQUARE", size=1.5)
    return sc


def _geonodes_instance_on_points(obj, instance_obj, scale=(1.0, 1.0, 1.0), rotation_z=0.0):
    ng = bpy.data.node_groups.new("InstanceOnPoints", "GeometryNodeTree")
    ng.interface.new_socket(name="Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    ng.interface.new_socket(name="Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    gin = ng.nodes.new("NodeGroupInput")
    gout = ng.nodes.new("NodeGroupOutput")
    info = ng.nodes.new("GeometryNodeObjectInfo")
    info.inputs["Object"].default_value = instance_obj
    info.transform_space = "ORIGINAL"
    iop = ng.nodes.new("GeometryNodeInstanceOnPoints")
    iop.inputs["Scale"].default_value = scale
    iop.inputs["Rotation"].default_value = (0.0, 0.0, rotation_z)
    ng.links.new(gin.outputs["Geometry"], iop.inputs["Points"])
    ng.links.new(info.outputs["Geometry"], iop.inputs["Instance"])
    ng.links.new(iop.outputs["Instances"], gout.inputs["Geometry"])
    mod = obj.modifiers.new("GN", "NODES")
    mod.node_group = ng
    return mod


@scene("inst_geonodes", spp=32, tags=("instancing",))
def inst_geonodes():
    """Geometry-nodes Instance on Points: 3x2 emissive ellipsoids + 3x2 boxes (not realised)."""
    sc = new_scene()
    standard_stage(sc, occluder=False)
    # Source objects, hidden from render (only their instances render).
    glow = add_icosphere("GlowSrc", radius=0.12, subdiv=2, location=(0, 0, -5),
                         material=mat_emission("GlowMat", (1.0, 0.75, 0.45), 12.0))
    box = add_box("BoxSrc", size=(0.25, 0.25, 0.25), location=(0, 0, -5),
                  material=mat_diffuse("BoxMat", (0.7, 0.7, 0.3)))
    for o in (glow, box):
        o.hide_render = True
    pts_a = add_grid_points("GlowPoints", nx=3, ny=2, spacing=0.9, z=1.1)
    _geonodes_instance_on_points(pts_a, glow, scale=(1.6, 1.0, 0.7), rotation_z=0.5)
    pts_b = add_grid_points("BoxPoints", nx=3, ny=2, spacing=0.9, z=0.125)
    pts_b.location = (0.3, 0.2, 0)
    _geonodes_instance_on_points(pts_b, box, rotation_z=0.3)
    add_light("AREA", energy=15.0, location=(0, -1.0, 3.0), shape="SQUARE", size=1.5)
    return sc


# ============================================================================================
# Cameras
# ============================================================================================

@scene("cam_persp_shift", spp=32, tags=("camera",))
def cam_persp_shift():
    """Perspective camera, 72x48, sensor fit VERTICAL (24 mm), lens 28 mm, shift (0.12, -0.08)."""
    sc = new_scene(res=(72, 48))
    standard_stage(sc, camera=False)
    add_persp_camera(sc, location=(1.2, -4.2, 2.6), target=(0.0, 0.0, 0.3), lens=28.0,
                     sensor_fit="VERTICAL", sensor_height=24.0, sensor_width=30.0,
                     shift=(0.12, -0.08))
    add_light("AREA", energy=120.0, location=(0.3, 0.5, 2.0), shape="DISK", size=0.8)
    return sc


@scene("cam_ortho", spp=32, tags=("camera",))
def cam_ortho():
    """Orthographic camera, 48x64 portrait, ortho_scale 5, oblique view, shift (0.05, 0)."""
    sc = new_scene(res=(48, 64))
    standard_stage(sc, camera=False)
    add_ortho_camera(sc, location=(3.0, -3.0, 3.5), target=(0.0, 0.0, 0.3), ortho_scale=5.0,
                     shift=(0.05, 0.0))
    add_light("AREA", energy=120.0, location=(0.3, 0.5, 2.0), shape="SQUARE", size=0.8)
    return sc


# ============================================================================================
# Film: pixel filters and transparency
# ============================================================================================

def _filter_scene(pixel_filter):
    """Emissive shapes with sharp edges over black, seen straight on by an ortho camera: a
    vertical edge exactly on a pixel boundary, a slanted edge and a small disk. The image is the
    pixel filter's edge response (Cycles' widths: docs/testing.md fact 7)."""
    sc = new_scene(res=(48, 32), pixel_filter=pixel_filter)
    add_plane("HalfPlane", size=(20.0, 20.0), location=(10.0, 0.0, 0.0),
              material=mat_emission("E1", (1.0, 0.9, 0.8), 1.5))
    add_plane("Slanted", size=(1.2, 0.9), location=(-1.5, 0.45, 0.01),
              rotation=(0.0, 0.0, math.radians(23.0)),
              material=mat_emission("E2", (0.6, 0.8, 1.0), 2.0))
    add_sphere("Dot", radius=0.18, location=(-1.0, -0.8, 0.2), segments=24, rings=12,
               material=mat_emission("E3", (1.0, 0.5, 0.3), 3.0))
    add_ortho_camera(sc, location=(0.0, 0.0, 2.0), ortho_scale=4.8)  # 0.1 m per pixel
    return sc


@scene("film_filter_blackman_harris", spp=256, tags=("film", "filter"))
def film_filter_blackman_harris():
    """Pixel filter Blackman-Harris 1.5 (Cycles default; support +-1.5 px) on sharp edges."""
    return _filter_scene(("BLACKMAN_HARRIS", 1.5))


@scene("film_filter_gaussian", spp=256, tags=("film", "filter"))
def film_filter_gaussian():
    """Pixel filter Gaussian 1.5 (support +-2.25 px) on sharp edges."""
    return _filter_scene(("GAUSSIAN", 1.5))


@scene("film_filter_box", spp=256, tags=("film", "filter"))
def film_filter_box():
    """Pixel filter Box 1.0 (plain pixel-area average) on sharp edges."""
    return _filter_scene(("BOX", 1.0))


def _film_transparent(world=True, area=True):
    sc = new_scene(world_color=(0.35, 0.4, 0.5) if world else (0.0, 0.0, 0.0), film_transparent=True)
    standard_stage(sc)
    sc.objects["Ground"].scale = (0.35, 0.35, 1.0)  # so the background shows around it
    if area:
        add_light("AREA", energy=60.0, location=(0.3, 0.5, 2.0), shape="SQUARE", size=0.8)
    return sc


@scene("film_transparent", spp=32, tags=("film", "alpha"))
def film_transparent():
    """film_transparent=True, coloured world: background alpha 0 (RGB 0), the world still lights."""
    return _film_transparent()


# Its two lights one at a time: Cycles' image of film_transparent is not the sum of these two
# (docs/testing.md, section 8); each alone must match, and RESTIR's sum must be its two-light image
# (test_vs_cycles.py::test_film_transparent_is_the_sum_of_its_lights).
@scene("film_transparent_world", spp=32, tags=("film", "alpha"))
def film_transparent_world():
    """film_transparent with the world as the only light."""
    return _film_transparent(area=False)


@scene("film_transparent_area", spp=32, tags=("film", "alpha"))
def film_transparent_area():
    """film_transparent with the area light as the only light (black world)."""
    return _film_transparent(world=False)


# ============================================================================================
# Analytic scenes: straight-down ortho camera at z=1 over a white (albedo 1) Diffuse plane,
# the light above the camera (cameras are not occluders; the light is never in view).
# ============================================================================================

ANALYTIC_RES = (48, 36)
ANALYTIC_ORTHO = 4.0
ANALYTIC_HEIGHT = 2.0


def _analytic_base():
    sc = new_scene(res=ANALYTIC_RES)
    add_plane("Receiver", size=(12.0, 12.0), material=mat_diffuse("White", (1.0, 1.0, 1.0)))
    add_ortho_camera(sc, location=(0.0, 0.0, 1.0), ortho_scale=ANALYTIC_ORTHO)
    return sc


def _light_params(sc, name):
    ob = sc.objects[name]
    return ob, ob.data


def _expected_from(radiance_fn):
    """Wrap f(scene, x, y) -> radiance into f(scene) -> expected image (row 0 = bottom)."""
    def expected(sc):
        bpy.context.view_layer.update()  # matrix_world is stale until the depsgraph evaluates
        res = (sc.render.resolution_x, sc.render.resolution_y)
        cam = sc.camera
        ftype = sc.cycles.pixel_filter_type if hasattr(sc, "cycles") else DEFAULT_FILTER[0]
        fwidth = sc.cycles.filter_width if hasattr(sc, "cycles") else sc.render.filter_size
        return an.expected_ortho_image(lambda x, y: radiance_fn(sc, x, y), res,
                                       cam.data.ortho_scale, tuple(cam.location[:2]),
                                       (ftype, fwidth))
    return expected


def _exp_point(sc, x, y):
    ob, ld = _light_params(sc, "Light")
    return an.irradiance_point(ld.energy, ob.location.z, x, y, tuple(ob.location[:2])) / math.pi


def _exp_sphere(sc, x, y):
    ob, ld = _light_params(sc, "Light")
    return an.irradiance_sphere(ld.energy, ld.shadow_soft_size, ob.location.z, x, y,
                                tuple(ob.location[:2])) / math.pi


def _exp_soft(sc, x, y):
    ob, ld = _light_params(sc, "Light")
    return an.irradiance_soft_point(ld.energy, ld.shadow_soft_size, ob.location.z, x, y,
                                    tuple(ob.location[:2])) / math.pi


def _exp_disk(sc, x, y):
    ob, ld = _light_params(sc, "Light")
    a = an.area_of_shape("DISK", ld.size)
    return an.irradiance_disk(an.area_radiance(ld.energy, a), ld.size / 2.0, ob.location.z,
                              x, y, tuple(ob.location[:2])) / math.pi


def _exp_rect(sc, x, y):
    ob, ld = _light_params(sc, "Light")
    a = an.area_of_shape("RECTANGLE", ld.size, ld.size_y)
    return an.irradiance_rect(an.area_radiance(ld.energy, a), ld.size, ld.size_y,
                              ob.location.z, x, y, tuple(ob.location[:2])) / math.pi


def _exp_ellipse(sc, x, y):
    ob, ld = _light_params(sc, "Light")
    a = an.area_of_shape("ELLIPSE", ld.size, ld.size_y)
    return an.irradiance_ellipse_numeric(an.area_radiance(ld.energy, a), ld.size, ld.size_y,
                                         ob.location.z, x, y, tuple(ob.location[:2])) / math.pi


def _exp_sun(sc, x, y):
    ob, ld = _light_params(sc, "Light")
    d = ob.matrix_world.to_3x3() @ Vector((0, 0, -1))  # direction the sun shines
    elev = math.degrees(math.asin(-d.z))
    return an.irradiance_sun(ld.energy, elev, x.shape) / math.pi


@scene("analytic_point", spp=8, tags=("analytic",), expected=_expected_from(_exp_point))
def analytic_point():
    """Point light r=0, P=150 W at height 2 over a white plane: pixel = P h / (4 pi^2 r^3)."""
    sc = _analytic_base()
    add_light("POINT", name="Light", energy=150.0, location=(0.3, -0.2, ANALYTIC_HEIGHT),
              shadow_soft_size=0.0)
    return sc


@scene("analytic_sphere", spp=16, tags=("analytic",), expected=_expected_from(_exp_sphere))
def analytic_sphere():
    """Sphere light (point r=0.4, soft falloff off), P=150 W at height 2: same E as a point."""
    sc = _analytic_base()
    add_light("POINT", name="Light", energy=150.0, location=(0.3, -0.2, ANALYTIC_HEIGHT),
              shadow_soft_size=0.4, use_soft_falloff=False)
    return sc


@scene("analytic_point_soft", spp=16, tags=("analytic",), expected=_expected_from(_exp_soft))
def analytic_point_soft():
    """Point r=0.4, soft falloff (default), P=150 W at height 2: E = P cos/(4 pi (R^2+D^2))."""
    sc = _analytic_base()
    add_light("POINT", name="Light", energy=150.0, location=(0.3, -0.2, ANALYTIC_HEIGHT),
              shadow_soft_size=0.4, use_soft_falloff=True)
    return sc


@scene("analytic_disk", spp=16, tags=("analytic",), expected=_expected_from(_exp_disk))
def analytic_disk():
    """Disk area light, diameter 1.2 m, P=60 W, at height 2 facing down (exact form factor)."""
    sc = _analytic_base()
    add_light("AREA", name="Light", energy=60.0, location=(-0.2, 0.1, ANALYTIC_HEIGHT),
              shape="DISK", size=1.2)
    return sc


@scene("analytic_rect", spp=16, tags=("analytic",), expected=_expected_from(_exp_rect))
def analytic_rect():
    """Rectangle area light 1.5 x 0.5 m, P=60 W, at height 2 facing down (Lambert polygon)."""
    sc = _analytic_base()
    add_light("AREA", name="Light", energy=60.0, location=(0.2, 0.1, ANALYTIC_HEIGHT),
              shape="RECTANGLE", size=1.5, size_y=0.5)
    return sc


@scene("analytic_rect_linked", spp=16, tags=("analytic", "linking"), expected=_expected_from(_exp_rect))
def analytic_rect_linked():
    """A large rectangle light (3 x 2 m, P=120 W, height 2) over the white plane, seen through a
    slab between it and the plane that is excluded from its blockers (shadow linking), plus a
    point light linked to light the slab only (light linking): the plane's image is the bare
    rectangle's closed form. The light is large so that its BSDF samples carry much of the MIS
    weight, which a renderer would lose at the slab (the camera at height 1 sees under the slab)."""
    sc = _analytic_base()
    light = add_light("AREA", name="Light", energy=120.0, location=(0.2, 0.1, ANALYTIC_HEIGHT),
                      shape="RECTANGLE", size=3.0, size_y=2.0)
    slab = add_plane("Slab", size=(8.0, 8.0), location=(0.0, 0.0, 1.5),
                     material=mat_diffuse("SlabMat", (0.5, 0.5, 0.5)))
    blockers = bpy.data.collections.new("LightBlockers")
    blockers.objects.link(slab)
    blockers.collection_objects[0].light_linking.link_state = "EXCLUDE"
    light.light_linking.blocker_collection = blockers
    other = add_light("POINT", name="SlabOnly", energy=400.0, location=(0.5, -0.3, 1.2),
                      shadow_soft_size=0.1)
    receivers = bpy.data.collections.new("SlabOnlyReceivers")
    receivers.objects.link(slab)
    other.light_linking.receiver_collection = receivers
    return sc


@scene("analytic_ellipse", spp=16, tags=("analytic",), expected=_expected_from(_exp_ellipse))
def analytic_ellipse():
    """Ellipse area light 1.6 x 0.6 m, P=60 W, at height 2 facing down (numerical integral)."""
    sc = _analytic_base()
    add_light("AREA", name="Light", energy=60.0, location=(0.0, 0.0, ANALYTIC_HEIGHT),
              shape="ELLIPSE", size=1.6, size_y=0.6)
    return sc


@scene("analytic_sun", spp=8, tags=("analytic",), expected=_expected_from(_exp_sun))
def analytic_sun():
    """Sun S=2, angle 2 deg, 60 deg elevation, over a white plane: pixel = S sin(60 deg)/pi."""
    sc = _analytic_base()
    add_light("SUN", name="Light", energy=2.0, rotation=(math.radians(30), 0, math.radians(20)),
              angle=math.radians(2.0))
    return sc
