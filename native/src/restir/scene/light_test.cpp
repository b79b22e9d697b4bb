// Tests of scene/light: for every light type, sample_light() against light_pdf_sa() (pbrt-v4's
// PdfMethod idea), normalisation of the solid-angle pdf, a spherical chi-square test of the sampled
// directions against that pdf, light_eval() and intersect_light() against the samples, and
// receivers in degenerate positions. Irradiance and finalize_light(): light_irradiance_test.cpp.
#include <gtest/gtest.h>

#include "restir/scene/light_test_util.h"

namespace restir {
namespace {

using namespace light_test;

// ---- sample_light vs light_pdf_sa / light_eval / intersect_light --------------------------------------

TEST(LightSampling, PdfOfSampledDirectionMatchesLightPdf) {
    for (const Config& k : non_delta_configs()) {
        Rng rng(1, 2, 3);
        int mismatches = 0, samples = 0;
        for (int r = 0; r < 30; ++r) {
            const LightSampleContext ctx = random_receiver(k, rng);
            for (int s = 0; s < 400; ++s) {
                const std::optional<LightSample> sampled = sample_light(k.light, ctx, rng.uniform2());
                if (!sampled) continue;
                const LightSample& ls = *sampled;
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
                const std::optional<LightSample> sampled = sample_light(k.light, ctx, rng.uniform2());
                if (!sampled) continue;
                const LightSample& ls = *sampled;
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
            const std::optional<LightSample> sampled = sample_light(l, ctx, rng.uniform2());
            if (!sampled) continue;
            const LightSample& ls = *sampled;
            ++n;
            const float t = intersect_light(l, ctx.p, ls.wi, 0.f, k_infinity);
            if (!(std::fabs(t - ls.dist) <= 1e-3f * ls.dist)) ++misses;
        }
        EXPECT_EQ(misses, 0) << (type == LightType::Rect ? "parallelogram" : "sheared ellipse") << ": " << misses
                             << " of " << n << " sampled points are not hit by intersect_light()";
    }
}

// ---- pdf normalisation and chi-square ------------------------------------------------------------------

// The solid-angle pdf integrates to the probability that sample_light() returns a sample: 1 for
// every light but those that sample a window and drop its points that cannot reach the receiver
// (a spread light's window corners, a spread disk's window outside the disk).
TEST(LightSampling, SolidAnglePdfIntegratesToTheSampleRate) {
    for (const Config& k : non_delta_configs()) {
        Rng rng(11, 12, 13);
        for (int r = 0; r < 3; ++r) {
            const LightSampleContext ctx = random_receiver(k, rng);
            test::SphericalGrid g = grid_for(k, ctx);
            g.n_t = 96;
            g.n_phi = 192;
            g.sub = 6;
            const auto p =
                test::spherical_cell_probabilities(g, [&](Vec3 wi) { return direction_pdf(k.light, ctx, wi); });
            double sum = 0.0;
            for (double x : p) sum += x;
            const int n = 100000;
            int ok = 0;
            Rng srng(7, uint64_t(r), 9);
            for (int i = 0; i < n; ++i) {
                ok += sample_light(k.light, ctx, srng.uniform2()).has_value() ? 1 : 0;
            }
            const double rate = double(ok) / n;
            const bool windowed = k.light.spread_norm > 0.f;
            EXPECT_NEAR(sum, rate, 0.01 + 4.0 * std::sqrt(rate * (1.0 - rate) / n)) << k.name << " receiver " << r;
            if (!windowed) EXPECT_NEAR(sum, 1.0, 0.01) << k.name << " receiver " << r;
            if (windowed) EXPECT_GT(rate, 0.3) << k.name << " receiver " << r;  // the window is tight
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
                const std::optional<LightSample> sampled = sample_light(k.light, ctx, rr.uniform2());
                if (!sampled) return false;
                const LightSample& ls = *sampled;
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
                const LightSampleContext ctx{p, Vec3(0.f, 0.f, 1.f)};
                const std::optional<LightSample> sampled = sample_light(k.light, ctx, rng.uniform2());
                if (!sampled) continue;
                const LightSample& ls = *sampled;
                ASSERT_TRUE(is_finite(ls.pdf_sa) && ls.pdf_sa > 0.f) << k.name;
                ASSERT_TRUE(is_finite(ls.radiance) && is_finite(ls.wi)) << k.name;
                ASSERT_TRUE(is_finite(ls.dist)) << k.name;
            }
        }
    }
    // Delta point light at the receiver.
    const LightDesc l = point_light(0.f, false, Vec3(1.f, 2.f, 3.f));
    EXPECT_FALSE(sample_light(l, {Vec3(1.f, 2.f, 3.f), Vec3(0.f, 0.f, 1.f)}, Vec2{0.5f, 0.5f}).has_value());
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
                    const std::optional<LightSample> sampled = sample_light(l, ctx, u);
                    if (!sampled) continue;
                    const LightSample& ls = *sampled;
                    ++ok;
                    const float t = intersect_light(l, p, ls.wi, 0.f, 3e38f);
                    ASSERT_GT(t, 0.f) << "soft=" << soft;
                    EXPECT_NEAR(t, ls.dist, 1e-4f * ls.dist) << "soft=" << soft;
                    EXPECT_NEAR(light_pdf_sa(l, ctx, ls.wi, t), ls.pdf_sa, 1e-3f * ls.pdf_sa) << "soft=" << soft;
                    Vec2 uv;
                    ASSERT_TRUE(light_invert(l, ctx, ls.wi, p + ls.wi * t, Vec2{0.f, 0.f}, uv)) << "soft=" << soft;
                    const std::optional<LightSample> sampled_back = sample_light(l, ctx, uv);
                    ASSERT_TRUE(sampled_back.has_value());
                    const LightSample& back = *sampled_back;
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
        const std::optional<LightSample> sampled = sample_light(l, ctx, rng.uniform2());
        if (!sampled) continue;
        const LightSample& ls = *sampled;
        e += double(ls.radiance.x) * std::max(0.f, dot(ls.wi, ctx.n)) / double(ls.pdf_sa);
    }
    EXPECT_NEAR(e / n, k_pi * l.radiance.x, 1e-3 * k_pi * l.radiance.x);
}

}  // namespace
}  // namespace restir
