//! The brain node's logic without DDS. Every arrival is a [`BrainEvent`]; [`BrainNode::handle`]
//! answers with what to publish, what to log and, for a service request, the reply. Perception
//! assembly, decisions, episode ends (with the reward, as a real robot's supervisor gives them),
//! state files, the sensor watchdog, staleness and checkpoints all live here, tested without
//! DDS; the `cfcs_brain` binary only wires them to topics, services and timers.

pub mod assembly;
mod diagnostics;
pub mod endpoints;
pub mod params;

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

use cfcs::{Decision, Learner};
use cfcs_experiment::config::ExperimentConfig;
use cfcs_experiment::experiment::learner_seed;
use ros2_client::ros2::LogLevel;

use crate::args::Value;
use crate::convert::{rule_base_msg, Rejected};
use crate::error::{NodeError, StateFileError};
use crate::event::Outputs;
use crate::msg::{
    self, DiagnosticArray, EndEpisodeRequest, EndEpisodeResponse, Header, Image, Range,
    StateFileRequest, StateFileResponse, Time, Twist,
};
use crate::throttle::Throttle;

use crate::profile::SyncMode;
use assembly::Assembly;
use params::BrainParams;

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

/// Reads a learner state file.
pub fn read_state(path: &Path) -> Result<Learner, StateFileError> {
    let p = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| StateFileError::Io {
        path: p.clone(),
        source,
    })?;
    Learner::load_json(&text).map_err(|e| StateFileError::Parse {
        path: p,
        reason: e.to_string(),
    })
}

/// How far [`write_atomic`] carries a file before it returns.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Durability {
    /// Put in place in one step, unflushed: the kernel holds the whole file, so a crash of the
    /// node (the case `resume` covers) never leaves it partial; a crash of the machine may lose
    /// it, or leave it empty.
    Node,
    /// Also flushed to the disk (`fsync` of the file before it takes the old one's place and
    /// of its directory after): it survives a crash of the machine too. Some 1 ms a file here.
    Disk,
}

/// Writes `bytes` to `path` atomically: a temporary file (`.NAME.tmp-...`) in the same
/// directory, then put in `path`'s place in one step (`replace`), so a reader (or a crash
/// mid-write) never sees a partial file; with [`Durability::Disk`] flushed to the disk as well.
pub fn write_atomic(
    path: &Path,
    bytes: &[u8],
    durability: Durability,
) -> Result<(), StateFileError> {
    let io = |source| StateFileError::Io {
        path: path.display().to_string(),
        source,
    };
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(io)?;
    let name = path
        .file_name()
        .map_or("state".into(), |f| f.to_string_lossy());
    let mut tmp = tempfile::Builder::new()
        .prefix(&format!(".{name}.tmp-"))
        .tempfile_in(dir)
        .map_err(io)?;
    tmp.write_all(bytes).map_err(io)?;
    let disk = durability == Durability::Disk;
    if disk {
        tmp.as_file().sync_all().map_err(io)?;
    }
    replace(tmp, path).map_err(io)?;
    if disk {
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
    }
    Ok(())
}

/// Puts the complete file `tmp` in the place of `path` in one step. On Linux, when `path`
/// exists, the two are exchanged (`renameat2(RENAME_EXCHANGE)`) and the old file, now at the
/// temporary name, is removed: ext4 (`auto_da_alloc`) starts writing back a file whose rename
/// replaces another, some 180 us of a 30 kB checkpoint here, which an exchange does not ask
/// for. Elsewhere, or where the exchange is refused (no such file yet, or a file system
/// without it), and always for a directory at `path` (which a rename refuses to replace), a
/// rename over `path`.
fn replace(tmp: tempfile::NamedTempFile, path: &Path) -> std::io::Result<()> {
    #[cfg(target_os = "linux")]
    if std::fs::symlink_metadata(path).is_ok_and(|m| !m.is_dir()) {
        use rustix::fs::{renameat_with, RenameFlags, CWD};
        if renameat_with(CWD, tmp.path(), CWD, path, RenameFlags::EXCHANGE).is_ok() {
            // `path` holds the new file; a failure to remove the old one leaves only a
            // temporary file behind, as a crash mid-write would.
            let _ = tmp.close();
            return Ok(());
        }
    }
    tmp.persist(path).map(drop).map_err(|e| e.error)
}

/// Whether [`make_learner`] resumes from the checkpoint: `resume` is set and the checkpoint
/// exists. Such a brain is then told so with [`BrainNode::resumed`].
pub fn resumes_checkpoint(p: &BrainParams) -> bool {
    p.resume && !p.checkpoint_path.is_empty() && Path::new(&p.checkpoint_path).exists()
}

/// The file next to checkpoint `path` that names the episode the checkpoint ended last and
/// the response that end gave (`<path>.end.json`).
pub fn end_record_path(path: &Path) -> PathBuf {
    let mut name = path.as_os_str().to_owned();
    name.push(".end.json");
    PathBuf::from(name)
}

