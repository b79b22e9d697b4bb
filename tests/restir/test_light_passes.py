"""Light passes (render/film.h LightPass, docs/passes.md): Emission, Environment, Diffuse and Glossy
Direct and Color, and Shadow, from the ReSTIR session and the Reference renderer.

What must hold:
- the algebra Blender's compositor relies on, per pixel:
  Combined = Emission + Environment + Diffuse Direct * Diffuse Color + Glossy Direct * Glossy Color;
- each pass shows only its own light (world where nothing is hit, lamps where seen, ...);
- the colour passes add up to the Denoising Albedo pass;
- Shadow is 0 in a hard shadow and 1 in the open;
- turning the passes on leaves Combined bit for bit as it was;
- ReSTIR and Reference converge to the same pass means (the split is unbiased, not just consistent).
"""
import numpy as np
import pytest

import _restir_native as rn

from _native_scene import add_mesh, add_plane, material, params  # noqa: E402
from test_light_tree import add_box, camera  # noqa: E402

W, H = 40, 30
LP = rn.LightPass
PASSES = ("EMISSION", "ENVIRONMENT", "DIFFUSE_DIRECT", "DIFFUSE_COLOR", "GLOSSY_DIRECT", "GLOSSY_COLOR", "SHADOW")


def light(kind, **kw):
    l = rn.Light()
    l.type = kind
    for k, v in kw.items():
        setattr(l, k, v)
    return l


def scene():
    """A glossy coloured floor and a diffuse box under a visible rect lamp, a point light, an
    emissive triangle, and a sky seen above the horizon."""
    s = rn.Scene()
    floor = s.add_material(material(kind=rn.MaterialKind.PRINCIPLED, base=(0.7, 0.4, 0.2), roughness=0.3,
                                    metallic=0.3))
    add_plane(s, floor, half=6.0)
    add_box(s, s.add_material(material(base=(0.2, 0.5, 0.8))), (-0.4, -0.4, 0.0), (0.4, 0.4, 0.8))
    glow = s.add_material(material(emission=(4.0, 3.0, 1.0)))
    add_mesh(s, [(1.2, 0.8, 0.05), (1.8, 0.8, 0.05), (1.5, 1.3, 0.5)], [(0, 1, 2)], glow)
    s.add_light(light(rn.LightType.RECT, position=(-1.2, 0.5, 1.5), direction=(0.0, 0.0, -1.0),
                      axis_u=(0.4, 0.0, 0.0), axis_v=(0.0, 0.4, 0.0), emission=(8.0, 8.0, 8.0),
                      visible_camera=True))
    s.add_light(light(rn.LightType.POINT, position=(0.8, -1.0, 2.0), emission=(20.0, 14.0, 10.0),
                      radius=0.05, visible_camera=False))
    s.set_world((0.10, 0.15, 0.25))
    s.set_camera(camera((0.0, -4.0, 1.6), (0.0, 0.5, 0.4), half_w=0.9))
    s.commit()
    return s


def session_params(seed=3, checkerboard=False):
    P = rn.RestirParams()
    P.frame.seed = seed
    P.frame.threads = 2
    if checkerboard:
        P.frame.checkerboard = rn.CheckerboardMode.BLACK
    return P


def read(r, n=W * H):
    out = {}
    for name in PASSES:
        buf = np.empty(n * 3, np.float32)
        r.read_light_pass(getattr(LP, name), buf)
        out[name] = buf.reshape(H, W, 3).astype(np.float64)
    comb = np.empty(n * 4, np.float32)
    (r.read_accumulated if hasattr(r, "read_accumulated") else r.read_combined)(comb)
    out["COMBINED"] = comb.reshape(H, W, 4)[..., :3].astype(np.float64)
    alb = np.empty(n * 3, np.float32)
    r.read_albedo(alb)
    out["ALBEDO"] = alb.reshape(H, W, 3).astype(np.float64)
    for k, v in out.items():
        assert np.isfinite(v).all(), k
    return out


def restir(frames=8, passes=True, **kw):
    s = rn.RestirSession(W, H, session_params(**kw))
    s.enable_light_passes(passes)
    s.set_scene(SCENE)
    for _ in range(frames):
        s.render_frame()
    return s


def reference(spp=16):
    r = rn.ReferenceRenderer(SCENE, W, H, params(seed=5))
    r.enable_light_passes(True)
    r.render(0, spp, 0, r.num_tiles)
    return r


SCENE = scene()


