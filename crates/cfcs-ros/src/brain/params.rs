//! The brain's parameters: their declarations and the typed struct the node reads once at start.

use std::time::Duration;

use cfcs_experiment::arm::Arm;
use cfcs_experiment::config::ExperimentConfig;

use crate::args::Value;
use crate::convert::Wheels;
use crate::params::{use_sim_time, Domain, NodeParams, ParamError, ParamTable, Spec};
use crate::profile::{CmdVelType, Profile, ProfileName, SyncMode};

use super::assembly::Limits;
use super::Durability;

const CMD_VEL_TYPES: &[&str] = &["", "twist", "twist_stamped"];
const SYNCS: &[&str] = &["", "exact", "latest"];

/// Every parameter of the brain.
fn specs() -> Vec<Spec> {
    use Value::*;
    vec![
        use_sim_time("stamp /diagnostics and episode-end /cfcs/rules with the latest /clock instead of the wall clock"),
        Spec::new("seed", Integer(1), "run seed; the learner's random streams derive from it as in `cfcs train --seed`").within(Domain::NonNegative),
        Spec::new("arm", String("ccs".into()), "the learner: ccs (the proposed CCS, SLGA on), fcs (the plain FCS), or an ablation of CCS (ccs-no-extraction, ccs-no-regulation, ccs-no-bias), as `cfcs train --arm`").within(Domain::OneOf(&Arm::NAMES)),
        Spec::new("config_file", String(std::string::String::new()), "experiment TOML (as `cfcs train --config`); its learner section is used, and its sim section gives the wheels and the camera size unless set below. Empty: defaults"),
        Spec::new("learning", Bool(true), "false: act only, learn nothing (needs state_file)").dynamic(),
        Spec::new("state_file", String(std::string::String::new()), "learner state to load at start (from save_state, a checkpoint or `cfcs train`)"),
        Spec::new("resume", Bool(false), "start from checkpoint_path when it exists (after a crash), else as configured"),
        Spec::new("checkpoint_path", String(std::string::String::new()), "file for periodic checkpoints and the default of save_state/load_state (empty: none)"),
        Spec::new("checkpoint_every", Integer(1), "episodes between checkpoints to checkpoint_path (0: none; 1, the default, loses at most the episode in progress to a crash)").within(Domain::NonNegative),
        Spec::new("checkpoint_sync", Bool(true), "flush each checkpoint to the disk (fsync of the file and its directory) before going on, so that it survives a crash of the machine; false: put in place atomically only, which a crash of the node never leaves partial either (what resume needs), and some 1-3 ms a checkpoint faster here"),
        Spec::new("rules_period", Integer(cfcs_wire::record::DEFAULT_RULES_PERIOD as i64), "decisions between /cfcs/rules messages, also sent at each episode end (0: episode ends only)").within(Domain::NonNegative),
        Spec::new("profile", String("sim".into()), "topic profile: sim (our simulator: ir0..ir7, camera/image_raw, Twist cmd_vel, exact sync) or webots (webots_ros2: /<robot_name>/ds0..ds7, /<robot_name>/camera/image_color, TwistStamped /<robot_name>/cmd_vel, latest sync, best-effort sensors)").within(Domain::OneOf(ProfileName::CHOICES)),
        Spec::new("robot_name", String("Khepera".into()), "webots profile: the robot's node name, prefix of its device topics"),
        Spec::new("ir_prefix", String(std::string::String::new()), "IR topic prefix instead of the profile's (e.g. ps for an e-puck's ps0..ps7); empty: the profile's"),
        Spec::new("cmd_vel_type", String(std::string::String::new()), "twist or twist_stamped instead of the profile's; empty: the profile's").within(Domain::OneOf(CMD_VEL_TYPES)),
        Spec::new("sync", String(std::string::String::new()), "exact: ranges and image with the same stamp make a perception (our simulator); latest: each image with the latest fresh ranges (real robots); empty: the profile's").within(Domain::OneOf(SYNCS)),
        Spec::new("sensor_timeout", Double(1.0), "seconds without a perception after which the brain reports stale sensors (and, with sync latest, stops the wheels)").within(Domain::Positive),
        Spec::new("max_frame_id", Integer(256), "longest frame_id accepted on a range or image, in bytes").within(Domain::Positive),
        Spec::new("max_image_bytes", Integer(8 << 20), "largest image data accepted, in bytes").within(Domain::Positive),
        Spec::new("max_stamp_lead", Double(5.0), "sync latest: seconds a sensor stamp may lead the local clock (ROS time) before it is refused; 0: no check").within(Domain::NonNegative),
        Spec::new("camera_width", Integer(0), "image width the rule base expects; other sizes are rescaled (0: sim.camera.width of config_file, 80 by default)").within(Domain::NonNegative),
        Spec::new("camera_height", Integer(0), "image height the rule base expects (0: sim.camera.height of config_file, 60 by default)").within(Domain::NonNegative),
        Spec::new("max_wheel_speed", Double(0.0), "m/s at wheel action 1 (0: sim.robot.max_wheel_speed of config_file, the simulator's; 0.15 by default)").within(Domain::NonNegative),
        Spec::new("wheel_separation", Double(0.0), "m between the wheels (0: sim.robot.wheel_separation of config_file, the simulator's; Khepera I 0.052 by default)").within(Domain::NonNegative),
        Spec::new("diagnostics_period", Double(1.0), "seconds between /diagnostics messages (0: none)").within(Domain::NonNegative),
    ]
}

