// Tests of core/sobol.h: the net property survives the scrambling and the shuffle, every point is
// uniform over seeds (chi-square), and two seeds give independent sets.
#include "restir/core/sobol.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

namespace restir {
namespace {

// The first 2^m points of dimensions (0, 1) form a (0, m, 2)-net: every elementary interval of
// area 2^-m (2^-a wide, 2^-(m-a) high) holds exactly one point; each of the four dimensions alone
// has one point in every interval of length 2^-m.
TEST(SobolBurley, FirstPowerOfTwoPointsAreANetForEverySeed) {
    for (uint32_t seed : {0u, 1u, 12345u, 0xdeadbeefu, hash_u32(7u)}) {
        for (int m = 1; m <= 10; ++m) {
            const uint32_t n = 1u << m;
            std::vector<std::array<uint32_t, 4>> pts(n);
            for (uint32_t i = 0; i < n; ++i) pts[i] = sobol_burley4_bits(i, seed);
            for (int a = 0; a <= m; ++a) {
                std::vector<int> count(n, 0);
                for (const auto& p : pts) {
                    const uint32_t cx = a ? p[0] >> (32 - a) : 0u;
                    const uint32_t cy = (m - a) ? p[1] >> (32 - (m - a)) : 0u;
                    ++count[(cx << (m - a)) | cy];
                }
                for (uint32_t c = 0; c < n; ++c)
                    ASSERT_EQ(count[c], 1) << "seed " << seed << " m " << m << " a " << a << " cell " << c;
            }
            for (int d = 0; d < 4; ++d) {
                std::vector<int> count(n, 0);
                for (const auto& p : pts) ++count[p[d] >> (32 - m)];
                for (uint32_t c = 0; c < n; ++c)
                    ASSERT_EQ(count[c], 1) << "seed " << seed << " m " << m << " dim " << d;
            }
        }
    }
}

// Over seeds, point k is uniform on [0,1)^2 in each pair of dimensions: chi-square on an 8x8 grid
// (63 degrees of freedom; 110 is above the 0.9999 quantile).
TEST(SobolBurley, EveryPointIsUniformOverSeeds) {
    for (uint32_t k : {0u, 1u, 5u, 1000u}) {
        for (int pair = 0; pair < 2; ++pair) {
            const int n = 64000;
            std::vector<int> count(64, 0);
            for (int s = 0; s < n; ++s) {
                const std::array<float, 4> p = sobol_burley4(k, hash_combine(uint32_t(s), 99u));
                ASSERT_TRUE(p[0] >= 0.f && p[0] < 1.f && p[3] >= 0.f && p[3] < 1.f);
                ++count[int(p[2 * pair] * 8.f) * 8 + int(p[2 * pair + 1] * 8.f)];
            }
            double chi2 = 0.0;
            const double e = n / 64.0;
            for (int c : count) chi2 += (c - e) * (c - e) / e;
            EXPECT_LT(chi2, 110.0) << "point " << k << " pair " << pair;
        }
    }
}

// The sets of two seeds are independent: over many seed pairs, the correlation between the same
// coordinate of the same index in the two sets is near 0 (it would be 1 without the shuffle and
// scramble, and the two BSDF and light dimensions of a pixel would move together).
TEST(SobolBurley, DifferentSeedsAreUncorrelated) {
    const int n = 20000;
    double sxy = 0.0, sx = 0.0, sy = 0.0, sxx = 0.0, syy = 0.0;
    for (int s = 0; s < n; ++s) {
        const uint32_t base = hash_u32(uint32_t(s));
        const float x = sobol_burley4(uint32_t(s % 64), hash_combine(base, 1u))[0];
        const float y = sobol_burley4(uint32_t(s % 64), hash_combine(base, 2u))[0];
        sx += x;
        sy += y;
        sxy += double(x) * y;
        sxx += double(x) * x;
        syy += double(y) * y;
    }
    const double cov = sxy / n - (sx / n) * (sy / n);
    const double r = cov / std::sqrt((sxx / n - (sx / n) * (sx / n)) * (syy / n - (sy / n) * (sy / n)));
    EXPECT_LT(std::fabs(r), 0.04);  // 5.6 standard errors of a zero correlation at n = 20000
}

}  // namespace
}  // namespace restir
