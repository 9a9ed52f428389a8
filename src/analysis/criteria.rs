//! Controllability and observability criteria of monograph §4.1–4.2, 4.5 (DIGEST §8, V9):
//! Kalman rank tests (4.1.2)/(4.1.4), the adjoint system (4.1.3), the Cramer-determinant
//! criterion (4.1.5)–(4.1.6) and the canonical (modal) criterion (4.1.7)–(4.1.9) with the degrees
//! (4.2.3)/(4.5.1) and the numerical degree γ (4.5.2).
//!
//! **Scaling.** INS models mix m/s, rad and rad/s (g ≈ 10 next to 1/R ≈ 1.6·10⁻⁷), so a rank or a
//! degree computed on the raw matrices measures the units as much as the system. Every entry
//! point takes nominal state magnitudes `D = diag(scale)` (default all 1) and works on the
//! scaled system `A_s = D⁻¹AD`, `H_s = HD`, `B_s = D⁻¹B` (the state `x_s = D⁻¹x` is O(1)).
//! Results (weak directions, eigenvectors) are mapped back to the raw state space.
//!
//! **Time normalisation.** The Kalman matrices stack powers of A. In SI units the scaled A has
//! rates ~10⁻³ s⁻¹, so `H A⁷` is 10⁻²¹ of `H` and rounding would decide the rank. The rank tests
//! therefore use `Ā = A_s/ρ` with `ρ = ‖A_s‖₂` (or a given `time_scale`); the rank is invariant
//! under this (each block row/column is multiplied by ρ⁻ᵏ), the singular values are not, so they
//! are reported for the time-normalised matrix. `time_scale = 1` gives the plain matrix (in
//! minute units that is the DIGEST §14(d) table).
//!
//! **Rank tolerance.** σᵢ counts when `σᵢ > tol·σ₁` with `tol = max(rel_tol, max(rows, cols)·ε)`
//! (ε = f64::EPSILON; the LAPACK/numpy `matrix_rank` default). A smaller `rel_tol` than that is
//! raised to it: below it the singular values are rounding noise.
//!
//! Every function validates its input (finite, consistent dimensions) and returns
//! [`AnalysisError`] instead of panicking.

use super::AnalysisError;
use crate::linalg::{svd_right, MAX_ITER};
use nalgebra::{Complex, DMatrix, DVector};
use serde::Serialize;

/// Default relative eigenvalue gap `|λᵢ − λⱼ| ≤ tol·max|λ|` under which two eigenvalues count as
/// repeated for the canonical criterion. A Jordan block of size k perturbs its eigenvalue by
/// ~ε^(1/k)·‖A‖ (10⁻⁸ for k = 2), so the tolerance must sit above that; genuine INS modes are far
/// apart in relative terms (the Foucault split of the Schuler pairs is ~5 %).
pub const REPEATED_EIG_REL_TOL: f64 = 1e-6;

/// Largest condition number of the (unit-column) eigenvector matrix the canonical criterion
/// accepts; above it the matrix is numerically defective (nearly repeated eigenvalues with one
/// eigenvector) and `Ψ⁻¹B` is meaningless.
pub const MAX_EIGVEC_COND: f64 = 1e10;

/// Default relative level under which a row of the canonical input matrix counts as zero
/// (mode not excited: uncontrollable / unobservable), relative to the largest row.
pub const MODE_ZERO_REL_TOL: f64 = 1e-10;

/// Default relative rank tolerance of the Cramer coefficient matrix. Faddeev–LeVerrier is not
/// backward stable: its coefficient errors grow like n·cond·ε, so the plain SVD tolerance
/// (≈ 10⁻¹⁵) would count its rounding as information.
pub const CRAMER_REL_TOL: f64 = 1e-11;

/// Options shared by the rank tests and criteria.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RankOptions {
    /// Nominal magnitude of each state (raw units), all > 0; `None` = all 1.
    pub scale: Option<Vec<f64>>,
    /// Relative singular-value tolerance (see the module docs); `None` = the default.
    pub rel_tol: Option<f64>,
    /// ρ of the time normalisation `Ā = A_s/ρ`; `None` = `‖A_s‖₂` (1 if A = 0).
    pub time_scale: Option<f64>,
}

/// A direction of the state space the test finds weak (or null).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct WeakDirection {
    /// σ/σ₁ of the singular value this direction belongs to.
    pub relative_sigma: f64,
    /// σ is below the tolerance: the direction is in the numerical null space (unobservable /
    /// unreachable); otherwise it is only the weakest one of a full-rank test.
    pub below_tolerance: bool,
    /// In raw state units, normalised so the largest |component| is 1 (and that one positive).
    pub direction: Vec<f64>,
    /// The same direction in scaled coordinates `D⁻¹x`, unit 2-norm, same sign convention.
    pub scaled_direction: Vec<f64>,
}

