//! Issue 21, item 4: why the §4.7 reduced measurement of the azimuth drift is not faster than the
//! filter, measured as information (`navc analyze azimuth-drift --bound`).
//!
//! [`bound_on_flight`] flies a scenario once and, from the same DISS samples, computes:
//!
//! - **the full data's bounds** on σ(εz) over time (`analysis::drift_information`): the
//!   Cramér–Rao σ of an unbiased estimator of εz with the 8 other unknowns (7 INS error states and
//!   the DISS scale factor) free, and the Bayesian σ with the pipeline's prior — what the Kalman
//!   filter with the truth's model (constant drifts, no process noise) would report as its P;
//! - **the pipeline's filter**: its σ(εz) from P and its actual error, with the drift modelled as a
//!   random constant (μ = 1e-9 /s, the truth's model) and as the deployed Markov process;
//! - **per candidate period T of the §4.7 blocks** (5 cross-track + 2 along-track samples):
//!   the (4.3.9) degree of εz (bias counted), the εz share of the null direction; the block
//!   *alone*: its unbiased information about εz (0 when εz is not estimable from its 7 numbers)
//!   and its Bayesian σ with the prior; the blocks *jointly*, linked through the dynamics (the
//!   best any estimator built from the reduced blocks can do: its Cramér–Rao and Bayesian σ over
//!   time); and the exact RMS error of the §4.7 estimate itself (each block's S⁺ value averaged
//!   with its weights, μ = 0, q = 0), under the prior.
//!
//! The time each needs to reach a target σ (default 20 % of the drift's prior σ) is the result.
//! Since a block is a linear function of the DISS samples, no estimator built from blocks can
//! reach the target before the full data's Bayesian bound does; the filter with the truth's model
//! attains that bound. So the most a reduced-measurement method can gain over that filter is the
//! ratio filter time / bound time, and the goal (≥ 2× faster) needs it ≥ 2.

use super::azimuth_drift::{fly, truth_at, FlightError};
use crate::analysis::azimuth_drift::{
    model_coefficients, score, stack_block, Coefficients, DriftSample, SamplerConfig, BLOCK_SAMPLES, DEFAULT_NOMINAL,
};
use crate::analysis::drift_information::{
    block_alone, block_terms, origin_transitions, sample_terms, time_to, AveragedS47, Information, INFO_STATES,
};
use crate::fusion::PipelineConfig;
use crate::model::platform::EZ;
use crate::model::PlatformParams;
use crate::sim::Scenario;
use serde::Serialize;

fn invalid(what: &str, detail: String) -> FlightError {
    FlightError::Invalid { what: what.to_string(), detail }
}

/// Settings of [`bound_on_flight`].
#[derive(Clone, Debug)]
pub struct BoundConfig {
    pub scenario: Scenario,
    pub seed: u64,
    pub hours: f64,
    /// Truth/INS rate of the simulation, Hz.
    pub rate_hz: f64,
    /// Candidate sample periods T of the §4.7 blocks, s.
    pub periods_s: Vec<f64>,
    /// Period of the samples that stand for the full data, s (averaging the 10 Hz DISS
    /// differences over 1 s loses nothing about states that change over minutes).
    pub fine_period_s: f64,
    /// Spacing of the full data's σ curve, s.
    pub grid_s: f64,
    /// The compared filter (its initial σ is also the prior of the Bayesian bounds).
    pub pipeline: PipelineConfig,
    /// The σ(εz) to reach, rad/s (default 20 % of the drift's prior σ).
    pub target_sigma: f64,
    /// The filter's actual error counts as there once |ε̂z − εz| ≤ target_sigma to the end,
    /// for at least this long, s.
    pub min_hold_s: f64,
    /// Independent windows of the full data, s: each window's information about εz with every
    /// other unknown free (the reduced-measurement idea with all of a window's samples and a
    /// full-rank S), summed over the windows.
    pub windows_s: Vec<f64>,
}

