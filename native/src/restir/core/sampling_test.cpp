// Tests of core/sampling: warps (pdf normalisation, chi-square against the pdf, inverses), the power
// heuristic, the alias-table DiscreteDistribution and the Blackman-Harris FilterSampler.
// Chi-square machinery: chi2_test.cpp (Pearson, pooled cells < 5, Sidak-corrected 0.01).
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <limits>
#include <numeric>
#include <string>
#include <vector>

#include "restir/core/math.h"
#include "restir/core/rng.h"
#include "restir/core/sampling.h"
#include "restir/core/sanitize.h"

#include "restir/core/chi2_test.h"

namespace restir {
namespace {

using test::Chi2Outcome;
using test::SphericalGrid;

constexpr uint64_t k_seeds[] = {1, 2, 3};  // independent runs of every chi-square test
constexpr uint64_t k_warp_samples = 1000000;

Frame z_frame() { return Frame::from_normal(Vec3(0.f, 0.f, 1.f)); }

// ---- pdf normalisation ------------------------------------------------------------------------------

// Integral over the whole sphere of a pdf that depends on cos(theta) only: 2 pi int_{-1}^{1} p(z) dz,
// with t = 1 - z sampled on a geometric grid near t = 0 so that tiny cones are resolved.
double integrate_zonal(const std::function<double(double /*t*/)>& pdf, double t_lo_scale) {
    const int n = 400000;
    double sum = 0.0;
    // Uniform in log t over [t_lo_scale * 1e-6, 2] plus the sliver [0, t_lo_scale * 1e-6] (midpoint).
    const double a = std::log(t_lo_scale * 1e-6), b = std::log(2.0);
    for (int i = 0; i < n; ++i) {
        const double x0 = a + (b - a) * i / n, x1 = a + (b - a) * (i + 1) / n;
        const double t0 = std::exp(x0), t1 = std::exp(x1);
        sum += pdf(0.5 * (t0 + t1)) * (t1 - t0);
    }
    const double sliver = t_lo_scale * 1e-6;
    sum += pdf(0.5 * sliver) * sliver;
    return 2.0 * M_PI * sum;
}

TEST(Warps, CosineHemispherePdfIntegratesToOne) {
    const double i = integrate_zonal([](double t) { return double(cosine_hemisphere_pdf_sa(float(1.0 - t))); }, 1.0);
    EXPECT_NEAR(i, 1.0, 1e-4);
}

TEST(Warps, UniformConePdfIntegratesToOne) {
    for (float cos_max : {-0.5f, 0.f, 0.5f, 0.9f, 0.999f, 0.9999999f}) {
        const double t_max = 1.0 - double(cos_max);
        const auto pdf = [&](double t) { return t <= t_max ? double(uniform_cone_pdf_sa(cos_max)) : 0.0; };
        EXPECT_NEAR(integrate_zonal(pdf, t_max), 1.0, 2e-4) << "cos_max " << cos_max;
    }
    EXPECT_EQ(uniform_cone_pdf_sa(1.f), 0.f);  // empty cone: no density instead of Inf
}

// |det d(warp)/du| must equal the area of the target domain for a warp that is uniform by area, i.e.
// the pdf 1 / area integrates to one. Central differences, away from the concentric map's wedge seams.
template <class Warp>
void expect_constant_jacobian(Warp warp, double area, bool skip_disk_seams) {
    Rng rng(7, 8, 9);
    const float h = 1e-3f;
    int tested = 0;
    for (int k = 0; k < 2000; ++k) {
        const Vec2 u{0.01f + 0.98f * rng.uniform(), 0.01f + 0.98f * rng.uniform()};
        if (skip_disk_seams) {
            const float ox = 2.f * u.x - 1.f, oy = 2.f * u.y - 1.f;
            if (std::fabs(std::fabs(ox) - std::fabs(oy)) < 8.f * h || std::fabs(ox) < 8.f * h ||
                std::fabs(oy) < 8.f * h)
                continue;
        }
        const Vec2 px = warp(Vec2{u.x + h, u.y}), mx = warp(Vec2{u.x - h, u.y});
        const Vec2 py = warp(Vec2{u.x, u.y + h}), my = warp(Vec2{u.x, u.y - h});
        const double a = (px.x - mx.x) / (2.0 * h), b = (py.x - my.x) / (2.0 * h);
        const double c = (px.y - mx.y) / (2.0 * h), d = (py.y - my.y) / (2.0 * h);
        EXPECT_NEAR(std::fabs(a * d - b * c), area, 0.01 * area) << "u = " << u.x << ", " << u.y;
        ++tested;
    }
    EXPECT_GT(tested, 1000);
}

TEST(Warps, ConcentricDiskIsUniformByArea) { expect_constant_jacobian(sample_concentric_disk, M_PI, true); }

TEST(Warps, UniformTriangleIsUniformByArea) { expect_constant_jacobian(sample_uniform_triangle, 0.5, false); }

// ---- chi-square against the pdf --------------------------------------------------------------------

void expect_spherical_chi2(const SphericalGrid& g, const std::function<Vec3(Vec2)>& warp,
                           const std::function<double(Vec3)>& pdf, const std::string& what) {
    for (uint64_t seed : k_seeds) {
        double integral = 0.0;
        const Chi2Outcome r = test::spherical_chi2(
            g,
            [&](Rng& rng, Vec3& d) {
                d = warp(rng.uniform2());
                return true;
            },
            pdf, k_warp_samples, seed, &integral);
        EXPECT_TRUE(r.pass) << what << " seed " << seed << ": " << r.message;
        EXPECT_NEAR(integral, 1.0, 1e-3) << what;
    }
}

TEST(WarpsChi2, CosineHemisphere) {
    SphericalGrid g;
    g.frame = z_frame();
    g.t_max = 2.0;  // whole sphere: nothing may land below the horizon
    g.n_t = 33;     // odd: the horizon t = 1 (z = 0 exactly, a valid sample) lies inside a cell
    expect_spherical_chi2(
        g, sample_cosine_hemisphere, [](Vec3 d) { return double(cosine_hemisphere_pdf_sa(d.z)); }, "cosine hemisphere");
}

TEST(WarpsChi2, UniformSphere) {
    SphericalGrid g;
    g.frame = z_frame();
    g.t_max = 2.0;
    expect_spherical_chi2(g, sample_uniform_sphere, [](Vec3) { return 1.0 / (4.0 * M_PI); }, "uniform sphere");
}

TEST(WarpsChi2, UniformCone) {
    // Hemisphere (cos_max = 0), a cone wider than a hemisphere, an ordinary cone and a tiny one
    // (1 - cos_max = 1.2e-7 in float, ~1e-7 sr: the sun-disk regime).
    for (float cos_max : {0.f, -0.3f, 0.5f, 0.9999999f}) {
        SphericalGrid g;
        g.frame = z_frame();
        g.t_max = 1.0 - double(cos_max);
        g.n_t = 16;
        expect_spherical_chi2(
            g, [cos_max](Vec2 u) { return sample_uniform_cone(u, cos_max); },
            [cos_max](Vec3) { return double(uniform_cone_pdf_sa(cos_max)); },
            "cone cos_max " + std::to_string(cos_max));
    }
}

TEST(WarpsChi2, ConcentricDiskUniformInArea) {
    // Cells equal in area: r^2 in 16 rings x 64 sectors, plus one cell outside the unit disk.
    const int nr = 16, nphi = 64;
    for (uint64_t seed : k_seeds) {
        std::vector<double> obs(nr * nphi + 1, 0.0), exp(nr * nphi + 1, double(k_warp_samples) / (nr * nphi));
        exp.back() = 0.0;
        Rng rng(seed, 11, 12);
        for (uint64_t k = 0; k < k_warp_samples; ++k) {
            const Vec2 p = sample_concentric_disk(rng.uniform2());
            const double r2 = double(p.x) * p.x + double(p.y) * p.y;
            if (r2 > 1.0 + 1e-6) {
                obs.back() += 1.0;
                continue;
            }
            double phi = std::atan2(double(p.y), double(p.x));
            if (phi < 0.0) phi += 2.0 * M_PI;
            const int i = std::min(int(r2 * nr), nr - 1), j = std::min(int(phi / (2.0 * M_PI) * nphi), nphi - 1);
            obs[size_t(i) * nphi + j] += 1.0;
        }
        const Chi2Outcome r = test::chi2_gof(obs, exp);
        EXPECT_TRUE(r.pass) << "seed " << seed << ": " << r.message;
    }
}

TEST(WarpsChi2, UniformTriangle) {
    // Barycentrics (b1, b2) on a 32 x 32 grid of [0,1]^2: cells below the diagonal b1 + b2 = 1 have
    // probability 2 h^2, cells cut by it (through their corners) h^2, cells above it 0.
    const int n = 32;
    const double h = 1.0 / n;
    std::vector<double> exp(n * n), base(n * n);
    for (int i = 0; i < n; ++i)
        for (int j = 0; j < n; ++j) base[i * n + j] = (i + j < n - 1) ? 2.0 * h * h : (i + j == n - 1 ? h * h : 0.0);
    EXPECT_NEAR(std::accumulate(base.begin(), base.end(), 0.0), 1.0, 1e-12);
    for (uint64_t seed : k_seeds) {
        std::vector<double> obs(n * n, 0.0);
        for (int c = 0; c < n * n; ++c) exp[c] = base[c] * double(k_warp_samples);
        Rng rng(seed, 13, 14);
        for (uint64_t k = 0; k < k_warp_samples; ++k) {
            const Vec2 b = sample_uniform_triangle(rng.uniform2());
            ASSERT_GE(b.x, 0.f);
            ASSERT_GE(b.y, 0.f);
            ASSERT_LE(b.x + b.y, 1.f + 1e-6f);
            const int i = std::min(int(b.x * n), n - 1), j = std::min(int(b.y * n), n - 1);
            obs[i * n + j] += 1.0;
        }
        const Chi2Outcome r = test::chi2_gof(obs, exp);
        EXPECT_TRUE(r.pass) << "seed " << seed << ": " << r.message;
    }
}

// ---- inverses -----------------------------------------------------------------------------------------

TEST(Warps, ConcentricDiskInversionRoundTrip) {
    Rng rng(21, 22, 23);
    for (int k = 0; k < 200000; ++k) {
        const Vec2 u = rng.uniform2();
        const Vec2 p = sample_concentric_disk(u);
        const Vec2 v = invert_concentric_disk(p);
        // The centre u = (0.5, 0.5) is a single point: any u maps back to it.
        if (std::fabs(u.x - 0.5f) < 1e-4f && std::fabs(u.y - 0.5f) < 1e-4f) continue;
        ASSERT_NEAR(v.x, u.x, 1e-3) << "u = (" << u.x << ", " << u.y << ")";
        ASSERT_NEAR(v.y, u.y, 1e-3) << "u = (" << u.x << ", " << u.y << ")";
    }
    // Wedge seams and the four axis directions.
    for (Vec2 u : {Vec2{1.f, 1.f}, Vec2{0.f, 0.f}, Vec2{1.f, 0.f}, Vec2{0.f, 1.f}, Vec2{1.f, 0.5f}, Vec2{0.f, 0.5f},
                   Vec2{0.5f, 1.f}, Vec2{0.5f, 0.f}, Vec2{0.75f, 0.75f}, Vec2{0.25f, 0.75f}}) {
        const Vec2 v = invert_concentric_disk(sample_concentric_disk(u));
        EXPECT_NEAR(v.x, u.x, 1e-3) << u.x << "," << u.y;
        EXPECT_NEAR(v.y, u.y, 1e-3) << u.x << "," << u.y;
    }
    const Vec2 c = invert_concentric_disk(Vec2{0.f, 0.f});
    EXPECT_TRUE(is_finite(c.x) && is_finite(c.y));
}

TEST(Warps, UniformTriangleInversionRoundTrip) {
    Rng rng(31, 32, 33);
    for (int k = 0; k < 200000; ++k) {
        const Vec2 u = rng.uniform2();
        if (u.x < 1e-6f) continue;  // b1 = b2 = 0: v is undefined there
        const Vec2 v = invert_uniform_triangle(sample_uniform_triangle(u));
        ASSERT_NEAR(v.x, u.x, 1e-3) << "u = (" << u.x << ", " << u.y << ")";
        ASSERT_NEAR(v.y, u.y, 1e-3) << "u = (" << u.x << ", " << u.y << ")";
    }
    const Vec2 z = invert_uniform_triangle(Vec2{0.f, 0.f});
    EXPECT_TRUE(is_finite(z.x) && is_finite(z.y));
}

// ---- spherical triangles ---------------------------------------------------------------------------------

struct TriCase {
    Vec3 v0, v1, v2, p;
    const char* name;
};

std::vector<TriCase> tri_cases() {
    return {
        {{-1.f, -1.f, 0.f}, {1.f, -1.f, 0.f}, {0.f, 1.5f, 0.f}, {0.1f, 0.f, 0.3f}, "large and near (a wall)"},
        {{-1.f, -1.f, 0.f}, {1.f, -1.f, 0.f}, {0.f, 1.5f, 0.f}, {0.2f, -0.3f, -0.05f}, "from behind, almost on it"},
        {{0.f, 0.f, 0.f}, {2.f, 0.f, 0.f}, {0.f, 0.2f, 0.f}, {3.f, 0.5f, 0.4f}, "sliver, off to the side"},
        {{10.f, 0.f, 5.f}, {10.5f, 0.3f, 5.f}, {10.1f, 0.6f, 5.2f}, {10.2f, 0.3f, 4.f}, "small, 1 unit away"},
    };
}

// Van Oosterom & Strackee's closed form of a triangle's solid angle, in double.
double solid_angle_reference(Vec3 v0, Vec3 v1, Vec3 v2, Vec3 p) {
    auto d = [&](Vec3 v) { return std::array<double, 3>{double(v.x) - p.x, double(v.y) - p.y, double(v.z) - p.z}; };
    const auto a = d(v0), b = d(v1), c = d(v2);
    auto dt = [](const std::array<double, 3>& x, const std::array<double, 3>& y) {
        return x[0] * y[0] + x[1] * y[1] + x[2] * y[2];
    };
    auto ln = [&](const std::array<double, 3>& x) { return std::sqrt(dt(x, x)); };
    const double triple =
        a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0]) + a[2] * (b[0] * c[1] - b[1] * c[0]);
    const double la = ln(a), lb = ln(b), lc = ln(c);
    const double den = la * lb * lc + dt(a, b) * lc + dt(a, c) * lb + dt(b, c) * la;
    return std::fabs(2.0 * std::atan2(triple, den));
}

