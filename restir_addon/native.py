# The only module that imports _restir_native: SceneData -> native Scene, renderer factory.
import math

import numpy as np

from .utils import run_cancellable

try:
    import _restir_native as _rn
    _IMPORT_ERROR = None
except ImportError as exc:  # the add-on still registers, so the error reaches the user
    _rn = None
    _IMPORT_ERROR = exc


class NativeUnavailable(RuntimeError):
    pass


def module():
    """The _restir_native module, or a clear error telling how to get it."""
    if _rn is None:
        raise NativeUnavailable(
            "RESTIR native core '_restir_native' is not importable "
            f"({_IMPORT_ERROR}). Build it with tools/setup.sh or install the extension "
            "package that bundles its wheel.")
    return _rn


def available():
    return _rn is not None


def version():
    return dict(module().version())


def _f32(a, shape_tail):
    a = np.ascontiguousarray(a, dtype=np.float32)
    return a.reshape((-1,) + shape_tail)


def _i32(a, shape_tail=()):
    a = np.ascontiguousarray(a, dtype=np.int32)
    return a.reshape((-1,) + shape_tail)


def _vec3(v):
    return (float(v[0]), float(v[1]), float(v[2]))


_MATERIAL_KINDS = ("PRINCIPLED", "DIFFUSE", "EMISSION", "GLOSSY", "DIFFUSE_GLOSSY")
_ALL_SETS = (1 << 64) - 1  # light/shadow linking: every set (no linking)
_LIGHT_TYPES = ("POINT", "SPOT", "RECT", "DISK", "SUN")


def _texture_ref(rn, slot, tex_ids):
    r = rn.TextureRef()
    r.texture = int(tex_ids[id(slot.texture)])
    r.extension = getattr(rn.TexExtension, slot.extension)
    r.interpolation = getattr(rn.TexInterpolation, slot.interpolation)
    r.channel = int(slot.channel)
    r.uv_map = [float(x) for x in slot.uv_map]
    return r


def _material(rn, md, tex_ids=None):
    m = rn.Material()
    kind = md.kind if md.kind in _MATERIAL_KINDS else "PRINCIPLED"
    m.kind = getattr(rn.MaterialKind, kind)
    m.base_color = _vec3(md.base_color)
    m.metallic = float(md.metallic)
    m.roughness = float(md.roughness)
    m.diffuse_roughness = float(getattr(md, "diffuse_roughness", 0.0))
    m.ior = float(md.ior)
    m.specular_ior_level = float(md.specular_ior_level)
    m.specular_tint = _vec3(md.specular_tint)
    m.emission = _vec3(md.emission)
    m.diffuse_weight = float(getattr(md, "diffuse_weight", 1.0))
    m.glossy_weight = float(getattr(md, "glossy_weight", 0.0))
    m.glossy_color = _vec3(getattr(md, "glossy_color", (1.0, 1.0, 1.0)))
    m.microfacet = (rn.MicrofacetModel.GGX if getattr(md, "distribution", "MULTI_GGX") == "GGX"
                    else rn.MicrofacetModel.MULTI_GGX)
    m.normal_strength = float(getattr(md, "normal_strength", 1.0))
    m.alpha = float(getattr(md, "alpha", 1.0))
    for name in _TEXTURED_INPUTS:
        slot = getattr(md, name, None)
        if slot is not None and tex_ids is not None:
            setattr(m, name, _texture_ref(rn, slot, tex_ids))
    return m


_TEXTURED_INPUTS = ("base_color_tex", "roughness_tex", "metallic_tex", "emission_tex", "normal_tex",
                    "alpha_tex")


def unique_textures(materials):
    """The distinct texel arrays (export.texture.TextureData) the materials' slots refer to,
    in first-use order: an image shared by many materials is added to the core once."""
    seen, out = set(), []
    for m in materials:
        for name in _TEXTURED_INPUTS:
            slot = getattr(m, name, None)
            if slot is not None and id(slot.texture) not in seen:
                seen.add(id(slot.texture))
                out.append(slot.texture)
    return out


def _add_texture(s, td):
    if td.texels.dtype == np.uint8:
        return s.add_texture_u8(int(td.width), int(td.height), np.ascontiguousarray(td.texels),
                                bool(td.srgb))
    return s.add_texture_f32(int(td.width), int(td.height),
                             np.ascontiguousarray(td.texels, dtype=np.float32))


def light_group_indices(scene_data):
    """Light group name -> pass index (the view layer's order); "" and unknown names: none."""
    return {name: i for i, name in enumerate(getattr(scene_data, "lightgroups", ())) if name}


