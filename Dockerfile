# fabloc-server container: a build stage that runs the same scripts as the README (tools/install-deps.sh,
# tools/build.sh) on Debian 12, and a slim runtime stage with only the shared libraries the binaries
# link (Debian's packages of them), a non-root user, and the model directory as a volume.
#
#   docker build -t fabloc .
#   docker run -p 8080:8080 -p 50051:50051 -v fabloc-models:/var/lib/fabloc/models \
#     -v $PWD/api-keys.json:/etc/fabloc/api-keys.json:ro -e FABLOC_API_KEYS=/etc/fabloc/api-keys.json fabloc
#
# Inside the container the server listens on 0.0.0.0, so it refuses to start without
# authentication: give an API key file (FABLOC_API_KEYS), or FABLOC_ALLOW_UNAUTHENTICATED=true when
# something in front authenticates (or for a local trial). See docs/deploy.md.

FROM debian:bookworm AS build
WORKDIR /src
# Dependencies first, so editing the sources does not invalidate this layer.
COPY tools/install-deps.sh tools/install-deps.sh
RUN tools/install-deps.sh --build-only && rm -rf /var/lib/apt/lists/*
COPY . .
RUN BUILD_DIR=/src/build-image tools/build.sh -DFABLOC_BUILD_TESTS=OFF -DFABLOC_BUILD_BENCH=OFF \
 && cmake --install /src/build-image --prefix /opt/fabloc --strip \
 && install -D -m 0644 data/ujiindoorloc-training.csv.gz \
      /opt/fabloc/share/fabloc/ujiindoorloc-training.csv.gz

FROM debian:bookworm-slim
# What `ldd fabloc-server` and `ldd fabloc` resolve to, by Debian package (apt adds their own
# dependencies: libgrpc29, abseil, c-ares, re2, brotli). curl is for the HEALTHCHECK.
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      libgrpc++1.51 libprotobuf32 libcpp-httplib0.11 libspdlog1.10 libfmt9 libssl3 zlib1g \
      ca-certificates curl \
 && rm -rf /var/lib/apt/lists/*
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
HEALTHCHECK --interval=15s --timeout=3s --start-period=20s --retries=3 \
  CMD curl -fsS -o /dev/null http://127.0.0.1:8080/healthz || exit 1
STOPSIGNAL SIGTERM
ENTRYPOINT ["/usr/local/bin/fabloc-server"]
