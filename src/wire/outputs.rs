//! The pipeline's outputs as the messages the node publishes: one definition for the node and
//! for `navc replay --out-bag`, so a replay's bag is what the node would have sent.
//!
//! Frames (REP-105, docs/ros.md "/tf and frames"): `/nav/odometry`'s pose and `/tf`'s
//! `map_frame → base_link_frame` are the corrected navigation in a local ENU frame whose origin
//! is the first corrected fix since the start or the estimator's last restart (robot_localization's
//! single global estimator publishing its world frame). With an `odom_frame`, `/tf` carries
//! `map_frame → odom_frame` (the correction: where the continuous frame has drifted to) and
//! `odom_frame → base_link_frame` (the corrected velocity integrated, so continuous: the fixes'
//! corrections of position land in `map → odom`, not in the robot's odometry).

use super::convert::{corrected_fix_msg, corrected_msg, estimate_msg, mode_name, odometry_msg, transform_msg};
use super::msg::{CorrectedNavigation, ErrorEstimate, Log, NavSatFix, Odometry, Quaternion, TFMessage};
use crate::fusion::{CorrectedNav, Level, Output};
use crate::params::settings::NodeSettings;

/// `/tf`'s history depth: tf2_ros's TransformBroadcaster (reliable, volatile, keep-last 100).
pub const TF_QOS_DEPTH: u32 = 100;

/// One message from one output.
#[derive(Clone, Debug, PartialEq)]
#[allow(clippy::large_enum_variant)] // one at a time, moved on at once: boxing would only add an allocation
pub enum OutMsg {
    Corrected(CorrectedNavigation),
    Odometry(Odometry),
    /// `/nav/fix`: the corrected position.
    Fix(NavSatFix),
    /// `/tf`.
    Tf(TFMessage),
    Estimate(ErrorEstimate),
    /// A line for `/rosout` (`Log::INFO` or `Log::WARN`).
    Log {
        level: u8,
        text: String,
    },
}

/// What `/tf` carries and how often.
#[derive(Clone, Debug, PartialEq)]
pub struct TfSettings {
    pub publish: bool,
    /// 0 = every corrected sample.
    pub rate_hz: f64,
    pub map_frame: String,
    /// Empty = no odom frame (`map → base_link`).
    pub odom_frame: String,
    pub base_link_frame: String,
}

impl TfSettings {
    pub fn of(s: &NodeSettings) -> Self {
        TfSettings {
            publish: s.publish_tf,
            rate_hz: s.tf_rate_hz,
            map_frame: s.map_frame.clone(),
            odom_frame: s.odom_frame.clone(),
            base_link_frame: s.base_link_frame.clone(),
        }
    }
}

/// At most one event per `period_s` of stamps (0: every one), on a steady grid: an event a
/// hair early by floating point still counts; after a gap the grid restarts.
#[derive(Clone, Debug, Default)]
struct RateLimit {
    period_s: f64,
    next_s: Option<f64>,
}

impl RateLimit {
    fn due(&mut self, t_s: f64) -> bool {
        if self.period_s <= 0.0 {
            return true;
        }
        let p = self.period_s;
        match self.next_s {
            // within the period since the last event: not yet
            Some(next) if t_s < next - 1e-6 * p && t_s >= next - p => false,
            Some(next) if t_s >= next - 1e-6 * p && t_s < next + p => {
                self.next_s = Some(next + p);
                true
            }
            // the first, after a gap of more than a period, or time gone back: a new grid
            _ => {
                self.next_s = Some(t_s + p);
                true
            }
        }
    }
}

/// The continuous `odom` frame: the corrected horizontal velocity integrated (trapezoid) from
/// the first corrected fix, where it starts equal to `map`; height as `map`'s.
#[derive(Clone, Copy, Debug)]
struct Odom {
    t_s: f64,
    vel_en_mps: [f64; 2],
    en_m: [f64; 2],
}

