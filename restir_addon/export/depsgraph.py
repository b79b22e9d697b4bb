# Walk depsgraph.object_instances: dedupe geometry, collect instances, materials and lights.
import numpy as np

from ..utils import finite_or, gc_paused, matrix_to_numpy, stable_key
from .data import CancelCheck, InstanceData, SceneData
from .light import LightBatch, convert_light
from .linking import Linking
from .material import (convert_material, default_material, holdout_material,
                       is_volume_only, uses_normal_map)
from .mesh import extract_mesh

# Curve, text, surface and metaball objects need no to_mesh(): in Blender 5.0 their evaluated
# geometry is listed as an extra MESH instance (parent = the object itself, verified), which is
# what Cycles renders too. Their own non-mesh entry is therefore skipped.
_MESH_LIKE = {"MESH"}
_UNSUPPORTED_GEOMETRY = {"CURVES", "POINTCLOUD", "VOLUME", "GREASEPENCIL"}


def _session_uid(idblock):
    if idblock is None:
        return 0
    orig = getattr(idblock, "original", None) or idblock
    return int(getattr(orig, "session_uid", 0) or 0)


def _is_portal(light):
    return light.type == "AREA" and bool(getattr(getattr(light, "cycles", None), "is_portal", False))


def instance_key(inst_parent, persistent_id, obj):
    """Stable identity: (instancer, persistent_id, object), never the name (names are reused
    after delete-and-recreate; session_uid is not)."""
    return stable_key(_session_uid(inst_parent), *persistent_id, _session_uid(obj))


class _Collector:
    def __init__(self, sd, cache=None, cancel=None):
        self.sd = sd
        self.cache = cache        # optional ExportCache (viewport): reuses meshes/materials
        self.cancel = cancel or CancelCheck()
        self.mesh_index = {}      # geometry key -> index into sd.meshes, or -1 (no triangles)
        self.material_index = {}  # material key -> index into sd.materials
        self.default_material = None
        self.holdout_material = None
        self.volume_only = set()  # indices of materials with only a Volume output
        self.object_flags = {}    # object uid -> (holdout, shadow catcher), read once per object
        self.normal_map_of = {}   # material key -> it has a Normal Map node (tangents needed)

    def material(self, mat):
        if mat is None:
            if self.default_material is None:
                self.sd.materials.append(default_material())
                self.default_material = len(self.sd.materials) - 1
            return self.default_material
        key = mat.original.as_pointer() if mat.original is not None else mat.as_pointer()
        idx = self.material_index.get(key)
        if idx is None:
            if self.cache is not None:
                self.sd.materials.append(self.cache.material(mat, self.sd.warnings))
            else:
                self.sd.materials.append(convert_material(mat, self.sd.warnings))
            idx = self.material_index[key] = len(self.sd.materials) - 1
            if is_volume_only(mat):
                self.volume_only.add(idx)
        return idx

    def holdout(self):
        if self.holdout_material is None:
            self.sd.materials.append(holdout_material())
            self.holdout_material = len(self.sd.materials) - 1
        return self.holdout_material

    def flags(self, obj, obj_uid, name, view_layer):
        """(holdout, shadow catcher) of a mesh object, with its warnings, once per object."""
        f = self.object_flags.get(obj_uid)
        if f is not None:
            return f
        orig = getattr(obj, "original", None) or obj
        holdout = bool(getattr(obj, "is_holdout", False))
        if not holdout and view_layer is not None:
            try:  # the view layer's collection holdout, as Cycles reads it
                holdout = bool(orig.holdout_get(view_layer=view_layer))
            except (AttributeError, RuntimeError, TypeError):
                pass
        catcher = bool(getattr(obj, "is_shadow_catcher", False))
        w = self.sd.warnings
        if holdout:
            w.add(f"Object '{orig.name}': holdout rendered as opaque black (RGB 0 as in Cycles, "
                  "but alpha 1 where Cycles cuts a hole with alpha 0)", key=("holdout", orig.name))
        if catcher:
            w.add(f"Object '{orig.name}': shadow catcher not supported (rendered as a regular "
                  "object with its own material)", key=("shadow-catcher", orig.name))
        f = self.object_flags[obj_uid] = (holdout, catcher)
        return f

    def normal_mapped(self, mat):
        if mat is None:
            return False
        key = mat.original.as_pointer() if mat.original is not None else mat.as_pointer()
        v = self.normal_map_of.get(key)
        if v is None:
            v = self.normal_map_of[key] = uses_normal_map(mat)
        return v

    def slot_materials(self, obj, mesh):
        mats = [slot.material for slot in obj.material_slots]
        if not mats and mesh is not None:
            # Geometry Nodes output can carry materials the object has no slots for.
            mats = list(mesh.materials)
        return mats or [None]

    def geometry(self, obj, key, num_slots, tangents=False):
        idx = self.mesh_index.get((key, tangents))
        if idx is not None:
            return idx
        self.cancel.check()
        if self.cache is not None:
            md = self.cache.geometry(obj, num_slots, tangents)
        else:
            md = extract_mesh(obj.data, name=obj.data.name, num_slots=num_slots,
                              check=self.cancel.check, tangents=tangents)
        if md is not None and tangents and md.tangent_error:
            self.sd.warnings.add(
                f"Mesh '{md.name}': normal map without tangents ({md.tangent_error}; the mesh's "
                "shading normal is used)", key=("mesh-tangents", md.name))
        if md is not None and md.dropped_nonfinite:
            n = md.dropped_nonfinite
            self.sd.warnings.add(
                f"Mesh '{md.name}': {n} triangle{'s' if n != 1 else ''} with non-finite (NaN/Inf) "
                "vertex positions dropped", key=("mesh-nonfinite", md.name))
        if md is None or md.num_triangles == 0:
            idx = -1
        else:
            self.sd.meshes.append(md)
            idx = len(self.sd.meshes) - 1
        self.mesh_index[(key, tangents)] = idx
        return idx


