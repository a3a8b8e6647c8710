//! The simulator node's logic without DDS. Every arrival is a [`SimEvent`];
//! [`SimNode::handle`] answers with what to publish, what to log and, for a reset request, the
//! reply: episodes (reset by service, status on a topic), the two clock modes, lock-step resends,
//! the command timeout of real time, and the sensor messages of each step. In lock-step mode
//! the world advances exactly one step per command answering the latest perception; in real
//! time a timer steps it with the latest command, or with the wheels stopped once commands are
//! older than the timeout. The `khepera_sim` binary only wires this to topics and timers.

pub mod endpoints;
pub mod params;

pub use cfcs_wire::sensors::Sensors;

use std::time::{Duration, Instant};

use cfcs_experiment::config::ExperimentConfig;
use cfcs_wire::{sensors, topics};
use khepera::{IrReading, Outcome, Sim, SimParams, WorldSpec, IR_COUNT};
use ros2_client::ros2::LogLevel;

use crate::args::Value;
use crate::choice::choices;
use crate::convert::{Rejected, Wheels};
use crate::error::NodeError;
use crate::event::Outputs;
use crate::msg::{
    Clock, DiagnosticArray, DiagnosticStatus, EpisodeStatus, Header, KeyValue, Odometry,
    ResetEpisodeRequest, ResetEpisodeResponse, Time, Twist,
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
    frames: sensors::Frames,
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
            sensors::step_nanos(sim.params()),
            sensors::launch_nanos(sim.params()),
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
            frames: sensors::Frames::new(&node.frame_prefix),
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
                self.commanded(topics::sim::CMD_VEL, done, now, &mut out);
            }
            SimEvent::Repeat(t, from) => {
                if self.repeat_answers(&from) {
                    self.counters.repeats += 1;
                    let done = self.apply(&t, now);
                    self.commanded(topics::sim::CMD_VEL_REPEAT, done, now, &mut out);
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
        sensors::episode_status(&self.sim, self.episode, self.seed, &self.frames, self.now())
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
        sensors::sensors(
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
        sensors::odometry(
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
    /// from the brain's participant once it is known (even while a stranger that commanded
    /// first still holds the pairing: the brain's answer to this perception may have been
    /// refused as foreign before the brain was known, and then only its repeat can step the
    /// world), else from the paired writer's participant.
    fn repeat_answers(&self, from: &[u8; 16]) -> bool {
        self.mode == ClockMode::LockStep
            && self.phase == Phase::Running
            && self.resent
            && if self.brain_participants.is_empty() {
                self.paired
                    .is_none_or(|(w, _)| guid_prefix(&w) == guid_prefix(from))
            } else {
                self.is_brain(from)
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
mod tests;
