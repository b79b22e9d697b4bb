// Private to the ReSTIR session's passes: the G-buffer pixel, per-worker counters, light identity
// keys, the random-stream ids, and the target function shared by every pass. Not installed, not
// included outside render/.
#pragma once

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstring>
#include <unordered_map>

#include "restir/accel/embree_scene.h"
#include "restir/core/parallel.h"
#include "restir/core/rng.h"
#include "restir/core/sanitize.h"
#include "restir/render/restir_session.h"
#include "restir/render/surface.h"
#include "restir/restir/mis.h"
#include "restir/restir/resampling.h"
#include "restir/restir/reuse.h"
#include "restir/scene/bsdf.h"
#include "restir/scene/light.h"

namespace restir {
namespace session_detail {

// Keys of RestirSession::m_lamp_seen: no lamp seen, not known yet, else lamp_key(emission).
constexpr uint32_t k_no_lamp = 0u, k_lamp_unknown = 0xffffffffu;
// The same for equal seen emission, so that the inside of one emitter is told from its edges.
inline uint32_t lamp_key(Vec3 e) {
    uint32_t h = 0x811c9dc5u;
    for (float c : {e.x, e.y, e.z}) {
        uint32_t b;
        std::memcpy(&b, &c, sizeof b);
        h = (h ^ b) * 0x01000193u;
    }
    return (h == k_no_lamp || h == k_lamp_unknown) ? 1u : h;
}

constexpr float k_naive_m = 2.f;      // RTXDI_NAIVE_SAMPLING_M_THRESHOLD
constexpr uint32_t k_block = 16;      // parallel work unit and boiling-filter super-group
constexpr uint32_t k_boil_group = 8;  // RTXDI_BOILING_FILTER_GROUP_SIZE

// Pass identifiers for the random streams (docs/architecture.md, "Random numbers"). kPassJitter
// seeds each pixel's jitter rotation (its extra emission samples share it); kPassEmission is
// no longer drawn from, kept so that the other streams keep their values.
enum Pass : uint64_t {
    kPassJitter = 0,
    kPassInitial = 1,
    kPassTile = 2,
    kPassTemporal = 3,
    kPassSpatial = 4,
    kPassShade = 5,
    kPassBrdf = 6,
    kPassFused = 7,
    kPassPresample = 8,
    kPassEmission = 9,
    kPassCells = 10
};
// BSDF candidates per pixel whose rays are traced as 8-ray packets before candidate streaming
// (more are traced one by one).
constexpr uint32_t k_packet_brdf = 2;

inline double ms_since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

struct Target {
    float target_pdf = 0.f;  // RTXDI's target (p-hat): channel mean of g demodulated by the albedo
    float pdf_brdf = 0.f;    // BSDF sampling density of the sample's direction (for MIS)
    Vec3 g;                  // f * Le * cos / pdf_sa: the integrand in the light's uv domain
    Vec3 g_diffuse;          // the diffuse lobe's part of g (the Diffuse Direct pass)
    LightSample ls;
};

// BSDF of a G-buffer surface (its material, or the default one for an out-of-range id; a
// textured material with the inputs the G-buffer pass looked up).
template <class GBufferPixel>
Bsdf gpixel_bsdf(const Scene& sc, const GBufferPixel& g) {
    const Material& m = g.material < sc.materials().size() ? sc.materials()[g.material] : default_material();
    if (!m.textured) return Bsdf(m, g.wo, g.ns, g.ng, g.ns_base);
    return Bsdf(m, ShadingInputs{g.base_color, g.roughness, g.metallic}, g.wo, g.ns, g.ng, g.ns_base);
}

// The ray-spawning surface of a G-buffer pixel (position, normals, origin offset).
template <class GBufferPixel>
SurfacePoint gpixel_surface(const GBufferPixel& g) {
    SurfacePoint sp;
    sp.p = g.p;
    sp.ng = g.ng;
    sp.ns = g.ns;
    sp.offset = g.offset;
    sp.lift = g.lift;
    sp.lift_cutoff = g.lift_cutoff;
    return sp;
}

// RTXDI's target, the unshadowed contribution in the light's own sample space, made a scalar by
// the channel mean of the contribution demodulated by the surface's albedo, where RTXDI takes its
// luminance: luminance picks a blue light on a red wall about 1/100 as often as the wall's blue
// channel needs, and error is per channel (docs/rtxdi-notes.md, "The target's scalar").
inline bool eval_target(const LightDesc& l, const Bsdf& bsdf, const LightSampleContext& ctx, Vec2 uv, Target& t) {
    t.target_pdf = 0.f;
    if (!light_reaches(l, ctx)) return false;  // light linking: no contribution here
    const std::optional<LightSample> ls = sample_light(l, ctx, uv);
    if (!ls) return false;
    t.ls = *ls;
    const BsdfEval e = bsdf.eval(t.ls.wi);
    t.pdf_brdf = e.pdf_sa;
    const float inv_pdf = 1.f / t.ls.pdf_sa;
    t.g_diffuse = t.ls.radiance * e.diffuse * (l.diffuse_factor * inv_pdf);
    t.g = t.g_diffuse + t.ls.radiance * e.specular * (l.specular_factor * inv_pdf);
    if (!is_finite(t.g)) return false;
    t.target_pdf = std::max(0.f, channel_mean(t.g * bsdf.target_weights()));
    return t.target_pdf > 0.f;
}

// Normal and relative-depth similarity of two surfaces (temporal and spatial neighbour tests).
inline bool similar(const Vec3& n_a, float depth_a, const Vec3& n_b, float depth_b, float normal_th, float depth_th) {
    if (dot(n_a, n_b) < normal_th) return false;
    if (depth_th > 0.f && std::fabs(depth_a - depth_b) > depth_th * std::max(depth_a, depth_b)) return false;
    return true;
}

}  // namespace session_detail

struct RestirSession::GPixel {
    Vec3 p, ng, ns, wo;
    Vec3 ns_base;  // with a normal map: the shading normal before it (SurfacePoint), else zero
    uint32_t material = 0;
    uint32_t instance = 0;
    float depth = 0.f;   // view-axis depth
    float offset = 0.f;  // ray origin offset
    Vec3 lift;           // shadow-terminator lift and its cutoff (SurfacePoint)
    float lift_cutoff = 0.f;
    float roughness = 0.f;  // for the material similarity test (and the BSDF when textured)
    float albedo_lum = 0.f;
    Vec3 base_color;  // textured materials: the looked-up inputs (else unused)
    float metallic = 0.f;
    bool valid = false;  // a shadable surface
};

// The bridge of restir/resampling.h to the Embree scenes of this and the previous frame (RTXDI's
// RAB_* functions). A Surface is a G-buffer pixel with its BSDF, in its frame's scene; shadow rays
// are traced in that scene's BVH (RTXDI keeps the previous TLAS for the same reason) and counted
// in `shadow_rays`.
class RestirSession::Bridge {
  public:
    struct Surface {
        const Scene* scene;
        const GPixel* g;
        Bsdf bsdf;
        LightSampleContext ctx;
    };
    Bridge(const RestirSession& s, uint64_t& shadow_rays) : m_s(s), m_rays(shadow_rays) {}

