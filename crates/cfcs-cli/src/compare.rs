//! The comparison study: FCS against CCS on paired seeds (same seed, same initial rule base,
//! same sequence of episodes), in parallel with rayon; each run is deterministic whatever the
//! thread count. Writes `summary.json` and `summary.md`.

use std::path::Path;

use anyhow::{Context, Result};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::power::{pairs_needed, Power};
use crate::stats::{
    binomial_two_sided, bootstrap, kaplan_meier, log_rank, mann_whitney, median, rank_biserial,
    spread, wilcoxon, Estimate, KmStep, LogRank, MannWhitney, Spread, Wilcoxon,
};
use cfcs_experiment::config::ExperimentConfig;
use cfcs_experiment::experiment::{train, Arm, EpisodeRow, RunResult};

/// Paired seeds `first..=last`, written `A..B`, or a bare `N` for `1..N`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SeedRange {
    /// First seed.
    pub first: u64,
    /// Last seed, inclusive.
    pub last: u64,
}

impl SeedRange {
    /// The seeds in order.
    pub fn seeds(self) -> Vec<u64> {
        (self.first..=self.last).collect()
    }
}

impl std::str::FromStr for SeedRange {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        let num = |t: &str| {
            t.trim()
                .parse::<u64>()
                .map_err(|e| format!("{t:?} is not a seed: {e}"))
        };
        let (first, last) = match s.split_once("..") {
            Some((a, b)) => (num(a)?, num(b.strip_prefix('=').unwrap_or(b))?),
            None => (1, num(s)?),
        };
        if first > last {
            return Err(format!(
                "{s:?} names no seeds (want A..B with A <= B, or N >= 1)"
            ));
        }
        Ok(Self { first, last })
    }
}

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
    /// The primary measure: successes in the first [`Primary::episodes`] training episodes.
    pub curve_successes: u32,
    /// Successes of the trained learner in the frozen evaluation (learning off).
    pub frozen_successes: u32,
    /// Episodes of the frozen evaluation.
    pub frozen_episodes: u32,
    /// Share of the training decisions at which no rule matched.
    pub no_match_share: f64,
    /// Share of GA runs in which bias changed the rules replaced (CCS only).
    pub bias_changed_share: Option<f64>,
    /// Mean number of rules protected at a GA run (CCS only).
    pub mean_protected_rules: Option<f64>,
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
    /// Spread of the primary measure.
    pub curve_successes: Option<Spread>,
    /// Mean of the primary measure.
    pub curve_successes_mean: f64,
    /// Share of the runs at the primary measure's best possible value (every counted episode a
    /// success): the floor a faster learner could not go below.
    pub floor_share: f64,
    /// Spread of the successes in the first interval (chance level of the initial rules).
    pub first_interval_successes: Option<Spread>,
    /// Spread of the best interval's successes.
    pub best_interval_successes: Option<Spread>,
    /// Median successes of the frozen evaluation.
    pub frozen_success_median: f64,
    /// Spread of the frozen evaluation's successes.
    pub frozen_successes: Option<Spread>,
    /// Median share of training decisions at which no rule matched.
    pub no_match_share_median: f64,
    /// Median share of GA runs in which bias changed the rules replaced (CCS only).
    pub bias_changed_share_median: Option<f64>,
    /// Median of the runs' mean number of protected rules (CCS only).
    pub mean_protected_rules_median: Option<f64>,
}

/// Both arms.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Arms {
    /// The plain FCS.
    pub fcs: ArmSummary,
    /// The proposed CCS.
    pub ccs: ArmSummary,
}

/// Pairs counted by which arm did better.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SignCounts {
    /// Pairs in which CCS met the criterion earlier (or FCS never did).
    pub ccs_earlier: u64,
    /// Pairs in which FCS met it earlier.
    pub fcs_earlier: u64,
    /// Pairs with the same (censored) criterion interval.
    pub ties: u64,
}

/// Pairs counted by which arms reached the criterion.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReachedTable {
    /// Both arms.
    pub both: u64,
    /// FCS only.
    pub fcs_only: u64,
    /// CCS only.
    pub ccs_only: u64,
    /// Neither.
    pub neither: u64,
}

