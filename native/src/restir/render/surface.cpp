// Camera rays and shading-point reconstruction (see surface.h).
#include "restir/render/surface.h"

#include <algorithm>
#include <cmath>

#include "restir/core/sanitize.h"

namespace restir {

CameraRay generate_camera_ray(const Camera& cam, float fx, float fy, uint32_t width, uint32_t height) {
    const float sx = 2.f * fx / float(width) - 1.f;
    const float sy = 2.f * fy / float(height) - 1.f;
    const float x = sx * cam.half_width + cam.shift_x;
    const float y = sy * cam.half_height + cam.shift_y;
    CameraRay out;
    const Transform& m = cam.world_from_camera;
    out.forward = safe_normalize(m.vector(Vec3(0.f, 0.f, -1.f)), Vec3(0.f, 0.f, -1.f));
    const float clip_start = std::max(cam.clip_start, 0.f);
    const float clip_end = std::max(cam.clip_end, clip_start);
    if (cam.type == CameraType::Orthographic) {
        const Vec3 dw = m.vector(Vec3(0.f, 0.f, -1.f));
        const float len = length(dw);
        out.ray.org = m.point(Vec3(x, y, 0.f));
        out.ray.dir = dw / (len > 0.f ? len : 1.f);
        out.ray.tnear = clip_start * len;
        out.ray.tfar = clip_end * len;
    } else {
        // Clipping planes are along the view axis: t = clip * |d| for d on the z = -1 plane.
        const Vec3 dw = m.vector(Vec3(x, y, -1.f));
        const float len = length(dw);
        out.ray.org = m.point(Vec3(0.f));
        out.ray.dir = dw / (len > 0.f ? len : 1.f);
        out.ray.tnear = clip_start * len;
        out.ray.tfar = clip_end * len;
    }
    return out;
}

bool project_to_film(const Camera& cam, const Transform& camera_from_world, Vec3 p, uint32_t width, uint32_t height,
                     float& fx, float& fy, float& depth) {
    const Vec3 pc = camera_from_world.point(p);
    depth = -pc.z;
    float x, y;
    if (cam.type == CameraType::Orthographic) {
        x = pc.x;
        y = pc.y;
    } else {
        if (!(depth > 1e-12f)) return false;
        x = pc.x / depth;
        y = pc.y / depth;
    }
    const float sx = (x - cam.shift_x) / cam.half_width;
    const float sy = (y - cam.shift_y) / cam.half_height;
    fx = 0.5f * (sx + 1.f) * float(width);
    fy = 0.5f * (sy + 1.f) * float(height);
    return is_finite(fx) && is_finite(fy) && is_finite(depth);
}

const Material& default_material() {
    static const Material m = [] {
        MaterialDesc d;
        d.kind = MaterialKind::Diffuse;
        d.base_color = Vec3(0.8f);
        return make_material(d);
    }();
    return m;
}

namespace {

// |A| x for the 3x3 part of a transform (error propagation through a linear map).
Vec3 abs_linear(const Transform& t, Vec3 e) {
    return {std::fabs(t.m[0][0]) * e.x + std::fabs(t.m[0][1]) * e.y + std::fabs(t.m[0][2]) * e.z,
            std::fabs(t.m[1][0]) * e.x + std::fabs(t.m[1][1]) * e.y + std::fabs(t.m[1][2]) * e.z,
            std::fabs(t.m[2][0]) * e.x + std::fabs(t.m[2][1]) * e.y + std::fabs(t.m[2][2]) * e.z};
}

bool linear_is_identity(const Transform& t) {
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j)
            if (t.m[i][j] != (i == j ? 1.f : 0.f)) return false;
    return true;
}

Vec3 vabs(Vec3 v) { return {std::fabs(v.x), std::fabs(v.y), std::fabs(v.z)}; }

}  // namespace

