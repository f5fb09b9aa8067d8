#!/usr/bin/env bash
# The container test: builds the Dockerfile with podman and checks the image and the compose file
# for real. It installs podman (with runc, which works on hybrid cgroups where crun does not),
# makes the Debian base images when no registry serves them (tools/container-base-images.sh),
# builds with `--format docker` (so HEALTHCHECK is kept), and checks:
#   - the image: every library of the binaries resolves inside it (ldd), no compiler, OCI labels;
#   - a container run as Kubernetes runs it (read-only root, no capabilities, no privilege
#     escalation) with a read-only API key file and a named model volume: the server runs as
#     non-root, /healthz answers and the HEALTHCHECK reports healthy, /readyz turns 200 once the
#     default site has trained, localize answers over HTTP and over gRPC (the host's `fabloc`) with
#     the key and 401/UNAUTHENTICATED without it, and `podman stop` ends it with exit 0 within the
#     grace period;
#   - a second container on the same volume serves the stored model instead of training again;
#   - deploy/docker-compose.yml under podman-compose: both services answer, campus-b trains
#     through the API.
# Timed health checks need systemd, so the containers run theirs on demand (`podman healthcheck
# run`), with the image's own check.
# It reports the image size and the times to first ready with and without a stored model.
# Published ports are on 127.0.0.1 only. Containers, volumes and networks it made are removed on
# any exit. Where podman cannot run a container at all, it says why and exits 0 (skipped).
#
# Usage: tools/container-test.sh     (as root or with sudo; after the Release build, which gives
#                                     the host's build/bin/fabloc; run by tools/test.sh)
set -euo pipefail
cd "$(dirname "$0")/.."
repo="$PWD"
image=localhost/fabloc:test
compose_image=localhost/fabloc:latest   # what deploy/docker-compose.yml names
grace_seconds=45                        # the compose file's and the Deployment's grace period
run_id="fabloc-ct-$$"
passed=0

say() { echo "container-test: $*"; }
pass() {
  passed=$((passed + 1))
  echo "ok   $*"
}
fail() {
  echo "FAIL $*" >&2
  echo "container-test: FAILED after $passed passed checks: $*" >&2
  exit 1
}
skip() {
  say "SKIPPED: $*"
  echo "container-test: 0 passed, 0 failed, 1 skipped"
  exit 0
}

# podman without systemd reports each health-check timer it cannot set up; the checks run on
# demand here, so those lines are noise.
without_timer_noise() { grep -v 'unable to get systemd connection' >&2 || true; }
sudo_cmd=()
if [[ $(id -u) -ne 0 ]]; then
  sudo_cmd=(sudo)
  podman() { sudo podman "$@"; }
  podman-compose() { sudo podman-compose "$@"; }
fi

# --- Installing podman and its tools ---------------------------------------------------------
packages=(podman runc debootstrap podman-compose containernetworking-plugins
  golang-github-containernetworking-plugin-dnsname iptables curl openssl)
