"""Benchmark arithmetic and plotting without dependencies beyond numpy and zlib.

- error metrics (relMSE over a mask, mean ratio, the noise floor of a two-half reference);
- log-log interpolation of an error-against-time curve between renders actually made (never
  extrapolated: outside the measured range the answer says so);
- median and spread of repeats;
- a PNG writer (zlib) and a tiny rasteriser for log-log line plots with a 5x7 bitmap font
  (matplotlib is not a project dependency).

Pure numpy: tests/bench/test_bench_tools.py tests every piece without bpy.
"""

import math
import struct
import zlib

import numpy as np

# relMSE epsilon, applied after scaling both images so that the reference's mean over surfaces
# is 1: the metric does not change when a scene is brighter or darker overall.
REL_EPS = 1e-2
# ... and after clipping both at 32x that mean (five stops above it, white on any display): a
# visible lamp of 1e5 times the surface mean would otherwise decide the all-pixel error alone
# through the few pixels where a finite reference caught it less often than the image did.
REL_CLIP = 32.0
# The all-pixel relMSE is also given with the largest 0.1 % of per-pixel errors left out, as path
# guiding papers report it (e.g. Figueiredo et al., EGSR 2025): a lamp far smaller than a pixel
# and 1e5 times brighter than the surfaces is a lottery for any finite render, hit by one sample
# in a hundred or a thousand. Clipped at REL_CLIP, a hit costs ~1e5 in its pixel whatever the
# sample count, so the plain mean is decided by a few dozen such pixels (the night fair at 240 px:
# the worst 50 of 32,400 pixels carry 95 % of it, and two Cycles 64-spp renders with other seeds
# scored 0.78 and 13.0) and rewards taking fewer samples there.
TRIM_FRACTION = 1e-3


# ---- metrics --------------------------------------------------------------------------------

def surface_scale(ref, mask):
    """1 / (mean of the reference's RGB over the masked pixels): the normalisation of relmse."""
    m = float(np.mean(ref[..., :3][mask])) if mask is not None and mask.any() else float(np.mean(ref[..., :3]))
    if not math.isfinite(m) or m <= 0.0:
        raise ValueError("reference has no positive mean on the masked pixels")
    return 1.0 / m


def relmse_map(img, ref, scale):
    """Per-pixel relMSE (mean over RGB) of img against ref, both multiplied by scale."""
    x = np.minimum(np.asarray(img, np.float64)[..., :3] * scale, REL_CLIP)
    r = np.minimum(np.asarray(ref, np.float64)[..., :3] * scale, REL_CLIP)
    return np.mean((x - r) ** 2 / (r * r + REL_EPS), axis=-1)


def relmse(img, ref, scale, mask=None):
    """mean over pixels (all, or where mask is True) of relmse_map."""
    e = relmse_map(img, ref, scale)
    return float(np.mean(e[mask]) if mask is not None else np.mean(e))


def relmse_trimmed(img, ref, scale, fraction=TRIM_FRACTION):
    """relmse over all pixels without the round(fraction * pixels) largest per-pixel errors (each
    image its own): robust to the few pixels where a sub-pixel lamp was or was not hit."""
    e = np.sort(relmse_map(img, ref, scale).ravel())
    keep = e.size - int(round(fraction * e.size))
    return float(np.mean(e[:max(keep, 1)]))


def mean_ratio(img, ref, mask=None):
    """mean(img) / mean(ref) over RGB of the masked pixels: 1 = unbiased brightness."""
    a = np.asarray(img, np.float64)[..., :3]
    b = np.asarray(ref, np.float64)[..., :3]
    if mask is not None:
        a, b = a[mask], b[mask]
    return float(np.mean(a) / max(np.mean(b), 1e-30))