/// Outputs → messages, keeping the odometry's origin: the first corrected fix since the start
/// or the estimator's last restart.
#[derive(Clone, Debug)]
pub struct OutputMessages {
    pub frame_id: String,
    pub child_frame_id: String,
    /// Name of the INS topic, for the restart's log line.
    pub ins_topic: String,
    pub tf: TfSettings,
    r_earth_m: f64,
    origin: Option<(f64, f64, f64)>,
    odom: Option<Odom>,
    tf_rate: RateLimit,
    /// Corrected samples whose /tf and /nav/fix were left out for a value that is not finite.
    pub not_finite: u64,
}

impl OutputMessages {
    /// As the node with settings `s` publishes.
    pub fn for_node(s: &NodeSettings, ins_topic: &str) -> Self {
        let tf = TfSettings::of(s);
        let period_s = if tf.rate_hz > 0.0 { 1.0 / tf.rate_hz } else { 0.0 };
        OutputMessages {
            frame_id: s.frame_id.clone(),
            child_frame_id: s.child_frame_id.clone(),
            ins_topic: ins_topic.into(),
            tf,
            r_earth_m: crate::model::PlatformParams::default().earth_radius_m,
            origin: None,
            odom: None,
            tf_rate: RateLimit { period_s, next_s: None },
            not_finite: 0,
        }
    }

    /// The messages of one output, in publishing order.
    pub fn messages(&mut self, o: &Output, mut out: impl FnMut(OutMsg)) {
        match o {
            Output::Corrected(c) => {
                out(OutMsg::Corrected(corrected_msg(c, &self.frame_id)));
                let origin = *self.origin.get_or_insert((c.lat_rad, c.lon_rad, c.alt_m));
                let odometry = odometry_msg(c, origin, self.r_earth_m, &self.frame_id, &self.child_frame_id);
                let tf = self.transforms(c, &odometry);
                let fix = corrected_fix_msg(c, &self.child_frame_id);
                out(OutMsg::Odometry(odometry));
                let finite = fix.position_covariance.iter().chain([&fix.latitude, &fix.longitude, &fix.altitude]).all(|v| v.is_finite());
                match tf {
                    Some(tf) if finite => {
                        out(OutMsg::Fix(fix));
                        if let Some(tf) = tf {
                            out(OutMsg::Tf(tf));
                        }
                    }
                    _ => {
                        self.not_finite += 1;
                        if self.not_finite == 1 {
                            let text =
                                format!("/tf and /nav/fix: a corrected sample at t = {:.3} s is not finite: left out (counted)", c.t_s);
                            out(OutMsg::Log { level: Log::WARN, text })
                        }
                    }
                }
            }
            Output::Estimate(e) => out(OutMsg::Estimate(estimate_msg(e, &self.frame_id))),
            Output::Mode { t_s, mode, reason } => {
                out(OutMsg::Log { level: Log::INFO, text: format!("mode → {} at t = {t_s:.3} s: {reason}", mode_name(*mode)) })
            }
            Output::Reset { t_s, reason } => {
                self.origin = None;
                self.odom = None;
                self.tf_rate.next_s = None;
                out(OutMsg::Log { level: Log::WARN, text: format!("{}: {reason} (t = {t_s:.3} s)", self.ins_topic) });
            }
            Output::Notice { level, text, .. } => {
                out(OutMsg::Log { level: if *level == Level::Warn { Log::WARN } else { Log::INFO }, text: text.clone() })
            }
        }
    }

