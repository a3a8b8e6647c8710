//! Episodes of the light-seeking task: reset with a seed, step with wheel commands, read the
//! sensors, and the reward the learner receives.

use nalgebra::{Point2, Vector2};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::camera::{Camera, CameraParams};
use crate::ir::{self, IrParams, IrReading, IR_COUNT};
use crate::robot::{integrate_turned, wrap_angle, Pose, RobotParams, Turn};
use crate::scene::Scene;
use crate::world::WorldSpec;

/// Episode rules and rewards.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EpisodeParams {
    /// Steps before the episode ends as a timeout.
    pub max_steps: u32,
    /// The episode succeeds when the robot's centre comes this close to the light (m).
    pub success_radius: f32,
    /// Reward at the step that reaches the light.
    pub success_reward: f64,
    /// Reward at the step that times out.
    pub timeout_reward: f64,
    /// Reward at every step in which the robot touches a wall or obstacle.
    pub collision_reward: f64,
    /// Shaping: reward per metre of approach to the light in a step (negative when moving
    /// away). 0 by default: the paper's task rewards success only.
    pub approach_reward: f64,
}

impl Default for EpisodeParams {
    fn default() -> Self {
        Self {
            max_steps: 150,
            success_radius: 0.08,
            success_reward: 100.0,
            timeout_reward: -50.0,
            collision_reward: 0.0,
            approach_reward: 0.0,
        }
    }
}

/// Everything that parameterises the simulator besides the world file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SimParams {
    /// Control period (s): one decision and one motion step.
    pub dt: f32,
    /// Robot geometry and speed.
    pub robot: RobotParams,
    /// IR sensor model.
    pub ir: IrParams,
    /// Camera.
    pub camera: CameraParams,
    /// Episode rules and rewards.
    pub episode: EpisodeParams,
    /// Record the trajectory of each episode (for plots).
    pub record_trajectory: bool,
}

impl Default for SimParams {
    fn default() -> Self {
        Self {
            dt: 0.1,
            robot: RobotParams::default(),
            ir: IrParams::default(),
            camera: CameraParams::default(),
            episode: EpisodeParams::default(),
            record_trajectory: true,
        }
    }
}

/// How an episode stands.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Outcome {
    /// Still going.
    Running,
    /// The robot reached the light.
    Success,
    /// The step limit was reached.
    Timeout,
}

/// What one step did.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepResult {
    /// Reward for this step.
    pub reward: f64,
    /// Episode state after the step.
    pub outcome: Outcome,
    /// Whether the robot touched something.
    pub collided: bool,
    /// Commands that were NaN or infinite (treated as 0) or outside [-1, 1] (clamped).
    pub sanitised_commands: u32,
}

/// One recorded episode: its trajectory, the light and the outcome (what Fig. 7 draws).
#[derive(Clone, Debug, PartialEq)]
pub struct Run {
    /// Poses, start first.
    pub poses: Vec<Pose>,
    /// Where the light was.
    pub light: [f32; 2],
    /// Whether the robot reached it.
    pub success: bool,
}

/// The simulated world with one robot.
#[derive(Clone)]
pub struct Sim {
    world: WorldSpec,
    scene: Scene,
    params: SimParams,
    camera: Camera,
    rng: ChaCha8Rng,
    pose: Pose,
    /// The sines and cosines of the heading they were last taken of (see [`Sim::turn`]).
    turn: Turn,
    light: [f32; 2],
    steps: u32,
    collisions: u32,
    outcome: Outcome,
    total_reward: f64,
    trajectory: Vec<Pose>,
}

impl Sim {
    /// A simulator of `world`; call [`Sim::reset`] to start an episode.
    pub fn new(world: WorldSpec, params: SimParams) -> Self {
        let scene = Scene::new(&world);
        let camera = Camera::new(params.camera.clone());
        let mut sim = Self {
            world,
            scene,
            camera,
            params,
            rng: ChaCha8Rng::seed_from_u64(0),
            pose: Pose::default(),
            turn: Turn::of(0.0),
            light: [0.0; 2],
            steps: 0,
            collisions: 0,
            outcome: Outcome::Running,
            total_reward: 0.0,
            trajectory: Vec::new(),
        };
        sim.reset(0);
        sim
    }

    /// Starts an episode: the light placed uniformly in its region, the robot uniformly in the
    /// start region (clear of obstacles) with a uniform heading, all drawn from `seed`.
    pub fn reset(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
        let region = self.world.light.region;
        self.light = [
            self.rng.random_range(region.min[0]..=region.max[0]),
            self.rng.random_range(region.min[1]..=region.max[1]),
        ];
        let start = self.world.start.region;
        let r = self.params.robot.body_radius;
        let mut pose = Pose::default();
        for _ in 0..1000 {
            pose.x = self.rng.random_range(start.min[0]..=start.max[0]);
            pose.y = self.rng.random_range(start.min[1]..=start.max[1]);
            if self.scene.clearance(Point2::new(pose.x, pose.y), r) > 2.0 * crate::scene::SKIN {
                break;
            }
        }
        let [lo, hi] = self.world.start.heading;
        pose.theta = wrap_angle(self.rng.random_range(lo..=hi));
        self.pose = pose;
        self.steps = 0;
        self.collisions = 0;
        self.outcome = Outcome::Running;
        self.total_reward = 0.0;
        self.trajectory.clear();
        if self.params.record_trajectory {
            self.trajectory.push(pose);
        }
    }

