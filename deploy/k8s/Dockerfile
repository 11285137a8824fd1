# Build: docker build -f deploy/k8s/Dockerfile -t tactool:latest .
FROM rust:1-bookworm AS build
RUN apt-get update && apt-get install -y --no-install-recommends \
      coinor-libipopt-dev liblapack-dev libblas-dev libclang-dev clang protobuf-compiler pkg-config \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY . .
RUN cargo build --release --bin tactool

FROM debian:bookworm-slim
RUN apt-get update && apt-get install -y --no-install-recommends coinor-libipopt1v5 \
    && rm -rf /var/lib/apt/lists/*
COPY --from=build /src/target/release/tactool /usr/local/bin/tactool
USER 65534
EXPOSE 50051 9100
ENTRYPOINT ["/usr/local/bin/tactool", "serve", "--listen", "0.0.0.0:50051", "--metrics", "0.0.0.0:9100"]
