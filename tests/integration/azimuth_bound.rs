//! Issue 21, item 4: the information about the azimuth drift εz (`analysis::drift_information`,
//! `evaluate::azimuth_bound`, `navc analyze azimuth-drift --bound`). Closed forms and constructed
//! cases for the accumulator (Fisher information = the inverse of the least-squares covariance,
//! the (4.3.7) reduced noise, the Kalman filter with Q = 0, data processing, monotone in time),
//! a Monte Carlo of the §4.7 estimate's exact error, a reduced flight, and the 4 h flights of
//! docs/analysis.md (~20 s each in release).

use nalgebra::{DMatrix, DVector};
use nav_correction::analysis::azimuth_drift::{
    model_coefficients, stack_block, DriftSample, DriftSampler, ExtSample, SamplerConfig, BLOCK_SAMPLES, DEFAULT_NOMINAL, EXT_STATES,
    STATES,
};
use nav_correction::analysis::degree::seed_4_3_10_phi;
use nav_correction::analysis::drift_information::{
    block_alone, block_terms, origin_transitions, sample_terms, time_to, AveragedS47, Information, Phi9, INFO_STATES, K_STATE,
};
use nav_correction::analysis::scalar::{reduced_matrix, ReducedInverse};
use nav_correction::evaluate::azimuth_bound::{bound_on_flight, prior_of, BoundConfig, BoundReport};
use nav_correction::evaluate::azimuth_drift::{default_scenario, racetrack_scenario};
use nav_correction::fusion::PipelineConfig;
use nav_correction::measure::DissSample;
use nav_correction::model::platform::{EZ, PSI};
use nav_correction::model::PlatformParams;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    <StandardNormal as Distribution<f64>>::sample(&StandardNormal, rng)
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
}

/// [(SᵀR⁻¹S)⁻¹] by plain normal equations (the reference the accumulator is held to).
fn ls_covariance(s: &DMatrix<f64>, var: &[f64]) -> DMatrix<f64> {
    let w = DMatrix::from_fn(s.nrows(), s.nrows(), |i, j| if i == j { 1.0 / var[i] } else { 0.0 });
    (s.transpose() * w * s).try_inverse().expect("full rank")
}

// ---------------------------------------------------------------------------------------------
// the accumulator: closed forms and constructed cases

