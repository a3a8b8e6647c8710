//! The `cfcs` command line: its subcommands and their arguments (clap), and the registered
//! held-out seeds they default to.

use std::path::PathBuf;

use cfcs_cli::compare::SeedRange;
use cfcs_experiment::experiment::Arm;
use clap::{Parser, Subcommand};

/// The held-out seeds of the registered study (`docs/STUDY.md`): no tuning decision has seen
/// them.
pub(crate) const HELD_OUT_SEEDS: &str = "1001..1150";

/// The held-out seeds of the registered ablation (`docs/STUDY.md`): the first 60 of the
/// study's, for five arms' running time.
pub(crate) const ABLATION_SEEDS: &str = "1001..1060";

#[derive(Parser)]
#[command(
    name = "cfcs",
    version,
    about = "Train a Khepera to seek a light with the coevolutionary fuzzy classifier system of Handa et al. (2001)"
)]
pub(crate) struct Cli {
    #[command(subcommand)]
    pub(crate) cmd: Cmd,
}

#[derive(Subcommand)]
pub(crate) enum Cmd {
    /// One training run: CSVs per episode and interval, the learner state, the rule base, Fig. 7.
    Train {
        /// Experiment configuration (TOML); defaults when absent.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Seed of the run (learner and episodes).
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Which learner.
        #[arg(long, default_value_t = Arm::Ccs)]
        arm: Arm,
        /// Output directory.
        #[arg(long, default_value = "results/train")]
        out: PathBuf,
        /// Also record the training episodes' topics, as the ROS 2 node pair publishes them in
        /// lock-step, into this MCAP file (ROS 2 `cdr`, simulated time, zstd chunks).
        #[arg(long)]
        record: Option<PathBuf>,
    },
    /// FCS against CCS on paired seeds in parallel: summary.json, summary.md, CSVs, Figs. 6-9 and
    /// the Kaplan-Meier curves of the time to criterion.
    Compare {
        /// Experiment configuration (TOML); defaults when absent.
        #[arg(long, conflicts_with = "preset")]
        config: Option<PathBuf>,
        /// A shipped configuration instead: `default`, `obstacles` or `paper-literal` (the
        /// files of `configs/`).
        #[arg(long)]
        preset: Option<String>,
        /// Paired seeds: `A..B` (inclusive), or a bare N for 1..N. The default is the README's
        /// study, on seeds no tuning decision has seen; tuning used 1..30 only.
        #[arg(long, default_value = HELD_OUT_SEEDS)]
        seeds: SeedRange,
        /// Worker threads (default: all cores). Results do not depend on it.
        #[arg(long)]
        threads: Option<usize>,
        /// Output directory.
        #[arg(long, default_value = "results/compare")]
        out: PathBuf,
    },
    /// The ablation of the SLGA's three interactions: FCS, CCS and CCS without extraction,
    /// without regulation and without bias on the same paired seeds, for each configuration
    /// given (by default the `default` and `obstacles` presets, the two worlds); each CCS
    /// variant against FCS and each ablation against CCS on the primary measure, the frozen
    /// successes and the criterion. Writes ablation.json, ablation.md and fig_ablation.png.
    Ablation {
        /// A shipped configuration to run (repeatable): `default`, `obstacles` or
        /// `paper-literal`.
        #[arg(long)]
        preset: Vec<String>,
        /// A configuration file to run (repeatable).
        #[arg(long)]
        config: Vec<PathBuf>,
        /// Paired seeds: `A..B` (inclusive), or a bare N for 1..N.
        #[arg(long, default_value = ABLATION_SEEDS)]
        seeds: SeedRange,
        /// Worker threads (default: all cores). Results do not depend on it.
        #[arg(long)]
        threads: Option<usize>,
        /// Output directory.
        #[arg(long, default_value = "results/ablation")]
        out: PathBuf,
    },
    /// The primary outcome of several finished studies side by side, one panel each (the
    /// README's figure of both worlds): `--study NAME=PATH/summary.json`, repeatable.
    StudyFigure {
        /// A panel: its title, `=`, and a study's summary.json.
        #[arg(long, required = true)]
        study: Vec<String>,
        /// The PNG to write.
        #[arg(long)]
        out: PathBuf,
    },
    /// The pairs a study needs: from the paired differences of the primary measure in an
    /// earlier study's summary.json (CCS minus FCS), how many pairs give `--power` at
    /// `--alpha` against a shift of `--effect` successes (defaults: that study's `primary`).
    Power {
        /// summary.json of an earlier `cfcs compare`.
        #[arg(long)]
        summary: PathBuf,
        /// The shift to detect, in successes of the counted episodes.
        #[arg(long)]
        effect: Option<f64>,
        /// Two-sided significance level.
        #[arg(long)]
        alpha: Option<f64>,
        /// Target power.
        #[arg(long)]
        power: Option<f64>,
    },
    /// Figs. 6 and 7 of a run directory written elsewhere (the ROS 2 orchestrator): reads
    /// `intervals.csv` and, if present, the learner state `learner_state.json`.
    Figures {
        /// Experiment configuration (TOML) of the run; defaults when absent.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Run directory; figures are written into it.
        #[arg(long)]
        run: PathBuf,
        /// Seed of the run.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Which learner the run trained.
        #[arg(long, default_value_t = Arm::Ccs)]
        arm: Arm,
    },
    /// The resolved experiment configuration as JSON: the file's fields with every default
    /// filled in (what the ROS 2 orchestrator reads instead of repeating defaults).
    Config {
        /// Experiment configuration (TOML); defaults when absent.
        #[arg(long)]
        config: Option<PathBuf>,
    },
    /// A run's files from its raw episode records (the final EpisodeStatus and the
    /// EndEpisode response of each, one JSON object a line), as the ROS 2 orchestrator hands
    /// them over: episodes.csv and intervals.csv as `cfcs train` writes them, with `--meta`
    /// summary.json and summary.md. Prints the successes per interval, the criterion and
    /// whether the run is done (`training_done`) as one JSON line.
    RunFiles {
        /// Experiment configuration: TOML, or the JSON that `cfcs config` prints; defaults
        /// when absent.
        #[arg(long)]
        config: Option<PathBuf>,
        /// The records, one JSON object a line: episode, outcome, steps, reward, collisions,
        /// distinct_rules, biased_decisions, covered_decisions, replacements, covers,
        /// mean_strength.
        #[arg(long)]
        records: PathBuf,
        /// Directory for episodes.csv and intervals.csv (and the summaries).
        #[arg(long)]
        out: PathBuf,
        /// The interval cap instead of the configuration's.
        #[arg(long)]
        max_intervals: Option<u32>,
        /// The run's metadata as JSON (arm, seed, transport, domain_id, seconds,
        /// startup_seconds, between_episodes_seconds, interrupted): also writes summary.json
        /// and summary.md.
        #[arg(long)]
        meta: Option<String>,
    },
    /// The paper's terminal criterion over successes per interval: prints the interval at which
    /// it held, or `none`. With `--primary-episodes`, also whether a run with these intervals
    /// is done, as `cfcs train` decides it (`stop` or `continue` after the interval): the
    /// criterion has held and the primary measure's episodes are trained, or the cap is
    /// reached.
    Criterion {
        /// Successes per interval, comma-separated.
        #[arg(long, value_delimiter = ',')]
        successes: Vec<u32>,
        /// Successes an interval must exceed.
        #[arg(long)]
        above: u32,
        /// Successive intervals needed.
        #[arg(long)]
        run: usize,
        /// The training episodes the primary measure counts (`primary.episodes`).
        #[arg(long, requires_all = ["interval_episodes", "max_intervals"])]
        primary_episodes: Option<u32>,
        /// Episodes per interval.
        #[arg(long, requires = "primary_episodes")]
        interval_episodes: Option<u32>,
        /// The interval cap.
        #[arg(long, requires = "primary_episodes")]
        max_intervals: Option<u32>,
    },
    /// A saved learner (`learner_state.json`) on new episodes: how many reach the light. The
    /// first `trajectory_episodes` with learning off are Fig. 7's.
    Evaluate {
        /// Experiment configuration (TOML) for the world and the simulator; defaults when absent.
        #[arg(long)]
        config: Option<PathBuf>,
        /// Learner state written by `cfcs train`, the brain or its checkpoints.
        #[arg(long)]
        state: PathBuf,
        /// Seed whose evaluation stream gives the episodes' worlds.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Number of episodes.
        #[arg(long, default_value_t = 100)]
        episodes: u32,
        /// Keep learning during the episodes (rule GA, profit sharing, SLGA) instead of
        /// evaluating the rule base frozen.
        #[arg(long)]
        learning: bool,
    },
}
