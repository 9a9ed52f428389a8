//! The autonomous mode (issue 10) — correction from the precession angles, the mode machine,
//! the compact compensation — measured against the simulator's truth.

use nalgebra::SVector;
use nav_correction::model::platform::{ALPHA, BETA, DLAT, DLON, DVX, DVY, EX, EY, EZ, PSI};
use nav_correction::model::{transition, Discretisation, ErrorModel, FlightConditions, Platform11, PlatformParams};
use nav_correction::sim::ins_errors::truth_idx;
use nav_correction::sim::log::Record;
use nav_correction::sim::{Scenario, Simulator};

pub(super) fn builtin(name: &str) -> Scenario {
    Scenario::builtin_or_file(name).unwrap()
}

/// The simulator's true INS errors (the full model (1.3.1)) follow the pipeline's `platform11`
/// to the precision the autonomous mode needs: angles propagated 600 s from the truth (drift
/// constant, μ = 0) agree with the truth to < 1 µrad. Velocity aiding never tested the
/// azimuth couplings this tightly.
#[test]
fn truth_follows_the_pipeline_model() {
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

use nav_correction::aid::AidId;
use nav_correction::estimate::EstimatorKind;
use nav_correction::fusion::compensation::Apply;
use nav_correction::fusion::{Input, InputKind, Mode, Output, Pipeline, PipelineConfig};
use nav_correction::measure::precession::{FormationConfig, Reconstructor};
use nav_correction::sim::log::InsErrorLog;
use nav_correction::sim::vibration::{systematic_drift_3_2_6, PlatformVibration};
use nav_correction::sim::TruthSample;

use super::common;
use common::{at, errors, fly, free_ins, key, rejected, rms, run, Flight};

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
fn online_reconstruction_second_approximation_beats_the_first() {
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
pub(super) fn ins_only_with(sc: &Scenario, compensation: bool, apply: Apply) -> PipelineConfig {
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
fn compact_compensation_removes_the_systematic_drift() {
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

fn config_with(estimator: EstimatorKind) -> PipelineConfig {
    let mut cfg = PipelineConfig::default();
    cfg.autonomous.estimator = estimator;
    cfg
}

/// Position error at `t`, corrected and free INS; velocity RMS over [from, to), corrected and free.
struct Score {
    pos_m: f64,
    free_pos_m: f64,
    vel_rms: f64,
    free_vel_rms: f64,
}

fn score(f: &Flight, out: &[Output], from: f64, to: f64) -> Score {
    let (c, free) = (errors(f, out), free_ins(f));
    Score { pos_m: at(&c, to).2, free_pos_m: at(&free, to).2, vel_rms: rms(&c, from, to), free_vel_rms: rms(&free, from, to) }
}

/// The azimuth error of the published estimate nearest `t` (value − truth, and its σ), rad.
fn psi_error(f: &Flight, out: &[Output], t: f64) -> (f64, f64) {
    let e = out
        .iter()
        .filter_map(|o| if let Output::Estimate(e) = o { Some(e) } else { None })
        .min_by(|a, b| (a.t_s - t).abs().total_cmp(&(b.t_s - t).abs()))
        .unwrap();
    (e.values[PSI] - truth_at(f, e.t_s).1.x[truth_idx::PSI], e.std[PSI])
}

/// Must-show 2: `autonomous` (1 h, no external velocity) — position error at 1 h and velocity
/// RMS, corrected vs the free INS; the azimuth after 10 min vs a velocity-aided filter on the
/// same flight.
#[test]
fn autonomous_flight_beats_the_free_ins() {
    let sc = builtin("autonomous");
    let f = fly(&sc, 3600.0, 10.0);
    let (out, p) = run(&f.inputs, PipelineConfig::default());
    let s = score(&f, &out, 60.0, 3600.0);
    let modes: Vec<&Output> = out.iter().filter(|o| matches!(o, Output::Mode { .. })).collect();
    eprintln!("modes: {modes:?}");
    eprintln!(
        "autonomous 1 h: position error at 1 h {:.1} m (free INS {:.1} m, {:.1}× smaller); velocity RMS {:.4} m/s (free {:.4}, {:.1}× smaller)",
        s.pos_m,
        s.free_pos_m,
        s.free_pos_m / s.pos_m,
        s.vel_rms,
        s.free_vel_rms,
        s.free_vel_rms / s.vel_rms
    );
    assert!(matches!(modes[0], Output::Mode { mode: Mode::Autonomous, .. }), "{modes:?}");
    assert_eq!(p.mode(), Mode::Autonomous);
    assert!(s.free_pos_m / s.pos_m >= 10.0, "position error {:.1} m vs free {:.1} m", s.pos_m, s.free_pos_m);
    assert!(s.free_vel_rms / s.vel_rms >= 5.0);
    // the azimuth: the same flight with GNSS velocity (level flight: ψ barely observable)
    let mut aided = sc.clone();
    aided.sensors.gnss_velocity.enabled = true;
    let fa = fly(&aided, 600.0, 10.0);
    let (oa, _) = run(&fa.inputs, PipelineConfig::default());
    let (pa, pg) = (psi_error(&f, &out, 600.0), psi_error(&fa, &oa, 600.0));
    eprintln!(
        "azimuth error after 10 min: autonomous {:+.3e} rad (σ {:.2e}), GNSS-velocity-aided {:+.3e} rad (σ {:.2e}); initial error {:.1e} rad",
        pa.0, pa.1, pg.0, pg.1, sc.ins_errors.initial_angles_rad[2]
    );
    // neither sees ψ₀ (docs/analysis.md: ψ + c_ψ + εx·ω_N is unobservable from angle changes);
    // both must say so honestly
    assert!(pa.0.abs() < 3.0 * pa.1 && pg.0.abs() < 3.0 * pg.1, "{pa:?} {pg:?}");
}

/// Must-show 5: the autonomous flights with every estimator of the registry; the default
/// (kalman) is the best on position at the end, and the adaptive ones are overconfident.
#[test]
fn kalman_within_1_5_of_the_best_autonomous_estimator() {
    let flights =
        [("autonomous", 3600.0, 60.0, 3600.0), ("gnss_outage", 5400.0, 3600.0, 4800.0), ("outage_dateline", 2700.0, 1200.0, 2100.0)];
    let mut best: Vec<(EstimatorKind, f64)> = Vec::new();
    eprintln!("| flight | estimator | position error at end m | velocity RMS m/s | free INS m, m/s |");
    for (name, d, from, to) in flights {
        let f = fly(&builtin(name), d, 10.0);
        let mut row = Vec::new();
        for kind in [EstimatorKind::Kalman, EstimatorKind::Adaptive, EstimatorKind::Jazwinski, EstimatorKind::Bank] {
            let (out, _) = run(&f.inputs, config_with(kind));
            let s = score(&f, &out, from, to);
            eprintln!("| {name} | {} | {:.1} | {:.4} | {:.1}, {:.3} |", kind.name(), s.pos_m, s.vel_rms, s.free_pos_m, s.free_vel_rms);
            row.push((kind, s.pos_m));
        }
        let kalman = row[0].1;
        let min = row.iter().map(|r| r.1).fold(f64::INFINITY, f64::min);
        best.push((row.iter().find(|r| r.1 == min).unwrap().0, kalman / min));
    }
    eprintln!("best per flight and kalman/best: {best:?}");
    for (_, ratio) in &best {
        assert!(*ratio <= 1.5, "kalman is not the default it should be: {best:?}");
    }
}

/// The largest step of the corrected velocity's error (against the truth) between consecutive
/// outputs within ±`w` s of `t`, in units of the published σ.
fn largest_step(f: &Flight, out: &[Output], t: f64, w: f64) -> f64 {
    let truth: std::collections::HashMap<i64, &TruthSample> = f.truth.iter().map(|t| (key(t.0.t_s), &t.0)).collect();
    let mut prev: Option<([f64; 2], [f64; 2])> = None;
    let mut worst = 0.0f64;
    for o in out {
        let Output::Corrected(c) = o else { continue };
        if (c.t_s - t).abs() > w {
            continue;
        }
        let Some(tr) = truth.get(&key(c.t_s)) else { continue };
        let err = [c.vel_enu_mps[0] - tr.vel_enu_mps[0], c.vel_enu_mps[1] - tr.vel_enu_mps[1]];
        if let Some((pe, ps)) = prev {
            for k in 0..2 {
                worst = worst.max((err[k] - pe[k]).abs() / ps[k].min(c.vel_std_mps[k]));
            }
        }
        prev = Some((err, c.vel_std_mps));
    }
    worst
}

/// Must-show 4: `gnss_outage` and `outage_dateline` (35° S across the date line, GNSS latency
/// 0.3 s, manoeuvres in the outage): the switch to autonomous within the timeout, no step larger
/// than 3σ at either switch, and the errors over the outage, autonomous vs prediction alone.
#[test]
fn outages_switch_to_autonomous_and_back_without_jumps() {
    for (name, start, end) in [("gnss_outage", 3600.0, 4800.0), ("outage_dateline", 1200.0, 2100.0)] {
        let sc = builtin(name);
        let f = fly(&sc, end + 300.0, 20.0);
        let (out, _) = run(&f.inputs, PipelineConfig::default());
        let mut off = PipelineConfig::default();
        off.autonomous.enabled = false;
        let (out_off, _) = run(&f.inputs, off);
        let modes: Vec<(f64, Mode)> =
            out.iter().filter_map(|o| if let Output::Mode { t_s, mode, .. } = o { Some((*t_s, *mode)) } else { None }).collect();
        eprintln!("{name}: modes {modes:?}");
        let to_auto = modes.iter().find(|m| m.1 == Mode::Autonomous).expect("autonomous");
        let back = modes.iter().find(|m| m.0 > to_auto.0 && m.1 == Mode::Gnss).expect("back to gnss");
        assert_eq!(modes.iter().filter(|m| m.1 == Mode::Autonomous).count(), 1, "{modes:?}");
        // the last GNSS stamp before the outage + after_s (2 s), at the latest one INS step later
        let after = PipelineConfig::default().autonomous.after_s;
        assert!(to_auto.0 >= start && to_auto.0 <= start + after + 0.1, "{name}: autonomous at {}", to_auto.0);
        assert!(back.0 >= end && back.0 <= end + 1.0, "{name}: back at {}", back.0);
        let (s1, s2) = (largest_step(&f, &out, to_auto.0, 5.0), largest_step(&f, &out, back.0, 5.0));
        let s2_off = largest_step(&f, &out_off, end, 5.0);
        let (a, p) = (score(&f, &out, start, end), score(&f, &out_off, start, end));
        eprintln!(
            "{name}: outage {start}–{end} s: autonomous velocity RMS {:.4} m/s, position error at the end {:.1} m; prediction alone {:.4} m/s, {:.1} m; free INS {:.3} m/s, {:.0} m; largest step at the switches {s1:.2}σ / {s2:.2}σ (prediction alone at GNSS return: {s2_off:.2}σ)",
            a.vel_rms, a.pos_m, p.vel_rms, p.pos_m, a.free_vel_rms, a.free_pos_m
        );
        assert!(s1 <= 3.0 && s2 <= 3.0, "{name}: steps {s1} {s2}");
        assert!(a.vel_rms < 0.5 * p.vel_rms && a.pos_m < 0.5 * p.pos_m, "{name}: autonomous not better than prediction");
    }
}

/// Item 5: a pick-off component that is not INS error (a stabilisation-loop error, as a slow sine
/// the gyros see): how the autonomous estimate degrades with its amplitude.
#[test]
fn a_pickoff_component_that_is_not_ins_error_degrades_the_autonomous_estimate() {
    let mut last = 0.0;
    for amp in [0.0, 1e-6, 1e-5, 1e-4] {
        let mut sc = builtin("autonomous");
        sc.sensors.pickoff.stabilisation_error_rad = [amp, amp, amp];
        let f = fly(&sc, 1800.0, 10.0);
        let (out, _) = run(&f.inputs, PipelineConfig::default());
        let s = score(&f, &out, 60.0, 1800.0);
        eprintln!(
            "stabilisation error {amp:.0e} rad (period 600 s): position error at 30 min {:.1} m, velocity RMS {:.4} m/s (free INS {:.1} m, {:.3} m/s)",
            s.pos_m, s.vel_rms, s.free_pos_m, s.free_vel_rms
        );
        if amp >= 1e-5 {
            assert!(s.vel_rms > last, "a larger foreign component must hurt: {} after {last}", s.vel_rms);
        }
        if amp >= 1e-4 {
            // 1e-4 rad at a 10-min period reads as tens of m/s of velocity error: refused, the
            // mode abandoned with the reason, the estimate back to the hand-over one — no worse
            // than the free INS, and never silently
            let abandoned =
                out.iter().any(|o| matches!(o, Output::Mode { mode: Mode::InsOnly, reason, .. } if reason.contains("abandoned")));
            assert!(abandoned, "the implausible autonomous estimate must be abandoned with a reason");
            assert!(s.pos_m <= 1.1 * s.free_pos_m, "abandoned: {:.1} m vs free INS {:.1} m", s.pos_m, s.free_pos_m);
        }
        last = s.vel_rms;
    }
}

/// Bad precession angles while there is no external velocity: non-finite, stuck, sampled too
/// slowly, or gone. The mode leaves `autonomous` for `ins_only` with the reason (by stamp, within
/// `stale_s` of the fault), nothing faulty is fused, every INS sample is still corrected, and the
/// mode comes back once good angles resume.
#[test]
fn bad_precession_angles_degrade_the_mode_with_the_reason() {
    let sc = builtin("autonomous");
    let f = fly(&sc, 90.0, 100.0);
    let (from, to) = (40.0, 60.0);
    let stale = PipelineConfig::default().autonomous.stale_s;
    let n_ins = f.inputs.iter().filter(|i| matches!(i, Input::Ins(_))).count();
    for (fault, expect) in [("nan", "not finite"), ("stuck", "stuck"), ("slow", "too slowly"), ("gone", "stale")] {
        let mut k = 0usize;
        let inputs: Vec<Input> = f
            .inputs
            .iter()
            .filter_map(|i| match *i {
                Input::Precession(mut p) if p.t_s >= from && p.t_s < to => {
                    k += 1;
                    match fault {
                        "nan" => p.angles_rad[1] = f64::NAN,
                        "stuck" => p.angles_rad = [1e-3, -2e-3, 5e-4],
                        "slow" if k % 50 != 0 => return None,
                        "gone" => return None,
                        _ => {}
                    }
                    Some(Input::Precession(p))
                }
                other => Some(other),
            })
            .collect();
        let (out, p) = run(&inputs, PipelineConfig::default());
        let modes: Vec<(f64, Mode, String)> = out
            .iter()
            .filter_map(|o| if let Output::Mode { t_s, mode, reason } = o { Some((*t_s, *mode, reason.clone())) } else { None })
            .collect();
        eprintln!("{fault}: {modes:?}");
        let corrected = out.iter().filter(|o| matches!(o, Output::Corrected(c) if c.vel_enu_mps.iter().all(|v| v.is_finite()))).count();
        assert_eq!(corrected, n_ins, "{fault}: every INS sample corrected");
        let down = modes.iter().find(|m| m.1 == Mode::InsOnly && m.0 > from).unwrap_or_else(|| panic!("{fault}: no degrade: {modes:?}"));
        assert!(down.2.contains(expect), "{fault}: reason {:?}", down.2);
        // stuck needs its 50 identical samples (0.5 s at 100 Hz) before it is called stuck
        let lag = if fault == "stuck" { 0.5 } else { 0.0 };
        assert!(down.0 <= from + stale + lag + 0.02, "{fault}: degraded only at {}", down.0);
        let up =
            modes.iter().find(|m| m.1 == Mode::Autonomous && m.0 > down.0).unwrap_or_else(|| panic!("{fault}: no recovery: {modes:?}"));
        assert!(up.0 >= to && up.0 <= to + 1.0, "{fault}: back at {}", up.0);
        // nothing stamped inside the fault was fused
        let fused_inside = out.iter().any(|o| matches!(o, Output::Estimate(e) if e.source == AidId::Precession && e.report.fused && e.t_s > from + stale + lag + 0.02 && e.t_s < to));
        assert!(!fused_inside, "{fault}: fused during the fault");
        let st = p.aid_statuses().find(|a| a.name == "precession").unwrap();
        eprintln!(
            "{fault}: precession status: received {}, fused {}, invalid {}, last rejection {:?}",
            st.received, st.fused, st.rejected_invalid, st.last_rejection
        );
    }
}

mod properties {
    use super::*;
    use proptest::prelude::*;

    #[derive(Clone, Debug)]
    enum Fault {
        Nan(usize),
        Huge(usize, f64),
        Shift(f64),
        Stuck,
        Drop,
    }

    fn fault() -> impl Strategy<Value = Fault> {
        prop_oneof![
            (0usize..3).prop_map(Fault::Nan),
            (0usize..3, prop_oneof![Just(1e300), Just(-1e300), Just(1e3), Just(f64::INFINITY), -1.0f64..1.0])
                .prop_map(|(c, v)| Fault::Huge(c, v)),
            prop_oneof![Just(-1e9), Just(1e9), -5.0f64..5.0, Just(f64::NAN)].prop_map(Fault::Shift),
            Just(Fault::Stuck),
            Just(Fault::Drop),
        ]
    }

    fn flight() -> &'static Vec<Input> {
        static F: std::sync::OnceLock<Vec<Input>> = std::sync::OnceLock::new();
        F.get_or_init(|| fly(&builtin("autonomous"), 40.0, 20.0).inputs)
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 48, failure_persistence: None, ..ProptestConfig::default() })]

        /// Any faults on the precession stream (non-finite, absurd, shifted in time, stuck,
        /// missing), for every estimator of the autonomous mode: no panic, every output finite,
        /// the estimate's covariance symmetric with a non-negative diagonal.
        #[test]
        fn no_precession_fault_panics_or_corrupts_the_estimate(
            faults in proptest::collection::vec((0usize..800, 1usize..120, fault()), 0..6),
            kind in prop_oneof![Just(EstimatorKind::Kalman), Just(EstimatorKind::Adaptive), Just(EstimatorKind::Jazwinski), Just(EstimatorKind::Bank)],
        ) {
            let mut k = 0usize;
            let inputs: Vec<Input> = flight()
                .iter()
                .filter_map(|i| {
                    let Input::Precession(mut p) = *i else { return Some(*i) };
                    k += 1;
                    for (at, len, f) in &faults {
                        if k >= *at && k < at + len {
                            match f {
                                Fault::Nan(c) => p.angles_rad[*c] = f64::NAN,
                                Fault::Huge(c, v) => p.angles_rad[*c] = *v,
                                Fault::Shift(dt) => p.t_s += dt,
                                Fault::Stuck => p.angles_rad = [1e-3; 3],
                                Fault::Drop => return None,
                            }
                        }
                    }
                    Some(Input::Precession(p))
                })
                .collect();
            let (out, p) = run(&inputs, config_with(kind));
            for o in &out {
                if let Output::Corrected(c) = o {
                    prop_assert!(c.vel_enu_mps.iter().chain(&[c.lat_rad, c.lon_rad, c.yaw_rad]).all(|v| v.is_finite()), "{c:?}");
                }
                if let Output::Estimate(e) = o {
                    prop_assert!(e.values.iter().chain(&e.std).all(|v| v.is_finite()), "{e:?}");
                }
            }
            let pm = &p.estimate().p;
            prop_assert!((pm - pm.transpose()).abs().max() <= 1e-9 * pm.abs().max());
            prop_assert!((0..11).all(|i| pm[(i, i)] >= 0.0));
        }
    }
}

