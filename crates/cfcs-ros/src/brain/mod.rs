//! The brain node's logic without DDS. Every arrival is a [`BrainEvent`]; [`BrainNode::handle`]
//! answers with what to publish, what to log and, for a service request, the reply. Perception
//! assembly, decisions, episode ends (with the reward, as a real robot's supervisor gives them),
//! state files, the sensor watchdog, staleness and checkpoints all live here, tested without
//! DDS; the `cfcs_brain` binary only wires them to topics, services and timers.

pub mod assembly;
mod diagnostics;
pub mod endpoints;
pub mod params;
mod state;

pub use state::{
    end_record_path, make_learner, read_state, resumes_checkpoint, write_atomic, Durability,
};

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use cfcs::{Decision, Learner};
use ros2_client::ros2::LogLevel;

use crate::args::Value;
use crate::convert::{rule_base_msg, Rejected};
use crate::event::Outputs;
use crate::msg::{
    self, DiagnosticArray, EndEpisodeRequest, EndEpisodeResponse, Header, Image, Range,
    StateFileRequest, StateFileResponse, Time, Twist,
};
use crate::throttle::Throttle;

use crate::profile::SyncMode;
use assembly::Assembly;
use params::BrainParams;
use state::{answer, no_path, not_lived, EndRecord};

/// Everything that can happen to the brain.
#[derive(Clone, Debug)]
pub enum BrainEvent {
    /// IR sensor `i` (0..8) reported.
    Range(usize, Range),
    /// The camera reported.
    Image(Image),
    /// A message on `topic` that could not be decoded.
    Undecodable {
        /// The topic's role ("ir", "image", "reward").
        topic: &'static str,
        /// The decoder's reason.
        error: String,
    },
    /// A per-step reward (`cfcs/reward`).
    Reward(f64),
    /// `cfcs/end_episode` was called.
    EndEpisode(EndEpisodeRequest),
    /// `cfcs/save_state` was called.
    SaveState(StateFileRequest),
    /// `cfcs/load_state` was called.
    LoadState(StateFileRequest),
    /// The sensor watchdog's tick.
    Watchdog,
    /// Time for `/diagnostics`.
    Diagnostics,
    /// A dynamic parameter changed.
    Parameter(String, Value),
}

/// What the brain publishes.
#[derive(Clone, Debug, PartialEq)]
pub enum BrainPublish {
    /// A wheel command (the shell stamps it when the profile's type is stamped).
    Command(Twist),
    /// Exact sync: the command that answered a perception, again, for that perception sent
    /// again (lock-step: the first answer may have been lost), on `cmd_vel_repeat`.
    Repeat(Twist),
    /// The rule base.
    Rules(msg::RuleBase),
    /// Diagnostics.
    Diagnostics(DiagnosticArray),
}

/// The reply to a service request.
#[derive(Clone, Debug, PartialEq)]
pub enum BrainReply {
    /// To `cfcs/end_episode`.
    EndEpisode(EndEpisodeResponse),
    /// To `cfcs/save_state` or `cfcs/load_state`.
    State(StateFileResponse),
}

/// The outputs of one event.
pub type BrainOutputs = Outputs<BrainPublish, BrainReply>;

/// Per-episode tallies for the episode-end response.
#[derive(Clone, Debug, Default)]
struct EpisodeTally {
    decisions: u32,
    biased: u32,
    covered: u32,
}

/// Step latency statistics over a diagnostics period.
#[derive(Clone, Debug, Default)]
pub struct Latency {
    /// Decisions in the period.
    pub count: u64,
    /// Sum of latencies (s).
    pub sum: f64,
    /// Largest latency (s).
    pub max: f64,
}

/// The brain node's state.
pub struct BrainNode {
    params: BrainParams,
    name: String,
    learner: Learner,
    assembly: Assembly,
    last: Option<Decision>,
    /// The command of the last decision (repeated for its perception sent again).
    last_command: Option<Twist>,
    /// Commands repeated for perceptions sent again.
    pub repeats: u64,
    last_matched: u32,
    tally: EpisodeTally,
    last_end: Option<(u64, EndEpisodeResponse)>,
    /// The learner's decision count when it was resumed from the checkpoint: until it decides
    /// again, a numbered episode it is asked to end was lived by the brain that died.
    resumed_at: Option<u64>,
    /// Inputs refused, per reason.
    pub rejected: BTreeMap<&'static str, u64>,
    latency: Latency,
    last_perception: Option<Instant>,
    stale_reported: bool,
    unstamped_reported: bool,
    moving: bool,
    throttle: Throttle,
    /// Refusals counted when the last `/diagnostics` went out (its level is about the period).
    rejected_at_last_report: u64,
}

