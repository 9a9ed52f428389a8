//! Aiding sources: one module per source, each turning its samples into a measurement of the
//! shared INS-error state, gated by its own chi-square test and keeping its own status (after
//! PX4 EKF2's `estimator_aid_source`).
//!
//! A source ([`SourceModel`]) validates a sample and forms `z`, `H`, `R` of its own dimension
//! `M` against the INS solution at the sample's stamp. [`AidSlot`] wraps it with an estimator of
//! that dimension from the one registry (its own, so that an adaptive estimator adapts to this
//! source's innovations; the bank's is shared, see [`build_aids`]), its own gate and its
//! [`AidStatus`]; behind the object-safe [`Aid`] the pipeline holds slots of any dimension in one
//! list. The estimate itself ([`SharedEstimate`]) belongs to
//! the pipeline: a slot takes it over, fuses, and hands it back. A rejected sample — invalid,
//! gated, refused by the estimator — never changes it.
//!
//! Adding a source: a module with a [`SourceModel`] and its config, one line in
//! [`build_aids`], an [`crate::measure::Input`] variant, and its topic in `ros`.
//!
//! The state is `platform11` ([`crate::model::Platform11`]): velocity errors, platform angles,
//! drifts, latitude/longitude errors and the DISS scale-factor error.

pub mod diss;
pub mod gnss_fix;
pub mod gnss_velocity;
pub mod precession;

use crate::estimate::observability::LiveObservability;
use crate::estimate::{registry, BuildContext, Estimate, EstimateError, EstimatorSpec, Measurement, Prior, StepReport};
use crate::measure::{Input, InsSample};
use crate::model::{transition, Discretisation, ErrorModel, FlightConditions, Platform11};
use nalgebra::SMatrix;
use serde::{Deserialize, Serialize};
use std::cell::RefCell;
use std::rc::Rc;

/// State dimension of the pipeline's model.
pub const N: usize = 11;
/// Noise channels of the pipeline's model.
pub const W: usize = 5;

/// Why a sample is not used.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Rejection {
    /// The sample itself is unusable (non-finite, outside its documented range, a covariance
    /// that is not positive definite or not stated).
    Invalid(String),
    /// The normalised innovation exceeded the gate.
    Gated,
    /// The estimator refused the step (its state kept); the error says why.
    Refused(String),
    /// Older than the fusion horizon.
    Late,
    /// The same stamp as a sample already taken from this source.
    Duplicate,
    /// The source is disabled in the configuration.
    Disabled,
    /// Not used in this mode (the precession angles while external velocity is fresh).
    Standby,
    /// Used up to seat the autonomous reference (no update of its own).
    Seated,
}

impl Rejection {
    pub fn describe(&self) -> String {
        match self {
            Rejection::Invalid(w) => format!("invalid: {w}"),
            Rejection::Gated => "gated by the innovation test".into(),
            Rejection::Refused(w) => format!("refused by the estimator: {w}"),
            Rejection::Late => "older than the fusion horizon".into(),
            Rejection::Duplicate => "duplicate stamp".into(),
            Rejection::Disabled => "source disabled".into(),
            Rejection::Standby => "not used in this mode".into(),
            Rejection::Seated => "seated the pick-off reference".into(),
        }
    }
}

/// Settings every source has (under its own key, e.g. `filter.gnss_velocity`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GateConfig {
    /// Chi-square gate probability on the NIS (dof = the measurement's dimension); a sample
    /// whose NIS exceeds the quantile is rejected. `null` = no gate. Default 0.9999 (a
    /// consistent filter loses 1 sample in 10 000).
    pub gate_probability: Option<f64>,
    /// After this long of rejecting every sample of the source (by stamp), the states the source
    /// measures get their initial uncertainty back so it can be fused again: the estimate, not
    /// the sensor, was wrong (a lock-out). 0 = never. Default 30 s — longer than a sensor fault
    /// worth rejecting lasts, shorter than an INS error takes to grow by a gate's width.
    pub gate_recovery_s: f64,
}

