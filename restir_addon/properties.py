# Render settings stored on the scene (bpy.types.Scene.restir).
#
# The ReSTIR groups mirror the native parameter structs of native/src/restir/restir/params.h field
# for field (same names, same defaults = the RTXDI SDK's, enum items with the C++ values as
# indices); tests/addon/test_params_sync.py keeps both sides in sync. Frame settings Blender already
# has are mapped instead of duplicated (MAPPED_FRAME_FIELDS); settings of the RTXDI sample app that
# have no meaning here are listed with the reason in docs/settings.md.
#
# Every tooltip says what the setting costs and what it buys. The panel order (ui.py) follows the
# RTXDI sample app: Render Mode and Sampling, Initial Sampling, Temporal, Spatial, Final Visibility
# and Shading, Rendering, Debug.
import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty

# Cycles' Integrator::MAX_SAMPLES; counters in the core are wide enough for it.
MAX_SAMPLES = 1 << 24

# Explicit indices = the C++ enum values, so saved .blend files survive reordering.
RENDER_MODE_ITEMS = (
    ("REFERENCE", "Reference",
     "Ground truth: light and BSDF sampling with MIS, accumulated sample by sample. Cost: the slowest to a "
     "clean image with many lights; buys an unbiased image to compare against", 0),
    ("BRDF", "BRDF Only",
     "BSDF-sampled candidates only, no reuse. Cost: one ray per candidate, very noisy; cannot find point "
     "lights or a sharp sun. Buys a baseline for comparisons", 1),
    ("RIS", "RIS (No Reuse)",
     "Resampled importance sampling of light and BSDF candidates per pixel, no reuse. Cost: as ReSTIR "
     "minus reuse; buys an unbiased, uncorrelated (but noisier) image", 2),
    ("RESTIR", "ReSTIR",
     "RIS plus temporal and/or spatial reservoir reuse. Buys far less noise for the same time; cost: "
     "correlated noise between frames and, without Ray Traced bias correction, some bias", 3),
)
RESAMPLING_ITEMS = (
    ("NONE", "None", "RIS only: no reuse cost, most noise", 0),
    ("TEMPORAL", "Temporal",
     "Reuse the previous frame's reservoirs through motion vectors: the biggest noise reduction for the "
     "least work; lags behind lighting changes", 1),
    ("SPATIAL", "Spatial",
     "Reuse neighbouring pixels' reservoirs: works from the first frame; costs a target evaluation per "
     "neighbour and blurs lighting detail", 2),
    ("TEMPORAL_SPATIAL", "Temporal + Spatial",
     "Both, temporal first (RTXDI default): spatial reuse dithers out temporal-only artefacts", 3),
    ("FUSED", "Fused Spatiotemporal",
     "One pass: the temporal candidate and spatial neighbours, all from the previous frame's reservoirs. "
     "Cheaper than Temporal + Spatial; every reused sample is a frame old (more lag and bias with motion)", 4),
)
CHECKERBOARD_ITEMS = (
    ("OFF", "Off", "Every pixel every frame", 0),
    ("BLACK", "Black",
     "Half the pixels per frame, alternating fields; the others reuse a neighbour. Buys about half the "
     "cost per frame; costs softer edges and a doubled temporal search radius", 1),
    ("WHITE", "White", "As Black with the other field first", 2),
)
LOCAL_SAMPLING_ITEMS = (
    ("UNIFORM", "Uniform",
     "Candidates uniform over the light list: no setup cost; poor when light powers differ a lot", 0),
    ("POWER", "Power (Full List)",
     "Power-proportional candidates from the whole list (alias table): better candidates; random memory "
     "access, slow with millions of lights", 1),
    ("POWER_TILES", "Power (Light Tiles)",
     "Power-proportional candidates from pre-randomized light tiles shared by pixel blocks (RTXDI \"Power "
     "RIS\"): cache-friendly, flat cost from thousands to millions of lights; costs a small "
     "presampling pass", 2),
)
BIAS_ITEMS = (
    ("OFF", "Off",
     "1/M normalisation: fastest; biased (darkening and brightening at geometry and shadow edges)", 0),
    ("BASIC", "Basic",
     "MIS-like normalisation with target pdfs, assuming visibility: a target evaluation per reused domain; "
     "little bias, slight darkening in shadows", 1),
    ("PAIRWISE", "Pairwise",
     "Spatial: pairwise MIS of each neighbour against the pixel (4 target evaluations per neighbour "
     "instead of Basic's all-pairs), assuming visibility like Basic; temporal: the same as Basic", 2),
    ("RAY_TRACED", "Ray Traced",
     "Basic plus one visibility ray per reused domain: unbiased; costs one extra ray per reuse", 3),
)
# Native rn.DebugView has the same names and values; NONE (-1) means normal shading.
DEBUG_VIEW_ITEMS = (
    ("NONE", "None", "Normal shading", -1),
    ("RESERVOIR_WEIGHT", "Reservoir Weight",
     "Target pdf x unbiased contribution weight of each pixel's reservoir (its one-sample estimate of the "
     "unshadowed light); isolated bright pixels are samples about to spread", 0),
    ("RESERVOIR_M", "Reservoir M",
     "Confidence M / Max History Length: dark = short history (disocclusions, rejected reuse)", 1),
    ("AGE", "Age", "Frames since the sample was created / 16", 2),
    ("VISIBILITY", "Visibility", "Stored visibility of each pixel's sample (white = visible)", 3),
    ("LIGHT_INDEX", "Light Index", "A random colour per selected light (black = no sample)", 4),
    ("ALBEDO", "Albedo", "Denoising albedo of the primary hit", 5),
    ("NORMAL", "Normal", "World-space shading normal, 0.5 + 0.5 x N", 6),
    ("MOTION_VECTORS", "Motion Vectors",
     "Screen motion to the previous frame: 0.5 + pixels / 32 in R and G", 7),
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
        name="Local Light Sampling", items=LOCAL_SAMPLING_ITEMS, default="POWER_TILES",
        description="How local-light candidates are drawn (RTXDI's local light mode; \"Use CDF Sampling\" in "
                    "the talk's panel)")
    tile_count: IntProperty(
        name="Tile Count", default=128, min=1, max=4096,
        description="Light tiles redrawn every frame (rounded down to a power of two). More tiles buy less "
                    "correlation between pixel blocks; presampling cost grows linearly with tiles x size")
    tile_size: IntProperty(
        name="Tile Size", default=1024, min=1, max=65536,
        description="Lights per tile (rounded down to a power of two). Larger buys more variety per pixel "
                    "block; costs presampling time and cache footprint")
    tile_block_size: IntProperty(
        name="Tile Block Size", default=16, min=1, max=256, subtype="PIXEL",
        description="Pixel block that shares one tile (SDK 16, talk 8). Larger buys more coherent memory "
                    "access; costs visible block-shaped correlation in the noise")


