// Light configurations and helpers shared by the light tests (light_test.cpp,
// light_irradiance_test.cpp): one receiver per configuration, ray-light hits and the
// spherical grid of the chi-square tests.
#pragma once

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "restir/core/math.h"
#include "restir/core/rng.h"
#include "restir/core/sampling.h"
#include "restir/core/sanitize.h"
#include "restir/scene/light.h"

#include "restir/core/chi2_test.h"

namespace restir {
namespace light_test {

constexpr float k_nan = std::numeric_limits<float>::quiet_NaN();
constexpr float k_inf = std::numeric_limits<float>::infinity();

// ---- Light configurations -----------------------------------------------------------------------------

struct Config {
    Config(std::string n, const LightDesc& l) : name(std::move(n)), light(l) {}
    std::string name;
    LightDesc light;
    Vec3 centre;                   // for receivers and the grid axis
    float bound = 1.f;             // bounding-sphere radius around `centre`
    bool one_sided = false;        // receivers must be on the +direction side
    float cone_cos = -2.f;         // SPOT: receivers within this cone around the axis (lit ones)
    bool distant = false;          // SUN / WORLD
    bool use_normal = true;        // WORLD: sample with the receiver normal (cosine) or without (sphere)
    bool float_cone_case = false;  // SUN with 1 - cos(half) ~ 1e-5: tested on its own (see below)
};

inline LightDesc finalized(LightDesc l) {
    EXPECT_TRUE(finalize_light(l));
    return l;
}

inline LightDesc point_light(float radius, bool soft, Vec3 pos = Vec3(0.3f, -0.2f, 1.0f)) {
    LightDesc l;
    l.type = LightType::Point;
    l.position = pos;
    l.radius = radius;
    l.soft_falloff = soft;
    l.emission = Vec3(10.f);
    return finalized(l);
}

inline LightDesc spot_light(float radius, float half_angle, float blend) {
    LightDesc l;
    l.type = LightType::Spot;
    l.position = Vec3(0.f, 0.f, 2.f);
    l.direction = Vec3(0.f, 0.f, -1.f);
    l.radius = radius;
    l.soft_falloff = false;
    l.spot_half_angle = half_angle;
    l.spot_blend = blend;
    l.emission = Vec3(10.f);
    return finalized(l);
}

inline LightDesc rect_light(Vec3 u, Vec3 v, Vec3 dir = Vec3(0.f, 0.f, -1.f)) {
    LightDesc l;
    l.type = LightType::Rect;
    l.position = Vec3(0.1f, 0.2f, 1.5f);
    l.direction = dir;
    l.axis_u = u;
    l.axis_v = v;
    l.emission = Vec3(2.f);
    return finalized(l);
}

inline LightDesc disk_light(Vec3 u, Vec3 v) {
    LightDesc l = rect_light(u, v);
    l.type = LightType::Disk;
    return finalized(l);
}

inline LightDesc sun_light(float half_angle, Vec3 dir = safe_normalize(Vec3(0.2f, 0.1f, -1.f))) {
    LightDesc l;
    l.type = LightType::Sun;
    l.direction = dir;
    l.sun_half_angle = half_angle;
    l.emission = Vec3(3.f);
    return finalized(l);
}

inline LightDesc triangle_light(Vec3 a, Vec3 b, Vec3 c) {
    LightDesc l;
    l.type = LightType::Triangle;
    l.position = a;
    l.axis_u = b - a;
    l.axis_v = c - a;
    l.emission = Vec3(1.5f);
    return finalized(l);
}

inline LightDesc world_light() {
    LightDesc l;
    l.type = LightType::World;
    l.emission = Vec3(0.7f);
    return finalized(l);
}

inline std::vector<Config> non_delta_configs() {
    std::vector<Config> c;
    {
        Config k{"point sphere r=0.4", point_light(0.4f, false)};
        k.centre = k.light.position;
        k.bound = 0.4f;
        c.push_back(k);
    }
    {
        Config k{"point soft-falloff disk r=0.4", point_light(0.4f, true)};
        k.centre = k.light.position;
        k.bound = 0.4f;
        c.push_back(k);
    }
    {
        Config k{"spot sphere r=0.3", spot_light(0.3f, 1.2f, 0.2f)};
        k.centre = k.light.position;
        k.bound = 0.3f;
        k.cone_cos = std::cos(1.f);
        c.push_back(k);
    }
    {
        // 0.6 x 0.3, rotated 45 degrees about its normal.
        Config k{"rect 0.6x0.3 rotated", rect_light(Vec3(0.2121f, 0.2121f, 0.f), Vec3(-0.1061f, 0.1061f, 0.f))};
        k.centre = k.light.position;
        k.bound = length(k.light.axis_u) + length(k.light.axis_v);
        k.one_sided = true;
        c.push_back(k);
    }
    {
        Config k{"disk r=0.5", disk_light(Vec3(0.5f, 0.f, 0.f), Vec3(0.f, 0.5f, 0.f))};
        k.centre = k.light.position;
        k.bound = 0.5f;
        k.one_sided = true;
        c.push_back(k);
    }
    {
        Config k{"ellipse 0.6x0.2 tilted", disk_light(Vec3(0.6f, 0.f, 0.f), Vec3(0.f, 0.2f * 0.8f, 0.2f * 0.6f))};
        k.centre = k.light.position;
        k.bound = 0.6f;
        k.one_sided = true;
        c.push_back(k);
    }
    {
        // Spread 70 degrees: the sampled window depends on the receiver (sheared axes too).
        LightDesc l = rect_light(Vec3(0.5f, 0.1f, 0.f), Vec3(-0.05f, 0.35f, 0.f));
        l.spread = 1.2217305f;
        Config k{"rect with spread 70deg", finalized(l)};
        k.centre = k.light.position;
        k.bound = length(k.light.axis_u) + length(k.light.axis_v);
        k.one_sided = true;
        k.cone_cos = std::cos(0.8f * 0.5f * l.spread);  // receivers the spread cone reaches
        c.push_back(k);
    }
    {
        LightDesc l = disk_light(Vec3(0.5f, 0.f, 0.f), Vec3(0.f, 0.5f, 0.f));
        l.spread = 0.6981317f;  // 40 degrees
        Config k{"disk with spread 40deg", finalized(l)};
        k.centre = k.light.position;
        k.bound = 0.5f;
        k.one_sided = true;
        k.cone_cos = std::cos(0.8f * 0.5f * l.spread);
        c.push_back(k);
    }
    {
        const Vec3 a(0.f, 0.f, 1.f), b(0.8f, 0.1f, 1.2f), cc(0.2f, 0.7f, 0.9f);
        Config k{"triangle", triangle_light(a, b, cc)};
        k.centre = (a + b + cc) * (1.f / 3.f);
        k.bound = std::max({length(a - k.centre), length(b - k.centre), length(cc - k.centre)});
        c.push_back(k);
    }
    {
        Config k{"sun half-angle 0.1", sun_light(0.1f)};
        k.distant = true;
        c.push_back(k);
    }
    {
        Config k{"sun half-angle 0.00459 (Blender default)", sun_light(0.00459f)};
        k.distant = true;
        k.float_cone_case = true;
        c.push_back(k);
    }
    {
        Config k{"world, cosine sampling", world_light()};
        k.distant = true;
        c.push_back(k);
    }
    {
        Config k{"world, no normal", world_light()};
        k.distant = true;
        k.use_normal = false;
        c.push_back(k);
    }
    return c;
}

// A receiver that sees the whole light: outside its bounding sphere, in front of one-sided lights.
inline LightSampleContext random_receiver(const Config& k, Rng& rng) {
    LightSampleContext ctx;
    ctx.n = safe_normalize(sample_uniform_sphere(rng.uniform2()));
    if (k.distant) {
        ctx.p = Vec3(rng.uniform() * 4.f - 2.f, rng.uniform() * 4.f - 2.f, rng.uniform() * 4.f - 2.f);
        if (k.light.type == LightType::Sun) ctx.n = -k.light.direction;
        if (!k.use_normal) ctx.n = Vec3(0.f);
        return ctx;
    }
    for (;;) {
        Vec3 d = sample_uniform_sphere(rng.uniform2());
        if (k.one_sided && dot(d, k.light.direction) < 0.25f) continue;
        // Two-sided flat lights (triangles) seen edge-on subtend a sliver the test grids cannot
        // resolve: keep receivers off the light's plane, as for the one-sided ones.
        if (k.light.type == LightType::Triangle && std::fabs(dot(d, k.light.direction)) < 0.25f) continue;
        if (dot(d, k.light.direction) < k.cone_cos) continue;
        const float dist = k.bound * (1.3f + 3.f * rng.uniform());
        ctx.p = k.centre + d * dist;
        return ctx;
    }
}

// Möller-Trumbore in double, for the triangle light (the only type intersect_light() leaves to Embree).
inline bool hit_triangle(const LightDesc& l, Vec3 o, Vec3 d, float& t_out) {
    const double e1[3] = {l.axis_u.x, l.axis_u.y, l.axis_u.z}, e2[3] = {l.axis_v.x, l.axis_v.y, l.axis_v.z};
    const double dd[3] = {d.x, d.y, d.z};
    const double p[3] = {dd[1] * e2[2] - dd[2] * e2[1], dd[2] * e2[0] - dd[0] * e2[2], dd[0] * e2[1] - dd[1] * e2[0]};
    const double det = e1[0] * p[0] + e1[1] * p[1] + e1[2] * p[2];
    if (std::fabs(det) < 1e-14) return false;
    const double s[3] = {o.x - l.position.x, o.y - l.position.y, o.z - l.position.z};
    const double u = (s[0] * p[0] + s[1] * p[1] + s[2] * p[2]) / det;
    if (u < 0.0 || u > 1.0) return false;
    const double q[3] = {s[1] * e1[2] - s[2] * e1[1], s[2] * e1[0] - s[0] * e1[2], s[0] * e1[1] - s[1] * e1[0]};
    const double v = (dd[0] * q[0] + dd[1] * q[1] + dd[2] * q[2]) / det;
    if (v < 0.0 || u + v > 1.0) return false;
    const double t = (e2[0] * q[0] + e2[1] * q[1] + e2[2] * q[2]) / det;
    if (!(t > 0.0)) return false;
    t_out = float(t);
    return true;
}

// Where (and whether) direction wi from the receiver reaches the light's surface.
inline bool light_hit(const LightDesc& l, const LightSampleContext& ctx, Vec3 wi, float& dist) {
    switch (l.type) {
        case LightType::Sun:
        case LightType::World:
            dist = k_infinity;
            return true;
        case LightType::Triangle:
            return hit_triangle(l, ctx.p, wi, dist);
        default:
            dist = intersect_light(l, ctx.p, wi, 0.f, k_infinity);
            return dist > 0.f;
    }
}

// The solid-angle density of direction wi, as the renderer would evaluate it for a BSDF-sampled hit.
inline double direction_pdf(const LightDesc& l, const LightSampleContext& ctx, Vec3 wi) {
    float dist;
    if (!light_hit(l, ctx, wi, dist)) return 0.0;
    return double(light_pdf_sa(l, ctx, wi, dist));
}

inline test::SphericalGrid grid_for(const Config& k, const LightSampleContext& ctx) {
    test::SphericalGrid g;
    if (k.light.type == LightType::Sun) {
        g.frame = Frame::from_normal(-k.light.direction);
        g.t_max = 1.3 * (1.0 - std::cos(double(k.light.sun_half_angle)));
    } else if (k.light.type == LightType::World) {
        g.frame = Frame::from_normal(k.use_normal ? ctx.n : Vec3(0.f, 0.f, 1.f));
        g.t_max = 2.0;
        g.n_t = 33;
    } else if ((k.light.type == LightType::Point || k.light.type == LightType::Spot) && k.light.radius > 0.f) {
        // Sphere or facing disk: the support is a cone around the centre; put the grid's edge on it.
        const Vec3 to_c = k.centre - ctx.p;
        const double d2 = length_sq(to_c), r2 = double(k.light.radius) * k.light.radius;
        const double s2 = k.light.soft_falloff ? r2 / (r2 + d2) : r2 / d2;
        g.frame = Frame::from_normal(safe_normalize(to_c));
        g.t_max = s2 / (1.0 + std::sqrt(1.0 - s2));
    } else {
        const Vec3 to_c = k.centre - ctx.p;
        const double d = length(to_c);
        const double s2 = std::min(1.0, double(k.bound) * k.bound / (d * d));
        g.frame = Frame::from_normal(safe_normalize(to_c));
        g.t_max = std::min(2.0, 1.02 * s2 / (1.0 + std::sqrt(1.0 - s2)));
    }
    return g;
}

}  // namespace light_test
}  // namespace restir
