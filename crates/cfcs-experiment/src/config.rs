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
    /// Reads a TOML configuration; fields left out take their defaults.
    pub fn from_file(path: &Path) -> Result<Self, ExperimentError> {
        let shown = || path.display().to_string();
        let s = std::fs::read_to_string(path).map_err(|source| ExperimentError::Read {
            path: shown(),
            source,
        })?;
        let c: Self = toml::from_str(&s).map_err(|e| ExperimentError::Parse {
            path: shown(),
            source: Box::new(e),
        })?;
        c.validate()?;
        Ok(c)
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