/// The Fisher information of a full-rank set of rows is the inverse of the weighted
/// least-squares estimator's covariance, component by component (Cramér–Rao, attained); with a
/// prior it is the Bayesian posterior; on the I-11 example (DIGEST §9) the marginal variance of each
/// component is the (4.3.7) reduced noise r* of S⁻¹'s row, r₂* = 2r/(g²T²) in closed form.
#[test]
fn fisher_information_is_the_inverse_of_the_least_squares_covariance() {
    let mut rng = ChaCha8Rng::seed_from_u64(21);
    let (m, n) = (14, INFO_STATES);
    let scale: Vec<f64> = (0..n).map(|i| 10f64.powi(-(i as i32) % 7)).collect();
    let s = DMatrix::from_fn(m, n, |_, j| normal(&mut rng) / scale[j]);
    let var: Vec<f64> = (0..m).map(|_| 0.01 + normal(&mut rng).powi(2)).collect();
    let mut info = Information::new(&scale).unwrap();
    for i in 0..m {
        let row: Vec<f64> = s.row(i).iter().copied().collect();
        info.add(&row, var[i]).unwrap();
    }
    assert_eq!(info.rows(), m);
    let cov = ls_covariance(&s, &var);
    for c in 0..n {
        let mg = info.marginal(c).unwrap();
        assert_eq!(mg.rank, n);
        assert!(mg.null_share < 1e-9, "component {c}: null share {}", mg.null_share);
        assert!(rel(mg.sigma * mg.sigma, cov[(c, c)]) < 1e-8, "component {c}: {} vs {}", mg.sigma * mg.sigma, cov[(c, c)]);
        assert!(rel(mg.information, 1.0 / cov[(c, c)]) < 1e-8);
    }
    let j = info.matrix();
    let jw = s.transpose() * DMatrix::from_fn(m, m, |i, k| if i == k { 1.0 / var[i] } else { 0.0 }) * &s;
    for (a, b) in j.iter().zip(jw.iter()) {
        assert!((a - b).abs() <= 1e-9 * jw.abs().max(), "J = SᵀR⁻¹S");
    }
    // Bayesian: (P₀⁻¹ + J)⁻¹
    let prior: Vec<f64> = scale.iter().map(|d| 3.0 * d).collect();
    let post = (DMatrix::from_fn(n, n, |i, k| if i == k { prior[i].powi(-2) } else { 0.0 }) + jw).try_inverse().unwrap();
    for (c, p) in prior.iter().enumerate() {
        assert!(*p > 0.0);
        let got = info.posterior_sigma(&prior, c).unwrap();
        assert!(rel(got * got, post[(c, c)]) < 1e-8, "component {c}: {} vs {}", got * got, post[(c, c)]);
        assert!(got <= info.marginal(c).unwrap().sigma, "a prior never hurts");
    }

    // I-11: the square S of (4.3.11), minutes
    let (g, t, r_e, r) = (35_316.0, 1.0, 6.371e6, 2500.0);
    let phi = seed_4_3_10_phi(g, t, r_e);
    let s3 = reduced_matrix(&DMatrix::from_row_slice(1, 3, &[1.0, 0.0, 0.0]), &phi).unwrap();
    let r_star = ReducedInverse::new(&s3).unwrap().reduced_noise(r).unwrap();
    let mut i3 = Information::new(&[60.0, 2e-4, 1e-5]).unwrap();
    for i in 0..3 {
        i3.add(&[s3[(i, 0)], s3[(i, 1)], s3[(i, 2)]], r).unwrap();
    }
    for c in 0..3 {
        let v = i3.marginal(c).unwrap().sigma.powi(2);
        assert!(rel(v, r_star[c]) < 1e-8, "component {c}: {v} vs r* {}", r_star[c]);
    }
    assert!(rel(r_star[1], 2.0 * r / (g * g * t * t)) < 1e-12, "(4.3.13)");
}

/// A §4.7 block has 7 numbers for 8 unknowns: unless its null direction misses εz, no unbiased
/// estimate of εz exists (information 0, whatever the noise), and with a prior the block can
/// bring εz's σ no lower than d_εz·|n̂_εz| — the bias σ of `model_coefficients` (issue 11). When
/// the null direction misses εz, the information is 1/r* of the unique unbiased combination.
#[test]
fn seven_numbers_determine_ez_only_if_the_null_direction_misses_it() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let d = DEFAULT_NOMINAL;
    let var = [1e-4, 2e-4, 1e-4, 3e-4, 1e-4, 4e-4, 1e-4];
    for observable in [false, true] {
        let mut n = DVector::from_fn(STATES, |_, _| normal(&mut rng));
        if observable {
            n[EZ] = 0.0;
        }
        n /= n.norm();
        let m = DMatrix::from_fn(7, STATES, |_, _| normal(&mut rng));
        let sd = &m - &m * &n * n.transpose(); // S·D with S·D·n = 0
        let rows: Vec<[f64; STATES]> = (0..7).map(|i| std::array::from_fn(|j| sd[(i, j)] / d[j])).collect();
        for noise_scale in [1.0, 1e-12] {
            let mut info = Information::new(&d).unwrap();
            for (row, v) in rows.iter().zip(&var) {
                info.add(row, v * noise_scale).unwrap();
            }
            let mg = info.marginal(EZ).unwrap();
            assert_eq!(mg.rank, 7);
            assert!((mg.null_share - n[EZ].abs()).abs() < 1e-9, "null share {} vs |n̂_εz| {}", mg.null_share, n[EZ].abs());
            // the block on its own with the prior D
            let post = info.posterior_sigma(&d, EZ).unwrap();
            let block = block_of(&rows, &var.map(|v| v * noise_scale));
            let mc = model_coefficients(&block, &d).unwrap();
            assert!((mc.null_ez_share - n[EZ].abs()).abs() < 1e-9);
            if observable {
                assert!(mc.in_row_space);
                assert!(rel(mg.information, 1.0 / mc.degree.r_star) < 1e-6, "{} vs 1/r* {}", mg.information, 1.0 / mc.degree.r_star);
            } else {
                assert_eq!(mg.information, 0.0, "εz is not estimable from 7 numbers");
                assert!(mg.sigma.is_infinite());
                assert!(post > d[EZ] * n[EZ].abs() * (1.0 - 1e-6), "the block can't beat d|n̂_εz|: {post}");
                if noise_scale < 1e-6 {
                    // noise-free, the block's posterior σ is the §4.7 bias σ of issue 11
                    let bias_sd = mc.degree.bias_var.sqrt();
                    assert!(rel(post, d[EZ] * n[EZ].abs()) < 1e-4, "{post} vs d|n̂_εz| {}", d[EZ] * n[EZ].abs());
                    assert!(rel(bias_sd, d[EZ] * n[EZ].abs()) < 1e-6);
                }
            }
        }
    }
}

