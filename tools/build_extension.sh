#!/usr/bin/env bash
# Builds the installable Blender extension dist/restir-<version>.zip: the manifest, the add-on package
# and the native core as a CPython 3.11 linux x86-64 wheel (Blender 4.2-5.0 embed 3.11; the manifest
# allows 5.0.x only). The wheel links to the libembree4.so.4 that Blender itself loads (docs/embree.md),
# so it bundles no Embree or TBB.
#
# Why a script and not `blender --command extension build` on the repository root: Blender's build puts
# every file at the same relative path in the zip and needs __init__.py at the top, while the add-on
# lives in restir_addon/, and the wheel has to be compiled first. So the script stages
# restir_addon/ + blender_manifest.toml + the wheel, then runs Blender's own validator and builder
# (blender_ext.py, shipped inside bpy) on the stage. See docs/install.md.
#
# The wheel's platform tag is measured, not assumed: manylinux_2_28_x86_64 only when the module's
# required glibc / libstdc++ symbol versions fit that policy, otherwise linux_x86_64.
#
#   RESTIR_SKIP_SETUP=1   do not run tools/setup.sh first (the venv and headers are already there)
set -euo pipefail
cd "$(dirname "$0")/.."
T0=$SECONDS
step() { printf '[build_extension %3ds] %s\n' "$((SECONDS - T0))" "$*"; }
fail() { printf '[build_extension] error: %s\n' "$*" >&2; exit 1; }

if [ "${RESTIR_SKIP_SETUP:-0}" != 1 ]; then
  step "1/5 tools/setup.sh (packages, Embree headers, .venv, native module; a fresh machine takes minutes)"
  bash tools/setup.sh
fi
PY=.venv/bin/python
[ -x "$PY" ] || fail ".venv is missing: run 'bash tools/setup.sh' (or unset RESTIR_SKIP_SETUP)"
STAGE=build/extension
LOG=build/extension-wheel.log
rm -rf "$STAGE" && mkdir -p "$STAGE/wheels" dist

# Compile output goes to a log; only ninja's [n/N] counter lines are echoed, so a first build
# (a few minutes on 2 cores) shows where it is, and an up-to-date tree prints nothing.
step "2/5 compiling the native wheel (log: $LOG)"
set +e
# tools/setup.sh records where it found the Embree 4 headers (downloaded or the system's).
EMBREE4_INCLUDE_DIR="${EMBREE4_INCLUDE_DIR:-$(cat .deps/embree4-include-dir 2>/dev/null || echo "$PWD/.deps/embree4/include")}" \
  "$PY" -m pip wheel -v --no-build-isolation --no-deps ./native -w "$STAGE/wheels" > "$LOG" 2>&1 &
pid=$!
tail -n +1 -F "$LOG" 2>/dev/null --pid=$pid | grep --line-buffered -oE '^ *\[[0-9]+/[0-9]+\] [A-Za-z ]+[^ ]*' \
  | sed -u -E 's#^ *(\[[0-9]+/[0-9]+\]) ([A-Za-z ]+) (.*/)?([^/]+)$#    \1 \2 \4#' &
wait $pid; rc=$?
wait  # the progress filter ends when tail sees the build process gone
set -e
[ $rc -eq 0 ] || { tail -40 "$LOG" >&2; fail "the native wheel did not build (rc=$rc, full log: $LOG)"; }
whl=$(cd "$STAGE/wheels" && ls restir_native-*.whl)

