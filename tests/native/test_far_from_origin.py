"""Shadow and BSDF rays with no absolute epsilon (issue 10, item 1).

Rays leave a surface past the floating-point error bound of the hit point (a few ulps of |p|, pbrt-v4's
error bounds) and skip their own triangle; shadow rays skip the emissive triangle they aim at and end
short of it by the error bounds only. These tests check the consequences, built with the native API:

- a room with a shelf (occluding slab, area light) moved to 1e4, 1e5, 1e6 units, and a 1e-3-scale copy
  moved 1e3 away, renders like the untranslated room (tile means within their noise, the shadow still
  dark); the old 1e-5*|p| offset lost the shadows from 1e5 on;
- the ceiling 6 cm from the edge of an emissive mesh hung 2 cm under it gets Lambert's irradiance;
- a lit smooth-normal sphere and torus and a plane lit and seen at grazing angles show no acne.
"""
import math

import numpy as np
import pytest

import _restir_native as rn

from _native_scene import add_mesh, lambert_polygon, look_at, material, params, render, uv_sphere

W = H = 32
TILE = 8


def box(lo, hi, inward=False):
    """Closed axis-aligned box as 12 triangles (outward winding unless `inward`)."""
    (x0, y0, z0), (x1, y1, z1) = lo, hi
    v = [(x0, y0, z0), (x1, y0, z0), (x1, y1, z0), (x0, y1, z0),
         (x0, y0, z1), (x1, y0, z1), (x1, y1, z1), (x0, y1, z1)]
    quads = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (2, 3, 7, 6), (1, 2, 6, 5), (0, 4, 7, 3)]
    t = []
    for a, b, c, d in quads:
        t += [(a, b, c), (a, c, d)] if not inward else [(a, c, b), (a, d, c)]
    return np.array(v, np.float32), np.array(t, np.int32)


def room_scene(offset=(0.0, 0.0, 0.0), scale=1.0, baked=False):
    """A 4 x 4 x 3 room, a 2 x 2 slab 1 unit above the floor, a 1 x 1 rect light under the ceiling.

    Every size is a multiple of 1/8, so the vertices stay exact floats at 1e6 (one ulp = 1/16).
    `baked`: offset written into the vertices (identity instance) instead of the instance transform.
    """
    s = rn.Scene()
    wall = s.add_material(material(base=(0.6, 0.6, 0.6)))
    shelf = s.add_material(material(base=(0.4, 0.4, 0.4)))
    off = np.asarray(offset, np.float64)

    def place(pos, idx, mat, key):
        pos = np.asarray(pos, np.float64) * scale
        if baked:
            add_mesh(s, (pos + off).astype(np.float32), idx, mat, key=key)
        else:
            m = np.eye(4, dtype=np.float32)
            m[:3, 3] = off
            add_mesh(s, pos.astype(np.float32), idx, mat, transform=m, key=key)

    place(*box((-2, -2, 0), (2, 2, 3), inward=True), wall, 1)
    place(*box((-1, -1, 1), (1, 1, 1.125)), shelf, 2)
    l = rn.Light()
    l.type = rn.LightType.RECT
    l.position = tuple(float(x) for x in off + np.array([0.0, 0.0, 2.875]) * scale)
    l.direction = (0.0, 0.0, -1.0)
    l.axis_u = (0.5 * scale, 0.0, 0.0)
    l.axis_v = (0.0, 0.5 * scale, 0.0)
    l.emission = (8.0, 8.0, 8.0)
    l.visible_camera = False
    l.key = 7
    s.add_light(l)
    c = rn.Camera()
    c.type = rn.CameraType.PERSPECTIVE
    eye = off + np.array([1.875, -1.875, 2.5]) * scale
    target = off + np.array([0.0, 0.0, 0.0]) * scale
    c.world_from_camera = look_at(eye, target)
    c.half_width = c.half_height = 0.6
    c.clip_start = 0.01 * scale
    c.clip_end = 100.0 * scale
    s.set_camera(c)
    s.commit()
    return s


