//! Reduced measurements (issue 11) and the scalar (Salychev) filter (§4.3, §4.6; DIGEST §7, V6)
//! and the reduced-measurement model of the weakly observable azimuth drift (§4.7; V8, T64).
//! Closed forms where there are any, seeded Monte Carlo otherwise.

use nalgebra::{DMatrix, DVector, Matrix1, SMatrix, Vector1};
use nav_correction::analysis::azimuth_drift::{
    blocks_of, candidate_degree, ins_step_transition, model_coefficients, refine, settling_time, stack_block, Axis, Block, DriftSample,
    DriftSampler, Reference, SamplerConfig, BLOCK_SAMPLES, DEFAULT_NOMINAL, ESTIMATE_OFFSET, REFERENCE_TERM, STATES, TERMS,
};
use nav_correction::analysis::degree::{numerical_degree, seed_4_3_10_phi, DegreeInputs};
use nav_correction::analysis::scalar::{
    det_s, reduced_matrix, reduced_matrix_nonstationary, ProcessNoiseMode, ReducedInverse, ScalarError, ScalarFilter, ScalarFilterConfig,
    ScalarKalman,
};
use nav_correction::estimate::{Estimate, Estimator, FixedNoise, Gaussian, Measurement, WindowSource};
use nav_correction::evaluate::azimuth_drift::{compare_on_flight, default_scenario, FlightConfig};
use nav_correction::measure::{DissSample, InsSample};
use nav_correction::model::channel3::{DV, EPS, PHI};
use nav_correction::model::platform::{DVX, DVY, EZ, PSI};
use nav_correction::model::{
    transition, Channel3, Channel3Params, Discretisation, ErrorModel, FlightConditions, Platform11, PlatformParams,
};
use proptest::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    <StandardNormal as Distribution<f64>>::sample(&StandardNormal, rng)
}

fn dyn3(m: &SMatrix<f64, 3, 3>) -> DMatrix<f64> {
    DMatrix::from_fn(3, 3, |i, j| m[(i, j)])
}

fn h_dv() -> DMatrix<f64> {
    DMatrix::from_row_slice(1, 3, &[1.0, 0.0, 0.0])
}

// ---------------------------------------------------------------------------------------------
// reduced measurements: closed forms

/// DIGEST §11.3 / reference check h: for the 3-state model (4.3.10) (T50: +T/R, ε constant) with
/// H = [1 0 0], det S = g²T³ exactly; S is (4.3.11) with T51's 1 − gT²/R; S⁻¹'s rows are the
/// reduced measurements (4.3.12) and r₂* = 2r/(g²T²) (4.3.13) — in the seed's minute units and
/// in SI.
#[test]
fn det_s_and_reduced_measurements_match_the_closed_form() {
    for (g, t, r_e) in [(35_316.0, 1.0, 6.371e6), (9.81, 60.0, 6.371e6)] {
        let phi = seed_4_3_10_phi(g, t, r_e);
        let d = det_s(&h_dv(), &phi).unwrap();
        let want = g * g * t * t * t;
        assert!((d - want).abs() <= 1e-12 * want, "det S = {d}, g²T³ = {want}");
        let s = reduced_matrix(&h_dv(), &phi).unwrap();
        let expect = DMatrix::from_row_slice(3, 3, &[1.0, 0.0, 0.0, 1.0, -g * t, 0.0, 1.0 - g * t * t / r_e, -2.0 * g * t, -g * t * t]);
        assert!((&s - &expect).abs().max() <= 1e-12 * g * t * t, "S = {s}");
        let inv = ReducedInverse::new(&s).unwrap();
        assert!((inv.det() - want).abs() <= 1e-12 * want);
        let a = 1.0 / (g * t * t);
        let rows = [[1.0, 0.0, 0.0], [1.0 / (g * t), -1.0 / (g * t), 0.0], [-(a + 1.0 / r_e), 2.0 * a, -a]];
        for (i, row) in rows.iter().enumerate() {
            for (j, v) in row.iter().enumerate() {
                let got = inv.inverse()[(i, j)];
                assert!((got - v).abs() <= 1e-9 * v.abs().max(1e-30), "S⁻¹[{i},{j}] = {got}, (4.3.12) {v}");
            }
        }
        // T62: (S⁻¹)ᵢⱼ = Aⱼᵢ/det S — the (3, 1) entry from the cofactor of s₁₃
        let cof_13 = s[(1, 0)] * s[(2, 1)] - s[(1, 1)] * s[(2, 0)];
        assert!((inv.inverse()[(2, 0)] - cof_13 / d).abs() <= 1e-9 * (cof_13 / d).abs());
        let r = 2500.0;
        let rs = inv.reduced_noise(r).unwrap();
        assert!((rs[1] - 2.0 * r / (g * g * t * t)).abs() <= 1e-12 * rs[1], "(4.3.13): {}", rs[1]);
        assert_eq!(rs[0], r);
    }
}

/// T63: the nonstationary S_k stacks H, HΦ_{k+1,k}, HΦ_{k+2,k+1}Φ_{k+1,k} — the later transition
/// on the left. Two non-commuting transitions tell the orders apart; constant Φ's give S.
#[test]
fn nonstationary_s_puts_the_later_transition_on_the_left() {
    let phi0 = seed_4_3_10_phi(9.81, 60.0, 6.371e6);
    let mut phi1 = phi0.clone();
    phi1[(1, 2)] = 30.0; // another tilt/drift coupling
    phi1[(0, 1)] = -400.0;
    let s = reduced_matrix_nonstationary(&h_dv(), &[phi0.clone(), phi1.clone()]).unwrap();
    let third = h_dv() * &phi1 * &phi0;
    let printed = h_dv() * &phi0 * &phi1;
    assert!((s.row(2) - third.row(0)).abs().max() < 1e-9);
    assert!((s.row(2) - printed.row(0)).abs().max() > 1.0, "the orders must differ for this test to mean anything");
    let stationary = reduced_matrix_nonstationary(&h_dv(), &[phi0.clone(), phi0.clone()]).unwrap();
    assert_eq!(stationary, reduced_matrix(&h_dv(), &phi0).unwrap());
}

fn channel3_phi(mu_per_s: f64, t: f64) -> (Channel3, DMatrix<f64>, SMatrix<f64, 3, 2>) {
    let m = Channel3::new(Channel3Params { drift_markov_per_s: mu_per_s, ..Default::default() }).unwrap();
    let phi = transition(&m.system_matrix(&FlightConditions::default()), t, Discretisation::Exact);
    (m, dyn3(&phi), m.noise_input(t, Discretisation::Exact))
}

