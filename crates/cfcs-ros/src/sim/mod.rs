//! The simulator node's logic without DDS. Every arrival is a [`SimEvent`];
//! [`SimNode::handle`] answers with what to publish, what to log and, for a reset request, the
//! reply: episodes (reset by service, status on a topic), the two clock modes, lock-step resends,
//! the command timeout of real time, and the sensor messages of each step. In lock-step mode
//! the world advances exactly one step per command answering the latest perception; in real
//! time a timer steps it with the latest command, or with the wheels stopped once commands are
//! older than the timeout. The `khepera_sim` binary only wires this to topics and timers.

pub mod messages;
pub mod params;

use std::time::{Duration, Instant};

use cfcs_experiment::config::ExperimentConfig;
use khepera::{IrReading, Outcome, Sim, SimParams, WorldSpec, IR_COUNT};
use ros2_client::ros2::LogLevel;

use crate::args::Value;
use crate::convert::{Rejected, Wheels};
use crate::error::{choices, NodeError};
use crate::event::Outputs;
use crate::msg::{
    Clock, DiagnosticArray, DiagnosticStatus, EpisodeStatus, Header, Image, KeyValue, Odometry,
    Range, ResetEpisodeRequest, ResetEpisodeResponse, Time, Twist,
};
use crate::throttle::Throttle;

use params::SimNodeParams;

choices! {
    /// How simulated time advances.
    pub enum ClockMode {
        /// One step per command: as fast as the brain answers, deterministic.
        LockStep = "lock_step",
        /// A fixed-rate timer of `dt` (scaled by the real-time factor).
        RealTime = "real_time",
    }
    expected "lock_step or real_time"
}

choices! {
    /// Who starts the episodes of a real-time run (lock-step episodes always start by service:
    /// their pace is the brain's and the orchestrator's).
    pub enum EpisodeMode {
        /// The next episode (same run seed, next number) starts one step after an episode ends,
        /// so a simulator alone, or with a brain, runs for any duration.
        Auto = "auto",
        /// Only `reset_episode` starts an episode; an ended one publishes nothing until then.
        Service = "service",
    }
    expected "auto or service"
}

/// Everything that can happen to the simulator.
#[derive(Clone, Debug)]
pub enum SimEvent {
    /// A `cmd_vel` command and the writer it came from (an id of the publishing endpoint).
    Command(Twist, [u8; 16]),
    /// A `cmd_vel_repeat` command and its writer: lock-step, the brain's command repeated for
    /// a perception sent again (its first answer may have been lost on the way).
    Repeat(Twist, [u8; 16]),
    /// A `cmd_vel` message that could not be decoded.
    Undecodable(String),
    /// A participant's `ros_discovery_info`: its id and the fully qualified names of the nodes
    /// it hosts now.
    Participant([u8; 16], Vec<String>),
    /// `reset_episode` was called by `client` (an id of the requesting endpoint).
    Reset {
        /// The client.
        client: [u8; 16],
        /// The request.
        request: ResetEpisodeRequest,
    },
    /// The clock's tick: a real-time step, or the lock-step resend check.
    Tick,
    /// Time for `/diagnostics`.
    Diagnostics,
    /// A dynamic parameter changed.
    Parameter(String, Value),
}

/// What the simulator publishes.
#[derive(Clone, Debug)]
pub enum SimPublish {
    /// One step's sensors, odometry and clock.
    Sensors(Box<Sensors>),
    /// The episode ended: its status, the final pose and clock (no perception).
    Ended(EpisodeStatus, Box<Odometry>, Clock),
    /// An episode's status.
    Status(EpisodeStatus),
    /// Diagnostics.
    Diagnostics(DiagnosticArray),
}

/// The outputs of one event.
pub type SimOutputs = Outputs<SimPublish, ResetEpisodeResponse>;

/// Where the episode is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// No episode yet (lock-step waits for the first reset).
    Idle,
    /// Running; in lock-step, a perception awaits its command.
    Running,
    /// Ended (success or timeout); waits for a reset.
    Done,
}

/// Everything published for one step.
#[derive(Clone, Debug, PartialEq)]
pub struct Sensors {
    /// The eight IR ranges, `ir0`..`ir7`.
    pub ranges: Vec<Range>,
    /// The camera image.
    pub image: Image,
    /// Ground-truth pose.
    pub odom: Odometry,
    /// Simulated time.
    pub clock: Clock,
}

/// What a command did.
#[derive(Clone, Debug)]
pub enum CommandEffect {
    /// The world stepped; publish these sensors (the episode goes on).
    Stepped(Box<Sensors>),
    /// The world stepped and the episode ended: publish the status, the final pose and clock.
    /// No perception is sensed or sent (as in process: nothing decides on the final state).
    Ended(EpisodeStatus, Box<Odometry>, Clock),
    /// Real time: the command is stored for the next tick.
    Stored,
    /// No episode is running: the command is ignored.
    Ignored,
}

/// What a requested reset did.
#[derive(Clone, Debug)]
pub enum ResetEffect {
    /// A new episode began: publish its status and its first sensors.
    Started(EpisodeStatus, Box<Sensors>),
    /// The same client asked again for the episode under way (a retried request whose reply
    /// was lost): nothing changes, so the brain never lives an episode twice. Its status (the
    /// final one if it ended) is published again.
    Repeated(EpisodeStatus),
}