def _light(rn, ld):
    lt = rn.Light()
    lt.type = getattr(rn.LightType, ld.type)
    lt.position = _vec3(ld.position)
    lt.direction = _vec3(ld.direction)
    lt.axis_u = _vec3(ld.axis_u)
    lt.axis_v = _vec3(ld.axis_v)
    lt.emission = _vec3(ld.emission)
    lt.radius = float(ld.radius)
    lt.soft_falloff = bool(ld.soft_falloff)
    lt.spot_half_angle = float(ld.spot_half_angle)
    lt.spot_blend = float(ld.spot_blend)
    lt.spot_square = bool(ld.spot_square)
    lt.spread = float(getattr(ld, "spread", math.pi))
    lt.sun_half_angle = float(ld.sun_half_angle)
    lt.visible_camera = bool(ld.visible_camera)
    lt.cast_shadow = bool(ld.cast_shadow)
    lt.diffuse_factor = float(ld.diffuse_factor)
    lt.specular_factor = float(ld.specular_factor)
    lt.key = int(ld.key)
    return lt


def _camera(rn, cd):
    c = rn.Camera()
    c.type = rn.CameraType.ORTHOGRAPHIC if cd.type == "ORTHOGRAPHIC" else \
        rn.CameraType.PERSPECTIVE
    c.world_from_camera = _f32(cd.world_from_camera, (4,)).reshape(4, 4)
    c.half_width = float(cd.half_width)
    c.half_height = float(cd.half_height)
    c.shift_x = float(cd.shift_x)
    c.shift_y = float(cd.shift_y)
    c.clip_start = float(cd.clip_start)
    c.clip_end = float(cd.clip_end)
    return c


class SceneAssets:
    """The meshes, textures and world map of the last native Scene built with it, for the next
    build: a mesh whose MeshData is the very object of the last build (the viewport's export
    cache hands back the same object for an unchanged mesh) is reused with its validation and
    BVH, so moving an object or editing a light re-commits only the top level; the same holds
    for textures (TextureData) and the world map (its key). Counters say what was reused."""

    def __init__(self):
        self.meshes = {}    # id(MeshData) -> (MeshData, MeshHandle); the object keeps the id unique
        self.textures = {}  # id(TextureData) -> (TextureData, TextureHandle)
        self.world = None   # (world map key, an uncommitted Scene holding only that map)
        self.meshes_reused = 0
        self.meshes_built = 0
        self.textures_reused = 0
        self.world_maps_reused = 0

    def _cached(self, table, obj):
        entry = table.get(id(obj))
        return entry[1] if entry is not None and entry[0] is obj else None


class BuildCancelled(Exception):
    """should_cancel() answered True while the native Scene was built (Esc during the BVH)."""


def _commit(s, should_cancel):
    """s.commit() on a worker thread (the core releases the GIL) while this thread polls
    should_cancel() every 50 ms and, on True, stops the build inside Embree."""
    if should_cancel is None:
        return s.commit()
    # One poll before the build: a small scene can commit within the first 50 ms wait, and an Esc
    # pressed during the export must still stop it (the core keeps a cancel issued before commit).
    if should_cancel():
        s.cancel_commit()
    try:
        report, cancelled = run_cancellable(s.commit, should_cancel, s.cancel_commit, name="restir-commit")
    except module().BuildCancelled:
        raise BuildCancelled("scene build cancelled") from None
    if cancelled:
        raise BuildCancelled("scene build cancelled")  # it finished before the cancel reached it
    return report