/// Noise-free: the reduced measurement of every non-overlapping block is the state at the block's
/// first sample, and the scalar filter (q = 0, tiny r) returns it.
#[test]
fn noise_free_reduced_measurement_recovers_the_state() {
    let (_, phi, _) = channel3_phi(0.01 / 60.0, 60.0);
    let mut x = DVector::from_vec(vec![0.7, -2e-4, 1.5e-7]);
    let mut xs = Vec::new();
    let mut z = Vec::new();
    for _ in 0..31 {
        xs.push(x.clone());
        z.push(x[DV]);
        x = &phi * x;
    }
    let inv = ReducedInverse::new(&reduced_matrix(&h_dv(), &phi).unwrap()).unwrap();
    let ys = inv.reduce_blocks(&z).unwrap();
    assert_eq!(ys.len(), 10, "31 samples make 10 blocks of 3; the partial one is left out");
    for (j, y) in ys.iter().enumerate() {
        for i in 0..3 {
            let want = xs[3 * j][i];
            assert!((y[i] - want).abs() <= 1e-7 * want.abs(), "block {j} state {i}: {} vs {want}", y[i]);
        }
    }
    let cfg = ScalarFilterConfig {
        measurement: h_dv(),
        transition: phi.clone(),
        meas_var: 1e-12,
        prior: vec![0.0; 3],
        prior_var: vec![1.0, 1e-6, 1e-12],
        process_noise: ProcessNoiseMode::Fixed(0.0),
    };
    let mut f = ScalarFilter::new(&cfg).unwrap();
    let mut last = None;
    for v in &z {
        if let Some(b) = f.push(*v).unwrap() {
            last = Some(b);
        }
    }
    let b = last.unwrap();
    assert_eq!((b.block, b.first_sample), (9, 27));
    for (i, (got, want)) in b.estimate.iter().zip(xs[27].iter()).enumerate() {
        assert!((got - want).abs() <= 1e-6 * want.abs(), "component {i}: {got} vs {want}");
    }
}

// ---------------------------------------------------------------------------------------------
// the scalar filter against the full Kalman filter (Monte Carlo)

struct Mc {
    /// RMSE per component: scalar filter, full KF.
    scalar: [f64; 3],
    kalman: [f64; 3],
    /// Final q̂ of each component, mean over runs; every q̂ seen ≥ 0.
    q_final: [f64; 3],
    q_min: f64,
    /// (4.3.7) r* per component.
    r_star: [f64; 3],
}

/// Noise of a Monte-Carlo case of (1.3.5): drift μ and stationary σ, accelerometer and
/// measurement noise (SI), sample period T.
struct Case {
    mu: f64,
    drift_std: f64,
    accel_std: f64,
    meas_std: f64,
    t: f64,
}

/// `runs` flights of `samples` samples of (1.3.5) (exact discretisation), z = δV + v. The scalar
/// filter's estimate of the block's first sample is propagated to the block's last sample and
/// compared with the full KF's filtered estimate there: both have then used the same
/// measurements. RMSE over the blocks ending after 100 min (DIGEST §14(e): steps 100–600).
fn monte_carlo(c: &Case, runs: usize, samples: usize, seed: u64) -> Mc {
    let Case { mu, drift_std, accel_std, meas_std, t } = *c;
    let (model, phi, g) = channel3_phi(mu, t);
    let phi_s: SMatrix<f64, 3, 3> = SMatrix::from_fn(|i, j| phi[(i, j)]);
    let p0 = [1.0f64, 2e-4, drift_std];
    let q_w = SMatrix::<f64, 2, 2>::new(accel_std * accel_std, 0.0, 0.0, drift_std * drift_std);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut se_s, mut se_k, mut n) = ([0.0; 3], [0.0; 3], 0.0);
    let mut q_final = [0.0; 3];
    let mut q_min = f64::INFINITY;
    let mut r_star = [0.0; 3];
    // the scalar filter's prior is that of x₁ (its first block's state)
    let p1 = phi_s * SMatrix::<f64, 3, 3>::from_diagonal(&nalgebra::Vector3::from(p0.map(|v| v * v))) * phi_s.transpose()
        + g * q_w * g.transpose();
    for _ in 0..runs {
        let mut x = nalgebra::Vector3::new(p0[0] * normal(&mut rng), p0[1] * normal(&mut rng), p0[2] * normal(&mut rng));
        let prior =
            Gaussian { t_s: 0.0, x: nalgebra::Vector3::zeros(), p: SMatrix::from_diagonal(&nalgebra::Vector3::from(p0.map(|v| v * v))) };
        let adapter = FixedNoise::<2, 1>::new(q_w, None).unwrap();
        let mut kf = Estimator::new("kf", model, Discretisation::Exact, adapter, WindowSource::Fixed(1), prior).unwrap();
        let cfg = ScalarFilterConfig {
            measurement: h_dv(),
            transition: phi.clone(),
            meas_var: meas_std * meas_std,
            prior: vec![0.0; 3],
            prior_var: (0..3).map(|i| p1[(i, i)]).collect(),
            process_noise: ProcessNoiseMode::Adaptive { window: None },
        };
        let mut sf = ScalarFilter::new(&cfg).unwrap();
        for (i, r) in r_star.iter_mut().enumerate() {
            *r = sf.reduced_noise()[i];
        }
        let mut q_last = [0.0; 3];
        for k in 1..=samples {
            let w = nalgebra::Vector2::new(accel_std * normal(&mut rng), drift_std * normal(&mut rng));
            x = phi_s * x + g * w;
            let z = x[DV] + meas_std * normal(&mut rng);
            let meas =
                Measurement { z: Vector1::new(z), h: SMatrix::<f64, 1, 3>::new(1.0, 0.0, 0.0), r: Matrix1::new(meas_std * meas_std) };
            kf.step(t * k as f64, &FlightConditions::default(), Some(&meas)).unwrap();
            if let Some(b) = sf.push(z).unwrap() {
                for (i, q) in b.q.iter().enumerate() {
                    q_min = q_min.min(*q);
                    q_last[i] = *q;
                }
                if k as f64 * t > 6000.0 {
                    let xb = nalgebra::Vector3::from_iterator(b.estimate.iter().copied());
                    let at_end = phi_s * phi_s * xb;
                    for i in 0..3 {
                        se_s[i] += (at_end[i] - x[i]).powi(2);
                        se_k[i] += (kf.state()[i] - x[i]).powi(2);
                    }
                    n += 1.0;
                }
            }
        }
        for i in 0..3 {
            q_final[i] += q_last[i] / runs as f64;
        }
    }
    Mc { scalar: se_s.map(|s| (s / n).sqrt()), kalman: se_k.map(|s| (s / n).sqrt()), q_final, q_min, r_star }
}