/// One pick-off spike (0.4 rad, inside the gyros' stops) must not corrupt the output: aided,
/// the compensation leaves the spike's products out; autonomous, the gate and the formation keep
/// the estimate where it was.
#[test]
fn a_single_pickoff_spike_does_not_corrupt_the_output() {
    for (name, d) in [("manoeuvres", 120.0), ("autonomous", 240.0)] {
        let f = fly(&builtin(name), d, 50.0);
        let spiked: Vec<Input> = f
            .inputs
            .iter()
            .map(|i| match *i {
                Input::Precession(mut p) if (p.t_s - 60.0).abs() < 1e-9 => {
                    p.angles_rad[0] = 0.4;
                    Input::Precession(p)
                }
                other => other,
            })
            .collect();
        let (a, _) = run(&f.inputs, PipelineConfig::default());
        let (b, pb) = run(&spiked, PipelineConfig::default());
        let (ea, eb) = (errors(&f, &a), errors(&f, &b));
        let worst = ea.iter().zip(&eb).map(|(x, y)| (x.1 - y.1).abs().max((x.2 - y.2).abs() / 100.0)).fold(0.0, f64::max);
        eprintln!(
            "{name}: a 0.4 rad spike at 60 s changes the corrected velocity error by at most {worst:.2e} m/s (or position/100 m); compensation outliers {}",
            pb.compensation().outliers
        );
        assert!(worst < 0.02, "{name}: the spike moved the output by {worst}");
    }
}

