# Registration, properties and UI patching of the add-on.
import bpy

import restir_addon
from restir_addon import properties, ui


def _engine_class():
    return next((c for c in bpy.types.RenderEngine.__subclasses__()
                 if getattr(c, "bl_idname", None) == "RESTIR" and c.is_registered), None)


def _engine_registered():
    return _engine_class() is not None


def test_register_unregister_twice(addon):
    # The session fixture registered it; cycle twice and leave it registered.
    for _ in range(2):
        restir_addon.unregister()
        assert not hasattr(bpy.types.Scene, "restir")
        assert not _engine_registered()
        assert "RESTIR" not in bpy.types.RENDER_PT_format.COMPAT_ENGINES
        restir_addon.register()
        assert hasattr(bpy.types.Scene, "restir")
        assert _engine_registered()
        assert "RESTIR" in bpy.types.RENDER_PT_format.COMPAT_ENGINES


def test_register_when_already_registered(addon):
    restir_addon.register()  # must not raise "already registered"
    restir_addon.register()
    assert _engine_registered()
    assert bpy.context.scene.restir.samples == 64


def test_panels_patched_and_excluded(addon):
    patched = ui.compatible_panels()
    assert len(patched) > 100
    names = {p.__name__ for p in patched}
    assert "DATA_PT_light" not in names  # replaced by RESTIR_PT_light
    assert "RESTIR" not in bpy.types.DATA_PT_light.COMPAT_ENGINES
    assert "RESTIR" in bpy.types.EEVEE_MATERIAL_PT_context_material.COMPAT_ENGINES
    for p in patched:
        assert "RESTIR" in p.COMPAT_ENGINES, p.__name__
    # Cycles' own panels are untouched.
    assert "RESTIR" not in bpy.types.CYCLES_RENDER_PT_sampling.COMPAT_ENGINES


def test_unregister_restores_panels(addon):
    before = {p.__name__ for p in ui.compatible_panels()}
    restir_addon.unregister()
    try:
        for p in ui.compatible_panels():
            assert "RESTIR" not in p.COMPAT_ENGINES, p.__name__
    finally:
        restir_addon.register()
    assert {p.__name__ for p in ui.compatible_panels()} == before


def test_settings_defaults_and_limits(scene):
    s = scene.restir
    assert s.samples == 64 and s.seed == 0 and s.threads == 0
    # ReSTIR is the default mode; Reference (samples) is one click away.
    assert s.render_mode == "RESTIR" and s.resampling_mode == "TEMPORAL_SPATIAL"
    assert s.frames == 16 and s.warmup_frames == 0 and s.debug_view == "NONE"
    prop = s.bl_rna.properties["samples"]
    assert prop.hard_min == 1 and prop.hard_max == properties.MAX_SAMPLES == 1 << 24
    s.samples = 0
    assert s.samples == 1  # clamped by RNA
    s.frames = 0
    assert s.frames == 1
    s.warmup_frames = -3
    assert s.warmup_frames == 0
    items = s.bl_rna.properties["render_mode"].enum_items
    assert [(i.identifier, i.value) for i in items] == [
        ("REFERENCE", 0), ("BRDF", 1), ("RIS", 2), ("RESTIR", 3)]
    # Every property says what it is for (cost and benefit: docs/settings.md).
    for owner in (s, s.presampling, s.initial, s.temporal, s.spatial, s.shading):
        for p in owner.bl_rna.properties:
            if p.identifier not in {"rna_type", "name"} and p.type != "POINTER":
                assert len(p.description) > 20, (owner.bl_rna.identifier, p.identifier)


def test_engine_selectable_after_factory_reset(scene):
    scene.render.engine = "RESTIR"
    assert scene.render.engine == "RESTIR"
    cls = _engine_class()
    assert cls.bl_use_postprocess and cls.bl_use_eevee_viewport
    assert not cls.bl_use_shading_nodes_custom and not cls.bl_use_preview


def test_manifest_fields():
    import tomllib
    from restir_test_helpers import ROOT
    with open(ROOT / "blender_manifest.toml", "rb") as f:
        m = tomllib.load(f)
    assert m["schema_version"] == "1.0.0" and m["id"] == "restir" and m["type"] == "add-on"
    assert m["version"] == "0.1.0" and m["blender_version_min"] == "5.0.0" and m["blender_version_max"] == "5.1.0"
    assert m["license"] == ["SPDX:GPL-3.0-or-later"] and m["platforms"] == ["linux-x64"]
    assert m["tagline"] and not m["tagline"].endswith(".")
