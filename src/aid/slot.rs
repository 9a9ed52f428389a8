//! A source in the pipeline: its model ([`SourceModel`]), its estimator, its gate and its status
//! ([`AidSlot`], the one writer of that status), and the estimate every slot takes over and hands
//! back ([`SharedEstimate`]).

use super::{Aid, AidId, AidSample, AidStatus, GateConfig, LastSample, Rejection, SampleError, W};
use crate::estimate::observability::LiveObservability;
use crate::estimate::{registry, BuildContext, Estimate, EstimateError, EstimatorSpec, Gaussian, Measurement, OverloadFeed, StepReport};
use crate::measure::InsSample;
use crate::model::platform::PLATFORM11_STATES as N;
use crate::model::{transition, Discretisation, ErrorModel, FlightConditions, Platform11};
use nalgebra::SMatrix;
use serde::{Deserialize, Serialize};
use std::cell::RefCell;
use std::rc::Rc;

/// A measurement formed by a source, with what it noticed on the way.
pub struct Formed<const M: usize> {
    pub meas: Measurement<N, M>,
    /// The stated covariance was raised to the source's floor.
    pub floored: bool,
}

/// What a source knows how to do: validate its sample and form `z = H x + v` against the INS
/// solution at the sample's stamp.
pub trait SourceModel<const M: usize> {
    const ID: AidId;
    type Sample;
    /// This source's sample, if `sample` is one.
    fn sample(sample: &AidSample) -> Option<&Self::Sample>;
    /// Validate the sample by itself (finite, in range, a usable covariance) — on arrival, so a
    /// bad message is refused and counted when it comes, not later at the fusion horizon.
    fn check(&self, sample: &Self::Sample) -> Result<(), SampleError>;
    /// Form the measurement of a sample that passed [`SourceModel::check`] against the INS at
    /// its stamp. `Err` carries why it is unusable after all.
    fn form(&self, sample: &Self::Sample, ins: &InsSample, earth_radius_m: f64) -> Result<Formed<M>, SampleError>;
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
}

/// The pipeline's estimate: what every slot takes over and hands back.
pub struct SharedEstimate {
    pub estimate: Gaussian<N>,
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

/// The result of a fusion attempt, dimension-erased for outputs (read back from `navc replay`'s
/// output by `navc plot`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct UpdateReport {
    pub source: AidId,
    pub t_s: f64,
    pub fused: bool,
    pub gated: bool,
    pub innovation: Vec<f64>,
    pub innovation_std: Vec<f64>,
    #[serde(deserialize_with = "nan_from_null")]
    pub nis: f64,
    /// NIS over the gate threshold (NaN without a gate).
    #[serde(deserialize_with = "nan_from_null")]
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

/// JSON writes NaN as `null`: read it back as NaN.
fn nan_from_null<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Option::<f64>::deserialize(d).map(|v| v.unwrap_or(f64::NAN))
}

/// What building a slot's estimator needs besides the source.
#[derive(Clone)]
pub struct EstimatorSetup {
    pub model: Platform11,
    pub disc: Discretisation,
    pub prior: Gaussian<N>,
    pub q: SMatrix<f64, W, W>,
    /// `Some(r)`: built to take over from running estimators, whose GNSS velocity innovations
    /// had variance `r` (NaN: none yet) — see `BuildContext::handover_r`. `None`: a fresh start.
    pub handover_r: Option<f64>,
}

/// An estimator of measurement dimension `M`, owned by one source or shared by several of that
/// dimension ([`build_aids`] says which).
pub type SharedEstimator<const M: usize> = Rc<RefCell<Box<dyn Estimate<N, M>>>>;

/// Build the shared estimator of dimension `M` (`h`: a typical measurement of that dimension).
pub fn shared_estimator<const M: usize>(
    spec: &EstimatorSpec,
    cx: &EstimatorSetup,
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
            handover_r: cx.handover_r,
        },
    )?;
    Ok(Rc::new(RefCell::new(est)))
}

/// A source, its (shared) estimator, its gate and its status.
pub struct AidSlot<S, const M: usize> {
    source: S,
    gate: GateConfig,
    est: SharedEstimator<M>,
    /// The overload observer of the estimator's window, fed by the first slot of an estimator
    /// (once per velocity sample).
    overload: Option<OverloadFeed>,
    /// The gate's NIS threshold, computed once (the chi-square quantile is not cheap).
    threshold: Option<f64>,
    status: AidStatus,
    /// Standard deviations after the last fused sample (what a lock-out recovery widens from).
    last_fused_sd: Option<[f64; N]>,
}

