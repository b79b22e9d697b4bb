# RESTIR test harness: noise-aware image comparison (Welch tile Z/t-tests, Sidak, chi^2, bias test).
"""Image-comparison statistics with a noise model. Pure numpy (no scipy, no bpy).

Model. A Monte Carlo render is an unbiased estimate of the converged image; different seeds give
independent estimates. From K >= 2 renders of the same scene we form the mean image and the
per-pixel sample variance s^2 (K-1 degrees of freedom); the variance of the mean is s^2/K.

Tests (all run by `compare`; docs/testing.md justifies the thresholds):
1. hard checks: every value finite, no negative radiance, max <= bound;
2. tile test: the image is cut into t x t tiles; for each tile and channel the difference of the
   two tile means is divided by its standard error (Welch). Under "same expectation" it follows a
   Student t with Welch-Satterthwaite degrees of freedom; the two-sided p-values are tested with
   a Sidak correction over all m tiles x channels (family-wise false-positive rate alpha);
3. omnibus: the same p-values converted to normal scores, sum of winsorised squares against its
   exact null law (``winsor_sum_sf``): catches a
   small bias spread over the whole image that no single tile shows;
4. global bias: the image mean per channel, |mean_a - mean_b| <= k sigma (k from alpha with a
   Bonferroni over channels);
5. outliers, per render: pixels of any single render beyond `outlier_k` local standard errors
   (leave-one-out variance) from the other side's mean -- fireflies, a black pixel -- counted,
   must be <= max_outliers; and no render's max above max_ratio x the other side's max;
6. relMSE = mean((x - ref)^2 / (ref^2 + eps)) reported with the value the noise alone explains.

Pixel independence. The tile and mean variances are by default built from per-pixel variances
assuming independent pixels ("pixel" mode; true for Cycles and for a per-pixel path tracer, and
checked in docs/testing.md). For renderers whose pixels are correlated (ReSTIR spatial reuse) use
variance="seed": tile means are computed per seed and their variance is taken across seeds.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np


# ============================================================================================
# Special functions (vectorised over numpy arrays through math.* scalars; arrays are small)
# ============================================================================================

_erfc = np.frompyfunc(math.erfc, 1, 1)


def norm_sf(z):
    """Upper tail of N(0,1)."""
    z = np.asarray(z, dtype=np.float64)
    return np.asarray(0.5 * _erfc(z / math.sqrt(2.0)), dtype=np.float64)


def norm_isf(p):
    """Inverse of norm_sf (z with P(Z > z) = p); Acklam's rational approximation refined by
    two Newton steps (|error| < 1e-12 for 1e-300 < p < 1)."""
    p = np.clip(np.asarray(p, dtype=np.float64), 1e-300, 1.0 - 1e-16)
    a = [-3.969683028665376e+01, 2.209460984245205e+02, -2.759285104469687e+02,
         1.383577518672690e+02, -3.066479806614716e+01, 2.506628277459239e+00]
    b = [-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02,
         6.680131188771972e+01, -1.328068155288572e+01]
    c = [-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
         -2.549732539343734e+00, 4.374664141464968e+00, 2.938163982698783e+00]
    d = [7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00,
         3.754408661907416e+00]
    q = 1.0 - p  # lower-tail probability of the same z
    z = np.empty_like(p)
    lo = q < 0.02425
    hi = q > 1 - 0.02425
    mid = ~(lo | hi)
    if np.any(lo):
        t = np.sqrt(-2 * np.log(q[lo]))
        z[lo] = (((((c[0] * t + c[1]) * t + c[2]) * t + c[3]) * t + c[4]) * t + c[5]) / \
                ((((d[0] * t + d[1]) * t + d[2]) * t + d[3]) * t + 1)
    if np.any(hi):
        t = np.sqrt(-2 * np.log(p[hi]))
        z[hi] = -(((((c[0] * t + c[1]) * t + c[2]) * t + c[3]) * t + c[4]) * t + c[5]) / \
                 ((((d[0] * t + d[1]) * t + d[2]) * t + d[3]) * t + 1)
    if np.any(mid):
        r = q[mid] - 0.5
        s = r * r
        z[mid] = (((((a[0] * s + a[1]) * s + a[2]) * s + a[3]) * s + a[4]) * s + a[5]) * r / \
                 (((((b[0] * s + b[1]) * s + b[2]) * s + b[3]) * s + b[4]) * s + 1)
    for _ in range(2):  # Newton on sf(z) = p, in log space for the far tail
        sf = np.maximum(norm_sf(z), 1e-320)
        pdf = np.exp(-0.5 * z * z) / math.sqrt(2 * math.pi)
        z = z + (sf - p) / np.maximum(pdf, 1e-320) * np.where(p < 1e-10, p / sf, 1.0)
    return z


def _betacf(a, b, x, itmax=300, eps=3e-16):
    """Continued fraction of the incomplete beta (Numerical Recipes betacf, modified Lentz)."""
    qab, qap, qam = a + b, a + 1.0, a - 1.0
    c, d = 1.0, 1.0 - qab * x / qap
    d = 1.0 / (d if abs(d) > 1e-300 else 1e-300)
    h = d
    for m in range(1, itmax + 1):
        m2 = 2 * m
        aa = m * (b - m) * x / ((qam + m2) * (a + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > 1e-300 else 1e-300)
        c = 1.0 + aa / c
        c = c if abs(c) > 1e-300 else 1e-300
        h *= d * c
        aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2))
        d = 1.0 + aa * d
        d = 1.0 / (d if abs(d) > 1e-300 else 1e-300)
        c = 1.0 + aa / c
        c = c if abs(c) > 1e-300 else 1e-300
        de = d * c
        h *= de
        if abs(de - 1.0) < eps:
            break
    return h


def _betainc_scalar(a, b, x):
    """Regularised incomplete beta I_x(a, b)."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    lbt = math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + \
        b * math.log1p(-x)
    if x < (a + 1.0) / (a + b + 2.0):
        return math.exp(lbt) * _betacf(a, b, x) / a
    return 1.0 - math.exp(lbt) * _betacf(b, a, 1.0 - x) / b


