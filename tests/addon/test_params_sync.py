# The Blender properties (restir_addon/properties.py) mirror the native parameter structs
# (native/src/restir/restir/params.h) field for field: names, defaults, enum values, and the
# conversion in restir_addon.native.restir_params.
import math

import pytest

from restir_addon import native, properties
from restir_test_helpers import requires_native

pytestmark = requires_native

# Top-level scene.restir properties that are not native parameter fields, and why.
UI_ONLY = {
    "render_mode": "FrameParams.mode (different name: the Blender mode enum)",
    "resampling_mode": "FrameParams.resampling (different name)",
    "samples": "Reference mode: samples per pixel (ReferenceRenderer.render range, not a param)",
    "frames": "ReSTIR modes: frames averaged per render (engine loop)",
    "warmup_frames": "ReSTIR modes: discarded frames before averaging (engine loop)",
    "time_limit": "engine-level render budget in seconds, like Cycles' render.time_limit: the "
                  "engine loop stops starting passes/samples (engine._TimeBudget); no native pass "
                  "struct has a clock",
    "use_denoising_passes": "pass registration (engine.update_render_passes)",
    "use_denoising": "F12 denoising: a Denoise node in the compositor tree (compositor.py)",
    "use_viewport_denoising": "viewport denoising: Blender's OIDN on the viewport image (viewport.py)",
    "viewport_denoising_start_frame": "viewport passes before denoising starts (viewport.py)",
    "viewport_navigation": "viewport: the settings of passes while the view moves (viewport.py, "
                           "operators.NAVIGATION_OVERRIDES)",
    "debug_view": "which session.read_debug view goes into Combined (engine)",
    "enable_textures": "scene override applied at export (export/material.py)",
    "use_roughness_override": "scene override applied at export",
    "roughness_override": "scene override applied at export",
    "use_metalness_override": "scene override applied at export",
    "metalness_override": "scene override applied at export",
    "normal_map_scale": "scene override applied at export (no normal maps yet)",
}
# Property groups of scene.restir that are pointers, not settings.
GROUP_POINTERS = {"presampling", "initial", "temporal", "spatial", "shading"}

STRUCTS = list(properties.NATIVE_GROUPS.items())


def _group(settings, attr):
    return getattr(settings, attr) if attr else settings


def _prop_names(owner):
    return {p.identifier for p in owner.bl_rna.properties
            if p.identifier not in {"rna_type", "name"}}


@pytest.mark.parametrize("struct,attr", STRUCTS, ids=[s for s, _ in STRUCTS])
def test_every_native_field_has_a_property_and_back(scene, struct, attr):
    fields = set(native.native_fields(struct))
    assert fields, struct
    props = _prop_names(_group(scene.restir, attr))
    if struct == "FrameParams":
        mapped = set(properties.MAPPED_FRAME_FIELDS)
        assert mapped <= fields, mapped - fields  # the mapping list names real fields
        assert fields - mapped <= props, fields - mapped - props
        extra = props - fields - GROUP_POINTERS
        assert extra == set(UI_ONLY), (extra ^ set(UI_ONLY))
    else:
        assert fields == props, (struct, fields ^ props)


def test_mapped_frame_fields_point_at_real_properties(scene):
    import bpy
    for field, path in properties.MAPPED_FRAME_FIELDS.items():
        owner_path, name = path.rsplit(".", 1)
        owner = eval(owner_path, {"scene": bpy.context.scene})  # noqa: S307 - fixed strings
        assert name in owner.bl_rna.properties, (field, path)


def _native_default(struct, field):
    return getattr(getattr(native.module(), struct)(), field)


@pytest.mark.parametrize("struct,attr", STRUCTS, ids=[s for s, _ in STRUCTS])
def test_defaults_are_the_native_defaults(scene, struct, attr):
    owner = _group(scene.restir, attr)
    for field in native.native_fields(struct):
        if struct == "FrameParams" and field in properties.MAPPED_FRAME_FIELDS:
            continue
        want = _native_default(struct, field)
        got = getattr(owner, field)
        if hasattr(want, "name"):             # enum
            assert got == want.name, (struct, field)
        elif isinstance(want, float):
            assert got == pytest.approx(want, rel=1e-6), (struct, field)
        else:
            assert got == want, (struct, field)
    # The differently named frame fields default to the native defaults too.
    if struct == "FrameParams":
        f = native.module().FrameParams()
        assert scene.restir.render_mode == f.mode.name
        assert scene.restir.resampling_mode == f.resampling.name
        assert scene.render.filter_size == pytest.approx(f.filter_width)
        assert scene.render.film_transparent == f.film_transparent


ENUMS = [
    (properties.RENDER_MODE_ITEMS, "RenderMode"),
    (properties.RESAMPLING_ITEMS, "ResamplingMode"),
    (properties.CHECKERBOARD_ITEMS, "CheckerboardMode"),
    (properties.LOCAL_SAMPLING_ITEMS, "LocalLightSampling"),
    (properties.BIAS_ITEMS, "BiasCorrection"),
    (properties.DEBUG_VIEW_ITEMS, "DebugView"),
]


