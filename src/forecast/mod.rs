//! Outage bridging by a self-organising forecaster of the INS errors (monograph §4.5–§4.6,
//! DIGEST §11, §16 V7).
//!
//! **What is forecast.** In aided flight the estimator's history holds the INS errors as
//! estimated. When external velocity is lost the pipeline propagates the estimate through its
//! model (`predict`); that is as good as the model. What the model leaves out (g-sensitive or
//! vibration drift, drift ramps, a drifting DISS scale factor, the free motion of the estimate's
//! own error) shows in the history as the *residual* of the model's free motion: with the
//! estimate x̂ at an anchor t_a, r(t) = x̂(t) − Φ(t, t_a)·x̂(t_a). Both sides of the anchor obey the
//! same ODE with r(t_a) = 0 — the response to what the model misses — so a smooth model of r
//! fitted *before* the anchor continues *after* it. The forecaster therefore
//!
//! 1. anchors at t_a = t_end − `test_s` and fits GMDH ([`gmdh`]) to r on τ < 0 (backward
//!    residuals), selecting by the external criterion on τ ∈ [0, test_s] — the forward residual
//!    there *is* the error `predict` made over a pseudo-outage of `test_s`, so the regularity
//!    Δ²(B) < 1 means "would have beaten predict";
//! 2. refuses a component whose Δ²(B) is not below `accept_regularity` (the output then stays
//!    `predict`'s: a model that failed its criterion is never used);
//! 3. re-estimates the accepted structures on the residual anchored at the newest sample t_b;
//! 4. during an outage from t_o corrects the predicted output by m(t − t_b) − m(t_o − t_b)
//!    (continuous at the outage's start: no step).
//!
//! The velocity errors (east, north) are modelled, each by its own GMDH run; the position
//! correction is their integral (δφ̇ = δV_N/R, δλ̇ = δV_E/(R cos φ)), in closed form from the
//! model's linear form — a position model of its own extrapolates a polynomial fitted to an
//! integral and diverges (measured in docs/bridging.md).
//!
//! **Measured arguments** (issue 21, `arguments` beyond `[time]`): the models are functions of τ
//! since the outage's start and of the filter model's responses to inputs the INS measures
//! (specific force, ground velocity), fitted on pseudo-outage windows and integrated through an
//! outage from the measured signals (`windows.rs`).
//!
//! **Off the hot path.** Models are built from a snapshot of the history by an [`Executor`]:
//! [`Inline`] (replay) builds when the result falls due, [`Threaded`] (the node) on a worker
//! thread. A build requested at stamp t takes effect at t + `build_delay_s`, in both: node and
//! replay use the same model from the same stamp (the node waits for its worker only if a build
//! took longer than `build_delay_s` of flight).

pub mod gmdh;
mod windows;

use crate::config::ConfigError;
use crate::model::platform::{ALPHA, BETA, DLAT, DLON, DVX, DVY, PSI};
use crate::model::{transition, Discretisation, ErrorModel, FlightConditions, Platform11, EARTH_RATE_RPS, GRAVITY_MPS2};
use gmdh::{Basis, Family, GmdhConfig, GmdhError, Model};
use nalgebra::SVector;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// The state size of the pipeline's model (platform11).
pub use crate::model::platform::PLATFORM11_STATES as N;
/// The error components forecast, in `platform11` order, and their names.
pub const COMPONENTS: [usize; 2] = [DVX, DVY];
pub const COMPONENT_NAMES: [&str; 2] = ["dvx", "dvy"];
/// What a correction moves: the velocity errors and, by their integral, the position errors.
pub const CORRECTED: [usize; 4] = [DVX, DVY, DLAT, DLON];

/// What corrects the output while no external velocity is fused (and no autonomous estimate).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Bridging {
    /// The filter's prediction corrected by the GMDH forecast of what its model misses.
    #[default]
    Gmdh,
    /// The filter's prediction alone.
    Predict,
}

/// A family of arguments the forecaster offers GMDH (`filter.bridging.arguments`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Argument {
    /// Functions of the time τ since the outage's start: polynomials, the Schuler and Earth-rate
    /// pairs (and the Foucault bands with `foucault_bands`).
    Time,
    /// The model's response, from zero at the outage's start, to a tilt-rate input on each
    /// platform axis (α, β, ψ) proportional to each measured specific-force component (f_E, f_N,
    /// f_U − g): a g-sensitive drift K·f carried into the velocity errors (9 arguments).
    SpecificForce,
    /// The model's response to a tilt-rate input on each axis growing as τ: a drift ramp (3).
    DriftRamp,
    /// The model's response to a velocity-error rate on each axis (east, north) proportional to
    /// each measured ground-velocity component: a speed-proportional error (4).
    GroundSpeed,
}

/// A measured quantity that drives an argument.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Signal {
    ForceEast,
    ForceNorth,
    /// f_U − g.
    ForceUpLessG,
    /// τ, s.
    Tau,
    VelEast,
    VelNorth,
}

impl Signal {
    fn value(self, cond: &FlightConditions, f_up_mps2: f64, tau_s: f64) -> f64 {
        match self {
            Signal::ForceEast => cond.accel_east_mps2,
            Signal::ForceNorth => cond.accel_north_mps2,
            Signal::ForceUpLessG => f_up_mps2 - GRAVITY_MPS2,
            Signal::Tau => tau_s,
            Signal::VelEast => cond.vel_east_mps,
            Signal::VelNorth => cond.vel_north_mps,
        }
    }
}

/// One argument of the windowed forecaster: the model's response to `signal` entering the
/// derivative of state `state` (unit coefficient; GMDH fits the coefficient).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Channel {
    pub state: usize,
    pub signal: Signal,
    pub family: Argument,
}

/// The arguments of the configured families, in a fixed order.
pub fn channels(arguments: &[Argument]) -> Vec<Channel> {
    let mut out = Vec::new();
    for &family in arguments {
        let mut add = |states: &[usize], signals: &[Signal]| {
            for &state in states {
                for &signal in signals {
                    out.push(Channel { state, signal, family });
                }
            }
        };
        match family {
            Argument::Time => {}
            Argument::SpecificForce => add(&[ALPHA, BETA, PSI], &[Signal::ForceEast, Signal::ForceNorth, Signal::ForceUpLessG]),
            Argument::DriftRamp => add(&[ALPHA, BETA, PSI], &[Signal::Tau]),
            Argument::GroundSpeed => add(&[DVX, DVY], &[Signal::VelEast, Signal::VelNorth]),
        }
    }
    out
}

impl Argument {
    fn gmdh_family(self) -> Family {
        match self {
            Argument::Time => Family::Polynomial,
            Argument::SpecificForce => Family::SpecificForce,
            Argument::DriftRamp => Family::DriftRamp,
            Argument::GroundSpeed => Family::GroundSpeed,
        }
    }
}

