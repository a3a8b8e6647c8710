//! The wire of the `khepera_sim` and `cfcs_brain` nodes, without DDS: the message types, their
//! conversion to and from the `cfcs` and `khepera` libraries, the simulator's messages of a
//! world state, and MCAP recording of messages as the nodes publish them. `cfcs-ros` puts these
//! on DDS; `cfcs train --record` writes them from an in-process run, with no ros2-client,
//! RustDDS or tokio linked.
//!
//! | module | owns |
//! |---|---|
//! | [`msg`] | the wire types (standard and `cfcs_msgs`) |
//! | [`convert`] | messages <-> library types: ranges, images, twists, rules; refusals |
//! | [`sensors`] | what the simulator publishes of a world state: ranges, image, odometry, clock, status |
//! | [`topics`] | the nodes' topic and service names, one table per node |
//! | [`record`] | MCAP recording: CDR bytes, `ros2msg` schemas, the in-process recorder of `cfcs train --record` |
#![warn(missing_docs)]

pub mod convert;
pub mod msg;
pub mod record;
pub mod sensors;
pub mod topics;
