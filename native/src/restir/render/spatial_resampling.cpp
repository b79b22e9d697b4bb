// Spatial resampling (RTXDI_DISpatialResampling and ..WithPairwiseMIS; Bitterli et al. 2020,
// sec. 4; Bitterli 2022, ch. 9): neighbour selection with similarity tests and the disocclusion
// boost here; the resampling itself (Basic / Ray traced / pairwise MIS) is spatial_resample
// (restir/resampling.h). Deviation: the radius scales with the image width
// (effective_sampling_radius, restir/params.h; restir_session.h deviation 12).
#include "restir/render/session_internal.h"

namespace restir {

using namespace session_detail;

void RestirSession::pass_spatial(Counters* counters) {
    const Scene& sc = *m_scene;
    const SpatialResamplingParams& sp_params = m_params.spatial;
    const uint32_t bx = (m_width + k_block - 1) / k_block, by = (m_height + k_block - 1) / k_block;
    const std::vector<Vec2>& offsets = neighbor_offsets();
    const uint32_t mask = uint32_t(offsets.size() - 1);
    const uint32_t target_history = std::max(1u, history_cap());
    // The session's width: a border render scales by its window, not the full frame.
    const float radius = effective_sampling_radius(sp_params, m_width);
    parallel_for(uint64_t(bx) * by, resolve_thread_count(m_params.frame.threads), [&](uint64_t item, unsigned wk) {
        if (m_cancel.load(std::memory_order_relaxed)) return;
        FrameStats& st = counters[wk].s;
        const Bridge bridge(*this, st.spatial_bias_rays);
        const uint32_t x0 = uint32_t(item % bx) * k_block, y0 = uint32_t(item / bx) * k_block;
        // Accepted neighbours of the current pixel, declared once per block: Reservoir's member
        // initialisers made 32 of them per pixel cost ~10 % of this pass (measured with perf).
        SpatialCandidate accepted[32];
        for (uint32_t y = y0; y < std::min(y0 + k_block, m_height); ++y) {
            for (uint32_t x = x0; x < std::min(x0 + k_block, m_width); ++x) {
                const uint64_t pix = uint64_t(y) * m_width + x;
                const Reservoir center = m_res_a[pix];
                m_res_b[pix] = center;
                if (!checkerboard_active(m_params.frame.checkerboard, uint32_t(m_frame), int(x), int(y))) continue;
                const GPixel& g = m_g[pix];
                if (!g.valid || radius <= 0.f) continue;
                uint32_t n = sp_params.num_samples;
                if (center.m < float(target_history)) n = std::max(n, sp_params.num_disocclusion_boost_samples);
                n = std::min(n, 32u);
                if (n == 0) continue;
                Rng rng(m_params.frame.seed, pix, rng_frame(), kPassSpatial);
                uint32_t na = 0;  // entries [0, na) of `accepted` are this pixel's
                const uint32_t start = uint32_t(rng.uniform() * float(mask));
                for (uint32_t i = 0; i < n; ++i) {
                    const Vec2 o = offsets[(start + i) & mask];
                    const int ox = int(o.x * radius), oy = int(o.y * radius);
                    const int qx = mirror_coord(int(x) + ox, int(m_width)),
                              qy = mirror_coord(int(y) + oy, int(m_height));
                    if (qx == int(x) && qy == int(y)) continue;
                    if (!checkerboard_active(m_params.frame.checkerboard, uint32_t(m_frame), qx, qy)) continue;
                    const uint64_t q = uint64_t(qy) * m_width + qx;
                    const GPixel& ng = m_g[q];
                    if (!ng.valid) continue;
                    if (!similar(g.ns, g.depth, ng.ns, ng.depth, sp_params.normal_threshold, sp_params.depth_threshold))
                        continue;
                    if (sp_params.enable_material_similarity_test) {
                        if (std::fabs(ng.roughness - g.roughness) > 0.5f * std::max(g.roughness, ng.roughness) + 1e-3f)
                            continue;
                        if (std::fabs(ng.albedo_lum - g.albedo_lum) > 0.25f) continue;
                    }
                    Reservoir nr = m_res_a[q];
                    if (sp_params.discount_naive_samples && nr.m <= k_naive_m) continue;
                    nr.dist_x = int8_t(std::clamp(int(nr.dist_x) + (qx - int(x)), -127, 127));
                    nr.dist_y = int8_t(std::clamp(int(nr.dist_y) + (qy - int(y)), -127, 127));
                    accepted[na++] = SpatialCandidate{q, nr};
                }
                const SpatialOutcome o = spatial_resample(bridge, Bridge::surface(sc, g), center, accepted, na, n,
                                                          sp_params.bias_correction, rng);
                st.spatial_neighbors += o.neighbours;
                m_res_b[pix] = o.r;
            }
        }
    });
}

}  // namespace restir