def _t_sf_scalar(t, dof):
    if not math.isfinite(dof) or dof > 1e7:
        return 0.5 * math.erfc(t / math.sqrt(2.0))
    if t < 0:
        return 1.0 - _t_sf_scalar(-t, dof)
    x = dof / (dof + t * t)
    return 0.5 * _betainc_scalar(0.5 * dof, 0.5, x)


_t_sf = np.frompyfunc(_t_sf_scalar, 2, 1)


def t_sf(t, dof):
    """Upper tail of Student's t with (possibly non-integer) dof."""
    t, dof = np.broadcast_arrays(np.asarray(t, np.float64), np.asarray(dof, np.float64))
    return np.asarray(_t_sf(t, dof), dtype=np.float64)


def chi2_sf_wilson_hilferty(x, k):
    """Upper tail of chi^2 with k dof (Wilson-Hilferty; accurate to ~1e-3 relative for k >= 10)."""
    if k <= 0:
        return 1.0
    z = ((x / k) ** (1.0 / 3.0) - (1.0 - 2.0 / (9.0 * k))) / math.sqrt(2.0 / (9.0 * k))
    return float(norm_sf(z))


def sidak_alpha(alpha, m):
    """Per-test level giving family-wise level alpha over m independent tests."""
    return -math.expm1(math.log1p(-alpha) / max(int(m), 1))


# ============================================================================================
# Estimates: a mean image with the variance of that mean
# ============================================================================================

