// IES photometric profiles (the IES Texture node of a light's node tree), looked up as Cycles'
// kernel does (kernel/svm/ies.h): the direction in the light's object space gives the vertical
// angle v = acos(-z) (0 = straight down the light's -Z) and the horizontal angle
// h = atan2(x, y) + pi; the table is interpolated with Catmull-Rom cubics along v per column,
// then along h across four columns, clamped at 0, as Blender 5.0's Cycles renders it: the
// neighbour below the first v mirrors the second (kernel/svm/ies.h), the one above the last v
// repeats the last, and along h the end columns repeat past 0 and 2 pi. The h ends were fitted
// to Cycles' image (the kernel source says it wraps around the circle; Cycles' image does not):
// on a profile strongly asymmetric across h = 0/360 degrees a residual of up to 2 % remains
// in a narrow wedge on the 360-degree side (tests/render, light_ies_asymmetric). Outside the
// table's v range it is 0.
// The exporter (restir_addon/export/ies.py) lays the file out as Cycles does (type C angles,
// 0-360 degrees of h, values in Cycles' units), so the values here are Cycles' values.
// Sampling ignores the profile, as in Cycles: it is a factor on the light's radiance (point,
// spot and area lights; not suns).
#pragma once

#include <cstdint>
#include <vector>

#include "restir/core/math.h"

namespace restir {

class IesProfile {
  public:
    // h_angles, v_angles: radians, strictly increasing, at least 2 each; h covers [0, 2 pi]
    // with its last column equal to its first. values[h * v_count + v]. Throws
    // std::invalid_argument for anything else (or non-finite / negative values).
    IesProfile(std::vector<float> h_angles, std::vector<float> v_angles, std::vector<float> values);

    // The profile towards `dir` (the light's object space, any length; 0 for a zero vector).
    float eval(Vec3 dir) const;
    // The mean of eval() over the sphere of directions (quadrature): the light's power for
    // light selection is scaled by it.
    float mean() const { return m_mean; }
    uint64_t hash() const { return m_hash; }

  private:
    float column(uint32_t h, uint32_t v, float v_frac) const;
    std::vector<float> m_h, m_v, m_values;
    float m_mean = 0.f;
    uint64_t m_hash = 0;
};

}  // namespace restir