missing=()
for package in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed" || missing+=("$package")
done
if [[ ${#missing[@]} -gt 0 ]]; then
  say "installing ${missing[*]}"
  export DEBIAN_FRONTEND=noninteractive
  apt_options=(-o DPkg::Lock::Timeout=900 -q)
  if ! { "${sudo_cmd[@]}" apt-get "${apt_options[@]}" update >/dev/null &&
    "${sudo_cmd[@]}" apt-get "${apt_options[@]}" install -y --no-install-recommends "${missing[@]}" </dev/null >/dev/null; }; then
    skip "could not install ${missing[*]} from Debian"
  fi
fi

work_dir="$(mktemp -d /tmp/fabloc-container-test.XXXXXX)"
chmod 755 "$work_dir"
compose_file="$work_dir/compose/docker-compose.yml"
cleanup() {
  local status=$?
  if [[ -e "$compose_file" ]]; then
    podman-compose -p "$run_id" -f "$compose_file" down -v >/dev/null 2>&1 || true
  fi
  {
    podman ps -a --filter "label=fabloc-container-test=$run_id" -q | xargs -r podman rm -f -t 0
    podman volume ls --filter "label=fabloc-container-test=$run_id" -q | xargs -r podman volume rm -f
    podman volume ls -q | grep "^${run_id}" | xargs -r podman volume rm -f
    podman network ls -q | grep "^${run_id}" | xargs -r podman network rm -f
    podman pod ls -q --filter "name=${run_id}" | xargs -r podman pod rm -f
  } >/dev/null 2>&1 || true
  rm -rf "$work_dir"
  exit "$status"
}
trap cleanup EXIT
trap 'echo "container-test: FAILED: the command on line $LINENO exited $?" >&2' ERR

# Podman's defaults ask for more open files than this machine's hard limit allows, and crun
# refuses hybrid cgroups: every podman call here (podman-compose's too) uses runc and limits
# the machine grants.
nofile="$(ulimit -Hn)"
[[ "$nofile" == unlimited || "$nofile" -gt 1048576 ]] && nofile=1048576
nproc="$(ulimit -Hu)"
[[ "$nproc" == unlimited || "$nproc" -gt 4096 ]] && nproc=4096
export CONTAINERS_CONF="$work_dir/containers.conf"
cat >"$CONTAINERS_CONF" <<EOF
[containers]
default_ulimits = ["nofile=${nofile}:${nofile}", "nproc=${nproc}:${nproc}"]
[engine]
runtime = "runc"
EOF
run_options=(--runtime runc --ulimit "nofile=${nofile}:${nofile}" --ulimit "nproc=${nproc}:${nproc}")

# --- Can podman run a container at all? -------------------------------------------------------
# A throwaway image holding only the host's `true` and its libraries answers that in seconds,
# before any base image is built.
probe_root="$work_dir/probe"
mkdir -p "$probe_root/bin"
cp /bin/true "$probe_root/bin/true"
for library in $(ldd /bin/true | grep -o '/[^ ]*'); do
  mkdir -p "$probe_root$(dirname "$library")"
  cp -L "$library" "$probe_root$library"
done
if ! probe_error="$(tar -C "$probe_root" -c . | podman import -q - "localhost/${run_id}-probe" 2>&1 >/dev/null)"; then
  skip "podman cannot import an image: $probe_error"
fi
if ! probe_error="$(podman run --rm "${run_options[@]}" --network none --pull=never "localhost/${run_id}-probe" /bin/true 2>&1)"; then
  podman rmi -f "localhost/${run_id}-probe" >/dev/null 2>&1 || true
  skip "podman cannot run a container here: $probe_error"
fi
podman rmi -f "localhost/${run_id}-probe" >/dev/null 2>&1 || true
say "podman $(podman version --format '{{.Client.Version}}') runs containers (runtime runc, nofile $nofile, nproc $nproc)"

# --- Base images and the build ----------------------------------------------------------------
tools/container-base-images.sh || fail "could not make the Debian base images"

version="$(sed -n 's/^project(fabloc VERSION \([0-9.]*\).*/\1/p' CMakeLists.txt)"
revision="$(git rev-parse HEAD 2>/dev/null || echo unknown)"
source_url="$(git remote get-url origin 2>/dev/null || echo "file://$repo")"
echo "== Container: podman build --format docker -t $image (version $version, revision ${revision:0:12})"
build_started=$SECONDS
# The build's steps, cache hits and links as they happen; the whole log when it fails. The labels
# of this build go in as --label: podman reuses a cached LABEL layer even when its ARG changed.
build_status=0
podman build --format docker --pull=never "${run_options[@]}" -t "$image" -t "$compose_image" \
  --build-arg FABLOC_VERSION="$version" --label org.opencontainers.image.version="$version" \
  --label org.opencontainers.image.revision="$revision" --label org.opencontainers.image.source="$source_url" \
  . 2>&1 | tee "$work_dir/build.log" |
  { grep --line-buffered -E '^(\[[0-9]/[0-9]\] )?STEP |^--> Using cache|^\[ *[0-9]+%\] Linking|^COMMIT|ccache' || true; } ||
  build_status=$?
if [[ $build_status -ne 0 ]]; then
  tail -n 60 "$work_dir/build.log" >&2
  fail "podman build failed with status $build_status (the last lines of its log are above)"
fi
build_seconds=$((SECONDS - build_started))
image_size="$(podman image inspect --format '{{.Size}}' "$image")"
say "image built in ${build_seconds}s; size $(numfmt --to=iec "$image_size") ($image_size bytes)"

# --- The image --------------------------------------------------------------------------------
inspect() { podman image inspect --format "$1" "$image"; }
label() { inspect "{{index .Labels \"org.opencontainers.image.$1\"}}"; }
[[ "$(label version)" == "$version" ]] && pass "OCI label version is $version" || fail "OCI label version is '$(label version)', not $version"
[[ "$(label revision)" == "$revision" ]] && pass "OCI label revision is $revision" || fail "OCI label revision is '$(label revision)'"
[[ -n "$(label source)" && "$(label source)" != unknown ]] && pass "OCI label source is $(label source)" || fail "OCI label source is missing"
[[ -n "$(label licenses)" ]] && pass "OCI label licenses is $(label licenses)" || fail "OCI label licenses is missing"
[[ "$(inspect '{{.Config.User}}')" == fabloc ]] && pass "the image's user is fabloc" || fail "the image's user is '$(inspect '{{.Config.User}}')'"
healthcheck="$(inspect '{{json .HealthCheck}}')"
[[ "$healthcheck" == *healthz* ]] && pass "the image keeps its HEALTHCHECK (on /healthz)" || fail "the image has no HEALTHCHECK on /healthz: $healthcheck"

in_image() { podman run --rm "${run_options[@]}" --pull=never --network none --no-healthcheck --entrypoint "$1" "$image" "${@:2}"; }
echo "== Container: shared libraries of the binaries, resolved inside the image"
for binary in /usr/local/bin/fabloc-server /usr/local/bin/fabloc; do
  ldd_out="$(in_image ldd "$binary")" || fail "ldd $binary failed inside the image"
  echo "$binary:"
  echo "$ldd_out"
  if grep -q 'not found' <<<"$ldd_out"; then
    fail "libraries of $binary do not resolve in the image: $(grep 'not found' <<<"$ldd_out" | tr -s ' \t' ' ')"
  fi
  pass "every library of $binary resolves in the image ($(grep -c '=>' <<<"$ldd_out") libraries)"
done
in_image /usr/local/bin/fabloc-server --help >/dev/null || fail "fabloc-server --help fails inside the image"
pass "fabloc-server runs inside the image"
compilers="$(in_image bash -c 'for tool in cc gcc g++ c++ clang cpp ld as make cmake; do command -v $tool; done; true')"
[[ -z "$compilers" ]] && pass "no compiler or build tool in the image" || fail "the image holds build tools: $compilers"
packages_in_image="$(in_image dpkg-query -W -f '${Package}\n' | wc -l)"
say "the runtime image holds $packages_in_image Debian packages"

# --- Test data and keys -----------------------------------------------------------------------
token="$(openssl rand -hex 24)"
printf '{"keys": [{"name": "container-test", "sha256": "%s", "scope": "admin", "sites": ["*"]}]}\n' \
  "$(printf %s "$token" | sha256sum | cut -d' ' -f1)" >"$work_dir/api-keys.json"
chmod 644 "$work_dir/api-keys.json"
# A small site from the bundled data, so that the test trains for real (tuning included) in
# seconds: the first 1500 scans of UJIIndoorLoc.
zcat data/ujiindoorloc-training.csv.gz | awk 'NR <= 1501' >"$work_dir/site.csv"
chmod 644 "$work_dir/site.csv"
# One scan of it as readings: BSSID=RSSI for the access points it heard (100 = not heard).
readings=()
while IFS= read -r reading; do readings+=("$reading"); done < <(
  awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) name[i] = $i; next }
           NR == 2 { for (i = 1; i <= NF; i++) if (name[i] ~ /^WAP/ && $i != 100) print name[i] "=" $i; exit }' \
    "$work_dir/site.csv")
[[ ${#readings[@]} -gt 0 ]] || fail "no reading in the first scan of the test site"
json_readings="$(printf '%s\n' "${readings[@]}" | awk -F= '{ printf "%s{\"bssid\":\"%s\",\"rssiDbm\":%s}", (NR > 1 ? "," : ""), $1, $2 }')"
fabloc_cli="$repo/build/bin/fabloc"
[[ -x "$fabloc_cli" ]] || fail "$fabloc_cli is missing: run tools/build.sh first"

host_port() { podman port "$1" "$2" | head -n1 | sed 's/.*://'; }
http_code() { curl -s -o /dev/null -w '%{http_code}' --max-time 5 "$@" || true; }
wait_for_code() {  # URL CODE SECONDS CONTAINER: waits until URL answers CODE
  local deadline=$((SECONDS + $3))
  while [[ "$(http_code "$1")" != "$2" ]]; do
    if [[ "$(podman inspect --format '{{.State.Running}}' "$4")" != true ]]; then
      podman logs --tail 30 "$4" >&2 || true
      fail "container $4 stopped while waiting for $1 to answer $2"
    fi
    if ((SECONDS > deadline)); then
      podman logs --tail 30 "$4" >&2 || true
      fail "$1 did not answer $2 within $3 s"
    fi
    sleep 0.2
  done
}

volume="${run_id}-models"
podman volume create --label "fabloc-container-test=$run_id" "$volume" >/dev/null
start_server() {  # NAME: starts the image as Kubernetes runs it; sets http_port and grpc_port
  podman run -d --name "$1" --label "fabloc-container-test=$run_id" "${run_options[@]}" --pull=never \
    --read-only --read-only-tmpfs=false --cap-drop ALL --security-opt no-new-privileges \
    --stop-timeout "$grace_seconds" --health-interval disable \
    -p 127.0.0.1::8080 -p 127.0.0.1::50051 \
    -v "$volume:/var/lib/fabloc/models" \
    -v "$work_dir/api-keys.json:/etc/fabloc/api-keys.json:ro" \
    -v "$work_dir/site.csv:/srv/site.csv:ro" \
    -e FABLOC_API_KEYS=/etc/fabloc/api-keys.json -e FABLOC_DEFAULT_SITE_CSV=/srv/site.csv \
    "$image" 2> >(without_timer_noise) >/dev/null || fail "podman run $1 failed"
  http_port="$(host_port "$1" 8080)"
  grpc_port="$(host_port "$1" 50051)"
  [[ -n "$http_port" && -n "$grpc_port" ]] || fail "$1 publishes no ports"
}

# --- First container: trains the default site -------------------------------------------------
echo "== Container: first start on an empty model volume"
first="${run_id}-first"
started=$SECONDS
start_server "$first"
say "$first: HTTP on 127.0.0.1:$http_port, gRPC on 127.0.0.1:$grpc_port"
wait_for_code "http://127.0.0.1:$http_port/healthz" 200 60 "$first"
pass "/healthz answers 200"
mount_writable() { podman inspect --format "{{range .Mounts}}{{if eq .Destination \"$2\"}}{{.RW}}{{end}}{{end}}" "$1"; }
[[ "$(mount_writable "$first" /etc/fabloc/api-keys.json)" == false ]] && pass "the API key file is mounted read-only" ||
  fail "the API key file is not a read-only mount: $(mount_writable "$first" /etc/fabloc/api-keys.json)"
[[ "$(podman inspect --format '{{.HostConfig.ReadonlyRootfs}}' "$first")" == true ]] && pass "the root file system is read-only" ||
  fail "the root file system is writable"
server_uid="$(podman exec "$first" awk '/^Uid:/ { print $2 }' /proc/1/status)"
[[ -n "$server_uid" && "$server_uid" != 0 ]] && pass "the server (pid 1) runs as uid $server_uid, not root" || fail "the server runs as uid '$server_uid'"
podman healthcheck run "$first" >/dev/null || fail "podman healthcheck run $first did not pass"
health="$(podman inspect --format '{{.State.Health.Status}}' "$first" 2>/dev/null || podman inspect --format '{{.State.Healthcheck.Status}}' "$first")"
[[ "$health" == healthy ]] && pass "the HEALTHCHECK reports healthy" || fail "the HEALTHCHECK reports '$health'"
wait_for_code "http://127.0.0.1:$http_port/readyz" 200 600 "$first"
first_ready_seconds=$((SECONDS - started))
pass "/readyz answers 200 once the default site has trained (${first_ready_seconds}s after start)"
grep -q "site 'ujiindoorloc': training on" <<<"$(podman logs "$first" 2>&1)" || fail "$first did not log its training"
pass "the first container trained the default site from /srv/site.csv"

auth=(-H "Authorization: Bearer $token")
localize_url="http://127.0.0.1:$http_port/v1/sites/ujiindoorloc:localize"
body="{\"readings\":[${json_readings}],\"topK\":3}"
answer="$(curl -sf --max-time 10 "${auth[@]}" -H 'Content-Type: application/json' -d "$body" "$localize_url")" ||
  fail "localize over HTTP with the key failed"
first_version="$(sed -n 's/.*"modelVersion": *"\([^"]*\)".*/\1/p' <<<"$answer")"
trained_at() {  # PORT: when the serving model of the default site was trained
  curl -sf --max-time 5 "${auth[@]}" "http://127.0.0.1:$1/v1/sites/ujiindoorloc" |
    sed -n 's/.*"trainedAt": *"\([^"]*\)".*/\1/p'
}
first_trained_at="$(trained_at "$http_port")"
[[ -n "$first_trained_at" ]] || fail "GET /v1/sites/ujiindoorloc names no trainedAt"
[[ -n "$first_version" && "$answer" == *'"location"'* ]] && pass "localize over HTTP with the key answers (model $first_version)" ||
  fail "localize over HTTP answered without a location or model version: $answer"
code="$(http_code -H 'Content-Type: application/json' -d "$body" "$localize_url")"
[[ "$code" == 401 ]] && pass "localize over HTTP without a key gets 401" || fail "localize over HTTP without a key got $code"
grpc_answer="$("$fabloc_cli" localize --grpc "127.0.0.1:$grpc_port" --token "$token" --site ujiindoorloc --json "${readings[@]}")" ||
  fail "localize over gRPC (build/bin/fabloc) with the key failed"
[[ "$grpc_answer" == *"$first_version"* ]] && pass "localize over gRPC (the host's fabloc) with the key answers" ||
  fail "localize over gRPC answered another model: $grpc_answer"
grpc_status=0
grpc_denied="$("$fabloc_cli" localize --grpc "127.0.0.1:$grpc_port" --site ujiindoorloc "${readings[@]}" 2>&1)" ||
  grpc_status=$?
[[ $grpc_status -ne 0 && "$grpc_denied" == *UNAUTHENTICATED* ]] && pass "localize over gRPC without a key gets UNAUTHENTICATED" ||
  fail "localize over gRPC without a key: exit $grpc_status, $grpc_denied"

stop_started=$SECONDS
podman stop -t "$grace_seconds" "$first" 2> >(without_timer_noise) >/dev/null
stop_seconds=$((SECONDS - stop_started))
exit_code="$(podman inspect --format '{{.State.ExitCode}}' "$first")"
[[ "$exit_code" == 0 && $stop_seconds -lt $grace_seconds ]] &&
  pass "podman stop: the server drained and exited 0 in ${stop_seconds}s (grace ${grace_seconds}s)" ||
  fail "podman stop: exit code $exit_code after ${stop_seconds}s (grace ${grace_seconds}s)"
grep -q "fabloc-server stopped" <<<"$(podman logs "$first" 2>&1)" || fail "$first did not log its orderly stop"

# --- Second container: the same volume, the stored model --------------------------------------
echo "== Container: second start on the same model volume"
second="${run_id}-second"
started=$SECONDS
start_server "$second"
wait_for_code "http://127.0.0.1:$http_port/readyz" 200 120 "$second"
second_ready_seconds=$((SECONDS - started))
pass "/readyz answers 200 with the stored model (${second_ready_seconds}s after start)"
second_logs="$(podman logs "$second" 2>&1)"
if grep -q "training on" <<<"$second_logs"; then
  fail "the second container trained again instead of loading the stored model"
fi
grep -q "site 'ujiindoorloc': serving its stored model" <<<"$second_logs" ||
  fail "the second container did not log that it serves the stored model"
answer="$(curl -sf --max-time 10 "${auth[@]}" -H 'Content-Type: application/json' -d "$body" \
  "http://127.0.0.1:$http_port/v1/sites/ujiindoorloc:localize")" || fail "localize on the second container failed"
second_trained_at="$(trained_at "$http_port")"
[[ "$answer" == *"\"modelVersion\":\"$first_version\""* && "$second_trained_at" == "$first_trained_at" ]] &&
  pass "the second container serves the stored model $first_version (trained at $first_trained_at) without training" ||
  fail "the second container serves another model than $first_version trained at $first_trained_at: $second_trained_at, $answer"
podman stop -t "$grace_seconds" "$second" 2> >(without_timer_noise) >/dev/null

# --- Compose ----------------------------------------------------------------------------------
echo "== Compose: deploy/docker-compose.yml under podman-compose"
# A copy changed only where this machine needs it: host ports on loopback, chosen by the kernel,
# and the build context and key file where this run keeps them.
mkdir -p "$work_dir/compose"
sed -e 's#^\( *- \)"[0-9]*:\(8080\|50051\)"#\1"127.0.0.1::\2"#' \
    -e "s#context: \.\.#context: $repo#" \
    deploy/docker-compose.yml >"$compose_file"
cp "$work_dir/api-keys.json" "$work_dir/compose/api-keys.json"
compose_changes="$(diff deploy/docker-compose.yml "$compose_file" || true)"
unexpected="$(grep -E '^[<>]' <<<"$compose_changes" |
  grep -vE '^< +- "[0-9]+:(8080|50051)"$|^> +- "127\.0\.0\.1::(8080|50051)"$|^< +context: \.\.$|^> +context: /' || true)"
[[ -n "$compose_changes" && -z "$unexpected" ]] ||
  fail "the compose copy must differ from deploy/docker-compose.yml in ports and paths only: ${unexpected:-no change}"
compose() { podman-compose -p "$run_id" -f "$compose_file" "$@"; }
compose up -d >"$work_dir/compose.log" 2>&1 || { cat "$work_dir/compose.log" >&2; fail "podman-compose up failed"; }
campus_a="$(podman ps --filter "label=io.podman.compose.project=$run_id" --filter "label=com.docker.compose.service=campus-a" -q | head -n1)"
campus_b="$(podman ps --filter "label=io.podman.compose.project=$run_id" --filter "label=com.docker.compose.service=campus-b" -q | head -n1)"
[[ -n "$campus_a" && -n "$campus_b" ]] || { podman ps -a >&2; fail "podman-compose started no campus-a or campus-b container"; }
a_http="$(host_port "$campus_a" 8080)"
b_http="$(host_port "$campus_b" 8080)"
b_grpc="$(host_port "$campus_b" 50051)"
say "campus-a HTTP 127.0.0.1:$a_http; campus-b HTTP 127.0.0.1:$b_http, gRPC 127.0.0.1:$b_grpc"
wait_for_code "http://127.0.0.1:$a_http/healthz" 200 60 "$campus_a"
pass "compose campus-a answers /healthz"
wait_for_code "http://127.0.0.1:$b_http/readyz" 200 60 "$campus_b"
pass "compose campus-b (no default site) is ready"
sites_b="$(curl -sf --max-time 5 "${auth[@]}" "http://127.0.0.1:$b_http/v1/sites")" || fail "campus-b GET /v1/sites failed"
[[ "$sites_b" != *ujiindoorloc* ]] && pass "campus-b starts with no site" || fail "campus-b has sites it should not: $sites_b"
trained="$(curl -sf --max-time 600 "${auth[@]}" -H 'Content-Type: text/csv' --data-binary "@$work_dir/site.csv" \
  "http://127.0.0.1:$b_http/v1/sites/campus-b:train")" || fail "training campus-b through the API failed"
pass "campus-b trained through the HTTP API"
"$fabloc_cli" localize --grpc "127.0.0.1:$b_grpc" --token "$token" --site campus-b "${readings[@]}" >/dev/null ||
  fail "localize on campus-b's new site over gRPC failed"
pass "campus-b's new site answers localize over gRPC"
wait_for_code "http://127.0.0.1:$a_http/readyz" 200 900 "$campus_a"
pass "compose campus-a is ready with its default site trained from the bundled data"
for service in campus-a campus-b; do
  container="$campus_a"
  [[ $service == campus-b ]] && container="$campus_b"
  podman healthcheck run "$container" >/dev/null || fail "compose $service: podman healthcheck run did not pass"
  [[ "$(mount_writable "$container" /run/secrets/fabloc-api-keys)" == false ]] ||
    fail "compose $service: the key secret is not mounted read-only"
  [[ "$(podman inspect --format '{{.HostConfig.ReadonlyRootfs}}' "$container")" == true ]] ||
    fail "compose $service: the root file system is writable"
  pass "compose $service: healthy, read-only root, key secret mounted read-only"
done
code="$(http_code -H 'Content-Type: application/json' -d "$body" "http://127.0.0.1:$a_http/v1/sites/ujiindoorloc:localize")"
[[ "$code" == 401 ]] && pass "compose campus-a refuses a request without a key (401)" || fail "campus-a without a key answered $code"
# podman-compose ignores stop_grace_period (podman would kill after 10 s): give it the same.
compose stop -t "$grace_seconds" >>"$work_dir/compose.log" 2>&1 || fail "podman-compose stop failed"
for container in "$campus_a" "$campus_b"; do
  exit_code="$(podman inspect --format '{{.State.ExitCode}}' "$container")"
  [[ "$exit_code" == 0 ]] || fail "compose: $(podman inspect --format '{{.Name}}' "$container") exited $exit_code on stop"
done
pass "compose: both services drained and exited 0 on podman-compose stop"
compose down -v >>"$work_dir/compose.log" 2>&1 || fail "podman-compose down failed"

echo "container-test: image $(numfmt --to=iec "$image_size") ($image_size bytes), built in ${build_seconds}s"
echo "container-test: time to first ready: ${first_ready_seconds}s training the default site, ${second_ready_seconds}s with the stored model"
echo "container-test: $passed passed, 0 failed"
