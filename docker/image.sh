#!/usr/bin/env bash
# Builds the project's image from the repository on the engine in use
# ($DOCKER_HOST; docker/engine.sh start makes one where none runs):
#
#   docker/image.sh [IMAGE]          (default: $CAS_IMAGE, else cas-surveillance:latest)
#
# The classic builder (DOCKER_BUILDKIT=0) with host networking, the only way
# to the Debian mirror on an engine without iptables/NAT. The build stage is
# tagged IMAGE-build so that its cached layers survive; an earlier IMAGE or
# IMAGE-build that the new build replaced (now without a tag) is removed,
# nothing else. Prints the build time.
set -euo pipefail
repo=$(cd "$(dirname "$0")/.." && pwd)
image=${1:-${CAS_IMAGE:-cas-surveillance:latest}}
case "$image" in *:*) build_tag="$image-build" ;; *) build_tag="$image:build"; image="$image:latest" ;; esac
id_of() { docker image inspect -f '{{.Id}}' "$1" 2>/dev/null || true; }
old=$(id_of "$image") old_build=$(id_of "$build_tag")
t0=$(date +%s)
export DOCKER_BUILDKIT=0
docker build -q --network host -f "$repo/docker/Dockerfile" -t "$image" "$repo" >/dev/null
# The same build stage again, from the cache: only to tag it.
docker build -q --network host -f "$repo/docker/Dockerfile" --target build -t "$build_tag" "$repo" >/dev/null
t1=$(date +%s)
for id in "$old" "$old_build"; do
  [ -n "$id" ] || continue
  [ "$id" != "$(id_of "$image")" ] && [ "$id" != "$(id_of "$build_tag")" ] || continue
  [ "$(docker image inspect -f '{{len .RepoTags}}' "$id" 2>/dev/null || echo 1)" = 0 ] && docker rmi "$id" >/dev/null 2>&1 || true
done
echo "image: $image built in $((t1 - t0)) s ($(docker image inspect -f '{{.Size}}' "$image") bytes)" >&2
