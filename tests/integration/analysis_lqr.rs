//! LQR (issue 5; monograph §4.4, DIGEST §10, §14 g/i): closed forms of the continuous and
//! discrete Riccati equations, residuals, the finite-horizon integration, the corrected and the printed
//! recursion (4.4.9), the lateral model's uncontrollable case a₃a₅ = a₂a₆, the thrust sweep, and bad
//! input (errors, never panics).

use nalgebra::DMatrix;
use nav_correction::analysis::lqr::*;
use nav_correction::analysis::AnalysisError;
use proptest::prelude::*;

pub(super) fn m(r: usize, c: usize, v: &[f64]) -> DMatrix<f64> {
    DMatrix::from_row_slice(r, c, v)
}

fn rel(a: &DMatrix<f64>, b: &DMatrix<f64>) -> f64 {
    (a - b).norm() / b.norm()
}

fn lateral() -> (DMatrix<f64>, DMatrix<f64>, BrysonWeights) {
    let (a, b) = LateralParams::default().matrices().unwrap();
    let w = bryson_weights(&LATERAL_X_MAX, None, &LATERAL_U_MAX, LATERAL_HORIZON_S).unwrap();
    (a, b, w)
}

/// (Φ, B_d, Q_d, R_d, S)
type Discrete = (DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>, DMatrix<f64>);

fn lateral_discrete(dt: f64) -> Discrete {
    let (a, b, w) = lateral();
    let (phi, bd) = discretize_zoh(&a, &b, dt).unwrap();
    (phi, bd, &w.q * dt, &w.r * dt, w.s)
}

// ---------------------------------------------------------------- closed forms

#[test]
fn scalar_care_matches_the_closed_form() {
    // 2aγ − (b²/r)γ² + q = 0  ⇒  γ = r(a + √(a² + b²q/r))/b² (the positive, stabilising root)
    for &(a, b, q, r) in &[(1.0, 1.0, 1.0, 1.0), (-2.0, 0.5, 3.0, 0.1), (0.3, 2.0, 1e-4, 10.0), (5.0, 1e-2, 1.0, 1.0)] {
        let s = solve_care(&m(1, 1, &[a]), &m(1, 1, &[b]), &m(1, 1, &[q]), &m(1, 1, &[r])).unwrap();
        let g: f64 = r * (a + (a * a + b * b * q / r).sqrt()) / (b * b);
        assert!((s.gamma[(0, 0)] - g).abs() <= 1e-12 * g, "a={a}: {} vs {g}", s.gamma[(0, 0)]);
        assert!((s.gain[(0, 0)] - b * g / r).abs() <= 1e-12 * (b * g / r));
        assert!(s.closed_loop_eigenvalues[0].re < 0.0);
    }
}

#[test]
fn double_integrator_care_matches_the_closed_form() {
    // A = [[0,1],[0,0]], B = [0,1]ᵀ, Q = I, R = 1: Γ = [[√3, 1], [1, √3]], K = [1, √3].
    let s = solve_care(&m(2, 2, &[0.0, 1.0, 0.0, 0.0]), &m(2, 1, &[0.0, 1.0]), &DMatrix::identity(2, 2), &m(1, 1, &[1.0])).unwrap();
    let r3 = 3f64.sqrt();
    assert!(rel(&s.gamma, &m(2, 2, &[r3, 1.0, 1.0, r3])) <= 1e-13, "{}", s.gamma);
    assert!(rel(&s.gain, &m(1, 2, &[1.0, r3])) <= 1e-13);
    // closed loop s² + √3 s + 1: λ = (−√3 ± i)/2
    for l in &s.closed_loop_eigenvalues {
        assert!((l.re + r3 / 2.0).abs() < 1e-12 && (l.im.abs() - 0.5).abs() < 1e-12);
    }
    assert!(s.residual_rel <= 1e-15);
}

#[test]
fn scalar_dare_matches_the_closed_form() {
    // b²γ² + (r − φ²r − qb²)γ − qr = 0, positive root
    for &(phi, b, q, r) in &[(1.1, 1.0, 1.0, 1.0), (0.5, 0.2, 2.0, 0.3), (1.0, 0.05, 1.0, 1e-3), (3.0, 1.0, 1e-3, 1.0)] {
        let s = solve_dare(&m(1, 1, &[phi]), &m(1, 1, &[b]), &m(1, 1, &[q]), &m(1, 1, &[r])).unwrap();
        let c: f64 = r - phi * phi * r - q * b * b;
        let g = (-c + (c * c + 4.0 * b * b * q * r).sqrt()) / (2.0 * b * b);
        assert!((s.gamma[(0, 0)] - g).abs() <= 1e-12 * g, "φ={phi}: {} vs {g}", s.gamma[(0, 0)]);
        let k = b * g * phi / (r + b * b * g);
        assert!((s.gain[(0, 0)] - k).abs() <= 1e-12 * k.abs());
        assert!((phi - b * k).abs() < 1.0);
    }
}

