// Accumulation film (see film.h).
#include "restir/render/film.h"

#include <algorithm>
#include <limits>

#include "restir/core/sanitize.h"

namespace restir {

Film::Film(uint32_t width, uint32_t height) : m_width(width), m_height(height) {
    const uint64_t n = num_pixels();
    m_rgba.assign(n * 4, 0.f);
    m_depth.assign(n, 0.f);
    m_normal.assign(n * 3, 0.f);
    m_albedo.assign(n * 3, 0.f);
    m_count.assign(n, 0);
}

void Film::clear() {
    std::fill(m_rgba.begin(), m_rgba.end(), 0.f);
    std::fill(m_depth.begin(), m_depth.end(), 0.f);
    std::fill(m_normal.begin(), m_normal.end(), 0.f);
    std::fill(m_albedo.begin(), m_albedo.end(), 0.f);
    std::fill(m_count.begin(), m_count.end(), 0u);
}

void Film::add(uint64_t p, const PixelSample& s) {
    const Vec3 c = ensure_finite(s.rgb);
    m_rgba[4 * p + 0] += c.x;
    m_rgba[4 * p + 1] += c.y;
    m_rgba[4 * p + 2] += c.z;
    m_rgba[4 * p + 3] += ensure_finite(s.alpha);
    m_depth[p] += is_finite(s.depth) ? s.depth : k_background_depth;
    const Vec3 n = ensure_finite(s.normal), a = ensure_finite(s.albedo);
    m_normal[3 * p + 0] += n.x; m_normal[3 * p + 1] += n.y; m_normal[3 * p + 2] += n.z;
    m_albedo[3 * p + 0] += a.x; m_albedo[3 * p + 1] += a.y; m_albedo[3 * p + 2] += a.z;
    m_count[p] += 1;
}

uint32_t Film::min_samples() const {
    if (m_count.empty()) return 0;
    return *std::min_element(m_count.begin(), m_count.end());
}

namespace {
template <int C>
void average(const std::vector<float>& sums, const std::vector<uint32_t>& count, float* out, float empty) {
    const uint64_t n = count.size();
    for (uint64_t p = 0; p < n; ++p) {
        const float inv = count[p] > 0 ? 1.f / float(count[p]) : 0.f;
        for (int k = 0; k < C; ++k) {
            const float v = count[p] > 0 ? sums[C * p + k] * inv : empty;
            // NaN -> 0; an overflowed sum saturates at the largest float instead of turning black.
            out[C * p + k] = is_finite(v) ? v : (v > 0.f ? 3.4e38f : (v < 0.f ? -3.4e38f : 0.f));
        }
    }
}
}  // namespace

void Film::read_combined(float* rgba) const { average<4>(m_rgba, m_count, rgba, 0.f); }
void Film::read_depth(float* z) const { average<1>(m_depth, m_count, z, k_background_depth); }
void Film::read_normal(float* xyz) const { average<3>(m_normal, m_count, xyz, 0.f); }
void Film::read_albedo(float* rgb) const { average<3>(m_albedo, m_count, rgb, 0.f); }

}  // namespace restir
