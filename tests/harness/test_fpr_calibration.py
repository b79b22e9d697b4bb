# Calibration of the image comparison (stats.compare): its false-positive rate, measured.
"""compare() claims each of its levelled checks (tiles with Sidak, omnibus, image mean) rejects two
renders of the same expectation with probability <= alpha. Here that is measured on synthetic
K = 8 vs K = 8 renders drawn from known noise models (fpr_study.synthetic_stack: Gaussian, a
lattice-valued penumbra, lognormal; black and constant-emitter regions in every image), PAIRS
pairs per model, fixed seed (deterministic, ~15 s):

- at the calibration level 0.05, each levelled check, per model and pooled, rejects at most
  binomial_upper(n, 0.05) pairs: the nominal rate plus 3.09 binomial standard deviations plus one
  (a one-sided 1e-3 allowance for the finite sample: with 200 pairs per model, 10 %; pooled over
  600, 7.9 %);
- at the suite's per-test level 1e-3, the whole comparison (any check, the unlevelled outlier and
  max-ratio checks included) rejects at most binomial_upper(600, 3e-3) = 6 pairs (the union bound
  over the three levelled checks is 3e-3);
- the unlevelled checks (8-sigma outliers, 2x max ratio) reject at most binomial_upper(600, 1e-3);
- power: the same pairs with one side x1.05 are all rejected (a calibration of a test that never
  rejects would be worthless).

The large version (`python -m tests.harness.fpr_study --synthetic 1500`) and the Cycles-render
study are in docs/testing.md section 5.
"""

import numpy as np
import pytest

from tests.harness.fpr_study import (LEVELLED, NOISE_MODELS, binomial_upper, calibrate,
                                     synthetic_stack)
from tests.harness.stats import Estimate, compare

PAIRS = 200
CAL_LEVEL = 0.05
SUITE_LEVEL = 1e-3


@pytest.fixture(scope="module")
def study():
    return calibrate(PAIRS, levels=(SUITE_LEVEL, CAL_LEVEL))


@pytest.mark.parametrize("check", LEVELLED)
def test_levelled_check_at_or_below_nominal(study, check):
    rows = [f"{m}: {study[m][check][CAL_LEVEL]}/{PAIRS}" for m in NOISE_MODELS]
    for m in NOISE_MODELS:
        assert study[m][check][CAL_LEVEL] <= binomial_upper(PAIRS, CAL_LEVEL), (check, rows)
    total = sum(study[m][check][CAL_LEVEL] for m in NOISE_MODELS)
    n = PAIRS * len(NOISE_MODELS)
    print(f"\n{check} at {CAL_LEVEL}: {rows}, pooled {total / n:.2%}")
    assert total <= binomial_upper(n, CAL_LEVEL), (check, rows)


def test_whole_comparison_at_suite_level(study):
    n = PAIRS * len(NOISE_MODELS)
    total = sum(study[m]["any"][SUITE_LEVEL] for m in NOISE_MODELS)
    unlevelled = sum(study[m]["outliers"] + study[m]["max_ratio"] for m in NOISE_MODELS)
    print(f"\nany check at {SUITE_LEVEL}: {total}/{n}; outlier/max-ratio rejections {unlevelled}")
    assert total <= binomial_upper(n, len(LEVELLED) * SUITE_LEVEL), {m: study[m]["any"] for m in study}
    assert unlevelled <= binomial_upper(n, SUITE_LEVEL)


@pytest.mark.parametrize("model", NOISE_MODELS)
def test_power_on_the_same_noise(model):
    rng = np.random.default_rng(99)
    for _ in range(5):
        a = Estimate.from_stack(synthetic_stack(rng, model, 8, 24, 32))
        b = Estimate.from_stack(synthetic_stack(rng, model, 8, 24, 32))
        assert not compare(a.scaled(1.05), b, alpha=SUITE_LEVEL).passed
