# Geometry export: triangles, normals, UVs, material indices, instancing, dedupe, transforms.
import math

import bpy
import numpy as np
from mathutils import Matrix

from restir_test_helpers import add_camera, add_cube, add_mesh, diffuse_material, export


def _mat(ob):
    return np.array(ob.matrix_world, dtype=np.float32)


def test_cube_triangles_and_transform(scene):
    add_camera()
    ob = add_cube(location=(1, 2, 3))
    ob.rotation_euler = (0.3, 0.2, 0.1)
    ob.scale = (1, 2, 0.5)
    sd = export()
    assert len(sd.meshes) == 1 and len(sd.instances) == 1
    m = sd.meshes[0]
    assert m.positions.shape == (8, 3) and m.positions.dtype == np.float32
    assert m.indices.shape == (12, 3) and m.indices.dtype == np.int32
    assert m.positions.flags["C_CONTIGUOUS"] and m.indices.flags["C_CONTIGUOUS"]
    assert m.indices.min() == 0 and m.indices.max() == 7
    # Flat cube: face-domain normals mean flat shading (None), as in Cycles.
    assert ob.data.normals_domain == "FACE" and m.corner_normals is None
    assert m.material_indices is None
    inst = sd.instances[0]
    np.testing.assert_allclose(inst.world_from_object, _mat(ob), atol=1e-6)
    assert inst.world_from_object.dtype == np.float32 and inst.world_from_object.shape == (4, 4)
    # Same surface as Blender's own triangulation, in object space.
    area_b = sum(p.area for p in ob.data.polygons)
    v = m.positions[m.indices]
    area = 0.5 * np.linalg.norm(np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0]), axis=1).sum()
    assert math.isclose(area, area_b, rel_tol=1e-6)
    # Triangle winding matches the polygon normals (outward).
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    centroid = v.mean(axis=1)
    assert np.all((n * centroid).sum(axis=1) > 0)


def test_subdivided_smooth_mesh(scene):
    add_camera()
    ob = add_cube()
    ob.data.shade_smooth()
    mod = ob.modifiers.new("Subsurf", "SUBSURF")
    mod.levels = 2
    sd = export()
    m = sd.meshes[0]
    assert m.num_triangles == 6 * 16 * 2
    assert m.corner_normals is not None and m.corner_normals.shape == (m.num_triangles * 3, 3)
    np.testing.assert_allclose(np.linalg.norm(m.corner_normals, axis=1), 1.0, atol=1e-5)
    # Smooth: the normal at a corner is the vertex normal, shared by all corners of a vertex.
    flat_idx = m.indices.reshape(-1)
    first = {}
    for k, vi in enumerate(flat_idx[:200]):
        if vi in first:
            np.testing.assert_allclose(m.corner_normals[k], m.corner_normals[first[vi]],
                                       atol=1e-6)
        else:
            first[vi] = k


def test_custom_normals_use_corner_domain(scene):
    add_camera()
    ob = add_cube()
    me = ob.data
    me.shade_smooth()
    me.normals_split_custom_set([(0.0, 0.0, 1.0)] * len(me.loops))
    assert me.normals_domain == "CORNER"
    m = export().meshes[0]
    # Custom normals are stored quantised, hence the tolerance.
    np.testing.assert_allclose(m.corner_normals, np.tile([0, 0, 1.0], (36, 1)), atol=1e-3)


def test_uvs_follow_corners(scene):
    add_camera()
    ob = add_mesh("Quad", [(0, 0, 0), (1, 0, 0), (1, 1, 0), (0, 1, 0)], [(0, 1, 2, 3)])
    uv = ob.data.uv_layers.new(name="UVMap")
    for loop, co in zip(ob.data.loops, [(0, 0), (1, 0), (1, 1), (0, 1)]):
        uv.data[loop.index].uv = co
    m = export().meshes[0]
    assert m.corner_uvs.shape == (6, 2) and m.corner_uvs.dtype == np.float32
    # UV equals the vertex xy for this quad, for every triangle corner.
    np.testing.assert_allclose(m.corner_uvs, m.positions[m.indices.reshape(-1), :2], atol=1e-6)


def test_material_slots_and_indices(scene):
    add_camera()
    red, blue = diffuse_material((1, 0, 0), "Red"), diffuse_material((0, 0, 1), "Blue")
    ob = add_cube()
    ob.data.materials.append(red)
    ob.data.materials.append(blue)
    ob.data.polygons[2].material_index = 1
    ob.data.polygons[5].material_index = 7  # out of range: Blender clamps to the last slot
    sd = export()
    m = sd.meshes[0]
    assert m.num_slots == 2
    counts = np.bincount(m.material_indices, minlength=2)
    assert list(counts) == [8, 4]
    inst = sd.instances[0]
    names = [sd.materials[i].name for i in inst.materials]
    assert names == ["Red", "Blue"]
    assert sd.materials[inst.materials[0]].base_color == (1.0, 0.0, 0.0)


