#!/usr/bin/env bash
# One-stop, idempotent setup: Debian packages, Embree 4 headers, the project virtualenv and the
# native module. Called by `make demo` and `make test`; safe to run again (each step is skipped
# when its result is already there). Works as root (CI) or with sudo.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
DEPS="$ROOT/.deps"
VENV="$ROOT/.venv"
mkdir -p "$DEPS"

log() { printf '[setup] %s\n' "$*"; }
as_root() { if [ "$(id -u)" = 0 ]; then "$@"; else sudo "$@"; fi; }

# --- 1. Debian packages -------------------------------------------------------------------------
# Compiler, CMake, Python headers/venv, GoogleTest for the C++ unit tests.
APT_PKGS="build-essential cmake pkg-config libgtest-dev python3-dev python3-venv"
missing=""
for p in $APT_PKGS; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing="$missing $p"
done
if [ -n "$missing" ]; then
  log "apt-get install$missing"
  as_root apt-get update -qq
  DEBIAN_FRONTEND=noninteractive as_root apt-get install -y -qq $missing >/dev/null
fi

# --- 2. Embree 4 headers -------------------------------------------------------------------------
# Debian bookworm only packages Embree 3. We take the Embree 4 *headers* from Debian trixie's
# libembree-dev (through apt with a private source list, nothing is added to the system) and link
# against the libembree4.so.4 that ships inside the bpy wheel, which is the same library Blender
# loads. See docs/embree.md for the reasons.
EMBREE_DEB_VERSION="4.3.3+dfsg-1"
EMBREE_DEB_SHA256="674a8b3d1a00612f46730da29f4cc146267b4917bbf0242113d0568429e78726"
EMBREE_INC="$DEPS/embree4/include"
if [ ! -f "$EMBREE_INC/embree4/rtcore.h" ]; then
  log "fetching Embree 4 headers (Debian trixie libembree-dev $EMBREE_DEB_VERSION)"
  APTDIR="$DEPS/apt-trixie"
  mkdir -p "$APTDIR/lists/partial" "$APTDIR/cache/archives/partial" "$APTDIR/etc"
  cat > "$APTDIR/etc/trixie.sources" <<EOF
Types: deb
URIs: http://deb.debian.org/debian
Suites: trixie
Components: main
Signed-By: /usr/share/keyrings/debian-archive-keyring.gpg
EOF
  APTO=(-o "Dir::Etc::sourcelist=$APTDIR/etc/trixie.sources" -o "Dir::Etc::sourceparts=/nonexistent"
        -o "Dir::State::Lists=$APTDIR/lists" -o "Dir::Cache=$APTDIR/cache"
        -o "APT::Sandbox::User=root")
  apt-get "${APTO[@]}" update -qq
  (cd "$APTDIR" && apt-get "${APTO[@]}" download "libembree-dev=$EMBREE_DEB_VERSION" -qq)
  deb=$(ls "$APTDIR"/libembree-dev_*.deb)
  echo "$EMBREE_DEB_SHA256  $deb" | sha256sum -c --quiet -
  rm -rf "$APTDIR/x" && dpkg-deb -x "$deb" "$APTDIR/x"
  mkdir -p "$EMBREE_INC"
  cp -r "$APTDIR/x/usr/include/embree4" "$EMBREE_INC/"
  rm -rf "$APTDIR/lists" "$APTDIR/x"
fi

# --- 3. Python virtualenv ------------------------------------------------------------------------
PY=""
for c in python3.11 python3; do
  if command -v "$c" >/dev/null && "$c" -c 'import sys; sys.exit(sys.version_info[:2] != (3, 11))'; then
    PY=$(command -v "$c"); break
  fi
done
[ -n "$PY" ] || { echo "[setup] Python 3.11 is required (bpy 5.0.1 is built for CPython 3.11)" >&2; exit 1; }
if [ ! -x "$VENV/bin/python" ]; then
  log "creating virtualenv with $PY"
  "$PY" -m venv "$VENV"
fi
REQ_STAMP="$VENV/.requirements.sha"
req_sha=$(sha256sum requirements.txt | cut -d' ' -f1)
if [ "$(cat "$REQ_STAMP" 2>/dev/null)" != "$req_sha" ]; then
  log "installing Python packages (requirements.txt)"
  "$VENV/bin/python" -m pip install -q --upgrade "pip>=24"
  "$VENV/bin/python" -m pip install -q -r requirements.txt
  echo "$req_sha" > "$REQ_STAMP"
fi

# --- 4. Native module ----------------------------------------------------------------------------
# Rebuilt when any native source changed since the last build (scikit-build-core keeps the CMake
# build tree in build/, so a rebuild is incremental).
NATIVE_STAMP="$ROOT/build/.native.sha"
native_sha=$(find native -type f \( -name '*.h' -o -name '*.cpp' -o -name '*.txt' -o -name '*.toml' -o -name '*.cmake' \) \
             -print0 | sort -z | xargs -0 sha256sum | sha256sum | cut -d' ' -f1)
if [ "$(cat "$NATIVE_STAMP" 2>/dev/null)" != "$native_sha" ] || ! "$VENV/bin/python" -c 'import _restir_native' 2>/dev/null; then
  log "building the native module"
  EMBREE4_INCLUDE_DIR="$EMBREE_INC" "$VENV/bin/python" -m pip install -q --no-build-isolation \
      --no-deps --force-reinstall ./native
  mkdir -p build && echo "$native_sha" > "$NATIVE_STAMP"
fi
log "ready"
