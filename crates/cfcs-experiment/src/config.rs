//! The experiment configuration: the learner's and the simulator's parameters, the world, and
//! the paper's measurement protocol (intervals of 100 episodes, the terminal criterion).

use std::path::Path;

use crate::ExperimentError;
use cfcs::CfcsConfig;
use khepera::SimParams;
use serde::{Deserialize, Serialize};

/// The paper's terminal criterion: `run` successive intervals with more than `successes`
/// successful episodes each.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CriterionConfig {
    /// Successes an interval must exceed (paper: 60).
    pub successes: u32,
    /// Successive intervals needed (paper: 5).
    pub run: usize,
}

impl Default for CriterionConfig {
    fn default() -> Self {
        Self {
            successes: 60,
            run: 5,
        }
    }
}

/// The shipped configurations by name, each the file of `configs/` compiled in (one source):
/// the default, the obstacle world (the paper's future work) and the paper's literal reading.
pub const PRESETS: [(&str, &str); 3] = [
    ("default", ""),
    ("obstacles", include_str!("../../../configs/obstacles.toml")),
    (
        "paper-literal",
        include_str!("../../../configs/paper-literal.toml"),
    ),
];

/// The study's primary measure and the design of its test (`docs/STUDY.md` registers them):
/// the area under a run's learning curve, the number of successes in its first `episodes`
/// training episodes. Unlike the criterion interval, which cannot fall below `criterion.run`,
/// it has no floor a fast learner sits on: its best possible value, every episode a success,
/// is one no run reaches.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PrimaryConfig {
    /// K: the training episodes the measure counts. Every run trains at least this many
    /// (or up to `max_intervals`, whichever is fewer), even when the criterion holds earlier.
    pub episodes: u32,
    /// The smallest paired difference in the measure (CCS minus FCS, successes of the first
    /// `episodes`) that the study is to detect: the effect its power analysis is computed for.
    pub effect: f64,
    /// Two-sided significance level of the paired test.
    pub alpha: f64,
    /// The power the study is sized for.
    pub power: f64,
}

impl Default for PrimaryConfig {
    fn default() -> Self {
        Self {
            episodes: 1000,
            effect: 100.0,
            alpha: 0.05,
            power: 0.8,
        }
    }
}

/// Everything one training run depends on besides its seed and arm.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExperimentConfig {
    /// World: `fig4`, `obstacles` or a path to a TOML world file.
    pub world: String,
    /// Episodes per interval (paper: 100).
    pub interval_episodes: u32,
    /// A run stops when the criterion holds or after this many intervals.
    pub max_intervals: u32,
    /// The terminal criterion.
    pub criterion: CriterionConfig,
    /// The study's primary measure; its `episodes` also sets how long every run trains at
    /// least.
    pub primary: PrimaryConfig,
    /// Intervals at the end of a run whose decisions feed Figs. 8 and 9.
    pub activation_intervals: usize,
    /// Evaluation episodes (learning off) drawn in Fig. 7: the first of the frozen evaluation.
    pub trajectory_episodes: u32,
    /// Frozen evaluation after each run: this many new episodes with learning off, the same
    /// worlds for both arms of a seed (its evaluation stream). 0 skips it.
    pub frozen_episodes: u32,
    /// The learner.
    pub learner: CfcsConfig,
    /// The simulator.
    pub sim: SimParams,
}

impl Default for ExperimentConfig {
    fn default() -> Self {
        Self {
            world: "fig4".into(),
            interval_episodes: 100,
            max_intervals: 20,
            criterion: CriterionConfig::default(),
            primary: PrimaryConfig::default(),
            activation_intervals: 5,
            trajectory_episodes: 5,
            frozen_episodes: 100,
            learner: CfcsConfig::default(),
            sim: SimParams {
                record_trajectory: false,
                ..SimParams::default()
            },
        }
    }
}

impl ExperimentConfig {
    /// The training episodes the primary measure counts: `primary.episodes`, or every episode
    /// the cap allows when it allows fewer.
    pub fn curve_episodes(&self) -> u64 {
        (self.primary.episodes as u64)
            .min(self.max_intervals as u64 * self.interval_episodes as u64)
    }

    /// Whether a run whose intervals had `successes` is done: at the cap, or once the criterion
    /// has held and the run has trained the primary measure's episodes. The in-process loop
    /// and the ROS 2 orchestrator (through `cfcs run-files`) both stop by it.
    pub fn training_done(&self, successes: &[u32]) -> bool {
        let intervals = successes.len() as u64;
        intervals >= self.max_intervals as u64
            || (crate::criterion::criterion_interval(successes, &self.criterion).is_some()
                && intervals * self.interval_episodes as u64 >= self.curve_episodes())
    }

