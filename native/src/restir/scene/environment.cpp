// Environment map lookup and importance sampler (see environment.h; pbrt-v3 §14.2.4 / pbrt-v4
// §12.5.2 for the marginal/conditional CDFs, Cycles kernel/geom/projection.h for the mappings).
#include "restir/scene/environment.h"

#include <algorithm>
#include <cmath>
#include <cstring>

#include "restir/core/sanitize.h"

namespace restir {

namespace {

constexpr double k_pi_d = 3.14159265358979323846;

float srgb_to_linear(float c) {
    // Cycles' color_srgb_to_linear (util/color.h).
    if (c < 0.04045f) return c < 0.f ? 0.f : c * (1.f / 12.92f);
    return std::pow((c + 0.055f) * (1.f / 1.055f), 2.4f);
}

int64_t wrap(int64_t i, int64_t n) {
    const int64_t r = i % n;
    return r < 0 ? r + n : r;
}

// Bottom edge cos(theta) of grid row j of n (row 0 at theta = pi): -cos(pi j / n), exact at the ends.
double row_z(uint32_t j, uint32_t n) {
    if (j == 0) return -1.0;
    if (j >= n) return 1.0;
    return -std::cos(k_pi_d * double(j) / double(n));
}

uint64_t mix64(uint64_t h, uint64_t v) {
    h ^= v + 0x9e3779b97f4a7c15ull + (h << 6) + (h >> 2);
    h *= 0xff51afd7ed558ccdull;
    return h ^ (h >> 33);
}

uint32_t float_bits(float f) {
    uint32_t b;
    std::memcpy(&b, &f, 4);
    return b;
}

}  // namespace

std::shared_ptr<const EnvironmentMap> EnvironmentMap::build(const EnvironmentMapDesc& d, EnvironmentMapReport* report) {
    EnvironmentMapReport rep;
    if (d.width == 0 || d.height == 0 || !d.pixels || (d.channels != 3 && d.channels != 4)) {
        if (report) *report = rep;
        return nullptr;
    }
    std::shared_ptr<EnvironmentMap> m(new EnvironmentMap());
    m->m_w = d.width;
    m->m_h = d.height;
    m->m_projection =
        d.projection == EnvProjection::MirrorBall ? EnvProjection::MirrorBall : EnvProjection::Equirectangular;
    m->m_interp = d.interpolation == EnvInterpolation::Closest ? EnvInterpolation::Closest : EnvInterpolation::Linear;
    const uint64_t n = uint64_t(d.width) * d.height;
    m->m_rgb.resize(n * 3);
    for (uint64_t i = 0; i < n; ++i) {
        for (int c = 0; c < 3; ++c) {
            float v = d.pixels[i * d.channels + c];
            if (!is_finite(v)) {
                ++rep.nonfinite_pixels;
                v = 0.f;
            } else if (v < 0.f) {
                ++rep.negative_pixels;
                v = 0.f;
            }
            if (d.transfer == EnvTransfer::Srgb) v = srgb_to_linear(v);
            if (v > k_max_value) {
                ++rep.clamped_pixels;
                v = k_max_value;
            }
            m->m_rgb[i * 3 + c] = v;
        }
    }
    // The rotation must be orthonormal: sampling in map space then costs no Jacobian.
    bool ok = true;
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) ok = ok && is_finite(d.rotation[r][c]);
    if (ok) {
        for (int a = 0; a < 3; ++a)
            for (int b = 0; b < 3; ++b) {
                float s = 0.f;
                for (int k = 0; k < 3; ++k) s += d.rotation[k][a] * d.rotation[k][b];
                ok = ok && std::fabs(s - (a == b ? 1.f : 0.f)) < 1e-4f;
            }
    }
    m->m_identity = true;
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) {
            m->m_rot[r][c] = ok ? d.rotation[r][c] : (r == c ? 1.f : 0.f);
            m->m_identity = m->m_identity && m->m_rot[r][c] == (r == c ? 1.f : 0.f);
        }
    rep.rotation_repaired = !ok;

    uint64_t h = mix64(0x5e57u, uint64_t(d.width) << 32 | d.height);
    h = mix64(h, uint64_t(m->m_projection) << 8 | uint64_t(m->m_interp));
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) h = mix64(h, float_bits(m->m_rot[r][c]));
    for (uint64_t i = 0; i + 1 < m->m_rgb.size(); i += 2)
        h = mix64(h, uint64_t(float_bits(m->m_rgb[i])) << 32 | float_bits(m->m_rgb[i + 1]));
    if (m->m_rgb.size() % 2) h = mix64(h, float_bits(m->m_rgb.back()));
    m->m_hash = h;

    m->build_sampler();
    if (report) *report = rep;
    return m;
}

