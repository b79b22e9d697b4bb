// Rays and hits as every layer names them (camera, shading, reuse), without Embree: only
// accel/ traces them (accel/embree_scene.h), but code that only builds or reads a ray needs
// nothing more than this header.
#pragma once

#include <cstdint>

#include "restir/core/math.h"

namespace restir {

// "No primitive": the instance/primitive id of a ray that skips nothing.
constexpr uint32_t k_no_prim = 0xffffffffu;

struct Ray {
    Vec3 org;
    Vec3 dir;
    float tnear = 0.f;
    float tfar = 3.0e38f;
    // Triangles (instance index, primitive index) this ray never hits; k_no_prim = unused slot.
    uint32_t skip_instance[2] = {k_no_prim, k_no_prim};
    uint32_t skip_prim[2] = {k_no_prim, k_no_prim};
    // Shadow linking: the shadow sets of the light this ray tests (LightDesc::shadow_sets). An
    // object whose blocker set b has its bit off is passed through; all bits = every object.
    uint64_t shadow_sets = ~uint64_t(0);
    // The ray needs the argument filter (a triangle to skip, or objects it passes through).
    bool has_skip() const {
        return skip_instance[0] != k_no_prim || skip_instance[1] != k_no_prim || shadow_sets != ~uint64_t(0);
    }
};

struct Hit {
    float t = 0.f;
    uint32_t instance = 0;
    uint32_t prim = 0;
    float u = 0.f, v = 0.f;  // barycentrics of vertices 1 and 2
};

}  // namespace restir
