//! Messages ↔ pipeline types. Pure functions, so the wire layer is tested without DDS.

use super::msg::*;
use crate::fusion::{CorrectedNav, ErrorEstimate as PipeEstimate, Mode};
use crate::measure::{DissSample, GnssFixSample, GnssVelocitySample, InsSample, PrecessionSample};
use crate::sim::log::InsErrorLog;
use crate::sim::TruthSample;

pub fn mode_name(m: Mode) -> &'static str {
    m.name()
}

pub fn header(t_s: f64, frame_id: &str) -> Header {
    Header { stamp: Time::from_secs_f64(t_s).unwrap_or_default(), frame_id: frame_id.to_string() }
}

fn v3(v: &Vector3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

fn vec3(v: [f64; 3]) -> Vector3 {
    Vector3 { x: v[0], y: v[1], z: v[2] }
}

pub fn ins_sample(m: &InsSolution) -> InsSample {
    InsSample {
        t_s: m.header.stamp.as_secs_f64(),
        lat_rad: m.latitude,
        lon_rad: m.longitude,
        alt_m: m.altitude,
        vel_enu_mps: v3(&m.velocity),
        specific_force_enu_mps2: v3(&m.specific_force),
        roll_rad: m.roll,
        pitch_rad: m.pitch,
        yaw_rad: m.yaw,
        platform_rate_rps: v3(&m.platform_rate),
    }
}

pub fn ins_msg(s: &InsSample, frame_id: &str) -> InsSolution {
    InsSolution {
        header: header(s.t_s, frame_id),
        latitude: s.lat_rad,
        longitude: s.lon_rad,
        altitude: s.alt_m,
        velocity: vec3(s.vel_enu_mps),
        specific_force: vec3(s.specific_force_enu_mps2),
        roll: s.roll_rad,
        pitch: s.pitch_rad,
        yaw: s.yaw_rad,
        platform_rate: vec3(s.platform_rate_rps),
    }
}

/// GNSS velocity: the linear 3×3 block of the 6×6 twist covariance (REP-103 ENU, row-major).
pub fn gnss_sample(m: &TwistWithCovarianceStamped) -> GnssVelocitySample {
    let c = &m.twist.covariance.0;
    let stamp_s = m.header.stamp.as_secs_f64();
    GnssVelocitySample {
        stamp_s,
        vel_enu_mps: v3(&m.twist.twist.linear),
        covariance_m2ps2: [c[0], c[1], c[2], c[6], c[7], c[8], c[12], c[13], c[14]],
    }
}

/// Unknown twist covariance entries (angular rates, which GNSS does not give): a large variance
/// rather than 0, which would claim certainty.
pub const UNKNOWN_VARIANCE: f64 = 1e6;

pub fn gnss_msg(s: &GnssVelocitySample, frame_id: &str) -> TwistWithCovarianceStamped {
    let mut cov = [0.0; 36];
    for r in 0..3 {
        for c in 0..3 {
            cov[r * 6 + c] = s.covariance_m2ps2[r * 3 + c];
        }
        cov[(r + 3) * 6 + r + 3] = UNKNOWN_VARIANCE;
    }
    TwistWithCovarianceStamped {
        header: header(s.stamp_s, frame_id),
        twist: TwistWithCovariance {
            twist: Twist { linear: vec3(s.vel_enu_mps), angular: Vector3::default() },
            covariance: FixedArray(cov),
        },
    }
}

/// DISS: variances in the message, standard deviations in the pipeline. A negative variance
/// becomes NaN, which the pipeline refuses and counts.
pub fn diss_sample(m: &DopplerVelocity) -> DissSample {
    let sd = |v: f64| if v >= 0.0 { v.sqrt() } else { f64::NAN };
    DissSample {
        stamp_s: m.header.stamp.as_secs_f64(),
        ground_speed_mps: m.ground_speed,
        drift_angle_rad: m.drift_angle,
        speed_std_mps: sd(m.ground_speed_variance),
        drift_angle_std_rad: sd(m.drift_angle_variance),
    }
}

pub fn diss_msg(s: &DissSample, frame_id: &str) -> DopplerVelocity {
    DopplerVelocity {
        header: header(s.stamp_s, frame_id),
        ground_speed: s.ground_speed_mps,
        drift_angle: s.drift_angle_rad,
        ground_speed_variance: s.speed_std_mps.powi(2),
        drift_angle_variance: s.drift_angle_std_rad.powi(2),
    }
}

/// NavSatFix (degrees) → a position fix (radians). No fix (`status` < 0) or an unknown
/// covariance (type 0) gives NaN, which the pipeline refuses and counts.
pub fn fix_sample(m: &NavSatFix) -> GnssFixSample {
    let usable = m.status.status >= 0 && m.position_covariance_type > 0;
    let nan_if = |v: f64| if usable { v } else { f64::NAN };
    GnssFixSample {
        stamp_s: m.header.stamp.as_secs_f64(),
        lat_rad: nan_if(m.latitude.to_radians()),
        lon_rad: m.longitude.to_radians(),
        alt_m: m.altitude,
        position_covariance_m2: m.position_covariance,
        position_covariance_type: m.position_covariance_type,
    }
}

/// PrecessionAngles → a precession sample (gyro order δ, λ, ϑ).
pub fn precession_sample(m: &PrecessionAngles) -> PrecessionSample {
    PrecessionSample { t_s: m.header.stamp.as_secs_f64(), angles_rad: [m.delta, m.lambda_angle, m.theta] }
}

pub fn corrected_msg(c: &CorrectedNav, frame_id: &str) -> CorrectedNavigation {
    CorrectedNavigation {
        header: header(c.t_s, frame_id),
        mode: mode_name(c.mode).to_string(),
        latitude: c.lat_rad,
        longitude: c.lon_rad,
        altitude: c.alt_m,
        velocity: vec3(c.vel_enu_mps),
        roll: c.roll_rad,
        pitch: c.pitch_rad,
        yaw: c.yaw_rad,
        velocity_covariance: [c.vel_std_mps[0].powi(2), 0.0, 0.0, c.vel_std_mps[1].powi(2)],
    }
}

/// Body-from-ENU rotation for REP-103 roll, pitch, yaw (columns: body axes in ENU).
fn rotation_enu_from_body(roll: f64, pitch: f64, yaw: f64) -> [[f64; 3]; 3] {
    let (sr, cr) = roll.sin_cos();
    let (sp, cp) = pitch.sin_cos();
    let (sy, cy) = yaw.sin_cos();
    [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
}

/// East, north, up of `c` in the local ENU frame about `origin` (lat, lon, alt), m: flat earth
/// of radius `r_earth_m` about the origin, the longitude difference wrapped to [−π, π) so that
/// crossing the date line is no jump.
pub fn enu_offset_m(c: &CorrectedNav, origin: (f64, f64, f64), r_earth_m: f64) -> [f64; 3] {
    let east = crate::measure::wrap_pi(c.lon_rad - origin.1) * r_earth_m * origin.0.cos();
    let north = (c.lat_rad - origin.0) * r_earth_m;
    [east, north, c.alt_m - origin.2]
}

/// Where each axis of `CorrectedNav::pose_covariance` (east, north, roll, pitch, yaw) sits in a
/// 6×6 pose covariance (x, y, z, rot x, rot y, rot z); z is not estimated.
const POSE_AXES_IN_6X6: [usize; 5] = [0, 1, 3, 4, 5];

/// nav_msgs/Odometry (REP-105): pose in `frame_id`, a local ENU frame with its origin at
/// `origin` (lat, lon, alt; [`enu_offset_m`]); twist in the body frame `child_frame_id`. The
/// covariances are the filter's (`pose_covariance`, `vel_covariance_m2ps2`, cross terms
/// included); what it does not estimate (altitude, vertical velocity, angular rates) gets
/// [`UNKNOWN_VARIANCE`].
pub fn odometry_msg(c: &CorrectedNav, origin: (f64, f64, f64), r_earth_m: f64, frame_id: &str, child_frame_id: &str) -> Odometry {
    let [east, north, up] = enu_offset_m(c, origin, r_earth_m);
    let mut pcov = [0.0; 36];
    for (a, &i) in POSE_AXES_IN_6X6.iter().enumerate() {
        for (b, &j) in POSE_AXES_IN_6X6.iter().enumerate() {
            pcov[i * 6 + j] = c.pose_covariance[a][b];
        }
    }
    pcov[14] = UNKNOWN_VARIANCE;
    let rot = rotation_enu_from_body(c.roll_rad, c.pitch_rad, c.yaw_rad);
    let v = c.vel_enu_mps;
    let body: [f64; 3] = std::array::from_fn(|j| (0..3).map(|i| rot[i][j] * v[i]).sum());
    // Σ_body = Rᵀ Σ_enu R with Σ_enu = [[the filter's east/north block, 0], [0, unknown]]
    let vc = &c.vel_covariance_m2ps2;
    let s_enu = [[vc[0][0], vc[0][1], 0.0], [vc[1][0], vc[1][1], 0.0], [0.0, 0.0, UNKNOWN_VARIANCE]];
    let mut tcov = [0.0; 36];
    for a in 0..3 {
        for b in 0..3 {
            tcov[a * 6 + b] = (0..3).map(|i| (0..3).map(|k| rot[i][a] * s_enu[i][k] * rot[k][b]).sum::<f64>()).sum();
        }
        tcov[(a + 3) * 7] = UNKNOWN_VARIANCE;
    }
    Odometry {
        header: header(c.t_s, frame_id),
        child_frame_id: child_frame_id.to_string(),
        pose: PoseWithCovariance {
            pose: Pose {
                position: Point { x: east, y: north, z: up },
                orientation: Quaternion::from_rpy(c.roll_rad, c.pitch_rad, c.yaw_rad),
            },
            covariance: FixedArray(pcov),
        },
        twist: TwistWithCovariance { twist: Twist { linear: vec3(body), angular: Vector3::default() }, covariance: FixedArray(tcov) },
    }
}

/// The corrected position as sensor_msgs/NavSatFix (`/nav/fix`): degrees (longitude in
/// [−180, 180)), the filter's east/north position covariance with its cross term in ENU m²
/// (`COVARIANCE_TYPE_KNOWN`: the full matrix is given; up, which the filter does not estimate,
/// gets [`UNKNOWN_VARIANCE`]). Status: `STATUS_FIX` (the INS always has a position; how good it
/// is, the covariance says), service GPS while GNSS velocity is fused, else none.
pub fn corrected_fix_msg(c: &CorrectedNav, frame_id: &str) -> NavSatFix {
    let p = &c.pose_covariance;
    let gnss = matches!(c.mode, Mode::Gnss | Mode::GnssDiss);
    NavSatFix {
        header: header(c.t_s, frame_id),
        status: NavSatStatus { status: NavSatStatus::STATUS_FIX, service: if gnss { NavSatStatus::SERVICE_GPS } else { 0 } },
        latitude: c.lat_rad.to_degrees(),
        longitude: c.lon_rad.to_degrees(),
        altitude: c.alt_m,
        position_covariance: [p[0][0], p[0][1], 0.0, p[1][0], p[1][1], 0.0, 0.0, 0.0, UNKNOWN_VARIANCE],
        position_covariance_type: NavSatFix::COVARIANCE_TYPE_KNOWN,
    }
}

/// One transform `parent → child` at `t_s`: `translation` (m) and `rotation` of `child` in
/// `parent`.
pub fn transform_msg(t_s: f64, parent: &str, child: &str, translation: [f64; 3], rotation: Quaternion) -> TransformStamped {
    TransformStamped {
        header: header(t_s, parent),
        child_frame_id: child.to_string(),
        transform: Transform { translation: vec3(translation), rotation },
    }
}

pub fn estimate_msg(e: &PipeEstimate, frame_id: &str) -> ErrorEstimate {
    let r = &e.report;
    ErrorEstimate {
        header: header(e.t_s, frame_id),
        estimator: e.estimator.clone(),
        mode: mode_name(e.mode).to_string(),
        source: e.source.to_string(),
        state_names: e.state_names.iter().map(|s| s.to_string()).collect(),
        values: e.values.to_vec(),
        std_devs: e.std.to_vec(),
        innovations: r.innovation.iter().copied().collect(),
        innovation_std_devs: r.innovation_std.clone(),
        nis: r.nis,
        accepted: r.fused,
        gated: r.gated,
        q_hat: r.q_hat.unwrap_or(f64::NAN),
        window: r.window.unwrap_or(0) as u32,
        overload: r.overload.unwrap_or(f64::NAN),
        observability: r.observability.map(|d| d.to_vec()).unwrap_or_default(),
        frozen: r.frozen.to_vec(),
        mode_reason: e.mode_reason.clone(),
        mode_time_s: e.mode_time_s,
        bridging: e.bridging.clone(),
        bridging_model_age_s: e.bridging_model_age_s.unwrap_or(f64::NAN),
        bridging_regularity: e.bridging_regularity.iter().map(|v| v.unwrap_or(f64::NAN)).collect(),
    }
}

/// `SimTruth.error_names`: the true INS errors (`sim::log::InsErrorLog`: x, drifts, accelerometer errors).
pub const ERROR_NAMES: [&str; 12] =
    ["dvx", "dvy", "alpha", "beta", "psi", "dlat", "dlon", "drift_x", "drift_y", "drift_z", "accel_err_x", "accel_err_y"];

pub fn truth_msg(nav: &TruthSample, errors: &InsErrorLog, frame: &str) -> SimTruth {
    let mut e = Vec::with_capacity(12);
    e.extend_from_slice(&errors.x);
    e.extend_from_slice(&errors.drift_rps);
    e.extend_from_slice(&errors.accel_error_mps2);
    SimTruth {
        header: header(nav.t_s, frame),
        latitude: nav.lat_rad,
        longitude: nav.lon_rad,
        altitude: nav.alt_m,
        velocity: Vector3 { x: nav.vel_enu_mps[0], y: nav.vel_enu_mps[1], z: nav.vel_enu_mps[2] },
        roll: nav.roll_rad,
        pitch: nav.pitch_rad,
        yaw: nav.yaw_rad,
        load_factor: nav.load_factor,
        error_names: ERROR_NAMES.iter().map(|s| s.to_string()).collect(),
        errors: e,
    }
}

pub fn precession_msg(p: &PrecessionSample, body: &str) -> PrecessionAngles {
    PrecessionAngles { header: header(p.t_s, body), delta: p.angles_rad[0], lambda_angle: p.angles_rad[1], theta: p.angles_rad[2] }
}

pub fn fix_msg(f: &GnssFixSample, frame: &str) -> NavSatFix {
    NavSatFix {
        header: header(f.stamp_s, frame),
        status: NavSatStatus { status: 0, service: 1 },
        latitude: f.lat_rad.to_degrees(),
        longitude: f.lon_rad.to_degrees(),
        altitude: f.alt_m,
        position_covariance: f.position_covariance_m2,
        position_covariance_type: f.position_covariance_type,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ins_round_trips_through_its_message() {
        let s = InsSample {
            t_s: 12.25,
            lat_rad: 0.9,
            lon_rad: 0.5,
            alt_m: 1000.0,
            vel_enu_mps: [100.0, 50.0, -1.0],
            specific_force_enu_mps2: [0.1, 0.2, 9.8],
            roll_rad: 0.1,
            pitch_rad: 0.02,
            yaw_rad: 1.0,
            platform_rate_rps: [1e-5, 2e-5, 3e-5],
        };
        assert_eq!(ins_sample(&ins_msg(&s, "map")), s);
    }

    #[test]
    fn gnss_covariance_block_round_trips() {
        let s = GnssVelocitySample {
            stamp_s: 3.5,
            vel_enu_mps: [1.0, 2.0, 3.0],
            covariance_m2ps2: [0.01, 0.001, 0.0, 0.001, 0.02, 0.0, 0.0, 0.0, 0.04],
        };
        let m = gnss_msg(&s, "map");
        assert_eq!(m.twist.covariance.0[21], UNKNOWN_VARIANCE);
        assert_eq!(gnss_sample(&m), s);
    }

    fn diag5(d: [f64; 5]) -> [[f64; 5]; 5] {
        std::array::from_fn(|a| std::array::from_fn(|b| if a == b { d[a] } else { 0.0 }))
    }

    #[test]
    fn odometry_twist_is_in_the_body_frame() {
        // heading north (yaw = 90°), flying north at 100 m/s: body x forward = 100
        let c = CorrectedNav {
            t_s: 1.0,
            mode: Mode::Gnss,
            lat_rad: 0.5,
            lon_rad: 0.1,
            alt_m: 500.0,
            vel_enu_mps: [0.0, 100.0, 0.0],
            roll_rad: 0.0,
            pitch_rad: 0.0,
            yaw_rad: std::f64::consts::FRAC_PI_2,
            vel_std_mps: [0.1, 0.2],
            pos_std_m: [3.0, 4.0],
            att_std_rad: [1e-4, 1e-4, 1e-3],
            pose_covariance: diag5([9.0, 16.0, 1e-8, 1e-8, 1e-6]),
            vel_covariance_m2ps2: [[0.01, 0.0], [0.0, 0.04]],
        };
        let o = odometry_msg(&c, (0.5, 0.1, 400.0), 6.371e6, "map", "base_link");
        assert!((o.twist.twist.linear.x - 100.0).abs() < 1e-9 && o.twist.twist.linear.y.abs() < 1e-9);
        // the north variance lands on body x
        assert!((o.twist.covariance.0[0] - 0.04).abs() < 1e-12 && (o.twist.covariance.0[7] - 0.01).abs() < 1e-12);
        assert_eq!(o.pose.pose.position.z, 100.0);
        assert_eq!(o.pose.covariance.0[0], 9.0);
    }

    #[test]
    fn navsatfix_degrees_become_radians_and_unusable_fixes_nan() {
        let mut m = NavSatFix { latitude: 55.75, longitude: 37.62, altitude: 150.0, position_covariance_type: 2, ..Default::default() };
        m.position_covariance[0] = 4.0;
        m.position_covariance[4] = 4.0;
        let f = fix_sample(&m);
        assert!((f.lat_rad - 55.75f64.to_radians()).abs() < 1e-15 && (f.lon_rad - 37.62f64.to_radians()).abs() < 1e-15);
        assert_eq!(f.position_covariance_m2[0], 4.0);
        m.status.status = -1; // STATUS_NO_FIX
        assert!(fix_sample(&m).lat_rad.is_nan());
        m.status.status = 0;
        m.position_covariance_type = 0; // COVARIANCE_TYPE_UNKNOWN
        assert!(fix_sample(&m).lat_rad.is_nan());
    }

    #[test]
    fn negative_diss_variance_becomes_nan_for_the_pipeline_to_refuse() {
        let m = DopplerVelocity { ground_speed_variance: -1.0, ..Default::default() };
        assert!(diss_sample(&m).speed_std_mps.is_nan());
    }
}
