//! The compact compensation of the systematic drift from nonlinear gyroscopic moments (monograph
//! §3.2, DIGEST §4, §16 V1): the instantaneous drifts `ε̂_δ = β̂̇δ`, `ε̂_λ = α̂̇λ` come from the
//! online formation ([`crate::measure::precession`]); their systematic part is a low-pass
//! (running mean for the first `lowpass_s`, then first order), and it is applied either
//!
//! - `output`: as a correction of the INS output by the error model's response to that drift
//!   (the Schuler response `Δy = R ε* (t − sin ω₀t / ω₀)` for a constant drift, here integrated for
//!   the drift as it is estimated, through the pipeline's own model), before anything else sees the
//!   INS; or
//! - `filter_input`: as a known drift input `u` of the estimator's model (`ẋ = A x + B u + w`,
//!   added to the estimate over each step), so the estimate itself carries the drift's effect.
//!
//! Both are the same linear superposition; they differ in who holds the forced part: the INS the
//! estimator sees (`output`) or the estimate (`filter_input`).

use crate::config::ConfigError;
use crate::measure::precession::AxisMap;
use crate::model::platform::ALPHA;
use crate::model::platform::PLATFORM11_STATES as N;
use crate::model::{ErrorModel, FlightConditions, Platform11};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// How the compensation is applied.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Apply {
    /// Correct the INS output by the model's response to the drift.
    #[default]
    Output,
    /// Known drift input to the estimator's model.
    FilterInput,
}

/// `filter.compensation`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CompensationConfig {
    /// Compensate the systematic nonlinear drift (needs the precession angles). Default true.
    pub enabled: bool,
    /// Low-pass time constant of the systematic part, s (> 0); many vibration periods. Default 10.
    pub lowpass_s: f64,
    /// `output` | `filter_input`. Default output.
    pub apply: Apply,
    /// An instantaneous drift beyond this is an outlier (a pick-off spike through the
    /// differentiator), left out of the systematic part and counted, rad/s (> 0). Default 1e-4
    /// (the §3.2 products are ~1e-6 at most; the systematic part ~1e-7).
    pub max_instant_drift_rps: f64,
}

impl Default for CompensationConfig {
    fn default() -> Self {
        CompensationConfig { enabled: true, lowpass_s: 10.0, apply: Apply::Output, max_instant_drift_rps: 1e-4 }
    }
}

impl CompensationConfig {
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        if !(self.lowpass_s.is_finite() && self.lowpass_s > 0.0) {
            return Err(ConfigError::new(format!("{prefix}.lowpass_s"), "must be finite and > 0"));
        }
        if !(self.max_instant_drift_rps.is_finite() && self.max_instant_drift_rps > 0.0) {
            return Err(ConfigError::new(format!("{prefix}.max_instant_drift_rps"), "must be finite and > 0"));
        }
        Ok(())
    }
}

/// The running compensation.
#[derive(Clone, Debug)]
pub struct Compensator {
    cfg: CompensationConfig,
    axes: AxisMap,
    /// Systematic drift on the platform axes (α, β, ψ), rad/s.
    drift_rps: [f64; 3],
    t0_s: f64,
    t_s: f64,
    /// The model's response to the drift so far (the forced part of the INS error).
    response: SVector<f64, N>,
    /// Instantaneous drifts left out as outliers.
    pub outliers: u64,
    /// The states after each update, oldest first, back to the fusion horizon: the INS
    /// correction is taken from the state of its horizon (`response_from_horizon`).
    history: VecDeque<State>,
}

/// The compensation as it stood after one update.
#[derive(Clone, Copy, Debug)]
struct State {
    t_s: f64,
    drift_rps: [f64; 3],
    response: SVector<f64, N>,
}

impl Compensator {
    pub fn new(cfg: CompensationConfig, axes: AxisMap) -> Self {
        Compensator {
            cfg,
            axes,
            drift_rps: [0.0; 3],
            t0_s: f64::NAN,
            t_s: f64::NAN,
            response: SVector::zeros(),
            outliers: 0,
            history: VecDeque::new(),
        }
    }

