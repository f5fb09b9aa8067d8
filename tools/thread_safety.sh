#!/usr/bin/env bash
# Clang's thread-safety analysis over the server: every server/*.cc is compiled syntax-only with
# -Wthread-safety -Werror=thread-safety, so a member declared GUARDED_BY(mu) that is touched
# without mu held (or a REQUIRES(mu) helper called without it) fails the run. Syntax-only keeps it
# to about a minute on two cores; it needs the generated proto headers of a configured build
# (BUILD_DIR, default build/, as tools/test.sh leaves it).
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir="${BUILD_DIR:-build}"
gen="$build_dir/proto/gen"
if [[ ! -f "$gen/fabloc/v1/localizer.pb.h" ]]; then
  echo "thread_safety.sh: $gen has no generated proto headers; build first (tools/build.sh)" >&2
  exit 2
fi
clang="${CLANG:-$(command -v clang++ || ls /usr/bin/clang++-* 2>/dev/null | sort -V | tail -1)}"
if [[ -z "$clang" ]]; then
  echo "thread_safety.sh: clang++ not found" >&2
  exit 2
fi
flags=(-std=c++20 -fsyntax-only -Wthread-safety -Werror=thread-safety -I. -I"$gen"
       -DCPPHTTPLIB_OPENSSL_SUPPORT -DCPPHTTPLIB_ZLIB_SUPPORT -DCPPHTTPLIB_BROTLI_SUPPORT
       -DSPDLOG_COMPILED_LIB -DSPDLOG_FMT_EXTERNAL -DSPDLOG_SHARED_LIB -DFMT_SHARED
       -DFABLOC_BUNDLED_DATA='""' -DFABLOC_VERSION='""' -I/usr/include/eigen3)
export clang
printf '%s\n' server/*.cc | xargs -P "${JOBS:-$(nproc)}" -I{} sh -c '"$clang" "$@" {} || exit 255' sh "${flags[@]}"
echo "thread-safety analysis: $(ls server/*.cc | wc -l) files, no warnings"