uint64_t EnvironmentMap::bytes() const {
    return m_rgb.size() * sizeof(float) + m_cond_cdf.size() * sizeof(double) + m_marg_cdf.size() * sizeof(double) +
           sizeof(*this);
}

Vec3 EnvironmentMap::to_map(Vec3 w) const {
    if (m_identity) return w;
    return {m_rot[0][0] * w.x + m_rot[0][1] * w.y + m_rot[0][2] * w.z,
            m_rot[1][0] * w.x + m_rot[1][1] * w.y + m_rot[1][2] * w.z,
            m_rot[2][0] * w.x + m_rot[2][1] * w.y + m_rot[2][2] * w.z};
}

Vec3 EnvironmentMap::to_world(Vec3 m) const {
    if (m_identity) return m;
    return {m_rot[0][0] * m.x + m_rot[1][0] * m.y + m_rot[2][0] * m.z,
            m_rot[0][1] * m.x + m_rot[1][1] * m.y + m_rot[2][1] * m.z,
            m_rot[0][2] * m.x + m_rot[1][2] * m.y + m_rot[2][2] * m.z};
}

Vec3 EnvironmentMap::texel(int64_t x, int64_t y) const {
    const uint64_t i = (uint64_t(wrap(y, m_h)) * m_w + uint64_t(wrap(x, m_w))) * 3;
    return {m_rgb[i], m_rgb[i + 1], m_rgb[i + 2]};
}

Vec3 EnvironmentMap::lookup(float u, float v) const {
    if (!is_finite(u) || !is_finite(v)) return Vec3(0.f);
    if (m_interp == EnvInterpolation::Closest) {
        return texel(int64_t(std::floor(u * float(m_w))), int64_t(std::floor(v * float(m_h))));
    }
    // Bilinear between texel centres, as Cycles' interp with EXTENSION_REPEAT.
    const float x = u * float(m_w) - 0.5f, y = v * float(m_h) - 0.5f;
    const float fx = std::floor(x), fy = std::floor(y);
    const float tx = x - fx, ty = y - fy;
    const int64_t ix = int64_t(fx), iy = int64_t(fy);
    return (texel(ix, iy) * (1.f - tx) + texel(ix + 1, iy) * tx) * (1.f - ty) +
           (texel(ix, iy + 1) * (1.f - tx) + texel(ix + 1, iy + 1) * tx) * ty;
}

Vec3 EnvironmentMap::eval_map(Vec3 m) const {
    if (m_projection == EnvProjection::Equirectangular) {
        // Cycles' direction_to_equirectangular: range (-2pi, pi, -pi, pi).
        const float u = (std::atan2(m.y, m.x) - k_pi) / (-k_two_pi);
        const float v = (std::acos(clampf(m.z, -1.f, 1.f)) - k_pi) / (-k_pi);
        return lookup(u, v);
    }
    // Cycles' direction_to_mirrorball.
    Vec3 d = m;
    d.y -= 1.f;
    const float div = 2.f * std::sqrt(std::max(-0.5f * d.y, 0.f));
    if (div > 0.f) d = d / div;
    return lookup(0.5f * (d.x + 1.f), 0.5f * (d.z + 1.f));
}

Vec3 EnvironmentMap::eval(Vec3 w) const { return eval_map(to_map(w)); }

