# Render settings stored on the scene (bpy.types.Scene.restir).
#
# The ReSTIR groups mirror the native parameter structs of native/src/restir/restir/params.h field
# for field (same names, same defaults = the RTXDI SDK's, enum items with the C++ values as
# indices); tests/addon/test_params_sync.py keeps both sides in sync. Frame settings Blender already
# has are mapped instead of duplicated (MAPPED_FRAME_FIELDS); settings of the RTXDI sample app that
# have no meaning here are listed with the reason in docs/settings.md.
#
# Every tooltip says in plain words what the setting does, costs and buys, in under 200 characters
# (tests/addon/test_ui.py). The panels (ui.py) follow Cycles' Render tab; the RTXDI internals are in
# closed Advanced sub-panels, in the RTXDI sample app's order. "Pass" is one ReSTIR frame: the word
# "frame" is kept for Blender's animation frames (the Python names keep `frames` for compatibility).
import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty

from . import compositor

# Cycles' Integrator::MAX_SAMPLES; counters in the core are wide enough for it.
MAX_SAMPLES = 1 << 24


def _update_denoising(settings, context):
    # Runs for UI clicks and for Python assignments alike (scripts, command line): the compositor
    # tree follows the checkbox at once and is saved with the .blend.
    try:
        compositor.sync(settings.id_data, getattr(context, "view_layer", None))
    except Exception:  # noqa: BLE001 - an update callback must not raise into Blender
        import traceback
        traceback.print_exc()

# Explicit indices = the C++ enum values, so saved .blend files survive reordering.
RENDER_MODE_ITEMS = (
    ("REFERENCE", "Reference",
     "Ground truth: light and BSDF sampling, accumulated sample by sample. Unbiased, but the slowest "
     "to a clean image with many lights", 0),
    ("BRDF", "BRDF Only",
     "Only candidates found by BSDF rays, no reuse. Very noisy and cannot find point lights or a sharp "
     "sun; a baseline for comparisons", 1),
    ("RIS", "RIS (No Reuse)",
     "Picks one of several light and BSDF candidates per pixel, no reuse. Unbiased and uncorrelated, "
     "but far noisier than ReSTIR", 2),
    ("RESTIR", "ReSTIR",
     "RIS plus reuse of samples across passes and neighbouring pixels: far less noise for the same "
     "time; noise correlated between passes, some bias unless bias correction is Ray Traced", 3),
)
RESAMPLING_ITEMS = (
    ("NONE", "None", "No reuse: no extra cost, the most noise", 0),
    ("TEMPORAL", "Temporal",
     "Reuse the previous pass's samples (through motion vectors): the biggest noise reduction for the "
     "least work; lags behind lighting changes", 1),
    ("SPATIAL", "Spatial",
     "Reuse neighbouring pixels' samples: helps from the first pass; costs a light evaluation per "
     "neighbour and blurs lighting detail", 2),
    ("TEMPORAL_SPATIAL", "Temporal + Spatial",
     "Both, temporal first (the default): the spatial step breaks up the blotches that temporal reuse "
     "alone leaves", 3),
    ("FUSED", "Fused Spatiotemporal",
     "Temporal and spatial reuse in one step, all from the previous pass's samples. Cheaper than "
     "Temporal + Spatial; more lag and bias with motion", 4),
)
CHECKERBOARD_ITEMS = (
    ("OFF", "Off", "Every pixel every pass", 0),
    ("BLACK", "Black",
     "Half the pixels per pass, alternating; the others reuse a neighbour. About half the time per "
     "pass; softer edges", 1),
    ("WHITE", "White", "As Black, the other half first", 2),
)
LOCAL_SAMPLING_ITEMS = (
    ("UNIFORM", "Uniform",
     "Every light equally likely: no setup cost; poor when light powers differ a lot", 0),
    ("POWER", "Power (Full List)",
     "Brighter lights more likely, picked from the whole list: better candidates; slow with millions "
     "of lights (scattered memory access)", 1),
    ("POWER_TILES", "Power (Light Tiles)",
     "Brighter lights more likely, picked from small pre-shuffled tiles shared by pixel blocks: fast, "
     "flat cost up to millions of lights; a small setup step per pass", 2),
    ("CELLS", "Light Cells",
     "Candidates from the lights near each pixel block's surfaces (by power, distance and facing) "
     "and from groups of farther lights (by power and distance): finds the lamps that light them", 3),
)
BIAS_ITEMS = (
    ("OFF", "Off",
     "Plain averaging: fastest; darkens and brightens at geometry and shadow edges (biased)", 0),
    ("BASIC", "Basic",
     "Weighs reused samples by how well they suit each pixel, ignoring shadows: a light evaluation per "
     "reused sample; slight darkening in shadows", 1),
    ("PAIRWISE", "Pairwise",
     "Spatial: weighs each neighbour against this pixel only (cheaper than Basic with many "
     "neighbours), ignoring shadows like Basic. Temporal: the same as Basic", 2),
    ("RAY_TRACED", "Ray Traced",
     "Basic plus a shadow ray per reused sample: unbiased; costs one extra ray per reuse", 3),
)
# Native rn.DebugView has the same names and values; NONE (-1) means normal shading.
VIEWPORT_NAVIGATION_ITEMS = (
    ("SCENE", "Scene Settings", "Passes during navigation use the scene's own settings", 0),
    ("FAST", "Fast", "While the view moves, passes use the Fast preset without emission samples "
     "(noisier, about 3x cheaper); the scene's settings return when the view stops", 1),
)
DEBUG_VIEW_ITEMS = (
    ("NONE", "None", "Normal shading", -1),
    ("RESERVOIR_WEIGHT", "Reservoir Weight",
     "Each pixel's sample weight, its estimate of the unshadowed light; isolated bright pixels are "
     "samples about to spread", 0),
    ("RESERVOIR_M", "Reservoir M",
     "Length of each pixel's sample history / Max History Length: dark = short history (newly "
     "visible areas, rejected reuse)", 1),
    ("AGE", "Age", "Passes since the sample was found / 16", 2),
    ("VISIBILITY", "Visibility", "Stored visibility of each pixel's sample (white = visible)", 3),
    ("LIGHT_INDEX", "Light Index", "A random colour per selected light (black = no sample)", 4),
    ("ALBEDO", "Albedo", "Denoising albedo of the primary hit", 5),
    ("NORMAL", "Normal", "World-space shading normal, 0.5 + 0.5 x N", 6),
    ("MOTION_VECTORS", "Motion Vectors",
     "Screen motion to the previous pass: 0.5 + pixels / 32 in R and G", 7),
    ("DEPTH", "Depth", "1 / (1 + view depth); black = background", 8),
)

