//! A tiny study end to end: determinism across thread counts, summary.json round trip and its
//! agreement with the CSVs, and the `cfcs` binary writing every file and figure.

use std::path::Path;
use std::process::Command;

use cfcs_cli::compare::{run_all, summarise, write_summary, Summary};
use cfcs_cli::output::{read_intervals, write_run_csvs};
use cfcs_experiment::config::{CriterionConfig, ExperimentConfig};
use cfcs_experiment::experiment::{train, Arm};

const TINY: &str = r#"
interval_episodes = 6
max_intervals = 3
activation_intervals = 2
trajectory_episodes = 2
frozen_episodes = 4
[criterion]
successes = 1
run = 2
[sim.episode]
max_steps = 40
[learner.rules]
rule_count = 20
[learner.rule_ga]
interval = 25
[learner.slga]
window = 60
"#;

fn tiny() -> ExperimentConfig {
    let c: ExperimentConfig = toml::from_str(TINY).unwrap();
    c.validate().unwrap();
    c
}

fn pool(n: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .unwrap()
}

/// The deterministic part of a summary (wall times and thread count removed).
fn deterministic(mut s: Summary) -> Summary {
    s.wall_seconds = 0.0;
    s.threads = 0;
    s.episodes_per_second = 0.0;
    for r in s.arms.fcs.runs.iter_mut().chain(s.arms.ccs.runs.iter_mut()) {
        r.seconds = 0.0;
    }
    s
}

#[test]
fn compare_is_identical_with_one_and_two_threads() {
    let cfg = tiny();
    let seeds = [1, 2, 3];
    let one = pool(1).install(|| run_all(&cfg, &seeds, &|_| {}).unwrap());
    let two = pool(2).install(|| run_all(&cfg, &seeds, &|_| {}).unwrap());
    assert_eq!(one.len(), 6);
    for (a, b) in one.iter().zip(&two) {
        assert_eq!((a.arm, a.seed), (b.arm, b.seed));
        assert_eq!(a.episodes, b.episodes);
        assert_eq!(a.intervals, b.intervals);
        assert_eq!(a.activations, b.activations);
        assert_eq!(a.learner.save_json(), b.learner.save_json());
    }
    let s1 = deterministic(summarise(&cfg, &seeds, &one, 1.0));
    let s2 = deterministic(summarise(&cfg, &seeds, &two, 1.0));
    assert_eq!(s1, s2);
}

#[test]
fn arms_share_seeded_episodes_and_differ_only_by_the_slga() {
    let cfg = tiny();
    let f = train(&cfg, Arm::Fcs, 7, &mut |_| {}).unwrap();
    let c = train(&cfg, Arm::Ccs, 7, &mut |_| {}).unwrap();
    // Paired: the same initial rule base and the same worlds, episode for episode; the
    // configurations differ only by the SLGA switch.
    assert!(!f.learner.config().slga.enabled && c.learner.config().slga.enabled);
    assert_eq!(f.initial_rules, c.initial_rules);
    assert_eq!(f.initial_rules.len(), cfg.learner.rules.rule_count);
    let shorter = f.episode_seeds.len().min(c.episode_seeds.len());
    assert!(shorter >= cfg.interval_episodes as usize);
    assert_eq!(f.episode_seeds[..shorter], c.episode_seeds[..shorter]);
    let mut fc = f.learner.config().clone();
    fc.slga.enabled = true;
    assert_eq!(&fc, c.learner.config());
    // A different seed is a different pair.
    let other = train(&cfg, Arm::Fcs, 8, &mut |_| {}).unwrap();
    assert_ne!(other.initial_rules, f.initial_rules);
    assert_ne!(other.episode_seeds[0], f.episode_seeds[0]);
    assert_eq!(f.episodes.len() as u64 % cfg.interval_episodes as u64, 0);
    assert!(f.episodes.iter().all(|e| e.biased_decisions == 0));
    // Criterion bookkeeping agrees with the interval rows.
    for r in [&f, &c] {
        let succ = r.successes();
        assert_eq!(
            r.criterion_interval,
            cfcs_experiment::criterion::criterion_interval(&succ, &cfg.criterion)
        );
        let total: u32 = r.episodes.iter().filter(|e| e.success).count() as u32;
        assert_eq!(total, succ.iter().sum::<u32>());
    }
}

