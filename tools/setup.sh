#!/usr/bin/env bash
# One-stop, idempotent setup: system packages, Embree 4 headers, the project virtualenv and the native
# module. Called by `make demo` and `make test`; safe to run again (each step is skipped when its result
# is already there). Every failure ends with "[setup] error: ..." and the way around it; the routes for
# no root, no apt, Ubuntu and another Python are in docs/install.md.
#
# Environment (all optional):
#   RESTIR_PYTHON=/path/to/python3.11   the interpreter for .venv (default: python3.11, then python3)
#   EMBREE4_INCLUDE_DIR=/dir            Embree 4 headers already on disk (dir/embree4/rtcore.h)
#   RESTIR_EMBREE_URLS="url ..."        where to fetch the pinned libembree-dev .deb (default below)
#   RESTIR_DEBIAN_KEYRING=/file.gpg     keyring for the apt route (default: Debian's)
#   RESTIR_SETUP_STOP_AFTER=packages|embree|python   stop after that step (used by tests/tools/test_setup_script.py)
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
DEPS="$ROOT/.deps"
VENV="$ROOT/.venv"
mkdir -p "$DEPS"
T0=$SECONDS

log() { printf '[setup %3ds] %s\n' "$((SECONDS - T0))" "$*"; }
# die "what failed" "how to get past it" ...: one error line, then one indented line per route.
die() {
  printf '[setup] error: %s\n' "$1" >&2
  shift
  for line in "$@"; do printf '[setup]   %s\n' "$line" >&2; done
  printf '[setup]   (details: docs/install.md)\n' >&2
  exit 1
}
have() { command -v "$1" >/dev/null 2>&1; }
stop_after() { [ "${RESTIR_SETUP_STOP_AFTER:-}" != "$1" ] || { log "stopping after step '$1' (RESTIR_SETUP_STOP_AFTER)"; exit 0; }; }

# --- 1. System packages --------------------------------------------------------------------------------
# Compiler, CMake, Python 3.11 headers and venv, GoogleTest for the C++ unit tests. Named by their
# python3.11-* names so that an apt system whose default python3 is another version says so clearly.
APT_PKGS="build-essential cmake pkg-config libgtest-dev python3.11-dev python3.11-venv"
if have dpkg-query; then
  missing=""
  for p in $APT_PKGS; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
  done
  if [ -n "$missing" ]; then
    have apt-get || die "Debian packages missing:$missing, and apt-get is not installed" \
      "install them with your package manager, then run this script again"
    if [ "$(id -u)" = 0 ]; then
      SUDO=()
    elif have sudo; then
      SUDO=(sudo)
    else
      die "Debian packages missing:$missing; installing them needs root, and this is user $(id -un 2>/dev/null || id -u) without sudo" \
        "ask an administrator, or as root run:  apt-get install -y$missing" \
        "(su -c 'apt-get install -y$missing' works where sudo is not installed, as on a default Debian 12)" \
        "then run this script again as yourself: the remaining steps need no root"
    fi
    log "apt-get install$missing ${SUDO[*]:+(through sudo)}"
    "${SUDO[@]}" apt-get update -qq || die "apt-get update failed" "check the network and the apt sources"
    DEBIAN_FRONTEND=noninteractive "${SUDO[@]}" apt-get install -y -qq $missing >/dev/null \
      || die "apt-get install$missing failed" \
        "on Ubuntu or another derivative whose default Python is not 3.11, python3.11-dev/-venv may not exist in" \
        "its archive: install Python 3.11 another way and set RESTIR_PYTHON (docs/install.md, 'Another Python')"
  fi