namespace {

// Cycles' tangent-space Normal Map node (kernel/svm/normal.h, svm_node_normal_map): the map's RGB
// mapped to [-1, 1], then N = normalize(x T + y B + z N0) in object space with the interpolated
// (unnormalised) MikkTSpace tangent T, B = sign x cross(N0, T) and N0 the interpolated corner
// normal (smooth) or the facet normal (flat; both unflipped); transformed to world space
// as a normal, flipped on a back face, and blended towards the unmapped normal by Strength.
// Returns the unmapped shading normal where the result degenerates.
Vec3 normal_mapped(const Scene& scene, const MaterialDesc& md, const Mesh& mesh, const Instance& inst, uint32_t t,
                   float w, float u, float v, bool backfacing, Vec3 ns, Vec2 uv, Vec3 ao, Vec3 bo, Vec3 co) {
    const Vec3 tex = texture_lookup(scene.texture(uint32_t(md.normal_tex.texture)), md.normal_tex, uv);
    const Vec3 c = (tex - Vec3(0.5f)) * 2.f;
    const Vec3 tangent =
        mesh.corner_tangents[3 * t] * w + mesh.corner_tangents[3 * t + 1] * u + mesh.corner_tangents[3 * t + 2] * v;
    const float sign = mesh.corner_tangent_signs[3 * t] * w + mesh.corner_tangent_signs[3 * t + 1] * u +
                       mesh.corner_tangent_signs[3 * t + 2] * v;
    Vec3 n0;
    if (!mesh.corner_normals.empty()) {
        n0 = mesh.corner_normals[3 * t] * w + mesh.corner_normals[3 * t + 1] * u + mesh.corner_normals[3 * t + 2] * v;
    } else {
        n0 = safe_normalize(cross(bo - ao, co - ao), Vec3(0.f));  // the facet's own side
    }
    const Vec3 b = cross(n0, tangent) * sign;
    const Vec3 n_obj = safe_normalize(tangent * c.x + b * c.y + n0 * c.z, Vec3(0.f));
    if (is_black(n_obj)) return ns;
    const Transform& inv = inst.object_from_world;  // normals transform with the inverse transpose
    Vec3 n(inv.m[0][0] * n_obj.x + inv.m[1][0] * n_obj.y + inv.m[2][0] * n_obj.z,
           inv.m[0][1] * n_obj.x + inv.m[1][1] * n_obj.y + inv.m[2][1] * n_obj.z,
           inv.m[0][2] * n_obj.x + inv.m[1][2] * n_obj.y + inv.m[2][2] * n_obj.z);
    n = safe_normalize(n, Vec3(0.f));
    if (is_black(n) || !is_finite(n)) return ns;
    if (backfacing) n = -n;
    if (md.normal_strength != 1.f) n = safe_normalize(ns + (n - ns) * md.normal_strength, Vec3(0.f));
    return is_black(n) || !is_finite(n) ? ns : n;
}

}  // namespace