impl Default for GateConfig {
    fn default() -> Self {
        GateConfig { gate_probability: Some(0.9999), gate_recovery_s: 30.0 }
    }
}

impl GateConfig {
    pub fn validate(&self, prefix: &str) -> Result<(), (String, String)> {
        if let Some(p) = self.gate_probability {
            if !(p > 0.0 && p < 1.0) {
                return Err((format!("{prefix}.gate_probability"), "must be in (0, 1) or null".into()));
            }
        }
        if !(self.gate_recovery_s.is_finite() && self.gate_recovery_s >= 0.0) {
            return Err((format!("{prefix}.gate_recovery_s"), "must be finite and ≥ 0".into()));
        }
        Ok(())
    }

    pub(crate) fn threshold(&self, m: usize) -> Option<f64> {
        self.gate_probability.map(|p| crate::stats::chi2_quantile(p, m as f64))
    }
}

/// The last sample a source saw, as judged.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct LastSample {
    pub stamp_s: f64,
    /// `z − H x̄`, SI.
    pub innovation: Vec<f64>,
    /// Diagonal of `S = H P⁻ Hᵀ + R`.
    pub innovation_var: Vec<f64>,
    pub nis: f64,
    /// NIS over the gate threshold (< 1 passes); NaN without a gate.
    pub test_ratio: f64,
    pub fused: bool,
}

/// What a source has done (PX4's `estimator_aid_source` in spirit).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AidStatus {
    pub name: &'static str,
    pub enabled: bool,
    /// Samples offered to the source.
    pub received: u64,
    pub fused: u64,
    pub rejected_gate: u64,
    pub rejected_invalid: u64,
    pub refused: u64,
    pub late: u64,
    pub duplicate: u64,
    /// Samples whose stated covariance was below the source's floor (raised to it).
    pub floored: u64,
    /// Lock-out recoveries (`gate_recovery_s`).
    pub gate_resets: u64,
    /// Samples rejected (gate or estimator) since the last fused one.
    pub consecutive_rejections: u64,
    /// Stamp of the last fused sample, s (−∞ before the first).
    pub last_fused_s: f64,
    /// Stamp of the first rejection of the current run of rejections, s.
    pub rejecting_since_s: f64,
    pub last: Option<LastSample>,
    pub last_rejection: Option<Rejection>,
}

impl AidStatus {
    pub(crate) fn new(name: &'static str, enabled: bool) -> Self {
        AidStatus {
            name,
            enabled,
            received: 0,
            fused: 0,
            rejected_gate: 0,
            rejected_invalid: 0,
            refused: 0,
            late: 0,
            duplicate: 0,
            floored: 0,
            gate_resets: 0,
            consecutive_rejections: 0,
            last_fused_s: f64::NEG_INFINITY,
            rejecting_since_s: f64::NAN,
            last: None,
            last_rejection: None,
        }
    }

    /// Record a rejection of the sample stamped `stamp_s`. Invalid, gated and refused samples
    /// make a run of rejections (what turns the source's status to WARN, and what a lock-out
    /// recovery measures); late, duplicate and disabled ones say nothing about the sensor.
    pub fn reject(&mut self, why: Rejection, stamp_s: f64) {
        match &why {
            Rejection::Invalid(_) => self.rejected_invalid += 1,
            Rejection::Gated => self.rejected_gate += 1,
            Rejection::Refused(_) => self.refused += 1,
            Rejection::Late => self.late += 1,
            Rejection::Duplicate => self.duplicate += 1,
            Rejection::Disabled | Rejection::Standby | Rejection::Seated => {}
        }
        let run = matches!(why, Rejection::Invalid(_) | Rejection::Gated | Rejection::Refused(_));
        if run {
            self.consecutive_rejections += 1;
            if self.consecutive_rejections == 1 {
                self.rejecting_since_s = stamp_s;
            }
        }
        // standing by is not a verdict on the sensor: the last real rejection stays visible
        if why != Rejection::Standby {
            self.last_rejection = Some(why);
        }
    }
}

