#!/usr/bin/env bash
# Builds the libFuzzer targets (clang, ASan + UBSan) and runs each, one after the other, for SECONDS
# (default 30: the short CI run; pass more for a long one), starting from the seed corpora in
# tests/fuzz/corpus/ and from what earlier runs found.
#   tools/fuzz.sh [SECONDS] [TARGET...]         BUILD_DIR default build-fuzz
#   FUZZ_RUNS=10000000 tools/fuzz.sh 86400      a long run: each target stops after 10^7 executions
#                                               (or SECONDS, whichever comes first)
# New inputs go to BUILD_DIR/fuzz-corpus/<target>/ (the source tree is not touched); a crashing
# input is saved as BUILD_DIR/fuzz-artifacts/<target>-crash-*; copy it to
# tests/fuzz/regressions/<target>/ once fixed, and the ordinary suite replays it for good.
# A single allocation above 128 MB counts as a crash: inputs are a few KB, so that much memory
# means the input controls an allocation size (a memory amplification a client could use).
# Prints the executions, their rate and the corpus size per target; exits non-zero when any target
# found a crash. -reload=0: one job per target, so there is no other job's corpus to re-read (a
# long run would otherwise list and stat its growing corpus directory every second).
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-30}"
runs="${FUZZ_RUNS:--1}"
shift || true
targets=("$@")
if [[ ${#targets[@]} -eq 0 ]]; then
  targets=(fuzz_csv fuzz_model_file fuzz_http_request_decoding fuzz_track_token)
fi
build_dir="${BUILD_DIR:-build-fuzz}"
jobs="${JOBS:-$(nproc)}"
export CCACHE_BASEDIR="$PWD"
launcher=()
if command -v ccache >/dev/null 2>&1; then
  launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
fi

# -g1: line tables only, enough for a crash's stack (function, file, line) at half the object size.
debug_flags="-O2 -g1 -DNDEBUG"
CC="${CC:-clang}" CXX="${CXX:-clang++}" cmake -S . -B "$build_dir" -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="$debug_flags" -DCMAKE_C_FLAGS_RELWITHDEBINFO="$debug_flags" \
  -DFABLOC_BUILD_FUZZERS=ON -DFABLOC_BUILD_TESTS=OFF -DFABLOC_BUILD_BENCH=OFF "${launcher[@]}" >/dev/null
cmake --build "$build_dir" -j"$jobs" --target "${targets[@]}"

# An execution allocates a few MB at most, so a 16 MB quarantine still catches a use after free
# within it; ASan's default 256 MB makes every allocation touch pages released since, which cost
# the CSV target a third of its time in page faults.
export ASAN_OPTIONS="abort_on_error=1:detect_leaks=1:quarantine_size_mb=16"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
artifacts="$build_dir/fuzz-artifacts"
mkdir -p "$artifacts"
failed=0
summary=()
for target in "${targets[@]}"; do
  corpus="$build_dir/fuzz-corpus/$target"
  mkdir -p "$corpus"
  log="$build_dir/fuzz-$target.log"
  echo "== $target: ${seconds} s (log: $log)"
  status=0
  # The longest input worth mutating: the largest seed or regression input of the target.
  case "$target" in
    fuzz_csv) max_len=16384 ;;
    fuzz_model_file) max_len=8192 ;;
    *) max_len=4096 ;;
  esac
  "$build_dir/bin/$target" -max_total_time="$seconds" -runs="$runs" -max_len="$max_len" -reload=0 \
    -timeout=20 -rss_limit_mb=2560 -malloc_limit_mb=128 \
    -print_final_stats=1 -artifact_prefix="$artifacts/$target-" \
    "$corpus" "tests/fuzz/corpus/$target" "tests/fuzz/regressions/$target" >"$log" 2>&1 || status=$?
  execs="$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -1)"
  rate="$(sed -n 's/^stat::average_exec_per_sec: *//p' "$log" | tail -1)"
  cov="$(grep -o 'cov: [0-9]*' "$log" | tail -1 || true)"
  if [[ $status -ne 0 ]]; then
    failed=1
    summary+=("$target: FAILED (exit $status) after ${execs:-?} executions; see $log and $artifacts/")
    grep -m5 -E 'ERROR|contract violated|runtime error' "$log" || true
  else
    summary+=("$target: ${execs:-?} executions, ${rate:-?}/s, ${cov:-cov ?}, corpus $(ls "$corpus" | wc -l) inputs ($(du -sk "$corpus" | cut -f1) KB)")
  fi
done
echo "== fuzz summary (${seconds} s per target)"
printf '%s\n' "${summary[@]}"
exit $failed
