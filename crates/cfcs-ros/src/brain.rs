//! The brain node's logic without DDS: it assembles one perception per step from the front IR
//! ranges and the camera image, runs the learner on it, and turns the decision into a twist.
//! Episode ends (with the reward) come from outside, as a real robot's supervisor would give
//! them; the learner's state can be saved and loaded at any time.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

use cfcs::{Decision, Image, Learner, Perception, IR_SENSORS};
use thiserror::Error;

use crate::convert::{check_image, decode_checked, ir_of_range, rule_base_msg, Rejected, Wheels};
use crate::msg::{self, EndEpisodeResponse, Header, Range, Time, Twist};

/// How ranges and images are paired into a perception.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Sync {
    /// All six front ranges and the image carry the same stamp (our simulator, lock-step).
    Exact,
    /// Each image is paired with the latest ranges no older than the staleness limit
    /// (real robots, whose sensors are not stamped together).
    Latest,
}

impl Sync {
    /// Parses the `sync` parameter.
    pub fn parse(s: &str) -> Result<Self, String> {
        match s {
            "exact" => Ok(Self::Exact),
            "latest" => Ok(Self::Latest),
            _ => Err(format!("{s:?} is not exact or latest")),
        }
    }
}

/// Errors of state files.
#[derive(Debug, Error)]
pub enum StateFileError {
    /// I/O.
    #[error("{path}: {source}")]
    Io {
        /// File.
        path: String,
        /// Cause.
        source: std::io::Error,
    },
    /// Not a learner state.
    #[error("{path}: {reason}")]
    Parse {
        /// File.
        path: String,
        /// Why.
        reason: String,
    },
}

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

/// A decision to publish.
#[derive(Clone, Debug)]
pub struct Output {
    /// The wheel command.
    pub twist: Twist,
    /// The stamp of the perception it answers.
    pub stamp: Time,
    /// A rule-base message, when one is due.
    pub rules: Option<msg::RuleBase>,
}

/// The brain's state.
pub struct Brain {
    learner: Learner,
    perception: Perception,
    wheels: Wheels,
    sync: Sync,
    stale_after: Duration,
    ranges: [Option<(Time, f32, Instant)>; IR_SENSORS],
    image: Option<Time>,
    answered: Option<Time>,
    last: Option<Decision>,
    last_matched: u32,
    tally: EpisodeTally,
    rules_period: u64,
    last_end: Option<(u64, EndEpisodeResponse)>,
    /// Inputs refused, per reason.
    pub rejected: BTreeMap<&'static str, u64>,
    /// Perceptions seen again after they were answered (lock-step resends).
    pub duplicates: u64,
    /// Step latency since the last [`Brain::take_latency`].
    latency: Latency,
    /// When the last complete perception was assembled.
    pub last_perception: Option<Instant>,
}

impl Brain {
    /// A brain over `learner`, reading images of `width` x `height` (others are rescaled).
    pub fn new(learner: Learner, width: usize, height: usize, wheels: Wheels, sync: Sync) -> Self {
        let perception = Perception::new([0.0; IR_SENSORS], Image::black(width, height))
            .expect("black image is a valid perception");
        Self {
            learner,
            perception,
            wheels,
            sync,
            stale_after: Duration::from_millis(500),
            ranges: [None; IR_SENSORS],
            image: None,
            answered: None,
            last: None,
            last_matched: 0,
            tally: EpisodeTally::default(),
            rules_period: 100,
            last_end: None,
            rejected: BTreeMap::new(),
            duplicates: 0,
            latency: Latency::default(),
            last_perception: None,
        }
    }

    /// Publishes the rule base every `n` decisions (0: only at episode ends).
    pub fn with_rules_period(mut self, n: u64) -> Self {
        self.rules_period = n;
        self
    }

    /// With `Sync::Latest`, ranges older than `d` do not pair with an image.
    pub fn with_staleness(mut self, d: Duration) -> Self {
        self.stale_after = d;
        self
    }

    /// The learner.
    pub fn learner(&self) -> &Learner {
        &self.learner
    }

    /// Switches learning on or off.
    pub fn set_learning(&mut self, on: bool) {
        self.learner.set_learning(on);
    }

    fn reject(&mut self, why: &Rejected) {
        *self.rejected.entry(why.key()).or_default() += 1;
    }

    /// Total inputs refused.
    pub fn rejected_total(&self) -> u64 {
        self.rejected.values().sum()
    }

    /// Front IR sensor `i` (0..6) reported `r`. Returns a decision when it completes a perception.
    pub fn on_range(
        &mut self,
        i: usize,
        r: &Range,
        now: Instant,
    ) -> Result<Option<Output>, Rejected> {
        if i >= IR_SENSORS {
            return Ok(None);
        }
        match ir_of_range(r) {
            Ok(x) => {
                self.ranges[i] = Some((r.header.stamp, x, now));
                Ok(if self.sync == Sync::Exact {
                    self.try_decide(now)
                } else {
                    None
                })
            }
            Err(e) => {
                self.reject(&e);
                Err(e)
            }
        }
    }