fn block_of(rows: &[[f64; STATES]], var: &[f64; 7]) -> nav_correction::analysis::azimuth_drift::Block {
    let mut transition = [[0.0; STATES]; STATES];
    for (i, r) in transition.iter_mut().enumerate() {
        r[i] = 1.0;
    }
    nav_correction::analysis::azimuth_drift::Block {
        t_state_s: 0.0,
        t_available_s: 300.0,
        stacked: rows.to_vec(),
        stacked_k: [0.0; 7],
        z: [0.0; 7],
        noise_var: *var,
        transition,
        mean_speed_mps: 200.0,
        raw_var_cross: 0.04,
    }
}

/// The posterior mean and σ of a constant component from rows taken back to the start are the
/// Kalman filter's estimate and √P with Q = 0, sample by sample (I-11 model, ε constant).
#[test]
fn posterior_is_the_kalman_filter_with_no_process_noise() {
    let (g, t, r_e, r) = (9.81, 60.0, 6.371e6, 0.05f64.powi(2));
    let phi = seed_4_3_10_phi(g, t, r_e);
    let prior = [1.0, 2e-4, 1e-7];
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let x0 = DVector::from_fn(3, |i, _| prior[i] * normal(&mut rng));
    let h = DMatrix::from_row_slice(1, 3, &[1.0, 0.0, 0.0]);
    // Kalman filter
    let mut xh = DVector::zeros(3);
    let mut p = DMatrix::from_diagonal(&DVector::from_iterator(3, prior.iter().map(|v| v * v)));
    let mut x = x0.clone();
    let mut to_origin = DMatrix::<f64>::identity(3, 3);
    let mut info = Information::new(&prior).unwrap();
    for k in 0..200 {
        if k > 0 {
            x = &phi * &x;
            xh = &phi * &xh;
            p = &phi * &p * phi.transpose();
            to_origin = &phi * &to_origin;
        }
        let z = x[0] + r.sqrt() * normal(&mut rng);
        let s = (&h * &p * h.transpose())[(0, 0)] + r;
        let kg = &p * h.transpose() / s;
        xh = &xh + &kg * (z - xh[0]);
        p = &p - &kg * &h * &p;
        let row = &h * &to_origin;
        info.add_measured(&[row[(0, 0)], row[(0, 1)], row[(0, 2)]], z, r).unwrap();
        if k % 20 == 19 {
            let (mean, sd) = info.posterior(&prior, 2).unwrap();
            assert!(rel(sd * sd, p[(2, 2)]) < 1e-6, "step {k}: σ² {} vs P {}", sd * sd, p[(2, 2)]);
            assert!((mean - xh[2]).abs() < 1e-4 * p[(2, 2)].sqrt(), "step {k}: {mean} vs KF {}", xh[2]);
        }
    }
    // and the unbiased least squares is within its σ of the truth at the end (n ≫ 3)
    let e = info.unbiased_estimate(2).unwrap().unwrap();
    assert!((e - x0[2]).abs() < 5.0 * info.marginal(2).unwrap().sigma, "{e} vs {}", x0[2]);
}

