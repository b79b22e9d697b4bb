// Tests of scene/light_tree: pmf() sums to one and equals what sample() returns, sampled light
// frequencies match pmf() (chi-square), a light with pmf 0 truly contributes nothing at that
// receiver, cone merging contains both cones, and the build on degenerate input.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <vector>

#include "restir/core/math.h"
#include "restir/core/rng.h"
#include "restir/scene/light.h"
#include "restir/scene/light_tree.h"

#include "restir/core/chi2_test.h"

namespace restir {
namespace {

Vec3 random_dir(Rng& rng) {
    const float z = 2.f * rng.uniform() - 1.f;
    const float phi = k_two_pi * rng.uniform();
    const float r = safe_sqrt(1.f - z * z);
    return {r * std::cos(phi), r * std::sin(phi), z};
}

double u48(Rng& rng) {
    const float a = rng.uniform(), b = rng.uniform();
    return double(a) + double(b) * 0x1p-24;
}

// Every local light type with random placement, orientation and power over 6 decades, plus a
// sun and a world.
std::vector<LightDesc> mixed_lights(uint32_t n, uint32_t seed, bool with_infinite = true) {
    Rng rng(seed, 1, 2);
    std::vector<LightDesc> lights;
    for (uint32_t i = 0; i < n; ++i) {
        LightDesc l;
        l.type = LightType(i % 6 == 4 ? 5 : i % 6 == 5 ? 0 : i % 6);  // Point, Spot, Rect, Disk, Triangle
        l.position = Vec3(20.f * rng.uniform() - 10.f, 20.f * rng.uniform() - 10.f, 6.f * rng.uniform() - 3.f);
        l.direction = random_dir(rng);
        const float s = 0.05f + 0.5f * rng.uniform();
        const Frame f = Frame::from_normal(l.direction);
        l.axis_u = f.t * s;
        l.axis_v = f.b * (s * (0.3f + rng.uniform()));
        if (l.type == LightType::Spot) {
            l.axis_u = f.t;
            l.axis_v = f.b * (0.5f + rng.uniform());  // non-uniform scale: elliptical cone
            l.spot_half_angle = 0.1f + 1.3f * rng.uniform();
            l.spot_square = rng.uniform() < 0.3f;
        }
        if (l.type == LightType::Triangle) l.axis_u = l.axis_u + f.n * (0.2f * rng.uniform());
        l.radius = (i % 3 == 0) ? 0.f : 0.2f * rng.uniform();
        l.soft_falloff = rng.uniform() < 0.5f;
        l.emission = Vec3(std::pow(10.f, 6.f * rng.uniform() - 3.f));
        EXPECT_TRUE(finalize_light(l));
        lights.push_back(l);
    }
    if (with_infinite) {
        LightDesc sun;
        sun.type = LightType::Sun;
        sun.direction = Vec3(0.3f, 0.2f, -1.f);
        sun.emission = Vec3(0.01f);
        sun.sun_half_angle = 0.01f;
        EXPECT_TRUE(finalize_light(sun));
        lights.push_back(sun);
        LightDesc world;
        world.type = LightType::World;
        world.emission = Vec3(0.001f);
        EXPECT_TRUE(finalize_light(world));
        lights.push_back(world);
    }
    return lights;
}

std::vector<LightSampleContext> receivers(uint32_t n, uint32_t seed) {
    Rng rng(seed, 7, 7);
    std::vector<LightSampleContext> r;
    for (uint32_t i = 0; i < n; ++i) {
        LightSampleContext c;
        c.p = Vec3(24.f * rng.uniform() - 12.f, 24.f * rng.uniform() - 12.f, 8.f * rng.uniform() - 4.f);
        c.n = (i % 5 == 4) ? Vec3(0.f) : random_dir(rng);
        r.push_back(c);
    }
    return r;
}

// Probability that the descent stops at a node with no contributing child (by recursion over
// the tree, independent of pmf()).
double dead_end_probability(const LightTree& tree, const LightSampleContext& ctx, int32_t node = 0) {
    const LightTree::Node& n = tree.nodes()[size_t(node)];
    if (n.child < 0) return 0.0;
    const double p = tree.left_probability(ctx, n);
    if (p < 0.0) return 1.0;
    return (p > 0.0 ? p * dead_end_probability(tree, ctx, n.child) : 0.0) +
           (p < 1.0 ? (1.0 - p) * dead_end_probability(tree, ctx, n.child + 1) : 0.0);
}

TEST(LightTree, PmfSumsToOneAndMatchesSample) {
    const auto lights = mixed_lights(300, 1);
    const LightTree tree(lights, 20.f);
    EXPECT_EQ(tree.num_local(), 300u);
    EXPECT_EQ(tree.num_nodes(), 599u);
    for (const LightSampleContext& ctx : receivers(40, 2)) {
        // The pmf sums to 1 less the probability of a dead end (a node whose bounds pass but
        // whose children are both culled; the sample then carries no light and no energy).
        double sum = 0.0;
        for (uint32_t i = 0; i < lights.size(); ++i) sum += tree.pmf(ctx, i);
        EXPECT_NEAR(sum, 1.0 - (1.0 - tree.infinite_share()) * dead_end_probability(tree, ctx), 1e-6);
        EXPECT_LE(sum, 1.0 + 1e-6);
        Rng rng(3, uint64_t(int64_t(ctx.p.x * 1000.f)), 1);  // via int64: a negative float to unsigned is UB
        for (int k = 0; k < 200; ++k) {
            const LightTree::Selection s = tree.sample(ctx, u48(rng));
            if (s.light < 0) continue;
            EXPECT_EQ(s.pmf, tree.pmf(ctx, uint32_t(s.light)));  // bit for bit
        }
    }
}

TEST(LightTree, SampledFrequenciesMatchPmf) {
    const auto lights = mixed_lights(120, 4);
    const LightTree tree(lights, 20.f);
    int receiver = 0;
    for (const LightSampleContext& ctx : receivers(6, 5)) {
        // One cell per light plus one for dead ends.
        std::vector<double> expected(lights.size() + 1), observed(lights.size() + 1, 0.0);
        const int n = 200000;
        double sum = 0.0;
        for (uint32_t i = 0; i < lights.size(); ++i) {
            expected[i] = double(tree.pmf(ctx, i)) * n;
            sum += tree.pmf(ctx, i);
        }
        expected.back() = std::max(0.0, 1.0 - sum) * n;
        Rng rng(6, uint64_t(receiver++), 0);
        for (int k = 0; k < n; ++k) {
            const LightTree::Selection s = tree.sample(ctx, u48(rng));
            observed[s.light < 0 ? lights.size() : size_t(s.light)] += 1.0;
        }
        const test::Chi2Outcome o = test::chi2_gof(observed, expected);
        EXPECT_TRUE(o.pass) << o.message;
    }
}

// The one way a light tree could bias the image: a light that reaches the receiver but gets
// pmf 0. Check every such light with many light samples: no energy towards the upper hemisphere.
TEST(LightTree, ZeroPmfLightsContributeNothing) {
    const auto lights = mixed_lights(400, 8, false);
    const LightTree tree(lights, 20.f);
    int zero = 0, positive = 0;
    for (const LightSampleContext& ctx : receivers(60, 9)) {
        if (length_sq(ctx.n) == 0.f) continue;
        for (uint32_t i = 0; i < lights.size(); ++i) {
            const bool zero_pmf = tree.pmf(ctx, i) == 0.f;
            if (!zero_pmf) {
                ++positive;
                continue;
            }
            ++zero;
            Rng rng(10, i, uint64_t(zero));
            for (int k = 0; k < 256; ++k) {
                const std::optional<LightSample> sampled = sample_light(lights[i], ctx, rng.uniform2());
                if (!sampled) continue;
                const LightSample& ls = *sampled;
                const bool reaches = !is_black(ls.radiance) && dot(ls.wi, ctx.n) > 0.f;
                ASSERT_FALSE(reaches) << "light " << i << " type " << int(lights[i].type) << " has pmf 0 but reaches";
            }
        }
    }
    // The test means something only if the tree culls a fair share of the lights.
    EXPECT_GT(zero, 2000);
    EXPECT_GT(positive, 2000);
}

TEST(LightTree, BackFacingOneSidedAndDarkLights) {
    std::vector<LightDesc> lights(3);
    lights[0].type = LightType::Rect;  // faces up, receiver above: lit
    lights[0].position = Vec3(0.f, 0.f, 0.f);
    lights[0].direction = Vec3(0.f, 0.f, 1.f);
    lights[0].axis_u = Vec3(0.5f, 0.f, 0.f);
    lights[0].axis_v = Vec3(0.f, 0.5f, 0.f);
    lights[0].emission = Vec3(1.f);
    lights[1] = lights[0];  // faces down: back side towards the receiver
    lights[1].position = Vec3(3.f, 0.f, 0.f);
    lights[1].direction = Vec3(0.f, 0.f, -1.f);
    lights[2] = lights[0];  // no emission: disabled
    lights[2].emission = Vec3(0.f);
    EXPECT_TRUE(finalize_light(lights[0]));
    EXPECT_TRUE(finalize_light(lights[1]));
    EXPECT_FALSE(finalize_light(lights[2]));
    const LightTree tree(lights, 5.f);
    EXPECT_EQ(tree.num_local(), 2u);
    const LightSampleContext ctx{Vec3(1.5f, 0.f, 2.f), Vec3(0.f, 0.f, -1.f)};
    EXPECT_FLOAT_EQ(tree.pmf(ctx, 0), 1.f);
    EXPECT_EQ(tree.pmf(ctx, 1), 0.f);
    EXPECT_EQ(tree.pmf(ctx, 2), 0.f);
    // Below both lights with the normal up: the first is seen from behind, the second from the front.
    const LightSampleContext below{Vec3(1.5f, 0.f, -2.f), Vec3(0.f, 0.f, 1.f)};
    EXPECT_EQ(tree.pmf(below, 0), 0.f);
    EXPECT_FLOAT_EQ(tree.pmf(below, 1), 1.f);
    // Receiver facing away from both: nothing to sample.
    const LightSampleContext away{Vec3(1.5f, 0.f, 2.f), Vec3(0.f, 0.f, 1.f)};
    EXPECT_LT(tree.sample(away, 0.3).light, 0);
}

TEST(LightTree, NearDimLightBeatsFarBrightOnes) {
    // The room case in miniature: 1000 lights of 10 W/sr at 20-30 m, one of 1 W/sr at 1 m.
    std::vector<LightDesc> lights;
    Rng rng(11, 0, 0);
    for (int i = 0; i < 1000; ++i) {
        LightDesc l;
        l.type = LightType::Point;
        const Vec3 d = random_dir(rng);
        l.position = d * (20.f + 10.f * rng.uniform());
        l.emission = Vec3(10.f);
        EXPECT_TRUE(finalize_light(l));
        lights.push_back(l);
    }
    LightDesc dim;
    dim.type = LightType::Point;
    dim.position = Vec3(0.f, 0.f, 1.f);
    dim.emission = Vec3(1.f);
    EXPECT_TRUE(finalize_light(dim));
    lights.push_back(dim);
    const LightTree tree(lights, 30.f);
    const LightSampleContext ctx{Vec3(0.f), Vec3(0.f, 0.f, 1.f)};
    // Power selection gives it 1e-4; its share of the unoccluded irradiance is ~0.2. The clusters
    // around it hold far lights down to the last levels, so the tree cannot see all of that.
    const float power_pmf = 1.f / 10001.f;
    EXPECT_GT(tree.pmf(ctx, 1000), 30.f * power_pmf);
}

TEST(LightTree, MergedConeContainsBoth) {
    Rng rng(12, 0, 0);
    for (int k = 0; k < 20000; ++k) {
        OrientationCone a{random_dir(rng), k_pi * rng.uniform() * rng.uniform(), 0.5f * k_pi * rng.uniform()};
        OrientationCone b{random_dir(rng), k_pi * rng.uniform() * rng.uniform(), 0.5f * k_pi * rng.uniform()};
        if (k % 4 == 0) b.axis = a.axis;
        if (k % 3 == 0) b.theta_o = 0.f;  // the fast containment path
        a.cos_o = std::cos(a.theta_o);
        b.cos_o = std::cos(b.theta_o);
        const OrientationCone m = merge_cones(a, b);
        for (const OrientationCone* c : {&a, &b}) {
            if (m.theta_o >= k_pi) continue;
            const float ang = angle_between(m.axis, c->axis);
            EXPECT_LE(ang + c->theta_o, m.theta_o + 2e-5f) << k;
            EXPECT_GE(m.theta_e, c->theta_e);
        }
    }
}

TEST(LightTree, DegenerateInput) {
    // Coincident lights, one light, no lights: builds, pmf consistent.
    std::vector<LightDesc> same(50);
    for (auto& l : same) {
        l.type = LightType::Point;
        l.position = Vec3(1.f, 2.f, 3.f);
        l.emission = Vec3(1.f);
        EXPECT_TRUE(finalize_light(l));
    }
    const LightTree t(same, 1.f);
    const LightSampleContext ctx{Vec3(0.f), Vec3(0.f)};
    double sum = 0.0;
    for (uint32_t i = 0; i < same.size(); ++i) sum += t.pmf(ctx, i);
    EXPECT_NEAR(sum, 1.0, 1e-6);
    // Receiver exactly at the lights' position (zero distance).
    const LightSampleContext at{Vec3(1.f, 2.f, 3.f), Vec3(0.f, 0.f, 1.f)};
    const LightTree::Selection s = t.sample(at, 0.7);
    ASSERT_GE(s.light, 0);
    EXPECT_EQ(s.pmf, t.pmf(at, uint32_t(s.light)));
    EXPECT_TRUE(std::isfinite(s.pmf) && s.pmf > 0.f);

    const LightTree one(std::vector<LightDesc>(same.begin(), same.begin() + 1), 1.f);
    EXPECT_EQ(one.pmf(ctx, 0), 1.f);
    const LightTree none(std::vector<LightDesc>{}, 1.f);
    EXPECT_TRUE(none.empty());
    EXPECT_LT(none.sample(ctx, 0.5).light, 0);
    EXPECT_EQ(none.pmf(ctx, 0), 0.f);
}

TEST(LightTree, NeitherInfiniteNorLocalLightsAreStarved) {
    // A huge scene radius (one far-away triangle) makes the world's estimated power swamp a lamp,
    // and a dim world next to a bright lamp the other way round: each side keeps 5 %.
    std::vector<LightDesc> lights(2);
    lights[0].type = LightType::Point;
    lights[0].position = Vec3(0.f, 0.f, 2.f);
    lights[0].emission = Vec3(100.f);
    lights[1].type = LightType::World;
    lights[1].emission = Vec3(0.05f);
    for (auto& l : lights) ASSERT_TRUE(finalize_light(l));
    const LightSampleContext ctx{Vec3(0.f), Vec3(0.f, 0.f, 1.f)};
    const LightTree far(lights, 1e6f);
    EXPECT_NEAR(far.infinite_share(), 0.95f, 1e-6f);
    EXPECT_NEAR(far.pmf(ctx, 0), 0.05f, 1e-6f);
    lights[1].emission = Vec3(1e-9f);
    ASSERT_TRUE(finalize_light(lights[1]));
    const LightTree dim(lights, 1.f);
    EXPECT_NEAR(dim.infinite_share(), 0.05f, 1e-6f);
    EXPECT_NEAR(dim.pmf(ctx, 1), 0.05f, 1e-6f);
    EXPECT_NEAR(dim.pmf(ctx, 0) + dim.pmf(ctx, 1), 1.f, 1e-6f);
}

// Build time at 10k / 100k / 1M emitters (not asserted; run with
// --gtest_also_run_disabled_tests --gtest_filter=*BuildTime*).
TEST(LightTree, DISABLED_BuildTime) {
    for (uint32_t n : {10000u, 100000u, 1000000u}) {
        const auto lights = mixed_lights(n, 13, false);
        const LightTree t(lights, 20.f);
        const auto ctxs = receivers(1000, 14);
        const auto t0 = std::chrono::steady_clock::now();
        Rng rng(15, 0, 0);
        double acc = 0.0;
        for (int k = 0; k < 100; ++k)
            for (const auto& c : ctxs) acc += t.sample(c, u48(rng)).pmf;
        const double us =
            std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count() / 1e5;
        std::printf("lights %u: build %.1f ms, %u nodes, depth %u, sample %.2f us (%g)\n", n, t.build_ms(),
                    t.num_nodes(), t.depth(), us, acc);
    }
}

}  // namespace
}  // namespace restir

