//! ROS 2 message structs in `.msg` field order (ros2-client serialises structs as CDR in field
//! order, so the order is the wire format). `tests/msg_definitions.rs` parses `msg/*.msg` and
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

    pub fn as_secs_f64(&self) -> f64 {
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
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_round_trips_and_refuses_what_does_not_fit() {
        let t = Time::from_secs_f64(1234.5678901).unwrap();
        assert_eq!((t.sec, t.nanosec), (1234, 567_890_100));
        assert!((t.as_secs_f64() - 1234.5678901).abs() < 1e-9);
        assert_eq!(Time::from_secs_f64(0.9999999999).unwrap(), Time { sec: 1, nanosec: 0 });
        assert!(Time::from_secs_f64(f64::NAN).is_none());
        assert!(Time::from_secs_f64(3e9).is_none());
    }
}