/// Information never falls as rows are added (σ monotone in time), averages of samples never
/// beat the samples (data processing), and merging two accumulators is adding their rows.
#[test]
fn information_never_falls_and_averages_never_beat_the_samples() {
    let mut rng = ChaCha8Rng::seed_from_u64(99);
    let n = 4;
    let scale = [1.0, 1e-3, 1e-5, 1.0];
    let rows: Vec<Vec<f64>> = (0..40).map(|_| (0..n).map(|j| normal(&mut rng) / scale[j]).collect()).collect();
    let (mut all, mut avg, mut first, mut second) = (
        Information::new(&scale).unwrap(),
        Information::new(&scale).unwrap(),
        Information::new(&scale).unwrap(),
        Information::new(&scale).unwrap(),
    );
    let prior = [2.0, 2e-3, 2e-5, 2.0];
    let mut last = f64::INFINITY;
    for (i, r) in rows.iter().enumerate() {
        all.add(r, 0.3).unwrap();
        if i < 20 {
            first.add(r, 0.3).unwrap()
        } else {
            second.add(r, 0.3).unwrap()
        }
        let now = all.posterior_sigma(&prior, 2).unwrap();
        assert!(now <= last * (1.0 + 1e-12), "σ rose: {now} after {last}");
        last = now;
        if i % 2 == 1 {
            let mean: Vec<f64> = (0..n).map(|j| 0.5 * (rows[i - 1][j] + r[j])).collect();
            avg.add(&mean, 0.15).unwrap();
        }
    }
    for c in 0..n {
        assert!(avg.marginal(c).unwrap().sigma >= all.marginal(c).unwrap().sigma * (1.0 - 1e-12), "component {c}");
        assert!(avg.posterior_sigma(&prior, c).unwrap() >= all.posterior_sigma(&prior, c).unwrap() * (1.0 - 1e-12));
    }
    first.merge(&second).unwrap();
    assert_eq!(first.rows(), 40);
    for c in 0..n {
        assert!(rel(first.marginal(c).unwrap().sigma, all.marginal(c).unwrap().sigma) < 1e-9);
    }
}

/// Earliest time from which a curve stays at or below the target.
#[test]
fn time_to_is_where_the_curve_stays_below_the_target() {
    let c = [(0.0, 5.0), (1.0, 2.0), (2.0, 3.0), (3.0, 1.0), (4.0, 0.5)];
    assert_eq!(time_to(&c, 2.5), Some(3.0));
    assert_eq!(time_to(&c, 10.0), Some(0.0));
    assert_eq!(time_to(&c, 0.1), None);
    assert_eq!(time_to(&[], 1.0), None);
}

// ---------------------------------------------------------------------------------------------
// through the sampler: a synthetic flight

/// 600 s north at 200 m/s with a 60 s turn, INS at 10 Hz, DISS with its stated noise; samplers
/// with the extended rows at the given periods.
fn synthetic_samples(periods: &[f64]) -> Vec<Vec<DriftSample>> {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let mut samplers: Vec<DriftSampler> = periods
        .iter()
        .map(|p| {
            DriftSampler::new(SamplerConfig {
                period_s: *p,
                model: PlatformParams { drift_markov_per_s: 0.0, ..Default::default() },
                extended: true,
                ..Default::default()
            })
            .unwrap()
        })
        .collect();
    let mut out = vec![Vec::new(); periods.len()];
    let (dt, v) = (0.1, 200.0);
    let mut yaw = std::f64::consts::FRAC_PI_2;
    for k in 0..=6000 {
        let t = k as f64 * dt;
        let rate = if (200.0..260.0).contains(&t) { 0.02 } else { 0.0 };
        let ins = crate::common::level_turning_ins(t, yaw, v, rate);
        let d = DissSample {
            stamp_s: t,
            ground_speed_mps: v + 0.1 * normal(&mut rng),
            drift_angle_rad: 1e-3 * normal(&mut rng),
            speed_std_mps: 0.1,
            drift_angle_std_rad: 1e-3,
        };
        for (s, o) in samplers.iter_mut().zip(out.iter_mut()) {
            o.extend(s.push_ins(&ins).unwrap());
            s.push_diss(&d).unwrap();
        }
        yaw += rate * dt;
    }
    out
}

fn stream_information(samples: &[DriftSample], prior: &[f64; INFO_STATES]) -> Information {
    let phis = origin_transitions(samples).unwrap();
    let mut info = Information::new(prior).unwrap();
    for (s, p) in samples.iter().zip(&phis) {
        for (h, z, v) in sample_terms(s, p).unwrap() {
            info.add_measured(&h, z, v).unwrap();
        }
    }
    info
}