bool ray_hits(const TriCase& t, Vec3 w) {
    const Vec3 e1 = t.v1 - t.v0, e2 = t.v2 - t.v0, s1 = cross(w, e2);
    const float div = dot(s1, e1);
    if (div == 0.f) return false;
    const Vec3 s = t.p - t.v0;
    const float b1 = dot(s, s1) / div, b2 = dot(w, cross(s, e1)) / div, tt = dot(e2, cross(s, e1)) / div;
    return b1 >= 0.f && b2 >= 0.f && b1 + b2 <= 1.f && tt > 0.f;
}

TEST(SphericalTriangle, SolidAngleMatchesTheClosedForm) {
    for (const TriCase& t : tri_cases()) {
        const double ref = solid_angle_reference(t.v0, t.v1, t.v2, t.p);
        EXPECT_NEAR(spherical_triangle_solid_angle(t.v0, t.v1, t.v2, t.p), ref, 1e-5 * ref + 1e-9) << t.name;
    }
    // On the plane: no solid angle, no sample.
    const TriCase w = tri_cases()[0];  // a copy: tri_cases() returns a temporary
    const Vec3 on = Vec3(0.2f, 0.1f, 0.f);
    EXPECT_EQ(spherical_triangle_solid_angle(w.v0, w.v1, w.v2, on), 0.f);
    Vec2 b;
    float sa = 1.f;
    EXPECT_FALSE(sample_spherical_triangle(w.v0, w.v1, w.v2, on, Vec2{0.3f, 0.6f}, &b, &sa));
}

