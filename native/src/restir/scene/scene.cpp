// Scene assembly and validation (see scene.h). The geometry filter here mirrors what Embree drops
// silently (docs/embree.md, Dropped primitives), so the light builder never turns discarded
// triangles into NaN light power.
#include "restir/scene/scene.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <unordered_map>

#include "restir/accel/embree_scene.h"
#include "restir/core/sanitize.h"

namespace restir {

namespace {

// The analytic light shapes as the accel's user primitives (accel/ knows no LightDesc).
void shape_bounds(const void* user, uint32_t id, Vec3& lo, Vec3& hi) {
    light_shape_bounds((*static_cast<const std::vector<LightDesc>*>(user))[id], lo, hi);
}

float shape_intersect(const void* user, uint32_t id, Vec3 org, Vec3 dir, float tnear, float tfar) {
    return intersect_light((*static_cast<const std::vector<LightDesc>*>(user))[id], org, dir, tnear, tfar);
}

}  // namespace

Scene::Scene() = default;
Scene::~Scene() = default;

uint32_t Scene::add_mesh(Mesh mesh) {
    if (m_committed) throw std::runtime_error("Scene is committed; create a new Scene to edit");
    if (mesh.indices.size() % 3 != 0) throw std::invalid_argument("indices must hold 3 entries per triangle");
    const size_t nt = mesh.indices.size() / 3;
    if (!mesh.corner_normals.empty() && mesh.corner_normals.size() != 3 * nt)
        throw std::invalid_argument("corner_normals must have 3 rows per triangle");
    if (!mesh.corner_uvs.empty() && mesh.corner_uvs.size() != 3 * nt)
        throw std::invalid_argument("corner_uvs must have 3 rows per triangle");
    if (!mesh.corner_tangents.empty() &&
        (mesh.corner_tangents.size() != 3 * nt || mesh.corner_tangent_signs.size() != 3 * nt))
        throw std::invalid_argument("corner_tangents must have 3 rows per triangle");
    for (Vec3& t : mesh.corner_tangents)
        if (!is_finite(t)) t = Vec3(0.f);  // no tangent there: that corner adds no direction
    for (float& sgn : mesh.corner_tangent_signs) sgn = sgn < 0.f ? -1.f : 1.f;
    if (!mesh.material_slot.empty() && mesh.material_slot.size() != nt)
        throw std::invalid_argument("material_indices must have one entry per triangle");
    mesh.tri_valid.clear();
    mesh.validated = false;
    mesh.accel.reset();
    auto owned = std::make_shared<Mesh>(std::move(mesh));
    m_own_meshes.push_back(owned);
    m_meshes.push_back(std::move(owned));
    return uint32_t(m_meshes.size() - 1);
}

uint32_t Scene::add_shared_mesh(std::shared_ptr<const Mesh> mesh) {
    if (m_committed) throw std::runtime_error("Scene is committed; create a new Scene to edit");
    if (!mesh || !mesh->validated || !mesh->accel)
        throw std::invalid_argument("add_shared_mesh: the mesh must come from a committed Scene");
    m_meshes.push_back(std::move(mesh));
    return uint32_t(m_meshes.size() - 1);
}

std::shared_ptr<const Mesh> Scene::shared_mesh(uint32_t i) const {
    if (!m_committed) throw std::logic_error("shared_mesh: commit() the Scene first");
    if (i >= m_meshes.size()) throw std::out_of_range("shared_mesh: unknown mesh id");
    return m_meshes[i];
}

uint32_t Scene::add_instance(Instance inst) {
    if (m_committed) throw std::runtime_error("Scene is committed; create a new Scene to edit");
    if (inst.mesh >= m_meshes.size()) throw std::invalid_argument("add_instance: unknown mesh id");
    if (inst.material_ids.empty()) throw std::invalid_argument("add_instance: material_ids must not be empty");
    if (inst.receiver_set > 63 || inst.blocker_set > 63)
        throw std::invalid_argument("add_instance: receiver and blocker sets are 0-63");
    m_instances.push_back(std::move(inst));
    return uint32_t(m_instances.size() - 1);
}

uint32_t Scene::add_material(const MaterialDesc& m) {
    if (m_committed) throw std::runtime_error("Scene is committed; create a new Scene to edit");
    m_materials.push_back(make_material(m));
    return uint32_t(m_materials.size() - 1);
}

uint32_t Scene::add_texture(Texture tex) {
    if (m_committed) throw std::runtime_error("Scene is committed; create a new Scene to edit");
    if (tex.width == 0 || tex.height == 0 || tex.width > (1u << 16) || tex.height > (1u << 16))
        throw std::invalid_argument("add_texture: width and height must be in [1, 65536]");
    if (!tex.valid()) throw std::invalid_argument("add_texture: texel array does not hold width * height * 4 values");
    for (float& v : tex.f32)
        if (!is_finite(v)) v = 0.f;
    m_textures.push_back(std::make_shared<const Texture>(std::move(tex)));
    return uint32_t(m_textures.size() - 1);
}

uint32_t Scene::add_shared_texture(std::shared_ptr<const Texture> tex) {
    if (m_committed) throw std::runtime_error("Scene is committed; create a new Scene to edit");
    if (!tex) throw std::invalid_argument("add_shared_texture: no texture");
    m_textures.push_back(std::move(tex));
    return uint32_t(m_textures.size() - 1);
}

std::shared_ptr<const Texture> Scene::shared_texture(uint32_t i) const {
    if (i >= m_textures.size()) throw std::out_of_range("shared_texture: unknown texture id");
    return m_textures[i];
}

uint32_t Scene::add_ies(std::vector<float> h_angles, std::vector<float> v_angles, std::vector<float> values) {
    if (m_committed) throw std::runtime_error("Scene is committed; create a new Scene to edit");
    m_ies.push_back(std::make_shared<const IesProfile>(std::move(h_angles), std::move(v_angles), std::move(values)));
    return uint32_t(m_ies.size() - 1);
}

uint32_t Scene::add_light(const LightDesc& l) {
    if (m_committed) throw std::runtime_error("Scene is committed; create a new Scene to edit");
    if (l.type == LightType::Triangle || l.type == LightType::World)
        throw std::invalid_argument("add_light: use materials for emissive meshes and set_world for the world");
    if (l.ies_profile >= int32_t(m_ies.size())) throw std::invalid_argument("add_light: unknown ies_profile");
    m_analytic_lights.push_back(l);
    m_analytic_lights.back().ies = l.ies_profile >= 0 ? m_ies[size_t(l.ies_profile)].get() : nullptr;
    return uint32_t(m_analytic_lights.size() - 1);
}

void Scene::validate_geometry() {
    for (const std::shared_ptr<Mesh>& own : m_own_meshes) {
        Mesh& mesh = *own;
        const uint32_t nt = mesh.num_triangles();
        const size_t nv = mesh.positions.size();
        mesh.tri_valid.assign(nt, 1);
        for (uint32_t t = 0; t < nt; ++t) {
            const uint32_t i0 = mesh.indices[3 * t], i1 = mesh.indices[3 * t + 1], i2 = mesh.indices[3 * t + 2];
            if (i0 >= nv || i1 >= nv || i2 >= nv) {
                mesh.tri_valid[t] = 0;
                ++mesh.dropped_nonfinite;
                continue;
            }
            const Vec3 a = mesh.positions[i0], b = mesh.positions[i1], c = mesh.positions[i2];
            if (!coord_valid(a) || !coord_valid(b) || !coord_valid(c)) {
                mesh.tri_valid[t] = 0;
                ++mesh.dropped_nonfinite;
                continue;
            }
            const float area2 = length_sq(cross(b - a, c - a));
            if (!(area2 > 0.f) || !is_finite(area2)) {
                mesh.tri_valid[t] = 0;
                ++mesh.dropped_degenerate;
            }
        }
        mesh.validated = true;
    }
    // Shared meshes report their dropped triangles too, as they did in the Scene that built them.
    for (const auto& mesh : m_meshes) {
        m_report.dropped_nonfinite += mesh->dropped_nonfinite;
        m_report.dropped_degenerate += mesh->dropped_degenerate;
    }
    m_bounds_min = Vec3(3e38f);
    m_bounds_max = Vec3(-3e38f);
    for (Instance& inst : m_instances) {
        bool finite = true;
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 4; ++c) finite = finite && is_finite(inst.world_from_object.m[r][c]);
        if (!finite || !inst.world_from_object.inverse(inst.object_from_world)) {
            // A singular or non-finite transform (zero scale) has no visible surface.
            inst.enabled = false;
            inst.world_from_object = Transform();
            inst.object_from_world = Transform();
            m_report.warnings.push_back("instance with a singular or non-finite transform ignored");
            continue;
        }
        inst.flip_normals = inst.world_from_object.det3() < 0.f;
        for (uint32_t& mid : inst.material_ids)
            if (mid >= m_materials.size()) mid = UINT32_MAX;  // resolved to the default material
        const Mesh& mesh = *m_meshes[inst.mesh];
        for (uint32_t t = 0; t < mesh.num_triangles(); ++t) {
            if (!mesh.tri_valid[t]) continue;
            for (int k = 0; k < 3; ++k) {
                const Vec3 p = inst.world_from_object.point(mesh.positions[mesh.indices[3 * t + k]]);
                if (!coord_valid(p)) continue;
                m_bounds_min = vmin(m_bounds_min, p);
                m_bounds_max = vmax(m_bounds_max, p);
            }
        }
    }
    for (const auto& mesh : m_meshes) m_report.triangles += mesh->num_triangles();
}

