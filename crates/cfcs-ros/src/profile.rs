//! Topic profiles of the brain: which topics carry the IR ranges, the camera and the wheel
//! command, of which type, and how a perception is assembled. Remapping applies on top.

use cfcs_wire::topics;

use crate::choice::{choices, ParseError};

choices! {
    /// How ranges and images are paired into a perception.
    pub enum SyncMode {
        /// All six front ranges and the image carry the same stamp (our simulator, lock-step).
        Exact = "exact",
        /// Each image is paired with the latest ranges no older than the staleness limit
        /// (real robots, whose sensors are not stamped together).
        Latest = "latest",
    }
    expected "exact or latest"
}

choices! {
    /// The named profiles.
    pub enum ProfileName {
        /// Our simulator: `ir0`..`ir7`, `camera/image_raw`, `Twist` on `cmd_vel`, exact sync.
        Sim = "sim",
        /// webots_ros2: device topics under the robot's name, `TwistStamped`, latest sync.
        Webots = "webots",
    }
    expected "sim or webots"
}

choices! {
    /// The type of the wheel command.
    pub enum CmdVelType {
        /// `geometry_msgs/Twist`.
        Twist = "twist",
        /// `geometry_msgs/TwistStamped` (ROS 2 Jazzy's diff_drive_controller, webots_ros2).
        TwistStamped = "twist_stamped",
    }
    expected "twist or twist_stamped"
}

/// A set of topic conventions.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Profile {
    /// The eight IR Range topics, sensor 0 first (0..6 are the paper's front sensors).
    pub ir_topics: Vec<String>,
    /// The camera Image topic.
    pub camera: String,
    /// The wheel command topic.
    pub cmd_vel: String,
    /// The wheel command's type.
    pub cmd_vel_type: CmdVelType,
    /// Where a command is repeated for a perception sent again (our simulator's lock-step,
    /// `geometry_msgs/Twist`); `None`: nowhere.
    pub cmd_vel_repeat: Option<String>,
    /// Perception assembly.
    pub sync: SyncMode,
}

impl Profile {
    /// The profile `name`; `robot` is the robot's node name (the webots profile's prefix).
    pub fn new(name: ProfileName, robot: &str) -> Result<Self, ParseError> {
        Ok(match name {
            // Our simulator: relative names, stamped together, lock-step.
            ProfileName::Sim => Profile {
                ir_topics: topics::sim::IR.map(String::from).to_vec(),
                camera: topics::sim::CAMERA.into(),
                cmd_vel: topics::sim::CMD_VEL.into(),
                cmd_vel_type: CmdVelType::Twist,
                cmd_vel_repeat: Some(topics::sim::CMD_VEL_REPEAT.into()),
                sync: SyncMode::Exact,
            },
            // webots_ros2: device topics under the robot's name, TwistStamped (Jazzy).
            ProfileName::Webots => {
                if robot.is_empty() || robot.contains('/') {
                    return Err(ParseError {
                        value: robot.into(),
                        expected: "a plain robot name (robot_name)",
                    });
                }
                Profile {
                    ir_topics: (0..8).map(|i| format!("/{robot}/ds{i}")).collect(),
                    camera: format!("/{robot}/camera/image_color"),
                    cmd_vel: format!("/{robot}/cmd_vel"),
                    cmd_vel_type: CmdVelType::TwistStamped,
                    cmd_vel_repeat: None,
                    sync: SyncMode::Latest,
                }
            }
        })
    }

    /// The IR topics named `{prefix}0`..`{prefix}7` under the profile's namespace (e.g. `ps` for
    /// an e-puck's `ps0`..`ps7`).
    pub fn with_ir_prefix(mut self, prefix: &str) -> Self {
        for (i, t) in self.ir_topics.iter_mut().enumerate() {
            let base = t.rsplit_once('/').map_or("", |(b, _)| b).to_string();
            *t = if base.is_empty() && !t.starts_with('/') {
                format!("{prefix}{i}")
            } else {
                format!("{base}/{prefix}{i}")
            };
        }
        self
    }

    /// Another wheel command type.
    pub fn with_cmd_vel_type(mut self, t: CmdVelType) -> Self {
        self.cmd_vel_type = t;
        self
    }

    /// Another perception assembly.
    pub fn with_sync(mut self, sync: SyncMode) -> Self {
        self.sync = sync;
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sim_profile_is_our_simulator() {
        let p = Profile::new(ProfileName::Sim, "").unwrap();
        assert_eq!(p.ir_topics[0], "ir0");
        assert_eq!(
            (p.camera.as_str(), p.cmd_vel_type, p.sync),
            ("camera/image_raw", CmdVelType::Twist, SyncMode::Exact)
        );
    }

    #[test]
    fn webots_profile_and_overrides() {
        let p = Profile::new(ProfileName::Webots, "Khepera").unwrap();
        assert_eq!(p.ir_topics[7], "/Khepera/ds7");
        assert_eq!(p.camera, "/Khepera/camera/image_color");
        assert_eq!(
            (p.cmd_vel.as_str(), p.cmd_vel_type, p.sync),
            (
                "/Khepera/cmd_vel",
                CmdVelType::TwistStamped,
                SyncMode::Latest
            )
        );
        let e = Profile::new(ProfileName::Webots, "e_puck")
            .unwrap()
            .with_ir_prefix("ps")
            .with_cmd_vel_type(CmdVelType::Twist)
            .with_sync(SyncMode::Exact);
        assert_eq!(e.ir_topics[2], "/e_puck/ps2");
        assert_eq!(e.cmd_vel_type, CmdVelType::Twist);
        assert_eq!(e.sync, SyncMode::Exact);
        let sim = Profile::new(ProfileName::Sim, "")
            .unwrap()
            .with_ir_prefix("ds");
        assert_eq!(sim.ir_topics[1], "ds1");
        assert!("gazebo".parse::<ProfileName>().is_err());
        assert!(Profile::new(ProfileName::Webots, "").is_err());
        assert!("twisty".parse::<CmdVelType>().is_err());
    }
}
