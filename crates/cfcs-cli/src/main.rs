//! The `cfcs` command: train one robot, or compare FCS against CCS over paired seeds, and draw
//! the paper's Figs. 6-9.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use cfcs_cli::compare::{run_all, run_summary, summarise, write_summary, SeedRange, Summary};
use cfcs_cli::{figures, output};
use cfcs_experiment::config::ExperimentConfig;
use cfcs_experiment::experiment::{evaluate, train, train_observed, world_of, Arm, RunResult};
use clap::Parser;
use indicatif::{ProgressBar, ProgressStyle};
use khepera::render::Panel;

mod args;

use args::{Cli, Cmd};

/// A study's summary.json.
fn read_summary(path: &Path) -> Result<cfcs_cli::compare::Summary> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))
}

/// The configuration of a file or of a shipped preset (defaults when neither).
fn load_either(config: Option<&Path>, preset: Option<&str>) -> Result<ExperimentConfig> {
    match preset {
        Some(name) => Ok(ExperimentConfig::preset(name)?),
        None => load(config),
    }
}

fn load(config: Option<&Path>) -> Result<ExperimentConfig> {
    match config {
        Some(p) => Ok(ExperimentConfig::from_file(p)?),
        None => Ok(ExperimentConfig::default()),
    }
}

/// `cfcs run-files`: a run's files from its raw episode records (`cfcs_cli::records`).
fn cmd_run_files(
    config: Option<PathBuf>,
    records: PathBuf,
    out: PathBuf,
    max_intervals: Option<u32>,
    meta: Option<String>,
) -> Result<()> {
    use cfcs_cli::records::{read_records, summary_json, summary_md, RunFiles, RunMeta};
    let mut cfg = match &config {
        Some(p) if p.extension().is_some_and(|e| e == "json") => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            serde_json::from_str(&text).with_context(|| format!("parsing {}", p.display()))?
        }
        c => load(c.as_deref())?,
    };
    if let Some(m) = max_intervals {
        cfg.max_intervals = m;
    }
    let files = RunFiles::from_records(&cfg, &read_records(&records)?)?;
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    output::write_rows(&out.join("episodes.csv"), &files.episodes)?;
    output::write_rows(&out.join("intervals.csv"), &files.intervals)?;
    if let Some(m) = meta {
        let m: RunMeta = serde_json::from_str(&m).context("parsing --meta")?;
        let json = summary_json(&cfg, &files, &m);
        std::fs::write(
            out.join("summary.json"),
            serde_json::to_string_pretty(&json)?,
        )?;
        std::fs::write(out.join("summary.md"), summary_md(&cfg, &files, &m))?;
    }
    println!("{}", serde_json::to_string(&files)?);
    Ok(())
}

fn bar(len: u64, template: &str) -> ProgressBar {
    let pb = ProgressBar::new(len);
    pb.set_style(
        ProgressStyle::with_template(template)
            .expect("valid template")
            .progress_chars("=> "),
    );
    pb
}

/// How many of `runs` reached the light.
fn reached(runs: &[khepera::Run]) -> usize {
    runs.iter().filter(|r| r.success).count()
}

/// Fig. 7's panel: the first `trajectory_episodes` of the frozen evaluation, titled with
/// their count and the whole frozen evaluation's (`frozen` successes of `frozen_episodes`).
fn trajectories_panel(
    cfg: &ExperimentConfig,
    learner: &cfcs::Learner,
    seed: u64,
    title: &str,
    frozen: u32,
) -> Result<Panel> {
    let runs = evaluate(cfg, learner, seed, cfg.trajectory_episodes, false)?;
    let ok = reached(&runs);
    Ok(Panel {
        title: format!(
            "{title} seed {seed}, frozen: {ok}/{} shown, {frozen}/{} reach",
            runs.len(),
            cfg.frozen_episodes
        ),
        runs,
    })
}

/// The frozen evaluation of a learner: successes in `cfg.frozen_episodes` new episodes with
/// learning off, as `cfcs train` and `cfcs compare` count them.
fn frozen(cfg: &ExperimentConfig, learner: &cfcs::Learner, seed: u64) -> Result<usize> {
    Ok(reached(&evaluate(
        cfg,
        learner,
        seed,
        cfg.frozen_episodes,
        false,
    )?))
}

