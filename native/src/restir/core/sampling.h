// Sampling warps with their pdfs and, where ReSTIR needs to re-create a sample from a hit,
// their inverses; a discrete distribution for power-based light selection; the pixel filter.
// References: pbrt-v4 §A.5 (warps), Shirley & Chiu 1997 (concentric disk), RTXDI
// PolymorphicLight sampleTriangle (triangle warp, kept so light uv samples match the SDK's),
// Vose 1991 (alias method).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

#include "restir/core/math.h"

namespace restir {

// ---- Continuous warps ---------------------------------------------------------------------------

// Cosine-weighted hemisphere around +Z. pdf_sa = cos / pi.
Vec3 sample_cosine_hemisphere(Vec2 u);
inline float cosine_hemisphere_pdf_sa(float cos_theta) { return cos_theta > 0.f ? cos_theta * k_inv_pi : 0.f; }

// Uniform sphere. pdf_sa = 1 / (4 pi).
Vec3 sample_uniform_sphere(Vec2 u);

// Uniform direction in the cone of directions within acos(cos_max) of +Z.
// pdf_sa = 1 / (2 pi (1 - cos_max)).
Vec3 sample_uniform_cone(Vec2 u, float cos_max);
float uniform_cone_pdf_sa(float cos_max);
// The same cone given by 1 - cos_max directly: keeps its precision for tiny cones (a sun of
// 1e-4 rad or a sphere light far away), where cos_max itself rounds to 1 in float.
Vec3 sample_cone_1mc(Vec2 u, float one_minus_cos_max);
inline float cone_pdf_sa_1mc(float one_minus_cos_max) {
    return one_minus_cos_max > 0.f ? 1.f / (k_two_pi * one_minus_cos_max) : 0.f;
}
// 1 - cos of the angle between two unit vectors, exact for small angles (0.5 |a - b|^2).
inline float one_minus_cos_between(Vec3 a, Vec3 b) { return 0.5f * length_sq(a - b); }

// Uniform point on the unit disk (concentric map) and its inverse.
Vec2 sample_concentric_disk(Vec2 u);
Vec2 invert_concentric_disk(Vec2 p);

// Uniform barycentrics (b1, b2) on a triangle, RTXDI's mapping b = (1-sqrt(u), sqrt(u)(1-v),
// sqrt(u) v), and its inverse.
Vec2 sample_uniform_triangle(Vec2 u);
Vec2 invert_uniform_triangle(Vec2 b12);

// Uniform direction in the solid angle a triangle (v0, v1, v2) subtends at p (Arvo 1995, in the
// form of pbrt-v4 §A.5.6): returns the barycentrics (b1, b2) of the point the direction hits and
// sets *solid_angle (pdf_sa = 1 / solid_angle). False when the triangle subtends no solid angle
// (p on its plane, degenerate). The inverse sets *u to the u that maps to direction w (which must
// hit the triangle), false for a degenerate spherical triangle. Computed in double: the sines and cosines of the
// spherical triangle lose float precision long before the triangle is small enough for area sampling to take over.
bool sample_spherical_triangle(Vec3 v0, Vec3 v1, Vec3 v2, Vec3 p, Vec2 u, Vec2* b12, float* solid_angle);
float spherical_triangle_solid_angle(Vec3 v0, Vec3 v1, Vec3 v2, Vec3 p);
bool invert_spherical_triangle(Vec3 v0, Vec3 v1, Vec3 v2, Vec3 p, Vec3 w, Vec2* u);

// Power heuristic (beta = 2) for two strategies, robust to infinities and zeros.
float power_heuristic(float pdf_a, float pdf_b);

// ---- Discrete distribution ----------------------------------------------------------------------

// Alias table over non-negative weights, built in double precision. A defensive mixture
// pmf_i = (1 - eps) w_i / W + eps / N_positive over entries with w_i > 0 keeps every light with
// non-zero power selectable even at power ratios of 1e18 (docs/robustness-notes.md).
// Entries with weight 0, NaN or Inf are never selected (pmf 0).
class DiscreteDistribution {
  public:
    DiscreteDistribution() = default;
    explicit DiscreteDistribution(const std::vector<double>& weights, double defensive_eps = 1e-3);