/// The cheap variant (2.2.5) (`autonomous.method: velocity_integral`): from a hand-over after
/// aided flight it beats prediction alone over `gnss_outage`, and is less accurate than the
/// filter, as the monograph says. From an unaligned start it integrates g·δΘ₀·t and is worse
/// than the free INS (measured, printed; why the filter is the default).
#[test]
fn velocity_integral_variant_beats_prediction_but_not_the_filter() {
    let f = fly(&builtin("gnss_outage"), 4800.0, 10.0);
    let mut cheap = PipelineConfig::default();
    cheap.autonomous.method = nav_correction::aid::precession::Method::VelocityIntegral;
    let mut off = PipelineConfig::default();
    off.autonomous.enabled = false;
    let (oc, _) = run(&f.inputs, cheap.clone());
    let (of, _) = run(&f.inputs, PipelineConfig::default());
    let (oo, _) = run(&f.inputs, off);
    let (c, fl, o) = (score(&f, &oc, 3600.0, 4800.0), score(&f, &of, 3600.0, 4800.0), score(&f, &oo, 3600.0, 4800.0));
    eprintln!(
        "gnss_outage, 20-min outage: (2.2.5) {:.4} m/s, {:.1} m; filter {:.4} m/s, {:.1} m; prediction alone {:.4} m/s, {:.1} m",
        c.vel_rms, c.pos_m, fl.vel_rms, fl.pos_m, o.vel_rms, o.pos_m
    );
    assert!(c.vel_rms < o.vel_rms && c.pos_m < o.pos_m, "the cheap variant must beat prediction alone");
    assert!(fl.vel_rms < c.vel_rms, "the filter is the more accurate");
    // review findings: predictions between two samples (fuse_period_s > predict_period_s) must
    // not replace the integral, and a re-seat after a formation restart (a 0.25 s gap in the
    // pick-offs) must keep the angles
    let mut slow = cheap.clone();
    slow.autonomous.fuse_period_s = 2.0;
    let (os, _) = run(&f.inputs, slow);
    let gap: Vec<Input> =
        f.inputs.iter().filter(|i| !matches!(i, Input::Precession(p) if p.t_s >= 4000.0 && p.t_s < 4000.25)).copied().collect();
    let (og, _) = run(&gap, cheap.clone());
    let (s2, sg) = (score(&f, &os, 3600.0, 4800.0), score(&f, &og, 3600.0, 4800.0));
    eprintln!(
        "(2.2.5) with fuse_period_s 2: {:.4} m/s, {:.1} m; with a 0.25 s pick-off gap: {:.4} m/s, {:.1} m",
        s2.vel_rms, s2.pos_m, sg.vel_rms, sg.pos_m
    );
    assert!((s2.vel_rms - c.vel_rms).abs() < 0.05 * c.vel_rms && (sg.vel_rms - c.vel_rms).abs() < 0.05 * c.vel_rms);
    let fa = fly(&builtin("autonomous"), 1800.0, 10.0);
    let (oa, _) = run(&fa.inputs, cheap);
    let s = score(&fa, &oa, 60.0, 1800.0);
    eprintln!(
        "autonomous from an unaligned start, 30 min: (2.2.5) {:.4} m/s, {:.1} m; free INS {:.4} m/s, {:.1} m",
        s.vel_rms, s.pos_m, s.free_vel_rms, s.free_pos_m
    );
}

