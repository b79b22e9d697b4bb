// DI reservoirs: streaming weighted reservoir sampling (Alg. 3 of Bitterli et al. 2020),
// combination and finalisation, in RTXDI's formulation (docs/rtxdi-notes.md): a reservoir stores a
// *reference* to its sample (light index + primary-sample uv), the unbiased contribution weight
// W (`ucw`), the target pdf at the owning surface and the confidence M.
//
// Deviations from the SDK, on purpose:
// - The running weight sum is a double while streaming (ReservoirBuilder); float32 saturates at
//   2^24 unit weights and loses dim lights next to bright ones (docs/robustness-notes.md).
// - uv is kept in float32, not 16-bit fixed point, so a sample re-created at another receiver
//   is exactly the same point.
// - A candidate's weight is rejected (treated as 0) if it is NaN, Inf or negative, instead of
//   poisoning the whole sum.
#pragma once

#include <algorithm>
#include <cstdint>

#include "restir/core/math.h"
#include "restir/core/sanitize.h"

namespace restir {

constexpr uint32_t k_invalid_light = 0xffffffffu;
constexpr float k_max_m = 16383.f;  // RTXDI packs M in 14 bits; we clamp the same way

struct Reservoir {
    uint32_t light = k_invalid_light;  // light index in the current frame's list
    Vec2 uv;                           // primary-sample coordinates of the point on the light
    float ucw = 0.f;                   // unbiased contribution weight W ("inverse pdf")
    float target_pdf = 0.f;            // p-hat of the sample at the owning surface
    float m = 0.f;                     // confidence (number of candidates represented)
    uint8_t age = 0;                   // frames since visibility was computed
    uint8_t visible = 1;               // stored final visibility (for reuse)
    int8_t dist_x = 0, dist_y = 0;     // pixel offset to where the visibility was computed

    bool valid() const { return light != k_invalid_light && ucw > 0.f; }
};

inline Reservoir empty_reservoir() { return Reservoir{}; }

// Drops NaN/Inf weights as RTXDI_UnpackDIReservoir does; clamps M.
inline Reservoir sanitized(Reservoir r) {
    if (!is_finite(r.ucw) || !is_finite(r.target_pdf) || r.ucw < 0.f || r.target_pdf < 0.f) {
        r.light = k_invalid_light;
        r.ucw = 0.f;
        r.target_pdf = 0.f;
    }
    if (!is_finite(r.m) || r.m < 0.f) r.m = 0.f;
    if (r.m > k_max_m) r.m = k_max_m;
    return r;
}

// Accumulates candidates into a reservoir with a double-precision weight sum.
struct ReservoirBuilder {
    Reservoir r;
    double weight_sum = 0.0;

    // Streams one candidate with RIS weight `w` (target / source pdf, MIS-weighted). The
    // candidate is selected with probability w / weight_sum. Returns true if selected.
    bool stream(uint32_t light, Vec2 uv, float target_pdf, double w, float u) {
        r.m += 1.f;
        if (!(w > 0.0) || !is_finite(w)) return false;
        weight_sum += w;
        if (double(u) * weight_sum < w) {
            r.light = light;
            r.uv = uv;
            r.target_pdf = target_pdf;
            return true;
        }
        return false;
    }

    // Combines an existing reservoir `in` whose sample has target pdf `target_here` at this
    // builder's surface. Weight = target_here * W_in * M_in (RTXDI_CombineDIReservoirs). The
    // first reservoir of a pass is combined with u = 0.5, as in the SDK.
    bool combine(const Reservoir& in, float target_here, float u) { return combine_mis(in, target_here, in.m, u); }

    // Combines `in` with an explicit MIS weight: weight = mis * target_here * W_in (the
    // generalized balance heuristic applied per candidate, Lin et al. 2022 GRIS); finalize(1, 1).
    bool combine_mis(const Reservoir& in, float target_here, double mis, float u) {
        const double w = mis * double(target_here) * double(in.ucw);
        r.m += in.m;
        if (!(w > 0.0) || !is_finite(w) || in.light == k_invalid_light) return false;
        weight_sum += w;
        if (double(u) * weight_sum < w) {
            const float m = r.m;
            r = in;
            r.m = m;
            r.target_pdf = target_here;
            return true;
        }
        return false;
    }

    // W = weight_sum * numerator / (target_pdf * denominator); zero denominators give W = 0.
    // 1/M normalisation: (1, M). MIS-like: (p_i(y), sum_j p_j(y) M_j). Plain MIS-RIS: (1, 1).
    Reservoir finalize(double numerator, double denominator) {
        const double den = double(r.target_pdf) * denominator;
        double w = (den > 0.0 && is_finite(den)) ? weight_sum * numerator / den : 0.0;
        if (!(w > 0.0) || !is_finite(w) || w > 3.0e38) w = 0.0;
        r.ucw = float(w);
        if (r.ucw <= 0.f) {
            r.light = k_invalid_light;
            r.target_pdf = 0.f;
        }
        r.m = std::min(r.m, k_max_m);
        return r;
    }
};

}  // namespace restir