    /// The camera reported `img`. Returns a decision when it completes a perception.
    pub fn on_image(&mut self, img: &msg::Image, now: Instant) -> Result<Option<Output>, Rejected> {
        let stamp = img.header.stamp;
        // A bad image is refused whatever its stamp; a good one already answered is a resend
        // and must not overwrite the image of the perception being assembled.
        let layout = match check_image(img) {
            Ok(l) => l,
            Err(e) => {
                self.reject(&e);
                return Err(e);
            }
        };
        if self.answered.is_some_and(|a| stamp <= a) && self.sync == Sync::Exact {
            self.duplicates += 1;
            return Ok(None);
        }
        decode_checked(img, layout, self.perception.image_mut());
        self.image = Some(stamp);
        Ok(self.try_decide(now))
    }

    fn try_decide(&mut self, now: Instant) -> Option<Output> {
        let stamp = self.image?;
        if self.answered.is_some_and(|a| stamp <= a) {
            return None;
        }
        let mut ir = [0.0f32; IR_SENSORS];
        for (k, slot) in self.ranges.iter().enumerate() {
            let (t, x, at) = (*slot)?;
            match self.sync {
                Sync::Exact if t != stamp => return None,
                Sync::Latest if now.duration_since(at) > self.stale_after => return None,
                _ => {}
            }
            ir[k] = x;
        }
        let started = Instant::now();
        self.perception
            .refresh(ir)
            .expect("readings from ir_of_range are in [0, 1]");
        let explain =
            self.rules_period > 0 && (self.learner.counters().steps + 1) % self.rules_period == 0;
        let d = if explain {
            let (d, e) = self.learner.decide_explained(&self.perception);
            self.last_matched = e.matched.len() as u32;
            d
        } else {
            self.learner.decide(&self.perception)
        };
        self.tally.decisions += 1;
        self.tally.biased += d.biased as u32;
        self.tally.covered += d.covered as u32;
        let twist = self.wheels.to_twist(d.action.left, d.action.right);
        self.last = Some(d);
        self.answered = Some(stamp);
        self.image = None;
        self.last_perception = Some(now);
        let rules = explain.then(|| {
            self.rules_msg(Header {
                stamp,
                frame_id: String::new(),
            })
        });
        let dt = started.elapsed().as_secs_f64();
        self.latency.count += 1;
        self.latency.sum += dt;
        self.latency.max = self.latency.max.max(dt);
        Some(Output {
            twist,
            stamp,
            rules,
        })
    }

    /// The rule base as a message.
    pub fn rules_msg(&self, header: Header) -> msg::RuleBase {
        rule_base_msg(&self.learner, self.last.as_ref(), self.last_matched, header)
    }

    /// A reward for the current episode (a real robot's per-step reward); false if refused.
    pub fn reward(&mut self, r: f64) -> bool {
        if !self.learner.reward(r) {
            *self.rejected.entry("reward_non_finite").or_default() += 1;
            return false;
        }
        true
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
        let r = self.end_episode_now(reward);
        if episode != 0 && r.success {
            self.last_end = Some((episode, r.clone()));
        }
        r
    }

    fn end_episode_now(&mut self, reward: f64) -> EndEpisodeResponse {
        let ok = self.reward(reward);
        let report = self.learner.end_episode();
        let t = std::mem::take(&mut self.tally);
        let c = self.learner.counters();
        EndEpisodeResponse {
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
        }
    }

    /// Latency since the last call.
    pub fn take_latency(&mut self) -> Latency {
        std::mem::take(&mut self.latency)
    }

    /// Saves the learner's exact state atomically.
    pub fn save(&self, path: &Path) -> anyhow::Result<()> {
        crate::node::write_atomic(path, self.learner.save_json().as_bytes())
    }

    /// Loads a learner state saved by [`Brain::save`] (or `cfcs train`).
    pub fn load(&mut self, path: &Path) -> Result<(), StateFileError> {
        self.learner = read_state(path)?;
        self.last = None;
        self.last_end = None;
        self.tally = EpisodeTally::default();
        Ok(())
    }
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim_node::{ClockMode, CommandEffect, SimCore};
    use khepera::{SimParams, WorldSpec};

    fn brain() -> Brain {
        let learner = Learner::from_seed(cfcs::CfcsConfig::default(), 3).unwrap();
        Brain::new(
            learner,
            80,
            60,
            Wheels::of(&Default::default()),
            Sync::Exact,
        )
    }

    fn lock_step_sim() -> SimCore {
        let world = WorldSpec::named_or_file("fig4").unwrap();
        SimCore::new(world, SimParams::default(), ClockMode::LockStep, "")
    }