fn cmd_train(
    config: Option<PathBuf>,
    seed: u64,
    arm: Arm,
    out: PathBuf,
    record: Option<PathBuf>,
) -> Result<()> {
    let cfg = load(config.as_deref())?;
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let pb = bar(
        cfg.max_intervals as u64,
        "{elapsed_precise} [{bar:40}] interval {pos}/{len} {msg}",
    );
    let mut on_interval = |row: &cfcs_experiment::experiment::IntervalRow| {
        pb.set_message(format!(
            "successes {}/{} (mean {:.0} steps)",
            row.successes, cfg.interval_episodes, row.mean_steps
        ));
        pb.inc(1);
    };
    let r = match &record {
        None => train(&cfg, arm, seed, &mut on_interval)?,
        Some(path) => {
            use cfcs_wire::record::{InProcess, Recorder, DEFAULT_RULES_PERIOD};
            let rec = Recorder::create(path)?;
            // The brain's defaults: its cadence of /cfcs/rules, the configuration's wheels.
            let wheels = cfcs_wire::convert::Wheels::of(&cfg.sim.robot);
            let mut obs = InProcess::new(rec, seed, DEFAULT_RULES_PERIOD, wheels);
            let r = train_observed(&cfg, arm, seed, &mut on_interval, &mut obs)?;
            let (counts, bytes) = obs.finish()?;
            let size = std::fs::metadata(path)?.len();
            println!(
                "recorded {} messages on {} topics ({:.1} MB of messages, {:.1} MB on disk, {:.2} MB per 1,000 steps) to {}",
                counts.values().sum::<u64>(),
                counts.len(),
                bytes as f64 / 1e6,
                size as f64 / 1e6,
                size as f64 / 1e3 / r.steps.max(1) as f64,
                path.display()
            );
            r
        }
    };
    pb.finish();
    output::write_run_csvs(&out, "", &r)?;
    std::fs::write(out.join("learner_state.json"), r.learner.save_json())?;
    std::fs::write(
        out.join("rules.json"),
        r.learner.rules().to_file().to_json(),
    )?;
    let summary = run_summary(&r, &cfg);
    let world = world_of(&cfg)?;
    let panel = trajectories_panel(
        &cfg,
        &r.learner,
        r.seed,
        &arm.name().to_uppercase(),
        r.frozen_successes,
    )?;
    let (evaluated, ok) = (panel.runs.len(), reached(&panel.runs));
    let json = serde_json::json!({
        "config": cfg,
        "arm": arm,
        "run": summary,
        // Fig. 7's episodes: the trained learner with learning off.
        "evaluation": { "episodes": evaluated, "successes": ok },
        "frozen": { "episodes": cfg.frozen_episodes, "successes": r.frozen_successes },
    });
    std::fs::write(
        out.join("summary.json"),
        serde_json::to_string_pretty(&json)?,
    )?;
    khepera::render::draw_trajectories(&out.join("fig7_trajectories.png"), &world, &[panel])?;
    figures::fig6(
        &out.join("fig6_success.png"),
        &cfg,
        &[(arm, std::slice::from_ref(&summary))],
    )?;
    println!(
        "{} seed {seed}: criterion {} after {} episodes, {} steps in {:.1} s ({:.0} steps/s); no rule matched at {:.1}% of decisions; learning off, {ok}/{evaluated} Fig. 7 episodes and {}/{} frozen evaluation episodes reach the light; results in {}",
        arm.name(),
        r.criterion_interval.map_or("not reached".into(), |c| format!("held at interval {c}")),
        r.episodes.len(),
        r.steps,
        r.seconds,
        r.steps as f64 / r.seconds,
        100.0 * r.no_match_share(),
        r.frozen_successes,
        cfg.frozen_episodes,
        out.display()
    );
    Ok(())
}