#[test]
fn finite_horizon_scalar_matches_its_closed_forms() {
    // a = 0, b = q = r = 1, S = 0: dγ/dτ = 1 − γ², γ(0) = 0 ⇒ γ(τ) = tanh τ
    let one = m(1, 1, &[1.0]);
    for &t in &[0.1, 1.0, 3.0] {
        let f = finite_horizon_care(&m(1, 1, &[0.0]), &one, &one, &one, &m(1, 1, &[0.0]), t, Some(1e-3)).unwrap();
        assert!((f.gamma_t0[(0, 0)] - t.tanh()).abs() <= 1e-12, "T={t}: {} vs {}", f.gamma_t0[(0, 0)], t.tanh());
    }
    // a heavy terminal weight S = 100: γ(τ) = coth(τ + atanh(1/100))
    let f = finite_horizon_care(&m(1, 1, &[0.0]), &one, &one, &one, &m(1, 1, &[100.0]), 1.0, None).unwrap();
    let want = 1.0 / (1.0 + (0.01f64).atanh()).tanh();
    assert!((f.gamma_t0[(0, 0)] - want).abs() <= 2e-9 * want, "{} vs {want}", f.gamma_t0[(0, 0)]);
}

#[test]
fn finite_horizon_converges_to_care() {
    let (a, b, w) = lateral();
    let care = solve_care(&a, &b, &w.q, &w.r).unwrap();
    // slowest closed-loop rate 0.578 1/s: Γ(t₀) − Γ_∞ ~ e^(−2·0.578·T)
    let mut last = f64::INFINITY;
    for &t in &[2.0, 5.0, 10.0, 20.0, 40.0] {
        let f = finite_horizon_care(&a, &b, &w.q, &w.r, &w.s, t, None).unwrap();
        let d = rel(&f.gamma_t0, &care.gamma);
        assert!(d < last, "T={t}: {d} not below {last}");
        last = d;
    }
    assert!(last <= 1e-12, "T=40 s: {last}");
    let f = finite_horizon_care(&a, &b, &w.q, &w.r, &w.s, 20.0, None).unwrap();
    assert!(rel(&f.gamma_t0, &care.gamma) <= 1e-8);
}

#[test]
fn zoh_of_the_double_integrator_is_exact() {
    let dt = 0.3;
    let (phi, bd) = discretize_zoh(&m(2, 2, &[0.0, 1.0, 0.0, 0.0]), &m(2, 1, &[0.0, 1.0]), dt).unwrap();
    assert!(rel(&phi, &m(2, 2, &[1.0, dt, 0.0, 1.0])) <= 1e-15);
    assert!(rel(&bd, &m(2, 1, &[dt * dt / 2.0, dt])) <= 1e-15);
}

// ---------------------------------------------------------------- residuals, recursion

#[test]
fn riccati_residuals_on_the_lateral_model_are_small() {
    let (a, b, w) = lateral();
    let c = solve_care(&a, &b, &w.q, &w.r).unwrap();
    let r = care_residual(&a, &b, &w.q, &w.r, &c.gamma).unwrap();
    assert!(r <= 1e-9 && (r - c.residual_rel).abs() < 1e-20, "CARE residual {r}");
    assert!(rel(&c.gamma, &c.gamma.transpose()) == 0.0);
    // K = R⁻¹BᵀΓ and the closed loop is Hurwitz
    assert!(rel(&c.gain, &(w.r.clone().try_inverse().unwrap() * b.transpose() * &c.gamma)) <= 1e-14);
    assert!(c.closed_loop_eigenvalues.iter().all(|l| l.re < 0.0));
    let (phi, bd, q, r_, _) = lateral_discrete(0.05);
    let d = solve_dare(&phi, &bd, &q, &r_).unwrap();
    let rd = dare_residual(&phi, &bd, &q, &r_, &d.gamma).unwrap();
    assert!(rd <= 1e-9, "DARE residual {rd}");
    assert!(d.closed_loop_eigenvalues.iter().all(|l| l.norm() < 1.0));
    // a wrong Γ has a large residual (the residual is not trivially small)
    assert!(care_residual(&a, &b, &w.q, &w.r, &(&c.gamma * 1.01)).unwrap() > 1e-4);
}

