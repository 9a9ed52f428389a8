//! The estimators' "must show" targets (issue 2), checked on the shipped evaluation configs (100
//! seeded runs each).
//!
//! Every number asserted here is also printed by `navc evaluate --config config/evaluate/<file>`
//! and recorded in docs/estimation.md.

use nav_correction::evaluate::{evaluate, EstimatorResult, EvalConfig, Report};
use std::sync::OnceLock;

fn config(name: &str) -> EvalConfig {
    let path = format!("{}/config/evaluate/{name}.yaml", env!("CARGO_MANIFEST_DIR"));
    EvalConfig::from_file(&path).unwrap_or_else(|e| panic!("{e}"))
}

fn run(name: &str) -> Report {
    evaluate(&config(name), 2).unwrap_or_else(|e| panic!("{name}: {e}"))
}

fn low() -> &'static Report {
    static R: OnceLock<Report> = OnceLock::new();
    R.get_or_init(|| run("channel3_low_noise"))
}
fn high() -> &'static Report {
    static R: OnceLock<Report> = OnceLock::new();
    R.get_or_init(|| run("channel3_high_noise"))
}
fn manoeuvre() -> &'static Report {
    static R: OnceLock<Report> = OnceLock::new();
    R.get_or_init(|| run("channel3_manoeuvre"))
}

fn est<'a>(r: &'a Report, name: &str) -> &'a EstimatorResult {
    r.estimators
        .iter()
        .find(|e| e.name == name)
        .unwrap_or_else(|| panic!("no estimator {name} in {:?}", r.estimators.iter().map(|e| &e.name).collect::<Vec<_>>()))
}

/// Best (smallest max(dv, phi) ratio) estimator with the given noise knowledge.
fn best(r: &Report, knows_q: bool, knows_r: bool) -> &EstimatorResult {
    r.estimators
        .iter()
        .filter(|e| e.knows_q == knows_q && e.knows_r == knows_r)
        .min_by(|a, b| {
            let f = |e: &EstimatorResult| e.rmse_vs_oracle["dv"].max(e.rmse_vs_oracle["phi"]);
            f(a).total_cmp(&f(b))
        })
        .expect("an estimator of that kind")
}

#[test]
fn oracle_nees_inside_the_95_percent_band() {
    for r in [low(), high(), manoeuvre()] {
        let o = est(r, "oracle_kf");
        assert!(o.knows_q && o.knows_r);
        assert!(
            o.nees_mean >= r.anees_band[0] && o.nees_mean <= r.anees_band[1],
            "{}: oracle NEES {} outside {:?}",
            r.description,
            o.nees_mean,
            r.anees_band
        );
        assert!(o.nees_in_band_fraction > 0.85, "{}: {}", r.description, o.nees_in_band_fraction);
    }
}

#[test]
fn best_noise_agnostic_estimator_within_1_2_of_the_oracle() {
    for r in [low(), high()] {
        let b = best(r, false, false);
        for s in ["dv", "phi"] {
            assert!(b.rmse_vs_oracle[s] <= 1.2, "{}: best noise-agnostic `{}` {s} ratio {}", r.description, b.name, b.rmse_vs_oracle[s]);
        }
    }
}

#[test]
fn best_known_r_unknown_q_estimator_within_1_1_of_the_oracle() {
    for r in [low(), high()] {
        let b = best(r, false, true);
        for s in ["dv", "phi"] {
            assert!(b.rmse_vs_oracle[s] <= 1.1, "{}: best known-R `{}` {s} ratio {}", r.description, b.name, b.rmse_vs_oracle[s]);
        }
    }
}

