// Statistical machinery shared by the sampler tests (sampling_test, light_test, bsdf_test and their siblings), and the
// tests of that machinery itself. Written for this project from the textbook definitions:
//   - Pearson's chi-square goodness-of-fit test with cells of expected count < 5 pooled (as pbrt-v4's
//     bsdfs_test and Mitsuba 3's chi2.py do), significance 0.01 with a Sidak correction over every
//     chi-square test this binary can run;
//   - the regularised upper incomplete gamma function Q(a, x) (series / continued fraction);
//   - a spherical chi-square test over (t = 1 - cos theta, phi) cells around an axis. In these
//     coordinates d(omega) = dt dphi exactly, so a cell's probability is a plain 2-D integral of the
//     solid-angle pdf, and t is computed from the tangential components so that cones of 1e-7 sr
//     are still resolved in float.
// Declarations: core/chi2_test.h.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <functional>
#include <numeric>
#include <string>
#include <vector>

#include "restir/core/chi2_test.h"
#include "restir/core/math.h"
#include "restir/core/rng.h"

namespace restir::test {

// Upper bound on the number of chi-square tests in this binary (every run of every *_test.cpp);
// the Sidak correction uses it, and a global check below fails if the binary runs more.
constexpr int k_max_chi2_tests = 160;
constexpr double k_chi2_alpha = 0.01;

std::atomic<int> g_chi2_tests_run{0};

double chi2_per_test_alpha() { return 1.0 - std::pow(1.0 - k_chi2_alpha, 1.0 / k_max_chi2_tests); }

// Regularised upper incomplete gamma Q(a, x) = Gamma(a, x) / Gamma(a).
double gamma_q(double a, double x) {
    if (!(x > 0.0)) return 1.0;
    const double log_prefix = -x + a * std::log(x) - std::lgamma(a);
    if (x < a + 1.0) {
        // P(a, x) by its power series: sum x^n / (a (a+1) ... (a+n)).
        double term = 1.0 / a, sum = term;
        for (int n = 1; n < 100000; ++n) {
            term *= x / (a + n);
            sum += term;
            if (std::fabs(term) < std::fabs(sum) * 1e-15) break;
        }
        return std::max(0.0, 1.0 - sum * std::exp(log_prefix));
    }
    // Q(a, x) by the continued fraction 1/(x+1-a- 1(1-a)/(x+3-a- 2(2-a)/(x+5-a- ...))),
    // evaluated with the modified Lentz method.
    const double tiny = 1e-300;
    double b = x + 1.0 - a, c = 1.0 / tiny, d = 1.0 / b, h = d;
    for (int i = 1; i < 100000; ++i) {
        const double an = -double(i) * (double(i) - a);
        b += 2.0;
        d = an * d + b;
        if (std::fabs(d) < tiny) d = tiny;
        c = b + an / c;
        if (std::fabs(c) < tiny) c = tiny;
        d = 1.0 / d;
        const double delta = d * c;
        h *= delta;
        if (std::fabs(delta - 1.0) < 1e-15) break;
    }
    return std::min(1.0, std::exp(log_prefix) * h);
}

double chi2_upper_tail(double stat, int dof) { return gamma_q(0.5 * dof, 0.5 * stat); }

// observed[i] samples fell in cell i whose expected count is expected[i]. Cells with expected count
// below 5 are pooled (smallest first) until each pooled cell reaches 5. Fails on samples in cells
// whose expected count is 0 (beyond `zero_cell_allowance` of them), on too few degrees of freedom,
// and when the p-value is below the Sidak-corrected level.
Chi2Outcome chi2_gof(const std::vector<double>& observed, const std::vector<double>& expected,
                     double zero_cell_allowance) {
    ++g_chi2_tests_run;
    Chi2Outcome out;
    const size_t n = observed.size();
    double in_zero = 0.0, total_obs = 0.0, total_exp = 0.0;
    std::vector<size_t> order;
    for (size_t i = 0; i < n; ++i) {
        total_obs += observed[i];
        total_exp += expected[i];
        if (expected[i] <= 0.0) {
            in_zero += observed[i];
        } else {
            order.push_back(i);
        }
    }
    if (in_zero > zero_cell_allowance) {
        out.message = std::to_string(in_zero) + " samples fell in cells of zero probability";
        return out;
    }
    std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return expected[a] < expected[b]; });
    double stat = 0.0, pool_obs = 0.0, pool_exp = 0.0;
    int cells = 0;
    for (size_t i : order) {
        if (expected[i] < 5.0 || pool_exp > 0.0) {
            pool_obs += observed[i];
            pool_exp += expected[i];
            if (pool_exp >= 5.0) {
                stat += (pool_obs - pool_exp) * (pool_obs - pool_exp) / pool_exp;
                ++cells;
                pool_obs = pool_exp = 0.0;
            }
            continue;
        }
        const double d = observed[i] - expected[i];
        stat += d * d / expected[i];
        ++cells;
    }
    if (pool_exp > 0.0) {  // leftover pool below 5: fold it into the statistic as one cell
        stat += (pool_obs - pool_exp) * (pool_obs - pool_exp) / pool_exp;
        ++cells;
    }
    out.dof = cells - 1;
    out.stat = stat;
    if (out.dof < 1) {
        out.message = "too few degrees of freedom";
        return out;
    }
    out.p_value = chi2_upper_tail(stat, out.dof);
    const double alpha = chi2_per_test_alpha();
    out.pass = out.p_value >= alpha;
    char buf[256];
    std::snprintf(buf, sizeof buf, "chi2 = %.1f, dof = %d, p = %.3g (level %.3g), observed %.0f, expected %.1f", stat,
                  out.dof, out.p_value, alpha, total_obs, total_exp);
    out.message = buf;
    return out;
}

