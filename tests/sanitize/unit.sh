#!/usr/bin/env bash
# Runs every unit test (the GoogleTest programs: equations, config, roles,
# whole runs, command lines, bad input) of the sanitizer tree.
#   tests/sanitize/unit.sh TREE
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
. "$here/env.sh"
tree=$1
start=$(date +%s)
# The DDS, deployment, docker and tool tests are not unit tests; the distributed paper
# run has its own test (sanitize_e2e_paper). Nor are the Slurm cluster, the
# browser and the manual's links (services and scripts; the programs they
# start are the unit tests' and the live stream's, which run here).
# CAS_SANITIZE_EXCLUDE=REGEX leaves out tests by name (the statistical ones,
# Shadowing.* and EstimateChannelParams.*, take most of the time here).
exclude=()
[ -n "${CAS_SANITIZE_EXCLUDE:-}" ] && exclude=(-E "$CAS_SANITIZE_EXCLUDE")
ctest --test-dir "$tree" -LE "dds|e2e|deploy|tools|docker|slurm|browser|docs" "${exclude[@]+"${exclude[@]}"}" -j"$(nproc)" \
  --output-on-failure --timeout 900
echo "sanitize: unit tests in $(( $(date +%s) - start )) s"
