// Reference direct-lighting integrator (see reference.h).
#include "restir/render/reference.h"

#include <chrono>
#include <cmath>
#include <stdexcept>

#include "restir/accel/embree_scene.h"
#include "restir/core/parallel.h"
#include "restir/core/rng.h"
#include "restir/core/sanitize.h"
#include "restir/core/sobol.h"
#include "restir/render/surface.h"
#include "restir/scene/bsdf.h"
#include "restir/scene/light.h"

namespace restir {

ReferenceParams default_reference_params() { return ReferenceParams{}; }

struct ReferenceRenderer::Counters {
    uint64_t camera = 0, shadow = 0, bsdf = 0, light_shape = 0, nonfinite = 0;
};

ReferenceRenderer::ReferenceRenderer(std::shared_ptr<const Scene> scene, uint32_t width, uint32_t height,
                                     const ReferenceParams& p, const Camera* camera)
    : m_scene(std::move(scene)), m_params(p), m_filter(p.filter_width, p.filter_type), m_film(width, height) {
    if (!m_scene || !m_scene->committed()) throw std::invalid_argument("ReferenceRenderer needs a committed Scene");
    if (camera) validate_camera(*camera);
    m_camera = camera ? *camera : m_scene->camera();
    if (width == 0 || height == 0) throw std::invalid_argument("image size must be at least 1x1");
    m_tiles_x = (width + k_tile_size - 1) / k_tile_size;
    m_tiles_y = (height + k_tile_size - 1) / k_tile_size;
    for (uint32_t i = 0; i < m_scene->lights().size(); ++i)
        if (light_is_infinite(m_scene->light(i))) m_infinite_lights.push_back(i);
    if (!m_camera.world_from_camera.inverse(m_camera_from_world)) m_camera_from_world = Transform();
    if (p.light_selection == LightSelection::Tree) m_tree = light_tree_for(m_scene);
}

namespace {

// Contribution of a light sample through the BSDF, split by the light's diffuse/specular factors.
Vec3 shade_with(const BsdfEval& e, const LightDesc& l, Vec3 radiance) {
    return radiance * (e.diffuse * l.diffuse_factor + e.specular * l.specular_factor);
}

}  // namespace

PixelSample ReferenceRenderer::render_sample(uint32_t x, uint32_t y, uint32_t sample, Counters& c, Vec3* groups) const {
    const Scene& scene = *m_scene;
    const uint32_t n_groups = groups ? m_film.light_groups() : 0;
    auto to_group = [&](int32_t g, Vec3 v) {
        if (g >= 0 && uint32_t(g) < n_groups) groups[g] += v;
    };
    const uint64_t pixel = uint64_t(y) * m_film.width() + x;
    // Light selection, light point and BSDF direction: independent streams, or (sequence =
    // SobolBurley) two Owen-scrambled 4D Sobol sets (core/sobol.h, Cycles' Sobol-Burley),
    // stratified over the pixel's samples as Cycles' are, independent between pixels and sets.
    std::array<float, 4> u_nee, u_bs;
    if (m_params.sequence == SampleSequence::SobolBurley) {
        const uint32_t px_seed =
            hash_combine(hash_u32(m_params.seed), hash_combine(uint32_t(pixel), uint32_t(pixel >> 32)));
        u_nee = sobol_burley4(sample, hash_combine(px_seed, 0x6e6565u));
        u_bs = sobol_burley4(sample, hash_combine(px_seed, 0x627364u));
    } else {
        // The order of the independent draws is that of the images before the Sobol option.
        Rng rng(m_params.seed, pixel, sample);
        u_nee[0] = rng.uniform();
        u_nee[1] = rng.uniform();
        u_nee[2] = rng.uniform();
        u_nee[3] = rng.uniform();
        u_bs[2] = rng.uniform();
        u_bs[0] = rng.uniform();
        u_bs[1] = rng.uniform();
        u_bs[3] = 0.f;
    }
    PixelSample out;
    out.alpha = 1.f;

    // Filter positions: with Sobol-Burley a third Owen-scrambled set (Cycles draws its filter
    // positions from its Sobol dimensions too); else the pixel's own rotated R2 sequence over its
    // samples (stratified), the rotation from a stream no sample index reaches (c = 1).
    Vec2 u_film;
    if (m_params.sequence == SampleSequence::SobolBurley) {
        const uint32_t px_seed =
            hash_combine(hash_u32(m_params.seed), hash_combine(uint32_t(pixel), uint32_t(pixel >> 32)));
        const std::array<float, 4> f = sobol_burley4(sample, hash_combine(px_seed, 0x666c74u));
        u_film = {f[0], f[1]};
    } else {
        u_film = r2_point(sample, Rng(m_params.seed, pixel, 0, 1).uniform2());
    }
    const Vec2 jitter = m_filter.sample(u_film);
    const CameraRay cr = generate_camera_ray(m_camera, float(x) + 0.5f + jitter.x, float(y) + 0.5f + jitter.y,
                                             m_film.width(), m_film.height());
    Ray ray = cr.ray;
    ++c.camera;
    Hit hit;
    const bool hit_geo = scene.accel().intersect(ray, hit);

    // Visible light shapes in front of the first surface add their emission; the ray goes on.
    {
        Ray lr = ray;
        if (hit_geo) lr.tfar = hit.t;
        constexpr uint32_t k_max_shapes = 8;
        int shapes[k_max_shapes];
        float ts[k_max_shapes];
        ++c.light_shape;
        const uint32_t ns = scene.accel().intersect_lights_all(lr, k_max_shapes, shapes, ts);
        for (uint32_t k = 0; k < ns; ++k) {
            const LightDesc& l = scene.light(uint32_t(shapes[k]));
            if (!l.visible_camera) continue;
            const Vec3 e = light_eval(l, ray.org, ray.dir, ts[k]);
            out.rgb += e;
            to_group(l.group, e);
        }
    }
    LightPassSample& ps = out.passes;
    ps.emission = out.rgb;

    if (!hit_geo) {
        if (m_params.film_transparent) {
            out.alpha = 0.f;
        } else {
            for (uint32_t li : m_infinite_lights) {
                const LightDesc& l = scene.light(li);
                if (!l.visible_camera) continue;
                const Vec3 e = light_eval(l, ray.org, ray.dir, k_infinity);
                out.rgb += e;
                to_group(l.group, e);
                // A visible sun disk is a lamp (Emission); the world is Environment.
                (l.type == LightType::World ? ps.environment : ps.emission) += e;
            }
            if (scene.has_camera_world()) {  // the world as the camera sees it (Is Camera Ray)
                const Vec3 e = scene.camera_world(ray.dir);
                out.rgb += e;
                to_group(scene.world_group(), e);
                ps.environment += e;
            }
        }
        out.rgb = ensure_finite(out.rgb);
        return out;
    }

    const SurfacePoint sp = make_surface_point(scene, ray, hit);
    const Material& mat = surface_material(scene, sp);
    const Vec3 wo = -ray.dir;
    out.depth = -m_camera_from_world.point(sp.p).z;  // view-axis depth, both camera types
    out.normal = sp.ns;
    const Vec3 emitted = surface_emission(scene, mat, sp);
    Vec3 L = out.rgb + emitted;  // light shapes in front + two-sided emission seen directly
    ps.emission += emitted;
    to_group(scene.instances()[hit.instance].group, emitted);
    const Bsdf bsdf = surface_bsdf(scene, mat, sp, wo);
    out.albedo = bsdf.albedo();
    ps.diffuse_color = bsdf.diffuse_albedo();
    ps.glossy_color = bsdf.glossy_albedo();
    // Reflected light of both lobe groups, and the light-sampled estimate with and without shadows.
    auto reflect = [&](const BsdfEval& e, const LightDesc& l, Vec3 radiance, float scale) {
        ps.diffuse += radiance * e.diffuse * (l.diffuse_factor * scale);
        ps.glossy += radiance * e.specular * (l.specular_factor * scale);
    };
    if (bsdf.is_black()) {
        out.rgb = ensure_finite(L);
        return out;
    }
    const LightSampleContext ctx{sp.p, bsdf.normal(), scene.receiver_bit(hit.instance)};
    const DiscreteDistribution& dist = scene.light_distribution();

    // ---- Next-event estimation -------------------------------------------------------------
    const float u_sel = u_nee[0];
    const float u_sel_accept = u_nee[1];
    const Vec2 u_light{u_nee[2], u_nee[3]};
    // The selection pmf of the strategy in use, for the MIS weights of both techniques.
    const LightTree* tree = m_tree.get();
    auto selection_pmf = [&](uint32_t li) { return tree ? tree->pmf(ctx, li) : dist.pmf(li); };
    if (m_params.use_light_sampling && !dist.empty()) {
        float pmf = 0.f;
        uint32_t li = 0;
        if (tree) {
            // 48 bits for the descent: each level rescales u, 24 would run out at 1M lights.
            const LightTree::Selection s = tree->sample(ctx, double(u_sel) + double(u_sel_accept) * 0x1p-24);
            li = s.light >= 0 ? uint32_t(s.light) : 0u;
            pmf = s.light >= 0 ? s.pmf : 0.f;
        } else {
            li = dist.sample(u_sel, u_sel_accept, &pmf);
        }
        const LightDesc& l = scene.light(li);
        const std::optional<LightSample> sampled =
            pmf > 0.f && light_reaches(l, ctx) ? sample_light(l, ctx, u_light) : std::nullopt;
        if (sampled) {
            const LightSample& ls = *sampled;
            const BsdfEval e = bsdf.eval(ls.wi);
            Vec3 contrib = shade_with(e, l, ls.radiance);
            if (!is_black(contrib)) {
                bool visible = true;
                if (l.cast_shadow) {
                    ++c.shadow;
                    visible = !scene.accel().occluded(spawn_shadow_ray(sp, ls));
                }
                const float light_pdf = pmf * ls.pdf_sa;
                const float m = channel_mean(contrib) / light_pdf;
                if (is_finite(m)) {
                    ps.unshadowed += m;
                    if (visible) ps.lit += m;
                }
                if (visible) {
                    // Shadow-linked lights are light-sampled only (scene/light.h).
                    const float w = (ls.delta || !m_params.use_bsdf_sampling || light_shadow_linked(l))
                                        ? 1.f
                                        : power_heuristic(light_pdf, e.pdf_sa);
                    L += contrib * (w / light_pdf);
                    reflect(e, l, ls.radiance, w / light_pdf);
                    to_group(l.group, contrib * (w / light_pdf));
                }
            }
        }
    }

    // ---- BSDF sampling ---------------------------------------------------------------------
    // Lobe choice from the third dimension, the direction from the first two (the (0,2) pair).
    const Vec3 u_bsdf{u_bs[2], u_bs[0], u_bs[1]};
    const std::optional<BsdfSample> bsdf_sample = m_params.use_bsdf_sampling ? bsdf.sample(u_bsdf) : std::nullopt;
    if (bsdf_sample) {
        const BsdfSample& bs = *bsdf_sample;
        Ray br = spawn_ray(sp, bs.wi);
        ++c.bsdf;
        Hit bh;
        const bool bhit = scene.accel().intersect(br, bh);
        Ray lr = br;
        if (bhit) lr.tfar = bh.t;
        constexpr uint32_t k_max_shapes = 8;
        int shapes[k_max_shapes];
        float ts[k_max_shapes];
        ++c.light_shape;
        const uint32_t ns = scene.accel().intersect_lights_all(lr, k_max_shapes, shapes, ts);
        auto add_light_hit = [&](uint32_t li, Vec3 le, float d) {
            const LightDesc& l = scene.light(li);
            if (is_black(le) || !light_reaches(l, ctx)) return;
            // A shadow-linked light is left to light sampling, unless that is off.
            if (light_shadow_linked(l) && m_params.use_light_sampling) return;
            float w = 1.f;
            if (m_params.use_light_sampling) {
                const float light_pdf = selection_pmf(li) * light_pdf_sa(l, ctx, bs.wi, d);
                w = power_heuristic(bs.eval.pdf_sa, light_pdf);
            }
            L += shade_with(bs.eval, l, le) * (w / bs.eval.pdf_sa);
            reflect(bs.eval, l, le, w / bs.eval.pdf_sa);
            to_group(l.group, shade_with(bs.eval, l, le) * (w / bs.eval.pdf_sa));
        };
        // Light shapes are transparent: every one along the ray counts, then what lies behind.
        for (uint32_t k = 0; k < ns; ++k) {
            const LightDesc& l = scene.light(uint32_t(shapes[k]));
            add_light_hit(uint32_t(shapes[k]), light_eval(l, br.org, bs.wi, ts[k]), ts[k]);
        }
        if (bhit) {
            const Instance& inst = scene.instances()[bh.instance];
            if (!inst.prim_light.empty()) {
                const int32_t li = inst.prim_light[bh.prim];
                if (li >= 0)
                    add_light_hit(uint32_t(li), triangle_radiance(scene.light(uint32_t(li)), {bh.u, bh.v}), bh.t);
            }
        } else {
            for (uint32_t li : m_infinite_lights) {
                const LightDesc& l = scene.light(li);
                add_light_hit(li, light_eval(l, br.org, bs.wi, k_infinity), k_infinity);
            }
        }
    }

    if (!is_finite(L)) {
        ++c.nonfinite;
        ps.diffuse = ps.glossy = Vec3(0.f);  // Combined drops the sample; so do its parts
        for (uint32_t g = 0; g < n_groups; ++g) groups[g] = ensure_finite(groups[g]);
    }
    L = ensure_finite(L);
    if (m_params.clamp > 0.f) {
        const float m = max_comp(L);
        if (m > m_params.clamp) {
            L *= m_params.clamp / m;
            ps.scale_light(m_params.clamp / m);
            for (uint32_t g = 0; g < n_groups; ++g) groups[g] *= m_params.clamp / m;
        }
    }
    out.rgb = L;
    return out;
}

RenderStats ReferenceRenderer::render(uint32_t sample_begin, uint32_t sample_end, uint32_t tile_begin,
                                      uint32_t tile_end) {
    const auto t0 = std::chrono::steady_clock::now();
    tile_end = std::min(tile_end, num_tiles());
    RenderStats stats;
    if (tile_begin >= tile_end || sample_begin >= sample_end) return stats;
    const unsigned threads = resolve_thread_count(m_params.threads);
    std::vector<Counters> counters(threads);
    const uint64_t invalid_before = m_scene->accel().invalid_rays();
    parallel_for(tile_end - tile_begin, threads, [&](uint64_t item, unsigned worker) {
        if (m_cancel.load(std::memory_order_relaxed) ||
            (m_external_cancel && m_external_cancel->load(std::memory_order_relaxed)))
            return;
        const uint32_t tile = tile_begin + uint32_t(item);
        const uint32_t tx = tile % m_tiles_x, ty = tile / m_tiles_x;
        const uint32_t x0 = tx * k_tile_size, y0 = ty * k_tile_size;
        const uint32_t x1 = std::min(x0 + k_tile_size, m_film.width());
        const uint32_t y1 = std::min(y0 + k_tile_size, m_film.height());
        Counters& c = counters[worker];
        const uint32_t n_groups = m_film.light_groups();
        std::vector<Vec3> groups(n_groups);
        for (uint32_t y = y0; y < y1; ++y)
            for (uint32_t x = x0; x < x1; ++x)
                for (uint32_t s = sample_begin; s < sample_end; ++s) {
                    const uint64_t p = uint64_t(y) * m_film.width() + x;
                    std::fill(groups.begin(), groups.end(), Vec3(0.f));
                    m_film.add(p, render_sample(x, y, s, c, n_groups ? groups.data() : nullptr));
                    if (n_groups) m_film.add_groups(p, groups.data());
                }
    });
    for (const Counters& c : counters) {
        stats.camera_rays += c.camera;
        stats.shadow_rays += c.shadow;
        stats.bsdf_rays += c.bsdf;
        stats.light_shape_rays += c.light_shape;
        stats.nonfinite_samples += c.nonfinite;
    }
    stats.invalid_rays = m_scene->accel().invalid_rays() - invalid_before;
    // The call that saw the cancel consumes it (one issued before the call started is not lost).
    m_cancel.store(false);
    stats.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    m_total.camera_rays += stats.camera_rays;
    m_total.shadow_rays += stats.shadow_rays;
    m_total.bsdf_rays += stats.bsdf_rays;
    m_total.light_shape_rays += stats.light_shape_rays;
    m_total.nonfinite_samples += stats.nonfinite_samples;
    m_total.invalid_rays += stats.invalid_rays;
    m_total.seconds += stats.seconds;
    return stats;
}

}  // namespace restir
