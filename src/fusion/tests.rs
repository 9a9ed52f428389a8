//! The orchestrator's routing: what each input gets back as its verdict.

use super::*;
use crate::measure::{DissSample, GnssVelocitySample, PrecessionSample};

fn ins(t_s: f64) -> Input {
    let level = crate::measure::test_ins(t_s);
    Input::Ins(InsSample { lat_rad: 0.95, lon_rad: 0.65, alt_m: 5000.0, vel_enu_mps: [200.0, 20.0, 0.0], yaw_rad: 1.47, ..level })
}

fn gnss(stamp_s: f64) -> Input {
    Input::GnssVelocity(GnssVelocitySample {
        stamp_s,
        vel_enu_mps: [200.1, 19.9, 0.0],
        covariance_m2ps2: [0.01, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.01],
    })
}

fn outcomes(step: &Step, kind: InputKind) -> Vec<Outcome> {
    step.verdicts.iter().filter(|v| v.input == kind).map(|v| v.outcome.clone()).collect()
}

/// 10 s of 20 Hz INS with 1 Hz GNSS velocity.
fn flown() -> Pipeline {
    let mut p = Pipeline::new(PipelineConfig::default()).unwrap();
    for k in 0..=200 {
        let t = k as f64 * 0.05;
        p.push(ins(t));
        if k % 20 == 0 {
            p.push(gnss(t));
        }
    }
    p
}

#[test]
fn every_input_gets_a_verdict_and_the_counters_follow_them() {
    let mut p = Pipeline::new(PipelineConfig::default()).unwrap();
    let first = p.push(ins(0.0));
    assert_eq!(outcomes(&first, InputKind::Ins), [Outcome::Accepted]);
    assert!(matches!(first.outputs[..], [Output::Corrected(_)]), "corrected on arrival");
    assert_eq!(outcomes(&p.push(gnss(0.0)), InputKind::GnssVelocity), [Outcome::Accepted]);
    assert_eq!(outcomes(&p.push(gnss(0.0)), InputKind::GnssVelocity), [Outcome::Duplicate]);
    assert_eq!(outcomes(&p.push(ins(0.0)), InputKind::Ins), [Outcome::Duplicate]);
    assert_eq!(p.counters().accepted, 2);
    assert_eq!(p.counters().duplicates, 2);
}

#[test]
fn an_aid_older_than_the_horizon_is_late_and_named_once_in_a_notice() {
    let mut p = flown();
    let late = p.push(gnss(5.5));
    assert_eq!(outcomes(&late, InputKind::GnssVelocity), [Outcome::Late]);
    assert!(late.outputs.iter().any(|o| matches!(o, Output::Notice { text, .. } if text.contains("max_latency_s"))));
    let again = p.push(gnss(5.6));
    assert_eq!(outcomes(&again, InputKind::GnssVelocity), [Outcome::Late]);
    assert!(again.outputs.is_empty(), "the notice is given once per source");
    assert_eq!(p.aid_status(AidId::GnssVelocity).late, 2);
}

#[test]
fn invalid_and_off_base_inputs_are_refused_with_their_reason() {
    let mut p = flown();
    let mut bad = ins(10.05);
    if let Input::Ins(s) = &mut bad {
        s.lat_rad = f64::NAN;
    }
    let step = p.push(bad);
    assert!(
        matches!(&outcomes(&step, InputKind::Ins)[..], [Outcome::Invalid(w)] if w.to_string().contains("latitude")),
        "{:?}",
        step.verdicts
    );
    assert!(step.outputs.iter().all(|o| !matches!(o, Output::Corrected(_))), "never corrected");
    assert_eq!(outcomes(&p.push(gnss(9999.0)), InputKind::GnssVelocity), [Outcome::TimeOutlier]);
    let mut nan = gnss(10.0);
    if let Input::GnssVelocity(g) = &mut nan {
        g.vel_enu_mps[0] = f64::NAN;
    }
    assert!(matches!(&outcomes(&p.push(nan), InputKind::GnssVelocity)[..], [Outcome::Invalid(_)]));
    let st = p.aid_status(AidId::GnssVelocity);
    assert_eq!((st.rejected_invalid, p.counters().time_outliers, p.counters().rejected_input), (2, 1, 2));
}