SurfacePoint make_surface_point(const Scene& scene, const Ray& ray, const Hit& hit) {
    SurfacePoint sp;
    const Instance& inst = scene.instances()[hit.instance];
    const Mesh& mesh = scene.mesh(inst.mesh);
    const uint32_t t = hit.prim;
    const uint32_t i0 = mesh.indices[3 * t], i1 = mesh.indices[3 * t + 1], i2 = mesh.indices[3 * t + 2];
    const Vec3 ao = mesh.positions[i0], bo = mesh.positions[i1], co = mesh.positions[i2];
    const Vec3 a = inst.world_from_object.point(ao);
    const Vec3 b = inst.world_from_object.point(bo);
    const Vec3 c = inst.world_from_object.point(co);
    const float u = hit.u, v = hit.v, w = 1.f - u - v;
    // The hit point on the object-space triangle, interpolated and transformed in double and
    // rounded once: its only error is that rounding (half an ulp per component), whatever |p|.
    const double ud = u, vd = v, wd = 1.0 - ud - vd;
    const double po[3] = {wd * ao.x + ud * bo.x + vd * co.x, wd * ao.y + ud * bo.y + vd * co.y,
                          wd * ao.z + ud * bo.z + vd * co.z};
    const Transform& m = inst.world_from_object;
    double pw[3];
    for (int k = 0; k < 3; ++k)
        pw[k] = double(m.m[k][0]) * po[0] + double(m.m[k][1]) * po[1] + double(m.m[k][2]) * po[2] + double(m.m[k][3]);
    sp.p = Vec3(float(pw[0]), float(pw[1]), float(pw[2]));
    const Vec3 p_obj{float(po[0]), float(po[1]), float(po[2])};
    if (!coord_valid(sp.p)) sp.p = ray.org + ray.dir * hit.t;
    Vec3 ng = safe_normalize(cross(b - a, c - a));
    bool flipped = false;
    if (dot(ng, ray.dir) > 0.f) {
        ng = -ng;
        flipped = true;
    }
    sp.ng = ng;
    Vec3 ns = ng;
    if (!mesh.corner_normals.empty()) {
        const Vec3 n_obj =
            mesh.corner_normals[3 * t] * w + mesh.corner_normals[3 * t + 1] * u + mesh.corner_normals[3 * t + 2] * v;
        // Normals transform with the inverse transpose.
        const Transform& inv = inst.object_from_world;
        const Vec3 n_world(inv.m[0][0] * n_obj.x + inv.m[1][0] * n_obj.y + inv.m[2][0] * n_obj.z,
                           inv.m[0][1] * n_obj.x + inv.m[1][1] * n_obj.y + inv.m[2][1] * n_obj.z,
                           inv.m[0][2] * n_obj.x + inv.m[1][2] * n_obj.y + inv.m[2][2] * n_obj.z);
        Vec3 n = safe_normalize(n_world, Vec3(0.f));
        if (is_black(n)) {
            n = ng;
        } else {
            // Keep the shading normal on the geometric side the ray sees; a mirrored instance
            // flips the winding but not the stored normals, which this also corrects.
            const Vec3 ng_raw = flipped ? -ng : ng;
            if (dot(n, ng_raw) < 0.f) n = -n;
            if (flipped) n = -n;
        }
        ns = n;
    }
    sp.ns = ns;
    if (!mesh.corner_normals.empty() && inst.terminator_offset > 0.f) {
        sp.lift = terminator_lift(mesh, t, inst.world_from_object, w, u, v, ng);
        if (is_finite(sp.lift) && !is_black(sp.lift))
            sp.lift_cutoff = inst.terminator_offset;
        else
            sp.lift = Vec3(0.f);
    }
    if (!mesh.corner_uvs.empty()) {
        const Vec2 t0 = mesh.corner_uvs[3 * t], t1 = mesh.corner_uvs[3 * t + 1], t2 = mesh.corner_uvs[3 * t + 2];
        sp.uv = {t0.x * w + t1.x * u + t2.x * v, t0.y * w + t1.y * u + t2.y * v};
    }
    const uint32_t slot = mesh.material_slot.empty() ? 0u : mesh.material_slot[t];
    sp.material = inst.material_ids[std::min<size_t>(slot, inst.material_ids.size() - 1)];
    if (sp.material < scene.materials().size()) {
        const MaterialDesc& md = scene.materials()[sp.material].desc;
        if (md.normal_tex.active() && !mesh.corner_tangents.empty() && !mesh.corner_uvs.empty()) {
            sp.ns_base = sp.ns;
            sp.ns = normal_mapped(scene, md, mesh, inst, t, w, u, v, flipped, sp.ns, sp.uv, ao, bo, co);
        }
    }
    sp.instance = hit.instance;
    sp.prim = t;
    sp.offset = surface_error_offset(inst, sp.p, pw, p_obj, sp.ng,
                                     std::max(max_abs(ao - p_obj), std::max(max_abs(bo - p_obj), max_abs(co - p_obj))));
    return sp;
}