#[test]
fn summary_round_trips_and_matches_the_csvs() {
    let cfg = tiny();
    let seeds = [4, 5];
    let results = run_all(&cfg, &seeds, &|_| {}).unwrap();
    let s = summarise(&cfg, &seeds, &results, 2.5);
    let dir = tempfile::tempdir().unwrap();
    write_summary(dir.path(), &s).unwrap();
    let back: Summary =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(back, s);
    for r in &results {
        let prefix = format!("{}_seed{}", r.arm.name(), r.seed);
        write_run_csvs(dir.path(), &prefix, r).unwrap();
        let rows = read_intervals(&dir.path().join(format!("{prefix}_intervals.csv"))).unwrap();
        let arm = if r.arm == Arm::Fcs {
            &back.arms.fcs
        } else {
            &back.arms.ccs
        };
        let run = arm.runs.iter().find(|x| x.seed == r.seed).unwrap();
        assert_eq!(
            rows.iter().map(|x| x.successes).collect::<Vec<_>>(),
            run.successes
        );
        assert_eq!(rows, r.intervals);
    }
    let md = std::fs::read_to_string(dir.path().join("summary.md")).unwrap();
    assert!(md.contains("Mann-Whitney") && md.contains("Wilcoxon") && md.contains("McNemar"));
    // The keys other tools read.
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    for arm in ["fcs", "ccs"] {
        let a = &v["arms"][arm];
        assert!(a["reached"].is_u64(), "{arm}");
        assert!(a["frozen_success_median"].is_number(), "{arm}");
        let nm = a["no_match_share_median"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&nm));
    }
    let b = v["arms"]["ccs"]["bias_changed_share_median"]
        .as_f64()
        .unwrap();
    assert!((0.0..=1.0).contains(&b));
    assert!(v["arms"]["fcs"]["bias_changed_share_median"].is_null());
    for t in [
        "wilcoxon_p",
        "sign_test_p",
        "mcnemar_p",
        "log_rank_p",
        "mann_whitney_p",
    ] {
        let p = v["tests"][t].as_f64().unwrap_or_else(|| panic!("{t}"));
        assert!((0.0..=1.0).contains(&p), "{t} = {p}");
    }
    assert!(v["identical_pairs"].is_u64());
    assert_eq!(v["seeds"], serde_json::json!([4, 5]));
    // The primary outcome and its power, under the keys other tools read.
    let p = &v["primary"];
    assert!(p["measure"]
        .as_str()
        .unwrap()
        .contains("successes in the first"));
    assert!(p["test"].as_str().unwrap().contains("Wilcoxon"));
    for k in ["p", "effect", "ci_low", "ci_high"] {
        assert!(p[k].is_number(), "primary.{k}");
    }
    assert!(p["ci_low"].as_f64() <= p["ci_high"].as_f64());
    assert!(["ccs", "fcs", "none"].contains(&p["favours"].as_str().unwrap()));
    let k = cfg.curve_episodes();
    for (arm, runs) in [("fcs", &s.arms.fcs.runs), ("ccs", &s.arms.ccs.runs)] {
        let f = v["arms"][arm]["floor_share"].as_f64().unwrap();
        let at = runs
            .iter()
            .filter(|r| r.curve_successes as u64 == k)
            .count();
        assert_eq!(f, at as f64 / runs.len() as f64, "{arm}");
    }
    let mean_diff = s
        .arms
        .ccs
        .runs
        .iter()
        .zip(&s.arms.fcs.runs)
        .map(|(c, f)| c.curve_successes as f64 - f.curve_successes as f64)
        .sum::<f64>()
        / 2.0;
    assert!((p["effect"].as_f64().unwrap() - mean_diff).abs() < 1e-9);
    assert_eq!(v["power"]["effect"].as_f64(), Some(cfg.primary.effect));
    assert!(v["power"].get("pairs_needed").is_some());
    assert!(v["wall_seconds"].is_number());
    // Frozen evaluation: the same worlds for both arms of a pair, counted per run.
    for r in &results {
        let run = run_of(&back, r.arm, r.seed);
        assert_eq!(run.frozen_successes, r.frozen_successes);
        assert_eq!(run.frozen_episodes, cfg.frozen_episodes);
        assert!(r.frozen_successes <= cfg.frozen_episodes);
    }
}

fn run_of(s: &Summary, arm: Arm, seed: u64) -> &cfcs_cli::compare::RunSummary {
    let a = if arm == Arm::Fcs {
        &s.arms.fcs
    } else {
        &s.arms.ccs
    };
    a.runs.iter().find(|x| x.seed == seed).unwrap()
}

#[test]
fn criterion_config_defaults_are_the_papers() {
    let c = CriterionConfig::default();
    assert_eq!((c.successes, c.run), (60, 5));
    assert_eq!(ExperimentConfig::default().interval_episodes, 100);
}