class RestirInitialSettings(bpy.types.PropertyGroup):
    num_local_light_samples: IntProperty(
        name="Local Light Samples", default=8, min=0, max=256, soft_max=32,
        description="Light candidates per pixel from emissive triangles, point, spot and area lights (the "
                    "talk's triangle and primitive samples). Cost: one light evaluation each; buys better "
                    "initial samples, the main lever against noise with many lights")
    num_infinite_light_samples: IntProperty(
        name="Infinite Light Samples", default=1, min=0, max=64, soft_max=32,
        description="Candidates from sun lights, uniform among suns. Cost: one light evaluation each (only "
                    "when the scene has a sun); buys less noise with several suns")
    num_environment_samples: IntProperty(
        name="Environment Samples", default=1, min=0, max=64, soft_max=32,
        description="Candidates from the world light (only when the world is not black). Cost: one light "
                    "evaluation each; buys less noise under sky light")
    num_brdf_samples: IntProperty(
        name="BRDF Samples", default=1, min=0, max=64, soft_max=8,
        description="BSDF-sampled candidates, MIS-weighted with the light candidates. Cost: one ray each; "
                    "buys clean highlights on glossy surfaces and near large emitters")
    brdf_cutoff: FloatProperty(
        name="BRDF Sample Cutoff", default=0.0001, min=0.0, max=0.5, precision=5,
        description="BSDF rays stop where the BSDF pdf falls below this fraction of its peak (0 = never). "
                    "Buys shorter, cheaper BSDF rays; costs a few useful far-away BSDF candidates")
    enable_initial_visibility: BoolProperty(
        name="Initial Visibility", default=True,
        description="Trace a shadow ray to the chosen candidate and drop it if occluded (keeps M). Cost: "
                    "+1 ray per pixel; buys much less noise in shadowed areas, since occluded samples are "
                    "not reused")