impl BoundConfig {
    pub fn new(scenario: Scenario, hours: f64) -> Self {
        let pipeline = PipelineConfig::default();
        BoundConfig {
            seed: scenario.seed,
            scenario,
            hours,
            rate_hz: 10.0,
            periods_s: vec![60.0, 120.0, 300.0, 600.0, 1200.0],
            fine_period_s: 1.0,
            grid_s: 60.0,
            target_sigma: 0.2 * pipeline.initial_drift_std_rps,
            pipeline,
            min_hold_s: 1800.0,
            windows_s: vec![900.0, 1800.0, 3600.0, 7200.0],
        }
    }
}

/// The prior σ of the 10 unknowns: the pipeline's initial σ (velocity, tilt, azimuth, drift,
/// latitude, DISS scale factor).
pub fn prior_of(p: &PipelineConfig) -> [f64; INFO_STATES] {
    let (v, t, a, d) = (p.initial_velocity_std_mps, p.initial_tilt_std_rad, p.initial_azimuth_std_rad, p.initial_drift_std_rps);
    [v, v, t, t, a, d, d, d, p.initial_position_std_rad, p.diss.scale_factor_std]
}

/// A batch estimator's εz over the flight and when its actual error reaches the target.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Estimator {
    /// First time from which |ε̂z − εz| stays ≤ the target (for the hold), s.
    pub time_to_error_s: Option<f64>,
    pub final_error: f64,
    /// (t, ε̂z − εz, its σ).
    pub series: Vec<(f64, f64, f64)>,
}

fn estimator(series: Vec<(f64, f64, f64)>, target: f64, hold: f64) -> Estimator {
    let err: Vec<(f64, f64)> = series.iter().map(|p| (p.0, p.1.abs())).collect();
    let end = series.last().map_or(0.0, |p| p.0);
    Estimator {
        time_to_error_s: time_to(&err, target).filter(|t| end - t >= hold),
        final_error: series.last().map_or(f64::NAN, |p| p.1),
        series,
    }
}

/// σ(εz) bounds of the full data at one time.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SigmaPoint {
    pub t_s: f64,
    /// Cramér–Rao σ of an unbiased estimator (∞ while εz is not estimable), rad/s.
    pub unbiased: f64,
    /// Bayesian σ with the prior (= the P of a Kalman filter with the truth's model), rad/s.
    pub bayes: f64,
}

/// The pipeline's filter.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FilterResult {
    /// "constant" (μ = 1e-9 /s) or "markov" (the deployed μ).
    pub drift_model: String,
    /// `diss.scale_factor_min_degree` (0 = the DISS scale factor always estimated; the default
    /// 0.5 leaves it a consider state while its live degree is below 0.5).
    pub scale_factor_min_degree: f64,
    /// First time from which its σ(εz) from P stays ≤ the target, s.
    pub time_to_sigma_s: Option<f64>,
    /// First time from which its actual |ε̂z − εz| stays ≤ the target (for the hold), s.
    pub time_to_error_s: Option<f64>,
    pub final_sigma: f64,
    pub final_error: f64,
    /// (t, σ from P, |error|), thinned to the full data's grid.
    pub series: Vec<(f64, f64, f64)>,
}

