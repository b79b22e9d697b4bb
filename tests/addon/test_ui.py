# Panel draw code against a recording layout (records prop/label/operator/panel calls): every drawn
# property exists in RNA and is drawn once, the Render tab has Cycles' shape, tooltips are short.
from types import SimpleNamespace

import bpy
import pytest

from restir_addon import ui


class RecordingLayout:
    """Stands in for UILayout (not constructible headless) and checks prop() targets."""

    def __init__(self, log):
        self.log = log
        self.use_property_split = False
        self.use_property_decorate = True
        self.active = True

    def prop(self, data, name, **kw):
        assert name in data.bl_rna.properties, f"{type(data).__name__}.{name} does not exist"
        self.log.append(name)
        self.props.append((data, name))

    @property
    def props(self):
        return self.log.props

    def _child(self, *a, **kw):
        return RecordingLayout(self.log)

    row = column = split = box = grid_flow = _child

    def panel(self, idname, default_closed=False):
        # Layout panels (UILayout.panel, Blender 4.1+): recorded like sub-panels.
        self.log.append(("panel", idname, default_closed))
        return RecordingLayout(self.log), RecordingLayout(self.log)

    def label(self, **kw):
        self.log.append(("label", kw.get("text")))

    def operator(self, idname, **kw):
        module, name = idname.split(".")
        assert hasattr(getattr(bpy.ops, module), name), idname
        self.log.append(("operator", idname))

    def popover(self, panel, **kw):
        assert hasattr(bpy.types, panel), panel
        self.log.append(("popover", panel))

    def separator(self, **kw):
        pass

    def prop_search(self, data, name, search_data, search_name, **kw):
        assert name in data.bl_rna.properties, f"{type(data).__name__}.{name} does not exist"
        assert search_name in search_data.bl_rna.properties, search_name
        self.log.append(("prop_search", name, search_name))
        self.props.append((data, name))

    def template_list(self, list_type, list_id, data, name, active_data, active_name, **kw):
        assert name in data.bl_rna.properties and active_name in active_data.bl_rna.properties
        self.log.append(("list", name))

    def menu(self, menu, **kw):
        assert hasattr(bpy.types, menu), menu
        self.log.append(("menu", menu))

    def template_node_view(self, tree, node, socket):
        self.log.append(("node_view", node.bl_idname, socket.name))


class _Log(list):
    def __init__(self):
        super().__init__()
        self.props = []  # (data, property name) pairs


def _draw(panel, context, header_preset=False, with_header=False):
    log = _Log()
    owner = SimpleNamespace(layout=RecordingLayout(log))
    if header_preset:
        panel.draw_header_preset(owner, context)
    else:
        # A checkbox in the header (Denoise, as in Cycles) is one of the panel's settings.
        header = getattr(panel, "draw_header", None)
        if with_header and callable(header):
            header(owner, context)
        panel.draw(owner, context)
    return log


def _ctx(scene, **kw):
    return SimpleNamespace(scene=scene, engine="RESTIR", view_layer=scene.view_layers[0],
                           light=None, material=None, world=None, **kw)


def test_render_panels_draw(scene):
    ctx = _ctx(scene)
    scene.restir.render_mode = "REFERENCE"
    assert "samples" in _draw(ui.RESTIR_PT_sampling, ctx)
    scene.restir.render_mode = "RESTIR"
    log = _draw(ui.RESTIR_PT_sampling, ctx)
    assert "frames" in log and "samples" not in log
    assert "warmup_frames" in _draw(ui.RESTIR_PT_sampling_advanced, ctx)
    assert "filter_size" in _draw(ui.RESTIR_PT_film, ctx)
    assert "use_denoising_passes" in _draw(ui.RESTIR_PT_passes, ctx)
    assert ui.RESTIR_PT_sampling.poll(ctx)
    assert not ui.RESTIR_PT_sampling.poll(SimpleNamespace(engine="CYCLES"))
    # The preset popover sits in the header of the first panel.
    assert ("popover", "RESTIR_PT_quality_presets") in _draw(ui.RESTIR_PT_sampling, ctx,
                                                            header_preset=True)


def _render_panels():
    return [c for c in ui.classes if issubclass(c, ui._RestirPanel) and
            getattr(c, "bl_context", None) == "render"]


def _children(panels, parent):
    return [p for p in panels if getattr(p, "bl_parent_id", "") == parent]


def _is_open(panel):
    return "DEFAULT_CLOSED" not in getattr(panel, "bl_options", set())


