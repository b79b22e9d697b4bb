// The Vector pass (vector_pass.h): Cycles' primitive_motion_vector() for rigid object motion and
// camera motion, over stratified camera rays per pixel.
#include "restir/render/vector_pass.h"

#include <algorithm>
#include <cstring>
#include <vector>

#include "restir/accel/embree_scene.h"
#include "restir/core/parallel.h"
#include "restir/core/rng.h"
#include "restir/core/sanitize.h"
#include "restir/render/surface.h"

namespace restir {

namespace {

constexpr uint32_t kStreamVector = 0x7ec7u;  // random stream of this pass

struct StepData {
    const MotionStep* step = nullptr;
    Transform camera_from_world;
    std::vector<const Transform*> world_from_object;  // per instance; null = current transform
};

bool prepare(const Scene& sc, const MotionStep* step, StepData& d) {
    if (step == nullptr) return false;
    if (!step->camera.world_from_camera.inverse(d.camera_from_world)) return false;
    d.step = step;
    d.world_from_object.assign(sc.instances().size(), nullptr);
    for (size_t i = 0; i < sc.instances().size(); ++i) {
        const auto it = step->world_from_object.find(sc.instances()[i].key);
        // An unchanged transform is skipped: the round trip through object space is not exact,
        // and a still object should read exactly 0 (the Vector Blur node's minimum speed).
        if (it != step->world_from_object.end() &&
            std::memcmp(&it->second, &sc.instances()[i].world_from_object, sizeof(Transform)) != 0)
            d.world_from_object[i] = &it->second;
    }
    return true;
}

// Film position of world point p (at the current time, on instance `inst`) at the step's time.
bool step_position(const Scene& sc, const StepData& d, uint32_t inst, Vec3 p, uint32_t w, uint32_t h, Vec2& out) {
    Vec3 q = p;
    if (const Transform* t = d.world_from_object[inst]) q = t->point(sc.instances()[inst].object_from_world.point(p));
    float fx, fy, depth;
    if (!is_finite(q) || !project_to_film(d.step->camera, d.camera_from_world, q, w, h, fx, fy, depth)) return false;
    out = {fx, fy};
    return true;
}

}  // namespace

void render_vector_pass(const Scene& sc, const Camera& camera, const MotionStep* pre, const MotionStep* post,
                        uint32_t width, uint32_t height, const VectorPassParams& params, float* out) {
    const uint64_t n_pix = uint64_t(width) * height;
    std::fill(out, out + n_pix * 4, 0.f);
    Transform camera_from_world;
    if (n_pix == 0 || !camera.world_from_camera.inverse(camera_from_world)) return;
    StepData dpre, dpost;
    const bool has_pre = prepare(sc, pre, dpre), has_post = prepare(sc, post, dpost);
    if (!has_pre && !has_post) return;
    const FilterSampler filter(params.filter_width, params.filter_type);
    const uint32_t spp = std::clamp(params.samples, 1u, 256u);
    const uint64_t rows = height;
    parallel_for(rows, resolve_thread_count(params.threads), [&](uint64_t y, unsigned) {
        for (uint32_t x = 0; x < width; ++x) {
            const uint64_t pix = y * width + x;
            Rng rng(params.seed, pix, 0, kStreamVector);
            const Vec2 shift = rng.uniform2();
            double sum[4] = {0, 0, 0, 0};
            uint32_t n_pre = 0, n_post = 0;
            for (uint32_t s = 0; s < spp; ++s) {
                const Vec2 off = filter.sample(r2_point(s, shift));
                const CameraRay cr =
                    generate_camera_ray(camera, float(x) + 0.5f + off.x, float(y) + 0.5f + off.y, width, height);
                Hit hit;
                if (!sc.accel().intersect(cr.ray, hit) || hit.instance >= sc.instances().size()) continue;
                const Vec3 p = cr.ray.org + cr.ray.dir * hit.t;
                float cx, cy, depth;
                if (!project_to_film(camera, camera_from_world, p, width, height, cx, cy, depth)) continue;
                Vec2 q;
                if (has_pre && step_position(sc, dpre, hit.instance, p, width, height, q)) {
                    sum[0] += double(q.x) - cx;
                    sum[1] += double(q.y) - cy;
                    ++n_pre;
                }
                if (has_post && step_position(sc, dpost, hit.instance, p, width, height, q)) {
                    sum[2] += double(cx) - q.x;
                    sum[3] += double(cy) - q.y;
                    ++n_post;
                }
            }
            float* o = out + pix * 4;
            if (n_pre) {
                o[0] = float(sum[0] / n_pre);
                o[1] = float(sum[1] / n_pre);
            }
            if (n_post) {
                o[2] = float(sum[2] / n_post);
                o[3] = float(sum[3] / n_post);
            }
            for (int c = 0; c < 4; ++c)
                if (!is_finite(o[c])) o[c] = 0.f;
        }
    });
}

}  // namespace restir