/// DIGEST §14(e)'s low-noise case in SI (σ_v = 50 m/min, s_B = 1 m/min², A = 1e-5 rad/min,
/// β = 0.01/min, T = 1 min), 100 runs × 600 samples, seed 12345: the scalar filter (adaptive q̂)
/// against the full Kalman filter on the same data. Measured (release): RMSE ×11.1 on δV
/// (3.49 vs 0.315 m/s), ×54 on φ (3.2e-3 vs 5.95e-5 rad), ×137 on ε (1.27e-5 vs 9.3e-8 rad/s).
/// Why it loses this much: the drift's reduced noise per block, √r*_ε = 5.8e-5 rad/s, is 350× the
/// drift; its q* ≈ 1.6e-15 is 10⁶ below r*_ε, far under the adaptive estimate's statistical
/// floor (~r*·√(2/k)), so q̂_ε ≈ 6e-11 and the drift filter never averages; and (4.6.3) feeds
/// that reduced noise into δV's prediction through (Φ³)_{δV,ε} = −gT'²/2 ≈ −1.6e5 s² (≈ 9 m/s per
/// block). Asserted: it never beats the optimal filter, and stays within ×1.4 of the measured
/// factors. The det S lever of §4.6 (det S = g²T³): at T = 10 min the φ and ε factors shrink by
/// more than half (measured δV ×3.4, φ ×1.7, ε ×1.5).
#[test]
fn scalar_filter_rmse_within_a_factor_of_the_kalman_filter() {
    let low = Case { mu: 0.01 / 60.0, drift_std: 1e-5 / 60.0, accel_std: 1.0 / 3600.0, meas_std: 50.0 / 60.0, t: 60.0 };
    let mc = monte_carlo(&low, 100, 600, 12345);
    let ratio = [0, 1, 2].map(|i| mc.scalar[i] / mc.kalman[i]);
    eprintln!("T = 1 min: RMSE scalar {:?} vs KF {:?}; ratio {ratio:?}; q̂ {:?}, r* {:?}", mc.scalar, mc.kalman, mc.q_final, mc.r_star);
    for ((i, name), stated) in [(DV, "δV"), (PHI, "φ"), (EPS, "ε")].into_iter().zip([11.1, 54.1, 137.4]) {
        assert!(ratio[i] > 1.0, "{name}: the scalar filter cannot beat the optimal filter (ratio {})", ratio[i]);
        assert!(
            ratio[i] < 1.4 * stated,
            "{name}: scalar RMSE {} is ×{:.1} the KF's {} (stated ×{stated})",
            mc.scalar[i],
            ratio[i],
            mc.kalman[i]
        );
    }
    assert!(mc.q_min >= 0.0, "q̂ went negative: {}", mc.q_min);
    let long = monte_carlo(&Case { t: 600.0, ..low }, 100, 600, 12345);
    let ratio_long = [0, 1, 2].map(|i| long.scalar[i] / long.kalman[i]);
    eprintln!("T = 10 min: ratio {ratio_long:?}");
    for (i, name) in [(PHI, "φ"), (EPS, "ε")] {
        assert!(
            ratio_long[i] > 1.0 && ratio_long[i] < 0.5 * ratio[i],
            "{name}: ×{:.1} at T = 10 min vs ×{:.1} at 1 min",
            ratio_long[i],
            ratio[i]
        );
    }
}

/// V6/T61: with a drift whose reduced process noise dominates its reduced measurement noise, the
/// adaptive q̂ of the drift component (no known inputs: its row of Φ³ is diagonal) converges to
/// the true reduced q* = σ²(1 − e^(−2μ·3T)) of the block-to-block model; without process noise
/// it stays near 0 (the clip at 0 active) — never negative either way. 20 runs × 600 samples.
#[test]
fn adaptive_q_converges_to_the_reduced_process_noise() {
    let (mu, sigma, t) = (1.0 / 600.0, 1e-5, 60.0);
    let case = Case { mu, drift_std: sigma, accel_std: 1e-6, meas_std: 0.01, t };
    let mc = monte_carlo(&case, 20, 600, 777);
    let q_true = sigma * sigma * (1.0 - (-2.0 * mu * 3.0 * t).exp());
    eprintln!("q̂_ε = {:.4e}, q* = {q_true:.4e}, r*_ε = {:.3e}", mc.q_final[EPS], mc.r_star[EPS]);
    assert!(q_true > 50.0 * mc.r_star[EPS], "the case must be process-noise dominated");
    assert!((mc.q_final[EPS] / q_true - 1.0).abs() < 0.15, "q̂ {:.4e} vs q* {q_true:.4e}", mc.q_final[EPS]);
    assert!(mc.q_min >= 0.0);
    // no drift noise: q* = 0, and q̂ ends a small fraction of r*
    let quiet = monte_carlo(&Case { drift_std: 0.0, ..case }, 20, 600, 778);
    eprintln!("quiet: q̂_ε = {:.3e}, r*_ε = {:.3e}", quiet.q_final[EPS], quiet.r_star[EPS]);
    assert!(quiet.q_min >= 0.0);
    assert!(quiet.q_final[EPS] < 0.1 * quiet.r_star[EPS], "q̂ {:.3e} with no process noise", quiet.q_final[EPS]);
}

// ---------------------------------------------------------------------------------------------
// bad input

