# Blender World -> world radiance: a constant (Background colour x strength, like Cycles), or an
# Environment Texture image feeding the Background colour (docs/environment.md).
import math

import numpy as np

from ..utils import finite_or, format_value, rgb
from .data import WorldMapData
from .material import resolve_socket, socket_value

_CONSTANTS = ("ShaderNodeRGB", "ShaderNodeValue")

# Colour spaces whose pixels are scene-linear already (Blender 5.0's OCIO config: the scene
# linear role is Linear Rec.709).
_LINEAR_SPACES = ("Linear Rec.709", "Working Space", "Non-Color")
# Cycles' colour of a missing image (TEX_IMAGE_MISSING_R/G/B).
_MISSING = (1.0, 0.0, 1.0)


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


# ---- Environment Texture ------------------------------------------------------------------------

def _euler_xyz(rx, ry, rz):
    """Blender's Euler XYZ rotation matrix (Rz Ry Rx), as Cycles' euler_to_transform."""
    cx, sx = math.cos(rx), math.sin(rx)
    cy, sy = math.cos(ry), math.sin(ry)
    cz, sz = math.cos(rz), math.sin(rz)
    rxm = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    rym = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rzm = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rzm @ rym @ rxm


def _socket_const(node, name, issues):
    """default_value of an input; a linked input is warned about and its default used."""
    sock = node.inputs.get(name)
    if sock is None:
        return None
    if sock.is_linked:
        issues.append(f"{node.bl_label} '{name}' is linked (using its value)")
    return tuple(float(x) for x in sock.default_value)


def _vector_rotation(env, issues):
    """Rotation R with map direction = R @ world direction, from what feeds the Vector input:
    nothing, a Texture Coordinate (Generated/Object/Normal-free outputs: the view direction) or
    a Mapping node in front of one. What does not reduce to a rotation is warned about."""
    sock = env.inputs.get("Vector")
    res = resolve_socket(sock) if sock is not None else None
    if res is None or res[0] == "value":
        return np.eye(3)
    node, out = res[1], res[2]
    if node.bl_idname == "ShaderNodeTexCoord":
        if out.name in ("Generated", "Object") and getattr(node, "object", None) is None:
            return np.eye(3)
        issues.append(f"Texture Coordinate '{out.name}' on the Environment Texture not supported "
                      "(using the view direction)")
        return np.eye(3)
    if node.bl_idname != "ShaderNodeMapping":
        issues.append(f"{node.bl_label} on the Environment Texture vector not supported (using the view direction)")
        return np.eye(3)
    # Mapping (Cycles svm_mapping): POINT R(v S) + L, VECTOR R(v S), NORMAL normalize(R(v / S)),
    # TEXTURE (R^T (v - L)) / S; the texture normalises the result, so only R and sign(S) matter.
    inner = resolve_socket(node.inputs["Vector"])
    if inner is not None and inner[0] == "node":
        src, src_out = inner[1], inner[2]
        if not (src.bl_idname == "ShaderNodeTexCoord" and src_out.name in ("Generated", "Object")
                and getattr(src, "object", None) is None):
            issues.append(f"{src.bl_label} '{src_out.name}' into the Mapping node not supported "
                          "(using the view direction)")
    elif inner is not None:  # unlinked: Cycles maps the constant (0, 0, 0), a constant colour
        issues.append("Mapping node without an input vector not supported (using the view direction)")
    vt = getattr(node, "vector_type", "POINT")
    rot = _socket_const(node, "Rotation", issues) or (0.0, 0.0, 0.0)
    scale = _socket_const(node, "Scale", issues) or (1.0, 1.0, 1.0)
    loc = _socket_const(node, "Location", issues) if vt in ("POINT", "TEXTURE") else None
    if not all(math.isfinite(x) for x in rot + scale):
        issues.append("non-finite Mapping rotation or scale (using none)")
        return np.eye(3)
    r = _euler_xyz(*rot)
    if loc is not None and any(abs(x) > 0.0 for x in loc):
        issues.append("Mapping location on the world direction not supported (ignored)")
    s = np.array(scale, dtype=float)
    if np.any(s == 0.0):
        issues.append("Mapping scale 0 not supported (using 1)")
        s = np.ones(3)
    if not np.allclose(np.abs(s), np.abs(s[0]), rtol=1e-6):
        issues.append("non-uniform Mapping scale not supported (using its sign only)")
    sign = np.diag(np.sign(s))
    if vt == "TEXTURE":
        return sign @ r.T
    return r @ sign


