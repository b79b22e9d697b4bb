# The gallery's arithmetic and page writer (bench/gallery_page.py), without bpy.
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from bench import gallery_page as G  # noqa: E402


def test_srgb_encode_matches_the_standard_curve():
    x = np.array([0.0, 0.0031308, 0.0031309, 0.18, 0.5, 1.0, 2.0, -1.0])
    y = G.srgb_encode(x)
    assert y[0] == 0.0 and y[-1] == 0.0          # negative clipped to black
    assert y[1] == pytest.approx(12.92 * 0.0031308)
    assert y[2] == pytest.approx(1.055 * 0.0031309 ** (1 / 2.4) - 0.055)
    assert y[3] == pytest.approx(0.4614, abs=1e-4)  # 18 % grey
    assert y[4] == pytest.approx(0.7354, abs=1e-4)
    assert y[5] == pytest.approx(1.0) and y[6] == pytest.approx(1.0)  # clipped at white
    assert np.all(np.diff(G.srgb_encode(np.linspace(0, 1, 1001))) > 0)


def test_to_display_flips_rows_scales_and_survives_bad_values():
    img = np.zeros((2, 3, 4), np.float32)     # row 0 = bottom, as read_exr returns it
    img[0, 0, :3] = 0.5                         # bottom-left
    img[1, 2, :3] = (np.nan, np.inf, -np.inf)   # top-right: non-finite
    out = G.to_display(img, 2.0)
    assert out.shape == (2, 3, 3) and out.dtype == np.uint8
    assert tuple(out[1, 0]) == (255, 255, 255)  # bottom row is last in a PNG; 0.5 x 2 = white
    assert tuple(out[0, 2]) == (0, 255, 0)      # NaN -> 0, +Inf -> white, -Inf -> 0
    assert tuple(G.to_display(img, 0.36)[1, 0]) == (int(G.srgb_encode(0.18) * 255 + 0.5),) * 3


def test_exposure_scale_puts_the_surface_mean_at_the_key():
    ref = np.full((4, 4, 3), 2.0)
    ref[0, 0] = 1000.0                         # a lamp, outside the mask
    mask = np.ones((4, 4), bool)
    mask[0, 0] = False
    s = G.exposure_scale(ref, mask)
    assert np.mean(ref[mask] * s) == pytest.approx(G.DISPLAY_KEY)
    assert G.exposure_scale(ref, None) == pytest.approx(G.DISPLAY_KEY / np.mean(ref))
    assert G.exposure_scale(np.zeros((2, 2, 3)), None) == 1.0   # black: left alone, no division by 0


def test_equal_time_spp_interpolates_between_the_bracketing_renders():
    ladder = [(1, 0.5), (2, 0.7), (4, 1.1), (8, 1.9)]
    # 1.5 s lies between 4 spp (1.1 s) and 8 spp (1.9 s): 0.4 / 0.8 of the way -> 4 + 2 = 6 spp.
    assert G.equal_time_spp(ladder, 1.5) == (6, "interpolated")
    assert G.equal_time_spp(ladder, 1.1) == (4, "interpolated")
    assert G.equal_time_spp(ladder, 1.89) == (7, "interpolated")   # rounded down: never longer
    assert G.equal_time_spp(ladder, 0.3) == (1, "slower")          # even 1 spp takes longer
    assert G.equal_time_spp(ladder, 5.0) == (8, "above")           # ladder capped before that time
    assert G.equal_time_spp([(1, 0.5)], 0.5) == (1, "interpolated")
    with pytest.raises(ValueError):
        G.equal_time_spp([], 1.0)
    with pytest.raises(ValueError):
        G.equal_time_spp([(0, 1.0)], 1.0)


def _row(name, restir_err, cycles_err, status="interpolated", denoised=None):
    row = {"name": name, "title": name.title(), "what": f"what {name}", "resolution": "8x4 pixels",
           "counts": "2 triangles, 1 emitters",
           "images": {"restir": f"gallery/{name}_restir.png", "cycles": f"gallery/{name}_cycles.png",
                      "reference": f"gallery/{name}_reference.png"},
           "restir": {"wall": 1.25, "relmse_surf": restir_err, "mean_surf": 0.98},
           "cycles": {"spp": 6, "wall": 1.2, "status": status, "relmse_surf": cycles_err, "mean_surf": 1.0},
           "reference": {"spp": 512, "seconds": 40.0, "floor_surf": 0.004}, "denoised": denoised}
    if denoised:
        row["images"]["denoised"] = f"gallery/{name}_denoised.png"
    return row


def test_page_has_every_picture_time_and_verdict():
    meta = {"date": "2026-12-17 22:40", "minutes": 12.0, "host": "vm", "cores": 2, "load_start": 1.0,
            "load_end": 3.0, "ref_spp": 512, "repeats": 3, "frames": 16, "warmup": 4,
            "command": "bench/gallery.py"}
    rows = [_row("win", 0.1, 0.4), _row("lose", 0.4, 0.1, status="slower",
                                         denoised={"wall": 1.5, "relmse_surf": 0.02, "mean_surf": 0.99})]
    text = G.page(meta, rows)
    for r in rows:
        for path in r["images"].values():
            assert f"]({path})" in text
    assert "RESTIR Medium, 1.25 s" in text
    assert "Cycles 6 spp, 1.20 s" in text                      # the interpolated render
    assert "Cycles cannot render one sample per pixel" in text  # the "slower" caption
    assert "**4.00x** RESTIR's (RESTIR has the lower error)" in text
    assert "**0.25x** RESTIR's (Cycles has the lower error)" in text
    assert "denoised" in text and "1.50 s" in text
    assert "RESTIR's surfaces are" not in text                  # 0.98: within the 3 % note
    rows[0]["restir"]["mean_surf"] = 0.79
    assert "RESTIR's surfaces are **21 % too dark** here (mean 0.790)" in G.page(meta, rows)
    assert "16 passes after 4 warm-up passes" in text and "512 spp" in text
