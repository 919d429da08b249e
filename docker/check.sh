#!/usr/bin/env bash
# Checks docker/ without a Docker engine:
#
#   docker/check.sh [--build] [BUILD_DIR]
#
#  1. compose: docker-compose.yml is compose_for.sh's output for paper.yaml;
#     `docker-compose config -q` on it (as is, with
#     the `discovery` profile, and with CAS_DISCOVERY_SERVER set);
#  2. Dockerfile: every COPY source exists in the repository; every file the
#     runtime stage copies from the build stage is made there (a build.sh
#     target, a folder the build stage copied, or a file of a build package);
#  3. packages: every name in build-packages.txt / runtime-packages.txt is a
#     Debian package apt knows (skipped without apt lists);
#  4. compose <-> image: each service runs a program the image has, the robot
#     services have ids 0..N-1 once each, and N is the robot count of the
#     default scenario;
#  5. with BUILD_DIR (or --build): every shared library the programs link is
#     in debian:12 or comes with runtime-packages.txt (ldd + dpkg -S + the
#     packages' dependency closure);
#  6. --build: runs docker/build.sh on a staged copy of exactly what the
#     Dockerfile copies (catches a source folder missing from the COPY list),
#     then check 5 on its output. Several minutes on 2 cores.
#
# Exit status: 0 all passed, 1 a check failed, 2 usage, 77 docker-compose
# missing (Debian: apt-get install docker-compose) and nothing else failed.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/.." && pwd)
dockerfile="$here/Dockerfile"
compose="$here/docker-compose.yml"

do_build=0 build_dir=""
for a in "$@"; do
  case "$a" in
    --build) do_build=1 ;;
    -h|--help) sed -n '2,25p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    -*) echo "check.sh: unknown option '$a'" >&2; exit 2 ;;
    *) build_dir=$(cd "$a" && pwd) ;;
  esac
done

failures=0 skipped_compose=0
ok() { echo "check: ok: $*"; }
bad() { echo "check: FAIL: $*" >&2; failures=$((failures + 1)); }
note() { echo "check: note: $*"; }

# The Dockerfile as one instruction per line (continuations joined).
instructions() { sed -e ':a' -e '/\\$/N; s/\\\n//; ta' "$dockerfile" | grep -v '^[[:space:]]*#'; }
packages() { sed 's/#.*//' "$here/$1" | tr -s ' \t' '\n' | grep -v '^$'; }

# --- 1. compose ------------------------------------------------------------------
if command -v docker-compose >/dev/null 2>&1; then
  if docker-compose -f "$compose" config -q &&
     docker-compose -f "$compose" --profile discovery config -q &&
     CAS_DISCOVERY_SERVER=172.28.5.2:11811 CAS_RESULTS=/tmp/cas-results docker-compose -f "$compose" config -q; then
    ok "docker-compose config -q ($(docker-compose version --short 2>/dev/null || echo '?'))"
  else
    bad "docker-compose config rejected $compose"
  fi
else
  note "docker-compose not installed: compose file not validated"
  skipped_compose=1
fi

