# Shader node trees -> MaterialData (a small Cycles subset with warned fallbacks, never raising).
import contextlib
import contextvars
import dataclasses
import math
from typing import Optional

from ..utils import clamp, finite_or, format_value, luminance, rgb
from . import blackbody_table as _bb
from .data import MaterialData
from .texture import image_slot

DEFAULT_NAME = "(default)"
# Cycles' default surface, used for objects and slots without a material: since Blender 4.x a
# Principled BSDF with the node's own defaults (Cycles' ShaderManager::add_default and
# PrincipledBsdfNode: base colour 0.8, metallic 0, roughness 0.5, IOR 1.5, Specular IOR Level 0.5,
# specular tint 1, Multiscatter GGX, no emission), not the 0.8 Diffuse of Cycles 3.x and older.
# MaterialData's defaults are those values.
DEFAULT_COLOR = (0.8, 0.8, 0.8)

# Constant-producing nodes whose output value can be read directly.
_CONSTANT_NODES = {"ShaderNodeRGB", "ShaderNodeValue"}


def blackbody_rgb(kelvin):
    """Blender's blackbody colour (its Blackbody node, Light > Temperature; Cycles renders both
    with it): the table of tools/gen_blackbody_table.py, linear in mired, within 0.13 % of Blender's
    own values; held constant outside 800-12000 K as Blender does."""
    t = min(max(finite_or(kelvin, 6500.0), _bb.T_MIN), _bb.T_MAX)
    m0, m1 = 1e6 / _bb.T_MAX, 1e6 / _bb.T_MIN
    x = (1e6 / t - m0) / (m1 - m0) * (_bb.N - 1)
    i = min(int(x), _bb.N - 2)
    f = x - i
    a, b = _bb.RGB[i], _bb.RGB[i + 1]
    return tuple(a[c] * (1.0 - f) + b[c] * f for c in range(3))


def constant_output(node, out_socket, want_color):
    """The value of a node's output when it is a constant the exporter can fold (RGB and Value
    nodes; a Blackbody node whose Temperature is not linked; a Light Falloff's Quadratic output at
    Smooth 0, which is its Strength), else None."""
    if node.bl_idname in _CONSTANT_NODES:
        return socket_value(out_socket.default_value, want_color)
    if node.bl_idname == "ShaderNodeBlackbody":
        temp = node.inputs.get("Temperature")
        if temp is not None and not temp.is_linked:
            return socket_value((*blackbody_rgb(temp.default_value), 1.0), want_color)
    if node.bl_idname == "ShaderNodeLightFalloff" and out_socket.name == "Quadratic":
        # The physical falloff: Cycles multiplies by d^2 / (smooth + d^2), exactly 1 at Smooth 0.
        # (Linear and Constant scale by the distance: not a constant.)
        strength, smooth = node.inputs.get("Strength"), node.inputs.get("Smooth")
        if strength is not None and smooth is not None and not strength.is_linked and \
                not smooth.is_linked and finite_or(smooth.default_value, 1.0) == 0.0:
            return socket_value(strength.default_value, want_color)
    return None

# Principled inputs that change the look but the core does not model (value = "inactive").
_PRINCIPLED_UNSUPPORTED = (
    ("Transmission Weight", 0.0),
    ("Subsurface Weight", 0.0),
    ("Coat Weight", 0.0),
    ("Sheen Weight", 0.0),
    ("Anisotropic", 0.0),
    ("Thin Film Thickness", 0.0),
)


@dataclasses.dataclass(frozen=True)
class MaterialOptions:
    """The scene overrides of the RTXDI sample app's panel (scene.restir, docs/settings.md)."""
    enable_textures: bool = True            # False: textured inputs use their socket value, silently
    roughness: Optional[float] = None       # Principled roughness override, None = off
    metallic: Optional[float] = None        # Principled metallic override, None = off
    normal_map_scale: float = 1.0           # 0: normal/bump maps declared off (exact, no warning)

    @classmethod
    def from_settings(cls, settings):
        if settings is None:
            return cls()
        return cls(
            enable_textures=bool(settings.enable_textures),
            roughness=clamp(float(settings.roughness_override), 0.0, 1.0)
            if settings.use_roughness_override else None,
            metallic=clamp(float(settings.metalness_override), 0.0, 1.0)
            if settings.use_metalness_override else None,
            normal_map_scale=max(0.0, finite_or(settings.normal_map_scale, 1.0)))