/// Forecaster settings (`filter.bridging`), SI.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct BridgingConfig {
    /// History kept, s. Default 3600.
    pub history_s: f64,
    /// History needed before the first model, s. Default 3000.
    pub min_history_s: f64,
    /// History sampling period, s. Default 1.
    pub sample_period_s: f64,
    /// A new model is requested this often in aided flight, s. Default 60.
    pub refresh_s: f64,
    /// A model requested at stamp t is used from t + this, s (node and replay alike). Default 10.
    pub build_delay_s: f64,
    /// The held-out pseudo-outage at the history's end, s. Default 1200 (the outage length the
    /// forecast is meant for: a model validated over 600 s was measured to diverge beyond it).
    pub test_s: f64,
    /// A component's model is used only if its held-out regularity Δ²(B) is below this (1 = no
    /// better than predict). Default 0.5.
    pub accept_regularity: f64,
    /// Pseudo-outages a model must pass: the first selects the structure (the held-out part of
    /// GMDH), each further one, `test_s` earlier, checks it re-estimated on the data before it
    /// only. Default 2.
    pub validation_origins: usize,
    /// Offer the Foucault side bands ω₀ ± u·sin φ in the basis. Default false: their beat with
    /// the Schuler pair has a period of a day, so over an hour of history they are collinear with
    /// it (and the polynomials) — they add ill-conditioning, not information, and were measured
    /// to let a model diverge on `gnss_outage` at 5 Hz (3.9× prediction's error; docs/bridging.md).
    pub foucault_bands: bool,
    /// The correction is clipped to this many of the prediction's own 1σ (per component, from
    /// the propagated covariance): a forecast is trusted to refine the prediction, not to
    /// overrule what the filter's covariance says it can be wrong by. Default 2.
    pub max_correction_sigma: f64,
    /// The forecast runs at most this long into an outage, s; later the correction is held where
    /// it got to. At most `test_s`, the horizon it was validated over. Default 1200.
    pub max_forecast_s: f64,
    /// A gap longer than this in the aided history starts it afresh, s. Default 10.
    pub max_history_gap_s: f64,
    /// The argument families GMDH selects among (`time`, `specific_force`, `drift_ramp`,
    /// `ground_speed`). `[time]` alone is issue 11's forecaster: a model of τ fitted to the
    /// residual before the anchor and extrapolated. With a measured argument the model is fitted
    /// to the errors `predict` made over pseudo-outage windows of `test_s` in the history, as a
    /// function of τ and of the arguments, which the INS keeps measuring through an outage.
    /// Default [time]: with the measured families every model was refused on every shipped
    /// outage flight and seed (docs/bridging.md, issue 21), so they change nothing there.
    pub arguments: Vec<Argument>,
    /// With a measured argument: a pseudo-outage window of `test_s` starts every this often in the
    /// history, s. Default 120.
    pub window_step_s: f64,
    pub gmdh: GmdhConfig,
}

impl Default for BridgingConfig {
    fn default() -> Self {
        BridgingConfig {
            history_s: 3600.0,
            min_history_s: 3000.0,
            sample_period_s: 1.0,
            refresh_s: 60.0,
            build_delay_s: 10.0,
            test_s: 1200.0,
            accept_regularity: 0.5,
            validation_origins: 2,
            foucault_bands: false,
            max_correction_sigma: 2.0,
            max_forecast_s: 1200.0,
            max_history_gap_s: 10.0,
            arguments: vec![Argument::Time],
            window_step_s: 120.0,
            gmdh: GmdhConfig::default(),
        }
    }
}

impl BridgingConfig {
    /// Every value in range; `prefix` is the key path of this block (`filter.bridging`).
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        let bad = |key: &str, why: String| Err(ConfigError::at(prefix, key, why));
        for (key, v) in [
            ("history_s", self.history_s),
            ("min_history_s", self.min_history_s),
            ("sample_period_s", self.sample_period_s),
            ("refresh_s", self.refresh_s),
            ("build_delay_s", self.build_delay_s),
            ("test_s", self.test_s),
            ("max_forecast_s", self.max_forecast_s),
            ("max_history_gap_s", self.max_history_gap_s),
            ("max_correction_sigma", self.max_correction_sigma),
            ("window_step_s", self.window_step_s),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(key, format!("must be finite and > 0 (got {v})"));
            }
        }
        if self.history_s > 6.0 * 3600.0 {
            return bad("history_s", format!("must be ≤ 21600 s (got {})", self.history_s));
        }
        if self.min_history_s > self.history_s - self.sample_period_s {
            return bad(
                "min_history_s",
                format!(
                    "must be ≤ history_s − sample_period_s ({} > {}): the history would never be long enough",
                    self.min_history_s,
                    self.history_s - self.sample_period_s
                ),
            );
        }
        if self.max_history_gap_s < 2.0 * self.sample_period_s {
            return bad("max_history_gap_s", format!("must be ≥ 2 × sample_period_s ({} s)", 2.0 * self.sample_period_s));
        }
        if self.max_forecast_s > self.test_s {
            return bad(
                "max_forecast_s",
                format!("must be ≤ test_s ({} > {}): a forecast is validated only over test_s", self.max_forecast_s, self.test_s),
            );
        }
        if self.test_s >= self.min_history_s {
            return bad(
                "test_s",
                format!("must be < min_history_s ({} ≥ {}): the training part would be empty", self.test_s, self.min_history_s),
            );
        }
        if self.sample_period_s > self.test_s / 20.0 {
            return bad("sample_period_s", format!("must be ≤ test_s / 20 ({} s)", self.test_s / 20.0));
        }
        if !(1..=5).contains(&self.validation_origins) {
            return bad("validation_origins", format!("must be in 1..=5 (got {})", self.validation_origins));
        }
        if self.validation_origins as f64 * self.test_s >= self.min_history_s {
            return bad(
                "validation_origins",
                format!(
                    "validation_origins × test_s ({} s) must be < min_history_s ({} s)",
                    self.validation_origins as f64 * self.test_s,
                    self.min_history_s
                ),
            );
        }
        if self.arguments.is_empty() {
            return bad("arguments", "must name at least one family (time, specific_force, drift_ramp, ground_speed)".into());
        }
        if let Some(a) = self.arguments.iter().enumerate().find_map(|(i, a)| self.arguments[..i].contains(a).then_some(a)) {
            return bad("arguments", format!("{a:?} is named twice"));
        }
        if self.window_step_s > self.test_s {
            return bad("window_step_s", format!("must be ≤ test_s ({} > {}): windows would leave gaps", self.window_step_s, self.test_s));
        }
        if !(self.accept_regularity > 0.0 && self.accept_regularity <= 1.0) {
            return bad("accept_regularity", format!("must be in (0, 1] (got {})", self.accept_regularity));
        }
        self.gmdh.validate().map_err(|e| match e {
            GmdhError::Config { key, why } => ConfigError::new(format!("{prefix}.gmdh.{key}"), why),
            other => ConfigError::new(format!("{prefix}.gmdh"), other.to_string()),
        })
    }
}