class RestirTemporalSettings(bpy.types.PropertyGroup):
    depth_threshold: FloatProperty(
        name="Depth Threshold", default=0.1, min=0.0, max=10.0,
        description="Reject the previous pixel when the relative view-depth difference exceeds this. "
                    "Lower buys fewer ghosting/leaking artefacts; costs more rejected history (noise)")
    normal_threshold: FloatProperty(
        name="Normal Threshold", default=0.5, min=-1.0, max=1.0,
        description="Reject the previous pixel when the dot product of the normals is below this. Higher "
                    "buys sharper lighting on curved surfaces; costs more rejected history (noise)")
    max_history_length: IntProperty(
        name="Max History Length", default=20, min=0, max=16383, soft_max=100,
        description="Cap of the previous frame's confidence M (x current M). Longer buys less noise; "
                    "costs slower reaction to lighting changes and more correlated noise. 0 disables "
                    "temporal reuse")
    enable_permutation_sampling: BoolProperty(
        name="Permutation Sampling", default=True,
        description="Mirror the reprojected position inside 4x4 groups each frame. Buys decorrelated noise "
                    "(better for denoisers and accumulation); costs slight blur")
    bias_correction: EnumProperty(
        name="Bias Correction", items=BIAS_ITEMS, default="BASIC",
        description="Normalisation of temporal reuse: Off is fastest and most biased, Ray Traced costs a "
                    "ray per pixel and is unbiased")
    enable_boiling_filter: BoolProperty(
        name="Boiling Filter", default=True,
        description="Remove reservoirs far brighter than their 8x8 neighbourhood. Buys no spreading "
                    "flashes (\"boiling\"); costs a little energy (biased) and a pass over the reservoirs")
    boiling_filter_strength: FloatProperty(
        name="Boiling Filter Strength", default=0.2, min=0.0, max=1.0,
        description="Threshold = (10 / strength - 9) x the group mean: 0.2 removes reservoirs above 41x "
                    "the mean, 1 anything above it. Higher buys fewer flashes; costs more bias")
    light_change_sensitivity: FloatProperty(
        name="Light Change Sensitivity", default=12.0, min=0.0, max=1000.0, soft_max=50.0,
        description="Not in RTXDI (0 = its behaviour). Where lights moved or changed since the last frame, "
                    "the history's confidence is lowered by how much the local lighting changed, so a "
                    "moving light leaves no trail of growing noise. Costs two light evaluations per "
                    "changed light (at most 8) per pixel, only in frames where lights changed, and the "
                    "spatial disocclusion boost where the history gets short; higher shortens the "
                    "history sooner near changing lights")
    changed_light_history_length: IntProperty(
        name="Changed Light History", default=3, min=0, max=16383, soft_max=20,
        description="Not in RTXDI. The history cap near changed lights (x current M) that Light Change "
                    "Sensitivity lowers it to at most. Shorter buys less compounding noise from moving "
                    "lights; costs noisier lighting from the other lights there")


