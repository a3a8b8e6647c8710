//! A run's files from its raw episode records, for a run trained elsewhere (the ROS 2
//! orchestrator): each episode's final status and the brain's answer to its end, one JSON line
//! each, become the very `episodes.csv` and `intervals.csv` that `cfcs train` writes, the
//! interval aggregation, the criterion and the stopping rule of the in-process loop, and the
//! run's `summary.json` / `summary.md`. The orchestrator repeats no format and no aggregation.

use std::path::Path;

use anyhow::{bail, Context, Result};
use cfcs_experiment::config::ExperimentConfig;
use cfcs_experiment::criterion::criterion_interval;
use cfcs_experiment::experiment::{EpisodeRow, IntervalRow};
use cfcs_wire::msg::EpisodeStatus;
use serde::{Deserialize, Serialize};

/// One episode as the orchestrator saw it: the simulator's final `EpisodeStatus` and the
/// brain's `EndEpisode` response (the learner's counters after the episode).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeRecord {
    /// Episode number, 1-based.
    pub episode: u64,
    /// `EpisodeStatus.outcome` (`SUCCESS` or `TIMEOUT`).
    pub outcome: u8,
    /// Decision steps.
    pub steps: u32,
    /// Sum of rewards.
    pub reward: f64,
    /// Steps in contact.
    pub collisions: u32,
    /// Distinct rules activated.
    pub distinct_rules: usize,
    /// Decisions whose fired rule the SLGA biased.
    pub biased_decisions: u32,
    /// Decisions that covered.
    pub covered_decisions: u32,
    /// Rules replaced by the rule GA so far.
    pub replacements: u64,
    /// Rules created by covering so far.
    pub covers: u64,
    /// Mean rule strength after the episode.
    pub mean_strength: f64,
}

/// What the records make.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RunFiles {
    /// One row per episode.
    #[serde(skip)]
    pub episodes: Vec<EpisodeRow>,
    /// One row per complete interval.
    #[serde(skip)]
    pub intervals: Vec<IntervalRow>,
    /// Successes per complete interval.
    pub successes: Vec<u32>,
    /// The 1-based interval at which the terminal criterion held.
    pub criterion_interval: Option<u32>,
    /// Whether the run is done after these intervals (`ExperimentConfig::training_done`).
    pub done: bool,
    /// Episodes recorded.
    pub episode_count: usize,
    /// Decision steps over them.
    pub steps: u64,
    /// The last complete interval's row.
    pub last: Option<IntervalRow>,
}

impl RunFiles {
    /// The rows of `records` (episodes 1, 2, ... in order) under `cfg`: an interval's row once
    /// its `interval_episodes` are in, with the learner's counters after its last episode, as
    /// the in-process loop makes it.
    pub fn from_records(cfg: &ExperimentConfig, records: &[EpisodeRecord]) -> Result<Self> {
        let n = cfg.interval_episodes.max(1) as usize;
        let mut episodes = Vec::with_capacity(records.len());
        for (i, r) in records.iter().enumerate() {
            if r.episode != i as u64 + 1 {
                bail!(
                    "record {}: episode {}, expected {}",
                    i + 1,
                    r.episode,
                    i + 1
                );
            }
            episodes.push(EpisodeRow {
                episode: r.episode,
                interval: (i / n) as u32 + 1,
                success: r.outcome == EpisodeStatus::SUCCESS,
                steps: r.steps,
                reward: r.reward,
                collisions: r.collisions,
                distinct_rules: r.distinct_rules,
                biased_decisions: r.biased_decisions,
                covered_decisions: r.covered_decisions,
            });
        }
        let intervals: Vec<IntervalRow> = episodes
            .chunks_exact(n)
            .zip(records.chunks_exact(n))
            .enumerate()
            .map(|(k, (rows, recs))| {
                let last = recs.last().expect("a chunk of n > 0");
                IntervalRow::of_episodes(
                    k as u32 + 1,
                    rows,
                    cfg.interval_episodes,
                    (last.replacements, last.covers, last.mean_strength),
                )
            })
            .collect();
        let successes: Vec<u32> = intervals.iter().map(|i| i.successes).collect();
        Ok(Self {
            criterion_interval: criterion_interval(&successes, &cfg.criterion),
            done: cfg.training_done(&successes),
            episode_count: episodes.len(),
            steps: episodes.iter().map(|e| e.steps as u64).sum(),
            last: intervals.last().cloned(),
            successes,
            episodes,
            intervals,
        })
    }
}

/// Reads records, one JSON object a line (blank lines skipped).
pub fn read_records(path: &Path) -> Result<Vec<EpisodeRecord>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l).with_context(|| format!("{}:{}", path.display(), i + 1))
        })
        .collect()
}