@pytest.mark.parametrize("items,enum", ENUMS, ids=[e for _, e in ENUMS])
def test_enum_indices_are_the_native_values(items, enum):
    rn_enum = getattr(native.module(), enum)
    ours = {ident: value for ident, _name, _desc, value in items}
    if enum == "DebugView":
        assert ours.pop("NONE") == -1  # normal shading, not a native view
    assert set(ours) == set(rn_enum.__members__), enum
    for ident, value in ours.items():
        assert getattr(rn_enum, ident).value == value, (enum, ident)
    assert native.module().BiasCorrection.RAY_TRACED.value == 3


def test_registered_enum_items_match_the_tables(scene):
    # The RNA enum items (what .blend files store) carry the same explicit indices.
    s = scene.restir
    for owner, name, items in [(s, "render_mode", properties.RENDER_MODE_ITEMS),
                               (s, "debug_view", properties.DEBUG_VIEW_ITEMS),
                               (s.temporal, "bias_correction", properties.BIAS_ITEMS),
                               (s.spatial, "bias_correction", properties.BIAS_ITEMS),
                               (s.presampling, "local_light_sampling", properties.LOCAL_SAMPLING_ITEMS)]:
        got = [(i.identifier, i.value) for i in owner.bl_rna.properties[name].enum_items]
        assert got == [(i[0], i[3]) for i in items], name


def _non_default(prop, current):
    if prop.type == "BOOLEAN":
        return not current
    if prop.type == "ENUM":
        return next(i.identifier for i in prop.enum_items if i.identifier != current)
    hi = prop.soft_max if math.isfinite(prop.soft_max) else prop.hard_max
    lo = prop.hard_min
    if prop.type == "INT":
        return int(min(hi, max(lo, current + 3)))
    return float(min(hi, max(lo, current * 0.5 + 0.25 * (hi - lo) * 0.1 + 0.01)))


def test_restir_params_carries_every_property(scene):
    # Set every mirrored property to a non-default value; restir_params must deliver each one.
    s = scene.restir
    expected = {}
    for struct, attr in STRUCTS:
        owner = _group(s, attr)
        for field in native.native_fields(struct):
            if struct == "FrameParams" and field in properties.MAPPED_FRAME_FIELDS:
                continue
            prop = owner.bl_rna.properties[field]
            value = _non_default(prop, getattr(owner, field))
            setattr(owner, field, value)
            expected[(struct, field)] = getattr(owner, field)  # after RNA clamping
    s.render_mode, s.resampling_mode = "RIS", "SPATIAL"
    p = native.restir_params(s, seed=s.seed, threads=s.threads, filter_width=2.5, film_transparent=True)
    groups = {"FrameParams": p.frame, "PresamplingParams": p.presampling,
              "InitialSamplingParams": p.initial, "TemporalResamplingParams": p.temporal,
              "SpatialResamplingParams": p.spatial, "ShadingParams": p.shading}
    for (struct, field), want in expected.items():
        got = getattr(groups[struct], field)
        if hasattr(got, "name"):
            assert got.name == want, (struct, field)
        elif isinstance(got, float):
            assert got == pytest.approx(want, rel=1e-6), (struct, field)
        else:
            assert got == want, (struct, field)
    assert p.frame.mode.name == "RIS" and p.frame.resampling.name == "SPATIAL"
    assert p.frame.filter_width == pytest.approx(2.5) and p.frame.film_transparent is True


def test_docs_list_every_setting(scene):
    # docs/settings.md documents every property (its table uses the path below scene.restir).
    from restir_test_helpers import ROOT
    text = (ROOT / "docs" / "settings.md").read_text(encoding="utf-8")
    s = scene.restir
    for attr in ("", "presampling", "initial", "temporal", "spatial", "shading"):
        owner = _group(s, attr)
        for name in _prop_names(owner) - GROUP_POINTERS:
            path = f"{attr}.{name}" if attr else name
            assert f"`{path}`" in text, path
            # ... with the tooltip text (what it does, costs and buys).
            assert owner.bl_rna.properties[name].description in text, path
    for field in properties.MAPPED_FRAME_FIELDS:
        assert f"`{field}`" in text, field
    # The benchmark fills the marked section: a measured row for every property, or the reason
    # it is not varied on the benchmark scene.
    assert "## Measured effect" in text and "bench/settings_effect.py" in text
    assert "<!-- BEGIN bench/settings_effect.py -->" in text
    generated = text.split("<!-- BEGIN bench/settings_effect.py -->")[1].split("<!-- END")[0]
    for attr in ("", "presampling", "initial", "temporal", "spatial", "shading"):
        for name in _prop_names(_group(s, attr)) - GROUP_POINTERS:
            path = f"{attr}.{name}" if attr else name
            assert f"`{path}`" in generated, f"no measured effect for {path}"