/// One candidate period of the §4.7 blocks.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PeriodResult {
    pub period_s: f64,
    pub blocks: usize,
    /// (4.3.9) degree of εz with the S⁺ bias counted (mean over the blocks, as the issue-11 selection).
    pub lambda_with_bias: f64,
    /// Mean |n̂_εz| of the 8-state model's null direction (scaled).
    pub mean_null_share: f64,
    /// Blocks from whose 7 numbers alone εz is unbiasedly estimable (9 unknowns).
    pub alone_estimable_blocks: usize,
    /// Σ over the blocks of their unbiased information about εz, (rad/s)⁻²: what the §4.7
    /// structure (each block on its own, then averaged) can ever have.
    pub alone_information: f64,
    /// Median over the blocks of one block's Bayesian σ(εz) with the prior, rad/s.
    pub alone_posterior_sigma_median: f64,
    /// The blocks jointly (linked through the dynamics): time to the target, unbiased and Bayesian, s.
    pub joint_time_unbiased_s: Option<f64>,
    pub joint_time_bayes_s: Option<f64>,
    pub joint_final: SigmaPoint,
    /// The blocks jointly, as an estimator (the Bayesian posterior mean from their 7 numbers each,
    /// linked through the dynamics): its actual error.
    pub joint_estimator: Estimator,
    /// The §4.7 estimate itself (S⁺ per block, averaged): exact RMS error under the prior at the
    /// end, rad/s, and the time it reaches the target; its actual error on this flight.
    pub s47_final_rms: f64,
    pub s47_time_s: Option<f64>,
    pub s47_final_error: f64,
    pub joint_curve: Vec<SigmaPoint>,
    pub s47_curve: Vec<(f64, f64)>,
}

/// Independent windows of the full data.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct WindowResult {
    pub window_s: f64,
    pub windows: usize,
    /// Windows from which εz is unbiasedly estimable on their own.
    pub estimable: usize,
    /// The summed information's σ at the end, rad/s, and its time to the target.
    pub final_sigma: f64,
    pub time_s: Option<f64>,
}

/// Values at one time of the flight.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Checkpoint {
    pub t_s: f64,
    pub full: SigmaPoint,
    /// The best over T of the blocks jointly (Bayesian).
    pub best_joint_bayes: f64,
    /// The best over T of the §4.7 estimate's RMS error.
    pub best_s47_rms: f64,
    /// The constant-model filter: σ from P and |error|; |error| with k always estimated.
    pub filter_sigma: f64,
    pub filter_error: f64,
    pub filter_k_error: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BoundReport {
    pub seed: u64,
    pub hours: f64,
    pub target_sigma: f64,
    pub prior_sigma: f64,
    pub truth_ez: f64,
    pub full_curve: Vec<SigmaPoint>,
    pub full_time_unbiased_s: Option<f64>,
    pub full_time_bayes_s: Option<f64>,
    /// The full data as a batch estimator (the Bayesian posterior mean, i.e. a Kalman filter with
    /// the truth's model and Q = 0, in square-root information form): its actual error.
    pub full_estimator: Estimator,
    /// d ln I / d ln t of the full data's unbiased information about εz over the second half of
    /// the flight (3 = a ramp measured with white noise; 1 = independent pieces).
    pub information_exponent: f64,
    pub filters: Vec<FilterResult>,
    pub periods: Vec<PeriodResult>,
    pub windows: Vec<WindowResult>,
    pub checkpoints: Vec<Checkpoint>,
    /// The lower bound on the time of any estimator built from the reduced blocks (the best T,
    /// Bayesian, so it holds for biased estimators too), s.
    pub bound_time_s: Option<f64>,
    pub bound_period_s: Option<f64>,
    /// The constant-model filter's time to the target σ from P, s.
    pub filter_time_s: Option<f64>,
    /// filter time / bound time: the most a reduced-measurement method could gain.
    pub max_speedup: Option<f64>,
    /// The blocks jointly as a batch estimator: the best T's time to |error| ≤ target, s.
    pub joint_error_time_s: Option<f64>,
    /// Three lines: the σ comparison, the §4.7 estimate as specified, the actual errors.
    pub verdict: String,
}

/// The value of a time-ordered curve at `t` (the last point at or before it; NaN before the first).
fn at<T: Copy>(series: &[T], t: f64, time: impl Fn(&T) -> f64, value: impl Fn(&T) -> f64) -> f64 {
    let i = series.partition_point(|p| time(p) <= t + 1e-9);
    if i == 0 {
        f64::NAN
    } else {
        value(&series[i - 1])
    }
}