# Options seen by convert_material (they only change which inputs are warned about; the value
# overrides are applied afterwards by apply_overrides, so cached conversions stay valid).
_OPTIONS = contextvars.ContextVar("restir_material_options", default=MaterialOptions())


@contextlib.contextmanager
def use_material_options(options):
    token = _OPTIONS.set(options)
    try:
        yield options
    finally:
        _OPTIONS.reset(token)


def apply_overrides(materials, options):
    """Copies of `materials` with the roughness/metalness overrides applied to Principled BSDFs
    and the roughness override to Glossy BSDFs (Diffuse BSDFs and emitters have no such inputs;
    the inputs are never mutated)."""
    if options.roughness is None and options.metallic is None:
        return list(materials)
    out = []
    for m in materials:
        if m.kind in ("PRINCIPLED", "GLOSSY", "DIFFUSE_GLOSSY"):
            changes = {}
            # An override replaces the input, texture included.
            if options.roughness is not None:
                changes["roughness"] = options.roughness
                changes["roughness_tex"] = None
            if options.metallic is not None and m.kind == "PRINCIPLED":
                changes["metallic"] = options.metallic
                changes["metallic_tex"] = None
            m = dataclasses.replace(m, **changes)
        out.append(m)
    return out


def default_material(name=DEFAULT_NAME):
    """Cycles' default surface (see DEFAULT_COLOR)."""
    return MaterialData(name=name, kind="PRINCIPLED", base_color=DEFAULT_COLOR, metallic=0.0,
                        roughness=0.5, ior=1.5, specular_ior_level=0.5,
                        specular_tint=(1.0, 1.0, 1.0), emission=(0.0, 0.0, 0.0))


HOLDOUT_NAME = "(holdout)"


def holdout_material(name=HOLDOUT_NAME):
    """What a holdout renders as: black and non-emissive, so its pixels get Cycles' RGB 0 (and
    its shadows stay); the alpha stays 1 where Cycles writes 0 (the warning says so)."""
    return MaterialData(name=name, kind="DIFFUSE", base_color=(0.0, 0.0, 0.0), roughness=1.0)


def is_volume_only(material):
    """True for a node material whose Material Output has a Volume input linked and nothing on
    Surface: Cycles then gives the surface no closure and treats it as transparent."""
    tree = getattr(material, "node_tree", None)
    if tree is None:
        return False
    try:
        out = tree.get_output_node("CYCLES")
        if out is None:
            return False
        surface, volume = out.inputs.get("Surface"), out.inputs.get("Volume")
        return volume is not None and resolve_socket(volume) is not None and (
            surface is None or resolve_socket(surface) is None)
    except Exception:  # noqa: BLE001 - a malformed tree is convert_material's warning, not ours
        return False


class _Issues:
    """Per-material notes; turned into ONE warning per material by the caller."""

    def __init__(self):
        self.items = []

    def add(self, text):
        if text not in self.items:
            self.items.append(text)


def _first_link(socket):
    for link in socket.links:
        if link.is_muted or not link.is_valid:
            continue
        return link
    return None


def resolve_socket(socket, groups=()):
    """Follow the link into `socket` through reroutes, muted nodes and groups.

    Returns ("node", node, output_socket, groups) for a real source node, or
    ("value", input_socket) when the chain ends at an unlinked input whose
    default_value applies, or None when nothing is connected.
    """
    groups = list(groups)
    seen = 0
    while True:
        seen += 1
        if seen > 256:  # cyclic group setups cannot happen in valid files; stay safe anyway
            return None
        link = _first_link(socket) if socket.is_linked else None
        if link is None:
            return ("value", socket) if hasattr(socket, "default_value") else None
        node, out = link.from_node, link.from_socket
        if node.bl_idname == "NodeReroute":
            socket = node.inputs[0]
            continue
        if node.mute:
            # A muted node passes its matching input through (internal links), else nothing.
            through = next((il.from_socket for il in node.internal_links if il.to_socket == out),
                           None)
            if through is None:
                return None
            socket = through
            continue
        if node.bl_idname == "NodeGroupInput":
            if not groups:
                return None
            group_node = groups.pop()
            socket = next((s for s in group_node.inputs if s.identifier == out.identifier), None)
            if socket is None:
                return None
            continue
        if node.bl_idname == "ShaderNodeGroup":
            tree = node.node_tree
            if tree is None:
                return None
            gout = next((n for n in tree.nodes
                         if n.bl_idname == "NodeGroupOutput" and n.is_active_output), None)
            if gout is None:
                gout = next((n for n in tree.nodes if n.bl_idname == "NodeGroupOutput"), None)
            if gout is None:
                return None
            socket = next((s for s in gout.inputs if s.identifier == out.identifier), None)
            if socket is None:
                return None
            groups.append(node)
            continue
        return ("node", node, out, groups)


