// Tests of the BSDFs of Blender's single-purpose nodes and their mixes (scene/bsdf): the Diffuse
// node's Oren-Nayar roughness, the Glossy node and Mix/Add of a Diffuse and a Glossy node; white
// furnace, reciprocity, chi-square of sample() against eval().pdf_sa, and the extremes.
#include <gtest/gtest.h>

#include "restir/scene/bsdf_test_util.h"

namespace restir {
namespace {

using namespace bsdf_test;

// ---- Oren-Nayar diffuse roughness (Cycles' Fujii model + energy-preserving multiple scattering) ----------------

MaterialDesc rough_diffuse(float sigma, Vec3 color = Vec3(1.f)) {
    MaterialDesc d = white(MaterialKind::Diffuse, 0.f, 0.5f, MicrofacetModel::MultiGGX);
    d.diffuse_roughness = sigma;
    d.base_color = color;
    return d;
}

// E(mu) = a pi + b G(mu) is the single-scattering lobe's directional albedo: checked against a
// quadrature of eval() for a dark colour, whose multiple-scattering term (~ colour^3) vanishes.
TEST(BsdfOrenNayar, GIsTheSingleScatteringAlbedo) {
    const float c = 1e-3f;
    for (float sigma : {0.25f, 1.f}) {
        const Material m = make_material(rough_diffuse(sigma, Vec3(c)));
        ASSERT_GT(m.on_b, 0.f);
        for (float cos_o : {1.f, 0.7f, 0.3f, 0.05f}) {
            const Bsdf b(m, wo_at(cos_o), k_n, k_n);
            const double q = quadrature_albedo(b, wo_at(cos_o)) / c;
            const double e = m.on_a * k_pi + m.on_b * oren_nayar_g(cos_o);
            EXPECT_NEAR(q, e, 2e-3 * e) << "sigma " << sigma << " cos_o " << cos_o;
        }
    }
    // The series branch below cos 1e-6 continues the closed form.
    EXPECT_NEAR(oren_nayar_g(0.99e-6f), oren_nayar_g(1.01e-6f), 1e-5f);
    EXPECT_NEAR(oren_nayar_g(1.f), 0.f, 1e-6f);
    for (float ct : {0.f, 1e-7f, 1e-3f, 0.5f, 1.f}) EXPECT_TRUE(std::isfinite(oren_nayar_g(ct))) << ct;
}

// White furnace: with the multiple-scattering term a white rough surface keeps its energy at
// every roughness and view angle (Cycles' E_avg is a fit, hence the 1.5 % band), and the
// BSDF's own sampling agrees with a quadrature of eval().
TEST(BsdfOrenNayar, WhiteFurnaceAndSamplingAgreeWithQuadrature) {
    std::vector<MaterialDesc> mats{rough_diffuse(0.5f), rough_diffuse(1.f)};
    MaterialDesc p = white(MaterialKind::Principled, 0.f, 0.5f, MicrofacetModel::MultiGGX);
    p.diffuse_roughness = 1.f;
    mats.push_back(p);
    for (const MaterialDesc& d : mats) {
        const Material m = make_material(d);
        for (float cos_o : {1.f, 0.6f, 0.2f, 0.05f}) {
            const Bsdf b(m, wo_at(cos_o), k_n, k_n);
            double se = 0.0;
            const double a = sampled_albedo(b, 40000, 9, &se);
            const double q = quadrature_albedo(b, wo_at(cos_o));
            EXPECT_NEAR(a, q, 4.0 * se + 2e-3) << describe(d, cos_o);
            if (d.kind == MaterialKind::Diffuse || cos_o >= 0.2f) {
                EXPECT_NEAR(q, 1.0, 0.03) << describe(d, cos_o);
            }
            EXPECT_LE(q, 1.015) << describe(d, cos_o);
        }
    }
}

// Every term of Fujii's model and of the multiple-scattering one is symmetric in (wo, wi).
TEST(BsdfOrenNayar, Reciprocal) {
    const Material m = make_material(rough_diffuse(0.8f, Vec3(0.3f, 0.6f, 0.9f)));
    Rng rng(41, 42, 43);
    for (int k = 0; k < 3000; ++k) {
        const Vec3 wo = sample_cosine_hemisphere(rng.uniform2()), wi = sample_cosine_hemisphere(rng.uniform2());
        if (wo.z < 1e-2f || wi.z < 1e-2f) continue;
        const Vec3 a = Bsdf(m, wo, k_n, k_n).eval(wi).diffuse / wi.z, b = Bsdf(m, wi, k_n, k_n).eval(wo).diffuse / wo.z;
        for (int ch = 0; ch < 3; ++ch) ASSERT_NEAR(a[ch], b[ch], 1e-5f * std::max(a[ch], 1e-2f));
    }
}

// Roughness 0 is Lambert exactly; a rough surface scatters back towards a grazing viewer more
// than forwards (the look Oren-Nayar exists for), and is flatter than Lambert.
TEST(BsdfOrenNayar, LambertAtZeroAndRetroReflectionWhenRough) {
    const Material lambert = make_material(rough_diffuse(0.f, Vec3(0.5f)));
    EXPECT_EQ(lambert.on_b, 0.f);
    const Vec3 wo = wo_at(0.3f, 0.f);
    const BsdfEval e = Bsdf(lambert, wo, k_n, k_n).eval(wo_at(0.6f, 1.f));
    EXPECT_FLOAT_EQ(e.diffuse.y, 0.5f * 0.6f * k_inv_pi);
    const Material rough = make_material(rough_diffuse(1.f, Vec3(0.5f)));
    const Bsdf b(rough, wo, k_n, k_n);
    const float back = b.eval(wo).diffuse.y, forward = b.eval(reflect_z(wo)).diffuse.y;
    EXPECT_GT(back, 1.5f * forward);
    EXPECT_FLOAT_EQ(b.eval(wo).pdf_sa, cosine_hemisphere_pdf_sa(wo.z));
    // Robust at the extremes: grazing, below the horizon, out-of-range roughness.
    for (float sigma : {-1.f, 1e-6f, 1.f, 7.f, std::numeric_limits<float>::quiet_NaN()}) {
        const Material m = make_material(rough_diffuse(sigma));
        for (float cos_o : {1.f, 1e-7f, -0.4f}) {
            const Bsdf bb(m, wo_at(cos_o), k_n, k_n);
            for (float cos_i : {1.f, 1e-7f, 0.f}) {
                const BsdfEval ev = bb.eval(wo_at(cos_i, 2.f));
                EXPECT_TRUE(is_finite(ev.diffuse) && min_comp_nonneg(ev) && is_finite(ev.pdf_sa)) << sigma;
            }
        }
    }
}

// ---- Glossy BSDF node: GGX with the colour as a constant Fresnel ----------------------------------------------

MaterialDesc glossy(float roughness, MicrofacetModel model, Vec3 color = Vec3(1.f)) {
    MaterialDesc d = white(MaterialKind::Glossy, 0.f, roughness, model);
    d.base_color = color;
    return d;
}

TEST(BsdfGlossy, WhiteFurnace) {
    for (MicrofacetModel model : {MicrofacetModel::MultiGGX, MicrofacetModel::GGX})
        for (float roughness : {0.1f, 0.3f, 0.6f, 1.f}) {
            const MaterialDesc d = glossy(roughness, model);
            const Material m = make_material(d);
            for (float cos_o : {1.f, 0.6f, 0.2f}) {
                const Bsdf b(m, wo_at(cos_o), k_n, k_n);
                ASSERT_FALSE(b.is_black()) << describe(d, cos_o);
                double se = 0.0;
                const double a = sampled_albedo(b, 40000, 13, &se);
                EXPECT_LE(a, 1.015 + 4.0 * se) << describe(d, cos_o);
                if (model == MicrofacetModel::MultiGGX) EXPECT_GT(a, 0.97) << describe(d, cos_o);
                if (model == MicrofacetModel::GGX && roughness == 1.f) EXPECT_LT(a, 0.95) << describe(d, cos_o);
                if (roughness >= 0.3f) {
                    const double q = quadrature_albedo(b, wo_at(cos_o));
                    EXPECT_NEAR(a, q, 4.0 * se + 0.01 * q) << describe(d, cos_o);
                }
                EXPECT_EQ(b.diffuse_albedo().y, 0.f);
                EXPECT_NEAR(b.glossy_albedo().y, model == MicrofacetModel::GGX ? a : a, 0.03) << describe(d, cos_o);
            }
        }
}

// Single-scatter Glossy of colour c is c times a white GGX metal (whose F82 Fresnel is then 1),
// and is linear in its colour; Multiscatter's compensation is not (1 + F_ms (1 - E) / E).
TEST(BsdfGlossy, GgxIsColourTimesWhiteMetalAndNoDiffuse) {
    const Vec3 c(0.9f, 0.5f, 0.1f);
    const Material g = make_material(glossy(0.4f, MicrofacetModel::GGX, c));
    const Material metal = make_material(white(MaterialKind::Principled, 1.f, 0.4f, MicrofacetModel::GGX));
    const Material gm = make_material(glossy(0.4f, MicrofacetModel::MultiGGX, c));
    const Vec3 wo = wo_at(0.5f);
    const Bsdf bg(g, wo, k_n, k_n), bm(metal, wo, k_n, k_n), bgm(gm, wo, k_n, k_n);
    Rng rng(51, 52, 53);
    for (int k = 0; k < 500; ++k) {
        const Vec3 wi = sample_cosine_hemisphere(rng.uniform2());
        const BsdfEval eg = bg.eval(wi), em = bm.eval(wi), egm = bgm.eval(wi);
        for (int ch = 0; ch < 3; ++ch) {
            ASSERT_NEAR(eg.specular[ch], c[ch] * em.specular[ch], 1e-5f * std::max(em.specular[ch], 1e-2f));
            ASSERT_GE(egm.specular[ch], eg.specular[ch]);  // compensation only adds
        }
        ASSERT_EQ(eg.diffuse.y, 0.f);
        ASSERT_NEAR(eg.pdf_sa, em.pdf_sa, 1e-5f * std::max(em.pdf_sa, 1.f));
    }
    // A viewer below the normal sees nothing, like every microfacet lobe in Cycles.
    EXPECT_TRUE(Bsdf(g, wo_at(-0.3f), k_n, k_n).is_black());
    EXPECT_TRUE(Bsdf(make_material(glossy(0.4f, MicrofacetModel::GGX, Vec3(0.f))), wo, k_n, k_n).is_black());
}

// Chi-square of sample() against eval().pdf_sa on a grid around the mirror direction of wo.
test::Chi2Outcome glossy_chi2(const Bsdf& b, Vec3 wo, uint64_t seed) {
    test::SphericalGrid grid;
    grid.frame = Frame::from_normal(safe_normalize(reflect_z(wo)));
    grid.t_max = 2.0;
    grid.n_t = 64;
    grid.n_phi = 64;
    grid.sub = 12;
    grid.t_power = 2.0;
    const uint64_t n = 500000;
    return test::spherical_chi2(
        grid,
        [&](Rng& rng, Vec3& dir) {
            const std::optional<BsdfSample> sampled = b.sample(Vec3(rng.uniform(), rng.uniform(), rng.uniform()));
            if (!sampled) return false;
            const BsdfSample& bs = *sampled;
            dir = bs.wi;
            return true;
        },
        [&](Vec3 wi) { return double(b.eval(wi).pdf_sa); }, n, seed, nullptr, 5e-5 * double(n));
}

TEST(BsdfGlossy, Chi2AndTexturedRoughnessMatchesConstant) {
    const MaterialDesc d = glossy(0.3f, MicrofacetModel::MultiGGX, Vec3(0.2f, 0.5f, 0.8f));
    const Material m = make_material(d);
    const Vec3 wo = wo_at(0.5f);
    const Bsdf b(m, wo, k_n, k_n);
    const test::Chi2Outcome r = glossy_chi2(b, wo, 777);
    EXPECT_TRUE(r.pass) << r.message;

    // Textured roughness at a tabulated node (0.5 = 8/16) gives the constant material's lobe,
    // including Multiscatter's E_avg.
    MaterialDesc t = glossy(0.9f, MicrofacetModel::MultiGGX, Vec3(0.7f, 0.6f, 0.5f));
    t.roughness_tex.texture = 0;
    const Material mt = make_material(t);
    ASSERT_FALSE(mt.rough_tables.empty());
    const Material mc = make_material(glossy(0.5f, MicrofacetModel::MultiGGX, Vec3(0.7f, 0.6f, 0.5f)));
    ShadingInputs in;
    in.base_color = Vec3(0.7f, 0.6f, 0.5f);
    in.roughness = 0.5f;
    const Bsdf bt(mt, in, wo, k_n, k_n), bc(mc, wo, k_n, k_n);
    Rng rng(61, 62, 63);
    for (int k = 0; k < 200; ++k) {
        const Vec3 wi = sample_cosine_hemisphere(rng.uniform2());
        const float a = bt.eval(wi).specular.x, c = bc.eval(wi).specular.x;
        ASSERT_NEAR(a, c, 0.01f * std::max(c, 1e-2f));
    }
}

// ---- Mix / Add of a Diffuse and a Glossy node ---------------------------------------------------------

MaterialDesc diffuse_glossy(float w_diffuse, Vec3 c_diffuse, float w_glossy, Vec3 c_glossy, float roughness,
                            MicrofacetModel model, float diffuse_roughness = 0.f) {
    MaterialDesc d = white(MaterialKind::DiffuseGlossy, 0.f, roughness, model);
    d.base_color = c_diffuse;
    d.diffuse_weight = w_diffuse;
    d.glossy_weight = w_glossy;
    d.glossy_color = c_glossy;
    d.diffuse_roughness = diffuse_roughness;
    return d;
}

// The mix is the weighted sum of the two nodes' own lobes, value by value, for both distributions,
// Lambert and Oren-Nayar, and a viewer below the glossy lobe's normal (only the diffuse one stays).
TEST(BsdfDiffuseGlossy, IsTheWeightedSumOfItsNodes) {
    const Vec3 cd(0.8f, 0.3f, 0.1f), cg(0.9f, 0.9f, 0.6f);
    for (MicrofacetModel model : {MicrofacetModel::MultiGGX, MicrofacetModel::GGX})
        for (float sigma : {0.f, 0.7f})
            for (float wd : {0.25f, 1.f}) {
                const float wg = wd == 1.f ? 1.f : 0.75f;  // Add (1, 1) and Mix (0.25, 0.75)
                const Material mix = make_material(diffuse_glossy(wd, cd, wg, cg, 0.35f, model, sigma));
                MaterialDesc dd = white(MaterialKind::Diffuse, 0.f, 0.5f, model);
                dd.base_color = cd;
                dd.diffuse_roughness = sigma;
                const Material diff = make_material(dd), glo = make_material(glossy(0.35f, model, cg));
                for (float cos_o : {0.9f, 0.4f, 0.1f}) {
                    const Vec3 wo = wo_at(cos_o);
                    const Bsdf bm(mix, wo, k_n, k_n), bd(diff, wo, k_n, k_n), bg(glo, wo, k_n, k_n);
                    Rng rng(71, 72, 73);
                    for (int k = 0; k < 300; ++k) {
                        const Vec3 wi = sample_cosine_hemisphere(rng.uniform2());
                        const BsdfEval em = bm.eval(wi), ed = bd.eval(wi), eg = bg.eval(wi);
                        for (int ch = 0; ch < 3; ++ch) {
                            ASSERT_NEAR(em.diffuse[ch], wd * ed.diffuse[ch], 1e-5f * std::max(ed.diffuse[ch], 1e-2f));
                            ASSERT_NEAR(em.specular[ch], wg * eg.specular[ch],
                                        1e-5f * std::max(eg.specular[ch], 1e-2f));
                        }
                    }
                    for (int ch = 0; ch < 3; ++ch) {
                        EXPECT_NEAR(bm.diffuse_albedo()[ch], wd * cd[ch], 1e-6f);
                        EXPECT_NEAR(bm.glossy_albedo()[ch], wg * bg.glossy_albedo()[ch], 1e-5f);
                    }
                }
                // Viewer below the surface: no glossy lobe; the diffuse one stays, as for the nodes.
                const Vec3 below = wo_at(-0.3f);
                const Bsdf bb(mix, below, k_n, k_n), bdb(diff, below, k_n, k_n);
                EXPECT_EQ(bb.glossy_albedo().y, 0.f);
                EXPECT_EQ(bb.is_black(), bdb.is_black());
            }
}

TEST(BsdfDiffuseGlossy, SamplingFollowsPdfAndAgreesWithQuadrature) {
    const Vec3 cd(0.7f, 0.5f, 0.3f), cg(0.95f, 0.8f, 0.5f);
    uint64_t seed = 900;
    for (float wd : {0.5f, 0.1f}) {
        const Material m = make_material(diffuse_glossy(wd, cd, 1.f - wd, cg, 0.3f, MicrofacetModel::MultiGGX, 0.5f));
        for (float cos_o : {0.8f, 0.3f}) {
            const Vec3 wo = wo_at(cos_o);
            const Bsdf b(m, wo, k_n, k_n);
            ASSERT_FALSE(b.is_black());
            const test::Chi2Outcome r = glossy_chi2(b, wo, ++seed);
            EXPECT_TRUE(r.pass) << "diffuse weight " << wd << " cos_o " << cos_o << ": " << r.message;
            double se = 0.0;
            const double a = sampled_albedo(b, 200000, ++seed, &se);
            const double q = quadrature_albedo(b, wo);
            EXPECT_NEAR(a, q, 4.0 * se + 0.003 * q) << "diffuse weight " << wd << " cos_o " << cos_o;
            // A mix of two energy-conserving nodes conserves energy.
            EXPECT_LE(q, 1.0);
        }
    }
}

TEST(BsdfDiffuseGlossy, WhiteMixFurnaceAndDegenerateWeights) {
    // Mix of a white Diffuse and a white Multiscatter Glossy at any factor: about one.
    for (float fac : {0.f, 0.3f, 0.7f, 1.f}) {
        const Material m =
            make_material(diffuse_glossy(1.f - fac, Vec3(1.f), fac, Vec3(1.f), 0.5f, MicrofacetModel::MultiGGX));
        const Vec3 wo = wo_at(0.6f);
        const double q = quadrature_albedo(Bsdf(m, wo, k_n, k_n), wo);
        EXPECT_NEAR(q, 1.0, 0.02) << "fac " << fac;
    }
    // Both weights zero: black; NaN and out-of-range weights are sanitised, never NaN.
    EXPECT_TRUE(Bsdf(make_material(diffuse_glossy(0.f, Vec3(1.f), 0.f, Vec3(1.f), 0.5f, MicrofacetModel::GGX)),
                     wo_at(0.5f), k_n, k_n)
                    .is_black());
    const float nan = std::numeric_limits<float>::quiet_NaN();
    MaterialDesc bad = diffuse_glossy(nan, Vec3(nan), 7.f, Vec3(-1.f, nan, 3.f), nan, MicrofacetModel::MultiGGX, nan);
    const Material mb = make_material(bad);
    EXPECT_TRUE(mb.desc.diffuse_weight >= 0.f && mb.desc.diffuse_weight <= 1.f);
    EXPECT_TRUE(mb.desc.glossy_weight >= 0.f && mb.desc.glossy_weight <= 1.f);
    const Bsdf b(mb, wo_at(0.5f), k_n, k_n);
    Rng rng(81, 82, 83);
    for (int k = 0; k < 200; ++k) {
        if (const std::optional<BsdfSample> sampled = b.sample(Vec3(rng.uniform(), rng.uniform(), rng.uniform()))) {
            const BsdfSample& bs = *sampled;
            ASSERT_TRUE(is_finite(bs.eval.total()) && is_finite(bs.eval.pdf_sa));
            ASSERT_TRUE(min_comp_nonneg(bs.eval));
        }
    }
    EXPECT_TRUE(is_finite(b.albedo()));
}

// ---- Bump shadowing (a normal-mapped point: the BSDF gets the normal before the map) ----------------

// The diffuse lobe on a mapped normal is Lambert about it times Cycles' bump shadowing term: the
// GGX G1 of alpha^2 = tan^2(d) / 8 (d: the angle between the normals) at the light's cosine to
// the unmapped normal, and nothing from the other side of the unmapped normal.
TEST(BsdfBumpShadowing, DiffuseIsShadowedByTheTiltOfTheMap) {
    const Material dif = make_material(white(MaterialKind::Diffuse, 0.f, 0.5f, MicrofacetModel::GGX));
    const float tilt = 0.5f;
    const Vec3 mapped = safe_normalize(Vec3(std::sin(tilt), 0.f, std::cos(tilt)));
    const Bsdf plain(dif, wo_at(0.8f), mapped, k_n);
    const Bsdf bumped(dif, wo_at(0.8f), mapped, k_n, k_n);
    const float alpha2 = 0.125f * (1.f / (std::cos(tilt) * std::cos(tilt)) - 1.f);
    for (const float theta : {0.1f, 0.6f, 1.1f, 1.45f}) {
        const Vec3 wi(std::sin(theta), 0.f, std::cos(theta));  // towards the tilt: lit in both
        const float tan2 = std::tan(theta) * std::tan(theta);
        const float g1 = 1.f / (1.f + 0.5f * (std::sqrt(1.f + alpha2 * tan2) - 1.f));
        EXPECT_NEAR(bumped.eval(wi).diffuse.y, plain.eval(wi).diffuse.y * g1, 1e-6f) << theta;
        EXPECT_LT(bumped.eval(wi).diffuse.y, plain.eval(wi).diffuse.y) << theta;
    }
    // Below the unmapped normal (z < 0) but above the mapped one: no light, as in Cycles.
    const Vec3 under = safe_normalize(Vec3(1.f, 0.f, -0.2f));
    ASSERT_GT(dot(under, mapped), 0.f);
    EXPECT_GT(plain.eval(under).diffuse.y, 0.f);
    EXPECT_EQ(bumped.eval(under).diffuse.y, 0.f);
    // No map (the base equal to the shading normal, or not given): the plain lobe.
    const Bsdf same(dif, wo_at(0.8f), mapped, k_n, mapped);
    const Vec3 wi = safe_normalize(Vec3(0.2f, 0.1f, 1.f));
    EXPECT_EQ(same.eval(wi).diffuse.y, plain.eval(wi).diffuse.y);
}

// Sampling and evaluation stay one estimator on a normal-mapped point: the sampled directions'
// values and densities are eval()'s, so the chi-square of sample() against pdf_sa holds.
TEST(BsdfBumpShadowing, SampledValuesAreEval) {
    const Material m = make_material(white(MaterialKind::Principled, 0.f, 0.3f, MicrofacetModel::MultiGGX));
    const Vec3 mapped = safe_normalize(Vec3(0.4f, -0.2f, 1.f));
    const Bsdf b(m, wo_at(0.6f), mapped, k_n, k_n);
    Rng rng(5, 6, 7);
    int n = 0;
    for (int k = 0; k < 2000; ++k) {
        const std::optional<BsdfSample> s = b.sample(Vec3(rng.uniform(), rng.uniform(), rng.uniform()));
        if (!s) continue;
        ++n;
        const BsdfEval e = b.eval(s->wi);
        EXPECT_EQ(s->eval.diffuse.y, e.diffuse.y);
        EXPECT_EQ(s->eval.specular.y, e.specular.y);
        EXPECT_EQ(s->eval.pdf_sa, e.pdf_sa);
    }
    EXPECT_GT(n, 1500);
}

}  // namespace
}  // namespace restir
