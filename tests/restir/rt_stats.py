"""Statistics and tiny image output for the ReSTIR core tests (numpy only: no scipy/matplotlib).

The unbiasedness test (``compare_to_reference``):
- K independent seeds of the estimator give per-pixel samples X_k; their mean and standard error
  se_X = s / sqrt(K) are compared with the reference mean R (standard error se_R, measured from
  independent reference batches): z = (mean X - R) / sqrt(se_X^2 + se_R^2).
- Per-pixel two-sided test with a Sidak-corrected level over all tested pixels (family-wise
  alpha 0.01): |z| > z_crit(1 - (1 - alpha)^(1/n)).
- A global test on the image mean: the per-seed image mean is itself a sample (K values), so
  its standard error includes all pixel correlations (shared light tiles, spatial reuse).

Rare events: a pixel estimate is often "mostly one value, rarely another" (a sample occluded
with probability 1 %, a BSDF ray that seldom hits a small light). A pixel whose K seeds all missed
the rare value has sample variance ~0 and a shifted mean at the same time, which makes naive
z-scores explode although nothing is biased. Guards (documented in docs/restir-validation.md):
the per-pixel variance (estimator and reference) is floored by the mean variance of its 5x5
neighbourhood (the probability of such events varies smoothly over a surface), and a relative
floor of 1e-3 * R absorbs float round-off on deterministic pixels (directly visible emitters).
The scenes keep the expected number of rare events per pixel well above one (lights of a few
centimetres and more, K >= 128). Calibration (tests/restir/test_unbiased.py): the false-positive
rate is measured on synthetic samples of known expectation (``synthetic_samples``) and on
disjoint seed sets of unbiased native renders.
"""

from __future__ import annotations

import math
import struct
import zlib

import numpy as np


# ---- Normal distribution ---------------------------------------------------------------------

def norm_sf(z):
    """Upper tail P(Z > z) of the standard normal."""
    return 0.5 * math.erfc(z / math.sqrt(2.0))


def norm_isf(p):
    """z with P(Z > z) = p (bisection on erfc; p in (0, 0.5])."""
    lo, hi = 0.0, 40.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if norm_sf(mid) > p:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def sidak_z(n_tests, alpha=0.01):
    """Two-sided per-test critical |z| keeping the family-wise error at alpha over n tests."""
    per_test = 1.0 - (1.0 - alpha) ** (1.0 / max(1, n_tests))
    return norm_isf(per_test / 2.0)


# ---- Variance guard --------------------------------------------------------------------------

def local_mean(img2d, radius=2):
    """(2r+1)^2 box mean (edge-replicated) of a 2-D array."""
    h, w = img2d.shape
    n = 2 * radius + 1
    p = np.pad(img2d, radius, mode="edge")
    return sum(p[dy:dy + h, dx:dx + w] for dy in range(n) for dx in range(n)) / float(n * n)


def pooled_var(var, width, height, radius=2):
    """Per-pixel variance floored by the mean variance of its (2r+1)^2 neighbourhood."""
    v = np.asarray(var, dtype=np.float64)
    return np.maximum(v, local_mean(v.reshape(height, width), radius).reshape(-1))


# ---- The comparison --------------------------------------------------------------------------

