"""Randomised robustness: seeded random native scenes, rendered in Reference mode and every unbiased ReSTIR mode.

The hand-written cases of test_robustness.py test one bad input at a time; this file throws them together.
A seeded generator (``random_scene``) draws a scene description (plain Python data, printed on any failure so
the scene can be rebuilt with ``build(desc)``) with:

- meshes: a ground quad, boxes, random triangle soups with zero-area triangles (collinear, duplicate vertices),
  inverted winding and inverted corner normals, and in the "extreme" profile NaN/Inf/1e30 vertices (the core
  drops those faces at commit) and a whole-scene scale of 1e-6 .. 1e7;
- lights of every type (point and sphere, spot, rect, disk, sun, emissive triangles, world colour) with powers
  over 12 decades, radii 0 .. 1e3, spot half angles 0 .. pi, zero-area lights and NaN/Inf/negative emission;
- cameras (perspective and orthographic), also inside a box, inside a sphere light, or invalid (a singular
  matrix or zero extents: ``Scene.set_camera`` must raise ValueError naming the camera, native/API.md).

Every scene, every mode: no exception, every pixel finite and >= 0, no non-finite sample counted by the core,
and max below a bound derived from the scene (``value_bound``).

Mean test. The "tame" profile draws well-posed scenes: finite values, no degenerate light, moderate powers
(3 decades), lights at least 1 m above the ground, camera above every light and box. ``well_posed`` checks these
properties on the description (it does not trust the profile). For those scenes the image mean of each
unbiased ReSTIR mode, and of Reference mode with the light tree, is compared with the mean of Reference mode
with power selection. K independent seeds of a mode (fresh sessions, the last frame is the sample) give K
image means; Reference is rendered in B independent batches, at the pixel centres (filter width 1e-3 px; the
sessions run without pixel jitter, as in tests/restir/test_unbiased.py). Pixels whose centre lies within
1e-3 px of a silhouette are left out of both means (``silhouette_pixels``). Welch's t statistic with
Welch-Satterthwaite degrees of freedom is tested two-sided at a Bonferroni-corrected level over all
(scene, mode) pairs, family-wise alpha = 0.01. Student's t, not the normal: at the per-test level 4e-5 the
normal's critical value (4.1) would reject 7x too often at 31 degrees of freedom, 23x at 15. The biased
normalisations (Basic, Off) are left out: their bias is known and bounded in tests/restir/test_unbiased.py.

The seed lists are fixed, so CI renders the same scenes every run.
"""
from __future__ import annotations

import math
import os
import sys
import pprint

import numpy as np
import pytest

import _restir_native as rn

HERE = os.path.dirname(os.path.abspath(__file__))
for _d in (HERE, os.path.join(os.path.dirname(HERE), "restir")):
    if _d not in sys.path:
        sys.path.insert(0, _d)

import rt_scenes as S  # noqa: E402
from _native_scene import look_at  # noqa: E402

NAN, INF = float("nan"), float("inf")
F32 = np.float32
W, H = 16, 12

EXTREME_SEEDS = list(range(1000, 1128))
TAME_SEEDS = list(range(2000, 2048))

# Unbiased ReSTIR configurations (all with ray-traced bias correction, boiling filter and visibility reuse
# off: rt_scenes.restir_params) and their frame counts (as in test_unbiased.py: T+S and fused histories reach
# their cap by the sampled frame). POWER_TILES: the light tiles instead of the default light cells.
MODES = {
    "ris": (dict(mode="RIS", resampling="NONE"), 1),
    "restir_cells": (dict(), 6),
    "restir_power_tiles": ({"presampling.local_light_sampling": rn.LocalLightSampling.POWER_TILES}, 6),
    "fused": (dict(resampling="FUSED", discard=False), 16),
}
MEAN_SEEDS = 32          # K: sessions per mode and tame scene
REF_BATCHES, REF_SPP = 16, 48
FAMILY_ALPHA = 0.01


# ---- Student's t tail (numpy/math only: no scipy in the environment) -----------------------------------------

def _betacf(a, b, x):
    """Continued fraction of the regularised incomplete beta function (modified Lentz)."""
    tiny = 1e-300
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 400):
        m2 = 2 * m
        aa = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        h *= d * c
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > tiny else tiny)
        c = 1.0 + aa / c
        c = c if abs(c) > tiny else tiny
        de = d * c
        h *= de
        if abs(de - 1.0) < 1e-15:
            break
    return h


def _betainc(a, b, x):
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    lbt = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x)
    if x < (a + 1.0) / (a + b + 2.0):
        return math.exp(lbt) * _betacf(a, b, x) / a
    return 1.0 - math.exp(lbt) * _betacf(b, a, 1.0 - x) / b