    /// Reads a TOML configuration; fields left out take their defaults.
    pub fn from_file(path: &Path) -> Result<Self, ExperimentError> {
        let s = std::fs::read_to_string(path).map_err(|source| ExperimentError::Read {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml(&s, &path.display().to_string())
    }

    /// Parses a TOML configuration read from `origin` (for messages); fields left out take
    /// their defaults.
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, ExperimentError> {
        let c: Self = toml::from_str(text).map_err(|e| ExperimentError::Parse {
            path: origin.to_string(),
            source: Box::new(e),
        })?;
        c.validate()?;
        Ok(c)
    }

    /// A shipped configuration by name ([`PRESETS`]).
    pub fn preset(name: &str) -> Result<Self, ExperimentError> {
        let (_, text) = PRESETS.iter().find(|(n, _)| *n == name).ok_or_else(|| {
            let names: Vec<&str> = PRESETS.iter().map(|(n, _)| *n).collect();
            ExperimentError::Invalid(format!(
                "no preset {name:?} (presets: {})",
                names.join(", ")
            ))
        })?;
        Self::from_toml(text, &format!("preset {name}"))
    }

    /// Checks the domains of every part.
    pub fn validate(&self) -> Result<(), ExperimentError> {
        self.learner.validate()?;
        let ensure = |ok: bool, what: &str| {
            if ok {
                Ok(())
            } else {
                Err(ExperimentError::Invalid(what.to_string()))
            }
        };
        ensure(
            self.interval_episodes > 0,
            "interval_episodes must be positive",
        )?;
        ensure(self.max_intervals > 0, "max_intervals must be positive")?;
        ensure(self.criterion.run > 0, "criterion.run must be positive")?;
        let p = &self.primary;
        ensure(p.episodes > 0, "primary.episodes must be positive")?;
        ensure(
            p.effect.is_finite() && p.effect > 0.0,
            "primary.effect must be positive",
        )?;
        ensure(
            p.alpha > 0.0 && p.alpha < 1.0,
            "primary.alpha must lie in (0, 1)",
        )?;
        ensure(
            p.power > 0.0 && p.power < 1.0,
            "primary.power must lie in (0, 1)",
        )?;
        ensure(
            self.sim.dt > 0.0 && self.sim.dt.is_finite(),
            "sim.dt must be positive",
        )?;
        self.sim
            .camera
            .check()
            .map_err(|e| ExperimentError::Invalid(format!("sim.camera: {e}")))?;
        khepera::WorldSpec::named_or_file(&self.world)?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every shipped preset parses and validates; `default` is the defaults, and the other
    /// two are the files of `configs/`.
    #[test]
    fn presets_are_the_shipped_files() {
        assert_eq!(
            ExperimentConfig::preset("default").unwrap(),
            ExperimentConfig::default()
        );
        for (name, _) in PRESETS {
            let c = ExperimentConfig::preset(name).unwrap();
            let path = format!("{}/../../configs/{name}.toml", env!("CARGO_MANIFEST_DIR"));
            if name != "default" {
                assert_eq!(c, ExperimentConfig::from_file(Path::new(&path)).unwrap());
            }
        }
        assert_eq!(
            ExperimentConfig::preset("obstacles").unwrap().world,
            "obstacles"
        );
        let e = ExperimentConfig::preset("nonesuch")
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("obstacles") && e.contains("paper-literal"),
            "{e}"
        );
    }

    /// A run trains on past the criterion until the primary measure's episodes are counted,
    /// and never past the cap.
    #[test]
    fn training_is_done_after_the_criterion_and_the_counted_episodes() {
        let mut c = ExperimentConfig {
            criterion: CriterionConfig {
                successes: 80,
                run: 2,
            },
            max_intervals: 6,
            ..ExperimentConfig::default()
        };
        c.primary.episodes = 400;
        assert_eq!(c.curve_episodes(), 400);
        // The criterion holds at interval 2, but 400 episodes are not trained yet.
        assert!(!c.training_done(&[90, 90]));
        assert!(!c.training_done(&[90, 90, 10]));
        assert!(c.training_done(&[90, 90, 10, 10]));
        // Trained enough, but no criterion yet: go on to the cap.
        assert!(!c.training_done(&[10, 10, 10, 10, 90]));
        assert!(c.training_done(&[10, 10, 10, 10, 90, 90]));
        assert!(c.training_done(&[0; 6]));
        // A cap below the counted episodes counts every episode the cap allows.
        c.max_intervals = 3;
        assert_eq!(c.curve_episodes(), 300);
        assert!(c.training_done(&[90, 90, 0]));
        c.primary.episodes = 0;
        assert!(c.validate().is_err());
    }

    /// A camera the renderer would refuse is a configuration error, not a panic.
    #[test]
    fn bad_cameras_are_refused() {
        assert!(ExperimentConfig::default().validate().is_ok());
        for (w, h, fov) in [
            (0, 60, 60.0),
            (80, 0, 60.0),
            (80, 1 << 22, 60.0),
            (80, 60, 180.0),
        ] {
            let mut c = ExperimentConfig::default();
            (
                c.sim.camera.width,
                c.sim.camera.height,
                c.sim.camera.hfov_deg,
            ) = (w, h, fov);
            assert!(
                matches!(c.validate(), Err(ExperimentError::Invalid(_))),
                "{w}x{h}, {fov} degrees"
            );
        }
    }
}