/// One sample of the aided history: the estimate and the flight conditions at its stamp.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HistorySample {
    pub t_s: f64,
    pub x: [f64; N],
    pub cond: FlightConditions,
    /// The measured vertical specific force, m/s² (≈ g in level flight).
    pub f_up_mps2: f64,
}

/// A model build: everything it needs, owned (it may run on another thread).
#[derive(Clone, Debug)]
pub struct Job {
    pub id: u64,
    pub samples: Vec<HistorySample>,
    pub model: Platform11,
    pub discretisation: Discretisation,
    pub cfg: BridgingConfig,
}

/// One component's outcome.
#[derive(Clone, Debug, PartialEq)]
pub enum ComponentModel {
    /// Selected, passed its criterion, re-estimated at the newest sample.
    Accepted { model: Model, test_regularity: f64 },
    /// Not used, and why (the error of a bad series, or the criterion it failed).
    Refused { why: String, test_regularity: f64 },
}

impl ComponentModel {
    pub fn test_regularity(&self) -> f64 {
        match self {
            ComponentModel::Accepted { test_regularity, .. } | ComponentModel::Refused { test_regularity, .. } => *test_regularity,
        }
    }
}

/// A finished build.
#[derive(Clone, Debug, PartialEq)]
pub struct Built {
    pub id: u64,
    /// The newest history stamp (τ = 0 of the models), s.
    pub anchor_s: f64,
    /// History span used, s.
    pub span_s: f64,
    pub components: Vec<ComponentModel>,
    /// The measured arguments of the models, in their order (empty: issue 11's models of τ alone,
    /// anchored at `anchor_s`; otherwise models of τ since the outage's start and these).
    pub channels: Vec<Channel>,
    /// Wall time of the build, µs (reported, never used for a decision: replay stays deterministic).
    pub build_us: u64,
}

impl Built {
    pub fn accepted(&self) -> usize {
        self.components.iter().filter(|c| matches!(c, ComponentModel::Accepted { .. })).count()
    }
}

/// The residual of the model's free motion through the estimate at sample `anchor`, per
/// component: r_k = x̂_k − Φ(t_k, t_anchor)·x̂_anchor. `fw[k]`/`bw[k]` step k−1 → k and back.
fn residuals(
    samples: &[HistorySample],
    fw: &[nalgebra::SMatrix<f64, N, N>],
    bw: &[nalgebra::SMatrix<f64, N, N>],
    anchor: usize,
) -> [Vec<f64>; 2] {
    let n = samples.len();
    let x = |k: usize| nalgebra::SVector::<f64, N>::from_column_slice(&samples[k].x);
    let mut p = vec![nalgebra::SVector::<f64, N>::zeros(); n];
    p[anchor] = x(anchor);
    for k in anchor + 1..n {
        p[k] = fw[k] * p[k - 1];
    }
    for k in (0..anchor).rev() {
        p[k] = bw[k + 1] * p[k + 1];
    }
    std::array::from_fn(|c| (0..n).map(|k| samples[k].x[COMPONENTS[c]] - p[k][COMPONENTS[c]]).collect())
}

/// Build the models of a job (pure; deterministic).
pub fn build(job: &Job) -> Built {
    let start = std::time::Instant::now();
    let s = &job.samples;
    let cfg = &job.cfg;
    let refuse_all = |why: String| Built {
        id: job.id,
        anchor_s: s.last().map_or(f64::NAN, |h| h.t_s),
        span_s: 0.0,
        components: (0..2).map(|_| ComponentModel::Refused { why: why.clone(), test_regularity: f64::NAN }).collect(),
        channels: Vec::new(),
        build_us: start.elapsed().as_micros() as u64,
    };
    if s.len() < 2 {
        return refuse_all(format!("history of {} samples", s.len()));
    }
    let (t0, t_b) = (s[0].t_s, s[s.len() - 1].t_s);
    let t_a = t_b - cfg.test_s;
    if t_a <= t0 {
        return refuse_all(format!("history of {:.0} s is not longer than test_s ({} s)", t_b - t0, cfg.test_s));
    }
    let (fw, bw) = match step_transitions(job) {
        Ok(t) => t,
        Err(why) => return refuse_all(why),
    };
    if cfg.arguments != [Argument::Time] {
        let chans = channels(&cfg.arguments);
        let components = windows::components(job, &fw, &chans);
        return Built {
            id: job.id,
            anchor_s: t_b,
            span_s: t_b - t0,
            components,
            channels: chans,
            build_us: start.elapsed().as_micros() as u64,
        };
    }
    let anchor_a = s.partition_point(|h| h.t_s <= t_a).saturating_sub(1);
    let r_b = residuals(s, &fw, &bw, s.len() - 1);
    let tau_b: Vec<f64> = s.iter().map(|h| h.t_s - t_b).collect();
    let basis = basis_of(job, t_b - t0);
    let v = Validation::new(job, &fw, &bw, anchor_a, t_b);
    let components = (0..2).map(|c| v.component(&basis, c, &tau_b, &r_b[c])).collect();
    Built { id: job.id, anchor_s: t_b, span_s: t_b - t0, components, channels: Vec::new(), build_us: start.elapsed().as_micros() as u64 }
}

type Transitions = (Vec<nalgebra::SMatrix<f64, N, N>>, Vec<nalgebra::SMatrix<f64, N, N>>);

/// The step transitions of the history, forward and back (`fw[k]`/`bw[k]` step k−1 → k and
/// back), with the mean system matrix of each step's ends; why not, when a sample is unusable.
fn step_transitions(job: &Job) -> Result<Transitions, String> {
    let s = &job.samples;
    let mut fw = vec![nalgebra::SMatrix::<f64, N, N>::identity(); s.len()];
    let mut bw = fw.clone();
    for k in 1..s.len() {
        let dt = s[k].t_s - s[k - 1].t_s;
        let (c0, c1) = (&s[k - 1].cond, &s[k].cond);
        if job.model.check_conditions(c0).is_err() || job.model.check_conditions(c1).is_err() || !(dt > 0.0) {
            return Err(format!("history sample at {:.3} s: conditions outside the model or stamps not increasing", s[k].t_s));
        }
        let a = (job.model.system_matrix(c0) + job.model.system_matrix(c1)) * 0.5;
        fw[k] = transition(&a, dt, job.discretisation);
        bw[k] = transition(&(-a), dt, job.discretisation);
    }
    Ok((fw, bw))
}

