//! The issue-11 flight experiment of `navc analyze azimuth-drift`: on a simulated DISS-aided flight,
//! the time until the azimuth-drift estimate stays within a tolerance (20 %) of the truth, the
//! §4.7 reduced-measurement method of [`crate::analysis::azimuth_drift`] against the pipeline's
//! Kalman filter.
//!
//! [`compare_on_flight`] flies the scenario once through [`Simulator`], feeding one [`Pipeline`]
//! per drift-model variant and one [`DriftSampler`] per candidate sample period T. Each method runs
//! with the pipeline's Markov drift model and, optionally, with the drift modelled as a random
//! constant (the truth's model). The §4.7 period is chosen a priori, from the trajectory alone, by
//! the highest degree of εz with the model bias counted. With a [`CalibrationConfig`], fixed
//! coefficient sets are also identified on a second flight (same trajectory, other seed, other εz
//! and DISS scale factor, so that a set which only memorises biases does not carry over), scored
//! on held-out blocks and applied to the compared flight. An estimate counts as settled only if it
//! stays within the tolerance for at least `min_hold_s` before the flight ends.
//!
//! It lives in `evaluate`, not `analysis`, because it runs the simulator and the pipeline: the
//! §4.7 math stays pure and synchronous below both. The measured results and why the filter wins
//! are in docs/analysis.md ("Reduced measurements and the azimuth drift").

use crate::analysis::azimuth_drift::{
    block_degree, blocks_of, model_coefficients, refine, score, select, settling_time, AzimuthDriftError, Block, Candidate, Coefficients,
    DriftFilter, DriftSample, DriftSampler, Reference, SamplerConfig, DEFAULT_NOMINAL, STATES,
};
use crate::analysis::scalar::ProcessNoiseMode;
use crate::fusion::{Output, Pipeline, PipelineConfig};
use crate::measure::Input;
use crate::model::platform::EZ;
use crate::model::PlatformParams;
use crate::sim::log::Record;
use crate::sim::scenario::ScenarioError;
use crate::sim::trajectory::{Direction, Segment};
use crate::sim::{Scenario, Simulator};
use serde::Serialize;
use thiserror::Error;

/// Why the experiment could not run: its own settings, the flight (scenario, simulator, pipeline),
/// or the §4.7 method on the flown samples.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum FlightError {
    #[error("{what}: {detail}")]
    Invalid { what: String, detail: String },
    #[error("{what}: {got} given, at least {need} needed")]
    TooShort { what: String, got: usize, need: usize },
    #[error("flight simulation: {0}")]
    Flight(String),
    #[error(transparent)]
    Drift(#[from] AzimuthDriftError),
}

fn invalid(what: &str, detail: String) -> FlightError {
    FlightError::Invalid { what: what.to_string(), detail }
}

/// The built-in flight of `navc analyze azimuth-drift` without its legs ([`default_scenario`]
/// adds them): DISS only (no GNSS), 15 m/s crosswind, DISS scale factor 2·10⁻³, and an azimuth
/// drift εz = 3·10⁻⁷ rad/s (0.062 °/h: ψ grows 1.1 mrad per hour; the pipeline's prior 1σ of a
/// drift, so the filter's prior is consistent with it).
pub const DEFAULT_SCENARIO_YAML: &str = r#"
seed: 1011
description: "DISS only, 4 h of 14-min legs joined by 90-degree turns; azimuth drift 3e-7 rad/s"
start: { lat_deg: 55.75, lon_deg: 37.62, alt_m: 5000.0, heading_deg: 0.0, speed_mps: 200.0 }
segments:
  - { kind: straight, duration_s: 840.0 }
ins_errors:
  drift_constant_rps: [1.6667e-7, -1.0e-7, 3.0e-7]
  accel_bias_mps2: [1.0e-4, -5.0e-5]
  initial_angles_rad: [1.0e-4, -1.0e-4, 1.0e-3]
sensors:
  wind_enu_mps: [15.0, 0.0]
  gnss_velocity: { enabled: false }
  diss:
    rate_hz: 10.0
    scale_factor_error: 2.0e-3
