# Blender lights -> physical units exactly as Cycles converts them (docs/units.md).
#
# Verified against Cycles 5.0.1 renders (docs/units.md, How the factors were checked):
#   strength = color * (temperature_color if use_temperature) * energy * 2**exposure
#   POINT/SPOT  intensity I = strength / (4*pi) W/sr; normalize=False multiplies by the
#               sphere area 4*pi*r^2 (Cycles uses the placeholder area 4 when r = 0)
#   AREA        radiance L = strength / (pi * A), A = |X|*size_x * |Y|*size_y (* pi/4 for
#               DISK/ELLIPSE); normalize=False -> L = strength / pi
#   SUN         irradiance E = strength W/m^2 (normalize has no effect)
# The point/spot radius (shadow_soft_size) is NOT scaled by the object transform in Cycles
# (a scale-3 point light renders identically to scale 1), so it is passed through unscaled.
import dataclasses
import math

import numpy as np

from ..utils import finite_or, format_value, norm3, normalize, rgb, stable_keys
from . import ies as ies_mod
from .data import LightData
from .linking import NONE as NO_LINKING
from .linking import session_uid as _uid
from .material import constant_output, resolve_socket, socket_value

_AREA_SHAPES_ROUND = {"DISK", "ELLIPSE"}
_SPREAD_EPS = 1e-4
# Light > Spread below 1°: a collimated beam that uniform area sampling almost never finds;
# rendered at 1° with a warning (Cycles' kernel treats exactly 0 as a delta direction).
_MIN_SPREAD = math.radians(1.0)


def _spread(light, name, warnings):
    """Area light Spread (radians) for the core: pi (no attenuation) within _SPREAD_EPS of it,
    at least _MIN_SPREAD."""
    s = finite_or(getattr(light, "spread", math.pi), math.pi)
    if s >= math.pi - _SPREAD_EPS:
        return math.pi
    if s < _MIN_SPREAD:
        if warnings is not None:
            warnings.add(f"Light '{name}': area light spread below 1° rendered at 1°",
                         key=("light-spread", name))
        return _MIN_SPREAD
    return s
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
    return _light_nodes(light, warnings)[0]


def _ies_text(node, light, warnings):
    """The IES node's profile text (internal Text datablock or external file), or None (warned)."""
    try:
        if node.mode == "INTERNAL":
            if node.ies is None:
                raise ies_mod.IESError("no Text datablock")
            return node.ies.as_string()
        import bpy  # only here: the export tests run without a file
        path = bpy.path.abspath(node.filepath)
        with open(path, "r", encoding="latin-1") as f:
            return f.read()
    except (OSError, ies_mod.IESError, UnicodeError) as e:
        warnings.add(f"Light '{light.name}': IES profile not readable ({e}); the light renders "
                     "without it", key=("light-ies", light.name))
        return None


_IES_CACHE = {}


def _ies_profile(node, light, warnings):
    text = _ies_text(node, light, warnings)
    if text is None:
        return None
    prof = _IES_CACHE.get(text)
    if prof is None:
        try:
            prof = ies_mod.parse(text)
        except ies_mod.IESError as e:
            warnings.add(f"Light '{light.name}': IES profile not usable ({e}); the light renders "
                         "without it", key=("light-ies", light.name))
            return None
        if len(_IES_CACHE) > 64:
            _IES_CACHE.clear()
        prof = _IES_CACHE[text] = (tuple(prof[0]), tuple(prof[1]), tuple(tuple(r) for r in prof[2]))
    return prof


