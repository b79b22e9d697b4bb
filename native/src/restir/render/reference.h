// Reference direct-lighting integrator: the project's ground truth.
// Per pixel sample: a camera ray through a Blackman-Harris-filtered film position; emission seen
// directly (emissive surfaces, visible light shapes, the world); at the first surface one
// next-event-estimation sample (light selection by the light tree, scene/light_tree.h, or by
// power; then the light's own sampling) and one BSDF sample, combined with the power heuristic
// (Veach 1997), whose light pdf includes the selection pmf of the same strategy. This is what Cycles computes
// with max bounces 0 (docs/testing.md), so the two must agree to within noise.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>

#include "restir/render/film.h"
#include "restir/scene/light_tree.h"
#include "restir/scene/scene.h"

namespace restir {

// How next-event estimation picks a light.
enum class LightSelection : uint32_t {
    Power = 0,  // proportional to emitted power, the same for every receiver
    Tree = 1,   // light tree: power, distance and orientation for this receiver
};

// Where a pixel's samples take the random numbers of light selection, light point and BSDF
// direction from.
enum class SampleSequence : uint32_t {
    Independent = 0,  // a PCG stream per pixel sample
    SobolBurley = 1,  // two Owen-scrambled 4D Sobol sets per pixel (core/sobol.h), Cycles' sampler
};

struct ReferenceParams {
    // Seed of every random stream; the image is a function of (scene, params, sample range).
    uint32_t seed = 0;
    // Worker threads, 0 = all cores. The image does not depend on it.
    int threads = 0;
    // Pixel filter width in pixels (Blender's filter_size, 1.5) and type (Cycles' semantics).
    float filter_width = 1.5f;
    FilterType filter_type = FilterType::BlackmanHarris;
    // Background pixels get alpha 0 and no world radiance (Blender's Film > Transparent).
    bool film_transparent = false;
    // Per-sample clamp of the combined radiance (max component), 0 = off (Cycles' direct clamp).
    float clamp = 0.f;
    // Next-event estimation on/off (off = BSDF sampling only, for tests and comparisons).
    bool use_light_sampling = true;
    // BSDF sampling on/off (off = light sampling only).
    bool use_bsdf_sampling = true;
    // Light selection for next-event estimation. The tree by default: at 16 spp on the six
    // benchmark scenes its noise is within 1.4x of Cycles' (power selection: up to 9x) and it wins
    // at equal time on four of them; power selection wins at equal time on the emissive Cornell
    // box and the glossy showroom (docs/light-tree.md has the measurements).
    LightSelection light_selection = LightSelection::Tree;
    // Random numbers of NEE and BSDF sampling: Owen-scrambled Sobol points per pixel (Burley 2020,
    // as Cycles' default) or independent streams. Sobol-Burley had 21-27 % less error at 16 spp
    // (park, Cornell box) and a variance 0.59x (128 spp) to 0.37x (512 spp) of the independent
    // streams' on a plate under five lights (docs/testing.md, Reference sampler).
    SampleSequence sequence = SampleSequence::SobolBurley;
};

ReferenceParams default_reference_params();

struct RenderStats {
    uint64_t camera_rays = 0;
    uint64_t shadow_rays = 0;
    uint64_t bsdf_rays = 0;
    uint64_t light_shape_rays = 0;
    uint64_t nonfinite_samples = 0;  // samples whose value was NaN/Inf before sanitising
    uint64_t invalid_rays = 0;       // rays rejected before reaching Embree
    double seconds = 0.0;
};

constexpr uint32_t k_tile_size = 32;

class ReferenceRenderer {
  public:
    // camera: the view to render; null = the scene's own camera.
    ReferenceRenderer(std::shared_ptr<const Scene> scene, uint32_t width, uint32_t height, const ReferenceParams& p,
                      const Camera* camera = nullptr);

    uint32_t num_tiles() const { return m_tiles_x * m_tiles_y; }
    // Renders samples [sample_begin, sample_end) for tiles [tile_begin, tile_end). Pixels must
    // receive their samples in increasing order across calls for bit-exact results.
    RenderStats render(uint32_t sample_begin, uint32_t sample_end, uint32_t tile_begin, uint32_t tile_end);
    const Film& film() const { return m_film; }
    // Light passes (film.h LightPass) from the next sample on; turning them on clears them, so
    // call it before the first render().
    void enable_light_passes(bool on) { m_film.enable_light_passes(on); }
    // Light groups 0..count-1 (LightDesc::group, Instance::group), one Combined each; 0 = off.
    // Enabling clears them, so call it before the first render().
    void enable_light_groups(uint32_t count) { m_film.enable_light_groups(count); }
    const RenderStats& total_stats() const { return m_total; }
    // Thread-safe: the running render() (or, if none runs, the next one) returns after its
    // current tiles.
    void cancel() { m_cancel.store(true); }
    // A second cancel flag that render() also obeys (not consumed here): the owning ReSTIR
    // session's, so its cancel() reaches a Reference-mode frame without holding a pointer to us.
    void set_external_cancel(const std::atomic<bool>* flag) { m_external_cancel = flag; }

  private:
    struct Counters;
    // groups: the film's light-group count of Vec3, zeroed by the caller, or null.
    PixelSample render_sample(uint32_t x, uint32_t y, uint32_t sample, Counters& c, Vec3* groups) const;

    std::shared_ptr<const Scene> m_scene;
    ReferenceParams m_params;
    FilterSampler m_filter;
    Film m_film;
    uint32_t m_tiles_x, m_tiles_y;
    std::vector<uint32_t> m_infinite_lights;
    std::shared_ptr<const LightTree> m_tree;  // LightSelection::Tree only
    Camera m_camera;
    Transform m_camera_from_world;
    RenderStats m_total;
    std::atomic<bool> m_cancel{false};
    const std::atomic<bool>* m_external_cancel = nullptr;
};

}  // namespace restir