/// What a run trained over ROS 2 adds to its summary: who ran it and how long it took.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunMeta {
    /// The arm (the brain's `arm` parameter).
    pub arm: String,
    /// The run seed.
    pub seed: u64,
    /// `ros2`.
    pub transport: String,
    /// `ROS_DOMAIN_ID`.
    pub domain_id: u32,
    /// Wall seconds from the graph's first answer to the end.
    pub seconds: f64,
    /// Wall seconds of start-up, until the first reset was answered.
    pub startup_seconds: f64,
    /// Wall seconds between episodes (each final status to the next reset's answer).
    pub between_episodes_seconds: f64,
    /// Stopped by Ctrl-C (or the launcher's SIGINT).
    pub interrupted: bool,
}

/// The run's `summary.json`.
pub fn summary_json(cfg: &ExperimentConfig, files: &RunFiles, m: &RunMeta) -> serde_json::Value {
    serde_json::json!({
        "arm": m.arm,
        "seed": m.seed,
        "transport": m.transport,
        "domain_id": m.domain_id,
        "config": cfg,
        "run": {
            "seed": m.seed,
            "successes": files.successes,
            "criterion_interval": files.criterion_interval,
            "episodes": files.episode_count,
            "steps": files.steps,
            "seconds": m.seconds,
            "startup_seconds": m.startup_seconds,
            "between_episodes_seconds": m.between_episodes_seconds,
            "interrupted": m.interrupted,
        },
    })
}

/// The run's `summary.md`.
pub fn summary_md(cfg: &ExperimentConfig, files: &RunFiles, m: &RunMeta) -> String {
    let mut s = format!("# {} over ROS 2, seed {}\n\n", m.arm.to_uppercase(), m.seed);
    if m.interrupted {
        s += &format!(
            "- interrupted (Ctrl-C) after {} episodes\n",
            files.episode_count
        );
    }
    s +=
        &format!(
        "- terminal criterion: {} ({} successive intervals with more than {} successes of {})\n",
        files
            .criterion_interval
            .map_or("not reached".to_string(), |c| format!("held at interval {c}")),
        cfg.criterion.run,
        cfg.criterion.successes,
        cfg.interval_episodes
    );
    s += &format!(
        "- episodes: {}, decision steps: {}\n",
        files.episode_count, files.steps
    );
    s += &format!(
        "- wall time: {:.1} s ({:.0} lock-step steps/s), after {:.2} s of start-up (until the \
         first reset was answered); {:.2} s of it between episodes (from each final status to \
         the next reset's answer: the end of an episode and the reset of the next)\n",
        m.seconds,
        files.steps as f64 / m.seconds.max(1e-9),
        m.startup_seconds,
        m.between_episodes_seconds
    );
    let per: Vec<String> = files.successes.iter().map(|s| s.to_string()).collect();
    s += &format!("- successes per interval: {}\n", per.join(", "));
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use cfcs_experiment::experiment::train;

    /// Records made from an in-process run's rows give back those rows, the criterion and
    /// the stop the loop made.
    #[test]
    fn records_of_a_run_give_its_rows_back() {
        let cfg: ExperimentConfig = toml::from_str(
            "interval_episodes = 4\nmax_intervals = 3\nfrozen_episodes = 0\n\
             [sim.episode]\nmax_steps = 60\n[criterion]\nsuccesses = 0\nrun = 2\n\
             [primary]\nepisodes = 8\n",
        )
        .unwrap();
        let arm = cfcs_experiment::experiment::Arm::Ccs;
        let r = train(&cfg, arm, 2, &mut |_| {}).unwrap();
        let records: Vec<EpisodeRecord> = r
            .episodes
            .iter()
            .map(|e| {
                let i = &r.intervals[e.interval as usize - 1];
                let last = e.episode % 4 == 0;
                EpisodeRecord {
                    episode: e.episode,
                    outcome: if e.success {
                        EpisodeStatus::SUCCESS
                    } else {
                        EpisodeStatus::TIMEOUT
                    },
                    steps: e.steps,
                    reward: e.reward,
                    collisions: e.collisions,
                    distinct_rules: e.distinct_rules,
                    biased_decisions: e.biased_decisions,
                    covered_decisions: e.covered_decisions,
                    // Only an interval's last episode's counters make its row.
                    replacements: if last { i.replacements } else { 0 },
                    covers: if last { i.covers } else { 0 },
                    mean_strength: if last { i.mean_strength } else { -1.0 },
                }
            })
            .collect();
        let f = RunFiles::from_records(&cfg, &records).unwrap();
        assert_eq!(f.episodes, r.episodes);
        assert_eq!(f.intervals, r.intervals);
        assert_eq!(f.criterion_interval, r.criterion_interval);
        assert_eq!(f.steps, r.steps);
        assert!(f.done);
        // A partial interval: its episodes are rows, it is no interval yet.
        let f = RunFiles::from_records(&cfg, &records[..6]).unwrap();
        assert_eq!((f.episodes.len(), f.intervals.len()), (6, 1));
        assert!(!f.done);
        assert!(RunFiles::from_records(&cfg, &records[1..]).is_err());
    }
}
