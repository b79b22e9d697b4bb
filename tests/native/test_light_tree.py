"""Reference integrator with light-tree selection (native/src/restir/scene/light_tree.h).

- The case power selection gets wrong: a dim light inside a closed room with 1000 bright emitters
  outside. The walls occlude the outside emitters, so the room must look as if it were alone.
- Tree and power selection are both unbiased: they converge to the same image (z-test over seeds).
- MIS uses the tree pmf: a room light that BSDF rays hit often, among bright occluded emitters,
  renders as the room alone.
"""
import math

import numpy as np
import pytest

import _restir_native as rn
from _native_scene import add_mesh, look_at, material, params

W, H = 32, 24
TREE, POWER = rn.LightSelection.TREE, rn.LightSelection.POWER


def add_box(s, mat, lo, hi):
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    v = [(x, y, z) for x in (x0, x1) for y in (y0, y1) for z in (z0, z1)]
    faces = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    tris = []
    for a, b, c, d in faces:
        tris += [(a, b, c), (a, c, d)]
    return add_mesh(s, v, tris, mat)


def camera(eye, target, half_w=0.6):
    c = rn.Camera()
    c.world_from_camera = look_at(eye, target)
    c.half_width = half_w
    c.half_height = half_w * H / W
    c.clip_start = 0.01
    c.clip_end = 1000.0
    return c


def sphere_light(pos, strength, radius=0.1, key=0):
    l = rn.Light()
    l.type = rn.LightType.POINT
    l.position = pos
    l.emission = (strength,) * 3
    l.radius = radius
    l.key = key
    return l


def room_scene(n_outside, seed=7, light_radius=0.1):
    """A closed 4 x 4 x 3 m room lit by one 5 W/sr sphere light; outside, `n_outside` emissive
    triangles of radiance 1e4 on a ring 6 to 30 m away (each ~100x the room light's power)."""
    s = rn.Scene()
    add_box(s, s.add_material(material(base=(0.6, 0.6, 0.6))), (-2.0, -2.0, 0.0), (2.0, 2.0, 3.0))
    s.add_light(sphere_light((0.3, -0.2, 2.4), 5.0, radius=light_radius))
    if n_outside:
        rng = np.random.default_rng(seed)
        r = rng.uniform(6.0, 30.0, n_outside)
        phi = rng.uniform(0.0, 2.0 * math.pi, n_outside)
        c = np.stack([r * np.cos(phi), r * np.sin(phi), rng.uniform(0.0, 5.0, n_outside)], 1)
        v = np.repeat(c, 3, axis=0) + rng.uniform(-0.3, 0.3, (3 * n_outside, 3))
        tris = np.arange(3 * n_outside, dtype=np.int32).reshape(-1, 3)
        add_mesh(s, v, tris, s.add_material(material(kind=rn.MaterialKind.EMISSION, emission=(1e4,) * 3)), key=1)
    s.set_camera(camera((1.6, 1.6, 1.6), (-2.0, -1.0, 0.6)))
    s.commit()
    return s


