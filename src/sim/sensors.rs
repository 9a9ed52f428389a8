//! External sensors of the simulator: DISS, GNSS velocity, the optional GNSS fix and the pick-off
//! of the gyro precession angles.
//!
//! All SI (m, s, rad, m/s), ENU, yaw per REP-103 (0 = east, counter-clockwise). Times are the
//! simulator's time base (the truth's `t_s`); dropout and outage intervals are in that base too.
//!
//! Models:
//!
//! - **DISS** (Doppler ground speed and drift angle). The body x-axis points along the horizontal
//!   *air* velocity `v_air = v_ground − wind` ([`body_yaw_rad`]). Ground speed
//!   `V = |v_ground,horizontal|`, measured `(1 + k)·V + n_V` with `k` the scale-factor error,
//!   `k(t) = scale_factor_error + scale_factor_ramp_per_s·t` at the sample's stamp `t`;
//!   drift angle `β = wrap(track − body yaw)`, track = `atan2(v_N, v_E)`, measured
//!   `wrap(β + n_β)`, wrapped to (−π, π]. So the ground velocity is recovered from a heading ψ as
//!   `(1 + k)V·(cos(ψ + β), sin(ψ + β))` ([`DissSample::velocity_enu_mps`]).
//! - **GNSS velocity**: the true ENU velocity plus white noise per axis. A sample is *measured* at
//!   time `t`, stamped `t + stamp_delay` (0 by default: the stamp is the measurement time; a
//!   receiver with a fixed latency its stamps do not show otherwise) and becomes *available*
//!   `latency` after its stamp; it is queued and returned by the first tick with time ≥ its
//!   stamp plus `latency`. Outages act on the measurement time: nothing is measured inside an
//!   outage, while samples measured just before it are still delivered (late) during it.
//! - **GNSS fix** (NavSatFix-like): latitude/longitude/altitude with white north/east/up noise in
//!   metres converted on the sphere of radius `R + alt` (`R` = 6.371e6 m): `Δφ = n_N/(R + h)`,
//!   `Δλ = n_E/((R + h) cos φ)`, `Δh = n_U`; the ENU position covariance is row-major, m², with
//!   NavSatFix's `COVARIANCE_TYPE_DIAGONAL_KNOWN` (2). Longitude is wrapped to [−π, π), as
//!   the truth's is.
//! - **Pick-off** of the precession angles δ, λ, ϑ: white noise added, then rounded to the nearest
//!   multiple of the quantum ([`PickoffParams::apply`]).
//!
//! Schedule (exact and deterministic): the n-th sample of a sensor of rate `f` is due at
//! `t0 + n/f`, computed from an integer counter (never accumulated). A truth tick at time `t`
//! takes the due sample when `t ≥ due − SCHEDULE_TOLERANCE_S`; when the tick is within
//! [`SCHEDULE_TOLERANCE_S`] (1 µs) of the due time the stamp is the due time itself (so a truth
//! rate that is a multiple of the sensor rate gives stamps exactly `t0 + n/f`, even when the
//! truth clock is accumulated in floating point), otherwise — truth rate not a multiple — the
//! stamp is the truth tick's time (the first tick at or after the due time). At most one sample
//! per sensor per tick: due times a coarse tick jumped over are skipped. The measured value is
//! always the truth of the tick that took it. Dropouts/outages are half-open `[start, end)` and
//! are tested against the stamp; a slot that falls in one is consumed without a sample and draws
//! no noise.
//!
//! Noise comes from the `rng` handed to [`Sensors::tick`] in a fixed order per tick — DISS (speed,
//! drift), GNSS velocity (E, N, U), GNSS fix (N, E, U) — and only for samples actually produced,
//! so a run is reproducible from its seed and configuration.

use super::trajectory::TruthSample;
use crate::model::EARTH_RADIUS_M;
use crate::stats::standard_normal as normal;
use rand::Rng;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;
use std::f64::consts::PI;
use thiserror::Error;

/// A truth tick within this distance of a due sample time counts as that time, s.
pub const SCHEDULE_TOLERANCE_S: f64 = 1e-6;
/// Largest |time| accepted (t0 and truth ticks), s (≈ 31 years).
pub const MAX_ABS_TIME_S: f64 = 1e9;
/// Largest |latitude| accepted from the truth, rad (89°).
pub const MAX_ABS_LAT_RAD: f64 = 89.0 * PI / 180.0;
/// Below this horizontal air speed the body heading falls back to the truth's yaw, m/s.
pub const MIN_AIRSPEED_MPS: f64 = 1e-3;
/// Longest flight the DISS scale-factor ramp is validated over, s (48 h, the longest scenario
/// `duration_s` accepted): |k(t)| ≤ 0.5 for 0 ≤ t ≤ this is required of the parameters, and a
/// truth tick later than this with a non-zero ramp is refused.
pub const MAX_RAMP_SPAN_S: f64 = 48.0 * 3600.0;
/// NavSatFix `COVARIANCE_TYPE_DIAGONAL_KNOWN`.
pub const COVARIANCE_TYPE_DIAGONAL_KNOWN: u8 = 2;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum SensorError {
    /// A configuration value; `key` is its full path, e.g. `sensors.gnss_velocity.rate_hz`.
    #[error("sensor parameter `{key}` = {value} is invalid: {why}")]
    BadParameter { key: String, value: f64, why: String },
    /// A truth sample handed to [`Sensors::tick`]; the sensors' state is left unchanged.
    #[error("truth input `{key}` = {value} is invalid: {why}")]
    BadTruth { key: &'static str, value: f64, why: &'static str },
}

fn join(prefix: &str, name: &str) -> String {
    if prefix.is_empty() {
        name.to_string()
    } else {
        format!("{prefix}.{name}")
    }
}

fn bad(key: String, value: f64, why: impl Into<String>) -> Result<(), SensorError> {
    Err(SensorError::BadParameter { key, value, why: why.into() })
}

fn non_negative(prefix: &str, name: &str, v: f64) -> Result<(), SensorError> {
    if !(v.is_finite() && v >= 0.0) {
        return bad(join(prefix, name), v, "must be finite and ≥ 0");
    }
    Ok(())
}

fn in_range(prefix: &str, name: &str, v: f64, lo: f64, lo_inclusive: bool, hi: f64) -> Result<(), SensorError> {
    let lo_ok = if lo_inclusive { v >= lo } else { v > lo };
    if !(v.is_finite() && lo_ok && v <= hi) {
        let open = if lo_inclusive { "[" } else { "(" };
        return bad(join(prefix, name), v, format!("must be finite and in {open}{lo}, {hi}]"));
    }
    Ok(())
}

fn validate_intervals(prefix: &str, name: &str, intervals: &[Interval]) -> Result<(), SensorError> {
    for (i, iv) in intervals.iter().enumerate() {
        iv.validate(&join(prefix, &format!("{name}[{i}]")))?;
    }
    Ok(())
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// Wraps an angle to (−π, π] — the drift angle's documented range; longitudes use
/// `measure::wrap_pi`, [−π, π).
pub fn wrap_pi_inclusive(x: f64) -> f64 {
    let y = x.rem_euclid(2.0 * PI);
    if y > PI {
        y - 2.0 * PI
    } else {
        y
    }
}

fn wrap_2pi(x: f64) -> f64 {
    let y = x.rem_euclid(2.0 * PI);
    if y >= 2.0 * PI {
        0.0
    } else {
        y
    }
}

/// A half-open time interval `[start_s, end_s)`, s, in the simulator's time base.
/// Both fields are required; finite, `0 ≤ start_s < end_s`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Interval {
    pub start_s: f64,
    pub end_s: f64,
}

impl Interval {
    /// `start_s ≤ t < end_s`.
    pub fn contains(&self, t_s: f64) -> bool {
        self.start_s <= t_s && t_s < self.end_s
    }

