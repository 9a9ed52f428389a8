//! True INS error propagation: the full model (1.3.1) in DIGEST §2.1's clean form.
//!
//! States (SI): `dvx`, `dvy` east/north velocity errors (m/s); `alpha`, `beta`, `psi` platform
//! angles about east, north, up (rad); `dlat`, `dlon` latitude/longitude errors (rad). Driven by
//! the gyro drifts ε = constant + first-order Gauss–Markov + g-sensitive (K·f, f the specific
//! force, so a manoeuvre changes the drift) and the accelerometer errors ΔA = bias + white noise.
//!
//! ```text
//! δV̇x = (V_y tanφ/R) δVx + (2u sinφ + V_x tanφ/R) δVy + (2u V_y cosφ + V_x V_y sec²φ/R) δφ − gβ + a_y ψ + ΔAx
//! δV̇y = −2(u sinφ + V_x tanφ/R) δVx − (2u V_x cosφ + V_x² sec²φ/R) δφ + gα − a_x ψ + ΔAy
//! α̇   = −δVy/R + ω_U β − ω_N ψ + εx
//! β̇   =  δVx/R − u sinφ δφ − ω_U α − (V_y/R) ψ + εy
//! ψ̇   = (tanφ/R) δVx + (u cosφ + V_x sec²φ/R) δφ + ω_N α + (V_y/R) β + εz
//! δφ̇  = δVy/R                      δλ̇ = δVx/(R cosφ) + V_x tanφ/(R cosφ) δφ
//! ω_N = u cosφ + V_x/R,  ω_U = u sinφ + V_x tanφ/R           (T2, T3, T4 resolved)
//! ```
//!
//! Integration: classical RK4 per step with the coefficients of the step's mid-point and the
//! drifts and accelerometer errors held over the step (the Markov drift is advanced exactly at
//! the step boundary). At the simulator's 100 Hz the truncation error is ~(ω₀dt)⁵ ≈ 1e-19 per
//! step: no first-order growth (DIGEST T10) — a test runs 10 h against the matrix exponential.

use crate::model::{expm, EARTH_RADIUS_M, EARTH_RATE_RPS, GRAVITY_MPS2};
use crate::stats::standard_normal;
use nalgebra::{SMatrix, SVector, Vector3};
use rand::Rng;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Indices of the *true* INS error state (7 states, (1.3.1)) — not the estimator's layout
/// (`model::platform`, where the latitude error is state 8): kept in a module of their own so
/// the two are never confused by a bare name.
pub mod truth_idx {
    pub const DVX: usize = 0;
    pub const DVY: usize = 1;
    pub const ALPHA: usize = 2;
    pub const BETA: usize = 3;
    pub const PSI: usize = 4;
    pub const DLAT: usize = 5;
    pub const DLON: usize = 6;
}
use truth_idx::*;

/// State names in order.
pub const STATE_NAMES: [&str; 7] = ["dvx", "dvy", "alpha", "beta", "psi", "dlat", "dlon"];

/// Largest |latitude| accepted (tan and sec blow up at the poles), rad.
pub const MAX_ABS_LAT_RAD: f64 = 89.0 * std::f64::consts::PI / 180.0;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum InsErrorError {
    #[error("INS error parameter `{key}` = {value} is invalid: {why}")]
    BadParameter { key: String, value: f64, why: &'static str },
    #[error("kinematic input `{key}` = {value} is invalid: {why}")]
    BadKinematics { key: &'static str, value: f64, why: &'static str },
    #[error("time step {dt_s} s must be finite and in (0, 10]")]
    BadStep { dt_s: f64 },
}

/// Sensor-error parameters of the INS (`ins_errors:` in a scenario). All SI.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InsErrorParams {
    /// g, m/s². Default 9.81.
    pub gravity_mps2: f64,
    /// Spherical-Earth radius R, m. Default 6.371e6.
    pub earth_radius_m: f64,
    /// Earth rate u, rad/s. Default 7.292115e-5.
    pub earth_rate_rps: f64,
    /// Constant gyro drift (east, north, up), rad/s. Default 0.
    pub drift_constant_rps: [f64; 3],
    /// Stationary RMS of the Markov drift per axis, rad/s. Default 0.
    pub drift_markov_std_rps: [f64; 3],
    /// Markov inverse correlation time μ, 1/s. Default 1.667e-4 (0.01 /min).
    pub drift_markov_per_s: f64,
    /// The Markov drift's value at t = 0 (east, north, up), rad/s, instead of a draw from its
    /// stationary distribution: a drift that starts off its stationary spread and relaxes to it,
    /// as the pipeline's prior states it (initial σ `initial_drift_std_rps`, stationary σ
    /// `drift_std_rps`; `navc analyze autonomous-mc --errors prior`). Default none: the stationary
    /// draw (then left out of the serialised form, and the random draws are those of before).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub drift_markov_initial_rps: Option<[f64; 3]>,
    /// Drift ramp (east, north, up): ε_i += ramp_i·t, t the simulator's time from 0 (the drift
    /// grows linearly over the whole flight); rad/s per s. Default 0. (Left out of the
    /// serialised form when zero, so logs of scenarios without it are as before.)
    #[serde(skip_serializing_if = "all_zero")]
    pub drift_ramp_rps_per_s: [f64; 3],
    /// Abrupt drift changes: each adds `delta_rps` to the drift from `at_s` on (a step held over
    /// a tick is taken when the tick's mid-point is at or after `at_s`, so a step on the tick grid
    /// is exact). Default none (then left out of the serialised form).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub drift_steps: Vec<DriftStep>,
    /// g-sensitive drift: ε_i += Σ_j K_ij·f_j with f the specific force (ENU, m/s²);
    /// rad/s per m/s². Default 0.
    pub drift_g_sensitivity: [[f64; 3]; 3],
    /// Accelerometer bias (east, north), m/s². Default 0.
    pub accel_bias_mps2: [f64; 2],
    /// Accelerometer white noise, one-sided PSD as m/s²/√Hz (velocity random walk). Default 0.
    pub accel_noise_mps2_per_rthz: [f64; 2],
    /// Initial platform misalignment (alpha, beta, psi), rad. Default 0.
    pub initial_angles_rad: [f64; 3],
    /// Initial velocity errors (east, north), m/s. Default 0.
    pub initial_velocity_error_mps: [f64; 2],
}

