// Helpers of the nanobind module shared by its translation units (module.cpp: scene and
// Reference; restir_bindings.cpp: the ReSTIR session): buffer types, conversions, dicts.
#pragma once

#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/shared_ptr.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#include <algorithm>
#include <cmath>
#include <memory>
#include <stdexcept>

#include "restir/accel/embree_scene.h"
#include "restir/render/ray_floor.h"
#include "restir/render/reference.h"
#include "restir/render/restir_session.h"
#include "restir/scene/scene.h"

namespace restir {
namespace bindings {

namespace nb = nanobind;
using namespace nb::literals;

using FloatN3 = nb::ndarray<const float, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;
using FloatN2 = nb::ndarray<const float, nb::shape<-1, 2>, nb::c_contig, nb::device::cpu>;
using FloatN4 = nb::ndarray<const float, nb::shape<-1, 4>, nb::c_contig, nb::device::cpu>;
using IntN3 = nb::ndarray<const int32_t, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;
using IntN = nb::ndarray<const int32_t, nb::shape<-1>, nb::c_contig, nb::device::cpu>;
using U8N = nb::ndarray<const uint8_t, nb::shape<-1>, nb::c_contig, nb::device::cpu>;
using FloatN = nb::ndarray<const float, nb::shape<-1>, nb::c_contig, nb::device::cpu>;
using Float44 = nb::ndarray<const float, nb::shape<4, 4>, nb::c_contig, nb::device::cpu>;
using FloatOut = nb::ndarray<float, nb::c_contig, nb::device::cpu>;
using FloatHWC = nb::ndarray<const float, nb::ndim<3>, nb::c_contig, nb::device::cpu>;
using Float33 = nb::ndarray<const float, nb::shape<3, 3>, nb::c_contig, nb::device::cpu>;

inline std::tuple<float, float, float> to_tuple(Vec3 v) { return {v.x, v.y, v.z}; }
inline Vec3 from_tuple(const std::tuple<float, float, float>& t) {
    return {std::get<0>(t), std::get<1>(t), std::get<2>(t)};
}

inline Transform to_transform(const Float44& m) {
    Transform t;
    const float* d = m.data();
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) t.m[r][c] = d[4 * r + c];
    return t;
}

inline nb::ndarray<nb::numpy, float, nb::shape<4, 4>> to_matrix(const Transform& t) {
    float* d = new float[16];
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) d[4 * r + c] = t.m[r][c];
    d[12] = d[13] = d[14] = 0.f;
    d[15] = 1.f;
    nb::capsule owner(d, [](void* p) noexcept { delete[] static_cast<float*>(p); });
    return nb::ndarray<nb::numpy, float, nb::shape<4, 4>>(d, {4, 4}, owner);
}

#define RESTIR_VEC3_PROP(cls, name)                           \
    def_prop_rw(                                              \
        #name, [](const cls& s) { return to_tuple(s.name); }, \
        [](cls& s, const std::tuple<float, float, float>& v) { s.name = from_tuple(v); })

// Python-side scene: a Scene owned through shared_ptr so renderers keep it alive.
struct PyScene {
    std::shared_ptr<Scene> scene = std::make_shared<Scene>();
};

// Opaque handles to a committed Scene's mesh (validated, with its BVH) and texture, for
// building the next Scene without copying or re-building them (the viewport's edits).
struct PyMeshHandle {
    std::shared_ptr<const Mesh> mesh;
};
struct PyTextureHandle {
    std::shared_ptr<const Texture> texture;
};

inline nb::dict report_to_dict(const SceneReport& r) {
    nb::dict d;
    d["triangles"] = r.triangles;
    d["emissive_triangles"] = r.emissive_triangles;
    d["lights"] = r.lights;
    d["dropped_nonfinite"] = r.dropped_nonfinite;
    d["dropped_degenerate"] = r.dropped_degenerate;
    d["disabled_lights"] = r.disabled_lights;
    d["textures"] = r.textures;
    d["texture_bytes"] = r.texture_bytes;
    d["world_light"] = r.world_light;
    d["world_map_bytes"] = r.world_map_bytes;
    d["warnings"] = r.warnings;
    return d;
}

inline nb::dict stats_to_dict(const RenderStats& s) {
    nb::dict d;
    d["camera_rays"] = s.camera_rays;
    d["shadow_rays"] = s.shadow_rays;
    d["bsdf_rays"] = s.bsdf_rays;
    d["light_shape_rays"] = s.light_shape_rays;
    d["nonfinite_samples"] = s.nonfinite_samples;
    d["invalid_rays"] = s.invalid_rays;
    d["seconds"] = s.seconds;
    return d;
}

inline nb::dict frame_stats_to_dict(const FrameStats& s) {
    nb::dict d;
    d["frame_index"] = s.frame_index;
#define RESTIR_COUNTER_TO_DICT(name, comment) d[#name] = s.name;
    RESTIR_FRAME_COUNTERS(RESTIR_COUNTER_TO_DICT)
#undef RESTIR_COUNTER_TO_DICT
    d["invalid_rays"] = s.invalid_rays;
    d["cancelled"] = s.cancelled;
#define RESTIR_TIMING_TO_DICT(name) d[#name] = s.name;
    RESTIR_FRAME_TIMINGS(RESTIR_TIMING_TO_DICT)
#undef RESTIR_TIMING_TO_DICT
    return d;
}

inline void check_out(const FloatOut& out, uint64_t expected, const char* what) {
    if (out.size() != expected)
        throw std::invalid_argument(std::string(what) + ": output buffer has " + std::to_string(out.size()) +
                                    " floats, expected " + std::to_string(expected));
}

// Buffers are rewritten while a frame runs (the GIL is released): reading them then is refused.
inline void session_idle(const RestirSession& s, const char* what) {
    if (s.busy()) throw std::logic_error(std::string(what) + ": the session is rendering a frame");
}

}  // namespace bindings
}  // namespace restir