// ---- Spherical domain -------------------------------------------------------------------------

// Cells are laid out around frame.n; t = 1 - cos(theta) in [0, t_max], rows uniform in s with
// t = t_max s^t_power (t_power > 1 refines near the axis, for glossy peaks); sub x sub midpoint
// quadrature per cell (SphericalGrid is declared in core/chi2_test.h).

// t = 1 - cos(theta) and phi of direction d (any length) in the grid's frame, accurate for tiny t.
void direction_to_tphi(const SphericalGrid& g, Vec3 d, double& t, double& phi) {
    const double x = dot(d, g.frame.t), y = dot(d, g.frame.b), z = dot(d, g.frame.n);
    const double s = x * x + y * y;
    const double len = std::sqrt(s + z * z);
    t = z > 0.0 ? s / (len * (len + z)) : (len - z) / len;
    phi = std::atan2(y, x);
    if (phi < 0.0) phi += 2.0 * M_PI;
}

Vec3 tphi_to_direction(const SphericalGrid& g, double t, double phi) {
    const double cos_t = 1.0 - t;
    const double sin_t = std::sqrt(std::max(0.0, t * (2.0 - t)));
    const Vec3 local(float(sin_t * std::cos(phi)), float(sin_t * std::sin(phi)), float(cos_t));
    return g.frame.to_world(local);
}

// Probability of each cell, int_cell pdf(omega) d(omega), by sub x sub midpoint quadrature; cells on
// the edge of the pdf's support (mixed zero / non-zero midpoints, or all-zero next to such a cell)
// are integrated again at 4x the resolution per axis. Row-major [t][phi].
namespace {
double cell_integral(const SphericalGrid& g, const std::function<double(Vec3)>& pdf, int i, int j, int sub,
                     bool* mixed) {
    const double ds = 1.0 / g.n_t, dphi = 2.0 * M_PI / g.n_phi;
    double sum = 0.0;
    int zeros = 0;
    for (int a = 0; a < sub; ++a) {
        const double s = (i + (a + 0.5) / sub) * ds;
        const double t = g.t_max * std::pow(s, g.t_power);
        const double dt_ds = g.t_max * g.t_power * std::pow(s, g.t_power - 1.0);
        for (int b = 0; b < sub; ++b) {
            const double phi = (j + (b + 0.5) / sub) * dphi;
            const double v = pdf(tphi_to_direction(g, t, phi));
            sum += v * dt_ds;
            zeros += v > 0.0 ? 0 : 1;
        }
    }
    if (mixed) *mixed = zeros > 0 && zeros < sub * sub;
    return sum * ds * dphi / double(sub * sub);
}
}  // namespace