/// Result of a Kalman rank test (or of a stripped / total observability matrix).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct RankReport {
    /// State dimension.
    pub n: usize,
    pub rank: usize,
    pub full_rank: bool,
    /// Singular values of the scaled, time-normalised matrix, descending.
    pub singular_values: Vec<f64>,
    /// σᵢ/σ₁ (all 0 if σ₁ = 0).
    pub relative_singular_values: Vec<f64>,
    /// The relative tolerance used.
    pub rel_tolerance: f64,
    /// ρ used for the time normalisation (1 for discrete-time stacks).
    pub time_scale: f64,
    /// The nominal state magnitudes used.
    pub scale: Vec<f64>,
    /// The null-space directions (σ below tolerance), weakest first; for a full-rank matrix the
    /// single weakest direction (`below_tolerance = false`).
    pub weak_directions: Vec<WeakDirection>,
}

// ---------------------------------------------------------------------------------------------
// validation and scaling helpers (shared with `degree`; the SVD and pseudo-inverse are in `linalg`)

pub(crate) fn check_finite(what: &str, m: &DMatrix<f64>) -> Result<(), AnalysisError> {
    if m.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(AnalysisError::NonFinite { what: what.to_string() })
    }
}

fn dim_err(what: &str, expected: String, got: String) -> AnalysisError {
    AnalysisError::Dimension { what: what.to_string(), expected, got }
}

/// Square, non-empty, finite; returns n.
pub(crate) fn check_square(what: &str, a: &DMatrix<f64>) -> Result<usize, AnalysisError> {
    let (r, c) = a.shape();
    if r == 0 || r != c {
        return Err(dim_err(what, "a non-empty square matrix".into(), format!("{r}×{c}")));
    }
    check_finite(what, a)?;
    Ok(r)
}

/// `m` has `n` columns, at least one row, finite entries.
pub(crate) fn check_cols(what: &str, m: &DMatrix<f64>, n: usize) -> Result<(), AnalysisError> {
    let (r, c) = m.shape();
    if c != n || r == 0 {
        return Err(dim_err(what, format!("at least 1 row and {n} columns"), format!("{r}×{c}")));
    }
    check_finite(what, m)
}

/// `m` has `n` rows, at least one column, finite entries.
pub(crate) fn check_rows(what: &str, m: &DMatrix<f64>, n: usize) -> Result<(), AnalysisError> {
    let (r, c) = m.shape();
    if r != n || c == 0 {
        return Err(dim_err(what, format!("{n} rows and at least 1 column"), format!("{r}×{c}")));
    }
    check_finite(what, m)
}

/// The nominal magnitudes: `n` finite positive values, default 1.
pub(crate) fn scale_of(scale: Option<&[f64]>, n: usize) -> Result<Vec<f64>, AnalysisError> {
    match scale {
        None => Ok(vec![1.0; n]),
        Some(s) => {
            if s.len() != n {
                return Err(dim_err("state scale", format!("{n} values"), format!("{}", s.len())));
            }
            if let Some(bad) = s.iter().find(|v| !(v.is_finite() && **v > 0.0)) {
                return Err(AnalysisError::Invalid {
                    what: "state scale".into(),
                    detail: format!("nominal magnitudes must be finite and > 0, got {bad}"),
                });
            }
            Ok(s.to_vec())
        }
    }
}

/// The effective relative tolerance for a `rows × cols` matrix.
pub(crate) fn rel_tol_for(rows: usize, cols: usize, rel_tol: Option<f64>) -> Result<f64, AnalysisError> {
    let floor = rows.max(cols) as f64 * f64::EPSILON;
    match rel_tol {
        None => Ok(floor),
        Some(t) if t.is_finite() && (0.0..1.0).contains(&t) => Ok(t.max(floor)),
        Some(t) => Err(AnalysisError::Invalid { what: "rank tolerance".into(), detail: format!("must be in [0, 1), got {t}") }),
    }
}

