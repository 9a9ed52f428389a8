//! Seeded Monte-Carlo evaluation of estimators against an oracle (`navc evaluate`).
//!
//! For each run the chosen model is simulated with its true noise (truth discretised exactly by
//! default), one measurement per step (`z = Hx + v`: δV for channel3/test4, [δVx, δVy] for the
//! platform models), and every estimator sees the identical data. Always included: the oracle KF
//! (true Q — including a configured manoeuvre — and true R) and KFs with Q × 0.01 and × 100.
//!
//! Statistics over the inclusive step range `rmse_range`: RMSE per state (over runs and steps);
//! NEES mean and the two-sided 95 % ANEES band for `runs` runs with the fraction of steps whose
//! run-averaged NEES lies in it; `half_std_step` per state — the first step at which
//! `√(mean over runs of P_ii)` falls below half of its initial value. Runs are spread over
//! threads and merged in run order, so the output bytes depend only on the config.
//!
//! [`azimuth_drift`] is the flight experiment of `navc analyze azimuth-drift` (issue 11): the §4.7
//! reduced-measurement estimate of the azimuth drift against the pipeline's filter on a simulated
//! flight, and [`azimuth_bound`] (issue 21) the information each method has about it (the
//! Cramér–Rao and Bayesian bounds against the filter). They sit here, above the simulator and the
//! pipeline, so that `analysis` stays pure. [`autonomous_mc`] is `navc analyze autonomous-mc`
//! (issue 21): the autonomous mode over seeded draws of the INS errors, headings and manoeuvres,
//! through the simulator and the pipeline.

pub mod autonomous_mc;
pub mod azimuth_bound;
pub mod azimuth_drift;
pub mod config;

pub use config::{ConfigError, EstimatorSpec, EvalConfig, ManoeuvreSpec, ModelKind, ModelSpec, TruthSpec};

use crate::estimate::{CovarianceMemory, Estimate, EstimateError, GainRule, Gaussian, Measurement, NoiseKnowledge, StepReport};
use crate::model::{transition, Channel3, ErrorModel, FlightConditions, Platform10, Platform8, Test4};
use crate::stats::standard_normal as normal;
use crate::stats::{anees_band, chi2_quantile};
use nalgebra::{SMatrix, SVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::collections::BTreeMap;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum EvalError {
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error("`{key}`: {message}")]
    Invalid { key: String, message: String },
    #[error("estimator `{name}` could not be built: {source}")]
    Build { name: String, source: EstimateError },
    #[error("truth simulation failed: {0}")]
    Model(#[from] crate::model::ModelError),
}

/// One estimator's results.
#[derive(Clone, Debug, Serialize)]
pub struct EstimatorResult {
    pub name: String,
    pub kind: String,
    pub knows_q: bool,
    pub knows_r: bool,
    pub rmse: BTreeMap<String, f64>,
    /// RMSE divided by the oracle's, per state.
    pub rmse_vs_oracle: BTreeMap<String, f64>,
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub rmse_ranges: BTreeMap<String, BTreeMap<String, f64>>,
    pub nees_mean: f64,
    /// Fraction of steps in range whose run-averaged NEES is inside the 95 % ANEES band.
    pub nees_in_band_fraction: f64,
    pub half_std_step: BTreeMap<String, Option<usize>>,
    pub params: serde_json::Value,
    /// Seed-literal adaptive filter: fraction of updates that copied the measurement
    /// (max|I − HK| < 1e-6, i.e. x̂ = z on the measured components).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub latched_fraction: Option<f64>,
    /// Fraction of updates in the (3.1.31) `prior` branch (R̂ = 0). In exact arithmetic this
    /// equals the latched fraction; in floating point the branch can flip back once
    /// HΦPΦᵀHᵀ has collapsed to rounding level against Ĉ, while the estimate still copies z.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub prior_branch_fraction: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub q_hat_median: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub q_hat_positive_fraction: Option<f64>,
    /// Steps the estimator refused (typed errors), over all runs.
    pub step_errors: u64,
    /// Measurements refused by the chi-square gate, over all runs.
    pub gated: u64,
}

/// The whole report (`--json` prints it).
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub description: String,
    pub model: String,
    pub seed: u64,
    pub runs: usize,
    pub steps: usize,
    pub dt_s: f64,
    pub rmse_range: [usize; 2],
    pub state_names: Vec<String>,
    /// RMS of the true state and of the measurement error over the range.
    pub true_rms: BTreeMap<String, f64>,
    pub measurement_error_rms: Vec<f64>,
    /// Two-sided 95 % band of the run-averaged NEES.
    pub anees_band: [f64; 2],
    pub estimators: Vec<EstimatorResult>,
}