#[test]
fn discrete_recursion_equals_dare() {
    let (phi, bd, q, r, s) = lateral_discrete(0.05);
    let dare = solve_dare(&phi, &bd, &q, &r).unwrap();
    let rec = dare_by_recursion(&phi, &bd, &q, &r, RECURSION_TOL, 100_000).unwrap();
    let d = rel(&rec.gamma, &dare.gamma);
    assert!(d <= 1e-10, "recursion vs doubling: {d:e} after {} steps", rec.iterations);
    // also from the Bryson terminal weight Γ_N = S
    let from_s = riccati_recursion(&phi, &bd, &q, &r, &s, RiccatiSign::Corrected, 100_000, RECURSION_TOL).unwrap();
    assert!(from_s.converged && from_s.blew_up_at.is_none());
    assert!(rel(&from_s.gamma, &dare.gamma) <= 1e-10);
}

#[test]
fn printed_sign_of_4_4_9_diverges() {
    // DIGEST T55 / §14(g): Γ_k = −ΦᵀΓΦ + … blows up (|Γ| > 1e30 after 95 steps on the reference case).
    let (phi, bd, q, r, s) = lateral_discrete(0.05);
    let pr = riccati_recursion(&phi, &bd, &q, &r, &s, RiccatiSign::Printed, 1000, RECURSION_TOL).unwrap();
    let k = pr.blew_up_at.expect("the printed recursion must blow up");
    assert!(k <= 100, "blew up only at step {k}");
    assert!(!pr.converged);
    // same start, corrected sign: converges
    let cor = riccati_recursion(&phi, &bd, &q, &r, &s, RiccatiSign::Corrected, 1000, RECURSION_TOL).unwrap();
    assert!(cor.converged && cor.blew_up_at.is_none());
    // dare_by_recursion never reports a diverged recursion as a solution
    let e = dare_by_recursion(&phi, &bd, &q, &r, RECURSION_TOL, 10).unwrap_err();
    assert!(matches!(e, AnalysisError::NoConvergence { .. }));
}

#[test]
fn dare_approaches_care_as_dt_shrinks() {
    // Q_d = Q·dt, R_d = R·dt sample the integral cost: Γ_d → Γ_c as dt → 0 (first order).
    let (a, b, w) = lateral();
    let c = solve_care(&a, &b, &w.q, &w.r).unwrap();
    let mut last = f64::INFINITY;
    for &dt in &[0.05, 0.01, 0.002] {
        let (phi, bd) = discretize_zoh(&a, &b, dt).unwrap();
        let d = solve_dare(&phi, &bd, &(&w.q * dt), &(&w.r * dt)).unwrap();
        let e = rel(&d.gamma, &c.gamma);
        assert!(e < last, "dt={dt}: {e}");
        last = e;
    }
    assert!(last < 0.02, "{last}");
}

// ---------------------------------------------------------------- Bryson weights

#[test]
fn bryson_weights_follow_the_maxima_and_refuse_bad_ones() {
    let w = bryson_weights(&[10.0, 5.0], Some(&[1.0, 2.0]), &[0.2], 20.0).unwrap();
    assert_eq!(w.q, DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1.0 / (100.0 * 20.0), 1.0 / (25.0 * 20.0)])));
    assert_eq!(w.s, DMatrix::from_diagonal(&nalgebra::DVector::from_vec(vec![1.0, 0.25])));
    assert!((w.r[(0, 0)] - 1.0 / (0.04 * 20.0)).abs() < 1e-15);
    for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(bryson_weights(&[bad], None, &[1.0], 1.0).is_err());
        assert!(bryson_weights(&[1.0], None, &[bad], 1.0).is_err());
        assert!(bryson_weights(&[1.0], None, &[1.0], bad).is_err());
    }
    assert!(bryson_weights(&[], None, &[1.0], 1.0).is_err());
    assert!(bryson_weights(&[1.0, 2.0], Some(&[1.0]), &[1.0], 1.0).is_err());
}

// ---------------------------------------------------------------- lateral model

#[test]
fn lateral_matrices_and_a2_follow_the_parameters() {
    let p = LateralParams::default();
    assert_eq!(p.a2(), (20_000.0 + 2.0 * 45_000.0 * 0.1) / 500.0);
    let (a, b) = p.matrices().unwrap();
    let [a1, a2, a3, a4, a5, a6] = p.coefficients();
    assert_eq!(a, m(4, 4, &[0.0, 1.0, 0.0, 0.0, 0.0, -a1, -a2, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -a4, -a5, 0.0]));
    assert_eq!(b, m(4, 1, &[0.0, -a3, 0.0, -a6]));
    // det(sI − A) = s[(s + a₁)(s² + a₅) − a₂a₄]: the product of the eigenvalues of the cubic is −(a₁a₅ − a₂a₄)
    let e = eigenvalues("A", &a).unwrap();
    let (zero, rest): (Vec<nalgebra::Complex<f64>>, Vec<nalgebra::Complex<f64>>) = e.iter().partition(|l| l.norm() < 1e-12);
    assert_eq!(zero.len(), 1);
    let prod = rest.iter().fold(nalgebra::Complex::new(1.0, 0.0), |p, l| p * l);
    assert!((prod.re + (a1 * a5 - a2 * a4)).abs() < 1e-12 && prod.im.abs() < 1e-12);
    let mut q = p;
    q.set("thrust", 1.0).unwrap();
    assert_eq!(q.thrust_n, 1.0);
    assert!(q.set("warp", 1.0).is_err());
    assert!(q.set("thrust", f64::NAN).is_err());
    q.set("mass", 0.0).unwrap();
    assert!(q.matrices().is_err());
}

