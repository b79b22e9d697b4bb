# Properties-editor panels for RESTIR, plus opting in to Blender's engine-agnostic panels.
import bpy
from bl_ui.properties_view_layer import ViewLayerLightgroupsPanelHelper
from bl_ui.utils import PresetPanel

from . import compositor
from .export import support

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


class RESTIR_PT_quality_presets(PresetPanel, bpy.types.Panel):
    bl_label = "Quality Presets"
    preset_subdir = "restir/quality"
    preset_operator = "script.execute_preset"
    preset_add_operator = "restir.quality_preset_add"
    COMPAT_ENGINES = {ENGINE}

    @staticmethod
    def post_cb(context, _filepath):
        # Add-on properties do not trigger a depsgraph update (as in Cycles' presets).
        rd = context.scene.render
        rd.filter_size = rd.filter_size


def _split(layout):
    layout.use_property_split = True
    layout.use_property_decorate = False
    return layout.column()


def _uses_session(settings):
    """ReSTIR/RIS/BRDF modes render through the ReSTIR session (the Reference mode does not)."""
    return settings.render_mode != "REFERENCE"


def _uses_reuse(settings, kind):
    return settings.render_mode == "RESTIR" and settings.resampling_mode in {kind, "TEMPORAL_SPATIAL", "FUSED"}


# The Render tab in Cycles' shape: Sampling (with the quality presets in its header and an open
# Denoise sub-panel, as Cycles' Sampling > Render > Denoise), Light Sampling, Film, Performance,
# then Scene Overrides and Debug. Only Sampling and Light Sampling are open, as in Cycles. The RTXDI internals sit under Light Sampling > Advanced, one closed sub-panel per native
# pass struct in the RTXDI sample app's order: Presampling, Initial Sampling, Temporal Resampling,
# Spatial Resampling, Final Shading. Colour settings (tone mapping, exposure) are Blender's own
# Color Management panel, which _patch_panels enables, so they are not repeated here.
class RESTIR_PT_sampling(_RestirPanel, bpy.types.Panel):
    bl_label = "Sampling"
    bl_context = "render"

    def draw_header_preset(self, context):
        RESTIR_PT_quality_presets.draw_panel_header(self.layout)

    def draw(self, context):
        s = context.scene.restir
        col = _split(self.layout)
        col.prop(s, "render_mode")
        col.separator()
        if s.render_mode == "REFERENCE":
            col.prop(s, "samples")
        else:
            col.prop(s, "frames")
        col.prop(s, "time_limit")


class RESTIR_PT_sampling_denoise(_RestirPanel, bpy.types.Panel):
    """Cycles' Sampling > Render > Denoise: the checkbox in the header denoises F12 renders (a
    Denoise node in the compositor tree, restir_addon/compositor.py); the body holds the
    viewport denoiser (Blender's OIDN called directly, restir_addon/oidn.py)."""
    bl_label = "Denoise"
    bl_context = "render"
    bl_parent_id = "RESTIR_PT_sampling"

    def draw_header(self, context):
        self.layout.prop(context.scene.restir, "use_denoising", text="")

    def draw(self, context):
        s = context.scene.restir
        col = _split(self.layout)
        # Edits, renders and file loads apply it by themselves (compositor.ensure); what is left
        # is a tree that reads no Render Layers image, or denoises it with its own node.
        reason = compositor.not_applied_reason(context.scene)
        if reason:
            col.label(text=reason, icon="INFO")
        col.prop(s, "use_viewport_denoising")
        sub = col.column()
        sub.active = s.use_viewport_denoising
        sub.prop(s, "viewport_denoising_start_frame")


class RESTIR_PT_sampling_advanced(_RestirPanel, bpy.types.Panel):
    bl_label = "Advanced"
    bl_context = "render"
    bl_parent_id = "RESTIR_PT_sampling"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        s = context.scene.restir
        col = _split(self.layout)
        if s.render_mode != "REFERENCE":
            col.prop(s, "warmup_frames")
        col.prop(s, "seed")
        # The sample app's Freeze Random: the same random numbers every pass (comparing settings).
        sub = col.column()
        sub.active = _uses_session(s)
        sub.prop(s, "freeze_random")


