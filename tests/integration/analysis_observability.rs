//! Observability and controllability (issue 5): the monograph's numbers reproduced by
//! `nav_correction::analysis::{criteria, degree}` (DIGEST §8, §9, §11.3, §14(a, d, h)).
//!
//! Units: the library is unit-agnostic and the models are SI. The seed's examples are stated in
//! metres and **minutes** (g = 35 316 m/min², β = 0.01 min⁻¹, T = 1 min); tests that check the
//! seed's raw-unit numbers build the matrices in minutes (said in each test), the others use the
//! SI models with T = 60 s. Dimensionless results (ranks, λ, scaled γ) are unit-invariant and are
//! checked in both where it matters.

use nalgebra::DMatrix;
use nav_correction::analysis::criteria::{
    adjoint, controllability_rank, cramer_controllability, cramer_observability, modal_controllability, modal_observability,
    observability_matrix, observability_rank, RankOptions,
};
use nav_correction::analysis::degree::{
    covariance_degree, det_s_squared, filter_covariance, i11_closed_form, numerical_degree, seed_4_3_10_phi, stripped_observability,
    DegreeInputs, Segment,
};
use nav_correction::analysis::AnalysisError;
use nav_correction::model::platform::{ALPHA, BETA, DVX, DVY, EX, EY, EZ, PSI};
use nav_correction::model::{
    transition, Channel3, Channel3Params, Discretisation, ErrorModel, FlightConditions, Platform8, PlatformParams, Test4, Test4Params,
    EARTH_RATE_RPS,
};

/// g in m/min² (9.81 m/s² · 3600), the seed's minute units (DIGEST §0).
const G_MIN: f64 = 35_316.0;
const R_EARTH: f64 = 6.371e6;
/// β of Example 4.1, 1/min.
const BETA_MIN: f64 = 0.01;

/// Example 4.1 in minute units: x = [δV (m/min), φ (rad), ε (rad/min)].
fn example_4_1() -> (DMatrix<f64>, DMatrix<f64>) {
    let a = DMatrix::from_row_slice(3, 3, &[0.0, -G_MIN, 0.0, 1.0 / R_EARTH, 0.0, 1.0, 0.0, 0.0, -BETA_MIN]);
    let h = DMatrix::from_row_slice(1, 3, &[1.0, 0.0, 0.0]);
    (a, h)
}

fn dm<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>) -> DMatrix<f64> {
    DMatrix::from_fn(R, C, |i, j| m[(i, j)])
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs().max(f64::MIN_POSITIVE)
}

/// z = [δVx, δVy] for platform8.
fn h_dv8() -> DMatrix<f64> {
    let mut h = DMatrix::zeros(2, 8);
    h[(0, DVX)] = 1.0;
    h[(1, DVY)] = 1.0;
    h
}

/// DIGEST §14(d)'s nominal magnitudes [60 m/min, 60, 2e-4, 2e-4, 1e-3, 1e-5 rad/min ×3] in SI.
fn platform8_scale() -> Vec<f64> {
    let e = 1e-5 / 60.0;
    vec![1.0, 1.0, 2e-4, 2e-4, 1e-3, e, e, e]
}

fn platform8(mu_per_s: f64) -> Platform8 {
    Platform8::new(PlatformParams { drift_markov_per_s: mu_per_s, ..PlatformParams::default() }).unwrap()
}

fn scaled(scale: Vec<f64>) -> RankOptions {
    RankOptions { scale: Some(scale), ..RankOptions::default() }
}

// ---------------------------------------------------------------------------------------------

