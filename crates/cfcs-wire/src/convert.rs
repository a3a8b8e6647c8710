//! Messages to and from the libraries' types. Everything coming off the wire is checked here
//! and refused with a reason ([`Rejected`]); nothing here panics on input.

use cfcs::{Decision, Learner};
use khepera::IrParams;
use thiserror::Error;

use crate::msg::{self, Header, Range, Twist, Vector3};

/// Why an incoming message was refused. The reason string is a stable counter key.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum Rejected {
    /// A non-finite number where a finite one is needed.
    #[error("{0}: not finite")]
    NotFinite(&'static str),
    /// REP 117 NaN: an invalid reading.
    #[error("range is NaN (invalid reading)")]
    InvalidRange,
    /// A finite range below min_range (REP 117: to be discarded).
    #[error("range {0} is below min_range {1}")]
    BelowMin(f32, f32),
    /// max_range unusable.
    #[error("max_range {0} is not a positive finite number")]
    BadMaxRange(f32),
    /// An image encoding the brain cannot read.
    #[error("image encoding {0:?} is not one of rgb8, bgr8, rgba8, bgra8, mono8")]
    Encoding(String),
    /// Image dimensions, step or data length inconsistent.
    #[error("image {0}")]
    ImageLayout(String),
    /// A stamp that is no time: nanoseconds of 1e9 or more, or negative seconds.
    #[error("stamp {0}")]
    BadStamp(String),
    /// A stamp further ahead of the local clock than `max_stamp_lead` (real robots only).
    #[error("stamp {0:.3} s ahead of the local clock")]
    StampAhead(f64),
    /// A zero stamp in exact sync once the perceptions are stamped: another publisher's.
    #[error("unstamped, while the perceptions paired by stamp are stamped")]
    UnstampedAmongStamped,
    /// A `radiation_type` that is neither ULTRASOUND (0) nor INFRARED (1).
    #[error("radiation_type {0} is neither ULTRASOUND (0) nor INFRARED (1)")]
    RadiationType(u8),
    /// A negative value where none can be (field_of_view, min_range, variance).
    #[error("{0} is negative")]
    Negative(&'static str),
    /// A field longer than its limit.
    #[error("{field} has {len} bytes, more than the limit of {max}")]
    TooLarge {
        /// The field.
        field: &'static str,
        /// Its length.
        len: usize,
        /// The limit (a parameter).
        max: usize,
    },
}

impl Rejected {
    /// A short key for counters and throttled logs.
    pub fn key(&self) -> &'static str {
        match self {
            Rejected::NotFinite(_) => "non_finite",
            Rejected::InvalidRange => "range_nan",
            Rejected::BadMaxRange(_) => "bad_max_range",
            Rejected::BelowMin(..) => "range_below_min",
            Rejected::Encoding(_) => "image_encoding",
            Rejected::ImageLayout(_) => "image_layout",
            Rejected::BadStamp(_) => "bad_stamp",
            Rejected::StampAhead(_) => "stamp_ahead",
            Rejected::UnstampedAmongStamped => "unstamped_among_stamped",
            Rejected::RadiationType(_) => "radiation_type",
            Rejected::Negative(_) => "negative",
            Rejected::TooLarge { .. } => "too_large",
        }
    }
}

/// Differential drive kinematics between normalised wheel actions in [-1, 1] of the maximum
/// wheel speed and a `geometry_msgs/Twist` (linear.x, angular.z).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Wheels {
    /// Maximum wheel speed (m/s).
    pub max_speed: f64,
    /// Distance between the wheels (m).
    pub separation: f64,
}

/// Wheel speeds below this fraction of the maximum are zero: the round-off of the
/// twist round trip, far below any speed that moves the robot.
pub const WHEEL_EPSILON: f64 = 1e-12;

impl Wheels {
    /// From the simulator's robot parameters. Each f32 is widened to the f64 of its shortest
    /// decimal (0.15f32 gives 0.15, not 0.15000000596...), the value the brain's f64
    /// parameters hold: so a command the brain makes with its defaults reads back here as
    /// exactly the wheel actions it chose, and the world over DDS steps as in process.
    pub fn of(p: &khepera::robot::RobotParams) -> Self {
        let widen = |x: f32| x.to_string().parse::<f64>().unwrap_or(x as f64);
        Self {
            max_speed: widen(p.max_wheel_speed),
            separation: widen(p.wheel_separation),
        }
    }

