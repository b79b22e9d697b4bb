// Environment map of the World light: an image looked up by direction (Cycles' Environment
// Texture node, kernel/svm/image.h svm_node_tex_environment with kernel/geom/projection.h), and a
// piecewise-constant importance sampler over the sphere of directions (pbrt-v3 §14.2.4 / pbrt-v4
// §12.5.2: a marginal CDF over rows, one conditional CDF per row).
//
// Conventions (docs/environment.md):
// - Directions are Blender world space (+Z up). The map direction is m = rotation * world
//   direction (the Mapping node's rotation folded in by the exporter).
// - Equirectangular, as Cycles' direction_to_equirectangular: u = 0.5 - atan2(m.y, m.x) / 2pi,
//   v = 1 - acos(m.z) / pi. Image row 0 is the bottom (v = 0, -Z); u = 0.5 looks along +X.
// - Mirror ball, as Cycles' direction_to_mirrorball.
// - Lookup as Cycles' image interpolation with EXTENSION_REPEAT (the Environment Texture's fixed
//   extension): closest = the texel containing (u w, v h); linear = bilinear between texel
//   centres (i + 0.5), wrapping in both u and v (so Cycles, too, blends the top and bottom rows
//   within half a texel of the poles).
//
// Sampler. The sphere is split into cells of equal (phi, cos theta) extent along the map's
// equirectangular grid (one cell per texel, or per block of texels for maps above
// k_max_cells); a cell's weight is the mean luminance of the looked-up radiance over it times
// its solid angle. Within a cell directions are uniform in solid angle (phi and cos theta
// uniform), so pdf_sa is constant per cell and exactly 1/(4 pi) for a constant map: unlike
// pbrt's uniform-in-theta cells it has no 1/sin(theta) spike at the poles. The mean over a cell
// is exact for equirectangular maps (closest: the texel; linear: the [1/8, 3/4, 1/8] kernel per
// axis is the cell average of the bilinear function), so every direction with radiance > 0 has
// pdf > 0; mirror-ball cells are estimated with 4x4 lookups. Deviation, on purpose: every cell
// also gets a floor of k_floor times the mean weight, so support never depends on that estimate
// (or on luminance underflow); at most k_floor of the samples land where the map is black.
//
// Sample space: u in [0,1)^2 maps to a direction bijectively where pdf > 0 (u.y picks the row,
// u.x the column, the remainders place the direction in the cell), and invert() is its exact
// inverse, so the World light keeps RTXDI's primary-sample-space uv with |d omega / d u| =
// 1 / pdf_sa (docs/rtxdi-notes.md, Primary sample space).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "restir/core/math.h"

namespace restir {

enum class EnvProjection : uint32_t { Equirectangular = 0, MirrorBall = 1 };
enum class EnvInterpolation : uint32_t { Closest = 0, Linear = 1 };
// How stored pixel values become scene-linear radiance.
enum class EnvTransfer : uint32_t { Linear = 0, Srgb = 1 };

// A direction drawn from the map and its solid-angle density.
struct EnvironmentSample {
    Vec3 w;        // unit world direction
    float pdf_sa;  // > 0
};

struct EnvironmentMapDesc {
    uint32_t width = 0, height = 0;
    uint32_t channels = 3;          // 3 (RGB) or 4 (RGBA, alpha ignored); pixels are row-major
    const float* pixels = nullptr;  // width * height * channels floats, row 0 = bottom (v = 0)
    EnvProjection projection = EnvProjection::Equirectangular;
    EnvInterpolation interpolation = EnvInterpolation::Linear;
    EnvTransfer transfer = EnvTransfer::Linear;                // Srgb: the sRGB EOTF per channel at build
    float rotation[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};  // map dir = rotation * world dir (orthonormal)
};

// Build-time counts for the scene report.
struct EnvironmentMapReport {
    uint64_t nonfinite_pixels = 0;   // NaN/Inf channels, read as 0
    uint64_t negative_pixels = 0;    // negative channels, read as 0
    uint64_t clamped_pixels = 0;     // channels above k_max_value, clamped
    bool rotation_repaired = false;  // rotation not orthonormal or not finite: identity used
};

class EnvironmentMap {
  public:
    static constexpr uint64_t k_max_cells = uint64_t(1) << 22;  // sampler grid cap (~4M cells)
    static constexpr float k_floor = 1e-3f;                     // defensive floor, x mean weight
    static constexpr float k_max_value = 1e20f;                 // per-channel clamp (no overflow)

    // Copies and sanitises the pixels. Returns null for an empty or zero-sized image.
    static std::shared_ptr<const EnvironmentMap> build(const EnvironmentMapDesc& d, EnvironmentMapReport* report);

    // Map radiance in world direction w (unit), before the light's emission scale.
    Vec3 eval(Vec3 w) const;
    // Samples a unit world direction; nothing if u falls outside the support (never for u in
    // [0,1)^2).
    std::optional<EnvironmentSample> sample(Vec2 u) const;
    // Solid-angle density of sample() at world direction w (unit).
    float pdf_sa(Vec3 w) const;
    // The u that sample() maps to w; false where pdf_sa(w) == 0.
    bool invert(Vec3 w, Vec2* u) const;

    // Integral of the map radiance over the sphere, per channel (W/m^2 per unit emission scale);
    // 4 pi c for a constant map c.
    Vec3 integral() const { return m_integral; }
    // Integral of the sampler's weight function (luminance); 0 means nothing to sample.
    double weight_sum() const { return m_weight_sum; }
    uint32_t width() const { return m_w; }
    uint32_t height() const { return m_h; }
    uint32_t cells_x() const { return m_cx; }
    uint32_t cells_y() const { return m_cy; }
    EnvProjection projection() const { return m_projection; }
    EnvInterpolation interpolation() const { return m_interp; }
    // Content hash (pixels, sizes, modes, rotation): equal maps emit identically across frames.
    uint64_t hash() const { return m_hash; }
    uint64_t bytes() const;

  private:
    EnvironmentMap() = default;
    Vec3 to_map(Vec3 w) const;
    Vec3 to_world(Vec3 m) const;
    Vec3 texel(int64_t x, int64_t y) const;  // wraps (EXTENSION_REPEAT)
    Vec3 lookup(float u, float v) const;     // image uv -> radiance
    Vec3 eval_map(Vec3 m) const;             // map-space direction -> radiance
    void build_sampler();
    // Cell containing map direction m and its fractional position (phi, cos theta) within it.
    void locate(Vec3 m, uint32_t* cx, uint32_t* cy, float* fx, float* fy) const;
    float cell_pdf_sa(uint32_t cx, uint32_t cy) const;

    uint32_t m_w = 0, m_h = 0;
    std::vector<float> m_rgb;  // 3 per texel, sanitised, scene-linear
    EnvProjection m_projection = EnvProjection::Equirectangular;
    EnvInterpolation m_interp = EnvInterpolation::Linear;
    float m_rot[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    bool m_identity = true;

    // Sampler grid: m_cx columns in phi, m_cy rows in cos theta (row 0 = bottom, theta = pi).
    uint32_t m_cx = 0, m_cy = 0;
    std::vector<double> m_cond_cdf;  // m_cy rows of m_cx + 1 entries, 0 .. 1 (double: a sun's row
                                     // must not round its dim cells to zero width)
    std::vector<double> m_marg_cdf;  // m_cy + 1 entries, 0 .. 1
    double m_weight_sum = 0.0;
    Vec3 m_integral;
    uint64_t m_hash = 0;
};

}  // namespace restir