def test_shared_mesh_deduped_modified_not(scene):
    add_camera()
    a = add_cube("A")
    b = bpy.data.objects.new("B", a.data)
    scene.collection.objects.link(b)
    b.location = (5, 0, 0)
    c = bpy.data.objects.new("C", a.data)
    scene.collection.objects.link(c)
    c.modifiers.new("Sub", "SUBSURF").levels = 1
    sd = export()
    assert len(sd.instances) == 3
    assert len(sd.meshes) == 2  # A and B share one mesh; C has its own evaluated mesh
    by_name = {i.name: i for i in sd.instances}
    assert by_name["A"].mesh == by_name["B"].mesh != by_name["C"].mesh
    assert sd.meshes[by_name["C"].mesh].num_triangles == 6 * 4 * 2
    assert len({i.key for i in sd.instances}) == 3


def test_collection_instances(scene):
    add_camera()
    coll = bpy.data.collections.new("Src")  # not linked to the scene: only instances render
    src = bpy.data.objects.new("Src", bpy.data.meshes.new("SrcMesh"))
    src.data.from_pydata([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [], [(0, 1, 2)])
    src.location = (0, 0, 1)
    coll.objects.link(src)
    empties = []
    for k in range(3):
        e = bpy.data.objects.new(f"Inst{k}", None)
        e.instance_type = "COLLECTION"
        e.instance_collection = coll
        e.location = (10 * k, 0, 0)
        e.rotation_euler = (0, 0, 0.5 * k)
        scene.collection.objects.link(e)
        empties.append(e)
    sd = export()
    assert len(sd.meshes) == 1 and len(sd.instances) == 3
    assert len({i.key for i in sd.instances}) == 3
    got = sorted((i.world_from_object for i in sd.instances), key=lambda m: m[0, 3])
    for e, m in zip(empties, got):
        expect = np.array(e.matrix_world @ Matrix.Translation((0, 0, 1)), dtype=np.float32)
        np.testing.assert_allclose(m, expect, atol=1e-5)


def _gn_instance_on_points(obj):
    ng = bpy.data.node_groups.new("Scatter", "GeometryNodeTree")
    ng.is_modifier = True
    ng.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    ng.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    gin = ng.nodes.new("NodeGroupInput")
    gout = ng.nodes.new("NodeGroupOutput")
    iop = ng.nodes.new("GeometryNodeInstanceOnPoints")
    cube = ng.nodes.new("GeometryNodeMeshCube")
    cube.inputs["Size"].default_value = (0.2, 0.2, 0.2)
    ng.links.new(gin.outputs[0], iop.inputs["Points"])
    ng.links.new(cube.outputs["Mesh"], iop.inputs["Instance"])
    ng.links.new(iop.outputs["Instances"], gout.inputs[0])
    mod = obj.modifiers.new("GN", "NODES")
    mod.node_group = ng
    return ng


def test_geometry_nodes_instances(scene):
    add_camera()
    pts = [(0, 0, 0), (2, 0, 0), (0, 3, 0), (4, 4, 1)]
    ob = add_mesh("Scatter", pts, [(0, 1, 3, 2)], location=(1, 0, 0))
    _gn_instance_on_points(ob)
    sd = export()
    assert len(sd.instances) == 4
    assert len(sd.meshes) == 1  # one cube mesh shared by all GN instances
    assert sd.meshes[0].num_triangles == 12
    assert len({i.key for i in sd.instances}) == 4
    got = sorted(tuple(np.round(i.world_from_object[:3, 3], 4)) for i in sd.instances)
    want = sorted(tuple(np.round(np.array(p) + (1, 0, 0), 4)) for p in pts)
    assert got == want


def test_text_object_is_triangulated(scene):
    add_camera()
    cu = bpy.data.curves.new("Txt", "FONT")
    cu.body = "Hi"
    ob = bpy.data.objects.new("Txt", cu)
    scene.collection.objects.link(ob)
    sd = export()
    assert len(sd.instances) == 1 and sd.meshes[0].num_triangles > 10


def test_meshes_without_faces_are_skipped(scene):
    add_camera()
    add_mesh("Verts", [(0, 0, 0), (1, 0, 0)], [])
    add_mesh("Empty", [], [])
    sd = export()
    assert sd.meshes == [] and sd.instances == []


def test_keys_are_stable_across_exports(scene):
    add_camera()
    add_cube("A")
    add_cube("B", location=(3, 0, 0))
    k1 = sorted(i.key for i in export().instances)
    k2 = sorted(i.key for i in export().instances)
    assert k1 == k2 and all(0 <= k < (1 << 63) for k in k1)