def t_two_sided_p(t, df):
    """P(|T| > |t|) for Student's t with df (real) degrees of freedom."""
    return _betainc(0.5 * df, 0.5, df / (df + t * t))


def welch_test(x, ref):
    """(t, df, p) of Welch's two-sample test of mean(x) == mean(ref); p = 1 when both are constant and equal."""
    x, ref = np.asarray(x, np.float64), np.asarray(ref, np.float64)
    vx, vr = x.var(ddof=1) / len(x), ref.var(ddof=1) / len(ref)
    diff = float(x.mean() - ref.mean())
    if vx + vr == 0.0:
        # Deterministic on both sides (a black or constant scene): only round-off may differ.
        same = abs(diff) <= 1e-5 * max(abs(float(ref.mean())), 1e-30)
        return (0.0 if same else INF), INF, (1.0 if same else 0.0)
    t = diff / math.sqrt(vx + vr)
    df = (vx + vr) ** 2 / ((vx ** 2 / (len(x) - 1) if vx else 0.0) + (vr ** 2 / (len(ref) - 1) if vr else 0.0))
    return t, df, t_two_sided_p(t, df)


def test_t_tail_matches_known_quantiles():
    # Tabulated two-sided quantiles of Student's t, and the normal limit.
    assert t_two_sided_p(2.131, 15) == pytest.approx(0.05, rel=2e-3)
    assert t_two_sided_p(4.073, 15) == pytest.approx(0.001, rel=3e-3)
    assert t_two_sided_p(3.767, 23) == pytest.approx(0.001, rel=3e-3)
    assert t_two_sided_p(3.2905, 1e7) == pytest.approx(0.001, rel=3e-3)


def test_welch_test_false_positive_rate_and_power():
    """The level is what it claims on normal samples of the sizes used here, and a 3-sigma bias is found."""
    rng = np.random.default_rng(5)
    trials, level = 4000, 0.01
    rejected = sum(welch_test(rng.normal(1.0, 0.3, MEAN_SEEDS), rng.normal(1.0, 0.1, REF_BATCHES))[2] < level
                   for _ in range(trials))
    # Binomial(4000, 0.01): mean 40, sd 6.3.
    assert 15 <= rejected <= 65, rejected
    se = math.sqrt(0.3 ** 2 / MEAN_SEEDS + 0.1 ** 2 / REF_BATCHES)
    found = sum(welch_test(rng.normal(1.0 + 6 * se, 0.3, MEAN_SEEDS), rng.normal(1.0, 0.1, REF_BATCHES))[2] < level
                for _ in range(200))
    assert found > 180, found


# ---- Scene generator ------------------------------------------------------------------------------------------

def _log_uniform(rng, lo, hi):
    return float(math.exp(rng.uniform(math.log(lo), math.log(hi))))


def _unit(rng):
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def _tup(v):
    return tuple(float(x) for x in v)


def _box_mesh(lo, hi):
    x0, y0, z0 = lo
    x1, y1, z1 = hi
    v = [[x0, y0, z0], [x1, y0, z0], [x1, y1, z0], [x0, y1, z0], [x0, y0, z1], [x1, y0, z1], [x1, y1, z1],
         [x0, y1, z1]]
    f = [[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4], [1, 2, 6], [1, 6, 5], [2, 3, 7],
         [2, 7, 6], [3, 0, 4], [3, 4, 7]]
    return v, f


def _bad_value(rng):
    return [NAN, INF, -INF, 1e30, -1e19][int(rng.integers(5))]


def _emission(rng, profile):
    """Emission scale: 3 decades (tame) or 12 decades plus the odd NaN/Inf/negative/zero (extreme)."""
    if profile == "tame":
        return _log_uniform(rng, 0.3, 300.0)
    r = rng.random()
    if r < 0.08:
        return [NAN, INF, -1.0, 0.0][int(rng.integers(4))]
    return _log_uniform(rng, 1e-6, 1e6)