#[test]
fn lateral_uncontrollable_exactly_when_a3a5_eq_a2a6() {
    let base = LateralParams::default();
    let a2 = base.a2();
    // make a₆ = a₃a₅/a₂ (the Z mode λ = 0 becomes uncontrollable), and a₃ = a₂a₆/a₅ likewise
    let mut by_a6 = base;
    by_a6.a6_per_s2 = base.a3_mps2_per_rad * base.a5_per_s2 / a2;
    let mut by_a3 = base;
    by_a3.a3_mps2_per_rad = a2 * base.a6_per_s2 / base.a5_per_s2;
    for p in [by_a6, by_a3] {
        let (a, b) = p.matrices().unwrap();
        let (rank, sv) = balanced_controllability_rank(&a, &b, 1e-10).unwrap();
        assert_eq!(rank, 3, "{sv:?}");
        assert!(sv[3] < 1e-12);
        let w = bryson_weights(&LATERAL_X_MAX, None, &LATERAL_U_MAX, LATERAL_HORIZON_S).unwrap();
        match solve_care(&a, &b, &w.q, &w.r) {
            Err(AnalysisError::Invalid { detail, .. }) => assert!(detail.contains("not stabilisable"), "{detail}"),
            other => panic!("expected not-stabilisable, got {other:?}"),
        }
        let (phi, bd) = discretize_zoh(&a, &b, 0.05).unwrap();
        assert!(solve_dare(&phi, &bd, &(&w.q * 0.05), &(&w.r * 0.05)).is_err());
        // a 0.1 % detuning restores full rank and a stabilising LQR
        let mut d = p;
        d.a6_per_s2 *= 1.001;
        let (a, b) = d.matrices().unwrap();
        assert_eq!(balanced_controllability_rank(&a, &b, 1e-10).unwrap().0, 4);
        assert!(solve_care(&a, &b, &w.q, &w.r).is_ok());
    }
    // and only then: a grid of other parameter values keeps rank 4
    for thrust in [0.0, 1e3, 1e4, 5e4] {
        for a6 in [1.0, 10.0, 100.0] {
            let mut p = base;
            p.thrust_n = thrust;
            p.a6_per_s2 = a6;
            let [_, a2, a3, _, a5, a6] = p.coefficients();
            let (a, b) = p.matrices().unwrap();
            let full = balanced_controllability_rank(&a, &b, 1e-10).unwrap().0 == 4;
            assert_eq!(full, (a3 * a5 - a2 * a6).abs() > 1e-9 * (a2 * a6).abs(), "P={thrust} a6={a6}");
        }
    }
}

#[test]
fn thrust_sweep_is_plausible() {
    let p = LateralParams::default();
    let w = bryson_weights(&LATERAL_X_MAX, None, &LATERAL_U_MAX, LATERAL_HORIZON_S).unwrap();
    let pts = sweep(&p, "thrust", 5_000.0, 50_000.0, 10, &w, LATERAL_DOMINANT_STATE, Design::Continuous).unwrap();
    assert_eq!(pts.len(), 10);
    for win in pts.windows(2) {
        let (x, y) = (&win[0], &win[1]);
        assert!(y.a2 > x.a2);
        // more thrust through a₂ destabilises the open loop further ...
        assert!(y.open_loop_margin > x.open_loop_margin);
        let (lx, ly) = (x.lqr.as_ref().unwrap(), y.lqr.as_ref().unwrap());
        // ... and the LQR answers with more ψ feedback
        assert!(ly.gain[2].abs() > lx.gain[2].abs(), "{:?} {:?}", lx.gain, ly.gain);
        // the V_z mode's canonical controllability falls (raw units, unit-norm eigenvectors)
        assert!(y.modal.as_ref().unwrap().b_star_abs < x.modal.as_ref().unwrap().b_star_abs);
    }
    for pt in &pts {
        assert_eq!(pt.open_loop, Stability::Unstable);
        assert_eq!(pt.controllability_rank, 4);
        let l = pt.lqr.as_ref().unwrap();
        assert_eq!(l.closed_loop, Stability::Stable);
        assert!(l.gain.iter().all(|g| g.is_finite()));
        // Bryson's q_Z/r ratio fixes K_Z = √(q_Z/r) = u_max/x_max = 0.02 exactly (the Z channel is an integrator)
        assert!((l.gain[0] - 0.02).abs() < 1e-9);
        let mo = pt.modal.as_ref().unwrap();
        assert!((0.0..=1.0).contains(&mo.degree) && mo.degree > 0.9);
        // the V_z mode is the real unstable root
        assert!(mo.mode.im == 0.0 && (mo.mode.re - pt.open_loop_margin).abs() < 1e-9);
    }
    // below P ≈ 2.25 kN the cubic is stable and only the Z integrator remains: marginal
    let low = sweep(&p, "thrust", 0.0, 2_000.0, 3, &w, LATERAL_DOMINANT_STATE, Design::Continuous).unwrap();
    assert!(low.iter().all(|pt| pt.open_loop == Stability::Marginal));
    // discrete design: Schur stability instead
    let d = sweep(&p, "thrust", 5_000.0, 50_000.0, 4, &w, LATERAL_DOMINANT_STATE, Design::Discrete { dt_s: 0.05 }).unwrap();
    assert!(d.iter().all(|pt| pt.open_loop == Stability::Unstable && pt.lqr.as_ref().unwrap().closed_loop == Stability::Stable));
}