/// The INS-error basis over a history of `span_s` at the newest sample's latitude (the Foucault
/// bands only when configured).
fn basis_of(job: &Job, span_s: f64) -> Basis {
    let s = &job.samples;
    let lat = s[s.len() - 1].cond.lat_rad;
    let r = job.model.earth_radius_m();
    let mut basis = Basis::ins_errors(span_s, (GRAVITY_MPS2 / r).sqrt(), EARTH_RATE_RPS, lat);
    if !job.cfg.foucault_bands {
        basis.functions.retain(|f| f.family() != gmdh::Family::Foucault);
    }
    basis
}

/// Δ²(B) of the correction as it is applied, m(τ) − m(0) (zero at the origin), over the forecast
/// part (samples `from..`) of a residual.
fn applied(m: &Model, tau: &[f64], r: &[f64], from: usize) -> f64 {
    let m0 = m.eval(0.0);
    let (num, den) = tau.iter().zip(r).skip(from).fold((0.0, 0.0), |(n, d), (&t, &y)| (n + (y - (m.eval(t) - m0)).powi(2), d + y * y));
    num / den.max(f64::MIN_POSITIVE)
}

/// An earlier pseudo-outage: its anchor sample, the residuals through it and τ, over the data up
/// to the end of its test part.
type Origin = (usize, [Vec<f64>; 2], Vec<f64>);

/// The pseudo-outages a model must pass: the selecting one (anchored `test_s` before the end)
/// and the earlier ones.
struct Validation<'a> {
    cfg: &'a BridgingConfig,
    tau_a: Vec<f64>,
    r_a: [Vec<f64>; 2],
    is_test: Vec<bool>,
    /// The first sample of the selecting pseudo-outage's test part.
    first_test: usize,
    earlier: Vec<Origin>,
}

impl<'a> Validation<'a> {
    fn new(job: &'a Job, fw: &[nalgebra::SMatrix<f64, N, N>], bw: &[nalgebra::SMatrix<f64, N, N>], anchor_a: usize, t_b: f64) -> Self {
        let (s, cfg) = (&job.samples, &job.cfg);
        let r_a = residuals(s, fw, bw, anchor_a);
        let ta = s[anchor_a].t_s;
        let tau_a: Vec<f64> = s.iter().map(|h| h.t_s - ta).collect();
        let is_test: Vec<bool> = tau_a.iter().map(|&t| t > 0.0).collect();
        let earlier = earlier_origins(s, fw, bw, cfg, t_b);
        let first_test = tau_a.partition_point(|&t| t <= 0.0);
        Validation { cfg, tau_a, r_a, is_test, first_test, earlier }
    }

    /// Component `c`: GMDH on the residual before the anchor, validated, then re-estimated on the
    /// residual `r_b` anchored at the newest sample (τ = `tau_b`).
    fn component(&self, basis: &Basis, c: usize, tau_b: &[f64], r_b: &[f64]) -> ComponentModel {
        let cfg = self.cfg;
        match gmdh::fit(basis, &self.tau_a, &self.r_a[c], &self.is_test, &cfg.gmdh).map(|m| {
            let reg = self.worst_regularity(&m, c);
            (m, reg)
        }) {
            Err(e) => ComponentModel::Refused { why: e.to_string(), test_regularity: f64::NAN },
            Ok((_, reg)) if !(reg < cfg.accept_regularity) => ComponentModel::Refused {
                why: format!(
                    "held-out regularity {reg:.3} (the worst of {} pseudo-outages of {} s) is not below accept_regularity {}",
                    cfg.validation_origins, cfg.test_s, cfg.accept_regularity
                ),
                test_regularity: reg,
            },
            Ok((m, reg)) => match m.refit(tau_b, r_b) {
                Ok(fitted) => ComponentModel::Accepted { test_regularity: reg, model: fitted },
                Err(e) => ComponentModel::Refused { why: format!("re-estimation at the newest sample: {e}"), test_regularity: reg },
            },
        }
    }

    /// The worst Δ²(B) over the pseudo-outages: the selecting one (as applied) and each earlier
    /// one with the structure re-estimated on the data before it; a missing origin is a failure.
    fn worst_regularity(&self, m: &Model, c: usize) -> f64 {
        if self.earlier.len() + 1 < self.cfg.validation_origins {
            return f64::INFINITY;
        }
        let mut worst = m.scores.regularity.max(applied(m, &self.tau_a, &self.r_a[c], self.first_test));
        for (k, r, tau) in &self.earlier {
            match m.refit(&tau[..*k + 1], &r[c][..*k + 1]) {
                Ok(fitted) => worst = worst.max(applied(&fitted, tau, &r[c], k + 1)),
                Err(_) => return f64::INFINITY,
            }
        }
        worst
    }
}

/// The earlier pseudo-outages: anchored `o·test_s` before the end, the data after their test
/// part left out, so each is a forecast of data the model has not seen.
fn earlier_origins(
    s: &[HistorySample],
    fw: &[nalgebra::SMatrix<f64, N, N>],
    bw: &[nalgebra::SMatrix<f64, N, N>],
    cfg: &BridgingConfig,
    t_b: f64,
) -> Vec<Origin> {
    (2..=cfg.validation_origins)
        .filter_map(|o| {
            let t_o = t_b - o as f64 * cfg.test_s;
            let end = s.partition_point(|h| h.t_s <= t_o + cfg.test_s);
            let k = s.partition_point(|h| h.t_s <= t_o).checked_sub(1)?;
            (k > 0 && end > k + 1).then(|| {
                let r = residuals(&s[..end], &fw[..end], &bw[..end], k);
                (k, r, s[..end].iter().map(|h| h.t_s - s[k].t_s).collect())
            })
        })
        .collect()
}

/// Runs builds. `wait` returns the result of job `id`, blocking until it is done.
pub trait Executor: Send {
    fn submit(&mut self, job: Job);
    fn wait(&mut self, id: u64) -> Option<Built>;
}

/// Builds on the caller's thread when the result is due (replay, tests).
#[derive(Default)]
pub struct Inline {
    job: Option<Job>,
}

impl Executor for Inline {
    fn submit(&mut self, job: Job) {
        self.job = Some(job);
    }
    fn wait(&mut self, id: u64) -> Option<Built> {
        self.job.take().filter(|j| j.id == id).map(|j| build(&j))
    }
}

/// Builds on a worker thread (the node): the hot path only hands over a snapshot.
pub struct Threaded {
    tx: Option<std::sync::mpsc::Sender<Job>>,
    rx: std::sync::mpsc::Receiver<Built>,
    worker: Option<std::thread::JoinHandle<()>>,
}

