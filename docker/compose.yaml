# The graph as three containers of one image (docker/Dockerfile): the simulator, the brain and
# the rclpy orchestrator, sharing one network namespace (the simulator's) with discovery on
# loopback only; results on ./results. From the repository root:
#   docker build -f docker/Dockerfile -t cfcs .
#   docker compose -f docker/compose.yaml up --abort-on-container-exit --exit-code-from orchestrator
# SEED and ARM choose the run (defaults 1 and ccs): SEED=3 ARM=fcs docker compose ... up
x-node: &node
  image: cfcs
  environment:
    ROS_DOMAIN_ID: "0"
    ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST
  volumes:
    - ../results/compose:/results

services:
  sim:
    <<: *node
    command: ["khepera_sim"]
  brain:
    <<: *node
    network_mode: "service:sim"
    depends_on: [sim]
    command: ["sh", "-c", "exec cfcs_brain --ros-args -p seed:=${SEED:-1} -p arm:=${ARM:-ccs} -p checkpoint_path:=/results/checkpoint.json"]
  orchestrator:
    <<: *node
    network_mode: "service:sim"
    depends_on: [sim, brain]
    command: ["python3", "sim_py/orchestrator.py", "--seed", "${SEED:-1}", "--out", "/results"]
