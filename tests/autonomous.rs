//! Issue 10: the autonomous mode — correction from the precession angles, the mode machine,
//! the compact compensation — measured against the simulator's truth.

use nalgebra::SVector;
use nav_correction::model::platform::{ALPHA, BETA, DLAT, DLON, DVX, DVY, EX, EY, EZ, PSI};
use nav_correction::model::{transition, Discretisation, ErrorModel, FlightConditions, Platform11, PlatformParams};
use nav_correction::sim::ins_errors::truth_idx;
use nav_correction::sim::log::Record;
use nav_correction::sim::{Scenario, Simulator};

fn builtin(name: &str) -> Scenario {
    Scenario::builtin_or_file(name).unwrap()
}

/// The simulator's true INS errors (the full model (1.3.1)) follow the pipeline's `platform11`
/// to the precision the autonomous mode needs: angles propagated 600 s from the truth (drift
/// constant, μ = 0) agree with the truth to < 1 µrad. Velocity aiding never tested the
/// azimuth couplings this tightly.
#[test]
fn issue10_truth_follows_the_pipeline_model() {
    let sc = builtin("autonomous");
    let mut sim = Simulator::new(&sc, sc.seed, 600.0, 20.0).unwrap();
    let mut rows = Vec::new();
    let mut sink = |r: Record| {
        if let Record::Truth { nav, errors } = r {
            rows.push((nav, errors));
        }
        Ok(())
    };
    while sim.step(&mut sink).unwrap() {}
    let model = Platform11::new(PlatformParams { drift_markov_per_s: 0.0, ..Default::default() }).unwrap();
    let r = model.earth_radius_m();
    let to11 = |e: &nav_correction::sim::log::InsErrorLog| {
        let mut x = SVector::<f64, 11>::zeros();
        x[DVX] = e.x[truth_idx::DVX];
        x[DVY] = e.x[truth_idx::DVY];
        x[ALPHA] = e.x[truth_idx::ALPHA];
        x[BETA] = e.x[truth_idx::BETA];
        x[PSI] = e.x[truth_idx::PSI];
        x[DLAT] = e.x[truth_idx::DLAT];
        x[DLON] = e.x[truth_idx::DLON];
        x[EX] = e.drift_rps[0];
        x[EY] = e.drift_rps[1];
        x[EZ] = e.drift_rps[2];
        x
    };
    let mut x = to11(&rows[0].1);
    for w in rows.windows(2) {
        let (a, b) = (&w[0].0, &w[1].0);
        let mut c = FlightConditions::level(0.5 * (a.lat_rad + b.lat_rad), a.vel_enu_mps[0], a.vel_enu_mps[1], r);
        c.accel_east_mps2 = a.specific_force_enu_mps2[0];
        c.accel_north_mps2 = a.specific_force_enu_mps2[1];
        x = transition(&model.system_matrix(&c), b.t_s - a.t_s, Discretisation::Exact) * x;
        // the accelerometer bias is not a platform11 state: add it as the truth has it
        x[DVX] += w[1].1.accel_error_mps2[0] * (b.t_s - a.t_s);
        x[DVY] += w[1].1.accel_error_mps2[1] * (b.t_s - a.t_s);
    }
    let truth = to11(&rows.last().unwrap().1);
    let names = model.state_names();
    for i in [DVX, DVY, ALPHA, BETA, PSI] {
        eprintln!("{}: model {:+.6e}, truth {:+.6e}", names[i], x[i], truth[i]);
    }
    for i in [ALPHA, BETA, PSI] {
        assert!((x[i] - truth[i]).abs() < 1e-6, "{}: model {} vs truth {}", names[i], x[i], truth[i]);
    }
}

use nav_correction::aid::precession::Approximation;
use nav_correction::compensation::Apply;
use nav_correction::estimate::EstimatorKind;
use nav_correction::measure::precession::{FormationConfig, Reconstructor};
use nav_correction::pipeline::{Input, Mode, Output, Pipeline, PipelineConfig};
use nav_correction::sim::log::InsErrorLog;
use nav_correction::sim::vibration::{systematic_drift_3_2_6, PlatformVibration};
use nav_correction::sim::TruthSample;

struct Flight {
    inputs: Vec<Input>,
    truth: Vec<(TruthSample, InsErrorLog)>,
}

