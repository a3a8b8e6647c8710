//! The simulator's messages of a world state: what `khepera_sim` publishes for a step (the
//! eight ranges, the image, odometry, the clock) and for an episode (its status). Free
//! functions of the simulator and the node's frame prefix and clock, so that the in-process
//! recorder (`crate::record`) writes the very messages the node publishes.

use khepera::{IrReading, Outcome, Sim, SimParams, IR_COUNT};

use crate::convert::{image_msg, range_msg, Wheels};
use crate::msg::{
    Clock, EpisodeStatus, Header, Odometry, Point, Pose, PoseWithCovariance, Quaternion, Time,
    Twist, TwistWithCovariance, Vector3,
};

use super::Sensors;

/// Nanoseconds of simulated time per step: whole microseconds (dt = 0.1 as f32 is 100 ms on
/// the clock, not 100000001 ns).
pub fn step_nanos(p: &SimParams) -> u64 {
    (p.dt as f64 * 1e6).round() as u64 * 1000
}

/// The simulated time of launch, and of the first perception: one step, never zero, because
/// a zero stamp means "unstamped" to the brain (a driver that does not stamp).
pub fn launch_nanos(p: &SimParams) -> u64 {
    step_nanos(p)
}

/// A header in frame `prefix` + `frame`.
pub fn header(prefix: &str, frame: &str, stamp: Time) -> Header {
    Header {
        stamp,
        frame_id: format!("{prefix}{frame}"),
    }
}

/// One step's messages: the readings `ir` (all eight, as sensed), the camera's `rgb` image,
/// the pose with the wheel `command` in force, and the clock, all stamped `stamp`.
pub fn sensors(
    sim: &Sim,
    ir: &[IrReading; IR_COUNT],
    rgb: &[u8],
    command: (f32, f32),
    wheels: &Wheels,
    prefix: &str,
    stamp: Time,
) -> Sensors {
    let p = sim.params();
    let ranges = (0..IR_COUNT)
        .map(|i| range_msg(&p.ir, ir[i].raw, header(prefix, &format!("ir{i}"), stamp)))
        .collect();
    let (w, h) = (p.camera.width, p.camera.height);
    Sensors {
        ranges,
        image: image_msg(w, h, rgb, header(prefix, "camera", stamp)),
        odom: odometry(sim, command, wheels, prefix, stamp),
        clock: Clock { clock: stamp },
    }
}

/// Ground-truth odometry: the pose, and the twist of the wheel `command` in force.
pub fn odometry(
    sim: &Sim,
    command: (f32, f32),
    wheels: &Wheels,
    prefix: &str,
    stamp: Time,
) -> Odometry {
    let pose = sim.pose();
    let twist = wheels.to_twist(command.0, command.1);
    Odometry {
        header: header(prefix, "odom", stamp),
        child_frame_id: format!("{prefix}base_link"),
        pose: PoseWithCovariance {
            pose: Pose {
                position: Point {
                    x: pose.x as f64,
                    y: pose.y as f64,
                    z: 0.0,
                },
                orientation: Quaternion::yaw(pose.theta as f64),
            },
            covariance: Default::default(),
        },
        twist: TwistWithCovariance {
            twist: Twist {
                linear: Vector3 {
                    x: twist.linear.x,
                    ..Default::default()
                },
                angular: Vector3 {
                    z: twist.angular.z,
                    ..Default::default()
                },
            },
            covariance: Default::default(),
        },
    }
}

/// The status of episode `episode` (world seed `seed`), in odometry's frame.
pub fn episode_status(
    sim: &Sim,
    episode: u64,
    seed: u64,
    prefix: &str,
    stamp: Time,
) -> EpisodeStatus {
    EpisodeStatus {
        header: header(prefix, "odom", stamp),
        episode,
        seed,
        outcome: match sim.outcome() {
            Outcome::Running => EpisodeStatus::RUNNING,
            Outcome::Success => EpisodeStatus::SUCCESS,
            Outcome::Timeout => EpisodeStatus::TIMEOUT,
        },
        steps: sim.steps(),
        collisions: sim.collisions(),
        reward: sim.total_reward(),
        distance_to_light: sim.distance_to_light(),
    }
}