impl Threaded {
    pub fn spawn() -> std::io::Result<Self> {
        let (tx, jobs) = std::sync::mpsc::channel::<Job>();
        let (done, rx) = std::sync::mpsc::channel::<Built>();
        let worker = std::thread::Builder::new().name("gmdh-builder".into()).spawn(move || {
            while let Ok(job) = jobs.recv() {
                if done.send(build(&job)).is_err() {
                    break;
                }
            }
        })?;
        Ok(Threaded { tx: Some(tx), rx, worker: Some(worker) })
    }
}

impl Executor for Threaded {
    fn submit(&mut self, job: Job) {
        if let Some(tx) = &self.tx {
            let _ = tx.send(job);
        }
    }
    fn wait(&mut self, id: u64) -> Option<Built> {
        // results come back in submission order; older ones (a reset in between) are skipped
        while let Ok(b) = self.rx.recv() {
            if b.id == id {
                return Some(b);
            }
        }
        None
    }
}

impl Drop for Threaded {
    fn drop(&mut self) {
        self.tx.take();
        if let Some(w) = self.worker.take() {
            let _ = w.join();
        }
    }
}

/// What the forecaster reports (diagnostics, ErrorEstimate).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct BridgingStatus {
    /// `gmdh` or `predict`.
    pub method: &'static str,
    /// The model in force (per component, its depth, families and held-out regularity, or why
    /// refused), or why there is none yet.
    pub summary: String,
    /// Age of the model in force at the last stamp seen (stamp − its anchor), s; NaN without one.
    pub model_age_s: f64,
    /// Held-out regularity Δ²(B) per component (dvx, dvy) of the model in force; NaN
    /// where none was computed.
    pub regularity: [f64; 2],
    /// Whether the output is being corrected by the forecast now.
    pub active: bool,
    pub builds: u64,
    /// Components refused over all builds.
    pub refused: u64,
    /// The newest build's wall time, µs.
    pub last_build_us: u64,
    pub history_s: f64,
}

/// The arguments of a model with measured arguments, integrated from zero at the outage's
/// start t_o with the INS's signals as they come (at `sample_period_s`, as in the history).
#[derive(Clone, Debug)]
struct Exo {
    /// The newest step, s, and the conditions and vertical specific force there.
    t_k: f64,
    cond_k: FlightConditions,
    f_up_k: f64,
    /// Per channel: the response z_j and its rate at t_k.
    z: Vec<SVector<f64, N>>,
    dz: Vec<SVector<f64, N>>,
    /// The velocity correction at t_k and its integral from t_o (m/s, m).
    d_k: [f64; 2],
    int_k: [f64; 2],
}

/// The velocity correction of a windowed build at τ with the channel responses `z`.
fn exo_velocity(b: &Built, tau_s: f64, z: &[SVector<f64, N>]) -> [f64; 2] {
    std::array::from_fn(|c| match &b.components[c] {
        ComponentModel::Accepted { model, .. } => windows::correction(model, tau_s, z, c),
        _ => 0.0,
    })
}

/// The forecaster the pipeline owns.
pub struct Forecaster {
    cfg: BridgingConfig,
    method: Bridging,
    history: VecDeque<HistorySample>,
    next_sample_s: f64,
    last_request_s: f64,
    pending: Option<(f64, u64)>,
    next_id: u64,
    executor: Box<dyn Executor>,
    current: Option<Built>,
    /// A model delivered during an outage waits for the outage to end (no swap mid-outage).
    held: Option<Built>,
    /// The outage being bridged: its start stamp, and the model's value there per component.
    /// (and the secant of the latitude there: east velocity → longitude)
    outage: Option<(f64, [f64; 2], f64)>,
    /// With measured arguments: their responses integrated through the outage.
    exo: Option<Exo>,
    last_cond: Option<(FlightConditions, f64)>,
    last_lat_rad: f64,
    last_t_s: f64,
    builds: u64,
    refused: u64,
}

impl Forecaster {
    pub fn new(cfg: BridgingConfig, method: Bridging) -> Self {
        Forecaster {
            cfg,
            method,
            history: VecDeque::new(),
            next_sample_s: f64::NEG_INFINITY,
            last_request_s: f64::NEG_INFINITY,
            pending: None,
            next_id: 1,
            executor: Box::new(Inline::default()),
            current: None,
            held: None,
            outage: None,
            exo: None,
            last_cond: None,
            last_lat_rad: 0.0,
            last_t_s: f64::NAN,
            builds: 0,
            refused: 0,
        }
    }

    pub fn set_executor(&mut self, e: Box<dyn Executor>) {
        self.executor = e;
        self.pending = None;
    }

    /// New settings: the history is kept (it is the estimator's), models rebuilt under them.
    pub fn set_config(&mut self, cfg: BridgingConfig, method: Bridging) {
        if method != self.method {
            // a correction switched on (or off) mid-outage would be a step
            self.outage = None;
            self.exo = None;
        }
        if cfg != self.cfg {
            self.current = None;
            self.held = None;
            self.outage = None;
            self.exo = None;
            self.pending = None;
            self.last_request_s = f64::NEG_INFINITY;
        }
        self.cfg = cfg;
        self.method = method;
    }

    /// Forget everything (a new time base).
    pub fn reset(&mut self) {
        self.history.clear();
        self.next_sample_s = f64::NEG_INFINITY;
        self.last_request_s = f64::NEG_INFINITY;
        self.pending = None;
        self.current = None;
        self.held = None;
        self.outage = None;
        self.exo = None;
        self.last_cond = None;
    }

    /// An aided estimate at `t_s` (called as the horizon advances in aided flight), with the
    /// conditions and the measured vertical specific force `f_up_mps2` there.
    pub fn observe(
        &mut self,
        t_s: f64,
        x: &[f64; N],
        cond: FlightConditions,
        f_up_mps2: f64,
        model: &Platform11,
        discretisation: Discretisation,
    ) {
        self.last_t_s = t_s;
        self.last_lat_rad = cond.lat_rad;
        self.last_cond = Some((cond, f_up_mps2));
        self.exo = None;
        // aided again: whatever outage there was is over (whatever the method)
        if self.outage.take().is_some() {
            if let Some(h) = self.held.take() {
                self.current = Some(h);
            }
        }
        if self.method == Bridging::Predict || !(t_s >= self.next_sample_s) || !x.iter().all(|v| v.is_finite()) {
            return;
        }
        if let Some(last) = self.history.back() {
            if t_s - last.t_s > self.cfg.max_history_gap_s {
                // a new history: models of the old one describe an estimate the filter has since
                // left, and would be used far beyond the horizon they were validated for
                self.history.clear();
                self.current = None;
                self.held = None;
                self.pending = None;
                self.last_request_s = f64::NEG_INFINITY;
            }
        }
        self.history.push_back(HistorySample { t_s, x: *x, cond, f_up_mps2 });
        while self.history.front().is_some_and(|h| h.t_s < t_s - self.cfg.history_s) {
            self.history.pop_front();
        }
        self.next_sample_s = t_s + self.cfg.sample_period_s - 1e-9;
        let span = self.history.back().map_or(0.0, |b| b.t_s) - self.history.front().map_or(0.0, |f| f.t_s);
        if self.pending.is_none() && span >= self.cfg.min_history_s && t_s - self.last_request_s >= self.cfg.refresh_s {
            let id = self.next_id;
            self.next_id += 1;
            self.executor.submit(Job {
                id,
                samples: self.history.iter().copied().collect(),
                model: *model,
                discretisation,
                cfg: self.cfg.clone(),
            });
            self.pending = Some((t_s + self.cfg.build_delay_s, id));
            self.last_request_s = t_s;
        }
    }

