//! The Khepera I body and its differential-drive kinematics (geometry after Webots'
//! `Khepera1.proto`: body 57 mm, wheel radius 7.5 mm, wheel separation 52 mm).

use serde::{Deserialize, Serialize};

/// Robot geometry and actuator limits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RobotParams {
    /// Body radius (m): Khepera I is 57 mm across.
    pub body_radius: f32,
    /// Wheel radius (m), for conversions between wheel speed in rad/s and m/s.
    pub wheel_radius: f32,
    /// Distance between the wheels (m).
    pub wheel_separation: f32,
    /// Linear speed of a wheel at command 1.0 (m/s). Webots' default motor limit gives
    /// 0.075 m/s, the real robot about 1 m/s; we choose 0.15 m/s.
    pub max_wheel_speed: f32,
}

impl Default for RobotParams {
    fn default() -> Self {
        Self {
            body_radius: 0.0285,
            wheel_radius: 0.0075,
            wheel_separation: 0.052,
            max_wheel_speed: 0.15,
        }
    }
}

/// Position (m) and heading (radians, counter-clockwise from +x).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// x (m).
    pub x: f32,
    /// y (m).
    pub y: f32,
    /// Heading (rad), normalised to (-pi, pi].
    pub theta: f32,
}

/// Wraps an angle into (-pi, pi].
pub fn wrap_angle(a: f32) -> f32 {
    use std::f32::consts::PI;
    // `a % 2pi` is `a` itself below 2pi in magnitude (the remainder is exact), which a step's
    // heading always is: the library call is made only above.
    let mut a = if a.abs() < 2.0 * PI {
        a
    } else {
        a % (2.0 * PI)
    };
    if a <= -PI {
        a += 2.0 * PI;
    } else if a > PI {
        a -= 2.0 * PI;
    }
    a
}

/// A heading's sine and cosine, taken once for everything that turns by it in a step: in
/// `f32` (`theta.sin_cos()`: the IR sensors' placement, the light's bearing in the image) and
/// in `f64` (`f64::from(theta).sin_cos()`: the camera's fan, the motion's arc). The same bits
/// as each caller's own call (a pure function of `theta`); [`Turn::of`] is the one place that
/// takes them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Turn {
    /// The heading (rad).
    pub theta: f32,
    /// `theta.sin_cos()`.
    pub f32: (f32, f32),
    /// `f64::from(theta).sin_cos()`.
    pub f64: (f64, f64),
}

impl Turn {
    /// The sines and cosines of `theta`.
    pub fn of(theta: f32) -> Self {
        Self {
            theta,
            f32: theta.sin_cos(),
            f64: f64::from(theta).sin_cos(),
        }
    }
}

/// The pose after driving the wheels at `v_left`, `v_right` (m/s) for `dt` seconds, ignoring
/// obstacles: the exact arc of a differential drive (a straight line when the speeds agree).
pub fn integrate(p: Pose, v_left: f32, v_right: f32, dt: f32, separation: f32) -> Pose {
    let turn = f64::from(p.theta).sin_cos();
    integrate_turned(p, turn, v_left, v_right, dt, separation)
}

/// [`integrate`] given `f64::from(p.theta).sin_cos()` ([`Turn`]'s `f64`), which the camera
/// takes of the same pose.
pub fn integrate_turned(
    p: Pose,
    (s, c): (f64, f64),
    v_left: f32,
    v_right: f32,
    dt: f32,
    separation: f32,
) -> Pose {
    let v = 0.5 * (v_left + v_right);
    let w = (v_right - v_left) / separation;
    let (x, y, th) = (p.x as f64, p.y as f64, p.theta as f64);
    let (v, w, dt) = (v as f64, w as f64, dt as f64);
    let th2 = th + w * dt;
    let (nx, ny) = if (w * dt).abs() < 1e-9 {
        (x + v * dt * c, y + v * dt * s)
    } else {
        let r = v / w;
        (x + r * (th2.sin() - s), y - r * (th2.cos() - c))
    };
    Pose {
        x: nx as f32,
        y: ny as f32,
        theta: wrap_angle(th2 as f32),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f32::consts::PI;

    #[test]
    fn straight() {
        let p = integrate(
            Pose {
                x: 0.0,
                y: 0.0,
                theta: PI / 2.0,
            },
            0.1,
            0.1,
            2.0,
            0.052,
        );
        assert!(p.x.abs() < 1e-6 && (p.y - 0.2).abs() < 1e-6 && (p.theta - PI / 2.0).abs() < 1e-6);
    }

    #[test]
    fn turn_in_place() {
        // Wheels at +-v turn at 2v/L rad/s without moving the centre.
        let p = integrate(Pose::default(), -0.026, 0.026, PI / 2.0, 0.052);
        assert!(p.x.abs() < 1e-6 && p.y.abs() < 1e-6);
        assert!((p.theta - PI / 2.0).abs() < 1e-5, "{p:?}");
    }

    #[test]
    fn arc_radius_matches_formula() {
        // R = L/2 * (vr + vl) / (vr - vl); a half turn ends 2R to the left.
        let (vl, vr, l) = (0.05f32, 0.1f32, 0.052f32);
        let r = l / 2.0 * (vr + vl) / (vr - vl);
        let w = (vr - vl) / l;
        let p = integrate(Pose::default(), vl, vr, PI / w, l);
        assert!(
            p.x.abs() < 1e-5 && (p.y - 2.0 * r).abs() < 1e-5,
            "{p:?} R={r}"
        );
        assert!((p.theta.abs() - PI).abs() < 1e-4);
    }

    /// The shortcut below 2pi gives the remainder's bits, at and around the bound, for
    /// headings all around, for -0 and for a NaN.
    #[test]
    fn wrap_is_the_remainder_wrapped() {
        let reference = |a: f32| {
            let mut a = a % (2.0 * PI);
            if a <= -PI {
                a += 2.0 * PI;
            } else if a > PI {
                a -= 2.0 * PI;
            }
            a
        };
        let bound = 2.0 * PI;
        let mut angles = vec![0.0, -0.0, f32::NAN, bound, -bound, f32::INFINITY];
        for b in [bound, -bound, PI, -PI] {
            let (mut up, mut down) = (b, b);
            for _ in 0..64 {
                up = up.next_up();
                down = down.next_down();
                angles.extend([up, down]);
            }
        }
        angles.extend((0..100_000).map(|k| (k as f32 - 50_000.0) * 2.7e-4));
        for a in angles {
            assert_eq!(wrap_angle(a).to_bits(), reference(a).to_bits(), "{a:e}");
        }
    }

    #[test]
    fn wrap() {
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-5);
        assert!((wrap_angle(-PI / 2.0 - 2.0 * PI) + PI / 2.0).abs() < 1e-5);
    }
}