    pub fn config(&self) -> &CompensationConfig {
        &self.cfg
    }

    /// New settings, keeping the drift estimate and the response accumulated so far.
    pub fn set_config(&mut self, cfg: CompensationConfig) {
        self.cfg = cfg;
    }

    /// The systematic drift estimate on (α, β, ψ), rad/s.
    pub fn drift_rps(&self) -> [f64; 3] {
        self.drift_rps
    }

    /// The drift estimate as it stood at `t_s` (the newest update at or before it; the current
    /// one when none is kept that old): what the estimator's step from `t_s` takes, whenever
    /// the pick-offs after `t_s` arrived.
    pub fn drift_at(&self, t_s: f64) -> [f64; 3] {
        let k = self.history.partition_point(|s| s.t_s <= t_s + crate::fusion::STAMP_TOL_S);
        k.checked_sub(1).and_then(|i| self.history.get(i)).map_or(self.drift_rps, |s| s.drift_rps)
    }

    /// The forced error so far (velocity, angles, position, … in `platform11` order).
    pub fn response(&self) -> &SVector<f64, N> {
        &self.response
    }

    /// Time of the last update, s (NaN before the first).
    pub fn time_s(&self) -> f64 {
        self.t_s
    }

    /// Take the instantaneous drifts of gyros 1 and 2 at `t_s` and advance the response with the
    /// system matrix `a` of the current flight conditions.
    pub fn update(&mut self, t_s: f64, drift_gyro_rps: [f64; 2], a: &SMatrix<f64, N, N>) {
        if !self.t_s.is_finite() {
            self.t0_s = t_s;
            self.t_s = t_s;
            let inst = self.axes.to_axes([drift_gyro_rps[0], drift_gyro_rps[1], 0.0]);
            if inst.iter().all(|v| v.abs() <= self.cfg.max_instant_drift_rps) {
                self.drift_rps = inst;
            }
            return self.remember();
        }
        let dt = t_s - self.t_s;
        if !(dt > 0.0) || !drift_gyro_rps.iter().all(|v| v.is_finite()) {
            return;
        }
        let mut inst = self.axes.to_axes([drift_gyro_rps[0], drift_gyro_rps[1], 0.0]);
        if inst.iter().any(|v| v.abs() > self.cfg.max_instant_drift_rps) {
            // the mean goes on with what it had; the response still integrates over the gap
            self.outliers += 1;
            inst = self.drift_rps;
        }
        // running mean until one time constant has passed, first order after
        let k = (1.0 - (-dt / self.cfg.lowpass_s).exp()).max(dt / (t_s - self.t0_s));
        let drift: [f64; 3] = std::array::from_fn(|i| self.drift_rps[i] + k * (inst[i] - self.drift_rps[i]));
        let response = forced_step(a, &self.response, drift, dt);
        // an overflow anywhere leaves the compensation as it was rather than poisoning the INS
        if drift.iter().all(|v| v.is_finite()) && response.iter().all(|v| v.is_finite()) {
            self.drift_rps = drift;
            self.response = response;
        }
        self.t_s = t_s;
        self.remember();
    }

    fn remember(&mut self) {
        self.history.push_back(State { t_s: self.t_s, drift_rps: self.drift_rps, response: self.response });
    }

    /// Forget the states before `t_s`, keeping the newest at or before it.
    pub fn forget_before(&mut self, t_s: f64) {
        while self.history.len() >= 2 && self.history[1].t_s <= t_s {
            self.history.pop_front();
        }
    }