/// Effect sizes, each with its bootstrap 95% interval over the seed pairs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Effects {
    /// Mean of FCS's minus CCS's censored criterion interval (intervals; > 0: CCS earlier).
    pub criterion_difference: Option<Estimate>,
    /// Matched-pairs rank-biserial correlation of those differences (> 0: CCS earlier).
    pub rank_biserial: Option<Estimate>,
    /// CCS's minus FCS's share of seeds reaching the criterion.
    pub reached_difference: Option<Estimate>,
    /// Mean of CCS's minus FCS's frozen successes.
    pub frozen_difference: Option<Estimate>,
}

/// Which arm a paired comparison favours.
pub const FAVOURS_NONE: &str = "none";

/// The study's primary outcome, registered in `docs/STUDY.md` before the held-out run, and its
/// paired test: one arm (`other`) against another (`base`) on the same seeds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Primary {
    /// What is measured.
    pub measure: String,
    /// How the arms are compared.
    pub test: String,
    /// The training episodes the measure counts.
    pub episodes: u64,
    /// Its best possible value (every counted episode a success).
    pub best_possible: u64,
    /// The arm subtracted (FCS in the study).
    pub base: String,
    /// The arm compared with it (CCS in the study).
    pub other: String,
    /// The signed-rank test of `other` minus `base`.
    pub wilcoxon: Wilcoxon,
    /// Its exact two-sided p-value.
    pub p: f64,
    /// The mean paired difference, `other` minus `base` (successes of the counted episodes).
    pub effect: f64,
    /// Percentile bootstrap 95% interval of `effect`.
    pub ci_low: f64,
    /// Its upper end.
    pub ci_high: f64,
    /// The matched-pairs rank-biserial correlation with its bootstrap interval.
    pub rank_biserial: Option<Estimate>,
    /// Significance level the verdict uses.
    pub alpha: f64,
    /// The arm the test favours at `alpha` (the sign of the effect), or `none`.
    pub favours: String,
}

/// The tests of CCS against FCS.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Tests {
    /// What was tested.
    pub description: String,
    /// Wilcoxon signed-rank on the paired censored criterion intervals.
    pub wilcoxon: Wilcoxon,
    /// Its exact two-sided p-value.
    pub wilcoxon_p: f64,
    /// The sign test's counts.
    pub sign_test: SignCounts,
    /// Exact two-sided sign test p-value.
    pub sign_test_p: f64,
    /// Reached / not reached by pair.
    pub mcnemar: ReachedTable,
    /// Exact McNemar p-value (binomial on the discordant pairs).
    pub mcnemar_p: f64,
    /// Log-rank test of the time to criterion, CCS against FCS (censored at the cap).
    pub log_rank: LogRank,
    /// Its p-value.
    pub log_rank_p: f64,
    /// Wilcoxon signed-rank on the paired frozen successes.
    pub frozen_wilcoxon: Wilcoxon,
    /// Secondary, unpaired: Mann-Whitney U of CCS's criterion intervals against FCS's.
    pub mann_whitney: Option<MannWhitney>,
    /// Its p-value (1 when it cannot be computed).
    pub mann_whitney_p: f64,
    /// Effect sizes.
    pub effects: Effects,
    /// Whether CCS's median criterion interval is lower than FCS's.
    pub ccs_median_faster: bool,
}

/// Kaplan-Meier curves of the time to criterion.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct KaplanMeier {
    /// FCS.
    pub fcs: Vec<KmStep>,
    /// CCS.
    pub ccs: Vec<KmStep>,
}