def random_scene(seed, profile):
    """A scene description: dict of plain values (see the module doc). profile: "tame" or "extreme"."""
    rng = np.random.default_rng(seed)
    tame = profile == "tame"
    scale = 1.0 if tame else [1.0, 1.0, 1e-6, 1e-3, 1e3, 1e7][int(rng.integers(6))]
    d = dict(seed=seed, profile=profile, scale=scale, meshes=[], lights=[], materials=[])
    mats = d["materials"]
    n_mat = int(rng.integers(1, 4))
    for _ in range(n_mat):
        kind = ["DIFFUSE", "PRINCIPLED"][int(rng.integers(2))]
        mats.append(dict(kind=kind, base=_tup(rng.uniform(0.05, 0.95, 3)), roughness=float(rng.uniform(0.05, 1.0)),
                         metallic=float(rng.uniform(0, 1)) if kind == "PRINCIPLED" else 0.0, emission=(0, 0, 0)))
    # Ground: a big quad at z = 0 (inverted winding half the time: the core shades both sides).
    g = [[-4, -4, 0], [4, -4, 0], [4, 4, 0], [-4, 4, 0]]
    d["meshes"].append(dict(pos=g, idx=[[0, 1, 2], [0, 2, 3]] if rng.random() < 0.5 else [[0, 2, 1], [0, 3, 2]],
                            mat=0, normals=None))
    for _ in range(int(rng.integers(0, 3))):
        c = rng.uniform(-1.5, 1.5, 2)
        hsz = rng.uniform(0.1, 0.6, 3)
        v, f = _box_mesh((c[0] - hsz[0], c[1] - hsz[1], 0.0), (c[0] + hsz[0], c[1] + hsz[1], 2 * hsz[2]))
        if rng.random() < 0.3:
            f = [[a, c_, b] for a, b, c_ in f]  # inverted winding
        d["meshes"].append(dict(pos=v, idx=f, mat=int(rng.integers(n_mat)), normals=None))
    # A triangle soup with degenerate triangles (and, extreme, bad or tiny/huge vertices).
    n = int(rng.integers(3, 12))
    pos = (rng.uniform(-1.5, 1.5, (3 * n, 3)) + [0, 0, 1.0]).tolist()
    idx = [[3 * i, 3 * i + 1, 3 * i + 2] for i in range(n)]
    pos += [[0.0, 0.0, 1.0], [0.5, 0.5, 1.5], [1.0, 1.0, 2.0]]  # collinear
    idx += [[3 * n, 3 * n + 1, 3 * n + 2], [0, 0, 1], [2, 2, 2]]  # collinear, duplicate, all one vertex
    if not tame:
        for _ in range(int(rng.integers(1, 4))):
            k = int(rng.integers(len(pos)))
            pos[k] = list(pos[k])
            pos[k][int(rng.integers(3))] = _bad_value(rng)
        if rng.random() < 0.5:  # a sliver 1e-6 wide and a triangle 1e7 across
            pos += [[0.1, 0.1, 0.5], [0.1 + 1e-6, 0.1, 0.5], [0.1, 0.1 + 1e-6, 0.5]]
            pos += [[-1e7, -1e7, -5.0], [1e7, -1e7, -5.0], [0.0, 1e7, -5.0]]
            m = len(pos)
            idx += [[m - 6, m - 5, m - 4], [m - 3, m - 2, m - 1]]
        if rng.random() < 0.5:  # indices out of range and negative (dropped and counted like NaN vertices)
            idx += [[0, 1, len(pos) + 5], [-1, 0, 1]]
    normals = None
    if rng.random() < 0.5:  # corner normals, inverted half the time (the core must not trust their sign)
        sign = -1.0 if rng.random() < 0.5 else 1.0
        normals = [_tup(sign * _unit(rng)) for _ in range(3 * len(idx))]
    d["meshes"].append(dict(pos=pos, idx=idx, mat=int(rng.integers(n_mat)), normals=normals))
    # Emissive triangles: their own material.
    if rng.random() < 0.6:
        e = _emission(rng, profile) * 0.05
        mats.append(dict(kind="EMISSION", base=(0.5, 0.5, 0.5), roughness=0.5, metallic=0.0,
                         emission=_tup(np.array([e, e, e]) * rng.uniform(0.3, 1.0, 3))))
        m_e = len(mats) - 1
        k = int(rng.integers(1, 6))
        c = rng.uniform([-1.5, -1.5, 1.8], [1.5, 1.5, 2.8], (k, 3))
        size = rng.uniform(0.1, 0.5) if tame else _log_uniform(rng, 1e-4, 3.0)
        pos_e, idx_e = [], []
        for i in range(k):
            a, b = _unit(rng), _unit(rng)
            pos_e += [_tup(c[i]), _tup(c[i] + size * a), _tup(c[i] + size * b)]
            idx_e.append([3 * i, 3 * i + 1, 3 * i + 2])
        if not tame:
            pos_e += [_tup(c[0])] * 3  # a zero-area emitter
            idx_e.append([3 * k, 3 * k + 1, 3 * k + 2])
        d["meshes"].append(dict(pos=pos_e, idx=idx_e, mat=m_e, normals=None))
    # Lights.
    types = ["POINT", "SPOT", "RECT", "DISK", "SUN"]
    for _ in range(int(rng.integers(1, 6))):
        t = types[int(rng.integers(len(types)))]
        e = _emission(rng, profile)
        col = rng.uniform(0.3, 1.0, 3)
        emission = _tup(np.array([e, e, e]) * col) if math.isfinite(e) else (e, 1.0, 1.0)
        p = rng.uniform([-1.5, -1.5, 1.0], [1.5, 1.5, 3.0])
        L = dict(type=t, position=_tup(p), emission=emission, soft_falloff=bool(rng.random() < 0.5),
                 visible_camera=bool(rng.random() < 0.7), cast_shadow=bool(tame or rng.random() < 0.8))
        down = _unit(rng)
        down[2] = -abs(down[2]) - 0.3
        down /= np.linalg.norm(down)
        L["direction"] = _tup(down)
        if t in ("POINT", "SPOT"):
            L["radius"] = rng.uniform(0.02, 0.3) if tame else [0.0, 1e-6, 0.01, 0.5, 5.0, 1e3][int(rng.integers(6))]
        if t == "SPOT":
            L["spot_half_angle"] = float(rng.uniform(0.3, 1.5) if tame else rng.uniform(0.0, math.pi))
            L["spot_blend"] = float(rng.uniform(0.0, 1.0))
            L["spot_square"] = bool(rng.random() < 0.3)
        if t in ("RECT", "DISK"):
            u = np.cross(down, _unit(rng))
            u /= np.linalg.norm(u)
            v = np.cross(down, u)
            su, sv = (rng.uniform(0.05, 0.6, 2) if tame else
                      [_log_uniform(rng, 1e-4, 1e3), [0.0, 1e-7, 0.3, 1e3][int(rng.integers(4))]])
            L["axis_u"], L["axis_v"] = _tup(su * u), _tup(sv * v)
            L["emission"] = _tup(np.array(emission) * (0.2 if tame else 1.0))
        if t == "SUN":
            L["sun_half_angle"] = float(rng.uniform(0.0, 0.3) if tame else rng.uniform(0.0, math.pi / 2))
            L["emission"] = _tup(np.array(emission) * (0.01 if tame else 1.0))
        d["lights"].append(L)
    world = rng.uniform(0.0, 0.3, 3) * (1.0 if tame else _log_uniform(rng, 1e-6, 1e6))
    if not tame and rng.random() < 0.1:
        world[0] = NAN
    d["world"] = _tup(world) if rng.random() < 0.7 else (0.0, 0.0, 0.0)
    # Camera.
    if tame:
        az, el, dist = rng.uniform(0, 2 * math.pi), rng.uniform(0.65, 1.3), rng.uniform(6.0, 9.0)
        eye = [dist * math.cos(el) * math.cos(az), dist * math.cos(el) * math.sin(az), dist * math.sin(el)]
        d["camera"] = dict(kind="look", type="PERSPECTIVE", eye=eye, target=_tup(rng.uniform(-0.5, 0.5, 3)),
                           half_width=float(rng.uniform(0.3, 0.8)))
    else:
        k = int(rng.integers(6))
        if k == 0:   # inside the first box (or just above the ground if there is none)
            box = d["meshes"][1]["pos"] if len(d["meshes"]) > 2 and len(d["meshes"][1]["pos"]) == 8 else None
            eye = _tup(np.mean(box, axis=0)) if box is not None else (0.0, 0.0, 1e-3)
            d["camera"] = dict(kind="look", type="PERSPECTIVE", eye=eye, target=(0.3, 0.2, 5.0), half_width=1.0)
        elif k == 1:  # inside the first light (a sphere if it is a point light with a radius)
            d["camera"] = dict(kind="look", type="PERSPECTIVE", eye=d["lights"][0]["position"],
                               target=(0.0, 0.0, 0.0), half_width=1.5)
        elif k == 2:  # orthographic, tiny or huge
            d["camera"] = dict(kind="look", type="ORTHOGRAPHIC", eye=(0.2, -0.3, 5.0), target=(0.0, 0.0, 0.0),
                               half_width=[1e-6, 3.0, 1e6][int(rng.integers(3))])
        elif k == 3:  # invalid: refused by set_camera
            d["camera"] = dict(kind="invalid", how=["singular", "zero_extent", "nan_extent"][int(rng.integers(3))])
        else:
            d["camera"] = dict(kind="look", type="PERSPECTIVE", eye=(1.0, -6.0, 4.0), target=(0.0, 0.0, 0.5),
                               half_width=float(rng.uniform(0.05, 3.0)))
    return d