/// The rank report of a stacked matrix whose columns are the scaled states (`m` is `x_s`-based:
/// its right singular vectors are scaled state directions).
pub(crate) fn rank_report(
    what: &str,
    m: &DMatrix<f64>,
    scale: &[f64],
    rel_tol: Option<f64>,
    time_scale: f64,
) -> Result<RankReport, AnalysisError> {
    let n = m.ncols();
    let tol = rel_tol_for(m.nrows(), m.ncols(), rel_tol)?;
    let svd = svd_right(what, m)?;
    let s1 = svd.sv.first().copied().unwrap_or(0.0);
    let rel: Vec<f64> = svd.sv.iter().map(|s| if s1 > 0.0 { s / s1 } else { 0.0 }).collect();
    let rank = rel.iter().filter(|&&r| r > tol).count();
    let mut weak = Vec::new();
    let make = |k: usize, below: bool| {
        let col: Vec<f64> = svd.v.column(k).iter().copied().collect();
        let raw: Vec<f64> = col.iter().zip(scale).map(|(v, d)| v * d).collect();
        let big = raw.iter().fold(0.0f64, |b, x| if x.abs() > b.abs() { *x } else { b });
        // sign convention: the largest raw component positive, in both forms
        let sign = if big < 0.0 { -1.0 } else { 1.0 };
        let direction = if big != 0.0 { raw.iter().map(|x| x / big).collect() } else { raw.clone() };
        WeakDirection {
            relative_sigma: rel[k],
            below_tolerance: below,
            direction,
            scaled_direction: col.iter().map(|v| v * sign).collect(),
        }
    };
    if rank < n {
        for k in (rank..n).rev() {
            weak.push(make(k, true));
        }
    } else if n > 0 {
        weak.push(make(n - 1, false));
    }
    Ok(RankReport {
        n,
        rank,
        full_rank: rank == n,
        singular_values: svd.sv,
        relative_singular_values: rel,
        rel_tolerance: tol,
        time_scale,
        scale: scale.to_vec(),
        weak_directions: weak,
    })
}

/// `D⁻¹AD` for `D = diag(d)`.
pub(crate) fn scale_a(a: &DMatrix<f64>, d: &[f64]) -> DMatrix<f64> {
    DMatrix::from_fn(a.nrows(), a.ncols(), |i, j| a[(i, j)] * d[j] / d[i])
}

/// `HD`.
pub(crate) fn scale_h(h: &DMatrix<f64>, d: &[f64]) -> DMatrix<f64> {
    DMatrix::from_fn(h.nrows(), h.ncols(), |i, j| h[(i, j)] * d[j])
}

/// `D⁻¹B`.
pub(crate) fn scale_b(b: &DMatrix<f64>, d: &[f64]) -> DMatrix<f64> {
    DMatrix::from_fn(b.nrows(), b.ncols(), |i, j| b[(i, j)] / d[i])
}

/// ρ for the time normalisation: the given one (checked) or ‖A_s‖₂ (1 for A = 0).
pub(crate) fn time_scale_of(a_s: &DMatrix<f64>, given: Option<f64>) -> Result<f64, AnalysisError> {
    match given {
        Some(t) if t.is_finite() && t > 0.0 => Ok(t),
        Some(t) => Err(AnalysisError::Invalid { what: "time scale".into(), detail: format!("must be finite and > 0, got {t}") }),
        None => {
            let s = svd_right("system matrix (norm)", a_s)?;
            let n = s.sv.first().copied().unwrap_or(0.0);
            Ok(if n > 0.0 { n } else { 1.0 })
        }
    }
}

/// `[H; HA; …; HA^(k−1)]`.
pub(crate) fn stack_obs(a: &DMatrix<f64>, h: &DMatrix<f64>, blocks: usize) -> DMatrix<f64> {
    let (m, n) = h.shape();
    let mut s = DMatrix::zeros(m * blocks, n);
    let mut row = h.clone();
    for k in 0..blocks {
        s.view_mut((k * m, 0), (m, n)).copy_from(&row);
        row = &row * a;
    }
    s
}

// ---------------------------------------------------------------------------------------------
// Kalman rank tests

/// Observability matrix (4.1.2) in stacked-row form `S = [H; HA; …; HA^(n−1)]` (the transpose of
/// the seed's column form `[Hᵀ | AᵀHᵀ | …]`; the rank is the same). Raw units, no scaling.
pub fn observability_matrix(a: &DMatrix<f64>, h: &DMatrix<f64>) -> Result<DMatrix<f64>, AnalysisError> {
    let n = check_square("system matrix A", a)?;
    check_cols("measurement matrix H", h, n)?;
    let s = stack_obs(a, h, n);
    check_finite("observability matrix", &s)?;
    Ok(s)
}

