//! One training run in process: the simulator and the learner in a loop, episode by episode,
//! measured as in the paper (successes per interval of 100 episodes, the terminal criterion),
//! plus the activation statistics behind Figs. 8 and 9 and evaluation trajectories for Fig. 7.

use std::collections::VecDeque;
use std::time::Instant;

use cfcs::{Decision, Image, Learner, Perception, IR_SENSORS};
use khepera::{reading_of_range, IrReading, Outcome, Run, Sim, WorldSpec, IR_COUNT};

pub use crate::arm::Arm;
use crate::config::ExperimentConfig;
use crate::criterion::criterion_interval;
pub use crate::rows::{Activations, EpisodeRow, IntervalRow, ANGLE_BINS};
use crate::seeds::EVAL_STREAM;
pub use crate::seeds::{episode_seed, learner_seed, mix};
use crate::ExperimentError;

type Result<T> = std::result::Result<T, ExperimentError>;

/// A finished run.
#[derive(Clone, Debug)]
pub struct RunResult {
    /// Arm.
    pub arm: Arm,
    /// Seed.
    pub seed: u64,
    /// Per episode.
    pub episodes: Vec<EpisodeRow>,
    /// Per interval.
    pub intervals: Vec<IntervalRow>,
    /// Interval where the terminal criterion first held (training may go on after it).
    pub criterion_interval: Option<u32>,
    /// Activation counts over the last `activation_intervals` intervals.
    pub activations: Activations,
    /// The trained learner.
    pub learner: Learner,
    /// The rule base the learner started from.
    pub initial_rules: cfcs::RuleBase,
    /// The world seed of each training episode, in order.
    pub episode_seeds: Vec<u64>,
    /// Decision steps in all.
    pub steps: u64,
    /// Successes of the trained learner in `frozen_episodes` new episodes with learning off.
    pub frozen_successes: u32,
    /// Wall time (s).
    pub seconds: f64,
}

impl RunResult {
    /// Successes per interval.
    pub fn successes(&self) -> Vec<u32> {
        self.intervals.iter().map(|i| i.successes).collect()
    }

    /// The primary measure: successes in the first `episodes` training episodes (the area
    /// under the learning curve; [`ExperimentConfig::curve_episodes`]).
    pub fn curve_successes(&self, episodes: u64) -> u32 {
        self.episodes
            .iter()
            .take(episodes as usize)
            .filter(|e| e.success)
            .count() as u32
    }

    /// Share of the training decisions at which no rule matched.
    pub fn no_match_share(&self) -> f64 {
        let c = self.learner.counters();
        c.no_match_decisions as f64 / (c.steps as f64).max(1.0)
    }

    /// Share of the GA runs in which bias changed the rules replaced (None for FCS).
    pub fn bias_changed_share(&self) -> Option<f64> {
        let c = self.learner.counters();
        (self.learner.config().slga.enabled && c.ga_runs > 0)
            .then(|| c.bias_changed_ga_runs as f64 / c.ga_runs as f64)
    }

    /// Mean number of rules protected by bias at a GA run (None for FCS).
    pub fn mean_protected_rules(&self) -> Option<f64> {
        let c = self.learner.counters();
        (self.learner.config().slga.enabled && c.ga_runs > 0)
            .then(|| c.protected_rules as f64 / c.ga_runs as f64)
    }
}

/// The six front IR readings of the simulator, normalised to [0, 1] for the learner through
/// their REP 117 ranges, exactly as the ROS brain reads them off `sensor_msgs/Range`.
pub fn front_ir(sim: &mut Sim) -> [f32; IR_SENSORS] {
    let ir = sim.read_ir();
    front_of(sim, &ir)
}

/// The learner's six front inputs of the simulator's eight readings `ir`.
fn front_of(sim: &Sim, ir: &[IrReading; IR_COUNT]) -> [f32; IR_SENSORS] {
    let p = &sim.params().ir;
    std::array::from_fn(|i| reading_of_range(p.range_of(ir[i].raw), p.range).unwrap_or(0.0))
}

/// Reads the simulator's sensors into `p`, reusing its image buffer.
pub fn perceive(sim: &mut Sim, p: &mut Perception) -> Result<()> {
    perceive_all(sim, p).map(|_| ())
}

