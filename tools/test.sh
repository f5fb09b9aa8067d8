#!/usr/bin/env bash
# Installs what is missing, builds everything, and runs the whole test suite: the Release build's
# tests, clang's thread-safety analysis, the Kubernetes and container checks
# (tools/kubernetes-test.sh, tools/container-test.sh), the same suite under AddressSanitizer +
# UndefinedBehaviorSanitizer, and a short fuzz run.
# `.ci/run` calls this. Set FABLOC_QUICK=1 to run only the Release suite.
set -euo pipefail
cd "$(dirname "$0")/.."
export CCACHE_BASEDIR="$PWD"
tools/install-deps.sh
jobs="$(nproc)"

echo "== Release build and tests"
tools/build.sh -DFABLOC_BUILD_TESTS=ON -DFABLOC_BUILD_BENCH=ON  # start.sh may have turned them off
ctest --test-dir build --output-on-failure -j"$jobs" --timeout 900

if [[ "${FABLOC_QUICK:-0}" == "1" ]]; then
  exit 0
fi

echo "== Clang thread-safety analysis (syntax-only, -Werror=thread-safety)"
tools/thread_safety.sh

echo "== Kubernetes manifests, checked without a cluster"
tools/kubernetes-test.sh

echo "== Container image, container runs and compose under podman"
tools/container-test.sh

if [[ -x tools/sanitize.sh ]]; then
  echo "== AddressSanitizer + UndefinedBehaviorSanitizer build and tests"
  tools/sanitize.sh address
fi

if [[ -x tools/fuzz.sh ]]; then
  echo "== Short fuzz run"
  tools/fuzz.sh "${FABLOC_FUZZ_SECONDS:-20}"
fi
echo "== All tests passed"
