// Tests of scene/environment and the World light with a map: Cycles' direction <-> uv convention,
// the lookup, a spherical chi-square test of the sampler against pdf_sa(), pdf normalisation,
// sample/pdf/invert consistency, support (pdf > 0 wherever the map is not black), the constant
// map against the constant world (irradiance pi L, light power) and bad maps (NaN/Inf, zero,
// 1x1, huge values, a bad rotation).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "restir/core/chi2_test.h"
#include "restir/core/math.h"
#include "restir/core/rng.h"
#include "restir/core/sampling.h"
#include "restir/core/sanitize.h"
#include "restir/scene/environment.h"
#include "restir/scene/light.h"

namespace restir {
namespace {

constexpr double k_pi_d = 3.14159265358979323846;

struct Image {
    uint32_t w = 0, h = 0;
    std::vector<float> px;  // RGB
    Image(uint32_t w_, uint32_t h_, Vec3 c = Vec3(0.f)) : w(w_), h(h_), px(size_t(w_) * h_ * 3) {
        for (size_t i = 0; i < size_t(w) * h; ++i) set(uint32_t(i % w), uint32_t(i / w), c);
    }
    void set(uint32_t x, uint32_t y, Vec3 c) {
        float* p = &px[(size_t(y) * w + x) * 3];
        p[0] = c.x;
        p[1] = c.y;
        p[2] = c.z;
    }
};

std::shared_ptr<const EnvironmentMap> build(const Image& im, EnvInterpolation interp = EnvInterpolation::Linear,
                                            EnvProjection proj = EnvProjection::Equirectangular,
                                            EnvironmentMapReport* rep = nullptr, const float (*rot)[3] = nullptr) {
    EnvironmentMapDesc d;
    d.width = im.w;
    d.height = im.h;
    d.channels = 3;
    d.pixels = im.px.data();
    d.interpolation = interp;
    d.projection = proj;
    if (rot)
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 3; ++c) d.rotation[r][c] = rot[r][c];
    return EnvironmentMap::build(d, rep);
}

// Strongly asymmetric test map: a blue-to-white gradient in elevation, a bright 2x2 "sun" at
// u ~ 0.2 above the horizon and black texels scattered in (support must survive them).
Image sun_map(uint32_t w = 32, uint32_t h = 16) {
    Image im(w, h);
    for (uint32_t y = 0; y < h; ++y)
        for (uint32_t x = 0; x < w; ++x) {
            const float t = (y + 0.5f) / h;
            Vec3 c(0.2f + 0.6f * t, 0.3f + 0.5f * t, 1.0f);
            if ((x * 7 + y * 3) % 11 == 0) c = Vec3(0.f);
            im.set(x, y, c * (0.5f + float(x) / w));
        }
    const uint32_t sx = w / 5, sy = (3 * h) / 4;
    for (uint32_t y = sy; y < sy + 2; ++y)
        for (uint32_t x = sx; x < sx + 2; ++x) im.set(x, y, Vec3(200.f, 180.f, 150.f));
    return im;
}

Vec3 dir_from_uv(double u, double v) {
    // Inverse of Cycles' direction_to_equirectangular.
    const double phi = k_pi_d * (1.0 - 2.0 * u), theta = k_pi_d * (1.0 - v);
    return Vec3(float(std::sin(theta) * std::cos(phi)), float(std::sin(theta) * std::sin(phi)), float(std::cos(theta)));
}

Vec3 random_dir(Rng& rng) { return sample_uniform_sphere(rng.uniform2()); }

// ---- Conventions ---------------------------------------------------------------------------------

TEST(EnvironmentMap, EquirectangularConventionIsCycles) {
    // One bright texel per probe direction, closest lookup: the direction must read it.
    const uint32_t w = 16, h = 8;
    struct Probe {
        Vec3 dir;
        uint32_t x, y;
    };
    // u = 0.5 - atan2(y, x) / 2pi, v = 1 - acos(z) / pi; row 0 is the bottom (-Z).
    const Probe probes[] = {
        {Vec3(1, 0, 0.1f), 8, 4},       // +X: u = 0.5, just above the horizon
        {Vec3(0, -1, 0.1f), 12, 4},     // -Y: u = 0.75
        {Vec3(0, 1, 0.1f), 4, 4},       // +Y: u = 0.25
        {Vec3(-1, 0.01f, 0.1f), 0, 4},  // -X, slightly +Y: u just above 0
        {Vec3(0.1f, 0, 1), 8, 7},       // near +Z: top row
        {Vec3(0.1f, 0, -1), 8, 0},      // near -Z: bottom row
    };
    for (const Probe& p : probes) {
        Image im(w, h, Vec3(0.f));
        im.set(p.x, p.y, Vec3(1.f, 2.f, 3.f));
        const auto m = build(im, EnvInterpolation::Closest);
        ASSERT_TRUE(m);
        const Vec3 c = m->eval(safe_normalize(p.dir));
        EXPECT_EQ(c.x, 1.f) << p.x << "," << p.y;
        EXPECT_EQ(c.z, 3.f) << p.x << "," << p.y;
    }
}

TEST(EnvironmentMap, LinearLookupIsBilinearBetweenTexelCentresAndWraps) {
    Image im(4, 2, Vec3(0.f));
    im.set(0, 0, Vec3(1.f));
    im.set(3, 0, Vec3(3.f));
    const auto m = build(im, EnvInterpolation::Linear);
    // At a texel centre: the texel.
    EXPECT_NEAR(m->eval(dir_from_uv(0.125, 0.25)).x, 1.f, 1e-5f);
    // u = 0 (the seam between texel 3 and texel 0), v at the centre of row 0: their mean.
    EXPECT_NEAR(m->eval(dir_from_uv(1e-7, 0.25)).x, 2.f, 1e-4f);
    // Below row 0's centre the lookup wraps to row 1 (Cycles' EXTENSION_REPEAT).
    EXPECT_NEAR(m->eval(dir_from_uv(0.125, 0.125)).x, 0.75f, 1e-4f);
}

TEST(EnvironmentMap, MirrorBallConventionIsCycles) {
    // Cycles' direction_to_mirrorball: +Y (the ball's back) maps to the centre; -Y to the rim.
    Image im(9, 9, Vec3(0.f));
    im.set(4, 4, Vec3(5.f));
    im.set(8, 4, Vec3(7.f));  // u ~ 1, v = 0.5: direction with x > 0 reflected off the rim
    const auto m = build(im, EnvInterpolation::Closest, EnvProjection::MirrorBall);
    EXPECT_EQ(m->eval(Vec3(0, 1, 0)).x, 5.f);
    // mirrorball_to_direction(u = 17/18, v = 0.5): normal (x, -sqrt(1 - x^2), 0), x = 8/9.
    const float x = 2.f * (17.f / 18.f) - 1.f;
    const Vec3 n(x, -std::sqrt(1.f - x * x), 0.f);
    const Vec3 i(0.f, -1.f, 0.f);
    const Vec3 d = n * (2.f * dot(n, i)) - i;
    EXPECT_EQ(m->eval(safe_normalize(d)).x, 7.f);
}

// ---- Sampler ---------------------------------------------------------------------------------------

TEST(EnvironmentMap, ConstantMapIsTheUniformSphere) {
    for (auto interp : {EnvInterpolation::Closest, EnvInterpolation::Linear}) {
        const auto m = build(Image(24, 12, Vec3(0.5f, 1.f, 2.f)), interp);
        Rng rng(1, 2, 3);
        for (int k = 0; k < 2000; ++k) {
            const Vec3 w = random_dir(rng);
            EXPECT_NEAR(m->pdf_sa(w), 1.0 / (4.0 * k_pi_d), 1e-5);
            EXPECT_NEAR(m->eval(w).y, 1.f, 1e-5f);
        }
        EXPECT_NEAR(m->integral().z, 8.0 * k_pi_d, 1e-3);
    }
}

TEST(EnvironmentMap, PdfIntegratesToOne) {
    for (auto interp : {EnvInterpolation::Closest, EnvInterpolation::Linear}) {
        const auto m = build(sun_map(), interp);
        test::SphericalGrid g;
        g.frame = Frame::from_normal(Vec3(0, 0, 1));
        g.n_t = 64;
        g.n_phi = 128;
        g.sub = 16;
        const auto p = test::spherical_cell_probabilities(g, [&](Vec3 w) { return double(m->pdf_sa(w)); });
        double s = 0;
        for (double x : p) s += x;
        // Midpoint quadrature of a pdf with a sharp sun: 3e-3 is its resolution here.
        EXPECT_NEAR(s, 1.0, 3e-3) << int(interp);
        // Exactly, on the sampler's cells (pdf constant on each): sum of pdf x solid angle.
        double exact = 0;
        const uint32_t cx = m->cells_x(), cy = m->cells_y();
        for (uint32_t j = 0; j < cy; ++j) {
            const double z0 = -std::cos(k_pi_d * j / cy), z1 = -std::cos(k_pi_d * (j + 1) / cy);
            for (uint32_t i = 0; i < cx; ++i) {
                const double z = 0.5 * (z0 + z1), phi = k_pi_d * (1.0 - 2.0 * (i + 0.5) / cx);
                const double st = std::sqrt(1.0 - z * z);
                const Vec3 w(float(st * std::cos(phi)), float(st * std::sin(phi)), float(z));
                exact += double(m->pdf_sa(w)) * (2.0 * k_pi_d / cx) * (z1 - z0);
            }
        }
        EXPECT_NEAR(exact, 1.0, 1e-6) << int(interp);
    }
}

// Chi-square on the sampler's own grid, each cell split 2 x 2 in (phi, cos theta): the pdf is
// constant on every bin, so its probability is exactly pdf_sa(bin centre) x the bin's solid
// angle (no quadrature error at the sun's edges). Bins are found from the direction with
// Cycles' formula, independently of the sampler's locate(). Unrotated maps only.
test::Chi2Outcome aligned_chi2(const EnvironmentMap& m, uint64_t n, uint64_t seed) {
    const uint32_t cx = m.cells_x(), cy = m.cells_y();
    const uint32_t bx = 2 * cx, by = 2 * cy;
    auto row_z = [&](double j) { return -std::cos(k_pi_d * j / cy); };  // bottom edge of (fractional) row j
    std::vector<double> expected(size_t(bx) * by + 1, 0.0), observed(size_t(bx) * by + 1, 0.0);
    for (uint32_t j = 0; j < by; ++j) {
        // Bin rows: each cell row split at the midpoint of its cos-theta range.
        const double za = row_z(j / 2), zb = row_z(j / 2 + 1);
        const double z0 = (j % 2 == 0) ? za : 0.5 * (za + zb), z1 = (j % 2 == 0) ? 0.5 * (za + zb) : zb;
        for (uint32_t i = 0; i < bx; ++i) {
            const double u = (i + 0.5) / bx, z = 0.5 * (z0 + z1);
            const double phi = k_pi_d * (1.0 - 2.0 * u), st = std::sqrt(std::max(0.0, 1.0 - z * z));
            const Vec3 w(float(st * std::cos(phi)), float(st * std::sin(phi)), float(z));
            expected[size_t(j) * bx + i] = double(m.pdf_sa(w)) * (2.0 * k_pi_d / bx) * (z1 - z0) * double(n);
        }
    }
    Rng rng(seed, 1, 2);
    for (uint64_t k = 0; k < n; ++k) {
        const std::optional<EnvironmentSample> es = m.sample(rng.uniform2());
        if (!es) {
            observed.back() += 1.0;
            continue;
        }
        const Vec3 w = es->w;
        double u = 0.5 - std::atan2(double(w.y), double(w.x)) / (2.0 * k_pi_d);
        u -= std::floor(u);
        const uint32_t i = std::min(uint32_t(u * bx), bx - 1);
        const double z = double(w.z);
        uint32_t r = std::min(uint32_t((1.0 - std::acos(std::min(1.0, std::max(-1.0, z))) / k_pi_d) * cy), cy - 1);
        while (r > 0 && z < row_z(r)) --r;
        while (r + 1 < cy && z >= row_z(r + 1)) ++r;
        const uint32_t j = 2 * r + (z >= 0.5 * (row_z(r) + row_z(r + 1)) ? 1 : 0);
        observed[size_t(j) * bx + i] += 1.0;
    }
    return test::chi2_gof(observed, expected, 1e-5 * double(n));
}

TEST(EnvironmentMapChi2, SampledDirectionsFollowThePdf) {
    struct Case {
        const char* name;
        std::shared_ptr<const EnvironmentMap> m;
    };
    const Case cases[] = {
        {"linear", build(sun_map(), EnvInterpolation::Linear)},
        {"closest", build(sun_map(), EnvInterpolation::Closest)},
        {"mirror ball", build(sun_map(16, 16), EnvInterpolation::Linear, EnvProjection::MirrorBall)},
    };
    uint64_t seed = 900;
    for (const Case& c : cases) {
        ASSERT_TRUE(c.m) << c.name;
        const test::Chi2Outcome r = aligned_chi2(*c.m, 300000, ++seed);
        EXPECT_TRUE(r.pass) << c.name << ": " << r.message;
    }
}

TEST(EnvironmentMapChi2, RotatedMapAndOneTexelOnASphericalGrid) {
    // The generic spherical grid (not aligned with the map): cells cut by the pdf's edges are
    // integrated by quadrature, so these maps have no sharp sun.
    const float rot[3][3] = {{0.f, -1.f, 0.f}, {0.6f, 0.f, -0.8f}, {0.8f, 0.f, 0.6f}};  // orthonormal
    Image smooth(32, 16);
    for (uint32_t y = 0; y < 16; ++y)
        for (uint32_t x = 0; x < 32; ++x) smooth.set(x, y, Vec3(0.1f + float(x) / 8.f + float(y * y) / 16.f));
    struct Case {
        const char* name;
        std::shared_ptr<const EnvironmentMap> m;
    };
    const Case cases[] = {
        {"rotated", build(smooth, EnvInterpolation::Linear, EnvProjection::Equirectangular, nullptr, rot)},
        {"1x1", build(Image(1, 1, Vec3(2.f)), EnvInterpolation::Linear)},
    };
    uint64_t seed = 950;
    for (const Case& c : cases) {
        test::SphericalGrid g;
        g.frame = Frame::from_normal(Vec3(0, 0, 1));
        g.n_t = 32;
        g.n_phi = 64;
        g.sub = 24;
        const uint64_t n = 300000;
        const test::Chi2Outcome r = test::spherical_chi2(
            g,
            [&](Rng& rng, Vec3& d) {
                const std::optional<EnvironmentSample> es = c.m->sample(rng.uniform2());
                if (es) d = es->w;
                return es.has_value();
            },
            [&](Vec3 w) { return double(c.m->pdf_sa(w)); }, n, ++seed, nullptr, 5e-5 * double(n));
        EXPECT_TRUE(r.pass) << c.name << ": " << r.message;
    }
}

TEST(EnvironmentMap, SamplePdfAndInverseAgree) {
    const float rot[3][3] = {{0.f, -1.f, 0.f}, {0.6f, 0.f, -0.8f}, {0.8f, 0.f, 0.6f}};
    const std::shared_ptr<const EnvironmentMap> maps[] = {
        build(sun_map(), EnvInterpolation::Linear),
        build(sun_map(), EnvInterpolation::Closest, EnvProjection::Equirectangular, nullptr, rot),
        build(sun_map(16, 16), EnvInterpolation::Linear, EnvProjection::MirrorBall),
    };
    for (const auto& m : maps) {
        Rng rng(5, 6, 7);
        int pdf_mismatch = 0, uv_mismatch = 0, dir_mismatch = 0;
        const int n = 20000;
        for (int k = 0; k < n; ++k) {
            const Vec2 u = rng.uniform2();
            const std::optional<EnvironmentSample> es = m->sample(u);
            ASSERT_TRUE(es.has_value());
            const Vec3 w = es->w;
            const float pdf = es->pdf_sa;
            ASSERT_TRUE(is_finite(w) && std::fabs(length(w) - 1.f) < 1e-5f);
            if (std::fabs(m->pdf_sa(w) - pdf) > 1e-4f * pdf) ++pdf_mismatch;
            Vec2 u2;
            ASSERT_TRUE(m->invert(w, &u2));
            if (std::fabs(u2.x - u.x) > 1e-4f || std::fabs(u2.y - u.y) > 1e-4f) ++uv_mismatch;
            const std::optional<EnvironmentSample> back = m->sample(u2);
            ASSERT_TRUE(back.has_value());
            if (length(back->w - w) > 1e-3f) ++dir_mismatch;
        }
        // A sample exactly on a cell edge may be located in the neighbour: rare.
        EXPECT_LE(pdf_mismatch, n / 1000);
        EXPECT_LE(uv_mismatch, n / 1000);
        EXPECT_LE(dir_mismatch, n / 1000);
    }
}

TEST(EnvironmentMap, NonBlackDirectionsHavePositivePdf) {
    // A few isolated texels in a black map, bilinear: their light reaches into the neighbours'
    // cells, which must be sampled too (the cell-mean kernel, not only the floor).
    Image im(64, 32, Vec3(0.f));
    im.set(10, 20, Vec3(100.f));
    im.set(63, 31, Vec3(50.f));  // corner: wraps in u and v
    im.set(0, 0, Vec3(1.f, 0.f, 0.f));
    for (auto interp : {EnvInterpolation::Closest, EnvInterpolation::Linear}) {
        const auto m = build(im, interp);
        Rng rng(8, 9, 10);
        for (int k = 0; k < 200000; ++k) {
            const Vec3 w = random_dir(rng);
            if (max_comp(m->eval(w)) > 0.f) ASSERT_GT(m->pdf_sa(w), 0.f) << k;
        }
    }
}

TEST(EnvironmentMap, LargeMapsSampleOnBlocksOfTexels) {
    Image im(4100, 1030, Vec3(0.1f));  // 4.2M texels > k_max_cells
    for (uint32_t y = 500; y < 510; ++y)
        for (uint32_t x = 1000; x < 1010; ++x) im.set(x, y, Vec3(1e5f));
    const auto m = build(im, EnvInterpolation::Linear);
    ASSERT_TRUE(m);
    EXPECT_LE(uint64_t(m->cells_x()) * m->cells_y(), EnvironmentMap::k_max_cells);
    EXPECT_LT(m->cells_x(), 4100u);
    Rng rng(3, 3, 3);
    int hits = 0;
    for (int k = 0; k < 20000; ++k) {
        const std::optional<EnvironmentSample> es = m->sample(rng.uniform2());
        ASSERT_TRUE(es.has_value());
        const Vec3 w = es->w;
        ASSERT_NEAR(m->pdf_sa(w), es->pdf_sa, 1e-3f * es->pdf_sa);
        if (max_comp(m->eval(w)) > 100.f) ++hits;
    }
    // The blob holds 93 % of the power (100 texels of 2.1e-6 sr at 1e5 against 0.1 x 4 pi):
    // its blocks, which it fills but for their bilinear edges, must get nearly all samples.
    EXPECT_GT(hits, 20000 * 85 / 100);
    EXPECT_LT(hits, 20000 * 95 / 100);
}

// ---- The World light with a map ------------------------------------------------------------------------

LightDesc world_with(const EnvironmentMap* env, Vec3 scale = Vec3(1.f)) {
    LightDesc l;
    l.type = LightType::World;
    l.emission = scale;
    l.env = env;
    return l;
}

// Irradiance at a receiver with normal n from light sampling alone, with its standard error.
void irradiance(const LightDesc& l, Vec3 n, int samples, double* mean, double* se) {
    Rng rng(77, 78, 79);
    const LightSampleContext ctx{Vec3(0.f), n};
    double s = 0, s2 = 0;
    for (int k = 0; k < samples; ++k) {
        double v = 0;
        if (const std::optional<LightSample> sampled = sample_light(l, ctx, rng.uniform2())) {
            const LightSample& ls = *sampled;
            // Neighbouring cells differ little; a direction on a cell edge may read either.
            EXPECT_NEAR(light_pdf_sa(l, ctx, ls.wi, ls.dist), ls.pdf_sa, 1e-3f * ls.pdf_sa);
            const Vec3 e = light_eval(l, ctx.p, ls.wi, k_infinity);
            EXPECT_NEAR(e.x, ls.radiance.x, 1e-5f * std::max(1.f, e.x));
            v = double(ls.radiance.x) * std::max(0.f, dot(ls.wi, n)) / ls.pdf_sa;
        }
        s += v;
        s2 += v * v;
    }
    *mean = s / samples;
    *se = std::sqrt(std::max(0.0, s2 / samples - *mean * *mean) / samples);
}

TEST(EnvironmentWorld, ConstantMapGivesTheConstantWorldsIrradiance) {
    const auto m = build(Image(16, 8, Vec3(0.7f)), EnvInterpolation::Linear);
    LightDesc with_map = world_with(m.get());
    ASSERT_TRUE(finalize_light(with_map));
    LightDesc constant = world_with(nullptr, Vec3(0.7f));
    ASSERT_TRUE(finalize_light(constant));
    const Vec3 n = safe_normalize(Vec3(0.3f, -0.5f, 0.8f));
    double e, se;
    irradiance(with_map, n, 400000, &e, &se);
    EXPECT_NEAR(e, k_pi_d * 0.7, 4.0 * se + 1e-6) << "se " << se;
    // Radiance everywhere, selection power: the constant world's exactly.
    EXPECT_EQ(light_eval(with_map, Vec3(0.f), n, k_infinity).x, light_eval(constant, Vec3(0.f), n, k_infinity).x);
    EXPECT_NEAR(light_power(with_map, 3.f), light_power(constant, 3.f), 1e-5 * light_power(constant, 3.f));
}

TEST(EnvironmentWorld, ElevationGradientGivesItsClosedForm) {
    // L = a + b cos(theta) (closest texels, 512 rows): irradiance of an upward receiver is
    // a pi + b 2 pi / 3; the texel steps cost < 0.1 %.
    const uint32_t w = 8, h = 512;
    const float a = 0.4f, b = 1.2f;
    Image im(w, h);
    for (uint32_t y = 0; y < h; ++y) {
        const double theta = k_pi_d * (1.0 - (y + 0.5) / h);
        for (uint32_t x = 0; x < w; ++x) im.set(x, y, Vec3(float(a + b * std::cos(theta))));
    }
    const auto m = build(im, EnvInterpolation::Closest);
    LightDesc l = world_with(m.get(), Vec3(2.f));
    ASSERT_TRUE(finalize_light(l));
    double e, se;
    irradiance(l, Vec3(0, 0, 1), 400000, &e, &se);
    const double expected = 2.0 * (a * k_pi_d + b * 2.0 * k_pi_d / 3.0);
    EXPECT_NEAR(e, expected, 4.0 * se + 1e-3 * expected) << "se " << se;
}

TEST(EnvironmentWorld, LightInvertIsTheInverseOfSampleLight) {
    const auto m = build(sun_map(), EnvInterpolation::Linear);
    LightDesc l = world_with(m.get(), Vec3(1.5f));
    ASSERT_TRUE(finalize_light(l));
    Rng rng(4, 4, 4);
    const LightSampleContext ctx{Vec3(1.f, 2.f, 3.f), Vec3(0, 0, 1)};
    int bad = 0;
    for (int k = 0; k < 5000; ++k) {
        const Vec3 wi = random_dir(rng);
        Vec2 uv;
        ASSERT_TRUE(light_invert(l, ctx, wi, Vec3(0.f), Vec2{}, uv));
        const std::optional<LightSample> ls = sample_light(l, ctx, uv);
        if (!ls) {
            // Only where the map is black: the sample carries no energy.
            EXPECT_TRUE(is_black(light_eval(l, ctx.p, wi, k_infinity))) << k;
            continue;
        }
        if (length(ls->wi - wi) > 1e-3f) ++bad;
    }
    EXPECT_LE(bad, 5);
}

TEST(EnvironmentWorld, SameEmitterComparesTheMapContent) {
    const auto a = build(sun_map(), EnvInterpolation::Linear);
    const auto b = build(sun_map(), EnvInterpolation::Linear);
    Image other = sun_map();
    other.set(0, 0, Vec3(9.f));
    const auto c = build(other, EnvInterpolation::Linear);
    LightDesc la = world_with(a.get()), lb = world_with(b.get()), lc = world_with(c.get()), ln = world_with(nullptr);
    for (LightDesc* l : {&la, &lb, &lc, &ln}) ASSERT_TRUE(finalize_light(*l));
    EXPECT_TRUE(same_emitter(la, lb));
    EXPECT_FALSE(same_emitter(la, lc));
    EXPECT_FALSE(same_emitter(la, ln));
}

// ---- Bad maps --------------------------------------------------------------------------------------------

TEST(EnvironmentMapBadInput, NonFiniteNegativeAndHugePixels) {
    Image im = sun_map();
    const float nan = std::numeric_limits<float>::quiet_NaN(), inf = std::numeric_limits<float>::infinity();
    im.set(1, 1, Vec3(nan, 1.f, 1.f));
    im.set(2, 2, Vec3(inf, inf, -inf));
    im.set(3, 3, Vec3(-5.f, 1.f, 1.f));
    im.set(4, 4, Vec3(3.0e38f, 3.0e38f, 3.0e38f));
    EnvironmentMapReport rep;
    const auto m = build(im, EnvInterpolation::Linear, EnvProjection::Equirectangular, &rep);
    ASSERT_TRUE(m);
    EXPECT_EQ(rep.nonfinite_pixels, 4u);
    EXPECT_EQ(rep.negative_pixels, 1u);
    EXPECT_EQ(rep.clamped_pixels, 3u);
    LightDesc l = world_with(m.get(), Vec3(1e10f));
    ASSERT_TRUE(finalize_light(l));
    EXPECT_TRUE(std::isfinite(light_power(l, 10.f)));
    Rng rng(1, 1, 1);
    const LightSampleContext ctx{Vec3(0.f), Vec3(0, 0, 1)};
    for (int k = 0; k < 20000; ++k) {
        if (const std::optional<LightSample> sampled = sample_light(l, ctx, rng.uniform2())) {
            const LightSample& ls = *sampled;
            ASSERT_TRUE(is_finite(ls.wi) && std::isfinite(ls.pdf_sa) && ls.pdf_sa > 0.f);
            ASSERT_TRUE(is_finite(ensure_finite(ls.radiance)));
        }
        const Vec3 w = random_dir(rng);
        ASSERT_TRUE(std::isfinite(light_pdf_sa(l, ctx, w, k_infinity)));
    }
}

TEST(EnvironmentMapBadInput, ZeroMapDisablesTheWorldLight) {
    const auto m = build(Image(8, 4, Vec3(0.f)));
    ASSERT_TRUE(m);
    EXPECT_EQ(m->weight_sum(), 0.0);
    EXPECT_FALSE(m->sample({0.5f, 0.5f}).has_value());
    EXPECT_EQ(m->pdf_sa(Vec3(0, 0, 1)), 0.f);
    LightDesc l = world_with(m.get());
    EXPECT_FALSE(finalize_light(l));
}

TEST(EnvironmentMapBadInput, EmptyMapsAndBadRotations) {
    EnvironmentMapDesc d;
    EXPECT_EQ(EnvironmentMap::build(d, nullptr), nullptr);
    const Image im(1, 1, Vec3(1.f));
    const float bad[3][3] = {{2.f, 0.f, 0.f}, {0.f, 1.f, 0.f}, {0.f, 0.f, std::numeric_limits<float>::quiet_NaN()}};
    EnvironmentMapReport rep;
    const auto m = build(im, EnvInterpolation::Closest, EnvProjection::Equirectangular, &rep, bad);
    ASSERT_TRUE(m);
    EXPECT_TRUE(rep.rotation_repaired);
    EXPECT_NEAR(m->pdf_sa(Vec3(0, 0, 1)), 1.0 / (4.0 * k_pi_d), 1e-6);
    // Directions at the poles and the seam never give NaN.
    for (Vec3 w : {Vec3(0, 0, 1), Vec3(0, 0, -1), Vec3(-1, 0, 0), Vec3(-1, -0.f, 0)}) {
        EXPECT_TRUE(is_finite(m->eval(w)));
        Vec2 u;
        EXPECT_TRUE(m->invert(w, &u));
        EXPECT_TRUE(u.x >= 0.f && u.x < 1.f && u.y >= 0.f && u.y < 1.f);
    }
    for (Vec2 u : {Vec2{0.f, 0.f}, Vec2{0.99999994f, 0.99999994f}, Vec2{0.5f, 0.f}}) {
        const std::optional<EnvironmentSample> es = m->sample(u);
        ASSERT_TRUE(es.has_value());
        EXPECT_TRUE(is_finite(es->w) && std::isfinite(es->pdf_sa));
    }
}

}  // namespace
}  // namespace restir