/// A measurement formed by a source, with what it noticed on the way.
pub struct Formed<const M: usize> {
    pub meas: Measurement<N, M>,
    /// The stated covariance was raised to the source's floor.
    pub floored: bool,
}

/// What a source knows how to do: validate its sample and form `z = H x + v` against the INS
/// solution at the sample's stamp.
pub trait SourceModel<const M: usize> {
    fn name(&self) -> &'static str;
    /// Whether `input` is this source's.
    fn accepts(&self, input: &Input) -> bool;
    /// Validate the sample by itself (finite, in range, a usable covariance) — on arrival, so a
    /// bad message is refused and counted when it comes, not later at the fusion horizon.
    fn check(&self, input: &Input) -> Result<(), String>;
    /// Form the measurement of a sample that passed [`SourceModel::check`] against the INS at
    /// its stamp. `Err` carries why it is unusable after all.
    fn form(&self, input: &Input, ins: &InsSample, earth_radius_m: f64) -> Result<Formed<M>, String>;
    /// A typical H (the bank sizes its R grid from it).
    fn typical_h(&self) -> SMatrix<f64, M, N>;
    /// States this source would estimate only where the live observability degree shows it can:
    /// `(state, minimum degree)`. Below it (or with the degree off) the state is a Schmidt
    /// *consider* state for this update — its uncertainty enters the gain and the covariance,
    /// its estimate is not moved — so an unobservable bias cannot drag the estimate along a
    /// direction the measurement does not see.
    fn consider_states(&self) -> Vec<(usize, f64)> {
        Vec::new()
    }
    /// GNSS velocity feeds the overload-driven windows of every estimator.
    fn velocity_for_overload(&self, _input: &Input) -> Option<(f64, [f64; 3])> {
        None
    }
}

/// The pipeline's estimate: what every slot takes over and hands back.
pub struct SharedEstimate {
    pub estimate: Prior<N>,
    /// Live observability degree (fading information), when on.
    pub live: Option<LiveObservability<N>>,
    pub live_t_s: f64,
    /// States to freeze below this degree (0 = off).
    pub freeze_below_degree: f64,
    pub disc: Discretisation,
    pub model: Platform11,
    /// The prior's diagonal (the most a lock-out recovery restores).
    pub initial_var: [f64; N],
    /// Accelerometer noise of the model, m/s² (the recovery's growth bound).
    pub accel_std_mps2: f64,
}

/// The result of a fusion attempt, dimension-erased for outputs.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct UpdateReport {
    pub source: &'static str,
    pub t_s: f64,
    pub fused: bool,
    pub gated: bool,
    pub innovation: Vec<f64>,
    pub innovation_std: Vec<f64>,
    pub nis: f64,
    pub test_ratio: f64,
    pub q_hat: Option<f64>,
    pub window: Option<usize>,
    pub overload: Option<f64>,
    pub covariance_repaired: bool,
    pub observability: Option<[f64; N]>,
    pub frozen: [bool; N],
    /// This update followed a lock-out recovery.
    pub recovered: bool,
}

/// An aid source with its estimator, as the pipeline holds it.
pub trait Aid {
    fn name(&self) -> &'static str;
    fn accepts(&self, input: &Input) -> bool;
    /// [`SourceModel::check`].
    fn check(&self, input: &Input) -> Result<(), String>;
    fn status(&self) -> &AidStatus;
    fn status_mut(&mut self) -> &mut AidStatus;
    /// Fuse one sample at `t_s` (> the shared estimate's time) with the INS solution at its
    /// stamp. `Ok` when the estimator judged it (fused, or gated: `UpdateReport::gated`), `Err`
    /// when it never got that far.
    fn fuse(
        &mut self,
        shared: &mut SharedEstimate,
        input: &Input,
        ins: &InsSample,
        t_s: f64,
        cond: &FlightConditions,
    ) -> Result<UpdateReport, Rejection>;
    /// Propagate the shared estimate to `t_s` without a measurement (this slot's noise model).
    fn predict(&mut self, shared: &mut SharedEstimate, t_s: f64, cond: &FlightConditions) -> Result<(), EstimateError>;
    /// Feed a GNSS velocity to the estimator's overload-driven window.
    fn observe_velocity(&mut self, t_s: f64, vel_enu_mps: [f64; 3]);
    fn overload_velocity(&self, input: &Input) -> Option<(f64, [f64; 3])>;
    fn estimator_name(&self) -> String;
    /// The autonomous source, if this is it (the mode machine switches it on and off).
    fn as_autonomous(&mut self) -> Option<&mut precession::Autonomous> {
        None
    }
}