def instance_transforms(depsgraph, should_cancel=None):
    """Keys and world transforms of the mesh instances collect_objects() would export (the same
    instance_key rule), without their geometry: the objects' motion for the Vector pass.
    Returns (int64 [n], float32 [n, 4, 4])."""
    cancel = CancelCheck(should_cancel)
    parents = {}
    keys, mats = [], []
    for inst in depsgraph.object_instances:
        cancel.tick()
        if not inst.show_self:
            continue
        obj = inst.object
        if obj.type not in _MESH_LIKE or obj.data is None:
            continue
        if inst.is_instance:
            parent = inst.parent
            uid = parents.get(parent)
            if uid is None:
                uid = parents[parent] = _session_uid(parent)
            key = stable_key(uid, *tuple(inst.persistent_id), _session_uid(obj))
        else:
            key = stable_key(0, 0, _session_uid(obj))
        keys.append(key)
        mats.append(matrix_to_numpy(inst.matrix_world))
    if not keys:
        return np.zeros(0, np.int64), np.zeros((0, 4, 4), np.float32)
    return np.array(keys, dtype=np.int64), np.ascontiguousarray(np.stack(mats), dtype=np.float32)


def collect_objects(depsgraph, sd: SceneData, cache=None, per_light=False, should_cancel=None):
    """Fill sd.meshes/instances/materials/lights from the evaluated depsgraph.

    cache (optional, used by the viewport) provides geometry(obj, num_slots) -> MeshData or None
    and material(mat, warnings) -> MaterialData, so unchanged meshes and materials are not
    exported again; lights and instance transforms are always read afresh.

    Lights are gathered during the walk and converted in bulk afterwards (LightBatch);
    per_light=True converts each one inside the walk with convert_light() instead, the
    reference the bulk path is tested and benchmarked against.

    should_cancel (optional callable, e.g. RenderEngine.test_break) is polled every 64 instances
    and around every mesh extraction; when it returns True, ExportCancelled is raised."""
    with gc_paused():
        return _collect(depsgraph, sd, cache, per_light, CancelCheck(should_cancel))


