# The benchmark's arithmetic and plotting (bench/tools.py): metrics, interpolation, PNG writer.
import math
import struct
import sys
import zlib
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from bench import tools as T  # noqa: E402


def _decode_png(data):
    """Minimal decoder for the writer's own output (8-bit RGB, filter 0), checking every CRC."""
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    pos, idat, hdr = 8, b"", None
    while pos < len(data):
        n = struct.unpack(">I", data[pos:pos + 4])[0]
        kind, body = data[pos + 4:pos + 8], data[pos + 8:pos + 8 + n]
        crc = struct.unpack(">I", data[pos + 8 + n:pos + 12 + n])[0]
        assert crc == zlib.crc32(kind + body) & 0xFFFFFFFF, kind
        if kind == b"IHDR":
            hdr = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    w, h, depth, ctype = hdr[:4]
    assert (depth, ctype) == (8, 2)
    raw = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(h, 1 + 3 * w)
    assert (raw[:, 0] == 0).all()
    return raw[:, 1:].reshape(h, w, 3)


def test_png_roundtrip(tmp_path):
    rng = np.random.default_rng(3)
    img = rng.integers(0, 256, size=(7, 11, 3), dtype=np.uint8)
    p = tmp_path / "x.png"
    T.write_png(p, img)
    np.testing.assert_array_equal(_decode_png(p.read_bytes()), img)
    with pytest.raises(ValueError):
        T.png_bytes(np.zeros((4, 4), np.uint8))


def test_relmse_is_scale_invariant_and_masked():
    rng = np.random.default_rng(1)
    ref = rng.uniform(0.2, 2.0, size=(16, 16, 3))
    img = ref * (1 + 0.1 * rng.standard_normal(ref.shape))
    mask = np.zeros((16, 16), bool)
    mask[:8] = True
    e = T.relmse(img, ref, T.surface_scale(ref, mask), mask)
    e_bright = T.relmse(100 * img, 100 * ref, T.surface_scale(100 * ref, mask), mask)
    assert e == pytest.approx(e_bright, rel=1e-12)
    # Known value: one pixel off by +100 % of a reference of 1 (scale 1), eps 0.01.
    ref1 = np.ones((2, 2, 3))
    img1 = ref1.copy()
    img1[0, 0] = 2.0
    assert T.relmse(img1, ref1, 1.0) == pytest.approx(1.0 / 1.01 / 4)
    m = np.array([[True, False], [False, False]])
    assert T.relmse(img1, ref1, 1.0, m) == pytest.approx(1.0 / 1.01)
    assert T.relmse(img1, ref1, 1.0, ~m) == 0.0
    # Values are clipped at REL_CLIP x the surface mean: a lamp at 1e5 counts as one at the clip.
    img1[0, 0] = 1e5
    assert T.relmse(img1, ref1, 1.0, m) == pytest.approx((T.REL_CLIP - 1) ** 2 / 1.01)


def test_relmse_trimmed_leaves_out_only_the_largest_pixel_errors():
    ref = np.ones((40, 50, 3))                  # 2,000 pixels: 0.1 % is 2 of them
    img = ref.copy()
    img[..., :] = 1.1                           # every pixel 10 % off ...
    img[0, 0] = img[5, 7] = 1e5                 # ... and two lamp hits
    base = 0.01 / 1.01
    assert T.relmse_trimmed(img, ref, 1.0) == pytest.approx(base)
    assert T.relmse(img, ref, 1.0) > 50 * base  # the two hits decide the plain mean
    img[9, 9] = 1e5                             # a third hit is kept
    hit = (T.REL_CLIP - 1) ** 2 / 1.01
    assert T.relmse_trimmed(img, ref, 1.0) == pytest.approx((1997 * base + hit) / 1998)
    # Each image trims its own worst pixels: an exact image stays exact.
    assert T.relmse_trimmed(ref, ref, 1.0) == 0.0


def test_mean_ratio():
    ref = np.ones((4, 4, 4))
    img = np.full((4, 4, 4), 0.83)
    img[..., 3] = 5.0          # alpha is ignored
    assert T.mean_ratio(img, ref) == pytest.approx(0.83)
    mask = np.zeros((4, 4), bool)
    mask[0, 0] = True
    img[0, 0, :3] = 1.0
    assert T.mean_ratio(img, ref, mask) == pytest.approx(1.0)


def test_reference_noise_floor_predicts_the_error_it_adds():
    # Two independent halves of a noisy "reference": the floor must match the relMSE that a
    # perfect image (the truth) gets against the combined reference. First order in the
    # reference's relative noise (5 % per half here, a floor of ~0.001 as in the benchmark).
    rng = np.random.default_rng(7)
    truth = np.ones((200, 200, 3))
    sigma = 0.05
    a = truth + sigma * rng.standard_normal(truth.shape)
    b = truth + sigma * rng.standard_normal(truth.shape)
    floor = T.reference_noise_floor(a, b, 1.0)
    actual = T.relmse(truth, 0.5 * (a + b), 1.0)
    assert floor == pytest.approx(actual, rel=0.05)
    assert floor == pytest.approx(sigma ** 2 / 2 / 1.01, rel=0.05)


