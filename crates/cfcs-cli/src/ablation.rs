//! The ablation study: which of the SLGA's three interactions (extraction, regulation, bias)
//! matters, and where. On each condition (a configuration: a world and a learner) it runs FCS,
//! CCS and CCS without each interaction on the same paired seeds, and compares each CCS
//! variant with FCS and each ablation with CCS on the study's primary measure (with its effect
//! size and confidence interval), the frozen successes and the paper's criterion.

use serde::{Deserialize, Serialize};

use crate::compare::{
    arm_summary, censored, identical, primary, run_summary, ArmSummary, Primary, RunSummary,
};
use crate::stats::{bootstrap, wilcoxon, Estimate};
use cfcs_experiment::config::ExperimentConfig;
use cfcs_experiment::experiment::{Arm, RunResult};

/// The arms of the ablation, in order.
pub const ARMS: [Arm; 5] = Arm::ALL;

/// One arm of a condition.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AblationArm {
    /// Its name (`fcs`, `ccs`, `ccs-no-extraction`, ...).
    pub arm: Arm,
    /// Its runs and their aggregate.
    pub summary: ArmSummary,
    /// Pairs in which it ran identically to FCS, episode for episode.
    pub identical_to_fcs: usize,
}

/// One arm against another on the same seeds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Contrast {
    /// The primary outcome (`other` minus `base`).
    pub primary: Primary,
    /// Its p-value adjusted by Holm's method over the condition's contrasts.
    pub primary_p_holm: f64,
    /// Mean paired difference of the frozen successes, `other` minus `base`, with its
    /// bootstrap interval.
    pub frozen_difference: Option<Estimate>,
    /// Exact Wilcoxon p-value of the frozen successes' differences.
    pub frozen_p: f64,
    /// Mean paired difference of the censored criterion interval, `base` minus `other`
    /// (> 0: `other` met the criterion earlier), with its bootstrap interval.
    pub criterion_difference: Option<Estimate>,
    /// Exact Wilcoxon p-value of the criterion intervals' differences.
    pub criterion_p: f64,
}

/// One condition of the ablation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Condition {
    /// Its name (a preset's, or the configuration file's path).
    pub name: String,
    /// The configuration.
    pub config: ExperimentConfig,
    /// Seeds, paired across arms.
    pub seeds: Vec<u64>,
    /// The arms in [`ARMS`] order.
    pub arms: Vec<AblationArm>,
    /// Each CCS variant against FCS, then each ablation against CCS.
    pub contrasts: Vec<Contrast>,
    /// Wall time of the condition's runs (s); not part of the deterministic result.
    pub wall_seconds: f64,
}

/// The whole `ablation.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Ablation {
    /// What was compared, and how.
    pub description: String,
    /// The conditions, in the order given.
    pub conditions: Vec<Condition>,
}

/// The paired comparison of `other` with `base`.
pub fn contrast(
    cfg: &ExperimentConfig,
    (base_arm, base): (Arm, &[RunSummary]),
    (other_arm, other): (Arm, &[RunSummary]),
) -> Contrast {
    let mean = |xs: &[f64]| xs.iter().sum::<f64>() / xs.len() as f64;
    let frozen: Vec<f64> = base
        .iter()
        .zip(other)
        .map(|(b, o)| o.frozen_successes as f64 - b.frozen_successes as f64)
        .collect();
    let criterion: Vec<f64> = base
        .iter()
        .zip(other)
        .map(|(b, o)| censored(b, cfg) - censored(o, cfg))
        .collect();
    Contrast {
        primary: primary(cfg, (base_arm.name(), base), (other_arm.name(), other)),
        primary_p_holm: 1.0,
        frozen_difference: bootstrap(&frozen, mean),
        frozen_p: wilcoxon(&frozen).p_value,
        criterion_difference: bootstrap(&criterion, mean),
        criterion_p: wilcoxon(&criterion).p_value,
    }
}

/// The condition of finished runs (every arm of [`ARMS`] on every seed).
pub fn condition(
    name: &str,
    cfg: &ExperimentConfig,
    seeds: &[u64],
    results: &[RunResult],
    wall_seconds: f64,
) -> Condition {
    let runs_of = |arm: Arm| -> Vec<&RunResult> {
        seeds
            .iter()
            .filter_map(|&s| results.iter().find(|r| r.arm == arm && r.seed == s))
            .collect()
    };
    let summaries = |arm: Arm| -> Vec<RunSummary> {
        runs_of(arm)
            .into_iter()
            .map(|r| run_summary(r, cfg))
            .collect()
    };
    let fcs = runs_of(Arm::Fcs);
    let arms: Vec<AblationArm> = ARMS
        .iter()
        .map(|&arm| AblationArm {
            arm,
            identical_to_fcs: runs_of(arm)
                .iter()
                .zip(&fcs)
                .filter(|(a, f)| identical(a, f))
                .count(),
            summary: arm_summary(summaries(arm), cfg),
        })
        .collect();
    let runs = |arm: Arm| -> &[RunSummary] {
        &arms
            .iter()
            .find(|a| a.arm == arm)
            .expect("every arm ran")
            .summary
            .runs
    };
    let mut contrasts = Vec::new();
    for &arm in &ARMS[1..] {
        contrasts.push(contrast(cfg, (Arm::Fcs, runs(Arm::Fcs)), (arm, runs(arm))));
    }
    for &arm in &ARMS[2..] {
        contrasts.push(contrast(cfg, (Arm::Ccs, runs(Arm::Ccs)), (arm, runs(arm))));
    }
    let holm = holm(&contrasts.iter().map(|k| k.primary.p).collect::<Vec<_>>());
    for (k, p) in contrasts.iter_mut().zip(holm) {
        k.primary_p_holm = p;
    }
    Condition {
        name: name.into(),
        config: cfg.clone(),
        seeds: seeds.to_vec(),
        arms,
        contrasts,
        wall_seconds,
    }
}

