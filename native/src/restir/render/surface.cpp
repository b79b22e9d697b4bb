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

SurfacePoint make_surface_point(const Scene& scene, const Ray& ray, const Hit& hit) {
    SurfacePoint sp;
    const Instance& inst = scene.instances()[hit.instance];
    const Mesh& mesh = scene.meshes()[inst.mesh];
    const uint32_t t = hit.prim;
    const uint32_t i0 = mesh.indices[3 * t], i1 = mesh.indices[3 * t + 1], i2 = mesh.indices[3 * t + 2];
    const Vec3 a = inst.world_from_object.point(mesh.positions[i0]);
    const Vec3 b = inst.world_from_object.point(mesh.positions[i1]);
    const Vec3 c = inst.world_from_object.point(mesh.positions[i2]);
    const float u = hit.u, v = hit.v, w = 1.f - u - v;
    sp.p = a * w + b * u + c * v;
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
        const Vec3 n_obj = mesh.corner_normals[3 * t] * w + mesh.corner_normals[3 * t + 1] * u +
                           mesh.corner_normals[3 * t + 2] * v;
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
    if (!mesh.corner_uvs.empty()) {
        const Vec2 t0 = mesh.corner_uvs[3 * t], t1 = mesh.corner_uvs[3 * t + 1], t2 = mesh.corner_uvs[3 * t + 2];
        sp.uv = {t0.x * w + t1.x * u + t2.x * v, t0.y * w + t1.y * u + t2.y * v};
    }
    const uint32_t slot = mesh.material_slot.empty() ? 0u : mesh.material_slot[t];
    sp.material = inst.material_ids[std::min<size_t>(slot, inst.material_ids.size() - 1)];
    sp.instance = hit.instance;
    sp.prim = t;
    sp.offset = 1e-5f * std::max(max_abs(sp.p), 1e-3f * scene.scene_radius()) + 1e-7f * scene.scene_radius();
    return sp;
}

const Material& surface_material(const Scene& scene, const SurfacePoint& sp) {
    return sp.material < scene.materials().size() ? scene.materials()[sp.material] : default_material();
}

Ray spawn_ray(const SurfacePoint& sp, Vec3 d, float tfar) {
    Ray r;
    const Vec3 n = dot(d, sp.ng) >= 0.f ? sp.ng : -sp.ng;
    r.org = sp.p + n * sp.offset;
    r.dir = d;
    r.tnear = 0.f;
    r.tfar = tfar;
    return r;
}

Ray spawn_shadow_ray(const SurfacePoint& sp, Vec3 d, float dist) {
    Ray r = spawn_ray(sp, d, dist);
    if (dist < 1e37f) r.tfar = std::max(0.f, dist * (1.f - 1e-4f) - 2.f * sp.offset);
    return r;
}

}  // namespace restir
