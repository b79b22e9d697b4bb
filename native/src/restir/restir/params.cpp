// Parameter sanitising (docs/robustness-notes.md, Bad input).
#include "restir/restir/params.h"

#include <algorithm>
#include <cmath>

namespace restir {

namespace {
uint32_t clamp_u(uint32_t v, uint32_t lo, uint32_t hi) { return std::min(std::max(v, lo), hi); }
float clamp_f(float v, float lo, float hi) { return std::isfinite(v) ? std::min(std::max(v, lo), hi) : lo; }
uint32_t pow2_floor(uint32_t v) {
    uint32_t p = 1;
    while (p * 2 <= v && p < (1u << 20)) p *= 2;
    return p;
}
}  // namespace

void sanitize_params(RestirParams& p) {
    p.frame.filter_width = clamp_f(p.frame.filter_width, 0.01f, 16.f);
    p.frame.emission_samples = clamp_u(p.frame.emission_samples, 0, 64);
    p.presampling.tile_count = pow2_floor(clamp_u(p.presampling.tile_count, 1, 4096));
    p.presampling.tile_size = pow2_floor(clamp_u(p.presampling.tile_size, 1, 1u << 16));
    p.presampling.tile_block_size = clamp_u(p.presampling.tile_block_size, 1, 256);
    p.presampling.cell_size = clamp_u(p.presampling.cell_size, 1, 256);
    p.presampling.cell_min_lights = clamp_u(p.presampling.cell_min_lights, 1, 4096);
    p.presampling.cell_max_lights = clamp_u(p.presampling.cell_max_lights, p.presampling.cell_min_lights, 4096);
    // A share of 1 would leave lights outside every neighbourhood unreachable: keep power's part.
    p.presampling.cell_share = clamp_f(p.presampling.cell_share, 0.f, 0.99f);
    p.presampling.cell_far_share = clamp_f(p.presampling.cell_far_share, 0.f, 0.95f);
    // Tile slots hold a light copy each (~170 B): count x size is capped at 2^20 slots (~180 MB;
    // the two maxima together asked for 45 GB in one allocation). The size gives way first.
    while (uint64_t(p.presampling.tile_count) * p.presampling.tile_size > k_max_tile_slots &&
           p.presampling.tile_size > 1)
        p.presampling.tile_size /= 2;
    while (uint64_t(p.presampling.tile_count) * p.presampling.tile_size > k_max_tile_slots)
        p.presampling.tile_count /= 2;
    p.initial.num_local_light_samples = clamp_u(p.initial.num_local_light_samples, 0, 256);
    p.initial.num_infinite_light_samples = clamp_u(p.initial.num_infinite_light_samples, 0, 64);
    p.initial.num_environment_samples = clamp_u(p.initial.num_environment_samples, 0, 64);
    p.initial.num_brdf_samples = clamp_u(p.initial.num_brdf_samples, 0, 64);
    p.initial.brdf_cutoff = clamp_f(p.initial.brdf_cutoff, 0.f, 0.5f);
    p.temporal.depth_threshold = clamp_f(p.temporal.depth_threshold, 0.f, 10.f);
    p.temporal.normal_threshold = clamp_f(p.temporal.normal_threshold, -1.f, 1.f);
    p.temporal.max_history_length = clamp_u(p.temporal.max_history_length, 0, 16383);
    p.temporal.accumulation_history_length = clamp_u(p.temporal.accumulation_history_length, 0, 16383);
    p.temporal.boiling_filter_strength = clamp_f(p.temporal.boiling_filter_strength, 0.f, 1.f);
    p.temporal.light_change_sensitivity = clamp_f(p.temporal.light_change_sensitivity, 0.f, 1000.f);
    p.temporal.changed_light_history_length = clamp_u(p.temporal.changed_light_history_length, 0, 16383);
    p.spatial.num_samples = clamp_u(p.spatial.num_samples, 0, 32);
    p.spatial.num_disocclusion_boost_samples = clamp_u(p.spatial.num_disocclusion_boost_samples, 0, 32);
    p.spatial.sampling_radius = clamp_f(p.spatial.sampling_radius, 0.f, 4096.f);
    p.spatial.radius_reference_width = clamp_f(p.spatial.radius_reference_width, 0.f, 65536.f);
    p.spatial.depth_threshold = clamp_f(p.spatial.depth_threshold, 0.f, 10.f);
    p.spatial.normal_threshold = clamp_f(p.spatial.normal_threshold, -1.f, 1.f);
    p.shading.final_visibility_max_distance = clamp_f(p.shading.final_visibility_max_distance, 0.f, 127.f);
    p.shading.final_visibility_max_age = clamp_u(p.shading.final_visibility_max_age, 0, 255);
}

}  // namespace restir