namespace {

// Mean radiance of a textured triangle, the light's power for selection (any positive value keeps
// every estimator unbiased; the closer, the less noise): the texture averaged at stratified
// points, about one per texel the triangle covers (16 to 1024). A triangle whose points all read
// black keeps a small positive mean, so BSDF rays that hit it still count it as a light.
Vec3 mean_triangle_emission(const TriangleEmission& te) {
    const float* m = te.ref.uv_map;
    auto st = [m](Vec2 uv) { return Vec2{m[0] * uv.x + m[1] * uv.y + m[2], m[3] * uv.x + m[4] * uv.y + m[5]}; };
    const Vec2 a = st(te.uv0), b = st(te.uv1), c = st(te.uv2);
    const double texels = 0.5 * std::fabs(double(b.x - a.x) * (c.y - a.y) - double(c.x - a.x) * (b.y - a.y)) *
                          double(te.texture->width) * double(te.texture->height);
    const uint32_t n = uint32_t(std::clamp(std::isfinite(texels) ? texels : 1024.0, 16.0, 1024.0));
    Vec3 sum(0.f);
    for (uint32_t i = 0; i < n; ++i) sum += te.radiance(sample_uniform_triangle(r2_point(i, {0.5f, 0.5f})));
    Vec3 mean = sum / float(n);
    const Vec3 floor = te.scale * 1e-4f;
    if (!is_finite(mean)) mean = floor;
    return vmax(mean, floor);
}

}  // namespace

