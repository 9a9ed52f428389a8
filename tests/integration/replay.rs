//! The pipeline shared by the node and `navc replay` (issue 4's offline half): it corrects the INS
//! against truth, re-orders within its fusion horizon, counts late and malformed inputs without
//! harm, and replays to the same bytes.

use nav_correction::aid::AidId;
use nav_correction::fusion::{DissConfig, GnssFixConfig, Input, Output, Pipeline, PipelineConfig};
use nav_correction::sim::log::Record;
use nav_correction::sim::{Scenario, Simulator};
use std::process::Command;

fn scenario(name: &str) -> String {
    format!("{}/config/scenarios/{name}.yaml", env!("CARGO_MANIFEST_DIR"))
}

/// Simulated inputs (arrival order) and the true horizontal velocity by stamp.
pub(super) fn flight(name: &str, duration_s: f64, rate_hz: f64) -> (Vec<Input>, Vec<(f64, [f64; 3])>) {
    let sc = Scenario::from_file(&scenario(name)).unwrap();
    let mut sim = Simulator::new(&sc, sc.seed, duration_s, rate_hz).unwrap();
    let (mut inputs, mut truth) = (Vec::new(), Vec::new());
    let mut sink = |r: Record| {
        if let Record::Truth { nav, .. } = &r {
            truth.push((nav.t_s, nav.vel_enu_mps));
        }
        if let Some(i @ (Input::Ins(_) | Input::GnssVelocity(_) | Input::Diss(_))) = r.input() {
            inputs.push(i);
        }
        Ok(())
    };
    while sim.step(&mut sink).unwrap() {}
    (inputs, truth)
}

fn run(inputs: &[Input], cfg: PipelineConfig) -> (Vec<Output>, Pipeline) {
    let mut p = Pipeline::new(cfg).unwrap();
    let mut out = Vec::new();
    for i in inputs {
        out.extend(p.push(i.clone()).outputs);
    }
    out.extend(p.flush().outputs);
    (out, p)
}

/// RMS horizontal velocity error of raw INS and of the corrected output after `settle_s`.
fn errors(inputs: &[Input], truth: &[(f64, [f64; 3])], out: &[Output], settle_s: f64) -> (f64, f64) {
    let tv = |t: f64| truth.iter().find(|x| (x.0 - t).abs() < 1e-9).map(|x| x.1);
    let (mut raw, mut cor, mut n) = (0.0, 0.0, 0.0);
    for o in out {
        if let Output::Corrected(c) = o {
            if c.t_s < settle_s {
                continue;
            }
            let Some(v) = tv(c.t_s) else { continue };
            let ins = inputs.iter().find_map(|i| match i {
                Input::Ins(s) if (s.t_s - c.t_s).abs() < 1e-9 => Some(s.vel_enu_mps),
                _ => None,
            });
            let ins = ins.unwrap();
            for k in 0..2 {
                raw += (ins[k] - v[k]).powi(2);
                cor += (c.vel_enu_mps[k] - v[k]).powi(2);
            }
            n += 2.0;
        }
    }
    ((raw / n).sqrt(), (cor / n).sqrt())
}

#[test]
fn pipeline_corrects_the_ins_on_the_manoeuvres_scenario() {
    let (inputs, truth) = flight("manoeuvres", 600.0, 10.0);
    let (out, p) = run(&inputs, PipelineConfig::default());
    let (raw, cor) = errors(&inputs, &truth, &out, 60.0);
    eprintln!("manoeuvres 600 s: raw INS {raw:.4} m/s, corrected {cor:.4} m/s; {:?}", p.counters());
    assert!(cor < raw / 5.0, "corrected {cor} vs raw {raw}");
    assert_eq!(p.counters().refused_steps, 0);
    assert!(out.iter().any(|o| matches!(o, Output::Estimate(e) if e.source == AidId::GnssVelocity)));
}

#[test]
fn doppler_only_corrects_and_sees_the_azimuth() {
    let (inputs, truth) = flight("doppler_only", 900.0, 10.0);
    let (out, _) = run(&inputs, PipelineConfig::default());
    let (raw, cor) = errors(&inputs, &truth, &out, 60.0);
    eprintln!("doppler_only 900 s: raw INS {raw:.4} m/s, corrected {cor:.4} m/s");
    assert!(cor < raw / 2.0, "corrected {cor} vs raw {raw}");
    let last = out.iter().rev().find_map(|o| if let Output::Estimate(e) = o { Some(e) } else { None }).unwrap();
    assert_eq!(last.source, AidId::Diss);
    assert!(last.std[4] < 2e-3, "DISS rotated by the INS heading makes psi observable: std {}", last.std[4]);
}