/// Controllability matrix (4.1.4) `Y = [B, AB, …, A^(n−1)B]` (DIGEST T41). Raw units.
pub fn controllability_matrix(a: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<DMatrix<f64>, AnalysisError> {
    let n = check_square("system matrix A", a)?;
    check_rows("input matrix B", b, n)?;
    let y = stack_obs(&a.transpose(), &b.transpose(), n).transpose();
    check_finite("controllability matrix", &y)?;
    Ok(y)
}

/// Kalman observability rank test on the scaled, time-normalised system (module docs).
pub fn observability_rank(a: &DMatrix<f64>, h: &DMatrix<f64>, opts: &RankOptions) -> Result<RankReport, AnalysisError> {
    let n = check_square("system matrix A", a)?;
    check_cols("measurement matrix H", h, n)?;
    let d = scale_of(opts.scale.as_deref(), n)?;
    let a_s = scale_a(a, &d);
    let rho = time_scale_of(&a_s, opts.time_scale)?;
    let s = stack_obs(&(a_s / rho), &scale_h(h, &d), n);
    rank_report("observability matrix", &s, &d, opts.rel_tol, rho)
}

/// Kalman controllability rank test on the scaled, time-normalised system. The weak directions
/// are state directions (left singular vectors of Y) that the inputs reach worst.
pub fn controllability_rank(a: &DMatrix<f64>, b: &DMatrix<f64>, opts: &RankOptions) -> Result<RankReport, AnalysisError> {
    let n = check_square("system matrix A", a)?;
    check_rows("input matrix B", b, n)?;
    let d = scale_of(opts.scale.as_deref(), n)?;
    let a_s = scale_a(a, &d);
    let rho = time_scale_of(&a_s, opts.time_scale)?;
    // Yᵀ = [Bᵀ; BᵀĀᵀ; …] is tall with the scaled states as columns
    let yt = stack_obs(&(a_s / rho).transpose(), &scale_b(b, &d).transpose(), n);
    rank_report("controllability matrix", &yt, &d, opts.rel_tol, rho)
}

// ---------------------------------------------------------------------------------------------
// adjoint system

/// The adjoint system (4.1.3): `ẋ_c = −Aᵀx_c − Hᵀu_c`, `z_c = Bᵀx_c` (DIGEST T40).
#[derive(Clone, Debug, PartialEq)]
pub struct Adjoint {
    /// `−Aᵀ`.
    pub a: DMatrix<f64>,
    /// Input matrix `−Hᵀ`.
    pub b: DMatrix<f64>,
    /// Output matrix `Bᵀ`.
    pub h: DMatrix<f64>,
}

/// The adjoint of `(A, B, H)`. (A, H) is observable ⇔ (−Aᵀ, −Hᵀ) is controllable, and (A, B)
/// controllable ⇔ (−Aᵀ, Bᵀ) observable. In scaled terms the adjoint state scales with `D⁻¹`.
pub fn adjoint(a: &DMatrix<f64>, h: &DMatrix<f64>, b: &DMatrix<f64>) -> Result<Adjoint, AnalysisError> {
    let n = check_square("system matrix A", a)?;
    check_cols("measurement matrix H", h, n)?;
    check_rows("input matrix B", b, n)?;
    Ok(Adjoint { a: -a.transpose(), b: -h.transpose(), h: b.transpose() })
}

// ---------------------------------------------------------------------------------------------
// Cramer-determinant criterion

/// Cramer numerators (4.1.5)–(4.1.6): `Δᵢ(s) = [adj(sI − A)B]ᵢ`, i.e. the determinant of `sI − A`
/// with column i replaced by the input column, per state i and input j.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CramerReport {
    /// What was tested: `controllability of (A, B)` or `observability of (A, H) via the adjoint`.
    pub criterion: String,
    pub n: usize,
    pub inputs: usize,
    /// `det(sI − A)` of the tested system, coefficient of sᵏ at index k (raw units; leading 1).
    pub characteristic: Vec<f64>,
    /// `numerators[i][j][k]`: coefficient of sᵏ of Δᵢ for input j, raw units (for observability
    /// these are the adjoint's states, indexed like the original ones).
    pub numerators: Vec<Vec<Vec<f64>>>,
    /// Δᵢ ≡ 0 for every input (scaled coefficients below tolerance).
    pub identically_zero: Vec<bool>,
    /// Rank of the n × (n·m) scaled, time-normalised coefficient matrix.
    pub rank: usize,
    pub full_rank: bool,
    /// Its singular values relative to the largest, descending.
    pub relative_singular_values: Vec<f64>,
    pub rel_tolerance: f64,
    pub time_scale: f64,
}

/// Faddeev–LeVerrier: the characteristic polynomial (ascending, leading 1) and the coefficient
/// matrices of `adj(σI − A) = Σₖ Nₖ σᵏ` (k = 0..n−1).
fn faddeev_leverrier(a: &DMatrix<f64>) -> (Vec<f64>, Vec<DMatrix<f64>>) {
    let n = a.nrows();
    let mut p = vec![0.0; n + 1];
    p[n] = 1.0;
    let mut nk = vec![DMatrix::zeros(n, n); n];
    nk[n - 1] = DMatrix::identity(n, n);
    for k in (1..n).rev() {
        let an = a * &nk[k];
        p[k] = -an.trace() / (n - k) as f64;
        nk[k - 1] = an + DMatrix::identity(n, n) * p[k];
    }
    p[0] = -(a * &nk[0]).trace() / n as f64;
    (p, nk)
}

