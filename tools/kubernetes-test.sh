#!/usr/bin/env bash
# Checks deploy/kubernetes without a cluster: renders it with `kubectl kustomize`, validates every
# object against the Kubernetes API schemas and checks what operators rely on
# (tools/kubernetes-check.mjs: probes, resources, security context, read-only Secret, PDB and HPA
# selectors, grace period against the drain). Then it proves the check can fail: a copy whose
# readiness probe asks a wrong path must be refused, naming the probe.
#
# Usage: tools/kubernetes-test.sh        (after the Release build: it asks build/bin/fabloc-server
#                                         for its default drain; run by tools/test.sh)
# kubectl comes from Debian's kubernetes-client when none is installed; the schema packages from
# npm, pinned below, into /var/cache/fabloc so that later runs reuse them.
set -euo pipefail
cd "$(dirname "$0")/.."
repo="$PWD"
cache_dir="${FABLOC_CACHE_DIR:-/var/cache/fabloc}/kubernetes-check"
npm_packages=(kubernetes-models@5.1.0 yaml@2.8.1)

fail() {
  echo "kubernetes-test: FAILED: $*" >&2
  exit 1
}

sudo_cmd=()
if [[ $(id -u) -ne 0 ]]; then
  sudo_cmd=(sudo)
fi
if ! command -v kubectl >/dev/null 2>&1; then
  echo "kubernetes-test: installing kubernetes-client (kubectl)"
  export DEBIAN_FRONTEND=noninteractive
  "${sudo_cmd[@]}" apt-get -o DPkg::Lock::Timeout=600 update -q >/dev/null
  "${sudo_cmd[@]}" apt-get -o DPkg::Lock::Timeout=600 install -y -q --no-install-recommends kubernetes-client </dev/null >/dev/null
fi
if ! command -v node >/dev/null 2>&1 || ! command -v npm >/dev/null 2>&1; then
  echo "kubernetes-test: installing nodejs and npm"
  "${sudo_cmd[@]}" apt-get -o DPkg::Lock::Timeout=600 install -y -q --no-install-recommends nodejs npm </dev/null >/dev/null
fi

# The checker runs from the cache directory, where its packages resolve (ES modules resolve
# from the script's own place).
"${sudo_cmd[@]}" mkdir -p "$cache_dir"
stamp="$cache_dir/.installed-$(printf '%s ' "${npm_packages[@]}" | sha256sum | cut -c1-16)"
if [[ ! -e "$stamp" ]]; then
  echo "kubernetes-test: npm install ${npm_packages[*]} into $cache_dir"
  [[ -e "$cache_dir/package.json" ]] || echo '{"private": true}' >"$cache_dir/package.json"
  (cd "$cache_dir" && npm install --no-audit --no-fund --loglevel=error "${npm_packages[@]}" </dev/null) ||
    fail "npm install ${npm_packages[*]} failed"
  touch "$stamp"
fi
cp tools/kubernetes-check.mjs "$cache_dir/kubernetes-check.mjs"

server="$repo/build/bin/fabloc-server"
[[ -x "$server" ]] || fail "$server is missing: run tools/build.sh first"
drain_seconds="$("$server" --help | sed -n 's/.*--drain-seconds[^=]*=\([0-9]*\).*/\1/p')"
[[ -n "$drain_seconds" ]] || fail "cannot read the default of --drain-seconds from $server --help"
# The server's ports in the image, from the Dockerfile's ENV.
http_port="$(sed -n 's/.*FABLOC_HTTP_ADDR=[^:]*:\([0-9]*\).*/\1/p' Dockerfile)"
grpc_port="$(sed -n 's/.*FABLOC_GRPC_ADDR=[^:]*:\([0-9]*\).*/\1/p' Dockerfile)"
[[ -n "$http_port" && -n "$grpc_port" ]] || fail "cannot read FABLOC_HTTP_ADDR/FABLOC_GRPC_ADDR ports from the Dockerfile"

work_dir="$(mktemp -d)"
trap 'rm -rf "$work_dir"' EXIT

check_manifests() {  # DIR: renders the kustomization in DIR and checks it
  kubectl kustomize "$1" >"$work_dir/rendered.yaml" || fail "kubectl kustomize $1 failed"
  node "$cache_dir/kubernetes-check.mjs" --http-port "$http_port" --grpc-port "$grpc_port" \
    --drain-seconds "$drain_seconds" <"$work_dir/rendered.yaml"
}

echo "== Kubernetes: deploy/kubernetes (kubectl $(kubectl version --client -o json 2>/dev/null |
  sed -n 's/.*"gitVersion": *"\([^"]*\)".*/\1/p' | head -n1), schemas of ${npm_packages[0]})"
check_manifests deploy/kubernetes || fail "deploy/kubernetes does not pass the checks above"

echo "== Kubernetes: a copy whose readiness probe asks /ready must be refused"
cp -r deploy/kubernetes "$work_dir/broken"
sed -i 's#path: /readyz#path: /ready#' "$work_dir/broken/deployment.yaml"
grep -q 'path: /ready$' "$work_dir/broken/deployment.yaml" || fail "could not break the readiness probe of the copy"
if check_manifests "$work_dir/broken" >"$work_dir/broken.out"; then
  cat "$work_dir/broken.out"
  fail "the check passed a readiness probe on /ready"
fi
grep '^FAIL' "$work_dir/broken.out"
grep -q '^FAIL readinessProbe asks /readyz: asks /ready$' "$work_dir/broken.out" ||
  fail "the broken copy failed, but not for its probe path"
echo "kubernetes-test: the broken copy was refused for its probe path, as it must be"
echo "kubernetes-test: passed"
