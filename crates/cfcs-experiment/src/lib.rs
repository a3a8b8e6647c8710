//! # cfcs-experiment: the paper's experiment as a library
//!
//! The simulator (`khepera`) and the learner (`cfcs`) in one loop, measured as in Handa et al.
//! (2001), section 3.2: successes per interval of 100 episodes, the terminal criterion (five
//! successive intervals with more than 60 successes), then the trained robot frozen on new
//! episodes. The seed streams here are the ones the ROS nodes use, so that a run over DDS equals
//! the same run in process. The study over many seeds, its statistics and figures, and the
//! `cfcs` command live in `cfcs-cli`.
//!
//! | concept | module |
//! |---|---|
//! | experiment configuration, TOML | [`config`] |
//! | terminal criterion | [`criterion`] |
//! | the arms: FCS, CCS and the ablations | [`arm`] |
//! | seed streams | [`seeds`] |
//! | a run's records: episode and interval rows, activation counts | [`rows`] |
//! | one run: the in-process loop, evaluation episodes | [`experiment`] |
#![warn(missing_docs)]

pub mod arm;
pub mod config;
pub mod criterion;
pub mod experiment;
pub mod rows;
pub mod seeds;

use thiserror::Error;

/// Why an experiment could not run.
#[derive(Debug, Error)]
pub enum ExperimentError {
    /// A configuration file could not be read.
    #[error("reading {path}: {source}")]
    Read {
        /// The file.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// A configuration file is not valid TOML of the expected shape.
    #[error("parsing {path}: {source}")]
    Parse {
        /// The file.
        path: String,
        /// Cause.
        source: Box<toml::de::Error>,
    },
    /// A value outside its domain.
    #[error("invalid configuration: {0}")]
    Invalid(String),
    /// The learner's configuration.
    #[error(transparent)]
    Learner(#[from] cfcs::config::ConfigError),
    /// The world.
    #[error(transparent)]
    World(#[from] khepera::world::WorldError),
    /// A perception the learner refused (a simulator bug, never expected).
    #[error(transparent)]
    Perception(#[from] cfcs::PerceptionError),
}
