//! # cfcs-cli: the study and the `cfcs` command
//!
//! The comparison of the paper's section 3.2 over many paired seeds, with the statistics of a
//! paired, censored design, its files and the paper's Figs. 6-9. One run, its configuration and
//! its seed streams are in `cfcs-experiment`; the `cfcs` binary is this crate's command line.
//!
//! | concept | module |
//! |---|---|
//! | many paired seeds in parallel, tests, summary.json / summary.md | [`compare`] |
//! | the ablation of the SLGA's three interactions, ablation.json / ablation.md | [`ablation`] |
//! | CSV files | [`output`] |
//! | a run's files from raw episode records (the ROS 2 orchestrator's) | [`records`] |
//! | how many pairs a study needs: power by simulation | [`power`] |
//! | medians, paired tests, Kaplan-Meier, bootstrap, Mann-Whitney U | [`stats`] |
//! | Figs. 6-9, Kaplan-Meier curves | [`figures`] |
#![warn(missing_docs)]

pub mod ablation;
pub mod compare;
pub mod figures;
pub mod output;
pub mod power;
pub mod records;
pub mod stats;