void Scene::build_emissive_lights() {
    std::unordered_map<const Texture*, uint64_t> texture_hashes;
    for (uint32_t ii = 0; ii < m_instances.size(); ++ii) {
        Instance& inst = m_instances[ii];
        if (!inst.enabled) continue;
        const Mesh& mesh = *m_meshes[inst.mesh];
        bool any_emissive = false;
        for (uint32_t mid : inst.material_ids)
            if (mid < m_materials.size() && m_materials[mid].emissive) any_emissive = true;
        if (!any_emissive) continue;
        inst.prim_light.assign(mesh.num_triangles(), -1);
        for (uint32_t t = 0; t < mesh.num_triangles(); ++t) {
            if (!mesh.tri_valid[t]) continue;
            const uint32_t slot = mesh.material_slot.empty() ? 0u : mesh.material_slot[t];
            const uint32_t mid = inst.material_ids[std::min<size_t>(slot, inst.material_ids.size() - 1)];
            if (mid >= m_materials.size() || !m_materials[mid].emissive) continue;
            const Vec3 a = inst.world_from_object.point(mesh.positions[mesh.indices[3 * t]]);
            const Vec3 b = inst.world_from_object.point(mesh.positions[mesh.indices[3 * t + 1]]);
            const Vec3 c = inst.world_from_object.point(mesh.positions[mesh.indices[3 * t + 2]]);
            LightDesc l;
            l.type = LightType::Triangle;
            l.position = a;
            l.axis_u = b - a;
            l.axis_v = c - a;
            l.emission = m_materials[mid].desc.emission;
            if (m_materials[mid].emission_textured) {
                const MaterialDesc& md = m_materials[mid].desc;
                const Texture& tex = *m_textures[uint32_t(md.emission_tex.texture)];
                TriangleEmission te;
                te.texture = &tex;
                te.ref = md.emission_tex;
                if (!mesh.corner_uvs.empty()) {
                    te.uv0 = mesh.corner_uvs[3 * t];
                    te.uv1 = mesh.corner_uvs[3 * t + 1];
                    te.uv2 = mesh.corner_uvs[3 * t + 2];
                }
                te.scale = md.emission;
                auto h = texture_hashes.find(&tex);
                if (h == texture_hashes.end()) h = texture_hashes.emplace(&tex, texture_content_hash(tex)).first;
                te.texture_hash = h->second;
                l.emission = mean_triangle_emission(te);
                m_tri_emission.push_back(te);
                l.tex_emission = &m_tri_emission.back();
            }
            l.instance = ii;
            l.prim = t;
            l.key = inst.key;
            l.group = inst.group;
            l.light_sets = inst.light_sets;
            l.shadow_sets = inst.shadow_sets;
            if (!finalize_light(l)) continue;
            inst.prim_light[t] = int32_t(m_lights.size());
            m_lights.push_back(l);
            ++m_report.emissive_triangles;
        }
    }
}

