# Blender mesh -> triangle arrays with numpy foreach_get (attribute arrays are the fast path).
import numpy as np

from .data import MeshData


def _attr(mesh, name):
    # attributes.get() is the cheap lookup; ".corner_vert" etc. are internal but stable names.
    return mesh.attributes.get(name)


def _foreach(collection, prop, count, width, dtype):
    buf = np.empty(count * width, dtype=dtype)
    if count:
        collection.foreach_get(prop, buf)
    return buf.reshape(count, width) if width > 1 else buf


def _no_check():
    pass


def extract_mesh(mesh, name=None, num_slots=None, check=_no_check, tangents=False):
    """Triangles of an (evaluated) mesh, or None when it has no faces.

    tangents: also the MikkTSpace tangents of the render UV map (Blender's Mesh.calc_tangents,
    what Cycles' normal maps use), for a mesh with a normal-mapped material. Blender computes
    them for triangles and quads only; with n-gons (or no UV map) MeshData.tangent_error says so.

    check() is called between the extraction phases (the export's cancellation point; it
    raises to stop).

    Triangles with a NaN/Inf vertex are dropped here (MeshData.dropped_nonfinite counts them,
    the exporter warns): the core would drop them too, but a non-finite vertex would still
    reach every consumer of the positions array (bounds, offsets). Finite but huge coordinates
    are left to the core's range check.
    """
    name = name or mesh.name
    num_verts = len(mesh.vertices)
    if num_verts == 0 or len(mesh.polygons) == 0:
        return None
    tris = mesh.loop_triangles  # triangulates on first access: the slowest phase
    num_tris = len(tris)
    check()
    if num_tris == 0:
        return None

    pos_attr = _attr(mesh, "position")
    if pos_attr is not None:
        positions = _foreach(pos_attr.data, "vector", num_verts, 3, np.float32)
    else:  # never seen in 5.0, but vertices.co is the documented fallback
        positions = _foreach(mesh.vertices, "co", num_verts, 3, np.float32)

    # Corner indices per triangle; vertex indices follow from the corner_vert attribute,
    # which avoids a second slow loop_triangles.foreach_get("vertices").
    tri_loops = _foreach(tris, "loops", num_tris, 3, np.int32)
    cv_attr = _attr(mesh, ".corner_vert")
    if cv_attr is not None:
        corner_vert = _foreach(cv_attr.data, "value", len(mesh.loops), 1, np.int32)
        indices = np.ascontiguousarray(corner_vert[tri_loops], dtype=np.int32)
    else:
        indices = _foreach(tris, "vertices", num_tris, 3, np.int32)
    check()

    flat_loops = tri_loops.reshape(-1)

    # Shading normals, as Cycles: face domain = flat, point = vertex normals, corner = split.
    corner_normals = None
    domain = mesh.normals_domain
    if domain == "POINT":
        vn = _foreach(mesh.vertex_normals, "vector", num_verts, 3, np.float32)
        corner_normals = np.ascontiguousarray(vn[indices.reshape(-1)])
    elif domain == "CORNER":
        cn = _foreach(mesh.corner_normals, "vector", len(mesh.loops), 3, np.float32)
        corner_normals = np.ascontiguousarray(cn[flat_loops])

    check()
    corner_uvs = None
    # The layer flagged "active render" (camera icon) is the one renderers use.
    uv_layer = next((u for u in mesh.uv_layers if u.active_render), None) or \
        mesh.uv_layers.active
    if uv_layer is not None:
        uv_attr = _attr(mesh, uv_layer.name)
        if uv_attr is not None and uv_attr.domain == "CORNER" and uv_attr.data_type == "FLOAT2":
            uv = _foreach(uv_attr.data, "vector", len(mesh.loops), 2, np.float32)
        else:
            uv = _foreach(uv_layer.uv, "vector", len(mesh.loops), 2, np.float32)
        corner_uvs = np.ascontiguousarray(uv[flat_loops])

    corner_tangents, tangent_error = None, ""
    if tangents:
        if uv_layer is None:
            tangent_error = "no UV map"
        else:
            try:
                mesh.calc_tangents(uvmap=uv_layer.name)
                nl = len(mesh.loops)
                tg = _foreach(mesh.loops, "tangent", nl, 3, np.float32)
                sg = _foreach(mesh.loops, "bitangent_sign", nl, 1, np.float32)
                corner_tangents = np.ascontiguousarray(
                    np.concatenate([tg[flat_loops], sg.reshape(-1, 1)[flat_loops]], axis=1))
            except RuntimeError as e:
                tangent_error = str(e).replace("Error: ", "").strip()
    check()

    if num_slots is None:
        num_slots = max(1, len(mesh.materials))
    material_indices = None
    mi_attr = _attr(mesh, "material_index")
    if mi_attr is not None and num_slots > 1:
        face_mi = _foreach(mi_attr.data, "value", len(mesh.polygons), 1, np.int32)
        tri_poly = _foreach(mesh.loop_triangle_polygons, "value", num_tris, 1, np.int32)
        # Blender clamps out-of-range indices to the last slot when it draws/renders.
        material_indices = np.ascontiguousarray(
            np.clip(face_mi[tri_poly], 0, num_slots - 1), dtype=np.int32)

    dropped = 0
    finite_v = np.isfinite(positions).all(axis=1)
    if not finite_v.all():
        keep = finite_v[indices].all(axis=1)
        dropped = int(num_tris - np.count_nonzero(keep))
        if not keep.any():
            return MeshData.empty(name, dropped)
        # Remove the non-finite vertices and renumber: no NaN stays in the arrays at all.
        remap = np.cumsum(finite_v, dtype=np.int64) - 1
        positions = positions[finite_v]
        indices = np.ascontiguousarray(remap[indices[keep]], dtype=np.int32)
        corners = np.repeat(keep, 3)
        if corner_normals is not None:
            corner_normals = np.ascontiguousarray(corner_normals[corners])
        if corner_uvs is not None:
            corner_uvs = np.ascontiguousarray(corner_uvs[corners])
        if corner_tangents is not None:
            corner_tangents = np.ascontiguousarray(corner_tangents[corners])
        if material_indices is not None:
            material_indices = np.ascontiguousarray(material_indices[keep])

    return MeshData(
        name=name,
        positions=np.ascontiguousarray(positions, dtype=np.float32),
        indices=indices,
        corner_normals=corner_normals,
        corner_uvs=corner_uvs,
        material_indices=material_indices,
        corner_tangents=corner_tangents,
        tangent_error=tangent_error,
        num_slots=max(1, int(num_slots)),
        dropped_nonfinite=dropped,
    )
