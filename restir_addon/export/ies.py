# IES (IESNA LM-63) photometric profiles for the IES Texture node of a light's node tree, read and
# laid out as Cycles reads them (intern/cycles/util/ies.cpp), so that the core's lookup
# (scene/ies.h) gives Cycles' values. docs/scene-support.md, "IES profiles".
"""The profile is a table of candela values over vertical angles (0 = nadir, straight down the
light's -Z) and horizontal angles (around Z). Cycles turns every file into one layout: vertical
angles from 0 or 90 degrees up, horizontal angles covering 0-360 degrees with the 360-degree column
equal to the first, values in watts per steradian times 4 pi (candela x 4 pi / 177.83 lm/W, the
luminous efficacy of D65), times the file's candela multiplier, ballast and ballast-lamp factors.
Photometric types A and B are laid out as Cycles lays them out, but not accepted: their
horizontal angles do not go round the circle, which the lookup assumes (a warning says so).
"""

import math

# 4 pi / 177.83: candela (lm/sr) to W per steradian, scaled by 4 pi as Cycles' light strengths are.
CANDELA_TO_WATT = 0.0706650768394


class IESError(ValueError):
    pass


def _close(a, b):
    return abs(a - b) < 1e-4


class _Tokens:
    def __init__(self, text):
        self.items = text.replace(",", " ").split()
        self.i = 0

    def number(self, kind=float):
        if self.i >= len(self.items):
            raise IESError("the file ends early")
        s = self.items[self.i]
        self.i += 1
        try:
            return kind(float(s)) if kind is int else float(s)
        except ValueError:
            raise IESError(f"'{s}' is not a number") from None


def parse(text):
    """LM-63 text -> (h_angles_rad, v_angles_rad, rows) with rows[h][v] in Cycles' units."""
    if not text:
        raise IESError("empty profile")
    text = text.replace("\r\n", "\n").replace("\r", "\n")
    at = text.find("\nTILT=")
    if at < 0:
        raise IESError("no TILT= line")
    rest = text[at + 1:]
    line_end = rest.find("\n")
    tilt_line, body = (rest, "") if line_end < 0 else (rest[:line_end], rest[line_end + 1:])
    tok = _Tokens(body)
    if tilt_line.startswith("TILT=INCLUDE"):
        tok.number()  # lamp-to-luminaire geometry
        n_tilt = tok.number(int)
        for _ in range(2 * max(n_tilt, 0)):
            tok.number()
    tok.number(int)  # number of lamps
    tok.number()  # lumens per lamp
    factor = tok.number()  # candela multiplier
    n_v = tok.number(int)
    n_h = tok.number(int)
    ptype = tok.number(int)  # 1 = C, 2 = B, 3 = A
    if ptype not in (1, 2, 3):
        raise IESError(f"photometric type {ptype} (only A, B and C exist)")
    if n_v < 1 or n_h < 1 or n_v * n_h > 1 << 20:
        raise IESError(f"{n_v} x {n_h} angles")
    tok.number(int)  # units
    for _ in range(3):  # width, length, height
        tok.number()
    factor *= tok.number()  # ballast factor
    factor *= tok.number()  # ballast-lamp photometric factor
    tok.number()  # input watts
    factor *= CANDELA_TO_WATT
    v = [tok.number() for _ in range(n_v)]
    h = [tok.number() for _ in range(n_h)]
    rows = [[factor * tok.number() for _ in range(n_v)] for _ in range(n_h)]
    if not all(math.isfinite(x) for x in v + h) or not all(math.isfinite(x) for r in rows for x in r):
        raise IESError("non-finite angle or value")
    h, v, rows = _layout(ptype, h, v, rows)
    if not (_close(h[0], 0.0) and _close(h[-1], 360.0)):
        # Cycles' lookup wraps around the circle; types A and B (and odd C files) lay out less.
        raise IESError("its horizontal angles do not cover 0-360 degrees (photometric types A "
                       "and B are not supported)")
    if len(h) < 2 or len(v) < 2:
        raise IESError("too few angles to interpolate")
    if any(b <= a for a, b in zip(h, h[1:])) or any(b <= a for a, b in zip(v, v[1:])):
        raise IESError("angles are not increasing")
    deg = math.pi / 180.0
    return [a * deg for a in h], [a * deg for a in v], rows


def _mirror_rows(rows):
    """Each row r (over v) -> r reversed (without its first entry) followed by r."""
    return [list(reversed(r[1:])) + list(r) for r in rows]


