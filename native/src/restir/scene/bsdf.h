// Materials and the BSDF subset that direct lighting needs: Lambert diffuse, and GGX microfacet
// reflection (Trowbridge-Reitz, height-correlated Smith masking, VNDF sampling after Heitz 2018)
// with dielectric or metallic (F82-tint, Hoffman 2023) Fresnel. This follows the structure of
// Blender's Principled BSDF v2 (4.x/5.x):
//   f = metallic * spec_metal + (1 - metallic) * (spec_dielectric + (1 - E_spec(wo)) * diffuse)
// where E_spec(wo) is the directional albedo of the dielectric specular layer, which Cycles uses
// to darken the diffuse base ("layering weight"). We tabulate E_spec per material by numerical
// integration of our own lobe at commit time.
//
// The Glossy BSDF node (MaterialKind::Glossy) is the same GGX reflection lobe with Cycles'
// "no Fresnel" weighting, f = colour * D G2 / (4 cos_o cos_i), and for Multiscatter GGX the
// compensation 1 + F_ms (1 - E) / E with F_ms = c E_avg / (1 - c (1 - E_avg)) per channel
// (Cycles' microfacet_ggx_preserve_energy with a constant Fresnel c = colour).
//
// A Mix or Add Shader of a Diffuse and a Glossy BSDF node (MaterialKind::DiffuseGlossy) is their
// weighted sum, f = diffuse_weight * diffuse(base_color) + glossy_weight * glossy(glossy_color),
// each lobe exactly as its own node (the Glossy's compensation from its own colour, not from the
// weighted one: it is not linear in the colour); lobes are sampled by their albedo estimates.
//
// Diffuse roughness (Diffuse BSDF Roughness, Principled Diffuse Roughness) turns the Lambert
// lobe into Cycles' Oren-Nayar: Fujii's improved model, A + B t with t = max(0, cos phi) sin
// tan, plus the OpenPBR energy-preserving multiple-scattering term Ems (1 - E(wo)) (1 - E(wi)),
// so that a white surface keeps its energy at every roughness. Sampled cosine-weighted.
//
// Deviations: no transmission, subsurface, sheen, coat or anisotropy (they need more than direct
// light or are out of scope); the Glossy node's Beckmann and Ashikhmin-Shirley are rendered as GGX
// (the exporter warns). Cycles' default "Multiscatter GGX" is approximated by a single-
// scattering lobe scaled by 1 + F_avg (1 - E) / E (energy compensation, Kulla & Conty 2017).
// MicrofacetModel::GGX (Principled "GGX", Blender 2.8-3.x files) drops that scale on the glossy
// lobes, and darkens the diffuse base by E_ss / E (dielectric lobe albedo over the F = 1 albedo)
// instead of E_ss times the compensation: Cycles' layering weight reads one albedo table made for
// an energy-preserving lobe whatever the distribution (bsdf_microfacet_estimate_albedo), so a
// rough white GGX dielectric reflects less than it receives (0.972 at roughness 1 in Cycles).
// Because both the layering weight and the compensation depend on wo only, the full Principled
// BSDF is not reciprocal, exactly as in Cycles; each lobe on its own is.
//
// Textured inputs (texture.h): base colour, roughness and metallic may vary per shading point
// (ShadingInputs). For a textured roughness the albedo tables are tabulated at k_rough_nodes
// roughness values at commit time and interpolated linearly in roughness (deviation from the
// per-material tables: < 1 % of the BSDF value, texture_test.cpp).
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include "restir/core/math.h"
#include "restir/scene/texture.h"

