#!/usr/bin/env bash
# Installs the Debian packages the project needs, if any is missing.
# Idempotent and non-interactive; uses sudo when not root.
set -euo pipefail
pkgs=(
  cmake g++ make pkg-config
  libeigen3-dev libyaml-cpp-dev libfftw3-dev libcli11-dev libspdlog-dev libfmt-dev nlohmann-json3-dev
  zlib1g-dev libwebsocketpp-dev libboost-dev chromium
  libgtest-dev libgmock-dev libbenchmark-dev
  clang-14 libclang-rt-14-dev
  libfastrtps-dev libfastcdr-dev fastddsgen fastdds-tools default-jre-headless
  libssl-dev openssl
  python3 python3-matplotlib python3-numpy python3-yaml python3-pil ffmpeg
  python3-dev pybind11-dev python3-pybind11 python3-pytest python3-pandas
  iproute2 procps util-linux docker-compose strace
  slurm-wlm munge
)
# Node and npm (the tests' reference readers and clients, from npm): Debian's
# packages unless a node with its npm is there already (NodeSource's nodejs
# bundles npm and conflicts with Debian's npm package).
if ! command -v node >/dev/null || ! command -v npm >/dev/null; then pkgs+=(nodejs npm); fi
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep "install ok installed" >/dev/null || missing+=("$p")
done
[ ${#missing[@]} -eq 0 ] && exit 0
sudo=""
[ "$(id -u)" -eq 0 ] || sudo="sudo"
echo "install_deps: installing ${missing[*]}" >&2
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get -o DPkg::Lock::Timeout=300 update -qq
$sudo apt-get -o DPkg::Lock::Timeout=300 install -y -qq --no-install-recommends "${missing[@]}"
