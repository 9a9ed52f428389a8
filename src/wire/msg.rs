//! ROS 2 message structs in `.msg` field order (ros2-client serialises structs as CDR in field
//! order, so the order is the wire format). `tests/integration/msg_definitions.rs` parses `msg/*.msg` and
//! checks every struct field by field.

use serde::{Deserialize, Serialize};

/// builtin_interfaces/Time.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Time {
    pub sec: i32,
    pub nanosec: u32,
}

impl Time {
    /// From seconds; `None` outside the i32 range or for non-finite input.
    pub fn from_secs_f64(t: f64) -> Option<Time> {
        if !t.is_finite() || t < i32::MIN as f64 || t >= i32::MAX as f64 + 1.0 {
            return None;
        }
        let sec = t.floor();
        let mut nanosec = ((t - sec) * 1e9).round() as u32;
        let mut sec = sec as i64;
        if nanosec >= 1_000_000_000 {
            nanosec -= 1_000_000_000;
            sec += 1;
        }
        i32::try_from(sec).ok().map(|sec| Time { sec, nanosec })
    }

    /// Seconds; NaN when `nanosec` is out of its range [0, 1e9) (a malformed stamp).
    pub fn as_secs_f64(&self) -> f64 {
        if self.nanosec >= 1_000_000_000 {
            return f64::NAN;
        }
        self.sec as f64 + self.nanosec as f64 * 1e-9
    }
}

/// std_msgs/Header.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Header {
    pub stamp: Time,
    pub frame_id: String,
}

/// geometry_msgs/Vector3.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// nav_correction_msgs/InsSolution.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct InsSolution {
    pub header: Header,
    pub latitude: f64,
    pub longitude: f64,
    pub altitude: f64,
    pub velocity: Vector3,
    pub specific_force: Vector3,
    pub roll: f64,
    pub pitch: f64,
    pub yaw: f64,
    pub platform_rate: Vector3,
}

/// nav_correction_msgs/PrecessionAngles.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PrecessionAngles {
    pub header: Header,
    pub delta: f64,
    pub lambda_angle: f64,
    pub theta: f64,
}

/// nav_correction_msgs/DopplerVelocity.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DopplerVelocity {
    pub header: Header,
    pub ground_speed: f64,
    pub drift_angle: f64,
    pub ground_speed_variance: f64,
    pub drift_angle_variance: f64,
}

/// nav_correction_msgs/CorrectedNavigation.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CorrectedNavigation {
    pub header: Header,
    pub mode: String,
    pub latitude: f64,
    pub longitude: f64,
    pub altitude: f64,
    pub velocity: Vector3,
    pub roll: f64,
    pub pitch: f64,
    pub yaw: f64,
    pub velocity_covariance: [f64; 4],
}

/// nav_correction_msgs/ErrorEstimate.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ErrorEstimate {
    pub header: Header,
    pub estimator: String,
    pub mode: String,
    pub source: String,
    pub state_names: Vec<String>,
    pub values: Vec<f64>,
    pub std_devs: Vec<f64>,
    pub innovations: Vec<f64>,
    pub innovation_std_devs: Vec<f64>,
    pub nis: f64,
    pub accepted: bool,
    pub gated: bool,
    pub q_hat: f64,
    pub window: u32,
    pub overload: f64,
    pub observability: Vec<f64>,
    pub frozen: Vec<bool>,
    pub mode_reason: String,
    pub mode_time_s: f64,
    pub bridging: String,
    pub bridging_model_age_s: f64,
    pub bridging_regularity: Vec<f64>,
}

/// Fixed-size array longer than serde's derive supports (covariances of 36); CDR writes it as
/// its elements with no length, as a tuple.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FixedArray<const L: usize>(pub [f64; L]);

impl<const L: usize> Default for FixedArray<L> {
    fn default() -> Self {
        FixedArray([0.0; L])
    }
}

impl<const L: usize> Serialize for FixedArray<L> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeTuple;
        let mut t = s.serialize_tuple(L)?;
        for v in &self.0 {
            t.serialize_element(v)?;
        }
        t.end()
    }
}

impl<'de, const L: usize> Deserialize<'de> for FixedArray<L> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V<const L: usize>;
        impl<'de, const L: usize> serde::de::Visitor<'de> for V<L> {
            type Value = FixedArray<L>;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                write!(f, "{L} float64 values")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
                let mut out = [0.0; L];
                for (i, o) in out.iter_mut().enumerate() {
                    *o = seq.next_element()?.ok_or_else(|| serde::de::Error::invalid_length(i, &self))?;
                }
                Ok(FixedArray(out))
            }
        }
        d.deserialize_tuple(L, V::<L>)
    }
}

/// std_srvs/srv/Trigger's request: empty in the .srv, so rosidl gives it one placeholder byte.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TriggerRequest {
    pub structure_needs_at_least_one_member: u8,
}

/// std_srvs/srv/Trigger's response.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TriggerResponse {
    pub success: bool,
    pub message: String,
}

/// std_msgs/String.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StringMsg {
    pub data: String,
}

/// rosgraph_msgs/Clock.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Clock {
    pub clock: Time,
}

/// geometry_msgs/Point.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

/// geometry_msgs/Quaternion.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Quaternion { x: 0.0, y: 0.0, z: 0.0, w: 1.0 }
    }
}

