#!/usr/bin/env bash
# Runs the whole default test suite: the C++ unit tests (ctest) and pytest (native, add-on and
# render comparisons). Slow checks are marked @pytest.mark.slow and run by the benchmark instead.
set -uo pipefail
cd "$(dirname "$0")/.."
export BLENDER_USER_RESOURCES="${BLENDER_USER_RESOURCES:-$PWD/build/blender-user}"
mkdir -p "$BLENDER_USER_RESOURCES" build
rc=0
if [ -x tools/run_cpp_tests.sh ] || [ -f tools/run_cpp_tests.sh ]; then
  bash tools/run_cpp_tests.sh || rc=1
fi
.venv/bin/python -m pytest -q -m "not slow" --basetemp=build/pytest tests "$@"
prc=$?
# pytest exit code 5 = no tests collected: that is a failure for us too.
[ $prc -ne 0 ] && rc=1
exit $rc