TEST(SphericalTriangle, SamplesHitTheTriangleAndInvertBackToTheirU) {
    for (const TriCase& t : tri_cases()) {
        Rng rng(41, 42, 43);
        int worst = 0;
        for (int k = 0; k < 20000; ++k) {
            const Vec2 u = rng.uniform2();
            Vec2 b;
            float sa = 0.f;
            ASSERT_TRUE(sample_spherical_triangle(t.v0, t.v1, t.v2, t.p, u, &b, &sa)) << t.name;
            ASSERT_TRUE(b.x >= 0.f && b.y >= 0.f && b.x + b.y <= 1.f + 1e-6f) << t.name;
            const Vec3 q = t.v0 + (t.v1 - t.v0) * b.x + (t.v2 - t.v0) * b.y;
            const Vec3 w = safe_normalize(q - t.p);
            Vec2 v;
            ASSERT_TRUE(invert_spherical_triangle(t.v0, t.v1, t.v2, t.p, w, &v)) << t.name;
            // u.y is undefined where the arc b-c' shrinks to a point (u.x near 0 at vertex b).
            const float tol = 2e-3f;
            if (std::fabs(v.x - u.x) > tol || (u.x > 1e-3f && std::fabs(v.y - u.y) > tol)) ++worst;
        }
        EXPECT_LE(worst, 20) << t.name << ": round trips off by more than 2e-3";
    }
}