std::vector<double> spherical_cell_probabilities(const SphericalGrid& g, const std::function<double(Vec3)>& pdf) {
    const size_t nc = size_t(g.n_t) * g.n_phi;
    std::vector<double> p(nc, 0.0);
    std::vector<char> mixed(nc, 0);
    for (int i = 0; i < g.n_t; ++i)
        for (int j = 0; j < g.n_phi; ++j) {
            bool m = false;
            p[size_t(i) * g.n_phi + j] = cell_integral(g, pdf, i, j, g.sub, &m);
            mixed[size_t(i) * g.n_phi + j] = m;
        }
    for (int i = 0; i < g.n_t; ++i)
        for (int j = 0; j < g.n_phi; ++j) {
            bool edge = mixed[size_t(i) * g.n_phi + j];
            for (int di = -1; di <= 1 && !edge; ++di)
                for (int dj = -1; dj <= 1 && !edge; ++dj) {
                    const int ii = i + di, jj = (j + dj + g.n_phi) % g.n_phi;
                    if (ii < 0 || ii >= g.n_t) continue;
                    const size_t c = size_t(ii) * g.n_phi + jj;
                    edge = mixed[c] || (p[c] > 0.0) != (p[size_t(i) * g.n_phi + j] > 0.0);
                }
            if (edge) p[size_t(i) * g.n_phi + j] = cell_integral(g, pdf, i, j, 4 * g.sub, nullptr);
        }
    return p;
}

// Spherical chi-square test. `sample(rng, dir)` draws one direction (false = the sampler produced
// none). Cells: the grid, plus one cell for "no sample" (expected mass 1 - integral of the pdf over
// the grid) and one for "outside the grid" (expected 0).
Chi2Outcome spherical_chi2(const SphericalGrid& g, const std::function<bool(Rng&, Vec3&)>& sample,
                           const std::function<double(Vec3)>& pdf, uint64_t n_samples, uint64_t seed,
                           double* pdf_integral, double zero_cell_allowance) {
    const std::vector<double> prob = spherical_cell_probabilities(g, pdf);
    const double integral = std::accumulate(prob.begin(), prob.end(), 0.0);
    if (pdf_integral) *pdf_integral = integral;
    const size_t nc = prob.size();
    std::vector<double> obs(nc + 2, 0.0), exp(nc + 2, 0.0);
    for (size_t i = 0; i < nc; ++i) exp[i] = prob[i] * double(n_samples);
    exp[nc] = std::max(0.0, 1.0 - integral) * double(n_samples);  // no sample
    exp[nc + 1] = 0.0;                                            // outside the grid
    Rng rng(seed, 0x5eed, 17);
    const double dphi = 2.0 * M_PI / g.n_phi;
    for (uint64_t k = 0; k < n_samples; ++k) {
        Vec3 d;
        if (!sample(rng, d)) {
            obs[nc] += 1.0;
            continue;
        }
        double t, phi;
        direction_to_tphi(g, d, t, phi);
        if (!(t >= 0.0) || t > g.t_max * (1.0 + 1e-4) + 1e-12) {
            obs[nc + 1] += 1.0;
            continue;
        }
        const double s = std::pow(std::min(t, g.t_max) / g.t_max, 1.0 / g.t_power);
        const int i = std::min(int(s * g.n_t), g.n_t - 1);
        const int j = std::min(int(phi / dphi), g.n_phi - 1);
        obs[size_t(i) * g.n_phi + j] += 1.0;
    }
    Chi2Outcome r = chi2_gof(obs, exp, zero_cell_allowance);
    char buf[128];
    std::snprintf(buf, sizeof buf, " [pdf integral over grid %.5f, no-sample %.0f, outside %.0f]", integral, obs[nc],
                  obs[nc + 1]);
    r.message += buf;
    return r;
}