def _light_nodes(light, warnings):
    """(colour x strength multiplier, IES profile or None) of a light's node tree: an Emission
    node into the Light Output, its Strength a constant or an IES Texture's Fac (times the IES
    node's own Strength; the profile then shapes the light by direction)."""
    if not getattr(light, "use_nodes", False) or light.node_tree is None:
        return np.ones(3), None
    tree = light.node_tree
    out = tree.get_output_node("CYCLES")
    if out is None or out.inputs.get("Surface") is None:
        return np.ones(3), None
    res = resolve_socket(out.inputs["Surface"])
    if res is None or res[0] == "value":
        warnings.add(f"Light '{light.name}': node tree has no shader connected (light disabled)",
                     key=("light-nodes", light.name))
        return np.zeros(3), None
    node = res[1]
    if node.bl_idname != "ShaderNodeEmission":
        warnings.add(f"Light '{light.name}': {node.bl_label} in the light node tree not "
                     "supported (ignored: strength multiplier 1)", key=("light-nodes", light.name))
        return np.ones(3), None
    vals = []
    profile = None
    for name, want_color in (("Color", True), ("Strength", False)):
        sock = node.inputs[name]
        r = resolve_socket(sock)
        if (not want_color and r is not None and r[0] == "node"
                and r[1].bl_idname == "ShaderNodeTexIES" and r[2].identifier == "Fac"):
            ies_node = r[1]
            vec = ies_node.inputs.get("Vector")
            if vec is not None and vec.is_linked:
                warnings.add(f"Light '{light.name}': IES Texture with a linked Vector not supported "
                             "(read along the light's own normal)", key=("light-ies-vector", light.name))
            sr = resolve_socket(ies_node.inputs["Strength"])
            strength = (constant_output(sr[1], sr[2], False) if sr is not None and sr[0] == "node"
                        else None)
            if strength is None:
                src = sr[1] if sr is not None and sr[0] == "value" else ies_node.inputs["Strength"]
                if sr is not None and sr[0] == "node":
                    warnings.add(f"Light '{light.name}': {sr[1].bl_label} into the IES Strength not "
                                 "supported (using the socket value)", key=("light-nodes", light.name))
                strength = socket_value(src.default_value, False)
            profile = _ies_profile(ies_node, light, warnings)
            vals.append(float(strength))
            continue
        const = constant_output(r[1], r[2], want_color) if r is not None and r[0] == "node" else None
        if const is not None:
            vals.append(const)
        elif r is not None and r[0] == "node":
            value = socket_value(sock.default_value, want_color)
            warnings.add(f"Light '{light.name}': {r[1].bl_label} in the light node tree not "
                         f"supported (using the socket value {format_value(value)})",
                         key=("light-nodes", light.name))
            vals.append(value)
        else:
            src = r[1] if r is not None else sock
            vals.append(socket_value(src.default_value, want_color))
    mult = np.array(vals[0], dtype=np.float64) * float(vals[1])
    if profile is not None and light.type == "SUN":
        warnings.add(f"Light '{light.name}': IES profile on a sun not supported (ignored)",
                     key=("light-ies", light.name))
        profile = None
    return mult, profile


def _clamp32(values):
    """(emission clamped into float32 range as a float tuple, whether it was clamped)."""
    v = np.asarray(values, dtype=np.float64)
    clamped = bool(np.any(v > _FLOAT32_SAFE_MAX))
    if clamped:
        v = np.minimum(v, _FLOAT32_SAFE_MAX)
    return tuple(float(x) for x in v), clamped


def _overflow_warning(warnings, name):
    warnings.add(f"Light '{name}': strength overflows float32, clamped to 1e38",
                 key=("light-overflow", name))


def _emission32(values, warnings, name):
    """Clamp an emission triple into float32 range (energy 3e38 with exposure +32 is legal)."""
    v, clamped = _clamp32(values)
    if clamped:
        _overflow_warning(warnings, name)
    return v


def _skip(warnings, name, reason):
    warnings.add(f"Light '{name}' skipped: {reason}", key=("light-skip", name, reason))
    return None


