//! The errors of this crate, one `thiserror` enum per kind of failure: a node that cannot start
//! ([`NodeError`]), a parameter value that is refused ([`ParamError`], in [`crate::params`]), a
//! name that is not one of a parameter's choices
//! ([`ParseError`](crate::choice::ParseError), in [`crate::choice`]), an input refused off the
//! wire ([`Rejected`](crate::convert::Rejected)) and a state file that cannot be used
//! ([`StateFileError`]).

use thiserror::Error;

use crate::args::ArgsError;
use crate::params::ParamError;

/// A learner state file that cannot be read, parsed or written.
#[derive(Debug, Error)]
pub enum StateFileError {
    /// I/O.
    #[error("{path}: {source}")]
    Io {
        /// File.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// Not a learner state.
    #[error("{path}: {reason}")]
    Parse {
        /// File.
        path: String,
        /// Why.
        reason: String,
    },
}

/// Why a node cannot start or create an endpoint.
#[derive(Debug, Error)]
pub enum NodeError {
    /// The command line.
    #[error(transparent)]
    Args(#[from] ArgsError),
    /// A parameter given at start.
    #[error(transparent)]
    Param(#[from] ParamError),
    /// The experiment configuration (config file, world).
    #[error(transparent)]
    Experiment(#[from] cfcs_experiment::ExperimentError),
    /// The learner's configuration.
    #[error(transparent)]
    Learner(#[from] cfcs::config::ConfigError),
    /// A learner state file.
    #[error(transparent)]
    State(#[from] StateFileError),
    /// `ROS_DOMAIN_ID` is not a domain id.
    #[error("ROS_DOMAIN_ID={0:?} is not a number in 0..=232")]
    DomainId(String),
    /// DDS or ros2-client refused to create something.
    #[error("creating {what}: {reason}")]
    Dds {
        /// The participant, the context, the node, a topic, an endpoint.
        what: String,
        /// ros2-client's reason.
        reason: String,
    },
    /// A topic, service or node name that ros2-client does not accept.
    #[error("name {name:?}: {reason}")]
    Name {
        /// The resolved name.
        name: String,
        /// ros2-client's reason.
        reason: String,
    },
    /// A combination of parameters that cannot work.
    #[error("{0}")]
    Setup(String),
    /// One of RustDDS's participant event loops has ended while the node runs
    /// ([`crate::dds::EventLoopWatch`]): nothing is sent or received any more, or no peer is
    /// discovered any more.
    #[error(
        "the DDS participant's event loop has stopped (its own or its discovery thread's: \
         RustDDS ends either when its poll is interrupted, as after SIGSTOP/SIGCONT); the node \
         exits so that it can be restarted"
    )]
    EventLoopStopped,
}

impl NodeError {
    /// A `Dds` error from ros2-client's debug-printed reason.
    pub fn dds(what: impl Into<String>, reason: impl std::fmt::Debug) -> Self {
        NodeError::Dds {
            what: what.into(),
            reason: format!("{reason:?}"),
        }
    }
}