class RestirSpatialSettings(bpy.types.PropertyGroup):
    num_samples: IntProperty(
        name="Spatial Samples", default=1, min=0, max=32, soft_max=8,
        description="Neighbours reused per pixel. Cost: a target evaluation each (Ray Traced: and a ray); "
                    "buys less noise, with diminishing returns past 2-3 when temporal reuse is on")
    num_disocclusion_boost_samples: IntProperty(
        name="Disocclusion Boost Samples", default=8, min=0, max=32,
        description="Neighbours used where the temporal history is short (M < Max History Length). Cost: "
                    "as Spatial Samples, only in disocclusions; buys faster clean-up behind moving objects "
                    "and in the first frames")
    sampling_radius: FloatProperty(
        name="Sampling Radius", default=32.0, min=0.0, max=4096.0, soft_max=64.0, subtype="PIXEL",
        description="Neighbourhood radius in pixels (0 disables spatial reuse). Larger buys less "
                    "correlated noise; costs cache locality and more rejected neighbours")
    depth_threshold: FloatProperty(
        name="Depth Threshold", default=0.1, min=0.0, max=10.0,
        description="Reject neighbours whose relative depth difference exceeds this. Lower buys less "
                    "light leaking across edges; costs more rejected neighbours")
    normal_threshold: FloatProperty(
        name="Normal Threshold", default=0.5, min=-1.0, max=1.0,
        description="Reject neighbours whose normals differ more (dot product below this). Higher buys "
                    "sharper lighting on curved surfaces; costs more rejected neighbours")
    bias_correction: EnumProperty(
        name="Bias Correction", items=BIAS_ITEMS, default="BASIC",
        description="Normalisation of spatial reuse: Off is fastest and most biased, Ray Traced costs a "
                    "ray per neighbour and is unbiased")
    enable_material_similarity_test: BoolProperty(
        name="Material Similarity Test", default=True,
        description="Also reject neighbours with a different roughness or albedo. Buys no lighting bleeding "
                    "across material boundaries; costs more rejected neighbours there")
    discount_naive_samples: BoolProperty(
        name="Discount Naive Samples", default=False,
        description="Skip neighbours whose reservoir holds 2 or fewer candidates (M <= 2). Buys a little less "
                    "work where history is long; costs spatial reuse wherever history is short (first "
                    "frames, disocclusions). Off by default (the SDK 3.0 turns it on)")


class RestirShadingSettings(bpy.types.PropertyGroup):
    enable_final_visibility: BoolProperty(
        name="Final Visibility", default=True,
        description="Trace the shadow ray of the shaded sample. Off saves ~1 ray per pixel but renders "
                    "unshadowed lighting (debugging only)")
    discard_invisible_samples: BoolProperty(
        name="Discard Invisible Samples", default=True,
        description="Drop samples found occluded by the final ray from the reservoir (keeping M). Buys less "
                    "noise near penumbrae; costs a slight darkening bias")
    reuse_final_visibility: BoolProperty(
        name="Reuse Final Visibility", default=True,
        description="Reuse the stored visibility of young, nearby samples instead of tracing. Buys ~60-70% "
                    "fewer final rays; costs slightly brighter shadow edges")
    final_visibility_max_distance: FloatProperty(
        name="Max Distance", default=16.0, min=0.0, max=127.0, subtype="PIXEL",
        description="Visibility reuse only for samples that moved less than this many pixels. Larger buys "
                    "more reuse (fewer rays); costs more shadow-edge error")
    final_visibility_max_age: IntProperty(
        name="Max Age", default=4, min=0, max=255, soft_max=16,
        description="Visibility reuse only for samples at most this many frames old. Larger buys more reuse "
                    "(fewer rays); costs slower reaction to moving occluders")
    decoupled_shading: BoolProperty(
        name="Decoupled Shading", default=False,
        description="The final visibility shades the image but is not written back to the reservoirs the "
                    "next frame reuses (talk: \"decouple reuse and shading\"). Buys fewer darkening "
                    "artefacts from approximate visibility; costs occluded samples lingering in reuse")


