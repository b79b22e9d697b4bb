// Accumulation film: per-pixel sums of combined RGBA and the auxiliary passes, plus a sample
// count. Rows are stored bottom-first (Blender's render-result order). Every value entering the
// film has passed ensure_finite (docs/robustness-notes.md, Non-finite values).
#pragma once

#include <cstdint>
#include <vector>

#include "restir/core/math.h"

namespace restir {

constexpr float k_background_depth = 1.0e10f;  // Cycles' Z for rays that hit nothing

// The light passes of Blender's view layer (Cycles' names and algebra, direct light only):
//   Combined = Emission + Environment + Diffuse Direct * Diffuse Color + Glossy Direct * Glossy Color
// Direct passes are stored as the coloured light and divided by the accumulated colour when read,
// so the product above reproduces the coloured sum exactly (docs/passes.md).
enum class LightPass : uint32_t {
    Emission = 0,       // lamps and emissive surfaces seen directly
    Environment = 1,    // the world seen directly
    DiffuseDirect = 2,  // light reflected by the diffuse lobe, divided by Diffuse Color
    DiffuseColor = 3,   // the diffuse lobe's weight (base colour times its layer weight)
    GlossyDirect = 4,   // light reflected by the glossy lobes, divided by Glossy Color
    GlossyColor = 5,    // the glossy lobes' directional albedo
    Shadow = 6,         // shadowed over unshadowed direct light (1 = in the open), channel means
};
constexpr uint32_t k_num_light_passes = 7;

// One sample's share of every light pass (all finite when it reaches a film).
struct LightPassSample {
    Vec3 emission, environment;
    Vec3 diffuse, glossy;  // coloured reflected light of each lobe group
    Vec3 diffuse_color, glossy_color;
    float lit = 0.f, unshadowed = 0.f;  // channel means of the direct light with and without shadows
    void scale_light(float s) {         // a clamp applied to Combined applies to its parts
        emission *= s;
        environment *= s;
        diffuse *= s;
        glossy *= s;
        lit *= s;
        unshadowed *= s;
    }
};

// Per-pixel sums of LightPassSample, allocated only when a light pass is requested.
class LightPassFilm {
  public:
    void resize(uint64_t num_pixels);  // 0 frees the buffers
    bool enabled() const { return !m_sum.empty(); }
    void clear();
    void add(uint64_t pixel, const LightPassSample& s);
    // Means into rgb (3 floats per pixel) over counts[pixel] samples, or over `count` for every
    // pixel when counts is null.
    void read(LightPass pass, const uint32_t* count_per_pixel, uint32_t count, float* rgb) const;

  private:
    static constexpr int k_floats = 20;  // 6 Vec3 + lit + unshadowed
    std::vector<float> m_sum;
};

// Per-pixel Combined sums of each light group, allocated only when groups are requested.
class LightGroupFilm {
  public:
    void resize(uint64_t num_pixels, uint32_t groups);  // 0 groups frees the buffer
    uint32_t groups() const { return m_groups; }
    void clear();
    void add(uint64_t pixel, uint32_t group, const Vec3& rgb);  // ignores group >= groups()
    void add_all(uint64_t pixel, const Vec3* per_group);        // groups() values
    // Means into rgb like LightPassFilm::read; black for group >= groups().
    void read(uint32_t group, const uint32_t* count_per_pixel, uint32_t count, float* rgb) const;

  private:
    uint64_t m_pixels = 0;
    uint32_t m_groups = 0;
    std::vector<float> m_sum;  // 3 per pixel and group
};

struct PixelSample {
    Vec3 rgb;
    float alpha = 1.f;
    float depth = k_background_depth;
    Vec3 normal;
    Vec3 albedo;
    LightPassSample passes;  // read only when the film's light passes are enabled
};

class Film {
  public:
    Film(uint32_t width, uint32_t height);
    uint32_t width() const { return m_width; }
    uint32_t height() const { return m_height; }
    uint64_t num_pixels() const { return uint64_t(m_width) * m_height; }

    // Not thread-safe per pixel; callers own disjoint pixels (tiles).
    void add(uint64_t pixel, const PixelSample& s);
    uint32_t samples(uint64_t pixel) const { return m_count[pixel]; }
    uint32_t min_samples() const;
    void clear();

    // Averages into caller buffers (sizes checked by the bindings).
    void read_combined(float* rgba) const;
    void read_depth(float* z) const;
    void read_normal(float* xyz) const;
    void read_albedo(float* rgb) const;
    // Light passes (LightPass): off until enabled, which clears them.
    void enable_light_passes(bool on);
    bool light_passes_enabled() const { return m_passes.enabled(); }
    void read_light_pass(LightPass pass, float* rgb) const;
    // Light groups: `count` Combined sums per pixel (0 = off, which frees them); enabling clears.
    void enable_light_groups(uint32_t count);
    uint32_t light_groups() const { return m_groups.groups(); }
    // Adds one sample's share per group (`count` values); call with add() for the same sample.
    void add_groups(uint64_t pixel, const Vec3* per_group) { m_groups.add_all(pixel, per_group); }
    void read_light_group(uint32_t group, float* rgb) const;  // black for group >= count

  private:
    uint32_t m_width, m_height;
    std::vector<float> m_rgba;    // 4 per pixel
    std::vector<float> m_depth;   // 1 per pixel
    std::vector<float> m_normal;  // 3 per pixel
    std::vector<float> m_albedo;  // 3 per pixel
    std::vector<uint32_t> m_count;
    LightPassFilm m_passes;
    LightGroupFilm m_groups;
};

}  // namespace restir
