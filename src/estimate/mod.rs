//! Estimators: one Kalman core ([`kalman`]) plus noise adapters that plug into it.
//!
//! A step with a measurement runs, in the seed's order (§3.1): predict the state `x̄ = Φx̂`; form
//! the innovation `ν = z − Hx̄` (independent of the noise); let the adapter choose the process
//! noise term from `ν` and `ΦPΦᵀ` (fixed `GQGᵀ`, `K_prev Ĉ K_prevᵀ` (3.1.30) or its excess over
//! `GQGᵀ`, `q̂·GQ_sGᵀ` (3.1.40) literal or thresholded);
//! `P⁻ = ΦPΦᵀ + that`; let the adapter choose the effective `R` (known `R`, or the gain rule of
//! (3.1.31) written as `R̂`); the one Joseph update; commit. Nothing is committed when any part
//! fails: the estimator is left exactly as it was and the error says why.
//!
//! Adapters: [`FixedNoise`] (`kalman`, 3.1.27), [`MonographAdaptive`] (3.1.30 with 3.1.31/3.1.32),
//! [`Jazwinski`] (3.1.38–3.1.41, single step or windowed). [`bank::MovingBank`] is the
//! noise-agnostic estimator that learns both Q and R (a moving-bank multiple-model filter whose
//! members are ordinary Kalman filters of this module).

pub mod bank;
pub mod jazwinski;
pub mod kalman;
pub mod monograph_adaptive;
pub mod observability;
pub mod registry;
pub mod window;

pub use bank::{BankConfig, MovingBank};
pub use jazwinski::{Jazwinski, ScaleConfig, ScaleRule};
pub use monograph_adaptive::{CovarianceMemory, GainRule, Injection, MonographAdaptive};
pub use registry::{AdaptiveParams, BankParams, BuildContext, EstimatorKind, EstimatorSpec, JazwinskiParams, KalmanParams};
pub use window::{OverloadFeed, OverloadWindow, OverloadWindowConfig, WindowShape, WindowSource};

use crate::model::{transition, Discretisation, ErrorModel, FlightConditions, ModelError};
use kalman::{
    all_finite, check_finite_diagonal, ensure_psd, gqgt_diag, innovation_stats_hp, is_psd, joseph_update_masked_hp, sandwich, symmetrise,
};
use nalgebra::{SMatrix, SVector};
use serde::Serialize;
use thiserror::Error;

