#!/usr/bin/env bash
# Installs everything tactool needs on a fresh Debian 12 (or 13) machine.
# Idempotent; run as root or with sudo available.
set -euo pipefail
cd "$(dirname "$0")/.."

SUDO=""
if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi

# Ipopt (C interface) with MUMPS, LAPACK/BLAS it links against, libclang for
# bindgen, protoc for the gRPC service, pkg-config to find Ipopt. OpenBLAS
# (single-threaded) takes the place of the reference BLAS that Ipopt's vector
# operations call (as the CasADi peers' bundled one does): R1 0.95x the solve
# time in paired runs (bench/RESULTS.md).
APT_PACKAGES=(coinor-libipopt-dev liblapack-dev libblas-dev libopenblas0-serial
  libclang-dev clang protobuf-compiler pkg-config ca-certificates)

missing=()
for p in "${APT_PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing ${missing[*]}"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
fi

if ! command -v cargo >/dev/null 2>&1; then
  echo "setup: cargo not found. Install Rust with rustup (https://rustup.rs), then run this again." >&2
  exit 1
fi

# Go tools used by the tests and benchmarks of the gRPC service.
if command -v go >/dev/null 2>&1; then
  GOBIN_DIR="$(go env GOPATH)/bin"
  [ -x "$GOBIN_DIR/grpcurl" ] || go install github.com/fullstorydev/grpcurl/cmd/grpcurl@v1.9.3
  [ -x "$GOBIN_DIR/ghz" ] || go install github.com/bojand/ghz/cmd/ghz@latest || echo "setup: ghz not installed (benchmarks only)" >&2
else
  echo "setup: go not found; grpcurl tests will be skipped with a message" >&2
fi

# The Python example client (examples/python) and its test; the CasADi peers
# of `tactool bench solver` (bench/peers); the MuJoCo robot server
# (robots/mujoco: MuJoCo 3.3.7's wheel carries the library).
python3 -m pip install -q --root-user-action=ignore -r examples/python/requirements.txt \
  -r bench/peers/requirements.txt -r robots/mujoco/requirements.txt

pkg-config --modversion ipopt >/dev/null

# Ipopt 3.14 (Debian 13) takes our LDLᵀ only as a library it loads
# (`hsllib`); `cargo run` does not build another package's cdylib, so the
# README's first `cargo run` would fall back to MUMPS without this.
if pkg-config --atleast-version=3.14 ipopt; then
  echo "setup: building libtactool_hsl.so (Ipopt 3.14 loads our LDLᵀ from it)"
  cargo build --release --quiet -p tactool-hsl
fi
echo "setup: ok (Ipopt $(pkg-config --modversion ipopt), $(cargo --version))"
