//! `cfcs_brain`: the coevolutionary fuzzy classifier system as a ROS 2 node. Subscribes to the
//! eight IR ranges (`ir0`..`ir7`; the six front ones are perceived) and `camera/image_raw`,
//! assembles one perception per step, decides, publishes `cmd_vel`, `/cfcs/rules` and
//! `/diagnostics`. Episodes end through the `cfcs/end_episode` service (with the reward);
//! per-step rewards may arrive on `cfcs/reward`. State: `cfcs/save_state`, `cfcs/load_state`,
//! periodic atomic checkpoints.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{bail, Result};
use cfcs::Learner;
use cfcs_experiment::config::ExperimentConfig;
use cfcs_experiment::experiment::learner_seed;
use cfcs_ros::args::{RosArgs, Value};
use cfcs_ros::brain::{read_state, Brain, Sync};
use cfcs_ros::convert::Wheels;
use cfcs_ros::msg::{
    Clock, DiagnosticArray, DiagnosticStatus, EndEpisode, Float64, Header, Image, KeyValue, Range,
    RuleBase, StateFile, StateFileResponse, Time, Twist, TwistStamped,
};
use cfcs_ros::node::{self, best_effort, period_timer, reliable, shutdown_signal, Shell, Throttle};
use cfcs_ros::params::{common_specs, non_negative, positive, Params, Spec};
use cfcs_ros::profile::Profile;
use futures::stream::{select_all, StreamExt};
use ros2_client::ros2::LogLevel;

fn specs() -> Vec<Spec> {
    let mut v = common_specs();
    v.extend([
        Spec::new("seed", Value::Integer(1), "run seed; the learner's random streams derive from it as in `cfcs train --seed`"),
        Spec::new("slga", Value::Bool(true), "true: the proposed CCS (SLGA on); false: the plain FCS"),
        Spec::new("config_file", Value::String(String::new()), "experiment TOML (as `cfcs train --config`); its learner section is used. Empty: defaults"),
        Spec::new("learning", Value::Bool(true), "false: act only, learn nothing (needs state_file)").dynamic(),
        Spec::new("state_file", Value::String(String::new()), "learner state to load at start (from save_state, a checkpoint or `cfcs train`)"),
        Spec::new("resume", Value::Bool(false), "start from checkpoint_path when it exists (after a crash), else as configured"),
        Spec::new("checkpoint_path", Value::String(String::new()), "file for periodic checkpoints and the default of save_state/load_state (empty: none)"),
        Spec::new("checkpoint_every", Value::Integer(0), "episodes between checkpoints (0: none)").checked(non_negative),
        Spec::new("rules_period", Value::Integer(100), "decisions between /cfcs/rules messages, also sent at each episode end (0: episode ends only)").checked(non_negative),
        Spec::new("profile", Value::String("sim".into()), "topic profile: sim (our simulator: ir0..ir7, camera/image_raw, Twist cmd_vel, exact sync) or webots (webots_ros2: /<robot_name>/ds0..ds7, /<robot_name>/camera/image_color, TwistStamped /<robot_name>/cmd_vel, latest sync, best-effort sensors)")
            .checked(|v| match v { Value::String(s) => Profile::new(s, "robot", "", "", "").map(|_| ()), _ => Ok(()) }),
        Spec::new("robot_name", Value::String("Khepera".into()), "webots profile: the robot's node name, prefix of its device topics"),
        Spec::new("ir_prefix", Value::String(String::new()), "IR topic prefix instead of the profile's (e.g. ps for an e-puck's ps0..ps7); empty: the profile's"),
        Spec::new("cmd_vel_type", Value::String(String::new()), "twist or twist_stamped instead of the profile's; empty: the profile's"),
        Spec::new("sync", Value::String(String::new()), "exact: ranges and image with the same stamp make a perception (our simulator); latest: each image with the latest fresh ranges (real robots); empty: the profile's")
            .checked(|v| match v { Value::String(s) if s.is_empty() => Ok(()),
                Value::String(s) => Sync::parse(s).map(|_| ()), _ => Ok(()) }),
        Spec::new("sensor_timeout", Value::Double(1.0), "seconds without a perception after which the brain reports stale sensors (and, with sync latest, stops the wheels)").checked(positive),
        Spec::new("camera_width", Value::Integer(80), "image width the rule base expects; other sizes are rescaled").checked(positive),
        Spec::new("camera_height", Value::Integer(60), "image height the rule base expects").checked(positive),
        Spec::new("max_wheel_speed", Value::Double(0.15), "m/s at wheel action 1 (Khepera: see docs)").checked(positive),
        Spec::new("wheel_separation", Value::Double(0.052), "m between the wheels (Khepera I: 0.052)").checked(positive),
        Spec::new("diagnostics_period", Value::Double(1.0), "seconds between /diagnostics messages (0: none)").checked(non_negative),
    ]);
    v
}