float surface_error_offset(const Instance& inst, Vec3 p, const double p_exact[3], Vec3 p_obj, Vec3 ng,
                           float extent_obj) {
    // How far p may lie on the wrong side of the triangle as Embree tests it (pbrt-v4 §6.8), along ng:
    // 1. rounding p to float: known exactly, since p_exact is the double-precision point on the
    //    triangle (error ~1e-16 |p|);
    // 2. Embree's float transform of the ray origin into object space, mapped back to world: none
    //    for an identity instance, one rounding (half an ulp of the object-space point) for a
    //    translation-only one, else gamma(3) (|M^-1| |p| + |t^-1|);
    // 3. the plane-side test of Embree's triangle intersector, a few roundings of quantities of
    //    the triangle's size: gamma(8) times its extent around p (object space), mapped to world.
    // Parts 2 and 3 are first-order estimates and are doubled.
    const Transform& m = inst.world_from_object;
    const Transform& mi = inst.object_from_world;
    const Vec3 t_inv(std::fabs(mi.m[0][3]), std::fabs(mi.m[1][3]), std::fabs(mi.m[2][3]));
    Vec3 e_obj(0.f);
    if (linear_is_identity(m)) {
        if (!is_black(t_inv)) e_obj = vabs(p_obj) * k_float_eps;
    } else {
        e_obj = (abs_linear(mi, vabs(p)) + t_inv) * float_gamma(3);
    }
    e_obj += Vec3(float_gamma(8) * extent_obj);
    const double rounding =
        std::fabs(double(ng.x) * (p_exact[0] - double(p.x)) + double(ng.y) * (p_exact[1] - double(p.y)) +
                  double(ng.z) * (p_exact[2] - double(p.z)));
    const double d = rounding * (1.0 + 1e-6) + 2.0 * double(dot(vabs(ng), abs_linear(m, e_obj)));
    return is_finite(d) ? float(d) : 0.f;
}

const Material& surface_material(const Scene& scene, const SurfacePoint& sp) {
    return sp.material < scene.materials().size() ? scene.materials()[sp.material] : default_material();
}

Vec3 terminator_lift(const Mesh& mesh, uint32_t tri, const Transform& world_from_object, float b0, float b1, float b2,
                     Vec3 ng) {
    if (mesh.corner_normals.size() < size_t(3) * tri + 3) return Vec3(0.f);
    const Vec3 V[3] = {mesh.positions[mesh.indices[3 * tri]], mesh.positions[mesh.indices[3 * tri + 1]],
                       mesh.positions[mesh.indices[3 * tri + 2]]};
    const Vec3* N = &mesh.corner_normals[3 * size_t(tri)];
    const Vec3 P = V[0] * b0 + V[1] * b1 + V[2] * b2;  // object space
    // Unnormalised interpolated normal, mapped like a direction (Cycles: "normal x scale").
    const Vec3 n = world_from_object.vector(N[0] * b0 + N[1] * b1 + N[2] * b2);
    // The parabola through the corners with the corner normals' slopes, in barycentric form.
    const float a = dot(N[2] - N[0], V[0] - V[2]);
    const float b = dot(N[2] - N[1], V[1] - V[2]);
    const float c = dot(N[1] - N[0], V[1] - V[0]);
    float h = a * b0 * (b0 - 1.f) + (a + b + c) * b0 * b1 + b * b1 * (b1 - 1.f);
    if (dot(n, ng) > 0.f) {
        // Seen from the side the stored normals point to: at least half the parabola, at most
        // the lowest of the corners' tangent planes (each raised to clear the triangle).
        float h0 = std::max(std::max(dot(V[1] - V[0], N[0]), dot(V[2] - V[0], N[0])), 0.f);
        float h1 = std::max(std::max(dot(V[0] - V[1], N[1]), dot(V[2] - V[1], N[1])), 0.f);
        float h2 = std::max(std::max(dot(V[0] - V[2], N[2]), dot(V[1] - V[2], N[2])), 0.f);
        h0 = std::max(dot(V[0] - P, N[0]) + h0, 0.f);
        h1 = std::max(dot(V[1] - P, N[1]) + h1, 0.f);
        h2 = std::max(dot(V[2] - P, N[2]) + h2, 0.f);
        h = std::max(std::min(std::min(h0, h1), h2), h * 0.5f);
    } else {
        // From the back: the same construction mirrored (h < 0 lifts towards the viewer).
        float h0 = std::max(std::max(dot(V[0] - V[1], N[0]), dot(V[0] - V[2], N[0])), 0.f);
        float h1 = std::max(std::max(dot(V[1] - V[0], N[1]), dot(V[1] - V[2], N[1])), 0.f);
        float h2 = std::max(std::max(dot(V[2] - V[0], N[2]), dot(V[2] - V[1], N[2])), 0.f);
        h0 = std::max(dot(P - V[0], N[0]) + h0, 0.f);
        h1 = std::max(dot(P - V[1], N[1]) + h1, 0.f);
        h2 = std::max(dot(P - V[2], N[2]) + h2, 0.f);
        h = std::min(-std::min(std::min(h0, h1), h2), h * 0.5f);
    }
    return n * h;
}

