# tools/setup.sh on machines unlike the project's: no root and no sudo, no apt, Ubuntu (no Debian
# keyring), another Python. Each case runs a temporary copy of the script (its .venv and .deps land in
# the temporary directory, the repository's are untouched) with a PATH that holds only the commands the
# case allows, and RESTIR_SETUP_STOP_AFTER so that no real install step runs: fake sudo/apt-get only
# record what they were asked, and a fake `id` plays a normal user.
import hashlib
import io
import os
import shutil
import subprocess
import tarfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
BASE_TOOLS = ["bash", "dirname", "mkdir", "cat", "sha256sum", "grep", "sed", "rm", "cp", "mv", "sort", "id"]
REAL_PY = "/usr/bin/python3.11" if os.path.exists("/usr/bin/python3.11") else shutil.which("python3.11")


def _fake(bindir, name, body):
    p = bindir / name
    p.write_text("#!/bin/bash\n" + body + "\n")
    p.chmod(0o755)


def make_case(tmp_path, tools=(), fakes=None):
    """A copy of the repository's setup.sh under tmp_path/repo and a bin dir with `tools` (real
    commands, symlinked) plus `fakes` {name: bash body}."""
    repo = tmp_path / "repo"
    (repo / "tools").mkdir(parents=True)
    shutil.copy(ROOT / "tools/setup.sh", repo / "tools/setup.sh")
    shutil.copy(ROOT / "requirements.txt", repo / "requirements.txt")
    bindir = tmp_path / "bin"
    bindir.mkdir()
    for t in [*BASE_TOOLS, *tools]:
        real = REAL_PY if t in ("python3", "python3.11") else shutil.which(t)
        assert real, t
        (bindir / t).symlink_to(real)
    for name, body in (fakes or {}).items():
        if (bindir / name).exists():
            (bindir / name).unlink()
        _fake(bindir, name, body)
    return repo, bindir


def run(repo, bindir, **env):
    e = {"PATH": str(bindir), "HOME": str(repo), "LANG": "C.UTF-8", **env}
    return subprocess.run([str(bindir / "bash"), str(repo / "tools/setup.sh")], capture_output=True, text=True,
                          timeout=120, env=e)


NOT_ROOT = {"id": 'case "$1" in -u) echo 1000;; -un) echo alice;; *) echo "uid=1000(alice)";; esac'}
NOTHING_INSTALLED = {"dpkg-query": "exit 1"}
APT_MUST_NOT_RUN = {"apt-get": 'echo "apt-get must not run here: $*" >&2; exit 99'}


def test_no_root_no_sudo_says_how_to_install(tmp_path):
    repo, bindir = make_case(tmp_path, fakes={**NOT_ROOT, **NOTHING_INSTALLED, **APT_MUST_NOT_RUN})
    p = run(repo, bindir)
    assert p.returncode == 1, (p.returncode, p.stdout, p.stderr)
    assert "[setup] error: Debian packages missing: build-essential cmake" in p.stderr
    assert "user alice without sudo" in p.stderr
    assert "su -c 'apt-get install -y build-essential" in p.stderr and "python3.11-venv" in p.stderr
    assert "must not run" not in p.stderr


def test_not_root_with_sudo_installs_through_sudo(tmp_path):
    calls = tmp_path / "sudo.log"
    repo, bindir = make_case(tmp_path, fakes={
        **NOT_ROOT, **NOTHING_INSTALLED, **APT_MUST_NOT_RUN,
        "sudo": f'echo "$*" >> {calls}'})
    p = run(repo, bindir, RESTIR_SETUP_STOP_AFTER="packages")
    assert p.returncode == 0, p.stdout + p.stderr
    lines = calls.read_text().splitlines()
    assert lines[0] == "apt-get update -qq"
    assert lines[1].startswith("apt-get install -y -qq build-essential") and "libgtest-dev" in lines[1]
    assert "(through sudo)" in p.stdout and "stopping after step 'packages'" in p.stdout