else
  # Not a Debian-like system: check the tools themselves and say what is missing.
  miss=()
  have c++ || have g++ || have clang++ || miss+=("a C++17 compiler (g++ or clang++)")
  have cmake || miss+=("CMake >= 3.18")
  have make || miss+=("make")
  gtest=""
  for d in /usr/include /usr/local/include /opt/homebrew/include; do [ -f "$d/gtest/gtest.h" ] && gtest=1; done
  [ -n "$gtest" ] || miss+=("GoogleTest headers (gtest/gtest.h; only for the C++ unit tests of make test)")
  if [ ${#miss[@]} -gt 0 ]; then
    die "no dpkg/apt on this system, and these build tools are missing: $(IFS=';'; echo "${miss[*]}")" \
      "Fedora/RHEL: dnf install gcc-c++ cmake make gtest-devel python3.11 python3.11-devel" \
      "Arch: pacman -S base-devel cmake gtest (Python 3.11: see docs/install.md)" \
      "openSUSE: zypper install gcc-c++ cmake make gtest python311 python311-devel" \
      "then run this script again"
  fi
fi
stop_after packages

# --- 2. Embree 4 headers ---------------------------------------------------------------------------------
# Debian bookworm only packages Embree 3. We take the Embree 4 *headers* from Debian trixie's
# libembree-dev and link against the libembree4.so.4 inside the bpy wheel, the library Blender loads
# (docs/embree.md). The .deb is pinned by SHA-256, so it can come from anywhere: apt with a private
# source list (nothing is added to the system), else a direct download (no keyring needed: the checksum
# is the check), first from Debian's pool, then from Debian's snapshot archive, which keeps every file
# ever published under its SHA-1 and so outlives the suite.
EMBREE_DEB_VERSION="4.3.3+dfsg-1"
EMBREE_DEB_FILE="libembree-dev_${EMBREE_DEB_VERSION}_amd64.deb"
EMBREE_DEB_SHA256="674a8b3d1a00612f46730da29f4cc146267b4917bbf0242113d0568429e78726"
EMBREE_DEB_SHA1="43987815fdc536407a9e6eddbb32f9086239995b"
EMBREE_URLS=${RESTIR_EMBREE_URLS:-"http://deb.debian.org/debian/pool/main/e/embree/${EMBREE_DEB_FILE/+/%2B} https://snapshot.debian.org/file/$EMBREE_DEB_SHA1"}
DEBIAN_KEYRING=${RESTIR_DEBIAN_KEYRING:-/usr/share/keyrings/debian-archive-keyring.gpg}
APTDIR="$DEPS/apt-trixie"
DEB="$APTDIR/$EMBREE_DEB_FILE"
BOOT_PY=$(command -v python3 || command -v python3.11 || true)

deb_ok() { [ -f "$DEB" ] && echo "$EMBREE_DEB_SHA256  $DEB" | sha256sum -c --quiet - >/dev/null 2>&1; }
fetch_apt() {
  have apt-get || { log "  no apt-get: skipping the apt route"; return 1; }
  [ -f "$DEBIAN_KEYRING" ] || {
    log "  Debian archive keyring $DEBIAN_KEYRING not found (Ubuntu?): skipping the apt route"; return 1; }
  mkdir -p "$APTDIR/lists/partial" "$APTDIR/cache/archives/partial" "$APTDIR/etc"
  cat > "$APTDIR/etc/trixie.sources" <<EOF
Types: deb
URIs: http://deb.debian.org/debian
Suites: trixie
Components: main
Signed-By: $DEBIAN_KEYRING
EOF
  local o=(-o "Dir::Etc::sourcelist=$APTDIR/etc/trixie.sources" -o "Dir::Etc::sourceparts=/nonexistent"
           -o "Dir::State::Lists=$APTDIR/lists" -o "Dir::Cache=$APTDIR/cache" -o "APT::Sandbox::User=root")
  apt-get "${o[@]}" update -qq && (cd "$APTDIR" && apt-get "${o[@]}" download "libembree-dev=$EMBREE_DEB_VERSION" -qq)
  local rc=$?
  rm -rf "$APTDIR/lists"
  return $rc
}
fetch_url() {
  local url=$1 out="$DEB.part"
  rm -f "$out"
  if have curl; then curl -fsSL --retry 2 --connect-timeout 20 -o "$out" "$url"
  elif have wget; then wget -q -T 20 -O "$out" "$url"
  elif [ -n "$BOOT_PY" ]; then
    "$BOOT_PY" -c 'import sys, urllib.request; urllib.request.urlretrieve(sys.argv[1], sys.argv[2])' "$url" "$out"
  else return 1; fi || { rm -f "$out"; return 1; }
  mv "$out" "$DEB"
}
# dpkg-deb where it exists; elsewhere the .deb's ar container and data.tar.* are read with Python.
extract_headers() {
  local x="$APTDIR/x"
  rm -rf "$x" && mkdir -p "$x"
  if have dpkg-deb; then
    dpkg-deb -x "$DEB" "$x"
  elif [ -n "$BOOT_PY" ]; then
    "$BOOT_PY" - "$DEB" "$x" <<'EOF'
import io, sys, tarfile
data = open(sys.argv[1], "rb").read()
assert data.startswith(b"!<arch>\n"), "not a .deb (ar) file"
pos = 8
while pos < len(data):
    name, size = data[pos:pos + 16].decode().strip().rstrip("/"), int(data[pos + 48:pos + 58])
    body = data[pos + 60:pos + 60 + size]
    if name.startswith("data.tar"):
        with tarfile.open(fileobj=io.BytesIO(body)) as t:
            t.extractall(sys.argv[2], members=[m for m in t.getmembers() if "usr/include/embree4" in m.name])
        break
    pos += 60 + size + (size & 1)
EOF
  else
    return 1
  fi
  [ -f "$x/usr/include/embree4/rtcore.h" ] || return 1
  mkdir -p "$DEPS/embree4/include"
  rm -rf "$DEPS/embree4/include/embree4"
  cp -r "$x/usr/include/embree4" "$DEPS/embree4/include/"
  rm -rf "$x"
}
embree_major() { sed -n 's/^#define RTC_VERSION_MAJOR \([0-9]*\).*/\1/p' "$1/embree4/rtcore_config.h" 2>/dev/null; }

if [ -n "${EMBREE4_INCLUDE_DIR:-}" ]; then
  [ -f "$EMBREE4_INCLUDE_DIR/embree4/rtcore.h" ] || die "EMBREE4_INCLUDE_DIR=$EMBREE4_INCLUDE_DIR has no embree4/rtcore.h" \
    "point it at the directory that contains embree4/, or unset it to download the pinned headers"
  EMBREE_INC=$EMBREE4_INCLUDE_DIR
elif [ -f "$DEPS/embree4/include/embree4/rtcore.h" ]; then
  EMBREE_INC="$DEPS/embree4/include"
else
  log "fetching Embree 4 headers (Debian libembree-dev $EMBREE_DEB_VERSION, SHA-256 pinned)"
  mkdir -p "$APTDIR"
  deb_ok && log "  using the .deb already in $APTDIR"
  if ! deb_ok; then rm -f "$DEB"; fetch_apt || true; fi
  deb_ok || rm -f "$DEB"
  for url in $EMBREE_URLS; do
    deb_ok && break
    log "  downloading $url"
    fetch_url "$url" || { log "  failed"; continue; }
    deb_ok || { log "  checksum mismatch, discarded"; rm -f "$DEB"; }
  done
  if deb_ok && extract_headers; then
    EMBREE_INC="$DEPS/embree4/include"
  elif [ "$(embree_major /usr/include)" = 4 ]; then
    # Another Embree 4.x (e.g. Ubuntu 24.04's libembree-dev): the ABI is stable within a major version.
    log "  the pinned .deb could not be had; using the system's Embree $(embree_major /usr/include).x headers in /usr/include"
    EMBREE_INC=/usr/include
  else
    die "could not get the Embree 4 headers (pinned $EMBREE_DEB_FILE, SHA-256 $EMBREE_DEB_SHA256)" \
      "download that file by any means and put it at $DEB (it is checked by SHA-256), or" \
      "install Embree 4 headers system-wide (Ubuntu 24.04: apt install libembree-dev; Fedora: dnf install embree-devel), or" \
      "set EMBREE4_INCLUDE_DIR to a directory holding embree4/rtcore.h (e.g. an Embree 4 release archive's include/)," \
      "then run this script again"
  fi
fi
echo "$EMBREE_INC" > "$DEPS/embree4-include-dir"
stop_after embree

# --- 3. Python virtualenv --------------------------------------------------------------------------------
# bpy 5.0.1 is published for CPython 3.11 only (Blender 5.0's embedded Python), so 3.11 it must be.
PY=""
found=""
if [ -n "${RESTIR_PYTHON:-}" ]; then
  have "$RESTIR_PYTHON" || die "RESTIR_PYTHON=$RESTIR_PYTHON is not an executable" "set it to a CPython 3.11 interpreter"
  cands=("$RESTIR_PYTHON")
else
  cands=(python3.11 python3)
fi
for c in "${cands[@]}"; do
  have "$c" || continue
  v=$("$c" -c 'import sys; print("%d.%d" % sys.version_info[:2])' 2>/dev/null || echo "?")
  found="$found $c=$v"
  [ "$v" = 3.11 ] && { PY=$(command -v "$c"); break; }
done
[ -n "$PY" ] || die "Python 3.11 is required (bpy 5.0.1 exists only for CPython 3.11); found:${found:- no python3 at all}" \
  "Debian 12: apt-get install python3.11-dev python3.11-venv (its default python3 is 3.11)" \
  "Ubuntu 24.04 / other: install 3.11 (deadsnakes PPA: python3.11-dev python3.11-venv; Fedora: dnf install python3.11-devel;" \
  "  or 'uv python install 3.11' / pyenv), then: RESTIR_PYTHON=/path/to/python3.11 bash tools/setup.sh"
[ -x "$VENV/bin/python" ] || "$PY" -c 'import ensurepip, venv' 2>/dev/null \
  || die "$PY cannot create virtualenvs (no ensurepip)" "Debian/Ubuntu: apt-get install python3.11-venv"
"$PY" -c 'import os, sys, sysconfig; sys.exit(not os.path.isfile(os.path.join(sysconfig.get_paths()["include"], "Python.h")))' \
  || die "$PY has no C headers (Python.h), needed to build the native module" \
    "Debian/Ubuntu: apt-get install python3.11-dev; Fedora: dnf install python3.11-devel"
stop_after python
if [ ! -x "$VENV/bin/python" ]; then
  log "creating virtualenv with $PY"
  "$PY" -m venv "$VENV"
fi
REQ_STAMP="$VENV/.requirements.sha"
req_sha=$(sha256sum requirements.txt | cut -d' ' -f1)
if [ "$(cat "$REQ_STAMP" 2>/dev/null)" != "$req_sha" ]; then
  log "installing Python packages (requirements.txt; bpy is the big one, the venv ends up about 1 GB)"
  "$VENV/bin/python" -m pip install -q --upgrade "pip>=24"
  "$VENV/bin/python" -m pip install -q -r requirements.txt
  echo "$req_sha" > "$REQ_STAMP"
fi

# --- 4. Native module ----------------------------------------------------------------------------------
# Rebuilt when any native source changed since the last build (scikit-build-core keeps the CMake
# build tree in build/, so a rebuild is incremental).
NATIVE_STAMP="$ROOT/build/.native.sha"
native_sha=$(find native -type f \( -name '*.h' -o -name '*.cpp' -o -name '*.txt' -o -name '*.toml' -o -name '*.cmake' \) \
             -print0 | sort -z | xargs -0 sha256sum | sha256sum | cut -d' ' -f1)
if [ "$(cat "$NATIVE_STAMP" 2>/dev/null)" != "$native_sha" ] || ! "$VENV/bin/python" -c 'import _restir_native' 2>/dev/null; then
  log "building the native module (a few minutes on 2 cores the first time)"
  EMBREE4_INCLUDE_DIR="$EMBREE_INC" "$VENV/bin/python" -m pip install -q --no-build-isolation \
      --no-deps --force-reinstall ./native
  mkdir -p build && echo "$native_sha" > "$NATIVE_STAMP"
fi
log "ready"
