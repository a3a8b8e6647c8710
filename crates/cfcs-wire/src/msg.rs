//! The messages on the wire, as serde structs in .msg field order (CDR is positional): the
//! standard types the nodes use and the `cfcs_msgs` package of `msgs/cfcs_msgs`. Each type
//! names its ROS type, so a publisher and its topic cannot disagree. With the `ros2-client`
//! feature each type also implements `ros2_client::Message`, which the nodes' services need;
//! without it this module, like the whole crate, has no DDS in it.

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

/// A ROS type this crate can put on the wire.
pub trait RosType: Serialize + DeserializeOwned + Clone + 'static {
    /// Package name, e.g. `sensor_msgs`.
    const PACKAGE: &'static str;
    /// Type name, e.g. `Range`.
    const NAME: &'static str;
}

/// A ROS service type.
pub trait RosService {
    /// What a client sends.
    type Request: Serialize + DeserializeOwned + Clone + 'static;
    /// What the server answers.
    type Response: Serialize + DeserializeOwned + Clone + 'static;
    /// Package name.
    const PACKAGE: &'static str;
    /// Service name, e.g. `ResetEpisode`.
    const NAME: &'static str;
}

/// `ros2_client::Message` for `$t`, with the `ros2-client` feature.
macro_rules! ros2_message {
    ($($t:ty),*) => {
        $(
            #[cfg(feature = "ros2-client")]
            impl ros2_client::Message for $t {}
        )*
    };
}

/// A service type named `$name` in `$pkg` with its request and response structs.
macro_rules! ros_service {
    ($(#[$doc:meta])* $svc:ident, $req:ty, $resp:ty, $pkg:literal) => {
        ros2_message!($req, $resp);
        $(#[$doc])*
        pub struct $svc;
        impl RosService for $svc {
            type Request = $req;
            type Response = $resp;
            const PACKAGE: &'static str = $pkg;
            const NAME: &'static str = stringify!($svc);
        }
    };
}

macro_rules! ros_type {
    ($t:ty, $pkg:literal, $name:literal) => {
        ros2_message!($t);
        impl RosType for $t {
            const PACKAGE: &'static str = $pkg;
            const NAME: &'static str = $name;
        }
    };
}

/// `builtin_interfaces/Time`.
#[derive(
    Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize,
)]
pub struct Time {
    /// Whole seconds since the epoch (since the simulator started, for simulated time).
    pub sec: i32,
    /// Nanoseconds in [0, 1e9).
    pub nanosec: u32,
}

impl Time {
    /// The time of `nanos` nanoseconds since the epoch (saturating at the i32 seconds limit).
    pub fn from_nanos(nanos: u64) -> Self {
        let sec = (nanos / 1_000_000_000).min(i32::MAX as u64) as i32;
        Self {
            sec,
            nanosec: (nanos % 1_000_000_000) as u32,
        }
    }

    /// Nanoseconds since the epoch (negative times count as zero).
    pub fn as_nanos(self) -> u64 {
        (self.sec.max(0) as u64) * 1_000_000_000 + self.nanosec as u64
    }

    /// Wall-clock now.
    pub fn now() -> Self {
        let d = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .unwrap_or_default();
        Self::from_nanos(d.as_nanos() as u64)
    }
}

/// `std_msgs/Header`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    /// When the data was taken (a sensor reading, a decision's perception).
    pub stamp: Time,
    /// The coordinate frame the data is in (`odom`, `base_link`, `ir0`, ...).
    pub frame_id: String,
}
ros_type!(Header, "std_msgs", "Header");

/// `std_msgs/Float64`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Float64 {
    /// The number (on `cfcs/reward`: a per-step reward).
    pub data: f64,
}
ros_type!(Float64, "std_msgs", "Float64");

/// `sensor_msgs/Range` (Jazzy: ends with `variance`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Range {
    /// Header; the stamp is the time of the reading.
    pub header: Header,
    /// `ULTRASOUND` (0) or `INFRARED` (1).
    pub radiation_type: u8,
    /// Arc of the sensor (rad).
    pub field_of_view: f32,
    /// Shortest measurable range (m).
    pub min_range: f32,
    /// Longest measurable range (m).
    pub max_range: f32,
    /// Range (m); REP 117: +Inf nothing in range, -Inf too close, NaN invalid.
    pub range: f32,
    /// Variance of the range (m^2), 0 if unknown.
    pub variance: f32,
}
ros_type!(Range, "sensor_msgs", "Range");

impl Range {
    /// `radiation_type` of an infrared sensor.
    pub const INFRARED: u8 = 1;
}

