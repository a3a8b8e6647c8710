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

/// A bound on the sensors' distance from the robot's centre (m; the farthest, ds2 and ds3, lie
/// 2.8 cm from it), so that their rays' solids are found once a step
/// ([`Scene::cast_rays`]).
pub const SENSOR_SPREAD: f32 = 0.03;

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

/// The learner's normalised reading in [0, 1] of a REP 117 range from a sensor with a linear
/// response reaching 0 at `max_range`, the inverse of [`IrParams::range_of`] (what the
/// in-process experiment and the ROS brain both go through, so that they read bit-identical
/// numbers): 1 at contact, 0 for nothing in range. +Inf (nothing seen) and ranges at or beyond
/// `max_range` give 0 (webots_ros2 sends 0.05 with max_range 0.0495); -Inf (too close to
/// measure) gives 1. NaN (invalid) gives `None`, and so does a non-positive or non-finite
/// `max_range`: the caller decides what an invalid reading means.
pub fn reading_of_range(range: f32, max_range: f32) -> Option<f32> {
    if range.is_nan() || !(max_range.is_finite() && max_range > 0.0) {
        return None;
    }
    if range == f32::NEG_INFINITY {
        return Some(1.0);
    }
    if range >= max_range {
        return Some(0.0);
    }
    Some((1.0 - range.max(0.0) / max_range).clamp(0.0, 1.0))
}

/// World position and unit direction of sensor `i` of a robot at `pose`.
pub fn sensor_ray(pose: &Pose, i: usize) -> (Point2<f32>, Vector2<f32>) {
    sensor_ray_turned(pose, pose.theta.sin_cos(), i)
}

/// [`sensor_ray`] given `pose.theta.sin_cos()`, which all eight sensors share; a sensor that
/// faces the heading (its angle `pose.theta + 0`, the heading's own bits unless the heading is
/// -0) takes it as its direction too.
fn sensor_ray_turned(pose: &Pose, (s, c): (f32, f32), i: usize) -> (Point2<f32>, Vector2<f32>) {
    let (sx, sy, deg) = IR_POSES[i];
    let origin = Point2::new(pose.x + c * sx - s * sy, pose.y + s * sx + c * sy);
    let a = pose.theta + deg.to_radians();
    let (sa, ca) = if a.to_bits() == pose.theta.to_bits() {
        (s, c)
    } else {
        a.sin_cos()
    };
    (origin, Vector2::new(ca, sa))
}

/// Reads all eight sensors; noise is drawn from `rng` (sensor order), none when `noise == 0`.
pub fn read<R: Rng + ?Sized>(
    scene: &Scene,
    pose: &Pose,
    p: &IrParams,
    rng: &mut R,
) -> [IrReading; IR_COUNT] {
    read_turned(scene, pose, pose.theta.sin_cos(), p, rng)
}

/// [`read`] given `pose.theta.sin_cos()` ([`Turn`](crate::robot::Turn)'s `f32`).
pub fn read_turned<R: Rng + ?Sized>(
    scene: &Scene,
    pose: &Pose,
    turn: (f32, f32),
    p: &IrParams,
    rng: &mut R,
) -> [IrReading; IR_COUNT] {
    let normal =
        (p.noise > 0.0).then(|| Normal::new(0.0f32, p.noise * p.max_value).expect("finite sd"));
    let rays: [_; IR_COUNT] = std::array::from_fn(|i| sensor_ray_turned(pose, turn, i));
    let centre = Point2::new(pose.x, pose.y);
    let hits = scene.cast_rays(centre, SENSOR_SPREAD, rays, p.range);
    std::array::from_fn(|i| {
        let distance = hits[i].map(|(t, _)| t);
        let mut raw = p.response(distance);
        if let Some(n) = &normal {
            raw = (raw + n.sample(rng)).clamp(0.0, p.max_value);
        }
        IrReading { raw, distance }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every sensor's origin lies within [`SENSOR_SPREAD`] of the robot's centre, at any
    /// heading and place.
    #[test]
    fn sensors_lie_within_their_spread() {
        for k in 0..64 {
            let pose = Pose {
                x: 0.01 * k as f32,
                y: 0.9 - 0.013 * k as f32,
                theta: 0.1 * k as f32 - 3.2,
            };
            for i in 0..IR_COUNT {
                let (o, _) = sensor_ray(&pose, i);
                let d = (o - Point2::new(pose.x, pose.y)).norm();
                assert!(d < SENSOR_SPREAD - 1e-3, "sensor {i} at {d} m");
            }
        }
    }

    #[test]
    fn rep117_values() {
        assert_eq!(reading_of_range(f32::INFINITY, 0.05), Some(0.0));
        assert_eq!(reading_of_range(f32::NEG_INFINITY, 0.05), Some(1.0));
        assert_eq!(reading_of_range(f32::NAN, 0.05), None);
        assert_eq!(reading_of_range(0.0, 0.05), Some(1.0));
        assert_eq!(
            reading_of_range(0.0501, 0.05),
            Some(0.0),
            "webots: just above max = nothing"
        );
        assert_eq!(reading_of_range(-1.0, 0.05), Some(1.0));
        assert_eq!(reading_of_range(0.01, 0.0), None);
        let x = reading_of_range(0.025, 0.05).unwrap();
        assert!((x - 0.5).abs() < 1e-6);
    }

    #[test]
    fn inverts_the_simulated_response() {
        let p = IrParams::default();
        for raw in [0.0f32, 1.0, 100.0, 511.5, 1000.0, 1023.0] {
            let x = reading_of_range(p.range_of(raw), p.range).unwrap();
            assert!((x - raw / p.max_value).abs() < 1e-5, "{raw}: {x}");
        }
    }
}