def socket_value(value, want_color):
    """default_value (float, RGBA or vector) converted the way Blender converts sockets."""
    try:
        seq = tuple(value)
    except TypeError:
        seq = None
    if want_color:
        if seq is None:
            f = finite_or(value, 0.0)
            return (f, f, f)
        return tuple(finite_or(x, 0.0) for x in rgb(seq))
    if seq is None:
        return finite_or(value, 0.0)
    return luminance(tuple(finite_or(x, 0.0) for x in rgb(seq)))


def _input_value(node, name, want_color, issues, groups=(), label=None):
    """Value of an input of `node`; linked inputs the core cannot evaluate fall back to the
    socket's own default_value and note an issue."""
    sock = node.inputs.get(name)
    if sock is None:
        return None
    res = resolve_socket(sock, groups)
    if res is None:
        return socket_value(sock.default_value, want_color) if hasattr(
            sock, "default_value") else None
    if res[0] == "value":
        return socket_value(res[1].default_value, want_color)
    src = res[1]
    const = constant_output(src, res[2], want_color)
    if const is not None:
        return const
    if src.bl_idname.startswith("ShaderNodeTex") and not _OPTIONS.get().enable_textures:
        # Textures off (scene.restir.enable_textures): the socket value is the intended look.
        return socket_value(sock.default_value, want_color)
    value = socket_value(sock.default_value, want_color)
    issues.add(f"{src.bl_label or src.bl_idname} on '{label or name}' not supported "
               f"(using the socket value {format_value(value)})")
    return value


# Separate Color outputs -> channel of the texture colour (RGB mode only).
_SEPARATE_CHANNELS = {"Red": 0, "Green": 1, "Blue": 2}


def _textured_input(node, name, want_color, issues, groups, alpha_ok=False):
    """(value, TextureSlot or None) for an input that an Image Texture node may feed (directly,
    or through a Separate Color node for a scalar input). Anything else: _input_value."""
    sock = node.inputs.get(name)
    if sock is not None and sock.is_linked and _OPTIONS.get().enable_textures:
        res = resolve_socket(sock, groups)
        if res is not None and res[0] == "node":
            src, out, g = res[1], res[2], res[3]
            channel = -1
            if (not want_color and src.bl_idname == "ShaderNodeSeparateColor"
                    and getattr(src, "mode", "RGB") == "RGB" and out.name in _SEPARATE_CHANNELS):
                inner = resolve_socket(src.inputs[0], g)
                if inner is not None and inner[0] == "node" and \
                        inner[1].bl_idname == "ShaderNodeTexImage":
                    channel = _SEPARATE_CHANNELS[out.name]
                    src, out, g = inner[1], inner[2], inner[3]
            if src.bl_idname == "ShaderNodeTexImage":
                notes = []
                slot, const = image_slot(src, out, g, notes, resolve_socket, channel, alpha_ok)
                for n in notes:
                    issues.add(n)
                if slot is not None:
                    return socket_value(sock.default_value, want_color), slot
                if const is not None:  # missing image: Cycles' magenta
                    if want_color:
                        return const, None
                    return (const[channel] if channel >= 0 else luminance(const)), None
    return _input_value(node, name, want_color, issues, groups), None


