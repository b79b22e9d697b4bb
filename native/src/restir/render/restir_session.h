// ReSTIR DI render session: renders frame after frame and keeps its reservoirs, G-buffers and
// light tiles between frames. One object serves the viewport, animation renders (frame N reuses
// frame N-1 through motion vectors) and F12 accumulation of K frames.
//
// Pipeline per frame (RTXDI's pass order, docs/rtxdi-notes.md): presample light tiles -> primary
// G-buffer with motion vectors -> initial sampling -> temporal resampling (+ boiling filter) ->
// spatial resampling -> final shading (visibility, reuse, discard) -> write-back for the next
// frame. Passes run over 16x16 pixel blocks on all cores; every random number is a function of
// (seed, pixel or block, frame, pass), so images do not depend on the thread count.
//
// Deviations from the SDK, each on purpose (docs/rtxdi-notes.md, SDK quirks and our deviations):
// 1. BSDF-hit MIS uses the pdf of the local strategy actually in use (uniform / power / tiles),
//    not always the power pdf, so the MIS weights sum to one in every mode.
// 2. Every light that a BSDF ray can hit (triangles, rect/disk/sphere shapes, the world, suns
//    with an angle) takes part in BSDF MIS; delta lights only through light sampling.
// 3. Disk lights use one area (pi r^2) for power, sampling and radiance (the SDK mixes 2 pi r^2).
// 4. Neighbours rejected by the similarity tests never enter the MIS denominator; discarded or
//    translated-away samples keep their M only where the SDK's "keep M" rule demands it.
// 5. Reservoir weight sums are streamed in double precision (restir/reservoir.h).
// 6. Temporal reuse lowers the history's M near lights that changed since the last frame
//    (temporal.light_change_sensitivity, changed_light_history_length; pass_temporal), and a
//    changed light's stored visibility is never reused. RTXDI keeps full confidence, and the
//    error of a moving-light animation then grows frame after frame (tests/restir/
//    test_moving_lights.py). The fused pass applies it to every previous-frame domain.
// 7. Pairwise spatial MIS keeps the output M = sum of the M used (RTXDI scales it by MFactor,
//    which biased temporal + spatial reuse by +0.9 % in our test).
// 8. discount_naive_samples defaults to off and removes the skipped neighbour from the MIS
//    (the SDK 3.0 turns it on and keeps it in piSum, which darkens).
// 9. Emissive triangles large for their distance (longest edge > distance to their plane) are
//    sampled uniformly in solid angle (Cycles' rule; RTXDI always samples by area): the light's
//    uv maps through the receiver's own spherical triangle, which uv-domain reuse allows
//    (scene/light.h). Measured: a 3 x 3 m emissive panel 0.6 m over a floor, relMSE of the F12
//    defaults 0.0045 -> 0.0019, Reference at 16 spp 0.054 -> 0.014.
// 10. The target is the channel mean of the contribution divided by the surface's albedo (a channel
//    below 5 % of the strongest held there), and light power is the channel mean (Cycles' light
//    tree rule), where RTXDI takes luminance: luminance samples a blue light on a red wall about
//    1/100 as often as the wall's blue channel needs. Emissive Cornell box, Medium F12: surface
//    relMSE 0.478 -> 0.120; other benchmark scenes equal or better.
// 11. Pixel jitter is stratified over frames: each pixel's filter positions follow its own rotated
//    R2 sequence (jitter_point, render/gbuffer.cpp) where the SDK's sample app draws an independent
//    random offset per frame; extra emission samples are gated by neighbours' lamp keys only
//    (where one saw a lamp and another no lamp or another emission: edges, not insides).
//    Medium F12, 8 seeds: surface relMSE park 0.077 -> 0.070, night fair 0.156 -> 0.133.
// 12. The spatial radius scales with the image width below spatial.radius_reference_width (1920),
//    never below 4 px (effective_sampling_radius, restir/params.h): the SDK's 32 px spans 13 % of a
//    240 px wide image. Medium F12 at 240x135, 8 seeds: surface relMSE park 0.075 -> 0.056.
// Pipeline variants: RTXDI's fused spatiotemporal pass (pass_fused) replaces temporal + spatial
// when ResamplingMode::FusedSpatiotemporal is selected.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <unordered_map>
#include <vector>

#include "restir/core/rng.h"
#include "restir/core/sampling.h"
#include "restir/render/light_cells.h"
#include "restir/render/ray_floor.h"
#include "restir/render/reference.h"
#include "restir/restir/params.h"
#include "restir/restir/reservoir.h"
#include "restir/scene/scene.h"