/// The whole `summary.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The configuration used.
    pub config: ExperimentConfig,
    /// Seeds, paired across arms.
    pub seeds: Vec<u64>,
    /// Both arms.
    pub arms: Arms,
    /// The primary outcome, CCS against FCS.
    pub primary: Primary,
    /// The pairs the primary test needs for the registered effect, from this study's paired
    /// differences.
    pub power: Power,
    /// CCS against FCS: the paper's criterion and the secondary outcomes.
    pub tests: Tests,
    /// Kaplan-Meier curves of the time to criterion.
    pub kaplan_meier: KaplanMeier,
    /// Pairs in which both arms ran identically, episode for episode (bias never changed what
    /// the rule GA did).
    pub identical_pairs: usize,
    /// Their seeds.
    pub identical_seeds: Vec<u64>,
    /// Wall time of the whole study (s).
    pub wall_seconds: f64,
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
pub fn run_summary(r: &RunResult, cfg: &ExperimentConfig) -> RunSummary {
    RunSummary {
        seed: r.seed,
        successes: r.successes(),
        criterion_interval: r.criterion_interval,
        curve_successes: r.curve_successes(cfg.curve_episodes()),
        episodes: r.episodes.len() as u64,
        steps: r.steps,
        frozen_successes: r.frozen_successes,
        frozen_episodes: cfg.frozen_episodes,
        no_match_share: r.no_match_share(),
        bias_changed_share: r.bias_changed_share(),
        mean_protected_rules: r.mean_protected_rules(),
        seconds: r.seconds,
    }
}