/// Reads the simulator's sensors into `p` (IR, then camera, the order the ROS simulator
/// senses in) and returns all eight IR readings, rear ones included.
fn perceive_all(sim: &mut Sim, p: &mut Perception) -> Result<[IrReading; IR_COUNT]> {
    let ir = sim.read_ir();
    let front = front_of(sim, &ir);
    sim.render(p.image_mut().rgb_mut());
    p.refresh(front)?;
    Ok(ir)
}

/// A perception buffer sized for the simulator's camera.
pub fn perception_for(sim: &Sim) -> Perception {
    let c = &sim.params().camera;
    Perception::new([0.0; IR_SENSORS], Image::black(c.width, c.height))
        .expect("black image is valid")
}

/// What a training run shows to whoever watches it step by step (the MCAP recorder of `cfcs
/// train --record`): each episode's start and end, each perception, each decision. Every
/// method has a default that does nothing; [`Observer::decide`] may ask the learner for an
/// explained decision, which is the same decision (the ROS brain explains every
/// `rules_period`-th one).
pub trait Observer {
    /// Episode `episode` began: the simulator was reset to its world.
    fn started(&mut self, _sim: &Sim, _episode: u64) {}
    /// The world was sensed: all eight IR readings and the camera image (`rgb8`).
    fn sensed(&mut self, _sim: &Sim, _ir: &[IrReading; IR_COUNT], _rgb: &[u8]) {}
    /// Takes the learner's decision on `p`.
    fn decide(&mut self, learner: &mut Learner, p: &Perception) -> Decision {
        learner.decide(p)
    }
    /// The world stepped with `d`'s action (the learner has the step's reward).
    fn stepped(&mut self, _sim: &Sim, _learner: &Learner, _d: &Decision) {}
    /// The episode ended and the learner ended it (profit sharing, the GAs' bookkeeping).
    fn ended(&mut self, _sim: &Sim, _learner: &Learner, _episode: u64) {}
}

/// An observer that watches nothing.
pub struct Unobserved;

impl Observer for Unobserved {}

/// Runs the episode the simulator was reset to: perceive, decide, act, reward, until it ends.
/// `on_decision` sees the bearing to the light at decision time and the decision. The caller
/// ends the episode in the learner (profit sharing).
pub fn run_episode(
    sim: &mut Sim,
    learner: &mut Learner,
    p: &mut Perception,
    on_decision: impl FnMut(f32, &cfcs::Decision),
) -> Result<Outcome> {
    run_episode_observed(sim, learner, p, on_decision, &mut Unobserved)
}

/// [`run_episode`] shown to `observer`.
pub fn run_episode_observed(
    sim: &mut Sim,
    learner: &mut Learner,
    p: &mut Perception,
    mut on_decision: impl FnMut(f32, &cfcs::Decision),
    observer: &mut dyn Observer,
) -> Result<Outcome> {
    loop {
        let ir = perceive_all(sim, p)?;
        observer.sensed(sim, &ir, p.image().rgb());
        let d = observer.decide(learner, p);
        on_decision(sim.bearing_to_light(), &d);
        let r = sim.step(d.action.left, d.action.right);
        learner.reward(r.reward);
        observer.stepped(sim, learner, &d);
        if r.outcome != Outcome::Running {
            return Ok(r.outcome);
        }
    }
}

/// The world of a configuration.
pub fn world_of(cfg: &ExperimentConfig) -> Result<WorldSpec> {
    Ok(WorldSpec::named_or_file(&cfg.world)?)
}

/// Trains one arm with one seed until it is done ([`ExperimentConfig::training_done`]: the
/// criterion has held and the primary measure's episodes are trained, or `max_intervals`
/// passed).
/// `on_interval` is called after each interval (progress reporting).
pub fn train(
    cfg: &ExperimentConfig,
    arm: Arm,
    seed: u64,
    on_interval: &mut dyn FnMut(&IntervalRow),
) -> Result<RunResult> {
    train_observed(cfg, arm, seed, on_interval, &mut Unobserved)
}