# docker-compose.yml is docker/compose_for.sh's output for paper.yaml.
if command -v python3 >/dev/null 2>&1 && python3 -c 'import yaml' 2>/dev/null; then
  if "$here/compose_for.sh" "$repo/scenarios/paper.yaml" --context .. | cmp -s - "$compose"; then
    ok "docker-compose.yml = docker/compose_for.sh scenarios/paper.yaml --context .."
  else
    bad "docker-compose.yml is not what docker/compose_for.sh scenarios/paper.yaml --context .. writes (regenerate it)"
  fi
  # The DDS-Security variant (compose_for.sh --secure) with a throwaway PKI:
  # valid for docker-compose, and each node mounting only its own identity.
  if [ "$skipped_compose" -eq 0 ] && command -v openssl >/dev/null 2>&1; then
    pki_tmp=$(mktemp -d)
    if "$repo/scripts/make_pki.sh" "$pki_tmp/pki" "$repo/scenarios/paper.yaml" >/dev/null &&
       "$here/compose_for.sh" "$repo/scenarios/paper.yaml" --secure "$pki_tmp/pki" >"$pki_tmp/secure.yml" &&
       docker-compose -f "$pki_tmp/secure.yml" config -q &&
       [ "$(grep -c ':/opt/cas/pki/robot_1:ro' "$pki_tmp/secure.yml")" -eq 1 ] &&
       [ "$(grep -c ':/opt/cas/pki/ca.pem:ro' "$pki_tmp/secure.yml")" -eq 5 ] &&
       ! grep -q 'ca.key' "$pki_tmp/secure.yml"; then
      ok "docker/compose_for.sh --secure: valid, one identity per node, no CA key mounted"
    else
      bad "docker/compose_for.sh --secure wrote a file docker-compose rejects, or mounts the wrong PKI files"
    fi
    rm -rf "$pki_tmp"
  fi
fi

# --- 2. Dockerfile COPY sources ---------------------------------------------------
stage=""
build_copies=()     # destinations of the build stage's COPYs (repo -> image)
runtime_from=()     # sources of the runtime stage's COPY --from=build
while read -r instr rest; do
  case "${instr^^}" in
    FROM) stage=$(sed -nE 's/.* AS ([A-Za-z0-9_-]+).*/\1/ip' <<<"$rest") ;;
    COPY)
      read -r -a words <<<"$rest"
      from=""
      while [ ${#words[@]} -gt 0 ] && [[ "${words[0]}" == --* ]]; do
        [[ "${words[0]}" == --from=* ]] && from=${words[0]#--from=}
        words=("${words[@]:1}")
      done
      [ ${#words[@]} -ge 2 ] || { bad "COPY without source and destination: $rest"; continue; }
      dest=${words[-1]}
      unset 'words[-1]'
      for s in "${words[@]}"; do
        if [ -z "$from" ]; then
          if [ -e "$repo/${s%/}" ]; then
            [[ "$s" != */ ]] || [ -d "$repo/$s" ] || bad "COPY $s: not a folder"
            case "$stage" in sources|build) build_copies+=("$dest") ;; esac
          else
            bad "COPY source '$s' does not exist in the repository"
          fi
        elif [ "$from" = sources ]; then
          [ "$stage" = build ] || bad "COPY --from=sources outside the build stage"
        else
          [ "$from" = build ] || bad "COPY --from=$from: unknown stage"
          runtime_from+=("$s")
        fi
      done ;;
  esac
done < <(instructions)
[ "$failures" -eq 0 ] && ok "every COPY source exists in the repository"

# Targets docker/build.sh builds, and where CMake puts them.
targets=$(sed -nE 's/.*--target (.*)/\1/p' "$here/build.sh")
for s in "${runtime_from[@]}"; do
  case "$s" in
    /opt/cas/build/*)
      name=$(basename "$s")
      grep -qw -- "$name" <<<"$targets" || bad "COPY --from=build $s: '$name' is not a target of docker/build.sh" ;;
    /opt/cas/*)
      found=0
      # Copied itself, or inside a folder that was.
      for d in "${build_copies[@]}"; do
        if [ "${s%/}" = "${d%/}" ] || { [[ "$d" == */ ]] && [[ "$s" == "$d"* ]]; }; then found=1; fi
      done
      [ "$found" = 1 ] || bad "COPY --from=build $s: the build stage does not copy it" ;;
    *)
      pkg=$(dpkg -S "$s" 2>/dev/null | cut -d: -f1 | head -n 1 || true)
      if [ -z "$pkg" ]; then
        note "cannot tell which package has $s (not installed here)"
      elif ! packages build-packages.txt | grep -x "$pkg" >/dev/null; then
        bad "COPY --from=build $s: it comes with $pkg, which build-packages.txt does not list"
      fi ;;
  esac
