// Fused spatiotemporal resampling (RTXDI_DISpatioTemporalResampling): the temporal candidate and
// spatial neighbours of the previous frame in one resampling step.
#include "restir/render/session_internal.h"

namespace restir {

using namespace session_detail;

// Fused spatiotemporal resampling (RTXDI_DISpatioTemporalResampling, docs/rtxdi-notes.md): one
// resampling of the pixel's initial reservoir with the temporal candidate and spatial
// neighbours, all taken from the previous frame's reservoirs around the reprojected position
// (M capped, lights translated, one frame older; disocclusion boost where no temporal surface
// is found). Off: 1/M. Basic / Pairwise / Ray Traced: RTXDI's MIS after selection,
// pi / sum_i M_i p_i(y), each previous domain's p_i evaluated on its previous surface with the
// previous frame's light data (Ray Traced: times its visibility). One pass instead of two,
// but every reused sample is a frame old. The history confidence under changing lights of
// pass_temporal (history_m) scales every previous-frame domain.
void RestirSession::pass_fused(Counters* counters) {
    const Scene& sc = *m_scene;
    const TemporalResamplingParams& tp = m_params.temporal;
    const SpatialResamplingParams& sp_params = m_params.spatial;
    const bool history = m_history_valid && tp.max_history_length > 0;
    const uint32_t bx = (m_width + k_block - 1) / k_block, by = (m_height + k_block - 1) / k_block;
    const uint32_t frame_random = hash_u32(uint32_t(rng_frame()) ^ (m_params.frame.seed * 0x9e3779b9u));
    const std::vector<Vec2>& offsets = neighbor_offsets();
    const uint32_t mask = uint32_t(offsets.size() - 1);
    const BiasCorrection bc = tp.bias_correction;
    const float radius = effective_sampling_radius(sp_params, m_width);
    parallel_for(uint64_t(bx) * by, resolve_thread_count(m_params.frame.threads), [&](uint64_t item, unsigned wk) {
        if (m_cancel.load(std::memory_order_relaxed)) return;
        FrameStats& st = counters[wk].s;
        const Bridge bridge(*this, st.temporal_bias_rays);
        const uint32_t x0 = uint32_t(item % bx) * k_block, y0 = uint32_t(item / bx) * k_block;
        const uint32_t x1 = std::min(x0 + k_block, m_width), y1 = std::min(y0 + k_block, m_height);
        const BlockZ block_z = history ? block_initial_z(x0, y0, x1, y1) : BlockZ{};
        for (uint32_t y = y0; y < y1; ++y) {
            for (uint32_t x = x0; x < x1; ++x) {
                const uint64_t pix = uint64_t(y) * m_width + x;
                const Reservoir cur = m_res_a[pix];
                m_res_b[pix] = cur;
                m_from_history[pix] = 0;
                if (!history || !checkerboard_active(m_params.frame.checkerboard, uint32_t(m_frame), int(x), int(y)))
                    continue;
                const GPixel& g = m_g[pix];
                if (!g.valid) continue;
                Rng rng(m_params.frame.seed, pix, rng_frame(), kPassFused);
                int qx = 0, qy = 0;
                const bool found = find_history(x, y, g, rng, frame_random, qx, qy);
                const float history_limit = std::min(k_max_m, float(history_cap()) * std::max(cur.m, 1.f));
                SpatialCandidate cand[33];  // previous-frame pixel and its reservoir, the temporal one first
                uint32_t nd = 0;
                int64_t unused = -1;
                if (found) {
                    cand[nd].handle = uint64_t(qy) * m_width + qx;
                    cand[nd].r = load_history(cand[nd].handle, int(x), int(y), st, unused);
                    cand[nd].r.m = std::min(cand[nd].r.m, history_limit);
                    ++nd;
                    ++st.temporal_reused;
                    m_from_history[pix] = 1;
                } else {
                    ++st.disoccluded;
                }
                uint32_t n = sp_params.num_samples;
                if (!found) n = std::max(n, sp_params.num_disocclusion_boost_samples);
                n = std::min(n, 32u);
                const uint32_t start = uint32_t(rng.uniform() * float(mask));
                for (uint32_t i = 0; i < n && radius > 0.f; ++i) {
                    const Vec2 o = offsets[(start + i) & mask];
                    const int nx = mirror_coord(qx + int(o.x * radius), int(m_width));
                    const int ny = mirror_coord(qy + int(o.y * radius), int(m_height));
                    if (found && nx == qx && ny == qy) continue;
                    const uint64_t nq = uint64_t(ny) * m_width + nx;
                    const GPixel& pg = m_g_prev[nq];
                    if (!pg.valid) continue;
                    if (!similar(g.ns, m_prev_depth[pix], pg.ns, pg.depth, sp_params.normal_threshold,
                                 sp_params.depth_threshold))
                        continue;
                    if (sp_params.enable_material_similarity_test) {
                        if (std::fabs(pg.roughness - g.roughness) > 0.5f * std::max(g.roughness, pg.roughness) + 1e-3f)
                            continue;
                        if (std::fabs(pg.albedo_lum - g.albedo_lum) > 0.25f) continue;
                    }
                    Reservoir r = load_history(nq, int(x), int(y), st, unused);
                    r.m = std::min(r.m, history_limit);
                    if (sp_params.discount_naive_samples && r.m <= k_naive_m) continue;
                    cand[nd++] = SpatialCandidate{nq, r};
                    ++st.spatial_neighbors;
                }
                const Bridge::Surface cur_s = Bridge::surface(sc, g);
                // History confidence under changing lights (as in pass_temporal), one factor for
                // every previous-frame domain, from the surface the history was found at.
                if (nd > 0 && !m_changed_lights.empty()) {
                    const Bridge::Surface hist_s = bridge.previous(cand[0].handle);
                    const double keep = history_keep(cur_s.bsdf, cur_s.ctx, hist_s.bsdf, hist_s.ctx,
                                                     block_z.without(pixel_initial_z(pix)));
                    for (uint32_t k = 0; k < nd; ++k) {
                        const float m = cand[k].r.m;
                        cand[k].r.m = history_m(m, history_limit, cur.m, keep, float(tp.changed_light_history_length));
                        if (cand[k].r.m < m) ++st.history_reduced;
                    }
                }
                m_res_b[pix] = spatiotemporal_resample(bridge, cur_s, cur, cand, nd, bc, rng);
            }
        }
        boil_block(m_res_b, x0, y0, x1, y1, st);
    });
}

}  // namespace restir