fn all_zero(v: &[f64; 3]) -> bool {
    v.iter().all(|&x| x == 0.0)
}

/// One abrupt drift change (`ins_errors.drift_steps[i]`); both keys required.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DriftStep {
    /// Time the change takes effect, s (simulator time, ≥ 0, finite).
    pub at_s: f64,
    /// Drift added from then on (east, north, up), rad/s (finite).
    pub delta_rps: [f64; 3],
}

impl Default for InsErrorParams {
    fn default() -> Self {
        InsErrorParams {
            gravity_mps2: GRAVITY_MPS2,
            earth_radius_m: EARTH_RADIUS_M,
            earth_rate_rps: EARTH_RATE_RPS,
            drift_constant_rps: [0.0; 3],
            drift_markov_std_rps: [0.0; 3],
            drift_markov_per_s: 0.01 / 60.0,
            drift_markov_initial_rps: None,
            drift_ramp_rps_per_s: [0.0; 3],
            drift_steps: Vec::new(),
            drift_g_sensitivity: [[0.0; 3]; 3],
            accel_bias_mps2: [0.0; 2],
            accel_noise_mps2_per_rthz: [0.0; 2],
            initial_angles_rad: [0.0; 3],
            initial_velocity_error_mps: [0.0; 2],
        }
    }
}

impl InsErrorParams {
    /// Every value finite; the physical constants positive; noise levels non-negative.
    pub fn validate(&self) -> Result<(), InsErrorError> {
        let bad = |key: String, value: f64, why| Err(InsErrorError::BadParameter { key, value, why });
        for (key, v) in [("gravity_mps2", self.gravity_mps2), ("earth_radius_m", self.earth_radius_m)] {
            if !(v.is_finite() && v > 0.0) {
                return bad(key.into(), v, "must be finite and > 0");
            }
        }
        for (key, v) in [("earth_rate_rps", self.earth_rate_rps), ("drift_markov_per_s", self.drift_markov_per_s)] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(key.into(), v, "must be finite and ≥ 0");
            }
        }
        let arrays: [(&str, &[f64], bool); 7] = [
            ("drift_constant_rps", &self.drift_constant_rps, false),
            ("drift_ramp_rps_per_s", &self.drift_ramp_rps_per_s, false),
            ("drift_markov_std_rps", &self.drift_markov_std_rps, true),
            ("accel_bias_mps2", &self.accel_bias_mps2, false),
            ("accel_noise_mps2_per_rthz", &self.accel_noise_mps2_per_rthz, true),
            ("initial_angles_rad", &self.initial_angles_rad, false),
            ("initial_velocity_error_mps", &self.initial_velocity_error_mps, false),
        ];
        for (key, values, non_negative) in arrays {
            for (i, &v) in values.iter().enumerate() {
                if !v.is_finite() || (non_negative && v < 0.0) {
                    return bad(format!("{key}[{i}]"), v, if non_negative { "must be finite and ≥ 0" } else { "must be finite" });
                }
            }
        }
        for (i, row) in self.drift_g_sensitivity.iter().enumerate() {
            for (j, &v) in row.iter().enumerate() {
                if !v.is_finite() {
                    return bad(format!("drift_g_sensitivity[{i}][{j}]"), v, "must be finite");
                }
            }
        }
        for (i, &v) in self.drift_markov_initial_rps.iter().flatten().enumerate() {
            if !v.is_finite() {
                return bad(format!("drift_markov_initial_rps[{i}]"), v, "must be finite");
            }
        }
        for (i, step) in self.drift_steps.iter().enumerate() {
            if !(step.at_s.is_finite() && step.at_s >= 0.0) {
                return bad(format!("drift_steps[{i}].at_s"), step.at_s, "must be finite and ≥ 0");
            }
            for (j, &v) in step.delta_rps.iter().enumerate() {
                if !v.is_finite() {
                    return bad(format!("drift_steps[{i}].delta_rps[{j}]"), v, "must be finite");
                }
            }
        }
        Ok(())
    }

    /// The drift the ramp and the steps add at time `t_s` (east, north, up), rad/s: exactly 0
    /// with the defaults.
    pub fn drift_change_rps(&self, t_s: f64) -> [f64; 3] {
        std::array::from_fn(|i| {
            let steps: f64 = self.drift_steps.iter().filter(|s| t_s >= s.at_s).map(|s| s.delta_rps[i]).sum();
            self.drift_ramp_rps_per_s[i] * t_s + steps
        })
    }
}

