use super::series::*;
use super::*;
use crate::wire::msg::{DiagnosticStatus, Header, KeyValue, Vector3};

fn hdr(t: f64) -> Header {
    Header { stamp: Time::from_secs_f64(t).unwrap(), frame_id: "map".into() }
}

fn corrected(t: f64, ve: f64, vn: f64, mode: &str) -> CorrectedNavigation {
    CorrectedNavigation {
        header: hdr(t),
        mode: mode.into(),
        latitude: 0.5,
        longitude: 0.1,
        velocity: Vector3 { x: ve, y: vn, z: 0.0 },
        velocity_covariance: [0.04, 0.0, 0.0, 0.09],
        ..Default::default()
    }
}

fn truth(t: f64, ve: f64, vn: f64) -> SimTruth {
    SimTruth { header: hdr(t), latitude: 0.5, longitude: 0.1, velocity: Vector3 { x: ve, y: vn, z: 0.0 }, ..Default::default() }
}

fn ins(t: f64, ve: f64, vn: f64) -> InsSolution {
    InsSolution { header: hdr(t), latitude: 0.5, longitude: 0.1, velocity: Vector3 { x: ve, y: vn, z: 0.0 }, ..Default::default() }
}

fn estimate(t: f64, source: &str, nis: f64, gated: bool, mode: &str, reason: &str) -> ErrorEstimate {
    ErrorEstimate {
        header: hdr(t),
        source: source.into(),
        mode: mode.into(),
        mode_reason: reason.into(),
        state_names: vec!["dvx".into(), "dlat".into(), "dlon".into()],
        std_devs: vec![0.1, 1e-6, 2e-6],
        innovations: vec![0.1, -0.2],
        innovation_std_devs: vec![0.5, 0.5],
        nis,
        accepted: !gated,
        gated,
        ..Default::default()
    }
}

