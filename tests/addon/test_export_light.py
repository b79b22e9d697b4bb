# Light export: Cycles' unit conversions for every light type, transforms and identity.
import math

import bpy
import numpy as np
import pytest

from restir_test_helpers import add_camera, add_light, export

PI = math.pi


def _one_light(**kw):
    add_camera()
    ob = add_light(**kw)
    sd = export()
    assert len(sd.lights) == 1, sd.warnings.messages
    return ob, sd.lights[0], sd


def test_point_intensity():
    ob, ld, _ = _one_light(kind="POINT", energy=1000.0, color=(1.0, 0.5, 0.25),
                           shadow_soft_size=0.1, location=(1, 2, 3))
    assert ld.type == "POINT"
    np.testing.assert_allclose(ld.emission, np.array([1.0, 0.5, 0.25]) * 1000 / (4 * PI),
                               rtol=1e-6)
    assert ld.position == pytest.approx((1, 2, 3))
    assert ld.radius == pytest.approx(0.1) and ld.soft_falloff is True


def test_point_radius_not_scaled_by_object():
    # Verified in Cycles 5.0.1: a scale-3 point light renders exactly like scale 1.
    _, ld, _ = _one_light(kind="POINT", energy=100.0, shadow_soft_size=0.5, scale=(3, 1, 2))
    assert ld.radius == pytest.approx(0.5)
    np.testing.assert_allclose(ld.emission, [100 / (4 * PI)] * 3, rtol=1e-6)


@pytest.mark.parametrize("radius,factor", [(0.25, 4 * PI * 0.25 ** 2), (0.0, 4.0)])
def test_point_normalize_off(radius, factor):
    # Measured in Cycles: unnormalized point lights are brighter by the sphere area 4*pi*r^2
    # (area 4 for r = 0).
    _, ld, _ = _one_light(kind="POINT", energy=1000.0, shadow_soft_size=radius, normalize=False)
    np.testing.assert_allclose(ld.emission, [1000 / (4 * PI) * factor] * 3, rtol=1e-6)


def test_exposure_and_temperature():
    _, ld, _ = _one_light(kind="POINT", energy=10.0, exposure=2.0, use_temperature=True,
                          temperature=2700.0, color=(1.0, 1.0, 0.5))
    light = bpy.data.lights[0]
    tc = np.array(light.temperature_color)
    assert tc[0] > 1.5 and tc[2] < 0.3  # warm
    np.testing.assert_allclose(ld.emission, np.array([1, 1, 0.5]) * tc * 10 * 4 / (4 * PI),
                               rtol=1e-6)


def test_spot_cone_and_axes():
    ob, ld, _ = _one_light(kind="SPOT", energy=500.0, spot_size=math.radians(50),
                           spot_blend=0.3, use_square=True, shadow_soft_size=0.05,
                           rotation=(math.radians(90), 0, 0), location=(0, 0, 4))
    assert ld.type == "SPOT"
    assert ld.spot_half_angle == pytest.approx(math.radians(25), rel=1e-6)
    assert ld.spot_blend == pytest.approx(0.3, rel=1e-6) and ld.spot_square is True
    np.testing.assert_allclose(ld.emission, [500 / (4 * PI)] * 3, rtol=1e-6)
    # Rotating 90 degrees about X turns local -Z into +Y.
    np.testing.assert_allclose(ld.direction, (0, 1, 0), atol=1e-6)


def test_spot_nonuniform_scale_axes():
    # Cycles shapes the cone with (d.u/|u|^2, d.v/|v|^2, d.dir/|z|); we pass u/|z|, v/|z|.
    _, ld, _ = _one_light(kind="SPOT", scale=(2, 1, 4))
    np.testing.assert_allclose(ld.axis_u, (0.5, 0, 0), atol=1e-6)
    np.testing.assert_allclose(ld.axis_v, (0, 0.25, 0), atol=1e-6)
    np.testing.assert_allclose(ld.direction, (0, 0, -1), atol=1e-6)
    # Uniform scale leaves the cone unchanged: the local ray is normalised anyway.
    u, v = np.array(ld.axis_u), np.array(ld.axis_v)
    d = np.array([0.3, 0.2, -1.0])
    local = np.array([d @ u / (u @ u), d @ v / (v @ v), d @ np.array(ld.direction)])
    cycles = np.array([d[0] / 2, d[1] / 1, -d[2] / 4])
    np.testing.assert_allclose(local / np.linalg.norm(local), cycles / np.linalg.norm(cycles),
                               atol=1e-6)


