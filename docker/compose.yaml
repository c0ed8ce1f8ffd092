# The server plus a bot swarm against it. From the repository root:
#   docker compose -f docker/compose.yaml up --build
# The swarm's JSON report lands in the `reports` volume (/reports/bots.json);
# the image creates /reports owned by its user (uid 10001), so the named
# volume starts out writable by the bots.
name: crumple

services:
  server:
    build:
      context: ..
      dockerfile: docker/Dockerfile
    image: crumple:latest
    environment:
      CRUMPLE_CARS: "16"
      CRUMPLE_MAX_CLIENTS: "64"
      CRUMPLE_TICK_HZ: "60"
      CRUMPLE_CONTROL_POINTS: "60"
      CRUMPLE_LOG: info
      # A demo swarm on a private network: open (no token secret). Give a
      # real deployment CRUMPLE_TOKEN_SECRET_FILE instead.
      CRUMPLE_OPEN: "true"
      CRUMPLE_DUPLICATE_SUBJECT: allow
    ports:
      - "4433:4433/udp"
    volumes:
      - tls:/data
    stop_signal: SIGTERM
    stop_grace_period: 5s

  bots:
    image: crumple:latest
    depends_on:
      server:
        condition: service_healthy
    entrypoint: ["crumple-client"]
    command:
      - bot
      - --server
      - server:4433
      - --cert-sha256-file
      - /data/tls/cert.sha256
      - --bots
      - "8"
      - --seconds
      - "60"
      - --late-join-after
      - "20"
      - --report
      - /reports/bots.json
    environment:
      CRUMPLE_LOG: warn
    volumes:
      - tls:/data:ro
      - reports:/reports
    user: "10001:10001"

volumes:
  tls:
  reports:
