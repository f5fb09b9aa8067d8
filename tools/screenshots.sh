#!/usr/bin/env bash
# Makes the README's pictures, docs/dashboard.png, docs/dashboard-replay.png and docs/eval-report.png: runs the browser test
# (tests/browser/dashboard_browser_test.mjs: the real server and `fabloc eval --report` on the
# bundled UJIIndoorLoc data, in headless Chromium) and copies its three screenshots into docs/.
# Builds first when build/ lacks the binaries. Usage: tools/screenshots.sh [DEST_DIR]
set -euo pipefail
cd "$(dirname "$0")/.."
dest="${1:-docs}"
build_dir="${BUILD_DIR:-build}"
if [[ ! -x "$build_dir/bin/fabloc-server" || ! -x "$build_dir/bin/fabloc" || ! -x "$build_dir/bin/split_by_user" ]]; then
  tools/install-deps.sh
  tools/build.sh -DFABLOC_BUILD_TESTS=ON
fi
node tests/browser/dashboard_browser_test.mjs --server "$build_dir/bin/fabloc-server" --cli "$build_dir/bin/fabloc" \
  --split "$build_dir/bin/split_by_user" --source "$PWD" --artifacts "$build_dir/test-artifacts" --screenshots "$dest"
echo "screenshots: $dest/dashboard.png $dest/dashboard-replay.png $dest/eval-report.png"