/// What the error equations need from the true trajectory at one instant (ENU, SI).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct KinematicSample {
    /// Latitude φ, rad.
    pub lat_rad: f64,
    /// V_x (east), V_y (north) ground speed, m/s.
    pub vel_east_mps: f64,
    pub vel_north_mps: f64,
    /// Horizontal acceleration a_x, a_y and vertical a_z (ENU), m/s².
    pub accel_east_mps2: f64,
    pub accel_north_mps2: f64,
    pub accel_up_mps2: f64,
}

impl KinematicSample {
    fn validate(&self) -> Result<(), InsErrorError> {
        for (key, v) in [
            ("lat_rad", self.lat_rad),
            ("vel_east_mps", self.vel_east_mps),
            ("vel_north_mps", self.vel_north_mps),
            ("accel_east_mps2", self.accel_east_mps2),
            ("accel_north_mps2", self.accel_north_mps2),
            ("accel_up_mps2", self.accel_up_mps2),
        ] {
            if !v.is_finite() {
                return Err(InsErrorError::BadKinematics { key, value: v, why: "must be finite" });
            }
        }
        if self.lat_rad.abs() > MAX_ABS_LAT_RAD {
            return Err(InsErrorError::BadKinematics { key: "lat_rad", value: self.lat_rad, why: "must be within ±89°" });
        }
        Ok(())
    }
}

/// The error state plus the drift and accelerometer error in force over the last step.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct InsErrorState {
    pub t_s: f64,
    #[serde(serialize_with = "ser7")]
    pub x: SVector<f64, 7>,
    /// Total gyro drift (east, north, up), rad/s.
    pub drift_rps: [f64; 3],
    /// Total accelerometer error (east, north), m/s².
    pub accel_error_mps2: [f64; 2],
}

fn ser7<S: serde::Serializer>(v: &SVector<f64, 7>, s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(v.iter())
}

/// The propagator.
#[derive(Clone, Debug)]
pub struct InsErrors {
    p: InsErrorParams,
    state: InsErrorState,
    markov: [f64; 3],
}

impl InsErrors {
    /// Starts from the configured initial errors; the Markov drift starts from
    /// `drift_markov_initial_rps` when given, else from its stationary distribution (drawn from
    /// `rng`).
    pub fn new<R: Rng + ?Sized>(p: InsErrorParams, t0_s: f64, rng: &mut R) -> Result<Self, InsErrorError> {
        p.validate()?;
        let mut x = SVector::<f64, 7>::zeros();
        x[DVX] = p.initial_velocity_error_mps[0];
        x[DVY] = p.initial_velocity_error_mps[1];
        x[ALPHA] = p.initial_angles_rad[0];
        x[BETA] = p.initial_angles_rad[1];
        x[PSI] = p.initial_angles_rad[2];
        let markov = match p.drift_markov_initial_rps {
            Some(m) => m,
            None => std::array::from_fn(|i| p.drift_markov_std_rps[i] * standard_normal(rng)),
        };
        let state = InsErrorState { t_s: t0_s, x, drift_rps: [0.0; 3], accel_error_mps2: p.accel_bias_mps2 };
        Ok(InsErrors { p, state, markov })
    }

    pub fn state(&self) -> &InsErrorState {
        &self.state
    }