TEST(SphericalTriangleChi2, DirectionsAreUniformInTheSolidAngle) {
    for (const TriCase& t : tri_cases()) {
        const Vec3 centroid = (t.v0 + t.v1 + t.v2) * (1.f / 3.f);
        SphericalGrid g;
        g.frame = Frame::from_normal(safe_normalize(centroid - t.p));
        g.t_max = 2.0;
        g.n_t = 64;
        g.n_phi = 64;
        g.sub = 24;  // fine quadrature: cells cut by a sliver's long edges
        g.t_power = 2.0;
        const float sa = spherical_triangle_solid_angle(t.v0, t.v1, t.v2, t.p);
        const test::Chi2Outcome r = test::spherical_chi2(
            g,
            [&](Rng& rng, Vec3& d) {
                Vec2 b;
                float a = 0.f;
                if (!sample_spherical_triangle(t.v0, t.v1, t.v2, t.p, rng.uniform2(), &b, &a)) return false;
                d = safe_normalize(t.v0 + (t.v1 - t.v0) * b.x + (t.v2 - t.v0) * b.y - t.p);
                return true;
            },
            [&](Vec3 w) { return ray_hits(t, w) ? 1.0 / double(sa) : 0.0; }, 400000, 77, nullptr, 2e-4 * 400000);
        EXPECT_TRUE(r.pass) << t.name << ": " << r.message;
    }
}

