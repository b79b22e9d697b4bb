// Principled-subset BSDF (see bsdf.h for the model and its deviations from Cycles).
#include "restir/scene/bsdf.h"

#include <algorithm>
#include <cfloat>
#include <cmath>

#include "restir/core/sampling.h"
#include "restir/core/sanitize.h"

namespace restir {

// ---- Microfacet building blocks ----------------------------------------------------------------

float ggx_d(float alpha, float cos_h) {
    if (cos_h <= 0.f) return 0.f;
    const float a2 = alpha * alpha;
    const float c2 = cos_h * cos_h;
    const float d = c2 * (a2 - 1.f) + 1.f;
    return a2 / (k_pi * d * d);
}

float ggx_lambda(float alpha, float cos_t) {
    if (cos_t >= 1.f) return 0.f;
    const float c2 = std::max(cos_t * cos_t, 1e-12f);
    const float tan2 = std::max(1.f - c2, 0.f) / c2;
    return 0.5f * (-1.f + std::sqrt(1.f + alpha * alpha * tan2));
}

float ggx_g1(float alpha, float cos_t) { return 1.f / (1.f + ggx_lambda(alpha, cos_t)); }

float ggx_g2(float alpha, float cos_o, float cos_i) {
    return 1.f / (1.f + ggx_lambda(alpha, cos_o) + ggx_lambda(alpha, cos_i));
}

Vec3 ggx_sample_vndf(float alpha, Vec3 wo, Vec2 u) {
    // Stretch, sample the projected hemisphere, unstretch (Heitz 2018, JCGT 7(4)).
    const Vec3 vh = safe_normalize(Vec3(alpha * wo.x, alpha * wo.y, wo.z));
    const float lensq = vh.x * vh.x + vh.y * vh.y;
    const Vec3 t1 = lensq > 1e-12f ? Vec3(-vh.y, vh.x, 0.f) * (1.f / std::sqrt(lensq)) : Vec3(1.f, 0.f, 0.f);
    const Vec3 t2 = cross(vh, t1);
    const float r = std::sqrt(u.x);
    const float phi = k_two_pi * u.y;
    const float p1 = r * std::cos(phi);
    float p2 = r * std::sin(phi);
    const float s = 0.5f * (1.f + vh.z);
    p2 = (1.f - s) * std::sqrt(std::max(0.f, 1.f - p1 * p1)) + s * p2;
    const Vec3 nh = t1 * p1 + t2 * p2 + vh * std::sqrt(std::max(0.f, 1.f - p1 * p1 - p2 * p2));
    return safe_normalize(Vec3(alpha * nh.x, alpha * nh.y, std::max(1e-7f, nh.z)));
}

float fresnel_dielectric(float cos_i, float eta) {
    cos_i = clampf(cos_i, 0.f, 1.f);
    if (eta == 1.f) return 0.f;
    const float sin2_t = (1.f - cos_i * cos_i) / (eta * eta);
    if (sin2_t >= 1.f) return 1.f;
    const float cos_t = std::sqrt(1.f - sin2_t);
    const float rs = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    const float rp = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    return 0.5f * (rs * rs + rp * rp);
}

Vec3 fresnel_f82_tint(float cos_i, Vec3 f0, Vec3 tint) {
    // F(mu) = Schlick(F0, mu) - a mu (1 - mu)^6 with a chosen so that F(1/7) = tint * Schlick(F0, 1/7).
    cos_i = clampf(cos_i, 0.f, 1.f);
    const float m = 1.f - cos_i;
    const float m5 = m * m * m * m * m;
    const Vec3 schlick = f0 + (Vec3(1.f) - f0) * m5;
    constexpr float mu_bar = 1.f / 7.f;
    const float mb = 1.f - mu_bar;
    const float mb5 = mb * mb * mb * mb * mb;
    const Vec3 schlick_bar = f0 + (Vec3(1.f) - f0) * mb5;
    const float denom = mu_bar * mb5 * mb;
    const Vec3 a = schlick_bar * (Vec3(1.f) - tint) * (1.f / denom);
    const Vec3 f = schlick - a * (cos_i * m5 * m);
    return vmax(f, Vec3(0.f));
}

float ggx_reflect_eval(float alpha, Vec3 wo, Vec3 wi, float* pdf) {
    if (pdf) *pdf = 0.f;
    if (wo.z <= 0.f || wi.z <= 0.f) return 0.f;
    const Vec3 h = safe_normalize(wo + wi);
    const float d = ggx_d(alpha, h.z);
    const float value = d * ggx_g2(alpha, wo.z, wi.z) / (4.f * wo.z);  // f * cos_i
    if (pdf) *pdf = d * ggx_g1(alpha, wo.z) / (4.f * wo.z);            // VNDF pdf of wi
    return value;
}

float oren_nayar_g(float cos_t) {
    // Fujii's closed form of the B term's directional integral; its tan(theta) factor is
    // unstable at grazing angles, where the first-order expansion is exact to 1e-6.
    if (cos_t < 1e-6f) return (0.5f * k_pi - 2.f / 3.f) - cos_t;
    const float sin_t = safe_sqrt(1.f - cos_t * cos_t);
    const float theta = std::acos(clampf(cos_t, -1.f, 1.f));
    return sin_t * (theta - 2.f / 3.f - sin_t * cos_t) + (2.f / 3.f) * (sin_t / cos_t) * (1.f - sin_t * sin_t * sin_t);
}

// ---- Materials ----------------------------------------------------------------------------------

namespace {

// Directional albedo of a GGX reflection lobe with the given Fresnel, by stratified VNDF
// sampling (an estimate of int f cos dwi; 1024 samples per entry keep the error < 0.5 %).
template <class FresnelFn>
float lobe_albedo(float alpha, float cos_o, FresnelFn fresnel) {
    const Vec3 wo(safe_sqrt(1.f - cos_o * cos_o), 0.f, cos_o);
    constexpr int n = 32;
    double sum = 0.0;
    for (int i = 0; i < n; ++i) {
        for (int j = 0; j < n; ++j) {
            const Vec2 u{(i + 0.5f) / n, (j + 0.5f) / n};
            const Vec3 h = ggx_sample_vndf(alpha, wo, u);
            const float woh = dot(wo, h);
            const Vec3 wi = h * (2.f * woh) - wo;
            if (wi.z <= 0.f) continue;
            // f cos / pdf = G2 / G1(wo) * F for VNDF sampling.
            sum += double(ggx_g2(alpha, wo.z, wi.z) / ggx_g1(alpha, wo.z)) * double(fresnel(woh));
        }
    }
    return float(sum / double(n * n));
}

// Albedo tables are indexed by sqrt(cos_o): the albedo changes fastest at grazing angles.
// Entries sit at x_i = i / (N - 1), so both ends (grazing and normal incidence) are exact.
float table_coord(int i) {
    const float x = float(i) / (k_albedo_table_size - 1);
    return std::max(x * x, 1e-4f);
}

float table_lookup(const float* t, float cos_o) {
    const float x = std::sqrt(clampf(cos_o, 0.f, 1.f)) * (k_albedo_table_size - 1);
    const int i0 = std::clamp(int(std::floor(x)), 0, k_albedo_table_size - 1);
    const int i1 = std::min(i0 + 1, k_albedo_table_size - 1);
    const float f = clampf(x - float(i0), 0.f, 1.f);
    return t[i0] * (1.f - f) + t[i1] * f;
}

void fill_albedo_tables(float alpha, float eta, float* dielectric, float* ggx) {
    for (int i = 0; i < k_albedo_table_size; ++i) {
        const float cos_o = table_coord(i);
        dielectric[i] = lobe_albedo(alpha, cos_o, [eta](float c) { return fresnel_dielectric(c, eta); });
        ggx[i] = lobe_albedo(alpha, cos_o, [](float) { return 1.f; });
    }
}

// Cosine-weighted average 2 int E(mu) mu dmu of a table over x = sqrt(mu): 4 int E x^3 dx
// (trapezoid rule), so that a table and its average always agree.
template <class Fn>
double table_average(Fn value_at_x) {
    double avg = 0.0;
    const int n = k_albedo_table_size - 1;
    for (int i = 0; i <= n; ++i) {
        const double x = double(i) / n;
        const double wgt = (i == 0 || i == n) ? 0.5 / n : 1.0 / n;
        avg += 4.0 * x * x * x * value_at_x(i, x) * wgt;
    }
    return avg;
}

// The F = 1 albedo rows at the textured-roughness nodes (k_albedo_table_size floats per node)
// and their averages: they do not depend on the material, so they are computed once per process.
struct GgxRoughRows {
    std::vector<float> rows;
    float avg[k_rough_nodes] = {};
};
const GgxRoughRows& ggx_rough_rows() {
    static const GgxRoughRows t = [] {
        GgxRoughRows r;
        r.rows.resize(size_t(k_albedo_table_size * k_rough_nodes));
        for (int n = 0; n < k_rough_nodes; ++n) {
            const float rough = float(n) / float(k_rough_nodes - 1);
            const float alpha = std::max(rough * rough, k_min_alpha);
            float* row = r.rows.data() + size_t(n) * k_albedo_table_size;
            for (int i = 0; i < k_albedo_table_size; ++i)
                row[i] = lobe_albedo(alpha, table_coord(i), [](float) { return 1.f; });
            r.avg[n] = float(table_average([row](int i, double) { return double(row[i]); }));
        }
        return r;
    }();
    return t;
}

float sanitize_unit(float v, float fallback) { return is_finite(v) ? clampf(v, 0.f, 1.f) : fallback; }
Vec3 sanitize_color(Vec3 c) {
    auto f = [](float v) { return is_finite(v) ? std::max(v, 0.f) : 0.f; };
    return {f(c.x), f(c.y), f(c.z)};
}

}  // namespace

Material make_material(const MaterialDesc& in) {
    Material m;
    m.desc = in;
    MaterialDesc& d = m.desc;
    d.base_color = sanitize_color(d.base_color);
    d.base_color = vmin(d.base_color, Vec3(1.f));
    d.specular_tint = vmin(sanitize_color(d.specular_tint), Vec3(1.f));
    d.emission = sanitize_color(d.emission);
    d.metallic = sanitize_unit(d.metallic, 0.f);
    d.roughness = sanitize_unit(d.roughness, 0.5f);
    d.specular_ior_level = is_finite(d.specular_ior_level) ? std::max(d.specular_ior_level, 0.f) : 0.5f;
    d.ior = (is_finite(d.ior) && d.ior >= 1.f) ? d.ior : 1.5f;
    d.diffuse_roughness = sanitize_unit(d.diffuse_roughness, 0.f);
    // Mix weights in [0, 1] (a Mix Shader's); an Add Shader's are 1 and 1.
    d.diffuse_weight = sanitize_unit(d.diffuse_weight, 1.f);
    d.glossy_weight = sanitize_unit(d.glossy_weight, 0.f);
    d.glossy_color = vmin(sanitize_color(d.glossy_color), Vec3(1.f));
    const bool no_metal = d.kind == MaterialKind::Diffuse || has_glossy_node(d.kind);
    if (no_metal) d.metallic = 0.f;
    if (d.kind == MaterialKind::Glossy) d.diffuse_roughness = 0.f;  // no diffuse lobe
    m.emissive = !is_black(d.emission);
    m.has_bsdf = d.kind != MaterialKind::Emission;
    m.alpha = std::max(d.roughness * d.roughness, k_min_alpha);

    // Specular IOR Level rescales F0 = ((eta-1)/(eta+1))^2 by 2*level (Blender 4.x).
    const float f0_phys = sqr((d.ior - 1.f) / (d.ior + 1.f));
    const float f0 = clampf(f0_phys * 2.f * d.specular_ior_level, 0.f, 0.9999f);
    const float sf0 = std::sqrt(f0);
    m.eta = (1.f + sf0) / (1.f - sf0);

    // Textured inputs: the texture ids are checked against the scene's table by Scene::commit().
    if (no_metal) d.metallic_tex.texture = -1;  // no such input
    if (d.kind == MaterialKind::Emission)
        d.base_color_tex = d.roughness_tex = d.metallic_tex = d.normal_tex = TextureRef();
    if (!std::isfinite(d.normal_strength) || d.normal_strength < 0.f) d.normal_strength = 0.f;
    d.alpha = std::isfinite(d.alpha) ? clampf(d.alpha, 0.f, 1.f) : 1.f;
    m.alpha_tested = m.has_bsdf && !m.emissive && (d.alpha < 1.f || d.alpha_tex.active());
    m.textured = d.base_color_tex.active() || d.roughness_tex.active() || d.metallic_tex.active();
    m.emission_textured = m.emissive && d.emission_tex.active();

    // Oren-Nayar (Cycles' bsdf_oren_nayar_setup): sigma below 1e-5 is Lambert there too.
    if (m.has_bsdf && d.diffuse_roughness >= 1e-5f &&
        (d.kind == MaterialKind::Diffuse || d.kind == MaterialKind::Principled ||
         d.kind == MaterialKind::DiffuseGlossy)) {
        const float sigma = d.diffuse_roughness;
        m.on_a = 1.f / (k_pi + sigma * (0.5f * k_pi - 2.f / 3.f));
        m.on_b = sigma * m.on_a;
    }

    const bool glossy = has_glossy_node(d.kind);
    if (m.has_bsdf && has_microfacet_lobe(d.kind)) {
        const float eta = m.eta;
        fill_albedo_tables(m.alpha, eta, m.dielectric_albedo, m.ggx_albedo);
        if (d.roughness_tex.active()) {
            const GgxRoughRows& ggx = ggx_rough_rows();
            m.rough_tables.resize(size_t(2 * k_albedo_table_size * k_rough_nodes));
            for (int r = 0; r < k_rough_nodes; ++r) {
                const float rough = float(r) / float(k_rough_nodes - 1);
                const float alpha = std::max(rough * rough, k_min_alpha);
                float* row = m.rough_tables.data() + size_t(r) * 2 * k_albedo_table_size;
                const float* ggx_row = ggx.rows.data() + size_t(r) * k_albedo_table_size;
                for (int i = 0; i < k_albedo_table_size; ++i) {
                    // Glossy nodes have no dielectric layer: their rows stay zero.
                    row[i] = glossy ? 0.f : lobe_albedo(alpha, table_coord(i), [eta](float c) {
                        return fresnel_dielectric(c, eta);
                    });
                    row[k_albedo_table_size + i] = ggx_row[i];
                }
            }
        }
        m.ggx_albedo_avg = float(table_average([&m](int i, double) { return double(m.ggx_albedo[i]); }));
        m.dielectric_fresnel_avg =
            float(table_average([eta](int, double x) { return double(fresnel_dielectric(float(x * x), eta)); }));
    }
    return m;
}

Bsdf::Bsdf(const Material& m, Vec3 wo, Vec3 n_shading, Vec3 n_geom, Vec3 n_base)
    : m_mat(&m),
      m_base(m.desc.base_color),
      m_alpha(m.alpha),
      m_metallic(m.desc.metallic),
      m_rough(m.desc.roughness),
      m_ng(n_geom) {
    if (!m.has_bsdf || !init_frame(wo, n_shading)) return;
    init_bump(n_shading, n_base);
    if (has_microfacet_lobe(m.desc.kind)) {
        m_e_ggx = table_lookup(m.ggx_albedo, m_wo_local.z);
        m_e_diel = table_lookup(m.dielectric_albedo, m_wo_local.z);
    }
    init_weights();
    init_target_weights();
}

Bsdf::Bsdf(const Material& m, const ShadingInputs& in, Vec3 wo, Vec3 n_shading, Vec3 n_geom, Vec3 n_base)
    : m_mat(&m), m_ng(n_geom) {
    const MaterialDesc& d = m.desc;
    m_base = vmin(sanitize_color(in.base_color), Vec3(1.f));
    const float rough = sanitize_unit(in.roughness, d.roughness);
    m_metallic =
        (d.kind == MaterialKind::Diffuse || has_glossy_node(d.kind)) ? 0.f : sanitize_unit(in.metallic, d.metallic);
    m_alpha = std::max(rough * rough, k_min_alpha);
    m_rough = rough;
    if (!m.has_bsdf || !init_frame(wo, n_shading)) return;
    init_bump(n_shading, n_base);
    if (has_microfacet_lobe(d.kind)) {
        const float cos_o = m_wo_local.z;
        if (m.rough_tables.size() == size_t(2 * k_albedo_table_size * k_rough_nodes)) {
            // Linear in roughness between the two nearest tabulated roughness values.
            const float x = rough * float(k_rough_nodes - 1);
            const int i0 = std::clamp(int(x), 0, k_rough_nodes - 2);
            const float f = clampf(x - float(i0), 0.f, 1.f);
            const float* r0 = m.rough_tables.data() + size_t(i0) * 2 * k_albedo_table_size;
            const float* r1 = r0 + 2 * k_albedo_table_size;
            m_e_diel = table_lookup(r0, cos_o) * (1.f - f) + table_lookup(r1, cos_o) * f;
            m_e_ggx = table_lookup(r0 + k_albedo_table_size, cos_o) * (1.f - f) +
                      table_lookup(r1 + k_albedo_table_size, cos_o) * f;
        } else {
            m_e_ggx = table_lookup(m.ggx_albedo, cos_o);
            m_e_diel = table_lookup(m.dielectric_albedo, cos_o);
        }
    }
    init_weights();
    init_target_weights();
}

namespace {

// Cycles' ensure_valid_specular_reflection (kernel/closure/bsdf_util.h): when the mirror
// reflection of wo about the shading normal n would point below the geometric surface, n is
// turned towards ng just enough that it clears it (by min(0.9 cos_o_geometric, 0.01)). Used
// for the glossy lobes only; the diffuse lobe keeps n.
Vec3 valid_specular_normal(Vec3 ng, Vec3 wo, Vec3 n) {
    const Vec3 r = n * (2.f * dot(n, wo)) - wo;
    const float iz = dot(wo, ng);
    const float threshold = std::min(0.9f * iz, 0.01f);
    if (dot(ng, r) >= threshold) return n;
    // Frame with ng as z and n in the x-z plane; solve 4a z^4 - 2b z^2 + c = 0 for n'.z (the one
    // root of the unsquared equation, chosen by the sign of wo.x).
    const Vec3 x = safe_normalize(n - ng * dot(n, ng), n);
    const float ix = dot(wo, x);
    const float a = ix * ix + iz * iz;
    const float b = 2.f * (a + iz * threshold);
    const float c = (threshold + iz) * (threshold + iz);
    if (!(a > 0.f)) return n;
    const float disc = safe_sqrt(b * b - 4.f * a * c);
    const float nz2 = ix < 0.f ? 0.25f * (b + disc) / a : 0.25f * (b - disc) / a;
    const Vec3 out = x * safe_sqrt(1.f - nz2) + ng * safe_sqrt(nz2);
    return is_finite(out) ? safe_normalize(out, n) : n;
}

}  // namespace

bool Bsdf::init_frame(Vec3 wo, Vec3 n_shading) {
    // Cycles' convention (closure/bsdf_diffuse.h, bsdf_microfacet.h, svm/closure.h): the diffuse
    // lobe uses the shading normal as it is, also where it faces away from the viewer
    // (silhouettes of smooth meshes), and never looks at wo; the glossy lobes use it turned
    // towards ng where its mirror direction would leave the surface (Principled's default
    // "Bump Map Correction"), and are zero for wo below that (init_weights). No fallback to ng:
    // that lit a smooth mesh's silhouettes with the flat facet's cosine, unlike Cycles.
    m_frame = Frame::from_normal(n_shading);
    const bool same = n_shading.x == m_ng.x && n_shading.y == m_ng.y && n_shading.z == m_ng.z;
    const Vec3 n_spec =
        (has_microfacet_lobe(m_mat->desc.kind) && !same) ? valid_specular_normal(m_ng, wo, n_shading) : n_shading;
    m_spec_frame = Frame::from_normal(n_spec);
    m_wo_local = m_spec_frame.to_local(wo);
    m_wo = wo;
    return is_finite(m_wo_local) && is_finite(m_frame.n);
}

void Bsdf::init_weights() {
    const MaterialDesc& d = m_mat->desc;
    m_w_dielectric = 0.f;
    m_w_metal = 0.f;
    m_metal_comp = Vec3(1.f);
    if (d.kind == MaterialKind::Diffuse) {
        m_w_diffuse = m_base;
        m_p_diffuse = 1.f;
        m_valid = !::restir::is_black(m_w_diffuse);
        init_oren_nayar();
        return;
    }
    if (d.kind == MaterialKind::Glossy) {
        // One GGX lobe with the colour as a constant Fresnel (Cycles' Glossy BSDF); zero for a
        // viewer below its normal, like every microfacet lobe there.
        m_w_diffuse = Vec3(0.f);
        m_p_diffuse = 0.f;
        if (!(m_wo_local.z > 0.f)) return;
        m_w_glossy = glossy_node_weight(m_base);
        m_valid = !::restir::is_black(m_w_glossy);
        return;
    }
    if (d.kind == MaterialKind::DiffuseGlossy) {
        // The two nodes' lobes side by side; the glossy one is zero for a viewer below its normal.
        m_w_diffuse = m_base * d.diffuse_weight;
        m_w_glossy = m_wo_local.z > 0.f ? glossy_node_weight(d.glossy_color) * d.glossy_weight : Vec3(0.f);
        const float diff_est = luminance(m_w_diffuse);
        const float spec_est = luminance(m_w_glossy) * m_e_ggx;
        const float tot = diff_est + spec_est;
        if (!(tot > 0.f)) return;
        m_p_diffuse = diff_est / tot;
        m_valid = true;
        init_oren_nayar();
        return;
    }
    if (!(m_wo_local.z > 0.f)) {
        // Viewer below the (corrected) glossy normal: Cycles' microfacet lobes are zero there
        // (cos_NI <= 0); the diffuse base keeps its layering weight at grazing incidence.
        m_w_dielectric = 0.f;
        m_w_metal = 0.f;
        m_w_diffuse = m_base * ((1.f - m_metallic) * std::max(0.f, 1.f - m_e_diel * luminance(d.specular_tint)));
        m_p_diffuse = 1.f;
        m_valid = !::restir::is_black(m_w_diffuse);
        init_oren_nayar();
        return;
    }
    const Vec3 f_metal_avg = m_base + (Vec3(1.f) - m_base) * (1.f / 21.f);
    const float e = std::max(m_e_ggx, 1e-3f);
    const float e_diel_ss = m_e_diel * luminance(d.specular_tint);  // lobe albedo, no compensation
    float e_diel;  // albedo that darkens the diffuse base (Cycles' layering weight)
    if (d.microfacet == MicrofacetModel::MultiGGX) {
        const float comp_diel = 1.f + m_mat->dielectric_fresnel_avg * luminance(d.specular_tint) * (1.f - e) / e;
        // Metal: Cycles' microfacet_ggx_preserve_energy per channel, 1 + F_ms (1 - E) / E with
        // F_ms = F_avg E_avg / (1 - F_avg (1 - E_avg)) (Kulla & Conty 2017): the bounces between
        // microfacets multiply the colour, so a coloured metal comes out more saturated. (A scalar
        // 1 + lum(F_avg) (1 - E) / E was up to 6 % bright in the blue of a (0.9, 0.9, 0.85) metal.)
        const float e_avg = glossy_e_avg();
        auto comp_metal = [&](float f) {
            const float f_ms = f * e_avg / std::max(1.f - f * (1.f - e_avg), 1e-6f);
            return 1.f + f_ms * (1.f - e) / e;
        };
        m_metal_comp = Vec3(comp_metal(f_metal_avg.x), comp_metal(f_metal_avg.y), comp_metal(f_metal_avg.z));
        e_diel = e_diel_ss * comp_diel;
        m_w_dielectric = (1.f - m_metallic) * comp_diel;
        m_w_metal = m_metallic;
    } else {
        // GGX: the lobes lose the compensation, but Cycles still darkens the diffuse base by its
        // albedo table for an energy-preserving lobe (bsdf_microfacet_estimate_albedo: the same
        // table for both distributions; for Multiscatter it is scaled by the Fresnel "darkening"
        // (1 + F_ms (1 - E) / E) / (1 / E), which GGX lacks). Undoing that scale from our
        // Multiscatter albedo E_ss (1 + F_ms (1 - E) / E) leaves E_ss / E.
        e_diel = e_diel_ss / e;
        m_w_dielectric = 1.f - m_metallic;
        m_w_metal = m_metallic;
    }
    m_w_diffuse = m_base * ((1.f - m_metallic) * std::max(0.f, 1.f - e_diel));
    const float spec_est = e_diel_ss * m_w_dielectric + m_w_metal * luminance(f_metal_avg * m_metal_comp) * m_e_ggx;
    const float diff_est = luminance(m_w_diffuse);
    const float tot = spec_est + diff_est;
    if (!(tot > 0.f)) return;
    m_p_diffuse = diff_est / tot;
    m_valid = true;
    init_oren_nayar();
}

void Bsdf::init_oren_nayar() {
    const Material& m = *m_mat;
    if (!(m.on_b > 0.f)) return;
    // Cycles' multiple-scattering term without its (1 - E(wi)) factor: Ems (1 - E(wo)), with
    // Ems from the base colour (not the layer weight) and E(mu) = a pi + b G(mu).
    const float e_avg = m.on_a * k_pi + ((2.f * k_pi - 5.6f) / 3.f) * m.on_b;
    const float nv = std::max(dot(m_frame.n, m_wo), 0.f);
    const float e_v = m.on_a * k_pi + m.on_b * oren_nayar_g(nv);
    auto ems = [e_avg](float c) {
        c = clampf(c, 0.f, 1.f);
        return k_inv_pi * c * c * (e_avg / (1.f - e_avg)) / (1.f - c * (1.f - e_avg));
    };
    m_on_ms = Vec3(ems(m_base.x), ems(m_base.y), ems(m_base.z)) * (1.f - e_v);
}

Vec3 Bsdf::glossy_node_weight(Vec3 color) const {
    if (m_mat->desc.microfacet != MicrofacetModel::MultiGGX) return color;
    const float e = std::max(m_e_ggx, 1e-3f);
    const float e_avg = glossy_e_avg();
    auto comp = [&](float c) {
        const float f_ms = c * e_avg / std::max(1.f - c * (1.f - e_avg), 1e-6f);
        return c * (1.f + f_ms * (1.f - e) / e);
    };
    return Vec3(comp(color.x), comp(color.y), comp(color.z));
}

float Bsdf::glossy_e_avg() const {
    const Material& m = *m_mat;
    if (m.rough_tables.empty()) return m.ggx_albedo_avg;
    const GgxRoughRows& ggx = ggx_rough_rows();
    const float x = clampf(m_rough, 0.f, 1.f) * float(k_rough_nodes - 1);
    const int i0 = std::clamp(int(x), 0, k_rough_nodes - 2);
    const float f = clampf(x - float(i0), 0.f, 1.f);
    return ggx.avg[i0] * (1.f - f) + ggx.avg[i0 + 1] * f;
}

// Cycles' bump shadowing term for the diffuse lobe on a normal-mapped point (kernel/closure/
// bsdf.h, after Conty Estevez et al., "A Microfacet-Based Shadowing Function to Solve the Bump
// Terminator Problem", Ray Tracing Gems ch. 12): no light from the other side of the unmapped
// normal than the mapped one says, else the GGX shadowing G1 of a microsurface with
// alpha^2 = tan^2(angle between the normals) / 8 at the light's cosine to the unmapped normal.
float Bsdf::bump_shadowing(Vec3 wi, Vec3 n) const {
    const float cos_si = dot(m_n_base, wi), cos_sn = dot(m_n_base, n), cos_ni = dot(n, wi);
    if (cos_si * cos_sn * cos_ni < 0.f) return 0.f;
    const float ci = std::fabs(cos_si);
    if (m_bump_alpha2 <= 0.f || ci >= 1.f) return 1.f;
    if (ci < 1e-6f) return 0.f;
    const float tan2_i = std::max(1.f / (ci * ci) - 1.f, 0.f);
    const float lambda = 0.5f * (std::sqrt(1.f + m_bump_alpha2 * tan2_i) - 1.f);
    return 1.f / (1.f + lambda);
}

void Bsdf::init_bump(Vec3 n_shading, Vec3 n_base) {
    m_bumped = !(::restir::is_black(n_base) ||
                 (n_base.x == n_shading.x && n_base.y == n_shading.y && n_base.z == n_shading.z)) &&
               is_finite(n_base);
    if (!m_bumped) return;
    m_n_base = n_base;
    const float cos_d = std::fabs(dot(n_shading, n_base));
    m_bump_alpha2 = cos_d >= 1.f ? 0.f : clampf(0.125f * (1.f / (cos_d * cos_d) - 1.f), 0.f, 1.f);
}

BsdfEval Bsdf::eval(Vec3 wi) const {
    BsdfEval r;
    if (!m_valid) return r;
    // Reflection only, judged by the shading normal: as in Cycles, evaluation does not test ng
    // (a light just below a smooth mesh's flat facet still lights it, where the shadow ray's
    // terminator offset lets it through, surface.h); sampling does (sample()).
    const float cos_d = dot(wi, m_frame.n);
    float pdf_diffuse = 0.f;
    if (cos_d > 0.f) {
        const Material& m = *m_mat;
        if (m.on_b > 0.f) {
            // Fujii's Oren-Nayar, as Cycles' bsdf_oren_nayar_get_intensity: the viewer's cosine is
            // clamped, not tested (a bumped normal may face away from it).
            const float nv = std::max(dot(m_frame.n, m_wo), 0.f);
            float t = dot(wi, m_wo) - cos_d * nv;
            if (t > 0.f) t /= std::max(cos_d, nv) + FLT_MIN;
            const float e_l = m.on_a * k_pi + m.on_b * oren_nayar_g(cos_d);
            r.diffuse = m_w_diffuse * (cos_d * (m.on_a + m.on_b * t)) + (m_w_diffuse * m_on_ms) * (cos_d * (1.f - e_l));
        } else {
            r.diffuse = m_w_diffuse * (cos_d * k_inv_pi);
        }
        pdf_diffuse = cosine_hemisphere_pdf_sa(cos_d);
        if (m_bumped) r.diffuse *= bump_shadowing(wi, m_frame.n);
    }
    float pdf_spec = 0.f;
    const MaterialDesc& d = m_mat->desc;
    const bool glossy = has_glossy_node(d.kind) && !::restir::is_black(m_w_glossy);
    if ((d.kind == MaterialKind::Principled && (m_w_dielectric > 0.f || m_w_metal > 0.f)) || glossy) {
        const Vec3 wil = m_spec_frame.to_local(wi);
        const Vec3 wol = m_wo_local;
        const float spec = wil.z > 0.f ? ggx_reflect_eval(m_alpha, wol, wil, &pdf_spec) : 0.f;
        // Cycles' bump shadowing term: a glossy lobe on a corrected normal gives nothing towards
        // directions on the other side of the shading normal (before any normal map) than the
        // lobe's normal says (its density stays, as there). (Cycles' sampling keeps the value of a
        // sampled direction there; both techniques drop it here: the silhouettes of smooth meshes
        // matched Cycles so, and normal-mapped glossy surfaces match it too.)
        const Vec3 ns = m_bumped ? m_n_base : m_frame.n;
        const bool crossing = dot(ns, wi) * dot(ns, m_spec_frame.n) * wil.z < 0.f;
        if (spec > 0.f && !crossing) {
            const Vec3 h = safe_normalize(wol + wil);
            const float woh = dot(wol, h);
            Vec3 s = m_w_glossy;  // zero unless a Glossy node
            if (m_w_dielectric > 0.f) s += d.specular_tint * (fresnel_dielectric(woh, m_mat->eta) * m_w_dielectric);
            if (m_w_metal > 0.f) s += fresnel_f82_tint(woh, m_base, d.specular_tint) * m_metal_comp * m_w_metal;
            r.specular = s * spec;
        }
    }
    r.pdf_sa = m_p_diffuse * pdf_diffuse + (1.f - m_p_diffuse) * pdf_spec;
    return r;
}

std::optional<BsdfSample> Bsdf::sample(Vec3 u) const {
    BsdfSample bs;
    if (!sample_into(u, bs)) return std::nullopt;
    return bs;
}

bool Bsdf::sample_into(Vec3 u, BsdfSample& out) const {
    if (!m_valid) return false;
    if (u.x < m_p_diffuse) {
        const Vec3 wil = sample_cosine_hemisphere({u.y, u.z});
        if (!(wil.z > 0.f)) return false;
        out.wi = safe_normalize(m_frame.to_world(wil), m_frame.n);
    } else {
        const Vec3 h = ggx_sample_vndf(m_alpha, m_wo_local, {u.y, u.z});
        const Vec3 wil = h * (2.f * dot(m_wo_local, h)) - m_wo_local;
        if (!(wil.z > 0.f)) return false;
        out.wi = safe_normalize(m_spec_frame.to_world(wil), m_spec_frame.n);
    }
    // Sampled directions into the geometry are lost, as in Cycles (the check against ng is made
    // when sampling only): the BSDF technique's density there is eval's pdf_sa nevertheless,
    // which is what the light technique's MIS weight uses in both renderers.
    if (!(dot(out.wi, m_ng) > 0.f)) return false;
    out.eval = eval(out.wi);
    return out.eval.pdf_sa > 0.f && is_finite(out.eval.pdf_sa);
}

void Bsdf::init_target_weights() {
    const Vec3 a = albedo();
    const float top = std::max(a.x, std::max(a.y, a.z));
    if (!(top > 0.f)) return;
    const float lo = 0.05f * top;
    m_target_w = Vec3(1.f / std::max(a.x, lo), 1.f / std::max(a.y, lo), 1.f / std::max(a.z, lo));
}

Vec3 Bsdf::albedo() const {
    const MaterialDesc& d = m_mat->desc;
    if (!m_mat->has_bsdf) return Vec3(0.f);
    if (!m_valid) return d.kind == MaterialKind::DiffuseGlossy ? m_base * d.diffuse_weight : m_base;
    if (d.kind == MaterialKind::Diffuse) return m_base;
    return vmin(diffuse_albedo() + glossy_albedo(), Vec3(1.f));  // Glossy: its glossy part only
}

Vec3 Bsdf::diffuse_albedo() const {
    if (!m_mat->has_bsdf) return Vec3(0.f);
    const MaterialKind kind = m_mat->desc.kind;
    if (!m_valid || kind == MaterialKind::Diffuse) {
        if (kind == MaterialKind::Glossy) return Vec3(0.f);
        return kind == MaterialKind::DiffuseGlossy ? m_base * m_mat->desc.diffuse_weight : m_base;
    }
    return m_w_diffuse;
}

Vec3 Bsdf::glossy_albedo() const {
    const MaterialDesc& d = m_mat->desc;
    if (!m_mat->has_bsdf || !m_valid || d.kind == MaterialKind::Diffuse) return Vec3(0.f);
    if (has_glossy_node(d.kind)) return m_w_glossy * m_e_ggx;
    return d.specular_tint * (m_e_diel * m_w_dielectric) + m_base * m_metal_comp * (m_w_metal * m_e_ggx);
}

}  // namespace restir
