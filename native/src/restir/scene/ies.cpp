// IES profile lookup (see ies.h).
#include "restir/scene/ies.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>

namespace restir {

namespace {

// Catmull-Rom through b (x = 0) and c (x = 1), the cubic Cycles interpolates IES tables with.
float cubic(float a, float b, float c, float d, float x) {
    return 0.5f * (((d + 3.f * (b - c) - a) * x + (2.f * a - 5.f * b + 4.f * c - d)) * x + (c - a)) * x + b;
}

bool increasing(const std::vector<float>& a) {
    for (size_t i = 0; i < a.size(); ++i) {
        if (!std::isfinite(a[i])) return false;
        if (i > 0 && !(a[i] > a[i - 1])) return false;
    }
    return true;
}

}  // namespace

IesProfile::IesProfile(std::vector<float> h_angles, std::vector<float> v_angles, std::vector<float> values)
    : m_h(std::move(h_angles)), m_v(std::move(v_angles)), m_values(std::move(values)) {
    if (m_h.size() < 2 || m_v.size() < 2) throw std::invalid_argument("IES profile: at least 2 angles each way");
    if (!increasing(m_h) || !increasing(m_v)) throw std::invalid_argument("IES profile: angles must increase");
    if (m_values.size() != m_h.size() * m_v.size())
        throw std::invalid_argument("IES profile: values must hold h_count * v_count entries");
    for (float x : m_values)
        if (!std::isfinite(x) || x < 0.f) throw std::invalid_argument("IES profile: values must be finite and >= 0");
    uint64_t h = 1469598103934665603ull;
    auto mix = [&h](const std::vector<float>& a) {
        for (float x : a) {
            uint32_t bits;
            std::memcpy(&bits, &x, 4);
            h = (h ^ bits) * 1099511628211ull;
        }
        h = (h ^ a.size()) * 1099511628211ull;
    };
    mix(m_h);
    mix(m_v);
    mix(m_values);
    m_hash = h;
    // Mean over the sphere: midpoint rule in (cos v, h), fine enough for selection weights.
    constexpr int nz = 128, nh = 128;
    double sum = 0.0;
    for (int i = 0; i < nz; ++i) {
        const float z = -1.f + 2.f * (float(i) + 0.5f) / float(nz);
        const float r = std::sqrt(std::max(0.f, 1.f - z * z));
        for (int j = 0; j < nh; ++j) {
            const float phi = 2.f * k_pi * (float(j) + 0.5f) / float(nh);
            sum += eval(Vec3(r * std::cos(phi), r * std::sin(phi), z));
        }
    }
    m_mean = float(sum / double(nz * nh));
}

float IesProfile::column(uint32_t h, uint32_t v, float v_frac) const {
    const uint32_t nv = uint32_t(m_v.size());
    const float* c = &m_values[size_t(h) * nv];
    // Below the first v the column is taken as symmetric about it (Cycles' assumption at the pole).
    const float a = c[v == 0 ? 1 : v - 1];
    // The upper end is clamped (its last value repeated), as Blender 5.0's Cycles does: measured
    // against it, a 0..90 degree table matches this within 1 % where zeros would be 5-9 % bright.
    const float d = c[std::min(v + 2, nv - 1)];
    return cubic(a, c[v], c[v + 1], d, v_frac);
}

float IesProfile::eval(Vec3 dir) const {
    const float len = length(dir);
    if (!(len > 0.f) || !std::isfinite(len)) return 0.f;
    const Vec3 d = dir / len;
    const float v = std::acos(std::clamp(-d.z, -1.f, 1.f));
    const float h = std::atan2(d.x, d.y) + k_pi;
    if (v < m_v.front() || v >= m_v.back() || h < m_h.front() || h >= m_h.back()) return 0.f;
    const uint32_t nh = uint32_t(m_h.size()), nv = uint32_t(m_v.size());
    uint32_t hi = 0, vi = 0;
    while (hi + 2 < nh && m_h[hi + 1] < h) ++hi;
    while (vi + 2 < nv && m_v[vi + 1] < v) ++vi;
    const float hf = (h - m_h[hi]) / (m_h[hi + 1] - m_h[hi]);
    const float vf = (v - m_v[vi]) / (m_v[vi + 1] - m_v[vi]);
    // Along h the end columns are repeated past the ends (0 and 2 pi), not wrapped around the
    // circle: fitted to Blender 5.0's Cycles on a profile asymmetric across the seam (a 96 x 96
    // map of its IES factor: wrapping is up to 8.8 % off there, zeros 7 %, repeating 2 %).
    const float a = column(hi == 0 ? 0 : hi - 1, vi, vf);
    const float b = column(hi, vi, vf);
    const float c = column(hi + 1, vi, vf);
    const float e = column(std::min(hi + 2, nh - 1), vi, vf);
    return std::max(cubic(a, b, c, e, hf), 0.f);
}

}  // namespace restir
