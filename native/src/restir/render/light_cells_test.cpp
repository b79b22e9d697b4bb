// Light cells (light_cells.h): the sampled frequencies match pmf() (chi-square), pmf() sums to 1
// over every light, a light outside the cell has pmf 0 and the cell holds its nearest lights; the
// far field's frequencies match far_pmf(), which reaches every light and falls with distance;
// degenerate input (no lights, one light, coincident lights, empty cells, huge coordinates).
#include "restir/render/light_cells.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "restir/core/chi2_test.h"
#include "restir/core/rng.h"

namespace restir {
namespace {

// Point, spot, rect and triangle lights over a 40 m square, powers over 4 decades.
std::vector<LightDesc> scattered_lights(uint32_t n, uint32_t seed) {
    Rng rng(seed, 3, 4);
    std::vector<LightDesc> lights;
    for (uint32_t i = 0; i < n; ++i) {
        LightDesc l;
        l.type = LightType(i % 4 == 3 ? 5 : i % 4);
        if (l.type == LightType::Disk) l.type = LightType::Rect;
        l.position = Vec3(40.f * rng.uniform() - 20.f, 40.f * rng.uniform() - 20.f, 3.f * rng.uniform());
        l.direction = safe_normalize(Vec3(rng.uniform() - 0.5f, rng.uniform() - 0.5f, -1.f));
        const Frame f = Frame::from_normal(l.direction);
        l.axis_u = f.t * 0.2f;
        l.axis_v = f.b * 0.3f;
        if (l.type == LightType::Spot) {
            l.axis_u = f.t;
            l.axis_v = f.b;
            l.spot_half_angle = 0.3f + rng.uniform();
        }
        l.radius = 0.05f;
        l.emission = Vec3(std::pow(10.f, 4.f * rng.uniform()));
        EXPECT_TRUE(finalize_light(l));
        lights.push_back(l);
    }
    return lights;
}

struct CellsFixture {
    std::vector<LightDesc> lights;
    std::vector<uint32_t> local;
    std::vector<float> pmf;
    LightCells cells;
};

void prepare(CellsFixture& s, const std::vector<LightCells::Bounds>& bounds, uint32_t cx, uint32_t cy,
             uint32_t min_lights = 32, uint32_t max_lights = 64) {
    s.local.clear();
    s.pmf.assign(s.lights.size(), 0.f);
    for (uint32_t i = 0; i < s.lights.size(); ++i) {
        s.local.push_back(i);
        s.pmf[i] = 1.f / float(s.lights.size());
    }
    s.cells.set_lights(s.lights, 100.f, s.local, s.pmf);
    PresamplingParams pp;
    pp.cell_min_lights = min_lights;
    pp.cell_max_lights = max_lights;
    s.cells.build(cx, cy, bounds, pp, 2);
}

std::vector<LightCells::Bounds> grid_bounds(uint32_t cx, uint32_t cy, float extent) {
    std::vector<LightCells::Bounds> b(uint64_t(cx) * cy);
    for (uint32_t y = 0; y < cy; ++y)
        for (uint32_t x = 0; x < cx; ++x) {
            const Vec3 c(-20.f + 40.f * (x + 0.5f) / cx, -20.f + 40.f * (y + 0.5f) / cy, 0.f);
            b[uint64_t(y) * cx + x].add(c - Vec3(extent, extent, 0.f));
            b[uint64_t(y) * cx + x].add(c + Vec3(extent, extent, 0.f));
        }
    return b;
}

TEST(LightCells, SampledFrequenciesMatchPmfAndPmfSumsToOne) {
    CellsFixture s;
    s.lights = scattered_lights(500, 1);
    prepare(s, grid_bounds(4, 3, 1.5f), 4, 3);
    ASSERT_FALSE(s.cells.empty());
    for (uint64_t c = 0; c < 12; ++c) {
        const LightCells::Cell& cell = s.cells.cell(c);
        ASSERT_TRUE(cell.valid);
        ASSERT_GE(cell.count, 32u);
        ASSERT_LE(cell.count, 64u);
        double sum = 0.0;
        std::vector<double> expected(s.lights.size()), observed(s.lights.size(), 0.0);
        const int n = 100000;
        for (uint32_t i = 0; i < s.lights.size(); ++i) {
            const double p = s.cells.pmf(cell, i);
            EXPECT_GE(p, 0.0);
            sum += p;
            expected[i] = p * n;
        }
        EXPECT_NEAR(sum, 1.0, 1e-6) << "cell " << c;
        Rng rng(7, c, 0);
        for (int k = 0; k < n; ++k) observed[s.cells.sample(cell, rng.uniform())] += 1.0;
        const test::Chi2Outcome o = test::chi2_gof(observed, expected);
        EXPECT_TRUE(o.pass) << "cell " << c << ": " << o.message;
    }
}

TEST(LightCells, HoldsTheNearestLightsAndNothingElseHasPmf) {
    CellsFixture s;
    s.lights = scattered_lights(2000, 2);
    prepare(s, grid_bounds(3, 3, 0.5f), 3, 3, 16, 512);
    for (uint64_t c = 0; c < 9; ++c) {
        const LightCells::Cell& cell = s.cells.cell(c);
        ASSERT_TRUE(cell.valid);
        // The light nearest the cell centre is held (its pmf depends on its power and facing:
        // powers here span 4 decades).
        uint32_t nearest = 0;
        float best = 3e38f;
        for (uint32_t i = 0; i < s.lights.size(); ++i) {
            const float d = length(s.lights[i].position - cell.center);
            if (d < best) best = d, nearest = i;
        }
        EXPECT_GT(s.cells.pmf(cell, nearest), 0.0) << "cell " << c;
        // Lights the cell does not hold: pmf 0 and never sampled.
        const uint32_t* e = s.cells.entries(cell);
        std::vector<uint8_t> held(s.lights.size(), 0);
        for (uint32_t k = 0; k < cell.count; ++k) held[e[k]] = 1;
        for (uint32_t i = 0; i < s.lights.size(); ++i)
            if (!held[i]) EXPECT_EQ(s.cells.pmf(cell, i), 0.0);
        Rng rng(8, c, 0);
        for (int k = 0; k < 20000; ++k) EXPECT_TRUE(held[s.cells.sample(cell, rng.uniform())]);
    }
}

// The level shares: a dim light next to the cell keeps a fair part of the cell's pmf against
// 300 lights 10^4 times brighter farther away (the issue-10 room, without its walls).
TEST(LightCells, DimNearLightKeepsAShareAgainstBrightFarLights) {
    CellsFixture s;
    LightDesc dim;
    dim.type = LightType::Point;
    dim.position = Vec3(0.3f, -0.2f, 2.4f);
    dim.radius = 0.1f;
    dim.emission = Vec3(1.f);
    ASSERT_TRUE(finalize_light(dim));
    s.lights.push_back(dim);
    Rng rng(9, 1, 2);
    for (int i = 0; i < 300; ++i) {
        LightDesc l = dim;
        const float r = 6.f + 24.f * rng.uniform(), phi = k_two_pi * rng.uniform();
        l.position = Vec3(r * std::cos(phi), r * std::sin(phi), 5.f * rng.uniform());
        l.emission = Vec3(1e4f);
        ASSERT_TRUE(finalize_light(l));
        s.lights.push_back(l);
    }
    // A cell the size of a 16-pixel block of the ceiling next to the lamp. A cell spanning the
    // whole room (radius 3.2 m) gives it only 2e-5: levels are held to voxels no smaller than the
    // cell, and at that size the lamp shares its voxel neighbourhood with bright lights 6-8 m away
    // (the price of not favouring the centre of large cells; docs/light-cells.md).
    std::vector<LightCells::Bounds> b(1);
    b[0].add(Vec3(-0.5f, -0.6f, 3.f));
    b[0].add(Vec3(0.9f, 0.6f, 3.f));
    prepare(s, b, 1, 1, 256, 512);
    const LightCells::Cell& cell = s.cells.cell(0);
    ASSERT_TRUE(cell.valid);
    EXPECT_GT(cell.level_fine, cell.level);
    EXPECT_GT(s.cells.pmf(cell, 0), 0.05);
}

// The far field: sample_far() frequencies match far_pmf() (chi-square), far_pmf() sums to 1 over
// every light and is positive for nearly all, and it falls with distance.
TEST(LightCells, FarFieldSamplesMatchPmfAndReachEveryLight) {
    CellsFixture s;
    s.lights = scattered_lights(3000, 4);  // more lights than far voxels: several per voxel
    prepare(s, grid_bounds(3, 2, 1.f), 3, 2);
    ASSERT_GT(s.cells.num_far_voxels(), 1u);
    ASSERT_LE(s.cells.num_far_voxels(), 1024u);
    for (uint64_t c = 0; c < 6; ++c) {
        const LightCells::Cell& cell = s.cells.cell(c);
        ASSERT_TRUE(cell.valid && cell.far_valid);
        const int n = 400000;
        std::vector<double> expected(s.lights.size()), observed(s.lights.size(), 0.0);
        double sum = 0.0;
        uint32_t zero = 0;
        for (uint32_t i = 0; i < s.lights.size(); ++i) {
            const double p = s.cells.far_pmf(cell, i);
            EXPECT_GE(p, 0.0);
            zero += p > 0.0 ? 0u : 1u;
            sum += p;
            expected[i] = p * n;
        }
        // A voxel whose weight is below float resolution of the CDF (~6e-8 of the cell's total:
        // dim lights far away) has pmf 0 and is never sampled; the power share reaches it.
        EXPECT_LT(zero, s.lights.size() / 20) << "cell " << c;
        EXPECT_NEAR(sum, 1.0, 1e-5) << "cell " << c;
        Rng rng(11, c, 0);
        for (int k = 0; k < n; ++k) {
            const Vec2 u = rng.uniform2();
            observed[s.cells.sample_far(cell, u.x, u.y, rng.uniform())] += 1.0;
        }
        const test::Chi2Outcome o = test::chi2_gof(observed, expected);
        EXPECT_TRUE(o.pass) << "cell " << c << ": " << o.message;
    }
    // Two lights of equal power: the one near the cell has the larger far pmf.
    CellsFixture t;
    LightDesc l;
    l.type = LightType::Point;
    l.radius = 0.05f;
    l.emission = Vec3(1.f);
    for (int i = 0; i < 2000; ++i) {
        l.position = Vec3(float(i % 50) - 25.f, float(i / 50) - 20.f, 2.f);
        ASSERT_TRUE(finalize_light(l));
        t.lights.push_back(l);
    }
    std::vector<LightCells::Bounds> b(1);
    b[0].add(Vec3(-24.f, -19.f, 0.f));
    b[0].add(Vec3(-23.f, -18.f, 0.f));
    prepare(t, b, 1, 1);
    const LightCells::Cell& cell = t.cells.cell(0);
    ASSERT_TRUE(cell.far_valid);
    EXPECT_GT(t.cells.far_pmf(cell, 51), 10.0 * t.cells.far_pmf(cell, 1999));
}

// Many cells (a 4K image of 16-pixel cells): groups of cells share far CDFs, all within the cap,
// and each cell's far pmf still sums to 1.
TEST(LightCells, FarFieldIsSharedByCellGroupsAtHighResolution) {
    CellsFixture s;
    s.lights = scattered_lights(3000, 5);
    const uint32_t cx = 240, cy = 135;
    prepare(s, grid_bounds(cx, cy, 0.05f), cx, cy, 8, 8);
    const LightCells::Cell& a = s.cells.cell(0);
    const LightCells::Cell& b = s.cells.cell(1);
    const LightCells::Cell& far = s.cells.cell(uint64_t(cy - 1) * cx + cx - 1);
    ASSERT_TRUE(a.far_valid && b.far_valid && far.far_valid);
    EXPECT_EQ(a.far_first, b.far_first);  // neighbours share
    EXPECT_NE(a.far_first, far.far_first);
    EXPECT_LE(uint64_t(far.far_first) + s.cells.num_far_voxels(), uint64_t(1) << 22);
    double sum = 0.0;
    for (uint32_t i = 0; i < s.lights.size(); ++i) sum += s.cells.far_pmf(far, i);
    EXPECT_NEAR(sum, 1.0, 1e-5);
}

TEST(LightCells, DegenerateInputs) {
    CellsFixture s;
    // No lights: cells are invalid, never sampled.
    prepare(s, grid_bounds(2, 2, 1.f), 2, 2);
    for (uint64_t c = 0; c < 4; ++c) EXPECT_FALSE(s.cells.cell(c).valid || s.cells.cell(c).far_valid);
    // One light; coincident lights; an empty cell; a cell at 1e30.
    LightDesc l;
    l.type = LightType::Point;
    l.position = Vec3(1.f, 2.f, 3.f);
    l.emission = Vec3(5.f);
    ASSERT_TRUE(finalize_light(l));
    s.lights = {l, l, l};
    std::vector<LightCells::Bounds> b(3);
    b[0].add(Vec3(0.f));
    b[2].add(Vec3(1e30f));
    b[2].add(Vec3(-1e30f, 2e30f, 0.f));
    prepare(s, b, 3, 1);
    const LightCells::Cell& c0 = s.cells.cell(0);
    ASSERT_TRUE(c0.valid);
    EXPECT_EQ(c0.count, 3u);
    double sum = 0.0;
    for (uint32_t i = 0; i < 3; ++i) sum += s.cells.pmf(c0, i);
    EXPECT_NEAR(sum, 1.0, 1e-6);
    EXPECT_FALSE(c0.far_valid);  // the table holds all three lights: nothing lies beyond it
    EXPECT_FALSE(s.cells.cell(1).valid || s.cells.cell(1).far_valid);
    const LightCells::Cell& c2 = s.cells.cell(2);
    if (c2.valid) {
        for (uint32_t i = 0; i < 3; ++i) {
            const double p = s.cells.pmf(c2, i);
            EXPECT_TRUE(std::isfinite(p) && p >= 0.0 && p <= 1.0);
        }
        EXPECT_LT(s.cells.sample(c2, 0.999999f), 3u);
    }
}

}  // namespace
}  // namespace restir