// ---- power heuristic -----------------------------------------------------------------------------------

TEST(PowerHeuristic, EdgeCases) {
    const float inf = std::numeric_limits<float>::infinity();
    const float nan = std::numeric_limits<float>::quiet_NaN();
    EXPECT_FLOAT_EQ(power_heuristic(1.f, 1.f), 0.5f);
    EXPECT_FLOAT_EQ(power_heuristic(2.f, 1.f), 0.8f);
    EXPECT_EQ(power_heuristic(0.f, 1.f), 0.f);
    EXPECT_EQ(power_heuristic(1.f, 0.f), 1.f);
    EXPECT_EQ(power_heuristic(0.f, 0.f), 0.f);
    EXPECT_EQ(power_heuristic(inf, 1.f), 1.f);  // a delta strategy takes everything
    EXPECT_EQ(power_heuristic(1.f, inf), 0.f);
    EXPECT_EQ(power_heuristic(nan, 1.f), 0.f);
    EXPECT_EQ(power_heuristic(1.f, nan), 1.f);
    EXPECT_EQ(power_heuristic(-1.f, 1.f), 0.f);
    // No overflow of the squares at extreme ratios, and the two weights still sum to one.
    EXPECT_FLOAT_EQ(power_heuristic(1e30f, 1e-30f), 1.f);
    EXPECT_FLOAT_EQ(power_heuristic(1e-30f, 1e30f), 0.f);
    Rng rng(41, 42, 43);
    for (int k = 0; k < 10000; ++k) {
        const float a = std::exp(60.f * (rng.uniform() - 0.5f)), b = std::exp(60.f * (rng.uniform() - 0.5f));
        const float wa = power_heuristic(a, b), wb = power_heuristic(b, a);
        ASSERT_TRUE(is_finite(wa) && wa >= 0.f && wa <= 1.f);
        ASSERT_NEAR(wa + wb, 1.f, 1e-6f) << a << " " << b;
    }
}

// ---- DiscreteDistribution --------------------------------------------------------------------------------

std::vector<uint64_t> draw_counts(const DiscreteDistribution& d, uint64_t n, uint64_t seed) {
    std::vector<uint64_t> counts(d.size(), 0);
    Rng rng(seed, 51, 52);
    for (uint64_t k = 0; k < n; ++k) {
        float pmf = -1.f;
        const uint32_t i = d.sample(rng.uniform(), rng.uniform(), &pmf);
        EXPECT_LT(i, d.size());
        EXPECT_EQ(pmf, d.pmf(i));
        ++counts[i];
    }
    return counts;
}

TEST(DiscreteDistribution, FrequenciesMatchPmfAndBadWeightsAreNeverSelected) {
    const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
    const std::vector<double> w = {1, 0, 2, nan, 3, inf, 4, -1, 5, 6, -inf, 7, 8};
    const DiscreteDistribution d(w);
    ASSERT_FALSE(d.empty());
    ASSERT_EQ(d.size(), w.size());
    double sum = 0.0;
    for (uint32_t i = 0; i < d.size(); ++i) sum += d.pmf(i);
    EXPECT_NEAR(sum, 1.0, 1e-6);
    EXPECT_DOUBLE_EQ(d.total_weight(), 36.0);
    const uint64_t n = 1000000;
    const auto counts = draw_counts(d, n, 1);
    for (uint32_t i = 0; i < d.size(); ++i) {
        const bool good = w[i] > 0.0 && std::isfinite(w[i]);
        if (!good) {
            EXPECT_EQ(d.pmf(i), 0.f) << i;
            EXPECT_EQ(counts[i], 0u) << "weight " << w[i] << " was selected";
            continue;
        }
        const double expected_pmf = 0.999 * w[i] / 36.0 + 0.001 / 8.0;
        EXPECT_NEAR(d.pmf(i), expected_pmf, 1e-6) << i;
        EXPECT_NEAR(double(counts[i]) / n, d.pmf(i), 0.02 * d.pmf(i)) << "entry " << i;
    }
}

