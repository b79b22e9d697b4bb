"""A tiny log-log line plot rasteriser (numpy + zlib only; matplotlib is not installed).

Used by make_convergence_plot.py for docs/convergence.png. 5x7 bitmap font (upper case, digits,
a little punctuation), anti-aliasing by 3x supersampling of the line layer.
"""

from __future__ import annotations

import math

import numpy as np

import rt_stats

_FONT = {
    "A": "01110 10001 10001 11111 10001 10001 10001", "B": "11110 10001 10001 11110 10001 10001 11110",
    "C": "01110 10001 10000 10000 10000 10001 01110", "D": "11110 10001 10001 10001 10001 10001 11110",
    "E": "11111 10000 10000 11110 10000 10000 11111", "F": "11111 10000 10000 11110 10000 10000 10000",
    "G": "01110 10001 10000 10111 10001 10001 01111", "H": "10001 10001 10001 11111 10001 10001 10001",
    "I": "01110 00100 00100 00100 00100 00100 01110", "J": "00111 00010 00010 00010 00010 10010 01100",
    "K": "10001 10010 10100 11000 10100 10010 10001", "L": "10000 10000 10000 10000 10000 10000 11111",
    "M": "10001 11011 10101 10101 10001 10001 10001", "N": "10001 10001 11001 10101 10011 10001 10001",
    "O": "01110 10001 10001 10001 10001 10001 01110", "P": "11110 10001 10001 11110 10000 10000 10000",
    "Q": "01110 10001 10001 10001 10101 10010 01101", "R": "11110 10001 10001 11110 10100 10010 10001",
    "S": "01111 10000 10000 01110 00001 00001 11110", "T": "11111 00100 00100 00100 00100 00100 00100",
    "U": "10001 10001 10001 10001 10001 10001 01110", "V": "10001 10001 10001 10001 10001 01010 00100",
    "W": "10001 10001 10001 10101 10101 10101 01010", "X": "10001 10001 01010 00100 01010 10001 10001",
    "Y": "10001 10001 01010 00100 00100 00100 00100", "Z": "11111 00001 00010 00100 01000 10000 11111",
    "0": "01110 10001 10011 10101 11001 10001 01110", "1": "00100 01100 00100 00100 00100 00100 01110",
    "2": "01110 10001 00001 00010 00100 01000 11111", "3": "11111 00010 00100 00010 00001 10001 01110",
    "4": "00010 00110 01010 10010 11111 00010 00010", "5": "11111 10000 11110 00001 00001 10001 01110",
    "6": "00110 01000 10000 11110 10001 10001 01110", "7": "11111 00001 00010 00100 01000 01000 01000",
    "8": "01110 10001 10001 01110 10001 10001 01110", "9": "01110 10001 10001 01111 00001 00010 01100",
    ".": "00000 00000 00000 00000 00000 01100 01100", ",": "00000 00000 00000 00000 01100 00100 01000",
    "-": "00000 00000 00000 11111 00000 00000 00000", "+": "00000 00100 00100 11111 00100 00100 00000",
    "(": "00010 00100 01000 01000 01000 00100 00010", ")": "01000 00100 00010 00010 00010 00100 01000",
    "=": "00000 00000 11111 00000 11111 00000 00000", "/": "00001 00010 00010 00100 01000 01000 10000",
    ":": "00000 01100 01100 00000 01100 01100 00000", "^": "00100 01010 10001 00000 00000 00000 00000",
    " ": "00000 00000 00000 00000 00000 00000 00000", "_": "00000 00000 00000 00000 00000 00000 11111",
}