namespace {

// Fails the binary if it ran more chi-square tests than the Sidak correction assumed.
class Chi2BudgetCheck : public ::testing::Environment {
  public:
    void TearDown() override {
        EXPECT_LE(g_chi2_tests_run.load(), k_max_chi2_tests)
            << "raise k_max_chi2_tests in chi2_test.cpp: the Sidak correction assumes at most that many tests";
    }
};
const auto* const g_budget_env = ::testing::AddGlobalTestEnvironment(new Chi2BudgetCheck);

// ---- Tests of the machinery itself ---------------------------------------------------------------

TEST(Chi2Machinery, UpperTailMatchesTabulatedQuantiles) {
    // Standard chi-square table values (upper-tail probability, dof, quantile).
    struct Q {
        double p;
        int dof;
        double x;
    };
    const Q table[] = {{0.05, 1, 3.841459}, {0.01, 1, 6.634897},     {0.05, 10, 18.307038}, {0.01, 10, 23.209251},
                       {0.5, 2, 1.386294},  {0.01, 100, 135.806723}, {0.99, 100, 70.064895}};
    for (const Q& q : table) EXPECT_NEAR(chi2_upper_tail(q.x, q.dof), q.p, 1e-5 * std::max(1.0, q.p * 10)) << q.dof;
    // Large dof: Wilson-Hilferty is accurate to a few 1e-4 there.
    const int k = 2000;
    const double z = 2.326348;  // upper 1 % point of N(0,1)
    const double wh = k * std::pow(1.0 - 2.0 / (9.0 * k) + z * std::sqrt(2.0 / (9.0 * k)), 3.0);
    EXPECT_NEAR(chi2_upper_tail(wh, k), 0.01, 5e-4);
    EXPECT_DOUBLE_EQ(chi2_upper_tail(0.0, 5), 1.0);
}

TEST(Chi2Machinery, AcceptsTheRightDistributionAndRejectsAWrongOne) {
    // 1-D: u^2 has density 1/(2 sqrt(x)); 50 cells on [0, 1].
    const int cells = 50, n = 200000;
    std::vector<double> exp(cells), obs_right(cells, 0.0), obs_wrong(cells, 0.0);
    for (int i = 0; i < cells; ++i) exp[i] = n * (std::sqrt((i + 1.0) / cells) - std::sqrt(double(i) / cells));
    Rng rng(1, 2, 3);
    for (int k = 0; k < n; ++k) {
        const float u = rng.uniform();
        obs_right[std::min(int(u * u * cells), cells - 1)] += 1.0;
        const float w = u * u * (1.f + 0.02f * (u - 0.5f));  // a 1 % distortion
        obs_wrong[std::min(int(w * cells), cells - 1)] += 1.0;
    }
    const Chi2Outcome a = chi2_gof(obs_right, exp);
    EXPECT_TRUE(a.pass) << a.message;
    const Chi2Outcome b = chi2_gof(obs_wrong, exp);
    EXPECT_FALSE(b.pass) << b.message;
    // Samples in a zero-probability cell always fail.
    std::vector<double> e2 = exp, o2 = obs_right;
    e2.push_back(0.0);
    o2.push_back(1.0);
    EXPECT_FALSE(chi2_gof(o2, e2).pass);
}

TEST(Chi2Machinery, SphericalCoordinatesResolveTinyCones) {
    SphericalGrid g;
    g.frame = Frame::from_normal(safe_normalize(Vec3(0.3f, -0.4f, 0.8f)));
    // A direction 1e-4 rad off the axis: t = 5e-9, which 1 - cos in float cannot represent.
    const Vec3 d = tphi_to_direction(g, 5e-9, 1.0);
    double t, phi;
    direction_to_tphi(g, d, t, phi);
    EXPECT_NEAR(t, 5e-9, 5e-11);
    EXPECT_NEAR(phi, 1.0, 1e-3);
    // Cell probabilities of the uniform sphere sum to 1.
    g.t_max = 2.0;
    const auto p = spherical_cell_probabilities(g, [](Vec3) { return 1.0 / (4.0 * M_PI); });
    EXPECT_NEAR(std::accumulate(p.begin(), p.end(), 0.0), 1.0, 1e-9);
}

}  // namespace
}  // namespace restir::test