/// What building a slot's estimator needs besides the source.
#[derive(Clone)]
pub struct Build {
    pub model: Platform11,
    pub disc: Discretisation,
    pub prior: Prior<N>,
    pub q: SMatrix<f64, W, W>,
}

/// An estimator of measurement dimension `M`, owned by one source or shared by several of that
/// dimension ([`build_aids`] says which).
pub type SharedEstimator<const M: usize> = Rc<RefCell<Box<dyn Estimate<N, M>>>>;

/// Build the shared estimator of dimension `M` (`h`: a typical measurement of that dimension).
pub fn shared_estimator<const M: usize>(
    spec: &EstimatorSpec,
    cx: &Build,
    h: SMatrix<f64, M, N>,
) -> Result<SharedEstimator<M>, EstimateError> {
    let est = registry::build(
        spec,
        BuildContext {
            name: spec.kind().name().to_string(),
            model: &cx.model,
            disc: cx.disc,
            prior: cx.prior.clone(),
            q: cx.q,
            h,
            dt_hint_s: 1.0,
            gate_nis: None,
            q_schedule: Vec::new(),
        },
    )?;
    Ok(Rc::new(RefCell::new(est)))
}

/// A source, its (shared) estimator, its gate and its status.
pub struct AidSlot<S, const M: usize> {
    source: S,
    gate: GateConfig,
    est: SharedEstimator<M>,
    /// The first slot of an estimator feeds its overload window (once per velocity sample).
    owner: bool,
    /// The gate's NIS threshold, computed once (the chi-square quantile is not cheap).
    threshold: Option<f64>,
    status: AidStatus,
    /// Standard deviations after the last fused sample (what a lock-out recovery widens from).
    last_fused_sd: Option<[f64; N]>,
}

impl<S: SourceModel<M>, const M: usize> AidSlot<S, M> {
    pub fn new(source: S, gate: GateConfig, enabled: bool, est: &SharedEstimator<M>) -> Self {
        let status = AidStatus::new(source.name(), enabled);
        let owner = Rc::strong_count(est) == 1;
        AidSlot { source, threshold: gate.threshold(M), gate, est: Rc::clone(est), owner, status, last_fused_sd: None }
    }

    fn update_report(&self, r: &StepReport<M>, observability: Option<[f64; N]>, frozen: [bool; N], recovered: bool) -> UpdateReport {
        let thr = self.threshold;
        UpdateReport {
            source: self.source.name(),
            t_s: r.t_s,
            fused: r.accepted,
            gated: r.gated,
            innovation: r.innovation.iter().copied().collect(),
            innovation_std: (0..M).map(|i| r.innovation_cov[(i, i)].max(0.0).sqrt()).collect(),
            nis: r.nis,
            test_ratio: thr.map_or(f64::NAN, |t| r.nis / t),
            q_hat: r.q_hat,
            window: r.window,
            overload: r.overload,
            covariance_repaired: r.covariance_repaired,
            observability,
            frozen,
            recovered,
        }
    }
}

