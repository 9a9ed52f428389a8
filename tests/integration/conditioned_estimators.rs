//! Issue 21: Jazwinski's q̂ and the adaptive (3.1.30) injection conditioned for every source.
//! Through the node's pipeline, where one 20 Hz step's process noise is ~1e-8 of R: the printed
//! estimators are many times worse than Kalman once DISS is fused; the conditioned defaults stay
//! within 2× of it, and the thresholded q̂ still moves where the configured Q is too small.

use crate::common::{errors, fly, rms, run, Flight};
use nav_correction::estimate::{AdaptiveParams, EstimatorKind, Injection, JazwinskiParams, ScaleConfig};
use nav_correction::fusion::PipelineConfig;
use nav_correction::sim::Scenario;

fn flight(path: &str, duration_s: f64) -> Flight {
    let sc = Scenario::from_file(&format!("{}/{path}", env!("CARGO_MANIFEST_DIR"))).unwrap();
    fly(&sc, duration_s, 20.0)
}

/// Horizontal velocity error RMS of the corrected output after 60 s, m/s.
fn corrected(f: &Flight, cfg: PipelineConfig) -> f64 {
    let (out, _) = run(&f.inputs, cfg);
    rms(&errors(f, &out), 60.0, f64::INFINITY)
}

fn with(estimator: EstimatorKind) -> PipelineConfig {
    PipelineConfig { estimator, ..Default::default() }
}

/// The shipped GNSS + DISS flights and a held-out one (southern hemisphere across the date
/// line, wind, 1 Hz GNSS 0.2 s late).
const GNSS_DISS: [&str; 4] = [
    "config/scenarios/cruise.yaml",
    "config/scenarios/manoeuvres.yaml",
    "config/scenarios/vibration.yaml",
    "tests/flights/south_dateline_wind.yaml",
];

#[test]
fn conditioned_jazwinski_and_adaptive_stay_within_2x_of_kalman_where_gnss_and_diss_are_fused() {
    for path in GNSS_DISS {
        let f = flight(path, 600.0);
        let kalman = corrected(&f, with(EstimatorKind::Kalman));
        let jaz = corrected(&f, with(EstimatorKind::Jazwinski));
        let adaptive = corrected(&f, with(EstimatorKind::Adaptive));
        eprintln!(
            "{path}: kalman {kalman:.4}, jazwinski {jaz:.4} ({:.2}×), adaptive {adaptive:.4} ({:.2}×)",
            jaz / kalman,
            adaptive / kalman
        );
        assert!(jaz < 2.0 * kalman, "{path}: jazwinski {jaz} vs kalman {kalman}");
        assert!(adaptive < 2.0 * kalman, "{path}: adaptive {adaptive} vs kalman {kalman}");
    }
}

/// What the conditioning mends (the check above can fail): the printed q̂ and injection.
#[test]
fn printed_jazwinski_and_adaptive_are_far_from_kalman_once_diss_is_fused() {
    let f = flight("config/scenarios/cruise.yaml", 600.0);
    let kalman = corrected(&f, with(EstimatorKind::Kalman));
    let jaz = corrected(
        &f,
        PipelineConfig {
            jazwinski: JazwinskiParams { scale: ScaleConfig::LITERAL, ..Default::default() },
            ..with(EstimatorKind::Jazwinski)
        },
    );
    let adaptive = corrected(
        &f,
        PipelineConfig {
            adaptive: AdaptiveParams { injection: Some(Injection::Whole), ..Default::default() },
            ..with(EstimatorKind::Adaptive)
        },
    );
    eprintln!(
        "cruise, printed: kalman {kalman:.4}, jazwinski {jaz:.4} ({:.1}×), adaptive {adaptive:.4} ({:.1}×)",
        jaz / kalman,
        adaptive / kalman
    );
    assert!(jaz > 10.0 * kalman, "literal jazwinski {jaz} vs kalman {kalman}");
    assert!(adaptive > 2.0 * kalman, "whole-injection adaptive {adaptive} vs kalman {kalman}");
}

/// A Q configured 100× too small in drift and 10× in acceleration: Kalman follows its wrong
/// model; the thresholded q̂ sees the innovations' significant excess and moves.
#[test]
fn thresholded_jazwinski_recovers_part_of_a_too_small_configured_q() {
    let f = flight("tests/flights/south_dateline_wind.yaml", 1800.0);
    let mistuned = |estimator| PipelineConfig { drift_std_rps: 1.7e-9, accel_noise_std_mps2: 2e-4, ..with(estimator) };
    let kalman = corrected(&f, mistuned(EstimatorKind::Kalman));
    let jaz = corrected(&f, mistuned(EstimatorKind::Jazwinski));
    let tuned = corrected(&f, with(EstimatorKind::Kalman));
    eprintln!("too-small Q: kalman {kalman:.4}, jazwinski {jaz:.4}; kalman with the right Q {tuned:.4}");
    assert!(kalman > 2.0 * tuned, "the mistuning must matter: {kalman} vs {tuned}");
    assert!(jaz < 0.8 * kalman, "jazwinski {jaz} vs mistuned kalman {kalman}");
}