done
ok "the runtime stage copies only what the build stage has (${#runtime_from[@]} paths)"

# --- 3. packages -------------------------------------------------------------------
if apt-cache show --no-all-versions libc6 >/dev/null 2>&1; then
  for list in build-packages.txt runtime-packages.txt; do
    for p in $(packages "$list"); do
      apt-cache show --no-all-versions "$p" >/dev/null 2>&1 || bad "$list: apt knows no package '$p'"
    done
  done
  ok "every listed package is known to apt"
else
  note "apt has no package lists (apt-get update): package names not checked"
fi

# --- 4. compose services <-> image ---------------------------------------------------
programs=$(for s in "${runtime_from[@]}"; do case "$s" in */) ;; *) basename "$s" ;; esac; done)
if command -v python3 >/dev/null 2>&1 && python3 -c 'import yaml' 2>/dev/null; then
  if ! PROGRAMS="$programs" REPO="$repo" python3 - "$compose" <<'EOF'
import os, re, sys, yaml
compose = yaml.safe_load(open(sys.argv[1]))
programs = set(os.environ["PROGRAMS"].split())
repo = os.environ["REPO"]
errors = []
robot_ids = []
for name, svc in compose["services"].items():
    cmd = svc.get("command")
    if isinstance(cmd, str):
        cmd = cmd.split()
    if not cmd:
        errors.append(f"{name}: no command")
        continue
    # ["sh", "-c", "exec PROGRAM ..."] or ["PROGRAM", ...]
    words = cmd[2].split() if cmd[:2] == ["sh", "-c"] else cmd
    if words and words[0] == "exec":
        words = words[1:]
    if not words or words[0] not in programs:
        errors.append(f"{name}: runs '{words[0] if words else ''}', not a program of the image")
        continue
    if words[0] == "robot_agent":
        m = re.search(r"--id (\d+)", " ".join(words))
        if not m:
            errors.append(f"{name}: robot_agent without --id")
        else:
            robot_ids.append(int(m.group(1)))
    # Image paths of the repository's files must exist in the repository.
    for w in " ".join(cmd).split():
        w = w.strip('"')
        if w.startswith("/opt/cas/") and not w.startswith("/opt/cas/bin"):
            if not os.path.exists(os.path.join(repo, w[len("/opt/cas/"):])):
                errors.append(f"{name}: {w} is not in the image")
env = compose.get("x-env", {})
scenario = re.sub(r"\$\{CAS_SCENARIO:-(.*)\}", r"\1", env.get("CAS_SCENARIO", ""))
path = os.path.join(repo, scenario[len("/opt/cas/"):]) if scenario.startswith("/opt/cas/") else ""
if not path or not os.path.exists(path):
    errors.append(f"default scenario '{scenario}' is not in the image")
else:
    n = len(yaml.safe_load(open(path)).get("robots", []))
    if sorted(robot_ids) != list(range(n)):
        errors.append(f"robot services have ids {sorted(robot_ids)}; {os.path.basename(path)} has {n} robots "
                      f"(expected ids 0..{n - 1}, one service each)")
for e in errors:
    print("check: FAIL: " + e, file=sys.stderr)
print(f"check: ok: {len(compose['services'])} services run programs of the image; "
      f"robots {sorted(robot_ids)} match the default scenario" if not errors else "", end="")
sys.exit(1 if errors else 0)
EOF
  then
    failures=$((failures + 1))
  else
    echo
  fi
else
  note "python3 with yaml missing: services not checked against the image"
fi

