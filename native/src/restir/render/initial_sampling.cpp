// Initial candidate sampling (RTXDI_SampleLightsForSurface; Bitterli et al. 2020, "Spatiotemporal
// reservoir resampling", sec. 3): RIS over local-light, sun, world and BSDF candidates with
// multiple-importance-sampled source pdfs, then the optional initial visibility ray.
#include "restir/render/session_internal.h"

namespace restir {

using namespace session_detail;

// Local-light candidates chosen (and their data prefetched) together before they are evaluated.
constexpr uint32_t k_cand_batch = 16;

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
    const bool cells = !m_light_cells.empty();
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

    const bool passes = m_pass_film.enabled();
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
                    brdf_rng[lp] = Rng(m_params.frame.seed, pix, rng_frame(), kPassBrdf);
                    if (n_brdf == 0 ||
                        !checkerboard_active(m_params.frame.checkerboard, uint32_t(m_frame), int(x), int(y)))
                        continue;
                    const GPixel& g = m_g[pix];
                    if (!g.valid) continue;
                    const Bsdf bsdf = gpixel_bsdf(sc, g);
                    Rng& br = brdf_rng[lp];
                    for (uint32_t i = 0; i < npk; ++i) {
                        BrdfPre& e = pre[lp][i];
                        const Vec3 u3{br.uniform(), br.uniform(), br.uniform()};  // braces: left-to-right order
                        e.u_sel = br.uniform();
                        const std::optional<BsdfSample> s = bsdf.sample(u3);
                        e.sampled = s.has_value();
                        if (s) e.bs = *s;
                        e.hit_ok = false;
                        if (!e.sampled) continue;
                        const SurfacePoint sp = gpixel_surface(g);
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
                const LightSampleContext ctx{g.p, bsdf.normal(), sc.receiver_bit(g.instance)};
                Rng rng(m_params.frame.seed, pix, rng_frame(), kPassInitial);
                ReservoirBuilder b;
                Target t;
                // Light cells: the pixel's cell, from a position jittered by up to half a cell (as
                // the SDK's ReGIR sampling jitter: hides cell borders). The jitter is drawn before
                // any light, so given it the cell is one fixed technique, whose exact pmf also
                // enters the BSDF candidates' MIS weights below.
                const LightCells::Cell* cell = nullptr;
                if (cells && n_local > 0) {
                    const uint32_t csz = pp.cell_size;
                    const int jx = std::clamp(int(float(x) + (rng.uniform() - 0.5f) * float(csz)), 0, int(m_width) - 1);
                    const int jy =
                        std::clamp(int(float(y) + (rng.uniform() - 0.5f) * float(csz)), 0, int(m_height) - 1);
                    uint64_t c = uint64_t(uint32_t(jy) / csz) * m_light_cells.cells_x() + uint32_t(jx) / csz;
                    if (!m_light_cells.cell(c).valid) c = uint64_t(y / csz) * m_light_cells.cells_x() + x / csz;
                    cell = &m_light_cells.cell(c);
                }
                // Local lights: from the pixel's cell, this block's tile, the full list, or uniformly.
                if (n_local > 0 && cell) {
                    const CellShares shares = cell_shares(*cell);
                    // In batches: every candidate's light is chosen first, in three steps that
                    // prefetch the next table (alias bucket, local-light list, the light and its
                    // pmf records), then the batch is evaluated. The lights are random entries of
                    // tables far larger than the caches; overlapping their misses instead of
                    // paying them one after another is most of this pass's time (docs/viewport.md).
                    enum : uint8_t { kFromPower, kFromTable, kFromFar };
                    for (uint32_t i0 = 0; i0 < n_local; i0 += k_cand_batch) {
                        const uint32_t nb = std::min(k_cand_batch, n_local - i0);
                        uint32_t sel[k_cand_batch];
                        float sel_v[k_cand_batch], far_v[k_cand_batch];
                        uint8_t from[k_cand_batch];
                        Vec2 sel_uv[k_cand_batch];
                        for (uint32_t j = 0; j < nb; ++j) {
                            const float us = (rng.uniform() + float(i0 + j)) / float(n_local);  // stratified
                            const float u_tech = rng.uniform();
                            sel_v[j] = rng.uniform();
                            sel_uv[j] = rng.uniform2();
                            from[j] = u_tech < shares.table                ? kFromTable
                                      : u_tech < shares.table + shares.far ? kFromFar
                                                                           : kFromPower;
                            if (from[j] == kFromTable) {
                                sel[j] = m_light_cells.sample(*cell, us);
                            } else if (from[j] == kFromFar) {
                                sel[j] = m_light_cells.far_bucket(*cell, us, sel_v[j]);
                                far_v[j] = rng.uniform();
                                m_light_cells.prefetch_far_bucket(sel[j]);
                            } else {
                                sel[j] = m_local_distribution.bucket(us);
                                m_local_distribution.prefetch_bucket(sel[j]);
                            }
                        }
                        for (uint32_t j = 0; j < nb; ++j) {
                            if (from[j] == kFromFar) sel[j] = m_light_cells.far_resolve(sel[j], far_v[j]);
                            if (from[j] != kFromPower) continue;
                            sel[j] = m_local_distribution.resolve(sel[j], sel_v[j]);
                            __builtin_prefetch(&m_local_lights[sel[j]]);
                        }
                        for (uint32_t j = 0; j < nb; ++j) {
                            if (from[j] == kFromPower) sel[j] = m_local_lights[sel[j]];
                            const char* lp = reinterpret_cast<const char*>(&sc.light(sel[j]));
                            for (size_t off = 0; off < sizeof(LightDesc); off += 64) __builtin_prefetch(lp + off);
                            __builtin_prefetch(&m_local_pmf[sel[j]]);
                            m_light_cells.prefetch(sel[j]);
                            m_light_cells.prefetch_far(sel[j]);
                        }
                        for (uint32_t j = 0; j < nb; ++j) {
                            const uint32_t li = sel[j];
                            ++st.light_candidates;
                            if (!eval_target(sc.light(li), bsdf, ctx, sel_uv[j], t)) {
                                b.r.m += 1.f;
                                continue;
                            }
                            const float p_brdf = t.ls.delta ? 0.f : t.pdf_brdf;
                            const double denom = double(n_local) * cell_light_pmf(*cell, li) +
                                                 double(n_brdf) * brdf_uv_pdf(li, p_brdf, t.ls.pdf_sa, t.ls.dist);
                            b.stream(li, sel_uv[j], t.target_pdf, denom > 0.0 ? t.target_pdf / denom : 0.0,
                                     rng.uniform());
                        }
                    }
                } else if (n_local > 0) {
                    uint32_t tile = 0;
                    if (tiles) {
                        const uint64_t blk = uint64_t(y / block) * blocks_x + (x / block);
                        Rng trng(m_params.frame.seed, blk, rng_frame(), kPassTile);
                        tile = std::min(uint32_t(trng.uniform() * pp.tile_count), pp.tile_count - 1);
                    }
                    for (uint32_t i = 0; i < n_local; ++i) {
                        const float us = (rng.uniform() + float(i)) / float(n_local);  // stratified
                        uint32_t li;
                        const LightDesc* l;
                        float pmf = 0.f;
                        if (tiles) {
                            // Everything the candidate needs is in the tile: light copy and 1/pmf.
                            const size_t slot =
                                size_t(tile) * pp.tile_size + std::min(uint32_t(us * pp.tile_size), pp.tile_size - 1);
                            li = m_tile_light[slot];
                            l = &m_tile_copy[slot];
                            pmf = m_tile_inv_pmf[slot] > 0.f ? 1.f / m_tile_inv_pmf[slot] : 0.f;
                        } else if (pp.local_light_sampling == LocalLightSampling::Uniform) {
                            li = m_local_lights[std::min(uint32_t(us * m_local_lights.size()),
                                                         uint32_t(m_local_lights.size() - 1))];
                            l = &sc.light(li);
                            pmf = m_local_pmf[li];
                        } else {
                            const float v = rng.uniform();
                            li = m_local_lights[m_local_distribution.sample(us, v, &pmf)];
                            l = &sc.light(li);
                        }
                        const Vec2 uv = rng.uniform2();
                        ++st.light_candidates;
                        if (!eval_target(*l, bsdf, ctx, uv, t)) {
                            b.r.m += 1.f;
                            continue;
                        }
                        const float p_brdf = t.ls.delta ? 0.f : t.pdf_brdf;
                        const double denom =
                            double(n_local) * pmf + double(n_brdf) * brdf_uv_pdf(li, p_brdf, t.ls.pdf_sa, t.ls.dist);
                        b.stream(li, uv, t.target_pdf, denom > 0.0 ? t.target_pdf / denom : 0.0, rng.uniform());
                    }
                }
                for (uint32_t i = 0; i < n_sun; ++i) {
                    const uint32_t li =
                        m_suns[std::min(uint32_t(rng.uniform() * m_suns.size()), uint32_t(m_suns.size() - 1))];
                    const Vec2 uv = rng.uniform2();
                    ++st.light_candidates;
                    if (!eval_target(sc.light(li), bsdf, ctx, uv, t)) {
                        b.r.m += 1.f;
                        continue;
                    }
                    const float p_brdf = t.ls.delta ? 0.f : t.pdf_brdf;
                    const double denom = double(n_sun) / double(m_suns.size()) +
                                         double(n_brdf) * brdf_uv_pdf(li, p_brdf, t.ls.pdf_sa, k_infinity);
                    b.stream(li, uv, t.target_pdf, t.target_pdf / denom, rng.uniform());
                }
                for (uint32_t i = 0; i < n_env; ++i) {
                    const uint32_t li = uint32_t(m_world_light);
                    const Vec2 uv = rng.uniform2();
                    ++st.light_candidates;
                    if (!eval_target(sc.light(li), bsdf, ctx, uv, t)) {
                        b.r.m += 1.f;
                        continue;
                    }
                    const float p_brdf = t.pdf_brdf;
                    const double denom =
                        double(n_env) + double(n_brdf) * brdf_uv_pdf(li, p_brdf, t.ls.pdf_sa, k_infinity);
                    b.stream(li, uv, t.target_pdf, t.target_pdf / denom, rng.uniform());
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
                        if (!e.sampled) {
                            b.r.m += 1.f;
                            continue;
                        }
                        bs = e.bs;
                        br = e.ray;
                        bh = e.hit;
                        bhit = e.hit_ok;
                        u_sel = e.u_sel;
                    } else {
                        Rng& brng = brdf_rng[lp];
                        const Vec3 u3{brng.uniform(), brng.uniform(), brng.uniform()};  // left-to-right
                        u_sel = brng.uniform();
                        const std::optional<BsdfSample> s = bsdf.sample(u3);
                        if (!s) {
                            b.r.m += 1.f;
                            continue;
                        }
                        bs = *s;
                        const SurfacePoint sp = gpixel_surface(g);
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
                        if (m_brdf_hittable[uint32_t(shapes[k])] &&
                            light_invert(sc.light(uint32_t(shapes[k])), ctx, bs.wi, br.org + bs.wi * ts[k], {0, 0},
                                         uv)) {
                            cand[nc] = uint32_t(shapes[k]);
                            cand_uv[nc++] = uv;
                        }
                    }
                    if (bhit) {
                        const Instance& inst = sc.instances()[bh.instance];
                        if (!inst.prim_light.empty() && inst.prim_light[bh.prim] >= 0) {
                            const uint32_t li = uint32_t(inst.prim_light[bh.prim]);
                            if (m_brdf_hittable[li] &&
                                light_invert(sc.light(li), ctx, bs.wi, br.org + bs.wi * bh.t, {bh.u, bh.v}, uv)) {
                                cand[nc] = li;
                                cand_uv[nc++] = uv;
                            }
                        }
                    } else {
                        if (m_world_light >= 0 &&
                            light_invert(sc.light(uint32_t(m_world_light)), ctx, bs.wi, Vec3(0.f), {0, 0}, uv)) {
                            cand[nc] = uint32_t(m_world_light);
                            cand_uv[nc++] = uv;
                        }
                        for (uint32_t si : m_suns) {
                            if (nc >= 8) break;
                            if (m_brdf_hittable[si] && light_invert(sc.light(si), ctx, bs.wi, Vec3(0.f), {0, 0}, uv)) {
                                cand[nc] = si;
                                cand_uv[nc++] = uv;
                            }
                        }
                    }
                    if (nc == 0) {
                        b.r.m += 1.f;
                        continue;
                    }
                    for (uint32_t k = 0; k < nc; ++k) {
                        const uint32_t li = cand[k];
                        const LightDesc& l = sc.light(li);
                        if (!eval_target(l, bsdf, ctx, cand_uv[k], t)) {
                            if (k == 0) b.r.m += 1.f;
                            continue;
                        }
                        const float p_brdf = t.pdf_brdf;
                        const float p_brdf_uv = brdf_uv_pdf(li, p_brdf, t.ls.pdf_sa, t.ls.dist);
                        // Beyond the cutoff distance the BSDF technique has density 0 in every MIS
                        // weight above, so it must not produce the sample either (the SDK's tMax).
                        if (!(p_brdf_uv > 0.f)) {
                            if (k == 0) b.r.m += 1.f;
                            continue;
                        }
                        double denom = double(n_brdf) * p_brdf_uv;
                        if (l.type == LightType::Sun)
                            denom += double(n_sun) / double(m_suns.size());
                        else if (l.type == LightType::World)
                            denom += double(n_env);
                        else
                            denom += double(n_local) * (cell ? cell_light_pmf(*cell, li) : double(m_local_pmf[li]));
                        // One ray, one M: extra infinite-light candidates from the same ray do not add M.
                        const float m_before = b.r.m;
                        b.stream(li, cand_uv[k], t.target_pdf, denom > 0.0 ? t.target_pdf / denom : 0.0,
                                 k == 0 ? u_sel : rng.uniform());
                        if (k > 0) b.r.m = m_before;
                    }
                }
                // Weights above are MIS-normalised: W = weight_sum / target_pdf(y). One pixel-frame = M 1.
                out = b.finalize(1.0, 1.0);
                out.m = 1.f;
                out.age = 0;
                out.visible = 1;
                out.dist_x = out.dist_y = 0;
                // Shadow pass: this unshadowed estimate of the direct light, before the visibility
                // test below can drop the sample (the shading pass adds the shadowed one).
                bool evaluated = false;
                if (passes && out.valid()) {
                    evaluated = eval_target(sc.light(out.light), bsdf, ctx, out.uv, t);
                    const float u = evaluated ? channel_mean(t.g) * out.ucw : 0.f;
                    m_pass_frame[pix].unshadowed = is_finite(u) ? u : 0.f;
                }
                if (out.valid() && ip.enable_initial_visibility && mode != RenderMode::BrdfOnly) {
                    if ((evaluated || eval_target(sc.light(out.light), bsdf, ctx, out.uv, t)) &&
                        sc.light(out.light).cast_shadow) {
                        const SurfacePoint sp = gpixel_surface(g);
                        vis_rays[n_vis] = spawn_shadow_ray(sp, t.ls);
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

}  // namespace restir