namespace restir {

enum class MaterialKind : uint32_t { Principled = 0, Diffuse = 1, Emission = 2, Glossy = 3, DiffuseGlossy = 4 };
enum class MicrofacetModel : uint32_t { MultiGGX = 0, GGX = 1 };

// Kinds with a GGX lobe (and so albedo tables, the corrected glossy normal) ...
inline bool has_microfacet_lobe(MaterialKind k) {
    return k == MaterialKind::Principled || k == MaterialKind::Glossy || k == MaterialKind::DiffuseGlossy;
}
// ... of a Glossy BSDF node: colour as a constant Fresnel, no dielectric layer, no metallic input.
inline bool has_glossy_node(MaterialKind k) { return k == MaterialKind::Glossy || k == MaterialKind::DiffuseGlossy; }

// What the exporter provides (all linear RGB).
struct MaterialDesc {
    MaterialKind kind = MaterialKind::Principled;
    MicrofacetModel microfacet = MicrofacetModel::MultiGGX;  // Principled / Glossy "Distribution" (see header)
    Vec3 base_color{0.8f, 0.8f, 0.8f};
    float metallic = 0.f;
    float roughness = 0.5f;
    float diffuse_roughness = 0.f;  // Oren-Nayar sigma of the diffuse lobe in [0, 1]; 0 = Lambert
    float ior = 1.5f;
    float specular_ior_level = 0.5f;  // Blender "Specular IOR Level": 0.5 keeps the physical F0
    Vec3 specular_tint{1.f, 1.f, 1.f};
    Vec3 emission{0.f, 0.f, 0.f};  // radiance, two-sided
    // DiffuseGlossy only: the Mix/Add weights of its two nodes (base_color, diffuse_roughness are
    // the Diffuse node's; glossy_color, roughness, microfacet the Glossy node's).
    float diffuse_weight = 1.f;
    float glossy_weight = 0.f;
    Vec3 glossy_color{1.f, 1.f, 1.f};
    // Image textures feeding the inputs above (texture = -1: the constant is used).
    TextureRef base_color_tex;  // replaces base_color (linear RGB, clamped to [0, 1])
    TextureRef roughness_tex;   // replaces roughness (clamped to [0, 1])
    // Multiplies `emission` (linear RGB, not clamped: an HDR image can emit above 1). The
    // exporter then sets `emission` to the strength (times any Mix weight).
    TextureRef emission_tex;
    TextureRef metallic_tex;  // replaces metallic (clamped to [0, 1]; Principled only)
    // Tangent-space normal map (a Normal Map node, Tangent Space, fed by an Image Texture): the
    // texture's RGB (Non-Color) is the normal in the mesh's MikkTSpace frame; normal_strength is
    // the node's Strength. Needs the mesh's corner tangents (render/surface.cpp).
    TextureRef normal_tex;
    float normal_strength = 1.f;
    // Principled Alpha (Cycles mixes the BSDF with a Transparent BSDF by it): a constant, or an
    // Image Texture (alpha_tex.channel 3 = the image's alpha, else as the scalar inputs). Camera,
    // BSDF and shadow rays pass such a surface with probability 1 - alpha (render/surface.cpp
    // surface_alpha, accel/ stochastic filter). Ignored on emissive materials.
    float alpha = 1.f;
    TextureRef alpha_tex;
};

constexpr int k_albedo_table_size = 32;
constexpr int k_rough_nodes = 17;  // roughness 0, 1/16, ..., 1 for textured-roughness tables

// The inputs a texture can drive, at one shading point.
struct ShadingInputs {
    Vec3 base_color;
    float roughness = 0.5f;
    float metallic = 0.f;
};

// Validated material with precomputed tables (see header comment).
struct Material {
    MaterialDesc desc;
    float alpha = 0.25f;   // GGX alpha = roughness^2, clamped to [k_min_alpha, 1]
    float eta = 1.5f;      // effective IOR after Specular IOR Level
    bool has_bsdf = true;  // false for pure Emission
    // Oren-Nayar coefficients of the diffuse lobe (on_b = 0: Lambert), from diffuse_roughness.
    float on_a = k_inv_pi, on_b = 0.f;
    bool emissive = false;
    // Directional albedo of the dielectric layer (with Fresnel and tint), over cos(theta_o).
    float dielectric_albedo[k_albedo_table_size] = {};
    // Directional albedo of the lobe with F = 1 and its cosine-weighted average (for MultiGGX).
    float ggx_albedo[k_albedo_table_size] = {};
    float ggx_albedo_avg = 1.f;
    float dielectric_fresnel_avg = 0.04f;
    // Any input textured: the shading point evaluates ShadingInputs (else desc's constants).
    bool textured = false;
    bool emission_textured = false;  // desc.emission_tex is active
    bool alpha_tested = false;       // alpha < 1 or textured, on a non-emissive BSDF
    // Textured roughness (Principled): per roughness node r / (k_rough_nodes - 1), the dielectric
    // then the F = 1 albedo table (2 * k_albedo_table_size floats per node); empty otherwise.
    std::vector<float> rough_tables;
};

constexpr float k_min_alpha = 1e-3f;

Material make_material(const MaterialDesc& d);

// BSDF at a shading point, in the local frame of the shading normal.
struct BsdfEval {
    Vec3 diffuse;   // f * |cos_i| of the diffuse lobe
    Vec3 specular;  // f * |cos_i| of the glossy lobes
    float pdf_sa = 0.f;
    Vec3 total() const { return diffuse + specular; }
};

struct BsdfSample {
    Vec3 wi;        // world space
    BsdfEval eval;  // value and pdf of the full mixture for wi
};

class Bsdf {
  public:
    // wo points away from the surface (towards the viewer). n_shading and n_geom are unit,
    // n_geom is flipped to wo's side by the caller. n_base: the shading normal before a normal
    // map (zero or equal to n_shading: no map), for Cycles' bump shadowing term (eval()).
    Bsdf(const Material& m, Vec3 wo, Vec3 n_shading, Vec3 n_geom, Vec3 n_base = Vec3(0.f));
    // The same with per-point inputs (a textured material; `in` is sanitised here).
    Bsdf(const Material& m, const ShadingInputs& in, Vec3 wo, Vec3 n_shading, Vec3 n_geom, Vec3 n_base = Vec3(0.f));

