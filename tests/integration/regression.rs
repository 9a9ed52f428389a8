//! Tests of past bugs, one per bug, each with the issue it was found in (ripgrep's
//! `tests/regression.rs`). A test that specifies a feature belongs with the feature's module;
//! this module holds what once went wrong, so that it stays fixed. The history is in the docs the
//! tests name and in docs/testing.md.

use nav_correction::analysis::lqr::solve_care;
use nav_correction::fusion::compensation::Apply;
use nav_correction::fusion::{Input, InputKind, Output, Pipeline, PipelineConfig};

use super::analysis_lqr::m;
use super::autonomous::{builtin, ins_only_with};
use super::common::{fly, rejected, run, run_judged};
use super::replay::flight;

// See issue 4.
/// Wall-clock (epoch, ~1.8e9 s) stamps work like simulation time: the estimator's clock starts at
/// the first INS stamp, not at 0, so the first step is not beyond the maximum step and no update
/// is refused.
#[test]
fn wall_clock_stamps_work_like_sim_time() {
    let (inputs, _) = flight("manoeuvres", 30.0, 20.0);
    let epoch = 1.8e9;
    let shifted: Vec<Input> = inputs
        .iter()
        .map(|i| match i.clone() {
            Input::Ins(mut s) => {
                s.t_s += epoch;
                Input::Ins(s)
            }
            Input::GnssVelocity(mut g) => {
                g.stamp_s += epoch;
                Input::GnssVelocity(g)
            }
            Input::Diss(mut d) => {
                d.stamp_s += epoch;
                Input::Diss(d)
            }
            other => other,
        })
        .collect();
    let (a, pa) = run(&inputs, PipelineConfig::default());
    let (b, pb) = run(&shifted, PipelineConfig::default());
    assert_eq!(pb.counters().refused_steps, 0);
    let est = |o: &[Output]| o.iter().filter_map(|x| if let Output::Estimate(e) = x { Some(e.values) } else { None }).collect::<Vec<_>>();
    let (ea, eb) = (est(&a), est(&b));
    // at 1.8e9 s a stamp keeps ~2e-7 s of resolution, so an aid stamped with an INS sample may tie
    // differently: one update more or less, the same estimate
    assert!(!eb.is_empty() && ea.len().abs_diff(eb.len()) <= 1, "{} vs {}", ea.len(), eb.len());
    assert_eq!(pa.counters().late, pb.counters().late);
    let (x, y) = (ea.last().unwrap(), eb.last().unwrap());
    for k in 0..2 {
        assert!((x[k] - y[k]).abs() < 2e-3, "{x:?} vs {y:?}");
    }
}

/// Reorder a flight's inputs so that every precession sample stamped up to `lead` INS periods
/// after an INS sample arrives before it (`lead` < 0: that many periods after it instead).
fn precession_shifted(inputs: &[Input], lead: i32) -> Vec<Input> {
    let ins: Vec<f64> = inputs.iter().filter_map(|i| if let Input::Ins(s) = i { Some(s.t_s) } else { None }).collect();
    let dt = ins[1] - ins[0];
    let (prec, rest): (Vec<Input>, Vec<Input>) = inputs.iter().partition(|i| matches!(i, Input::Precession(_)));
    let mut out = Vec::with_capacity(inputs.len());
    let mut p = prec.iter().peekable();
    for i in rest {
        if let Input::Ins(s) = i {
            while let Some(Input::Precession(q)) = p.peek() {
                if q.t_s > s.t_s + f64::from(lead) * dt + 1e-9 {
                    break;
                }
                out.push(*p.next().unwrap());
            }
        }
        out.push(i);
    }
    out.extend(p.copied());
    out
}