def _collect(depsgraph, sd, cache, per_light, cancel):
    col = _Collector(sd, cache, cancel)
    warnings = sd.warnings
    view_layer = getattr(depsgraph, "view_layer", None)
    links = Linking(depsgraph, warnings)  # light and shadow linking, as Blender computes them
    batch = None if per_light else LightBatch(links)
    parents = {}  # instancer -> (session uid, name): one instancer often serves 10^5 instances
    for inst in depsgraph.object_instances:
        # The iterator item dies after this iteration: read everything needed right here.
        cancel.tick()
        if not inst.show_self:
            continue  # "instancer only" emitters and similar, as Cycles skips them
        obj = inst.object
        otype = obj.type
        if otype not in _MESH_LIKE and otype != "LIGHT":
            if otype in _UNSUPPORTED_GEOMETRY:
                warnings.add(f"{otype.title()} objects are not supported (skipped)",
                             key=("type", otype))
            continue
        is_instance = inst.is_instance
        if is_instance:
            parent = inst.parent
            # Instancers are real evaluated objects (RNA wrappers hash by pointer); the instanced
            # object is not cached: Blender serves every dupli through one temporary object.
            pinfo = parents.get(parent)
            if pinfo is None:
                pinfo = parents[parent] = (_session_uid(parent), parent.name if parent else "")
            parent_uid, pid = pinfo[0], tuple(inst.persistent_id)
            name = f"{pinfo[1]}/{obj.name}"
        else:
            parent_uid, pid, name = 0, (0,), obj.name
        obj_uid = _session_uid(obj)
        # The parts of instance_key(parent, pid, obj); lights hash theirs in bulk.
        key_parts = (parent_uid, *pid, obj_uid)

        if otype == "LIGHT":
            if _is_portal(obj.data):
                # Cycles: a portal emits nothing; it only guides the world's light samples
                # through a window. The world is sampled over the whole sphere here instead, so
                # the image is the same, with more noise in portal-lit interiors.
                warnings.add(f"Light '{obj.name}': portal not used (world light is sampled "
                             "without it; the portal itself emits nothing)",
                             key=("portal", obj.name))
                continue
            if batch is not None:
                batch.add(obj, obj_uid, inst.matrix_world, key_parts, name, warnings)
                continue
            key = stable_key(*key_parts)
            matrix64 = matrix_to_numpy(inst.matrix_world, dtype=np.float64)
            ld = convert_light(obj, matrix64, warnings, key=key, name=name, links=links)
            if ld is not None:
                sd.lights.append(ld)
            continue

        data = obj.data
        if data is None:
            continue
        key = stable_key(*key_parts)
        matrix = matrix_to_numpy(inst.matrix_world)
        if not np.isfinite(matrix).all():
            # NaN/Inf would reach every ray that hits the instance (a driver dividing by 0).
            warnings.add(f"Object '{name}': non-finite transform (NaN/Inf), skipped",
                         key=("object-nonfinite", name))
            continue
        slot_mats = col.slot_materials(obj, data)
        # The evaluated mesh pointer already distinguishes modified objects (each has its own
        # evaluated mesh) from unmodified ones sharing a mesh datablock.
        gidx = col.geometry(obj, data.as_pointer(), len(slot_mats),
                            any(col.normal_mapped(m) for m in slot_mats))
        if gidx < 0:
            continue  # no faces: its materials are not converted (no spurious warnings)
        num_slots = sd.meshes[gidx].num_slots
        mats = [col.material(m) for m in slot_mats[:num_slots]]
        if len(mats) < num_slots:
            mats += [col.material(None)] * (num_slots - len(mats))
        if all(m in col.volume_only for m in mats):
            # Cycles: a volume-only material has a transparent surface; without volumes the
            # object is not there at all (its warning says so). Mixed slots render black.
            continue
        if not (obj.visible_camera and obj.visible_shadow):
            warnings.add(f"Object '{obj.name}': ray visibility settings not supported (ignored: "
                         "visible to camera and shadow rays)", key=("visibility", obj.name))
        if finite_or(getattr(obj, "shadow_terminator_shading_offset", 0.0), 0.0) > 0.0:
            warnings.add(f"Object '{obj.name}': shadow terminator shading offset not supported "
                         "(ignored; the geometry offset is)", key=("terminator_shading", obj.name))
        holdout, _ = col.flags(obj, obj_uid, name, view_layer)
        if holdout:
            mats = [col.holdout()] * len(mats)
        receiver_set, blocker_set = links.surface(obj_uid, parent_uid)
        light_sets, shadow_sets = links.emitter(obj_uid)
        sd.instances.append(InstanceData(
            name=name, mesh=gidx, world_from_object=matrix, materials=mats, key=key,
            terminator_offset=finite_or(getattr(obj, "shadow_terminator_geometry_offset", 0.1), 0.1),
            lightgroup=str(getattr(obj, "lightgroup", "") or ""), receiver_set=receiver_set,
            blocker_set=blocker_set, light_sets=light_sets, shadow_sets=shadow_sets))
    if batch is not None:
        cancel.check()
        sd.lights.extend(batch.convert(warnings, check=cancel.check))
    return sd