    /// The twist that drives the wheels at `left`, `right` (normalised).
    pub fn to_twist(&self, left: f32, right: f32) -> Twist {
        let (l, r) = (left as f64 * self.max_speed, right as f64 * self.max_speed);
        Twist {
            linear: Vector3 {
                x: (l + r) / 2.0,
                ..Default::default()
            },
            angular: Vector3 {
                z: (r - l) / self.separation,
                ..Default::default()
            },
        }
    }

    /// Normalised wheel actions of a twist, clamped to [-1, 1]; non-finite twists are refused.
    pub fn from_twist(&self, t: &Twist) -> Result<(f32, f32), Rejected> {
        let (v, w) = (t.linear.x, t.angular.z);
        if !v.is_finite() {
            return Err(Rejected::NotFinite("linear.x"));
        }
        if !w.is_finite() {
            return Err(Rejected::NotFinite("angular.z"));
        }
        let half = w * self.separation / 2.0;
        let norm = |x: f64| {
            let x = x / self.max_speed;
            if x.abs() < WHEEL_EPSILON {
                0.0
            } else {
                x.clamp(-1.0, 1.0) as f32
            }
        };
        Ok((norm(v - half), norm(v + half)))
    }
}

/// The `sensor_msgs/Range` of one simulated IR reading (REP 117; noise included).
pub fn range_msg(p: &IrParams, raw: f32, header: Header) -> Range {
    let sd = p.noise as f64 * p.range as f64;
    Range {
        header,
        radiation_type: Range::INFRARED,
        field_of_view: p.aperture,
        min_range: 0.0,
        max_range: p.range,
        range: p.range_of(raw),
        variance: (sd * sd) as f32,
    }
}

/// Checks a stamp: nanoseconds below 1e9, seconds not negative.
pub fn check_stamp(t: &msg::Time) -> Result<(), Rejected> {
    if t.nanosec >= 1_000_000_000 {
        return Err(Rejected::BadStamp(format!(
            "nanosec {} is 1e9 or more",
            t.nanosec
        )));
    }
    if t.sec < 0 {
        return Err(Rejected::BadStamp(format!("sec {} is negative", t.sec)));
    }
    Ok(())
}

/// The learner's normalised reading of a Range message ([`khepera::reading_of_range`]), with
/// every field checked against its meaning (REP 117 and sensor_msgs/Range): the stamp, a
/// defined radiation type, finite non-negative field_of_view, min_range and variance, a
/// positive finite max_range, and the range itself (NaN invalid, below min_range discarded,
/// +Inf nothing in range, -Inf contact).
pub fn ir_of_range(r: &Range) -> Result<f32, Rejected> {
    check_stamp(&r.header.stamp)?;
    if r.radiation_type > Range::INFRARED {
        return Err(Rejected::RadiationType(r.radiation_type));
    }
    for (name, x) in [
        ("field_of_view", r.field_of_view),
        ("min_range", r.min_range),
        ("variance", r.variance),
    ] {
        if !x.is_finite() {
            return Err(Rejected::NotFinite(name));
        }
        if x < 0.0 {
            return Err(Rejected::Negative(name));
        }
    }
    if r.range.is_nan() {
        return Err(Rejected::InvalidRange);
    }
    if r.range.is_finite() && r.range < r.min_range {
        return Err(Rejected::BelowMin(r.range, r.min_range));
    }
    khepera::reading_of_range(r.range, r.max_range).ok_or(Rejected::BadMaxRange(r.max_range))
}

fn channels(encoding: &str) -> Option<(usize, [usize; 3])> {
    Some(match encoding {
        "rgb8" => (3, [0, 1, 2]),
        "bgr8" => (3, [2, 1, 0]),
        "rgba8" => (4, [0, 1, 2]),
        "bgra8" => (4, [2, 1, 0]),
        "mono8" => (1, [0, 0, 0]),
        _ => return None,
    })
}

/// An image's pixel layout, checked against its declared size, step and data length.
#[derive(Clone, Copy, Debug)]
pub struct Layout {
    bpp: usize,
    map: [usize; 3],
    width: usize,
    height: usize,
    step: usize,
}

