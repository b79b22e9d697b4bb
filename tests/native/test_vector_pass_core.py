"""The native Vector pass (render/vector_pass.h) against closed forms: a plane seen by an
orthographic camera moves by a known number of pixels; the camera's own motion; instances unknown
at the other frame; bad transforms; no steps; thread-count independence."""
import numpy as np
import pytest

import _restir_native as rn
from _native_scene import add_mesh, material, ortho_camera_down, translation

W, H = 32, 24
HALF_W, HALF_H = 2.0, 1.5  # world units: 8 px per unit in both axes


def _camera(x=0.0, y=0.0):
    c = ortho_camera_down(height=5.0, half=HALF_W, centre=(x, y))
    c.half_height = HALF_H
    return c


def _scene(keys=(7,)):
    """A large ground square (key 7, z = 0) and, for a second key, a small square above it."""
    s = rn.Scene()
    m = s.add_material(material())
    add_mesh(s, [(-10, -10, 0), (10, -10, 0), (10, 10, 0), (-10, 10, 0)], [(0, 1, 2), (0, 2, 3)], m, key=keys[0])
    if len(keys) > 1:
        add_mesh(s, [(-0.5, -0.5, 1), (0.5, -0.5, 1), (0.5, 0.5, 1), (-0.5, 0.5, 1)], [(0, 1, 2), (0, 2, 3)], m,
                 key=keys[1])
    s.commit()
    return s


def _step(camera, moves):
    keys = np.array(list(moves), dtype=np.int64)
    mats = np.stack([translation(*moves[k]) for k in moves]) if moves else np.zeros((0, 4, 4), np.float32)
    return rn.MotionStep(camera, keys, np.ascontiguousarray(mats, dtype=np.float32))


def _run(scene, camera, pre, post, threads=2, samples=4):
    p = rn.VectorPassParams()
    p.samples = samples
    p.threads = threads
    out = np.full(W * H * 4, np.nan, dtype=np.float32)
    rn.vector_pass(scene, camera, pre, post, W, H, p, out)
    return out.reshape(H, W, 4)


def test_object_motion_in_pixels_with_y_up():
    s = _scene()
    cam = _camera()
    # The ground was 0.25 units to -x and 0.5 to -y one frame ago, and will be 0.25 / 0.5 further
    # in +x / +y: (pre - now) = (-2, -4) px, (now - post) = (-2, -4) px (8 px per unit, y up).
    v = _run(s, cam, _step(cam, {7: (-0.25, -0.5, 0)}), _step(cam, {7: (0.25, 0.5, 0)}))
    np.testing.assert_allclose(v.reshape(-1, 4), np.tile([-2.0, -4.0, -2.0, -4.0], (W * H, 1)), atol=1e-4)


def test_camera_motion_moves_the_image_the_other_way():
    s = _scene()
    cam = _camera()
    # The camera was 0.5 units to +x: the ground sat 4 px further left in its image.
    v = _run(s, cam, _step(_camera(x=0.5), {}), None)
    np.testing.assert_allclose(v[..., 0], -4.0, atol=1e-4)
    np.testing.assert_allclose(v[..., 1:], 0.0, atol=1e-6)


def test_unknown_instances_keep_their_transform_and_missing_steps_give_zero():
    s = _scene(keys=(7, 9))
    cam = _camera()
    v = _run(s, cam, _step(cam, {9: (0.0, 1.0, 0.0)}), None)
    moving = np.abs(v[..., 1]) > 0
    # Only the small square (key 9, 8 x 8 px in the middle) moved: it was 1 unit = 8 px further up.
    assert 40 <= moving.sum() <= 8 * 8 + 4 * 12
    full = v[..., 1] > 7.99
    np.testing.assert_allclose(v[..., 1][full], 8.0, atol=1e-3)
    assert full.sum() >= 36
    assert (v[~moving] == 0).all()
    assert (_run(s, cam, None, None) == 0).all()


def test_bad_input_is_dropped_not_propagated():
    s = _scene()
    cam = _camera()
    nan = np.full((1, 4, 4), np.nan, dtype=np.float32)
    step = rn.MotionStep(cam, np.array([7], np.int64), nan)
    assert step.num_objects == 0  # a non-finite transform is ignored: the instance stands still
    assert (_run(s, cam, step, step) == 0).all()
    singular = np.zeros((1, 4, 4), dtype=np.float32)
    assert rn.MotionStep(cam, np.array([7], np.int64), singular).num_objects == 0
    with pytest.raises(ValueError):
        rn.MotionStep(cam, np.array([7, 8], np.int64), nan)
    # A point that was behind a perspective camera: that half is dropped, never Inf.
    persp = rn.Camera()
    persp.world_from_camera = translation(0, 0, 5)
    persp.half_width, persp.half_height = 0.4, 0.3
    behind = rn.Camera()
    behind.world_from_camera = translation(0, 0, -5)
    behind.half_width, behind.half_height = 0.4, 0.3
    v = _run(s, persp, _step(behind, {}), _step(persp, {7: (0, 0, 1e30)}))
    assert np.isfinite(v).all() and (v == 0).all()
    with pytest.raises(ValueError):
        rn.vector_pass(s, cam, None, None, W, H, rn.VectorPassParams(), np.zeros(7, np.float32))


def test_the_same_vectors_whatever_the_thread_count():
    s = _scene(keys=(7, 9))
    cam = _camera()
    pre, post = _step(_camera(x=0.3), {9: (0.2, 0.1, 0)}), _step(cam, {9: (-0.4, 0.3, 0.2)})
    a = _run(s, cam, pre, post, threads=1, samples=8)
    b = _run(s, cam, pre, post, threads=2, samples=8)
    np.testing.assert_array_equal(a, b)
    # Silhouette pixels of the small square average the square and the ground (fractions of its
    # motion), as Cycles averages over its samples.
    z = a[..., 2]  # now - next: 0 on the ground, 0.4 units = 3.2 px on the square
    assert (np.abs(z - 3.2) < 1e-3).sum() >= 36 and (z == 0).sum() > 500
    frac = (np.abs(z) > 1e-3) & (np.abs(z - 3.2) > 1e-3)
    assert 10 < frac.sum() < 60
    assert ((z[frac] > 0) & (z[frac] < 3.2)).all()
