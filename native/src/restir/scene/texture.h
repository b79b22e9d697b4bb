// Image textures on surfaces: the texel storage and the lookup of Cycles' Image Texture node
// (kernel/device/cpu/image.h of Blender 4.x/5.0: closest, linear and cubic B-spline filtering with
// repeat / extend / clip / mirror extension; texel centres at (i + 0.5) / width, row 0 at v = 0).
// 8-bit sRGB images are filtered as stored and decoded with the exact sRGB transfer afterwards, as
// Cycles does for byte images it keeps in sRGB ("compress as sRGB"); everything else is stored
// linear (or as data) and used as is.
//
// Deviations: no mipmaps or ray differentials (Cycles' CPU kernel has none either for plain
// images), no UDIM tiles, alpha is stored but not used (docs/textures.md).
#pragma once

#include <cstdint>
#include <vector>

#include "restir/core/math.h"

namespace restir {

enum class TexelFormat : uint32_t { U8 = 0, F32 = 1 };
enum class TexExtension : uint32_t { Repeat = 0, Extend = 1, Clip = 2, Mirror = 3 };
enum class TexInterpolation : uint32_t { Closest = 0, Linear = 1, Cubic = 2 };

// One image, RGBA, rows bottom to top (Blender's Image.pixels order).
struct Texture {
    uint32_t width = 0;
    uint32_t height = 0;
    TexelFormat format = TexelFormat::U8;
    bool srgb = false;        // U8 only: values are sRGB-encoded, decoded after filtering
    std::vector<uint8_t> u8;  // 4 per texel when format == U8
    std::vector<float> f32;   // 4 per texel when format == F32 (non-finite values zeroed on add)
    uint64_t bytes() const { return uint64_t(u8.size()) + uint64_t(f32.size()) * sizeof(float); }
    bool valid() const {
        const uint64_t n = uint64_t(width) * height * 4;
        return width > 0 && height > 0 && (format == TexelFormat::U8 ? u8.size() == n : f32.size() == n);
    }
};

// A material input fed by an Image Texture node (optionally through a Mapping node).
struct TextureRef {
    int32_t texture = -1;  // index into the Scene's textures (Scene::texture); -1 = the input is not textured
    TexExtension extension = TexExtension::Repeat;
    TexInterpolation interpolation = TexInterpolation::Linear;
    // Scalar inputs (roughness, metallic): -1 = Blender's colour-to-float conversion (Rec.709
    // luminance of RGB), 0 / 1 / 2 = the R / G / B channel (a Separate Color node in between).
    int32_t channel = -1;
    // Mapping of the mesh UV to the texture coordinate: (s, t) = (m0 u + m1 v + m2, m3 u + m4 v + m5).
    float uv_map[6] = {1.f, 0.f, 0.f, 0.f, 1.f, 0.f};
    bool active() const { return texture >= 0; }
};

// Exact sRGB EOTF (IEC 61966-2-1), as Cycles' color_srgb_to_linear: negative values give 0.
float srgb_to_linear(float c);

// Filtered linear RGB of `tex` at texture coordinate (s, t) (alpha ignored). Non-finite
// coordinates are treated as (0, 0); huge ones are reduced by the wrap period first, so any
// float input is safe. An invalid texture returns magenta (Cycles' missing-image colour).
Vec3 texture_sample(const Texture& tex, TexExtension ext, TexInterpolation interp, Vec2 st);

// texture_sample after the reference's UV mapping.
Vec3 texture_lookup(const Texture& tex, const TextureRef& ref, Vec2 uv);
// The texture's alpha channel at mesh UV `uv`, filtered as texture_lookup (Clip: 0 outside),
// clamped to [0, 1]; 1 for an invalid texture.
float texture_alpha(const Texture& tex, const TextureRef& ref, Vec2 uv);

// 64-bit hash of the texels and the format (equal images hash equally across Scenes).
uint64_t texture_content_hash(const Texture& tex);

// The scalar a textured float input receives from the looked-up colour (ref.channel).
float texture_scalar(const TextureRef& ref, Vec3 rgb);

}  // namespace restir
