"""The ROS 2 side in Python: `orchestrator` (the rclpy episode loop) and `cfcs_launch` (the
launcher that starts and supervises the graph). Run them as scripts (`sim_py/train.sh`,
`python3 sim_py/cfcs_launch.py`) or import them as `sim_py.orchestrator` and
`sim_py.cfcs_launch`; no name here shadows a ROS 2 package (ROS 2's own is `launch`)."""