def _principled(node, issues, groups):
    def num(name, default, lo, hi):
        v = _input_value(node, name, False, issues, groups)
        return clamp(finite_or(v, default), lo, hi)

    def col(name, default):
        v = _input_value(node, name, True, issues, groups)
        return default if v is None else v

    def tex(name, want_color, default):
        v, slot = _textured_input(node, name, want_color, issues, groups)
        return (default if v is None else v), slot

    m = MaterialData(name="", kind="PRINCIPLED")
    base, m.base_color_tex = tex("Base Color", True, DEFAULT_COLOR)
    m.base_color = _clamp_color(base)
    metallic, m.metallic_tex = tex("Metallic", False, 0.0)
    m.metallic = clamp(finite_or(metallic, 0.0), 0.0, 1.0)
    rough, m.roughness_tex = tex("Roughness", False, 0.5)
    m.roughness = clamp(finite_or(rough, 0.5), 0.0, 1.0)
    m.diffuse_roughness = num("Diffuse Roughness", 0.0, 0.0, 1.0)
    m.ior = num("IOR", 1.5, 1.0, 100.0)
    m.specular_ior_level = num("Specular IOR Level", 0.5, 0.0, 1e3)
    m.specular_tint = tuple(max(0.0, x) for x in col("Specular Tint", (1.0, 1.0, 1.0)))
    ecol, etex = tex("Emission Color", True, (0.0, 0.0, 0.0))
    m.emission, m.emission_tex = _textured_emission(ecol, etex, num("Emission Strength", 0.0, 0.0, 3.0e38))
    # GGX drops the energy compensation (files from Blender 2.8-3.x); Multiscatter GGX is the
    # default and any other value falls back to it.
    m.distribution = "GGX" if getattr(node, "distribution", "MULTI_GGX") == "GGX" else "MULTI_GGX"
    for name, inactive in _PRINCIPLED_UNSUPPORTED:
        sock = node.inputs.get(name)
        if sock is None:
            continue
        if sock.is_linked or abs(finite_or(sock.default_value, inactive) - inactive) > 1e-6:
            issues.add(f"Principled '{name}' not supported (using {format_value(inactive)})")
    if node.inputs.get("Alpha") is not None:
        a, m.alpha_tex = _textured_input(node, "Alpha", False, issues, groups, alpha_ok=True)
        m.alpha = clamp(finite_or(a, 1.0), 0.0, 1.0)
        if (m.alpha < 1.0 or m.alpha_tex is not None) and max(m.emission) > 0.0:
            issues.add("Principled 'Alpha' on an emissive material not supported (rendered opaque)")
    _normal_input(node, m, issues, groups)
    return m


def _normal_input(node, m, issues, groups=()):
    """A tangent-space Normal Map node fed by an Image Texture on the BSDF's Normal input ->
    m.normal_tex, m.normal_strength (times Normal Map Scale); anything else on it is warned."""
    normal = node.inputs.get("Normal")
    scale = _OPTIONS.get().normal_map_scale
    if normal is None or not normal.is_linked or scale <= 0.0:
        return
    res = resolve_socket(normal, groups)
    if res is None or res[0] != "node":
        return
    nm, g = res[1], res[3]
    if nm.bl_idname != "ShaderNodeNormalMap":
        issues.add(f"{nm.bl_label} on the Normal not supported (using the mesh's shading normal)")
        return
    if nm.space != "TANGENT":
        issues.add(f"Normal Map space {nm.space} not supported (using the mesh's shading normal)")
        return
    if nm.uv_map:
        issues.add(f"Normal Map UV map '{nm.uv_map}' not supported (the render UV map is used)")
    _, slot = _textured_input(nm, "Color", True, issues, g)
    if slot is None:
        issues.add("Normal Map without an Image Texture on its Color not supported (using the "
                   "mesh's shading normal)")
        return
    strength = finite_or(_input_value(nm, "Strength", False, issues, g), 1.0)
    m.normal_tex = slot
    m.normal_strength = max(0.0, float(strength)) * float(scale)


def uses_normal_map(material):
    """Whether a material has a Normal Map node (its meshes then export MikkTSpace tangents)."""
    tree = getattr(material, "node_tree", None) if material is not None else None
    if tree is None:
        return False
    return _OPTIONS.get().normal_map_scale > 0.0 and any(
        n.bl_idname == "ShaderNodeNormalMap" for n in _all_nodes(tree))


def _all_nodes(tree, depth=0):
    for n in tree.nodes:
        yield n
        if n.bl_idname == "ShaderNodeGroup" and n.node_tree is not None and depth < 8:
            yield from _all_nodes(n.node_tree, depth + 1)


