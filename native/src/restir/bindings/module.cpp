// nanobind module `_restir_native`: the only code that includes nanobind. API: native/API.md.
// Buffers are taken with .noconvert(): a wrongly typed or strided array raises TypeError instead
// of being silently copied (docs/robustness-notes.md, Array arguments).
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
#include "restir/render/reference.h"
#include "restir/render/restir_session.h"
#include "restir/render/ray_floor.h"
#include "restir/scene/scene.h"

namespace nb = nanobind;
using namespace nb::literals;
using namespace restir;

namespace {

using FloatN3 = nb::ndarray<const float, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;
using FloatN2 = nb::ndarray<const float, nb::shape<-1, 2>, nb::c_contig, nb::device::cpu>;
using IntN3 = nb::ndarray<const int32_t, nb::shape<-1, 3>, nb::c_contig, nb::device::cpu>;
using IntN = nb::ndarray<const int32_t, nb::shape<-1>, nb::c_contig, nb::device::cpu>;
using U8N = nb::ndarray<const uint8_t, nb::shape<-1>, nb::c_contig, nb::device::cpu>;
using FloatN = nb::ndarray<const float, nb::shape<-1>, nb::c_contig, nb::device::cpu>;
using Float44 = nb::ndarray<const float, nb::shape<4, 4>, nb::c_contig, nb::device::cpu>;
using FloatOut = nb::ndarray<float, nb::c_contig, nb::device::cpu>;
using FloatHWC = nb::ndarray<const float, nb::ndim<3>, nb::c_contig, nb::device::cpu>;
using Float33 = nb::ndarray<const float, nb::shape<3, 3>, nb::c_contig, nb::device::cpu>;

std::tuple<float, float, float> to_tuple(Vec3 v) { return {v.x, v.y, v.z}; }
Vec3 from_tuple(const std::tuple<float, float, float>& t) { return {std::get<0>(t), std::get<1>(t), std::get<2>(t)}; }

Transform to_transform(const Float44& m) {
    Transform t;
    const float* d = m.data();
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) t.m[r][c] = d[4 * r + c];
    return t;
}

nb::ndarray<nb::numpy, float, nb::shape<4, 4>> to_matrix(const Transform& t) {
    float* d = new float[16];
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) d[4 * r + c] = t.m[r][c];
    d[12] = d[13] = d[14] = 0.f;
    d[15] = 1.f;
    nb::capsule owner(d, [](void* p) noexcept { delete[] static_cast<float*>(p); });
    return nb::ndarray<nb::numpy, float, nb::shape<4, 4>>(d, {4, 4}, owner);
}