/// `sensor_msgs/Image`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Image {
    /// The stamp of the frame; the camera's frame.
    pub header: Header,
    /// Number of rows (60 for the paper's camera).
    pub height: u32,
    /// Number of columns (80 for the paper's camera).
    pub width: u32,
    /// Pixel encoding, e.g. `rgb8`.
    pub encoding: String,
    /// Big-endian data.
    pub is_bigendian: u8,
    /// Bytes per row.
    pub step: u32,
    /// `step * height` bytes. Encoded as one run of bytes (the same CDR as a sequence of
    /// `uint8`, without a serde call per byte: a 60x80 image is 14,400 of them).
    #[serde(with = "serde_bytes")]
    pub data: Vec<u8>,
}
ros_type!(Image, "sensor_msgs", "Image");

/// `geometry_msgs/Vector3`: a velocity's components along the frame's axes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    /// Along x (forward, in `base_link`).
    pub x: f64,
    /// Along y (left).
    pub y: f64,
    /// Along z (up; a yaw rate for an angular velocity).
    pub z: f64,
}

/// `geometry_msgs/Twist`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    /// Linear velocity (m/s); a differential drive uses `x`.
    pub linear: Vector3,
    /// Angular velocity (rad/s); a differential drive uses `z`.
    pub angular: Vector3,
}
ros_type!(Twist, "geometry_msgs", "Twist");

/// `geometry_msgs/TwistStamped` (the Jazzy convention for `cmd_vel`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TwistStamped {
    /// When the command was decided; frame `base_link`.
    pub header: Header,
    /// The velocity commanded.
    pub twist: Twist,
}
ros_type!(TwistStamped, "geometry_msgs", "TwistStamped");

/// `geometry_msgs/Point`: a position (m).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    /// East in the arena (m, from its south-west corner).
    pub x: f64,
    /// North in the arena (m).
    pub y: f64,
    /// Height (0 on the floor).
    pub z: f64,
}

/// `geometry_msgs/Quaternion`: an orientation; the robot's is a yaw, `(0, 0, sin(t/2), cos(t/2))`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// Vector part along x (0 for a yaw).
    pub x: f64,
    /// Vector part along y (0 for a yaw).
    pub y: f64,
    /// Vector part along z: `sin(yaw / 2)`.
    pub z: f64,
    /// Scalar part: `cos(yaw / 2)`.
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Self::yaw(0.0)
    }
}

impl Quaternion {
    /// A rotation by `theta` about z.
    pub fn yaw(theta: f64) -> Self {
        let (s, c) = (theta / 2.0).sin_cos();
        Self {
            x: 0.0,
            y: 0.0,
            z: s,
            w: c,
        }
    }
}

/// `geometry_msgs/Pose`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// Where the robot's centre is.
    pub position: Point,
    /// Which way it faces.
    pub orientation: Quaternion,
}

/// A 6x6 row-major covariance (`float64[36]`: fixed size, no length on the wire).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Covariance(pub [f64; 36]);

impl Default for Covariance {
    fn default() -> Self {
        Self([0.0; 36])
    }
}

impl Serialize for Covariance {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeTuple;
        let mut t = s.serialize_tuple(36)?;
        for v in &self.0 {
            t.serialize_element(v)?;
        }
        t.end()
    }
}

impl<'de> Deserialize<'de> for Covariance {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Covariance;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("36 float64")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut a: A,
            ) -> Result<Covariance, A::Error> {
                let mut c = [0.0; 36];
                for (i, x) in c.iter_mut().enumerate() {
                    *x = a
                        .next_element()?
                        .ok_or_else(|| serde::de::Error::invalid_length(i, &self))?;
                }
                Ok(Covariance(c))
            }
        }
        d.deserialize_tuple(36, V)
    }
}

/// `geometry_msgs/PoseWithCovariance`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    /// The pose.
    pub pose: Pose,
    /// Its uncertainty (zero: the simulator's ground truth is exact).
    pub covariance: Covariance,
}

/// `geometry_msgs/TwistWithCovariance`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    /// The velocity.
    pub twist: Twist,
    /// Its uncertainty (zero: ground truth).
    pub covariance: Covariance,
}

/// `nav_msgs/Odometry`: the simulated robot's ground truth.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    /// Header (frame `odom`).
    pub header: Header,
    /// Frame of the twist (`base_link`).
    pub child_frame_id: String,
    /// Pose in the arena.
    pub pose: PoseWithCovariance,
    /// Velocity in the robot frame.
    pub twist: TwistWithCovariance,
}
ros_type!(Odometry, "nav_msgs", "Odometry");