def _diffuse(node, issues, groups):
    m = MaterialData(name="", kind="DIFFUSE")
    color, m.base_color_tex = _textured_input(node, "Color", True, issues, groups)
    m.base_color = _clamp_color(color)
    m.roughness = 1.0
    # Roughness > 0 is Cycles' Oren-Nayar (energy-preserving since Blender 4.3).
    m.diffuse_roughness = clamp(
        finite_or(_input_value(node, "Roughness", False, issues, groups), 0.0), 0.0, 1.0)
    _normal_input(node, m, issues, groups)
    return m


# Glossy BSDF "Distribution" -> the lobe the core renders it with (None: exact).
_GLOSSY_DISTRIBUTIONS = {"GGX": "GGX", "MULTI_GGX": "MULTI_GGX"}


def _glossy(node, issues, groups):
    """Glossy BSDF (ShaderNodeBsdfAnisotropic): one GGX lobe, colour as constant Fresnel."""
    m = MaterialData(name="", kind="GLOSSY", metallic=0.0)
    color, m.base_color_tex = _textured_input(node, "Color", True, issues, groups)
    m.base_color = _clamp_color(color)
    rough, m.roughness_tex = _textured_input(node, "Roughness", False, issues, groups)
    m.roughness = clamp(finite_or(rough, 0.5), 0.0, 1.0)
    dist = getattr(node, "distribution", "MULTI_GGX")
    m.distribution = _GLOSSY_DISTRIBUTIONS.get(dist, "GGX")
    if dist not in _GLOSSY_DISTRIBUTIONS:
        issues.add(f"Glossy BSDF distribution '{dist}' not supported (rendered as GGX)")
    aniso = node.inputs.get("Anisotropy")
    if aniso is not None and (aniso.is_linked or abs(finite_or(aniso.default_value, 0.0)) > 1e-6):
        issues.add("Glossy BSDF 'Anisotropy' not supported (rendered isotropic)")
    _normal_input(node, m, issues, groups)
    return m


def _emission_shader(node, issues, groups):
    col, etex = _textured_input(node, "Color", True, issues, groups)
    strength = finite_or(_input_value(node, "Strength", False, issues, groups), 0.0)
    emission, etex = _textured_emission(col or (1.0, 1.0, 1.0), etex, strength)
    return MaterialData(name="", kind="EMISSION", base_color=(0.0, 0.0, 0.0),
                        emission=emission, emission_tex=etex)


def _textured_emission(color, slot, strength):
    """(emission, emission_tex): with an image on the colour, the core multiplies the texture by
    `emission`, which is then the strength alone."""
    if slot is not None:
        e = _emission((1.0, 1.0, 1.0), strength)
        return (e, slot) if max(e) > 0.0 else ((0.0, 0.0, 0.0), None)
    return _emission(color, strength), None


def _mixed_emission(a, wa, b, wb, issues):
    """(emission, emission_tex) of wa * a + wb * b. Exact unless both sides emit and one of them
    through a texture (the core has one texture per material): then the textured side is kept."""
    ea = tuple(wa * x for x in a.emission)
    eb = tuple(wb * x for x in b.emission)
    ta, tb = a.emission_tex, b.emission_tex
    if ta is None and tb is None:
        return tuple(x + y for x, y in zip(ea, eb)), None
    if ta is not None and tb is not None and ta.texture is tb.texture and \
            (ta.extension, ta.interpolation, tuple(ta.uv_map)) == (tb.extension, tb.interpolation, tuple(tb.uv_map)):
        return tuple(x + y for x, y in zip(ea, eb)), ta
    keep_a = ta is not None and (tb is None or max(ea) >= max(eb))
    kept, other = (ea, eb) if keep_a else (eb, ea)
    if max(other) > 0.0:
        issues.add("Mix/Add of a textured emission with another emission not supported (the "
                   "textured one kept, the other dropped)")
    return kept, (ta if keep_a else tb)


def _clamp_color(c):
    if c is None:
        return DEFAULT_COLOR
    return tuple(clamp(finite_or(x, 0.0), 0.0, 1.0) for x in c)


def _emission(color, strength):
    s = finite_or(strength, 0.0)
    out = tuple(max(0.0, finite_or(x, 0.0) * s) for x in color)
    return out if all(math.isfinite(x) for x in out) else (0.0, 0.0, 0.0)


def _black():
    return MaterialData(name="", kind="DIFFUSE", base_color=(0.0, 0.0, 0.0), roughness=1.0)


def _is_pure_emission(m):
    return m.kind == "EMISSION"


