// nanobind bindings of the Vector pass (render/vector_pass.h): MotionStep (the camera and the
// object transforms of the previous or next frame), VectorPassParams and vector_pass().
// Registered by module.cpp. API: native/API.md.
#include "restir/bindings/common.h"
#include "restir/render/vector_pass.h"

namespace restir {
namespace bindings {

namespace {

using I64N = nb::ndarray<const int64_t, nb::shape<-1>, nb::c_contig, nb::device::cpu>;
using FloatN44 = nb::ndarray<const float, nb::shape<-1, 4, 4>, nb::c_contig, nb::device::cpu>;

// A transform the pass can use: finite and invertible (else the instance keeps its current one).
bool usable(const Transform& t) {
    Transform inv;
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c)
            if (!std::isfinite(t.m[r][c])) return false;
    return t.inverse(inv);
}

}  // namespace

void bind_vector_pass(nb::module_& m) {
    nb::class_<MotionStep>(m, "MotionStep", "Camera and object transforms at the previous or next frame")
        .def(
            "__init__",
            [](MotionStep* self, const Camera& camera, const I64N& keys, const FloatN44& world_from_object) {
                validate_camera(camera);
                if (keys.shape(0) != world_from_object.shape(0))
                    throw std::invalid_argument("MotionStep: " + std::to_string(keys.shape(0)) + " keys but " +
                                                std::to_string(world_from_object.shape(0)) + " transforms");
                new (self) MotionStep();
                self->camera = camera;
                const int64_t* k = keys.data();
                const float* d = world_from_object.data();
                for (size_t i = 0; i < keys.shape(0); ++i) {
                    Transform t;
                    for (int r = 0; r < 3; ++r)
                        for (int c = 0; c < 4; ++c) t.m[r][c] = d[16 * i + 4 * r + c];
                    if (usable(t)) self->world_from_object[k[i]] = t;
                }
            },
            "camera"_a, "keys"_a.noconvert(), "world_from_object"_a.noconvert())
        .def_prop_ro("num_objects", [](const MotionStep& s) { return s.world_from_object.size(); });

    nb::class_<VectorPassParams>(m, "VectorPassParams")
        .def(nb::init<>())
        .def_rw("samples", &VectorPassParams::samples, "Camera rays per pixel")
        .def_rw("filter_width", &VectorPassParams::filter_width)
        .def_rw("filter_type", &VectorPassParams::filter_type)
        .def_rw("seed", &VectorPassParams::seed)
        .def_rw("threads", &VectorPassParams::threads);

    m.def(
        "vector_pass",
        [](const PyScene& s, const Camera& camera, const MotionStep* pre, const MotionStep* post, uint32_t w,
           uint32_t h, const VectorPassParams& p, FloatOut out) {
            if (!s.scene->committed()) throw std::invalid_argument("commit() the Scene first");
            validate_camera(camera);
            check_out(out, uint64_t(w) * h * 4, "vector_pass");
            nb::gil_scoped_release release;
            render_vector_pass(*s.scene, camera, pre, post, w, h, p, out.data());
        },
        "scene"_a, "camera"_a, "pre"_a.none(), "post"_a.none(), "width"_a, "height"_a, "params"_a, "out"_a.noconvert(),
        "Blender's Vector pass: (previous - current, current - next) film positions in pixels, y up, "
        "row 0 = bottom; 0 where no geometry is seen");
}

}  // namespace bindings
}  // namespace restir