// See issues 12 and 22.
/// Precession angles that arrive before the INS of their time (as DDS may deliver them: another
/// topic, another writer) are held until the INS reaches them, so the output is the log order's
/// exactly — the compensation on `vibration` and the autonomous mode on `autonomous`, for any
/// lead; and since issue 22, for any lag within the fusion horizon too. A lag beyond the horizon
/// cannot be undone (an output already published cannot wait): it does change the output.
#[test]
fn precession_angles_ahead_of_the_ins_give_the_log_order_output() {
    let vib = builtin("vibration");
    let flights = [
        ("vibration", fly(&vib, 120.0, 50.0), ins_only_with(&vib, true, Apply::Output)),
        ("vibration filter_input", fly(&vib, 120.0, 50.0), ins_only_with(&vib, true, Apply::FilterInput)),
        ("autonomous", fly(&builtin("autonomous"), 300.0, 10.0), PipelineConfig::default()),
    ];
    for (name, f, cfg) in flights {
        let (base, _, pb) = run_judged(&f.inputs, cfg.clone());
        let statuses = |p: &Pipeline| p.aid_statuses().map(|s| format!("{s:?}")).collect::<Vec<_>>();
        for lead in [0, 1, 7, 40] {
            let (out, verdicts, p) = run_judged(&precession_shifted(&f.inputs, lead), cfg.clone());
            assert_eq!(out.len(), base.len(), "{name}, lead {lead}");
            let first = out.iter().zip(&base).position(|(a, b)| a != b);
            assert!(first.is_none(), "{name}, lead {lead}: first difference at output {first:?}: {:?}", first.map(|k| &out[k]));
            assert_eq!(statuses(&p), statuses(&pb), "{name}, lead {lead}");
            assert_eq!(
                (p.counters(), p.precession_held(), rejected(&verdicts, InputKind::Precession)),
                (pb.counters(), 0, 0),
                "{name}, lead {lead}"
            );
        }
        // issue 22: behind the INS by less than the fusion horizon, the output is the log
        // order's too (the compensation takes each sample with the flight of its own stamp, and
        // corrects an INS sample from the state of its horizon), so a node fed by DDS in any
        // interleaving and a replay agree bit for bit
        for lag in [1, 3, 9] {
            let (late, _) = run(&precession_shifted(&f.inputs, -lag), cfg.clone());
            let first = late.iter().zip(&base).position(|(a, b)| a != b);
            assert!(late.len() == base.len() && first.is_none(), "{name}, lag {lag}: first difference at output {first:?}");
        }
        // beyond the horizon a lag cannot be undone (an output already published cannot wait)
        let (late, _) = run(&precession_shifted(&f.inputs, -60), cfg.clone());
        assert_ne!(
            late, base,
            "{name}: a lag of 60 samples (beyond the 1 s horizon) left the output unchanged: the test would not see an ordering bug"
        );
    }
}

/// A stamp as the node sees it: through builtin_interfaces/Time (whole nanoseconds), by the
/// arithmetic of `wire::msg::Time::from_secs_f64` and `as_secs_f64`.
fn wire_stamp(t: f64) -> f64 {
    let sec = t.floor();
    let ns = ((t - sec) * 1e9).round();
    let (sec, ns) = if ns >= 1e9 { (sec + 1.0, ns - 1e9) } else { (sec, ns) };
    sec + ns * 1e-9
}

fn on_the_wire(inputs: &[Input]) -> Vec<Input> {
    inputs
        .iter()
        .map(|i| {
            let mut i = *i;
            match &mut i {
                Input::Ins(s) => s.t_s = wire_stamp(s.t_s),
                Input::GnssVelocity(s) => s.stamp_s = wire_stamp(s.stamp_s),
                Input::Diss(s) => s.stamp_s = wire_stamp(s.stamp_s),
                Input::GnssFix(s) => s.stamp_s = wire_stamp(s.stamp_s),
                Input::Precession(s) => s.t_s = wire_stamp(s.t_s),
            }
            i
        })
        .collect()
}

