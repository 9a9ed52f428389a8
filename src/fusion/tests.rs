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

/// Texts of the notices of a run of steps.
fn notices(steps: &[Step]) -> Vec<(Level, String)> {
    steps
        .iter()
        .flat_map(|s| &s.outputs)
        .filter_map(|o| if let Output::Notice { level, text, .. } = o { Some((*level, text.clone())) } else { None })
        .collect()
}

/// 20 Hz INS over [0, 40) s with 5 Hz GNSS; the 10 GNSS samples measured from t = 10 s are
/// stamped `lead` INS periods (of 0.05 s) ahead — exactly the stamps the honest samples measured
/// then carry — the rest honestly. The steps and the pipeline after its flush.
fn gnss_ahead_flight(cfg: PipelineConfig, lead: usize) -> (Vec<Step>, Pipeline) {
    let mut p = Pipeline::new(cfg).unwrap();
    let mut steps = Vec::new();
    let t_of = |k: usize| k as f64 * 0.05;
    for k in 0..800 {
        steps.push(p.push(ins(t_of(k))));
        if k % 4 == 0 {
            let ahead = (200..240).contains(&k);
            steps.push(p.push(gnss(t_of(if ahead { k + lead } else { k }))));
        }
    }
    steps.push(p.flush());
    (steps, p)
}

#[test]
fn gnss_stamped_5s_ahead_is_held_out_as_clock_ahead_and_every_honest_sample_after_it_is_fused() {
    let (steps, p) = gnss_ahead_flight(PipelineConfig::default(), 100);
    let verdicts: Vec<Outcome> = steps.iter().flat_map(|s| outcomes(s, InputKind::GnssVelocity)).collect();
    assert_eq!(verdicts.iter().filter(|o| **o == Outcome::ClockAhead).count(), 10);
    let st = p.aid_status(AidId::GnssVelocity);
    // 200 samples sent, 10 of them ahead: the 190 honest ones all fused, none a duplicate
    assert_eq!((st.received, st.clock_ahead, st.duplicate, st.fused, st.late), (200, 10, 0, 190, 0), "{st:?}");
    assert_eq!((p.counters().clock_ahead, p.counters().duplicates), (10, 0));
    assert_eq!(st.clock_ahead_run, 0, "the run ended with the first honest sample judged");
    let said = notices(&steps);
    let warned: Vec<_> = said.iter().filter(|(l, t)| *l == Level::Warn && t.contains("ahead of the INS time base")).collect();
    assert_eq!(warned.len(), 1, "said once: {said:?}");
    assert!(warned[0].1.contains("5.000 s ahead") && warned[0].1.contains("filter.max_lead_s"), "{}", warned[0].1);
    assert!(said.iter().any(|(l, t)| *l == Level::Info && t.contains("back on the INS time base (10 samples")), "{said:?}");
    assert_eq!(p.aid_status(AidId::GnssVelocity).health(false, 40.0).0, crate::aid::AidHealth::Ok);
}

#[test]
fn with_the_lead_unbounded_the_ahead_samples_took_the_stamps_of_the_honest_ones_as_duplicates() {
    // the root cause (issue 23, item 2): the buffer remembers each source's recent stamps to drop
    // exact duplicates; samples stamped 5 s ahead are remembered at t + 5, and the honest samples
    // measured then arrive with those very stamps: dropped as duplicates, 10 of them here
    let cfg = PipelineConfig { max_lead_s: 300.0, ..Default::default() };
    let (_, p) = gnss_ahead_flight(cfg, 100);
    let st = p.aid_status(AidId::GnssVelocity);
    assert_eq!((st.clock_ahead, st.duplicate), (0, 10), "{st:?}");
}

#[test]
fn an_aid_whose_samples_are_all_ahead_is_warn_in_its_health_and_says_why() {
    let mut p = flown();
    for k in 1..=5 {
        p.push(ins(10.0 + k as f64 * 0.05));
        assert_eq!(outcomes(&p.push(gnss(12.0 + k as f64 * 0.05)), InputKind::GnssVelocity), [Outcome::ClockAhead]);
    }
    let st = p.aid_status(AidId::GnssVelocity);
    assert_eq!((st.clock_ahead, st.clock_ahead_run, st.consecutive_rejections), (5, 5, 0), "not a run against the sensor");
    let (health, message) = st.health(false, 9.25);
    assert_eq!(health, crate::aid::AidHealth::Warn, "{message}");
    assert!(message.contains("5 samples in a row held out") && message.contains("clock ahead"), "{message}");
    let kv: std::collections::HashMap<_, _> = st.key_values().into_iter().collect();
    assert_eq!((kv["clock_ahead"].as_str(), kv["clock_ahead_run"].as_str()), ("5", "5"));
    assert!(kv["last_rejection"].starts_with("clock ahead: stamped 2.000 s ahead"), "{}", kv["last_rejection"]);
}

#[test]
fn a_lead_within_max_lead_s_is_buffered_as_before() {
    let mut p = flown();
    assert_eq!(outcomes(&p.push(gnss(10.45)), InputKind::GnssVelocity), [Outcome::Accepted]);
    assert_eq!(outcomes(&p.push(gnss(10.55)), InputKind::GnssVelocity), [Outcome::ClockAhead]);
}

