"""Small synthetic scenes for the ReSTIR core tests, built directly with the native API.

No Blender: everything goes through ``_restir_native`` (native/API.md). Conventions: Z up,
metres, ground plane z = 0, camera looks down -Z of its own frame (+Y up), images are tiny
(32x24 .. 48x32) so a whole seed sweep runs in seconds on 2 cores.

Scene ingredients (``build_scene``):
- ground plane (diffuse or glossy Principled), a box occluder standing on it (sharp shadows
  from every light, so visibility-related bias has somewhere to show),
- a cloud of small emissive triangles (a few hundred, four emission strengths -> a skewed power
  distribution for the light tiles),
- a rect light, a sphere point light (radius > 0), a sun with an angle, a constant world,
- optionally delta lights (point r = 0, sun angle 0), which BSDF rays cannot hit.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

import _restir_native as rn

F32 = np.float32


def look_at(eye, target, up=(0.0, 0.0, 1.0)):
    """world_from_camera for a camera at ``eye`` looking at ``target`` (camera -Z forward)."""
    eye = np.asarray(eye, dtype=np.float64)
    fwd = np.asarray(target, dtype=np.float64) - eye
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, np.asarray(up, dtype=np.float64))
    right /= np.linalg.norm(right)
    cup = np.cross(right, fwd)
    m = np.eye(4)
    m[:3, 0] = right
    m[:3, 1] = cup
    m[:3, 2] = -fwd
    m[:3, 3] = eye
    return np.ascontiguousarray(m, dtype=F32)


def make_camera(eye=(0.3, -3.0, 4.4), target=(0.0, 0.4, 0.2), width=48, height=32, fov_x_deg=55.0):
    c = rn.Camera()
    c.type = rn.CameraType.PERSPECTIVE
    c.world_from_camera = look_at(eye, target)
    c.half_width = math.tan(math.radians(fov_x_deg) / 2.0)
    c.half_height = c.half_width * height / width
    c.clip_start = 0.05
    c.clip_end = 100.0
    return c


def _quad(s, mat_id, corners, key):
    pos = np.ascontiguousarray(corners, dtype=F32)
    idx = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int32)
    mesh = s.add_mesh(pos, idx, None, None, None)
    return s.add_instance(mesh, np.eye(4, dtype=F32), np.array([mat_id], dtype=np.int32), key)


def _bumpy_ground(s, mat_id, key, n=48, half=6.0, tilt=0.15, seed=3):
    """Flat grid whose smooth shading normals are tilted at random per vertex: no two pixels share
    a shading normal (used to make every spatial neighbour fail normal_threshold = 1)."""
    rng = np.random.default_rng(seed)
    xs = np.linspace(-half, half, n + 1)
    vx, vy = np.meshgrid(xs, xs)
    pos = np.stack([vx.ravel(), vy.ravel(), np.zeros(vx.size)], axis=1).astype(F32)
    nrm = np.stack([rng.normal(0, tilt, vx.size), rng.normal(0, tilt, vx.size), np.ones(vx.size)], axis=1)
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    tris = []
    for j in range(n):
        for i in range(n):
            a, b, c, d = j * (n + 1) + i, j * (n + 1) + i + 1, (j + 1) * (n + 1) + i + 1, (j + 1) * (n + 1) + i
            tris += [[a, b, c], [a, c, d]]
    idx = np.array(tris, dtype=np.int32)
    corner = np.ascontiguousarray(nrm[idx.ravel()], dtype=F32)
    mesh = s.add_mesh(pos, idx, corner, None, None)
    return s.add_instance(mesh, np.eye(4, dtype=F32), np.array([mat_id], dtype=np.int32), key)


def _box(s, mat_id, lo, hi, key):
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    v = np.array([[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0],
                  [x0, y0, z1], [x1, y0, z1], [x1, y1, z1], [x0, y1, z1]], dtype=F32)
    f = np.array([[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
                  [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]], dtype=np.int32)
    mesh = s.add_mesh(v, f, None, None, None)
    return s.add_instance(mesh, np.eye(4, dtype=F32), np.array([mat_id], dtype=np.int32), key)


def emissive_cloud(n, seed=7, center=(0.0, 1.0, 2.6), spread=(2.4, 1.2, 0.5), size=0.12):
    """n small triangles facing roughly down, random positions in a slab above the scene."""
    rng = np.random.default_rng(seed)
    c = np.asarray(center) + (rng.random((n, 3)) - 0.5) * 2.0 * np.asarray(spread)
    pos = np.empty((3 * n, 3), dtype=F32)
    for i in range(n):
        # A random in-plane orientation of a triangle lying in a plane tilted by up to ~35 deg.
        nrm = np.array([rng.normal() * 0.35, rng.normal() * 0.35, -1.0])
        nrm /= np.linalg.norm(nrm)
        t = np.cross(nrm, [1.0, 0.0, 0.0])
        t /= np.linalg.norm(t)
        b = np.cross(nrm, t)
        a = rng.random() * 2 * math.pi
        d0 = math.cos(a) * t + math.sin(a) * b
        d1 = math.cos(a + 2.1) * t + math.sin(a + 2.1) * b
        d2 = math.cos(a + 4.2) * t + math.sin(a + 4.2) * b
        pos[3 * i + 0] = c[i] + size * d0
        pos[3 * i + 1] = c[i] + size * d1
        pos[3 * i + 2] = c[i] + size * d2
    idx = np.arange(3 * n, dtype=np.int32).reshape(n, 3)
    slots = (np.arange(n) % 4).astype(np.int32)
    return pos, idx, slots


def build_scene(*, width=48, height=32, glossy=False, n_emissive=240, rect=True, sphere=True,
                sun=True, world=(0.04, 0.045, 0.06), delta=False, box=True, camera=None,
                rect_emission=(14.0, 13.0, 11.0), emissive_scale=0.6, sphere_emission=(3.0, 3.5, 4.0),
                emissive_size=0.12, rect_half=(0.3, 0.2), sphere_radius=0.15, sun_angle=0.06,
                bumpy=False, extra_lights=(), commit=True, box_offset=(0.0, 0.0, 0.0)):
    """The standard test scene; every ingredient can be switched off. Returns a committed Scene."""
    s = rn.Scene()
    ground = rn.Material()
    if glossy:
        ground.kind = rn.MaterialKind.PRINCIPLED
        ground.base_color = (0.55, 0.5, 0.45)
        ground.roughness = 0.25
        ground.metallic = 0.3
    else:
        ground.kind = rn.MaterialKind.DIFFUSE
        ground.base_color = (0.6, 0.6, 0.6)
    g_id = s.add_material(ground)
    if bumpy:
        _bumpy_ground(s, g_id, key=1)
    else:
        _quad(s, g_id, [[-6, -6, 0], [6, -6, 0], [6, 6, 0], [-6, 6, 0]], key=1)
    if box:
        bm = rn.Material()
        bm.kind = rn.MaterialKind.DIFFUSE
        bm.base_color = (0.7, 0.35, 0.25)
        b_id = s.add_material(bm)
        ox, oy, oz = box_offset
        _box(s, b_id, (-0.35 + ox, -0.3 + oy, 0.0 + oz), (0.35 + ox, 0.3 + oy, 0.9 + oz), key=2)
    if n_emissive > 0:
        mats = []
        for k, strength in enumerate((0.5, 1.5, 4.0, 12.0)):
            em = rn.Material()
            em.kind = rn.MaterialKind.EMISSION
            col = [(1.0, 0.7, 0.4), (0.4, 0.8, 1.0), (1.0, 1.0, 1.0), (0.9, 0.5, 1.0)][k]
            em.emission = tuple(float(c * strength * emissive_scale) for c in col)
            mats.append(s.add_material(em))
        pos, idx, slots = emissive_cloud(n_emissive, size=emissive_size)
        mesh = s.add_mesh(pos, idx, None, None, slots)
        s.add_instance(mesh, np.eye(4, dtype=F32), np.array(mats, dtype=np.int32), 3)
    if rect:
        l = rn.Light()
        l.type = rn.LightType.RECT
        l.position = (1.8, -0.8, 1.6)
        d = np.array([-0.6, 0.3, -1.0]); d /= np.linalg.norm(d)
        l.direction = tuple(float(x) for x in d)
        u = np.cross(d, [0.0, 1.0, 0.0]); u /= np.linalg.norm(u)
        v = np.cross(d, u)
        l.axis_u = tuple(float(x) for x in rect_half[0] * u)
        l.axis_v = tuple(float(x) for x in rect_half[1] * v)
        l.emission = rect_emission
        l.key = 101
        s.add_light(l)
    if sphere:
        l = rn.Light()
        l.type = rn.LightType.POINT
        l.position = (-1.6, 0.4, 1.3)
        l.radius = sphere_radius
        l.emission = sphere_emission
        l.key = 102
        s.add_light(l)
    if sun:
        l = rn.Light()
        l.type = rn.LightType.SUN
        d = np.array([0.45, 0.35, -1.0]); d /= np.linalg.norm(d)
        l.direction = tuple(float(x) for x in d)
        l.sun_half_angle = 0.0 if delta else sun_angle
        l.emission = (3.0, 2.8, 2.3)
        l.key = 103
        s.add_light(l)
    if delta:
        l = rn.Light()
        l.type = rn.LightType.POINT
        l.position = (0.9, 1.4, 1.1)
        l.radius = 0.0
        l.emission = (1.5, 1.2, 1.0)
        l.key = 104
        s.add_light(l)
    for l in extra_lights:
        s.add_light(l)
    if world is not None:
        s.set_world(tuple(float(x) for x in world))
    s.set_camera(camera if camera is not None else make_camera(width=width, height=height))
    if commit:
        s.commit()
    return s


def overhead_rect(key=9, emission=(2.0, 2.0, 2.0), height=2.5, half=1.5):
    l = rn.Light()
    l.type = rn.LightType.RECT
    l.position = (0.0, 0.5, height)
    l.direction = (0.0, 0.0, -1.0)
    l.axis_u = (half, 0.0, 0.0)
    l.axis_v = (0.0, half, 0.0)
    l.emission = emission
    l.key = key
    return l


# Named scenes shared by the tests (conftest.SceneCache): name -> (scene, width, height).
NAMED = {
    # Every light type that BSDF rays can hit, a box and an emitter cloud that cast shadows.
    "standard": dict(),
    # Glossy ground plus delta lights (point r = 0, sun angle 0): light sampling only.
    "glossy_delta": dict(glossy=True, delta=True),
    # No occluder at all (no box, no emitter geometry): visibility is 1 everywhere, so even the
    # biased normalisations (OFF, BASIC) must be unbiased here.
    "open": dict(glossy=True, box=False, n_emissive=0),
    # BRDF mode: large emitters so BSDF sampling finds them often (no rare events), every light
    # type BSDF rays can hit, with the big rect light in front of the sun and of the world for part
    # of the ground (light shapes are transparent to BSDF rays since fe5b7ce; before, BRDF mode lost
    # the sun behind the rect: -3.1 % on the image mean, 42 pixels rejected).
    "brdf_overlap": dict(n_emissive=24, emissive_size=0.45, emissive_scale=0.25, rect_half=(1.0, 0.7),
                         rect_emission=(2.0, 1.9, 1.7), sphere_radius=0.45, sphere_emission=(6.0, 7.0, 8.0),
                         sun_angle=0.25),
    # A bright world behind a large overhead rect light, no occluder: lights must add up.
    "shapes_world": dict(n_emissive=0, box=False, rect=False, sphere=False, sun=False, world=(0.5, 0.5, 0.5),
                         extra_lights=(overhead_rect(height=1.5, half=1.2),)),
    "shapes_world:world": dict(n_emissive=0, box=False, rect=False, sphere=False, sun=False, world=(0.5, 0.5, 0.5)),
    "shapes_world:rect": dict(n_emissive=0, box=False, rect=False, sphere=False, sun=False, world=None,
                              extra_lights=(overhead_rect(height=1.5, half=1.2),)),
    # One large overhead rect light and the box: every light point is farther than the BSDF
    # cutoff distance of brdf_cutoff = 0.1 (tmax^2 = 9 p_bsdf <= 2.9 m^2).
    "cutoff": dict(n_emissive=0, rect=False, sphere=False, sun=False, world=None,
                   extra_lights=(overhead_rect(),)),
}


def named_scene(name, width=48, height=32):
    kw = dict(NAMED[name])
    if "extra_lights" in kw:
        kw["extra_lights"] = tuple(kw["extra_lights"])
    return build_scene(width=width, height=height, **kw), width, height


# ---- Parameters ------------------------------------------------------------------------------

def restir_params(mode="RESTIR", resampling="TEMPORAL_SPATIAL", *, bias="RAY_TRACED", seed=0, threads=0,
                  jitter=False, boiling=False, reuse_vis=False, discard=True, checkerboard="OFF",
                  permutation=True, **overrides):
    """RestirParams for the unbiased configuration unless told otherwise.

    Defaults here: ray-traced bias correction in both passes, boiling filter off, final
    visibility reuse off, pixel jitter off (a fixed G-buffer so per-pixel means are comparable
    with a reference rendered at the pixel centres). ``overrides`` are "pass.field" = value.
    """
    P = rn.RestirParams()
    P.frame.mode = getattr(rn.RenderMode, mode)
    P.frame.resampling = getattr(rn.ResamplingMode, resampling)
    P.frame.seed = int(seed)
    P.frame.threads = int(threads)
    P.frame.pixel_jitter = bool(jitter)
    P.frame.checkerboard = getattr(rn.CheckerboardMode, checkerboard)
    P.temporal.bias_correction = getattr(rn.BiasCorrection, bias)
    P.spatial.bias_correction = getattr(rn.BiasCorrection, bias)
    P.temporal.enable_boiling_filter = bool(boiling)
    P.temporal.enable_permutation_sampling = bool(permutation)
    P.shading.reuse_final_visibility = bool(reuse_vis)
    P.shading.discard_invisible_samples = bool(discard)
    P.initial.enable_initial_visibility = True
    # These tests study reuse with the history cap max_history_length; the shorter cap while
    # passes are averaged (accumulation_history_length) has its own tests (test_f12_accumulation).
    P.temporal.accumulation_history_length = 0
    for key, value in overrides.items():
        group, field = key.split("__") if "__" in key else key.split(".")
        setattr(getattr(P, group), field, value)
    return P


def set_field(P, dotted, value):
    group, field = dotted.split(".")
    setattr(getattr(P, group), field, value)
    return P


# ---- Rendering -------------------------------------------------------------------------------

def run_session(scene, width, height, P, frames, *, keep_all=False, on_frame=None):
    """Renders ``frames`` frames of a fresh session; returns the last frame (H*W*4) or all."""
    sess = rn.RestirSession(width, height, P)
    sess.set_scene(scene)
    out = np.empty(width * height * 4, dtype=F32)
    allf = []
    stats = None
    for f in range(frames):
        stats = sess.render_frame()
        if keep_all or f == frames - 1:
            sess.read_frame(out)
            allf.append(out.copy())
        if on_frame is not None:
            on_frame(f, sess, stats)
    return (allf if keep_all else allf[-1]), stats, sess


def luminance(rgba):
    a = np.asarray(rgba, dtype=np.float64).reshape(-1, 4)
    return 0.2126 * a[:, 0] + 0.7152 * a[:, 1] + 0.0722 * a[:, 2]


class RefStats:
    """Reference integrator result: per-pixel luminance mean/se, image-mean se, RGB mean."""

    def __init__(self, batch_lum, rgb):
        m = np.asarray(batch_lum)
        self.batches = m.shape[0]
        self.mean = m.mean(axis=0)
        self.se = m.std(axis=0, ddof=1) / math.sqrt(self.batches)
        img = m.mean(axis=1)
        self.image_mean_se = float(img.std(ddof=1) / math.sqrt(self.batches))
        self.rgb = rgb


def reference_stats(scene, width, height, *, batches=16, spp=128, seed=1000, filter_width=0.001):
    """Per-pixel luminance mean and standard error of the reference integrator.

    The reference is rendered in ``batches`` independent batches (different seeds) so its own
    noise is measured, not assumed: mean = average of the batch means, se = std of the batch
    means / sqrt(batches). A tiny filter width puts every sample at the pixel centre, matching
    a session rendered with pixel_jitter off: FilterSampler clamps the width to >= 1e-3 px and
    tabulates the Blackman-Harris inverse CDF over a window of twice the width (Cycles' filter
    convention), so w = 0.001 keeps every sample within 0.001 px of the centre. (w = 0.01 was not
    small enough: in the standard scene one pixel centre lies within 0.005 px of an emissive
    triangle's edge and the reference saw the emitter in ~35 % of its samples;
    test_passes.py::test_reference_filter_width_tiny checks the depth passes agree.)
    """
    def one(b):
        rp = rn.ReferenceParams()
        rp.seed = seed + b
        rp.threads = 1
        rp.filter_width = filter_width
        r = rn.ReferenceRenderer(scene, width, height, rp)
        r.render(0, spp)
        buf = np.empty(width * height * 4, dtype=F32)
        r.read_combined(buf)
        return luminance(buf), buf.reshape(-1, 4)[:, :3].astype(np.float64)

    res = parallel_map(one, range(batches))
    means = [m for m, _ in res]
    rgb = [c for _, c in res]
    return RefStats(means, np.mean(rgb, axis=0))


WORKERS = max(1, min(2, os.cpu_count() or 1))


def parallel_map(fn, items, workers=None):
    """Maps fn over items with Python threads: the native calls release the GIL, so two
    single-threaded renders run on two cores with no per-pass thread synchronisation (much
    faster than one two-threaded session at 48x32 px). Results keep the order of ``items``."""
    items = list(items)
    workers = WORKERS if workers is None else workers
    if workers <= 1 or len(items) <= 1:
        return [fn(i) for i in items]
    with ThreadPoolExecutor(max_workers=workers) as ex:
        return list(ex.map(fn, items))


def seed_sweep(scene, width, height, kw, *, seeds, frames, tile_count=16, scene_sequence=None):
    """Luminance of the last frame of ``frames`` frames for each seed: array [len(seeds), H*W].

    Each seed is a fresh RestirSession (independent estimators). ``kw`` goes to restir_params.
    ``scene_sequence`` (optional) is a list of committed scenes, one per frame (camera or light
    changes between frames); otherwise the same ``scene`` is rendered every frame.
    The light tiles default to 16 x 1024 (tile_count 16) to keep the presampling pass small at
    these resolutions; unbiasedness does not depend on the tile count. Sessions run with
    threads = 1, two seeds at a time (parallel_map).
    """
    def one(seed):
        P = restir_params(seed=seed, **kw)
        P.presampling.tile_count = tile_count
        P.frame.threads = 1
        sess = rn.RestirSession(width, height, P)
        buf = np.empty(width * height * 4, dtype=F32)
        for f in range(frames):
            if scene_sequence is not None:
                sess.set_scene(scene_sequence[f])
            elif f == 0:
                sess.set_scene(scene)
            sess.render_frame()
        sess.read_frame(buf)
        return luminance(buf)

    return np.array(parallel_map(one, seeds))
