#!/usr/bin/env bash
# Load figures, side by side from one run on this machine (client and servers share its cores):
#   nginx            a fixed JSON body from nginx (wrk): this machine's HTTP ceiling
#   /healthz         fabloc's HTTP stack alone (wrk)
#   HTTP localize    POST /v1/sites/ujiindoorloc:localize, scans of the bundled set as bodies (wrk)
#   gRPC localize    Localize with the same scans (`fabloc bench`)
#   gRPC health      grpc.health.v1.Health/Check (`fabloc bench --call health`): fabloc's gRPC
#                    stack alone
#   HTTP / gRPC localize at 80 %
#                    open loop (`fabloc bench --rate`): a fixed rate of 80 % of the closed-loop
#                    localize rows' requests/s of this run, each request timed from when it was
#                    due, so p99 is what a client sees at that load (the target: under 5 ms)
#   HTTP / gRPC batch LocalizeBatch of 100 scans a call (`fabloc bench --call batch`), in scans/s
#                    and server CPU per scan, against the single calls above
#   gRPC overload    open loop at twice the closed-loop gRPC rate: the server's memory after it
#                    shows that the calls it cannot answer yet wait on the client
#                    (--grpc-max-streams), not in the server
#   engine           the served model's default answer in process from two threads, no protocol
#                    (BUILD_DIR/bin/localize_bench's ServedThroughput on the model file the server
#                    serves): the most the localize rows could reach if the protocols cost nothing
# then the ratios HTTP localize / healthz and gRPC localize / health, the server's resident memory,
# and how many sets of engine scratch it holds (fabloc_engine_scratch_sets). Each fabloc row also
# gives the server's CPU time per request (user + system, from /proc/PID/stat over the run): on a
# shared machine requests/s follow whatever else runs, while CPU per request is the server's own
# cost. fabloc-server starts with the default site (the bundled UJIIndoorLoc set; trained on first
# start, then loaded from MODEL_DIR) and is measured once /readyz says 200.
#
# usage: tools/wrk/measure.sh [BUILD_DIR] [MODEL_DIR] [SECONDS] [CONNECTIONS] [SERVER FLAGS...]
#   e.g. ... build /tmp/models 10 16 --default-site-pzge 0.57 --default-site-pzgne 0.0032
#   (fixed detector parameters skip the tuning of the first start)
# FABLOC_CLI: the `fabloc` binary that drives gRPC (default BUILD_DIR/bin/fabloc).
# FABLOC_SERVER: the `fabloc-server` binary measured (default BUILD_DIR/bin/fabloc-server), e.g.
# one built before a change, for paired runs with the same load generator.
# FABLOC_MEASURE_PROFILE=1: also samples the server with `perf record --call-graph` during the
# HTTP and gRPC localize rows and prints where its CPU went, each sample counted for the code that
# caused it (tools/wrk/profile_split.py): the engine (all under SiteModel::Localize), fabloc's
# server code (JSON, the hand-off to the pool, metrics, ...), the HTTP or gRPC stack (with the
# kernel work each asks for), and the kernel's flat share, with fabloc's largest server functions.
# FABLOC_MEASURE_FLAMEGRAPHS=DIR (with FABLOC_MEASURE_PROFILE=1): also draws each profiled row's
# flame graph, DIR/<row>.svg (tools/wrk/flamegraph.py), coloured by the same split.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
build=${1:-build}
models=${2:-/tmp/fabloc-measure-models}
seconds=${3:-10}
connections=${4:-16}
shift $(( $# < 4 ? $# : 4 ))
cli=${FABLOC_CLI:-$build/bin/fabloc}
server=${FABLOC_SERVER:-$build/bin/fabloc-server}
work=$(mktemp -d /tmp/fabloc-measure-XXXXXX)
pids=()
cleanup() {
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
  rm -rf "$work"
}
trap cleanup EXIT

"$server" --grpc-addr 127.0.0.1:0 --http-addr 127.0.0.1:0 --model-dir "$models" \
  --http-threads $((connections + 8)) --ready-file "$work/ready.json" "$@" >"$work/server.log" 2>&1 &
pid=$!
pids+=("$pid")

# nginx-light from Debian, on a free loopback port, answering every request with a fixed body.
nginx_port=$(python3 -c "import socket; s=socket.socket(); s.bind(('127.0.0.1',0)); print(s.getsockname()[1])")
mkdir -p "$work/nginx"
cat >"$work/nginx/nginx.conf" <<EOF
daemon off;
worker_processes 1;
pid $work/nginx/nginx.pid;
error_log $work/nginx/error.log;
events { worker_connections 1024; }
http {
  access_log off;
  client_body_temp_path $work/nginx;
  proxy_temp_path $work/nginx;
  fastcgi_temp_path $work/nginx;
  uwsgi_temp_path $work/nginx;
  scgi_temp_path $work/nginx;
  server {
    listen 127.0.0.1:$nginx_port;
    default_type application/json;
    location / { return 200 '{"status":"ok"}'; }
  }
}
EOF
nginx -p "$work/nginx" -c "$work/nginx/nginx.conf" 2>"$work/nginx/start.log" &
pids+=("$!")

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

# "<requests/s> <p50 ms> <p99 ms>" from wrk --latency output (or fabloc bench --json).
wrk_figures() {
  python3 - "$1" <<'EOF'
import re, sys
text = open(sys.argv[1]).read()
def ms(label):
    m = re.search(r"^\s+%s\s+([\d.]+)(us|ms|s)\s*$" % label, text, re.M)
    v, unit = float(m.group(1)), m.group(2)
    return v / 1000 if unit == "us" else v * 1000 if unit == "s" else v
rps = float(re.search(r"Requests/sec:\s+([\d.]+)", text).group(1))
bad = re.search(r"non-2xx or 3xx responses: (\d+)|non-200 answers: ([1-9]\d*)", text)
print(f"{rps:.0f} {ms('50%'):.3f} {ms('99%'):.3f}" + (" errors" if bad else ""))
EOF
}
# For fabloc bench the rate is scans/s (= requests/s but for batches).
bench_figures() {
  python3 - "$1" <<'EOF'
import json, sys
r = json.load(open(sys.argv[1]))
l = r["latency_ms"]
print(f"{r['scans_per_second']:.0f} {l['p50']:.3f} {l['p99']:.3f}" + (" errors" if r["requests_failed"] else ""))
EOF
}

declare -A figures cpu_us
ticks_per_second=$(getconf CLK_TCK)
server_ticks() { awk '{print $14 + $15}' "/proc/$pid/stat"; }
# Server CPU microseconds per request between two tick counts, for `requests` requests.
cpu_per_request() {
  python3 -c "import sys; t0, t1, n, hz = map(float, sys.argv[1:]); print(f'{(t1 - t0) / hz * 1e6 / max(n, 1):.0f}')" \
    "$1" "$2" "$3" "$ticks_per_second"
}
run_wrk() {  # name url [lua script [script args...]]
  local name=$1 url=$2
  shift 2
  local script=()
  if [ $# -gt 0 ]; then
    script=(-s "$1")
    shift
  fi
  echo "== $name: wrk -t2 -c$connections -d${seconds}s $url"
  local before
  before=$(server_ticks)
  start_profile "$name"
  wrk -t2 -c"$connections" -d"${seconds}s" --latency "${script[@]}" "$url" -- "$@" >"$work/$name.txt"
  local after
  after=$(server_ticks)
  stop_profile
  figures[$name]=$(wrk_figures "$work/$name.txt")
  local total
  total=$(sed -n 's/^ *\([0-9]*\) requests in .*/\1/p' "$work/$name.txt")
  [ "$name" = nginx ] || cpu_us[$name]=$(cpu_per_request "$before" "$after" "${total:-0}")
}
run_bench() {  # name [bench flags...]: over gRPC unless the flags say --http; -c 4 unless given
  local name=$1
  shift
  local target=(--grpc "127.0.0.1:$grpc")
  case " $* " in *" --http "*) target=() ;; esac
  local count=(-c 4)
  case " $* " in *" -c "*) count=() ;; esac
  echo "== $name: fabloc bench ${count[*]} -d $seconds $*"
  local before
  before=$(server_ticks)
  start_profile "$name"
  "$cli" --json "${target[@]}" bench --site ujiindoorloc "${count[@]}" -d "$seconds" "$@" \
    >"$work/$name.json"
  local after
  after=$(server_ticks)
  stop_profile
  figures[$name]=$(bench_figures "$work/$name.json")
  # CPU per scan: each scan of a batch call counts.
  local total
  total=$(python3 -c "import json,sys; r=json.load(open(sys.argv[1])); print(round(r['scans_per_second'] * r['seconds']) + r['requests_failed'])" "$work/$name.json")
  cpu_us[$name]=$(cpu_per_request "$before" "$after" "$total")
}

# perf samples of the server during a localize row (FABLOC_MEASURE_PROFILE=1), one file per row.
profile_pid=
profiled=()
start_profile() {
  profile_pid=
  [ "${FABLOC_MEASURE_PROFILE:-0}" = 1 ] || return 0
  case $1 in *localize) ;; *) return 0 ;; esac
  perf record -q -F 499 --call-graph dwarf,8192 -p "$pid" -o "$work/$1.perf" >/dev/null 2>&1 &
  profile_pid=$!
  profiled+=("$1")
}
stop_profile() {
  [ -n "$profile_pid" ] || return 0
  kill -INT "$profile_pid" 2>/dev/null || true
  wait "$profile_pid" 2>/dev/null || true
  profile_pid=
}
# Where the server's CPU went during a profiled row, split by the code that caused each sample
# (tools/wrk/profile_split.py), with the row's server CPU per request (us) in microseconds too.
# The samples' stacks are written out once (FILE.txt), for this and for the flame graphs.
profile_summary() {
  perf script -i "$1" -F ip,sym,dso >"$1.txt" 2>/dev/null
  python3 "$here/profile_split.py" "${2:-}" <"$1.txt"
}