impl<S: SourceModel<M>, const M: usize> Aid for AidSlot<S, M> {
    fn name(&self) -> &'static str {
        self.source.name()
    }
    fn accepts(&self, input: &Input) -> bool {
        self.source.accepts(input)
    }
    fn check(&self, input: &Input) -> Result<(), String> {
        self.source.check(input)
    }
    fn status(&self) -> &AidStatus {
        &self.status
    }
    fn status_mut(&mut self) -> &mut AidStatus {
        &mut self.status
    }
    fn estimator_name(&self) -> String {
        self.est.borrow().name().to_string()
    }
    fn overload_velocity(&self, input: &Input) -> Option<(f64, [f64; 3])> {
        self.source.velocity_for_overload(input)
    }
    fn observe_velocity(&mut self, t_s: f64, vel_enu_mps: [f64; 3]) {
        // a bad velocity only costs the window its overload estimate; the fusion judges the sample
        if self.owner {
            let _ = self.est.borrow_mut().observe_velocity(t_s, vel_enu_mps);
        }
    }

    fn predict(&mut self, shared: &mut SharedEstimate, t_s: f64, cond: &FlightConditions) -> Result<(), EstimateError> {
        let mut est = self.est.borrow_mut();
        est.set_estimate(&shared.estimate)?;
        est.step(t_s, cond, None)?;
        shared.estimate = Prior { t_s, x: *est.state(), p: *est.covariance() };
        Ok(())
    }

    fn fuse(
        &mut self,
        shared: &mut SharedEstimate,
        input: &Input,
        ins: &InsSample,
        t_s: f64,
        cond: &FlightConditions,
    ) -> Result<UpdateReport, Rejection> {
        self.status.received += 1;
        let stamp = input.stamp_s();
        if !self.status.enabled {
            self.status.reject(Rejection::Disabled, stamp);
            return Err(Rejection::Disabled);
        }
        let earth = shared.model.earth_radius_m();
        let formed = match self.source.form(input, ins, earth) {
            Ok(f) => f,
            Err(why) => {
                let r = Rejection::Invalid(why);
                self.status.reject(r.clone(), stamp);
                return Err(r);
            }
        };
        if formed.floored {
            self.status.floored += 1;
        }
        // a lock-out: everything from this source rejected for longer than the recovery time
        let recovered = self.gate.gate_recovery_s > 0.0
            && self.status.consecutive_rejections > 0
            && stamp - self.status.rejecting_since_s >= self.gate.gate_recovery_s;
        let mut widened = None;
        if recovered {
            let mut start = shared.estimate.clone();
            // widen only to what the INS error could physically have grown to since the last
            // fused sample: a sensor drifting away faster than that stays rejected (a GNSS ramp),
            // while an estimate that was merely overconfident is let back in
            let since = (stamp - self.status.last_fused_s).max(0.0);
            let sd0 = self.last_fused_sd.unwrap_or_else(|| std::array::from_fn(|i| shared.initial_var[i].sqrt()));
            for i in 0..N {
                if formed.meas.h.column(i).iter().any(|v| *v != 0.0) {
                    let v = start.p[(i, i)].max(shared.plausible_sd(i, &sd0, since).powi(2));
                    for j in 0..N {
                        start.p[(i, j)] = 0.0;
                        start.p[(j, i)] = 0.0;
                    }
                    start.p[(i, i)] = v;
                }
            }
            widened = Some(start);
        }
        // the live degree over the fading window, this measurement included; it picks the states
        // to freeze for this update
        let mut frozen = [false; N];
        let observability = shared.live_degrees(&formed.meas.h, &formed.meas.r, t_s, cond);
        if let Some(d) = &observability {
            if shared.freeze_below_degree > 0.0 {
                frozen = std::array::from_fn(|i| d[i] < shared.freeze_below_degree);
            }
        }
        for (i, min) in self.source.consider_states() {
            if observability.as_ref().is_none_or(|d| d[i] < min) {
                frozen[i] = true;
            }
        }
        let refused = |s: &mut AidStatus, e: EstimateError| {
            let r = Rejection::Refused(e.to_string());
            s.reject(r.clone(), stamp);
            r
        };
        let mut est = self.est.borrow_mut();
        if let Err(e) = est.set_estimate(widened.as_ref().unwrap_or(&shared.estimate)) {
            return Err(refused(&mut self.status, e));
        }
        est.set_frozen(frozen.iter().any(|&f| f).then_some(frozen));
        est.set_gate(self.threshold);
        let report = match est.step(t_s, cond, Some(&formed.meas)) {
            Ok(r) => r,
            Err(e) => return Err(refused(&mut self.status, e)),
        };
        let mut after = Prior { t_s, x: *est.state(), p: *est.covariance() };
        let failed_recovery = recovered && !report.accepted;
        if failed_recovery {
            // the widened covariance was only a question to the gate: the answer was no, so the
            // estimate goes on unwidened (a plain prediction to t_s), and the next attempt comes
            // after another gate_recovery_s of rejections, not on every sample
            if est.set_estimate(&shared.estimate).is_ok() && est.step(t_s, cond, None).is_ok() {
                after = Prior { t_s, x: *est.state(), p: *est.covariance() };
            } else {
                after = shared.estimate.clone();
            }
        }
        drop(est);
        let out = self.update_report(&report, observability, frozen, recovered);
        self.status.last = Some(LastSample {
            stamp_s: stamp,
            innovation: out.innovation.clone(),
            innovation_var: out.innovation_std.iter().map(|s| s * s).collect(),
            nis: out.nis,
            test_ratio: out.test_ratio,
            fused: report.accepted,
        });
        // the prediction to t_s is taken either way; the measurement only when it passed the gate
        shared.estimate = after;
        if report.accepted {
            self.last_fused_sd = Some(std::array::from_fn(|i| shared.estimate.p[(i, i)].max(0.0).sqrt()));
            self.status.fused += 1;
            self.status.last_fused_s = stamp;
            self.status.consecutive_rejections = 0;
            self.status.rejecting_since_s = f64::NAN;
            if recovered {
                self.status.gate_resets += 1;
            }
            Ok(out)
        } else {
            self.status.reject(Rejection::Gated, stamp);
            if failed_recovery {
                self.status.rejecting_since_s = stamp;
            }
            Ok(out)
        }
    }
}

