"""World environment maps through the native API (docs/environment.md): the map path against the
constant world's closed form (a constant map must render what the constant world renders), in the
Reference integrator and in ReSTIR's RIS and ReSTIR modes; the pixel buffer is read in place
(.noconvert()); bad maps (NaN/Inf, zero, 1x1, huge values, a bad rotation) never crash and never
give NaN. The comparison with Cycles is tests/render/test_vs_cycles.py (world_env_* scenes)."""
import math

import numpy as np
import pytest

import _restir_native as rn

from _native_scene import add_plane, material, ortho_camera_down, params, render

RHO = 0.5
W = H = 16


def plane_scene():
    s = rn.Scene()
    add_plane(s, s.add_material(material(base=(RHO, RHO, RHO))))
    s.set_camera(ortho_camera_down(height=0.5, half=1.0))
    return s


def constant_map(value, h=8, w=16, channels=4):
    px = np.ones((h, w, channels), np.float32)
    px[..., :3] = value
    return px


def session_image(scene, mode, passes, resampling=None):
    P = rn.RestirParams()
    P.frame.mode = mode
    if resampling is not None:
        P.frame.resampling = resampling
    P.frame.threads = 2
    P.frame.seed = 7
    sess = rn.RestirSession(W, H, P)
    sess.set_scene(scene)
    for _ in range(passes):
        sess.render_frame()
    out = np.empty(W * H * 4, np.float32)
    sess.read_accumulated(out)
    return out.reshape(H, W, 4)


def check_mean(rgb, expected, rel, what):
    v = np.asarray(rgb, np.float64)
    assert np.isfinite(v).all(), what
    px = v.reshape(-1, v.shape[-1])[:, :3]
    mean = px.mean(axis=0)
    se = px.std(axis=0, ddof=1) / math.sqrt(px.shape[0])
    exp = np.asarray(expected, np.float64)
    assert (4.0 * se < rel * exp).all(), f"{what}: too noisy to test (se {se})"
    assert (np.abs(mean - exp) <= rel * exp).all(), (
        f"{what}: rendered {mean} +- {se}, constant world's closed form {exp}")


# ---- A constant map renders the constant world ----------------------------------------------------------

COLOUR = (0.6, 0.8, 1.1)


@pytest.mark.parametrize("interp", ["LINEAR", "CLOSEST"])
def test_constant_map_gives_the_constant_worlds_radiance_reference(interp):
    """An unoccluded plane under a constant sky L: irradiance pi L, radiance albedo x L, for the
    map (scale x texels) exactly as for set_world(L) (test_analytic.py::test_constant_world)."""
    s = plane_scene()
    s.set_world((2.0, 2.0, 2.0))
    s.set_world_map(constant_map(np.array(COLOUR, np.float32) / 2.0), interpolation=getattr(rn.EnvInterpolation, interp))
    rep = s.commit()
    assert rep["world_light"] and rep["warnings"] == []
    img = render(s, W, H, spp=256)
    check_mean(img.rgb(), [RHO * c for c in COLOUR], 0.01, f"constant map, {interp}")
    assert img.stats["nonfinite_samples"] == 0


@pytest.mark.parametrize("mode", ["RIS", "RESTIR"])
def test_constant_map_gives_the_constant_worlds_radiance_restir(mode):
    s = plane_scene()
    s.set_world((1.0, 1.0, 1.0))
    s.set_world_map(constant_map(np.array(COLOUR, np.float32)))
    s.commit()
    img = session_image(s, getattr(rn.RenderMode, mode), passes=96)
    check_mean(img[..., :3], [RHO * c for c in COLOUR], 0.015, f"constant map, {mode}")


def test_map_importance_sampling_finds_a_small_sun():
    """A 2x1-texel sun in a black 64x32 map: the plane's radiance is albedo/pi x the sun's
    irradiance (its texels' solid angle x cos), which only an importance-sampled map finds at
    16 spp without noise dominating (cosine sampling would hit 2 texels in ~2000)."""
    h, w = 32, 64
    px = np.zeros((h, w, 3), np.float32)
    y, x = 26, 20  # sun row and column (image row 0 = bottom)
    px[y, x:x + 2] = 1000.0
    s = plane_scene()
    s.set_world((1.0, 1.0, 1.0))
    s.set_world_map(px, interpolation=rn.EnvInterpolation.CLOSEST)
    s.commit()
    # Irradiance of the two texels: L x solid angle x cos(theta), with the row's exact band.
    z0 = -math.cos(math.pi * y / h)
    z1 = -math.cos(math.pi * (y + 1) / h)
    omega = 2 * (2 * math.pi / w) * (z1 - z0)
    cos_t = 0.5 * (z0 + z1)  # mean of cos over the band (uniform in cos)
    e = 1000.0 * omega * cos_t
    img = render(s, W, H, spp=16)
    check_mean(img.rgb(), [RHO * e / math.pi] * 3, 0.01, "sun texels")