fn cmd_figures(config: Option<PathBuf>, dir: PathBuf, seed: u64, arm: Arm) -> Result<()> {
    let cfg = load(config.as_deref())?;
    let intervals = output::read_intervals(&dir.join("intervals.csv"))?;
    let successes: Vec<u32> = intervals.iter().map(|i| i.successes).collect();
    let state = dir.join("learner_state.json");
    let learner = if state.exists() {
        Some(cfcs::Learner::load_json(&std::fs::read_to_string(&state)?)?)
    } else {
        None
    };
    let frozen_successes = match &learner {
        Some(l) => frozen(&cfg, l, seed)? as u32,
        None => 0,
    };
    let counters = learner.as_ref().map(|l| l.counters().clone());
    let summary = cfcs_cli::compare::RunSummary {
        seed,
        criterion_interval: cfcs_experiment::criterion::criterion_interval(
            &successes,
            &cfg.criterion,
        ),
        // Whole intervals within the counted episodes (Fig. 6 does not draw it).
        curve_successes: intervals
            .iter()
            .take((cfg.curve_episodes() / cfg.interval_episodes as u64) as usize)
            .map(|i| i.successes)
            .sum(),
        episodes: intervals.len() as u64 * cfg.interval_episodes as u64,
        steps: intervals
            .iter()
            .map(|i| (i.mean_steps * cfg.interval_episodes as f64).round() as u64)
            .sum(),
        frozen_successes,
        frozen_episodes: if learner.is_some() {
            cfg.frozen_episodes
        } else {
            0
        },
        no_match_share: counters.as_ref().map_or(0.0, |c| {
            c.no_match_decisions as f64 / (c.steps as f64).max(1.0)
        }),
        bias_changed_share: None,
        mean_protected_rules: None,
        seconds: 0.0,
        successes,
    };
    figures::fig6(
        &dir.join("fig6_success.png"),
        &cfg,
        &[(arm, std::slice::from_ref(&summary))],
    )?;
    if let Some(learner) = &learner {
        let panel = trajectories_panel(
            &cfg,
            learner,
            seed,
            &arm.name().to_uppercase(),
            frozen_successes,
        )?;
        println!(
            "learning off, {}/{} Fig. 7 episodes and {frozen_successes}/{} frozen evaluation episodes reach the light",
            reached(&panel.runs),
            panel.runs.len(),
            cfg.frozen_episodes
        );
        khepera::render::draw_trajectories(
            &dir.join("fig7_trajectories.png"),
            &world_of(&cfg)?,
            &[panel],
        )?;
    }
    println!("figures written to {}", dir.display());
    Ok(())
}

fn cmd_evaluate(
    config: Option<PathBuf>,
    state: PathBuf,
    seed: u64,
    episodes: u32,
    learning: bool,
) -> Result<()> {
    let cfg = load(config.as_deref())?;
    let text =
        std::fs::read_to_string(&state).with_context(|| format!("reading {}", state.display()))?;
    let learner = cfcs::Learner::load_json(&text)
        .with_context(|| format!("loading the learner state {}", state.display()))?;
    let runs = evaluate(&cfg, &learner, seed, episodes, learning)?;
    let ok: Vec<_> = runs.iter().filter(|r| r.success).collect();
    let steps: usize = ok.iter().map(|r| r.poses.len().saturating_sub(1)).sum();
    println!(
        "{}/{} episodes reach the light with learning {}{} (evaluation stream of seed {seed})",
        ok.len(),
        runs.len(),
        if learning { "on" } else { "off" },
        if ok.is_empty() {
            String::new()
        } else {
            format!(
                ", in {:.0} steps on average",
                steps as f64 / ok.len() as f64
            )
        },
    );
    Ok(())
}

/// A rayon pool of `threads` workers (all cores when `None`).
fn thread_pool(threads: Option<usize>) -> Result<rayon::ThreadPool> {
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(t) = threads {
        pool = pool.num_threads(t);
    }
    Ok(pool.build()?)
}

