// Light descriptions and per-type sampling. Every light is sampled from a 2-D uniform number
// u in [0,1)^2 ("primary sample space", RTXDI's uv domain: docs/rtxdi-notes.md, Primary sample
// space): the same (light, u) pair can be re-created at any receiver, which is what reservoir
// reuse stores.
//
// Units (docs/units.md): POINT/SPOT emission = radiant intensity I [W/sr]; RECT/DISK/TRIANGLE/
// WORLD emission = radiance L [W/(m^2 sr)]; SUN emission = irradiance E [W/m^2] at normal
// incidence. These reproduce Cycles' conversions.
//
// Inside a light's radius, as in Cycles (kernel/light/point.h): a soft-falloff point light stays the
// disk through its centre facing the receiver (sampled and hit alike); a receiver inside a sphere
// light is lit from every direction (cosine-hemisphere directions to the sphere's far side) and
// a camera inside sees its emission.
//
// Triangles are sampled as Cycles does: uniformly in solid angle (Arvo's spherical triangles) when
// the triangle's longest edge exceeds its plane's distance to the receiver, else uniformly by area
// (RTXDI's mapping). The uv of a solid-angle sample depends on the receiver, which reuse allows: a
// reused (light, uv) is re-created with the receiving pixel's own mapping and density.
//
// Deviations from Cycles, on purpose:
// - Area and disk lights are sampled uniformly by area (as RTXDI does), not with
//   spherical-rectangle sampling; MIS with the BSDF keeps the reference integrator's variance low.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <optional>

#include "restir/core/math.h"
#include "restir/scene/ies.h"
#include "restir/scene/texture.h"

namespace restir {

enum class LightType : uint32_t {
    Point = 0,     // sphere of `radius` (0 = delta), or with soft_falloff a disk facing the receiver
    Spot = 1,      // point/sphere light with a smoothstep cone
    Rect = 2,      // one-sided parallelogram, emits towards +direction
    Disk = 3,      // one-sided disk / ellipse
    Sun = 4,       // distant light in a cone of sun_half_angle (0 = delta direction)
    Triangle = 5,  // emissive mesh triangle, two-sided (Cycles' emission shader)
    World = 6,     // environment: constant radiance, or emission x an environment map
};

class EnvironmentMap;

// The image texture of an emissive triangle (its material's emission_tex): radiance at a point
// of the triangle = scale x the texture at the point's UV. Owned by the Scene.
struct TriangleEmission {
    const Texture* texture = nullptr;
    TextureRef ref;             // extension, interpolation, UV mapping
    Vec2 uv0, uv1, uv2;         // the corners' mesh UVs (vertex 0, 1, 2)
    Vec3 scale;                 // the material's emission (strength x Mix weight)
    uint64_t texture_hash = 0;  // of the texels: same_emitter() across Scenes
    // b: barycentrics of vertices 1 and 2 (light sample space and Embree's hit u, v alike).
    Vec3 radiance(Vec2 b) const {
        const float w = 1.f - b.x - b.y;
        const Vec2 uv{uv0.x * w + uv1.x * b.x + uv2.x * b.y, uv0.y * w + uv1.y * b.x + uv2.y * b.y};
        return scale * texture_lookup(*texture, ref, uv);
    }
};

struct LightDesc {
    LightType type = LightType::Point;
    Vec3 position;             // POINT/SPOT/RECT/DISK centre; TRIANGLE: vertex 0
    Vec3 direction{0, 0, -1};  // unit. RECT/DISK emitting normal; SPOT axis; SUN travel direction;
                               // TRIANGLE geometric normal (filled at commit)
    Vec3 axis_u, axis_v;       // RECT/DISK half-extent vectors; TRIANGLE edges v1-v0, v2-v0;
                               // SPOT object X/Y axes divided by the Z scale (cone shape)
    Vec3 emission;             // I, L or E (see header)
    float radius = 0.f;        // POINT/SPOT sphere radius
    bool soft_falloff = true;
    float spot_half_angle = 0.785398f;
    float spot_blend = 0.15f;
    bool spot_square = false;
    float sun_half_angle = 0.f;
    // RECT/DISK: Blender's Spread (full angle, radians; pi = a plain Lambertian emitter). Below
    // pi the radiance falls off with the angle to the normal as Cycles' soft-box grid model.
    float spread = 3.14159265f;
    bool visible_camera = true;
    bool cast_shadow = true;
    float diffuse_factor = 1.f;
    float specular_factor = 1.f;
    int64_t key = 0;        // stable identity
    int32_t group = -1;     // light group (index into the view layer's lightgroups), -1 = none;
                            // TRIANGLE: its instance's; WORLD: Scene::set_world_group's
    uint32_t instance = 0;  // TRIANGLE: instance and primitive it came from
    uint32_t prim = 0;
    // Light and shadow linking (Blender's light_set_membership / shadow_set_membership; all bits
    // = no linking): the light reaches a surface whose receiver set is s only if bit s of
    // light_sets is on, and an object of blocker set b shadows it only if bit b of shadow_sets
    // is on (export/linking.py builds both as Blender's depsgraph does). TRIANGLE: its instance's.
    uint64_t light_sets = ~uint64_t(0);
    uint64_t shadow_sets = ~uint64_t(0);
    // WORLD: radiance = emission x env->eval(direction), sampled by the map (environment.h); null
    // for a constant world (cosine-hemisphere sampling). Owned by the Scene, which outlives it.
    const EnvironmentMap* env = nullptr;
    // TRIANGLE with a textured emission: the radiance varies over the triangle, `emission` is
    // its mean (the light's power for selection). Owned by the Scene, null otherwise.
    const TriangleEmission* tex_emission = nullptr;
    // POINT/SPOT/RECT/DISK: an IES profile (scene/ies.h) that scales the radiance by direction,
    // or null.
    // ies_profile is its index in the Scene (Scene::add_ies; -1 = none), resolved by add_light;
    // ies_x/y/z are the light object's world axes with their scale, so that a world direction d
    // is (dot(d, ies_x), dot(d, ies_y), dot(d, ies_z)) in the object space the profile is read in.
    int32_t ies_profile = -1;
    const IesProfile* ies = nullptr;
    Vec3 ies_x{1.f, 0.f, 0.f}, ies_y{0.f, 1.f, 0.f}, ies_z{0.f, 0.f, 1.f};

