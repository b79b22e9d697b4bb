#!/usr/bin/env bash
# Configures, builds and runs the native core's GoogleTest suite (target restir_tests, every
# native/src/restir/**/*_test.cpp) through ctest. CI reads ctest's closing "100% tests passed".
# Needs tools/setup.sh to have run (venv with bpy for libembree4, Embree 4 headers in .deps/).
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$(pwd)
BUILD="$ROOT/build/cpp"
JOBS="${RESTIR_TEST_JOBS:-2}"

if [ ! -x "$ROOT/.venv/bin/python" ] || [ ! -f "$ROOT/.deps/embree4/include/embree4/rtcore.h" ]; then
  echo "[cpp-tests] running tools/setup.sh first" >&2
  bash "$ROOT/tools/setup.sh"
fi

GEN=()
if [ ! -f "$BUILD/CMakeCache.txt" ]; then
  if [ -x "$ROOT/.venv/bin/ninja" ]; then
    GEN=(-G Ninja -DCMAKE_MAKE_PROGRAM="$ROOT/.venv/bin/ninja")
  else
    GEN=(-G "Unix Makefiles")
  fi
fi

cmake -S native -B "$BUILD" "${GEN[@]}" \
  -DRESTIR_BUILD_TESTS=ON \
  -DPython_EXECUTABLE="$ROOT/.venv/bin/python" \
  -DEMBREE4_INCLUDE_DIR="$ROOT/.deps/embree4/include" >/dev/null
cmake --build "$BUILD" --target restir_tests -j "$JOBS"
ctest --test-dir "$BUILD" --output-on-failure -j "$JOBS" --timeout 300 "$@"