    bool empty() const { return m_num_positive == 0; }
    uint32_t size() const { return uint32_t(m_pmf.size()); }
    // Selects an index: `u` picks the bucket, `v` the alias acceptance test. Two independent
    // uniforms are needed: a single float has 24 bits, too few to split between a bucket among
    // millions and an acceptance threshold (2^24 buckets at most are reachable through u).
    uint32_t sample(float u, float v, float* pmf) const;
    // sample() in two steps, for callers that overlap the table reads of several draws:
    // bucket(u) (and prefetch_bucket), then resolve(bucket, v) == sample(u, v, nullptr).
    uint32_t bucket(float u) const {
        const uint32_t n = uint32_t(m_prob.size());
        return n == 0 ? 0u : std::min(uint32_t(double(u) * double(n)), n - 1);
    }
    void prefetch_bucket(uint32_t b) const {
        if (b < m_prob.size()) {
            __builtin_prefetch(&m_prob[b]);
            __builtin_prefetch(&m_alias[b]);
        }
    }
    uint32_t resolve(uint32_t b, float v) const {
        if (m_num_positive == 0 || b >= m_prob.size()) return 0;
        return (v < m_prob[b]) ? b : m_alias[b];
    }
    float pmf(uint32_t i) const { return i < m_pmf.size() ? m_pmf[i] : 0.f; }
    double total_weight() const { return m_total; }
    // The table itself (b < size()), for callers that copy it into a flat layout.
    float bucket_prob(uint32_t b) const { return m_prob[b]; }
    uint32_t bucket_alias(uint32_t b) const { return m_alias[b]; }

  private:
    std::vector<float> m_prob;      // alias-table acceptance probability per bucket
    std::vector<uint32_t> m_alias;  // alias index per bucket
    std::vector<float> m_pmf;       // final (mixed) pmf per entry
    uint32_t m_num_positive = 0;
    double m_total = 0.0;
};

// ---- Stratified pixel positions ------------------------------------------------------------------

// Point n of the R2 sequence (Roberts 2018, "The unreasonable effectiveness of quasirandom
// sequences": the 2D Kronecker sequence with the plastic number's powers), rotated modulo 1 by
// `shift` (Cranley-Patterson). With a uniform random shift every point is uniform on [0,1)^2, so
// an estimate that uses any one of them stays unbiased; consecutive points n, n+1, ... are spread
// evenly, so an average over them integrates a pixel's filter with far less error than
// independent points (edges, small highlights, lamps smaller than a pixel).
inline Vec2 r2_point(uint64_t n, Vec2 shift) {
    constexpr double a1 = 0.75487766624669276005;  // 1 / g, g = 1.32471795724474602596
    constexpr double a2 = 0.56984029099805326591;  // 1 / g^2
    // n * a in double modulo 1 (exact to ~1e-7 up to n = 1e9), then the shift.
    const double nd = double(n % 1000000007ull);
    double x = nd * a1 + double(shift.x), y = nd * a2 + double(shift.y);
    x -= std::floor(x);
    y -= std::floor(y);
    // float rounding of a value just below 1 must not reach 1.
    return {std::min(float(x), 0x1.fffffep-1f), std::min(float(y), 0x1.fffffep-1f)};
}

// ---- Pixel filter -------------------------------------------------------------------------------

// Importance sampling of the Blackman-Harris pixel filter for a user filter width (px), as
// Cycles' default film filter: like Cycles, the window spans twice the user width, so offsets
// lie within +-width. width() returns that full support.
// sample() returns an offset from the pixel centre in pixels; each axis is sampled separably.
// Blender's pixel filter types (Cycles' FilterType values).
enum class FilterType : uint32_t { Box = 0, Gaussian = 1, BlackmanHarris = 2 };

class FilterSampler {
  public:
    // Cycles' width semantics: Box spans +-width/2; Gaussian has sigma = width/4 and is cut at
    // +-1.5 width; Blackman-Harris spans +-width.
    explicit FilterSampler(float width_px = 1.5f, FilterType type = FilterType::BlackmanHarris);
    Vec2 sample(Vec2 u) const { return {sample_1d(u.x), sample_1d(u.y)}; }
    float width() const { return m_width; }  // full support in pixels
    FilterType type() const { return m_type; }

  private:
    static constexpr int k_fine = 8192;     // fine inverse-CDF table entries - 1
    static constexpr int k_exact_bins = 8;  // bins at each end inverted exactly
    float sample_1d(float u) const;
    float invert(double u) const;   // exact inverse CDF (table start + safeguarded Newton)
    double window(double t) const;  // filter on t in [0, 1] across the support
    double cdf(double t) const;     // normalised integral of window over [0, t]
    FilterType m_type;
    float m_width;
    std::vector<float> m_inv_cdf;                      // coarse: uniform u -> offset, the Newton start
    std::shared_ptr<const std::vector<float>> m_fine;  // fine: exact offsets at u = k / k_fine
};

}  // namespace restir
