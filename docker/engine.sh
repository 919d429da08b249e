#!/usr/bin/env bash
# A Docker engine for the deployment tests (and for users without one):
#
#   docker/engine.sh start [--lease NAME] [--owner-pid PID]
#   docker/engine.sh stop  [--lease NAME]
#   docker/engine.sh env       print `export DOCKER_HOST=...` for the engine in use
#   docker/engine.sh status
#
# start: uses the engine that already answers, if any: $DOCKER_HOST, else
#   /var/run/docker.sock (it is never started, stopped or cleaned here).
#   Otherwise (root only) it installs Debian's docker.io and debootstrap if
#   missing and starts a private dockerd: vfs storage, no iptables, no IP
#   forwarding, no default bridge, its own socket, pidfile and exec root under
#   $CAS_DOCKER_RUN (/run/cas-docker) and its data root (the image and layer
#   cache, kept between runs) under $CAS_DOCKER_ROOT (/var/lib/cas-docker).
#   Either way it makes sure a debian:12 image exists (docker pull on a user's
#   engine; else a debootstrap minbase of the host's Debian mirror, imported).
#   Each start takes a lease (NAME, default "default") held while PID (default:
#   the caller's parent) lives.
# stop: drops the lease; the private engine stops when no live lease remains.
#   An engine this script did not start is never stopped.
#
# Idempotent: start on a running private engine only adds the lease.
# Exit status: 0 ok, 1 failure, 2 usage, 77 no engine and not root (skip).
set -euo pipefail
root=${CAS_DOCKER_ROOT:-/var/lib/cas-docker}
run=${CAS_DOCKER_RUN:-/run/cas-docker}
sock="$run/docker.sock"
pidfile="$run/dockerd.pid"
leases="$root/leases"
log="$root/dockerd.log"

say() { echo "engine: $*" >&2; }
die() { say "$*"; exit 1; }
usage() { sed -n '2,24p' "$0" | sed 's/^# \{0,1\}//' >&2; exit 2; }

cmd=${1:-}; [ $# -gt 0 ] && shift
lease=default owner=$PPID
while [ $# -gt 0 ]; do
  case "$1" in
    --lease) lease=${2:?--lease needs a name}; shift 2 ;;
    --owner-pid) owner=${2:?--owner-pid needs a pid}; shift 2 ;;
    *) say "unknown argument '$1'"; usage ;;
  esac
done
case "$lease" in *[!A-Za-z0-9._-]*|'') say "--lease: letters, digits, '.', '_', '-' only"; exit 2 ;; esac

answers() { timeout 20 docker ${1:+-H "$1"} info >/dev/null 2>&1; }
private_pid() {  # the pid of our dockerd, if it runs
  local pid
  pid=$(cat "$pidfile" 2>/dev/null) || return 1
  [ -n "$pid" ] && [ -r "/proc/$pid/cmdline" ] && tr '\0' ' ' <"/proc/$pid/cmdline" | grep -- "--pidfile $pidfile" >/dev/null &&
    echo "$pid"
}
# The engine to use: an external one that answers, else ours (running or not).
external_host() {
  if [ -n "${DOCKER_HOST:-}" ] && [ "$DOCKER_HOST" != "unix://$sock" ]; then
    answers "$DOCKER_HOST" && { echo "$DOCKER_HOST"; return 0; }
    return 1
  fi
  [ -S /var/run/docker.sock ] && answers unix:///var/run/docker.sock && { echo unix:///var/run/docker.sock; return 0; }
  return 1
}

with_lock() { mkdir -p "$root"; exec 9>"$root/lock"; flock -w 600 9 || die "could not lock $root/lock"; }

