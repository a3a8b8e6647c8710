//! The ROS 2 shells around the `cfcs` learning core and the `khepera` simulator: two nodes on
//! ros2-client that only translate messages. `khepera_sim` publishes the robot's sensors and
//! takes `cmd_vel`; `cfcs_brain` assembles one perception per step, runs the learner and answers
//! with wheel commands. The logic of both lives here as plain, synchronous, testable code
//! ([`sim_node`], [`brain`]); the binaries add DDS and tokio.
//!
//! | module | owns |
//! |---|---|
//! | [`msg`] | the wire types (standard and `cfcs_msgs`) |
//! | [`convert`] | messages <-> library types: ranges, images, twists, rules |
//! | [`args`] | `--ros-args`: remapping, namespaces, parameters, params files |
//! | [`params`] | declared parameters, checks, run-time changes |
//! | [`profile`] | topic profiles of the brain (our simulator, webots_ros2) |
//! | [`node`] | DDS context, QoS, logging, signals, atomic files |
//! | [`sim_node`] | the simulator node's episode and lock-step logic |
//! | [`brain`] | the brain node's perception assembly, decisions, episodes, state |

pub mod args;
pub mod brain;
pub mod convert;
pub mod msg;
pub mod node;
pub mod params;
pub mod profile;
pub mod sim_node;