def build_native_scene(scene_data, assets=None, should_cancel=None):
    """Create and commit a native Scene from SceneData. Returns (scene, commit_report).
    assets: a SceneAssets to reuse from (and update for the next build); None builds all.
    should_cancel: optional callable polled during the BVH build; True raises BuildCancelled."""
    rn = module()
    s = rn.Scene()
    # Each image once, however many materials use it (TextureData identity).
    textures = unique_textures(scene_data.materials)
    tex_ids = {}
    for td in textures:
        h = assets._cached(assets.textures, td) if assets is not None else None
        if h is not None:
            tex_ids[id(td)] = s.add_texture_handle(h)
            assets.textures_reused += 1
        else:
            tex_ids[id(td)] = _add_texture(s, td)
    material_ids = [s.add_material(_material(rn, m, tex_ids)) for m in scene_data.materials]
    mesh_ids = []
    for md in scene_data.meshes:
        h = assets._cached(assets.meshes, md) if assets is not None else None
        if h is not None:
            mesh_ids.append(s.add_mesh_handle(h))
            assets.meshes_reused += 1
            continue
        if assets is not None:
            assets.meshes_built += 1
        mesh_ids.append(s.add_mesh(
            _f32(md.positions, (3,)),
            _i32(md.indices, (3,)),
            None if md.corner_normals is None else _f32(md.corner_normals, (3,)),
            None if md.corner_uvs is None else _f32(md.corner_uvs, (2,)),
            None if md.material_indices is None else _i32(md.material_indices),
            None if getattr(md, "corner_tangents", None) is None else _f32(md.corner_tangents, (4,))))
    groups = light_group_indices(scene_data)
    for inst in scene_data.instances:
        ids = np.array([material_ids[i] for i in inst.materials] or [0], dtype=np.int32)
        s.add_instance(mesh_ids[inst.mesh], _f32(inst.world_from_object, (4,)).reshape(4, 4),
                       ids, int(inst.key), float(inst.terminator_offset),
                       groups.get(getattr(inst, "lightgroup", ""), -1),
                       int(getattr(inst, "receiver_set", 0)), int(getattr(inst, "blocker_set", 0)),
                       int(getattr(inst, "light_sets", _ALL_SETS)), int(getattr(inst, "shadow_sets", _ALL_SETS)))
    ies_ids = {}  # id(profile) -> Scene.add_ies index (one per distinct profile)
    for ld in scene_data.lights:
        if ld.type in _LIGHT_TYPES:
            lt = _light(rn, ld)
            prof = getattr(ld, "ies", None)
            if prof is not None:
                idx = ies_ids.get(id(prof))
                if idx is None:
                    h, v, rows = prof
                    idx = ies_ids[id(prof)] = s.add_ies(
                        np.asarray(h, np.float32), np.asarray(v, np.float32),
                        np.ascontiguousarray(rows, np.float32).ravel())
                lt.ies_profile = idx
                lt.ies_x, lt.ies_y, lt.ies_z = (_vec3(ld.ies_x), _vec3(ld.ies_y), _vec3(ld.ies_z))
            lt.group = groups.get(getattr(ld, "lightgroup", ""), -1)
            lt.light_sets = int(getattr(ld, "light_sets", _ALL_SETS))
            lt.shadow_sets = int(getattr(ld, "shadow_sets", _ALL_SETS))
            s.add_light(lt)
    s.set_world(_vec3(scene_data.world))
    s.set_world_group(groups.get(getattr(scene_data, "world_lightgroup", ""), -1))
    wm = getattr(scene_data, "world_map", None)
    if wm is not None:
        if assets is not None and assets.world is not None and assets.world[0] == wm.key:
            s.share_world_map_of(assets.world[1])
            assets.world_maps_reused += 1
        else:
            # The pixel array goes to the core as it is (float32, C-contiguous: no copy here).
            s.set_world_map(np.ascontiguousarray(wm.pixels, dtype=np.float32),
                            getattr(rn.EnvProjection, wm.projection),
                            getattr(rn.EnvInterpolation, wm.interpolation),
                            getattr(rn.EnvTransfer, wm.transfer),
                            np.ascontiguousarray(wm.rotation, dtype=np.float32).reshape(3, 3))
    cam_world = getattr(scene_data, "world_camera", None)
    if cam_world is not None:
        s.set_camera_world(_vec3(cam_world[0]))
        cm = cam_world[1]
        if cm is not None:
            s.set_camera_world_map(np.ascontiguousarray(cm.pixels, dtype=np.float32),
                                   getattr(rn.EnvProjection, cm.projection),
                                   getattr(rn.EnvInterpolation, cm.interpolation),
                                   getattr(rn.EnvTransfer, cm.transfer),
                                   np.ascontiguousarray(cm.rotation, dtype=np.float32).reshape(3, 3))
    if scene_data.camera is not None:
        s.set_camera(_camera(rn, scene_data.camera))
    report = _commit(s, should_cancel)
    if assets is not None:
        # Only what this Scene holds is kept: a mesh that left the scene frees its BVH.
        assets.meshes = {id(md): (md, s.mesh_handle(i))
                         for i, md in enumerate(scene_data.meshes)}
        assets.textures = {id(td): (td, s.texture_handle(tex_ids[id(td)])) for td in textures}
        if wm is None:
            assets.world = None
        elif assets.world is None or assets.world[0] != wm.key:
            holder = rn.Scene()
            holder.share_world_map_of(s)
            assets.world = (wm.key, holder)
    return s, dict(report)


