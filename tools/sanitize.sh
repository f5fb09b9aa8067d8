#!/usr/bin/env bash
# Builds fabloc with sanitizers and runs the tests under them.
#   tools/sanitize.sh address   ASan + UBSan (gcc or clang), the whole suite   (BUILD_DIR default build-asan)
#   tools/sanitize.sh thread    TSan, the whole suite too (BUILD_DIR default build-tsan); slow on
#                               two cores, so CI does not run it
# Extra arguments go to ctest (e.g. -R Hostile). Servers the integration tests start are the
# sanitized binary too; a report makes them exit non-zero (halt_on_error) and the test fails.
# Uses ccache when present; set CC/CXX to choose the compiler.
set -euo pipefail
cd "$(dirname "$0")/.."
mode="${1:-address}"
shift || true
case "$mode" in
  address) sanitize="address,undefined"; default_dir=build-asan ;;
  thread) sanitize="thread"; default_dir=build-tsan ;;
  *) echo "usage: $0 address|thread [ctest arguments]" >&2; exit 2 ;;
esac
build_dir="${BUILD_DIR:-$default_dir}"
jobs="${JOBS:-$(nproc)}"
export CCACHE_BASEDIR="$PWD"
launcher=()
if command -v ccache >/dev/null 2>&1; then
  launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
fi

# -g1: line tables only, all a sanitizer's report needs (function, file, line); full debug
# information (-g) made the objects twice as large and this build's compiles about 1.7x as long.
debug_flags="-O2 -g1 -DNDEBUG"
cmake -S . -B "$build_dir" -DCMAKE_BUILD_TYPE=RelWithDebInfo -DFABLOC_SANITIZE="$sanitize" \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="$debug_flags" -DCMAKE_C_FLAGS_RELWITHDEBINFO="$debug_flags" \
  -DFABLOC_BUILD_BENCH=OFF -DFABLOC_BUILD_TESTS=ON "${launcher[@]}" >/dev/null
cmake --build "$build_dir" -j"$jobs"

supp="$PWD/tools/sanitizers"
export ASAN_OPTIONS="abort_on_error=1:detect_leaks=1:strict_string_checks=1:detect_stack_use_after_return=1"
export LSAN_OPTIONS="suppressions=$supp/lsan.supp:print_suppressions=0"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1:suppressions=$supp/ubsan.supp"
export TSAN_OPTIONS="halt_on_error=1:second_deadlock_stack=1:suppressions=$supp/tsan.supp"

ctest --test-dir "$build_dir" --output-on-failure -j"$jobs" --timeout 1800 "$@"
