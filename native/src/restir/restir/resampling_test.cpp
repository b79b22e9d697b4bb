// Tests of restir/resampling.h against a mock bridge: tabulated targets and visibility over one
// or two lights whose samples are uv in [0, 1]^2, no scene, no rays. They check the bookkeeping
// (empty reservoirs, a light that is gone, M caps, the rays each bias correction traces, the
// shading pass's discard and visibility reuse) and, by Monte Carlo over many independent
// reservoirs, the estimate each scheme produces: E[g(Y) W] = the integral of g over the union of
// the domains' supports for the unbiased schemes, and a measured shortfall for Basic where a
// domain is shadowed. The boiling filter is tested in reuse_test.cpp.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "restir/restir/resampling.h"

namespace restir {
namespace {

// One surface's view of the lights: target(light, uv) = scale[light] * (1 + slope[light] * uv.x),
// visible where uv.x < cut[light].
struct MockSurface {
    double scale[2] = {1.0, 1.0};
    double slope[2] = {0.0, 0.0};
    double cut[2] = {2.0, 2.0};  // > 1: visible everywhere

    double target(uint32_t light, Vec2 uv) const { return scale[light] * (1.0 + slope[light] * double(uv.x)); }
    bool visible(uint32_t light, Vec2 uv) const { return double(uv.x) < cut[light]; }
};

struct MockBridge {
    using Surface = MockSurface;
    std::vector<MockSurface> neighbours;         // by handle, this frame
    std::vector<MockSurface> previous_surfaces;  // by handle, previous frame
    std::vector<int64_t> prev_index = {0, 1};    // current light -> previous frame's index
    mutable uint64_t rays = 0;
    mutable uint64_t target_calls = 0;

