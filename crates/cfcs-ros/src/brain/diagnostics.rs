//! The brain's `/diagnostics`: step latency, refused inputs per reason, rule-base statistics,
//! stale sensors, stamps that went back or were missing. The level is about the period since the
//! previous message (WARN only if an input was refused in it), the counts are totals.

use crate::msg::{DiagnosticArray, DiagnosticStatus, Header, KeyValue, Time};

use super::BrainNode;

/// The diagnostics message now (it takes the latency of the period since the last one).
pub(super) fn message(brain: &mut BrainNode, stale: bool, stamp: Time) -> DiagnosticArray {
    let lat = brain.take_latency();
    let rejected_total = brain.rejected_total();
    let l = &brain.learner;
    let c = l.counters();
    let kv = |k: &str, v: String| KeyValue {
        key: k.into(),
        value: v,
    };
    let max = l
        .rules()
        .rules()
        .iter()
        .map(|r| r.strength)
        .fold(f64::NEG_INFINITY, f64::max);
    let mean_latency_us = if lat.count > 0 {
        lat.sum / lat.count as f64 * 1e6
    } else {
        0.0
    };
    let mut values = vec![
        kv("steps", c.steps.to_string()),
        kv("episodes", c.episodes.to_string()),
        kv("step_latency_mean_us", format!("{mean_latency_us:.1}")),
        kv("step_latency_max_us", format!("{:.1}", lat.max * 1e6)),
        kv("decisions_in_period", lat.count.to_string()),
        kv("rejected_inputs", rejected_total.to_string()),
        kv(
            "refused_in_period",
            (rejected_total - brain.rejected_at_last_report).to_string(),
        ),
        kv(
            "duplicate_perceptions",
            brain.assembly.duplicates.to_string(),
        ),
        kv("repeated_commands", brain.repeats.to_string()),
        kv("time_jumps_back", brain.assembly.jumps_back.to_string()),
        kv("unstamped_inputs", brain.assembly.unstamped.to_string()),
        kv("rules", l.rules().len().to_string()),
        kv("mean_strength", format!("{:.4}", l.rules().mean_strength())),
        kv("max_strength", format!("{max:.4}")),
        kv("ga_runs", c.ga_runs.to_string()),
        kv("replacements", c.replacements.to_string()),
        kv("covers", c.covers.to_string()),
        kv(
            "biased_rules",
            l.biased().iter().filter(|b| **b).count().to_string(),
        ),
        kv("learning", l.learning().to_string()),
        kv("sensors_stale", stale.to_string()),
    ];
    for (k, v) in &brain.rejected {
        values.push(kv(&format!("rejected_{k}"), v.to_string()));
    }
    let (level, message) = if stale {
        (
            DiagnosticStatus::STALE,
            "no complete perception within sensor_timeout".to_string(),
        )
    } else if rejected_total > brain.rejected_at_last_report {
        // The level is about the period since the last message; the totals stay in the values.
        (
            DiagnosticStatus::WARN,
            format!(
                "{} inputs refused since the last report ({rejected_total} in all)",
                rejected_total - brain.rejected_at_last_report
            ),
        )
    } else {
        (DiagnosticStatus::OK, "running".to_string())
    };
    brain.rejected_at_last_report = rejected_total;
    DiagnosticArray {
        header: Header {
            stamp,
            frame_id: String::new(),
        },
        status: vec![DiagnosticStatus {
            level,
            name: format!("{}: brain", brain.name),
            message,
            hardware_id: "cfcs_brain".into(),
            values,
        }],
    }
}
