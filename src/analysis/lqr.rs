//! LQR (monograph §4.4, DIGEST §10): the continuous algebraic and finite-horizon Riccati equations
//! (4.4.2)–(4.4.5), the discrete recursion (4.4.6)–(4.4.9) with the T55 sign fix and its steady
//! state (DARE), Bryson weights, the lateral model (4.4.1) and the controllability-degree parameter
//! sweep (4.4.10)–(4.4.11).
//!
//! Methods (no ordered Schur form is available in nalgebra, so none is needed here):
//! - CARE `ΓA + AᵀΓ − ΓBR⁻¹BᵀΓ + Q = 0`: the matrix sign function of the Hamiltonian
//!   `H = [[A, −BR⁻¹Bᵀ], [−Q, −Aᵀ]]` by Newton's iteration with determinant scaling (Roberts 1971 /
//!   Byers 1987); the stable invariant subspace `[I; Γ]` is the null space of `sign(H) + I`, solved by
//!   least squares. Then Newton–Kleinman steps in correction form (the Lyapunov equation for the
//!   update Δ with the residual as its right-hand side, solved by the vectorised Kronecker system,
//!   n ≤ [`KRONECKER_MAX_N`]) polish Γ to rounding level; each step is kept only if it lowers the residual.
//! - DARE: the structure-preserving doubling algorithm (SDA, Chu–Fan–Lin 2005) with the same kind of
//!   polishing by Hewer steps (Stein equations for Δ by Kronecker); and, independently, the corrected
//!   recursion (4.4.9) run to convergence ([`dare_by_recursion`]).
//! - Finite horizon: the backward equation `−Γ̇ = ΓA + AᵀΓ − ΓBR⁻¹BᵀΓ + Q`, `Γ(T) = S`, by RK4 in
//!   reversed time τ = T − t with a step h·rate ≤ [`RK4_STEP_FACTOR`] (see [`finite_horizon_care`]).
//!
//! Residuals are *relative*: ‖residual‖_F divided by the sum of the Frobenius norms of the terms of the
//! equation, so 1e-12 means "zero to rounding" whatever the units.
//!
//! The modal (canonical) controllability used by the sweep is computed locally here (eigenvectors of A
//! as null vectors of A − λI by complex SVD, unit 2-norm); `criteria.rs` has the general version.

use super::AnalysisError;
use nalgebra::{Complex, DMatrix};

type Res<T> = Result<T, AnalysisError>;
type CMatrix = DMatrix<Complex<f64>>;

/// Largest state dimension for which the Kronecker (n²×n²) Lyapunov/Stein solves are used to polish
/// a Riccati solution (400×400 LU); above it the sign-function / doubling result is returned as is.
pub const KRONECKER_MAX_N: usize = 20;
/// Most Newton–Kleinman (line-searched) polishing steps of a CARE solution.
pub const NEWTON_MAX_STEPS: usize = 30;
/// A recursion is declared to have blown up once ‖Γ‖_F exceeds this (DIGEST §10: the printed sign
/// reaches 10³⁰ after 95 steps on the reference case).
pub const BLOW_UP_NORM: f64 = 1e30;
/// h × (fastest rate of the Riccati flow) for the finite-horizon RK4.
pub const RK4_STEP_FACTOR: f64 = 0.02;
/// Relative change between successive iterates of the corrected recursion at which it is converged.
pub const RECURSION_TOL: f64 = 1e-13;

// ---------------------------------------------------------------------------------------------
// Validation helpers

fn shape(m: &DMatrix<f64>) -> String {
    format!("{}×{}", m.nrows(), m.ncols())
}

use super::criteria::check_finite;

fn check_shape(what: &str, m: &DMatrix<f64>, rows: usize, cols: usize) -> Res<()> {
    if m.nrows() == rows && m.ncols() == cols {
        Ok(())
    } else {
        Err(AnalysisError::Dimension { what: what.into(), expected: format!("{rows}×{cols}"), got: shape(m) })
    }
}

fn max_abs(m: &DMatrix<f64>) -> f64 {
    m.iter().fold(0.0f64, |acc, v| acc.max(v.abs()))
}

/// Symmetric within 1e-10 of its largest entry (weights written by hand are symmetric to rounding;
/// anything worse is a typo, not something to silently symmetrise away). Returns the symmetrised matrix.
fn check_symmetric(what: &str, m: &DMatrix<f64>) -> Res<DMatrix<f64>> {
    let asym = max_abs(&(m - m.transpose()));
    if asym > 1e-10 * max_abs(m) {
        return Err(AnalysisError::Invalid { what: what.into(), detail: format!("not symmetric (max |M − Mᵀ| = {asym:.3e})") });
    }
    Ok((m + m.transpose()) * 0.5)
}

fn check_psd(what: &str, m: &DMatrix<f64>) -> Res<()> {
    let scale = max_abs(m);
    if scale == 0.0 {
        return Ok(());
    }
    let eig = nalgebra::SymmetricEigen::try_new(m.clone(), f64::EPSILON, 10_000)
        .ok_or_else(|| AnalysisError::NoConvergence { what: what.into(), detail: "symmetric eigenvalues".into() })?;
    let min = eig.eigenvalues.iter().cloned().fold(f64::INFINITY, f64::min);
    if min < -1e-10 * scale {
        return Err(AnalysisError::Invalid {
            what: what.into(),
            detail: format!("not positive semidefinite (smallest eigenvalue {min:.3e})"),
        });
    }
    Ok(())
}

/// The inverse of a symmetric positive-definite R (Cholesky), with a clear error otherwise.
fn spd_inverse(what: &str, r: &DMatrix<f64>) -> Res<DMatrix<f64>> {
    let chol = nalgebra::Cholesky::new(r.clone())
        .ok_or_else(|| AnalysisError::Invalid { what: what.into(), detail: "not positive definite (Cholesky failed)".into() })?;
    let d = chol.l().diagonal();
    let (lo, hi) = d.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), v| (lo.min(v.abs()), hi.max(v.abs())));
    // cond(R) = (hi/lo)² roughly; beyond 1e14 R⁻¹ carries no digits.
    if lo <= 0.0 || (hi / lo).powi(2) > 1e14 {
        return Err(AnalysisError::Singular { what: what.into(), detail: format!("condition number ≈ {:.1e}", (hi / lo).powi(2)) });
    }
    Ok(chol.inverse())
}

/// SVD that cannot panic: nalgebra's ordered SVD panics ("Singular value was NaN") when a finite but
/// huge input overflows inside the iteration, so the unordered one is used (callers take min/max
/// themselves) and non-finite singular values become an error.
fn svd<T: nalgebra::ComplexField<RealField = f64>>(
    m: DMatrix<T>,
    compute_u: bool,
    compute_v: bool,
    what: &str,
) -> Res<nalgebra::SVD<T, nalgebra::Dyn, nalgebra::Dyn>> {
    let s = nalgebra::SVD::try_new_unordered(m, compute_u, compute_v, f64::EPSILON, 100_000)
        .ok_or_else(|| AnalysisError::NoConvergence { what: what.into(), detail: "SVD".into() })?;
    if s.singular_values.iter().all(|v| v.is_finite()) {
        Ok(s)
    } else {
        Err(AnalysisError::NonFinite { what: format!("{what} (overflow in the SVD: entries too large)") })
    }
}

/// Validated (A, B, Q, R) of a Riccati problem; R⁻¹ and G = BR⁻¹Bᵀ precomputed.
struct Problem {
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    q: DMatrix<f64>,
    r: DMatrix<f64>,
    r_inv: DMatrix<f64>,
    g: DMatrix<f64>,
}

fn validate(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, r: &DMatrix<f64>, a_name: &str) -> Res<Problem> {
    let n = a.nrows();
    if n == 0 {
        return Err(AnalysisError::Dimension { what: a_name.into(), expected: "at least 1×1".into(), got: shape(a) });
    }
    check_shape(a_name, a, n, n)?;
    let m = b.ncols();
    if m == 0 || b.nrows() != n {
        return Err(AnalysisError::Dimension { what: "B".into(), expected: format!("{n}×m with m ≥ 1"), got: shape(b) });
    }
    check_shape("Q", q, n, n)?;
    check_shape("R", r, m, m)?;
    for (w, x) in [(a_name, a), ("B", b), ("Q", q), ("R", r)] {
        check_finite(w, x)?;
    }
    let q = check_symmetric("Q", q)?;
    check_psd("Q", &q)?;
    let r = check_symmetric("R", r)?;
    let r_inv = spd_inverse("R", &r)?;
    let g = b * &r_inv * b.transpose();
    let g = (&g + g.transpose()) * 0.5;
    Ok(Problem { a: a.clone(), b: b.clone(), q, r, r_inv, g })
}