void EnvironmentMap::build_sampler() {
    // Grid: the texel grid for equirectangular maps (blocks of texels above k_max_cells); for
    // mirror balls an equirectangular grid of 2N x N cells, N the ball's larger side (at most 512).
    uint32_t cx, cy;
    if (m_projection == EnvProjection::Equirectangular) {
        cx = m_w;
        cy = m_h;
    } else {
        cy = std::max(1u, std::min(std::max(m_w, m_h), 512u));  // 16 lookups per cell at build
        cx = 2 * cy;
    }
    if (uint64_t(cx) * cy > k_max_cells) {
        const double f = std::ceil(std::sqrt(double(cx) * double(cy) / double(k_max_cells)));
        cx = std::max(1u, uint32_t(std::ceil(cx / f)));
        cy = std::max(1u, uint32_t(std::ceil(cy / f)));
    }
    m_cx = cx;
    m_cy = cy;
    std::vector<double> row_z_edge(cy + 1);
    for (uint32_t j = 0; j <= cy; ++j) row_z_edge[j] = row_z(j, cy);
    const double dphi = 2.0 * k_pi_d / double(cx);

    // Mean luminance of the looked-up radiance over each cell.
    std::vector<double> mean_lum(uint64_t(cx) * cy, 0.0);
    Vec3 integral(0.f);
    double ix_r = 0, iy_g = 0, iz_b = 0;
    if (m_projection == EnvProjection::Equirectangular) {
        // Per-texel cell mean: the texel (closest) or the bilinear function's cell average,
        // [1/8, 3/4, 1/8] per axis with the same wrap as the lookup. Row by row (three luminance
        // rows and a prefix sum live at a time): an 8k map needs no image-sized temporaries.
        const bool linear = m_interp == EnvInterpolation::Linear;
        auto lum_row = [&](uint32_t y, std::vector<double>& out) {
            out.resize(m_w);
            const float* p = &m_rgb[uint64_t(y) * m_w * 3];
            for (uint32_t x = 0; x < m_w; ++x)
                out[x] = std::max(0.f, luminance({p[3 * x], p[3 * x + 1], p[3 * x + 2]}));
            if (!linear) return;
            std::vector<double> h(m_w);
            for (uint32_t x = 0; x < m_w; ++x)
                h[x] = 0.125 * out[uint64_t(wrap(int64_t(x) - 1, m_w))] + 0.75 * out[x] +
                       0.125 * out[uint64_t(wrap(int64_t(x) + 1, m_w))];
            out.swap(h);
        };
        std::vector<double> below, here, above, prefix(uint64_t(m_w) + 1, 0.0);
        lum_row(linear ? uint32_t(wrap(-1, m_h)) : 0u, below);
        lum_row(0, here);
        std::vector<uint32_t> rows_in_cell(cy, 0);
        for (uint32_t y = 0; y < m_h; ++y) {
            if (linear) lum_row(uint32_t(wrap(int64_t(y) + 1, m_h)), above);
            for (uint32_t x = 0; x < m_w; ++x) {
                const double t = linear ? 0.125 * below[x] + 0.75 * here[x] + 0.125 * above[x] : here[x];
                prefix[x + 1] = prefix[x] + t;
            }
            // Cells over texels: the texels a cell overlaps (exactly one when cx = width).
            const uint32_t j_lo = uint32_t(uint64_t(y) * cy / m_h);
            for (uint32_t j = j_lo; j < cy; ++j) {
                const uint32_t y0 = uint32_t(uint64_t(j) * m_h / cy);
                const uint32_t y1 = std::max(y0 + 1, uint32_t((uint64_t(j + 1) * m_h + cy - 1) / cy));
                if (y < y0) break;
                if (y >= std::min(y1, m_h)) continue;
                ++rows_in_cell[j];
                for (uint32_t i = 0; i < cx; ++i) {
                    const uint32_t x0 = uint32_t(uint64_t(i) * m_w / cx);
                    const uint32_t x1 =
                        std::min(m_w, std::max(x0 + 1, uint32_t((uint64_t(i + 1) * m_w + cx - 1) / cx)));
                    mean_lum[uint64_t(j) * cx + i] += (prefix[x1] - prefix[x0]) / double(x1 - x0);
                }
            }
            if (linear) {
                below.swap(here);
                here.swap(above);
            } else if (y + 1 < m_h) {
                lum_row(y + 1, here);
            }
        }
        for (uint32_t j = 0; j < cy; ++j)
            for (uint32_t i = 0; i < cx; ++i) mean_lum[uint64_t(j) * cx + i] /= double(std::max(1u, rows_in_cell[j]));
        // Integral of the radiance: texels times their solid angle.
        const double tdphi = 2.0 * k_pi_d / double(m_w);
        for (uint32_t y = 0; y < m_h; ++y) {
            const double om = tdphi * (row_z(y + 1, m_h) - row_z(y, m_h));
            double r = 0, g = 0, b = 0;
            for (uint32_t x = 0; x < m_w; ++x) {
                const float* p = &m_rgb[(uint64_t(y) * m_w + x) * 3];
                r += p[0];
                g += p[1];
                b += p[2];
            }
            ix_r += r * om;
            iy_g += g * om;
            iz_b += b * om;
        }
    } else {
        // Mirror ball: 4x4 lookups per cell (the floor below keeps support where they miss).
        constexpr int k_sub = 4;
        for (uint32_t j = 0; j < cy; ++j) {
            const double za = row_z_edge[j], zb = row_z_edge[j + 1];
            const double om = dphi * (zb - za);
            for (uint32_t i = 0; i < cx; ++i) {
                double s = 0, r = 0, g = 0, b = 0;
                for (int sy = 0; sy < k_sub; ++sy)
                    for (int sx = 0; sx < k_sub; ++sx) {
                        const double z = za + (zb - za) * (sy + 0.5) / k_sub;
                        const double u = (i + (sx + 0.5) / k_sub) / cx;
                        const double phi = k_pi_d * (1.0 - 2.0 * u);
                        const double st = std::sqrt(std::max(0.0, 1.0 - z * z));
                        const Vec3 c = eval_map(Vec3(float(st * std::cos(phi)), float(st * std::sin(phi)), float(z)));
                        s += std::max(0.f, luminance(c));
                        r += c.x;
                        g += c.y;
                        b += c.z;
                    }
                constexpr double inv = 1.0 / (k_sub * k_sub);
                mean_lum[uint64_t(j) * cx + i] = s * inv;
                ix_r += r * inv * om;
                iy_g += g * inv * om;
                iz_b += b * inv * om;
            }
        }
    }
    m_integral = Vec3(float(ix_r), float(iy_g), float(iz_b));
    if (!is_finite(m_integral)) m_integral = ensure_finite(m_integral);

    // Weights = mean luminance x solid angle, floored at k_floor of the mean density.
    std::vector<double> wts(mean_lum.size());
    double total = 0;
    for (uint32_t j = 0; j < cy; ++j) {
        const double om = dphi * (row_z_edge[j + 1] - row_z_edge[j]);
        for (uint32_t i = 0; i < cx; ++i) {
            const double v = mean_lum[uint64_t(j) * cx + i] * om;
            wts[uint64_t(j) * cx + i] = (std::isfinite(v) && v > 0) ? v : 0.0;
            total += wts[uint64_t(j) * cx + i];
        }
    }
    m_weight_sum = (std::isfinite(total) && total > 0) ? total : 0.0;
    m_cond_cdf.assign(uint64_t(cy) * (cx + 1), 0.0);
    m_marg_cdf.assign(cy + 1, 0.0);
    if (!(m_weight_sum > 0)) return;
    const double floor_density = double(k_floor) * m_weight_sum / (4.0 * k_pi_d);
    std::vector<double> row_sum(cy, 0.0);
    double sum = 0;
    for (uint32_t j = 0; j < cy; ++j) {
        const double om = dphi * (row_z_edge[j + 1] - row_z_edge[j]);
        const double fl = floor_density * om;
        double rs = 0;
        for (uint32_t i = 0; i < cx; ++i) {
            double& w = wts[uint64_t(j) * cx + i];
            w = std::max(w, fl);
            rs += w;
        }
        double* cdf = &m_cond_cdf[uint64_t(j) * (cx + 1)];
        double acc = 0;
        cdf[0] = 0.0;
        for (uint32_t i = 0; i < cx; ++i) {
            acc += wts[uint64_t(j) * cx + i];
            cdf[i + 1] = rs > 0 ? acc / rs : double(i + 1) / double(cx);
        }
        cdf[cx] = 1.0;
        row_sum[j] = rs;
        sum += rs;
    }
    double acc = 0;
    for (uint32_t j = 0; j < cy; ++j) {
        acc += row_sum[j];
        m_marg_cdf[j + 1] = acc / sum;
    }
    m_marg_cdf[cy] = 1.0;
}

