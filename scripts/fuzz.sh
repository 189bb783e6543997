#!/usr/bin/env bash
# The parsers' fuzzers (tests/fuzz: libFuzzer with ASan and UBSan, built with clang in
# build/sanitize, the build scripts/sanitize.sh makes): each first replays its regression
# inputs (tests/fuzz/regressions/<target>, every crash found so far), then fuzzes for
# SECONDS from its seed corpus (written by make_corpus) and what earlier runs kept
# (build/sanitize/corpus/<target>). A crash, a leak, undefined behaviour or an unexpected
# exception fails the run and leaves the input in build/sanitize/crashes/.
#
#   scripts/fuzz.sh              # every target, 30 s each
#   scripts/fuzz.sh 600 model    # one target for 10 minutes
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-30}"
shift || true
build=build/sanitize
export CXX="${CXX:-clang++}" CC="${CC:-clang}"
cmake -S . -B "$build" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DMLR_BUILD_TESTS=ON -DMLR_BUILD_BENCH=OFF \
  -DMLR_BUILD_PYTHON=OFF -DMLR_BUILD_FUZZERS=ON -DMLR_SANITIZE=address,undefined >/dev/null
cmake --build "$build" -j "$(nproc)"
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
  for f in tests/fuzz/*_fuzz.cpp; do t=$(basename "$f" _fuzz.cpp); targets+=("$t"); done
fi
seeds="$build/seeds"
rm -rf "$seeds"
"$build/tests/fuzz/make_corpus" "$seeds" >/dev/null
mkdir -p "$build/crashes"
export ASAN_OPTIONS="${ASAN_OPTIONS:-detect_leaks=1}"
export UBSAN_OPTIONS="${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}"
status=0
printf '| target | executions | exec/s | corpus (files) | coverage (edges) | features | result |\n|---|---:|---:|---:|---:|---:|---|\n' \
  > "$build/fuzz-report.md"
for t in "${targets[@]}"; do
  binary="$build/tests/fuzz/${t}_fuzz"
  corpus="$build/corpus/$t"
  mkdir -p "$corpus"
  regressions="tests/fuzz/regressions/$t"
  if [ -d "$regressions" ] && [ -n "$(ls -A "$regressions")" ]; then
    echo "== $t: replaying $(ls "$regressions" | wc -l) regression input(s)"
    "$binary" "$regressions"/* >"$build/$t-regressions.log" 2>&1 || { echo "FAIL: $t regression"; tail -30 "$build/$t-regressions.log"; status=1; continue; }
  fi
  echo "== $t: fuzzing for $seconds s"
  log="$build/$t.log"
  if "$binary" "$corpus" "$seeds/$t" -max_total_time="$seconds" -rss_limit_mb=2048 -timeout=10 -print_final_stats=1 \
      -artifact_prefix="$build/crashes/$t-" >"$log" 2>&1; then
    result=ok
  else
    result="CRASH (see $log)"
    status=1
    grep -E "ERROR|SUMMARY|Test unit written" "$log" | head -5
  fi
  line=$(grep -E "^#[0-9]+.*(DONE|pulse|NEW|REDUCE)" "$log" | tail -1)
  execs=$(grep -oE "stat::number_of_executed_units: *[0-9]+" "$log" | grep -oE "[0-9]+$" || echo "?")
  rate=$(grep -oE "stat::average_exec_per_sec: *[0-9]+" "$log" | grep -oE "[0-9]+$" || echo "?")
  cov=$(echo "$line" | grep -oE "cov: [0-9]+" | grep -oE "[0-9]+" || echo "?")
  ft=$(echo "$line" | grep -oE "ft: [0-9]+" | grep -oE "[0-9]+" || echo "?")
  files=$(ls "$corpus" | wc -l)
  printf '| %s | %s | %s | %s | %s | %s | %s |\n' "$t" "$execs" "$rate" "$files" "$cov" "$ft" "$result" >> "$build/fuzz-report.md"
done
cat "$build/fuzz-report.md"
exit $status
