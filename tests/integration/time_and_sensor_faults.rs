//! The pipeline's answers to time and sensor faults (issue 9) — late receivers, time jumps,
//! outlier stamps, sensor faults, duplicates, absurd values, the date line.
//! Every test is deterministic (seeded simulator, the pipeline itself); the same faults over real
//! DDS are in tests/python/test_faults.py.

use nav_correction::aid::{AidId, AidStatus, GateConfig};
use nav_correction::fusion::{DissConfig, GnssVelocityConfig, Input, Mode, Output, Pipeline, PipelineConfig};
use nav_correction::measure::{wrap_pi, InsSample};
use nav_correction::sim::log::Record;
use nav_correction::sim::{Scenario, Simulator};

struct Flight {
    inputs: Vec<Input>,
    /// (stamp, true ENU velocity, true lat, true lon)
    truth: Vec<(f64, [f64; 3], f64, f64)>,
}

fn fly(sc: &Scenario, duration_s: f64, rate_hz: f64) -> Flight {
    let mut sim = Simulator::new(sc, sc.seed, duration_s, rate_hz).unwrap();
    let (mut inputs, mut truth) = (Vec::new(), Vec::new());
    let mut sink = |r: Record| {
        if let Record::Truth { nav, .. } = &r {
            truth.push((nav.t_s, nav.vel_enu_mps, nav.lat_rad, nav.lon_rad));
        }
        if let Some(i @ (Input::Ins(_) | Input::GnssVelocity(_) | Input::Diss(_))) = r.input() {
            inputs.push(i);
        }
        Ok(())
    };
    while sim.step(&mut sink).unwrap() {}
    Flight { inputs, truth }
}

fn builtin(name: &str) -> Scenario {
    Scenario::builtin_or_file(name).unwrap()
}

fn run(inputs: &[Input], cfg: PipelineConfig) -> (Vec<Output>, Pipeline) {
    let mut p = Pipeline::new(cfg).unwrap();
    let mut out = Vec::new();
    for i in inputs {
        out.extend(p.push(*i).outputs);
    }
    out.extend(p.flush().outputs);
    (out, p)
}

/// A stamp as a key: to the microsecond (a stamp shifted by a jump and back is not bit-exact).
fn key(t: f64) -> i64 {
    (t * 1e6).round() as i64
}

/// Per corrected output: (stamp, horizontal corrected velocity error, raw INS error), m/s.
fn velocity_errors(f: &Flight, out: &[Output]) -> Vec<(f64, f64, f64)> {
    let truth: std::collections::HashMap<i64, [f64; 3]> = f.truth.iter().map(|t| (key(t.0), t.1)).collect();
    let ins: std::collections::HashMap<i64, [f64; 3]> =
        f.inputs.iter().filter_map(|i| if let Input::Ins(s) = i { Some((key(s.t_s), s.vel_enu_mps)) } else { None }).collect();
    out.iter()
        .filter_map(|o| match o {
            Output::Corrected(c) => {
                let v = truth.get(&key(c.t_s))?;
                let r = ins.get(&key(c.t_s))?;
                Some((c.t_s, (c.vel_enu_mps[0] - v[0]).hypot(c.vel_enu_mps[1] - v[1]), (r[0] - v[0]).hypot(r[1] - v[1])))
            }
            _ => None,
        })
        .collect()
}

fn rms_after(e: &[(f64, f64, f64)], from: f64) -> (f64, f64) {
    let v: Vec<&(f64, f64, f64)> = e.iter().filter(|x| x.0 >= from).collect();
    let n = v.len() as f64;
    ((v.iter().map(|x| x.2 * x.2).sum::<f64>() / n).sqrt(), (v.iter().map(|x| x.1 * x.1).sum::<f64>() / n).sqrt())
}

fn max_in(e: &[(f64, f64, f64)], from: f64, to: f64) -> f64 {
    e.iter().filter(|x| x.0 >= from && x.0 < to).map(|x| x.1).fold(0.0, f64::max)
}

fn status<'a>(p: &'a Pipeline, name: &str) -> &'a AidStatus {
    p.aid_statuses().find(|s| s.name == name).unwrap()
}

fn gnss_only() -> PipelineConfig {
    PipelineConfig { diss: DissConfig { enabled: false, ..Default::default() }, ..Default::default() }
}

fn no_gate() -> GnssVelocityConfig {
    GnssVelocityConfig { gate: GateConfig { probability: None, ..Default::default() }, ..Default::default() }
}