    /// `/tf` for one corrected sample: `Some(None)` when none is due (rate limit, `publish_tf`
    /// false), `None` when a value is not finite (never published). The odom frame integrates
    /// every sample, due or not.
    fn transforms(&mut self, c: &CorrectedNav, odometry: &Odometry) -> Option<Option<TFMessage>> {
        let p = odometry.pose.pose.position;
        let q = odometry.pose.pose.orientation;
        let map_pos = [p.x, p.y, p.z];
        let odom_en = self.integrate_odom(c, [p.x, p.y]);
        let finite = map_pos.iter().chain(&odom_en).chain(&[q.x, q.y, q.z, q.w]).all(|v| v.is_finite());
        if !finite {
            return None;
        }
        if !self.tf.publish || !self.tf_rate.due(c.t_s) {
            return Some(None);
        }
        let tf = &self.tf;
        let transforms = if tf.odom_frame.is_empty() {
            vec![transform_msg(c.t_s, &tf.map_frame, &tf.base_link_frame, map_pos, q)]
        } else {
            let map_from_odom = [map_pos[0] - odom_en[0], map_pos[1] - odom_en[1], 0.0];
            vec![
                transform_msg(c.t_s, &tf.map_frame, &tf.odom_frame, map_from_odom, Quaternion::default()),
                transform_msg(c.t_s, &tf.odom_frame, &tf.base_link_frame, [odom_en[0], odom_en[1], map_pos[2]], q),
            ]
        };
        Some(Some(TFMessage { transforms }))
    }

    /// The odom frame's east/north at `c` (starting at `map_en`, the sample's map position).
    fn integrate_odom(&mut self, c: &CorrectedNav, map_en: [f64; 2]) -> [f64; 2] {
        let v = [c.vel_enu_mps[0], c.vel_enu_mps[1]];
        let next = match self.odom {
            Some(o) if c.t_s > o.t_s && (c.t_s - o.t_s).is_finite() => {
                let dt = c.t_s - o.t_s;
                let en_m = std::array::from_fn(|i| o.en_m[i] + 0.5 * (o.vel_en_mps[i] + v[i]) * dt);
                Odom { t_s: c.t_s, vel_en_mps: v, en_m }
            }
            Some(o) => Odom { vel_en_mps: v, ..o },
            None => Odom { t_s: c.t_s, vel_en_mps: v, en_m: map_en },
        };
        // a non-finite sample does not poison the frame for the rest of the flight
        if next.en_m.iter().chain(&next.vel_en_mps).all(|x| x.is_finite()) {
            self.odom = Some(next);
        }
        next.en_m
    }
}

#[cfg(test)]
mod tests {
    //! issue 23, item 3: /tf and /nav/fix from the corrected navigation.
    use super::*;
    use crate::fusion::Mode;
    use crate::wire::msg::NavSatStatus;
    use std::f64::consts::{FRAC_1_SQRT_2, FRAC_PI_2, PI};

    const R: f64 = 6_371_000.0;

    fn nav(t_s: f64, lat_rad: f64, lon_rad: f64, alt_m: f64, yaw_rad: f64) -> CorrectedNav {
        let mut pose_covariance = [[0.0; 5]; 5];
        for (i, v) in [9.0, 16.0, 1e-8, 2e-8, 1e-6].into_iter().enumerate() {
            pose_covariance[i][i] = v;
        }
        (pose_covariance[0][1], pose_covariance[1][0]) = (2.5, 2.5);
        CorrectedNav {
            t_s,
            mode: Mode::Gnss,
            lat_rad,
            lon_rad,
            alt_m,
            vel_enu_mps: [0.0; 3],
            roll_rad: 0.0,
            pitch_rad: 0.0,
            yaw_rad,
            vel_std_mps: [0.1, 0.1],
            pos_std_m: [3.0, 4.0],
            att_std_rad: [1e-4, 1.4e-4, 1e-3],
            pose_covariance,
            vel_covariance_m2ps2: [[0.01, 0.0], [0.0, 0.01]],
        }
    }

    fn settings(f: impl FnOnce(&mut NodeSettings)) -> OutputMessages {
        let mut s = NodeSettings::default();
        f(&mut s);
        let mut m = OutputMessages::for_node(&s, "/ins/solution");
        m.r_earth_m = R;
        m
    }

    fn run(m: &mut OutputMessages, navs: &[CorrectedNav]) -> Vec<OutMsg> {
        let mut out = Vec::new();
        for c in navs {
            m.messages(&Output::Corrected(c.clone()), |x| out.push(x));
        }
        out
    }