#[test]
fn example_4_1_observability_matrix_exact() {
    // minutes (Example 4.1 is printed in m, min, rad)
    let (a, h) = example_4_1();
    let s = observability_matrix(&a, &h).unwrap();
    // stacked rows [H; HA; HA²] = transpose of the seed's [Hᵀ | AᵀHᵀ | (Aᵀ)²Hᵀ]
    let seed = DMatrix::from_row_slice(3, 3, &[1.0, 0.0, -G_MIN / R_EARTH, 0.0, -G_MIN, 0.0, 0.0, 0.0, -G_MIN]);
    let st = s.transpose();
    for i in 0..3 {
        for j in 0..3 {
            assert!((st[(i, j)] - seed[(i, j)]).abs() <= 1e-15 * seed[(i, j)].abs(), "S[{i},{j}] = {} vs {}", st[(i, j)], seed[(i, j)]);
        }
    }
    assert!((seed[(0, 2)] + 5.543e-3).abs() < 1e-6, "−g/R = −5.54e-3 min⁻² (DIGEST §8)");
    let rep = observability_rank(&a, &h, &RankOptions::default()).unwrap();
    assert_eq!((rep.rank, rep.full_rank), (3, true));
    // DIGEST §14(d): scaled by [60, 2e-4, 1e-5], no time normalisation (minutes): 1, 0.118, 0.006
    let rep = observability_rank(&a, &h, &RankOptions { scale: Some(vec![60.0, 2e-4, 1e-5]), time_scale: Some(1.0), ..Default::default() })
        .unwrap();
    let r = &rep.relative_singular_values;
    assert!((r[1] - 0.118).abs() < 5e-4 && (r[2] - 0.0059).abs() < 1e-4, "{r:?}");
    assert_eq!(rep.rank, 3);
}

#[test]
fn i11_degrees_match_the_closed_forms() {
    // SI: T = 60 s, δV = 60 m/min = 1 m/s, φ = 2e-4 rad, ε = 1e-5 rad/min (DIGEST §9)
    let (g, t) = (9.81, 60.0);
    let e2 = vec![1.0, 4e-8, (1e-5f64 / 60.0).powi(2)];
    let phi = seed_4_3_10_phi(g, t, R_EARTH);
    let h = DMatrix::from_row_slice(1, 3, &[1.0, 0.0, 0.0]);
    let inp = DegreeInputs { meas_var: vec![1.0], prior_var: Some(e2.clone()), second_moment: Some(e2.clone()), ..Default::default() };
    let rep = numerical_degree(std::slice::from_ref(&phi), &h, &inp).unwrap();
    assert_eq!((rep.blocks, rep.square), (3, true));
    let lm = rep.lambda_moment.clone().unwrap();
    let lp = rep.lambda_prior.clone().unwrap();
    assert!((lm[0] - 1.0).abs() < 1e-12, "the measured component has λ = 1");
    assert!(rel(lm[1], 6.929e-3) < 2e-4, "λ₂ = {}", lm[1]);
    assert!(rel(lm[2], 5.7635e-6) < 2e-4, "λ₃ = {}", lm[2]);
    assert_eq!(lm, lp, "(4.3.8) with P₀ = E[x²] is (4.3.9)");
    // closed forms (4.3.14)–(4.3.15) = the general S⁻¹ definition
    let (l2, l3) = i11_closed_form(g, t, R_EARTH, e2[0], e2[1], e2[2]);
    assert!(rel(l2, lm[1]) < 1e-9 && rel(l3, lm[2]) < 1e-9, "closed {l2} {l3} vs general {} {}", lm[1], lm[2]);
    // the printed S of (4.3.11) with the +T/R sign of (4.3.12): [[1,0,0],[1,−gT,0],[1−gT²/R, −2gT, −gT²]]
    let s = &rep.s;
    assert_eq!(s[1], vec![1.0, -g * t, 0.0]);
    assert!(rel(s[2][0], 1.0 - g * t * t / R_EARTH) < 1e-14 && rel(s[2][1], -2.0 * g * t) < 1e-14 && rel(s[2][2], -g * t * t) < 1e-14);
    // (4.3.12)–(4.3.13): z(φ) = (z_k − z_{k+1})/(gT), r₂* = 2r/(g²T²)
    assert!(rel(rep.s_pinv[1][0], 1.0 / (g * t)) < 1e-12 && rel(rep.s_pinv[1][1], -1.0 / (g * t)) < 1e-12);
    assert!(rel(rep.reduced_noise_ratio[1], 2.0 / (g * g * t * t)) < 1e-12);

    // minutes give the same dimensionless λ; r*/r as in DIGEST §9 (1.6036e-9, 4.8196e-9 min⁴/m²…)
    let phi_min = seed_4_3_10_phi(G_MIN, 1.0, R_EARTH);
    let e2m = vec![3600.0, 4e-8, 1e-10];
    let inp_m = DegreeInputs { meas_var: vec![1.0], second_moment: Some(e2m), ..Default::default() };
    let rm = numerical_degree(&[phi_min], &h, &inp_m).unwrap();
    assert!(
        rel(rm.reduced_noise_ratio[1], 1.6036e-9) < 1e-4 && rel(rm.reduced_noise_ratio[2], 4.8196e-9) < 1e-4,
        "{:?}",
        rm.reduced_noise_ratio
    );
    let lmm = rm.lambda_moment.unwrap();
    assert!(rel(lmm[1], lm[1]) < 1e-9 && rel(lmm[2], lm[2]) < 1e-9);

    // the seed prints 0.01 and 0.0001: λ₂ matches only as an order of magnitude, λ₃ is 17× smaller
    assert!((lm[1].log10() - (0.01f64).log10()).abs() < 0.25);
    assert!(1e-4 / lm[2] > 15.0, "λ₃ does not reproduce the seed's 0.0001 (DIGEST §9)");

    // the channel3 model (SI) with the seed's first-order step gives the same numbers (β drops out)
    let m = Channel3::new(Channel3Params::default()).unwrap();
    let a = m.system_matrix(&FlightConditions::default());
    let phi_m = dm(&transition(&a, t, Discretisation::FirstOrder));
    let rc = numerical_degree(&[phi_m], &h, &inp).unwrap();
    let lc = rc.lambda_moment.unwrap();
    assert!(rel(lc[1], lm[1]) < 1e-9 && rel(lc[2], lm[2]) < 2e-3, "{lc:?} vs {lm:?}");
}