"#;

/// [`DEFAULT_SCENARIO_YAML`] with its 4 h of legs: 14-min straight legs joined by 60 s turns of
/// 90° (28.1° bank at 200 m/s), two right, two left, repeated (16 legs).
pub fn default_scenario() -> Result<Scenario, FlightError> {
    let what = "(built-in azimuth_drift)";
    let flight = |e: ScenarioError| FlightError::Flight(e.to_string());
    let mut sc = Scenario::from_yaml(DEFAULT_SCENARIO_YAML, what).map_err(flight)?;
    for k in 0..15 {
        let direction = if k % 4 < 2 { Direction::Right } else { Direction::Left };
        sc.segments.push(Segment::Turn { duration_s: 60.0, bank_deg: Some(28.1), load_factor: None, direction });
        sc.segments.push(Segment::Straight { duration_s: 840.0 });
    }
    sc.validate(what).map_err(flight)?;
    Ok(sc)
}

/// The flight of issue 21 (not the seed's): southern hemisphere (33.9° S), heading 225°, 230 m/s,
/// a racetrack of 25-min legs joined by 120 s left turns of 180° (1.5 °/s, 31.5° bank), wind
/// (−10, 20) m/s, other INS error constants and DISS scale factor, εz = −2.2·10⁻⁷ rad/s.
pub const RACETRACK_SCENARIO_YAML: &str = r#"
seed: 2121
description: "DISS only, 33.9 S, racetrack of 25-min legs and 180-degree left turns; azimuth drift -2.2e-7 rad/s"
start: { lat_deg: -33.9, lon_deg: 151.2, alt_m: 7000.0, heading_deg: 225.0, speed_mps: 230.0 }
segments:
  - { kind: straight, duration_s: 1500.0 }
ins_errors:
  drift_constant_rps: [-1.2e-7, 0.8e-7, -2.2e-7]
  accel_bias_mps2: [-8.0e-5, 6.0e-5]
  initial_angles_rad: [-1.5e-4, 2.0e-4, -1.5e-3]
sensors:
  wind_enu_mps: [-10.0, 20.0]
  gnss_velocity: { enabled: false }
  diss:
    rate_hz: 10.0
    scale_factor_error: -1.5e-3
"#;

/// [`RACETRACK_SCENARIO_YAML`] with its legs: 9 legs of 25 min and 8 left turns of 180° in
/// 120 s (4.02 h).
pub fn racetrack_scenario() -> Result<Scenario, FlightError> {
    let what = "(built-in azimuth_drift_racetrack)";
    let flight = |e: ScenarioError| FlightError::Flight(e.to_string());
    let mut sc = Scenario::from_yaml(RACETRACK_SCENARIO_YAML, what).map_err(flight)?;
    // 180° in 120 s at 230 m/s: tan(bank) = Vω/g
    let bank = (230.0 * std::f64::consts::PI / 120.0 / 9.81f64).atan().to_degrees();
    for _ in 0..8 {
        sc.segments.push(Segment::Turn { duration_s: 120.0, bank_deg: Some(bank), load_factor: None, direction: Direction::Left });
        sc.segments.push(Segment::Straight { duration_s: 1500.0 });
    }
    sc.validate(what).map_err(flight)?;
    Ok(sc)
}

/// Which reference εz the refinement on the calibration flight fits to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ReferenceKind {
    /// The calibration flight's known εz (a calibration value).
    Calibration,
    /// The pipeline filter's εz estimate on the calibration flight, over its second half (the
    /// long-run estimate, as a series).
    Filter,
}

/// The flight the coefficients are identified on before the compared flight (the seed's
/// "identified in the corrected mode"): the same scenario with another seed and other values of
/// the quantities a bias-fitting set could memorise (εz and the DISS scale factor), so that only
/// a combination that really measures εz carries over.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CalibrationConfig {
    pub seed: u64,
    pub drift_z_rps: f64,
    pub diss_scale_factor: f64,
    pub reference: ReferenceKind,
    /// Ridge values of the candidate refinements ([`refine`]).
    pub ridges: Vec<f64>,
}

