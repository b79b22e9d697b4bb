"""Light cells (native/src/restir/render/light_cells.h, docs/light-cells.md) in the session.

- The issue-10 room: a dim lamp inside a closed room, 1000 emitters 100x brighter outside. With
  power light tiles the default ReSTIR settings leave most pixels black; the cells find the lamp.
- Many point lights over a ground: the cells beat power tiles at equal frames.
- The far field: under a roof whose lamps on top are the nearest (and occluded), the lamps 10-20 m
  away that do light the ground are found by distance, not only by power.
- Extreme cell settings (1 px cells, 4096 lights per cell) stay finite and within the memory cap.
Unbiasedness of the cells is tested with the other modes in test_unbiased.py (cells_*).
"""
import sys
from pathlib import Path

import numpy as np

import _restir_native as rn

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "native"))
from _native_scene import add_mesh, material  # noqa: E402
from test_light_tree import H, W, add_box, camera, render_batches, room_scene, sphere_light  # noqa: E402

CELLS, TILES = rn.LocalLightSampling.CELLS, rn.LocalLightSampling.POWER_TILES


def restir(scene, mode, frames, seed, w=W, h=H, **fields):
    P = rn.RestirParams()
    P.frame.seed = seed
    P.frame.threads = 2
    P.presampling.local_light_sampling = mode
    for path, v in fields.items():
        g, n = path.split(".")
        setattr(getattr(P, g), n, v)
    s = rn.RestirSession(w, h, P)
    s.set_scene(scene)
    stats = [s.render_frame() for _ in range(frames)]
    out = np.empty(w * h * 4, np.float32)
    s.read_accumulated(out)
    return out.reshape(h, w, 4), stats


def test_cells_find_the_dim_lamp_in_the_room():
    truth = render_batches(room_scene(0), range(100, 108), 64,
                           light_selection=rn.LightSelection.POWER).mean(0)  # one light: exact
    crowded = room_scene(1000)
    res = {}
    for name, mode in (("tiles", TILES), ("cells", CELLS)):
        imgs = np.array([restir(crowded, mode, 16, seed)[0][..., :3].mean(-1) for seed in range(8)])
        assert np.isfinite(imgs).all()
        res[name] = ((imgs == 0).mean(), ((imgs - truth) ** 2).mean() / (truth ** 2).mean())
    print(res)
    # Per-seed relMSE is heavy-tailed (2 to 57 over 16 seeds), so 8 seeds. Measured (16 seeds,
    # 2026-12-18, after the initial pass chose its candidates in batches, which reorders the random
    # numbers): tiles 75 % black, relMSE 15.3; cells 30 % black, relMSE 5.6 (4.8 before the
    # reordering, within the seed spread). With the spatial radius scaled to the 32 px wide image
    # (4 px instead of 32, 2026-12-25; these 8 seeds): tiles 40 % black, relMSE 7.3; cells 11 %,
    # 3.7: nearer neighbours help both, the cells still more.
    assert res["tiles"][0] > 0.25 and res["cells"][0] < 0.6 * res["tiles"][0], res
    assert res["cells"][1] < 0.7 * res["tiles"][1], res


def test_cells_beat_power_tiles_among_many_lights():
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
    from light_tree_noise import many_light_scene
    w, h = 64, 36
    scene = many_light_scene(n=4000, width=w, height=h)
    rp = rn.ReferenceParams()
    rp.seed = 1000
    rp.light_selection = rn.LightSelection.TREE
    r = rn.ReferenceRenderer(scene, w, h, rp)
    r.render(0, 256, 0, r.num_tiles)
    ref = np.empty(w * h * 4, np.float32)
    r.read_combined(ref)
    ref = ref.reshape(h, w, 4)[..., :3].mean(-1)
    err = {}
    for name, mode in (("tiles", TILES), ("cells", CELLS)):
        e = []
        for seed in range(3):
            img, stats = restir(scene, mode, 8, seed, w, h)
            lum = img[..., :3].mean(-1)
            assert np.isfinite(lum).all()
            e.append(((lum - ref) ** 2 / (ref ** 2 + 1e-2)).mean())
        err[name] = float(np.mean(e))
    print(err)
    assert err["cells"] < 0.8 * err["tiles"], err