/// Why a step was refused. The estimator state is unchanged whenever one of these is returned.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum EstimateError {
    #[error("{what} is not finite")]
    NonFinite { what: &'static str },
    #[error("time {got_s} s does not follow the estimator time {prev_s} s (dt must be > 0)")]
    TimeNotIncreasing { prev_s: f64, got_s: f64 },
    #[error("step of {dt_s} s is longer than the estimator's maximum {max_s} s")]
    StepTooLong { dt_s: f64, max_s: f64 },
    #[error("{what} is not a symmetric positive semi-definite covariance")]
    NotPsd { what: &'static str },
    #[error("innovation covariance is not positive definite")]
    InnovationCovarianceNotPd,
    #[error("{what} became non-finite or negative; the step was rolled back")]
    Diverged { what: &'static str },
    #[error(transparent)]
    Model(#[from] ModelError),
    #[error(transparent)]
    Window(#[from] window::WindowError),
}

/// Which noise statistics an estimator was given.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct NoiseKnowledge {
    pub knows_q: bool,
    pub knows_r: bool,
}

/// One measurement `z = Hx + v`, `v ~ N(0, R)`. `r` is the sensor's stated covariance; estimators
/// that do not know R ignore it.
#[derive(Clone, Debug, PartialEq)]
pub struct Measurement<const N: usize, const M: usize> {
    pub z: SVector<f64, M>,
    pub h: SMatrix<f64, M, N>,
    pub r: SMatrix<f64, M, M>,
}

impl<const N: usize, const M: usize> Measurement<N, M> {
    /// Finite z and H, PSD R.
    pub fn validate(&self) -> Result<(), EstimateError> {
        if !all_finite(self.z.as_slice()) {
            return Err(EstimateError::NonFinite { what: "measurement z" });
        }
        if !all_finite(self.h.as_slice()) {
            return Err(EstimateError::NonFinite { what: "measurement matrix H" });
        }
        if !is_psd(&self.r) {
            return Err(EstimateError::NotPsd { what: "measurement covariance R" });
        }
        Ok(())
    }
}

/// Branch of the seed's gain switch (3.1.31).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum GainBranch {
    /// `diag Ĉ > diag HP⁻Hᵀ`: `K = P⁻HᵀĈ⁻¹` (R implicitly `Ĉ − HP⁻Hᵀ`).
    Innovation,
    /// otherwise `K = P⁻Hᵀ(HP⁻Hᵀ)⁻¹` (R implicitly 0: the estimate latches onto z).
    Prior,
}

/// What one step did.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct StepReport<const M: usize> {
    pub t_s: f64,
    pub dt_s: f64,
    /// Whether a measurement was offered.
    pub measured: bool,
    /// Measurement used in the update (false when absent or gated).
    pub accepted: bool,
    /// Measurement refused by the chi-square gate.
    pub gated: bool,
    #[serde(serialize_with = "ser_vec")]
    pub innovation: SVector<f64, M>,
    #[serde(serialize_with = "ser_mat")]
    pub innovation_cov: SMatrix<f64, M, M>,
    pub nis: f64,
    /// Process-noise scale q̂ (Jazwinski) where the estimator has one.
    pub q_hat: Option<f64>,
    /// Innovation window in use.
    pub window: Option<usize>,
    /// Filtered load factor n behind the window, when overload-driven.
    pub overload: Option<f64>,
    /// Gain-switch branch of (3.1.31), for the seed's combined adaptive filter.
    pub branch: Option<GainBranch>,
    /// The update copied the measurement (`max|I − HK| < 1e-6`): the estimate latched onto z.
    pub latched: bool,
    /// P⁺ missed positive semi-definiteness by rounding and was projected back
    /// (`kalman::ensure_psd`, tolerance 1e-6 on the correlation eigenvalues).
    pub covariance_repaired: bool,
}

fn ser_vec<S: serde::Serializer, const M: usize>(v: &SVector<f64, M>, s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(v.iter())
}
fn ser_mat<S: serde::Serializer, const M: usize>(m: &SMatrix<f64, M, M>, s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq((0..M).map(|i| (0..M).map(|j| m[(i, j)]).collect::<Vec<_>>()))
}

/// The role every estimator plays, whatever its inside: the evaluation runner, the pipeline and
/// the benchmarks talk to this.
pub trait Estimate<const N: usize, const M: usize> {
    fn name(&self) -> &str;
    fn knowledge(&self) -> NoiseKnowledge;
    /// Settings worth reporting (window, policy, scales, …).
    fn params(&self) -> serde_json::Value;
    /// Advance to `t_s` (strictly after the current time) under `cond`, then update with `meas`.
    fn step(&mut self, t_s: f64, cond: &FlightConditions, meas: Option<&Measurement<N, M>>) -> Result<StepReport<M>, EstimateError>;
    /// The GNSS-overload observer of an overload-driven window (feed it GNSS velocity; `None`
    /// for a fixed window).
    fn overload(&self) -> Option<OverloadFeed>;
    fn state(&self) -> &SVector<f64, N>;
    fn covariance(&self) -> &SMatrix<f64, N, N>;
    fn time_s(&self) -> f64;
    /// Counts of the (3.1.31) branches `[innovation, prior]`, where the estimator has them.
    fn branch_counts(&self) -> Option<[u64; 2]> {
        None
    }
    /// States left out of the following updates (their gain rows zeroed), or `None` for all in.
    fn set_frozen(&mut self, frozen: Option<[bool; N]>);
    /// Take over an estimate (time, state, covariance) from elsewhere — another estimator of the
    /// same state fed by another measurement, or a restart — keeping what the estimator has
    /// learned about the noise. Refused (nothing changed) when the estimate is not valid.
    fn set_estimate(&mut self, estimate: &Gaussian<N>) -> Result<(), EstimateError>;
    /// The chi-square gate on the NIS for the following steps (`None`: no gate): one estimator
    /// may serve several sources, each with its own gate.
    fn set_gate(&mut self, threshold: Option<f64>);
}

/// What an adapter is shown before it picks the process noise.
pub struct PriorContext<'a, const N: usize, const W: usize, const M: usize> {
    /// Time the step ends at, s.
    pub t_s: f64,
    /// `ΦPΦᵀ` (no noise yet).
    pub phi_p_phit: &'a SMatrix<f64, N, N>,
    pub g: &'a SMatrix<f64, N, W>,
    pub h: &'a SMatrix<f64, M, N>,
    /// `z − HΦx̂`.
    pub innovation: &'a SVector<f64, M>,
    /// The measurement's stated R.
    pub r_nominal: &'a SMatrix<f64, M, M>,
    /// Window length in force at this step.
    pub window: usize,
}