#[test]
fn gnss_latency_up_to_the_horizon_is_fused_at_its_stamp() {
    let mut errs = Vec::new();
    for latency in [0.0, 0.3, 0.5] {
        let mut sc = builtin("manoeuvres");
        sc.sensors.gnss_velocity.rate_hz = 1.0;
        sc.sensors.gnss_velocity.latency_s = latency;
        sc.sensors.diss.enabled = false;
        let f = fly(&sc, 900.0, 20.0);
        let (out, p) = run(&f.inputs, gnss_only());
        let g = status(&p, "gnss_velocity");
        let (raw, cor) = rms_after(&velocity_errors(&f, &out), 60.0);
        eprintln!(
            "GNSS 1 Hz, latency {latency} s: fused {}/{} ({:.2} %), late {}; raw {raw:.4} m/s, corrected {cor:.4} m/s",
            g.fused,
            g.received,
            100.0 * g.fused as f64 / g.received as f64,
            g.late
        );
        assert_eq!(g.late, 0, "latency {latency}");
        assert!(g.fused as f64 >= 0.99 * g.received as f64, "latency {latency}: {g:?}");
        errs.push(cor);
    }
    for (k, e) in errs.iter().enumerate().skip(1) {
        assert!(*e <= 1.1 * errs[0], "latency case {k}: {e} vs zero latency {}", errs[0]);
    }
}

#[test]
fn beyond_the_horizon_a_late_aid_is_dropped_counted_and_named_once() {
    let sc = builtin("manoeuvres");
    let f = fly(&sc, 60.0, 20.0);
    // every GNSS sample arrives 1.5 s after its stamp: beyond the 1 s horizon
    let mut delayed: Vec<(f64, Input)> =
        f.inputs.iter().map(|i| (i.stamp_s() + if matches!(i, Input::GnssVelocity(_)) { 1.5 } else { 0.0 }, *i)).collect();
    delayed.sort_by(|a, b| a.0.total_cmp(&b.0));
    let inputs: Vec<Input> = delayed.into_iter().map(|d| d.1).collect();
    let (out, p) = run(&inputs, PipelineConfig::default());
    let g = status(&p, "gnss_velocity");
    assert!(g.late as f64 > 0.95 * g.received as f64, "{g:?}");
    let notices: Vec<&String> = out
        .iter()
        .filter_map(|o| if let Output::Notice { text, .. } = o { text.contains("gnss_velocity").then_some(text) } else { None })
        .collect();
    assert_eq!(notices.len(), 1, "{notices:?}");
    assert!(notices[0].contains("filter.max_latency_s"), "{}", notices[0]);
    // and with the horizon raised, all of them are fused
    let (_, p) = run(&inputs, PipelineConfig { max_latency_s: 2.0, time_jump_s: 10.0, ..Default::default() });
    let g = status(&p, "gnss_velocity");
    assert_eq!(g.late, 0);
    assert!(g.fused as f64 >= 0.99 * g.received as f64, "{g:?}");
}

/// Every stamp from `at` on shifted by `jump` (a source restarted on another clock).
fn shifted(inputs: &[Input], at: f64, jump: f64) -> Vec<Input> {
    inputs
        .iter()
        .map(|i| {
            let mut i = *i;
            if i.stamp_s() >= at {
                match &mut i {
                    Input::Ins(s) => s.t_s += jump,
                    Input::GnssVelocity(g) => g.stamp_s += jump,
                    Input::Diss(d) => d.stamp_s += jump,
                    Input::GnssFix(x) => x.stamp_s += jump,
                    Input::Precession(x) => x.t_s += jump,
                }
            }
            i
        })
        .collect()
}

#[test]
fn a_forward_time_jump_restarts_the_estimator_which_corrects_again_within_10s() {
    let sc = builtin("manoeuvres");
    let f = fly(&sc, 120.0, 20.0);
    for jump in [3600.0, 50.0 * 365.25 * 86400.0] {
        let inputs = shifted(&f.inputs, 60.0, jump);
        let (out, p) = run(&inputs, PipelineConfig::default());
        assert_eq!(p.counters().resets, 1, "jump {jump}");
        assert_eq!(p.counters().refused_steps, 0, "jump {jump}: no permanent refusal");
        assert!(out.iter().any(|o| matches!(o, Output::Reset { reason, .. } if reason.contains("INS time base changed"))));
        // corrected again within 10 s of the jump: the error against truth (shifted back)
        let back = Flight { inputs: f.inputs.clone(), truth: f.truth.clone() };
        let out_back: Vec<Output> = out
            .iter()
            .map(|o| match o {
                Output::Corrected(c) if c.t_s >= 60.0 + jump => {
                    let mut c = c.clone();
                    c.t_s -= jump;
                    Output::Corrected(c)
                }
                o => o.clone(),
            })
            .collect();
        let e = velocity_errors(&back, &out_back);
        let (raw, cor) = rms_after(&e, 70.0);
        eprintln!("forward jump {jump:.0} s: from 10 s after it raw {raw:.4} m/s, corrected {cor:.4} m/s");
        // at 1.6e9 s a stamp's resolution is ~2e-7 s: the comparison is by the shifted-back stamp
        assert!(e.iter().filter(|x| x.0 >= 70.0).count() > 500, "jump {jump}: outputs after the jump matched to truth");
        assert!(cor < 0.25 * raw, "jump {jump}: corrected {cor} vs raw {raw}");
    }
}