/// A spec with its resolved name.
#[derive(Clone, Debug)]
struct Resolved {
    name: String,
    kind: &'static str,
    spec: EstimatorSpec,
    oracle: bool,
}

fn resolve(cfg: &EvalConfig) -> Vec<Resolved> {
    let mut out = vec![
        Resolved {
            name: "oracle_kf".into(),
            kind: "kalman",
            spec: EstimatorSpec::Kalman { name: None, q_scale: 1.0, gate_probability: None },
            oracle: true,
        },
        Resolved {
            name: "kf_q0.01".into(),
            kind: "kalman",
            spec: EstimatorSpec::Kalman { name: None, q_scale: 0.01, gate_probability: None },
            oracle: false,
        },
        Resolved {
            name: "kf_q100".into(),
            kind: "kalman",
            spec: EstimatorSpec::Kalman { name: None, q_scale: 100.0, gate_probability: None },
            oracle: false,
        },
    ];
    for spec in &cfg.estimators {
        let (kind, default_name) = match spec {
            EstimatorSpec::Kalman { q_scale, .. } => ("kalman", format!("kf_q{q_scale}")),
            EstimatorSpec::SeedAdaptive { memory, gain_rule, injection, window, overload_window, .. } => {
                let params = crate::estimate::AdaptiveParams {
                    gain_rule: gain_rule.unwrap_or(crate::estimate::AdaptiveParams::default().gain_rule),
                    injection: *injection,
                    ..Default::default()
                };
                // the printed (3.1.30) keeps its old name; the excess injection says so
                let excess = match params.injection() {
                    crate::estimate::Injection::Whole => "",
                    crate::estimate::Injection::Excess => "excess_",
                };
                let rule = match params.gain_rule {
                    GainRule::KnownR => "known_r",
                    GainRule::Literal => "3_1_31",
                    GainRule::PerComponent => "per_component",
                };
                let mem = match (memory, window, overload_window) {
                    (Some(CovarianceMemory::Growing), _, _) => "growing".to_string(),
                    (_, _, Some(_)) => "overload".to_string(),
                    (_, w, None) => format!("w{}", w.unwrap_or(50)),
                };
                ("seed_adaptive", format!("seed_adaptive_{excess}{rule}_{mem}"))
            }
            EstimatorSpec::Jazwinski { window, overload_window, scale, .. } => {
                let d = crate::estimate::JazwinskiParams::default();
                // the printed estimator keeps its old name; the conditioned one says so
                let rule = match scale.unwrap_or(d.scale).rule {
                    crate::estimate::ScaleRule::Literal => "",
                    crate::estimate::ScaleRule::Thresholded => "thr_",
                };
                let w = match overload_window {
                    Some(_) => "overload".to_string(),
                    None => format!("w{}", window.unwrap_or(d.window)),
                };
                ("jazwinski", format!("jazwinski_{rule}{w}"))
            }
            EstimatorSpec::Bank { bank, window, overload_window, .. } => {
                let mut n = String::from("bank");
                if !bank.learn_r {
                    n.push_str("_known_r");
                }
                if overload_window.is_some() {
                    n.push_str("_overload");
                } else if let Some(w) = window {
                    n.push_str(&format!("_mem{w}"));
                }
                ("bank", n)
            }
        };
        let mut name = spec.explicit_name().map(str::to_string).unwrap_or(default_name);
        while out.iter().any(|r| r.name == name) {
            name.push('\'');
        }
        out.push(Resolved { name, kind, spec: spec.clone(), oracle: false });
    }
    out
}

/// Run the evaluation on `threads` threads (≥ 1).
pub fn evaluate(cfg: &EvalConfig, threads: usize) -> Result<Report, EvalError> {
    let kind = cfg.model.kind;
    match kind {
        ModelKind::Channel3 => {
            let m = Channel3::new(cfg.model.channel3())?;
            run_model::<_, 3, 2, 1>(cfg, m, h_select([0]), threads)
        }
        ModelKind::Test4 => {
            let m = Test4::new(cfg.model.test4())?;
            run_model::<_, 4, 2, 1>(cfg, m, h_select([1]), threads)
        }
        ModelKind::Platform8 => {
            let m = Platform8::new(cfg.model.platform())?;
            run_model::<_, 8, 5, 2>(cfg, m, h_select([0, 1]), threads)
        }
        ModelKind::Platform10 => {
            let m = Platform10::new(cfg.model.platform())?;
            run_model::<_, 10, 5, 2>(cfg, m, h_select([0, 1]), threads)
        }
    }
}

