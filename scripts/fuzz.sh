#!/usr/bin/env bash
# The parsers' fuzzers (tests/fuzz: libFuzzer with ASan and UBSan, built with clang in
# build/sanitize, the build scripts/sanitize.sh makes): each first replays its regression
# inputs (tests/fuzz/regressions/<target>, every crash found so far), then fuzzes for
# SECONDS from its seed corpus (written by make_corpus) and what earlier runs kept
# (build/sanitize/corpus/<target>). A crash, a leak, undefined behaviour or an unexpected
# exception fails the run and leaves the input in build/sanitize/crashes/. Targets run
# FUZZ_JOBS at a time (default: the number of cores); the table of the run is written to
# build/sanitize/fuzz-report.md, and its rows into fuzz-report-<SECONDS>s.md (the latest run of
# each target for that long).
#
# The Python importers' targets (tests/fuzz/python/importer_fuzz.py, atheris: pip install
# atheris) are named py_<target> and run the same way, with the Python in $PYTHON
# (default python3) and the mlr it imports.
#
# FUZZ_SEED fixes libFuzzer's random seed (scripts/test.sh sets 1, so that what CI
# tries is the same on every run, up to how many inputs the machine gets through).
#
#   scripts/fuzz.sh              # every target, 30 s each
#   scripts/fuzz.sh 600 model    # one target for 10 minutes
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-30}"
shift || true
build=build/sanitize
jobs="${FUZZ_JOBS:-$(nproc)}"
export CXX="${CXX:-clang++}" CC="${CC:-clang}"
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DMLR_BUILD_TESTS=ON -DMLR_UNITY_TESTS=ON -DMLR_BUILD_BENCH=OFF \
  -DMLR_BUILD_PYTHON=OFF -DMLR_BUILD_FUZZERS=ON -DMLR_SANITIZE=address,undefined >/dev/null
cmake --build "$build" -j "$(nproc)"
python="${PYTHON:-python3}"
importers=tests/fuzz/python/importer_fuzz.py
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  for f in tests/fuzz/*_fuzz.cpp; do t=$(basename "$f" _fuzz.cpp); targets+=("$t"); done
  mapfile -t listed < <("$python" "$importers" --list)
  [ ${#listed[@]} -gt 0 ] || { echo "fuzz.sh: $importers --list named no targets" >&2; exit 1; }
  for t in "${listed[@]}"; do targets+=("py_$t"); done
fi
seeds="$build/seeds"
rm -rf "$seeds" "$build/fuzz-rows"
"$build/tests/fuzz/make_corpus" "$seeds" >/dev/null
if printf '%s\n' "${targets[@]}" | grep -q '^py_'; then
  if ! "$python" -c "import atheris, mlr" 2>/dev/null; then
    echo "fuzz.sh: the py_ targets need atheris and mlr in $python (pip install atheris; pip install .)" >&2
    exit 1
  fi
  "$python" "$importers" --corpus "$seeds" --prefix py_ >/dev/null
fi
mkdir -p "$build/crashes" "$build/fuzz-rows"
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"

# one target: regressions, then SECONDS of fuzzing; its table row in fuzz-rows/<target>
fuzz_one() {
  local t="$1" corpus="$build/corpus/$1" log="$build/$1.log" binary
  # an input over `timeout` seconds is a finding; Python's are slower, and a busy machine
  # made a 0.25 s input take 11 s once
  local timeout=10
  if [[ "$t" == py_* ]]; then binary=("$python" "$importers" "${t#py_}"); timeout=30; else binary=("$build/tests/fuzz/$1_fuzz"); fi
  local regressions="tests/fuzz/regressions/$t" result=ok
  mkdir -p "$corpus"
  if [ -d "$regressions" ] && [ -n "$(ls -A "$regressions")" ]; then
    if ! "${binary[@]}" "$regressions"/* >"$build/$t-regressions.log" 2>&1; then
      echo "FAIL: $t regression"; tail -30 "$build/$t-regressions.log"
      printf '| %s | | | | | | REGRESSION FAILED (see %s) |\n' "$t" "$build/$t-regressions.log" > "$build/fuzz-rows/$t"
      return 1
    fi
  fi
  echo "== $t: fuzzing for $seconds s"
  if ! "${binary[@]}" "$corpus" "$seeds/$t" -max_total_time="$seconds" -rss_limit_mb=2048 -timeout="$timeout" \
      -print_final_stats=1 ${FUZZ_SEED:+-seed="$FUZZ_SEED"} -artifact_prefix="$build/crashes/$t-" >"$log" 2>&1; then
    result="CRASH (see $log)"
    grep -E "ERROR|SUMMARY|Test unit written" "$log" | head -5
  fi
  local line execs rate cov ft files
  line=$(grep -E "^#[0-9]+.*(DONE|pulse|NEW|REDUCE)" "$log" | tail -1)
  execs=$(grep -oE "stat::number_of_executed_units: *[0-9]+" "$log" | grep -oE "[0-9]+$" || echo "?")
  rate=$(grep -oE "stat::average_exec_per_sec: *[0-9]+" "$log" | grep -oE "[0-9]+$" || echo "?")
  cov=$(echo "$line" | grep -oE "cov: [0-9]+" | grep -oE "[0-9]+" || echo "?")
  ft=$(echo "$line" | grep -oE "ft: [0-9]+" | grep -oE "[0-9]+" || echo "?")
  files=$(ls "$corpus" | wc -l)
  printf '| %s | %s | %s | %s | %s | %s | %s |\n' "$t" "$execs" "$rate" "$files" "$cov" "$ft" "$result" \
    > "$build/fuzz-rows/$t"
  [ "$result" = ok ]
}
export -f fuzz_one
export build seconds seeds python importers

status=0
printf '%s\n' "${targets[@]}" | xargs -P "$jobs" -I{} bash -c 'fuzz_one "$@"' _ {} || status=1
today=$(date -u "+%Y-%m-%d %H:%M")
header='| target | seconds | ended (UTC) | executions | exec/s | corpus (files) | coverage (edges) | features | result |\n|---|---:|---|---:|---:|---:|---:|---:|---|\n'
{
  printf "$header"
  for t in "${targets[@]}"; do
    [ -f "$build/fuzz-rows/$t" ] && sed "s/^| $t |/| $t | $seconds | $today |/" "$build/fuzz-rows/$t"
  done
} > "$build/fuzz-report.md"
# kept by length too, a row per target (the latest run of each): scripts/reliability_report.py
# takes the longest into docs/reliability.md
by_length="$build/fuzz-report-${seconds}s.md"
{
  printf "$header"
  {
    grep -E '^\| [a-z0-9_]+ \| [0-9]' "$build/fuzz-report.md" || true
    if [ -f "$by_length" ]; then
      { grep -E '^\| [a-z0-9_]+ \| [0-9]' "$by_length" || true; } | while IFS= read -r row; do
        t=$(echo "$row" | cut -d'|' -f2 | tr -d ' ')
        printf '%s\n' "${targets[@]}" | grep -qx "$t" || echo "$row"
      done
    fi
  } | sort
} > "$by_length.new"
mv "$by_length.new" "$by_length"
cat "$build/fuzz-report.md"
exit $status
