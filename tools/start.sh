#!/usr/bin/env bash
# Installs what is missing, builds, and starts fabloc-server in the foreground with the default
# site `ujiindoorloc` (trained from the bundled UJIIndoorLoc data on first start, then loaded from
# the model directory) on 127.0.0.1:8080 (HTTP) and 127.0.0.1:50051 (gRPC). Ctrl-C stops it.
# Extra arguments go to fabloc-server (see `build/bin/fabloc-server --help`).
set -euo pipefail
cd "$(dirname "$0")/.."
tools/install-deps.sh --build-only
tools/build.sh -DFABLOC_BUILD_TESTS=OFF -DFABLOC_BUILD_BENCH=OFF
model_dir="${FABLOC_MODEL_DIR:-$PWD/models}"
mkdir -p "$model_dir"
cat <<'USAGE'

fabloc-server is starting; the first start trains the default site (about a minute).
When `curl -s 127.0.0.1:8080/readyz` says ready, try:

  curl -s -X POST 127.0.0.1:8080/v1/sites/ujiindoorloc:localize \
    -H 'Content-Type: application/json' \
    -d '{"readings":[{"bssid":"WAP063","rssiDbm":-83},{"bssid":"WAP082","rssiDbm":-68},{"bssid":"WAP083","rssiDbm":-69},{"bssid":"WAP084","rssiDbm":-43},{"bssid":"WAP085","rssiDbm":-35},{"bssid":"WAP286","rssiDbm":-67},{"bssid":"WAP398","rssiDbm":-67}],"topK":3}'

USAGE
exec build/bin/fabloc-server --model-dir "$model_dir" "$@"
