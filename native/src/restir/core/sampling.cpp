// Sampling warps, alias table and pixel-filter sampler (see sampling.h for references).
#include "restir/core/sampling.h"

#include <map>
#include <memory>
#include <mutex>

#include <algorithm>
#include <cmath>

#include "restir/core/sanitize.h"

namespace restir {

Vec3 sample_cosine_hemisphere(Vec2 u) {
    const Vec2 d = sample_concentric_disk(u);
    const float z = safe_sqrt(1.f - d.x * d.x - d.y * d.y);
    return {d.x, d.y, z};
}

Vec3 sample_uniform_sphere(Vec2 u) {
    const float z = 1.f - 2.f * u.x;
    const float r = safe_sqrt(1.f - z * z);
    const float phi = k_two_pi * u.y;
    return {r * std::cos(phi), r * std::sin(phi), z};
}

Vec3 sample_uniform_cone(Vec2 u, float cos_max) { return sample_cone_1mc(u, 1.f - cos_max); }

Vec3 sample_cone_1mc(Vec2 u, float one_minus_cos_max) {
    // Interpolate in 1 - cos to keep precision for tiny cones.
    const float one_minus_cos = u.x * one_minus_cos_max;
    const float cos_t = 1.f - one_minus_cos;
    const float sin_t = safe_sqrt(one_minus_cos * (2.f - one_minus_cos));
    const float phi = k_two_pi * u.y;
    return {sin_t * std::cos(phi), sin_t * std::sin(phi), cos_t};
}

float uniform_cone_pdf_sa(float cos_max) {
    const float solid_angle = k_two_pi * (1.f - cos_max);
    return solid_angle > 0.f ? 1.f / solid_angle : 0.f;
}

Vec2 sample_concentric_disk(Vec2 u) {
    const float ox = 2.f * u.x - 1.f, oy = 2.f * u.y - 1.f;
    if (ox == 0.f && oy == 0.f) return {0.f, 0.f};
    float r, theta;
    if (std::fabs(ox) > std::fabs(oy)) {
        r = ox;
        theta = (k_pi / 4.f) * (oy / ox);
    } else {
        r = oy;
        theta = (k_pi / 2.f) - (k_pi / 4.f) * (ox / oy);
    }
    return {r * std::cos(theta), r * std::sin(theta)};
}

Vec2 invert_concentric_disk(Vec2 p) {
    const float r = std::sqrt(p.x * p.x + p.y * p.y);
    if (r == 0.f) return {0.5f, 0.5f};
    float phi = std::atan2(p.y, p.x);        // (-pi, pi]
    if (phi < -k_pi / 4.f) phi += k_two_pi;  // [-pi/4, 7pi/4)
    float ox, oy;
    if (phi < k_pi / 4.f) {  // right wedge: r = ox
        ox = r;
        oy = ox * phi / (k_pi / 4.f);
    } else if (phi < 3.f * k_pi / 4.f) {  // top: r = oy
        oy = r;
        ox = oy * ((k_pi / 2.f) - phi) / (k_pi / 4.f);
    } else if (phi < 5.f * k_pi / 4.f) {  // left: r = -ox, theta = pi + pi/4 * oy/ox
        ox = -r;
        oy = ox * (phi - k_pi) / (k_pi / 4.f);
    } else {  // bottom: r = -oy
        oy = -r;
        ox = oy * ((k_pi / 2.f) - (phi - k_pi)) / (k_pi / 4.f);
    }
    return {clampf(0.5f * (ox + 1.f), 0.f, 1.f), clampf(0.5f * (oy + 1.f), 0.f, 1.f)};
}

Vec2 sample_uniform_triangle(Vec2 u) {
    const float su = std::sqrt(u.x);
    return {su * (1.f - u.y), su * u.y};
}

Vec2 invert_uniform_triangle(Vec2 b12) {
    const float s = b12.x + b12.y;  // = sqrt(u)
    const float u = clampf(s * s, 0.f, 1.f);
    const float v = s > 0.f ? clampf(b12.y / s, 0.f, 1.f) : 0.f;
    return {u, v};
}

namespace {

struct D3 {
    double x, y, z;
};
D3 d3(Vec3 v) { return {double(v.x), double(v.y), double(v.z)}; }
D3 operator-(D3 a, D3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
D3 operator+(D3 a, D3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
D3 operator*(D3 a, double s) { return {a.x * s, a.y * s, a.z * s}; }
double dot(D3 a, D3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
D3 cross(D3 a, D3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
double len2(D3 a) { return dot(a, a); }
D3 unit(D3 a) {
    const double l = std::sqrt(len2(a));
    return l > 0.0 ? a * (1.0 / l) : D3{0.0, 0.0, 0.0};
}
// Angle between unit vectors, accurate near 0 and pi (pbrt-v4 AngleBetween).
double angle_between(D3 a, D3 b) {
    if (dot(a, b) < 0.0) return M_PI - 2.0 * std::asin(std::min(1.0, std::sqrt(len2(a + b)) * 0.5));
    return 2.0 * std::asin(std::min(1.0, std::sqrt(len2(b - a)) * 0.5));
}
D3 gram_schmidt(D3 v, D3 w) { return v - w * dot(v, w); }

struct SphTri {
    D3 a, b, c;                                   // unit directions to the vertices
    D3 n_ab, n_bc, n_ca;                          // unit normals of the great circles through them
    double alpha = 0.0, beta = 0.0, gamma = 0.0;  // interior angles at a, b, c
    double area = 0.0;                            // solid angle
};

bool spherical_triangle(Vec3 v0, Vec3 v1, Vec3 v2, Vec3 p, SphTri& t) {
    const D3 pd = d3(p);
    t.a = unit(d3(v0) - pd);
    t.b = unit(d3(v1) - pd);
    t.c = unit(d3(v2) - pd);
    t.n_ab = cross(t.a, t.b);
    t.n_bc = cross(t.b, t.c);
    t.n_ca = cross(t.c, t.a);
    if (!(len2(t.n_ab) > 0.0) || !(len2(t.n_bc) > 0.0) || !(len2(t.n_ca) > 0.0)) return false;
    // p on (or within rounding of) the triangle's plane: the three directions are coplanar and the
    // "spherical triangle" is a degenerate one (a lune of 2 pi, or nothing).
    if (!(std::fabs(dot(t.a, cross(t.b, t.c))) > 1e-12)) return false;
    t.n_ab = unit(t.n_ab);
    t.n_bc = unit(t.n_bc);
    t.n_ca = unit(t.n_ca);
    t.alpha = angle_between(t.n_ab, t.n_ca * -1.0);
    t.beta = angle_between(t.n_bc, t.n_ab * -1.0);
    t.gamma = angle_between(t.n_ca, t.n_bc * -1.0);
    t.area = t.alpha + t.beta + t.gamma - M_PI;
    return t.area > 0.0 && std::isfinite(t.area);
}

}  // namespace

float spherical_triangle_solid_angle(Vec3 v0, Vec3 v1, Vec3 v2, Vec3 p) {
    SphTri t;
    return spherical_triangle(v0, v1, v2, p, t) ? float(t.area) : 0.f;
}

bool sample_spherical_triangle(Vec3 v0, Vec3 v1, Vec3 v2, Vec3 p, Vec2 u, Vec2* b12, float* solid_angle) {
    SphTri t;
    if (!spherical_triangle(v0, v1, v2, p, t)) return false;
    // Sub-triangle (a, b, c') of area u0 A: c' on the arc a-c, then a point on the arc b-c'.
    const double ap_pi = double(u.x) * t.area + M_PI;  // A' + pi
    const double cos_alpha = std::cos(t.alpha), sin_alpha = std::sin(t.alpha);
    const double sin_phi = std::sin(ap_pi) * cos_alpha - std::cos(ap_pi) * sin_alpha;
    const double cos_phi = std::cos(ap_pi) * cos_alpha + std::sin(ap_pi) * sin_alpha;
    const double k1 = cos_phi + cos_alpha;
    const double k2 = sin_phi - sin_alpha * dot(t.a, t.b);
    const double den = (k2 * sin_phi + k1 * cos_phi) * sin_alpha;
    double cos_bp = den != 0.0 ? (k2 + (k2 * cos_phi - k1 * sin_phi) * cos_alpha) / den : 1.0;
    cos_bp = std::clamp(std::isfinite(cos_bp) ? cos_bp : 1.0, -1.0, 1.0);
    const double sin_bp = std::sqrt(std::max(0.0, 1.0 - cos_bp * cos_bp));
    const D3 cp = t.a * cos_bp + unit(gram_schmidt(t.c, t.a)) * sin_bp;
    const double cos_theta = 1.0 - double(u.y) * (1.0 - dot(cp, t.b));
    const double sin_theta = std::sqrt(std::max(0.0, 1.0 - cos_theta * cos_theta));
    const D3 w = t.b * cos_theta + unit(gram_schmidt(cp, t.b)) * sin_theta;
    // Where w meets the triangle's plane (Moller-Trumbore, in double).
    const D3 e1 = d3(v1) - d3(v0), e2 = d3(v2) - d3(v0);
    const D3 s1 = cross(w, e2);
    const double div = dot(s1, e1);
    if (!(div != 0.0) || !std::isfinite(div)) return false;
    const D3 s = d3(p) - d3(v0);
    double b1 = dot(s, s1) / div;
    double b2 = dot(w, cross(s, e1)) / div;
    b1 = std::clamp(std::isfinite(b1) ? b1 : 0.0, 0.0, 1.0);
    b2 = std::clamp(std::isfinite(b2) ? b2 : 0.0, 0.0, 1.0);
    if (b1 + b2 > 1.0) {
        const double k = 1.0 / (b1 + b2);
        b1 *= k;
        b2 *= k;
    }
    *b12 = Vec2{float(b1), float(b2)};
    *solid_angle = float(t.area);
    return *solid_angle > 0.f;
}

bool invert_spherical_triangle(Vec3 v0, Vec3 v1, Vec3 v2, Vec3 p, Vec3 wf, Vec2* u) {
    SphTri t;
    if (!spherical_triangle(v0, v1, v2, p, t)) return false;
    const D3 w = unit(d3(wf));
    // c': where the great circle through b and w meets the arc a-c.
    D3 cp = unit(cross(cross(t.b, w), cross(t.c, t.a)));
    if (dot(cp, t.a + t.c) < 0.0) cp = cp * -1.0;
    // u0: the area of the sub-triangle (a, b, c') over the whole (0 when c' is a). pbrt-v4 takes
    // c' within 0.1 degrees of a as a; that is most of a sliver's arc a-c, so only an exactly
    // degenerate sub-triangle is taken as 0 here.
    double u0 = 0.0;
    D3 n_acp = cross(t.a, cp);
    if (len2(n_acp) > 1e-30) {
        D3 n_cpb = cross(cp, t.b);
        if (!(len2(n_cpb) > 0.0)) return false;
        n_cpb = unit(n_cpb);
        n_acp = unit(n_acp);
        const double ap = t.alpha + angle_between(t.n_ab, n_cpb) + angle_between(n_acp, n_cpb * -1.0) - M_PI;
        u0 = ap / t.area;
    }
    const double den = 1.0 - dot(cp, t.b);
    const double u1 = den > 0.0 ? (1.0 - dot(w, t.b)) / den : 0.0;
    *u = Vec2{float(std::clamp(std::isfinite(u0) ? u0 : 0.0, 0.0, 1.0)),
              float(std::clamp(std::isfinite(u1) ? u1 : 0.0, 0.0, 1.0))};
    return true;
}

float power_heuristic(float pdf_a, float pdf_b) {
    if (!(pdf_a > 0.f)) return 0.f;
    if (!is_finite(pdf_a)) return 1.f;
    if (!(pdf_b > 0.f)) return 1.f;
    if (!is_finite(pdf_b)) return 0.f;
    // Divide first to avoid overflow of the squares.
    const float r = pdf_b / pdf_a;
    return 1.f / (1.f + r * r);
}

// ---- DiscreteDistribution -----------------------------------------------------------------------

DiscreteDistribution::DiscreteDistribution(const std::vector<double>& weights, double defensive_eps) {
    const size_t n = weights.size();
    m_pmf.assign(n, 0.f);
    m_prob.assign(n, 0.f);
    m_alias.assign(n, 0);
    double total = 0.0;
    uint32_t npos = 0;
    for (double w : weights) {
        if (w > 0.0 && is_finite(w)) {
            total += w;
            ++npos;
        }
    }
    m_num_positive = npos;
    m_total = total;
    if (npos == 0 || !is_finite(total)) {
        if (npos > 0) {
            // Total overflowed double: fall back to uniform over positive entries.
            total = 0.0;
        } else {
            m_num_positive = 0;
            return;
        }
    }
    std::vector<double> p(n, 0.0);
    const double eps = (total > 0.0) ? std::clamp(defensive_eps, 0.0, 1.0) : 1.0;
    for (size_t i = 0; i < n; ++i) {
        const double w = weights[i];
        if (w > 0.0 && is_finite(w)) p[i] = (total > 0.0 ? (1.0 - eps) * (w / total) : 0.0) + eps / double(npos);
        m_pmf[i] = float(p[i]);
    }
    // Vose's alias method on scaled probabilities n * p_i.
    std::vector<uint32_t> small, large;
    std::vector<double> scaled(n);
    for (size_t i = 0; i < n; ++i) {
        scaled[i] = p[i] * double(n);
        (scaled[i] < 1.0 ? small : large).push_back(uint32_t(i));
    }
    while (!small.empty() && !large.empty()) {
        const uint32_t s = small.back();
        small.pop_back();
        const uint32_t l = large.back();
        large.pop_back();
        m_prob[s] = float(scaled[s]);
        m_alias[s] = l;
        scaled[l] = (scaled[l] + scaled[s]) - 1.0;
        (scaled[l] < 1.0 ? small : large).push_back(l);
    }
    for (uint32_t i : large) {
        m_prob[i] = 1.f;
        m_alias[i] = i;
    }
    // Leftover small entries are numerically 1 unless their probability is 0.
    for (uint32_t i : small) {
        m_prob[i] = p[i] > 0.0 ? 1.f : 0.f;
        m_alias[i] = i;
    }
    // Zero-probability buckets must never return themselves: point them at a positive entry.
    uint32_t any_pos = 0;
    for (size_t i = 0; i < n; ++i)
        if (p[i] > 0.0) {
            any_pos = uint32_t(i);
            break;
        }
    for (size_t i = 0; i < n; ++i) {
        if (p[i] <= 0.0) {
            m_prob[i] = 0.f;
            if (p[m_alias[i]] <= 0.0) m_alias[i] = any_pos;
        }
    }
}

uint32_t DiscreteDistribution::sample(float u, float v, float* pmf) const {
    if (m_num_positive == 0 || m_prob.empty()) {
        if (pmf) *pmf = 0.f;
        return 0;
    }
    const uint32_t idx = resolve(bucket(u), v);
    if (pmf) *pmf = m_pmf[idx];
    return idx;
}

// ---- FilterSampler ------------------------------------------------------------------------------

namespace {
constexpr double k_bh_a0 = 0.35875, k_bh_a1 = 0.48829, k_bh_a2 = 0.14128, k_bh_a3 = 0.01168;
constexpr double k_2pi = 2.0 * 3.14159265358979323846;
// Gaussian cut at +-1.5 width with sigma = width / 4: on t in [0,1], sigma_t = 1/12.
constexpr double k_gauss_sigma_t = 1.0 / 12.0;
}  // namespace

double FilterSampler::window(double t) const {
    if (t < 0.0 || t > 1.0) return 0.0;
    switch (m_type) {
        case FilterType::Box:
            return 1.0;
        case FilterType::Gaussian: {
            const double x = (t - 0.5) / k_gauss_sigma_t;
            return std::exp(-0.5 * x * x);
        }
        case FilterType::BlackmanHarris:
        default: {
            const double a = k_2pi * t;
            return k_bh_a0 - k_bh_a1 * std::cos(a) + k_bh_a2 * std::cos(2 * a) - k_bh_a3 * std::cos(3 * a);
        }
    }
}

double FilterSampler::cdf(double t) const {
    t = std::clamp(t, 0.0, 1.0);
    switch (m_type) {
        case FilterType::Box:
            return t;
        case FilterType::Gaussian: {
            const double s = k_gauss_sigma_t * std::sqrt(2.0);
            const double lo = std::erf(-0.5 / s), hi = std::erf(0.5 / s);
            return (std::erf((t - 0.5) / s) - lo) / (hi - lo);
        }
        case FilterType::BlackmanHarris:
        default: {
            const double a = k_2pi * t;
            return (k_bh_a0 * t - k_bh_a1 * std::sin(a) / k_2pi + k_bh_a2 * std::sin(2 * a) / (2 * k_2pi) -
                    k_bh_a3 * std::sin(3 * a) / (3 * k_2pi)) /
                   k_bh_a0;
        }
    }
}

FilterSampler::FilterSampler(float width_px, FilterType type) : m_type(type) {
    const float w = (is_finite(width_px) && width_px > 1e-3f) ? std::min(width_px, 64.f) : 1e-3f;
    m_width = w * (type == FilterType::BlackmanHarris ? 2.f : type == FilterType::Gaussian ? 3.f : 1.f);
    if (type == FilterType::Box) return;
    // Coarse inverse-CDF table: the starting point for Newton's method in invert().
    constexpr int k_coarse = 256;
    m_inv_cdf.resize(k_coarse + 1);
    int j = 0;
    constexpr int k_steps = 4096;
    for (int k = 0; k <= k_coarse; ++k) {
        const double target = double(k) / k_coarse;
        while (j < k_steps && cdf(double(j + 1) / k_steps) < target) ++j;
        m_inv_cdf[k] = float((double(j) / k_steps - 0.5) * m_width);
    }
    // Fine table of exact inversions, linearly interpolated when sampling (Cycles tabulates its
    // filter the same way). Newton per sample cost ~0.6 us per axis: most of the G-buffer pass.
    // Shared between samplers of the same filter (sessions are made per seed in tests and per
    // resize in the viewport; one table costs ~5 ms).
    static std::mutex cache_mutex;
    static std::map<std::pair<int, float>, std::shared_ptr<const std::vector<float>>> cache;
    const std::pair<int, float> key{int(type), m_width};
    std::lock_guard<std::mutex> lock(cache_mutex);
    auto& slot = cache[key];
    if (!slot) {
        auto fine = std::make_shared<std::vector<float>>(k_fine + 1);
        for (int k = 0; k <= k_fine; ++k) (*fine)[k] = invert(double(k) / k_fine);
        slot = std::move(fine);
    }
    m_fine = slot;
}

float FilterSampler::sample_1d(float u) const {
    const float uu = clampf(u, 0.f, 1.f);
    if (m_type == FilterType::Box) return (uu - 0.5f) * m_width;
    // Linear interpolation of the fine table; the outermost bins, where the Blackman-Harris CDF
    // grows like t^3 and a straight line misplaces the tail, are inverted exactly (0.2 % of samples).
    const float t = uu * float(k_fine);
    const int i = std::min(int(t), k_fine - 1);
    if (i < k_exact_bins || i >= k_fine - k_exact_bins) return invert(double(uu));
    const float f = t - float(i);
    const std::vector<float>& fine = *m_fine;
    return fine[i] * (1.f - f) + fine[i + 1] * f;
}

float FilterSampler::invert(double uu) const {
    // Table lookup for a start, then safeguarded Newton on the closed-form CDF (a linear table
    // alone misplaces the tails, where the Blackman-Harris CDF grows like t^3).
    const float t_tab = clampf(float(uu) * float(m_inv_cdf.size() - 1), 0.f, float(m_inv_cdf.size() - 1));
    const int i = std::min(int(t_tab), int(m_inv_cdf.size()) - 2);
    const float f = t_tab - float(i);
    double x = (double(m_inv_cdf[i]) * (1.0 - f) + double(m_inv_cdf[i + 1]) * f) / m_width + 0.5;
    double norm = 1.0;  // window integral over [0,1], for the pdf
    if (m_type == FilterType::BlackmanHarris) {
        norm = k_bh_a0;
    } else {
        const double s = k_gauss_sigma_t * std::sqrt(2.0);
        norm = k_gauss_sigma_t * std::sqrt(k_2pi) * 0.5 * (std::erf(0.5 / s) - std::erf(-0.5 / s));
    }
    double lo = 0.0, hi = 1.0;
    for (int it = 0; it < 48; ++it) {  // Newton converges in ~3 steps; bisection needs more in the tails
        const double err = cdf(x) - uu;
        if (err > 0.0)
            hi = x;
        else
            lo = x;
        if (std::fabs(err) < 1e-9) break;
        const double pdf = window(x) / norm;
        double nx = pdf > 1e-12 ? x - err / pdf : 0.5 * (lo + hi);
        if (!(nx > lo && nx < hi)) nx = 0.5 * (lo + hi);
        x = nx;
    }
    return float((std::clamp(x, 0.0, 1.0) - 0.5) * m_width);
}

}  // namespace restir
