//! The ROS 2 shells around the `cfcs` learning core and the `khepera` simulator: two nodes on
//! ros2-client that only translate messages. `khepera_sim` publishes the robot's sensors and
//! takes `cmd_vel`; `cfcs_brain` assembles one perception per step, runs the learner and answers
//! with wheel commands. The logic of both is plain, synchronous, testable code: each turns an
//! event (a message, a request, a tick, a parameter change) into what to publish
//! ([`brain::BrainNode`], [`sim::SimNode`]); the binaries add DDS and tokio.
//!
//! | module | owns |
//! |---|---|
//! | [`msg`], [`convert`], [`record`], [`topics`] | the wire, from `cfcs-wire` (no DDS in it): message types, conversions, MCAP recording, the nodes' topic names |
//! | [`args`] | `--ros-args`: remapping, namespaces, parameters, params files |
//! | [`params`] | declared parameters, their domains, checks of values at start and changes |
//! | [`profile`] | topic profiles of the brain (our simulator, webots_ros2) |
//! | [`brain`] | the brain node: perception assembly, decisions, episodes, state files, watchdog, checkpoints, its parameters and diagnostics |
//! | [`sim`] | the simulator node: episodes, clock modes, resends, sensor messages, its parameters and diagnostics |
//! | [`event`] | what a node's logic hands back for an event |
//! | [`dds`] | DDS context, domain, QoS, names, stamps |
//! | [`shell`] | a running node: parameters in ros2-client's store, endpoints, services, logging |
//! | [`run`] | a node process: `--help`, exit codes, runtime, signals, timers |
//! | [`recorder`] | the `cfcs_record` node: its parameters, subscriptions and writes |
//! | [`throttle`] | log lines throttled per reason |
//! | [`choice`] | enums of named words (`choices!`) and `ParseError` |
//! | [`error`] | the crate's errors |
#![warn(missing_docs)]

pub mod args;
pub mod brain;
pub mod choice;
pub mod dds;
pub mod error;
pub mod event;
pub mod loopback;
pub mod params;
pub mod profile;
pub mod recorder;
pub mod run;
pub mod shell;
pub mod sim;
pub mod throttle;

pub use cfcs_wire::{convert, msg, record, topics};