fn make_learner(params: &Params) -> Result<(Learner, Option<String>)> {
    let checkpoint = params.string("checkpoint_path");
    if params.bool("resume") && !checkpoint.is_empty() && Path::new(&checkpoint).exists() {
        let mut l = read_state(Path::new(&checkpoint))?;
        l.set_learning(params.bool("learning"));
        let why = format!(
            "resumed from checkpoint {checkpoint} ({} episodes)",
            l.counters().episodes
        );
        return Ok((l, Some(why)));
    }
    let state = params.string("state_file");
    if !state.is_empty() {
        let mut l = read_state(Path::new(&state))?;
        l.set_learning(params.bool("learning"));
        return Ok((l, Some(format!("loaded {state}"))));
    }
    if !params.bool("learning") {
        bail!("learning is false but no state_file is given: a brain that does not learn needs a trained rule base");
    }
    let mut cfg = match params.string("config_file").as_str() {
        "" => ExperimentConfig::default(),
        f => ExperimentConfig::from_file(Path::new(f))?,
    };
    cfg.learner.slga.enabled = params.bool("slga");
    let l = Learner::from_seed(cfg.learner, learner_seed(params.i64("seed") as u64))?;
    Ok((l, None))
}

fn state_path(req: &str, params: &Params) -> Option<PathBuf> {
    let p = if req.is_empty() {
        params.string("checkpoint_path")
    } else {
        req.to_string()
    };
    (!p.is_empty()).then(|| PathBuf::from(p))
}