def _finite_all(x):
    return all(math.isfinite(float(v)) for v in np.ravel(np.asarray(x, np.float64)))


def well_posed(d):
    """True if the description has the properties the mean test needs (module doc), whatever its profile."""
    if d["scale"] != 1.0 or d["camera"]["kind"] != "look":
        return False
    for m in d["meshes"]:
        if not _finite_all(m["pos"]) or np.abs(np.asarray(m["pos"])).max() > 10.0:
            return False
    for m in d["materials"]:
        e = max(m["emission"])
        if not _finite_all(m["emission"]) or min(m["emission"]) < 0 or e > 100.0:
            return False
    powers = []
    for L in d["lights"]:
        if not _finite_all(L["emission"]) or min(L["emission"]) <= 0 or not L["cast_shadow"]:
            return False
        if L["position"][2] < 1.0:   # away from the ground (1/d^2 tails)
            return False
        if L["type"] in ("POINT", "SPOT") and not 0.01 <= L["radius"] <= 0.5:
            return False
        if L["type"] == "SPOT" and not 0.2 <= L["spot_half_angle"] <= 1.6:
            return False
        if L["type"] in ("RECT", "DISK") and min(np.linalg.norm(L["axis_u"]), np.linalg.norm(L["axis_v"])) < 0.02:
            return False
        if L["type"] == "SUN" and L["sun_half_angle"] > 0.5:
            return False
        if L["type"] != "SUN":  # irradiance, not comparable with the others' intensity or radiance
            powers.append(max(L["emission"]))
    if powers and max(powers) / min(powers) > 1e4:
        return False
    if not _finite_all(d["world"]) or max(d["world"]) > 1.0:
        return False
    eye = np.asarray(d["camera"]["eye"])
    return eye[2] > 3.5 and np.linalg.norm(eye) > 5.0   # above every light and box