#[test]
fn sweep_point_with_repeated_eigenvalue_is_reported_not_fatal() {
    // P = 2250 N: a₂a₄ = a₁a₅, the cubic's constant term vanishes, λ = 0 is double.
    let p = LateralParams::default();
    let w = bryson_weights(&LATERAL_X_MAX, None, &LATERAL_U_MAX, LATERAL_HORIZON_S).unwrap();
    let pts = sweep(&p, "thrust", 2_250.0, 2_250.0, 1, &w, LATERAL_DOMINANT_STATE, Design::Continuous).unwrap();
    assert!(matches!(pts[0].modal, Err(AnalysisError::RepeatedEigenvalues { .. })), "{:?}", pts[0].modal);
    assert!(pts[0].lqr.is_ok(), "the LQR does not need distinct eigenvalues");
    // bad sweep arguments are errors
    assert!(sweep(&p, "warp", 0.0, 1.0, 3, &w, 1, Design::Continuous).is_err());
    assert!(sweep(&p, "thrust", 0.0, f64::NAN, 3, &w, 1, Design::Continuous).is_err());
    assert!(sweep(&p, "thrust", 0.0, 1.0, 0, &w, 1, Design::Continuous).is_err());
    assert!(sweep(&p, "thrust", 0.0, 1.0, 3, &w, 1, Design::Discrete { dt_s: 0.0 }).is_err());
}

#[test]
fn modal_controllability_of_a_diagonal_system_is_the_input_ratio() {
    // diagonal A: V = I, B* = B; degree of state 1's mode = |b₁|/max|b|
    let a = m(3, 3, &[-1.0, 0.0, 0.0, 0.0, -2.0, 0.0, 0.0, 0.0, -3.0]);
    let b = m(3, 1, &[4.0, 1.0, 2.0]);
    let mc = modal_controllability(&a, &b, 1).unwrap();
    assert!((mc.degree - 0.25).abs() < 1e-12);
    assert!((mc.eigenvalues[mc.dominant_mode].re + 2.0).abs() < 1e-12);
    // repeated eigenvalue → clear error
    let r = modal_controllability(&DMatrix::identity(2, 2), &m(2, 1, &[1.0, 1.0]), 0);
    assert!(matches!(r, Err(AnalysisError::RepeatedEigenvalues { .. })));
    assert!(modal_controllability(&a, &b, 5).is_err());
}

// ---------------------------------------------------------------- bad input

