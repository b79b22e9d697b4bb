# Small helpers shared by every layer: warning collection, matrices, keys, colours (no bpy state).
import contextlib
import gc
import hashlib
import math
import struct
import threading

import numpy as np

# Native keys are int64; stay non-negative so they print and compare predictably.
KEY_MASK = (1 << 63) - 1

# Rec. 709 luminance weights (Blender's default working space is Linear Rec.709).
LUMA_REC709 = (0.2126, 0.7152, 0.0722)


class Warnings:
    """Collects user-facing warnings, each reported once (deduplicated by key)."""

    def __init__(self):
        self._messages = []
        self._keys = set()

    def add(self, message, key=None):
        key = message if key is None else key
        if key in self._keys:
            return False
        self._keys.add(key)
        self._messages.append(message)
        return True

    def extend(self, messages):
        for m in messages:
            self.add(str(m))

    @property
    def messages(self):
        return list(self._messages)

    def __len__(self):
        return len(self._messages)

    def __bool__(self):
        return bool(self._messages)

    def __iter__(self):
        return iter(list(self._messages))


def run_cancellable(work, should_cancel, cancel, name="restir-worker", interval=0.05):
    """Runs work() on a worker thread (the native core releases the GIL) while this thread polls
    should_cancel() every `interval` seconds and, the first time it answers True, calls cancel().
    Returns (work's result or None, whether cancel() was called); work's exception is re-raised
    here. Used for a render frame (Esc within ~50 ms) and the scene's BVH build."""
    box = {}

    def run():
        try:
            box["result"] = work()
        except BaseException as exc:  # noqa: BLE001 - re-raised on the calling thread
            box["error"] = exc

    t = threading.Thread(target=run, name=name, daemon=True)
    t.start()
    cancelled = False
    while t.is_alive():
        t.join(interval)
        if not cancelled and should_cancel():
            cancel()
            cancelled = True
    if "error" in box:
        raise box["error"]
    return box.get("result"), cancelled


@contextlib.contextmanager
def gc_paused():
    """Suspend Python's cyclic garbage collector for a block that allocates many small acyclic
    objects (the exporter: one tuple/LightData per light). With Blender's ~10^5 live objects every
    generation-2 pass is slow; measured ~1 s of a 3 s export of 100k lights. Nests."""
    was_enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_enabled:
            gc.enable()


def matrix_to_numpy(matrix, dtype=np.float32):
    """mathutils.Matrix (or nested sequence) -> C-contiguous row-major 4x4 array."""
    return np.ascontiguousarray(np.array(matrix, dtype=np.float64).reshape(4, 4), dtype=dtype)


def matrix_clear_scale(m):
    """Normalise the three axis columns (Cycles' transform_clear_scale for cameras)."""
    out = np.array(m, dtype=np.float64, copy=True)
    for c in range(3):
        n = float(np.linalg.norm(out[:3, c]))
        if n > 0.0 and math.isfinite(n):
            out[:3, c] /= n
    return out


def is_finite(values):
    return bool(np.all(np.isfinite(np.asarray(values, dtype=np.float64))))


def norm3(v):
    """Euclidean length over a last axis of size 3, summed left to right in float64.

    The per-light and the bulk light export both use this so that they round identically
    (np.linalg.norm goes through BLAS and einsum pairs terms: either may differ in the last bit).
    """
    v = np.asarray(v, dtype=np.float64)
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    return np.sqrt(x * x + y * y + z * z)


def normalize(v):
    """Unit vector and its length; (None, 0) for zero or non-finite input."""
    v = np.asarray(v, dtype=np.float64)
    n = float(norm3(v))
    if not math.isfinite(n) or n <= 0.0:
        return None, 0.0
    return v / n, n


def stable_key(*parts):
    """Deterministic 63-bit identity from ints (Python's hash() is salted for str)."""
    # Masking to 64 bits keeps any int (negative persistent ids, pointers) packable.
    # One pack call for all parts (same bytes as packing each "<Q"): ~3x faster, which matters
    # with one key per light instance.
    packed = struct.pack(f"<{len(parts)}Q", *[int(p) & 0xFFFFFFFFFFFFFFFF for p in parts])
    digest = hashlib.blake2b(packed, digest_size=8).digest()
    return int.from_bytes(digest, "little") & KEY_MASK


def stable_keys(rows):
    """[stable_key(*row) for row in rows] for many rows at once: the parts are packed by numpy in
    one pass and only the hash runs per row (one key per light instance, 10^5 and more)."""
    keys = [0] * len(rows)
    by_len = {}
    for i, row in enumerate(rows):
        by_len.setdefault(len(row), []).append(i)
    for width, idx in by_len.items():
        try:
            # int64 -> uint64 wraps like "& 0xFFFF_FFFF_FFFF_FFFF" in stable_key.
            packed = np.array([rows[i] for i in idx], dtype=np.int64).reshape(len(idx), width)
        except OverflowError:  # a part beyond int64 (never seen): the scalar path masks it
            for i in idx:
                keys[i] = stable_key(*rows[i])
            continue
        buf = memoryview(packed.astype("<u8").tobytes())
        step = 8 * width
        blake2b = hashlib.blake2b
        digests = b"".join(blake2b(buf[o:o + step], digest_size=8).digest()
                           for o in range(0, len(buf), step))
        values = (np.frombuffer(digests, dtype="<u8") & np.uint64(KEY_MASK)).tolist()
        for i, v in zip(idx, values):
            keys[i] = v
    return keys


