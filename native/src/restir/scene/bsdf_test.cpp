// Tests of scene/bsdf: white-furnace energy bounds (the BSDF's own sampling vs. quadrature, which
// also checks that sample/eval/pdf agree), reciprocity of each lobe, a chi-square test of sample()
// against eval().pdf_sa, Fresnel and microfacet building blocks, and no NaN/Inf at the extremes.
#include <gtest/gtest.h>

#include "restir/scene/bsdf_test_util.h"

namespace restir {
namespace {

using namespace bsdf_test;

// ---- white furnace --------------------------------------------------------------------------------------

TEST(BsdfFurnace, AlbedoAtMostOneAndSamplingAgreesWithQuadrature) {
    std::vector<MaterialDesc> mats;
    mats.push_back(white(MaterialKind::Diffuse, 0.f, 0.5f, MicrofacetModel::GGX));
    for (MicrofacetModel model : {MicrofacetModel::MultiGGX, MicrofacetModel::GGX})
        for (float metallic : {0.f, 0.5f, 1.f})
            for (float roughness : {0.f, 0.1f, 0.3f, 0.6f, 1.f})
                mats.push_back(white(MaterialKind::Principled, metallic, roughness, model));
    for (const MaterialDesc& d : mats) {
        const Material m = make_material(d);
        for (float cos_o : {1.f, 0.6f, 0.2f, 0.08f}) {
            const Vec3 wo = wo_at(cos_o);
            const Bsdf b(m, wo, k_n, k_n);
            ASSERT_FALSE(b.is_black()) << describe(d, cos_o);
            double se = 0.0;
            const double a = sampled_albedo(b, 40000, 5, &se);
            // MultiGGX compensation is fitted from a 32-entry table: allow it 1.5 % above one.
            const double tol =
                d.microfacet == MicrofacetModel::MultiGGX && d.kind == MaterialKind::Principled ? 0.015 : 0.003;
            EXPECT_LE(a, 1.0 + tol + 4.0 * se) << describe(d, cos_o) << ": albedo " << a << " +- " << se;
            if (d.kind == MaterialKind::Diffuse) {
                EXPECT_NEAR(a, 1.0, 1e-4) << describe(d, cos_o);
            }
            // Energy compensation should bring rough white metals close to one; the plain single-
            // scattering lobe loses energy at high roughness, more so at grazing angles.
            if (d.microfacet == MicrofacetModel::MultiGGX && d.metallic == 1.f && cos_o >= 0.2f) {
                EXPECT_GT(a, 0.97) << describe(d, cos_o) << ": multiscatter compensation too weak, albedo " << a;
            }
            if (d.microfacet == MicrofacetModel::GGX && d.metallic == 1.f && d.roughness == 1.f) {
                EXPECT_LT(a, 0.95) << describe(d, cos_o) << ": single scattering cannot keep all energy";
            }
            // White dielectric: diffuse base + specular coat = 1 (Cycles' layering with albedo scaling).
            if (d.metallic == 0.f && d.microfacet == MicrofacetModel::MultiGGX && cos_o >= 0.2f) {
                EXPECT_NEAR(a, 1.0, 0.03) << describe(d, cos_o);
            }
            if (d.roughness >= 0.3f) {
                const double q = quadrature_albedo(b, wo);
                EXPECT_NEAR(a, q, 4.0 * se + 0.01 * q)
                    << describe(d, cos_o) << ": sample()/pdf gives " << a << ", quadrature of eval() gives " << q;
            }
        }
    }
}

// At grazing view angles the dielectric layer's albedo E_spec(cos_o) changes fast; the 32-entry table,
// linear in cos_o, interpolates it from entries at cos 0.016 and 0.047, underestimates it in between,
// and the diffuse base, weighted by 1 - E_spec, then adds more than the coat took away: a white
// Principled dielectric reflects more than it receives.
TEST(BsdfFurnace, GrazingViewAnglesStayBelowOne) {
    for (MicrofacetModel model : {MicrofacetModel::GGX, MicrofacetModel::MultiGGX})
        for (float roughness : {0.f, 0.05f, 0.1f, 0.2f, 0.4f})
            for (float cos_o : {0.03f, 0.01f}) {
                const MaterialDesc d = white(MaterialKind::Principled, 0.f, roughness, model);
                const Material m = make_material(d);
                const Bsdf b(m, wo_at(cos_o), k_n, k_n);
                double se = 0.0;
                const double a = sampled_albedo(b, 40000, 8, &se);
                const double tol = model == MicrofacetModel::MultiGGX ? 0.015 : 0.003;
                EXPECT_LE(a, 1.0 + tol + 4.0 * se) << describe(d, cos_o) << ": albedo " << a << " +- " << se;
            }
}

TEST(BsdfFurnace, NonWhiteParametersStayBelowOne) {
    // Extreme IOR / Specular IOR Level / tint combinations.
    for (float ior : {1.f, 1.05f, 1.5f, 3.f})
        for (float level : {0.f, 0.5f, 1.f})
            for (float roughness : {0.05f, 0.5f}) {
                MaterialDesc d = white(MaterialKind::Principled, 0.f, roughness, MicrofacetModel::MultiGGX);
                d.ior = ior;
                d.specular_ior_level = level;
                const Material m = make_material(d);
                for (float cos_o : {0.9f, 0.1f}) {
                    const Bsdf b(m, wo_at(cos_o), k_n, k_n);
                    double se = 0.0;
                    const double a = sampled_albedo(b, 20000, 6, &se);
                    EXPECT_LE(a, 1.02 + 4.0 * se)
                        << "ior " << ior << " level " << level << " roughness " << roughness << " cos_o " << cos_o;
                    EXPECT_GT(a, 0.9) << "a white dielectric keeps almost all energy";
                }
            }
}

// Principled metallic = 1 with a black base colour is still a metal in Blender: F82-tint Fresnel with
// F0 = 0 reflects Schlick's (1 - cos)^5 at grazing angles. The Bsdf must not treat it as black.
TEST(BsdfFurnace, BlackMetalStillReflectsAtGrazingAngles) {
    MaterialDesc d = white(MaterialKind::Principled, 1.f, 0.4f, MicrofacetModel::GGX);
    d.base_color = Vec3(0.f);
    const Material m = make_material(d);
    const float cos_o = 0.1f;
    const Vec3 wo = wo_at(cos_o);
    // Reference: int D G2 / (4 cos_o) * F82(wo.h; F0 = 0, tint 1) dwi by quadrature of the building blocks.
    const double expected = quadrature_of(
        [&](Vec3 wi) {
            const double f = ggx_reflect_eval(m.alpha, wo, wi, nullptr);
            if (f <= 0.0) return 0.0;
            const Vec3 h = safe_normalize(wo + wi);
            return f * double(fresnel_f82_tint(dot(wo, h), Vec3(0.f), Vec3(1.f)).y);
        },
        reflect_z(wo));
    ASSERT_GT(expected, 0.05);
    const Bsdf b(m, wo, k_n, k_n);
    EXPECT_FALSE(b.is_black()) << "black metal treated as a black body";
    const double q = quadrature_albedo(b, wo);
    EXPECT_NEAR(q, expected, 0.02 * expected) << "grazing reflectance of a black metal";
}

// Principled distribution GGX (Blender 2.8-3.x files): the lobes lose the energy compensation, and the diffuse
// base is darkened by E_ss / E (E_ss: dielectric lobe albedo, E: F = 1 albedo), as Cycles does with its
// energy-preserving albedo table (bsdf.cpp, init_weights). Evaluated at albedo-table nodes cos_o = (i / 31)^2,
// where the table lookup is exact. Cycles' white furnace (docs/testing.md fact 9, and the vs-Cycles scene
// mat_principled_ggx_furnace) shows a white GGX dielectric below one at high roughness.
TEST(BsdfDistribution, GgxDropsCompensationOnlyOnTheLobes) {
    const float roughness = 0.8f;
    for (int node : {12, 20, 31}) {
        const float cos_o = float(node * node) / float(31 * 31);
        const Vec3 wo = wo_at(cos_o);
        // White metal: F82-tint with F0 = 1 is F = 1, so the GGX lobe integrates to its F = 1 table.
        const Material metal_ggx = make_material(white(MaterialKind::Principled, 1.f, roughness, MicrofacetModel::GGX));
        const Material metal_ms =
            make_material(white(MaterialKind::Principled, 1.f, roughness, MicrofacetModel::MultiGGX));
        const double q_ggx = quadrature_albedo(Bsdf(metal_ggx, wo, k_n, k_n), wo);
        const double q_ms = quadrature_albedo(Bsdf(metal_ms, wo, k_n, k_n), wo);
        EXPECT_NEAR(q_ggx, metal_ggx.ggx_albedo[node], 0.01 * q_ggx) << "metal GGX vs its table, cos_o " << cos_o;
        EXPECT_LT(q_ggx, 0.93) << "single scattering at roughness 0.8 loses energy, cos_o " << cos_o;
        EXPECT_GT(q_ms, q_ggx + 0.05) << "Multiscatter must be brighter than GGX, cos_o " << cos_o;
        EXPECT_GT(q_ms, 0.97) << "Multiscatter white metal keeps its energy, cos_o " << cos_o;

        // White dielectric: the specular lobe integrates to the dielectric table (no compensation) and the
        // diffuse base gets 1 - E_ss / E.
        const Material diel_ggx = make_material(white(MaterialKind::Principled, 0.f, roughness, MicrofacetModel::GGX));
        const Material diel_ms =
            make_material(white(MaterialKind::Principled, 0.f, roughness, MicrofacetModel::MultiGGX));
        const Bsdf b_ggx(diel_ggx, wo, k_n, k_n), b_ms(diel_ms, wo, k_n, k_n);
        const double spec_ggx =
            quadrature_of([&](Vec3 wi) { return double(b_ggx.eval(wi).specular.y); }, reflect_z(wo));
        EXPECT_NEAR(spec_ggx, diel_ggx.dielectric_albedo[node], 0.01 * spec_ggx + 1e-4)
            << "dielectric GGX specular vs its table, cos_o " << cos_o;
        const double diff_expected = 1.0 - double(diel_ggx.dielectric_albedo[node]) / diel_ggx.ggx_albedo[node];
        for (Vec3 wi :
             {Vec3(0.f, 0.f, 1.f), safe_normalize(Vec3(0.5f, 0.2f, 0.7f)), safe_normalize(Vec3(-0.9f, 0.f, 0.2f))}) {
            const BsdfEval e_ggx = b_ggx.eval(wi), e_ms = b_ms.eval(wi);
            EXPECT_NEAR(e_ggx.diffuse.y, diff_expected * wi.z * k_inv_pi, 1e-5) << "GGX diffuse base, cos_o " << cos_o;
            EXPECT_LT(e_ggx.diffuse.y, e_ms.diffuse.y) << "GGX darkens the base more, cos_o " << cos_o;
            EXPECT_LT(e_ggx.specular.y, e_ms.specular.y) << "GGX specular not below Multiscatter, cos_o " << cos_o;
        }
        const double a_ggx = quadrature_albedo(b_ggx, wo), a_ms = quadrature_albedo(b_ms, wo);
        EXPECT_LT(a_ggx, a_ms) << "white dielectric, cos_o " << cos_o;
        EXPECT_LT(a_ggx, 0.995) << "a rough white GGX dielectric loses energy, as in Cycles, cos_o " << cos_o;
        EXPECT_NEAR(a_ms, 1.0, 0.03) << "white dielectric Multiscatter, cos_o " << cos_o;
    }
}

// ---- reciprocity --------------------------------------------------------------------------------------------

// Each lobe on its own is reciprocal. The full Principled BSDF is deliberately NOT: the diffuse base is
// darkened by (1 - E_spec(wo)) and MultiGGX scales the specular lobe by a factor of wo only, both as in
// Cycles (the header says so). So only lobes, and combinations without wo-dependent weights, are tested.
TEST(BsdfReciprocity, GgxLobe) {
    Rng rng(11, 12, 13);
    for (float alpha : {0.01f, 0.1f, 0.5f, 1.f}) {
        for (int k = 0; k < 5000; ++k) {
            const Vec3 wo = sample_cosine_hemisphere(rng.uniform2()), wi = sample_cosine_hemisphere(rng.uniform2());
            if (wo.z < 1e-3f || wi.z < 1e-3f) continue;
            const double f_oi = ggx_reflect_eval(alpha, wo, wi, nullptr) / wi.z;
            const double f_io = ggx_reflect_eval(alpha, wi, wo, nullptr) / wo.z;
            ASSERT_NEAR(f_oi, f_io, 1e-4 * std::max(f_oi, 1e-3)) << "alpha " << alpha;
        }
    }
}

TEST(BsdfReciprocity, LambertAndSingleScatterLobesOfTheFullBsdf) {
    MaterialDesc diffuse = white(MaterialKind::Diffuse, 0.f, 0.5f, MicrofacetModel::GGX);
    diffuse.base_color = Vec3(0.3f, 0.6f, 0.9f);
    MaterialDesc metal = white(MaterialKind::Principled, 1.f, 0.35f, MicrofacetModel::GGX);
    metal.base_color = Vec3(0.9f, 0.6f, 0.2f);
    metal.specular_tint = Vec3(0.8f, 1.f, 0.7f);
    MaterialDesc dielectric = white(MaterialKind::Principled, 0.f, 0.35f, MicrofacetModel::GGX);
    const Material md = make_material(diffuse), mm = make_material(metal), mdl = make_material(dielectric);
    Rng rng(21, 22, 23);
    for (int k = 0; k < 3000; ++k) {
        const Vec3 wo = sample_cosine_hemisphere(rng.uniform2()), wi = sample_cosine_hemisphere(rng.uniform2());
        if (wo.z < 1e-2f || wi.z < 1e-2f) continue;
        // Lambert: f = base / pi both ways.
        const Vec3 a = Bsdf(md, wo, k_n, k_n).eval(wi).diffuse / wi.z,
                   b = Bsdf(md, wi, k_n, k_n).eval(wo).diffuse / wo.z;
        ASSERT_NEAR(a.z, b.z, 1e-5f);
        ASSERT_NEAR(a.z, 0.9f / k_pi, 1e-5f);
        // Metallic single-scatter GGX with F82 tint: f(wo, wi) = f(wi, wo) per channel.
        const Vec3 c = Bsdf(mm, wo, k_n, k_n).eval(wi).specular / wi.z,
                   d = Bsdf(mm, wi, k_n, k_n).eval(wo).specular / wo.z;
        for (int ch = 0; ch < 3; ++ch) ASSERT_NEAR(c[ch], d[ch], 1e-4f * std::max(c[ch], 1e-2f));
        // Dielectric specular lobe alone (GGX model: no wo-dependent compensation).
        const Vec3 e = Bsdf(mdl, wo, k_n, k_n).eval(wi).specular / wi.z,
                   f = Bsdf(mdl, wi, k_n, k_n).eval(wo).specular / wo.z;
        ASSERT_NEAR(e.y, f.y, 1e-4f * std::max(e.y, 1e-2f));
    }
}

// ---- sample() density = eval().pdf_sa -----------------------------------------------------------------------

TEST(BsdfChi2, SampledDirectionsFollowEvalPdf) {
    struct Case {
        MaterialDesc d;
        float cos_o;
    };
    MaterialDesc tinted = white(MaterialKind::Principled, 0.f, 0.5f, MicrofacetModel::MultiGGX);
    tinted.base_color = Vec3(0.2f, 0.5f, 0.8f);
    const Case cases[] = {
        {white(MaterialKind::Diffuse, 0.f, 0.5f, MicrofacetModel::GGX), 0.5f},
        {tinted, 0.7f},
        {white(MaterialKind::Principled, 1.f, 0.3f, MicrofacetModel::MultiGGX), 0.4f},
        {white(MaterialKind::Principled, 0.5f, 0.15f, MicrofacetModel::GGX), 0.9f},
        {white(MaterialKind::Principled, 1.f, 0.6f, MicrofacetModel::GGX), 0.1f},
    };
    uint64_t seed = 300;
    for (const Case& c : cases) {
        const Material m = make_material(c.d);
        const Vec3 wo = wo_at(c.cos_o);
        const Bsdf b(m, wo, k_n, k_n);
        test::SphericalGrid g;
        g.frame = Frame::from_normal(safe_normalize(reflect_z(wo)));
        g.t_max = 2.0;
        g.n_t = 64;
        g.n_phi = 64;
        g.sub = 12;
        g.t_power = 2.0;  // rows of t ~ 1e-3 at the mirror direction
        const uint64_t n = 500000;
        const test::Chi2Outcome r = test::spherical_chi2(
            g,
            [&](Rng& rng, Vec3& d) {
                const std::optional<BsdfSample> sampled = b.sample(Vec3(rng.uniform(), rng.uniform(), rng.uniform()));
                if (!sampled) return false;
                const BsdfSample& bs = *sampled;
                d = bs.wi;
                return true;
            },
            [&](Vec3 wi) { return double(b.eval(wi).pdf_sa); }, n, ++seed, nullptr, 5e-5 * double(n));
        EXPECT_TRUE(r.pass) << describe(c.d, c.cos_o) << ": " << r.message;
    }
}

TEST(BsdfSampling, SampleReturnsEvalOfItsDirection) {
    const Material m = make_material(white(MaterialKind::Principled, 0.3f, 0.4f, MicrofacetModel::MultiGGX));
    const Vec3 wo = wo_at(0.6f);
    const Bsdf b(m, wo, k_n, k_n);
    Rng rng(31, 32, 33);
    for (int k = 0; k < 2000; ++k) {
        const std::optional<BsdfSample> sampled = b.sample(Vec3(rng.uniform(), rng.uniform(), rng.uniform()));
        if (!sampled) continue;
        const BsdfSample& bs = *sampled;
        const BsdfEval e = b.eval(bs.wi);
        ASSERT_FLOAT_EQ(e.pdf_sa, bs.eval.pdf_sa);
        ASSERT_FLOAT_EQ(e.total().y, bs.eval.total().y);
        ASSERT_NEAR(length(bs.wi), 1.f, 1e-5f);
        ASSERT_GT(bs.wi.z, 0.f);
    }
}

// ---- Smooth shading normals: Cycles' conventions ---------------------------------------------------------------

// A smooth normal tilted 30 degrees off the facet (a low-poly mesh near an edge).
const Vec3 k_tilted = safe_normalize(Vec3(std::sin(0.5236f), 0.f, std::cos(0.5236f)));

TEST(BsdfSmoothNormal, EvalJudgesByTheShadingNormalOnly) {
    // A light just below the flat facet but above the shading normal lights a diffuse surface
    // (Cycles' eval has no ng test; the shadow ray's terminator offset decides), by cos(ns, wi).
    const Material m = make_material(white(MaterialKind::Diffuse, 0.f, 0.5f, MicrofacetModel::GGX));
    const Bsdf b(m, wo_at(0.7f), k_tilted, k_n);
    const Vec3 wi = safe_normalize(Vec3(1.f, 0.f, -0.1f));
    ASSERT_LT(dot(wi, k_n), 0.f);
    const BsdfEval e = b.eval(wi);
    EXPECT_NEAR(e.diffuse.y, dot(wi, k_tilted) * k_inv_pi, 1e-6f);
    EXPECT_NEAR(e.pdf_sa, dot(wi, k_tilted) * k_inv_pi, 1e-6f);
    EXPECT_EQ(b.eval(safe_normalize(Vec3(-1.f, 0.f, 0.3f))).pdf_sa, 0.f);  // below the shading normal
}

TEST(BsdfSmoothNormal, DiffuseIgnoresAViewerBelowTheShadingNormal) {
    // At a smooth mesh's silhouette the shading normal faces away from the viewer: the diffuse
    // lobe is unchanged (it never reads wo), the glossy lobes are zero (cos_NI <= 0 in Cycles).
    const Vec3 wo_below = safe_normalize(Vec3(-1.f, 0.f, 0.2f));
    ASSERT_LT(dot(wo_below, k_tilted), 0.f);
    const Vec3 wi = safe_normalize(Vec3(0.3f, 0.2f, 1.f));
    const Material dif = make_material(white(MaterialKind::Diffuse, 0.f, 0.5f, MicrofacetModel::GGX));
    const BsdfEval above = Bsdf(dif, wo_at(0.8f), k_tilted, k_n).eval(wi);
    const BsdfEval below = Bsdf(dif, wo_below, k_tilted, k_n).eval(wi);
    EXPECT_FLOAT_EQ(below.diffuse.y, above.diffuse.y);
    EXPECT_GT(below.diffuse.y, 0.f);
    // The glossy lobes turn their normal towards ng until wo's mirror direction clears the
    // surface (Cycles' ensure_valid_specular_reflection): a metal still reflects, into directions
    // above ng, and gives nothing below the shading normal (the bump shadowing term).
    const Material metal = make_material(white(MaterialKind::Principled, 1.f, 0.3f, MicrofacetModel::MultiGGX));
    const Bsdf bm(metal, wo_below, k_tilted, k_n);
    ASSERT_FALSE(bm.is_black());
    Rng rng(61, 62, 63);
    int produced = 0;
    for (int k = 0; k < 4000; ++k) {
        const std::optional<BsdfSample> sampled = bm.sample(Vec3(rng.uniform(), rng.uniform(), rng.uniform()));
        if (!sampled) continue;
        const BsdfSample& bs = *sampled;
        ++produced;
        ASSERT_GT(dot(bs.wi, k_n), 0.f);
        if (dot(bs.wi, k_tilted) < 0.f) ASSERT_EQ(bs.eval.specular.y, 0.f);
    }
    EXPECT_GT(produced, 2000);
    const Vec3 mirror_ng = reflect_z(wo_below);  // wo's mirror about ng: the corrected lobe's side
    EXPECT_GT(bm.eval(safe_normalize(mirror_ng + Vec3(0.f, 0.f, 0.3f))).specular.y, 0.f);
    // A dielectric keeps its diffuse base there, under a finite corrected glossy layer.
    const Material plastic = make_material(white(MaterialKind::Principled, 0.f, 0.3f, MicrofacetModel::MultiGGX));
    const BsdfEval p = Bsdf(plastic, wo_below, k_tilted, k_n).eval(wi);
    EXPECT_GT(p.diffuse.y, 0.f);
    EXPECT_TRUE(is_finite(p.specular));
}

TEST(BsdfSmoothNormal, SamplesBelowTheFacetAreLostNotRedistributed) {
    // sample() drops directions below ng (Cycles: pdf 0) and keeps eval's density elsewhere:
    // chi-square against eval().pdf_sa restricted to ng's hemisphere, and the lost fraction
    // equals eval's probability below ng.
    for (const MaterialDesc& d : {white(MaterialKind::Diffuse, 0.f, 0.5f, MicrofacetModel::GGX),
                                  white(MaterialKind::Principled, 0.f, 0.4f, MicrofacetModel::MultiGGX)}) {
        const Material m = make_material(d);
        const Bsdf b(m, wo_at(0.6f, 3.1f), k_tilted, k_n);
        test::SphericalGrid g;
        g.frame = Frame::from_normal(k_tilted);
        g.t_max = 2.0;  // glossy samples about the corrected normal may leave ns' hemisphere
        g.n_t = 64;
        g.n_phi = 64;
        g.sub = 12;
        const uint64_t n = 400000;
        auto pdf_above = [&](Vec3 wi) { return dot(wi, k_n) > 0.f ? double(b.eval(wi).pdf_sa) : 0.0; };
        uint64_t produced = 0;
        const test::Chi2Outcome r = test::spherical_chi2(
            g,
            [&](Rng& rng, Vec3& dir) {
                const std::optional<BsdfSample> sampled = b.sample(Vec3(rng.uniform(), rng.uniform(), rng.uniform()));
                if (!sampled) return false;
                const BsdfSample& bs = *sampled;
                dir = bs.wi;
                ++produced;
                return true;
            },
            pdf_above, n, 900, nullptr, 5e-5 * double(n));
        EXPECT_TRUE(r.pass) << describe(d, 0.6f) << ": " << r.message;
        // Probability mass of eval's density below the facet, by stratified quadrature.
        double below = 0.0;
        const int k = 400;
        for (int i = 0; i < k; ++i)
            for (int j = 0; j < k; ++j) {
                const Vec3 wi = sample_uniform_sphere({(i + 0.5f) / k, (j + 0.5f) / k});
                if (dot(wi, k_n) <= 0.f) below += double(b.eval(wi).pdf_sa) * 4.0 * k_pi / (double(k) * k);
            }
        const double lost = 1.0 - double(produced) / double(n);
        EXPECT_GT(below, 0.01) << describe(d, 0.6f);
        EXPECT_NEAR(lost, below, 0.01) << describe(d, 0.6f);
    }
}

// ---- Fresnel and microfacet building blocks -------------------------------------------------------------------

TEST(Fresnel, DielectricKnownValues) {
    EXPECT_NEAR(fresnel_dielectric(1.f, 1.5f), 0.04f, 1e-6f);
    EXPECT_NEAR(fresnel_dielectric(1.f, 1.33f), std::pow((1.33f - 1.f) / 2.33f, 2.f), 1e-6f);
    EXPECT_NEAR(fresnel_dielectric(0.f, 1.5f), 1.f, 1e-6f);
    EXPECT_EQ(fresnel_dielectric(0.7f, 1.f), 0.f);
    // From outside (eta > 1) there is no total internal reflection: F < 1 for every cos > 0, increasing
    // towards grazing.
    float prev = 0.f;
    for (int i = 1000; i >= 1; --i) {
        const float c = i / 1000.f;
        const float f = fresnel_dielectric(c, 1.5f);
        ASSERT_LT(f, 1.f) << c;
        ASSERT_GE(f, prev - 1e-7f) << c;
        prev = f;
    }
    // Brewster angle: rp = 0, so F = rs^2 / 2.
    const float tb = std::atan(1.5f), cb = std::cos(tb);
    const float ct = std::sqrt(1.f - std::sin(tb) * std::sin(tb) / 2.25f);
    const float rs = (cb - 1.5f * ct) / (cb + 1.5f * ct);
    EXPECT_NEAR(fresnel_dielectric(cb, 1.5f), 0.5f * rs * rs, 1e-6f);
    EXPECT_TRUE(is_finite(fresnel_dielectric(-0.5f, 1.5f)));
    EXPECT_TRUE(is_finite(fresnel_dielectric(2.f, 1.5f)));
}

TEST(Fresnel, F82WithWhiteTintIsSchlick) {
    for (float f0 : {0.f, 0.04f, 0.5f, 0.95f, 1.f})
        for (int i = 0; i <= 100; ++i) {
            const float c = i / 100.f;
            const float schlick = f0 + (1.f - f0) * std::pow(1.f - c, 5.f);
            const Vec3 f = fresnel_f82_tint(c, Vec3(f0), Vec3(1.f));
            ASSERT_NEAR(f.x, schlick, 1e-5f) << "f0 " << f0 << " cos " << c;
        }
    // The tint is the reflectance at cos = 1/7 relative to Schlick (Hoffman 2023), F(1) = F0, F(0) = 1.
    const Vec3 f0(0.9f, 0.6f, 0.3f), tint(0.5f, 0.8f, 1.f);
    const float mu = 1.f / 7.f;
    const Vec3 at = fresnel_f82_tint(mu, f0, tint);
    for (int ch = 0; ch < 3; ++ch) {
        const float schlick = f0[ch] + (1.f - f0[ch]) * std::pow(1.f - mu, 5.f);
        EXPECT_NEAR(at[ch], tint[ch] * schlick, 1e-5f);
        EXPECT_NEAR(fresnel_f82_tint(1.f, f0, tint)[ch], f0[ch], 1e-6f);
        EXPECT_NEAR(fresnel_f82_tint(0.f, f0, tint)[ch], 1.f, 1e-6f);
    }
}

// int over the hemisphere of f(t) dOmega with f depending on cos = 1 - t only, resolved for peaks of
// width alpha^2 at t = 0 by a logarithmic grid in t.
double integrate_over_t(const std::function<double(double)>& f) {
    const int n = 200000;
    const double a = std::log(1e-14), b = 0.0;
    double s = f(0.5e-14) * 1e-14;
    for (int i = 0; i < n; ++i) {
        const double t0 = std::exp(a + (b - a) * i / n), t1 = std::exp(a + (b - a) * (i + 1) / n);
        s += f(0.5 * (t0 + t1)) * (t1 - t0);
    }
    return 2.0 * M_PI * s;
}

TEST(Microfacet, GgxDistributionIsNormalisedOverProjectedArea) {
    // alpha >= 0.01: below that the peak (t ~ alpha^2 / 2 = 5e-7 at the k_min_alpha floor) is only a
    // handful of float ulps of cos wide, and no float-argument D can be integrated this way.
    for (float alpha : {0.01f, 0.03f, 0.1f, 0.5f, 1.f}) {
        const double i = integrate_over_t([&](double t) { return double(ggx_d(alpha, float(1.0 - t))) * (1.0 - t); });
        EXPECT_NEAR(i, 1.0, 2e-3) << "alpha " << alpha;
    }
    EXPECT_EQ(ggx_d(0.5f, 0.f), 0.f);
    EXPECT_EQ(ggx_d(0.5f, -0.5f), 0.f);
}

TEST(Microfacet, VisibleNormalsAreNormalised) {
    // int G1(wo) max(0, wo.h) D(h) dh = cos(theta_o): Smith G1 is consistent with D (Heitz 2014).
    for (float alpha : {0.05f, 0.3f, 1.f})
        for (float cos_o : {1.f, 0.5f, 0.1f}) {
            const Vec3 wo = wo_at(cos_o, 0.f);
            test::SphericalGrid g;
            g.frame = Frame::from_normal(k_n);
            g.t_max = 1.0;
            g.n_t = 128;
            g.n_phi = 64;
            g.sub = 3;
            g.t_power = 3.0;
            const auto p = test::spherical_cell_probabilities(
                g, [&](Vec3 h) { return double(ggx_d(alpha, h.z)) * std::max(0.f, dot(wo, h)) * ggx_g1(alpha, wo.z); });
            double s = 0.0;
            for (double x : p) s += x;
            EXPECT_NEAR(s, cos_o, 0.01 * cos_o) << "alpha " << alpha << " cos_o " << cos_o;
        }
}

TEST(Microfacet, VndfSamplesAreUnitAndFacingTheViewer) {
    Rng rng(41, 42, 43);
    for (float alpha : {1e-3f, 0.2f, 1.f})
        for (float cos_o : {1.f, 0.5f, 1e-4f}) {
            const Vec3 wo = wo_at(cos_o);
            for (int k = 0; k < 2000; ++k) {
                const Vec3 h = ggx_sample_vndf(alpha, wo, rng.uniform2());
                ASSERT_NEAR(length(h), 1.f, 1e-5f);
                ASSERT_GT(h.z, 0.f);
                ASSERT_GE(dot(h, wo), -1e-5f) << "a back-facing microfacet was sampled";
            }
        }
}

// ---- no NaN / Inf at the extremes ------------------------------------------------------------------------

TEST(BsdfRobustness, ExtremeRoughnessGrazingAndFlippedNormals) {
    const float nan = std::numeric_limits<float>::quiet_NaN();
    std::vector<MaterialDesc> mats;
    for (MicrofacetModel model : {MicrofacetModel::MultiGGX, MicrofacetModel::GGX})
        for (float metallic : {0.f, 1.f})
            for (float roughness : {0.f, 1.f})
                mats.push_back(white(MaterialKind::Principled, metallic, roughness, model));
    mats.push_back(white(MaterialKind::Diffuse, 0.f, 0.f, MicrofacetModel::GGX));
    MaterialDesc bad = white(MaterialKind::Principled, nan, nan, MicrofacetModel::MultiGGX);
    bad.base_color = Vec3(nan, -1.f, 1e30f);
    bad.ior = nan;
    bad.specular_ior_level = -3.f;
    bad.specular_tint = Vec3(nan);
    mats.push_back(bad);
    MaterialDesc low_ior = white(MaterialKind::Principled, 0.f, 0.5f, MicrofacetModel::MultiGGX);
    low_ior.ior = 0.5f;
    mats.push_back(low_ior);

    struct Geometry {
        Vec3 wo, ns, ng;
        std::string name;
    };
    const Vec3 tilted = safe_normalize(Vec3(0.9f, 0.f, 0.3f));
    std::vector<Geometry> geos;
    for (float c : {1.f, 1e-3f, 1e-5f, 2e-6f, 1e-6f, 1e-7f, 0.f})
        geos.push_back({wo_at(c, 0.f), k_n, k_n, "cos_o " + std::to_string(c)});
    geos.push_back({safe_normalize(Vec3(-0.8f, 0.f, 0.2f)), tilted, k_n, "wo below the shading normal"});
    geos.push_back({wo_at(0.5f), safe_normalize(Vec3(0.f, 0.3f, 1.f)), k_n, "bumped shading normal"});
    geos.push_back({wo_at(0.5f), -k_n, k_n, "shading normal opposite"});

    for (const MaterialDesc& d : mats) {
        const Material m = make_material(d);
        ASSERT_TRUE(is_finite(m.alpha) && m.alpha > 0.f);
        ASSERT_TRUE(is_finite(m.eta) && m.eta >= 1.f);
        for (const Geometry& g : geos) {
            const Bsdf b(m, g.wo, g.ns, g.ng);
            const std::string what = describe(d, g.wo.z) + " / " + g.name;
            const Vec3 alb = b.albedo();
            ASSERT_TRUE(is_finite(alb)) << what;
            ASSERT_TRUE(alb.x >= 0.f && alb.y >= 0.f && alb.z >= 0.f && max_comp(alb) <= 1.f) << what;
            Rng rng(51, 52, 53);
            for (int k = 0; k < 500; ++k) {
                const Vec3 wi = sample_uniform_sphere(rng.uniform2());
                const BsdfEval e = b.eval(wi);
                ASSERT_TRUE(is_finite(e.diffuse) && is_finite(e.specular) && is_finite(e.pdf_sa)) << what;
                ASSERT_TRUE(e.pdf_sa >= 0.f && min_comp_nonneg(e)) << what;
                if (const std::optional<BsdfSample> sampled =
                        b.sample(Vec3(rng.uniform(), rng.uniform(), rng.uniform()))) {
                    const BsdfSample& bs = *sampled;
                    ASSERT_TRUE(is_finite(bs.wi) && is_finite(bs.eval.total())) << what;
                    ASSERT_TRUE(is_finite(bs.eval.pdf_sa) && bs.eval.pdf_sa > 0.f) << what;
                    ASSERT_TRUE(is_finite(bs.eval.total() / bs.eval.pdf_sa)) << what;
                    ASSERT_GT(dot(bs.wi, g.ng), 0.f) << what << ": sampled below the geometric surface";
                }
            }
        }
    }
}

// target_weights() demodulates by the albedo, flooring a channel at 5 % of the strongest; a black
// or invalid BSDF keeps unit weights (its contributions are zero anyway) and nothing is non-finite.
TEST(BsdfTargetWeights, InverseAlbedoWithAFloor) {
    MaterialDesc d = white(MaterialKind::Diffuse, 0.f, 0.5f, MicrofacetModel::MultiGGX);
    d.base_color = Vec3(0.8f, 0.02f, 0.2f);
    const Material red = make_material(d);
    const Vec3 w = Bsdf(red, wo_at(0.7f), k_n, k_n).target_weights();
    EXPECT_FLOAT_EQ(w.x, 1.f / 0.8f);
    EXPECT_FLOAT_EQ(w.y, 1.f / 0.04f);  // 0.02 held at 5 % of 0.8
    EXPECT_FLOAT_EQ(w.z, 1.f / 0.2f);

    d.base_color = Vec3(0.f);
    const Material black = make_material(d);
    const Vec3 wb = Bsdf(black, wo_at(0.7f), k_n, k_n).target_weights();
    EXPECT_EQ(wb.x, 1.f);
    EXPECT_EQ(wb.y, 1.f);
    EXPECT_EQ(wb.z, 1.f);

    MaterialDesc p = white(MaterialKind::Principled, 0.f, 0.3f, MicrofacetModel::MultiGGX);
    p.base_color = Vec3(0.9f, 0.f, 0.f);
    const Material glossy_red = make_material(p);
    for (float cos_o : {1.f, 0.5f, 1e-4f, -0.3f}) {
        const Vec3 wg = Bsdf(glossy_red, wo_at(cos_o), k_n, k_n).target_weights();
        EXPECT_TRUE(is_finite(wg) && wg.x > 0.f && wg.y > 0.f && wg.z > 0.f) << cos_o;
        // The white specular lobe lifts the green and blue albedo above the floor: weights stay
        // within 20x of each other.
        EXPECT_LE(std::max(wg.y, wg.z), 20.001f * wg.x) << cos_o;
    }
}

// The Diffuse Color and Glossy Color passes are the two parts of the albedo, and each lobe's
// colour weighs the light its lobe reflects: over a hemisphere of directions, the diffuse
// lobe's f cos integrates to its colour (the Lambertian's albedo).
TEST(BsdfPassColors, PartsOfTheAlbedo) {
    MaterialDesc p = white(MaterialKind::Principled, 0.3f, 0.4f, MicrofacetModel::MultiGGX);
    p.base_color = Vec3(0.7f, 0.4f, 0.2f);
    const Material m = make_material(p);
    for (float cos_o : {1.f, 0.6f, 0.2f}) {
        const Bsdf b(m, wo_at(cos_o), k_n, k_n);
        const Vec3 d = b.diffuse_albedo(), g = b.glossy_albedo(), a = b.albedo();
        EXPECT_NEAR(a.x, std::min(1.f, d.x + g.x), 1e-6f);
        EXPECT_NEAR(a.z, std::min(1.f, d.z + g.z), 1e-6f);
        EXPECT_GT(g.x, 0.f);
        // Metallic 0.3: the diffuse weight is below (1 - metallic) * base.
        EXPECT_LE(d.x, 0.7f * 0.7f + 1e-6f);
        EXPECT_GT(d.x, 0.f);
        // Riemann sum of the diffuse lobe's f cos over the hemisphere = its colour.
        double sum = 0.0;
        const int n = 256;
        for (int i = 0; i < n; ++i)
            for (int j = 0; j < n; ++j) {
                const float ct = (i + 0.5f) / n, phi = 2.f * k_pi * (j + 0.5f) / n;
                const float st = std::sqrt(1.f - ct * ct);
                const BsdfEval e = b.eval(Vec3(st * std::cos(phi), st * std::sin(phi), ct));
                sum += double(e.diffuse.x) * (1.0 / n) * (2.0 * k_pi / n);  // d omega = d(cos) d phi
            }
        EXPECT_NEAR(sum, d.x, 0.01 * d.x) << cos_o;
    }
    MaterialDesc dd = white(MaterialKind::Diffuse, 0.f, 0.5f, MicrofacetModel::MultiGGX);
    dd.base_color = Vec3(0.3f, 0.6f, 0.9f);
    const Material diffuse = make_material(dd);
    const Bsdf b(diffuse, wo_at(0.8f), k_n, k_n);
    EXPECT_FLOAT_EQ(b.diffuse_albedo().y, 0.6f);
    EXPECT_EQ(b.glossy_albedo().y, 0.f);
}

}  // namespace
}  // namespace restir
