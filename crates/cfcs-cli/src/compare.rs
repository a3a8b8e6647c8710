//! The comparison study: FCS against CCS on paired seeds (same seed, same initial rule base,
//! same sequence of episodes), in parallel with rayon; each run is deterministic whatever the
//! thread count. Writes `summary.json` and `summary.md`.

use std::path::Path;

use anyhow::{Context, Result};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::config::ExperimentConfig;
use crate::experiment::{train, Arm, RunResult};
use crate::stats::{mann_whitney, spread, MannWhitney, Spread};

/// One run as recorded in the summary.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Seed.
    pub seed: u64,
    /// Successes per interval.
    pub successes: Vec<u32>,
    /// Interval where the terminal criterion held, null if never.
    pub criterion_interval: Option<u32>,
    /// Episodes run.
    pub episodes: u64,
    /// Decision steps run.
    pub steps: u64,
    /// Wall time of the run (s); not part of the deterministic result.
    pub seconds: f64,
}

/// Per-arm aggregate.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ArmSummary {
    /// Runs, in seed order.
    pub runs: Vec<RunSummary>,
    /// Runs that reached the criterion.
    pub reached: usize,
    /// Spread of the criterion interval, runs that never reached it counted as
    /// `max_intervals + 1`.
    pub criterion_interval: Option<Spread>,
    /// Spread of the successes in the first interval (chance level of the initial rules).
    pub first_interval_successes: Option<Spread>,
    /// Spread of the best interval's successes.
    pub best_interval_successes: Option<Spread>,
}

/// The test of CCS against FCS.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Test {
    /// What was tested.
    pub description: String,
    /// The Mann-Whitney U test of CCS's criterion intervals against FCS's.
    pub mann_whitney: Option<MannWhitney>,
    /// Whether CCS's median criterion interval is lower than FCS's.
    pub ccs_median_faster: bool,
}

/// The whole `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The configuration used.
    pub config: ExperimentConfig,
    /// Seeds, paired across arms.
    pub seeds: Vec<u64>,
    /// The plain FCS.
    pub fcs: ArmSummary,
    /// The proposed CCS.
    pub ccs: ArmSummary,
    /// CCS against FCS.
    pub test: Test,
    /// Wall time of the whole study (s).
    pub seconds: f64,
    /// Threads used.
    pub threads: usize,
    /// Episodes per second over the study.
    pub episodes_per_second: f64,
}

/// The criterion interval of a run, censored at `max_intervals + 1` when never reached.
pub fn censored(r: &RunSummary, cfg: &ExperimentConfig) -> f64 {
    r.criterion_interval.unwrap_or(cfg.max_intervals + 1) as f64
}

/// The summary record of a finished run.
pub fn run_summary(r: &RunResult) -> RunSummary {
    RunSummary {
        seed: r.seed,
        successes: r.successes(),
        criterion_interval: r.criterion_interval,
        episodes: r.episodes.len() as u64,
        steps: r.steps,
        seconds: r.seconds,
    }
}

fn arm_summary(runs: Vec<RunSummary>, cfg: &ExperimentConfig) -> ArmSummary {
    let crit: Vec<f64> = runs.iter().map(|r| censored(r, cfg)).collect();
    let first: Vec<f64> = runs
        .iter()
        .filter_map(|r| r.successes.first().map(|&s| s as f64))
        .collect();
    let best: Vec<f64> = runs
        .iter()
        .filter_map(|r| r.successes.iter().max().map(|&s| s as f64))
        .collect();
    ArmSummary {
        reached: runs
            .iter()
            .filter(|r| r.criterion_interval.is_some())
            .count(),
        criterion_interval: spread(&crit),
        first_interval_successes: spread(&first),
        best_interval_successes: spread(&best),
        runs,
    }
}

/// Runs both arms on every seed in parallel on the current rayon pool. `on_done` is called as
/// each run finishes (any order); results come back in (seed, arm) order.
pub fn run_all(
    cfg: &ExperimentConfig,
    seeds: &[u64],
    on_done: &(dyn Fn(&RunResult) + Sync),
) -> Result<Vec<RunResult>> {
    let jobs: Vec<(u64, Arm)> = seeds
        .iter()
        .flat_map(|&s| [(s, Arm::Fcs), (s, Arm::Ccs)])
        .collect();
    jobs.par_iter()
        .map(|&(seed, arm)| {
            let r = train(cfg, arm, seed, &mut |_| {})?;
            on_done(&r);
            Ok(r)
        })
        .collect()
}