    bool is_black() const { return !m_valid; }
    BsdfEval eval(Vec3 wi) const;
    // u: three uniforms. Nothing when no direction was produced (pbrt-v4's BSDF::Sample_f).
    std::optional<BsdfSample> sample(Vec3 u) const;
    // Albedo for the denoising pass (Cycles: diffuse colour + specular albedo estimate).
    Vec3 albedo() const;
    // The two parts of albedo() before its clamp: the diffuse lobe's weight and the glossy lobes'
    // directional albedo (Cycles' Diffuse Color and Glossy Color passes).
    Vec3 diffuse_albedo() const;
    Vec3 glossy_albedo() const;
    // Per-channel weights that demodulate a contribution by this albedo before it becomes the
    // resampling target (render/session_internal.h eval_target): 1 / albedo, with a channel the
    // surface reflects less than 5 % of its strongest channel held at that 5 %.
    const Vec3& target_weights() const { return m_target_w; }
    Vec3 normal() const { return m_frame.n; }

  private:
    bool sample_into(Vec3 u, BsdfSample& out) const;  // sample()'s body
    void init_bump(Vec3 n_shading, Vec3 n_base);
    float bump_shadowing(Vec3 wi, Vec3 n) const;  // the diffuse lobe's, for a normal-mapped point
    bool init_frame(Vec3 wo, Vec3 n_shading);     // false: degenerate input
    void init_weights();                          // lobe weights from m_base, m_metallic, m_e_*
    void init_target_weights();                   // m_target_w from albedo()
    void init_oren_nayar();                       // m_on_ms (no-op for Lambert)
    float glossy_e_avg() const;                   // Glossy: E_avg at this point's roughness
    Vec3 glossy_node_weight(Vec3 color) const;    // the Glossy node's colour * compensation at wo

    const Material* m_mat;
    Vec3 m_base;            // base colour at this point
    float m_alpha = 0.25f;  // GGX alpha at this point
    float m_metallic = 0.f;
    float m_rough = 0.5f;  // roughness at this point (Glossy's E_avg with textured roughness)
    float m_e_ggx = 1.f;   // F = 1 directional albedo at wo
    float m_e_diel = 0.f;  // dielectric directional albedo at wo (table value, before tint)
    Frame m_frame;         // the shading normal's (diffuse lobe)
    Frame m_spec_frame;    // the glossy lobes' normal (turned towards ng where needed, init_frame)
    Vec3 m_ng;
    Vec3 m_n_base{0.f};  // the normal before a normal map (bump shadowing); m_bumped: it differs
    bool m_bumped = false;
    float m_bump_alpha2 = 0.f;  // the diffuse lobe's GGX shadowing roughness: tan^2(map, base) / 8
    Vec3 m_wo_local;            // wo in m_spec_frame
    bool m_valid = false;
    // Lobe weights at this wo.
    Vec3 m_w_diffuse;                // base_color * (1 - metallic) * (1 - E_dielectric(wo))
    float m_w_dielectric = 0.f;      // (1 - metallic) * energy compensation
    float m_w_metal = 0.f;           // metallic
    Vec3 m_metal_comp{1.f};          // the metal lobe's multiscatter compensation per channel
    float m_p_diffuse = 0.f;         // probability of sampling the diffuse lobe
    Vec3 m_target_w{1.f, 1.f, 1.f};  // target_weights()
    Vec3 m_w_glossy{0.f};            // Glossy, DiffuseGlossy: (weight *) colour * energy compensation, per channel
    Vec3 m_wo{0.f};                  // the viewer, world space (Oren-Nayar's azimuth term)
    Vec3 m_on_ms{0.f};               // Oren-Nayar multiple scattering Ems * (1 - E(wo)); 0 for Lambert
};

// Oren-Nayar building block (Cycles' bsdf_oren_nayar_G): E(mu) = a pi + b G(mu) is the lobe's
// single-scattering directional albedo without colour.
float oren_nayar_g(float cos_t);

// ---- Microfacet building blocks (exposed for the unit tests) -------------------------------------
float ggx_d(float alpha, float cos_h);
float ggx_lambda(float alpha, float cos_t);
float ggx_g1(float alpha, float cos_t);
float ggx_g2(float alpha, float cos_o, float cos_i);  // height-correlated
// Visible-normal sampling (Heitz 2018) in the local frame; wo.z > 0.
Vec3 ggx_sample_vndf(float alpha, Vec3 wo, Vec2 u);
float fresnel_dielectric(float cos_i, float eta);
Vec3 fresnel_f82_tint(float cos_i, Vec3 f0, Vec3 tint);

// Single-lobe evaluation (f * cos_i) and pdf (VNDF), local frame, for tests: F = 1.
float ggx_reflect_eval(float alpha, Vec3 wo, Vec3 wi, float* pdf);

}  // namespace restir