#[test]
fn rms_per_axis_is_the_closed_form() {
    // e = 3, n = 4 on every sample: √((9 + 16) / 2)
    assert!((rms_per_axis(&[3.0, 3.0], &[4.0, 4.0]) - 12.5f64.sqrt()).abs() < 1e-15);
    assert!((rms_per_axis(&[1.0, -1.0, 1.0, -1.0], &[0.0; 4]) - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-15);
    assert!(rms_per_axis(&[], &[]).is_nan());
    assert!((mean(&[1.0, 2.0, 6.0]) - 3.0).abs() < 1e-15 && mean(&[]).is_nan());
}

#[test]
fn stamps_match_within_the_tolerance_only() {
    let a = [0.0, 0.01, 0.02, 0.03, 0.05];
    let b = [0.01 + 0.5e-6, 0.02 + 2e-6, 0.03 - 0.9e-6, 0.04, 0.05];
    assert_eq!(match_stamps(&a, &b), vec![(1, 0), (3, 2), (4, 4)]);
    assert!(match_stamps(&a, &[]).is_empty());
}

#[test]
fn velocity_rms_after_the_settle_uses_matched_stamps_only() {
    let mut f = Flight::default();
    // 100 s at 1 Hz: corrected error (0.3, 0.4) after 60 s, (10, 10) before; raw INS error (1, 1);
    // truth only on even seconds: odd seconds are not scored
    for k in 0..=100 {
        let t = k as f64;
        let (ce, cn) = if t > SETTLE_S { (0.3, 0.4) } else { (10.0, 10.0) };
        f.push_corrected(&corrected(t, 100.0 + ce, 50.0 + cn, "gnss")).unwrap();
        f.push_ins(&ins(t, 101.0, 51.0)).unwrap();
        if k % 2 == 0 {
            f.push_truth(&truth(t, 100.0, 50.0)).unwrap();
        }
    }
    f.finish();
    let s = f.summary();
    assert_eq!(s.velocity_rms_mps.samples, 20, "even seconds 62..=100");
    assert!((s.velocity_rms_mps.corrected - 0.125f64.sqrt()).abs() < 1e-12, "{}", s.velocity_rms_mps.corrected);
    assert!((s.velocity_rms_mps.raw - 1.0).abs() < 1e-12);
    // positions are equal: zero error
    assert!(s.position_rms_m.corrected.abs() < 1e-9);
    // the published σ of every corrected sample
    let v = velocity_errors(&f);
    let sig = v.sigma.unwrap();
    assert_eq!(sig.t_s.len(), 101);
    assert!((sig.e[0] - 0.2).abs() < 1e-15 && (sig.n[0] - 0.3).abs() < 1e-15);
}

#[test]
fn without_ins_raw_is_absent_and_corrected_still_scored() {
    let mut f = Flight::default();
    for k in 0..100 {
        let t = k as f64;
        f.push_corrected(&corrected(t, 2.0, 0.0, "gnss")).unwrap();
        f.push_truth(&truth(t, 0.0, 0.0)).unwrap();
    }
    let s = f.summary();
    assert!(s.velocity_rms_mps.raw.is_nan());
    assert!((s.velocity_rms_mps.corrected - 2f64.sqrt()).abs() < 1e-12);
    assert_eq!(s.velocity_rms_mps.samples, 39);
}

#[test]
fn position_error_is_metres_on_the_sphere_and_sigma_from_dlat_dlon() {
    let mut f = Flight::default();
    let r = f.earth_radius_m;
    let mut c = corrected(100.0, 0.0, 0.0, "gnss");
    c.latitude = 0.5 + 10.0 / r; // 10 m north
    c.longitude = 0.1 + 20.0 / (r * 0.5f64.cos()); // 20 m east
    f.push_corrected(&c).unwrap();
    f.push_truth(&truth(100.0, 0.0, 0.0)).unwrap();
    f.push_estimate(&estimate(100.0, "gnss_velocity", 1.0, false, "gnss", "")).unwrap();
    let p = position_errors(&f);
    assert!((p.corrected.e[0] - 20.0).abs() < 1e-6 && (p.corrected.n[0] - 10.0).abs() < 1e-6, "{:?}", p.corrected);
    let s = p.sigma.unwrap();
    // the east σ at the latitude of the corrected sample in force
    assert!((s.n[0] - 1e-6 * r).abs() < 1e-9 && (s.e[0] - 2e-6 * r * c.latitude.cos()).abs() < 1e-9, "{s:?}");
    // no position states: no σ, said so
    let mut g = Flight::default();
    let mut e = estimate(1.0, "diss", 1.0, false, "diss", "");
    e.state_names = vec!["dvx".into(), "dvy".into(), "alpha".into()];
    g.push_estimate(&e).unwrap();
    let p = position_errors(&g);
    assert!(p.sigma.is_none() && p.sigma_note.starts_with("no σ published"));
}

#[test]
fn nis_mean_and_fractions_per_source_against_the_dimension() {
    let mut f = Flight::default();
    for k in 0..10 {
        // before the settle: left out of the mean
        f.push_estimate(&estimate(k as f64, "diss", 100.0, false, "diss", "")).unwrap();
    }
    for (k, nis) in [1.0, 2.0, 3.0, 50.0].iter().enumerate() {
        f.push_estimate(&estimate(61.0 + k as f64, "diss", *nis, k == 3, "diss", "")).unwrap();
    }
    let s = f.summary();
    let d = &s.sources[0];
    assert_eq!((d.name.as_str(), d.dim, d.updates, d.fused, d.gated, d.nis_count), ("diss", 2, 14, 13, 1, 3));
    assert!((d.nis_mean - 2.0).abs() < 1e-15, "the gated update's NIS is not in the fused mean");
    // the default gate: chi-square 0.9999 quantile of 2 dof = −2 ln(1e-4)
    assert!((d.gate.threshold.unwrap() - (-2.0 * 1e-4f64.ln())).abs() < 1e-6, "{:?}", d.gate);
    assert_eq!(d.gate.probability, Some(0.9999));
}

#[test]
fn the_configured_gate_probability_is_used() {
    let mut cfg = PipelineConfig::default();
    cfg.diss.gate.probability = Some(0.99);
    let g = GateSettings::from_config(cfg, "params.yaml");
    let gate = g.gate("diss", 2);
    assert!((gate.threshold.unwrap() - (-2.0 * 0.01f64.ln())).abs() < 1e-6);
    assert_eq!(gate.origin, "params.yaml");
    assert!(g.gate("sonar", 1).threshold.is_none());
}

#[test]
fn mode_durations_from_events_sum_to_the_span() {
    let mut f = Flight::default();
    for k in 0..=100 {
        f.push_corrected(&corrected(k as f64, 0.0, 0.0, if k < 10 { "ins_only" } else { "gnss" })).unwrap();
    }
    f.push_mode(10.0, "gnss", "GNSS velocity fused");
    f.push_mode(40.0, "autonomous", "no external velocity");
    f.push_mode(70.0, "gnss", "GNSS velocity fused");
    let d = f.mode_durations();
    assert_eq!(d, vec![("ins_only".into(), 10.0), ("gnss".into(), 60.0), ("autonomous".into(), 30.0)]);
    assert_eq!(f.mode_timeline().1, Some(ModeOrigin::Events));
}

#[test]
fn without_events_the_timeline_comes_from_the_estimates_then_the_corrected() {
    let mut f = Flight::default();
    for k in 0..=20 {
        f.push_corrected(&corrected(k as f64, 0.0, 0.0, if k < 5 { "ins_only" } else { "diss" })).unwrap();
    }
    let (sw, origin) = f.mode_timeline();
    assert_eq!(origin, Some(ModeOrigin::Corrected));
    assert_eq!(sw.iter().map(|s| (s.t_s, s.mode.as_str())).collect::<Vec<_>>(), vec![(0.0, "ins_only"), (5.0, "diss")]);
    f.push_estimate(&estimate(4.0, "diss", 1.0, false, "diss", "DISS fused")).unwrap();
    f.push_estimate(&estimate(5.0, "diss", 1.0, false, "diss", "DISS fused")).unwrap();
    let (sw, origin) = f.mode_timeline();
    assert_eq!(origin, Some(ModeOrigin::Estimates));
    assert_eq!(sw.len(), 1);
    assert_eq!((sw[0].t_s, sw[0].reason.as_str()), (4.0, "DISS fused"));
    assert_eq!(f.mode_durations(), vec![("ins_only".into(), 4.0), ("diss".into(), 16.0)]);
}

#[test]
fn out_of_order_messages_are_sorted_before_matching() {
    let mut f = Flight::default();
    f.push_corrected(&corrected(2.0, 1.0, 0.0, "gnss")).unwrap();
    f.push_corrected(&corrected(1.0, 1.0, 0.0, "gnss")).unwrap();
    f.push_truth(&truth(1.0, 0.0, 0.0)).unwrap();
    f.push_truth(&truth(2.0, 0.0, 0.0)).unwrap();
    f.finish();
    assert_eq!(velocity_errors(&f).t_s, vec![1.0, 2.0]);
}

#[test]
fn a_malformed_stamp_is_refused() {
    let mut f = Flight::default();
    let mut c = corrected(1.0, 0.0, 0.0, "gnss");
    c.header.stamp.nanosec = 1_000_000_000;
    assert!(matches!(f.push_corrected(&c), Err(ReportError::BadStamp { topic: "/nav/corrected", .. })));
    assert!(f.corrected.is_empty());
}

#[test]
fn envelope_keeps_every_extreme_and_bounds_the_size() {
    // 100 000 samples of a small sine with two spikes; 500 columns
    let n = 100_000;
    let t: Vec<f64> = (0..n).map(|k| k as f64 * 0.01).collect();
    let mut y: Vec<f64> = t.iter().map(|t| (t * 0.7).sin() * 0.01).collect();
    y[12_345] = 5.0;
    y[77_777] = -3.0;
    let d = envelope(&t, &y, t[0], t[n - 1], 500);
    assert!(d.len() <= 1000, "{}", d.len());
    assert!(d.contains(&(t[12_345], 5.0)) && d.contains(&(t[77_777], -3.0)));
    assert!(d.windows(2).all(|w| w[0].0 < w[1].0), "in time order");
    // per column, the envelope's min and max are the data's
    let width = t[n - 1] / 500.0;
    for c in [0usize, 123, 499] {
        let (lo, hi) = (c as f64 * width, (c + 1) as f64 * width);
        let inside = |v: &Vec<(f64, f64)>| v.iter().filter(|p| p.0 >= lo && (p.0 < hi || c == 499)).map(|p| p.1).collect::<Vec<f64>>();
        let data: Vec<(f64, f64)> = t.iter().copied().zip(y.iter().copied()).collect();
        let (a, b) = (inside(&d), inside(&data));
        let mx = |v: &[f64]| v.iter().cloned().fold(f64::MIN, f64::max);
        let mn = |v: &[f64]| v.iter().cloned().fold(f64::MAX, f64::min);
        assert_eq!((mn(&a), mx(&a)), (mn(&b), mx(&b)), "column {c}");
    }
    let m = envelope_max(&t, &y, t[0], t[n - 1], 500);
    assert!(m.len() <= 500 && m.contains(&(t[12_345], 5.0)));
    // short series are drawn whole (NaN left out)
    assert_eq!(envelope(&[0.0, 1.0, 2.0], &[1.0, f64::NAN, 3.0], 0.0, 2.0, 500), vec![(0.0, 1.0), (2.0, 3.0)]);
}

#[test]
fn runs_split_at_gaps() {
    let p = [(0.0, 1.0), (1.0, 1.0), (10.0, 2.0), (11.0, 2.0)];
    let r = runs(&p, 5.0);
    assert_eq!(r.len(), 2);
    assert_eq!(r[1], &p[2..]);
}

#[test]
fn gated_and_diagnostic_counts_over_time() {
    let mut f = Flight::default();
    f.push_estimate(&estimate(1.0, "gnss_velocity", 1.0, false, "gnss", "")).unwrap();
    f.push_estimate(&estimate(2.0, "gnss_velocity", 40.0, true, "gnss", "")).unwrap();
    f.push_estimate(&estimate(3.0, "gnss_velocity", 45.0, true, "gnss", "")).unwrap();
    assert_eq!(gated_cumulative(&f), vec![("gnss_velocity".into(), vec![(2.0, 1.0), (3.0, 2.0)])]);
    for (t, late) in [(1.0, "0"), (2.0, "3")] {
        let status = DiagnosticStatus {
            name: "nav_correction_node: aid diss".into(),
            hardware_id: "diss".into(),
            values: vec![KeyValue { key: "late".into(), value: late.into() }, KeyValue { key: "rejected_gate".into(), value: "0".into() }],
            ..Default::default()
        };
        f.push_diagnostics(&DiagnosticArray { header: hdr(t), status: vec![status] }).unwrap();
    }
    let d = diagnostic_counters(&f);
    assert_eq!(d, vec![("diss".to_string(), "late", vec![(1.0, 0.0), (2.0, 3.0)])], "causes that stay at 0 are left out");
}

#[test]
fn bin_mean_is_the_mean_per_bin() {
    let t = [0.0, 1.0, 2.0, 3.0, 9.5, 10.0];
    let y = [1.0, 3.0, f64::NAN, 5.0, 7.0, 9.0];
    // two bins of 5 s: {1, 3, 5} and {7, 9}
    assert_eq!(bin_mean(&t, &y, 0.0, 10.0, 2), vec![(2.5, 3.0), (7.5, 8.0)]);
    assert!(bin_mean(&t, &y, 0.0, 0.0, 2).is_empty());
}

#[test]
fn innovation_labels_carry_units() {
    assert_eq!(innovation_labels("gnss_velocity", 2)[1], "north, m/s (INS − GNSS)");
    assert!(innovation_labels("precession", 3)[2].ends_with("rad"));
    assert!(innovation_labels("gnss_velocity", 3)[0].contains("not known"), "a dimension that does not fit is not labelled");
}