/// Counters for diagnostics.
#[derive(Clone, Debug, Default)]
pub struct SimCounters {
    /// Commands received.
    pub commands: u64,
    /// Commands refused (non-finite); they count as "stop".
    pub rejected_commands: u64,
    /// Commands outside an episode.
    pub ignored_commands: u64,
    /// Steps simulated.
    pub steps: u64,
    /// Episodes reset.
    pub episodes: u64,
    /// Real-time ticks with the wheels stopped by the command timeout.
    pub timeout_stops: u64,
    /// Lock-step perceptions sent again because no command answered them.
    pub resends: u64,
    /// Lock-step repeated commands that stepped the world (the first answer was lost).
    pub repeats: u64,
    /// Repeated commands ignored: a command had stepped the world since the resend (the first
    /// answer was late, not lost), none was resent, or another participant's.
    pub ignored_repeats: u64,
    /// Reset requests answered as retries of the episode under way.
    pub repeated_resets: u64,
    /// `cmd_vel` messages that could not be decoded.
    pub undecodable_commands: u64,
    /// Lock-step commands from a writer other than the brain, ignored.
    pub foreign_commands: u64,
    /// Times the lock-step commands passed to a new writer (a restarted brain) after the paired
    /// one was silent for `resend_period`.
    pub re_paired: u64,
}

/// The simulator node's state.
pub struct SimNode {
    sim: Sim,
    wheels: Wheels,
    mode: ClockMode,
    phase: Phase,
    episode: u64,
    /// The run seed of the episode under way (episode seeds derive from it).
    run_seed: u64,
    seed: u64,
    clock_nanos: u64,
    step_nanos: u64,
    /// The camera's last image (of the sensors in `last`).
    image: Vec<u8>,
    /// What the sensors published last were built from (lock-step resends them unchanged).
    last: Option<Sensed>,
    command: (f32, f32),
    command_at: Option<std::time::Instant>,
    frames: messages::Frames,
    /// Who asked for the episode under way, and which one: (client, run seed, episode).
    reset_by: Option<([u8; 16], u64, u64)>,
    /// Lock-step: the writer whose commands step the world (the first to command, kept across
    /// episodes), and when it last did.
    paired: Option<([u8; 16], Instant)>,
    /// Lock-step: the GUID prefixes of the participants that host the `brain_node`, as their
    /// `ros_discovery_info` said.
    brain_participants: std::collections::BTreeSet<[u8; 12]>,
    /// Lock-step: the perception was sent again and no command has stepped the world since,
    /// so a repeated command answers it.
    resent: bool,
    /// Counters.
    pub counters: SimCounters,
    node: SimNodeParams,
    name: String,
    last_sent: Option<Instant>,
    throttle: Throttle,
}

/// What one step's sensors are built from besides the camera's image: the IR readings, the
/// wheel command in force and the time, so that a resend rebuilds the very messages without
/// keeping a copy of them (and without sensing again, which would draw new IR noise).
#[derive(Clone, Copy, Debug)]
struct Sensed {
    ir: [IrReading; IR_COUNT],
    command: (f32, f32),
    stamp: Time,
}

