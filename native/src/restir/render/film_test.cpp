// Tests of render/film's light-group sums (LightGroupFilm), shared by the ReSTIR session's frame
// accumulation and Reference mode's film: per-group means, non-finite samples dropped, groups out
// of range ignored on add and black on read, and resize freeing the buffer.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "restir/render/film.h"

namespace restir {
namespace {

TEST(LightGroupFilm, MeansPerGroupOverACommonCount) {
    LightGroupFilm f;
    f.resize(2, 3);
    EXPECT_EQ(f.groups(), 3u);
    const Vec3 a[3] = {Vec3(1.f, 2.f, 3.f), Vec3(0.f), Vec3(4.f, 0.f, 0.f)};
    const Vec3 b[3] = {Vec3(3.f, 2.f, 1.f), Vec3(0.f), Vec3(0.f)};
    f.add_all(1, a);
    f.add_all(1, b);
    f.add(0, 1, Vec3(5.f));
    std::vector<float> rgb(6, -1.f);
    f.read(0, nullptr, 2, rgb.data());
    EXPECT_EQ(rgb[0], 0.f);
    EXPECT_FLOAT_EQ(rgb[3], 2.f);
    EXPECT_FLOAT_EQ(rgb[4], 2.f);
    EXPECT_FLOAT_EQ(rgb[5], 2.f);
    f.read(1, nullptr, 2, rgb.data());
    EXPECT_FLOAT_EQ(rgb[0], 2.5f);
    EXPECT_EQ(rgb[3], 0.f);
    f.read(2, nullptr, 2, rgb.data());
    EXPECT_FLOAT_EQ(rgb[3], 2.f);
}

TEST(LightGroupFilm, PerPixelCountsAndZeroCountReadBlack) {
    LightGroupFilm f;
    f.resize(2, 1);
    f.add(0, 0, Vec3(6.f));
    f.add(1, 0, Vec3(6.f));
    const uint32_t counts[2] = {3, 0};
    std::vector<float> rgb(6, -1.f);
    f.read(0, counts, 0, rgb.data());
    EXPECT_FLOAT_EQ(rgb[0], 2.f);
    EXPECT_EQ(rgb[3], 0.f);
}

TEST(LightGroupFilm, NonFiniteSamplesAndGroupsOutOfRangeAreDropped) {
    LightGroupFilm f;
    f.resize(1, 2);
    const float inf = std::numeric_limits<float>::infinity(), nan = std::nanf("");
    f.add(0, 0, Vec3(nan, inf, -inf));
    f.add(0, 7, Vec3(1.f));  // no group 7: ignored, no write past the buffer
    f.add(0, 0, Vec3(1.f));
    std::vector<float> rgb(3, -1.f);
    f.read(0, nullptr, 2, rgb.data());
    for (float v : rgb) EXPECT_TRUE(std::isfinite(v));
    EXPECT_FLOAT_EQ(rgb[0], 0.5f);
    f.read(5, nullptr, 2, rgb.data());
    EXPECT_EQ(rgb[0], 0.f);
    EXPECT_EQ(rgb[2], 0.f);
}

TEST(LightGroupFilm, ClearAndResizeToZero) {
    LightGroupFilm f;
    f.resize(4, 2);
    f.add(3, 1, Vec3(1.f));
    f.clear();
    std::vector<float> rgb(12, -1.f);
    f.read(1, nullptr, 1, rgb.data());
    EXPECT_EQ(rgb[9], 0.f);
    f.resize(4, 0);
    EXPECT_EQ(f.groups(), 0u);
    f.add(0, 0, Vec3(1.f));  // ignored
}

TEST(Film, LightGroupsFollowTheFilmsSampleCount) {
    Film film(2, 1);
    film.enable_light_groups(2);
    PixelSample s;
    s.rgb = Vec3(1.f);
    const Vec3 g[2] = {Vec3(1.f), Vec3(0.f)};
    film.add(0, s);
    film.add_groups(0, g);
    film.add(0, s);
    const Vec3 h[2] = {Vec3(0.f), Vec3(1.f)};
    film.add_groups(0, h);
    std::vector<float> rgb(6, -1.f);
    film.read_light_group(0, rgb.data());
    EXPECT_FLOAT_EQ(rgb[0], 0.5f);
    EXPECT_EQ(rgb[3], 0.f);  // pixel 1 has no samples
    film.read_light_group(9, rgb.data());
    EXPECT_EQ(rgb[0], 0.f);
    film.enable_light_groups(0);
    film.read_light_group(0, rgb.data());
    EXPECT_EQ(rgb[1], 0.f);
}

}  // namespace
}  // namespace restir
