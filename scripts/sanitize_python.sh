#!/usr/bin/env bash
# The Python suite against the extension built with AddressSanitizer and
# UndefinedBehaviorSanitizer (clang, build/sanitize-python). Python itself is not
# instrumented: clang's shared ASan runtime is preloaded (LD_PRELOAD) so that every
# allocation, numpy's included, goes through it, and the tests' own `python -m mlr`
# children inherit it. Leak checking is off (CPython keeps its objects at exit); UBSan
# stops at its first report. Takes about three times the plain suite.
#
#   scripts/sanitize_python.sh                      # the whole suite
#   scripts/sanitize_python.sh -k recognizer        # extra arguments go to pytest
set -euo pipefail
cd "$(dirname "$0")/.."
build=build/sanitize-python
export CXX="${CXX:-clang++}" CC="${CC:-clang}"
python="${PYTHON:-python3}"
echo "== the extension under -fsanitize=address,undefined ($CXX), in $build"
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DMLR_BUILD_TESTS=OFF -DMLR_BUILD_BENCH=OFF \
  -DMLR_BUILD_PYTHON=ON -DMLR_SANITIZE=address,undefined -DCMAKE_SHARED_LINKER_FLAGS=-shared-libasan \
  -DCMAKE_MODULE_LINKER_FLAGS=-shared-libasan -DPython_EXECUTABLE="$(command -v "$python")" \
  -Dpybind11_DIR="$("$python" -m pybind11 --cmakedir)" >/dev/null
cmake --build "$build" -j "$(nproc)" --target _core
# the package as the tests import it: python/mlr with the instrumented extension
package="$build/package"
rm -rf "$package"
mkdir -p "$package"
cp -r python/mlr "$package/mlr"
rm -f "$package"/mlr/_core*.so
cp "$build"/python/_core*.so "$package/mlr/"
runtime="$("$CXX" -print-file-name=libclang_rt.asan-x86_64.so)"
[ -f "$runtime" ] || { echo "no shared ASan runtime at $runtime (Debian: libclang-rt-dev)" >&2; exit 1; }
export LD_PRELOAD="$runtime"
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=0:abort_on_error=1:detect_odr_violation=0}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
export PYTHONPATH="$PWD/$package${PYTHONPATH:+:$PYTHONPATH}"
"$python" -c 'import mlr, sys; print("mlr from", mlr.__file__, file=sys.stderr)'
# chromium and chromedriver abort with the ASan runtime preloaded: the browser tests of the
# teaching page are left out here (they test the page; the Python and C++ behind it run in
# the rest of the suite)
"$python" -m pytest tests/python -q -p no:cacheprovider --junitxml="$build/pytest.xml" \
  --ignore=tests/python/test_teach_browser.py \
  --deselect tests/python/test_bench.py::test_quick_teaching_page_benchmark_runs "$@"
