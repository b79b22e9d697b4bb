"""Tangent-space normal maps in the export: the Normal Map node on a BSDF's Normal input becomes
MaterialData.normal_tex / normal_strength, and the meshes using it carry Blender's MikkTSpace
tangents (MeshData.corner_tangents); what is not supported says so."""
import bmesh
import bpy
import numpy as np
import pytest

from restir_test_helpers import add_camera, add_mesh, export, link


def _uv_mesh(name, faces=4, location=(0, 0, 0)):
    """A quad (faces=4) or an n-gon (faces > 4) with a UV map, in the XY plane."""
    bm = bmesh.new()
    uv = bm.loops.layers.uv.new("UVMap")
    import math
    vs = [bm.verts.new((math.cos(2 * math.pi * k / faces), math.sin(2 * math.pi * k / faces), 0.0))
          for k in range(faces)]
    f = bm.faces.new(vs)
    for loop in f.loops:
        loop[uv].uv = (loop.vert.co.x * 0.5 + 0.5, loop.vert.co.y * 0.5 + 0.5)
    me = bpy.data.meshes.new(name)
    bm.to_mesh(me)
    bm.free()
    ob = bpy.data.objects.new(name, me)
    ob.location = location
    link(ob)
    return ob


def _normal_mapped_material(strength=0.8, space="TANGENT", node="ShaderNodeNormalMap"):
    m = bpy.data.materials.new("Bumpy")
    nt = m.node_tree
    bsdf = nt.nodes["Principled BSDF"]
    img = bpy.data.images.new("nmap", 4, 4)
    img.colorspace_settings.name = "Non-Color"
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image = img
    nm = nt.nodes.new(node)
    if node == "ShaderNodeNormalMap":
        nm.space = space
        nm.inputs["Strength"].default_value = strength
        nt.links.new(tex.outputs["Color"], nm.inputs["Color"])
    else:
        nt.links.new(tex.outputs["Color"], nm.inputs["Height"])
    nt.links.new(nm.outputs["Normal"], bsdf.inputs["Normal"])
    return m


def test_normal_map_exports_its_texture_strength_and_the_tangents(scene):
    add_camera()
    ob = _uv_mesh("Quad")
    ob.data.materials.append(_normal_mapped_material(0.8))
    plain = _uv_mesh("Plain", location=(3, 0, 0))
    plain.data.materials.append(bpy.data.materials.new("Plain"))
    sd = export()
    assert not [w for w in sd.warnings if "normal" in w.lower()]
    inst = {i.name: i for i in sd.instances}
    mat = sd.materials[inst["Quad"].materials[0]]
    assert mat.normal_tex is not None and mat.normal_strength == pytest.approx(0.8)
    assert sd.materials[inst["Plain"].materials[0]].normal_tex is None
    md = sd.meshes[inst["Quad"].mesh]
    assert md.corner_tangents is not None and md.corner_tangents.shape == (md.num_triangles * 3, 4)
    # A quad in the XY plane with u along x: the tangent is +x, the bitangent sign +1.
    np.testing.assert_allclose(md.corner_tangents[:, :3], np.tile([1.0, 0.0, 0.0], (6, 1)), atol=1e-5)
    np.testing.assert_allclose(md.corner_tangents[:, 3], 1.0)
    assert sd.meshes[inst["Plain"].mesh].corner_tangents is None  # only where a map needs them


def test_normal_map_scale_scales_and_zero_turns_maps_off(scene):
    add_camera()
    ob = _uv_mesh("Quad")
    ob.data.materials.append(_normal_mapped_material(0.8))
    scene.restir.normal_map_scale = 0.5
    scene.update_tag()  # script edits of scene.restir do not reach scene_eval untagged
    sd = export()
    assert sd.materials[sd.instances[0].materials[0]].normal_strength == pytest.approx(0.4)
    scene.restir.normal_map_scale = 0.0
    scene.update_tag()
    sd = export()
    assert sd.materials[sd.instances[0].materials[0]].normal_tex is None
    assert sd.meshes[sd.instances[0].mesh].corner_tangents is None
    assert not [w for w in sd.warnings if "normal" in w.lower()]


def test_unsupported_normal_inputs_and_ngons_are_warned(scene):
    add_camera()
    a = _uv_mesh("ObjectSpace")
    a.data.materials.append(_normal_mapped_material(space="OBJECT"))
    b = _uv_mesh("Bumped", location=(3, 0, 0))
    b.data.materials.append(_normal_mapped_material(node="ShaderNodeBump"))
    c = _uv_mesh("Ngon", faces=6, location=(6, 0, 0))
    c.data.materials.append(_normal_mapped_material())
    sd = export()
    text = " | ".join(sd.warnings)
    assert "Normal Map space OBJECT not supported" in text
    assert "Bump on the Normal not supported" in text
    assert "Mesh 'Ngon': normal map without tangents (" in text
    inst = {i.name: i for i in sd.instances}
    assert sd.meshes[inst["Ngon"].mesh].corner_tangents is None
