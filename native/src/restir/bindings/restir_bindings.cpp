// nanobind bindings of the ReSTIR session: its enums, the parameter struct of each pass and
// RestirSession (frames, buffers, passes, stats). Registered by module.cpp. API: native/API.md.
#include "restir/bindings/common.h"

namespace restir {
namespace bindings {

void bind_restir_session(nb::module_& m) {
    // ---- ReSTIR ---------------------------------------------------------------------------------
    nb::enum_<RenderMode>(m, "RenderMode")
        .value("REFERENCE", RenderMode::Reference)
        .value("BRDF", RenderMode::BrdfOnly)
        .value("RIS", RenderMode::Ris)
        .value("RESTIR", RenderMode::Restir);
    nb::enum_<ResamplingMode>(m, "ResamplingMode")
        .value("NONE", ResamplingMode::None)
        .value("TEMPORAL", ResamplingMode::Temporal)
        .value("SPATIAL", ResamplingMode::Spatial)
        .value("TEMPORAL_SPATIAL", ResamplingMode::TemporalAndSpatial)
        .value("FUSED", ResamplingMode::FusedSpatiotemporal);
    nb::enum_<BiasCorrection>(m, "BiasCorrection")
        .value("OFF", BiasCorrection::Off)
        .value("BASIC", BiasCorrection::Basic)
        .value("PAIRWISE", BiasCorrection::Pairwise)
        .value("RAY_TRACED", BiasCorrection::RayTraced);
    nb::enum_<LocalLightSampling>(m, "LocalLightSampling")
        .value("UNIFORM", LocalLightSampling::Uniform)
        .value("POWER", LocalLightSampling::Power)
        .value("POWER_TILES", LocalLightSampling::PowerTiles)
        .value("CELLS", LocalLightSampling::Cells);
    nb::enum_<CheckerboardMode>(m, "CheckerboardMode")
        .value("OFF", CheckerboardMode::Off)
        .value("BLACK", CheckerboardMode::Black)
        .value("WHITE", CheckerboardMode::White);
    nb::enum_<DebugView>(m, "DebugView")
        .value("RESERVOIR_WEIGHT", DebugView::ReservoirWeight)
        .value("RESERVOIR_M", DebugView::ReservoirM)
        .value("AGE", DebugView::Age)
        .value("VISIBILITY", DebugView::Visibility)
        .value("LIGHT_INDEX", DebugView::LightIndex)
        .value("ALBEDO", DebugView::Albedo)
        .value("NORMAL", DebugView::Normal)
        .value("MOTION_VECTORS", DebugView::MotionVectors)
        .value("DEPTH", DebugView::Depth);

    nb::class_<FrameParams>(m, "FrameParams")
        .def(nb::init<>())
        .def_rw("seed", &FrameParams::seed)
        .def_rw("threads", &FrameParams::threads)
        .def_rw("filter_width", &FrameParams::filter_width)
        .def_rw("filter_type", &FrameParams::filter_type)
        .def_rw("film_transparent", &FrameParams::film_transparent)
        .def_rw("mode", &FrameParams::mode)
        .def_rw("resampling", &FrameParams::resampling)
        .def_rw("checkerboard", &FrameParams::checkerboard)
        .def_rw("pixel_jitter", &FrameParams::pixel_jitter)
        .def_rw("emission_samples", &FrameParams::emission_samples)
        .def_rw("freeze_random", &FrameParams::freeze_random)
        .def_rw("use_light_tree", &FrameParams::use_light_tree);
    nb::class_<PresamplingParams>(m, "PresamplingParams")
        .def(nb::init<>())
        .def_rw("local_light_sampling", &PresamplingParams::local_light_sampling)
        .def_rw("tile_count", &PresamplingParams::tile_count)
        .def_rw("tile_size", &PresamplingParams::tile_size)
        .def_rw("tile_block_size", &PresamplingParams::tile_block_size)
        .def_rw("cell_size", &PresamplingParams::cell_size)
        .def_rw("cell_min_lights", &PresamplingParams::cell_min_lights)
        .def_rw("cell_max_lights", &PresamplingParams::cell_max_lights)
        .def_rw("cell_share", &PresamplingParams::cell_share)
        .def_rw("cell_far_share", &PresamplingParams::cell_far_share);
    nb::class_<InitialSamplingParams>(m, "InitialSamplingParams")
        .def(nb::init<>())
        .def_rw("num_local_light_samples", &InitialSamplingParams::num_local_light_samples)
        .def_rw("num_infinite_light_samples", &InitialSamplingParams::num_infinite_light_samples)
        .def_rw("num_environment_samples", &InitialSamplingParams::num_environment_samples)
        .def_rw("num_brdf_samples", &InitialSamplingParams::num_brdf_samples)
        .def_rw("brdf_cutoff", &InitialSamplingParams::brdf_cutoff)
        .def_rw("enable_initial_visibility", &InitialSamplingParams::enable_initial_visibility);
    nb::class_<TemporalResamplingParams>(m, "TemporalResamplingParams")
        .def(nb::init<>())
        .def_rw("depth_threshold", &TemporalResamplingParams::depth_threshold)
        .def_rw("normal_threshold", &TemporalResamplingParams::normal_threshold)
        .def_rw("max_history_length", &TemporalResamplingParams::max_history_length)
        .def_rw("accumulation_history_length", &TemporalResamplingParams::accumulation_history_length)
        .def_rw("enable_permutation_sampling", &TemporalResamplingParams::enable_permutation_sampling)
        .def_rw("bias_correction", &TemporalResamplingParams::bias_correction)
        .def_rw("enable_boiling_filter", &TemporalResamplingParams::enable_boiling_filter)
        .def_rw("boiling_filter_strength", &TemporalResamplingParams::boiling_filter_strength)
        .def_rw("light_change_sensitivity", &TemporalResamplingParams::light_change_sensitivity)
        .def_rw("changed_light_history_length", &TemporalResamplingParams::changed_light_history_length);
    nb::class_<SpatialResamplingParams>(m, "SpatialResamplingParams")
        .def(nb::init<>())
        .def_rw("num_samples", &SpatialResamplingParams::num_samples)
        .def_rw("num_disocclusion_boost_samples", &SpatialResamplingParams::num_disocclusion_boost_samples)
        .def_rw("sampling_radius", &SpatialResamplingParams::sampling_radius)
        .def_rw("radius_reference_width", &SpatialResamplingParams::radius_reference_width)
        .def_rw("depth_threshold", &SpatialResamplingParams::depth_threshold)
        .def_rw("normal_threshold", &SpatialResamplingParams::normal_threshold)
        .def_rw("bias_correction", &SpatialResamplingParams::bias_correction)
        .def_rw("enable_material_similarity_test", &SpatialResamplingParams::enable_material_similarity_test)
        .def_rw("discount_naive_samples", &SpatialResamplingParams::discount_naive_samples);
    nb::class_<ShadingParams>(m, "ShadingParams")
        .def(nb::init<>())
        .def_rw("enable_final_visibility", &ShadingParams::enable_final_visibility)
        .def_rw("discard_invisible_samples", &ShadingParams::discard_invisible_samples)
        .def_rw("reuse_final_visibility", &ShadingParams::reuse_final_visibility)
        .def_rw("final_visibility_max_distance", &ShadingParams::final_visibility_max_distance)
        .def_rw("final_visibility_max_age", &ShadingParams::final_visibility_max_age)
        .def_rw("decoupled_shading", &ShadingParams::decoupled_shading);
    nb::class_<RestirParams>(m, "RestirParams")
        .def(nb::init<>())
        .def_rw("frame", &RestirParams::frame)
        .def_rw("presampling", &RestirParams::presampling)
        .def_rw("initial", &RestirParams::initial)
        .def_rw("temporal", &RestirParams::temporal)
        .def_rw("spatial", &RestirParams::spatial)
        .def_rw("shading", &RestirParams::shading);

    nb::class_<RestirSession>(m, "RestirSession")
        .def(nb::init<uint32_t, uint32_t, const RestirParams&>(), "width"_a, "height"_a, "params"_a)
        .def_static("bytes_per_pixel", &RestirSession::bytes_per_pixel,
                    "Bytes of per-pixel buffers a session allocates (checked against MemAvailable)")
        .def("set_params", &RestirSession::set_params)
        .def_prop_ro("params", [](const RestirSession& s) { return s.params(); })
        .def("set_scene", [](RestirSession& s, const PyScene& sc) { s.set_scene(sc.scene); })
        .def("set_camera", &RestirSession::set_camera, "camera"_a,
             "The view of the next frame without a new Scene (temporal history is reprojected)")
        .def(
            "measure_ray_floor",
            [](RestirSession& s, uint32_t repetitions) {
                RayFloor f;
                {
                    nb::gil_scoped_release release;
                    f = s.measure_ray_floor(repetitions);
                }
                nb::dict d;
                d["frame_ms"] = f.frame_ms;
                d["floor_ms"] = f.floor_ms;
                d["calls"] = f.calls;
                d["rays"] = f.rays;
                d["packet_rays"] = f.packet_rays;
                d["threads"] = f.threads;
                return d;
            },
            "repetitions"_a = 5,
            "One frame's Embree queries recorded and replayed alone (median ms), and the median ms of as "
            "many frames after it: frame / floor >= 1. Advances the session by 1 + repetitions frames")
        .def("render_frame",
             [](RestirSession& s) {
                 FrameStats st;
                 {
                     nb::gil_scoped_release release;
                     st = s.render_frame();
                 }
                 return frame_stats_to_dict(st);
             })
        .def("reset_history", &RestirSession::reset_history)
        .def("cancel", &RestirSession::cancel,
             "Thread-safe: the running render_frame() (or, if none runs, the next one) returns early")
        .def_prop_ro("busy", &RestirSession::busy, "True while render_frame() runs on some thread")
        .def("reset_accumulation", &RestirSession::reset_accumulation)
        .def_prop_ro("width", &RestirSession::width)
        .def_prop_ro("height", &RestirSession::height)
        .def_prop_ro("frame_index", &RestirSession::frame_index)
        .def_prop_ro("accumulated_frames", &RestirSession::accumulated_frames)
        .def(
            "read_frame",
            [](const RestirSession& s, FloatOut out) {
                session_idle(s, "read_frame");
                check_out(out, uint64_t(s.width()) * s.height() * 4, "read_frame");
                s.read_frame(out.data());
            },
            "out"_a.noconvert())
        .def(
            "read_accumulated",
            [](const RestirSession& s, FloatOut out) {
                session_idle(s, "read_accumulated");
                check_out(out, uint64_t(s.width()) * s.height() * 4, "read_accumulated");
                s.read_accumulated(out.data());
            },
            "out"_a.noconvert())
        .def(
            "read_depth",
            [](const RestirSession& s, FloatOut out) {
                session_idle(s, "read_depth");
                check_out(out, uint64_t(s.width()) * s.height(), "read_depth");
                s.read_depth(out.data());
            },
            "out"_a.noconvert())
        .def(
            "read_normal",
            [](const RestirSession& s, FloatOut out) {
                session_idle(s, "read_normal");
                check_out(out, uint64_t(s.width()) * s.height() * 3, "read_normal");
                s.read_normal(out.data());
            },
            "out"_a.noconvert())
        .def(
            "read_albedo",
            [](const RestirSession& s, FloatOut out) {
                session_idle(s, "read_albedo");
                check_out(out, uint64_t(s.width()) * s.height() * 3, "read_albedo");
                s.read_albedo(out.data());
            },
            "out"_a.noconvert())
        .def(
            "enable_light_passes",
            [](RestirSession& s, bool on) {
                session_idle(s, "enable_light_passes");
                s.enable_light_passes(on);
            },
            "on"_a, "Accumulate the light passes (LightPass); restarts the running mean")
        .def_prop_ro("light_passes_enabled", &RestirSession::light_passes_enabled)
        .def(
            "enable_light_groups",
            [](RestirSession& s, uint32_t count) {
                session_idle(s, "enable_light_groups");
                s.enable_light_groups(count);
            },
            "count"_a, "Accumulate one Combined per light group 0..count-1 (0: off); restarts the running mean")
        .def_prop_ro("light_groups", &RestirSession::light_groups)
        .def(
            "read_light_group",
            [](const RestirSession& s, uint32_t group, FloatOut out) {
                session_idle(s, "read_light_group");
                check_out(out, uint64_t(s.width()) * s.height() * 3, "read_light_group");
                s.read_light_group(group, out.data());
            },
            "group"_a, "out"_a.noconvert())
        .def(
            "read_light_pass",
            [](const RestirSession& s, LightPass pass, FloatOut out) {
                session_idle(s, "read_light_pass");
                check_out(out, uint64_t(s.width()) * s.height() * 3, "read_light_pass");
                s.read_light_pass(pass, out.data());
            },
            "pass_"_a, "out"_a.noconvert())
        .def(
            "read_motion",
            [](const RestirSession& s, FloatOut out) {
                session_idle(s, "read_motion");
                check_out(out, uint64_t(s.width()) * s.height() * 2, "read_motion");
                s.read_motion(out.data());
            },
            "out"_a.noconvert())
        .def(
            "read_debug",
            [](const RestirSession& s, DebugView v, FloatOut out) {
                session_idle(s, "read_debug");
                check_out(out, uint64_t(s.width()) * s.height() * 4, "read_debug");
                s.read_debug(v, out.data());
            },
            "view"_a, "out"_a.noconvert())
        .def("reservoir_arrays", [](const RestirSession& s) {
            session_idle(s, "reservoir_arrays");
            const auto& r = s.reservoirs();
            const size_t n = r.size();
            auto* light = new int64_t[n];
            auto* ucw = new float[n];
            auto* m = new float[n];
            auto* age = new float[n];
            for (size_t i = 0; i < n; ++i) {
                light[i] = r[i].light == k_invalid_light ? -1 : int64_t(r[i].light);
                ucw[i] = r[i].ucw;
                m[i] = r[i].m;
                age[i] = r[i].age;
            }
            auto own = [](auto* p) {
                return nb::capsule(p, [](void* q) noexcept { delete[] static_cast<decltype(p)>(q); });
            };
            nb::dict d;
            d["light"] = nb::ndarray<nb::numpy, int64_t, nb::ndim<1>>(light, {n}, own(light));
            d["ucw"] = nb::ndarray<nb::numpy, float, nb::ndim<1>>(ucw, {n}, own(ucw));
            d["m"] = nb::ndarray<nb::numpy, float, nb::ndim<1>>(m, {n}, own(m));
            d["age"] = nb::ndarray<nb::numpy, float, nb::ndim<1>>(age, {n}, own(age));
            return d;
        });
}

}  // namespace bindings
}  // namespace restir