#[test]
fn a_disabled_source_refuses_and_its_status_counts_it() {
    let cfg = PipelineConfig { diss: DissConfig { enabled: false, ..Default::default() }, ..Default::default() };
    let mut p = Pipeline::new(cfg).unwrap();
    p.push(ins(0.0));
    let d = Input::Diss(DissSample {
        stamp_s: 0.0,
        ground_speed_mps: 201.0,
        drift_angle_rad: 0.1,
        speed_std_mps: 0.1,
        drift_angle_std_rad: 1e-3,
    });
    assert_eq!(outcomes(&p.push(d), InputKind::Diss), [Outcome::Disabled]);
    let st = p.aid_status(AidId::Diss);
    assert_eq!((st.received, st.last_rejection.clone()), (1, Some(Rejection::Disabled)));
}

#[test]
fn precession_angles_ahead_of_the_ins_are_held_then_judged_when_it_reaches_them() {
    let mut p = flown();
    let held = p.push(Input::Precession(PrecessionSample { t_s: 10.2, angles_rad: [0.0; 3] }));
    assert_eq!(outcomes(&held, InputKind::Precession), [Outcome::Held]);
    assert_eq!(p.precession_held(), 1);
    let released = p.push(ins(10.25));
    assert_eq!(outcomes(&released, InputKind::Precession), [Outcome::Formed]);
    assert_eq!(p.precession_held(), 0);
}

#[test]
fn a_confirmed_new_time_base_restarts_the_estimator_and_keeps_the_counts() {
    let mut p = flown();
    let fused = p.aid_status(AidId::GnssVelocity).fused;
    assert!(fused > 0);
    let mut steps = Vec::new();
    for k in 0..PipelineConfig::default().time_jump_confirm_samples {
        steps.push(p.push(ins(1.0e5 + k as f64 * 0.05)));
    }
    assert_eq!(outcomes(&steps[0], InputKind::Ins), [Outcome::Held]);
    let last = steps.last().unwrap();
    assert!(last.outputs.iter().any(|o| matches!(o, Output::Reset { .. })));
    assert_eq!(p.counters().resets, 1);
    assert_eq!(p.aid_status(AidId::GnssVelocity).fused, fused, "cumulative counts survive the restart");
    assert_eq!(p.aid_status(AidId::GnssVelocity).last_fused_s, f64::NEG_INFINITY, "old-base stamps do not");
    assert_eq!(p.mode(), Mode::InsOnly);
}

#[test]
fn the_mode_follows_fused_gnss_and_gives_its_reason_typed() {
    let p = flown();
    assert_eq!(p.mode(), Mode::Gnss);
    assert_eq!(*p.mode_reason().0, ModeReason::Fused { gnss: true, diss: false });
    assert_eq!(p.mode_reason().0.to_string(), "GNSS velocity fused");
}

#[test]
fn a_shared_bank_estimator_s_overload_window_is_fed_by_the_gnss_velocity() {
    // regression (issue 20 review): the bank shares one estimator among the sources, and no slot
    // fed its overload observer, so `bank.overload_window` never saw a manoeuvre
    let bank = crate::estimate::BankParams { overload_window: Some(Default::default()), ..Default::default() };
    let cfg = PipelineConfig { estimator: crate::estimate::EstimatorKind::Bank, bank, ..Default::default() };
    let mut p = Pipeline::new(cfg).unwrap();
    let mut overload = Vec::new();
    for k in 0..=400 {
        let t = k as f64 * 0.05;
        p.push(ins(t));
        if k % 20 == 0 {
            // a 3 g level turn seen by GNSS: 200 m/s, turn rate g·√8 / 200
            let w = 9.81 * 8f64.sqrt() / 200.0;
            let g = GnssVelocitySample {
                stamp_s: t,
                vel_enu_mps: [200.0 * (w * t).cos(), 200.0 * (w * t).sin(), 0.0],
                covariance_m2ps2: [0.01, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.01],
            };
            for o in p.push(Input::GnssVelocity(g)).outputs {
                if let Output::Estimate(e) = o {
                    overload.extend(e.report.overload);
                }
            }
        }
    }
    for o in p.flush().outputs {
        if let Output::Estimate(e) = o {
            overload.extend(e.report.overload);
        }
    }
    assert!(overload.iter().any(|n| *n > 2.0), "the load factor never left 1: {overload:?}");
}
