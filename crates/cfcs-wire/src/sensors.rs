//! The simulator's messages of a world state: what `khepera_sim` publishes for a step (the
//! eight ranges, the image, odometry, the clock) and for an episode (its status). Free
//! functions of the simulator and the node's frames and clock, so that the in-process
//! recorder ([`crate::record`]) writes the very messages the node publishes.

use khepera::{IrReading, Outcome, Sim, SimParams, IR_COUNT};

use crate::convert::{image_msg, range_msg, Wheels};
use crate::msg::{
    Clock, EpisodeStatus, Header, Image, Odometry, Point, Pose, PoseWithCovariance, Quaternion,
    Range, Time, Twist, TwistWithCovariance, Vector3,
};

/// Everything published for one step.
#[derive(Clone, Debug, PartialEq)]
pub struct Sensors {
    /// The eight IR ranges, `ir0`..`ir7`.
    pub ranges: Vec<Range>,
    /// The camera image.
    pub image: Image,
    /// Ground-truth pose.
    pub odom: Odometry,
    /// Simulated time.
    pub clock: Clock,
}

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

/// The frame ids of the simulator's messages under a frame prefix (`robot1/`: `robot1/ir0`,
/// ..., `robot1/camera`, `robot1/odom`, `robot1/base_link`), formatted once rather than per
/// message.
#[derive(Clone, Debug)]
pub struct Frames {
    ir: [String; IR_COUNT],
    camera: String,
    odom: String,
    base_link: String,
}

impl Frames {
    /// The frames under `prefix` (empty: none).
    pub fn new(prefix: &str) -> Self {
        Self {
            ir: std::array::from_fn(|i| format!("{prefix}ir{i}")),
            camera: format!("{prefix}camera"),
            odom: format!("{prefix}odom"),
            base_link: format!("{prefix}base_link"),
        }
    }
}

/// A header in frame `frame`.
fn header(frame: &str, stamp: Time) -> Header {
    Header {
        stamp,
        frame_id: frame.to_owned(),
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
    frames: &Frames,
    stamp: Time,
) -> Sensors {
    let p = sim.params();
    let ranges = (0..IR_COUNT)
        .map(|i| range_msg(&p.ir, ir[i].raw, header(&frames.ir[i], stamp)))
        .collect();
    let (w, h) = (p.camera.width, p.camera.height);
    Sensors {
        ranges,
        image: image_msg(w, h, rgb, header(&frames.camera, stamp)),
        odom: odometry(sim, command, wheels, frames, stamp),
        clock: Clock { clock: stamp },
    }
}

/// Ground-truth odometry: the pose, and the twist of the wheel `command` in force.
pub fn odometry(
    sim: &Sim,
    command: (f32, f32),
    wheels: &Wheels,
    frames: &Frames,
    stamp: Time,
) -> Odometry {
    let pose = sim.pose();
    let twist = wheels.to_twist(command.0, command.1);
    Odometry {
        header: header(&frames.odom, stamp),
        child_frame_id: frames.base_link.clone(),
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
    frames: &Frames,
    stamp: Time,
) -> EpisodeStatus {
    EpisodeStatus {
        header: header(&frames.odom, stamp),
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
