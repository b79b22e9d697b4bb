// Primary G-buffer pass: camera rays as 8-ray packets, the visible surface, directly seen
// emission, and the previous film position of each surface (motion vectors for temporal reuse).
// Deviation from RTXDI's sample (independent random jitter per frame): a pixel's filter positions
// follow its own rotated R2 sequence over the frames (jitter_point), stratified across the frames
// an F12 averages.
#include "restir/render/session_internal.h"

namespace restir {

using namespace session_detail;

Vec2 RestirSession::jitter_point(uint64_t pix, uint32_t s, uint32_t n_emission) const {
    // Two rotated sequences per pixel, the same in every frame (frame 0's stream; the index
    // carries the frame): the shaded sample's (index = frame) and the emission samples' (index =
    // frame * n_emission + s - 1, consecutive over the frames). One interleaved sequence would
    // give the shaded samples a stride of 1 + n_emission, and strides 2 and 4 of R2 clump in x.
    Rng rng(m_params.frame.seed, pix, 0, kPassJitter);
    const Vec2 shift_shaded = rng.uniform2();
    if (s == 0) return r2_point(rng_frame(), shift_shaded);
    return r2_point(rng_frame() * n_emission + (s - 1), rng.uniform2());
}

// ---- Passes -------------------------------------------------------------------------------------

void RestirSession::pass_gbuffer(Counters* counters) {
    const Scene& sc = *m_scene;
    const Camera& cam = m_camera;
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
    const Camera& prev_cam = m_prev_camera;
    std::vector<uint32_t> infinite;
    for (uint32_t i = 0; i < sc.lights().size(); ++i)
        if (light_is_infinite(sc.light(i)) && sc.light(i).visible_camera) infinite.push_back(i);

    // Emission-only primary samples need the jittered filter to mean anything (a fixed, unjittered
    // G-buffer point-samples the pixel centre).
    const uint32_t n_emission = jitter ? m_params.frame.emission_samples : 0;
    // Emission seen along a primary ray: light shapes in front (transparent), then the surface's
    // emission, or the visible infinite lights where nothing is hit.
    // Light shapes in front of the surface are transparent: they add emission, the ray goes on.
    // Light groups: `ge` (null when off) gets each emitter's radiance under its group.
    const uint32_t n_groups = m_num_groups;
    auto to_group = [n_groups](Vec3* ge, int32_t group, Vec3 v) {
        if (ge && group >= 0 && uint32_t(group) < n_groups) ge[group] += v;
    };
    auto shape_emission = [&](const Ray& ray, bool hit_geo, const Hit& hit, Vec3* ge) -> Vec3 {
        Vec3 e(0.f);
        Ray lr = ray;
        if (hit_geo) lr.tfar = hit.t;
        int shapes[8];
        float ts[8];
        const uint32_t nsh = sc.accel().intersect_lights_all(lr, 8, shapes, ts);
        for (uint32_t k = 0; k < nsh; ++k) {
            const LightDesc& l = sc.light(uint32_t(shapes[k]));
            if (!l.visible_camera) continue;
            const Vec3 v = light_eval(l, ray.org, ray.dir, ts[k]);
            e += v;
            to_group(ge, l.group, v);
        }
        return e;
    };
    // The infinite lights seen where a primary ray hits nothing; `env` gets the world's part (the
    // Environment pass; a visible sun disk is a lamp, Emission).
    auto background = [&](const Ray& ray, Vec3& env, Vec3* ge) -> Vec3 {
        Vec3 e(0.f);
        for (uint32_t il : infinite) {
            const LightDesc& l = sc.light(il);
            const Vec3 v = light_eval(l, ray.org, ray.dir, k_infinity);
            e += v;
            if (l.type == LightType::World) env += v;
            to_group(ge, l.group, v);
        }
        if (sc.has_camera_world()) {  // the world as the camera sees it (Is Camera Ray)
            const Vec3 v = sc.camera_world(ray.dir);
            e += v;
            env += v;
            to_group(ge, sc.world_group(), v);
        }
        return e;
    };
    auto seen_emission = [&](const Ray& ray, bool hit_geo, const Hit& hit, Vec3& env, Vec3* ge) -> Vec3 {
        Vec3 e = shape_emission(ray, hit_geo, hit, ge);
        if (hit_geo) {
            const SurfacePoint sp = make_surface_point(sc, ray, hit);
            const Vec3 v = surface_emission(sc, surface_material(sc, sp), sp);
            e += v;
            to_group(ge, sc.instances()[hit.instance].group, v);
        } else if (!m_params.frame.film_transparent) {
            e += background(ray, env, ge);
        }
        return e;
    };
    const bool passes = m_pass_film.enabled();

    std::swap(m_lamp_seen, m_lamp_seen_prev);
    parallel_for(uint64_t(bx) * by, resolve_thread_count(m_params.frame.threads), [&](uint64_t item, unsigned wk) {
        if (m_cancel.load(std::memory_order_relaxed)) return;
        FrameStats& st = counters[wk].s;
        const uint32_t x0 = uint32_t(item % bx) * k_block, y0 = uint32_t(item / bx) * k_block;
        const uint32_t xe = std::min(x0 + k_block, m_width);
        std::vector<Vec3> extra_groups(n_groups ? 8 * n_groups : 0);  // per block: the extra emission samples' groups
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
                    if (jitter) j = m_filter.sample(jitter_point(uint64_t(y) * m_width + x, 0, n_emission));
                    crs[k] = generate_camera_ray(cam, x + 0.5f + j.x, y + 0.5f + j.y, m_width, m_height);
                    rays[k] = crs[k].ray;
                }
                sc.accel().intersect8(rays, ng, hits, hit_ok);
                for (uint32_t k = 0; k < ng; ++k) {
                    const uint32_t x = xg + k;
                    const uint64_t pix = uint64_t(y) * m_width + x;
                    const CameraRay& cr = crs[k];
                    GPixel g;
                    Vec3 emission(0.f), albedo(0.f), normal(0.f), env(0.f);
                    LightPassSample ps;
                    float alpha = 1.f, depth = k_background_depth;
                    Vec2 motion{x + 0.5f, y + 0.5f};
                    float prev_depth = 0.f;
                    ++st.camera_rays;
                    const Hit& hit = hits[k];
                    const bool hit_geo = hit_ok[k];
                    Vec3* ge = n_groups ? &m_group_emit[pix * n_groups] : nullptr;
                    if (ge) std::fill(ge, ge + n_groups, Vec3(0.f));
                    emission += shape_emission(cr.ray, hit_geo, hit, ge);
                    bool lamp = max_comp(emission) > 0.f;
                    if (!hit_geo) {
                        if (m_params.frame.film_transparent) {
                            alpha = 0.f;
                        } else {
                            emission += background(cr.ray, env, ge);
                        }
                    } else {
                        const SurfacePoint sp = make_surface_point(sc, cr.ray, hit);
                        const Material& mat = surface_material(sc, sp);
                        const Vec3 emitted = surface_emission(sc, mat, sp);
                        emission += emitted;
                        to_group(ge, sc.instances()[hit.instance].group, emitted);
                        lamp = lamp || max_comp(emitted) > 0.f;
                        depth = -m_camera_from_world.point(sp.p).z;
                        normal = sp.ns;
                        ShadingInputs in{mat.desc.base_color, mat.desc.roughness, mat.desc.metallic};
                        if (mat.textured) in = surface_inputs(sc, mat, sp.uv);
                        const Bsdf bsdf = mat.textured ? Bsdf(mat, in, -cr.ray.dir, sp.ns, sp.ng, sp.ns_base)
                                                       : Bsdf(mat, -cr.ray.dir, sp.ns, sp.ng, sp.ns_base);
                        albedo = bsdf.albedo();
                        if (passes) {
                            ps.diffuse_color = bsdf.diffuse_albedo();
                            ps.glossy_color = bsdf.glossy_albedo();
                        }
                        g.p = sp.p;
                        g.ng = sp.ng;
                        g.ns = sp.ns;
                        g.ns_base = sp.ns_base;
                        g.wo = -cr.ray.dir;
                        g.material = sp.material;
                        g.instance = hit.instance;
                        g.depth = depth;
                        g.offset = sp.offset;
                        g.lift = sp.lift;
                        g.lift_cutoff = sp.lift_cutoff;
                        g.roughness = in.roughness;
                        g.albedo_lum = luminance(in.base_color);
                        g.base_color = in.base_color;
                        g.metallic = in.metallic;
                        g.valid = !bsdf.is_black();
                        // Motion: where this surface point was in the previous frame.
                        Vec3 p_prev = sp.p;
                        const int64_t prev_index = prev_inst[hit.instance];
                        if (prev_index >= 0 && uint64_t(prev_index) < prev_scene->instances().size()) {
                            const Vec3 p_obj = sc.instances()[hit.instance].object_from_world.point(sp.p);
                            p_prev = prev_scene->instances()[prev_index].world_from_object.point(p_obj);
                        }
                        float fx, fy, pd;
                        if (project_to_film(prev_cam, m_prev_camera_from_world, p_prev, m_width, m_height, fx, fy,
                                            pd)) {
                            motion = {fx, fy};
                            prev_depth = pd;
                        } else {
                            motion = {-1e9f, -1e9f};
                        }
                    }
                    m_g[pix] = g;
                    m_emission[pix] = emission;
                    m_lamp_seen[pix] = lamp ? lamp_key(emission) : k_no_lamp;
                    m_albedo[pix] = albedo;
                    m_normal_pass[pix] = normal;
                    m_alpha[pix] = alpha;
                    m_depth[pix] = depth;
                    m_motion[pix] = motion;
                    m_prev_depth[pix] = prev_depth;
                    if (passes) {
                        ps.environment = env;
                        m_pass_frame[pix] = ps;
                    }
                }
                // Only near the edges of lamps and emissive surfaces seen last frame: among the 3 x 3
                // neighbours, one saw a lamp and another saw no lamp or a different emission. The
                // inside of a large emitter is then left alone (its emission is the same wherever the
                // pixel's samples fall; the emissive Cornell box: 12 % of the F12 time for an
                // unchanged error). A pixel's gate must not depend on its own earlier filter positions
                // (they and this frame's are points of one sequence, jitter_point), so it reads its
                // neighbours but not itself: given the gate its positions stay uniform and its
                // estimate unbiased. A lamp first seen this frame gets its extra samples next frame.
                // Any flag in the group's region first (the common case is none); no emission
                // samples, no gate.
                bool any_flag = false;
                for (uint32_t yy = y > 0 ? y - 1 : 0;
                     n_emission > 0 && yy <= std::min(y + 1, m_height - 1) && !any_flag; ++yy)
                    for (uint32_t xx = xg > 0 ? xg - 1 : 0; xx <= std::min(xg + ng, m_width - 1); ++xx)
                        if (m_lamp_seen_prev[uint64_t(yy) * m_width + xx] != k_no_lamp) {
                            any_flag = true;
                            break;
                        }
                bool gated[8] = {};
                bool near_lamp = false;
                for (uint32_t k = 0; any_flag && k < ng; ++k) {
                    // This pixel's own 3 x 3 neighbourhood, without the pixel itself.
                    const uint32_t x = xg + k;
                    uint32_t lamp = k_no_lamp;          // the first lamp key around
                    bool none = false, differ = false;  // a neighbour saw no lamp / another emission
                    for (uint32_t yy = y > 0 ? y - 1 : 0; yy <= std::min(y + 1, m_height - 1) && !gated[k]; ++yy)
                        for (uint32_t xx = x > 0 ? x - 1 : 0; xx <= std::min(x + 1, m_width - 1); ++xx) {
                            if (xx == x && yy == y) continue;
                            const uint32_t key = m_lamp_seen_prev[uint64_t(yy) * m_width + xx];
                            if (key == k_lamp_unknown) {
                                gated[k] = true;
                                break;
                            }
                            if (key == k_no_lamp)
                                none = true;
                            else if (lamp == k_no_lamp)
                                lamp = key;
                            else if (key != lamp)
                                differ = true;
                            if (lamp != k_no_lamp && (none || differ)) {
                                gated[k] = true;
                                break;
                            }
                        }
                    near_lamp = near_lamp || gated[k];
                }
                if (n_emission > 0 && near_lamp) {
                    // Extra primary samples for directly seen emission alone (frame.emission_samples):
                    // they anti-alias visible emitters for the cost of camera rays, with no shading.
                    // The pixel's emission is the mean of all its primary samples: an unbiased estimate
                    // of the filtered emission, independent of the one sample that is shaded. (Rays of
                    // a pixel whose own gate is closed are traced with the packet and not used.)
                    Vec3 extra[8], extra_env[8];
                    std::fill(extra_groups.begin(), extra_groups.end(), Vec3(0.f));
                    for (uint32_t s = 0; s < n_emission; ++s) {
                        for (uint32_t k = 0; k < ng; ++k) {
                            const Vec2 j =
                                m_filter.sample(jitter_point(uint64_t(y) * m_width + xg + k, 1 + s, n_emission));
                            rays[k] =
                                generate_camera_ray(cam, xg + k + 0.5f + j.x, y + 0.5f + j.y, m_width, m_height).ray;
                        }
                        sc.accel().intersect8(rays, ng, hits, hit_ok);
                        for (uint32_t k = 0; k < ng; ++k)
                            extra[k] += seen_emission(rays[k], hit_ok[k], hits[k], extra_env[k],
                                                      n_groups ? &extra_groups[k * n_groups] : nullptr);
                        st.camera_rays += ng;
                    }
                    const float inv = 1.f / float(1 + n_emission);
                    for (uint32_t k = 0; k < ng; ++k) {
                        if (!gated[k]) continue;
                        const uint64_t pix = uint64_t(y) * m_width + xg + k;
                        m_emission[pix] = (m_emission[pix] + extra[k]) * inv;
                        if (passes)
                            m_pass_frame[pix].environment = (m_pass_frame[pix].environment + extra_env[k]) * inv;
                        for (uint32_t g = 0; g < n_groups; ++g) {
                            Vec3& e = m_group_emit[pix * n_groups + g];
                            e = (e + extra_groups[k * n_groups + g]) * inv;
                        }
                    }
                }
            }
        }
    });
}

}  // namespace restir