    // Derived at commit (finalize_light()).
    float area = 0.f;               // RECT/DISK/TRIANGLE area; POINT/SPOT pi r^2 of the disk
    float cos_spot = 0.f;           // cos(spot_half_angle)
    float spot_smooth = 0.f;        // 1 / ((1 - cos_spot) * blend), or 0 for a hard edge
    float sun_cos_max = 1.f;        // cos(sun_half_angle)
    float sun_one_minus_cos = 0.f;  // 1 - cos(sun_half_angle), exact for tiny suns
    float spread_tan_half = 0.f;    // tan(spread / 2); spread_norm = 0: no spread attenuation
    float spread_norm = 0.f;
    Vec3 radiance;  // radiance of the emitting surface for shaped lights
    bool enabled = true;
};

// Validates a light and fills the derived fields. Returns false (and leaves `enabled` false)
// for lights that cannot contribute: non-finite parameters, zero area, zero emission.
bool finalize_light(LightDesc& l);

// The receiver a light is sampled for.
struct LightSampleContext {
    Vec3 p;  // receiver position
    Vec3 n;  // shading normal; zero vector if none (e.g. camera)
    // The receiver's light-linking set as a bit (1 << receiver set; set 0 = not linked).
    uint64_t receiver = 1;
};

// Light linking: whether the light illuminates the context's receiver at all. Sampling ignores
// it (a linked-out light is a candidate of zero contribution), the contribution does not.
inline bool light_reaches(const LightDesc& l, const LightSampleContext& ctx) {
    return (l.light_sets & ctx.receiver) != 0;
}

// Shadow linking: the light's shadows are linked, so a BSDF ray that hits an object in front of
// it may have passed an object that casts no shadow from it. The renderers sample such a light
// only by light sampling (MIS weight 1), which stays unbiased without tracing on past blockers.
inline bool light_shadow_linked(const LightDesc& l) { return l.shadow_sets != ~uint64_t(0); }

// The IES factor of a light towards the world direction n (from the light towards the receiver;
// for a sphere light its surface normal at the point, as Cycles' shader normal); 1 without one.
// Area lights read it towards the receiver too (measured against Cycles: not a constant).
inline float ies_factor(const LightDesc& l, Vec3 n) {
    if (!l.ies) return 1.f;
    return l.ies->eval(Vec3(dot(n, l.ies_x), dot(n, l.ies_y), dot(n, l.ies_z)));
}

struct LightSample {
    Vec3 wi;             // unit direction receiver -> light
    float dist = 0.f;    // distance to the sampled point (INF for distant lights)
    Vec3 position;       // sampled point on the light (for distant lights: far point along wi)
    Vec3 radiance;       // emitted radiance towards the receiver (delta: I/d^2 or E)
    float pdf_sa = 0.f;  // solid-angle density of wi given u; 1 for delta lights
    bool delta = false;
    float cos_light = 1.f;                // |cos| between wi and the light's surface normal (1 if none)
    uint32_t instance = 0xffffffffu;      // TRIANGLE: the emissive triangle sampled (shadow rays skip
    uint32_t prim = 0xffffffffu;          //   it); 0xffffffff otherwise
    uint64_t shadow_sets = ~uint64_t(0);  // the light's (shadow rays skip objects of other sets)
};

constexpr float k_infinity = 3.0e38f;

// Samples the light for a receiver: nothing when the sample carries no energy (pbrt-v4's
// Light::SampleLi returns an optional in the same way).
std::optional<LightSample> sample_light(const LightDesc& l, const LightSampleContext& ctx, Vec2 u);

// Solid-angle density that sample_light() would have for direction wi hitting the light at
// `hit` (dist along wi). 0 for delta lights.
float light_pdf_sa(const LightDesc& l, const LightSampleContext& ctx, Vec3 wi, float dist);

// Radiance leaving the light towards `origin` along -wi, for a ray that hit the light at distance
// dist (or, for SUN/WORLD, a ray that escaped in direction wi). Used for BSDF-sampled hits and
// camera rays.
Vec3 light_eval(const LightDesc& l, Vec3 origin, Vec3 wi, float dist);

// Spread attenuation of a RECT/DISK light leaving at cos_l to its normal (Cycles'
// area_light_spread_attenuation: the share of a soft-box grid's opening seen at that angle,
// normalised so the light's power does not change with its spread); 1 without spread.
inline float spread_attenuation(const LightDesc& l, float cos_l) {
    if (l.spread_norm <= 0.f) return 1.f;
    if (!(cos_l > 0.f)) return 0.f;
    const float tan_a = std::sqrt(std::max(0.f, 1.f - cos_l * cos_l)) / cos_l;
    return std::max((l.spread_tan_half - tan_a) * l.spread_norm, 0.f);
}

// Radiance of an emissive triangle at barycentrics b (of vertices 1 and 2): its texture there,
// or its constant radiance.
inline Vec3 triangle_radiance(const LightDesc& l, Vec2 b) {
    return l.tex_emission ? l.tex_emission->radiance(b) : l.radiance;
}

// Intersects a ray with the shape of an analytic POINT/SPOT/RECT/DISK light. Returns the
// distance in (tmin, tmax) or a negative number.
float intersect_light(const LightDesc& l, Vec3 org, Vec3 dir, float tmin, float tmax);
// World-space box around the shape intersect_light() hits (POINT/SPOT sphere, RECT/DISK quad).
void light_shape_bounds(const LightDesc& l, Vec3& lo, Vec3& hi);

// Inverse of sample_light: the primary-sample uv that sample_light(l, ctx, uv) maps to the
// direction wi (hitting the light at `hit`; for TRIANGLE, `bary` are the hit's barycentrics of
// vertices 1 and 2). Returns false for delta lights and directions the light cannot produce.
// Used to turn BSDF-sampled hits into reservoir samples.
bool light_invert(const LightDesc& l, const LightSampleContext& ctx, Vec3 wi, Vec3 hit, Vec2 bary, Vec2& uv);

// Approximate emitted power (mean over RGB) used for light selection. Any positive value
// keeps the estimator unbiased; closer to the true flux is lower variance.
double light_power(const LightDesc& l, float scene_radius);

// True if two lights emit identically (same shape, placement, emission and shadow settings):
// a sample (light, uv) has the same target on either, so reuse across frames keeps its meaning.
// Exact comparison; the identity fields (key, instance, prim) are ignored.
bool same_emitter(const LightDesc& a, const LightDesc& b);

inline bool light_is_infinite(const LightDesc& l) { return l.type == LightType::Sun || l.type == LightType::World; }
inline bool light_is_intersectable(const LightDesc& l) {
    return (l.type == LightType::Point || l.type == LightType::Spot)
               ? l.radius > 0.f
               : (l.type == LightType::Rect || l.type == LightType::Disk);
}

}  // namespace restir