    /// `prefix` is the interval's own path, e.g. `sensors.diss.dropouts[0]`.
    pub fn validate(&self, prefix: &str) -> Result<(), SensorError> {
        non_negative(prefix, "start_s", self.start_s)?;
        if !(self.end_s.is_finite() && self.end_s > self.start_s) {
            return bad(join(prefix, "end_s"), self.end_s, format!("must be finite and > start_s ({})", self.start_s));
        }
        Ok(())
    }
}

fn in_any(intervals: &[Interval], t_s: f64) -> bool {
    intervals.iter().any(|iv| iv.contains(t_s))
}

/// DISS (Doppler ground speed and drift angle meter), `sensors.diss`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DissParams {
    /// Default true.
    pub enabled: bool,
    /// Sample rate, Hz, in (0, 1000]. Default 10.
    pub rate_hz: f64,
    /// White noise on the ground speed, m/s, ≥ 0. Default 0.1.
    pub speed_noise_std_mps: f64,
    /// White noise on the drift angle, rad, in [0, π]. Default 1e-3.
    pub drift_angle_noise_std_rad: f64,
    /// Fractional scale-factor error k: measured speed = (1 + k)·true speed + noise; |k| ≤ 0.5.
    /// Default 1e-3.
    pub scale_factor_error: f64,
    /// Drift of the scale-factor error: k(t) = scale_factor_error + scale_factor_ramp_per_s·t,
    /// t the stamp in the simulator's time base (the flight starts at 0), 1/s. Finite, and such
    /// that |k(t)| ≤ 0.5 for t in [0, 48 h] (refused otherwise). Default 0 (then left out of the
    /// serialised form, so logs of scenarios without it are as before).
    #[serde(skip_serializing_if = "is_zero")]
    pub scale_factor_ramp_per_s: f64,
    /// No sample is stamped inside these intervals. Default none.
    pub dropouts: Vec<Interval>,
}

impl Default for DissParams {
    fn default() -> Self {
        DissParams {
            enabled: true,
            rate_hz: 10.0,
            speed_noise_std_mps: 0.1,
            drift_angle_noise_std_rad: 1e-3,
            scale_factor_error: 1e-3,
            scale_factor_ramp_per_s: 0.0,
            dropouts: Vec::new(),
        }
    }
}

impl DissParams {
    /// `prefix` is this struct's path, e.g. `sensors.diss`.
    pub fn validate(&self, prefix: &str) -> Result<(), SensorError> {
        in_range(prefix, "rate_hz", self.rate_hz, 0.0, false, 1000.0)?;
        non_negative(prefix, "speed_noise_std_mps", self.speed_noise_std_mps)?;
        in_range(prefix, "drift_angle_noise_std_rad", self.drift_angle_noise_std_rad, 0.0, true, PI)?;
        if !(self.scale_factor_error.is_finite() && self.scale_factor_error.abs() <= 0.5) {
            return bad(join(prefix, "scale_factor_error"), self.scale_factor_error, "must be finite and in [-0.5, 0.5]");
        }
        let ramp = self.scale_factor_ramp_per_s;
        if !ramp.is_finite() {
            return bad(join(prefix, "scale_factor_ramp_per_s"), ramp, "must be finite");
        }
        let k_end = self.scale_factor_error + ramp * MAX_RAMP_SPAN_S;
        if !(k_end.abs() <= 0.5) {
            return bad(
                join(prefix, "scale_factor_ramp_per_s"),
                ramp,
                format!(
                    "takes the scale-factor error k = scale_factor_error + ramp·t to {k_end} at t = {MAX_RAMP_SPAN_S} s (48 h); |k| must stay ≤ 0.5"
                ),
            );
        }
        validate_intervals(prefix, "dropouts", &self.dropouts)
    }

    /// The scale-factor error k at `t_s` (simulator time): exactly `scale_factor_error` with no
    /// ramp.
    pub fn scale_factor_at(&self, t_s: f64) -> f64 {
        if self.scale_factor_ramp_per_s == 0.0 {
            self.scale_factor_error
        } else {
            self.scale_factor_error + self.scale_factor_ramp_per_s * t_s
        }
    }
}

/// GNSS velocity (ENU), `sensors.gnss_velocity`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GnssVelocityParams {
    /// Default true.
    pub enabled: bool,
    /// Sample rate, Hz, in [1, 10]. Default 5.
    pub rate_hz: f64,
    /// White noise per axis (east, north, up), m/s, ≥ 0. Default [0.05, 0.05, 0.1].
    pub noise_std_mps: [f64; 3],
    /// Delay from the stamp to availability, s, in [0, 1]. Default 0.1.
    pub latency_s: f64,
    /// A receiver's fixed latency its stamps do not show: a sample measured at `t` is stamped
    /// `t + stamp_delay_s` (and available `latency_s` after that), s, in [0, 1]. What the node's
    /// `filter.gnss_velocity.delay_s` takes off again. Default 0.
    pub stamp_delay_s: f64,
    /// No sample is measured inside these intervals. Default none.
    pub outages: Vec<Interval>,
}

impl Default for GnssVelocityParams {
    fn default() -> Self {
        GnssVelocityParams {
            enabled: true,
            rate_hz: 5.0,
            noise_std_mps: [0.05, 0.05, 0.1],
            latency_s: 0.1,
            stamp_delay_s: 0.0,
            outages: Vec::new(),
        }
    }
}

impl GnssVelocityParams {
    /// `prefix` is this struct's path, e.g. `sensors.gnss_velocity`.
    pub fn validate(&self, prefix: &str) -> Result<(), SensorError> {
        in_range(prefix, "rate_hz", self.rate_hz, 1.0, true, 10.0)?;
        for (i, &v) in self.noise_std_mps.iter().enumerate() {
            non_negative(prefix, &format!("noise_std_mps[{i}]"), v)?;
        }
        in_range(prefix, "latency_s", self.latency_s, 0.0, true, 1.0)?;
        in_range(prefix, "stamp_delay_s", self.stamp_delay_s, 0.0, true, 1.0)?;
        validate_intervals(prefix, "outages", &self.outages)
    }
}

/// Optional GNSS position fix (NavSatFix-like), `sensors.gnss_fix`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GnssFixParams {
    /// Default false.
    pub enabled: bool,
    /// Sample rate, Hz, in (0, 10]. Default 1.
    pub rate_hz: f64,
    /// White noise per horizontal axis (north, east), m, ≥ 0. Default 2.
    pub horizontal_std_m: f64,
    /// White noise on the altitude, m, ≥ 0. Default 4.
    pub vertical_std_m: f64,
    /// No fix is stamped inside these intervals. Default none.
    pub outages: Vec<Interval>,
}

impl Default for GnssFixParams {
    fn default() -> Self {
        GnssFixParams { enabled: false, rate_hz: 1.0, horizontal_std_m: 2.0, vertical_std_m: 4.0, outages: Vec::new() }
    }
}

impl GnssFixParams {
    /// `prefix` is this struct's path, e.g. `sensors.gnss_fix`.
    pub fn validate(&self, prefix: &str) -> Result<(), SensorError> {
        in_range(prefix, "rate_hz", self.rate_hz, 0.0, false, 10.0)?;
        non_negative(prefix, "horizontal_std_m", self.horizontal_std_m)?;
        non_negative(prefix, "vertical_std_m", self.vertical_std_m)?;
        validate_intervals(prefix, "outages", &self.outages)
    }
}