void Scene::build_light_distribution() {
    std::vector<double> w(m_lights.size());
    for (size_t i = 0; i < m_lights.size(); ++i) w[i] = light_power(m_lights[i], m_scene_radius);
    m_light_distribution = DiscreteDistribution(w);
}

void Scene::validate_textures() {
    uint64_t bad = 0;
    auto check = [&](TextureRef& r, int32_t max_channel = 2) {
        if (!r.active()) return;
        if (uint32_t(r.texture) >= m_textures.size()) {
            r.texture = -1;  // the material's constant applies
            ++bad;
            return;
        }
        for (float& v : r.uv_map)
            if (!is_finite(v)) {
                const TextureRef identity;
                std::copy(identity.uv_map, identity.uv_map + 6, r.uv_map);
                break;
            }
        if (r.channel < -1 || r.channel > max_channel) r.channel = -1;
    };
    for (Material& m : m_materials) {
        check(m.desc.base_color_tex);
        check(m.desc.roughness_tex);
        check(m.desc.metallic_tex);
        check(m.desc.emission_tex);
        check(m.desc.normal_tex);
        check(m.desc.alpha_tex, 3);  // 3: the image's alpha channel
        m.alpha_tested = m.has_bsdf && !m.emissive && (m.desc.alpha < 1.f || m.desc.alpha_tex.active());
        m.textured = m.desc.base_color_tex.active() || m.desc.roughness_tex.active() || m.desc.metallic_tex.active();
        m.emission_textured = m.emissive && m.desc.emission_tex.active();
    }
    if (bad > 0)
        m_report.warnings.push_back(std::to_string(bad) +
                                    " material inputs refer to a missing texture (constant used)");
    m_report.textures = m_textures.size();
    for (const auto& t : m_textures) m_report.texture_bytes += t->bytes();
}

const SceneReport& Scene::commit() {
    if (m_committed) return m_report;
    if (m_commit_cancelled) throw std::logic_error("commit() of a Scene whose commit was cancelled");
    try {
        return commit_impl();
    } catch (const BuildCancelled&) {
        m_commit_cancelled = true;
        throw;
    }
}

