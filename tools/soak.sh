#!/usr/bin/env bash
# Soak: sustained, near-saturation localize traffic over both protocols at once, with a retrain of
# the site in the middle. wrk drives HTTP (tools/soak/localize.lua), `fabloc bench` drives gRPC;
# the site is the bundled UJIIndoorLoc set. Prints requests, errors, p50/p99 per protocol, the
# retrain's outcome, and the server's resident memory before, during (peak) and after.
#   tools/soak.sh [SECONDS]        default 60; BUILD_DIR default build (needs fabloc-server, fabloc)
# Knobs (environment): THREADS (server localize threads, default nproc), QUEUE (default 64),
# HTTP_CONNECTIONS (default 32), GRPC_IN_FLIGHT (default 32).
# Expected near saturation: HTTP 503 / gRPC RESOURCE_EXHAUSTED (overload answered at once). Any other
# error, a socket timeout (a hang), or a failed retrain makes the exit code 1.
set -euo pipefail
cd "$(dirname "$0")/.."
seconds="${1:-60}"
build_dir="${BUILD_DIR:-build}"
threads="${THREADS:-$(nproc)}"
queue="${QUEUE:-64}"
http_connections="${HTTP_CONNECTIONS:-32}"
grpc_in_flight="${GRPC_IN_FLIGHT:-32}"
site=ujiindoorloc
data="$PWD/data/ujiindoorloc-training.csv.gz"
server_bin="$build_dir/bin/fabloc-server"
cli_bin="$build_dir/bin/fabloc"
for tool in wrk python3 curl; do
  command -v "$tool" >/dev/null || { echo "soak: $tool is needed" >&2; exit 2; }
done
if [[ ! -x "$server_bin" || ! -x "$cli_bin" ]]; then
  cmake --build "$build_dir" -j"$(nproc)" --target fabloc-server fabloc
fi

work="$(mktemp -d /tmp/fabloc-soak-XXXXXX)"
server_pid=""
cleanup() {
  if [[ -n "$server_pid" ]] && kill -0 "$server_pid" 2>/dev/null; then
    kill -TERM "$server_pid" 2>/dev/null || true
    wait "$server_pid" 2>/dev/null || true
  fi
  rm -rf "$work"
}
trap cleanup EXIT

"$server_bin" --grpc-addr 127.0.0.1:0 --http-addr 127.0.0.1:0 --ready-file "$work/ready.json" \
  --model-dir "$work/models" --default-site "$site" --default-site-pzge 0.3135 \
  --default-site-pzgne 0.0004 --threads "$threads" --queue "$queue" --log-level warn \
  >"$work/server.log" 2>&1 &