class RESTIR_PT_light_sampling(_RestirPanel, bpy.types.Panel):
    bl_label = "Light Sampling"
    bl_context = "render"

    def draw(self, context):
        s = context.scene.restir
        col = _split(self.layout)
        sub = col.column()
        sub.active = s.render_mode == "RESTIR"
        sub.prop(s, "resampling_mode")
        # Cycles' Sampling > Lights > Light Tree; the ReSTIR modes choose their candidates in
        # Advanced > Presampling.
        sub = col.column()
        sub.active = s.render_mode == "REFERENCE"
        sub.prop(s, "use_light_tree")


class RESTIR_PT_light_sampling_advanced(_RestirPanel, bpy.types.Panel):
    """Holds the RTXDI sub-panels (RESTIR_PT_presampling ... RESTIR_PT_shading); no own settings."""
    bl_label = "Advanced"
    bl_context = "render"
    bl_parent_id = "RESTIR_PT_light_sampling"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        pass


class _AdvancedPanel(_RestirPanel):
    bl_context = "render"
    bl_parent_id = "RESTIR_PT_light_sampling_advanced"
    bl_options = {"DEFAULT_CLOSED"}


class RESTIR_PT_presampling(_AdvancedPanel, bpy.types.Panel):
    bl_label = "Presampling"

    def draw(self, context):
        s = context.scene.restir
        col = _split(self.layout)
        col.active = _uses_session(s)
        col.prop(s.presampling, "local_light_sampling")
        tiles = col.column()
        tiles.active = s.presampling.local_light_sampling == "POWER_TILES"
        tiles.prop(s.presampling, "tile_count")
        tiles.prop(s.presampling, "tile_size")
        tiles.prop(s.presampling, "tile_block_size")
        cells = col.column()
        cells.active = s.presampling.local_light_sampling == "CELLS"
        cells.prop(s.presampling, "cell_size")
        cells.prop(s.presampling, "cell_min_lights")
        cells.prop(s.presampling, "cell_max_lights")
        cells.prop(s.presampling, "cell_share")
        cells.prop(s.presampling, "cell_far_share")


class RESTIR_PT_initial(_AdvancedPanel, bpy.types.Panel):
    bl_label = "Initial Sampling"

    def draw(self, context):
        s = context.scene.restir
        col = _split(self.layout)
        col.active = _uses_session(s)
        col.prop(s.initial, "num_local_light_samples")
        col.prop(s.initial, "num_infinite_light_samples")
        col.prop(s.initial, "num_environment_samples")
        col.prop(s.initial, "num_brdf_samples")
        col.prop(s.initial, "brdf_cutoff")
        col.prop(s.initial, "enable_initial_visibility")


class RESTIR_PT_temporal(_AdvancedPanel, bpy.types.Panel):
    bl_label = "Temporal Resampling"

    def draw(self, context):
        s = context.scene.restir
        t = s.temporal
        col = _split(self.layout)
        col.active = _uses_reuse(s, "TEMPORAL")
        col.prop(t, "bias_correction")
        col.prop(t, "max_history_length")
        col.prop(t, "accumulation_history_length")
        col.prop(t, "enable_permutation_sampling")
        row = col.row(heading="Boiling Filter")
        row.prop(t, "enable_boiling_filter", text="")
        sub = row.row()
        sub.active = t.enable_boiling_filter
        sub.prop(t, "boiling_filter_strength", text="Strength")
        col.prop(t, "light_change_sensitivity")
        sub = col.column()
        sub.active = t.light_change_sensitivity > 0.0
        sub.prop(t, "changed_light_history_length")
        col.separator()
        col.prop(t, "depth_threshold")
        col.prop(t, "normal_threshold")


