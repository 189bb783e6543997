#!/usr/bin/env bash
# The C++ suite built with sanitizers and run by ctest. Default: AddressSanitizer and
# UndefinedBehaviorSanitizer with clang in build/sanitize (leaks are errors, UBSan stops
# at its first report; the same build holds the fuzzers of scripts/fuzz.sh);
# SANITIZE=thread for ThreadSanitizer in build/sanitize-thread.
#
#   scripts/sanitize.sh                    # ASan + UBSan, the whole GoogleTest suite
#   SANITIZE=thread scripts/sanitize.sh    # TSan
#   scripts/sanitize.sh -R Recognizer      # extra arguments go to ctest
# ctest's output is kept in the build folder's ctest.log.
set -euo pipefail
cd "$(dirname "$0")/.."
kind="${SANITIZE:-address,undefined}"
jobs=$(nproc)
export CXX="${CXX:-clang++}" CC="${CC:-clang}"
if [ "$kind" = "address,undefined" ]; then
  build=build/sanitize
  fuzzers=ON
else
  build="build/sanitize-${kind//,/-}"
  fuzzers=OFF
fi
echo "== C++ suite under -fsanitize=$kind ($CXX), in $build"
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DMLR_BUILD_TESTS=ON -DMLR_UNITY_TESTS=ON -DMLR_BUILD_BENCH=OFF \
  -DMLR_BUILD_PYTHON=OFF -DMLR_BUILD_FUZZERS="$fuzzers" -DMLR_SANITIZE="$kind" >/dev/null
cmake --build "$build" -j "$jobs"
# leaks are errors (but Mesa's own: tests/sanitizers/lsan.supp); UBSan and TSan reports fail the
# test (but those inside GDAL's and Mesa's own locking: tests/sanitizers/tsan.supp)
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1:strict_string_checks=1}"
export LSAN_OPTIONS="${LSAN_OPTIONS:-suppressions=$PWD/tests/sanitizers/lsan.supp}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
export TSAN_OPTIONS="${TSAN_OPTIONS:-halt_on_error=1:second_deadlock_stack=1:suppressions=$PWD/tests/sanitizers/tsan.supp}"
# the log is what scripts/reliability_report.py reads
ctest --test-dir "$build" --output-on-failure -j "$jobs" "$@" 2>&1 | tee "$build/ctest.log"