impl BrainNode {
    /// A brain over `learner` with `params`; `name` (the node's fully qualified name) labels
    /// its diagnostics.
    pub fn new(params: BrainParams, learner: Learner, name: &str) -> Self {
        let assembly = Assembly::with_limits(
            params.camera_width,
            params.camera_height,
            params.profile.sync,
            params.sensor_timeout,
            params.limits,
        );
        Self {
            params,
            name: name.to_string(),
            learner,
            assembly,
            last: None,
            last_command: None,
            repeats: 0,
            last_matched: 0,
            tally: EpisodeTally::default(),
            last_end: None,
            resumed_at: None,
            rejected: BTreeMap::new(),
            latency: Latency::default(),
            last_perception: None,
            stale_reported: false,
            unstamped_reported: false,
            rejected_at_last_report: 0,
            moving: false,
            throttle: Throttle::new(std::time::Duration::from_secs(5)),
        }
    }

    /// The learner.
    pub fn learner(&self) -> &Learner {
        &self.learner
    }

    /// Tells the brain that its learner was resumed from `checkpoint_path`
    /// ([`resumes_checkpoint`]). It takes over the checkpoint's end record when the record
    /// describes that checkpoint, so a retried end of the episode the checkpoint holds is
    /// answered as before; and until it decides, it refuses to end any other numbered episode
    /// (`not_lived`): a brain that died mid-episode, or after the simulator ended the
    /// episode but before this end, lived it, not this one. Returns what it found, to log.
    pub fn resumed(&mut self) -> String {
        let episodes = self.learner.counters().episodes;
        self.resumed_at = Some(self.learner.counters().steps);
        let path = end_record_path(Path::new(&self.params.checkpoint_path));
        let record = std::fs::read_to_string(&path)
            .ok()
            .and_then(|t| serde_json::from_str::<EndRecord>(&t).ok());
        match record {
            Some(r) if r.episodes == episodes => {
                self.last_end = Some((r.episode, r.response));
                format!("the checkpoint holds episode {} ended", r.episode)
            }
            Some(r) => format!(
                "end record {} is for {} episodes, the checkpoint holds {episodes}: ignored",
                path.display(),
                r.episodes
            ),
            None => format!("no end record at {}", path.display()),
        }
    }

    /// The parameters (with the current value of the dynamic ones).
    pub fn params(&self) -> &BrainParams {
        &self.params
    }

    /// The line a started node logs (tests and launchers wait for its "up:").
    pub fn up_line(&self, domain: u16) -> String {
        let l = &self.learner;
        format!(
            "{} up: {} rules, arm {}, SLGA {}, learning {}, profile {}, sync {:?}, domain {domain}",
            self.name,
            l.rules().len(),
            self.params.arm,
            l.config().slga.enabled,
            l.learning(),
            self.params.profile_name,
            self.params.profile.sync,
        )
    }

    /// Total inputs refused.
    pub fn rejected_total(&self) -> u64 {
        self.rejected.values().sum()
    }

    /// Whether a range event can complete a perception now ([`Assembly::awaits_ranges`]):
    /// the node need not wake for ranges otherwise, and takes them when it next wakes.
    pub fn awaits_ranges(&self) -> bool {
        self.assembly.awaits_ranges()
    }

    /// Perceptions seen again after they were answered.
    pub fn duplicates(&self) -> u64 {
        self.assembly.duplicates
    }

    /// Whether no complete perception came within `sensor_timeout` of `now`.
    fn stale(&self, now: Instant) -> bool {
        self.last_perception
            .is_none_or(|t| now.duration_since(t) > self.params.sensor_timeout)
    }

