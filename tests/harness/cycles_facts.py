# RESTIR test harness: small scripted Cycles renders establishing Cycles 5.0 behaviour to match.
"""Run: .venv/bin/python -m tests.harness.cycles_facts      (prints one JSON line per fact)

Each `fact_*` function builds a tiny scene, renders it with Cycles through the harness (direct
light only, no denoising, ...) and returns a dict of measured numbers. tests/render/
test_cycles_facts.py turns them into assertions; docs/testing.md "Cycles facts measured" records
the values. All images are bottom-row-first (Blender order).
"""

from __future__ import annotations

import json
import math
import sys

import bpy
import numpy as np

from tests.harness.cycles import render_cycles
from tests.scenes import analytic as an
from tests.scenes.common import (
    add_light, add_ortho_camera, add_persp_camera, add_plane, add_sphere, look_at_matrix,
    mat_diffuse, mat_emission, mat_principled, new_scene,
)

SPP = 64


def _rgb(out):
    return out["Combined"][..., :3].astype(np.float64)


def _lum(out):
    return _rgb(out).mean(axis=-1)


# --------------------------------------------------------------------------------------------
# 1. Which lights are visible to camera rays by default?
# --------------------------------------------------------------------------------------------

def _light_view(kind, radius=0.3, back=False, visible=None, **props):
    """Camera on the -Y axis looking at a light at the origin (lights face the camera)."""
    sc = new_scene(res=(48, 48))
    add_persp_camera(sc, location=(0.0, -4.0, 0.0), target=(0.0, 0.0, 0.0), lens=50.0)
    # Lights emit along local -Z. Rotating -90 deg about X maps -Z to -Y (towards the camera).
    rot = (math.radians(90.0 if back else -90.0), 0.0, 0.0)
    energy = {"SUN": 1.0}.get(kind, 100.0)
    if kind in ("POINT", "SPOT"):
        props.setdefault("shadow_soft_size", radius)
    if kind == "AREA":
        props.setdefault("size", 2 * radius)
    if kind == "SPOT":
        props.setdefault("spot_size", math.radians(90.0))
    if kind == "SUN":
        props.setdefault("angle", math.radians(10.0))
    ob = add_light(kind, energy=energy, location=(0, 0, 0), rotation=rot, **props)
    default_visible = bool(ob.visible_camera)
    if visible is not None:
        ob.visible_camera = visible
    out = render_cycles(sc, 16, 1)
    lum = _lum(out)
    return {"max": float(lum.max()), "lit_pixels": int((lum > 1e-3).sum()),
            "center": float(lum[23:25, 23:25].mean()), "default_visible_camera": default_visible}


def fact_light_visibility():
    res = {}
    res["point_r0"] = _light_view("POINT", radius=0.0)
    res["point_r0.3_soft"] = _light_view("POINT", use_soft_falloff=True)
    res["point_r0.3_sphere"] = _light_view("POINT", use_soft_falloff=False)
    res["spot_r0.3"] = _light_view("SPOT")
    res["area_front"] = _light_view("AREA", shape="SQUARE")
    res["area_back"] = _light_view("AREA", shape="SQUARE", back=True)
    res["sun_angle10"] = _light_view("SUN")
    # the same with Object.visible_camera switched on
    res["on:point_r0.3_soft"] = _light_view("POINT", use_soft_falloff=True, visible=True)
    res["on:point_r0.3_sphere"] = _light_view("POINT", use_soft_falloff=False, visible=True)
    res["on:spot_r0.3"] = _light_view("SPOT", visible=True)
    res["on:area_front"] = _light_view("AREA", shape="SQUARE", visible=True)
    res["on:area_back"] = _light_view("AREA", shape="SQUARE", back=True, visible=True)
    res["on:sun_angle10"] = _light_view("SUN", visible=True)
    # Default of a light added the UI way (operator), not only via bpy.data.objects.new
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.object.light_add(type="POINT")
    res["operator_light_visible_camera"] = bool(bpy.context.active_object.visible_camera)
    # expected radiances for the visible ones
    res["expected_point_radiance"] = an.sphere_radiance(100.0, 0.3)
    res["expected_area_radiance"] = an.area_radiance(100.0, 0.36)
    return res


# --------------------------------------------------------------------------------------------
# 2. Is the point light radius scaled by the object's scale?
# --------------------------------------------------------------------------------------------