fn cramer_core(criterion: &str, a: &DMatrix<f64>, b: &DMatrix<f64>, d: &[f64], opts: &RankOptions) -> Result<CramerReport, AnalysisError> {
    let n = a.nrows();
    let m = b.ncols();
    let a_s = scale_a(a, d);
    let rho = time_scale_of(&a_s, opts.time_scale)?;
    let abar = a_s / rho;
    let bbar = scale_b(b, d);
    let (pbar, nk) = faddeev_leverrier(&abar);
    // coefficient matrix: row i, column (j, k)
    let mut coef = DMatrix::zeros(n, n * m);
    let mut numerators = vec![vec![vec![0.0; n]; m]; n];
    for (k, nmat) in nk.iter().enumerate() {
        let c = nmat * &bbar;
        for i in 0..n {
            for j in 0..m {
                coef[(i, j * n + k)] = c[(i, j)];
                // back to raw: Δ_raw,i = dᵢ·ρ^(n−1−k)·c̄ (module docs of `criteria`)
                numerators[i][j][k] = d[i] * rho.powi((n - 1 - k) as i32) * c[(i, j)];
            }
        }
    }
    let characteristic: Vec<f64> = (0..=n).map(|k| pbar[k] * rho.powi((n - k) as i32)).collect();
    if characteristic.iter().chain(numerators.iter().flatten().flatten()).any(|v| !v.is_finite()) {
        return Err(AnalysisError::NonFinite { what: "Cramer polynomials (overflow)".into() });
    }
    let tol = rel_tol_for(n, n * m, Some(opts.rel_tol.unwrap_or(CRAMER_REL_TOL)))?;
    let svd = svd_right("Cramer coefficient matrix", &coef.transpose())?;
    let s1 = svd.sv.first().copied().unwrap_or(0.0);
    let rel: Vec<f64> = svd.sv.iter().map(|s| if s1 > 0.0 { s / s1 } else { 0.0 }).collect();
    let rank = rel.iter().filter(|&&r| r > tol).count();
    let identically_zero = (0..n).map(|i| coef.row(i).iter().all(|c| c.abs() <= tol * s1)).collect();
    Ok(CramerReport {
        criterion: criterion.to_string(),
        n,
        inputs: m,
        characteristic,
        numerators,
        identically_zero,
        rank,
        full_rank: rank == n,
        relative_singular_values: rel,
        rel_tolerance: tol,
        time_scale: rho,
    })
}

/// Cramer criterion for controllability of (A, B): the Δᵢ must be linearly independent (rank n
/// of the coefficient matrix; DIGEST §8). Default tolerance [`CRAMER_REL_TOL`].
pub fn cramer_controllability(a: &DMatrix<f64>, b: &DMatrix<f64>, opts: &RankOptions) -> Result<CramerReport, AnalysisError> {
    let n = check_square("system matrix A", a)?;
    check_rows("input matrix B", b, n)?;
    let d = scale_of(opts.scale.as_deref(), n)?;
    cramer_core("controllability of (A, B)", a, b, &d, opts)
}

/// Cramer criterion for observability of (A, H), applied to the adjoint `(−Aᵀ, −Hᵀ)` as the seed
/// prescribes. The adjoint state scales with `D⁻¹`, so the given nominal magnitudes are inverted.
pub fn cramer_observability(a: &DMatrix<f64>, h: &DMatrix<f64>, opts: &RankOptions) -> Result<CramerReport, AnalysisError> {
    let n = check_square("system matrix A", a)?;
    check_cols("measurement matrix H", h, n)?;
    let d = scale_of(opts.scale.as_deref(), n)?;
    let dinv: Vec<f64> = d.iter().map(|v| 1.0 / v).collect();
    cramer_core("observability of (A, H) via the adjoint (−Aᵀ, −Hᵀ)", &-a.transpose(), &-h.transpose(), &dinv, opts)
}

// ---------------------------------------------------------------------------------------------
// canonical (modal) criterion and numerical degrees

/// One mode (eigenvalue) of the canonical criterion.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ModalMode {
    /// Eigenvalue (raw time units⁻¹).
    pub eigenvalue_re: f64,
    pub eigenvalue_im: f64,
    /// h = Σⱼ |row of the canonical input matrix| (sum of moduli, DIGEST T45/T46), raw units.
    pub h_raw: f64,
    /// γ = h / max h (4.5.2), raw units.
    pub gamma_raw: f64,
    /// State with the largest |component| of the raw-unit eigenvector.
    pub dominant_state_raw: usize,
    /// h and γ of the scaled system (the recommended reading, DIGEST V9).
    pub h_scaled: f64,
    pub gamma_scaled: f64,
    /// State with the largest |component| of the scaled eigenvector (the mode→state map).
    pub dominant_state: usize,
    /// |scaled eigenvector| per state (unit 2-norm), for judging how dominant `dominant_state` is.
    pub scaled_eigenvector_abs: Vec<f64>,
    /// The row is zero (γ_scaled ≤ tolerance): the mode is not excited by the inputs
    /// (uncontrollable) / does not reach the measurements (unobservable).
    pub not_excited: bool,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ModalReport {
    /// `controllability: B* = Ψ⁻¹B` or `observability: Hᵏ = −V⁻¹Hᵀ (V = eigenvectors of Aᵀ)`.
    pub criterion: String,
    /// Modes sorted by |λ| ascending (slow first), a conjugate pair with +Im first.
    pub modes: Vec<ModalMode>,
    /// All rows non-zero (the canonical criterion passes).
    pub all_excited: bool,
    /// 2-norm condition numbers of the unit-column eigenvector matrices.
    pub eigvec_condition_scaled: f64,
    pub eigvec_condition_raw: f64,
    pub scale: Vec<f64>,
    pub repeated_rel_tol: f64,
    pub zero_rel_tol: f64,
}