float EnvironmentMap::cell_pdf_sa(uint32_t i, uint32_t j) const {
    const double* cdf = &m_cond_cdf[uint64_t(j) * (m_cx + 1)];
    const double p = (m_marg_cdf[j + 1] - m_marg_cdf[j]) * (cdf[i + 1] - cdf[i]);
    const double om = (2.0 * k_pi_d / double(m_cx)) * (row_z(j + 1, m_cy) - row_z(j, m_cy));
    if (!(p > 0) || !(om > 0)) return 0.f;
    const double pdf = p / om;
    return std::isfinite(pdf) ? float(pdf) : 0.f;
}

void EnvironmentMap::locate(Vec3 m, uint32_t* cx, uint32_t* cy, float* fx, float* fy) const {
    // Column: image u of the direction (Cycles' convention) on the cell grid.
    double u = 0.5 - std::atan2(double(m.y), double(m.x)) / (2.0 * k_pi_d);
    u -= std::floor(u);
    double x = u * m_cx;
    uint32_t i = std::min(uint32_t(x), m_cx - 1);
    *cx = i;
    *fx = float(std::min(std::max(x - i, 0.0), 0.99999994));
    // Row: from the inverse of row_z, then nudged to the row whose [z_lo, z_hi) holds z.
    const double z = std::min(1.0, std::max(-1.0, double(m.z)));
    uint32_t j = std::min(uint32_t(std::acos(-z) / k_pi_d * m_cy), m_cy - 1);
    while (j > 0 && z < row_z(j, m_cy)) --j;
    while (j + 1 < m_cy && z >= row_z(j + 1, m_cy)) ++j;
    *cy = j;
    const double za = row_z(j, m_cy), zb = row_z(j + 1, m_cy);
    *fy = float(std::min(std::max((z - za) / (zb - za), 0.0), 0.99999994));
}

