// Embree 4 scene building and ray queries (see embree_scene.h).
//
// Struct-size safety: our headers (Embree 4.3.3) are compiled against Blender's 4.4.0 library,
// whose RTC_MAX_INSTANCE_LEVEL_COUNT we cannot read at run time. RTCRayHit is therefore embedded
// in a padded struct with the extra instance-ID slots pre-set to RTC_INVALID_GEOMETRY_ID, and we
// never allocate an RTCRayQueryContext ourselves (Embree creates its own when args->context is
// NULL). See docs/embree.md.
//
// Self-hit rejection: triangle geometries enable argument filters
// (rtcSetGeometryEnableFilterFunctionFromArguments; scenes carry
// RTC_SCENE_FLAG_FILTER_FUNCTION_IN_ARGUMENTS). A query whose rays name triangles to skip passes
// skip_filter in RTCIntersectArguments/RTCOccludedArguments. The filter finds its ray's skip list
// through a thread-local pointer and the ray id (the lane index), because the per-query data
// could otherwise only travel in an RTCRayQueryContext, whose layout depends on the library's
// instance-level count (see above). Embree runs the filter on the calling thread.
// The same filter passes shadow rays through objects outside their light's shadow sets (shadow
// linking: Ray::shadow_sets, InstanceInput::blocker_set) and passes any ray through alpha-tested
// surfaces with probability 1 - alpha (InstanceInput::alpha, AlphaSource); a scene with such
// surfaces runs every query through it.
#include "restir/accel/embree_scene.h"

#include <embree4/rtcore.h>

#include <algorithm>
#include <cstring>
#include <mutex>
#include <stdexcept>

#include "restir/core/sanitize.h"

