//! The simulator's endpoints on DDS, named by its table (`cfcs_wire::topics::sim`): the
//! publishers (the eight ranges, the camera, odometry, `/clock`, the episode status,
//! diagnostics), the command readers and the `reset_episode` server.

use std::time::Instant;

use cfcs_wire::topics::sim as topics;
use ros2_client::request_id::RmwRequestId;
use ros2_client::ros2::LogLevel::Warn;
use ros2_client::{NodeEvent, Publisher, Subscription};

use crate::dds::{best_effort, reliable};
use crate::error::NodeError;
use crate::msg::{
    Clock, DiagnosticArray, EpisodeStatus, Image, Odometry, Range, ResetEpisode,
    ResetEpisodeResponse, Twist,
};
use crate::shell::{Read, Service, Shell};
use crate::throttle::RateLimit;

use super::{Sensors, SimEvent, SimOutputs, SimPublish};

/// The history depth of the command readers.
pub const CMD_DEPTH: usize = 5;

/// A command, or its lock-step repeat, as an event (with its writer, for the pairing).
pub fn command(m: Read<Twist>, repeated: bool) -> SimEvent {
    m.map_or_else(
        |e| SimEvent::Undecodable(format!("{e:?}")),
        |(t, info)| {
            let from = info.publisher_gid().to_bytes16();
            if repeated {
                SimEvent::Repeat(t, from)
            } else {
                SimEvent::Command(t, from)
            }
        },
    )
}

/// A `ros_discovery_info` update as an event (which participant hosts which nodes: the
/// brain's, for the pairing); other graph events are none.
pub fn participant(ev: NodeEvent) -> Option<SimEvent> {
    match ev {
        NodeEvent::ParticipantEntities(p) => Some(SimEvent::Participant(
            p.gid().to_bytes16(),
            p.nodes().iter().map(|n| n.fully_qualified_name()).collect(),
        )),
        NodeEvent::Graph(_) => None,
    }
}

/// What the simulator reads: the wheel command, its lock-step repeat, the reset service.
pub struct SimInputs {
    /// `cmd_vel`, reliable or best effort (`cmd_vel_reliable`).
    pub cmd: Subscription<Twist>,
    /// `cmd_vel_repeat`, best effort.
    pub repeat: Subscription<Twist>,
    /// `reset_episode`.
    pub reset: Service<ResetEpisode>,
}

impl SimInputs {
    /// Creates them on `sh`; `cmd_vel` reliable if `cmd_vel_reliable`.
    pub fn new(sh: &mut Shell, cmd_vel_reliable: bool) -> Result<Self, NodeError> {
        let cmd_qos = if cmd_vel_reliable {
            reliable(CMD_DEPTH)
        } else {
            best_effort(CMD_DEPTH)
        };
        Ok(Self {
            cmd: sh.subscription(topics::CMD_VEL, cmd_qos)?,
            repeat: sh.subscription(topics::CMD_VEL_REPEAT, best_effort(CMD_DEPTH))?,
            reset: sh.server(topics::RESET_EPISODE)?,
        })
    }

    /// Sends `reply` to the reset request `asked`, if both are there.
    pub fn answer(
        &self,
        sh: &Shell,
        asked: Option<RmwRequestId>,
        reply: Option<ResetEpisodeResponse>,
    ) {
        if let (Some(id), Some(r)) = (asked, reply) {
            if let Err(e) = self.reset.reply(id, r) {
                sh.log(Warn, &e.to_string());
            }
        }
    }
}

/// The simulator's publishers: the eight ranges, the camera, odometry, `/clock`, the episode
/// status and diagnostics.
pub struct SimPublishers {
    ranges: Vec<Publisher<Range>>,
    image: Publisher<Image>,
    odom: Publisher<Odometry>,
    clock: Publisher<Clock>,
    status: Publisher<EpisodeStatus>,
    diagnostics: Publisher<DiagnosticArray>,
    /// The rate limit of `/clock` (the `clock_rate` parameter).
    clock_rate: RateLimit,
}

impl SimPublishers {
    /// Creates them on `sh`, `/clock` limited to `clock_rate` messages per wall-clock second
    /// (0: every step).
    pub fn new(sh: &mut Shell, clock_rate: f64) -> Result<Self, NodeError> {
        Ok(Self {
            ranges: topics::IR
                .iter()
                .map(|t| sh.publisher::<Range>(t, reliable(5)))
                .collect::<Result<_, _>>()?,
            image: sh.publisher(topics::CAMERA, reliable(5))?,
            odom: sh.publisher(topics::ODOM, reliable(5))?,
            clock: sh.publisher(topics::CLOCK, reliable(1))?,
            status: sh.publisher(topics::EPISODE_STATUS, reliable(10))?,
            diagnostics: sh.publisher(topics::DIAGNOSTICS, reliable(10))?,
            clock_rate: RateLimit::per_second(clock_rate),
        })
    }

    fn sensors(&mut self, s: Sensors, now: Instant) {
        // The perception first (the brain waits for it), then odometry and the clock.
        for (p, r) in self.ranges.iter().zip(s.ranges) {
            let _ = p.publish(r);
        }
        let _ = self.image.publish(s.image);
        // The perception is whole: let RustDDS's event loop send it now. Pinned to one CPU
        // with this thread (`cfcs_launch.py --pin`), it would otherwise wait until this thread
        // blocks, after odometry, the clock and the loop's bookkeeping (+4.7 and +6.6 % of
        // lock-step steps/s in two interleaved runs; unpinned, where it runs on the other
        // CPU, 1.006). A yield after every write costs a context switch each (0.73).
        std::thread::yield_now();
        let _ = self.odom.publish(s.odom);
        // Every node built on ros2-client reads /clock in its spinner, this one included, so
        // each message wakes the spinners; a step's perception carries its stamp regardless.
        if self.clock_rate.due(now) {
            let _ = self.clock.publish(s.clock);
        }
    }

    /// Publishes and logs what the simulator's logic asked for (a full history waits 100 ms at
    /// most; lock-step resends what is lost).
    pub fn execute(&mut self, sh: &Shell, out: SimOutputs) {
        sh.log_all(&out.log);
        let now = Instant::now();
        for m in out.publish {
            match m {
                SimPublish::Sensors(s) => self.sensors(*s, now),
                SimPublish::Ended(st, odom, clock) => {
                    // An episode's last clock is always sent.
                    self.clock_rate.force(now);
                    let _ = self.clock.publish(clock);
                    let _ = self.odom.publish(*odom);
                    let _ = self.status.publish(st);
                }
                SimPublish::Status(st) => drop(self.status.publish(st)),
                SimPublish::Diagnostics(d) => drop(self.diagnostics.publish(d)),
            }
        }
    }
}