class Comparison:
    """Per-pixel and global comparison of K seed samples with a reference (see module doc)."""

    def __init__(self, samples, ref, width, height, alpha=0.01, rel_floor=1e-3, mask=None):
        x = np.asarray(samples, dtype=np.float64)           # [K, N]
        self.k = x.shape[0]
        self.mean = x.mean(axis=0)
        self.var = pooled_var(x.var(axis=0, ddof=1), width, height)
        self.se = np.sqrt(self.var / self.k)
        self.ref = np.asarray(ref.mean, dtype=np.float64)
        self.ref_se = np.sqrt(pooled_var(np.asarray(ref.se, dtype=np.float64) ** 2, width, height))
        sigma = np.sqrt(self.se ** 2 + self.ref_se ** 2 + (rel_floor * np.abs(self.ref)) ** 2 + 1e-30)
        self.z = (self.mean - self.ref) / sigma
        self.mask = np.ones_like(self.ref, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        self.n_tests = int(self.mask.sum())
        self.z_crit = sidak_z(self.n_tests, alpha)
        self.failures = np.flatnonzero(self.mask & (np.abs(self.z) > self.z_crit))
        # Global test on the image mean: per-seed image means carry every pixel correlation.
        m = self.mask
        per_seed = x[:, m].mean(axis=1)
        self.global_mean = float(per_seed.mean())
        self.global_se = float(per_seed.std(ddof=1) / math.sqrt(self.k))
        self.global_ref = float(self.ref[m].mean())
        self.global_ref_se = float(ref.image_mean_se) if m.all() else float(np.sqrt(np.sum(self.ref_se[m] ** 2)) / m.sum())
        self.global_ratio = self.global_mean / self.global_ref
        self.global_z = (self.global_mean - self.global_ref) / math.sqrt(self.global_se ** 2 + self.global_ref_se ** 2)
        self.global_crit = norm_isf(alpha / 2.0)
        # Relative bias of the image mean and its 1-sigma uncertainty.
        self.rel_bias = self.global_ratio - 1.0
        self.rel_bias_se = math.sqrt(self.global_se ** 2 + self.global_ref_se ** 2) / self.global_ref

    @property
    def per_pixel_ok(self):
        return self.failures.size == 0

    @property
    def global_ok(self):
        return abs(self.global_z) <= self.global_crit

    def summary(self):
        zz = np.where(self.mask, self.z, 0.0)
        worst = int(np.argmax(np.abs(zz)))
        return (f"K={self.k} pixels={self.n_tests} z_crit={self.z_crit:.2f} failures={self.failures.size} "
                f"max|z|={abs(zz[worst]):.2f}@{worst} image-mean ratio={self.global_ratio:.4f}"
                f"+-{self.rel_bias_se:.4f} global z={self.global_z:.2f} (crit {self.global_crit:.2f})")


def rel_mse(img, ref, eps=1e-3):
    """Mean over pixels of (img - ref)^2 / (ref^2 + eps), on luminance."""
    img = np.asarray(img, dtype=np.float64)
    ref = np.asarray(ref, dtype=np.float64)
    return float(np.mean((img - ref) ** 2 / (ref ** 2 + eps)))


# ---- Calibration on synthetic samples ---------------------------------------------------------

# Per-sample noise models with a known per-pixel expectation (all unbiased), for measuring the
# false-positive rate of Comparison without a renderer:
#   gaussian    x = mu (1 + 0.5 Z);
#   rare        x = mu B / q, B ~ Bernoulli(q), q = 0.05 (a light found by few samples: the case
#               the neighbourhood variance guard is for; K = 128 gives ~6 events per pixel);
#   lognormal   x = mu exp(0.8 Z - 0.32) (skewed, heavy upper tail);
#   correlated  gaussian plus, per sample, a smooth random field (a 9x9 box blur of white noise,
#               as spatial reuse correlates neighbouring pixels within one seed).
SYNTHETIC_MODELS = ("gaussian", "rare", "lognormal", "correlated")


def synthetic_expectation(width, height):
    y, x = np.mgrid[0:height, 0:width]
    mu = 0.2 + (x / (width - 1)) * (0.6 + 0.4 * y / (height - 1))
    mu = np.where((x > width // 3) & (x < width // 2) & (y > height // 3), 0.1 * mu, mu)  # shadow
    return mu.reshape(-1)


def synthetic_samples(rng, model, k, width, height):
    """[k, H*W] independent unbiased samples of synthetic_expectation under a noise model."""
    mu = synthetic_expectation(width, height)
    n = mu.size
    if model == "gaussian":
        return mu * (1.0 + 0.5 * rng.standard_normal((k, n)))
    if model == "rare":
        q = 0.05
        return mu * (rng.random((k, n)) < q) / q
    if model == "lognormal":
        return mu * np.exp(0.8 * rng.standard_normal((k, n)) - 0.32)
    if model == "correlated":
        white = np.pad(rng.standard_normal((k, height + 8, width + 8)), ((0, 0), (1, 0), (1, 0)))
        c = white.cumsum(axis=1).cumsum(axis=2)     # 9x9 box sums from a summed-area table
        box = c[:, 9:, 9:] - c[:, :-9, 9:] - c[:, 9:, :-9] + c[:, :-9, :-9]
        field = box / 9.0                            # unit variance
        return mu * (1.0 + 0.3 * rng.standard_normal((k, n)) + 0.3 * field.reshape(k, n))
    raise ValueError(model)


class SyntheticReference:
    """A reference like rt_scenes.RefStats: `batches` batch means of `per_batch` samples each."""

    def __init__(self, rng, model, width, height, batches=16, per_batch=128):
        means = np.stack([synthetic_samples(rng, model, per_batch, width, height).mean(axis=0)
                          for _ in range(batches)])
        self.mean = means.mean(axis=0)
        self.se = means.std(axis=0, ddof=1) / math.sqrt(batches)
        self.image_mean_se = float(means.mean(axis=1).std(ddof=1) / math.sqrt(batches))


def rejections_at(c, alpha):
    """(per-pixel, global) decisions of Comparison c at family-wise level alpha (from its z)."""
    per_pixel = bool(np.any(np.abs(c.z[c.mask]) > sidak_z(c.n_tests, alpha)))
    return per_pixel, abs(c.global_z) > norm_isf(alpha / 2.0)


# ---- PNG output ------------------------------------------------------------------------------

def write_png(path, rgb8):
    """Writes an [H, W, 3] uint8 array (row 0 = top) as an RGB PNG with zlib only."""
    rgb8 = np.ascontiguousarray(rgb8, dtype=np.uint8)
    h, w, _ = rgb8.shape
    raw = b"".join(b"\x00" + rgb8[y].tobytes() for y in range(h))

    def chunk(tag, data):
        c = struct.pack(">I", len(data)) + tag + data
        return c + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    png = b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
    png += chunk(b"IDAT", zlib.compress(raw, 9)) + chunk(b"IEND", b"")
    with open(path, "wb") as f:
        f.write(png)


def tonemap(rgba, width, height, exposure=1.0):
    """Blender rect (row 0 = bottom) -> [H, W, 3] sRGB uint8 (row 0 = top)."""
    a = np.asarray(rgba, dtype=np.float64).reshape(height, width, 4)[::-1, :, :3] * exposure
    a = np.clip(a, 0.0, 1.0)
    s = np.where(a <= 0.0031308, 12.92 * a, 1.055 * a ** (1 / 2.4) - 0.055)
    return (s * 255.0 + 0.5).astype(np.uint8)