    /// Deliver a build that fell due by stamp `t_s`.
    pub fn poll(&mut self, t_s: f64) {
        self.last_t_s = t_s;
        let Some((due, id)) = self.pending else { return };
        if t_s < due {
            return;
        }
        self.pending = None;
        if let Some(b) = self.executor.wait(id) {
            self.builds += 1;
            self.refused += (b.components.len() - b.accepted()) as u64;
            if self.outage.is_some() {
                self.held = Some(b);
            } else {
                self.current = Some(b);
            }
        }
    }

    /// An outage starts: the last aided estimate is at `t_o`.
    pub fn start_outage(&mut self, t_o: f64) {
        if self.outage.is_some() || self.method != Bridging::Gmdh {
            return;
        }
        let base = match &self.current {
            Some(b) => std::array::from_fn(|c| match &b.components[c] {
                ComponentModel::Accepted { model, .. } => model.eval(t_o - b.anchor_s),
                _ => 0.0,
            }),
            None => [0.0; 2],
        };
        self.outage = Some((t_o, base, 1.0 / self.last_lat_rad.cos().max(1e-3)));
        self.exo = match (&self.current, self.last_cond) {
            (Some(b), Some((cond_k, f_up_k))) if !b.channels.is_empty() => {
                let z = vec![SVector::zeros(); b.channels.len()];
                Some(Exo { t_k: t_o, cond_k, f_up_k, dz: z.clone(), z, d_k: [0.0; 2], int_k: [0.0; 2] })
            }
            _ => None,
        };
    }

    /// An INS sample during an outage (`cond`, `f_up_mps2` measured at `t_s`): a model with
    /// measured arguments integrates them through it, a step per `sample_period_s` (as in the
    /// history), the last one landing at `max_forecast_s` (then the correction is held).
    pub fn outage_step(&mut self, t_s: f64, cond: FlightConditions, f_up_mps2: f64, model: &Platform11, discretisation: Discretisation) {
        let (Some((t_o, ..)), Some(b), Some(e)) = (self.outage, &self.current, &mut self.exo) else { return };
        let t_end = t_o + self.cfg.max_forecast_s;
        let t = t_s.min(t_end);
        let dt = t - e.t_k;
        let due = dt >= self.cfg.sample_period_s - 1e-9 || (t >= t_end && dt > 0.0);
        if !due || model.check_conditions(&cond).is_err() || !(f_up_mps2.is_finite() && dt.is_finite()) {
            return;
        }
        let a1 = model.system_matrix(&cond);
        let phi = transition(&((model.system_matrix(&e.cond_k) + a1) * 0.5), dt, discretisation);
        let g0 = windows::signals(&b.channels, &e.cond_k, e.f_up_k, e.t_k - t_o);
        let g1 = windows::signals(&b.channels, &cond, f_up_mps2, t - t_o);
        windows::step_channels(&mut e.z, &phi, &b.channels, &g0, &g1, dt);
        for (j, ch) in b.channels.iter().enumerate() {
            let mut r = a1 * e.z[j];
            r[ch.state] += g1[j];
            e.dz[j] = r;
        }
        let d1 = exo_velocity(b, t - t_o, &e.z);
        for c in 0..2 {
            e.int_k[c] += 0.5 * (e.d_k[c] + d1[c]) * dt;
        }
        e.d_k = d1;
        (e.t_k, e.cond_k, e.f_up_k) = (t, cond, f_up_mps2);
    }

    /// The outage is over without having been bridged to its end (autonomous took over).
    pub fn cancel_outage(&mut self) {
        self.outage = None;
        self.exo = None;
        if let Some(h) = self.held.take() {
            self.current = Some(h);
        }
    }

    /// The correction of the predicted errors at stamp `t_s` (dvx, dvy in m/s; dlat, dlon in rad
    /// — [`CORRECTED`]), if the output is being bridged. The velocity correction is
    /// m(t − t_b) − m(t_o − t_b), zero at the outage's start; the position correction its
    /// integral from t_o (closed form), divided by R (north) and R cos φ (east).
    pub fn correction(&self, t_s: f64, earth_radius_m: f64, std: &[f64; 4]) -> Option<[f64; 4]> {
        if !self.active_at(t_s) {
            return None;
        }
        let (t_o, base, sec) = self.outage?;
        let b = self.current.as_ref()?;
        // beyond max_forecast_s the correction is held where it got to (no step, no extrapolation)
        let (t1, t2) = (t_o - b.anchor_s, t_s.min(t_o + self.cfg.max_forecast_s) - b.anchor_s);
        let mut d = [0.0; 4];
        if !b.channels.is_empty() {
            // the arguments as integrated to the newest step, carried on by their rate to t_s
            let e = self.exo.as_ref()?;
            let h = (t_s.min(t_o + self.cfg.max_forecast_s) - e.t_k).max(0.0);
            let (v, int) = if h > 0.0 {
                let z: Vec<SVector<f64, N>> = e.z.iter().zip(&e.dz).map(|(z, dz)| z + dz * h).collect();
                let v = exo_velocity(b, e.t_k + h - t_o, &z);
                (v, std::array::from_fn(|c| e.int_k[c] + 0.5 * (e.d_k[c] + v[c]) * h))
            } else {
                (e.d_k, e.int_k)
            };
            d = [v[0], v[1], int[1] / earth_radius_m, int[0] / earth_radius_m * sec];
        }
        for c in (0..2).filter(|_| b.channels.is_empty()) {
            if let ComponentModel::Accepted { model, .. } = &b.components[c] {
                d[c] = model.eval(t2) - base[c];
                // ∫ (m − m(t₁)) dτ; a model with products has no closed form: velocity only
                let dist = model.integral(t1, t2).map_or(0.0, |i| i - base[c] * (t2 - t1));
                if c == 0 {
                    d[3] = dist / earth_radius_m * sec;
                } else {
                    d[2] = dist / earth_radius_m;
                }
            }
        }
        let k = self.cfg.max_correction_sigma;
        for (v, s) in d.iter_mut().zip(std) {
            *v = v.clamp(-k * s, k * s);
        }
        d.iter().all(|v| v.is_finite()).then_some(d)
    }

    /// The oldest a model may be at an outage's start (its anchor to t_o): a model is refreshed
    /// every `refresh_s` and used from `build_delay_s` after its request; older than that plus a
    /// refresh's slack, it is stale (the history was interrupted) and not used.
    pub fn max_model_age_s(&self) -> f64 {
        2.0 * self.cfg.refresh_s + self.cfg.build_delay_s + self.cfg.sample_period_s
    }

    /// The clip of [`Self::correction`] (for reports).
    pub fn max_correction_sigma(&self) -> f64 {
        self.cfg.max_correction_sigma
    }

    fn active_at(&self, t_s: f64) -> bool {
        match (&self.outage, &self.current) {
            (Some((t_o, ..)), Some(b)) => {
                self.method == Bridging::Gmdh && b.accepted() > 0 && t_s >= *t_o && *t_o - b.anchor_s <= self.max_model_age_s()
            }
            _ => false,
        }
    }

    /// The aided history as it stands, and the job a build would get now (benchmarks, analysis).
    pub fn job_now(&self, model: &Platform11, discretisation: Discretisation) -> Job {
        Job { id: 0, samples: self.history.iter().copied().collect(), model: *model, discretisation, cfg: self.cfg.clone() }
    }

    pub fn current(&self) -> Option<&Built> {
        self.current.as_ref()
    }