#[test]
fn lqr_bad_inputs_are_errors() {
    let a = m(2, 2, &[0.0, 1.0, 0.0, 0.0]);
    let b = m(2, 1, &[0.0, 1.0]);
    let q = DMatrix::identity(2, 2);
    let r = m(1, 1, &[1.0]);
    let mut nan = a.clone();
    nan[(0, 1)] = f64::NAN;
    assert!(matches!(solve_care(&nan, &b, &q, &r), Err(AnalysisError::NonFinite { .. })));
    assert!(matches!(solve_dare(&a, &b, &q, &m(1, 1, &[f64::INFINITY])), Err(AnalysisError::NonFinite { .. })));
    assert!(matches!(solve_care(&a, &m(3, 1, &[0.0, 1.0, 0.0]), &q, &r), Err(AnalysisError::Dimension { .. })));
    assert!(matches!(solve_care(&a, &b, &DMatrix::identity(3, 3), &r), Err(AnalysisError::Dimension { .. })));
    assert!(matches!(solve_care(&a, &b, &q, &DMatrix::identity(2, 2)), Err(AnalysisError::Dimension { .. })));
    assert!(matches!(solve_care(&m(2, 3, &[0.0; 6]), &b, &q, &r), Err(AnalysisError::Dimension { .. })));
    assert!(matches!(
        solve_care(&DMatrix::zeros(0, 0), &DMatrix::zeros(0, 1), &DMatrix::zeros(0, 0), &r),
        Err(AnalysisError::Dimension { .. })
    ));
    assert!(matches!(solve_care(&a, &DMatrix::zeros(2, 0), &q, &DMatrix::zeros(0, 0)), Err(AnalysisError::Dimension { .. })));
    // R not positive definite / not symmetric; Q indefinite / asymmetric
    assert!(matches!(solve_care(&a, &b, &q, &m(1, 1, &[0.0])), Err(AnalysisError::Invalid { .. })));
    assert!(matches!(solve_dare(&a, &b, &q, &m(1, 1, &[-1.0])), Err(AnalysisError::Invalid { .. })));
    let b2 = m(2, 2, &[1.0, 0.0, 0.0, 1.0]);
    assert!(matches!(solve_care(&a, &b2, &q, &m(2, 2, &[1.0, 0.5, 0.0, 1.0])), Err(AnalysisError::Invalid { .. })));
    assert!(matches!(solve_care(&a, &b, &m(2, 2, &[1.0, 0.0, 0.0, -1.0]), &r), Err(AnalysisError::Invalid { .. })));
    assert!(matches!(solve_care(&a, &b, &m(2, 2, &[1.0, 0.3, 0.0, 1.0]), &r), Err(AnalysisError::Invalid { .. })));
    // not stabilisable: the unstable mode λ = 1 gets no input
    let un = m(2, 2, &[1.0, 0.0, 0.0, -1.0]);
    let bu = m(2, 1, &[0.0, 1.0]);
    assert!(matches!(solve_care(&un, &bu, &q, &r), Err(AnalysisError::Invalid { .. })));
    assert!(matches!(solve_dare(&m(2, 2, &[2.0, 0.0, 0.0, 0.5]), &bu, &q, &r), Err(AnalysisError::Invalid { .. })));
    // stabilisable but not detectable on the imaginary axis (Q = 0, A with ±i undamped): no stabilising answer
    let osc = m(2, 2, &[0.0, 1.0, -1.0, 0.0]);
    assert!(solve_care(&osc, &b, &DMatrix::zeros(2, 2), &r).is_err());
    // stable A with Q = 0: Γ = 0 (fine, not an error)
    let st = solve_care(&m(1, 1, &[-1.0]), &m(1, 1, &[1.0]), &m(1, 1, &[0.0]), &r).unwrap();
    assert!(st.gamma[(0, 0)].abs() < 1e-14);
    // finite horizon / ZOH / recursion arguments
    assert!(finite_horizon_care(&a, &b, &q, &r, &q, -1.0, None).is_err());
    assert!(finite_horizon_care(&a, &b, &q, &r, &q, 1.0, Some(0.0)).is_err());
    assert!(finite_horizon_care(&a, &b, &q, &r, &DMatrix::identity(3, 3), 1.0, None).is_err());
    assert!(finite_horizon_care(&a, &b, &q, &r, &m(2, 2, &[-1.0, 0.0, 0.0, 1.0]), 1.0, None).is_err());
    assert!(discretize_zoh(&a, &b, 0.0).is_err());
    assert!(discretize_zoh(&a, &b, f64::NAN).is_err());
    assert!(discretize_zoh(&nan, &b, 0.1).is_err());
    assert!(riccati_recursion(&a, &b, &q, &r, &q, RiccatiSign::Corrected, 10, f64::NAN).is_err());
    assert!(balanced_controllability_rank(&a, &m(3, 1, &[1.0, 2.0, 3.0]), 1e-10).is_err());
    assert!(eigenvalues("x", &nan).is_err());
}

// ---------------------------------------------------------------- property tests

fn mat(n: usize, c: usize, v: &[f64]) -> DMatrix<f64> {
    DMatrix::from_fn(n, c, |i, j| v[(i * c + j) % v.len()])
}

/// The random system of the property test and the survey: (A, B, Q = MMᵀ + 0.1I, R = NNᵀ + I) and
/// the balanced controllability matrix's smallest σ/σmax; None when (A, B) is not controllable
/// with σ_min > 1e-6 (the measure-zero near-uncontrollable draws, skipped honestly).
fn random_system(n: usize, mi: usize, va: &[f64], vb: &[f64], vq: &[f64], vr: &[f64]) -> Option<([DMatrix<f64>; 4], f64)> {
    let (a, b, mq, mr) = (mat(n, n, va), mat(n, mi, vb), mat(n, n, vq), mat(mi, mi, vr));
    let q = &mq * mq.transpose() + DMatrix::identity(n, n) * 0.1;
    let r = &mr * mr.transpose() + DMatrix::identity(mi, mi);
    let (rank, sv) = balanced_controllability_rank(&a, &b, 1e-10).unwrap();
    let weakest = sv.iter().cloned().fold(1.0, f64::min);
    (rank == n && weakest > 1e-6).then_some(([a, b, q, r], weakest))
}