def reference_noise_floor(half_a, half_b, scale, mask=None):
    """Expected relMSE that the noise of ref = (a + b) / 2 itself adds to every error measured
    against it: per pixel Var(ref) = E[(a - b)^2] / 4 for two independent halves. First order in
    the reference's relative noise (it underestimates once that noise is 10 % or more)."""
    a = np.minimum(np.asarray(half_a, np.float64)[..., :3] * scale, REL_CLIP)
    b = np.minimum(np.asarray(half_b, np.float64)[..., :3] * scale, REL_CLIP)
    r = 0.5 * (a + b)
    e = np.mean(0.25 * (a - b) ** 2 / (r * r + REL_EPS), axis=-1)
    return float(np.mean(e[mask]) if mask is not None else np.mean(e))


def emitter_free_mask(emission, combined, rel=1e-3, dilate=1):
    """Pixels that show no emitter: the emission (+ environment) pass of a converged render is
    below `rel` of the pixel's value, also in the `dilate` neighbouring pixels (an emitter much
    smaller than a pixel can be missed by every sample of a finite render, and the pixel filter
    reaches into the neighbours), and the pixel is not black (nothing to compare there)."""
    em = np.asarray(emission, np.float64)[..., :3].sum(-1)
    c = np.asarray(combined, np.float64)[..., :3].sum(-1)
    seen = em > rel * c
    grown = seen.copy()
    for _ in range(int(dilate)):
        g = grown.copy()
        g[1:, :] |= grown[:-1, :]
        g[:-1, :] |= grown[1:, :]
        g[:, 1:] |= grown[:, :-1]
        g[:, :-1] |= grown[:, 1:]
        grown = g
    return ~grown & (c > 0)


# ---- curves ---------------------------------------------------------------------------------

def interp_loglog(times, errors, t):
    """Error at time t from measured (time, error) points given in sample-count order.

    Returns (error, status): status "interpolated" (log-log between the first pair of consecutive
    points whose times bracket t), "below" (t is shorter than every measured time: the renderer
    cannot produce an image in that time; error is None) or "above" (t is longer than every
    measured time; never extrapolated, error is None)."""
    ts = [float(x) for x in times]
    es = [float(x) for x in errors]
    if len(ts) != len(es) or not ts:
        raise ValueError("need matching, non-empty times and errors")
    if any(x <= 0 for x in ts) or any(x <= 0 for x in es):
        raise ValueError("times and errors must be positive for log-log interpolation")
    t = float(t)
    if t < min(ts):
        return None, "below"
    if t > max(ts):
        return None, "above"
    for i, ti in enumerate(ts):
        if ti == t:
            return es[i], "interpolated"
    for (ta, ea), (tb, eb) in zip(zip(ts, es), zip(ts[1:], es[1:])):
        if min(ta, tb) <= t <= max(ta, tb) and ta != tb:
            w = (math.log(t) - math.log(ta)) / (math.log(tb) - math.log(ta))
            return math.exp(math.log(ea) + w * (math.log(eb) - math.log(ea))), "interpolated"
    # t is inside [min, max] but no consecutive pair brackets it (times out of order twice).
    return None, "above"


def median_spread(values):
    """(median, min, max) of repeats."""
    v = np.asarray([float(x) for x in values], np.float64)
    if v.size == 0:
        raise ValueError("no values")
    return float(np.median(v)), float(v.min()), float(v.max())


# ---- PNG ------------------------------------------------------------------------------------

def _chunk(kind, data):
    body = kind + data
    return struct.pack(">I", len(data)) + body + struct.pack(">I", zlib.crc32(body) & 0xFFFFFFFF)


def png_bytes(rgb):
    """8-bit RGB PNG of an (H, W, 3) uint8 array (row 0 = top)."""
    a = np.ascontiguousarray(rgb, np.uint8)
    if a.ndim != 3 or a.shape[2] != 3:
        raise ValueError("expected an (H, W, 3) array")
    h, w = a.shape[:2]
    raw = np.concatenate([np.zeros((h, 1), np.uint8), a.reshape(h, w * 3)], axis=1).tobytes()
    return (b"\x89PNG\r\n\x1a\n" + _chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
            + _chunk(b"IDAT", zlib.compress(raw, 9)) + _chunk(b"IEND", b""))


def write_png(path, rgb):
    with open(path, "wb") as f:
        f.write(png_bytes(rgb))