# FrameParams fields that are Blender settings (or differently named RESTIR properties), with the
# property that feeds them (restir_addon.native.restir_params does the mapping).
MAPPED_FRAME_FIELDS = {
    "filter_width": "scene.render.filter_size",
    # Blender keeps the pixel filter type on the Cycles settings (shown in our Film panel).
    "filter_type": "scene.cycles.pixel_filter_type",
    "film_transparent": "scene.render.film_transparent",
    "mode": "scene.restir.render_mode",
    "resampling": "scene.restir.resampling_mode",
}


class RestirPresamplingSettings(bpy.types.PropertyGroup):
    local_light_sampling: EnumProperty(
        name="Local Light Sampling", items=LOCAL_SAMPLING_ITEMS, default="CELLS",
        description="How candidates from lamps and emissive meshes are picked")
    tile_count: IntProperty(
        name="Tile Count", default=128, min=1, max=4096,
        description="Light tiles redrawn every pass (rounded down to a power of two). More tiles: less "
                    "blocky noise; the setup time grows with tile count x tile size")
    tile_size: IntProperty(
        name="Tile Size", default=1024, min=1, max=65536,
        description="Lights per tile (rounded down to a power of two). Larger: more variety per pixel "
                    "block; more setup time and memory traffic")
    tile_block_size: IntProperty(
        name="Tile Block Size", default=16, min=1, max=256, subtype="PIXEL",
        description="Width of the square pixel block that shares one light tile. Larger: faster memory "
                    "access; more visible block-shaped noise")
    cell_size: IntProperty(
        name="Cell Size", default=16, min=1, max=256, subtype="PIXEL",
        description="Width of the square pixel block whose surfaces share one light cell. Smaller: the "
                    "cell fits each surface better; more cells to build per pass")
    cell_min_lights: IntProperty(
        name="Cell Min Lights", default=256, min=1, max=4096,
        description="Fewest lights a cell looks at: it widens around its surfaces until it holds this "
                    "many. More: each cell sees farther lights; more setup time")
    cell_max_lights: IntProperty(
        name="Cell Max Lights", default=512, min=1, max=4096,
        description="Most lights a cell weighs one by one (a crowded neighbourhood keeps its strongest). "
                    "Memory: 8 bytes per light per cell, 32 MB at most")
    cell_share: FloatProperty(
        name="Cell Share", default=0.3, min=0.0, max=0.99, subtype="FACTOR",
        description="Share of the light candidates drawn from the cell's nearest lights. More: brighter "
                    "near lights are found more often; distant ones less")
    cell_far_share: FloatProperty(
        name="Cell Far Share", default=0.65, min=0.0, max=0.95, subtype="FACTOR",
        description="Share of the light candidates drawn from the cell's view of farther lights "
                    "(weighed by distance). The rest, at least 5 %, are picked by power, which reaches "
                    "every light")