/// On the sampler: the sample stream at 2T is averages of the stream at T, so its information
/// about every unknown is never more (σ monotone in T for nested periods); the §4.7 blocks, alone,
/// have none about εz; jointly they have no more than the samples they are made of; the DISS
/// scale factor's coefficient is −V along track and ≈ 0 across.
#[test]
fn on_the_sampler_coarser_periods_and_blocks_never_know_more() {
    let periods = [1.0, 2.0, 4.0, 60.0];
    let streams = synthetic_samples(&periods);
    let prior = prior_of(&PipelineConfig::default());
    let mut last_unb = 0.0;
    let mut last_bay = 0.0;
    for (p, st) in periods.iter().zip(&streams).take(3) {
        let mut info = stream_information(st, &prior);
        let unb = info.marginal(PSI).unwrap().sigma;
        let bay = info.posterior_sigma(&prior, EZ).unwrap();
        eprintln!("T = {p} s: {} samples, σ_ψ (unbiased) {unb:.4e}, σ_εz (Bayes) {bay:.6e}", st.len());
        assert!(unb >= last_unb * (1.0 - 1e-9) && bay >= last_bay * (1.0 - 1e-9), "T = {p}: σ fell with a coarser period");
        last_unb = unb;
        last_bay = bay;
    }
    let s = &streams[0][100];
    assert!(rel(s.k_along, -200.0) < 1e-2 && s.k_cross.abs() < 1.0, "k coefficients {} {}", s.k_along, s.k_cross);
    // 1-min blocks: alone, nothing about εz; jointly, no more than the 1-min samples
    let one_min = &streams[3];
    let phis = origin_transitions(one_min).unwrap();
    let mut joint = Information::new(&prior).unwrap();
    let mut blocks = 0;
    for (c, chunk) in one_min.chunks_exact(BLOCK_SAMPLES).enumerate() {
        if stack_block(chunk).is_err() {
            continue;
        }
        blocks += 1;
        let alone = block_alone(chunk, &prior).unwrap();
        assert_eq!(alone.marginal.information, 0.0, "block {c}");
        assert!(alone.posterior_sigma > 0.5 * prior[EZ], "block {c}: {}", alone.posterior_sigma);
        for (h, z, v) in block_terms(chunk, &phis[c * BLOCK_SAMPLES]).unwrap() {
            joint.add_measured(&h, z, v).unwrap();
        }
    }
    assert_eq!(blocks, 2);
    let used: Vec<DriftSample> = one_min[..2 * BLOCK_SAMPLES].to_vec();
    let mut samples = stream_information(&used, &prior);
    for c in [PSI, EZ, K_STATE] {
        assert!(joint.posterior_sigma(&prior, c).unwrap() >= samples.posterior_sigma(&prior, c).unwrap() * (1.0 - 1e-9), "state {c}");
    }
}