Vec3 surface_emission(const Scene& scene, const Material& m, const SurfacePoint& sp) {
    if (!m.emission_textured) return m.desc.emission;
    const TextureRef& r = m.desc.emission_tex;
    return m.desc.emission * texture_lookup(scene.texture(uint32_t(r.texture)), r, sp.uv);
}

ShadingInputs surface_inputs(const Scene& scene, const Material& m, Vec2 uv) {
    const MaterialDesc& d = m.desc;
    ShadingInputs in{d.base_color, d.roughness, d.metallic};
    // Scene::commit() has checked every active reference against the table.
    auto tex = [&](const TextureRef& r) -> const Texture& { return scene.texture(uint32_t(r.texture)); };
    if (d.base_color_tex.active()) in.base_color = texture_lookup(tex(d.base_color_tex), d.base_color_tex, uv);
    if (d.roughness_tex.active())
        in.roughness = texture_scalar(d.roughness_tex, texture_lookup(tex(d.roughness_tex), d.roughness_tex, uv));
    if (d.metallic_tex.active())
        in.metallic = texture_scalar(d.metallic_tex, texture_lookup(tex(d.metallic_tex), d.metallic_tex, uv));
    return in;
}

namespace {

// x rounded to a float on the side `s` points to (pbrt-v4 OffsetRayOrigin's NextFloatUp/Down, but
// only where rounding went the wrong way: the origin is the nearest float beyond the bound).
float round_outward(double x, float s) {
    float f = float(x);
    if (s > 0.f && double(f) < x) f = next_float_up(f);
    if (s < 0.f && double(f) > x) f = next_float_down(f);
    return f;
}

}  // namespace

Ray spawn_ray(const SurfacePoint& sp, Vec3 d, float tfar) {
    Ray r;
    const Vec3 n = dot(d, sp.ng) >= 0.f ? sp.ng : -sp.ng;
    // The origin must clear the error bound sp.offset along the normal. Far from the origin a float
    // step is much larger than the bound (1/16 at 1e6), so we first round p + n offset to nearest
    // and cover what rounding lost with tnear along the ray (the ray's first stretch lies inside
    // the bound, so nothing it could hit there is resolvable anyway). Only when that stretch would
    // be long (grazing directions) do we round outwards instead (pbrt-v4 OffsetRayOrigin).
    const double o = double(sp.offset);
    const double want[3] = {double(sp.p.x) + double(n.x) * o, double(sp.p.y) + double(n.y) * o,
                            double(sp.p.z) + double(n.z) * o};
    const Vec3 near{float(want[0]), float(want[1]), float(want[2])};
    const double h = double(n.x) * (double(near.x) - double(sp.p.x)) + double(n.y) * (double(near.y) - double(sp.p.y)) +
                     double(n.z) * (double(near.z) - double(sp.p.z));
    const double shortfall = o - h;
    const double cos_d = std::fabs(double(dot(n, d)));
    const float pa = max_abs(near);
    const double ulp = double(next_float_up(pa) - pa);
    r.tnear = 0.f;
    if (shortfall <= 0.0) {
        r.org = near;
    } else if (shortfall < 4.0 * ulp * cos_d) {
        r.org = near;
        r.tnear = float(shortfall / cos_d) * (1.f + 4.f * k_float_eps);
    } else {
        r.org = Vec3(round_outward(want[0], n.x), round_outward(want[1], n.y), round_outward(want[2], n.z));
    }
    r.dir = d;
    r.tfar = std::max(tfar, r.tnear);
    // And the triangle the ray leaves is never hit (Cycles' self-intersection rule).
    r.skip_instance[0] = sp.instance;
    r.skip_prim[0] = sp.prim;
    return r;
}

