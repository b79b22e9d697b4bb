// Owen-scrambled, shuffled 4D Sobol points: Burley 2020, "Practical Hash-based Owen Scrambling"
// (JCGT 9(4)), the sampler Cycles calls Sobol-Burley. The first four Sobol dimensions (direction
// numbers of Joe & Kuo 2008) give a (0,m,4)-like net whose first two dimensions are a
// (0,2)-sequence; nested uniform scrambling (a hash per bit level, Laine-Karras style) makes every
// point uniform on [0,1)^4 while keeping the stratification, and scrambling the index the same way
// shuffles the order, so two point sets with different seeds are independent of each other.
// Deviation from the paper: Burley's hash constants are used as published, the seeds come from
// this project's hash_combine.
#pragma once

#include <array>
#include <cstdint>

#include "restir/core/rng.h"

namespace restir {

namespace sobol_detail {

inline uint32_t reverse_bits(uint32_t x) {
    x = ((x >> 1) & 0x55555555u) | ((x & 0x55555555u) << 1);
    x = ((x >> 2) & 0x33333333u) | ((x & 0x33333333u) << 2);
    x = ((x >> 4) & 0x0f0f0f0fu) | ((x & 0x0f0f0f0fu) << 4);
    x = ((x >> 8) & 0x00ff00ffu) | ((x & 0x00ff00ffu) << 8);
    return (x >> 16) | (x << 16);
}

// Burley's Laine-Karras-style permutation: each bit is flipped by a hash of the bits below it,
// which on the reversed value is a nested uniform (Owen) scramble of the bits above.
inline uint32_t laine_karras_permutation(uint32_t x, uint32_t seed) {
    x += seed;
    x ^= x * 0x6c50b47cu;
    x ^= x * 0xb82f1e52u;
    x ^= x * 0xc7afe638u;
    x ^= x * 0x8d22f6e6u;
    return x;
}

inline uint32_t nested_uniform_scramble(uint32_t x, uint32_t seed) {
    return reverse_bits(laine_karras_permutation(reverse_bits(x), seed));
}

// Direction numbers of Sobol dimensions 1-4 (dimension 1: the van der Corput sequence).
struct Directions {
    uint32_t v[4][32];
    Directions() {
        for (int i = 0; i < 32; ++i) v[0][i] = 1u << (31 - i);
        // Joe-Kuo (s, a, m_1..m_s) of dimensions 2, 3, 4.
        const int s[3] = {1, 2, 3};
        const uint32_t a[3] = {0, 1, 1};
        const uint32_t m[3][3] = {{1, 0, 0}, {1, 3, 0}, {1, 3, 1}};
        for (int d = 0; d < 3; ++d) {
            uint32_t* out = v[d + 1];
            for (int i = 0; i < s[d]; ++i) out[i] = m[d][i] << (31 - i);
            for (int i = s[d]; i < 32; ++i) {
                uint32_t x = out[i - s[d]] ^ (out[i - s[d]] >> s[d]);
                for (int k = 1; k < s[d]; ++k) x ^= ((a[d] >> (s[d] - 1 - k)) & 1u) * out[i - k];
                out[i] = x;
            }
        }
    }
};

inline const Directions& directions() {
    static const Directions d;
    return d;
}

inline uint32_t sobol(uint32_t index, int dim) {
    const uint32_t* v = directions().v[dim];
    uint32_t x = 0;
    for (int i = 0; index; ++i, index >>= 1)
        if (index & 1u) x ^= v[i];
    return x;
}

}  // namespace sobol_detail

// Point `index` of the 4D Sobol set selected by `seed` (e.g. hash of the seed, the pixel and a
// dimension set): unscrambled integers, exposed for the net-property test.
inline std::array<uint32_t, 4> sobol_burley4_bits(uint32_t index, uint32_t seed) {
    using namespace sobol_detail;
    const uint32_t i = nested_uniform_scramble(index, seed);
    std::array<uint32_t, 4> out;
    for (int d = 0; d < 4; ++d) out[d] = nested_uniform_scramble(sobol(i, d), hash_combine(seed, uint32_t(d)));
    return out;
}

// The same point in [0,1)^4 (24 bits per coordinate, so never 1.0f).
inline std::array<float, 4> sobol_burley4(uint32_t index, uint32_t seed) {
    const std::array<uint32_t, 4> b = sobol_burley4_bits(index, seed);
    return {float(b[0] >> 8) * 0x1p-24f, float(b[1] >> 8) * 0x1p-24f, float(b[2] >> 8) * 0x1p-24f,
            float(b[3] >> 8) * 0x1p-24f};
}

}  // namespace restir