/// The §4.7 estimate's exact error (`AveragedS47`, the inverse-variance average of each block's
/// 8-state S⁺ value) against a Monte Carlo over the prior and the noise, on constructed blocks
/// whose true rows also see δφ and the DISS scale factor (which the 8-state combination ignores).
#[test]
fn averaged_s47_error_matches_a_monte_carlo() {
    let mut rng = ChaCha8Rng::seed_from_u64(47);
    let prior = prior_of(&PipelineConfig::default());
    // two blocks of 5 samples; every transition the identity (the state is the same throughout)
    let mk_rows = |rng: &mut ChaCha8Rng| -> ([f64; EXT_STATES], [f64; EXT_STATES], f64, f64) {
        let ra: [f64; EXT_STATES] = std::array::from_fn(|j| normal(rng) / prior[j] * 0.1);
        let rc: [f64; EXT_STATES] = std::array::from_fn(|j| normal(rng) / prior[j] * 0.1);
        (ra, rc, -200.0 * (1.0 + 0.01 * normal(rng)), 0.5 * normal(rng))
    };
    let mut eye = [[0.0; EXT_STATES]; EXT_STATES];
    for (i, r) in eye.iter_mut().enumerate() {
        r[i] = 1.0;
    }
    let mut eye8 = [[0.0; STATES]; STATES];
    for (i, r) in eye8.iter_mut().enumerate() {
        r[i] = 1.0;
    }
    let shapes: Vec<_> = (0..2 * BLOCK_SAMPLES).map(|_| mk_rows(&mut rng)).collect();
    let var: (f64, f64) = (1e-4, 4e-4);
    let sample = |m: usize, x: &[f64; INFO_STATES], rng: &mut ChaCha8Rng| -> DriftSample {
        let (ra, rc, ka, kc) = shapes[m];
        let dot = |r: &[f64; EXT_STATES]| (0..EXT_STATES).map(|j| r[j] * x[j]).sum::<f64>();
        DriftSample {
            t_start_s: 60.0 * m as f64,
            t_end_s: 60.0 * (m + 1) as f64,
            z_along: dot(&ra) + ka * x[K_STATE] + var.0.sqrt() * normal(rng),
            z_cross: dot(&rc) + kc * x[K_STATE] + var.1.sqrt() * normal(rng),
            row_along: std::array::from_fn(|j| ra[j]),
            row_cross: std::array::from_fn(|j| rc[j]),
            k_along: ka,
            k_cross: kc,
            var_along: var.0,
            var_cross: var.1,
            transition: eye8,
            diss_samples: 600,
            mean_speed_mps: 200.0,
            raw_var_cross: 0.04,
            valid: true,
            ext: Some(ExtSample { row_along: ra, row_cross: rc, transition: eye }),
        }
    };
    let draws = 4000;
    let mut se = 0.0;
    let mut predicted = f64::NAN;
    for _ in 0..draws {
        let x: [f64; INFO_STATES] = std::array::from_fn(|j| prior[j] * normal(&mut rng));
        let samples: Vec<DriftSample> = (0..2 * BLOCK_SAMPLES).map(|m| sample(m, &x, &mut rng)).collect();
        let mut avg = AveragedS47::new(prior, DEFAULT_NOMINAL).unwrap();
        for chunk in samples.chunks_exact(BLOCK_SAMPLES) {
            avg.add(chunk, &Phi9::identity()).unwrap();
        }
        assert_eq!(avg.blocks(), 2);
        se += (avg.estimate() - x[EZ]).powi(2);
        predicted = avg.rms_error();
    }
    let mc = (se / draws as f64).sqrt();
    eprintln!("§4.7 averaged: RMS error Monte Carlo {mc:.4e}, exact {predicted:.4e}");
    // 4000 draws: the RMS is within ~2 % (1σ ≈ 1/√(2·4000))
    assert!(rel(mc, predicted) < 0.05, "{mc} vs {predicted}");
}

/// Bad input is an error, never a panic.
#[test]
fn information_bad_input_is_an_error() {
    assert!(Information::new(&[]).is_err());
    assert!(Information::new(&[1.0, 0.0]).is_err());
    assert!(Information::new(&[1.0, f64::NAN]).is_err());
    let mut i = Information::new(&[1.0, 1.0]).unwrap();
    assert!(i.add(&[1.0], 1.0).is_err());
    assert!(i.add(&[1.0, f64::INFINITY], 1.0).is_err());
    assert!(i.add(&[1.0, 1.0], 0.0).is_err());
    assert!(i.add_measured(&[1.0, 1.0], f64::NAN, 1.0).is_err());
    assert_eq!(i.rows(), 0, "nothing added on an error");
    assert!(i.marginal(2).is_err());
    assert!(i.posterior_sigma(&[1.0], 0).is_err());
    assert!(i.posterior_sigma(&[1.0, -1.0], 0).is_err());
    // nothing added: no information, the prior
    assert_eq!(i.marginal(0).unwrap().information, 0.0);
    assert!(rel(i.posterior_sigma(&[2.0, 3.0], 1).unwrap(), 3.0) < 1e-12);
    assert!(i.unbiased_estimate(0).unwrap().is_none());
    assert!(i.merge(&Information::new(&[1.0, 2.0]).unwrap()).is_err());
    let sc = default_scenario().unwrap();
    let breaks: [fn(&mut BoundConfig); 5] = [
        |c: &mut BoundConfig| c.hours = 0.0,
        |c: &mut BoundConfig| c.target_sigma = -1.0,
        |c: &mut BoundConfig| c.periods_s.clear(),
        |c: &mut BoundConfig| c.fine_period_s = f64::NAN,
        |c: &mut BoundConfig| c.min_hold_s = -1.0,
    ];
    for f in breaks {
        let mut cfg = BoundConfig::new(sc.clone(), 0.1);
        f(&mut cfg);
        assert!(bound_on_flight(&cfg).is_err());
    }
    let s = synthetic_samples(&[60.0]).remove(0);
    let mut no_ext = s.clone();
    no_ext[0].ext = None;
    assert!(origin_transitions(&no_ext).is_err());
    assert!(block_terms(&s[..4], &Phi9::identity()).is_err());
}

