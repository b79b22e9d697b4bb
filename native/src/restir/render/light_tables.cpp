// Light sampling tables of the ReSTIR session: the local-light power distribution, identity keys
// for matching lights and instances with the previous frame, the list of lights that changed
// since then, and RTXDI's pre-randomized light tiles (Wyman and Panteleev 2021, "Rearchitecting
// spatiotemporal resampling for production", sec. 3; docs/architecture.md).
#include "restir/render/session_internal.h"

namespace restir {

using namespace session_detail;

// ---- Scene tables --------------------------------------------------------------------------------

void RestirSession::ensure_scene_tables() {
    const bool new_scene = m_tables_for != m_scene.get();
    if (!new_scene && m_tables_mode == m_params.presampling.local_light_sampling) return;
    m_cell_lights_for = nullptr;  // the light cells' per-light bounds follow these tables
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
            m_brdf_hittable[i] = l.sun_half_angle > 1e-6f && !light_shadow_linked(l);
        } else if (l.type == LightType::World) {
            m_world_light = i;
            m_brdf_hittable[i] = 1;
        } else {
            local.push_back(i);
            power.push_back(light_power(l, sc.scene_radius()));
            // A light that casts no shadow is lit through geometry by light sampling, which BSDF
            // rays (stopped by that geometry) cannot match: it leaves the BSDF technique, so the
            // MIS weights of its light samples are 1 everywhere instead of summing below 1.
            // Shadow linking, likewise: a BSDF ray stops at objects that cast no shadow from it.
            m_brdf_hittable[i] = ((l.type == LightType::Triangle) || light_is_intersectable(l)) && l.cast_shadow &&
                                 !light_shadow_linked(l);
        }
    }
    const LocalLightSampling mode = m_params.presampling.local_light_sampling;
    // A new scene whose local lights have the same indices and powers (an animation that moves
    // the camera, geometry or lights without re-powering them) keeps the power table: building
    // the alias table is most of this function at millions of emitters.
    const bool same_table =
        m_local_pmf.size() == nl && m_tables_mode == mode && power == m_local_power && local == m_local_lights;
    if (!same_table) {
        m_local_lights = std::move(local);
        m_local_distribution = DiscreteDistribution(power);
        m_local_pmf.assign(nl, 0.f);
        for (uint32_t k = 0; k < m_local_lights.size(); ++k) {
            m_local_pmf[m_local_lights[k]] = (mode == LocalLightSampling::Uniform) ? 1.f / float(m_local_lights.size())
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
    parallel_for((uint64_t(nl) + chunk - 1) / chunk, resolve_thread_count(m_params.frame.threads),
                 [&](uint64_t c, unsigned) {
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

// ---- Light tiles (docs/rtxdi-notes.md, Light tiles) -----------------------------------------------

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
        Rng rng(m_params.frame.seed, tile, rng_frame(), kPassPresample);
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

}  // namespace restir