def test_no_apt_lists_missing_tools_and_other_package_managers(tmp_path):
    repo, bindir = make_case(tmp_path, tools=["c++", "make"])  # no dpkg, no apt, no cmake
    p = run(repo, bindir)
    assert p.returncode == 1, (p.returncode, p.stdout, p.stderr)
    assert "no dpkg/apt on this system" in p.stderr and "CMake >= 3.18" in p.stderr
    assert "C++17 compiler" not in p.stderr
    assert "dnf install" in p.stderr and "pacman -S" in p.stderr


@pytest.mark.skipif(not os.path.exists("/usr/include/gtest/gtest.h"), reason="needs GoogleTest headers")
def test_no_apt_with_the_tools_present_goes_on(tmp_path):
    repo, bindir = make_case(tmp_path, tools=["c++", "make", "cmake"])
    p = run(repo, bindir, RESTIR_SETUP_STOP_AFTER="packages")
    assert p.returncode == 0, p.stdout + p.stderr


def fake_embree_deb():
    """A .deb (ar container, data.tar.xz) holding usr/include/embree4/{rtcore.h,rtcore_config.h}."""
    tar_buf = io.BytesIO()
    with tarfile.open(fileobj=tar_buf, mode="w:xz") as t:
        for name, text in (("rtcore.h", "/* test */\n"), ("rtcore_config.h", "#define RTC_VERSION_MAJOR 4\n")):
            data = text.encode()
            info = tarfile.TarInfo("./usr/include/embree4/" + name)
            info.size = len(data)
            t.addfile(info, io.BytesIO(data))
    out = b"!<arch>\n"
    for name, body in ((b"debian-binary", b"2.0\n"), (b"data.tar.xz", tar_buf.getvalue())):
        out += name.ljust(16) + b"0".ljust(12) + b"0".ljust(6) + b"0".ljust(6) + b"100644".ljust(8) + \
            str(len(body)).encode().ljust(10) + b"`\n" + body + (b"\n" if len(body) % 2 else b"")
    return out


def pin(repo, deb_bytes):
    """Pin the temporary script copy to the test .deb's checksum."""
    s = (repo / "tools/setup.sh").read_text()
    line = next(x for x in s.splitlines() if x.startswith("EMBREE_DEB_SHA256="))
    (repo / "tools/setup.sh").write_text(s.replace(line, f'EMBREE_DEB_SHA256="{hashlib.sha256(deb_bytes).hexdigest()}"'))


@pytest.mark.skipif(os.path.exists("/usr/include/embree4/rtcore.h"), reason="system Embree 4 headers would be used")
def test_ubuntu_without_debian_keyring_downloads_the_pinned_deb(tmp_path):
    deb = fake_embree_deb()
    (tmp_path / "mirror.deb").write_bytes(deb)
    (tmp_path / "bad.deb").write_bytes(deb + b"tampered")
    # apt-get exists (as on Ubuntu) but must not be used without the keyring; no dpkg-deb either, so
    # the Python extractor runs.
    repo, bindir = make_case(tmp_path, tools=["dpkg-query", "curl", "python3"], fakes=APT_MUST_NOT_RUN)
    pin(repo, deb)
    urls = f"http://127.0.0.1:9/gone.deb file://{tmp_path}/bad.deb file://{tmp_path}/mirror.deb"
    p = run(repo, bindir, RESTIR_DEBIAN_KEYRING=str(tmp_path / "no-keyring.gpg"), RESTIR_EMBREE_URLS=urls,
            RESTIR_SETUP_STOP_AFTER="embree")
    assert p.returncode == 0, p.stdout + p.stderr
    assert "keyring" in p.stdout and "skipping the apt route" in p.stdout
    assert "gone.deb\n" in p.stdout and "failed" in p.stdout and "checksum mismatch, discarded" in p.stdout
    inc = repo / ".deps/embree4/include"
    assert (inc / "embree4/rtcore.h").read_text() == "/* test */\n"
    assert (repo / ".deps/embree4-include-dir").read_text().strip() == str(inc)
    assert "must not run" not in p.stderr