/// H that picks the listed states.
fn h_select<const M: usize, const N: usize>(idx: [usize; M]) -> SMatrix<f64, M, N> {
    let mut h = SMatrix::zeros();
    for (row, &i) in idx.iter().enumerate() {
        h[(row, i)] = 1.0;
    }
    h
}

/// Flight conditions at time `t_s`.
fn conditions(cfg: &EvalConfig, t_s: f64) -> FlightConditions {
    let tr = &cfg.trajectory;
    let radius = cfg.model.earth_radius_m.unwrap_or(crate::model::EARTH_RADIUS_M);
    let lat = tr.lat_deg.to_radians();
    let mut c = FlightConditions::level(lat, tr.vel_east_mps, tr.vel_north_mps, radius);
    if !tr.angular_rates {
        c.rate_east_rps = 0.0;
        c.rate_north_rps = 0.0;
        c.rate_up_rps = 0.0;
    }
    if let Some(s) = &tr.s_manoeuvre {
        let half = (t_s / s.half_period_s).floor() as i64;
        c.accel_north_mps2 = if half % 2 == 0 { s.accel_mps2 } else { -s.accel_mps2 };
    }
    c
}

/// GNSS velocity (ENU) of the synthetic track: straight east at `speed`, a level coordinated turn
/// at the manoeuvre's load factor during it.
fn track_velocity(m: &ManoeuvreSpec, dt_s: f64, t_s: f64, g: f64) -> [f64; 3] {
    let t0 = m.start_step as f64 * dt_s;
    let t1 = m.end_step as f64 * dt_s;
    let w = g * (m.load_factor * m.load_factor - 1.0).max(0.0).sqrt() / m.speed_mps;
    let heading = w * (t_s.clamp(t0, t1) - t0);
    [m.speed_mps * heading.cos(), m.speed_mps * heading.sin(), 0.0]
}

/// Per-run, per-estimator records.
struct RunRecord {
    sq_err: Vec<f64>, // steps × N
    nees: Vec<f64>,   // steps
    p_diag: Vec<f64>, // steps × N
    q_hat: Vec<f64>,
    errors: u64,
    gated: u64,
    latched: u64,
    updates: u64,
    branches: Option<[u64; 2]>,
    params: serde_json::Value,
}

impl RunRecord {
    fn new(steps: usize, n: usize) -> Self {
        RunRecord {
            sq_err: vec![0.0; steps * n],
            nees: vec![0.0; steps],
            p_diag: vec![0.0; steps * n],
            q_hat: Vec::new(),
            errors: 0,
            gated: 0,
            latched: 0,
            updates: 0,
            branches: None,
            params: serde_json::Value::Null,
        }
    }

    /// Count what a step reported (`in_range`: the step is inside `rmse_range`).
    fn count<const M: usize>(&mut self, step: Result<StepReport<M>, EstimateError>, in_range: bool) {
        match step {
            Ok(rep) => {
                if rep.accepted {
                    self.updates += 1;
                    self.latched += u64::from(rep.latched);
                }
                if rep.gated {
                    self.gated += 1;
                }
                if let Some(q) = rep.q_hat {
                    if in_range {
                        self.q_hat.push(q);
                    }
                }
            }
            Err(_) => self.errors += 1,
        }
    }

    /// Squared error, P's diagonal and NEES of the estimate after step `k` against the truth `x`.
    fn compare<const N: usize, const M: usize>(&mut self, k: usize, e: &dyn Estimate<N, M>, x: &SVector<f64, N>) {
        let err = e.state() - x;
        let p = e.covariance();
        for i in 0..N {
            self.sq_err[(k - 1) * N + i] = err[i] * err[i];
            self.p_diag[(k - 1) * N + i] = p[(i, i)];
        }
        self.nees[k - 1] = match p.cholesky() {
            Some(ch) => (err.transpose() * ch.solve(&err))[(0, 0)],
            None => f64::NAN,
        };
    }
}