// ---------------------------------------------------------------------------------------------
// Eigenvalues, stability

/// Eigenvalues of a real square matrix (real Schur form, bounded iterations: no endless loop on
/// pathological input).
pub fn eigenvalues(what: &str, a: &DMatrix<f64>) -> Res<Vec<Complex<f64>>> {
    if a.nrows() != a.ncols() || a.nrows() == 0 {
        return Err(AnalysisError::Dimension { what: what.into(), expected: "square, non-empty".into(), got: shape(a) });
    }
    check_finite(what, a)?;
    let schur = nalgebra::Schur::try_new(a.clone(), f64::EPSILON, 100_000)
        .ok_or_else(|| AnalysisError::NoConvergence { what: what.into(), detail: "Schur decomposition".into() })?;
    Ok(schur.complex_eigenvalues().iter().cloned().collect())
}

/// Stability of a linear system's matrix, three-way: an integrator (λ = 0 in continuous time, λ = 1 in
/// discrete time) is `Marginal`, which is what the lateral model's position Z always is in open loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stability {
    /// Continuous: all Re λ < 0 (Hurwitz). Discrete: all |λ| < 1 (Schur).
    Stable,
    /// Largest Re λ (or |λ| − 1) within 1e-9·max(1, ρ) of zero.
    Marginal,
    Unstable,
}

impl Stability {
    pub fn as_str(&self) -> &'static str {
        match self {
            Stability::Stable => "stable",
            Stability::Marginal => "marginal",
            Stability::Unstable => "unstable",
        }
    }
}

/// Continuous-time stability and the largest real part.
pub fn hurwitz(eigs: &[Complex<f64>]) -> (Stability, f64) {
    let rho = eigs.iter().fold(0.0f64, |m, l| m.max(l.norm()));
    let max_re = eigs.iter().fold(f64::NEG_INFINITY, |m, l| m.max(l.re));
    let tol = 1e-9 * rho.max(1.0);
    let s = if max_re < -tol {
        Stability::Stable
    } else if max_re <= tol {
        Stability::Marginal
    } else {
        Stability::Unstable
    };
    (s, max_re)
}

/// Discrete-time stability and the spectral radius.
pub fn schur_stable(eigs: &[Complex<f64>]) -> (Stability, f64) {
    let rho = eigs.iter().fold(0.0f64, |m, l| m.max(l.norm()));
    let s = if rho < 1.0 - 1e-9 {
        Stability::Stable
    } else if rho <= 1.0 + 1e-9 {
        Stability::Marginal
    } else {
        Stability::Unstable
    };
    (s, rho)
}

fn to_complex(m: &DMatrix<f64>) -> CMatrix {
    m.map(|v| Complex::new(v, 0.0))
}

/// Smallest singular value of the PBH matrix [A − λI, B] relative to ‖[A, B]‖_F: ≈ 0 iff the mode λ is
/// uncontrollable.
fn pbh_relative_sv(a: &DMatrix<f64>, b: &DMatrix<f64>, lambda: Complex<f64>) -> Res<f64> {
    let n = a.nrows();
    let m = b.ncols();
    let mut p = CMatrix::zeros(n, n + m);
    for i in 0..n {
        for j in 0..n {
            p[(i, j)] = Complex::new(a[(i, j)], 0.0) - if i == j { lambda } else { Complex::new(0.0, 0.0) };
        }
        for j in 0..m {
            p[(i, n + j)] = Complex::new(b[(i, j)], 0.0);
        }
    }
    let scale = (a.norm_squared() + b.norm_squared()).sqrt().max(f64::MIN_POSITIVE);
    let svd = svd(p, false, false, "PBH test")?;
    Ok(svd.singular_values.iter().cloned().fold(f64::INFINITY, f64::min) / scale)
}

/// Relative PBH singular value below which a mode counts as uncontrollable.
pub const PBH_TOL: f64 = 1e-10;