impl Default for CalibrationConfig {
    fn default() -> Self {
        CalibrationConfig {
            seed: 7,
            drift_z_rps: -2.0e-7,
            diss_scale_factor: -1.0e-3,
            reference: ReferenceKind::Calibration,
            ridges: vec![0.1, 10.0, 1000.0],
        }
    }
}

/// Settings of [`compare_on_flight`].
#[derive(Clone, Debug)]
pub struct FlightConfig {
    pub scenario: Scenario,
    pub seed: u64,
    pub hours: f64,
    /// Truth/INS rate of the simulation, Hz.
    pub rate_hz: f64,
    /// Candidate sample periods T, s (the det S lever of §4.6).
    pub periods_s: Vec<f64>,
    /// The compared filter's settings (its drift model μ is also the §4.7 model's).
    pub pipeline: PipelineConfig,
    /// Also run both methods with the drift modelled as a random constant (the truth's model):
    /// the pipeline with μ = 1e-9 /s (μ = 0 exactly is much slower in the pipeline), §4.7 with μ = 0.
    pub constant_drift_model: bool,
    pub nominal: [f64; STATES],
    /// Settling tolerance (0.2 = 20 %).
    pub tolerance: f64,
    /// The estimate must stay within the tolerance at least this long before the flight ends, s.
    pub min_hold_s: f64,
    pub calibration: Option<CalibrationConfig>,
}

impl FlightConfig {
    pub fn new(scenario: Scenario, hours: f64) -> Self {
        FlightConfig {
            seed: scenario.seed,
            scenario,
            hours,
            rate_hz: 10.0,
            periods_s: vec![60.0, 120.0, 300.0, 600.0],
            pipeline: PipelineConfig::default(),
            constant_drift_model: true,
            nominal: DEFAULT_NOMINAL,
            tolerance: 0.2,
            min_hold_s: 1800.0,
            calibration: Some(CalibrationConfig::default()),
        }
    }
}

/// One method's result.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ComparisonRow {
    pub method: String,
    /// Drift model: "markov" (the pipeline's μ) or "constant".
    pub drift_model: String,
    pub period_s: Option<f64>,
    /// Time until the estimate stays within the tolerance, s (None: not within it at the end).
    pub settle_s: Option<f64>,
    /// Last estimate and its error against the truth, %.
    pub final_estimate: f64,
    pub final_error_pct: f64,
    /// Estimates the method produced.
    pub estimates: usize,
    /// The degree of εz the candidate selection used (§4.7 rows).
    pub degree: Option<f64>,
    pub selected: bool,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Comparison {
    pub hours: f64,
    pub seed: u64,
    pub tolerance: f64,
    pub min_hold_s: f64,
    /// True εz at the end of the flight, rad/s.
    pub truth_ez: f64,
    pub rows: Vec<ComparisonRow>,
    /// Model candidates (one per T) and, with a calibration flight, the refined candidates.
    pub candidates: Vec<Candidate>,
}

pub(super) struct Flown {
    /// (t, εz true).
    pub truth: Vec<(f64, f64)>,
    /// Per drift-model variant: the pipeline's (t, ε̂z, its σ from P).
    pub pipeline: Vec<Vec<(f64, f64, f64)>>,
    /// Per variant, per period: samples.
    pub samples: Vec<Vec<Vec<DriftSample>>>,
}