/// `rosgraph_msgs/Clock`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Clock {
    /// Simulated time.
    pub clock: Time,
}
ros_type!(Clock, "rosgraph_msgs", "Clock");

/// `diagnostic_msgs/KeyValue`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct KeyValue {
    /// What is measured (`steps`, `rejected_range_nan`, ...).
    pub key: String,
    /// Its value, as text.
    pub value: String,
}

/// `diagnostic_msgs/DiagnosticStatus`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    /// `OK` 0, `WARN` 1, `ERROR` 2, `STALE` 3.
    pub level: u8,
    /// Name of the component (`<node>: brain`, `<node>: simulator`).
    pub name: String,
    /// One line on the state (`running`, `3 inputs refused`, ...).
    pub message: String,
    /// The program reporting (`cfcs_brain`, `khepera_sim`).
    pub hardware_id: String,
    /// The measurements.
    pub values: Vec<KeyValue>,
}

impl DiagnosticStatus {
    /// Level OK.
    pub const OK: u8 = 0;
    /// Level WARN.
    pub const WARN: u8 = 1;
    /// Level ERROR.
    pub const ERROR: u8 = 2;
    /// Level STALE.
    pub const STALE: u8 = 3;
}

/// `diagnostic_msgs/DiagnosticArray`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticArray {
    /// When the report was made.
    pub header: Header,
    /// One status per component.
    pub status: Vec<DiagnosticStatus>,
}
ros_type!(DiagnosticArray, "diagnostic_msgs", "DiagnosticArray");

/// `cfcs_msgs/Rule`: one fuzzy classifier rule.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Rule {
    /// Position in the rule base.
    pub index: u32,
    /// Unique id.
    pub uid: u64,
    /// Don't-care flags of the six IR genes.
    pub ir_dont_care: [bool; 6],
    /// Triangle centres of the IR genes.
    pub ir_centre: [f32; 6],
    /// Pyramid centre column in [0, 1].
    pub camera_u: f32,
    /// Pyramid centre row in [0, 1].
    pub camera_v: f32,
    /// Pyramid colour vector.
    pub camera_colour: [f32; 3],
    /// Left wheel action.
    pub left: f32,
    /// Right wheel action.
    pub right: f32,
    /// Strength, reinforced by profit sharing.
    pub strength: f64,
    /// Times fired.
    pub activations: u64,
    /// Episodes in which it fired.
    pub episodes: u64,
    /// Step of creation.
    pub born_at: u64,
    /// Biased by the SLGA.
    pub biased: bool,
}
ros_type!(Rule, "cfcs_msgs", "Rule");

/// `cfcs_msgs/Sequence`: one SLGA individual.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Sequence {
    /// Its genes: rule indices, in order.
    pub rules: Vec<u32>,
    /// F(j) = gamma * N_m + the strengths of its rules, at the last evaluation.
    pub fitness: f64,
    /// N_m: its occurrences in the observed sequence of activated rules.
    pub matches: u32,
}
ros_type!(Sequence, "cfcs_msgs", "Sequence");

/// `cfcs_msgs/RuleBase`: the learner on `/cfcs/rules`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RuleBase {
    /// The stamp of the perception decided on (per decision), or the node's time (episode end).
    pub header: Header,
    /// Decisions so far.
    pub step: u64,
    /// Episodes ended so far.
    pub episode: u64,
    /// Learning on.
    pub learning: bool,
    /// Last fired rule, -1 before the first decision.
    pub fired_rule: i32,
    /// Its IR degree.
    pub fired_ir_degree: f32,
    /// Its camera degree.
    pub fired_camera_degree: f32,
    /// Chosen through bias.
    pub fired_biased: bool,
    /// Created by covering.
    pub fired_covered: bool,
    /// Rules matching at the last decision.
    pub matched_rules: u32,
    /// The rule base.
    pub rules: Vec<Rule>,
    /// The SLGA's best sequences.
    pub best_sequences: Vec<Sequence>,
    /// Rule-GA runs.
    pub ga_runs: u64,
    /// Rules replaced.
    pub replacements: u64,
    /// Rules covered.
    pub covers: u64,
}
ros_type!(RuleBase, "cfcs_msgs", "RuleBase");

/// `cfcs_msgs/EpisodeStatus`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EpisodeStatus {
    /// Simulated time of the status; frame `odom`.
    pub header: Header,
    /// Episode number.
    pub episode: u64,
    /// World seed.
    pub seed: u64,
    /// `RUNNING`, `SUCCESS` or `TIMEOUT`.
    pub outcome: u8,
    /// Steps taken so far.
    pub steps: u32,
    /// Collision steps.
    pub collisions: u32,
    /// Reward so far.
    pub reward: f64,
    /// Distance to the light (m).
    pub distance_to_light: f32,
}
ros_type!(EpisodeStatus, "cfcs_msgs", "EpisodeStatus");

