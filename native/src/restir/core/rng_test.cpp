// Stream independence of the counter-based Rng: streams that differ in any coordinate, in low or
// high bits, must not coincide.
#include <gtest/gtest.h>

#include <set>
#include <vector>

#include "restir/core/rng.h"

namespace restir {
namespace {

std::vector<uint32_t> first_words(Rng r, int n = 4) {
    std::vector<uint32_t> v;
    for (int i = 0; i < n; ++i) v.push_back(r.next_u32());
    return v;
}

TEST(Rng, PassIdsWithHighBitsDoNotCollideWithPassZero) {
    // The tile presampling stream (seed, tile, frame, pass id) must differ from the jitter
    // stream (seed, pixel, frame, 0) of every pixel: pass ids with high bits used to vanish.
    for (uint64_t pass : {uint64_t(0x7f000000), uint64_t(1) << 16, uint64_t(1) << 40, ~uint64_t(0)}) {
        for (uint64_t i = 0; i < 256; ++i)
            EXPECT_NE(first_words(Rng(0, i, 3, pass)), first_words(Rng(0, i, 3, 0))) << "pass " << pass << " i " << i;
    }
}

TEST(Rng, DistinctCoordinatesGiveDistinctStreams) {
    std::set<std::vector<uint32_t>> seen;
    int n = 0;
    for (uint64_t seed : {0ull, 1ull, 1ull << 33})
        for (uint64_t a : {0ull, 1ull, 127ull, 1ull << 20, 1ull << 50})
            for (uint64_t b : {0ull, 1ull, 1ull << 16, 1ull << 48})
                for (uint64_t c : {0ull, 1ull, 8ull, 1ull << 16, 1ull << 48}) {
                    seen.insert(first_words(Rng(seed, a, b, c)));
                    ++n;
                }
    EXPECT_EQ(int(seen.size()), n);
}

TEST(Rng, SwappedCoordinatesDiffer) {
    EXPECT_NE(first_words(Rng(0, 1, 2, 3)), first_words(Rng(0, 2, 1, 3)));
    EXPECT_NE(first_words(Rng(0, 1, 2, 3)), first_words(Rng(0, 1, 3, 2)));
    EXPECT_NE(first_words(Rng(1, 0, 2, 3)), first_words(Rng(0, 1, 2, 3)));
}

TEST(Rng, UniformInUnitInterval) {
    Rng r(5, 6, 7, 8);
    double sum = 0;
    for (int i = 0; i < 100000; ++i) {
        const float u = r.uniform();
        ASSERT_GE(u, 0.f);
        ASSERT_LT(u, 1.f);
        sum += u;
    }
    EXPECT_NEAR(sum / 100000, 0.5, 0.005);
}

}  // namespace
}  // namespace restir