def recombined(p):
    return (p["EMISSION"] + p["ENVIRONMENT"] + p["DIFFUSE_DIRECT"] * p["DIFFUSE_COLOR"]
            + p["GLOSSY_DIRECT"] * p["GLOSSY_COLOR"])


@pytest.mark.parametrize("source", ["restir", "restir_checkerboard", "reference"])
def test_passes_recombine_to_combined(source):
    r = {"restir": lambda: restir(), "restir_checkerboard": lambda: restir(checkerboard=True),
         "reference": lambda: reference()}[source]()
    p = read(r)
    comb = p["COMBINED"]
    assert comb.max() > 0.5  # the scene is lit
    # Float sums against the products of their ratios: equal to rounding.
    np.testing.assert_allclose(recombined(p), comb, rtol=2e-4, atol=2e-5 * comb.max())
    # The colour passes are the albedo's parts (the albedo clamps their sum at 1). The Reference
    # film averages its albedo like the passes; the session's albedo is the last frame's, whose
    # jittered pixel differs at edges, so there only the image mean compares.
    parts = np.minimum(p["DIFFUSE_COLOR"] + p["GLOSSY_COLOR"], 1.0)
    if source == "reference":
        np.testing.assert_allclose(parts, p["ALBEDO"], atol=1e-4)
    else:
        np.testing.assert_allclose(parts.mean(axis=(0, 1)), p["ALBEDO"].mean(axis=(0, 1)), rtol=0.03)
    # Every pass that is a light is non-negative; Shadow is a fraction.
    for k in ("EMISSION", "ENVIRONMENT", "DIFFUSE_DIRECT", "GLOSSY_DIRECT", "DIFFUSE_COLOR", "GLOSSY_COLOR"):
        assert p[k].min() >= 0.0, k
    assert 0.0 <= p["SHADOW"].min() and (source != "reference" or p["SHADOW"].max() <= 1.0 + 1e-6)


def test_each_pass_holds_only_its_light():
    p = read(restir())
    sky = p["ENVIRONMENT"].max(axis=2) > 0
    surface = p["DIFFUSE_COLOR"].max(axis=2) > 0
    # The camera sees sky at the top and floor at the bottom, never both fully in one pixel.
    assert sky[-1].all() and not sky[0].any()
    assert surface[0].all() and not surface[-1].any()
    # The world's radiance is the sky colour where only sky is seen (but for a few pixels next to
    # the visible lamp, whose extra emission samples, frame.emission_samples, also hit the floor).
    pure_sky = sky & ~surface & (p["EMISSION"].max(axis=2) == 0)
    exact = np.abs(p["ENVIRONMENT"][pure_sky] - (0.10, 0.15, 0.25)).max(axis=1) < 1e-6
    assert pure_sky.sum() > 300 and exact.mean() > 0.98
    # Emission: the visible rect lamp and the glowing triangle, a few pixels each, nothing else.
    emit = p["EMISSION"].max(axis=2) > 0
    assert 3 <= emit.sum() < 0.1 * W * H
    assert not (p["DIFFUSE_DIRECT"][~surface] > 0).any() and not (p["GLOSSY_DIRECT"][~surface] > 0).any()
    # Both lobes light the glossy floor; the box is diffuse only.
    floor_px = p["GLOSSY_COLOR"].max(axis=2) > 0
    assert (p["GLOSSY_DIRECT"][floor_px].sum(axis=1) > 0).mean() > 0.5
    box_px = surface & ~floor_px
    assert box_px.sum() > 8
    assert (p["GLOSSY_DIRECT"][box_px] == 0).all()


