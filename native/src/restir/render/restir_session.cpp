// ReSTIR DI render session (see restir_session.h for the pipeline and the deviations from RTXDI).
#include "restir/render/restir_session.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <stdexcept>

#include "restir/core/parallel.h"
#include "restir/core/rng.h"
#include "restir/core/sanitize.h"
#include "restir/render/surface.h"
#include "restir/restir/reuse.h"
#include "restir/scene/bsdf.h"
#include "restir/scene/light.h"

namespace restir {

namespace {

constexpr float k_naive_m = 2.f;            // RTXDI_NAIVE_SAMPLING_M_THRESHOLD
constexpr uint32_t k_block = 16;          // parallel work unit and boiling-filter super-group
constexpr uint32_t k_boil_group = 8;      // RTXDI_BOILING_FILTER_GROUP_SIZE

// Pass identifiers for the random streams (rtxdi.md §3.5).
enum Pass : uint64_t { kPassJitter = 0, kPassInitial = 1, kPassTile = 2, kPassTemporal = 3, kPassSpatial = 4,
                       kPassShade = 5, kPassBrdf = 6, kPassFused = 7 };
// BSDF candidates per pixel whose rays are traced as 8-ray packets before candidate streaming
// (more are traced one by one).
constexpr uint32_t k_packet_brdf = 2;

double ms_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

struct RestirSession::GPixel {
    Vec3 p, ng, ns, wo;
    uint32_t material = 0;
    uint32_t instance = 0;
    float depth = 0.f;      // view-axis depth
    float offset = 0.f;     // ray origin offset
    float roughness = 0.f;  // for the material similarity test
    float albedo_lum = 0.f;
    bool valid = false;     // a shadable surface
};

struct RestirSession::Counters {
    FrameStats s;
};

// Identity keys of lights and instances of one scene (rtxdi.md §4.5).
struct RestirSession::LightKeyMap {
    std::unordered_map<int64_t, uint32_t> analytic;  // light key -> index
    std::unordered_map<int64_t, uint32_t> instance;  // instance key -> index
};

RestirSession::RestirSession(uint32_t width, uint32_t height, const RestirParams& params)
    : m_width(width), m_height(height), m_params(params), m_filter(params.frame.filter_width, params.frame.filter_type) {
    if (width == 0 || height == 0) throw std::invalid_argument("image size must be at least 1x1");
    if (uint64_t(width) * height > (uint64_t(1) << 31)) throw std::invalid_argument("resolution too large");
    sanitize_params(m_params);
    const uint64_t n = uint64_t(width) * height;
    m_g.resize(n);
    m_g_prev.resize(n);
    m_emission.resize(n);
    m_albedo.resize(n);
    m_normal_pass.resize(n);
    m_alpha.assign(n, 1.f);
    m_depth.assign(n, k_background_depth);
    m_motion.resize(n);
    m_prev_depth.resize(n);
    m_res_a.resize(n);
    m_res_b.resize(n);
    m_res_prev.resize(n);
    m_res_next.resize(n);
    m_from_history.assign(n, 0);
    m_color.assign(n * 4, 0.f);
    m_accum.assign(n * 4, 0.0);
}

RestirSession::~RestirSession() = default;

void RestirSession::set_params(const RestirParams& params) {
    const float old_filter = m_params.frame.filter_width;
    const FilterType old_type = m_params.frame.filter_type;
    m_params = params;
    sanitize_params(m_params);
    if (m_params.frame.filter_width != old_filter || m_params.frame.filter_type != old_type)
        m_filter = FilterSampler(m_params.frame.filter_width, m_params.frame.filter_type);
    if (m_params.frame.mode == RenderMode::Reference) m_reference.reset();
}

void RestirSession::set_scene(std::shared_ptr<const Scene> scene) {
    if (!scene || !scene->committed()) throw std::invalid_argument("set_scene needs a committed Scene");
    if (!scene->has_camera()) throw std::invalid_argument("scene has no camera");
    m_scene = std::move(scene);
    m_reference.reset();
}

void RestirSession::reset_history() {
    m_history_valid = false;
    std::fill(m_res_prev.begin(), m_res_prev.end(), empty_reservoir());
}

void RestirSession::reset_accumulation() {
    std::fill(m_accum.begin(), m_accum.end(), 0.0);
    m_accum_count = 0;
}

// ---- Scene tables --------------------------------------------------------------------------------

void RestirSession::ensure_scene_tables() {
    const bool new_scene = m_tables_for != m_scene.get();
    if (!new_scene && m_tables_mode == m_params.presampling.local_light_sampling) return;
    const Scene& sc = *m_scene;
    std::vector<uint32_t> local;
    m_suns.clear();
    m_world_light = -1;
    const uint32_t nl = uint32_t(sc.lights().size());
    m_brdf_hittable.assign(nl, 0);
    std::vector<double> power;
    for (uint32_t i = 0; i < nl; ++i) {
        const LightDesc& l = sc.light(i);
        if (!l.enabled) continue;
        if (l.type == LightType::Sun) {
            m_suns.push_back(i);
            m_brdf_hittable[i] = l.sun_half_angle > 1e-6f;
        } else if (l.type == LightType::World) {
            m_world_light = i;
            m_brdf_hittable[i] = 1;
        } else {
            local.push_back(i);
            power.push_back(light_power(l, sc.scene_radius()));
            m_brdf_hittable[i] = (l.type == LightType::Triangle) || light_is_intersectable(l);
        }
    }
    const LocalLightSampling mode = m_params.presampling.local_light_sampling;
    // A new scene whose local lights have the same indices and powers (an animation that moves
    // the camera, geometry or lights without re-powering them) keeps the power table: building
    // the alias table is most of this function at millions of emitters.
    const bool same_table = m_local_pmf.size() == nl && m_tables_mode == mode && power == m_local_power &&
                            local == m_local_lights;
    if (!same_table) {
        m_local_lights = std::move(local);
        m_local_distribution = DiscreteDistribution(power);
        m_local_pmf.assign(nl, 0.f);
        for (uint32_t k = 0; k < m_local_lights.size(); ++k) {
            m_local_pmf[m_local_lights[k]] = (mode == LocalLightSampling::Uniform)
                                                 ? 1.f / float(m_local_lights.size())
                                                 : m_local_distribution.pmf(k);
        }
        m_local_power = std::move(power);
    }
    m_tables_mode = mode;
    if (!new_scene) return;
    // Identity keys for matching with the previous frame.
    m_prev_keys = std::move(m_keys);
    m_keys = std::make_unique<LightKeyMap>();
    for (uint32_t i = 0; i < nl; ++i) {
        const LightDesc& l = sc.light(i);
        if (l.type != LightType::Triangle && l.type != LightType::World) m_keys->analytic.emplace(l.key, i);
    }
    for (uint32_t i = 0; i < sc.instances().size(); ++i) m_keys->instance.emplace(sc.instances()[i].key, i);
    m_tables_for = m_scene.get();
}

int64_t RestirSession::translate_light(uint32_t index, bool prev_to_cur) const {
    const Scene* from = prev_to_cur ? m_prev_scene.get() : m_scene.get();
    const Scene* to = prev_to_cur ? m_scene.get() : m_prev_scene.get();
    if (!from || !to) return -1;
    if (from == to) return index < from->lights().size() ? int64_t(index) : -1;
    const LightKeyMap* to_keys = prev_to_cur ? m_keys.get() : m_prev_keys.get();
    if (!to_keys || index >= from->lights().size()) return -1;
    const LightDesc& l = from->light(index);
    if (l.type == LightType::World) {
        for (uint32_t i = 0; i < to->lights().size(); ++i)
            if (to->light(i).type == LightType::World) return i;
        return -1;
    }
    if (l.type == LightType::Triangle) {
        const int64_t key = from->instances()[l.instance].key;
        const auto it = to_keys->instance.find(key);
        if (it == to_keys->instance.end()) return -1;
        const Instance& inst = to->instances()[it->second];
        if (l.prim >= inst.prim_light.size()) return -1;
        return inst.prim_light[l.prim];
    }
    const auto it = to_keys->analytic.find(l.key);
    return it == to_keys->analytic.end() ? -1 : int64_t(it->second);
}

// Lights that changed between the previous and the current scene (new, moved, re-powered).
void RestirSession::update_light_changes() {
    const Scene* prev = m_prev_scene.get();
    const Scene* cur = m_scene.get();
    if (prev == cur) {  // same scene object: nothing changed
        m_changed_lights.clear();
        m_light_changed.clear();
        m_changes_for[0] = m_changes_for[1] = nullptr;
        return;
    }
    if (m_changes_for[0] == prev && m_changes_for[1] == cur) return;
    m_changes_for[0] = prev;
    m_changes_for[1] = cur;
    m_changed_lights.clear();
    const uint32_t nl = uint32_t(cur->lights().size());
    // prev_index[i]: the light's index last frame, -1 if new. Emissive triangles are matched per
    // instance (one key lookup per instance, not per triangle: millions of emitters).
    std::vector<int64_t> prev_index(nl, -1);
    for (uint32_t i = 0; i < nl; ++i)
        if (cur->light(i).type != LightType::Triangle) prev_index[i] = translate_light(i, false);
    if (m_prev_keys) {
        for (const Instance& inst : cur->instances()) {
            if (inst.prim_light.empty()) continue;
            const auto it = m_prev_keys->instance.find(inst.key);
            if (it == m_prev_keys->instance.end()) continue;
            const Instance& pinst = prev->instances()[it->second];
            const size_t np = std::min(inst.prim_light.size(), pinst.prim_light.size());
            for (size_t k = 0; k < np; ++k)
                if (inst.prim_light[k] >= 0) prev_index[uint32_t(inst.prim_light[k])] = pinst.prim_light[k];
        }
    }
    m_light_changed.assign(nl, 0);
    const uint64_t np = prev->lights().size();
    constexpr uint32_t chunk = 1u << 16;
    parallel_for((uint64_t(nl) + chunk - 1) / chunk, resolve_thread_count(m_params.frame.threads), [&](uint64_t c, unsigned) {
        for (uint32_t i = uint32_t(c * chunk); i < std::min(nl, uint32_t(c * chunk + chunk)); ++i) {
            if (!cur->light(i).enabled) continue;
            const int64_t j = prev_index[i];
            if (j < 0 || uint64_t(j) >= np) {
                prev_index[i] = -1;
                m_light_changed[i] = 1;
            } else if (!same_emitter(cur->light(i), prev->light(uint32_t(j)))) {
                m_light_changed[i] = 1;
            }
        }
    });
    for (uint32_t i = 0; i < nl; ++i)
        if (m_light_changed[i]) m_changed_lights.emplace_back(i, prev_index[i]);
}

// ---- Light tiles (rtxdi.md §2.4) -----------------------------------------------------------------

void RestirSession::presample_tiles(Counters& c) {
    const PresamplingParams& pp = m_params.presampling;
    if (pp.local_light_sampling != LocalLightSampling::PowerTiles || m_local_lights.empty()) {
        m_tile_light.clear();
        m_tile_inv_pmf.clear();
        m_tile_copy.clear();
        return;
    }
    const uint32_t count = pp.tile_count, size = pp.tile_size;
    m_tile_light.resize(size_t(count) * size);
    m_tile_inv_pmf.resize(size_t(count) * size);
    m_tile_copy.resize(size_t(count) * size);
    const Scene& sc = *m_scene;
    parallel_for(count, resolve_thread_count(m_params.frame.threads), [&](uint64_t tile, unsigned) {
        Rng rng(m_params.frame.seed, tile, m_frame, 0x7f000000ull);
        for (uint32_t s = 0; s < size; ++s) {
            float pmf = 0.f;
            const float u = rng.uniform();
            const float v = rng.uniform();
            const uint32_t k = m_local_distribution.sample(u, v, &pmf);
            const size_t slot = size_t(tile) * size + s;
            m_tile_light[slot] = m_local_lights[k];
            m_tile_inv_pmf[slot] = pmf > 0.f ? 1.f / pmf : 0.f;
            m_tile_copy[slot] = sc.light(m_local_lights[k]);
        }
    });
    (void)c;
}

// ---- Target function ------------------------------------------------------------------------------

namespace {

struct Target {
    float p_hat = 0.f;   // luminance of g
    float pdf_brdf = 0.f;  // BSDF sampling density of the sample's direction (for MIS)
    Vec3 g;              // f * Le * cos / pdf_sa: the integrand in the light's uv domain
    LightSample ls;
};

// BSDF of a G-buffer surface (its material, or the default one for an out-of-range id).
template <class GBufferPixel>
Bsdf gpixel_bsdf(const Scene& sc, const GBufferPixel& g) {
    const Material& m = g.material < sc.materials().size() ? sc.materials()[g.material] : default_material();
    return Bsdf(m, g.wo, g.ns, g.ng);
}

// RTXDI's target: luminance of the unshadowed contribution, in the light's own sample space.
bool eval_target(const LightDesc& l, const Bsdf& bsdf, const LightSampleContext& ctx, Vec2 uv, Target& t) {
    t.p_hat = 0.f;
    if (!sample_light(l, ctx, uv, t.ls)) return false;
    const BsdfEval e = bsdf.eval(t.ls.wi);
    t.pdf_brdf = e.pdf_sa;
    const Vec3 c = t.ls.radiance * (e.diffuse * l.diffuse_factor + e.specular * l.specular_factor);
    t.g = c * (1.f / t.ls.pdf_sa);
    if (!is_finite(t.g)) return false;
    t.p_hat = std::max(0.f, luminance(t.g));
    return t.p_hat > 0.f;
}

}  // namespace

// ---- Passes -------------------------------------------------------------------------------------

void RestirSession::pass_gbuffer(Counters* counters) {
    const Scene& sc = *m_scene;
    const Camera& cam = sc.camera();
    const bool jitter = m_params.frame.pixel_jitter;
    const uint32_t bx = (m_width + k_block - 1) / k_block, by = (m_height + k_block - 1) / k_block;
    std::vector<int64_t> prev_inst(sc.instances().size(), -1);
    if (m_prev_scene && m_prev_scene.get() != m_scene.get() && m_prev_keys) {
        for (uint32_t i = 0; i < sc.instances().size(); ++i) {
            const auto it = m_prev_keys->instance.find(sc.instances()[i].key);
            if (it != m_prev_keys->instance.end()) prev_inst[i] = it->second;
        }
    } else if (m_prev_scene) {
        for (uint32_t i = 0; i < sc.instances().size(); ++i) prev_inst[i] = i;
    }
    const Scene* prev_scene = m_prev_scene ? m_prev_scene.get() : m_scene.get();
    const Camera& prev_cam = prev_scene->camera();
    std::vector<uint32_t> infinite;
    for (uint32_t i = 0; i < sc.lights().size(); ++i)
        if (light_is_infinite(sc.light(i)) && sc.light(i).visible_camera) infinite.push_back(i);

    parallel_for(uint64_t(bx) * by, resolve_thread_count(m_params.frame.threads), [&](uint64_t item, unsigned wk) {
        if (m_cancel.load(std::memory_order_relaxed)) return;
        FrameStats& st = counters[wk].s;
        const uint32_t x0 = uint32_t(item % bx) * k_block, y0 = uint32_t(item / bx) * k_block;
        const uint32_t xe = std::min(x0 + k_block, m_width);
        for (uint32_t y = y0; y < std::min(y0 + k_block, m_height); ++y) {
          // Primary rays of 8 neighbouring pixels go to Embree as one coherent packet.
          for (uint32_t xg = x0; xg < xe; xg += 8) {
            const uint32_t ng = std::min(8u, xe - xg);
            CameraRay crs[8];
            Ray rays[8];
            Hit hits[8];
            bool hit_ok[8];
            for (uint32_t k = 0; k < ng; ++k) {
                const uint32_t x = xg + k;
                Vec2 j{0.f, 0.f};
                if (jitter) {
                    Rng rng(m_params.frame.seed, uint64_t(y) * m_width + x, m_frame, kPassJitter);
                    j = m_filter.sample(rng.uniform2());
                }
                crs[k] = generate_camera_ray(cam, x + 0.5f + j.x, y + 0.5f + j.y, m_width, m_height);
                rays[k] = crs[k].ray;
            }
            sc.accel().intersect8(rays, ng, hits, hit_ok);
            for (uint32_t k = 0; k < ng; ++k) {
                const uint32_t x = xg + k;
                const uint64_t pix = uint64_t(y) * m_width + x;
                const CameraRay& cr = crs[k];
                GPixel g;
                Vec3 emission(0.f), albedo(0.f), normal(0.f);
                float alpha = 1.f, depth = k_background_depth;
                Vec2 motion{x + 0.5f, y + 0.5f};
                float prev_depth = 0.f;
                ++st.camera_rays;
                const Hit& hit = hits[k];
                const bool hit_geo = hit_ok[k];
                // Light shapes in front are transparent: they add emission, the ray goes on.
                Ray lr = cr.ray;
                if (hit_geo) lr.tfar = hit.t;
                int shapes[8];
                float ts[8];
                const uint32_t nsh = sc.accel().intersect_lights_all(lr, 8, shapes, ts);
                for (uint32_t k = 0; k < nsh; ++k) {
                    const LightDesc& l = sc.light(uint32_t(shapes[k]));
                    if (l.visible_camera) emission += light_eval(l, cr.ray.org, cr.ray.dir, ts[k]);
                }
                if (!hit_geo) {
                    if (m_params.frame.film_transparent) {
                        alpha = 0.f;
                    } else {
                        for (uint32_t il : infinite) emission += light_eval(sc.light(il), cr.ray.org, cr.ray.dir, k_infinity);
                    }
                } else {
                    const SurfacePoint sp = make_surface_point(sc, cr.ray, hit);
                    const Material& mat = surface_material(sc, sp);
                    emission += mat.desc.emission;
                    depth = -m_camera_from_world.point(sp.p).z;
                    normal = sp.ns;
                    const Bsdf bsdf(mat, -cr.ray.dir, sp.ns, sp.ng);
                    albedo = bsdf.albedo();
                    g.p = sp.p;
                    g.ng = sp.ng;
                    g.ns = sp.ns;
                    g.wo = -cr.ray.dir;
                    g.material = sp.material;
                    g.instance = hit.instance;
                    g.depth = depth;
                    g.offset = sp.offset;
                    g.roughness = mat.desc.roughness;
                    g.albedo_lum = luminance(mat.desc.base_color);
                    g.valid = !bsdf.is_black();
                    // Motion: where this surface point was in the previous frame.
                    Vec3 p_prev = sp.p;
                    const int64_t pi = prev_inst[hit.instance];
                    if (pi >= 0 && uint64_t(pi) < prev_scene->instances().size()) {
                        const Vec3 p_obj = sc.instances()[hit.instance].object_from_world.point(sp.p);
                        p_prev = prev_scene->instances()[pi].world_from_object.point(p_obj);
                    }
                    float fx, fy, pd;
                    if (project_to_film(prev_cam, m_prev_camera_from_world, p_prev, m_width, m_height, fx, fy, pd)) {
                        motion = {fx, fy};
                        prev_depth = pd;
                    } else {
                        motion = {-1e9f, -1e9f};
                    }
                }
                m_g[pix] = g;
                m_emission[pix] = emission;
                m_albedo[pix] = albedo;
                m_normal_pass[pix] = normal;
                m_alpha[pix] = alpha;
                m_depth[pix] = depth;
                m_motion[pix] = motion;
                m_prev_depth[pix] = prev_depth;
            }
          }
        }
    });
}

void RestirSession::pass_initial(Counters* counters) {
    const Scene& sc = *m_scene;
    const InitialSamplingParams& ip = m_params.initial;
    const PresamplingParams& pp = m_params.presampling;
    const RenderMode mode = m_params.frame.mode;
    const bool brdf_only = mode == RenderMode::BrdfOnly;
    const uint32_t n_local = (brdf_only || m_local_lights.empty()) ? 0 : ip.num_local_light_samples;
    const uint32_t n_sun = (brdf_only || m_suns.empty()) ? 0 : ip.num_infinite_light_samples;
    const uint32_t n_env = (brdf_only || m_world_light < 0) ? 0 : ip.num_environment_samples;
    const uint32_t n_brdf = brdf_only ? std::max(1u, ip.num_brdf_samples) : ip.num_brdf_samples;
    const bool tiles = !m_tile_light.empty();
    const uint32_t block = pp.tile_block_size;
    const uint32_t blocks_x = (m_width + block - 1) / block;
    const uint32_t bx = (m_width + k_block - 1) / k_block, by = (m_height + k_block - 1) / k_block;
    const float cutoff = ip.brdf_cutoff;

    // Source density of the BSDF technique for light `li` reached in direction wi at distance d,
    // in the light's uv measure (p_brdf / pdf_sa); 0 where the BSDF ray could not have reached it.
    auto brdf_uv_pdf = [&](uint32_t li, float p_brdf, float pdf_sa, float d) -> float {
        if (n_brdf == 0 || !m_brdf_hittable[li] || !(pdf_sa > 0.f)) return 0.f;
        if (cutoff > 0.f && d < 1e37f && d > std::sqrt((1.f / cutoff - 1.f) * p_brdf)) return 0.f;
        return p_brdf / pdf_sa;
    };

    parallel_for(uint64_t(bx) * by, resolve_thread_count(m_params.frame.threads), [&](uint64_t item, unsigned wk) {
        if (m_cancel.load(std::memory_order_relaxed)) return;
        FrameStats& st = counters[wk].s;
        const uint32_t x0 = uint32_t(item % bx) * k_block, y0 = uint32_t(item / bx) * k_block;
        // Initial-visibility rays of the block are collected and traced as 8-ray packets.
        Ray vis_rays[k_block * k_block];
        uint64_t vis_pix[k_block * k_block];
        uint32_t n_vis = 0;
        // BSDF candidates: directions drawn from their own random stream and their rays traced for
        // the whole block as 8-ray packets first; the per-pixel loop below then streams them.
        struct BrdfPre {
            BsdfSample bs;
            Ray ray;
            Hit hit;
            float u_sel = 0.f;
            bool sampled = false;
            bool hit_ok = false;
        };
        BrdfPre pre[k_block * k_block][k_packet_brdf];
        Rng brdf_rng[k_block * k_block];
        {
            Ray prays[k_block * k_block * k_packet_brdf];
            BrdfPre* pdst[k_block * k_block * k_packet_brdf];
            uint32_t np = 0;
            const uint32_t npk = std::min(n_brdf, k_packet_brdf);
            for (uint32_t y = y0; y < std::min(y0 + k_block, m_height); ++y) {
                for (uint32_t x = x0; x < std::min(x0 + k_block, m_width); ++x) {
                    const uint64_t pix = uint64_t(y) * m_width + x;
                    const uint32_t lp = (y - y0) * k_block + (x - x0);
                    brdf_rng[lp] = Rng(m_params.frame.seed, pix, m_frame, kPassBrdf);
                    if (n_brdf == 0 || !checkerboard_active(m_params.frame.checkerboard, uint32_t(m_frame), int(x), int(y)))
                        continue;
                    const GPixel& g = m_g[pix];
                    if (!g.valid) continue;
                    const Bsdf bsdf = gpixel_bsdf(sc, g);
                    Rng& br = brdf_rng[lp];
                    for (uint32_t i = 0; i < npk; ++i) {
                        BrdfPre& e = pre[lp][i];
                        const Vec3 u3{br.uniform(), br.uniform(), br.uniform()};  // braces: left-to-right order
                        e.u_sel = br.uniform();
                        e.sampled = bsdf.sample(u3, e.bs);
                        e.hit_ok = false;
                        if (!e.sampled) continue;
                        SurfacePoint sp;
                        sp.p = g.p; sp.ng = g.ng; sp.ns = g.ns; sp.offset = g.offset;
                        e.ray = spawn_ray(sp, e.bs.wi);
                        prays[np] = e.ray;
                        pdst[np++] = &e;
                    }
                }
            }
            for (uint32_t k = 0; k < np; k += 8) {
                const uint32_t c = std::min(8u, np - k);
                Hit hits[8];
                bool ok[8];
                sc.accel().intersect8(prays + k, c, hits, ok);
                for (uint32_t i = 0; i < c; ++i) {
                    pdst[k + i]->hit = hits[i];
                    pdst[k + i]->hit_ok = ok[i];
                }
            }
            st.brdf_rays += np;
        }
        for (uint32_t y = y0; y < std::min(y0 + k_block, m_height); ++y) {
            for (uint32_t x = x0; x < std::min(x0 + k_block, m_width); ++x) {
                const uint64_t pix = uint64_t(y) * m_width + x;
                Reservoir out = empty_reservoir();
                if (!checkerboard_active(m_params.frame.checkerboard, uint32_t(m_frame), int(x), int(y))) {
                    // The inactive field has no samples this frame (its history lives in
                    // m_res_prev); never leave an older frame's light index here.
                    m_res_a[pix] = out;
                    continue;
                }
                const GPixel& g = m_g[pix];
                if (!g.valid) {
                    m_res_a[pix] = out;
                    continue;
                }
                const Bsdf bsdf = gpixel_bsdf(sc, g);
                const LightSampleContext ctx{g.p, bsdf.normal()};
                Rng rng(m_params.frame.seed, pix, m_frame, kPassInitial);
                ReservoirBuilder b;
                Target t;
                // Local lights: from this block's tile, from the full list, or uniformly.
                if (n_local > 0) {
                    uint32_t tile = 0;
                    if (tiles) {
                        const uint64_t blk = uint64_t(y / block) * blocks_x + (x / block);
                        Rng trng(m_params.frame.seed, blk, m_frame, kPassTile);
                        tile = std::min(uint32_t(trng.uniform() * pp.tile_count), pp.tile_count - 1);
                    }
                    for (uint32_t i = 0; i < n_local; ++i) {
                        const float us = (rng.uniform() + float(i)) / float(n_local);  // stratified
                        uint32_t li;
                        const LightDesc* l;
                        float pmf = 0.f;
                        if (tiles) {
                            // Everything the candidate needs is in the tile: light copy and 1/pmf.
                            const size_t slot = size_t(tile) * pp.tile_size +
                                                std::min(uint32_t(us * pp.tile_size), pp.tile_size - 1);
                            li = m_tile_light[slot];
                            l = &m_tile_copy[slot];
                            pmf = m_tile_inv_pmf[slot] > 0.f ? 1.f / m_tile_inv_pmf[slot] : 0.f;
                        } else if (pp.local_light_sampling == LocalLightSampling::Uniform) {
                            li = m_local_lights[std::min(uint32_t(us * m_local_lights.size()), uint32_t(m_local_lights.size() - 1))];
                            l = &sc.light(li);
                            pmf = m_local_pmf[li];
                        } else {
                            const float v = rng.uniform();
                            li = m_local_lights[m_local_distribution.sample(us, v, &pmf)];
                            l = &sc.light(li);
                        }
                        const Vec2 uv = rng.uniform2();
                        ++st.light_candidates;
                        if (!eval_target(*l, bsdf, ctx, uv, t)) { b.r.m += 1.f; continue; }
                        const float p_brdf = t.ls.delta ? 0.f : t.pdf_brdf;
                        const double denom = double(n_local) * pmf +
                                             double(n_brdf) * brdf_uv_pdf(li, p_brdf, t.ls.pdf_sa, t.ls.dist);
                        b.stream(li, uv, t.p_hat, denom > 0.0 ? t.p_hat / denom : 0.0, rng.uniform());
                    }
                }
                for (uint32_t i = 0; i < n_sun; ++i) {
                    const uint32_t li = m_suns[std::min(uint32_t(rng.uniform() * m_suns.size()), uint32_t(m_suns.size() - 1))];
                    const Vec2 uv = rng.uniform2();
                    ++st.light_candidates;
                    if (!eval_target(sc.light(li), bsdf, ctx, uv, t)) { b.r.m += 1.f; continue; }
                    const float p_brdf = t.ls.delta ? 0.f : t.pdf_brdf;
                    const double denom = double(n_sun) / double(m_suns.size()) +
                                         double(n_brdf) * brdf_uv_pdf(li, p_brdf, t.ls.pdf_sa, k_infinity);
                    b.stream(li, uv, t.p_hat, t.p_hat / denom, rng.uniform());
                }
                for (uint32_t i = 0; i < n_env; ++i) {
                    const uint32_t li = uint32_t(m_world_light);
                    const Vec2 uv = rng.uniform2();
                    ++st.light_candidates;
                    if (!eval_target(sc.light(li), bsdf, ctx, uv, t)) { b.r.m += 1.f; continue; }
                    const float p_brdf = t.pdf_brdf;
                    const double denom = double(n_env) + double(n_brdf) * brdf_uv_pdf(li, p_brdf, t.ls.pdf_sa, k_infinity);
                    b.stream(li, uv, t.p_hat, t.p_hat / denom, rng.uniform());
                }
                // BSDF candidates: a ray; whatever light it reaches becomes a candidate in that
                // light's uv domain (several infinite lights can share one direction).
                const uint32_t lp = (y - y0) * k_block + (x - x0);
                for (uint32_t i = 0; i < n_brdf; ++i) {
                    BsdfSample bs;
                    Ray br;
                    Hit bh;
                    bool bhit = false;
                    float u_sel = 0.f;
                    if (i < k_packet_brdf) {
                        const BrdfPre& e = pre[lp][i];  // traced above as part of a packet
                        if (!e.sampled) { b.r.m += 1.f; continue; }
                        bs = e.bs;
                        br = e.ray;
                        bh = e.hit;
                        bhit = e.hit_ok;
                        u_sel = e.u_sel;
                    } else {
                        Rng& brng = brdf_rng[lp];
                        const Vec3 u3{brng.uniform(), brng.uniform(), brng.uniform()};  // left-to-right
                        u_sel = brng.uniform();
                        if (!bsdf.sample(u3, bs)) { b.r.m += 1.f; continue; }
                        SurfacePoint sp;
                        sp.p = g.p; sp.ng = g.ng; sp.ns = g.ns; sp.offset = g.offset;
                        br = spawn_ray(sp, bs.wi);
                        ++st.brdf_rays;
                        bhit = sc.accel().intersect(br, bh);
                    }
                    Ray lr = br;
                    if (bhit) lr.tfar = bh.t;
                    uint32_t cand[8];
                    Vec2 cand_uv[8];
                    uint32_t nc = 0;
                    Vec2 uv;
                    // Every light the ray reaches is a candidate: the light shapes it passes
                    // (transparent, as in Cycles), then the emissive triangle or the sky behind.
                    int shapes[4];
                    float ts[4];
                    const uint32_t nsh = sc.accel().intersect_lights_all(lr, 4, shapes, ts);
                    for (uint32_t k = 0; k < nsh; ++k) {
                        if (light_invert(sc.light(uint32_t(shapes[k])), ctx, bs.wi, br.org + bs.wi * ts[k], {0, 0}, uv)) {
                            cand[nc] = uint32_t(shapes[k]); cand_uv[nc++] = uv;
                        }
                    }
                    if (bhit) {
                        const Instance& inst = sc.instances()[bh.instance];
                        if (!inst.prim_light.empty() && inst.prim_light[bh.prim] >= 0) {
                            const uint32_t li = uint32_t(inst.prim_light[bh.prim]);
                            if (light_invert(sc.light(li), ctx, bs.wi, br.org + bs.wi * bh.t, {bh.u, bh.v}, uv)) {
                                cand[nc] = li; cand_uv[nc++] = uv;
                            }
                        }
                    } else {
                        if (m_world_light >= 0 &&
                            light_invert(sc.light(uint32_t(m_world_light)), ctx, bs.wi, Vec3(0.f), {0, 0}, uv)) {
                            cand[nc] = uint32_t(m_world_light); cand_uv[nc++] = uv;
                        }
                        for (uint32_t si : m_suns) {
                            if (nc >= 8) break;
                            if (m_brdf_hittable[si] && light_invert(sc.light(si), ctx, bs.wi, Vec3(0.f), {0, 0}, uv)) {
                                cand[nc] = si; cand_uv[nc++] = uv;
                            }
                        }
                    }
                    if (nc == 0) { b.r.m += 1.f; continue; }
                    for (uint32_t k = 0; k < nc; ++k) {
                        const uint32_t li = cand[k];
                        const LightDesc& l = sc.light(li);
                        if (!eval_target(l, bsdf, ctx, cand_uv[k], t)) { if (k == 0) b.r.m += 1.f; continue; }
                        const float p_brdf = t.pdf_brdf;
                        const float p_brdf_uv = brdf_uv_pdf(li, p_brdf, t.ls.pdf_sa, t.ls.dist);
                        // Beyond the cutoff distance the BSDF technique has density 0 in every MIS
                        // weight above, so it must not produce the sample either (the SDK's tMax).
                        if (!(p_brdf_uv > 0.f)) { if (k == 0) b.r.m += 1.f; continue; }
                        double denom = double(n_brdf) * p_brdf_uv;
                        if (l.type == LightType::Sun) denom += double(n_sun) / double(m_suns.size());
                        else if (l.type == LightType::World) denom += double(n_env);
                        else denom += double(n_local) * m_local_pmf[li];
                        // One ray, one M: extra infinite-light candidates from the same ray do not add M.
                        const float m_before = b.r.m;
                        b.stream(li, cand_uv[k], t.p_hat, denom > 0.0 ? t.p_hat / denom : 0.0,
                                 k == 0 ? u_sel : rng.uniform());
                        if (k > 0) b.r.m = m_before;
                    }
                }
                // Weights above are MIS-normalised: W = weight_sum / p_hat(y). One pixel-frame = M 1.
                out = b.finalize(1.0, 1.0);
                out.m = 1.f;
                out.age = 0;
                out.visible = 1;
                out.dist_x = out.dist_y = 0;
                if (out.valid() && ip.enable_initial_visibility && mode != RenderMode::BrdfOnly) {
                    if (eval_target(sc.light(out.light), bsdf, ctx, out.uv, t) && sc.light(out.light).cast_shadow) {
                        SurfacePoint sp;
                        sp.p = g.p; sp.ng = g.ng; sp.ns = g.ns; sp.offset = g.offset;
                        vis_rays[n_vis] = spawn_shadow_ray(sp, t.ls.wi, t.ls.dist);
                        vis_pix[n_vis++] = pix;
                    }
                }
                m_res_a[pix] = sanitized(out);
            }
        }
        for (uint32_t k = 0; k < n_vis; k += 8) {
            bool occ[8];
            const uint32_t c = std::min(8u, n_vis - k);
            sc.accel().occluded8(vis_rays + k, c, occ);
            for (uint32_t i = 0; i < c; ++i) {
                if (!occ[i]) continue;
                Reservoir& r = m_res_a[vis_pix[k + i]];
                r.light = k_invalid_light;  // RTXDI: drop the sample, keep M = 1
                r.ucw = 0.f;
                r.target_pdf = 0.f;
            }
        }
        st.initial_visibility_rays += n_vis;
    });
}

namespace {

bool similar(const Vec3& n_a, float depth_a, const Vec3& n_b, float depth_b, float normal_th, float depth_th) {
    if (dot(n_a, n_b) < normal_th) return false;
    if (depth_th > 0.f && std::fabs(depth_a - depth_b) > depth_th * std::max(depth_a, depth_b)) return false;
    return true;
}

}  // namespace

void RestirSession::pass_temporal(Counters* counters) {
    const Scene& sc = *m_scene;
    const Scene& psc = *m_prev_scene;
    const TemporalResamplingParams& tp = m_params.temporal;
    const uint32_t bx = (m_width + k_block - 1) / k_block, by = (m_height + k_block - 1) / k_block;
    const uint32_t frame_random = hash_u32(uint32_t(m_frame) ^ (m_params.frame.seed * 0x9e3779b9u));
    parallel_for(uint64_t(bx) * by, resolve_thread_count(m_params.frame.threads), [&](uint64_t item, unsigned wk) {
        if (m_cancel.load(std::memory_order_relaxed)) return;
        FrameStats& st = counters[wk].s;
        const uint32_t x0 = uint32_t(item % bx) * k_block, y0 = uint32_t(item / bx) * k_block;
        const uint32_t x1 = std::min(x0 + k_block, m_width), y1 = std::min(y0 + k_block, m_height);
        const double block_z = block_initial_z(x0, y0, x1, y1);
        for (uint32_t y = y0; y < y1; ++y) {
            for (uint32_t x = x0; x < x1; ++x) {
                const uint64_t pix = uint64_t(y) * m_width + x;
                m_from_history[pix] = 0;
                if (!checkerboard_active(m_params.frame.checkerboard, uint32_t(m_frame), int(x), int(y))) continue;
                const GPixel& g = m_g[pix];
                if (!g.valid) continue;
                const Reservoir cur = m_res_a[pix];
                Rng rng(m_params.frame.seed, pix, m_frame, kPassTemporal);
                int qx = 0, qy = 0;
                if (!find_history(x, y, g, rng, frame_random, qx, qy)) {
                    ++st.disoccluded;
                    continue;
                }
                const uint64_t q = uint64_t(qy) * m_width + qx;
                int64_t prev_light_before = -1;
                const float history_limit = std::min(k_max_m, float(tp.max_history_length) * std::max(cur.m, 1.f));
                Reservoir prev = load_history(q, int(x), int(y), history_limit, st, prev_light_before);
                const GPixel& pg = m_g_prev[q];
                const Bsdf bsdf = gpixel_bsdf(sc, g);
                const LightSampleContext ctx{g.p, bsdf.normal()};
                const Bsdf pbsdf = gpixel_bsdf(psc, pg);
                const LightSampleContext pctx{pg.p, pbsdf.normal()};
                prev.m = history_confidence(prev.m, cur.m, history_keep(bsdf, ctx, pbsdf, pctx, block_z), st);
                ++st.temporal_reused;
                m_from_history[pix] = 1;

                Target t;
                float prev_here = 0.f;  // p-hat of the previous sample at the current surface
                if (prev.light != k_invalid_light && eval_target(sc.light(prev.light), bsdf, ctx, prev.uv, t))
                    prev_here = t.p_hat;
                ReservoirBuilder b;
                Reservoir out;
                if (tp.bias_correction == BiasCorrection::Off) {
                    b.combine(cur, cur.target_pdf, 0.5f);
                    b.combine(prev, prev_here, rng.uniform());
                    out = b.finalize(1.0, std::max(b.r.m, 1e-6f));
                } else {
                    // Generalized balance heuristic per candidate (two domains): the target of a
                    // sample in the previous domain is evaluated on the previous surface with the
                    // previous frame's light data (rtxdi.md §4.4), times its visibility for Ray
                    // traced. RTXDI applies the MIS weight only to the selected sample
                    // (pi / piSum); that is unbiased too, but where the previous domain cannot
                    // produce the current sample (shadowed there, common with permutation
                    // sampling) it picks it with probability ~1/(1+M) and weights it ~(1+M):
                    // variance that grows with the history. Weighting every candidate costs one
                    // more target evaluation (and ray) and keeps the noise falling with M.
                    auto prev_domain_target = [&](int64_t prev_light, Vec2 uv) -> float {
                        if (prev_light < 0) return 0.f;
                        const LightDesc& pl = psc.light(uint32_t(prev_light));
                        Target pt;
                        if (!eval_target(pl, pbsdf, pctx, uv, pt)) return 0.f;
                        if (tp.bias_correction == BiasCorrection::RayTraced && pl.cast_shadow) {
                            SurfacePoint sp;
                            sp.p = pg.p; sp.ng = pg.ng; sp.ns = pg.ns; sp.offset = pg.offset;
                            ++st.temporal_bias_rays;
                            if (sc.accel().occluded(spawn_shadow_ray(sp, pt.ls.wi, pt.ls.dist))) return 0.f;
                        }
                        return pt.p_hat;
                    };
                    const double mc = cur.m, mp = prev.m;
                    // Current sample: m_c = M_c p_c / (M_c p_c + M_p p_p).
                    double mis_c = 0.0;
                    if (cur.light != k_invalid_light) {
                        const double pc = cur.target_pdf;
                        const double pp = prev_domain_target(translate_light(cur.light, false), cur.uv);
                        mis_c = (mc * pc + mp * pp) > 0.0 ? mc * pc / (mc * pc + mp * pp) : 0.0;
                    }
                    // Previous sample: m_p = M_p p_p / (M_c p_c + M_p p_p), p_c = its target here.
                    double mis_p = 0.0;
                    if (prev.light != k_invalid_light && prev_here > 0.f) {
                        const double pp = prev_domain_target(prev_light_before, prev.uv);
                        const double pc = prev_here;
                        mis_p = (mc * pc + mp * pp) > 0.0 ? mp * pp / (mc * pc + mp * pp) : 0.0;
                    }
                    b.combine_mis(cur, cur.target_pdf, mis_c, 0.5f);
                    b.combine_mis(prev, prev_here, mis_p, rng.uniform());
                    out = b.finalize(1.0, 1.0);
                }
                m_res_a[pix] = sanitized(out);
            }
        }
        boil_block(m_res_a, x0, y0, x1, y1, st);
    });
}

// ---- Shared by the temporal and the fused pass -----------------------------------------------------

// Reprojection and search for a previous pixel like this one (RTXDI: 9 tries, radius 4; the
// first try through the motion vector, permuted if enabled). qx, qy: the hit, or the clamped
// reprojected position when none is found.
bool RestirSession::find_history(uint32_t x, uint32_t y, const GPixel& g, Rng& rng, uint32_t frame_random, int& qx,
                                 int& qy) const {
    const TemporalResamplingParams& tp = m_params.temporal;
    const uint64_t pix = uint64_t(y) * m_width + x;
    const int search_radius = m_params.frame.checkerboard != CheckerboardMode::Off ? 8 : 4;
    const Vec2 mv = m_motion[pix];
    const int bx0 = int(std::floor(mv.x)), by0 = int(std::floor(mv.y));
    qx = std::clamp(bx0, 0, int(m_width) - 1);
    qy = std::clamp(by0, 0, int(m_height) - 1);
    for (int tr = 0; tr < 9; ++tr) {
        int cx = bx0, cy = by0;
        if (tr == 0) {
            if (tp.enable_permutation_sampling) apply_permutation(cx, cy, frame_random);
        } else {
            cx += int((rng.uniform() - 0.5f) * float(search_radius));
            cy += int((rng.uniform() - 0.5f) * float(search_radius));
        }
        if (cx < 0 || cy < 0 || cx >= int(m_width) || cy >= int(m_height)) continue;
        const GPixel& pg = m_g_prev[uint64_t(cy) * m_width + cx];
        if (!pg.valid) continue;
        if (!similar(g.ns, m_prev_depth[pix], pg.ns, pg.depth, tp.normal_threshold, tp.depth_threshold)) continue;
        qx = cx;
        qy = cy;
        return true;
    }
    return false;
}

// The previous frame's reservoir of pixel q as a candidate for pixel (x, y): light index
// translated to this frame (dropped, M kept, if the light is gone), M capped, one frame older.
Reservoir RestirSession::load_history(uint64_t q, int x, int y, float history_limit, FrameStats& st,
                                      int64_t& prev_light_before) const {
    Reservoir prev = m_res_prev[q];
    prev_light_before = prev.light == k_invalid_light ? -1 : int64_t(prev.light);
    if (prev.light != k_invalid_light) {
        const int64_t t = translate_light(prev.light, true);
        if (t < 0) {
            ++st.reservoirs_invalidated;
            prev.light = k_invalid_light;
            prev.ucw = 0.f;
        } else {
            prev.light = uint32_t(t);
            // Its stored visibility was traced to where the light was: not reusable.
            if (prev.light < m_light_changed.size() && m_light_changed[prev.light]) prev.age = 255;
        }
    }
    prev.m = std::min(prev.m, history_limit);
    prev.age = uint8_t(std::min(255, int(prev.age) + 1));
    const int qx = int(q % m_width), qy = int(q / m_width);
    prev.dist_x = int8_t(std::clamp(int(prev.dist_x) + (qx - x), -127, 127));
    prev.dist_y = int8_t(std::clamp(int(prev.dist_y) + (qy - y), -127, 127));
    return prev;
}

