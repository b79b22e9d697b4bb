# Image Texture nodes -> TextureSlot (what the core samples) and TextureData (the texels, read once
# per image and export through Image.pixels, packed or external alike). docs/textures.md.
import contextlib
import contextvars
import math
from dataclasses import dataclass
from typing import Tuple

import numpy as np

from ..utils import finite_or

# Cycles' colour for an image it cannot load (IMAGE_MISSING_RGBA).
MISSING_COLOR = (1.0, 0.0, 1.0)

# Node enum -> core enum names (native.TexInterpolation / TexExtension). Cycles' CPU kernel
# treats Smart as cubic (kernel/device/cpu/image.h: anything but closest and linear is cubic).
_INTERPOLATION = {"Closest": "CLOSEST", "Linear": "LINEAR", "Cubic": "CUBIC", "Smart": "CUBIC"}
_EXTENSIONS = {"REPEAT", "EXTEND", "CLIP", "MIRROR"}
# 8-bit colour spaces whose values are scene-linear Rec.709 as stored (no transfer).
_LINEAR_709 = {"Linear Rec.709", "scene_linear"}
IDENTITY_UV_MAP = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0)


@dataclass(eq=False)
class TextureData:
    """One image's texels, RGBA, rows bottom to top (Image.pixels order)."""
    name: str
    width: int
    height: int
    texels: np.ndarray   # uint8 [W*H*4] (8-bit) or float32 [W*H*4] (float images)
    srgb: bool = False   # 8-bit only: decode with the sRGB transfer after filtering

    @property
    def nbytes(self):
        return int(self.texels.nbytes)


@dataclass
class TextureSlot:
    """A material input fed by an Image Texture node."""
    texture: TextureData
    extension: str = "REPEAT"          # REPEAT | EXTEND | CLIP | MIRROR
    interpolation: str = "LINEAR"      # CLOSEST | LINEAR | CUBIC
    channel: int = -1                  # scalar inputs: -1 luminance, 0/1/2 = R/G/B
    uv_map: Tuple[float, ...] = IDENTITY_UV_MAP  # (s, t) = (m0 u + m1 v + m2, m3 u + m4 v + m5)


# Images read during one export: image key -> TextureData, or None for a missing image.
_CACHE = contextvars.ContextVar("restir_texture_cache", default=None)


@contextlib.contextmanager
def use_texture_cache():
    """Each image is read once per export, however many materials use it."""
    token = _CACHE.set({})
    try:
        yield
    finally:
        _CACHE.reset(token)


def _image_key(image):
    orig = getattr(image, "original", None) or image
    cs = image.colorspace_settings
    return (orig.as_pointer(), cs.name, bool(getattr(cs, "is_data", False)))


def _colour_transfer(image, notes):
    """(srgb, note) for an 8-bit image: whether its bytes are sRGB-encoded."""
    cs = image.colorspace_settings
    name = cs.name
    if getattr(cs, "is_data", False) or name == "Non-Color":
        return False
    if name == "sRGB":
        return True
    if name in _LINEAR_709:
        return False
    if name.startswith("Linear") or name.startswith("ACES") or name == "ACEScg":
        notes.append(f"image '{image.name}': 8-bit colour space '{name}' not converted "
                     "(values used as linear Rec.709)")
        return False
    notes.append(f"image '{image.name}': colour space '{name}' not supported (decoded as sRGB)")
    return True


def load_image(image, notes):
    """TextureData of a bpy Image, or None when it has no pixels (missing file): the caller
    renders magenta. Problems are appended to `notes` (strings)."""
    cache = _CACHE.get()
    key = _image_key(image)
    if cache is not None and key in cache:
        td = cache[key]
        if td is None:
            notes.append(f"image '{image.name}' not found (rendered magenta, as Cycles)")
        return td
    td = _read_image(image, notes)
    if cache is not None:
        cache[key] = td
    return td


def _read_image(image, notes):
    if image.source in ("SEQUENCE", "MOVIE"):
        notes.append(f"image '{image.name}': {image.source.lower()} images not supported "
                     "(the current frame's pixels are used)")
    elif image.source == "TILED":
        notes.append(f"image '{image.name}': UDIM tiles not supported (the first tile is used)")
    try:
        w, h = (int(x) for x in image.size)
        has = bool(image.has_data) or (w > 0 and h > 0)
    except (RuntimeError, ReferenceError, ValueError):
        w = h = 0
        has = False
    n = w * h * 4
    if not has or w <= 0 or h <= 0 or len(image.pixels) != n:
        notes.append(f"image '{image.name}' not found (rendered magenta, as Cycles)")
        return None
    if w > 65536 or h > 65536:
        notes.append(f"image '{image.name}' larger than 65536 pixels (rendered magenta)")
        return None
    px = np.empty(n, dtype=np.float32)
    image.pixels.foreach_get(px)
    if image.is_float:
        # Blender keeps float images in scene linear (or as data for Non-Color): used as is.
        np.nan_to_num(px, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
        return TextureData(image.name, w, h, px, srgb=False)
    srgb = _colour_transfer(image, notes)
    # Image.pixels of an 8-bit image is byte / 255 exactly: back to the bytes, a quarter the size.
    u8 = np.rint(np.clip(px, 0.0, 1.0) * 255.0).astype(np.uint8)
    return TextureData(image.name, w, h, u8, srgb=srgb)


# ---- UV coordinates: Texture Coordinate / UV Map / Mapping nodes ----------------------------------

def _euler_matrix(rx, ry, rz):
    """Rotation matrix of an XYZ Euler (Blender and Cycles' euler_to_transform: Rz Ry Rx)."""
    cx, sx, cy, sy, cz, sz = (math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry),
                              math.cos(rz), math.sin(rz))
    return np.array([
        [cy * cz, sx * sy * cz - cx * sz, cx * sy * cz + sx * sz],
        [cy * sz, sx * sy * sz + cx * cz, cx * sy * sz - sx * cz],
        [-sy, sx * cy, cx * cy]])