/// Stabilisability by the PBH test on the modes that are not asymptotically stable.
fn check_stabilisable(a: &DMatrix<f64>, b: &DMatrix<f64>, discrete: bool) -> Res<()> {
    let eigs = eigenvalues(if discrete { "Φ" } else { "A" }, a)?;
    let rho = eigs.iter().fold(0.0f64, |m, l| m.max(l.norm())).max(1.0);
    for l in eigs {
        let unstable = if discrete { l.norm() >= 1.0 - 1e-9 } else { l.re >= -1e-9 * rho };
        if unstable {
            let s = pbh_relative_sv(a, b, l)?;
            if s < PBH_TOL {
                return Err(AnalysisError::Invalid {
                    what: "(A, B)".into(),
                    detail: format!(
                        "not stabilisable: the mode λ = {:.6e}{:+.6e}i is uncontrollable (PBH relative singular value {s:.1e})",
                        l.re, l.im
                    ),
                });
            }
        }
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// Kronecker solvers (polishing)

/// Solves AᵀX + XA = −W for symmetric X by the vectorised system (I⊗Aᵀ + Aᵀ⊗I) vec X = −vec W.
fn lyapunov_kron(a: &DMatrix<f64>, w: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = a.nrows();
    let at = a.transpose();
    let mut k = DMatrix::<f64>::zeros(n * n, n * n);
    // Column-major vec: vec(MXN) = (Nᵀ ⊗ M) vec X.
    for i in 0..n {
        for j in 0..n {
            let v = at[(i, j)];
            for blk in 0..n {
                k[(blk * n + i, blk * n + j)] += v; // I⊗Aᵀ
                k[(i * n + blk, j * n + blk)] += v; // Aᵀ⊗I
            }
        }
    }
    let rhs = DMatrix::from_column_slice(n * n, 1, (-w).as_slice());
    let x = k.lu().solve(&rhs)?;
    let x = DMatrix::from_column_slice(n, n, x.as_slice());
    if !x.iter().all(|v| v.is_finite()) {
        return None;
    }
    Some((&x + x.transpose()) * 0.5)
}

/// The t ∈ (0, 2] minimising f(t) = ‖(1 − t)R − t²V‖²_F (the CARE residual along a Newton
/// direction, V = ΔGΔ): f'(t) = 4γt³ + 6βt² + (2α − 4β)t − 2α with α = ‖R‖², β = ⟨R, V⟩,
/// γ = ‖V‖². f'(0) = −2α < 0, so a minimum lies in (0, 2]; its roots are bracketed on a grid and
/// bisected. With V = 0 (a linear problem) t = 1.
fn newton_step_length(r: &DMatrix<f64>, v: &DMatrix<f64>) -> f64 {
    let alpha = r.norm_squared();
    let beta = r.dot(v);
    let gam = v.norm_squared();
    if !(alpha > 0.0 && alpha.is_finite() && beta.is_finite() && gam.is_finite()) {
        return 1.0;
    }
    let f = |t: f64| alpha * (1.0 - t).powi(2) - 2.0 * beta * (1.0 - t) * t * t + gam * t.powi(4);
    let df = |t: f64| 4.0 * gam * t.powi(3) + 6.0 * beta * t * t + (2.0 * alpha - 4.0 * beta) * t - 2.0 * alpha;
    const GRID: usize = 64;
    let (mut best_t, mut best_f) = (2.0, f(2.0));
    let mut lo = 0.0;
    for i in 1..=GRID {
        let hi = 2.0 * i as f64 / GRID as f64;
        if df(lo) < 0.0 && df(hi) >= 0.0 {
            let (mut a, mut b) = (lo, hi);
            for _ in 0..60 {
                let m = 0.5 * (a + b);
                if df(m) < 0.0 {
                    a = m;
                } else {
                    b = m;
                }
            }
            let t = 0.5 * (a + b);
            if f(t) < best_f {
                (best_t, best_f) = (t, f(t));
            }
        }
        lo = hi;
    }
    best_t
}

/// Solves X = AᵀXA + W by (I − Aᵀ⊗Aᵀ) vec X = vec W.
fn stein_kron(a: &DMatrix<f64>, w: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let n = a.nrows();
    let at = a.transpose();
    let mut k = DMatrix::<f64>::identity(n * n, n * n);
    for bi in 0..n {
        for bj in 0..n {
            let s = at[(bi, bj)];
            if s == 0.0 {
                continue;
            }
            for i in 0..n {
                for j in 0..n {
                    k[(bi * n + i, bj * n + j)] -= s * at[(i, j)];
                }
            }
        }
    }
    let rhs = DMatrix::from_column_slice(n * n, 1, w.as_slice());
    let x = k.lu().solve(&rhs)?;
    let x = DMatrix::from_column_slice(n, n, x.as_slice());
    if !x.iter().all(|v| v.is_finite()) {
        return None;
    }
    Some((&x + x.transpose()) * 0.5)
}

// ---------------------------------------------------------------------------------------------
// Continuous

/// The steady-state (stabilising) solution of the CARE and what it implies.
#[derive(Debug, Clone)]
pub struct CareSolution {
    /// Γ (symmetric, positive semidefinite).
    pub gamma: DMatrix<f64>,
    /// K = R⁻¹BᵀΓ, u = −Kx (4.4.4).
    pub gain: DMatrix<f64>,
    /// Eigenvalues of A − BK.
    pub closed_loop_eigenvalues: Vec<Complex<f64>>,
    /// Relative residual of the CARE (see module docs).
    pub residual_rel: f64,
    /// Newton sign-function iterations.
    pub sign_iterations: usize,
    /// Newton–Kleinman polishing steps kept.
    pub newton_steps: usize,
}

/// The CARE residual matrix ΓA + AᵀΓ − ΓGΓ + Q (symmetrised) and its relative norm.
fn care_residual_m(p: &Problem, gamma: &DMatrix<f64>) -> (DMatrix<f64>, f64) {
    let ga = gamma * &p.a;
    let atg = p.a.transpose() * gamma;
    let ggg = gamma * &p.g * gamma;
    let res = &ga + &atg - &ggg + &p.q;
    let res = (&res + res.transpose()) * 0.5;
    let denom = ga.norm() + atg.norm() + ggg.norm() + p.q.norm();
    let rel = if denom == 0.0 { 0.0 } else { res.norm() / denom };
    (res, rel)
}

fn care_residual_p(p: &Problem, gamma: &DMatrix<f64>) -> f64 {
    care_residual_m(p, gamma).1
}

/// Relative residual of ΓA + AᵀΓ − ΓBR⁻¹BᵀΓ + Q = 0 for a given Γ.
pub fn care_residual(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, r: &DMatrix<f64>, gamma: &DMatrix<f64>) -> Res<f64> {
    let p = validate(a, b, q, r, "A")?;
    check_shape("Γ", gamma, a.nrows(), a.nrows())?;
    check_finite("Γ", gamma)?;
    Ok(care_residual_p(&p, gamma))
}

fn hamiltonian(p: &Problem) -> DMatrix<f64> {
    let n = p.a.nrows();
    let mut h = DMatrix::<f64>::zeros(2 * n, 2 * n);
    h.view_mut((0, 0), (n, n)).copy_from(&p.a);
    h.view_mut((0, n), (n, n)).copy_from(&(-&p.g));
    h.view_mut((n, 0), (n, n)).copy_from(&(-&p.q));
    h.view_mut((n, n), (n, n)).copy_from(&(-p.a.transpose()));
    h
}

/// sign(Z) by the scaled Newton iteration Z ← ½(cZ + (cZ)⁻¹), c = |det Z|^(−1/N) until the relative step
/// is below 1e-2, then unscaled (quadratic convergence). Stops at a relative step ≤ 1e-13, or when
/// the step stagnates below 1e-8 (rounding floor of an ill-conditioned H). Fails when Z is singular:
/// H then has eigenvalues on the imaginary axis.
fn matrix_sign(h: &DMatrix<f64>) -> Res<(DMatrix<f64>, usize)> {
    let nn = h.nrows();
    let mut z = h.clone();
    let mut scaling = true;
    let mut prev = f64::INFINITY;
    for it in 1..=100 {
        let lu = z.clone().lu();
        let u = lu.u();
        let logdet: f64 = u.diagonal().iter().map(|v| v.abs().ln()).sum();
        let zinv = lu.try_inverse().filter(|m| m.iter().all(|v| v.is_finite())).ok_or_else(|| AnalysisError::NoConvergence {
            what: "CARE (sign of the Hamiltonian)".into(),
            detail:
                "singular iterate: the Hamiltonian has eigenvalues on the imaginary axis ((A, B) not stabilisable or (Q, A) not detectable)"
                    .into(),
        })?;
        let c = if scaling && logdet.is_finite() { (-logdet / nn as f64).exp() } else { 1.0 };
        let znew = (&z * c + zinv / c) * 0.5;
        let step = (&znew - &z).norm() / znew.norm().max(f64::MIN_POSITIVE);
        z = znew;
        if !step.is_finite() {
            break;
        }
        if step < 1e-2 {
            scaling = false;
        }
        if step <= 1e-13 || (step < 1e-8 && step >= 0.5 * prev) {
            return Ok((z, it));
        }
        prev = step;
    }
    Err(AnalysisError::NoConvergence {
        what: "CARE (sign of the Hamiltonian)".into(),
        detail: "no convergence in 100 Newton iterations (eigenvalues of the Hamiltonian near the imaginary axis)".into(),
    })
}

fn least_squares(m: DMatrix<f64>, rhs: &DMatrix<f64>, what: &str) -> Res<DMatrix<f64>> {
    let svd = svd(m, true, true, what)?;
    let smax = svd.singular_values.iter().cloned().fold(0.0f64, f64::max);
    let smin = svd.singular_values.iter().cloned().fold(f64::INFINITY, f64::min);
    if smin <= 1e-13 * smax {
        return Err(AnalysisError::Singular { what: what.into(), detail: format!("σ_min/σ_max = {:.1e}", smin / smax) });
    }
    svd.solve(rhs, 0.0).map_err(|e| AnalysisError::Singular { what: what.into(), detail: e.into() })
}

/// The stabilising solution of the continuous algebraic Riccati equation (steady state of (4.4.5)).
///
/// Errors: dimensions, non-finite entries, Q not symmetric PSD, R not symmetric positive definite,
/// (A, B) not stabilisable (PBH), Hamiltonian eigenvalues on the imaginary axis, or a result whose
/// closed loop is not Hurwitz.
pub fn solve_care(a: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, r: &DMatrix<f64>) -> Res<CareSolution> {
    let p = validate(a, b, q, r, "A")?;
    check_stabilisable(&p.a, &p.b, false)?;
    let n = p.a.nrows();
    let (w, sign_iterations) = matrix_sign(&hamiltonian(&p))?;
    // (W + I)[I; Γ] = 0  ⇒  [W12; W22 + I] Γ = −[W11 + I; W21]
    let mut lhs = DMatrix::<f64>::zeros(2 * n, n);
    let mut rhs = DMatrix::<f64>::zeros(2 * n, n);
    lhs.view_mut((0, 0), (n, n)).copy_from(&w.view((0, n), (n, n)));
    lhs.view_mut((n, 0), (n, n)).copy_from(&(w.view((n, n), (n, n)) + DMatrix::<f64>::identity(n, n)));
    rhs.view_mut((0, 0), (n, n)).copy_from(&(-(w.view((0, 0), (n, n)) + DMatrix::<f64>::identity(n, n))));
    rhs.view_mut((n, 0), (n, n)).copy_from(&(-w.view((n, 0), (n, n))));
    let gamma = least_squares(lhs, &rhs, "CARE (stable invariant subspace)")?;
    let mut gamma = (&gamma + gamma.transpose()) * 0.5;
    let (mut defect, mut res) = care_residual_m(&p, &gamma);
    let mut newton_steps = 0;
    if n <= KRONECKER_MAX_N {
        // Newton–Kleinman in correction form with exact line search (Benner & Byers 1998): the
        // Newton direction Δ solves (A − GΓ)ᵀΔ + Δ(A − GΓ) = −R(Γ); then R(Γ + tΔ) = (1 − t)R(Γ) −
        // t²ΔGΔ exactly, and t ∈ (0, 2] minimises its norm. Solving for the correction Δ rather than
        // for Γ' from Q + KᵀRK keeps the Lyapunov solve's error proportional to the small Δ. The
        // line search turns a full step that overshoots (‖ΔGΔ‖ ≫ ‖R‖, nearly uncontrollable systems
        // with ‖Γ‖ ~ 1e11) into a shorter one instead of stopping; on the worst of those the residual
        // still stays near its floor ~eps·‖Γ‖ (docs/analysis.md).
        for _ in 0..NEWTON_MAX_STEPS {
            let acl = &p.a - &p.g * &gamma;
            let Some(delta) = lyapunov_kron(&acl, &defect) else { break };
            let quad = &delta * &p.g * &delta;
            let t = newton_step_length(&defect, &quad);
            let next = &gamma + &delta * t;
            let next = (&next + next.transpose()) * 0.5;
            let (d_next, r_next) = care_residual_m(&p, &next);
            if !(r_next < res) {
                break;
            }
            let change = t * delta.norm() / next.norm().max(f64::MIN_POSITIVE);
            gamma = next;
            defect = d_next;
            res = r_next;
            newton_steps += 1;
            if change < 1e-15 {
                break;
            }
        }
    }
    let gain = &p.r_inv * p.b.transpose() * &gamma;
    let closed = &p.a - &p.b * &gain;
    let closed_loop_eigenvalues = eigenvalues("A − BK", &closed)?;
    let (st, max_re) = hurwitz(&closed_loop_eigenvalues);
    if st != Stability::Stable {
        return Err(AnalysisError::NoConvergence {
            what: "CARE".into(),
            detail: format!("the solution found is not stabilising (max Re λ(A − BK) = {max_re:.3e}); is (Q, A) detectable?"),
        });
    }
    if !gamma.iter().all(|v| v.is_finite()) {
        return Err(AnalysisError::NoConvergence { what: "CARE".into(), detail: "non-finite solution".into() });
    }
    Ok(CareSolution { gamma, gain, closed_loop_eigenvalues, residual_rel: res, sign_iterations, newton_steps })
}

/// Γ(t₀) of the finite-horizon problem (4.4.2)–(4.4.5).
#[derive(Debug, Clone)]
pub struct FiniteHorizon {
    pub gamma_t0: DMatrix<f64>,
    /// K(t₀) = R⁻¹BᵀΓ(t₀).
    pub gain_t0: DMatrix<f64>,
    pub steps: usize,
    /// Smallest RK4 step used [s].
    pub min_step_s: f64,
}

/// Integrates −Γ̇ = ΓA + AᵀΓ − ΓBR⁻¹BᵀΓ + Q backwards from Γ(T) = S over `horizon_s` = T − t₀ by RK4.
/// Step: h = min(`step_s`, 0.02/max(ρ(H), 2ρ(A − BR⁻¹BᵀΓ))) re-evaluated every step (ρ(H) = spectral
/// radius of the Hamiltonian = the fastest closed-loop rate; the second term bounds the rate of the flow
/// linearised at the current Γ, large while Γ is still near a heavy S), so that h × rate ≤ 0.02 and RK4
/// is accurate, not merely stable (measured: 5·10⁻¹⁰ relative on the scalar closed form with S = 100,
/// 1.3·10⁻⁸ with 0.05). The last step is cut
/// to land on T. RK4 has the same fixed points as the flow, so a long horizon converges to the CARE
/// solution exactly, not to within the step error. At most 5·10⁶ steps.
pub fn finite_horizon_care(
    a: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: &DMatrix<f64>,
    horizon_s: f64,
    step_s: Option<f64>,
) -> Res<FiniteHorizon> {
    let p = validate(a, b, q, r, "A")?;
    let n = p.a.nrows();
    check_shape("S", s, n, n)?;
    check_finite("S", s)?;
    let s = check_symmetric("S", s)?;
    check_psd("S", &s)?;
    if !(horizon_s.is_finite() && horizon_s > 0.0) {
        return Err(AnalysisError::Invalid {
            what: "horizon T − t₀".into(), detail: format!("must be finite and > 0, got {horizon_s}")
        });
    }
    if let Some(h) = step_s {
        if !(h.is_finite() && h > 0.0) {
            return Err(AnalysisError::Invalid { what: "step".into(), detail: format!("must be finite and > 0, got {h}") });
        }
    }
    let rho = eigenvalues("Hamiltonian", &hamiltonian(&p))?.iter().fold(0.0f64, |m, l| m.max(l.norm()));
    let at = p.a.transpose();
    let f = |g: &DMatrix<f64>| -> DMatrix<f64> { g * &p.a + &at * g - g * &p.g * g + &p.q };
    let mut g = s;
    let (mut tau, mut steps, mut h_min) = (0.0f64, 0usize, f64::INFINITY);
    while tau < horizon_s {
        // The flow linearised at Γ is dΓ ↦ dΓ·A_c + A_cᵀ·dΓ with A_c = A − GΓ: its rates are λ_i + λ_j
        // of A_c, at most 2ρ(A_c). Far from the steady state (Γ = S heavy) that is much faster than ρ(H).
        // (‖A_c‖_F would also bound it but is 10–100× pessimistic for the non-normal A_c of LQR.)
        let ac = &p.a - &p.g * &g;
        let rho_c = match eigenvalues("A − GΓ", &ac) {
            Ok(e) => e.iter().fold(0.0f64, |m, l| m.max(l.norm())),
            Err(_) => ac.norm(),
        };
        let rate = rho.max(2.0 * rho_c);
        let mut h = if rate > 0.0 { RK4_STEP_FACTOR / rate } else { horizon_s };
        if let Some(hu) = step_s {
            h = h.min(hu);
        }
        if tau + h >= horizon_s * (1.0 - 1e-12) {
            h = horizon_s - tau;
        }
        let k1 = f(&g);
        let k2 = f(&(&g + &k1 * (h / 2.0)));
        let k3 = f(&(&g + &k2 * (h / 2.0)));
        let k4 = f(&(&g + &k3 * h));
        g += (k1 + k2 * 2.0 + k3 * 2.0 + k4) * (h / 6.0);
        g = (&g + g.transpose()) * 0.5;
        tau += h;
        steps += 1;
        h_min = h_min.min(h);
        if !g.iter().all(|v| v.is_finite()) || g.norm() > BLOW_UP_NORM {
            return Err(AnalysisError::NoConvergence {
                what: "finite-horizon Riccati".into(),
                detail: format!("Γ blew up at τ = {tau:.6} s"),
            });
        }
        if steps >= 5_000_000 {
            return Err(AnalysisError::Invalid {
                what: "finite horizon".into(),
                detail: format!("more than 5·10⁶ RK4 steps (ρ(H) = {rho:.3e}, T = {horizon_s}); shorten the horizon or the step cap"),
            });
        }
    }
    let gain_t0 = &p.r_inv * p.b.transpose() * &g;
    Ok(FiniteHorizon { gamma_t0: g, gain_t0, steps, min_step_s: h_min })
}

// ---------------------------------------------------------------------------------------------
// Discrete

/// Zero-order-hold discretisation: exp([[A, B], [0, 0]]·dt) = [[Φ, B_d], [0, I]].
pub fn discretize_zoh(a: &DMatrix<f64>, b: &DMatrix<f64>, dt_s: f64) -> Res<(DMatrix<f64>, DMatrix<f64>)> {
    let n = a.nrows();
    if n == 0 || a.ncols() != n {
        return Err(AnalysisError::Dimension { what: "A".into(), expected: "square, non-empty".into(), got: shape(a) });
    }
    if b.nrows() != n || b.ncols() == 0 {
        return Err(AnalysisError::Dimension { what: "B".into(), expected: format!("{n}×m with m ≥ 1"), got: shape(b) });
    }
    check_finite("A", a)?;
    check_finite("B", b)?;
    if !(dt_s.is_finite() && dt_s > 0.0) {
        return Err(AnalysisError::Invalid { what: "dt".into(), detail: format!("must be finite and > 0, got {dt_s}") });
    }
    let m = b.ncols();
    let mut big = DMatrix::<f64>::zeros(n + m, n + m);
    big.view_mut((0, 0), (n, n)).copy_from(&(a * dt_s));
    big.view_mut((0, n), (n, m)).copy_from(&(b * dt_s));
    let e = big.exp();
    if !e.iter().all(|v| v.is_finite()) {
        return Err(AnalysisError::NonFinite { what: "exp(A·dt) (dt too large for this A)".into() });
    }
    Ok((e.view((0, 0), (n, n)).into_owned(), e.view((0, n), (n, m)).into_owned()))
}

/// The stabilising solution of the DARE Γ = ΦᵀΓΦ + Q − ΦᵀΓB(R + BᵀΓB)⁻¹BᵀΓΦ (steady state of (4.4.9)
/// with the T55 sign fix).
#[derive(Debug, Clone)]
pub struct DareSolution {
    pub gamma: DMatrix<f64>,
    /// K = (R + BᵀΓB)⁻¹BᵀΓΦ, u_k = −Kx_k (4.4.8).
    pub gain: DMatrix<f64>,
    /// Eigenvalues of Φ − BK.
    pub closed_loop_eigenvalues: Vec<Complex<f64>>,
    pub residual_rel: f64,
    /// Doubling steps (SDA) or recursion steps ([`dare_by_recursion`]).
    pub iterations: usize,
    /// Hewer polishing steps kept (SDA only).
    pub hewer_steps: usize,
}

fn dare_gain(p: &Problem, gamma: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let btg = p.b.transpose() * gamma;
    let m = &p.r + &btg * &p.b;
    m.lu().solve(&(btg * &p.a))
}

/// The DARE residual matrix ΦᵀΓΦ + Q − ΦᵀΓB(R + BᵀΓB)⁻¹BᵀΓΦ − Γ (symmetrised), its relative
/// norm and the gain K at Γ; None when R + BᵀΓB is singular.
fn dare_residual_m(p: &Problem, gamma: &DMatrix<f64>) -> Option<(DMatrix<f64>, f64, DMatrix<f64>)> {
    let ptgp = p.a.transpose() * gamma * &p.a;
    let k = dare_gain(p, gamma)?;
    // ΦᵀΓB(R + BᵀΓB)⁻¹BᵀΓΦ = ΦᵀΓB·K
    let corr = p.a.transpose() * gamma * &p.b * &k;
    let res = &ptgp + &p.q - &corr - gamma;
    let res = (&res + res.transpose()) * 0.5;
    let denom = ptgp.norm() + p.q.norm() + corr.norm() + gamma.norm();
    let rel = if denom == 0.0 { 0.0 } else { res.norm() / denom };
    Some((res, rel, k))
}

fn dare_residual_p(p: &Problem, gamma: &DMatrix<f64>) -> f64 {
    dare_residual_m(p, gamma).map_or(f64::INFINITY, |(_, rel, _)| rel)
}

/// Relative residual of the (corrected) DARE for a given Γ.
pub fn dare_residual(phi: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, r: &DMatrix<f64>, gamma: &DMatrix<f64>) -> Res<f64> {
    let p = validate(phi, b, q, r, "Φ")?;
    check_shape("Γ", gamma, phi.nrows(), phi.nrows())?;
    check_finite("Γ", gamma)?;
    Ok(dare_residual_p(&p, gamma))
}

fn finish_dare(p: &Problem, gamma: DMatrix<f64>, iterations: usize, hewer_steps: usize) -> Res<DareSolution> {
    if !gamma.iter().all(|v| v.is_finite()) {
        return Err(AnalysisError::NoConvergence { what: "DARE".into(), detail: "non-finite solution".into() });
    }
    let gain = dare_gain(p, &gamma)
        .ok_or_else(|| AnalysisError::Singular { what: "R + BᵀΓB".into(), detail: "singular at the solution".into() })?;
    let closed_loop_eigenvalues = eigenvalues("Φ − BK", &(&p.a - &p.b * &gain))?;
    let (st, rho) = schur_stable(&closed_loop_eigenvalues);
    if st != Stability::Stable {
        return Err(AnalysisError::NoConvergence {
            what: "DARE".into(),
            detail: format!("the solution found is not stabilising (ρ(Φ − BK) = {rho:.6}); is (Q, Φ) detectable?"),
        });
    }
    let residual_rel = dare_residual_p(p, &gamma);
    Ok(DareSolution { gamma, gain, closed_loop_eigenvalues, residual_rel, iterations, hewer_steps })
}

/// The stabilising DARE solution by the structure-preserving doubling algorithm:
/// A₀ = Φ, G₀ = BR⁻¹Bᵀ, H₀ = Q; with W = I + G_kH_k:
/// A_{k+1} = A_kW⁻¹A_k, G_{k+1} = G_k + A_kW⁻¹G_kA_kᵀ, H_{k+1} = H_k + A_kᵀH_kW⁻¹A_k → Γ.
/// Converged at a relative change of H ≤ 1e-14 (or a stagnating change below 1e-9); at most 100
/// doublings (= 2¹⁰⁰ recursion steps). Then Hewer steps polish to rounding (n ≤ [`KRONECKER_MAX_N`]).
pub fn solve_dare(phi: &DMatrix<f64>, b: &DMatrix<f64>, q: &DMatrix<f64>, r: &DMatrix<f64>) -> Res<DareSolution> {
    let p = validate(phi, b, q, r, "Φ")?;
    check_stabilisable(&p.a, &p.b, true)?;
    let n = p.a.nrows();
    let eye = DMatrix::<f64>::identity(n, n);
    let (mut ak, mut gk, mut hk) = (p.a.clone(), p.g.clone(), p.q.clone());
    let mut iterations = 0;
    let mut prev = f64::INFINITY;
    let mut converged = false;
    for it in 1..=100 {
        let lu = (&eye + &gk * &hk).lu();
        let (Some(y1), Some(y2)) = (lu.solve(&ak), lu.solve(&gk)) else {
            return Err(AnalysisError::NoConvergence { what: "DARE (doubling)".into(), detail: "I + GH singular".into() });
        };
        let a_next = &ak * &y1;
        let g_next = &gk + &ak * &y2 * ak.transpose();
        let h_next = &hk + ak.transpose() * &hk * &y1;
        let change = (&h_next - &hk).norm() / h_next.norm().max(f64::MIN_POSITIVE);
        ak = a_next;
        gk = (&g_next + g_next.transpose()) * 0.5;
        hk = (&h_next + h_next.transpose()) * 0.5;
        iterations = it;
        if !hk.iter().all(|v| v.is_finite()) || !change.is_finite() {
            return Err(AnalysisError::NoConvergence {
                what: "DARE (doubling)".into(),
                detail: "iterates blew up (eigenvalues of the symplectic pencil on the unit circle?)".into(),
            });
        }
        if change <= 1e-14 || (change < 1e-9 && change >= 0.5 * prev) {
            converged = true;
            break;
        }
        prev = change;
    }
    if !converged {
        return Err(AnalysisError::NoConvergence { what: "DARE (doubling)".into(), detail: "no convergence in 100 doublings".into() });
    }
    let mut gamma = hk;
    let mut hewer_steps = 0;
    if let (true, Some((mut defect, mut res, mut k))) = (n <= KRONECKER_MAX_N, dare_residual_m(&p, &gamma)) {
        // Hewer in correction form (as Newton–Kleinman above): Δ = (Φ − BK)ᵀΔ(Φ − BK) + R(Γ),
        // Γ' = Γ + Δ, K the optimal gain at Γ; equal to Γ' = (Φ − BK)ᵀΓ'(Φ − BK) + Q + KᵀRK.
        for _ in 0..10 {
            let acl = &p.a - &p.b * &k;
            let Some(delta) = stein_kron(&acl, &defect) else { break };
            let next = &gamma + &delta;
            let next = (&next + next.transpose()) * 0.5;
            let Some((d_next, r_next, k_next)) = dare_residual_m(&p, &next) else { break };
            if !(r_next < res) {
                break;
            }
            let change = delta.norm() / next.norm().max(f64::MIN_POSITIVE);
            gamma = next;
            (defect, res, k) = (d_next, r_next, k_next);
            hewer_steps += 1;
            if change < 1e-15 {
                break;
            }
        }
    }
    finish_dare(&p, gamma, iterations, hewer_steps)
}

/// Which sign of ΦᵀΓ_{k+1}Φ the recursion (4.4.9) uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RiccatiSign {
    /// Γ_k = +ΦᵀΓΦ + Q − ΦᵀΓB(R + BᵀΓB)⁻¹BᵀΓΦ (DIGEST T55).
    Corrected,
    /// Γ_k = −ΦᵀΓΦ + Q − … as printed in the monograph; diverges.
    Printed,
}

/// Outcome of running (4.4.9) backwards from Γ_N = S.
#[derive(Debug, Clone)]
pub struct Recursion {
    /// The last finite iterate.
    pub gamma: DMatrix<f64>,
    /// Steps taken.
    pub steps: usize,
    /// Relative change between the last two iterates fell below the tolerance.
    pub converged: bool,
    /// The step at which ‖Γ‖_F exceeded [`BLOW_UP_NORM`], became non-finite or made R + BᵀΓB singular.
    pub blew_up_at: Option<usize>,
    /// ‖Γ_k‖_F after each step.
    pub norms: Vec<f64>,
}

/// Runs the Riccati recursion (4.4.9) backwards from Γ_N = S for up to `max_steps` steps, stopping on
/// convergence (relative change ≤ `tol`) or blow-up. Never fails on divergence: divergence is the
/// answer for [`RiccatiSign::Printed`]; input errors are errors.
#[allow(clippy::too_many_arguments)]
pub fn riccati_recursion(
    phi: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    s: &DMatrix<f64>,
    sign: RiccatiSign,
    max_steps: usize,
    tol: f64,
) -> Res<Recursion> {
    let p = validate(phi, b, q, r, "Φ")?;
    let n = p.a.nrows();
    check_shape("S", s, n, n)?;
    check_finite("S", s)?;
    let s = check_symmetric("S", s)?;
    if !(tol.is_finite() && tol >= 0.0) {
        return Err(AnalysisError::Invalid { what: "tolerance".into(), detail: format!("must be finite and ≥ 0, got {tol}") });
    }
    let sgn = match sign {
        RiccatiSign::Corrected => 1.0,
        RiccatiSign::Printed => -1.0,
    };
    let pt = p.a.transpose();
    let mut g = s;
    let mut norms = Vec::new();
    let (mut converged, mut blew_up_at) = (false, None);
    let mut steps = 0;
    for k in 1..=max_steps {
        steps = k;
        let btg = p.b.transpose() * &g;
        let m = &p.r + &btg * &p.b;
        let Some(kk) = m.lu().solve(&(&btg * &p.a)) else {
            blew_up_at = Some(k);
            break;
        };
        let next = (&pt * &g * &p.a) * sgn + &p.q - &pt * &g * &p.b * kk;
        let next = (&next + next.transpose()) * 0.5;
        let nn = next.norm();
        if !nn.is_finite() || nn > BLOW_UP_NORM {
            norms.push(nn);
            blew_up_at = Some(k);
            break;
        }
        let change = (&next - &g).norm() / nn.max(f64::MIN_POSITIVE);
        g = next;
        norms.push(nn);
        if change <= tol {
            converged = true;
            break;
        }
    }
    Ok(Recursion { gamma: g, steps, converged, blew_up_at, norms })
}

/// The DARE by running the corrected recursion from Γ = Q until the relative change is ≤ `tol`
/// (e.g. [`RECURSION_TOL`]); NoConvergence after `max_steps`. Linear convergence at the rate
/// ρ(Φ − BK)², so slow for lightly damped closed loops — [`solve_dare`] is the production solver; this
/// is the literal (4.4.9) as an independent check.
pub fn dare_by_recursion(
    phi: &DMatrix<f64>,
    b: &DMatrix<f64>,
    q: &DMatrix<f64>,
    r: &DMatrix<f64>,
    tol: f64,
    max_steps: usize,
) -> Res<DareSolution> {
    let p = validate(phi, b, q, r, "Φ")?;
    let rec = riccati_recursion(phi, b, q, r, &p.q, RiccatiSign::Corrected, max_steps, tol)?;
    if !rec.converged {
        return Err(AnalysisError::NoConvergence {
            what: "DARE (recursion (4.4.9))".into(),
            detail: match rec.blew_up_at {
                Some(k) => format!("blew up at step {k}"),
                None => format!("relative change still above {tol:.1e} after {max_steps} steps"),
            },
        });
    }
    finish_dare(&p, rec.gamma, rec.steps, 0)
}

// ---------------------------------------------------------------------------------------------
// Bryson weights

/// Diagonal weights of the cost (4.4.2).
#[derive(Debug, Clone)]
pub struct BrysonWeights {
    pub q: DMatrix<f64>,
    pub r: DMatrix<f64>,
    pub s: DMatrix<f64>,
}

/// q_ii = 1/(x²_{i,max}(T − t₀)), S_ii = 1/x²_{i,max}(T), r_jj = 1/(u²_{j,max}(T − t₀)). `x_max_final`
/// is the allowed terminal deviation x_{i,max}(T) (defaults to `x_max`).
pub fn bryson_weights(x_max: &[f64], x_max_final: Option<&[f64]>, u_max: &[f64], horizon_s: f64) -> Res<BrysonWeights> {
    let pos = |what: &str, v: &[f64]| -> Res<()> {
        if v.is_empty() {
            return Err(AnalysisError::Dimension { what: what.into(), expected: "at least one entry".into(), got: "0".into() });
        }
        match v.iter().find(|x| !(x.is_finite() && **x > 0.0)) {
            Some(bad) => Err(AnalysisError::Invalid { what: what.into(), detail: format!("entries must be finite and > 0, got {bad}") }),
            None => Ok(()),
        }
    };
    pos("x_max", x_max)?;
    pos("u_max", u_max)?;
    let xf = x_max_final.unwrap_or(x_max);
    pos("x_max(T)", xf)?;
    if xf.len() != x_max.len() {
        return Err(AnalysisError::Dimension {
            what: "x_max(T)".into(),
            expected: format!("{}", x_max.len()),
            got: format!("{}", xf.len()),
        });
    }
    if !(horizon_s.is_finite() && horizon_s > 0.0) {
        return Err(AnalysisError::Invalid {
            what: "horizon T − t₀".into(), detail: format!("must be finite and > 0, got {horizon_s}")
        });
    }
    let diag = |v: &[f64], t: f64| DMatrix::from_diagonal(&nalgebra::DVector::from_iterator(v.len(), v.iter().map(|x| 1.0 / (x * x * t))));
    Ok(BrysonWeights { q: diag(x_max, horizon_s), r: diag(u_max, horizon_s), s: diag(xf, 1.0) })
}

// ---------------------------------------------------------------------------------------------
// Lateral model (4.4.1)

/// Parameters of the lateral (yaw-plane) model (4.4.1), x = [Z, V_z, ψ, ψ̇], u = δ:
///
/// ```text
/// Ż = V_z,  V̇_z = −a₁V_z − a₂ψ − a₃δ,  ψ̈ = −a₄V_z − a₅ψ − a₆δ,   a₂ = (P + C_z^β·q·S)/m
/// ```
///
/// The monograph gives no numbers, so [`Default`] is an **invented** but physically sized vehicle at
/// ≈ 10 s of boosted flight: m = 500 kg, P = 20 kN, q = ½ρV² = 45 kPa (V ≈ 300 m/s at ρ ≈ 1 kg/m³),
/// S = 0.1 m², C_z^β = 2 /rad; a₁ = 0.06 1/s (≈ C_z^β qS/(mV)), a₃ = 10 m/s² per rad of δ,
/// a₄ = 0.01 rad/s² per m/s, a₅ = 3.75 1/s² (weathercock stiffness), a₆ = 40 1/s² (control moment).
/// With these the open loop is unstable for P > 2.25 kN (the constant term a₁a₅ − a₂a₄ of the
/// cubic factor of det(sI − A) = s[(s + a₁)(s² + a₅) − a₂a₄] changes sign), besides the Z integrator.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LateralParams {
    /// P [N]
    pub thrust_n: f64,
    /// m [kg]
    pub mass_kg: f64,
    /// C_z^β [1/rad]
    pub side_force_derivative_per_rad: f64,
    /// q [Pa]
    pub dynamic_pressure_pa: f64,
    /// S [m²]
    pub reference_area_m2: f64,
    /// a₁ = a_vzvz [1/s]
    pub a1_per_s: f64,
    /// a₃ = a_vzδ [m/s² per rad]
    pub a3_mps2_per_rad: f64,
    /// a₄ = a_ψvz [rad/s² per m/s]
    pub a4_radps2_per_mps: f64,
    /// a₅ = a_ψψ [1/s²]
    pub a5_per_s2: f64,
    /// a₆ = a_ψδ [1/s²]
    pub a6_per_s2: f64,
}

