// Temporal resampling (RTXDI_DITemporalResampling; Bitterli et al. 2020, sec. 4): reprojection,
// history search and loading, the history confidence under changing lights, per-candidate
// generalized balance heuristic, and the boiling filter. Deviations: restir_session.h, items 1, 6.
#include "restir/render/session_internal.h"

namespace restir {

using namespace session_detail;

void RestirSession::pass_temporal(Counters* counters) {
    const Scene& sc = *m_scene;
    const Scene& psc = *m_prev_scene;
    const TemporalResamplingParams& tp = m_params.temporal;
    const uint32_t bx = (m_width + k_block - 1) / k_block, by = (m_height + k_block - 1) / k_block;
    const uint32_t frame_random = hash_u32(uint32_t(rng_frame()) ^ (m_params.frame.seed * 0x9e3779b9u));
    parallel_for(uint64_t(bx) * by, resolve_thread_count(m_params.frame.threads), [&](uint64_t item, unsigned wk) {
        if (m_cancel.load(std::memory_order_relaxed)) return;
        FrameStats& st = counters[wk].s;
        const Bridge bridge(*this, st.temporal_bias_rays);
        const uint32_t x0 = uint32_t(item % bx) * k_block, y0 = uint32_t(item / bx) * k_block;
        const uint32_t x1 = std::min(x0 + k_block, m_width), y1 = std::min(y0 + k_block, m_height);
        const BlockZ block_z = block_initial_z(x0, y0, x1, y1);
        for (uint32_t y = y0; y < y1; ++y) {
            for (uint32_t x = x0; x < x1; ++x) {
                const uint64_t pix = uint64_t(y) * m_width + x;
                m_from_history[pix] = 0;
                if (!checkerboard_active(m_params.frame.checkerboard, uint32_t(m_frame), int(x), int(y))) continue;
                const GPixel& g = m_g[pix];
                if (!g.valid) continue;
                const Reservoir cur = m_res_a[pix];
                Rng rng(m_params.frame.seed, pix, rng_frame(), kPassTemporal);
                int qx = 0, qy = 0;
                if (!find_history(x, y, g, rng, frame_random, qx, qy)) {
                    ++st.disoccluded;
                    continue;
                }
                const uint64_t q = uint64_t(qy) * m_width + qx;
                int64_t prev_light_before = -1;
                const float history_limit = std::min(k_max_m, float(history_cap()) * std::max(cur.m, 1.f));
                Reservoir prev = load_history(q, int(x), int(y), st, prev_light_before);
                const Bridge::Surface cur_s = Bridge::surface(sc, g);
                const Bridge::Surface prev_s = Bridge::surface(psc, m_g_prev[q]);
                const double keep =
                    history_keep(cur_s.bsdf, cur_s.ctx, prev_s.bsdf, prev_s.ctx, block_z.without(pixel_initial_z(pix)));
                const float m_capped = std::min(prev.m, history_limit);
                prev.m = history_m(prev.m, history_limit, cur.m, keep, float(tp.changed_light_history_length));
                if (prev.m < m_capped) ++st.history_reduced;
                ++st.temporal_reused;
                m_from_history[pix] = 1;
                m_res_a[pix] =
                    temporal_resample(bridge, cur_s, cur, prev_s, prev, prev_light_before, tp.bias_correction, rng);
            }
        }
        boil_block(m_res_a, x0, y0, x1, y1, st);
    });
}

// ---- Shared by the temporal and the fused pass -----------------------------------------------------

// Reprojection and search for a previous pixel like this one (RTXDI: 9 tries, radius 4; the
// first try through the motion vector, permuted if enabled). qx, qy: the hit, or the clamped
// reprojected position when none is found.
bool RestirSession::find_history(uint32_t x, uint32_t y, const GPixel& g, Rng& rng, uint32_t frame_random, int& qx,
                                 int& qy) const {
    const TemporalResamplingParams& tp = m_params.temporal;
    const uint64_t pix = uint64_t(y) * m_width + x;
    const int search_radius = m_params.frame.checkerboard != CheckerboardMode::Off ? 8 : 4;
    const Vec2 mv = m_motion[pix];
    // Far off-screen (or invalid, -1e9) reprojections: clamp before the int conversion, which is
    // undefined for floats beyond int's range. Off-screen candidates are rejected below.
    if (!(std::isfinite(mv.x) && std::isfinite(mv.y))) {
        qx = int(x);
        qy = int(y);
        return false;
    }
    constexpr float k_far = 1e7f;
    const int bx0 = int(std::floor(std::clamp(mv.x, -k_far, k_far)));
    const int by0 = int(std::floor(std::clamp(mv.y, -k_far, k_far)));
    qx = std::clamp(bx0, 0, int(m_width) - 1);
    qy = std::clamp(by0, 0, int(m_height) - 1);
    for (int tr = 0; tr < 9; ++tr) {
        int cx = bx0, cy = by0;
        if (tr == 0) {
            if (tp.enable_permutation_sampling) apply_permutation(cx, cy, frame_random);
        } else {
            cx += int((rng.uniform() - 0.5f) * float(search_radius));
            cy += int((rng.uniform() - 0.5f) * float(search_radius));
        }
        if (cx < 0 || cy < 0 || cx >= int(m_width) || cy >= int(m_height)) continue;
        const GPixel& pg = m_g_prev[uint64_t(cy) * m_width + cx];
        if (!pg.valid) continue;
        if (!similar(g.ns, m_prev_depth[pix], pg.ns, pg.depth, tp.normal_threshold, tp.depth_threshold)) continue;
        qx = cx;
        qy = cy;
        return true;
    }
    return false;
}

// The previous frame's reservoir of pixel q as a candidate for pixel (x, y): light index
// translated to this frame (dropped, M kept, if the light is gone), one frame older; its M as
// stored (the caller caps it: history_m).
Reservoir RestirSession::load_history(uint64_t q, int x, int y, FrameStats& st, int64_t& prev_light_before) const {
    Reservoir prev = m_res_prev[q];
    prev_light_before = prev.light == k_invalid_light ? -1 : int64_t(prev.light);
    if (prev.light != k_invalid_light) {
        const int64_t t = translate_light(prev.light, true);
        if (t < 0) {
            ++st.reservoirs_invalidated;
            prev.light = k_invalid_light;
            prev.ucw = 0.f;
        } else {
            prev.light = uint32_t(t);
            // Its stored visibility was traced to where the light was: not reusable.
            if (prev.light < m_light_changed.size() && m_light_changed[prev.light]) prev.age = 255;
        }
    }
    prev.age = uint8_t(std::min(255, int(prev.age) + 1));
    const int qx = int(q % m_width), qy = int(q / m_width);
    prev.dist_x = int8_t(std::clamp(int(prev.dist_x) + (qx - x), -127, 127));
    prev.dist_y = int8_t(std::clamp(int(prev.dist_y) + (qy - y), -127, 127));
    return prev;
}

// History confidence under changing lights (deviation 6 of docs/rtxdi-notes.md): near lights that
// changed since the last frame, the history's M is scaled by (1 - min(1, k D / Z))^2, D the
// change of their targets at this surface, Z the block's mean initial estimate without the pixel.
RestirSession::BlockZ RestirSession::block_initial_z(uint32_t x0, uint32_t y0, uint32_t x1, uint32_t y1) const {
    BlockZ bz;
    if (m_changed_lights.empty() || !(m_params.temporal.light_change_sensitivity > 0.f)) return bz;
    for (uint32_t y = y0; y < y1; ++y)
        for (uint32_t x = x0; x < x1; ++x) {
            const uint64_t pix = uint64_t(y) * m_width + x;
            if (!m_g[pix].valid) continue;
            bz.sum += pixel_initial_z(pix);
            ++bz.n;
        }
    return bz;
}

double RestirSession::pixel_initial_z(uint64_t pix) const {
    const Reservoir& r = m_res_a[pix];
    return r.light != k_invalid_light ? double(r.target_pdf) * double(r.ucw) : 0.0;
}

// Z for one pixel: the block mean without the pixel's own initial estimate, so the history
// confidence does not depend on the samples it then weighs (the MIS weights stay a partition of
// unity for every sample of this pixel).
double RestirSession::BlockZ::without(double own) const {
    return n > 1 ? std::max(0.0, sum - own) / double(n - 1) : 0.0;
}

double RestirSession::history_keep(const Bsdf& bsdf, const LightSampleContext& ctx, const Bsdf& pbsdf,
                                   const LightSampleContext& pctx, double block_z) const {
    const double sensitivity = m_params.temporal.light_change_sensitivity;
    const uint32_t n_changed = uint32_t(m_changed_lights.size());
    if (n_changed == 0 || !(sensitivity > 0.0)) return 1.0;
    constexpr uint32_t k_max_change_lights = 8;
    const uint32_t stride = (n_changed + k_max_change_lights - 1) / k_max_change_lights;
    const double scale = double(n_changed) / double((n_changed + stride - 1) / stride);
    const Scene& sc = *m_scene;
    const Scene& psc = *m_prev_scene;
    double change = 0.0;
    Target tc, tq;
    for (uint32_t k = 0; k < n_changed; k += stride) {
        const auto [cur_index, prev_index] = m_changed_lights[k];
        const Vec2 centre{0.5f, 0.5f};
        const double now = eval_target(sc.light(cur_index), bsdf, ctx, centre, tc) ? tc.target_pdf : 0.0;
        const bool had = prev_index >= 0 && eval_target(psc.light(uint32_t(prev_index)), pbsdf, pctx, centre, tq);
        const double before = had ? tq.target_pdf : 0.0;
        change += std::fabs(now - before);
    }
    change *= scale;
    const double keep = change > 0.0 ? 1.0 - std::min(1.0, sensitivity * change / std::max(block_z, 1e-30)) : 1.0;
    return keep * keep;
}

// Boiling filter over the 8x8 groups of one 16x16 block (docs/rtxdi-notes.md, Boiling filter).
void RestirSession::boil_block(std::vector<Reservoir>& res, uint32_t x0, uint32_t y0, uint32_t x1, uint32_t y1,
                               FrameStats& st) const {
    const TemporalResamplingParams& tp = m_params.temporal;
    if (!tp.enable_boiling_filter || !(tp.boiling_filter_strength > 0.f)) return;
    for (uint32_t gy = y0; gy < y1; gy += k_boil_group) {
        for (uint32_t gx = x0; gx < x1; gx += k_boil_group) {
            Reservoir* grp[k_boil_group * k_boil_group];
            uint32_t n = 0;
            for (uint32_t y = gy; y < std::min(gy + k_boil_group, y1); ++y)
                for (uint32_t x = gx; x < std::min(gx + k_boil_group, x1); ++x)
                    grp[n++] = &res[uint64_t(y) * m_width + x];
            st.reservoirs_boiled += boiling_filter(grp, n, tp.boiling_filter_strength);
        }
    }
}

}  // namespace restir
