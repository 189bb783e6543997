#!/usr/bin/env bash
# The whole test suite: the C++ library with GoogleTest (ctest), its CMake package
# (find_package(mlr) from a separate project), the Python package with pytest (on every
# core, through pytest-xdist), then the C++ suite again under ASan and UBSan, and each
# parser's fuzzer for a short budget (MLR_FUZZ_SECONDS, default 15; docs/reliability.md).
# Both C++ builds compile the tests six files to a unit (MLR_UNITY_TESTS).
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=$(nproc)
# each phase says when it starts, so a slow one shows in CI's log
phase() { echo "== $1 (at $((SECONDS / 60)) min $((SECONDS % 60)) s)"; }

phase "C++: build and GoogleTest"
. scripts/compiler_cache.sh  # the library's objects come from pip's build where they match
cmake -S . -B build/cmake -DCMAKE_BUILD_TYPE=Release -DMLR_BUILD_TESTS=ON -DMLR_BUILD_BENCH=ON -DMLR_UNITY_TESTS=ON >/dev/null
cmake --build build/cmake -j "$jobs"
ctest --test-dir build/cmake --output-on-failure -j "$jobs"

phase "C++: install, then find_package(mlr) from another project"
rm -rf build/prefix build/consumer
cmake --install build/cmake --prefix build/prefix >/dev/null
cmake -S tests/cmake_consumer -B build/consumer -DCMAKE_PREFIX_PATH="$PWD/build/prefix" >/dev/null
cmake --build build/consumer -j "$jobs" >/dev/null
build/consumer/mlr_consumer

phase "Python: pytest"
# a worker a core, at most 8 (pytest-xdist): on 2 cores, 11 min instead of 14 in one process
python3 -m pytest tests/python -q -n "$(( jobs < 8 ? jobs : 8 ))"

phase "C++: the suite under AddressSanitizer and UndefinedBehaviorSanitizer (clang)"
scripts/sanitize.sh

phase "the parsers' fuzzers (C++ and the Python importers), ${MLR_FUZZ_SECONDS:-15} s each"
FUZZ_SEED="${FUZZ_SEED:-1}" scripts/fuzz.sh "${MLR_FUZZ_SECONDS:-15}"
phase "done"