@dataclass
class Estimate:
    """Mean of K independent renders, with per-pixel variance of the mean.

    mean, var_mean: (H, W, C) float64. dof: degrees of freedom of var_mean (K-1; inf if exact).
    stack: the K renders (kept for the "seed" variance mode), or None.
    """
    mean: np.ndarray
    var_mean: np.ndarray
    dof: float
    stack: np.ndarray | None = None

    @property
    def k(self):
        return 0 if self.stack is None else self.stack.shape[0]

    @classmethod
    def from_stack(cls, stack, channels=(0, 1, 2)):
        st = np.asarray(stack, dtype=np.float64)[..., list(channels)]
        k = st.shape[0]
        if k < 2:
            raise ValueError("need >= 2 independent renders to estimate the noise")
        mean = st.mean(axis=0)
        var = st.var(axis=0, ddof=1) / k
        return cls(mean, var, float(k - 1), st)

    @classmethod
    def exact(cls, image, channels=None):
        """A noise-free reference (analytic image). `image` (H, W) or (H, W, C)."""
        img = np.asarray(image, dtype=np.float64)
        if img.ndim == 2:
            img = img[..., None]
        if channels is not None:
            img = img[..., list(channels)]
        return cls(img, np.zeros_like(img), math.inf, None)

    def scaled(self, f):
        """The estimate of f * image (used for the power check)."""
        st = None if self.stack is None else self.stack * f
        return Estimate(self.mean * f, self.var_mean * f * f, self.dof, st)


# ============================================================================================
# Tiling
# ============================================================================================