@pytest.mark.parametrize("shape,size,size_y,area,ntype", [
    ("SQUARE", 2.0, None, 4.0, "RECT"),
    ("RECTANGLE", 1.0, 0.5, 0.5, "RECT"),
    ("DISK", 2.0, None, PI, "DISK"),
    ("ELLIPSE", 2.0, 1.0, PI / 2, "DISK"),
])
def test_area_radiance(shape, size, size_y, area, ntype):
    kw = dict(shape=shape, size=size)
    if size_y is not None:
        kw["size_y"] = size_y
    _, ld, _ = _one_light(kind="AREA", energy=100.0, **kw)
    assert ld.type == ntype
    np.testing.assert_allclose(ld.emission, [100 / (PI * area)] * 3, rtol=1e-6)
    sv = size_y if size_y is not None else size
    np.testing.assert_allclose(ld.axis_u, (size / 2, 0, 0), atol=1e-6)
    np.testing.assert_allclose(ld.axis_v, (0, sv / 2, 0), atol=1e-6)
    np.testing.assert_allclose(ld.direction, (0, 0, -1), atol=1e-6)


def test_area_nonuniform_scale_changes_area():
    ob, ld, _ = _one_light(kind="AREA", energy=100.0, shape="RECTANGLE", size=1.0, size_y=2.0,
                           scale=(2, 3, 5), rotation=(0, 0, math.radians(90)))
    area = (2 * 1.0) * (3 * 2.0)
    np.testing.assert_allclose(ld.emission, [100 / (PI * area)] * 3, rtol=1e-6)
    # Half extents are the world axes times size / 2; Z scale plays no role.
    np.testing.assert_allclose(ld.axis_u, (0, 1, 0), atol=1e-6)    # X axis (2,0,0) -> +Y
    np.testing.assert_allclose(ld.axis_v, (-3, 0, 0), atol=1e-6)   # Y axis (0,3,0)*1 -> -X
    np.testing.assert_allclose(ld.direction, (0, 0, -1), atol=1e-6)


def test_area_normalize_off():
    _, ld, _ = _one_light(kind="AREA", energy=100.0, size=3.0, normalize=False)
    np.testing.assert_allclose(ld.emission, [100 / PI] * 3, rtol=1e-6)


def test_sun_irradiance_and_direction():
    _, ld, _ = _one_light(kind="SUN", energy=3.0, exposure=1.0, angle=math.radians(2),
                          rotation=(0, math.radians(90), 0), normalize=False)
    assert ld.type == "SUN"
    np.testing.assert_allclose(ld.emission, [6.0] * 3, rtol=1e-6)  # normalize is ignored
    assert ld.sun_half_angle == pytest.approx(math.radians(1), rel=1e-5)
    # Rotating 90 degrees about Y turns local -Z into -X.
    np.testing.assert_allclose(ld.direction, (-1, 0, 0), atol=1e-6)


def test_light_flags():
    ob, ld, _ = _one_light(kind="POINT", use_shadow=False, diffuse_factor=0.5,
                           specular_factor=2.0)
    assert ld.cast_shadow is False
    assert ld.diffuse_factor == pytest.approx(0.5) and ld.specular_factor == pytest.approx(2.0)
    assert ld.visible_camera == ob.visible_camera


def test_light_node_tree_strength():
    add_camera()
    ob = add_light(kind="POINT", energy=100.0)
    light = ob.data
    light.use_nodes = True
    em = next(n for n in light.node_tree.nodes if n.bl_idname == "ShaderNodeEmission")
    em.inputs["Strength"].default_value = 2.0
    em.inputs["Color"].default_value = (1.0, 0.5, 1.0, 1.0)
    sd = export()
    np.testing.assert_allclose(sd.lights[0].emission, np.array([1, 0.5, 1]) * 200 / (4 * PI),
                               rtol=1e-6)