fn assert_png(path: &Path) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        bytes.starts_with(b"\x89PNG"),
        "{} is not a PNG",
        path.display()
    );
    assert!(
        bytes.len() > 2000,
        "{} is suspiciously small",
        path.display()
    );
}

#[test]
fn the_binary_writes_every_file_and_figure() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("tiny.toml");
    std::fs::write(&cfg, TINY).unwrap();
    let out = dir.path().join("study");
    let st = Command::new(env!("CARGO_BIN_EXE_cfcs"))
        .args(["compare", "--seeds", "2..3", "--threads", "2", "--config"])
        .arg(&cfg)
        .arg("--out")
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    for f in [
        "fig6_success.png",
        "fig7_trajectories.png",
        "fig8_activated_rules.png",
        "fig9_biased_rules.png",
        "fig_km_criterion.png",
        "fig_primary.png",
    ] {
        assert_png(&out.join(f));
    }
    let panels = dir.path().join("panels.png");
    let st = Command::new(env!("CARGO_BIN_EXE_cfcs"))
        .arg("study-figure")
        .arg("--study")
        .arg(format!("one={}", out.join("summary.json").display()))
        .arg("--study")
        .arg(format!("two={}", out.join("summary.json").display()))
        .arg("--out")
        .arg(&panels)
        .status()
        .unwrap();
    assert!(st.success());
    assert_png(&panels);
    for f in [
        "summary.json",
        "summary.md",
        "runs/ccs_seed2_episodes.csv",
        "runs/fcs_seed3_intervals.csv",
    ] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let tr = dir.path().join("train");
    let st = Command::new(env!("CARGO_BIN_EXE_cfcs"))
        .args(["train", "--seed", "3", "--arm", "fcs", "--config"])
        .arg(&cfg)
        .arg("--out")
        .arg(&tr)
        .status()
        .unwrap();
    assert!(st.success());
    for f in [
        "episodes.csv",
        "intervals.csv",
        "summary.json",
        "learner_state.json",
        "rules.json",
    ] {
        assert!(tr.join(f).is_file(), "{f} missing");
    }
    assert_png(&tr.join("fig7_trajectories.png"));
    // Fig. 7's evaluation episodes are counted in the summary.
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(tr.join("summary.json")).unwrap()).unwrap();
    let ev = &s["evaluation"];
    assert_eq!(ev["episodes"], 2, "trajectory_episodes: {s}");
    let reached = ev["successes"].as_u64().unwrap();
    assert!(reached <= 2);
    // `cfcs evaluate` of the saved state on the same episodes counts the same.
    let o = Command::new(env!("CARGO_BIN_EXE_cfcs"))
        .args(["evaluate", "--seed", "3", "--episodes", "2", "--config"])
        .arg(&cfg)
        .arg("--state")
        .arg(tr.join("learner_state.json"))
        .output()
        .unwrap();
    assert!(o.status.success());
    let line = String::from_utf8(o.stdout).unwrap();
    assert!(
        line.starts_with(&format!(
            "{reached}/2 episodes reach the light with learning off"
        )),
        "{line}"
    );
    // A state file that is not one fails with a message.
    let o = Command::new(env!("CARGO_BIN_EXE_cfcs"))
        .args(["evaluate", "--state"])
        .arg(tr.join("intervals.csv"))
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("loading the learner state"));
    // The saved state and rule file load back.
    let state = std::fs::read_to_string(tr.join("learner_state.json")).unwrap();
    cfcs::Learner::load_json(&state).unwrap();
    cfcs::RuleFile::from_json(&std::fs::read_to_string(tr.join("rules.json")).unwrap()).unwrap();
    // A bad configuration fails with a message, not a panic.
    std::fs::write(&cfg, "interval_episodes = 0").unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_cfcs"))
        .args(["train", "--config"])
        .arg(&cfg)
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("interval_episodes"));
}

fn paper_literal() -> ExperimentConfig {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/paper-literal.toml");
    ExperimentConfig::from_file(&path).unwrap()
}

#[test]
fn the_paper_literal_preset_is_the_literal_reading() {
    let c = paper_literal();
    assert_eq!(c.learner, cfcs::CfcsConfig::paper_literal());
    // Only the learner differs from the defaults.
    assert_eq!(
        ExperimentConfig {
            learner: ExperimentConfig::default().learner,
            ..c
        },
        ExperimentConfig::default()
    );
    assert_ne!(
        cfcs::CfcsConfig::paper_literal(),
        cfcs::CfcsConfig::default()
    );
}

