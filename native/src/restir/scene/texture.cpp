// Image Texture lookup (see texture.h): the index arithmetic follows Cycles' CPU interpolator
// (frac(x * w - 0.5) for linear/cubic, frac(x * w) for closest; clip reads transparent black
// outside the image, mirror reflects at the borders) so that a checker edge lands on the same
// texel in both renderers.
#include "restir/scene/texture.h"

#include <cmath>
#include <cstring>

#include "restir/core/sanitize.h"

namespace restir {

float srgb_to_linear(float c) {
    if (c < 0.04045f) return c < 0.f ? 0.f : c * (1.f / 12.92f);
    return std::pow((c + 0.055f) * (1.f / 1.055f), 2.4f);
}

namespace {

// Keeps the float arithmetic below in int range for any input without changing the result for
// ordinary coordinates: repeat and mirror are periodic (1 and 2), extend and clip are constant
// beyond a texel outside [0, 1].
float reduce_coord(float s, TexExtension ext) {
    if (!is_finite(s)) return 0.f;
    constexpr float k_far = 1024.f;
    switch (ext) {
        case TexExtension::Repeat:
            return std::fabs(s) > k_far ? float(double(s) - std::floor(double(s))) : s;
        case TexExtension::Mirror:
            return std::fabs(s) > k_far ? float(double(s) - 2.0 * std::floor(0.5 * double(s))) : s;
        case TexExtension::Extend:
        case TexExtension::Clip:
        default:
            return std::min(std::max(s, -4.f), 5.f);
    }
}

// Integer part and fraction (Cycles' frac, with floor instead of truncate-and-adjust).
inline float frac_floor(float x, int& i) {
    const float f = std::floor(x);
    i = int(f);
    return x - f;
}

inline int wrap_periodic(int x, int n) {
    x %= n;
    return x < 0 ? x + n : x;
}
inline int wrap_clamp(int x, int n) { return x < 0 ? 0 : (x >= n ? n - 1 : x); }
inline int wrap_mirror(int x, int n) {
    const int m = std::abs(x + (x < 0 ? 1 : 0)) % (2 * n);
    return m >= n ? 2 * n - m - 1 : m;
}

// Index after the extension rule; -1 = outside (clip).
inline int wrap_index(int x, int n, TexExtension ext) {
    switch (ext) {
        case TexExtension::Repeat:
            return wrap_periodic(x, n);
        case TexExtension::Extend:
            return wrap_clamp(x, n);
        case TexExtension::Mirror:
            return wrap_mirror(x, n);
        case TexExtension::Clip:
        default:
            return (x < 0 || x >= n) ? -1 : x;
    }
}

struct Rgb {
    float r = 0.f, g = 0.f, b = 0.f, a = 0.f;  // a: the texel's alpha (texture_alpha)
};

inline Rgb texel(const Texture& t, int x, int y) {
    if (x < 0 || y < 0) return {};
    const size_t i = (size_t(y) * t.width + size_t(x)) * 4;
    if (t.format == TexelFormat::U8) {
        constexpr float s = 1.f / 255.f;
        return {t.u8[i] * s, t.u8[i + 1] * s, t.u8[i + 2] * s, t.u8[i + 3] * s};
    }
    return {t.f32[i], t.f32[i + 1], t.f32[i + 2], t.f32[i + 3]};
}

inline void madd(Rgb& acc, const Rgb& v, float w) {
    acc.r += v.r * w;
    acc.g += v.g * w;
    acc.b += v.b * w;
    acc.a += v.a * w;
}

// Uniform cubic B-spline weights (Cycles' SET_CUBIC_SPLINE_WEIGHTS).
inline void cubic_weights(float t, float w[4]) {
    w[0] = (((-1.f / 6.f) * t + 0.5f) * t - 0.5f) * t + (1.f / 6.f);
    w[1] = ((0.5f * t - 1.f) * t) * t + (2.f / 3.f);
    w[2] = ((-0.5f * t + 0.5f) * t + 0.5f) * t + (1.f / 6.f);
    w[3] = (1.f / 6.f) * t * t * t;
}

Rgb filter(const Texture& t, TexExtension ext, TexInterpolation interp, float s, float v) {
    const int w = int(t.width), h = int(t.height);
    if (interp == TexInterpolation::Closest) {
        int ix, iy;
        frac_floor(s * float(w), ix);
        frac_floor(v * float(h), iy);
        return texel(t, wrap_index(ix, w, ext), wrap_index(iy, h, ext));
    }
    int ix, iy;
    const float tx = frac_floor(s * float(w) - 0.5f, ix);
    const float ty = frac_floor(v * float(h) - 0.5f, iy);
    Rgb out;
    if (interp == TexInterpolation::Linear) {
        const int x0 = wrap_index(ix, w, ext), x1 = wrap_index(ix + 1, w, ext);
        const int y0 = wrap_index(iy, h, ext), y1 = wrap_index(iy + 1, h, ext);
        madd(out, texel(t, x0, y0), (1.f - ty) * (1.f - tx));
        madd(out, texel(t, x1, y0), (1.f - ty) * tx);
        madd(out, texel(t, x0, y1), ty * (1.f - tx));
        madd(out, texel(t, x1, y1), ty * tx);
        return out;
    }
    float wx[4], wy[4];
    cubic_weights(tx, wx);
    cubic_weights(ty, wy);
    int xs[4], ys[4];
    for (int k = 0; k < 4; ++k) {
        xs[k] = wrap_index(ix - 1 + k, w, ext);
        ys[k] = wrap_index(iy - 1 + k, h, ext);
    }
    for (int j = 0; j < 4; ++j)
        for (int i = 0; i < 4; ++i) madd(out, texel(t, xs[i], ys[j]), wx[i] * wy[j]);
    return out;
}

}  // namespace

Vec3 texture_sample(const Texture& tex, TexExtension ext, TexInterpolation interp, Vec2 st) {
    if (!tex.valid()) return {1.f, 0.f, 1.f};
    const Rgb c = filter(tex, ext, interp, reduce_coord(st.x, ext), reduce_coord(st.y, ext));
    if (tex.format == TexelFormat::U8 && tex.srgb)
        return {srgb_to_linear(c.r), srgb_to_linear(c.g), srgb_to_linear(c.b)};
    // Float images may hold any finite value (add_texture zeroes the rest); never pass a NaN on.
    return ensure_finite(Vec3(c.r, c.g, c.b));
}

Vec3 texture_lookup(const Texture& tex, const TextureRef& ref, Vec2 uv) {
    const float* m = ref.uv_map;
    const Vec2 st{m[0] * uv.x + m[1] * uv.y + m[2], m[3] * uv.x + m[4] * uv.y + m[5]};
    return texture_sample(tex, ref.extension, ref.interpolation, st);
}

float texture_alpha(const Texture& tex, const TextureRef& ref, Vec2 uv) {
    if (!tex.valid()) return 1.f;
    const float* m = ref.uv_map;
    const Vec2 st{m[0] * uv.x + m[1] * uv.y + m[2], m[3] * uv.x + m[4] * uv.y + m[5]};
    const Rgb c = filter(tex, ref.extension, ref.interpolation, reduce_coord(st.x, ref.extension),
                         reduce_coord(st.y, ref.extension));
    return is_finite(c.a) ? clampf(c.a, 0.f, 1.f) : 1.f;
}

float texture_scalar(const TextureRef& ref, Vec3 rgb) {
    switch (ref.channel) {
        case 0:
            return rgb.x;
        case 1:
            return rgb.y;
        case 2:
            return rgb.z;
        default:
            return luminance(rgb);
    }
}

}  // namespace restir

namespace restir {

uint64_t texture_content_hash(const Texture& tex) {
    // FNV-1a over 8-byte words, then a final mix: one pass over the texels.
    uint64_t h = 0xcbf29ce484222325ull;
    auto add = [&h](uint64_t w) { h = (h ^ w) * 0x100000001b3ull; };
    add(tex.width);
    add(tex.height);
    add(uint64_t(tex.format) | (uint64_t(tex.srgb) << 8));
    auto words = [&add](const uint8_t* p, size_t n) {
        if (n == 0) return;
        size_t i = 0;
        for (; i + 8 <= n; i += 8) {
            uint64_t w;
            std::memcpy(&w, p + i, 8);
            add(w);
        }
        uint64_t tail = 0;
        std::memcpy(&tail, p + i, n - i);
        add(tail ^ (uint64_t(n - i) << 56));
    };
    words(tex.u8.data(), tex.u8.size());
    words(reinterpret_cast<const uint8_t*>(tex.f32.data()), tex.f32.size() * sizeof(float));
    h ^= h >> 33;
    h *= 0xff51afd7ed558ccdull;
    h ^= h >> 33;
    return h;
}

}  // namespace restir