#[test]
fn out_of_order_within_the_window_changes_nothing_late_ones_are_counted() {
    let (inputs, _) = flight("manoeuvres", 60.0, 20.0);
    let (ordered, _) = run(&inputs, PipelineConfig::default());
    // swap neighbours: stamps 50 ms apart arrive reversed, inside the horizon
    let mut shuffled = inputs.clone();
    for k in (0..shuffled.len() - 1).step_by(7) {
        shuffled.swap(k, k + 1);
    }
    let (reordered, p) = run(&shuffled, PipelineConfig::default());
    assert!(ordered == reordered, "re-ordering inside the horizon changed the outputs");
    assert_eq!(p.counters().late, 0);
    // an INS sample 3 s older than the newest (beyond the 1 s horizon, not a time jump) is late:
    // counted, still corrected (one extra output), never seen by the estimator
    let at = 2000;
    let newest = inputs[..at].iter().filter(|i| matches!(i, Input::Ins(_))).map(|i| i.stamp_s()).fold(f64::MIN, f64::max);
    let Input::Ins(mut stale) = *inputs.iter().find(|i| matches!(i, Input::Ins(s) if s.t_s >= newest - 3.0)).unwrap() else { panic!() };
    stale.t_s += 1e-4; // not a duplicate of the one already seen
    let mut late = inputs.clone();
    late.insert(at, Input::Ins(stale));
    let (mut out_late, p) = run(&late, PipelineConfig::default());
    assert_eq!(p.counters().late, 1);
    let k = ordered.iter().zip(&out_late).position(|(a, b)| a != b).expect("the extra output");
    assert!(matches!(&out_late[k], Output::Corrected(c) if c.t_s == stale.t_s));
    out_late.remove(k);
    assert!(ordered == out_late, "a late input changed the outputs");
}

#[test]
fn malformed_inputs_are_counted_and_harmless() {
    let (inputs, _) = flight("manoeuvres", 60.0, 20.0);
    let (clean, _) = run(&inputs, PipelineConfig::default());
    let mut bad = inputs.clone();
    let mut poisoned = Vec::new();
    for (k, i) in inputs.iter().enumerate().step_by(97) {
        let mut b = *i;
        // (a stamp of its own: a copy with the original's stamp would be a duplicate, dropped as such)
        match &mut b {
            Input::Ins(s) => s.vel_enu_mps[0] = f64::NAN,
            Input::GnssVelocity(g) => {
                g.covariance_m2ps2[0] = -1.0;
                g.stamp_s += 1e-3;
            }
            Input::Diss(d) => {
                d.ground_speed_mps = f64::INFINITY;
                d.stamp_s += 1e-3;
            }
            _ => unreachable!("the flight has INS, GNSS velocity and DISS only"),
        }
        poisoned.push((k + poisoned.len() + 1, b));
    }
    for (pos, b) in &poisoned {
        bad.insert(*pos, b.clone());
    }
    let (out, p) = run(&bad, PipelineConfig::default());
    assert_eq!(p.counters().rejected_input as usize, poisoned.len());
    // the refusals are reported (notices); everything else is as without them
    assert!(out.iter().any(|o| matches!(o, Output::Notice { text, .. } if text.contains("INS sample refused: velocity.x not finite"))));
    let out: Vec<Output> = out.into_iter().filter(|o| !matches!(o, Output::Notice { .. })).collect();
    if let Some(k) = clean.iter().zip(&out).position(|(a, b)| a != b) {
        panic!("bad inputs must not touch the estimate: output {k} differs:\n{:?}\n{:?}", clean[k], out[k]);
    }
    assert_eq!(clean.len(), out.len());
}

