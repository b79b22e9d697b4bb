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

from .common import (add_box, add_light, add_sphere, look_at_matrix, mat_diffuse, new_scene,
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