    pub fn params(&self) -> &InsErrorParams {
        &self.p
    }

    /// The system matrix of (1.3.1) at the given kinematics.
    pub fn system_matrix(&self, k: &KinematicSample) -> SMatrix<f64, 7, 7> {
        let (g, r, u) = (self.p.gravity_mps2, self.p.earth_radius_m, self.p.earth_rate_rps);
        let (s, c, t) = (k.lat_rad.sin(), k.lat_rad.cos(), k.lat_rad.tan());
        let sec2 = 1.0 / (c * c);
        let (vx, vy) = (k.vel_east_mps, k.vel_north_mps);
        let w_n = u * c + vx / r;
        let w_u = u * s + vx * t / r;
        let mut a = SMatrix::<f64, 7, 7>::zeros();
        a[(DVX, DVX)] = vy * t / r;
        a[(DVX, DVY)] = 2.0 * u * s + vx * t / r;
        a[(DVX, DLAT)] = 2.0 * u * vy * c + vx * vy * sec2 / r;
        a[(DVX, BETA)] = -g;
        a[(DVX, PSI)] = k.accel_north_mps2;
        a[(DVY, DVX)] = -2.0 * (u * s + vx * t / r);
        a[(DVY, DLAT)] = -(2.0 * u * vx * c + vx * vx * sec2 / r);
        a[(DVY, ALPHA)] = g;
        a[(DVY, PSI)] = -k.accel_east_mps2;
        a[(ALPHA, DVY)] = -1.0 / r;
        a[(ALPHA, BETA)] = w_u;
        a[(ALPHA, PSI)] = -w_n;
        a[(BETA, DVX)] = 1.0 / r;
        a[(BETA, DLAT)] = -u * s;
        a[(BETA, ALPHA)] = -w_u;
        a[(BETA, PSI)] = -vy / r;
        a[(PSI, DVX)] = t / r;
        a[(PSI, DLAT)] = u * c + vx * sec2 / r;
        a[(PSI, ALPHA)] = w_n;
        a[(PSI, BETA)] = vy / r;
        a[(DLAT, DVY)] = 1.0 / r;
        a[(DLON, DVX)] = 1.0 / (r * c);
        a[(DLON, DLAT)] = vx * t / (r * c);
        a
    }

    /// Advance by `dt_s` under the kinematics of the step's mid-point.
    pub fn step<R: Rng + ?Sized>(&mut self, dt_s: f64, k: &KinematicSample, rng: &mut R) -> Result<&InsErrorState, InsErrorError> {
        self.step_with_extra_drift(dt_s, k, [0.0; 3], rng)
    }

    /// [`InsErrors::step`] with an extra drift over the step (e.g. the nonlinear gyroscopic
    /// drift of a vibrating platform, `sim::vibration`), rad/s.
    pub fn step_with_extra_drift<R: Rng + ?Sized>(
        &mut self,
        dt_s: f64,
        k: &KinematicSample,
        extra_rps: [f64; 3],
        rng: &mut R,
    ) -> Result<&InsErrorState, InsErrorError> {
        if !extra_rps.iter().all(|v| v.is_finite()) {
            return Err(InsErrorError::BadKinematics { key: "extra_drift", value: f64::NAN, why: "must be finite" });
        }
        if !(dt_s.is_finite() && dt_s > 0.0 && dt_s <= 10.0) {
            return Err(InsErrorError::BadStep { dt_s });
        }
        k.validate()?;
        let p = &self.p;
        let mut normal = || standard_normal(rng);
        // drifts held over the step: constant (+ ramp and steps at the step's mid-point, where the
        // mean of the ramp over the step is exact) + Markov + K·f
        let f = Vector3::new(k.accel_east_mps2, k.accel_north_mps2, k.accel_up_mps2 + p.gravity_mps2);
        let change = p.drift_change_rps(self.state.t_s + 0.5 * dt_s);
        let mut drift = [0.0; 3];
        for (i, d) in drift.iter_mut().enumerate() {
            let gsens: f64 = (0..3).map(|j| p.drift_g_sensitivity[i][j] * f[j]).sum();
            // a zero change leaves the constant's bits as they were (outputs of scenarios without
            // ramp or steps unchanged, −0.0 included)
            let constant = if change[i] == 0.0 { p.drift_constant_rps[i] } else { p.drift_constant_rps[i] + change[i] };
            *d = constant + self.markov[i] + gsens + extra_rps[i];
        }
        // white accelerometer noise of PSD N² held over dt: variance N²/dt
        let accel: [f64; 2] = std::array::from_fn(|i| p.accel_bias_mps2[i] + p.accel_noise_mps2_per_rthz[i] / dt_s.sqrt() * normal());
        let mut b = SVector::<f64, 7>::zeros();
        b[DVX] = accel[0];
        b[DVY] = accel[1];
        b[ALPHA] = drift[0];
        b[BETA] = drift[1];
        b[PSI] = drift[2];
        let a = self.system_matrix(k);
        let x = self.state.x;
        let f1 = a * x + b;
        let f2 = a * (x + f1 * (0.5 * dt_s)) + b;
        let f3 = a * (x + f2 * (0.5 * dt_s)) + b;
        let f4 = a * (x + f3 * dt_s) + b;
        let x_new = x + (f1 + f2 * 2.0 + f3 * 2.0 + f4) * (dt_s / 6.0);
        // the Markov drift moves exactly at the boundary
        let phi = (-p.drift_markov_per_s * dt_s).exp();
        let gain = (-(-2.0 * p.drift_markov_per_s * dt_s).exp_m1()).sqrt();
        for i in 0..3 {
            self.markov[i] = phi * self.markov[i] + p.drift_markov_std_rps[i] * gain * normal();
        }
        self.state = InsErrorState { t_s: self.state.t_s + dt_s, x: x_new, drift_rps: drift, accel_error_mps2: accel };
        Ok(&self.state)
    }

