// Light identity across scenes (same_emitter) and the power estimates light selection weighs
// lights by (light_power): split from light.cpp, which samples and evaluates the lights.
#include <algorithm>
#include <cmath>

#include "restir/scene/environment.h"
#include "restir/scene/light.h"

namespace restir {

namespace {

bool same_tex_emission(const TriangleEmission* a, const TriangleEmission* b) {
    if (a == b) return true;
    if (!a || !b) return false;
    auto eq2 = [](Vec2 u, Vec2 v) { return u.x == v.x && u.y == v.y; };
    return a->texture_hash == b->texture_hash && a->ref.extension == b->ref.extension &&
           a->ref.interpolation == b->ref.interpolation &&
           std::equal(a->ref.uv_map, a->ref.uv_map + 6, b->ref.uv_map) && eq2(a->uv0, b->uv0) && eq2(a->uv1, b->uv1) &&
           eq2(a->uv2, b->uv2) && a->scale.x == b->scale.x && a->scale.y == b->scale.y && a->scale.z == b->scale.z;
}

}  // namespace

bool same_emitter(const LightDesc& a, const LightDesc& b) {
    auto eq = [](const Vec3& u, const Vec3& v) { return u.x == v.x && u.y == v.y && u.z == v.z; };
    return a.type == b.type && a.enabled == b.enabled && eq(a.position, b.position) && eq(a.direction, b.direction) &&
           eq(a.axis_u, b.axis_u) && eq(a.axis_v, b.axis_v) && eq(a.emission, b.emission) && a.radius == b.radius &&
           a.soft_falloff == b.soft_falloff && a.spot_half_angle == b.spot_half_angle && a.spread == b.spread &&
           a.spot_blend == b.spot_blend && a.spot_square == b.spot_square && a.sun_half_angle == b.sun_half_angle &&
           a.cast_shadow == b.cast_shadow && a.diffuse_factor == b.diffuse_factor &&
           a.specular_factor == b.specular_factor && a.light_sets == b.light_sets && a.shadow_sets == b.shadow_sets &&
           (a.env ? a.env->hash() : 0) == (b.env ? b.env->hash() : 0) && (a.env == nullptr) == (b.env == nullptr) &&
           same_tex_emission(a.tex_emission, b.tex_emission);
}

static double light_power_of_shape(const LightDesc& l, float scene_radius);

double light_power(const LightDesc& l, float scene_radius) {
    if (!l.enabled) return 0.0;
    if (l.ies) return light_power_of_shape(l, scene_radius) * double(l.ies->mean());
    return light_power_of_shape(l, scene_radius);
}

static double light_power_of_shape(const LightDesc& l, float scene_radius) {
    constexpr double k_pi_d = 3.14159265358979323846;
    const double lum = std::max(0.0, double(channel_mean(l.emission)));
    const double r = std::max(double(scene_radius), 1e-6);
    switch (l.type) {
        case LightType::Point:
            return 4.0 * k_pi_d * lum;
        case LightType::Spot:
            return 4.0 * k_pi_d * lum * std::max(0.5 * (1.0 - double(l.cos_spot)), 1e-4);
        case LightType::Rect:
        case LightType::Disk:
            return k_pi_d * double(l.area) * lum;
        case LightType::Triangle:
            return 2.0 * k_pi_d * double(l.area) * lum;
        case LightType::Sun:
            return lum * k_pi_d * r * r;
        case LightType::World:
            // Irradiance of a disk facing a constant sky (k_pi_d L) times the scene's cross-section;
            // for a map, k_pi_d L becomes a quarter of the radiance integral (the same for a constant map).
            if (l.env)
                return std::max(0.0, double(channel_mean(l.emission * l.env->integral()))) * 0.25 * k_pi_d * r * r;
            return k_pi_d * lum * k_pi_d * r * r;
    }
    return 0.0;
}

}  // namespace restir
