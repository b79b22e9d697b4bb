"""Small scene builders for the tests of the native module (no Blender scene involved).

Conventions follow native/API.md: float32 C-contiguous arrays, world space, physical units.
"""
import math

import numpy as np

import _restir_native as rn

SEED = 1234


def translation(x, y, z):
    m = np.eye(4, dtype=np.float32)
    m[:3, 3] = (x, y, z)
    return m


def look_at(eye, target, up=(0.0, 0.0, 1.0)):
    """world_from_camera for a camera at `eye` looking at `target` (camera looks down -Z, +Y up)."""
    eye = np.asarray(eye, np.float64)
    f = np.asarray(target, np.float64) - eye
    f /= np.linalg.norm(f)
    upv = np.asarray(up, np.float64)
    if abs(np.dot(f, upv)) > 0.999:
        upv = np.array([0.0, 1.0, 0.0])
    x = np.cross(f, upv)
    x /= np.linalg.norm(x)
    y = np.cross(x, f)
    m = np.eye(4, dtype=np.float32)
    m[:3, 0] = x
    m[:3, 1] = y
    m[:3, 2] = -f
    m[:3, 3] = eye
    return m


def material(kind=None, base=(0.5, 0.5, 0.5), emission=(0.0, 0.0, 0.0), **kw):
    m = rn.Material()
    m.kind = rn.MaterialKind.DIFFUSE if kind is None else kind
    m.base_color = tuple(float(c) for c in base)
    m.emission = tuple(float(c) for c in emission)
    for k, v in kw.items():
        setattr(m, k, v)
    return m


def add_mesh(scene, positions, indices, mat_id, transform=None, key=0, normals=None):
    p = np.ascontiguousarray(positions, dtype=np.float32)
    i = np.ascontiguousarray(indices, dtype=np.int32)
    n = None if normals is None else np.ascontiguousarray(normals, dtype=np.float32)
    mesh = scene.add_mesh(p, i, n, None, None)
    t = np.eye(4, dtype=np.float32) if transform is None else np.ascontiguousarray(transform, dtype=np.float32)
    return scene.add_instance(mesh, t, np.array([mat_id], dtype=np.int32), key)


def delta_point_light(height, intensity, **fields):
    """A delta point light (radius 0, unseen by the camera) at (0, 0, height); `fields` are set on
    the rn.Light as they are (light_sets, ies_profile, ...)."""
    l = rn.Light()
    l.type = rn.LightType.POINT
    l.position = (0.0, 0.0, float(height))
    l.emission = (float(intensity),) * 3
    l.radius = 0.0
    l.visible_camera = False
    for k, v in fields.items():
        setattr(l, k, v)
    return l


def add_plane(scene, mat_id, half=50.0, z=0.0):
    """Square in the z = `z` plane, normal +Z."""
    pos = [(-half, -half, z), (half, -half, z), (half, half, z), (-half, half, z)]
    return add_mesh(scene, pos, [(0, 1, 2), (0, 2, 3)], mat_id)


def uv_sphere(radius, n_theta=64, n_phi=128):
    """Closed UV sphere: positions [V, 3] and outward-wound indices [T, 3]."""
    verts = [(0.0, 0.0, radius)]
    for i in range(1, n_theta):
        th = math.pi * i / n_theta
        for j in range(n_phi):
            ph = 2.0 * math.pi * j / n_phi
            verts.append((radius * math.sin(th) * math.cos(ph), radius * math.sin(th) * math.sin(ph),
                          radius * math.cos(th)))
    verts.append((0.0, 0.0, -radius))
    south = len(verts) - 1
    tris = []
    ring = lambda i, j: 1 + (i - 1) * n_phi + (j % n_phi)  # noqa: E731
    for j in range(n_phi):
        tris.append((0, ring(1, j), ring(1, j + 1)))
    for i in range(1, n_theta - 1):
        for j in range(n_phi):
            a, b, c, d = ring(i, j), ring(i, j + 1), ring(i + 1, j), ring(i + 1, j + 1)
            tris.append((a, c, d))
            tris.append((a, d, b))
    for j in range(n_phi):
        tris.append((ring(n_theta - 1, j), south, ring(n_theta - 1, j + 1)))
    return np.array(verts, np.float32), np.array(tris, np.int32)


def ortho_camera_down(height=0.5, half=0.01, centre=(0.0, 0.0)):
    """Orthographic camera at z = height looking straight down at a 2*half square patch."""
    c = rn.Camera()
    c.type = rn.CameraType.ORTHOGRAPHIC
    c.world_from_camera = translation(centre[0], centre[1], height)
    c.half_width = half
    c.half_height = half
    c.clip_start = 0.001
    c.clip_end = 100.0
    return c


def params(seed=SEED, threads=2, filter_width=1.5, **kw):
    p = rn.ReferenceParams()
    p.seed = seed
    p.threads = threads
    p.filter_width = filter_width
    for k, v in kw.items():
        setattr(p, k, v)
    return p


class Image:
    def __init__(self, r, w, h):
        self.w, self.h = w, h
        self.combined = np.zeros(w * h * 4, np.float32)
        self.depth = np.zeros(w * h, np.float32)
        self.normal = np.zeros(w * h * 3, np.float32)
        self.albedo = np.zeros(w * h * 3, np.float32)
        r.read_combined(self.combined)
        r.read_depth(self.depth)
        r.read_normal(self.normal)
        r.read_albedo(self.albedo)
        self.rgba = self.combined.reshape(h, w, 4)
        self.stats = r.stats()

    def rgb(self):
        return self.rgba[..., :3]


def render(scene, w=16, h=16, spp=64, p=None, chunks=None):
    """Renders all tiles for samples [0, spp). `chunks`: list of (s0, s1, t0, t1) calls instead."""
    r = rn.ReferenceRenderer(scene, w, h, p if p is not None else params())
    if chunks is None:
        r.render(0, spp, 0, r.num_tiles)
    else:
        for c in chunks:
            r.render(*c)
    return Image(r, w, h)


def lambert_polygon(verts, p, n):
    """Lambert's formula: irradiance from a polygon of unit radiance: 1/2 sum theta_i n.unit(r_i x r_i+1)."""
    p = np.asarray(p, np.float64)
    n = np.asarray(n, np.float64)
    s = 0.0
    k = len(verts)
    for i in range(k):
        a = np.asarray(verts[i], np.float64) - p
        b = np.asarray(verts[(i + 1) % k], np.float64) - p
        a /= np.linalg.norm(a)
        b /= np.linalg.norm(b)
        c = np.cross(a, b)
        theta = math.acos(max(-1.0, min(1.0, float(np.dot(a, b)))))
        s += theta * float(np.dot(n, c / np.linalg.norm(c)))
    return 0.5 * abs(s)
