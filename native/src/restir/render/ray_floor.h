// Embree ray-floor measurement: the cost of the rays a frame traces, with
// nothing else. Primary rays through pixel centres, and "ReSTIR-like" shadow rays from each
// primary hit to a point on a power-sampled light, traced in pixel order with the same
// single-ray API the renderer uses. Frame time / floor time tells how much the rest costs.
#pragma once

#include <cstdint>

#include "restir/scene/scene.h"

namespace restir {

struct RayFloor {
    uint64_t primary_rays = 0;
    uint64_t shadow_rays = 0;
    double ns_per_primary = 0.0;  // wall ns per ray on `threads` workers
    double ns_per_shadow = 0.0;
};

RayFloor measure_ray_floor(const Scene& scene, uint32_t width, uint32_t height, uint32_t shadow_per_pixel,
                           uint32_t seed, int threads, uint32_t repetitions);

}  // namespace restir