class Canvas:
    def __init__(self, width, height, bg=(255, 255, 255)):
        self.w, self.h = width, height
        self.img = np.empty((height, width, 3), dtype=np.float64)
        self.img[:] = bg

    def rect(self, x0, y0, x1, y1, color):
        x0, x1 = sorted((int(x0), int(x1)))
        y0, y1 = sorted((int(y0), int(y1)))
        self.img[max(0, y0):min(self.h, y1 + 1), max(0, x0):min(self.w, x1 + 1)] = color

    def text(self, x, y, s, color=(0, 0, 0), scale=2):
        cx = int(x)
        for ch in s.upper():
            rows = _FONT.get(ch, _FONT[" "]).split()
            for r, row in enumerate(rows):
                for c, bit in enumerate(row):
                    if bit == "1":
                        self.rect(cx + c * scale, y + r * scale, cx + c * scale + scale - 1, y + r * scale + scale - 1, color)
            cx += 6 * scale
        return cx

    @staticmethod
    def text_width(s, scale=2):
        return len(s) * 6 * scale

    def polyline(self, pts, color, thickness=2.5, dash=None):
        """Anti-aliased thick polyline: distance field on the bounding box, 3x supersampled."""
        pts = np.asarray(pts, dtype=np.float64)
        if len(pts) < 2:
            return
        ss = 3
        x0, y0 = np.floor(pts.min(axis=0) - thickness - 1).astype(int)
        x1, y1 = np.ceil(pts.max(axis=0) + thickness + 1).astype(int)
        x0, y0 = max(x0, 0), max(y0, 0)
        x1, y1 = min(x1, self.w - 1), min(y1, self.h - 1)
        gx = (np.arange((x1 - x0 + 1) * ss) + 0.5) / ss + x0
        gy = (np.arange((y1 - y0 + 1) * ss) + 0.5) / ss + y0
        X, Y = np.meshgrid(gx, gy)
        d = np.full(X.shape, np.inf)
        along = np.zeros(X.shape)
        run = 0.0
        for (ax, ay), (bx, by) in zip(pts[:-1], pts[1:]):
            vx, vy = bx - ax, by - ay
            ll = vx * vx + vy * vy
            t = np.clip(((X - ax) * vx + (Y - ay) * vy) / ll if ll > 0 else 0.0, 0.0, 1.0)
            dd = np.hypot(X - (ax + t * vx), Y - (ay + t * vy))
            closer = dd < d
            d = np.where(closer, dd, d)
            along = np.where(closer, run + t * math.sqrt(ll), along)
            run += math.sqrt(ll)
        cov = (d <= thickness / 2.0).astype(np.float64)
        if dash is not None:
            on, off = dash
            cov *= (np.mod(along, on + off) < on)
        cov = cov.reshape(y1 - y0 + 1, ss, x1 - x0 + 1, ss).mean(axis=(1, 3))[..., None]
        region = self.img[y0:y1 + 1, x0:x1 + 1]
        region[:] = region * (1.0 - cov) + np.asarray(color, dtype=np.float64) * cov

    def save(self, path):
        rt_stats.write_png(path, np.clip(self.img + 0.5, 0, 255).astype(np.uint8))


def loglog_plot(path, series, *, title, xlabel, ylabel, xticks, ylim, size=(960, 600), notes=()):
    """series: list of (label, xs, ys, color, dash or None)."""
    W, H = size
    cv = Canvas(W, H)
    left, right, top, bottom = 90, 30, 70, 70 + 22 * len(notes)
    pw, ph = W - left - right, H - top - bottom
    lx0, lx1 = math.log2(xticks[0]), math.log2(xticks[-1])
    ly0, ly1 = math.log10(ylim[0]), math.log10(ylim[1])

    def px(x):
        return left + (math.log2(x) - lx0) / (lx1 - lx0) * pw

    def py(y):
        y = min(max(y, ylim[0]), ylim[1])
        return top + (ly1 - math.log10(y)) / (ly1 - ly0) * ph

    # Grid and ticks.
    for e in range(int(math.floor(ly0)), int(math.ceil(ly1)) + 1):
        for m in range(1, 10):
            v = m * 10.0 ** e
            if not (ylim[0] <= v <= ylim[1]):
                continue
            y = py(v)
            cv.rect(left, y, left + pw, y, (232, 232, 232) if m > 1 else (200, 200, 200))
            if m == 1:
                lab = f"1E{e}" if e not in (0, 1) else ("1" if e == 0 else "10")
                cv.text(left - 10 - cv.text_width(lab), int(y) - 7, lab)
    for x in xticks:
        X = px(x)
        cv.rect(X, top, X, top + ph, (215, 215, 215))
        lab = str(x)
        cv.text(int(X) - cv.text_width(lab) // 2, top + ph + 8, lab)
    cv.rect(left, top, left + pw, top, (0, 0, 0))
    cv.rect(left, top + ph, left + pw, top + ph, (0, 0, 0))
    cv.rect(left, top, left, top + ph, (0, 0, 0))
    cv.rect(left + pw, top, left + pw, top + ph, (0, 0, 0))
    cv.text((W - cv.text_width(title)) // 2, 18, title)
    cv.text(left + (pw - cv.text_width(xlabel)) // 2, top + ph + 32, xlabel)
    cv.text(10, top - 28, ylabel)
    # Series.
    for label, xs, ys, color, dash in series:
        cv.polyline([(px(x), py(y)) for x, y in zip(xs, ys)], color, thickness=3.0, dash=dash)
    # Legend (bottom left inside the plot).
    lw = max(cv.text_width(s[0]) for s in series) + 60
    lx, ly = left + 10, top + ph - (22 * len(series) + 8) - 10
    cv.rect(lx, ly, lx + lw, ly + 22 * len(series) + 8, (250, 250, 250))
    for i, (label, _, _, color, dash) in enumerate(series):
        yy = ly + 14 + 22 * i
        cv.polyline([(lx + 8, yy), (lx + 44, yy)], color, thickness=3.0, dash=dash)
        cv.text(lx + 52, yy - 7, label)
    for i, n in enumerate(notes):
        cv.text(left, top + ph + 56 + 22 * i, n, color=(60, 60, 60))
    cv.save(path)