async fn run(args: RosArgs) -> Result<()> {
    let (params, warnings) = Params::new(specs(), &args.params)?;
    let (learner, origin) = make_learner(&params)?;
    let wheels = Wheels {
        max_speed: params.f64("max_wheel_speed"),
        separation: params.f64("wheel_separation"),
    };
    let profile = Profile::new(
        &params.string("profile"),
        &params.string("robot_name"),
        &params.string("ir_prefix"),
        &params.string("cmd_vel_type"),
        &params.string("sync"),
    )
    .map_err(anyhow::Error::msg)?;
    let sync = profile.sync;
    let sensor_timeout = Duration::from_secs_f64(params.f64("sensor_timeout"));
    let mut brain = Brain::new(
        learner,
        params.i64("camera_width") as usize,
        params.i64("camera_height") as usize,
        wheels,
        sync,
    )
    .with_rules_period(params.i64("rules_period") as u64)
    .with_staleness(sensor_timeout);

    let (_ctx, mut sh) = Shell::new(args, &params)?;
    for w in warnings {
        sh.log(LogLevel::Warn, &w);
    }
    // Lock-step needs every message; a real robot's stream may drop some (best effort also
    // matches reliable publishers).
    let sensor_qos = if sync == Sync::Exact {
        reliable(5)
    } else {
        best_effort(5)
    };
    let ranges = (0..8)
        .map(|i| sh.subscription::<Range>(&profile.ir_topics[i], sensor_qos.clone()))
        .collect::<Result<Vec<_>>>()?;
    let image = sh.subscription::<Image>(&profile.camera, sensor_qos.clone())?;
    let reward = sh.subscription::<Float64>("cfcs/reward", reliable(10))?;
    // Best effort: receives from reliable (our simulator) and best-effort (ClockQoS) clocks.
    let clock = sh.subscription::<Clock>("/clock", best_effort(1))?;
    let cmd = if profile.stamped {
        Command::Stamped(sh.publisher::<TwistStamped>(&profile.cmd_vel, reliable(5))?)
    } else {
        Command::Twist(sh.publisher::<Twist>(&profile.cmd_vel, reliable(5))?)
    };
    let rules = sh.publisher::<RuleBase>("cfcs/rules", reliable(5))?;
    let diag = sh.publisher::<DiagnosticArray>("/diagnostics", reliable(10))?;
    let end = sh.server::<EndEpisode>("cfcs/end_episode")?;
    let save = sh.server::<StateFile>("cfcs/save_state")?;
    let load = sh.server::<StateFile>("cfcs/load_state")?;
    tokio::spawn(sh.node.spinner()?.spin());
    if let Some(o) = &origin {
        sh.log(LogLevel::Info, o);
    }
    let fq = sh.args.fully_qualified_node();
    sh.log(
        LogLevel::Info,
        &format!(
            "{fq} up: {} rules, SLGA {}, learning {}, profile {}, sync {:?}, domain {}",
            brain.learner().rules().len(),
            brain.learner().config().slga.enabled,
            brain.learner().learning(),
            params.string("profile"),
            sync,
            node::domain_id()?
        ),
    );

    let mut range_stream = select_all(
        ranges
            .iter()
            .enumerate()
            .map(|(i, s)| Box::pin(s.async_stream().map(move |m| (i, m)))),
    );
    let mut images = Box::pin(image.async_stream());
    let mut rewards = Box::pin(reward.async_stream());
    let mut clocks = Box::pin(clock.async_stream());
    let mut sim_time: Option<Time> = None;
    let now = |sim_time: Option<Time>| {
        if params.bool("use_sim_time") {
            sim_time.unwrap_or_default()
        } else {
            Time::now()
        }
    };
    let mut ends = end.requests();
    let mut saves = save.requests();
    let mut loads = load.requests();
    let diag_period = params.f64("diagnostics_period");
    let mut diag_tick = period_timer(diag_period);
    let mut watchdog = period_timer((sensor_timeout.as_secs_f64() / 4.0).min(0.25));
    let mut throttle = Throttle::new(Duration::from_secs(5));
    let mut stale_reported = false;
    let mut moving = false;
    let checkpoint_every = params.i64("checkpoint_every") as u64;
    let stop = shutdown_signal();
    tokio::pin!(stop);
    loop {
        let out = tokio::select! {
            sig = &mut stop => {
                sh.log(LogLevel::Info, &format!("{sig}: shutting down"));
                break;
            }
            Some((i, m)) = range_stream.next() => match m {
                Ok((r, _)) => brain.on_range(i, &r, Instant::now()),
                Err(e) => { if throttle.hit("range_read") { sh.log(LogLevel::Warn, &format!("ir{i}: unreadable message: {e:?}")); } continue; }
            },
            Some(m) = images.next() => match m {
                Ok((img, _)) => brain.on_image(&img, Instant::now()),
                Err(e) => { if throttle.hit("image_read") { sh.log(LogLevel::Warn, &format!("image: unreadable message: {e:?}")); } continue; }
            },
            Some(m) = clocks.next() => {
                if let Ok((c, _)) = m {
                    sim_time = Some(c.clock);
                }
                continue;
            }
            Some(m) = rewards.next() => {
                if let Ok((r, _)) = m {
                    if !brain.reward(r.data) && throttle.hit("reward") {
                        sh.log(LogLevel::Warn, &format!("reward {} refused: not finite", r.data));
                    }
                }
                continue;
            }
            Some(r) = ends.next() => {
                let Ok((id, req)) = r else { continue };
                if let Some(w) = end.await_client(&id).await { sh.log(LogLevel::Warn, &w); }
                let resp = brain.end_episode(req.episode, req.reward);
                if !resp.success && throttle.hit("end_reward") {
                    sh.log(LogLevel::Warn, &resp.message);
                }
                let _ = rules.publish(brain.rules_msg(Header { stamp: now(sim_time), frame_id: String::new() }));
                let episodes = resp.episodes;
                let _ = end.reply(id, resp);
                if checkpoint_every > 0 && episodes % checkpoint_every == 0 {
                    if let Some(p) = state_path("", &params) {
                        match brain.save(&p) {
                            Ok(()) => tracing::debug!("checkpoint {}", p.display()),
                            Err(e) => sh.log(LogLevel::Error, &format!("checkpoint {} failed: {e:#}", p.display())),
                        }
                    }
                }
                continue;
            }
            Some(r) = saves.next() => {
                let Ok((id, req)) = r else { continue };
                if let Some(w) = save.await_client(&id).await { sh.log(LogLevel::Warn, &w); }
                let resp = match state_path(&req.path, &params) {
                    None => StateFileResponse { success: false, message: "no path given and checkpoint_path is empty".into(), path: String::new() },
                    Some(p) => match brain.save(&p) {
                        Ok(()) => StateFileResponse { success: true, message: String::new(), path: p.display().to_string() },
                        Err(e) => StateFileResponse { success: false, message: format!("{e:#}"), path: p.display().to_string() },
                    },
                };
                let _ = save.reply(id, resp);
                continue;
            }
            Some(r) = loads.next() => {
                let Ok((id, req)) = r else { continue };
                if let Some(w) = load.await_client(&id).await { sh.log(LogLevel::Warn, &w); }
                let resp = match state_path(&req.path, &params) {
                    None => StateFileResponse { success: false, message: "no path given and checkpoint_path is empty".into(), path: String::new() },
                    Some(p) => match brain.load(&p) {
                        Ok(()) => {
                            brain.set_learning(params.bool("learning"));
                            sh.log(LogLevel::Info, &format!("loaded learner state {}", p.display()));
                            StateFileResponse { success: true, message: String::new(), path: p.display().to_string() }
                        }
                        Err(e) => StateFileResponse { success: false, message: e.to_string(), path: p.display().to_string() },
                    },
                };
                let _ = load.reply(id, resp);
                continue;
            }
            _ = watchdog.tick() => {
                // Sensors silent: with a real robot (latest sync) stop the wheels once; in
                // lock-step the world waits for us anyway, so nothing is sent.
                let stale = brain.last_perception.is_none_or(|t| t.elapsed() > sensor_timeout);
                if stale && !stale_reported {
                    if sync == Sync::Latest && moving {
                        cmd.publish(Twist::default(), now(sim_time));
                        moving = false;
                    }
                    stale_reported = true;
                    if brain.last_perception.is_some() {
                        sh.log(LogLevel::Warn, &format!("no complete perception for {:.1} s: sensors stale", sensor_timeout.as_secs_f64()));
                    }
                } else if !stale && stale_reported {
                    stale_reported = false;
                }
                continue;
            }
            _ = diag_tick.tick(), if diag_period > 0.0 => {
                let stale = brain.last_perception.is_none_or(|t| t.elapsed() > sensor_timeout);
                let _ = diag.publish(diagnostics(&mut brain, &fq, stale, now(sim_time)));
                continue;
            }
        };
        match out {
            Ok(Some(o)) => {
                if brain.learner().learning() != params.bool("learning") {
                    brain.set_learning(params.bool("learning"));
                }
                if stale_reported {
                    sh.log(LogLevel::Info, "sensors back: deciding again");
                    stale_reported = false;
                }
                cmd.publish(o.twist, now(sim_time));
                moving = o.twist != Twist::default();
                if let Some(r) = o.rules {
                    let _ = rules.publish(r);
                }
            }
            Ok(None) => {}
            Err(why) => {
                if throttle.hit(why.key()) {
                    sh.log(
                        LogLevel::Warn,
                        &format!(
                            "input refused: {why} [{} refused so far]",
                            brain.rejected_total()
                        ),
                    );
                }
            }
        }
    }
    Ok(())
}