def _diffuse_glossy(a, wa, b, wb, emission, issues, emission_tex=None):
    """A Diffuse and a Glossy node weighted wa, wb (either order), as one DIFFUSE_GLOSSY material;
    None when a and b are not such a pair."""
    kinds = (a.kind, b.kind)
    if kinds not in (("DIFFUSE", "GLOSSY"), ("GLOSSY", "DIFFUSE")):
        return None
    (d, wd), (g, wg) = ((a, wa), (b, wb)) if a.kind == "DIFFUSE" else ((b, wb), (a, wa))
    out = MaterialData(name="", kind="DIFFUSE_GLOSSY", base_color=d.base_color, metallic=0.0,
                       base_color_tex=d.base_color_tex, diffuse_roughness=d.diffuse_roughness,
                       roughness=g.roughness, roughness_tex=g.roughness_tex,
                       distribution=g.distribution, glossy_color=g.base_color,
                       diffuse_weight=wd, glossy_weight=wg, emission=emission, emission_tex=emission_tex,
                       normal_tex=d.normal_tex or g.normal_tex,
                       normal_strength=d.normal_strength if d.normal_tex else g.normal_strength)
    if d.normal_tex is not None and g.normal_tex is not None and d.normal_tex != g.normal_tex:
        issues.add("different normal maps on a Diffuse and a Glossy BSDF not supported (using "
                   "the Diffuse's)")
    if g.base_color_tex is not None:
        issues.add("Glossy BSDF colour texture in a Mix/Add with a Diffuse BSDF not supported "
                   f"(using the socket value {format_value(g.base_color)})")
    return out


def _mix(a, b, fac, issues):
    """(1-fac)*a + fac*b: emission is mixed exactly; a Diffuse and a Glossy node exactly
    (DIFFUSE_GLOSSY); other surfaces come from the dominant side (scaled by its weight when the
    other side is pure emission)."""
    emission, etex = _mixed_emission(a, 1.0 - fac, b, fac, issues)
    pair = _diffuse_glossy(a, 1.0 - fac, b, fac, emission, issues, etex)
    if pair is not None:
        return pair
    if _is_pure_emission(a) and _is_pure_emission(b):
        return MaterialData(name="", kind="EMISSION", base_color=(0.0, 0.0, 0.0),
                            emission=emission, emission_tex=etex)
    if _is_pure_emission(a) or _is_pure_emission(b):
        surf, w = (b, fac) if _is_pure_emission(a) else (a, 1.0 - fac)
        out = MaterialData(**{**surf.__dict__})
        out.base_color = tuple(w * x for x in surf.base_color)
        out.emission, out.emission_tex = emission, etex
        if surf.base_color_tex is not None and w < 1.0:
            issues.add("Mix Shader weight on a textured base colour not applied")
        # A colour scale is exact for a lobe linear in its colour: Lambert and single-scatter
        # Glossy; the energy compensation of the others depends on the colour itself.
        exact = (surf.kind == "DIFFUSE" and surf.diffuse_roughness == 0.0) or (
            surf.kind == "GLOSSY" and surf.distribution == "GGX")
        if not exact and w < 1.0:
            issues.add("Mix Shader of emission and BSDF approximated (the BSDF's colour "
                       f"scaled by {format_value(w)})")
        return out
    dominant = a if fac < 0.5 else b
    out = MaterialData(**{**dominant.__dict__})
    out.emission, out.emission_tex = emission, etex
    if 0.0 < fac < 1.0:
        issues.add(f"Mix Shader approximated by its dominant input (input "
                   f"{1 if fac < 0.5 else 2} of Fac {format_value(fac)})")
    return out


def _add(a, b, issues):
    emission, etex = _mixed_emission(a, 1.0, b, 1.0, issues)
    pair = _diffuse_glossy(a, 1.0, b, 1.0, emission, issues, etex)
    if pair is not None:
        return pair
    if _is_pure_emission(a) and _is_pure_emission(b):
        return MaterialData(name="", kind="EMISSION", base_color=(0.0, 0.0, 0.0),
                            emission=emission, emission_tex=etex)
    surf = b if _is_pure_emission(a) else a
    if not _is_pure_emission(a) and not _is_pure_emission(b):
        issues.add("Add Shader of two BSDFs approximated by its first input (the second "
                   "BSDF ignored, emissions added)")
    out = MaterialData(**{**surf.__dict__})
    out.emission, out.emission_tex = emission, etex
    return out


