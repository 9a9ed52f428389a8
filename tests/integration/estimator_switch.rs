//! Issue 23, items 1 and 5, offline: an estimator switch while running hands the running estimate
//! over (the error through a burst of switches stays at the level of a run without them), a
//! source switched off and on follows the mode machine without a rebuild, and a reset restarts
//! the estimate from the prior without losing an input.

use super::common::{errors, fly, rms, Flight};
use nav_correction::aid::AidId;
use nav_correction::estimate::EstimatorKind;
use nav_correction::fusion::{GnssVelocityConfig, Mode, Output, Pipeline, PipelineConfig};
use nav_correction::sim::Scenario;

const KINDS: [EstimatorKind; 4] = [EstimatorKind::Kalman, EstimatorKind::Adaptive, EstimatorKind::Jazwinski, EstimatorKind::Bank];

fn manoeuvres(duration_s: f64) -> Flight {
    let sc = Scenario::from_file(&format!("{}/config/scenarios/manoeuvres.yaml", env!("CARGO_MANIFEST_DIR"))).unwrap();
    fly(&sc, duration_s, 50.0)
}

/// The flight through a pipeline that applies `change(k, pipeline)` before the first input
/// stamped at or after `at[k]`; the outputs and the pipeline.
fn run_with(f: &Flight, cfg: PipelineConfig, at: &[f64], mut change: impl FnMut(usize, &mut Pipeline)) -> (Vec<Output>, Pipeline) {
    let mut p = Pipeline::new(cfg).unwrap();
    let (mut out, mut next) = (Vec::new(), 0);
    for i in &f.inputs {
        while next < at.len() && i.stamp_s() >= at[next] {
            change(next, &mut p);
            next += 1;
        }
        out.extend(p.push(*i).outputs);
    }
    out.extend(p.flush().outputs);
    (out, p)
}

/// Issue 23 (regression): kalman → adaptive → jazwinski → bank once a second, then 40 switches
/// 50 ms apart. Before the hand-over the bank was sized from the running (converged) covariance
/// and gated honest GNSS samples (24 here; RMS 0.010 m/s against 0.0056 during the sequence).
#[test]
fn a_burst_of_estimator_switches_keeps_the_error_of_a_run_without_switches() {
    let f = manoeuvres(100.0);
    let mut at: Vec<f64> = (0..8).map(|k| 60.0 + k as f64).collect();
    at.extend((0..40).map(|k| 70.0 + 0.05 * k as f64));
    let (control, pc) = run_with(&f, PipelineConfig::default(), &[], |_, _| {});
    let (switched, ps) = run_with(&f, PipelineConfig::default(), &at, |k, p| {
        let cfg = PipelineConfig { estimator: KINDS[(k + 1) % 4], ..p.config().clone() };
        p.reconfigure(cfg).unwrap();
    });
    assert_eq!(ps.counters().reconfigurations, 48);
    let (ec, es) = (errors(&f, &control), errors(&f, &switched));
    let spans = [("once a second", 60.0, 68.0), ("the burst", 70.0, 72.0), ("15 s after", 72.0, 87.0), ("to the end", 87.0, 100.0)];
    for (what, a, b) in spans {
        let (c, s) = (rms(&ec, a, b), rms(&es, a, b));
        eprintln!("{what} ({a}–{b} s): switched {s:.4} m/s, control {c:.4} m/s");
        assert!(s <= 1.2 * c + 5e-4, "{what}: switched {s} vs control {c}");
    }
    let gated = |p: &Pipeline| p.aid_status(AidId::GnssVelocity).rejected_gate;
    eprintln!("GNSS velocity gated: switched {}, control {}", gated(&ps), gated(&pc));
    assert!(gated(&ps) <= gated(&pc) + 1, "honest samples gated: {} vs {}", gated(&ps), gated(&pc));
}

