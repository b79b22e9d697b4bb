# Blender World -> constant world radiance (Background colour x strength, like Cycles).
import math

from ..utils import finite_or, format_value, rgb
from .material import resolve_socket, socket_value

_CONSTANTS = ("ShaderNodeRGB", "ShaderNodeValue")


def _value(node, name, want_color, issues):
    sock = node.inputs.get(name)
    if sock is None:
        return (1.0, 1.0, 1.0) if want_color else 1.0
    res = resolve_socket(sock)
    if res is None:
        return socket_value(sock.default_value, want_color)
    if res[0] == "value":
        return socket_value(res[1].default_value, want_color)
    if res[1].bl_idname in _CONSTANTS:
        return socket_value(res[2].default_value, want_color)
    value = socket_value(sock.default_value, want_color)
    issues.append(f"{res[1].bl_label} on '{name}' not supported (using the socket value "
                  f"{format_value(value)})")
    return value


def export_world(world, warnings):
    """Constant radiance (r, g, b); black when there is no world or nothing connected."""
    if world is None:
        return (0.0, 0.0, 0.0)
    issues = []
    radiance = (0.0, 0.0, 0.0)
    tree = world.node_tree
    if tree is None:
        radiance = rgb(world.color)
    else:
        out = tree.get_output_node("CYCLES")
        surface = out.inputs.get("Surface") if out is not None else None
        volume = out.inputs.get("Volume") if out is not None else None
        if volume is not None and resolve_socket(volume) is not None:
            issues.append("world volume not supported (ignored: no fog, scattering or "
                          "absorption between surfaces)")
        res = resolve_socket(surface) if surface is not None else None
        if res is not None and res[0] == "node":
            node = res[1]
            if node.bl_idname in ("ShaderNodeBackground", "ShaderNodeEmission"):
                color = _value(node, "Color", True, issues)
                strength = finite_or(_value(node, "Strength", False, issues), 0.0)
                radiance = tuple(c * strength for c in color)
            else:
                radiance = rgb(world.color)
                issues.append(f"{node.bl_label} not supported (using the world viewport colour "
                              f"{format_value(radiance)})")
    radiance = tuple(finite_or(c, 0.0) for c in radiance)
    if any(c < 0.0 for c in radiance) or not all(math.isfinite(c) for c in radiance):
        issues.append("negative or non-finite colour (using black)")
        radiance = (0.0, 0.0, 0.0)
    if issues:
        warnings.add(f"World '{world.name}': " + "; ".join(issues), key=("world", world.name))
    return radiance