// ---------------------------------------------------------------------------------------------
// flights

fn print(r: &BoundReport) {
    eprintln!(
        "full: Bayes {:?} s, CR {:?} s, batch |error| {:?} s; exponent {:.2}",
        r.full_time_bayes_s, r.full_time_unbiased_s, r.full_estimator.time_to_error_s, r.information_exponent
    );
    for f in &r.filters {
        eprintln!(
            "filter {} (k min degree {}): σ {:?} s, |error| {:?} s, end σ {:.2e} error {:+.2e}",
            f.drift_model, f.scale_factor_min_degree, f.time_to_sigma_s, f.time_to_error_s, f.final_sigma, f.final_error
        );
    }
    for p in &r.periods {
        eprintln!(
            "T {:5.0} s: {} blocks, λ {:.2e}, |n̂_εz| {:.3}, alone estimable {}, alone σ {:.2e}, joint Bayes {:?} s, joint |error| {:?} s, §4.7 RMS {:.2e}",
            p.period_s,
            p.blocks,
            p.lambda_with_bias,
            p.mean_null_share,
            p.alone_estimable_blocks,
            p.alone_posterior_sigma_median,
            p.joint_time_bayes_s,
            p.joint_estimator.time_to_error_s,
            p.s47_final_rms
        );
    }
    for w in &r.windows {
        eprintln!("windows {} s: {}/{} estimable, σ {:.2e}, time {:?}", w.window_s, w.estimable, w.windows, w.final_sigma, w.time_s);
    }
    eprintln!("{}", r.verdict);
}

/// What holds on every flight: no block alone knows anything about εz and the §4.7 average never
/// gets near the target; the blocks jointly never know more than the full data; the filter's σ
/// can be beaten by no more than the bound allows.
fn common_assertions(r: &BoundReport) {
    let full_end = r.full_curve.last().unwrap();
    for p in &r.periods {
        assert_eq!(p.alone_estimable_blocks, 0, "T = {}: a block determined εz", p.period_s);
        assert_eq!(p.alone_information, 0.0);
        assert!(p.alone_posterior_sigma_median > 0.5 * r.prior_sigma, "T = {}: {}", p.period_s, p.alone_posterior_sigma_median);
        assert!(p.s47_time_s.is_none(), "T = {}: the §4.7 average reached the target: update docs/analysis.md", p.period_s);
        assert!(p.s47_final_rms > 0.4 * r.prior_sigma, "T = {}: §4.7 RMS {}", p.period_s, p.s47_final_rms);
        let at = p.joint_final.t_s;
        let full_then = r.full_curve.iter().rev().find(|c| c.t_s <= at + 1e-6).unwrap();
        assert!(
            p.joint_final.bayes >= full_then.bayes * 0.999,
            "T = {}: blocks {} < full data {}",
            p.period_s,
            p.joint_final.bayes,
            full_then.bayes
        );
    }
    assert!(full_end.bayes <= full_end.unbiased * (1.0 + 1e-9), "the prior never hurts");
    if let (Some(b), Some(f)) = (r.bound_time_s, r.full_time_bayes_s) {
        assert!(b >= f - 1.0, "the blocks' bound {b} s before the full data's {f} s");
    }
}