struct RunOutput {
    estimators: Vec<RunRecord>,
    true_sq: Vec<f64>, // N, summed over range
    meas_sq: Vec<f64>, // M, summed over range
}

/// The runs' records summed per estimator, in run order.
struct Totals {
    sum_sq: Vec<Vec<f64>>,
    sum_nees: Vec<Vec<f64>>,
    sum_p: Vec<Vec<f64>>,
    q_hats: Vec<Vec<f64>>,
    errors: Vec<u64>,
    gated: Vec<u64>,
    latched: Vec<u64>,
    updates: Vec<u64>,
    branches: Vec<Option<[u64; 2]>>,
    params: Vec<serde_json::Value>,
    true_sq: Vec<f64>,
    meas_sq: Vec<f64>,
}

impl Totals {
    /// Zeros for `ne` estimators over `steps` steps of `n` states and `m` measured components.
    fn new(ne: usize, steps: usize, n: usize, m: usize) -> Self {
        Totals {
            sum_sq: vec![vec![0.0; steps * n]; ne],
            sum_nees: vec![vec![0.0; steps]; ne],
            sum_p: vec![vec![0.0; steps * n]; ne],
            q_hats: vec![Vec::new(); ne],
            errors: vec![0u64; ne],
            gated: vec![0u64; ne],
            latched: vec![0u64; ne],
            updates: vec![0u64; ne],
            branches: vec![None; ne],
            params: vec![serde_json::Value::Null; ne],
            true_sq: vec![0.0; n],
            meas_sq: vec![0.0; m],
        }
    }

    fn add(&mut self, out: RunOutput) {
        for (e, rec) in out.estimators.into_iter().enumerate() {
            self.add_record(e, rec);
        }
        for (a, b) in self.true_sq.iter_mut().zip(&out.true_sq) {
            *a += b;
        }
        for (a, b) in self.meas_sq.iter_mut().zip(&out.meas_sq) {
            *a += b;
        }
    }

    fn add_record(&mut self, e: usize, rec: RunRecord) {
        for (a, b) in self.sum_sq[e].iter_mut().zip(&rec.sq_err) {
            *a += b;
        }
        for (a, b) in self.sum_nees[e].iter_mut().zip(&rec.nees) {
            *a += b;
        }
        for (a, b) in self.sum_p[e].iter_mut().zip(&rec.p_diag) {
            *a += b;
        }
        self.q_hats[e].extend(rec.q_hat);
        self.errors[e] += rec.errors;
        self.gated[e] += rec.gated;
        self.latched[e] += rec.latched;
        self.updates[e] += rec.updates;
        if let Some(b) = rec.branches {
            let acc = self.branches[e].get_or_insert([0, 0]);
            acc[0] += b[0];
            acc[1] += b[1];
        }
        if !rec.params.is_null() {
            self.params[e] = rec.params;
        }
    }
}

