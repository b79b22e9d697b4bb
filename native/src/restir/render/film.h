// Accumulation film: per-pixel sums of combined RGBA and the auxiliary passes, plus a sample
// count. Rows are stored bottom-first (Blender's render-result order). Every value entering the
// film has passed ensure_finite (docs/robustness-notes.md, Non-finite values).
#pragma once

#include <cstdint>
#include <vector>

#include "restir/core/math.h"

namespace restir {

constexpr float k_background_depth = 1.0e10f;  // Cycles' Z for rays that hit nothing

struct PixelSample {
    Vec3 rgb;
    float alpha = 1.f;
    float depth = k_background_depth;
    Vec3 normal;
    Vec3 albedo;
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

  private:
    uint32_t m_width, m_height;
    std::vector<float> m_rgba;    // 4 per pixel
    std::vector<float> m_depth;   // 1 per pixel
    std::vector<float> m_normal;  // 3 per pixel
    std::vector<float> m_albedo;  // 3 per pixel
    std::vector<uint32_t> m_count;
};

}  // namespace restir
