# fabloc-server container: a build stage that runs the same scripts as the README (tools/install-deps.sh,
# tools/build.sh) on Debian 12, and a slim runtime stage with only the shared libraries the binaries
# link (Debian's packages of them), a non-root user, and the model directory as a volume.
#
#   docker build -t fabloc .                      (podman: podman build --format docker -t fabloc .)
#   docker run -p 8080:8080 -p 50051:50051 -v fabloc-models:/var/lib/fabloc/models \
#     -v $PWD/api-keys.json:/etc/fabloc/api-keys.json:ro -e FABLOC_API_KEYS=/etc/fabloc/api-keys.json fabloc
#
# Inside the container the server listens on 0.0.0.0, so it refuses to start without
# authentication: give an API key file (FABLOC_API_KEYS), or FABLOC_ALLOW_UNAUTHENTICATED=true when
# something in front authenticates (or for a local trial). See docs/deploy.md.
# tools/container-test.sh builds this file, runs the image and checks all of the above.

FROM debian:bookworm AS build
WORKDIR /src
# Dependencies first, so editing the sources does not invalidate this layer.
COPY tools/install-deps.sh tools/install-deps.sh
RUN tools/install-deps.sh --build-only \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends ccache \
 && rm -rf /var/lib/apt/lists/*
# Only what the build reads: an edit to the tests, docs or deploy files rebuilds nothing.
COPY CMakeLists.txt ./
COPY core core
COPY proto proto
COPY server server
COPY client client
COPY tools/CMakeLists.txt tools/build.sh tools/*.cc tools/
COPY data/ujiindoorloc-training.csv.gz data/
# The compiler cache outlives the layer: after a source edit only the changed files recompile.
RUN --mount=type=cache,target=/root/.cache/ccache,id=fabloc-ccache \
    export CCACHE_DIR=/root/.cache/ccache CCACHE_BASEDIR=/src CCACHE_MAXSIZE=2G \
 && ccache --zero-stats >/dev/null \
 && BUILD_DIR=/src/build-image tools/build.sh -DFABLOC_BUILD_TESTS=OFF -DFABLOC_BUILD_BENCH=OFF \
 && ccache --print-stats | sed -n 's/^\(direct_cache_hit\|preprocessed_cache_hit\|cache_miss\)\t/ccache \1 /p' \
 && cmake --install /src/build-image --prefix /opt/fabloc --strip \
 && install -D -m 0644 data/ujiindoorloc-training.csv.gz \
      /opt/fabloc/share/fabloc/ujiindoorloc-training.csv.gz

FROM debian:bookworm-slim
# Exactly the packages of the libraries `ldd fabloc-server` and `ldd fabloc` resolve to (apt adds
# gRPC's own: abseil, c-ares, re2, brotli); tools/container-test.sh checks every one resolves.
# No curl, no CA bundle: the health check below needs only bash, which slim has.
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      libgrpc++1.51 libprotobuf32 libcpp-httplib0.11 libspdlog1.10 libfmt9 libssl3 zlib1g \
 && rm -rf /var/lib/apt/lists/* /var/log/apt/* /var/log/dpkg.log /var/cache/debconf/*-old
COPY --from=build /opt/fabloc/ /usr/local/
RUN useradd --system --uid 10001 --user-group --home-dir /var/lib/fabloc --shell /usr/sbin/nologin fabloc \
 && mkdir -p /var/lib/fabloc/models /etc/fabloc \
 && chown -R fabloc:fabloc /var/lib/fabloc
ENV FABLOC_GRPC_ADDR=0.0.0.0:50051 \
    FABLOC_HTTP_ADDR=0.0.0.0:8080 \
    FABLOC_MODEL_DIR=/var/lib/fabloc/models \
    FABLOC_DEFAULT_SITE=ujiindoorloc \
    FABLOC_DEFAULT_SITE_CSV=/usr/local/share/fabloc/ujiindoorloc-training.csv.gz \
    FABLOC_DATA=/usr/local/share/fabloc/ujiindoorloc-training.csv.gz
USER fabloc
WORKDIR /var/lib/fabloc
VOLUME ["/var/lib/fabloc/models"]
EXPOSE 8080 50051
# Liveness only: /readyz is for balancers (it is 503 while the default site trains on first start).
# A plain HTTP/1.0 GET over bash's /dev/tcp, so the image needs no HTTP client of its own.
HEALTHCHECK --interval=15s --timeout=3s --start-period=20s --retries=3 \
  CMD ["bash", "-c", "exec 3<>/dev/tcp/127.0.0.1/8080 && printf 'GET /healthz HTTP/1.0\\r\\nHost: localhost\\r\\n\\r\\n' >&3 && read -r _ status _ <&3 && [[ $status == 200 ]]"]
STOPSIGNAL SIGTERM
# Labels last, so that a new revision rebuilds no layer.
# The build names the commit and the repository it was built from:
#   --label org.opencontainers.image.revision=$(git rev-parse HEAD)
#   --label org.opencontainers.image.source=<the repository's URL>
# (as labels, not build arguments: podman reuses a cached LABEL layer whose ARG changed).
ARG FABLOC_VERSION=0.1.0
ARG FABLOC_LICENSES="LicenseRef-fabloc AND CC-BY-4.0"
LABEL org.opencontainers.image.title="fabloc-server" \
      org.opencontainers.image.description="Indoor localization from one WiFi scan (FAB-MAP on WiFi fingerprints), gRPC and HTTP/JSON" \
      org.opencontainers.image.version="${FABLOC_VERSION}" \
      org.opencontainers.image.revision="unknown" \
      org.opencontainers.image.source="unknown" \
      org.opencontainers.image.licenses="${FABLOC_LICENSES}" \
      org.opencontainers.image.base.name="docker.io/library/debian:bookworm-slim"
ENTRYPOINT ["/usr/local/bin/fabloc-server"]
