#!/usr/bin/env bash
# make sanitize: the native core built with AddressSanitizer + UndefinedBehaviorSanitizer, its GoogleTest
# suite run on that build, then the module built the same way and the native pytest suites run against
# it. Recovery is off (halt_on_error, -fno-sanitize-recover), so any report aborts its process and fails
# the test or the stage (a report from a child process fails the test that runs it).
#
#   bash tools/run_sanitize.sh [pytest args]     default: tests/native (tests/restir: pass it explicitly)
#   RESTIR_SANITIZE_JOBS=N                        build/ctest parallelism (default 2)
#   RESTIR_SANITIZE_BUILD=DIR                     build tree (default build/asan)
#
# Flags: RESTIR_SANITIZE=ON (native/CMakeLists.txt: address, undefined, float-cast-overflow,
# float-divide-by-zero, no recovery) for the core, the bindings and the tests; nanobind's static library
# gets address,undefined through CMAKE_CXX_FLAGS. RelWithDebInfo adds -g for readable stacks but keeps
# NDEBUG and the core's -O3, so the code under test is the code that ships.
#
# Python is not built with ASan, so the ASan runtime has to be loaded first: LD_PRELOAD of gcc's
# libasan (and libubsan). Leak detection is off under Python (the interpreter and bpy keep their
# allocations until exit by design); the C++ test binary runs with it on. bpy imports and works under
# the preloaded runtime, so tests/native's Blender-process checks (test_embree_process.py) run too.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
BUILD="${RESTIR_SANITIZE_BUILD:-$ROOT/build/asan}"
JOBS="${RESTIR_SANITIZE_JOBS:-2}"
PY="$ROOT/.venv/bin/python"
T0=$SECONDS
step() { printf '[sanitize %4ds] %s\n' "$((SECONDS - T0))" "$*"; }
fail() { printf '[sanitize] error: %s\n' "$*" >&2; exit 1; }

if [ ! -x "$PY" ] || [ ! -f "$ROOT/.deps/embree4-include-dir" ]; then
  step "running tools/setup.sh first (venv with bpy for libembree4, Embree 4 headers)"
  bash "$ROOT/tools/setup.sh"
fi
EMBREE_INC="${EMBREE4_INCLUDE_DIR:-$(cat "$ROOT/.deps/embree4-include-dir")}"
command -v gcc >/dev/null || fail "gcc not found (the sanitizer runtimes are gcc's libasan/libubsan)"
LIBASAN=$(gcc -print-file-name=libasan.so)
LIBUBSAN=$(gcc -print-file-name=libubsan.so)
# -print-file-name echoes the bare name when the file does not exist.
[ -e "$LIBASAN" ] && [ -e "$LIBUBSAN" ] || fail "gcc's libasan.so / libubsan.so not found (Debian: apt-get install libasan8 libubsan1, which build-essential's gcc pulls in)"

# The sanitized build must not share compiler output with a plain one: its own tree, configured once.
GEN=()
if [ ! -f "$BUILD/CMakeCache.txt" ]; then
  if [ -x "$ROOT/.venv/bin/ninja" ]; then
    GEN=(-G Ninja -DCMAKE_MAKE_PROGRAM="$ROOT/.venv/bin/ninja")
  else
    GEN=(-G "Unix Makefiles")
  fi
fi
step "1/4 configuring $BUILD (ASan + UBSan)"
cmake -S native -B "$BUILD" "${GEN[@]}" \
  -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_FLAGS="-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined" \
  -DRESTIR_SANITIZE=ON -DRESTIR_BUILD_TESTS=ON -DRESTIR_BUILD_PYTHON=ON \
  -DPython_EXECUTABLE="$PY" -DEMBREE4_INCLUDE_DIR="$EMBREE_INC" >/dev/null

step "2/4 building restir_tests and _restir_native (a first build takes ~15 min of CPU)"
cmake --build "$BUILD" --target restir_tests _restir_native -j "$JOBS"
MOD=$(ls "$BUILD"/_restir_native*.so)
readelf -d "$MOD" | grep -q 'NEEDED.*libasan' || fail "$MOD is not linked to libasan (a stale plain build in $BUILD?)"
# The module's RUNPATH is $ORIGIN/bpy/lib (it is installed next to bpy): the same link as build/dev's.
ln -sfn "$("$PY" -c 'import importlib.util, os; print(os.path.dirname(importlib.util.find_spec("bpy").origin))')" "$BUILD/bpy"

UBSAN="print_stacktrace=1:halt_on_error=1"

step "3/4 GoogleTest suite under ASan + UBSan (leak detection on)"
rc=0
ASAN_OPTIONS="detect_leaks=1:halt_on_error=1:strict_string_checks=1:detect_stack_use_after_return=1:check_initialization_order=1" \
UBSAN_OPTIONS="$UBSAN" \
  ctest --test-dir "$BUILD" --output-on-failure -j "$JOBS" --timeout 900 || rc=$?
[ $rc -eq 0 ] || fail "restir_tests failed under the sanitizers (rc=$rc)"

step "4/4 pytest against the sanitized module ($MOD)"
export BLENDER_USER_RESOURCES="${BLENDER_USER_RESOURCES:-$ROOT/build/blender-user}"
mkdir -p "$BLENDER_USER_RESOURCES"
export LD_PRELOAD="$LIBASAN $LIBUBSAN${LD_PRELOAD:+ $LD_PRELOAD}"
# allocator_may_return_null: an oversized request must stay std::bad_alloc (the core reports it as an
# error), not become an ASan abort. PYTHONMALLOC=malloc puts Python's objects on ASan's heap too, so an
# overrun of a buffer the bindings read is caught.
export ASAN_OPTIONS="detect_leaks=0:halt_on_error=1:allocator_may_return_null=1:strict_string_checks=1"
export UBSAN_OPTIONS="$UBSAN"
export PYTHONMALLOC=malloc
export PYTHONPATH="$BUILD${PYTHONPATH:+:$PYTHONPATH}"
# The run is worthless if the installed (uninstrumented) module is imported instead.
"$PY" - "$MOD" <<'EOF' || fail "the sanitized module is not the one Python imports"
import os, sys
import _restir_native
got = os.path.realpath(_restir_native.__file__)
assert got == os.path.realpath(sys.argv[1]), f"_restir_native imported from {got}, expected {sys.argv[1]}"
EOF
if [ $# -eq 0 ]; then set -- tests/native; fi
rc=0
"$PY" -m pytest -q -p no:cacheprovider --basetemp="$BUILD/pytest" "$@" || rc=$?
# pytest exit code 5 = no tests collected: a failure here too.
[ $rc -eq 0 ] || fail "pytest failed under the sanitizers (rc=$rc)"
step "clean: no ASan/UBSan report, all tests passed"