impl Quaternion {
    /// From REP-103 roll, pitch, yaw (intrinsic Z-Y-X: body = Rz(yaw)·Ry(pitch)·Rx(roll)).
    pub fn from_rpy(roll: f64, pitch: f64, yaw: f64) -> Quaternion {
        let (sr, cr) = (0.5 * roll).sin_cos();
        let (sp, cp) = (0.5 * pitch).sin_cos();
        let (sy, cy) = (0.5 * yaw).sin_cos();
        Quaternion {
            w: cr * cp * cy + sr * sp * sy,
            x: sr * cp * cy - cr * sp * sy,
            y: cr * sp * cy + sr * cp * sy,
            z: cr * cp * sy - sr * sp * cy,
        }
    }
}

/// geometry_msgs/Pose.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub position: Point,
    pub orientation: Quaternion,
}

/// geometry_msgs/PoseWithCovariance.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseWithCovariance {
    pub pose: Pose,
    pub covariance: FixedArray<36>,
}

/// geometry_msgs/Twist.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Twist {
    pub linear: Vector3,
    pub angular: Vector3,
}

/// geometry_msgs/TwistWithCovariance.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TwistWithCovariance {
    pub twist: Twist,
    pub covariance: FixedArray<36>,
}

/// geometry_msgs/TwistWithCovarianceStamped.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TwistWithCovarianceStamped {
    pub header: Header,
    pub twist: TwistWithCovariance,
}

/// nav_msgs/Odometry.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Odometry {
    pub header: Header,
    pub child_frame_id: String,
    pub pose: PoseWithCovariance,
    pub twist: TwistWithCovariance,
}

/// sensor_msgs/NavSatStatus.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct NavSatStatus {
    pub status: i8,
    pub service: u16,
}

impl NavSatStatus {
    pub const STATUS_NO_FIX: i8 = -1;
    pub const STATUS_FIX: i8 = 0;
    pub const SERVICE_GPS: u16 = 1;
}

/// sensor_msgs/NavSatFix.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct NavSatFix {
    pub header: Header,
    pub status: NavSatStatus,
    /// Degrees (the message's unit), unlike our radians.
    pub latitude: f64,
    pub longitude: f64,
    pub altitude: f64,
    pub position_covariance: [f64; 9],
    pub position_covariance_type: u8,
}

impl NavSatFix {
    pub const COVARIANCE_TYPE_UNKNOWN: u8 = 0;
    pub const COVARIANCE_TYPE_APPROXIMATED: u8 = 1;
    pub const COVARIANCE_TYPE_DIAGONAL_KNOWN: u8 = 2;
    pub const COVARIANCE_TYPE_KNOWN: u8 = 3;
}

/// geometry_msgs/Transform.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Transform {
    pub translation: Vector3,
    pub rotation: Quaternion,
}

/// geometry_msgs/TransformStamped.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TransformStamped {
    pub header: Header,
    pub child_frame_id: String,
    pub transform: Transform,
}

/// tf2_msgs/TFMessage (`/tf`).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TFMessage {
    pub transforms: Vec<TransformStamped>,
}

/// diagnostic_msgs/KeyValue.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct KeyValue {
    pub key: String,
    pub value: String,
}

/// diagnostic_msgs/DiagnosticStatus (`level`: OK 0, WARN 1, ERROR 2, STALE 3).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticStatus {
    pub level: u8,
    pub name: String,
    pub message: String,
    pub hardware_id: String,
    pub values: Vec<KeyValue>,
}

impl DiagnosticStatus {
    pub const OK: u8 = 0;
    pub const WARN: u8 = 1;
    pub const ERROR: u8 = 2;
    pub const STALE: u8 = 3;
}

/// diagnostic_msgs/DiagnosticArray.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DiagnosticArray {
    pub header: Header,
    pub status: Vec<DiagnosticStatus>,
}

/// nav_correction_msgs/SimTruth.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct SimTruth {
    pub header: Header,
    pub latitude: f64,
    pub longitude: f64,
    pub altitude: f64,
    pub velocity: Vector3,
    pub roll: f64,
    pub pitch: f64,
    pub yaw: f64,
    pub load_factor: f64,
    pub error_names: Vec<String>,
    pub errors: Vec<f64>,
}

/// rcl_interfaces/Log (`/rosout`; `level`: DEBUG 10, INFO 20, WARN 30, ERROR 40, FATAL 50).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Log {
    pub stamp: Time,
    pub level: u8,
    pub name: String,
    pub msg: String,
    pub file: String,
    pub function: String,
    pub line: u32,
}

impl Log {
    pub const INFO: u8 = 20;
    pub const WARN: u8 = 30;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quaternion_from_rpy_is_unit_and_matches_pure_yaw() {
        let q = Quaternion::from_rpy(0.0, 0.0, std::f64::consts::FRAC_PI_2);
        assert!((q.z - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-15 && (q.w - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-15);
        let q = Quaternion::from_rpy(0.3, -0.2, 2.0);
        assert!(((q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn time_round_trips_and_refuses_what_does_not_fit() {
        let t = Time::from_secs_f64(1234.5678901).unwrap();
        assert_eq!((t.sec, t.nanosec), (1234, 567_890_100));
        assert!((t.as_secs_f64() - 1234.5678901).abs() < 1e-9);
        assert_eq!(Time::from_secs_f64(0.9999999999).unwrap(), Time { sec: 1, nanosec: 0 });
        assert!(Time::from_secs_f64(f64::NAN).is_none());
        assert!(Time::from_secs_f64(3e9).is_none());
        assert!(Time { sec: 1, nanosec: 1_000_000_000 }.as_secs_f64().is_nan(), "an out-of-range nanosec is a malformed stamp");
    }
}
