//! The simulator node's parameters: their declarations and the typed struct the node reads
//! once at start.

use std::time::Duration;

use crate::args::Value;
use crate::params::{use_sim_time, Domain, NodeParams, ParamError, ParamTable, Spec};

use super::{ClockMode, EpisodeMode};

/// Every parameter of the simulator node.
fn specs() -> Vec<Spec> {
    use Value::*;
    vec![
        use_sim_time("accepted for ROS tools; the simulator is the clock, so its stamps are simulated time either way"),
        Spec::new("clock_mode", String("lock_step".into()),
            "lock_step: one world step per command answering the latest perception (deterministic, as fast as DDS allows); real_time: a fixed-rate timer")
            .within(Domain::OneOf(ClockMode::CHOICES)),
        Spec::new("config_file", String(std::string::String::new()),
            "experiment TOML (the file `cfcs train --config` takes); its world and sim sections are used. Empty: defaults"),
        Spec::new("world", String(std::string::String::new()),
            "world name (fig4, obstacles) or TOML file; overrides the config file's"),
        Spec::new("episodes", String("auto".into()),
            "real_time mode: auto, the next episode starts as soon as one ends (a simulator alone runs for any duration); service, only reset_episode starts one. Lock-step episodes always start by service")
            .within(Domain::OneOf(EpisodeMode::CHOICES)),
        Spec::new("real_time_factor", Double(1.0), "real_time mode: simulated seconds per wall second").within(Domain::Positive),
        Spec::new("cmd_timeout", Double(0.5), "real_time mode: seconds after which a silent cmd_vel stops the wheels").within(Domain::Positive).dynamic(),
        Spec::new("resend_period", Double(0.5), "lock_step mode: seconds after which an unanswered perception is sent again").within(Domain::Positive),
        Spec::new("cmd_vel_reliable", Bool(false),
            "read cmd_vel reliable instead of best effort. Best effort (the default) hears reliable and best-effort publishers alike and spares each step the reliable protocol's acknowledgement; in lock_step a lost command is made good by the resend, which the brain answers again on cmd_vel_repeat. Reliable: for a lock-step driver of your own that does not repeat its command, over a lossy link"),
        Spec::new("brain_node", String("cfcs_brain".into()),
            "lock_step mode: the brain node's name (relative names are in this node's namespace); once ros_discovery_info shows a participant hosting it, only that participant's cmd_vel steps the world. Empty: the first writer to command, whoever it is"),
        Spec::new("frame_prefix", String(std::string::String::new()), "prefix of frame ids, e.g. robot1/"),
        Spec::new("seed", Integer(0), "real_time mode: run seed of the episode started at launch (episode 0)").within(Domain::NonNegative),
        Spec::new("diagnostics_period", Double(1.0), "seconds between /diagnostics messages (0: none)").within(Domain::NonNegative),
        Spec::new("clock_rate", Double(100.0),
            "most /clock messages per wall-clock second (0: one every step, as a recording needs); the clock at each episode's end is always sent. In lock_step, where steps run at thousands a second, it spares every node's ros2-client spinner (this node's own included) a wake-up per step")
            .within(Domain::NonNegative),
    ]
}

/// The simulator node's parameters, typed, as the node started with them.
#[derive(Clone, Debug, PartialEq)]
pub struct SimNodeParams {
    /// How simulated time advances.
    pub clock_mode: ClockMode,
    /// Experiment TOML, empty for the defaults.
    pub config_file: String,
    /// World overriding the config file's, empty for none.
    pub world: String,
    /// Real time: who starts episodes.
    pub episodes: EpisodeMode,
    /// Real time: simulated seconds per wall second.
    pub real_time_factor: f64,
    /// Real time: silence after which the wheels stop (may change at run time).
    pub cmd_timeout: Duration,
    /// Lock-step: silence after which a perception is sent again.
    pub resend_period: Duration,
    /// `cmd_vel` read reliable instead of best effort.
    pub cmd_vel_reliable: bool,
    /// Lock-step: the brain node's name, empty for none (the node qualifies it with
    /// [`crate::args::RosArgs::qualify`] before [`super::SimNode::new`]).
    pub brain_node: String,
    /// Prefix of frame ids.
    pub frame_prefix: String,
    /// Real time: run seed of the episode started at launch.
    pub seed: u64,
    /// Seconds between `/diagnostics` messages, 0 for none.
    pub diagnostics_period: f64,
    /// Most `/clock` messages per wall-clock second, 0 for every step.
    pub clock_rate: f64,
}

impl NodeParams for SimNodeParams {
    fn specs() -> Vec<Spec> {
        specs()
    }

    fn read(t: &ParamTable) -> Result<Self, ParamError> {
        Ok(Self {
            clock_mode: req(t, "clock_mode")?,
            config_file: t.string("config_file")?,
            world: t.string("world")?,
            episodes: req(t, "episodes")?,
            real_time_factor: t.f64("real_time_factor")?,
            cmd_timeout: Duration::from_secs_f64(t.f64("cmd_timeout")?),
            resend_period: Duration::from_secs_f64(t.f64("resend_period")?),
            cmd_vel_reliable: t.bool("cmd_vel_reliable")?,
            brain_node: t.string("brain_node")?,
            frame_prefix: t.string("frame_prefix")?,
            seed: t.u64("seed")?,
            diagnostics_period: t.f64("diagnostics_period")?,
            clock_rate: t.f64("clock_rate")?,
        })
    }
}

/// A choice parameter that has no empty default.
fn req<T: std::str::FromStr<Err = crate::choice::ParseError>>(
    t: &ParamTable,
    name: &str,
) -> Result<T, ParamError> {
    t.choice(name)?.ok_or_else(|| ParamError::Domain {
        name: name.into(),
        value: "\"\"".into(),
        domain: "is empty".into(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_declared_parameter_is_read() {
        assert_eq!(SimNodeParams::defaults().clock_mode, ClockMode::LockStep);
        crate::params::assert_every_spec_is_read::<SimNodeParams>();
    }
}