fn seed_for_run(seed: u64, run: usize) -> u64 {
    // splitmix64 of (seed, run): independent, reproducible streams per run
    let mut z = seed ^ (run as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn run_model<Mdl, const N: usize, const W: usize, const M: usize>(
    cfg: &EvalConfig,
    model: Mdl,
    h: SMatrix<f64, M, N>,
    threads: usize,
) -> Result<Report, EvalError>
where
    Mdl: ErrorModel<N, W> + Clone + Send + Sync + 'static,
{
    let exp = Experiment::new(cfg, &model, h)?;
    let knowledge = exp.knowledge()?;
    let totals = exp.run_all(threads);
    Ok(exp.report(&totals, &knowledge))
}

/// A bad `truth:` value, named by its key.
impl From<config::KeyError> for EvalError {
    fn from(e: config::KeyError) -> Self {
        EvalError::Invalid { key: e.key, message: e.why }
    }
}

/// One evaluation: the model, the true noise and the estimators under test; shared read-only by
/// the run threads.
struct Experiment<'a, Mdl, const N: usize, const W: usize, const M: usize> {
    cfg: &'a EvalConfig,
    model: &'a Mdl,
    h: SMatrix<f64, M, N>,
    q_true: SMatrix<f64, W, W>,
    r_true: SMatrix<f64, M, M>,
    /// Every filter starts from x̂ = 0 with the true P₀ (`prior.p`).
    prior: Gaussian<N>,
    /// `(start_s, end_s, process_noise_factor)` of the manoeuvre.
    schedule: Vec<(f64, f64, f64)>,
    specs: Vec<Resolved>,
    gravity: f64,
}

impl<'a, Mdl, const N: usize, const W: usize, const M: usize> Experiment<'a, Mdl, N, W, M>
where
    Mdl: ErrorModel<N, W> + Clone + Send + Sync + 'static,
{
    fn new(cfg: &'a EvalConfig, model: &'a Mdl, h: SMatrix<f64, M, N>) -> Result<Self, EvalError> {
        // true Q, P0, R from the name-keyed maps
        let q_true = cfg.truth.noise_covariance(model.name(), &model.noise_names())?;
        let p0 = cfg.truth.initial_covariance(model.name(), &model.state_names())?;
        let r_true = cfg.truth.measurement_covariance::<M>(model.name())?;
        let schedule: Vec<(f64, f64, f64)> =
            cfg.manoeuvre.iter().map(|m| (m.start_step as f64 * cfg.dt_s, m.end_step as f64 * cfg.dt_s, m.process_noise_factor)).collect();
        let specs = resolve(cfg);
        let prior = Gaussian { t_s: 0.0, x: SVector::<f64, N>::zeros(), p: p0 };
        let gravity = cfg.model.gravity_mps2.unwrap_or(crate::model::GRAVITY_MPS2);
        Ok(Experiment { cfg, model, h, q_true, r_true, prior, schedule, specs, gravity })
    }

    fn estimator(&self, r: &Resolved) -> Result<Box<dyn Estimate<N, M>>, EstimateError> {
        build::<Mdl, N, W, M>(r, self.model, self.cfg, &self.prior, &self.q_true, &self.h, &self.schedule)
    }

    /// Build every estimator once: configuration errors surface before any run, and each
    /// estimator's noise knowledge is taken from here.
    fn knowledge(&self) -> Result<Vec<NoiseKnowledge>, EvalError> {
        let mut knowledge = Vec::with_capacity(self.specs.len());
        for r in &self.specs {
            let e = self.estimator(r).map_err(|source| EvalError::Build { name: r.name.clone(), source })?;
            knowledge.push(e.knowledge());
        }
        Ok(knowledge)
    }

    /// All runs, `threads` at a time, merged in run order.
    fn run_all(&self, threads: usize) -> Totals {
        let mut totals = Totals::new(self.specs.len(), self.cfg.steps, N, M);
        let threads = threads.max(1);
        let mut run = 0;
        while run < self.cfg.runs {
            let chunk: Vec<usize> = (run..(run + threads).min(self.cfg.runs)).collect();
            for out in self.run_chunk(&chunk) {
                totals.add(out);
            }
            run += chunk.len();
        }
        totals
    }

    /// The runs of `chunk`, one thread each (on this one when there is a single run).
    fn run_chunk(&self, chunk: &[usize]) -> Vec<RunOutput> {
        if chunk.len() == 1 {
            vec![self.one_run(chunk[0])]
        } else {
            std::thread::scope(|s| {
                let hs: Vec<_> = chunk.iter().map(|&r| s.spawn(move || self.one_run(r))).collect();
                hs.into_iter().map(|h| h.join().expect("evaluation thread panicked")).collect()
            })
        }
    }

    /// One Monte-Carlo run: the truth simulated from its own seed, every estimator on the same data.
    fn one_run(&self, run: usize) -> RunOutput {
        let cfg = self.cfg;
        let (lo, hi) = (cfg.rmse_range[0], cfg.rmse_range[1]);
        let mut rng = ChaCha8Rng::seed_from_u64(seed_for_run(cfg.seed, run));
        let mut ests: Vec<Box<dyn Estimate<N, M>>> = self.specs.iter().map(|r| self.estimator(r).expect("validated above")).collect();
        let mut recs: Vec<RunRecord> = (0..self.specs.len()).map(|_| RunRecord::new(cfg.steps, N)).collect();
        let mut x = SVector::<f64, N>::from_fn(|i, _| self.prior.p[(i, i)].sqrt() * normal(&mut rng));
        let mut true_sq = vec![0.0; N];
        let mut meas_sq = vec![0.0; M];
        let sqrt_r = self.r_true.map(|v| v.sqrt());
        let mut gnss_t = 0.0;
        for k in 1..=cfg.steps {
            let t = k as f64 * cfg.dt_s;
            let (cond, v) = self.propagate_truth(k, &mut x, &sqrt_r, &mut rng);
            let z = self.h * x + v;
            let in_range = k >= lo && k <= hi;
            if in_range {
                add_squares(&mut true_sq, &x);
                add_squares(&mut meas_sq, &v);
            }
            self.feed_gnss(&mut gnss_t, t, &mut ests, &mut rng);
            let meas = Measurement { z, h: self.h, r: self.r_true };
            for (e, rec) in ests.iter_mut().zip(recs.iter_mut()) {
                rec.count(e.step(t, &cond, Some(&meas)), in_range);
                rec.compare(k, e.as_ref(), &x);
            }
        }
        for (e, rec) in ests.iter().zip(recs.iter_mut()) {
            rec.branches = e.branch_counts();
            if run == 0 {
                rec.params = e.params();
            }
        }
        RunOutput { estimators: recs, true_sq, meas_sq }
    }

    /// The truth from step k − 1 to k (process noise × the manoeuvre's factor); returns the
    /// mid-step flight conditions and the measurement noise drawn for step k.
    fn propagate_truth(
        &self,
        k: usize,
        x: &mut SVector<f64, N>,
        sqrt_r: &SMatrix<f64, M, M>,
        rng: &mut ChaCha8Rng,
    ) -> (FlightConditions, SVector<f64, M>) {
        let cfg = self.cfg;
        let t_prev = (k - 1) as f64 * cfg.dt_s;
        let t = k as f64 * cfg.dt_s;
        let cond = conditions(cfg, t_prev + 0.5 * cfg.dt_s);
        let a = self.model.system_matrix(&cond);
        let phi = transition(&a, cfg.dt_s, cfg.truth_discretisation);
        let g = self.model.noise_input(cfg.dt_s, cfg.truth_discretisation);
        let factor: f64 = self.schedule.iter().filter(|(a, b, _)| t >= *a && t < *b).map(|s| s.2).product();
        let w = SVector::<f64, W>::from_fn(|j, _| (self.q_true[(j, j)] * factor).sqrt() * normal(rng));
        *x = phi * *x + g * w;
        let v = SVector::<f64, M>::from_fn(|i, _| sqrt_r[(i, i)] * normal(rng));
        (cond, v)
    }

    /// The GNSS velocities of the synthetic track due by time `t` (after `gnss_t`), to every estimator.
    fn feed_gnss(&self, gnss_t: &mut f64, t: f64, ests: &mut [Box<dyn Estimate<N, M>>], rng: &mut ChaCha8Rng) {
        let Some(m) = &self.cfg.manoeuvre else { return };
        let step = 1.0 / m.gnss_rate_hz;
        while *gnss_t + step <= t + 1e-9 {
            *gnss_t += step;
            let mut vel = track_velocity(m, self.cfg.dt_s, *gnss_t, self.gravity);
            for c in &mut vel {
                *c += m.gnss_noise_std_mps * normal(rng);
            }
            for o in ests.iter().filter_map(|e| e.overload()) {
                let _ = o.observe_velocity(*gnss_t, vel);
            }
        }
    }

    /// The statistics of the summed runs.
    fn report(&self, totals: &Totals, knowledge: &[NoiseKnowledge]) -> Report {
        let cfg = self.cfg;
        let (lo, hi) = (cfg.rmse_range[0], cfg.rmse_range[1]);
        let count = cfg.runs as f64 * (hi - lo + 1) as f64;
        let band = anees_band(N, cfg.runs, 0.05);
        let oracle_rmse = self.rmse_over(totals, 0, lo, hi);
        let estimators =
            self.specs.iter().enumerate().map(|(e, r)| self.estimator_result(totals, e, r, knowledge[e], &oracle_rmse, band)).collect();
        let state_names = self.model.state_names();
        Report {
            description: cfg.description.clone(),
            model: self.model.name().to_string(),
            seed: cfg.seed,
            runs: cfg.runs,
            steps: cfg.steps,
            dt_s: cfg.dt_s,
            rmse_range: cfg.rmse_range,
            state_names: state_names.iter().map(|s| s.to_string()).collect(),
            true_rms: state_names.iter().enumerate().map(|(i, s)| (s.to_string(), (totals.true_sq[i] / count).sqrt())).collect(),
            measurement_error_rms: totals.meas_sq.iter().map(|v| (v / count).sqrt()).collect(),
            anees_band: [band.0, band.1],
            estimators,
        }
    }

    /// RMSE per state of estimator `e` over the inclusive step range `a..=b`.
    fn rmse_over(&self, totals: &Totals, e: usize, a: usize, b: usize) -> BTreeMap<String, f64> {
        let n = self.cfg.runs as f64 * (b - a + 1) as f64;
        self.model
            .state_names()
            .iter()
            .enumerate()
            .map(|(i, s)| (s.to_string(), ((a..=b).map(|k| totals.sum_sq[e][(k - 1) * N + i]).sum::<f64>() / n).sqrt()))
            .collect()
    }

    fn estimator_result(
        &self,
        totals: &Totals,
        e: usize,
        r: &Resolved,
        kn: NoiseKnowledge,
        oracle_rmse: &BTreeMap<String, f64>,
        band: (f64, f64),
    ) -> EstimatorResult {
        let cfg = self.cfg;
        let (lo, hi) = (cfg.rmse_range[0], cfg.rmse_range[1]);
        let runs = cfg.runs as f64;
        let count = runs * (hi - lo + 1) as f64;
        let rmse = self.rmse_over(totals, e, lo, hi);
        let rmse_vs_oracle = rmse.iter().map(|(k, v)| (k.clone(), v / oracle_rmse[k])).collect();
        let rmse_ranges = cfg.extra_ranges.iter().map(|&[a, b]| (format!("{a}-{b}"), self.rmse_over(totals, e, a, b))).collect();
        let nees_sum: f64 = (lo..=hi).map(|k| totals.sum_nees[e][k - 1]).sum();
        let in_band = (lo..=hi).filter(|&k| {
            let m = totals.sum_nees[e][k - 1] / runs;
            m >= band.0 && m <= band.1
        });
        let (q_med, q_pos) = q_hat_stats(&totals.q_hats[e]);
        let prior_branch_fraction = totals.branches[e].and_then(|b| {
            let total = b[0] + b[1];
            (total > 0).then(|| b[1] as f64 / total as f64)
        });
        let latched_fraction = prior_branch_fraction.map(|_| totals.latched[e] as f64 / totals.updates[e].max(1) as f64);
        EstimatorResult {
            name: r.name.clone(),
            kind: r.kind.to_string(),
            knows_q: kn.knows_q,
            knows_r: kn.knows_r,
            rmse,
            rmse_vs_oracle,
            rmse_ranges,
            nees_mean: nees_sum / count,
            nees_in_band_fraction: in_band.count() as f64 / (hi - lo + 1) as f64,
            half_std_step: self.half_std_steps(totals, e),
            params: totals.params[e].clone(),
            latched_fraction,
            prior_branch_fraction,
            q_hat_median: q_med,
            q_hat_positive_fraction: q_pos,
            step_errors: totals.errors[e],
            gated: totals.gated[e],
        }
    }

    /// Per state, the first step at which √(mean over runs of P_ii) falls below half its initial
    /// value (None when it never does, or starts at 0).
    fn half_std_steps(&self, totals: &Totals, e: usize) -> BTreeMap<String, Option<usize>> {
        let runs = self.cfg.runs as f64;
        self.model
            .state_names()
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let s0 = self.prior.p[(i, i)].sqrt();
                let step = (1..=self.cfg.steps).find(|&k| (totals.sum_p[e][(k - 1) * N + i] / runs).sqrt() < 0.5 * s0);
                (s.to_string(), if s0 > 0.0 { step } else { None })
            })
            .collect()
    }
}