def fact_point_radius_scale():
    res = {}
    for tag, r, s in (("r0.2_s1", 0.2, 1.0), ("r0.2_s2", 0.2, 2.0), ("r0.4_s1", 0.4, 1.0)):
        sc = new_scene(res=(48, 48))
        add_persp_camera(sc, location=(0.0, -4.0, 0.0), target=(0.0, 0.0, 0.0), lens=50.0)
        ob = add_light("POINT", energy=100.0, location=(0, 0, 0), scale=(s, s, s),
                       shadow_soft_size=r, use_soft_falloff=False)
        ob.visible_camera = True  # lights are invisible to the camera by default
        # and a receiver close to the light: irradiance depends on the radius only through
        # visibility/horizon, so use the visible disk size as the measure.
        lum = _lum(render_cycles(sc, 16, 1))
        res[tag] = {"lit_pixels": int((lum > 1e-3).sum()),
                    "center": float(lum[23:25, 23:25].mean()),
                    "expected_radiance_unscaled_r": an.sphere_radiance(100.0, r)}
    return res


def fact_area_scale():
    """Area light, 0.5 m square, seen from the front: radiance P/(pi A), A from the SCALED size."""
    res = {}
    for tag, scale in (("s1", (1, 1, 1)), ("s2x", (2, 1, 1)), ("s2x_3z", (2, 1, 3))):
        sc = new_scene(res=(48, 48))
        add_persp_camera(sc, location=(0.0, -4.0, 0.0), target=(0.0, 0.0, 0.0), lens=50.0)
        ob = add_light("AREA", energy=100.0, location=(0, 0, 0), rotation=(math.radians(-90), 0, 0),
                       scale=scale, shape="SQUARE", size=0.5)
        ob.visible_camera = True
        lum = _lum(render_cycles(sc, 16, 1))
        res[tag] = {"center": float(lum[23:25, 23:25].mean()),
                    "lit_pixels": int((lum > 1e-3).sum()),
                    "expected": an.area_radiance(100.0, 0.25 * abs(scale[0] * scale[1]))}
    return res


# --------------------------------------------------------------------------------------------
# 3. Does a spot light's cone follow the object's non-uniform scale?
# --------------------------------------------------------------------------------------------

def _spot_footprint(scale, size_deg=60.0, blend=0.0):
    sc = new_scene(res=(64, 64))
    add_plane("Floor", size=(12, 12), material=mat_diffuse("W", (1, 1, 1)))
    add_ortho_camera(sc, location=(0, 0, 1.0), ortho_scale=6.0)
    add_light("SPOT", energy=500.0, location=(0, 0, 2.0), scale=scale, shadow_soft_size=0.0,
              spot_size=math.radians(size_deg), spot_blend=blend)
    lum = _lum(render_cycles(sc, 16, 1))
    c = lum[31:33, 31:33].mean()
    mask = lum > 1e-3 * c  # lit footprint (blend 0: hard cone edge)
    px = 6.0 / 64
    cols = np.where(mask.any(axis=0))[0]
    rows = np.where(mask.any(axis=1))[0]
    row, col = lum[32, :], lum[:, 32]
    return {"center": float(c), "profile_x": [round(float(v), 3) for v in row[32::2]],
            "profile_y": [round(float(v), 3) for v in col[32::2]],
            "half_width_x": float((cols.max() - cols.min() + 1) * px / 2) if cols.size else 0.0,
            "half_width_y": float((rows.max() - rows.min() + 1) * px / 2) if rows.size else 0.0}


def fact_spot_scale():
    return {"unscaled": _spot_footprint((1, 1, 1)), "scale_2_1_1": _spot_footprint((2, 1, 1)),
            "scale_1_1_3": _spot_footprint((1, 1, 3)),
            "expected_half_width": 2.0 * math.tan(math.radians(30.0)),
            "expected_center_unscaled": an.irradiance_point(500.0, 2.0, 0.0, 0.0) / math.pi}


# --------------------------------------------------------------------------------------------
# 4./5. One-sidedness of area lights and emissive meshes
# --------------------------------------------------------------------------------------------