# ---- 5x7 bitmap font (drawn for this file): 7 rows top to bottom, '#' = ink ---------------------

_GLYPHS = {
    '0': ".###. #...# #..## #.#.# ##..# #...# .###.", '1': "..#.. .##.. ..#.. ..#.. ..#.. ..#.. .###.",
    '2': ".###. #...# ....# ...#. ..#.. .#... #####", '3': "####. ....# ....# .###. ....# ....# ####.",
    '4': "...#. ..##. .#.#. #..#. ##### ...#. ...#.", '5': "##### #.... ####. ....# ....# #...# .###.",
    '6': "..##. .#... #.... ####. #...# #...# .###.", '7': "##### ....# ...#. ..#.. .#... .#... .#...",
    '8': ".###. #...# #...# .###. #...# #...# .###.", '9': ".###. #...# #...# .#### ....# ...#. .##..",
    'A': ".###. #...# #...# ##### #...# #...# #...#", 'B': "####. #...# #...# ####. #...# #...# ####.",
    'C': ".###. #...# #.... #.... #.... #...# .###.", 'D': "####. #...# #...# #...# #...# #...# ####.",
    'E': "##### #.... #.... ####. #.... #.... #####", 'F': "##### #.... #.... ####. #.... #.... #....",
    'G': ".###. #...# #.... #.### #...# #...# .####", 'H': "#...# #...# #...# ##### #...# #...# #...#",
    'I': ".###. ..#.. ..#.. ..#.. ..#.. ..#.. .###.", 'J': "..### ...#. ...#. ...#. ...#. #..#. .##..",
    'K': "#...# #..#. #.#.. ##... #.#.. #..#. #...#", 'L': "#.... #.... #.... #.... #.... #.... #####",
    'M': "#...# ##.## #.#.# #.#.# #...# #...# #...#", 'N': "#...# ##..# #.#.# #..## #...# #...# #...#",
    'O': ".###. #...# #...# #...# #...# #...# .###.", 'P': "####. #...# #...# ####. #.... #.... #....",
    'Q': ".###. #...# #...# #...# #.#.# #..#. .##.#", 'R': "####. #...# #...# ####. #.#.. #..#. #...#",
    'S': ".#### #.... #.... .###. ....# ....# ####.", 'T': "##### ..#.. ..#.. ..#.. ..#.. ..#.. ..#..",
    'U': "#...# #...# #...# #...# #...# #...# .###.", 'V': "#...# #...# #...# #...# #...# .#.#. ..#..",
    'W': "#...# #...# #...# #.#.# #.#.# #.#.# .#.#.", 'X': "#...# #...# .#.#. ..#.. .#.#. #...# #...#",
    'Y': "#...# #...# .#.#. ..#.. ..#.. ..#.. ..#..", 'Z': "##### ....# ...#. ..#.. .#... #.... #####",
    '.': "..... ..... ..... ..... ..... .##.. .##..", '-': "..... ..... ..... .###. ..... ..... .....",
    '+': "..... ..#.. ..#.. ##### ..#.. ..#.. .....", '(': "...#. ..#.. .#... .#... .#... ..#.. ...#.",
    ')': ".#... ..#.. ...#. ...#. ...#. ..#.. .#...", '/': "....# ....# ...#. ..#.. .#... #.... #....",
    ':': "..... .##.. .##.. ..... .##.. .##.. .....", '=': "..... ..... ##### ..... ##### ..... .....",
    '%': "##... ##..# ...#. ..#.. .#... #..## ...##", ',': "..... ..... ..... ..... ..##. ...#. ..#..",
    'x': "..... ..... #...# .#.#. ..#.. .#.#. #...#", ' ': "..... ..... ..... ..... ..... ..... .....",
}


def _glyph(ch):
    g = _GLYPHS.get(ch.upper() if ch.upper() in _GLYPHS and ch != "x" else ch, _GLYPHS[" "])
    return np.array([[c == "#" for c in row] for row in g.split(" ")], bool)


