//! # cfcs-experiment: the paper's experiment in process
//!
//! The simulator (`khepera`) and the learner (`cfcs`) in one loop, measured as in Handa et al.
//! (2001), section 3.2: successes per interval of 100 episodes, the terminal criterion (five
//! successive intervals with more than 60 successes), FCS against CCS over many paired seeds,
//! and Figs. 6-9. The `cfcs` binary is its command line.
//!
//! | concept | module |
//! |---|---|
//! | experiment configuration | [`config`] |
//! | terminal criterion | [`criterion`] |
//! | one run: the in-process loop, evaluation trajectories | [`experiment`] |
//! | many paired seeds in parallel, summary.json / summary.md | [`compare`] |
//! | CSV files | [`output`] |
//! | medians, Mann-Whitney U | [`stats`] |
//! | Figs. 6-9 | [`figures`] |
#![warn(missing_docs)]

pub mod compare;
pub mod config;
pub mod criterion;
pub mod experiment;
pub mod figures;
pub mod output;
pub mod sensing;
pub mod stats;
