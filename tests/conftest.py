# Root pytest setup: the suite needs bpy and the native module, and without them it FAILS.
"""Every test directory depends on `bpy` (Blender as a Python module) or on `_restir_native` (the
compiled core), and a run without either used to pass by skipping whole directories. Now loading
this conftest fails (exit code 4, a usage error naming the missing module) before any test is
collected; per-directory conftests import what they need directly, so a module that goes missing
later is a collection error, never a skip. tests/harness/test_required_modules.py proves both.

The imports are tried in a child process, in the order Blender's process loads them (bpy first,
then the core, which binds to bpy's Embree): importing bpy here would fix Blender's user
resources and floating-point state for tests that set them up themselves (tests/addon/conftest.py).
"""

import os
import subprocess
import sys
import tempfile

import pytest

REQUIRED = ("bpy", "_restir_native")

_PROBE = r"""
import importlib, sys
bad = 0
for name in sys.argv[1:]:
    try:
        importlib.import_module(name)
    except BaseException as exc:  # an ImportError, or anything the module raised while loading
        print(f"{name}\t{type(exc).__name__}: {exc}".replace("\n", " "))
        bad = 1
sys.exit(bad)
"""

HINT = ("bpy comes from requirements.txt and the native module from the build; "
        "`bash tools/setup.sh` (or `make test`) installs and builds both")


def missing_modules(python=sys.executable, env=None):
    """[(module, error)] for the REQUIRED modules that cannot be imported by `python`."""
    env = dict(os.environ if env is None else env)
    # bpy writes into the user resources on import: keep the probe's away from $HOME.
    env.setdefault("BLENDER_USER_RESOURCES", tempfile.mkdtemp(prefix="restir-probe-user-"))
    p = subprocess.run([python, "-c", _PROBE, *REQUIRED], capture_output=True, text=True,
                       env=env, timeout=120)
    if p.returncode == 0:
        return []
    found = [tuple(line.split("\t", 1)) for line in p.stdout.splitlines() if "\t" in line]
    if not found:  # the interpreter died while importing (a crash in a shared library)
        return [(" or ".join(REQUIRED), f"the import probe exited {p.returncode}: {p.stderr.strip()[-500:]}")]
    return found


# At import, not in pytest_configure: pytest loads the conftests of the directories it was given
# before pytest_configure, and this one (their ancestor) first, so the check precedes them all.
_MISSING = missing_modules()
if _MISSING:
    _WHAT = "; ".join(f"required module '{n}' cannot be imported ({e})" for n, e in _MISSING)
    raise pytest.UsageError(f"RESTIR test suite: {_WHAT}. The suite fails instead of skipping "
                            f"without it: {HINT}.")


# A skipped test is a failed run: nothing in this suite may pass by skipping (a skip marker or
# pytest.skip() added later, an importorskip). xfail is not a skip (it reports as one internally,
# with `wasxfail` set) and deselection (-m "not slow", -k) never reaches the reports.
_SKIPPED = []


def pytest_runtest_logreport(report):
    if report.skipped and not hasattr(report, "wasxfail"):
        _SKIPPED.append(report.nodeid)


def pytest_sessionfinish(session, exitstatus):
    if _SKIPPED and exitstatus == 0:
        session.exitstatus = pytest.ExitCode.TESTS_FAILED


def pytest_terminal_summary(terminalreporter):
    if _SKIPPED:
        terminalreporter.write_line(
            f"RESTIR test suite: {len(_SKIPPED)} test(s) skipped, which fails the run (the suite "
            f"must not pass by skipping): " + ", ".join(_SKIPPED[:10]), red=True)
