# Panel draw code against a recording layout: every drawn property must exist in RNA.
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

    row = column = split = box = _child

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

    def template_node_view(self, tree, node, socket):
        self.log.append(("node_view", node.bl_idname, socket.name))


class _Log(list):
    def __init__(self):
        super().__init__()
        self.props = []  # (data, property name) pairs


def _draw(panel, context, header_preset=False):
    log = _Log()
    owner = SimpleNamespace(layout=RecordingLayout(log))
    if header_preset:
        panel.draw_header_preset(owner, context)
    else:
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
    assert "frames" in log and "warmup_frames" in log and "samples" not in log
    assert "filter_size" in _draw(ui.RESTIR_PT_rendering, ctx)
    assert "use_denoising_passes" in _draw(ui.RESTIR_PT_passes, ctx)
    assert ui.RESTIR_PT_sampling.poll(ctx)
    assert not ui.RESTIR_PT_sampling.poll(SimpleNamespace(engine="CYCLES"))
    # The preset popover sits in the header of the first panel.
    assert ("popover", "RESTIR_PT_quality_presets") in _draw(ui.RESTIR_PT_sampling, ctx,
                                                            header_preset=True)


# The RTXDI sample app's panel order (docs/settings.md); sub-panels follow their parent.
SAMPLE_ORDER = ["Render Mode and Sampling", "Initial Sampling", "Temporal", "Spatial",
                "Final Visibility and Shading", "Rendering", "Debug"]


def _render_panels():
    return [c for c in ui.classes if issubclass(c, ui._RestirPanel) and
            getattr(c, "bl_context", None) == "render"]


def test_render_panels_in_sample_order():
    panels = _render_panels()
    top = [p.bl_label for p in panels if not getattr(p, "bl_parent_id", "")]
    assert top == SAMPLE_ORDER
    names = [p.__name__ for p in panels]
    for p in panels:
        parent = getattr(p, "bl_parent_id", "")
        if parent:
            assert parent in names and names.index(parent) < names.index(p.__name__), p.__name__
    registered = {p.__name__ for p in panels}
    assert {"RESTIR_PT_light_tiles", "RESTIR_PT_overrides"} <= registered
    for p in panels:
        assert getattr(bpy.types, p.__name__, None) is not None, p.__name__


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
def test_every_setting_is_drawn(scene, mode):
    # Every RESTIR property appears in some panel (samples only in Reference mode, frames and
    # warm-up only in the others).
    scene.restir.render_mode = mode
    ctx = _ctx(scene)
    drawn = set()
    for panel in list(_render_panels()) + [ui.RESTIR_PT_passes]:
        for data, name in _draw(panel, ctx).props:
            drawn.add((data.bl_rna.identifier, name))
    want = set(_all_properties(scene.restir))
    if mode == "REFERENCE":
        want -= {("RestirRenderSettings", "frames"), ("RestirRenderSettings", "warmup_frames"),
                 ("RestirRenderSettings", "checkerboard")}
    else:
        want -= {("RestirRenderSettings", "samples")}
    assert want - drawn == set()
    # Settings Blender already has are drawn from Blender's own properties.
    for blender_prop in [("RenderSettings", "filter_size"), ("RenderSettings", "film_transparent"),
                         ("ColorManagedViewSettings", "view_transform"),
                         ("ColorManagedViewSettings", "exposure")]:
        assert blender_prop in drawn, blender_prop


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