/// Checks that `img` can be decoded (encoding, dimensions, step, data length).
pub fn check_image(img: &msg::Image) -> Result<Layout, Rejected> {
    check_stamp(&img.header.stamp)?;
    let (bpp, map) =
        channels(&img.encoding).ok_or_else(|| Rejected::Encoding(img.encoding.clone()))?;
    let (w, h, step) = (img.width as usize, img.height as usize, img.step as usize);
    if w == 0 || h == 0 {
        return Err(Rejected::ImageLayout(format!("is empty ({w}x{h})")));
    }
    if w > 8192 || h > 8192 {
        return Err(Rejected::ImageLayout(format!("is too large ({w}x{h})")));
    }
    if step < w * bpp {
        return Err(Rejected::ImageLayout(format!(
            "step {step} < width {w} x {bpp} bytes"
        )));
    }
    let need = step * (h - 1) + w * bpp;
    if img.data.len() < need {
        return Err(Rejected::ImageLayout(format!(
            "data has {} bytes, {need} needed (truncated)",
            img.data.len()
        )));
    }
    Ok(Layout {
        bpp,
        map,
        width: w,
        height: h,
        step,
    })
}

/// Decodes `img` into `out` (RGB, `out`'s size), rescaling by nearest neighbour when the sizes
/// differ. mono8 becomes grey (colour genes then see no hue: a documented degradation).
pub fn decode_image(img: &msg::Image, out: &mut cfcs::Image) -> Result<(), Rejected> {
    let l = check_image(img)?;
    decode_checked(img, l, out);
    Ok(())
}

/// Decodes an image whose layout [`check_image`] returned.
pub fn decode_checked(img: &msg::Image, l: Layout, out: &mut cfcs::Image) {
    let (ow, oh) = (out.width(), out.height());
    let buf = out.rgb_mut();
    if (l.width, l.height, l.bpp, l.map) == (ow, oh, 3, [0, 1, 2]) {
        // rgb8 at the learner's size (our simulator's images): the same bytes, row by row.
        for (y, dst) in buf.chunks_exact_mut(ow * 3).enumerate() {
            dst.copy_from_slice(&img.data[y * l.step..y * l.step + ow * 3]);
        }
        return;
    }
    for y in 0..oh {
        let sy = y * l.height / oh;
        let row = &img.data[sy * l.step..];
        for x in 0..ow {
            let sx = x * l.width / ow;
            let px = &row[sx * l.bpp..sx * l.bpp + l.bpp];
            let o = (y * ow + x) * 3;
            buf[o] = px[l.map[0]];
            buf[o + 1] = px[l.map[1]];
            buf[o + 2] = px[l.map[2]];
        }
    }
}

/// The `sensor_msgs/Image` (rgb8) of an RGB buffer.
pub fn image_msg(width: usize, height: usize, rgb: &[u8], header: Header) -> msg::Image {
    msg::Image {
        header,
        height: height as u32,
        width: width as u32,
        encoding: "rgb8".into(),
        is_bigendian: 0,
        step: (width * 3) as u32,
        data: rgb.to_vec(),
    }
}

