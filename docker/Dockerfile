# The node set and the `cfcs` command in one image: khepera_sim, cfcs_brain, cfcs_record, cfcs,
# and a venv with the pinned ROS 2 Jazzy wheels (rclpy on rmw_fastrtps_cpp) and cfcs_msgs for
# the rclpy orchestrator. Build from the repository root:
#   docker build -f docker/Dockerfile -t cfcs .
# Run the main job in one container (results in ./results):
#   docker run --rm -v "$PWD/results:/results" cfcs
# Or the graph as three containers: docker compose -f docker/compose.yaml up

# --- Rust: the nodes and the command, release build ---
FROM docker.io/library/rust:1-bookworm AS rust
# Only behind a TLS-intercepting proxy: a CA bundle for cargo (mounted at build time).
ARG CARGO_HTTP_CAINFO
WORKDIR /src
COPY Cargo.toml Cargo.lock ./
COPY crates crates
COPY msgs msgs
COPY configs configs
RUN cargo build --release --locked -p cfcs-ros -p cfcs-cli \
 && mkdir -p /out \
 && cp target/release/khepera_sim target/release/cfcs_brain target/release/cfcs_record target/release/cfcs /out/

# --- Python: the ROS 2 wheels and cfcs_msgs in a venv (CPython 3.11, as the wheels need) ---
FROM docker.io/library/debian:bookworm-slim AS python
# Only behind a TLS-intercepting proxy: a CA bundle for pip (mounted at build time).
ARG PIP_CERT
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      python3 python3-venv python3-dev g++ make ca-certificates \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /opt/cfcs
COPY sim_py sim_py
COPY msgs msgs
RUN CFCS_VENV=/opt/cfcs/.venv CFCS_PYTHON=python3 ./sim_py/setup.sh

# --- Runtime ---
FROM docker.io/library/debian:bookworm-slim
RUN apt-get update \
 && DEBIAN_FRONTEND=noninteractive apt-get install -y --no-install-recommends \
      python3 fonts-dejavu-core libstdc++6 \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /opt/cfcs
COPY --from=python /opt/cfcs/.venv .venv
COPY --from=rust /out/ target/release/
COPY sim_py sim_py
COPY configs configs
ENV PATH=/opt/cfcs/target/release:/opt/cfcs/.venv/bin:$PATH \
    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST \
    RMW_IMPLEMENTATION=rmw_fastrtps_cpp
VOLUME /results
# The main job: trains one CCS robot over ROS 2 (all three processes in this container).
CMD ["python3", "sim_py/cfcs_launch.py", "--out", "/results"]
