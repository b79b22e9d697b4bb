# Render settings stored on the scene (bpy.types.Scene.restir).
#
# The ReSTIR groups mirror the native parameter structs of native/src/restir/restir/params.h field
# for field (same names, same defaults = the RTXDI SDK's, enum items with the C++ values as
# indices); tests/addon/test_params_sync.py keeps both sides in sync. Frame settings Blender already
# has are mapped instead of duplicated (MAPPED_FRAME_FIELDS, docs/settings.md).
import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty

# Cycles' Integrator::MAX_SAMPLES; counters in the core are wide enough for it.
MAX_SAMPLES = 1 << 24

# Explicit indices = the C++ enum values, so saved .blend files survive reordering.
RENDER_MODE_ITEMS = (
    ("REFERENCE", "Reference",
     "Ground truth: light and BSDF sampling with MIS, accumulated sample by sample. Slowest to a clean "
     "image with many lights, unbiased", 0),
    ("BRDF", "BRDF Only",
     "BSDF-sampled candidates only, no reuse: cheap, very noisy, cannot find point lights or a sharp sun", 1),
    ("RIS", "RIS (No Reuse)",
     "Resampled importance sampling of light and BSDF candidates per pixel, no reuse: unbiased, noisy", 2),
    ("RESTIR", "ReSTIR",
     "RIS plus temporal and/or spatial reservoir reuse: far less noise for the same time", 3),
)
RESAMPLING_ITEMS = (
    ("NONE", "None", "RIS only", 0),
    ("TEMPORAL", "Temporal", "Reuse the previous frame's reservoirs through motion vectors", 1),
    ("SPATIAL", "Spatial", "Reuse neighbouring pixels' reservoirs", 2),
    ("TEMPORAL_SPATIAL", "Temporal + Spatial", "Both (RTXDI default)", 3),
)
CHECKERBOARD_ITEMS = (
    ("OFF", "Off", "Every pixel every frame", 0),
    ("BLACK", "Black", "Half the pixels per frame, alternating fields: about half the cost, softer edges", 1),
    ("WHITE", "White", "As Black with the other field first", 2),
)
LOCAL_SAMPLING_ITEMS = (
    ("UNIFORM", "Uniform", "Candidates uniform over the light list: no setup cost, poor with uneven powers", 0),
    ("POWER", "Power (Full List)",
     "Power-proportional candidates from the whole list: random memory access, slow with millions of lights", 1),
    ("POWER_TILES", "Power (Light Tiles)",
     "Power-proportional candidates from pre-randomized light tiles shared by pixel blocks: cache-friendly, "
     "flat cost from thousands to millions of lights", 2),
)
BIAS_ITEMS = (
    ("OFF", "Off", "1/M normalisation: fastest, biased (darkening and brightening at discontinuities)", 0),
    ("BASIC", "Basic", "MIS-like normalisation assuming visibility: less bias, slight darkening in shadows", 1),
    ("RAY_TRACED", "Ray Traced", "Basic plus one visibility ray per reused domain: unbiased, more rays", 3),
)

# FrameParams fields that are Blender settings, not RESTIR properties.
MAPPED_FRAME_FIELDS = {
    "filter_width": "scene.render.filter_size",
    "film_transparent": "scene.render.film_transparent",
    "threads": "scene.restir.threads, or scene.render.threads when Threads is Fixed",
    "mode": "scene.restir.render_mode",
    "resampling": "scene.restir.resampling_mode",
}


class RestirPresamplingSettings(bpy.types.PropertyGroup):
    local_light_sampling: EnumProperty(
        name="Local Light Sampling", items=LOCAL_SAMPLING_ITEMS, default="POWER_TILES",
        description="How local-light candidates are drawn")
    tile_count: IntProperty(
        name="Tile Count", default=128, min=1, max=4096,
        description="Light tiles redrawn every frame (rounded down to a power of two). More tiles: less "
                    "correlation between pixel blocks; cost: presampling grows linearly")
    tile_size: IntProperty(
        name="Tile Size", default=1024, min=1, max=65536,
        description="Lights per tile (power of two). Larger: more variety per block; cost: cache footprint")
    tile_block_size: IntProperty(
        name="Tile Block Size", default=16, min=1, max=256,
        description="Pixel block that shares one tile (SDK 16, talk 8). Larger: more coherent memory access, "
                    "more visible block correlation")


