"""Principled Alpha in the export: a constant, an Image Texture's Alpha output (channel 3) or its
Color (a scalar, as other inputs); alpha on an emissive material is warned."""
import bpy
import pytest

from restir_addon.export.material import convert_material
from restir_addon.utils import Warnings


def _principled(name):
    m = bpy.data.materials.new(name)
    return m, m.node_tree.nodes["Principled BSDF"]


def _image_node(m, image):
    tex = m.node_tree.nodes.new("ShaderNodeTexImage")
    tex.image = image
    return tex


def _convert(m):
    w = Warnings()
    return convert_material(m, w), list(w)


def test_constant_alpha():
    m, p = _principled("Half")
    p.inputs["Alpha"].default_value = 0.25
    md, warnings = _convert(m)
    assert md.alpha == pytest.approx(0.25) and md.alpha_tex is None and not warnings
    p.inputs["Alpha"].default_value = 1.0
    assert _convert(m)[0].alpha == 1.0


def test_image_alpha_output_reads_the_alpha_channel_without_a_warning():
    m, p = _principled("Leaf")
    img = bpy.data.images.new("leaf", 4, 4, alpha=True)
    tex = _image_node(m, img)
    m.node_tree.links.new(tex.outputs["Color"], p.inputs["Base Color"])
    m.node_tree.links.new(tex.outputs["Alpha"], p.inputs["Alpha"])
    md, warnings = _convert(m)
    assert md.alpha_tex is not None and md.alpha_tex.channel == 3
    assert md.base_color_tex is not None and md.base_color_tex.channel == -1
    assert not warnings  # the Alpha output feeds the Principled Alpha: supported


def test_image_alpha_elsewhere_and_emissive_alpha_are_warned():
    m, p = _principled("Odd")
    img = bpy.data.images.new("odd", 4, 4, alpha=True)
    tex = _image_node(m, img)
    m.node_tree.links.new(tex.outputs["Color"], p.inputs["Base Color"])
    m.node_tree.links.new(tex.outputs["Alpha"], p.inputs["Roughness"])
    _, warnings = _convert(m)
    assert any("image alpha not supported" in w for w in warnings)
    e, q = _principled("Glowing")
    q.inputs["Emission Strength"].default_value = 2.0
    q.inputs["Emission Color"].default_value = (1, 1, 1, 1)
    q.inputs["Alpha"].default_value = 0.5
    _, warnings = _convert(e)
    assert any("'Alpha' on an emissive material not supported" in w for w in warnings)