/// The brain's parameters, typed, as the node started with them.
#[derive(Clone, Debug, PartialEq)]
pub struct BrainParams {
    /// Run seed.
    pub seed: u64,
    /// The learner: CCS, FCS or an ablation.
    pub arm: Arm,
    /// Experiment TOML, empty for the defaults.
    pub config_file: String,
    /// Learning on (may change at run time).
    pub learning: bool,
    /// Learner state loaded at start, empty for none.
    pub state_file: String,
    /// Resume from `checkpoint_path` when it exists.
    pub resume: bool,
    /// Checkpoint file, empty for none.
    pub checkpoint_path: String,
    /// Episodes between checkpoints, 0 for none.
    pub checkpoint_every: u64,
    /// How far a checkpoint is written before the brain goes on.
    pub checkpoint_sync: Durability,
    /// Decisions between `/cfcs/rules` messages, 0 for episode ends only.
    pub rules_period: u64,
    /// The profile's name, as given.
    pub profile_name: String,
    /// The topics, types and sync of the profile with its overrides.
    pub profile: Profile,
    /// Silence after which sensors are stale.
    pub sensor_timeout: Duration,
    /// Bounds on inputs: frame ids, image sizes, stamps ahead of the clock.
    pub limits: Limits,
    /// Image size the rule base expects.
    pub camera_width: usize,
    /// Image size the rule base expects.
    pub camera_height: usize,
    /// Twist <-> wheel kinematics.
    pub wheels: Wheels,
    /// Seconds between `/diagnostics` messages, 0 for none.
    pub diagnostics_period: f64,
}

impl NodeParams for BrainParams {
    fn specs() -> Vec<Spec> {
        specs()
    }

    fn read(t: &ParamTable) -> Result<Self, ParamError> {
        let robot = t.string("robot_name")?;
        let name: ProfileName = t.choice("profile")?.unwrap_or(ProfileName::Sim);
        let mut profile = Profile::new(name, &robot).map_err(|e| ParamError::Domain {
            name: "robot_name".into(),
            value: format!("{robot:?}"),
            domain: format!("is not {}", e.expected),
        })?;
        let prefix = t.string("ir_prefix")?;
        if !prefix.is_empty() {
            profile = profile.with_ir_prefix(&prefix);
        }
        if let Some(c) = t.choice::<CmdVelType>("cmd_vel_type")? {
            profile = profile.with_cmd_vel_type(c);
        }
        if let Some(s) = t.choice::<SyncMode>("sync")? {
            profile = profile.with_sync(s);
        }
        let config = t.string("config_file")?;
        Self {
            seed: t.u64("seed")?,
            arm: {
                let s = t.string("arm")?;
                s.parse()
                    .map_err(|e: std::string::String| ParamError::Domain {
                        name: "arm".into(),
                        value: format!("{s:?}"),
                        domain: e,
                    })?
            },
            config_file: t.string("config_file")?,
            learning: t.bool("learning")?,
            state_file: t.string("state_file")?,
            resume: t.bool("resume")?,
            checkpoint_path: t.string("checkpoint_path")?,
            checkpoint_every: t.u64("checkpoint_every")?,
            checkpoint_sync: if t.bool("checkpoint_sync")? {
                Durability::Disk
            } else {
                Durability::Node
            },
            rules_period: t.u64("rules_period")?,
            profile_name: t.string("profile")?,
            profile,
            sensor_timeout: Duration::from_secs_f64(t.f64("sensor_timeout")?),
            limits: Limits {
                max_frame_id: t.u64("max_frame_id")? as usize,
                max_image_bytes: t.u64("max_image_bytes")? as usize,
                max_stamp_lead: match t.f64("max_stamp_lead")? {
                    x if x > 0.0 => Some(Duration::from_secs_f64(x)),
                    _ => None,
                },
            },
            camera_width: t.u64("camera_width")? as usize,
            camera_height: t.u64("camera_height")? as usize,
            wheels: Wheels {
                max_speed: t.f64("max_wheel_speed")?,
                separation: t.f64("wheel_separation")?,
            },
            diagnostics_period: t.f64("diagnostics_period")?,
        }
        .with_robot_of(&config)
    }
}