#[test]
fn a_single_ins_with_an_absurd_stamp_is_an_outlier_not_a_new_time_base() {
    let sc = builtin("manoeuvres");
    let f = fly(&sc, 60.0, 20.0);
    let (clean, _) = run(&f.inputs, PipelineConfig::default());
    let strip = |o: Vec<Output>| -> Vec<Output> { o.into_iter().filter(|x| !matches!(x, Output::Notice { .. })).collect() };
    let clean = strip(clean);
    for stamp in [0.0, -(2f64.powi(31)), 2f64.powi(31) - 1.0] {
        let k = f.inputs.iter().position(|i| matches!(i, Input::Ins(s) if s.t_s >= 30.0)).unwrap();
        let Input::Ins(mut bad) = f.inputs[k] else { unreachable!() };
        bad.t_s = stamp;
        let mut inputs = f.inputs.clone();
        inputs.insert(k, Input::Ins(bad));
        let (out, p) = run(&inputs, PipelineConfig::default());
        assert_eq!(p.counters().resets, 0, "stamp {stamp}");
        assert_eq!(p.counters().time_outliers, 1, "stamp {stamp}");
        assert!(!out.iter().any(|o| matches!(o, Output::Corrected(c) if c.t_s == stamp)), "the outlier was published");
        // isolated, it changes nothing else
        assert!(strip(out) == clean, "stamp {stamp}: the outlier moved the estimate");
    }
    // several consecutive outliers that disagree with each other are outliers too
    let k = f.inputs.iter().position(|i| matches!(i, Input::Ins(s) if s.t_s >= 30.0)).unwrap();
    let mut inputs = f.inputs.clone();
    for (n, stamp) in [2f64.powi(31) - 1.0, 0.0, 1e9, -5.0].iter().enumerate() {
        let Input::Ins(mut bad) = f.inputs[k] else { unreachable!() };
        bad.t_s = *stamp;
        inputs.insert(k + n, Input::Ins(bad));
    }
    let (_, p) = run(&inputs, PipelineConfig::default());
    assert_eq!((p.counters().resets, p.counters().time_outliers), (0, 4));
}

#[test]
fn a_source_restarting_from_zero_restarts_the_estimator() {
    let sc = builtin("manoeuvres");
    let f = fly(&sc, 40.0, 20.0);
    let mut inputs = f.inputs.clone();
    inputs.extend(f.inputs.iter().copied()); // the same flight again, from t = 0
    let (out, p) = run(&inputs, PipelineConfig::default());
    assert_eq!(p.counters().resets, 1);
    let n_ins = f.inputs.iter().filter(|i| matches!(i, Input::Ins(_))).count();
    let n_cor = out.iter().filter(|o| matches!(o, Output::Corrected(_))).count();
    assert_eq!(n_cor, 2 * n_ins, "every INS of both runs is corrected (the held ones once confirmed)");
}

/// A GNSS velocity fault: `add(t)` is added to the east component of samples stamped in [t0, t1).
fn gnss_fault(inputs: &[Input], t0: f64, t1: f64, add: impl Fn(f64) -> f64) -> Vec<Input> {
    inputs
        .iter()
        .map(|i| match *i {
            Input::GnssVelocity(mut g) if g.stamp_s >= t0 && g.stamp_s < t1 => {
                g.vel_enu_mps[0] += add(g.stamp_s);
                Input::GnssVelocity(g)
            }
            other => other,
        })
        .collect()
}

/// First stamp ≥ `after` at which a GNSS update was fused again.
fn fused_again(out: &[Output], after: f64) -> f64 {
    out.iter()
        .find_map(|o| match o {
            Output::Estimate(e) if e.source == AidId::GnssVelocity && e.t_s >= after && e.report.fused => Some(e.t_s),
            _ => None,
        })
        .unwrap_or(f64::INFINITY)
}

/// Stamp ≥ `after` from which the corrected error stays below `tol` for good.
fn settled(e: &[(f64, f64, f64)], after: f64, tol: f64) -> f64 {
    let mut t = f64::INFINITY;
    for x in e.iter().filter(|x| x.0 >= after) {
        if x.1 > tol {
            t = f64::INFINITY;
        } else if t.is_infinite() {
            t = x.0;
        }
    }
    t
}