@pytest.mark.skipif(os.path.exists("/usr/include/embree4/rtcore.h"), reason="system Embree 4 headers would be used")
def test_no_source_for_the_headers_names_every_route(tmp_path):
    repo, bindir = make_case(tmp_path, tools=["dpkg-query", "curl", "python3"], fakes=APT_MUST_NOT_RUN)
    p = run(repo, bindir, RESTIR_DEBIAN_KEYRING=str(tmp_path / "none.gpg"),
            RESTIR_EMBREE_URLS="http://127.0.0.1:9/gone.deb", RESTIR_SETUP_STOP_AFTER="embree")
    assert p.returncode == 1, (p.returncode, p.stdout, p.stderr)
    assert "[setup] error: could not get the Embree 4 headers" in p.stderr
    for route in ("put it at", "EMBREE4_INCLUDE_DIR", "libembree-dev", "embree-devel"):
        assert route in p.stderr, route


def test_a_pre_placed_deb_needs_no_network(tmp_path):
    deb = fake_embree_deb()
    repo, bindir = make_case(tmp_path, tools=["dpkg-query", "python3"], fakes=APT_MUST_NOT_RUN)
    pin(repo, deb)
    (repo / ".deps/apt-trixie").mkdir(parents=True)
    (repo / ".deps/apt-trixie/libembree-dev_4.3.3+dfsg-1_amd64.deb").write_bytes(deb)
    p = run(repo, bindir, RESTIR_SETUP_STOP_AFTER="embree", RESTIR_EMBREE_URLS="http://127.0.0.1:9/unused")
    assert p.returncode == 0, p.stdout + p.stderr
    assert "using the .deb already in" in p.stdout and "downloading" not in p.stdout


@pytest.fixture
def headers(tmp_path):
    inc = tmp_path / "inc"
    (inc / "embree4").mkdir(parents=True)
    (inc / "embree4/rtcore.h").write_text("")
    return str(inc)


def test_another_python_is_named_with_the_way_to_3_11(tmp_path, headers):
    repo, bindir = make_case(tmp_path, tools=["dpkg-query"], fakes={
        "python3": 'case "$*" in *version_info*) echo 3.12;; *) exit 1;; esac'})
    p = run(repo, bindir, EMBREE4_INCLUDE_DIR=headers, RESTIR_SETUP_STOP_AFTER="python")
    assert p.returncode == 1, (p.returncode, p.stdout, p.stderr)
    assert "[setup] error: Python 3.11 is required" in p.stderr and "found: python3=3.12" in p.stderr
    assert "RESTIR_PYTHON=/path/to/python3.11" in p.stderr
    assert not (repo / ".venv").exists()


def test_restir_python_must_exist(tmp_path, headers):
    repo, bindir = make_case(tmp_path, tools=["dpkg-query"])
    p = run(repo, bindir, EMBREE4_INCLUDE_DIR=headers, RESTIR_PYTHON="/nonexistent/python3.11",
            RESTIR_SETUP_STOP_AFTER="python")
    assert p.returncode == 1 and "RESTIR_PYTHON=/nonexistent/python3.11 is not an executable" in p.stderr


@pytest.mark.skipif(REAL_PY is None, reason="needs a python3.11")
def test_python_3_11_with_venv_and_headers_passes(tmp_path, headers):
    repo, bindir = make_case(tmp_path, tools=["dpkg-query", "python3.11"])
    p = run(repo, bindir, EMBREE4_INCLUDE_DIR=headers, RESTIR_SETUP_STOP_AFTER="python")
    assert p.returncode == 0, p.stdout + p.stderr
    assert "stopping after step 'python'" in p.stdout and not (repo / ".venv").exists()
