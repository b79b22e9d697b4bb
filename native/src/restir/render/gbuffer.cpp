// Primary G-buffer pass: camera rays as 8-ray packets, the visible surface, directly seen
// emission, and the previous film position of each surface (motion vectors for temporal reuse).
#include "restir/render/session_internal.h"

namespace restir {

using namespace session_detail;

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

}  // namespace restir