def _shader(socket, issues, groups=(), depth=0):
    """MaterialData for whatever is connected to a shader socket."""
    if depth > 32:
        issues.add("shader tree too deep (using the default surface below depth 32)")
        return default_material("")
    res = resolve_socket(socket, groups)
    if res is None or res[0] == "value":
        return None  # nothing connected
    node, _, groups = res[1], res[2], res[3]
    idn = node.bl_idname
    if idn == "ShaderNodeBsdfPrincipled":
        return _principled(node, issues, groups)
    if idn == "ShaderNodeBsdfDiffuse":
        return _diffuse(node, issues, groups)
    if idn == "ShaderNodeBsdfAnisotropic":
        return _glossy(node, issues, groups)
    if idn == "ShaderNodeEmission":
        return _emission_shader(node, issues, groups)
    if idn == "ShaderNodeHoldout":
        issues.add("Holdout rendered as opaque black (RGB 0 as in Cycles, but alpha 1 where "
                   "Cycles cuts a hole with alpha 0)")
        return holdout_material("")
    if idn == "ShaderNodeMixShader":
        fac = clamp(finite_or(_input_value(node, "Fac", False, issues, groups, "Mix Shader Fac"),
                              0.5), 0.0, 1.0)
        a = _shader(node.inputs[1], issues, groups, depth + 1) or _black()
        b = _shader(node.inputs[2], issues, groups, depth + 1) or _black()
        return _mix(a, b, fac, issues)
    if idn == "ShaderNodeAddShader":
        a = _shader(node.inputs[0], issues, groups, depth + 1)
        b = _shader(node.inputs[1], issues, groups, depth + 1)
        if a is None or b is None:
            return a or b
        return _add(a, b, issues)
    # Anything else (Glass, Toon, Sheen, ...): keep its colour on a grey-default Principled.
    m = MaterialData(name="", kind="PRINCIPLED")
    for name in ("Color", "Base Color"):
        if node.inputs.get(name) is not None:
            m.base_color = _clamp_color(_input_value(node, name, True, issues, groups))
            break
    else:
        m.base_color = DEFAULT_COLOR
    issues.add(f"{node.bl_label or idn} shader not supported (approximated as a Principled "
               f"BSDF, base colour {format_value(m.base_color)}, roughness "
               f"{format_value(m.roughness)})")
    return m


def convert_material(material, warnings):
    """Blender Material -> MaterialData; problems become one warning for this material."""
    if material is None:
        return default_material()
    issues = _Issues()
    name = material.name
    tree = material.node_tree
    result = None
    if tree is None:
        # Only materials from old files without nodes end up here: use the viewport colours.
        result = MaterialData(name=name, kind="PRINCIPLED",
                              base_color=_clamp_color(rgb(material.diffuse_color)),
                              metallic=clamp(finite_or(material.metallic, 0.0), 0.0, 1.0),
                              roughness=clamp(finite_or(material.roughness, 0.5), 0.0, 1.0))
    else:
        try:
            out = tree.get_output_node("CYCLES")
            if out is None:
                issues.add("no Material Output node (rendered black)")
                result = _black()
            else:
                surface = out.inputs.get("Surface")
                if is_volume_only(material):
                    issues.add("volume-only material (Volume output, no Surface) rendered as "
                               "nothing: objects with only such materials are left out (no "
                               "scattering, absorption or shadow); faces of a mesh with other "
                               "materials render black")
                elif out.inputs.get("Volume") is not None and out.inputs["Volume"].is_linked:
                    issues.add("volume shader not supported (ignored: the surface only)")
                if out.inputs.get("Displacement") is not None and \
                        out.inputs["Displacement"].is_linked:
                    issues.add("displacement not supported (rendered undisplaced)")
                result = _shader(surface, issues) if surface is not None else None
                if result is None:
                    result = _black()  # Cycles: an unconnected surface renders black
        except Exception as exc:  # a malformed tree must never stop the render
            issues.add(f"node tree could not be read ({type(exc).__name__}: {exc}; using the "
                       "default surface)")
            result = default_material()
    result.name = name
    if issues.items:
        warnings.add(f"Material '{name}': " + "; ".join(issues.items), key=("material", name))
    return result