/// The residual a Riccati solution is held to: 1e-9, or the measured floor of nearly uncontrollable
/// systems with headroom, 10·eps·‖Γ‖/‖Q‖ (docs/analysis.md; `residual_survey`).
fn residual_bound(gamma: &DMatrix<f64>, q: &DMatrix<f64>) -> f64 {
    1e-9f64.max(10.0 * f64::EPSILON * gamma.norm() / q.norm())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]

    /// Random stabilisable systems (generic B, Q ≻ 0 so detectable): the stabilising Γ is symmetric,
    /// PSD, with a relative residual ≤ max(1e-9, 10·eps·‖Γ‖/‖Q‖), continuous and discrete.
    #[test]
    fn random_systems_riccati_residual_small(
        n in 1usize..7, mi in 1usize..4,
        va in proptest::collection::vec(-3.0f64..3.0, 49),
        vb in proptest::collection::vec(-2.0f64..2.0, 21),
        vq in proptest::collection::vec(-1.0f64..1.0, 49),
        vr in proptest::collection::vec(-1.0f64..1.0, 9),
        rho in 0.3f64..1.5,
    ) {
        // a generic B makes (A, B) controllable; skip the measure-zero near-uncontrollable draws honestly
        let system = random_system(n, mi, &va, &vb, &vq, &vr);
        prop_assume!(system.is_some());
        let ([a, b, q, r], weakest) = system.unwrap();
        // Nearly uncontrollable draws (balanced σ_min < 1e-3) have ‖Γ‖ up to ~1e11 and a residual floor
        // that grows with it: on one (σ_min = 7.6e-5, ‖Γ‖ = 1.4e8) SciPy's residual is 1.7e-8, ours
        // 1.2e-9. Over 3.2·10⁵ draws of this generator (1992 in that band) the worst was 2.8·eps·‖Γ‖_F
        // (Q ~ 1, so ‖Γ‖/‖Q‖ is the dimensionless size); the flat 1e-6 this replaced failed on a draw
        // at 1.19e-6 with ‖Γ‖ ~ 1e10 (issue 12's CI). The bound is 3.5× over the worst measured.
        let c = solve_care(&a, &b, &q, &r).map_err(|e| TestCaseError::fail(format!("{e}")))?;
        let tol = residual_bound(&c.gamma, &q);
        prop_assert!(c.residual_rel <= tol, "CARE residual {} > {} (‖Γ‖ = {:.3e}, σ_min = {:.2e})", c.residual_rel, tol, c.gamma.norm(), weakest);
        prop_assert!((&c.gamma - c.gamma.transpose()).norm() <= 1e-14 * c.gamma.norm());
        let emin = c.gamma.clone().symmetric_eigen().eigenvalues.min();
        prop_assert!(emin >= -1e-9 * c.gamma.norm(), "min eig {}", emin);
        prop_assert!(c.closed_loop_eigenvalues.iter().all(|l| l.re < 0.0));

        let sr = eigenvalues("A", &a).unwrap().iter().fold(0.0f64, |m, l| m.max(l.norm()));
        prop_assume!(sr > 1e-3);
        let phi = &a * (rho / sr);
        let d = solve_dare(&phi, &b, &q, &r).map_err(|e| TestCaseError::fail(format!("{e}")))?;
        let tol = residual_bound(&d.gamma, &q);
        prop_assert!(d.residual_rel <= tol, "DARE residual {} > {} (‖Γ‖ = {:.3e})", d.residual_rel, tol, d.gamma.norm());
        let emin = d.gamma.clone().symmetric_eigen().eigenvalues.min();
        prop_assert!(emin >= -1e-9 * d.gamma.norm());
        prop_assert!(d.closed_loop_eigenvalues.iter().all(|l| l.norm() < 1.0));
    }

    /// Garbage in (any shape 0..4, NaN, ±∞, huge, zero): an error or an answer, never a panic.
    #[test]
    fn lqr_garbage_never_panics(
        na in 0usize..4, ma in 0usize..4, nb in 0usize..4, mb in 0usize..4, nq in 0usize..4, nr in 0usize..4,
        v in proptest::collection::vec(prop_oneof![
            4 => -10.0f64..10.0,
            1 => Just(f64::NAN), 1 => Just(f64::INFINITY), 1 => Just(f64::NEG_INFINITY),
            1 => Just(1e300), 1 => Just(-1e300), 1 => Just(0.0), 1 => Just(1e-300),
        ], 16),
        dt in prop_oneof![Just(0.1), Just(0.0), Just(-1.0), Just(f64::NAN), Just(1e6)],
    ) {
        let a = mat(na, ma, &v);
        let b = mat(nb, mb, &v[3..]);
        let q = mat(nq, nq, &v[5..]);
        let r = mat(nr, nr, &v[7..]);
        let _ = solve_care(&a, &b, &q, &r);
        let _ = solve_dare(&a, &b, &q, &r);
        let _ = care_residual(&a, &b, &q, &r, &q);
        let _ = dare_residual(&a, &b, &q, &r, &q);
        let _ = finite_horizon_care(&a, &b, &q, &r, &q, 1.0, Some(0.1));
        let _ = riccati_recursion(&a, &b, &q, &r, &q, RiccatiSign::Printed, 50, 1e-12);
        let _ = dare_by_recursion(&a, &b, &q, &r, 1e-12, 50);
        let _ = discretize_zoh(&a, &b, dt);
        let _ = balanced_controllability_rank(&a, &b, 1e-10);
        let _ = modal_controllability(&a, &b, 0);
        let _ = eigenvalues("A", &a);
        let _ = bryson_weights(&v[..na], None, &v[..nb], dt);
        let mut p = LateralParams::default();
        let _ = p.set("thrust", v[0]);
        let _ = p.set("mass", v[1]);
        if let Ok(w) = bryson_weights(&LATERAL_X_MAX, None, &LATERAL_U_MAX, 20.0) {
            let _ = sweep(&p, "a6", v[2], v[3], 2, &w, 1, Design::Continuous);
        }
    }
}