# Cycles' Render tab: Sampling first, then Light Sampling, Film, Performance (our two extra panels
# after them). Blender lists panels, and sub-panels under their parent, in registration order.
TOP_LEVEL = ["Sampling", "Light Sampling", "Film", "Performance", "Scene Overrides", "Debug"]
# Sampling > Denoise is open, as Cycles' Sampling > Render > Denoise.
OPEN_BY_DEFAULT = {"Sampling", "Denoise", "Light Sampling"}
# The RTXDI internals: one closed sub-panel per native pass struct, in the sample app's order.
ADVANCED = [("Presampling", "presampling"), ("Initial Sampling", "initial"),
            ("Temporal Resampling", "temporal"), ("Spatial Resampling", "spatial"),
            ("Final Shading", "shading")]


def test_render_tab_in_cycles_order():
    panels = _render_panels()
    assert [p.bl_label for p in _children(panels, "")] == TOP_LEVEL
    names = [p.__name__ for p in panels]
    for p in panels:
        parent = getattr(p, "bl_parent_id", "")
        if parent:
            assert parent in names and names.index(parent) < names.index(p.__name__), p.__name__
        assert getattr(bpy.types, p.__name__, None) is not None, p.__name__  # registered
    assert {p.bl_label for p in panels if _is_open(p)} == OPEN_BY_DEFAULT
    # Both open panels have a closed Advanced sub-panel; the RTXDI one holds the struct panels.
    # Sampling's Denoise sub-panel comes first (Cycles: Render > Denoise).
    assert [p.bl_label for p in _children(panels, "RESTIR_PT_sampling")] == ["Denoise", "Advanced"]
    assert [p.bl_label for p in _children(panels, "RESTIR_PT_light_sampling")] == ["Advanced"]
    advanced = _children(panels, "RESTIR_PT_light_sampling_advanced")
    assert [p.bl_label for p in advanced] == [label for label, _ in ADVANCED]


def test_advanced_panels_hold_their_native_struct(scene):
    # Each RTXDI sub-panel draws exactly the fields of its property group (= its native struct),
    # so users of the sample app find a struct's settings together.
    from restir_addon import properties
    ctx = _ctx(scene)
    panels = {p.bl_label: p for p in _children(_render_panels(), "RESTIR_PT_light_sampling_advanced")}
    groups = {"presampling": properties.RestirPresamplingSettings,
              "initial": properties.RestirInitialSettings,
              "temporal": properties.RestirTemporalSettings,
              "spatial": properties.RestirSpatialSettings,
              "shading": properties.RestirShadingSettings}
    for label, group in ADVANCED:
        drawn = _draw(panels[label], ctx).props
        owner = getattr(scene.restir, group)
        assert all(data == owner for data, _ in drawn), label
        assert sorted(n for _, n in drawn) == sorted(properties.property_names(groups[group])), label


def _drawn_everywhere(ctx):
    drawn = []
    for panel in list(_render_panels()) + [ui.RESTIR_PT_passes]:
        for data, name in _draw(panel, ctx, with_header=True).props:
            drawn.append((data.bl_rna.identifier, name))
    return drawn


def test_open_panels_show_few_controls(scene):
    # Cycles shows about 10 controls with its default-open panels; so do we (the old tab: 48).
    ctx = _ctx(scene)
    shown = [name for p in _render_panels() if _is_open(p) and
             all(_is_open(q) for q in _render_panels() if q.__name__ == getattr(p, "bl_parent_id", ""))
             for name in _draw(p, ctx, with_header=True).props]
    assert 3 <= len(shown) <= 10, shown


def _all_properties(settings):
    """(owner, name) of every property of scene.restir and its groups."""
    out = []
    for owner in (settings, settings.presampling, settings.initial, settings.temporal,
                  settings.spatial, settings.shading):
        for prop in owner.bl_rna.properties:
            if prop.identifier in {"rna_type", "name"} or prop.type == "POINTER":
                continue
            out.append((owner.bl_rna.identifier, prop.identifier))
    return out


@pytest.mark.parametrize("mode", ["REFERENCE", "BRDF", "RIS", "RESTIR"])
def test_every_setting_is_drawn_once(scene, mode):
    # Every RESTIR property appears in exactly one panel (samples only in Reference mode, the
    # pass settings only in the others).
    scene.restir.render_mode = mode
    drawn = _drawn_everywhere(_ctx(scene))
    twice = {d for d in drawn if drawn.count(d) > 1}
    assert twice == set(), twice
    want = set(_all_properties(scene.restir))
    if mode == "REFERENCE":
        want -= {("RestirRenderSettings", "frames"), ("RestirRenderSettings", "warmup_frames"),
                 ("RestirRenderSettings", "checkerboard"), ("RestirRenderSettings", "viewport_navigation")}
    else:
        want -= {("RestirRenderSettings", "samples")}
    assert want - set(drawn) == set()
    # Settings Blender already has are drawn from Blender's own properties.
    for blender_prop in [("RenderSettings", "filter_size"), ("RenderSettings", "film_transparent"),
                         ("CyclesRenderSettings", "film_exposure")]:
        assert blender_prop in drawn, blender_prop


