# The suite fails, never skips, when bpy or the native module cannot be imported.
"""Each case runs pytest in a child process whose `import <module>` raises ImportError: a
sitecustomize on PYTHONPATH puts a finder in front of sys.meta_path that refuses that one name
(nothing is uninstalled; the child's own import probe inherits the shim). The shim's message does
not name the module, so a message that names it comes from the suite.

- root: loading tests/conftest.py fails with a usage error naming the module, before the
  directory's own conftest is even loaded;
- restir / render: with --confcutdir the root conftest is left out, and the directory's own
  conftest still fails collection (it imports the module instead of skipping).

--collect-only keeps a child cheap even if the shim failed to block anything; a control run
without the shim must succeed, so the shim is what makes the others fail.
"""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

SHIM = textwrap.dedent("""
    import sys
    BLOCKED = {blocked!r}

    class _Refuse:
        def find_spec(self, name, path=None, target=None):
            if name == BLOCKED or name.startswith(BLOCKED + "."):
                raise ImportError("refused by the test's import shim")
            return None

    sys.meta_path.insert(0, _Refuse())
""")

# (module blocked, conftest scope, pytest target) -> what must happen
CASES = {
    "root-native": ("_restir_native", "root", "tests/render/test_analytic_formulas.py"),
    "root-bpy": ("bpy", "root", "tests/render/test_analytic_formulas.py"),
    "restir-native": ("_restir_native", "tests/restir", "tests/restir/test_passes.py"),
    "render-bpy": ("bpy", "tests/render", "tests/render/test_analytic_formulas.py"),
}


def _pytest(target, tmp_path, blocked=None, confcutdir=None):
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST_")}
    env["BLENDER_USER_RESOURCES"] = str(tmp_path / "blender-user")
    if blocked is not None:
        shim = tmp_path / "shim"
        shim.mkdir()
        (shim / "sitecustomize.py").write_text(SHIM.format(blocked=blocked))
        env["PYTHONPATH"] = os.pathsep.join([str(shim)] + [p for p in [env.get("PYTHONPATH")] if p])
    cmd = [sys.executable, "-m", "pytest", "-q", "--collect-only", "-p", "no:cacheprovider", target]
    if confcutdir is not None:
        cmd[4:4] = ["--confcutdir", str(ROOT / confcutdir)]
    return subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)


def test_control_run_without_shim_collects(tmp_path):
    p = _pytest(CASES["root-bpy"][2], tmp_path)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]


@pytest.mark.parametrize("case", list(CASES))
def test_missing_module_fails_the_run(case, tmp_path):
    blocked, scope, target = CASES[case]
    p = _pytest(target, tmp_path, blocked=blocked, confcutdir=None if scope == "root" else scope)
    out = p.stdout + p.stderr
    assert p.returncode not in (0, 5), f"{case}: pytest exited {p.returncode}:\n{out[-3000:]}"
    assert "skipped" not in out, out[-3000:]
    assert "refused by the test's import shim" in out, f"{case}: the shim did not act:\n{out[-3000:]}"
    if scope == "root":
        assert p.returncode == pytest.ExitCode.USAGE_ERROR, out[-3000:]
        assert f"required module '{blocked}' cannot be imported" in out, out[-3000:]
    else:
        # ImportError while loading the directory's conftest: names the module in the traceback.
        assert "while loading conftest" in out and f"import {blocked}" in out, out[-3000:]


def test_a_skipped_test_fails_the_run(tmp_path):
    """tests/conftest.py turns any skip into a failed run (xfail stays allowed)."""
    (tmp_path / "test_tiny.py").write_text(
        "import pytest\n"
        "def test_ok():\n    pass\n"
        "def test_skips():\n    pytest.skip('some reason')\n"
        "@pytest.mark.xfail(reason='known', strict=False)\n"
        "def test_xfails():\n    assert False\n")
    env = {k: v for k, v in os.environ.items() if not k.startswith("PYTEST_")}
    env["BLENDER_USER_RESOURCES"] = str(tmp_path / "blender-user")
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-p", "tests.conftest",
           "--rootdir", str(tmp_path), str(tmp_path / "test_tiny.py")]
    p = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    out = p.stdout + p.stderr
    assert p.returncode == pytest.ExitCode.TESTS_FAILED, f"exit {p.returncode}:\n{out[-3000:]}"
    assert "1 passed, 1 skipped, 1 xfailed" in out, out[-3000:]
    assert "test(s) skipped, which fails the run" in out and "test_skips" in out, out[-3000:]
    # Without the skip the same file passes: the xfail alone does not fail the run.
    (tmp_path / "test_tiny.py").write_text(
        "import pytest\n"
        "def test_ok():\n    pass\n"
        "@pytest.mark.xfail(reason='known', strict=False)\n"
        "def test_xfails():\n    assert False\n")
    p = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
