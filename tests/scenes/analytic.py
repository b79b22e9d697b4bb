# RESTIR test scenes: closed-form irradiance of simple emitters, for the analytic test scenes.
"""Analytic (or accurately integrated) irradiance at points of a receiving plane.

All functions are pure numpy (no bpy) and vectorised over the receiver position(s). Units follow
Blender/Cycles 5.0 as measured (docs/units.md, docs/testing.md):

- point / spot of power P [W]: radiant intensity I = P / (4 pi)           [W/sr]
- sphere light (point with radius R, soft falloff off): radiance L = P / (4 pi^2 R^2)
- area light of power P, area A: radiance L = P / (pi A)
    (A = sx*sy for SQUARE/RECTANGLE, pi/4*sx*sy for DISK/ELLIPSE; sizes include object scale)
- sun of strength S [W/m^2]: irradiance S on a surface facing it (for any angle, as long as the
  whole sun disk is above the horizon)
- Emission shader of strength s: radiance L = s (per side)

A white (albedo rho) Lambertian surface shows outgoing radiance  rho * E / pi.

Geometry convention of the analytic scenes: the receiver is the plane z = 0 with normal +Z, the
emitter is above it, and x, y are receiver coordinates in metres.
"""

from __future__ import annotations

import numpy as np

PI = np.pi


# --------------------------------------------------------------------------------------------
# Light-unit conversions (Cycles 5.0, measured)
# --------------------------------------------------------------------------------------------

def point_intensity(power):
    """Radiant intensity I [W/sr] of a point/spot light of `power` [W]."""
    return power / (4.0 * PI)


def sphere_radiance(power, radius):
    """Radiance of a point light with radius>0 (sphere, or soft-falloff disk)."""
    return power / (4.0 * PI * PI * radius * radius)


def area_radiance(power, area):
    """Radiance of an area light of power P and (scaled) area A; normalize=True."""
    return power / (PI * area)


def area_of_shape(shape, size, size_y=None, scale=(1.0, 1.0)):
    sx = size * abs(scale[0])
    sy = (size if shape in ("SQUARE", "DISK") or size_y is None else size_y) * abs(scale[1])
    a = sx * sy
    return a * PI / 4.0 if shape in ("DISK", "ELLIPSE") else a


# --------------------------------------------------------------------------------------------
# Irradiance on the plane z=0 (normal +Z) at (x, y)
# --------------------------------------------------------------------------------------------

def irradiance_point(power, height, x, y, center=(0.0, 0.0)):
    """Point light of power P at (cx, cy, height).

    E = I cos(theta) / r^2 = P/(4 pi) * h / r^3, with r^2 = (x-cx)^2 + (y-cy)^2 + h^2.
    """
    dx, dy = np.asarray(x) - center[0], np.asarray(y) - center[1]
    r2 = dx * dx + dy * dy + height * height
    return point_intensity(power) * height / (r2 * np.sqrt(r2))


def irradiance_sphere(power, radius, height, x, y, center=(0.0, 0.0)):
    """Uniformly emitting sphere (Blender point light, radius R, use_soft_falloff=False).

    A sphere of radiance L subtends a circular cone of half-angle alpha, sin(alpha) = R/D. The
    irradiance of a uniform cone whose axis makes angle theta with the normal, when the cone is
    entirely above the horizon (theta + alpha <= pi/2), is pi L sin^2(alpha) cos(theta).
    With L = P/(4 pi^2 R^2):  E = P cos(theta) / (4 pi D^2)  -- exactly the point-light value.
    Valid only while the sphere is fully above the receiver's horizon (checked).
    """
    dx, dy = np.asarray(x) - center[0], np.asarray(y) - center[1]
    d2 = dx * dx + dy * dy + height * height
    d = np.sqrt(d2)
    cos_t = height / d
    sin_a = radius / d
    if np.any(np.arcsin(np.clip(cos_t, -1, 1)) < np.arcsin(np.clip(sin_a, 0, 1)) - 1e-12):
        raise ValueError("sphere partially below the horizon: formula not valid")
    return PI * sphere_radiance(power, radius) * sin_a ** 2 * cos_t