/// The survey behind the property test's bound (docs/analysis.md "Cross-check against SciPy"): the
/// proptest's generator, seeded (xorshift), over DRAWS draws (default 20 000); prints the worst CARE
/// and DARE residuals per band and the worst residual/(eps·‖Γ‖_F), and asserts the bound on all.
/// Deterministic (seed 1 by default, ~3 s), so it runs with the suite; the numbers in the docs:
/// `SEED=7 DRAWS=100000 cargo test --no-default-features --test integration residual_survey -- --nocapture`
#[test]
fn residual_survey() {
    let env = |k: &str, d: u64| std::env::var(k).ok().and_then(|v| v.parse().ok()).unwrap_or(d);
    let mut s: u64 = env("SEED", 1).max(1);
    let mut u = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let (mut count, mut worst_care, mut worst_dare, mut worst_ratio, mut errors) = ([0usize; 2], [0.0f64; 2], [0.0f64; 2], 0.0f64, 0);
    for _ in 0..env("DRAWS", 20_000) {
        let n = 1 + (u() * 6.0) as usize;
        let mi = 1 + (u() * 3.0) as usize;
        let mut v = |len: usize, h: f64| (0..len).map(|_| -h + 2.0 * h * u()).collect::<Vec<f64>>();
        let (va, vb, vq, vr) = (v(49, 3.0), v(21, 2.0), v(49, 1.0), v(9, 1.0));
        let rho = 0.3 + 1.2 * u();
        let Some(([a, b, q, r], weakest)) = random_system(n, mi, &va, &vb, &vq, &vr) else { continue };
        let band = usize::from(weakest <= 1e-3);
        count[band] += 1;
        match solve_care(&a, &b, &q, &r) {
            Ok(c) => {
                worst_care[band] = worst_care[band].max(c.residual_rel);
                if band == 1 {
                    worst_ratio = worst_ratio.max(c.residual_rel / (f64::EPSILON * c.gamma.norm()));
                }
                assert!(
                    c.residual_rel <= residual_bound(&c.gamma, &q),
                    "n = {n}, σ_min = {weakest:.2e}: CARE residual {:.2e}",
                    c.residual_rel
                );
            }
            Err(e) => {
                errors += 1;
                println!("CARE n = {n}, σ_min = {weakest:.2e}: {e}");
            }
        }
        let sr = eigenvalues("A", &a).unwrap().iter().fold(0.0f64, |m, l| m.max(l.norm()));
        if sr <= 1e-3 {
            continue;
        }
        match solve_dare(&(&a * (rho / sr)), &b, &q, &r) {
            Ok(d) => {
                worst_dare[band] = worst_dare[band].max(d.residual_rel);
                assert!(
                    d.residual_rel <= residual_bound(&d.gamma, &q),
                    "n = {n}, σ_min = {weakest:.2e}: DARE residual {:.2e}",
                    d.residual_rel
                );
            }
            Err(e) => {
                errors += 1;
                println!("DARE n = {n}, σ_min = {weakest:.2e}: {e}");
            }
        }
    }
    println!(
        "draws by band (σ_min > 1e-3, ≤ 1e-3): {count:?}; worst CARE residual {worst_care:?}, DARE {worst_dare:?}; \
         worst CARE residual/(eps·‖Γ‖_F) in the σ_min ≤ 1e-3 band {worst_ratio:.2}; solver errors {errors}"
    );
}
