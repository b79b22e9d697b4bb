// Tests of restir/reservoir.h: streaming weighted reservoir sampling (selection frequencies as in
// pbrt-v4's WeightedReservoir tests), combination of reservoirs, finalisation, the numerical
// guards (NaN/Inf/negative weights, zero denominators, M clamp) and the double-precision weight sum.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include "restir/core/rng.h"
#include "restir/restir/reservoir.h"

#include "restir/core/chi2_test.h"

namespace restir {
namespace {

constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
constexpr float kInf = std::numeric_limits<float>::infinity();

uint64_t bits(double d) {
    uint64_t b;
    std::memcpy(&b, &d, sizeof b);
    return b;
}

// Streams `w` (light i = index) with fresh uniforms; returns the selected index.
uint32_t stream_all(const std::vector<double>& w, Rng& rng, ReservoirBuilder* out = nullptr) {
    ReservoirBuilder b;
    for (uint32_t i = 0; i < w.size(); ++i) b.stream(i, {0.f, 0.f}, 1.f, w[i], rng.uniform());
    if (out) *out = b;
    return b.r.light;
}

// Selection frequencies vs w_i / sum(w): within +-2 % (relative) at 1e6 trials and a chi-square
// goodness-of-fit test. pbrt-v4 WeightedReservoir.Basic.
TEST(Reservoir, StreamingSelectsProportionallyToWeight) {
    const std::vector<double> w = {1.0, 2.0, 3.0, 4.0, 10.0, 0.5, 7.0, 2.5};
    double total = 0.0;
    for (double x : w) total += x;
    const int trials = 1000000;
    std::vector<double> count(w.size(), 0.0);
    Rng rng(11, 0, 0);
    for (int t = 0; t < trials; ++t) {
        const uint32_t s = stream_all(w, rng);
        ASSERT_LT(s, w.size());
        count[s] += 1.0;
    }
    std::vector<double> expected(w.size());
    for (size_t i = 0; i < w.size(); ++i) {
        expected[i] = trials * w[i] / total;
        EXPECT_NEAR(count[i] / expected[i], 1.0, 0.02) << "candidate " << i;
    }
    const test::Chi2Outcome c = test::chi2_gof(count, expected);
    EXPECT_TRUE(c.pass) << c.message;
}

// After streaming, M counts every candidate and the weight sum is their sum.
TEST(Reservoir, StreamingCountsAndSums) {
    ReservoirBuilder b;
    b.stream(3, {0.25f, 0.75f}, 2.f, 2.0, 0.1f);  // first candidate: always selected (u * w < w)
    EXPECT_EQ(b.r.light, 3u);
    EXPECT_EQ(b.r.uv.x, 0.25f);
    EXPECT_EQ(b.r.uv.y, 0.75f);
    EXPECT_EQ(b.r.target_pdf, 2.f);
    b.stream(4, {0.5f, 0.5f}, 1.f, 6.0, 0.99f);  // 0.99 * 8 = 7.92 >= 6: not selected
    EXPECT_EQ(b.r.light, 3u);
    b.stream(5, {0.5f, 0.5f}, 1.f, 4.0, 0.3f);  // 0.3 * 12 = 3.6 < 4: selected
    EXPECT_EQ(b.r.light, 5u);
    EXPECT_EQ(b.r.m, 3.f);
    EXPECT_EQ(b.weight_sum, 12.0);
}

// Combining two reservoirs: the first one with u = 0.5 (as in the SDK), the second selected with
// probability w_B / (w_A + w_B), w = p_here * W * M. pbrt-v4 WeightedReservoir.MergeReservoirs.
TEST(Reservoir, CombineSelectsProportionally) {
    Reservoir a, bres;
    a.light = 1;
    a.ucw = 2.f;
    a.m = 3.f;  // w_A = 0.5 * 2 * 3 = 3
    bres.light = 2;
    bres.ucw = 0.5f;
    bres.m = 4.f;  // w_B = 2 * 0.5 * 4 = 4
    const int trials = 1000000;
    int chose_b = 0;
    Rng rng(12, 0, 0);
    for (int t = 0; t < trials; ++t) {
        ReservoirBuilder b;
        EXPECT_TRUE(b.combine(a, 0.5f, 0.5f));
        const bool sel = b.combine(bres, 2.f, rng.uniform());
        chose_b += sel;
        ASSERT_EQ(b.r.light, sel ? 2u : 1u);
        ASSERT_EQ(b.r.m, 7.f);
        ASSERT_EQ(b.weight_sum, 7.0);
        ASSERT_EQ(b.r.target_pdf, sel ? 2.f : 0.5f);  // p-hat at the combining surface
    }
    EXPECT_NEAR(double(chose_b) / trials / (4.0 / 7.0), 1.0, 0.02);
}

// Streaming two halves into two reservoirs, finalising each with 1/M, and merging them gives the
// same selection distribution as streaming everything into one (W * p * M == weight sum).
TEST(Reservoir, MergedStreamsMatchOneStream) {
    const std::vector<double> w = {1.0, 5.0, 2.0, 8.0, 3.0, 1.0};
    const double total = 20.0;
    const int trials = 1000000;
    std::vector<double> count(w.size(), 0.0);
    Rng rng(13, 0, 0);
    for (int t = 0; t < trials; ++t) {
        ReservoirBuilder h1, h2;
        for (uint32_t i = 0; i < 3; ++i) h1.stream(i, {0, 0}, float(w[i]), w[i], rng.uniform());
        for (uint32_t i = 3; i < 6; ++i) h2.stream(i, {0, 0}, float(w[i]), w[i], rng.uniform());
        const Reservoir r1 = h1.finalize(1.0, h1.r.m), r2 = h2.finalize(1.0, h2.r.m);
        ReservoirBuilder m;
        m.combine(r1, r1.target_pdf, 0.5f);
        m.combine(r2, r2.target_pdf, rng.uniform());
        ASSERT_LT(m.r.light, 6u);
        ASSERT_NEAR(m.weight_sum, total, 1e-4);
        count[m.r.light] += 1.0;
        // The merged reservoir's W is the plain RIS weight of the full stream: sum / (p * M).
        const Reservoir f = m.finalize(1.0, m.r.m);
        ASSERT_NEAR(f.ucw, total / (w[f.light] * 6.0), 1e-5 * f.ucw);
    }
    std::vector<double> expected(w.size());
    for (size_t i = 0; i < w.size(); ++i) {
        expected[i] = trials * w[i] / total;
        EXPECT_NEAR(count[i] / expected[i], 1.0, 0.02) << "candidate " << i;
    }
    const test::Chi2Outcome c = test::chi2_gof(count, expected);
    EXPECT_TRUE(c.pass) << c.message;
}

// combine() copies the selected reservoir's payload and keeps M summed; invalid inputs add M only.
TEST(Reservoir, CombineCopiesPayloadAndSumsM) {
    Reservoir in;
    in.light = 9;
    in.uv = {0.125f, 0.5f};
    in.ucw = 1.f;
    in.target_pdf = 7.f;
    in.m = 5.f;
    in.age = 3;
    in.visible = 0;
    in.dist_x = -4;
    in.dist_y = 6;
    ReservoirBuilder b;
    Reservoir invalid;  // light = invalid, ucw = 0
    invalid.m = 2.f;
    EXPECT_FALSE(b.combine(invalid, 1.f, 0.5f));
    EXPECT_EQ(b.r.m, 2.f);
    EXPECT_EQ(b.weight_sum, 0.0);
    EXPECT_TRUE(b.combine(in, 3.f, 0.9f));  // only non-zero weight: selected for any u < 1
    EXPECT_EQ(b.r.light, 9u);
    EXPECT_EQ(b.r.uv.x, 0.125f);
    EXPECT_EQ(b.r.uv.y, 0.5f);
    EXPECT_EQ(b.r.target_pdf, 3.f);  // p-hat here, not the stored one
    EXPECT_EQ(b.r.age, 3);
    EXPECT_EQ(b.r.visible, 0);
    EXPECT_EQ(b.r.dist_x, -4);
    EXPECT_EQ(b.r.dist_y, 6);
    EXPECT_EQ(b.r.m, 7.f);
    // A valid reservoir whose sample has zero target here adds M but no weight.
    EXPECT_FALSE(b.combine(in, 0.f, 0.0f));
    EXPECT_EQ(b.r.m, 12.f);
    EXPECT_EQ(b.r.light, 9u);
}

// Finalisation W = weight_sum * num / (p * den); zero / non-finite denominators give W = 0.
TEST(Reservoir, FinalizeFormulaAndZeroDenominator) {
    ReservoirBuilder b;
    b.stream(2, {0, 0}, 4.f, 6.0, 0.f);
    Reservoir r = ReservoirBuilder(b).finalize(3.0, 2.0);
    EXPECT_FLOAT_EQ(r.ucw, float(6.0 * 3.0 / (4.0 * 2.0)));
    EXPECT_EQ(r.light, 2u);
    for (double den : {0.0, -1.0, double(kNaN), double(kInf)}) {
        Reservoir z = ReservoirBuilder(b).finalize(1.0, den);
        EXPECT_EQ(z.ucw, 0.f) << "den " << den;
        EXPECT_EQ(z.light, k_invalid_light) << "den " << den;
        EXPECT_EQ(z.target_pdf, 0.f);
        EXPECT_FALSE(z.valid());
        EXPECT_EQ(z.m, 1.f);  // M is kept
    }
    // Zero target pdf of the selected sample (e.g. nothing selected).
    ReservoirBuilder empty;
    empty.r.m = 4.f;
    Reservoir e = empty.finalize(1.0, 1.0);
    EXPECT_EQ(e.ucw, 0.f);
    EXPECT_FALSE(std::isnan(e.ucw));
    EXPECT_EQ(e.light, k_invalid_light);
    // Numerator zero or NaN: W = 0, never NaN.
    for (double num : {0.0, double(kNaN), -2.0}) {
        Reservoir z = ReservoirBuilder(b).finalize(num, 1.0);
        EXPECT_EQ(z.ucw, 0.f) << "num " << num;
        EXPECT_FALSE(z.valid());
    }
    // W that would overflow float: dropped rather than stored as Inf.
    ReservoirBuilder big;
    big.stream(1, {0, 0}, 1e-30f, 1e30, 0.f);
    Reservoir o = big.finalize(1.0, 1.0);
    EXPECT_TRUE(std::isfinite(o.ucw));
    EXPECT_EQ(o.ucw, 0.f);
}

TEST(Reservoir, FinalizeClampsM) {
    ReservoirBuilder b;
    b.stream(0, {0, 0}, 1.f, 1.0, 0.f);
    b.r.m = 1e6f;
    EXPECT_EQ(b.finalize(1.0, 1.0).m, k_max_m);
}

// NaN, Inf and negative candidate weights are ignored: they count in M, never enter the sum, are
// never selected, and do not poison later candidates.
TEST(Reservoir, NonFiniteAndNegativeWeightsIgnored) {
    const double bad[] = {double(kNaN), double(kInf), -double(kInf), -1.0, -0.0, 0.0};
    for (double w : bad) {
        ReservoirBuilder b;
        EXPECT_FALSE(b.stream(7, {0, 0}, 1.f, w, 0.f)) << w;
        EXPECT_EQ(b.r.light, k_invalid_light) << w;
        EXPECT_EQ(b.weight_sum, 0.0) << w;
        EXPECT_EQ(b.r.m, 1.f);
        EXPECT_TRUE(b.stream(8, {0, 0}, 2.f, 2.0, 0.999f)) << w;
        EXPECT_EQ(b.weight_sum, 2.0) << w;
        EXPECT_FALSE(b.stream(9, {0, 0}, 1.f, w, 0.f)) << w;
        EXPECT_EQ(b.r.light, 8u) << w;
        EXPECT_EQ(b.weight_sum, 2.0) << w;
        EXPECT_EQ(b.r.m, 3.f);
        const Reservoir r = b.finalize(1.0, 1.0);
        EXPECT_EQ(r.ucw, 1.f);
    }
    // Combine: non-finite W or target, negative target.
    Reservoir in;
    in.light = 1;
    in.m = 2.f;
    const std::pair<float, float> cases[] = {{kNaN, 1.f}, {kInf, 1.f}, {1.f, kNaN},
                                             {1.f, kInf}, {1.f, -1.f}, {-1.f, 1.f}};
    for (const auto& [ucw, here] : cases) {
        in.ucw = ucw;
        ReservoirBuilder b;
        EXPECT_FALSE(b.combine(in, here, 0.f)) << ucw << " " << here;
        EXPECT_EQ(b.weight_sum, 0.0);
        EXPECT_EQ(b.r.m, 2.f);
        EXPECT_EQ(b.r.light, k_invalid_light);
    }
}

// The weight sum is a double: 16383 unit candidates (the M cap) and 2^24 + 1 unit candidates sum
// exactly (float32 stops at 2^24), and a 1e12 : 1 ratio keeps the small weight.
TEST(Reservoir, DoubleWeightSumIsExact) {
    ReservoirBuilder b;
    for (int i = 0; i < 16383; ++i) b.stream(uint32_t(i), {0, 0}, 1.f, 1.0, 0.5f);
    EXPECT_EQ(bits(b.weight_sum), bits(16383.0));
    EXPECT_EQ(b.r.m, 16383.f);
    ReservoirBuilder c;
    const int n = (1 << 24) + 1;
    for (int i = 0; i < n; ++i) c.stream(0, {0, 0}, 1.f, 1.0, 0.5f);
    EXPECT_EQ(bits(c.weight_sum), bits(double(n)));
    float f = 0.f;
    for (int i = 0; i < n; ++i) f += 1.f;
    EXPECT_EQ(f, 16777216.f);  // what a float sum would have given
    ReservoirBuilder d;
    d.stream(0, {0, 0}, 1.f, 1e12, 0.5f);
    d.stream(1, {0, 0}, 1.f, 1.0, 0.5f);
    EXPECT_EQ(bits(d.weight_sum), bits(1000000000001.0));
}

// Power ratio 1e18: the sum is the correctly rounded double (1e18 + 1 rounds to 1e18), and the dim
// candidate is selected exactly when u * sum < 1, i.e. only for u = 0 among float uniforms (the
// smallest non-zero one is 2^-24 > 1e-18): selection probability 2^-24 ~ 6e-8 >= 1e-18, the
// float-uniform resolution limit, but never "more often than that".
TEST(Reservoir, ExtremePowerRatio) {
    for (float u : {0.f, 0x1p-24f, 0.5f, 0.99999994f}) {
        ReservoirBuilder b;
        b.stream(0, {0, 0}, 1.f, 1e18, 0.f);
        const bool sel = b.stream(1, {0, 0}, 1.f, 1.0, u);
        EXPECT_EQ(bits(b.weight_sum), bits(1e18 + 1.0));
        EXPECT_EQ(sel, u == 0.f) << u;
        EXPECT_EQ(b.r.light, sel ? 1u : 0u);
    }
    // The reverse order: the bright candidate replaces the dim one unless u * sum >= 1e18.
    ReservoirBuilder b;
    b.stream(0, {0, 0}, 1.f, 1.0, 0.f);
    EXPECT_TRUE(b.stream(1, {0, 0}, 1.f, 1e18, 0.99999994f));
    // 1e3 : 1 at 1e7 trials: the dim candidate's frequency 1/1001 within 5 sigma.
    Rng rng(14, 0, 0);
    int dim = 0;
    const int trials = 10000000;
    for (int t = 0; t < trials; ++t) {
        ReservoirBuilder r;
        r.stream(0, {0, 0}, 1.f, 1e3, rng.uniform());
        dim += r.stream(1, {0, 0}, 1.f, 1.0, rng.uniform());
    }
    const double p = 1.0 / 1001.0, mean = trials * p, sd = std::sqrt(trials * p * (1 - p));
    EXPECT_NEAR(dim, mean, 5.0 * sd);
}

// sanitized(): M clamped to 16383 and non-negative; NaN/Inf/negative W or target -> empty sample.
TEST(Reservoir, SanitizedClampsAndDrops) {
    Reservoir r;
    r.light = 4;
    r.ucw = 2.f;
    r.target_pdf = 3.f;
    r.m = 1e9f;
    Reservoir s = sanitized(r);
    EXPECT_EQ(s.m, 16383.f);
    EXPECT_EQ(s.light, 4u);
    EXPECT_EQ(s.ucw, 2.f);
    r.m = 16383.f;
    EXPECT_EQ(sanitized(r).m, 16383.f);
    r.m = 16382.5f;
    EXPECT_EQ(sanitized(r).m, 16382.5f);
    for (float m : {kNaN, -1.f, -kInf}) {
        r.m = m;
        EXPECT_EQ(sanitized(r).m, 0.f) << m;
    }
    r.m = kInf;
    EXPECT_EQ(sanitized(r).m, 0.f);  // non-finite M is dropped, not clamped
    r.m = 5.f;
    const std::pair<float, float> bad[] = {{kNaN, 1.f}, {kInf, 1.f}, {-1.f, 1.f},
                                           {1.f, kNaN}, {1.f, kInf}, {1.f, -2.f}};
    for (const auto& [ucw, tp] : bad) {
        r.ucw = ucw;
        r.target_pdf = tp;
        const Reservoir t = sanitized(r);
        EXPECT_EQ(t.light, k_invalid_light) << ucw << " " << tp;
        EXPECT_EQ(t.ucw, 0.f);
        EXPECT_EQ(t.target_pdf, 0.f);
        EXPECT_EQ(t.m, 5.f);  // keeps M
        EXPECT_FALSE(t.valid());
    }
    Reservoir e;
    EXPECT_FALSE(e.valid());
    e.light = 1;
    EXPECT_FALSE(e.valid());  // W = 0
    e.ucw = 1e-30f;
    EXPECT_TRUE(e.valid());
}

}  // namespace
}  // namespace restir