namespace restir {

namespace {

std::mutex g_error_mutex;
std::string g_last_error;

void error_callback(void*, RTCError code, const char* str) {
    std::lock_guard<std::mutex> lock(g_error_mutex);
    g_last_error = std::string("Embree error ") + std::to_string(int(code)) + ": " + (str ? str : "");
}

RTCDevice shared_device() {
    // One device per process, never released: Embree's device owns thread-local state that
    // must outlive every scene, and Blender may create many engine instances.
    static RTCDevice device = [] {
        RTCDevice d = rtcNewDevice("verbose=0");
        if (!d) throw std::runtime_error("rtcNewDevice failed (Embree 4 not usable)");
        rtcSetDeviceErrorFunction(d, error_callback, nullptr);
        return d;
    }();
    return device;
}

struct alignas(16) PaddedRayHit {
    RTCRayHit rh;
    unsigned pad[16];  // room for a library built with more instance levels
};

void init_rayhit(PaddedRayHit& p, const Ray& ray) {
    std::memset(p.pad, 0xff, sizeof(p.pad));
    RTCRay& r = p.rh.ray;
    r.org_x = ray.org.x;
    r.org_y = ray.org.y;
    r.org_z = ray.org.z;
    r.dir_x = ray.dir.x;
    r.dir_y = ray.dir.y;
    r.dir_z = ray.dir.z;
    r.tnear = ray.tnear;
    r.tfar = ray.tfar;
    r.time = 0.f;
    r.mask = 0xffffffffu;
    r.id = 0;
    r.flags = 0;
    p.rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    p.rh.hit.primID = RTC_INVALID_GEOMETRY_ID;
    for (unsigned l = 0; l < RTC_MAX_INSTANCE_LEVEL_COUNT; ++l) p.rh.hit.instID[l] = RTC_INVALID_GEOMETRY_ID;
}

struct alignas(32) PaddedRayHit8 {
    RTCRayHit8 rh;
    unsigned pad[8 * 8];  // room for more instance levels in the library's RTCHit8 (SoA, appended)
};

struct alignas(16) PaddedRay {
    RTCRay r;
    unsigned pad[16];
};

// Arguments structs may be larger in the library (RTC_MIN_WIDTH builds append a field).
struct PaddedIntersectArgs {
    RTCIntersectArguments a;
    unsigned pad[8];
    PaddedIntersectArgs() {
        std::memset(this, 0, sizeof(*this));
        rtcInitIntersectArguments(&a);
    }
};
struct PaddedOccludedArgs {
    RTCOccludedArguments a;
    unsigned pad[8];
    PaddedOccludedArgs() {
        std::memset(this, 0, sizeof(*this));
        rtcInitOccludedArguments(&a);
    }
};

// Rays of the query running on this thread, indexed by RTCRay::id, and the scene's blocker sets
// (shadow linking) per instance.
thread_local const Ray* t_filter_rays = nullptr;
thread_local uint32_t t_filter_count = 0;
thread_local const uint8_t* t_filter_blocker = nullptr;
thread_local uint32_t t_filter_blocker_count = 0;
// Alpha-tested instances (InstanceInput::alpha) and the scene's AlphaSource.
thread_local const uint8_t* t_filter_alpha = nullptr;
thread_local uint32_t t_filter_alpha_count = 0;
thread_local const AlphaSource* t_alpha_source = nullptr;

uint64_t mix64(uint64_t z) {
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}

// A uniform number in [0, 1) from the ray (origin, direction) and the triangle: the same ray
// decides the same way at the same triangle, any other ray independently.
float alpha_uniform(RTCRayN* ray, unsigned n, unsigned i, unsigned inst, unsigned prim) {
    uint32_t b[6];
    const float f[6] = {RTCRayN_org_x(ray, n, i), RTCRayN_org_y(ray, n, i), RTCRayN_org_z(ray, n, i),
                        RTCRayN_dir_x(ray, n, i), RTCRayN_dir_y(ray, n, i), RTCRayN_dir_z(ray, n, i)};
    std::memcpy(b, f, sizeof(b));
    uint64_t h = mix64((uint64_t(inst) << 32) ^ prim ^ 0x9e3779b97f4a7c15ull);
    for (uint32_t w : b) h = mix64(h ^ w);
    return float(h >> 40) * 0x1p-24f;
}

void skip_filter(const RTCFilterFunctionNArguments* args) {
    const Ray* rays = t_filter_rays;
    if (!rays) return;
    RTCRayN* ray = args->ray;
    RTCHitN* hit = args->hit;
    for (unsigned i = 0; i < args->N; ++i) {
        if (args->valid[i] != -1) continue;
        const unsigned id = RTCRayN_id(ray, args->N, i);
        if (id >= t_filter_count) continue;
        const Ray& r = rays[id];
        const unsigned inst = RTCHitN_instID(hit, args->N, i, 0);
        const unsigned prim = RTCHitN_primID(hit, args->N, i);
        // Alpha: the surface is there with probability alpha (Cycles' transparency, in
        // expectation: a shadow ray's transmittance and a camera ray's mix are 1 - alpha).
        if (inst < t_filter_alpha_count && t_filter_alpha[inst] && t_alpha_source) {
            const float a = t_alpha_source->alpha(t_alpha_source->user, inst, prim, RTCHitN_u(hit, args->N, i),
                                                  RTCHitN_v(hit, args->N, i));
            if (!(a >= 1.f) && !(alpha_uniform(ray, args->N, i, inst, prim) < a)) {
                args->valid[i] = 0;
                continue;
            }
        }
        for (int k = 0; k < 2; ++k)
            if (r.skip_instance[k] == inst && r.skip_prim[k] == prim) args->valid[i] = 0;
        // Shadow linking, as Cycles' intersection_skip_shadow_link: an object of blocker set b
        // is passed when bit b of the light's shadow sets is off.
        if (r.shadow_sets != ~uint64_t(0)) {
            const uint32_t b = inst < t_filter_blocker_count ? t_filter_blocker[inst] : 0u;
            if (((r.shadow_sets >> b) & 1u) == 0) args->valid[i] = 0;
        }
    }
}

// What the filter reads besides the rays: one per EmbreeScene.
struct FilterData {
    std::vector<uint8_t> blocker;  // per instance index (InstanceInput::blocker_set), or empty
    std::vector<uint8_t> alpha;    // per instance index: alpha-tested (InstanceInput::alpha), or empty
    AlphaSource alpha_source;
};

// Installs the thread's filter rays and the scene's FilterData for the lifetime of one query.
struct FilterScope {
    FilterScope(const Ray* rays, uint32_t count, const FilterData& d) {
        t_filter_rays = rays;
        t_filter_count = count;
        t_filter_blocker = d.blocker.data();
        t_filter_blocker_count = uint32_t(d.blocker.size());
        t_filter_alpha = d.alpha.data();
        t_filter_alpha_count = uint32_t(d.alpha.size());
        t_alpha_source = &d.alpha_source;
    }
    ~FilterScope() {
        t_filter_rays = nullptr;
        t_filter_count = 0;
        t_filter_blocker = nullptr;
        t_filter_blocker_count = 0;
        t_filter_alpha = nullptr;
        t_filter_alpha_count = 0;
        t_alpha_source = nullptr;
    }
};

bool any_skip(const Ray* rays, uint32_t count, const int* valid) {
    for (uint32_t i = 0; i < count; ++i)
        if (valid[i] == -1 && rays[i].has_skip()) return true;
    return false;
}

// ---- Analytic light shapes as user geometry ----------------------------------------------------

void light_bounds(const RTCBoundsFunctionArguments* args) {
    const auto* shapes = static_cast<const ShapeSource*>(args->geometryUserPtr);
    Vec3 lo, hi;
    shapes->bounds(shapes->user, shapes->ids[args->primID], lo, hi);
    RTCBounds* b = args->bounds_o;
    b->lower_x = lo.x;
    b->lower_y = lo.y;
    b->lower_z = lo.z;
    b->upper_x = hi.x;
    b->upper_y = hi.y;
    b->upper_z = hi.z;
}

void light_intersect(const RTCIntersectFunctionNArguments* args) {
    const auto* shapes = static_cast<const ShapeSource*>(args->geometryUserPtr);
    const uint32_t id = shapes->ids[args->primID];
    RTCRayHitN* rh = args->rayhit;
    RTCRayN* ray = RTCRayHitN_RayN(rh, args->N);
    RTCHitN* hit = RTCRayHitN_HitN(rh, args->N);
    for (unsigned i = 0; i < args->N; ++i) {
        if (args->valid[i] != -1) continue;
        const Vec3 org(RTCRayN_org_x(ray, args->N, i), RTCRayN_org_y(ray, args->N, i), RTCRayN_org_z(ray, args->N, i));
        const Vec3 dir(RTCRayN_dir_x(ray, args->N, i), RTCRayN_dir_y(ray, args->N, i), RTCRayN_dir_z(ray, args->N, i));
        const float tnear = RTCRayN_tnear(ray, args->N, i);
        float& tfar = RTCRayN_tfar(ray, args->N, i);
        const float t = shapes->intersect(shapes->user, id, org, dir, tnear, tfar);
        if (t < 0.f) continue;
        tfar = t;
        RTCHitN_geomID(hit, args->N, i) = args->geomID;
        RTCHitN_primID(hit, args->N, i) = args->primID;
        RTCHitN_u(hit, args->N, i) = 0.f;
        RTCHitN_v(hit, args->N, i) = 0.f;
        RTCHitN_Ng_x(hit, args->N, i) = 0.f;
        RTCHitN_Ng_y(hit, args->N, i) = 0.f;
        RTCHitN_Ng_z(hit, args->N, i) = 1.f;
        RTCHitN_instID(hit, args->N, i, 0) = RTC_INVALID_GEOMETRY_ID;
    }
}

// Packs up to 8 rays into an Embree SoA packet; invalid rays (and unused lanes) are masked off
// and counted. Returns true if any lane is active.
bool pack_ray8(const Ray* rays, uint32_t count, RTCRay8& R, int* valid, std::atomic<uint64_t>& invalid) {
    bool any = false;
    for (uint32_t i = 0; i < 8; ++i) {
        const bool ok = i < count && ray_valid(rays[i].org, rays[i].dir, rays[i].tnear, rays[i].tfar);
        if (i < count && !ok) invalid.fetch_add(1, std::memory_order_relaxed);
        valid[i] = ok ? -1 : 0;
        const Ray& r = ok ? rays[i] : rays[0];
        R.org_x[i] = r.org.x;
        R.org_y[i] = r.org.y;
        R.org_z[i] = r.org.z;
        R.dir_x[i] = ok ? r.dir.x : 0.f;
        R.dir_y[i] = ok ? r.dir.y : 0.f;
        R.dir_z[i] = ok ? r.dir.z : 1.f;
        R.tnear[i] = ok ? r.tnear : 0.f;
        R.tfar[i] = ok ? r.tfar : 0.f;
        R.time[i] = 0.f;
        R.mask[i] = 0xffffffffu;
        R.id[i] = i;
        R.flags[i] = 0;
        any = any || ok;
    }
    return any;
}

}  // namespace

EmbreeInfo embree_info() {
    EmbreeInfo info;
    RTCDevice d = shared_device();
    info.version = int(rtcGetDeviceProperty(d, RTC_DEVICE_PROPERTY_VERSION));
    const int major = info.version / 10000, minor = (info.version / 100) % 100, patch = info.version % 100;
    info.version_string = std::to_string(major) + "." + std::to_string(minor) + "." + std::to_string(patch);
    std::lock_guard<std::mutex> lock(g_error_mutex);
    info.last_error = g_last_error;
    return info;
}

struct MeshAccel {
    RTCScene scene = nullptr;
    std::string error;  // the build's Embree error, if any
    ~MeshAccel() {
        if (scene) rtcReleaseScene(scene);
    }
};

namespace {
// Embree's build progress callback: returning false cancels the build (RTC_ERROR_CANCELLED).
bool build_progress(void* cancel, double) {
    return !static_cast<const std::atomic<bool>*>(cancel)->load(std::memory_order_relaxed);
}
void watch_cancel(RTCScene s, const std::atomic<bool>* cancel) {
    if (cancel) rtcSetSceneProgressMonitorFunction(s, build_progress, const_cast<std::atomic<bool>*>(cancel));
}
void throw_if_cancelled(const std::atomic<bool>* cancel) {
    if (cancel && cancel->load()) throw BuildCancelled();
}
}  // namespace

std::shared_ptr<const MeshAccel> build_mesh_accel(const TriangleMeshInput& mesh, const std::atomic<bool>* cancel) {
    throw_if_cancelled(cancel);
    RTCDevice device = shared_device();
    (void)rtcGetDeviceError(device);  // an earlier, unrelated error must not be reported here
    auto acc = std::make_shared<MeshAccel>();
    RTCScene s = rtcNewScene(device);
    acc->scene = s;
    rtcSetSceneFlags(s, RTCSceneFlags(RTC_SCENE_FLAG_ROBUST | RTC_SCENE_FLAG_FILTER_FUNCTION_IN_ARGUMENTS));
    rtcSetSceneBuildQuality(s, RTC_BUILD_QUALITY_MEDIUM);
    watch_cancel(s, cancel);
    const uint32_t nt = mesh.num_triangles;
    if (nt > 0 && mesh.num_positions > 0) {
        RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
        // Embree reads 16 bytes past the last vertex: the shared buffer must be padded, so we
        // let Embree allocate and copy (one memcpy; numpy arrays are not padded).
        auto* vb = static_cast<float*>(
            rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, sizeof(Vec3), mesh.num_positions));
        auto* ib = static_cast<uint32_t*>(
            rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(uint32_t), nt));
        if (!vb || !ib) {
            rtcReleaseGeometry(g);
            throw std::bad_alloc();
        }
        std::memcpy(vb, mesh.positions, mesh.num_positions * sizeof(Vec3));
        // Invalid triangles (validated in Scene::commit) become degenerate (0,0,0): Embree
        // drops them, and no out-of-range index ever reaches it.
        for (uint32_t t = 0; t < nt; ++t) {
            const bool ok = !mesh.tri_valid || mesh.tri_valid[t];
            for (int k = 0; k < 3; ++k) ib[3 * t + k] = ok ? mesh.indices[3 * t + k] : 0u;
        }
        rtcSetGeometryEnableFilterFunctionFromArguments(g, true);
        rtcCommitGeometry(g);
        rtcAttachGeometryByID(s, g, 0);
        rtcReleaseGeometry(g);
    }
    rtcCommitScene(s);
    const RTCError err = rtcGetDeviceError(device);
    throw_if_cancelled(cancel);  // also a cancel that came after the last progress call
    if (err != RTC_ERROR_NONE) {
        if (err == RTC_ERROR_OUT_OF_MEMORY) throw std::bad_alloc();
        std::lock_guard<std::mutex> lock(g_error_mutex);
        acc->error =
            g_last_error.empty() ? "Embree error " + std::to_string(int(err)) + " building a mesh BVH" : g_last_error;
    }
    return acc;
}