    fn tfs(out: &[OutMsg]) -> Vec<&TFMessage> {
        out.iter().filter_map(|m| if let OutMsg::Tf(t) = m { Some(t) } else { None }).collect()
    }

    fn fixes(out: &[OutMsg]) -> Vec<&NavSatFix> {
        out.iter().filter_map(|m| if let OutMsg::Fix(f) = m { Some(f) } else { None }).collect()
    }

    fn norm(q: &Quaternion) -> f64 {
        (q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w).sqrt()
    }

    #[test]
    fn map_to_base_link_is_the_enu_offset_from_the_first_fix_and_the_heading_at_every_latitude() {
        for lat_deg in [-80.0f64, -35.0, 0.0, 45.0, 60.0, 89.0] {
            let (lat0, lon0) = (lat_deg.to_radians(), 0.3);
            // 500 m east, 1000 m north, 20 m up, heading north (yaw 90°: REP-103, from east)
            let there = nav(1.0, lat0 + 1000.0 / R, lon0 + 500.0 / (R * lat0.cos()), 120.0, FRAC_PI_2);
            let mut m = settings(|_| {});
            let out = run(&mut m, &[nav(0.0, lat0, lon0, 100.0, 0.0), there]);
            let t = &tfs(&out)[1].transforms[0];
            assert_eq!((t.header.frame_id.as_str(), t.child_frame_id.as_str()), ("map", "base_link"));
            let v = t.transform.translation;
            assert!((v.x - 500.0).abs() < 1e-6 && (v.y - 1000.0).abs() < 1e-6 && (v.z - 20.0).abs() < 1e-9, "{lat_deg}°: {v:?}");
            let q = t.transform.rotation;
            assert!(
                q.x.abs() < 1e-15 && q.y.abs() < 1e-15 && (q.z - FRAC_1_SQRT_2).abs() < 1e-15 && (q.w - FRAC_1_SQRT_2).abs() < 1e-15,
                "{q:?}"
            );
            assert!((norm(&q) - 1.0).abs() < 1e-15);
            assert_eq!((t.header.stamp.sec, t.header.stamp.nanosec), (1, 0));
            // the transform is the odometry's pose, exactly
            let Some(OutMsg::Odometry(o)) = out.iter().rfind(|m| matches!(m, OutMsg::Odometry(_))) else { panic!() };
            assert_eq!((o.pose.pose.position.x, o.pose.pose.position.y, o.pose.pose.orientation), (v.x, v.y, q));
        }
    }

    #[test]
    fn a_rotation_of_roll_pitch_and_yaw_is_a_unit_quaternion_of_the_zyx_angles() {
        let mut c = nav(0.0, 0.5, 0.1, 0.0, -2.5);
        (c.roll_rad, c.pitch_rad) = (0.3, -0.2);
        let out = run(&mut settings(|_| {}), &[c]);
        let q = tfs(&out)[0].transforms[0].transform.rotation;
        assert!((norm(&q) - 1.0).abs() < 1e-15);
        // closed form: q = qz(yaw) · qy(pitch) · qx(roll)
        let mul = |a: [f64; 4], b: [f64; 4]| {
            let ([aw, ax, ay, az], [bw, bx, by, bz]) = (a, b);
            [
                aw * bw - ax * bx - ay * by - az * bz,
                aw * bx + ax * bw + ay * bz - az * by,
                aw * by - ax * bz + ay * bw + az * bx,
                aw * bz + ax * by - ay * bx + az * bw,
            ]
        };
        let h = |a: f64| (0.5 * a).sin_cos();
        let ((sr, cr), (sp, cp), (sy, cy)) = (h(0.3), h(-0.2), h(-2.5));
        let w = mul(mul([cy, 0.0, 0.0, sy], [cp, 0.0, sp, 0.0]), [cr, sr, 0.0, 0.0]);
        for (got, want) in [q.w, q.x, q.y, q.z].into_iter().zip(w) {
            assert!((got - want).abs() < 1e-15, "{q:?} vs {w:?}");
        }
    }