type CMat = DMatrix<Complex<f64>>;

fn to_c(m: &DMatrix<f64>) -> CMat {
    m.map(|v| Complex::new(v, 0.0))
}

/// Eigenvalues by the real Schur form (capped iterations).
pub(crate) fn eigenvalues(what: &str, a: &DMatrix<f64>) -> Result<Vec<Complex<f64>>, AnalysisError> {
    let n = a.nrows();
    if n == 1 {
        return Ok(vec![Complex::new(a[(0, 0)], 0.0)]);
    }
    // balancing first: the raw INS matrices mix g ≈ 10⁴ m/min² with 1/R ≈ 10⁻⁷, and the Schur
    // form's backward error ε·‖A‖ would otherwise dwarf the slow eigenvalues (β = 0.01)
    let schur = balance(a)
        .try_schur(f64::EPSILON, MAX_ITER)
        .ok_or_else(|| AnalysisError::NoConvergence { what: what.to_string(), detail: "Schur iteration cap reached".into() })?;
    let ev: Vec<Complex<f64>> = schur.complex_eigenvalues().iter().copied().collect();
    if ev.iter().any(|z| !z.re.is_finite() || !z.im.is_finite()) {
        return Err(AnalysisError::NonFinite { what: format!("{what} (eigenvalues)") });
    }
    Ok(ev)
}

/// Parlett–Reinsch balancing by powers of two (exact similarity `D⁻¹AD`): evens out row and
/// column norms so the eigenvalue iteration sees a matrix of the size of its eigenvalues.
fn balance(a: &DMatrix<f64>) -> DMatrix<f64> {
    let n = a.nrows();
    let mut b = a.clone();
    for _ in 0..64 {
        let mut converged = true;
        for i in 0..n {
            let c: f64 = (0..n).filter(|&k| k != i).map(|k| b[(k, i)].abs()).sum();
            let r: f64 = (0..n).filter(|&k| k != i).map(|k| b[(i, k)].abs()).sum();
            if c == 0.0 || r == 0.0 || !(c.is_finite() && r.is_finite()) {
                continue;
            }
            let f = 2f64.powi((0.5 * (r / c).log2()).round().clamp(-500.0, 500.0) as i32);
            if f != 1.0 && (c * f + r / f) < 0.95 * (c + r) {
                converged = false;
                for k in 0..n {
                    b[(k, i)] *= f;
                    b[(i, k)] /= f;
                }
            }
        }
        if converged {
            break;
        }
    }
    b
}

/// Unit null vector of `M − λI` (right singular vector of the smallest σ, complex SVD).
fn null_vector(what: &str, m: &CMat, lambda: Complex<f64>) -> Result<DVector<Complex<f64>>, AnalysisError> {
    let n = m.nrows();
    let shifted = m - CMat::identity(n, n) * lambda;
    let svd = nalgebra::SVD::try_new_unordered(shifted, false, true, f64::EPSILON, MAX_ITER)
        .ok_or_else(|| AnalysisError::NoConvergence { what: what.to_string(), detail: "eigenvector SVD iteration cap reached".into() })?;
    let vt = svd.v_t.ok_or_else(|| AnalysisError::NoConvergence { what: what.to_string(), detail: "SVD gave no V".into() })?;
    let s = &svd.singular_values;
    let mut k = 0;
    for i in 1..s.len() {
        if s[i] < s[k] {
            k = i;
        }
    }
    // rows of Vᴴ are conjugated right singular vectors
    let v = DVector::from_iterator(n, vt.row(k).iter().map(|z| z.conj()));
    let norm = v.norm();
    if !(norm.is_finite() && norm > 0.0) {
        return Err(AnalysisError::NonFinite { what: format!("{what} (eigenvector)") });
    }
    Ok(v / Complex::new(norm, 0.0))
}