/// The `cfcs_msgs/RuleBase` view of a learner after `last` (the latest decision, if any).
pub fn rule_base_msg(
    learner: &Learner,
    last: Option<&Decision>,
    matched: u32,
    header: Header,
) -> msg::RuleBase {
    let biased = learner.biased();
    let rules = learner
        .rules()
        .rules()
        .iter()
        .enumerate()
        .map(|(i, r)| {
            let mut dc = [false; 6];
            let mut centre = [0.0f32; 6];
            for (k, g) in r.condition.ir.iter().enumerate() {
                match g {
                    cfcs::fuzzy::IrGene::DontCare => dc[k] = true,
                    cfcs::fuzzy::IrGene::At(c) => centre[k] = *c,
                }
            }
            msg::Rule {
                index: i as u32,
                uid: r.stats.uid,
                ir_dont_care: dc,
                ir_centre: centre,
                camera_u: r.condition.camera.u,
                camera_v: r.condition.camera.v,
                camera_colour: r.condition.camera.colour,
                left: r.action.left,
                right: r.action.right,
                strength: r.strength,
                activations: r.stats.activations,
                episodes: r.stats.episodes,
                born_at: r.stats.born_at,
                biased: biased.get(i).copied().unwrap_or(false),
            }
        })
        .collect();
    let k = learner.config().slga.bias_individuals;
    let mut pop: Vec<&cfcs::slga::Individual> = learner.slga().population.iter().collect();
    pop.sort_by(|a, b| b.fitness.total_cmp(&a.fitness));
    let best_sequences = pop
        .into_iter()
        .take(k)
        .map(|ind| msg::Sequence {
            rules: ind.genes.iter().map(|&g| g as u32).collect(),
            fitness: ind.fitness,
            matches: ind.matches,
        })
        .collect();
    let c = learner.counters();
    msg::RuleBase {
        header,
        step: c.steps,
        episode: c.episodes,
        learning: learner.learning(),
        fired_rule: last.map_or(-1, |d| d.rule as i32),
        fired_ir_degree: last.map_or(0.0, |d| d.degree.ir),
        fired_camera_degree: last.map_or(0.0, |d| d.degree.camera),
        fired_biased: last.is_some_and(|d| d.biased),
        fired_covered: last.is_some_and(|d| d.covered),
        matched_rules: matched,
        rules,
        best_sequences,
        ga_runs: c.ga_runs,
        replacements: c.replacements,
        covers: c.covers,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn wheels() -> Wheels {
        Wheels::of(&khepera::robot::RobotParams::default())
    }

    proptest! {
        /// The brain's twist reaches the simulator as the very wheel actions it chose, so the
        /// lock-step run over DDS equals the in-process one bit for bit.
        #[test]
        fn twist_round_trip_is_exact(l in -1.0f32..=1.0, r in -1.0f32..=1.0) {
            let w = wheels();
            prop_assert_eq!(w.from_twist(&w.to_twist(l, r)).unwrap(), (l, r));
        }
    }

    #[test]
    fn twist_special_values() {
        let w = wheels();
        for (l, r) in [
            (0.0, 0.0),
            (0.0, 0.7),
            (-1.0, 1.0),
            (1.0, 1.0),
            (0.25, 0.0),
            (-0.0, 0.5),
        ] {
            let (a, b) = w.from_twist(&w.to_twist(l, r)).unwrap();
            assert_eq!((a, b), (l, r), "{l} {r}");
        }
        let mut t = w.to_twist(0.5, 0.5);
        t.linear.x = f64::NAN;
        assert_eq!(w.from_twist(&t), Err(Rejected::NotFinite("linear.x")));
        t.linear.x = 1e300;
        assert_eq!(w.from_twist(&t).unwrap(), (1.0, 1.0));
    }

    #[test]
    fn images_of_every_encoding_decode_to_rgb() {
        let mut out = cfcs::Image::black(2, 1);
        let mut m = msg::Image {
            height: 1,
            width: 2,
            encoding: "bgra8".into(),
            step: 8,
            data: vec![1, 2, 3, 255, 4, 5, 6, 255],
            ..Default::default()
        };
        decode_image(&m, &mut out).unwrap();
        assert_eq!(out.rgb(), &[3, 2, 1, 6, 5, 4]);
        m.encoding = "mono8".into();
        m.step = 2;
        m.data = vec![9, 7];
        decode_image(&m, &mut out).unwrap();
        assert_eq!(out.rgb(), &[9, 9, 9, 7, 7, 7]);
        m.data.pop();
        assert!(matches!(
            decode_image(&m, &mut out),
            Err(Rejected::ImageLayout(_))
        ));
        m.encoding = "yuv422".into();
        assert!(matches!(
            decode_image(&m, &mut out),
            Err(Rejected::Encoding(_))
        ));
    }

    /// rgb8 at the learner's size is copied row by row, padding past each row's pixels left
    /// out, exactly as the general path reads it.
    #[test]
    fn rgb8_at_the_learners_size_is_copied_row_by_row() {
        let (w, h, step) = (5, 3, 17);
        let data: Vec<u8> = (0..step * h).map(|i| (i * 13 % 256) as u8).collect();
        let m = msg::Image {
            height: h as u32,
            width: w as u32,
            encoding: "rgb8".into(),
            step: step as u32,
            data: data.clone(),
            ..Default::default()
        };
        let mut out = cfcs::Image::black(w, h);
        decode_image(&m, &mut out).unwrap();
        let want: Vec<u8> = (0..h)
            .flat_map(|y| data[y * step..y * step + 3 * w].to_vec())
            .collect();
        assert_eq!(out.rgb(), &want[..]);
    }

    #[test]
    fn images_rescale_by_nearest_neighbour() {
        let mut out = cfcs::Image::black(2, 2);
        let data: Vec<u8> = (0..16).flat_map(|i| [i as u8, 0, 0]).collect();
        let m = msg::Image {
            height: 4,
            width: 4,
            encoding: "rgb8".into(),
            step: 12,
            data,
            ..Default::default()
        };
        decode_image(&m, &mut out).unwrap();
        assert_eq!(out.pixel(0, 0)[0], 0);
        assert_eq!(out.pixel(1, 0)[0], 2);
        assert_eq!(out.pixel(0, 1)[0], 8);
        assert_eq!(out.pixel(1, 1)[0], 10);
    }

    #[test]
    fn ranges_follow_rep117() {
        let p = IrParams::default();
        let m = range_msg(&p, 0.0, Header::default());
        assert_eq!(m.range, f32::INFINITY);
        assert_eq!(ir_of_range(&m), Ok(0.0));
        let mut m = range_msg(&p, 1023.0, Header::default());
        assert_eq!(ir_of_range(&m), Ok(1.0));
        m.range = f32::NAN;
        assert_eq!(ir_of_range(&m), Err(Rejected::InvalidRange));
        m.range = -0.001;
        assert_eq!(ir_of_range(&m), Err(Rejected::BelowMin(-0.001, 0.0)));
        m.range = f32::NEG_INFINITY;
        assert_eq!(
            ir_of_range(&m),
            Ok(1.0),
            "REP 117: -Inf is too close to measure"
        );
        m.range = 0.01;
        m.max_range = f32::INFINITY;
        assert!(ir_of_range(&m).is_err());
    }

    fn any_f32() -> impl Strategy<Value = f32> {
        prop_oneof![
            Just(f32::NAN),
            Just(f32::INFINITY),
            Just(f32::NEG_INFINITY),
            Just(f32::MAX),
            Just(-0.0f32),
            -1.0f32..1.0,
            any::<f32>(),
        ]
    }

    fn any_f64() -> impl Strategy<Value = f64> {
        prop_oneof![
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(f64::NEG_INFINITY),
            Just(1e300),
            -1.0f64..1.0,
            any::<f64>(),
        ]
    }

    proptest! {
        /// Any Range: refused with a reason, or a reading in [0, 1].
        #[test]
        fn hostile_ranges(range in any_f32(), min in any_f32(), max in any_f32()) {
            let r = Range { range, min_range: min, max_range: max, ..Default::default() };
            if let Ok(x) = ir_of_range(&r) {
                prop_assert!((0.0..=1.0).contains(&x), "{x}");
            }
        }

        /// Any twist: refused if not finite, else wheel actions in [-1, 1].
        #[test]
        fn hostile_twists(v in any_f64(), w in any_f64()) {
            let mut t = Twist::default();
            t.linear.x = v;
            t.angular.z = w;
            match wheels().from_twist(&t) {
                Ok((l, r)) => prop_assert!(v.is_finite() && w.is_finite() && l.abs() <= 1.0 && r.abs() <= 1.0),
                Err(_) => prop_assert!(!v.is_finite() || !w.is_finite()),
            }
        }

        /// Any image: decoded when its layout is consistent, refused otherwise; never a panic.
        #[test]
        fn hostile_images(
            width in 0u32..40, height in 0u32..40, step in 0u32..200,
            enc in prop_oneof![Just("rgb8"), Just("bgr8"), Just("rgba8"), Just("bgra8"), Just("mono8"), Just("16UC1"), Just("")],
            len in 0usize..6000, fill in any::<u8>(),
        ) {
            let m = msg::Image { width, height, step, encoding: enc.to_string(), data: vec![fill; len], ..Default::default() };
            let mut out = cfcs::Image::black(8, 6);
            let bpp = match enc { "rgb8" | "bgr8" => 3, "rgba8" | "bgra8" => 4, "mono8" => 1, _ => 0 };
            let consistent = bpp > 0 && width > 0 && height > 0 && step as usize >= width as usize * bpp
                && len >= step as usize * (height as usize - 1) + width as usize * bpp;
            prop_assert_eq!(decode_image(&m, &mut out).is_ok(), consistent);
        }
    }
}
