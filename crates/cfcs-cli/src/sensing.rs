//! What the learner reads off the sensors, shared by the in-process experiment and the ROS
//! brain so that both feed the learner bit-identical numbers: an IR reading goes through its
//! REP 117 range (what `sensor_msgs/Range` carries) and back to a normalised reading.

/// The learner's normalised IR reading in [0, 1] from a REP 117 range of a sensor with a linear
/// response reaching 0 at `max_range` (the Khepera's, as Webots models it): 1 at contact, 0 for
/// nothing in range. +Inf (nothing seen) and ranges beyond `max_range` give 0; -Inf (too close
/// to measure) gives 1. NaN (invalid) gives `None`: the caller decides what an invalid reading
/// means. A non-positive or non-finite `max_range` gives `None` too.
pub fn ir_reading(range: f32, max_range: f32) -> Option<f32> {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rep117_values() {
        assert_eq!(ir_reading(f32::INFINITY, 0.05), Some(0.0));
        assert_eq!(ir_reading(f32::NEG_INFINITY, 0.05), Some(1.0));
        assert_eq!(ir_reading(f32::NAN, 0.05), None);
        assert_eq!(ir_reading(0.0, 0.05), Some(1.0));
        assert_eq!(
            ir_reading(0.0501, 0.05),
            Some(0.0),
            "webots: just above max = nothing"
        );
        assert_eq!(ir_reading(-1.0, 0.05), Some(1.0));
        assert_eq!(ir_reading(0.01, 0.0), None);
        let x = ir_reading(0.025, 0.05).unwrap();
        assert!((x - 0.5).abs() < 1e-6);
    }

    #[test]
    fn inverts_the_simulated_response() {
        let p = khepera::IrParams::default();
        for raw in [0.0f32, 1.0, 100.0, 511.5, 1000.0, 1023.0] {
            let x = ir_reading(p.range_of(raw), p.range).unwrap();
            assert!((x - raw / p.max_value).abs() < 1e-5, "{raw}: {x}");
        }
    }
}