impl SharedEstimate {
    /// How far (1σ) state `i` can have drifted in `t_s` from standard deviations `sd0` by the
    /// physics of a platform INS: velocity errors grow with `g·tilt + accelerometer error`, tilts
    /// and azimuth with the gyro drift, position with the velocity error; drifts and the DISS
    /// scale factor are constants. Capped at the prior's σ.
    pub fn plausible_sd(&self, i: usize, sd0: &[f64; N], t_s: f64) -> f64 {
        use crate::model::platform::*;
        const G: f64 = 9.80665;
        let init = |k: usize| self.initial_var[k].sqrt();
        let dv = G * init(ALPHA).max(init(BETA)) * t_s + self.accel_std_mps2 * t_s;
        let grown = match i {
            DVX | DVY => sd0[i] + dv,
            ALPHA | BETA | PSI => sd0[i] + init(EX).max(init(EY)).max(init(EZ)) * t_s,
            DLAT | DLON => sd0[i] + (sd0[DVX].max(sd0[DVY]) * t_s + 0.5 * dv * t_s) / self.model.earth_radius_m(),
            _ => sd0[i],
        };
        grown.min(init(i)).max(sd0[i])
    }

    /// Add one measurement to the live observability degree (propagated to `t_s`).
    fn live_degrees<const M: usize>(
        &mut self,
        h: &SMatrix<f64, M, N>,
        r: &SMatrix<f64, M, M>,
        t_s: f64,
        cond: &FlightConditions,
    ) -> Option<[f64; N]> {
        let live = self.live.as_mut()?;
        let dt = if self.live_t_s.is_finite() { (t_s - self.live_t_s).max(0.0) } else { 0.0 };
        if dt > 0.0 {
            let a = self.model.system_matrix(cond);
            live.propagate(&transition(&(-a), dt, self.disc), dt);
        }
        self.live_t_s = t_s;
        live.add(h, r);
        Some(live.degrees())
    }
}