impl Default for LateralParams {
    fn default() -> Self {
        LateralParams {
            thrust_n: 20_000.0,
            mass_kg: 500.0,
            side_force_derivative_per_rad: 2.0,
            dynamic_pressure_pa: 45_000.0,
            reference_area_m2: 0.1,
            a1_per_s: 0.06,
            a3_mps2_per_rad: 10.0,
            a4_radps2_per_mps: 0.01,
            a5_per_s2: 3.75,
            a6_per_s2: 40.0,
        }
    }
}

/// Names accepted by [`LateralParams::set`] and the sweep, with units.
pub const LATERAL_PARAM_NAMES: [(&str, &str); 10] = [
    ("thrust", "N"),
    ("mass", "kg"),
    ("cz-beta", "1/rad"),
    ("dynamic-pressure", "Pa"),
    ("area", "m²"),
    ("a1", "1/s"),
    ("a3", "m/s²/rad"),
    ("a4", "rad/s²/(m/s)"),
    ("a5", "1/s²"),
    ("a6", "1/s²"),
];

/// Allowed deviations for the Bryson weights of the lateral model: Z 10 m, V_z 5 m/s, ψ 0.1 rad,
/// ψ̇ 0.5 rad/s; δ 0.2 rad (≈ 11°); horizon T − t₀ = 20 s (invented, like the coefficients).
pub const LATERAL_X_MAX: [f64; 4] = [10.0, 5.0, 0.1, 0.5];
pub const LATERAL_U_MAX: [f64; 1] = [0.2];
pub const LATERAL_HORIZON_S: f64 = 20.0;
/// State names of the lateral model; V_z (index 1) is the dominant state of the sweep (§4.4).
pub const LATERAL_STATES: [&str; 4] = ["Z", "V_z", "psi", "psi_dot"];
pub const LATERAL_DOMINANT_STATE: usize = 1;