run_wrk nginx "http://127.0.0.1:$nginx_port/"
run_wrk healthz "http://127.0.0.1:$http/healthz"
run_wrk http_localize "http://127.0.0.1:$http" "$here/localize.lua" "$work/bodies.jsonl" ujiindoorloc
rss "after HTTP load"
run_bench grpc_localize
run_bench grpc_health --call health
rss "after gRPC load"
# Open loop at 80 % of what the closed loops reached in this run: the p99 a client sees there.
# A request rate: SHARE of the requests/s RATE, at least 1.
rate_at() { python3 -c "import sys; print(max(1, round(float(sys.argv[1]) * float(sys.argv[2]))))" "$1" "$2"; }
read -r http_rps _ <<<"${figures[http_localize]}"
read -r grpc_rps _ <<<"${figures[grpc_localize]}"
http_rate=$(rate_at 0.8 "$http_rps")
grpc_rate=$(rate_at 0.8 "$grpc_rps")
run_bench http_open --http "127.0.0.1:$http" -c "$connections" --rate "$http_rate"
run_bench grpc_open --rate "$grpc_rate"
# Batches of 100 scans, a few calls in flight: scans/s against the single calls' requests/s.
run_bench http_batch --http "127.0.0.1:$http" -c 4 --call batch --batch-size 100
run_bench grpc_batch --call batch --batch-size 100 --in-flight 8
rss "after batches"
# Open loop at twice the closed-loop gRPC rate, more than the server can answer: the calls beyond
# --grpc-max-streams a connection wait on the client, so the server's memory must stay put.
grpc_overload_rate=$(rate_at 2 "$grpc_rps")
run_bench grpc_overload --rate "$grpc_overload_rate"
rss "after the gRPC overload"
# The engine alone, with the server idle: its calls/s and CPU per call from two threads.
engine_bench=$build/bin/localize_bench
model_file=$(ls -t "$models"/ujiindoorloc/*.fabloc 2>/dev/null | head -n 1 || true)
if [ -x "$engine_bench" ] && [ -n "$model_file" ]; then
  echo "== engine: localize_bench --benchmark_filter=ServedThroughput/threads:2/ on $model_file"
  FABLOC_BENCH_MODEL=$model_file "$engine_bench" --benchmark_filter='ServedThroughput/threads:2/' \
    --benchmark_format=json >"$work/engine.json" 2>"$work/engine.log"
  read -r engine_rps engine_cpu <<<"$(python3 -c "import json,sys; b=json.load(open(sys.argv[1]))['benchmarks'][0]; print(f\"{b['localize_per_s']:.0f} {b['cpu_us_per_localize']:.0f}\")" "$work/engine.json")"
  figures[engine]="$engine_rps - -"
  cpu_us[engine]=$engine_cpu
else
  echo "== engine: skipped ($engine_bench or a model file in $models/ujiindoorloc missing)"
fi

echo
printf '%-16s %12s %9s %9s %18s\n' "what" "requests/s" "p50 ms" "p99 ms" "server CPU us/req"
for name in nginx healthz http_localize grpc_localize grpc_health http_open grpc_open http_batch grpc_batch grpc_overload engine; do
  [ -n "${figures[$name]:-}" ] || continue
  read -r rps p50 p99 note <<<"${figures[$name]}"
  case $name in
    http_open) note="open loop at $http_rate/s ${note:-}" ;;
    grpc_open) note="open loop at $grpc_rate/s ${note:-}" ;;
    grpc_overload) note="open loop at $grpc_overload_rate/s, twice the closed loop's: the latencies are its queue ${note:-}" ;;
    *_batch) note="scans/s and CPU per scan, 100 scans a call ${note:-}" ;;
    engine) note="in process, two threads, no protocol: calls/s and CPU per call" ;;
  esac
  printf '%-16s %12s %9s %9s %18s %s\n' "$name" "$rps" "$p50" "$p99" "${cpu_us[$name]:--}" "${note:-}"
done
ratio() { python3 -c "import sys; print(f'{float(sys.argv[1]) / float(sys.argv[2]):.2f}')" "$1" "$2"; }
read -r nginx_rps _ <<<"${figures[nginx]}"
read -r healthz_rps _ <<<"${figures[healthz]}"
read -r health_rps _ <<<"${figures[grpc_health]}"
read -r _ _ http_open_p99 _ <<<"${figures[http_open]}"
read -r _ _ grpc_open_p99 _ <<<"${figures[grpc_open]}"
read -r http_batch_sps _ <<<"${figures[http_batch]}"
read -r grpc_batch_sps _ <<<"${figures[grpc_batch]}"
echo "ratio HTTP localize / healthz:     $(ratio "$http_rps" "$healthz_rps")"
echo "ratio gRPC localize / gRPC health: $(ratio "$grpc_rps" "$health_rps")"
echo "ratio healthz / nginx:             $(ratio "$healthz_rps" "$nginx_rps")"
echo "server CPU per request, localize / stack alone: HTTP $(ratio "${cpu_us[http_localize]}" "${cpu_us[healthz]}"), gRPC $(ratio "${cpu_us[grpc_localize]}" "${cpu_us[grpc_health]}")"
echo "p99 at 80 % of the closed-loop load (open loop): HTTP $http_open_p99 ms at $http_rate/s, gRPC $grpc_open_p99 ms at $grpc_rate/s"
echo "batch scans/s / single localize requests/s: HTTP $(ratio "$http_batch_sps" "$http_rps"), gRPC $(ratio "$grpc_batch_sps" "$grpc_rps"); server CPU per scan, batch / single: HTTP $(ratio "${cpu_us[http_batch]}" "${cpu_us[http_localize]}"), gRPC $(ratio "${cpu_us[grpc_batch]}" "${cpu_us[grpc_localize]}")"
if [ -n "${figures[engine]:-}" ]; then
  echo "localize requests/s / the engine's own calls/s in process: HTTP $(ratio "$http_rps" "$engine_rps"), gRPC $(ratio "$grpc_rps" "$engine_rps")"
fi
echo "load average: $(cut -d' ' -f1-3 /proc/loadavg)"
for name in "${profiled[@]}"; do
  echo "profile of the server during $name (perf, user + kernel samples, by the code that caused them): $(profile_summary "$work/$name.perf" "${cpu_us[$name]}")"
  if [ -n "${FABLOC_MEASURE_FLAMEGRAPHS:-}" ]; then
    mkdir -p "$FABLOC_MEASURE_FLAMEGRAPHS"
    python3 "$here/flamegraph.py" "fabloc-server during $name, ${cpu_us[$name]} us of CPU a request" \
      <"$work/$name.perf.txt" >"$FABLOC_MEASURE_FLAMEGRAPHS/$name.svg"
    echo "flame graph: $FABLOC_MEASURE_FLAMEGRAPHS/$name.svg"
  fi
done
curl -s "http://127.0.0.1:$http/metrics" | grep -E '^fabloc_(rejected_total|site_model_bytes|engine_scratch_sets)' || true
