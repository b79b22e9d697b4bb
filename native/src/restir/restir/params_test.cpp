// Tests of restir/params: the width scaling of the spatial radius (effective_sampling_radius) and
// its sanitising.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "restir/restir/params.h"

namespace restir {
namespace {

TEST(SpatialRadius, ScalesWithNarrowImagesOnly) {
    SpatialResamplingParams p;  // 32 px for 1920 px
    EXPECT_FLOAT_EQ(effective_sampling_radius(p, 1920), 32.f);
    EXPECT_FLOAT_EQ(effective_sampling_radius(p, 3840), 32.f);  // wider images keep it
    EXPECT_FLOAT_EQ(effective_sampling_radius(p, 960), 16.f);
    EXPECT_FLOAT_EQ(effective_sampling_radius(p, 480), 8.f);
    EXPECT_FLOAT_EQ(effective_sampling_radius(p, 240), k_min_scaled_radius);  // 4 px
    EXPECT_FLOAT_EQ(effective_sampling_radius(p, 64), k_min_scaled_radius);
    // Never larger than the radius asked for, also when that is below the floor.
    p.sampling_radius = 2.f;
    EXPECT_FLOAT_EQ(effective_sampling_radius(p, 240), 2.f);
    p.sampling_radius = 0.f;  // spatial reuse off stays off
    EXPECT_FLOAT_EQ(effective_sampling_radius(p, 240), 0.f);
    // 0 = the radius as given at every width.
    p.sampling_radius = 32.f;
    p.radius_reference_width = 0.f;
    EXPECT_FLOAT_EQ(effective_sampling_radius(p, 240), 32.f);
}

TEST(SpatialRadius, SanitisedReferenceWidth) {
    for (float bad : {-5.f, std::numeric_limits<float>::quiet_NaN(), std::numeric_limits<float>::infinity()}) {
        RestirParams p;
        p.spatial.radius_reference_width = bad;
        sanitize_params(p);
        EXPECT_TRUE(std::isfinite(p.spatial.radius_reference_width) && p.spatial.radius_reference_width >= 0.f) << bad;
        const float r = effective_sampling_radius(p.spatial, 240);
        EXPECT_TRUE(std::isfinite(r) && r >= 0.f && r <= p.spatial.sampling_radius) << bad;
    }
}

}  // namespace
}  // namespace restir