def _floor_under(emitter, facing_down=True, view_back=False):
    """Floor irradiance (centre pixel radiance, albedo 1) under an emitter at height 1, and what
    a camera sees looking at the emitter's top (back when facing down)."""
    res = {}
    for which in ("floor", "view"):
        sc = new_scene(res=(32, 32))
        add_plane("Floor", size=(12, 12), material=mat_diffuse("W", (1, 1, 1)))
        rot = (0.0, 0.0, 0.0) if facing_down else (math.pi, 0.0, 0.0)
        if emitter == "area":
            add_light("AREA", energy=50.0, location=(0, 0, 1.0), rotation=rot, shape="SQUARE",
                      size=0.5)
        else:
            # plane normal is +Z; flip it so that "facing_down" means the normal points down.
            prot = (math.pi, 0.0, 0.0) if facing_down else (0.0, 0.0, 0.0)
            add_plane("Emit", size=(0.5, 0.5), location=(0, 0, 1.0), rotation=prot,
                      material=mat_emission("E", (1, 1, 1), 10.0))
        if which == "floor":
            add_ortho_camera(sc, location=(0, 0, 0.5), ortho_scale=2.0)
        else:  # camera above, looking down at the emitter's top side
            add_ortho_camera(sc, location=(0, 0, 3.0), ortho_scale=2.0)
        lum = _lum(render_cycles(sc, 512, 1))
        res[which] = float(lum[15:17, 15:17].mean())
    return res


def fact_sidedness():
    area_down = _floor_under("area", True)
    area_up = _floor_under("area", False)
    mesh_down = _floor_under("mesh", True)
    mesh_up = _floor_under("mesh", False)
    # expected floor value for a 0.5 m square of radiance L at height 1 (centre)
    l_area = an.area_radiance(50.0, 0.25)

    def centre(L):  # same 2x2 centre pixels, filter-averaged, as measured
        img = an.expected_ortho_image(
            lambda x, y: an.irradiance_rect(L, 0.5, 0.5, 1.0, x, y) / math.pi, (32, 32), 2.0)
        return float(img[15:17, 15:17].mean())
    e_area, e_mesh = centre(l_area), centre(10.0)
    return {"area_facing_floor": area_down, "area_facing_away": area_up,
            "mesh_normal_to_floor": mesh_down, "mesh_normal_away": mesh_up,
            "expected_floor_area": e_area, "expected_floor_mesh": e_mesh,
            "area_radiance": l_area}


# --------------------------------------------------------------------------------------------
# 6. Depth pass
# --------------------------------------------------------------------------------------------

def fact_depth():
    sc = new_scene(res=(64, 48))
    d = 5.0
    add_plane("Wall", size=(40, 40), location=(0, d, 0), rotation=(math.radians(90), 0, 0),
              material=mat_diffuse("W", (0.5, 0.5, 0.5)))
    cam = add_persp_camera(sc, location=(0, 0, 0), target=(0, 1, 0), lens=18.0)
    out = render_cycles(sc, 4, 1, passes=("Combined", "Depth"))
    # background: the same camera turned away from the wall
    cam.matrix_world = look_at_matrix((0, 0, 0), (0, -1, 0))
    bg = render_cycles(sc, 4, 1, passes=("Combined", "Depth"))["Depth"][..., 0]
    z = out["Depth"][..., 0].astype(np.float64)
    # corner pixel centre direction
    w, h = 64, 48
    fx = cam.data.sensor_width / cam.data.lens  # full width / focal, sensor fit AUTO (width)
    u = (0.5 - w / 2) / w * fx
    v = (0.5 - h / 2) / w * fx
    dist_corner = d * math.sqrt(1 + u * u + v * v)
    return {"center": float(z[23:25, 31:33].mean()), "corner": float(z[0, 0]),
            "plane_distance": d, "ray_distance_at_corner": dist_corner,
            "background_depth": float(np.median(bg)),
            "depth_is": "view-axis z" if abs(float(z[0, 0]) - d) < 1e-3
            else ("ray distance" if abs(float(z[0, 0]) - dist_corner) < 1e-3 else "other")}


# --------------------------------------------------------------------------------------------
# 7. Pixel filter: defaults and edge response
# --------------------------------------------------------------------------------------------

def _edge_profile(ftype, width):
    sc = new_scene(res=(16, 8), pixel_filter=(ftype, width))
    # emissive half plane x > 0 (an edge on a pixel boundary), black elsewhere
    add_plane("Half", size=(20.0, 20.0), location=(10.0, 0.0, 0.0),
              material=mat_emission("E", (1, 1, 1), 1.0))
    add_ortho_camera(sc, location=(0, 0, 1.0), ortho_scale=16.0)  # 1 px = 1 m
    lum = _lum(render_cycles(sc, 1024, 1))
    return lum[4, 4:12]