def test_colour_settings_are_named_once(scene):
    # Tone mapping and exposure are Blender's Color Management panel (enabled for RESTIR), and
    # none of our panels repeats them.
    drawn = _drawn_everywhere(_ctx(scene))
    assert not [d for d in drawn if d[0] in {"ColorManagedViewSettings", "ColorManagedDisplaySettings"}]
    assert "RENDER_PT_color_management" in {p.__name__ for p in ui.compatible_panels()}
    assert "RESTIR" in bpy.types.RENDER_PT_color_management.COMPAT_ENGINES


# Words of the research papers and the RTXDI code a Cycles user should not need.
JARGON = ("SDK", "the talk", "talk's", "confidence M", "RTXDI_", "pdf")


def _tooltips():
    from restir_addon import operators
    s = bpy.context.scene.restir
    out = []
    for owner in (s, s.presampling, s.initial, s.temporal, s.spatial, s.shading):
        for prop in owner.bl_rna.properties:
            if prop.identifier in {"rna_type", "name"} or prop.type == "POINTER":
                continue
            out.append((prop.identifier, prop.description))
            if prop.type == "ENUM":
                out += [(f"{prop.identifier}.{i.identifier}", i.description) for i in prop.enum_items]
    for op in operators.classes:
        # Blender shows the class docstring as the operator's tooltip.
        out.append((op.bl_idname, " ".join((op.__doc__ or "").split())))
        for prop in op.bl_rna.properties:
            if prop.type == "ENUM" and prop.identifier in getattr(op, "__annotations__", {}):
                out += [(f"{op.bl_idname}.{i.identifier}", i.description) for i in prop.enum_items]
    return out


def test_tooltips_are_short_and_plain(scene):
    tips = _tooltips()
    assert len(tips) > 60
    for name, text in tips:
        assert text, name
        assert len(text) < 200, (name, len(text), text)
        for word in JARGON:
            assert word not in text, (name, word, text)


@pytest.mark.parametrize("kind", ["POINT", "SPOT", "AREA", "SUN"])
def test_light_panel_draws_every_type(scene, kind):
    light = bpy.data.lights.new("L", kind)
    ctx = _ctx(scene)
    ctx.light = light
    assert ui.RESTIR_PT_light.poll(ctx)
    log = _draw(ui.RESTIR_PT_light, ctx)
    assert "energy" in log and "exposure" in log
    if kind == "AREA":
        light.shape = "ELLIPSE"
        assert "size_y" in _draw(ui.RESTIR_PT_light, ctx)
    if kind == "SPOT":
        assert "spot_size" in log and "spot_blend" in log


def test_material_and_world_panels(scene):
    ctx = _ctx(scene)
    ctx.material = bpy.data.materials.new("M")
    ctx.world = bpy.data.worlds.new("W")
    assert ("node_view", "ShaderNodeOutputMaterial", "Surface") in _draw(
        ui.RESTIR_MATERIAL_PT_surface, ctx)
    assert ("node_view", "ShaderNodeOutputWorld", "Surface") in _draw(
        ui.RESTIR_WORLD_PT_surface, ctx)
    assert not ui.RESTIR_PT_light.poll(ctx)  # no light in context


def test_film_panel_draws_cycles_exposure_first(scene):
    # One exposure control for both engines: Cycles' own linear Film > Exposure, first in the
    # panel as in Cycles' Film panel (Color Management's exposure, in stops, is display only).
    drawn = _draw(ui.RESTIR_PT_film, _ctx(scene)).props
    assert (drawn[0][0].bl_rna.identifier, drawn[0][1]) == ("CyclesRenderSettings", "film_exposure")


def _labels(log):
    return [e[1] for e in log if isinstance(e, tuple) and e[0] == "label"]


