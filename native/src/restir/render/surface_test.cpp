// Tests of render/surface's shadow-terminator offset (terminator_lift, and spawn_shadow_ray's use
// of it): zero on flat triangles and at the corners, close to the height of the sphere a
// triangle's corner normals describe, mirrored from the back, mapped by the instance transform;
// shadow rays take all of it only for lights at or below the facet's horizon, and then may hit
// their own triangle (Cycles' rule).
#include <gtest/gtest.h>

#include <cmath>

#include "restir/core/math.h"
#include "restir/render/surface.h"
#include "restir/scene/scene.h"

namespace restir {
namespace {

// One triangle of a sphere of radius r around the origin: corners at polar angle `theta` from +z,
// 120 degrees apart, with the sphere's normals (a smooth-shaded low-poly sphere's cap).
Mesh sphere_triangle(float r, float theta, bool smooth = true) {
    Mesh m;
    for (int k = 0; k < 3; ++k) {
        const float phi = 2.f * k_pi * float(k) / 3.f;
        const Vec3 n(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi), std::cos(theta));
        m.positions.push_back(n * r);
        m.indices.push_back(uint32_t(k));
    }
    const Vec3 ng = safe_normalize(cross(m.positions[1] - m.positions[0], m.positions[2] - m.positions[0]));
    for (int k = 0; k < 3; ++k) m.corner_normals.push_back(smooth ? safe_normalize(m.positions[size_t(k)]) : ng);
    return m;
}

TEST(TerminatorLift, ZeroOnFlatTrianglesAndAtTheCorners) {
    const Transform id;
    const Vec3 up(0.f, 0.f, 1.f);
    const Mesh flat = sphere_triangle(1.f, 0.6f, false);
    EXPECT_EQ(length(terminator_lift(flat, 0, id, 1.f / 3, 1.f / 3, 1.f / 3, up)), 0.f);
    const Mesh m = sphere_triangle(1.f, 0.6f);
    EXPECT_LT(length(terminator_lift(m, 0, id, 1.f, 0.f, 0.f, up)), 1e-6f);
    EXPECT_LT(length(terminator_lift(m, 0, id, 0.f, 1.f, 0.f, up)), 1e-6f);
    Mesh none;  // no corner normals at all
    none.positions = m.positions;
    none.indices = m.indices;
    EXPECT_EQ(length(terminator_lift(none, 0, id, 1.f / 3, 1.f / 3, 1.f / 3, up)), 0.f);
}

TEST(TerminatorLift, CentreIsLiftedToTheCornersTangentPlanes) {
    const Transform id;
    const Vec3 up(0.f, 0.f, 1.f);
    for (float theta : {0.1f, 0.4f, 0.8f}) {
        const float r = 2.f;
        const Mesh m = sphere_triangle(r, theta);
        // The centre lies on the axis at r cos(theta), r sin^2(theta) below each corner's tangent
        // plane (the envelope, above half the parabola here); the interpolated normal (0, 0,
        // cos(theta)) is left unnormalised, as in Cycles. That clears the sphere itself.
        const float expect = r * std::sin(theta) * std::sin(theta) * std::cos(theta);
        const Vec3 lift = terminator_lift(m, 0, id, 1.f / 3, 1.f / 3, 1.f / 3, up);
        EXPECT_NEAR(lift.z, expect, 1e-4f * (1.f + expect)) << theta;
        EXPECT_GT(lift.z, r * (1.f - std::cos(theta)) * std::cos(theta)) << theta;
        EXPECT_LT(std::fabs(lift.x) + std::fabs(lift.y), 1e-4f) << theta;
    }
}

TEST(TerminatorLift, BackSideLiftsTowardsTheViewerAndTransformsApply) {
    const Mesh m = sphere_triangle(1.f, 0.5f);
    const Vec3 up(0.f, 0.f, 1.f);
    const Transform id;
    const Vec3 front = terminator_lift(m, 0, id, 0.2f, 0.3f, 0.5f, up);
    const Vec3 back = terminator_lift(m, 0, id, 0.2f, 0.3f, 0.5f, -up);
    EXPECT_GT(front.z, 0.f);
    EXPECT_LE(back.z, 0.f);  // seen from inside the shell: never lifted away from the viewer
    // Scale 3 and a rotation of 90 degrees about x: the lift scales and turns with the object.
    Transform t;
    t.m[0][0] = 3.f;
    t.m[0][1] = 0.f;
    t.m[0][2] = 0.f;
    t.m[1][0] = 0.f;
    t.m[1][1] = 0.f;
    t.m[1][2] = -3.f;
    t.m[2][0] = 0.f;
    t.m[2][1] = 3.f;
    t.m[2][2] = 0.f;
    const Vec3 ngw(0.f, -1.f, 0.f);  // +z of the object is -y of the world
    const Vec3 w = terminator_lift(m, 0, t, 0.2f, 0.3f, 0.5f, ngw);
    // The lift is made in object space and mapped like a direction: scaled by 3, z turned to -y.
    EXPECT_NEAR(w.y, -3.f * front.z, 1e-5f);
    EXPECT_NEAR(w.z, 3.f * front.y, 1e-5f);
    EXPECT_NEAR(w.x, 3.f * front.x, 1e-5f);
}

SurfacePoint smooth_point(Vec3 lift) {
    SurfacePoint sp;
    sp.p = Vec3(0.f, 0.f, 0.f);
    sp.ng = Vec3(0.f, 0.f, 1.f);
    sp.ns = safe_normalize(Vec3(0.5f, 0.f, 1.f));  // tilted towards +x, like a box's edge
    sp.lift = lift;
    sp.lift_cutoff = 0.1f;
    sp.instance = 7;
    sp.prim = 3;
    sp.offset = 1e-6f;
    return sp;
}

LightSample sample_towards(Vec3 target) {
    LightSample ls;
    ls.position = target;
    ls.dist = length(target);
    ls.wi = target * (1.f / ls.dist);
    ls.cos_light = 1.f;
    return ls;
}

TEST(TerminatorShadowRay, LiftedOnlyNearTheFacetHorizon) {
    const Vec3 lift(0.f, 0.f, 0.05f);
    const SurfacePoint sp = smooth_point(lift);
    // High above the facet: no lift, the own triangle skipped.
    Ray r = spawn_shadow_ray(sp, sample_towards(Vec3(0.f, 0.f, 10.f)));
    EXPECT_LT(r.org.z, 1e-3f);
    EXPECT_EQ(r.skip_instance[0], 7u);
    // Below the facet's horizon, above the shading normal's: the full lift, own triangle hittable,
    // and the ray aimed at the sampled point from the lifted origin.
    const Vec3 target(10.f, 0.f, -1.f);
    r = spawn_shadow_ray(sp, sample_towards(target));
    EXPECT_NEAR(r.org.z, 0.05f, 1e-4f);
    EXPECT_EQ(r.skip_instance[0], k_no_prim);
    const Vec3 end = r.org + r.dir * r.tfar;
    EXPECT_LT(length(end - target), 1e-3f);
    // Just above the facet's horizon (cos 0.05 < cutoff 0.1): half the lift, own triangle skipped.
    const Vec3 grazing = safe_normalize(Vec3(1.f, 0.f, 0.05f));
    r = spawn_shadow_ray(sp, sample_towards(grazing * 10.f));
    EXPECT_GT(r.org.z, 0.02f);
    EXPECT_LT(r.org.z, 0.03f);
    EXPECT_EQ(r.skip_instance[0], 7u);
    // The lift is off without a cutoff (flat or Geometry Offset 0).
    SurfacePoint off = sp;
    off.lift_cutoff = 0.f;
    r = spawn_shadow_ray(off, sample_towards(target));
    EXPECT_LT(std::fabs(r.org.z), 1e-3f);
    EXPECT_EQ(r.skip_instance[0], 7u);
}

}  // namespace
}  // namespace restir