#[test]
fn scalar_filter_bad_input_is_an_error() {
    let (_, phi, _) = channel3_phi(0.0, 60.0);
    let mut nan_phi = phi.clone();
    nan_phi[(1, 1)] = f64::NAN;
    assert!(matches!(reduced_matrix(&h_dv(), &nan_phi), Err(ScalarError::NonFinite { .. })));
    assert!(matches!(reduced_matrix(&DMatrix::from_row_slice(2, 3, &[1.0; 6]), &phi), Err(ScalarError::Dimension { .. })));
    assert!(matches!(reduced_matrix_nonstationary(&h_dv(), std::slice::from_ref(&phi)), Err(ScalarError::Dimension { .. })));
    assert!(matches!(reduced_matrix_nonstationary(&h_dv(), &[]), Err(ScalarError::Invalid { .. })));
    // measuring the drift alone sees neither δV nor φ: S is singular, and the error says so
    let h_eps = DMatrix::from_row_slice(1, 3, &[0.0, 0.0, 1.0]);
    let err = ReducedInverse::new(&reduced_matrix(&h_eps, &phi).unwrap()).unwrap_err();
    assert!(matches!(err, ScalarError::Singular { n: 3, .. }), "{err}");
    assert!(err.to_string().contains("condition number"), "{err}");
    // nearly singular: the condition number is stated
    let s = DMatrix::from_row_slice(2, 2, &[1.0, 1.0, 1.0, 1.0 + 1e-14]);
    let err = ReducedInverse::new(&s).unwrap_err();
    assert!(matches!(err, ScalarError::Singular { cond, .. } if cond > 1e12), "{err}");
    let inv = ReducedInverse::new(&reduced_matrix(&h_dv(), &phi).unwrap()).unwrap();
    assert!(matches!(inv.reduce_blocks(&[1.0, 2.0]), Err(ScalarError::TooShort { got: 2, need: 3 })));
    assert!(matches!(inv.reduce(&[1.0, f64::NAN, 0.0]), Err(ScalarError::NonFinite { .. })));
    assert!(matches!(inv.reduced_noise(0.0), Err(ScalarError::Invalid { .. })));
    let mut cfg = ScalarFilterConfig {
        measurement: h_dv(),
        transition: phi.clone(),
        meas_var: 1.0,
        prior: vec![0.0; 3],
        prior_var: vec![1.0; 3],
        process_noise: ProcessNoiseMode::Adaptive { window: Some(0) },
    };
    assert!(matches!(ScalarFilter::new(&cfg), Err(ScalarError::Invalid { .. })));
    cfg.process_noise = ProcessNoiseMode::Fixed(-1.0);
    assert!(matches!(ScalarFilter::new(&cfg), Err(ScalarError::Invalid { .. })));
    cfg.process_noise = ProcessNoiseMode::Adaptive { window: None };
    cfg.prior_var = vec![1.0; 2];
    assert!(matches!(ScalarFilter::new(&cfg), Err(ScalarError::Dimension { .. })));
    cfg.prior_var = vec![1.0; 3];
    cfg.meas_var = f64::NAN;
    assert!(matches!(ScalarFilter::new(&cfg), Err(ScalarError::Invalid { .. })));
    cfg.meas_var = 1.0;
    // a refused sample leaves the filter as it was: a twin that never saw it agrees bitwise
    let mut f = ScalarFilter::new(&cfg).unwrap();
    let mut twin = ScalarFilter::new(&cfg).unwrap();
    let z = [0.3, -0.1, 0.2, 0.5, 0.4, 0.1];
    let mut out = (Vec::new(), Vec::new());
    for (k, v) in z.iter().enumerate() {
        if k == 4 {
            assert!(matches!(f.push(f64::NAN), Err(ScalarError::NonFinite { .. })));
        }
        out.0.extend(f.push(*v).unwrap());
        out.1.extend(twin.push(*v).unwrap());
    }
    assert_eq!(out.0, out.1);
    assert_eq!(out.0.len(), 2);
    let mut kf = ScalarKalman::new(0.0, 1.0, ProcessNoiseMode::Fixed(0.0)).unwrap();
    assert!(matches!(kf.update(1.0, 0.0, 1.0, 0.0), Err(ScalarError::Invalid { .. })));
    assert!(matches!(kf.update(f64::INFINITY, 0.0, 1.0, 1.0), Err(ScalarError::NonFinite { .. })));
    assert_eq!((kf.updates(), kf.estimate(), kf.variance()), (0, 0.0, 1.0));
    assert!(ScalarKalman::new(f64::NAN, 1.0, ProcessNoiseMode::Fixed(0.0)).is_err());
    assert!(ScalarKalman::new(0.0, -1.0, ProcessNoiseMode::Fixed(0.0)).is_err());
}

// ---------------------------------------------------------------------------------------------
// the azimuth-drift model (4.7.3)

/// T64: the printed second term z^y_{k+4} would need a sixth sample and leave k+2 out. The
/// structure is five consecutive cross-track samples k−1 … k+3 and two along-track ones k−1, k,
/// and stacking puts sample k+m's measurement (and its row propagated over m + 1 periods) at the
/// term that names it.
#[test]
fn azimuth_drift_terms_follow_the_t64_index_structure() {
    let cross: Vec<i32> = TERMS.iter().filter(|t| t.axis == Axis::Cross).map(|t| t.offset).collect();
    let along: Vec<i32> = TERMS.iter().filter(|t| t.axis == Axis::Along).map(|t| t.offset).collect();
    assert_eq!(cross, vec![3, 2, 1, 0, -1], "a₁…a₅ multiply z^y_{{k+3}}, z^y_{{k+2}}, z^y_{{k+1}}, z^y_k, z^y_{{k−1}}");
    assert_eq!(along, vec![0, -1]);
    assert!(TERMS.iter().all(|t| t.offset <= 3), "no term beyond k+3 (the printed k+4)");
    let span = TERMS.iter().map(|t| t.offset).max().unwrap() - TERMS.iter().map(|t| t.offset).min().unwrap() + 1;
    assert_eq!(span as usize, BLOCK_SAMPLES);
    assert_eq!(ESTIMATE_OFFSET, -1);
    assert_eq!(TERMS[REFERENCE_TERM], nav_correction::analysis::azimuth_drift::Term { axis: Axis::Cross, offset: -1 });
    // markers: sample m has z_cross = 10 + m, z_along = 20 + m; transitions scale the PSI column
    let samples: Vec<DriftSample> = (0..BLOCK_SAMPLES).map(|m| marker_sample(m, 100.0 * m as f64)).collect();
    let b = stack_block(&samples).unwrap();
    assert_eq!(b.z, [14.0, 13.0, 12.0, 11.0, 10.0, 21.0, 20.0]);
    // term 1 (a₂, z^y_{k+2}) is sample 3 propagated through samples 0, 1, 2 (×2 on ψ each)
    assert_eq!(b.stacked[1][PSI], 8.0);
    assert_eq!(b.stacked[0][PSI], 16.0);
    assert_eq!(b.stacked[4][PSI], 1.0);
    assert_eq!((b.t_state_s, b.t_available_s), (0.0, 500.0));
    // a dropout in any of the five samples and the block is refused
    let mut gap = samples.clone();
    gap[2].valid = false;
    assert!(stack_block(&gap).is_err());
    assert!(stack_block(&samples[..4]).is_err());
}