TEST(DiscreteDistribution, DefensiveMixtureKeepsDimLightsSelectable) {
    const uint64_t n = 1000000;
    for (const std::vector<double>& w : {std::vector<double>{1, 1e-9}, std::vector<double>{1e9, 1e-9, 1e-18},
                                         std::vector<double>{1e18, 1}, std::vector<double>{1, 1e18, 1e-18, 1e36}}) {
        const DiscreteDistribution d(w);
        double sum = 0.0;
        for (uint32_t i = 0; i < d.size(); ++i) {
            EXPECT_GT(d.pmf(i), 0.f) << "entry " << i << " of " << w.size();
            // eps / N_positive is the floor of the mixture.
            EXPECT_GE(d.pmf(i), 0.999f * 1e-3f / float(w.size()));
            sum += d.pmf(i);
        }
        EXPECT_NEAR(sum, 1.0, 1e-6);
        const auto counts = draw_counts(d, n, 2);
        for (uint32_t i = 0; i < d.size(); ++i) {
            const double e = double(d.pmf(i)) * n;
            EXPECT_NEAR(double(counts[i]), e, 5.0 * std::sqrt(e) + 1.0) << "entry " << i << " of " << w.size();
        }
    }
}

TEST(DiscreteDistribution, EmptyWhenNothingIsPositive) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    for (const std::vector<double>& w :
         {std::vector<double>{}, std::vector<double>{0, 0, 0}, std::vector<double>{nan, -1, 0}}) {
        const DiscreteDistribution d(w);
        EXPECT_TRUE(d.empty());
        float pmf = -1.f;
        d.sample(0.5f, 0.5f, &pmf);
        EXPECT_EQ(pmf, 0.f);
        for (uint32_t i = 0; i < d.size(); ++i) EXPECT_EQ(d.pmf(i), 0.f);
    }
    EXPECT_TRUE(DiscreteDistribution().empty());
}

TEST(DiscreteDistribution, OverflowingTotalFallsBackToUniform) {
    const DiscreteDistribution d({1e308, 1e308, 0.0});
    ASSERT_FALSE(d.empty());
    EXPECT_NEAR(d.pmf(0), 0.5f, 1e-6f);
    EXPECT_NEAR(d.pmf(1), 0.5f, 1e-6f);
    EXPECT_EQ(d.pmf(2), 0.f);
    const auto counts = draw_counts(d, 100000, 3);
    EXPECT_EQ(counts[2], 0u);
}

TEST(DiscreteDistribution, ThreeMillionEntriesBuildAndSample) {
    const uint32_t n = 3000000;
    std::vector<double> w(n);
    for (uint32_t i = 0; i < n; ++i) w[i] = 1.0 + double(i % 4);  // groups of mass 0.1, 0.2, 0.3, 0.4
    const DiscreteDistribution d(w);
    ASSERT_EQ(d.size(), n);
    double sum = 0.0;
    for (uint32_t i = 0; i < n; ++i) sum += d.pmf(i);
    EXPECT_NEAR(sum, 1.0, 1e-4);
    double group[4] = {0, 0, 0, 0};
    const uint64_t draws = 1000000;
    Rng rng(61, 62, 63);
    for (uint64_t k = 0; k < draws; ++k) {
        float pmf;
        const uint32_t i = d.sample(rng.uniform(), rng.uniform(), &pmf);
        ASSERT_LT(i, n);
        group[i % 4] += 1.0;
    }
    for (int g = 0; g < 4; ++g) EXPECT_NEAR(group[g] / draws, 0.1 * (g + 1), 0.003) << "group " << g;
}

// The renderer selects lights with one float from Rng::uniform() (24 random bits). Splitting that one
// float into a bucket index AND the alias acceptance test leaves only 2^24 / N distinct acceptance
// values per bucket: with N = 2^22 lights, v = frac(u N) is one of {0, .25, .5, .75}. A light whose
// bucket acceptance probability is 0.1 is then chosen 2.5x as often as its pmf says, and the
// estimator (which divides by that pmf) is biased. Scenes with 1M+ emissive triangles hit this.
TEST(DiscreteDistribution, LargeTablesSelectAccordingToPmfWithTwoFloatUniforms) {
    const uint32_t n = 1u << 22;
    std::vector<double> w(n, 1.0);
    w[0] = 9.0 * double(n - 1);  // entry 0 holds 90 % of the power, the other 4M share 10 %
    const DiscreteDistribution d(w);
    double p_rest = 0.0;
    for (uint32_t i = 1; i < n; ++i) p_rest += d.pmf(i);
    const uint64_t draws = 400000;
    Rng rng(71, 72, 73);
    uint64_t rest = 0;
    for (uint64_t k = 0; k < draws; ++k) rest += d.sample(rng.uniform(), rng.uniform(), nullptr) != 0 ? 1 : 0;
    const double freq = double(rest) / draws;
    const double sigma = std::sqrt(p_rest * (1.0 - p_rest) / draws);
    EXPECT_NEAR(freq, p_rest, 5.0 * sigma)
        << "the 4M dim entries were selected with frequency " << freq << " but their pmf sums to " << p_rest;
}