/// Builds the summary of finished runs.
pub fn summarise(
    cfg: &ExperimentConfig,
    seeds: &[u64],
    results: &[RunResult],
    seconds: f64,
) -> Summary {
    let pick = |arm: Arm| -> Vec<RunSummary> {
        results
            .iter()
            .filter(|r| r.arm == arm)
            .map(run_summary)
            .collect()
    };
    let (fcs, ccs) = (
        arm_summary(pick(Arm::Fcs), cfg),
        arm_summary(pick(Arm::Ccs), cfg),
    );
    let values = |a: &ArmSummary| -> Vec<f64> { a.runs.iter().map(|r| censored(r, cfg)).collect() };
    let mw = mann_whitney(&values(&ccs), &values(&fcs));
    let faster = match (&ccs.criterion_interval, &fcs.criterion_interval) {
        (Some(c), Some(f)) => c.median < f.median,
        _ => false,
    };
    let episodes: u64 = results.iter().map(|r| r.episodes.len() as u64).sum();
    Summary {
        config: cfg.clone(),
        seeds: seeds.to_vec(),
        fcs,
        ccs,
        test: Test {
            description: format!(
                "two-sided Mann-Whitney U of the interval at which the terminal criterion held, CCS against FCS, \
                 normal approximation with tie and continuity corrections; runs that never reached it within {} intervals \
                 count as {}; u = pairs where CCS reached it earlier (ties 1/2); rank_biserial > 0 means CCS is faster",
                cfg.max_intervals,
                cfg.max_intervals + 1
            ),
            mann_whitney: mw,
            ccs_median_faster: faster,
        },
        seconds,
        threads: rayon::current_num_threads(),
        episodes_per_second: episodes as f64 / seconds.max(1e-9),
    }
}

fn fmt_spread(s: &Option<Spread>) -> String {
    s.map_or("-".into(), |s| {
        format!(
            "{:.1} (IQR {:.1}-{:.1}, range {:.0}-{:.0})",
            s.median, s.q1, s.q3, s.min, s.max
        )
    })
}

/// The human-readable summary.
pub fn markdown(s: &Summary) -> String {
    let mut m = String::new();
    m.push_str("# FCS against CCS\n\n");
    m.push_str(&format!(
        "{} paired seeds, world `{}`, intervals of {} episodes, criterion: {} successive intervals with more than {} successes, cap {} intervals.\n\n",
        s.seeds.len(),
        s.config.world,
        s.config.interval_episodes,
        s.config.criterion.run,
        s.config.criterion.successes,
        s.config.max_intervals
    ));
    m.push_str("| arm | reached criterion | criterion interval, median | successes in interval 1 | best interval |\n|---|---|---|---|---|\n");
    for (name, a) in [("FCS", &s.fcs), ("CCS", &s.ccs)] {
        m.push_str(&format!(
            "| {name} | {}/{} | {} | {} | {} |\n",
            a.reached,
            a.runs.len(),
            fmt_spread(&a.criterion_interval),
            fmt_spread(&a.first_interval_successes),
            fmt_spread(&a.best_interval_successes)
        ));
    }
    if let Some(t) = &s.test.mann_whitney {
        m.push_str(&format!(
            "\nMann-Whitney U (CCS vs FCS, criterion interval): U = {:.1}, z = {:.2}, p = {:.4}, rank-biserial r = {:.2} \
             (P(CCS earlier) = {:.2}). CCS median faster: {}.\n",
            t.u, t.z, t.p_value, t.rank_biserial, t.prob_a_below_b, s.test.ccs_median_faster
        ));
    }
    m.push_str(&format!(
        "\nWall time {:.1} s on {} threads, {:.0} episodes/s.\n",
        s.seconds, s.threads, s.episodes_per_second
    ));
    m
}

/// Writes `summary.json` and `summary.md` into `dir`.
pub fn write_summary(dir: &Path, s: &Summary) -> Result<()> {
    let json = serde_json::to_string_pretty(s)?;
    std::fs::write(dir.join("summary.json"), json).context("writing summary.json")?;
    std::fs::write(dir.join("summary.md"), markdown(s)).context("writing summary.md")?;
    Ok(())
}
