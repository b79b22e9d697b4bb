"""The reference image is a function of (scene, params, sample range) only: bit-identical across thread
counts, across renderer instances, and however the sample and tile ranges are split over render() calls;
different seeds give different noise."""
import numpy as np
import pytest

import _restir_native as rn

from _native_scene import add_mesh, add_plane, look_at, material, params, render

W, H = 48, 40  # 2 x 2 tiles of 32 px, the last ones partial
SPP = 8


def scene():
    s = rn.Scene()
    floor = s.add_material(material(kind=rn.MaterialKind.PRINCIPLED, base=(0.7, 0.5, 0.3), roughness=0.35,
                                    metallic=0.2))
    add_plane(s, floor, half=5.0)
    emit = s.add_material(material(kind=rn.MaterialKind.EMISSION, base=(0, 0, 0), emission=(2.0, 1.5, 1.0)))
    add_mesh(s, [(-0.5, 1.0, 0.8), (0.5, 1.0, 0.8), (0.0, 1.2, 1.4)], [(0, 1, 2)], emit, key=3)
    l = rn.Light()
    l.type = rn.LightType.RECT
    l.position = (0.8, -0.3, 1.5)
    l.direction = (0.0, 0.0, -1.0)
    l.axis_u = (0.3, 0.0, 0.0)
    l.axis_v = (0.0, 0.2, 0.0)
    l.emission = (5.0, 5.0, 5.0)
    s.add_light(l)
    p = rn.Light()
    p.type = rn.LightType.POINT
    p.position = (-0.7, 0.2, 1.0)
    p.radius = 0.15
    p.emission = (3.0, 3.0, 3.0)
    s.add_light(p)
    s.set_world((0.05, 0.07, 0.1))
    c = rn.Camera()
    c.type = rn.CameraType.PERSPECTIVE
    c.world_from_camera = look_at((0.0, -3.0, 2.0), (0.0, 0.0, 0.3))
    c.half_width = 0.6
    c.half_height = 0.5
    s.set_camera(c)
    s.commit()
    return s


@pytest.fixture(scope="module")
def sc():
    return scene()


def passes(img):
    return [img.combined, img.depth, img.normal, img.albedo]


def assert_identical(a, b):
    for name, x, y in zip(("combined", "depth", "normal", "albedo"), passes(a), passes(b)):
        assert x.tobytes() == y.tobytes(), f"{name} differs (max abs diff {np.abs(x - y).max():.3g})"


def test_same_seed_bit_identical_across_thread_counts(sc):
    one = render(sc, W, H, spp=SPP, p=params(seed=5, threads=1))
    two = render(sc, W, H, spp=SPP, p=params(seed=5, threads=2))
    many = render(sc, W, H, spp=SPP, p=params(seed=5, threads=7))  # more threads than cores and tiles
    assert one.rgb().max() > 0.0
    assert_identical(one, two)
    assert_identical(one, many)


def test_same_seed_bit_identical_across_renderer_instances(sc):
    assert_identical(render(sc, W, H, spp=SPP, p=params(seed=5)), render(sc, W, H, spp=SPP, p=params(seed=5)))


def test_independent_of_how_samples_and_tiles_are_chunked(sc):
    ref = render(sc, W, H, spp=SPP, p=params(seed=9))
    r = rn.ReferenceRenderer(sc, W, H, params(seed=9))
    t = r.num_tiles
    assert t == 4
    chunks = [
        [(0, SPP, 0, t)],
        [(0, 3, 0, t), (3, 4, 0, t), (4, SPP, 0, t)],
        [(0, 2, 0, 1), (0, 2, 1, t), (2, SPP, 2, t), (2, SPP, 0, 2)],
        [(s, s + 1, k, k + 1) for s in range(SPP) for k in reversed(range(t))],
        [(0, SPP, 0, 1), (0, SPP, 1, 2), (0, SPP, 2, 3), (0, SPP, 3, 100)],  # tile_end past the end
    ]
    for threads in (1, 2):
        for c in chunks:
            img = render(sc, W, H, p=params(seed=9, threads=threads), chunks=c)
            assert_identical(ref, img)


def test_samples_done_counts_the_minimum(sc):
    r = rn.ReferenceRenderer(sc, W, H, params(seed=1))
    r.render(0, 4, 0, 2)
    assert r.samples_done == 0
    r.render(0, 4, 2, r.num_tiles)
    assert r.samples_done == 4
    r.render(4, 4, 0, r.num_tiles)  # empty range
    assert r.samples_done == 4


def test_different_seeds_differ(sc):
    a = render(sc, W, H, spp=SPP, p=params(seed=1))
    b = render(sc, W, H, spp=SPP, p=params(seed=2))
    diff = np.abs(a.combined - b.combined)
    assert (diff > 0).mean() > 0.5, "most pixels should see different noise"
    # ... but the same converged image: the means agree to within noise.
    assert a.rgb().mean() == pytest.approx(b.rgb().mean(), rel=0.05)
    # Geometry passes do not depend on light sampling; they differ only through pixel-filter jitter.
    assert np.isfinite(a.depth).all() and np.isfinite(b.depth).all()


def test_different_sample_ranges_differ(sc):
    """Samples [0, 4) and [4, 8) are different random streams (the sample index enters the RNG)."""
    r1 = rn.ReferenceRenderer(sc, W, H, params(seed=3))
    r1.render(0, 4, 0, r1.num_tiles)
    r2 = rn.ReferenceRenderer(sc, W, H, params(seed=3))
    r2.render(4, 8, 0, r2.num_tiles)
    a, b = np.zeros(W * H * 4, np.float32), np.zeros(W * H * 4, np.float32)
    r1.read_combined(a)
    r2.read_combined(b)
    assert (a != b).mean() > 0.5
