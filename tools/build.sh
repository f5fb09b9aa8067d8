#!/usr/bin/env bash
# Configures and builds fabloc (Release) into BUILD_DIR (default: build/). Extra arguments go to
# CMake's configure step, e.g. tools/build.sh -DFABLOC_BUILD_TESTS=OFF. Uses ccache when present.
set -euo pipefail
cd "$(dirname "$0")/.."
build_dir="${BUILD_DIR:-build}"
launcher=()
if command -v ccache >/dev/null 2>&1; then
  launcher=(-DCMAKE_CXX_COMPILER_LAUNCHER=ccache -DCMAKE_C_COMPILER_LAUNCHER=ccache)
fi
cmake -S . -B "$build_dir" -DCMAKE_BUILD_TYPE="${BUILD_TYPE:-Release}" "${launcher[@]}" "$@"
cmake --build "$build_dir" -j"$(nproc)"