def test_emitter_free_mask():
    comb = np.ones((5, 5, 3))
    em = np.zeros((5, 5, 3))
    em[1, 1] = 0.5      # an emitter seen here
    em[4, 0] = 1e-5     # negligible filter tail
    comb[4, 4] = 0.0    # black pixel: no surface information
    m = T.emitter_free_mask(em, comb, dilate=0)
    assert not m[1, 1] and m[4, 0] and not m[4, 4] and m[0, 1]
    m = T.emitter_free_mask(em, comb)        # one pixel around the emitter goes too
    assert not m[0, 1] and not m[1, 2] and not m[2, 1] and m[0, 0] and m[3, 3] and m[4, 0]
    assert m.sum() == 25 - 5 - 1


def test_interp_loglog_exact_on_power_law():
    t = [0.5, 1.0, 2.0, 4.0]
    e = [0.8 / x for x in t]           # error ~ 1/time
    v, st = T.interp_loglog(t, e, 1.5)
    assert st == "interpolated" and v == pytest.approx(0.8 / 1.5, rel=1e-12)
    v, st = T.interp_loglog(t, e, 4.0)
    assert st == "interpolated" and v == pytest.approx(0.2)


def test_interp_loglog_never_extrapolates():
    t, e = [0.5, 1.0, 2.0], [1.0, 0.5, 0.25]
    assert T.interp_loglog(t, e, 0.4) == (None, "below")
    assert T.interp_loglog(t, e, 2.1) == (None, "above")
    with pytest.raises(ValueError):
        T.interp_loglog([1.0, 2.0], [0.0, 1.0], 1.5)


def test_interp_loglog_uses_the_pair_that_brackets_in_sample_order():
    # Timing noise: the 2-spp render was slower than the 4-spp one. The first consecutive pair in
    # sample order whose times bracket t is used.
    t = [1.0, 3.0, 2.5, 5.0]
    e = [1.0, 0.5, 0.25, 0.125]
    v, st = T.interp_loglog(t, e, 2.0)
    w = math.log(2.0) / math.log(3.0)
    assert st == "interpolated" and v == pytest.approx(math.exp(w * math.log(0.5)))


def test_median_spread():
    assert T.median_spread([3.0, 1.0, 2.0]) == (2.0, 1.0, 3.0)
    with pytest.raises(ValueError):
        T.median_spread([])


def test_canvas_draws_lines_text_and_axes(tmp_path):
    c = T.Canvas(200, 120)
    c.line(10, 10, 50, 10, (255, 0, 0))
    assert tuple(c.px[10, 10]) == (255, 0, 0) and tuple(c.px[10, 50]) == (255, 0, 0)
    assert tuple(c.px[11, 30]) == (255, 255, 255)
    c.text(100, 50, "1", (0, 0, 255))
    # The glyph "1" has its stem in column 2, rows 0-6.
    assert all(tuple(c.px[50 + r, 102]) == (0, 0, 255) for r in range(7))
    ax = T.LogLogAxes(c, (40, 20, 180, 100), (0.1, 10), (0.01, 1))
    assert ax.map_x(0.1) == pytest.approx(40) and ax.map_x(10) == pytest.approx(180)
    assert ax.map_x(1) == pytest.approx(110)
    assert ax.map_y(0.01) == pytest.approx(100) and ax.map_y(1) == pytest.approx(20)
    ax.polyline([0.2, 2.0], [0.5, 0.05], (0, 128, 0), marker=0)
    x, y = int(round(ax.map_x(0.6))), int(round(ax.map_y(0.5 * (0.6 / 0.2) ** -1)))
    assert tuple(c.px[y, x]) == (0, 128, 0)   # a straight line in log-log = a power law
    T.write_png(tmp_path / "p.png", c.px)
    assert _decode_png((tmp_path / "p.png").read_bytes()).shape == (120, 200, 3)


def test_equal_time():
    t, e = [0.5, 1.0, 2.0], [1.0, 0.5, 0.25]
    r = T.equal_time(t, e, 1.0, 0.05)
    assert r["status"] == "interpolated" and r["cycles"] == pytest.approx(0.5) and r["ratio"] == pytest.approx(10)
    r = T.equal_time(t, e, 0.2, 0.5)     # faster than Cycles' 1-spp render
    assert r["status"] == "cycles_cannot" and r["at"] == 0.5 and r["ratio"] == pytest.approx(2.0)
    r = T.equal_time(t, e, 3.0, 0.1)
    assert r["status"] == "beyond_ladder" and r["ratio"] is None


def test_settings_table_covers_every_property():
    # docs/settings.md's generated section must name every property (tests/addon/test_params_sync.py):
    # each one has a measured row in bench/settings_effect.py or a reason for not having one.
    import bpy  # noqa: F401  (restir_addon.properties needs it)
    from bench import settings_effect as S
    missing = S.all_property_paths() - S.covered_paths()
    assert not missing, sorted(missing)
    varied = {p for _, ch, _ in S.still_variations() for p in ch}
    assert not varied & {p for p, _ in S.NOT_VARIED}   # a reason never hides a measured row