    /// Handles one event at `now` (monotonic); `stamp` is the node's ROS time, for the
    /// messages not answering a perception.
    pub fn handle(&mut self, event: BrainEvent, now: Instant, stamp: Time) -> BrainOutputs {
        let mut out = BrainOutputs::default();
        match event {
            BrainEvent::Range(i, r) => {
                let done = self.assembly.on_range(i, &r, now, stamp);
                self.perceived(done, now, &mut out);
            }
            BrainEvent::Image(img) => {
                let done = self.assembly.on_image(&img, now, stamp);
                // The image of the perception answered last, sent again: its command may
                // have been lost.
                if matches!(done, Ok((None, _))) && self.assembly.answered_again(img.header.stamp) {
                    if let Some(c) = self.last_command {
                        self.repeats += 1;
                        out.publish(BrainPublish::Repeat(c));
                    }
                }
                self.perceived(done, now, &mut out);
            }
            BrainEvent::Undecodable { topic, error } => {
                *self.rejected.entry("undecodable").or_default() += 1;
                if self.throttle.hit("undecodable", now) {
                    out.log(
                        LogLevel::Warn,
                        format!("{topic}: unreadable message: {error}"),
                    );
                }
            }
            BrainEvent::Reward(r) => {
                if let Err(why) = self.reward(r) {
                    if self.throttle.hit(why.key(), now) {
                        out.log(LogLevel::Warn, format!("reward {r} refused: {why}"));
                    }
                }
            }
            BrainEvent::EndEpisode(req) => {
                let before = self.learner.counters().episodes;
                let resp = self.end_episode(req.episode, req.reward);
                let ended = self.learner.counters().episodes != before;
                if !resp.success && self.throttle.hit("end_reward", now) {
                    out.log(LogLevel::Warn, resp.message.clone());
                }
                // Stamped in the robot's time: the perception last answered (the episode's
                // last decision), so that the same run gives the same messages in any clock.
                out.publish(BrainPublish::Rules(self.rules_msg(Header {
                    stamp: self.assembly.answered().unwrap_or(stamp),
                    frame_id: String::new(),
                })));
                let every = self.params.checkpoint_every;
                if ended && every > 0 && resp.episodes.is_multiple_of(every) {
                    if let Some(p) = self.state_path("") {
                        if let Err(e) = self.checkpoint(&p) {
                            out.log(
                                LogLevel::Error,
                                format!("checkpoint {} failed: {e}", p.display()),
                            );
                        }
                    }
                }
                out.reply = Some(BrainReply::EndEpisode(resp));
            }
            BrainEvent::SaveState(req) => {
                let resp = match self.state_path(&req.path) {
                    None => no_path(),
                    Some(p) => answer(&p, self.save(&p)),
                };
                out.reply = Some(BrainReply::State(resp));
            }
            BrainEvent::LoadState(req) => {
                let resp = match self.state_path(&req.path) {
                    None => no_path(),
                    Some(p) => {
                        let r = self.load(&p);
                        if r.is_ok() {
                            out.log(
                                LogLevel::Info,
                                format!("loaded learner state {}", p.display()),
                            );
                        }
                        answer(&p, r)
                    }
                };
                out.reply = Some(BrainReply::State(resp));
            }
            BrainEvent::Watchdog => self.watchdog(now, &mut out),
            BrainEvent::Diagnostics => {
                let stale = self.stale(now);
                out.publish(BrainPublish::Diagnostics(diagnostics::message(
                    self, stale, stamp,
                )));
            }
            BrainEvent::Parameter(name, value) => {
                if let ("learning", Value::Bool(on)) = (name.as_str(), value) {
                    self.params.learning = on;
                    self.learner.set_learning(on);
                }
            }
        }
        out
    }

    /// Sensors silent: with a real robot (latest sync) the wheels stop once; in lock-step the
    /// world waits for us anyway, so nothing is sent.
    fn watchdog(&mut self, now: Instant, out: &mut BrainOutputs) {
        let stale = self.stale(now);
        if stale && !self.stale_reported {
            if self.assembly.sync() == SyncMode::Latest && self.moving {
                out.publish(BrainPublish::Command(Twist::default()));
                self.moving = false;
            }
            self.stale_reported = true;
            if self.last_perception.is_some() {
                out.log(
                    LogLevel::Warn,
                    format!(
                        "no complete perception for {:.1} s: sensors stale",
                        self.params.sensor_timeout.as_secs_f64()
                    ),
                );
            }
        } else if !stale {
            self.stale_reported = false;
        }
    }