def convert_light(obj, matrix_world, warnings, key=0, name=None, links=NO_LINKING):
    """Blender light object + its (instance) world matrix -> LightData, or None if it
    contributes nothing (zero/negative/non-finite strength, zero area, zero scale).
    links: the scene's Linking (export/linking.py), for the light's linking memberships."""
    light = obj.data
    name = name or obj.name
    ltype = light.type

    multiplier, profile = _light_nodes(light, warnings)
    strength = light_strength(light) * multiplier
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

    ld = LightData(name=name, type=ltype, key=int(key), lightgroup=str(getattr(obj, "lightgroup", "") or ""))
    ld.light_sets, ld.shadow_sets = links.emitter(_uid(obj))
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
        if profile is not None:
            ld.ies = profile
            ld.ies_x, ld.ies_y, ld.ies_z = tuple(x_axis), tuple(y_axis), tuple(z_axis)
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
        len_x = float(norm3(x_axis))
        len_y = float(norm3(y_axis))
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
        ld.spread = _spread(light, name, warnings)
        ld.type = "DISK" if shape in _AREA_SHAPES_ROUND else "RECT"
        ld.emission = _emission32(radiance, warnings, name)
        ld.direction = tuple(direction)
        ld.axis_u = tuple(x_axis * (0.5 * size_u))
        ld.axis_v = tuple(y_axis * (0.5 * size_v))
        if profile is not None:
            ld.ies = profile
            ld.ies_x, ld.ies_y, ld.ies_z = tuple(x_axis), tuple(y_axis), tuple(z_axis)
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


# ---- Bulk conversion --------------------------------------------------------------------------
#
# convert_light() above is the reference: one light at a time, ~100 small numpy and RNA calls
# each (~0.3 ms per light, 30 s for 100k instanced lights). The bulk path splits the same
# computation in two: everything that depends only on the light datablock and the object's
# visibility flags is computed once per (datablock, flags) source; everything that depends on the
# instance matrix is computed for all instances at once with numpy, with the same float64
# operations in the same order, so both paths give bit-identical LightData (tested).

_T_POINT, _T_SPOT, _T_AREA, _T_SUN, _T_OTHER = range(5)
_TYPE_CODES = {"POINT": _T_POINT, "SPOT": _T_SPOT, "AREA": _T_AREA, "SUN": _T_SUN}
_S_OK, _S_NONFINITE, _S_NEGATIVE, _S_ZERO = range(4)
_LIGHT_FIELDS = ("name", "type", "position", "direction", "axis_u", "axis_v", "emission",
                 "radius", "soft_falloff", "spot_half_angle", "spot_blend", "spot_square",
                 "sun_half_angle", "spread", "visible_camera", "cast_shadow", "diffuse_factor",
                 "specular_factor", "key", "lightgroup", "light_sets", "shadow_sets")


class _LightSource:
    """Raw RNA values of one light datablock + its object's flags: everything convert_light()
    reads that does not depend on the instance matrix. The arithmetic on them happens in
    LightBatch.convert(), vectorised over all sources."""

    def __init__(self, obj, warnings, links=NO_LINKING):
        light = obj.data
        self.ltype = light.type
        self.code = _TYPE_CODES.get(self.ltype, _T_OTHER)
        # The operands of light_strength() and _node_multiplier(), combined in the same order.
        self.color = rgb(light.color)
        self.temperature = rgb(light.temperature_color) if light.use_temperature else (1.0,) * 3
        self.energy = float(light.energy)
        self.exposure_scale = 2.0 ** float(light.exposure)  # Python pow, as light_strength()
        multiplier, self.ies = _light_nodes(light, warnings)
        self.multiplier = tuple(float(v) for v in multiplier)
        self.light_sets, self.shadow_sets = links.emitter(_uid(obj))
        self.visible_camera = bool(getattr(obj, "visible_camera", True))
        self.lightgroup = str(getattr(obj, "lightgroup", "") or "")
        self.cast_shadow = bool(light.use_shadow) and bool(getattr(obj, "visible_shadow", True))
        self.diffuse_factor = max(0.0, finite_or(light.diffuse_factor, 1.0)) * (
            1.0 if getattr(obj, "visible_diffuse", True) else 0.0)
        self.specular_factor = max(0.0, finite_or(light.specular_factor, 1.0)) * (
            1.0 if getattr(obj, "visible_glossy", True) else 0.0)
        self.normalize = bool(light.normalize)
        # LightData defaults for the fields a type does not set.
        self.radius, self.soft_falloff = 0.0, True
        self.spot_half_angle, self.spot_blend, self.spot_square = 0.0, 0.0, False
        self.sun_half_angle = 0.0
        self.point_factor = 1.0
        self.size_u = self.size_v = 0.0
        self.round = False
        self.spread = math.pi
        self.spread_clamped = False  # Spread below _MIN_SPREAD (warned per instance)
        if self.code in (_T_POINT, _T_SPOT):
            radius = max(0.0, finite_or(light.shadow_soft_size, 0.0))
            self.radius = radius
            self.point_factor = 4.0 * math.pi * radius * radius if radius > 0.0 else 4.0
            self.soft_falloff = bool(getattr(light, "use_soft_falloff", True))
            if self.code == _T_SPOT:
                self.spot_half_angle = 0.5 * float(light.spot_size)
                self.spot_blend = min(1.0, max(0.0, float(light.spot_blend)))
                self.spot_square = bool(light.use_square)
        elif self.code == _T_AREA:
            shape = light.shape
            self.size_u = float(light.size)
            self.size_v = float(light.size_y) if shape in ("RECTANGLE", "ELLIPSE") else self.size_u
            self.round = shape in _AREA_SHAPES_ROUND
            self.spread = _spread(light, "", None)
            self.spread_clamped = finite_or(getattr(light, "spread", math.pi), math.pi) < _MIN_SPREAD
        elif self.code == _T_SUN:
            self.sun_half_angle = 0.5 * max(0.0, float(light.angle))


