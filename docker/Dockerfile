# syntax=docker/dockerfile:1.7
# crumple server image: multi-stage build, small non-root runtime.
# Build from the repository root (BuildKit, the default builder since Docker 23):
#   docker build -f docker/Dockerfile -t crumple:latest .
# The image holds both binaries: crumple-server (the entrypoint) and
# crumple-client (the health check's `ping`, and the bot swarm in compose).
#
# Base images are pinned by tag to the toolchain the project is tested with
# (rustc 1.95) and a Debian point release; pin by digest too where your
# registry policy asks for it (`docker buildx imagetools inspect TAG`).

FROM rust:1.95-bookworm AS build
WORKDIR /src
# The registry and the target directory are BuildKit cache mounts: after
# the first build, a source change rebuilds only the workspace's own crates
# (no dependency is downloaded or compiled again). .dockerignore keeps
# target/, .cache/ and .git/ out of the context.
COPY . .
RUN --mount=type=cache,target=/usr/local/cargo/registry \
    --mount=type=cache,target=/src/target \
    cargo build --release --locked -p crumple-server -p crumple-client \
 && mkdir -p /out \
 && cp target/release/crumple-server target/release/crumple-client /out/ \
 && strip /out/crumple-server /out/crumple-client

FROM debian:12.12-slim AS runtime
RUN useradd --system --uid 10001 --user-group --no-create-home crumple \
 && mkdir -p /data/tls /reports \
 && chown -R crumple:crumple /data /reports
COPY --from=build /out/crumple-server /usr/local/bin/crumple-server
COPY --from=build /out/crumple-client /usr/local/bin/crumple-client
USER crumple
# Every flag also reads its CRUMPLE_* variable (see `crumple-server --help`).
# The certificate, key (0600) and fingerprint live in /data/tls and are
# reused across restarts; clients pin /data/tls/cert.sha256.
# Binding 0.0.0.0 needs a token secret (CRUMPLE_TOKEN_SECRET or
# CRUMPLE_TOKEN_SECRET_FILE, e.g. a mounted secret) or CRUMPLE_OPEN=true.
ENV CRUMPLE_BIND=0.0.0.0:4433 \
    CRUMPLE_CERT_OUT=/data/tls \
    CRUMPLE_LOG=info
EXPOSE 4433/udp
VOLUME ["/data"]
# A full QUIC handshake against the running server, pinned to its certificate.
HEALTHCHECK --interval=10s --timeout=5s --start-period=15s --retries=3 \
  CMD ["crumple-client", "ping", "--server", "127.0.0.1:4433", "--cert-sha256-file", "/data/tls/cert.sha256"]
ENTRYPOINT ["crumple-server"]
