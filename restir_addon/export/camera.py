# Blender camera -> CameraData (image-plane half extents as Blender's viewplane computes them).
#
# Blender (BKE_camera_params_compute_viewplane): the sensor size applies to the "fitted"
# axis: HORIZONTAL -> width, VERTICAL -> height, AUTO -> the larger of width*pixel_aspect_x and
# height*pixel_aspect_y, still using sensor_width. Shifts are in units of that fitted extent.
import math
from dataclasses import replace

import numpy as np

from ..utils import matrix_clear_scale, matrix_to_numpy
from .data import CameraData, ExportError

# Guards against a degenerate projection (lens/ortho scale near 0) without changing sane input.
_MIN_HALF_EXTENT = 1e-8


def fitted_axis(sensor_fit, width, height, pixel_aspect_x=1.0, pixel_aspect_y=1.0):
    """'HORIZONTAL' or 'VERTICAL': which image axis the sensor size applies to."""
    if sensor_fit == "AUTO":
        return "HORIZONTAL" if width * pixel_aspect_x >= height * pixel_aspect_y else "VERTICAL"
    return sensor_fit


def camera_extents(cam, width, height, pixel_aspect_x=1.0, pixel_aspect_y=1.0):
    """(half_width, half_height, shift_x, shift_y) on the z=-1 plane (perspective) or in world
    units (orthographic), for a Blender Camera datablock."""
    fit = fitted_axis(cam.sensor_fit, width, height, pixel_aspect_x, pixel_aspect_y)
    if cam.type == "ORTHO":
        fitted_half = 0.5 * float(cam.ortho_scale)
    else:
        sensor = float(cam.sensor_height if cam.sensor_fit == "VERTICAL" else cam.sensor_width)
        fitted_half = 0.5 * sensor / float(cam.lens)
    fitted_half = max(fitted_half, _MIN_HALF_EXTENT)
    # Physical aspect of the image: pixels times pixel aspect.
    aspect = (width * pixel_aspect_x) / (height * pixel_aspect_y)
    if fit == "HORIZONTAL":
        half_w, half_h = fitted_half, fitted_half / aspect
    else:
        half_w, half_h = fitted_half * aspect, fitted_half
    # A shift of 1.0 moves the image by the full fitted extent (= 2 * fitted_half).
    shift_x = 2.0 * fitted_half * float(cam.shift_x)
    shift_y = 2.0 * fitted_half * float(cam.shift_y)
    return half_w, half_h, shift_x, shift_y


def _check_finite(cam_obj, matrix):
    """ExportError naming every non-finite camera input: NaN or Inf there turns every primary
    ray into NaN, which the core can only render as a silently black image."""
    cam = cam_obj.data
    fields = [("clip start", cam.clip_start), ("clip end", cam.clip_end),
              ("shift X", cam.shift_x), ("shift Y", cam.shift_y)]
    if cam.type == "ORTHO":
        fields.insert(0, ("orthographic scale", cam.ortho_scale))
    else:
        sensor = "sensor height" if cam.sensor_fit == "VERTICAL" else "sensor width"
        fields[:0] = [("focal length", cam.lens),
                      (sensor, cam.sensor_height if cam.sensor_fit == "VERTICAL"
                       else cam.sensor_width)]
    bad = [f"{label} = {float(v)}" for label, v in fields if not math.isfinite(float(v))]
    if not np.all(np.isfinite(matrix)):
        bad.insert(0, "transform (location/rotation/scale or a parent's) contains NaN or Inf")
    if bad:
        raise ExportError(f"Camera '{cam_obj.name}' is not finite: {'; '.join(bad)}")
    if np.any(np.linalg.norm(matrix[:3, :3], axis=0) == 0.0):
        # No direction to normalise back to: the view is undefined (rays of length 0).
        raise ExportError(f"Camera '{cam_obj.name}' has a zero scale on an axis")


def export_camera(cam_obj, width, height, pixel_aspect_x=1.0, pixel_aspect_y=1.0,
                  warnings=None):
    if cam_obj is None:
        raise ExportError("The scene has no active camera (set Scene > Camera)")
    if cam_obj.type != "CAMERA":
        raise ExportError(f"Active camera '{cam_obj.name}' is not a camera object")
    cam = cam_obj.data
    if cam.type == "PANO":
        raise ExportError(f"Camera '{cam_obj.name}': panoramic cameras are not supported")
    if warnings is not None and cam.dof.use_dof:
        warnings.add(f"Camera '{cam_obj.name}': depth of field not supported (ignored: "
                     "everything in focus)", key=("camera-dof", cam_obj.name))
    m_world = matrix_to_numpy(cam_obj.matrix_world, dtype=float)
    _check_finite(cam_obj, m_world)
    half_w, half_h, sx, sy = camera_extents(cam, width, height, pixel_aspect_x, pixel_aspect_y)
    # Finite inputs can still overflow the core's float32 (a 3e38 mm sensor with a shift).
    derived = np.array([half_w, half_h, sx, sy], dtype=np.float64)
    with np.errstate(over="ignore"):
        if not np.all(np.isfinite(derived.astype(np.float32))):
            raise ExportError(f"Camera '{cam_obj.name}': sensor, lens or shift too large "
                              f"(image plane {half_w:g} x {half_h:g}, shift {sx:g}, {sy:g})")
    # Cycles removes the object scale from the camera matrix; so do we.
    m = matrix_clear_scale(m_world)
    clip_start = max(0.0, float(cam.clip_start))
    clip_end = max(clip_start, float(cam.clip_end))
    return CameraData(
        type="ORTHOGRAPHIC" if cam.type == "ORTHO" else "PERSPECTIVE",
        world_from_camera=matrix_to_numpy(m),
        half_width=half_w, half_height=half_h, shift_x=sx, shift_y=sy,
        clip_start=clip_start, clip_end=clip_end,
    )


def crop_camera(camera, full_width, full_height, x0, y0, width, height):
    """Camera that images only the pixel window [x0, x0+width) x [y0, y0+height) of the full
    frame (row 0 = bottom), used for border renders."""
    px_w = 2.0 * camera.half_width / full_width
    px_h = 2.0 * camera.half_height / full_height
    cx = camera.shift_x + (x0 + 0.5 * width) * px_w - camera.half_width
    cy = camera.shift_y + (y0 + 0.5 * height) * px_h - camera.half_height
    return replace(camera, half_width=0.5 * width * px_w, half_height=0.5 * height * px_h,
                   shift_x=cx, shift_y=cy)