class RestirInitialSettings(bpy.types.PropertyGroup):
    num_local_light_samples: IntProperty(
        name="Local Light Samples", default=8, min=0, max=256, soft_max=32,
        description="Candidates per pixel from lamps and emissive meshes. Cost: a light evaluation "
                    "each; the main lever against noise with many lights")
    num_infinite_light_samples: IntProperty(
        name="Infinite Light Samples", default=1, min=0, max=64, soft_max=32,
        description="Candidates per pixel from sun lights. Cost: a light evaluation each, only when the "
                    "scene has a sun; less noise with several suns")
    num_environment_samples: IntProperty(
        name="Environment Samples", default=1, min=0, max=64, soft_max=32,
        description="Candidates per pixel from the world light (when the world is not black). Cost: a "
                    "light evaluation each; less noise under sky light")
    num_brdf_samples: IntProperty(
        name="BRDF Samples", default=1, min=0, max=64, soft_max=8,
        description="Candidates found by tracing a ray where the surface reflects most. Cost: a ray "
                    "each; cleaner highlights on glossy surfaces and near large lights")
    brdf_cutoff: FloatProperty(
        name="BRDF Sample Cutoff", default=0.0001, min=0.0, max=0.5, precision=5,
        description="BSDF rays end where the surface reflects less than this fraction of its peak (0 = "
                    "never). Shorter, cheaper rays; misses a few far-away candidates")
    enable_initial_visibility: BoolProperty(
        name="Initial Visibility", default=True,
        description="Trace a shadow ray to the chosen candidate and drop it if blocked. Cost: a ray per "
                    "pixel; much less noise in shadows, since blocked samples are not reused")


class RestirTemporalSettings(bpy.types.PropertyGroup):
    depth_threshold: FloatProperty(
        name="Depth Threshold", default=0.1, min=0.0, max=10.0,
        description="Ignore the previous pass's sample where the depth changed by more than this "
                    "fraction. Lower: less ghosting and light leaking; more rejected history (noise)")
    normal_threshold: FloatProperty(
        name="Normal Threshold", default=0.5, min=-1.0, max=1.0,
        description="Ignore the previous pass's sample where the normals differ more (dot product below "
                    "this). Higher: sharper lighting on curved surfaces; more rejected history (noise)")
    max_history_length: IntProperty(
        name="Max History Length", default=20, min=0, max=16383, soft_max=100,
        description="How many passes' worth of weight the reused history may carry. Longer: less noise; "
                    "slower reaction to lighting changes, blotchier noise. 0 turns temporal reuse off")
    accumulation_history_length: IntProperty(
        name="Averaging History Length", default=4, min=0, max=16383, soft_max=100,
        description="History cap while passes are averaged into one image (F12, a still viewport). "
                    "Short: passes nearly independent, less noise in the average. 0 = Max History Length")
    enable_permutation_sampling: BoolProperty(
        name="Permutation Sampling", default=True,
        description="Shuffle which previous pixel is reused within 4x4 groups every pass. More noise in "
                    "one pass, less in an average of passes (the passes are less alike); slight blur")
    bias_correction: EnumProperty(
        name="Bias Correction", items=BIAS_ITEMS, default="RAY_TRACED",
        description="How reused history is weighted: Off is fastest and most biased, Ray Traced costs a "
                    "ray per pixel and is unbiased")
    enable_boiling_filter: BoolProperty(
        name="Boiling Filter", default=True,
        description="Remove samples far brighter than their 8x8 pixel neighbourhood. Stops spreading "
                    "bright blotches (boiling); loses a little light (biased), costs a pass over the image")
    boiling_filter_strength: FloatProperty(
        name="Boiling Filter Strength", default=0.2, min=0.0, max=1.0,
        description="Higher removes more: 0.2 removes samples above 41x the local mean, 1 anything above "
                    "the mean. Fewer blotches; more lost light (bias)")
    light_change_sensitivity: FloatProperty(
        name="Light Change Sensitivity", default=12.0, min=0.0, max=1000.0, soft_max=50.0,
        description="Where lights moved or changed, trust the history less, the more the lighting there "
                    "changed (0 = off, as in RTXDI). No noisy trails behind moving lights; costs time then")
    changed_light_history_length: IntProperty(
        name="Changed Light History", default=3, min=0, max=16383, soft_max=20,
        description="History cap (in passes) near lights that changed, with Light Change Sensitivity. "
                    "Shorter: less noise building up from moving lights; noisier light from the others")