def rgb(value):
    """First three components of a colour-like value as a float tuple."""
    v = tuple(float(x) for x in value)
    if len(v) == 1:
        return (v[0], v[0], v[0])
    return v[:3]


def luminance(color):
    c = rgb(color)
    return LUMA_REC709[0] * c[0] + LUMA_REC709[1] * c[1] + LUMA_REC709[2] * c[2]


def srgb_to_linear(c):
    """sRGB EOTF (IEC 61966-2-1), elementwise; for 8-bit image data."""
    c = np.asarray(c, dtype=np.float64)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def linear_to_srgb(c):
    c = np.asarray(c, dtype=np.float64)
    encoded = 1.055 * np.power(np.maximum(c, 0.0), 1 / 2.4) - 0.055
    return np.where(c <= 0.0031308, c * 12.92, encoded)


def finite_or(value, fallback):
    """value if it is a finite float, else fallback (for scalar material inputs)."""
    try:
        f = float(value)
    except (TypeError, ValueError):
        return fallback
    return f if math.isfinite(f) else fallback


def format_value(value):
    """A socket value for a warning ("0.5", "(0.8, 0.8, 0.8)"): what is used in its place."""
    try:
        seq = tuple(value)
    except TypeError:
        return f"{float(value):.4g}"
    return "(" + ", ".join(f"{float(x):.4g}" for x in seq) + ")"


def clamp(x, lo, hi):
    return lo if x < lo else hi if x > hi else x


# Largest finite float32: film exposure scales finite pixels up to here, never to Inf.
_FLOAT32_MAX = float(np.finfo(np.float32).max)


def film_exposure(scene):
    """Cycles' Film > Exposure (scene.cycles.film_exposure): a linear multiplier of the Combined
    pass, baked into the pixels (unlike Color Management's exposure, in stops, which only changes
    the display and 8-bit saves). One setting for both engines, so a file lit for Cycles renders
    as bright. Without the Cycles add-on the value is read from the ID properties it left in the
    file; 1 if there is none. Non-finite -> 1, negative -> 0 (RNA's range is 0 .. 2^32)."""
    cycles = getattr(scene, "cycles", None)
    value = getattr(cycles, "film_exposure", None) if cycles is not None else None
    if value is None:
        try:
            value = scene.get("cycles", {}).get("film_exposure", 1.0)
        except (AttributeError, TypeError):
            value = 1.0
    return max(0.0, finite_or(value, 1.0))


def apply_film_exposure(rgba, exposure):
    """Scale the RGB of a flat float32 RGBA buffer in place by `exposure`, as Cycles scales its
    Combined pass: alpha is not scaled, and finite pixels stay finite (clamped to float32 max)."""
    e = float(exposure)
    if e == 1.0:
        return rgba
    rgb = rgba.reshape(-1, 4)[:, :3]
    with np.errstate(over="ignore"):
        np.multiply(rgb, np.float32(e), out=rgb)
    np.minimum(rgb, np.float32(_FLOAT32_MAX), out=rgb)
    return rgba


def pixel_filter_type(scene):
    """Blender's pixel filter type. Blender keeps it on the Cycles settings
    (scene.cycles.pixel_filter_type, shown in the Film panel); Blackman-Harris if Cycles is absent."""
    ft = getattr(getattr(scene, "cycles", None), "pixel_filter_type", "BLACKMAN_HARRIS")
    return ft if ft in ("BOX", "GAUSSIAN", "BLACKMAN_HARRIS") else "BLACKMAN_HARRIS"


class DenoisingDataAverage:
    """Denoising Albedo / Normal averaged over the passes of one accumulation (the viewport
    denoiser's guides; docs/viewport.md, Denoising).

    The core keeps only the last pass's G-buffer, whose pixel jitter leaves the edges of a single
    pass aliased while the accumulated colour is anti-aliased; OpenImageDenoise follows the
    albedo/normal edges, so the viewport averages them, as Cycles accumulates its denoising
    passes. (F12 keeps the last pass's: averaging changed its denoised error by 1 % or less,
    docs/settings.md, Denoising.) `session` is anything with read_albedo(out) / read_normal(out)
    into float32 [pixels * 3]."""

    def __init__(self, pixels):
        n = 3 * int(pixels)
        self.pixels = int(pixels)
        self.count = 0
        # float32 sums (with the scratch row 9 floats per pixel; viewport images are small).
        self.albedo_sum = np.zeros(n, dtype=np.float32)
        self.normal_sum = np.zeros(n, dtype=np.float32)
        self._scratch = np.zeros(n, dtype=np.float32)

    def reset(self):
        self.count = 0
        self.albedo_sum[:] = 0.0
        self.normal_sum[:] = 0.0

    def add(self, session):
        session.read_albedo(self._scratch)
        self.albedo_sum += self._scratch
        session.read_normal(self._scratch)
        self.normal_sum += self._scratch
        self.count += 1

    def _mean(self, total, out):
        np.multiply(total, np.float32(1.0 / max(1, self.count)), out=out)
        if not np.isfinite(out).all():
            np.nan_to_num(out, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
        return out

    def read_albedo(self, out):
        return self._mean(self.albedo_sum, out)

    def read_normal(self, out):
        return self._mean(self.normal_sum, out)
