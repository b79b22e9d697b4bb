// Primary-hit helpers shared by every integrator: camera rays and the shading point (position,
// geometric and shading normals, material) reconstructed from an Embree hit.
#pragma once

#include <cstdint>

#include "restir/core/math.h"
#include "restir/core/ray.h"
#include "restir/scene/light.h"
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
    Vec3 p;             // world position
    Vec3 ng;            // unit geometric normal, flipped to face the incoming ray's origin
    Vec3 ns;            // unit shading normal on the same side as ng
    Vec3 ns_base{0.f};  // with a normal map: the shading normal before it (else zero)
    Vec2 uv;
    uint32_t material = 0;
    uint32_t instance = k_no_prim;  // the triangle hit (k_no_prim when rebuilt from a G-buffer)
    uint32_t prim = k_no_prim;
    float offset = 0.f;  // floating-point error bound of p along ng (surface_error_offset)
    // Shadow-terminator geometry offset (terminator_lift): the full lift of shadow-ray origins
    // off a smooth-shaded triangle, and the object's cutoff (0: off, flat or not a mesh).
    Vec3 lift;
    float lift_cutoff = 0.f;
};

// Material used for triangles whose slot points nowhere (grey diffuse, like Blender's default).
const Material& default_material();

SurfacePoint make_surface_point(const Scene& scene, const Ray& ray, const Hit& hit);

const Material& surface_material(const Scene& scene, const SurfacePoint& sp);

// Base colour, roughness and metallic of a textured material at mesh UV `uv` (the material's
// constants for the inputs that are not textured).
ShadingInputs surface_inputs(const Scene& scene, const Material& m, Vec2 uv);

// Radiance the surface at sp emits (two-sided): the material's emission, times its emission
// texture at sp's UV when it has one (the same value the triangle's light samples carry there).
Vec3 surface_emission(const Scene& scene, const Material& m, const SurfacePoint& sp);

// The BSDF at sp seen from wo: untextured materials cost one branch more than Bsdf(m, ...).
inline Bsdf surface_bsdf(const Scene& scene, const Material& m, const SurfacePoint& sp, Vec3 wo) {
    if (!m.textured) return Bsdf(m, wo, sp.ns, sp.ng, sp.ns_base);
    return Bsdf(m, surface_inputs(scene, m, sp.uv), wo, sp.ns, sp.ng, sp.ns_base);
}

// Distance along ng that certainly clears the triangle's plane as Embree tests it: the rounding
// of the float hit point p (p_exact: the same point in double) plus a bound of Embree's own error
// (instance transform, triangle test; object-space p_obj, triangle extent around it), in the
// manner of pbrt-v4's error bounds. At most a few ulps of |p|; no absolute epsilon.
float surface_error_offset(const Instance& inst, Vec3 p, const double p_exact[3], Vec3 p_obj, Vec3 ng,
                           float extent_obj);

// Hanika's shadow-terminator offset ("Hacking the Shadow Terminator", Ray Tracing Gems II ch. 4),
// as Cycles applies it (kernel/light/sample.h, shadow_ray_smooth_surface_offset): the height, above
// the flat triangle, of the curved surface its corner normals describe (a parabola through the
// corners, bounded by the tangent planes at the corners), along the interpolated normal, world
// space. b0, b1, b2: barycentric weights of the triangle's corners; ng: the world geometric normal
// on the viewer's side. Zero for a triangle without corner normals.
Vec3 terminator_lift(const Mesh& mesh, uint32_t tri, const Transform& world_from_object, float b0, float b1, float b2,
                     Vec3 ng);

// Ray leaving sp towards direction d (unit): origin pushed past the error bound along the
// geometric normal on d's side (pbrt-v4 OffsetRayOrigin), and skipping sp's own triangle.
Ray spawn_ray(const SurfacePoint& sp, Vec3 d, float tfar = 3.0e38f);
// Shadow ray from sp towards a light sample: origin lifted by sp.lift near the shadow terminator
// (Cycles' shadow_ray_offset: in full where the light is at or below the flat facet's horizon,
// blended out over sp.lift_cutoff of cosine; the own triangle may then be hit when the light is
// below it), ends short of the sampled point by the points' error
// bounds (divided by the cosine at the light), never by a relative epsilon, and skips the sampled
// emissive triangle.
Ray spawn_shadow_ray(const SurfacePoint& sp, const LightSample& ls);
// The same for a target at `dist` along d of unknown orientation (cosine 1, no emitter triangle).
Ray spawn_shadow_ray(const SurfacePoint& sp, Vec3 d, float dist);

}  // namespace restir