/// The per-arm aggregate of `runs` (in seed order).
pub fn arm_summary(runs: Vec<RunSummary>, cfg: &ExperimentConfig) -> ArmSummary {
    let of = |f: &dyn Fn(&RunSummary) -> Option<f64>| -> Vec<f64> {
        runs.iter().filter_map(f).collect()
    };
    let crit = of(&|r| Some(censored(r, cfg)));
    let curve = of(&|r| Some(r.curve_successes as f64));
    let best = cfg.curve_episodes();
    let at_floor = runs
        .iter()
        .filter(|r| r.curve_successes as u64 >= best)
        .count();
    let first = of(&|r| r.successes.first().map(|&s| s as f64));
    let best = of(&|r| r.successes.iter().max().map(|&s| s as f64));
    let frozen = of(&|r| Some(r.frozen_successes as f64));
    let bias = of(&|r| r.bias_changed_share);
    let protected = of(&|r| r.mean_protected_rules);
    ArmSummary {
        reached: runs
            .iter()
            .filter(|r| r.criterion_interval.is_some())
            .count(),
        criterion_interval: spread(&crit),
        curve_successes_mean: curve.iter().sum::<f64>() / curve.len().max(1) as f64,
        curve_successes: spread(&curve),
        floor_share: at_floor as f64 / runs.len().max(1) as f64,
        first_interval_successes: spread(&first),
        best_interval_successes: spread(&best),
        frozen_success_median: median(&frozen),
        frozen_successes: spread(&frozen),
        no_match_share_median: median(&of(&|r| Some(r.no_match_share))),
        bias_changed_share_median: (!bias.is_empty()).then(|| median(&bias)),
        mean_protected_rules_median: (!protected.is_empty()).then(|| median(&protected)),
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
    run_arms(cfg, seeds, &[Arm::Fcs, Arm::Ccs], on_done)
}

/// Runs `arms` on every seed in parallel on the current rayon pool, as [`run_all`]; results
/// come back in (seed, arm) order.
pub fn run_arms(
    cfg: &ExperimentConfig,
    seeds: &[u64],
    arms: &[Arm],
    on_done: &(dyn Fn(&RunResult) + Sync),
) -> Result<Vec<RunResult>> {
    let jobs: Vec<(u64, Arm)> = seeds
        .iter()
        .flat_map(|&s| arms.iter().map(move |&a| (s, a)))
        .collect();
    // One run per task: an idle thread takes the next run as soon as it is free (greedy list
    // scheduling), instead of working through one of a few large chunks; runs differ up to
    // 20-fold in length, and with chunks the last long ones ran on one thread alone.
    jobs.par_iter()
        .with_max_len(1)
        .map(|&(seed, arm)| {
            let r = train(cfg, arm, seed, &mut |_| {})?;
            on_done(&r);
            Ok(r)
        })
        .collect()
}

/// Whether two runs went identically, episode for episode (the SLGA's bias counts aside).
pub fn identical(a: &RunResult, b: &RunResult) -> bool {
    let strip = |r: &RunResult| -> Vec<EpisodeRow> {
        r.episodes
            .iter()
            .map(|e| EpisodeRow {
                biased_decisions: 0,
                ..e.clone()
            })
            .collect()
    };
    strip(a) == strip(b) && a.learner.rules() == b.learner.rules()
}

/// The paired tests and effect sizes of CCS against FCS.
fn tests(cfg: &ExperimentConfig, arms: &Arms) -> Tests {
    let pairs: Vec<(&RunSummary, &RunSummary)> = arms.fcs.runs.iter().zip(&arms.ccs.runs).collect();
    // > 0: CCS met the criterion earlier.
    let diffs: Vec<f64> = pairs
        .iter()
        .map(|(f, c)| censored(f, cfg) - censored(c, cfg))
        .collect();
    let w = wilcoxon(&diffs);
    let count = |pred: &dyn Fn(f64) -> bool| diffs.iter().filter(|&&d| pred(d)).count() as u64;
    let sign = SignCounts {
        ccs_earlier: count(&|d| d > 0.0),
        fcs_earlier: count(&|d| d < 0.0),
        ties: count(&|d| d == 0.0),
    };
    let sign_p = binomial_two_sided(sign.ccs_earlier, sign.ccs_earlier + sign.fcs_earlier);
    let reached = |r: &RunSummary| r.criterion_interval.is_some();
    let table = |pf: bool, pc: bool| {
        pairs
            .iter()
            .filter(|(f, c)| reached(f) == pf && reached(c) == pc)
            .count() as u64
    };
    let mcnemar = ReachedTable {
        both: table(true, true),
        fcs_only: table(true, false),
        ccs_only: table(false, true),
        neither: table(false, false),
    };
    let mcnemar_p = binomial_two_sided(mcnemar.ccs_only, mcnemar.ccs_only + mcnemar.fcs_only);
    let lr = log_rank(
        &survival(&arms.ccs.runs, cfg),
        &survival(&arms.fcs.runs, cfg),
    );
    let values = |a: &ArmSummary| -> Vec<f64> { a.runs.iter().map(|r| censored(r, cfg)).collect() };
    let mw = mann_whitney(&values(&arms.ccs), &values(&arms.fcs));
    let frozen_diffs: Vec<f64> = pairs
        .iter()
        .map(|(f, c)| c.frozen_successes as f64 - f.frozen_successes as f64)
        .collect();
    let mean = |xs: &[f64]| xs.iter().sum::<f64>() / xs.len() as f64;
    let reached_diffs: Vec<f64> = pairs
        .iter()
        .map(|(f, c)| reached(c) as u8 as f64 - reached(f) as u8 as f64)
        .collect();
    let faster = match (&arms.ccs.criterion_interval, &arms.fcs.criterion_interval) {
        (Some(c), Some(f)) => c.median < f.median,
        _ => false,
    };
    Tests {
        description: format!(
            "paired by seed. Criterion interval: runs that never met the criterion within {} intervals count as {} \
             (censored); Wilcoxon signed-rank (exact, zero differences dropped) and sign test on FCS minus CCS, \
             McNemar (exact) on reached / not reached, log-rank on the time to criterion with censoring at the cap, \
             Kaplan-Meier curves; effect sizes with percentile bootstrap 95% intervals over the pairs ({} resamples). \
             Secondary: the unpaired two-sided Mann-Whitney U (normal approximation, tie and continuity corrections)",
            cfg.max_intervals,
            cfg.max_intervals + 1,
            crate::stats::BOOTSTRAP_RESAMPLES
        ),
        wilcoxon_p: w.p_value,
        wilcoxon: w,
        sign_test: sign,
        sign_test_p: sign_p,
        mcnemar,
        mcnemar_p,
        log_rank_p: lr.p_value,
        log_rank: lr,
        frozen_wilcoxon: wilcoxon(&frozen_diffs),
        mann_whitney_p: mw.as_ref().map_or(1.0, |m| m.p_value),
        mann_whitney: mw,
        effects: Effects {
            criterion_difference: bootstrap(&diffs, mean),
            rank_biserial: bootstrap(&diffs, rank_biserial),
            reached_difference: bootstrap(&reached_diffs, mean),
            frozen_difference: bootstrap(&frozen_diffs, mean),
        },
        ccs_median_faster: faster,
    }
}

/// The paired differences of the primary measure, `other` minus `base`, in seed order.
pub fn curve_differences(base: &[RunSummary], other: &[RunSummary]) -> Vec<f64> {
    base.iter()
        .zip(other)
        .map(|(b, o)| o.curve_successes as f64 - b.curve_successes as f64)
        .collect()
}

/// The primary outcome of `other` against `base` on the same seeds.
pub fn primary(
    cfg: &ExperimentConfig,
    (base_name, base): (&str, &[RunSummary]),
    (other_name, other): (&str, &[RunSummary]),
) -> Primary {
    let k = cfg.curve_episodes();
    let diffs = curve_differences(base, other);
    let w = wilcoxon(&diffs);
    let mean = |xs: &[f64]| xs.iter().sum::<f64>() / xs.len() as f64;
    let effect = bootstrap(&diffs, mean);
    let (value, low, high) = effect.map_or((0.0, 0.0, 0.0), |e| (e.value, e.low, e.high));
    let alpha = cfg.primary.alpha;
    let favours = if w.p_value < alpha && value > 0.0 {
        other_name
    } else if w.p_value < alpha && value < 0.0 {
        base_name
    } else {
        FAVOURS_NONE
    };
    Primary {
        measure: format!(
            "successes in the first {k} training episodes of a run (the area under its learning \
             curve; every run trains at least these episodes, even past the criterion)"
        ),
        test: format!(
            "paired by seed: two-sided exact Wilcoxon signed-rank test of {other_name} minus \
             {base_name} (zero differences dropped) at alpha {alpha}; effect: the mean paired \
             difference with its percentile bootstrap 95% interval ({} resamples)",
            crate::stats::BOOTSTRAP_RESAMPLES
        ),
        episodes: k,
        best_possible: k,
        base: base_name.into(),
        other: other_name.into(),
        p: w.p_value,
        wilcoxon: w,
        effect: value,
        ci_low: low,
        ci_high: high,
        rank_biserial: bootstrap(&diffs, rank_biserial),
        alpha,
        favours: favours.into(),
    }
}

/// `(time, event)` of each run: the criterion interval, or censored at the cap.
fn survival(runs: &[RunSummary], cfg: &ExperimentConfig) -> Vec<(f64, bool)> {
    runs.iter()
        .map(|r| match r.criterion_interval {
            Some(c) => (c as f64, true),
            None => (cfg.max_intervals as f64, false),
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
            .map(|r| run_summary(r, cfg))
            .collect()
    };
    let arms = Arms {
        fcs: arm_summary(pick(Arm::Fcs), cfg),
        ccs: arm_summary(pick(Arm::Ccs), cfg),
    };
    let identical_seeds: Vec<u64> = seeds
        .iter()
        .copied()
        .filter(|&s| {
            let run = |arm| results.iter().find(|r| r.arm == arm && r.seed == s);
            matches!((run(Arm::Fcs), run(Arm::Ccs)), (Some(f), Some(c)) if identical(f, c))
        })
        .collect();
    let episodes: u64 = results.iter().map(|r| r.episodes.len() as u64).sum();
    let p = &cfg.primary;
    Summary {
        config: cfg.clone(),
        seeds: seeds.to_vec(),
        primary: primary(
            cfg,
            (Arm::Fcs.name(), &arms.fcs.runs),
            (Arm::Ccs.name(), &arms.ccs.runs),
        ),
        power: pairs_needed(
            &curve_differences(&arms.fcs.runs, &arms.ccs.runs),
            p.effect,
            p.alpha,
            p.power,
        ),
        tests: tests(cfg, &arms),
        kaplan_meier: KaplanMeier {
            fcs: kaplan_meier(&survival(&arms.fcs.runs, cfg)),
            ccs: kaplan_meier(&survival(&arms.ccs.runs, cfg)),
        },
        arms,
        identical_pairs: identical_seeds.len(),
        identical_seeds,
        wall_seconds: seconds,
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

fn fmt_estimate(e: &Option<Estimate>) -> String {
    e.map_or("-".into(), |e| {
        format!("{:.2} (95% CI {:.2} to {:.2})", e.value, e.low, e.high)
    })
}

/// `s` with its first letter in upper case.
fn capitalised(s: &str) -> String {
    let mut c = s.chars();
    c.next()
        .map_or(String::new(), |f| f.to_uppercase().chain(c).collect())
}

/// The human-readable summary.
pub fn markdown(s: &Summary) -> String {
    let mut m = String::new();
    m.push_str("# FCS against CCS\n\n");
    let seeds = match (s.seeds.first(), s.seeds.last()) {
        (Some(a), Some(b)) => format!("seeds {a}..{b}"),
        _ => "no seeds".into(),
    };
    m.push_str(&format!(
        "{} paired seeds ({seeds}), world `{}`, intervals of {} episodes, criterion: {} successive intervals with more than {} successes, cap {} intervals; frozen evaluation: {} new episodes with learning off.\n\n",
        s.seeds.len(),
        s.config.world,
        s.config.interval_episodes,
        s.config.criterion.run,
        s.config.criterion.successes,
        s.config.max_intervals,
        s.config.frozen_episodes,
    ));
    let p = &s.primary;
    m.push_str(&format!(
        "## Primary outcome\n\n{} (best possible {}).\n\n| arm | mean | median | runs at the best possible value |\n|---|---|---|---|\n",
        capitalised(&p.measure),
        p.best_possible
    ));
    for (name, a) in [("FCS", &s.arms.fcs), ("CCS", &s.arms.ccs)] {
        m.push_str(&format!(
            "| {name} | {:.1} | {} | {:.0}% |\n",
            a.curve_successes_mean,
            fmt_spread(&a.curve_successes),
            100.0 * a.floor_share
        ));
    }
    let w = &s.power;
    m.push_str(&format!(
        "\nCCS minus FCS: {:.1} successes (95% CI {:.1} to {:.1}); rank-biserial {}; Wilcoxon signed-rank W+ = {:.1} over {} non-zero differences, p = {:.4}: favours **{}** at alpha {}.\n\n\
         Power: {} pairs give {:.0}% power against a shift of {} successes (from these {} pairs' differences, sd {:.1}); this study has {}.\n\n",
        p.effect,
        p.ci_low,
        p.ci_high,
        fmt_estimate(&p.rank_biserial),
        p.wilcoxon.w_plus,
        p.wilcoxon.n,
        p.p,
        p.favours,
        p.alpha,
        w.pairs_needed.map_or("more than 5000".into(), |n| n.to_string()),
        100.0 * w.target,
        w.effect,
        w.from_pairs,
        w.sd_difference,
        s.seeds.len(),
    ));
    m.push_str("## The paper's criterion and the secondary outcomes\n\n");
    m.push_str("| arm | reached criterion | criterion interval, median | frozen successes, median | no-match share, median | bias changed GA runs, median | successes in interval 1 |\n|---|---|---|---|---|---|---|\n");
    for (name, a) in [("FCS", &s.arms.fcs), ("CCS", &s.arms.ccs)] {
        m.push_str(&format!(
            "| {name} | {}/{} | {} | {} | {:.3} | {} | {} |\n",
            a.reached,
            a.runs.len(),
            fmt_spread(&a.criterion_interval),
            fmt_spread(&a.frozen_successes),
            a.no_match_share_median,
            a.bias_changed_share_median
                .map_or("-".into(), |b| format!("{b:.3}")),
            fmt_spread(&a.first_interval_successes),
        ));
    }
    let t = &s.tests;
    m.push_str(&format!(
        "\nPaired tests (CCS against FCS, {} pairs, {} identical episode for episode):\n\n\
         - Wilcoxon signed-rank on the criterion interval: W+ = {:.1} over {} non-zero differences ({} ties), exact p = {:.4}\n\
         - sign test: CCS earlier in {}, FCS earlier in {}, tied {}: p = {:.4}\n\
         - McNemar on reached: both {}, FCS only {}, CCS only {}, neither {}: p = {:.4}\n\
         - log-rank on the time to criterion: chi2 = {:.2}, p = {:.4}\n\
         - frozen successes, Wilcoxon signed-rank: p = {:.4}\n\
         - effect sizes (bootstrap 95% CI): criterion interval FCS minus CCS {}; rank-biserial {}; reached share CCS minus FCS {}; frozen successes CCS minus FCS {}\n",
        s.seeds.len(),
        s.identical_pairs,
        t.wilcoxon.w_plus,
        t.wilcoxon.n,
        t.wilcoxon.zeros,
        t.wilcoxon_p,
        t.sign_test.ccs_earlier,
        t.sign_test.fcs_earlier,
        t.sign_test.ties,
        t.sign_test_p,
        t.mcnemar.both,
        t.mcnemar.fcs_only,
        t.mcnemar.ccs_only,
        t.mcnemar.neither,
        t.mcnemar_p,
        t.log_rank.chi2,
        t.log_rank_p,
        t.frozen_wilcoxon.p_value,
        fmt_estimate(&t.effects.criterion_difference),
        fmt_estimate(&t.effects.rank_biserial),
        fmt_estimate(&t.effects.reached_difference),
        fmt_estimate(&t.effects.frozen_difference),
    ));
    if let Some(mw) = &t.mann_whitney {
        m.push_str(&format!(
            "\nSecondary, unpaired: Mann-Whitney U (CCS vs FCS, criterion interval): U = {:.1}, z = {:.2}, p = {:.4}, rank-biserial r = {:.2} \
             (P(CCS earlier) = {:.2}). CCS median faster: {}.\n",
            mw.u, mw.z, mw.p_value, mw.rank_biserial, mw.prob_a_below_b, t.ccs_median_faster
        ));
    }
    m.push_str(&format!(
        "\n## Per seed\n\nCriterion interval (- never within the cap) and successes of the trained robot in the {} frozen evaluation episodes (learning off, the same worlds for both arms).\n\n\
         | seed | FCS criterion | CCS criterion | FCS frozen | CCS frozen | FCS no-match | CCS no-match | CCS bias changed | CCS protected rules |\n|---|---|---|---|---|---|---|---|---|\n",
        s.config.frozen_episodes
    ));
    let crit = |r: &RunSummary| r.criterion_interval.map_or("-".into(), |c| c.to_string());
    let opt = |x: Option<f64>, digits: usize| x.map_or("-".into(), |v| format!("{v:.digits$}"));
    for (f, c) in s.arms.fcs.runs.iter().zip(&s.arms.ccs.runs) {
        m.push_str(&format!(
            "| {} | {} | {} | {} | {} | {:.3} | {:.3} | {} | {} |\n",
            f.seed,
            crit(f),
            crit(c),
            f.frozen_successes,
            c.frozen_successes,
            f.no_match_share,
            c.no_match_share,
            opt(c.bias_changed_share, 3),
            opt(c.mean_protected_rules, 1),
        ));
    }
    m.push_str(&format!(
        "\nWall time {:.1} s on {} threads, {:.0} episodes/s.\n",
        s.wall_seconds, s.threads, s.episodes_per_second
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_ranges() {
        let r = |s: &str| s.parse::<SeedRange>().map(SeedRange::seeds);
        assert_eq!(r("3"), Ok(vec![1, 2, 3]));
        assert_eq!(r("101..103"), Ok(vec![101, 102, 103]));
        assert_eq!(r("5..=5"), Ok(vec![5]));
        assert!(r("0").is_err(), "a bare 0 names no seeds");
        assert!(r("9..3").is_err());
        assert!(r("a..3").is_err());
    }
}