    pub fn status(&self) -> BridgingStatus {
        let method = match self.method {
            Bridging::Gmdh => "gmdh",
            Bridging::Predict => "predict",
        };
        let span = self.history.back().map_or(0.0, |b| b.t_s) - self.history.front().map_or(0.0, |f| f.t_s);
        let (summary, age, reg) = match (&self.current, self.method) {
            (_, Bridging::Predict) => ("prediction alone (filter.outage_bridging: predict)".to_string(), f64::NAN, [f64::NAN; 2]),
            (None, _) => (
                format!(
                    "no model yet: {:.0} s of aided history of the {} s needed{}",
                    span,
                    self.cfg.min_history_s,
                    if self.pending.is_some() { " (a build is under way)" } else { "" }
                ),
                f64::NAN,
                [f64::NAN; 2],
            ),
            (Some(b), _) => {
                let parts: Vec<String> = b
                    .components
                    .iter()
                    .zip(COMPONENT_NAMES)
                    .map(|(c, name)| match c {
                        ComponentModel::Accepted { model, test_regularity } => {
                            format!("{name}: {} rows, {:?}, Δ²(B) {:.3}", model.depth(), model.families(), test_regularity)
                        }
                        ComponentModel::Refused { why, .. } => format!("{name}: predict ({why})"),
                    })
                    .collect();
                (parts.join("; "), self.last_t_s - b.anchor_s, std::array::from_fn(|c| b.components[c].test_regularity()))
            }
        };
        BridgingStatus {
            method,
            summary,
            model_age_s: age,
            regularity: reg,
            active: self.active_at(self.last_t_s),
            builds: self.builds,
            refused: self.refused,
            last_build_us: self.current.as_ref().map_or(0, |b| b.build_us),
            history_s: span,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::PlatformParams;

    fn cfg() -> BridgingConfig {
        BridgingConfig { history_s: 1500.0, min_history_s: 900.0, test_s: 300.0, max_forecast_s: 300.0, ..Default::default() }
    }

    /// An aided history whose east velocity error grows as the response to an unmodelled ramp
    /// (smooth, deterministic): the forecaster builds and accepts a model of it.
    fn feed(f: &mut Forecaster, from_s: f64, to_s: f64) {
        let model = Platform11::new(PlatformParams::default()).unwrap();
        let cond = FlightConditions::level(0.97, 200.0, 0.0, model.earth_radius_m());
        let mut t = from_s;
        while t <= to_s {
            let mut x = [0.0; N];
            x[DVX] = 0.05 * (t / 600.0).powi(2);
            x[DVY] = -0.03 * (t / 600.0);
            f.observe(t, &x, cond, GRAVITY_MPS2, &model, Discretisation::Taylor4);
            f.poll(t);
            t += 1.0;
        }
    }

    /// Review of issue 11: a model of a history that an outage interrupted is not used in a later
    /// outage (it would be far past the horizon it was validated for), and under `predict` no
    /// outage state is kept, so a switch to gmdh mid-outage does not start a correction there.
    #[test]
    fn stale_models_are_not_used_and_predict_outages_correct_nothing() {
        let mut f = Forecaster::new(cfg(), Bridging::Gmdh);
        feed(&mut f, 0.0, 1400.0);
        assert!(f.current().is_some_and(|b| b.accepted() > 0), "{:?}", f.status());
        f.start_outage(1400.0);
        let std = [1.0, 1.0, 1.0, 1.0];
        let r = 6.371e6;
        assert_eq!(f.correction(1400.0, r, &std).map(|d| d[0]), Some(0.0), "zero at the outage's start");
        assert!(f.correction(1500.0, r, &std).is_some_and(|d| d[0] != 0.0));
        // held beyond max_forecast_s: no step, no extrapolation
        assert_eq!(f.correction(1700.0, r, &std), f.correction(2500.0, r, &std));
        // aided again after a gap: the old model is dropped with the old history
        feed(&mut f, 1500.0, 1600.0);
        assert!(f.current().is_none(), "{:?}", f.status());
        f.start_outage(1600.0);
        assert!(f.correction(1700.0, r, &std).is_none());
        // predict: no outage state; switching to gmdh mid-outage corrects nothing
        let mut p = Forecaster::new(cfg(), Bridging::Predict);
        feed(&mut p, 0.0, 1400.0);
        p.start_outage(1400.0);
        p.set_config(cfg(), Bridging::Gmdh);
        assert!(p.correction(1500.0, r, &std).is_none());
        // a model older than a refresh cycle is not used either
        let mut g = Forecaster::new(cfg(), Bridging::Gmdh);
        feed(&mut g, 0.0, 1400.0);
        let anchor = g.current().unwrap().anchor_s;
        g.start_outage(anchor + g.max_model_age_s() + 1.0);
        assert!(g.correction(anchor + g.max_model_age_s() + 50.0, r, &std).is_none());
    }

    /// An aided history whose estimate is the model's free motion plus its exact response to an
    /// unmodelled g-sensitive drift ε_N = θ·f_E (S-turns: f_E alternates) and, with `noise`, a
    /// velocity error independent of every argument (a seeded random walk).
    fn gsens_job(theta: f64, noise: f64, arguments: Vec<Argument>) -> Job {
        let model = Platform11::new(crate::model::PlatformParams::default()).unwrap();
        let cfg = BridgingConfig { arguments, ..Default::default() };
        let chans = [Channel { state: BETA, signal: Signal::ForceEast, family: Argument::SpecificForce }];
        let cond_at = |t: f64| {
            let mut c = FlightConditions::level(0.97, 200.0, 0.0, model.earth_radius_m());
            // a 60 s S-turn every 400 s (the second half of each 400 s straight)
            c.accel_east_mps2 = if t % 400.0 >= 340.0 { 4.0 * (std::f64::consts::PI * (t % 400.0 - 340.0) / 30.0).sin() } else { 0.0 };
            c
        };
        let (mut x, mut z) = (SVector::<f64, N>::zeros(), vec![SVector::<f64, N>::zeros()]);
        x[DVX] = 0.1;
        let (mut walk, mut seed) = (0.0, 7u64);
        let mut samples = vec![HistorySample { t_s: 0.0, x: x.into(), cond: cond_at(0.0), f_up_mps2: GRAVITY_MPS2 }];
        for k in 1..=3599 {
            let (t, c0, c1) = (k as f64, cond_at(k as f64 - 1.0), cond_at(k as f64));
            let a = (model.system_matrix(&c0) + model.system_matrix(&c1)) * 0.5;
            let phi = transition(&a, 1.0, Discretisation::Taylor4);
            let before = z[0];
            windows::step_channels(&mut z, &phi, &chans, &[c0.accel_east_mps2], &[c1.accel_east_mps2], 1.0);
            x = phi * x + (z[0] - phi * before) * theta;
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            walk += noise * ((seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5);
            let mut xs: [f64; N] = x.into();
            xs[DVX] += walk;
            xs[DVY] += walk;
            samples.push(HistorySample { t_s: t, x: xs, cond: c1, f_up_mps2: GRAVITY_MPS2 });
        }
        Job { id: 1, samples, model, discretisation: Discretisation::Taylor4, cfg }
    }

    /// Issue 21: a residual that is exactly the model's response to θ·f_E is recovered by the
    /// specific-force argument, selected over the functions of time, validated far below
    /// predict's error, and forecasts the response to manoeuvres it has not seen; with time alone
    /// (issue 11's forecaster) the same history gives no usable model of it.
    #[test]
    fn a_residual_that_is_the_response_to_the_specific_force_is_recovered_by_its_argument() {
        let job = gsens_job(2e-7, 0.0, vec![Argument::Time, Argument::SpecificForce]);
        let b = build(&job);
        let ComponentModel::Accepted { model, test_regularity } = &b.components[0] else { panic!("{:?}", b.components[0]) };
        assert!(*test_regularity < 1e-3, "{test_regularity}");
        assert!(model.families().contains(&Family::SpecificForce), "{:?}", model.families());
        // forecast an S-turn after the history: the arguments integrated as an outage would
        let chans = &b.channels;
        let mut z = vec![SVector::<f64, N>::zeros(); chans.len()];
        let (mut zt, mut worst, mut peak) = (SVector::<f64, N>::zeros(), 0.0f64, 0.0f64);
        let one = [Channel { state: BETA, signal: Signal::ForceEast, family: Argument::SpecificForce }];
        for k in 1..=600 {
            let f = |t: f64| if (120.0..180.0).contains(&t) { 4.0 * (std::f64::consts::PI * (t - 120.0) / 30.0).sin() } else { 0.0 };
            let mut c0 = job.samples[0].cond;
            let mut c1 = c0;
            (c0.accel_east_mps2, c1.accel_east_mps2) = (f(k as f64 - 1.0), f(k as f64));
            let a = (job.model.system_matrix(&c0) + job.model.system_matrix(&c1)) * 0.5;
            let phi = transition(&a, 1.0, Discretisation::Taylor4);
            let g0 = windows::signals(chans, &c0, GRAVITY_MPS2, k as f64 - 1.0);
            let g1 = windows::signals(chans, &c1, GRAVITY_MPS2, k as f64);
            windows::step_channels(&mut z, &phi, chans, &g0, &g1, 1.0);
            let mut zz = [zt];
            windows::step_channels(&mut zz, &phi, &one, &[c0.accel_east_mps2], &[c1.accel_east_mps2], 1.0);
            zt = zz[0];
            let truth = 2e-7 * zt[DVX];
            worst = worst.max((windows::correction(model, k as f64, &z, 0) - truth).abs());
            peak = peak.max(truth.abs());
        }
        assert!(peak > 1e-3 && worst < 0.05 * peak, "forecast error {worst:.2e} of a response peaking at {peak:.2e}");
        // time alone: no usable model of a response to manoeuvres (refused)
        let old = build(&gsens_job(2e-7, 0.0, vec![Argument::Time]));
        assert!(
            matches!(old.components[0], ComponentModel::Refused { .. }) || old.components[0].test_regularity() > 0.1,
            "{:?}",
            old.components[0]
        );
    }

    /// Issue 21: a residual independent of every argument (a random walk) is refused: its models
    /// would not have beaten predict on the pseudo-outages.
    #[test]
    fn a_residual_independent_of_the_arguments_is_refused() {
        let all = vec![Argument::Time, Argument::SpecificForce, Argument::DriftRamp, Argument::GroundSpeed];
        let b = build(&gsens_job(0.0, 2e-3, all));
        for c in &b.components {
            // refused by the criterion on the pseudo-outages, not for want of data
            assert!(matches!(c, ComponentModel::Refused { .. }) && c.test_regularity().is_finite(), "{c:?}");
        }
    }

    #[test]
    fn settings_that_could_never_build_are_refused() {
        let bad = |c: BridgingConfig, key: &str| {
            let e = c.validate("bridging").unwrap_err().to_string();
            assert!(e.contains(key), "{key}: {e}");
        };
        bad(BridgingConfig { min_history_s: 3600.0, ..Default::default() }, "bridging.min_history_s");
        bad(BridgingConfig { max_history_gap_s: 1.0, ..Default::default() }, "bridging.max_history_gap_s");
        bad(BridgingConfig { max_forecast_s: 1800.0, ..Default::default() }, "bridging.max_forecast_s");
        bad(BridgingConfig { validation_origins: 3, ..Default::default() }, "bridging.validation_origins");
        bad(BridgingConfig { arguments: vec![], ..Default::default() }, "bridging.arguments");
        bad(BridgingConfig { arguments: vec![Argument::Time, Argument::Time], ..Default::default() }, "bridging.arguments");
        bad(BridgingConfig { window_step_s: 1500.0, ..Default::default() }, "bridging.window_step_s");
        bad(BridgingConfig { window_step_s: f64::NAN, ..Default::default() }, "bridging.window_step_s");
        assert!(BridgingConfig::default().validate("bridging").is_ok());
    }
}