/// Holm's step-down adjustment of `p`, in the same order: the family-wise error stays at
/// most alpha over all of them.
pub fn holm(p: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..p.len()).collect();
    order.sort_by(|&a, &b| p[a].total_cmp(&p[b]));
    let mut adjusted = vec![1.0; p.len()];
    let mut running = 0.0f64;
    for (rank, &i) in order.iter().enumerate() {
        running = running.max(((p.len() - rank) as f64 * p[i]).min(1.0));
        adjusted[i] = running;
    }
    adjusted
}

/// The description recorded in `ablation.json`.
pub fn description() -> String {
    "Each condition runs FCS, CCS and CCS without one of the SLGA's three interactions \
     (ccs-no-extraction: the SLGA's fitness is its rules' strength sum, N_m = 0; \
     ccs-no-regulation: an allele is dead once the rule it named is replaced; ccs-no-bias: \
     nothing is protected, so the classifier module runs exactly as FCS's) on the same paired \
     seeds. Contrasts: each CCS variant against FCS, then each ablation against CCS, on the \
     primary measure (mean paired difference with its bootstrap 95% interval, exact Wilcoxon \
     signed-rank, and its p-value adjusted by Holm's method over the condition's seven \
     contrasts), the frozen successes and the censored criterion interval."
        .into()
}

fn fmt_estimate(e: &Option<Estimate>) -> String {
    e.map_or("-".into(), |e| {
        format!("{:+.1} ({:+.1} to {:+.1})", e.value, e.low, e.high)
    })
}

/// The human-readable `ablation.md`.
pub fn markdown(a: &Ablation) -> String {
    let mut m = String::from("# Which interaction of the SLGA matters: the ablation\n\n");
    m.push_str(&a.description);
    m.push_str("\n\n");
    for c in &a.conditions {
        let (first, last) = (c.seeds.first(), c.seeds.last());
        m.push_str(&format!(
            "## {} (world `{}`, {} paired seeds{})\n\n",
            c.name,
            c.config.world,
            c.seeds.len(),
            match (first, last) {
                (Some(f), Some(l)) => format!(", {f}..{l}"),
                _ => String::new(),
            }
        ));
        m.push_str(&format!(
            "| arm | primary: successes in the first {} episodes, mean | median | reached criterion | frozen successes, median | identical to FCS |\n|---|---|---|---|---|---|\n",
            c.config.curve_episodes()
        ));
        for arm in &c.arms {
            let s = &arm.summary;
            m.push_str(&format!(
                "| {} | {:.1} | {} | {}/{} | {:.1} | {}/{} |\n",
                arm.arm,
                s.curve_successes_mean,
                s.curve_successes
                    .map_or("-".into(), |x| format!("{:.1}", x.median)),
                s.reached,
                s.runs.len(),
                s.frozen_success_median,
                arm.identical_to_fcs,
                s.runs.len()
            ));
        }
        m.push_str(
            "\n| contrast | primary difference (95% CI) | p | p, Holm | favours | frozen difference (95% CI) | p | criterion intervals earlier (95% CI) | p |\n|---|---|---|---|---|---|---|---|---|\n",
        );
        for k in &c.contrasts {
            let p = &k.primary;
            m.push_str(&format!(
                "| {} - {} | {:+.1} ({:+.1} to {:+.1}) | {:.4} | {:.4} | {} | {} | {:.4} | {} | {:.4} |\n",
                p.other,
                p.base,
                p.effect,
                p.ci_low,
                p.ci_high,
                p.p,
                k.primary_p_holm,
                p.favours,
                fmt_estimate(&k.frozen_difference),
                k.frozen_p,
                fmt_estimate(&k.criterion_difference),
                k.criterion_p,
            ));
        }
        m.push_str(&format!("\nWall time {:.1} s.\n\n", c.wall_seconds));
    }
    m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holm_adjusts_step_down_and_keeps_the_order() {
        // Sorted 0.01, 0.02, 0.04: 3 * 0.01, max(0.03, 2 * 0.02), max(0.04, 0.04).
        let a = holm(&[0.04, 0.01, 0.02]);
        for (x, y) in a.iter().zip([0.04, 0.03, 0.04]) {
            assert!((x - y).abs() < 1e-12, "{a:?}");
        }
        assert_eq!(holm(&[0.9, 0.5]), vec![1.0, 1.0]);
        assert!(holm(&[]).is_empty());
    }
}