struct EmbreeScene::Impl {
    RTCScene top = nullptr;
    RTCScene light_scene = nullptr;
    std::vector<std::shared_ptr<const MeshAccel>> blas;  // the meshes' own, shared with them
    ShapeSource shapes;
    bool has_lights = false;
    FilterData filter;       // shadow linking and alpha (skip_filter)
    bool has_alpha = false;  // some instance is alpha-tested: every query runs the filter
    ~Impl() {
        if (top) rtcReleaseScene(top);
        if (light_scene) rtcReleaseScene(light_scene);
    }
};

EmbreeScene::EmbreeScene(const std::vector<InstanceInput>& instances, const ShapeSource& shapes,
                         const std::atomic<bool>* cancel, const AlphaSource& alpha)
    : m_impl(std::make_unique<Impl>()) {
    throw_if_cancelled(cancel);
    RTCDevice device = shared_device();
    {
        std::lock_guard<std::mutex> lock(g_error_mutex);
        g_last_error.clear();
    }
    (void)rtcGetDeviceError(device);
    m_impl->top = rtcNewScene(device);
    rtcSetSceneFlags(m_impl->top, RTCSceneFlags(RTC_SCENE_FLAG_ROBUST | RTC_SCENE_FLAG_FILTER_FUNCTION_IN_ARGUMENTS));
    watch_cancel(m_impl->top, cancel);
    m_impl->blas.reserve(instances.size());
    bool any_blocker_set = false, any_alpha = false;
    for (const InstanceInput& inst : instances) {
        any_blocker_set |= inst.blocker_set != 0;
        any_alpha |= inst.alpha;
    }
    if (any_blocker_set) {
        m_impl->filter.blocker.resize(instances.size());
        for (size_t ii = 0; ii < instances.size(); ++ii) m_impl->filter.blocker[ii] = instances[ii].blocker_set;
    }
    if (any_alpha && alpha.alpha) {
        m_impl->filter.alpha.resize(instances.size());
        for (size_t ii = 0; ii < instances.size(); ++ii) m_impl->filter.alpha[ii] = instances[ii].alpha ? 1 : 0;
        m_impl->filter.alpha_source = alpha;
        m_impl->has_alpha = true;
    }
    for (size_t ii = 0; ii < instances.size(); ++ii) {
        const InstanceInput& inst = instances[ii];
        if (!inst.blas) continue;
        // A BVH built for an earlier Scene is reused as it is: moving an object re-commits only
        // this top level.
        m_impl->blas.push_back(inst.blas);
        if (!inst.blas->error.empty() && m_build_error.empty()) m_build_error = inst.blas->error;
        RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_INSTANCE);
        rtcSetGeometryInstancedScene(g, inst.blas->scene);
        rtcSetGeometryTransform(g, 0, RTC_FORMAT_FLOAT3X4_ROW_MAJOR, &inst.world_from_object.m[0][0]);
        rtcCommitGeometry(g);
        rtcAttachGeometryByID(m_impl->top, g, unsigned(ii));
        rtcReleaseGeometry(g);
    }
    rtcCommitScene(m_impl->top);
    if (cancel && cancel->load()) {
        (void)rtcGetDeviceError(device);  // RTC_ERROR_CANCELLED: ours, not a build error
        throw BuildCancelled();
    }

    // Analytic light shapes.
    m_impl->shapes = shapes;
    if (!shapes.bounds || !shapes.intersect) m_impl->shapes.ids.clear();
    m_impl->light_scene = rtcNewScene(device);
    if (!m_impl->shapes.ids.empty()) {
        RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_USER);
        rtcSetGeometryUserPrimitiveCount(g, unsigned(m_impl->shapes.ids.size()));
        rtcSetGeometryUserData(g, &m_impl->shapes);
        rtcSetGeometryBoundsFunction(g, light_bounds, nullptr);
        rtcSetGeometryIntersectFunction(g, light_intersect);
        rtcCommitGeometry(g);
        rtcAttachGeometryByID(m_impl->light_scene, g, 0);
        rtcReleaseGeometry(g);
        m_impl->has_lights = true;
    }
    rtcCommitScene(m_impl->light_scene);

    const RTCError err = rtcGetDeviceError(device);
    if (err != RTC_ERROR_NONE) {
        std::lock_guard<std::mutex> lock(g_error_mutex);
        if (m_build_error.empty())
            m_build_error = g_last_error.empty() ? ("Embree error " + std::to_string(int(err))) : g_last_error;
        if (err == RTC_ERROR_OUT_OF_MEMORY) throw std::bad_alloc();
    }
}

