#!/usr/bin/env bash
# Builds and checks the planner's container images on this machine, from
# Debian's packages only (no container registry needed):
#   1. base images localhost/debian:{bookworm,trixie}-slim (debootstrap, trimmed);
#   2. localhost/tactool:{bookworm,trixie} from deploy/container/Dockerfile;
#   3. each image run: reflection lists the Planner, health SERVING, a
#      PlanTrajectory's objective, the non-root user, the HEALTHCHECK, SIGTERM
#      drains a running solve;
#   4. the whole test suite inside the Debian 13 image (Ipopt 3.14), and
#      `bench solver --no-peers` there (bench/RESULTS.md records it).
# Usage: deploy/test.sh [all|base|images|run|suite]...   (default: all)
# Slow (two cold Rust builds, 6–10 min each on 2 cores; 20–38 min in all): run it before a
# release and when deploy/ changes; CI runs the manifest checks only.
set -euo pipefail
cd "$(dirname "$0")/.."
ROOT=$PWD
# DEPLOY_SUITES="bookworm" limits the steps to some suites.
read -r -a SUITES <<<"${DEPLOY_SUITES:-bookworm trixie}"
declare -A IPOPT_RUNTIME=([bookworm]=coinor-libipopt1v5 [trixie]=coinor-libipopt3)
# R1's objective, as `tactool plan` gives it (README).
R1_OBJECTIVE=3.45616

need() { command -v "$1" >/dev/null || { echo "deploy/test.sh: $1 not found (apt-get install podman runc debootstrap)" >&2; exit 1; }; }
need podman
need debootstrap
GRPCURL=$(command -v grpcurl || echo "$(go env GOPATH 2>/dev/null)/bin/grpcurl")
[ -x "$GRPCURL" ] || { echo "deploy/test.sh: grpcurl not found (scripts/setup.sh)" >&2; exit 1; }

# runc, cgroupfs, and ulimits this machine allows (crun and the defaults fail here).
export CONTAINERS_CONF=$ROOT/deploy/container/containers.conf
# A build that fetches crates over HTTPS needs the host's CA bundle on a
# machine behind an intercepting proxy; it is harmless elsewhere.
# Mounted beside the image's own bundle (which apt's ca-certificates writes).
CA=/run/host-ca.crt
CA_MOUNT=(-v "/etc/ssl/certs/ca-certificates.crt:$CA:ro")

log() { echo "deploy/test.sh: $*"; }
size() { podman image inspect --format '{{.Size}}' "$1" | awk '{printf "%.0f MB", $1/1e6}'; }