class RestirInitialSettings(bpy.types.PropertyGroup):
    num_local_light_samples: IntProperty(
        name="Local Light Samples", default=8, min=0, max=256, soft_max=32,
        description="Light candidates per pixel from emissive triangles, points, spots and areas. Cost: one "
                    "light evaluation each; buys better initial samples")
    num_infinite_light_samples: IntProperty(
        name="Infinite Light Samples", default=1, min=0, max=64, soft_max=32,
        description="Candidates from sun lights (only when the scene has one)")
    num_environment_samples: IntProperty(
        name="Environment Samples", default=1, min=0, max=64, soft_max=32,
        description="Candidates from the world light (only when the world is not black)")
    num_brdf_samples: IntProperty(
        name="BRDF Samples", default=1, min=0, max=64, soft_max=8,
        description="BSDF-sampled candidates: one ray each; helps glossy surfaces and large emitters")
    brdf_cutoff: FloatProperty(
        name="BRDF Sample Cutoff", default=0.0001, min=0.0, max=0.5, precision=5,
        description="BSDF rays ignore lights beyond the distance where the BSDF pdf falls below this "
                    "fraction (0 = unlimited). Shorter rays; slightly fewer useful BSDF candidates")
    enable_initial_visibility: BoolProperty(
        name="Initial Visibility", default=True,
        description="Trace a shadow ray to the chosen candidate and drop it if occluded: +1 ray per pixel, "
                    "much less noise in shadowed areas")


class RestirTemporalSettings(bpy.types.PropertyGroup):
    depth_threshold: FloatProperty(
        name="Depth Threshold", default=0.1, min=0.0, max=10.0,
        description="Reject the previous pixel when the relative view-depth difference exceeds this")
    normal_threshold: FloatProperty(
        name="Normal Threshold", default=0.5, min=-1.0, max=1.0,
        description="Reject the previous pixel when the dot product of the normals is below this")
    max_history_length: IntProperty(
        name="Max History Length", default=20, min=0, max=16383, soft_max=100,
        description="Cap of the previous frame's confidence M (x current M). Longer: less noise, slower "
                    "reaction to lighting changes. 0 disables temporal reuse")
    enable_permutation_sampling: BoolProperty(
        name="Permutation Sampling", default=True,
        description="Mirror the reprojected position inside 4x4 groups each frame: decorrelates noise for "
                    "denoisers at the price of slight blur")
    bias_correction: EnumProperty(
        name="Bias Correction", items=BIAS_ITEMS, default="BASIC",
        description="Normalisation of temporal reuse")
    enable_boiling_filter: BoolProperty(
        name="Boiling Filter", default=True,
        description="Remove reservoirs far brighter than their 8x8 neighbourhood: suppresses spreading "
                    "flashes, slightly biased")
    boiling_filter_strength: FloatProperty(
        name="Boiling Filter Strength", default=0.2, min=0.0, max=1.0,
        description="0 = off, 1 = removes anything above the block mean")


class RestirSpatialSettings(bpy.types.PropertyGroup):
    num_samples: IntProperty(
        name="Spatial Samples", default=1, min=0, max=32,
        description="Neighbours reused per pixel; each costs a target evaluation (Ray Traced: and a ray)")
    num_disocclusion_boost_samples: IntProperty(
        name="Disocclusion Boost Samples", default=8, min=0, max=32,
        description="Neighbours used where the temporal history is short: fills disocclusions faster")
    sampling_radius: FloatProperty(
        name="Sampling Radius", default=32.0, min=0.0, max=4096.0, soft_max=64.0, subtype="PIXEL",
        description="Neighbourhood radius in pixels (0 disables spatial reuse)")
    depth_threshold: FloatProperty(
        name="Depth Threshold", default=0.1, min=0.0, max=10.0,
        description="Reject neighbours whose relative depth difference exceeds this")
    normal_threshold: FloatProperty(
        name="Normal Threshold", default=0.5, min=-1.0, max=1.0,
        description="Reject neighbours whose normal differs more (dot product below this)")
    bias_correction: EnumProperty(
        name="Bias Correction", items=BIAS_ITEMS, default="BASIC",
        description="Normalisation of spatial reuse")
    enable_material_similarity_test: BoolProperty(
        name="Material Similarity Test", default=True,
        description="Also reject neighbours with a different roughness or albedo: less blur across materials")