install_packages() {
  local missing=()
  command -v dockerd >/dev/null || missing+=(docker.io)
  command -v debootstrap >/dev/null || missing+=(debootstrap)
  [ ${#missing[@]} -eq 0 ] && return 0
  say "installing ${missing[*]} (Debian packages)"
  DEBIAN_FRONTEND=noninteractive apt-get -o DPkg::Lock::Timeout=300 update -qq
  DEBIAN_FRONTEND=noninteractive apt-get -o DPkg::Lock::Timeout=300 install -y -qq --no-install-recommends "${missing[@]}" >&2
}

start_private() {
  if private_pid >/dev/null && answers "unix://$sock"; then return 0; fi
  [ "$(id -u)" -eq 0 ] || { say "no Docker engine answers and a private one needs root: skipped"; exit 77; }
  install_packages
  if pid=$(private_pid); then  # running but not answering: give it a moment, then restart
    for _ in $(seq 1 50); do answers "unix://$sock" && return 0; sleep 0.2; done
    say "private dockerd $pid does not answer: restarting it"
    stop_private
  fi
  # What a killed engine left behind (its runtime state only; the data root stays).
  clear_run
  mkdir -p "$run" "$root/data"
  say "starting a private dockerd (data root $root/data, socket $sock, log $log)"
  setsid dockerd --storage-driver=vfs --iptables=false --ip6tables=false --ip-forward=false --ip-masq=false \
    --bridge=none --userland-proxy=false \
    --data-root "$root/data" --exec-root "$run/exec" --pidfile "$pidfile" -H "unix://$sock" \
    </dev/null >>"$log" 2>&1 9>&- &
  for _ in $(seq 1 150); do
    answers "unix://$sock" && { say "private dockerd $(cat "$pidfile") ready"; return 0; }
    kill -0 $! 2>/dev/null || break
    sleep 0.2
  done
  tail -n 20 "$log" >&2
  die "the private dockerd did not start (log: $log)"
}

stop_private() {
  local pid
  pid=$(private_pid) || { clear_run; return 0; }
  say "stopping the private dockerd $pid"
  kill -TERM "$pid"
  for _ in $(seq 1 150); do [ -d "/proc/$pid" ] || break; sleep 0.2; done
  if [ -d "/proc/$pid" ]; then say "dockerd $pid still runs after 30 s: SIGKILL"; kill -KILL "$pid"; sleep 1; fi
  # containerd and shims it started follow it; their runtime state goes with $run.
  clear_run
}

# Removes the private engine's runtime folder, unmounting what dockerd left
# mounted there (network namespace files).
clear_run() {
  awk -v r="$run/" 'index($2, r) == 1 { print $2 }' /proc/mounts | sort -r | while read -r m; do umount -l "$m" || true; done
  rm -rf "$run"
}

live_leases() {
  local f pid n=0
  mkdir -p "$leases"
  for f in "$leases"/*; do
    [ -e "$f" ] || continue
    pid=$(cat "$f" 2>/dev/null || true)
    if [ -n "$pid" ] && [ -d "/proc/$pid" ]; then n=$((n + 1)); else rm -f "$f"; fi
  done
  echo "$n"
}

# debian:12 for `FROM debian:12`: pulled where a registry answers, else made
# with debootstrap from the mirror the host uses.
ensure_base_image() {
  docker image inspect debian:12 >/dev/null 2>&1 && return 0
  if [ "${1:-}" = external ] && timeout 120 docker pull -q debian:12 >/dev/null 2>&1; then return 0; fi
  [ "$(id -u)" -eq 0 ] || die "no debian:12 image and debootstrap needs root"
  command -v debootstrap >/dev/null || install_packages
  local mirror sources=/etc/apt/sources.list.d/debian.sources tmp
  mirror=$(sed -n 's/^URIs:[[:space:]]*//p' "$sources" 2>/dev/null | head -n 1)
  [ -n "$mirror" ] || mirror=$(awk '$1 == "deb" { print $2; exit }' /etc/apt/sources.list 2>/dev/null)
  [ -n "$mirror" ] || die "no Debian mirror in $sources or /etc/apt/sources.list"
  tmp="$root/rootfs.$$"
  rm -rf "$root"/rootfs.*
  say "making debian:12 with debootstrap from $mirror (about 2 min)"
  debootstrap --variant=minbase bookworm "$tmp" "$mirror" >"$root/debootstrap.log" 2>&1 ||
    { tail -n 20 "$root/debootstrap.log" >&2; rm -rf "$tmp"; die "debootstrap failed"; }
  if [ -f "$sources" ]; then rm -f "$tmp/etc/apt/sources.list"; cp "$sources" "$tmp/etc/apt/sources.list.d/"; fi
  rm -rf "$tmp"/var/lib/apt/lists/* "$tmp"/var/cache/apt/*.bin "$tmp"/var/cache/apt/archives/*.deb "$tmp"/var/log/*.log
  tar -C "$tmp" --numeric-owner -c . |
    docker import --change 'CMD ["bash"]' --change 'LABEL org.cas.base=debootstrap' - debian:12 >/dev/null
  rm -rf "$tmp"
  say "debian:12 imported ($(docker image inspect -f '{{.Size}}' debian:12) bytes)"
}

case "$cmd" in
  start)
    if host=$(external_host); then
      export DOCKER_HOST=$host
      say "using the running engine at $host"
      ensure_base_image external
      exit 0
    fi
    with_lock
    start_private
    mkdir -p "$leases"; echo "$owner" >"$leases/$lease"
    export DOCKER_HOST="unix://$sock"
    ensure_base_image private
    ;;
  stop)
    # Only ever the private engine (an external one is not ours to stop).
    [ -e "$leases/$lease" ] || private_pid >/dev/null || exit 0
    with_lock
    rm -f "$leases/$lease"
    n=$(live_leases)
    if [ "$n" -gt 0 ]; then say "$n other lease(s) hold the private engine: left running"; exit 0; fi
    stop_private
    ;;
  env)
    if host=$(external_host); then echo "export DOCKER_HOST=$host"
    elif private_pid >/dev/null; then echo "export DOCKER_HOST=unix://$sock"
    else say "no engine: run docker/engine.sh start"; exit 1
    fi
    ;;
  status)
    if host=$(external_host); then echo "external engine at $host"
    elif pid=$(private_pid); then echo "private dockerd $pid at unix://$sock, $(live_leases) lease(s), data root $root/data"
    else echo "no engine"; exit 1
    fi
    ;;
  *) usage ;;
esac
