// nanobind module `_restir_native`: the only code that includes nanobind. API: native/API.md.
// Buffers are taken with .noconvert(): a wrongly typed or strided array raises TypeError instead
// of being silently copied (docs/robustness-notes.md, Array arguments).
#include "restir/bindings/common.h"

using namespace restir;
using namespace restir::bindings;

namespace restir::bindings {
void bind_restir_session(nb::module_& m);  // restir_bindings.cpp
void bind_vector_pass(nb::module_& m);     // vector_bindings.cpp
}  // namespace restir::bindings

namespace {

// An EnvironmentMapDesc over a numpy [H, W, 3|4] float32 buffer (read in place by the caller).
restir::EnvironmentMapDesc env_desc(const restir::bindings::FloatHWC& pixels, restir::EnvProjection projection,
                                    restir::EnvInterpolation interpolation, restir::EnvTransfer transfer,
                                    const std::optional<restir::bindings::Float33>& rotation) {
    const size_t c = pixels.shape(2);
    if (c != 3 && c != 4) throw std::invalid_argument("world map pixels must be [H, W, 3] or [H, W, 4]");
    if (pixels.shape(0) > (1u << 16) || pixels.shape(1) > (1u << 16))
        throw std::invalid_argument("world map larger than 65536 pixels on a side");
    restir::EnvironmentMapDesc d;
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
    return d;
}

}  // namespace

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
    nb::enum_<EnvTransfer>(m, "EnvTransfer").value("LINEAR", EnvTransfer::Linear).value("SRGB", EnvTransfer::Srgb);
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
            "uv_map", [](const TextureRef& r) { return std::vector<float>(r.uv_map, r.uv_map + 6); },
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
        .def_rw("metallic_tex", &MaterialDesc::metallic_tex)
        .def_rw("normal_tex", &MaterialDesc::normal_tex, "tangent-space normal map (Non-Color RGB)")
        .def_rw("normal_strength", &MaterialDesc::normal_strength, "the Normal Map node's Strength")
        .def_rw("alpha", &MaterialDesc::alpha, "Principled Alpha: rays pass the surface with probability 1 - alpha")
        .def_rw("alpha_tex", &MaterialDesc::alpha_tex, "Alpha from an image (channel 3: its alpha channel)")
        .def_rw("emission_tex", &MaterialDesc::emission_tex, "Multiplies emission (strength x Mix weight)");

    nb::class_<LightDesc>(m, "Light")
        .def(nb::init<>())
        .def_rw("type", &LightDesc::type)
        .RESTIR_VEC3_PROP(LightDesc, position)
        .RESTIR_VEC3_PROP(LightDesc, direction)
        .RESTIR_VEC3_PROP(LightDesc, axis_u)
        .RESTIR_VEC3_PROP(LightDesc, axis_v)
        .def_rw("ies_profile", &LightDesc::ies_profile,
                "POINT/SPOT: index of a Scene.add_ies profile shaping the light by direction, -1 = none")
        .RESTIR_VEC3_PROP(LightDesc, ies_x)
        .RESTIR_VEC3_PROP(LightDesc, ies_y)
        .RESTIR_VEC3_PROP(LightDesc, ies_z)
        .RESTIR_VEC3_PROP(LightDesc, emission)
        .def_rw("radius", &LightDesc::radius)
        .def_rw("soft_falloff", &LightDesc::soft_falloff)
        .def_rw("spot_half_angle", &LightDesc::spot_half_angle)
        .def_rw("spot_blend", &LightDesc::spot_blend)
        .def_rw("spot_square", &LightDesc::spot_square)
        .def_rw("spread", &LightDesc::spread, "RECT/DISK: Spread, full angle in radians (pi: none)")
        .def_rw("sun_half_angle", &LightDesc::sun_half_angle)
        .def_rw("visible_camera", &LightDesc::visible_camera)
        .def_rw("cast_shadow", &LightDesc::cast_shadow)
        .def_rw("diffuse_factor", &LightDesc::diffuse_factor)
        .def_rw("specular_factor", &LightDesc::specular_factor)
        .def_rw("key", &LightDesc::key)
        .def_rw("group", &LightDesc::group, "light group index (view layer's lightgroups), -1 = none")
        .def_rw("light_sets", &LightDesc::light_sets,
                "light linking: bit s on = lights surfaces of receiver set s (all bits: every surface)")
        .def_rw("shadow_sets", &LightDesc::shadow_sets,
                "shadow linking: bit b on = objects of blocker set b shadow it (all bits: every object)");

    nb::class_<Camera>(m, "Camera")
        .def(nb::init<>())
        .def_rw("type", &Camera::type)
        .def_prop_rw(
            "world_from_camera", [](const Camera& c) { return to_matrix(c.world_from_camera); },
            [](Camera& c, const Float44& mm) { c.world_from_camera = to_transform(mm); }, nb::arg("value").noconvert())
        .def_rw("half_width", &Camera::half_width)
        .def_rw("half_height", &Camera::half_height)
        .def_rw("shift_x", &Camera::shift_x)
        .def_rw("shift_y", &Camera::shift_y)
        .def_rw("clip_start", &Camera::clip_start)
        .def_rw("clip_end", &Camera::clip_end);

    nb::class_<PyMeshHandle>(m, "MeshHandle").def_prop_ro("triangles", [](const PyMeshHandle& h) {
        return h.mesh->num_triangles();
    });
    nb::class_<PyTextureHandle>(m, "TextureHandle").def_prop_ro("bytes", [](const PyTextureHandle& h) {
        return h.texture->bytes();
    });

    nb::class_<PyScene>(m, "Scene")
        .def(nb::init<>())
        .def(
            "mesh_handle", [](const PyScene& s, uint32_t i) { return PyMeshHandle{s.scene->shared_mesh(i)}; },
            "mesh_id"_a, "The committed mesh, validated and with its BVH, for add_mesh_handle() of a later Scene")
        .def(
            "add_mesh_handle", [](PyScene& s, const PyMeshHandle& h) { return s.scene->add_shared_mesh(h.mesh); },
            "handle"_a, "Adds a mesh of a committed Scene without copying it or re-building its BVH")
        .def(
            "texture_handle", [](const PyScene& s, uint32_t i) { return PyTextureHandle{s.scene->shared_texture(i)}; },
            "texture_id"_a)
        .def(
            "add_texture_handle",
            [](PyScene& s, const PyTextureHandle& h) { return s.scene->add_shared_texture(h.texture); }, "handle"_a,
            "Adds a texture of another Scene without copying its texels")
        .def(
            "share_world_map_of", [](PyScene& s, const PyScene& other) { s.scene->share_world_map_of(*other.scene); },
            "other"_a, "Uses other's world map and its importance sampler (no rebuild)")
        .def(
            "add_mesh",
            [](PyScene& s, const FloatN3& positions, const IntN3& indices, std::optional<FloatN3> corner_normals,
               std::optional<FloatN2> corner_uvs, std::optional<IntN> material_indices,
               std::optional<FloatN4> corner_tangents) {
                Mesh mesh;
                const size_t nv = positions.shape(0), nt = indices.shape(0);
                mesh.positions.resize(nv);
                std::memcpy(mesh.positions.data(), positions.data(), nv * sizeof(Vec3));
                mesh.indices.resize(nt * 3);
                std::memcpy(mesh.indices.data(), indices.data(), nt * 3 * sizeof(uint32_t));
                if (corner_normals) {
                    if (corner_normals->shape(0) != nt * 3)
                        throw std::invalid_argument("corner_normals must be [T*3, 3]");
                    mesh.corner_normals.resize(nt * 3);
                    std::memcpy(mesh.corner_normals.data(), corner_normals->data(), nt * 3 * sizeof(Vec3));
                }
                if (corner_uvs) {
                    if (corner_uvs->shape(0) != nt * 3) throw std::invalid_argument("corner_uvs must be [T*3, 2]");
                    mesh.corner_uvs.resize(nt * 3);
                    std::memcpy(mesh.corner_uvs.data(), corner_uvs->data(), nt * 3 * sizeof(Vec2));
                }
                if (corner_tangents) {
                    if (corner_tangents->shape(0) != nt * 3)
                        throw std::invalid_argument("corner_tangents must be [T*3, 4]");
                    mesh.corner_tangents.resize(nt * 3);
                    mesh.corner_tangent_signs.resize(nt * 3);
                    const float* tg = corner_tangents->data();
                    for (size_t k = 0; k < nt * 3; ++k) {
                        mesh.corner_tangents[k] = Vec3(tg[4 * k], tg[4 * k + 1], tg[4 * k + 2]);
                        mesh.corner_tangent_signs[k] = tg[4 * k + 3];
                    }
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
            "corner_uvs"_a.noconvert() = nb::none(), "material_indices"_a.noconvert() = nb::none(),
            "corner_tangents"_a.noconvert() = nb::none(),
            "corner_tangents: float32 [T*3, 4], MikkTSpace tangent (object space) and bitangent sign per corner, "
            "for tangent-space normal maps")
        .def(
            "add_instance",
            [](PyScene& s, uint32_t mesh, const Float44& world_from_object, const IntN& material_ids, int64_t key,
               float terminator_offset, int32_t group, uint32_t receiver_set, uint32_t blocker_set, uint64_t light_sets,
               uint64_t shadow_sets) {
                Instance inst;
                inst.mesh = mesh;
                inst.group = group < 0 ? -1 : group;
                if (receiver_set > 63 || blocker_set > 63)
                    throw std::invalid_argument("add_instance: receiver_set and blocker_set are 0-63");
                inst.receiver_set = uint8_t(receiver_set);
                inst.blocker_set = uint8_t(blocker_set);
                inst.light_sets = light_sets;
                inst.shadow_sets = shadow_sets;
                // Blender's range is [0, 1]; NaN or out of range falls back to its default.
                inst.terminator_offset =
                    std::isfinite(terminator_offset) ? std::clamp(terminator_offset, 0.f, 1.f) : 0.1f;
                inst.world_from_object = to_transform(world_from_object);
                const int32_t* mi = material_ids.data();
                for (size_t i = 0; i < material_ids.shape(0); ++i)
                    inst.material_ids.push_back(mi[i] < 0 ? UINT32_MAX : uint32_t(mi[i]));
                inst.key = key;
                return s.scene->add_instance(std::move(inst));
            },
            "mesh_id"_a, "world_from_object"_a.noconvert(), "material_ids"_a.noconvert(), "key"_a = 0,
            "terminator_offset"_a = 0.1f, "group"_a = -1, "receiver_set"_a = 0, "blocker_set"_a = 0,
            "light_sets"_a = ~uint64_t(0), "shadow_sets"_a = ~uint64_t(0),
            "terminator_offset: Object.shadow_terminator_geometry_offset (shadow rays of smooth triangles); "
            "group: light group of the object's emission, -1 = none; receiver_set, blocker_set: the object's "
            "light and shadow linking sets (0-63); light_sets, shadow_sets: its emission's memberships "
            "(docs/scene-support.md, Light and shadow linking)")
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
        .def("set_world",
             [](PyScene& s, const std::tuple<float, float, float>& c) { s.scene->set_world(from_tuple(c)); })
        .def(
            "add_ies",
            [](PyScene& s, const FloatN& h, const FloatN& v, const FloatN& values) {
                return s.scene->add_ies(std::vector<float>(h.data(), h.data() + h.shape(0)),
                                        std::vector<float>(v.data(), v.data() + v.shape(0)),
                                        std::vector<float>(values.data(), values.data() + values.shape(0)));
            },
            "h_angles"_a.noconvert(), "v_angles"_a.noconvert(), "values"_a.noconvert(),
            "IES profile (radians, increasing; h over [0, 2 pi], values[h * len(v) + v] in Cycles' units, "
            "restir_addon/export/ies.py); returns the index for Light.ies_profile")
        .def(
            "set_world_group", [](PyScene& s, int32_t g) { s.scene->set_world_group(g < 0 ? -1 : g); }, "group"_a,
            "The world light's light group, -1 = none")
        .def(
            "set_world_map",
            [](PyScene& s, const FloatHWC& pixels, EnvProjection projection, EnvInterpolation interpolation,
               EnvTransfer transfer, std::optional<Float33> rotation) {
                // The numpy buffer is read in place (no copy on the Python side); the Scene keeps
                // its own sanitised copy.
                const EnvironmentMapDesc d = env_desc(pixels, projection, interpolation, transfer, rotation);
                nb::gil_scoped_release release;
                s.scene->set_world_map(d);
            },
            "pixels"_a.noconvert(), "projection"_a = EnvProjection::Equirectangular,
            "interpolation"_a = EnvInterpolation::Linear, "transfer"_a = EnvTransfer::Linear,
            "rotation"_a.noconvert() = nb::none(),
            "World radiance = set_world() x this map: float32 [H, W, 3|4], row 0 = bottom; rotation: map dir = R world "
            "dir")
        .def(
            "set_camera_world",
            [](PyScene& s, const std::tuple<float, float, float>& c) { s.scene->set_camera_world(from_tuple(c)); },
            "rgb"_a,
            "What escaping camera rays see instead of the world light (Cycles' Is Camera Ray split); the world "
            "still lights the scene")
        .def(
            "set_camera_world_map",
            [](PyScene& s, const FloatHWC& pixels, EnvProjection projection, EnvInterpolation interpolation,
               EnvTransfer transfer, std::optional<Float33> rotation) {
                const EnvironmentMapDesc d = env_desc(pixels, projection, interpolation, transfer, rotation);
                nb::gil_scoped_release release;
                s.scene->set_camera_world_map(d);
            },
            "pixels"_a.noconvert(), "projection"_a = EnvProjection::Equirectangular,
            "interpolation"_a = EnvInterpolation::Linear, "transfer"_a = EnvTransfer::Linear,
            "rotation"_a.noconvert() = nb::none(),
            "The camera world's map (as set_world_map), times set_camera_world()")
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
        .def(
            "cancel_commit", [](PyScene& s) { s.scene->cancel_commit(); },
            "Thread-safe: a commit() running on another thread (or the next one) raises BuildCancelled")
        .def_prop_ro("committed", [](const PyScene& s) { return s.scene->committed(); })
        .def_prop_ro("num_lights", [](const PyScene& s) { return s.scene->lights().size(); })
        .def("light_pmf", [](const PyScene& s, uint32_t i) { return s.scene->light_distribution().pmf(i); });

    nb::enum_<LightSelection>(m, "LightSelection")
        .value("POWER", LightSelection::Power)
        .value("TREE", LightSelection::Tree);
    nb::enum_<SampleSequence>(m, "SampleSequence")
        .value("INDEPENDENT", SampleSequence::Independent)
        .value("SOBOL_BURLEY", SampleSequence::SobolBurley);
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
        .def_rw("light_selection", &ReferenceParams::light_selection,
                "Light selection: POWER (default) or TREE (light tree)")
        .def_rw("sequence", &ReferenceParams::sequence,
                "Random numbers of NEE and BSDF sampling: INDEPENDENT (default) or SOBOL_BURLEY");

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
                    throw std::invalid_argument("resolution too large (" + std::to_string(w) + "x" + std::to_string(h) +
                                                ")");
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
        .def(
            "read_combined",
            [](const ReferenceRenderer& r, FloatOut out) {
                check_out(out, r.film().num_pixels() * 4, "read_combined");
                nb::gil_scoped_release release;
                r.film().read_combined(out.data());
            },
            "out"_a.noconvert())
        .def(
            "read_depth",
            [](const ReferenceRenderer& r, FloatOut out) {
                check_out(out, r.film().num_pixels(), "read_depth");
                r.film().read_depth(out.data());
            },
            "out"_a.noconvert())
        .def(
            "read_normal",
            [](const ReferenceRenderer& r, FloatOut out) {
                check_out(out, r.film().num_pixels() * 3, "read_normal");
                r.film().read_normal(out.data());
            },
            "out"_a.noconvert())
        .def(
            "read_albedo",
            [](const ReferenceRenderer& r, FloatOut out) {
                check_out(out, r.film().num_pixels() * 3, "read_albedo");
                r.film().read_albedo(out.data());
            },
            "out"_a.noconvert())
        .def("enable_light_groups", &ReferenceRenderer::enable_light_groups, "count"_a,
             "One Combined per light group 0..count-1 from the next sample on (clears them; 0 = off)")
        .def(
            "read_light_group",
            [](const ReferenceRenderer& r, uint32_t group, FloatOut out) {
                check_out(out, r.film().num_pixels() * 3, "read_light_group");
                r.film().read_light_group(group, out.data());
            },
            "group"_a, "out"_a.noconvert())
        .def("enable_light_passes", &ReferenceRenderer::enable_light_passes, "on"_a,
             "Accumulate the light passes (LightPass) from the next sample on (clears them)")
        .def(
            "read_light_pass",
            [](const ReferenceRenderer& r, LightPass pass, FloatOut out) {
                check_out(out, r.film().num_pixels() * 3, "read_light_pass");
                if (r.film().light_passes_enabled()) {
                    r.film().read_light_pass(pass, out.data());
                } else {
                    std::fill(out.data(), out.data() + out.size(), pass == LightPass::Shadow ? 1.f : 0.f);
                }
            },
            "pass_"_a, "out"_a.noconvert())
        .def("stats", [](const ReferenceRenderer& r) { return stats_to_dict(r.total_stats()); })
        .def("cancel", &ReferenceRenderer::cancel,
             "Stops a render() running on another thread after its current tiles");
    bind_restir_session(m);
    bind_vector_pass(m);
}