/// The sources of the pipeline, in a fixed order (the order of their status in diagnostics).
///
/// Which estimator a source gets: its own, for the estimators whose adaptation is about the
/// measurement (`kalman`; `adaptive`, whose Ĉ is this source's innovation covariance; `jazwinski`,
/// whose q̂ window would otherwise take the DISS samples' ill-conditioned q̂ into GNSS updates —
/// measured in docs/pipeline.md); one shared by every source of a dimension for the `bank`, whose
/// grid learns the INS's Q and must see every update.
pub fn build_aids(cfg: &crate::pipeline::PipelineConfig, spec: &EstimatorSpec, cx: &Build) -> Result<Vec<Box<dyn Aid>>, EstimateError> {
    let gnss = gnss_velocity::GnssVelocity::new(cfg.gnss_velocity);
    let diss = diss::Diss::new(cfg.diss);
    let fix = gnss_fix::GnssFix::new(cfg.gnss_fix);
    let shared = matches!(spec, EstimatorSpec::Bank(_)).then(|| shared_estimator::<2>(spec, cx, gnss.typical_h())).transpose()?;
    let own = |h: SMatrix<f64, 2, N>| -> Result<SharedEstimator<2>, EstimateError> {
        match &shared {
            Some(e) => Ok(Rc::clone(e)),
            None => shared_estimator::<2>(spec, cx, h),
        }
    };
    let (e_gnss, e_diss, e_fix) = (own(gnss.typical_h())?, own(diss.typical_h())?, own(fix.typical_h())?);
    let slots: Vec<Box<dyn Aid>> = vec![
        Box::new(AidSlot::new(gnss, cfg.gnss_velocity.gate(), cfg.gnss_velocity.enabled, &e_gnss)),
        Box::new(AidSlot::new(diss, cfg.diss.gate(), cfg.diss.enabled, &e_diss)),
        Box::new(AidSlot::new(fix, cfg.gnss_fix.gate(), cfg.gnss_fix.enabled, &e_fix)),
        Box::new(precession::Autonomous::new(cfg.autonomous, &cfg.spec_of(cfg.autonomous.estimator), cx)?),
    ];
    Ok(slots)
}

/// Symmetric 2×2 (or M×M) covariance from a row-major block, checked positive definite.
pub(crate) fn checked_cov<const M: usize>(c: SMatrix<f64, M, M>, what: &str) -> Result<SMatrix<f64, M, M>, String> {
    if !c.iter().all(|v| v.is_finite()) {
        return Err(format!("{what} is not finite"));
    }
    if (c - c.transpose()).abs().max() > 1e-9 * c.abs().max().max(1e-300) {
        return Err(format!("{what} is not symmetric"));
    }
    if c.cholesky().is_none() {
        return Err(format!("{what} is not positive definite"));
    }
    Ok(c)
}

/// Raise the eigenvalues of a positive-definite `c` to at least `floor` (variance): an
/// overconfident receiver must not collapse the filter. Returns whether anything was raised.
pub(crate) fn floor_cov<const M: usize>(c: &mut SMatrix<f64, M, M>, floor: f64) -> bool {
    if floor <= 0.0 {
        return false;
    }
    // the usual case first, without an eigen-decomposition: c − floor·I positive definite means
    // every eigenvalue is above the floor already
    if (*c - SMatrix::<f64, M, M>::identity() * floor).cholesky().is_some() {
        return false;
    }
    // dynamic for the eigen-decomposition (nalgebra's static one needs a typenum dimension)
    let eig = nalgebra::DMatrix::from_column_slice(M, M, c.as_slice()).symmetric_eigen();
    if eig.eigenvalues.iter().all(|&l| l >= floor) {
        return false;
    }
    let l = nalgebra::DVector::from_fn(M, |i, _| eig.eigenvalues[i].max(floor));
    let raised = &eig.eigenvectors * nalgebra::DMatrix::from_diagonal(&l) * eig.eigenvectors.transpose();
    *c = SMatrix::<f64, M, M>::from_fn(|i, j| 0.5 * (raised[(i, j)] + raised[(j, i)]));
    true
}