class RestirSpatialSettings(bpy.types.PropertyGroup):
    num_samples: IntProperty(
        name="Spatial Samples", default=1, min=0, max=32, soft_max=8,
        description="Neighbouring pixels reused per pixel. Cost: a light evaluation each (Ray Traced: "
                    "and a ray); less noise, little gain past 2-3 when temporal reuse is on")
    num_disocclusion_boost_samples: IntProperty(
        name="Disocclusion Boost Samples", default=8, min=0, max=32,
        description="Neighbours reused where a pixel's history is short (newly visible areas, first "
                    "passes). Cost: as Spatial Samples, only there; faster clean-up behind moving objects")
    sampling_radius: FloatProperty(
        name="Sampling Radius", default=32.0, min=0.0, max=4096.0, soft_max=64.0, subtype="PIXEL",
        description="Radius in pixels within which neighbours are picked (0 = no spatial reuse), for an "
                    "image Radius Reference Width wide. Larger: less blotchy noise; more unlike neighbours")
    radius_reference_width: FloatProperty(
        name="Radius Reference Width", default=1920.0, min=0.0, max=65536.0, soft_max=7680.0, subtype="PIXEL",
        description="Narrower images scale the radius by their width over this (at least 4 px), so "
                    "neighbours stay as far away in the scene. 0 = the radius as given. Free")
    depth_threshold: FloatProperty(
        name="Depth Threshold", default=0.1, min=0.0, max=10.0,
        description="Ignore neighbours whose depth differs by more than this fraction. Lower: less light "
                    "leaking across edges; more rejected neighbours")
    normal_threshold: FloatProperty(
        name="Normal Threshold", default=0.5, min=-1.0, max=1.0,
        description="Ignore neighbours whose normals differ more (dot product below this). Higher: "
                    "sharper lighting on curved surfaces; more rejected neighbours")
    bias_correction: EnumProperty(
        name="Bias Correction", items=BIAS_ITEMS, default="RAY_TRACED",
        description="How reused neighbours are weighted: Off is fastest and most biased, Ray Traced costs "
                    "a ray per neighbour and is unbiased")
    enable_material_similarity_test: BoolProperty(
        name="Material Similarity Test", default=True,
        description="Also ignore neighbours with a different roughness or colour. No light bleeding "
                    "across material edges; more rejected neighbours there")
    discount_naive_samples: BoolProperty(
        name="Discount Naive Samples", default=False,
        description="Skip neighbours whose sample came from 2 or fewer candidates. A little less work "
                    "where history is long; loses spatial reuse where history is short")