#[test]
fn numerical_degree_of_any_h_by_least_squares() {
    // H = [δV; φ] (2 rows): two samples stack to 4 × 3, solved by least squares
    let (g, t) = (9.81, 60.0);
    let phi = seed_4_3_10_phi(g, t, R_EARTH);
    let h = DMatrix::from_row_slice(2, 3, &[1.0, 0.0, 0.0, 0.0, 1.0, 0.0]);
    let e2 = vec![1.0, 4e-8, (1e-5f64 / 60.0).powi(2)];
    let inp = DegreeInputs { meas_var: vec![1.0, 1e-8], second_moment: Some(e2), ..Default::default() };
    let rep = numerical_degree(&[phi], &h, &inp).unwrap();
    assert_eq!((rep.blocks, rep.stacked_rows, rep.square), (2, 4, false));
    let l = rep.lambda_moment.unwrap();
    assert!(l.iter().all(|v| v.is_finite() && *v > 0.0), "{l:?}");
    // a tilt measured with σ = 1e-4 rad makes φ better observed than via δV alone (λ₂ ≫ 6.9e-3)
    assert!(l[1] > 0.1, "{l:?}");
    // the pseudo-inverse is a left inverse: S⁺S = I
    let s = DMatrix::from_fn(4, 3, |i, j| rep.s[i][j]);
    let sp = DMatrix::from_fn(3, 4, |i, j| rep.s_pinv[i][j]);
    let eye = &sp * &s;
    for i in 0..3 {
        for j in 0..3 {
            let want = if i == j { 1.0 } else { 0.0 };
            assert!((eye[(i, j)] - want).abs() < 1e-8 * (1.0 + s.column(j).norm() * sp.row(i).norm()), "S⁺S = {eye}");
        }
    }
}