def test_every_settings_row_starts_from_the_defaults():
    # bench/measure.py resets every scene.restir property before a row: a row that set a property
    # presets and budgets do not touch (`freeze_random` = True) once stayed on for the rest of the
    # table, the closing "(defaults)" row included.
    import bpy
    import restir_addon
    if not hasattr(bpy.types.Scene, "restir"):
        restir_addon.register()
    from bench import measure
    s = bpy.context.scene.restir
    owners = [s] + [getattr(s, g) for g in ("presampling", "initial", "temporal", "spatial", "shading")]
    changed = 0
    for owner in owners:
        for prop in owner.bl_rna.properties:
            if prop.identifier == "rna_type" or prop.is_readonly or prop.type in ("POINTER", "COLLECTION"):
                continue
            if prop.type == "BOOLEAN":
                setattr(owner, prop.identifier, not prop.default)
            elif prop.type in ("INT", "FLOAT"):
                lo, hi = prop.hard_min, prop.hard_max
                setattr(owner, prop.identifier, hi if prop.default != hi else lo)
            elif prop.type == "ENUM":
                other = [i.identifier for i in prop.enum_items if i.identifier != prop.default]
                if not other:
                    continue
                setattr(owner, prop.identifier, other[0])
            else:
                continue
            changed += 1
    assert changed > 60
    measure.reset_settings(s)
    for owner in owners:
        for prop in owner.bl_rna.properties:
            if prop.identifier == "rna_type" or prop.is_readonly or prop.type not in ("BOOLEAN", "INT", "FLOAT", "ENUM"):
                continue
            got = getattr(owner, prop.identifier)
            want = prop.default
            assert got == pytest.approx(want) if prop.type == "FLOAT" else got == want, prop.identifier


def test_viewport_section_reports_targets_from_the_figures(tmp_path, monkeypatch):
    """bench/report.viewport_section: every figure from the run, a target judged by its number,
    and run.write_section replaces only the generated block of the doc."""
    from bench import report, run as bench_run

    def orbit(ms, scale=1, builds=0):
        return {"median_ms": ms, "p10_ms": ms * 0.9, "p90_ms": ms * 1.2, "fps": 1e3 / ms, "n": 10,
                "scale_median": scale, "scene_builds": builds}

    def edit(ms, scale):
        return {"median_ms": ms, "p10_ms": ms, "p90_ms": ms, "fps": 1e3 / ms, "n": 4, "meshes_reused": 3,
                "frame_ms": ms - 10, "build_ms": 5.0, "sync_ms": 1.0, "tables_ms": 2.0, "scale": scale}

    vpres = {"width": 480, "height": 270, "emitters": 100000, "cores": 2, "load_start": 1.0, "load_end": 1.5,
             "orbit_rebuild": orbit(400.0, builds=10), "orbit_full_res": orbit(125.0), "orbit_scaled": orbit(40.0, 3),
             "edits_full_res": {"light energy": edit(300.0, 1)},
             "edits_scaled": {"light energy": edit(120.0, 3), "light move": edit(60.0, 3)}}
    text = report.viewport_section({"started": "2026-01-01 00:00", "quick": False}, vpres)
    assert "**8.0 fps**, **not met**" in text        # 1000 / 125 ms
    assert "**25.0 fps**, met" in text               # 1000 / 40 ms
    assert "**120 ms**, **not met**" in text         # the worst edit decides
    assert "| 400 [360-480] | 2.5 | 1 | 10 |" in text
    # With the Medium-pass orbit measured beside it, the target line names both.
    vpres["orbit_full_res_scene_settings"] = orbit(250.0)
    both = report.viewport_section({"started": "2026-01-01 00:00", "quick": False}, vpres)
    assert "**8.0 fps**, **not met** (the Fast passes of Navigation; with the scene's Medium passes 4.0 fps)" in both
    assert "Navigation = Scene Settings (Medium passes) | 250 [225-300] | 4.0 |" in both
    doc = tmp_path / "viewport.md"
    doc.write_text("intro\n<!-- BEGIN bench/viewport_bench.py -->\nold\n<!-- END bench/viewport_bench.py -->\ntail\n")
    bench_run.write_section(str(tmp_path), "viewport.md", "bench/viewport_bench.py", text)
    out = doc.read_text()
    assert out.startswith("intro\n") and out.endswith("tail\n") and "old" not in out and text in out


def test_ray_floor_section_reports_the_ratio_from_the_figures():
    from bench import report
    scenes = [{"title": "A", "ray_floor": {"frame_ms": 40.0, "floor_ms": 10.0, "rays": 320, "packet_rays": 160,
                                           "pixels": 100, "calls": 50, "threads": 2}},
              {"title": "B"}]
    text = "\n".join(report.ray_floor_section(scenes))
    assert "| A | 100 | 40.0 | 10.0 | 4.00 | 3.20 | 50 % |" in text
    assert "| B | not measured in this run |" in text