def native_camera(camera_data):
    """CameraData -> native Camera (RestirSession.set_camera)."""
    return _camera(module(), camera_data)


def vector_pass(scene, camera_data, pre, post, width, height, samples=4, filter_width=1.5,
                filter_type="BLACKMAN_HARRIS", seed=0, threads=0):
    """Blender's Vector pass of a committed native Scene seen through camera_data: float32
    [height * width * 4], row 0 = bottom. pre / post: MotionStepData of the previous / next
    frame, or None (that half stays 0)."""
    rn = module()

    def step(md):
        if md is None:
            return None
        return rn.MotionStep(_camera(rn, md.camera), np.ascontiguousarray(md.keys, dtype=np.int64),
                             np.ascontiguousarray(md.world_from_object, dtype=np.float32).reshape(-1, 4, 4))

    p = rn.VectorPassParams()
    p.samples = int(samples)
    p.filter_width = float(filter_width)
    p.filter_type = getattr(rn.FilterType, filter_type)
    p.seed = int(seed)
    p.threads = int(threads)
    out = np.zeros(int(width) * int(height) * 4, dtype=np.float32)
    rn.vector_pass(scene, _camera(rn, camera_data), step(pre), step(post), int(width), int(height), p, out)
    return out


def reference_params(seed=0, threads=0, filter_width=1.5, film_transparent=False,
                     filter_type="BLACKMAN_HARRIS", light_tree=True):
    rn = module()
    p = rn.ReferenceParams()
    p.light_selection = rn.LightSelection.TREE if light_tree else rn.LightSelection.POWER
    p.seed = int(seed)
    p.threads = int(threads)
    p.filter_width = float(filter_width)
    p.filter_type = getattr(rn.FilterType, filter_type)
    p.film_transparent = bool(film_transparent)
    return p


def reference_renderer(scene, width, height, params):
    return module().ReferenceRenderer(scene, int(width), int(height), params)


# ---- ReSTIR session --------------------------------------------------------------------------

# Native struct -> attribute of RestirParams that holds it.
_PARAM_GROUPS = {
    "presampling": "PresamplingParams",
    "initial": "InitialSamplingParams",
    "temporal": "TemporalResamplingParams",
    "spatial": "SpatialResamplingParams",
    "shading": "ShadingParams",
}
_ENUM_TYPES = {
    "local_light_sampling": "LocalLightSampling",
    "bias_correction": "BiasCorrection",
    "checkerboard": "CheckerboardMode",
    "mode": "RenderMode",
    "resampling": "ResamplingMode",
}


def native_fields(struct_name):
    """Public data fields of a native parameter struct (for the property sync test)."""
    obj = getattr(module(), struct_name)()
    return sorted(n for n in dir(obj) if not n.startswith("_") and not callable(getattr(obj, n)))


def _assign(rn, target, field, value):
    if field in _ENUM_TYPES:
        value = getattr(getattr(rn, _ENUM_TYPES[field]), value)
    current = getattr(target, field)
    if isinstance(current, bool):
        value = bool(value)
    elif isinstance(current, int) and not hasattr(current, "name"):
        value = int(value)
    elif isinstance(current, float):
        value = float(value)
    setattr(target, field, value)


def restir_params(settings, seed=0, threads=0, filter_width=1.5, film_transparent=False, mode=None,
                  filter_type="BLACKMAN_HARRIS"):
    """rn.RestirParams from scene.restir (property groups mirror the native structs 1:1)."""
    rn = module()
    p = rn.RestirParams()
    for group, struct in _PARAM_GROUPS.items():
        src = getattr(settings, group)
        dst = getattr(p, group)
        for field in native_fields(struct):
            _assign(rn, dst, field, getattr(src, field))
        setattr(p, group, dst)
    f = p.frame
    f.seed = int(seed)
    f.threads = int(threads)
    f.filter_width = float(filter_width)
    f.filter_type = getattr(rn.FilterType, filter_type)
    f.film_transparent = bool(film_transparent)
    _assign(rn, f, "mode", mode or settings.render_mode)
    _assign(rn, f, "resampling", settings.resampling_mode)
    _assign(rn, f, "checkerboard", settings.checkerboard)
    f.pixel_jitter = bool(settings.pixel_jitter)
    f.emission_samples = int(settings.emission_samples)
    f.freeze_random = bool(settings.freeze_random)
    f.use_light_tree = bool(settings.use_light_tree)
    p.frame = f
    return p


def restir_session(width, height, params):
    return module().RestirSession(int(width), int(height), params)