#[test]
fn platform8_ranks_in_level_flight_constant_acceleration_and_s_manoeuvre() {
    let m = platform8(0.01 / 60.0);
    let h = h_dv8();
    let opts = scaled(platform8_scale());
    let g = 9.81;
    // level flight of the seed's (1.3.4): trihedron rates and accelerations zero
    let level = m.system_matrix(&FlightConditions::default());
    let r = observability_rank(&dm(&level), &h, &opts).unwrap();
    assert_eq!(r.rank, 6, "{:?}", r.relative_singular_values);
    // the null space is span{ψ, εz}
    for w in &r.weak_directions {
        assert!(w.below_tolerance);
        for (i, v) in w.scaled_direction.iter().enumerate() {
            if i != PSI && i != EZ {
                assert!(v.abs() < 1e-8, "state {i} in the null direction: {:?}", w.scaled_direction);
            }
        }
    }
    for (ae, an) in [(0.0, 0.1 * g), (0.1 * g, 0.1 * g)] {
        let c = FlightConditions { accel_east_mps2: ae, accel_north_mps2: an, ..Default::default() };
        let r = observability_rank(&dm(&m.system_matrix(&c)), &h, &opts).unwrap();
        assert_eq!(r.rank, 6, "constant acceleration ({ae}, {an}): {:?}", r.relative_singular_values);
    }
    // S-manoeuvre: lateral acceleration ±0.1 g alternating over four 5-minute segments
    let segs: Vec<Segment> = [1.0, -1.0, 1.0, -1.0]
        .iter()
        .map(|s| {
            let c = FlightConditions { accel_east_mps2: s * 0.1 * g, ..Default::default() };
            Segment { a: dm(&m.system_matrix(&c)), h: h.clone(), duration_s: 300.0 }
        })
        .collect();
    let som = stripped_observability(&segs, &opts).unwrap();
    assert_eq!(som.segment_ranks, vec![6, 6, 6, 6]);
    assert_eq!(som.stripped.rank, 8, "SOM {:?}", som.stripped.relative_singular_values);
    assert_eq!(som.total.rank, 8, "TOM {:?}", som.total.relative_singular_values);
    assert!(*som.stripped.relative_singular_values.last().unwrap() > 1e-3);
    // constant acceleration as "segments" stays 6/8 in both forms
    let same: Vec<Segment> = segs.iter().map(|s| Segment { a: segs[0].a.clone(), ..s.clone() }).collect();
    let som = stripped_observability(&same, &opts).unwrap();
    assert_eq!((som.stripped.rank, som.total.rank), (6, 6));
}

#[test]
fn platform8_with_earth_rate_stationary_is_7_of_8() {
    let lat = 55f64.to_radians();
    let u = EARTH_RATE_RPS;
    for mu in [0.01 / 60.0, 1.0 / 3600.0, 0.0] {
        let m = platform8(mu);
        let c = FlightConditions::level(lat, 0.0, 0.0, R_EARTH);
        let r = observability_rank(&dm(&m.system_matrix(&c)), &h_dv8(), &scaled(platform8_scale())).unwrap();
        assert_eq!(r.rank, 7, "μ = {mu}: {:?}", r.relative_singular_values);
        let w = &r.weak_directions[0];
        assert!(w.below_tolerance);
        let d = &w.direction;
        // (ψ, εx, εz) ∝ (1, u cos φ, −μ) in raw units (rad, rad/s, rad/s)
        assert!((d[PSI] - 1.0).abs() < 1e-12, "{d:?}");
        assert!(rel(d[EX], u * lat.cos()) < 1e-6, "εx/ψ = {} vs u cos φ = {}", d[EX], u * lat.cos());
        if mu > 0.0 {
            assert!(rel(d[EZ], -mu) < 1e-6, "εz/ψ = {} vs −μ = {}", d[EZ], -mu);
        } else {
            assert!(d[EZ].abs() < 1e-12 * u, "{d:?}");
        }
        let sc = platform8_scale();
        for i in [DVX, DVY, ALPHA, BETA, EY] {
            assert!(d[i].abs() / sc[i] < 1e-8 / sc[PSI], "state {i}: {d:?}");
        }
        // the next singular value is clearly above the tolerance (a real 7, not a tolerance artefact)
        assert!(r.relative_singular_values[6] > 1e-3, "{:?}", r.relative_singular_values);
    }
}

