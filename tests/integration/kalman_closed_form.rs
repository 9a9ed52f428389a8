//! Closed-form checks of the one Kalman update through the public estimator API, with a model
//! defined here (the `ErrorModel` trait is open to users).

use nalgebra::{Matrix1, SMatrix, Vector1};
use nav_correction::estimate::{
    CovarianceMemory, Estimate, EstimateError, Estimator, FixedNoise, GainBranch, GainRule, Gaussian, Measurement, MonographAdaptive,
    NoiseAdapter, WindowSource,
};
use nav_correction::model::{Channel3, Channel3Params, Discretisation, ErrorModel, FlightConditions, ModelError};

/// Scalar random walk x_k = x_{k−1} + w, w ~ N(0, q·dt).
#[derive(Clone)]
struct RandomWalk;

impl ErrorModel<1, 1> for RandomWalk {
    fn name(&self) -> &'static str {
        "random_walk"
    }
    fn state_names(&self) -> [&'static str; 1] {
        ["x"]
    }
    fn noise_names(&self) -> [&'static str; 1] {
        ["w"]
    }
    fn noise_groups(&self) -> [usize; 1] {
        [0]
    }
    fn system_matrix(&self, _: &FlightConditions) -> SMatrix<f64, 1, 1> {
        Matrix1::new(0.0)
    }
    fn noise_input(&self, dt_s: f64, _: Discretisation) -> SMatrix<f64, 1, 1> {
        Matrix1::new(dt_s.sqrt())
    }
    fn check_conditions(&self, _: &FlightConditions) -> Result<(), ModelError> {
        Ok(())
    }
}

/// Riccati steady state of the scalar random walk: P⁻∞ = (q + √(q² + 4qr))/2, P⁺∞ = P⁻∞ r/(P⁻∞ + r).
#[test]
fn riccati_steady_state_scalar() {
    let (q, r) = (0.3, 2.0);
    let adapter = FixedNoise::<1, 1>::new(Matrix1::new(q), None).unwrap();
    let prior = Gaussian { t_s: 0.0, x: Vector1::new(0.0), p: Matrix1::new(100.0) };
    let mut kf = Estimator::new("kf", RandomWalk, Discretisation::Exact, adapter, WindowSource::Fixed(1), prior).unwrap();
    let meas = Measurement { z: Vector1::new(0.0), h: Matrix1::new(1.0), r: Matrix1::new(r) };
    for k in 1..=200 {
        kf.step(k as f64, &FlightConditions::default(), Some(&meas)).unwrap();
    }
    let p_minus = (q + (q * q + 4.0 * q * r).sqrt()) / 2.0;
    let p_plus = p_minus * r / (p_minus + r);
    assert!((kf.covariance()[(0, 0)] - p_plus).abs() < 1e-12, "{} vs {p_plus}", kf.covariance()[(0, 0)]);
}

/// DIGEST §6.2 / reference check e: with (3.1.30), once the (3.1.31) prior branch fires,
/// HP⁻Hᵀ = HΦP⁺ΦᵀHᵀ + (HK)²Ĉ ≥ Ĉ, so it stays, and x̂_dv = z. In floating point the branch flips
/// back when HΦP⁺ΦᵀHᵀ has collapsed to rounding level against Ĉ (HK = 1 − ε) — and the gain is
/// then the same to rounding, so the estimate still copies z: that is what we assert on every
/// later step, whichever branch the comparison picked. As P collapses by cancellation a few
/// updates leave it indefinite beyond rounding repair; they are refused (`Diverged`), counted,
/// and must stay rare.
#[test]
fn seed_literal_branch_latches_for_good() {
    use rand::SeedableRng;
    use rand_distr::{Distribution, StandardNormal};
    let model = Channel3::new(Channel3Params::default()).unwrap();
    let p0 = SMatrix::<f64, 3, 3>::from_diagonal(&nalgebra::Vector3::new(1.0, 4e-8, 2.8e-14));
    let prior = Gaussian { t_s: 0.0, x: nalgebra::Vector3::zeros(), p: p0 };
    let adapter = MonographAdaptive::<3, 2, 1>::new(CovarianceMemory::Growing, GainRule::Literal, 1);
    let mut f = Estimator::new("seed", model, Discretisation::Exact, adapter, WindowSource::Fixed(1), prior).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
    let h = SMatrix::<f64, 1, 3>::new(1.0, 0.0, 0.0);
    let mut latched_at = None;
    let mut flips = 0usize;
    let mut refused = 0usize;
    for k in 1..=600 {
        let z: f64 = 0.83 * <StandardNormal as Distribution<f64>>::sample(&StandardNormal, &mut rng);
        let meas = Measurement { z: Vector1::new(z), h, r: Matrix1::new(0.69) };
        let rep = match f.step(60.0 * k as f64, &FlightConditions::default(), Some(&meas)) {
            Ok(rep) => rep,
            // the collapsing P of the latched filter: a P⁺ indefinite beyond rounding is refused
            Err(EstimateError::Diverged { .. }) if latched_at.is_some() => {
                refused += 1;
                continue;
            }
            Err(e) => panic!("step {k}: {e}"),
        };
        match (rep.branch, latched_at) {
            (Some(GainBranch::Prior), None) => latched_at = Some(k),
            (Some(GainBranch::Innovation), Some(_)) => flips += 1,
            _ => {}
        }
        if latched_at.is_some() {
            assert!(rep.latched, "step {k}: the update must copy the measurement once latched");
            assert!((f.state()[0] - z).abs() <= 1e-6 * z.abs().max(0.83), "step {k}: latched estimate {} must equal z {z}", f.state()[0]);
        }
    }
    let at = latched_at.expect("the literal filter latches");
    let later = 600 - at + 1;
    let counts = <MonographAdaptive<3, 2, 1> as NoiseAdapter<3, 2, 1>>::branch_counts(f.adapter()).unwrap();
    assert_eq!(counts[1] as usize, later - flips - refused);
    assert!(refused * 20 <= later, "{refused} refused steps of {later}");
    eprintln!("latched at step {at}; {flips} rounding flips and {refused} refused (collapsed P) in {later} later steps");
}