# --- 5/6. shared libraries (and the staged build) ------------------------------------------
check_libs() {  # check_libs BUILD STRICT: every linked library is in debian:12 or the runtime packages
  local b=$1 strict=$2 exe lib pkg missing=0 checked=0
  local closure
  # Base image: debian:12 has libc6, libgcc-s1, libstdc++6 (apt needs them).
  closure=$( { echo libc6; echo libgcc-s1; echo libstdc++6
               apt-cache depends --recurse --no-recommends --no-suggests --no-conflicts --no-breaks \
                 --no-replaces --no-enhances $(packages runtime-packages.txt) 2>/dev/null |
                 grep -v '^ ' | grep -v '^<'
               packages runtime-packages.txt; } | sed 's/:.*//' | sort -u)
  for exe in apps/cas_sim apps/cas_channel robot_agent/robot_agent channel_emulator/channel_emulator \
             base_station/base_station; do
    if [ ! -x "$b/$exe" ]; then
      if [ "$strict" = 1 ]; then bad "$b/$exe was not built"; missing=1; else note "$b/$exe not built: not checked"; fi
      continue
    fi
    checked=$((checked + 1))
    for lib in $(ldd "$b/$exe" | awk '/=>/ { print $3 }'); do
      pkg=$(dpkg -S "$(readlink -f "$lib")" 2>/dev/null | head -n 1 | cut -d: -f1 || true)
      [ -n "$pkg" ] || pkg=$(dpkg -S "$lib" 2>/dev/null | head -n 1 | cut -d: -f1 || true)
      if [ -z "$pkg" ]; then
        bad "$exe links $lib, which no Debian package has"; missing=1
      elif ! grep -qx "$pkg" <<<"$closure"; then
        bad "$exe links $lib from $pkg, which runtime-packages.txt does not bring"; missing=1
      fi
    done
  done
  [ "$missing" -eq 0 ] && [ "$checked" -gt 0 ] &&
    ok "every library the $checked programs in $b link comes with debian:12 or runtime-packages.txt"
  return 0
}

if [ "$do_build" = 1 ]; then
  tmp=$(mktemp -d "${TMPDIR:-/tmp}/cas_docker_check_XXXX")
  trap 'rm -rf "$tmp"' EXIT
  root="$tmp/opt/cas"   # stands for the image's /opt/cas
  mkdir -p "$root"
  # Replay the build stage's COPY instructions into $root.
  stage=""
  while read -r instr rest; do
    case "${instr^^}" in
      FROM) stage=$(sed -nE 's/.* AS ([A-Za-z0-9_-]+).*/\1/ip' <<<"$rest") ;;
      COPY)
        case "$stage" in sources|build) ;; *) continue ;; esac
        read -r -a words <<<"$rest"
        [[ "${words[0]}" == --from=* ]] && continue  # the sources stage's files, copied above
        dest=${words[-1]}
        unset 'words[-1]'
        case "$dest" in /opt/cas/*|/opt/cas) ;; *) continue ;; esac
        target="$tmp$dest"
        for s in "${words[@]}"; do
          if [[ "$s" == */ ]]; then mkdir -p "$target" && cp -a "$repo/$s." "$target"
          elif [[ "$dest" == */ ]]; then mkdir -p "$target" && cp -a "$repo/$s" "$target"
          else mkdir -p "$(dirname "$target")" && cp -a "$repo/$s" "$target"; fi
        done ;;
    esac
  done < <(instructions)
  echo "check: building the staged copy in $root (docker/build.sh)..."
  if CAS_JOBS="${CAS_JOBS:-2}" sh "$root/docker/build.sh" "$root" >"$tmp/build.log" 2>&1; then
    ok "docker/build.sh built the staged copy"
    check_libs "$root/build" 1
  else
    tail -n 30 "$tmp/build.log" >&2
    bad "docker/build.sh failed on the staged copy (a source folder missing from the Dockerfile's COPYs?)"
  fi
fi
if [ -n "$build_dir" ]; then check_libs "$build_dir" 0; fi

if [ "$failures" -gt 0 ]; then echo "check: $failures check(s) failed" >&2; exit 1; fi
if [ "$skipped_compose" = 1 ]; then exit 77; fi
echo "check: all passed"
