// Embree ray-floor measurement (see ray_floor.h).
#include "restir/render/ray_floor.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <vector>

#include "restir/accel/embree_scene.h"
#include "restir/core/parallel.h"
#include "restir/core/rng.h"
#include "restir/render/surface.h"
#include "restir/scene/light.h"

namespace restir {

RayFloor measure_ray_floor(const Scene& scene, uint32_t width, uint32_t height, uint32_t shadow_per_pixel,
                           uint32_t seed, int threads, uint32_t repetitions) {
    RayFloor out;
    const unsigned nt = resolve_thread_count(threads);
    const uint64_t n = uint64_t(width) * height;
    std::vector<SurfacePoint> sp(n);
    std::vector<uint8_t> valid(n, 0);
    const uint32_t rows_per_item = 4;
    const uint64_t items = (height + rows_per_item - 1) / rows_per_item;
    repetitions = std::max(1u, repetitions);
    double best_primary = 1e30, best_shadow = 1e30;
    for (uint32_t rep = 0; rep < repetitions; ++rep) {
        auto t0 = std::chrono::steady_clock::now();
        parallel_for(items, nt, [&](uint64_t item, unsigned) {
            for (uint32_t y = uint32_t(item) * rows_per_item; y < std::min(height, uint32_t(item + 1) * rows_per_item); ++y) {
                for (uint32_t x = 0; x < width; ++x) {
                    const CameraRay cr = generate_camera_ray(scene.camera(), x + 0.5f, y + 0.5f, width, height);
                    Hit h;
                    const uint64_t i = uint64_t(y) * width + x;
                    if (scene.accel().intersect(cr.ray, h)) {
                        sp[i] = make_surface_point(scene, cr.ray, h);
                        valid[i] = 1;
                    }
                }
            }
        });
        best_primary = std::min(best_primary, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
        const DiscreteDistribution& dist = scene.light_distribution();
        std::atomic<uint64_t> shadow{0};
        t0 = std::chrono::steady_clock::now();
        parallel_for(items, nt, [&](uint64_t item, unsigned) {
            uint64_t local = 0;
            for (uint32_t y = uint32_t(item) * rows_per_item; y < std::min(height, uint32_t(item + 1) * rows_per_item); ++y) {
                for (uint32_t x = 0; x < width; ++x) {
                    const uint64_t i = uint64_t(y) * width + x;
                    if (!valid[i] || dist.empty()) continue;
                    Rng rng(seed, i, rep, 77);
                    for (uint32_t k = 0; k < shadow_per_pixel; ++k) {
                        float pmf;
                        const float u = rng.uniform();
                        const float v = rng.uniform();
                        const LightDesc& l = scene.light(dist.sample(u, v, &pmf));
                        LightSample ls;
                        const LightSampleContext ctx{sp[i].p, sp[i].ns};
                        if (!sample_light(l, ctx, rng.uniform2(), ls)) continue;
                        (void)scene.accel().occluded(spawn_shadow_ray(sp[i], ls));
                        ++local;
                    }
                }
            }
            shadow.fetch_add(local);
        });
        best_shadow = std::min(best_shadow, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
        out.shadow_rays = shadow.load();
    }
    out.primary_rays = n;
    out.ns_per_primary = best_primary * 1e9 / double(std::max<uint64_t>(n, 1));
    out.ns_per_shadow = out.shadow_rays ? best_shadow * 1e9 / double(out.shadow_rays) : 0.0;
    return out;
}

}  // namespace restir