/// [`train`] with each training episode shown to `observer` (the frozen evaluation is not).
pub fn train_observed(
    cfg: &ExperimentConfig,
    arm: Arm,
    seed: u64,
    on_interval: &mut dyn FnMut(&IntervalRow),
    observer: &mut dyn Observer,
) -> Result<RunResult> {
    let start = Instant::now();
    let mut sim = Sim::new(world_of(cfg)?, cfg.sim.clone());
    let mut learner = Learner::from_seed(arm.learner_config(cfg), learner_seed(seed))?;
    let initial_rules = learner.rules().clone();
    let mut episode_seeds = Vec::new();
    let mut p = perception_for(&sim);
    let mut episodes = Vec::new();
    let mut intervals: Vec<IntervalRow> = Vec::new();
    let mut recent: VecDeque<Activations> = VecDeque::new();
    let mut criterion = None;
    let mut steps_total = 0u64;
    'intervals: for interval in 1..=cfg.max_intervals {
        let mut acts = Activations::new();
        let first = episodes.len();
        for k in 0..cfg.interval_episodes {
            let episode = (interval as u64 - 1) * cfg.interval_episodes as u64 + k as u64 + 1;
            let world_seed = episode_seed(seed, episode);
            episode_seeds.push(world_seed);
            sim.reset(world_seed);
            observer.started(&sim, episode);
            let (mut biased, mut covered) = (0, 0);
            let on_decision = |bearing, d: &Decision| {
                acts.record(bearing, d);
                biased += d.biased as u32;
                covered += d.covered as u32;
            };
            let outcome =
                run_episode_observed(&mut sim, &mut learner, &mut p, on_decision, observer)?;
            let report = learner.end_episode();
            observer.ended(&sim, &learner, episode);
            let success = outcome == Outcome::Success;
            episodes.push(EpisodeRow {
                episode,
                interval,
                success,
                steps: sim.steps(),
                reward: sim.total_reward(),
                collisions: sim.collisions(),
                distinct_rules: report.distinct_rules,
                biased_decisions: biased,
                covered_decisions: covered,
            });
        }
        let this = &episodes[first..];
        steps_total += this.iter().map(|e| e.steps as u64).sum::<u64>();
        let c = learner.counters();
        let row = IntervalRow::of_episodes(
            interval,
            this,
            cfg.interval_episodes,
            (c.replacements, c.covers, learner.rules().mean_strength()),
        );
        on_interval(&row);
        intervals.push(row);
        recent.push_back(acts);
        if recent.len() > cfg.activation_intervals.max(1) {
            recent.pop_front();
        }
        let succ: Vec<u32> = intervals.iter().map(|i| i.successes).collect();
        criterion = criterion_interval(&succ, &cfg.criterion);
        if cfg.training_done(&succ) {
            break 'intervals;
        }
    }
    let mut activations = Activations::new();
    for a in &recent {
        activations.merge(a);
    }
    let frozen = evaluate(cfg, &learner, seed, cfg.frozen_episodes, false)?;
    Ok(RunResult {
        frozen_successes: frozen.iter().filter(|r| r.success).count() as u32,
        arm,
        seed,
        episodes,
        intervals,
        criterion_interval: criterion,
        activations,
        learner,
        initial_rules,
        episode_seeds,
        steps: steps_total,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// Runs `n` evaluation episodes (new worlds, from the evaluation stream of `seed`) of a copy of
/// a trained learner, with learning on or off, and returns their trajectories. The learner
/// itself is untouched. Fig. 7 shows the first few with learning off.
pub fn evaluate(
    cfg: &ExperimentConfig,
    learner: &Learner,
    seed: u64,
    n: u32,
    learning: bool,
) -> Result<Vec<Run>> {
    let mut params = cfg.sim.clone();
    params.record_trajectory = true;
    let mut sim = Sim::new(world_of(cfg)?, params);
    let mut learner = learner.clone();
    learner.set_learning(learning);
    let mut p = perception_for(&sim);
    let mut runs = Vec::new();
    for e in 0..n {
        sim.reset(mix(seed, EVAL_STREAM, e as u64));
        let outcome = run_episode(&mut sim, &mut learner, &mut p, |_, _| {})?;
        learner.end_episode();
        runs.push(Run {
            poses: sim.trajectory().to_vec(),
            light: sim.light(),
            success: outcome == Outcome::Success,
        });
    }
    Ok(runs)
}