impl<S: SourceModel<M>, const M: usize> AidSlot<S, M> {
    /// `feeds_overload`: this slot feeds the estimator's overload observer (the first slot of an
    /// estimator shared by several, so each velocity sample is taken once).
    pub fn new(source: S, gate: GateConfig, enabled: bool, est: &SharedEstimator<M>, feeds_overload: bool) -> Self {
        let status = AidStatus::new(S::ID, enabled);
        let overload = if feeds_overload { est.borrow().overload() } else { None };
        AidSlot { source, threshold: gate.threshold(M), gate, est: Rc::clone(est), overload, status, last_fused_sd: None }
    }

    fn update_report(&self, r: &StepReport<M>, observability: Option<[f64; N]>, frozen: [bool; N], recovered: bool) -> UpdateReport {
        let thr = self.threshold;
        UpdateReport {
            source: S::ID,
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
    fn id(&self) -> AidId {
        S::ID
    }
    fn check(&self, sample: &AidSample) -> Result<(), SampleError> {
        match S::sample(sample) {
            Some(s) => self.source.check(s),
            None => Err(SampleError::NotThisSource(S::ID)),
        }
    }
    fn status(&self) -> &AidStatus {
        &self.status
    }
    fn refuse(&mut self, why: Rejection, stamp_s: f64) {
        self.status.refuse(why, stamp_s);
    }
    fn on_time(&mut self) {
        self.status.on_time();
    }
    fn carry_status(&mut self, old: AidStatus) {
        self.status = self.status.carried(old);
    }
    fn set_enabled(&mut self, on: bool) {
        self.status.enabled = on;
    }
    fn gate_memory(&self) -> Option<[f64; N]> {
        self.last_fused_sd
    }
    fn carry_gate(&mut self, last_fused_sd: Option<[f64; N]>) {
        self.last_fused_sd = last_fused_sd;
    }
    fn estimator_name(&self) -> String {
        self.est.borrow().name().to_string()
    }
    fn observe_velocity(&mut self, t_s: f64, vel_enu_mps: [f64; 3]) {
        // a bad velocity only costs the window its overload estimate; the fusion judges the sample
        if let Some(o) = &self.overload {
            let _ = o.observe_velocity(t_s, vel_enu_mps);
        }
    }

    fn predict(&mut self, shared: &mut SharedEstimate, t_s: f64, cond: &FlightConditions) -> Result<(), EstimateError> {
        let mut est = self.est.borrow_mut();
        est.set_estimate(&shared.estimate)?;
        est.step(t_s, cond, None)?;
        shared.estimate = Gaussian { t_s, x: *est.state(), p: *est.covariance() };
        Ok(())
    }

    fn fuse(
        &mut self,
        shared: &mut SharedEstimate,
        sample: &AidSample,
        ins: &InsSample,
        t_s: f64,
        cond: &FlightConditions,
    ) -> Result<UpdateReport, Rejection> {
        self.status.received += 1;
        let stamp = sample.stamp_s();
        let formed = self.formed(shared, sample, ins).inspect_err(|r| self.status.reject(r.clone(), stamp))?;
        if formed.floored {
            self.status.floored += 1;
        }
        // a lock-out: everything from this source rejected for longer than the recovery time
        let recovered = self.status.locked_out(stamp, self.gate.recovery_s);
        let widened = recovered.then(|| self.widened(shared, &formed.meas.h, stamp));
        // the live degree over the fading window, this measurement included; it picks the states
        // to freeze for this update
        let observability = shared.live_degrees(&formed.meas.h, &formed.meas.r, t_s, cond);
        let frozen = self.frozen(shared, observability.as_ref());
        let (report, after) = self
            .step(shared, widened.as_ref(), &formed.meas, frozen, t_s, cond)
            .map_err(Rejection::Refused)
            .inspect_err(|r| self.status.reject(r.clone(), stamp))?;
        let out = self.update_report(&report, observability, frozen, recovered);
        // the prediction to t_s is taken either way; the measurement only when it passed the gate
        shared.estimate = after;
        self.record(&out, stamp, report.accepted, recovered, shared);
        Ok(out)
    }
}

impl<S: SourceModel<M>, const M: usize> AidSlot<S, M> {
    /// The measurement of a sample of this source, enabled, formed against the INS at its stamp.
    fn formed(&self, shared: &SharedEstimate, sample: &AidSample, ins: &InsSample) -> Result<Formed<M>, Rejection> {
        if !self.status.enabled {
            return Err(Rejection::Disabled);
        }
        let Some(own) = S::sample(sample) else { return Err(Rejection::Invalid(SampleError::NotThisSource(S::ID))) };
        self.source.form(own, ins, shared.model.earth_radius_m()).map_err(Rejection::Invalid)
    }

    /// The lock-out recovery's start: the estimate with the states the measurement sees widened
    /// — only to what the INS error could physically have grown to since the last fused sample,
    /// so a sensor drifting away faster than that stays rejected (a GNSS ramp), while an estimate
    /// that was merely overconfident is let back in.
    fn widened(&self, shared: &SharedEstimate, h: &SMatrix<f64, M, N>, stamp: f64) -> Gaussian<N> {
        let mut start = shared.estimate.clone();
        let since = (stamp - self.status.last_fused_s).max(0.0);
        let sd0 = self.last_fused_sd.unwrap_or_else(|| std::array::from_fn(|i| shared.initial_var[i].sqrt()));
        for i in 0..N {
            if h.column(i).iter().any(|v| *v != 0.0) {
                let v = start.p[(i, i)].max(shared.plausible_sd(i, &sd0, since).powi(2));
                for j in 0..N {
                    start.p[(i, j)] = 0.0;
                    start.p[(j, i)] = 0.0;
                }
                start.p[(i, i)] = v;
            }
        }
        start
    }

    /// The states left out of this update: below the live degree's threshold, and this source's
    /// consider states where the degree does not show them observable.
    fn frozen(&self, shared: &SharedEstimate, observability: Option<&[f64; N]>) -> [bool; N] {
        let mut frozen = [false; N];
        if let Some(d) = observability {
            if shared.freeze_below_degree > 0.0 {
                frozen = std::array::from_fn(|i| d[i] < shared.freeze_below_degree);
            }
        }
        for (i, min) in self.source.consider_states() {
            if observability.is_none_or(|d| d[i] < min) {
                frozen[i] = true;
            }
        }
        frozen
    }

    /// The estimator's step with the measurement, from `start` (a lock-out recovery) or the
    /// shared estimate; the estimate after it (a gated recovery goes on unwidened).
    fn step(
        &self,
        shared: &SharedEstimate,
        start: Option<&Gaussian<N>>,
        meas: &Measurement<N, M>,
        frozen: [bool; N],
        t_s: f64,
        cond: &FlightConditions,
    ) -> Result<(StepReport<M>, Gaussian<N>), EstimateError> {
        let mut est = self.est.borrow_mut();
        est.set_estimate(start.unwrap_or(&shared.estimate))?;
        est.set_frozen(frozen.iter().any(|&f| f).then_some(frozen));
        est.set_gate(self.threshold);
        let report = est.step(t_s, cond, Some(meas))?;
        let mut after = Gaussian { t_s, x: *est.state(), p: *est.covariance() };
        if start.is_some() && !report.accepted {
            // the widened covariance was only a question to the gate: the answer was no, so the
            // estimate goes on unwidened (a plain prediction to t_s), and the next attempt comes
            // after another gate.recovery_s of rejections, not on every sample
            if est.set_estimate(&shared.estimate).is_ok() && est.step(t_s, cond, None).is_ok() {
                after = Gaussian { t_s, x: *est.state(), p: *est.covariance() };
            } else {
                after = shared.estimate.clone();
            }
        }
        Ok((report, after))
    }

    /// The status after a judged sample (fused, or gated).
    fn record(&mut self, out: &UpdateReport, stamp: f64, accepted: bool, recovered: bool, shared: &SharedEstimate) {
        self.status.last = Some(LastSample {
            stamp_s: stamp,
            innovation: out.innovation.clone(),
            innovation_var: out.innovation_std.iter().map(|s| s * s).collect(),
            nis: out.nis,
            test_ratio: out.test_ratio,
            fused: accepted,
        });
        if accepted {
            self.last_fused_sd = Some(std::array::from_fn(|i| shared.estimate.p[(i, i)].max(0.0).sqrt()));
            self.status.fused += 1;
            self.status.fused_at(stamp);
            if recovered {
                self.status.gate_resets += 1;
            }
        } else {
            self.status.reject(Rejection::Gated, stamp);
            if recovered {
                self.status.rejecting_since_s = stamp;
            }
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
