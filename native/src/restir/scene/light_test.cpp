// Tests of scene/light: for every light type, sample_light() against light_pdf_sa() (pbrt-v4's
// PdfMethod idea), normalisation of the solid-angle pdf, a spherical chi-square test of the sampled
// directions against that pdf, irradiance estimates against closed forms, light_eval() and
// intersect_light() against the samples, and finalize_light() on bad input.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "restir/core/math.h"
#include "restir/core/rng.h"
#include "restir/core/sampling.h"
#include "restir/core/sanitize.h"
#include "restir/scene/light.h"

#include "restir/core/chi2_test.h"

namespace restir {
namespace {

constexpr float k_nan = std::numeric_limits<float>::quiet_NaN();
constexpr float k_inf = std::numeric_limits<float>::infinity();

// ---- Light configurations -----------------------------------------------------------------------------

struct Config {
    Config(std::string n, const LightDesc& l) : name(std::move(n)), light(l) {}
    std::string name;
    LightDesc light;
    Vec3 centre;         // for receivers and the grid axis
    float bound = 1.f;   // bounding-sphere radius around `centre`
    bool one_sided = false;  // receivers must be on the +direction side
    float cone_cos = -2.f;   // SPOT: receivers within this cone around the axis (lit ones)
    bool distant = false;    // SUN / WORLD
    bool use_normal = true;  // WORLD: sample with the receiver normal (cosine) or without (sphere)
    bool float_cone_case = false;  // SUN with 1 - cos(half) ~ 1e-5: tested on its own (see below)
};

LightDesc finalized(LightDesc l) {
    EXPECT_TRUE(finalize_light(l));
    return l;
}

LightDesc point_light(float radius, bool soft, Vec3 pos = Vec3(0.3f, -0.2f, 1.0f)) {
    LightDesc l;
    l.type = LightType::Point;
    l.position = pos;
    l.radius = radius;
    l.soft_falloff = soft;
    l.emission = Vec3(10.f);
    return finalized(l);
}

LightDesc spot_light(float radius, float half_angle, float blend) {
    LightDesc l;
    l.type = LightType::Spot;
    l.position = Vec3(0.f, 0.f, 2.f);
    l.direction = Vec3(0.f, 0.f, -1.f);
    l.radius = radius;
    l.soft_falloff = false;
    l.spot_half_angle = half_angle;
    l.spot_blend = blend;
    l.emission = Vec3(10.f);
    return finalized(l);
}

LightDesc rect_light(Vec3 u, Vec3 v, Vec3 dir = Vec3(0.f, 0.f, -1.f)) {
    LightDesc l;
    l.type = LightType::Rect;
    l.position = Vec3(0.1f, 0.2f, 1.5f);
    l.direction = dir;
    l.axis_u = u;
    l.axis_v = v;
    l.emission = Vec3(2.f);
    return finalized(l);
}

LightDesc disk_light(Vec3 u, Vec3 v) {
    LightDesc l = rect_light(u, v);
    l.type = LightType::Disk;
    return finalized(l);
}

LightDesc sun_light(float half_angle, Vec3 dir = safe_normalize(Vec3(0.2f, 0.1f, -1.f))) {
    LightDesc l;
    l.type = LightType::Sun;
    l.direction = dir;
    l.sun_half_angle = half_angle;
    l.emission = Vec3(3.f);
    return finalized(l);
}

LightDesc triangle_light(Vec3 a, Vec3 b, Vec3 c) {
    LightDesc l;
    l.type = LightType::Triangle;
    l.position = a;
    l.axis_u = b - a;
    l.axis_v = c - a;
    l.emission = Vec3(1.5f);
    return finalized(l);
}

LightDesc world_light() {
    LightDesc l;
    l.type = LightType::World;
    l.emission = Vec3(0.7f);
    return finalized(l);
}

std::vector<Config> non_delta_configs() {
    std::vector<Config> c;
    {
        Config k{"point sphere r=0.4", point_light(0.4f, false)};
        k.centre = k.light.position;
        k.bound = 0.4f;
        c.push_back(k);
    }
    {
        Config k{"point soft-falloff disk r=0.4", point_light(0.4f, true)};
        k.centre = k.light.position;
        k.bound = 0.4f;
        c.push_back(k);
    }
    {
        Config k{"spot sphere r=0.3", spot_light(0.3f, 1.2f, 0.2f)};
        k.centre = k.light.position;
        k.bound = 0.3f;
        k.cone_cos = std::cos(1.f);
        c.push_back(k);
    }
    {
        // 0.6 x 0.3, rotated 45 degrees about its normal.
        Config k{"rect 0.6x0.3 rotated", rect_light(Vec3(0.2121f, 0.2121f, 0.f), Vec3(-0.1061f, 0.1061f, 0.f))};
        k.centre = k.light.position;
        k.bound = length(k.light.axis_u) + length(k.light.axis_v);
        k.one_sided = true;
        c.push_back(k);
    }
    {
        Config k{"disk r=0.5", disk_light(Vec3(0.5f, 0.f, 0.f), Vec3(0.f, 0.5f, 0.f))};
        k.centre = k.light.position;
        k.bound = 0.5f;
        k.one_sided = true;
        c.push_back(k);
    }
    {
        Config k{"ellipse 0.6x0.2 tilted", disk_light(Vec3(0.6f, 0.f, 0.f), Vec3(0.f, 0.2f * 0.8f, 0.2f * 0.6f))};
        k.centre = k.light.position;
        k.bound = 0.6f;
        k.one_sided = true;
        c.push_back(k);
    }
    {
        const Vec3 a(0.f, 0.f, 1.f), b(0.8f, 0.1f, 1.2f), cc(0.2f, 0.7f, 0.9f);
        Config k{"triangle", triangle_light(a, b, cc)};
        k.centre = (a + b + cc) * (1.f / 3.f);
        k.bound = std::max({length(a - k.centre), length(b - k.centre), length(cc - k.centre)});
        c.push_back(k);
    }
    {
        Config k{"sun half-angle 0.1", sun_light(0.1f)};
        k.distant = true;
        c.push_back(k);
    }
    {
        Config k{"sun half-angle 0.00459 (Blender default)", sun_light(0.00459f)};
        k.distant = true;
        k.float_cone_case = true;
        c.push_back(k);
    }
    {
        Config k{"world, cosine sampling", world_light()};
        k.distant = true;
        c.push_back(k);
    }
    {
        Config k{"world, no normal", world_light()};
        k.distant = true;
        k.use_normal = false;
        c.push_back(k);
    }
    return c;
}

// A receiver that sees the whole light: outside its bounding sphere, in front of one-sided lights.
LightSampleContext random_receiver(const Config& k, Rng& rng) {
    LightSampleContext ctx;
    ctx.n = safe_normalize(sample_uniform_sphere(rng.uniform2()));
    if (k.distant) {
        ctx.p = Vec3(rng.uniform() * 4.f - 2.f, rng.uniform() * 4.f - 2.f, rng.uniform() * 4.f - 2.f);
        if (k.light.type == LightType::Sun) ctx.n = -k.light.direction;
        if (!k.use_normal) ctx.n = Vec3(0.f);
        return ctx;
    }
    for (;;) {
        Vec3 d = sample_uniform_sphere(rng.uniform2());
        if (k.one_sided && dot(d, k.light.direction) < 0.25f) continue;
        // Two-sided flat lights (triangles) seen edge-on subtend a sliver the test grids cannot
        // resolve: keep receivers off the light's plane, as for the one-sided ones.
        if (k.light.type == LightType::Triangle && std::fabs(dot(d, k.light.direction)) < 0.25f) continue;
        if (dot(d, k.light.direction) < k.cone_cos) continue;
        const float dist = k.bound * (1.3f + 3.f * rng.uniform());
        ctx.p = k.centre + d * dist;
        return ctx;
    }
}

// Möller-Trumbore in double, for the triangle light (the only type intersect_light() leaves to Embree).
bool hit_triangle(const LightDesc& l, Vec3 o, Vec3 d, float& t_out) {
    const double e1[3] = {l.axis_u.x, l.axis_u.y, l.axis_u.z}, e2[3] = {l.axis_v.x, l.axis_v.y, l.axis_v.z};
    const double dd[3] = {d.x, d.y, d.z};
    const double p[3] = {dd[1] * e2[2] - dd[2] * e2[1], dd[2] * e2[0] - dd[0] * e2[2], dd[0] * e2[1] - dd[1] * e2[0]};
    const double det = e1[0] * p[0] + e1[1] * p[1] + e1[2] * p[2];
    if (std::fabs(det) < 1e-14) return false;
    const double s[3] = {o.x - l.position.x, o.y - l.position.y, o.z - l.position.z};
    const double u = (s[0] * p[0] + s[1] * p[1] + s[2] * p[2]) / det;
    if (u < 0.0 || u > 1.0) return false;
    const double q[3] = {s[1] * e1[2] - s[2] * e1[1], s[2] * e1[0] - s[0] * e1[2], s[0] * e1[1] - s[1] * e1[0]};
    const double v = (dd[0] * q[0] + dd[1] * q[1] + dd[2] * q[2]) / det;
    if (v < 0.0 || u + v > 1.0) return false;
    const double t = (e2[0] * q[0] + e2[1] * q[1] + e2[2] * q[2]) / det;
    if (!(t > 0.0)) return false;
    t_out = float(t);
    return true;
}

// Where (and whether) direction wi from the receiver reaches the light's surface.
bool light_hit(const LightDesc& l, const LightSampleContext& ctx, Vec3 wi, float& dist) {
    switch (l.type) {
        case LightType::Sun:
        case LightType::World:
            dist = k_infinity;
            return true;
        case LightType::Triangle:
            return hit_triangle(l, ctx.p, wi, dist);
        default:
            dist = intersect_light(l, ctx.p, wi, 0.f, k_infinity);
            return dist > 0.f;
    }
}

// The solid-angle density of direction wi, as the renderer would evaluate it for a BSDF-sampled hit.
double direction_pdf(const LightDesc& l, const LightSampleContext& ctx, Vec3 wi) {
    float dist;
    if (!light_hit(l, ctx, wi, dist)) return 0.0;
    return double(light_pdf_sa(l, ctx, wi, dist));
}

test::SphericalGrid grid_for(const Config& k, const LightSampleContext& ctx) {
    test::SphericalGrid g;
    if (k.light.type == LightType::Sun) {
        g.frame = Frame::from_normal(-k.light.direction);
        g.t_max = 1.3 * (1.0 - std::cos(double(k.light.sun_half_angle)));
    } else if (k.light.type == LightType::World) {
        g.frame = Frame::from_normal(k.use_normal ? ctx.n : Vec3(0.f, 0.f, 1.f));
        g.t_max = 2.0;
        g.n_t = 33;
    } else if ((k.light.type == LightType::Point || k.light.type == LightType::Spot) && k.light.radius > 0.f) {
        // Sphere or facing disk: the support is a cone around the centre; put the grid's edge on it.
        const Vec3 to_c = k.centre - ctx.p;
        const double d2 = length_sq(to_c), r2 = double(k.light.radius) * k.light.radius;
        const double s2 = k.light.soft_falloff ? r2 / (r2 + d2) : r2 / d2;
        g.frame = Frame::from_normal(safe_normalize(to_c));
        g.t_max = s2 / (1.0 + std::sqrt(1.0 - s2));
    } else {
        const Vec3 to_c = k.centre - ctx.p;
        const double d = length(to_c);
        const double s2 = std::min(1.0, double(k.bound) * k.bound / (d * d));
        g.frame = Frame::from_normal(safe_normalize(to_c));
        g.t_max = std::min(2.0, 1.02 * s2 / (1.0 + std::sqrt(1.0 - s2)));
    }
    return g;
}

// ---- sample_light vs light_pdf_sa / light_eval / intersect_light --------------------------------------

TEST(LightSampling, PdfOfSampledDirectionMatchesLightPdf) {
    for (const Config& k : non_delta_configs()) {
        Rng rng(1, 2, 3);
        int mismatches = 0, samples = 0;
        for (int r = 0; r < 30; ++r) {
            const LightSampleContext ctx = random_receiver(k, rng);
            for (int s = 0; s < 400; ++s) {
                LightSample ls;
                if (!sample_light(k.light, ctx, rng.uniform2(), ls)) continue;
                ++samples;
                ASSERT_FALSE(ls.delta) << k.name;
                ASSERT_NEAR(length(ls.wi), 1.f, 1e-5f) << k.name;
                const float pdf = light_pdf_sa(k.light, ctx, ls.wi, ls.dist);
                if (!(std::fabs(pdf - ls.pdf_sa) <= 1e-3f * ls.pdf_sa)) {
                    if (++mismatches <= 3)
                        ADD_FAILURE() << k.name << ": sample pdf " << ls.pdf_sa << " but light_pdf_sa " << pdf;
                }
                // The BSDF-sampling path evaluates the same radiance through light_eval().
                const Vec3 le = light_eval(k.light, ctx.p, ls.wi, ls.dist);
                EXPECT_NEAR(le.x, ls.radiance.x, 1e-4f * ls.radiance.x) << k.name;
            }
        }
        EXPECT_EQ(mismatches, 0) << k.name << " (" << samples << " samples)";
        EXPECT_GT(samples, 6000) << k.name;
    }
}

TEST(LightSampling, RayAlongSampledDirectionHitsTheLightAtDist) {
    for (const Config& k : non_delta_configs()) {
        if (!light_is_intersectable(k.light)) continue;
        Rng rng(4, 5, 6);
        int misses = 0;
        for (int r = 0; r < 30; ++r) {
            const LightSampleContext ctx = random_receiver(k, rng);
            for (int s = 0; s < 200; ++s) {
                LightSample ls;
                if (!sample_light(k.light, ctx, rng.uniform2(), ls)) continue;
                const float t = intersect_light(k.light, ctx.p, ls.wi, 0.f, k_infinity);
                if (!(std::fabs(t - ls.dist) <= 1e-3f * ls.dist)) {
                    if (++misses <= 3) ADD_FAILURE() << k.name << ": dist " << ls.dist << " but intersect_light " << t;
                }
                EXPECT_LT(length(ls.position - (ctx.p + ls.wi * ls.dist)), 1e-3f * ls.dist) << k.name;
            }
        }
        EXPECT_EQ(misses, 0) << k.name;
    }
}

// Blender object transforms can shear (a rotated child of a non-uniformly scaled parent), which makes
// a rect light a parallelogram (the LightDesc comment says so) and a disk light a general ellipse.
// Sampling uses q = c + a u + b v; intersect_light() must find those very points.
TEST(LightSampling, ShearedRectAndDiskAreIntersectedWhereTheyAreSampled) {
    const Vec3 u(0.5f, 0.f, 0.f), v(0.35f, 0.3f, 0.f);  // 40 degrees apart
    for (LightType type : {LightType::Rect, LightType::Disk}) {
        LightDesc l = rect_light(u, v);
        l.type = type;
        ASSERT_TRUE(finalize_light(l));
        const LightSampleContext ctx{Vec3(0.2f, 0.1f, 0.f), Vec3(0.f, 0.f, 1.f)};
        Rng rng(7, 8, 9);
        int misses = 0, n = 0;
        for (int s = 0; s < 2000; ++s) {
            LightSample ls;
            if (!sample_light(l, ctx, rng.uniform2(), ls)) continue;
            ++n;
            const float t = intersect_light(l, ctx.p, ls.wi, 0.f, k_infinity);
            if (!(std::fabs(t - ls.dist) <= 1e-3f * ls.dist)) ++misses;
        }
        EXPECT_EQ(misses, 0) << (type == LightType::Rect ? "parallelogram" : "sheared ellipse") << ": " << misses
                             << " of " << n << " sampled points are not hit by intersect_light()";
    }
}

// ---- pdf normalisation and chi-square ------------------------------------------------------------------

TEST(LightSampling, SolidAnglePdfIntegratesToOne) {
    for (const Config& k : non_delta_configs()) {
        Rng rng(11, 12, 13);
        for (int r = 0; r < 3; ++r) {
            const LightSampleContext ctx = random_receiver(k, rng);
            test::SphericalGrid g = grid_for(k, ctx);
            g.n_t = 96;
            g.n_phi = 192;
            g.sub = 6;
            const auto p = test::spherical_cell_probabilities(g, [&](Vec3 wi) { return direction_pdf(k.light, ctx, wi); });
            double sum = 0.0;
            for (double x : p) sum += x;
            EXPECT_NEAR(sum, 1.0, 0.01) << k.name << " receiver " << r;
        }
    }
}

void expect_directions_follow_pdf(const Config& k, uint64_t& seed) {
    Rng rng(21, 22, 23);
    for (int r = 0; r < 2; ++r) {
        const LightSampleContext ctx = random_receiver(k, rng);
        test::SphericalGrid g = grid_for(k, ctx);
        g.sub = 12;
        const uint64_t n = 300000;
        const test::Chi2Outcome res = test::spherical_chi2(
            g,
            [&](Rng& rr, Vec3& d) {
                LightSample ls;
                if (!sample_light(k.light, ctx, rr.uniform2(), ls)) return false;
                d = ls.wi;
                return true;
            },
            [&](Vec3 wi) { return direction_pdf(k.light, ctx, wi); }, n, ++seed, nullptr,
            // slivers of edge cells thinner than the refined quadrature resolves
            5e-5 * double(n));
        EXPECT_TRUE(res.pass) << k.name << " receiver " << r << ": " << res.message;
    }
}

TEST(LightSamplingChi2, SampledDirectionsFollowThePdf) {
    uint64_t seed = 100;
    for (const Config& k : non_delta_configs())
        if (!k.float_cone_case) expect_directions_follow_pdf(k, seed);
}

// The default Blender sun (angle 0.526 deg) has 1 - cos(half) = 1.05e-5. light_pdf_sa() and
// light_eval() decide "inside the disk" with dot(wi, -dir) >= sun_cos_max in float, where one ulp of
// the cosine is 0.6 % of 1 - cos: the disk that BSDF-sampled rays see (and MIS weights assume) is
// about 1 % larger than the cone sample_light() draws from.
TEST(LightSamplingChi2, BlenderDefaultSunDiskIsTheSampledDisk) {
    uint64_t seed = 200;
    for (const Config& k : non_delta_configs())
        if (k.float_cone_case) expect_directions_follow_pdf(k, seed);
}

// ---- irradiance against closed forms --------------------------------------------------------------------

struct Estimate {
    double mean = 0.0, stderr_ = 0.0;
};

// E = int L cos / pdf, one light sample per estimate (the NEE estimator of the renderer, unshadowed).
Estimate irradiance(const LightDesc& l, Vec3 p, Vec3 n, int samples, uint64_t seed, bool pass_normal = true) {
    Rng rng(seed, 31, 32);
    double s = 0.0, s2 = 0.0;
    const LightSampleContext ctx{p, pass_normal ? n : Vec3(0.f)};
    for (int i = 0; i < samples; ++i) {
        LightSample ls;
        double v = 0.0;
        if (sample_light(l, ctx, rng.uniform2(), ls)) {
            const double c = std::max(0.f, dot(n, ls.wi));
            v = double(ls.radiance.x) * c / double(ls.pdf_sa);
        }
        s += v;
        s2 += v * v;
    }
    Estimate e;
    e.mean = s / samples;
    e.stderr_ = std::sqrt(std::max(0.0, s2 / samples - e.mean * e.mean) / samples);
    return e;
}

void expect_irradiance(const LightDesc& l, Vec3 p, Vec3 n, double expected, const std::string& what,
                       int samples = 200000, bool pass_normal = true) {
    const Estimate e = irradiance(l, p, n, samples, 77, pass_normal);
    EXPECT_NEAR(e.mean, expected, 5.0 * e.stderr_ + 2e-3 * expected)
        << what << ": estimate " << e.mean << " +- " << e.stderr_ << ", analytic " << expected;
}

// Lambert's formula for a uniformly emitting polygon: E = L/2 sum_i theta_i (n . unit(r_i x r_i+1)).
double lambert_polygon(const std::vector<Vec3>& verts, Vec3 p, Vec3 n, double L) {
    double sum = 0.0;
    for (size_t i = 0; i < verts.size(); ++i) {
        const Vec3 a = safe_normalize(verts[i] - p), b = safe_normalize(verts[(i + 1) % verts.size()] - p);
        const double theta = std::acos(std::clamp(double(dot(a, b)), -1.0, 1.0));
        sum += theta * double(dot(n, safe_normalize(cross(a, b))));
    }
    return 0.5 * L * std::fabs(sum);
}

TEST(LightIrradiance, PointLightIsInverseSquareTimesCosine) {
    const LightDesc l = point_light(0.f, true, Vec3(0.f, 0.f, 2.f));
    EXPECT_FALSE(light_is_intersectable(l));
    const Vec3 p(0.5f, 0.f, 0.f);
    const Vec3 n = safe_normalize(Vec3(0.2f, 0.f, 1.f));
    LightSample ls;
    ASSERT_TRUE(sample_light(l, {p, n}, Vec2{0.3f, 0.7f}, ls));
    EXPECT_TRUE(ls.delta);
    EXPECT_EQ(ls.pdf_sa, 1.f);
    const Vec3 d = l.position - p;
    EXPECT_NEAR(ls.radiance.x * dot(n, ls.wi), 10.0 * dot(n, safe_normalize(d)) / length_sq(d), 1e-5);
    EXPECT_EQ(light_pdf_sa(l, {p, n}, ls.wi, ls.dist), 0.f);  // delta: never hit by BSDF sampling
}

TEST(LightIrradiance, SphereLightMatchesInverseSquareLaw) {
    // A uniformly emitting sphere above the horizon: E = pi L sin^2(theta) cos(alpha) = I cos(alpha) / d^2.
    const float d = 2.f;
    for (float r : {1.f, 0.2f, 0.02f}) {
        for (float alpha_deg : {0.f, 40.f}) {
            const LightDesc l = point_light(r, false, Vec3(0.f, 0.f, d));
            const float a = alpha_deg * k_pi / 180.f;
            const Vec3 n(std::sin(a), 0.f, std::cos(a));
            expect_irradiance(l, Vec3(0.f), n, 10.0 * std::cos(a) / (d * d),
                              "sphere r/d=" + std::to_string(r / d) + " alpha=" + std::to_string(alpha_deg));
        }
    }
}

// Small or distant sphere lights (r/d <= 1e-3: a 1 cm bulb seen from 10 m) are sampled in a cone of
// 1 - cos(theta_max) ~ r^2 / (2 d^2), which float cannot represent when computed as 1 - sqrt(1 - s2):
// the cone (and so the irradiance) is wrong by several percent at r/d = 1e-3, and at r/d = 1e-4 the cone
// is empty (cos_max rounds to 1, pdf 0) and the light goes black.
TEST(LightIrradiance, SmallSphereLightsKeepTheirIrradiance) {
    const float d = 10.f;
    for (float r : {1e-2f, 1e-3f}) {  // r/d = 1e-3, 1e-4
        const LightDesc l = point_light(r, false, Vec3(0.f, 0.f, d));
        expect_irradiance(l, Vec3(0.f), Vec3(0.f, 0.f, 1.f), 10.0 / (d * d), "sphere r/d=" + std::to_string(r / d),
                          20000);
    }
}

TEST(LightIrradiance, SoftFalloffPointLightOnAxis) {
    // Cycles' soft falloff: a disk of radius r facing the receiver, E = I / (r^2 + d^2) on its axis.
    for (float r : {0.5f, 1.f, 3.f}) {
        const float d = 1.5f;
        const LightDesc l = point_light(r, true, Vec3(0.f, 0.f, d));
        expect_irradiance(l, Vec3(0.f), Vec3(0.f, 0.f, 1.f), 10.0 / (r * r + d * d), "soft r=" + std::to_string(r));
    }
}

TEST(LightIrradiance, DiskLightOnAxis) {
    for (float r : {0.2f, 1.f, 4.f}) {
        LightDesc l = rect_light(Vec3(r, 0.f, 0.f), Vec3(0.f, r, 0.f));
        l.type = LightType::Disk;
        ASSERT_TRUE(finalize_light(l));
        const Vec3 p = l.position - Vec3(0.f, 0.f, 1.2f);
        expect_irradiance(l, p, Vec3(0.f, 0.f, 1.f), k_pi * 2.0 * r * r / (r * r + 1.44), "disk r=" + std::to_string(r));
    }
}

TEST(LightIrradiance, EllipseLightMatchesAreaQuadrature) {
    LightDesc l = rect_light(Vec3(0.8f, 0.f, 0.f), Vec3(0.f, 0.3f, 0.f));
    l.type = LightType::Disk;
    ASSERT_TRUE(finalize_light(l));
    const Vec3 p = l.position + Vec3(0.3f, -0.2f, -0.7f);
    const Vec3 n = safe_normalize(Vec3(0.1f, 0.f, 1.f));
    // E = int_A L cos_r cos_l / r^2 dA over the ellipse, midpoint rule in (rho^2, phi).
    double e = 0.0;
    const int nr = 400, nphi = 800;
    const double area = M_PI * 0.8 * 0.3;
    for (int i = 0; i < nr; ++i)
        for (int j = 0; j < nphi; ++j) {
            const double rho = std::sqrt((i + 0.5) / nr), phi = 2.0 * M_PI * (j + 0.5) / nphi;
            const Vec3 q = l.position + l.axis_u * float(rho * std::cos(phi)) + l.axis_v * float(rho * std::sin(phi));
            const Vec3 w = q - p;
            const double d2 = length_sq(w);
            const Vec3 wn = w / std::sqrt(float(d2));
            e += 2.0 * std::max(0.f, dot(n, wn)) * std::max(0.f, -dot(l.direction, wn)) / d2;
        }
    e *= area / (nr * nphi);
    expect_irradiance(l, p, n, e, "ellipse");
}

TEST(LightIrradiance, SquareLightMatchesLambertsFormula) {
    const LightDesc l = rect_light(Vec3(0.5f, 0.f, 0.f), Vec3(0.f, 0.5f, 0.f));
    const Vec3 c = l.position;
    const std::vector<Vec3> quad = {c + Vec3(-0.5f, -0.5f, 0.f), c + Vec3(0.5f, -0.5f, 0.f), c + Vec3(0.5f, 0.5f, 0.f),
                                    c + Vec3(-0.5f, 0.5f, 0.f)};
    struct R { Vec3 p, n; };
    for (const R& r : {R{c - Vec3(0.f, 0.f, 1.f), Vec3(0.f, 0.f, 1.f)},
                       R{c + Vec3(0.4f, -0.3f, -0.6f), safe_normalize(Vec3(-0.3f, 0.2f, 1.f))},
                       R{c + Vec3(0.f, 0.f, -0.2f), Vec3(0.f, 0.f, 1.f)}}) {
        expect_irradiance(l, r.p, r.n, lambert_polygon(quad, r.p, r.n, 2.0), "square");
    }
    // Behind a one-sided light: nothing.
    EXPECT_EQ(irradiance(l, c + Vec3(0.f, 0.f, 1.f), Vec3(0.f, 0.f, -1.f), 1000, 1).mean, 0.0);
}

TEST(LightIrradiance, TriangleLightMatchesLambertsFormulaFromBothSides) {
    const Vec3 a(0.f, 0.f, 1.f), b(1.f, 0.2f, 1.f), c(0.3f, 0.9f, 1.f);
    const LightDesc l = triangle_light(a, b, c);
    EXPECT_NEAR(l.area, 0.5f * length(cross(b - a, c - a)), 1e-6f);
    const Vec3 p_below(0.4f, 0.3f, 0.f), p_above(0.2f, 0.5f, 1.8f);
    expect_irradiance(l, p_below, Vec3(0.f, 0.f, 1.f), lambert_polygon({a, b, c}, p_below, Vec3(0.f, 0.f, 1.f), 1.5),
                      "triangle below");
    // Emission is two-sided (Cycles' emission shader).
    expect_irradiance(l, p_above, Vec3(0.f, 0.f, -1.f), lambert_polygon({a, b, c}, p_above, Vec3(0.f, 0.f, -1.f), 1.5),
                      "triangle above");
}

TEST(LightIrradiance, SunIrradianceAtNormalIncidenceIsItsStrength) {
    for (float half : {0.f, 0.00459f, 0.05f, 0.3f}) {
        const LightDesc l = sun_light(half);
        expect_irradiance(l, Vec3(0.f), -l.direction, 3.0, "sun half-angle " + std::to_string(half), 50000);
    }
    // 60 degrees off normal: E cos 60.
    const LightDesc l = sun_light(0.f, Vec3(0.f, 0.f, -1.f));
    const Vec3 n(std::sin(k_pi / 3.f), 0.f, std::cos(k_pi / 3.f));
    expect_irradiance(l, Vec3(0.f), n, 1.5, "sun at 60 degrees", 10);
}

// Blender's sun angle goes down to 0; below ~0.05 degrees (half-angle ~4e-4 rad) 1 - cos(half) is
// under 1e-7, where cos(half) in float is so coarse that the sampled cone's solid angle is off by
// tens of percent, and below half ~ 3.5e-4 cos rounds to 1: the pdf is 0 and the sun goes black.
TEST(LightIrradiance, TinySunsKeepTheirIrradiance) {
    for (float half : {1e-3f, 4e-4f, 1e-4f, 2e-6f}) {
        const LightDesc l = sun_light(half, Vec3(0.f, 0.f, -1.f));
        expect_irradiance(l, Vec3(0.f), Vec3(0.f, 0.f, 1.f), 3.0, "sun half-angle " + std::to_string(half), 20000);
    }
}

TEST(LightIrradiance, ConstantWorldGivesPiL) {
    const LightDesc l = world_light();
    const Vec3 n = safe_normalize(Vec3(0.3f, -0.5f, 0.8f));
    expect_irradiance(l, Vec3(0.f), n, k_pi * 0.7, "world, cosine sampling");
    expect_irradiance(l, Vec3(0.f), n, k_pi * 0.7, "world, sphere sampling", 200000, false);
}

TEST(LightIrradiance, SpotConeAndBlend) {
    const float half = 0.5f, blend = 0.4f;
    const LightDesc l = spot_light(0.f, half, blend);
    const float cos_spot = std::cos(half);
    auto radiance_at = [&](float angle) {
        const float d = 2.f;
        const Vec3 p = l.position + Vec3(std::sin(angle), 0.f, -std::cos(angle)) * d;
        LightSample ls;
        if (!sample_light(l, {p, Vec3(0.f, 0.f, 1.f)}, Vec2{0.5f, 0.5f}, ls)) return 0.f;
        EXPECT_TRUE(ls.delta);
        return ls.radiance.x * d * d / 10.f;  // attenuation alone
    };
    EXPECT_NEAR(radiance_at(0.f), 1.f, 1e-5f);
    EXPECT_EQ(radiance_at(half + 0.01f), 0.f);
    EXPECT_EQ(radiance_at(1.5f), 0.f);
    EXPECT_EQ(radiance_at(3.f), 0.f);  // behind the spot
    for (float angle : {0.3f, 0.4f, 0.45f, 0.49f}) {
        // Blender/Cycles: smoothstep((cos - cos_spot) / ((1 - cos_spot) * blend)).
        float t = (std::cos(angle) - cos_spot) / ((1.f - cos_spot) * blend);
        t = std::clamp(t, 0.f, 1.f);
        EXPECT_NEAR(radiance_at(angle), t * t * (3.f - 2.f * t), 1e-4f) << angle;
    }
    // Blend 0: a hard edge, no division by zero.
    const LightDesc hard = spot_light(0.f, half, 0.f);
    LightSample ls;
    const Vec3 inside = hard.position + Vec3(std::sin(0.49f), 0.f, -std::cos(0.49f));
    ASSERT_TRUE(sample_light(hard, {inside, Vec3(0.f, 0.f, 1.f)}, Vec2{0.5f, 0.5f}, ls));
    EXPECT_NEAR(ls.radiance.x, 10.f, 1e-4f);
}

// ---- finalize_light on bad input ------------------------------------------------------------------------

TEST(FinalizeLight, RejectsUnusableLights) {
    LightDesc l;
    l.type = LightType::Point;
    l.emission = Vec3(k_nan);
    EXPECT_FALSE(finalize_light(l));
    EXPECT_FALSE(l.enabled);
    l.emission = Vec3(1.f);
    l.position = Vec3(k_nan, 0.f, 0.f);
    EXPECT_FALSE(finalize_light(l));
    l.position = Vec3(0.f, k_inf, 0.f);
    EXPECT_FALSE(finalize_light(l));
    l.position = Vec3(0.f, 0.f, 1e30f);
    EXPECT_FALSE(finalize_light(l));
    l.position = Vec3(0.f);
    l.emission = Vec3(0.f);
    EXPECT_FALSE(finalize_light(l));
    l.emission = Vec3(-1.f, -2.f, -3.f);
    EXPECT_FALSE(finalize_light(l)) << "all-negative emission carries no energy";
    l.emission = Vec3(k_inf);
    EXPECT_FALSE(finalize_light(l));

    LightDesc r = rect_light(Vec3(1.f, 0.f, 0.f), Vec3(0.f, 1.f, 0.f));
    r.axis_u = Vec3(0.f);
    EXPECT_FALSE(finalize_light(r)) << "zero-area rect";
    r.axis_u = Vec3(1.f, 0.f, 0.f);
    r.axis_v = Vec3(2.f, 0.f, 0.f);
    EXPECT_FALSE(finalize_light(r)) << "collinear axes";
    r.axis_v = Vec3(0.f, k_nan, 0.f);
    EXPECT_FALSE(finalize_light(r));
    r.axis_v = Vec3(0.f, 1.f, 0.f);
    r.direction = Vec3(k_nan);
    EXPECT_FALSE(finalize_light(r));
    LightDesc d = rect_light(Vec3(1.f, 0.f, 0.f), Vec3(0.f, 1.f, 0.f));
    d.type = LightType::Disk;
    d.axis_v = Vec3(0.f);
    EXPECT_FALSE(finalize_light(d)) << "zero-area disk";

    LightDesc t;
    t.type = LightType::Triangle;
    t.emission = Vec3(1.f);
    t.axis_u = Vec3(1.f, 0.f, 0.f);
    t.axis_v = Vec3(2.f, 0.f, 0.f);
    EXPECT_FALSE(finalize_light(t)) << "zero-area triangle";

    LightSample ls;
    EXPECT_FALSE(sample_light(t, {Vec3(0.f, 0.f, 1.f), Vec3(0.f, 0.f, -1.f)}, Vec2{0.5f, 0.5f}, ls));
    EXPECT_EQ(light_pdf_sa(t, {Vec3(0.f), Vec3(0.f)}, Vec3(0.f, 0.f, 1.f), 1.f), 0.f);
}

TEST(FinalizeLight, SanitisesWhatItKeeps) {
    LightDesc l;
    l.type = LightType::Point;
    l.emission = Vec3(-1.f, 2.f, k_nan);
    l.radius = k_nan;
    ASSERT_TRUE(finalize_light(l));
    EXPECT_EQ(l.emission.x, 0.f) << "negative emission becomes 0";
    EXPECT_EQ(l.emission.y, 2.f);
    EXPECT_EQ(l.emission.z, 0.f) << "NaN emission becomes 0";
    EXPECT_EQ(l.radius, 0.f);
    l.radius = -1.f;
    ASSERT_TRUE(finalize_light(l));
    EXPECT_EQ(l.radius, 0.f);
    // A radius so small that emission / (pi r^2) overflows behaves as a delta light.
    l.radius = 1e-15f;
    l.emission = Vec3(1e30f);
    ASSERT_TRUE(finalize_light(l));
    EXPECT_TRUE(is_finite(l.radiance));
    LightSample ls;
    ASSERT_TRUE(sample_light(l, {Vec3(0.f, 0.f, -1.f), Vec3(0.f, 0.f, 1.f)}, Vec2{0.5f, 0.5f}, ls));
    EXPECT_TRUE(is_finite(ls.radiance) && is_finite(ls.pdf_sa));

    // Sun: NaN angle = delta; angle above pi/2 clamped.
    LightDesc s = sun_light(0.f);
    s.sun_half_angle = k_nan;
    ASSERT_TRUE(finalize_light(s));
    EXPECT_EQ(s.sun_half_angle, 0.f);
    s.sun_half_angle = 10.f;
    ASSERT_TRUE(finalize_light(s));
    EXPECT_LE(s.sun_half_angle, k_pi * 0.5f + 1e-6f);
    EXPECT_TRUE(is_finite(s.radiance));
    // Spot: NaN half-angle / blend do not produce NaN attenuation.
    LightDesc sp = spot_light(0.f, 0.5f, 0.2f);
    sp.spot_half_angle = k_nan;
    sp.spot_blend = k_nan;
    ASSERT_TRUE(finalize_light(sp));
    EXPECT_TRUE(is_finite(sp.cos_spot) && is_finite(sp.spot_smooth));
    // The light power used for selection is finite and non-negative for every kept light.
    for (const Config& k : non_delta_configs()) {
        const double p = light_power(k.light, 10.f);
        EXPECT_TRUE(std::isfinite(p) && p > 0.0) << k.name;
    }
}

// finalize_light() turns a radius whose pi r^2 overflows the radiance into a delta light, but a radius
// whose pi r^2 underflows to 0 (r < ~1e-20, or denormal r^2 under FTZ) keeps radius > 0 with area 0 and
// radiance 0: every sample then fails (pdf = d^2 / 0) and the light is silently black.
TEST(FinalizeLight, RadiusWhoseAreaUnderflowsBehavesAsDelta) {
    for (bool soft : {true, false}) {
        LightDesc l;
        l.type = LightType::Point;
        l.emission = Vec3(5.f);
        l.radius = 1e-30f;
        l.soft_falloff = soft;
        ASSERT_TRUE(finalize_light(l));
        LightSample ls;
        const bool ok = sample_light(l, {Vec3(0.f, 0.f, -2.f), Vec3(0.f, 0.f, 1.f)}, Vec2{0.5f, 0.5f}, ls);
        EXPECT_TRUE(ok) << "soft_falloff " << soft << ": the light produced no sample";
        if (ok) {
            EXPECT_NEAR(ls.radiance.x * dot(Vec3(0.f, 0.f, 1.f), ls.wi) / ls.pdf_sa, 5.f / 4.f, 1e-4f);
        }
    }
}

// ---- receivers in degenerate positions ---------------------------------------------------------------------

TEST(LightSampling, ReceiverOnOrInsideTheLightIsRejectedNotNaN) {
    Rng rng(41, 42, 43);
    for (const Config& k : non_delta_configs()) {
        if (k.distant) continue;
        // Receivers on the light's centre, on its surface and (for spheres) inside it.
        std::vector<Vec3> pts = {k.centre, k.light.position};
        if (k.light.type == LightType::Point || k.light.type == LightType::Spot)
            pts.push_back(k.centre + Vec3(0.f, 0.f, 0.5f * k.light.radius));
        for (const Vec3& p : pts) {
            for (int s = 0; s < 200; ++s) {
                LightSample ls;
                const LightSampleContext ctx{p, Vec3(0.f, 0.f, 1.f)};
                if (!sample_light(k.light, ctx, rng.uniform2(), ls)) continue;
                ASSERT_TRUE(is_finite(ls.pdf_sa) && ls.pdf_sa > 0.f) << k.name;
                ASSERT_TRUE(is_finite(ls.radiance) && is_finite(ls.wi)) << k.name;
                ASSERT_TRUE(is_finite(ls.dist)) << k.name;
            }
        }
    }
    // Delta point light at the receiver.
    const LightDesc l = point_light(0.f, false, Vec3(1.f, 2.f, 3.f));
    LightSample ls;
    EXPECT_FALSE(sample_light(l, {Vec3(1.f, 2.f, 3.f), Vec3(0.f, 0.f, 1.f)}, Vec2{0.5f, 0.5f}, ls));
}

// ---- receivers inside a light's radius (Cycles: lit from inside) -----------------------------------

// Light sampling and BSDF sampling must agree inside the radius: every sampled direction is hit by a
// ray along it at the sampled distance, light_pdf_sa returns the sample's pdf, and light_invert
// returns the uv it came from.
TEST(LightSampling, InsideTheRadiusSampleHitPdfAndInverseAgree) {
    Rng rng(51, 52, 53);
    for (bool soft : {false, true}) {
        const LightDesc l = point_light(1.5f, soft, Vec3(0.f, 0.f, 1.f));
        for (const Vec3& p : {Vec3(0.f, 0.f, 0.f), Vec3(0.3f, -0.4f, 0.2f), Vec3(0.f, 0.f, 1.f)}) {
            for (const Vec3& n : {Vec3(0.f, 0.f, 1.f), Vec3(0.f)}) {
                const LightSampleContext ctx{p, n};
                int ok = 0;
                for (int s = 0; s < 300; ++s) {
                    const Vec2 u = rng.uniform2();
                    LightSample ls;
                    if (!sample_light(l, ctx, u, ls)) continue;
                    ++ok;
                    const float t = intersect_light(l, p, ls.wi, 0.f, 3e38f);
                    ASSERT_GT(t, 0.f) << "soft=" << soft;
                    EXPECT_NEAR(t, ls.dist, 1e-4f * ls.dist) << "soft=" << soft;
                    EXPECT_NEAR(light_pdf_sa(l, ctx, ls.wi, t), ls.pdf_sa, 1e-3f * ls.pdf_sa) << "soft=" << soft;
                    Vec2 uv;
                    ASSERT_TRUE(light_invert(l, ctx, ls.wi, p + ls.wi * t, Vec2{0.f, 0.f}, uv)) << "soft=" << soft;
                    LightSample back;
                    ASSERT_TRUE(sample_light(l, ctx, uv, back));
                    EXPECT_GT(dot(back.wi, ls.wi), 0.9999f) << "soft=" << soft;
                }
                // The centre itself has no disk orientation for the soft light; elsewhere most samples land.
                if (!(soft && p.x == 0.f && p.y == 0.f && p.z == 1.f)) EXPECT_GT(ok, 100) << "soft=" << soft;
            }
        }
    }
}

// Inside a sphere of radiance L, the cosine-weighted estimate of irradiance is exactly pi L: every
// direction of the hemisphere reaches the sphere.
TEST(LightSampling, InsideASphereLightIrradianceIsPiL) {
    const LightDesc l = point_light(2.f, false, Vec3(0.f, 0.f, 0.5f));
    const LightSampleContext ctx{Vec3(0.f, 0.f, 0.f), Vec3(0.f, 0.f, 1.f)};
    Rng rng(61, 62, 63);
    double e = 0.0;
    const int n = 20000;
    for (int s = 0; s < n; ++s) {
        LightSample ls;
        if (!sample_light(l, ctx, rng.uniform2(), ls)) continue;
        e += double(ls.radiance.x) * std::max(0.f, dot(ls.wi, ctx.n)) / double(ls.pdf_sa);
    }
    EXPECT_NEAR(e / n, k_pi * l.radiance.x, 1e-3 * k_pi * l.radiance.x);
}

}  // namespace
}  // namespace restir