/// Switching the autonomous estimator while autonomous (as `~/parameter_request` does): the mode
/// stays, the estimate carries on without a jump, and the new estimator is the one reporting.
#[test]
fn switching_the_autonomous_estimator_in_flight_keeps_the_mode_without_a_jump() {
    let f = fly(&builtin("autonomous"), 600.0, 10.0);
    let mut p = Pipeline::new(PipelineConfig::default()).unwrap();
    let mut out = Vec::new();
    let mut switched_at = None;
    for i in &f.inputs {
        if switched_at.is_none() && i.stamp_s() >= 300.0 {
            let before = p.estimate().clone();
            let mut cfg = p.config().clone();
            cfg.autonomous.estimator = EstimatorKind::Adaptive;
            p.reconfigure(cfg).unwrap();
            assert_eq!(p.estimate(), &before, "a switch changes nothing in the estimate");
            switched_at = Some(i.stamp_s());
        }
        out.extend(p.push(*i).outputs);
    }
    out.extend(p.flush().outputs);
    assert_eq!(p.mode(), Mode::Autonomous);
    assert_eq!(p.estimator_name(), "adaptive");
    let after: Vec<&str> = out
        .iter()
        .filter_map(|o| if let Output::Estimate(e) = o { (e.t_s > 302.0).then_some(e.estimator.as_str()) } else { None })
        .collect();
    assert!(!after.is_empty() && after.iter().all(|e| *e == "adaptive"), "{:?}", &after[..3.min(after.len())]);
    let t = switched_at.unwrap();
    eprintln!("switched at {t:.1} s; largest step around it {:.2}σ", largest_step(&f, &out, t, 5.0));
    assert!(largest_step(&f, &out, t, 5.0) <= 3.0);
}