fn cmd_ablation(
    presets: Vec<String>,
    configs: Vec<PathBuf>,
    seeds: SeedRange,
    threads: Option<usize>,
    out: PathBuf,
) -> Result<()> {
    use cfcs_cli::ablation::{condition, description, markdown, Ablation, ARMS};
    let mut conditions: Vec<(String, ExperimentConfig)> = Vec::new();
    let presets = if presets.is_empty() && configs.is_empty() {
        vec!["default".to_string(), "obstacles".to_string()]
    } else {
        presets
    };
    for p in presets {
        conditions.push((p.clone(), ExperimentConfig::preset(&p)?));
    }
    for c in configs {
        conditions.push((c.display().to_string(), load(Some(&c))?));
    }
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let seeds = seeds.seeds();
    let pool = thread_pool(threads)?;
    let total = (conditions.len() * seeds.len() * ARMS.len()) as u64;
    let pb = bar(total, "{elapsed_precise} [{bar:40}] runs {pos}/{len} {msg}");
    let mut done = Vec::new();
    for (name, cfg) in &conditions {
        pb.set_message(name.clone());
        let start = Instant::now();
        let results =
            pool.install(|| cfcs_cli::compare::run_arms(cfg, &seeds, &ARMS, &|_| pb.inc(1)))?;
        let seconds = start.elapsed().as_secs_f64();
        done.push(pool.install(|| condition(name, cfg, &seeds, &results, seconds)));
    }
    pb.finish();
    let ablation = Ablation {
        description: description(),
        conditions: done,
    };
    std::fs::write(
        out.join("ablation.json"),
        serde_json::to_string_pretty(&ablation)?,
    )
    .context("writing ablation.json")?;
    let md = markdown(&ablation);
    std::fs::write(out.join("ablation.md"), &md).context("writing ablation.md")?;
    figures::fig_ablation(&out.join("fig_ablation.png"), &ablation)?;
    print!("{md}");
    println!("Results and figure in {}", out.display());
    Ok(())
}

fn cmd_compare(
    cfg: ExperimentConfig,
    seeds: SeedRange,
    threads: Option<usize>,
    out: PathBuf,
) -> Result<()> {
    let seeds = seeds.seeds();
    let runs_dir = out.join("runs");
    std::fs::create_dir_all(&runs_dir)
        .with_context(|| format!("creating {}", runs_dir.display()))?;
    let n = seeds.len() as u64;
    let pool = thread_pool(threads)?;
    let pb = bar(2 * n, "{elapsed_precise} [{bar:40}] runs {pos}/{len} {msg}");
    let start = Instant::now();
    let results = pool.install(|| {
        run_all(&cfg, &seeds, &|r| {
            pb.set_message(format!(
                "last: {} seed {} {}",
                r.arm.name(),
                r.seed,
                r.criterion_interval
                    .map_or("never reached the criterion".into(), |c| format!(
                        "criterion at interval {c}"
                    ))
            ));
            pb.inc(1);
        })
    })?;
    let seconds = start.elapsed().as_secs_f64();
    pb.finish();
    let summary = pool.install(|| summarise(&cfg, &seeds, &results, seconds));
    write_summary(&out, &summary)?;
    for r in &results {
        output::write_run_csvs(&runs_dir, &format!("{}_seed{}", r.arm.name(), r.seed), r)?;
    }
    draw_comparison(&cfg, &out, &summary, &results)?;
    print!("{}", cfcs_cli::compare::markdown(&summary));
    println!("Results and figures in {}", out.display());
    Ok(())
}

/// Figs. 6-9 and the Kaplan-Meier curves of a comparison. Fig. 7 shows the first seed's trained
/// robots of both arms.
fn draw_comparison(
    cfg: &ExperimentConfig,
    out: &Path,
    summary: &Summary,
    results: &[RunResult],
) -> Result<()> {
    figures::fig6(
        &out.join("fig6_success.png"),
        cfg,
        &[
            (Arm::Fcs, &summary.arms.fcs.runs),
            (Arm::Ccs, &summary.arms.ccs.runs),
        ],
    )?;
    figures::fig_km(&out.join("fig_km_criterion.png"), cfg, summary)?;
    figures::fig_primary(&out.join("fig_primary.png"), cfg, summary)?;
    let world = world_of(cfg)?;
    // Trained robots of the study's first seed (not a chosen one): each panel's title gives
    // its frozen evaluation.
    let seed = summary.seeds.first().copied().context("no runs")?;
    let run_of = |arm: Arm, seed: u64| results.iter().find(|r| r.arm == arm && r.seed == seed);
    let (f, c) = (
        run_of(Arm::Fcs, seed).context("no FCS run")?,
        run_of(Arm::Ccs, seed).context("no CCS run")?,
    );
    figures::fig7(
        &out.join("fig7_trajectories.png"),
        &world,
        trajectories_panel(cfg, &f.learner, f.seed, "FCS", f.frozen_successes)?,
        trajectories_panel(cfg, &c.learner, c.seed, "CCS", c.frozen_successes)?,
    )?;
    let total = |arm: Arm| {
        let mut a = cfcs_experiment::experiment::Activations::default();
        for r in results.iter().filter(|r| r.arm == arm) {
            a.merge(&r.activations);
        }
        a
    };
    let (af, ac) = (total(Arm::Fcs), total(Arm::Ccs));
    figures::fig8(&out.join("fig8_activated_rules.png"), &af, &ac)?;
    figures::fig9(&out.join("fig9_biased_rules.png"), &ac)?;
    Ok(())
}