def _vec3(sock):
    try:
        return [finite_or(x, 0.0) for x in tuple(sock.default_value)[:3]]
    except TypeError:
        v = finite_or(sock.default_value, 0.0)
        return [v, v, v]


def mapping_affine(node, notes):
    """3x4 affine map of a Mapping node (Cycles' svm_mapping), from its socket values."""
    vt = node.vector_type
    get = node.inputs.get
    for name in ("Location", "Rotation", "Scale"):
        s = get(name)
        if s is not None and s.is_linked:
            notes.append(f"Mapping '{name}' input linked (its value used)")
    loc = np.array(_vec3(get("Location"))) if get("Location") is not None else np.zeros(3)
    rot = _vec3(get("Rotation")) if get("Rotation") is not None else [0.0, 0.0, 0.0]
    scale = np.array(_vec3(get("Scale"))) if get("Scale") is not None else np.ones(3)
    r = _euler_matrix(*rot)
    m = np.zeros((3, 4))
    if vt == "TEXTURE":
        inv_s = np.array([1.0 / s if s != 0.0 else 0.0 for s in scale])  # Cycles' safe_divide
        a = inv_s[:, None] * r.T
        m[:, :3] = a
        m[:, 3] = -a @ loc
    else:
        if vt == "NORMAL":
            notes.append("Mapping type Normal not supported (used as Vector)")
        m[:, :3] = r * scale[None, :]
        if vt == "POINT":
            m[:, 3] = loc
    return m


def texture_coordinates(tex_node, groups, notes, resolve_socket):
    """2x3 UV map for the Vector input of an Image Texture node: the mesh's render UV map
    through any chain of Mapping nodes. Other coordinates are noted and replaced by UV."""
    total = np.eye(3, 4)
    sock = tex_node.inputs.get("Vector")
    for _ in range(16):
        if sock is None or not sock.is_linked:
            break  # unlinked: the default UV map, as Cycles
        res = resolve_socket(sock, groups)
        if res is None or res[0] != "node":
            break
        node, out, groups = res[1], res[2], res[3]
        idn = node.bl_idname
        if idn == "ShaderNodeMapping":
            # Walking from the texture towards the UVs: this Mapping applies before `total`.
            a = mapping_affine(node, notes)
            total = np.concatenate([total[:, :3] @ a[:, :3], total[:, :3] @ a[:, 3:] + total[:, 3:]],
                                   axis=1)
            sock = node.inputs.get("Vector")
            if sock is not None and not sock.is_linked:
                notes.append("Mapping node without an input vector (UV used)")
                break
            continue
        if idn == "ShaderNodeTexCoord":
            if out.identifier != "UV" and out.name != "UV":
                notes.append(f"texture coordinates '{out.name}' not supported (UV used)")
            break
        if idn == "ShaderNodeUVMap":
            if node.uv_map:
                notes.append(f"UV Map node '{node.uv_map}' (the render UV map is used)")
            break
        notes.append(f"'{node.bl_label or idn}' texture coordinates not supported (UV used)")
        break
    m = total
    out = (m[0, 0], m[0, 1], m[0, 3], m[1, 0], m[1, 1], m[1, 3])
    return tuple(float(x) if math.isfinite(x) else float(i) for x, i in zip(out, IDENTITY_UV_MAP))


def image_slot(tex_node, out_socket, groups, notes, resolve_socket, channel=-1, alpha_ok=False):
    """(TextureSlot or None, constant or None) for an Image Texture node output feeding an input.

    A missing image gives no slot and the missing colour as the constant (magenta, as Cycles);
    the Alpha output gives (None, None) (the caller falls back to the socket's value), except for
    the Principled Alpha (alpha_ok), which reads it as channel 3."""
    is_alpha = out_socket.identifier == "Alpha" or out_socket.name == "Alpha"
    if is_alpha and alpha_ok:
        channel = 3
    elif out_socket.identifier != "Color" and out_socket.name != "Color":
        return None, None
    elif tex_node.outputs.get("Alpha") is not None and any(
            not (lk.to_node.bl_idname == "ShaderNodeBsdfPrincipled" and lk.to_socket.name == "Alpha")
            for lk in tex_node.outputs["Alpha"].links):
        notes.append("image alpha not supported (ignored)")
    if tex_node.projection != "FLAT":
        notes.append(f"image projection '{tex_node.projection.title()}' not supported (Flat used)")
    image = tex_node.image
    if image is None:
        notes.append("Image Texture without an image (rendered magenta, as Cycles)")
        return None, MISSING_COLOR
    td = load_image(image, notes)
    if td is None:
        return None, MISSING_COLOR
    ext = tex_node.extension if tex_node.extension in _EXTENSIONS else "REPEAT"
    interp = _INTERPOLATION.get(tex_node.interpolation, "LINEAR")
    uv_map = texture_coordinates(tex_node, groups, notes, resolve_socket)
    return TextureSlot(td, ext, interp, int(channel), uv_map), None