fn period_result(
    period_s: f64,
    samples: &[DriftSample],
    prior: &[f64; INFO_STATES],
    cfg: &BoundConfig,
    truth: &[(f64, f64)],
) -> Result<Option<PeriodResult>, FlightError> {
    let target = cfg.target_sigma;
    let phis = origin_transitions(samples)?;
    let mut joint = Information::new(prior)?;
    let mut s47 = AveragedS47::new(*prior, DEFAULT_NOMINAL)?;
    let (mut joint_curve, mut joint_est, mut s47_curve, mut alone_sigma, mut blocks) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let (mut estimable, mut alone_info, mut share) = (0usize, 0.0, 0.0);
    for (c, chunk) in samples.chunks_exact(BLOCK_SAMPLES).enumerate() {
        let Ok(b) = stack_block(chunk) else { continue };
        let Ok(m) = model_coefficients(&b, &DEFAULT_NOMINAL) else { continue };
        let phi = &phis[c * BLOCK_SAMPLES];
        for (h, z, v) in block_terms(chunk, phi)? {
            joint.add_measured(&h, z, v)?;
        }
        let t = b.t_available_s;
        let (mean, sd) = joint.posterior(prior, EZ)?;
        joint_curve.push(SigmaPoint { t_s: t, unbiased: joint.marginal(EZ)?.sigma, bayes: sd });
        joint_est.push((t, mean - truth_at(truth, t), sd));
        s47.add(chunk, phi)?;
        s47_curve.push((t, s47.rms_error()));
        let alone = block_alone(chunk, prior)?;
        if alone.marginal.information > 0.0 {
            estimable += 1;
        }
        alone_info += alone.marginal.information;
        alone_sigma.push(alone.posterior_sigma);
        share += m.null_ez_share;
        blocks.push(b);
    }
    if blocks.is_empty() {
        return Ok(None);
    }
    let cand = score("bound", period_s, Coefficients::Model, &blocks, None, &DEFAULT_NOMINAL)?;
    alone_sigma.sort_by(f64::total_cmp);
    let unb: Vec<(f64, f64)> = joint_curve.iter().map(|p| (p.t_s, p.unbiased)).collect();
    let bay: Vec<(f64, f64)> = joint_curve.iter().map(|p| (p.t_s, p.bayes)).collect();
    let n = blocks.len();
    let t_end = blocks[n - 1].t_available_s;
    Ok(Some(PeriodResult {
        period_s,
        blocks: n,
        lambda_with_bias: cand.lambda_with_bias,
        mean_null_share: share / n as f64,
        alone_estimable_blocks: estimable,
        alone_information: alone_info,
        alone_posterior_sigma_median: alone_sigma[n / 2],
        joint_time_unbiased_s: time_to(&unb, target),
        joint_time_bayes_s: time_to(&bay, target),
        joint_final: *joint_curve.last().expect("one block at least"),
        joint_estimator: estimator(joint_est, target, cfg.min_hold_s),
        s47_final_rms: s47.rms_error(),
        s47_time_s: time_to(&s47_curve, target),
        s47_final_error: s47.estimate() - truth_at(truth, t_end),
        joint_curve,
        s47_curve,
    }))
}

fn hours(t: Option<f64>) -> String {
    t.map_or("never".into(), |t| format!("{:.2} h", t / 3600.0))
}