def mixed_scene(small_lights=True):
    """Open scene with every light type, occluders, a glossy floor, a sun and a world. Without
    `small_lights` no sun and a larger spot: BSDF sampling alone then finds every light often."""
    s = rn.Scene()
    floor = s.add_material(material(kind=rn.MaterialKind.PRINCIPLED, base=(0.5, 0.5, 0.5), roughness=0.3))
    add_mesh(s, [(-20, -20, 0), (20, -20, 0), (20, 20, 0), (-20, 20, 0)], [(0, 1, 2), (0, 2, 3)], floor)
    add_box(s, s.add_material(material(base=(0.7, 0.3, 0.2))), (-0.5, -0.5, 0.0), (0.5, 0.5, 1.0))
    s.add_light(sphere_light((1.5, 0.5, 1.5), 20.0, key=1))
    spot = sphere_light((-1.0, 1.5, 2.0), 200.0, radius=0.05 if small_lights else 0.3, key=2)
    spot.type = rn.LightType.SPOT
    spot.direction = (0.3, -0.4, -1.0)
    spot.spot_half_angle = 0.5
    s.add_light(spot)
    rect = rn.Light()
    rect.type = rn.LightType.RECT
    rect.position = (0.0, -1.5, 2.5)
    rect.direction = (0.0, 0.3, -1.0)
    rect.axis_u, rect.axis_v = (0.4, 0.0, 0.0), (0.0, 0.3, 0.09)
    rect.emission = (30.0, 30.0, 30.0)
    rect.key = 3
    s.add_light(rect)
    disk = rn.Light()
    disk.type = rn.LightType.DISK
    disk.position = (-2.0, -1.0, 0.8)
    disk.direction = (1.0, 0.2, -0.2)
    disk.axis_u, disk.axis_v = (0.0, 0.3, 0.0), (0.0, 0.0, 0.3)
    disk.emission = (50.0, 40.0, 30.0)
    disk.key = 4
    s.add_light(disk)
    sun = rn.Light()
    sun.type = rn.LightType.SUN
    sun.direction = (0.4, 0.3, -1.0)
    sun.emission = (0.5, 0.5, 0.5)
    sun.sun_half_angle = 0.02
    sun.key = 5
    if small_lights:
        s.add_light(sun)
    # Emissive triangles at varied distances.
    rng = np.random.default_rng(3)
    n = 60
    c = np.stack([rng.uniform(-8, 8, n), rng.uniform(-8, 8, n), rng.uniform(0.3, 3.0, n)], 1)
    v = np.repeat(c, 3, axis=0) + rng.uniform(-0.25, 0.25, (3 * n, 3))
    add_mesh(s, v, np.arange(3 * n, dtype=np.int32).reshape(-1, 3),
             s.add_material(material(kind=rn.MaterialKind.EMISSION, emission=(20.0, 10.0, 5.0))), key=6)
    s.set_world((0.02, 0.03, 0.05))
    s.set_camera(camera((3.5, 3.0, 2.5), (0.0, 0.0, 0.5)))
    s.commit()
    return s


def render_batches(scene, seeds, spp, **kw):
    """Per-seed images [K, H, W] (luminance-like mean of RGB), each an independent estimate."""
    out = []
    for seed in seeds:
        r = rn.ReferenceRenderer(scene, W, H, params(seed=seed, **kw))
        r.render(0, spp, 0, r.num_tiles)
        buf = np.zeros(W * H * 4, np.float32)
        r.read_combined(buf)
        out.append(buf.reshape(H, W, 4)[..., :3].mean(-1).astype(np.float64))
    return np.array(out)