def tile_stats(img):
    y = img.rgb().mean(axis=2)
    t = y.reshape(H // TILE, TILE, W // TILE, TILE).transpose(0, 2, 1, 3).reshape(-1, TILE * TILE)
    return t.mean(axis=1), t.var(axis=1, ddof=1) / t.shape[1]


@pytest.fixture(scope="module")
def room_reference():
    return render(room_scene(), W, H, spp=64)


def shadow_tiles(ref_means):
    """Tiles of the floor in the slab's umbra: much darker than the brightest floor tiles."""
    return ref_means < 0.35 * np.median(ref_means)


@pytest.mark.parametrize("offset,scale,baked", [
    ((1e4, 1e4, 1e4), 1.0, False),
    ((1e5, 5e4, 2.5e4), 1.0, False),
    ((1e6, 5e5, 2.5e5), 1.0, False),
    ((1e6, 1e6, 1e6), 1.0, True),
    ((0.0, 0.0, 0.0), 1e-3, False),
    ((1e3, 5e2, 2.5e2), 1e-3, False),
])
def test_room_far_from_origin_matches_untranslated(room_reference, offset, scale, baked):
    ref_m, ref_v = tile_stats(room_reference)
    img = render(room_scene(offset, scale, baked), W, H, spp=64)
    assert np.isfinite(img.rgba).all()
    m, v = tile_stats(img)
    # Tile means agree within their noise (4 sigma) plus 6 % for the coarser float grid of hit
    # points far out (1/16 unit at 1e6).
    sigma = np.sqrt(ref_v + v)
    bad = np.abs(m - ref_m) > 4.0 * sigma + 0.06 * ref_m + 1e-4
    assert not bad.any(), (offset, scale, np.round(ref_m[bad], 4), np.round(m[bad], 4))
    # The image mean is within noise too, and the umbra under the slab stays dark.
    assert abs(m.mean() - ref_m.mean()) < 4.0 * math.sqrt((ref_v.sum() + v.sum())) / len(m) + 0.02 * ref_m.mean()
    sh = shadow_tiles(ref_m)
    assert sh.sum() >= 2
    assert m[sh].mean() < 0.35 * np.median(ref_m), (m[sh], ref_m[sh])


def grid_quad(half, z, n):
    """Square mesh [-half, half]^2 at height z split into n x n quads (2 n^2 triangles)."""
    xs = np.linspace(-half, half, n + 1)
    v = np.array([(x, y, z) for y in xs for x in xs], np.float32)
    t = []
    for j in range(n):
        for i in range(n):
            a = j * (n + 1) + i
            t += [(a, a + 1, a + n + 2), (a, a + n + 2, a + n + 1)]
    return v, np.array(t, np.int32)


@pytest.mark.parametrize("n", [1, 4])
def test_emitter_hugging_ceiling_lambert(n):
    """An emissive mesh 2 cm under a ceiling lights the ceiling 6 cm from its edge as Lambert says."""
    s = rn.Scene()
    rho = 0.8
    ceil = s.add_material(material(base=(rho, rho, rho)))
    L = 10.0
    lamp = s.add_material(material(kind=rn.MaterialKind.EMISSION, base=(0, 0, 0), emission=(L, L, L)))
    add_mesh(s, [(-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0)], [(0, 2, 1), (0, 3, 2)], ceil, key=1)
    half = 0.25
    add_mesh(s, *grid_quad(half, -0.02, n), lamp, key=2)
    px = half + 0.06
    c = rn.Camera()
    c.type = rn.CameraType.ORTHOGRAPHIC
    m = np.eye(4, dtype=np.float32)
    m[:3, 1] = (0, -1, 0)
    m[:3, 2] = (0, 0, -1)  # looks up (+Z)
    m[:3, 3] = (px, 0.0, -0.01)
    c.world_from_camera = m
    c.half_width = c.half_height = 0.0005  # a 1 mm patch: E is steep here (7 % per 2 mm)
    c.clip_start = 0.0
    c.clip_end = 1.0
    s.set_camera(c)
    s.commit()
    img = render(s, 4, 4, spp=1024, p=params(filter_width=1.0))
    got = float(img.rgb().mean())
    quad = [(-half, -half, -0.02), (half, -half, -0.02), (half, half, -0.02), (-half, half, -0.02)]
    want = rho / math.pi * L * lambert_polygon(quad, (px, 0.0, 0.0), (0.0, 0.0, -1.0))
    # Before the fix: 0.45x (light sampling alone 0.49x: its shadow rays were blocked). MIS noise ~1 %.
    assert got == pytest.approx(want, rel=0.03), (got, want)


def smooth_sphere_scene(mesh, lit_dir, cam_eye, normals):
    s = rn.Scene()
    mat = s.add_material(material(base=(0.8, 0.8, 0.8)))
    pos, idx = mesh
    add_mesh(s, pos, idx, mat, key=1, normals=normals)
    sun = rn.Light()
    sun.type = rn.LightType.SUN
    sun.direction = tuple(-np.asarray(lit_dir, np.float64) / np.linalg.norm(lit_dir))
    sun.emission = (3.0, 3.0, 3.0)
    sun.sun_half_angle = 0.0
    sun.key = 3
    s.add_light(sun)
    c = rn.Camera()
    c.type = rn.CameraType.PERSPECTIVE
    c.world_from_camera = look_at(cam_eye, (0, 0, 0))
    c.half_width = c.half_height = 0.45
    c.clip_start = 0.01
    c.clip_end = 100.0
    s.set_camera(c)
    s.commit()
    return s


def corner_normals_of(pos, idx, fn):
    return np.ascontiguousarray(np.array([fn(pos[i]) for tri in idx for i in tri], np.float32))


def torus(R, r, nu=96, nv=48):
    v = []
    for i in range(nu):
        u = 2 * math.pi * i / nu
        for j in range(nv):
            w = 2 * math.pi * j / nv
            v.append(((R + r * math.cos(w)) * math.cos(u), (R + r * math.cos(w)) * math.sin(u), r * math.sin(w)))
    t = []
    for i in range(nu):
        for j in range(nv):
            a = i * nv + j
            b = ((i + 1) % nu) * nv + j
            c = ((i + 1) % nu) * nv + (j + 1) % nv
            d = i * nv + (j + 1) % nv
            t += [(a, b, c), (a, c, d)]
    return np.array(v, np.float32), np.array(t, np.int32)


def torus_normal(p, R=1.0):
    q = np.array([p[0], p[1], 0.0])
    q = q / np.linalg.norm(q) * R
    n = np.asarray(p, np.float64) - q
    return n / np.linalg.norm(n)


@pytest.mark.parametrize("shape", ["sphere", "torus", "sphere_far"])
def test_no_acne_on_smooth_meshes(shape):
    """Directly lit points (n_s . l > 0.1, no other occluder in the light's way) are never black.

    Directions between the geometric and the shading horizon, coarse facets and (sphere_far) a
    sphere 1e5 units from the origin are where an offset that is too small shows as acne.
    """
    lit = np.array([0.3, -1.0, 0.5])
    lit /= np.linalg.norm(lit)
    if shape == "torus":
        # Lit along its axis: every point of the upper half is the topmost point of its vertical,
        # so none is shadowed, down to the grazing band at the tube's equator.
        lit = np.array([0.0, 0.0, 1.0])
        pos, idx = torus(1.0, 0.4)
        nfn = torus_normal
        eye = (0.5, -3.5, 2.0)
    else:
        pos, idx = uv_sphere(1.0, 16, 32)  # coarse facets: smooth normals far from the geometry
        nfn = lambda p: np.asarray(p, np.float64) / np.linalg.norm(p)  # noqa: E731
        eye = (2.5, -3.0, 1.0)
    normals = corner_normals_of(pos, idx, nfn)
    if shape == "sphere_far":
        off = np.array([1e5, 0.0, 0.0], np.float32)
        pos = pos + off
        eye = tuple(np.asarray(eye) + off)
    s = smooth_sphere_scene((pos, idx), lit, eye, normals)
    if shape == "sphere_far":
        # look_at the displaced centre
        cam = rn.Camera()
        cam.type = rn.CameraType.PERSPECTIVE
        cam.world_from_camera = look_at(eye, tuple(off))
        cam.half_width = cam.half_height = 0.45
        cam.clip_start, cam.clip_end = 0.01, 100.0
        s.set_camera(cam)
        s.commit()
    img = render(s, 48, 48, spp=4, p=params(filter_width=1.0))
    nrm = img.normal.reshape(48, 48, 3)
    y = img.rgb().mean(axis=2)
    depth = img.depth.reshape(48, 48)
    hit = depth < 1e9
    cos = nrm @ lit
    front = hit & (cos > 0.1)
    assert front.sum() > 100
    # A diffuse point lit by a delta sun: radiance = albedo/pi * E * cos_s (no noise at all).
    expected = 0.8 / math.pi * 3.0 * cos
    dark = front & (y < 0.5 * expected)
    assert dark.sum() == 0, (shape, int(dark.sum()), int(front.sum()))


def test_grazing_plane_no_acne():
    """A plane lit by a sun 2 degrees above its horizon and seen at 3 degrees: lit everywhere."""
    s = rn.Scene()
    mat = s.add_material(material(base=(0.8, 0.8, 0.8)))
    # Many coplanar triangles (a 16x16 grid) so rays cross shared edges near their origin.
    add_mesh(s, *grid_quad(100.0, 0.0, 16), mat, key=1)
    sun = rn.Light()
    sun.type = rn.LightType.SUN
    el = math.radians(2.0)
    sun.direction = (-math.cos(el), 0.0, -math.sin(el))
    sun.emission = (5.0, 5.0, 5.0)
    sun.sun_half_angle = 0.0
    s.add_light(sun)
    c = rn.Camera()
    c.type = rn.CameraType.PERSPECTIVE
    c.world_from_camera = look_at((0.0, 0.0, 1.0), (20.0, 3.0, 0.0))
    c.half_width = c.half_height = 0.05
    c.clip_start, c.clip_end = 0.01, 1000.0
    s.set_camera(c)
    s.commit()
    img = render(s, 32, 32, spp=2, p=params(filter_width=1.0))
    depth = img.depth.reshape(32, 32)
    y = img.rgb().mean(axis=2)
    hit = depth < 1e9
    expected = 0.8 / math.pi * 5.0 * math.sin(el)
    assert hit.sum() > 100
    assert (y[hit] > 0.5 * expected).all(), int((y[hit] <= 0.5 * expected).sum())


class _SessionImage:
    def __init__(self, rgba):
        self.rgba = rgba

    def rgb(self):
        return self.rgba[..., :3]


def restir_render(scene, passes=64):
    """ReSTIR's own rays (initial and final visibility, BSDF candidates) leave G-buffer surfaces,
    which keep no triangle id: they rely on the error-bound offset alone (no origin-triangle skip).
    RIS mode averages independent passes, so it is unbiased and comparable with the reference."""
    P = rn.RestirParams()
    P.frame.mode = rn.RenderMode.RIS
    P.frame.resampling = rn.ResamplingMode.NONE
    P.frame.threads = 2
    sess = rn.RestirSession(W, H, P)
    sess.set_scene(scene)
    for _ in range(passes):
        sess.render_frame()
    out = np.empty(W * H * 4, np.float32)
    sess.read_accumulated(out)
    return _SessionImage(out.reshape(H, W, 4))


@pytest.mark.parametrize("offset", [(0.0, 0.0, 0.0), (1e6, 5e5, 2.5e5)], ids=["origin", "1e6"])
def test_restir_rays_far_from_origin_match_the_reference(room_reference, offset):
    ref_m, ref_v = tile_stats(room_reference)
    img = restir_render(room_scene(offset))
    assert np.isfinite(img.rgba).all()
    m, v = tile_stats(img)
    sigma = np.sqrt(ref_v + v)
    bad = np.abs(m - ref_m) > 4.0 * sigma + 0.06 * ref_m + 1e-4
    assert not bad.any(), (offset, np.round(ref_m[bad], 4), np.round(m[bad], 4))
    sh = shadow_tiles(ref_m)
    assert m[sh].mean() < 0.35 * np.median(ref_m), (m[sh], ref_m[sh])