const SceneReport& Scene::commit_impl() {
    const std::atomic<bool>* cancel = &m_cancel_commit;
    if (cancel->load()) throw BuildCancelled();
    validate_geometry();
    if (cancel->load()) throw BuildCancelled();
    validate_textures();
    if (m_report.dropped_nonfinite > 0)
        m_report.warnings.push_back(std::to_string(m_report.dropped_nonfinite) +
                                    " triangles with non-finite or out-of-range vertices skipped");
    if (m_report.dropped_degenerate > 0)
        m_report.warnings.push_back(std::to_string(m_report.dropped_degenerate) + " zero-area triangles skipped");
    if (m_bounds_min.x > m_bounds_max.x) {
        m_bounds_min = Vec3(-1.f);
        m_bounds_max = Vec3(1.f);
    }
    m_scene_radius = std::max(0.5f * length(m_bounds_max - m_bounds_min), 1e-3f);
    if (!is_finite(m_scene_radius)) m_scene_radius = 1e6f;

    m_lights.clear();
    for (LightDesc l : m_analytic_lights) {
        if (finalize_light(l)) {
            m_lights.push_back(l);
        } else {
            ++m_report.disabled_lights;
        }
    }
    build_emissive_lights();
    if (!is_black(m_world) && is_finite(m_world)) {
        LightDesc w;
        w.type = LightType::World;
        w.emission = m_world;
        w.env = m_world_map.get();
        w.visible_camera = !m_has_camera_world;  // the camera sees camera_world() instead
        w.group = m_world_group;
        if (finalize_light(w)) {
            m_lights.push_back(w);
            m_report.world_light = true;
        } else if (w.env) {
            m_report.warnings.push_back("world map is black everywhere: no world light");
        }
    } else if (!is_finite(m_world)) {
        m_world = Vec3(0.f);
        m_report.warnings.push_back("non-finite world colour ignored");
    }
    if (m_world_map) {
        m_report.world_map_bytes = m_world_map->bytes();
        const EnvironmentMapReport& r = m_world_map_report;
        if (r.nonfinite_pixels > 0)
            m_report.warnings.push_back("world map: " + std::to_string(r.nonfinite_pixels) +
                                        " NaN/Inf pixel channels read as 0");
        if (r.negative_pixels > 0)
            m_report.warnings.push_back("world map: " + std::to_string(r.negative_pixels) +
                                        " negative pixel channels read as 0");
        if (r.clamped_pixels > 0)
            m_report.warnings.push_back("world map: " + std::to_string(r.clamped_pixels) +
                                        " pixel channels above 1e20 clamped");
        if (r.rotation_repaired)
            m_report.warnings.push_back("world map: rotation not orthonormal or not finite (identity used)");
    }
    if (m_report.disabled_lights > 0)
        m_report.warnings.push_back(std::to_string(m_report.disabled_lights) +
                                    " lights without contribution (zero or invalid strength/size) skipped");
    m_report.lights = m_lights.size();
    build_light_distribution();
    for (const std::shared_ptr<Mesh>& own : m_own_meshes) {
        TriangleMeshInput in;
        in.positions = own->positions.data();
        in.num_positions = own->positions.size();
        in.indices = own->indices.data();
        in.tri_valid = own->tri_valid.empty() ? nullptr : own->tri_valid.data();
        in.num_triangles = own->num_triangles();
        own->accel = build_mesh_accel(in, cancel);
    }
    m_own_meshes.clear();  // validated and built: from now on shared like any other
    std::vector<InstanceInput> instances(m_instances.size());
    for (size_t ii = 0; ii < m_instances.size(); ++ii) {
        if (!m_instances[ii].enabled) continue;
        instances[ii].blas = m_meshes[m_instances[ii].mesh]->accel;
        instances[ii].world_from_object = m_instances[ii].world_from_object;
        instances[ii].blocker_set = m_instances[ii].blocker_set;
        for (uint32_t id : m_instances[ii].material_ids)
            if (id < m_materials.size() && m_materials[id].alpha_tested) instances[ii].alpha = true;
    }
    AlphaSource alpha;
    alpha.user = this;
    alpha.alpha = [](const void* user, uint32_t inst, uint32_t prim, float u, float v) {
        return static_cast<const Scene*>(user)->surface_alpha(inst, prim, u, v);
    };
    ShapeSource shapes;
    shapes.user = &m_lights;  // the Scene owns both, and the accel is destroyed first
    shapes.bounds = shape_bounds;
    shapes.intersect = shape_intersect;
    for (uint32_t i = 0; i < m_lights.size(); ++i)
        if (light_is_intersectable(m_lights[i]) && m_lights[i].enabled) shapes.ids.push_back(i);
    m_accel = std::make_unique<EmbreeScene>(instances, shapes, cancel, alpha);
    if (!m_accel->build_error().empty()) m_report.warnings.push_back(m_accel->build_error());
    m_committed = true;
    return m_report;
}

