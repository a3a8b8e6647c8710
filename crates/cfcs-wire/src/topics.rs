//! The nodes' topic and service names, one table per node. Relative names (a namespace and
//! remapping apply to them) except `/clock` and `/diagnostics`, which ROS 2 keeps global.

/// `khepera_sim`: what it publishes, reads and serves.
pub mod sim {
    /// The eight IR ranges, sensor 0 first (`sensor_msgs/Range`).
    pub const IR: [&str; 8] = ["ir0", "ir1", "ir2", "ir3", "ir4", "ir5", "ir6", "ir7"];
    /// The camera (`sensor_msgs/Image`, rgb8).
    pub const CAMERA: &str = "camera/image_raw";
    /// Ground-truth odometry (`nav_msgs/Odometry`).
    pub const ODOM: &str = "odom";
    /// Simulated time (`rosgraph_msgs/Clock`).
    pub const CLOCK: &str = "/clock";
    /// Each episode's start and end (`cfcs_msgs/EpisodeStatus`).
    pub const EPISODE_STATUS: &str = "episode_status";
    /// The node's diagnostics (`diagnostic_msgs/DiagnosticArray`).
    pub const DIAGNOSTICS: &str = "/diagnostics";
    /// The wheel command it reads (`geometry_msgs/Twist`).
    pub const CMD_VEL: &str = "cmd_vel";
    /// Lock-step: the command repeated for a perception sent again (`geometry_msgs/Twist`).
    pub const CMD_VEL_REPEAT: &str = "cmd_vel_repeat";
    /// The service that starts an episode (`cfcs_msgs/ResetEpisode`).
    pub const RESET_EPISODE: &str = "reset_episode";
}

/// `cfcs_brain`: its own names. Its sensor and command topics are its profile's; the `sim`
/// profile's are the simulator's ([`sim`]).
pub mod brain {
    /// The rule base (`cfcs_msgs/RuleBase`).
    pub const RULES: &str = "cfcs/rules";
    /// Per-step rewards it may receive (`std_msgs/Float64`).
    pub const REWARD: &str = "cfcs/reward";
    /// The node's diagnostics (`diagnostic_msgs/DiagnosticArray`).
    pub const DIAGNOSTICS: &str = "/diagnostics";
    /// The service that ends an episode with its reward (`cfcs_msgs/EndEpisode`).
    pub const END_EPISODE: &str = "cfcs/end_episode";
    /// The service that saves the learner's state (`cfcs_msgs/StateFile`).
    pub const SAVE_STATE: &str = "cfcs/save_state";
    /// The service that loads a learner state (`cfcs_msgs/StateFile`).
    pub const LOAD_STATE: &str = "cfcs/load_state";
}

/// `name` in the root namespace, as a node started without a namespace resolves it.
pub fn at_root(name: &str) -> String {
    match name.strip_prefix('/') {
        Some(_) => name.to_string(),
        None => format!("/{name}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_at_the_root() {
        assert_eq!(at_root(sim::IR[3]), "/ir3");
        assert_eq!(at_root(sim::CLOCK), "/clock");
        assert_eq!(at_root(brain::RULES), "/cfcs/rules");
    }
}