def _edge_expected(ftype, width, n=4000):
    u, wts = an.filter_weights_1d(ftype, width, n)
    # pixel i centre at x_i = i - 8 + 0.5 (pixel units), value = sum of weights with x+u > 0
    xs = np.arange(4, 12) - 8 + 0.5
    return np.array([wts[(x + u) > 0].sum() for x in xs])


def fact_pixel_filter():
    sc = new_scene()
    bpy.ops.wm.read_factory_settings(use_empty=True)
    c = bpy.context.scene.cycles
    res = {"default_type": c.pixel_filter_type, "default_width": float(c.filter_width),
           "render_filter_size_default": float(bpy.context.scene.render.filter_size)}
    del sc
    for ftype, width in (("BLACKMAN_HARRIS", 1.5), ("BOX", 1.0), ("GAUSSIAN", 1.5),
                         ("BLACKMAN_HARRIS", 3.0)):
        meas = _edge_profile(ftype, width)
        exp = _edge_expected(ftype, width)
        res[f"{ftype}_{width}"] = {"measured": [round(float(x), 4) for x in meas],
                                   "expected": [round(float(x), 4) for x in exp],
                                   "max_abs_err": float(np.max(np.abs(meas - exp)))}
    return res


# --------------------------------------------------------------------------------------------
# 8. film_transparent and the combined alpha
# --------------------------------------------------------------------------------------------

def fact_film_transparent():
    res = {}
    for transparent in (False, True):
        sc = new_scene(res=(32, 32), world_color=(0.5, 0.5, 0.5), film_transparent=transparent)
        add_sphere("Ball", radius=0.5, location=(0, 0, 0), material=mat_diffuse("D", (0.8,) * 3))
        add_ortho_camera(sc, location=(0, 0, 2.0), ortho_scale=2.0)
        out = render_cycles(sc, SPP, 1)["Combined"].astype(np.float64)
        res["transparent" if transparent else "opaque"] = {
            "bg_rgb": [round(float(x), 4) for x in out[1, 1, :3]],
            "bg_alpha": float(out[1, 1, 3]),
            "obj_alpha": float(out[16, 16, 3]),
            "obj_rgb": [round(float(x), 4) for x in out[16, 16, :3]],
            "edge_alpha_min_max": [float(out[..., 3].min()), float(out[..., 3].max())],
            "n_fractional_alpha": int(((out[..., 3] > 0.01) & (out[..., 3] < 0.99)).sum()),
        }
    return res


# --------------------------------------------------------------------------------------------
# 9. Principled BSDF distribution: MULTI_GGX default vs GGX (white furnace, direct only)
# --------------------------------------------------------------------------------------------

def fact_principled_distribution():
    sc = new_scene()
    m = bpy.data.materials.new("probe")
    pb = [n for n in m.node_tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled"][0]
    res = {"default_distribution": pb.distribution}
    for label, metallic, base in (("metal_white", 1.0, (1.0, 1.0, 1.0)),
                                  ("dielectric_white", 0.0, (1.0, 1.0, 1.0)),
                                  ("dielectric_black", 0.0, (0.0, 0.0, 0.0))):
        for rough in (0.2, 0.6, 1.0):
            vals = {}
            for dist in ("MULTI_GGX", "GGX"):
                sc = new_scene(res=(32, 32), world_color=(1.0, 1.0, 1.0))
                add_sphere("Ball", radius=0.5, location=(0, 0, 0), segments=64, rings=32,
                           material=mat_principled("P", base=base, roughness=rough,
                                                   metallic=metallic, distribution=dist))
                add_ortho_camera(sc, location=(0, 0, 2.0), ortho_scale=1.2)
                lum = _lum(render_cycles(sc, 128, 1))
                vals[dist] = {"center": round(float(lum[14:18, 14:18].mean()), 4),
                              "disc_mean": round(float(lum[8:24, 8:24].mean()), 4)}
            res[f"{label}_r{rough}"] = vals
    return res


FACTS = {
    "light_visibility": fact_light_visibility,
    "point_radius_scale": fact_point_radius_scale,
    "area_scale": fact_area_scale,
    "spot_scale": fact_spot_scale,
    "sidedness": fact_sidedness,
    "depth": fact_depth,
    "pixel_filter": fact_pixel_filter,
    "film_transparent": fact_film_transparent,
    "principled_distribution": fact_principled_distribution,
}


def main(argv=None):
    names = (argv or sys.argv[1:]) or list(FACTS)
    for n in names:
        print(json.dumps({n: FACTS[n]()}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
