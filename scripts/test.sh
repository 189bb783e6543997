#!/usr/bin/env bash
# The whole test suite: the C++ library with GoogleTest (ctest), its CMake package
# (find_package(mlr) from a separate project), the Python package with pytest, then the
# C++ suite again under ASan and UBSan, and each parser's fuzzer for a short budget
# (MLR_FUZZ_SECONDS, default 15; docs/reliability.md).
set -euo pipefail
cd "$(dirname "$0")/.."
jobs=$(nproc)
# each phase says when it starts, so a slow one shows in CI's log
phase() { echo "== $1 (at $((SECONDS / 60)) min $((SECONDS % 60)) s)"; }

phase "C++: build and GoogleTest"
cmake -S . -B build/cmake -DCMAKE_BUILD_TYPE=Release -DMLR_BUILD_TESTS=ON -DMLR_BUILD_BENCH=ON >/dev/null
cmake --build build/cmake -j "$jobs"
ctest --test-dir build/cmake --output-on-failure -j "$jobs"

phase "C++: install, then find_package(mlr) from another project"
rm -rf build/prefix build/consumer
cmake --install build/cmake --prefix build/prefix >/dev/null
cmake -S tests/cmake_consumer -B build/consumer -DCMAKE_PREFIX_PATH="$PWD/build/prefix" >/dev/null
cmake --build build/consumer -j "$jobs" >/dev/null
build/consumer/mlr_consumer

phase "Python: pytest"
python3 -m pytest tests/python -q

phase "C++: the suite under AddressSanitizer and UndefinedBehaviorSanitizer (clang)"
scripts/sanitize.sh

phase "the parsers' fuzzers (C++ and the Python importers), ${MLR_FUZZ_SECONDS:-15} s each"
FUZZ_SEED="${FUZZ_SEED:-1}" scripts/fuzz.sh "${MLR_FUZZ_SECONDS:-15}"
phase "done"