fn fly(sc: &Scenario, duration_s: f64, rate_hz: f64) -> Flight {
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

fn run(inputs: &[Input], cfg: PipelineConfig) -> (Vec<Output>, Pipeline) {
    let mut p = Pipeline::new(cfg).unwrap();
    let mut out = Vec::new();
    for i in inputs {
        out.extend(p.push(*i));
    }
    out.extend(p.flush());
    (out, p)
}

fn key(t: f64) -> i64 {
    (t * 1e6).round() as i64
}

/// Horizontal errors of the corrected output against the truth: (t, |δV| m/s, |δr| m).
fn errors(f: &Flight, out: &[Output]) -> Vec<(f64, f64, f64)> {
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
fn free_ins(f: &Flight) -> Vec<(f64, f64, f64)> {
    let r = nav_correction::model::EARTH_RADIUS_M;
    f.truth
        .iter()
        .map(|(n, e)| {
            let x = &e.x;
            (n.t_s, x[truth_idx::DVX].hypot(x[truth_idx::DVY]), (x[truth_idx::DLAT] * r).hypot(x[truth_idx::DLON] * r * n.lat_rad.cos()))
        })
        .collect()
}

fn rms(v: &[(f64, f64, f64)], from: f64, to: f64) -> f64 {
    let s: Vec<f64> = v.iter().filter(|e| e.0 >= from && e.0 < to).map(|e| e.1 * e.1).collect();
    (s.iter().sum::<f64>() / s.len() as f64).sqrt()
}

fn at(v: &[(f64, f64, f64)], t: f64) -> (f64, f64, f64) {
    *v.iter().min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs())).unwrap()
}

fn truth_at(f: &Flight, t: f64) -> &(TruthSample, InsErrorLog) {
    f.truth.iter().min_by(|a, b| (a.0.t_s - t).abs().total_cmp(&(b.0.t_s - t).abs())).unwrap()
}

/// Online reconstruction from the simulated pick-offs (noise and quantisation on) against the
/// true platform angle changes: the second approximation vs the first.
fn reconstruction_errors(name: &str, duration_s: f64, rate_hz: f64) -> ([f64; 3], [f64; 3]) {
    let sc = builtin(name);
    let f = fly(&sc, duration_s, rate_hz);
    let mut cfg = FormationConfig::default();
    cfg.gyro = sc.gyro;
    let mut rec = Reconstructor::new(cfg);
    let truth: std::collections::HashMap<i64, &InsErrorLog> = f.truth.iter().map(|t| (key(t.0.t_s), &t.1)).collect();
    let theta0 = {
        let x = &f.truth[0].1.x;
        // the gyros start at rest at t = 0, when the angles were the initial ones (less one tick)
        [x[truth_idx::ALPHA], x[truth_idx::BETA], x[truth_idx::PSI]]
    };
    // the vibrating platform's own angles, stepped as the simulator steps them
    let mut vib = sc.vibration.map(|v| PlatformVibration::from_steady_state(v).unwrap());
    let (mut s1, mut s2, mut n) = ([0.0; 3], [0.0; 3], 0.0);
    let mut drift_angle = [0.0f64; 2];
    let delay = std::f64::consts::SQRT_2 / (2.0 * std::f64::consts::PI * cfg.bandwidth_hz);
    for i in &f.inputs {
        if let Input::Precession(p) = i {
            let mut va = [0.0; 3];
            if let Some(v) = &mut vib {
                // the formed angles are those of t − delay; the vibration's own drift is in the
                // INS errors already (the simulator's `extra`), so only its oscillation is added
                while (v.steps() as f64) * v.step_s() < p.t_s - delay {
                    let d = v.drift();
                    drift_angle[0] += d.delta_rps * v.step_s();
                    drift_angle[1] -= d.lambda_rps * v.step_s();
                    v.step();
                }
                va = [v.state().alpha_rad - drift_angle[0], v.state().beta_rad - drift_angle[1], 0.0];
            }
            let Ok(formed) = rec.push(p.t_s, p.angles_rad) else { continue };
            if formed.age_s < 5.0 {
                continue;
            }
            let x = &truth[&key(p.t_s)].x;
            let th = [x[truth_idx::ALPHA] + va[0], x[truth_idx::BETA] + va[1], x[truth_idx::PSI]];
            for k in 0..3 {
                let d = th[k] - theta0[k];
                s1[k] += (formed.first_rad[k] - d).powi(2);
                s2[k] += (formed.second_rad[k] - d).powi(2);
            }
            n += 1.0;
        }
    }
    (s1.map(|s| (s / n).sqrt()), s2.map(|s| (s / n).sqrt()))
}

/// Must-show 1: online reconstruction from noisy, quantised pick-offs, first vs second
/// approximation against the true angle change, on `autonomous` and `vibration`.
#[test]
fn issue10_online_reconstruction_first_vs_second() {
    for (name, d, rate) in [("autonomous", 600.0, 20.0), ("vibration", 120.0, 100.0)] {
        let (e1, e2) = reconstruction_errors(name, d, rate);
        eprintln!("{name} ({d} s at {rate} Hz): RMS error vs true angle change, first {e1:?} rad, second {e2:?} rad (α, β, ψ)");
        for k in 0..3 {
            // at the pick-off noise floor (1e-6 rad noise, 1e-7 quantum, seen through h/H = 0.1)
            assert!(e2[k] < 2e-7 || (name == "vibration" && e2[k] < 1e-6), "{name}: second-approximation error {e2:?}");
        }
        if name == "vibration" {
            // the first approximation misses the platform drift its nonlinear moments balance
            // (ε*·t); the second's integral recovers it
            for k in 0..2 {
                assert!(e2[k] < e1[k] / 5.0, "{name}: second {e2:?} vs first {e1:?}");
            }
        }
    }
}