/// Pick-off of the precession angles δ, λ, ϑ, `sensors.pickoff`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PickoffParams {
    /// White noise per angle, rad, ≥ 0. Default 1e-6.
    pub noise_std_rad: f64,
    /// Quantisation step, rad, ≥ 0 (0 = none). Default 1e-7.
    pub quantum_rad: f64,
    /// A platform motion the pick-offs see that is *not* INS error (e.g. a stabilisation-loop
    /// error): amplitude per gyro axis of a sine added to the angles the gyros see, rad (finite).
    /// Default [0, 0, 0] (the seed's assertion: the pick-offs see exactly the INS angle errors).
    pub stabilisation_error_rad: [f64; 3],
    /// Period of that sine, s (> 0). Default 600.
    pub stabilisation_error_period_s: f64,
}

impl Default for PickoffParams {
    fn default() -> Self {
        PickoffParams { noise_std_rad: 1e-6, quantum_rad: 1e-7, stabilisation_error_rad: [0.0; 3], stabilisation_error_period_s: 600.0 }
    }
}

impl PickoffParams {
    /// `prefix` is this struct's path, e.g. `sensors.pickoff`.
    pub fn validate(&self, prefix: &str) -> Result<(), SensorError> {
        non_negative(prefix, "noise_std_rad", self.noise_std_rad)?;
        for (i, a) in self.stabilisation_error_rad.iter().enumerate() {
            if !a.is_finite() {
                return Err(SensorError::BadParameter {
                    key: format!("{}.stabilisation_error_rad[{i}]", prefix),
                    value: *a,
                    why: "must be finite".into(),
                });
            }
        }
        in_range(prefix, "stabilisation_error_period_s", self.stabilisation_error_period_s, 0.0, false, 1e7)?;
        non_negative(prefix, "quantum_rad", self.quantum_rad)
    }

    /// Measured angles: `angles + noise`, then rounded to the nearest multiple of the quantum
    /// (halves away from zero). Draws three normals (in order δ, λ, ϑ) even when the noise is 0.
    /// Non-finite input gives non-finite output (no panic).
    pub fn apply<R: Rng + ?Sized>(&self, angles_rad: [f64; 3], rng: &mut R) -> [f64; 3] {
        let q = self.quantum_rad;
        std::array::from_fn(|i| {
            let x = angles_rad[i] + self.noise_std_rad * normal(rng);
            if q > 0.0 {
                (x / q).round() * q
            } else {
                x
            }
        })
    }
}

/// All external sensors (`sensors:` in a scenario).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorParams {
    /// Horizontal wind (east, north), m/s, finite. It sets the body heading (along the air
    /// velocity) and hence the DISS drift angle. Default [0, 0].
    pub wind_enu_mps: [f64; 2],
    pub diss: DissParams,
    pub gnss_velocity: GnssVelocityParams,
    pub gnss_fix: GnssFixParams,
    pub pickoff: PickoffParams,
}

impl Default for SensorParams {
    fn default() -> Self {
        SensorParams {
            wind_enu_mps: [0.0; 2],
            diss: DissParams::default(),
            gnss_velocity: GnssVelocityParams::default(),
            gnss_fix: GnssFixParams::default(),
            pickoff: PickoffParams::default(),
        }
    }
}

impl SensorParams {
    /// `prefix` is this struct's path, normally `sensors`; every sub-struct is checked (enabled
    /// or not).
    pub fn validate(&self, prefix: &str) -> Result<(), SensorError> {
        for (i, &w) in self.wind_enu_mps.iter().enumerate() {
            if !w.is_finite() {
                return bad(join(prefix, &format!("wind_enu_mps[{i}]")), w, "must be finite");
            }
        }
        self.diss.validate(&join(prefix, "diss"))?;
        self.gnss_velocity.validate(&join(prefix, "gnss_velocity"))?;
        self.gnss_fix.validate(&join(prefix, "gnss_fix"))?;
        self.pickoff.validate(&join(prefix, "pickoff"))
    }
}

/// Body heading (REP-103 yaw, [0, 2π)): the direction of the horizontal air velocity
/// `v_ground − wind`. Falls back to the truth's yaw when the air speed is below
/// [`MIN_AIRSPEED_MPS`]. With no wind it equals the truth's yaw (track) for a moving aircraft.
pub fn body_yaw_rad(truth: &TruthSample, wind_enu_mps: [f64; 2]) -> f64 {
    let (ax, ay) = (truth.vel_enu_mps[0] - wind_enu_mps[0], truth.vel_enu_mps[1] - wind_enu_mps[1]);
    if ax.hypot(ay) < MIN_AIRSPEED_MPS {
        return wrap_2pi(truth.yaw_rad);
    }
    wrap_2pi(ay.atan2(ax))
}

/// True drift angle: ground track − body heading, wrapped to (−π, π], rad.
pub fn drift_angle_rad(truth: &TruthSample, wind_enu_mps: [f64; 2]) -> f64 {
    let track = truth.vel_enu_mps[1].atan2(truth.vel_enu_mps[0]);
    wrap_pi_inclusive(track - body_yaw_rad(truth, wind_enu_mps))
}

pub use crate::measure::{DissSample, GnssFixSample, GnssVelocitySample};

/// A GNSS velocity sample with the time it becomes available (`stamp_s + latency_s`): the
/// simulator's release schedule, not part of the measurement (the pipeline never sees it).
/// Serialised flat (`stamp_s`, …, `available_s`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct LatentGnssVelocity {
    #[serde(flatten)]
    pub sample: GnssVelocitySample,
    pub available_s: f64,
}

impl std::ops::Deref for LatentGnssVelocity {
    type Target = GnssVelocitySample;
    fn deref(&self) -> &GnssVelocitySample {
        &self.sample
    }
}

/// Any sensor output; serialised with a `sensor` tag (`diss`, `gnss_velocity`, `gnss_fix`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "sensor", rename_all = "snake_case")]
pub enum SensorSample {
    Diss(DissSample),
    GnssVelocity(LatentGnssVelocity),
    GnssFix(GnssFixSample),
}

impl SensorSample {
    /// Measurement time, s.
    pub fn stamp_s(&self) -> f64 {
        match self {
            SensorSample::Diss(s) => s.stamp_s,
            SensorSample::GnssVelocity(s) => s.stamp_s,
            SensorSample::GnssFix(s) => s.stamp_s,
        }
    }
}

/// Due times `t0 + n/rate` from an integer counter.
#[derive(Clone, Debug)]
struct Schedule {
    t0_s: f64,
    rate_hz: f64,
    next: u64,
}

impl Schedule {
    fn new(t0_s: f64, rate_hz: f64) -> Self {
        Schedule { t0_s, rate_hz, next: 0 }
    }

    fn due(&self, n: u64) -> f64 {
        self.t0_s + n as f64 / self.rate_hz
    }

    /// The stamp of the sample this tick takes, if one is due; advances past the tick.
    fn poll(&mut self, t_s: f64) -> Option<f64> {
        let due = self.due(self.next);
        if !(t_s >= due - SCHEDULE_TOLERANCE_S) {
            return None;
        }
        let stamp = if t_s <= due + SCHEDULE_TOLERANCE_S { due } else { t_s };
        // the first slot strictly after this tick (slots jumped over are skipped)
        let horizon = t_s + SCHEDULE_TOLERANCE_S;
        let floor = ((horizon - self.t0_s) * self.rate_hz).floor();
        let first = self.next.saturating_add(1);
        let mut n = if floor.is_finite() && floor >= 0.0 { (floor as u64).saturating_add(1).max(first) } else { first };
        while n > first && self.due(n - 1) > horizon {
            n -= 1;
        }
        while n < u64::MAX && self.due(n) <= horizon {
            n += 1;
        }
        self.next = n;
        Some(stamp)
    }
}

/// The sensors, driven once per truth tick.
#[derive(Clone, Debug)]
pub struct Sensors {
    params: SensorParams,
    diss: Schedule,
    gnss_velocity: Schedule,
    gnss_fix: Schedule,
    pending: VecDeque<LatentGnssVelocity>,
    last_t_s: Option<f64>,
}