// See issues 12 and 22.
/// The node (nanosecond stamps) and `navc replay` (the log's float seconds) take the same
/// decisions: the same outputs in the same order, the same modes at the same INS samples, and
/// corrected navigation equal to rounding. Stamps within `STAMP_TOL_S` are one instant; compared
/// exactly, the horizon can release a tie one INS sample apart in the two, and an aid a few ulps
/// before an INS stamp takes the next INS's solution.
#[test]
fn nanosecond_stamps_give_the_replay_output() {
    for (name, d, rate) in [("autonomous", 300.0, 20.0), ("gnss_outage", 400.0, 20.0), ("manoeuvres", 300.0, 50.0)] {
        let mut sc = builtin(name);
        if name == "gnss_outage" {
            // the outage early, so that both switches fall within the flight
            let gap = nav_correction::sim::sensors::Interval { start_s: 100.0, end_s: 250.0 };
            sc.sensors.gnss_velocity.outages = vec![gap];
            sc.sensors.gnss_fix.outages = vec![gap];
        }
        let f = fly(&sc, d, rate);
        let (a, _) = run(&f.inputs, PipelineConfig::default());
        let (b, _) = run(&on_the_wire(&f.inputs), PipelineConfig::default());
        assert_eq!(a.len(), b.len(), "{name}: output counts");
        let (mut worst_m, mut worst_mps, mut modes) = (0.0f64, 0.0f64, 0);
        for (k, (x, y)) in a.iter().zip(&b).enumerate() {
            assert_eq!(std::mem::discriminant(x), std::mem::discriminant(y), "{name}: output {k}: {x:?} vs {y:?}");
            match (x, y) {
                (Output::Corrected(x), Output::Corrected(y)) => {
                    let r = nav_correction::model::EARTH_RADIUS_M;
                    worst_m = worst_m.max((x.lat_rad - y.lat_rad).abs() * r).max((x.lon_rad - y.lon_rad).abs() * r);
                    worst_mps = worst_mps.max((x.vel_enu_mps[0] - y.vel_enu_mps[0]).abs()).max((x.vel_enu_mps[1] - y.vel_enu_mps[1]).abs());
                    assert_eq!(x.mode, y.mode, "{name}: output {k} at {} s", x.t_s);
                }
                (Output::Mode { t_s: s, mode: m, .. }, Output::Mode { t_s: u, mode: n, .. }) => {
                    modes += 1;
                    assert!(m == n && (s - u).abs() < 1e-6, "{name}: mode {m:?} at {s} vs {n:?} at {u}");
                }
                _ => {}
            }
        }
        eprintln!("{name}: {} outputs, {modes} mode changes alike; corrected differs by ≤ {worst_m:.2e} m, {worst_mps:.2e} m/s", a.len());
        // measured: ≤ 1.4e-7 m and 3.2e-10 m/s (gnss_outage, autonomous)
        assert!(worst_m < 1e-5 && worst_mps < 1e-8, "{name}: {worst_m} m, {worst_mps} m/s");
    }
}

// See issues 12 and 22.
/// A nearly uncontrollable unstable mode (a = 1, b = ε): Γ = (a + √(a² + b²q/r))·r/b² ≈ 2/ε² is
/// huge, the regime where a flat residual bound is too tight. The solver matches the closed form
/// to ~1e-12 relative at ε = 1e-5 (Γ = 2e10) and its residual stays under the floor
/// 10·eps·‖Γ‖/‖Q‖ the property test uses.
#[test]
fn nearly_uncontrollable_care_matches_the_closed_form() {
    for eps_b in [1e-2, 1e-3, 1e-4, 1e-5] {
        let (a, b, q, r) = (m(1, 1, &[1.0]), m(1, 1, &[eps_b]), m(1, 1, &[1.0]), m(1, 1, &[1.0]));
        let exact = (1.0 + (1.0 + eps_b * eps_b).sqrt()) / (eps_b * eps_b);
        let c = solve_care(&a, &b, &q, &r).unwrap();
        let rel = (c.gamma[(0, 0)] - exact).abs() / exact;
        assert!(rel < 1e-10, "ε = {eps_b}: Γ = {} vs {exact} (rel {rel:.2e})", c.gamma[(0, 0)]);
        let floor = 10.0 * f64::EPSILON * c.gamma.norm() / q.norm();
        assert!(c.residual_rel <= floor.max(1e-12), "ε = {eps_b}: residual {} > {floor}", c.residual_rel);
        assert!((c.closed_loop_eigenvalues[0].re + (1.0 + eps_b * eps_b).sqrt()).abs() < 1e-6);
    }
}