def roof_scene(seed=3):
    """The park's failure in miniature: ground under a 12 x 12 m roof with 400 lamps on top (the
    nearest lights, which fill the cells' tables and are all occluded from below), 300 lamps
    10-20 m away that light the ground under the roof sideways, and 9000 lamps 50-100 m away. All
    lamps have the same power, so the power distribution gives the 300 that matter 3 % of the
    candidates."""
    rng = np.random.default_rng(seed)
    s = rn.Scene()
    grey = s.add_material(material(base=(0.5, 0.5, 0.5)))
    add_mesh(s, [(-120, -120, 0), (120, -120, 0), (120, 120, 0), (-120, 120, 0)], [(0, 1, 2), (0, 2, 3)], grey)
    add_box(s, grey, (-6.0, -6.0, 2.0), (6.0, 6.0, 2.2))
    def ring(n, r0, r1, z):
        r, phi = rng.uniform(r0, r1, n), rng.uniform(0.0, 2.0 * np.pi, n)
        return np.stack([r * np.cos(phi), r * np.sin(phi), np.full(n, z)], 1)
    roof_top = np.stack([rng.uniform(-5.5, 5.5, 400), rng.uniform(-5.5, 5.5, 400), np.full(400, 2.5)], 1)
    for k, p in enumerate(np.concatenate([roof_top, ring(300, 10.0, 20.0, 3.0), ring(9000, 50.0, 100.0, 3.0)])):
        s.add_light(sphere_light(tuple(float(x) for x in p), 20.0, radius=0.05, key=k + 1))
    s.set_camera(camera((0.0, -3.0, 1.5), (0.0, 1.0, 0.0)))
    s.commit()
    return s


def test_far_field_finds_the_lamps_beyond_the_table():
    scene = roof_scene()
    # The truth: 16 Reference batches of 256 spp (light tree, Sobol-Burley: far less noisy than the
    # power-selected truth of 4 batches this test used before 2026-12-25, against which it read
    # median relMSE 6.03 table only and 4.50 with the far field).
    truth = render_batches(scene, range(200, 216), 256).mean(0)
    surf = truth < 5.0 * np.median(truth)  # not the lamps seen under the roof's edge
    err = {}
    for name, far in (("table_only", 0.0), ("far_field", 0.65)):
        e = []
        for seed in range(24):
            img, _ = restir(scene, CELLS, 4, seed, **{"presampling.cell_far_share": far})
            lum = img[..., :3].mean(-1)
            assert np.isfinite(lum).all()
            e.append((((lum - truth) ** 2 / (truth ** 2 + 1e-2))[surf]).mean())
        err[name] = float(np.median(e))  # a seed's error is heavy-tailed (one seed: 60 against 6)
    print(err)
    # Measured (2026-12-25, 24 seeds): median relMSE 2.38 table only, 1.73 with the far field
    # (0.73x; over 40 seeds 2.28 and 1.94, 0.85x: the tails are heavy).
    assert err["far_field"] < 0.85 * err["table_only"], err


def test_extreme_cell_settings_stay_finite():
    scene = room_scene(300)
    for fields in ({"presampling.cell_size": 1, "presampling.cell_max_lights": 4096, "presampling.cell_min_lights": 4096},
                   {"presampling.cell_size": 256, "presampling.cell_min_lights": 1, "presampling.cell_max_lights": 1},
                   {"presampling.cell_share": 0.0}, {"presampling.cell_share": 1.0},
                   {"presampling.cell_share": float("nan")},
                   {"presampling.cell_far_share": 1.0, "presampling.cell_share": 0.0},
                   {"presampling.cell_far_share": float("inf")}):
        img, stats = restir(scene, CELLS, 2, 0, **fields)
        assert np.isfinite(img).all() and img.min() >= 0.0, fields
        assert img.max() < 1e6, fields
