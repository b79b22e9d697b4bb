# Bulk light export (LightBatch) against the per-light reference path (convert_light): same
# LightData, field by field and bit for bit, and the same warnings, on a scene that reaches every
# branch of the conversion (all types, scales, clamps, skips, instancing).
import dataclasses
import math
import struct

import bpy
import numpy as np
import pytest

from restir_addon.export import SceneData
from restir_addon.export.depsgraph import collect_objects
from restir_test_helpers import add_camera, add_light, link

NAN = float("nan")


def _bits(value):
    """Exact identity of a LightData field: floats by their float64 bit pattern."""
    if isinstance(value, tuple):
        return tuple(_bits(v) for v in value)
    if isinstance(value, float):
        return ("f", struct.pack("<d", value))
    return (type(value).__name__, value)


def _both():
    dg = bpy.context.evaluated_depsgraph_get()
    bulk = collect_objects(dg, SceneData(width=1, height=1))
    ref = collect_objects(dg, SceneData(width=1, height=1), per_light=True)
    return bulk, ref


def _assert_identical(bulk, ref):
    assert len(bulk.lights) == len(ref.lights)
    for a, b in zip(bulk.lights, ref.lights):
        for f in dataclasses.fields(a):
            va, vb = getattr(a, f.name), getattr(b, f.name)
            if isinstance(vb, tuple) or isinstance(vb, float):
                vb = tuple(float(v) for v in vb) if isinstance(vb, tuple) else float(vb)
            assert _bits(va) == _bits(vb), (a.name, f.name, va, vb)
    assert sorted(bulk.warnings) == sorted(ref.warnings)


def _instancer(scene, collection, name, location, rotation=(0, 0, 0), scale=(1, 1, 1)):
    e = bpy.data.objects.new(name, None)
    e.instance_type = "COLLECTION"
    e.instance_collection = collection
    e.location, e.rotation_euler, e.scale = location, rotation, scale
    return link(e, scene)


def _varied_scene(scene):
    add_camera()
    rng = np.random.default_rng(7)

    def rot():
        return tuple(float(a) for a in rng.uniform(-math.pi, math.pi, 3))

    add_light("POINT", energy=1000.0, color=(1, 0.5, 0.25), shadow_soft_size=0.1,
              location=(1, 2, 3), rotation=rot(), name="P1")
    add_light("POINT", energy=77.0, shadow_soft_size=0.0, normalize=False, scale=(0, 0, 0),
              name="P0")
    add_light("POINT", energy=10.0, shadow_soft_size=0.3, normalize=False, use_soft_falloff=False,
              scale=(3, 1, 2), name="Pn")
    add_light("POINT", energy=10.0, use_temperature=True, temperature=2700.0, exposure=1.5,
              name="Pt")
    add_light("POINT", energy=3e38, exposure=32.0, name="Huge")
    add_light("POINT", energy=-5.0, name="Neg")
    add_light("POINT", energy=NAN, name="NaN")
    add_light("POINT", energy=0.0, name="Zero")
    add_light("SPOT", energy=500.0, spot_size=math.radians(50), spot_blend=0.3, use_square=True,
              shadow_soft_size=0.05, rotation=rot(), scale=(2, 1, 4), name="S1")
    for k in range(20):  # arbitrary rotations and scales: lengths that round differently
        add_light("SPOT", energy=50.0 + k, rotation=rot(),
                  scale=tuple(float(v) for v in rng.uniform(0.1, 4.0, 3)), name=f"Sr{k}")
    add_light("SPOT", energy=500.0, spot_blend=1.7, scale=(0, 1, 1), name="S0")
    add_light("SPOT", energy=500.0, scale=(1, 1, 0), name="Sz")
    for shape, extra in (("SQUARE", {}), ("RECTANGLE", dict(size_y=0.5)), ("DISK", {}),
                         ("ELLIPSE", dict(size_y=0.7))):
        for k in range(3):
            add_light("AREA", energy=100.0, shape=shape, size=1.3, rotation=rot(),
                      scale=tuple(float(v) for v in rng.uniform(0.3, 3.0, 3)),
                      name=f"A_{shape}{k}", **extra)
    add_light("AREA", energy=100.0, size=3.0, normalize=False, spread=math.radians(30), name="An")
    add_light("AREA", energy=100.0, size=1.0, spread=math.radians(0.2), name="Anarrow")
    add_light("AREA", energy=100.0, size=0.0, name="A0")
    add_light("AREA", energy=100.0, scale=(1, 0, 1), name="Ay")
    add_light("AREA", energy=3e38, exposure=32.0, size=1e-3, name="Ahuge")
    add_light("SUN", energy=3.0, exposure=1.0, angle=math.radians(2), rotation=rot(), name="Sun")
    add_light("SUN", energy=3.0, scale=(1, 1, 0), name="Sun0")
    bad = add_light("POINT", energy=10.0, name="BadMatrix")
    bad.location = (NAN, 0.0, 0.0)
    flags = add_light("POINT", energy=10.0, use_shadow=False, diffuse_factor=0.5,
                      specular_factor=NAN, name="Flags")
    flags.visible_camera = False
    flags.visible_glossy = False
    nodes = add_light("POINT", energy=100.0, name="Nodes")
    nodes.data.use_nodes = True
    em = next(n for n in nodes.data.node_tree.nodes if n.bl_idname == "ShaderNodeEmission")
    em.inputs["Strength"].default_value = 2.0
    em.inputs["Color"].default_value = (1.0, 0.5, 1.0, 1.0)

    # Instanced lights: one collection of two lights, instanced by rotated and scaled empties,
    # one of them sharing the light datablock with a visible object of different flags.
    coll = bpy.data.collections.new("Lamps")
    lamp = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "SPOT"))
    lamp.data.energy = 20.0
    lamp.location = (0.5, 0, 0)
    coll.objects.link(lamp)
    area = bpy.data.objects.new("AreaLamp", bpy.data.lights.new("AreaLamp", "AREA"))
    area.data.energy = 20.0
    area.data.shape = "DISK"
    coll.objects.link(area)
    shared = bpy.data.objects.new("Shared", lamp.data)
    shared.visible_diffuse = False
    link(shared, scene)
    for k in range(6):
        _instancer(scene, coll, f"I{k}", location=tuple(rng.uniform(-5, 5, 3)), rotation=rot(),
                   scale=tuple(rng.uniform(0.2, 3, 3)) if k != 3 else (1, 0, 1))


