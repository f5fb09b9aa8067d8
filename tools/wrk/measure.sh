#!/usr/bin/env bash
# Load figures for the closing note: starts fabloc-server with the default site (the bundled
# UJIIndoorLoc set; trained on first start, then loaded from MODEL_DIR), waits for /readyz, then
# measures localize over HTTP with wrk and over gRPC with `fabloc bench`, and samples the server's
# resident memory before and after each run. Client and server share the machine's cores.
#
# usage: tools/wrk/measure.sh [BUILD_DIR] [MODEL_DIR] [SECONDS] [CONNECTIONS] [SERVER FLAGS...]
#   e.g. ... build /tmp/models 20 16 --default-site-pzge 0.57 --default-site-pzgne 0.0032
#   (fixed detector parameters skip the tuning of the first start)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
build=${1:-build}
models=${2:-/tmp/fabloc-measure-models}
seconds=${3:-20}
connections=${4:-16}
shift $(( $# < 4 ? $# : 4 ))
work=$(mktemp -d /tmp/fabloc-measure-XXXXXX)

"$build/bin/fabloc-server" --grpc-addr 127.0.0.1:0 --http-addr 127.0.0.1:0 --model-dir "$models" \
  --http-threads $((connections + 8)) --ready-file "$work/ready.json" "$@" >"$work/server.log" 2>&1 &
pid=$!
trap 'kill "$pid" 2>/dev/null; wait "$pid" 2>/dev/null; rm -rf "$work"' EXIT

until [ -f "$work/ready.json" ]; do sleep 0.2; kill -0 "$pid"; done
http=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['http_port'])" "$work/ready.json")
grpc=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['grpc_port'])" "$work/ready.json")
start=$(date +%s)
until [ "$(curl -s -o /dev/null -w '%{http_code}' "http://127.0.0.1:$http/readyz")" = 200 ]; do
  sleep 1
  kill -0 "$pid"
done
echo "ready after $(( $(date +%s) - start )) s: $(curl -s "http://127.0.0.1:$http/v1/sites/ujiindoorloc")"
rss() { echo "server $1: $(grep -E 'VmRSS|VmHWM' "/proc/$pid/status" | tr -s ' \t' ' ' | tr '\n' ' ')"; }
rss "idle"

python3 "$here/make_localize_bodies.py" "$(dirname "$here")/../data/ujiindoorloc-training.csv.gz" 1000 \
  >"$work/bodies.jsonl"
echo "== HTTP: wrk -t2 -c$connections -d${seconds}s"
wrk -t2 -c"$connections" -d"${seconds}s" --latency -s "$here/localize.lua" "http://127.0.0.1:$http" \
  -- "$work/bodies.jsonl" ujiindoorloc
rss "after HTTP load"

echo "== gRPC: fabloc bench -c 4 -d $seconds"
"$build/bin/fabloc" --grpc "127.0.0.1:$grpc" bench --site ujiindoorloc -c 4 -d "$seconds"
rss "after gRPC load"
curl -s "http://127.0.0.1:$http/metrics" | grep -E '^fabloc_(rejected_total|site_model_bytes)'
