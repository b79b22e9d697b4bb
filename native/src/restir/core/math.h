// Small vector math for the core: Vec2/Vec3, orthonormal frames and affine transforms.
// Plain structs with inline free functions; no SIMD types, Embree does the heavy lifting.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace restir {

constexpr float k_pi = 3.14159265358979323846f;
constexpr float k_inv_pi = 0.31830988618379067154f;
constexpr float k_two_pi = 6.28318530717958647692f;
constexpr float k_four_pi = 12.5663706143591729539f;

struct Vec2 {
    float x = 0.f, y = 0.f;
};

struct Vec3 {
    float x = 0.f, y = 0.f, z = 0.f;
    constexpr Vec3() = default;
    constexpr Vec3(float a, float b, float c) : x(a), y(b), z(c) {}
    explicit constexpr Vec3(float s) : x(s), y(s), z(s) {}
    float operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
    float& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }
};

inline Vec3 operator+(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline Vec3 operator-(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline Vec3 operator-(Vec3 a) { return {-a.x, -a.y, -a.z}; }
inline Vec3 operator*(Vec3 a, Vec3 b) { return {a.x * b.x, a.y * b.y, a.z * b.z}; }
inline Vec3 operator*(Vec3 a, float s) { return {a.x * s, a.y * s, a.z * s}; }
inline Vec3 operator*(float s, Vec3 a) { return {a.x * s, a.y * s, a.z * s}; }
inline Vec3 operator/(Vec3 a, float s) { return a * (1.f / s); }
inline Vec3& operator+=(Vec3& a, Vec3 b) {
    a = a + b;
    return a;
}
inline Vec3& operator-=(Vec3& a, Vec3 b) {
    a = a - b;
    return a;
}
inline Vec3& operator*=(Vec3& a, float s) {
    a = a * s;
    return a;
}
inline Vec3& operator*=(Vec3& a, Vec3 b) {
    a = a * b;
    return a;
}

inline float dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline Vec3 cross(Vec3 a, Vec3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
inline float length_sq(Vec3 a) { return dot(a, a); }
inline float length(Vec3 a) { return std::sqrt(dot(a, a)); }
inline float max_abs(Vec3 a) { return std::max(std::fabs(a.x), std::max(std::fabs(a.y), std::fabs(a.z))); }
inline float max_comp(Vec3 a) { return std::max(a.x, std::max(a.y, a.z)); }
inline Vec3 vmin(Vec3 a, Vec3 b) { return {std::min(a.x, b.x), std::min(a.y, b.y), std::min(a.z, b.z)}; }
inline Vec3 vmax(Vec3 a, Vec3 b) { return {std::max(a.x, b.x), std::max(a.y, b.y), std::max(a.z, b.z)}; }
inline bool is_black(Vec3 a) { return a.x == 0.f && a.y == 0.f && a.z == 0.f; }

// Normalises, returning `fallback` for zero or non-finite input instead of NaN (Cycles'
// compute_normal rule).
inline Vec3 safe_normalize(Vec3 a, Vec3 fallback = Vec3(0.f, 0.f, 1.f)) {
    const float l2 = dot(a, a);
    if (!(l2 > 0.f) || !(l2 < 3.0e38f)) return fallback;
    return a * (1.f / std::sqrt(l2));
}

// Rec.709 luminance of linear RGB (the RTXDI runtime's RTXDI_Luminance weights).
inline float luminance(Vec3 c) { return 0.2126f * c.x + 0.7152f * c.y + 0.0722f * c.z; }

// Mean of the three channels: the scalar every light-selection weight and resampling target uses
// (Cycles' light tree weighs emitters by average(emission) too). Luminance picks a blue light
// 0.07 / 0.33 as often as the image's blue channel needs, and relMSE is measured per channel.
inline float channel_mean(Vec3 c) { return (c.x + c.y + c.z) * (1.f / 3.f); }

inline float clampf(float v, float lo, float hi) { return std::min(hi, std::max(lo, v)); }
inline float sqr(float v) { return v * v; }
inline float safe_sqrt(float v) { return std::sqrt(std::max(v, 0.f)); }

// Orthonormal basis around n (Duff et al. 2017, "Building an Orthonormal Basis, Revisited").
struct Frame {
    Vec3 t, b, n;
    static Frame from_normal(Vec3 n) {
        const float sign = std::copysign(1.f, n.z);
        const float a = -1.f / (sign + n.z);
        const float bb = n.x * n.y * a;
        Frame f;
        f.t = Vec3(1.f + sign * n.x * n.x * a, sign * bb, -sign * n.x);
        f.b = Vec3(bb, sign + n.y * n.y * a, -n.y);
        f.n = n;
        return f;
    }
    Vec3 to_local(Vec3 v) const { return {dot(v, t), dot(v, b), dot(v, n)}; }
    Vec3 to_world(Vec3 v) const { return t * v.x + b * v.y + n * v.z; }
};

// Affine 3x4 transform, row-major: p' = M[0..2][0..2] * p + M[.][3].
struct Transform {
    float m[3][4] = {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}};

    Vec3 point(Vec3 p) const {
        return {m[0][0] * p.x + m[0][1] * p.y + m[0][2] * p.z + m[0][3],
                m[1][0] * p.x + m[1][1] * p.y + m[1][2] * p.z + m[1][3],
                m[2][0] * p.x + m[2][1] * p.y + m[2][2] * p.z + m[2][3]};
    }
    Vec3 vector(Vec3 v) const {
        return {m[0][0] * v.x + m[0][1] * v.y + m[0][2] * v.z, m[1][0] * v.x + m[1][1] * v.y + m[1][2] * v.z,
                m[2][0] * v.x + m[2][1] * v.y + m[2][2] * v.z};
    }
    Vec3 column(int c) const { return {m[0][c], m[1][c], m[2][c]}; }
    float det3() const {
        return m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0]) +
               m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    }
    // Inverse (for normals: transform by the transpose of the inverse). Returns false when singular.
    bool inverse(Transform& out) const;
};

}  // namespace restir