    /// An input was assembled (or refused).
    fn perceived(
        &mut self,
        done: Result<(Option<Time>, bool), Rejected>,
        now: Instant,
        out: &mut BrainOutputs,
    ) {
        if let Ok((_, true)) = done {
            if self.throttle.hit("time_jump_back", now) {
                out.log(
                    LogLevel::Warn,
                    format!(
                        "sensor stamps went back in time (a restarted simulator, a world reset): a new time base, deciding on [{} so far]",
                        self.assembly.jumps_back
                    ),
                );
            }
        }
        if self.assembly.unstamped == 1 && !self.unstamped_reported {
            self.unstamped_reported = true;
            out.log(
                LogLevel::Warn,
                "an input with a zero stamp: taken as unstamped (paired as it comes, never a resend)",
            );
        }
        match done {
            Ok((Some(stamp), _)) => self.decide(stamp, now, out),
            Ok((None, _)) => {}
            Err(why) => {
                *self.rejected.entry(why.key()).or_default() += 1;
                if self.throttle.hit(why.key(), now) {
                    out.log(
                        LogLevel::Warn,
                        format!(
                            "input refused: {why} [{} refused so far]",
                            self.rejected_total()
                        ),
                    );
                }
            }
        }
    }

    /// Decides on the perception stamped `stamp`.
    fn decide(&mut self, stamp: Time, now: Instant, out: &mut BrainOutputs) {
        let started = Instant::now();
        let period = self.params.rules_period;
        let explain = period > 0 && (self.learner.counters().steps + 1).is_multiple_of(period);
        let d = if explain {
            let (d, e) = self.learner.decide_explained(self.assembly.perception());
            self.last_matched = e.matched.len() as u32;
            d
        } else {
            self.learner.decide(self.assembly.perception())
        };
        self.tally.decisions += 1;
        self.tally.biased += d.biased as u32;
        self.tally.covered += d.covered as u32;
        let twist = self.params.wheels.to_twist(d.action.left, d.action.right);
        self.last = Some(d);
        self.last_command = Some(twist);
        self.last_perception = Some(now);
        if self.stale_reported {
            out.log(LogLevel::Info, "sensors back: deciding again");
            self.stale_reported = false;
        }
        self.moving = twist != Twist::default();
        out.publish(BrainPublish::Command(twist));
        if explain {
            out.publish(BrainPublish::Rules(self.rules_msg(Header {
                stamp,
                frame_id: String::new(),
            })));
        }
        let dt = started.elapsed().as_secs_f64();
        self.latency.count += 1;
        self.latency.sum += dt;
        self.latency.max = self.latency.max.max(dt);
    }

    /// The rule base as a message.
    pub fn rules_msg(&self, header: Header) -> msg::RuleBase {
        rule_base_msg(&self.learner, self.last.as_ref(), self.last_matched, header)
    }

    /// Adds a reward to the current episode; a refusal (not finite) is counted.
    fn reward(&mut self, r: f64) -> Result<(), Rejected> {
        if !self.learner.reward(r) {
            *self.rejected.entry("reward_non_finite").or_default() += 1;
            return Err(Rejected::NotFinite("reward"));
        }
        Ok(())
    }

    /// Ends episode `episode` (0: unnumbered): adds `reward`, then profit sharing and
    /// extraction. Asked again for the episode it just ended, it returns the same response and
    /// learns nothing (a retried request whose response was lost).
    pub fn end_episode(&mut self, episode: u64, reward: f64) -> EndEpisodeResponse {
        if let Some((e, r)) = &self.last_end {
            if episode != 0 && *e == episode {
                return r.clone();
            }
        }
        let c = self.learner.counters();
        if episode != 0 && self.resumed_at == Some(c.steps) {
            return not_lived(episode, c.episodes);
        }
        let ok = self.reward(reward).is_ok();
        let report = self.learner.end_episode();
        let t = std::mem::take(&mut self.tally);
        let c = self.learner.counters();
        let r = EndEpisodeResponse {
            success: ok,
            message: if ok {
                String::new()
            } else {
                format!("reward {reward} refused: not finite")
            },
            episodes: c.episodes,
            decisions: t.decisions,
            distinct_rules: report.distinct_rules as u32,
            biased_decisions: t.biased,
            covered_decisions: t.covered,
            mean_strength: self.learner.rules().mean_strength(),
            replacements: c.replacements,
            covers: c.covers,
        };
        if episode != 0 && r.success {
            self.last_end = Some((episode, r.clone()));
        }
        r
    }

    /// Latency since the last call.
    fn take_latency(&mut self) -> Latency {
        std::mem::take(&mut self.latency)
    }
}

#[cfg(test)]
mod tests;
