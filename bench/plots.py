"""Error-against-time plots of one benchmark scene (PNG, bench/tools.py rasteriser)."""

import numpy as np

from bench import tools as T

COLORS = {"CYCLES": (20, 20, 20), "FAST": (220, 120, 0), "MEDIUM": (30, 110, 210), "HIGH": (200, 30, 60)}
LABELS = {"CYCLES": "CYCLES (1, 2, 4 ... SPP)", "FAST": "FAST", "MEDIUM": "MEDIUM (DEFAULT)", "HIGH": "HIGH"}


def _series(res, key):
    """{name: (times, errors)} for Cycles and every preset's curve (frames 1..32 and the F12)."""
    out = {"CYCLES": ([c["wall"] for c in res["cycles"]], [c[key] for c in res["cycles"]])}
    for p, d in res["presets"].items():
        f12 = d["f12"]
        pts = [(c["frames"], c["wall"], c[key]) for c in d["curve"]]
        pts.append((f12[0]["frames"] or 16, float(np.median([r["wall"] for r in f12])),
                    float(np.median([r[key] for r in f12]))))
        pts.sort()
        out[p] = ([x[1] for x in pts], [x[2] for x in pts])
    return out


def scene_plot(res, path):
    c = T.Canvas(900, 360)
    panels = (("relmse_surf", "SURFACES (NO EMITTER VISIBLE)", res["reference"]["floor_surf"]),
              ("relmse_all", "ALL PIXELS", res["reference"]["floor_all"]))
    for i, (key, title, floor) in enumerate(panels):
        ser = _series(res, key)
        ts = [t for s in ser.values() for t in s[0]]
        es = [e for s in ser.values() for e in s[1] if e > 0] + [floor] if floor > 0 else []
        es = es or [1e-3, 1.0]
        x0 = 70 + i * 450
        ax = T.LogLogAxes(c, (x0, 40, x0 + 360, 280), (min(ts) * 0.9, max(ts) * 1.1), (min(es) * 0.8, max(es) * 1.25),
                          title=f"{res['title'].upper()[:34]}: {title}", xlabel="WALL TIME OF THE RENDER (S)",
                          ylabel="RELMSE")
        if floor > 0:
            y = ax.map_y(floor)
            c.line(ax.x0, y, ax.x1, y, (150, 150, 150), 1.0, dash=4)
        for name, (t, e) in ser.items():
            ax.polyline(t, e, COLORS[name], width=2.0, marker=2.5, dash=0 if name != "CYCLES" else 0)
        for p, d in res["presets"].items():
            f12 = d["f12"]
            w = [r["wall"] for r in f12]
            v = [r[key] for r in f12]
            ax.errorbar(float(np.median(w)), float(np.median(v)), min(w), max(w), min(v), max(v), COLORS[p])
    x = 70
    for name in ("CYCLES", "FAST", "MEDIUM", "HIGH"):
        c.rect(x, 322, x + 14, 330, COLORS[name])
        c.text(x + 20, 323, LABELS[name], (30, 30, 30))
        x += 40 + T.Canvas.text_width(LABELS[name])
    c.line(x, 326, x + 20, 326, (150, 150, 150), 1.0, dash=4)
    c.text(x + 26, 323, "REFERENCE NOISE FLOOR", (30, 30, 30))
    c.text(70, 340, "DOT WITH BARS: F12 WITH THE SHIPPED FRAMES, MEDIAN AND MIN-MAX OF 3 REPEATS", (90, 90, 90))
    T.write_png(path, c.px)