#[test]
fn a_gnss_velocity_step_is_gated_and_without_the_gate_it_is_followed() {
    let mut sc = builtin("manoeuvres");
    sc.sensors.diss.enabled = false;
    let f = fly(&sc, 300.0, 20.0);
    let (t0, t1) = (200.0, 205.0);
    for step in [5.0, 50.0] {
        let inputs = gnss_fault(&f.inputs, t0, t1, |_| step);
        let (out, p) = run(&inputs, gnss_only());
        let e = velocity_errors(&f, &out);
        let g = status(&p, "gnss_velocity");
        let peak = max_in(&e, t0, t1 + 1.0);
        let back = fused_again(&out, t1) - t1;
        let (out_ng, _) = run(&inputs, PipelineConfig { gnss_velocity: no_gate(), ..gnss_only() });
        let e_ng = velocity_errors(&f, &out_ng);
        let peak_ng = max_in(&e_ng, t0, t1 + 1.0);
        let settle_ng = settled(&e_ng, t1, 0.05) - t1;
        eprintln!(
            "GNSS +{step} m/s for 5 s: gated {} of 50; corrected error peak {peak:.4} m/s, fused again {back:.2} s after; \
             without the gate peak {peak_ng:.3} m/s, back within 5 cm/s {settle_ng:.1} s after",
            g.rejected_gate
        );
        assert!(g.rejected_gate >= 48, "{g:?}");
        assert!(peak < 0.5, "peak {peak}");
        assert!(back < 1.0, "fused again {back} s after the fault");
        assert!(peak_ng > 10.0 * peak, "the gate made no difference: {peak_ng} vs {peak}");
    }
}

#[test]
fn a_slow_gnss_ramp_is_followed_only_as_far_as_the_gate_allows() {
    let mut sc = builtin("manoeuvres");
    sc.sensors.diss.enabled = false;
    let f = fly(&sc, 400.0, 20.0);
    let (raw_rms, _) = rms_after(&velocity_errors(&f, &run(&f.inputs, gnss_only()).0), 60.0);
    for ramp_s in [30.0, 120.0] {
        // +10 m/s over `ramp_s`, then held for 20 s, then gone
        let (t0, t1) = (200.0, 200.0 + ramp_s);
        let inputs = gnss_fault(&f.inputs, t0, t1 + 20.0, |t| 10.0 * ((t - t0) / ramp_s).min(1.0));
        let (out, p) = run(&inputs, gnss_only());
        let e = velocity_errors(&f, &out);
        let g = status(&p, "gnss_velocity");
        let caught = out
            .iter()
            .find_map(|o| match o {
                Output::Estimate(e) if e.source == AidId::GnssVelocity && e.t_s >= t0 && e.report.gated => Some(e.t_s - t0),
                _ => None,
            })
            .unwrap_or(f64::INFINITY);
        let peak = max_in(&e, t0, t1 + 20.0);
        let after = settled(&e, t1 + 20.0, 0.05) - (t1 + 20.0);
        eprintln!(
            "GNSS ramp to +10 m/s over {ramp_s} s: first gated {caught:.1} s in (ramp at {:.2} m/s), {} gated, {} lock-out recoveries; \
             corrected error peak {peak:.3} m/s; back within 5 cm/s {after:.1} s after the fault",
            10.0 * (caught / ramp_s).min(1.0),
            g.rejected_gate,
            g.gate_resets
        );
        // The physical bound: the velocity-error model (Schuler, 84 min) cannot move by more than
        // about g·ε·t + a few cm/s in the minutes of the ramp; whatever a GNSS ramp adds beyond what
        // the gate admits is followed. A ramp slower than the filter's velocity-error uncertainty
        // grows is indistinguishable from a true error until the gate sees it: what is followed is
        // bounded by the gate's width on the innovation (√18.4 σ) plus the filter's own drift.
        // regression (found over DDS): a failed lock-out recovery must not leave the widened
        // covariance behind, nor widen again on every rejected sample
        let sd_max = out
            .iter()
            .filter_map(|o| match o {
                Output::Corrected(c) if c.t_s >= t0 && c.t_s < t1 + 20.0 => Some(c.vel_std_mps[0].max(c.vel_std_mps[1])),
                _ => None,
            })
            .fold(0.0, f64::max);
        eprintln!("  largest published velocity σ during the fault {sd_max:.4} m/s");
        assert!(sd_max < 0.1, "σ widened to {sd_max} m/s");
        assert!(caught.is_finite(), "the ramp was never caught");
        assert!(peak < 2.0, "ramp over {ramp_s} s: followed to {peak} m/s (raw INS error RMS {raw_rms})");
    }
}