    static Surface surface(const Scene& sc, const GPixel& g, Bsdf bsdf) {
        const LightSampleContext ctx{g.p, bsdf.normal(), sc.receiver_bit(g.instance)};
        return Surface{&sc, &g, bsdf, ctx};
    }
    static Surface surface(const Scene& sc, const GPixel& g) {
        return surface(sc, g, session_detail::gpixel_bsdf(sc, g));
    }
    Surface neighbour(uint64_t pix) const { return surface(*m_s.m_scene, m_s.m_g[pix]); }
    Surface previous(uint64_t pix) const { return surface(*m_s.m_prev_scene, m_s.m_g_prev[pix]); }

    float target_pdf(const Surface& s, uint32_t light, Vec2 uv) const {
        session_detail::Target t;
        return session_detail::eval_target(s.scene->light(light), s.bsdf, s.ctx, uv, t) ? t.target_pdf : 0.f;
    }
    float visible_target_pdf(const Surface& s, uint32_t light, Vec2 uv) const {
        session_detail::Target t;
        const LightDesc& l = s.scene->light(light);
        if (!session_detail::eval_target(l, s.bsdf, s.ctx, uv, t)) return 0.f;
        if (l.cast_shadow) {
            ++m_rays;
            if (s.scene->accel().occluded(spawn_shadow_ray(session_detail::gpixel_surface(*s.g), t.ls))) return 0.f;
        }
        return t.target_pdf;
    }
    int64_t previous_light(uint32_t light) const { return m_s.translate_light(light, false); }

  private:
    const RestirSession& m_s;
    uint64_t& m_rays;
};

struct RestirSession::Counters {
    FrameStats s;
};

// Identity keys of lights and instances of one scene (docs/rtxdi-notes.md, Light identity).
struct RestirSession::LightKeyMap {
    std::unordered_map<int64_t, uint32_t> analytic;  // light key -> index
    std::unordered_map<int64_t, uint32_t> instance;  // instance key -> index
};

}  // namespace restir