impl LateralParams {
    /// a₂ = (P + C_z^β q S)/m [m/s² per rad].
    pub fn a2(&self) -> f64 {
        (self.thrust_n + self.side_force_derivative_per_rad * self.dynamic_pressure_pa * self.reference_area_m2) / self.mass_kg
    }

    /// [a₁, …, a₆].
    pub fn coefficients(&self) -> [f64; 6] {
        [self.a1_per_s, self.a2(), self.a3_mps2_per_rad, self.a4_radps2_per_mps, self.a5_per_s2, self.a6_per_s2]
    }

    pub fn get(&self, name: &str) -> Res<f64> {
        Ok(match name {
            "thrust" => self.thrust_n,
            "mass" => self.mass_kg,
            "cz-beta" => self.side_force_derivative_per_rad,
            "dynamic-pressure" => self.dynamic_pressure_pa,
            "area" => self.reference_area_m2,
            "a1" => self.a1_per_s,
            "a3" => self.a3_mps2_per_rad,
            "a4" => self.a4_radps2_per_mps,
            "a5" => self.a5_per_s2,
            "a6" => self.a6_per_s2,
            _ => return Err(unknown_param(name)),
        })
    }

    pub fn set(&mut self, name: &str, value: f64) -> Res<()> {
        if !value.is_finite() {
            return Err(AnalysisError::NonFinite { what: format!("lateral parameter {name}") });
        }
        let slot = match name {
            "thrust" => &mut self.thrust_n,
            "mass" => &mut self.mass_kg,
            "cz-beta" => &mut self.side_force_derivative_per_rad,
            "dynamic-pressure" => &mut self.dynamic_pressure_pa,
            "area" => &mut self.reference_area_m2,
            "a1" => &mut self.a1_per_s,
            "a3" => &mut self.a3_mps2_per_rad,
            "a4" => &mut self.a4_radps2_per_mps,
            "a5" => &mut self.a5_per_s2,
            "a6" => &mut self.a6_per_s2,
            _ => return Err(unknown_param(name)),
        };
        *slot = value;
        Ok(())
    }