/// The issue-21 measurement (see the module docs).
pub fn bound_on_flight(cfg: &BoundConfig) -> Result<BoundReport, FlightError> {
    if !(cfg.hours.is_finite() && cfg.hours > 0.0 && cfg.hours <= 48.0) {
        return Err(invalid("hours", format!("must be in (0, 48], got {}", cfg.hours)));
    }
    for (k, v) in [("target_sigma", cfg.target_sigma), ("fine_period_s", cfg.fine_period_s), ("grid_s", cfg.grid_s)] {
        if !(v.is_finite() && v > 0.0) {
            return Err(invalid(k, format!("must be finite and > 0, got {v}")));
        }
    }
    if !(cfg.min_hold_s.is_finite() && cfg.min_hold_s >= 0.0) {
        return Err(invalid("min_hold_s", format!("must be finite and ≥ 0, got {}", cfg.min_hold_s)));
    }
    if cfg.periods_s.is_empty() {
        return Err(FlightError::TooShort { what: "candidate periods".into(), got: 0, need: 1 });
    }
    let prior = prior_of(&cfg.pipeline);
    if prior.iter().any(|p| !(p.is_finite() && *p > 0.0)) {
        return Err(invalid("pipeline initial σ", format!("must be finite and > 0, got {prior:?}")));
    }
    let duration = cfg.hours * 3600.0;
    // the truth's model: constant drifts (μ = 0) for the bounds; the filter both ways
    let mut constant = cfg.pipeline.clone();
    constant.drift_markov_per_s = 1e-9;
    let mut constant_k = constant.clone();
    constant_k.diss.scale_factor_min_degree = 0.0;
    let pipelines = vec![constant, constant_k, cfg.pipeline.clone()];
    let sampler = |period_s: f64| SamplerConfig {
        period_s,
        model: PlatformParams { drift_markov_per_s: 0.0, ..Default::default() },
        discretisation: cfg.pipeline.discretisation,
        extended: true,
        ..Default::default()
    };
    let mut periods = vec![cfg.fine_period_s];
    periods.extend(&cfg.periods_s);
    let samplers = vec![periods.iter().map(|p| sampler(*p)).collect::<Vec<_>>()];
    for s in &samplers[0] {
        s.validate()?;
    }
    let flown = fly(&cfg.scenario, cfg.seed, duration, cfg.rate_hz, &pipelines, &samplers)?;
    let target = cfg.target_sigma;

    // the full data
    let fine = &flown.samples[0][0];
    let phis = origin_transitions(fine)?;
    let mut full = Information::new(&prior)?;
    let (mut full_curve, mut full_est) = (Vec::new(), Vec::new());
    let mut next_grid = cfg.grid_s;
    // independent windows: (length, open accumulator, its end, summed information, σ series, estimable, count)
    struct Win {
        len: f64,
        acc: Information,
        end: f64,
        info: f64,
        series: Vec<(f64, f64)>,
        estimable: usize,
        count: usize,
    }
    let mut wins = cfg
        .windows_s
        .iter()
        .filter(|w| w.is_finite() && **w > 0.0)
        .map(|&len| {
            Ok(Win {
                len,
                acc: Information::new(&prior)?,
                end: fine[0].t_start_s + len,
                info: 0.0,
                series: Vec::new(),
                estimable: 0,
                count: 0,
            })
        })
        .collect::<Result<Vec<_>, FlightError>>()?;
    for (s, phi) in fine.iter().zip(&phis) {
        let terms = sample_terms(s, phi)?;
        for (h, z, v) in &terms {
            full.add_measured(h, *z, *v)?;
        }
        for w in &mut wins {
            for (h, z, v) in &terms {
                w.acc.add_measured(h, *z, *v)?;
            }
            if s.t_end_s + 1e-9 >= w.end {
                let m = w.acc.marginal(EZ)?;
                w.info += m.information;
                w.estimable += usize::from(m.information > 0.0);
                w.count += 1;
                w.series.push((s.t_end_s, if w.info > 0.0 { 1.0 / w.info.sqrt() } else { f64::INFINITY }));
                w.acc = Information::new(&prior)?;
                w.end += w.len;
            }
        }
        let t = s.t_end_s - fine[0].t_start_s;
        if t + 1e-9 >= next_grid {
            let (mean, sd) = full.posterior(&prior, EZ)?;
            full_curve.push(SigmaPoint { t_s: s.t_end_s, unbiased: full.marginal(EZ)?.sigma, bayes: sd });
            full_est.push((s.t_end_s, mean - truth_at(&flown.truth, s.t_end_s), sd));
            while next_grid <= t + 1e-9 {
                next_grid += cfg.grid_s;
            }
        }
    }
    let unb: Vec<(f64, f64)> = full_curve.iter().map(|p| (p.t_s, p.unbiased)).collect();
    let bay: Vec<(f64, f64)> = full_curve.iter().map(|p| (p.t_s, p.bayes)).collect();
    let information_exponent = {
        let end = full_curve.last().map_or(f64::NAN, |p| p.t_s);
        let mid = at(&full_curve, 0.5 * end, |p| p.t_s, |p| p.unbiased);
        let last = full_curve.last().map_or(f64::NAN, |p| p.unbiased);
        // I = 1/σ², so d ln I / d ln t = 2 ln(σ_mid/σ_end) / ln 2
        2.0 * (mid / last).ln() / std::f64::consts::LN_2
    };

    let windows: Vec<WindowResult> = wins
        .into_iter()
        .map(|w| WindowResult {
            window_s: w.len,
            windows: w.count,
            estimable: w.estimable,
            final_sigma: w.series.last().map_or(f64::INFINITY, |p| p.1),
            time_s: time_to(&w.series, target),
        })
        .collect();

    // the filter
    let mut filters = Vec::new();
    for (v, name) in ["constant", "constant", "markov"].iter().enumerate() {
        let series = &flown.pipeline[v];
        let sig: Vec<(f64, f64)> = series.iter().map(|p| (p.0, p.2)).collect();
        let err: Vec<(f64, f64)> = series.iter().map(|p| (p.0, (p.1 - truth_at(&flown.truth, p.0)).abs())).collect();
        let end = series.last().map_or(0.0, |p| p.0);
        let mut thinned = Vec::new();
        let mut next = cfg.grid_s;
        for (s, e) in sig.iter().zip(&err) {
            if s.0 >= next {
                thinned.push((s.0, s.1, e.1));
                next += cfg.grid_s;
            }
        }
        filters.push(FilterResult {
            drift_model: name.to_string(),
            scale_factor_min_degree: pipelines[v].diss.scale_factor_min_degree,
            time_to_sigma_s: time_to(&sig, target),
            time_to_error_s: time_to(&err, target).filter(|t| end - t >= cfg.min_hold_s),
            final_sigma: sig.last().map_or(f64::NAN, |p| p.1),
            final_error: series.last().map_or(f64::NAN, |p| p.1 - truth_at(&flown.truth, p.0)),
            series: thinned,
        });
    }

    // the blocks
    let mut results = Vec::new();
    for (k, &p) in cfg.periods_s.iter().enumerate() {
        if let Some(r) = period_result(p, &flown.samples[0][k + 1], &prior, cfg, &flown.truth)? {
            results.push(r);
        }
    }
    let best = results.iter().filter_map(|r| r.joint_time_bayes_s.map(|t| (t, r.period_s))).min_by(|a, b| a.0.total_cmp(&b.0));
    let filter_time = filters[0].time_to_sigma_s;
    let mut checkpoints = Vec::new();
    let mut t = 1800.0;
    while t <= duration + 1e-6 {
        let f = &filters[0].series;
        checkpoints.push(Checkpoint {
            t_s: t,
            full: SigmaPoint {
                t_s: t,
                unbiased: at(&full_curve, t, |p| p.t_s, |p| p.unbiased),
                bayes: at(&full_curve, t, |p| p.t_s, |p| p.bayes),
            },
            best_joint_bayes: results
                .iter()
                .map(|r| at(&r.joint_curve, t, |p| p.t_s, |p| p.bayes))
                .filter(|v| v.is_finite())
                .fold(f64::INFINITY, f64::min),
            best_s47_rms: results
                .iter()
                .map(|r| at(&r.s47_curve, t, |p| p.0, |p| p.1))
                .filter(|v| v.is_finite())
                .fold(f64::INFINITY, f64::min),
            filter_sigma: at(f, t, |p| p.0, |p| p.1),
            filter_error: at(f, t, |p| p.0, |p| p.2),
            filter_k_error: at(&filters[1].series, t, |p| p.0, |p| p.2),
        });
        t += 1800.0;
    }
    let max_speedup = match (filter_time, best) {
        (Some(f), Some((b, _))) if b > 0.0 => Some(f / b),
        _ => None,
    };
    let joint_error =
        results.iter().filter_map(|r| r.joint_estimator.time_to_error_s.map(|t| (t, r.period_s))).min_by(|a, b| a.0.total_cmp(&b.0));
    let versus = |t: Option<f64>| match (t, joint_error) {
        (Some(f), Some((j, _))) if j > 0.0 => format!("{} ({:.2}× the blocks' time)", hours(Some(f)), f / j),
        (t, _) => hours(t),
    };
    let sigma_line = match (filter_time, best) {
        (Some(f), Some((b, p))) => format!(
            "σ: {} — no estimator built from the §4.7 blocks reaches σ(εz) ≤ {target:.1e} before {} (T = {:.0} min, the blocks jointly, Bayesian bound); the filter's σ from P (constant drift model) reaches it at {}: the most a reduced-measurement method can gain is ×{:.2}",
            if f / b < 2.0 { "cannot" } else { "the bound allows ≥ 2×" },
            hours(Some(b)),
            p / 60.0,
            hours(Some(f)),
            f / b
        ),
        (None, Some((b, p))) => format!(
            "σ: the filter (constant drift model) does not reach σ(εz) ≤ {target:.1e} in {} h; the blocks jointly (T = {:.0} min) could at {}",
            cfg.hours,
            p / 60.0,
            hours(Some(b))
        ),
        (_, None) => format!(
            "σ: cannot — no estimator built from the §4.7 blocks reaches σ(εz) ≤ {target:.1e} within {} h (filter, constant drift model: {})",
            cfg.hours,
            hours(filter_time)
        ),
    };
    let blocks: usize = results.iter().map(|r| r.blocks).sum();
    let estimable: usize = results.iter().map(|r| r.alone_estimable_blocks).sum();
    let best_rms = results.iter().map(|r| r.s47_final_rms).fold(f64::INFINITY, f64::min);
    let alone_line = format!(
        "§4.7 as specified (each block alone, then averaged): εz is estimable from {estimable} of {blocks} blocks; the averaged estimate's exact RMS error at the end is ≥ {best_rms:.2e} ({:.0} % of the prior σ) for every T: {}",
        100.0 * best_rms / prior[EZ],
        if results.iter().any(|r| r.s47_time_s.is_some()) { "it reaches the target for some T" } else { "it never reaches the target" }
    );
    let error_line = format!(
        "actual error |ε̂z − εz| ≤ {target:.1e} (held to the end) from: the blocks jointly (batch estimate) {}{}; the filter as configured {}, with k always estimated {}",
        hours(joint_error.map(|j| j.0)),
        joint_error.map_or(String::new(), |j| format!(" (T = {:.0} min)", j.1 / 60.0)),
        versus(filters[0].time_to_error_s),
        versus(filters[1].time_to_error_s),
    );
    let verdict = format!("{sigma_line}\n{alone_line}\n{error_line}");
    Ok(BoundReport {
        seed: cfg.seed,
        hours: cfg.hours,
        target_sigma: target,
        prior_sigma: prior[EZ],
        truth_ez: flown.truth.last().map_or(f64::NAN, |p| p.1),
        full_time_unbiased_s: time_to(&unb, target),
        full_time_bayes_s: time_to(&bay, target),
        full_estimator: estimator(full_est, target, cfg.min_hold_s),
        full_curve,
        information_exponent,
        filters,
        periods: results,
        windows,
        checkpoints,
        bound_time_s: best.map(|b| b.0),
        bound_period_s: best.map(|b| b.1),
        filter_time_s: filter_time,
        max_speedup,
        joint_error_time_s: joint_error.map(|j| j.0),
        verdict,
    })
}
