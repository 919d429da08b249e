#!/bin/sh
# Builds the programs the runtime image ships, in SRC/build:
#   docker/build.sh [SRC]        (SRC: default /opt/cas, the image's source tree)
# The Dockerfile's build stage runs it; `docker/check.sh --build` runs it on a
# staged copy of exactly the files the Dockerfile copies, so the two cannot
# drift apart. Tests and benchmarks are off: they need GTest/benchmark and
# sources the image does not copy. A unity build (CMAKE_UNITY_BUILD): the
# image's build starts from nothing each time its sources change, and fewer,
# larger translation units parse the shared headers (Eigen, Fast DDS) fewer
# times.
set -eu
src=${1:-/opt/cas}
cmake -S "$src" -B "$src/build" -DCMAKE_BUILD_TYPE=Release -DCMAKE_UNITY_BUILD=ON \
  -DCAS_BUILD_TESTS=OFF -DCAS_BUILD_BENCH=OFF -DCAS_BUILD_DDS=ON -DCAS_BUILD_PYTHON=OFF
cmake --build "$src/build" -j"${CAS_JOBS:-$(nproc)}" \
  --target cas_sim cas_channel robot_agent channel_emulator base_station
