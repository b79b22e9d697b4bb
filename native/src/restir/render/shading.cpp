// Final shading (RTXDI_ShadeSurface and the visibility reuse of the talk, sec. "Final visibility"):
// visibility rays as 8-ray packets, visibility reuse, discard of occluded samples, write-back for
// the next frame and the checkerboard fill. Also the Reference-mode frame.
#include "restir/render/session_internal.h"

namespace restir {

using namespace session_detail;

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
    const bool passes = m_pass_film.enabled();  // m_pass_frame holds this frame's G-buffer parts
    const bool groups = m_num_groups > 0;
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
            Vec3 L;          // emission seen directly
            Vec3 g;          // the sample's contribution before W and visibility
            Vec3 g_diffuse;  // its diffuse lobe's part
            int8_t state;    // 0 no light, 1 visible, 2 occluded, 3 ray pending
        };
        Shade items[k_block * k_block];
        Ray rays[k_block * k_block];
        uint32_t ray_item[k_block * k_block];
        uint32_t n = 0, nr = 0;
        for (uint32_t y = y0; y < std::min(y0 + k_block, m_height); ++y) {
            for (uint32_t x = x0; x < std::min(x0 + k_block, m_width); ++x) {
                const uint64_t pix = uint64_t(y) * m_width + x;
                if (!checkerboard_active(m_params.frame.checkerboard, uint32_t(m_frame), int(x), int(y))) {
                    // The inactive field keeps its history, re-indexed to this frame's lights:
                    // next frame translates every stored light from this frame's scene.
                    Reservoir kept = m_res_prev[pix];
                    if (kept.light != k_invalid_light) {
                        const int64_t t = translate_light(kept.light, true);
                        if (t < 0) {
                            kept.light = k_invalid_light;
                            kept.ucw = 0.f;
                        } else {
                            kept.light = uint32_t(t);
                        }
                    }
                    next[pix] = kept;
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
                const LightSampleContext ctx{g.p, bsdf.normal(), sc.receiver_bit(g.instance)};
                const LightDesc& l = sc.light(it.r.light);
                Target t;
                if (!eval_target(l, bsdf, ctx, it.r.uv, t)) continue;
                it.g = t.g;
                it.g_diffuse = t.g_diffuse;
                it.state = 1;
                switch (final_visibility(it.r, l.cast_shadow, sh)) {
                    case FinalVisibility::Unshadowed:
                        break;
                    case FinalVisibility::ReuseVisible:
                        ++st.visibility_reused;
                        break;
                    case FinalVisibility::ReuseOccluded:
                        it.state = 2;
                        ++st.visibility_reused;
                        break;
                    case FinalVisibility::Trace:
                        rays[nr] = spawn_shadow_ray(gpixel_surface(g), t.ls);
                        ray_item[nr++] = n - 1;
                        it.state = 3;
                        break;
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
                store_visibility(it.r, occ[i]);
            }
        }
        st.final_visibility_rays += nr;
        for (uint32_t i = 0; i < n; ++i) {
            Shade& it = items[i];
            Vec3 L = it.L;
            if (it.state == 1) L += it.g * it.r.ucw;
            if (it.state == 2) it.r = after_occlusion(it.r, sh);
            if (passes) {
                LightPassSample& ps = m_pass_frame[it.pix];
                ps.emission = it.L - ps.environment;
                if (it.state == 1 && is_finite(L)) {
                    // ps.unshadowed came from the initial sample (pass_initial).
                    const float u = channel_mean(it.g) * it.r.ucw;
                    ps.lit = is_finite(u) ? u : 0.f;
                    ps.diffuse = it.g_diffuse * it.r.ucw;
                    ps.glossy = (it.g - it.g_diffuse) * it.r.ucw;
                }
            }
            if (groups) {
                GroupSample& gs = m_group_refl[it.pix];
                gs = GroupSample{};
                if (it.state == 1 && is_finite(L)) {
                    gs.group = sc.light(it.r.light).group;
                    gs.rgb = it.g * it.r.ucw;
                }
            }
            if (!is_finite(L)) ++st.nonfinite;
            L = ensure_finite(L);
            float* c = &m_color[4 * it.pix];
            c[0] = L.x;
            c[1] = L.y;
            c[2] = L.z;
            c[3] = m_alpha[it.pix];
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
                if (groups) m_group_refl[pix] = lit ? m_group_refl[src] : GroupSample{};
                if (passes) {
                    LightPassSample& ps = m_pass_frame[pix];
                    const LightPassSample& from = m_pass_frame[src];
                    ps.emission = e - ps.environment;
                    ps.diffuse = lit ? from.diffuse : Vec3(0.f);
                    ps.glossy = lit ? from.glossy : Vec3(0.f);
                    // The neighbour's light of a lobe this surface lacks (a glossy floor next to
                    // a diffuse box) goes to the lobe it has, so the passes still sum to Combined.
                    for (int k = 0; k < 3; ++k) {
                        const bool has_d = ps.diffuse_color[k] > 0.f, has_g = ps.glossy_color[k] > 0.f;
                        if (has_d && !has_g) {
                            ps.diffuse[k] += ps.glossy[k];
                            ps.glossy[k] = 0.f;
                        }
                        if (has_g && !has_d) {
                            ps.glossy[k] += ps.diffuse[k];
                            ps.diffuse[k] = 0.f;
                        }
                    }
                    ps.lit = lit ? from.lit : 0.f;
                    ps.unshadowed = lit ? from.unshadowed : 0.f;
                }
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
        rp.light_selection = m_params.frame.use_light_tree ? LightSelection::Tree : LightSelection::Power;
        m_reference = std::make_unique<ReferenceRenderer>(m_scene, m_width, m_height, rp, &m_camera);
        m_reference->set_external_cancel(&m_cancel);
        m_reference->enable_light_passes(m_pass_film.enabled());
        m_reference->enable_light_groups(m_num_groups);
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

}  // namespace restir