namespace restir {

// The per-frame counters, listed once: FrameStats declares them, the frame sums the workers'
// counts through them (add_counters) and the binding names them for Python.
//   X(name, comment)
#define RESTIR_FRAME_COUNTERS(X)                                                       \
    X(camera_rays, "")                                                                 \
    X(initial_visibility_rays, "")                                                     \
    X(brdf_rays, "")                                                                   \
    X(temporal_bias_rays, "")                                                          \
    X(spatial_bias_rays, "")                                                           \
    X(final_visibility_rays, "")                                                       \
    X(visibility_reused, "")                                                           \
    X(light_candidates, "")                                                            \
    X(temporal_reused, "pixels that found a valid previous sample")                    \
    X(disoccluded, "pixels with a surface but no usable history")                      \
    X(reservoirs_invalidated, "previous samples whose light disappeared")              \
    X(reservoirs_boiled, "")                                                           \
    X(history_reduced, "pixels whose history confidence was lowered (changed lights)") \
    X(spatial_neighbors, "accepted neighbours")                                        \
    X(nonfinite, "")
// The per-frame timings (ms), likewise.
#define RESTIR_FRAME_TIMINGS(X) \
    X(ms_tables)                \
    X(ms_light_changes)         \
    X(ms_presample)             \
    X(ms_gbuffer)               \
    X(ms_initial)               \
    X(ms_temporal)              \
    X(ms_spatial)               \
    X(ms_shading)               \
    X(ms_total)

// Per-frame counters and timings, returned to Python with every frame.
struct FrameStats {
    uint64_t frame_index = 0;
#define RESTIR_DECLARE_COUNTER(name, comment) uint64_t name = 0;
    RESTIR_FRAME_COUNTERS(RESTIR_DECLARE_COUNTER)
#undef RESTIR_DECLARE_COUNTER
    uint64_t invalid_rays = 0;  // rays rejected before Embree (from the accel, not summed per worker)
    bool cancelled = false;
#define RESTIR_DECLARE_TIMING(name) double name = 0;
    RESTIR_FRAME_TIMINGS(RESTIR_DECLARE_TIMING)
#undef RESTIR_DECLARE_TIMING
    // Adds o's counters (not its timings, index or flags) to this one's.
    void add_counters(const FrameStats& o) {
#define RESTIR_ADD_COUNTER(name, comment) name += o.name;
        RESTIR_FRAME_COUNTERS(RESTIR_ADD_COUNTER)
#undef RESTIR_ADD_COUNTER
    }
};

enum class DebugView : uint32_t {
    ReservoirWeight = 0,
    ReservoirM = 1,
    Age = 2,
    Visibility = 3,
    LightIndex = 4,
    Albedo = 5,
    Normal = 6,
    MotionVectors = 7,
    Depth = 8,
};

class RestirSession {
  public:
    RestirSession(uint32_t width, uint32_t height, const RestirParams& params);
    ~RestirSession();

    void set_params(const RestirParams& params);
    const RestirParams& params() const { return m_params; }
    // The scene for the next frame, and its camera if it has one (a scene without a camera
    // keeps the session's). Reservoirs survive: lights are matched to the previous scene by
    // identity keys; instances by key for motion vectors.
    void set_scene(std::shared_ptr<const Scene> scene);
    // The camera for the next frame, without a new Scene (viewport navigation). Temporal
    // history survives: the previous frame's camera reprojects it. Throws as validate_camera().
    // Renders one frame with its Embree queries recorded, replays them `repetitions` times alone
    // and renders `repetitions` more frames (the ray floor, ray_floor.h). Advances the session.
    RayFloor measure_ray_floor(uint32_t repetitions);
    void set_camera(const Camera& camera);
    FrameStats render_frame();
    void reset_history();       // forget temporal history (next frame starts fresh)
    void reset_accumulation();  // restart the running mean
    // Thread-safe: makes the render_frame() running on another thread (or, if none runs, the
    // next one) return early. The partial frame is dropped (not accumulated) and temporal history
    // restarts; the frame that returns cancelled consumes the request.
    void cancel() { m_cancel.store(true); }
    // True while render_frame() runs. Every other member except cancel() and the getters throws
    // std::logic_error then (render_frame releases the GIL: a set_scene from another Python
    // thread would otherwise free the scene in use).
    bool busy() const { return m_busy.load(); }