    #[test]
    fn crossing_the_date_line_is_a_small_step_east_not_a_jump_around_the_earth() {
        let lat0 = -35f64.to_radians();
        let lon0 = PI - 1e-5; // 179.99943° E
        let east = -PI + 1e-5; // 179.99943° W: 2e-5 rad further east
        let mut m = settings(|_| {});
        let out = run(&mut m, &[nav(0.0, lat0, lon0, 0.0, 0.0), nav(1.0, lat0, east, 0.0, 0.0)]);
        let v = tfs(&out)[1].transforms[0].transform.translation;
        let want = 2e-5 * R * lat0.cos();
        assert!((v.x - want).abs() < 1e-6 && v.y.abs() < 1e-9, "{v:?} (want {want} m east)");
        let f = fixes(&out);
        assert!((f[0].longitude - lon0.to_degrees()).abs() < 1e-12 && (f[1].longitude - east.to_degrees()).abs() < 1e-12);
        assert!(f.iter().all(|f| (-180.0..180.0).contains(&f.longitude)));
    }

    #[test]
    fn the_fix_carries_the_filters_position_covariance_in_enu_with_its_cross_term() {
        let c = nav(3.25, 0.9, -1.2, 350.0, 0.4);
        let out = run(&mut settings(|_| {}), std::slice::from_ref(&c));
        let f = fixes(&out)[0];
        assert_eq!(f.position_covariance, [9.0, 2.5, 0.0, 2.5, 16.0, 0.0, 0.0, 0.0, crate::wire::convert::UNKNOWN_VARIANCE]);
        assert_eq!(f.position_covariance_type, NavSatFix::COVARIANCE_TYPE_KNOWN);
        assert_eq!((f.status.status, f.status.service), (NavSatStatus::STATUS_FIX, NavSatStatus::SERVICE_GPS));
        assert_eq!((f.latitude, f.longitude, f.altitude), (0.9f64.to_degrees(), (-1.2f64).to_degrees(), 350.0));
        assert_eq!(f.header.frame_id, "base_link");
        // the odometry's pose covariance: the same block, z unknown, the attitude block after it
        let Some(OutMsg::Odometry(o)) = out.iter().find(|m| matches!(m, OutMsg::Odometry(_))) else { panic!() };
        let p = &o.pose.covariance.0;
        assert_eq!((p[0], p[1], p[6], p[7], p[14], p[21], p[28], p[35]), (9.0, 2.5, 2.5, 16.0, 1e6, 1e-8, 2e-8, 1e-6));
        let diss_only = CorrectedNav { mode: Mode::Diss, ..c };
        assert_eq!(fixes(&run(&mut settings(|_| {}), &[diss_only]))[0].status.service, 0, "no GNSS fused: no GNSS service");
    }

    /// 100 Hz of corrected samples over 1 s (stamps with the floating-point error of i·0.01).
    fn second_at_100_hz() -> Vec<CorrectedNav> {
        (0..100).map(|i| nav(10.0 + i as f64 * 0.01, 0.5, 0.1, 0.0, 0.0)).collect()
    }

    #[test]
    fn tf_rate_hz_limits_the_transforms_on_a_steady_grid_and_zero_sends_every_sample() {
        let out = run(&mut settings(|s| s.tf_rate_hz = 10.0), &second_at_100_hz());
        let stamps: Vec<f64> = tfs(&out).iter().map(|t| t.transforms[0].header.stamp.as_secs_f64()).collect();
        assert_eq!(stamps.len(), 10, "{stamps:?}");
        assert!(stamps.windows(2).all(|w| (w[1] - w[0] - 0.1).abs() < 1e-6), "{stamps:?}");
        assert_eq!(fixes(&out).len(), 100, "/nav/fix is not rate limited");
        assert_eq!(tfs(&run(&mut settings(|s| s.tf_rate_hz = 0.0), &second_at_100_hz())).len(), 100);
        assert_eq!(tfs(&run(&mut settings(|s| s.tf_rate_hz = 1000.0), &second_at_100_hz())).len(), 100, "faster than the input: every one");
        // after a restart the grid starts again at the next sample
        let mut m = settings(|s| s.tf_rate_hz = 10.0);
        run(&mut m, &second_at_100_hz()[..3]);
        m.messages(&Output::Reset { t_s: 10.02, reason: "test".into() }, |_| {});
        assert_eq!(tfs(&run(&mut m, &second_at_100_hz()[3..4])).len(), 1);
    }

