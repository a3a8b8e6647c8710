//! The in-process recorder: an [`Observer`] of `cfcs_experiment`'s training loop that writes
//! what `khepera_sim` and `cfcs_brain` (default parameters, lock-step) publish in the same run,
//! message for message, built by the nodes' own functions ([`crate::sensors`],
//! [`crate::convert`]): at a reset the episode's status and first sensors; per decision the
//! command and, every `rules_period` decisions, the rule base; per step the next sensors; at an
//! episode's end its status, pose and clock, then the rule base after profit sharing.

use std::io::{Seek, Write};

use cfcs::{Decision, Learner, Perception};
use cfcs_experiment::experiment::{episode_seed, Observer};
use khepera::{IrReading, Outcome, Sim, IR_COUNT};

use crate::convert::{rule_base_msg, Wheels};
use crate::msg::{Header, RosType, Time};
use crate::sensors;
use crate::topics::{at_root, brain, sim};

use super::{RecordError, Recorder};

/// Records a training run of seed `run_seed` as the node pair would publish it.
pub struct InProcess<W: Write + Seek> {
    rec: Recorder<W>,
    run_seed: u64,
    rules_period: u64,
    brain_wheels: Wheels,
    wheels: Option<Wheels>,
    step_nanos: u64,
    clock_nanos: u64,
    command: (f32, f32),
    last: Option<Decision>,
    matched: u32,
    /// The simulator's frames, unprefixed as with the node's default `frame_prefix`.
    frames: sensors::Frames,
    error: Option<RecordError>,
}

impl<W: Write + Seek> InProcess<W> {
    /// A recorder of the run seeded `run_seed`, with the brain's `rules_period` and wheel
    /// kinematics (the brain's parameters; by default [`super::DEFAULT_RULES_PERIOD`] and the
    /// configuration's robot).
    pub fn new(rec: Recorder<W>, run_seed: u64, rules_period: u64, brain_wheels: Wheels) -> Self {
        Self {
            rec,
            run_seed,
            rules_period,
            brain_wheels,
            wheels: None,
            step_nanos: 0,
            clock_nanos: 0,
            command: (0.0, 0.0),
            last: None,
            matched: 0,
            frames: sensors::Frames::new(""),
            error: None,
        }
    }

    /// Ends the file; the counts per topic and the message bytes, or the first error met.
    pub fn finish(self) -> Result<(std::collections::BTreeMap<String, u64>, u64), RecordError> {
        if let Some(e) = self.error {
            return Err(e);
        }
        self.rec.finish()
    }

    /// Ends the file and returns what it was written into (a buffer in tests).
    pub fn into_inner(self) -> Result<W, RecordError> {
        if let Some(e) = self.error {
            return Err(e);
        }
        self.rec.into_inner()
    }

    fn now(&self) -> Time {
        Time::from_nanos(self.clock_nanos)
    }

    fn put<M: RosType + serde::Serialize>(&mut self, topic: &str, m: &M) {
        if self.error.is_none() {
            if let Err(e) = self.rec.write(topic, m, self.clock_nanos) {
                self.error = Some(e);
            }
        }
    }

    /// The rule base stamped `stamp`.
    fn rules(&mut self, learner: &Learner, stamp: Time) {
        let header = Header {
            stamp,
            frame_id: String::new(),
        };
        let m = rule_base_msg(learner, self.last.as_ref(), self.matched, header);
        self.put(&at_root(brain::RULES), &m);
    }

    fn wheels(&mut self, sim: &Sim) -> Wheels {
        if let Some(w) = self.wheels {
            return w;
        }
        self.step_nanos = sensors::step_nanos(sim.params());
        self.clock_nanos = sensors::launch_nanos(sim.params());
        let w = Wheels::of(&sim.params().robot);
        self.wheels = Some(w);
        w
    }
}

impl<W: Write + Seek> Observer for InProcess<W> {
    fn started(&mut self, sim: &Sim, episode: u64) {
        self.wheels(sim);
        self.command = (0.0, 0.0);
        let seed = episode_seed(self.run_seed, episode);
        let st = sensors::episode_status(sim, episode, seed, &self.frames, self.now());
        self.put(&at_root(sim::EPISODE_STATUS), &st);
    }

    fn sensed(&mut self, sim: &Sim, ir: &[IrReading; IR_COUNT], rgb: &[u8]) {
        let w = self.wheels(sim);
        let s = sensors::sensors(sim, ir, rgb, self.command, &w, &self.frames, self.now());
        // The order of `SimPublishers::sensors`.
        for (i, r) in s.ranges.iter().enumerate() {
            self.put(&at_root(sim::IR[i]), r);
        }
        self.put(&at_root(sim::CAMERA), &s.image);
        self.put(&at_root(sim::ODOM), &s.odom);
        self.put(sim::CLOCK, &s.clock);
    }

    fn decide(&mut self, learner: &mut Learner, p: &Perception) -> Decision {
        let period = self.rules_period;
        let explained = period > 0 && (learner.counters().steps + 1).is_multiple_of(period);
        let d = if explained {
            let (d, e) = learner.decide_explained(p);
            self.matched = e.matched.len() as u32;
            d
        } else {
            learner.decide(p)
        };
        // What the brain publishes for the decision, before the world steps.
        let twist = self.brain_wheels.to_twist(d.action.left, d.action.right);
        self.put(&at_root(sim::CMD_VEL), &twist);
        // The simulator reads the wheels back off the twist (a non-finite one never comes).
        let sim = self
            .wheels
            .expect("an episode starts before its first decision");
        self.command = sim.from_twist(&twist).unwrap_or((0.0, 0.0));
        self.last = Some(d);
        if explained {
            self.rules(learner, self.now());
        }
        d
    }

    fn stepped(&mut self, sim: &Sim, _learner: &Learner, _d: &Decision) {
        let w = self.wheels(sim);
        self.clock_nanos += self.step_nanos;
        if sim.outcome() != Outcome::Running {
            let clock = crate::msg::Clock { clock: self.now() };
            let odom = sensors::odometry(sim, self.command, &w, &self.frames, self.now());
            self.put(sim::CLOCK, &clock);
            self.put(&at_root(sim::ODOM), &odom);
        }
    }

    fn ended(&mut self, sim: &Sim, learner: &Learner, episode: u64) {
        let seed = episode_seed(self.run_seed, episode);
        let st = sensors::episode_status(sim, episode, seed, &self.frames, self.now());
        self.put(&at_root(sim::EPISODE_STATUS), &st);
        // The brain stamps it with the perception it answered last, one step before the end.
        let last = Time::from_nanos(self.clock_nanos - self.step_nanos);
        self.rules(learner, last);
    }
}
