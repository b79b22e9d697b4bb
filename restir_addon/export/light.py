# Blender lights -> physical units exactly as Cycles converts them (docs/units.md).
#
# Verified against Cycles 5.0.1 renders (blender-addon.md §3.2 and our own checks):
#   strength = color * (temperature_color if use_temperature) * energy * 2**exposure
#   POINT/SPOT  intensity I = strength / (4*pi) W/sr; normalize=False multiplies by the
#               sphere area 4*pi*r^2 (Cycles uses the placeholder area 4 when r = 0)
#   AREA        radiance L = strength / (pi * A), A = |X|*size_x * |Y|*size_y (* pi/4 for
#               DISK/ELLIPSE); normalize=False -> L = strength / pi
#   SUN         irradiance E = strength W/m^2 (normalize has no effect)
# The point/spot radius (shadow_soft_size) is NOT scaled by the object transform in Cycles
# (a scale-3 point light renders identically to scale 1), so it is passed through unscaled.
import math

import numpy as np

from ..utils import finite_or, normalize, rgb
from .data import LightData
from .material import resolve_socket, socket_value

_AREA_SHAPES_ROUND = {"DISK", "ELLIPSE"}
_SPREAD_EPS = 1e-4
# The core stores emission as float32; larger values would become Inf there.
_FLOAT32_SAFE_MAX = 1.0e38


def light_strength(light):
    """Cycles' RGB strength (before the per-type unit conversion)."""
    color = np.array(rgb(light.color), dtype=np.float64)
    if light.use_temperature:
        color = color * np.array(rgb(light.temperature_color), dtype=np.float64)
    # 2**exposure in float64 cannot overflow for exposure within RNA's +-32.
    with np.errstate(over="ignore", invalid="ignore"):
        return color * float(light.energy) * (2.0 ** float(light.exposure))


def _node_multiplier(light, warnings):
    """Light node trees (Cycles): an Emission node into the Light Output scales the light."""
    if not getattr(light, "use_nodes", False) or light.node_tree is None:
        return np.ones(3)
    tree = light.node_tree
    out = tree.get_output_node("CYCLES")
    if out is None or out.inputs.get("Surface") is None:
        return np.ones(3)
    res = resolve_socket(out.inputs["Surface"])
    if res is None or res[0] == "value":
        warnings.add(f"Light '{light.name}': node tree has no shader connected (light disabled)",
                     key=("light-nodes", light.name))
        return np.zeros(3)
    node = res[1]
    if node.bl_idname != "ShaderNodeEmission":
        warnings.add(f"Light '{light.name}': {node.bl_label} in the light node tree not "
                     "supported (ignored)", key=("light-nodes", light.name))
        return np.ones(3)
    vals = []
    for name, want_color in (("Color", True), ("Strength", False)):
        sock = node.inputs[name]
        r = resolve_socket(sock)
        if r is not None and r[0] == "node" and r[1].bl_idname not in ("ShaderNodeRGB",
                                                                       "ShaderNodeValue"):
            warnings.add(f"Light '{light.name}': {r[1].bl_label} in the light node tree not "
                         "supported (using the socket value)", key=("light-nodes", light.name))
            vals.append(socket_value(sock.default_value, want_color))
        elif r is not None and r[0] == "node":
            vals.append(socket_value(r[2].default_value, want_color))
        else:
            src = r[1] if r is not None else sock
            vals.append(socket_value(src.default_value, want_color))
    return np.array(vals[0], dtype=np.float64) * float(vals[1])


def _emission32(values, warnings, name):
    """Clamp an emission triple into float32 range (energy 3e38 with exposure +32 is legal)."""
    v = np.asarray(values, dtype=np.float64)
    if np.any(v > _FLOAT32_SAFE_MAX):
        warnings.add(f"Light '{name}': strength overflows float32, clamped",
                     key=("light-overflow", name))
        v = np.minimum(v, _FLOAT32_SAFE_MAX)
    return tuple(float(x) for x in v)


def _skip(warnings, name, reason):
    warnings.add(f"Light '{name}' skipped: {reason}", key=("light-skip", name, reason))
    return None


