"""Reference integrator with Sobol-Burley random numbers (ReferenceParams.sequence, core/sobol.h).

- Unbiased: it converges to the image of the independent streams (z-tests per block and of the mean,
  on the scene with every light type, a glossy floor, a sun and a world).
- Less noise at equal samples: the per-pixel variance over seeds is well below the independent
  streams' (stratified light selection, light points and BSDF directions).
- Deterministic: the same seed gives the same image for any thread count.
- Sobol-Burley is the default.
"""
import numpy as np

import _restir_native as rn
from _native_scene import add_mesh, material, params
from test_light_tree import W, H, assert_same_image, camera, mixed_scene, render_batches, sphere_light

SOBOL, INDEPENDENT = rn.SampleSequence.SOBOL_BURLEY, rn.SampleSequence.INDEPENDENT


def plate_scene():
    """A glossy plate filling the view under a large rectangle and four sphere lights of unequal
    power: no geometric edges in view, so the noise is that of light selection, light points and
    BSDF directions, the numbers the sequence provides."""
    s = rn.Scene()
    plate = s.add_material(material(kind=rn.MaterialKind.PRINCIPLED, base=(0.6, 0.6, 0.6), roughness=0.4))
    add_mesh(s, [(-10, -10, 0), (10, -10, 0), (10, 10, 0), (-10, 10, 0)], [(0, 1, 2), (0, 2, 3)], plate)
    rect = rn.Light()
    rect.type = rn.LightType.RECT
    rect.position = (0.0, 0.0, 2.0)
    rect.direction = (0.0, 0.0, -1.0)
    rect.axis_u, rect.axis_v = (1.5, 0.0, 0.0), (0.0, 1.0, 0.0)
    rect.emission = (3.0, 3.0, 3.0)
    rect.key = 1
    s.add_light(rect)
    for k, (pos, power) in enumerate([((1.5, 1.0, 1.0), 40.0), ((-1.5, 0.5, 0.6), 10.0),
                                      ((0.5, -1.5, 1.5), 80.0), ((-1.0, -1.0, 0.8), 5.0)]):
        s.add_light(sphere_light(pos, power, radius=0.2, key=2 + k))
    s.set_camera(camera((0.0, 0.0, 4.0), (0.0, 0.01, 0.0), half_w=0.5))
    s.commit()
    return s


def test_default_is_sobol_burley():
    assert rn.ReferenceParams().sequence == SOBOL


def test_sobol_burley_converges_to_the_independent_image():
    s = mixed_scene()
    sob = render_batches(s, range(400, 432), 32, sequence=SOBOL)
    ind = render_batches(s, range(500, 532), 32, sequence=INDEPENDENT)
    assert_same_image(sob, ind)
    # Here the noise of visibility and of the pixel filter over edges dominates, which the sequence
    # does not stratify (measured 2026-12-25: variance 0.98x / 0.93x / 0.86x of the independent
    # streams' at 8 / 32 / 128 spp). Where the sampled numbers decide the noise it falls steeply:


def test_sobol_burley_has_less_noise_where_the_sampled_numbers_decide_it():
    s = plate_scene()
    sob = render_batches(s, range(600, 616), 128, sequence=SOBOL)
    ind = render_batches(s, range(700, 716), 128, sequence=INDEPENDENT)
    assert_same_image(sob, ind)
    ratio = sob.var(0, ddof=1).sum() / ind.var(0, ddof=1).sum()
    # Measured 2026-12-25 (16 seeds): 0.97 / 0.80 / 0.59 / 0.37 at 1 / 32 / 128 / 512 spp: the
    # stratification pays as the samples grow (one sample of a random scramble is uniform).
    print(f"\nvariance over seeds at 128 spp, Sobol-Burley / independent: {ratio:.3f}")
    assert ratio < 0.75, ratio


def test_sobol_burley_image_does_not_depend_on_the_thread_count():
    s = mixed_scene()
    imgs = []
    for threads in (1, 2):
        r = rn.ReferenceRenderer(s, W, H, params(seed=9, threads=threads, sequence=SOBOL))
        r.render(0, 8, 0, r.num_tiles)
        buf = np.zeros(W * H * 4, np.float32)
        r.read_combined(buf)
        assert np.isfinite(buf).all()
        imgs.append(buf)
    assert np.array_equal(imgs[0], imgs[1])