namespace restir {
namespace {
// Diagnostic (not asserted): pmf of the nearest light in a 10k-light ground scene.
TEST(LightTree, DISABLED_GroundDiagnostic) {
    Rng rng(5, 0, 0);
    std::vector<LightDesc> lights;
    for (int i = 0; i < 10000; ++i) {
        LightDesc l;
        l.type = LightType::Point;
        l.position = Vec3(200.f * rng.uniform() - 100.f, 200.f * rng.uniform() - 100.f, 0.3f + 2.7f * rng.uniform());
        l.emission = Vec3(std::pow(10.f, 2.f * rng.uniform()));
        l.radius = 0.05f;
        finalize_light(l);
        lights.push_back(l);
    }
    const LightTree t(lights, 140.f);
    for (int k = 0; k < 5; ++k) {
        const LightSampleContext ctx{Vec3(10.f * k, 3.f * k, 0.f), Vec3(0, 0, 1)};
        double best = 0, share_best = 0, tot = 0;
        std::vector<double> e(lights.size());
        for (size_t i = 0; i < lights.size(); ++i) {
            const Vec3 d = lights[i].position - ctx.p;
            e[i] = luminance(lights[i].emission) * d.z / std::pow(length(d), 3.f);
            tot += e[i];
        }
        size_t arg = 0;
        for (size_t i = 0; i < lights.size(); ++i)
            if (e[i] > best) {
                best = e[i];
                arg = i;
            }
        share_best = best / tot;
        double kl = 0;  // second moment of the selection estimator over its mean^2 (1 = perfect)
        for (size_t i = 0; i < lights.size(); ++i) {
            const double p = t.pmf(ctx, uint32_t(i));
            if (e[i] > 0) kl += (e[i] / tot) * (e[i] / tot) / std::max(p, 1e-30);
        }
        std::printf("receiver %d: nearest light's irradiance share %.3f, its pmf %.5f; E[(f/p)^2]/F^2 = %.3g\n", k,
                    share_best, t.pmf(ctx, uint32_t(arg)), kl);
    }
}
}  // namespace
}  // namespace restir