fn marker_sample(m: usize, t0: f64) -> DriftSample {
    let mut transition = [[0.0; STATES]; STATES];
    for (i, row) in transition.iter_mut().enumerate() {
        row[i] = if i == PSI { 2.0 } else { 1.0 };
    }
    let mut row_cross = [0.0; STATES];
    row_cross[PSI] = 1.0;
    let mut row_along = [0.0; STATES];
    row_along[DVY] = 1.0;
    DriftSample {
        t_start_s: t0,
        t_end_s: t0 + 100.0,
        z_along: 20.0 + m as f64,
        z_cross: 10.0 + m as f64,
        row_along,
        row_cross,
        k_along: -200.0,
        k_cross: 0.0,
        var_along: 1e-4,
        var_cross: 1e-4,
        transition,
        diss_samples: 100,
        mean_speed_mps: 200.0,
        raw_var_cross: 0.04,
        valid: true,
        ext: None,
    }
}

/// A noise-free synthetic flight through the sampler: INS at 10 Hz, 200 m/s north, a 60 s turn
/// of 0.02 rad/s in the middle of the block; the INS errors follow the sampler's own model
/// (`ins_step_transition`) exactly and each DISS sample is built so that INS − DISS is exactly
/// the linear measurement.
/// Returns the block and the true state at its first sample.
fn noise_free_block(x0: [f64; STATES]) -> (Block, [f64; STATES]) {
    let cfg = SamplerConfig::default();
    let model = Platform11::new(PlatformParams::default()).unwrap();
    let mut sampler = DriftSampler::new(cfg).unwrap();
    let mut x = SMatrix::<f64, STATES, 1>::from_column_slice(&x0);
    let (dt, v) = (0.1, 200.0);
    let mut samples = Vec::new();
    let mut prev: Option<InsSample> = None;
    let mut yaw = std::f64::consts::FRAC_PI_2;
    for k in 0..=3000 {
        let t = k as f64 * dt;
        let rate = if (120.0..180.0).contains(&t) { 0.02 } else { 0.0 };
        let ins_truth = crate::common::level_turning_ins(t, yaw, v, rate);
        if let Some(p) = prev {
            x = ins_step_transition(&model, &p, &ins_truth, cfg.discretisation).unwrap() * x;
        }
        // the INS velocity is the one the propagation's conditions came from; the DISS sample
        // below carries the errors
        let ins = ins_truth;
        samples.extend(sampler.push_ins(&ins).unwrap());
        // DISS: v_D with v_I − v_D = [δVx + ψ v_DN, δVy − ψ v_DE] (the pipeline's model, k = 0)
        let psi = x[PSI];
        let (vie, vin) = (ins.vel_enu_mps[0], ins.vel_enu_mps[1]);
        let (ve, vn) = (vie - x[DVX], vin - x[DVY]);
        let vde = (ve - psi * vn) / (1.0 + psi * psi);
        let vdn = vn + psi * vde;
        let d = DissSample {
            stamp_s: t,
            ground_speed_mps: vde.hypot(vdn),
            drift_angle_rad: vdn.atan2(vde) - ins.yaw_rad,
            speed_std_mps: 0.1,
            drift_angle_std_rad: 1e-3,
        };
        sampler.push_diss(&d).unwrap();
        prev = Some(ins_truth);
        yaw += rate * dt;
    }
    let blocks = blocks_of(&samples);
    assert_eq!(blocks.len(), 1, "{} samples", samples.len());
    (blocks[0].clone(), x0)
}

/// Noise-free recovery, and the documented bias when εz is not in the row space of the 7
/// samples: ε̂z − εz = (aS − e_εz)·x exactly, (aS)_εz − 1 = −n̂²_εz, and ‖(aS − e)D‖ = d_εz|n̂_εz|.
#[test]
fn noise_free_azimuth_drift_has_its_documented_bias() {
    let x0 = [0.3, -0.2, 1e-4, -1e-4, 1e-3, 1.6e-7, -1e-7, 3e-7];
    let (b, x) = noise_free_block(x0);
    let m = model_coefficients(&b, &DEFAULT_NOMINAL).unwrap();
    let est: f64 = m.a.iter().zip(&b.z).map(|(a, z)| a * z).sum();
    let predicted = x[EZ] + m.bias_row.iter().zip(&x).map(|(r, v)| r * v).sum::<f64>();
    eprintln!("ε̂z = {est:.6e} (truth {:.3e}), predicted by the bias row {predicted:.6e}; |n̂_εz| = {:.3e}", x[EZ], m.null_ez_share);
    eprintln!("null direction {:?}", m.null_direction);
    assert!(!m.in_row_space, "a 5-min block on this trajectory does not determine εz");
    assert!((est - predicted).abs() <= 1e-6 * x[EZ].abs(), "{est} vs {predicted}");
    assert!((m.bias_row[EZ] + m.null_ez_share.powi(2)).abs() < 1e-9, "shrinkage {} vs −n̂² {}", m.bias_row[EZ], -m.null_ez_share.powi(2));
    let bias_sd = m.bias_row.iter().zip(&DEFAULT_NOMINAL).map(|(r, d)| (r * d).powi(2)).sum::<f64>().sqrt();
    assert!((bias_sd - DEFAULT_NOMINAL[EZ] * m.null_ez_share).abs() <= 1e-6 * bias_sd, "{bias_sd}");
    assert!((m.degree.bias_var - bias_sd * bias_sd).abs() <= 1e-9 * bias_sd * bias_sd);
}