    // History confidence under changing lights (deviation from RTXDI, which reuses the history
    // at full confidence). A pixel's history was drawn for the lights' earlier placements. When
    // a light moves every frame, the generalized balance heuristic below, which models the
    // previous domain by last frame's target, credits the history with samples of the moved
    // light that it does not have; the resulting uneven weights carry the reservoir's whole
    // estimate at random scales and the variance compounds through the history: the error of
    // a moving-light animation grew frame after frame, above that of no temporal reuse
    // (measured: tests/restir/test_moving_lights.py, tests/addon/test_animation.py). So near
    // changed lights the history's M is scaled by g = (1 - min(1, k D / Z))^2, but not below
    // changed_light_history_length x M_current (a short history still pays where the other
    // lights need it: dropping it entirely cost 30-60 % more error in the many-light benchmark,
    // docs/settings.md). D = sum over changed lights of |target now - target last frame| at the
    // light centre (current vs. previous surface), Z = mean unshadowed target integral of this
    // frame's initial reservoirs over the pixel's 16x16 block, k = light_change_sensitivity
    // (0 = RTXDI). The factor is one for the whole reservoir, so the MIS weights stay a
    // partition of unity (unbiased); D is deterministic and Z averages 256 pixels, so it hardly
    // depends on the samples it weights. Unchanged scenes are untouched. At most 8 changed
    // lights are evaluated per pixel (an even stride, scaled up).
double RestirSession::block_initial_z(uint32_t x0, uint32_t y0, uint32_t x1, uint32_t y1) const {
    if (m_changed_lights.empty() || !(m_params.temporal.light_change_sensitivity > 0.f)) return 0.0;
    double z = 0.0;
    uint32_t nz = 0;
    for (uint32_t y = y0; y < y1; ++y)
        for (uint32_t x = x0; x < x1; ++x) {
            const uint64_t pix = uint64_t(y) * m_width + x;
            if (!m_g[pix].valid) continue;
            const Reservoir& r = m_res_a[pix];
            if (r.light != k_invalid_light) z += double(r.target_pdf) * double(r.ucw);
            ++nz;
        }
    return nz > 0 ? z / nz : 0.0;
}

double RestirSession::history_keep(const Bsdf& bsdf, const LightSampleContext& ctx, const Bsdf& pbsdf,
                                   const LightSampleContext& pctx, double block_z) const {
    const double sensitivity = m_params.temporal.light_change_sensitivity;
    const uint32_t n_changed = uint32_t(m_changed_lights.size());
    if (n_changed == 0 || !(sensitivity > 0.0)) return 1.0;
    constexpr uint32_t k_max_change_lights = 8;
    const uint32_t stride = (n_changed + k_max_change_lights - 1) / k_max_change_lights;
    const double scale = double(n_changed) / double((n_changed + stride - 1) / stride);
    const Scene& sc = *m_scene;
    const Scene& psc = *m_prev_scene;
    double change = 0.0;
    Target tc, tq;
    for (uint32_t k = 0; k < n_changed; k += stride) {
        const auto [ci, pi] = m_changed_lights[k];
        const double now = eval_target(sc.light(ci), bsdf, ctx, Vec2{0.5f, 0.5f}, tc) ? tc.p_hat : 0.0;
        const double before =
            (pi >= 0 && eval_target(psc.light(uint32_t(pi)), pbsdf, pctx, Vec2{0.5f, 0.5f}, tq)) ? tq.p_hat : 0.0;
        change += std::fabs(now - before);
    }
    change *= scale;
    const double keep = change > 0.0 ? 1.0 - std::min(1.0, sensitivity * change / std::max(block_z, 1e-30)) : 1.0;
    return keep * keep;
}

float RestirSession::history_confidence(float m_prev, float m_cur, double keep, FrameStats& st) const {
    if (keep >= 1.0) return m_prev;
    const double floor_m =
        std::min(double(m_prev), double(m_params.temporal.changed_light_history_length) * std::max(m_cur, 1.f));
    const double m = std::max(double(m_prev) * keep, floor_m);
    if (m < double(m_prev)) ++st.history_reduced;
    return float(m);
}

// Boiling filter over the 8x8 groups of one 16x16 block (rtxdi.md §4.6).
void RestirSession::boil_block(std::vector<Reservoir>& res, uint32_t x0, uint32_t y0, uint32_t x1, uint32_t y1,
                               FrameStats& st) const {
    const TemporalResamplingParams& tp = m_params.temporal;
    if (!tp.enable_boiling_filter || !(tp.boiling_filter_strength > 0.f)) return;
    for (uint32_t gy = y0; gy < y1; gy += k_boil_group) {
        for (uint32_t gx = x0; gx < x1; gx += k_boil_group) {
            Reservoir* grp[k_boil_group * k_boil_group];
            uint32_t n = 0;
            for (uint32_t y = gy; y < std::min(gy + k_boil_group, y1); ++y)
                for (uint32_t x = gx; x < std::min(gx + k_boil_group, x1); ++x)
                    grp[n++] = &res[uint64_t(y) * m_width + x];
            st.reservoirs_boiled += boiling_filter(grp, n, tp.boiling_filter_strength);
        }
    }
}

// Fused spatiotemporal resampling (RTXDI_DISpatioTemporalResampling, rtxdi.md §5.5): one
// resampling of the pixel's initial reservoir with the temporal candidate and spatial
// neighbours, all taken from the previous frame's reservoirs around the reprojected position
// (M capped, lights translated, one frame older; disocclusion boost where no temporal surface
// is found). Off: 1/M. Basic / Pairwise / Ray Traced: RTXDI's MIS after selection,
// pi / sum_i M_i p_i(y), each previous domain's p_i evaluated on its previous surface with the
// previous frame's light data (Ray Traced: times its visibility). One pass instead of two,
// but every reused sample is a frame old. The history confidence under changing lights of
// pass_temporal (history_confidence) scales every previous-frame domain.
void RestirSession::pass_fused(Counters* counters) {
    const Scene& sc = *m_scene;
    const Scene& psc = *m_prev_scene;
    const TemporalResamplingParams& tp = m_params.temporal;
    const SpatialResamplingParams& sp_params = m_params.spatial;
    const bool history = m_history_valid && tp.max_history_length > 0;
    const uint32_t bx = (m_width + k_block - 1) / k_block, by = (m_height + k_block - 1) / k_block;
    const uint32_t frame_random = hash_u32(uint32_t(m_frame) ^ (m_params.frame.seed * 0x9e3779b9u));
    const std::vector<Vec2>& offsets = neighbor_offsets();
    const uint32_t mask = uint32_t(offsets.size() - 1);
    const BiasCorrection bc = tp.bias_correction;
    parallel_for(uint64_t(bx) * by, resolve_thread_count(m_params.frame.threads), [&](uint64_t item, unsigned wk) {
        if (m_cancel.load(std::memory_order_relaxed)) return;
        FrameStats& st = counters[wk].s;
        const uint32_t x0 = uint32_t(item % bx) * k_block, y0 = uint32_t(item / bx) * k_block;
        const uint32_t x1 = std::min(x0 + k_block, m_width), y1 = std::min(y0 + k_block, m_height);
        const double block_z = history ? block_initial_z(x0, y0, x1, y1) : 0.0;
        for (uint32_t y = y0; y < y1; ++y) {
            for (uint32_t x = x0; x < x1; ++x) {
                const uint64_t pix = uint64_t(y) * m_width + x;
                const Reservoir cur = m_res_a[pix];
                m_res_b[pix] = cur;
                m_from_history[pix] = 0;
                if (!history || !checkerboard_active(m_params.frame.checkerboard, uint32_t(m_frame), int(x), int(y)))
                    continue;
                const GPixel& g = m_g[pix];
                if (!g.valid) continue;
                Rng rng(m_params.frame.seed, pix, m_frame, kPassFused);
                int qx = 0, qy = 0;
                const bool found = find_history(x, y, g, rng, frame_random, qx, qy);
                const float history_limit = std::min(k_max_m, float(tp.max_history_length) * std::max(cur.m, 1.f));
                uint64_t dom_q[33];
                Reservoir dom_r[33];
                uint32_t nd = 0;
                int64_t unused = -1;
                if (found) {
                    dom_q[nd] = uint64_t(qy) * m_width + qx;
                    dom_r[nd] = load_history(dom_q[nd], int(x), int(y), history_limit, st, unused);
                    ++nd;
                    ++st.temporal_reused;
                    m_from_history[pix] = 1;
                } else {
                    ++st.disoccluded;
                }
                uint32_t n = sp_params.num_samples;
                if (!found) n = std::max(n, sp_params.num_disocclusion_boost_samples);
                n = std::min(n, 32u);
                const uint32_t start = uint32_t(rng.uniform() * float(mask));
                for (uint32_t i = 0; i < n && sp_params.sampling_radius > 0.f; ++i) {
                    const Vec2 o = offsets[(start + i) & mask];
                    const int nx = mirror_coord(qx + int(o.x * sp_params.sampling_radius), int(m_width));
                    const int ny = mirror_coord(qy + int(o.y * sp_params.sampling_radius), int(m_height));
                    if (found && nx == qx && ny == qy) continue;
                    const uint64_t nq = uint64_t(ny) * m_width + nx;
                    const GPixel& pg = m_g_prev[nq];
                    if (!pg.valid) continue;
                    if (!similar(g.ns, m_prev_depth[pix], pg.ns, pg.depth, sp_params.normal_threshold,
                                 sp_params.depth_threshold))
                        continue;
                    if (sp_params.enable_material_similarity_test) {
                        if (std::fabs(pg.roughness - g.roughness) > 0.5f * std::max(g.roughness, pg.roughness) + 1e-3f) continue;
                        if (std::fabs(pg.albedo_lum - g.albedo_lum) > 0.25f) continue;
                    }
                    const Reservoir r = load_history(nq, int(x), int(y), history_limit, st, unused);
                    if (sp_params.discount_naive_samples && r.m <= k_naive_m) continue;
                    dom_q[nd] = nq;
                    dom_r[nd++] = r;
                    ++st.spatial_neighbors;
                }
                const Bsdf bsdf = gpixel_bsdf(sc, g);
                const LightSampleContext ctx{g.p, bsdf.normal()};
                // History confidence under changing lights (as in pass_temporal), one factor for
                // every previous-frame domain, from the surface the history was found at.
                if (nd > 0 && !m_changed_lights.empty()) {
                    const GPixel& pg = m_g_prev[dom_q[0]];
                    const Bsdf pb = gpixel_bsdf(psc, pg);
                    const LightSampleContext pctx{pg.p, pb.normal()};
                    const double keep = history_keep(bsdf, ctx, pb, pctx, block_z);
                    for (uint32_t k = 0; k < nd; ++k) dom_r[k].m = history_confidence(dom_r[k].m, cur.m, keep, st);
                }
                ReservoirBuilder b;
                b.combine(cur, cur.target_pdf, 0.5f);
                int selected = -1;
                Target t;
                for (uint32_t k = 0; k < nd; ++k) {
                    float here = 0.f;
                    if (dom_r[k].light != k_invalid_light && eval_target(sc.light(dom_r[k].light), bsdf, ctx, dom_r[k].uv, t))
                        here = t.p_hat;
                    if (b.combine(dom_r[k], here, rng.uniform())) selected = int(k);
                }
                Reservoir out;
                if (bc == BiasCorrection::Off || b.r.light == k_invalid_light) {
                    out = b.finalize(1.0, std::max(b.r.m, 1e-6f));
                } else {
                    const double p_center = b.r.target_pdf;
                    double pi_sum = p_center * cur.m;
                    double pi = selected < 0 ? p_center : 0.0;
                    const int64_t prev_light = translate_light(b.r.light, false);
                    for (uint32_t k = 0; k < nd; ++k) {
                        double ps = 0.0;
                        if (prev_light >= 0) {
                            const GPixel& pg = m_g_prev[dom_q[k]];
                            const Bsdf pb = gpixel_bsdf(psc, pg);
                            const LightSampleContext pctx{pg.p, pb.normal()};
                            const LightDesc& pl = psc.light(uint32_t(prev_light));
                            if (eval_target(pl, pb, pctx, b.r.uv, t)) {
                                ps = t.p_hat;
                                if (bc == BiasCorrection::RayTraced && pl.cast_shadow) {
                                    SurfacePoint spt;
                                    spt.p = pg.p; spt.ng = pg.ng; spt.ns = pg.ns; spt.offset = pg.offset;
                                    ++st.temporal_bias_rays;
                                    if (sc.accel().occluded(spawn_shadow_ray(spt, t.ls.wi, t.ls.dist))) ps = 0.0;
                                }
                            }
                        }
                        pi_sum += ps * dom_r[k].m;
                        if (int(k) == selected) pi = ps;
                    }
                    out = b.finalize(pi, pi_sum);
                }
                m_res_b[pix] = sanitized(out);
            }
        }
        boil_block(m_res_b, x0, y0, x1, y1, st);
    });
}

// Pairwise MIS (Bitterli 2022, ch. 9; RTXDI_DISpatialResamplingWithPairwiseMIS, rtxdi.md §5.4):
// each neighbour i is weighed against the centre c alone, with k = neighbours requested:
//   m_i(x) = (1/j) k M_i p_i(x) / (k M_i p_i(x) + M_c p_c(x)),   m_c(x) = (1/j) sum_i (1 - that at x),
// j = neighbours used, so the weights of any x sum to one over the domains (an unbiased
// partition of unity where every domain can produce every sample; like Basic it assumes
// visibility). 4 target evaluations per neighbour instead of Basic's (1 + n)^2. Deviation: the
// output M is the sum of the M used, where RTXDI scales each neighbour's M by its MFactor
// min(q1/q0, 1)^8 of the two samples. That confidence depends on the samples it later weights
// (next frame's temporal MIS) and measured +0.9 % bias (z = 7.7) after temporal + spatial reuse
// on the occlusion-free scene of tests/restir/test_unbiased.py; the plain sum is unbiased there.
Reservoir RestirSession::spatial_pairwise(const Scene& sc, const Bsdf& bsdf, const LightSampleContext& ctx,
                                          const Reservoir& center, const uint64_t* accepted, const Reservoir* accepted_res,
                                          const float* accepted_here, uint32_t na, uint32_t requested, Rng& rng) const {
    const double k = std::max(1u, requested);
    const double mc = center.m;
    Target t;
    const bool center_ok = center.light != k_invalid_light;
    // Centre sample at the centre surface (re-evaluated, as RTXDI does).
    const double pc_yc = center_ok && eval_target(sc.light(center.light), bsdf, ctx, center.uv, t) ? t.p_hat : 0.0;
    ReservoirBuilder b;
    double canonical = 0.0, m_out = center.m;
    uint32_t used = 0;
    for (uint32_t a = 0; a < na; ++a) {
        const Reservoir& nr = accepted_res[a];
        if (!(nr.m > 0.f)) continue;
        const GPixel& ng = m_g[accepted[a]];
        const Bsdf nb = gpixel_bsdf(sc, ng);
        const LightSampleContext nctx{ng.p, nb.normal()};
        const bool n_ok = nr.light != k_invalid_light;
        const double pn_yn = n_ok && eval_target(sc.light(nr.light), nb, nctx, nr.uv, t) ? t.p_hat : 0.0;
        const double pc_yn = n_ok ? double(accepted_here[a]) : 0.0;
        const double pn_yc = center_ok && eval_target(sc.light(center.light), nb, nctx, center.uv, t) ? t.p_hat : 0.0;
        const double mn = nr.m;
        const double d0 = k * mn * pn_yn + mc * pc_yn;
        const double w0 = d0 > 0.0 ? k * mn * pn_yn / d0 : 0.0;
        const double d1 = k * mn * pn_yc + mc * pc_yc;
        const double w1 = d1 > 0.0 ? k * mn * pn_yc / d1 : 0.0;
        canonical += 1.0 - w1;
        m_out += mn;
        ++used;
        b.combine_mis(nr, float(pc_yn), w0, rng.uniform());
    }
    if (used == 0) canonical = 1.0;
    b.combine_mis(center, float(pc_yc), canonical, rng.uniform());
    Reservoir out = b.finalize(1.0, std::max(1u, used));
    out.m = float(std::min(m_out, double(k_max_m)));
    return sanitized(out);
}

void RestirSession::pass_spatial(Counters* counters) {
    const Scene& sc = *m_scene;
    const SpatialResamplingParams& sp_params = m_params.spatial;
    const uint32_t bx = (m_width + k_block - 1) / k_block, by = (m_height + k_block - 1) / k_block;
    const std::vector<Vec2>& offsets = neighbor_offsets();
    const uint32_t mask = uint32_t(offsets.size() - 1);
    const uint32_t target_history = std::max(1u, m_params.temporal.max_history_length);
    parallel_for(uint64_t(bx) * by, resolve_thread_count(m_params.frame.threads), [&](uint64_t item, unsigned wk) {
        if (m_cancel.load(std::memory_order_relaxed)) return;
        FrameStats& st = counters[wk].s;
        const uint32_t x0 = uint32_t(item % bx) * k_block, y0 = uint32_t(item / bx) * k_block;
        for (uint32_t y = y0; y < std::min(y0 + k_block, m_height); ++y) {
            for (uint32_t x = x0; x < std::min(x0 + k_block, m_width); ++x) {
                const uint64_t pix = uint64_t(y) * m_width + x;
                const Reservoir center = m_res_a[pix];
                m_res_b[pix] = center;
                if (!checkerboard_active(m_params.frame.checkerboard, uint32_t(m_frame), int(x), int(y))) continue;
                const GPixel& g = m_g[pix];
                if (!g.valid || sp_params.sampling_radius <= 0.f) continue;
                uint32_t n = sp_params.num_samples;
                if (center.m < float(target_history)) n = std::max(n, sp_params.num_disocclusion_boost_samples);
                n = std::min(n, 32u);
                if (n == 0) continue;
                Rng rng(m_params.frame.seed, pix, m_frame, kPassSpatial);
                const Bsdf bsdf = gpixel_bsdf(sc, g);
                const LightSampleContext ctx{g.p, bsdf.normal()};
                ReservoirBuilder b;
                int selected = -1;  // -1 = centre, else index into accepted
                uint64_t accepted[32];
                float accepted_m[32];
                Reservoir accepted_res[32];
                float accepted_here[32];
                uint32_t na = 0;
                const uint32_t start = uint32_t(rng.uniform() * float(mask));
                Target t;
                for (uint32_t i = 0; i < n; ++i) {
                    const Vec2 o = offsets[(start + i) & mask];
                    const int ox = int(o.x * sp_params.sampling_radius), oy = int(o.y * sp_params.sampling_radius);
                    const int qx = mirror_coord(int(x) + ox, int(m_width)), qy = mirror_coord(int(y) + oy, int(m_height));
                    if (qx == int(x) && qy == int(y)) continue;
                    if (!checkerboard_active(m_params.frame.checkerboard, uint32_t(m_frame), qx, qy)) continue;
                    const uint64_t q = uint64_t(qy) * m_width + qx;
                    const GPixel& ng = m_g[q];
                    if (!ng.valid) continue;
                    if (!similar(g.ns, g.depth, ng.ns, ng.depth, sp_params.normal_threshold, sp_params.depth_threshold)) continue;
                    if (sp_params.enable_material_similarity_test) {
                        if (std::fabs(ng.roughness - g.roughness) > 0.5f * std::max(g.roughness, ng.roughness) + 1e-3f) continue;
                        if (std::fabs(ng.albedo_lum - g.albedo_lum) > 0.25f) continue;
                    }
                    Reservoir nr = m_res_a[q];
                    if (sp_params.discount_naive_samples && nr.m <= k_naive_m) continue;
                    nr.dist_x = int8_t(std::clamp(int(nr.dist_x) + (qx - int(x)), -127, 127));
                    nr.dist_y = int8_t(std::clamp(int(nr.dist_y) + (qy - int(y)), -127, 127));
                    float here = 0.f;
                    if (nr.light != k_invalid_light && eval_target(sc.light(nr.light), bsdf, ctx, nr.uv, t)) here = t.p_hat;
                    accepted[na] = q;
                    accepted_m[na] = nr.m;
                    accepted_res[na] = nr;
                    accepted_here[na] = here;
                    ++na;
                }
                st.spatial_neighbors += na;
                Reservoir out;
                if (sp_params.bias_correction == BiasCorrection::Pairwise) {
                    m_res_b[pix] = spatial_pairwise(sc, bsdf, ctx, center, accepted, accepted_res, accepted_here, na, n, rng);
                    continue;
                }
                // Few neighbours (the default 1): the generalized balance heuristic per candidate,
                // as in pass_temporal; it needs (1 + n)^2 target evaluations, so the disocclusion
                // boost (up to 32 neighbours) keeps RTXDI's MIS-after-selection (pi / piSum).
                const bool per_candidate = sp_params.bias_correction != BiasCorrection::Off && na <= 3;
                if (per_candidate) {
                    const uint32_t nd = na + 1;  // domain 0 = centre
                    const Bsdf* bsdfs[4];
                    LightSampleContext ctxs[4];
                    const GPixel* gs[4];
                    alignas(Bsdf) unsigned char storage[3][sizeof(Bsdf)];
                    bsdfs[0] = &bsdf;
                    ctxs[0] = ctx;
                    gs[0] = &g;
                    for (uint32_t k = 0; k < na; ++k) {
                        const GPixel& ng = m_g[accepted[k]];
                        const Material& nm = ng.material < sc.materials().size() ? sc.materials()[ng.material] : default_material();
                        bsdfs[k + 1] = new (storage[k]) Bsdf(nm, ng.wo, ng.ns, ng.ng);
                        ctxs[k + 1] = LightSampleContext{ng.p, bsdfs[k + 1]->normal()};
                        gs[k + 1] = &ng;
                    }
                    // Target of sample (light, uv) in domain j, with the domain's visibility for
                    // Ray traced (neighbours only: the centre's own target is unshadowed).
                    auto q_of = [&](uint32_t j, uint32_t light, Vec2 uv) -> double {
                        Target tt;
                        const LightDesc& l = sc.light(light);
                        if (!eval_target(l, *bsdfs[j], ctxs[j], uv, tt)) return 0.0;
                        if (j > 0 && sp_params.bias_correction == BiasCorrection::RayTraced && l.cast_shadow) {
                            SurfacePoint sp;
                            sp.p = gs[j]->p; sp.ng = gs[j]->ng; sp.ns = gs[j]->ns; sp.offset = gs[j]->offset;
                            ++st.spatial_bias_rays;
                            if (sc.accel().occluded(spawn_shadow_ray(sp, tt.ls.wi, tt.ls.dist))) return 0.0;
                        }
                        return tt.p_hat;
                    };
                    const float ms[4] = {center.m, na > 0 ? accepted_m[0] : 0.f, na > 1 ? accepted_m[1] : 0.f,
                                         na > 2 ? accepted_m[2] : 0.f};
                    for (uint32_t i = 0; i < nd; ++i) {
                        const Reservoir& ri = i == 0 ? center : accepted_res[i - 1];
                        const float here_i = i == 0 ? center.target_pdf : accepted_here[i - 1];
                        double mis = 0.0;
                        if (ri.light != k_invalid_light && here_i > 0.f) {
                            double den = 0.0, own = 0.0;
                            for (uint32_t j = 0; j < nd; ++j) {
                                const double qj = (j == 0) ? double(here_i) : q_of(j, ri.light, ri.uv);
                                den += double(ms[j]) * qj;
                                if (j == i) own = double(ms[j]) * qj;
                            }
                            mis = den > 0.0 ? own / den : 0.0;
                        }
                        b.combine_mis(ri, here_i, mis, i == 0 ? 0.5f : rng.uniform());
                    }
                    for (uint32_t k = 0; k < na; ++k) bsdfs[k + 1]->~Bsdf();
                    out = b.finalize(1.0, 1.0);
                    m_res_b[pix] = sanitized(out);
                    continue;
                }
                b.combine(center, center.target_pdf, 0.5f);
                for (uint32_t k = 0; k < na; ++k)
                    if (b.combine(accepted_res[k], accepted_here[k], rng.uniform())) selected = int(k);
                if (sp_params.bias_correction == BiasCorrection::Off || b.r.light == k_invalid_light) {
                    out = b.finalize(1.0, std::max(b.r.m, 1e-6f));
                } else {
                    // Sum of p-hat of the selected sample over every domain that took part.
                    const float p_center = b.r.target_pdf;  // set by combine() at the centre surface
                    double pi_sum = double(p_center) * center.m;
                    double pi = selected < 0 ? p_center : 0.0;
                    const LightDesc& l = sc.light(b.r.light);
                    for (uint32_t k = 0; k < na; ++k) {
                        const GPixel& ng = m_g[accepted[k]];
                        const Bsdf nb = gpixel_bsdf(sc, ng);
                        const LightSampleContext nctx{ng.p, nb.normal()};
                        float ps = 0.f;
                        if (eval_target(l, nb, nctx, b.r.uv, t)) {
                            ps = t.p_hat;
                            if (sp_params.bias_correction == BiasCorrection::RayTraced && l.cast_shadow) {
                                SurfacePoint sp;
                                sp.p = ng.p; sp.ng = ng.ng; sp.ns = ng.ns; sp.offset = ng.offset;
                                ++st.spatial_bias_rays;
                                if (sc.accel().occluded(spawn_shadow_ray(sp, t.ls.wi, t.ls.dist))) ps = 0.f;
                            }
                        }
                        pi_sum += double(ps) * accepted_m[k];
                        if (int(k) == selected) pi = ps;
                    }
                    out = b.finalize(pi, pi_sum);
                }
                m_res_b[pix] = sanitized(out);
            }
        }
    });
}

void RestirSession::pass_shading(Counters* counters) {
    const Scene& sc = *m_scene;
    const ShadingParams& sh = m_params.shading;
    const ResamplingMode rm = m_params.frame.resampling;
    const bool spatial = m_params.frame.mode == RenderMode::Restir &&
                         (rm == ResamplingMode::Spatial || rm == ResamplingMode::TemporalAndSpatial ||
                          rm == ResamplingMode::FusedSpatiotemporal);
    const std::vector<Reservoir>& in = spatial ? m_res_b : m_res_a;
    const uint32_t bx = (m_width + k_block - 1) / k_block, by = (m_height + k_block - 1) / k_block;
    std::vector<Reservoir>& next = m_res_next;  // reused every frame: no per-frame allocation
    next.resize(m_res_prev.size());
    parallel_for(uint64_t(bx) * by, resolve_thread_count(m_params.frame.threads), [&](uint64_t item, unsigned wk) {
        if (m_cancel.load(std::memory_order_relaxed)) return;
        FrameStats& st = counters[wk].s;
        const uint32_t x0 = uint32_t(item % bx) * k_block, y0 = uint32_t(item / bx) * k_block;
        // Three steps per block: re-create each pixel's sample, trace the final visibility rays of
        // the block as 8-ray packets (pixel order), then shade and write back.
        struct Shade {
            uint64_t pix;
            Reservoir r;
            Vec3 L;        // emission seen directly
            Vec3 g;        // the sample's contribution before W and visibility
            int8_t state;  // 0 no light, 1 visible, 2 occluded, 3 ray pending
        };
        Shade items[k_block * k_block];
        Ray rays[k_block * k_block];
        uint32_t ray_item[k_block * k_block];
        uint32_t n = 0, nr = 0;
        for (uint32_t y = y0; y < std::min(y0 + k_block, m_height); ++y) {
            for (uint32_t x = x0; x < std::min(x0 + k_block, m_width); ++x) {
                const uint64_t pix = uint64_t(y) * m_width + x;
                if (!checkerboard_active(m_params.frame.checkerboard, uint32_t(m_frame), int(x), int(y))) {
                    next[pix] = m_res_prev[pix];  // inactive field keeps its history
                    continue;
                }
                Shade& it = items[n++];
                it.pix = pix;
                it.r = in[pix];
                it.L = m_emission[pix];
                it.state = 0;
                const GPixel& g = m_g[pix];
                if (!(g.valid && it.r.valid())) continue;
                const Bsdf bsdf = gpixel_bsdf(sc, g);
                const LightSampleContext ctx{g.p, bsdf.normal()};
                const LightDesc& l = sc.light(it.r.light);
                Target t;
                if (!eval_target(l, bsdf, ctx, it.r.uv, t)) continue;
                it.g = t.g;
                it.state = 1;
                if (sh.enable_final_visibility && l.cast_shadow) {
                    const Reservoir& r = it.r;
                    const float dist = std::sqrt(float(r.dist_x) * r.dist_x + float(r.dist_y) * r.dist_y);
                    if (sh.reuse_final_visibility && r.age > 0 && r.age <= sh.final_visibility_max_age &&
                        dist < sh.final_visibility_max_distance) {
                        it.state = r.visible ? 1 : 2;
                        ++st.visibility_reused;
                    } else {
                        SurfacePoint sp;
                        sp.p = g.p; sp.ng = g.ng; sp.ns = g.ns; sp.offset = g.offset;
                        rays[nr] = spawn_shadow_ray(sp, t.ls.wi, t.ls.dist);
                        ray_item[nr++] = n - 1;
                        it.state = 3;
                    }
                }
            }
        }
        for (uint32_t k = 0; k < nr; k += 8) {
            bool occ[8];
            const uint32_t c = std::min(8u, nr - k);
            sc.accel().occluded8(rays + k, c, occ);
            for (uint32_t i = 0; i < c; ++i) {
                Shade& it = items[ray_item[k + i]];
                it.state = occ[i] ? 2 : 1;
                it.r.visible = occ[i] ? 0 : 1;
                it.r.age = 0;
                it.r.dist_x = it.r.dist_y = 0;
            }
        }
        st.final_visibility_rays += nr;
        for (uint32_t i = 0; i < n; ++i) {
            Shade& it = items[i];
            Vec3 L = it.L;
            if (it.state == 1) L += it.g * it.r.ucw;
            if (it.state == 2 && sh.discard_invisible_samples && !sh.decoupled_shading) {
                it.r.light = k_invalid_light;  // keep M for correct resampling (RTXDI)
                it.r.ucw = 0.f;
                it.r.target_pdf = 0.f;
            }
            if (!is_finite(L)) ++st.nonfinite;
            L = ensure_finite(L);
            float* c = &m_color[4 * it.pix];
            c[0] = L.x; c[1] = L.y; c[2] = L.z; c[3] = m_alpha[it.pix];
            next[it.pix] = sanitized(it.r);
        }
    });
    m_res_prev.swap(next);
    // Checkerboard: inactive pixels take the reflected light of their active horizontal neighbour
    // (RTXDI copies the result into the inactive pixel) but keep their own directly seen emission.
    if (m_params.frame.checkerboard != CheckerboardMode::Off) {
        for (uint32_t y = 0; y < m_height; ++y) {
            for (uint32_t x = 0; x < m_width; ++x) {
                if (checkerboard_active(m_params.frame.checkerboard, uint32_t(m_frame), int(x), int(y))) continue;
                const uint32_t nx = (x + 1 < m_width) ? x + 1 : (x > 0 ? x - 1 : x);
                const uint64_t pix = uint64_t(y) * m_width + x, src = uint64_t(y) * m_width + nx;
                const bool lit = m_g[pix].valid && m_g[src].valid;
                const Vec3 e = m_emission[pix], es = m_emission[src];
                const float own[3] = {e.x, e.y, e.z}, other[3] = {es.x, es.y, es.z};
                for (int k = 0; k < 3; ++k)
                    m_color[4 * pix + k] = own[k] + (lit ? std::max(0.f, m_color[4 * src + k] - other[k]) : 0.f);
                m_color[4 * pix + 3] = m_alpha[pix];
            }
        }
    }
}

void RestirSession::pass_reference(Counters* counters) {
    if (!m_reference) {
        ReferenceParams rp;
        rp.seed = m_params.frame.seed;
        rp.threads = m_params.frame.threads;
        rp.filter_width = m_params.frame.filter_width;
        rp.filter_type = m_params.frame.filter_type;
        rp.film_transparent = m_params.frame.film_transparent;
        m_reference = std::make_unique<ReferenceRenderer>(m_scene, m_width, m_height, rp);
    }
    const uint32_t s = m_reference->film().min_samples();
    const RenderStats rs = m_reference->render(s, s + 1, 0, m_reference->num_tiles());
    counters[0].s.camera_rays += rs.camera_rays;
    counters[0].s.final_visibility_rays += rs.shadow_rays;
    counters[0].s.brdf_rays += rs.bsdf_rays;
    // The frame is this sample alone: difference of running means would be noisy, so re-render
    // the per-pixel average and treat it as the frame (Reference mode is meant for accumulation).
    m_reference->film().read_combined(m_color.data());
}

// ---- Frame --------------------------------------------------------------------------------------

FrameStats RestirSession::render_frame() {
    if (!m_scene) throw std::runtime_error("render_frame: no scene set");
    const auto t_frame = std::chrono::steady_clock::now();
    if (!m_scene->camera().world_from_camera.inverse(m_camera_from_world)) m_camera_from_world = Transform();
    if (!m_prev_scene) {
        m_prev_scene = m_scene;
        m_prev_camera_from_world = m_camera_from_world;
    }
    auto t_tables = std::chrono::steady_clock::now();
    ensure_scene_tables();
    const double ms_tables = ms_since(t_tables);
    t_tables = std::chrono::steady_clock::now();
    update_light_changes();
    const double ms_light_changes = ms_since(t_tables);
    const unsigned threads = resolve_thread_count(m_params.frame.threads);
    std::vector<Counters> counters(threads);
    FrameStats total;
    total.ms_tables = ms_tables;
    total.ms_light_changes = ms_light_changes;
    total.frame_index = m_frame;
    const uint64_t invalid_before = m_scene->accel().invalid_rays();
    const RenderMode mode = m_params.frame.mode;
    m_cancel.store(false);

    if (mode == RenderMode::Reference) {
        auto t0 = std::chrono::steady_clock::now();
        pass_reference(counters.data());
        total.ms_shading = ms_since(t0);
        // Reference mode accumulates internally; expose its running mean directly.
        m_accum_count = m_reference->film().min_samples();
        const uint64_t n = uint64_t(m_width) * m_height * 4;
        for (uint64_t i = 0; i < n; ++i) m_accum[i] = double(m_color[i]) * m_accum_count;
    } else {
        auto t0 = std::chrono::steady_clock::now();
        presample_tiles(counters[0]);
        total.ms_presample = ms_since(t0);
        t0 = std::chrono::steady_clock::now();
        std::swap(m_g, m_g_prev);
        pass_gbuffer(counters.data());
        total.ms_gbuffer = ms_since(t0);
        t0 = std::chrono::steady_clock::now();
        pass_initial(counters.data());
        total.ms_initial = ms_since(t0);
        const bool restir = mode == RenderMode::Restir;
        const ResamplingMode rm = m_params.frame.resampling;
        const bool temporal = restir && m_history_valid && m_params.temporal.max_history_length > 0 &&
                              (rm == ResamplingMode::Temporal || rm == ResamplingMode::TemporalAndSpatial);
        const bool spatial = restir && (rm == ResamplingMode::Spatial || rm == ResamplingMode::TemporalAndSpatial);
        const bool fused = restir && rm == ResamplingMode::FusedSpatiotemporal;
        if (temporal) {
            t0 = std::chrono::steady_clock::now();
            pass_temporal(counters.data());
            total.ms_temporal = ms_since(t0);
        } else {
            std::fill(m_from_history.begin(), m_from_history.end(), 0);
        }
        if (spatial) {
            t0 = std::chrono::steady_clock::now();
            pass_spatial(counters.data());
            total.ms_spatial = ms_since(t0);
        }
        if (fused) {
            t0 = std::chrono::steady_clock::now();
            pass_fused(counters.data());
            total.ms_temporal = ms_since(t0);
        }
        t0 = std::chrono::steady_clock::now();
        pass_shading(counters.data());
        total.ms_shading = ms_since(t0);
        if (m_cancel.load()) {
            total.cancelled = true;
            m_history_valid = false;
        } else {
            m_history_valid = true;
            const uint64_t n = uint64_t(m_width) * m_height * 4;
            for (uint64_t i = 0; i < n; ++i) m_accum[i] += m_color[i];
            ++m_accum_count;
        }
    }
    for (const Counters& c : counters) {
        const FrameStats& s = c.s;
        total.camera_rays += s.camera_rays;
        total.initial_visibility_rays += s.initial_visibility_rays;
        total.brdf_rays += s.brdf_rays;
        total.temporal_bias_rays += s.temporal_bias_rays;
        total.spatial_bias_rays += s.spatial_bias_rays;
        total.final_visibility_rays += s.final_visibility_rays;
        total.visibility_reused += s.visibility_reused;
        total.light_candidates += s.light_candidates;
        total.temporal_reused += s.temporal_reused;
        total.disoccluded += s.disoccluded;
        total.reservoirs_invalidated += s.reservoirs_invalidated;
        total.reservoirs_boiled += s.reservoirs_boiled;
        total.history_reduced += s.history_reduced;
        total.spatial_neighbors += s.spatial_neighbors;
        total.nonfinite += s.nonfinite;
    }
    total.invalid_rays = m_scene->accel().invalid_rays() - invalid_before;
    m_prev_scene = m_scene;
    m_prev_camera_from_world = m_camera_from_world;
    ++m_frame;
    total.ms_total = ms_since(t_frame);
    return total;
}

// ---- Outputs ------------------------------------------------------------------------------------

void RestirSession::read_frame(float* rgba) const { std::memcpy(rgba, m_color.data(), m_color.size() * sizeof(float)); }

void RestirSession::read_accumulated(float* rgba) const {
    const double inv = m_accum_count > 0 ? 1.0 / m_accum_count : 0.0;
    for (size_t i = 0; i < m_accum.size(); ++i) {
        const double v = m_accum[i] * inv;
        rgba[i] = is_finite(v) ? float(std::min(v, 3.0e38)) : 0.f;
    }
}

void RestirSession::read_depth(float* z) const { std::memcpy(z, m_depth.data(), m_depth.size() * sizeof(float)); }

void RestirSession::read_normal(float* xyz) const {
    for (size_t i = 0; i < m_normal_pass.size(); ++i) {
        xyz[3 * i] = m_normal_pass[i].x; xyz[3 * i + 1] = m_normal_pass[i].y; xyz[3 * i + 2] = m_normal_pass[i].z;
    }
}

void RestirSession::read_albedo(float* rgb) const {
    for (size_t i = 0; i < m_albedo.size(); ++i) {
        rgb[3 * i] = m_albedo[i].x; rgb[3 * i + 1] = m_albedo[i].y; rgb[3 * i + 2] = m_albedo[i].z;
    }
}

void RestirSession::read_motion(float* xy) const {
    for (uint32_t y = 0; y < m_height; ++y) {
        for (uint32_t x = 0; x < m_width; ++x) {
            const uint64_t i = uint64_t(y) * m_width + x;
            const bool ok = m_g[i].valid && m_motion[i].x > -1e8f;
            xy[2 * i] = ok ? m_motion[i].x - (x + 0.5f) : 0.f;
            xy[2 * i + 1] = ok ? m_motion[i].y - (y + 0.5f) : 0.f;
        }
    }
}

void RestirSession::read_debug(DebugView view, float* rgba) const {
    const uint64_t n = uint64_t(m_width) * m_height;
    for (uint64_t i = 0; i < n; ++i) {
        const Reservoir& r = m_res_prev[i];
        Vec3 c(0.f);
        switch (view) {
            case DebugView::ReservoirWeight: c = Vec3(r.ucw * r.target_pdf); break;
            case DebugView::ReservoirM: c = Vec3(r.m / std::max(1.f, float(m_params.temporal.max_history_length))); break;
            case DebugView::Age: c = Vec3(float(r.age) / 16.f); break;
            case DebugView::Visibility: c = Vec3(r.valid() ? float(r.visible) : 0.f); break;
            case DebugView::LightIndex:
                if (r.light != k_invalid_light) {
                    const uint32_t h = hash_u32(r.light);
                    c = Vec3(float(h & 255) / 255.f, float((h >> 8) & 255) / 255.f, float((h >> 16) & 255) / 255.f);
                }
                break;
            case DebugView::Albedo: c = m_albedo[i]; break;
            case DebugView::Normal: c = m_normal_pass[i] * 0.5f + Vec3(0.5f); break;
            case DebugView::MotionVectors: {
                const bool ok = m_g[i].valid && m_motion[i].x > -1e8f;
                const float mx = ok ? m_motion[i].x - (float(i % m_width) + 0.5f) : 0.f;
                const float my = ok ? m_motion[i].y - (float(i / m_width) + 0.5f) : 0.f;
                c = Vec3(0.5f + mx / 32.f, 0.5f + my / 32.f, 0.f);
                break;
            }
            case DebugView::Depth: c = Vec3(m_depth[i] < k_background_depth ? 1.f / (1.f + m_depth[i]) : 0.f); break;
        }
        c = ensure_finite(c);
        rgba[4 * i] = c.x; rgba[4 * i + 1] = c.y; rgba[4 * i + 2] = c.z; rgba[4 * i + 3] = 1.f;
    }
}

}  // namespace restir
