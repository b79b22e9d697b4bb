// Tests of scene/light: irradiance estimates of every light type against closed forms (inverse
// square, Lambert's polygon formula, disks, spots), and finalize_light() on bad input.
#include <gtest/gtest.h>

#include "restir/scene/light_test_util.h"

namespace restir {
namespace {

using namespace light_test;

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
        double v = 0.0;
        if (const std::optional<LightSample> sampled = sample_light(l, ctx, rng.uniform2())) {
            const LightSample& ls = *sampled;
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
    const std::optional<LightSample> sampled = sample_light(l, {p, n}, Vec2{0.3f, 0.7f});
    ASSERT_TRUE(sampled.has_value());
    const LightSample& ls = *sampled;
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
        expect_irradiance(l, p, Vec3(0.f, 0.f, 1.f), k_pi * 2.0 * r * r / (r * r + 1.44),
                          "disk r=" + std::to_string(r));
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
    struct R {
        Vec3 p, n;
    };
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

// ---- area light spread -----------------------------------------------------------------------------

// Cycles' normalisation keeps the light's power: int over the hemisphere of attenuation x cos = pi
// for every spread (the 1 / (tan h - h) factor, and its third-order form below h = 0.05).
TEST(LightIrradiance, SpreadKeepsTheLightsPower) {
    for (const float deg : {1.f, 5.f, 30.f, 90.f, 150.f, 179.f}) {
        LightDesc l = rect_light(Vec3(0.5f, 0.f, 0.f), Vec3(0.f, 0.5f, 0.f));
        l.spread = deg * k_pi / 180.f;
        ASSERT_TRUE(finalize_light(l)) << deg;
        ASSERT_GT(l.spread_norm, 0.f) << deg;
        double sum = 0.0;
        const int n = 200000;
        for (int i = 0; i < n; ++i) {  // midpoint rule in theta over the lit cone
            const double th = (i + 0.5) / n * 0.5 * double(l.spread);
            sum += double(spread_attenuation(l, float(std::cos(th)))) * std::cos(th) * std::sin(th);
        }
        const double power = 2.0 * k_pi * sum * (0.5 * double(l.spread)) / n;
        EXPECT_NEAR(power, k_pi, 2e-3 * k_pi) << deg << " degrees";
    }
    LightDesc wide = rect_light(Vec3(0.5f, 0.f, 0.f), Vec3(0.f, 0.5f, 0.f));  // 180: no attenuation
    EXPECT_EQ(wide.spread_norm, 0.f);
    EXPECT_EQ(spread_attenuation(wide, 0.01f), 1.f);
}

// Irradiance under a spread rect and disk against a quadrature of L att cos cos / d^2 over the light,
// for receivers inside, at the edge of and (for the disk) outside the lit cone.
TEST(LightIrradiance, SpreadLightsMatchQuadrature) {
    for (const bool disk : {false, true}) {
        LightDesc l = rect_light(Vec3(0.4f, 0.f, 0.f), Vec3(0.f, 0.3f, 0.f));
        if (disk) l.type = LightType::Disk;
        l.spread = 50.f * k_pi / 180.f;
        ASSERT_TRUE(finalize_light(l));
        for (const Vec3 p : {Vec3(0.1f, 0.2f, 0.5f), Vec3(0.6f, 0.1f, 0.4f), Vec3(-0.2f, 0.5f, -0.5f)}) {
            const Vec3 n = safe_normalize(Vec3(0.2f, -0.1f, 1.f));
            const int nq = 1200;
            double q = 0.0;
            for (int i = 0; i < nq; ++i)
                for (int j = 0; j < nq; ++j) {
                    const float a = -1.f + 2.f * (i + 0.5f) / nq, b = -1.f + 2.f * (j + 0.5f) / nq;
                    if (disk && a * a + b * b > 1.f) continue;
                    const Vec3 x = l.position + l.axis_u * a + l.axis_v * b;
                    const Vec3 d = x - p;
                    const double d2 = double(dot(d, d));
                    const double cr = std::max(0.0, double(dot(n, d)) / std::sqrt(d2));
                    const double cl = -double(dot(l.direction, d)) / std::sqrt(d2);
                    if (cl <= 0.0) continue;
                    q += double(l.radiance.x) * double(spread_attenuation(l, float(cl))) * cr * cl / d2;
                }
            q *= 4.0 * double(length(cross(l.axis_u, l.axis_v))) / (double(nq) * nq);
            expect_irradiance(l, p, n, q, std::string(disk ? "disk" : "rect") + " spread 50");
        }
    }
}

// ---- textured emissive triangles -----------------------------------------------------------------

// A 4 x 2 float texture whose red channel steps across the columns, green constant, blue in rows.
Texture stepped_texture() {
    Texture t;
    t.width = 4;
    t.height = 2;
    t.format = TexelFormat::F32;
    const float red[4] = {0.1f, 2.f, 5.f, 0.5f};
    for (uint32_t y = 0; y < 2; ++y)
        for (uint32_t x = 0; x < 4; ++x) {
            const float px[4] = {red[x], 0.3f, y ? 1.5f : 0.2f, 1.f};
            t.f32.insert(t.f32.end(), px, px + 4);
        }
    return t;
}

// Receiver irradiance from a textured triangle: sample_light() against a quadrature of
// int L(x) cos_r cos_l / d^2 dA, near the triangle (solid-angle sampling) and far (area sampling);
// every sample carries the texture at the point it sampled.
TEST(LightIrradiance, TexturedTriangleMatchesQuadratureNearAndFar) {
    const Texture tex = stepped_texture();
    TriangleEmission te;
    te.texture = &tex;
    te.ref.texture = 0;
    te.ref.extension = TexExtension::Extend;
    te.ref.interpolation = TexInterpolation::Linear;
    te.uv0 = {0.f, 0.f};
    te.uv1 = {1.f, 0.f};
    te.uv2 = {0.f, 1.f};
    te.scale = Vec3(2.f);
    const Vec3 a(-1.f, -1.f, 1.f), b(1.5f, -1.f, 1.f), c(-1.f, 1.f, 1.f);
    LightDesc l = triangle_light(a, b, c);
    l.tex_emission = &te;
    l.emission = Vec3(1.f);  // the mean only matters for selection
    for (const Vec3 p : {Vec3(-0.3f, -0.4f, 0.8f), Vec3(0.2f, 0.1f, -6.f)}) {
        const Vec3 n(0.f, 0.f, 1.f);
        // Quadrature over the triangle by area (low-discrepancy points, red channel).
        const int nq = 1 << 20;
        double q = 0.0;
        for (int i = 0; i < nq; ++i) {
            const Vec2 bb = sample_uniform_triangle(r2_point(uint64_t(i), {0.5f, 0.5f}));
            const Vec3 x = a + l.axis_u * bb.x + l.axis_v * bb.y;
            const Vec3 d = x - p;
            const double d2 = double(dot(d, d));
            const double cr = std::max(0.0, double(dot(n, d)) / std::sqrt(d2));
            const double cl = std::fabs(double(dot(l.direction, d))) / std::sqrt(d2);
            q += double(te.radiance(bb).x) * cr * cl / d2;
        }
        q *= double(l.area) / nq;
        const bool near = p.z > 0.f;
        expect_irradiance(l, p, n, q, near ? "near (solid angle)" : "far (area)");
        // Each sample's radiance is the texture at its own point.
        Rng rng(5, 6, 7);
        for (int i = 0; i < 200; ++i) {
            const std::optional<LightSample> sampled = sample_light(l, LightSampleContext{p, n}, rng.uniform2());
            if (!sampled) continue;
            const LightSample& ls = *sampled;
            const Vec3 r = ls.position - a;
            // Barycentrics of the point: solve r = bx axis_u + by axis_v in the triangle's plane.
            const float uu = dot(l.axis_u, l.axis_u), uv = dot(l.axis_u, l.axis_v), vv = dot(l.axis_v, l.axis_v);
            const float ru = dot(r, l.axis_u), rv = dot(r, l.axis_v), det = uu * vv - uv * uv;
            const Vec2 bb{(ru * vv - rv * uv) / det, (rv * uu - ru * uv) / det};
            const Vec3 want = te.radiance(bb);
            ASSERT_NEAR(ls.radiance.x, want.x, 1e-3f * (1.f + want.x)) << i;
            ASSERT_NEAR(ls.radiance.z, want.z, 1e-3f * (1.f + want.z)) << i;
        }
    }
}

// Textured triangles of two Scenes are the same emitter when their contents are (the texture by
// its hash); a different scale or UV is another emitter.
TEST(LightIrradiance, TexturedTrianglesCompareByContent) {
    const Texture tex = stepped_texture(), copy = stepped_texture();
    TriangleEmission e1, e2;
    e1.texture = &tex;
    e2.texture = &copy;
    e1.texture_hash = texture_content_hash(tex);
    e2.texture_hash = texture_content_hash(copy);
    e1.scale = e2.scale = Vec3(2.f);
    e1.uv1 = e2.uv1 = {1.f, 0.f};
    LightDesc a = triangle_light(Vec3(0.f), Vec3(1.f, 0.f, 0.f), Vec3(0.f, 1.f, 0.f)), b = a, plain = a;
    a.tex_emission = &e1;
    b.tex_emission = &e2;
    EXPECT_TRUE(same_emitter(a, b));
    EXPECT_FALSE(same_emitter(a, plain));
    e2.scale = Vec3(2.5f);
    EXPECT_FALSE(same_emitter(a, b));
    e2.scale = e1.scale;
    e2.uv2 = {0.f, 0.5f};
    EXPECT_FALSE(same_emitter(a, b));
    Texture other = stepped_texture();
    other.f32[0] = 0.2f;
    EXPECT_NE(texture_content_hash(other), e1.texture_hash);
}

TEST(LightIrradiance, SpotConeAndBlend) {
    const float half = 0.5f, blend = 0.4f;
    const LightDesc l = spot_light(0.f, half, blend);
    const float cos_spot = std::cos(half);
    auto radiance_at = [&](float angle) {
        const float d = 2.f;
        const Vec3 p = l.position + Vec3(std::sin(angle), 0.f, -std::cos(angle)) * d;
        const std::optional<LightSample> sampled = sample_light(l, {p, Vec3(0.f, 0.f, 1.f)}, Vec2{0.5f, 0.5f});
        if (!sampled) return 0.f;
        const LightSample& ls = *sampled;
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
    const Vec3 inside = hard.position + Vec3(std::sin(0.49f), 0.f, -std::cos(0.49f));
    const std::optional<LightSample> sampled = sample_light(hard, {inside, Vec3(0.f, 0.f, 1.f)}, Vec2{0.5f, 0.5f});
    ASSERT_TRUE(sampled.has_value());
    const LightSample& ls = *sampled;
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

    EXPECT_FALSE(sample_light(t, {Vec3(0.f, 0.f, 1.f), Vec3(0.f, 0.f, -1.f)}, Vec2{0.5f, 0.5f}).has_value());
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
    const std::optional<LightSample> sampled =
        sample_light(l, {Vec3(0.f, 0.f, -1.f), Vec3(0.f, 0.f, 1.f)}, Vec2{0.5f, 0.5f});
    ASSERT_TRUE(sampled.has_value());
    const LightSample& ls = *sampled;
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
        const std::optional<LightSample> ls =
            sample_light(l, {Vec3(0.f, 0.f, -2.f), Vec3(0.f, 0.f, 1.f)}, Vec2{0.5f, 0.5f});
        EXPECT_TRUE(ls.has_value()) << "soft_falloff " << soft << ": the light produced no sample";
        if (ls) {
            EXPECT_NEAR(ls->radiance.x * dot(Vec3(0.f, 0.f, 1.f), ls->wi) / ls->pdf_sa, 5.f / 4.f, 1e-4f);
        }
    }
}

}  // namespace
}  // namespace restir