#[test]
fn diss_faults_are_refused_or_gated_and_the_estimate_unharmed() {
    let sc = builtin("manoeuvres");
    let f = fly(&sc, 300.0, 20.0);
    let (clean, _) = run(&f.inputs, PipelineConfig::default());
    let e_clean = velocity_errors(&f, &clean);
    let fault = |m: &dyn Fn(&mut nav_correction::measure::DissSample)| -> Vec<Input> {
        f.inputs
            .iter()
            .map(|i| match *i {
                Input::Diss(mut d) if d.stamp_s >= 200.0 && d.stamp_s < 205.0 => {
                    m(&mut d);
                    Input::Diss(d)
                }
                o => o,
            })
            .collect()
    };
    for (what, inputs) in [
        ("drift angle 10 rad", fault(&|d| d.drift_angle_rad = 10.0)),
        ("negative ground speed", fault(&|d| d.ground_speed_mps = -d.ground_speed_mps)),
    ] {
        let (out, p) = run(&inputs, PipelineConfig::default());
        let s = status(&p, "diss");
        assert!(s.rejected_invalid >= 50, "{what}: {s:?}");
        let e = velocity_errors(&f, &out);
        let worst = max_in(&e, 200.0, 300.0);
        let worst_clean = max_in(&e_clean, 200.0, 300.0);
        eprintln!("DISS {what}: {} refused; worst corrected error {worst:.4} m/s (clean {worst_clean:.4})", s.rejected_invalid);
        assert!(worst < 0.1 && worst < worst_clean + 0.01, "{what}: {worst}");
    }
    let inputs = fault(&|d| d.ground_speed_mps += 20.0);
    let (out, p) = run(&inputs, PipelineConfig::default());
    let s = status(&p, "diss");
    let peak = max_in(&velocity_errors(&f, &out), 200.0, 206.0);
    eprintln!("DISS ground speed +20 m/s for 5 s: gated {}; corrected error peak {peak:.4} m/s", s.rejected_gate);
    assert!(s.rejected_gate >= 45, "{s:?}");
    assert!(peak < 0.5, "{peak}");
}

#[test]
fn an_overconfident_gnss_covariance_is_floored_and_does_not_collapse_the_filter() {
    let mut sc = builtin("manoeuvres");
    sc.sensors.diss.enabled = false;
    let f = fly(&sc, 300.0, 20.0);
    let inputs: Vec<Input> = f
        .inputs
        .iter()
        .map(|i| match *i {
            Input::GnssVelocity(mut g) if g.stamp_s >= 200.0 && g.stamp_s < 210.0 => {
                g.covariance_m2ps2 = [1e-12, 0.0, 0.0, 0.0, 1e-12, 0.0, 0.0, 0.0, 1e-12];
                Input::GnssVelocity(g)
            }
            o => o,
        })
        .collect();
    let (out, p) = run(&inputs, gnss_only());
    let g = status(&p, "gnss_velocity");
    let e = velocity_errors(&f, &out);
    let worst = max_in(&e, 200.0, 300.0);
    // the published σ stays honest: not the receiver's 1e-6 m/s
    let min_sd = out
        .iter()
        .filter_map(|o| match o {
            Output::Corrected(c) if c.t_s >= 200.0 && c.t_s < 240.0 => Some(c.vel_std_mps[0]),
            _ => None,
        })
        .fold(f64::INFINITY, f64::min);
    eprintln!(
        "GNSS σ 1e-6 m/s for 10 s: floored {}; worst corrected error {worst:.4} m/s; smallest published σ {min_sd:.4} m/s",
        g.floored
    );
    assert!(g.floored >= 99, "{g:?}");
    assert!(worst < 0.1, "{worst}");
    assert!(min_sd > 1e-3, "{min_sd}");
}