EmbreeScene::~EmbreeScene() = default;

// ---- Ray recording (the ray floor) ----------------------------------------------------------------

namespace {

std::atomic<bool> g_recording{false};
std::atomic<uint64_t> g_record_epoch{0};
std::mutex g_logs_mutex;
std::vector<std::unique_ptr<RayLog>> g_logs;
thread_local RayLog* t_log = nullptr;
thread_local uint64_t t_log_epoch = 0;

inline void record(RayLog::Kind kind, const Ray* rays, uint32_t count) {
    if (!g_recording.load(std::memory_order_relaxed)) return;
    const uint64_t epoch = g_record_epoch.load(std::memory_order_relaxed);
    if (t_log == nullptr || t_log_epoch != epoch) {
        std::lock_guard<std::mutex> lock(g_logs_mutex);
        g_logs.push_back(std::make_unique<RayLog>());
        t_log = g_logs.back().get();
        t_log_epoch = epoch;
    }
    t_log->calls.push_back({kind, uint8_t(count), uint64_t(t_log->rays.size())});
    t_log->rays.insert(t_log->rays.end(), rays, rays + count);
}

}  // namespace

void begin_ray_recording() {
    std::lock_guard<std::mutex> lock(g_logs_mutex);
    g_logs.clear();
    g_record_epoch.fetch_add(1);
    g_recording.store(true);
}