# ---- Buffers -----------------------------------------------------------------------------------------

def test_pixels_are_taken_as_float32_c_contiguous_without_conversion():
    s = plane_scene()
    with pytest.raises(TypeError):
        s.set_world_map(np.ones((4, 8, 4), np.float64))
    with pytest.raises(TypeError):
        s.set_world_map(np.ones((8, 4, 4), np.float32).transpose(1, 0, 2))
    with pytest.raises(ValueError):
        s.set_world_map(np.ones((4, 8, 2), np.float32))
    s.set_world_map(np.ones((4, 8, 3), np.float32))
    info = s.world_map_info
    assert (info["width"], info["height"]) == (8, 4)
    assert info["integral"] == pytest.approx((4 * math.pi,) * 3, rel=1e-5)


def test_srgb_transfer_and_rotation():
    """SRGB: Cycles' sRGB curve (0.5 -> 0.21404); the rotation maps world to map directions."""
    s = plane_scene()
    s.set_world((1.0, 1.0, 1.0))
    s.set_world_map(constant_map(0.5), transfer=rn.EnvTransfer.SRGB,
                    rotation=np.array([[0, -1, 0], [1, 0, 0], [0, 0, 1]], np.float32))
    rep = s.commit()
    assert rep["warnings"] == []
    lin = ((0.5 + 0.055) / 1.055) ** 2.4
    assert s.world_map_info["integral"][0] == pytest.approx(4 * math.pi * lin, rel=1e-5)


# ---- Bad maps ----------------------------------------------------------------------------------------------

def check_finite_everywhere(s, what):
    img = render(s, W, H, spp=8)
    for name in ("combined", "depth", "normal", "albedo"):
        assert np.isfinite(getattr(img, name)).all(), f"{what}: non-finite {name}"
    assert img.stats["nonfinite_samples"] == 0, what
    for mode in ("RIS", "RESTIR"):
        out = session_image(s, getattr(rn.RenderMode, mode), passes=4)
        assert np.isfinite(out).all(), f"{what}: non-finite {mode} image"
    return img


def test_nan_inf_negative_and_huge_pixels():
    px = constant_map(0.3)
    px[1, 2, 0] = np.nan
    px[2, 3, :3] = np.inf
    px[3, 4, 1] = -np.inf
    px[4, 5, 2] = -2.0
    px[5, 6, :3] = 3.0e38
    px[6, 7, :3] = 1e30
    s = plane_scene()
    s.set_world((1e3, 1e3, 1e3))  # scale x huge texels: beyond float without the clamp
    s.set_world_map(px)
    rep = s.commit()
    text = " | ".join(rep["warnings"])
    assert "5 NaN/Inf" in text and "1 negative" in text and "clamped" in text, text
    img = check_finite_everywhere(s, "bad pixels")
    assert img.rgb().max() > 0.0


def test_zero_map_builds_no_world_light():
    s = plane_scene()
    s.set_world((1.0, 1.0, 1.0))
    s.set_world_map(np.zeros((8, 16, 3), np.float32))
    rep = s.commit()
    assert not rep["world_light"] and rep["lights"] == 0
    assert any("black everywhere" in w for w in rep["warnings"])
    img = check_finite_everywhere(s, "zero map")
    assert img.rgb().max() == 0.0


def test_one_by_one_map_is_a_constant_world():
    s = plane_scene()
    s.set_world((1.0, 1.0, 1.0))
    s.set_world_map(np.full((1, 1, 3), 0.8, np.float32))
    s.commit()
    img = check_finite_everywhere(s, "1x1 map")
    check_mean(img.rgb(), [RHO * 0.8] * 3, 0.05, "1x1 map")


def test_bad_rotation_is_repaired_with_a_warning():
    s = plane_scene()
    s.set_world((1.0, 1.0, 1.0))
    s.set_world_map(constant_map(1.0), rotation=np.array([[2, 0, 0], [0, np.nan, 0], [0, 0, 1]], np.float32))
    rep = s.commit()
    assert any("rotation" in w for w in rep["warnings"])
    check_finite_everywhere(s, "bad rotation")