def block_z(a, b, block=4):
    """Welch z per block of block x block pixels between two sets of independent batches [K, H, W]."""
    def blocks(x):
        k = x.shape[0]
        return x.reshape(k, H // block, block, W // block, block).mean((2, 4)).reshape(k, -1)
    ba, bb = blocks(a), blocks(b)
    ma, mb = ba.mean(0), bb.mean(0)
    se = np.sqrt(ba.var(0, ddof=1) / ba.shape[0] + bb.var(0, ddof=1) / bb.shape[0])
    return (ma - mb) / np.maximum(se, 1e-30 + 1e-9 * np.abs(ma + mb)), ma, mb


# 48 blocks per image, Sidak-corrected two-sided 1e-3 per test: |z| < ~4.5.
Z_MAX = 4.6


def test_dim_room_light_among_bright_outside_emitters():
    alone = room_scene(0)
    crowded = room_scene(1000)
    # 48 seeds: the tree side's noise is heavy-tailed where it gives the room light a small share,
    # and with the room alone nearly noiseless (stratified filter positions) a 10-seed z-test read
    # that as a bias (one block at z -8.2; at 200 seeds that block is within 2 and the max is 2.7).
    seeds = list(range(100, 148))
    ref = render_batches(alone, seeds, 16, light_selection=POWER)  # one light: selection is exact
    tree = render_batches(crowded, [s + 1000 for s in seeds], 16, light_selection=TREE)
    z, m_tree, m_ref = block_z(tree, ref)
    assert m_ref.min() > 0.0
    assert np.abs(z).max() < Z_MAX, (np.abs(z).max(), m_tree.mean(), m_ref.mean())
    # Noise at equal samples against the room alone: power selection leaves ~98 % of the pixels
    # black at 16 spp (the bug of issue 10: the room light has a 1e-5 power share), the tree
    # gives the room light about a quarter of the samples.
    power = render_batches(crowded, seeds, 16, light_selection=POWER)
    assert (power == 0.0).mean() > 0.9 and (tree == 0.0).mean() < 0.05
    truth = ref.mean(0)
    rel_mse = lambda x: (((x - truth) ** 2).mean((1, 2)) / (truth ** 2).mean()).mean()
    assert rel_mse(tree) < 0.02 * rel_mse(power), (rel_mse(tree), rel_mse(power))


def assert_same_image(a, b):
    """Two sets of independent batches [K, H, W] estimate the same image: per block (Z_MAX) and in
    the image mean, judged by their own spread (per-seed means scatter by 5-6 %: a fixed 2 %
    tolerance was a one-sigma test at 12 seeds)."""
    z, _, m_b = block_z(a, b)
    assert m_b.min() > 0.0
    assert np.abs(z).max() < Z_MAX, (np.abs(z).max(), np.argmax(np.abs(z)))
    ma, mb = a.mean((1, 2)), b.mean((1, 2))
    z_mean = (ma.mean() - mb.mean()) / math.sqrt(ma.var(ddof=1) / ma.size + mb.var(ddof=1) / mb.size)
    assert abs(z_mean) < 4.0, (z_mean, ma.mean(), mb.mean())


def test_tree_and_power_selection_converge_to_the_same_image():
    s = mixed_scene()
    tree = render_batches(s, range(200, 248), 16, light_selection=TREE)
    power = render_batches(s, range(300, 348), 16, light_selection=POWER)
    assert_same_image(tree, power)


def test_tree_pmf_in_mis_weights():
    """The BSDF technique's MIS weight must use the pmf the tree samples with. The dim room with a
    0.5 m room light, so BSDF rays hit it often: the tree gives it about a quarter of the samples,
    power selection a 1e-5 share. With the power pmf in the BSDF weight (mutation-checked), BSDF
    hits of the room light count almost fully on top of light sampling's share: +16 % in the mean,
    max block |z| 20. Both sides use light + BSDF sampling, whose noise is light-tailed here (per-seed
    spread 1.6 %). A comparison with light sampling alone is not: on the mixed scene's glossy floor
    under the world, cosine-sampled world light at grazing view has a median of 1536 samples 11 %
    below its mean, which a 16-seed z-test reads as a bias (max block |z| 4-8 at 32 spp)."""
    alone = room_scene(0, light_radius=0.5)
    crowded = room_scene(1000, light_radius=0.5)
    tree = render_batches(crowded, range(400, 416), 16, light_selection=TREE)
    ref = render_batches(alone, range(600, 616), 16, light_selection=POWER)  # one light: exact pmf
    z, _, _ = block_z(tree, ref)
    assert np.abs(z).max() < Z_MAX, np.abs(z).max()
    assert tree.mean() == pytest.approx(ref.mean(), rel=0.02)


def test_light_selection_parameter():
    p = rn.ReferenceParams()
    # The tree: within 1.4x of Cycles' noise at 16 spp on the six benchmark scenes (docs/light-tree.md).
    assert p.light_selection == TREE
    p.light_selection = POWER
    assert p.light_selection == POWER
    p.light_selection = TREE
    assert p.light_selection == TREE


def test_session_reference_mode_follows_use_light_tree():
    # The viewport's and the session's Reference mode build their ReferenceRenderer from
    # FrameParams.use_light_tree (scene.restir.use_light_tree): in the crowded room the tree finds
    # the room light (few black pixels), power selection leaves most pixels black.
    s = room_scene(1000)

    def black_share(use_tree):
        P = rn.RestirParams()
        assert P.frame.use_light_tree  # the default, as the property's
        P.frame.mode = rn.RenderMode.REFERENCE
        P.frame.use_light_tree = use_tree
        P.frame.threads = 2
        sess = rn.RestirSession(W, H, P)
        sess.set_scene(s)
        for _ in range(4):
            sess.render_frame()
        out = np.empty(W * H * 4, np.float32)
        sess.read_accumulated(out)
        rgb = out.reshape(H, W, 4)[..., :3]
        assert np.isfinite(rgb).all()
        return (rgb.max(-1) == 0.0).mean()

    assert black_share(True) < 0.05
    assert black_share(False) > 0.8
