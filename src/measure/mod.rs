//! Measurements and samples: the typed inputs below everything else. The pipeline consumes them,
//! the simulator produces them, the flight log stores them and the ROS layer converts messages to
//! and from them; none of those owns them.
//!
//! Every sample carries its measurement stamp (s, on the source's clock). Nothing here knows
//! about arrival times: a receiver's latency is the difference between when a sample arrives and
//! its stamp, which only the transport (the simulator's release queue, DDS) sees.
//!
//! [`Input`] is one message to the pipeline. [`InsSample::check`] holds the physical bounds an
//! INS solution must satisfy to be used at all (documented at [`ins_bounds`]).

pub mod precession;

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// Wrap an angle to [−π, π).
pub fn wrap_pi(x: f64) -> f64 {
    (x + PI).rem_euclid(2.0 * PI) - PI
}

/// INS output at one instant.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct InsSample {
    pub t_s: f64,
    pub lat_rad: f64,
    /// [−π, π) as produced; any finite value is accepted and wrapped where it is used.
    pub lon_rad: f64,
    pub alt_m: f64,
    pub vel_enu_mps: [f64; 3],
    pub specific_force_enu_mps2: [f64; 3],
    pub roll_rad: f64,
    pub pitch_rad: f64,
    pub yaw_rad: f64,
    /// Angular rate of the platform: the trihedron's plus the gyro drift, rad/s.
    pub platform_rate_rps: [f64; 3],
}

/// Physical bounds of a usable INS solution (an aircraft, not a spacecraft). A sample outside
/// them is refused as a whole: its numbers would corrupt the model's coefficients and would be
/// republished as navigation.
pub mod ins_bounds {
    /// |latitude| ≤ 89.5°: the platform model's east channel divides by cos φ.
    pub const MAX_ABS_LAT_RAD: f64 = 89.5 * std::f64::consts::PI / 180.0;
    /// |longitude| ≤ 4π: a raw longitude a little past ±π is wrapped, a wild one is refused.
    pub const MAX_ABS_LON_RAD: f64 = 4.0 * std::f64::consts::PI;
    /// Altitude −1 km … 100 km.
    pub const MIN_ALT_M: f64 = -1_000.0;
    pub const MAX_ALT_M: f64 = 100_000.0;
    /// Per-axis velocity ≤ 3 km/s (≈ Mach 9).
    pub const MAX_ABS_VEL_MPS: f64 = 3_000.0;
    /// Per-axis specific force ≤ 30 g.
    pub const MAX_ABS_SPECIFIC_FORCE_MPS2: f64 = 30.0 * 9.80665;
    /// Attitude angles ≤ 4π (any wrapping convention).
    pub const MAX_ABS_ANGLE_RAD: f64 = 4.0 * std::f64::consts::PI;
    /// Platform rate ≤ 10 rad/s per axis.
    pub const MAX_ABS_RATE_RPS: f64 = 10.0;
}

/// Why a sample was refused before it reached the estimator.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct Invalid {
    pub field: &'static str,
    pub why: &'static str,
}

fn within(field: &'static str, v: f64, lo: f64, hi: f64) -> Result<(), Invalid> {
    if !v.is_finite() {
        return Err(Invalid { field, why: "not finite" });
    }
    if v < lo || v > hi {
        return Err(Invalid { field, why: "outside its physical bounds" });
    }
    Ok(())
}

impl InsSample {
    /// Finite and within [`ins_bounds`].
    pub fn check(&self) -> Result<(), Invalid> {
        use ins_bounds::*;
        if !self.t_s.is_finite() {
            return Err(Invalid { field: "stamp", why: "not finite" });
        }
        within("latitude", self.lat_rad, -MAX_ABS_LAT_RAD, MAX_ABS_LAT_RAD)?;
        within("longitude", self.lon_rad, -MAX_ABS_LON_RAD, MAX_ABS_LON_RAD)?;
        within("altitude", self.alt_m, MIN_ALT_M, MAX_ALT_M)?;
        for (f, v) in ["velocity.x", "velocity.y", "velocity.z"].into_iter().zip(self.vel_enu_mps) {
            within(f, v, -MAX_ABS_VEL_MPS, MAX_ABS_VEL_MPS)?;
        }
        for (f, v) in ["specific_force.x", "specific_force.y", "specific_force.z"].into_iter().zip(self.specific_force_enu_mps2) {
            within(f, v, -MAX_ABS_SPECIFIC_FORCE_MPS2, MAX_ABS_SPECIFIC_FORCE_MPS2)?;
        }
        for (f, v) in [("roll", self.roll_rad), ("pitch", self.pitch_rad), ("yaw", self.yaw_rad)] {
            within(f, v, -MAX_ABS_ANGLE_RAD, MAX_ABS_ANGLE_RAD)?;
        }
        for (f, v) in ["platform_rate.x", "platform_rate.y", "platform_rate.z"].into_iter().zip(self.platform_rate_rps) {
            within(f, v, -MAX_ABS_RATE_RPS, MAX_ABS_RATE_RPS)?;
        }
        Ok(())
    }

    /// Linear interpolation to `t` between `self` and `b` (angles the short way round).
    pub fn interpolate(&self, b: &InsSample, t: f64) -> InsSample {
        let a = self;
        let f = if b.t_s > a.t_s { ((t - a.t_s) / (b.t_s - a.t_s)).clamp(0.0, 1.0) } else { 1.0 };
        let l = |x: f64, y: f64| x + (y - x) * f;
        let l3 = |x: [f64; 3], y: [f64; 3]| std::array::from_fn(|i| l(x[i], y[i]));
        let la = |x: f64, y: f64| x + wrap_pi(y - x) * f;
        InsSample {
            t_s: t,
            lat_rad: l(a.lat_rad, b.lat_rad),
            lon_rad: la(a.lon_rad, b.lon_rad),
            alt_m: l(a.alt_m, b.alt_m),
            vel_enu_mps: l3(a.vel_enu_mps, b.vel_enu_mps),
            specific_force_enu_mps2: l3(a.specific_force_enu_mps2, b.specific_force_enu_mps2),
            roll_rad: la(a.roll_rad, b.roll_rad),
            pitch_rad: l(a.pitch_rad, b.pitch_rad),
            yaw_rad: la(a.yaw_rad, b.yaw_rad),
            platform_rate_rps: l3(a.platform_rate_rps, b.platform_rate_rps),
        }
    }
}