#[test]
fn a_non_pd_gnss_covariance_is_refused_and_the_mode_stops_claiming_gnss() {
    let mut sc = builtin("manoeuvres");
    sc.sensors.diss.enabled = false;
    let f = fly(&sc, 120.0, 20.0);
    let inputs: Vec<Input> = f
        .inputs
        .iter()
        .map(|i| match *i {
            Input::GnssVelocity(mut g) if g.stamp_s >= 60.0 && g.stamp_s < 70.0 => {
                g.covariance_m2ps2 = [1.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 1.0];
                Input::GnssVelocity(g)
            }
            o => o,
        })
        .collect();
    let (out, p) = run(&inputs, gnss_only());
    assert_eq!(status(&p, "gnss_velocity").rejected_invalid, 100);
    let modes: Vec<Mode> = out
        .iter()
        .filter_map(|o| if let Output::Corrected(c) = o { (c.t_s >= 63.0 && c.t_s < 70.0).then_some(c.mode) } else { None })
        .collect();
    assert!(!modes.is_empty() && modes.iter().all(|m| *m == Mode::InsOnly), "{:?}", &modes[..5.min(modes.len())]);
    let after: Vec<Mode> =
        out.iter().filter_map(|o| if let Output::Corrected(c) = o { (c.t_s >= 75.0).then_some(c.mode) } else { None }).collect();
    assert!(after.iter().all(|m| *m == Mode::Gnss));
}

#[test]
fn an_exact_duplicate_is_fused_once() {
    let sc = builtin("manoeuvres");
    let f = fly(&sc, 60.0, 20.0);
    let (clean, _) = run(&f.inputs, PipelineConfig::default());
    let mut doubled = Vec::new();
    for i in &f.inputs {
        doubled.push(*i);
        if !matches!(i, Input::Ins(_)) {
            doubled.push(*i);
        }
    }
    let (out, p) = run(&doubled, PipelineConfig::default());
    let aids = f.inputs.iter().filter(|i| !matches!(i, Input::Ins(_))).count() as u64;
    assert_eq!(p.counters().duplicates, aids);
    assert!(out == clean, "a duplicate changed the outputs");
}

#[test]
fn absurd_ins_values_never_reach_an_output() {
    let sc = builtin("manoeuvres");
    let f = fly(&sc, 30.0, 20.0);
    let mut inputs = f.inputs.clone();
    let base = f.inputs.iter().find_map(|i| if let Input::Ins(s) = i { (s.t_s >= 20.0).then_some(*s) } else { None }).unwrap();
    let mut k = 0;
    let mut poison = |m: &dyn Fn(&mut InsSample)| {
        let mut s = base;
        k += 1;
        s.t_s += 1e-4 * k as f64;
        m(&mut s);
        Input::Ins(s)
    };
    let bad = [
        poison(&|s| s.vel_enu_mps[0] = 1e300),
        poison(&|s| s.vel_enu_mps[1] = f64::NAN),
        poison(&|s| s.lat_rad = 2.0),
        poison(&|s| s.alt_m = -1e6),
        poison(&|s| s.specific_force_enu_mps2[2] = 1e9),
        poison(&|s| s.yaw_rad = f64::INFINITY),
    ];
    let at = inputs.iter().position(|i| i.stamp_s() >= 20.0).unwrap();
    for (n, b) in bad.iter().enumerate() {
        inputs.insert(at + n, *b);
    }
    let (out, p) = run(&inputs, PipelineConfig::default());
    assert_eq!(p.counters().rejected_input, bad.len() as u64);
    for o in &out {
        if let Output::Corrected(c) = o {
            assert!(c.vel_enu_mps.iter().all(|v| v.is_finite() && v.abs() < 3000.0), "{c:?}");
            assert!(c.lat_rad.is_finite() && c.lat_rad.abs() < 1.57 && c.yaw_rad.is_finite());
            assert!(!bad.iter().any(|b| b.stamp_s() == c.t_s), "a refused INS was published: {c:?}");
        }
    }
}

#[test]
fn westbound_across_the_date_line_longitude_stays_in_range_and_errors_continuous() {
    let mut sc = builtin("cruise");
    sc.start.lon_deg = -179.6;
    sc.start.lat_deg = 60.0;
    sc.start.heading_deg = 270.0;
    // 200 m/s at 60° N: 0.4° of longitude in ≈ 110 s; fly 600 s (≈ 2.2° west of the line)
    let f = fly(&sc, 600.0, 20.0);
    let (out, p) = run(&f.inputs, PipelineConfig::default());
    assert_eq!(p.counters().refused_steps, 0);
    let in_range = |l: f64| (-std::f64::consts::PI..std::f64::consts::PI).contains(&l);
    assert!(f.truth.iter().all(|t| in_range(t.3)), "truth longitude out of [−π, π)");
    assert!(f.inputs.iter().all(|i| !matches!(i, Input::Ins(s) if !in_range(s.lon_rad))), "INS longitude out of [−π, π)");
    let crossed = f.truth.windows(2).any(|w| w[0].3 < -3.0 && w[1].3 > 3.0);
    assert!(crossed, "the flight did not cross the date line");
    let truth: std::collections::HashMap<u64, (f64, f64)> = f.truth.iter().map(|t| (t.0.to_bits(), (t.2, t.3))).collect();
    let r = 6.371e6;
    let mut prev: Option<f64> = None;
    let mut worst_jump: f64 = 0.0;
    let mut worst = 0.0f64;
    for o in &out {
        if let Output::Corrected(c) = o {
            assert!(in_range(c.lon_rad), "corrected longitude {} out of [−π, π)", c.lon_rad);
            let Some(&(lat, lon)) = truth.get(&c.t_s.to_bits()) else { continue };
            // east position error, m, the short way round
            let e = wrap_pi(c.lon_rad - lon) * r * lat.cos();
            if let Some(p) = prev {
                worst_jump = worst_jump.max((e - p).abs());
            }
            prev = Some(e);
            if c.t_s > 60.0 {
                worst = worst.max(e.abs());
            }
        }
    }
    eprintln!("date line: east position error after 60 s ≤ {worst:.1} m, largest step between outputs {worst_jump:.3} m");
    assert!(worst_jump < 1.0, "the error jumps across the date line: {worst_jump} m");
    assert!(worst < 1000.0, "{worst}");
}

