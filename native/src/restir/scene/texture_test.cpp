// Tests of scene/texture (the Image Texture lookup) and of textured BSDF inputs: texel centres
// and edges for closest / linear / cubic, every extension mode, the sRGB decode after filtering,
// the UV mapping, NaN / Inf / huge coordinates, and the roughness-interpolated albedo tables
// against a material made at that roughness.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "restir/core/math.h"
#include "restir/core/sanitize.h"
#include "restir/scene/bsdf.h"
#include "restir/scene/texture.h"

namespace restir {
namespace {

// A w x h float texture whose red channel is the texel's x index, green its y index, blue 0.5.
Texture index_texture(uint32_t w, uint32_t h) {
    Texture t;
    t.width = w;
    t.height = h;
    t.format = TexelFormat::F32;
    t.f32.resize(size_t(w) * h * 4);
    for (uint32_t y = 0; y < h; ++y)
        for (uint32_t x = 0; x < w; ++x) {
            float* p = &t.f32[(size_t(y) * w + x) * 4];
            p[0] = float(x);
            p[1] = float(y);
            p[2] = 0.5f;
            p[3] = 1.f;
        }
    return t;
}

Vec3 at(const Texture& t, TexExtension e, TexInterpolation i, float s, float v) {
    return texture_sample(t, e, i, Vec2{s, v});
}

constexpr auto kRepeat = TexExtension::Repeat;
constexpr auto kExtend = TexExtension::Extend;
constexpr auto kClip = TexExtension::Clip;
constexpr auto kMirror = TexExtension::Mirror;
constexpr auto kClosest = TexInterpolation::Closest;
constexpr auto kLinear = TexInterpolation::Linear;
constexpr auto kCubic = TexInterpolation::Cubic;

TEST(Texture, ClosestPicksTheTexelContainingTheCoordinate) {
    const Texture t = index_texture(4, 2);
    // Texel i covers [i/4, (i+1)/4): its centre and both sides of its edges.
    EXPECT_EQ(at(t, kRepeat, kClosest, 0.125f, 0.25f).x, 0.f);
    EXPECT_EQ(at(t, kRepeat, kClosest, 0.2499f, 0.25f).x, 0.f);
    EXPECT_EQ(at(t, kRepeat, kClosest, 0.2501f, 0.25f).x, 1.f);
    EXPECT_EQ(at(t, kRepeat, kClosest, 0.875f, 0.75f).x, 3.f);
    EXPECT_EQ(at(t, kRepeat, kClosest, 0.875f, 0.75f).y, 1.f);
    EXPECT_EQ(at(t, kRepeat, kClosest, 0.875f, 0.49f).y, 0.f);  // row 0 is v in [0, 0.5)
}

TEST(Texture, LinearIsExactAtTexelCentresAndBlendsBetweenThem) {
    const Texture t = index_texture(4, 4);
    for (int i = 0; i < 4; ++i) {
        const float c = (i + 0.5f) / 4.f;
        const Vec3 v = at(t, kExtend, kLinear, c, c);
        EXPECT_NEAR(v.x, float(i), 1e-5f);
        EXPECT_NEAR(v.y, float(i), 1e-5f);
    }
    // Half-way between the centres of texels 1 and 2 (the edge at s = 0.5).
    EXPECT_NEAR(at(t, kExtend, kLinear, 0.5f, 0.375f).x, 1.5f, 1e-5f);
    EXPECT_NEAR(at(t, kExtend, kLinear, 0.4375f, 0.375f).x, 1.25f, 1e-5f);
}

TEST(Texture, ExtensionModesAtAndBeyondTheBorder) {
    const Texture t = index_texture(4, 1);
    // Repeat: s = 1.125 is texel 0 again; linear across the seam blends texels 3 and 0.
    EXPECT_EQ(at(t, kRepeat, kClosest, 1.125f, 0.5f).x, 0.f);
    EXPECT_EQ(at(t, kRepeat, kClosest, -0.125f, 0.5f).x, 3.f);
    EXPECT_NEAR(at(t, kRepeat, kLinear, 1.0f, 0.5f).x, 1.5f, 1e-5f);  // (3 + 0) / 2
    // Extend: the border texel continues.
    EXPECT_EQ(at(t, kExtend, kClosest, 7.f, 0.5f).x, 3.f);
    EXPECT_EQ(at(t, kExtend, kClosest, -3.f, 0.5f).x, 0.f);
    EXPECT_NEAR(at(t, kExtend, kLinear, 1.0f, 0.5f).x, 3.f, 1e-5f);
    // Clip: transparent black outside; linear fades over the half texel at the border.
    EXPECT_TRUE(is_black(at(t, kClip, kClosest, 1.01f, 0.5f)));
    EXPECT_TRUE(is_black(at(t, kClip, kClosest, -0.01f, 0.5f)));
    EXPECT_TRUE(is_black(at(t, kClip, kLinear, 1.2f, 0.5f)));
    EXPECT_EQ(at(t, kClip, kClosest, 0.99f, 0.5f).x, 3.f);
    EXPECT_NEAR(at(t, kClip, kLinear, 1.0f, 0.5f).x, 1.5f, 1e-5f);   // half of texel 3, half black
    EXPECT_NEAR(at(t, kClip, kLinear, 1.0f, 0.5f).z, 0.25f, 1e-5f);  // y: row 0 only, v at its centre
    // Mirror: s in [1, 2) runs back through the image.
    EXPECT_EQ(at(t, kMirror, kClosest, 1.125f, 0.5f).x, 3.f);
    EXPECT_EQ(at(t, kMirror, kClosest, 1.875f, 0.5f).x, 0.f);
    EXPECT_EQ(at(t, kMirror, kClosest, -0.125f, 0.5f).x, 0.f);
    EXPECT_EQ(at(t, kMirror, kClosest, 2.125f, 0.5f).x, 0.f);
}

TEST(Texture, CubicReproducesLinearDataAndConstants) {
    // A cubic B-spline reproduces linear functions exactly away from the border.
    const Texture t = index_texture(8, 8);
    for (float s : {0.3f, 0.45f, 0.5f, 0.61f}) {
        const Vec3 v = at(t, kExtend, kCubic, s, 0.5f);
        EXPECT_NEAR(v.x, s * 8.f - 0.5f, 1e-4f) << s;
        EXPECT_NEAR(v.z, 0.5f, 1e-6f);  // weights sum to 1
    }
    // Clip: zero far outside, finite and in range at the border.
    EXPECT_TRUE(is_black(at(t, kClip, kCubic, 1.5f, 0.5f)));
    const Vec3 b = at(t, kClip, kCubic, 1.0f, 0.5f);
    EXPECT_TRUE(is_finite(b));
    EXPECT_GT(b.x, 0.f);
    EXPECT_LT(b.x, 7.f);
}

TEST(Texture, Srgb8BitIsDecodedAfterFiltering) {
    Texture t;
    t.width = 2;
    t.height = 1;
    t.format = TexelFormat::U8;
    t.srgb = true;
    t.u8 = {0, 128, 255, 255, 255, 255, 255, 255};
    const Vec3 c0 = at(t, kExtend, kClosest, 0.25f, 0.5f);
    EXPECT_EQ(c0.x, 0.f);
    EXPECT_NEAR(c0.y, std::pow((128.f / 255.f + 0.055f) / 1.055f, 2.4f), 1e-6f);
    EXPECT_NEAR(c0.z, 1.f, 1e-6f);
    // Linear between black and white: decode(0.5), not 0.5 (Cycles filters the stored sRGB values).
    const Vec3 mid = at(t, kExtend, kLinear, 0.5f, 0.5f);
    EXPECT_NEAR(mid.x, srgb_to_linear(0.5f), 1e-6f);
    EXPECT_NEAR(srgb_to_linear(0.5f), 0.2140411f, 1e-6f);
    EXPECT_NEAR(srgb_to_linear(0.04f), 0.04f / 12.92f, 1e-9f);  // the linear segment
    EXPECT_EQ(srgb_to_linear(-0.5f), 0.f);
    // Without the flag an 8-bit texture is data: value / 255.
    t.srgb = false;
    EXPECT_NEAR(at(t, kExtend, kClosest, 0.25f, 0.5f).y, 128.f / 255.f, 1e-7f);
}

TEST(Texture, NonFiniteAndHugeCoordinatesNeverCrashOrProduceNaN) {
    const Texture t = index_texture(5, 3);
    const float inf = std::numeric_limits<float>::infinity();
    const float nan = std::numeric_limits<float>::quiet_NaN();
    const float bad[] = {nan, inf, -inf, 1e30f, -1e30f, 3.0e38f, 1e-45f, -0.f, 16777217.f, 1024.5f};
    for (TexExtension e : {kRepeat, kExtend, kClip, kMirror})
        for (TexInterpolation i : {kClosest, kLinear, kCubic})
            for (float s : bad)
                for (float v : bad) {
                    const Vec3 c = at(t, e, i, s, v);
                    ASSERT_TRUE(is_finite(c)) << int(e) << " " << int(i) << " " << s << " " << v;
                    ASSERT_GE(c.x, -1e-4f);
                    ASSERT_LE(c.x, 4.f + 1e-4f);
                }
    // NaN is treated as coordinate 0: the texel at s = 0.
    EXPECT_EQ(at(t, kRepeat, kClosest, nan, 0.5f).x, 0.f);
    // Far repeat coordinates still land on the right texel: 1e6 + 0.5 is the middle texel.
    EXPECT_EQ(at(t, kRepeat, kClosest, 1048576.5f, 0.5f).x, 2.f);
}

TEST(Texture, InvalidTextureIsMagentaAndNonFiniteTexelsAreZeroedByTheScene) {
    Texture empty;
    const Vec3 m = at(empty, kRepeat, kLinear, 0.5f, 0.5f);
    EXPECT_EQ(m.x, 1.f);
    EXPECT_EQ(m.y, 0.f);
    EXPECT_EQ(m.z, 1.f);
    Texture t = index_texture(2, 2);
    t.f32[0] = std::numeric_limits<float>::quiet_NaN();
    // Unsanitised NaN texels never leave the lookup as NaN.
    EXPECT_TRUE(is_finite(at(t, kRepeat, kLinear, 0.25f, 0.25f)));
}

TEST(Texture, UvMapAndScalarChannel) {
    const Texture t = index_texture(4, 4);
    TextureRef r;
    r.texture = 0;
    r.interpolation = kClosest;
    // Mapping: scale 2 in u, then offset v by 0.5 (s = 2u, t = v + 0.5).
    const float m[6] = {2.f, 0.f, 0.f, 0.f, 1.f, 0.5f};
    std::copy(m, m + 6, r.uv_map);
    const Vec3 c = texture_lookup(t, r, Vec2{0.3f, 0.1f});  // s = 0.6 -> texel 2, t = 0.6 -> row 2
    EXPECT_EQ(c.x, 2.f);
    EXPECT_EQ(c.y, 2.f);
    r.channel = 1;
    EXPECT_EQ(texture_scalar(r, c), 2.f);
    r.channel = -1;
    EXPECT_NEAR(texture_scalar(r, Vec3(1.f, 0.f, 0.f)), 0.2126f, 1e-6f);
}

TEST(TexturedBsdf, InterpolatedAlbedoTablesMatchAMaterialAtThatRoughness) {
    MaterialDesc d;
    d.base_color = Vec3(0.6f, 0.4f, 0.2f);
    d.roughness_tex.texture = 0;  // marks roughness as textured: the roughness tables are built
    const Material textured = make_material(d);
    ASSERT_EQ(textured.rough_tables.size(), size_t(2 * k_albedo_table_size * k_rough_nodes));
    ASSERT_TRUE(textured.textured);
    const Vec3 n(0.f, 0.f, 1.f);
    for (float rough : {0.05f, 0.2f, 0.37f, 0.5f, 0.71f, 0.93f}) {
        MaterialDesc dr = d;
        dr.roughness = rough;
        dr.roughness_tex = TextureRef();
        const Material plain = make_material(dr);
        for (float cos_o : {0.05f, 0.3f, 0.7f, 1.f}) {
            const Vec3 wo(std::sqrt(1.f - cos_o * cos_o), 0.f, cos_o);
            const Bsdf a(plain, wo, n, n);
            const Bsdf b(textured, ShadingInputs{d.base_color, rough, 0.f}, wo, n, n);
            const Vec3 aa = a.albedo(), ba = b.albedo();
            EXPECT_NEAR(ba.x, aa.x, 5e-3f * std::max(aa.x, 0.05f)) << rough << " " << cos_o;
            const Vec3 wi = safe_normalize(Vec3(-0.3f, 0.2f, 0.8f));
            const BsdfEval ea = a.eval(wi), eb = b.eval(wi);
            EXPECT_NEAR(luminance(eb.total()), luminance(ea.total()), 1e-2f * luminance(ea.total()) + 1e-6f)
                << rough << " " << cos_o;
            EXPECT_NEAR(eb.pdf_sa, ea.pdf_sa, 1e-2f * ea.pdf_sa + 1e-6f);
        }
    }
}

TEST(TexturedBsdf, ConstantInputsGiveTheUntexturedBsdfExactly) {
    MaterialDesc d;
    d.base_color = Vec3(0.3f, 0.5f, 0.7f);
    d.roughness = 0.4f;
    d.metallic = 0.3f;
    d.base_color_tex.texture = 0;  // base colour textured, roughness not: the material's own tables
    const Material m = make_material(d);
    const Vec3 n(0.f, 0.f, 1.f), wo = safe_normalize(Vec3(0.4f, 0.1f, 0.9f));
    const Bsdf a(m, wo, n, n);
    const Bsdf b(m, ShadingInputs{m.desc.base_color, m.desc.roughness, m.desc.metallic}, wo, n, n);
    for (Vec3 wi :
         {Vec3(0.f, 0.f, 1.f), safe_normalize(Vec3(-0.5f, 0.2f, 0.6f)), safe_normalize(Vec3(0.9f, 0.f, 0.1f))}) {
        const BsdfEval ea = a.eval(wi), eb = b.eval(wi);
        EXPECT_EQ(ea.diffuse.x, eb.diffuse.x);
        EXPECT_EQ(ea.specular.y, eb.specular.y);
        EXPECT_EQ(ea.pdf_sa, eb.pdf_sa);
    }
    EXPECT_EQ(a.albedo().z, b.albedo().z);
}

TEST(TexturedBsdf, BadInputsAreSanitised) {
    MaterialDesc d;
    d.metallic_tex.texture = 0;
    const Material m = make_material(d);
    const float nan = std::numeric_limits<float>::quiet_NaN();
    const Vec3 n(0.f, 0.f, 1.f), wo = safe_normalize(Vec3(0.2f, 0.f, 1.f));
    const Bsdf b(m, ShadingInputs{Vec3(nan, -1.f, 5.f), nan, 7.f}, wo, n, n);
    const BsdfEval e = b.eval(safe_normalize(Vec3(-0.2f, 0.1f, 1.f)));
    EXPECT_TRUE(is_finite(e.total()));
    EXPECT_TRUE(is_finite(e.pdf_sa));
    EXPECT_TRUE(is_finite(b.albedo()));
}

}  // namespace
}  // namespace restir