# build SUITE TAG [podman build options...]: the Dockerfile for SUITE, its
# log in /tmp/tactool-build-<tag>.log.
build() {
  local suite=$1 tag=$2 file
  shift 2
  file=/tmp/tactool-build-${tag//[:\/]/-}.log
  podman build --format docker "${CA_MOUNT[@]}" --build-arg HOST_CA="$CA" -f deploy/container/Dockerfile \
    --build-arg SUITE="$suite" --build-arg IPOPT_RUNTIME="${IPOPT_RUNTIME[$suite]}" "$@" \
    -t "$tag" . >"$file" 2>&1 \
    || { tail -30 "$file"; fail "build $tag (log: $file)"; }
}
fail() { echo "deploy/test.sh: FAILED: $*" >&2; exit 1; }

# host_mirror PATTERN: the first URI of the host's apt configuration
# (deb822 .sources or one-line .list) that ends in PATTERN, e.g. /debian or
# /debian-security; empty when there is none.
host_mirror() {
  local pat=$1
  # (Either kind of file may be missing: no match is no mirror, not a failure.)
  { cat /etc/apt/sources.list.d/*.sources 2>/dev/null || true; } | awk -v p="$pat" \
    '$1 == "URIs:" { for (i = 2; i <= NF; i++) if ($i ~ p "/?$") { print $i; exit } }'
  { grep -hs '^deb ' /etc/apt/sources.list /etc/apt/sources.list.d/*.list || true; } \
    | awk -v p="$pat" '{ for (i = 2; i <= NF; i++) if ($i ~ "^http" && $i ~ p "/?$") { print $i; exit } }'
}
# The mirrors the images are built from: the host's (a machine behind a
# local mirror or a proxy uses it), else Debian's; DEBIAN_MIRROR and
# DEBIAN_SECURITY_MIRROR override both.
MIRROR=${DEBIAN_MIRROR:-$(host_mirror /debian | head -1)}
MIRROR=${MIRROR:-http://deb.debian.org/debian}
SECURITY=${DEBIAN_SECURITY_MIRROR:-$(host_mirror /debian-security | head -1)}
SECURITY=${SECURITY:-http://deb.debian.org/debian-security}

base() {
  local suite=$1 image=localhost/debian:$1-slim
  if podman image exists "$image"; then log "$image exists"; return; fi
  local dir
  dir=$(mktemp -d /tmp/tactool-rootfs-XXXXXX)
  log "debootstrap $suite (minbase) into $dir from $MIRROR"
  debootstrap --variant=minbase "$suite" "$dir" "$MIRROR" >/dev/null
  cat >"$dir/etc/apt/sources.list" <<EOF
deb $MIRROR $suite main
deb $MIRROR $suite-updates main
deb $SECURITY $suite-security main
EOF
  # Trimmed like the official slim images.
  rm -rf "$dir"/usr/share/{doc,man,info,locale}/* "$dir"/var/lib/apt/lists/* \
    "$dir"/var/cache/apt/*.bin "$dir"/var/log/*
  tar -C "$dir" -c . | podman import - "$image" >/dev/null
  rm -rf "$dir"
  log "$image: $(size "$image")"
}

images() {
  for s in "${SUITES[@]}"; do
    log "building localhost/tactool:$s"
    build "$s" "localhost/tactool:$s"
    log "localhost/tactool:$s: $(size "localhost/tactool:$s")"
  done
}

free_port() { python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])'; }

run_one() {
  local s=$1 name=tactool-test-$1 port
  port=$(free_port)
  podman rm -f "$name" >/dev/null 2>&1 || true
  # (Without systemd podman logs that it cannot schedule periodic
  # healthchecks; `podman healthcheck run` below runs one.)
  podman run -d --name "$name" -p "127.0.0.1:$port:50051" "localhost/tactool:$s" --workers 1 \
    >/dev/null 2>"/tmp/$name-run.log"
  local addr=127.0.0.1:$port
  for _ in $(seq 50); do "$GRPCURL" -plaintext "$addr" list >/dev/null 2>&1 && break; sleep 0.2; done
  "$GRPCURL" -plaintext "$addr" list | grep -qx tactool.v1.Planner || fail "$s: reflection does not list tactool.v1.Planner"
  "$GRPCURL" -plaintext -d '{"service":"tactool.v1.Planner"}' "$addr" grpc.health.v1.Health/Check \
    | grep -q SERVING || fail "$s: health"
  local obj
  obj=$("$GRPCURL" -plaintext -d '{"scenario":{"name":"box_stick"}}' "$addr" tactool.v1.Planner/PlanTrajectory \
    | python3 -c 'import json,sys; print(json.load(sys.stdin)["summary"]["objective"])')
  python3 -c "import sys; sys.exit(abs($obj - $R1_OBJECTIVE) > 1e-5)" || fail "$s: objective $obj, expected $R1_OBJECTIVE"
  [ "$(podman exec "$name" id -u)" = 65534 ] || fail "$s: not running as uid 65534"
  podman healthcheck run "$name" >/dev/null || fail "$s: HEALTHCHECK"
  # The default KKT solver is our LDLᵀ (MA27's interface, in both images).
  # (grep reads it all: with -q its early exit would fail the pipe.)
  podman exec "$name" /usr/local/bin/tactool plan --print-level 5 2>&1 >/dev/null \
    | grep "running with linear solver ma27" >/dev/null || fail "$s: the default KKT solver is not our LDLᵀ"
  # SIGTERM while a solve runs (N = 1200 with MUMPS, seconds): the solve
  # finishes, then the server exits 0.
  "$GRPCURL" -plaintext -max-time 60 -d '{"scenario":{"name":"box_stick","horizon":1200},"solver":{"linear_solver":"LINEAR_SOLVER_MUMPS"}}' \
    "$addr" tactool.v1.Planner/PlanTrajectory >"/tmp/$name-drain.json" 2>&1 &
  local call=$!
  sleep 1
  podman kill --signal TERM "$name" >/dev/null
  wait "$call" || fail "$s: the solve running at SIGTERM did not finish ($(head -c 300 "/tmp/$name-drain.json"))"
  local code
  code=$(podman wait "$name")
  [ "$code" = 0 ] || fail "$s: exit status $code after SIGTERM"
  podman rm "$name" >/dev/null 2>&1
  log "$s: list, health, objective $obj, uid 65534, HEALTHCHECK, ldl by default, SIGTERM drain: ok"
}

run() { for s in "${SUITES[@]}"; do run_one "$s"; done; }

suite() {
  # The build stage has the toolchain and the sources; Python's grpc for the
  # example client's test, procps for the tests' kill, grpcurl from the host
  # (a static Go binary).
  log "the test suite in Debian 13 (Ipopt 3.14)"
  build trixie localhost/tactool-build:trixie --target build
  podman run --rm "${CA_MOUNT[@]}" -v "$GRPCURL:/usr/local/bin/grpcurl:ro" -e PIP_CERT="$CA" \
    -e CARGO_HTTP_CAINFO="$CA" \
    localhost/tactool-build:trixie bash -c '
      set -e
      apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq python3-pip procps >/dev/null
      pip3 install -q --break-system-packages -r examples/python/requirements.txt
      echo "Ipopt $(pkg-config --modversion ipopt)"
      # --show-output: a test that returns early says so on stderr, which
      # cargo shows only for failed tests otherwise.
      cargo test --release --workspace --locked --no-fail-fast -- --show-output 2>&1 \
        | grep -E "^test result|FAILED|panicked|^skipped|^     Running|^error" || true
      cargo run --release --quiet -- bench solver --no-peers --runs 3
    ' | tee /tmp/tactool-suite-trixie.log
  if grep -qE "test result: FAILED|^error" /tmp/tactool-suite-trixie.log; then
    fail "tests in Debian 13 (log: /tmp/tactool-suite-trixie.log)"
  fi
  # Our LDLᵀ is there, with its hooks (tactool-hsl's library): no test may
  # return early (each that can says "skipped: …" on stderr).
  if grep -q "^skipped" /tmp/tactool-suite-trixie.log; then
    fail "tests in Debian 13 returned early (log: /tmp/tactool-suite-trixie.log)"
  fi
  log "suite in Debian 13: ok (log: /tmp/tactool-suite-trixie.log)"
}

steps=("$@")
[ ${#steps[@]} -eq 0 ] && steps=(all)
for step in "${steps[@]}"; do
  case $step in
    all) for s in "${SUITES[@]}"; do base "$s"; done; images; run; suite ;;
    base) for s in "${SUITES[@]}"; do base "$s"; done ;;
    images) images ;;
    run) run ;;
    suite) suite ;;
    *) echo "usage: deploy/test.sh [all|base|images|run|suite]..." >&2; exit 2 ;;
  esac
done