    /// Drives the wheels for one control period. Commands are normalised wheel speeds in
    /// [-1, 1] (1 = `max_wheel_speed` forward); NaN or infinite commands count as 0, others are
    /// clamped. Stepping a finished episode does nothing and returns its outcome.
    pub fn step(&mut self, left: f32, right: f32) -> StepResult {
        let mut sanitised = 0;
        let mut clean = |v: f32| {
            if !v.is_finite() {
                sanitised += 1;
                0.0
            } else if !(-1.0..=1.0).contains(&v) {
                sanitised += 1;
                v.clamp(-1.0, 1.0)
            } else {
                v
            }
        };
        let (left, right) = (clean(left), clean(right));
        if self.outcome != Outcome::Running {
            return StepResult {
                reward: 0.0,
                outcome: self.outcome,
                collided: false,
                sanitised_commands: sanitised,
            };
        }
        let turn = self.turn();
        let rp = &self.params.robot;
        let before = self.distance_to_light();
        let target = integrate_turned(
            self.pose,
            turn.f64,
            left * rp.max_wheel_speed,
            right * rp.max_wheel_speed,
            self.params.dt,
            rp.wheel_separation,
        );
        let from = Point2::new(self.pose.x, self.pose.y);
        let delta = Vector2::new(target.x - self.pose.x, target.y - self.pose.y);
        let (to, collided) = self.scene.move_disc(from, delta, rp.body_radius);
        self.pose = Pose {
            x: to.x,
            y: to.y,
            theta: target.theta,
        };
        self.steps += 1;
        if self.params.record_trajectory {
            self.trajectory.push(self.pose);
        }
        let ep = &self.params.episode;
        let after = self.distance_to_light();
        let mut reward = ep.approach_reward * (before - after) as f64;
        if collided {
            self.collisions += 1;
            reward += ep.collision_reward;
        }
        if after <= ep.success_radius {
            self.outcome = Outcome::Success;
            reward += ep.success_reward;
        } else if self.steps >= ep.max_steps {
            self.outcome = Outcome::Timeout;
            reward += ep.timeout_reward;
        }
        self.total_reward += reward;
        StepResult {
            reward,
            outcome: self.outcome,
            collided,
            sanitised_commands: sanitised,
        }
    }

    /// Reads the eight IR sensors (noise from the episode's RNG).
    pub fn read_ir(&mut self) -> [IrReading; IR_COUNT] {
        let turn = self.turn().f32;
        ir::read_turned(
            &self.scene,
            &self.pose,
            turn,
            &self.params.ir,
            &mut self.rng,
        )
    }

    /// Renders the camera image into `out` (rgb8, width * height * 3 bytes).
    pub fn render(&mut self, out: &mut [u8]) {
        let turn = self.turn();
        self.camera
            .render_turned(&self.scene, &self.world, &self.pose, &turn, self.light, out);
    }

    /// The heading's sines and cosines, taken once per heading for the IR sensors, the camera
    /// and the motion (the same bits as each would take).
    fn turn(&mut self) -> Turn {
        if self.turn.theta.to_bits() != self.pose.theta.to_bits() {
            self.turn = Turn::of(self.pose.theta);
        }
        self.turn
    }

    /// Ground-truth pose.
    pub fn pose(&self) -> Pose {
        self.pose
    }

    /// Places the robot (tests, hand-made scenarios). The pose must be clear of every solid.
    pub fn set_pose(&mut self, pose: Pose) {
        self.pose = pose;
    }

    /// Places the light (tests, hand-made scenarios).
    pub fn set_light(&mut self, light: [f32; 2]) {
        self.light = light;
    }

    /// Position of the light.
    pub fn light(&self) -> [f32; 2] {
        self.light
    }

    /// Distance from the robot's centre to the light (m).
    pub fn distance_to_light(&self) -> f32 {
        (self.light[0] - self.pose.x).hypot(self.light[1] - self.pose.y)
    }

    /// Bearing of the light from the robot's heading (rad, positive = to the left).
    pub fn bearing_to_light(&self) -> f32 {
        let a = (self.light[1] - self.pose.y).atan2(self.light[0] - self.pose.x);
        wrap_angle(a - self.pose.theta)
    }

    /// Steps taken in this episode.
    pub fn steps(&self) -> u32 {
        self.steps
    }

    /// Steps in which the robot touched something.
    pub fn collisions(&self) -> u32 {
        self.collisions
    }

    /// Episode state.
    pub fn outcome(&self) -> Outcome {
        self.outcome
    }

    /// Sum of rewards so far in this episode.
    pub fn total_reward(&self) -> f64 {
        self.total_reward
    }

    /// Poses of this episode, start included (empty unless `record_trajectory`).
    pub fn trajectory(&self) -> &[Pose] {
        &self.trajectory
    }

    /// The world description.
    pub fn world(&self) -> &WorldSpec {
        &self.world
    }

    /// The geometry.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The parameters.
    pub fn params(&self) -> &SimParams {
        &self.params
    }

    /// The camera.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }
}
