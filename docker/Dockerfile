# crumple server image: multi-stage build, small non-root runtime.
# Build from the repository root:
#   docker build -f docker/Dockerfile -t crumple:latest .
# The image holds both binaries: crumple-server (the entrypoint) and
# crumple-client (the health check's `ping`, and the bot swarm in compose).

FROM rust:1-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --locked -p crumple-server -p crumple-client \
 && strip target/release/crumple-server target/release/crumple-client

FROM debian:bookworm-slim AS runtime
RUN useradd --system --uid 10001 --user-group --no-create-home crumple \
 && mkdir -p /data/tls \
 && chown -R crumple:crumple /data
COPY --from=build /src/target/release/crumple-server /usr/local/bin/crumple-server
COPY --from=build /src/target/release/crumple-client /usr/local/bin/crumple-client
USER crumple
# Every flag also reads its CRUMPLE_* variable (see `crumple-server --help`).
# The self-signed certificate, key and fingerprint go to /data/tls; clients
# pin /data/tls/cert.sha256.
ENV CRUMPLE_BIND=0.0.0.0:4433 \
    CRUMPLE_CERT_OUT=/data/tls \
    CRUMPLE_LOG=info
EXPOSE 4433/udp
VOLUME ["/data"]
# A full QUIC handshake against the running server, pinned to its certificate.
HEALTHCHECK --interval=10s --timeout=5s --start-period=15s --retries=3 \
  CMD ["crumple-client", "ping", "--server", "127.0.0.1:4433", "--cert-sha256-file", "/data/tls/cert.sha256"]
ENTRYPOINT ["crumple-server"]
