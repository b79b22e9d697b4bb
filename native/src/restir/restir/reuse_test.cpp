// Tests of restir/reuse.h: the neighbour offset table, border mirroring, permutation sampling,
// checkerboard fields and the boiling filter (docs/rtxdi-notes.md).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <set>
#include <string>
#include <vector>

#include "restir/restir/reuse.h"

#include "restir/core/chi2_test.h"

namespace restir {
namespace {

constexpr double kPi = 3.14159265358979323846;

// ---- Neighbour offsets ------------------------------------------------------------------------------

TEST(NeighborOffsets, SizeAndUnitDisc) {
    const std::vector<Vec2>& t = neighbor_offsets();
    ASSERT_EQ(t.size(), 8192u);
    EXPECT_EQ((t.size() & (t.size() - 1)), 0u);  // power of two: the pass indexes with & (size - 1)
    EXPECT_EQ(&neighbor_offsets(), &t);          // one table, built once
    for (const Vec2& o : t) {
        ASSERT_TRUE(std::isfinite(o.x) && std::isfinite(o.y));
        ASSERT_LE(double(o.x) * o.x + double(o.y) * o.y, 1.0 + 1e-6);
    }
}

// Roughly uniform over the disc: chi-square over an equal-area polar grid (rings equal in r^2,
// sectors equal in angle), plus the first two moments of a uniform disc.
TEST(NeighborOffsets, UniformOverTheDisc) {
    const std::vector<Vec2>& t = neighbor_offsets();
    const int rings = 8, sectors = 16;
    std::vector<double> obs(rings * sectors, 0.0), exp(rings * sectors, double(t.size()) / (rings * sectors));
    double mx = 0, my = 0, r2 = 0;
    for (const Vec2& o : t) {
        const double rr = double(o.x) * o.x + double(o.y) * o.y;
        double phi = std::atan2(double(o.y), double(o.x));
        if (phi < 0) phi += 2 * kPi;
        const int ri = std::min(rings - 1, int(rr * rings));
        const int si = std::min(sectors - 1, int(phi / (2 * kPi) * sectors));
        obs[ri * sectors + si] += 1.0;
        mx += o.x;
        my += o.y;
        r2 += rr;
    }
    const double n = double(t.size());
    EXPECT_NEAR(mx / n, 0.0, 0.01);
    EXPECT_NEAR(my / n, 0.0, 0.01);
    EXPECT_NEAR(r2 / n, 0.5, 0.01);  // E[r^2] = 1/2 for the uniform unit disc
    const test::Chi2Outcome c = test::chi2_gof(obs, exp);
    EXPECT_TRUE(c.pass) << c.message;
    // Low discrepancy: every cell within 25 % of its expectation (iid samples would not be).
    for (size_t i = 0; i < obs.size(); ++i) EXPECT_NEAR(obs[i] / exp[i], 1.0, 0.25) << "cell " << i;
}

// Consecutive entries (what one pixel uses for its k neighbours) are spread out, not clustered.
TEST(NeighborOffsets, ConsecutiveEntriesAreSpread) {
    const std::vector<Vec2>& t = neighbor_offsets();
    double mean_d = 0;
    for (size_t i = 0; i + 1 < t.size(); ++i) mean_d += std::hypot(t[i + 1].x - t[i].x, t[i + 1].y - t[i].y);
    mean_d /= double(t.size() - 1);
    EXPECT_GT(mean_d, 0.5);  // ~0.9 for independent uniform points in the unit disc
}

// ---- Border mirroring -------------------------------------------------------------------------------

TEST(MirrorCoord, MapsEveryIntegerIntoRange) {
    for (int size : {1, 2, 3, 5, 16, 37}) {
        for (int v = -9 * size - 3; v <= 9 * size + 3; ++v) {
            const int m = mirror_coord(v, size);
            ASSERT_GE(m, 0) << v << " " << size;
            ASSERT_LT(m, size) << v << " " << size;
            if (v >= 0 && v < size) ASSERT_EQ(m, v);         // identity inside
            ASSERT_EQ(mirror_coord(v + 2 * size, size), m);  // period 2 * size
        }
        if (size > 1) {
            // Reflection, not clamping: -1 -> 0, -2 -> 1, size -> size - 1, size + 1 -> size - 2.
            EXPECT_EQ(mirror_coord(-1, size), 0);
            EXPECT_EQ(mirror_coord(-2, size), std::min(1, size - 1));
            EXPECT_EQ(mirror_coord(size, size), size - 1);
            EXPECT_EQ(mirror_coord(size + 1, size), std::max(0, size - 2));
            for (int k = 0; k < size; ++k) EXPECT_EQ(mirror_coord(-k - 1, size), k);
        }
    }
    EXPECT_EQ(mirror_coord(std::numeric_limits<int>::max(), 16),
              mirror_coord(std::numeric_limits<int>::max() % 32, 16));
    const int mn = mirror_coord(std::numeric_limits<int>::min(), 16);
    EXPECT_TRUE(mn >= 0 && mn < 16);
}

// ---- Permutation sampling ---------------------------------------------------------------------------

int floor_div4(int v) { return v >> 2; }  // arithmetic shift: floor division for negatives too

TEST(Permutation, InvolutionWithinFourByFourGroups) {
    for (uint32_t fr = 0; fr < 64; ++fr) {  // only the low 4 bits matter; check that too
        const int ox = int(fr & 3u), oy = int((fr >> 2) & 3u);
        for (int y = -9; y < 41; ++y) {
            for (int x = -9; x < 41; ++x) {
                int px = x, py = y;
                apply_permutation(px, py, fr);
                // Stays in the (offset) 4x4 group, moves by at most 3 pixels per axis.
                ASSERT_EQ(floor_div4(px + ox), floor_div4(x + ox)) << x << " " << fr;
                ASSERT_EQ(floor_div4(py + oy), floor_div4(y + oy)) << y << " " << fr;
                ASSERT_LE(std::abs(px - x), 3);
                ASSERT_LE(std::abs(py - y), 3);
                // Involution.
                int qx = px, qy = py;
                apply_permutation(qx, qy, fr);
                ASSERT_EQ(qx, x);
                ASSERT_EQ(qy, y);
                // Same map for frame randoms equal in the low 4 bits.
                int rx = x, ry = y;
                apply_permutation(rx, ry, fr & 15u);
                ASSERT_EQ(rx, px);
                ASSERT_EQ(ry, py);
            }
        }
    }
}

TEST(Permutation, BijectiveOnEachGroupAndNeverIdentity) {
    for (uint32_t fr = 0; fr < 16; ++fr) {
        const int ox = int(fr & 3u), oy = int((fr >> 2) & 3u);
        std::set<std::pair<int, int>> image;
        for (int y = -oy; y < 4 - oy; ++y) {
            for (int x = -ox; x < 4 - ox; ++x) {
                int px = x, py = y;
                apply_permutation(px, py, fr);
                EXPECT_FALSE(px == x && py == y) << "fixed point " << x << "," << y << " fr " << fr;
                image.insert({px, py});
            }
        }
        EXPECT_EQ(image.size(), 16u);
    }
    // Different low-4-bit frame randoms give different permutations of pixel (5, 6).
    std::set<std::pair<int, int>> seen;
    for (uint32_t fr = 0; fr < 16; ++fr) {
        int x = 5, y = 6;
        apply_permutation(x, y, fr);
        seen.insert({x, y});
    }
    EXPECT_GE(seen.size(), 4u);
}

// ---- Checkerboard -----------------------------------------------------------------------------------

TEST(Checkerboard, FieldsAlternateAndCoverEveryPixel) {
    for (uint32_t frame = 0; frame < 6; ++frame) {
        for (int y = 0; y < 9; ++y) {
            for (int x = 0; x < 11; ++x) {
                ASSERT_TRUE(checkerboard_active(CheckerboardMode::Off, frame, x, y));
                const bool b = checkerboard_active(CheckerboardMode::Black, frame, x, y);
                const bool w = checkerboard_active(CheckerboardMode::White, frame, x, y);
                ASSERT_NE(b, w);  // the two modes are complementary fields
                // Alternates frame to frame: every pixel active in exactly one of two frames.
                ASSERT_NE(b, checkerboard_active(CheckerboardMode::Black, frame + 1, x, y));
                // Checkerboard pattern: horizontal and vertical neighbours are in the other field.
                ASSERT_NE(b, checkerboard_active(CheckerboardMode::Black, frame, x + 1, y));
                ASSERT_NE(b, checkerboard_active(CheckerboardMode::Black, frame, x, y + 1));
            }
        }
        // Exactly half of an even-sized image per frame.
        int active = 0;
        for (int y = 0; y < 8; ++y)
            for (int x = 0; x < 8; ++x) active += checkerboard_active(CheckerboardMode::Black, frame, x, y);
        EXPECT_EQ(active, 32);
    }
}

// ---- Boiling filter ---------------------------------------------------------------------------------

std::vector<Reservoir> group_with(const std::vector<float>& ucw) {
    std::vector<Reservoir> g(ucw.size());
    for (size_t i = 0; i < ucw.size(); ++i) {
        g[i].light = uint32_t(i) + 1;
        g[i].ucw = ucw[i];
        g[i].target_pdf = 1.f;
        g[i].m = 3.f;
        g[i].age = 2;
    }
    return g;
}

uint32_t run_filter(std::vector<Reservoir>& g, float strength) {
    std::vector<Reservoir*> ptr;
    for (Reservoir& r : g) ptr.push_back(&r);
    return boiling_filter(ptr.data(), uint32_t(ptr.size()), strength);
}

// Removes exactly the reservoirs with W > (10/s - 9) * mean of the non-zero W, and no others.
TEST(BoilingFilter, RemovesExactlyTheOutliers) {
    for (float strength : {0.2f, 0.5f, 1.f}) {
        const double mult = 10.0 / double(strength) - 9.0;  // 41, 11, 1
        std::vector<float> w(64, 1.f);
        for (int i = 0; i < 64; i += 5) w[i] = 0.f;  // zeros: in the sum, not in the count
        w[7] = 1e5f;
        w[20] = 500.f;
        w[33] = 2.f;
        double sum = 0;
        int nz = 0;
        for (float x : w)
            if (x > 0) {
                sum += x;
                ++nz;
            }
        const double limit = sum / nz * mult;
        std::vector<Reservoir> g = group_with(w);
        const std::vector<Reservoir> before = g;
        const uint32_t removed = run_filter(g, strength);
        uint32_t expected = 0;
        for (size_t i = 0; i < w.size(); ++i) {
            if (double(w[i]) > limit) {
                ++expected;
                EXPECT_EQ(g[i].light, k_invalid_light) << i << " s " << strength;
                EXPECT_EQ(g[i].ucw, 0.f);
                EXPECT_EQ(g[i].m, 0.f);  // an empty reservoir, M = 0 (the SDK)
            } else {
                EXPECT_EQ(g[i].light, before[i].light) << i << " s " << strength;
                EXPECT_EQ(g[i].ucw, before[i].ucw);
                EXPECT_EQ(g[i].m, before[i].m);
                EXPECT_EQ(g[i].age, before[i].age);
            }
        }
        EXPECT_EQ(removed, expected) << "strength " << strength;
        EXPECT_GT(expected, 0u);
    }
}

// Strength 0.2 (multiplier 41): a reservoir just above the limit goes, one at the limit stays.
TEST(BoilingFilter, StrictThreshold) {
    // 63 reservoirs of W = 1 and one of W = x: mean = (63 + x) / 64, limit = 41 * mean.
    // x = 41 * (63 + x) / 64  <=>  x = 41 * 63 / 23.
    const double x_eq = 41.0 * 63.0 / 23.0;
    std::vector<float> w(64, 1.f);
    w[10] = float(x_eq * 0.999);
    std::vector<Reservoir> g = group_with(w);
    EXPECT_EQ(run_filter(g, 0.2f), 0u);
    w[10] = float(x_eq * 1.001);
    g = group_with(w);
    EXPECT_EQ(run_filter(g, 0.2f), 1u);
    EXPECT_EQ(g[10].light, k_invalid_light);
}

TEST(BoilingFilter, AllZeroAndDegenerateGroups) {
    std::vector<Reservoir> g = group_with(std::vector<float>(64, 0.f));
    const std::vector<Reservoir> before = g;
    EXPECT_EQ(run_filter(g, 0.2f), 0u);
    for (size_t i = 0; i < g.size(); ++i) {
        EXPECT_EQ(g[i].light, before[i].light);
        EXPECT_EQ(g[i].m, before[i].m);
    }
    EXPECT_EQ(boiling_filter(nullptr, 0, 0.2f), 0u);  // empty group
    // A single non-zero reservoir is its own mean: never removed (strength 1: limit = mean).
    std::vector<float> one(64, 0.f);
    one[3] = 1e30f;
    g = group_with(one);
    EXPECT_EQ(run_filter(g, 1.f), 0u);
    // All equal: nothing removed at any strength.
    g = group_with(std::vector<float>(17, 2.5f));  // partial group (image border)
    EXPECT_EQ(run_filter(g, 1.f), 0u);
    // Strength 0 is clamped to 1e-6 (multiplier ~1e7): nothing removed.
    std::vector<float> w(64, 1.f);
    w[0] = 1e6f;
    g = group_with(w);
    EXPECT_EQ(run_filter(g, 0.f), 0u);
    // Strength above 1 is clamped to 1 (multiplier 1): removes what is above the mean.
    g = group_with(w);
    EXPECT_EQ(run_filter(g, 5.f), 1u);
}

}  // namespace
}  // namespace restir