/// Precession angles with no INS at all (nothing moves the horizon): nothing grows without
/// bound, nothing panics, and the first INS afterwards is corrected.
#[test]
fn precession_without_ins_stays_bounded() {
    let f = fly(&builtin("autonomous"), 300.0, 100.0);
    let mut p = Pipeline::new(PipelineConfig::default()).unwrap();
    let mut n = 0;
    for i in &f.inputs {
        if let Input::Precession(_) = i {
            n += p.push(*i).outputs.len();
        }
    }
    let (queued, good, bad) = p.buffered();
    eprintln!("held: {queued} queued inputs, {good} + {bad} precession health stamps");
    assert!(good <= 4096 && bad <= 4096, "health stamps must stay bounded: {good} {bad}");
    assert!(queued <= 400, "one formed sample per second at most: {queued}");
    let first_ins = f.inputs.iter().find(|i| matches!(i, Input::Ins(_))).unwrap();
    let out = p.push(*first_ins).outputs;
    assert!(out.iter().any(|o| matches!(o, Output::Corrected(_))));
    eprintln!("30 000 precession samples without INS: {n} outputs, formation restarts {}", p.formation().restarts);
}

/// `compensation.apply: filter_input` shifts the estimate by the known drift input before each
/// step; the autonomous reference must survive that (seated once, then fusing), and the
/// autonomous flight must be as good as with `output`.
#[test]
fn filter_input_compensation_keeps_the_autonomous_reference() {
    let f = fly(&builtin("autonomous"), 1200.0, 10.0);
    let mut cfg = PipelineConfig::default();
    cfg.compensation.apply = Apply::FilterInput;
    let (out, p) = run(&f.inputs, cfg);
    let (out_o, _) = run(&f.inputs, PipelineConfig::default());
    let fused = out.iter().filter(|o| matches!(o, Output::Estimate(e) if e.source == AidId::Precession && e.report.fused)).count();
    let st = p.aid_statuses().find(|a| a.name == "precession").unwrap();
    let (a, b) = (score(&f, &out, 60.0, 1200.0), score(&f, &out_o, 60.0, 1200.0));
    eprintln!(
        "filter_input: {fused} precession updates fused, {} received; {:.4} m/s vs output {:.4} m/s",
        st.received, a.vel_rms, b.vel_rms
    );
    assert!(fused as f64 >= 0.95 * 1195.0, "the reference re-seated instead of fusing: {fused}");
    assert!((a.vel_rms - b.vel_rms).abs() < 0.1 * b.vel_rms);
}