/// Process-noise choice of an adapter for one step.
pub struct ProcessNoise<const N: usize> {
    pub qd: SMatrix<f64, N, N>,
    pub q_hat: Option<f64>,
}

/// A noise adapter: the piece that makes a Kalman filter adaptive. Proposals are pure (`&self`);
/// only [`NoiseAdapter::commit`] changes state, after the update has succeeded.
pub trait NoiseAdapter<const N: usize, const W: usize, const M: usize> {
    /// Per-step data carried from the proposal to the commit.
    type Pending;
    fn knowledge(&self) -> NoiseKnowledge;
    fn params(&self) -> serde_json::Value;
    /// Process noise for a step without a measurement.
    fn process_noise_predict_only(&self, t_s: f64, g: &SMatrix<f64, N, W>) -> SMatrix<f64, N, N>;
    /// Process noise for a step with a measurement.
    fn process_noise(&self, ctx: &PriorContext<N, W, M>) -> (ProcessNoise<N>, Self::Pending);
    /// Effective R for the gain, given `HP⁻Hᵀ`.
    fn measurement_noise(
        &self,
        pending: &Self::Pending,
        hph: &SMatrix<f64, M, M>,
        r_nominal: &SMatrix<f64, M, M>,
    ) -> (SMatrix<f64, M, M>, Option<GainBranch>);
    /// Record the step. `gain` is `None` when the measurement was gated.
    fn commit(&mut self, pending: Self::Pending, gain: Option<&SMatrix<f64, N, M>>, branch: Option<GainBranch>);
    fn branch_counts(&self) -> Option<[u64; 2]> {
        None
    }
}

/// `kalman` (3.1.27): configured Q (diagonal over the model's noise channels) and R (the
/// measurement's own unless overridden).
#[derive(Clone, Debug, PartialEq)]
pub struct FixedNoise<const W: usize, const M: usize> {
    q: SMatrix<f64, W, W>,
    /// `Some(diag)` when Q is diagonal (the usual case): G Q Gᵀ then skips the zeros of G.
    q_diag: Option<[f64; W]>,
    r_override: Option<SMatrix<f64, M, M>>,
    /// Known changes of Q: `(from_s, until_s, factor)` multiplies Q for steps ending in [from, until).
    schedule: Vec<(f64, f64, f64)>,
}

impl<const W: usize, const M: usize> FixedNoise<W, M> {
    pub fn new(q: SMatrix<f64, W, W>, r_override: Option<SMatrix<f64, M, M>>) -> Result<Self, EstimateError> {
        if !is_psd(&q) {
            return Err(EstimateError::NotPsd { what: "process noise Q" });
        }
        if let Some(r) = &r_override {
            if !is_psd(r) {
                return Err(EstimateError::NotPsd { what: "configured R" });
            }
        }
        Ok(FixedNoise { q, q_diag: kalman::diagonal_of(&q), r_override, schedule: Vec::new() })
    }

    /// Q known to change over time (e.g. a planned manoeuvre, or an oracle that knows the truth).
    pub fn with_schedule(mut self, schedule: Vec<(f64, f64, f64)>) -> Result<Self, EstimateError> {
        for &(a, b, f) in &schedule {
            if !(a.is_finite() && b.is_finite() && f.is_finite() && f >= 0.0 && b >= a) {
                return Err(EstimateError::NonFinite { what: "Q schedule" });
            }
        }
        self.schedule = schedule;
        Ok(self)
    }

    fn factor(&self, t_s: f64) -> f64 {
        self.schedule.iter().filter(|(a, b, _)| t_s >= *a && t_s < *b).map(|s| s.2).product()
    }