step "3/5 measuring the module's glibc / libstdc++ requirement"
so_dir=$(mktemp -d)
trap 'rm -rf "$so_dir"' EXIT
"$PY" -c "import sys, zipfile; z = zipfile.ZipFile(sys.argv[1]); \
[z.extract(n, sys.argv[2]) for n in z.namelist() if n.endswith('.so')]" "$STAGE/wheels/$whl" "$so_dir"
so=$(ls "$so_dir"/*.so)
command -v objdump >/dev/null || fail "objdump not found (Debian: apt-get install binutils)"
# No version of a family at all (GLIBCXX with libstdc++ linked in) is an empty answer, not a failure.
maxver() { { objdump -T "$so" | grep -oE "\($1_[0-9.]+\)" || true; } | tr -d '()' | sed "s/^$1_//" | sort -V | tail -1; }
glibc=$(maxver GLIBC); glibcxx=$(maxver GLIBCXX); cxxabi=$(maxver CXXABI)
le() { [ -z "$1" ] || [ "$(printf '%s\n%s\n' "$1" "$2" | sort -V | tail -1)" = "$2" ]; }
# manylinux_2_28 (RHEL 8 / GCC 8 runtime): GLIBC <= 2.28, GLIBCXX <= 3.4.25, CXXABI <= 1.3.11.
if le "$glibc" 2.28 && le "$glibcxx" 3.4.25 && le "$cxxabi" 1.3.11; then
  plat=manylinux_2_28_x86_64
else
  plat=linux_x86_64
fi
echo "    needs GLIBC_${glibc:-none} GLIBCXX_${glibcxx:-none} CXXABI_${cxxabi:-none} -> platform tag $plat"
if [ "$plat" != linux_x86_64 ]; then
  # Retag: new file name, the WHEEL file's Tag line and its RECORD entry (hash and size).
  whl=$("$PY" - "$STAGE/wheels/$whl" "$plat" <<'EOF'
import base64, hashlib, os, sys, zipfile
src, plat = sys.argv[1], sys.argv[2]
name = os.path.basename(src)
dst_name = name.replace("linux_x86_64", plat)
dst = os.path.join(os.path.dirname(src), dst_name)
zin = zipfile.ZipFile(src)
items = {i.filename: zin.read(i.filename) for i in zin.infolist()}
zin.close()
wheel_file = next(n for n in items if n.endswith(".dist-info/WHEEL"))
items[wheel_file] = items[wheel_file].replace(b"linux_x86_64", plat.encode())
data = items[wheel_file]
digest = base64.urlsafe_b64encode(hashlib.sha256(data).digest()).rstrip(b"=").decode()
record = next(n for n in items if n.endswith(".dist-info/RECORD"))
items[record] = "".join(
    f"{wheel_file},sha256={digest},{len(data)}\n" if line.split(",")[0] == wheel_file else line + "\n"
    for line in items[record].decode().splitlines()).encode()
with zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as z:
    for n, d in items.items():
        z.writestr(n, d)
os.remove(src)
print(dst_name)
EOF
)
fi

step "4/5 staging restir_addon/ + manifest + $whl"
cp -r restir_addon/. "$STAGE/"
find "$STAGE" -name __pycache__ -prune -exec rm -rf {} +
cp LICENSE "$STAGE/LICENSE"
# The manifest lists the bundled wheel; Blender installs it into its extension site-packages.
sed '/^wheels *=/d' blender_manifest.toml > "$STAGE/blender_manifest.toml"
printf '\nwheels = ["./wheels/%s"]\n' "$whl" >> "$STAGE/blender_manifest.toml"

step "5/5 Blender's extension validate + build"
BLENDER_EXT=$("$PY" -c "import importlib.util, os, bpy; d = os.path.dirname(importlib.util.find_spec('bpy').origin); print(os.path.join(d, bpy.app.version_string[:3], 'scripts/addons_core/bl_pkg/cli/blender_ext.py'))" 2>/dev/null | tail -1)
[ -f "$BLENDER_EXT" ] || fail "Blender's blender_ext.py not found inside bpy ($BLENDER_EXT)"
"$PY" "$BLENDER_EXT" validate "$STAGE"
"$PY" "$BLENDER_EXT" build --source-dir "$STAGE" --output-dir dist
step "done: $(ls dist/restir-*.zip | tail -1) ($(du -h "$(ls dist/restir-*.zip | tail -1)" | cut -f1))"
