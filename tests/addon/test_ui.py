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

    def _child(self, *a, **kw):
        return RecordingLayout(self.log)

    row = column = split = box = _child

    def label(self, **kw):
        self.log.append(("label", kw.get("text")))

    def separator(self, **kw):
        pass

    def template_node_view(self, tree, node, socket):
        self.log.append(("node_view", node.bl_idname, socket.name))


def _draw(panel, context):
    log = []
    panel.draw(SimpleNamespace(layout=RecordingLayout(log)), context)
    return log


def _ctx(scene, **kw):
    return SimpleNamespace(scene=scene, engine="RESTIR", view_layer=scene.view_layers[0],
                           light=None, material=None, world=None, **kw)


def test_render_panels_draw(scene):
    ctx = _ctx(scene)
    assert "samples" in _draw(ui.RESTIR_PT_sampling, ctx)
    assert "filter_size" in _draw(ui.RESTIR_PT_film, ctx)
    assert "use_denoising_passes" in _draw(ui.RESTIR_PT_passes, ctx)
    assert ui.RESTIR_PT_sampling.poll(ctx)
    assert not ui.RESTIR_PT_sampling.poll(SimpleNamespace(engine="CYCLES"))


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