void Scene::set_world_map(const EnvironmentMapDesc& d) {
    if (m_committed) throw std::runtime_error("Scene is committed; create a new Scene to edit");
    m_world_map_report = EnvironmentMapReport{};
    m_world_map = EnvironmentMap::build(d, &m_world_map_report);
}

void Scene::set_camera_world(Vec3 radiance) {
    if (m_committed) throw std::runtime_error("Scene is committed; create a new Scene to edit");
    const bool ok = is_finite(radiance) && radiance.x >= 0.f && radiance.y >= 0.f && radiance.z >= 0.f;
    m_camera_world = ok ? radiance : Vec3(0.f);
    m_has_camera_world = true;
}

void Scene::set_camera_world_map(const EnvironmentMapDesc& d) {
    if (m_committed) throw std::runtime_error("Scene is committed; create a new Scene to edit");
    EnvironmentMapReport report;
    m_camera_world_map = EnvironmentMap::build(d, &report);
    m_has_camera_world = true;
}

void Scene::share_world_map_of(const Scene& other) {
    if (m_committed) throw std::runtime_error("Scene is committed; create a new Scene to edit");
    m_world_map = other.m_world_map;
    m_world_map_report = other.m_world_map_report;
}

void Scene::set_camera(const Camera& c) {
    validate_camera(c);
    m_camera = c;
    m_has_camera = true;
}

void validate_camera(const Camera& c) {
    Transform inv;
    const Transform& m = c.world_from_camera;
    bool finite = true;
    for (int r = 0; r < 3; ++r)
        for (int k = 0; k < 4; ++k) finite = finite && std::isfinite(m.m[r][k]);
    if (!finite) throw std::invalid_argument("camera matrix has non-finite entries");
    if (!m.inverse(inv)) throw std::invalid_argument("camera matrix is singular (zero scale?)");
    if (!(std::isfinite(c.half_width) && std::isfinite(c.half_height) && c.half_width > 0.f && c.half_height > 0.f))
        throw std::invalid_argument("camera field of view / sensor extent is not a positive finite number");
    if (!(std::isfinite(c.shift_x) && std::isfinite(c.shift_y)))
        throw std::invalid_argument("camera shift is not finite");
}

float Scene::surface_alpha(uint32_t instance, uint32_t prim, float u, float v) const {
    if (instance >= m_instances.size()) return 1.f;
    const Instance& inst = m_instances[instance];
    const Mesh& mesh = *m_meshes[inst.mesh];
    if (prim >= mesh.num_triangles() || inst.material_ids.empty()) return 1.f;
    const uint32_t slot = mesh.material_slot.empty() ? 0u : mesh.material_slot[prim];
    const uint32_t id = inst.material_ids[std::min<size_t>(slot, inst.material_ids.size() - 1)];
    if (id >= m_materials.size() || !m_materials[id].alpha_tested) return 1.f;
    const MaterialDesc& d = m_materials[id].desc;
    if (!d.alpha_tex.active()) return d.alpha;
    Vec2 uv{0.f, 0.f};
    if (!mesh.corner_uvs.empty()) {
        const float w = 1.f - u - v;
        const Vec2 t0 = mesh.corner_uvs[3 * prim], t1 = mesh.corner_uvs[3 * prim + 1],
                   t2 = mesh.corner_uvs[3 * prim + 2];
        uv = {t0.x * w + t1.x * u + t2.x * v, t0.y * w + t1.y * u + t2.y * v};
    }
    const Texture& tex = *m_textures[uint32_t(d.alpha_tex.texture)];
    if (d.alpha_tex.channel == 3) return texture_alpha(tex, d.alpha_tex, uv);
    return clampf(texture_scalar(d.alpha_tex, texture_lookup(tex, d.alpha_tex, uv)), 0.f, 1.f);
}

}  // namespace restir