/// When εz *is* determined by the 7 samples (here: a stacked S whose null direction has no εz
/// component), the combination is unbiased and noise-free data give εz exactly.
#[test]
fn noise_free_azimuth_drift_recovered_when_observable() {
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    let d = DEFAULT_NOMINAL;
    // the null direction (scaled) with no εz share
    let mut n = DVector::from_fn(STATES, |_, _| normal(&mut rng));
    n[EZ] = 0.0;
    n /= n.norm();
    let m = DMatrix::from_fn(7, STATES, |_, _| normal(&mut rng));
    let sd = &m - &m * &n * n.transpose(); // S·D with S·D·n = 0
    let stacked: Vec<[f64; STATES]> = (0..7).map(|i| std::array::from_fn(|j| sd[(i, j)] / d[j])).collect();
    let x: Vec<f64> = d.iter().map(|di| di * normal(&mut rng)).collect();
    let z: [f64; 7] = std::array::from_fn(|i| (0..STATES).map(|j| stacked[i][j] * x[j]).sum());
    let mut transition = [[0.0; STATES]; STATES];
    for (i, r) in transition.iter_mut().enumerate() {
        r[i] = 1.0;
    }
    let b = Block {
        t_state_s: 0.0,
        t_available_s: 300.0,
        stacked,
        stacked_k: [0.0; 7],
        z,
        noise_var: [1e-4; 7],
        transition,
        mean_speed_mps: 200.0,
        raw_var_cross: 0.04,
    };
    let c = model_coefficients(&b, &d).unwrap();
    let est: f64 = c.a.iter().zip(&b.z).map(|(a, z)| a * z).sum();
    assert!(c.in_row_space, "|n̂_εz| = {}", c.null_ez_share);
    assert!((est - x[EZ]).abs() <= 1e-9 * x[EZ].abs(), "{est} vs {}", x[EZ]);
    assert!(c.bias_row.iter().zip(&d).all(|(r, di)| (r * di).abs() < 1e-9 * d[EZ]), "{:?}", c.bias_row);
}

/// The degree of εz of a candidate is (4.3.9): on a square unbiased S it is exactly
/// `analysis::degree::numerical_degree`'s — checked on the I-11 example (λ₃ = 5.76e-6, DIGEST §9).
#[test]
fn candidate_degree_is_the_numerical_degree() {
    let (g, t, r_e) = (35_316.0, 1.0, 6.371e6);
    let phi = seed_4_3_10_phi(g, t, r_e);
    let moments = vec![60.0f64.powi(2), 2e-4f64.powi(2), 1e-5f64.powi(2)];
    let inp = DegreeInputs { meas_var: vec![2500.0], second_moment: Some(moments.clone()), ..Default::default() };
    let rep = numerical_degree(std::slice::from_ref(&phi), &h_dv(), &inp).unwrap();
    let s = reduced_matrix(&h_dv(), &phi).unwrap();
    let inv = ReducedInverse::new(&s).unwrap();
    let nominal: Vec<f64> = moments.iter().map(|v| v.sqrt()).collect();
    for i in 0..3 {
        let a: Vec<f64> = inv.inverse().row(i).iter().copied().collect();
        let deg = candidate_degree(&a, &s, &[2500.0; 3], &[1.0, 0.0, 0.0], 2500.0, i, &nominal).unwrap();
        let want = rep.lambda_moment.as_ref().unwrap()[i];
        assert!((deg.lambda - want).abs() <= 1e-9 * want, "component {i}: {} vs {want}", deg.lambda);
        assert!(deg.bias_var < 1e-20 * nominal[i].powi(2), "S⁻¹ is unbiased");
    }
    let l3 = candidate_degree(
        &inv.inverse().row(2).iter().copied().collect::<Vec<_>>(),
        &s,
        &[2500.0; 3],
        &[1.0, 0.0, 0.0],
        2500.0,
        2,
        &nominal,
    )
    .unwrap()
    .lambda;
    assert!((l3 - 5.763e-6).abs() < 0.002e-6, "λ₃ = {l3}");
}

/// The refinement's least squares recovers a known 7-term relation from exact data, and a large
/// ridge pulls it back to the initial set.
#[test]
fn refinement_recovers_a_known_relation() {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let truth = [1.5e-6, -3e-6, 2e-6, 4e-7, -1e-6, 5e-7, -5e-7];
    let template = marker_sample(0, 0.0);
    let samples: Vec<DriftSample> = (0..BLOCK_SAMPLES)
        .map(|m| DriftSample { t_start_s: 100.0 * m as f64, t_end_s: 100.0 * (m + 1) as f64, ..template.clone() })
        .collect();
    let base = stack_block(&samples).unwrap();
    let blocks: Vec<Block> = (0..40).map(|_| Block { z: std::array::from_fn(|_| 0.1 * normal(&mut rng)), ..base.clone() }).collect();
    let reference: Vec<f64> = blocks.iter().map(|b| truth.iter().zip(&b.z).map(|(a, z)| a * z).sum()).collect();
    let a = refine(&blocks, &reference, &[0.0; 7], 0.0).unwrap();
    for (got, want) in a.iter().zip(&truth) {
        assert!((got - want).abs() <= 1e-9 * want.abs(), "{a:?}");
    }
    let init = [1e-6; 7];
    let pulled = refine(&blocks, &reference, &init, 1e12).unwrap();
    assert!(pulled.iter().zip(&init).all(|(p, i)| (p - i).abs() < 1e-3 * i), "{pulled:?}");
    // 3 blocks cannot determine 7 coefficients without a ridge
    assert!(refine(&blocks[..3], &reference[..3], &[0.0; 7], 0.0).is_err());
    // the reference as a series: interpolated, and out of range is an error
    let series = Reference::Series(vec![(0.0, 1.0), (10.0, 3.0)]);
    assert_eq!(series.at(5.0).unwrap(), 2.0);
    assert!(series.at(11.0).is_err());
    assert!(Reference::Series(Vec::new()).at(0.0).is_err());
    assert_eq!(Reference::Calibration(2e-7).at(1e6).unwrap(), 2e-7);
}

#[test]
fn settling_time_is_where_the_estimate_stays_within_tolerance_for_the_hold() {
    let s = [(0.0, 0.0, 1.0), (10.0, 0.9, 1.0), (20.0, 1.5, 1.0), (30.0, 1.1, 1.0), (40.0, 0.85, 1.0), (50.0, 1.0, 1.0)];
    assert_eq!(settling_time(&s, 0.2, 0.0), Some(30.0));
    assert_eq!(settling_time(&s, 0.2, 20.0), Some(30.0));
    assert_eq!(settling_time(&s, 0.2, 21.0), None, "held 20 s only");
    assert_eq!(settling_time(&s[..3], 0.2, 0.0), None);
    assert_eq!(settling_time(&[], 0.2, 0.0), None);
}