def _layout(ptype, h, v, rows):
    if ptype == 2:
        # Type B's polar axis is horizontal: swap the axes and treat it as A/C (Cycles does not
        # rotate it either; the user rotates the light).
        rows = [[rows[j][i] for j in range(len(h))] for i in range(len(v))]
        h, v = v, h
        if _close(h[0], 0.0):  # 0..90 -> -90..90, shifted to 0..180
            n = len(h)
            h = [90.0 - h[i] for i in range(n - 1, 0, -1)] + [90.0 + a for a in h]
            rows = [rows[i] for i in range(n - 1, 0, -1)] + rows
        else:
            h = [a + 90.0 for a in h]
        if _close(v[0], 0.0):
            n = len(v)
            v = [90.0 - v[i] for i in range(n - 1, 0, -1)] + [90.0 + a for a in v]
            rows = _mirror_rows(rows)
        else:
            v = [a + 90.0 for a in v]
        return h, v, rows
    if ptype == 3:
        v = [a + 90.0 for a in v]
        new_h = [180.0 - h[i] for i in range(len(h) - 1, -1, -1)]
        new_rows = [rows[i] for i in range(len(h) - 1, -1, -1)]
        if _close(h[0], 0.0):  # -90..90 in type C's 270..90: the mirrored half comes after
            new_h += [180.0 + h[i] for i in range(1, len(h))]
            new_rows += [rows[i] for i in range(1, len(h))]
        return new_h, v, new_rows
    # Type C.
    h = list(h)
    rows = [list(r) for r in rows]
    if _close(h[0], 90.0):  # stored over 90..270
        h = [a - 90.0 for a in h]
    if len(h) == 1:  # rotationally symmetric
        h = [0.0, 360.0]
        rows = [rows[0], rows[0]]
    if _close(h[-1], 90.0):  # one quadrant: mirror to two (and to four below)
        n = len(h)
        h += [180.0 - h[i] for i in range(n - 2, -1, -1)]
        rows += [rows[i] for i in range(n - 2, -1, -1)]
    if _close(h[-1], 180.0):  # half: mirror to the full circle
        n = len(h)
        h += [360.0 - h[i] for i in range(n - 2, -1, -1)]
        rows += [rows[i] for i in range(n - 2, -1, -1)]
    if _close(h[0], 0.0) and not _close(h[-1], 360.0) and len(h) >= 2:
        # The 360-degree column left out (it equals the first): add it when the spacing says so.
        gap = 360.0 - h[-1]
        if _close(h[-1] - h[-2], gap) or _close(h[1] - h[0], gap):
            h.append(360.0)
            rows.append(rows[0])
    return h, v, rows


def _cubic(a, b, c, d, x):
    """Catmull-Rom through b (x = 0) and c (x = 1), as Cycles' cubic_interp."""
    return 0.5 * (((d + 3.0 * (b - c) - a) * x + (2.0 * a - 5.0 * b + 4.0 * c - d)) * x + (c - a)) * x + b


def lookup(profile, direction):
    """The profile's value towards `direction` (light space, any length), as the core computes it:
    a Python twin of scene/ies.cpp for the export's constant cases (area lights) and the tests."""
    h_ang, v_ang, rows = profile
    x, y, z = direction
    n = math.sqrt(x * x + y * y + z * z)
    if not n > 0.0:
        return 0.0
    v = math.acos(max(-1.0, min(1.0, -z / n)))
    h = math.atan2(x / n, y / n) + math.pi
    if v >= v_ang[-1] or v < v_ang[0] or h < h_ang[0] or h > h_ang[-1]:
        return 0.0
    hi = 0
    while hi + 2 < len(h_ang) and h_ang[hi + 1] < h:
        hi += 1
    vi = 0
    while vi + 2 < len(v_ang) and v_ang[vi + 1] < v:
        vi += 1
    hf = (h - h_ang[hi]) / (h_ang[hi + 1] - h_ang[hi])
    vf = (v - v_ang[vi]) / (v_ang[vi + 1] - v_ang[vi])
    nv, nh = len(v_ang), len(h_ang)

    def column(k):
        r = rows[k]
        return _cubic(r[1 if vi == 0 else vi - 1], r[vi], r[vi + 1], r[min(vi + 2, nv - 1)], vf)

    a = column(0 if hi == 0 else hi - 1)  # the end columns repeat (scene/ies.h)
    b = column(hi)
    c = column(hi + 1)
    d = column(min(hi + 2, nh - 1))
    return max(_cubic(a, b, c, d, hf), 0.0)
