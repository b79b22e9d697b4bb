// Embree 4 at arm's length: the only code that includes <embree4/rtcore.h>.
// One shared RTCDevice (error callback, created on first use), one BLAS per mesh, instances in a
// top-level scene, and a separate scene of user-geometry primitives for the analytic light
// shapes (spheres, disks, rectangles) so BSDF rays can hit lights without an O(#lights) loop.
// Self-hit rejection by primitive (as Cycles does): a ray may name up to two triangles (the one it
// leaves, and for a shadow ray the emissive triangle it aims at) that its queries ignore, through
// an Embree argument filter. Rays naming none are traced without a filter, unless the scene has
// alpha-tested instances or the ray is shadow-linked (the same filter handles both).
// Embree itself has no minimum distance: with tnear = 0 and the origin exactly on a triangle it
// reports that triangle at t = 0 for every direction (measured with Embree 4.4, the version Blender
// ships), so a spawned ray needs both the skip and an origin that clears its error bound.
// Every ray is validated (core/sanitize.h ray_valid) before it reaches Embree; an invalid ray
// reports a miss / unoccluded and is counted.
// Layering: accel/ sits under scene/ (as in Cycles and Mitsuba) and knows only core/: it takes
// triangle arrays, instance transforms and light shapes as callbacks, never a Scene.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include "restir/core/math.h"
#include "restir/core/ray.h"

namespace restir {

struct MeshAccel;

// One mesh's triangles as the accel reads them (object space; arrays owned by the caller for the
// duration of build_mesh_accel()).
struct TriangleMeshInput {
    const Vec3* positions = nullptr;
    size_t num_positions = 0;
    const uint32_t* indices = nullptr;   // 3 per triangle
    const uint8_t* tri_valid = nullptr;  // per triangle, 0 = dropped (made degenerate); null = all valid
    uint32_t num_triangles = 0;
};

// The BVH of one mesh (an Embree scene in object space). Scene::commit builds one per mesh that
// has none; a mesh shared into a later Scene keeps its BVH, so that Scene builds only the top
// level of instances. Build errors other than out-of-memory (thrown) become the EmbreeScene's
// build_error().
// `cancel` (optional): polled by Embree's build progress monitor; once set, the build stops and
// BuildCancelled is thrown (Esc during Blender's "Building BVH", which takes seconds at 10^6
// triangles).
std::shared_ptr<const MeshAccel> build_mesh_accel(const TriangleMeshInput& mesh,
                                                  const std::atomic<bool>* cancel = nullptr);

struct BuildCancelled : std::runtime_error {
    BuildCancelled() : std::runtime_error("BVH build cancelled") {}
};

// One instance of the top level: a mesh BVH and its transform. An instance without a BVH (null)
// is left out but keeps its index, so hits name instances by their position in the list.
struct InstanceInput {
    std::shared_ptr<const MeshAccel> blas;
    Transform world_from_object;
    // Shadow linking: the instance's blocker set (0-63, 0 = listed in no blocker collection). A
    // shadow ray passes it when the ray's Ray::shadow_sets has bit blocker_set off.
    uint8_t blocker_set = 0;
    // Its geometry has alpha (AlphaSource): rays pass its triangles stochastically.
    bool alpha = false;
};

// Alpha-tested geometry: alpha(user, instance, prim, u, v) in [0, 1] at a hit of an instance
// flagged `alpha`; a ray passes the hit with probability 1 - alpha, decided by a hash of the ray
// and the triangle (deterministic for a given ray; independent between rays).
struct AlphaSource {
    const void* user = nullptr;
    float (*alpha)(const void* user, uint32_t instance, uint32_t prim, float u, float v) = nullptr;
};

// Analytic light shapes as user primitives: prim i has id ids[i] (what intersect_lights returns);
// bounds() and intersect() are called with `user` (which must outlive the EmbreeScene).
struct ShapeSource {
    std::vector<uint32_t> ids;
    const void* user = nullptr;
    void (*bounds)(const void* user, uint32_t id, Vec3& lo, Vec3& hi) = nullptr;
    // Nearest hit t in (tnear, tfar), or a negative value for none.
    float (*intersect)(const void* user, uint32_t id, Vec3 org, Vec3 dir, float tnear, float tfar) = nullptr;
};

// Embree library version and build info, for diagnostics and the in-Blender tests.
struct EmbreeInfo {
    int version = 0;  // e.g. 40400
    std::string version_string;
    std::string last_error;
};
EmbreeInfo embree_info();

// The queries one thread made while recording was on: the ray floor (render/ray_floor.h) replays
// them with the same calls (packets as packets), so that a frame costs at least its floor.
struct RayLog {
    enum class Kind : uint8_t { Intersect, Intersect8, Occluded, Occluded8, Lights };
    struct Call {
        Kind kind;
        uint8_t count;   // rays of the call
        uint64_t first;  // its first ray in `rays`
    };
    std::vector<Call> calls;
    std::vector<Ray> rays;
};
// Recording: between begin and end, every thread's queries append to a log of its own (made on
// its first query). Meant for one measured frame; not for concurrent sessions.
void begin_ray_recording();
std::vector<std::unique_ptr<RayLog>> end_ray_recording();

class EmbreeScene {
  public:
    // Throws BuildCancelled when `cancel` (optional) is set during the build.
    EmbreeScene(const std::vector<InstanceInput>& instances, const ShapeSource& shapes,
                const std::atomic<bool>* cancel = nullptr, const AlphaSource& alpha = AlphaSource());
    ~EmbreeScene();
    EmbreeScene(const EmbreeScene&) = delete;
    EmbreeScene& operator=(const EmbreeScene&) = delete;

    // Closest hit against the triangle geometry. False on miss or invalid ray.
    bool intersect(const Ray& ray, Hit& hit) const;
    // Closest hits of up to 8 coherent rays (a row of primary rays) as one Embree packet; invalid
    // rays are masked off. hit_out[i] is false on a miss or an invalid ray.
    void intersect8(const Ray* rays, uint32_t count, Hit* hits, bool* hit_out) const;
    // Any hit against the triangle geometry in (tnear, tfar).
    bool occluded(const Ray& ray) const;
    // Occlusion of up to 8 rays as one Embree packet (shadow rays of neighbouring pixels).
    // Invalid rays report "not occluded", as occluded() does.
    void occluded8(const Ray* rays, uint32_t count, bool* occluded_out) const;
    // Closest analytic light shape hit in (tnear, tfar): returns the light index or -1.
    int intersect_lights(const Ray& ray, float* t) const;
    // Every analytic light shape along the ray in (tnear, tfar), nearest first, at most `max`.
    // Light shapes are transparent, as in Cycles: a ray adds the emission of each light it passes
    // and goes on to the surface behind.
    uint32_t intersect_lights_all(const Ray& ray, uint32_t max, int* lights, float* ts) const;

    // Runs one log's queries again (the ray floor).
    void replay(const RayLog& log) const;

    uint64_t invalid_rays() const { return m_invalid_rays.load(std::memory_order_relaxed); }
    const std::string& build_error() const { return m_build_error; }

  private:
    struct Impl;
    std::unique_ptr<Impl> m_impl;
    mutable std::atomic<uint64_t> m_invalid_rays{0};
    std::string m_build_error;
};

}  // namespace restir