def build(d):
    """rn.Scene from a description; returns (scene, commit report, camera_error or None)."""
    s = rn.Scene()
    sc = d["scale"]
    ids = []
    for m in d["materials"]:
        mat = rn.Material()
        mat.kind = getattr(rn.MaterialKind, m["kind"])
        mat.base_color = m["base"]
        mat.roughness = m["roughness"]
        mat.metallic = m["metallic"]
        mat.emission = m["emission"]
        ids.append(s.add_material(mat))
    for key, m in enumerate(d["meshes"]):
        p = np.ascontiguousarray(np.asarray(m["pos"], np.float64) * sc, dtype=F32)
        i = np.ascontiguousarray(m["idx"], dtype=np.int32)
        n = None if m["normals"] is None else np.ascontiguousarray(m["normals"], dtype=F32)
        mesh = s.add_mesh(p, i, n, None, None)
        s.add_instance(mesh, np.eye(4, dtype=F32), np.array([ids[m["mat"]]], np.int32), key + 1)
    for k, L in enumerate(d["lights"]):
        l = rn.Light()
        l.type = getattr(rn.LightType, L["type"])
        l.position = _tup(np.asarray(L["position"]) * sc)
        l.direction = L["direction"]
        l.emission = L["emission"]
        l.soft_falloff = L["soft_falloff"]
        l.visible_camera = L["visible_camera"]
        l.cast_shadow = L["cast_shadow"]
        if "radius" in L:
            l.radius = L["radius"] * sc
        if "spot_half_angle" in L:
            l.spot_half_angle, l.spot_blend, l.spot_square = L["spot_half_angle"], L["spot_blend"], L["spot_square"]
        if "axis_u" in L:
            l.axis_u = _tup(np.asarray(L["axis_u"]) * sc)
            l.axis_v = _tup(np.asarray(L["axis_v"]) * sc)
        if "sun_half_angle" in L:
            l.sun_half_angle = L["sun_half_angle"]
        l.key = 100 + k
        s.add_light(l)
    s.set_world(d["world"])
    cam = d["camera"]
    camera_error = None
    c = rn.Camera()
    if cam["kind"] == "invalid":
        c.type = rn.CameraType.PERSPECTIVE
        c.world_from_camera = (np.zeros((4, 4), F32) if cam["how"] == "singular" else
                               look_at((0.0, -5.0, 3.0), (0.0, 0.0, 0.0)))
        c.half_width = 0.0 if cam["how"] == "zero_extent" else (NAN if cam["how"] == "nan_extent" else 0.5)
        c.half_height = 0.4
        with pytest.raises(ValueError, match="camera") as exc:
            s.set_camera(c)
        camera_error = str(exc.value)
        # The export would stop here; the core must still render the scene with a valid camera.
        c = rn.Camera()
        c.world_from_camera = _scaled_frame(look_at((0.0, -6.0, 4.0), (0.0, 0.0, 0.5)), sc)
        c.half_width, c.half_height = 0.5, 0.5 * H / W
        c.clip_start, c.clip_end = 1e-3 * sc, 1e3 * sc
    else:
        c.type = getattr(rn.CameraType, cam["type"])
        c.world_from_camera = _scaled_frame(look_at(cam["eye"], cam["target"]), sc)
        hw = cam["half_width"] * (sc if cam["type"] == "ORTHOGRAPHIC" else 1.0)
        c.half_width, c.half_height = hw, hw * H / W
        c.clip_start = 1e-3 * sc
        c.clip_end = 1e3 * sc
    s.set_camera(c)
    rep = s.commit()
    return s, rep, camera_error


