//! `cfcs_record`: records the run's topics over DDS into an MCAP file (`cfcs_ros::record`): the
//! eight ranges, the camera image, `cmd_vel`, `odom`, `/clock`, `/cfcs/rules` and
//! `episode_status`, each message re-serialised exactly as our writers serialise it, logged at
//! simulated time (its header stamp; `/clock` its value; `cmd_vel`, which has no header, the
//! latest clock). SIGINT or SIGTERM ends the file. `sim_py/launch.py --record FILE` runs it.

use std::process::ExitCode;

use anyhow::Result;
use cfcs_ros::args::{RosArgs, Value};
use cfcs_ros::dds::reliable;
use cfcs_ros::msg::{Clock, EpisodeStatus, Image, Odometry, Range, RuleBase, Twist};
use cfcs_ros::params::{use_sim_time, NodeParams, ParamError, ParamTable, Spec};
use cfcs_ros::record::Recorder;
use cfcs_ros::run::{node_main, shutdown_signal};
use cfcs_ros::shell::Shell;
use cfcs_ros::topics::{brain, sim};
use futures::StreamExt;
use ros2_client::ros2::LogLevel::{Info, Warn};

/// The recorder's parameters.
struct RecordParams {
    path: String,
}

impl NodeParams for RecordParams {
    fn specs() -> Vec<Spec> {
        vec![
            use_sim_time(
                "accepted for ROS tools; log times are the messages' simulated stamps either way",
            ),
            Spec::new(
                "path",
                Value::String("cfcs.mcap".into()),
                "the MCAP file to write (created or truncated)",
            ),
        ]
    }

    fn read(t: &ParamTable) -> Result<Self, ParamError> {
        Ok(Self {
            path: t.string("path")?,
        })
    }
}

/// One arrival, its topic and its log time (nanoseconds; `None`: the latest clock).
enum Arrival {
    Range(usize, Range),
    Image(Image),
    Cmd(Twist),
    Odom(Box<Odometry>),
    Clock(Clock),
    Rules(RuleBase),
    Status(EpisodeStatus),
    Unreadable(&'static str, String),
}

/// A subscription's messages as arrivals (an undecodable one as `Unreadable`).
fn arrivals<'a, M: serde::de::DeserializeOwned + 'static>(
    s: &'a ros2_client::Subscription<M>,
    topic: &'static str,
    wrap: impl Fn(M) -> Arrival + 'a,
) -> futures::stream::LocalBoxStream<'a, Arrival> {
    s.async_stream()
        .map(move |m| {
            m.map_or_else(
                |e| Arrival::Unreadable(topic, format!("{e:?}")),
                |(x, _)| wrap(x),
            )
        })
        .boxed_local()
}

async fn run(args: RosArgs) -> Result<()> {
    let table = ParamTable::new(RecordParams::specs(), &args.params)?;
    let p = RecordParams::read(&table)?;
    let mut rec = Recorder::create(std::path::Path::new(&p.path))?;
    let (_ctx, mut sh, _changes) = Shell::new(args, &table)?;
    let q = || reliable(100);
    let ranges = sim::IR
        .iter()
        .map(|t| sh.subscription::<Range>(t, q()))
        .collect::<Result<Vec<_>, _>>()?;
    let image = sh.subscription::<Image>(sim::CAMERA, q())?;
    let cmd = sh.subscription::<Twist>(sim::CMD_VEL, q())?;
    let odom = sh.subscription::<Odometry>(sim::ODOM, q())?;
    let clock = sh.subscription::<Clock>(sim::CLOCK, q())?;
    let rules = sh.subscription::<RuleBase>(brain::RULES, q())?;
    let status = sh.subscription::<EpisodeStatus>(sim::EPISODE_STATUS, q())?;
    sh.spin()?;
    let names: Vec<String> = sim::IR.iter().map(|t| sh.args.resolve(t)).collect();
    let topic = |t: &str| sh.args.resolve(t);
    let (t_image, t_cmd, t_odom, t_clock, t_rules, t_status) = (
        topic(sim::CAMERA),
        topic(sim::CMD_VEL),
        topic(sim::ODOM),
        topic(sim::CLOCK),
        topic(brain::RULES),
        topic(sim::EPISODE_STATUS),
    );
    let mut arrivals = futures::stream::select_all(
        ranges
            .iter()
            .enumerate()
            .map(|(i, s)| arrivals(s, "ir", move |r| Arrival::Range(i, r)))
            .chain([
                arrivals(&image, "image", Arrival::Image),
                arrivals(&cmd, "cmd_vel", Arrival::Cmd),
                arrivals(&odom, "odom", |m| Arrival::Odom(Box::new(m))),
                arrivals(&clock, "clock", Arrival::Clock),
                arrivals(&rules, "rules", Arrival::Rules),
                arrivals(&status, "status", Arrival::Status),
            ]),
    );
    sh.log(
        Info,
        &format!(
            "{} up: recording to {}",
            sh.args.fully_qualified_node(),
            p.path
        ),
    );
    let stop = shutdown_signal();
    let dds_ended = sh.event_loop_ended();
    tokio::pin!(stop, dds_ended);
    let mut now = 0u64;
    let mut unreadable = 0u64;
    let mut stopped = None;
    loop {
        let a = tokio::select! {
            sig = &mut stop => { sh.log(Info, &format!("{sig}: ending the file")); break; }
            Some(a) = arrivals.next() => a,
            // Nothing more can arrive: the file is ended, then the node exits.
            e = &mut dds_ended => { stopped = Some(e); break; }
        };
        let written = match a {
            Arrival::Range(i, m) => rec.write(&names[i], &m, m.header.stamp.as_nanos()),
            Arrival::Image(m) => rec.write(&t_image, &m, m.header.stamp.as_nanos()),
            Arrival::Cmd(m) => rec.write(&t_cmd, &m, now),
            Arrival::Odom(m) => rec.write(&t_odom, m.as_ref(), m.header.stamp.as_nanos()),
            Arrival::Clock(m) => {
                now = now.max(m.clock.as_nanos());
                rec.write(&t_clock, &m, m.clock.as_nanos())
            }
            Arrival::Rules(m) => rec.write(&t_rules, &m, m.header.stamp.as_nanos()),
            Arrival::Status(m) => rec.write(&t_status, &m, m.header.stamp.as_nanos()),
            Arrival::Unreadable(topic, e) => {
                unreadable += 1;
                if unreadable == 1 {
                    sh.log(
                        Warn,
                        &format!("{topic}: unreadable message, not recorded: {e}"),
                    );
                }
                Ok(())
            }
        };
        if let Err(e) = written {
            sh.log(Warn, &format!("recording failed: {e}"));
            break;
        }
    }
    drop(arrivals);
    let (counts, bytes) = rec.finish()?;
    sh.log(
        Info,
        &format!(
            "wrote {} messages ({:.1} MB before compression, {unreadable} unreadable not recorded) to {}: {counts:?}",
            counts.values().sum::<u64>(),
            bytes as f64 / 1e6,
            p.path
        ),
    );
    sh.shutdown().await;
    match stopped {
        Some(e) => Err(e.into()),
        None => Ok(()),
    }
}

fn main() -> ExitCode {
    node_main(
        "cfcs_record",
        "records the run's topics into an MCAP file",
        &RecordParams::specs(),
        run,
    )
}