/// A reduced run of the seed's flight (1 h; 0.6 h in debug builds): the full data reach the target
/// σ within ~0.5 h, the filter's σ as fast (no reduced method can be 2× faster), and the common
/// properties. The 4 h numbers are the two tests below and docs/analysis.md.
#[test]
fn on_a_reduced_seed_flight_no_reduced_measurement_can_beat_the_filter_twice() {
    let hours = if cfg!(debug_assertions) { 0.6 } else { 1.0 };
    let mut cfg = BoundConfig::new(default_scenario().unwrap(), hours);
    cfg.periods_s = vec![60.0, 300.0];
    cfg.windows_s = vec![900.0];
    cfg.min_hold_s = 300.0;
    let r = bound_on_flight(&cfg).unwrap();
    print(&r);
    common_assertions(&r);
    let full = r.full_time_bayes_s.expect("the full data reach 6e-8 within the flight");
    assert!(full < 0.6 * 3600.0, "full data: {full} s");
    let filter = r.filters[0].time_to_sigma_s.expect("the filter's σ reaches the target");
    assert!(filter >= full * 0.95, "the filter's σ ({filter} s) before the full data's bound ({full} s)");
    assert!(r.max_speedup.is_some_and(|s| s < 2.0), "max speedup {:?}", r.max_speedup);
}

/// `navc analyze azimuth-drift --bound`: a short run prints the three tables and the verdict; a bad
/// target exits 2.
#[test]
fn analyze_azimuth_drift_bound_prints_the_comparison() {
    let navc = |args: &[&str]| std::process::Command::new(env!("CARGO_BIN_EXE_navc")).args(args).output().expect("run navc");
    let out = navc(&["analyze", "azimuth-drift", "--bound", "--hours", "0.4", "--periods", "60,300"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    for want in [
        "Bayesian bound",
        "Cramér–Rao",
        "σ from P",
        "alone:",
        "independent windows",
        "verdict:",
        "σ: ",
        "§4.7 as specified",
        "actual error",
    ] {
        assert!(text.contains(want), "missing {want:?}:\n{text}");
    }
    let json = navc(&["analyze", "azimuth-drift", "--bound", "--hours", "0.2", "--periods", "60", "--json"]);
    assert!(json.status.success());
    let v: serde_json::Value = serde_json::from_slice(&json.stdout).expect("one JSON document");
    assert!(v["periods"].is_array() && v["verdict"].is_string() && v["full_curve"].is_array());
    for args in
        [&["analyze", "azimuth-drift", "--bound", "--target-sigma", "-1"][..], &["analyze", "azimuth-drift", "--bound", "--hours", "0"][..]]
    {
        let out = navc(args);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    }
}

/// docs/analysis.md, issue 21: the seed's flight over 4 h (`navc analyze azimuth-drift --bound`).
#[test]
fn seed_flight_4h_the_bound_and_the_filter() {
    let r = bound_on_flight(&BoundConfig::new(default_scenario().unwrap(), 4.0)).unwrap();
    print(&r);
    common_assertions(&r);
    // σ: the filter's P reaches 6e-8 as soon as the full data's bound (0.49 h vs 0.48 h): ×0.98
    let s = r.max_speedup.unwrap();
    assert!(s < 1.2, "max speedup {s}");
    // actual errors: the blocks jointly ≈ the full data ≈ the filter with k always estimated,
    // the filter as configured (k a consider state below degree 0.5) over 3× later
    let joint = r.joint_error_time_s.unwrap();
    let k = r.filters[1].time_to_error_s.unwrap();
    let deployed = r.filters[0].time_to_error_s.unwrap();
    assert!(joint < 1.2 * k && k < 1.2 * joint, "joint {joint} s, filter k {k} s");
    assert!(deployed > 3.0 * joint, "deployed {deployed} s vs joint {joint} s");
    assert!(r.filters[2].time_to_sigma_s.is_none(), "the Markov-model filter reached the target");
}

/// docs/analysis.md, issue 21: the racetrack flight (33.9° S, heading 225°, 180° turns) over 4 h.
#[test]
fn racetrack_flight_4h_the_bound_and_the_filter() {
    let r = bound_on_flight(&BoundConfig::new(racetrack_scenario().unwrap(), 4.0)).unwrap();
    print(&r);
    common_assertions(&r);
    let s = r.max_speedup.unwrap();
    assert!(s < 2.0, "max speedup {s}");
    let joint = r.joint_error_time_s.unwrap();
    let k = r.filters[1].time_to_error_s.unwrap();
    assert!(k < 1.5 * joint, "filter k {k} s vs joint {joint} s");
}