#[test]
fn cramer_polynomials_of_example_4_1_and_platform8() {
    // minutes (Example 4.1): adjoint numerators Δ₁ = −s² + 0.01s, Δ₂ = −35316 s + 353.16, Δ₃ = 35316
    let (a, h) = example_4_1();
    let c = cramer_observability(&a, &h, &RankOptions::default()).unwrap();
    let want = [[0.0, BETA_MIN, -1.0], [G_MIN * BETA_MIN, -G_MIN, 0.0], [G_MIN, 0.0, 0.0]];
    for i in 0..3 {
        for k in 0..3 {
            let got = c.numerators[i][0][k];
            assert!(
                (got - want[i][k]).abs() <= 1e-10 * G_MIN.max(1.0) * (1.0 + want[i][k].abs() / G_MIN),
                "Δ{}: s^{k} {got} vs {}",
                i + 1,
                want[i][k]
            );
        }
    }
    assert!(rel(c.numerators[1][0][0], 353.16) < 1e-12 && rel(c.numerators[2][0][0], 35316.0) < 1e-12);
    assert_eq!((c.rank, c.full_rank), (3, true));
    // characteristic polynomial of the adjoint −Aᵀ: det(sI + Aᵀ) = (s − β)(s² + g/R)
    let want_p = [-BETA_MIN * G_MIN / R_EARTH, G_MIN / R_EARTH, -BETA_MIN, 1.0];
    for k in 0..4 {
        assert!((c.characteristic[k] - want_p[k]).abs() < 1e-12 * (1.0 + want_p[k].abs()), "{:?}", c.characteristic);
    }
    // 8-state model with a = 0 (and the seed's f = 0): Δ_ψ ≡ Δ_εz ≡ 0, rank 6
    let m = platform8(0.01 / 60.0);
    let a8 = dm(&m.system_matrix(&FlightConditions::default()));
    let c8 = cramer_observability(&a8, &h_dv8(), &scaled(platform8_scale())).unwrap();
    assert_eq!(c8.rank, 6, "{:?}", c8.relative_singular_values);
    for i in 0..8 {
        assert_eq!(c8.identically_zero[i], i == PSI || i == EZ, "state {i}: {:?}", c8.numerators[i]);
    }
    // controllability side: channel3 driven by the accelerometer alone cannot reach the drift
    let a3 = example_4_1().0;
    let b = DMatrix::from_row_slice(3, 1, &[1.0, 0.0, 0.0]);
    let cc = cramer_controllability(&a3, &b, &scaled(vec![60.0, 2e-4, 1e-5])).unwrap();
    assert_eq!(cc.rank, 2);
    assert!(cc.identically_zero[2]);
}

#[test]
fn modal_gamma_raw_and_scaled_of_example_4_1() {
    // minutes (raw γ depends on the units; DIGEST §8)
    let (a, h) = example_4_1();
    let raw = modal_observability(&a, &h, &RankOptions::default()).unwrap();
    let sc = modal_observability(&a, &h, &scaled(vec![60.0, 2e-4, 1e-5])).unwrap();
    // modes: drift (−β), then the Schuler pair (+iω₀, −iω₀)
    assert!((raw.modes[0].eigenvalue_re + BETA_MIN).abs() < 1e-12 && raw.modes[0].eigenvalue_im.abs() < 1e-12);
    let w0 = (G_MIN / R_EARTH).sqrt();
    assert!(rel(raw.modes[1].eigenvalue_im, w0) < 1e-9 && rel(raw.modes[2].eigenvalue_im, -w0) < 1e-9);
    let g_raw: Vec<f64> = raw.modes.iter().map(|m| m.gamma_raw).collect();
    let g_sc: Vec<f64> = sc.modes.iter().map(|m| m.gamma_scaled).collect();
    assert!((g_raw[0] - 1.0).abs() < 1e-12 && (g_raw[1] - 0.506).abs() < 5e-4 && (g_raw[2] - 0.506).abs() < 5e-4, "raw γ {g_raw:?}");
    assert!((g_sc[0] - 0.972).abs() < 5e-4 && (g_sc[1] - 1.0).abs() < 1e-9 && (g_sc[2] - 1.0).abs() < 1e-9, "scaled γ {g_sc:?}");
    // with unit scale, "scaled" = raw
    for m in &raw.modes {
        assert!((m.gamma_scaled - m.gamma_raw).abs() < 1e-12);
    }
    // the same scaled γ from the SI model (dimensionless after scaling)
    let c3 = Channel3::new(Channel3Params::default()).unwrap();
    let a_si = dm(&c3.system_matrix(&FlightConditions::default()));
    let si = modal_observability(&a_si, &h, &scaled(vec![1.0, 2e-4, 1e-5 / 60.0])).unwrap();
    for (x, y) in si.modes.iter().zip(&sc.modes) {
        assert!((x.gamma_scaled - y.gamma_scaled).abs() < 1e-9);
    }
    // mode → state: the drift mode's scaled eigenvector is ≈ (0.72, 0.06, 0.69) — a nominal drift
    // drives a δV of about its own nominal size, so "largest component" names δV by a hair. This is
    // the DIGEST T45/T46 caveat (rows belong to modes, not states); the map is reported, not forced.
    let e = &sc.modes[0].scaled_eigenvector_abs;
    assert!(e[0] > 0.6 && e[2] > 0.6 && e[1] < 0.1, "{e:?}");
    assert_eq!(sc.modes[0].dominant_state, 0);
    // the Schuler pair is δV/φ: in these units δV dominates too (|δV/60| vs |φ/2e-4|)
    assert!(sc.modes[1].scaled_eigenvector_abs[2] < 0.1);
    assert!(sc.all_excited && raw.all_excited);
    // controllability form on the same model: accelerometer input leaves the drift mode unexcited
    let b = DMatrix::from_row_slice(3, 1, &[1.0, 0.0, 0.0]);
    let mc = modal_controllability(&a, &b, &scaled(vec![60.0, 2e-4, 1e-5])).unwrap();
    assert!(mc.modes[0].not_excited && !mc.modes[1].not_excited && !mc.all_excited, "{:?}", mc.modes);
}