    /// (A, B) of (4.4.1). Errors on non-finite values or m ≤ 0.
    pub fn matrices(&self) -> Res<(DMatrix<f64>, DMatrix<f64>)> {
        if !(self.mass_kg.is_finite() && self.mass_kg > 0.0) {
            return Err(AnalysisError::Invalid { what: "mass".into(), detail: format!("must be finite and > 0, got {}", self.mass_kg) });
        }
        let [a1, a2, a3, a4, a5, a6] = self.coefficients();
        #[rustfmt::skip]
        let a = DMatrix::from_row_slice(4, 4, &[
            0.0, 1.0, 0.0, 0.0,
            0.0, -a1, -a2, 0.0,
            0.0, 0.0, 0.0, 1.0,
            0.0, -a4, -a5, 0.0,
        ]);
        let b = DMatrix::from_column_slice(4, 1, &[0.0, -a3, 0.0, -a6]);
        check_finite("lateral A", &a)?;
        check_finite("lateral B", &b)?;
        Ok((a, b))
    }
}

fn unknown_param(name: &str) -> AnalysisError {
    let names: Vec<&str> = LATERAL_PARAM_NAMES.iter().map(|(n, _)| *n).collect();
    AnalysisError::Invalid { what: "lateral parameter".into(), detail: format!("unknown `{name}` (known: {})", names.join(", ")) }
}

