//! Topic profiles of the brain: which topics carry the IR ranges, the camera and the wheel
//! command, of which type, and how a perception is assembled. Remapping applies on top.

use crate::brain::Sync;

/// A named set of topic conventions.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Profile {
    /// The eight IR Range topics, sensor 0 first (0..6 are the paper's front sensors).
    pub ir_topics: Vec<String>,
    /// The camera Image topic.
    pub camera: String,
    /// The wheel command topic.
    pub cmd_vel: String,
    /// `geometry_msgs/TwistStamped` (true) or `Twist`.
    pub stamped: bool,
    /// Perception assembly.
    pub sync: Sync,
}

impl Profile {
    /// The profile `name` (`sim` or `webots`) for a robot named `robot` (webots only), with
    /// the overrides that are not empty: IR topic prefix, command type (`twist`,
    /// `twist_stamped`) and sync (`exact`, `latest`).
    pub fn new(
        name: &str,
        robot: &str,
        ir_prefix: &str,
        cmd_type: &str,
        sync: &str,
    ) -> Result<Self, String> {
        let mut p = match name {
            // Our simulator: relative names, stamped together, lock-step.
            "sim" => Profile {
                ir_topics: (0..8).map(|i| format!("ir{i}")).collect(),
                camera: "camera/image_raw".into(),
                cmd_vel: "cmd_vel".into(),
                stamped: false,
                sync: Sync::Exact,
            },
            // webots_ros2: device topics under the robot's name, TwistStamped (Jazzy).
            "webots" => {
                if robot.is_empty() || robot.contains('/') {
                    return Err(format!("robot_name {robot:?} must be a plain name"));
                }
                Profile {
                    ir_topics: (0..8).map(|i| format!("/{robot}/ds{i}")).collect(),
                    camera: format!("/{robot}/camera/image_color"),
                    cmd_vel: format!("/{robot}/cmd_vel"),
                    stamped: true,
                    sync: Sync::Latest,
                }
            }
            _ => return Err(format!("profile {name:?} is not sim or webots")),
        };
        if !ir_prefix.is_empty() {
            for (i, t) in p.ir_topics.iter_mut().enumerate() {
                let base = t.rsplit_once('/').map_or("", |(b, _)| b).to_string();
                *t = if base.is_empty() && !t.starts_with('/') {
                    format!("{ir_prefix}{i}")
                } else {
                    format!("{base}/{ir_prefix}{i}")
                };
            }
        }
        match cmd_type {
            "" => {}
            "twist" => p.stamped = false,
            "twist_stamped" => p.stamped = true,
            _ => {
                return Err(format!(
                    "cmd_vel_type {cmd_type:?} is not twist or twist_stamped"
                ))
            }
        }
        if !sync.is_empty() {
            p.sync = Sync::parse(sync)?;
        }
        Ok(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sim_profile_is_our_simulator() {
        let p = Profile::new("sim", "", "", "", "").unwrap();
        assert_eq!(p.ir_topics[0], "ir0");
        assert_eq!(
            (p.camera.as_str(), p.stamped, p.sync),
            ("camera/image_raw", false, Sync::Exact)
        );
    }

    #[test]
    fn webots_profile_and_overrides() {
        let p = Profile::new("webots", "Khepera", "", "", "").unwrap();
        assert_eq!(p.ir_topics[7], "/Khepera/ds7");
        assert_eq!(p.camera, "/Khepera/camera/image_color");
        assert_eq!(
            (p.cmd_vel.as_str(), p.stamped, p.sync),
            ("/Khepera/cmd_vel", true, Sync::Latest)
        );
        let e = Profile::new("webots", "e_puck", "ps", "twist", "exact").unwrap();
        assert_eq!(e.ir_topics[2], "/e_puck/ps2");
        assert!(!e.stamped);
        assert_eq!(e.sync, Sync::Exact);
        assert_eq!(
            Profile::new("sim", "", "ds", "", "").unwrap().ir_topics[1],
            "ds1"
        );
        assert!(Profile::new("gazebo", "", "", "", "").is_err());
        assert!(Profile::new("webots", "", "", "", "").is_err());
        assert!(Profile::new("sim", "", "", "twisty", "").is_err());
    }
}