/// What [`end_record_path`] holds.
#[derive(serde::Serialize, serde::Deserialize)]
struct EndRecord {
    /// The numbered episode ended.
    episode: u64,
    /// The learner's episode count after it: the record describes a checkpoint only if the
    /// checkpoint holds this many episodes.
    episodes: u64,
    response: EndEpisodeResponse,
}

/// The response to an end of an episode this brain did not live: it was resumed from its
/// checkpoint and has not decided since, so the episode's decisions died with the brain before
/// it (the caller runs the episode again). The message starts with `not lived:`.
fn not_lived(episode: u64, episodes: u64) -> EndEpisodeResponse {
    EndEpisodeResponse {
        success: false,
        message: format!(
            "not lived: episode {episode} was lived by a brain that stopped before ending it; \
             this one resumed from its checkpoint at {episodes} episodes and has not decided \
             since, so the episode must be run again"
        ),
        episodes,
        ..EndEpisodeResponse::default()
    }
}

/// The learner the parameters ask for: from the checkpoint when resuming and it exists, else
/// from `state_file`, else a new one from the configuration; and the line that says which.
pub fn make_learner(p: &BrainParams) -> Result<(Learner, Option<String>), NodeError> {
    let checkpoint = &p.checkpoint_path;
    if resumes_checkpoint(p) {
        let mut l = read_state(Path::new(checkpoint))?;
        l.set_learning(p.learning);
        let why = format!(
            "resumed from checkpoint {checkpoint} ({} episodes)",
            l.counters().episodes
        );
        return Ok((l, Some(why)));
    }
    if !p.state_file.is_empty() {
        let mut l = read_state(Path::new(&p.state_file))?;
        l.set_learning(p.learning);
        return Ok((l, Some(format!("loaded {}", p.state_file))));
    }
    if !p.learning {
        return Err(NodeError::Setup(
            "learning is false but no state_file is given: a brain that does not learn needs a trained rule base".into(),
        ));
    }
    let mut cfg = match p.config_file.as_str() {
        "" => ExperimentConfig::default(),
        f => ExperimentConfig::from_file(Path::new(f))?,
    };
    cfg.learner.slga.enabled = p.slga;
    Ok((Learner::from_seed(cfg.learner, learner_seed(p.seed))?, None))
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
            "{} up: {} rules, SLGA {}, learning {}, profile {}, sync {:?}, domain {domain}",
            self.name,
            l.rules().len(),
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

    /// The file a state request names, or `checkpoint_path` when it names none.
    fn state_path(&self, requested: &str) -> Option<PathBuf> {
        let p = if requested.is_empty() {
            self.params.checkpoint_path.as_str()
        } else {
            requested
        };
        (!p.is_empty()).then(|| PathBuf::from(p))
    }

    /// A checkpoint: the end record of the last numbered episode ended (when there is one),
    /// then the learner's state, each written atomically (to the disk with `checkpoint_sync`).
    /// A brain that dies between the two leaves a record for one episode more than the state
    /// holds, which [`BrainNode::resumed`] ignores.
    fn checkpoint(&self, path: &Path) -> Result<(), StateFileError> {
        let durability = self.params.checkpoint_sync;
        if let Some((episode, response)) = &self.last_end {
            let record = EndRecord {
                episode: *episode,
                episodes: self.learner.counters().episodes,
                response: response.clone(),
            };
            let text = serde_json::to_string(&record).expect("an end record serialises");
            write_atomic(&end_record_path(path), text.as_bytes(), durability)?;
        }
        self.write_state(path, durability)
    }

    /// Saves the learner's exact state atomically, flushed to the disk (as `save_state` asks).
    pub fn save(&self, path: &Path) -> Result<(), StateFileError> {
        self.write_state(path, Durability::Disk)
    }

    /// Writes the learner's exact state to `path` atomically, as far as `durability` says.
    fn write_state(&self, path: &Path, durability: Durability) -> Result<(), StateFileError> {
        write_atomic(path, self.learner.save_json().as_bytes(), durability)
    }

    /// Loads a learner state saved by [`BrainNode::save`] (or `cfcs train`); learning stays as
    /// the `learning` parameter says. A file that does not load leaves the learner as it was.
    pub fn load(&mut self, path: &Path) -> Result<(), StateFileError> {
        self.learner = read_state(path)?;
        self.learner.set_learning(self.params.learning);
        self.last = None;
        self.last_end = None;
        self.resumed_at = None;
        self.tally = EpisodeTally::default();
        Ok(())
    }
}

fn no_path() -> StateFileResponse {
    StateFileResponse {
        success: false,
        message: "no path given and checkpoint_path is empty".into(),
        path: String::new(),
    }
}

fn answer(path: &Path, r: Result<(), StateFileError>) -> StateFileResponse {
    StateFileResponse {
        success: r.is_ok(),
        message: r.err().map_or(String::new(), |e| e.to_string()),
        path: path.display().to_string(),
    }
}

#[cfg(test)]
mod tests;
