# Camera export: half extents and shifts against Blender's own projection matrix.
import bpy
import numpy as np
import pytest

from restir_addon.export import ExportError, crop_camera
from restir_test_helpers import add_camera, export

CASES = [
    # (sensor_fit, width, height, pixel_aspect_x, pixel_aspect_y)
    ("AUTO", 1920, 1080, 1.0, 1.0),
    ("AUTO", 1080, 1920, 1.0, 1.0),
    ("AUTO", 200, 100, 1.0, 3.0),     # pixel aspect makes the image physically taller
    ("HORIZONTAL", 640, 480, 1.0, 1.0),
    ("HORIZONTAL", 480, 640, 1.0, 1.0),
    ("VERTICAL", 640, 480, 1.0, 1.0),
    ("VERTICAL", 480, 640, 2.0, 1.0),
]


def _blender_projection(cam_ob, scene, w, h, pax, pay):
    scene.render.pixel_aspect_x, scene.render.pixel_aspect_y = pax, pay
    dg = bpy.context.evaluated_depsgraph_get()
    return np.array(cam_ob.calc_matrix_camera(dg, x=w, y=h, scale_x=pax, scale_y=pay))


@pytest.mark.parametrize("ortho", [False, True], ids=["persp", "ortho"])
@pytest.mark.parametrize("fit,w,h,pax,pay", CASES)
def test_extents_match_blender_projection(scene, ortho, fit, w, h, pax, pay):
    cam_ob = add_camera(ortho_scale=7.0 if ortho else None, sensor_fit=fit, lens=35.0,
                        sensor_width=36.0, sensor_height=20.0, shift_x=0.13, shift_y=-0.21)
    P = _blender_projection(cam_ob, scene, w, h, pax, pay)
    sd = export(w, h)
    c = sd.camera
    assert c.type == ("ORTHOGRAPHIC" if ortho else "PERSPECTIVE")
    # Perspective: P00 = 1/half_w, P02 = shift_x/half_w (off-centre frustum);
    # orthographic: P00 = 1/half_w, P03 = -shift_x/half_w.
    assert 1.0 / c.half_width == pytest.approx(P[0, 0], rel=1e-5)
    assert 1.0 / c.half_height == pytest.approx(P[1, 1], rel=1e-5)
    if ortho:
        assert -c.shift_x / c.half_width == pytest.approx(P[0, 3], rel=1e-5, abs=1e-7)
        assert -c.shift_y / c.half_height == pytest.approx(P[1, 3], rel=1e-5, abs=1e-7)
    else:
        assert c.shift_x / c.half_width == pytest.approx(P[0, 2], rel=1e-5, abs=1e-7)
        assert c.shift_y / c.half_height == pytest.approx(P[1, 2], rel=1e-5, abs=1e-7)


def test_default_camera_numbers(scene):
    add_camera(lens=50.0, sensor_width=36.0, clip_start=0.25, clip_end=250.0)
    c = export(1920, 1080).camera
    assert c.half_width == pytest.approx(0.36)
    assert c.half_height == pytest.approx(0.36 * 1080 / 1920)
    assert (c.clip_start, c.clip_end) == pytest.approx((0.25, 250.0))
    # Shift is in units of the larger (fitted) dimension: 0.5 moves by a full half image.
    scene.camera.data.shift_x = 0.5
    assert export(1920, 1080).camera.shift_x == pytest.approx(0.36)


def test_camera_matrix_scale_removed(scene):
    cam = add_camera(location=(1, 2, 3), rotation=(0.5, 0.1, 0.3))
    cam.scale = (2, 2, 2)
    m = export().camera.world_from_camera
    assert m.dtype == np.float32 and m.shape == (4, 4)
    np.testing.assert_allclose(np.linalg.norm(m[:3, :3], axis=0), 1.0, atol=1e-6)
    np.testing.assert_allclose(m[:3, 3], (1, 2, 3), atol=1e-6)
    cam.scale = (1, 1, 1)
    bpy.context.view_layer.update()
    np.testing.assert_allclose(m, np.array(cam.matrix_world), atol=1e-6)


def test_camera_override(scene):
    add_camera(location=(0, 0, 5))
    other = add_camera(location=(7, 0, 0))
    scene.camera = bpy.data.objects[0]
    assert export(camera_object=other).camera.world_from_camera[0, 3] == pytest.approx(7)


def test_no_camera_is_a_clear_error(scene):
    with pytest.raises(ExportError, match="no active camera"):
        export()


def test_crop_camera_window(scene):
    add_camera(shift_x=0.1)
    full = export(100, 50).camera
    crop = crop_camera(full, 100, 50, 25, 10, 50, 20)
    px = 2 * full.half_width / 100
    assert crop.half_width == pytest.approx(25 * px)
    assert crop.half_height == pytest.approx(10 * px)
    # Window left edge = full left edge + 25 px; bottom edge = full bottom + 10 px.
    assert crop.shift_x - crop.half_width == pytest.approx(full.shift_x - full.half_width + 25 * px)
    assert crop.shift_y - crop.half_height == pytest.approx(
        full.shift_y - full.half_height + 10 * px)
    same = crop_camera(full, 100, 50, 0, 0, 100, 50)
    for f in ("half_width", "half_height", "shift_x", "shift_y"):
        assert getattr(same, f) == pytest.approx(getattr(full, f), abs=1e-12)


def test_panoramic_camera_rejected(scene):
    add_camera(type="PANO")
    with pytest.raises(ExportError, match="panoramic"):
        export()


def test_dof_warns(scene):
    cam = add_camera()
    cam.data.dof.use_dof = True
    sd = export()
    assert any("depth of field" in w for w in sd.warnings)
