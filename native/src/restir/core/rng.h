// Deterministic, counter-based randomness: every random number is a function of
// (seed, pixel, sample index, dimension), never of thread scheduling (pbrt-v4's
// IndependentSampler::StartPixelSample idea). PCG32 (O'Neill 2014) per pixel-sample stream.
#pragma once

#include <cstdint>

#include "restir/core/math.h"

namespace restir {

// 32-bit integer hash (Jarzynski & Olano 2020, "Hash Functions for GPU Rendering": pcg hash).
inline uint32_t hash_u32(uint32_t v) {
    const uint32_t state = v * 747796405u + 2891336453u;
    const uint32_t word = ((state >> ((state >> 28u) + 4u)) ^ state) * 277803737u;
    return (word >> 22u) ^ word;
}
inline uint32_t hash_combine(uint32_t a, uint32_t b) { return hash_u32(a ^ (b + 0x9e3779b9u + (a << 6) + (a >> 2))); }

// 64-bit mix (splitmix64 finaliser).
inline uint64_t mix_u64(uint64_t z) {
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
    return z ^ (z >> 31);
}

class Rng {
  public:
    Rng() = default;
    // Stream selected by (seed, a, b, c): e.g. (seed, pixel index, sample index, pass).
    // Every bit of every coordinate reaches the state: each one passes its own mix before they
    // are combined (an earlier b + (c << 48) dropped c's high bits and let streams collide).
    Rng(uint64_t seed, uint64_t a, uint64_t b, uint64_t c = 0) {
        const uint64_t s = mix_u64(mix_u64(seed + 0x9e3779b97f4a7c15ull) ^ mix_u64(a * 0xd1b54a32d192ed03ull + 1u) ^
                                   mix_u64(mix_u64(b + 0x632be59bd9b4e019ull) + c * 0x8cb92ba72f3d8dd7ull + 2u));
        m_inc = (mix_u64(s ^ 0x5851f42d4c957f2dull) << 1u) | 1u;
        m_state = 0;
        next_u32();
        m_state += s;
        next_u32();
    }
    uint32_t next_u32() {
        const uint64_t old = m_state;
        m_state = old * 6364136223846793005ull + m_inc;
        const uint32_t xorshifted = uint32_t(((old >> 18u) ^ old) >> 27u);
        const uint32_t rot = uint32_t(old >> 59u);
        return (xorshifted >> rot) | (xorshifted << ((32u - rot) & 31u));
    }
    // Uniform in [0, 1): 24 random mantissa bits, so the result is never 1.0f.
    float uniform() { return float(next_u32() >> 8) * 0x1p-24f; }
    Vec2 uniform2() {
        const float a = uniform();
        return {a, uniform()};
    }

  private:
    uint64_t m_state = 0x853c49e6748fea9bull;
    uint64_t m_inc = 0xda3e39cb94b95bdbull;
};

}  // namespace restir