class Canvas:
    """RGB canvas (row 0 = top) with thick lines, discs, rectangles and 5x7 text."""

    def __init__(self, width, height, background=(255, 255, 255)):
        self.w, self.h = int(width), int(height)
        self.px = np.empty((self.h, self.w, 3), np.uint8)
        self.px[:] = background

    def rect(self, x0, y0, x1, y1, color):
        xa, xb = sorted((int(round(x0)), int(round(x1))))
        ya, yb = sorted((int(round(y0)), int(round(y1))))
        xa, ya = max(xa, 0), max(ya, 0)
        xb, yb = min(xb, self.w - 1), min(yb, self.h - 1)
        if xa <= xb and ya <= yb:
            self.px[ya:yb + 1, xa:xb + 1] = color

    def disc(self, x, y, r, color):
        yy, xx = np.mgrid[0:self.h, 0:self.w]
        self.px[(xx - x) ** 2 + (yy - y) ** 2 <= r * r] = color

    def line(self, x0, y0, x1, y1, color, width=1.0, dash=0):
        """Samples the segment every 0.25 px and stamps a square of `width`; dash > 0 draws
        on/off runs of that many pixels."""
        n = int(max(abs(x1 - x0), abs(y1 - y0)) * 4) + 1
        t = np.linspace(0.0, 1.0, n)
        xs, ys = x0 + (x1 - x0) * t, y0 + (y1 - y0) * t
        if dash:
            s = np.hypot(xs - x0, ys - y0)
            keep = (s // dash) % 2 == 0
            xs, ys = xs[keep], ys[keep]
        r = max(0.0, (width - 1.0) / 2.0)
        for ox in np.arange(-r, r + 1e-9, 1.0 if r else 1.0):
            for oy in np.arange(-r, r + 1e-9, 1.0 if r else 1.0):
                xi = np.round(xs + ox).astype(int)
                yi = np.round(ys + oy).astype(int)
                ok = (xi >= 0) & (xi < self.w) & (yi >= 0) & (yi < self.h)
                self.px[yi[ok], xi[ok]] = color

    def text(self, x, y, s, color=(0, 0, 0), scale=1, vertical=False):
        """Draws s with its top-left corner at (x, y); vertical = rotated 90 degrees (reads
        bottom to top, (x, y) is then the bottom-left corner)."""
        for i, ch in enumerate(s):
            g = np.kron(_glyph(ch), np.ones((scale, scale), bool))
            if vertical:
                g = np.rot90(g)
                gx, gy = x, y - (i + 1) * 6 * scale
            else:
                gx, gy = x + i * 6 * scale, y
            hh, ww = g.shape
            ys, xs = np.nonzero(g)
            xs, ys = xs + int(gx), ys + int(gy)
            ok = (xs >= 0) & (xs < self.w) & (ys >= 0) & (ys < self.h)
            self.px[ys[ok], xs[ok]] = color

    @staticmethod
    def text_width(s, scale=1):
        return len(s) * 6 * scale


def _decades(lo, hi):
    return list(range(int(math.floor(math.log10(lo))), int(math.ceil(math.log10(hi))) + 1))


def _tick_label(p):
    v = 10.0 ** p
    return f"{v:g}" if -3 <= p <= 4 else f"1E{p}"


class LogLogAxes:
    """A log-log plot panel mapping data to pixels inside (x0, y0)-(x1, y1) of a Canvas."""

    def __init__(self, canvas, box, xlim, ylim, title="", xlabel="", ylabel=""):
        self.c = canvas
        self.x0, self.y0, self.x1, self.y1 = box
        lx = [math.log10(v) for v in xlim]
        ly = [math.log10(v) for v in ylim]
        # Whole decades, so the ticks sit on the edges.
        self.lx = (math.floor(lx[0]), math.ceil(lx[1]) if math.ceil(lx[1]) > math.floor(lx[0]) else math.floor(lx[0]) + 1)
        self.ly = (math.floor(ly[0]), math.ceil(ly[1]) if math.ceil(ly[1]) > math.floor(ly[0]) else math.floor(ly[0]) + 1)
        grey, dark = (225, 225, 225), (40, 40, 40)
        for p in range(self.lx[0], self.lx[1] + 1):
            for m in range(1, 10):
                v = math.log10(m) + p
                if v > self.lx[1]:
                    break
                x = self.map_x(10 ** v)
                canvas.line(x, self.y0, x, self.y1, grey if m > 1 else (190, 190, 190))
            lab = _tick_label(p)
            x = self.map_x(10 ** p)
            canvas.text(int(x - Canvas.text_width(lab) / 2), self.y1 + 5, lab, dark)
        for p in range(self.ly[0], self.ly[1] + 1):
            for m in range(1, 10):
                v = math.log10(m) + p
                if v > self.ly[1]:
                    break
                y = self.map_y(10 ** v)
                canvas.line(self.x0, y, self.x1, y, grey if m > 1 else (190, 190, 190))
            lab = _tick_label(p)
            y = self.map_y(10 ** p)
            canvas.text(self.x0 - 4 - Canvas.text_width(lab), int(y - 3), lab, dark)
        for a, b, c2, d in ((self.x0, self.y0, self.x1, self.y0), (self.x0, self.y1, self.x1, self.y1),
                            (self.x0, self.y0, self.x0, self.y1), (self.x1, self.y0, self.x1, self.y1)):
            canvas.line(a, b, c2, d, dark)
        if title:
            canvas.text(int((self.x0 + self.x1) / 2 - Canvas.text_width(title) / 2), self.y0 - 12, title, dark)
        if xlabel:
            canvas.text(int((self.x0 + self.x1) / 2 - Canvas.text_width(xlabel) / 2), self.y1 + 16, xlabel, dark)
        if ylabel:
            canvas.text(self.x0 - 44, int((self.y0 + self.y1) / 2 + Canvas.text_width(ylabel) / 2), ylabel, dark,
                        vertical=True)

    def map_x(self, v):
        f = (math.log10(v) - self.lx[0]) / (self.lx[1] - self.lx[0])
        return self.x0 + f * (self.x1 - self.x0)

    def map_y(self, v):
        f = (math.log10(v) - self.ly[0]) / (self.ly[1] - self.ly[0])
        return self.y1 - f * (self.y1 - self.y0)

    def polyline(self, xs, ys, color, width=2.0, marker=2.5, dash=0):
        pts = [(self.map_x(x), self.map_y(y)) for x, y in zip(xs, ys) if x > 0 and y > 0]
        for (a, b), (c2, d) in zip(pts, pts[1:]):
            self.c.line(a, b, c2, d, color, width, dash)
        for a, b in pts:
            if marker:
                self.c.disc(a, b, marker, color)

    def errorbar(self, x, y, xlo, xhi, ylo, yhi, color, r=4.0):
        """A point with its spread as a cross of min-max bars."""
        self.c.line(self.map_x(xlo), self.map_y(y), self.map_x(xhi), self.map_y(y), color, 2.0)
        self.c.line(self.map_x(x), self.map_y(ylo), self.map_x(x), self.map_y(yhi), color, 2.0)
        self.c.disc(self.map_x(x), self.map_y(y), r, color)


def equal_time(cycles_times, cycles_errors, t, e):
    """RESTIR's error e after wall time t against Cycles' measured ladder (sample-count order).

    Returns {"cycles": error, "at": seconds, "status", "ratio" = Cycles error / RESTIR error}:
    status "interpolated" (Cycles' error at exactly t, log-log between two real renders),
    "cycles_cannot" (t is shorter than Cycles' 1-spp render: the comparison is with that render
    at its own, longer time) or "beyond_ladder" (t is longer than every Cycles render: no number)."""
    v, st = interp_loglog(cycles_times, cycles_errors, t)
    if st == "interpolated":
        return {"cycles": v, "at": float(t), "status": st, "ratio": v / e if e > 0 else float("inf")}
    if st == "below":
        return {"cycles": float(cycles_errors[0]), "at": float(cycles_times[0]), "status": "cycles_cannot",
                "ratio": float(cycles_errors[0]) / e if e > 0 else float("inf")}
    return {"cycles": None, "at": None, "status": "beyond_ladder", "ratio": None}