def _tile_index(h, w, tile):
    ty, tx = -(-h // tile), -(-w // tile)
    iy = np.arange(h) // tile
    ix = np.arange(w) // tile
    return (iy[:, None] * tx + ix[None, :]).ravel(), ty * tx


def tile_stats(est: Estimate, tile, variance="pixel"):
    """Per-tile, per-channel mean, variance of that mean and its dof.

    variance="pixel": var(tile mean) = sum_i var_mean_i / n^2 (independent pixels),
                      dof by Welch-Satterthwaite over the tile's pixels.
    variance="seed":  var(tile mean) from the spread of the K per-seed tile means, dof K-1.
    Returns (mean (T, C), var (T, C), dof (T, C), count (T,)).
    """
    h, w, c = est.mean.shape
    idx, nt = _tile_index(h, w, tile)
    cnt = np.bincount(idx, minlength=nt).astype(np.float64)

    def tsum(a):  # (H, W, C) -> (T, C)
        a2 = a.reshape(h * w, c)
        return np.stack([np.bincount(idx, a2[:, j], minlength=nt) for j in range(c)], axis=1)

    mean = tsum(est.mean) / cnt[:, None]
    if variance == "seed" and est.stack is not None:
        per_seed = np.stack([tsum(s) / cnt[:, None] for s in est.stack])
        k = per_seed.shape[0]
        var = per_seed.var(axis=0, ddof=1) / k
        dof = np.full_like(var, float(k - 1))
        return mean, var, dof, cnt
    v = est.var_mean / (cnt[idx].reshape(h, w, 1) ** 2)
    var = tsum(v)
    if math.isinf(est.dof):
        dof = np.full_like(var, math.inf)
    else:
        den = tsum(v * v) / est.dof
        with np.errstate(divide="ignore", invalid="ignore"):
            dof = np.where(den > 0, var * var / den, math.inf)
    return mean, var, dof, cnt


def _welch(ma, va, da, mb, vb, db, tol_abs):
    """Welch statistic with an equivalence margin tol_abs: t = max(|d|-tol, 0)/se."""
    d = ma - mb
    v = va + vb
    with np.errstate(divide="ignore", invalid="ignore"):
        den = np.where(np.isinf(da), 0.0, np.nan_to_num(va * va / da)) + \
            np.where(np.isinf(db), 0.0, np.nan_to_num(vb * vb / db))
        dof = np.where(den > 0, v * v / den, math.inf)
        excess = np.maximum(np.abs(d) - tol_abs, 0.0)
        t = np.where(v > 0, excess / np.sqrt(v), np.where(excess > 0, np.inf, 0.0))
    p = 2.0 * t_sf(t, np.maximum(dof, 1.0))
    return d, t, dof, np.clip(p, 0.0, 1.0)


# ============================================================================================
# Comparison
# ============================================================================================

def _winsor_moments(c):
    """Mean and variance of min(Z^2, c), Z ~ N(0, 1) (closed form)."""
    a = math.sqrt(c)
    phi = math.exp(-0.5 * c) / math.sqrt(2 * math.pi)
    tail = math.erfc(a / math.sqrt(2))            # P(|Z| > a)
    m2 = (1 - tail) - 2 * a * phi                 # E[Z^2; |Z|<a]
    m4 = 3 * (1 - tail) - 2 * phi * (a ** 3 + 3 * a)  # E[Z^4; |Z|<a]
    mean = m2 + c * tail
    second = m4 + c * c * tail
    return mean, second - mean * mean


_WINSOR_C = 9.0
_WINSOR_MEAN, _WINSOR_VAR = _winsor_moments(_WINSOR_C)


@functools.lru_cache(maxsize=64)
def _winsor_sum_tail(m, c=_WINSOR_C):
    """(h, sf): the null distribution of sum_{i<m} min(Z_i^2, c), Z_i ~ N(0, 1) iid, on a grid of
    step h: sf[j] = P(sum >= j h).

    Why not the normal approximation: the sum is right-skewed, so a normal tail is too thin
    where it matters. Measured by Monte Carlo (200k draws), the normal cut-off for 1e-3 was
    exceeded with probability 3.2e-3 at m = 42 tiles and 2.0e-3 at m = 192 (the omnibus'
    false-positive rate at its nominal 1e-3, tests/harness/test_fpr_calibration.py). Here the
    exact law of one term (density of chi^2_1 on [0, c), an atom of P(|Z| > sqrt c) at c) is put
    on the grid with each bin's mass split between its two grid points so that the bin's mean is
    kept, and convolved m times by FFT."""
    h = max(0.01, c * m / 2 ** 21)
    n1 = int(round(c / h))
    edges = np.minimum(np.arange(n1 + 1) * h, c)
    t = np.sqrt(edges)
    # P(|Z| < t) and E[Z^2; |Z| < t] for each edge.
    cdf = np.array([math.erf(x / math.sqrt(2.0)) for x in t])
    part = cdf - 2.0 * t * np.exp(-0.5 * t * t) / math.sqrt(2.0 * math.pi)
    mass = np.diff(cdf)
    with np.errstate(divide="ignore", invalid="ignore"):
        cond = np.where(mass > 0, np.diff(part) / mass, edges[:-1])
    w_up = np.clip((cond - edges[:-1]) / h, 0.0, 1.0)
    pmf = np.zeros(n1 + 1)
    pmf[:-1] += mass * (1.0 - w_up)
    pmf[1:] += mass * w_up
    pmf[n1] += 1.0 - cdf[-1]                      # the atom at c (winsorised scores)
    size = 1 << int(math.ceil(math.log2(n1 * m + 1)))
    f = np.fft.rfft(pmf, size)
    dist = np.clip(np.fft.irfft(f ** m, size)[: n1 * m + 1], 0.0, None)
    sf = np.cumsum(dist[::-1])[::-1]
    return h, np.minimum(sf / max(sf[0], 1e-300), 1.0)


def winsor_sum_sf(x, m):
    """P(sum of m iid min(Z^2, 9) >= x) from the exact (gridded) null distribution."""
    if m <= 0:
        return 1.0
    h, sf = _winsor_sum_tail(int(m))
    j = int(math.ceil(x / h - 1e-9))
    return float(sf[j]) if j < sf.size else 0.0

@dataclass
class Comparison:
    passed: bool
    checks: dict = field(default_factory=dict)   # name -> bool
    info: dict = field(default_factory=dict)     # numbers for reports

    def summary(self):
        bad = [k for k, v in self.checks.items() if not v]
        i = self.info
        s = (f"{'PASS' if self.passed else 'FAIL'}"
             f"{' (' + ', '.join(bad) + ')' if bad else ''}: "
             f"tile min p={i.get('tile_min_p', float('nan')):.3g} "
             f"(level {i.get('tile_alpha', float('nan')):.2g}, worst tile {i.get('tile_worst')}), "
             f"chi2 p={i.get('chi2_p', float('nan')):.3g}, "
             f"mean z={i.get('mean_z_max', float('nan')):.2f} (k={i.get('mean_k', 0):.2f}), "
             f"rel bias={i.get('rel_bias', float('nan')):+.4%}, "
             f"outliers={i.get('outliers', 0)}/{i.get('max_outliers', 0)}, "
             f"max ratio={i.get('max_ratio', float('nan')):.2f}, "
             f"relMSE={i.get('relmse', float('nan')):.3g} "
             f"(noise {i.get('relmse_noise', float('nan')):.3g})")
        return s

    def __bool__(self):
        return self.passed


def _channel_sum(e: Estimate):
    st = None if e.stack is None else e.stack.sum(axis=-1, keepdims=True)
    return Estimate(e.mean.sum(axis=-1, keepdims=True), e.var_mean.sum(axis=-1, keepdims=True)
                    if st is None else (st.var(axis=0, ddof=1) / st.shape[0]), e.dof, st)


def _box3(a):
    """3x3 box mean over (..., H, W, C) with edge replication."""
    p = np.pad(a, [(0, 0)] * (a.ndim - 3) + [(1, 1), (1, 1), (0, 0)], mode="edge")
    h, w = a.shape[-3], a.shape[-2]
    acc = np.zeros_like(a)
    for dy in range(3):
        for dx in range(3):
            acc += p[..., dy:dy + h, dx:dx + w, :]
    return acc / 9.0


def _render_outliers(x: Estimate, y: Estimate, k, rel_tol, abs_tol, floor):
    """Max over renders of x of the number of pixels (any channel) beyond k local sigmas."""
    st = x.stack
    kk = st.shape[0]
    tot = st.sum(axis=0)
    tot2 = (st * st).sum(axis=0)
    # All K leave-one-out variances at once (K, H, W, C): same numbers as one render at a time.
    rest_m = (tot - st) / (kk - 1)
    rest_v = np.maximum((tot2 - st ** 2 - (kk - 1) * rest_m ** 2) / (kk - 2), 0.0)
    se = np.sqrt(_box3(rest_v) + y.var_mean + floor(y.mean))
    excess = np.abs(st - y.mean) - (rel_tol * np.abs(y.mean) + abs_tol)
    return int(np.any(excess > k * se, axis=-1).sum(axis=(1, 2)).max())


def hard_checks(image, max_value=1e4, channels=(0, 1, 2, 3)):
    """Finite, non-negative, bounded. Returns dict name -> bool and dict of numbers."""
    img = np.asarray(image)
    if img.ndim == 3 and img.shape[-1] >= max(channels) + 1:
        img = img[..., list(channels)]
    finite = np.isfinite(img)
    ok_f = bool(finite.all())
    vals = img[finite]
    mx = float(vals.max()) if vals.size else 0.0
    mn = float(vals.min()) if vals.size else 0.0
    return ({"finite": ok_f, "non_negative": mn >= -1e-6, "bounded": mx <= max_value},
            {"n_nonfinite": int((~finite).sum()), "max": mx, "min": mn})


def relmse(x, ref, eps=1e-2):
    x = np.asarray(x, np.float64)
    ref = np.asarray(ref, np.float64)
    return float(np.mean((x - ref) ** 2 / (ref * ref + eps)))


def compare(a: Estimate, b: Estimate, *, alpha=1e-3, tile=4, variance="pixel", rel_tol=0.0,
            abs_tol=0.0, var_floor_rel=1e-5, var_floor_abs=1e-7, outlier_k=8.0,
            max_outliers=None, max_value=1e4, eps=1e-2, mean_alpha=None, max_ratio=2.0):
    """Is a - b explained by noise? Each of the statistical tests has false-positive rate <= alpha.

    a, b: Estimates over the same channels (b may be Estimate.exact for an analytic reference).
    rel_tol/abs_tol: equivalence margin (differences below tol*|b| + abs_tol are not counted);
                     0 for renderer-vs-itself, small (e.g. 0.5 %) for renderer-vs-renderer.
    var_floor_*: variance added everywhere, so zero-variance regions (directly seen constant
                 emission, black background) only fail on differences beyond float round-off.
    """
    checks, info = {}, {}
    ma, mb = a.mean, b.mean
    if ma.shape != mb.shape:
        raise ValueError(f"shape mismatch {ma.shape} vs {mb.shape}")
    h, w, c = ma.shape
    mean_alpha = alpha if mean_alpha is None else mean_alpha

    # 1. Hard checks on both means (each render's stack too, so one NaN render is caught).
    for tag, e in (("a", a), ("b", b)):
        src = e.stack if e.stack is not None else e.mean
        hc, hi = hard_checks(src, max_value, channels=tuple(range(c)))
        for k, v in hc.items():
            checks[f"{tag}_{k}"] = v
        info[f"{tag}_max"] = hi["max"]
        info[f"{tag}_nonfinite"] = hi["n_nonfinite"]
    if not all(checks.values()):
        info["note"] = "hard checks failed; statistics skipped"
        return Comparison(False, checks, info)

    def floor(ref):
        return var_floor_abs ** 2 + (var_floor_rel * np.abs(ref)) ** 2

    # 2. Tile test (Welch, Sidak over tiles x channels).
    ta, va, da, cnt = tile_stats(a, tile, variance)
    tb, vb, db, _ = tile_stats(b, tile, variance)
    va = va + floor(tb)
    tol = rel_tol * np.abs(tb) + abs_tol
    d, t, dof, p = _welch(ta, va, da, tb, vb, db, tol)
    m = p.size
    lvl = sidak_alpha(alpha, m)
    imin = int(np.argmin(p))
    tiles_x = -(-w // tile)
    ti, ch = divmod(imin, c)
    info.update(tile=tile, n_tests=m, tile_alpha=lvl, tile_min_p=float(p.flat[imin]),
                tile_worst=(int(ti // tiles_x) * tile, int(ti % tiles_x) * tile, int(ch)),
                tile_worst_t=float(t.flat[imin]), tile_worst_rel=float(
                    d.flat[imin] / max(abs(tb.flat[imin]), 1e-12)),
                tiles_rejected=int((p < lvl).sum()), tile_dof_median=float(np.median(dof)))
    checks["tiles"] = bool(p.min() >= lvl)

    # 3. Omnibus over the tiles: one score per tile from the channel SUM (the channels share
    #    their samples, so per-channel scores are nearly copies of each other and would make the
    #    sum of squares over-dispersed ~3x). Only *informative* tiles count (real noise, not just
    #    the float floor: a black sky has nothing to say). Scores are winsorised at |z| = 3 so a
    #    few heavy-tailed tiles (a rare bright highlight sample) cannot dominate, and the sum is
    #    compared with the exact law of a sum of m_eff iid min(Z^2, 9), Z ~ N(0, 1)
    #    (winsor_sum_sf: a normal approximation of it was 2-3x too permissive at 1e-3).
    sa, sb = _channel_sum(a), _channel_sum(b)
    sta, sva, sda, _ = tile_stats(sa, tile, variance)
    stb, svb, sdb, _ = tile_stats(sb, tile, variance)
    sfloor = floor(stb)
    sva = sva + sfloor
    _, _, _, sp = _welch(sta, sva, sda, stb, svb, sdb, rel_tol * np.abs(stb) + abs_tol * c)
    z = norm_isf(np.maximum(sp, 1e-300) / 2.0)
    informative = (sva + svb) > 4.0 * sfloor
    m_eff = int(informative.sum())
    zc = np.minimum(z[informative] ** 2, _WINSOR_C)
    x2 = float(zc.sum())
    info["chi2"], info["chi2_m"] = x2, m_eff
    if m_eff > 0:
        zs = (x2 - m_eff * _WINSOR_MEAN) / math.sqrt(m_eff * _WINSOR_VAR)
        info["chi2_z"] = zs                          # standardised sum, for reports
        info["chi2_p"] = winsor_sum_sf(x2, m_eff)    # exact tail (the sum is skewed)
    else:
        info["chi2_z"], info["chi2_p"] = 0.0, 1.0
    checks["chi2"] = info["chi2_p"] >= alpha

    # 4. Global bias test on the image mean per channel (one tile = whole image).
    ga, gva, gda, _ = tile_stats(a, max(h, w), variance)
    gb, gvb, gdb, _ = tile_stats(b, max(h, w), variance)
    gva = gva + floor(gb) / (h * w)
    gtol = rel_tol * np.abs(gb) + abs_tol
    gd, gt, gdof, gp = _welch(ga, gva, gda, gb, gvb, gdb, gtol)
    kz = float(norm_isf(mean_alpha / (2.0 * c)))
    info["mean_k"] = kz
    info["mean_z_max"] = float(np.max(gt))
    info["mean_p_min"] = float(np.min(gp))
    info["rel_bias"] = float(np.sum(gd) / max(np.sum(np.abs(gb)), 1e-12))
    info["rel_bias_sigma"] = float(np.sqrt(np.sum(gva + gvb)) / max(np.sum(np.abs(gb)), 1e-12))
    checks["mean"] = bool(np.min(gp) >= mean_alpha / c)

    # 5. Outlier pixels, per RENDER (a firefly in one render inflates that side's sample
    #    variance, so the mean-based tests above can "explain" it as noise -- measured: 8
    #    fireflies of +50 passed them). Each render i is compared with the OTHER side's mean;
    #    its noise scale is the leave-one-out variance of the same side (renders != i), pooled
    #    over a 3x3 neighbourhood (more dof, robust to a single low variance estimate), plus the
    #    other side's variance of the mean. An outlier exceeds outlier_k of that scale.
    if max_outliers is None:
        max_outliers = max(2, int(math.ceil(2e-3 * h * w)))
    n_out = 0
    for x, y in ((a, b), (b, a)):
        if x.stack is None or x.k < 3:
            continue
        n_out = max(n_out, _render_outliers(x, y, outlier_k, rel_tol, abs_tol, floor))
    info["outliers"], info["max_outliers"] = n_out, max_outliers
    checks["outliers"] = n_out <= max_outliers

    # 5b. No render's maximum far above the other side's converged maximum (Cycles: <= 1.10x
    #     measured on every scene; a firefly or an exploding weight is usually >> 2x).
    if max_ratio is not None:
        top_b = float(np.max(b.mean))
        top_a = float(np.max(a.stack if a.stack is not None else a.mean))
        info["max_ratio"] = top_a / max(top_b, 1e-12)
        checks["max_ratio"] = top_a <= max_ratio * top_b + 1e-6

    # 6. relMSE and what noise explains.
    info["relmse"] = relmse(ma, mb, eps)
    info["relmse_noise"] = float(np.mean((a.var_mean + b.var_mean) / (mb * mb + eps)))
    return Comparison(all(checks.values()), checks, info)


def noise_summary(est: Estimate, eps=1e-2):
    """Per-render noise of a set of renders (stack): relative std per pixel and relMSE/render.

    relmse_per_render = mean(s^2 / (mean^2 + eps)) where s^2 is the per-pixel variance of ONE
    render (= K * var_mean): the expected relMSE of a single render against the truth.
    """
    var1 = est.var_mean * max(est.k, 1)
    m = est.mean
    lit = m > 0.02
    rel_sd = np.sqrt(var1[lit]) / m[lit] if lit.any() else np.array([0.0])
    return {"relmse_per_render": float(np.mean(var1 / (m * m + eps))),
            "rel_sd_median": float(np.median(rel_sd)),
            "rel_sd_p95": float(np.percentile(rel_sd, 95)),
            "mean": float(m.mean())}