/// Inverse and 2-norm condition number of a complex square matrix by SVD.
fn c_inverse(what: &str, m: &CMat) -> Result<(CMat, f64), AnalysisError> {
    let svd = nalgebra::SVD::try_new_unordered(m.clone(), true, true, f64::EPSILON, MAX_ITER)
        .ok_or_else(|| AnalysisError::NoConvergence { what: what.to_string(), detail: "SVD iteration cap reached".into() })?;
    let (u, vt) = match (svd.u, svd.v_t) {
        (Some(u), Some(vt)) => (u, vt),
        _ => return Err(AnalysisError::NoConvergence { what: what.to_string(), detail: "SVD gave no U/V".into() }),
    };
    let s = svd.singular_values;
    let smax = s.iter().cloned().fold(0.0, f64::max);
    let smin = s.iter().cloned().fold(f64::INFINITY, f64::min);
    let cond = if smin > 0.0 { smax / smin } else { f64::INFINITY };
    if !(cond.is_finite() && cond <= MAX_EIGVEC_COND) {
        return Err(AnalysisError::RepeatedEigenvalues {
            what: what.to_string(),
            detail: format!("eigenvector matrix condition number {cond:.3e} > {MAX_EIGVEC_COND:.0e}: numerically defective (Jordan block)"),
        });
    }
    let n = m.nrows();
    let mut inv = CMat::zeros(n, n);
    for k in 0..n {
        let vk = vt.row(k).adjoint(); // column v_k
        let uk = u.column(k).adjoint(); // row u_kᴴ
        inv += (vk * uk) / Complex::new(s[k], 0.0);
    }
    Ok((inv, cond))
}

fn sorted_distinct_eigenvalues(what: &str, a_s: &DMatrix<f64>, rel_gap: f64) -> Result<Vec<Complex<f64>>, AnalysisError> {
    let mut ev = eigenvalues(what, a_s)?;
    let rho = ev.iter().map(|z| z.norm()).fold(0.0, f64::max);
    let n = ev.len();
    for i in 0..n {
        for j in i + 1..n {
            let gap = (ev[i] - ev[j]).norm();
            if gap <= rel_gap * rho || (rho == 0.0 && n > 1) {
                return Err(AnalysisError::RepeatedEigenvalues {
                    what: what.to_string(),
                    detail: format!(
                        "λ = {:.6e}{:+.6e}i and {:.6e}{:+.6e}i differ by {:.2e} ≤ {:.0e}·max|λ| = {:.2e}",
                        ev[i].re,
                        ev[i].im,
                        ev[j].re,
                        ev[j].im,
                        gap,
                        rel_gap,
                        rel_gap * rho
                    ),
                });
            }
        }
    }
    ev.sort_by(|x, y| x.norm().total_cmp(&y.norm()).then(y.im.total_cmp(&x.im)));
    Ok(ev)
}

