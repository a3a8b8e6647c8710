//! `khepera_sim`: the simulated Khepera as a ROS 2 node. Publishes eight `sensor_msgs/Range`
//! (`ir0`..`ir7`), `camera/image_raw` (rgb8), `odom` (ground truth), `/clock` and
//! `episode_status`; takes `cmd_vel` (`geometry_msgs/Twist`); serves `reset_episode`.
//! Run with `--ros-args` as any ROS 2 node; parameters are listed by `--help`.

use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{Context as _, Result};
use cfcs_experiment::config::ExperimentConfig;
use cfcs_ros::args::{RosArgs, Value};
use cfcs_ros::msg::{
    Clock, DiagnosticArray, DiagnosticStatus, EpisodeStatus, Image, KeyValue, Odometry, Range,
    ResetEpisode, ResetEpisodeResponse, Twist,
};
use cfcs_ros::node::{self, period_timer, reliable, shutdown_signal, Shell, Throttle};
use cfcs_ros::params::{common_specs, non_negative, positive, Params, Spec};
use cfcs_ros::sim_node::{ClockMode, CommandEffect, Phase, ResetEffect, Sensors, SimCore};
use futures::StreamExt;
use khepera::WorldSpec;
use ros2_client::ros2::LogLevel;
use ros2_client::Publisher;

fn specs() -> Vec<Spec> {
    let mut v = common_specs();
    v.extend([
        Spec::new("clock_mode", Value::String("lock_step".into()),
            "lock_step: one world step per command answering the latest perception (deterministic, as fast as DDS allows); real_time: a fixed-rate timer")
            .checked(|v| match v { Value::String(s) => ClockMode::parse(s).map(|_| ()), _ => Ok(()) }),
        Spec::new("config_file", Value::String(String::new()),
            "experiment TOML (the file `cfcs train --config` takes); its world and sim sections are used. Empty: defaults"),
        Spec::new("world", Value::String(String::new()),
            "world name (fig4, obstacles) or TOML file; overrides the config file's"),
        Spec::new("real_time_factor", Value::Double(1.0), "real_time mode: simulated seconds per wall second").checked(positive),
        Spec::new("cmd_timeout", Value::Double(0.5), "real_time mode: seconds after which a silent cmd_vel stops the wheels (may change at run time)").checked(positive).dynamic(),
        Spec::new("resend_period", Value::Double(0.5), "lock_step mode: seconds after which an unanswered perception is sent again").checked(positive),
        Spec::new("frame_prefix", Value::String(String::new()), "prefix of frame ids, e.g. robot1/"),
        Spec::new("seed", Value::Integer(0), "real_time mode: run seed of the episode started at launch (episode 0)"),
        Spec::new("diagnostics_period", Value::Double(1.0), "seconds between /diagnostics messages (0: none)").checked(non_negative),
    ]);
    v
}

struct Pubs {
    ranges: Vec<Publisher<Range>>,
    image: Publisher<Image>,
    odom: Publisher<Odometry>,
    clock: Publisher<Clock>,
    status: Publisher<EpisodeStatus>,
    diagnostics: Publisher<DiagnosticArray>,
}

impl Pubs {
    fn sensors(&self, s: &Sensors) {
        let _ = self.clock.publish(s.clock);
        let _ = self.odom.publish(s.odom.clone());
        for (p, r) in self.ranges.iter().zip(&s.ranges) {
            let _ = p.publish(r.clone());
        }
        let _ = self.image.publish(s.image.clone());
    }

    fn ended(&self, st: EpisodeStatus, odom: Odometry, clock: Clock) {
        let _ = self.clock.publish(clock);
        let _ = self.odom.publish(odom);
        let _ = self.status.publish(st);
    }
}

fn diagnostics(core: &SimCore, name: &str) -> DiagnosticArray {
    let c = &core.counters;
    let kv = |k: &str, v: String| KeyValue {
        key: k.into(),
        value: v,
    };
    DiagnosticArray {
        header: Default::default(),
        status: vec![DiagnosticStatus {
            level: if c.rejected_commands > 0 {
                DiagnosticStatus::WARN
            } else {
                DiagnosticStatus::OK
            },
            name: format!("{name}: simulator"),
            message: format!("{:?} {:?}", core.mode(), core.phase()),
            hardware_id: "khepera_sim".into(),
            values: vec![
                kv("steps", c.steps.to_string()),
                kv("episodes", c.episodes.to_string()),
                kv("commands", c.commands.to_string()),
                kv("rejected_commands", c.rejected_commands.to_string()),
                kv("ignored_commands", c.ignored_commands.to_string()),
                kv("timeout_stops", c.timeout_stops.to_string()),
                kv("resends", c.resends.to_string()),
                kv("repeated_resets", c.repeated_resets.to_string()),
            ],
        }],
    }
}