class RESTIR_PT_spatial(_AdvancedPanel, bpy.types.Panel):
    bl_label = "Spatial Resampling"

    def draw(self, context):
        s = context.scene.restir
        sp = s.spatial
        col = _split(self.layout)
        col.active = _uses_reuse(s, "SPATIAL")
        col.prop(sp, "bias_correction")
        col.prop(sp, "num_samples")
        col.prop(sp, "num_disocclusion_boost_samples")
        col.prop(sp, "sampling_radius")
        col.prop(sp, "radius_reference_width")
        col.separator()
        col.prop(sp, "depth_threshold")
        col.prop(sp, "normal_threshold")
        col.prop(sp, "enable_material_similarity_test")
        col.prop(sp, "discount_naive_samples")


class RESTIR_PT_shading(_AdvancedPanel, bpy.types.Panel):
    bl_label = "Final Shading"

    def draw(self, context):
        s = context.scene.restir
        sh = s.shading
        col = _split(self.layout)
        col.active = _uses_session(s)
        col.prop(sh, "enable_final_visibility")
        sub = col.column()
        sub.active = sh.enable_final_visibility
        sub.prop(sh, "discard_invisible_samples")
        sub.prop(sh, "reuse_final_visibility")
        reuse = sub.column(align=True)
        reuse.active = sh.reuse_final_visibility
        reuse.prop(sh, "final_visibility_max_distance")
        reuse.prop(sh, "final_visibility_max_age")
        col.prop(sh, "decoupled_shading")


class RESTIR_PT_film(_RestirPanel, bpy.types.Panel):
    bl_label = "Film"
    bl_context = "render"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        scene = context.scene
        s = scene.restir
        rd = scene.render
        col = _split(self.layout)
        cycles = getattr(scene, "cycles", None)
        if cycles is not None and hasattr(cycles, "film_exposure"):
            # Cycles' own property (a linear multiplier, first as in Cycles' Film panel), so a
            # file renders equally bright in both engines.
            col.prop(cycles, "film_exposure", text="Exposure")
        # Blender's filter width and Cycles' filter type, with Cycles' meaning.
        col.prop(rd, "filter_size", text="Pixel Filter")
        if cycles is not None and hasattr(cycles, "pixel_filter_type"):
            col.prop(cycles, "pixel_filter_type", text="Filter Type")
        sub = col.column()
        sub.active = _uses_session(s)
        sub.prop(s, "pixel_jitter")
        # Anti-aliasing of directly seen lights; the core needs pixel jitter for it.
        emit = sub.column()
        emit.active = s.pixel_jitter
        emit.prop(s, "emission_samples")
        col.prop(rd, "film_transparent", text="Transparent")


class RESTIR_PT_performance(_RestirPanel, bpy.types.Panel):
    bl_label = "Performance"
    bl_context = "render"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        s = context.scene.restir
        col = _split(self.layout)
        col.prop(s, "threads")
        if s.render_mode != "REFERENCE":
            col.prop(s, "checkerboard")
            col.prop(s, "viewport_navigation")


class RESTIR_PT_overrides(_RestirPanel, bpy.types.Panel):
    bl_label = "Scene Overrides"
    bl_context = "render"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        s = context.scene.restir
        col = _split(self.layout)
        col.prop(s, "enable_textures")
        for use, value, label in (("use_roughness_override", "roughness_override", "Roughness Override"),
                                  ("use_metalness_override", "metalness_override", "Metalness Override")):
            row = col.row(heading=label)
            row.prop(s, use, text="")
            sub = row.row()
            sub.active = getattr(s, use)
            sub.prop(s, value, text="")
        col.prop(s, "normal_map_scale")


def split_warning(message):
    """("Material 'M'", ["issue 1", "issue 2"]) from "Material 'M': issue 1; issue 2": one label
    per issue (Blender cuts long labels off instead of wrapping them)."""
    subject, sep, rest = str(message).partition(": ")
    if not sep:
        return subject, []
    return subject, [part for part in rest.split("; ") if part]