    /// Feeds sensors in the given order; returns the decision, if any.
    fn feed(
        b: &mut Brain,
        ranges: &[Range],
        image: &msg::Image,
        image_first: bool,
    ) -> Option<Output> {
        let now = Instant::now();
        let mut out = None;
        if image_first {
            out = out.or(b.on_image(image, now).unwrap());
        }
        for (i, r) in ranges.iter().enumerate() {
            out = out.or(b.on_range(i, r, now).unwrap());
        }
        if !image_first {
            out = out.or(b.on_image(image, now).unwrap());
        }
        out
    }

    #[test]
    fn one_decision_per_stamp_in_any_arrival_order() {
        let mut sim = lock_step_sim();
        let (_, s) = sim.reset(1, 1);
        let mut b = brain();
        let d = feed(&mut b, &s.ranges, &s.image, true).expect("complete perception");
        assert!(
            feed(&mut b, &s.ranges, &s.image, false).is_none(),
            "a resend is not answered again"
        );
        assert_eq!(b.duplicates, 1);
        let CommandEffect::Stepped(s2) = sim.command(&d.twist, Instant::now()).0 else {
            panic!()
        };
        assert!(feed(&mut b, &s2.ranges, &s2.image, false).is_some());
        assert_eq!(b.learner().counters().steps, 2);
    }

    #[test]
    fn a_repeated_episode_end_learns_once() {
        let mut sim = lock_step_sim();
        let (_, s) = sim.reset(1, 1);
        let mut b = brain();
        feed(&mut b, &s.ranges, &s.image, true).unwrap();
        let first = b.end_episode(7, 100.0);
        let state = b.learner().save_json();
        assert_eq!(b.end_episode(7, 100.0), first, "the same response");
        assert_eq!(b.learner().save_json(), state, "nothing learned twice");
        assert_eq!(b.end_episode(8, 0.0).episodes, 2);
        assert_eq!(b.end_episode(0, 0.0).episodes, 3);
        assert_eq!(
            b.end_episode(0, 0.0).episodes,
            4,
            "unnumbered ends are never deduplicated"
        );
    }

    #[test]
    fn mismatched_stamps_wait() {
        let mut sim = lock_step_sim();
        let (_, s) = sim.reset(1, 1);
        let mut b = brain();
        let mut img = s.image.clone();
        img.header.stamp.nanosec += 1;
        assert!(feed(&mut b, &s.ranges, &img, false).is_none());
    }

    #[test]
    fn bad_input_is_counted_not_fatal() {
        let mut b = brain();
        let mut r = Range {
            max_range: 0.05,
            ..Default::default()
        };
        r.range = f32::NAN;
        assert!(b.on_range(0, &r, Instant::now()).is_err());
        let img = msg::Image {
            encoding: "rgb8".into(),
            width: 80,
            height: 60,
            step: 240,
            data: vec![0; 10],
            ..Default::default()
        };
        assert!(b.on_image(&img, Instant::now()).is_err());
        assert_eq!(b.rejected_total(), 2);
        assert!(!b.end_episode(0, f64::NAN).success);
    }

    proptest::proptest! {
        /// Hostile sensor messages between good ones never poison learning: every command is
        /// finite and every strength stays finite.
        #[test]
        fn hostile_inputs_never_poison_learning(
            bad in proptest::collection::vec((0usize..8, proptest::num::f32::ANY, 0u32..100, 0usize..20000), 1..30),
        ) {
            let mut sim = lock_step_sim();
            let (_, mut s) = sim.reset(2, 1);
            let mut b = brain();
            for (i, range, w, len) in bad {
                let mut r = s.ranges[i].clone();
                r.range = range;
                let _ = b.on_range(i, &r, Instant::now());
                let img = msg::Image { width: w, height: 60, step: w * 3, encoding: "rgb8".into(), data: vec![7; len], ..Default::default() };
                let _ = b.on_image(&img, Instant::now());
                if let Some(o) = feed(&mut b, &s.ranges, &s.image, false) {
                    proptest::prop_assert!(o.twist.linear.x.is_finite() && o.twist.angular.z.is_finite());
                    match sim.command(&o.twist, Instant::now()).0 {
                        CommandEffect::Stepped(n) => s = *n,
                        _ => { let (_, n) = sim.reset(2, 2); s = n; }
                    }
                }
            }
            b.end_episode(0, 100.0);
            proptest::prop_assert!(b.learner().rules().rules().iter().all(|r| r.strength.is_finite()));
        }
    }

    #[test]
    fn state_round_trips_through_a_file() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("s.json");
        let mut b = brain();
        b.save(&p).unwrap();
        let before = b.learner().save_json();
        b.load(&p).unwrap();
        assert_eq!(b.learner().save_json(), before);
        std::fs::write(&p, "{ broken").unwrap();
        assert!(b.load(&p).is_err());
        assert_eq!(
            b.learner().save_json(),
            before,
            "a bad file leaves the learner as it was"
        );
    }
}