impl Sensors {
    /// Validates `params` (key prefix `sensors`); the first sample of every sensor is due at
    /// `t0_s`.
    pub fn new(params: SensorParams, t0_s: f64) -> Result<Self, SensorError> {
        params.validate("sensors")?;
        if !(t0_s.is_finite() && t0_s.abs() <= MAX_ABS_TIME_S) {
            return Err(SensorError::BadParameter {
                key: "t0_s".into(),
                value: t0_s,
                why: format!("must be finite, |t0| ≤ {MAX_ABS_TIME_S} s"),
            });
        }
        Ok(Sensors {
            diss: Schedule::new(t0_s, params.diss.rate_hz),
            gnss_velocity: Schedule::new(t0_s, params.gnss_velocity.rate_hz),
            gnss_fix: Schedule::new(t0_s, params.gnss_fix.rate_hz),
            params,
            pending: VecDeque::new(),
            last_t_s: None,
        })
    }

    pub fn params(&self) -> &SensorParams {
        &self.params
    }

    /// Body heading under the configured wind ([`body_yaw_rad`]).
    pub fn body_yaw_rad(&self, truth: &TruthSample) -> f64 {
        body_yaw_rad(truth, self.params.wind_enu_mps)
    }

    /// The platform motion the pick-offs see beyond the INS angle errors at `t_s`, rad.
    pub fn stabilisation_error_rad(&self, t_s: f64) -> [f64; 3] {
        let p = &self.params.pickoff;
        let s = (2.0 * PI * t_s / p.stabilisation_error_period_s).sin();
        p.stabilisation_error_rad.map(|a| a * s)
    }

    /// Pick-off of the precession angles δ, λ, ϑ ([`PickoffParams::apply`]).
    pub fn pickoff<R: Rng + ?Sized>(&mut self, angles_rad: [f64; 3], rng: &mut R) -> [f64; 3] {
        self.params.pickoff.apply(angles_rad, rng)
    }

    /// GNSS velocity samples measured but not yet available.
    pub fn pending_gnss_velocity(&self) -> usize {
        self.pending.len()
    }

    fn check_truth(&self, s: &TruthSample) -> Result<(), SensorError> {
        let bad_truth = |key, value, why| Err(SensorError::BadTruth { key, value, why });
        if !(s.t_s.is_finite() && s.t_s.abs() <= MAX_ABS_TIME_S) {
            return bad_truth("t_s", s.t_s, "must be finite, |t| ≤ 1e9 s");
        }
        if let Some(last) = self.last_t_s {
            if s.t_s < last {
                return bad_truth("t_s", s.t_s, "time went backwards");
            }
        }
        let d = &self.params.diss;
        if d.enabled && d.scale_factor_ramp_per_s != 0.0 && !(s.t_s >= 0.0 && s.t_s <= MAX_RAMP_SPAN_S) {
            return bad_truth("t_s", s.t_s, "outside [0, 48 h], where the DISS scale-factor ramp is validated (|k| ≤ 0.5)");
        }
        if !(s.lat_rad.is_finite() && s.lat_rad.abs() <= MAX_ABS_LAT_RAD) {
            return bad_truth("lat_rad", s.lat_rad, "must be finite, |lat| ≤ 89°");
        }
        for (key, v) in [("lon_rad", s.lon_rad), ("alt_m", s.alt_m), ("yaw_rad", s.yaw_rad)] {
            if !v.is_finite() {
                return bad_truth(key, v, "must be finite");
            }
        }
        for (key, v) in [("vel_enu_mps[0]", s.vel_enu_mps[0]), ("vel_enu_mps[1]", s.vel_enu_mps[1]), ("vel_enu_mps[2]", s.vel_enu_mps[2])] {
            if !v.is_finite() {
                return bad_truth(key, v, "must be finite");
            }
        }
        Ok(())
    }