def test_bulk_matches_per_light_on_every_branch(scene):
    _varied_scene(scene)
    bulk, ref = _both()
    _assert_identical(bulk, ref)
    # The scene reaches the branches it is meant to (guards the test itself).
    types = {ld.type for ld in ref.lights}
    assert types == {"POINT", "SPOT", "RECT", "DISK", "SUN"}
    text = " ".join(ref.warnings)
    for needle in ("non-finite strength", "negative strength", "non-finite transform",
                   "zero scale", "zero area", "overflows float32", "spread below 1°"):
        assert needle in text, needle
    assert sum(ld.name.startswith("I") for ld in ref.lights) >= 10
    spreads = {ld.name: ld.spread for ld in ref.lights}
    assert spreads["An"] == pytest.approx(math.radians(30)) and spreads["Anarrow"] == pytest.approx(math.radians(1))
    assert spreads["A_SQUARE0"] == pytest.approx(math.pi)


def test_bulk_keeps_instance_order_and_keys(scene):
    add_camera()
    coll = bpy.data.collections.new("Lamps")
    for k, kind in enumerate(("POINT", "SUN", "AREA")):
        ob = bpy.data.objects.new(f"L{k}", bpy.data.lights.new(f"L{k}", kind))
        ob.location = (k, 0, 0)
        coll.objects.link(ob)
    for k in range(4):
        _instancer(scene, coll, f"E{k}", location=(0, k, 0))
    bulk, ref = _both()
    _assert_identical(bulk, ref)
    assert len(bulk.lights) == 12
    assert [ld.key for ld in bulk.lights] == [ld.key for ld in ref.lights]
    assert len({ld.key for ld in bulk.lights}) == 12
    # The keys are instance_key() of each instance, as before the bulk path existed.
    from restir_addon.export.depsgraph import instance_key
    dg = bpy.context.evaluated_depsgraph_get()
    expected = [instance_key(i.parent, tuple(i.persistent_id), i.object)
                for i in dg.object_instances if i.object.type == "LIGHT" and i.is_instance]
    assert [ld.key for ld in bulk.lights] == expected


def test_dupli_verts_lights_match(scene):
    # Every dupli is served through one temporary object: grouping must not merge different
    # lights or flags (two instancers with different light types and flags).
    add_camera()
    for j, kind in enumerate(("POINT", "AREA")):
        me = bpy.data.meshes.new(f"Grid{j}")
        pts = np.random.default_rng(j).uniform(-3, 3, (50, 3)).astype(np.float32)
        me.vertices.add(len(pts))
        me.vertices.foreach_set("co", pts.ravel())
        parent = link(bpy.data.objects.new(f"Grid{j}", me), scene)
        parent.instance_type = "VERTS"
        parent.use_instance_vertices_rotation = True
        child = add_light(kind, energy=5.0 + j, name=f"Child{j}", scene=scene)
        child.visible_camera = bool(j)
        child.parent = parent
    bulk, ref = _both()
    _assert_identical(bulk, ref)
    assert len(bulk.lights) == 102  # 2 x 50 duplis + the two child objects themselves
    assert {ld.visible_camera for ld in bulk.lights} == {False, True}


def test_empty_and_light_free_scenes(scene):
    add_camera()
    bulk, ref = _both()
    assert bulk.lights == [] == ref.lights


@pytest.mark.parametrize("kind", ["POINT", "SPOT", "AREA", "SUN"])
def test_single_light_each_type(scene, kind):
    add_camera()
    add_light(kind, energy=12.5, rotation=(0.3, -0.2, 1.1), scale=(1.5, 0.5, 2.0))
    bulk, ref = _both()
    assert len(bulk.lights) == 1
    _assert_identical(bulk, ref)