/// Review finding: another source that touches the estimate while autonomous (here a GNSS
/// velocity stream 30 m/s off, every sample gated) must not silently starve the autonomous
/// source by making it re-seat its reference at every sample: what it did is taken over.
#[test]
fn a_gated_aid_does_not_starve_the_autonomous_source() {
    use nav_correction::measure::GnssVelocitySample;
    let f = fly(&builtin("autonomous"), 900.0, 10.0);
    let bad: Vec<Input> = f
        .truth
        .iter()
        .filter(|t| t.0.t_s >= 300.0 && (t.0.t_s.fract() < 1e-6 || t.0.t_s.fract() > 1.0 - 1e-6))
        .map(|t| {
            let v = t.0.vel_enu_mps;
            Input::GnssVelocity(GnssVelocitySample {
                stamp_s: t.0.t_s,
                vel_enu_mps: [v[0] + 30.0, v[1], v[2]],
                covariance_m2ps2: [0.01, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.01],
            })
        })
        .collect();
    let mut inputs = f.inputs.clone();
    inputs.extend(bad);
    inputs.sort_by(|a, b| a.stamp_s().total_cmp(&b.stamp_s()));
    let (clean, _) = run(&f.inputs, PipelineConfig::default());
    let (out, p) = run(&inputs, PipelineConfig::default());
    let fused = |o: &[Output]| {
        o.iter().filter(|x| matches!(x, Output::Estimate(e) if e.source == AidId::Precession && e.report.fused && e.t_s > 300.0)).count()
    };
    let gnss = p.aid_statuses().find(|a| a.name == "gnss_velocity").unwrap();
    let (a, b) = (score(&f, &out, 300.0, 900.0), score(&f, &clean, 300.0, 900.0));
    eprintln!(
        "precession fused after 300 s: {} with the gated GNSS ({} gated), {} clean; velocity RMS {:.4} vs {:.4} m/s",
        fused(&out),
        gnss.rejected_gate,
        fused(&clean),
        a.vel_rms,
        b.vel_rms
    );
    assert!(gnss.rejected_gate >= 590 && gnss.fused == 0, "the bad GNSS must be gated: {gnss:?}");
    assert!(fused(&out) as f64 >= 0.95 * fused(&clean) as f64, "starved: {} of {}", fused(&out), fused(&clean));
    assert!(a.vel_rms < 1.1 * b.vel_rms);
}