    fn gqgt<const N: usize>(&self, g: &SMatrix<f64, N, W>, t_s: f64) -> SMatrix<f64, N, N> {
        let f = if self.schedule.is_empty() { 1.0 } else { self.factor(t_s) };
        match &self.q_diag {
            Some(d) => gqgt_diag(g, &d.map(|v| v * f)),
            None => kalman::gqgt(g, &(self.q * f), None),
        }
    }
}

impl<const N: usize, const W: usize, const M: usize> NoiseAdapter<N, W, M> for FixedNoise<W, M> {
    type Pending = ();
    fn knowledge(&self) -> NoiseKnowledge {
        NoiseKnowledge { knows_q: true, knows_r: true }
    }
    fn params(&self) -> serde_json::Value {
        serde_json::json!({ "q_diag": (0..W).map(|i| self.q[(i, i)]).collect::<Vec<_>>(), "r": if self.r_override.is_some() { "configured" } else { "measurement" }, "schedule": self.schedule })
    }
    fn process_noise_predict_only(&self, t_s: f64, g: &SMatrix<f64, N, W>) -> SMatrix<f64, N, N> {
        self.gqgt(g, t_s)
    }
    fn process_noise(&self, ctx: &PriorContext<N, W, M>) -> (ProcessNoise<N>, ()) {
        (ProcessNoise { qd: self.gqgt(ctx.g, ctx.t_s), q_hat: None }, ())
    }
    fn measurement_noise(
        &self,
        _: &(),
        _hph: &SMatrix<f64, M, M>,
        r_nominal: &SMatrix<f64, M, M>,
    ) -> (SMatrix<f64, M, M>, Option<GainBranch>) {
        (self.r_override.unwrap_or(*r_nominal), None)
    }
    fn commit(&mut self, _: (), _: Option<&SMatrix<f64, N, M>>, _: Option<GainBranch>) {}
}

/// `(dt, Φ, G_d)` for a step from `t_prev_s` to `t_s`, with time, conditions and the resulting
/// matrices checked: the one place where a step's inputs are validated before discretisation.
pub fn discretise_step<Mdl: ErrorModel<N, W>, const N: usize, const W: usize>(
    model: &Mdl,
    disc: Discretisation,
    t_prev_s: f64,
    t_s: f64,
    max_dt_s: f64,
    cond: &FlightConditions,
) -> Result<(f64, SMatrix<f64, N, N>, SMatrix<f64, N, W>), EstimateError> {
    if !t_s.is_finite() {
        return Err(EstimateError::NonFinite { what: "time" });
    }
    let dt = t_s - t_prev_s;
    if !(dt > 0.0) || !dt.is_finite() {
        return Err(EstimateError::TimeNotIncreasing { prev_s: t_prev_s, got_s: t_s });
    }
    if dt > max_dt_s {
        return Err(EstimateError::StepTooLong { dt_s: dt, max_s: max_dt_s });
    }
    model.check_conditions(cond)?;
    let a = model.system_matrix(cond);
    if !all_finite(a.as_slice()) {
        return Err(EstimateError::NonFinite { what: "system matrix A" });
    }
    let phi = transition(&a, dt, disc);
    let g = model.noise_input(dt, disc);
    if !all_finite(phi.as_slice()) || !all_finite(g.as_slice()) {
        return Err(EstimateError::NonFinite { what: "transition matrix" });
    }
    Ok((dt, phi, g))
}

/// Default longest step an estimator accepts, s. A linearised INS error model propagated blind
/// for longer than this is not an estimate any more, and very long steps make ΦPΦᵀ lose its
/// positive semi-definiteness to rounding. `with_max_step` changes it.
pub const DEFAULT_MAX_STEP_S: f64 = 3600.0;

/// A Gaussian state estimate: time, mean and covariance (an estimator's initial or current one).
#[derive(Clone, Debug, PartialEq)]
pub struct Gaussian<const N: usize> {
    pub t_s: f64,
    pub x: SVector<f64, N>,
    pub p: SMatrix<f64, N, N>,
}

impl<const N: usize> Gaussian<N> {
    pub fn validate(&self) -> Result<(), EstimateError> {
        if !self.t_s.is_finite() {
            return Err(EstimateError::NonFinite { what: "initial time" });
        }
        if !self.x.iter().all(|v| v.is_finite()) {
            return Err(EstimateError::NonFinite { what: "initial state" });
        }
        if !is_psd(&self.p) {
            return Err(EstimateError::NotPsd { what: "initial covariance P0" });
        }
        Ok(())
    }
}