    // Bytes the per-pixel buffers take (checked against the available memory before allocating).
    static uint64_t bytes_per_pixel();

    uint32_t width() const { return m_width; }
    uint32_t height() const { return m_height; }
    uint64_t frame_index() const { return m_frame; }
    uint32_t accumulated_frames() const { return m_accum_count; }

    // Outputs (float32, rows bottom-first).
    void read_frame(float* rgba) const;        // last frame only
    void read_accumulated(float* rgba) const;  // running mean since the last reset
    void read_depth(float* z) const;
    void read_normal(float* xyz) const;
    void read_albedo(float* rgb) const;
    void read_motion(float* xy) const;  // previous-frame film position minus current (px)
    // Light passes (film.h LightPass), accumulated like read_accumulated. Off by default: turning
    // them on allocates 160 B per pixel and restarts the running mean; set before rendering.
    // Throws std::length_error when the buffers do not fit in the available memory.
    void enable_light_passes(bool on);
    bool light_passes_enabled() const { return m_pass_film.enabled(); }
    void read_light_pass(LightPass pass, float* rgb) const;
    // Light groups (Cycles' "Combined_<group>" passes): lights, emissive objects and the world
    // of group g < count (LightDesc::group, Instance::group, Scene::set_world_group) add their
    // share of Combined to group g: the emission seen directly, and the final sample's reflected
    // light to its light's group. One sample, one group, so the split is exact and unbiased
    // (docs/passes.md). 0 turns them off; any change restarts the running mean. Reference mode
    // splits its light and BSDF samples the same way. Throws std::length_error when they do not fit.
    void enable_light_groups(uint32_t count);
    uint32_t light_groups() const { return m_num_groups; }
    void read_light_group(uint32_t group, float* rgb) const;
    void read_debug(DebugView view, float* rgba) const;
    // Reservoir inspection for tests: light, uv, W, target pdf, M, age per pixel.
    const std::vector<Reservoir>& reservoirs() const { return m_res_prev; }

  private:
    struct GPixel;
    struct Counters;
    struct LightKeyMap;
    class Bridge;  // the resampling steps' view of the scene (restir/resampling.h)

    FrameStats render_frame_impl();
    // The history cap of this frame: accumulation_history_length while averaging frames.
    uint32_t history_cap() const;
    // Frame index of the random streams: constant under frame.freeze_random.
    uint64_t rng_frame() const { return m_params.frame.freeze_random ? 0 : m_frame; }
    // Pixel-filter position of primary sample `s` of this frame (0: the shaded one, 1..: the
    // extra emission samples) at pixel `pix`, from the pixel's own rotated R2 sequences
    // (core/sampling.h): stratified across the frames an image averages, and the emission
    // samples also within a frame.
    Vec2 jitter_point(uint64_t pix, uint32_t s, uint32_t n_emission) const;
    void ensure_scene_tables();
    void presample_tiles(Counters& c);
    // ReGIR light cells (light_cells.cpp): per-light bounds and the Morton order of the local
    // lights (per scene), then every screen block's cell (per frame, after the G-buffer).
    void ensure_cell_lights();
    void build_light_cells();
    void pass_gbuffer(Counters* c);
    void pass_reference(Counters* c);
    void pass_initial(Counters* c);
    void pass_temporal(Counters* c);
    void pass_spatial(Counters* c);
    void pass_fused(Counters* c);
    bool find_history(uint32_t x, uint32_t y, const GPixel& g, Rng& rng, uint32_t frame_random, int& qx, int& qy) const;
    Reservoir load_history(uint64_t q, int x, int y, FrameStats& st, int64_t& prev_light_before) const;
    // Sum and count of this frame's unshadowed initial estimates over a 16x16 block (the local
    // lighting level the history confidence compares light changes with).
    struct BlockZ {
        double sum = 0.0;
        uint32_t n = 0;
        double without(double own) const;
    };
    BlockZ block_initial_z(uint32_t x0, uint32_t y0, uint32_t x1, uint32_t y1) const;
    double pixel_initial_z(uint64_t pix) const;
    // keep^2 factor for the history's M at a surface (1 when no light changed; used by history_m).
    double history_keep(const Bsdf& bsdf, const LightSampleContext& ctx, const Bsdf& pbsdf,
                        const LightSampleContext& pctx, double block_z) const;
    void boil_block(std::vector<Reservoir>& res, uint32_t x0, uint32_t y0, uint32_t x1, uint32_t y1,
                    FrameStats& st) const;
    void pass_shading(Counters* c);
    int64_t translate_light(uint32_t index, bool prev_to_cur) const;
    void update_light_changes();

