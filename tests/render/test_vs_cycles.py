# RESTIR reference integrator vs Cycles (and vs closed forms) on every scripted test scene.
"""Each SCENES entry is rendered with K=8 seeds by our engine (scene.restir.render_mode =
REFERENCE, in a child process so a crash fails one test, not the session) and by Cycles
(in-process, cached and shared with test_harness_selfcheck), and compared with stats.compare.

Tolerance: the statistical tests are noise-aware; on top of the noise we allow an equivalence
margin REL_TOL = 0.5 % of the Cycles value (float/approximation differences that are not worth
failing on). Analytic scenes are also compared with the closed form at ANALYTIC_REL_TOL = 0.1 %
(Cycles itself matches them to < 0.003 %, docs/testing.md).

Significance: one Bonferroni correction over the whole module. Every comparison below (each
scene vs Cycles, each analytic scene vs its closed form) is one member of a family of
N_COMPARISONS; each runs 3 tests with a level (tiles with Sidak inside, omnibus, image mean with
Bonferroni over channels inside), so each test gets ALPHA = FAMILY_ALPHA / (3 N_COMPARISONS) and
the chance that a correct engine fails ANY comparison of the module by noise is <= FAMILY_ALPHA
(union bound). The outlier and max-ratio checks have no level (fixed 8 sigma / 2x; never reached
by Cycles vs Cycles, docs/testing.md section 5).
"""

import os
import subprocess
import sys

import numpy as np
import pytest

import restir_addon  # noqa: F401  (required: an add-on that cannot load fails this module)
from tests.harness.cycles import render_seeds
from tests.harness.stats import Estimate, compare
from tests.scenes import SCENE_INFO, SCENES

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
K = 8                                        # renders per side (docs/testing.md)
_OFFSET = int(os.environ.get("RESTIR_VS_CYCLES_SEED_OFFSET", "0"))
SEEDS_CYCLES = tuple(range(1 + _OFFSET, 1 + K + _OFFSET))  # = selfcheck SEEDS_A (shared cache)
SEEDS_RESTIR = tuple(range(1001 + _OFFSET, 1001 + K + _OFFSET))
REL_TOL = 5e-3
ANALYTIC_REL_TOL = 1e-3
WORKER_TIMEOUT = 300

FAMILY_ALPHA = 0.01       # false-failure probability of the whole module (all scenes together)
LEVELLED_TESTS = 3        # tests per comparison that take compare()'s alpha

# Scenes where the engine is known not to match Cycles yet: name -> reason. The tests still run
# and report (non-strict xfail: XPASS once fixed); delete the entry when fixed.
KNOWN_MISMATCH = {}

# Hard gate by default (since 2026-12-13 08:40 every scene passes). Both engines are
# deterministic per seed, so a failure is reproducible; to tell a real mismatch from an unlucky
# draw (the module as a whole has a <= FAMILY_ALPHA false-failure rate), re-run with other seeds:
#   RESTIR_VS_CYCLES_SEED_OFFSET=5000 pytest tests/render/test_vs_cycles.py
# RESTIR_VS_CYCLES_STRICT=0 turns mismatches into XFAIL (with the full statistics) instead.
STRICT = os.environ.get("RESTIR_VS_CYCLES_STRICT", "1") not in ("", "0")


def _params(names):
    out = []
    for n in names:
        if n in KNOWN_MISMATCH:
            out.append(pytest.param(n, marks=pytest.mark.xfail(reason=KNOWN_MISMATCH[n],
                                                               strict=False)))
        else:
            out.append(n)
    return out


def _verdict(ok, msg):
    if ok:
        return
    if STRICT:
        pytest.fail(msg)
    pytest.xfail("non-strict vs-Cycles mismatch: " + msg)  # RESTIR_VS_CYCLES_STRICT=0


_RESTIR_CACHE = {}


def _restir_stack(name, spp, tmp_path):
    if (name, spp) in _RESTIR_CACHE:
        return _RESTIR_CACHE[(name, spp)]
    out = tmp_path / f"{name}.npz"
    cmd = [sys.executable, "-m", "tests.harness.render_worker", "--scene", name, "--engine",
           "RESTIR", "--spp", str(spp), "--seeds", ",".join(map(str, SEEDS_RESTIR)),
           "--out", str(out), "--mode", "REFERENCE"]
    p = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=WORKER_TIMEOUT)
    # Exit 3 (engine not registrable in the child) is a failure like any other, never a skip.
    assert p.returncode == 0, (f"RESTIR render of {name} failed (exit {p.returncode}):\n"
                               f"{p.stderr[-2000:]}")
    d = np.load(out)
    _RESTIR_CACHE[(name, spp)] = (d["stack"], d["seconds"])
    return _RESTIR_CACHE[(name, spp)]


def _cycles_stack(cache, name, spp):
    key = (name, spp, SEEDS_CYCLES)
    if key not in cache:
        cache[key], _ = render_seeds(SCENES[name](), "CYCLES", spp, SEEDS_CYCLES)
    return cache[key]


# Every comparison of the module, from the same lists that parametrize the tests: a new
# comparison test must add its list here (that is the family the level is divided by).
VS_CYCLES = list(SCENES)
ANALYTIC = [n for n in SCENES if SCENE_INFO[n].expected is not None]
N_COMPARISONS = len(VS_CYCLES) + len(ANALYTIC)
ALPHA = FAMILY_ALPHA / (LEVELLED_TESTS * N_COMPARISONS)


@pytest.mark.parametrize("name", _params(VS_CYCLES))
def test_restir_reference_matches_cycles(name, cycles_cache, tmp_path):
    spp = SCENE_INFO[name].spp
    rs, secs = _restir_stack(name, spp, tmp_path)
    cs = _cycles_stack(cycles_cache, name, spp)
    assert rs.shape == cs.shape, f"shape {rs.shape} vs Cycles {cs.shape}"
    ch = SCENE_INFO[name].channels
    if 3 not in ch:  # opaque film: alpha is exactly 1 everywhere in Cycles
        assert np.all(cs[..., 3] == 1.0)
        assert np.allclose(rs[..., 3], 1.0, atol=1e-6), "alpha must be 1 with an opaque film"
    r = compare(Estimate.from_stack(rs, ch), Estimate.from_stack(cs, ch), rel_tol=REL_TOL, alpha=ALPHA)
    _verdict(r.passed, f"{name}: RESTIR vs Cycles at alpha {ALPHA:.2g} per test (family "
                       f"{FAMILY_ALPHA} over {N_COMPARISONS}): {r.summary()} (RESTIR {np.median(secs):.2f} s)")


@pytest.mark.parametrize("name", _params(ANALYTIC))
def test_restir_reference_matches_closed_form(name, tmp_path):
    rs, _ = _restir_stack(name, SCENE_INFO[name].spp, tmp_path)
    sc = SCENES[name]()
    exp = SCENE_INFO[name].expected(sc)
    exact = Estimate.exact(np.repeat(exp[..., None], 3, axis=2))
    r = compare(Estimate.from_stack(rs), exact, rel_tol=ANALYTIC_REL_TOL, alpha=ALPHA)
    _verdict(r.passed, f"{name}: RESTIR vs closed form: {r.summary()}")