#[test]
fn azimuth_drift_bad_input_is_an_error() {
    assert!(DriftSampler::new(SamplerConfig { period_s: 0.0, ..Default::default() }).is_err());
    assert!(DriftSampler::new(SamplerConfig { min_fill: 1.5, ..Default::default() }).is_err());
    assert!(DriftSampler::new(SamplerConfig { max_pair_gap_s: f64::NAN, ..Default::default() }).is_err());
    let mut s = DriftSampler::new(SamplerConfig::default()).unwrap();
    let ins = InsSample {
        t_s: 1.0,
        lat_rad: 0.9,
        lon_rad: 0.6,
        alt_m: 1000.0,
        vel_enu_mps: [0.0, 200.0, 0.0],
        specific_force_enu_mps2: [0.0, 0.0, 9.81],
        roll_rad: 0.0,
        pitch_rad: 0.0,
        yaw_rad: 1.57,
        platform_rate_rps: [0.0; 3],
    };
    s.push_ins(&ins).unwrap();
    assert!(s.push_ins(&ins).is_err(), "time not moving forward");
    assert!(s.push_ins(&InsSample { t_s: 2.0, lat_rad: f64::NAN, ..ins }).is_err());
    assert!(s.push_ins(&InsSample { t_s: 2.0, lat_rad: 1.5699, ..ins }).is_err(), "polar latitude");
    let d = DissSample { stamp_s: 1.0, ground_speed_mps: 200.0, drift_angle_rad: 0.0, speed_std_mps: 0.1, drift_angle_std_rad: 1e-3 };
    assert!(s.push_diss(&DissSample { ground_speed_mps: f64::INFINITY, ..d }).is_err());
    assert!(s.push_diss(&DissSample { speed_std_mps: 0.0, ..d }).is_err());
    s.push_diss(&d).unwrap();
    // too slow for track axes: left out, counted
    let mut slow = DriftSampler::new(SamplerConfig::default()).unwrap();
    slow.push_ins(&InsSample { vel_enu_mps: [0.0, 1.0, 0.0], ..ins }).unwrap();
    slow.push_diss(&d).unwrap();
    assert_eq!(slow.skipped(), 1);
    let b = stack_block(&(0..5).map(|m| marker_sample(m, 100.0 * m as f64)).collect::<Vec<_>>()).unwrap();
    let mut nan = b.clone();
    nan.stacked[2][0] = f64::NAN;
    assert!(model_coefficients(&nan, &DEFAULT_NOMINAL).is_err());
    assert!(model_coefficients(&b, &[0.0; STATES]).is_err());
    // the marker rows see only ψ and δVy: rank 2 < 7
    assert!(matches!(
        model_coefficients(&b, &DEFAULT_NOMINAL),
        Err(nav_correction::analysis::azimuth_drift::AzimuthDriftError::RankDeficient { rank: 2, .. })
    ));
    assert!(candidate_degree(&[1.0; 6], &b.stacked_matrix(), &[1.0; 7], &[1.0; STATES], 1.0, EZ, &DEFAULT_NOMINAL).is_err());
    assert!(candidate_degree(&[1.0; 7], &b.stacked_matrix(), &[0.0; 7], &[1.0; STATES], 1.0, EZ, &DEFAULT_NOMINAL).is_err());
    assert!(refine(std::slice::from_ref(&b), &[1.0, 2.0], &[0.0; 7], 1.0).is_err());
    assert!(refine(std::slice::from_ref(&b), &[f64::NAN], &[0.0; 7], 1.0).is_err());
    assert!(refine(&[b], &[1.0], &[0.0; 7], -1.0).is_err());
    let mut cfg = FlightConfig::new(default_scenario().unwrap(), 0.0);
    assert!(compare_on_flight(&cfg).is_err());
    cfg.hours = 1.0;
    cfg.periods_s.clear();
    assert!(compare_on_flight(&cfg).is_err());
    cfg.periods_s = vec![-60.0];
    assert!(compare_on_flight(&cfg).is_err());
}

// ---------------------------------------------------------------------------------------------
// the must-show comparison, at a reduced size

/// The issue-11 comparison on the built-in flight (DISS only, 90° turns every 15 min,
/// εz = 3e-7 rad/s), reduced to 2 h (1 h in debug builds). Measured on the full 4 h
/// (`navc analyze azimuth-drift`, docs/analysis.md): the pipeline filter with the drift modelled
/// as a random constant settles within 20 % at 1.75 h; no §4.7 variant settles. What this asserts
/// is the reason: every short-period §4.7 candidate's per-block error (the unresolved direction of
/// the 7 samples, plus the reduced noise) exceeds the drift itself, so averaging a few dozen blocks
/// cannot get within 20 %; and (release, 2 h) the filter ends within 20 % while no §4.7 row
/// settles.
#[test]
fn on_a_reduced_flight_the_filter_settles_and_no_reduced_measurement_variant_does() {
    let hours = if cfg!(debug_assertions) { 1.0 } else { 2.0 };
    let mut cfg = FlightConfig::new(default_scenario().unwrap(), hours);
    cfg.periods_s = vec![60.0, 300.0, 600.0];
    cfg.min_hold_s = 600.0;
    cfg.calibration = None;
    cfg.constant_drift_model = !cfg!(debug_assertions);
    let c = compare_on_flight(&cfg).unwrap();
    for r in &c.rows {
        eprintln!(
            "{:45} {:8} T {:?} settles {:?} final {:+.3e} ({:+.1} %) n {}",
            r.method, r.drift_model, r.period_s, r.settle_s, r.final_estimate, r.final_error_pct, r.estimates
        );
    }
    for k in &c.candidates {
        eprintln!(
            "{:24} rms noise {:.2e} rms bias {:.2e} λ {:.2e} λ(bias) {:.2e}",
            k.label, k.rms_noise, k.rms_bias, k.lambda, k.lambda_with_bias
        );
    }
    assert_eq!(c.truth_ez, 3e-7);
    let n_variants = if cfg.constant_drift_model { 2 } else { 1 };
    assert_eq!(c.rows.len(), n_variants * (1 + cfg.periods_s.len()));
    assert!(c.rows.iter().all(|r| r.final_estimate.is_finite() && r.estimates > 0));
    assert_eq!(c.rows.iter().filter(|r| r.selected).count(), n_variants);
    // εz is (nearly) the direction the 7 samples cannot see: the least-squares combination
    // leaves over 90 % of the drift's prior σ as bias, so a block adds almost nothing to the prior
    for k in &c.candidates {
        assert!(k.rms_bias > 0.9 * DEFAULT_NOMINAL[EZ], "{}: bias {:.2e} vs the prior σ {:.1e}", k.label, k.rms_bias, DEFAULT_NOMINAL[EZ]);
    }
    assert!(c.rows.iter().filter(|r| r.period_s.is_some()).all(|r| r.settle_s.is_none()), "a §4.7 row settled: update docs/analysis.md");
    if cfg.constant_drift_model {
        let kf = c.rows.iter().find(|r| r.drift_model == "constant" && r.period_s.is_none()).unwrap();
        assert!(kf.final_error_pct.abs() < 20.0, "filter (constant drift model) ends {:+.1} % off", kf.final_error_pct);
    }
}