/// A single Kalman filter on a model, made adaptive (or not) by its noise adapter.
#[derive(Clone, Debug)]
pub struct Estimator<Mdl, A, const N: usize, const W: usize, const M: usize> {
    name: String,
    model: Mdl,
    disc: Discretisation,
    adapter: A,
    window: WindowSource,
    /// NIS above which a measurement is gated (None: no gate).
    gate_nis: Option<f64>,
    max_dt_s: f64,
    x: SVector<f64, N>,
    p: SMatrix<f64, N, N>,
    t_s: f64,
    frozen: Option<[bool; N]>,
}

impl<Mdl, A, const N: usize, const W: usize, const M: usize> Estimator<Mdl, A, N, W, M>
where
    Mdl: ErrorModel<N, W>,
    A: NoiseAdapter<N, W, M>,
{
    pub fn new(
        name: impl Into<String>,
        model: Mdl,
        disc: Discretisation,
        adapter: A,
        window: WindowSource,
        prior: Gaussian<N>,
    ) -> Result<Self, EstimateError> {
        prior.validate()?;
        if let WindowSource::Fixed(0) = window {
            return Err(EstimateError::Window(window::WindowError::BadSetting { key: "window", value: 0.0, why: "must be ≥ 1" }));
        }
        Ok(Estimator {
            name: name.into(),
            model,
            disc,
            adapter,
            window,
            gate_nis: None,
            max_dt_s: DEFAULT_MAX_STEP_S,
            x: prior.x,
            p: prior.p,
            t_s: prior.t_s,
            frozen: None,
        })
    }

    /// Chi-square gate: measurements with NIS above `threshold` are refused (counted in the report).
    pub fn with_gate(mut self, threshold: Option<f64>) -> Self {
        self.gate_nis = threshold;
        self
    }

    /// Longest accepted step, s (default [`DEFAULT_MAX_STEP_S`]); longer steps are `StepTooLong`.
    pub fn with_max_step(mut self, max_dt_s: f64) -> Self {
        if max_dt_s > 0.0 {
            self.max_dt_s = max_dt_s;
        }
        self
    }

    pub fn adapter(&self) -> &A {
        &self.adapter
    }

    pub fn model(&self) -> &Mdl {
        &self.model
    }

    /// Replace the window source (runtime switch); the adapter keeps its history.
    pub fn set_window(&mut self, window: WindowSource) {
        self.window = window;
    }

    /// Φ and G_d for a step, with every input checked.
    pub fn discretise(&self, t_s: f64, cond: &FlightConditions) -> Result<(f64, SMatrix<f64, N, N>, SMatrix<f64, N, W>), EstimateError> {
        discretise_step(&self.model, self.disc, self.t_s, t_s, self.max_dt_s, cond)
    }

    /// One step from a given transition (the benchmark and tests use this to bypass discretisation).
    pub fn step_with(
        &mut self,
        t_s: f64,
        dt: f64,
        phi: &SMatrix<f64, N, N>,
        g: &SMatrix<f64, N, W>,
        meas: Option<&Measurement<N, M>>,
    ) -> Result<StepReport<M>, EstimateError> {
        if let Some(m) = meas {
            m.validate()?;
        }
        self.step_validated(t_s, dt, phi, g, meas)
    }

    /// The step proper; the measurement has been validated.
    fn step_validated(
        &mut self,
        t_s: f64,
        dt: f64,
        phi: &SMatrix<f64, N, N>,
        g: &SMatrix<f64, N, W>,
        meas: Option<&Measurement<N, M>>,
    ) -> Result<StepReport<M>, EstimateError> {
        self.check_step(t_s, dt, phi, g)?;
        let pr = Prediction {
            t_s,
            dt,
            window: self.window.window_at(t_s).max(1),
            overload: self.window.load_factor(),
            x_bar: phi * self.x,
            p_bar: sandwich(phi, &self.p),
        };
        match meas {
            None => self.predict_only(&pr, g),
            Some(meas) => self.update(&pr, g, meas),
        }
    }

    /// Time, step length and transition usable.
    fn check_step(&self, t_s: f64, dt: f64, phi: &SMatrix<f64, N, N>, g: &SMatrix<f64, N, W>) -> Result<(), EstimateError> {
        if !t_s.is_finite() || !(t_s > self.t_s) || !(dt > 0.0) || !dt.is_finite() {
            return Err(EstimateError::TimeNotIncreasing { prev_s: self.t_s, got_s: t_s });
        }
        if dt > self.max_dt_s {
            return Err(EstimateError::StepTooLong { dt_s: dt, max_s: self.max_dt_s });
        }
        if !all_finite(phi.as_slice()) || !all_finite(g.as_slice()) {
            return Err(EstimateError::NonFinite { what: "transition matrix" });
        }
        Ok(())
    }

    /// A step without a measurement: the prediction with the adapter's predict-only noise.
    fn predict_only(&mut self, pr: &Prediction<N>, g: &SMatrix<f64, N, W>) -> Result<StepReport<M>, EstimateError> {
        let mut p = pr.p_bar + self.adapter.process_noise_predict_only(pr.t_s, g);
        symmetrise(&mut p);
        let repaired = ensure_psd(&mut p)?;
        self.x = pr.x_bar;
        self.p = p;
        self.t_s = pr.t_s;
        let mut report = pr.report(false, SVector::zeros(), None, None);
        report.covariance_repaired = repaired;
        Ok(report)
    }

    /// A step with a measurement: the adapter's noise, the gate, the Joseph update, the commit.
    fn update(&mut self, pr: &Prediction<N>, g: &SMatrix<f64, N, W>, meas: &Measurement<N, M>) -> Result<StepReport<M>, EstimateError> {
        let (t_s, x_bar, p_bar) = (pr.t_s, pr.x_bar, pr.p_bar);
        let innovation = meas.z - meas.h * x_bar;
        let ctx = PriorContext { t_s, phi_p_phit: &p_bar, g, h: &meas.h, innovation: &innovation, r_nominal: &meas.r, window: pr.window };
        let (noise, pending) = self.adapter.process_noise(&ctx);
        let mut p_prior = p_bar + noise.qd;
        symmetrise(&mut p_prior);
        check_finite_diagonal(&p_prior)?; // also catches a non-finite adaptive Q; P⁺ gets the full check
        let hp = meas.h * p_prior;
        let hph = hp * meas.h.transpose();
        let (r_eff, branch) = self.adapter.measurement_noise(&pending, &hph, &meas.r);
        if !all_finite(r_eff.as_slice()) {
            return Err(EstimateError::Diverged { what: "adaptive measurement noise" });
        }
        let mut report = pr.report(true, innovation, noise.q_hat, branch);
        if let Some(threshold) = self.gate_nis {
            if let Some((p_nominal, st)) = self.gate(threshold, pr, g, meas, &innovation)? {
                return self.commit_gated(report, pending, x_bar, p_nominal, st);
            }
        }
        let post = joseph_update_masked_hp(&x_bar, &p_prior, hp, &innovation, &meas.h, &r_eff, self.frozen.as_ref())?;
        report.accepted = true;
        report.latched = (SMatrix::<f64, M, M>::identity() - meas.h * post.k).abs().max() < 1e-6;
        report.covariance_repaired = post.repaired;
        report.innovation_cov = post.s;
        report.nis = post.nis;
        self.adapter.commit(pending, Some(&post.k), branch);
        self.x = post.x;
        self.p = post.p;
        self.t_s = t_s;
        Ok(report)
    }

    /// The chi-square gate, judged against the prior *before* this innovation adapted the noise
    /// (an adaptive filter would otherwise inflate Q or R until any outlier looks plausible):
    /// that prior and the innovation statistics when the measurement is refused.
    fn gate(
        &self,
        threshold: f64,
        pr: &Prediction<N>,
        g: &SMatrix<f64, N, W>,
        meas: &Measurement<N, M>,
        innovation: &SVector<f64, M>,
    ) -> Result<Option<(SMatrix<f64, N, N>, kalman::InnovationStats<N, M>)>, EstimateError> {
        let mut p_nominal = pr.p_bar + self.adapter.process_noise_predict_only(pr.t_s, g);
        symmetrise(&mut p_nominal);
        let st = innovation_stats_hp(meas.h * p_nominal, &meas.h, &meas.r, innovation)?;
        Ok((st.nis > threshold).then_some((p_nominal, st)))
    }

    /// A gated step: the prediction with the nominal prior is committed, the adapter told no gain.
    fn commit_gated(
        &mut self,
        mut report: StepReport<M>,
        pending: A::Pending,
        x_bar: SVector<f64, N>,
        p_nominal: SMatrix<f64, N, N>,
        st: kalman::InnovationStats<N, M>,
    ) -> Result<StepReport<M>, EstimateError> {
        let mut p_gated = p_nominal;
        report.covariance_repaired = ensure_psd(&mut p_gated)?;
        report.gated = true;
        report.innovation_cov = st.s;
        report.nis = st.nis;
        self.adapter.commit(pending, None, report.branch);
        self.x = x_bar;
        self.p = p_gated;
        self.t_s = report.t_s;
        Ok(report)
    }
}