/// 100 Hz INS and precession angles over [0, 5) s; the sample due at t = 2 s is stamped 3 s.
fn precession_ahead_flight(cfg: PipelineConfig) -> Vec<Step> {
    let mut p = Pipeline::new(cfg).unwrap();
    let mut steps = Vec::new();
    for k in 0..500 {
        let t = k as f64 * 0.01;
        steps.push(p.push(ins(t)));
        let stamp = if k == 200 { 3.0 } else { t };
        steps.push(p.push(Input::Precession(PrecessionSample { t_s: stamp, angles_rad: [1e-6 * t, -1e-6 * t, 5e-7 * t] })));
    }
    steps.push(p.flush());
    steps
}

#[test]
fn a_precession_sample_stamped_1s_ahead_is_held_out_and_the_good_samples_after_it_are_formed() {
    let steps = precession_ahead_flight(PipelineConfig::default());
    let v: Vec<(f64, Outcome)> =
        steps.iter().flat_map(|s| &s.verdicts).filter(|v| v.input == InputKind::Precession).map(|v| (v.t_s, v.outcome.clone())).collect();
    let ahead: Vec<f64> = v.iter().filter(|x| x.1 == Outcome::ClockAhead).map(|x| x.0).collect();
    assert_eq!(ahead, [3.0]);
    let refused: Vec<_> = v.iter().filter(|x| matches!(x.1, Outcome::Invalid(_))).collect();
    assert!(refused.is_empty(), "good samples refused: {} (first {:?})", refused.len(), refused.first());
    assert_eq!(v.iter().filter(|x| x.1 == Outcome::Formed).count(), 499, "every other sample formed");
    // before (the lead unbounded) the formation took 3.0 s and refused the next second as going
    // backwards in time
    let before = precession_ahead_flight(PipelineConfig { max_lead_s: 300.0, ..Default::default() });
    let refused =
        before.iter().flat_map(|s| &s.verdicts).filter(|v| v.input == InputKind::Precession && matches!(v.outcome, Outcome::Invalid(_)));
    assert!(refused.count() >= 99);
}

#[test]
fn a_source_delay_is_taken_off_its_stamps_before_anything_else() {
    let cfg = PipelineConfig { gnss_velocity: GnssVelocityConfig { delay_s: 0.3, ..Default::default() }, ..Default::default() };
    let mut p = Pipeline::new(cfg).unwrap();
    p.push(ins(0.0));
    p.push(ins(0.05));
    let step = p.push(gnss(0.35));
    assert_eq!(step.verdicts.iter().map(|v| (v.t_s, v.outcome.clone())).collect::<Vec<_>>(), [(0.35 - 0.3, Outcome::Accepted)]);
    // the lead is judged at the measurement time: 0.8 s stamped is 0.5 s measured, within the bound
    assert_eq!(outcomes(&p.push(gnss(0.85)), InputKind::GnssVelocity), [Outcome::Accepted]);
}

mod clock_ahead_property {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig { cases: 24, ..ProptestConfig::default() })]
        /// Guards issue 23, item 2: whatever the lead beyond `max_lead_s` (short of a new time
        /// base) and however many samples run ahead, each of them is held out as clock-ahead
        /// and every honest sample (sent before and after) is fused, none a duplicate.
        #[test]
        fn samples_stamped_ahead_are_held_out_and_never_cost_an_honest_sample(
            lead_s in 0.6f64..250.0, n_ahead in 1usize..40, every in 1usize..5,
        ) {
            let mut p = Pipeline::new(PipelineConfig::default()).unwrap();
            let mut sent = 0;
            for k in 0..600 {
                let t = k as f64 * 0.05;
                p.push(ins(t));
                // (the last INS sample still has aids after it to release)
                if k % every == 0 && k < 590 {
                    sent += 1;
                    let ahead = k >= 100 && k < 100 + n_ahead * every;
                    p.push(gnss(if ahead { t + lead_s } else { t }));
                }
            }
            p.flush();
            let st = p.aid_status(AidId::GnssVelocity);
            prop_assert_eq!(st.clock_ahead as usize, n_ahead);
            prop_assert_eq!(st.duplicate, 0);
            prop_assert_eq!(st.fused as usize, sent - n_ahead, "{:?}", st);
        }
    }
}

#[test]
fn a_delay_beyond_the_horizon_or_negative_and_a_zero_lead_bound_are_refused_naming_the_key() {
    let key_of = |cfg: PipelineConfig| match cfg.validate() {
        Err(PipelineError::Config(e)) => e.key,
        other => panic!("{other:?}"),
    };
    let mut cfg = PipelineConfig::default();
    cfg.gnss_velocity.delay_s = 1.5;
    assert_eq!(key_of(cfg), "gnss_velocity.delay_s");
    let mut cfg = PipelineConfig::default();
    cfg.autonomous.delay_s = -0.1;
    assert_eq!(key_of(cfg), "autonomous.delay_s");
    let mut cfg = PipelineConfig::default();
    cfg.diss.delay_s = f64::NAN;
    assert_eq!(key_of(cfg), "diss.delay_s");
    assert_eq!(key_of(PipelineConfig { max_lead_s: 0.0, ..Default::default() }), "max_lead_s");
    let mut cfg = PipelineConfig::default();
    cfg.gnss_fix.delay_s = 1.0;
    assert!(cfg.validate().is_ok(), "up to max_latency_s");
}