def irradiance_soft_point(power, radius, height, x, y, center=(0.0, 0.0)):
    """Blender point light with radius R and use_soft_falloff=True (the default).

    Cycles (>= 4.1) models it as a disk of radius R and radiance P/(4 pi^2 R^2) that always faces
    the shading point. That disk subtends a circular cone with tan(alpha) = R/D, i.e.
    sin^2(alpha) = R^2/(R^2 + D^2), so
        E = pi L sin^2(alpha) cos(theta) = P cos(theta) / (4 pi (R^2 + D^2)).
    (On axis this is the 'disk law' r^2/(r^2+d^2) measured in Cycles: docs/units.md.)
    """
    dx, dy = np.asarray(x) - center[0], np.asarray(y) - center[1]
    d2 = dx * dx + dy * dy + height * height
    cos_t = height / np.sqrt(d2)
    return PI * sphere_radiance(power, radius) * radius ** 2 / (radius ** 2 + d2) * cos_t


def irradiance_disk(radiance, radius, height, x, y, center=(0.0, 0.0)):
    """Lambertian disk of radius R parallel to the receiver at height h, facing it (exact).

    Differential-area-to-parallel-disk form factor (offset rho from the axis):
        F = 1/2 * (1 - (h^2 + rho^2 - R^2) / sqrt((h^2 + rho^2 + R^2)^2 - 4 R^2 rho^2))
    and E = pi L F.  On axis (rho = 0): F = R^2 / (R^2 + h^2).
    """
    dx, dy = np.asarray(x) - center[0], np.asarray(y) - center[1]
    rho2 = dx * dx + dy * dy
    h2, r2 = height * height, radius * radius
    f = 0.5 * (1.0 - (h2 + rho2 - r2) / np.sqrt((h2 + rho2 + r2) ** 2 - 4.0 * r2 * rho2))
    return PI * radiance * f


def irradiance_polygon(radiance, vertices, p, n=(0.0, 0.0, 1.0)):
    """Lambert's polygon formula (exact for a uniform planar polygon fully above the horizon).

        E = L/2 * sum_i  gamma_i * (n . u_i),   u_i = unit(v_i x v_{i+1}),
    where v_i = vertex_i - p and gamma_i is the angle between v_i and v_{i+1}. The absolute value
    makes the result independent of the winding. `p` may be (..., 3).
    """
    p = np.asarray(p, dtype=np.float64)
    n = np.asarray(n, dtype=np.float64)
    verts = np.asarray(vertices, dtype=np.float64)
    total = np.zeros(p.shape[:-1])
    k = len(verts)
    for i in range(k):
        a = verts[i] - p
        b = verts[(i + 1) % k] - p
        a = a / np.linalg.norm(a, axis=-1, keepdims=True)
        b = b / np.linalg.norm(b, axis=-1, keepdims=True)
        c = np.cross(a, b)
        cn = np.linalg.norm(c, axis=-1)
        gamma = np.arctan2(cn, np.sum(a * b, axis=-1))
        total += gamma * np.sum(c * n, axis=-1) / np.maximum(cn, 1e-300)
    return 0.5 * radiance * np.abs(total)


def irradiance_rect(radiance, size_x, size_y, height, x, y, center=(0.0, 0.0)):
    """Axis-aligned rectangle (size_x by size_y) parallel to the receiver at height h."""
    hx, hy = size_x / 2.0, size_y / 2.0
    cx, cy = center
    verts = [(cx - hx, cy - hy, height), (cx + hx, cy - hy, height),
             (cx + hx, cy + hy, height), (cx - hx, cy + hy, height)]
    x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
    p = np.stack([x, y, np.zeros_like(x)], axis=-1)
    return irradiance_polygon(radiance, verts, p)


def irradiance_ellipse_numeric(radiance, size_x, size_y, height, x, y, center=(0.0, 0.0),
                               n_r=16, n_phi=32):
    """Parallel, facing ellipse of full axes size_x, size_y: Gauss-Legendre x trapezoid in polar.

    E = L * int cos(theta_r) cos(theta_e) / r^2 dA = L * int h^2 / r^4 dA for parallel planes.
    Relative error ~1e-14 for the sizes used in the tests (checked against the disk formula).
    """
    a, b = size_x / 2.0, size_y / 2.0
    t, w = np.polynomial.legendre.leggauss(n_r)
    s = 0.5 * (t + 1.0)           # radial parameter in (0, 1)
    ws = 0.5 * w
    phi = (np.arange(n_phi) + 0.5) * (2.0 * PI / n_phi)
    wphi = 2.0 * PI / n_phi
    S, PHI = np.meshgrid(s, phi, indexing="ij")
    W = (np.outer(ws, np.full(n_phi, wphi)) * S * a * b).ravel()  # Jacobian (s,phi) -> ellipse
    ex = (center[0] + a * S * np.cos(PHI)).ravel()
    ey = (center[1] + b * S * np.sin(PHI)).ravel()
    x, y = np.broadcast_arrays(np.asarray(x, float), np.asarray(y, float))
    xf, yf = x.ravel(), y.ravel()
    out = np.empty(xf.shape)
    h2 = height * height
    chunk = 1024  # bounded memory: chunk x nodes doubles
    for i in range(0, xf.size, chunk):
        r2 = (ex[None, :] - xf[i:i + chunk, None]) ** 2 + \
            (ey[None, :] - yf[i:i + chunk, None]) ** 2 + h2
        out[i:i + chunk] = (h2 / (r2 * r2)) @ W
    return radiance * out.reshape(x.shape)