#[test]
fn the_paper_literal_preset_reproduces_the_study_before_issue_11() {
    // Seed 2, FCS, first two intervals, as the pre-issue-11 code ran them (its default study's
    // runs/fcs_seed2_episodes.csv): 58 and 88 successes, 22,013 steps, 1,645 distinct rules
    // summed over the episodes.
    let cfg = ExperimentConfig {
        max_intervals: 2,
        frozen_episodes: 0,
        ..paper_literal()
    };
    let r = train(&cfg, Arm::Fcs, 2, &mut |_| {}).unwrap();
    assert_eq!(r.successes(), vec![58, 88]);
    assert_eq!(r.steps, 22_013);
    let distinct: usize = r.episodes.iter().map(|e| e.distinct_rules).sum();
    assert_eq!(distinct, 1_645);
}

#[test]
fn the_ablations_switch_off_one_interaction_each() {
    use cfcs_cli::ablation::{condition, ARMS};
    use cfcs_cli::compare::{identical, run_arms};
    // Every decision observed and pairs of rules as individuals, so that extraction counts
    // occurrences even in runs this short (the default observes rewarded episodes only).
    let mut cfg = tiny();
    cfg.learner.slga.observe = cfcs::config::Observe::All;
    cfg.learner.slga.length = 2;
    let seeds = [1, 2, 3];
    let results = run_arms(&cfg, &seeds, &ARMS, &|_| {}).unwrap();
    let run = |arm: Arm, seed: u64| {
        results
            .iter()
            .find(|r| r.arm == arm && r.seed == seed)
            .unwrap()
    };
    // Without bias the SLGA changes nothing the classifier module does: FCS, run for run.
    for &s in &seeds {
        assert!(
            identical(run(Arm::CcsNoBias, s), run(Arm::Fcs, s)),
            "seed {s}"
        );
    }
    // Without extraction or without regulation the protected rules differ from CCS's.
    for arm in [Arm::CcsNoExtraction, Arm::CcsNoRegulation] {
        assert!(
            seeds
                .iter()
                .any(|&s| !identical(run(arm, s), run(Arm::Ccs, s))),
            "{arm} ran as CCS on every seed"
        );
    }
    let c = condition("tiny", &cfg, &seeds, &results, 1.0);
    assert_eq!(c.arms.len(), ARMS.len());
    let no_bias = c.arms.iter().find(|a| a.arm == Arm::CcsNoBias).unwrap();
    assert_eq!(no_bias.identical_to_fcs, seeds.len());
    for x in &c.contrasts {
        assert!(x.primary_p_holm >= x.primary.p && x.primary_p_holm <= 1.0);
    }
}

#[test]
fn the_ablation_command_writes_its_tables_and_figure() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = dir.path().join("tiny.toml");
    std::fs::write(&cfg, TINY).unwrap();
    let out = dir.path().join("ablation");
    let st = Command::new(env!("CARGO_BIN_EXE_cfcs"))
        .args(["ablation", "--seeds", "1..2", "--threads", "2", "--config"])
        .arg(&cfg)
        .arg("--out")
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    assert_png(&out.join("fig_ablation.png"));
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("ablation.json")).unwrap()).unwrap();
    let arms: Vec<&str> = v["conditions"][0]["arms"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["arm"].as_str().unwrap())
        .collect();
    assert_eq!(
        arms,
        [
            "fcs",
            "ccs",
            "ccs-no-extraction",
            "ccs-no-regulation",
            "ccs-no-bias"
        ]
    );
    let md = std::fs::read_to_string(out.join("ablation.md")).unwrap();
    assert!(md.contains("ccs-no-bias"), "{md}");
}

#[test]
fn the_criterion_command_says_when_training_is_done() {
    let ask = |succ: &str| -> String {
        let o = Command::new(env!("CARGO_BIN_EXE_cfcs"))
            .args([
                "criterion",
                "--above",
                "80",
                "--run",
                "2",
                "--primary-episodes",
                "400",
                "--interval-episodes",
                "100",
                "--max-intervals",
                "6",
                "--successes",
                succ,
            ])
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        String::from_utf8(o.stdout).unwrap().trim().to_string()
    };
    assert_eq!(ask("90,90"), "2 continue");
    assert_eq!(ask("90,90,10,10"), "2 stop");
    assert_eq!(ask("10,10,10,10,90"), "none continue");
    assert_eq!(ask("0,0,0,0,0,0"), "none stop");
}
