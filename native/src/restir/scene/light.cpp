// Per-type light sampling, pdfs, evaluation and power: the one place that switches on LightType.
// Formulas: pbrt-v4 §12 (sphere cone sampling), RTXDI PolymorphicLight.hlsli (uniform-area
// sampling of triangles/rects/disks in the uv domain), Cycles' light units (docs/units.md).
#include "restir/scene/light.h"

#include <algorithm>
#include <cmath>

#include "restir/core/sampling.h"
#include "restir/core/sanitize.h"
#include "restir/scene/environment.h"

namespace restir {

namespace {

Vec3 clamp_emission(Vec3 e) {
    // Negative or non-finite components carry no usable energy (docs/units.md, S13/S14).
    auto c = [](float v) { return (is_finite(v) && v > 0.f) ? v : 0.f; };
    return {c(e.x), c(e.y), c(e.z)};
}

float smoothstep01(float t) {
    t = clampf(t, 0.f, 1.f);
    return t * t * (3.f - 2.f * t);
}

// Spot cone attenuation for the unit direction d from the light centre towards the receiver.
// The direction is taken into the light's scaled frame (axis_u, axis_v as given by the exporter:
// the object's X/Y axes divided by its Z scale), which is how Cycles deforms the cone under
// non-uniform scale; then smoothstep((cos - cos_spot) * spot_smooth).
float spot_attenuation(const LightDesc& l, Vec3 d) {
    const float lu2 = length_sq(l.axis_u), lv2 = length_sq(l.axis_v);
    Vec3 local;
    if (lu2 > 0.f && lv2 > 0.f) {
        local = safe_normalize(Vec3(dot(d, l.axis_u) / lu2, dot(d, l.axis_v) / lv2, dot(d, l.direction)), Vec3(0.f));
    } else {
        const Frame f = Frame::from_normal(l.direction);
        local = f.to_local(d);
    }
    float c = local.z;
    if (l.spot_square) {
        // Square cone: the angle in the dominant side plane.
        const float m = std::max(std::fabs(local.x), std::fabs(local.y));
        c = c > 0.f ? c / std::sqrt(c * c + m * m) : 0.f;
    }
    if (l.spot_smooth <= 0.f) return c > l.cos_spot ? 1.f : 0.f;
    return smoothstep01((c - l.cos_spot) * l.spot_smooth);
}

float shape_attenuation(const LightDesc& l, Vec3 light_to_receiver) {
    if (l.type != LightType::Spot) return 1.f;
    return spot_attenuation(l, safe_normalize(light_to_receiver));
}

// Local coordinates of a point on a RECT/DISK light's plane, in units of the half extents.
// Solves d = a u + b v with the Gram matrix, so sheared (non-orthogonal) axes work too.
Vec2 planar_coords(const LightDesc& l, Vec3 q) {
    const Vec3 d = q - l.position;
    const float uu = length_sq(l.axis_u), vv = length_sq(l.axis_v), uv = dot(l.axis_u, l.axis_v);
    const float du = dot(d, l.axis_u), dv = dot(d, l.axis_v);
    const float det = uu * vv - uv * uv;
    if (!(std::fabs(det) > 1e-30f * uu * vv)) return {du / uu, dv / vv};
    return {(du * vv - dv * uv) / det, (dv * uu - du * uv) / det};
}

// Spread (Cycles' area_light_spread_clamp_light, its bounding-rectangle case): only the points of
// a RECT/DISK light within t tan(spread / 2) of the receiver's foot point (t: the receiver's height
// above the light's plane) reach it, so a spread light samples the part of its (a, b) square
// [-1, 1]^2 (q = position + a axis_u + b axis_v) that bounds that circle; a disk rejects the
// window's points outside it. `area` is the window's world area. Without spread: the whole light.
struct SpreadWindow {
    float a0 = -1.f, a1 = 1.f, b0 = -1.f, b1 = 1.f;
    float area = 0.f;
    bool clamped = false;  // a spread window (a disk is then sampled through it, not concentrically)
};

bool spread_window(const LightDesc& l, Vec3 p, SpreadWindow& w) {
    w = SpreadWindow();
    w.area = l.area;  // the whole light (read only for a rect; a disk without spread is concentric)
    if (l.spread_norm <= 0.f) return true;
    const float t = dot(p - l.position, l.direction);
    if (!(t > 0.f)) return false;  // behind the emitting side
    const float r = t * l.spread_tan_half;
    const Vec2 c = planar_coords(l, p - l.direction * t);
    // Half extents of a world circle of radius r in (a, b): r times the lengths of the dual axes.
    const float uu = length_sq(l.axis_u), vv = length_sq(l.axis_v), uv = dot(l.axis_u, l.axis_v);
    const float det = uu * vv - uv * uv;
    if (!(det > 0.f)) return false;
    const float ra = r * std::sqrt(vv / det), rb = r * std::sqrt(uu / det);
    w.a0 = std::max(-1.f, c.x - ra);
    w.a1 = std::min(1.f, c.x + ra);
    w.b0 = std::max(-1.f, c.y - rb);
    w.b1 = std::min(1.f, c.y + rb);
    if (!(w.a1 > w.a0 && w.b1 > w.b0) || !is_finite(ra) || !is_finite(rb)) return false;
    w.area = std::sqrt(det) * (w.a1 - w.a0) * (w.b1 - w.b0);
    w.clamped = true;
    return w.area > 0.f && is_finite(w.area);
}

// 1 - cos of the half angle a sphere of radius r subtends at distance d (d > r), exact for
// small spheres: sin^2 / (1 + cos).
float sphere_one_minus_cos(float r, float d2) {
    const float s2 = std::min(1.f, (r * r) / d2);
    return s2 / (1.f + std::sqrt(1.f - s2));
}

// Area-measure sample converted to solid angle at the receiver. cos_l is |cos| at the light.
bool finish_area_sample(const LightSampleContext& ctx, Vec3 q, float area, Vec3 n, bool two_sided, LightSample& out) {
    const Vec3 d = q - ctx.p;
    const float dist2 = length_sq(d);
    if (!(dist2 > 1e-20f) || !is_finite(dist2)) return false;  // receiver on the light (S21)
    const float dist = std::sqrt(dist2);
    const Vec3 wi = d / dist;
    float cos_l = -dot(n, wi);
    if (two_sided) cos_l = std::fabs(cos_l);
    if (!(cos_l > 1e-7f)) return false;  // back side of a one-sided light, or grazing
    out.wi = wi;
    out.dist = dist;
    out.position = q;
    out.pdf_sa = dist2 / (area * cos_l);
    out.delta = false;
    out.cos_light = cos_l;
    return is_finite(out.pdf_sa) && out.pdf_sa > 0.f;
}

// ---- Triangles near the receiver ----------------------------------------------------------------
// Cycles' rule (kernel/light/triangle.h): a triangle whose longest edge is longer than its plane's
// distance to the receiver is sampled uniformly in the solid angle it subtends (area sampling's
// 1/d^2 would make a nearby large emitter, a wall of an emissive Cornell box, very noisy); a small
// or far one uniformly by area. One predicate for sampling, pdf and inversion.
bool triangle_solid_angle_sampled(const LightDesc& l, Vec3 p) {
    const Vec3 e2 = l.axis_v - l.axis_u;
    const float longest2 = std::max(std::max(length_sq(l.axis_u), length_sq(l.axis_v)), length_sq(e2));
    const float to_plane = dot(l.direction, l.position - p);
    return longest2 > to_plane * to_plane;
}

// ---- Inside a sphere light --------------------------------------------------------------------
// Cycles lights a receiver inside a sphere light from the whole sphere: directions from the cosine
// hemisphere of the receiver's normal (uniform over the sphere of directions when there is none),
// each reaching the sphere at its far intersection with the sphere's radiance.

// One predicate for sampling, pdf, inversion: receiver at or inside the radius.
bool sphere_contains(const LightDesc& l, float d2_to_centre) { return d2_to_centre <= l.radius * l.radius; }

Vec3 sample_inside_sphere_dir(const LightSampleContext& ctx, Vec2 u, float* pdf_sa) {
    if (length_sq(ctx.n) > 0.f) {
        const Frame f = Frame::from_normal(ctx.n);
        const Vec3 local = sample_cosine_hemisphere(u);
        *pdf_sa = cosine_hemisphere_pdf_sa(local.z);
        return safe_normalize(f.to_world(local), ctx.n);
    }
    *pdf_sa = 1.f / k_four_pi;
    return sample_uniform_sphere(u);
}

float inside_sphere_pdf_sa(const LightSampleContext& ctx, Vec3 wi) {
    if (length_sq(ctx.n) > 0.f) return cosine_hemisphere_pdf_sa(dot(wi, ctx.n));
    return 1.f / k_four_pi;
}

// Distance from p (inside) along unit wi to the sphere: the far root of |p + t wi - c| = r.
float sphere_exit_distance(const LightDesc& l, Vec3 p, Vec3 wi) {
    const Vec3 oc = p - l.position;
    const float b = dot(oc, wi);
    const float c = length_sq(oc) - l.radius * l.radius;
    return -b + safe_sqrt(b * b - c);
}

}  // namespace

bool finalize_light(LightDesc& l) {
    l.enabled = false;
    l.emission = clamp_emission(l.emission);
    if (!coord_valid(l.position) || !is_finite(l.direction) || !is_finite(l.axis_u) || !is_finite(l.axis_v))
        return false;
    if (is_black(l.emission)) return false;
    l.radius = (is_finite(l.radius) && l.radius > 0.f) ? l.radius : 0.f;
    // An IES profile only shapes point and spot lights; bad axes drop it (the light stays).
    if (l.ies && (l.type == LightType::Sun || l.type == LightType::Triangle || l.type == LightType::World ||
                  !is_finite(l.ies_x) || !is_finite(l.ies_y) || !is_finite(l.ies_z)))
        l.ies = nullptr;
    switch (l.type) {
        case LightType::Point:
        case LightType::Spot: {
            l.direction = safe_normalize(l.direction, Vec3(0, 0, -1));
            const float half = clampf(is_finite(l.spot_half_angle) ? l.spot_half_angle : 0.f, 0.f, k_pi * 0.5f);
            l.cos_spot = std::cos(half);
            const float blend = clampf(is_finite(l.spot_blend) ? l.spot_blend : 0.f, 0.f, 1.f);
            const float denom = (1.f - l.cos_spot) * blend;
            l.spot_smooth = denom > 1e-12f ? 1.f / denom : 0.f;
            l.area = k_pi * l.radius * l.radius;
            l.radiance = l.area > 0.f ? l.emission / l.area : Vec3(0.f);
            // A radius so small that the radiance overflows (or pi r^2 underflows) behaves as a delta light.
            if (l.radius > 0.f && (!(l.area > 0.f) || !is_finite(l.radiance))) {
                l.radius = 0.f;
                l.area = 0.f;
                l.radiance = Vec3(0.f);
            }
            break;
        }
        case LightType::Rect:
        case LightType::Disk: {
            const float a = length(cross(l.axis_u, l.axis_v));
            l.area = (l.type == LightType::Rect ? 4.f : k_pi) * a;
            if (!(l.area > 0.f) || !is_finite(l.area)) return false;
            const Vec3 n = cross(l.axis_u, l.axis_v);
            // Emitting side given by `direction`; keep the normal consistent with the axes.
            l.direction = safe_normalize(dot(n, l.direction) < 0.f ? -n : n);
            l.radiance = l.emission;
            // Spread (Cycles' scene/light.cpp): 1 / (tan(h) - h) normalises the attenuation
            // (tan(h) - tan(a)) over the hemisphere; its third-order form for small h.
            l.spread_tan_half = l.spread_norm = 0.f;
            if (is_finite(l.spread) && l.spread < 3.14159265f - 1e-4f) {
                const float half = 0.5f * std::max(l.spread, 1e-6f);
                l.spread_tan_half = std::tan(half);
                l.spread_norm = half > 0.05f ? 1.f / (l.spread_tan_half - half) : 3.f / (half * half * half);
                if (!is_finite(l.spread_norm) || !(l.spread_norm > 0.f)) return false;
            }
            break;
        }
        case LightType::Triangle: {
            const Vec3 n = cross(l.axis_u, l.axis_v);
            l.area = 0.5f * length(n);
            if (!(l.area > 0.f) || !is_finite(l.area)) return false;
            l.direction = safe_normalize(n);
            l.radiance = l.emission;
            break;
        }
        case LightType::Sun: {
            l.direction = safe_normalize(l.direction, Vec3(0, 0, -1));
            const float half = clampf(is_finite(l.sun_half_angle) ? l.sun_half_angle : 0.f, 0.f, k_pi * 0.5f);
            l.sun_half_angle = half;
            l.sun_cos_max = std::cos(half);
            const float sh = std::sin(0.5f * half);
            l.sun_one_minus_cos = 2.f * sh * sh;
            const float sin2 = std::sin(half) * std::sin(half);
            l.radiance = half > 1e-6f ? l.emission / (k_pi * sin2) : l.emission;
            if (!is_finite(l.radiance)) return false;
            break;
        }
        case LightType::World:
            if (l.env && !(l.env->weight_sum() > 0.0)) return false;  // a black map
            l.radiance = l.emission;
            break;
    }
    l.enabled = true;
    return true;
}

namespace {

// sample_light's body: fills `out`, false when the sample carries no energy.
bool sample_light_into(const LightDesc& l, const LightSampleContext& ctx, Vec2 u, LightSample& out) {
    if (!l.enabled) return false;
    switch (l.type) {
        case LightType::Point:
        case LightType::Spot: {
            const Vec3 to_c = l.position - ctx.p;
            const float d2 = length_sq(to_c);
            if (l.radius > 0.f && !l.soft_falloff && sphere_contains(l, d2)) {
                // Receiver inside a sphere light (Cycles point_light_sample): every direction sees the
                // sphere, so sample the cosine hemisphere of the receiver's normal (the whole sphere
                // of directions without one) and find the far intersection.
                float pdf_sa;
                const Vec3 wi = sample_inside_sphere_dir(ctx, u, &pdf_sa);
                const float t = sphere_exit_distance(l, ctx.p, wi);
                if (!(pdf_sa > 0.f) || !(t > 0.f)) return false;
                out.wi = wi;
                out.dist = t;
                out.position = ctx.p + wi * t;
                out.radiance = l.radiance * shape_attenuation(l, -wi);
                out.pdf_sa = pdf_sa;
                out.delta = false;
                return !is_black(out.radiance) && is_finite(out.pdf_sa);
            }
            if (!(d2 > 1e-20f)) return false;
            const float d = std::sqrt(d2);
            const Vec3 w = to_c / d;
            if (l.radius <= 0.f) {
                const float atten = shape_attenuation(l, -w);
                if (atten <= 0.f) return false;
                out.wi = w;
                out.dist = d;
                out.position = l.position;
                out.radiance = l.emission * (atten / d2);
                out.pdf_sa = 1.f;
                out.delta = true;
                return is_finite(out.radiance);
            }
            if (l.soft_falloff) {
                // Disk of radius r through the centre, facing the receiver.
                const Frame f = Frame::from_normal(-w);
                const Vec2 dd = sample_concentric_disk(u);
                const Vec3 q = l.position + (f.t * dd.x + f.b * dd.y) * l.radius;
                if (!finish_area_sample(ctx, q, l.area, -w, false, out)) return false;
                // Cycles evaluates the spot cone from the sampled point, softening its edge.
                out.radiance = l.radiance * shape_attenuation(l, -out.wi);
                return !is_black(out.radiance);
            }
            // Sphere seen from outside: uniform cone of directions subtended by the sphere.
            const float omc_max = sphere_one_minus_cos(l.radius, d2);
            const Frame f = Frame::from_normal(w);
            const Vec3 local = sample_cone_1mc(u, omc_max);
            const Vec3 wi = safe_normalize(f.to_world(local), w);
            const float sin2_t = local.x * local.x + local.y * local.y;
            const float disc = l.radius * l.radius - d2 * sin2_t;
            out.wi = wi;
            out.dist = std::max(d * local.z - safe_sqrt(disc), 0.f);
            out.position = ctx.p + wi * out.dist;
            out.radiance = l.radiance * shape_attenuation(l, -wi);
            out.pdf_sa = cone_pdf_sa_1mc(omc_max);
            out.delta = false;
            return out.pdf_sa > 0.f && is_finite(out.pdf_sa);
        }
        case LightType::Rect:
        case LightType::Disk: {
            SpreadWindow w;
            if (!spread_window(l, ctx.p, w)) return false;
            Vec2 ab;
            float area = l.area;
            if (l.type == LightType::Disk && !w.clamped) {
                ab = sample_concentric_disk(u);
            } else {
                ab = {w.a0 + (w.a1 - w.a0) * u.x, w.b0 + (w.b1 - w.b0) * u.y};
                if (l.type == LightType::Disk && ab.x * ab.x + ab.y * ab.y > 1.f) return false;
                area = w.area;
            }
            const Vec3 q = l.position + l.axis_u * ab.x + l.axis_v * ab.y;
            if (!finish_area_sample(ctx, q, area, l.direction, false, out)) return false;
            out.radiance = l.radiance * spread_attenuation(l, out.cos_light);
            return !is_black(out.radiance);
        }
        case LightType::Triangle: {
            const bool by_solid_angle = triangle_solid_angle_sampled(l, ctx.p);
            Vec2 b;
            float solid_angle = 0.f;
            if (by_solid_angle) {
                if (!sample_spherical_triangle(l.position, l.position + l.axis_u, l.position + l.axis_v, ctx.p, u, &b,
                                               &solid_angle))
                    return false;
            } else {
                b = sample_uniform_triangle(u);
            }
            const Vec3 q = l.position + l.axis_u * b.x + l.axis_v * b.y;
            if (!finish_area_sample(ctx, q, l.area, l.direction, true, out)) return false;
            if (by_solid_angle) {
                out.pdf_sa = 1.f / solid_angle;
                if (!(is_finite(out.pdf_sa) && out.pdf_sa > 0.f)) return false;
            }
            out.radiance = triangle_radiance(l, b);
            out.instance = l.instance;
            out.prim = l.prim;
            return !is_black(out.radiance);
        }
        case LightType::Sun: {
            const Vec3 w = -l.direction;
            if (l.sun_half_angle <= 1e-6f) {
                out.wi = w;
                out.pdf_sa = 1.f;
                out.delta = true;
            } else {
                const Frame f = Frame::from_normal(w);
                out.wi = safe_normalize(f.to_world(sample_cone_1mc(u, l.sun_one_minus_cos)), w);
                out.pdf_sa = cone_pdf_sa_1mc(l.sun_one_minus_cos);
                out.delta = false;
            }
            out.dist = k_infinity;
            out.position = ctx.p + out.wi * 1e10f;
            out.radiance = l.radiance;
            return out.pdf_sa > 0.f;
        }
        case LightType::World: {
            if (l.env) {
                // Importance-sampled map: the direction does not depend on the receiver.
                const std::optional<EnvironmentSample> es = l.env->sample(u);
                if (!es) return false;
                out.wi = es->w;
                out.pdf_sa = es->pdf_sa;
                out.dist = k_infinity;
                out.position = ctx.p + out.wi * 1e10f;
                out.radiance = l.radiance * l.env->eval(out.wi);
                out.delta = false;
                return out.pdf_sa > 0.f && !is_black(out.radiance);
            }
            if (length_sq(ctx.n) > 0.f) {
                const Frame f = Frame::from_normal(ctx.n);
                const Vec3 local = sample_cosine_hemisphere(u);
                out.wi = safe_normalize(f.to_world(local), ctx.n);
                out.pdf_sa = cosine_hemisphere_pdf_sa(local.z);
            } else {
                out.wi = sample_uniform_sphere(u);
                out.pdf_sa = 1.f / k_four_pi;
            }
            out.dist = k_infinity;
            out.position = ctx.p + out.wi * 1e10f;
            out.radiance = l.radiance;
            out.delta = false;
            return out.pdf_sa > 0.f;
        }
    }
    return false;
}

}  // namespace

// The normal an IES profile is read along at a point of a POINT/SPOT light reached along wi: the
// sphere's normal there for a sphere light (soft falloff off), else the direction away from the
// receiver (the disk that faces it, or a delta light).
static Vec3 ies_normal(const LightDesc& l, Vec3 point, Vec3 wi) {
    if (l.radius > 0.f && !l.soft_falloff) {
        const Vec3 n = point - l.position;
        const float len = length(n);
        if (len > 0.f && is_finite(len)) return n / len;
    }
    return -wi;
}

std::optional<LightSample> sample_light(const LightDesc& l, const LightSampleContext& ctx, Vec2 u) {
    LightSample ls;
    if (!sample_light_into(l, ctx, u, ls)) return std::nullopt;
    ls.shadow_sets = l.shadow_sets;
    if (l.ies) {
        ls.radiance *= ies_factor(l, ies_normal(l, ls.position, ls.wi));
        if (is_black(ls.radiance)) return std::nullopt;
    }
    return ls;
}

float light_pdf_sa(const LightDesc& l, const LightSampleContext& ctx, Vec3 wi, float dist) {
    if (!l.enabled) return 0.f;
    switch (l.type) {
        case LightType::Point:
        case LightType::Spot: {
            if (l.radius <= 0.f) return 0.f;
            const Vec3 to_c = l.position - ctx.p;
            const float d2 = length_sq(to_c);
            if (!l.soft_falloff && sphere_contains(l, d2)) return inside_sphere_pdf_sa(ctx, wi);
            if (!(d2 > 1e-20f)) return 0.f;
            if (l.soft_falloff) {
                const Vec3 nd = -(to_c / std::sqrt(d2));  // disk normal, facing the receiver
                const float cos_l = -dot(nd, wi);
                if (!(cos_l > 1e-7f)) return 0.f;
                return dist * dist / (l.area * cos_l);
            }
            return cone_pdf_sa_1mc(sphere_one_minus_cos(l.radius, d2));
        }
        case LightType::Rect:
        case LightType::Disk:
        case LightType::Triangle: {
            float cos_l = -dot(l.direction, wi);
            if (l.type == LightType::Triangle) cos_l = std::fabs(cos_l);
            if (!(cos_l > 1e-7f)) return 0.f;
            if (l.type != LightType::Triangle && l.spread_norm > 0.f) {
                // The samples sample_light() drops (outside the spread cone) have no density.
                if (!(spread_attenuation(l, cos_l) > 0.f)) return 0.f;
                SpreadWindow w;
                if (!spread_window(l, ctx.p, w)) return 0.f;
                const Vec2 ab = planar_coords(l, ctx.p + wi * dist);
                if (ab.x < w.a0 || ab.x > w.a1 || ab.y < w.b0 || ab.y > w.b1) return 0.f;
                return dist * dist / (w.area * cos_l);
            }
            if (l.type == LightType::Triangle && triangle_solid_angle_sampled(l, ctx.p)) {
                const float sa =
                    spherical_triangle_solid_angle(l.position, l.position + l.axis_u, l.position + l.axis_v, ctx.p);
                return sa > 0.f ? 1.f / sa : 0.f;
            }
            return dist * dist / (l.area * cos_l);
        }
        case LightType::Sun:
            if (l.sun_half_angle <= 1e-6f) return 0.f;
            return one_minus_cos_between(wi, -l.direction) <= l.sun_one_minus_cos ? cone_pdf_sa_1mc(l.sun_one_minus_cos)
                                                                                  : 0.f;
        case LightType::World:
            if (l.env) return l.env->pdf_sa(wi);
            if (length_sq(ctx.n) > 0.f) return cosine_hemisphere_pdf_sa(dot(wi, ctx.n));
            return 1.f / k_four_pi;
    }
    return 0.f;
}

Vec3 light_eval(const LightDesc& l, Vec3 origin, Vec3 wi, float dist) {
    if (!l.enabled) return Vec3(0.f);
    switch (l.type) {
        case LightType::Point:
        case LightType::Spot:
            if (l.radius <= 0.f) return Vec3(0.f);
            // Attenuation from the hit point on the light, as in sample_light().
            return l.radiance * (shape_attenuation(l, -wi) * ies_factor(l, ies_normal(l, origin + wi * dist, wi)));
        case LightType::Rect:
        case LightType::Disk:
            return dot(l.direction, wi) < 0.f
                       ? l.radiance * (spread_attenuation(l, -dot(l.direction, wi)) * ies_factor(l, -wi))
                       : Vec3(0.f);
        case LightType::Triangle:
            return l.radiance;
        case LightType::Sun:
            if (l.sun_half_angle <= 1e-6f) return Vec3(0.f);
            return one_minus_cos_between(wi, -l.direction) <= l.sun_one_minus_cos ? l.radiance : Vec3(0.f);
        case LightType::World:
            return l.env ? l.radiance * l.env->eval(wi) : l.radiance;
    }
    return Vec3(0.f);
}

void light_shape_bounds(const LightDesc& l, Vec3& lo, Vec3& hi) {
    if (l.type == LightType::Point || l.type == LightType::Spot) {
        lo = l.position - Vec3(l.radius);
        hi = l.position + Vec3(l.radius);
        return;
    }
    const Vec3 e(std::fabs(l.axis_u.x) + std::fabs(l.axis_v.x), std::fabs(l.axis_u.y) + std::fabs(l.axis_v.y),
                 std::fabs(l.axis_u.z) + std::fabs(l.axis_v.z));
    lo = l.position - e;
    hi = l.position + e;
}

float intersect_light(const LightDesc& l, Vec3 org, Vec3 dir, float tmin, float tmax) {
    if (!l.enabled) return -1.f;
    switch (l.type) {
        case LightType::Point:
        case LightType::Spot: {
            if (l.radius <= 0.f) return -1.f;
            const Vec3 oc = org - l.position;
            if (l.soft_falloff) {
                // Disk through the centre facing the ray origin; also from inside the radius, as
                // Cycles' point_light_intersect, so BSDF rays find what light sampling samples.
                const float d = length(oc);
                if (!(d > 0.f)) return -1.f;
                const Vec3 n = oc / d;
                const float denom = dot(dir, n);
                if (!(denom < -1e-12f)) return -1.f;
                const float t = -d / denom;  // plane contains the centre: dot(org + t dir - c, n) = 0
                if (!(t > tmin && t < tmax)) return -1.f;
                const Vec3 h = oc + dir * t;
                return length_sq(h) <= l.radius * l.radius ? t : -1.f;
            }
            const float b = dot(oc, dir);
            const float c = length_sq(oc) - l.radius * l.radius;
            const float disc = b * b - c;
            if (disc < 0.f) return -1.f;
            // From inside (c <= 0) the far root: the sphere is seen, and lights, from inside (Cycles).
            const float t = c <= 0.f ? -b + std::sqrt(disc) : -b - std::sqrt(disc);
            return (t > tmin && t < tmax) ? t : -1.f;
        }
        case LightType::Rect:
        case LightType::Disk: {
            const float denom = dot(dir, l.direction);
            if (!(denom < -1e-12f)) return -1.f;  // only the emitting side is visible
            const float t = dot(l.position - org, l.direction) / denom;
            if (!(t > tmin && t < tmax)) return -1.f;
            const Vec2 uv = planar_coords(l, org + dir * t);
            const bool inside = l.type == LightType::Rect ? (std::fabs(uv.x) <= 1.f && std::fabs(uv.y) <= 1.f)
                                                          : (uv.x * uv.x + uv.y * uv.y <= 1.f);
            return inside ? t : -1.f;
        }
        default:
            return -1.f;
    }
}

namespace {
float wrap_phi01(float y, float x) {
    float u = std::atan2(y, x) * (1.f / k_two_pi);
    if (u < 0.f) u += 1.f;
    return u >= 1.f ? 0.f : u;
}
// Inverse of sample_cone_1mc for a local direction d (unit).
Vec2 invert_uniform_cone(Vec3 d, float one_minus_cos_max) {
    const float one_minus_cos = (d.x * d.x + d.y * d.y) / (1.f + std::max(d.z, -0.999999f));
    const float range = one_minus_cos_max;
    return {range > 0.f ? clampf(one_minus_cos / range, 0.f, 0.99999994f) : 0.f, wrap_phi01(d.y, d.x)};
}
Vec2 clamp_uv(Vec2 uv) { return {clampf(uv.x, 0.f, 0.99999994f), clampf(uv.y, 0.f, 0.99999994f)}; }
}  // namespace

namespace {
// Inverse of sample_inside_sphere_dir (the same mappings as the World light's).
bool invert_inside_sphere_dir(const LightSampleContext& ctx, Vec3 wi, Vec2& uv) {
    if (length_sq(ctx.n) > 0.f) {
        const Frame f = Frame::from_normal(ctx.n);
        const Vec3 local = f.to_local(wi);
        if (!(local.z > 0.f)) return false;
        uv = clamp_uv(invert_concentric_disk({local.x, local.y}));
    } else {
        uv = clamp_uv({0.5f * (1.f - wi.z), wrap_phi01(wi.y, wi.x)});
    }
    return true;
}
}  // namespace

bool light_invert(const LightDesc& l, const LightSampleContext& ctx, Vec3 wi, Vec3 hit, Vec2 bary, Vec2& uv) {
    if (!l.enabled) return false;
    switch (l.type) {
        case LightType::Point:
        case LightType::Spot: {
            if (l.radius <= 0.f) return false;
            const Vec3 to_c = l.position - ctx.p;
            const float d2 = length_sq(to_c);
            if (!l.soft_falloff && sphere_contains(l, d2)) return invert_inside_sphere_dir(ctx, wi, uv);
            if (!(d2 > 1e-20f)) return false;
            const Vec3 w = to_c / std::sqrt(d2);
            if (l.soft_falloff) {
                const Frame f = Frame::from_normal(-w);
                const Vec3 q = hit - l.position;
                const Vec2 dd{dot(q, f.t) / l.radius, dot(q, f.b) / l.radius};
                if (dd.x * dd.x + dd.y * dd.y > 1.0001f) return false;
                uv = clamp_uv(invert_concentric_disk(dd));
                return true;
            }
            const float omc_max = sphere_one_minus_cos(l.radius, d2);
            const Frame f = Frame::from_normal(w);
            const Vec3 local = f.to_local(wi);
            if (one_minus_cos_between(wi, w) > omc_max * 1.001f + 1e-7f) return false;
            uv = invert_uniform_cone(local, omc_max);
            return true;
        }
        case LightType::Rect:
        case LightType::Disk: {
            const Vec2 ab = planar_coords(l, hit);
            if (l.type == LightType::Rect ? (std::fabs(ab.x) > 1.0001f || std::fabs(ab.y) > 1.0001f)
                                          : ab.x * ab.x + ab.y * ab.y > 1.0001f)
                return false;
            if (l.spread_norm > 0.f) {
                SpreadWindow w;
                if (!spread_window(l, ctx.p, w)) return false;
                if (ab.x < w.a0 || ab.x > w.a1 || ab.y < w.b0 || ab.y > w.b1) return false;
                uv = clamp_uv({(ab.x - w.a0) / (w.a1 - w.a0), (ab.y - w.b0) / (w.b1 - w.b0)});
                return true;
            }
            uv = clamp_uv(l.type == LightType::Rect ? Vec2{0.5f * (ab.x + 1.f), 0.5f * (ab.y + 1.f)}
                                                    : invert_concentric_disk(ab));
            return true;
        }
        case LightType::Triangle:
            if (triangle_solid_angle_sampled(l, ctx.p)) {
                if (!invert_spherical_triangle(l.position, l.position + l.axis_u, l.position + l.axis_v, ctx.p, wi,
                                               &uv))
                    return false;
                uv = clamp_uv(uv);
                return true;
            }
            uv = clamp_uv(invert_uniform_triangle(bary));
            return true;
        case LightType::Sun: {
            if (l.sun_half_angle <= 1e-6f) return false;
            const Frame f = Frame::from_normal(-l.direction);
            const Vec3 local = f.to_local(wi);
            if (one_minus_cos_between(wi, -l.direction) > l.sun_one_minus_cos) return false;
            uv = invert_uniform_cone(local, l.sun_one_minus_cos);
            return true;
        }
        case LightType::World:
            if (l.env) return l.env->invert(wi, &uv);
            return invert_inside_sphere_dir(ctx, wi, uv);  // the same direction mappings
    }
    return false;
}

}  // namespace restir
