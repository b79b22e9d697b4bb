// ReSTIR DI parameters: one POD struct per pass, every field documented, defaults in one place
// (the default_*() functions, mirroring RTXDI's GetDefaultReSTIRDI*Params, whose values
// docs/rtxdi-notes.md lists). The Blender properties (restir_addon/properties.py) mirror these
// structs field for field; tests/addon/test_params_sync.py keeps them in sync.
#pragma once

#include <algorithm>
#include <cstdint>

#include "restir/core/sampling.h"

namespace restir {

enum class RenderMode : uint32_t {
    Reference = 0,  // brute-force NEE + BSDF MIS, accumulated (ground truth)
    BrdfOnly = 1,   // initial sampling with BSDF candidates only, no reuse
    Ris = 2,        // initial RIS (lights + BSDF), no reuse
    Restir = 3,     // initial RIS + the reuse selected by ResamplingMode
};

enum class ResamplingMode : uint32_t {
    None = 0,  // RIS only
    Temporal = 1,
    Spatial = 2,
    TemporalAndSpatial = 3,   // RTXDI default
    FusedSpatiotemporal = 4,  // one pass: temporal + spatial candidates from the previous frame
};

enum class BiasCorrection : uint32_t {
    Off = 0,        // 1/M normalisation: fast, biased (darkening/brightening at discontinuities)
    Basic = 1,      // MIS-like normalisation with target pdfs, assumes visibility: biased in shadows
    Pairwise = 2,   // spatial: pairwise MIS against the centre (O(k) targets), assumes visibility;
                    // temporal: Basic (two domains), as in RTXDI
    RayTraced = 3,  // Basic plus a visibility ray per reused domain: unbiased
};

enum class LocalLightSampling : uint32_t {
    Uniform = 0,     // uniform over the light list (RTXDI "Uniform")
    Power = 1,       // power-proportional, straight from the full light list (alias table)
    PowerTiles = 2,  // power-proportional, from pre-randomized light tiles (RTXDI "Power RIS")
    Cells = 3,       // from per-screen-block light distributions of the lights near the block's
                     // surfaces, mixed with power (after RTXDI's ReGIR: docs/light-cells.md)
};

enum class CheckerboardMode : uint32_t { Off = 0, Black = 1, White = 2 };

// Frame-level settings that are not per pass.
struct FrameParams {
    // Random seed; the image is a function of (scene, params, frame index).
    uint32_t seed = 0;
    // Worker threads, 0 = all cores. The image does not depend on it.
    int threads = 0;
    // Pixel filter width in pixels (Blender's filter_size) and type; used for per-frame jitter.
    float filter_width = 1.5f;
    FilterType filter_type = FilterType::BlackmanHarris;
    // Background gets alpha 0 and no world radiance.
    bool film_transparent = false;
    RenderMode mode = RenderMode::Restir;
    ResamplingMode resampling = ResamplingMode::TemporalAndSpatial;
    // Half of the pixels per frame (alternating field); the others reuse a neighbour. Saves
    // ~half the cost at the price of blur along edges.
    CheckerboardMode checkerboard = CheckerboardMode::Off;
    // Jitter the primary ray within the pixel filter every frame (anti-aliasing under
    // accumulation); off keeps the G-buffer fixed for a static view.
    bool pixel_jitter = true;
    // Extra primary rays per pixel and frame that only collect directly seen emission (lamps,
    // emissive surfaces, the world background): anti-aliases visible emitters without shading
    // more samples. Cost: that many camera rays per pixel. Needs pixel_jitter. Not in RTXDI.
    uint32_t emission_samples = 4;
    // The same random numbers every frame (the sample app's Freeze Random): for comparing settings
    // without the noise pattern changing between frames. Averaging frames then cuts no noise.
    bool freeze_random = false;
    // Reference mode: next-event estimation picks lights with the light tree (power, distance and
    // orientation bounds, as Cycles' Light Tree) instead of by power alone. Not in RTXDI.
    bool use_light_tree = true;
};

// Pre-randomized light tiles (docs/rtxdi-notes.md, Light tiles).
struct PresamplingParams {
    // How local-light candidates are drawn.
    // Default Cells (the SDK: Power RIS tiles): docs/settings.md, "Defaults that differ from RTXDI".
    LocalLightSampling local_light_sampling = LocalLightSampling::Cells;
    // Number of tiles redrawn every frame (power of two). More tiles = less correlation between
    // pixel blocks, more presampling work.
    uint32_t tile_count = 128;
    // Lights per tile (power of two). Each 16x16 pixel block reads one tile, which fits in L2.
    uint32_t tile_size = 1024;
    // Pixel block that shares one tile (the SDK uses 16, the talk 8). Larger = more coherent.
    uint32_t tile_block_size = 16;
    // Light cells (local_light_sampling = Cells; docs/light-cells.md). Side of the square pixel
    // block whose surfaces share one cell. Smaller: the cell fits each surface better; more cells.
    uint32_t cell_size = 16;
    // Fewest lights a cell's neighbourhood holds: it widens (by octree levels) until it has this
    // many. More: each cell sees farther; its distribution is flatter.
    uint32_t cell_min_lights = 256;
    // Most lights a cell weighs one by one (power x orientation / distance^2); a neighbourhood
    // that holds more is scanned with a stride and its strongest lights kept. Memory: 8 bytes per
    // light per cell (all cells together at most 32 MB: fewer lights per cell at high resolution).
    uint32_t cell_max_lights = 512;
    // Share of the local-light candidates drawn from the cell's table of its nearest lights.
    float cell_share = 0.3f;
    // Share drawn from the cell's far field (coarse voxels weighed by energy / distance^2): the
    // lights beyond the table keep a share that falls with distance. The rest (at least 5 %) come
    // from the power distribution, which reaches every light.
    float cell_far_share = 0.65f;
};

// Initial candidate generation (RTXDI_SampleLightsForSurface; docs/rtxdi-notes.md, Initial sampling).
struct InitialSamplingParams {
    // Candidates from local lights (emissive triangles, points, spots, areas). Cost: one light
    // evaluation each; more = better initial samples.
    uint32_t num_local_light_samples = 8;
    // Candidates from sun lights, uniform among suns (no BSDF MIS).
    uint32_t num_infinite_light_samples = 1;
    // Candidates from the world light (only when the world is not black).
    uint32_t num_environment_samples = 1;
    // BSDF-sampled candidates: one ray each, hitting emissive triangles or the world; MIS with
    // the light strategies. Helps glossy surfaces.
    uint32_t num_brdf_samples = 1;
    // BSDF rays stop where the BSDF pdf falls below this fraction (0 = never): limits ray length.
    float brdf_cutoff = 0.0001f;
    // Trace one shadow ray to the chosen sample and drop it if occluded (keeps M). +1 ray/pixel.
    bool enable_initial_visibility = true;
};

// Temporal reuse (docs/rtxdi-notes.md, Temporal resampling).
struct TemporalResamplingParams {
    // Relative view-depth difference above which the previous pixel is rejected.
    float depth_threshold = 0.1f;
    // Minimum dot product of current and previous normals.
    float normal_threshold = 0.5f;
    // History cap: previous M is clamped to max_history_length * M_current (max 16383).
    uint32_t max_history_length = 20;
    // Not in RTXDI: the history cap while frames are being averaged into one image (an F12 still,
    // a resting viewport: every frame after the first since reset_accumulation). Averaged frames
    // that share a long history are strongly correlated, so averaging them cuts little noise; a
    // short history keeps them nearly independent (measured on the many-light fair scene, 16
    // frames: relMSE 0.091 at 4 vs 0.114 at 20). 0 = max_history_length everywhere.
    uint32_t accumulation_history_length = 4;
    // Mirror permutation of the reprojected position in 4x4 groups: decorrelates for denoisers,
    // slight blur.
    bool enable_permutation_sampling = true;
    // Ray traced by default (the sample app's Medium; the SDK's default is Basic, which darkened
    // the many-light fair scene by 15 %: docs/settings.md, "Defaults that differ from RTXDI").
    BiasCorrection bias_correction = BiasCorrection::RayTraced;
    // Drop reservoirs whose weight exceeds (10/strength - 9) x the 8x8-group mean (biased,
    // removes "boiling" flashes).
    bool enable_boiling_filter = true;
    float boiling_filter_strength = 0.2f;
    // Not in RTXDI (0 = its behaviour): where lights moved or changed since the last frame, the
    // history's M is scaled by (1 - min(1, k * change / local lighting))^2, so a moving light
    // does not leave a trail of noise that grows with the history. Cost: two light evaluations
    // per changed light (at most 8) per pixel, only in frames where lights changed, and the
    // spatial disocclusion boost where the history gets short. Higher = history shortened
    // sooner near changing lights.
    float light_change_sensitivity = 12.f;
    // Not in RTXDI: the history cap near changed lights (x current M) that the sensitivity
    // lowers it to at most. Shorter = less compounding noise from moving lights, noisier lighting
    // from the other lights there.
    uint32_t changed_light_history_length = 3;
};

// Spatial reuse (docs/rtxdi-notes.md, Spatial resampling).
struct SpatialResamplingParams {
    // Neighbours per pixel (each one costs a target evaluation; Ray traced adds a ray each).
    uint32_t num_samples = 1;
    // Neighbours used where history is short (M < max_history_length): fills disocclusions.
    uint32_t num_disocclusion_boost_samples = 8;
    // Neighbourhood radius in pixels, for an image radius_reference_width wide.
    float sampling_radius = 32.f;
    // Not in RTXDI: the image width sampling_radius is meant for. A narrower image scales the
    // radius by width / this (never below k_min_scaled_radius), so neighbours stay about as far
    // away in the scene: at 240 px wide a 32 px radius spans 13 % of the image and reuses light
    // from unlike surfaces (Medium F12 relMSE on surfaces 1.2-1.3x that of 4 px, 8 seeds). 0 = the
    // radius as given at every width. Wider images keep the radius.
    float radius_reference_width = 1920.f;
    float depth_threshold = 0.1f;
    float normal_threshold = 0.5f;
    // Ray traced by default (SDK: Basic, which leaks light into shadows and darkens the image).
    BiasCorrection bias_correction = BiasCorrection::RayTraced;
    // Also reject neighbours whose material differs (roughness, albedo).
    bool enable_material_similarity_test = true;
    // Skip neighbours with M <= 2 (RTXDI_NAIVE_SAMPLING_M_THRESHOLD): they add little beyond
    // the pixel's own candidates. Deviation: off by default (SDK 3.0: on), because it also turns
    // spatial reuse off wherever history is short (first frames, disocclusions); and a skipped
    // neighbour leaves the MIS entirely (the SDK keeps it in piSum, which darkens).
    bool discount_naive_samples = false;
};

// Smallest radius the width scaling gives: below it the neighbours are mostly the pixel's own
// correlated surroundings.
constexpr float k_min_scaled_radius = 4.f;

// The neighbourhood radius used for an image `width` pixels wide (spatial and fused passes).
inline float effective_sampling_radius(const SpatialResamplingParams& p, uint32_t width) {
    const float r = p.sampling_radius;
    if (!(p.radius_reference_width > 0.f) || !(float(width) < p.radius_reference_width)) return r;
    return std::min(r, std::max(k_min_scaled_radius, r * float(width) / p.radius_reference_width));
}

// Final shading (docs/rtxdi-notes.md, Final shading and visibility reuse).
struct ShadingParams {
    // Trace a visibility ray for the shaded sample (off = unshadowed, for debugging).
    bool enable_final_visibility = true;
    // If the final ray finds the sample occluded, drop it from the reservoir (keeps M): less noise
    // at penumbrae, slight darkening bias.
    bool discard_invisible_samples = true;
    // Reuse the visibility stored with a sample inherited from earlier frames instead of tracing.
    // Off by default (SDK: on): a neighbour's stored visibility brightened shadows by ~4 % in the
    // many-light fair scene. Saves up to one ray per pixel.
    bool reuse_final_visibility = false;
    // Visibility reuse only if the sample moved less than this (pixels) ...
    float final_visibility_max_distance = 16.f;
    // ... and is at most this many frames old.
    uint32_t final_visibility_max_age = 4;
    // Decoupled shading: the visibility result shades the image but is not written back to the
    // reservoir that next frame reuses.
    bool decoupled_shading = false;
};

struct RestirParams {
    FrameParams frame;
    PresamplingParams presampling;
    InitialSamplingParams initial;
    TemporalResamplingParams temporal;
    SpatialResamplingParams spatial;
    ShadingParams shading;
};

// The single place where defaults live (the "Medium" preset): the SDK's defaults except where
// they broke the 2 % mean check (bias corrections, final-visibility reuse) and the settings RTXDI
// does not have (docs/settings.md, "Defaults that differ from RTXDI").
inline RestirParams default_restir_params() { return RestirParams{}; }

// Upper bound of presampling.tile_count x tile_size (light slots redrawn every frame).
constexpr uint64_t k_max_tile_slots = uint64_t(1) << 20;

// Clamps every field to a safe range (docs/robustness-notes.md, Bad input): counts, radii, history.
void sanitize_params(RestirParams& p);

}  // namespace restir