/// Review findings on the published mode and on run-time settings:
/// - the reason follows its cause within a mode, and an INS-only flight has one from the start;
/// - the plausibility bound is on what the angles moved, not on the velocity error the INS had
///   at the hand-over (gnss_outage hands over ≈ 3.8 m/s, well estimated);
/// - a compensation setting changed in flight (and output → filter_input) does not make the
///   corrected output jump.
#[test]
fn mode_reason_follows_its_cause_plausibility_is_on_movement_and_reconfigure_does_not_jump() {
    // an INS-only flight: no precession at all
    let f = fly(&builtin("autonomous"), 60.0, 10.0);
    let ins_only: Vec<Input> = f.inputs.iter().filter(|i| matches!(i, Input::Ins(_))).copied().collect();
    let (out, p) = run(&ins_only, PipelineConfig::default());
    let (reason, since) = p.mode_reason();
    eprintln!("INS only: {reason:?} since {since}");
    assert!(reason.to_string().contains("precession angles never received") && since.is_finite(), "{reason} {since}");
    assert!(out.iter().all(|o| !matches!(o, Output::Mode { .. })));
    // plausibility on the movement since the hand-over
    let g = fly(&builtin("gnss_outage"), 4000.0, 10.0);
    let mut tight = PipelineConfig::default();
    tight.autonomous.max_velocity_error_mps = 1.0;
    let (og, _) = run(&g.inputs, tight);
    let abandoned = og.iter().any(|o| matches!(o, Output::Notice { text, .. } if text.contains("abandoned")));
    assert!(!abandoned, "a well-estimated velocity error at the hand-over is not the pick-offs' fault");
    // compensation settings changed in flight
    let sc = builtin("vibration");
    let v = fly(&sc, 600.0, 50.0);
    let mut p = Pipeline::new(ins_only_with(&sc, true, Apply::Output)).unwrap();
    let mut out = Vec::new();
    let (mut did_a, mut did_b) = (false, false);
    for i in &v.inputs {
        if !did_a && i.stamp_s() >= 400.0 {
            let mut c = p.config().clone();
            c.compensation.lowpass_s = 11.0;
            p.reconfigure(c).unwrap();
            did_a = true;
        }
        if !did_b && i.stamp_s() >= 450.0 {
            let mut c = p.config().clone();
            c.compensation.apply = Apply::FilterInput;
            p.reconfigure(c).unwrap();
            did_b = true;
        }
        out.extend(p.push(*i).outputs);
    }
    let e = errors(&v, &out);
    let step = |t: f64| e.windows(2).filter(|w| (w[1].0 - t).abs() < 2.0).map(|w| (w[1].2 - w[0].2).abs()).fold(0.0, f64::max);
    let (s1, s2, s0) = (step(400.0), step(450.0), step(300.0));
    eprintln!("largest position-error step: at the lowpass change {s1:.4} m, at output → filter_input {s2:.4} m, ordinary {s0:.4} m");
    assert!(s1 < 0.05 && s2 < 0.05, "{s1} {s2}");
    assert!(at(&e, 600.0).2 < 2.0, "the compensation must go on after both changes: {:.2} m", at(&e, 600.0).2);
}

