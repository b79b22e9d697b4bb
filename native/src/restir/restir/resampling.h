// The per-pixel resampling steps of the temporal, spatial and shading passes, written against a
// small bridge to the scene, as RTXDI's resampling functions are written against its RAB_*
// application bridge (docs/architecture.md, "The bridge"). The passes in render/ gather a pixel's
// inputs (reprojection, neighbour search, buffers) and call these with the bridge to the Embree
// scene; resampling_test.cpp calls them with a mock bridge of tabulated targets.
//
// A bridge B provides:
//   typename B::Surface   a G-buffer surface of this frame or of the previous one
//                         (RAB_Surface; it knows which frame's lights and BVH it sees);
//   float B::target_pdf(const Surface& s, uint32_t light, Vec2 uv) const
//                         p-hat of the light sample (light, uv) at s, unshadowed, with the light
//                         data of s's frame (RAB_GetLightSampleTargetPdfForSurface); 0 if none;
//   float B::visible_target_pdf(const Surface& s, uint32_t light, Vec2 uv) const
//                         the same times the sample's visibility from s, traced in s's frame
//                         (RAB_GetConservativeVisibility, ..TemporalConservativeVisibility);
//   Surface B::neighbour(uint64_t handle) const, Surface B::previous(uint64_t handle) const
//                         a neighbour's surface in this frame's and in the previous frame's
//                         G-buffer (RAB_GetGBufferSurface);
//   int64_t B::previous_light(uint32_t light) const
//                         the previous frame's index of a current light, -1 if it is new
//                         (RAB_TranslateLightIndex).
// Light indices in reservoirs are the current frame's, except where a parameter says otherwise.
#pragma once

#include <algorithm>
#include <cmath>
#include <optional>

#include "restir/core/rng.h"
#include "restir/restir/mis.h"
#include "restir/restir/params.h"
#include "restir/restir/reservoir.h"