def convert_light(obj, matrix_world, warnings, key=0, name=None):
    """Blender light object + its (instance) world matrix -> LightData, or None if it
    contributes nothing (zero/negative/non-finite strength, zero area, zero scale)."""
    light = obj.data
    name = name or obj.name
    ltype = light.type

    strength = light_strength(light) * _node_multiplier(light, warnings)
    if not np.all(np.isfinite(strength)):
        return _skip(warnings, name, "non-finite strength")
    if float(light.energy) < 0.0 or np.any(strength < 0.0):
        # Cycles lets negative lights subtract light; the core's light pdfs need p >= 0.
        return _skip(warnings, name, "negative strength not supported")
    if not np.any(strength > 0.0):
        return None  # energy 0 or black colour: Cycles' has_contribution() is false, silently

    m = np.array(matrix_world, dtype=np.float64).reshape(4, 4)
    if not np.all(np.isfinite(m)):
        return _skip(warnings, name, "non-finite transform")
    x_axis, y_axis, z_axis, position = m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3]
    direction, len_z = normalize(-z_axis)

    ld = LightData(name=name, type=ltype, key=int(key))
    ld.position = tuple(position)
    ld.visible_camera = bool(getattr(obj, "visible_camera", True))
    ld.cast_shadow = bool(light.use_shadow) and bool(getattr(obj, "visible_shadow", True))
    # Object ray visibility toggles act like Cycles' per-light factors for direct light.
    ld.diffuse_factor = max(0.0, finite_or(light.diffuse_factor, 1.0)) * (
        1.0 if getattr(obj, "visible_diffuse", True) else 0.0)
    ld.specular_factor = max(0.0, finite_or(light.specular_factor, 1.0)) * (
        1.0 if getattr(obj, "visible_glossy", True) else 0.0)

    if ltype in ("POINT", "SPOT"):
        radius = max(0.0, finite_or(light.shadow_soft_size, 0.0))
        intensity = strength / (4.0 * math.pi)
        if not light.normalize:
            intensity = intensity * (4.0 * math.pi * radius * radius if radius > 0.0 else 4.0)
        ld.emission = _emission32(intensity, warnings, name)
        ld.radius = radius
        ld.soft_falloff = bool(getattr(light, "use_soft_falloff", True))
        if direction is None:
            direction = np.array([0.0, 0.0, -1.0])
            len_z = 1.0
        ld.direction = tuple(direction)
        if ltype == "SPOT":
            if normalize(x_axis)[0] is None or normalize(y_axis)[0] is None:
                return _skip(warnings, name, "zero scale")
            ld.spot_half_angle = 0.5 * float(light.spot_size)
            ld.spot_blend = min(1.0, max(0.0, float(light.spot_blend)))
            ld.spot_square = bool(light.use_square)
            # Cycles shapes the cone with local = (r.u/|u|^2, r.v/|v|^2, r.dir/|z|), then
            # normalises it. Dividing u and v by |z| encodes the z scale in the two axes, so a
            # core computing (r.u/|u|^2, r.v/|v|^2, r.dir) gets the same cone for any scale.
            ld.axis_u = tuple(x_axis / len_z)
            ld.axis_v = tuple(y_axis / len_z)
        else:
            ld.axis_u = tuple(x_axis)
            ld.axis_v = tuple(y_axis)
        ld.type = ltype
        return ld

    if ltype == "AREA":
        shape = light.shape
        size_u = float(light.size)
        size_v = float(light.size_y) if shape in ("RECTANGLE", "ELLIPSE") else size_u
        len_x = float(np.linalg.norm(x_axis))
        len_y = float(np.linalg.norm(y_axis))
        area = len_x * size_u * len_y * size_v
        if shape in _AREA_SHAPES_ROUND:
            area *= math.pi / 4.0
        if not (math.isfinite(area) and area > 0.0) or direction is None:
            # Cycles' rule: zero size or a zero-scale axis disables the light.
            return _skip(warnings, name, "zero area (size or scale is 0)")
        if light.normalize:
            radiance = strength / (math.pi * area)
        else:
            radiance = strength / math.pi
        if not np.all(np.isfinite(radiance)):
            return _skip(warnings, name, "non-finite radiance")
        if float(light.spread) < math.pi - _SPREAD_EPS:
            warnings.add(f"Light '{name}': area light spread not supported (using 180°)",
                         key=("light-spread", name))
        ld.type = "DISK" if shape in _AREA_SHAPES_ROUND else "RECT"
        ld.emission = _emission32(radiance, warnings, name)
        ld.direction = tuple(direction)
        ld.axis_u = tuple(x_axis * (0.5 * size_u))
        ld.axis_v = tuple(y_axis * (0.5 * size_v))
        return ld

    if ltype == "SUN":
        if direction is None:
            return _skip(warnings, name, "zero scale")
        ld.type = "SUN"
        ld.emission = _emission32(strength, warnings, name)
        ld.direction = tuple(direction)
        ld.sun_half_angle = 0.5 * max(0.0, float(light.angle))
        ld.axis_u = tuple(x_axis)
        ld.axis_v = tuple(y_axis)
        return ld

    return _skip(warnings, name, f"light type {ltype} not supported")
