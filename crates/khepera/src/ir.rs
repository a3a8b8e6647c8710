//! The eight IR proximity sensors at the Khepera poses (Webots `Khepera1.proto`), each one ray
//! cast with parry2d, with the Webots linear response: 1023 at 0 m from the sensor falling to
//! 0 at 5 cm, optional Gaussian noise.

use nalgebra::{Point2, Vector2};
use rand::Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::robot::Pose;
use crate::scene::Scene;

/// Number of IR sensors.
pub const IR_COUNT: usize = 8;

/// Sensor poses in the robot frame: (x forward, y left) in metres and heading in degrees;
/// ds0..ds5 are the six front sensors left to right, ds6 and ds7 the rear ones.
pub const IR_POSES: [(f32, f32, f32); IR_COUNT] = [
    (0.012, 0.0245, 85.0),
    (0.021, 0.0185, 45.0),
    (0.027, 0.0075, 0.0),
    (0.027, -0.0075, 0.0),
    (0.021, -0.0185, -45.0),
    (0.012, -0.0245, -85.0),
    (-0.026, -0.009, 180.0),
    (-0.026, 0.009, 180.0),
];

/// IR sensor model.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IrParams {
    /// Range (m) at which the response reaches 0 (Webots: 0.05).
    pub range: f32,
    /// Response at zero distance (Webots: 1023).
    pub max_value: f32,
    /// Standard deviation of the Gaussian noise, as a fraction of `max_value` (Webots: 1 %).
    pub noise: f32,
    /// Aperture (rad), reported to consumers (ROS `field_of_view`); the model casts one ray.
    pub aperture: f32,
}

impl Default for IrParams {
    fn default() -> Self {
        Self {
            range: 0.05,
            max_value: 1023.0,
            noise: 0.01,
            aperture: std::f32::consts::FRAC_PI_2,
        }
    }
}

/// One sensor reading.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct IrReading {
    /// Raw value in [0, max_value], noise included.
    pub raw: f32,
    /// True distance to the obstacle (m), `None` when nothing lies within range (REP 117: +Inf).
    pub distance: Option<f32>,
}

impl IrParams {
    /// The noiseless response at distance `d` (None = nothing in range).
    pub fn response(&self, d: Option<f32>) -> f32 {
        match d {
            Some(d) if d < self.range => self.max_value * (1.0 - d.max(0.0) / self.range),
            _ => 0.0,
        }
    }

    /// The range (m) a consumer reads off a raw value, inverting the linear response, in
    /// REP 117 terms: +Inf when the sensor sees nothing (raw 0), else in [0, range]. Noise
    /// included, as on a real sensor; this is what `khepera_sim` publishes as `sensor_msgs/Range`.
    pub fn range_of(&self, raw: f32) -> f32 {
        if raw.is_nan() || raw <= 0.0 {
            f32::INFINITY
        } else {
            self.range * (1.0 - raw.min(self.max_value) / self.max_value)
        }
    }
}

/// World position and unit direction of sensor `i` of a robot at `pose`.
pub fn sensor_ray(pose: &Pose, i: usize) -> (Point2<f32>, Vector2<f32>) {
    let (sx, sy, deg) = IR_POSES[i];
    let (s, c) = pose.theta.sin_cos();
    let origin = Point2::new(pose.x + c * sx - s * sy, pose.y + s * sx + c * sy);
    let a = pose.theta + deg.to_radians();
    (origin, Vector2::new(a.cos(), a.sin()))
}

/// Reads all eight sensors; noise is drawn from `rng` (sensor order), none when `noise == 0`.
pub fn read<R: Rng + ?Sized>(
    scene: &Scene,
    pose: &Pose,
    p: &IrParams,
    rng: &mut R,
) -> [IrReading; IR_COUNT] {
    let normal =
        (p.noise > 0.0).then(|| Normal::new(0.0f32, p.noise * p.max_value).expect("finite sd"));
    std::array::from_fn(|i| {
        let (o, d) = sensor_ray(pose, i);
        let distance = scene.cast_ray(o, d, p.range).map(|(t, _)| t);
        let mut raw = p.response(distance);
        if let Some(n) = &normal {
            raw = (raw + n.sample(rng)).clamp(0.0, p.max_value);
        }
        IrReading { raw, distance }
    })
}