// ---------------------------------------------------------------------------------------------
// Controllability: Kalman rank (balanced, for the sweep; criteria.rs has the scaled report) and the modal degree

/// Kalman controllability matrix [B, AB, …, A^{n−1}B]: [`super::criteria::controllability_matrix`],
/// with at least one input required.
pub fn controllability_matrix(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Res<DMatrix<f64>> {
    if b.ncols() == 0 || a.nrows() == 0 {
        return Err(AnalysisError::Dimension {
            what: "A, B".into(),
            expected: "non-empty, m ≥ 1 inputs".into(),
            got: format!("{} and {}", shape(a), shape(b)),
        });
    }
    check_finite("A", a)?;
    check_finite("B", b)?;
    super::criteria::controllability_matrix(a, b)
}

/// Rank of the controllability matrix after balancing (rows to unit max, then columns to unit norm —
/// a state and input/derivative rescaling, so the rank is the system's), with singular values
/// relative to the largest; a singular value counts if > `rel_tol` (e.g. 1e-10).
pub fn balanced_controllability_rank(a: &DMatrix<f64>, b: &DMatrix<f64>, rel_tol: f64) -> Res<(usize, Vec<f64>)> {
    let mut c = controllability_matrix(a, b)?;
    for mut row in c.row_iter_mut() {
        let s = row.iter().fold(0.0f64, |m, v| m.max(v.abs()));
        if s > 0.0 {
            row /= s;
        }
    }
    for mut col in c.column_iter_mut() {
        let s = col.norm();
        if s > 0.0 {
            col /= s;
        }
    }
    let svd = svd(c, false, false, "controllability rank")?;
    let smax = svd.singular_values.iter().cloned().fold(0.0f64, f64::max);
    if smax == 0.0 {
        return Ok((0, vec![0.0; a.nrows()]));
    }
    let rel: Vec<f64> = svd.singular_values.iter().map(|s| s / smax).collect();
    Ok((rel.iter().filter(|s| **s > rel_tol).count(), rel))
}

/// Canonical (modal) controllability of (A, B) and the degree of one state's dominant mode.
#[derive(Debug, Clone)]
pub struct ModalControllability {
    pub eigenvalues: Vec<Complex<f64>>,
    /// Columns: unit-2-norm right eigenvectors of A (raw state units).
    pub eigenvectors: CMatrix,
    /// B* = V⁻¹B (4.4.10), n×m.
    pub b_star: CMatrix,
    /// ‖row j of B*‖₂ per mode.
    pub b_star_norm: Vec<f64>,
    /// Participation factors p_ij = |V_ij (V⁻¹)_ji| (state i, mode j): scale- and normalisation-free.
    pub participation: DMatrix<f64>,
    /// The mode in which the chosen state participates most (the first of a conjugate pair).
    pub dominant_mode: usize,
    /// γ = ‖B*_dominant‖ / max_j ‖B*_j‖ ∈ [0, 1].
    pub degree: f64,
    /// cond₂(V): large when two eigenvectors are nearly parallel (a nearly defective A), which inflates
    /// the |B*| of both modes — read γ with it.
    pub eigenvector_condition: f64,
}

/// Null vector of (A − λI) by complex SVD (right singular vector of the smallest singular value).
fn eigenvector(a: &DMatrix<f64>, lambda: Complex<f64>) -> Res<nalgebra::DVector<Complex<f64>>> {
    let n = a.nrows();
    let mut m = to_complex(a);
    for i in 0..n {
        m[(i, i)] -= lambda;
    }
    let svd = svd(m, false, true, "eigenvector")?;
    let vt = svd.v_t.ok_or_else(|| AnalysisError::NoConvergence { what: "eigenvector".into(), detail: "no Vᴴ".into() })?;
    let (idx, _) = svd.singular_values.iter().enumerate().fold((0, f64::INFINITY), |acc, (i, s)| if *s < acc.1 { (i, *s) } else { acc });
    let v = vt.row(idx).transpose().map(|c| c.conj());
    let nv = v.norm();
    Ok(v / Complex::new(nv, 0.0))
}

/// B* = V⁻¹B with unit-norm eigenvectors of A and the degree of the mode dominated by `state`.
/// Needs distinct eigenvalues (min |λ_i − λ_j| > 1e-7·max(1, ρ(A))) and a well-conditioned V
/// (cond ≤ 1e12); otherwise `RepeatedEigenvalues` / `Singular`.
pub fn modal_controllability(a: &DMatrix<f64>, b: &DMatrix<f64>, state: usize) -> Res<ModalControllability> {
    let n = a.nrows();
    if b.nrows() != n || b.ncols() == 0 {
        return Err(AnalysisError::Dimension { what: "B".into(), expected: format!("{n}×m with m ≥ 1"), got: shape(b) });
    }
    check_finite("B", b)?;
    if state >= n {
        return Err(AnalysisError::Dimension { what: "state index".into(), expected: format!("< {n}"), got: format!("{state}") });
    }
    let eigs = eigenvalues("A", a)?;
    let rho = eigs.iter().fold(0.0f64, |m, l| m.max(l.norm())).max(1.0);
    for i in 0..n {
        for j in i + 1..n {
            let d = (eigs[i] - eigs[j]).norm();
            if d <= 1e-7 * rho {
                return Err(AnalysisError::RepeatedEigenvalues {
                    what: "modal controllability".into(),
                    detail: format!("λ{} ≈ λ{} ≈ {:.6e}{:+.6e}i (|Δ| = {d:.1e})", i + 1, j + 1, eigs[i].re, eigs[i].im),
                });
            }
        }
    }
    let mut v = CMatrix::zeros(n, n);
    for (j, l) in eigs.iter().enumerate() {
        v.set_column(j, &eigenvector(a, *l)?);
    }
    let sv = svd(v.clone(), false, false, "eigenvector matrix")?.singular_values;
    let (smin, smax) = sv.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), s| (lo.min(*s), hi.max(*s)));
    if !(smin > 1e-12 * smax) {
        return Err(AnalysisError::Singular {
            what: "eigenvector matrix V".into(),
            detail: format!("cond ≈ {:.1e} (nearly defective A)", smax / smin),
        });
    }
    let w = v
        .clone()
        .try_inverse()
        .ok_or_else(|| AnalysisError::Singular { what: "eigenvector matrix V".into(), detail: "not invertible".into() })?;
    let b_star = &w * to_complex(b);
    let b_star_norm: Vec<f64> = (0..n).map(|j| b_star.row(j).norm()).collect();
    let participation = DMatrix::from_fn(n, n, |i, j| (v[(i, j)] * w[(j, i)]).norm());
    let mut dominant_mode = 0;
    for j in 1..n {
        // Strictly greater (with a relative margin) so the first of a conjugate pair wins the tie.
        if participation[(state, j)] > participation[(state, dominant_mode)] * (1.0 + 1e-9) {
            dominant_mode = j;
        }
    }
    let bmax = b_star_norm.iter().cloned().fold(0.0f64, f64::max);
    let degree = if bmax > 0.0 { b_star_norm[dominant_mode] / bmax } else { 0.0 };
    Ok(ModalControllability {
        eigenvalues: eigs,
        eigenvectors: v,
        b_star,
        b_star_norm,
        participation,
        dominant_mode,
        degree,
        eigenvector_condition: smax / smin,
    })
}

