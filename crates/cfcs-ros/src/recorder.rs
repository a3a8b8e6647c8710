//! The `cfcs_record` node's parts: its parameters, its subscriptions to every recorded topic
//! (the simulator's and the brain's tables, `cfcs_wire::topics`) and the writing of each
//! arrival into a [`Recorder`] at its simulated time.

use std::io::{Seek, Write};

use futures::StreamExt;
use ros2_client::Subscription;

use crate::args::Value;
use crate::dds::reliable;
use crate::error::NodeError;
use crate::msg::{Clock, EpisodeStatus, Image, Odometry, Range, RuleBase, Twist};
use crate::params::{use_sim_time, NodeParams, ParamError, ParamTable, Spec};
use crate::record::{RecordError, Recorder};
use crate::shell::Shell;
use crate::topics::{brain, sim};

/// The recorder's parameters.
pub struct RecordParams {
    /// The MCAP file.
    pub path: String,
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

/// One message that arrived, by topic.
pub enum Arrival {
    /// IR sensor `i`'s range.
    Range(usize, Range),
    /// The camera image.
    Image(Image),
    /// A wheel command.
    Cmd(Twist),
    /// Odometry.
    Odom(Box<Odometry>),
    /// The clock.
    Clock(Clock),
    /// The rule base.
    Rules(RuleBase),
    /// An episode status.
    Status(EpisodeStatus),
    /// An undecodable message: its topic's role and the error.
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

/// The recorded topics: a subscription to each (reliable, depth 100) and its resolved name.
pub struct Recorded {
    ranges: Vec<(Subscription<Range>, String)>,
    image: (Subscription<Image>, String),
    cmd: (Subscription<Twist>, String),
    odom: (Subscription<Odometry>, String),
    clock: (Subscription<Clock>, String),
    rules: (Subscription<RuleBase>, String),
    status: (Subscription<EpisodeStatus>, String),
}

impl Recorded {
    /// Subscribes to every recorded topic on `sh`.
    pub fn new(sh: &mut Shell) -> Result<Self, NodeError> {
        fn on<M: crate::msg::RosType>(
            sh: &mut Shell,
            t: &str,
        ) -> Result<(Subscription<M>, String), NodeError> {
            Ok((sh.subscription::<M>(t, reliable(100))?, sh.args.resolve(t)))
        }
        Ok(Self {
            ranges: sim::IR
                .iter()
                .map(|t| on(sh, t))
                .collect::<Result<_, _>>()?,
            image: on(sh, sim::CAMERA)?,
            cmd: on(sh, sim::CMD_VEL)?,
            odom: on(sh, sim::ODOM)?,
            clock: on(sh, sim::CLOCK)?,
            rules: on(sh, brain::RULES)?,
            status: on(sh, sim::EPISODE_STATUS)?,
        })
    }

    /// Every arrival, as one stream.
    pub fn arrivals(
        &self,
    ) -> futures::stream::SelectAll<futures::stream::LocalBoxStream<'_, Arrival>> {
        futures::stream::select_all(
            self.ranges
                .iter()
                .enumerate()
                .map(|(i, (s, _))| arrivals(s, "ir", move |r| Arrival::Range(i, r)))
                .chain([
                    arrivals(&self.image.0, "image", Arrival::Image),
                    arrivals(&self.cmd.0, "cmd_vel", Arrival::Cmd),
                    arrivals(&self.odom.0, "odom", |m| Arrival::Odom(Box::new(m))),
                    arrivals(&self.clock.0, "clock", Arrival::Clock),
                    arrivals(&self.rules.0, "rules", Arrival::Rules),
                    arrivals(&self.status.0, "status", Arrival::Status),
                ]),
        )
    }

    /// Writes arrival `a` at its simulated time (its header stamp; `/clock` its value, which
    /// also moves `now`; `cmd_vel`, which has no header, `now`, the latest clock). An
    /// unreadable one is not written: its topic and error come back.
    pub fn write<W: Write + Seek>(
        &self,
        rec: &mut Recorder<W>,
        a: Arrival,
        now: &mut u64,
    ) -> Result<Option<(&'static str, String)>, RecordError> {
        match a {
            Arrival::Range(i, m) => rec.write(&self.ranges[i].1, &m, m.header.stamp.as_nanos()),
            Arrival::Image(m) => rec.write(&self.image.1, &m, m.header.stamp.as_nanos()),
            Arrival::Cmd(m) => rec.write(&self.cmd.1, &m, *now),
            Arrival::Odom(m) => rec.write(&self.odom.1, m.as_ref(), m.header.stamp.as_nanos()),
            Arrival::Clock(m) => {
                *now = (*now).max(m.clock.as_nanos());
                rec.write(&self.clock.1, &m, m.clock.as_nanos())
            }
            Arrival::Rules(m) => rec.write(&self.rules.1, &m, m.header.stamp.as_nanos()),
            Arrival::Status(m) => rec.write(&self.status.1, &m, m.header.stamp.as_nanos()),
            Arrival::Unreadable(topic, e) => return Ok(Some((topic, e))),
        }
        .map(|()| None)
    }
}