/// `navc analyze azimuth-drift`: a short run prints the table; bad input exits 2 with a message.
#[test]
fn analyze_azimuth_drift_prints_the_table_and_refuses_bad_input() {
    let navc = |args: &[&str]| std::process::Command::new(env!("CARGO_BIN_EXE_navc")).args(args).output().expect("run navc");
    let out = navc(&["analyze", "azimuth-drift", "--hours", "0.5", "--periods", "300", "--no-calibration", "--no-constant-model"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("pipeline Kalman filter") && text.contains("§4.7") && text.contains("settles"), "{text}");
    for args in [
        &["analyze", "azimuth-drift", "--hours", "0"][..],
        &["analyze", "azimuth-drift", "--hours", "nan"][..],
        &["analyze", "azimuth-drift", "--scenario", "/nonexistent.yaml"][..],
        &["analyze", "azimuth-drift", "--periods", "-60"][..],
    ] {
        let out = navc(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
        assert!(!out.stderr.is_empty(), "{args:?}: no message");
    }
}

// ---------------------------------------------------------------------------------------------
// no input panics

fn any_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => -1e3f64..1e3,
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        1 => Just(0.0),
        1 => prop_oneof![Just(1e300), Just(-1e300), Just(1e-300)],
    ]
}

fn config() -> ProptestConfig {
    ProptestConfig { cases: 128, failure_persistence: None, ..ProptestConfig::default() }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn scalar_filter_never_panics(
        h in proptest::collection::vec(any_f64(), 1..5),
        phi in proptest::collection::vec(any_f64(), 1..17),
        r in any_f64(),
        p0 in proptest::collection::vec(any_f64(), 0..5),
        zs in proptest::collection::vec(any_f64(), 0..20),
        window in proptest::option::of(0usize..4),
        fixed in proptest::option::of(any_f64()),
    ) {
        let n = h.len();
        let hm = DMatrix::from_row_slice(1, n, &h);
        let k = ((phi.len() as f64).sqrt() as usize).max(1);
        let pm = DMatrix::from_fn(k, k, |i, j| phi[(i * k + j) % phi.len()]);
        let _ = reduced_matrix(&hm, &pm);
        let _ = det_s(&hm, &pm);
        let _ = reduced_matrix_nonstationary(&hm, &[pm.clone(), pm.clone()]);
        if let Ok(s) = reduced_matrix(&hm, &pm) {
            if let Ok(inv) = ReducedInverse::new(&s) {
                let _ = inv.reduce_blocks(&zs);
                let _ = inv.reduced_noise(r);
            }
        }
        let mode = match fixed { Some(q) => ProcessNoiseMode::Fixed(q), None => ProcessNoiseMode::Adaptive { window } };
        let cfg = ScalarFilterConfig { measurement: hm, transition: pm, meas_var: r, prior: vec![0.0; p0.len()], prior_var: p0.clone(), process_noise: mode };
        if let Ok(mut f) = ScalarFilter::new(&cfg) {
            for z in &zs {
                if let Ok(Some(b)) = f.push(*z) {
                    prop_assert!(b.estimate.iter().chain(&b.variance).all(|v| v.is_finite()));
                    prop_assert!(b.q.iter().all(|q| *q >= 0.0));
                }
            }
        }
        if let Ok(mut kf) = ScalarKalman::new(p0.first().copied().unwrap_or(0.0), r.abs(), mode) {
            for w in zs.windows(3) {
                let _ = kf.update(w[0], w[1], w[2], r);
                prop_assert!(kf.estimate().is_finite() && kf.variance().is_finite() && kf.variance() >= 0.0);
            }
        }
    }

    #[test]
    fn azimuth_drift_never_panics(
        vals in proptest::collection::vec(any_f64(), 56..80),
        z in proptest::collection::vec(any_f64(), 7),
        nominal in proptest::collection::vec(any_f64(), 8),
        refs in proptest::collection::vec(any_f64(), 1..4),
        ridge in any_f64(),
        ins in proptest::collection::vec(any_f64(), 12),
    ) {
        let stacked: Vec<[f64; STATES]> = (0..7).map(|i| std::array::from_fn(|j| vals[i * STATES + j])).collect();
        let zz: [f64; 7] = std::array::from_fn(|i| z[i]);
        let d: [f64; STATES] = std::array::from_fn(|i| nominal[i]);
        let mut transition = [[0.0; STATES]; STATES];
        for (i, r) in transition.iter_mut().enumerate() { r[i] = vals[i]; }
        let b = Block { t_state_s: vals[0], t_available_s: vals[1], stacked, stacked_k: [vals[9]; 7], z: zz, noise_var: std::array::from_fn(|i| vals[i + 2]), transition, mean_speed_mps: vals[9], raw_var_cross: vals[10] };
        let _ = model_coefficients(&b, &d);
        let _ = model_coefficients(&b, &DEFAULT_NOMINAL);
        let _ = candidate_degree(&z, &b.stacked_matrix(), &b.noise_var, &nominal, vals[11], EZ, &nominal);
        let blocks = vec![b.clone(); refs.len()];
        let _ = refine(&blocks, &refs, &zz, ridge);
        let series: Vec<(f64, f64, f64)> = refs.iter().map(|r| (*r, *r, ridge)).collect();
        let _ = settling_time(&series, ridge, vals[3]);
        let _ = Reference::Series(refs.iter().map(|r| (*r, *r)).collect()).at(ridge);
        let mut s = DriftSampler::new(SamplerConfig::default()).unwrap();
        let sample = InsSample {
            t_s: ins[0], lat_rad: ins[1], lon_rad: ins[2], alt_m: ins[3], vel_enu_mps: [ins[4], ins[5], 0.0],
            specific_force_enu_mps2: [ins[6], ins[7], 9.81], roll_rad: 0.0, pitch_rad: 0.0, yaw_rad: ins[8], platform_rate_rps: [0.0; 3],
        };
        let _ = s.push_ins(&sample);
        let _ = s.push_diss(&DissSample { stamp_s: ins[9], ground_speed_mps: ins[10], drift_angle_rad: ins[11], speed_std_mps: 0.1, drift_angle_std_rad: 1e-3 });
        let _ = s.push_ins(&InsSample { t_s: ins[0] + 60.0, ..sample });
    }
}