class RestirShadingSettings(bpy.types.PropertyGroup):
    enable_final_visibility: BoolProperty(
        name="Final Visibility", default=True,
        description="Trace the shadow ray of the shaded sample. Off saves about a ray per pixel but "
                    "renders no shadows (for debugging)")
    discard_invisible_samples: BoolProperty(
        name="Discard Invisible Samples", default=True,
        description="Drop samples the final shadow ray finds blocked, so they are not reused. Less noise "
                    "near soft shadow edges; slight darkening (biased)")
    reuse_final_visibility: BoolProperty(
        name="Reuse Final Visibility", default=False,
        description="Reuse the shadow result of young, nearby samples instead of tracing again. About "
                    "60-70% fewer shadow rays; slightly brighter shadow edges")
    final_visibility_max_distance: FloatProperty(
        name="Max Distance", default=16.0, min=0.0, max=127.0, subtype="PIXEL",
        description="Reuse shadow results only for samples that moved less than this many pixels. "
                    "Larger: fewer rays; more error at shadow edges")
    final_visibility_max_age: IntProperty(
        name="Max Age", default=4, min=0, max=255, soft_max=16,
        description="Reuse shadow results only for samples at most this many passes old. Larger: fewer "
                    "rays; slower reaction to moving objects")
    decoupled_shading: BoolProperty(
        name="Decoupled Shading", default=False,
        description="The final shadow ray shades the image but does not change the samples the next "
                    "pass reuses. Fewer dark artefacts from approximate shadows; blocked samples linger")