    /// Exact solution over `t_s` for constant kinematics and the deterministic inputs (bias,
    /// constant drift, ramp, steps, K·f; no noise, no Markov part): the reference the tests hold
    /// RK4 to. Uses the augmented matrix exponential (states 1 and t carry the bias and the
    /// ramp), piecewise between the steps.
    pub fn exact_constant(&self, k: &KinematicSample, t_s: f64) -> SVector<f64, 7> {
        let a = self.system_matrix(k);
        let p = &self.p;
        let f = Vector3::new(k.accel_east_mps2, k.accel_north_mps2, k.accel_up_mps2 + p.gravity_mps2);
        if !(t_s > 0.0) {
            return self.state.x;
        }
        let (t0, t1) = (self.state.t_s, self.state.t_s + t_s);
        let mut cuts: Vec<f64> = p.drift_steps.iter().map(|s| s.at_s).filter(|&at| at > t0 && at < t1).collect();
        cuts.sort_by(f64::total_cmp);
        cuts.push(t1);
        let mut x = SVector::<f64, 9>::zeros();
        x.fixed_rows_mut::<7>(0).copy_from(&self.state.x);
        x[7] = 1.0;
        let mut from = t0;
        for to in cuts {
            // over the piece [from, to): inputs = c + r·from (state 7 = 1) + r·Δ·s (state 8 =
            // s = (t − from)/Δ, ṡ = 1/Δ: scaled so the exponent's norm is the 8×8 one's)
            let span = to - from;
            let mut aug = SMatrix::<f64, 9, 9>::zeros();
            aug.fixed_view_mut::<7, 7>(0, 0).copy_from(&a);
            aug[(DVX, 7)] = p.accel_bias_mps2[0];
            aug[(DVY, 7)] = p.accel_bias_mps2[1];
            aug[(8, 7)] = 1.0 / span;
            for i in 0..3 {
                let gsens: f64 = (0..3).map(|j| p.drift_g_sensitivity[i][j] * f[j]).sum();
                let steps: f64 = p.drift_steps.iter().filter(|s| s.at_s <= from).map(|s| s.delta_rps[i]).sum();
                let ramp = p.drift_ramp_rps_per_s[i];
                aug[(ALPHA + i, 7)] = p.drift_constant_rps[i] + steps + gsens + ramp * from;
                aug[(ALPHA + i, 8)] = ramp * span;
            }
            x[8] = 0.0;
            x = expm(&(aug * span)) * x;
            from = to;
        }
        x.fixed_rows::<7>(0).into_owned()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn rng() -> ChaCha8Rng {
        ChaCha8Rng::seed_from_u64(1)
    }

    const EQUATOR_AT_REST: KinematicSample = KinematicSample {
        lat_rad: 0.0,
        vel_east_mps: 0.0,
        vel_north_mps: 0.0,
        accel_east_mps2: 0.0,
        accel_north_mps2: 0.0,
        accel_up_mps2: 0.0,
    };

    /// Schuler period from an initial tilt: 2π√(R/g) = 84.39 min; measured from the zero
    /// crossings of δVx over four periods at 100 Hz.
    #[test]
    fn schuler_period_from_initial_tilt() {
        let p = InsErrorParams { initial_angles_rad: [0.0, 1e-4, 0.0], ..Default::default() };
        let mut e = InsErrors::new(p, 0.0, &mut rng()).unwrap();
        let dt = 0.01;
        let mut crossings = Vec::new();
        let mut prev = e.state().x[BETA];
        for _ in 0..(6.0 * 3600.0 / dt) as usize {
            let s = e.step(dt, &EQUATOR_AT_REST, &mut rng()).unwrap();
            let b = s.x[BETA];
            if prev > 0.0 && b <= 0.0 {
                // linear interpolation of the downward crossing
                crossings.push(s.t_s - dt * b / (b - prev));
            }
            prev = b;
        }
        assert!(crossings.len() >= 4, "{crossings:?}");
        let period_min = (crossings[3] - crossings[0]) / 3.0 / 60.0;
        let expected = 2.0 * std::f64::consts::PI * (6.371e6f64 / 9.81).sqrt() / 60.0;
        eprintln!("Schuler period {period_min:.5} min (2π√(R/g) = {expected:.5})");
        assert!((period_min - 84.4).abs() < 0.1, "Schuler period {period_min} min");
        assert!((period_min - expected).abs() < 1e-3, "{period_min} vs {expected}");
    }

    /// (3.2.7): a constant drift about north gives the path error Δx = −R ε (t − sin(ω₀t)/ω₀)
    /// (magnitude as printed; the sign is the channel's), within 1 % over 4 h.
    #[test]
    fn constant_drift_path_error_follows_3_2_7() {
        let eps = 1e-5 / 60.0; // 1e-5 rad/min
        let p = InsErrorParams { drift_constant_rps: [0.0, eps, 0.0], ..Default::default() };
        let mut e = InsErrors::new(p.clone(), 0.0, &mut rng()).unwrap();
        let w0 = (p.gravity_mps2 / p.earth_radius_m).sqrt();
        let dt = 0.01;
        let mut worst: f64 = 0.0;
        let mut scale: f64 = 0.0;
        for _ in 0..(4.0 * 3600.0 / dt) as usize {
            let s = e.step(dt, &EQUATOR_AT_REST, &mut rng()).unwrap();
            let t = s.t_s;
            let path = p.earth_radius_m * s.x[DLON]; // east path error at the equator
            let expect = -p.earth_radius_m * eps * (t - (w0 * t).sin() / w0);
            worst = worst.max((path - expect).abs());
            scale = scale.max(expect.abs());
        }
        eprintln!("(3.2.7): max deviation {worst:.3e} m of {scale:.1} m ({:.2e} relative)", worst / scale);
        assert!(worst / scale < 0.01, "max deviation {worst} m of {scale} m");
    }

    /// An accelerometer bias b: δVx oscillates with amplitude b/ω₀ about zero, β about b/g.
    #[test]
    fn accelerometer_bias_schuler_amplitude() {
        let b = 1e-3;
        let p = InsErrorParams { accel_bias_mps2: [b, 0.0], ..Default::default() };
        let mut e = InsErrors::new(p.clone(), 0.0, &mut rng()).unwrap();
        let w0 = (p.gravity_mps2 / p.earth_radius_m).sqrt();
        let (mut vmax, mut vmin, mut bmax) = (f64::MIN, f64::MAX, f64::MIN);
        for _ in 0..(2.0 * 84.4 * 60.0 / 0.02) as usize {
            let s = e.step(0.02, &EQUATOR_AT_REST, &mut rng()).unwrap();
            vmax = vmax.max(s.x[DVX]);
            vmin = vmin.min(s.x[DVX]);
            bmax = bmax.max(s.x[BETA]);
        }
        let amp = 0.5 * (vmax - vmin);
        eprintln!("bias Schuler amplitude {amp:.6e} m/s vs b/ω₀ = {:.6e}", b / w0);
        assert!((amp - b / w0).abs() / (b / w0) < 0.002, "amplitude {amp} vs {}", b / w0);
        assert!(((vmax + vmin) / 2.0).abs() < 1e-3 * amp, "oscillates about zero");
        assert!((bmax - 2.0 * b / p.gravity_mps2).abs() / (2.0 * b / p.gravity_mps2) < 0.002, "β peaks at 2b/g");
    }

    /// 10 h at 100 Hz against the matrix exponential, with Earth rate at 55.75° and a moving
    /// vehicle: RK4 does not grow (the seed's first-order step would, DIGEST T10).
    #[test]
    fn ten_hours_match_the_exact_solution() {
        let k = KinematicSample { lat_rad: 55.75f64.to_radians(), vel_east_mps: 200.0, vel_north_mps: 50.0, ..Default::default() };
        let p = InsErrorParams {
            initial_angles_rad: [1e-4, -2e-4, 1e-3],
            drift_constant_rps: [1e-7, -2e-7, 3e-7],
            accel_bias_mps2: [1e-3, -5e-4],
            ..Default::default()
        };
        let mut e = InsErrors::new(p, 0.0, &mut rng()).unwrap();
        let exact = e.exact_constant(&k, 36_000.0);
        for _ in 0..3_600_000 {
            e.step(0.01, &k, &mut rng()).unwrap();
        }
        let x = e.state().x;
        let worst = (0..7).map(|i| (x[i] - exact[i]).abs() / exact[i].abs().max(1e-12)).fold(0.0, f64::max);
        eprintln!("10 h RK4 vs expm: worst relative deviation {worst:.2e}");
        for i in 0..7 {
            let scale = exact[i].abs().max(1e-12);
            assert!((x[i] - exact[i]).abs() / scale < 1e-6, "{}: {} vs {}", STATE_NAMES[i], x[i], exact[i]);
        }
    }

    /// Issue 11: a drift ramp and two drift steps (on the tick grid) over 3 h at 55.75° with a
    /// moving vehicle and a g-sensitive drift match the piecewise matrix exponential, and the
    /// logged drift is constant + ramp·t (mid-point) + the steps in force.
    #[test]
    fn drift_ramp_and_steps_match_the_exact_solution() {
        let k = KinematicSample {
            lat_rad: 55.75f64.to_radians(),
            vel_east_mps: 150.0,
            vel_north_mps: -80.0,
            accel_east_mps2: 0.3,
            ..Default::default()
        };
        let p = InsErrorParams {
            initial_angles_rad: [1e-4, -2e-4, 1e-3],
            drift_constant_rps: [1e-7, -2e-7, 3e-7],
            drift_ramp_rps_per_s: [4e-11, -3e-11, 2e-11],
            drift_steps: vec![
                DriftStep { at_s: 4000.0, delta_rps: [-1e-7, 0.0, 5e-8] },
                DriftStep { at_s: 1500.0, delta_rps: [1.5e-7, -1e-7, 0.0] },
            ],
            drift_g_sensitivity: [[0.0, 2e-8, 0.0], [-2e-8, 0.0, 0.0], [0.0, 0.0, 1e-8]],
            accel_bias_mps2: [1e-4, -5e-5],
            ..Default::default()
        };
        let mut e = InsErrors::new(p.clone(), 0.0, &mut rng()).unwrap();
        let exact = e.exact_constant(&k, 10_800.0);
        let gsens = |i: usize| p.drift_g_sensitivity[i][0] * 0.3 + p.drift_g_sensitivity[i][2] * p.gravity_mps2;
        for n in 0..1_080_000u32 {
            let s = *e.step(0.01, &k, &mut rng()).unwrap();
            if n % 100_000 == 0 || n == 149_999 || n == 150_000 {
                let t_mid = (n as f64 + 0.5) * 0.01;
                for i in 0..3 {
                    let steps: f64 = p.drift_steps.iter().filter(|st| t_mid >= st.at_s).map(|st| st.delta_rps[i]).sum();
                    let want = p.drift_constant_rps[i] + p.drift_ramp_rps_per_s[i] * t_mid + steps + gsens(i);
                    // t_mid from the accumulated clock of the propagator differs by ~1e-8 s
                    assert!((s.drift_rps[i] - want).abs() < 1e-16, "t {t_mid} axis {i}: {} vs {want}", s.drift_rps[i]);
                }
            }
        }
        let x = e.state().x;
        let worst = (0..7).map(|i| (x[i] - exact[i]).abs() / exact[i].abs().max(1e-12)).fold(0.0, f64::max);
        eprintln!("3 h with ramp and steps, RK4 vs piecewise expm: worst relative deviation {worst:.2e}");
        for i in 0..7 {
            assert!((x[i] - exact[i]).abs() / exact[i].abs().max(1e-12) < 1e-6, "{}: {} vs {}", STATE_NAMES[i], x[i], exact[i]);
        }
        // the ramp and the steps do matter: without them the end state is far off
        let plain = InsErrors::new(InsErrorParams { drift_ramp_rps_per_s: [0.0; 3], drift_steps: vec![], ..p }, 0.0, &mut rng())
            .unwrap()
            .exact_constant(&k, 10_800.0);
        assert!((plain[DVX] - exact[DVX]).abs() > 0.1, "{} vs {}", plain[DVX], exact[DVX]);
    }

    /// Zero ramp and no steps change nothing, bit for bit, and draw nothing more from the RNG.
    #[test]
    fn zero_ramp_and_empty_steps_change_nothing() {
        let p = InsErrorParams {
            drift_constant_rps: [1e-7, -0.0, 3e-7],
            drift_markov_std_rps: [1e-7; 3],
            accel_noise_mps2_per_rthz: [1e-4; 2],
            ..Default::default()
        };
        let with = InsErrorParams { drift_steps: vec![DriftStep { at_s: 5.0, delta_rps: [0.0; 3] }], ..p.clone() };
        let k = KinematicSample { lat_rad: 0.5, vel_east_mps: 200.0, ..Default::default() };
        let (mut r1, mut r2) = (rng(), rng());
        let mut a = InsErrors::new(p, 0.0, &mut r1).unwrap();
        let mut b = InsErrors::new(with, 0.0, &mut r2).unwrap();
        for _ in 0..2000 {
            let (sa, sb) = (*a.step(0.01, &k, &mut r1).unwrap(), *b.step(0.01, &k, &mut r2).unwrap());
            assert_eq!(format!("{sa:?}"), format!("{sb:?}"));
        }
        let next = |r: &mut ChaCha8Rng| crate::stats::standard_normal(r);
        assert_eq!(next(&mut r1), next(&mut r2));
    }

    #[test]
    fn ramp_and_step_keys_parse_and_validate_with_their_paths() {
        let p: InsErrorParams =
            crate::yaml::parse("drift_ramp_rps_per_s: [1.0e-11, -2.0e-11, 0]\ndrift_steps: [{at_s: 1500, delta_rps: [1.0e-7, 0, 0]}]\n")
                .unwrap();
        assert_eq!(p.drift_ramp_rps_per_s, [1e-11, -2e-11, 0.0]);
        assert_eq!(p.drift_steps, vec![DriftStep { at_s: 1500.0, delta_rps: [1e-7, 0.0, 0.0] }]);
        let d: InsErrorParams = crate::yaml::parse("drift_constant_rps: [0, 0, 0]\n").unwrap();
        assert_eq!((d.drift_ramp_rps_per_s, d.drift_steps.len()), ([0.0; 3], 0));
        // zero defaults are left out of the serialised form (logs unchanged); set values round-trip
        let json = serde_json::to_string(&d).unwrap();
        assert!(!json.contains("drift_ramp") && !json.contains("drift_steps"), "{json}");
        let back: InsErrorParams = serde_json::from_str(&serde_json::to_string(&p).unwrap()).unwrap();
        assert_eq!(back, p);
        assert!(crate::yaml::parse::<InsErrorParams>("drift_steps: [{at_s: 1, delta_rps: [0, 0, 0], size: 2}]\n").is_err());
        assert!(crate::yaml::parse::<InsErrorParams>("drift_steps: [{at_s: 1}]\n").is_err());
        let key = |p: InsErrorParams| match p.validate() {
            Err(InsErrorError::BadParameter { key, .. }) => key,
            other => panic!("{other:?}"),
        };
        let step = |at_s, delta_rps| DriftStep { at_s, delta_rps };
        assert_eq!(key(InsErrorParams { drift_ramp_rps_per_s: [0.0, f64::NAN, 0.0], ..Default::default() }), "drift_ramp_rps_per_s[1]");
        let steps = vec![step(1.0, [0.0; 3]), step(-1.0, [0.0; 3])];
        assert_eq!(key(InsErrorParams { drift_steps: steps, ..Default::default() }), "drift_steps[1].at_s");
        assert_eq!(key(InsErrorParams { drift_steps: vec![step(f64::INFINITY, [0.0; 3])], ..Default::default() }), "drift_steps[0].at_s");
        let steps = vec![step(1.0, [0.0, 0.0, f64::INFINITY])];
        assert_eq!(key(InsErrorParams { drift_steps: steps, ..Default::default() }), "drift_steps[0].delta_rps[2]");
    }

    #[test]
    fn bad_inputs_are_errors_and_leave_state() {
        assert!(matches!(
            InsErrors::new(InsErrorParams { earth_radius_m: -1.0, ..Default::default() }, 0.0, &mut rng()),
            Err(InsErrorError::BadParameter { .. })
        ));
        let e = InsErrors::new(InsErrorParams { accel_noise_mps2_per_rthz: [f64::NAN, 0.0], ..Default::default() }, 0.0, &mut rng());
        assert!(matches!(e, Err(InsErrorError::BadParameter { ref key, .. }) if key == "accel_noise_mps2_per_rthz[0]"));
        let mut e = InsErrors::new(InsErrorParams::default(), 0.0, &mut rng()).unwrap();
        let before = *e.state();
        assert!(e.step(0.0, &EQUATOR_AT_REST, &mut rng()).is_err());
        assert!(e.step(0.01, &KinematicSample { lat_rad: 1.56, ..EQUATOR_AT_REST }, &mut rng()).is_err());
        assert!(e.step(0.01, &KinematicSample { vel_east_mps: f64::INFINITY, ..EQUATOR_AT_REST }, &mut rng()).is_err());
        assert_eq!(*e.state(), before);
    }
}