// ---- FilterSampler --------------------------------------------------------------------------------------

double blackman_harris_window(double x, double width) {
    const double t = x / width + 0.5;
    if (t < 0.0 || t > 1.0) return 0.0;
    const double a = 2.0 * M_PI * t;
    return 0.35875 - 0.48829 * std::cos(a) + 0.14128 * std::cos(2.0 * a) - 0.01168 * std::cos(3.0 * a);
}

// FilterSampler(w) samples the Blackman-Harris window of total width width() = 2 w, as Cycles does
// (scene/film.cpp filter_table() doubles the user's Blackman-Harris width): offsets within +-w px.
TEST(FilterSampler, OffsetsStayWithinTheWindow) {
    for (float w : {0.01f, 0.5f, 1.f, 1.5f, 3.f}) {
        const FilterSampler f(w);
        EXPECT_FLOAT_EQ(f.width(), 2.f * w) << "Cycles' Blackman-Harris footprint is +-filter_width";
        const float half = 0.5f * f.width();
        Rng rng(81, 82, 83);
        float lo = 1e9f, hi = -1e9f;
        for (int k = 0; k < 100000; ++k) {
            const Vec2 o = f.sample(rng.uniform2());
            lo = std::min({lo, o.x, o.y});
            hi = std::max({hi, o.x, o.y});
        }
        EXPECT_GE(lo, -half * (1.f + 1e-5f)) << w;
        EXPECT_LE(hi, half * (1.f + 1e-5f)) << w;
        EXPECT_LT(lo, -0.6f * half) << "the window's tails are never sampled, width " << w;
        EXPECT_GT(hi, 0.6f * half) << w;
        // Exact ends of the unit interval.
        EXPECT_NEAR(f.sample(Vec2{0.f, 1.f}).x, -half, 1e-6f * half + 1e-7f);
        EXPECT_NEAR(f.sample(Vec2{0.f, 1.f}).y, half, 1e-6f * half + 1e-7f);
        EXPECT_NEAR(f.sample(Vec2{0.5f, 0.5f}).x, 0.f, 1e-4f * half);
    }
}

// Near the window's ends the CDF grows like x^3, so the inverse CDF has an infinite slope at u = 0 and
// u = 1; a linearly interpolated inverse-CDF table spreads the outermost table segment (1/256 of the mass
// per side) uniformly over the outer ~20 % of the window, where the true density is 17x smaller at the
// very edge. This test sees that.
TEST(FilterSampler, HistogramMatchesBlackmanHarris) {
    for (float width : {1.5f, 0.7f}) {
        const FilterSampler f(width);
        const double support = f.width();
        const int bins = 101;  // odd, so that the window's peak is inside one cell
        std::vector<double> mass(bins, 0.0);
        double total = 0.0;
        for (int b = 0; b < bins; ++b) {
            const int sub = 64;
            for (int s = 0; s < sub; ++s) {
                const double x = ((b + (s + 0.5) / sub) / bins - 0.5) * support;
                mass[b] += blackman_harris_window(x, support);
            }
            total += mass[b];
        }
        for (uint64_t seed : k_seeds) {
            const uint64_t n = 1000000;
            std::vector<double> obs(bins, 0.0), exp(bins);
            for (int b = 0; b < bins; ++b) exp[b] = mass[b] / total * double(n);
            Rng rng(seed, 91, 92);
            for (uint64_t k = 0; k < n; ++k) {
                const float x = f.sample(rng.uniform2()).x;
                const int b = std::clamp(int((double(x) / support + 0.5) * bins), 0, bins - 1);
                obs[b] += 1.0;
            }
            const Chi2Outcome r = test::chi2_gof(obs, exp);
            EXPECT_TRUE(r.pass) << "width " << width << " seed " << seed << ": " << r.message;
        }
    }
}

TEST(FilterSampler, TwoAxesAreIndependent) {
    // The 2-D offset is a product of two 1-D samples: the joint histogram of the signs is uniform.
    const FilterSampler f(1.5f);
    Rng rng(101, 102, 103);
    std::vector<double> obs(4, 0.0), exp(4, 250000.0);
    for (int k = 0; k < 1000000; ++k) {
        const Vec2 o = f.sample(rng.uniform2());
        obs[(o.x > 0.f ? 1 : 0) + (o.y > 0.f ? 2 : 0)] += 1.0;
    }
    const Chi2Outcome r = test::chi2_gof(obs, exp);
    EXPECT_TRUE(r.pass) << r.message;
}

