#!/usr/bin/env bash
# Writes a docker-compose file for a scenario, one robot service per robot:
#
#   docker/compose_for.sh SCENARIO [--robots N] [--context DIR] [--secure PKI] > compose.yml
#   docker-compose -f compose.yml up
#
# SCENARIO: a file of the repository's scenarios/ (the image has them under
# /opt/cas/scenarios/), or any other scenario file, which is then mounted
# read-only into every node (at /opt/cas/scenarios/custom/NAME; an engine on
# this machine can mount it). N: the robot count, by default the length of
# the scenario's `robots` list (3 where the file has none); give it when
# CAS_ARGS changes the list (--set robots=...). DIR: the build context as
# written in the file (default: the repository's absolute path).
# docker/docker-compose.yml is this script's output for scenarios/paper.yaml
# with --context .. (docker/check.sh checks that they agree).
# PKI: a scripts/make_pki.sh folder for the team: the nodes run with
# DDS-Security, each container mounting (read-only, at /opt/cas/pki) the CA
# certificate, the governance and its own identity's folder only. The keys
# must be readable by the containers' user (CAS_USER, default 10001:10001).
# Exit status: 0 ok, 2 bad arguments or scenario.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
die() { echo "compose_for.sh: $*" >&2; exit 2; }

scenario="" robots="" context=$repo pki=""
while [ $# -gt 0 ]; do
  case "$1" in
    --robots) robots=${2:-}; shift 2 || die "--robots needs a count" ;;
    --context) context=${2:-}; shift 2 || die "--context needs a folder" ;;
    --secure) pki=${2:-}; shift 2 || die "--secure needs the PKI folder (scripts/make_pki.sh)" ;;
    -h|--help) sed -n '2,21p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    -*) die "unknown option '$1'" ;;
    *) [ -z "$scenario" ] || die "one scenario only ('$scenario', '$1')"; scenario=$1; shift ;;
  esac
done
[ -n "$scenario" ] || die "usage: compose_for.sh SCENARIO [--robots N] [--context DIR]"
[ -f "$scenario" ] || die "scenario '$scenario': no such file"
host_path=$(cd "$(dirname "$scenario")" && pwd)/$(basename "$scenario")
name=$(basename "$scenario")
case "$name" in *[!A-Za-z0-9._-]*) die "scenario file name '$name': letters, digits, '.', '_', '-' only" ;; esac

if [ -z "$robots" ]; then
  robots=$("$repo/scripts/robot_count.py" "$host_path" 2>&1) || die "scenario '$scenario': ${robots##*$'\n'} (or give --robots N)"
fi
[[ "$robots" =~ ^[1-9][0-9]{0,3}$ ]] || die "--robots: a count from 1 to 9999, not '$robots'"

if [ -n "$pki" ]; then
  [ -d "$pki" ] || die "--secure '$pki': no such folder (make it with scripts/make_pki.sh)"
  pki=$(cd "$pki" && pwd)
  for f in ca.pem governance.p7s; do [ -f "$pki/$f" ] || die "--secure '$pki': no $f (not a make_pki.sh folder?)"; done
  for id in base_station channel_emulator $(seq -f 'robot_%g' 0 $((robots - 1))); do
    for f in cert.pem key.pem permissions.p7s; do
      [ -f "$pki/$id/$f" ] || die "--secure '$pki': no $id/$f (made for a smaller team? scripts/make_pki.sh DIR --robots $robots)"
    done
  done
fi

mount=""
if [ "$host_path" = "$repo/scenarios/$name" ]; then
  image_path=/opt/cas/scenarios/$name
else
  image_path=/opt/cas/scenarios/custom/$name
  mount="\"$host_path:$image_path:ro\""
fi

# mounts ID: the mounts of node ID besides the results (the scenario, its PKI files).
mounts() {
  [ -z "$mount" ] || printf '      - %s\n' "$mount"
  [ -n "$pki" ] || return 0
  printf '      - "%s:/opt/cas/pki/%s:ro"\n' "$pki/ca.pem" ca.pem "$pki/governance.p7s" governance.p7s "$pki/$1" "$1"
}
# secure ID: the volume list of a service that has none of its own, when secure.
secure() {
  [ -n "$pki" ] || return 0
  printf '    volumes:\n'
  mounts "$1"
}