/// Issue 23: `filter.<source>.enabled` switches a source without rebuilding anything — the
/// estimators keep what they learnt (here the bank's grid) — and the mode machine follows.
#[test]
fn switching_a_source_off_and_on_follows_the_mode_without_a_rebuild() {
    let f = manoeuvres(60.0);
    let cfg = PipelineConfig { estimator: EstimatorKind::Bank, ..Default::default() };
    let gnss =
        |on: bool, c: &PipelineConfig| PipelineConfig { gnss_velocity: GnssVelocityConfig { enabled: on, ..c.gnss_velocity }, ..c.clone() };
    let mut modes = Vec::new();
    let mut before = None;
    // off and at once on again: nothing rebuilt, so the flight goes on bit for bit as without it
    let (plain, _) = run_with(&f, cfg.clone(), &[], |_, _| {});
    let (toggled, _) = run_with(&f, cfg.clone(), &[20.0], |_, p| {
        p.reconfigure(gnss(false, p.config())).unwrap();
        p.reconfigure(gnss(true, p.config())).unwrap();
    });
    let json = |o: &[Output]| serde_json::to_string(o).unwrap(); // NaN-safe: NaN != NaN
    assert!(json(&plain) == json(&toggled), "a toggle changed the outputs: something was rebuilt");
    let (out, p) = run_with(&f, cfg, &[30.0, 40.0], |k, p| {
        modes.push(p.mode());
        if k == 0 {
            before = Some(p.estimate().clone());
        }
        p.reconfigure(gnss(k == 1, p.config())).unwrap();
        if k == 0 {
            // nothing was rebuilt: the next step starts from the very same estimate and estimator
            assert_eq!(Some(p.estimate()), before.as_ref());
        }
    });
    let mode_at = |t: f64| {
        out.iter()
            .rev()
            .filter_map(|o| if let Output::Estimate(e) = o { Some((e.t_s, e.mode)) } else { None })
            .find(|(s, _)| *s <= t)
            .map(|x| x.1)
    };
    assert_eq!(modes, [Mode::GnssDiss, Mode::Diss]);
    assert_eq!(mode_at(39.0), Some(Mode::Diss));
    assert_eq!(mode_at(59.0), Some(Mode::GnssDiss));
    let st = p.aid_status(AidId::GnssVelocity);
    assert!(st.enabled && st.refused == 0);
    let e = errors(&f, &out);
    eprintln!(
        "GNSS off 30–40 s: error 25–30 {:.4}, 32–40 {:.4}, 45–60 {:.4} m/s",
        rms(&e, 25.0, 30.0),
        rms(&e, 32.0, 40.0),
        rms(&e, 45.0, 60.0)
    );
    assert!(rms(&e, 45.0, 60.0) < 0.05);
}

/// Issue 23: a reset restarts the estimate from the configured prior at the horizon — counted,
/// announced — keeps every queued input, and the estimate converges again.
#[test]
fn a_reset_restarts_the_estimate_from_the_prior_and_loses_no_input() {
    let f = manoeuvres(60.0);
    let mut notice = String::new();
    let mut sd_after = 0.0;
    let (out, p) = run_with(&f, PipelineConfig::default(), &[30.0], |_, p| {
        let accepted = p.counters().accepted;
        let step = p.reset_estimate().unwrap();
        notice = step.outputs.iter().find_map(|o| if let Output::Notice { text, .. } = o { Some(text.clone()) } else { None }).unwrap();
        sd_after = p.estimate().p[(0, 0)].sqrt();
        assert_eq!(p.counters().accepted, accepted);
    });
    assert_eq!(p.counters().requested_resets, 1);
    assert_eq!(p.counters().resets, 0, "not a time-base restart");
    assert!(notice.contains("reset on request") && notice.contains("prior"), "{notice}");
    assert_eq!(sd_after, 1.0, "velocity σ back at the configured prior");
    let corrected = |o: &[Output]| o.iter().filter(|o| matches!(o, Output::Corrected(_))).count();
    assert_eq!(corrected(&out), corrected(&run_with(&f, PipelineConfig::default(), &[], |_, _| {}).0));
    let e = errors(&f, &out);
    eprintln!(
        "reset at 30 s: error 25–30 {:.4}, 30–32 {:.4}, 45–60 {:.4} m/s",
        rms(&e, 25.0, 30.0),
        rms(&e, 30.0, 32.0),
        rms(&e, 45.0, 60.0)
    );
    assert!(rms(&e, 45.0, 60.0) < 0.02);
}