#[test]
fn rejected_step_leaves_state_untouched() {
    let adapter = FixedNoise::<1, 1>::new(Matrix1::new(1.0), None).unwrap();
    let prior = Gaussian { t_s: 0.0, x: Vector1::new(0.5), p: Matrix1::new(1.0) };
    let mut kf = Estimator::new("kf", RandomWalk, Discretisation::Exact, adapter, WindowSource::Fixed(1), prior).unwrap();
    let good = Measurement { z: Vector1::new(1.0), h: Matrix1::new(1.0), r: Matrix1::new(1.0) };
    kf.step(1.0, &FlightConditions::default(), Some(&good)).unwrap();
    let (x, p, t) = (*kf.state(), *kf.covariance(), kf.time_s());
    let nan = Measurement { z: Vector1::new(f64::NAN), ..good.clone() };
    assert_eq!(kf.step(2.0, &FlightConditions::default(), Some(&nan)).unwrap_err(), EstimateError::NonFinite { what: "measurement z" });
    assert!(matches!(kf.step(1.0, &FlightConditions::default(), Some(&good)), Err(EstimateError::TimeNotIncreasing { .. })));
    assert!(matches!(kf.step(0.5, &FlightConditions::default(), Some(&good)), Err(EstimateError::TimeNotIncreasing { .. })));
    let neg_r = Measurement { r: Matrix1::new(-1.0), ..good.clone() };
    assert!(matches!(kf.step(2.0, &FlightConditions::default(), Some(&neg_r)), Err(EstimateError::NotPsd { .. })));
    assert_eq!((*kf.state(), *kf.covariance(), kf.time_s()), (x, p, t));
}

/// The chi-square gate (off by default): an outlier beyond the threshold is refused — reported
/// as gated, the state is the prediction — and the next good measurement is used.
#[test]
fn chi_square_gate_refuses_outliers() {
    let threshold = nav_correction::stats::chi2_quantile(0.999, 1.0);
    let adapter = FixedNoise::<1, 1>::new(Matrix1::new(0.01), None).unwrap();
    let prior = Gaussian { t_s: 0.0, x: Vector1::new(0.0), p: Matrix1::new(1.0) };
    let mut kf =
        Estimator::new("kf", RandomWalk, Discretisation::Exact, adapter, WindowSource::Fixed(1), prior).unwrap().with_gate(Some(threshold));
    let m = |z: f64| Measurement { z: Vector1::new(z), h: Matrix1::new(1.0), r: Matrix1::new(1.0) };
    let rep = kf.step(1.0, &FlightConditions::default(), Some(&m(0.5))).unwrap();
    assert!(rep.accepted && !rep.gated);
    let x_before = kf.state()[0];
    let p_before = kf.covariance()[(0, 0)];
    let rep = kf.step(2.0, &FlightConditions::default(), Some(&m(100.0))).unwrap();
    assert!(rep.gated && !rep.accepted && rep.nis > threshold);
    assert_eq!(kf.state()[0], x_before, "gated: the state is the (random-walk) prediction");
    assert!((kf.covariance()[(0, 0)] - (p_before + 0.01)).abs() < 1e-15);
    let rep = kf.step(3.0, &FlightConditions::default(), Some(&m(0.4))).unwrap();
    assert!(rep.accepted);
    // without a gate the outlier would have been taken
    let adapter = FixedNoise::<1, 1>::new(Matrix1::new(0.01), None).unwrap();
    let prior = Gaussian { t_s: 0.0, x: Vector1::new(0.0), p: Matrix1::new(1.0) };
    let mut open = Estimator::new("kf", RandomWalk, Discretisation::Exact, adapter, WindowSource::Fixed(1), prior).unwrap();
    assert!(open.step(1.0, &FlightConditions::default(), Some(&m(100.0))).unwrap().accepted);
}
