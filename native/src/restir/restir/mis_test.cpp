// Tests of restir/mis.h: each scheme's weights form a partition of unity over the domains that can
// produce a sample (what keeps resampling unbiased), and degenerate inputs give 0, never NaN.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "restir/core/rng.h"
#include "restir/restir/mis.h"

namespace restir {
namespace {

TEST(Mis, BalanceIsZeroWhereNoDomainCanProduceTheSample) {
    EXPECT_EQ(mis::balance(0.0, 0.0), 0.0);
    EXPECT_EQ(mis::balance(1.0, -1.0), 0.0);
    EXPECT_EQ(mis::balance(1.0, std::numeric_limits<double>::quiet_NaN()), 0.0);
    EXPECT_DOUBLE_EQ(mis::balance(1.0, 4.0), 0.25);
}

// Generalized balance heuristic: for any sample, the weights of its candidates from every domain
// sum to 1, whatever the confidences and targets (zero targets included).
TEST(Mis, GeneralizedBalanceIsAPartitionOfUnity) {
    Rng rng(1, 2, 3);
    for (int trial = 0; trial < 1000; ++trial) {
        const int n = 1 + trial % 5;
        double m[5], q[5];
        for (int j = 0; j < n; ++j) {
            m[j] = 1.0 + 20.0 * rng.uniform();
            q[j] = rng.uniform() < 0.2 ? 0.0 : std::pow(10.0, 6.0 * rng.uniform() - 3.0);
        }
        double sum = 0.0, any = 0.0;
        for (int i = 0; i < n; ++i) {
            mis::BalanceSum w;
            for (int j = 0; j < n; ++j) w.add(m[j], q[j], j == i);
            EXPECT_GE(w.weight(), 0.0);
            sum += w.weight();
            any += q[i];
        }
        if (any > 0.0)
            EXPECT_NEAR(sum, 1.0, 1e-12) << trial;
        else
            EXPECT_EQ(sum, 0.0);
    }
}

// Pairwise MIS: with k neighbours each contributing its pair's weights (and the reservoir
// finalised over k), a sample that every domain can produce gets total weight 1: per pair the
// neighbour's weight of y plus the canonical share of y is 1.
TEST(Mis, PairwiseWeightsOfOneSampleSumToOnePerPair) {
    Rng rng(4, 5, 6);
    for (int trial = 0; trial < 1000; ++trial) {
        const double k = 1 + trial % 4, m_n = 1 + 19 * rng.uniform(), m_c = 1 + 19 * rng.uniform();
        const double pn = std::pow(10.0, 4.0 * rng.uniform() - 2.0), pc = std::pow(10.0, 4.0 * rng.uniform() - 2.0);
        const mis::PairwiseWeights w = mis::pairwise(k, m_n, pn, pc, pn, m_c, pc);
        EXPECT_NEAR(w.neighbour + w.canonical, 1.0, 1e-12);
        EXPECT_GE(w.neighbour, 0.0);
        EXPECT_LE(w.neighbour, 1.0);
    }
    // A neighbour whose own target is zero gets nothing; the canonical sample keeps its share.
    const mis::PairwiseWeights z = mis::pairwise(2, 5, 0.0, 1.0, 0.0, 3, 1.0);
    EXPECT_EQ(z.neighbour, 0.0);
    EXPECT_EQ(z.canonical, 1.0);
    // Nothing can produce either sample: finite zeros (the canonical then keeps 1).
    const mis::PairwiseWeights e = mis::pairwise(1, 1, 0.0, 0.0, 0.0, 1, 0.0);
    EXPECT_EQ(e.neighbour, 0.0);
    EXPECT_EQ(e.canonical, 1.0);
}

// MIS after selection: pi is the selected domain's target, pi_sum the confidence-weighted sum.
TEST(Mis, SelectionKeepsTheSelectedDomainsTarget) {
    mis::SelectionMis centre(2.0, 3.0, true);
    centre.add(4.0, 5.0, false);
    EXPECT_DOUBLE_EQ(centre.pi, 2.0);
    EXPECT_DOUBLE_EQ(centre.pi_sum, 2.0 * 3.0 + 4.0 * 5.0);
    mis::SelectionMis neighbour(2.0, 3.0, false);
    neighbour.add(4.0, 5.0, true);
    neighbour.add(0.0, 7.0, false);
    EXPECT_DOUBLE_EQ(neighbour.pi, 4.0);
    EXPECT_DOUBLE_EQ(neighbour.pi_sum, 26.0);
    // Large confidences times large targets stay finite in double.
    mis::SelectionMis big(1e30, double(1 << 20), true);
    big.add(1e30, double(1 << 20), false);
    EXPECT_TRUE(std::isfinite(big.pi_sum));
}

}  // namespace
}  // namespace restir
