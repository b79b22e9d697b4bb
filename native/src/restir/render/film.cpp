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

void Film::enable_light_passes(bool on) { m_passes.resize(on ? num_pixels() : 0); }

void Film::read_light_pass(LightPass pass, float* rgb) const { m_passes.read(pass, m_count.data(), 0, rgb); }

void Film::enable_light_groups(uint32_t count) { m_groups.resize(num_pixels(), count); }

void Film::read_light_group(uint32_t group, float* rgb) const {
    if (group >= m_groups.groups())
        std::fill(rgb, rgb + 3 * num_pixels(), 0.f);
    else
        m_groups.read(group, m_count.data(), 0, rgb);
}

void Film::clear() {
    std::fill(m_rgba.begin(), m_rgba.end(), 0.f);
    std::fill(m_depth.begin(), m_depth.end(), 0.f);
    std::fill(m_normal.begin(), m_normal.end(), 0.f);
    std::fill(m_albedo.begin(), m_albedo.end(), 0.f);
    std::fill(m_count.begin(), m_count.end(), 0u);
    m_passes.clear();
    m_groups.clear();
}

void Film::add(uint64_t p, const PixelSample& s) {
    const Vec3 c = ensure_finite(s.rgb);
    m_rgba[4 * p + 0] += c.x;
    m_rgba[4 * p + 1] += c.y;
    m_rgba[4 * p + 2] += c.z;
    m_rgba[4 * p + 3] += ensure_finite(s.alpha);
    m_depth[p] += is_finite(s.depth) ? s.depth : k_background_depth;
    const Vec3 n = ensure_finite(s.normal), a = ensure_finite(s.albedo);
    m_normal[3 * p + 0] += n.x;
    m_normal[3 * p + 1] += n.y;
    m_normal[3 * p + 2] += n.z;
    m_albedo[3 * p + 0] += a.x;
    m_albedo[3 * p + 1] += a.y;
    m_albedo[3 * p + 2] += a.z;
    m_count[p] += 1;
    if (m_passes.enabled()) m_passes.add(p, s.passes);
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

// ---- Light passes ------------------------------------------------------------------------------

void LightPassFilm::resize(uint64_t num_pixels) {
    m_sum.assign(num_pixels * k_floats, 0.f);
    m_sum.shrink_to_fit();
}

void LightPassFilm::clear() { std::fill(m_sum.begin(), m_sum.end(), 0.f); }

void LightPassFilm::add(uint64_t p, const LightPassSample& s) {
    float* d = &m_sum[k_floats * p];
    const Vec3 v[6] = {s.emission, s.environment, s.diffuse, s.diffuse_color, s.glossy, s.glossy_color};
    for (int k = 0; k < 6; ++k) {
        const Vec3 c = ensure_finite(v[k]);
        d[3 * k + 0] += c.x;
        d[3 * k + 1] += c.y;
        d[3 * k + 2] += c.z;
    }
    d[18] += ensure_finite(s.lit);
    d[19] += ensure_finite(s.unshadowed);
}

void LightPassFilm::read(LightPass pass, const uint32_t* counts, uint32_t count, float* rgb) const {
    const uint64_t n = m_sum.size() / k_floats;
    auto clean = [](double v) { return is_finite(v) ? float(std::clamp(v, -3.4e38, 3.4e38)) : 0.f; };
    for (uint64_t p = 0; p < n; ++p) {
        const float* d = &m_sum[k_floats * p];
        const uint32_t c = counts ? counts[p] : count;
        const double inv = c > 0 ? 1.0 / c : 0.0;
        float* o = rgb + 3 * p;
        switch (pass) {
            case LightPass::Emission:
            case LightPass::Environment:
            case LightPass::DiffuseColor:
            case LightPass::GlossyColor: {
                const int k = int(pass);
                for (int i = 0; i < 3; ++i) o[i] = clean(d[3 * k + i] * inv);
                break;
            }
            case LightPass::DiffuseDirect:
            case LightPass::GlossyDirect: {
                // Coloured light over colour: the mean's ratio, 0 where the lobe has no colour.
                const int k = int(pass);
                for (int i = 0; i < 3; ++i) {
                    const double col = d[3 * (k + 1) + i];
                    o[i] = col > 1e-8 * std::max(1u, c) ? clean(d[3 * k + i] / col) : 0.f;
                }
                break;
            }
            case LightPass::Shadow: {
                const double un = d[19];
                // Not clamped at 1: with reuse the numerator is a different sample than the
                // denominator, so the open reads 1 on average, a little above or below per pixel.
                const float v = un > 0.0 ? clean(std::max(0.0, d[18] / un)) : 1.f;
                o[0] = o[1] = o[2] = v;
                break;
            }
        }
    }
}

// ---- Light groups ------------------------------------------------------------------------------

void LightGroupFilm::resize(uint64_t num_pixels, uint32_t groups) {
    m_pixels = num_pixels;
    m_groups = groups;
    m_sum.assign(num_pixels * groups * 3, 0.f);
    m_sum.shrink_to_fit();
}

void LightGroupFilm::clear() { std::fill(m_sum.begin(), m_sum.end(), 0.f); }

void LightGroupFilm::add(uint64_t p, uint32_t group, const Vec3& rgb) {
    if (group >= m_groups) return;
    const Vec3 c = ensure_finite(rgb);
    float* d = &m_sum[(p * m_groups + group) * 3];
    d[0] += c.x;
    d[1] += c.y;
    d[2] += c.z;
}

void LightGroupFilm::add_all(uint64_t p, const Vec3* per_group) {
    for (uint32_t g = 0; g < m_groups; ++g) add(p, g, per_group[g]);
}

void LightGroupFilm::read(uint32_t group, const uint32_t* counts, uint32_t count, float* rgb) const {
    auto clean = [](double v) { return is_finite(v) ? float(std::clamp(v, -3.4e38, 3.4e38)) : 0.f; };
    for (uint64_t p = 0; p < m_pixels; ++p) {
        const uint32_t c = counts ? counts[p] : count;
        const double inv = c > 0 ? 1.0 / c : 0.0;
        for (int k = 0; k < 3; ++k)
            rgb[3 * p + k] = group < m_groups ? clean(m_sum[(p * m_groups + group) * 3 + k] * inv) : 0.f;
    }
}

}  // namespace restir