#[test]
fn replay_writes_the_same_bytes_twice() {
    let d = std::env::temp_dir().join(format!("navc_replay_{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    let log = d.join("log.jsonl");
    let navc = env!("CARGO_BIN_EXE_navc");
    let o = Command::new(navc)
        .args(["simulate", "--scenario", &scenario("manoeuvres"), "--duration", "120", "--rate", "20", "--out"])
        .arg(&log)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let mut outs = Vec::new();
    for k in 0..2 {
        let out = d.join(format!("r{k}.jsonl"));
        let o = Command::new(navc).args(["replay", "--log"]).arg(&log).arg("--out").arg(&out).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert!(String::from_utf8_lossy(&o.stderr).contains("corrected"));
        outs.push(std::fs::read(&out).unwrap());
    }
    assert!(outs[0].len() > 10_000);
    assert_eq!(outs[0], outs[1]);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn reconfigure_switches_estimator_from_the_running_estimate_and_refuses_bad_settings() {
    use nav_correction::estimate::{EstimatorKind, JazwinskiParams};
    let jaz = |window| PipelineConfig {
        estimator: EstimatorKind::Jazwinski,
        jazwinski: JazwinskiParams { window, ..Default::default() },
        ..Default::default()
    };
    let (inputs, truth) = flight("manoeuvres", 120.0, 20.0);
    let half = inputs.len() / 2;
    let mut p = Pipeline::new(PipelineConfig::default()).unwrap();
    let mut out = Vec::new();
    for i in &inputs[..half] {
        out.extend(p.push(i.clone()).outputs);
    }
    let last_kalman = out.iter().rev().find_map(|o| if let Output::Estimate(e) = o { Some(e.clone()) } else { None }).unwrap();
    // a refused switch leaves everything as it was
    let bad = jaz(0);
    assert!(p.reconfigure(bad).is_err());
    assert_eq!(p.estimator_name(), "kalman");
    p.reconfigure(jaz(20)).unwrap();
    assert_eq!(p.estimator_name(), "jazwinski");
    let mut after = Vec::new();
    for i in &inputs[half..] {
        after.extend(p.push(i.clone()).outputs);
    }
    after.extend(p.flush().outputs);
    let first_jaz = after.iter().find_map(|o| if let Output::Estimate(e) = o { Some(e.clone()) } else { None }).unwrap();
    assert_eq!(first_jaz.estimator, "jazwinski");
    // it started from the running estimate, not from the prior: the slow states (tilts, azimuth,
    // drifts, position) carry straight over; velocity σ is nowhere near the prior's 1 m/s (the
    // velocity estimate itself moves, as Jazwinski's first q̂ comes from a single innovation)
    for k in 2..10 {
        let scale = last_kalman.std[k];
        assert!(
            (first_jaz.values[k] - last_kalman.values[k]).abs() < 0.2 * scale,
            "state {k}: {:?} vs {:?}",
            first_jaz.values,
            last_kalman.values
        );
    }
    for k in 0..2 {
        assert!(first_jaz.std[k] < 0.2, "velocity σ {} looks like a restart from the prior", first_jaz.std[k]);
    }
    // and the switch costs nothing: after it, the pipeline corrects as well as one that ran
    // Jazwinski all along (Jazwinski itself trails Kalman here: q̂ is noise-limited, docs/estimation.md)
    let (raw, cor) = errors(&inputs[half..], &truth, &after, 0.0);
    let (kal, _) = run(&inputs, PipelineConfig::default());
    let t_half = inputs[half].stamp_s();
    let kal_after: Vec<Output> = kal.into_iter().filter(|o| matches!(o, Output::Corrected(c) if c.t_s >= t_half)).collect();
    let (_, cor_kalman) = errors(&inputs[half..], &truth, &kal_after, 0.0);
    let (jz, _) = run(&inputs, jaz(20));
    let jz_after: Vec<Output> = jz.into_iter().filter(|o| matches!(o, Output::Corrected(c) if c.t_s >= t_half)).collect();
    let (_, cor_jz) = errors(&inputs[half..], &truth, &jz_after, 0.0);
    eprintln!(
        "after the switch: raw {raw:.4}, jazwinski {cor:.4}, kalman unswitched {cor_kalman:.4}, jazwinski throughout {cor_jz:.4} m/s"
    );
    assert!(
        cor < raw && cor < 1.1 * cor_jz,
        "after the switch: jazwinski {cor} vs raw {raw}, kalman {cor_kalman}, jazwinski throughout {cor_jz}"
    );
}

/// Mean live degree of `state` over estimates with stamps in [from, to).
fn mean_degree(out: &[Output], state: usize, from: f64, to: f64) -> f64 {
    let v: Vec<f64> = out
        .iter()
        .filter_map(|o| match o {
            Output::Estimate(e) if e.t_s >= from && e.t_s < to => e.report.observability.map(|d| d[state]),
            _ => None,
        })
        .collect();
    assert!(!v.is_empty(), "no estimates in [{from}, {to})");
    v.iter().sum::<f64>() / v.len() as f64
}

#[test]
fn live_azimuth_degree_rises_in_turns_and_falls_in_level_flight() {
    // GNSS velocity only: ψ then enters the velocity errors only through the horizontal
    // acceleration (with DISS rotated by the heading it is observable all the time)
    let (inputs, _) = flight("manoeuvres", 900.0, 10.0);
    let cfg = PipelineConfig { diss: DissConfig { enabled: false, ..Default::default() }, ..Default::default() };
    let (out, _) = run(&inputs, cfg);
    const PSI: usize = 4;
    let level = mean_degree(&out, PSI, 300.0, 600.0);
    let turn = mean_degree(&out, PSI, 630.0, 720.0);
    let after = mean_degree(&out, PSI, 840.0, 900.0);
    eprintln!("live ψ degree: level flight {level:.3}, 30° banked turn {turn:.3}, 2 min after the turn {after:.3}");
    assert!(level < 0.05 && turn > 0.9 && after < 0.1, "level {level}, turn {turn}, after {after}");
    // the velocity errors are measured directly: always near 1
    assert!(mean_degree(&out, 0, 300.0, 900.0) > 0.99);
}

#[test]
fn freezing_weakly_observable_states_reports_them_and_keeps_correcting() {
    let (inputs, truth) = flight("manoeuvres", 900.0, 10.0);
    let base = PipelineConfig { diss: DissConfig { enabled: false, ..Default::default() }, ..Default::default() };
    let (free, _) = run(&inputs, base.clone());
    let (out, p) = run(&inputs, PipelineConfig { freeze_below_degree: 0.5, ..base });
    assert_eq!(p.counters().refused_steps, 0);
    const PSI: usize = 4;
    let frozen_at = |t0: f64, t1: f64| {
        out.iter()
            .filter_map(|o| match o {
                Output::Estimate(e) if e.t_s >= t0 && e.t_s < t1 => Some(e.report.frozen[PSI]),
                _ => None,
            })
            .collect::<Vec<bool>>()
    };
    assert!(frozen_at(300.0, 600.0).iter().all(|&f| f), "ψ is frozen in level flight");
    assert!(frozen_at(630.0, 720.0).iter().all(|&f| !f), "and free in the turn");
    // a frozen state's estimate is not moved by the update: between two level-flight updates ψ
    // changes only through the dynamics, far less than without freezing
    let psi_track = |o: &[Output]| {
        o.iter()
            .filter_map(|x| match x {
                Output::Estimate(e) if e.t_s >= 300.0 && e.t_s < 600.0 => Some(e.values[PSI]),
                _ => None,
            })
            .collect::<Vec<f64>>()
    };
    let wander = |v: &[f64]| v.windows(2).map(|w| (w[1] - w[0]).abs()).sum::<f64>();
    let (w_frozen, w_free) = (wander(&psi_track(&out)), wander(&psi_track(&free)));
    assert!(w_frozen < 0.2 * w_free, "ψ moved {w_frozen} frozen vs {w_free} free");
    let (raw, cor) = errors(&inputs, &truth, &out, 60.0);
    assert!(cor < raw / 5.0, "with freezing: corrected {cor} vs raw {raw}");
    // no degree, no freezing: refused as a setting
    assert!(Pipeline::new(PipelineConfig { freeze_below_degree: 0.5, observability_window_s: 0.0, ..Default::default() }).is_err());
}

#[test]
fn gnss_fixes_correct_the_position_errors_velocity_aiding_leaves_to_drift() {
    let sc = Scenario::from_file(&scenario("manoeuvres")).unwrap();
    let mut sim = Simulator::new(&sc, sc.seed, 900.0, 10.0).unwrap();
    let (mut inputs, mut truth) = (Vec::new(), Vec::new());
    let mut sink = |r: Record| {
        if let Record::Truth { nav, .. } = &r {
            truth.push((nav.t_s, nav.lat_rad, nav.lon_rad));
        }
        if let Some(i @ (Input::Ins(_) | Input::GnssVelocity(_) | Input::Diss(_) | Input::GnssFix(_))) = r.input() {
            inputs.push(i);
        }
        Ok(())
    };
    while sim.step(&mut sink).unwrap() {}
    let r = 6.371e6;
    let pos_rms = |out: &[Output], raw: bool| {
        let (mut s, mut n) = (0.0, 0.0);
        for o in out {
            if let Output::Corrected(c) = o {
                if c.t_s < 300.0 {
                    continue;
                }
                let Some(t) = truth.iter().find(|t| (t.0 - c.t_s).abs() < 1e-9) else { continue };
                let (lat, lon) = if raw {
                    let i = inputs.iter().find_map(|i| match i {
                        Input::Ins(s) if (s.t_s - c.t_s).abs() < 1e-9 => Some((s.lat_rad, s.lon_rad)),
                        _ => None,
                    });
                    i.unwrap()
                } else {
                    (c.lat_rad, c.lon_rad)
                };
                s += ((lat - t.1) * r).powi(2) + ((lon - t.2) * r * t.1.cos()).powi(2);
                n += 1.0;
            }
        }
        (s / n).sqrt()
    };
    let (without, _) = run(&inputs, PipelineConfig::default());
    let (with, p) = run(&inputs, PipelineConfig { gnss_fix: GnssFixConfig { enabled: true, ..Default::default() }, ..Default::default() });
    let (raw, cor_vel_only, cor_fix) = (pos_rms(&without, true), pos_rms(&without, false), pos_rms(&with, false));
    eprintln!("horizontal position RMS after 300 s: raw INS {raw:.1} m, velocity aiding {cor_vel_only:.1} m, + GNSS fixes {cor_fix:.2} m");
    assert_eq!(p.counters().refused_steps, 0);
    // 2 m fixes at 1 Hz: the corrected position is at the metre level
    assert!(cor_fix < 3.0 && cor_fix < 0.5 * cor_vel_only && cor_vel_only < 0.1 * raw, "{raw} {cor_vel_only} {cor_fix}");
    assert!(with.iter().any(|o| matches!(o, Output::Estimate(e) if e.source == AidId::GnssFix)));
    // a fix with an unknown covariance is refused and counted, the estimate untouched
    let mut bad = inputs.clone();
    let k = bad.iter().position(|i| matches!(i, Input::GnssFix(_))).unwrap();
    if let Input::GnssFix(f) = &mut bad[k] {
        f.position_covariance_m2 = [0.0; 9];
    }
    let (_, pb) = run(&bad, PipelineConfig { gnss_fix: GnssFixConfig { enabled: true, ..Default::default() }, ..Default::default() });
    assert_eq!(pb.counters().rejected_input, 1);
}

/// Regression (issue 22): `navc replay --out /dev/null` wrote `/dev/null.partial` and renamed it
/// over the device. A special file (here a FIFO, read by a thread) is written directly and stays
/// what it was.
#[test]
fn replay_to_a_device_or_pipe_writes_it_directly_and_leaves_it_in_place() {
    use std::os::unix::fs::FileTypeExt;
    let d = std::env::temp_dir().join(format!("navc_replay_fifo_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    let (log, fifo) = (d.join("f.jsonl"), d.join("out.fifo"));
    let navc = env!("CARGO_BIN_EXE_navc");
    let sim =
        Command::new(navc).args(["simulate", "--scenario", &scenario("cruise"), "--duration", "20", "--out"]).arg(&log).output().unwrap();
    assert!(sim.status.success(), "{}", String::from_utf8_lossy(&sim.stderr));
    assert!(Command::new("mkfifo").arg(&fifo).status().unwrap().success());
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || std::fs::read(&fifo).unwrap().len())
    };
    let o = Command::new(navc).args(["replay", "--log"]).arg(&log).arg("--out").arg(&fifo).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(reader.join().unwrap() > 1000, "the outputs went through the pipe");
    assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo(), "still a FIFO, not replaced by a file");
    assert!(!d.join("out.partial").exists());
    std::fs::remove_dir_all(&d).unwrap();
}