/// Shared core. `m_s` is the scaled matrix whose eigenvectors are used (A_s for controllability,
/// A_sᵀ for the observability adjoint), `input_s` the scaled input (B_s, or −H_sᵀ), `to_raw[i]`
/// the factor mapping a scaled eigenvector component to raw (dᵢ, or 1/dᵢ), `input_raw` the raw
/// input. `dominant_from_inverse_rows`: the right eigenvectors of A are the rows of V⁻¹ (adjoint
/// form) rather than the columns of Ψ.
#[allow(clippy::too_many_arguments)]
fn modal_core(
    criterion: &str,
    m_s: &DMatrix<f64>,
    input_s: &DMatrix<f64>,
    to_raw: &[f64],
    input_raw: &DMatrix<f64>,
    dominant_from_inverse_rows: bool,
    scale: &[f64],
    opts: &RankOptions,
) -> Result<ModalReport, AnalysisError> {
    let n = m_s.nrows();
    let what = "canonical criterion";
    let zero_tol = match opts.rel_tol {
        None => MODE_ZERO_REL_TOL,
        Some(t) if t.is_finite() && (0.0..1.0).contains(&t) => t,
        Some(t) => return Err(AnalysisError::Invalid { what: "zero-row tolerance".into(), detail: format!("must be in [0, 1), got {t}") }),
    };
    let ev = sorted_distinct_eigenvalues(what, m_s, REPEATED_EIG_REL_TOL)?;
    let mc = to_c(m_s);
    let mut v_s = CMat::zeros(n, n);
    let mut v_r = CMat::zeros(n, n);
    for (k, &lambda) in ev.iter().enumerate() {
        let v = null_vector(what, &mc, lambda)?;
        let raw = DVector::from_iterator(n, v.iter().zip(to_raw).map(|(z, f)| z * *f));
        let rn = raw.norm();
        v_s.set_column(k, &v);
        v_r.set_column(k, &(raw / Complex::new(rn, 0.0)));
    }
    let (vinv_s, cond_s) = c_inverse(what, &v_s)?;
    let (vinv_r, cond_r) = c_inverse(what, &v_r)?;
    let star_s = &vinv_s * to_c(input_s);
    let star_r = &vinv_r * to_c(input_raw);
    let rowsum = |m: &CMat, i: usize| m.row(i).iter().map(|z| z.norm()).sum::<f64>();
    let h_s: Vec<f64> = (0..n).map(|i| rowsum(&star_s, i)).collect();
    let h_r: Vec<f64> = (0..n).map(|i| rowsum(&star_r, i)).collect();
    if h_s.iter().chain(&h_r).any(|v| !v.is_finite()) {
        return Err(AnalysisError::NonFinite { what: "canonical input matrix".into() });
    }
    let max_s = h_s.iter().cloned().fold(0.0, f64::max);
    let max_r = h_r.iter().cloned().fold(0.0, f64::max);
    let right_vec = |vm: &CMat, vinv: &CMat, k: usize| -> Vec<f64> {
        if dominant_from_inverse_rows {
            let r = vinv.row(k);
            let nrm = r.iter().map(|z| z.norm_sqr()).sum::<f64>().sqrt();
            r.iter().map(|z| if nrm > 0.0 { z.norm() / nrm } else { 0.0 }).collect()
        } else {
            vm.column(k).iter().map(|z| z.norm()).collect()
        }
    };
    let argmax = |v: &[f64]| v.iter().enumerate().fold(0, |b, (i, x)| if *x > v[b] { i } else { b });
    let mut modes = Vec::with_capacity(n);
    for k in 0..n {
        let es = right_vec(&v_s, &vinv_s, k);
        let er = right_vec(&v_r, &vinv_r, k);
        let gamma_s = if max_s > 0.0 { h_s[k] / max_s } else { 0.0 };
        modes.push(ModalMode {
            eigenvalue_re: ev[k].re,
            eigenvalue_im: ev[k].im,
            h_raw: h_r[k],
            gamma_raw: if max_r > 0.0 { h_r[k] / max_r } else { 0.0 },
            dominant_state_raw: argmax(&er),
            h_scaled: h_s[k],
            gamma_scaled: gamma_s,
            dominant_state: argmax(&es),
            scaled_eigenvector_abs: es,
            not_excited: gamma_s <= zero_tol,
        });
    }
    Ok(ModalReport {
        criterion: criterion.to_string(),
        all_excited: modes.iter().all(|m| !m.not_excited),
        modes,
        eigvec_condition_scaled: cond_s,
        eigvec_condition_raw: cond_r,
        scale: scale.to_vec(),
        repeated_rel_tol: REPEATED_EIG_REL_TOL,
        zero_rel_tol: zero_tol,
    })
}

/// Canonical controllability criterion (4.1.7)–(4.1.9) with the numerical degree (4.5.2):
/// `B* = Ψ⁻¹B`, Ψ = unit-2-norm eigenvectors of A, h = row sums of |B*|, γ = h/max h, per mode.
/// Distinct eigenvalues only ([`AnalysisError::RepeatedEigenvalues`] otherwise).
/// `opts.rel_tol` here is the zero-row tolerance (default [`MODE_ZERO_REL_TOL`]).
pub fn modal_controllability(a: &DMatrix<f64>, b: &DMatrix<f64>, opts: &RankOptions) -> Result<ModalReport, AnalysisError> {
    let n = check_square("system matrix A", a)?;
    check_rows("input matrix B", b, n)?;
    let d = scale_of(opts.scale.as_deref(), n)?;
    // A = D A_s D⁻¹: a scaled eigenvector ψ_s maps to the raw ψ = Dψ_s
    modal_core("controllability: B* = Ψ⁻¹B", &scale_a(a, &d), &scale_b(b, &d), &d, b, false, &d, opts)
}

/// Degree of observability (4.2.3)/(4.5.1) on the canonical adjoint: `Hᵏ = −V⁻¹Hᵀ`, V = the
/// unit-2-norm eigenvectors of **Aᵀ**, h = row sums of |Hᵏ|, γ = h/max h, per mode; the
/// mode→state map uses the right eigenvector of A (row of V⁻¹). Distinct eigenvalues only.
pub fn modal_observability(a: &DMatrix<f64>, h: &DMatrix<f64>, opts: &RankOptions) -> Result<ModalReport, AnalysisError> {
    let n = check_square("system matrix A", a)?;
    check_cols("measurement matrix H", h, n)?;
    let d = scale_of(opts.scale.as_deref(), n)?;
    let dinv: Vec<f64> = d.iter().map(|v| 1.0 / v).collect();
    // A_sᵀ = D Aᵀ D⁻¹: a scaled eigenvector v_s of A_sᵀ maps to the raw v = D⁻¹v_s
    let a_st = scale_a(a, &d).transpose();
    let hk_in_s = -scale_h(h, &d).transpose();
    let hk_in_r = -h.transpose();
    modal_core("observability: Hᵏ = −V⁻¹Hᵀ (V = eigenvectors of Aᵀ)", &a_st, &hk_in_s, &dinv, &hk_in_r, true, &d, opts)
}