    /// The response at the INS stamp `t` from the state of its fusion horizon — the newest update
    /// at or before `t − horizon_s` — carried to `t` by the model under `cond` (within
    /// `horizon_s + 1` s; as it stands beyond, or where the model refuses `cond`). A pick-off
    /// newer than the horizon does not change it, so the INS sample's correction is the same
    /// whenever the precession samples arrive within `horizon_s` of their stamps: node and replay
    /// agree bit for bit (issue 22). `None` before the first update of that horizon.
    pub fn response_from_horizon(&self, t: f64, horizon_s: f64, cond: &FlightConditions, model: &Platform11) -> Option<SVector<f64, N>> {
        let k = self.history.partition_point(|s| s.t_s <= t - horizon_s + crate::fusion::STAMP_TOL_S);
        let s = self.history.get(k.checked_sub(1)?)?;
        let dt = t - s.t_s;
        if dt == 0.0 || dt.abs() > horizon_s + 1.0 || model.check_conditions(cond).is_err() {
            return Some(s.response);
        }
        let r = forced_step(&model.system_matrix(cond), &s.response, s.drift_rps, dt);
        Some(if r.iter().all(|v| v.is_finite()) { r } else { s.response })
    }
}

/// Where the compensation applies: the one place that decides it.
impl Compensator {
    /// Whether the compensation is on (it then takes the precession angles).
    pub fn enabled(&self) -> bool {
        self.cfg.enabled
    }

    /// It corrects the INS output (`apply: output`) and has a drift estimate to do it with.
    pub fn applies_to_output(&self) -> bool {
        self.cfg.enabled && self.cfg.apply == Apply::Output && self.t_s.is_finite()
    }

    /// It is a known input of the estimator's model (`apply: filter_input`) and has a drift
    /// estimate to give.
    pub fn applies_to_filter(&self) -> bool {
        self.cfg.enabled && self.cfg.apply == Apply::FilterInput && self.t_s.is_finite()
    }

    /// The response carried from the last update to `t` by the model under `cond` (either way,
    /// within `max_latency_s + 1` s; as it stands beyond, or where the model refuses `cond`), so
    /// the correction does not depend on whether the INS or the precession sample of a stamp
    /// arrived first.
    pub fn response_at(&self, t: f64, cond: &FlightConditions, model: &Platform11, max_latency_s: f64) -> SVector<f64, N> {
        let dt = t - self.t_s;
        if dt == 0.0 || dt.abs() > max_latency_s + 1.0 || model.check_conditions(cond).is_err() {
            return self.response;
        }
        let a = model.system_matrix(cond);
        let r = forced_step(&a, &self.response, self.drift_rps, dt);
        if r.iter().all(|v| v.is_finite()) {
            r
        } else {
            self.response
        }
    }

    /// `filter_input`: what to take off the estimate at `from_s` before the estimator's step to
    /// `t` so that after the step it carries the drift's effect, `B·u·dt + ½·A·B·u·dt²` (the step
    /// carries what is added by Φ: Φ⁻¹ of the input is `B·u·dt − ½·A·B·u·dt²`). `None` when it
    /// does not apply.
    pub fn before_filter_step(&self, from_s: f64, t: f64, cond: &FlightConditions, model: &Platform11) -> Option<SVector<f64, N>> {
        if !self.applies_to_filter() {
            return None;
        }
        let dt = t - from_s;
        (dt > 0.0 && model.check_conditions(cond).is_ok()).then(|| known_input(&model.system_matrix(cond), self.drift_at(from_s), -dt))
    }
}

/// One step of `ẋ = A x + B u` with `u` (the drift on α, β, ψ) constant over `dt`: the
/// homogeneous part by a Taylor-4 series (mat-vec), the input to second order.
pub fn forced_step(a: &SMatrix<f64, N, N>, x: &SVector<f64, N>, u: [f64; 3], dt: f64) -> SVector<f64, N> {
    let mut term = *x;
    let mut sum = *x;
    for n in 1..=4 {
        term = a * term * (dt / n as f64);
        sum += term;
    }
    sum + known_input(a, u, dt)
}