def test_scene_support_panel_lists_every_warning(scene):
    from restir_addon.export import support
    panel = ui.RESTIR_PT_scene_support
    assert panel.bl_parent_id == "RESTIR_PT_overrides" and panel.bl_context == "render"
    ctx = _ctx(scene)
    support.clear()
    assert _labels(_draw(panel, ctx)) == [
        "Not exported yet: render (F12) or use the Rendered viewport"]
    warnings = [f"Object 'Hold{i}': holdout rendered as opaque black (alpha 1)" for i in range(5)]
    warnings.append("Material 'M': Noise Texture on 'Base Color' not supported (using the socket "
                    "value (0.8, 0.8, 0.8)); Principled 'Coat Weight' not supported (using 0)")
    support.record(scene.name, support.F12, warnings, view_layer="ViewLayer")
    labels = _labels(_draw(panel, ctx))
    assert labels[0].startswith("F12 render, ViewLayer (") and labels[0].endswith("6 warnings")
    # Every warning (none dropped), one label for the subject and one per issue.
    assert labels[1:] == [x for i in range(5) for x in
                          (f"Object 'Hold{i}'", "    holdout rendered as opaque black (alpha 1)")] + [
        "Material 'M'", "    Noise Texture on 'Base Color' not supported (using the socket value "
        "(0.8, 0.8, 0.8))", "    Principled 'Coat Weight' not supported (using 0)"]
    # The header shows the count, so a closed panel still tells there is something.
    header = _Log()
    panel.draw_header(SimpleNamespace(layout=RecordingLayout(header)), ctx)
    assert _labels(header) == ["6"]
    # A later viewport sync is listed first; a clean export says so.
    support.record(scene.name, support.VIEWPORT, [])
    labels = _labels(_draw(panel, ctx))
    assert labels[0].startswith("Viewport") and labels[1] == "Everything exported is supported"
    assert any(lab.startswith("F12 render") for lab in labels[2:])
    header = _Log()
    panel.draw_header(SimpleNamespace(layout=RecordingLayout(header)), ctx)
    assert _labels(header) == []
    # Another scene's exports are not shown.
    other = bpy.data.scenes.new("Other")
    assert len(_labels(_draw(panel, _ctx(other)))) == 1
    support.clear()


def test_split_warning():
    assert ui.split_warning("Motion blur not supported (ignored)") == (
        "Motion blur not supported (ignored)", [])
    assert ui.split_warning("World 'W': a; b") == ("World 'W'", ["a", "b"])


def test_denoise_panel(scene):
    # Cycles' shape: the F12 checkbox in the header, the viewport settings in the body, and a
    # line when the checkbox is on but nothing in the compositor tree reads the render.
    scene.render.engine = "RESTIR"
    panel = ui.RESTIR_PT_sampling_denoise
    assert panel.bl_parent_id == "RESTIR_PT_sampling" and _is_open(panel)
    ctx = _ctx(scene)
    log = _draw(panel, ctx, with_header=True)
    assert log[:3] == ["use_denoising", "use_viewport_denoising", "viewport_denoising_start_frame"]
    assert _labels(log) == []
    scene.compositing_node_group = bpy.data.node_groups.new("Empty", "CompositorNodeTree")
    scene.restir.use_denoising = True
    assert _labels(_draw(panel, ctx)) == ["Nothing in the compositor tree uses the render's Image"]


def test_light_group_panels(scene):
    """Light groups: Blender's list under RESTIR's Passes, and the object's and world's group."""
    from restir_addon import ui
    scene.world = bpy.data.worlds.new("W")
    ob = bpy.data.objects.new("Empty", None)
    ctx = _ctx(scene)
    log = _draw(ui.RESTIR_PT_light_groups, ctx)
    assert ("list", "lightgroups") in log
    assert ("operator", "scene.view_layer_add_lightgroup") in log
    assert ui.RESTIR_PT_light_groups.bl_parent_id == "RESTIR_PT_passes"
    ctx.object = ob
    assert ("prop_search", "lightgroup", "lightgroups") in _draw(ui.RESTIR_OBJECT_PT_lightgroup, ctx)
    ctx.world = scene.world
    assert ("prop_search", "lightgroup", "lightgroups") in _draw(ui.RESTIR_WORLD_PT_surface, ctx)
    # The light passes are in the Passes panel.
    names = [n for n in _draw(ui.RESTIR_PT_passes, ctx) if isinstance(n, str)]
    for toggle in ("use_pass_diffuse_direct", "use_pass_glossy_color", "use_pass_emit", "use_pass_environment",
                   "use_pass_shadow", "use_pass_vector", "use_pass_z", "use_pass_normal"):
        assert toggle in names, toggle
    # Every pass the engine registers has its toggle in the panel (else only scripts reach it).
    from restir_addon import engine as engine_mod
    for toggle, _ in engine_mod.LIGHT_PASSES.values():
        assert toggle in names, toggle