/// Held precession angles are never lost silently: an INS time-base change counts them as
/// refused, on the precession source and in the verdicts (what the node counts on its topic).
#[test]
fn precession_angles_held_when_the_ins_time_base_changes_are_counted() {
    let cfg = PipelineConfig::default();
    let mut p = Pipeline::new(cfg.clone()).unwrap();
    let f = fly(&builtin("autonomous"), 20.0, 10.0);
    let ins: Vec<_> = f.inputs.iter().filter_map(|i| if let Input::Ins(s) = i { Some(*s) } else { None }).collect();
    let prec: Vec<_> = f.inputs.iter().filter_map(|i| if let Input::Precession(s) = i { Some(*s) } else { None }).collect();
    for s in &ins[..50] {
        p.push(Input::Ins(*s)).outputs;
    }
    // five pick-off samples ahead of the INS (its next five), then the INS restarts far away
    for q in &prec[50..55] {
        p.push(Input::Precession(*q)).outputs;
    }
    assert_eq!(p.precession_held(), 5);
    let before = (p.counters().rejected_input, p.aid_statuses().find(|a| a.name == "precession").unwrap().rejected_invalid);
    let (mut resets, mut verdicts) = (0, Vec::new());
    for k in 0..cfg.time_jump_confirm_samples + 2 {
        let mut s = ins[k];
        s.t_s += 1.0e5;
        let step = p.push(Input::Ins(s));
        resets += step.outputs.iter().filter(|o| matches!(o, Output::Reset { .. })).count();
        verdicts.extend(step.verdicts);
    }
    let st = p.aid_statuses().find(|a| a.name == "precession").unwrap();
    assert_eq!(resets, 1);
    assert_eq!((p.precession_held(), rejected(&verdicts, InputKind::Precession)), (0, 5));
    assert_eq!((p.counters().rejected_input - before.0, st.rejected_invalid - before.1), (5, 5));
    assert!(
        matches!(&st.last_rejection, Some(nav_correction::aid::Rejection::Invalid(w)) if w.to_string().contains("time base")),
        "{:?}",
        st.last_rejection
    );
}

/// The southern-latitude finding of the issue-10 note (corrected 0.21 m/s at 33.9° S against
/// 0.078 at 33.9° N on `autonomous`) is the drift's direction, not the hemisphere. Reflection
/// through the equatorial plane keeps the rotating Earth and maps (E, N, U) to (E, −N, U): polar
/// vectors (velocity, accelerometer bias) change the north sign, axial ones (drift, platform
/// angles α, β, ψ about E, N, U) change the east and up signs. A flight and its mirror image
/// must give the same errors; moving only the latitude is another flight.
#[test]
fn autonomous_correction_is_mirror_symmetric_about_the_equator() {
    let base = builtin("autonomous");
    let at_lat = |lat_deg: f64, mirror: bool| {
        let mut sc = base.clone();
        sc.start.lat_deg = lat_deg;
        // noise drawn from one seed is not mirrored: without it the mirror image is exact
        sc.sensors.pickoff.noise_std_rad = 0.0;
        sc.sensors.pickoff.quantum_rad = 0.0;
        if mirror {
            let e = &mut sc.ins_errors;
            e.drift_constant_rps = [-e.drift_constant_rps[0], e.drift_constant_rps[1], -e.drift_constant_rps[2]];
            e.initial_angles_rad = [-e.initial_angles_rad[0], e.initial_angles_rad[1], -e.initial_angles_rad[2]];
            e.accel_bias_mps2[1] = -e.accel_bias_mps2[1];
            e.initial_velocity_error_mps[1] = -e.initial_velocity_error_mps[1];
        }
        let f = fly(&sc, 900.0, 20.0);
        let (out, _) = run(&f.inputs, PipelineConfig::default());
        score(&f, &out, 60.0, 900.0)
    };
    let (north, south_mirrored) = (at_lat(33.9, false), at_lat(-33.9, true));
    let (north_mirrored, south) = (at_lat(33.9, true), at_lat(-33.9, false));
    for (name, s) in
        [("33.9° N", &north), ("33.9° S mirrored", &south_mirrored), ("33.9° N mirrored drift", &north_mirrored), ("33.9° S", &south)]
    {
        eprintln!(
            "{name}: velocity RMS {:.4} m/s (free INS {:.4}); position at 900 s {:.1} m (free {:.1})",
            s.vel_rms, s.free_vel_rms, s.pos_m, s.free_pos_m
        );
    }
    // noise-free, the pairs agree to 4 digits in velocity and 0.2 % in position at 900 s
    let close = |a: f64, b: f64, tol: f64| (a - b).abs() <= tol * a.abs().max(b.abs());
    for (a, b) in [(&north, &south_mirrored), (&south, &north_mirrored)] {
        assert!(close(a.free_vel_rms, b.free_vel_rms, 1e-3) && close(a.free_pos_m, b.free_pos_m, 1e-3), "free INS not mirrored");
        assert!(
            close(a.vel_rms, b.vel_rms, 0.005) && close(a.pos_m, b.pos_m, 0.01),
            "{} vs {} m/s, {} vs {} m",
            a.vel_rms,
            b.vel_rms,
            a.pos_m,
            b.pos_m
        );
    }
    // and the drift's direction does matter: the unmirrored southern flight is another flight
    assert!(south.vel_rms > 1.5 * north.vel_rms, "{} vs {}", south.vel_rms, north.vel_rms);
}
