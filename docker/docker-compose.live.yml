# The base station's live stream (docs/watching.md), added to the run:
#   docker-compose -f docker/docker-compose.yml -f docker/docker-compose.live.yml up
# then http://127.0.0.1:${CAS_LIVE_PORT:-8765}/ (the page) or Foxglove's
# WebSocket connection to ws://127.0.0.1:${CAS_LIVE_PORT:-8765}. Inside the
# container the server binds every interface; the port is published on the
# host's loopback only. --pace 10 (the default with --live) slows the run.
services:
  base_station:
    command: ["sh", "-c", "exec base_station --scenario \"$$CAS_SCENARIO\" --out \"/results/$$CAS_RUN\" --live 0.0.0.0:8765 $$CAS_ARGS"]
    ports:
      - "127.0.0.1:${CAS_LIVE_PORT:-8765}:8765"