/// `acc[i] += v[i]²`.
fn add_squares<const K: usize>(acc: &mut [f64], v: &SVector<f64, K>) {
    for i in 0..K {
        acc[i] += v[i] * v[i];
    }
}

/// Median of the q̂ values and the fraction of them above 0 (None, None without any).
fn q_hat_stats(q_hats: &[f64]) -> (Option<f64>, Option<f64>) {
    if q_hats.is_empty() {
        return (None, None);
    }
    let mut q = q_hats.to_vec();
    q.sort_by(|a, b| a.total_cmp(b));
    let pos = q.iter().filter(|v| **v > 0.0).count() as f64 / q.len() as f64;
    (Some(q[q.len() / 2]), Some(pos))
}

fn build<Mdl, const N: usize, const W: usize, const M: usize>(
    r: &Resolved,
    model: &Mdl,
    cfg: &EvalConfig,
    prior: &Gaussian<N>,
    q_true: &SMatrix<f64, W, W>,
    h: &SMatrix<f64, M, N>,
    schedule: &[(f64, f64, f64)],
) -> Result<Box<dyn Estimate<N, M>>, EstimateError>
where
    Mdl: ErrorModel<N, W> + Clone + 'static,
{
    let gate = match r.spec {
        EstimatorSpec::Kalman { gate_probability, .. } => gate_probability.map(|p| chi2_quantile(p, M as f64)),
        _ => None,
    };
    crate::estimate::registry::build(
        &r.spec.registry_spec(),
        crate::estimate::BuildContext {
            name: r.name.clone(),
            model,
            disc: cfg.discretisation,
            prior: prior.clone(),
            q: *q_true,
            h: *h,
            dt_hint_s: cfg.dt_s,
            gate_nis: gate,
            q_schedule: if r.oracle { schedule.to_vec() } else { Vec::new() },
            handover_r: None,
        },
    )
}