/// Gyro pick-off output: the precession angles δ, λ, ϑ.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PrecessionSample {
    pub t_s: f64,
    /// δ, λ, ϑ, rad.
    pub angles_rad: [f64; 3],
}

/// One DISS measurement.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct DissSample {
    /// Measurement time, s.
    pub stamp_s: f64,
    /// Ground speed (scale factor and noise included), m/s.
    pub ground_speed_mps: f64,
    /// Drift angle = track − body heading, (−π, π], rad.
    pub drift_angle_rad: f64,
    /// The stated noise levels, m/s and rad.
    pub speed_std_mps: f64,
    pub drift_angle_std_rad: f64,
}

impl DissSample {
    /// Horizontal ground velocity (east, north) implied by this sample for a body heading
    /// (REP-103 yaw), m/s: `V·(cos(ψ + β), sin(ψ + β))`.
    pub fn velocity_enu_mps(&self, heading_rad: f64) -> [f64; 2] {
        let track = heading_rad + self.drift_angle_rad;
        [self.ground_speed_mps * track.cos(), self.ground_speed_mps * track.sin()]
    }
}

/// One GNSS velocity measurement.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GnssVelocitySample {
    /// Measurement time, s.
    pub stamp_s: f64,
    /// ENU velocity, m/s.
    pub vel_enu_mps: [f64; 3],
    /// 3×3 ENU velocity covariance, row-major, (m/s)².
    pub covariance_m2ps2: [f64; 9],
}

/// One GNSS fix (NavSatFix-like).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GnssFixSample {
    /// Measurement time, s.
    pub stamp_s: f64,
    pub lat_rad: f64,
    pub lon_rad: f64,
    /// Altitude above the sphere, m.
    pub alt_m: f64,
    /// 3×3 ENU position covariance, row-major, m² (NavSatFix layout).
    pub position_covariance_m2: [f64; 9],
    /// NavSatFix covariance type (0 unknown … 3 known).
    pub position_covariance_type: u8,
}

/// One input message to the pipeline.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Input {
    Ins(InsSample),
    GnssVelocity(GnssVelocitySample),
    Diss(DissSample),
    GnssFix(GnssFixSample),
    Precession(PrecessionSample),
}

/// A level, unaccelerated INS sample at stamp `t_s` (tests' starting point; set fields by struct
/// update).
#[cfg(test)]
pub(crate) fn test_ins(t_s: f64) -> InsSample {
    InsSample {
        t_s,
        lat_rad: 0.9,
        lon_rad: 0.5,
        alt_m: 1000.0,
        vel_enu_mps: [100.0, 0.0, 0.0],
        specific_force_enu_mps2: [0.0, 0.0, 9.8],
        roll_rad: 0.0,
        pitch_rad: 0.0,
        yaw_rad: 0.0,
        platform_rate_rps: [0.0; 3],
    }
}

impl Input {
    /// Measurement time, s.
    pub fn stamp_s(&self) -> f64 {
        match self {
            Input::Ins(i) => i.t_s,
            Input::GnssVelocity(g) => g.stamp_s,
            Input::Diss(d) => d.stamp_s,
            Input::GnssFix(f) => f.stamp_s,
            Input::Precession(p) => p.t_s,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ins() -> InsSample {
        InsSample { t_s: 1.0, lon_rad: 3.1, alt_m: 5000.0, vel_enu_mps: [200.0, 10.0, 0.0], yaw_rad: 3.1, ..test_ins(1.0) }
    }

    #[test]
    fn physical_bounds_refuse_absurd_values_and_name_the_field() {
        assert!(ins().check().is_ok());
        let mut i = ins();
        i.vel_enu_mps[0] = 1e300;
        assert_eq!(i.check().unwrap_err().field, "velocity.x");
        let mut i = ins();
        i.lat_rad = f64::NAN;
        assert_eq!(i.check().unwrap_err(), Invalid { field: "latitude", why: "not finite" });
        let mut i = ins();
        i.alt_m = -5e3;
        assert_eq!(i.check().unwrap_err().field, "altitude");
    }

    #[test]
    fn interpolation_takes_longitude_and_yaw_the_short_way_across_the_date_line() {
        let a = ins();
        let mut b = ins();
        b.t_s = 2.0;
        b.lon_rad = -3.1; // 0.083 rad further west... east? the short way is across ±π
        b.yaw_rad = -3.1;
        let m = a.interpolate(&b, 1.5);
        assert!((wrap_pi(m.lon_rad) - wrap_pi(a.lon_rad + wrap_pi(b.lon_rad - a.lon_rad) / 2.0)).abs() < 1e-12);
        assert!(m.lon_rad.abs() > 3.1, "{}", m.lon_rad);
        assert!(m.yaw_rad.abs() > 3.1);
    }

    #[test]
    fn wrap_pi_is_half_open() {
        assert_eq!(wrap_pi(PI), -PI);
        assert!((wrap_pi(-PI - 0.1) - (PI - 0.1)).abs() < 1e-12);
        assert!((wrap_pi(3.0 * PI + 0.2) - (-PI + 0.2)).abs() < 1e-12);
    }
}