cat <<EOF
# The distributed system as containers on one bridge network: the base
# station, the channel emulator and the $robots robots of $name, one
# service each, over Fast DDS with UDP only (dds/profiles/udp_only.xml: no
# shared memory). Written by docker/compose_for.sh (any team size:
# docker/compose_for.sh SCENARIO > compose.yml).
#
#   docker/image.sh        (or: docker-compose -f THIS_FILE build)
#   docker-compose -f THIS_FILE up
#
# Results go to the named volume \`results\` (/results/\$CAS_RUN in the base
# station's container). With Discovery Server discovery instead of multicast:
#
#   export CAS_DISCOVERY_SERVER=172.28.5.2:11811     # the \`discovery\` service
#   docker-compose -f THIS_FILE --profile discovery up
#
# Variables (all optional): CAS_SCENARIO (a file in the image, default
# $image_path), CAS_ARGS (more flags for every node, e.g.
# "--seed 5 --set steps=60"), CAS_RUN (results subfolder, default paper),
# CAS_RESULTS (volume or host path mounted at /results), CAS_USER (uid:gid
# in the containers), CAS_IMAGE, CAS_DOMAIN, CAS_DISCOVERY_SERVER, CAS_SUBNET,
# CAS_IP_RANGE and CAS_DISCOVERY_IP. See docs/deployment.md. No top-level \`name:\`
# (docker-compose 1.29 rejects it): the project is named after this folder
# unless -p NAME / COMPOSE_PROJECT_NAME says otherwise.

# The environment of every node.
x-env: &env
  FASTRTPS_DEFAULT_PROFILES_FILE: /opt/cas/dds/profiles/udp_only.xml
  CAS_SCENARIO: "\${CAS_SCENARIO:-$image_path}"
  CAS_ARGS: "\${CAS_ARGS:-}"
  CAS_DOMAIN: "\${CAS_DOMAIN:-0}"
  # Empty: multicast discovery (the profile's). HOST:PORT: Discovery Server
  # client (the nodes read this variable; see --discovery-server).
  CAS_DISCOVERY_SERVER: "\${CAS_DISCOVERY_SERVER:-}"
EOF
[ -z "$pki" ] || printf '  # DDS-Security (compose_for.sh --secure): the files mounted below.\n  CAS_SECURITY: /opt/cas/pki\n'
cat <<EOF

# What every node shares. Each command runs through \`sh -c "exec ..."\`, so the
# program is PID 1 (it handles SIGTERM, and the image's health check reads
# its heartbeat) and \$CAS_ARGS is split into flags. \`\$\$\` leaves a \`\$\` for
# the container's shell. The build uses the host's network: the only way to
# the Debian mirror on an engine without NAT.
x-node: &node
  image: "\${CAS_IMAGE:-cas-surveillance:latest}"
  build:
    context: $context
    dockerfile: docker/Dockerfile
    network: host
  user: "\${CAS_USER:-10001:10001}"
  environment: *env
  networks:
    - cas
  stop_grace_period: 5s
EOF
[ -z "$mount" ] || printf '  volumes:\n    - %s\n' "$mount"
cat <<EOF

services:
  base_station:
    <<: *node
    command: ["sh", "-c", "exec base_station --scenario \\"\$\$CAS_SCENARIO\\" --out \\"/results/\$\$CAS_RUN\\" \$\$CAS_ARGS"]
    environment:
      <<: *env
      CAS_RUN: "\${CAS_RUN:-paper}"
    volumes:
      - "\${CAS_RESULTS:-results}:/results"
EOF
mounts base_station
cat <<EOF

  channel_emulator:
    <<: *node
    command: ["sh", "-c", "exec channel_emulator --scenario \\"\$\$CAS_SCENARIO\\" \$\$CAS_ARGS"]
EOF
secure channel_emulator
cat <<EOF

  # One service per robot of the scenario, --id = its index in the
  # scenario's robots list.
EOF
for ((i = 0; i < robots; i++)); do
  cat <<EOF
  robot_$i:
    <<: *node
    command: ["sh", "-c", "exec robot_agent --scenario \\"\$\$CAS_SCENARIO\\" --id $i \$\$CAS_ARGS"]
EOF
  secure "robot_$i"
done
cat <<EOF

  # Optional (compose profile \`discovery\`): a Fast DDS Discovery Server, for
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
        ipv4_address: "\${CAS_DISCOVERY_IP:-172.28.5.2}"

networks:
  cas:
    driver: bridge
    ipam:
      config:
        - subnet: "\${CAS_SUBNET:-172.28.5.0/24}"
          # Containers get addresses from the upper half only, so the
          # discovery server's fixed one is never taken by a node started first.
          ip_range: "\${CAS_IP_RANGE:-172.28.5.128/25}"

volumes:
  results:
EOF