def _read_pixels(image):
    """float32 [H, W, C] view of the image's pixel buffer (row 0 = bottom), read with one
    foreach_get into a preallocated array (no copy after it)."""
    w, h = int(image.size[0]), int(image.size[1])
    c = int(image.channels)
    buf = np.empty(w * h * c, dtype=np.float32)
    image.pixels.foreach_get(buf)
    buf = buf.reshape(h, w, c)
    if c in (3, 4):
        return buf
    if c == 1 or c == 2:  # grey (+ alpha): the grey channel in RGB
        return np.ascontiguousarray(np.repeat(buf[..., :1], 3, axis=2))
    return np.ascontiguousarray(buf[..., :3])


def _transfer(image, issues):
    """How the core turns the buffer into scene-linear radiance. Blender converts a float image's
    buffer to scene linear when it loads it, whatever its colour space (measured: an EXR of 0.5
    tagged sRGB reads 0.214 in Image.pixels and renders 0.214 in Cycles), so float buffers are
    used as they are; 8-bit buffers are the stored bytes / 255."""
    cs = image.colorspace_settings
    name = cs.name
    if image.is_float or getattr(cs, "is_data", False) or name in _LINEAR_SPACES:
        return "LINEAR"
    if name == "sRGB":
        return "SRGB"
    issues.append(f"8-bit image colour space '{name}' not converted (read as sRGB)")
    return "SRGB"


# One-entry cache: the viewport exports the world on every sync, and reading a large HDRI's
# pixels costs far more than the rest of the export.
_PIXEL_CACHE = {}


def _image_key(image):
    return (image.as_pointer(), image.name_full, tuple(image.size), image.channels, image.filepath,
            image.source, bool(image.is_dirty), image.colorspace_settings.name, bool(image.is_float),
            bool(getattr(image, "packed_file", None)))


def _environment(env, world_name, issues):
    """WorldMapData for an Environment Texture node, or a constant colour where Cycles renders
    one (no image, missing file: magenta)."""
    image = env.image
    if image is None:
        issues.append("Environment Texture without an image (magenta, as Cycles)")
        return None, _MISSING
    try:
        has_data = image.has_data or (image.size[0] > 0 and image.size[1] > 0)
    except ReferenceError:
        has_data = False
    if not has_data or image.size[0] == 0 or image.size[1] == 0:
        issues.append(f"image '{image.name}' could not be loaded (magenta, as Cycles)")
        return None, _MISSING
    proj = env.projection
    if proj not in ("EQUIRECTANGULAR", "MIRROR_BALL"):
        issues.append(f"Environment Texture projection {proj} not supported (equirectangular used)")
        proj = "EQUIRECTANGULAR"
    interp = env.interpolation
    if interp == "Closest":
        interp = "CLOSEST"
    else:
        if interp != "Linear":
            issues.append(f"Environment Texture interpolation {interp} not supported (linear used)")
        interp = "LINEAR"
    tm = getattr(env, "texture_mapping", None)
    if tm is not None and (any(abs(x) > 0 for x in tm.translation) or any(abs(x) > 0 for x in tm.rotation)
                           or any(abs(x - 1.0) > 0 for x in tm.scale)):
        issues.append("the node's own texture mapping not supported (ignored)")
    rotation = _vector_rotation(env, issues)
    transfer = _transfer(image, issues)
    key = _image_key(image)
    cached = _PIXEL_CACHE.get("pixels")
    if cached is not None and cached[0] == key:
        pixels = cached[1]
    else:
        pixels = _read_pixels(image)
        _PIXEL_CACHE["pixels"] = (key, pixels)
    if pixels.shape[2] == 4 and image.alpha_mode != "NONE" and image.alpha_mode != "CHANNEL_PACKED":
        a = pixels[..., 3]
        if np.any(a < 1.0):
            issues.append("image alpha not supported (colour used unassociated, alpha ignored)")
    md = WorldMapData(pixels=pixels, projection=proj, interpolation=interp, transfer=transfer,
                      rotation=np.ascontiguousarray(rotation, dtype=np.float32),
                      key=(key, proj, interp, transfer, np.asarray(rotation, np.float32).tobytes()))
    return md, (1.0, 1.0, 1.0)


def _background(node, world, issues):
    """(radiance, world_map) of a Background or Emission node; anything else: the world's
    viewport colour, warned."""
    if node.bl_idname not in ("ShaderNodeBackground", "ShaderNodeEmission"):
        radiance = rgb(world.color)
        issues.append(f"{node.bl_label} not supported (using the world viewport colour "
                      f"{format_value(radiance)})")
        return radiance, None
    world_map = None
    color_in = node.inputs.get("Color")
    cres = resolve_socket(color_in) if color_in is not None else None
    if cres is not None and cres[0] == "node" and cres[1].bl_idname == "ShaderNodeTexEnvironment":
        if cres[2].name != "Color":
            issues.append("Environment Texture Alpha on the colour not supported (using its colour)")
        world_map, color = _environment(cres[1], world.name, issues)
    else:
        color = _value(node, "Color", True, issues)
    strength = finite_or(_value(node, "Strength", False, issues), 0.0)
    return tuple(c * strength for c in color), world_map


def _shader(socket, world, issues):
    """(radiance, world_map) of what a shader socket carries; nothing: black."""
    res = resolve_socket(socket) if socket is not None else None
    if res is None or res[0] != "node":
        return (0.0, 0.0, 0.0), None
    return _background(res[1], world, issues)


def _camera_ray_mix(node):
    """Whether the node is the Mix Shader of Cycles' "Is Camera Ray" split: its factor is Light
    Path > Is Camera Ray (fac 1 = camera rays: the second shader)."""
    if node.bl_idname != "ShaderNodeMixShader":
        return False
    fres = resolve_socket(node.inputs[0])
    return (fres is not None and fres[0] == "node" and fres[1].bl_idname == "ShaderNodeLightPath"
            and fres[2].identifier == "Is Camera Ray")


def _checked(radiance, world_map, issues, what=""):
    radiance = tuple(finite_or(c, 0.0) for c in radiance)
    if any(c < 0.0 for c in radiance) or not all(math.isfinite(c) for c in radiance):
        issues.append(f"negative or non-finite {what}colour (using black)")
        radiance = (0.0, 0.0, 0.0)
    if world_map is not None and not any(c > 0.0 for c in radiance):
        world_map = None
    return radiance, world_map


def export_world_split(world, warnings):
    """(radiance, world_map, camera): the world light (the constant radiance (r, g, b), or with
    an Environment Texture on the Background colour the scale of its map and the WorldMapData),
    and camera = None, or the (radiance, world_map) escaping camera rays see instead, when the
    world's surface is a Mix Shader of two backgrounds whose factor is Light Path > Is Camera Ray
    (the world light is then its first shader)."""
    if world is None:
        return (0.0, 0.0, 0.0), None, None
    issues = []
    radiance = (0.0, 0.0, 0.0)
    world_map = None
    camera = None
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
            if _camera_ray_mix(node):
                radiance, world_map = _shader(node.inputs[1], world, issues)
                camera = _checked(*_shader(node.inputs[2], world, issues), issues, "camera ")
            else:
                radiance, world_map = _background(node, world, issues)
    radiance, world_map = _checked(radiance, world_map, issues)
    if issues:
        warnings.add(f"World '{world.name}': " + "; ".join(issues), key=("world", world.name))
    return radiance, world_map, camera


def export_world_data(world, warnings):
    """(radiance, world_map) of the world light (export_world_split without the camera's part)."""
    return export_world_split(world, warnings)[:2]


def export_world(world, warnings):
    """Constant radiance (r, g, b) of the world, or the scale of its map (export_world_data)."""
    return export_world_data(world, warnings)[0]
