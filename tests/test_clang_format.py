"""The native sources keep the layout of .clang-format: `clang-format --dry-run --Werror` (the
pinned PyPI clang-format of requirements.txt) reports no change for any file under native/src.
Reformat with `.venv/bin/clang-format -i FILE`."""
import pathlib
import shutil
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
SRC = ROOT / "native" / "src"


def _clang_format():
    # The virtualenv's own binary first (tools/setup.sh installs it), then one on PATH.
    local = pathlib.Path(sys.executable).parent / "clang-format"
    exe = str(local) if local.exists() else shutil.which("clang-format")
    assert exe, "clang-format is missing: run tools/setup.sh (requirements.txt pins it)"
    return exe


def test_native_sources_follow_clang_format():
    files = sorted(str(p) for p in SRC.rglob("*") if p.suffix in (".h", ".cpp"))
    assert len(files) > 50, files
    p = subprocess.run([_clang_format(), "--dry-run", "--Werror", "--style=file", *files], cwd=ROOT,
                       capture_output=True, text=True)
    wrong = sorted({line.split(":", 1)[0] for line in p.stderr.splitlines() if ": error:" in line})
    assert p.returncode == 0 and not wrong, (
        f"{len(wrong)} file(s) differ from .clang-format (reformat with clang-format -i):\n  "
        + "\n  ".join(wrong) + "\n" + p.stderr[-2000:])


def test_the_check_sees_a_misformatted_file(tmp_path):
    bad = tmp_path / "bad.cpp"
    bad.write_text("int  f( int x ){return x;}\n")
    (tmp_path / ".clang-format").write_text((ROOT / ".clang-format").read_text())
    p = subprocess.run([_clang_format(), "--dry-run", "--Werror", "--style=file", str(bad)], cwd=tmp_path,
                       capture_output=True, text=True)
    assert p.returncode != 0