namespace restir {

// ---- Temporal -----------------------------------------------------------------------------------

// The confidence M a history reservoir enters with: capped at m_limit (max_history_length x the
// current M), then scaled by the history confidence `keep` under changed lights, but not below
// floor_length x the current M (temporal_resampling.cpp, history_keep). keep = 1: RTXDI's cap only.
inline float history_m(float m_prev, float m_limit, float m_cur, double keep, float floor_length) {
    const float m = std::min(m_prev, m_limit);
    if (keep >= 1.0) return m;
    const double floor_m = std::min(double(m), double(floor_length) * std::max(m_cur, 1.f));
    return float(std::max(double(m) * keep, floor_m));
}

// Combines the pixel's initial reservoir `cur` (at cur_s) with the history `prev` (its light
// translated to this frame, k_invalid_light if gone; M already from history_m) found on prev_s,
// the previous frame's surface. prev_light_before: the history's light index in the previous
// frame (-1: none).
//  - Off: RTXDI's 1/M normalisation (biased where the domains differ).
//  - Basic / Pairwise / RayTraced: the generalized balance heuristic per candidate (Lin et al.
//    2022, eq. 9, confidence weights M), each candidate's previous-domain target on prev_s with
//    the previous frame's lights; RayTraced multiplies it by visibility in the previous frame.
//    RTXDI weights only the selected sample (pi / piSum): also unbiased, but where the previous
//    domain cannot produce the current sample it selects it with probability ~1/(1+M) and
//    weights it ~(1+M), variance that grows with the history.
template <class B>
Reservoir temporal_resample(const B& bridge, const typename B::Surface& cur_s, const Reservoir& cur,
                            const typename B::Surface& prev_s, const Reservoir& prev, int64_t prev_light_before,
                            BiasCorrection bias_correction, Rng& rng) {
    // p-hat of the history's sample at the current surface.
    const float prev_here = prev.light != k_invalid_light ? bridge.target_pdf(cur_s, prev.light, prev.uv) : 0.f;
    ReservoirBuilder b;
    if (bias_correction == BiasCorrection::Off) {
        b.combine(cur, cur.target_pdf, 0.5f);
        b.combine(prev, prev_here, rng.uniform());
        return sanitized(b.finalize(1.0, std::max(b.r.m, 1e-6f)));
    }
    auto prev_domain_target = [&](int64_t prev_light, Vec2 uv) -> double {
        if (prev_light < 0) return 0.0;
        return bias_correction == BiasCorrection::RayTraced
                   ? bridge.visible_target_pdf(prev_s, uint32_t(prev_light), uv)
                   : bridge.target_pdf(prev_s, uint32_t(prev_light), uv);
    };
    const double mc = cur.m, mp = prev.m;
    // Current sample: m_c = M_c p_c / (M_c p_c + M_p p_p).
    double mis_c = 0.0;
    if (cur.light != k_invalid_light) {
        const double pc = cur.target_pdf;
        const double pp = prev_domain_target(bridge.previous_light(cur.light), cur.uv);
        mis_c = mis::balance(mc * pc, mc * pc + mp * pp);
    }
    // History sample: m_p = M_p p_p / (M_c p_c + M_p p_p), p_c its target here.
    double mis_p = 0.0;
    if (prev.light != k_invalid_light && prev_here > 0.f) {
        const double pp = prev_domain_target(prev_light_before, prev.uv);
        const double pc = prev_here;
        mis_p = mis::balance(mp * pp, mc * pc + mp * pp);
    }
    b.combine_mis(cur, cur.target_pdf, mis_c, 0.5f);
    b.combine_mis(prev, prev_here, mis_p, rng.uniform());
    return sanitized(b.finalize(1.0, 1.0));
}

// ---- Spatial ------------------------------------------------------------------------------------

// A neighbour that passed the screen-space tests: its surface handle for B::neighbour() and its
// reservoir (pixel offsets already carried).
struct SpatialCandidate {
    uint64_t handle = 0;
    Reservoir r;
};

// The per-pixel counts a resampling step reports to the frame statistics.
struct SpatialOutcome {
    Reservoir r;
    uint32_t neighbours = 0;  // candidates combined (accepted neighbours)
};

namespace resampling_detail {

// Pairwise MIS (Bitterli 2022, ch. 9; RTXDI_DISpatialResamplingWithPairwiseMIS): each neighbour i
// against the centre c alone, k = neighbours requested:
//   m_i(x) = (1/j) k M_i p_i(x) / (k M_i p_i(x) + M_c p_c(x)),   m_c(x) = (1/j) sum_i (1 - that at x),
// j = neighbours used. 4 target evaluations per neighbour instead of Basic's (1 + n)^2; assumes
// visibility like Basic. Deviation: the output M is the sum of the M used, where RTXDI scales each
// neighbour's M by min(q1/q0, 1)^8 of the two samples; that confidence depends on the samples it
// later weights and measured +0.9 % bias (z = 7.7) after temporal + spatial reuse on the
// occlusion-free scene of tests/restir/test_unbiased.py; the plain sum is unbiased there.
template <class B>
Reservoir spatial_pairwise(const B& bridge, const typename B::Surface& center_s, const Reservoir& center,
                           const SpatialCandidate* cand, const float* here, uint32_t na, uint32_t requested, Rng& rng) {
    const double k = std::max(1u, requested);
    const double mc = center.m;
    const bool center_ok = center.light != k_invalid_light;
    // Centre sample at the centre surface (re-evaluated, as RTXDI does).
    const double pc_yc = center_ok ? bridge.target_pdf(center_s, center.light, center.uv) : 0.0;
    ReservoirBuilder b;
    double canonical = 0.0, m_out = center.m;
    uint32_t used = 0;
    for (uint32_t a = 0; a < na; ++a) {
        const Reservoir& nr = cand[a].r;
        if (!(nr.m > 0.f)) continue;
        const typename B::Surface ns = bridge.neighbour(cand[a].handle);
        const bool n_ok = nr.light != k_invalid_light;
        const double pn_yn = n_ok ? bridge.target_pdf(ns, nr.light, nr.uv) : 0.0;
        const double pc_yn = n_ok ? double(here[a]) : 0.0;
        const double pn_yc = center_ok ? bridge.target_pdf(ns, center.light, center.uv) : 0.0;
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

}  // namespace resampling_detail

// Resamples the centre reservoir with the accepted neighbours cand[0, na) of the `requested`
// ones (RTXDI_DISpatialResampling; Bitterli et al. 2020, sec. 4):
//  - Off: 1/M normalisation;
//  - Pairwise: pairwise MIS against the centre;
//  - Basic / RayTraced with at most 3 neighbours (the default 1): the generalized balance heuristic
//    per candidate, as temporal_resample, (1 + n)^2 target evaluations, RayTraced with the
//    neighbours' visibility;
//  - more neighbours (the disocclusion boost, up to 32): RTXDI's MIS after selection (pi / piSum).
// The centre's own target is unshadowed in every scheme, as in RTXDI.
template <class B>
SpatialOutcome spatial_resample(const B& bridge, const typename B::Surface& center_s, const Reservoir& center,
                                const SpatialCandidate* cand, uint32_t na, uint32_t requested, BiasCorrection bc,
                                Rng& rng) {
    using Surface = typename B::Surface;
    constexpr uint32_t k_max_candidates = 32;
    na = std::min(na, k_max_candidates);
    // p-hat of each neighbour's sample at the centre.
    float here[k_max_candidates];
    for (uint32_t a = 0; a < na; ++a)
        here[a] = cand[a].r.light != k_invalid_light ? bridge.target_pdf(center_s, cand[a].r.light, cand[a].r.uv) : 0.f;
    SpatialOutcome out;
    out.neighbours = na;
    if (bc == BiasCorrection::Pairwise) {
        out.r = resampling_detail::spatial_pairwise(bridge, center_s, center, cand, here, na, requested, rng);
        return out;
    }
    ReservoirBuilder b;
    if (bc != BiasCorrection::Off && na <= 3) {
        const uint32_t nd = na + 1;  // domain 0 = centre
        std::optional<Surface> ns[3];
        for (uint32_t k = 0; k < na; ++k) ns[k].emplace(bridge.neighbour(cand[k].handle));
        // Target of sample (light, uv) in neighbour domain j >= 1, with its visibility for Ray traced.
        auto q_of = [&](uint32_t j, uint32_t light, Vec2 uv) -> double {
            const Surface& s = *ns[j - 1];
            return bc == BiasCorrection::RayTraced ? bridge.visible_target_pdf(s, light, uv)
                                                   : bridge.target_pdf(s, light, uv);
        };
        const float ms[4] = {center.m, na > 0 ? cand[0].r.m : 0.f, na > 1 ? cand[1].r.m : 0.f,
                             na > 2 ? cand[2].r.m : 0.f};
        for (uint32_t i = 0; i < nd; ++i) {
            const Reservoir& ri = i == 0 ? center : cand[i - 1].r;
            const float here_i = i == 0 ? center.target_pdf : here[i - 1];
            mis::BalanceSum w;
            if (ri.light != k_invalid_light && here_i > 0.f) {
                for (uint32_t j = 0; j < nd; ++j)
                    w.add(double(ms[j]), (j == 0) ? double(here_i) : q_of(j, ri.light, ri.uv), j == i);
            }
            b.combine_mis(ri, here_i, w.weight(), i == 0 ? 0.5f : rng.uniform());
        }
        out.r = sanitized(b.finalize(1.0, 1.0));
        return out;
    }
    int selected = -1;  // -1 = centre, else index into cand
    b.combine(center, center.target_pdf, 0.5f);
    for (uint32_t k = 0; k < na; ++k)
        if (b.combine(cand[k].r, here[k], rng.uniform())) selected = int(k);
    if (bc == BiasCorrection::Off || b.r.light == k_invalid_light) {
        out.r = sanitized(b.finalize(1.0, std::max(b.r.m, 1e-6f)));
        return out;
    }
    // Sum of p-hat of the selected sample over every domain that took part.
    mis::SelectionMis sel(double(b.r.target_pdf), double(center.m), selected < 0);
    for (uint32_t k = 0; k < na; ++k) {
        const Surface s = bridge.neighbour(cand[k].handle);
        const float ps = bc == BiasCorrection::RayTraced ? bridge.visible_target_pdf(s, b.r.light, b.r.uv)
                                                         : bridge.target_pdf(s, b.r.light, b.r.uv);
        sel.add(double(ps), double(cand[k].r.m), int(k) == selected);
    }
    out.r = sanitized(b.finalize(sel.pi, sel.pi_sum));
    return out;
}

// ---- Fused spatiotemporal -----------------------------------------------------------------------

// Resamples the pixel's initial reservoir `cur` with previous-frame reservoirs cand[0, nd) (the
// temporal one first, when found; lights translated to this frame, M capped), each found on the
// previous-frame surface B::previous(handle) (RTXDI_DISpatioTemporalResampling). Off: 1/M.
// Otherwise RTXDI's MIS after selection, pi / sum_i M_i p_i(y), each previous domain's p_i on its
// previous surface with the previous frame's lights; RayTraced times its visibility there.
template <class B>
Reservoir spatiotemporal_resample(const B& bridge, const typename B::Surface& cur_s, const Reservoir& cur,
                                  const SpatialCandidate* cand, uint32_t nd, BiasCorrection bc, Rng& rng) {
    ReservoirBuilder b;
    b.combine(cur, cur.target_pdf, 0.5f);
    int selected = -1;
    for (uint32_t k = 0; k < nd; ++k) {
        const Reservoir& r = cand[k].r;
        const float here = r.light != k_invalid_light ? bridge.target_pdf(cur_s, r.light, r.uv) : 0.f;
        if (b.combine(r, here, rng.uniform())) selected = int(k);
    }
    if (bc == BiasCorrection::Off || b.r.light == k_invalid_light)
        return sanitized(b.finalize(1.0, std::max(b.r.m, 1e-6f)));
    mis::SelectionMis sel(double(b.r.target_pdf), double(cur.m), selected < 0);
    const int64_t prev_light = bridge.previous_light(b.r.light);
    for (uint32_t k = 0; k < nd; ++k) {
        double ps = 0.0;
        if (prev_light >= 0) {
            const typename B::Surface s = bridge.previous(cand[k].handle);
            ps = bc == BiasCorrection::RayTraced ? bridge.visible_target_pdf(s, uint32_t(prev_light), b.r.uv)
                                                 : bridge.target_pdf(s, uint32_t(prev_light), b.r.uv);
        }
        sel.add(ps, double(cand[k].r.m), int(k) == selected);
    }
    return sanitized(b.finalize(sel.pi, sel.pi_sum));
}

// ---- Shading ------------------------------------------------------------------------------------

// What the shading pass does about the shaded sample's visibility.
enum class FinalVisibility : uint8_t {
    Unshadowed,    // no ray: final visibility off, or a light that casts no shadow
    ReuseVisible,  // the visibility stored with the sample, reused (age and distance within limits)
    ReuseOccluded,
    Trace,  // trace a shadow ray
};

// RTXDI_ShadeSurface's visibility choice for a valid sample of a shadow-casting (or not) light.
inline FinalVisibility final_visibility(const Reservoir& r, bool casts_shadow, const ShadingParams& sh) {
    if (!sh.enable_final_visibility || !casts_shadow) return FinalVisibility::Unshadowed;
    const float dist = std::sqrt(float(r.dist_x) * r.dist_x + float(r.dist_y) * r.dist_y);
    if (sh.reuse_final_visibility && r.age > 0 && r.age <= sh.final_visibility_max_age &&
        dist < sh.final_visibility_max_distance)
        return r.visible ? FinalVisibility::ReuseVisible : FinalVisibility::ReuseOccluded;
    return FinalVisibility::Trace;
}

// The reservoir after a traced final-visibility ray: the result stored for reuse, age and offset
// reset (the ray was traced here, now).
inline void store_visibility(Reservoir& r, bool occluded) {
    r.visible = occluded ? 0 : 1;
    r.age = 0;
    r.dist_x = r.dist_y = 0;
}

// The reservoir written back for the next frame once its sample is known occluded: with
// discard_invisible_samples (and not decoupled shading) its sample is dropped and M kept, as
// RTXDI does, so the next frame's resampling still counts the candidates it stood for.
inline Reservoir after_occlusion(Reservoir r, const ShadingParams& sh) {
    if (sh.discard_invisible_samples && !sh.decoupled_shading) {
        r.light = k_invalid_light;
        r.ucw = 0.f;
        r.target_pdf = 0.f;
    }
    return r;
}

}  // namespace restir