namespace {

// Shadow ray ending just before `target` (sp + d dist), the end pulled in by the error bounds of
// the two end points and of the ray's direction, divided by cos_light so that a surface through
// the target (the light's own mesh, a ceiling it lies on) is not reached even at a slant.
Ray shadow_ray_to(const SurfacePoint& sp, Vec3 d, float dist, Vec3 target, float cos_light) {
    Ray r = spawn_ray(sp, d, dist);
    if (!(dist < 1e37f)) return r;  // distant light: the whole ray
    // The sampled point is a few float operations away from its surface (two ulps of its largest
    // coordinate), the ray's direction a few roundings off (gamma(3) dist sideways).
    const float qa = max_abs(target);
    const float e_points = 2.f * (next_float_up(qa) - qa);
    const float e_dir = float_gamma(3) * dist;
    const float c = std::max(cos_light, 1e-6f);
    const float shorten = (2.f * (e_points + e_dir) + sp.offset) / c;
    r.tfar = std::max(r.tnear, dist - shorten);
    return r;
}

// How much of sp.lift a shadow ray towards d takes (Cycles' shadow_ray_offset): all of it when
// the light is at or below the facet's horizon (NgL <= 0) and well above the shading one, fading
// to none over `cutoff` of cosine above the facet's horizon or near the shading normal's.
float terminator_amount(const SurfacePoint& sp, Vec3 d) {
    if (!(sp.lift_cutoff > 0.f)) return 0.f;
    const float nl = std::fabs(dot(sp.ns, d));
    const float ngl = dot(sp.ng, d) * (dot(sp.ns, d) < 0.f ? -1.f : 1.f);
    const float c = sp.lift_cutoff;
    return nl < c ? clampf(2.f - (ngl + nl) / c, 0.f, 1.f) : clampf(1.f - ngl / c, 0.f, 1.f);
}

// The shading point as a shadow ray towards d leaves it: lifted by the terminator offset. The
// lifted point is a float rounding of p + lift, so its error bound grows by that rounding.
SurfacePoint lifted(const SurfacePoint& sp, Vec3 d, bool& skip_self, bool& moved) {
    skip_self = true;
    moved = false;
    const float amount = terminator_amount(sp, d);
    if (!(amount > 0.f)) return sp;
    SurfacePoint q = sp;
    q.p = sp.p + sp.lift * amount;
    if (!coord_valid(q.p)) return sp;
    const float qa = max_abs(q.p);
    q.offset = sp.offset + 2.f * (next_float_up(qa) - qa);
    moved = true;
    // Cycles skips the own triangle only when the light is above its plane; below it the
    // lifted ray is meant to hit the triangle when it passes through it.
    skip_self = dot(sp.ng, d) > 0.f;
    return q;
}

}  // namespace

Ray spawn_shadow_ray(const SurfacePoint& sp, Vec3 d, float dist) {
    bool skip_self = true, moved = false;
    const SurfacePoint q = lifted(sp, d, skip_self, moved);
    Ray r = shadow_ray_to(q, d, dist, sp.p + d * dist, 1.f);
    if (!skip_self) r.skip_instance[0] = r.skip_prim[0] = k_no_prim;
    return r;
}

Ray spawn_shadow_ray(const SurfacePoint& sp, const LightSample& ls) {
    bool skip_self = true, moved = false;
    const SurfacePoint q = lifted(sp, ls.wi, skip_self, moved);
    // From the lifted origin to the sampled point (Cycles aims the ray anew from there).
    Vec3 d = ls.wi;
    float dist = ls.dist;
    if (moved && dist < 1e37f) {
        const Vec3 to = ls.position - q.p;
        const float len = length(to);
        if (len > 0.f && is_finite(len)) {
            d = to * (1.f / len);
            dist = len;
        }
    }
    Ray r = shadow_ray_to(q, d, dist, ls.position, ls.cos_light);
    if (!skip_self) r.skip_instance[0] = r.skip_prim[0] = k_no_prim;
    // The emissive triangle sampled is not its own occluder.
    r.skip_instance[1] = ls.instance;
    r.skip_prim[1] = ls.prim;
    r.shadow_sets = ls.shadow_sets;
    return r;
}

}  // namespace restir