impl Report {
    /// Human-readable table.
    pub fn table(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "{} — {} runs × {} steps, dt = {} s, seed {}, RMSE over steps {}–{}",
            self.model, self.runs, self.steps, self.dt_s, self.seed, self.rmse_range[0], self.rmse_range[1]
        );
        if !self.description.is_empty() {
            let _ = writeln!(s, "{}", self.description);
        }
        let _ = writeln!(s, "true-state RMS: {}", fmt_map(&self.true_rms));
        let _ = writeln!(
            s,
            "measurement error RMS: {:?}; 95% ANEES band [{:.3}, {:.3}]",
            self.measurement_error_rms.iter().map(|v| format!("{v:.4}")).collect::<Vec<_>>(),
            self.anees_band[0],
            self.anees_band[1]
        );
        let _ = write!(s, "{:<34} {:>2} {:>2}", "estimator", "Q", "R");
        for n in &self.state_names {
            let _ = write!(s, " {:>10}", n);
        }
        let shown = self.state_names.len().min(2);
        for n in &self.state_names[..shown] {
            let _ = write!(s, " {:>8}", format!("×or.{n}"));
        }
        let _ = writeln!(s, " {:>7} {:>6}  extra", "NEES", "inband");
        for e in &self.estimators {
            let _ = write!(s, "{:<34} {:>2} {:>2}", e.name, if e.knows_q { "y" } else { "-" }, if e.knows_r { "y" } else { "-" });
            for n in &self.state_names {
                let _ = write!(s, " {:>10.4e}", e.rmse[n]);
            }
            for n in &self.state_names[..shown] {
                let _ = write!(s, " {:>8.3}", e.rmse_vs_oracle[n]);
            }
            let _ = write!(s, " {:>7.3} {:>6.2} ", e.nees_mean, e.nees_in_band_fraction);
            if let (Some(l), Some(b)) = (e.latched_fraction, e.prior_branch_fraction) {
                let _ = write!(s, " latched {:.1}% (prior branch {:.1}%)", 100.0 * l, 100.0 * b);
            }
            if let Some(q) = e.q_hat_median {
                let _ = write!(s, " q̂ median {:.3}", q);
            }
            for (k, v) in &e.rmse_ranges {
                let _ = write!(s, " [{k}] {}", fmt_map_first(v, &self.state_names[0]));
            }
            if e.step_errors > 0 {
                let _ = write!(s, " errors {}", e.step_errors);
            }
            let _ = writeln!(s);
        }
        let _ = writeln!(s, "half-std steps (first step with std < ½ initial):");
        for e in &self.estimators {
            let _ = writeln!(
                s,
                "  {:<32} {}",
                e.name,
                self.state_names
                    .iter()
                    .map(|n| format!("{n}:{}", e.half_std_step[n].map_or("never".to_string(), |k| k.to_string())))
                    .collect::<Vec<_>>()
                    .join(" ")
            );
        }
        s
    }
}

fn fmt_map(m: &BTreeMap<String, f64>) -> String {
    m.iter().map(|(k, v)| format!("{k}={v:.4e}")).collect::<Vec<_>>().join(" ")
}

fn fmt_map_first(m: &BTreeMap<String, f64>, key: &str) -> String {
    m.get(key).map_or(String::new(), |v| format!("{key}={v:.4e}"))
}