def _scaled_frame(m, sc):
    m = np.array(m, np.float64)
    m[:3, 3] *= sc
    return np.ascontiguousarray(m, dtype=F32)


# ---- Rendering and checks ------------------------------------------------------------------------------------

def value_bound(d):
    """Largest pixel value a sane render can reach, from the description (a coarse bound, not a tight one).

    A pixel is at most what the camera sees directly (the brightest radiance) plus the direct light on one
    surface, each estimated from one or a few samples: we allow the largest emission value (intensity,
    radiance, irradiance or world) times 1/d_min^2 with d_min the smallest distance the scene can make
    meaningful at float32 precision (1e-4 of its scale), and times 1e3 for the estimator's pdf ratios. Garbage
    (a division by a denormal, an unclamped 1/0) lands far above it, near float32's 3.4e38.
    """
    e = [1.0]
    for L in d["lights"]:
        v = [x for x in L["emission"] if math.isfinite(x) and x > 0]
        if v:
            big = max(v)
            if L["type"] in ("POINT", "SPOT") and L.get("radius", 0.0) > 0.0:
                # Seen as a sphere: radiance = I / (pi r^2).
                big = max(big, big / (math.pi * (L["radius"] * d["scale"]) ** 2))
            e.append(big)
    for m in d["materials"]:
        v = [x for x in m["emission"] if math.isfinite(x) and x > 0]
        if v:
            e.append(max(v))
    e += [x for x in d["world"] if math.isfinite(x)]
    d_min = 1e-4 * d["scale"]
    return min(3e38, max(e) * 1e3 / min(1.0, d_min) ** 2)


K_MAX_COORD = 1.0e18   # native/src/restir/core/sanitize.h: vertices at or beyond are dropped like NaN


def expected_drops(d):
    """(faces with a NaN/Inf/huge vertex, faces with a repeated vertex index) the commit must report, computed
    in float32 after the scene scale as the core sees them. Other zero-area faces (collinear, a 1e-6 sliver
    that underflows) may be dropped too, so the second number is a lower bound."""
    bad, repeated = 0, 0
    for m in d["meshes"]:
        p = (np.asarray(m["pos"], np.float64) * d["scale"]).astype(F32)
        with np.errstate(invalid="ignore"):
            ok = np.isfinite(p).all(axis=1) & (np.abs(p) < K_MAX_COORD).all(axis=1)
        for tri in m["idx"]:
            if not all(0 <= i < len(p) for i in tri) or not ok[list(tri)].all():
                bad += 1
            elif len(set(tri)) < 3:
                repeated += 1
    return bad, repeated


def check_report(d, rep):
    bad, repeated = expected_drops(d)
    assert rep["dropped_nonfinite"] == bad, rep
    assert rep["dropped_degenerate"] >= repeated, rep
    if bad:
        assert any("non-finite" in w for w in rep["warnings"]), rep["warnings"]
    # The core reads NaN/Inf/negative emission components as 0 (light.cpp clamp_emission; the add-on skips such
    # lights earlier, with a warning): a light with no finite positive component is skipped.
    skipped = sum(1 for L in d["lights"] if not any(math.isfinite(x) and x > 0.0 for x in L["emission"]))
    assert rep["disabled_lights"] >= skipped, rep
    assert rep["lights"] + rep["disabled_lights"] >= len(d["lights"]), rep


def _render_reference(scene, seed, spp, selection="POWER"):
    rp = rn.ReferenceParams()
    rp.light_selection = getattr(rn.LightSelection, selection)
    rp.seed = seed
    rp.threads = 1
    rp.filter_width = 0.001
    r = rn.ReferenceRenderer(scene, W, H, rp)
    r.render(0, spp)
    buf = np.empty(W * H * 4, F32)
    r.read_combined(buf)
    depth = np.empty(W * H, F32)
    r.read_depth(depth)  # the mean over the pixel's samples
    return buf.reshape(H, W, 4), r.stats(), depth.reshape(H, W)