/// The configuration the vibration flights are replayed with: INS only (so the corrected output
/// is the INS less the compensation), the formation's gyro constants those of the scenario.
fn ins_only_with(sc: &Scenario, compensation: bool, apply: Apply) -> PipelineConfig {
    let mut cfg = PipelineConfig::default();
    cfg.gnss_velocity.enabled = false;
    cfg.diss.enabled = false;
    cfg.autonomous.enabled = false;
    cfg.autonomous.formation.gyro = sc.gyro;
    cfg.compensation.enabled = compensation;
    cfg.compensation.apply = apply;
    cfg
}

/// Must-show 3: on `vibration`, the compact compensation removes ≥ 90 % of the systematic drift
/// (3.2.6) and of the path error it causes (both apply modes).
#[test]
fn issue10_compact_compensation_removes_the_systematic_drift() {
    let sc = builtin("vibration");
    let mut calm = sc.clone();
    calm.vibration = None;
    let (d, rate) = (600.0, 100.0);
    let (f, f0) = (fly(&sc, d, rate), fly(&calm, d, rate));
    // the systematic drift the simulator put into the INS: the mean of the difference
    let n = f.truth.len() as f64;
    let eps: [f64; 2] =
        std::array::from_fn(|k| f.truth.iter().zip(&f0.truth).map(|(a, b)| a.1.drift_rps[k] - b.1.drift_rps[k]).sum::<f64>() / n);
    let closed = systematic_drift_3_2_6(sc.vibration.as_ref().unwrap());
    let caused = {
        let (a, b) = (free_ins(&f), free_ins(&f0));
        let (ta, tb) = (truth_at(&f, d), truth_at(&f0, d));
        let r = nav_correction::model::EARTH_RADIUS_M;
        let dn = (ta.1.x[truth_idx::DLAT] - tb.1.x[truth_idx::DLAT]) * r;
        let de = (ta.1.x[truth_idx::DLON] - tb.1.x[truth_idx::DLON]) * r * ta.0.lat_rad.cos();
        eprintln!("free INS position error at {d} s: {:.1} m with vibration, {:.1} m without", at(&a, d).2, at(&b, d).2);
        (dn, de)
    };
    eprintln!(
        "systematic drift in the INS: [{:.4e}, {:.4e}] rad/s ((3.2.6): {closed:.4e}); path error it caused at {d} s: {:.2} m (N {:.2}, E {:.2})",
        eps[0],
        eps[1],
        caused.0.hypot(caused.1),
        caused.0,
        caused.1
    );
    for apply in [Apply::Output, Apply::FilterInput] {
        let (out, p) = run(&f.inputs, ins_only_with(&sc, true, apply));
        let est = p.compensation().drift_rps();
        let removed_drift: [f64; 2] = std::array::from_fn(|k| 1.0 - (est[k] - eps[k]).abs() / eps[k].abs());
        // the residual path error: corrected (vibration) against the calm INS's own error
        let (out0, _) = run(&f0.inputs, ins_only_with(&calm, false, apply));
        let last = |o: &[Output]| o.iter().rev().find_map(|x| if let Output::Corrected(c) = x { Some(c.clone()) } else { None }).unwrap();
        let (c, c0) = (last(&out), last(&out0));
        let r = nav_correction::model::EARTH_RADIUS_M;
        let res = ((c.lat_rad - c0.lat_rad) * r, nav_correction::measure::wrap_pi(c.lon_rad - c0.lon_rad) * r * c.lat_rad.cos());
        let removed_path = 1.0 - res.0.hypot(res.1) / caused.0.hypot(caused.1);
        eprintln!(
            "{apply:?}: drift estimate [{:.4e}, {:.4e}] rad/s: removed {:.1} % / {:.1} %; path error left {:.2} m: removed {:.1} %",
            est[0],
            est[1],
            100.0 * removed_drift[0],
            100.0 * removed_drift[1],
            res.0.hypot(res.1),
            100.0 * removed_path
        );
        assert!(removed_drift.iter().all(|r| *r >= 0.9), "{apply:?}: drift removed {removed_drift:?}");
        assert!(removed_path >= 0.9, "{apply:?}: path error removed {removed_path}");
    }
}