    /// Call once per truth tick, in time order. Returns every sample that became available at
    /// this tick, in the order DISS, GNSS velocity (by stamp), GNSS fix. A bad truth sample is
    /// a typed error and leaves the sensors as they were.
    pub fn tick<R: Rng + ?Sized>(&mut self, truth: &TruthSample, rng: &mut R) -> Result<Vec<SensorSample>, SensorError> {
        self.check_truth(truth)?;
        let t = truth.t_s;
        self.last_t_s = Some(t);
        let mut out = Vec::new();
        let p = &self.params;

        if p.diss.enabled {
            if let Some(stamp) = self.diss.poll(t) {
                if !in_any(&p.diss.dropouts, stamp) {
                    let d = &p.diss;
                    let speed = truth.vel_enu_mps[0].hypot(truth.vel_enu_mps[1]);
                    let drift = drift_angle_rad(truth, p.wind_enu_mps);
                    let n_speed = normal(rng);
                    let n_drift = normal(rng);
                    out.push(SensorSample::Diss(DissSample {
                        stamp_s: stamp,
                        ground_speed_mps: (1.0 + d.scale_factor_at(stamp)) * speed + d.speed_noise_std_mps * n_speed,
                        drift_angle_rad: wrap_pi_inclusive(drift + d.drift_angle_noise_std_rad * n_drift),
                        speed_std_mps: d.speed_noise_std_mps,
                        drift_angle_std_rad: d.drift_angle_noise_std_rad,
                    }));
                }
            }
        }

        if p.gnss_velocity.enabled {
            let g = &p.gnss_velocity;
            if let Some(stamp) = self.gnss_velocity.poll(t) {
                if !in_any(&g.outages, stamp) {
                    let sd = g.noise_std_mps;
                    let vel = std::array::from_fn(|i| truth.vel_enu_mps[i] + sd[i] * normal(rng));
                    let mut cov = [0.0; 9];
                    for i in 0..3 {
                        cov[4 * i] = sd[i] * sd[i];
                    }
                    // (the measurement is of the tick's truth; only its stamp is late)
                    let stamped = if g.stamp_delay_s == 0.0 { stamp } else { stamp + g.stamp_delay_s };
                    self.pending.push_back(LatentGnssVelocity {
                        sample: GnssVelocitySample { stamp_s: stamped, vel_enu_mps: vel, covariance_m2ps2: cov },
                        available_s: stamped + g.latency_s,
                    });
                }
            }
        }
        while let Some(front) = self.pending.front() {
            if t >= front.available_s - SCHEDULE_TOLERANCE_S {
                out.extend(self.pending.pop_front().map(SensorSample::GnssVelocity));
            } else {
                break;
            }
        }

        if p.gnss_fix.enabled {
            let f = &p.gnss_fix;
            if let Some(stamp) = self.gnss_fix.poll(t) {
                if !in_any(&f.outages, stamp) {
                    let (h, v) = (f.horizontal_std_m, f.vertical_std_m);
                    let n_north = h * normal(rng);
                    let n_east = h * normal(rng);
                    let n_up = v * normal(rng);
                    let r = EARTH_RADIUS_M + truth.alt_m;
                    let mut cov = [0.0; 9];
                    cov[0] = h * h;
                    cov[4] = h * h;
                    cov[8] = v * v;
                    out.push(SensorSample::GnssFix(GnssFixSample {
                        stamp_s: stamp,
                        lat_rad: truth.lat_rad + n_north / r,
                        lon_rad: crate::measure::wrap_pi(truth.lon_rad + n_east / (r * truth.lat_rad.cos())),
                        alt_m: truth.alt_m + n_up,
                        position_covariance_m2: cov,
                        position_covariance_type: COVARIANCE_TYPE_DIAGONAL_KNOWN,
                    }));
                }
            }
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stats::chi2_quantile;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// Two-sided 99.9 % standard-normal quantile.
    const Z999: f64 = 3.290_526_731_491_926;

    fn rng() -> ChaCha8Rng {
        ChaCha8Rng::seed_from_u64(7)
    }

    /// Level flight at `speed` along `yaw` (REP-103), at 55.75° N, 5 km.
    fn level(t_s: f64, yaw: f64, speed: f64) -> TruthSample {
        TruthSample {
            t_s,
            lat_rad: 55.75f64.to_radians(),
            lon_rad: 37.6f64.to_radians(),
            alt_m: 5000.0,
            vel_enu_mps: [speed * yaw.cos(), speed * yaw.sin(), 0.0],
            accel_enu_mps2: [0.0; 3],
            specific_force_enu_mps2: [0.0, 0.0, 9.81],
            roll_rad: 0.0,
            pitch_rad: 0.0,
            yaw_rad: yaw.rem_euclid(2.0 * PI),
            trihedron_rate_rps: [0.0; 3],
            load_factor: 1.0,
        }
    }

    fn only(diss: bool, gv: bool, fix: bool) -> SensorParams {
        let mut p = SensorParams::default();
        p.diss.enabled = diss;
        p.gnss_velocity.enabled = gv;
        p.gnss_fix.enabled = fix;
        p
    }

    /// Runs `n` truth ticks at `dt` (times k·dt) and collects (tick time, sample).
    fn run(p: SensorParams, t0: f64, dt: f64, n: usize, truth: impl Fn(f64) -> TruthSample) -> Vec<(f64, SensorSample)> {
        run_seed(p, t0, dt, n, 7, truth)
    }

    fn run_seed(p: SensorParams, t0: f64, dt: f64, n: usize, seed: u64, truth: impl Fn(f64) -> TruthSample) -> Vec<(f64, SensorSample)> {
        let mut s = Sensors::new(p, t0).unwrap();
        let mut r = ChaCha8Rng::seed_from_u64(seed);
        let mut out = Vec::new();
        for k in 0..n {
            let t = k as f64 * dt;
            for x in s.tick(&truth(t), &mut r).unwrap() {
                out.push((t, x));
            }
        }
        out
    }

    fn stamps(v: &[(f64, SensorSample)]) -> Vec<f64> {
        v.iter().map(|(_, s)| s.stamp_s()).collect()
    }

    /// Sample mean within z·σ/√N of `mean` and sample variance within the 99.9 % chi-square band
    /// of σ². Returns (mean, std).
    fn check_stats(name: &str, xs: &[f64], mean: f64, std: f64) -> (f64, f64) {
        let n = xs.len() as f64;
        let m = xs.iter().sum::<f64>() / n;
        let s2 = xs.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (n - 1.0);
        let dof = n - 1.0;
        let (lo, hi) = (chi2_quantile(0.0005, dof) / dof * std * std, chi2_quantile(0.9995, dof) / dof * std * std);
        let half = Z999 * std / n.sqrt();
        eprintln!(
            "{name}: N {n}, mean {m:.6e} (expect {mean:.6e} ± {half:.2e}), std {:.6e} (expect {std:.3e}, band [{:.6e}, {:.6e}])",
            s2.sqrt(),
            lo.sqrt(),
            hi.sqrt()
        );
        assert!((m - mean).abs() <= half, "{name}: mean {m} vs {mean} ± {half}");
        assert!(s2 >= lo && s2 <= hi, "{name}: variance {s2} outside [{lo}, {hi}]");
        (m, s2.sqrt())
    }

    const N_STATS: usize = 20_000;

    #[test]
    fn diss_noise_statistics() {
        let mut p = only(true, false, false);
        p.diss.scale_factor_error = 0.0;
        let out = run(p, 0.0, 0.1, N_STATS, |t| level(t, 0.7, 200.0));
        assert_eq!(out.len(), N_STATS);
        let (v, d): (Vec<f64>, Vec<f64>) = out
            .iter()
            .map(|(_, s)| match s {
                SensorSample::Diss(d) => (d.ground_speed_mps, d.drift_angle_rad),
                _ => panic!("only DISS"),
            })
            .unzip();
        check_stats("DISS speed", &v, 200.0, 0.1);
        check_stats("DISS drift", &d, 0.0, 1e-3);
    }

    #[test]
    fn diss_scale_factor_shows_in_the_mean_speed() {
        let p = only(true, false, false); // default k = 1e-3
        let out = run_seed(p, 0.0, 0.1, N_STATS, 11, |t| level(t, 2.0, 200.0));
        let v: Vec<f64> = out.iter().map(|(_, s)| if let SensorSample::Diss(d) = s { d.ground_speed_mps } else { panic!() }).collect();
        let (m, _) = check_stats("DISS speed, k = 1e-3", &v, 200.2, 0.1);
        let half = Z999 * 0.1 / (v.len() as f64).sqrt();
        assert!((m - 200.0).abs() > 50.0 * half, "the scale factor is visible: {m}");
    }

    /// Issue 11: k(t) = scale_factor_error + scale_factor_ramp_per_s·t at the stamp, exactly
    /// (noise off); the ramp's bound and the 48 h span are refused with the key named.
    #[test]
    fn diss_scale_factor_ramp_is_linear_in_the_stamp() {
        let mut p = only(true, false, false);
        p.diss.speed_noise_std_mps = 0.0;
        p.diss.scale_factor_error = 2e-3;
        p.diss.scale_factor_ramp_per_s = 1e-6;
        let out = run(p.clone(), 0.0, 0.1, 40_000, |t| level(t, 0.4, 200.0));
        assert_eq!(out.len(), 40_000);
        for (_, s) in &out {
            let SensorSample::Diss(d) = s else { panic!("only DISS") };
            let want = (1.0 + 2e-3 + 1e-6 * d.stamp_s) * 200.0;
            assert!((d.ground_speed_mps - want).abs() < 1e-9, "{}: {} vs {want}", d.stamp_s, d.ground_speed_mps);
        }
        let SensorSample::Diss(last) = out.last().unwrap().1 else { panic!() };
        assert!((last.ground_speed_mps - 200.0 * (1.0 + 2e-3 + 3.9999e-3)).abs() < 1e-9);
        // same draws as without the ramp: only the mean moves
        let flat =
            run(SensorParams { diss: DissParams { scale_factor_ramp_per_s: 0.0, ..p.diss.clone() }, ..p.clone() }, 0.0, 0.1, 100, |t| {
                level(t, 0.4, 200.0)
            });
        assert_eq!(stamps(&flat), stamps(&out[..100]));
        // zero ramp: k is the constant's bits
        assert_eq!(DissParams::default().scale_factor_at(1e5), DissParams::default().scale_factor_error);
        // |k| ≤ 0.5 over 48 h or refused, naming the key; not finite refused
        let max = (0.5 - 2e-3) / MAX_RAMP_SPAN_S;
        assert!(DissParams { scale_factor_ramp_per_s: max * 0.999, ..p.diss.clone() }.validate("sensors.diss").is_ok());
        for ramp in [max * 1.001, -(0.5 + 2e-3) / MAX_RAMP_SPAN_S * 1.001, f64::NAN, f64::INFINITY] {
            let e = DissParams { scale_factor_ramp_per_s: ramp, ..p.diss.clone() }.validate("sensors.diss").unwrap_err().to_string();
            assert!(e.contains("`sensors.diss.scale_factor_ramp_per_s`"), "{e}");
        }
        // a tick past the validated span is refused (typed), not clamped
        let mut s = Sensors::new(p.clone(), 0.0).unwrap();
        let e = s.tick(&level(MAX_RAMP_SPAN_S + 1.0, 0.4, 200.0), &mut rng()).unwrap_err();
        assert!(matches!(e, SensorError::BadTruth { key: "t_s", .. }), "{e}");
        // zero ramp left out of the serialised form (logs unchanged), a set one round-trips
        assert!(!serde_json::to_string(&DissParams::default()).unwrap().contains("ramp"));
        let back: DissParams = serde_yaml_ng::from_str(&serde_yaml_ng::to_string(&p.diss).unwrap()).unwrap();
        assert_eq!(back, p.diss);
    }

    #[test]
    fn drift_angle_with_crosswind_is_geometric() {
        let mut p = only(true, false, false);
        p.diss.speed_noise_std_mps = 0.0;
        p.diss.drift_angle_noise_std_rad = 0.0;
        p.diss.scale_factor_error = 0.0;
        // (track yaw, ground speed, wind)
        let cases = [
            (0.0, 200.0, [0.0, 20.0]),
            (1.0, 200.0, [15.0, -25.0]),
            (-2.5, 150.0, [-30.0, 10.0]),
            (PI - 0.005, 200.0, [0.0, 12.0]), // track just below π, heading just above −π: wraps
            (0.3, 200.0, [0.0, 0.0]),
        ];
        for (yaw, speed, wind) in cases {
            p.wind_enu_mps = wind;
            let truth = level(0.0, yaw, speed);
            let out = Sensors::new(p.clone(), 0.0).unwrap().tick(&truth, &mut rng()).unwrap();
            let SensorSample::Diss(d) = out[0] else { panic!() };
            // independent geometry: the signed angle from the air velocity to the ground velocity
            let g = [truth.vel_enu_mps[0], truth.vel_enu_mps[1]];
            let a = [g[0] - wind[0], g[1] - wind[1]];
            let expect = (a[0] * g[1] - a[1] * g[0]).atan2(a[0] * g[0] + a[1] * g[1]);
            eprintln!("yaw {yaw}, wind {wind:?}: drift {} rad, geometric {expect} rad", d.drift_angle_rad);
            assert!((d.drift_angle_rad - expect).abs() < 1e-12, "{} vs {expect}", d.drift_angle_rad);
            assert!(d.drift_angle_rad > -PI && d.drift_angle_rad <= PI);
            assert!((d.ground_speed_mps - speed).abs() < 1e-9);
            let heading = body_yaw_rad(&truth, wind);
            assert!((0.0..2.0 * PI).contains(&heading));
            let v = d.velocity_enu_mps(heading);
            assert!((v[0] - g[0]).abs() < 1e-9 && (v[1] - g[1]).abs() < 1e-9, "{v:?} vs {g:?}");
        }
        // a 20 m/s crosswind from the left at 200 m/s east: drift = atan(0.1)
        p.wind_enu_mps = [0.0, 20.0];
        let truth = level(0.0, 0.0, 200.0);
        assert!((drift_angle_rad(&truth, p.wind_enu_mps) - 0.1f64.atan()).abs() < 1e-15);
        // no wind: the body heading is the truth's yaw
        let truth = level(0.0, 4.0, 200.0);
        assert!((body_yaw_rad(&truth, [0.0, 0.0]) - truth.yaw_rad).abs() < 1e-12);
        // hovering in the wind's speed: falls back to the truth's yaw, no NaN
        let truth = level(0.0, 1.0, 10.0);
        let w = [truth.vel_enu_mps[0], truth.vel_enu_mps[1]];
        assert_eq!(body_yaw_rad(&truth, w), truth.yaw_rad);
    }

    #[test]
    fn gnss_velocity_noise_statistics() {
        let mut p = only(false, true, false);
        p.gnss_velocity.rate_hz = 10.0;
        let out = run_seed(p, 0.0, 0.1, N_STATS + 1, 12, |t| level(t, 1.2, 200.0));
        assert_eq!(out.len(), N_STATS, "the last tick's sample is still in the latency queue");
        let truth = level(0.0, 1.2, 200.0).vel_enu_mps;
        for (i, sd) in [0.05, 0.05, 0.1].into_iter().enumerate() {
            let x: Vec<f64> =
                out.iter().map(|(_, s)| if let SensorSample::GnssVelocity(g) = s { g.vel_enu_mps[i] } else { panic!() }).collect();
            check_stats(&format!("GNSS velocity axis {i}"), &x, truth[i], sd);
        }
        let SensorSample::GnssVelocity(g) = out[0].1 else { panic!() };
        let v = |x: f64| x * x;
        assert_eq!(g.covariance_m2ps2, [v(0.05), 0.0, 0.0, 0.0, v(0.05), 0.0, 0.0, 0.0, v(0.1)]);
    }

    #[test]
    fn gnss_fix_noise_statistics() {
        let mut p = only(false, false, true);
        p.gnss_fix.rate_hz = 10.0;
        let out = run_seed(p, 0.0, 0.1, N_STATS, 13, |t| level(t, 0.0, 200.0));
        assert_eq!(out.len(), N_STATS);
        let truth = level(0.0, 0.0, 200.0);
        let r = EARTH_RADIUS_M + truth.alt_m;
        let mut enu = [Vec::new(), Vec::new(), Vec::new()];
        for (_, s) in &out {
            let SensorSample::GnssFix(f) = s else { panic!() };
            enu[0].push((f.lon_rad - truth.lon_rad) * r * truth.lat_rad.cos());
            enu[1].push((f.lat_rad - truth.lat_rad) * r);
            enu[2].push(f.alt_m - truth.alt_m);
            assert_eq!(f.position_covariance_m2, [4.0, 0.0, 0.0, 0.0, 4.0, 0.0, 0.0, 0.0, 16.0]);
            assert_eq!(f.position_covariance_type, 2);
        }
        check_stats("GNSS fix east (m)", &enu[0], 0.0, 2.0);
        check_stats("GNSS fix north (m)", &enu[1], 0.0, 2.0);
        check_stats("GNSS fix up (m)", &enu[2], 0.0, 4.0);
    }

    #[test]
    fn pickoff_noise_and_quantisation() {
        let truth = [1.2e-2, -5.3e-3, 2.1e-3];
        let mut s = Sensors::new(
            SensorParams { pickoff: PickoffParams { noise_std_rad: 1e-6, quantum_rad: 0.0, ..Default::default() }, ..Default::default() },
            0.0,
        )
        .unwrap();
        let mut r = ChaCha8Rng::seed_from_u64(14);
        let outs: Vec<[f64; 3]> = (0..N_STATS).map(|_| s.pickoff(truth, &mut r)).collect();
        for i in 0..3 {
            let x: Vec<f64> = outs.iter().map(|o| o[i]).collect();
            check_stats(&format!("pick-off angle {i}"), &x, truth[i], 1e-6);
        }
        // default quantum 1e-7 with noise: every output an integer multiple of the quantum
        let p = PickoffParams::default();
        let mut quantised_values = std::collections::BTreeSet::new();
        for _ in 0..N_STATS {
            for y in p.apply(truth, &mut r) {
                let k = y / p.quantum_rad;
                assert!((k - k.round()).abs() < 1e-6, "{y} is not a multiple of {}", p.quantum_rad);
                quantised_values.insert(k.round() as i64);
            }
        }
        assert!(quantised_values.len() > 100, "noise spans many quanta");
        // no noise: rounds to the nearest quantum
        let q = PickoffParams { noise_std_rad: 0.0, quantum_rad: 1e-7, ..Default::default() };
        let y = q.apply([1.234_567_89e-3, -1.234_567_89e-3, 0.4e-7], &mut r);
        assert!((y[0] - 12_346e-7).abs() < 1e-18 && (y[1] + 12_346e-7).abs() < 1e-18 && y[2] == 0.0, "{y:?}");
        for (yi, xi) in y.iter().zip([1.234_567_89e-3, -1.234_567_89e-3, 0.4e-7]) {
            assert!((yi - xi).abs() <= 0.5e-7 + 1e-18);
        }
        // neither: pass-through
        let ideal = PickoffParams { noise_std_rad: 0.0, quantum_rad: 0.0, ..Default::default() };
        assert_eq!(ideal.apply(truth, &mut r), truth);
    }

    /// Accumulated truth clock (t += dt), as `Trajectory::step` produces it.
    fn run_accumulated(p: SensorParams, dt: f64, n: usize) -> Vec<(f64, SensorSample)> {
        let mut s = Sensors::new(p, 0.0).unwrap();
        let mut r = rng();
        let (mut t, mut out) = (0.0, Vec::new());
        for _ in 0..n {
            for x in s.tick(&level(t, 0.5, 200.0), &mut r).unwrap() {
                out.push((t, x));
            }
            t += dt;
        }
        out
    }

    #[test]
    fn dropouts_and_outages_are_exact() {
        let mut p = only(true, true, true);
        p.diss.dropouts = vec![Interval { start_s: 2.0, end_s: 3.0 }, Interval { start_s: 5.05, end_s: 6.05 }];
        p.gnss_velocity.rate_hz = 10.0;
        p.gnss_velocity.latency_s = 0.0;
        p.gnss_velocity.outages = vec![Interval { start_s: 4.0, end_s: 4.5 }];
        p.gnss_fix.rate_hz = 2.0;
        p.gnss_fix.outages = vec![Interval { start_s: 3.0, end_s: 5.0 }];
        // 100 Hz truth with an accumulated clock: stamps still land on the exact schedule
        let out = run_accumulated(p, 0.01, 1001);
        let of = |f: fn(&SensorSample) -> bool| -> Vec<f64> { out.iter().filter(|(_, s)| f(s)).map(|(_, s)| s.stamp_s()).collect() };
        let diss = of(|s| matches!(s, SensorSample::Diss(_)));
        let gv = of(|s| matches!(s, SensorSample::GnssVelocity(_)));
        let fix = of(|s| matches!(s, SensorSample::GnssFix(_)));
        let grid = |rate: f64, n: u64| (0..n).map(move |k| k as f64 / rate);
        let expect_diss: Vec<f64> = grid(10.0, 101).filter(|t| !(2.0..3.0).contains(t) && !(5.05..6.05).contains(t)).collect();
        assert_eq!(diss, expect_diss);
        for t in [1.9, 3.0, 5.0, 6.1] {
            assert!(diss.contains(&t), "DISS sample right outside a dropout at {t}");
        }
        for t in [2.0, 2.9, 5.1, 6.0] {
            assert!(!diss.contains(&t), "no DISS sample inside a dropout at {t}");
        }
        let expect_gv: Vec<f64> = grid(10.0, 101).filter(|t| !(4.0..4.5).contains(t)).collect();
        assert_eq!(gv, expect_gv);
        assert!(gv.contains(&3.9) && gv.contains(&4.5) && !gv.contains(&4.0) && !gv.contains(&4.4));
        assert_eq!(fix, vec![0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 5.0, 5.5, 6.0, 6.5, 7.0, 7.5, 8.0, 8.5, 9.0, 9.5, 10.0]);
        eprintln!("DISS {} samples, GNSS velocity {}, fix {} over 10 s", diss.len(), gv.len(), fix.len());
    }

    #[test]
    fn gnss_latency_is_exact() {
        let mut p = only(false, true, false);
        for (rate, latency) in [(5.0, 0.25), (10.0, 1.0), (1.0, 0.0), (4.0, 0.1)] {
            p.gnss_velocity.rate_hz = rate;
            p.gnss_velocity.latency_s = latency;
            p.gnss_velocity.outages = vec![Interval { start_s: 3.0, end_s: 4.0 }];
            let out = run(p.clone(), 0.0, 0.01, 1001, |t| level(t, 0.0, 200.0));
            assert!(!out.is_empty());
            let mut last = f64::NEG_INFINITY;
            for (tick, s) in &out {
                let SensorSample::GnssVelocity(g) = s else { panic!() };
                assert!((g.available_s - g.stamp_s - latency).abs() < 1e-12, "latency {}", g.available_s - g.stamp_s);
                assert!(*tick >= g.available_s - SCHEDULE_TOLERANCE_S && *tick < g.available_s + 0.01, "released at {tick}: {g:?}");
                assert!(g.stamp_s > last, "in stamp order");
                last = g.stamp_s;
            }
            if latency >= 1.0 / rate {
                // measured before the outage, delivered during it
                assert!(out.iter().any(|(tick, s)| (3.0..4.0).contains(tick) && s.stamp_s() < 3.0), "rate {rate} latency {latency}");
            }
            assert!(out.iter().all(|(_, s)| !(3.0..4.0).contains(&s.stamp_s())));
        }
    }

    /// The documented rule: due times t0 + k/rate; the first tick (times j·dt) at or after each,
    /// stamped with the due time when within the tolerance, otherwise with the tick's time.
    fn expected_stamps(t0: f64, rate: f64, dt: f64, n_ticks: usize) -> Vec<f64> {
        let ticks: Vec<f64> = (0..n_ticks).map(|j| j as f64 * dt).collect();
        let mut out = Vec::new();
        for k in 0.. {
            let due = t0 + k as f64 / rate;
            let Some(&tick) = ticks.iter().find(|&&t| t >= due - SCHEDULE_TOLERANCE_S) else { break };
            out.push(if tick <= due + SCHEDULE_TOLERANCE_S { due } else { tick });
        }
        out
    }

    #[test]
    fn rates_are_exact() {
        let mut p = only(true, true, true);
        p.gnss_velocity.latency_s = 0.0;
        let t0 = 0.5;
        let mut exact = 0;
        for rate in 1..=10 {
            let rate = rate as f64;
            p.gnss_velocity.rate_hz = rate;
            p.diss.rate_hz = rate * 5.0;
            p.gnss_fix.rate_hz = rate;
            let out = run(p.clone(), t0, 0.01, 2001, |t| level(t, 0.0, 200.0));
            for (kind, r) in [("diss", 5.0 * rate), ("gnss_velocity", rate), ("gnss_fix", rate)] {
                let st: Vec<f64> =
                    out.iter().filter(|(_, s)| serde_json::to_value(s).unwrap()["sensor"] == kind).map(|(_, s)| s.stamp_s()).collect();
                assert_eq!(st, expected_stamps(t0, r, 0.01, 2001), "{kind} at {r} Hz");
                assert_eq!(st.len(), ((20.0 - t0) * r).floor() as usize + 1, "{kind} at {r} Hz");
                if (100.0 / r).fract() == 0.0 {
                    // truth rate a multiple of the sensor rate: exactly t0 + k/rate, every 1/rate
                    exact += 1;
                    for (k, &t) in st.iter().enumerate() {
                        assert_eq!(t, t0 + k as f64 / r, "{kind} at {r} Hz: sample {k}");
                    }
                    for w in st.windows(2) {
                        assert!((w[1] - w[0] - 1.0 / r).abs() < 1e-12, "{kind} at {r} Hz: {w:?}");
                    }
                } else {
                    // otherwise the first tick at or after the due time: never early, < one tick late
                    for (k, &t) in st.iter().enumerate() {
                        let due = t0 + k as f64 / r;
                        assert!(t >= due - SCHEDULE_TOLERANCE_S && t < due + 0.01, "{kind} at {r} Hz: sample {k} at {t}");
                    }
                }
            }
        }
        assert_eq!(exact, 15); // 1, 2, 4, 5, 10 Hz for both GNSS, 5·(those) for DISS
                               // truth at 30 Hz, GNSS at 4 Hz
        p = only(false, true, false);
        p.gnss_velocity.rate_hz = 4.0;
        p.gnss_velocity.latency_s = 0.0;
        let out = run(p, 0.0, 1.0 / 30.0, 301, |t| level(t, 0.0, 200.0));
        assert_eq!(stamps(&out), expected_stamps(0.0, 4.0, 1.0 / 30.0, 301));
        assert_eq!(out.len(), 41);
        // truth slower than the sensor (1 Hz vs 5 Hz): one sample per tick, none duplicated
        let mut p = only(false, true, false);
        p.gnss_velocity.latency_s = 0.0;
        let out = run(p, 0.0, 1.0, 10, |t| level(t, 0.0, 200.0));
        assert_eq!(stamps(&out), (0..10).map(|k| k as f64).collect::<Vec<_>>());
    }

    #[test]
    fn same_seed_same_samples() {
        let p = SensorParams { gnss_fix: GnssFixParams { enabled: true, ..Default::default() }, ..Default::default() };
        let a = serde_json::to_string(&run(p.clone(), 0.0, 0.01, 500, |t| level(t, 0.3, 200.0))).unwrap();
        let b = serde_json::to_string(&run(p, 0.0, 0.01, 500, |t| level(t, 0.3, 200.0))).unwrap();
        assert_eq!(a, b);
        assert!(a.contains("\"sensor\":\"gnss_fix\"") && a.contains("\"available_s\""));
    }

    #[test]
    fn yaml_defaults_and_unknown_keys() {
        let p: SensorParams =
            serde_yaml_ng::from_str("gnss_velocity:\n  rate_hz: 2\n  outages: [{start_s: 1, end_s: 2}]\nwind_enu_mps: [3, -4]\n").unwrap();
        assert_eq!(p.gnss_velocity.rate_hz, 2.0);
        assert_eq!(p.gnss_velocity.latency_s, 0.1);
        assert_eq!(p.gnss_velocity.outages, vec![Interval { start_s: 1.0, end_s: 2.0 }]);
        assert_eq!(p.diss, DissParams::default());
        assert!(!p.gnss_fix.enabled);
        assert!(serde_yaml_ng::from_str::<SensorParams>("diss:\n  rate: 5\n").is_err());
        assert!(serde_yaml_ng::from_str::<SensorParams>("diss:\n  dropouts: [{start_s: 1}]\n").is_err());
        let back: SensorParams = serde_yaml_ng::from_str(&serde_yaml_ng::to_string(&p).unwrap()).unwrap();
        assert_eq!(back, p);
    }

    #[test]
    fn bad_parameters_name_their_key() {
        fn with(f: impl FnOnce(&mut SensorParams)) -> String {
            let mut p = SensorParams::default();
            f(&mut p);
            Sensors::new(p, 0.0).unwrap_err().to_string()
        }
        let cases: Vec<(String, &str)> = vec![
            (with(|p| p.gnss_velocity.rate_hz = 0.0), "sensors.gnss_velocity.rate_hz"),
            (with(|p| p.gnss_velocity.rate_hz = 11.0), "sensors.gnss_velocity.rate_hz"),
            (with(|p| p.gnss_velocity.rate_hz = f64::NAN), "sensors.gnss_velocity.rate_hz"),
            (with(|p| p.gnss_velocity.noise_std_mps[1] = f64::NAN), "sensors.gnss_velocity.noise_std_mps[1]"),
            (with(|p| p.gnss_velocity.latency_s = 1.5), "sensors.gnss_velocity.latency_s"),
            (
                with(|p| p.gnss_velocity.outages = vec![Interval { start_s: 0.0, end_s: 1.0 }, Interval { start_s: 5.0, end_s: 4.0 }]),
                "sensors.gnss_velocity.outages[1].end_s",
            ),
            (with(|p| p.diss.rate_hz = 0.0), "sensors.diss.rate_hz"),
            (with(|p| p.diss.speed_noise_std_mps = -0.1), "sensors.diss.speed_noise_std_mps"),
            (with(|p| p.diss.drift_angle_noise_std_rad = f64::INFINITY), "sensors.diss.drift_angle_noise_std_rad"),
            (with(|p| p.diss.scale_factor_error = f64::NAN), "sensors.diss.scale_factor_error"),
            (with(|p| p.diss.scale_factor_ramp_per_s = f64::NAN), "sensors.diss.scale_factor_ramp_per_s"),
            (with(|p| p.diss.scale_factor_ramp_per_s = 1e-5), "sensors.diss.scale_factor_ramp_per_s"),
            (with(|p| p.diss.dropouts = vec![Interval { start_s: 2.0, end_s: 1.0 }]), "sensors.diss.dropouts[0].end_s"),
            (with(|p| p.diss.dropouts = vec![Interval { start_s: 2.0, end_s: 2.0 }]), "sensors.diss.dropouts[0].end_s"),
            (with(|p| p.diss.dropouts = vec![Interval { start_s: -1.0, end_s: 1.0 }]), "sensors.diss.dropouts[0].start_s"),
            (with(|p| p.diss.dropouts = vec![Interval { start_s: f64::NAN, end_s: 1.0 }]), "sensors.diss.dropouts[0].start_s"),
            (with(|p| p.gnss_fix.rate_hz = 20.0), "sensors.gnss_fix.rate_hz"),
            (with(|p| p.gnss_fix.horizontal_std_m = f64::NAN), "sensors.gnss_fix.horizontal_std_m"),
            (with(|p| p.gnss_fix.outages = vec![Interval { start_s: 1.0, end_s: f64::INFINITY }]), "sensors.gnss_fix.outages[0].end_s"),
            (with(|p| p.pickoff.quantum_rad = -1e-7), "sensors.pickoff.quantum_rad"),
            (with(|p| p.pickoff.noise_std_rad = f64::NAN), "sensors.pickoff.noise_std_rad"),
            (with(|p| p.wind_enu_mps[1] = f64::NAN), "sensors.wind_enu_mps[1]"),
        ];
        for (msg, key) in cases {
            assert!(msg.contains(&format!("`{key}`")), "{msg} should name {key}");
        }
        // a disabled sensor is still checked; the validate prefix is the caller's
        let p = GnssFixParams { rate_hz: 0.0, ..Default::default() };
        assert!(p.validate("scenario.sensors.gnss_fix").unwrap_err().to_string().contains("`scenario.sensors.gnss_fix.rate_hz`"));
        assert!(Sensors::new(SensorParams::default(), f64::NAN).unwrap_err().to_string().contains("`t0_s`"));
        assert!(SensorParams::default().validate("sensors").is_ok());
    }

    #[test]
    fn bad_truth_is_an_error_not_a_panic() {
        let mut s =
            Sensors::new(SensorParams { gnss_fix: GnssFixParams { enabled: true, ..Default::default() }, ..Default::default() }, 0.0)
                .unwrap();
        let mut r = rng();
        assert_eq!(s.tick(&level(0.0, 0.0, 200.0), &mut r).unwrap().len(), 2); // DISS, fix; GNSS velocity queued
        assert_eq!(s.pending_gnss_velocity(), 1);
        for bad in [
            level(f64::NAN, 0.0, 200.0),
            level(-1.0, 0.0, 200.0),
            level(1e12, 0.0, 200.0),
            level(0.5, f64::NAN, 200.0),
            TruthSample { lat_rad: 1.56, ..level(0.5, 0.0, 200.0) },
            TruthSample { alt_m: f64::INFINITY, ..level(0.5, 0.0, 200.0) },
        ] {
            let e = s.tick(&bad, &mut r).unwrap_err();
            assert!(matches!(e, SensorError::BadTruth { .. }), "{e}");
        }
        // state unchanged: the next good tick continues the schedule
        let out = s.tick(&level(0.1, 0.0, 200.0), &mut r).unwrap();
        assert_eq!(out.iter().map(|x| x.stamp_s()).collect::<Vec<_>>(), vec![0.1, 0.0]);
    }
}