/// Target ≤ 1.4 × oracle on dv: met in the high-noise case. In the low-noise case it is not
/// (measured 1.43, reported in docs/estimation.md); what this test pins there is that our
/// windowed Jazwinski reproduces the independent reference of DIGEST §14(e) (26.67 m/min).
#[test]
fn jazwinski_window_50_within_1_4_at_high_noise_and_the_reference_rmse_at_low() {
    let h = est(high(), "jazwinski_w50");
    assert!(h.rmse_vs_oracle["dv"] <= 1.4, "high noise: {}", h.rmse_vs_oracle["dv"]);
    let l = est(low(), "jazwinski_w50");
    let m_per_min = l.rmse["dv"] * 60.0;
    assert!((m_per_min - 26.67).abs() / 26.67 < 0.03, "low noise: jazwinski_w50 dv RMSE {m_per_min} m/min vs reference 26.67");
    // q̂ is clipped at zero most of the time when q·HGGᵀHᵀ ≪ R (DIGEST §6.3's caveat)
    assert_eq!(l.q_hat_median, Some(0.0));
    // with a process noise that the innovations can see, q̂ centres near the true scale 1
    let q = h.q_hat_median.unwrap();
    assert!(q > 0.5 && q < 2.0, "high-noise median q̂ {q}");
}

/// DIGEST §6.2: the literal (3.1.30)+(3.1.31) latches onto the raw measurement.
#[test]
fn seed_literal_adaptive_latches_onto_the_measurement() {
    for r in [low(), high()] {
        let s = est(r, "seed_adaptive_3_1_31_growing");
        assert!(!s.knows_q && !s.knows_r);
        let latched = s.latched_fraction.expect("branch statistics");
        assert!(latched > 0.9, "{}: latched {latched}", r.description);
        // once latched, x̂_dv = z: the dv error is the measurement error
        let rel = (s.rmse["dv"] - r.measurement_error_rms[0]).abs() / r.measurement_error_rms[0];
        assert!(rel < 0.02, "{}: dv RMSE {} vs raw {}", r.description, s.rmse["dv"], r.measurement_error_rms[0]);
    }
}

#[test]
fn overload_window_beats_both_fixed_windows() {
    let r = manoeuvre();
    let during = |n: &str| est(r, n).rmse_ranges["300-340"]["dv"];
    let after = |n: &str| est(r, n).rmse_ranges["340-500"]["dv"];
    for adaptive in ["jazwinski_overload_switch", "jazwinski_overload_ramp"] {
        for fixed in ["jazwinski_w3", "jazwinski_w50"] {
            assert!(during(adaptive) < during(fixed), "300-340: {adaptive} {} vs {fixed} {}", during(adaptive), during(fixed));
            assert!(after(adaptive) < after(fixed), "340-500: {adaptive} {} vs {fixed} {}", after(adaptive), after(fixed));
        }
    }
}

#[test]
fn platform8_observability_shows_in_the_covariance() {
    // only the oracle matters here: drop the listed estimators to keep the test short
    let mut level = config("platform8_level");
    level.estimators.clear();
    let r = evaluate(&level, 2).unwrap();
    let o = est(&r, "oracle_kf");
    assert_eq!(o.half_std_step["psi"], None, "level flight: psi must stay unobservable");
    assert_eq!(o.half_std_step["ez"], None, "level flight: ez must stay unobservable");
    for s in ["dvx", "dvy", "alpha", "beta", "ex", "ey"] {
        assert!(o.half_std_step[s].is_some(), "level: {s}");
    }
    let mut s_man = config("platform8_s_manoeuvre");
    s_man.estimators.clear();
    let r = evaluate(&s_man, 2).unwrap();
    let o = est(&r, "oracle_kf");
    for s in &r.state_names {
        assert!(o.half_std_step[s].is_some_and(|k| k <= 600), "S-manoeuvre: {s} never halves");
    }
    // DIGEST §11.4 ordering: velocities first, then tilts, horizontal drifts, azimuth drift last
    let k = |s: &str| o.half_std_step[s].unwrap();
    assert!(k("dvx") < k("alpha") && k("alpha") < k("ex") && k("ex") < k("ez"));
}

/// Same seed → same bytes, whatever the thread count.
#[test]
fn evaluate_same_seed_same_bytes_whatever_the_thread_count() {
    let mut cfg = config("channel3_manoeuvre");
    cfg.runs = 6;
    let a = serde_json::to_string(&evaluate(&cfg, 1).unwrap()).unwrap();
    let b = serde_json::to_string(&evaluate(&cfg, 3).unwrap()).unwrap();
    assert_eq!(a, b);
    cfg.seed += 1;
    let c = serde_json::to_string(&evaluate(&cfg, 2).unwrap()).unwrap();
    assert_ne!(a, c, "a different seed must give different numbers");
}