#[test]
fn adjoint_duality_preserves_the_ranks() {
    let (a, h) = example_4_1();
    let b = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
    let adj = adjoint(&a, &h, &b).unwrap();
    assert_eq!(adj.a, -a.transpose());
    let o = observability_rank(&a, &h, &RankOptions::default()).unwrap();
    let c = controllability_rank(&adj.a, &adj.b, &RankOptions::default()).unwrap();
    assert_eq!(o.rank, c.rank);
    let c2 = controllability_rank(&a, &b, &RankOptions::default()).unwrap();
    let o2 = observability_rank(&adj.a, &adj.h, &RankOptions::default()).unwrap();
    assert_eq!(c2.rank, o2.rank);
    // and on the unobservable platform8 (rank 6), with the adjoint scaled by D⁻¹
    let a8 = dm(&platform8(0.01 / 60.0).system_matrix(&FlightConditions::default()));
    let b8 = DMatrix::zeros(8, 1);
    let adj8 = adjoint(&a8, &h_dv8(), &b8).unwrap();
    let inv: Vec<f64> = platform8_scale().iter().map(|v| 1.0 / v).collect();
    let o8 = observability_rank(&a8, &h_dv8(), &scaled(platform8_scale())).unwrap();
    let c8 = controllability_rank(&adj8.a, &adj8.b, &scaled(inv)).unwrap();
    assert_eq!((o8.rank, c8.rank), (6, 6));
}

#[test]
fn det_s_is_g2_t3() {
    let h = DMatrix::from_row_slice(1, 3, &[1.0, 0.0, 0.0]);
    for (g, t) in [(9.81, 60.0), (G_MIN, 1.0), (9.81, 6.0)] {
        let d = det_s_squared(&seed_4_3_10_phi(g, t, R_EARTH), &h, None).unwrap();
        let ds = d.det_s.unwrap();
        assert!(rel(ds, g * g * t.powi(3)) < 1e-12, "det S = {ds} vs g²T³ = {}", g * g * t.powi(3));
        assert!(rel(d.det_s2, ds * ds) < 1e-14);
    }
    // larger T always "wins": the criterion is unit- and period-dependent (same units only)
    let a = det_s_squared(&seed_4_3_10_phi(9.81, 60.0, R_EARTH), &h, None).unwrap().det_s2;
    let b = det_s_squared(&seed_4_3_10_phi(9.81, 120.0, R_EARTH), &h, None).unwrap().det_s2;
    assert!(b > a);
}

#[test]
fn ham_brown_covariance_degree_leaves_psi_and_ez_at_the_prior() {
    // nothing learned: P = P₀ → all eigenvalues 1, per-state 0
    let p0 = vec![1.0, 4e-8, (1e-5f64 / 60.0).powi(2)];
    let p = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(&p0));
    let cd = covariance_degree(&p, &p0).unwrap();
    assert!(cd.eigenvalues.iter().all(|e| (e - 1.0).abs() < 1e-12) && cd.per_state.iter().all(|v| v.abs() < 1e-12));
    // platform8 level flight, z = [δVx, δVy] for 30 min without process noise: ψ/εz stay at the
    // prior (eigenvalue ≈ 1, dominant ψ or εz), the Schuler states are learned
    let m = platform8(0.01 / 60.0);
    let a = m.system_matrix(&FlightConditions::default());
    let phi = dm(&transition(&a, 10.0, Discretisation::Exact));
    let steps: Vec<_> = (0..180).map(|_| (phi.clone(), DMatrix::zeros(8, 8))).collect();
    let p0: Vec<f64> = platform8_scale().iter().map(|v| v * v).collect();
    let p = filter_covariance(&steps, &h_dv8(), &[0.01, 0.01], &p0).unwrap();
    let cd = covariance_degree(&p, &p0).unwrap();
    let n = cd.eigenvalues.len();
    // two normalised eigenvalues stay O(1) (ψ grows by ∫εz, εz decays by μ: 1.13 and 0.49 here),
    // the other six are ≤ 2e-3: well observed
    assert!(cd.eigenvalues[n - 2] > 0.3 && cd.eigenvalues[n - 3] < 2e-3, "{:?}", cd.eigenvalues);
    for k in [n - 1, n - 2] {
        assert!([PSI, EZ].contains(&cd.dominant_state[k]), "{:?}", cd.dominant_state);
    }
    assert!(cd.per_state[PSI] < 0.1 && cd.per_state[EZ] < 0.35, "{:?}", cd.per_state);
    assert!(cd.per_state[BETA] > 0.9 && cd.per_state[DVX] > 0.9 && cd.per_state[EY] > 0.9, "{:?}", cd.per_state);
}