def _source_emission(code, strength, energy, normalized, point_factor):
    """Per source: (status, strength, emission of POINT/SPOT/SUN after the float32 clamp, whether
    it was clamped), the vectorised form of convert_light()'s instance-independent steps."""
    with np.errstate(all="ignore"):
        nonfinite = ~np.isfinite(strength).all(axis=1)
        negative = (energy < 0.0) | (strength < 0.0).any(axis=1)
        zero = ~(strength > 0.0).any(axis=1)
        status = np.select([nonfinite, negative, zero], [_S_NONFINITE, _S_NEGATIVE, _S_ZERO],
                           _S_OK).astype(np.int8)
        intensity = strength / (4.0 * math.pi)
        intensity = np.where(normalized[:, None], intensity, intensity * point_factor[:, None])
        point = (code == _T_POINT) | (code == _T_SPOT)
        emission = np.where(point[:, None], intensity,
                            np.where((code == _T_SUN)[:, None], strength, 0.0))
        clamped = (emission > _FLOAT32_SAFE_MAX).any(axis=1)
        emission = np.where(clamped[:, None], np.minimum(emission, _FLOAT32_SAFE_MAX), emission)
    return status, emission, clamped


class LightBatch:
    """Light instances gathered during the depsgraph walk, converted together by convert()."""

    def __init__(self, links=NO_LINKING):
        self.links = links     # the scene's light and shadow linking (export/linking.py)
        self._source_index = {}
        self.sources = []      # _LightSource per (datablock, visibility flags)
        self.source = []       # per instance: index into sources
        self.matrices = []     # per instance: float64 [4, 4] world matrix
        self.keys = []         # per instance: key parts
        self.names = []

    def __len__(self):
        return len(self.source)

    def add(self, obj, obj_uid, matrix_world, key_parts, name, warnings):
        """Record one light instance; reads everything it needs now (the depsgraph iterator item
        dies after this iteration). obj_uid: session_uid of the original object; key_parts: the
        ints whose stable_key() is the light's key (hashed in bulk by convert())."""
        # Not obj.as_pointer(): Blender serves every dupli through one temporary object (a copy of
        # the instanced object, same flags and data). The original object + the light data
        # identify what convert_light() reads.
        skey = (obj_uid, obj.data.as_pointer())
        s = self._source_index.get(skey)
        if s is None:
            s = self._source_index[skey] = len(self.sources)
            self.sources.append(_LightSource(obj, warnings, self.links))
        self.source.append(s)
        self.matrices.append(np.array(matrix_world, dtype=np.float64))
        self.keys.append(key_parts)
        self.names.append(name)

    def _column(self, attr, dtype):
        return np.array([getattr(s, attr) for s in self.sources], dtype=dtype)

    def convert(self, warnings, check=None):
        """LightData for every recorded instance that contributes, in recording order; the same
        values and warnings as convert_light() per instance (warnings after those of the walk).
        check() (optional) is called between the phases (~0.2 s each at 10^5 lights)."""
        check = check or (lambda: None)
        n = len(self.source)
        if n == 0:
            return []
        g = np.array(self.source, dtype=np.intp)
        m = np.stack(self.matrices).reshape(n, 4, 4)
        src_code = self._column("code", np.int8)
        energy = self._column("energy", np.float64)
        with np.errstate(all="ignore"):
            # light_strength() * _node_multiplier(): (color * temperature) * energy * 2**exposure
            strength = (self._column("color", np.float64) * self._column("temperature", np.float64)
                        * energy[:, None] * self._column("exposure_scale", np.float64)[:, None]
                        * self._column("multiplier", np.float64))
        src_status, src_emission, src_clamped = _source_emission(
            src_code, strength, energy, self._column("normalize", bool),
            self._column("point_factor", np.float64))
        code, status = src_code[g], src_status[g]
        names = self.names
        notes = []  # (row, stage, message, key): replayed in per-light order at the end

        def note(mask, stage, message, key):
            """Queue message(name) with dedupe key(name) for every row of mask."""
            for i in np.flatnonzero(mask).tolist():
                name = names[i]
                notes.append((i, stage, message(name), key(name)))

        def skip(mask, stage, reason):
            note(mask, stage, lambda name: f"Light '{name}' skipped: {reason}",
                 lambda name: ("light-skip", name, reason))

        def overflow(mask, stage):
            note(mask, stage,
                 lambda name: f"Light '{name}': strength overflows float32, clamped to 1e38",
                 lambda name: ("light-overflow", name))

        skip(status == _S_NONFINITE, 0, "non-finite strength")
        skip(status == _S_NEGATIVE, 0, "negative strength not supported")
        ok = status == _S_OK
        finite = np.isfinite(m).all(axis=(1, 2))
        skip(ok & ~finite, 1, "non-finite transform")
        live = ok & finite

        with np.errstate(all="ignore"):
            x_axis, y_axis = m[:, :3, 0], m[:, :3, 1]
            position = m[:, :3, 3]
            neg_z = -m[:, :3, 2]
            len_z = norm3(neg_z)
            dir_ok = np.isfinite(len_z) & (len_z > 0.0)
            direction = neg_z / len_z[:, None]

            out_type = np.full(n, "", dtype=object)
            axis_u = np.zeros((n, 3))
            axis_v = np.zeros((n, 3))
            emission = src_emission[g]
            keep = np.zeros(n, dtype=bool)

            # POINT / SPOT
            ps = live & ((code == _T_POINT) | (code == _T_SPOT))
            clamped = src_clamped[g]
            overflow(ps & clamped, 2)
            direction[ps & ~dir_ok] = (0.0, 0.0, -1.0)
            len_z = np.where(ps & ~dir_ok, 1.0, len_z)
            point = ps & (code == _T_POINT)
            axis_u[point], axis_v[point] = x_axis[point], y_axis[point]
            out_type[point] = "POINT"
            keep |= point
            spot = ps & (code == _T_SPOT)
            len_x, len_y = norm3(x_axis), norm3(y_axis)
            scaled = (np.isfinite(len_x) & (len_x > 0.0) & np.isfinite(len_y) & (len_y > 0.0))
            skip(spot & ~scaled, 3, "zero scale")
            spot &= scaled
            axis_u[spot] = x_axis[spot] / len_z[spot, None]
            axis_v[spot] = y_axis[spot] / len_z[spot, None]
            out_type[spot] = "SPOT"
            keep |= spot

            # AREA
            area_rows = live & (code == _T_AREA)
            size_u = self._column("size_u", np.float64)[g]
            size_v = self._column("size_v", np.float64)[g]
            rnd = self._column("round", bool)[g]
            area = len_x * size_u * len_y * size_v
            area = np.where(rnd, area * (math.pi / 4.0), area)
            good = np.isfinite(area) & (area > 0.0) & dir_ok
            skip(area_rows & ~good, 2, "zero area (size or scale is 0)")
            area_rows &= good
            strength_i = strength[g]
            normalized = self._column("normalize", bool)[g]
            radiance = np.where(normalized[:, None], strength_i / (math.pi * area)[:, None],
                                strength_i / math.pi)
            rad_ok = np.isfinite(radiance).all(axis=1)
            skip(area_rows & ~rad_ok, 3, "non-finite radiance")
            area_rows &= rad_ok
            note(area_rows & self._column("spread_clamped", bool)[g], 4,
                 lambda name: f"Light '{name}': area light spread below 1° rendered at 1°",
                 lambda name: ("light-spread", name))
            big = (radiance > _FLOAT32_SAFE_MAX).any(axis=1)
            overflow(area_rows & big, 5)
            radiance = np.where(big[:, None], np.minimum(radiance, _FLOAT32_SAFE_MAX), radiance)
            emission[area_rows] = radiance[area_rows]
            axis_u[area_rows] = x_axis[area_rows] * (0.5 * size_u[area_rows, None])
            axis_v[area_rows] = y_axis[area_rows] * (0.5 * size_v[area_rows, None])
            out_type[area_rows & rnd] = "DISK"
            out_type[area_rows & ~rnd] = "RECT"
            keep |= area_rows

            # SUN
            sun = live & (code == _T_SUN)
            skip(sun & ~dir_ok, 2, "zero scale")
            sun &= dir_ok
            overflow(sun & clamped, 3)
            axis_u[sun], axis_v[sun] = x_axis[sun], y_axis[sun]
            out_type[sun] = "SUN"
            keep |= sun

        other = live & (code == _T_OTHER)
        for i in np.flatnonzero(other).tolist():
            reason = f"light type {self.sources[g[i]].ltype} not supported"
            notes.append((i, 2, f"Light '{names[i]}' skipped: {reason}",
                          ("light-skip", names[i], reason)))
        for _, _, message, key in sorted(notes, key=lambda t: (t[0], t[1])):
            warnings.add(message, key=key)

        check()
        rows = np.flatnonzero(keep)
        gk = g[rows]
        rl = rows.tolist()
        keys = stable_keys([self.keys[i] for i in rl])
        check()

        def per_source(attr):
            col = [getattr(s, attr) for s in self.sources]
            return [col[i] for i in gk.tolist()]

        def vec(a):
            return map(tuple, a[rows].tolist())

        columns = (
            [names[i] for i in rl], out_type[rows].tolist(), vec(position), vec(direction),
            vec(axis_u), vec(axis_v), vec(emission),
            per_source("radius"), per_source("soft_falloff"), per_source("spot_half_angle"),
            per_source("spot_blend"), per_source("spot_square"), per_source("sun_half_angle"),
            per_source("spread"), per_source("visible_camera"), per_source("cast_shadow"), per_source("diffuse_factor"),
            per_source("specular_factor"), keys, per_source("lightgroup"), per_source("light_sets"),
            per_source("shadow_sets"))
        out = [LightData(*values) for values in zip(*columns)]
        profiles = per_source("ies")
        for k, prof in enumerate(profiles):
            if prof is not None and out[k].type in ("POINT", "SPOT", "RECT", "DISK"):
                i = rl[k]
                out[k].ies = prof
                out[k].ies_x, out[k].ies_y, out[k].ies_z = (tuple(float(x) for x in m[i, :3, c])
                                                           for c in range(3))
        return out


# The positional LightData(*values) above relies on this order (the IES fields follow, set after).
assert tuple(f.name for f in dataclasses.fields(LightData))[:len(_LIGHT_FIELDS)] == _LIGHT_FIELDS