    #[test]
    fn publish_tf_false_sends_no_transform_and_the_fix_still() {
        let out = run(&mut settings(|s| s.publish_tf = false), &second_at_100_hz());
        assert!(tfs(&out).is_empty());
        assert_eq!(fixes(&out).len(), 100);
    }

    #[test]
    fn a_sample_that_is_not_finite_is_never_published_on_tf_or_the_fix_and_is_counted() {
        let mut m = settings(|_| {});
        let mut bad = nav(0.01, 0.5, 0.1, 0.0, f64::NAN);
        let mut out = run(&mut m, &[nav(0.0, 0.5, 0.1, 0.0, 0.0), bad.clone()]);
        bad.yaw_rad = 0.0;
        bad.pose_covariance[0][0] = f64::INFINITY;
        out.extend(run(&mut m, &[bad, nav(0.03, 0.5, 0.1, 0.0, 0.0)]));
        assert_eq!((tfs(&out).len(), fixes(&out).len(), m.not_finite), (2, 2, 2));
        let warns = out.iter().filter(|m| matches!(m, OutMsg::Log { level, .. } if *level == Log::WARN)).count();
        assert_eq!(warns, 1, "warned once");
        for t in tfs(&out) {
            let v = t.transforms[0].transform;
            assert!([v.translation.x, v.translation.y, v.translation.z, v.rotation.x, v.rotation.w].iter().all(|x| x.is_finite()));
        }
    }

    #[test]
    fn with_an_odom_frame_the_chain_composes_to_the_map_pose_and_odom_is_continuous() {
        let mut m = settings(|s| s.odom_frame = "odom".into());
        let lat0 = 0.7;
        let north = |n_m: f64| lat0 + n_m / R;
        // northbound at 50 m/s; at t = 2 a position correction moves the map pose 30 m north
        let mk = |t: f64, n_m: f64| CorrectedNav { vel_enu_mps: [0.0, 50.0, 0.0], ..nav(t, north(n_m), 0.2, 10.0, FRAC_PI_2) };
        let out = run(&mut m, &[mk(0.0, 0.0), mk(1.0, 50.0), mk(2.0, 130.0)]);
        let t = tfs(&out);
        assert_eq!(t.len(), 3);
        for (k, msg) in t.iter().enumerate() {
            let [mo, ob] = &msg.transforms[..] else { panic!("two transforms") };
            assert_eq!((mo.header.frame_id.as_str(), mo.child_frame_id.as_str()), ("map", "odom"));
            assert_eq!((ob.header.frame_id.as_str(), ob.child_frame_id.as_str()), ("odom", "base_link"));
            assert_eq!(mo.transform.rotation, Quaternion::default());
            // the odom frame moved 50 m a second, whatever the corrections did
            assert!((ob.transform.translation.y - 50.0 * k as f64).abs() < 1e-6, "{k}: {:?}", ob.transform.translation);
            let map_n = [0.0, 50.0, 130.0][k];
            assert!((mo.transform.translation.y + ob.transform.translation.y - map_n).abs() < 1e-6);
            assert_eq!(ob.transform.translation.z, 0.0);
        }
        let [mo, _] = &t[2].transforms[..] else { panic!() };
        assert!((mo.transform.translation.y - 30.0).abs() < 1e-6, "the correction lands in map → odom");
    }
}