class RestirRenderSettings(bpy.types.PropertyGroup):
    # ---- Render Mode and Sampling --------------------------------------------------------------
    render_mode: EnumProperty(
        name="Mode", items=RENDER_MODE_ITEMS, default="RESTIR",
        description="Rendering algorithm: Reference for ground truth, ReSTIR for the least noise per "
                    "second (RTXDI's direct lighting mode)")
    resampling_mode: EnumProperty(
        name="Resampling", items=RESAMPLING_ITEMS, default="TEMPORAL_SPATIAL",
        description="Which reuse ReSTIR performs (the talk's Enable Temporal / Enable Spatial Resampling)")
    samples: IntProperty(
        name="Samples", default=64, min=1, max=MAX_SAMPLES, soft_max=4096,
        description="Reference mode: samples per pixel. Cost: linear; error falls as 1/sqrt(samples)")
    frames: IntProperty(
        name="Frames", default=16, min=1, max=65536, soft_max=1024,
        description="ReSTIR/RIS/BRDF modes: frames averaged into one final image (F12, and each frame of an "
                    "animation; the sample app's Accumulation). Cost: linear; error falls roughly as "
                    "1/sqrt(frames), slower with long temporal history (correlated frames)")
    warmup_frames: IntProperty(
        name="Warm-up Frames", default=4, min=0, max=1024,
        description="Frames rendered and discarded before the first averaged frame of a render (or of an "
                    "animation chunk, since farms split frame ranges). Cost: one frame each; buys temporal "
                    "history, so the first averaged frames are not the noisiest")
    seed: IntProperty(
        name="Seed", default=0, min=0,
        description="Random seed; the same seed, settings and scene give the same image. Free")
    checkerboard: EnumProperty(
        name="Checkerboard", items=CHECKERBOARD_ITEMS, default="OFF",
        description="Render half the pixels per frame (about half the cost, softer edges)")

    # ---- Rendering -----------------------------------------------------------------------------
    threads: IntProperty(
        name="Threads", default=0, min=0, max=1024,
        description="Render threads (0 = automatic: all cores, or Blender's fixed thread count). The image "
                    "does not depend on it")
    pixel_jitter: BoolProperty(
        name="Pixel Jitter", default=True,
        description="Move the primary ray within the pixel filter every frame. Buys anti-aliasing when "
                    "frames are averaged; off keeps the G-buffer fixed (aliased edges, slightly less noise "
                    "from temporal reuse)")
    enable_textures: BoolProperty(
        name="Enable Textures", default=True,
        description="Off: texture-driven material inputs use the socket's own value without a warning (the "
                    "sample app's untextured look). On: the same values (image textures are not supported "
                    "yet) with a warning per material. Free")
    use_roughness_override: BoolProperty(
        name="Roughness Override", default=False,
        description="Force the roughness of every Principled BSDF (applied at export). Free; buys a quick "
                    "way to see how glossiness affects noise")
    roughness_override: FloatProperty(
        name="Roughness", default=0.5, min=0.0, max=1.0, subtype="FACTOR",
        description="Roughness used by Roughness Override")
    use_metalness_override: BoolProperty(
        name="Metalness Override", default=False,
        description="Force the metallic value of every Principled BSDF (applied at export). Free")
    metalness_override: FloatProperty(
        name="Metalness", default=0.5, min=0.0, max=1.0, subtype="FACTOR",
        description="Metallic value used by Metalness Override")
    normal_map_scale: FloatProperty(
        name="Normal Map Scale", default=1.0, min=0.0, max=10.0, soft_max=2.0,
        description="Strength multiplier for normal and bump maps. Normal maps are not supported yet (they "
                    "render flat, with a warning); 0 declares them off, which is then exact and not warned")
    # The compositor's Denoise node needs both passes; they are cheap, so they default on.
    use_denoising_passes: BoolProperty(
        name="Denoising Data", default=True,
        description="Store the Denoising Normal and Denoising Albedo passes (inputs for the compositor's "
                    "Denoise node). Cost: two buffer copies per render; buys edge-preserving denoising")

    # ---- Debug ---------------------------------------------------------------------------------
    debug_view: EnumProperty(
        name="Debug View", items=DEBUG_VIEW_ITEMS, default="NONE",
        description="ReSTIR/RIS/BRDF modes: write a view of the last frame's reservoirs or G-buffer into the "
                    "Combined pass instead of the image. Free (one read-back)")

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