/// The GNSS flight of issue 23's stamp tests (turns from 120 s; GNSS 10 Hz), its stamps
/// `stamp_delay_s` after the measurement.
fn stamp_flight(stamp_delay_s: f64, duration_s: f64) -> Flight {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/flights/gnss_stamp_delay.yaml");
    let mut sc = Scenario::from_file(path).unwrap();
    sc.sensors.gnss_velocity.stamp_delay_s = stamp_delay_s;
    fly(&sc, duration_s, 20.0)
}

/// RMS horizontal position error of the corrected output against the truth after `from`, m.
fn position_rms_after(f: &Flight, out: &[Output], from: f64) -> f64 {
    let truth: std::collections::HashMap<i64, (f64, f64)> = f.truth.iter().map(|t| (key(t.0), (t.2, t.3))).collect();
    let r = nav_correction::model::EARTH_RADIUS_M;
    let sq: Vec<f64> = out
        .iter()
        .filter_map(|o| match o {
            Output::Corrected(c) if c.t_s >= from => {
                let (lat, lon) = truth.get(&key(c.t_s))?;
                let (dn, de) = ((c.lat_rad - lat) * r, wrap_pi(c.lon_rad - lon) * r * lat.cos());
                Some(dn * dn + de * de)
            }
            _ => None,
        })
        .collect();
    (sq.iter().sum::<f64>() / sq.len() as f64).sqrt()
}

/// Mean NIS of the GNSS velocity updates (fused or gated) and how many were gated.
fn gnss_nis(out: &[Output]) -> (f64, usize) {
    let r: Vec<&nav_correction::aid::UpdateReport> = out
        .iter()
        .filter_map(|o| if let Output::Estimate(e) = o { (e.source == AidId::GnssVelocity).then_some(&e.report) } else { None })
        .collect();
    (r.iter().map(|u| u.nis).sum::<f64>() / r.len() as f64, r.iter().filter(|u| u.gated).count())
}