def irradiance_sun(strength, elevation_deg, shape_like=()):
    """Sun of strength S whose direction is `elevation_deg` above the horizon: E = S sin(elev)."""
    return np.full(shape_like, strength * np.sin(np.radians(elevation_deg)))


# --------------------------------------------------------------------------------------------
# Pixel filter and expected images
# --------------------------------------------------------------------------------------------

def filter_support(ftype="BLACKMAN_HARRIS", width=1.5):
    """Half-support in pixels of Cycles' pixel filter for the user-facing `filter_width`.

    Cycles' scene/film.cpp filter_table() pre-scales the width (Gaussian x3, Blackman-Harris x2)
    and tabulates the filter over [0, width/2] of the SCALED width, so the rendered half-support
    is w/2 (box), 1.5 w (Gaussian) and w (Blackman-Harris). Measured: docs/testing.md.
    """
    return {"BOX": 0.5, "GAUSSIAN": 1.5, "BLACKMAN_HARRIS": 1.0}[ftype] * width


def filter_func(ftype, u, width):
    """Cycles' filter_func_* evaluated with the pre-scaled width (see filter_support)."""
    if ftype == "BOX":
        return np.ones_like(u)
    if ftype == "GAUSSIAN":
        w = 3.0 * width
        return np.exp(-2.0 * (u * 6.0 / w) ** 2)
    if ftype == "BLACKMAN_HARRIS":
        w = 2.0 * width
        t = 2.0 * PI * (u / w + 0.5)
        return 0.35875 - 0.48829 * np.cos(t) + 0.14128 * np.cos(2 * t) - 0.01168 * np.cos(3 * t)
    raise ValueError(ftype)


def filter_weights_1d(ftype="BLACKMAN_HARRIS", width=1.5, n=12):
    """Midpoint nodes (pixel units, relative to the pixel centre) and normalised weights of
    Cycles' separable pixel filter. (Cycles importance-samples the filter from a 1024-entry
    inverse-CDF table with linear interpolation, which slightly over-weights the far tails;
    this is the exact filter density.)"""
    half = filter_support(ftype, width)
    u = (np.arange(n) + 0.5) / n * 2.0 * half - half
    f = filter_func(ftype, u, width)
    return u, f / f.sum()


def ortho_pixel_grid(res, ortho_scale, cam_xy=(0.0, 0.0), sensor_fit="AUTO"):
    """World (x, y) of pixel centres for a straight-down ortho camera. Row 0 = bottom."""
    w, h = res
    if sensor_fit == "AUTO":
        span = ortho_scale / max(w, h)
    elif sensor_fit == "HORIZONTAL":
        span = ortho_scale / w
    else:
        span = ortho_scale / h
    px = (np.arange(w) + 0.5 - w / 2.0) * span + cam_xy[0]
    py = (np.arange(h) + 0.5 - h / 2.0) * span + cam_xy[1]
    X, Y = np.meshgrid(px, py)  # shape (h, w), row 0 = smallest y = bottom of the image
    return X, Y, span


def expected_ortho_image(radiance_fn, res, ortho_scale, cam_xy=(0.0, 0.0),
                         pixel_filter=("BLACKMAN_HARRIS", 1.5), n_sub=8):
    """Filter-weighted expected pixel values of radiance_fn(x, y) seen by a straight-down ortho
    camera. Returns (h, w) float64, row 0 = bottom (Blender render-rect order)."""
    X, Y, span = ortho_pixel_grid(res, ortho_scale, cam_xy)
    u, wu = filter_weights_1d(pixel_filter[0], pixel_filter[1], n_sub)
    out = np.zeros_like(X)
    for du, wx in zip(u, wu):
        for dv, wy in zip(u, wu):
            out += wx * wy * radiance_fn(X + du * span, Y + dv * span)
    return out