/// The wheel command publisher of the profile.
enum Command {
    Twist(ros2_client::Publisher<Twist>),
    Stamped(ros2_client::Publisher<TwistStamped>),
}

impl Command {
    fn publish(&self, twist: Twist, stamp: Time) {
        // A full history waits 100 ms at most; the next decision supersedes a lost command.
        match self {
            Command::Twist(p) => drop(p.publish(twist)),
            Command::Stamped(p) => drop(p.publish(TwistStamped {
                header: Header {
                    stamp,
                    frame_id: "base_link".into(),
                },
                twist,
            })),
        }
    }
}

fn diagnostics(brain: &mut Brain, name: &str, stale: bool, stamp: Time) -> DiagnosticArray {
    let lat = brain.take_latency();
    let l = brain.learner();
    let c = l.counters();
    let kv = |k: &str, v: String| KeyValue {
        key: k.into(),
        value: v,
    };
    let strengths: Vec<f64> = l.rules().rules().iter().map(|r| r.strength).collect();
    let max = strengths.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let mut values = vec![
        kv("steps", c.steps.to_string()),
        kv("episodes", c.episodes.to_string()),
        kv(
            "step_latency_mean_us",
            format!(
                "{:.1}",
                if lat.count > 0 {
                    lat.sum / lat.count as f64 * 1e6
                } else {
                    0.0
                }
            ),
        ),
        kv("step_latency_max_us", format!("{:.1}", lat.max * 1e6)),
        kv("decisions_in_period", lat.count.to_string()),
        kv("rejected_inputs", brain.rejected_total().to_string()),
        kv("duplicate_perceptions", brain.duplicates.to_string()),
        kv("rules", strengths.len().to_string()),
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
    } else if brain.rejected_total() > 0 {
        (
            DiagnosticStatus::WARN,
            format!("{} inputs refused", brain.rejected_total()),
        )
    } else {
        (DiagnosticStatus::OK, "running".to_string())
    };
    DiagnosticArray {
        header: Header {
            stamp,
            frame_id: String::new(),
        },
        status: vec![DiagnosticStatus {
            level,
            name: format!("{name}: brain"),
            message,
            hardware_id: "cfcs_brain".into(),
            values,
        }],
    }
}

fn main() -> ExitCode {
    node::node_main(
        "cfcs_brain",
        "the CFCS learner as a ROS 2 node",
        &specs(),
        run,
    )
}
