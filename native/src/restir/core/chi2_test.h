// Statistical test machinery shared by the sampler tests; defined in core/chi2_test.cpp.
// Test-only header (the *_test.cpp files are the only includers).
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "restir/core/math.h"
#include "restir/core/rng.h"

namespace restir::test {

struct Chi2Outcome {
    bool pass = false;
    double p_value = 0.0;
    double stat = 0.0;
    int dof = 0;
    std::string message;
};

// Pearson chi-square goodness of fit with cells of expected count < 5 pooled; Sidak-corrected level.
Chi2Outcome chi2_gof(const std::vector<double>& observed, const std::vector<double>& expected,
                     double zero_cell_allowance = 0.0);

// Cells around frame.n over t = 1 - cos(theta) in [0, t_max] (rows t = t_max s^t_power) and phi;
// sub x sub midpoint quadrature per cell.
struct SphericalGrid {
    restir::Frame frame;
    double t_max = 2.0;
    int n_t = 32;
    int n_phi = 64;
    int sub = 8;
    double t_power = 1.0;
};

Chi2Outcome spherical_chi2(const SphericalGrid& g, const std::function<bool(restir::Rng&, restir::Vec3&)>& sample,
                           const std::function<double(restir::Vec3)>& pdf, uint64_t n_samples, uint64_t seed,
                           double* pdf_integral = nullptr, double zero_cell_allowance = 0.0);
std::vector<double> spherical_cell_probabilities(const SphericalGrid& g,
                                                 const std::function<double(restir::Vec3)>& pdf);

}  // namespace restir::test