class RESTIR_PT_scene_support(_RestirPanel, bpy.types.Panel):
    """What the last export ignored or approximated, and the value used instead (the warnings of
    the last F12 render and of the Rendered viewport, export/support.py)."""
    bl_label = "Scene Support"
    bl_context = "render"
    bl_parent_id = "RESTIR_PT_overrides"
    # Closed like its parent; the header shows the warning count, so it is seen without opening.
    bl_options = {"DEFAULT_CLOSED"}

    def draw_header(self, context):
        rep = support.last_report(context.scene.name)
        if rep is not None and rep.warnings:
            self.layout.label(text=str(len(rep.warnings)), icon="ERROR")

    def draw(self, context):
        layout = self.layout
        reps = support.reports(context.scene.name)
        if not reps:
            layout.label(text="Not exported yet: render (F12) or use the Rendered viewport",
                         icon="INFO")
            return
        for rep in reps:
            col = layout.column(align=True)
            n = len(rep.warnings)
            layer = f", {rep.view_layer}" if rep.view_layer else ""
            col.label(text=f"{rep.source}{layer} ({rep.clock()}): "
                           f"{n} warning{'' if n == 1 else 's'}")
            if not rep.warnings:
                col.label(text="Everything exported is supported", icon="CHECKMARK")
            for message in rep.warnings:
                subject, details = split_warning(message)
                col.label(text=subject, icon="ERROR")
                for d in details:
                    col.label(text=f"    {d}")
            layout.separator()


class RESTIR_PT_debug(_RestirPanel, bpy.types.Panel):
    bl_label = "Debug"
    bl_context = "render"
    bl_options = {"DEFAULT_CLOSED"}

    def draw(self, context):
        s = context.scene.restir
        col = _split(self.layout)
        col.active = _uses_session(s)
        col.prop(s, "debug_view")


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
        col.prop(view_layer, "use_pass_vector")
        col.prop(context.scene.restir, "use_denoising_passes")
        # Light passes (direct light only), in Cycles' Light sub-panel order.
        col = layout.column(heading="Diffuse", align=True)
        col.prop(view_layer, "use_pass_diffuse_direct", text="Direct")
        col.prop(view_layer, "use_pass_diffuse_color", text="Color")
        col = layout.column(heading="Glossy", align=True)
        col.prop(view_layer, "use_pass_glossy_direct", text="Direct")
        col.prop(view_layer, "use_pass_glossy_color", text="Color")
        col = layout.column(heading="Other", align=True)
        col.prop(view_layer, "use_pass_emit", text="Emission")
        col.prop(view_layer, "use_pass_environment")
        col.prop(view_layer, "use_pass_shadow")


class RESTIR_PT_light_groups(ViewLayerLightgroupsPanelHelper, bpy.types.Panel):
    """Blender's own light-group list (Cycles' panel), under RESTIR's Passes."""
    bl_parent_id = "RESTIR_PT_passes"
    COMPAT_ENGINES = {ENGINE}


class RESTIR_OBJECT_PT_lightgroup(_RestirPanel, bpy.types.Panel):
    bl_label = "Light Group"
    bl_context = "object"
    bl_options = {"DEFAULT_CLOSED"}

    @classmethod
    def poll(cls, context):
        return context.object is not None and super().poll(context)

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.prop_search(context.object, "lightgroup", context.view_layer, "lightgroups",
                           text="Light Group", results_are_suggestions=True)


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
        layout.prop_search(context.world, "lightgroup", context.view_layer, "lightgroups",
                           text="Light Group", results_are_suggestions=True)


classes = (
    RESTIR_PT_quality_presets,
    RESTIR_PT_sampling,
    RESTIR_PT_sampling_denoise,
    RESTIR_PT_sampling_advanced,
    RESTIR_PT_light_sampling,
    RESTIR_PT_light_sampling_advanced,
    RESTIR_PT_presampling,
    RESTIR_PT_initial,
    RESTIR_PT_temporal,
    RESTIR_PT_spatial,
    RESTIR_PT_shading,
    RESTIR_PT_film,
    RESTIR_PT_performance,
    RESTIR_PT_overrides,
    RESTIR_PT_scene_support,
    RESTIR_PT_debug,
    RESTIR_PT_passes,
    RESTIR_PT_light_groups,
    RESTIR_OBJECT_PT_lightgroup,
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
