"""Alpha-tested geometry in the core (MaterialDesc.alpha / alpha_tex, the accel's stochastic
alpha filter) against closed forms: a surface of alpha a is passed by a ray with probability
1 - a, so a shadow's transmittance and a camera ray's mix are 1 - a in expectation.

The patch of test_analytic (a Diffuse plane at z = 0 seen from z = 0.5) under a point light at
height 2; a square pane at z = 1 between them, or at z = 0.2 between the camera and the plane.
"""
import numpy as np
import pytest

import _restir_native as rn

from _native_scene import delta_point_light, material, ortho_camera_down, params, render

RHO = 0.5
H = 2.0
I0 = 10.0
LIT = RHO * I0 / (H * H) / np.pi


def _quad(s, z, half, mat):
    pos = np.array([(-half, -half, z), (half, -half, z), (half, half, z), (-half, half, z)], np.float32)
    uvs = np.array([(0, 0), (1, 0), (1, 1), (0, 0), (1, 1), (0, 1)], np.float32)
    mesh = s.add_mesh(pos, np.array([(0, 1, 2), (0, 2, 3)], np.int32), None, uvs, None)
    return s.add_instance(mesh, np.eye(4, dtype=np.float32), np.array([mat], np.int32))


def _scene(pane_z, alpha, pane_color=(0.9, 0.9, 0.9), alpha_tex=None, centre=(0.0, 0.0)):
    s = rn.Scene()
    _quad(s, 0.0, 50.0, s.add_material(material(base=(RHO, RHO, RHO))))
    pm = material(base=pane_color)
    pm.alpha = alpha
    if alpha_tex is not None:
        texels = np.ascontiguousarray(alpha_tex, np.uint8)
        tid = s.add_texture_u8(texels.shape[1], texels.shape[0], texels.ravel(), False)
        r = rn.TextureRef()
        r.texture = tid
        r.channel = 3
        r.interpolation = rn.TexInterpolation.CLOSEST
        pm.alpha_tex = r
    _quad(s, pane_z, 0.5, s.add_material(pm))
    s.add_light(delta_point_light(H, I0))
    s.set_camera(ortho_camera_down(height=0.5, centre=centre))
    s.commit()
    return s


def _mean(s, spp=256, seed=1234):
    img = render(s, spp=spp, p=params(seed=seed)).rgb().astype(np.float64)
    assert np.isfinite(img).all()
    return float(img[..., 0].mean()), img


@pytest.mark.parametrize("alpha", [0.0, 0.3, 0.75, 1.0])
def test_shadow_transmittance_is_one_minus_alpha(alpha):
    m, _ = _mean(_scene(1.0, alpha))
    # 256 spp x 256 pixels of independent Bernoulli shadow tests: sd of the mean ~ 0.002 LIT.
    assert m == pytest.approx(LIT * (1.0 - alpha), abs=0.012 * LIT)


def test_camera_sees_through_with_probability_one_minus_alpha():
    # The pane (albedo 0.9) right under the camera, lit like the plane: its share is alpha.
    alpha = 0.4
    m, _ = _mean(_scene(0.2, alpha))
    pane = 0.9 * I0 / (1.8 * 1.8) / np.pi
    ground = LIT * (1.0 - alpha)  # the pane shadows the patch too
    assert m == pytest.approx(alpha * pane + (1.0 - alpha) * ground, rel=0.02)


def test_textured_alpha_cuts_the_shape_and_is_deterministic():
    # The pane's left half transparent (texel alpha 0), its right half opaque (255), Closest: a
    # patch at x = -0.2 sees the light through the left half (z = 1 crossing at x = -0.1), one at
    # x = +0.2 is shadowed by the right half.
    tex = np.zeros((2, 2, 4), np.uint8)
    tex[:, 1, 3] = 255
    left, a = _mean(_scene(1.0, 1.0, alpha_tex=tex, centre=(-0.2, 0.0)), spp=16)
    right, _ = _mean(_scene(1.0, 1.0, alpha_tex=tex, centre=(0.2, 0.0)), spp=16)
    expected = RHO * I0 * H / (0.04 + H * H) ** 1.5 / np.pi  # I cos / d^2 at x = 0.2
    assert left == pytest.approx(expected, rel=2e-3)
    assert right == 0.0
    _, b = _mean(_scene(1.0, 1.0, alpha_tex=tex, centre=(-0.2, 0.0)), spp=16)
    assert np.array_equal(a, b)  # the same rays decide the same way
