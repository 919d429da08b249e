# Image of the communication-aware surveillance simulator: the DDS nodes
# (base_station, channel_emulator, robot_agent), the single-process cas_sim
# and cas_channel, the Fast DDS Discovery Server, the scenarios and the DDS
# profiles. Build from the repository root (the build context):
#
#   docker build -f docker/Dockerfile -t cas-surveillance .
#   docker-compose -f docker/docker-compose.yml build      (the same)
#
# Layout in the image (the runtime stage keeps the build stage's paths, so the
# loopback.xml path compiled into the programs stays valid):
#   /opt/cas/bin/          the programs (on PATH)
#   /opt/cas/scenarios/    scenario files
#   /opt/cas/dds/profiles/ Fast DDS profiles; FASTRTPS_DEFAULT_PROFILES_FILE
#                          names udp_only.xml (UDPv4, no shared memory)
#   /results               results folder (a volume in docker-compose.yml)
# See docs/deployment.md.

# Layer order: packages first, then the sources, so that a change to the
# sources rebuilds only the programs and the runtime stage's COPY layers.
# vfs (the tests' engine) stores every layer as a full copy of the file
# system, so the sources are gathered in a `sources` stage on scratch (small
# layers) and enter the build stage as one layer.

# --- sources: exactly what the build needs (tests and benchmarks are off) -----
FROM scratch AS sources
COPY CMakeLists.txt /opt/cas/
COPY cmake/ /opt/cas/cmake/
COPY idl/ /opt/cas/idl/
COPY common/ /opt/cas/common/
COPY dds/ /opt/cas/dds/
COPY sim/ /opt/cas/sim/
COPY robot_agent/ /opt/cas/robot_agent/
COPY channel_emulator/ /opt/cas/channel_emulator/
COPY base_station/ /opt/cas/base_station/
COPY live/ /opt/cas/live/
COPY apps/ /opt/cas/apps/
COPY scenarios/ /opt/cas/scenarios/
COPY docker/build.sh /opt/cas/docker/build.sh

# --- build stage ------------------------------------------------------------
FROM debian:12 AS build
ARG DEBIAN_FRONTEND=noninteractive
LABEL org.cas.stage=build
COPY docker/build-packages.txt /tmp/build-packages.txt
RUN apt-get update \
 && sed 's/#.*//' /tmp/build-packages.txt | xargs apt-get install -y --no-install-recommends \
 && rm -rf /var/lib/apt/lists/*
COPY --from=sources /opt/cas/ /opt/cas/
WORKDIR /opt/cas
RUN sh /opt/cas/docker/build.sh /opt/cas \
 && strip /opt/cas/build/apps/cas_sim /opt/cas/build/apps/cas_channel /opt/cas/build/robot_agent/robot_agent \
          /opt/cas/build/channel_emulator/channel_emulator /opt/cas/build/base_station/base_station

# --- runtime stage ----------------------------------------------------------
FROM debian:12 AS runtime
ARG DEBIAN_FRONTEND=noninteractive
LABEL org.cas.stage=runtime
COPY docker/runtime-packages.txt /tmp/runtime-packages.txt
# Only the shared libraries (no documentation, manuals or translations), and
# an unprivileged user. /results is created here, owned by it, so that a new
# named volume mounted there inherits that ownership.
RUN printf '%s\n' 'path-exclude=/usr/share/doc/*' 'path-exclude=/usr/share/man/*' \
      'path-exclude=/usr/share/info/*' 'path-exclude=/usr/share/locale/*' 'path-exclude=/usr/share/lintian/*' \
      >/etc/dpkg/dpkg.cfg.d/cas-slim \
 && apt-get update \
 && sed 's/#.*//' /tmp/runtime-packages.txt | xargs apt-get install -y --no-install-recommends \
 && rm -rf /var/lib/apt/lists/* /var/cache/apt/*.bin /var/log/apt /var/log/dpkg.log /tmp/runtime-packages.txt \
 && groupadd --system --gid 10001 cas \
 && useradd --system --uid 10001 --gid 10001 --home-dir /results --no-create-home cas \
 && mkdir -p /results && chown 10001:10001 /results

COPY --from=build /opt/cas/build/apps/cas_sim /opt/cas/build/apps/cas_channel \
     /opt/cas/build/robot_agent/robot_agent /opt/cas/build/channel_emulator/channel_emulator \
     /opt/cas/build/base_station/base_station /usr/bin/fast-discovery-server /opt/cas/bin/
COPY --from=build /opt/cas/scenarios/ /opt/cas/scenarios/
COPY --from=build /opt/cas/dds/profiles/ /opt/cas/dds/profiles/
COPY docker/healthcheck.sh /opt/cas/bin/cas-healthcheck

# Containers do not share /dev/shm (without `ipc: host`), so the default
# profile is UDP only. --profiles FILE on a node overrides it. The nodes touch
# $CAS_HEARTBEAT about once a second while their main loop runs
# (--heartbeat); the health check tells a stuck node (file older than
# CAS_HEARTBEAT_MAX_AGE seconds) from a working one. Other programs
# (cas_sim, a shell) are healthy while they run.
ENV PATH=/opt/cas/bin:$PATH \
    FASTRTPS_DEFAULT_PROFILES_FILE=/opt/cas/dds/profiles/udp_only.xml \
    CAS_HEARTBEAT=/tmp/cas.heartbeat \
    CAS_HEARTBEAT_MAX_AGE=10
HEALTHCHECK --interval=5s --timeout=3s --start-period=60s --retries=3 CMD ["cas-healthcheck"]
USER cas
WORKDIR /results
CMD ["cas_sim", "--help"]