TEST(FilterSampler, DegenerateWidthsGiveFiniteOffsets) {
    // filter_width reaches the core straight from Python (ReferenceParams): 0, negative, NaN and Inf
    // must not turn every camera ray into NaN.
    for (float width : {0.f, -1.f, std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()}) {
        const FilterSampler f(width);
        EXPECT_TRUE(is_finite(f.width()) && f.width() > 0.f) << "width " << width;
        for (float u : {0.f, 0.3f, 0.5f, 0.999f}) {
            const Vec2 o = f.sample(Vec2{u, 1.f - u});
            EXPECT_TRUE(is_finite(o.x) && is_finite(o.y)) << "width " << width << " u " << u;
        }
    }
}

// ---- R2 pixel positions ----------------------------------------------------------------------

// With a uniform random rotation, the point of any fixed index is uniform on the unit square (what
// keeps every frame's estimate unbiased): chi-square on 16 x 16 cells at several indices.
TEST(R2Chi2, RotatedPointOfAnyIndexIsUniform) {
    const int n = 16;
    for (uint64_t index : {uint64_t(0), uint64_t(7), uint64_t(123456789), uint64_t(1) << 40}) {
        std::vector<double> obs(n * n, 0.0), exp(n * n, double(k_warp_samples) / (n * n));
        Rng rng(index + 5, 21, 22);
        for (uint64_t k = 0; k < k_warp_samples; ++k) {
            const Vec2 p = r2_point(index, rng.uniform2());
            obs[size_t(std::min(int(p.y * n), n - 1)) * n + size_t(std::min(int(p.x * n), n - 1))] += 1.0;
        }
        const Chi2Outcome r = test::chi2_gof(obs, exp);
        EXPECT_TRUE(r.pass) << "index " << index << ": " << r.message;
    }
}

// Consecutive points of one rotated sequence are spread evenly (what lowers the error of an average
// over frames): 16 consecutive points leave at most 2 in any cell of a 4 x 4 grid and no gap in
// either coordinate wider than 3.5/16 - where 16 independent points put 4 or more in one cell 22 %
// of the time. (Every other point, or every 4th, would not be: 2 alpha and 4 alpha are close to
// 1/2 and 0 in x, which is why the G-buffer gives each use its own consecutive sequence.)
TEST(R2, ConsecutivePointsAreStratified) {
    Rng rng(31, 32, 33);
    for (int trial = 0; trial < 1000; ++trial) {
        const Vec2 shift = rng.uniform2();
        const uint64_t start =
            uint64_t(rng.uniform() * 1e6f) * uint64_t(trial % 3 == 0 ? 1 : 5) + (uint64_t(trial) << 33);
        int cells[16] = {};
        std::vector<float> xs, ys;
        for (uint64_t i = 0; i < 16; ++i) {
            const Vec2 p = r2_point(start + i, shift);
            ASSERT_TRUE(p.x >= 0.f && p.x < 1.f && p.y >= 0.f && p.y < 1.f);
            ++cells[std::min(int(p.y * 4), 3) * 4 + std::min(int(p.x * 4), 3)];
            xs.push_back(p.x);
            ys.push_back(p.y);
        }
        for (int c : cells) ASSERT_LE(c, 2) << "trial " << trial;
        for (std::vector<float>* v : {&xs, &ys}) {
            std::sort(v->begin(), v->end());
            float gap = v->front() + 1.f - v->back();  // wrapping around
            for (size_t i = 1; i < v->size(); ++i) gap = std::max(gap, (*v)[i] - (*v)[i - 1]);
            ASSERT_LE(gap, 3.5f / 16.f) << "trial " << trial;
        }
    }
}

TEST(R2, StaysInsideTheUnitSquareAtTheExtremes) {
    const float below_one = 0x1.fffffep-1f;
    for (uint64_t n : {uint64_t(0), uint64_t(1), uint64_t(1) << 32, uint64_t(1) << 62, ~uint64_t(0)})
        for (Vec2 shift : {Vec2{0.f, 0.f}, Vec2{below_one, below_one}, Vec2{0.5f, 0.9999999f}}) {
            const Vec2 p = r2_point(n, shift);
            EXPECT_TRUE(p.x >= 0.f && p.x < 1.f && p.y >= 0.f && p.y < 1.f) << n;
        }
}

}  // namespace
}  // namespace restir