std::vector<std::unique_ptr<RayLog>> end_ray_recording() {
    g_recording.store(false);
    std::lock_guard<std::mutex> lock(g_logs_mutex);
    g_record_epoch.fetch_add(1);  // a thread's old log pointer is never written again
    return std::move(g_logs);
}

void EmbreeScene::replay(const RayLog& log) const {
    Hit hits[8];
    bool flags[8];
    for (const RayLog::Call& c : log.calls) {
        const Ray* r = log.rays.data() + c.first;
        switch (c.kind) {
            case RayLog::Kind::Intersect:
                intersect(*r, hits[0]);
                break;
            case RayLog::Kind::Intersect8:
                intersect8(r, c.count, hits, flags);
                break;
            case RayLog::Kind::Occluded:
                flags[0] = occluded(*r);
                break;
            case RayLog::Kind::Occluded8:
                occluded8(r, c.count, flags);
                break;
            case RayLog::Kind::Lights:
                intersect_lights(*r, nullptr);
                break;
        }
    }
}

bool EmbreeScene::intersect(const Ray& ray, Hit& hit) const {
    record(RayLog::Kind::Intersect, &ray, 1);
    if (!ray_valid(ray.org, ray.dir, ray.tnear, ray.tfar)) {
        m_invalid_rays.fetch_add(1, std::memory_order_relaxed);
        return false;
    }
    PaddedRayHit p;
    init_rayhit(p, ray);
    if (ray.has_skip() || m_impl->has_alpha) {
        PaddedIntersectArgs args;
        args.a.filter = skip_filter;
        FilterScope scope(&ray, 1, m_impl->filter);
        rtcIntersect1(m_impl->top, &p.rh, &args.a);
    } else {
        rtcIntersect1(m_impl->top, &p.rh, nullptr);
    }
    if (p.rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
    hit.t = p.rh.ray.tfar;
    hit.instance = p.rh.hit.instID[0];
    hit.prim = p.rh.hit.primID;
    hit.u = p.rh.hit.u;
    hit.v = p.rh.hit.v;
    return hit.instance != RTC_INVALID_GEOMETRY_ID;
}

void EmbreeScene::intersect8(const Ray* rays, uint32_t count, Hit* hits, bool* hit_out) const {
    count = std::min(count, 8u);
    record(RayLog::Kind::Intersect8, rays, count);
    alignas(32) int valid[8];
    PaddedRayHit8 p;
    std::memset(&p, 0xff, sizeof(p));  // instance ids and padding: RTC_INVALID_GEOMETRY_ID
    const bool any = pack_ray8(rays, count, p.rh.ray, valid, m_invalid_rays);
    for (uint32_t i = 0; i < 8; ++i) {
        p.rh.hit.geomID[i] = RTC_INVALID_GEOMETRY_ID;
        p.rh.hit.primID[i] = RTC_INVALID_GEOMETRY_ID;
    }
    if (any) {
        PaddedIntersectArgs args;
        const bool skip = any_skip(rays, count, valid);
        // Primary rays of one pixel row are coherent; spawned rays (which skip their origin) are not.
        args.a.flags = skip ? RTC_RAY_QUERY_FLAG_INCOHERENT : RTC_RAY_QUERY_FLAG_COHERENT;
        if (skip || m_impl->has_alpha) args.a.filter = skip_filter;
        FilterScope scope(rays, count, m_impl->filter);
        rtcIntersect8(valid, m_impl->top, &p.rh, &args.a);
    }
    for (uint32_t i = 0; i < count; ++i) {
        const bool h = valid[i] == -1 && p.rh.hit.geomID[i] != RTC_INVALID_GEOMETRY_ID &&
                       p.rh.hit.instID[0][i] != RTC_INVALID_GEOMETRY_ID;
        hit_out[i] = h;
        if (!h) continue;
        hits[i].t = p.rh.ray.tfar[i];
        hits[i].instance = p.rh.hit.instID[0][i];
        hits[i].prim = p.rh.hit.primID[i];
        hits[i].u = p.rh.hit.u[i];
        hits[i].v = p.rh.hit.v[i];
    }
}

bool EmbreeScene::occluded(const Ray& ray) const {
    record(RayLog::Kind::Occluded, &ray, 1);
    if (!ray_valid(ray.org, ray.dir, ray.tnear, ray.tfar)) {
        m_invalid_rays.fetch_add(1, std::memory_order_relaxed);
        return false;
    }
    PaddedRay p;
    std::memset(p.pad, 0xff, sizeof(p.pad));
    p.r.org_x = ray.org.x;
    p.r.org_y = ray.org.y;
    p.r.org_z = ray.org.z;
    p.r.dir_x = ray.dir.x;
    p.r.dir_y = ray.dir.y;
    p.r.dir_z = ray.dir.z;
    p.r.tnear = ray.tnear;
    p.r.tfar = ray.tfar;
    p.r.time = 0.f;
    p.r.mask = 0xffffffffu;
    p.r.id = 0;
    p.r.flags = 0;
    if (ray.has_skip() || m_impl->has_alpha) {
        PaddedOccludedArgs args;
        args.a.filter = skip_filter;
        FilterScope scope(&ray, 1, m_impl->filter);
        rtcOccluded1(m_impl->top, &p.r, &args.a);
    } else {
        rtcOccluded1(m_impl->top, &p.r, nullptr);
    }
    return p.r.tfar < 0.f;  // Embree sets tfar = -inf on a hit
}

void EmbreeScene::occluded8(const Ray* rays, uint32_t count, bool* occluded_out) const {
    count = std::min(count, 8u);
    record(RayLog::Kind::Occluded8, rays, count);
    alignas(32) int valid[8];
    alignas(32) RTCRay8 R;
    const bool any = pack_ray8(rays, count, R, valid, m_invalid_rays);
    if (any) {
        if (m_impl->has_alpha || any_skip(rays, count, valid)) {
            PaddedOccludedArgs args;
            args.a.filter = skip_filter;
            FilterScope scope(rays, count, m_impl->filter);
            rtcOccluded8(valid, m_impl->top, &R, &args.a);
        } else {
            rtcOccluded8(valid, m_impl->top, &R, nullptr);
        }
    }
    for (uint32_t i = 0; i < count; ++i) occluded_out[i] = valid[i] == -1 && R.tfar[i] < 0.f;
}

int EmbreeScene::intersect_lights(const Ray& ray, float* t) const {
    if (!m_impl->has_lights) return -1;
    record(RayLog::Kind::Lights, &ray, 1);
    if (!ray_valid(ray.org, ray.dir, ray.tnear, ray.tfar)) {
        m_invalid_rays.fetch_add(1, std::memory_order_relaxed);
        return -1;
    }
    PaddedRayHit p;
    init_rayhit(p, ray);
    rtcIntersect1(m_impl->light_scene, &p.rh, nullptr);
    if (p.rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return -1;
    if (t) *t = p.rh.ray.tfar;
    return int(m_impl->shapes.ids[p.rh.hit.primID]);
}

uint32_t EmbreeScene::intersect_lights_all(const Ray& ray, uint32_t max, int* lights, float* ts) const {
    if (!m_impl->has_lights) return 0;
    Ray r = ray;
    uint32_t n = 0;
    while (n < max) {
        float t = 0.f;
        const int li = intersect_lights(r, &t);
        if (li < 0) break;
        lights[n] = li;
        ts[n] = t;
        ++n;
        // Step past this shape; each shape reports only its nearest root, so it is not hit again.
        r.tnear = std::max(t * (1.f + 1e-6f), t + 1e-9f);
        if (!(r.tnear < r.tfar)) break;
    }
    return n;
}

}  // namespace restir
