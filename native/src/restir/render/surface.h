// Primary-hit helpers shared by every integrator: camera rays and the shading point (position,
// geometric and shading normals, material) reconstructed from an Embree hit.
#pragma once

#include <cstdint>

#include "restir/accel/embree_scene.h"
#include "restir/core/math.h"
#include "restir/scene/scene.h"

namespace restir {

struct CameraRay {
    Ray ray;
    Vec3 forward;  // camera view axis in world space (for view-axis depth)
};

// Ray through film position (fx, fy) in pixels, y = 0 at the bottom row (Blender's rect order).
CameraRay generate_camera_ray(const Camera& cam, float fx, float fy, uint32_t width, uint32_t height);

// Inverse of generate_camera_ray: film position (pixels, y up) and view-axis depth of a world
// point. Returns false behind the camera or for non-finite results.
bool project_to_film(const Camera& cam, const Transform& camera_from_world, Vec3 p, uint32_t width, uint32_t height,
                     float& fx, float& fy, float& depth);

struct SurfacePoint {
    Vec3 p;            // world position
    Vec3 ng;           // unit geometric normal, flipped to face the incoming ray's origin
    Vec3 ns;           // unit shading normal on the same side as ng
    Vec2 uv;
    uint32_t material = 0;
    uint32_t instance = 0;
    uint32_t prim = 0;
    float offset = 0.f;  // ray-origin offset scaled to |p| (S18/S19)
};

// Material used for triangles whose slot points nowhere (grey diffuse, like Blender's default).
const Material& default_material();

SurfacePoint make_surface_point(const Scene& scene, const Ray& ray, const Hit& hit);

const Material& surface_material(const Scene& scene, const SurfacePoint& sp);

// Ray leaving sp towards direction d (unit), offset along the geometric normal on d's side.
Ray spawn_ray(const SurfacePoint& sp, Vec3 d, float tfar = 3.0e38f);
// Shadow ray from sp to a point at distance `dist` along d, shortened so it does not hit the
// light's own surface.
Ray spawn_shadow_ray(const SurfacePoint& sp, Vec3 d, float dist);

}  // namespace restir