// ---------------------------------------------------------------------------------------------
// Parameter sweep (controllability-degree optimisation, L1477–L1517)

/// Discrete or continuous design in the sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Design {
    Continuous,
    /// ZOH with this sample period [s]; cost Q_d = Q·dt, R_d = R·dt (rectangle rule of (4.4.2)).
    Discrete {
        dt_s: f64,
    },
}

/// The modal part of a sweep point.
#[derive(Debug, Clone)]
pub struct SweepModal {
    /// Eigenvalue of the mode dominated by the chosen state (of A, or of Φ in a discrete design).
    pub mode: Complex<f64>,
    pub b_star_abs: f64,
    pub degree: f64,
}

/// The LQR part of a sweep point.
#[derive(Debug, Clone)]
pub struct SweepLqr {
    pub gain: Vec<f64>,
    pub closed_loop: Stability,
    /// max Re λ(A − BK) (continuous) or ρ(Φ − BK) (discrete).
    pub closed_loop_margin: f64,
}

#[derive(Debug, Clone)]
pub struct SweepPoint {
    pub value: f64,
    pub a2: f64,
    pub open_loop: Stability,
    /// max Re λ(A) (continuous) or ρ(Φ) (discrete).
    pub open_loop_margin: f64,
    /// Kalman rank of (A, B) (balanced, 1e-10).
    pub controllability_rank: usize,
    pub modal: Result<SweepModal, AnalysisError>,
    pub lqr: Result<SweepLqr, AnalysisError>,
}

/// Sweeps `param` linearly from `from` to `to` in `steps` points (≥ 2; 1 gives `from` only) and, at
/// each point, checks stability (open loop, then the LQR closed loop), computes the modal degree of
/// `state` and the LQR gain with the given weights. A failure at one point (repeated eigenvalues,
/// uncontrollable mode) is recorded in that point, not returned; bad sweep arguments are errors.
#[allow(clippy::too_many_arguments)]
pub fn sweep(
    base: &LateralParams,
    param: &str,
    from: f64,
    to: f64,
    steps: usize,
    weights: &BrysonWeights,
    state: usize,
    design: Design,
) -> Res<Vec<SweepPoint>> {
    base.get(param)?;
    if !(from.is_finite() && to.is_finite()) {
        return Err(AnalysisError::NonFinite { what: "sweep range".into() });
    }
    if steps == 0 || steps > 100_000 {
        return Err(AnalysisError::Invalid { what: "sweep steps".into(), detail: format!("must be in 1..=100000, got {steps}") });
    }
    if let Design::Discrete { dt_s } = design {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(AnalysisError::Invalid { what: "dt".into(), detail: format!("must be finite and > 0, got {dt_s}") });
        }
    }
    let mut out = Vec::with_capacity(steps);
    for i in 0..steps {
        let value = if steps == 1 { from } else { from + (to - from) * i as f64 / (steps - 1) as f64 };
        let mut p = *base;
        p.set(param, value)?;
        let (a, b) = p.matrices()?;
        let (a, b, q, r) = match design {
            Design::Continuous => (a, b, weights.q.clone(), weights.r.clone()),
            Design::Discrete { dt_s } => {
                let (phi, bd) = discretize_zoh(&a, &b, dt_s)?;
                (phi, bd, &weights.q * dt_s, &weights.r * dt_s)
            }
        };
        let ol = eigenvalues("A", &a)?;
        let (open_loop, open_loop_margin) = match design {
            Design::Continuous => hurwitz(&ol),
            Design::Discrete { .. } => schur_stable(&ol),
        };
        let (controllability_rank, _) = balanced_controllability_rank(&a, &b, 1e-10)?;
        let modal = modal_controllability(&a, &b, state).map(|m| SweepModal {
            mode: m.eigenvalues[m.dominant_mode],
            b_star_abs: m.b_star_norm[m.dominant_mode],
            degree: m.degree,
        });
        let lqr = match design {
            Design::Continuous => solve_care(&a, &b, &q, &r).map(|s| {
                let (st, mg) = hurwitz(&s.closed_loop_eigenvalues);
                SweepLqr { gain: s.gain.iter().cloned().collect(), closed_loop: st, closed_loop_margin: mg }
            }),
            Design::Discrete { .. } => solve_dare(&a, &b, &q, &r).map(|s| {
                let (st, mg) = schur_stable(&s.closed_loop_eigenvalues);
                SweepLqr { gain: s.gain.iter().cloned().collect(), closed_loop: st, closed_loop_margin: mg }
            }),
        };
        out.push(SweepPoint { value, a2: p.a2(), open_loop, open_loop_margin, controllability_rank, modal, lqr });
    }
    Ok(out)
}
