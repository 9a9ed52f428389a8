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
//! flight. It sits here, above the simulator and the pipeline, so that `analysis` stays pure.

pub mod azimuth_drift;
pub mod config;

pub use config::{ConfigError, EstimatorSpec, EvalConfig, ManoeuvreSpec, ModelKind, ModelSpec, TruthSpec};

use crate::estimate::{CovarianceMemory, Estimate, EstimateError, GainRule, Measurement, Prior};
use crate::model::{transition, Channel3, ErrorModel, FlightConditions, Platform10, Platform8, Test4};
use crate::stats::{anees_band, chi2_quantile};
use nalgebra::{SMatrix, SVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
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
            EstimatorSpec::SeedAdaptive { memory, gain_rule, window, overload_window, .. } => {
                let rule = match gain_rule.unwrap_or(crate::estimate::AdaptiveParams::default().gain_rule) {
                    GainRule::KnownR => "known_r",
                    GainRule::Literal => "3_1_31",
                    GainRule::PerComponent => "per_component",
                };
                let mem = match (memory, window, overload_window) {
                    (Some(CovarianceMemory::Growing), _, _) => "growing".to_string(),
                    (_, _, Some(_)) => "overload".to_string(),
                    (_, w, None) => format!("w{}", w.unwrap_or(50)),
                };
                ("seed_adaptive", format!("seed_adaptive_{rule}_{mem}"))
            }
            EstimatorSpec::Jazwinski { window, overload_window, .. } => (
                "jazwinski",
                if overload_window.is_some() {
                    "jazwinski_overload".into()
                } else {
                    format!("jazwinski_w{}", window.unwrap_or(crate::estimate::JazwinskiParams::default().window))
                },
            ),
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

struct RunOutput {
    estimators: Vec<RunRecord>,
    true_sq: Vec<f64>, // N, summed over range
    meas_sq: Vec<f64>, // M, summed over range
}

fn seed_for_run(seed: u64, run: usize) -> u64 {
    // splitmix64 of (seed, run): independent, reproducible streams per run
    let mut z = seed ^ (run as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(rng)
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
    let invalid = |key: String, message: String| EvalError::Invalid { key, message };
    let state_names = model.state_names();
    let noise_names = model.noise_names();
    // true Q, P0, R from the name-keyed maps
    let mut q_true = SMatrix::<f64, W, W>::zeros();
    for (j, n) in noise_names.iter().enumerate() {
        let v = cfg
            .truth
            .noise_std
            .get(*n)
            .ok_or_else(|| invalid(format!("truth.noise_std.{n}"), format!("missing; {} needs {:?}", model.name(), noise_names)))?;
        q_true[(j, j)] = v * v;
    }
    for k in cfg.truth.noise_std.keys() {
        if !noise_names.contains(&k.as_str()) {
            return Err(invalid(format!("truth.noise_std.{k}"), format!("unknown noise channel; {} has {:?}", model.name(), noise_names)));
        }
    }
    let mut p0 = SMatrix::<f64, N, N>::zeros();
    for (i, n) in state_names.iter().enumerate() {
        let v =
            cfg.truth.initial_std.get(*n).ok_or_else(|| {
                invalid(format!("truth.initial_std.{n}"), format!("missing; {} has states {:?}", model.name(), state_names))
            })?;
        p0[(i, i)] = v * v;
    }
    for k in cfg.truth.initial_std.keys() {
        if !state_names.contains(&k.as_str()) {
            return Err(invalid(format!("truth.initial_std.{k}"), format!("unknown state; {} has {:?}", model.name(), state_names)));
        }
    }
    if cfg.truth.measurement_std.len() != M {
        return Err(invalid("truth.measurement_std".into(), format!("needs {M} value(s) for {}", model.name())));
    }
    let mut r_true = SMatrix::<f64, M, M>::zeros();
    for i in 0..M {
        r_true[(i, i)] = cfg.truth.measurement_std[i].powi(2);
    }
    let schedule: Vec<(f64, f64, f64)> =
        cfg.manoeuvre.iter().map(|m| (m.start_step as f64 * cfg.dt_s, m.end_step as f64 * cfg.dt_s, m.process_noise_factor)).collect();
    let specs = resolve(cfg);
    let prior = Prior { t_s: 0.0, x: SVector::<f64, N>::zeros(), p: p0 };
    // build once to report configuration errors before spending time
    // build once: configuration errors surface before any run, and each estimator's noise
    // knowledge is taken from here
    let mut knowledge = Vec::with_capacity(specs.len());
    for r in &specs {
        let e = build::<Mdl, N, W, M>(r, &model, cfg, &prior, &q_true, &h, &schedule)
            .map_err(|source| EvalError::Build { name: r.name.clone(), source })?;
        knowledge.push(e.knowledge());
    }
    let gravity = cfg.model.gravity_mps2.unwrap_or(crate::model::GRAVITY_MPS2);
    let steps = cfg.steps;
    let ne = specs.len();
    let (lo, hi) = (cfg.rmse_range[0], cfg.rmse_range[1]);

    let one_run = |run: usize| -> RunOutput {
        let mut rng = ChaCha8Rng::seed_from_u64(seed_for_run(cfg.seed, run));
        let mut ests: Vec<Box<dyn Estimate<N, M>>> =
            specs.iter().map(|r| build::<Mdl, N, W, M>(r, &model, cfg, &prior, &q_true, &h, &schedule).expect("validated above")).collect();
        let mut recs: Vec<RunRecord> = (0..ne)
            .map(|_| RunRecord {
                sq_err: vec![0.0; steps * N],
                nees: vec![0.0; steps],
                p_diag: vec![0.0; steps * N],
                q_hat: Vec::new(),
                errors: 0,
                gated: 0,
                latched: 0,
                updates: 0,
                branches: None,
                params: serde_json::Value::Null,
            })
            .collect();
        let mut x = SVector::<f64, N>::from_fn(|i, _| p0[(i, i)].sqrt() * normal(&mut rng));
        let mut true_sq = vec![0.0; N];
        let mut meas_sq = vec![0.0; M];
        let sqrt_r = r_true.map(|v| v.sqrt());
        let mut gnss_t = 0.0;
        for k in 1..=steps {
            let t_prev = (k - 1) as f64 * cfg.dt_s;
            let t = k as f64 * cfg.dt_s;
            let cond = conditions(cfg, t_prev + 0.5 * cfg.dt_s);
            let a = model.system_matrix(&cond);
            let phi = transition(&a, cfg.dt_s, cfg.truth_discretisation);
            let g = model.noise_input(cfg.dt_s, cfg.truth_discretisation);
            let factor: f64 = schedule.iter().filter(|(a, b, _)| t >= *a && t < *b).map(|s| s.2).product();
            let w = SVector::<f64, W>::from_fn(|j, _| (q_true[(j, j)] * factor).sqrt() * normal(&mut rng));
            x = phi * x + g * w;
            let v = SVector::<f64, M>::from_fn(|i, _| sqrt_r[(i, i)] * normal(&mut rng));
            let z = h * x + v;
            if k >= lo && k <= hi {
                for i in 0..N {
                    true_sq[i] += x[i] * x[i];
                }
                for i in 0..M {
                    meas_sq[i] += v[i] * v[i];
                }
            }
            if let Some(m) = &cfg.manoeuvre {
                let step = 1.0 / m.gnss_rate_hz;
                while gnss_t + step <= t + 1e-9 {
                    gnss_t += step;
                    let mut vel = track_velocity(m, cfg.dt_s, gnss_t, gravity);
                    for c in &mut vel {
                        *c += m.gnss_noise_std_mps * normal(&mut rng);
                    }
                    for e in ests.iter_mut() {
                        let _ = e.observe_velocity(gnss_t, vel);
                    }
                }
            }
            let meas = Measurement { z, h, r: r_true };
            for (e, rec) in ests.iter_mut().zip(recs.iter_mut()) {
                match e.step(t, &cond, Some(&meas)) {
                    Ok(rep) => {
                        if rep.accepted {
                            rec.updates += 1;
                            rec.latched += u64::from(rep.latched);
                        }
                        if rep.gated {
                            rec.gated += 1;
                        }
                        if let Some(q) = rep.q_hat {
                            if k >= lo && k <= hi {
                                rec.q_hat.push(q);
                            }
                        }
                    }
                    Err(_) => rec.errors += 1,
                }
                let err = e.state() - x;
                let p = e.covariance();
                for i in 0..N {
                    rec.sq_err[(k - 1) * N + i] = err[i] * err[i];
                    rec.p_diag[(k - 1) * N + i] = p[(i, i)];
                }
                rec.nees[k - 1] = match p.cholesky() {
                    Some(ch) => (err.transpose() * ch.solve(&err))[(0, 0)],
                    None => f64::NAN,
                };
            }
        }
        for (e, rec) in ests.iter().zip(recs.iter_mut()) {
            rec.branches = e.branch_counts();
            if run == 0 {
                rec.params = e.params();
            }
        }
        RunOutput { estimators: recs, true_sq, meas_sq }
    };

    // accumulate in run order
    let mut sum_sq = vec![vec![0.0; steps * N]; ne];
    let mut sum_nees = vec![vec![0.0; steps]; ne];
    let mut sum_p = vec![vec![0.0; steps * N]; ne];
    let mut q_hats: Vec<Vec<f64>> = vec![Vec::new(); ne];
    let mut errors = vec![0u64; ne];
    let mut gated = vec![0u64; ne];
    let mut latched = vec![0u64; ne];
    let mut updates = vec![0u64; ne];
    let mut branches: Vec<Option<[u64; 2]>> = vec![None; ne];
    let mut params = vec![serde_json::Value::Null; ne];
    let mut true_sq = vec![0.0; N];
    let mut meas_sq = vec![0.0; M];
    let threads = threads.max(1);
    let mut run = 0;
    while run < cfg.runs {
        let chunk: Vec<usize> = (run..(run + threads).min(cfg.runs)).collect();
        let outs: Vec<RunOutput> = if chunk.len() == 1 {
            vec![one_run(chunk[0])]
        } else {
            std::thread::scope(|s| {
                let hs: Vec<_> = chunk.iter().map(|&r| s.spawn(move || one_run(r))).collect();
                hs.into_iter().map(|h| h.join().expect("evaluation thread panicked")).collect()
            })
        };
        for out in outs {
            for (e, rec) in out.estimators.into_iter().enumerate() {
                for (a, b) in sum_sq[e].iter_mut().zip(&rec.sq_err) {
                    *a += b;
                }
                for (a, b) in sum_nees[e].iter_mut().zip(&rec.nees) {
                    *a += b;
                }
                for (a, b) in sum_p[e].iter_mut().zip(&rec.p_diag) {
                    *a += b;
                }
                q_hats[e].extend(rec.q_hat);
                errors[e] += rec.errors;
                gated[e] += rec.gated;
                latched[e] += rec.latched;
                updates[e] += rec.updates;
                if let Some(b) = rec.branches {
                    let acc = branches[e].get_or_insert([0, 0]);
                    acc[0] += b[0];
                    acc[1] += b[1];
                }
                if !rec.params.is_null() {
                    params[e] = rec.params;
                }
            }
            for (a, b) in true_sq.iter_mut().zip(&out.true_sq) {
                *a += b;
            }
            for (a, b) in meas_sq.iter_mut().zip(&out.meas_sq) {
                *a += b;
            }
        }
        run += chunk.len();
    }

    let runs = cfg.runs as f64;
    let count = runs * (hi - lo + 1) as f64;
    let band = anees_band(N, cfg.runs, 0.05);
    let rmse_over = |e: usize, a: usize, b: usize| -> BTreeMap<String, f64> {
        let n = runs * (b - a + 1) as f64;
        state_names
            .iter()
            .enumerate()
            .map(|(i, s)| (s.to_string(), ((a..=b).map(|k| sum_sq[e][(k - 1) * N + i]).sum::<f64>() / n).sqrt()))
            .collect()
    };
    let oracle_rmse = rmse_over(0, lo, hi);
    let mut results = Vec::new();
    for (e, r) in specs.iter().enumerate() {
        let rmse = rmse_over(e, lo, hi);
        let rmse_vs_oracle = rmse.iter().map(|(k, v)| (k.clone(), v / oracle_rmse[k])).collect();
        let rmse_ranges = cfg.extra_ranges.iter().map(|&[a, b]| (format!("{a}-{b}"), rmse_over(e, a, b))).collect();
        let nees_sum: f64 = (lo..=hi).map(|k| sum_nees[e][k - 1]).sum();
        let in_band = (lo..=hi).filter(|&k| {
            let m = sum_nees[e][k - 1] / runs;
            m >= band.0 && m <= band.1
        });
        let half_std_step = state_names
            .iter()
            .enumerate()
            .map(|(i, s)| {
                let s0 = p0[(i, i)].sqrt();
                let step = (1..=steps).find(|&k| (sum_p[e][(k - 1) * N + i] / runs).sqrt() < 0.5 * s0);
                (s.to_string(), if s0 > 0.0 { step } else { None })
            })
            .collect();
        let mut q = q_hats[e].clone();
        let (q_med, q_pos) = if q.is_empty() {
            (None, None)
        } else {
            q.sort_by(|a, b| a.total_cmp(b));
            let pos = q.iter().filter(|v| **v > 0.0).count() as f64 / q.len() as f64;
            (Some(q[q.len() / 2]), Some(pos))
        };
        let prior_branch_fraction = branches[e].and_then(|b| {
            let total = b[0] + b[1];
            (total > 0).then(|| b[1] as f64 / total as f64)
        });
        let latched_fraction = prior_branch_fraction.map(|_| latched[e] as f64 / updates[e].max(1) as f64);
        let kn = knowledge[e];
        results.push(EstimatorResult {
            name: r.name.clone(),
            kind: r.kind.to_string(),
            knows_q: kn.knows_q,
            knows_r: kn.knows_r,
            rmse,
            rmse_vs_oracle,
            rmse_ranges,
            nees_mean: nees_sum / count,
            nees_in_band_fraction: in_band.count() as f64 / (hi - lo + 1) as f64,
            half_std_step,
            params: params[e].clone(),
            latched_fraction,
            prior_branch_fraction,
            q_hat_median: q_med,
            q_hat_positive_fraction: q_pos,
            step_errors: errors[e],
            gated: gated[e],
        });
    }
    Ok(Report {
        description: cfg.description.clone(),
        model: model.name().to_string(),
        seed: cfg.seed,
        runs: cfg.runs,
        steps,
        dt_s: cfg.dt_s,
        rmse_range: cfg.rmse_range,
        state_names: state_names.iter().map(|s| s.to_string()).collect(),
        true_rms: state_names.iter().enumerate().map(|(i, s)| (s.to_string(), (true_sq[i] / count).sqrt())).collect(),
        measurement_error_rms: meas_sq.iter().map(|v| (v / count).sqrt()).collect(),
        anees_band: [band.0, band.1],
        estimators: results,
    })
}

fn build<Mdl, const N: usize, const W: usize, const M: usize>(
    r: &Resolved,
    model: &Mdl,
    cfg: &EvalConfig,
    prior: &Prior<N>,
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