server_pid=$!
for _ in $(seq 1 600); do [[ -s "$work/ready.json" ]] && break; sleep 0.1; done
read -r grpc_port http_port < <(python3 -c 'import json,sys; r=json.load(open(sys.argv[1])); print(r["grpc_port"], r["http_port"])' "$work/ready.json")
http="127.0.0.1:$http_port"
grpc="127.0.0.1:$grpc_port"
for _ in $(seq 1 600); do
  [[ "$(curl -s -o /dev/null -w '%{http_code}' "http://$http/readyz")" == 200 ]] && break
  sleep 0.5
done

rss_kb() { awk '/^VmRSS/ {print $2}' "/proc/$server_pid/status"; }
hwm_kb() { awk '/^VmHWM/ {print $2}' "/proc/$server_pid/status"; }
model_bytes() {
  curl -s "http://$http/v1/sites/$site" | python3 -c 'import json,sys; print(json.load(sys.stdin).get("memoryBytes", 0))'
}

# 2000 scans of the training set as localize bodies (wrk cycles through them).
python3 - "$data" "$work/bodies.jsonl" <<'PY'
import csv, gzip, json, random, sys
rows = list(csv.reader(gzip.open(sys.argv[1], "rt")))
header, rows = rows[0], rows[1:]
random.seed(7)
with open(sys.argv[2], "w") as out:
    for row in random.sample(rows, 2000):
        readings = [{"bssid": h, "rssiDbm": int(v)} for h, v in zip(header, row)
                    if h.startswith("WAP") and v != "100"]
        if readings:
            out.write(json.dumps({"readings": readings, "topK": 3}) + "\n")
PY

echo "== soak: ${seconds} s, server pid $server_pid ($threads localize threads, queue $queue)," \
     "HTTP $http_connections connections (wrk), gRPC $grpc_in_flight in flight (fabloc bench)"
# Warm up both paths so the 'before' memory includes thread stacks and connection buffers.
FABLOC_SOAK_BODIES="$work/bodies.jsonl" wrk -t2 -c"$http_connections" -d3s -s tools/soak/localize.lua \
  "http://$http/v1/sites/$site:localize" >/dev/null
"$cli_bin" --grpc "$grpc" bench --site "$site" --duration 3 --connections 2 --in-flight "$grpc_in_flight" \
  --scans "$data" >/dev/null
sleep 1
rss_before=$(rss_kb)
model_before=$(model_bytes)

FABLOC_SOAK_BODIES="$work/bodies.jsonl" wrk -t2 -c"$http_connections" -d"${seconds}s" --timeout 10s \
  --latency -s tools/soak/localize.lua "http://$http/v1/sites/$site:localize" >"$work/wrk.txt" 2>&1 &
wrk_pid=$!
"$cli_bin" --grpc "$grpc" --json bench --site "$site" --duration "$seconds" --warmup 0 --connections 2 \
  --in-flight "$grpc_in_flight" --scans "$data" >"$work/bench.json" 2>"$work/bench.err" &
bench_pid=$!

# The retrain, a third of the way in: the whole set again with another seed.
sleep "$(( seconds / 3 ))"
retrain_start=$(date +%s.%N)
retrain_status=0
"$cli_bin" --grpc "$grpc" --timeout 600 train --site "$site" "$data" --pzge 0.3135 --pzgne 0.0004 \
  --seed 2 -q >"$work/retrain.txt" 2>&1 || retrain_status=$?
retrain_seconds=$(python3 -c "import time; print(f'{time.time() - $retrain_start:.1f}')")
rss_peak_kb=0
while kill -0 "$wrk_pid" 2>/dev/null || kill -0 "$bench_pid" 2>/dev/null; do
  now=$(rss_kb); (( now > rss_peak_kb )) && rss_peak_kb=$now
  sleep 1
done
wait "$wrk_pid" || true
bench_status=0
wait "$bench_pid" || bench_status=$?
sleep 2
rss_after=$(rss_kb)
model_after=$(model_bytes)
version_after=$(curl -s "http://$http/v1/sites/$site" | python3 -c 'import json,sys; print(json.load(sys.stdin).get("modelVersion"))')

python3 - "$work/wrk.txt" "$work/bench.json" "$rss_before" "$rss_peak_kb" "$rss_after" "$(hwm_kb)" \
  "$model_before" "$model_after" "$retrain_status" "$retrain_seconds" "$version_after" "$seconds" \
  "$bench_status" <<'PY'
import json, sys
(wrk_file, bench_file, rss_before, rss_peak, rss_after, hwm, model_before, model_after,
 retrain_status, retrain_seconds, version_after, seconds, bench_status) = sys.argv[1:]
unexpected = 0
statuses, socket_errors, http_requests, lat = {}, [0, 0, 0, 0], 0, {}
for line in open(wrk_file):
    f = line.split()
    if line.startswith("soak-status"): statuses[int(f[1])] = int(f[2])
    elif line.startswith("soak-socket-errors"): socket_errors = [int(x) for x in f[1:5]]
    elif line.startswith("soak-requests"): http_requests = int(f[1])
    elif line.startswith("soak-latency-ms"): lat = {"p50": float(f[2]), "p99": float(f[4]), "max": float(f[6])}
http_ok = statuses.get(200, 0)
http_overload = statuses.get(503, 0)
http_other = sum(n for s, n in statuses.items() if s not in (200, 503))
unexpected += http_other + sum(socket_errors)
print(f"HTTP  (wrk):   {http_requests} requests in {seconds} s ({http_requests / float(seconds):.0f}/s): "
      f"{http_ok} ok, {http_overload} overload 503, {http_other} other errors {dict((s, n) for s, n in statuses.items() if s not in (200, 503))}, "
      f"socket errors connect/read/write/timeout {socket_errors}; latency ms p50 {lat.get('p50')} p99 {lat.get('p99')} max {lat.get('max')}")
try:
    b = json.load(open(bench_file))
    errors = b.get("errors_by_code", {})
    overload = errors.get("RESOURCE_EXHAUSTED", 0)
    other = sum(n for c, n in errors.items() if c != "RESOURCE_EXHAUSTED")
    unexpected += other
    total = b["requests_ok"] + b["requests_failed"]
    print(f"gRPC  (bench): {total} requests in {b['seconds']:.0f} s ({total / b['seconds']:.0f}/s): "
          f"{b['requests_ok']} ok, {overload} overload RESOURCE_EXHAUSTED, {other} other errors {errors}; "
          f"latency ms p50 {b['latency_ms']['p50']:.2f} p99 {b['latency_ms']['p99']:.2f} max {b['latency_ms']['max']:.2f}")
except Exception as e:  # the bench failed outright
    unexpected += 1
    print(f"gRPC  (bench): no result ({e}; exit {bench_status})")
ok = retrain_status == "0"
unexpected += 0 if ok else 1
print(f"retrain:       {'ok' if ok else 'FAILED (exit ' + retrain_status + ')'} in {retrain_seconds} s under load; now serving version {version_after}")
mb = lambda kb: f"{int(kb) / 1024:.1f} MB"
print(f"memory:        RSS before {mb(rss_before)}, peak during {mb(rss_peak)}, after {mb(rss_after)} "
      f"(growth {(int(rss_after) - int(rss_before)) / 1024:+.1f} MB; model {int(model_before) / 2**20:.1f} MB before, "
      f"{int(model_after) / 2**20:.1f} MB after; VmHWM {mb(hwm)})")
print(f"unexpected errors: {unexpected}")
sys.exit(1 if unexpected else 0)
PY