#define RESTIR_VEC3_PROP(cls, name) \
    def_prop_rw(#name, [](const cls& s) { return to_tuple(s.name); }, \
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

nb::dict report_to_dict(const SceneReport& r) {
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

nb::dict stats_to_dict(const RenderStats& s) {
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

nb::dict frame_stats_to_dict(const FrameStats& s) {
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

void check_out(const FloatOut& out, uint64_t expected, const char* what) {
    if (out.size() != expected)
        throw std::invalid_argument(std::string(what) + ": output buffer has " + std::to_string(out.size()) +
                                    " floats, expected " + std::to_string(expected));
}

}  // namespace

// Buffers are rewritten while a frame runs (the GIL is released): reading them then is refused.
static void session_idle(const RestirSession& s, const char* what) {
    if (s.busy()) throw std::logic_error(std::string(what) + ": the session is rendering a frame");
}

NB_MODULE(_restir_native, m) {
    m.doc() = "RESTIR native core: Embree 4 direct-lighting renderer (see native/API.md)";
    // Scene.commit() after Scene.cancel_commit(): a cancel, not a failure.
    nb::exception<BuildCancelled>(m, "BuildCancelled");

    m.def("version", [] {
        const EmbreeInfo info = embree_info();
        nb::dict d;
        d["restir"] = "0.1.0";
        d["embree"] = info.version_string;
        d["embree_version"] = info.version;
        d["embree_last_error"] = info.last_error;
        return d;
    });

    nb::enum_<MaterialKind>(m, "MaterialKind")
        .value("PRINCIPLED", MaterialKind::Principled)
        .value("DIFFUSE", MaterialKind::Diffuse)
        .value("EMISSION", MaterialKind::Emission)
        .value("GLOSSY", MaterialKind::Glossy)
        .value("DIFFUSE_GLOSSY", MaterialKind::DiffuseGlossy);
    nb::enum_<MicrofacetModel>(m, "MicrofacetModel")
        .value("MULTI_GGX", MicrofacetModel::MultiGGX)
        .value("GGX", MicrofacetModel::GGX);
    nb::enum_<LightType>(m, "LightType")
        .value("POINT", LightType::Point)
        .value("SPOT", LightType::Spot)
        .value("RECT", LightType::Rect)
        .value("DISK", LightType::Disk)
        .value("SUN", LightType::Sun);
    nb::enum_<EnvProjection>(m, "EnvProjection")
        .value("EQUIRECTANGULAR", EnvProjection::Equirectangular)
        .value("MIRROR_BALL", EnvProjection::MirrorBall);
    nb::enum_<EnvInterpolation>(m, "EnvInterpolation")
        .value("CLOSEST", EnvInterpolation::Closest)
        .value("LINEAR", EnvInterpolation::Linear);
    nb::enum_<EnvTransfer>(m, "EnvTransfer")
        .value("LINEAR", EnvTransfer::Linear)
        .value("SRGB", EnvTransfer::Srgb);
    nb::enum_<FilterType>(m, "FilterType")
        .value("BOX", FilterType::Box)
        .value("GAUSSIAN", FilterType::Gaussian)
        .value("BLACKMAN_HARRIS", FilterType::BlackmanHarris);
    nb::enum_<CameraType>(m, "CameraType")
        .value("PERSPECTIVE", CameraType::Perspective)
        .value("ORTHOGRAPHIC", CameraType::Orthographic);

    nb::enum_<TexExtension>(m, "TexExtension")
        .value("REPEAT", TexExtension::Repeat)
        .value("EXTEND", TexExtension::Extend)
        .value("CLIP", TexExtension::Clip)
        .value("MIRROR", TexExtension::Mirror);
    nb::enum_<TexInterpolation>(m, "TexInterpolation")
        .value("CLOSEST", TexInterpolation::Closest)
        .value("LINEAR", TexInterpolation::Linear)
        .value("CUBIC", TexInterpolation::Cubic);
    nb::class_<TextureRef>(m, "TextureRef")
        .def(nb::init<>())
        .def_rw("texture", &TextureRef::texture, "Index into the scene's texture table, -1 = none")
        .def_rw("extension", &TextureRef::extension)
        .def_rw("interpolation", &TextureRef::interpolation)
        .def_rw("channel", &TextureRef::channel, "Scalar inputs: -1 luminance, 0/1/2 = R/G/B")
        .def_prop_rw(
            "uv_map",
            [](const TextureRef& r) { return std::vector<float>(r.uv_map, r.uv_map + 6); },
            [](TextureRef& r, const std::vector<float>& v) {
                if (v.size() != 6) throw std::invalid_argument("uv_map must hold 6 floats (2x3 affine map)");
                std::copy(v.begin(), v.end(), r.uv_map);
            },
            "(s, t) = (m0 u + m1 v + m2, m3 u + m4 v + m5)");
    m.def(
        "texture_sample",
        [](uint32_t w, uint32_t h, const FloatN& texels, TexExtension ext, TexInterpolation interp, float s, float t) {
            // For the tests: one lookup in a float RGBA texture (no Scene needed).
            Texture tex;
            tex.width = w;
            tex.height = h;
            tex.format = TexelFormat::F32;
            tex.f32.assign(texels.data(), texels.data() + texels.size());
            return to_tuple(texture_sample(tex, ext, interp, Vec2{s, t}));
        },
        "width"_a, "height"_a, "texels"_a.noconvert(), "extension"_a, "interpolation"_a, "s"_a, "t"_a);

    nb::class_<MaterialDesc>(m, "Material")
        .def(nb::init<>())
        .def_rw("kind", &MaterialDesc::kind)
        .def_rw("microfacet", &MaterialDesc::microfacet)
        .RESTIR_VEC3_PROP(MaterialDesc, base_color)
        .def_rw("metallic", &MaterialDesc::metallic)
        .def_rw("roughness", &MaterialDesc::roughness)
        .def_rw("diffuse_roughness", &MaterialDesc::diffuse_roughness)
        .def_rw("ior", &MaterialDesc::ior)
        .def_rw("specular_ior_level", &MaterialDesc::specular_ior_level)
        .RESTIR_VEC3_PROP(MaterialDesc, specular_tint)
        .RESTIR_VEC3_PROP(MaterialDesc, emission)
        .def_rw("diffuse_weight", &MaterialDesc::diffuse_weight)
        .def_rw("glossy_weight", &MaterialDesc::glossy_weight)
        .RESTIR_VEC3_PROP(MaterialDesc, glossy_color)
        .def_rw("base_color_tex", &MaterialDesc::base_color_tex)
        .def_rw("roughness_tex", &MaterialDesc::roughness_tex)
        .def_rw("metallic_tex", &MaterialDesc::metallic_tex);

    nb::class_<LightDesc>(m, "Light")
        .def(nb::init<>())
        .def_rw("type", &LightDesc::type)
        .RESTIR_VEC3_PROP(LightDesc, position)
        .RESTIR_VEC3_PROP(LightDesc, direction)
        .RESTIR_VEC3_PROP(LightDesc, axis_u)
        .RESTIR_VEC3_PROP(LightDesc, axis_v)
        .RESTIR_VEC3_PROP(LightDesc, emission)
        .def_rw("radius", &LightDesc::radius)
        .def_rw("soft_falloff", &LightDesc::soft_falloff)
        .def_rw("spot_half_angle", &LightDesc::spot_half_angle)
        .def_rw("spot_blend", &LightDesc::spot_blend)
        .def_rw("spot_square", &LightDesc::spot_square)
        .def_rw("sun_half_angle", &LightDesc::sun_half_angle)
        .def_rw("visible_camera", &LightDesc::visible_camera)
        .def_rw("cast_shadow", &LightDesc::cast_shadow)
        .def_rw("diffuse_factor", &LightDesc::diffuse_factor)
        .def_rw("specular_factor", &LightDesc::specular_factor)
        .def_rw("key", &LightDesc::key)
        .def_rw("group", &LightDesc::group, "light group index (view layer's lightgroups), -1 = none");

    nb::class_<Camera>(m, "Camera")
        .def(nb::init<>())
        .def_rw("type", &Camera::type)
        .def_prop_rw("world_from_camera", [](const Camera& c) { return to_matrix(c.world_from_camera); },
                     [](Camera& c, const Float44& mm) { c.world_from_camera = to_transform(mm); },
                     nb::arg("value").noconvert())
        .def_rw("half_width", &Camera::half_width)
        .def_rw("half_height", &Camera::half_height)
        .def_rw("shift_x", &Camera::shift_x)
        .def_rw("shift_y", &Camera::shift_y)
        .def_rw("clip_start", &Camera::clip_start)
        .def_rw("clip_end", &Camera::clip_end);

    nb::class_<PyMeshHandle>(m, "MeshHandle")
        .def_prop_ro("triangles", [](const PyMeshHandle& h) { return h.mesh->num_triangles(); });
    nb::class_<PyTextureHandle>(m, "TextureHandle")
        .def_prop_ro("bytes", [](const PyTextureHandle& h) { return h.texture->bytes(); });

    nb::class_<PyScene>(m, "Scene")
        .def(nb::init<>())
        .def("mesh_handle", [](const PyScene& s, uint32_t i) { return PyMeshHandle{s.scene->shared_mesh(i)}; },
             "mesh_id"_a, "The committed mesh, validated and with its BVH, for add_mesh_handle() of a later Scene")
        .def("add_mesh_handle", [](PyScene& s, const PyMeshHandle& h) { return s.scene->add_shared_mesh(h.mesh); },
             "handle"_a, "Adds a mesh of a committed Scene without copying it or re-building its BVH")
        .def("texture_handle", [](const PyScene& s, uint32_t i) { return PyTextureHandle{s.scene->shared_texture(i)}; },
             "texture_id"_a)
        .def("add_texture_handle",
             [](PyScene& s, const PyTextureHandle& h) { return s.scene->add_shared_texture(h.texture); }, "handle"_a,
             "Adds a texture of another Scene without copying its texels")
        .def("share_world_map_of", [](PyScene& s, const PyScene& other) { s.scene->share_world_map_of(*other.scene); },
             "other"_a, "Uses other's world map and its importance sampler (no rebuild)")
        .def(
            "add_mesh",
            [](PyScene& s, const FloatN3& positions, const IntN3& indices, std::optional<FloatN3> corner_normals,
               std::optional<FloatN2> corner_uvs, std::optional<IntN> material_indices) {
                Mesh mesh;
                const size_t nv = positions.shape(0), nt = indices.shape(0);
                mesh.positions.resize(nv);
                std::memcpy(mesh.positions.data(), positions.data(), nv * sizeof(Vec3));
                mesh.indices.resize(nt * 3);
                std::memcpy(mesh.indices.data(), indices.data(), nt * 3 * sizeof(uint32_t));
                if (corner_normals) {
                    if (corner_normals->shape(0) != nt * 3) throw std::invalid_argument("corner_normals must be [T*3, 3]");
                    mesh.corner_normals.resize(nt * 3);
                    std::memcpy(mesh.corner_normals.data(), corner_normals->data(), nt * 3 * sizeof(Vec3));
                }
                if (corner_uvs) {
                    if (corner_uvs->shape(0) != nt * 3) throw std::invalid_argument("corner_uvs must be [T*3, 2]");
                    mesh.corner_uvs.resize(nt * 3);
                    std::memcpy(mesh.corner_uvs.data(), corner_uvs->data(), nt * 3 * sizeof(Vec2));
                }
                if (material_indices) {
                    if (material_indices->shape(0) != nt) throw std::invalid_argument("material_indices must be [T]");
                    mesh.material_slot.resize(nt);
                    const int32_t* mi = material_indices->data();
                    for (size_t t = 0; t < nt; ++t) mesh.material_slot[t] = mi[t] < 0 ? 0u : uint32_t(mi[t]);
                }
                nb::gil_scoped_release release;
                return s.scene->add_mesh(std::move(mesh));
            },
            "positions"_a.noconvert(), "indices"_a.noconvert(), "corner_normals"_a.noconvert() = nb::none(),
            "corner_uvs"_a.noconvert() = nb::none(), "material_indices"_a.noconvert() = nb::none())
        .def(
            "add_instance",
            [](PyScene& s, uint32_t mesh, const Float44& world_from_object, const IntN& material_ids, int64_t key,
               float terminator_offset, int32_t group) {
                Instance inst;
                inst.mesh = mesh;
                inst.group = group < 0 ? -1 : group;
                // Blender's range is [0, 1]; NaN or out of range falls back to its default.
                inst.terminator_offset = std::isfinite(terminator_offset) ? std::clamp(terminator_offset, 0.f, 1.f) : 0.1f;
                inst.world_from_object = to_transform(world_from_object);
                const int32_t* mi = material_ids.data();
                for (size_t i = 0; i < material_ids.shape(0); ++i) inst.material_ids.push_back(mi[i] < 0 ? UINT32_MAX : uint32_t(mi[i]));
                inst.key = key;
                return s.scene->add_instance(std::move(inst));
            },
            "mesh_id"_a, "world_from_object"_a.noconvert(), "material_ids"_a.noconvert(), "key"_a = 0,
            "terminator_offset"_a = 0.1f, "group"_a = -1,
            "terminator_offset: Object.shadow_terminator_geometry_offset (shadow rays of smooth triangles); "
            "group: light group of the object's emission, -1 = none")
        .def("add_material", [](PyScene& s, const MaterialDesc& m) { return s.scene->add_material(m); })
        .def(
            "add_texture_u8",
            [](PyScene& s, uint32_t w, uint32_t h, const U8N& texels, bool srgb) {
                Texture tex;
                tex.width = w;
                tex.height = h;
                tex.format = TexelFormat::U8;
                tex.srgb = srgb;
                tex.u8.assign(texels.data(), texels.data() + texels.size());
                return s.scene->add_texture(std::move(tex));
            },
            "width"_a, "height"_a, "texels"_a.noconvert(), "srgb"_a,
            "8-bit RGBA texels (width*height*4, rows bottom to top); srgb: decode with the sRGB transfer")
        .def(
            "add_texture_f32",
            [](PyScene& s, uint32_t w, uint32_t h, const FloatN& texels) {
                Texture tex;
                tex.width = w;
                tex.height = h;
                tex.format = TexelFormat::F32;
                tex.f32.assign(texels.data(), texels.data() + texels.size());
                nb::gil_scoped_release release;
                return s.scene->add_texture(std::move(tex));
            },
            "width"_a, "height"_a, "texels"_a.noconvert(), "Linear float RGBA texels (width*height*4)")
        .def("add_light", [](PyScene& s, const LightDesc& l) { return s.scene->add_light(l); })
        .def("set_world", [](PyScene& s, const std::tuple<float, float, float>& c) { s.scene->set_world(from_tuple(c)); })
        .def("set_world_group", [](PyScene& s, int32_t g) { s.scene->set_world_group(g < 0 ? -1 : g); }, "group"_a,
             "The world light's light group, -1 = none")
        .def(
            "set_world_map",
            [](PyScene& s, const FloatHWC& pixels, EnvProjection projection, EnvInterpolation interpolation,
               EnvTransfer transfer, std::optional<Float33> rotation) {
                // The numpy buffer is read in place (no copy on the Python side); the Scene keeps
                // its own sanitised copy.
                const size_t c = pixels.shape(2);
                if (c != 3 && c != 4) throw std::invalid_argument("world map pixels must be [H, W, 3] or [H, W, 4]");
                if (pixels.shape(0) > (1u << 16) || pixels.shape(1) > (1u << 16))
                    throw std::invalid_argument("world map larger than 65536 pixels on a side");
                EnvironmentMapDesc d;
                d.height = uint32_t(pixels.shape(0));
                d.width = uint32_t(pixels.shape(1));
                d.channels = uint32_t(c);
                d.pixels = pixels.data();
                d.projection = projection;
                d.interpolation = interpolation;
                d.transfer = transfer;
                if (rotation) {
                    const float* r = rotation->data();
                    for (int i = 0; i < 3; ++i)
                        for (int j = 0; j < 3; ++j) d.rotation[i][j] = r[3 * i + j];
                }
                nb::gil_scoped_release release;
                s.scene->set_world_map(d);
            },
            "pixels"_a.noconvert(), "projection"_a = EnvProjection::Equirectangular,
            "interpolation"_a = EnvInterpolation::Linear, "transfer"_a = EnvTransfer::Linear,
            "rotation"_a.noconvert() = nb::none(),
            "World radiance = set_world() x this map: float32 [H, W, 3|4], row 0 = bottom; rotation: map dir = R world dir")
        .def_prop_ro("world_map_info",
                     [](const PyScene& s) -> nb::object {
                         const EnvironmentMap* m = s.scene->world_map();
                         if (!m) return nb::none();
                         nb::dict d;
                         d["width"] = m->width();
                         d["height"] = m->height();
                         d["cells_x"] = m->cells_x();
                         d["cells_y"] = m->cells_y();
                         d["bytes"] = m->bytes();
                         d["integral"] = to_tuple(m->integral());
                         d["hash"] = m->hash();
                         return d;
                     })
        .def("set_camera", [](PyScene& s, const Camera& c) { s.scene->set_camera(c); })
        .def("commit",
             [](PyScene& s) {
                 const SceneReport* r;
                 {
                     nb::gil_scoped_release release;
                     r = &s.scene->commit();
                 }
                 return report_to_dict(*r);
             })
        .def("cancel_commit", [](PyScene& s) { s.scene->cancel_commit(); },
             "Thread-safe: a commit() running on another thread (or the next one) raises BuildCancelled")
        .def_prop_ro("committed", [](const PyScene& s) { return s.scene->committed(); })
        .def_prop_ro("num_lights", [](const PyScene& s) { return s.scene->lights().size(); })
        .def("light_pmf", [](const PyScene& s, uint32_t i) { return s.scene->light_distribution().pmf(i); });

    nb::enum_<LightSelection>(m, "LightSelection")
        .value("POWER", LightSelection::Power)
        .value("TREE", LightSelection::Tree);
    nb::class_<ReferenceParams>(m, "ReferenceParams")
        .def(nb::init<>())
        .def_rw("seed", &ReferenceParams::seed, "Seed of every random stream")
        .def_rw("threads", &ReferenceParams::threads, "Worker threads, 0 = all cores")
        .def_rw("filter_width", &ReferenceParams::filter_width, "Pixel filter width in pixels")
        .def_rw("filter_type", &ReferenceParams::filter_type, "Pixel filter type (Cycles semantics)")
        .def_rw("film_transparent", &ReferenceParams::film_transparent, "Alpha 0 and no world behind geometry")
        .def_rw("clamp", &ReferenceParams::clamp, "Per-sample radiance clamp, 0 = off")
        .def_rw("use_light_sampling", &ReferenceParams::use_light_sampling, "Next-event estimation on/off")
        .def_rw("use_bsdf_sampling", &ReferenceParams::use_bsdf_sampling, "BSDF sampling on/off")
        .def_rw("light_selection", &ReferenceParams::light_selection, "Light selection: POWER (default) or TREE (light tree)");

    nb::enum_<LightPass>(m, "LightPass", "Blender's light passes (Cycles' names), direct light only")
        .value("EMISSION", LightPass::Emission)
        .value("ENVIRONMENT", LightPass::Environment)
        .value("DIFFUSE_DIRECT", LightPass::DiffuseDirect)
        .value("DIFFUSE_COLOR", LightPass::DiffuseColor)
        .value("GLOSSY_DIRECT", LightPass::GlossyDirect)
        .value("GLOSSY_COLOR", LightPass::GlossyColor)
        .value("SHADOW", LightPass::Shadow);

    nb::class_<ReferenceRenderer>(m, "ReferenceRenderer")
        .def(
            "__init__",
            [](ReferenceRenderer* self, const PyScene& s, uint32_t w, uint32_t h, const ReferenceParams& p) {
                if (!s.scene->committed()) throw std::invalid_argument("commit() the Scene before rendering");
                if (uint64_t(w) * uint64_t(h) > (uint64_t(1) << 31))
                    throw std::invalid_argument("resolution too large (" + std::to_string(w) + "x" + std::to_string(h) + ")");
                new (self) ReferenceRenderer(s.scene, w, h, p);
            },
            "scene"_a, "width"_a, "height"_a, "params"_a)
        .def_prop_ro("num_tiles", &ReferenceRenderer::num_tiles)
        .def_prop_ro("samples_done", [](const ReferenceRenderer& r) { return r.film().min_samples(); })
        .def(
            "render",
            [](ReferenceRenderer& r, uint32_t s0, uint32_t s1, uint32_t t0, uint32_t t1) {
                RenderStats st;
                {
                    nb::gil_scoped_release release;
                    st = r.render(s0, s1, t0, t1);
                }
                return stats_to_dict(st);
            },
            "sample_begin"_a, "sample_end"_a, "tile_begin"_a = 0, "tile_end"_a = UINT32_MAX)
        .def("read_combined",
             [](const ReferenceRenderer& r, FloatOut out) {
                 check_out(out, r.film().num_pixels() * 4, "read_combined");
                 nb::gil_scoped_release release;
                 r.film().read_combined(out.data());
             }, "out"_a.noconvert())
        .def("read_depth",
             [](const ReferenceRenderer& r, FloatOut out) {
                 check_out(out, r.film().num_pixels(), "read_depth");
                 r.film().read_depth(out.data());
             }, "out"_a.noconvert())
        .def("read_normal",
             [](const ReferenceRenderer& r, FloatOut out) {
                 check_out(out, r.film().num_pixels() * 3, "read_normal");
                 r.film().read_normal(out.data());
             }, "out"_a.noconvert())
        .def("read_albedo",
             [](const ReferenceRenderer& r, FloatOut out) {
                 check_out(out, r.film().num_pixels() * 3, "read_albedo");
                 r.film().read_albedo(out.data());
             }, "out"_a.noconvert())
        .def("enable_light_groups", &ReferenceRenderer::enable_light_groups, "count"_a,
             "One Combined per light group 0..count-1 from the next sample on (clears them; 0 = off)")
        .def("read_light_group",
             [](const ReferenceRenderer& r, uint32_t group, FloatOut out) {
                 check_out(out, r.film().num_pixels() * 3, "read_light_group");
                 r.film().read_light_group(group, out.data());
             }, "group"_a, "out"_a.noconvert())
        .def("enable_light_passes", &ReferenceRenderer::enable_light_passes, "on"_a,
             "Accumulate the light passes (LightPass) from the next sample on (clears them)")
        .def("read_light_pass",
             [](const ReferenceRenderer& r, LightPass pass, FloatOut out) {
                 check_out(out, r.film().num_pixels() * 3, "read_light_pass");
                 if (r.film().light_passes_enabled()) {
                     r.film().read_light_pass(pass, out.data());
                 } else {
                     std::fill(out.data(), out.data() + out.size(), pass == LightPass::Shadow ? 1.f : 0.f);
                 }
             }, "pass_"_a, "out"_a.noconvert())
        .def("stats", [](const ReferenceRenderer& r) { return stats_to_dict(r.total_stats()); })
        .def("cancel", &ReferenceRenderer::cancel, "Stops a render() running on another thread after its current tiles");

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
        .def_rw("freeze_random", &FrameParams::freeze_random);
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
        .def("measure_ray_floor",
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
             }, "repetitions"_a = 5,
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
        .def("read_frame", [](const RestirSession& s, FloatOut out) {
                 session_idle(s, "read_frame");
                 check_out(out, uint64_t(s.width()) * s.height() * 4, "read_frame");
                 s.read_frame(out.data());
             }, "out"_a.noconvert())
        .def("read_accumulated", [](const RestirSession& s, FloatOut out) {
                 session_idle(s, "read_accumulated");
                 check_out(out, uint64_t(s.width()) * s.height() * 4, "read_accumulated");
                 s.read_accumulated(out.data());
             }, "out"_a.noconvert())
        .def("read_depth", [](const RestirSession& s, FloatOut out) {
                 session_idle(s, "read_depth");
                 check_out(out, uint64_t(s.width()) * s.height(), "read_depth");
                 s.read_depth(out.data());
             }, "out"_a.noconvert())
        .def("read_normal", [](const RestirSession& s, FloatOut out) {
                 session_idle(s, "read_normal");
                 check_out(out, uint64_t(s.width()) * s.height() * 3, "read_normal");
                 s.read_normal(out.data());
             }, "out"_a.noconvert())
        .def("read_albedo", [](const RestirSession& s, FloatOut out) {
                 session_idle(s, "read_albedo");
                 check_out(out, uint64_t(s.width()) * s.height() * 3, "read_albedo");
                 s.read_albedo(out.data());
             }, "out"_a.noconvert())
        .def("enable_light_passes", [](RestirSession& s, bool on) {
                 session_idle(s, "enable_light_passes");
                 s.enable_light_passes(on);
             }, "on"_a, "Accumulate the light passes (LightPass); restarts the running mean")
        .def_prop_ro("light_passes_enabled", &RestirSession::light_passes_enabled)
        .def("enable_light_groups", [](RestirSession& s, uint32_t count) {
                 session_idle(s, "enable_light_groups");
                 s.enable_light_groups(count);
             }, "count"_a, "Accumulate one Combined per light group 0..count-1 (0: off); restarts the running mean")
        .def_prop_ro("light_groups", &RestirSession::light_groups)
        .def("read_light_group", [](const RestirSession& s, uint32_t group, FloatOut out) {
                 session_idle(s, "read_light_group");
                 check_out(out, uint64_t(s.width()) * s.height() * 3, "read_light_group");
                 s.read_light_group(group, out.data());
             }, "group"_a, "out"_a.noconvert())
        .def("read_light_pass", [](const RestirSession& s, LightPass pass, FloatOut out) {
                 session_idle(s, "read_light_pass");
                 check_out(out, uint64_t(s.width()) * s.height() * 3, "read_light_pass");
                 s.read_light_pass(pass, out.data());
             }, "pass_"_a, "out"_a.noconvert())
        .def("read_motion", [](const RestirSession& s, FloatOut out) {
                 session_idle(s, "read_motion");
                 check_out(out, uint64_t(s.width()) * s.height() * 2, "read_motion");
                 s.read_motion(out.data());
             }, "out"_a.noconvert())
        .def("read_debug", [](const RestirSession& s, DebugView v, FloatOut out) {
                 session_idle(s, "read_debug");
                 check_out(out, uint64_t(s.width()) * s.height() * 4, "read_debug");
                 s.read_debug(v, out.data());
             }, "view"_a, "out"_a.noconvert())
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
                 auto own = [](auto* p) { return nb::capsule(p, [](void* q) noexcept { delete[] static_cast<decltype(p)>(q); }); };
                 nb::dict d;
                 d["light"] = nb::ndarray<nb::numpy, int64_t, nb::ndim<1>>(light, {n}, own(light));
                 d["ucw"] = nb::ndarray<nb::numpy, float, nb::ndim<1>>(ucw, {n}, own(ucw));
                 d["m"] = nb::ndarray<nb::numpy, float, nb::ndim<1>>(m, {n}, own(m));
                 d["age"] = nb::ndarray<nb::numpy, float, nb::ndim<1>>(age, {n}, own(age));
                 return d;
             });
}
