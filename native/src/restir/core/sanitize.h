// Fast-math-safe finiteness tests and the ray/value guards every film write and every Embree call
// goes through (docs/embree.md, Traps; docs/robustness-notes.md, Non-finite values and fast math;
// Cycles util/math_base.h isfinite_safe idea).
#pragma once

#include <cstdint>
#include <cstring>

#include "restir/core/math.h"

namespace restir {

// Bit-pattern tests: std::isfinite is folded to `true` under -ffast-math.
inline bool is_finite(float f) {
    uint32_t u;
    std::memcpy(&u, &f, 4);
    return (u & 0x7f800000u) != 0x7f800000u;
}
inline bool is_finite(double d) {
    uint64_t u;
    std::memcpy(&u, &d, 8);
    return (u & 0x7ff0000000000000ull) != 0x7ff0000000000000ull;
}
inline bool is_finite(Vec3 v) { return is_finite(v.x) && is_finite(v.y) && is_finite(v.z); }

inline float ensure_finite(float f) { return is_finite(f) ? f : 0.f; }
inline Vec3 ensure_finite(Vec3 v) { return {ensure_finite(v.x), ensure_finite(v.y), ensure_finite(v.z)}; }

// Embree treats |x| > 1.844e18 as invalid (RayK::valid); Debian's Embree 3 asserts on it and
// Embree 4 silently misbehaves. We stay well below.
constexpr float k_max_coord = 1.0e18f;

inline bool coord_valid(Vec3 p) { return is_finite(p) && max_abs(p) < k_max_coord; }

// A ray may be traced only if origin and direction are finite and bounded, the direction is
// non-zero, and 0 <= tnear <= tfar with tfar not NaN.
inline bool ray_valid(Vec3 org, Vec3 dir, float tnear, float tfar) {
    if (!coord_valid(org) || !coord_valid(dir)) return false;
    if (!(length_sq(dir) > 0.f)) return false;
    if (!(tnear >= 0.f) || !(tfar >= tnear)) return false;  // also rejects NaN
    return true;
}

// ---- Floating-point error bounds (pbrt-v4 §6.8, "Managing Rounding Error") -------------------
// Half an ulp of 1: the relative rounding error of one float32 operation.
constexpr float k_float_eps = 5.9604645e-08f;  // 2^-24
// gamma(n) = n eps / (1 - n eps) bounds the relative error of n chained float operations.
constexpr float float_gamma(int n) { return float(n) * k_float_eps / (1.f - float(n) * k_float_eps); }

// Neighbouring floats (pbrt-v4 NextFloatUp/Down): step a value by one ulp, so that a point pushed
// off a surface is not rounded back onto it. Infinities and NaN pass through.
inline float next_float_up(float v) {
    if (!is_finite(v) || v == 3.40282347e+38f) return v;
    if (v == -0.f) v = 0.f;
    uint32_t u;
    std::memcpy(&u, &v, 4);
    u = v >= 0.f ? u + 1 : u - 1;
    std::memcpy(&v, &u, 4);
    return v;
}
inline float next_float_down(float v) {
    if (!is_finite(v) || v == -3.40282347e+38f) return v;
    if (v == 0.f) v = -0.f;
    uint32_t u;
    std::memcpy(&u, &v, 4);
    u = v > 0.f ? u - 1 : u + 1;
    std::memcpy(&v, &u, 4);
    return v;
}

}  // namespace restir