class RestirRenderSettings(bpy.types.PropertyGroup):
    # ---- Sampling --------------------------------------------------------------------------------
    render_mode: EnumProperty(
        name="Mode", items=RENDER_MODE_ITEMS, default="RESTIR",
        description="How direct light is computed: Reference for ground truth, ReSTIR for the least "
                    "noise per second")
    resampling_mode: EnumProperty(
        name="Resampling", items=RESAMPLING_ITEMS, default="TEMPORAL_SPATIAL",
        description="Which sample reuse ReSTIR performs: across passes (temporal), across neighbouring "
                    "pixels (spatial), or both")
    samples: IntProperty(
        name="Samples", default=64, min=1, max=MAX_SAMPLES, soft_max=4096,
        description="Reference mode: samples per pixel. Time grows linearly; noise falls as "
                    "1/sqrt(samples)")
    frames: IntProperty(
        name="Passes", default=16, min=1, max=65536, soft_max=1024,
        description="ReSTIR, RIS and BRDF modes: passes averaged into the image (per animation frame). "
                    "Time grows linearly; noise falls about as 1/sqrt(passes), slower with long history")
    warmup_frames: IntProperty(
        name="Warm-up Passes", default=0, min=0, max=1024,
        description="Passes rendered and thrown away before averaging (per render or animation chunk). "
                    "Cost: one pass each; averaging them instead measured 1.1-1.3x less error per second")
    # Engine-level, as Cycles' render.time_limit: the render loop's budget, not a native field.
    time_limit: FloatProperty(
        name="Time Limit", default=0.0, min=0.0, soft_max=3600.0, step=100, unit="TIME_ABSOLUTE",
        description="Stop when this much render time is spent (0 = no limit), after at least one pass "
                    "or sample; Passes or Samples is then the maximum. Scene export is not counted")
    seed: IntProperty(
        name="Seed", default=0, min=0,
        description="Random seed: the same seed, settings and scene give the same image. Free")
    checkerboard: EnumProperty(
        name="Checkerboard", items=CHECKERBOARD_ITEMS, default="OFF",
        description="Render half the pixels per pass, alternating: about half the time per pass; "
                    "softer edges")

    # ---- Film and Performance ----------------------------------------------------------------------
    threads: IntProperty(
        name="Threads", default=0, min=0, max=1024,
        description="Render threads (0 = automatic: all cores, or Blender's fixed thread count). The image "
                    "does not depend on it")
    emission_samples: IntProperty(
        name="Emission Samples", default=4, min=0, max=64, soft_max=16,
        description="Extra camera rays per pixel and pass that only see lamps and emissive surfaces, "
                    "at the edges where they were seen. Smooth edges on visible lights; costs camera rays only")
    freeze_random: BoolProperty(
        name="Freeze Random", default=False,
        description="Use the same random numbers every pass, to compare settings without the noise "
                    "changing. Averaging passes then removes no noise")
    use_light_tree: BoolProperty(
        name="Light Tree", default=True,
        description="Reference mode: pick lights by their power, distance and orientation, as Cycles' "
                    "Light Tree. Off: by power alone, cheaper per sample, noisier with many lights")
    pixel_jitter: BoolProperty(
        name="Pixel Jitter", default=True,
        description="Move each pixel's ray within the pixel filter every pass: smooth edges when passes "
                    "are averaged. Off: jagged edges, slightly less noise from reuse")
    enable_textures: BoolProperty(
        name="Enable Textures", default=True,
        description="Render Image Texture nodes on Base Color, Roughness and Metallic. Off: those "
                    "inputs use the socket's own value. Costs texture memory and a lookup per "
                    "shaded point")
    use_roughness_override: BoolProperty(
        name="Roughness Override", default=False,
        description="Force the roughness of every Principled BSDF. Free; a quick way to see how "
                    "glossiness affects noise")
    roughness_override: FloatProperty(
        name="Roughness", default=0.5, min=0.0, max=1.0, subtype="FACTOR",
        description="Roughness used by Roughness Override")
    use_metalness_override: BoolProperty(
        name="Metalness Override", default=False,
        description="Force the metallic value of every Principled BSDF. Free")
    metalness_override: FloatProperty(
        name="Metalness", default=0.5, min=0.0, max=1.0, subtype="FACTOR",
        description="Metallic value used by Metalness Override")
    normal_map_scale: FloatProperty(
        name="Normal Map Scale", default=1.0, min=0.0, max=10.0, soft_max=2.0,
        description="Multiplies the Strength of tangent-space normal maps (F12). 0 turns them off "
                    "exactly (no tangents exported) and silences the Bump node's warning (Bump is not "
                    "supported)")
    # The compositor's Denoise node needs both passes; they are cheap, so they default on.
    use_denoising_passes: BoolProperty(
        name="Denoising Data", default=True,
        description="Store the Denoising Normal and Albedo passes for the compositor's Denoise node. "
                    "Cost: two buffer copies per render; enables edge-preserving denoising")

    # Denoise (Sampling > Denoise): F12 through the compositor, the viewport through OIDN directly.
    use_denoising: BoolProperty(
        name="Denoise", default=False, update=_update_denoising,
        description="Denoise F12 renders with Blender's OpenImageDenoise: adds a Denoise node to the "
                    "compositor tree, leaving the rest of it as it is. Off removes it again")
    use_viewport_denoising: BoolProperty(
        name="Viewport", default=False,
        description="Denoise the Rendered viewport with OpenImageDenoise after Start Pass passes. "
                    "Costs about one pass of time per viewport update")
    viewport_denoising_start_frame: IntProperty(
        name="Start Pass", default=1, min=1, max=1 << 16, soft_max=64,
        description="Viewport passes to accumulate before denoising starts (1, as Cycles). Later starts "
                    "show the noisy image first and denoise a cleaner one")

    viewport_navigation: EnumProperty(
        name="Navigation", items=VIEWPORT_NAVIGATION_ITEMS, default="FAST",
        description="Settings of the Rendered viewport's passes while the view moves. Fast: the Fast "
                    "preset without emission samples, about 3x cheaper; the scene's settings return when "
                    "the view stops")

    # ---- Debug ---------------------------------------------------------------------------------
    debug_view: EnumProperty(
        name="Debug View", items=DEBUG_VIEW_ITEMS, default="NONE",
        description="Show the last pass's samples or surface data in the Combined pass instead of the "
                    "image (ReSTIR, RIS, BRDF modes). Free")

    presampling: PointerProperty(type=RestirPresamplingSettings)
    initial: PointerProperty(type=RestirInitialSettings)
    temporal: PointerProperty(type=RestirTemporalSettings)
    spatial: PointerProperty(type=RestirSpatialSettings)
    shading: PointerProperty(type=RestirShadingSettings)

    @classmethod
    def register(cls):
        bpy.types.Scene.restir = PointerProperty(
            name="RESTIR Render Settings", description="RESTIR render settings", type=cls)

    @classmethod
    def unregister(cls):
        del bpy.types.Scene.restir


# Native struct name -> (PropertyGroup attribute on scene.restir, or "" for the top level).
NATIVE_GROUPS = {
    "FrameParams": "",
    "PresamplingParams": "presampling",
    "InitialSamplingParams": "initial",
    "TemporalResamplingParams": "temporal",
    "SpatialResamplingParams": "spatial",
    "ShadingParams": "shading",
}

classes = (RestirPresamplingSettings, RestirInitialSettings, RestirTemporalSettings, RestirSpatialSettings,
           RestirShadingSettings, RestirRenderSettings)


def property_names(group_cls):
    """Property names a settings class declares (annotations, in declaration order)."""
    return [n for n in getattr(group_cls, "__annotations__", {})]


def register():
    for c in classes:
        bpy.utils.register_class(c)


def unregister():
    for c in reversed(classes):
        bpy.utils.unregister_class(c)
