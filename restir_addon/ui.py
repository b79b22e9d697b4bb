# Properties-editor panels for RESTIR, plus opting in to Blender's engine-agnostic panels.
import bpy

ENGINE = "RESTIR"

# Built-in BLENDER_RENDER panels we do not want: we draw our own light panel, and there is
# no material/light preview (bl_use_preview = False).
EXCLUDED_PANELS = {
    "DATA_PT_light",
    "DATA_PT_spot",
    "NODE_DATA_PT_light",
    "DATA_PT_preview",
    "MATERIAL_PT_preview",
}
# Engine-agnostic panels Blender only lists for EEVEE/Workbench (material slots).
EXTRA_PANELS = {"EEVEE_MATERIAL_PT_context_material"}

_patched = []  # panels whose COMPAT_ENGINES we extended, to undo exactly those


class _RestirPanel:
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    COMPAT_ENGINES = {ENGINE}

    @classmethod
    def poll(cls, context):
        return context.engine in cls.COMPAT_ENGINES


class RESTIR_PT_sampling(_RestirPanel, bpy.types.Panel):
    bl_label = "Sampling"
    bl_context = "render"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        settings = context.scene.restir
        col = layout.column()
        col.prop(settings, "render_mode")
        col.prop(settings, "samples")
        col.prop(settings, "seed")
        col.prop(settings, "threads")


class RESTIR_PT_film(_RestirPanel, bpy.types.Panel):
    bl_label = "Film"
    bl_context = "render"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        rd = context.scene.render
        col = layout.column()
        # Blackman-Harris width in pixels, the same setting Cycles uses.
        col.prop(rd, "filter_size", text="Pixel Filter")
        col.prop(rd, "film_transparent", text="Transparent")


class RESTIR_PT_passes(_RestirPanel, bpy.types.Panel):
    bl_label = "Passes"
    bl_context = "view_layer"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        view_layer = context.view_layer
        col = layout.column(heading="Include", align=True)
        col.prop(view_layer, "use_pass_combined")
        col.prop(view_layer, "use_pass_z")
        col.prop(view_layer, "use_pass_normal")
        col.prop(context.scene.restir, "use_denoising_passes")


class RESTIR_PT_light(_RestirPanel, bpy.types.Panel):
    bl_label = "Light"
    bl_context = "data"

    @classmethod
    def poll(cls, context):
        return context.light is not None and super().poll(context)

    def draw(self, context):
        layout = self.layout
        light = context.light
        layout.row().prop(light, "type", expand=True)
        layout.use_property_split = True
        layout.use_property_decorate = False
        col = layout.column()
        row = col.row(align=True, heading="Temperature")
        row.prop(light, "use_temperature", text="")
        sub = row.row()
        sub.active = light.use_temperature
        sub.prop(light, "temperature", text="")
        col.prop(light, "color", text="Tint" if light.use_temperature else "Color")
        col.prop(light, "energy")
        col.prop(light, "exposure")
        if light.type != "SUN":
            col.prop(light, "normalize")
        col.separator()
        if light.type in {"POINT", "SPOT"}:
            col.prop(light, "shadow_soft_size", text="Radius")
            col.prop(light, "use_soft_falloff")
        elif light.type == "SUN":
            col.prop(light, "angle")
        elif light.type == "AREA":
            col.prop(light, "shape")
            sub = col.column(align=True)
            if light.shape in {"SQUARE", "DISK"}:
                sub.prop(light, "size")
            else:
                sub.prop(light, "size", text="Size X")
                sub.prop(light, "size_y", text="Y")
        if light.type == "SPOT":
            col.separator()
            col.prop(light, "spot_size", text="Spot Size")
            col.prop(light, "spot_blend", text="Blend", slider=True)
            col.prop(light, "use_square")
        col.separator()
        col.prop(light, "use_shadow", text="Cast Shadow")
        col.prop(light, "diffuse_factor", text="Diffuse")
        col.prop(light, "specular_factor", text="Specular")


def _node_view(layout, tree, input_name):
    node = tree.get_output_node("CYCLES") if tree is not None else None
    if node is None:
        layout.label(text="No output node")
        return
    sock = node.inputs.get(input_name)
    if sock is None:
        layout.label(text="Incompatible output node")
        return
    layout.template_node_view(tree, node, sock)


class RESTIR_MATERIAL_PT_surface(_RestirPanel, bpy.types.Panel):
    bl_label = "Surface"
    bl_context = "material"

    @classmethod
    def poll(cls, context):
        return context.material is not None and super().poll(context)

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        _node_view(layout, context.material.node_tree, "Surface")


class RESTIR_WORLD_PT_surface(_RestirPanel, bpy.types.Panel):
    bl_label = "Surface"
    bl_context = "world"

    @classmethod
    def poll(cls, context):
        return context.world is not None and super().poll(context)

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        _node_view(layout, context.world.node_tree, "Surface")


classes = (
    RESTIR_PT_sampling,
    RESTIR_PT_film,
    RESTIR_PT_passes,
    RESTIR_PT_light,
    RESTIR_MATERIAL_PT_surface,
    RESTIR_WORLD_PT_surface,
)


def _all_panels():
    stack = list(bpy.types.Panel.__subclasses__())
    seen = set()
    while stack:
        cls = stack.pop()
        if cls in seen:
            continue
        seen.add(cls)
        stack.extend(cls.__subclasses__())
        yield cls


def compatible_panels():
    """Built-in panels that should also show for RESTIR."""
    out = []
    for panel in _all_panels():
        compat = getattr(panel, "COMPAT_ENGINES", None)
        if compat is None or panel.__name__ in EXCLUDED_PANELS:
            continue
        if "BLENDER_RENDER" in compat or panel.__name__ in EXTRA_PANELS:
            out.append(panel)
    return out


def _patch_panels():
    for panel in compatible_panels():
        # Only touch the class that owns the attribute, and only if we are not in it yet
        # (several panels can share one inherited set).
        compat = panel.COMPAT_ENGINES
        if ENGINE in compat:
            continue
        if isinstance(compat, set):
            compat.add(ENGINE)
            _patched.append((panel, None))
        else:
            original = compat
            panel.COMPAT_ENGINES = set(compat) | {ENGINE}
            _patched.append((panel, original))


def _unpatch_panels():
    while _patched:
        panel, original = _patched.pop()
        if original is None:
            panel.COMPAT_ENGINES.discard(ENGINE)
        else:
            panel.COMPAT_ENGINES = original


def register():
    for c in classes:
        bpy.utils.register_class(c)
    _patch_panels()


def unregister():
    _unpatch_panels()
    for c in reversed(classes):
        bpy.utils.unregister_class(c)