std::optional<EnvironmentSample> EnvironmentMap::sample(Vec2 u) const {
    if (!(m_weight_sum > 0)) return std::nullopt;
    const double uy = std::min(std::max(double(u.y), 0.0), 0.99999994);
    const double ux = std::min(std::max(double(u.x), 0.0), 0.99999994);
    // Row: marg[j] <= uy < marg[j + 1] (zero-probability rows have marg[j] == marg[j + 1]).
    const auto itr = std::upper_bound(m_marg_cdf.begin(), m_marg_cdf.end(), uy);
    uint32_t j = uint32_t(std::min<ptrdiff_t>(std::max<ptrdiff_t>(itr - m_marg_cdf.begin() - 1, 0), m_cy - 1));
    const double m0 = m_marg_cdf[j], m1 = m_marg_cdf[j + 1];
    if (!(m1 > m0)) return std::nullopt;
    const double fy = std::min(std::max((uy - m0) / (m1 - m0), 0.0), 0.99999994);
    const double* cdf = &m_cond_cdf[uint64_t(j) * (m_cx + 1)];
    const double* itc = std::upper_bound(cdf, cdf + m_cx + 1, ux);
    uint32_t i = uint32_t(std::min<ptrdiff_t>(std::max<ptrdiff_t>(itc - cdf - 1, 0), m_cx - 1));
    const double c0 = cdf[i], c1 = cdf[i + 1];
    if (!(c1 > c0)) return std::nullopt;
    const double fx = std::min(std::max((ux - c0) / (c1 - c0), 0.0), 0.99999994);
    // Uniform in phi and cos(theta) within the cell.
    const double za = row_z(j, m_cy), zb = row_z(j + 1, m_cy);
    const double z = za + (zb - za) * fy;
    const double phi = k_pi_d * (1.0 - 2.0 * (double(i) + fx) / double(m_cx));
    const double st = std::sqrt(std::max(0.0, 1.0 - z * z));
    const Vec3 m(float(st * std::cos(phi)), float(st * std::sin(phi)), float(z));
    const EnvironmentSample out{safe_normalize(to_world(m)), cell_pdf_sa(i, j)};
    if (!(out.pdf_sa > 0.f)) return std::nullopt;
    return out;
}

float EnvironmentMap::pdf_sa(Vec3 w) const {
    if (!(m_weight_sum > 0)) return 0.f;
    uint32_t i, j;
    float fx, fy;
    locate(to_map(w), &i, &j, &fx, &fy);
    return cell_pdf_sa(i, j);
}

bool EnvironmentMap::invert(Vec3 w, Vec2* u) const {
    if (!(m_weight_sum > 0)) return false;
    uint32_t i, j;
    float fx, fy;
    locate(to_map(w), &i, &j, &fx, &fy);
    const double m0 = m_marg_cdf[j], m1 = m_marg_cdf[j + 1];
    const double* cdf = &m_cond_cdf[uint64_t(j) * (m_cx + 1)];
    const double c0 = cdf[i], c1 = cdf[i + 1];
    if (!(m1 > m0) || !(c1 > c0)) return false;
    u->x = clampf(float(c0 + (c1 - c0) * fx), 0.f, 0.99999994f);
    u->y = clampf(float(m0 + (m1 - m0) * fy), 0.f, 0.99999994f);
    return true;
}

}  // namespace restir