def _render_mode(scene, kw, frames, seed):
    P = S.restir_params(seed=seed, **kw)
    P.presampling.tile_count = 16
    P.frame.threads = 1
    sess = rn.RestirSession(W, H, P)
    sess.set_scene(scene)
    nonfinite = 0
    for _ in range(frames):
        nonfinite += int(sess.render_frame()["nonfinite"])
    buf = np.empty(W * H * 4, F32)
    sess.read_frame(buf)
    depth = np.empty(W * H, F32)
    sess.read_depth(depth)  # at the pixel centre (no jitter)
    return buf.reshape(H, W, 4), nonfinite, depth.reshape(H, W)


def _check_image(img, nonfinite, bound, what):
    rgb = img[..., :3]
    assert np.isfinite(img).all(), f"{what}: non-finite pixels"
    assert nonfinite == 0, f"{what}: {nonfinite} non-finite samples counted by the core"
    assert rgb.min() >= 0.0, f"{what}: negative pixel {rgb.min()}"
    assert rgb.max() <= bound, f"{what}: max {rgb.max():.3g} above the bound {bound:.3g}"


def _luminance_mean(img, mask=None):
    a = img.astype(np.float64)
    lum = 0.2126 * a[..., 0] + 0.7152 * a[..., 1] + 0.0722 * a[..., 2]
    return float(lum.mean() if mask is None else lum[mask].mean())


def silhouette_pixels(ref_depths, centre_depth):
    """Pixels whose Reference samples (within 1e-3 px of the centre) did not all hit the surface at the centre.

    The sessions see exactly the pixel centre; Reference cannot (its filter width is at least 1e-3 px). A pixel
    centre within 1e-3 px of a silhouette is then a different integral in the two, and if the surface in front
    is an emitter the difference is large (seed 2029 before this mask: one pixel seeing an emissive triangle in
    67 % of its Reference samples and 100 % of the session's made RIS +1.3 % on the image, t = 12). Such a pixel
    has a Reference mean depth off the centre's, in some batch."""
    bad = np.zeros(centre_depth.shape, bool)
    for d in ref_depths:
        bad |= np.abs(d.astype(np.float64) - centre_depth) > 1e-3 * np.maximum(np.abs(centre_depth), 1e-30)
    return bad


def _describe(d):
    return "scene description (rebuild with build(random_scene(seed, profile))):\n" + pprint.pformat(d, width=110)


@pytest.mark.parametrize("seed", EXTREME_SEEDS)
def test_extreme_random_scene_renders_finite(seed):
    d = random_scene(seed, "extreme")
    try:
        scene, rep, _ = build(d)
        check_report(d, rep)
        bound = value_bound(d)
        for selection in ("POWER", "TREE"):
            img, st, _ = _render_reference(scene, seed, 8, selection)
            _check_image(img, int(st["nonfinite_samples"]), bound, f"reference ({selection})")
        for name, (kw, frames) in MODES.items():
            img, nonfinite, _ = _render_mode(scene, kw, min(frames, 4), seed)
            _check_image(img, nonfinite, bound, name)
    except BaseException as exc:
        raise AssertionError(f"{type(exc).__name__}: {exc}\n{_describe(d)}") from exc


def _features(d):
    """Names of the ingredients a description contains (for the coverage test)."""
    f = set()
    for L in d["lights"]:
        f.add(L["type"])
        if not any(math.isfinite(x) and x > 0 for x in L["emission"]):
            f.add("light_without_energy")
        elif not _finite_all(L["emission"]):
            f.add("light_nonfinite_component")
        if L.get("radius") == 0.0:
            f.add("delta_point")
        if L.get("radius", 0.0) >= 1e3:
            f.add("radius_1e3")
        if L.get("spot_half_angle", 0.0) > math.pi / 2:
            f.add("spot_beyond_hemisphere")
        if "axis_v" in L and np.linalg.norm(L["axis_v"]) == 0.0:
            f.add("zero_area_light")
        if not L["cast_shadow"]:
            f.add("no_shadow")
    if any(m["kind"] == "EMISSION" for m in d["materials"]):
        f.add("emissive_triangles")
    if max(d["world"]) > 0 or not _finite_all(d["world"]):
        f.add("world")
    if not _finite_all(d["world"]):
        f.add("world_nan")
    bad, repeated = expected_drops(d)
    if bad:
        f.add("dropped_vertices")
    if repeated:
        f.add("repeated_vertices")
    if any(m["normals"] is not None for m in d["meshes"]):
        f.add("corner_normals")
    f.add(f"scale_{d['scale']:g}")
    cam = d["camera"]
    f.add(f"camera_{cam['kind']}")
    if cam["kind"] == "look":
        f.add(f"camera_{cam['type']}")
        if tuple(cam["eye"]) == tuple(d["lights"][0]["position"]):
            f.add("camera_inside_light")
    return f