class RestirShadingSettings(bpy.types.PropertyGroup):
    enable_final_visibility: BoolProperty(
        name="Final Visibility", default=True,
        description="Trace the shadow ray of the shaded sample (off: unshadowed lighting, for debugging)")
    discard_invisible_samples: BoolProperty(
        name="Discard Invisible Samples", default=True,
        description="Drop samples found occluded from the reservoir (keeping M): less noise near "
                    "penumbrae, slight darkening bias")
    reuse_final_visibility: BoolProperty(
        name="Reuse Final Visibility", default=True,
        description="Reuse the stored visibility of young, nearby samples instead of tracing: ~60-70% fewer "
                    "final rays, slightly brighter shadow edges")
    final_visibility_max_distance: FloatProperty(
        name="Max Distance", default=16.0, min=0.0, max=127.0, subtype="PIXEL",
        description="Visibility reuse only for samples that moved less than this many pixels")
    final_visibility_max_age: IntProperty(
        name="Max Age", default=4, min=0, max=255,
        description="Visibility reuse only for samples at most this many frames old")
    decoupled_shading: BoolProperty(
        name="Decoupled Shading", default=False,
        description="The final visibility shades the image but is not written back to the reservoirs that "
                    "the next frame reuses")


class RestirRenderSettings(bpy.types.PropertyGroup):
    render_mode: EnumProperty(
        name="Mode", description="Rendering algorithm", items=RENDER_MODE_ITEMS, default="RESTIR")
    resampling_mode: EnumProperty(
        name="Resampling", description="Which reuse ReSTIR performs", items=RESAMPLING_ITEMS,
        default="TEMPORAL_SPATIAL")
    samples: IntProperty(
        name="Samples", default=64, min=1, max=MAX_SAMPLES, soft_max=4096,
        description="Reference mode: samples per pixel for final renders")
    frames: IntProperty(
        name="Frames", default=16, min=1, max=65536, soft_max=1024,
        description="ReSTIR/RIS/BRDF modes: frames averaged into one final image (F12, and each frame of "
                    "an animation). Cost: linear; error falls roughly as 1/frames")
    warmup_frames: IntProperty(
        name="Warm-up Frames", default=4, min=0, max=1024,
        description="Frames rendered and discarded before the first output frame of a render (or of an "
                    "animation chunk, since farms split frame ranges), to build temporal history")
    seed: IntProperty(
        name="Seed", default=0, min=0,
        description="Random seed; the same seed and scene give the same image")
    threads: IntProperty(
        name="Threads", default=0, min=0, max=1024,
        description="Render threads (0 = automatic: all cores, or Blender's fixed thread count)")
    checkerboard: EnumProperty(
        name="Checkerboard", items=CHECKERBOARD_ITEMS, default="OFF",
        description="Render half the pixels per frame")
    pixel_jitter: BoolProperty(
        name="Pixel Jitter", default=True,
        description="Move the primary ray within the pixel filter every frame: anti-aliasing when frames "
                    "are averaged")
    # The compositor's Denoise node needs both passes; they are cheap, so they default on.
    use_denoising_passes: BoolProperty(
        name="Denoising Data", default=True,
        description="Store the Denoising Normal and Denoising Albedo passes "
                    "(inputs for the compositor's Denoise node)")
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


def register():
    for c in classes:
        bpy.utils.register_class(c)


def unregister():
    for c in reversed(classes):
        bpy.utils.unregister_class(c)