    float target_pdf(const Surface& s, uint32_t light, Vec2 uv) const {
        ++target_calls;
        return light < 2 ? float(s.target(light, uv)) : 0.f;
    }
    float visible_target_pdf(const Surface& s, uint32_t light, Vec2 uv) const {
        const float t = target_pdf(s, light, uv);
        if (!(t > 0.f)) return 0.f;
        ++rays;
        return s.visible(light, uv) ? t : 0.f;
    }
    Surface neighbour(uint64_t h) const { return neighbours.at(h); }
    Surface previous(uint64_t h) const { return previous_surfaces.at(h); }
    int64_t previous_light(uint32_t light) const { return light < prev_index.size() ? prev_index[light] : -1; }
};

// A one-candidate RIS reservoir of light 0 at surface s, its uv uniform over [0, x_max) x [0, 1)
// (the domain's own sampling, e.g. a previous frame that kept only visible samples): W = 1 / pdf.
Reservoir draw(const MockSurface& s, Rng& rng, float m, double x_max = 1.0) {
    Reservoir r;
    r.light = 0;
    r.uv = Vec2{float(rng.uniform() * x_max), rng.uniform()};
    r.target_pdf = float(s.target(0, r.uv));
    r.ucw = float(x_max);  // 1 / pdf of the uniform draw; a single candidate's RIS weight
    r.m = m;
    return r;
}

struct Estimate {
    double mean = 0.0, se = 0.0;
};

// Mean and standard error of g(Y) W over n trials of `trial` (which returns the output reservoir).
template <class Trial, class G>
Estimate estimate(uint32_t n, Trial trial, G g) {
    double s = 0.0, s2 = 0.0;
    for (uint32_t i = 0; i < n; ++i) {
        Rng rng(12345, i, 7);
        const Reservoir r = trial(rng);
        const double v = r.light == k_invalid_light ? 0.0 : g(r) * double(r.ucw);
        s += v;
        s2 += v * v;
    }
    Estimate e;
    e.mean = s / n;
    e.se = std::sqrt(std::max(0.0, s2 / n - e.mean * e.mean) / n);
    return e;
}

// ---- history_m ----------------------------------------------------------------------------------

TEST(HistoryM, CapsAtTheLimitAndKeepsTheFloorUnderChangedLights) {
    EXPECT_FLOAT_EQ(history_m(100.f, 20.f, 1.f, 1.0, 0.f), 20.f);  // RTXDI's cap
    EXPECT_FLOAT_EQ(history_m(5.f, 20.f, 1.f, 1.0, 0.f), 5.f);     // under the cap: as stored
    EXPECT_FLOAT_EQ(history_m(100.f, 20.f, 1.f, 0.25, 0.f), 5.f);  // cap, then the confidence
    EXPECT_FLOAT_EQ(history_m(100.f, 20.f, 2.f, 0.0, 4.f), 8.f);   // floor = length x M_current
    EXPECT_FLOAT_EQ(history_m(6.f, 20.f, 2.f, 0.0, 4.f), 6.f);     // the floor never raises M
    EXPECT_FLOAT_EQ(history_m(100.f, 20.f, 0.f, 0.0, 4.f), 4.f);   // M_current < 1 counts as 1
}

// ---- Temporal -----------------------------------------------------------------------------------

TEST(TemporalResample, EmptyReservoirsGiveAnEmptyReservoirWithTheirM) {
    const MockBridge bridge;
    const MockSurface s;
    Reservoir cur, prev;
    cur.m = 1.f;
    prev.m = 7.f;
    for (BiasCorrection bc : {BiasCorrection::Off, BiasCorrection::Basic, BiasCorrection::RayTraced}) {
        Rng rng(1, 2, 3);
        const Reservoir out = temporal_resample(bridge, s, cur, s, prev, -1, bc, rng);
        EXPECT_EQ(out.light, k_invalid_light);
        EXPECT_EQ(out.ucw, 0.f);
        EXPECT_FLOAT_EQ(out.m, 8.f) << int(bc);  // the candidates still count
    }
    EXPECT_EQ(bridge.rays, 0u);
}

TEST(TemporalResample, OutputMIsCappedAtTheSdkLimit) {
    const MockBridge bridge;
    const MockSurface s;
    Rng rng(4, 5, 6);
    const Reservoir cur = draw(s, rng, 1.f);
    Reservoir prev = draw(s, rng, k_max_m);
    const Reservoir out = temporal_resample(bridge, s, cur, s, prev, 0, BiasCorrection::Basic, rng);
    EXPECT_FLOAT_EQ(out.m, k_max_m);
    EXPECT_TRUE(out.valid());
}

// One light, the same target at both surfaces and exact reservoirs: whichever sample is kept, W
// is the one-candidate weight (1 / pdf) scaled by the RIS of two equal-target candidates.
TEST(TemporalResample, SingleLightWithEqualTargetsKeepsAnExactWeight) {
    const MockBridge bridge;
    const MockSurface s;  // target 1 everywhere
    for (BiasCorrection bc : {BiasCorrection::Off, BiasCorrection::Basic, BiasCorrection::RayTraced}) {
        for (uint32_t i = 0; i < 64; ++i) {
            Rng rng(9, i, 1);
            const Reservoir cur = draw(s, rng, 1.f), prev = draw(s, rng, 3.f);
            const Reservoir out = temporal_resample(bridge, s, cur, s, prev, 0, bc, rng);
            ASSERT_TRUE(out.valid());
            EXPECT_NEAR(out.ucw, 1.f, 1e-6f) << int(bc);
            EXPECT_FLOAT_EQ(out.m, 4.f);
        }
    }
}

// A light new this frame (no previous index) or gone (history light invalid): the other
// domain cannot produce the sample, so the present sample takes the whole weight.
TEST(TemporalResample, ALightTheOtherFrameLacksGetsTheWholeWeight) {
    MockBridge bridge;
    bridge.prev_index = {-1, -1};  // every current light is new
    MockSurface s;
    s.slope[0] = 1.0;
    Rng rng(2, 2, 2);
    const Reservoir cur = draw(s, rng, 1.f);
    Reservoir gone;  // the history's light was deleted: invalid, M kept
    gone.m = 5.f;
    const Reservoir out = temporal_resample(bridge, s, cur, s, gone, 0, BiasCorrection::RayTraced, rng);
    ASSERT_TRUE(out.valid());
    EXPECT_EQ(out.uv.x, cur.uv.x);
    EXPECT_NEAR(out.ucw, cur.ucw, 1e-6f);  // m_c = 1: W unchanged
    EXPECT_FLOAT_EQ(out.m, 6.f);
    EXPECT_EQ(bridge.rays, 0u);  // no previous-domain target to trace for
}

// The previous surface is shadowed for uv.x >= 0.5, and its reservoirs only hold samples from the
// lit half (W = 0.5). Ray traced bias correction is unbiased: E[p_c(Y) W] = integral of p_c over
// [0,1]^2 = 1.5 (p_c = 1 + x). Basic assumes the previous domain produces the shadowed half too
// and loses part of it; Off (1/M) weighs the previous domain's half integral by its M.
TEST(TemporalResample, RayTracedIsUnbiasedWhereThePreviousSurfaceIsShadowed) {
    MockBridge bridge;
    MockSurface cur_s, prev_s;
    cur_s.slope[0] = 1.0;
    prev_s.slope[0] = -0.5;
    prev_s.cut[0] = 0.5;
    const uint32_t n = 200000;
    auto trial = [&](BiasCorrection bc) {
        return [&, bc](Rng& rng) {
            const Reservoir cur = draw(cur_s, rng, 1.f);
            const Reservoir prev = draw(prev_s, rng, 4.f, 0.5);
            return temporal_resample(bridge, cur_s, cur, prev_s, prev, 0, bc, rng);
        };
    };
    auto g = [&](const Reservoir& r) { return cur_s.target(0, r.uv); };
    const Estimate rt = estimate(n, trial(BiasCorrection::RayTraced), g);
    EXPECT_NEAR(rt.mean, 1.5, 5.0 * rt.se) << "se " << rt.se;
    EXPECT_LT(rt.se, 0.005);
    const Estimate basic = estimate(n, trial(BiasCorrection::Basic), g);
    EXPECT_LT(basic.mean, 1.5 - 20.0 * basic.se) << "Basic should lose the shadowed half's share";
    // 1/M: E = (M_c x 1.5 + M_p x 0.625) / (M_c + M_p) = 0.8.
    const Estimate off = estimate(n, trial(BiasCorrection::Off), g);
    EXPECT_NEAR(off.mean, 0.8, 5.0 * off.se);
    // Ray traced traces one ray per previous-domain target: two per trial here (the history's
    // sample and the current one, both of light 0).
    bridge.rays = 0;
    (void)estimate(100, trial(BiasCorrection::RayTraced), g);
    EXPECT_EQ(bridge.rays, 200u);
    bridge.rays = 0;
    (void)estimate(100, trial(BiasCorrection::Basic), g);
    EXPECT_EQ(bridge.rays, 0u);
}

// ---- Spatial ------------------------------------------------------------------------------------

TEST(SpatialResample, NoNeighboursLeavesTheCentre) {
    const MockBridge bridge;
    MockSurface s;
    s.slope[0] = 1.0;
    for (BiasCorrection bc :
         {BiasCorrection::Off, BiasCorrection::Basic, BiasCorrection::Pairwise, BiasCorrection::RayTraced}) {
        Rng rng(3, 3, 3);
        const Reservoir c = draw(s, rng, 2.f);
        const SpatialOutcome o = spatial_resample(bridge, s, c, nullptr, 0, 1, bc, rng);
        EXPECT_EQ(o.neighbours, 0u);
        ASSERT_TRUE(o.r.valid()) << int(bc);
        EXPECT_EQ(o.r.uv.x, c.uv.x);
        EXPECT_NEAR(o.r.ucw, c.ucw, 1e-6f) << int(bc);
        EXPECT_FLOAT_EQ(o.r.m, 2.f);
        Reservoir empty;
        empty.m = 1.f;
        const SpatialOutcome e = spatial_resample(bridge, s, empty, nullptr, 0, 1, bc, rng);
        EXPECT_FALSE(e.r.valid());
        EXPECT_FLOAT_EQ(e.r.m, 1.f);
    }
}

TEST(SpatialResample, EmptyNeighboursAddTheirMOnly) {
    MockBridge bridge;
    bridge.neighbours.resize(2);
    MockSurface s;
    Rng rng(5, 5, 5);
    const Reservoir c = draw(s, rng, 1.f);
    SpatialCandidate cand[2];
    for (uint64_t k = 0; k < 2; ++k) {
        cand[k].handle = k;
        cand[k].r.m = 3.f;  // no sample
    }
    for (BiasCorrection bc : {BiasCorrection::Off, BiasCorrection::Basic, BiasCorrection::RayTraced}) {
        const SpatialOutcome o = spatial_resample(bridge, s, c, cand, 2, 2, bc, rng);
        ASSERT_TRUE(o.r.valid());
        EXPECT_EQ(o.r.uv.x, c.uv.x);
        EXPECT_FLOAT_EQ(o.r.m, 7.f);
    }
}

TEST(SpatialResample, PairwiseCapsM) {
    MockBridge bridge;
    bridge.neighbours.resize(1);
    const MockSurface s;
    Rng rng(6, 6, 6);
    const Reservoir c = draw(s, rng, k_max_m);
    SpatialCandidate cand{0, draw(s, rng, k_max_m)};
    const SpatialOutcome o = spatial_resample(bridge, s, c, &cand, 1, 1, BiasCorrection::Pairwise, rng);
    EXPECT_FLOAT_EQ(o.r.m, k_max_m);
    EXPECT_TRUE(o.r.valid());
}

// A centre and `k` neighbours with different targets; neighbour j is shadowed for uv.x >= cut_j
// and holds samples of its lit part only. The unbiased schemes must integrate p_c over the
// union of the supports (all of [0,1]^2, since the centre covers it): 1.5.
struct SpatialSetup {
    MockBridge bridge;
    MockSurface centre;
    std::vector<double> cuts;
    SpatialSetup(uint32_t k, bool shadowed) {
        centre.slope[0] = 1.0;
        for (uint32_t j = 0; j < k; ++j) {
            MockSurface s;
            s.scale[0] = 0.5 + 0.4 * j;
            s.slope[0] = j % 2 ? -0.7 : 2.0;
            s.cut[0] = shadowed ? 0.3 + 0.15 * j : 2.0;
            bridge.neighbours.push_back(s);
            cuts.push_back(std::min(1.0, s.cut[0]));
        }
    }
    Reservoir trial(Rng& rng, BiasCorrection bc) const {
        const uint32_t k = uint32_t(cuts.size());
        const Reservoir c = draw(centre, rng, 1.f);
        SpatialCandidate cand[8];
        for (uint32_t j = 0; j < k; ++j)
            cand[j] = SpatialCandidate{j, draw(bridge.neighbours[j], rng, 1.f + j, cuts[j])};
        return spatial_resample(bridge, centre, c, cand, k, k, bc, rng).r;
    }
};

TEST(SpatialResample, RayTracedIsUnbiasedWithShadowedNeighbours) {
    const uint32_t n = 200000;
    // 2 neighbours: the generalized balance heuristic per candidate; 5: MIS after selection.
    for (uint32_t k : {2u, 5u}) {
        const SpatialSetup setup(k, true);
        auto g = [&](const Reservoir& r) { return setup.centre.target(0, r.uv); };
        const Estimate rt = estimate(n, [&](Rng& rng) { return setup.trial(rng, BiasCorrection::RayTraced); }, g);
        EXPECT_NEAR(rt.mean, 1.5, 5.0 * rt.se) << k << " neighbours, se " << rt.se;
        EXPECT_LT(rt.se, 0.006);
        const Estimate basic = estimate(n, [&](Rng& rng) { return setup.trial(rng, BiasCorrection::Basic); }, g);
        EXPECT_LT(basic.mean, 1.5 - 10.0 * basic.se) << k << " neighbours";
    }
}

TEST(SpatialResample, BasicAndPairwiseAreUnbiasedWithoutShadows) {
    const uint32_t n = 200000;
    for (uint32_t k : {1u, 3u, 5u}) {
        const SpatialSetup setup(k, false);
        auto g = [&](const Reservoir& r) { return setup.centre.target(0, r.uv); };
        for (BiasCorrection bc : {BiasCorrection::Basic, BiasCorrection::Pairwise, BiasCorrection::RayTraced}) {
            const Estimate e = estimate(n, [&](Rng& rng) { return setup.trial(rng, bc); }, g);
            EXPECT_NEAR(e.mean, 1.5, 5.0 * e.se) << k << " neighbours, scheme " << int(bc) << ", se " << e.se;
        }
        // With g = p_c and every domain covering the whole support, 1/M is unbiased too
        // (E = sum_i M_i / M x the integral): its bias needs a domain that misses part of it.
        const Estimate off = estimate(n, [&](Rng& rng) { return setup.trial(rng, BiasCorrection::Off); }, g);
        EXPECT_NEAR(off.mean, 1.5, 5.0 * off.se) << k;
    }
}

// ---- Fused spatiotemporal ----------------------------------------------------------------------

TEST(SpatiotemporalResample, RayTracedIsUnbiasedWithShadowedPreviousSurfaces) {
    MockBridge bridge;
    MockSurface cur_s;
    cur_s.slope[0] = 1.0;
    for (uint32_t j = 0; j < 3; ++j) {
        MockSurface s;
        s.slope[0] = 0.5 * j - 0.5;
        s.cut[0] = 0.4 + 0.2 * j;
        bridge.previous_surfaces.push_back(s);
    }
    auto trial = [&](BiasCorrection bc) {
        return [&, bc](Rng& rng) {
            const Reservoir cur = draw(cur_s, rng, 1.f);
            SpatialCandidate cand[3];
            for (uint32_t j = 0; j < 3; ++j)
                cand[j] = SpatialCandidate{
                    j, draw(bridge.previous_surfaces[j], rng, 2.f, bridge.previous_surfaces[j].cut[0])};
            return spatiotemporal_resample(bridge, cur_s, cur, cand, 3, bc, rng);
        };
    };
    auto g = [&](const Reservoir& r) { return cur_s.target(0, r.uv); };
    const Estimate rt = estimate(200000, trial(BiasCorrection::RayTraced), g);
    EXPECT_NEAR(rt.mean, 1.5, 5.0 * rt.se) << "se " << rt.se;
    const Estimate basic = estimate(200000, trial(BiasCorrection::Basic), g);
    EXPECT_LT(basic.mean, 1.5 - 10.0 * basic.se);
    const Estimate off = estimate(200000, trial(BiasCorrection::Off), g);
    EXPECT_LT(off.mean, 1.5 - 10.0 * off.se);
}

// ---- Shading ------------------------------------------------------------------------------------

TEST(Shading, VisibilityReuseNeedsAYoungNearbySample) {
    ShadingParams sh;
    sh.reuse_final_visibility = true;
    sh.final_visibility_max_age = 4;
    sh.final_visibility_max_distance = 16.f;
    Reservoir r;
    r.light = 0;
    r.ucw = 1.f;
    r.age = 2;
    r.dist_x = 3;
    r.dist_y = 4;
    r.visible = 1;
    EXPECT_EQ(final_visibility(r, true, sh), FinalVisibility::ReuseVisible);
    r.visible = 0;
    EXPECT_EQ(final_visibility(r, true, sh), FinalVisibility::ReuseOccluded);
    r.age = 0;  // traced this frame's pixel, never reused at age 0 (a fresh sample has no stored ray)
    EXPECT_EQ(final_visibility(r, true, sh), FinalVisibility::Trace);
    r.age = 5;  // too old
    EXPECT_EQ(final_visibility(r, true, sh), FinalVisibility::Trace);
    r.age = 4;
    r.dist_x = 16;  // too far: 16.5 px
    EXPECT_EQ(final_visibility(r, true, sh), FinalVisibility::Trace);
    r.dist_x = 3;
    EXPECT_EQ(final_visibility(r, false, sh), FinalVisibility::Unshadowed);  // light casts no shadow
    sh.reuse_final_visibility = false;
    EXPECT_EQ(final_visibility(r, true, sh), FinalVisibility::Trace);
    sh.enable_final_visibility = false;
    EXPECT_EQ(final_visibility(r, true, sh), FinalVisibility::Unshadowed);
}

TEST(Shading, DiscardDropsTheSampleAndKeepsM) {
    ShadingParams sh;
    Reservoir r;
    r.light = 1;
    r.ucw = 2.f;
    r.target_pdf = 3.f;
    r.m = 9.f;
    r.age = 3;
    r.dist_x = 5;
    store_visibility(r, true);
    EXPECT_EQ(r.visible, 0);
    EXPECT_EQ(r.age, 0);
    EXPECT_EQ(r.dist_x, 0);
    sh.discard_invisible_samples = true;
    const Reservoir d = after_occlusion(r, sh);
    EXPECT_EQ(d.light, k_invalid_light);
    EXPECT_EQ(d.ucw, 0.f);
    EXPECT_EQ(d.target_pdf, 0.f);
    EXPECT_FLOAT_EQ(d.m, 9.f);    // M kept for the next frame's resampling (RTXDI)
    sh.decoupled_shading = true;  // the visibility shades the image only
    EXPECT_EQ(after_occlusion(r, sh).light, 1u);
    sh.decoupled_shading = false;
    sh.discard_invisible_samples = false;
    const Reservoir k = after_occlusion(r, sh);
    EXPECT_EQ(k.light, 1u);
    EXPECT_EQ(k.ucw, 2.f);
}

}  // namespace
}  // namespace restir