impl EpisodeStatus {
    /// Episode running.
    pub const RUNNING: u8 = 0;
    /// Reached the light.
    pub const SUCCESS: u8 = 1;
    /// Ran out of steps.
    pub const TIMEOUT: u8 = 2;
}

/// `cfcs_msgs/ResetEpisode` request.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ResetEpisodeRequest {
    /// Run seed.
    pub run_seed: u64,
    /// Episode number (1-based).
    pub episode: u64,
}

/// `cfcs_msgs/ResetEpisode` response.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ResetEpisodeResponse {
    /// Whether the request was carried out.
    pub success: bool,
    /// Why not (or a note), empty otherwise.
    pub message: String,
    /// World seed used.
    pub seed: u64,
}

ros_service!(
    /// `cfcs_msgs/ResetEpisode`.
    ResetEpisode,
    ResetEpisodeRequest,
    ResetEpisodeResponse,
    "cfcs_msgs"
);

/// `cfcs_msgs/EndEpisode` request.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EndEpisodeRequest {
    /// The episode's number (0: unnumbered); a repeat of the last one is answered from cache.
    pub episode: u64,
    /// Reward added before profit sharing.
    pub reward: f64,
}

/// `cfcs_msgs/EndEpisode` response.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct EndEpisodeResponse {
    /// Whether the request was carried out.
    pub success: bool,
    /// Why not (or a note), empty otherwise.
    pub message: String,
    /// Episodes ended so far.
    pub episodes: u64,
    /// Decisions in the episode.
    pub decisions: u32,
    /// Distinct rules activated.
    pub distinct_rules: u32,
    /// Biased decisions.
    pub biased_decisions: u32,
    /// Covering decisions.
    pub covered_decisions: u32,
    /// Mean strength after profit sharing.
    pub mean_strength: f64,
    /// Rules replaced so far.
    pub replacements: u64,
    /// Rules covered so far.
    pub covers: u64,
}

ros_service!(
    /// `cfcs_msgs/EndEpisode`.
    EndEpisode,
    EndEpisodeRequest,
    EndEpisodeResponse,
    "cfcs_msgs"
);

/// `cfcs_msgs/StateFile` request.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StateFileRequest {
    /// File; empty for the node's checkpoint path.
    pub path: String,
}

/// `cfcs_msgs/StateFile` response.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StateFileResponse {
    /// Whether the request was carried out.
    pub success: bool,
    /// Why not (or a note), empty otherwise.
    pub message: String,
    /// File written or read.
    pub path: String,
}

ros_service!(
    /// `cfcs_msgs/StateFile`.
    StateFile,
    StateFileRequest,
    StateFileResponse,
    "cfcs_msgs"
);

#[cfg(test)]
mod tests {
    use super::*;
    use byteorder::LittleEndian;

    /// `Image` as serde derives it without `serde_bytes`: one call per byte.
    #[derive(Serialize)]
    struct PlainImage {
        header: Header,
        height: u32,
        width: u32,
        encoding: String,
        is_bigendian: u8,
        step: u32,
        data: Vec<u8>,
    }

    /// The image's bytes go on the wire exactly as a CDR sequence of `uint8` (alignment of the
    /// length included), and come back as they went.
    #[test]
    fn image_data_is_the_cdr_of_a_byte_sequence() {
        for (encoding, len) in [("rgb8", 14_400), ("mono8", 7), ("bgr", 0), ("x", 1)] {
            let data: Vec<u8> = (0..len).map(|i| (i * 7 % 251) as u8).collect();
            let header = Header {
                frame_id: "camera".into(),
                ..Header::default()
            };
            let image = Image {
                header: header.clone(),
                height: 1,
                width: len as u32,
                encoding: encoding.into(),
                is_bigendian: 1,
                step: len as u32,
                data: data.clone(),
            };
            let plain = PlainImage {
                header,
                height: 1,
                width: len as u32,
                encoding: encoding.into(),
                is_bigendian: 1,
                step: len as u32,
                data,
            };
            let bytes = cdr_encoding::to_vec::<_, LittleEndian>(&image).unwrap();
            assert_eq!(
                bytes,
                cdr_encoding::to_vec::<_, LittleEndian>(&plain).unwrap()
            );
            let (back, _): (Image, _) =
                cdr_encoding::from_bytes::<_, LittleEndian>(&bytes).unwrap();
            assert_eq!(back, image);
        }
    }
}