fn main() -> Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_writer(std::io::stderr)
        .init();
    match Cli::parse().cmd {
        Cmd::Train {
            config,
            seed,
            arm,
            out,
            record,
        } => cmd_train(config, seed, arm, out, record),
        Cmd::Compare {
            config,
            preset,
            seeds,
            threads,
            out,
        } => cmd_compare(
            load_either(config.as_deref(), preset.as_deref())?,
            seeds,
            threads,
            out,
        ),
        Cmd::Ablation {
            preset,
            config,
            seeds,
            threads,
            out,
        } => cmd_ablation(preset, config, seeds, threads, out),
        Cmd::StudyFigure { study, out } => {
            let mut studies = Vec::new();
            for st in &study {
                let (name, path) = st
                    .split_once('=')
                    .with_context(|| format!("--study {st:?} is not NAME=PATH"))?;
                studies.push((name.to_string(), read_summary(Path::new(path))?));
            }
            let panels: Vec<(&str, &cfcs_cli::compare::Summary)> =
                studies.iter().map(|(n, s)| (n.as_str(), s)).collect();
            figures::fig_primary_panels(&out, &panels)?;
            println!("{}", out.display());
            Ok(())
        }
        Cmd::Power {
            summary,
            effect,
            alpha,
            power,
        } => {
            let s = read_summary(&summary)?;
            let p = &s.config.primary;
            let diffs = cfcs_cli::compare::curve_differences(&s.arms.fcs.runs, &s.arms.ccs.runs);
            let w = cfcs_cli::power::pairs_needed(
                &diffs,
                effect.unwrap_or(p.effect),
                alpha.unwrap_or(p.alpha),
                power.unwrap_or(p.power),
            );
            println!("{}", serde_json::to_string_pretty(&w)?);
            Ok(())
        }
        Cmd::Figures {
            config,
            run,
            seed,
            arm,
        } => cmd_figures(config, run, seed, arm),
        Cmd::Config { config } => {
            println!("{}", serde_json::to_string(&load(config.as_deref())?)?);
            Ok(())
        }
        Cmd::Criterion {
            successes,
            above,
            run,
            primary_episodes,
            interval_episodes,
            max_intervals,
        } => {
            let c = cfcs_experiment::config::CriterionConfig {
                successes: above,
                run,
            };
            let held = cfcs_experiment::criterion::criterion_interval(&successes, &c)
                .map_or("none".to_string(), |i| i.to_string());
            match (primary_episodes, interval_episodes, max_intervals) {
                (Some(episodes), Some(interval_episodes), Some(max_intervals)) => {
                    let mut cfg = ExperimentConfig {
                        criterion: c,
                        interval_episodes,
                        max_intervals,
                        ..ExperimentConfig::default()
                    };
                    cfg.primary.episodes = episodes;
                    let done = cfg.training_done(&successes);
                    println!("{held} {}", if done { "stop" } else { "continue" });
                }
                _ => println!("{held}"),
            }
            Ok(())
        }
        Cmd::Evaluate {
            config,
            state,
            seed,
            episodes,
            learning,
        } => cmd_evaluate(config, state, seed, episodes, learning),
        Cmd::RunFiles {
            config,
            records,
            out,
            max_intervals,
            meta,
        } => cmd_run_files(config, records, out, max_intervals, meta),
    }
}