#[test]
fn observability_bad_input_errors_not_panics() {
    let (a, h) = example_4_1();
    let mut an = a.clone();
    an[(1, 1)] = f64::NAN;
    let o = RankOptions::default();
    assert!(matches!(observability_rank(&an, &h, &o), Err(AnalysisError::NonFinite { .. })));
    assert!(matches!(modal_observability(&an, &h, &o), Err(AnalysisError::NonFinite { .. })));
    assert!(matches!(cramer_observability(&an, &h, &o), Err(AnalysisError::NonFinite { .. })));
    let h4 = DMatrix::from_row_slice(1, 4, &[1.0, 0.0, 0.0, 0.0]);
    assert!(matches!(observability_rank(&a, &h4, &o), Err(AnalysisError::Dimension { .. })));
    assert!(matches!(controllability_rank(&a, &h4, &o), Err(AnalysisError::Dimension { .. })));
    assert!(matches!(observability_rank(&DMatrix::zeros(0, 0), &h, &o), Err(AnalysisError::Dimension { .. })));
    assert!(matches!(observability_rank(&DMatrix::zeros(2, 3), &h, &o), Err(AnalysisError::Dimension { .. })));
    assert!(matches!(observability_rank(&a, &h, &scaled(vec![1.0, 0.0, 1.0])), Err(AnalysisError::Invalid { .. })));
    assert!(matches!(observability_rank(&a, &h, &scaled(vec![1.0, 1.0])), Err(AnalysisError::Dimension { .. })));
    assert!(matches!(
        observability_rank(&a, &h, &RankOptions { rel_tol: Some(f64::NAN), ..Default::default() }),
        Err(AnalysisError::Invalid { .. })
    ));
    // overflow inside (entries near f64::MAX) is reported, not propagated as NaN
    let huge = DMatrix::from_element(3, 3, 1e300);
    assert!(observability_rank(&huge, &h, &RankOptions { time_scale: Some(1.0), ..Default::default() }).is_err());
    // repeated eigenvalues: platform8 (two Schuler pairs, triple drift) and test4 (Jordan block at 0)
    let a8 = dm(&platform8(0.01 / 60.0).system_matrix(&FlightConditions::default()));
    assert!(matches!(modal_observability(&a8, &h_dv8(), &scaled(platform8_scale())), Err(AnalysisError::RepeatedEigenvalues { .. })));
    let t4 = Test4::new(Test4Params::default()).unwrap();
    let a4 = dm(&t4.system_matrix(&FlightConditions::default()));
    let h4 = DMatrix::from_row_slice(1, 4, &[0.0, 1.0, 0.0, 0.0]);
    assert!(matches!(modal_observability(&a4, &h4, &o), Err(AnalysisError::RepeatedEigenvalues { .. })));
    let jordan = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b2 = DMatrix::from_row_slice(2, 1, &[0.0, 1.0]);
    assert!(matches!(modal_controllability(&jordan, &b2, &o), Err(AnalysisError::RepeatedEigenvalues { .. })));
    // a singular / unobservable stack in the numerical degree: the error names the direction
    let phi8 = dm(&transition(&platform8(0.01 / 60.0).system_matrix(&FlightConditions::default()), 60.0, Discretisation::Exact));
    let inp = DegreeInputs { meas_var: vec![1.0, 1.0], ..Default::default() };
    match numerical_degree(&[phi8.clone()], &h_dv8(), &inp) {
        Err(AnalysisError::Invalid { detail, .. }) => assert!(detail.contains("not observable") && detail.contains("rank 6/8"), "{detail}"),
        other => panic!("expected an unobservable error, got {other:?}"),
    }
    assert!(matches!(
        numerical_degree(&[phi8], &h_dv8(), &DegreeInputs { meas_var: vec![1.0], ..Default::default() }),
        Err(AnalysisError::Dimension { .. })
    ));
    assert!(matches!(
        numerical_degree(&[], &h, &DegreeInputs { meas_var: vec![1.0], ..Default::default() }),
        Err(AnalysisError::Invalid { .. })
    ));
    assert!(numerical_degree(&[a.clone()], &h, &DegreeInputs { meas_var: vec![-1.0], ..Default::default() }).is_err());
    // covariance degree: asymmetric / negative / NaN
    let mut p = DMatrix::identity(3, 3);
    p[(0, 1)] = 0.5;
    assert!(matches!(covariance_degree(&p, &[1.0, 1.0, 1.0]), Err(AnalysisError::Invalid { .. })));
    assert!(covariance_degree(&DMatrix::identity(3, 3), &[1.0, 0.0, 1.0]).is_err());
    p[(0, 1)] = f64::NAN;
    assert!(matches!(covariance_degree(&p, &[1.0, 1.0, 1.0]), Err(AnalysisError::NonFinite { .. })));
    // segments: bad duration, mismatched sizes
    let seg = Segment { a: a.clone(), h: h.clone(), duration_s: 0.0 };
    assert!(stripped_observability(&[seg], &o).is_err());
    let seg2 = Segment { a: a8.clone(), h: h_dv8(), duration_s: 1.0 };
    assert!(stripped_observability(&[Segment { a: a.clone(), h: h.clone(), duration_s: 1.0 }, seg2], &o).is_err());
    assert!(stripped_observability(&[], &o).is_err());
}

