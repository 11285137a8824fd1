# The planner's image, for Debian 12 (default) or 13, from Debian's packages
# only (no registry needed: deploy/test.sh makes the base image with
# debootstrap). Build from the repository's root:
#   podman build --format docker -f deploy/container/Dockerfile -t localhost/tactool:bookworm .
#   podman build --format docker -f deploy/container/Dockerfile \
#     --build-arg SUITE=trixie --build-arg IPOPT_RUNTIME=coinor-libipopt3 -t localhost/tactool:trixie .
# (deploy/test.sh does both, and checks them.)
ARG SUITE=bookworm
ARG BASE=localhost/debian:${SUITE}-slim

FROM ${BASE} AS build
# A CA bundle for crates.io mounted by the build (deploy/test.sh does, for a
# machine behind an intercepting proxy); empty: the image's own.
ARG HOST_CA=
# rustc-web/cargo-web: Debian's current Rust (plain rustc in Debian 12 is too
# old for the dependencies).
RUN apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      rustc-web cargo-web coinor-libipopt-dev liblapack-dev libblas-dev libclang-dev clang \
      protobuf-compiler pkg-config ca-certificates \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /src
# One profile for both layers (else the second rebuilds the dependencies):
# no debug info, stripped (the binary with debug info is 92 MB, without 11 MB).
ENV CARGO_PROFILE_RELEASE_DEBUG=0 CARGO_PROFILE_RELEASE_STRIP=true
# Dependencies first, in their own layer: the manifests, the build scripts
# and the protos, with empty sources; a change of our code does not rebuild
# them.
COPY Cargo.toml Cargo.lock ./
COPY proto proto
COPY ipopt-ffi/Cargo.toml ipopt-ffi/build.rs ipopt-ffi/
COPY kkt/Cargo.toml kkt/
COPY hsl/Cargo.toml hsl/
COPY core/Cargo.toml core/
COPY service/Cargo.toml service/build.rs service/
COPY lab/Cargo.toml lab/
RUN for c in ipopt-ffi kkt hsl core service lab; do mkdir -p $c/src && touch $c/src/lib.rs; done \
    && mkdir -p src && echo 'fn main() {}' > src/main.rs && touch src/lib.rs \
    && ${HOST_CA:+env CARGO_HTTP_CAINFO=$HOST_CA} cargo build --release --locked \
    && rm -rf src ipopt-ffi/src kkt/src hsl/src core/src service/src lab/src
# Our code. The workspace's default members are tactool and tactool-hsl,
# whose library an Ipopt without LSL_setMA27 (3.14, Debian 13) loads to reach
# our LDLᵀ (`hsllib`).
COPY . .
RUN touch src/main.rs src/lib.rs ipopt-ffi/src/lib.rs kkt/src/lib.rs hsl/src/lib.rs \
       core/src/lib.rs service/src/lib.rs lab/src/lib.rs \
    && ${HOST_CA:+env CARGO_HTTP_CAINFO=$HOST_CA} cargo build --release --locked

FROM ${BASE}
ARG IPOPT_RUNTIME=coinor-libipopt1v5
RUN apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends ${IPOPT_RUNTIME} libopenblas0-serial \
    && rm -rf /var/lib/apt/lists/*
COPY --from=build /src/target/release/tactool /usr/local/bin/tactool
# Used only where Ipopt has no LSL_setMA27 (Debian 13); found in
# ../lib/tactool/ from the executable (ipopt-ffi's hsllib.rs).
COPY --from=build /src/target/release/libtactool_hsl.so /usr/local/lib/tactool/libtactool_hsl.so
# nobody:nogroup. The workers' socket goes to $TMPDIR (an emptyDir on
# Kubernetes, where the root filesystem is read-only).
USER 65534:65534
ENV TMPDIR=/tmp
EXPOSE 50051 9100
# Kept by `podman build --format docker`; `podman healthcheck run NAME` runs it.
HEALTHCHECK --interval=10s --timeout=4s --start-period=10s --retries=3 \
  CMD ["/usr/local/bin/tactool", "health", "--server", "127.0.0.1:50051"]
STOPSIGNAL SIGTERM
ENTRYPOINT ["/usr/local/bin/tactool", "serve", "--listen", "0.0.0.0:50051", "--metrics", "0.0.0.0:9100"]