@pytest.mark.parametrize("resampling", ["NONE", "FUSED", "TEMPORAL_SPATIAL"])
def test_shadow_is_zero_in_a_hard_shadow_and_one_in_the_open(resampling):
    """One point light straight above a box on a floor, seen from above: the box's shadow on the
    floor is a band around it, the rest of the floor is in the open. Shadow's numerator is the
    final (reused) sample, its denominator the initial one: without reuse they are the same
    sample and the open floor reads exactly 1; with reuse, 1 on average."""
    s = rn.Scene()
    add_plane(s, s.add_material(material(base=(0.5, 0.5, 0.5))), half=5.0)
    add_box(s, s.add_material(material(base=(0.5, 0.5, 0.5))), (-0.5, -0.5, 0.0), (0.5, 0.5, 0.3))
    s.add_light(light(rn.LightType.POINT, position=(0.0, 0.0, 0.6), emission=(10.0, 10.0, 10.0), radius=0.0,
                      visible_camera=False))
    s.set_camera(camera((0.0, -0.01, 4.0), (0.0, 0.0, 0.0), half_w=0.4))
    s.commit()
    P = session_params()
    P.frame.resampling = getattr(rn.ResamplingMode, resampling)
    ses = rn.RestirSession(W, H, P)
    ses.enable_light_passes(True)
    ses.set_scene(s)
    for _ in range(16):
        ses.render_frame()
    buf = np.empty(W * H * 3, np.float32)
    ses.read_light_pass(LP.SHADOW, buf)
    sh = buf.reshape(H, W, 3)[..., 0]
    # Film positions -> floor positions (camera straight down from 4 m, tan of the half angle 0.4).
    x = ((np.arange(W) + 0.5) / W * 2 - 1) * 0.4 * 4.0
    y = ((np.arange(H) + 0.5) / H * 2 - 1) * 0.4 * 4.0 * H / W
    X, Y = np.meshgrid(x, y)
    r = np.maximum(abs(X), abs(Y))
    # The box's top edge, 0.5 m out and 0.3 m high, lit from 0.6 m: shadow out to 1.0 m. From the
    # camera the box top covers the floor out to 0.5 * 4 / 3.7 = 0.54 m, and the pixel filter
    # reaches 1.5 px (0.12 m) into the neighbours.
    shadow_band = (r > 0.67) & (r < 0.87)
    open_floor = r > 1.13
    assert shadow_band.sum() > 12 and open_floor.sum() > 200
    assert sh[shadow_band].max() < 1e-6
    if resampling == "NONE":
        assert sh[open_floor].min() > 1.0 - 1e-5
    else:
        assert sh[open_floor].mean() == pytest.approx(1.0, abs=0.04)


def test_enabling_passes_leaves_combined_unchanged():
    def comb(passes):
        s = restir(frames=3, passes=passes, checkerboard=True)
        out = np.empty(W * H * 4, np.float32)
        s.read_accumulated(out)
        return out
    np.testing.assert_array_equal(comb(True), comb(False))
    # And a session without passes reads them as empty (Shadow: fully lit), not as garbage.
    s = restir(frames=1, passes=False)
    buf = np.empty(W * H * 3, np.float32)
    s.read_light_pass(LP.DIFFUSE_DIRECT, buf)
    assert (buf == 0).all()
    s.read_light_pass(LP.SHADOW, buf)
    assert (buf == 1).all()


def test_restir_and_reference_agree_on_every_pass_mean():
    """The per-pass split of a ReSTIR sample is unbiased: over many frames each pass's image mean
    matches the Reference renderer's (unbiased ReSTIR mode: no reuse, so no reuse bias enters)."""
    P = session_params(seed=11)
    P.frame.resampling = rn.ResamplingMode.NONE
    s = rn.RestirSession(W, H, P)
    s.enable_light_passes(True)
    s.set_scene(SCENE)
    for _ in range(48):
        s.render_frame()
    a, b = read(s), read(reference(spp=256))
    for name in ("ENVIRONMENT", "DIFFUSE_COLOR", "GLOSSY_COLOR"):
        np.testing.assert_allclose(a[name].mean(), b[name].mean(), rtol=0.01, err_msg=name)
    # Emission covers about 13 pixels: its mean varies by +-3 % from seed to seed (measured).
    assert a["EMISSION"].mean() == pytest.approx(b["EMISSION"].mean(), rel=0.10)
    for name, col in (("DIFFUSE_DIRECT", "DIFFUSE_COLOR"), ("GLOSSY_DIRECT", "GLOSSY_COLOR")):
        la, lb = (a[name] * a[col]).mean(), (b[name] * b[col]).mean()
        assert la == pytest.approx(lb, rel=0.03), name
    sa, sb = a["SHADOW"][a["DIFFUSE_COLOR"].max(axis=2) > 0].mean(), b["SHADOW"][b["DIFFUSE_COLOR"].max(axis=2) > 0].mean()
    assert sa == pytest.approx(sb, abs=0.03)


def test_reference_clamp_scales_the_parts_with_combined():
    r = rn.ReferenceRenderer(SCENE, W, H, params(seed=5, clamp=0.3))
    r.enable_light_passes(True)
    r.render(0, 8, 0, r.num_tiles)
    p = read(r)
    np.testing.assert_allclose(recombined(p), p["COMBINED"], rtol=2e-4, atol=1e-5)