/// Flies `scenario` once, feeding every pipeline and every sampler the same inputs.
pub(super) fn fly(
    scenario: &Scenario,
    seed: u64,
    duration_s: f64,
    rate_hz: f64,
    pipelines: &[PipelineConfig],
    samplers: &[Vec<SamplerConfig>],
) -> Result<Flown, FlightError> {
    let flight = |e: String| FlightError::Flight(e);
    let mut sim = Simulator::new(scenario, seed, duration_s, rate_hz).map_err(|e| flight(e.to_string()))?;
    let mut pipes = pipelines.iter().map(|c| Pipeline::new(c.clone()).map_err(|e| flight(e.to_string()))).collect::<Result<Vec<_>, _>>()?;
    let mut sams =
        samplers.iter().map(|v| v.iter().map(|c| DriftSampler::new(*c)).collect::<Result<Vec<_>, _>>()).collect::<Result<Vec<_>, _>>()?;
    let mut out = Flown {
        truth: Vec::new(),
        pipeline: vec![Vec::new(); pipes.len()],
        samples: samplers.iter().map(|v| vec![Vec::new(); v.len()]).collect(),
    };
    let mut err: Option<AzimuthDriftError> = None;
    let mut sink = |r: Record| -> Result<(), String> {
        if let Record::Truth { nav, errors } = &r {
            out.truth.push((nav.t_s, errors.drift_rps[2]));
        }
        let Some(input) = r.input() else { return Ok(()) };
        for (k, p) in pipes.iter_mut().enumerate() {
            for o in p.push(input).outputs {
                if let Output::Estimate(e) = o {
                    out.pipeline[k].push((e.t_s, e.values[EZ], e.std[EZ]));
                }
            }
        }
        for (v, set) in sams.iter_mut().enumerate() {
            for (k, s) in set.iter_mut().enumerate() {
                let res = match &input {
                    Input::Ins(ins) => s.push_ins(ins).map(|done| out.samples[v][k].extend(done)),
                    Input::Diss(d) => s.push_diss(d),
                    _ => Ok(()),
                };
                if let Err(e) = res {
                    let msg = e.to_string();
                    err.get_or_insert(e);
                    return Err(msg);
                }
            }
        }
        Ok(())
    };
    loop {
        match sim.step(&mut sink) {
            Ok(true) => {}
            Ok(false) => break,
            Err(e) => return Err(err.take().map(FlightError::from).unwrap_or_else(|| flight(e.to_string()))),
        }
    }
    Ok(out)
}

/// One sampler per candidate period, on the model with drift parameter `mu`.
fn samplers_for(cfg: &FlightConfig, mu: f64) -> Vec<SamplerConfig> {
    cfg.periods_s
        .iter()
        .map(|t| SamplerConfig {
            period_s: *t,
            model: PlatformParams { drift_markov_per_s: mu, ..Default::default() },
            discretisation: cfg.pipeline.discretisation,
            ..Default::default()
        })
        .collect()
}

pub(super) fn truth_at(truth: &[(f64, f64)], t: f64) -> f64 {
    let i = truth.partition_point(|p| p.0 < t).min(truth.len().saturating_sub(1));
    truth.get(i).map_or(f64::NAN, |p| p.1)
}

fn row_of(method: &str, drift_model: &str, period_s: Option<f64>, series: &[(f64, f64, f64)], tol: f64, hold: f64) -> ComparisonRow {
    let last = series.last().copied().unwrap_or((0.0, f64::NAN, f64::NAN));
    ComparisonRow {
        method: method.to_string(),
        drift_model: drift_model.to_string(),
        period_s,
        settle_s: settling_time(series, tol, hold),
        final_estimate: last.1,
        final_error_pct: 100.0 * (last.1 - last.2) / last.2.abs(),
        estimates: series.len(),
        degree: None,
        selected: false,
    }
}

fn run_filter(
    coefficients: Coefficients,
    blocks: &[Block],
    nominal: &[f64; STATES],
    extra_var: f64,
    truth: &[(f64, f64)],
) -> Result<Vec<(f64, f64, f64)>, FlightError> {
    let mut f = DriftFilter::new(coefficients, *nominal, ProcessNoiseMode::Adaptive { window: None }, extra_var)?;
    blocks
        .iter()
        .map(|b| {
            let e = f.update(b)?;
            Ok((e.t_available_s, e.estimate, truth_at(truth, e.t_state_s)))
        })
        .collect()
}

