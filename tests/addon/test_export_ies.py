"""IES profiles (export/ies.py): LM-63 parsing, Cycles' layout of the angles, and the IES Texture
node of a light's node tree in the export."""
import math

import bpy
import numpy as np
import pytest

from restir_addon.export import ies
from restir_test_helpers import add_camera, add_light, export

DEG = math.pi / 180.0


def lm63(v, h, rows, ptype=1, tilt="TILT=NONE", multiplier=1.0, ballast=1.0):
    lines = ["IESNA:LM-63-2002", "[TEST] unit", tilt,
             f"1 1000 {multiplier} {len(v)} {len(h)} {ptype} 2 0.1 0.1 0.0", f"{ballast} 1.0 40",
             " ".join(map(str, v)), " ".join(map(str, h))]
    lines += [" ".join(map(str, r)) for r in rows]
    return "\n".join(lines) + "\n"


def test_candela_to_cycles_units_and_multipliers():
    h, v, rows = ies.parse(lm63([0, 90], [0], [[100, 50]], multiplier=2.0, ballast=0.5))
    # Rotationally symmetric: one horizontal angle becomes the full circle, two equal columns.
    assert h == pytest.approx([0.0, 2 * math.pi]) and v == pytest.approx([0.0, math.pi / 2])
    assert rows[0] == rows[1] == pytest.approx([100 * ies.CANDELA_TO_WATT, 50 * ies.CANDELA_TO_WATT])
    assert ies.CANDELA_TO_WATT == pytest.approx(4 * math.pi / 177.83, rel=1e-9)


def test_type_c_symmetries_are_mirrored_to_the_full_circle():
    # One quadrant (0-90) -> 0-360 in 13 columns, mirrored: 90+x equals 90-x, 180+x equals 180-x.
    h, v, rows = ies.parse(lm63([0, 45, 90], [0, 30, 60, 90],
                                [[1, 2, 3], [4, 5, 6], [7, 8, 9], [10, 11, 12]]))
    assert [round(a / DEG) for a in h] == list(range(0, 361, 30))
    col = {round(a / DEG): r for a, r in zip(h, rows)}
    assert col[120] == col[60] and col[180] == col[0] and col[270] == col[90] and col[360] == col[0]
    # Half (0-180) -> full; a file stored over 90-270 is rotated to 0-180 first.
    h2, _, _ = ies.parse(lm63([0, 90], [90, 180, 270], [[1, 2], [3, 4], [5, 6]]))
    assert [round(a / DEG) for a in h2] == [0, 90, 180, 270, 360]
    # A full circle that leaves out its 360-degree column gets it back (the spacing says so).
    h3, _, rows3 = ies.parse(lm63([0, 90], [0, 90, 180, 270], [[1, 2], [3, 4], [5, 6], [7, 8]]))
    assert round(h3[-1] / DEG) == 360 and rows3[-1] == rows3[0]


def test_tilt_include_is_skipped_and_bad_files_are_refused():
    tilt = "TILT=INCLUDE\n1\n3\n0 45 90\n1 0.9 0.8"
    h, v, rows = ies.parse(lm63([0, 90], [0], [[10, 5]], tilt=tilt))
    assert rows[0] == pytest.approx([10 * ies.CANDELA_TO_WATT, 5 * ies.CANDELA_TO_WATT])
    with pytest.raises(ies.IESError, match="TILT"):
        ies.parse("no header here")
    with pytest.raises(ies.IESError, match="ends early"):
        ies.parse(lm63([0, 90], [0], [[10]]))
    with pytest.raises(ies.IESError, match="types A"):
        ies.parse(lm63([0, 90], [0, 90], [[1, 2], [3, 4]], ptype=2))
    with pytest.raises(ies.IESError, match="not a number"):
        ies.parse(lm63([0, "x"], [0], [[1, 2]]))


def _ies_node(ob, text_or_path, strength=1.0):
    light = ob.data
    light.use_nodes = True
    nt = light.node_tree
    em = next(n for n in nt.nodes if n.bl_idname == "ShaderNodeEmission")
    node = nt.nodes.new("ShaderNodeTexIES")
    if isinstance(text_or_path, str):
        node.mode = "EXTERNAL"
        node.filepath = text_or_path
    else:
        node.mode = "INTERNAL"
        node.ies = text_or_path
    node.inputs["Strength"].default_value = strength
    nt.links.new(node.outputs["Fac"], em.inputs["Strength"])
    return node


def _text(content):
    t = bpy.data.texts.new("profile.ies")
    t.write(content)
    return t


@pytest.mark.parametrize("kind", ["POINT", "SPOT", "AREA"])
def test_ies_node_exports_the_profile_and_the_light_axes(scene, kind):
    add_camera()
    ob = add_light(kind=kind, energy=10.0)
    ob.rotation_euler = (0.3, 0.0, 0.5)
    ob.scale = (1.0, 2.0, 1.0)
    _ies_node(ob, _text(lm63([0, 45, 90], [0], [[100, 80, 10]])), strength=2.0)
    bpy.context.view_layer.update()
    sd = export()
    assert not [w for w in sd.warnings if "IES" in w]
    ld = sd.lights[0]
    assert ld.ies is not None and len(ld.ies[0]) == 2
    m = np.array(ob.matrix_world)
    for got, col in zip((ld.ies_x, ld.ies_y, ld.ies_z), range(3)):
        np.testing.assert_allclose(got, m[:3, col], rtol=1e-6, atol=1e-7)
    # The IES node's Strength multiplies like an Emission strength (the profile does the rest).
    base = export_without_ies(kind)
    np.testing.assert_allclose(np.array(ld.emission) / np.array(base.emission), 2.0, rtol=1e-5)


def export_without_ies(kind):
    for ob in [o for o in bpy.data.objects if o.type == "LIGHT"]:
        bpy.data.objects.remove(ob)
    ob = add_light(kind=kind, energy=10.0)
    ob.rotation_euler = (0.3, 0.0, 0.5)
    ob.scale = (1.0, 2.0, 1.0)
    bpy.context.view_layer.update()
    return export().lights[0]


def test_unreadable_profiles_and_suns_are_warned(scene, tmp_path):
    add_camera()
    missing = add_light(kind="POINT", name="Missing")
    _ies_node(missing, str(tmp_path / "nowhere.ies"))
    broken = add_light(kind="POINT", name="Broken", location=(1, 0, 3))
    _ies_node(broken, _text("IESNA:LM-63-2002\nTILT=NONE\n1 1000 1 2 1 7 2 0 0 0\n"))
    sun = add_light(kind="SUN", name="Sun")
    _ies_node(sun, _text(lm63([0, 90], [0], [[10, 5]])))
    sd = export()
    lights = {ld.name: ld for ld in sd.lights}
    assert all(lights[n].ies is None for n in ("Missing", "Broken", "Sun"))
    warned = sorted(w for w in sd.warnings if "IES" in w)
    assert len(warned) == 3
    assert warned[0].startswith("Light 'Broken': IES profile not usable (photometric type 7")
    assert warned[1].startswith("Light 'Missing': IES profile not readable (")
    assert warned[2] == "Light 'Sun': IES profile on a sun not supported (ignored)"