/// The GUID prefix (the participant's part) of a 16-byte endpoint or participant id.
fn guid_prefix(id: &[u8; 16]) -> [u8; 12] {
    let mut p = [0; 12];
    p.copy_from_slice(&id[..12]);
    p
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

/// The world and simulator parameters the node's parameters ask for: the config file's (or the
/// defaults), the `world` parameter overriding its world; and the world's name.
pub fn world_of(p: &SimNodeParams) -> Result<(WorldSpec, SimParams, String), NodeError> {
    let mut cfg = match p.config_file.as_str() {
        "" => ExperimentConfig::default(),
        f => ExperimentConfig::from_file(std::path::Path::new(f))?,
    };
    if !p.world.is_empty() {
        cfg.world = p.world.clone();
    }
    let world = WorldSpec::named_or_file(&cfg.world)
        .map_err(|e| NodeError::Setup(format!("world {}: {e}", cfg.world)))?;
    Ok((world, cfg.sim, cfg.world))
}

impl SimNode {
    /// A node over `world` with the simulator's `params` and the node's parameters `node`;
    /// `name` (the node's fully qualified name) labels its diagnostics.
    pub fn new(world: WorldSpec, params: SimParams, node: SimNodeParams, name: &str) -> Self {
        let sim = Sim::new(world, params);
        let wheels = Wheels::of(&sim.params().robot);
        let c = &sim.params().camera;
        let image = vec![0; c.width * c.height * 3];
        let (step_nanos, launch_nanos) = (
            messages::step_nanos(sim.params()),
            messages::launch_nanos(sim.params()),
        );
        Self {
            sim,
            wheels,
            mode: node.clock_mode,
            phase: Phase::Idle,
            episode: 0,
            run_seed: 0,
            seed: 0,
            clock_nanos: launch_nanos,
            step_nanos,
            image,
            last: None,
            command: (0.0, 0.0),
            command_at: None,
            frames: messages::Frames::new(&node.frame_prefix),
            reset_by: None,
            paired: None,
            brain_participants: Default::default(),
            resent: false,
            counters: SimCounters::default(),
            node,
            name: name.to_string(),
            last_sent: None,
            throttle: Throttle::new(Duration::from_secs(5)),
        }
    }

    /// The line a started node logs (tests and launchers wait for its "up:").
    pub fn up_line(&self, world: &str, domain: u16) -> String {
        format!(
            "{} up: {:?} mode, world {world}, domain {domain}",
            self.name, self.mode
        )
    }

    /// How often [`SimEvent::Tick`] should come: every simulated step (scaled by the real-time
    /// factor) in real time, half the resend period in lock-step.
    pub fn tick_period(&self) -> Duration {
        match self.mode {
            ClockMode::RealTime => {
                Duration::from_secs_f64(self.sim.params().dt as f64 / self.node.real_time_factor)
            }
            ClockMode::LockStep => self.node.resend_period / 2,
        }
    }

    /// What to do at launch: in real time, episode 0 of the `seed` parameter's run starts.
    pub fn start(&mut self, now: Instant) -> SimOutputs {
        let mut out = SimOutputs::default();
        if self.mode == ClockMode::RealTime {
            let (st, s) = self.reset(self.node.seed, 0);
            out.publish(SimPublish::Status(st));
            out.publish(SimPublish::Sensors(Box::new(s)));
            self.last_sent = Some(now);
        }
        out
    }

    /// Handles one event at `now`.
    pub fn handle(&mut self, event: SimEvent, now: Instant) -> SimOutputs {
        let mut out = SimOutputs::default();
        match event {
            SimEvent::Command(t, from) => {
                let done = self.command_from(&t, from, now);
                self.commanded("cmd_vel", done, now, &mut out);
            }
            SimEvent::Repeat(t, from) => {
                if self.repeat_answers(&from) {
                    self.counters.repeats += 1;
                    let done = self.apply(&t, now);
                    self.commanded("cmd_vel_repeat", done, now, &mut out);
                } else {
                    self.counters.ignored_repeats += 1;
                }
            }
            SimEvent::Participant(id, nodes) => self.participant(id, &nodes, &mut out),
            SimEvent::Undecodable(e) => {
                self.counters.undecodable_commands += 1;
                if self.throttle.hit("cmd_read", now) {
                    out.log(LogLevel::Warn, format!("cmd_vel unreadable: {e}"));
                }
            }
            SimEvent::Reset { client, request } => {
                let (run, episode) = (request.run_seed, request.episode);
                let (seed, message) = match self.request_reset(client, run, episode) {
                    ResetEffect::Started(st, s) => {
                        let seed = st.seed;
                        out.publish(SimPublish::Status(st));
                        out.publish(SimPublish::Sensors(s));
                        self.last_sent = Some(now);
                        (seed, String::new())
                    }
                    ResetEffect::Repeated(st) => {
                        out.log(LogLevel::Info, format!("reset_episode: episode {episode} of run {run} repeated by its client: a retry, answered without restarting it"));
                        let seed = st.seed;
                        out.publish(SimPublish::Status(st));
                        (seed, "a retry of the episode under way: not restarted (ask for another episode number to restart)".into())
                    }
                };
                out.reply = Some(ResetEpisodeResponse {
                    success: true,
                    message,
                    seed,
                });
            }
            SimEvent::Tick => match self.mode {
                ClockMode::RealTime
                    if self.phase == Phase::Done && self.node.episodes == EpisodeMode::Auto =>
                {
                    let (st, s) = self.reset(self.run_seed, self.episode + 1);
                    out.publish(SimPublish::Status(st));
                    out.publish(SimPublish::Sensors(Box::new(s)));
                    self.last_sent = Some(now);
                }
                ClockMode::RealTime => match self.tick(now, self.node.cmd_timeout) {
                    Some(effect) => self.effect(effect, now, &mut out),
                    None => {
                        if let Some(s) = self.last_sensors() {
                            out.publish(SimPublish::Sensors(Box::new(s)));
                        }
                    }
                },
                ClockMode::LockStep => {
                    let due = self
                        .last_sent
                        .is_none_or(|t| now.duration_since(t) >= self.node.resend_period);
                    if self.phase == Phase::Running && due {
                        if let Some(s) = self.last_sensors() {
                            out.publish(SimPublish::Sensors(Box::new(s)));
                            self.counters.resends += 1;
                            self.last_sent = Some(now);
                            self.resent = true;
                        }
                    }
                }
            },
            SimEvent::Diagnostics => out.publish(SimPublish::Diagnostics(self.diagnostics())),
            SimEvent::Parameter(name, value) => {
                if let ("cmd_timeout", Value::Double(x)) = (name.as_str(), value) {
                    self.node.cmd_timeout = Duration::from_secs_f64(x);
                }
            }
        }
        out
    }

    /// A command from `topic` was applied: logs a refusal (throttled), publishes what it did.
    fn commanded(
        &mut self,
        topic: &str,
        (effect, why): (CommandEffect, Option<Rejected>),
        now: Instant,
        out: &mut SimOutputs,
    ) {
        if let Some(why) = why {
            if self.throttle.hit(why.key(), now) {
                out.log(
                    LogLevel::Warn,
                    format!(
                        "{topic} refused ({why}); wheels stopped [{} so far]",
                        self.counters.rejected_commands
                    ),
                );
            }
        }
        self.effect(effect, now, out);
    }

    /// Publishes what a step did.
    fn effect(&mut self, effect: CommandEffect, now: Instant, out: &mut SimOutputs) {
        match effect {
            CommandEffect::Stepped(s) => {
                out.publish(SimPublish::Sensors(s));
                self.last_sent = Some(now);
            }
            CommandEffect::Ended(st, odom, clock) => {
                out.publish(SimPublish::Ended(st, odom, clock))
            }
            CommandEffect::Stored | CommandEffect::Ignored => {}
        }
    }

    /// The simulator's `/diagnostics`, stamped with simulated time.
    fn diagnostics(&self) -> DiagnosticArray {
        let c = &self.counters;
        let kv = |k: &str, v: u64| KeyValue {
            key: k.into(),
            value: v.to_string(),
        };
        DiagnosticArray {
            header: Header {
                stamp: self.now(),
                frame_id: String::new(),
            },
            status: vec![DiagnosticStatus {
                level: if c.rejected_commands > 0 {
                    DiagnosticStatus::WARN
                } else {
                    DiagnosticStatus::OK
                },
                name: format!("{}: simulator", self.name),
                message: format!("{:?} {:?}", self.mode, self.phase),
                hardware_id: "khepera_sim".into(),
                values: vec![
                    kv("steps", c.steps),
                    kv("episodes", c.episodes),
                    kv("commands", c.commands),
                    kv("rejected_commands", c.rejected_commands),
                    kv("undecodable_commands", c.undecodable_commands),
                    kv("ignored_commands", c.ignored_commands),
                    kv("timeout_stops", c.timeout_stops),
                    kv("resends", c.resends),
                    kv("repeats", c.repeats),
                    kv("ignored_repeats", c.ignored_repeats),
                    kv("repeated_resets", c.repeated_resets),
                    kv("foreign_commands", c.foreign_commands),
                    kv("re_paired", c.re_paired),
                    kv("brain_participants", self.brain_participants.len() as u64),
                ],
            }],
        }
    }

    /// The simulator.
    pub fn sim(&self) -> &Sim {
        &self.sim
    }

    /// The phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The clock mode.
    pub fn mode(&self) -> ClockMode {
        self.mode
    }

    /// Simulated time now.
    pub fn now(&self) -> Time {
        Time::from_nanos(self.clock_nanos)
    }

    /// The wheel kinematics used to read twists.
    pub fn wheels(&self) -> Wheels {
        self.wheels
    }

    /// The sensors published last, rebuilt (lock-step resends them unchanged).
    pub fn last_sensors(&self) -> Option<Sensors> {
        self.last.map(|s| self.messages(&s))
    }

    /// Starts episode `episode` of the run seeded `run_seed` (world seed as in process).
    pub fn reset(&mut self, run_seed: u64, episode: u64) -> (EpisodeStatus, Sensors) {
        self.reset_by = None;
        self.run_seed = run_seed;
        self.seed = cfcs_experiment::experiment::episode_seed(run_seed, episode);
        self.episode = episode;
        self.sim.reset(self.seed);
        self.phase = Phase::Running;
        self.command = (0.0, 0.0);
        self.command_at = None;
        self.resent = false;
        self.counters.episodes += 1;
        let s = self.sense();
        (self.status(), s)
    }

    /// A reset asked for by `client` (an id of the requesting endpoint): episode `episode` of
    /// run `run_seed`, unless it is the episode that this same client last started, which is
    /// a retry. A request from another client always resets.
    pub fn request_reset(&mut self, client: [u8; 16], run_seed: u64, episode: u64) -> ResetEffect {
        let key = Some((client, run_seed, episode));
        if self.reset_by == key {
            self.counters.repeated_resets += 1;
            return ResetEffect::Repeated(self.status());
        }
        let (st, s) = self.reset(run_seed, episode);
        self.reset_by = key;
        ResetEffect::Started(st, Box::new(s))
    }

    /// The episode status now.
    pub fn status(&self) -> EpisodeStatus {
        messages::episode_status(&self.sim, self.episode, self.seed, &self.frames, self.now())
    }

    /// Reads the sensors in the in-process order (IR, then camera) and builds the messages.
    fn sense(&mut self) -> Sensors {
        let ir = self.sim.read_ir();
        self.sim.render(&mut self.image);
        let sensed = Sensed {
            ir,
            command: self.command,
            stamp: self.now(),
        };
        self.last = Some(sensed);
        self.messages(&sensed)
    }

    /// The messages of what was sensed (with the camera's last image).
    fn messages(&self, s: &Sensed) -> Sensors {
        messages::sensors(
            &self.sim,
            &s.ir,
            &self.image,
            s.command,
            &self.wheels,
            &self.frames,
            s.stamp,
        )
    }

    /// The ground-truth odometry now.
    fn odom(&self) -> Odometry {
        messages::odometry(
            &self.sim,
            self.command,
            &self.wheels,
            &self.frames,
            self.now(),
        )
    }

    fn advance(&mut self, left: f32, right: f32) -> CommandEffect {
        let r = self.sim.step(left, right);
        self.resent = false;
        self.clock_nanos += self.step_nanos;
        self.counters.steps += 1;
        if r.outcome == Outcome::Running {
            CommandEffect::Stepped(Box::new(self.sense()))
        } else {
            self.phase = Phase::Done;
            self.last = None;
            CommandEffect::Ended(
                self.status(),
                Box::new(self.odom()),
                Clock { clock: self.now() },
            )
        }
    }

    /// A `cmd_vel` command from an unnamed writer ([`SimNode::command_from`]).
    pub fn command(
        &mut self,
        t: &Twist,
        now: std::time::Instant,
    ) -> (CommandEffect, Option<Rejected>) {
        self.command_from(t, [0; 16], now)
    }

    /// A participant's `ros_discovery_info`: whether it hosts the `brain_node` now.
    fn participant(&mut self, id: [u8; 16], nodes: &[String], out: &mut SimOutputs) {
        let brain = &self.node.brain_node;
        let prefix = guid_prefix(&id);
        if !brain.is_empty() && nodes.iter().any(|n| n == brain) {
            if self.brain_participants.insert(prefix) {
                out.log(
                    LogLevel::Info,
                    format!("{brain} found (participant {}): in lock-step only its commands step the world", hex(&prefix)),
                );
            }
        } else {
            self.brain_participants.remove(&prefix);
        }
    }

    /// Whether writer `from` belongs to a participant hosting the brain node.
    fn is_brain(&self, from: &[u8; 16]) -> bool {
        self.brain_participants.contains(&guid_prefix(from))
    }

    /// A `cmd_vel` command from writer `from`. Non-finite twists are counted and act as "stop"
    /// (so lock-step never stalls on a bad command); the reason is returned for the log. In
    /// lock-step only the brain steps the world. Once a participant hosting `brain_node` is
    /// known, that is the brain's writers: any other writer is foreign, and a brain's writer
    /// takes over at once from a stranger that commanded first. Otherwise (no such node
    /// known) it is the writer of the first command, across episodes. Either way, a new
    /// writer replaces the paired one only after that one was silent for `resend_period` (a
    /// restarted brain takes over). Commands of foreign writers are counted and ignored.
    pub fn command_from(
        &mut self,
        t: &Twist,
        from: [u8; 16],
        now: std::time::Instant,
    ) -> (CommandEffect, Option<Rejected>) {
        self.counters.commands += 1;
        if self.mode == ClockMode::LockStep && self.phase == Phase::Running {
            let brain_known = !self.brain_participants.is_empty();
            if brain_known && !self.is_brain(&from) {
                self.counters.foreign_commands += 1;
                return (CommandEffect::Ignored, None);
            }
            match self.paired {
                Some((w, last)) if w != from => {
                    let usurper = brain_known && !self.is_brain(&w);
                    if !usurper && now.saturating_duration_since(last) < self.node.resend_period {
                        self.counters.foreign_commands += 1;
                        return (CommandEffect::Ignored, None);
                    }
                    self.counters.re_paired += 1;
                }
                _ => {}
            }
            self.paired = Some((from, now));
        }
        self.apply(t, now)
    }

    /// Whether a repeated command from writer `from` answers the perception now: only in
    /// lock-step, in an episode, once the perception was sent again with no command stepping
    /// the world since (else the first answer was late, not lost, and has stepped it), and
    /// from the paired writer's participant (the brain's, when it is known).
    fn repeat_answers(&self, from: &[u8; 16]) -> bool {
        self.mode == ClockMode::LockStep
            && self.phase == Phase::Running
            && self.resent
            && match self.paired {
                Some((w, _)) => guid_prefix(&w) == guid_prefix(from),
                None => self.brain_participants.is_empty() || self.is_brain(from),
            }
    }

    /// Applies wheel command `t` (its writer accepted): non-finite twists stop the wheels.
    fn apply(&mut self, t: &Twist, now: Instant) -> (CommandEffect, Option<Rejected>) {
        let (lr, why) = match self.wheels.from_twist(t) {
            Ok(lr) => (lr, None),
            Err(e) => {
                self.counters.rejected_commands += 1;
                ((0.0, 0.0), Some(e))
            }
        };
        if self.phase != Phase::Running {
            self.counters.ignored_commands += 1;
            return (CommandEffect::Ignored, why);
        }
        self.command = lr;
        self.command_at = Some(now);
        let effect = match self.mode {
            ClockMode::LockStep => self.advance(lr.0, lr.1),
            ClockMode::RealTime => CommandEffect::Stored,
        };
        (effect, why)
    }

    /// A real-time tick: steps with the latest command, or stopped if it is older than
    /// `timeout`. Outside an episode nothing moves and the last sensors are published again.
    pub fn tick(
        &mut self,
        now: std::time::Instant,
        timeout: std::time::Duration,
    ) -> Option<CommandEffect> {
        if self.phase != Phase::Running {
            return None;
        }
        let fresh = self
            .command_at
            .is_some_and(|t| now.duration_since(t) <= timeout);
        if !fresh {
            if self.command != (0.0, 0.0) {
                self.counters.timeout_stops += 1;
            }
            self.command = (0.0, 0.0);
        }
        let (l, r) = self.command;
        Some(self.advance(l, r))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::NodeParams;
    use std::time::{Duration, Instant};

    fn core(mode: ClockMode) -> SimNode {
        let node = SimNodeParams {
            clock_mode: mode,
            ..SimNodeParams::defaults()
        };
        SimNode::new(
            WorldSpec::named_or_file("fig4").unwrap(),
            SimParams::default(),
            node,
            "/khepera_sim",
        )
    }

    #[test]
    fn lock_step_steps_once_per_command_and_ends() {
        let mut c = core(ClockMode::LockStep);
        let w = c.wheels();
        let (_, _) = c.command(&w.to_twist(1.0, 1.0), Instant::now());
        assert_eq!(
            c.counters.ignored_commands, 1,
            "no episode before the first reset"
        );
        let (st, s0) = c.reset(7, 1);
        assert_eq!(st.outcome, EpisodeStatus::RUNNING);
        assert_eq!(s0.ranges.len(), 8);
        assert_eq!(s0.image.data.len(), 80 * 60 * 3);
        let mut steps = 0;
        loop {
            match c.command(&w.to_twist(0.3, -0.3), Instant::now()).0 {
                CommandEffect::Stepped(s) => assert!(s.clock.clock > s0.clock.clock),
                CommandEffect::Ended(st, _, _) => {
                    assert_eq!(st.outcome, EpisodeStatus::TIMEOUT);
                    break;
                }
                e => panic!("{e:?}"),
            }
            steps += 1;
        }
        assert_eq!(steps + 1, c.sim().steps());
        assert_eq!(c.phase(), Phase::Done);
    }

    #[test]
    fn same_episode_same_world_as_in_process() {
        let mut c = core(ClockMode::LockStep);
        let (st, _) = c.reset(11, 5);
        assert_eq!(st.seed, cfcs_experiment::experiment::episode_seed(11, 5));
        let mut sim = Sim::new(
            WorldSpec::named_or_file("fig4").unwrap(),
            SimParams::default(),
        );
        sim.reset(st.seed);
        assert_eq!(sim.pose(), c.sim().pose());
    }

    #[test]
    fn a_retried_reset_does_not_restart_the_episode() {
        let mut c = core(ClockMode::LockStep);
        let w = c.wheels();
        let (a, b) = ([1; 16], [2; 16]);
        let ResetEffect::Started(st, _) = c.request_reset(a, 3, 1) else {
            panic!("first request starts the episode")
        };
        assert_eq!(st.outcome, EpisodeStatus::RUNNING);
        c.command(&w.to_twist(0.5, 0.5), Instant::now());
        let moved = c.sim().pose();
        // The same client again (a retry): the episode goes on where it was.
        let ResetEffect::Repeated(again) = c.request_reset(a, 3, 1) else {
            panic!("a retry does not reset")
        };
        assert_eq!((again.episode, again.steps), (1, 1));
        assert_eq!(c.sim().pose(), moved);
        assert_eq!(c.counters.repeated_resets, 1);
        // Ended, then retried: the final status again.
        while !matches!(
            c.command(&w.to_twist(0.3, -0.3), Instant::now()).0,
            CommandEffect::Ended(..)
        ) {}
        let ResetEffect::Repeated(fin) = c.request_reset(a, 3, 1) else {
            panic!()
        };
        assert_eq!(fin.outcome, EpisodeStatus::TIMEOUT);
        // Another client, another episode, or a direct reset: a new start.
        assert!(matches!(c.request_reset(b, 3, 1), ResetEffect::Started(..)));
        assert!(matches!(c.request_reset(b, 3, 2), ResetEffect::Started(..)));
        c.reset(3, 2);
        assert!(matches!(c.request_reset(b, 3, 2), ResetEffect::Started(..)));
        assert_eq!(c.counters.episodes, 5);
    }

    #[test]
    fn real_time_stops_after_the_command_timeout() {
        let mut c = core(ClockMode::RealTime);
        c.reset(1, 1);
        let t0 = Instant::now();
        let w = c.wheels();
        assert!(matches!(
            c.command(&w.to_twist(1.0, 1.0), t0).0,
            CommandEffect::Stored
        ));
        c.tick(t0 + Duration::from_millis(100), Duration::from_millis(500));
        let moved = c.sim().pose();
        c.tick(t0 + Duration::from_secs(2), Duration::from_millis(500));
        assert_eq!(c.sim().pose(), moved, "stopped once the command is stale");
        assert_eq!(c.counters.timeout_stops, 1);
    }

    #[test]
    fn non_finite_commands_count_as_stop() {
        let mut c = core(ClockMode::LockStep);
        c.reset(1, 1);
        let p0 = c.sim().pose();
        let mut t = Twist::default();
        t.angular.z = f64::INFINITY;
        let (e, why) = c.command(&t, Instant::now());
        assert!(why.is_some());
        assert!(matches!(e, CommandEffect::Stepped(_)));
        assert_eq!(c.sim().pose(), p0);
        assert_eq!(c.counters.rejected_commands, 1);
    }

    #[test]
    fn lock_step_resends_an_unanswered_perception_after_the_resend_period() {
        let mut c = core(ClockMode::LockStep);
        let t0 = Instant::now();
        let out = c.handle(
            SimEvent::Reset {
                client: [1; 16],
                request: ResetEpisodeRequest {
                    run_seed: 2,
                    episode: 1,
                },
            },
            t0,
        );
        assert!(matches!(
            out.publish[..],
            [SimPublish::Status(_), SimPublish::Sensors(_)]
        ));
        assert_eq!(out.reply.as_ref().map(|r| r.success), Some(true));
        assert!(c
            .handle(SimEvent::Tick, t0 + Duration::from_millis(100))
            .publish
            .is_empty());
        let late = c.handle(SimEvent::Tick, t0 + Duration::from_millis(600));
        assert!(
            matches!(late.publish[..], [SimPublish::Sensors(_)]),
            "sent again"
        );
        assert_eq!(c.counters.resends, 1);
        assert!(
            c.handle(SimEvent::Tick, t0 + Duration::from_millis(700))
                .publish
                .is_empty(),
            "not again before another period"
        );
        assert_eq!(c.tick_period(), Duration::from_millis(250));
    }

    /// A lock-step node with an episode started at `t0` (its first perception sent then), and
    /// a command that moves the robot.
    fn started(t0: Instant) -> (SimNode, Twist) {
        let mut c = core(ClockMode::LockStep);
        let request = ResetEpisodeRequest {
            run_seed: 2,
            episode: 1,
        };
        let out = c.handle(
            SimEvent::Reset {
                client: [1; 16],
                request,
            },
            t0,
        );
        assert!(matches!(out.publish[..], [_, SimPublish::Sensors(_)]));
        let go = c.wheels().to_twist(0.5, 0.5);
        (c, go)
    }

    fn stepped(out: &SimOutputs) -> bool {
        matches!(out.publish[..], [SimPublish::Sensors(_)])
    }

    /// A writer of participant `p` (the GUID prefix's twelve bytes), entity `e`.
    fn writer(p: u8, e: u8) -> [u8; 16] {
        let mut id = [p; 16];
        id[12..].copy_from_slice(&[0, 0, e, 3]);
        id
    }

    /// A command lost on the way: the perception is sent again, the brain repeats its command,
    /// and the repeat steps the world, once.
    #[test]
    fn a_repeated_command_answers_only_a_perception_sent_again() {
        let t0 = Instant::now();
        let (mut c, go) = started(t0);
        let (cmd, repeat) = (writer(1, 3), writer(1, 4));
        assert!(
            !stepped(&c.handle(SimEvent::Repeat(go, repeat), t0)),
            "nothing sent again yet: the first answer is on its way"
        );
        assert!(stepped(&c.handle(SimEvent::Command(go, cmd), t0)));
        // The next command is lost: the perception goes out again, the repeat answers it.
        let late = t0 + c.node.resend_period;
        assert!(stepped(&c.handle(SimEvent::Tick, late)), "sent again");
        assert!(stepped(&c.handle(SimEvent::Repeat(go, repeat), late)));
        assert!(
            !stepped(&c.handle(SimEvent::Repeat(go, repeat), late)),
            "a second repeat of it finds the world stepped"
        );
        assert_eq!(
            (
                c.counters.steps,
                c.counters.repeats,
                c.counters.ignored_repeats
            ),
            (2, 1, 2)
        );
        assert!(
            stepped(&c.handle(SimEvent::Command(go, cmd), late)),
            "the brain's next command steps as ever"
        );
    }

    /// A command only late (a stalled brain or simulator): the perception was sent again, the
    /// late command steps the world, and the repeat the resend drew is ignored, so that no
    /// perception is answered twice.
    #[test]
    fn a_late_command_and_its_repeat_step_the_world_once() {
        let t0 = Instant::now();
        let (mut c, go) = started(t0);
        let (cmd, repeat) = (writer(1, 3), writer(1, 4));
        let late = t0 + c.node.resend_period;
        assert!(stepped(&c.handle(SimEvent::Tick, late)), "sent again");
        assert!(stepped(&c.handle(SimEvent::Command(go, cmd), late)));
        assert!(!stepped(&c.handle(SimEvent::Repeat(go, repeat), late)));
        assert_eq!((c.counters.steps, c.counters.ignored_repeats), (1, 1));
    }

    /// Only the paired writer's participant repeats, and only in an episode.
    #[test]
    fn a_repeat_from_another_participant_or_outside_an_episode_is_ignored() {
        let t0 = Instant::now();
        let (mut c, go) = started(t0);
        assert!(stepped(&c.handle(SimEvent::Command(go, writer(1, 3)), t0)));
        let late = t0 + c.node.resend_period;
        assert!(stepped(&c.handle(SimEvent::Tick, late)));
        assert!(!stepped(
            &c.handle(SimEvent::Repeat(go, writer(9, 4)), late)
        ));
        assert!(stepped(&c.handle(SimEvent::Repeat(go, writer(1, 4)), late)));
        // A new episode forgets the resend of the last one.
        c.reset(2, 2);
        assert!(!stepped(
            &c.handle(SimEvent::Repeat(go, writer(1, 4)), late)
        ));
        assert_eq!((c.counters.repeats, c.counters.ignored_repeats), (1, 2));
        // Real time never repeats.
        let mut rt = core(ClockMode::RealTime);
        rt.reset(2, 1);
        rt.resent = true;
        assert!(!stepped(&rt.handle(SimEvent::Repeat(go, writer(1, 4)), t0)));
    }

    /// A resend is the very messages of the step sent (rebuilt, not sensed again), their
    /// frames under the node's prefix.
    #[test]
    fn a_resend_repeats_the_step_messages_exactly() {
        let node = SimNodeParams {
            clock_mode: ClockMode::LockStep,
            frame_prefix: "robot1/".into(),
            ..SimNodeParams::defaults()
        };
        let world = WorldSpec::named_or_file("fig4").unwrap();
        let mut c = SimNode::new(world, SimParams::default(), node, "/khepera_sim");
        let t0 = Instant::now();
        c.reset(2, 1);
        let go = c.wheels().to_twist(0.5, 0.2);
        let out = c.handle(SimEvent::Command(go, [3; 16]), t0);
        let [SimPublish::Sensors(sent)] = &out.publish[..] else {
            panic!("a step's sensors: {:?}", out.publish)
        };
        let late = c.handle(SimEvent::Tick, t0 + c.node.resend_period);
        let [SimPublish::Sensors(again)] = &late.publish[..] else {
            panic!("sent again: {:?}", late.publish)
        };
        assert_eq!(again, sent);
        assert_eq!(c.last_sensors().as_ref(), Some(&**sent));
        assert_eq!(sent.ranges[3].header.frame_id, "robot1/ir3");
        assert_eq!(sent.image.header.frame_id, "robot1/camera");
        let odom = &sent.odom;
        assert_eq!(
            (odom.header.frame_id.as_str(), odom.child_frame_id.as_str()),
            ("robot1/odom", "robot1/base_link")
        );
        assert!(odom.twist.twist.linear.x > 0.0, "the command in force");
    }

    /// Ticks a real-time node (wheels stopped) until its episode ends; the ending tick's outputs.
    fn tick_to_end(c: &mut SimNode, t: Instant) -> SimOutputs {
        for _ in 0..10_000 {
            let out = c.handle(SimEvent::Tick, t);
            if out
                .publish
                .iter()
                .any(|p| matches!(p, SimPublish::Ended(..)))
            {
                return out;
            }
        }
        panic!("the episode never ended");
    }

    #[test]
    fn lock_step_steps_only_for_its_brain_until_it_falls_silent() {
        let mut c = core(ClockMode::LockStep);
        let t0 = Instant::now();
        c.reset(1, 1);
        let w = c.wheels();
        let go = w.to_twist(0.5, 0.5);
        let (brain, stranger) = ([1; 16], [9; 16]);
        let stepped = |e: &CommandEffect| matches!(e, CommandEffect::Stepped(_));
        assert!(
            stepped(&c.command_from(&go, brain, t0).0),
            "the first command pairs"
        );
        for _ in 0..100 {
            assert!(matches!(
                c.command_from(&go, stranger, t0).0,
                CommandEffect::Ignored
            ));
        }
        assert_eq!((c.counters.foreign_commands, c.counters.steps), (100, 1));
        assert!(stepped(&c.command_from(&go, brain, t0).0));
        // The brain falls silent (killed); after resend_period a new one takes over.
        let later = t0 + c.node.resend_period;
        assert!(stepped(&c.command_from(&go, stranger, later).0));
        assert_eq!(c.counters.re_paired, 1);
        assert!(
            matches!(c.command_from(&go, brain, later).0, CommandEffect::Ignored),
            "the old writer is now the stranger"
        );
        // The pairing holds across episodes: a stranger commanding first in a new episode does
        // not take the world over.
        c.reset(1, 2);
        assert!(matches!(
            c.command_from(&go, brain, later).0,
            CommandEffect::Ignored
        ));
        assert!(stepped(&c.command_from(&go, stranger, later).0));
    }

    #[test]
    fn once_the_brain_node_is_known_only_its_participant_steps_the_world() {
        let with_brain = |brain_node: &str| {
            SimNode::new(
                WorldSpec::named_or_file("fig4").unwrap(),
                SimParams::default(),
                SimNodeParams {
                    clock_mode: ClockMode::LockStep,
                    brain_node: brain_node.into(),
                    ..SimNodeParams::defaults()
                },
                "/khepera_sim",
            )
        };
        let mut c = with_brain("/cfcs_brain");
        let t0 = Instant::now();
        c.reset(1, 1);
        let go = c.wheels().to_twist(0.5, 0.5);
        let stepped = |e: &CommandEffect| matches!(e, CommandEffect::Stepped(_));
        // The brain's participant 1..1 and its writer; a stranger's participant 9..9.
        let (brain_part, brain) = ([1; 16], writer(1, 3));
        let stranger = [9; 16];
        // A stranger commands before anyone is known: it pairs (the brain is not known yet).
        assert!(stepped(&c.command_from(&go, stranger, t0).0));
        let nodes = |v: &[&str]| v.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        c.handle(SimEvent::Participant([9; 16], nodes(&["/hostile"])), t0);
        assert!(
            stepped(&c.command_from(&go, stranger, t0).0),
            "still no brain known"
        );
        let out = c.handle(
            SimEvent::Participant(brain_part, nodes(&["/cfcs_brain"])),
            t0,
        );
        assert!(out.log.iter().any(|(_, m)| m.contains("/cfcs_brain found")));
        // The brain takes over at once, although the stranger was not silent.
        assert!(stepped(&c.command_from(&go, brain, t0).0));
        assert_eq!(c.counters.re_paired, 1);
        let before = c.counters.foreign_commands;
        for _ in 0..10 {
            assert!(matches!(
                c.command_from(&go, stranger, t0 + Duration::from_secs(9)).0,
                CommandEffect::Ignored
            ));
        }
        assert_eq!(
            c.counters.foreign_commands,
            before + 10,
            "even when the brain is silent"
        );
        // Another writer of the brain's participant (a restarted brain) only after silence.
        let other = writer(1, 4);
        assert!(matches!(
            c.command_from(&go, other, t0).0,
            CommandEffect::Ignored
        ));
        assert!(stepped(
            &c.command_from(&go, other, t0 + c.node.resend_period).0
        ));
        // A participant that no longer hosts the brain is forgotten; with none left, the old
        // rule (first writer, until silent) holds again.
        c.handle(SimEvent::Participant(brain_part, vec![]), t0);
        let late = t0 + c.node.resend_period * 3;
        assert!(stepped(&c.command_from(&go, stranger, late).0));
        // With brain_node empty, a brain announcement changes nothing.
        let mut c = with_brain("");
        c.reset(1, 1);
        c.handle(
            SimEvent::Participant(brain_part, nodes(&["/cfcs_brain"])),
            t0,
        );
        assert!(stepped(&c.command_from(&go, stranger, t0).0));
        assert!(matches!(
            c.command_from(&go, brain, t0).0,
            CommandEffect::Ignored
        ));
    }

    #[test]
    fn real_time_auto_episodes_follow_each_other_and_service_mode_waits() {
        let mut c = core(ClockMode::RealTime);
        let t0 = Instant::now();
        c.start(t0);
        let first_seed = c.status().seed;
        tick_to_end(&mut c, t0);
        assert_eq!(c.phase(), Phase::Done);
        let out = c.handle(SimEvent::Tick, t0);
        assert!(
            matches!(
                out.publish[..],
                [SimPublish::Status(_), SimPublish::Sensors(_)]
            ),
            "auto: the next tick starts the next episode"
        );
        assert_eq!((c.phase(), c.status().episode), (Phase::Running, 1));
        assert_eq!(
            c.status().seed,
            cfcs_experiment::experiment::episode_seed(0, 1),
            "episode 1 of the same run"
        );
        assert_ne!(c.status().seed, first_seed);
        tick_to_end(&mut c, t0);
        c.handle(SimEvent::Tick, t0);
        assert_eq!(c.status().episode, 2, "and so on");

        let node = SimNodeParams {
            clock_mode: ClockMode::RealTime,
            episodes: EpisodeMode::Service,
            ..SimNodeParams::defaults()
        };
        let mut c = SimNode::new(
            WorldSpec::named_or_file("fig4").unwrap(),
            SimParams::default(),
            node,
            "/khepera_sim",
        );
        c.start(t0);
        tick_to_end(&mut c, t0);
        for _ in 0..5 {
            let out = c.handle(SimEvent::Tick, t0);
            assert!(out.publish.is_empty(), "service: nothing until a reset");
        }
        assert_eq!(c.phase(), Phase::Done);
    }

    #[test]
    fn real_time_starts_episode_zero_and_follows_its_cmd_timeout() {
        let mut c = core(ClockMode::RealTime);
        let t0 = Instant::now();
        let out = c.start(t0);
        assert!(matches!(
            out.publish[..],
            [SimPublish::Status(_), SimPublish::Sensors(_)]
        ));
        assert_eq!(c.status().episode, 0);
        let w = c.wheels();
        c.handle(SimEvent::Command(w.to_twist(1.0, 1.0), [0; 16]), t0);
        c.handle(
            SimEvent::Parameter("cmd_timeout".into(), Value::Double(5.0)),
            t0,
        );
        let out = c.handle(SimEvent::Tick, t0 + Duration::from_secs(2));
        assert!(matches!(out.publish[..], [SimPublish::Sensors(_)]));
        assert_eq!(
            c.counters.timeout_stops, 0,
            "within the new timeout the command holds"
        );
        let mut t = Twist::default();
        t.linear.x = f64::NAN;
        let out = c.handle(SimEvent::Command(t, [0; 16]), t0);
        assert!(out.log[0].1.contains("cmd_vel refused"), "{:?}", out.log);
        let out = c.handle(SimEvent::Undecodable("short".into()), t0);
        assert_eq!(out.log.len(), 1);
        assert_eq!(c.counters.undecodable_commands, 1);
    }
}