async fn run(args: RosArgs) -> Result<()> {
    let (params, warnings) = Params::new(specs(), &args.params)?;
    let mut cfg = match params.string("config_file").as_str() {
        "" => ExperimentConfig::default(),
        f => ExperimentConfig::from_file(std::path::Path::new(f))?,
    };
    let world_name = params.string("world");
    if !world_name.is_empty() {
        cfg.world = world_name;
    }
    let world =
        WorldSpec::named_or_file(&cfg.world).with_context(|| format!("world {}", cfg.world))?;
    let mode = ClockMode::parse(&params.string("clock_mode")).map_err(anyhow::Error::msg)?;
    let mut core = SimCore::new(world, cfg.sim.clone(), mode, &params.string("frame_prefix"));

    let (_ctx, mut sh) = Shell::new(args, &params)?;
    for w in warnings {
        sh.log(LogLevel::Warn, &w);
    }
    let sensor_qos = reliable(5);
    let pubs = Pubs {
        ranges: (0..8)
            .map(|i| sh.publisher::<Range>(&format!("ir{i}"), sensor_qos.clone()))
            .collect::<Result<_>>()?,
        image: sh.publisher("camera/image_raw", sensor_qos.clone())?,
        odom: sh.publisher("odom", reliable(5))?,
        clock: sh.publisher("/clock", reliable(1))?,
        status: sh.publisher("episode_status", reliable(10))?,
        diagnostics: sh.publisher("/diagnostics", reliable(10))?,
    };
    let cmd = sh.subscription::<Twist>("cmd_vel", reliable(5))?;
    let reset = sh.server::<ResetEpisode>("reset_episode")?;
    tokio::spawn(sh.node.spinner()?.spin());
    let fq = sh.args.fully_qualified_node();
    sh.log(
        LogLevel::Info,
        &format!(
            "{fq} up: {:?} mode, world {}, domain {}",
            mode,
            cfg.world,
            node::domain_id()?
        ),
    );

    if mode == ClockMode::RealTime {
        let (st, s) = core.reset(params.i64("seed") as u64, 0);
        let _ = pubs.status.publish(st);
        pubs.sensors(&s);
    }
    let dt = core.sim().params().dt as f64;
    let tick_period = match mode {
        ClockMode::RealTime => Duration::from_secs_f64(dt / params.f64("real_time_factor")),
        ClockMode::LockStep => Duration::from_secs_f64(params.f64("resend_period") / 2.0),
    };
    let mut ticker = tokio::time::interval(tick_period);
    ticker.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Skip);
    let diag_period = params.f64("diagnostics_period");
    let mut diag = period_timer(diag_period);
    let resend = Duration::from_secs_f64(params.f64("resend_period"));
    let mut last_sent = Instant::now();
    let mut throttle = Throttle::new(Duration::from_secs(5));

    let mut cmds = Box::pin(cmd.async_stream());
    let mut resets = reset.requests();
    let stop = shutdown_signal();
    tokio::pin!(stop);
    loop {
        tokio::select! {
            sig = &mut stop => {
                sh.log(LogLevel::Info, &format!("{sig}: shutting down"));
                break;
            }
            Some(m) = cmds.next() => {
                let t = match m {
                    Ok((t, _)) => t,
                    Err(e) => {
                        if throttle.hit("cmd_read") { sh.log(LogLevel::Warn, &format!("cmd_vel unreadable: {e:?}")); }
                        continue;
                    }
                };
                let (effect, why) = core.command(&t, Instant::now());
                if let Some(why) = why {
                    if throttle.hit(why.key()) {
                        sh.log(LogLevel::Warn, &format!("cmd_vel refused ({why}); wheels stopped [{} so far]", core.counters.rejected_commands));
                    }
                }
                match effect {
                    CommandEffect::Stepped(s) => { pubs.sensors(&s); last_sent = Instant::now(); }
                    CommandEffect::Ended(st, odom, clock) => pubs.ended(st, *odom, clock),
                    CommandEffect::Stored | CommandEffect::Ignored => {}
                }
            }
            Some(r) = resets.next() => {
                let (id, req) = match r {
                    Ok(x) => x,
                    Err(e) => { sh.log(LogLevel::Warn, &format!("reset_episode request unreadable: {e:?}")); continue; }
                };
                // Only once the reply can be heard: a lost reply makes the client retry.
                if let Some(w) = reset.await_client(&id).await {
                    sh.log(LogLevel::Warn, &w);
                }
                let (seed, message) = match core.request_reset(*id.writer_gid.as_bytes(), req.run_seed, req.episode) {
                    ResetEffect::Started(st, s) => {
                        let seed = st.seed;
                        let _ = pubs.status.publish(st);
                        pubs.sensors(&s);
                        last_sent = Instant::now();
                        (seed, String::new())
                    }
                    ResetEffect::Repeated(st) => {
                        let seed = st.seed;
                        sh.log(LogLevel::Info, &format!("reset_episode: episode {} of run {} repeated by its client: a retry, answered without restarting it", req.episode, req.run_seed));
                        let _ = pubs.status.publish(st);
                        (seed, "a retry of the episode under way: not restarted (ask for another episode number to restart)".into())
                    }
                };
                if let Err(e) = reset.reply(id, ResetEpisodeResponse { success: true, message, seed }) {
                    sh.log(LogLevel::Warn, &format!("reset_episode response not sent: {e:#}"));
                }
            }
            _ = ticker.tick() => {
                match mode {
                    ClockMode::RealTime => match core.tick(Instant::now(), Duration::from_secs_f64(params.f64("cmd_timeout"))) {
                        Some(CommandEffect::Stepped(s)) => pubs.sensors(&s),
                        Some(CommandEffect::Ended(st, odom, clock)) => pubs.ended(st, *odom, clock),
                        _ => if let Some(s) = core.last_sensors() { pubs.sensors(s) },
                    },
                    ClockMode::LockStep => {
                        if core.phase() == Phase::Running && last_sent.elapsed() >= resend {
                            if let Some(s) = core.last_sensors() {
                                let s = s.clone();
                                pubs.sensors(&s);
                                core.counters.resends += 1;
                                last_sent = Instant::now();
                            }
                        }
                    }
                }
            }
            _ = diag.tick(), if diag_period > 0.0 => {
                let mut d = diagnostics(&core, &fq);
                d.header.stamp = core.now();
                let _ = pubs.diagnostics.publish(d);
            }
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    node::node_main(
        "khepera_sim",
        "the simulated Khepera robot as a ROS 2 node",
        &specs(),
        run,
    )
}