mod prop {
    use super::*;
    use proptest::prelude::*;

    fn entry() -> impl Strategy<Value = f64> {
        prop_oneof![
            6 => -10.0f64..10.0,
            1 => Just(0.0),
            1 => Just(f64::NAN),
            1 => Just(f64::INFINITY),
            1 => prop_oneof![Just(1e300), Just(-1e-300), Just(1e-12), Just(1e12)],
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]
        /// Random small systems (with NaN, ∞, huge and tiny entries): every entry point returns
        /// Ok or Err and never panics.
        #[test]
        fn random_systems_never_panic(n in 1usize..5, m in 1usize..3, vals in proptest::collection::vec(entry(), 60)) {
            let mut it = vals.into_iter().cycle();
            let a = DMatrix::from_fn(n, n, |_, _| it.next().unwrap_or(0.0));
            let h = DMatrix::from_fn(m, n, |_, _| it.next().unwrap_or(0.0));
            let b = DMatrix::from_fn(n, m, |_, _| it.next().unwrap_or(0.0));
            let o = RankOptions::default();
            let _ = observability_rank(&a, &h, &o);
            let _ = controllability_rank(&a, &b, &o);
            let _ = cramer_observability(&a, &h, &o);
            let _ = cramer_controllability(&a, &b, &o);
            let _ = modal_observability(&a, &h, &o);
            let _ = modal_controllability(&a, &b, &o);
            let _ = det_s_squared(&a, &h, None);
            let inp = DegreeInputs { meas_var: vec![1.0; m], second_moment: Some(vec![1.0; n]), ..Default::default() };
            let _ = numerical_degree(&[a.clone()], &h, &inp);
            let _ = stripped_observability(&[Segment { a: a.clone(), h: h.clone(), duration_s: 1.0 }], &o);
            let p = &b * b.transpose();
            let _ = covariance_degree(&p, &vec![1.0; n]);
            // a finite well-posed system must give a finite, consistent answer
            if a.iter().chain(h.iter()).all(|v| v.is_finite() && v.abs() < 1e6) {
                let r = observability_rank(&a, &h, &o);
                prop_assert!(r.is_ok(), "{r:?}");
                let r = r.unwrap();
                prop_assert!(r.rank <= n && r.singular_values.iter().all(|s| s.is_finite()));
            }
        }
    }
}