def test_generators_cover_what_the_module_doc_claims():
    tame = set().union(*(_features(random_scene(s, "tame")) for s in TAME_SEEDS))
    extreme = set().union(*(_features(random_scene(s, "extreme")) for s in EXTREME_SEEDS))
    every_light = {"POINT", "SPOT", "RECT", "DISK", "SUN", "emissive_triangles", "world"}
    assert every_light | {"repeated_vertices", "corner_normals"} <= tame, tame
    assert every_light | {"light_without_energy", "light_nonfinite_component", "delta_point", "radius_1e3",
                          "spot_beyond_hemisphere", "zero_area_light", "no_shadow", "world_nan", "dropped_vertices",
                          "repeated_vertices", "corner_normals", "scale_1e-06", "scale_1e+07", "camera_invalid",
                          "camera_ORTHOGRAPHIC", "camera_inside_light"} <= extreme, extreme


def test_tame_profile_is_well_posed_and_extreme_is_not():
    """The filter accepts every tame scene and rejects every extreme one: the mean test covers what it claims."""
    assert all(well_posed(random_scene(s, "tame")) for s in TAME_SEEDS)
    assert not any(well_posed(random_scene(s, "extreme")) for s in EXTREME_SEEDS)


@pytest.mark.parametrize("seed", TAME_SEEDS)
def test_tame_random_scene_means_match_reference(seed):
    d = random_scene(seed, "tame")
    try:
        _tame_means(seed, d)
    except BaseException as exc:
        raise AssertionError(f"{type(exc).__name__}: {exc}\n{_describe(d)}") from exc


def _tame_means(seed, d):
    assert well_posed(d)
    n_tests = len(TAME_SEEDS) * (len(MODES) + 1)
    level = FAMILY_ALPHA / n_tests
    scene, rep, _ = build(d)
    check_report(d, rep)
    bound = value_bound(d)
    # Independent renders (sessions, reference batches) two at a time: the native calls release the GIL.
    ref_runs = S.parallel_map(lambda b: _render_reference(scene, 50_000 + b, REF_SPP), range(REF_BATCHES))
    centre_depth = _render_mode(scene, MODES["ris"][0], 1, 0)[2].astype(np.float64)
    mask = ~silhouette_pixels([dep for _, _, dep in ref_runs], centre_depth)
    # The mask must leave almost all of the image (a pixel centre near a silhouette is rare at 16x12).
    assert mask.sum() >= 0.95 * mask.size, f"{mask.size - mask.sum()} silhouette pixels"
    ref = []
    for img, st, _ in ref_runs:
        _check_image(img, int(st["nonfinite_samples"]), bound, "reference")
        ref.append(_luminance_mean(img, mask))
    lines, failed = [f"{mask.size - mask.sum()} silhouette pixels left out"], []
    for name, (kw, frames) in {"reference_light_tree": (None, 0), **MODES}.items():
        means = []
        if kw is None:  # Reference mode with the light tree, in batches like the power-selection reference
            runs = S.parallel_map(lambda b: _render_reference(scene, 60_000 + b, REF_SPP, "TREE"), range(REF_BATCHES))
            runs = [(img, int(st["nonfinite_samples"]), None) for img, st, _ in runs]
        else:
            runs = S.parallel_map(lambda k: _render_mode(scene, kw, frames, 1 + k), range(MEAN_SEEDS))
        for img, nonfinite, depth in runs:
            _check_image(img, nonfinite, bound, name)
            if depth is not None:  # every session sees the same pixel centres
                assert np.array_equal(depth, centre_depth.astype(F32)), name
            means.append(_luminance_mean(img, mask))
        t, df, p = welch_test(means, ref)
        rel = np.mean(means) / max(np.mean(ref), 1e-30) - 1.0
        lines.append(f"{name}: mean {np.mean(means):.5g} vs reference {np.mean(ref):.5g} ({rel:+.2%}), "
                     f"t = {t:.2f}, df = {df:.1f}, p = {p:.2e} (level {level:.1e})")
        if p < level:
            failed.append(name)
    print(f"seed {seed}:\n  " + "\n  ".join(lines))
    assert not failed, f"{failed} disagree with the reference:\n  " + "\n  ".join(lines)