/// What every step starts from: its time and length, the window in force, and the prediction
/// x̄ = Φx̂ with ΦPΦᵀ (no noise yet).
struct Prediction<const N: usize> {
    t_s: f64,
    dt: f64,
    window: usize,
    overload: Option<f64>,
    x_bar: SVector<f64, N>,
    p_bar: SMatrix<f64, N, N>,
}

impl<const N: usize> Prediction<N> {
    /// The step's report before the update (not accepted, not gated, no innovation statistics).
    fn report<const M: usize>(
        &self,
        measured: bool,
        innovation: SVector<f64, M>,
        q_hat: Option<f64>,
        branch: Option<GainBranch>,
    ) -> StepReport<M> {
        StepReport {
            t_s: self.t_s,
            dt_s: self.dt,
            measured,
            accepted: false,
            gated: false,
            innovation,
            innovation_cov: SMatrix::zeros(),
            nis: f64::NAN,
            q_hat,
            window: Some(self.window),
            overload: self.overload,
            branch,
            latched: false,
            covariance_repaired: false,
        }
    }
}

impl<Mdl, A, const N: usize, const W: usize, const M: usize> Estimate<N, M> for Estimator<Mdl, A, N, W, M>
where
    Mdl: ErrorModel<N, W>,
    A: NoiseAdapter<N, W, M>,
{
    fn name(&self) -> &str {
        &self.name
    }
    fn knowledge(&self) -> NoiseKnowledge {
        self.adapter.knowledge()
    }
    fn params(&self) -> serde_json::Value {
        serde_json::json!({
            "model": self.model.name(),
            "discretisation": self.disc,
            "window": self.window.describe(),
            "gate_nis": self.gate_nis,
            "adapter": self.adapter.params(),
        })
    }
    fn step(&mut self, t_s: f64, cond: &FlightConditions, meas: Option<&Measurement<N, M>>) -> Result<StepReport<M>, EstimateError> {
        // the measurement is checked first: a bad message is named as such whatever else is wrong
        if let Some(m) = meas {
            m.validate()?;
        }
        let (dt, phi, g) = self.discretise(t_s, cond)?;
        self.step_validated(t_s, dt, &phi, &g, meas)
    }
    fn overload(&self) -> Option<OverloadFeed> {
        self.window.overload()
    }
    fn set_frozen(&mut self, frozen: Option<[bool; N]>) {
        self.frozen = frozen.filter(|f| f.iter().any(|&x| x));
    }
    fn set_gate(&mut self, threshold: Option<f64>) {
        self.gate_nis = threshold;
    }
    fn set_estimate(&mut self, estimate: &Gaussian<N>) -> Result<(), EstimateError> {
        if estimate.t_s == self.t_s && estimate.x == self.x && estimate.p == self.p {
            return Ok(()); // its own output handed back
        }
        estimate.validate()?;
        self.x = estimate.x;
        self.p = estimate.p;
        self.t_s = estimate.t_s;
        Ok(())
    }
    fn state(&self) -> &SVector<f64, N> {
        &self.x
    }
    fn covariance(&self) -> &SMatrix<f64, N, N> {
        &self.p
    }
    fn time_s(&self) -> f64 {
        self.t_s
    }
    fn branch_counts(&self) -> Option<[u64; 2]> {
        self.adapter.branch_counts()
    }
}