    uint32_t m_width, m_height;
    RestirParams m_params;
    std::shared_ptr<const Scene> m_scene, m_prev_scene;
    uint64_t m_frame = 0;
    bool m_history_valid = false;
    FilterSampler m_filter;

    // G-buffers: current and previous frame.
    std::vector<GPixel> m_g, m_g_prev;
    std::vector<Vec3> m_emission, m_albedo, m_normal_pass;
    // What the pixel's sample saw directly, this and the previous frame: k_no_lamp, or a key of the
    // emission of a lamp or emissive surface (not the world), k_lamp_unknown before the first
    // frame. Picks the pixels that get frame.emission_samples (gbuffer.cpp).
    std::vector<uint32_t> m_lamp_seen, m_lamp_seen_prev;
    std::vector<float> m_alpha, m_depth;
    std::vector<Vec2> m_motion;       // previous film position of this pixel's surface
    std::vector<float> m_prev_depth;  // expected previous view depth
    // Reservoirs: initial/temporal output, spatial output, and the shaded result kept for the
    // next frame.
    std::vector<Reservoir> m_res_a, m_res_b, m_res_prev, m_res_next;
    std::vector<uint8_t> m_from_history;  // debug: pixel reused temporal history this frame
    // Lights that are new or emit differently than in the previous frame (moved, re-powered):
    // (current index, previous index or -1). Drives the history confidence (pass_temporal).
    std::vector<std::pair<uint32_t, int64_t>> m_changed_lights;
    std::vector<uint8_t> m_light_changed;                // per current light: 1 = in m_changed_lights
    const Scene* m_changes_for[2] = {nullptr, nullptr};  // (previous, current) scene of the list
    // Light sampling structures, rebuilt when the scene changes.
    std::vector<uint32_t> m_local_lights, m_suns;
    int64_t m_world_light = -1;
    DiscreteDistribution m_local_distribution;
    std::vector<float> m_local_pmf;        // indexed by global light index (0 for non-local)
    std::vector<uint8_t> m_brdf_hittable;  // indexed by global light index
    // Powers the table was built from (kept when a new scene has the same local lights and
    // powers).
    std::vector<double> m_local_power;
    std::vector<uint32_t> m_tile_light;
    std::vector<float> m_tile_inv_pmf;
    std::vector<LightDesc> m_tile_copy;
    // Light cells (light_cells.h), their lights set per scene, their cells per frame.
    LightCells m_light_cells;
    const Scene* m_cell_lights_for = nullptr;
    // Probability that a local-light candidate drawn for `cell` (cell share + power share) is `light`.
    CellShares cell_shares(const LightCells::Cell& cell) const;
    double cell_light_pmf(const LightCells::Cell& cell, uint32_t light) const;
    std::unique_ptr<LightKeyMap> m_keys, m_prev_keys;
    const Scene* m_tables_for = nullptr;
    LocalLightSampling m_tables_mode = LocalLightSampling::PowerTiles;
    // The camera of this frame (set_camera, or the scene's at set_scene) and of the previous one.
    Camera m_camera, m_prev_camera;
    bool m_has_camera = false;
    Transform m_camera_from_world, m_prev_camera_from_world;
    // Output.
    std::vector<float> m_color;   // RGBA per pixel, last frame
    std::vector<double> m_accum;  // RGBA sums
    uint32_t m_accum_count = 0;
    // Light passes: this frame's parts per pixel (G-buffer and shading fill them) and their sums.
    std::vector<LightPassSample> m_pass_frame;
    LightPassFilm m_pass_film;
    // Light groups: this frame's directly seen emission per pixel and group, its reflected light
    // (one sample: one group) per pixel, and the running sums per pixel, group and channel.
    struct GroupSample {
        int32_t group = -1;
        Vec3 rgb;
    };
    uint32_t m_num_groups = 0;
    std::vector<Vec3> m_group_emit;
    std::vector<GroupSample> m_group_refl;
    LightGroupFilm m_group_film;  // the sums of every finished frame
    std::unique_ptr<ReferenceRenderer> m_reference;
    std::atomic<bool> m_cancel{false};
    std::atomic<bool> m_busy{false};
    void check_idle(const char* what) const;
};

}  // namespace restir