/// The issue-11 measurement (see the module docs): one simulated flight, the pipeline's εz
/// estimate and the §4.7 estimate for each candidate period, the time each takes to stay within
/// the tolerance of the truth; with a calibration flight, also the refined coefficients
/// identified there and applied here.
pub fn compare_on_flight(cfg: &FlightConfig) -> Result<Comparison, FlightError> {
    if !(cfg.hours.is_finite() && cfg.hours > 0.0 && cfg.hours <= 48.0) {
        return Err(invalid("hours", format!("must be in (0, 48], got {}", cfg.hours)));
    }
    if !(cfg.min_hold_s.is_finite() && cfg.min_hold_s >= 0.0) {
        return Err(invalid("min_hold_s", format!("must be finite and ≥ 0, got {}", cfg.min_hold_s)));
    }
    if !(cfg.tolerance.is_finite() && cfg.tolerance > 0.0) {
        return Err(invalid("tolerance", format!("must be finite and > 0, got {}", cfg.tolerance)));
    }
    if cfg.periods_s.is_empty() {
        return Err(FlightError::TooShort { what: "candidate periods".into(), got: 0, need: 1 });
    }
    let duration = cfg.hours * 3600.0;
    let mu = cfg.pipeline.drift_markov_per_s;
    let mut variants = vec![("markov", cfg.pipeline.clone(), mu)];
    if cfg.constant_drift_model {
        let mut p = cfg.pipeline.clone();
        p.drift_markov_per_s = 1e-9;
        variants.push(("constant", p, 0.0));
    }
    let samplers: Vec<Vec<SamplerConfig>> = variants.iter().map(|v| samplers_for(cfg, v.2)).collect();
    for s in samplers.iter().flatten() {
        s.validate()?;
    }
    let pipelines: Vec<_> = variants.iter().map(|v| v.1.clone()).collect();
    let flown = fly(&cfg.scenario, cfg.seed, duration, cfg.rate_hz, &pipelines, &samplers)?;
    let tol = cfg.tolerance;
    let mut rows = Vec::new();
    let mut candidates = Vec::new();
    let mut model_blocks: Vec<Vec<Block>> = Vec::new();
    for (v, (name, _, _)) in variants.iter().enumerate() {
        let series: Vec<(f64, f64, f64)> = flown.pipeline[v].iter().map(|&(t, e, _)| (t, e, truth_at(&flown.truth, t))).collect();
        rows.push(row_of("pipeline Kalman filter", name, None, &series, tol, cfg.min_hold_s));
        // the a-priori selection: highest degree of εz (bias counted) from the trajectory alone
        let mut best: Option<(usize, f64)> = None;
        for (k, &period) in cfg.periods_s.iter().enumerate() {
            let blocks = blocks_of(&flown.samples[v][k]);
            if blocks.is_empty() {
                continue;
            }
            let cand = score(&format!("model S⁺, T = {} s", period), period, Coefficients::Model, &blocks, None, &cfg.nominal)?;
            let series = run_filter(Coefficients::Model, &blocks, &cfg.nominal, 0.0, &flown.truth)?;
            let mut row = row_of("§4.7 reduced measurements (model S⁺)", name, Some(period), &series, tol, cfg.min_hold_s);
            row.degree = Some(cand.degree());
            if best.is_none_or(|b| cand.degree() > b.1) {
                best = Some((rows.len(), cand.degree()));
            }
            rows.push(row);
            if v == 0 {
                candidates.push(cand);
                model_blocks.push(blocks);
            }
        }
        if let Some((i, _)) = best {
            rows[i].selected = true;
        }
    }
    if let Some(cal) = &cfg.calibration {
        let (row, mut cands) = calibrated(cfg, cal, &model_blocks, &flown.truth)?;
        rows.extend(row);
        candidates.append(&mut cands);
    }
    Ok(Comparison {
        hours: cfg.hours,
        seed: cfg.seed,
        tolerance: tol,
        min_hold_s: cfg.min_hold_s,
        truth_ez: flown.truth.last().map_or(f64::NAN, |p| p.1),
        rows,
        candidates,
    })
}

/// Identifies fixed coefficient sets on the calibration flight, keeps the one with the highest
/// degree of εz measured on held-out blocks, and runs it on the compared flight's blocks.
fn calibrated(
    cfg: &FlightConfig,
    cal: &CalibrationConfig,
    eval_blocks: &[Vec<Block>],
    truth: &[(f64, f64)],
) -> Result<(Option<ComparisonRow>, Vec<Candidate>), FlightError> {
    let mut sc = cfg.scenario.clone();
    sc.ins_errors.drift_constant_rps[2] = cal.drift_z_rps;
    sc.sensors.diss.scale_factor_error = cal.diss_scale_factor;
    let samplers = vec![samplers_for(cfg, cfg.pipeline.drift_markov_per_s)];
    let pipelines = match cal.reference {
        ReferenceKind::Filter => vec![cfg.pipeline.clone()],
        ReferenceKind::Calibration => Vec::new(),
    };
    let duration = cfg.hours * 3600.0;
    let flown = fly(&sc, cal.seed, duration, cfg.rate_hz, &pipelines, &samplers)?;
    let (reference, from) = match cal.reference {
        ReferenceKind::Calibration => (Reference::Calibration(cal.drift_z_rps), 0.0),
        ReferenceKind::Filter => (Reference::Series(flown.pipeline[0].iter().map(|p| (p.0, p.1)).collect()), 0.5 * duration),
    };
    let mut cands: Vec<Candidate> = Vec::new();
    for (k, &period) in cfg.periods_s.iter().enumerate() {
        let blocks: Vec<Block> = blocks_of(&flown.samples[0][k]).into_iter().filter(|b| b.t_state_s >= from).collect();
        if blocks.len() < 4 {
            continue;
        }
        let refs = blocks.iter().map(|b| reference.at(b.t_state_s)).collect::<Result<Vec<_>, _>>()?;
        // two windows (interleaved blocks): fit on one, score on the other, both ways
        let split = |w: usize| -> (Vec<Block>, Vec<f64>) {
            blocks.iter().zip(&refs).enumerate().filter(|(i, _)| i % 2 == w).map(|(_, (b, r))| (b.clone(), *r)).unzip()
        };
        for w in 0..2 {
            let (fit_b, fit_r) = split(w);
            let (hold_b, hold_r) = split(1 - w);
            // initialised from S⁺ of the best-observed block of the fitting window
            let init = fit_b
                .iter()
                .filter_map(|b| model_coefficients(b, &cfg.nominal).ok())
                .max_by(|a, b| a.degree.lambda_with_bias.total_cmp(&b.degree.lambda_with_bias))
                .map(|m| m.a)
                .unwrap_or([0.0; 7]);
            for &ridge in &cal.ridges {
                let Ok(a) = refine(&fit_b, &fit_r, &init, ridge) else { continue };
                let label = format!("refined T = {period} s, window {w}, ridge {ridge}");
                cands.push(score(&label, period, Coefficients::Fixed(a), &hold_b, Some(&hold_r), &cfg.nominal)?);
            }
        }
    }
    let Some(best) = select(&cands).cloned() else { return Ok((None, cands)) };
    let Some(k) = cfg.periods_s.iter().position(|p| *p == best.period_s) else { return Ok((None, cands)) };
    let blocks = eval_blocks.get(k).map_or(&[][..], |b| b.as_slice());
    // the held-out error beyond the (4.3.7) noise is the set's model error: carried as noise
    let mean_r: f64 = blocks
        .iter()
        .filter_map(|b| match &best.coefficients {
            Coefficients::Fixed(a) => block_degree(a, b, &cfg.nominal).ok().map(|d| d.r_star),
            Coefficients::Model => None,
        })
        .sum::<f64>()
        / blocks.len().max(1) as f64;
    let extra = best.rms_error.map_or(0.0, |e| (e * e - mean_r).max(0.0));
    let series = run_filter(best.coefficients.clone(), blocks, &cfg.nominal, extra, truth)?;
    let mut row = row_of(
        &format!("§4.7 refined, calibration flight ({:?})", cal.reference).to_lowercase(),
        "markov",
        Some(best.period_s),
        &series,
        cfg.tolerance,
        cfg.min_hold_s,
    );
    row.degree = Some(best.degree());
    row.selected = true;
    Ok((Some(row), cands))
}
