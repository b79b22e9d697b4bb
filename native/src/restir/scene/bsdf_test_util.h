// Helpers shared by the BSDF tests (bsdf_test.cpp, bsdf_nodes_test.cpp): view directions, white
// materials, and the directional albedo by the BSDF's own sampling and by quadrature.
#pragma once

#include <cmath>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "restir/core/math.h"
#include "restir/core/rng.h"
#include "restir/core/sampling.h"
#include "restir/core/sanitize.h"
#include "restir/scene/bsdf.h"

#include "restir/core/chi2_test.h"

namespace restir {
namespace bsdf_test {

inline const Vec3 k_n(0.f, 0.f, 1.f);

inline Vec3 wo_at(float cos_o, float phi = 0.3f) {
    const float s = safe_sqrt(1.f - cos_o * cos_o);
    return {s * std::cos(phi), s * std::sin(phi), cos_o};
}

inline Vec3 reflect_z(Vec3 w) { return {-w.x, -w.y, w.z}; }

inline bool min_comp_nonneg(const BsdfEval& e) {
    for (int c = 0; c < 3; ++c)
        if (!(e.diffuse[c] >= 0.f) || !(e.specular[c] >= 0.f)) return false;
    return true;
}

inline MaterialDesc white(MaterialKind kind, float metallic, float roughness, MicrofacetModel model) {
    MaterialDesc d;
    d.kind = kind;
    d.base_color = Vec3(1.f);
    d.metallic = metallic;
    d.roughness = roughness;
    d.microfacet = model;
    d.specular_tint = Vec3(1.f);
    return d;
}

inline std::string describe(const MaterialDesc& d, float cos_o) {
    const char* kind = d.kind == MaterialKind::Diffuse  ? "Diffuse"
                       : d.kind == MaterialKind::Glossy ? "Glossy"
                                                        : "Principled";
    return std::string(kind) + " metallic " + std::to_string(d.metallic) + " roughness " + std::to_string(d.roughness) +
           " diffuse roughness " + std::to_string(d.diffuse_roughness) +
           (d.microfacet == MicrofacetModel::MultiGGX ? " MultiGGX" : " GGX") + " cos_o " + std::to_string(cos_o);
}

// Directional albedo int f cos dwi by the BSDF's own importance sampling (mean of eval / pdf).
inline double sampled_albedo(const Bsdf& b, int n, uint64_t seed, double* stderr_out) {
    Rng rng(seed, 1, 2);
    double s = 0.0, s2 = 0.0;
    for (int i = 0; i < n; ++i) {
        double v = 0.0;
        if (const std::optional<BsdfSample> bs = b.sample(Vec3(rng.uniform(), rng.uniform(), rng.uniform())))
            v = bs->eval.total().y / bs->eval.pdf_sa;
        s += v;
        s2 += v * v;
    }
    const double m = s / n;
    if (stderr_out) *stderr_out = std::sqrt(std::max(0.0, s2 / n - m * m) / n);
    return m;
}

// The same integral by deterministic quadrature over the upper hemisphere, so it does not depend on
// sample() or pdf at all. Rows uniform in s with t = 1 - cos = s^2 resolve peaks at the normal.
inline double quadrature_of(const std::function<double(Vec3)>& f, Vec3 /*peak*/) {
    test::SphericalGrid g;
    g.frame = Frame::from_normal(k_n);
    g.t_max = 1.0;
    g.n_t = 192;
    g.n_phi = 192;
    g.sub = 3;
    g.t_power = 2.0;
    double s = 0.0;
    for (double x : test::spherical_cell_probabilities(g, f)) s += x;
    return s;
}

inline double quadrature_albedo(const Bsdf& b, Vec3 wo) {
    return quadrature_of([&](Vec3 wi) { return double(b.eval(wi).total().y); }, reflect_z(wo));
}

}  // namespace bsdf_test
}  // namespace restir