impl BrainParams {
    /// The wheels and the camera size left at 0 taken from the experiment configuration's
    /// robot and camera, the ones the simulator runs with: one source for both nodes'
    /// kinematics.
    fn with_robot_of(mut self, config: &str) -> Result<Self, ParamError> {
        let unset = |x: f64| x == 0.0;
        if !(unset(self.wheels.max_speed)
            || unset(self.wheels.separation)
            || self.camera_width == 0
            || self.camera_height == 0)
        {
            return Ok(self);
        }
        let cfg = match config {
            "" => ExperimentConfig::default(),
            f => ExperimentConfig::from_file(std::path::Path::new(f)).map_err(|e| {
                ParamError::Domain {
                    name: "config_file".into(),
                    value: format!("{f:?}"),
                    domain: format!("cannot be read: {e}"),
                }
            })?,
        };
        let of = Wheels::of(&cfg.sim.robot);
        if unset(self.wheels.max_speed) {
            self.wheels.max_speed = of.max_speed;
        }
        if unset(self.wheels.separation) {
            self.wheels.separation = of.separation;
        }
        if self.camera_width == 0 {
            self.camera_width = cfg.sim.camera.width;
        }
        if self.camera_height == 0 {
            self.camera_height = cfg.sim.camera.height;
        }
        Ok(self)
    }
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;

    #[test]
    fn every_declared_parameter_is_read_and_the_defaults_are_our_simulator() {
        let p = BrainParams::defaults();
        assert_eq!(p.profile, Profile::new(ProfileName::Sim, "").unwrap());
        assert_eq!(
            (p.camera_width, p.camera_height, p.rules_period),
            (80, 60, 100)
        );
        crate::params::assert_every_spec_is_read::<BrainParams>();
    }

    /// The wheels and the camera come from the configuration the simulator reads, unless set.
    #[test]
    fn the_robot_comes_from_the_experiment_configuration() {
        let p = BrainParams::defaults();
        assert_eq!(
            p.wheels,
            Wheels::of(&khepera::robot::RobotParams::default())
        );
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("robot.toml");
        std::fs::write(
            &f,
            "[sim.robot]\nmax_wheel_speed = 0.2\n[sim.camera]\nwidth = 40\nheight = 30\n",
        )
        .unwrap();
        let mut o = BTreeMap::new();
        o.insert(
            "config_file".to_string(),
            Value::String(f.display().to_string()),
        );
        let p = BrainParams::read(&ParamTable::new(specs(), &o).unwrap()).unwrap();
        assert_eq!(p.wheels.max_speed, 0.2);
        assert_eq!(p.wheels.separation, 0.052);
        assert_eq!((p.camera_width, p.camera_height), (40, 30));
        o.insert("max_wheel_speed".to_string(), Value::Double(0.1));
        let p = BrainParams::read(&ParamTable::new(specs(), &o).unwrap()).unwrap();
        assert_eq!(p.wheels.max_speed, 0.1);
        o.insert(
            "config_file".to_string(),
            Value::String("/nonexistent.toml".into()),
        );
        assert!(BrainParams::read(&ParamTable::new(specs(), &o).unwrap()).is_err());
    }

    #[test]
    fn profile_overrides_and_bad_choices() {
        let mut o = BTreeMap::new();
        o.insert("profile".to_string(), Value::String("webots".into()));
        o.insert("ir_prefix".to_string(), Value::String("ps".into()));
        o.insert("sync".to_string(), Value::String("exact".into()));
        let p = BrainParams::read(&ParamTable::new(specs(), &o).unwrap()).unwrap();
        assert_eq!(p.profile.ir_topics[0], "/Khepera/ps0");
        assert_eq!(p.profile.sync, SyncMode::Exact);
        o.insert("sync".to_string(), Value::String("sometimes".into()));
        assert!(ParamTable::new(specs(), &o).is_err());
        o.remove("sync");
        o.insert("robot_name".to_string(), Value::String("a/b".into()));
        assert!(BrainParams::read(&ParamTable::new(specs(), &o).unwrap()).is_err());
    }
}
