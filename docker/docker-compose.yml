# The distributed system as containers on one bridge network: the base
# station, the channel emulator and the 3 robots of paper.yaml, one
# service each, over Fast DDS with UDP only (dds/profiles/udp_only.xml: no
# shared memory). Written by docker/compose_for.sh (any team size:
# docker/compose_for.sh SCENARIO > compose.yml).
#
#   docker/image.sh        (or: docker-compose -f THIS_FILE build)
#   docker-compose -f THIS_FILE up
#
# Results go to the named volume `results` (/results/$CAS_RUN in the base
# station's container). With Discovery Server discovery instead of multicast:
#
#   export CAS_DISCOVERY_SERVER=172.28.5.2:11811     # the `discovery` service
#   docker-compose -f THIS_FILE --profile discovery up
#
# Variables (all optional): CAS_SCENARIO (a file in the image, default
# /opt/cas/scenarios/paper.yaml), CAS_ARGS (more flags for every node, e.g.
# "--seed 5 --set steps=60"), CAS_RUN (results subfolder, default paper),
# CAS_RESULTS (volume or host path mounted at /results), CAS_USER (uid:gid
# in the containers), CAS_IMAGE, CAS_DOMAIN, CAS_DISCOVERY_SERVER, CAS_SUBNET,
# CAS_IP_RANGE and CAS_DISCOVERY_IP. See docs/deployment.md. No top-level `name:`
# (docker-compose 1.29 rejects it): the project is named after this folder
# unless -p NAME / COMPOSE_PROJECT_NAME says otherwise.

# The environment of every node.
x-env: &env
  FASTRTPS_DEFAULT_PROFILES_FILE: /opt/cas/dds/profiles/udp_only.xml
  CAS_SCENARIO: "${CAS_SCENARIO:-/opt/cas/scenarios/paper.yaml}"
  CAS_ARGS: "${CAS_ARGS:-}"
  CAS_DOMAIN: "${CAS_DOMAIN:-0}"
  # Empty: multicast discovery (the profile's). HOST:PORT: Discovery Server
  # client (the nodes read this variable; see --discovery-server).
  CAS_DISCOVERY_SERVER: "${CAS_DISCOVERY_SERVER:-}"

# What every node shares. Each command runs through `sh -c "exec ..."`, so the
# program is PID 1 (it handles SIGTERM, and the image's health check reads
# its heartbeat) and $CAS_ARGS is split into flags. `$$` leaves a `$` for
# the container's shell. The build uses the host's network: the only way to
# the Debian mirror on an engine without NAT.
x-node: &node
  image: "${CAS_IMAGE:-cas-surveillance:latest}"
  build:
    context: ..
    dockerfile: docker/Dockerfile
    network: host
  user: "${CAS_USER:-10001:10001}"
  environment: *env
  networks:
    - cas
  stop_grace_period: 5s

services:
  base_station:
    <<: *node
    command: ["sh", "-c", "exec base_station --scenario \"$$CAS_SCENARIO\" --out \"/results/$$CAS_RUN\" $$CAS_ARGS"]
    environment:
      <<: *env
      CAS_RUN: "${CAS_RUN:-paper}"
    volumes:
      - "${CAS_RESULTS:-results}:/results"

  channel_emulator:
    <<: *node
    command: ["sh", "-c", "exec channel_emulator --scenario \"$$CAS_SCENARIO\" $$CAS_ARGS"]

  # One service per robot of the scenario, --id = its index in the
  # scenario's robots list.
  robot_0:
    <<: *node
    command: ["sh", "-c", "exec robot_agent --scenario \"$$CAS_SCENARIO\" --id 0 $$CAS_ARGS"]
  robot_1:
    <<: *node
    command: ["sh", "-c", "exec robot_agent --scenario \"$$CAS_SCENARIO\" --id 1 $$CAS_ARGS"]
  robot_2:
    <<: *node
    command: ["sh", "-c", "exec robot_agent --scenario \"$$CAS_SCENARIO\" --id 2 $$CAS_ARGS"]

  # Optional (compose profile `discovery`): a Fast DDS Discovery Server, for
  # networks without multicast. A fixed address, so that the nodes need no
  # name lookup (they may start before this container exists, and a failed
  # lookup is a bad-input exit). UDPv4 only (discovery_server.xml).
  discovery:
    <<: *node
    profiles: ["discovery"]
    command: ["fast-discovery-server", "-i", "0", "-p", "11811",
              "-x", "/opt/cas/dds/profiles/discovery_server.xml"]
    networks:
      cas:
        ipv4_address: "${CAS_DISCOVERY_IP:-172.28.5.2}"

networks:
  cas:
    driver: bridge
    ipam:
      config:
        - subnet: "${CAS_SUBNET:-172.28.5.0/24}"
          # Containers get addresses from the upper half only, so the
          # discovery server's fixed one is never taken by a node started first.
          ip_range: "${CAS_IP_RANGE:-172.28.5.128/25}"

volumes:
  results:
