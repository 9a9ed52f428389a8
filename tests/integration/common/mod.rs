//! What the flight-level integration tests share: a simulated flight, the pipeline run over it,
//! and the corrected output's errors against the simulator's truth.
#![allow(dead_code)]

use nav_correction::fusion::{Input, InputKind, Outcome, Output, Pipeline, PipelineConfig, Step, Verdict};
use nav_correction::measure::InsSample;
use nav_correction::sim::ins_errors::truth_idx;
use nav_correction::sim::log::{InsErrorLog, Record};
use nav_correction::sim::{Scenario, Simulator, TruthSample};

pub struct Flight {
    pub inputs: Vec<Input>,
    pub truth: Vec<(TruthSample, InsErrorLog)>,
}

pub fn fly(sc: &Scenario, duration_s: f64, rate_hz: f64) -> Flight {
    let mut sim = Simulator::new(sc, sc.seed, duration_s, rate_hz).unwrap();
    let (mut inputs, mut truth) = (Vec::new(), Vec::new());
    let mut sink = |r: Record| {
        if let Record::Truth { nav, errors } = &r {
            truth.push((*nav, *errors));
        }
        inputs.extend(r.input());
        Ok(())
    };
    while sim.step(&mut sink).unwrap() {}
    Flight { inputs, truth }
}

pub fn run(inputs: &[Input], cfg: PipelineConfig) -> (Vec<Output>, Pipeline) {
    let (out, _, p) = run_judged(inputs, cfg);
    (out, p)
}

/// [`run`] with every verdict.
pub fn run_judged(inputs: &[Input], cfg: PipelineConfig) -> (Vec<Output>, Vec<Verdict>, Pipeline) {
    let mut p = Pipeline::new(cfg).unwrap();
    let (mut out, mut verdicts) = (Vec::new(), Vec::new());
    let mut take = |s: Step| {
        out.extend(s.outputs);
        verdicts.extend(s.verdicts);
    };
    for i in inputs {
        take(p.push(*i));
    }
    take(p.flush());
    (out, verdicts, p)
}

/// Verdicts on `kind` that refused it as unusable (invalid or off the time base).
pub fn rejected(verdicts: &[Verdict], kind: InputKind) -> usize {
    verdicts.iter().filter(|v| v.input == kind && matches!(v.outcome, Outcome::Invalid(_) | Outcome::TimeOutlier)).count()
}

pub fn key(t: f64) -> i64 {
    (t * 1e6).round() as i64
}

/// Horizontal errors of the corrected output against the truth: (t, |δV| m/s, |δr| m).
pub fn errors(f: &Flight, out: &[Output]) -> Vec<(f64, f64, f64)> {
    let truth: std::collections::HashMap<i64, &TruthSample> = f.truth.iter().map(|t| (key(t.0.t_s), &t.0)).collect();
    let r = nav_correction::model::EARTH_RADIUS_M;
    out.iter()
        .filter_map(|o| match o {
            Output::Corrected(c) => truth.get(&key(c.t_s)).map(|t| {
                let dv = (c.vel_enu_mps[0] - t.vel_enu_mps[0]).hypot(c.vel_enu_mps[1] - t.vel_enu_mps[1]);
                let dn = (c.lat_rad - t.lat_rad) * r;
                let de = nav_correction::measure::wrap_pi(c.lon_rad - t.lon_rad) * r * t.lat_rad.cos();
                (c.t_s, dv, dn.hypot(de))
            }),
            _ => None,
        })
        .collect()
}

/// The free INS's horizontal errors from the truth log: (t, |δV|, |δr|).
pub fn free_ins(f: &Flight) -> Vec<(f64, f64, f64)> {
    let r = nav_correction::model::EARTH_RADIUS_M;
    f.truth
        .iter()
        .map(|(n, e)| {
            let x = &e.x;
            (n.t_s, x[truth_idx::DVX].hypot(x[truth_idx::DVY]), (x[truth_idx::DLAT] * r).hypot(x[truth_idx::DLON] * r * n.lat_rad.cos()))
        })
        .collect()
}

pub fn rms(v: &[(f64, f64, f64)], from: f64, to: f64) -> f64 {
    let s: Vec<f64> = v.iter().filter(|e| e.0 >= from && e.0 < to).map(|e| e.1 * e.1).collect();
    (s.iter().sum::<f64>() / s.len() as f64).sqrt()
}

pub fn at(v: &[(f64, f64, f64)], t: f64) -> (f64, f64, f64) {
    *v.iter().min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs())).unwrap()
}

/// A level INS sample at 55.6° N of an aircraft flying `speed_mps` on heading `yaw_rad` (ENU,
/// from east) and turning at `yaw_rate_rps` (its centripetal specific force), with no INS error.
pub fn level_turning_ins(t_s: f64, yaw_rad: f64, speed_mps: f64, yaw_rate_rps: f64) -> InsSample {
    let (v, r) = (speed_mps, yaw_rate_rps);
    InsSample {
        t_s,
        lat_rad: 0.97,
        lon_rad: 0.66,
        alt_m: 5000.0,
        vel_enu_mps: [v * yaw_rad.cos(), v * yaw_rad.sin(), 0.0],
        specific_force_enu_mps2: [-v * r * yaw_rad.sin(), v * r * yaw_rad.cos(), 9.81],
        roll_rad: 0.0,
        pitch_rad: 0.0,
        yaw_rad,
        platform_rate_rps: [0.0; 3],
    }
}