def test_instanced_lights_have_distinct_keys(scene):
    add_camera()
    coll = bpy.data.collections.new("Lamps")
    ld = bpy.data.lights.new("Lamp", "POINT")
    ld.energy = 10
    coll.objects.link(bpy.data.objects.new("Lamp", ld))
    for k in range(3):
        e = bpy.data.objects.new(f"I{k}", None)
        e.instance_type = "COLLECTION"
        e.instance_collection = coll
        e.location = (k, 0, 0)
        scene.collection.objects.link(e)
    sd = export()
    assert len(sd.lights) == 3
    assert len({light.key for light in sd.lights}) == 3
    assert sorted(light.position[0] for light in sd.lights) == pytest.approx([0, 1, 2])


def _point_light_with_nodes(energy=100.0):
    """A 100 W point light using its node tree (and a camera): (node tree, its Emission node)."""
    add_camera()
    light = add_light(kind="POINT", energy=energy).data
    light.use_nodes = True
    nt = light.node_tree
    return nt, next(n for n in nt.nodes if n.bl_idname == "ShaderNodeEmission")


def test_light_node_tree_blackbody_colour():
    """A Blackbody node on the light's Emission Color is Blender's blackbody colour (the one
    Light > Temperature uses); a linked Temperature is warned."""
    from restir_addon.export.material import blackbody_rgb
    nt, em = _point_light_with_nodes()
    bb = nt.nodes.new("ShaderNodeBlackbody")
    bb.inputs["Temperature"].default_value = 2700.0
    nt.links.new(bb.outputs[0], em.inputs["Color"])
    sd = export()
    np.testing.assert_allclose(sd.lights[0].emission, np.array(blackbody_rgb(2700.0)) * 100 / (4 * PI),
                               rtol=1e-6)
    assert not list(sd.warnings)
    nt.links.new(nt.nodes.new("ShaderNodeValue").outputs[0], bb.inputs["Temperature"])
    sd = export()
    assert any("Blackbody" in w for w in sd.warnings), list(sd.warnings)


@pytest.mark.parametrize("output,smooth,exact", [("Quadratic", 0.0, True), ("Quadratic", 0.5, False),
                                                  ("Linear", 0.0, False)])
def test_light_falloff_quadratic_at_smooth_0_is_its_strength(output, smooth, exact):
    """Cycles' Light Falloff: Quadratic = Strength x d^2 / (Smooth + d^2), the physical falloff
    (nothing extra) at Smooth 0; Linear and Constant scale by the distance (warned)."""
    nt, em = _point_light_with_nodes()
    lf = nt.nodes.new("ShaderNodeLightFalloff")
    lf.inputs["Strength"].default_value = 3.0
    lf.inputs["Smooth"].default_value = smooth
    nt.links.new(lf.outputs[output], em.inputs["Strength"])
    sd = export()
    warned = any("Light Falloff" in w for w in sd.warnings)
    assert warned != exact, list(sd.warnings)
    if exact:
        np.testing.assert_allclose(sd.lights[0].emission, np.ones(3) * 3.0 * 100 / (4 * PI), rtol=1e-6)


def test_cycles_light_falloff_quadratic_at_smooth_0_changes_nothing(scene):
    """The fact the exporter relies on, measured in the same process: a Light Falloff's Quadratic
    output at Smooth 0 renders exactly as its Strength typed into the Emission node."""
    from restir_test_helpers import add_plane
    from tests.harness.cycles import render_cycles
    add_plane(size=10.0)
    add_camera(location=(0, 0, 6))
    ob = add_light(kind="POINT", energy=100.0, location=(0, 0, 2))
    ob.data.use_nodes = True
    nt = ob.data.node_tree
    em = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeEmission")
    scene.render.resolution_x = scene.render.resolution_y = 16
    em.inputs["Strength"].default_value = 3.0
    plain = render_cycles(scene, 4, 0)["Combined"]
    lf = nt.nodes.new("ShaderNodeLightFalloff")
    lf.inputs["Strength"].default_value = 3.0
    lf.inputs["Smooth"].default_value = 0.0
    nt.links.new(lf.outputs["Quadratic"], em.inputs["Strength"])
    falloff = render_cycles(scene, 4, 0)["Combined"]
    assert plain[..., :3].mean() > 0.01
    np.testing.assert_array_equal(falloff, plain)