/// `∫₀^dt e^(A s) B u ds` to second order: what a constant drift `u` adds over `dt`.
pub fn known_input(a: &SMatrix<f64, N, N>, u: [f64; 3], dt: f64) -> SVector<f64, N> {
    let mut bu = SVector::<f64, N>::zeros();
    for i in 0..3 {
        bu[ALPHA + i] = u[i];
    }
    bu * dt + a * bu * (0.5 * dt * dt)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::PlatformParams;

    /// A constant drift ε on α gives the Schuler response of §3.2 (3.2.7): the north position
    /// error `R ε (t − sin ω₀t/ω₀)` (magnitude), here through the full model at rest on the equator.
    #[test]
    fn constant_drift_gives_the_schuler_path_error() {
        let m = Platform11::new(PlatformParams { drift_markov_per_s: 0.0, ..Default::default() }).unwrap();
        let r = m.earth_radius_m();
        let a = m.system_matrix(&FlightConditions::default());
        let mut c = Compensator::new(CompensationConfig::default(), AxisMap::default());
        let eps = 7.8e-8;
        let dt = 0.5;
        let n = 2400; // 20 min
        for k in 0..=n {
            c.update(k as f64 * dt, [eps, 0.0], &a);
        }
        let t = n as f64 * dt;
        let w0 = (crate::model::GRAVITY_MPS2 / r).sqrt();
        let expect = r * eps * (t - (w0 * t).sin() / w0);
        let got = c.response()[crate::model::platform::DLAT] * r;
        assert!((got.abs() - expect).abs() < 2e-3 * expect, "path error {got} m vs (3.2.7) {expect} m");
        assert_eq!(c.drift_rps(), [eps, 0.0, 0.0]);
    }

    #[test]
    fn the_compensation_applies_only_where_it_is_set_and_once_it_has_a_drift() {
        let axes = AxisMap::default();
        let a = SMatrix::<f64, N, N>::zeros();
        for (enabled, apply, out, filt) in [
            (true, Apply::Output, true, false),
            (true, Apply::FilterInput, false, true),
            (false, Apply::Output, false, false),
            (false, Apply::FilterInput, false, false),
        ] {
            let mut c = Compensator::new(CompensationConfig { enabled, apply, ..Default::default() }, axes);
            assert!(!c.applies_to_output() && !c.applies_to_filter(), "nothing before the first drift");
            c.update(1.0, [1e-7, 0.0], &a);
            assert_eq!((c.applies_to_output(), c.applies_to_filter()), (out, filt), "{enabled} {apply:?}");
        }
    }

    #[test]
    fn the_filter_input_is_taken_off_before_the_step_by_the_step_s_own_length() {
        let m = Platform11::new(PlatformParams::default()).unwrap();
        let cond = FlightConditions::default();
        let mut c = Compensator::new(CompensationConfig { apply: Apply::FilterInput, ..Default::default() }, AxisMap::default());
        c.update(0.0, [2e-7, 0.0], &m.system_matrix(&cond));
        let d = c.before_filter_step(0.0, 2.0, &cond, &m).expect("applies");
        assert_eq!(d, known_input(&m.system_matrix(&cond), c.drift_rps(), -2.0));
        assert!(c.before_filter_step(2.0, 2.0, &cond, &m).is_none(), "no step, nothing to add");
    }

    #[test]
    fn the_response_is_carried_to_the_stamp_within_the_horizon_only() {
        let m = Platform11::new(PlatformParams::default()).unwrap();
        let cond = FlightConditions::default();
        let mut c = Compensator::new(CompensationConfig::default(), AxisMap::default());
        let a = m.system_matrix(&cond);
        for k in 0..100 {
            c.update(k as f64 * 0.1, [1e-7, 0.0], &a);
        }
        let t = c.time_s();
        assert_eq!(c.response_at(t, &cond, &m, 1.0), *c.response());
        assert_eq!(c.response_at(t + 5.0, &cond, &m, 1.0), *c.response(), "beyond the horizon: as it stands");
        assert_eq!(c.response_at(t + 0.5, &cond, &m, 1.0), forced_step(&a, c.response(), c.drift_rps(), 0.5));
    }
}