/// Guards issue 23, item 2: GNSS (5 Hz) stamped 5 s ahead of the INS for 2 s (in a turn, 10
/// samples), then honest again. The 10 are held out as clock-ahead (counted, said), and every
/// honest sample — before and after — is fused: none dropped as a duplicate of the stamps the
/// offset samples carried, the corrected velocity as in the flight without the fault. With the
/// lead unbounded (the behaviour before), the 10 took the honest samples' stamps in the
/// buffer's duplicate memory (its last 32 stamps: 5 s of 5 Hz): 10 duplicates.
#[test]
fn gnss_stamped_5s_ahead_then_honest_is_held_out_and_every_honest_sample_is_fused() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/flights/gnss_stamp_delay.yaml");
    let mut sc = Scenario::from_file(path).unwrap();
    (sc.sensors.gnss_velocity.stamp_delay_s, sc.sensors.gnss_velocity.rate_hz) = (0.0, 5.0);
    let f = fly(&sc, 240.0, 20.0);
    let ahead: Vec<Input> = f
        .inputs
        .iter()
        .map(|i| match *i {
            Input::GnssVelocity(mut g) if (150.0..152.0 - 1e-6).contains(&g.stamp_s) => {
                g.stamp_s += 5.0;
                Input::GnssVelocity(g)
            }
            other => other,
        })
        .collect();
    let (clean, pc) = run(&f.inputs, gnss_only());
    let (out, p) = run(&ahead, gnss_only());
    let (lifted, pl) = run(&ahead, PipelineConfig { max_lead_s: 300.0, ..gnss_only() });
    let (g, gc, gl) = (status(&p, "gnss_velocity"), status(&pc, "gnss_velocity"), status(&pl, "gnss_velocity"));
    let ((_, cor), (_, cor_clean), (_, cor_lifted)) = (
        rms_after(&velocity_errors(&f, &out), 60.0),
        rms_after(&velocity_errors(&f, &clean), 60.0),
        rms_after(&velocity_errors(&f, &lifted), 60.0),
    );
    let worst = |o: &[Output]| max_in(&velocity_errors(&f, o), 150.0, 170.0);
    let notices: Vec<&String> = out
        .iter()
        .filter_map(|o| if let Output::Notice { text, .. } = o { text.contains("ahead").then_some(text) } else { None })
        .collect();
    eprintln!(
        "GNSS 5 Hz stamped 5 s ahead for 2 s (in a turn), then honest: held out {} as clock ahead, duplicates {}, fused {}/{} \
         (control {}/{}); corrected RMS after 60 s {cor:.4} m/s (control {cor_clean:.4}), worst in 150–170 s {:.4} (control {:.4}); \
         lead unbounded (before): duplicates {}, fused {}, RMS {cor_lifted:.4}, worst {:.4}; notices {notices:?}",
        g.clock_ahead,
        g.duplicate,
        g.fused,
        g.received,
        gc.fused,
        gc.received,
        worst(&out),
        worst(&clean),
        gl.duplicate,
        gl.fused,
        worst(&lifted),
    );
    assert_eq!((g.clock_ahead, g.duplicate, p.counters().clock_ahead), (10, 0, 10), "{g:?}");
    assert_eq!(g.fused, gc.fused - 10, "every honest sample fused: {g:?}");
    assert_eq!(g.received, gc.received);
    assert_eq!(notices.len(), 2, "the start and the end of the run, once each: {notices:?}");
    assert!(cor <= 1.02 * cor_clean && worst(&out) <= 1.5 * worst(&clean) + 0.01, "{cor} vs {cor_clean}");
    assert_eq!(gl.duplicate, 10, "the behaviour this guards against");
}

/// Issue 23, item 6: GNSS stamped 0.2 s after its measurement (the simulator's
/// `stamp_delay_s`), through turns. Fused as stamped, the velocity it gives is 0.2 s old: in a
/// turn metres per second off, the NIS far above its dof and the corrected error many times the
/// undelayed flight's. With `filter.gnss_velocity.delay_s: 0.2` the run equals the undelayed
/// flight closely (the same draws; the stamps differ by the rounding of + 0.2 − 0.2).
#[test]
fn a_known_gnss_delay_taken_off_its_stamps_makes_the_delayed_flight_the_undelayed_one() {
    let (undelayed, delayed) = (stamp_flight(0.0, 600.0), stamp_flight(0.2, 600.0));
    let with_delay = PipelineConfig { gnss_velocity: GnssVelocityConfig { delay_s: 0.2, ..Default::default() }, ..gnss_only() };
    let score = |f: &Flight, cfg: PipelineConfig| {
        let (out, p) = run(&f.inputs, cfg);
        let (_, v) = rms_after(&velocity_errors(f, &out), 60.0);
        let (nis, gated) = gnss_nis(&out);
        let g = status(&p, "gnss_velocity");
        (v, position_rms_after(f, &out, 60.0), nis, gated, g.fused, g.received)
    };
    let base = score(&undelayed, gnss_only());
    let raw = score(&delayed, gnss_only());
    let fixed = score(&delayed, with_delay);
    for (name, s) in [("undelayed flight", base), ("delayed, delay_s 0", raw), ("delayed, delay_s 0.2", fixed)] {
        eprintln!(
            "{name}: velocity RMS after 60 s {:.4} m/s, position RMS {:.2} m, GNSS NIS mean {:.2} (dof 2), gated {}, fused {}/{}",
            s.0, s.1, s.2, s.3, s.4, s.5
        );
    }
    assert!(raw.0 > 3.0 * fixed.0 && raw.2 > 5.0 * fixed.2, "the delay must show: {raw:?} vs {fixed:?}");
    assert!((fixed.0 - base.0).abs() <= 0.02 * base.0, "velocity {} vs undelayed {}", fixed.0, base.0);
    assert!((fixed.1 - base.1).abs() <= 0.02 * base.1 + 0.01, "position {} vs undelayed {}", fixed.1, base.1);
    assert!((fixed.2 - base.2).abs() <= 0.02 * base.2, "NIS {} vs undelayed {}", fixed.2, base.2);
    // (the delayed flight's last 2 samples are stamped past its end)
    assert_eq!((fixed.3, fixed.4, fixed.5, base.3, base.4), (0, fixed.5, base.5 - 2, 0, base.5));
}
