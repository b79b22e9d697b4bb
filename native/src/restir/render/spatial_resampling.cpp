// Spatial resampling (RTXDI_DISpatialResampling and ..WithPairwiseMIS; Bitterli et al. 2020,
// sec. 4; Bitterli 2022, ch. 9): neighbour selection with similarity tests, the disocclusion
// boost, Basic / Ray traced MIS and pairwise MIS. Deviation: the radius scales with the image
// width (effective_sampling_radius, restir/params.h; restir_session.h deviation 12).
#include "restir/render/session_internal.h"

namespace restir {

using namespace session_detail;

// Pairwise MIS (Bitterli 2022, ch. 9; RTXDI_DISpatialResamplingWithPairwiseMIS, docs/rtxdi-notes.md):
// each neighbour i is weighed against the centre c alone, with k = neighbours requested:
//   m_i(x) = (1/j) k M_i p_i(x) / (k M_i p_i(x) + M_c p_c(x)),   m_c(x) = (1/j) sum_i (1 - that at x),
// j = neighbours used, so the weights of any x sum to one over the domains (an unbiased
// partition of unity where every domain can produce every sample; like Basic it assumes
// visibility). 4 target evaluations per neighbour instead of Basic's (1 + n)^2. Deviation: the
// output M is the sum of the M used, where RTXDI scales each neighbour's M by its MFactor
// min(q1/q0, 1)^8 of the two samples. That confidence depends on the samples it later weights
// (next frame's temporal MIS) and measured +0.9 % bias (z = 7.7) after temporal + spatial reuse
// on the occlusion-free scene of tests/restir/test_unbiased.py; the plain sum is unbiased there.
Reservoir RestirSession::spatial_pairwise(const Scene& sc, const Bsdf& bsdf, const LightSampleContext& ctx,
                                          const Reservoir& center, const uint64_t* accepted, const Reservoir* accepted_res,
                                          const float* accepted_here, uint32_t na, uint32_t requested, Rng& rng) const {
    const double k = std::max(1u, requested);
    const double mc = center.m;
    Target t;
    const bool center_ok = center.light != k_invalid_light;
    // Centre sample at the centre surface (re-evaluated, as RTXDI does).
    const double pc_yc = center_ok && eval_target(sc.light(center.light), bsdf, ctx, center.uv, t) ? t.target_pdf : 0.0;
    ReservoirBuilder b;
    double canonical = 0.0, m_out = center.m;
    uint32_t used = 0;
    for (uint32_t a = 0; a < na; ++a) {
        const Reservoir& nr = accepted_res[a];
        if (!(nr.m > 0.f)) continue;
        const GPixel& ng = m_g[accepted[a]];
        const Bsdf nb = gpixel_bsdf(sc, ng);
        const LightSampleContext nctx{ng.p, nb.normal()};
        const bool n_ok = nr.light != k_invalid_light;
        const double pn_yn = n_ok && eval_target(sc.light(nr.light), nb, nctx, nr.uv, t) ? t.target_pdf : 0.0;
        const double pc_yn = n_ok ? double(accepted_here[a]) : 0.0;
        const double pn_yc = center_ok && eval_target(sc.light(center.light), nb, nctx, center.uv, t) ? t.target_pdf : 0.0;
        const double mn = nr.m;
        const mis::PairwiseWeights w = mis::pairwise(k, mn, pn_yn, pc_yn, pn_yc, mc, pc_yc);
        canonical += w.canonical;
        m_out += mn;
        ++used;
        b.combine_mis(nr, float(pc_yn), w.neighbour, rng.uniform());
    }
    if (used == 0) canonical = 1.0;
    b.combine_mis(center, float(pc_yc), canonical, rng.uniform());
    Reservoir out = b.finalize(1.0, std::max(1u, used));
    out.m = float(std::min(m_out, double(k_max_m)));
    return sanitized(out);
}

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
        const uint32_t x0 = uint32_t(item % bx) * k_block, y0 = uint32_t(item / bx) * k_block;
        // Accepted neighbours of the current pixel, declared once per block: Reservoir's member
        // initialisers made 32 of them per pixel cost ~10 % of this pass (measured with perf).
        uint64_t accepted[32];
        float accepted_m[32];
        Reservoir accepted_res[32];
        float accepted_here[32];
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
                const Bsdf bsdf = gpixel_bsdf(sc, g);
                const LightSampleContext ctx{g.p, bsdf.normal()};
                ReservoirBuilder b;
                int selected = -1;  // -1 = centre, else index into accepted
                uint32_t na = 0;  // entries [0, na) of the accepted arrays are this pixel's
                const uint32_t start = uint32_t(rng.uniform() * float(mask));
                Target t;
                for (uint32_t i = 0; i < n; ++i) {
                    const Vec2 o = offsets[(start + i) & mask];
                    const int ox = int(o.x * radius), oy = int(o.y * radius);
                    const int qx = mirror_coord(int(x) + ox, int(m_width)), qy = mirror_coord(int(y) + oy, int(m_height));
                    if (qx == int(x) && qy == int(y)) continue;
                    if (!checkerboard_active(m_params.frame.checkerboard, uint32_t(m_frame), qx, qy)) continue;
                    const uint64_t q = uint64_t(qy) * m_width + qx;
                    const GPixel& ng = m_g[q];
                    if (!ng.valid) continue;
                    if (!similar(g.ns, g.depth, ng.ns, ng.depth, sp_params.normal_threshold, sp_params.depth_threshold)) continue;
                    if (sp_params.enable_material_similarity_test) {
                        if (std::fabs(ng.roughness - g.roughness) > 0.5f * std::max(g.roughness, ng.roughness) + 1e-3f) continue;
                        if (std::fabs(ng.albedo_lum - g.albedo_lum) > 0.25f) continue;
                    }
                    Reservoir nr = m_res_a[q];
                    if (sp_params.discount_naive_samples && nr.m <= k_naive_m) continue;
                    nr.dist_x = int8_t(std::clamp(int(nr.dist_x) + (qx - int(x)), -127, 127));
                    nr.dist_y = int8_t(std::clamp(int(nr.dist_y) + (qy - int(y)), -127, 127));
                    float here = 0.f;
                    if (nr.light != k_invalid_light && eval_target(sc.light(nr.light), bsdf, ctx, nr.uv, t)) here = t.target_pdf;
                    accepted[na] = q;
                    accepted_m[na] = nr.m;
                    accepted_res[na] = nr;
                    accepted_here[na] = here;
                    ++na;
                }
                st.spatial_neighbors += na;
                Reservoir out;
                if (sp_params.bias_correction == BiasCorrection::Pairwise) {
                    m_res_b[pix] = spatial_pairwise(sc, bsdf, ctx, center, accepted, accepted_res, accepted_here, na, n, rng);
                    continue;
                }
                // Few neighbours (the default 1): the generalized balance heuristic per candidate,
                // as in pass_temporal; it needs (1 + n)^2 target evaluations, so the disocclusion
                // boost (up to 32 neighbours) keeps RTXDI's MIS-after-selection (pi / piSum).
                const bool per_candidate = sp_params.bias_correction != BiasCorrection::Off && na <= 3;
                if (per_candidate) {
                    const uint32_t nd = na + 1;  // domain 0 = centre
                    const Bsdf* bsdfs[4];
                    LightSampleContext ctxs[4];
                    const GPixel* gs[4];
                    alignas(Bsdf) unsigned char storage[3][sizeof(Bsdf)];
                    bsdfs[0] = &bsdf;
                    ctxs[0] = ctx;
                    gs[0] = &g;
                    for (uint32_t k = 0; k < na; ++k) {
                        const GPixel& ng = m_g[accepted[k]];
                        bsdfs[k + 1] = new (storage[k]) Bsdf(gpixel_bsdf(sc, ng));
                        ctxs[k + 1] = LightSampleContext{ng.p, bsdfs[k + 1]->normal()};
                        gs[k + 1] = &ng;
                    }
                    // Target of sample (light, uv) in domain j, with the domain's visibility for
                    // Ray traced (neighbours only: the centre's own target is unshadowed).
                    auto q_of = [&](uint32_t j, uint32_t light, Vec2 uv) -> double {
                        Target tt;
                        const LightDesc& l = sc.light(light);
                        if (!eval_target(l, *bsdfs[j], ctxs[j], uv, tt)) return 0.0;
                        if (j > 0 && sp_params.bias_correction == BiasCorrection::RayTraced && l.cast_shadow) {
                            const SurfacePoint sp = gpixel_surface(*gs[j]);
                            ++st.spatial_bias_rays;
                            if (sc.accel().occluded(spawn_shadow_ray(sp, tt.ls))) return 0.0;
                        }
                        return tt.target_pdf;
                    };
                    const float ms[4] = {center.m, na > 0 ? accepted_m[0] : 0.f, na > 1 ? accepted_m[1] : 0.f,
                                         na > 2 ? accepted_m[2] : 0.f};
                    for (uint32_t i = 0; i < nd; ++i) {
                        const Reservoir& ri = i == 0 ? center : accepted_res[i - 1];
                        const float here_i = i == 0 ? center.target_pdf : accepted_here[i - 1];
                        mis::BalanceSum w;
                        if (ri.light != k_invalid_light && here_i > 0.f) {
                            for (uint32_t j = 0; j < nd; ++j)
                                w.add(double(ms[j]), (j == 0) ? double(here_i) : q_of(j, ri.light, ri.uv), j == i);
                        }
                        b.combine_mis(ri, here_i, w.weight(), i == 0 ? 0.5f : rng.uniform());
                    }
                    for (uint32_t k = 0; k < na; ++k) bsdfs[k + 1]->~Bsdf();
                    out = b.finalize(1.0, 1.0);
                    m_res_b[pix] = sanitized(out);
                    continue;
                }
                b.combine(center, center.target_pdf, 0.5f);
                for (uint32_t k = 0; k < na; ++k)
                    if (b.combine(accepted_res[k], accepted_here[k], rng.uniform())) selected = int(k);
                if (sp_params.bias_correction == BiasCorrection::Off || b.r.light == k_invalid_light) {
                    out = b.finalize(1.0, std::max(b.r.m, 1e-6f));
                } else {
                    // Sum of p-hat of the selected sample over every domain that took part.
                    const float p_center = b.r.target_pdf;  // set by combine() at the centre surface
                    mis::SelectionMis sel(double(p_center), double(center.m), selected < 0);
                    const LightDesc& l = sc.light(b.r.light);
                    for (uint32_t k = 0; k < na; ++k) {
                        const GPixel& ng = m_g[accepted[k]];
                        const Bsdf nb = gpixel_bsdf(sc, ng);
                        const LightSampleContext nctx{ng.p, nb.normal()};
                        float ps = 0.f;
                        if (eval_target(l, nb, nctx, b.r.uv, t)) {
                            ps = t.target_pdf;
                            if (sp_params.bias_correction == BiasCorrection::RayTraced && l.cast_shadow) {
                                const SurfacePoint sp = gpixel_surface(ng);
                                ++st.spatial_bias_rays;
                                if (sc.accel().occluded(spawn_shadow_ray(sp, t.ls))) ps = 0.f;
                            }
                        }
                        sel.add(double(ps), double(accepted_m[k]), int(k) == selected);
                    }
                    out = b.finalize(sel.pi, sel.pi_sum);
                }
                m_res_b[pix] = sanitized(out);
            }
        }
    });
}

}  // namespace restir
