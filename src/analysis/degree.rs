//! Degrees of observability (monograph §4.3, §4.6; DIGEST §9, §11.3, V10) and the
//! trajectory-dependent tests the seed does not have:
//!
//! - [`numerical_degree`]: the numerical observability degree (4.3.1)–(4.3.9) of a discrete model
//!   `x_k = Φ x_{k−1}`, `z = Hx + v` with any H (stacked until full column rank, least squares when
//!   the stack is not square), both the (4.3.8) prior-variance form and the (4.3.9) second-moment
//!   form; [`i11_closed_form`] is (4.3.12)–(4.3.15) for the I-11 example.
//! - [`stripped_observability`]: piecewise-constant systems (Goshen-Meskin & Bar-Itzhack, 1992):
//!   the stripped observability matrix (SOM) over segments, with the total one (TOM) as a check.
//! - [`covariance_degree`]: Ham & Brown (1983): eigen-analysis of the normalised error covariance.
//! - [`det_s_squared`]: the model-selection criterion I = (det S)² (4.6.1).

use super::criteria::{
    check_cols, check_finite, check_square, rank_report, rel_tol_for, scale_a, scale_h, scale_of, stack_obs, time_scale_of, RankOptions,
    RankReport,
};
use super::AnalysisError;
use crate::linalg::{pinv, svd_right};
use nalgebra::DMatrix;
use serde::Serialize;

fn invalid(what: &str, detail: String) -> AnalysisError {
    AnalysisError::Invalid { what: what.to_string(), detail }
}

fn rows_of(m: &DMatrix<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows()).map(|i| m.row(i).iter().copied().collect()).collect()
}

fn check_positive(what: &str, v: &[f64], n: usize) -> Result<(), AnalysisError> {
    if v.len() != n {
        return Err(AnalysisError::Dimension { what: what.to_string(), expected: format!("{n} values"), got: v.len().to_string() });
    }
    if let Some(x) = v.iter().find(|x| !(x.is_finite() && **x > 0.0)) {
        return Err(invalid(what, format!("must be finite and > 0, got {x}")));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------
// numerical observability degree (4.3.1)–(4.3.9)

/// Inputs of [`numerical_degree`]. Variances are in raw units squared.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct DegreeInputs {
    /// Measurement-noise variance r of each row of H (> 0).
    pub meas_var: Vec<f64>,
    /// P₀: prior (initial error) variance of each state, for (4.3.8).
    pub prior_var: Option<Vec<f64>>,
    /// E[xᵢ²]: second moment (nominal magnitude²) of each state, for (4.3.9).
    pub second_moment: Option<Vec<f64>>,
    /// The measurement row whose signal is "the directly measured component" (DIGEST T49).
    pub reference_row: usize,
    /// Nominal magnitudes for the rank decision; default √E[x²], else √P₀, else 1.
    pub scale: Option<Vec<f64>>,
    /// Relative rank tolerance (see `criteria`).
    pub rel_tol: Option<f64>,
    /// Most samples to stack; default n for a constant Φ, else max(n, len + 1) capped at 16n.
    pub max_blocks: Option<usize>,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DegreeReport {
    pub n: usize,
    /// Number of samples stacked (the smallest giving full column rank).
    pub blocks: usize,
    pub stacked_rows: usize,
    /// S is square, so S⁺ = S⁻¹ exactly as in the seed.
    pub square: bool,
    /// S = [H; HΦ₁; HΦ₂Φ₁; …] (raw units), rows.
    pub s: Vec<Vec<f64>>,
    /// S⁺ rows: row i is aᵢ of (4.3.5), the reduced measurement yⁱ = aᵢ·z*.
    pub s_pinv: Vec<Vec<f64>>,
    /// rᵢ* = Σⱼ aᵢⱼ² rⱼ (4.3.7), raw units².
    pub reduced_noise: Vec<f64>,
    /// rᵢ*/r_ref.
    pub reduced_noise_ratio: Vec<f64>,
    pub reference_row: usize,
    /// (4.3.8): λᵢ = P₀ᵢ r_ref / (P₀_ref rᵢ*), P₀_ref = variance of the reference measurement's
    /// signal h_ref·x under diag(P₀).
    pub lambda_prior: Option<Vec<f64>>,
    /// (4.3.9): λᵢ = E[xᵢ²] r_ref / (E[z_ref²] rᵢ*), E[z_ref²] likewise from E[x²].
    pub lambda_moment: Option<Vec<f64>>,
    /// Rank test of the final stack (scaled, no time normalisation: Φ is dimensionless).
    pub rank: RankReport,
}

/// The numerical degree of observability for `x_{k+1} = Φ_k x_k`, `z_k = H x_k + v_k`:
/// `phis[k]` is the transition from sample k+1 to k+2 (the last one is repeated if the stack
/// needs more; one matrix = the constant model of the seed).
///
/// Algorithm (DIGEST §9, generalised): stack `S = [H; HΦ₁; HΦ₂Φ₁; …]` one sample at a time until
/// it has full column rank (scaled rank test); `y = S⁺z*` (S⁺ = S⁻¹ when square, as in the seed;
/// otherwise the noise-weighted least-squares left inverse `(SᵀR⁻¹S)⁻¹SᵀR⁻¹`, the BLUE);
/// `rᵢ* = Σⱼ aᵢⱼ² rⱼ` with aᵢ the i-th row of S⁺ and rⱼ the noise variance of stacked row j
/// (process noise and correlations ignored, as in (4.3.7)); then (4.3.8) and/or (4.3.9) with the
/// MEASURED component as reference (DIGEST T49), so the directly measured state has λ = 1.
/// Never full rank within the bound → [`AnalysisError::Invalid`] naming the unobservable direction.
pub fn numerical_degree(phis: &[DMatrix<f64>], h: &DMatrix<f64>, inp: &DegreeInputs) -> Result<DegreeReport, AnalysisError> {
    let first = phis.first().ok_or_else(|| invalid("numerical degree", "no transition matrix given".into()))?;
    let n = check_square("transition matrix Φ", first)?;
    for p in phis {
        if p.shape() != (n, n) {
            return Err(AnalysisError::Dimension {
                what: "transition matrix Φ".into(),
                expected: format!("{n}×{n}"),
                got: format!("{}×{}", p.nrows(), p.ncols()),
            });
        }
        check_finite("transition matrix Φ", p)?;
    }
    check_cols("measurement matrix H", h, n)?;
    let m = h.nrows();
    check_positive("measurement noise variances", &inp.meas_var, m)?;
    if inp.reference_row >= m {
        return Err(invalid("reference row", format!("{} is not a row of H (m = {m})", inp.reference_row)));
    }
    if let Some(p) = &inp.prior_var {
        check_positive("prior variances P₀", p, n)?;
    }
    if let Some(e) = &inp.second_moment {
        check_positive("second moments E[x²]", e, n)?;
    }
    let default_scale: Option<Vec<f64>> = inp
        .scale
        .clone()
        .or_else(|| inp.second_moment.as_ref().map(|e| e.iter().map(|v| v.sqrt()).collect()))
        .or_else(|| inp.prior_var.as_ref().map(|p| p.iter().map(|v| v.sqrt()).collect()));
    let d = scale_of(default_scale.as_deref(), n)?;
    let max_blocks = match inp.max_blocks {
        Some(b) if b >= 1 => b,
        Some(b) => return Err(invalid("max_blocks", format!("must be ≥ 1, got {b}"))),
        None if phis.len() == 1 => n,
        None => n.max(phis.len() + 1).min(16 * n),
    };
    // grow the stack one sample at a time
    let mut rows: Vec<DMatrix<f64>> = vec![h.clone()];
    let mut trans = DMatrix::<f64>::identity(n, n);
    let mut last: Option<RankReport> = None;
    for blocks in 1..=max_blocks {
        if blocks > 1 {
            let phi = &phis[(blocks - 2).min(phis.len() - 1)];
            trans = phi * trans;
            rows.push(h * &trans);
        }
        let s = vstack(&rows, n);
        check_finite("stacked observability matrix S (overflow)", &s)?;
        let rep = rank_report("stacked observability matrix S", &scale_h(&s, &d), &d, inp.rel_tol, 1.0)?;
        if rep.full_rank {
            return finish(s, rep, blocks, m, &d, inp);
        }
        last = Some(rep);
    }
    let rep = last.ok_or_else(|| invalid("numerical degree", "nothing stacked".into()))?;
    let weak = rep.weak_directions.first().map(|w| format!("{:?}", w.direction.iter().map(|v| format!("{v:.3e}")).collect::<Vec<_>>()));
    Err(invalid(
        "numerical degree",
        format!(
            "(Φ, H) is not observable: rank {}/{} after {max_blocks} samples; unobservable direction (raw, max 1) {}",
            rep.rank,
            n,
            weak.unwrap_or_default()
        ),
    ))
}

fn vstack(rows: &[DMatrix<f64>], n: usize) -> DMatrix<f64> {
    let total: usize = rows.iter().map(|r| r.nrows()).sum();
    let mut s = DMatrix::zeros(total, n);
    let mut at = 0;
    for r in rows {
        s.view_mut((at, 0), (r.nrows(), n)).copy_from(r);
        at += r.nrows();
    }
    s
}

fn finish(
    s: DMatrix<f64>,
    rank: RankReport,
    blocks: usize,
    m: usize,
    d: &[f64],
    inp: &DegreeInputs,
) -> Result<DegreeReport, AnalysisError> {
    let n = s.ncols();
    // Weighted least squares (the minimum-variance left inverse): S⁺ = D (W S D)⁺ W with
    // W = diag(1/√rⱼ). For a square S it is S⁻¹ exactly (the seed); for a stack with rows of
    // different units and noise (δV next to a measured tilt) the unweighted pseudo-inverse would
    // let the numerically large rows dominate and misstate r*.
    let r_rows: Vec<f64> = (0..s.nrows()).map(|j| inp.meas_var[j % m]).collect();
    let w: Vec<f64> = r_rows.iter().map(|r| 1.0 / r.sqrt()).collect();
    let swd = DMatrix::from_fn(s.nrows(), n, |i, j| w[i] * s[(i, j)] * d[j]);
    let p = pinv("stacked observability matrix S", &swd, rel_tol_for(s.nrows(), n, inp.rel_tol)?)?;
    let sp = DMatrix::from_fn(n, s.nrows(), |i, j| d[i] * p[(i, j)] * w[j]);
    let reduced: Vec<f64> = (0..n).map(|i| (0..s.nrows()).map(|j| sp[(i, j)].powi(2) * r_rows[j]).sum()).collect();
    if reduced.iter().any(|v| !v.is_finite() || *v <= 0.0) {
        return Err(AnalysisError::Singular { what: "reduced measurement noise".into(), detail: format!("r* = {reduced:?}") });
    }
    let iref = inp.reference_row;
    let r_ref = inp.meas_var[iref];
    let href: Vec<f64> = (0..n).map(|j| s[(iref, j)]).collect();
    let lam = |var: &Option<Vec<f64>>, what: &str| -> Result<Option<Vec<f64>>, AnalysisError> {
        let Some(v) = var else { return Ok(None) };
        let v_ref: f64 = href.iter().zip(v).map(|(h, x)| h * h * x).sum();
        if !(v_ref.is_finite() && v_ref > 0.0) {
            return Err(invalid(what, format!("the reference measurement (row {iref}) has zero signal variance")));
        }
        Ok(Some((0..n).map(|i| v[i] * r_ref / (v_ref * reduced[i])).collect()))
    };
    let lambda_prior = lam(&inp.prior_var, "(4.3.8) prior variances")?;
    let lambda_moment = lam(&inp.second_moment, "(4.3.9) second moments")?;
    Ok(DegreeReport {
        n,
        blocks,
        stacked_rows: s.nrows(),
        square: s.nrows() == n,
        s: rows_of(&s),
        s_pinv: rows_of(&sp),
        reduced_noise_ratio: reduced.iter().map(|r| r / r_ref).collect(),
        reduced_noise: reduced,
        reference_row: iref,
        lambda_prior,
        lambda_moment,
        rank,
    })
}

/// Φ of the I-11 example (4.3.10) as corrected by DIGEST T50: model (1.3.5) with β = 0 and the
/// seed's first-order step, `Φ = [[1, −gT, 0], [T/R, 1, T], [0, 0, 1]]`.
pub fn seed_4_3_10_phi(g: f64, t: f64, r_earth: f64) -> DMatrix<f64> {
    DMatrix::from_row_slice(3, 3, &[1.0, -g * t, 0.0, t / r_earth, 1.0, t, 0.0, 0.0, 1.0])
}

/// Closed forms (4.3.14)–(4.3.15) (with T52's g²): returns (λ₂, λ₃) from the second moments of
/// δV, φ, ε (any consistent units: λ is dimensionless).
/// λ₂ = E[φ²]g²T² / (2E[δV²]);  λ₃ = E[ε²] / (E[δV²][5/(g²T⁴) + (1/(gT²) + 1/R)²]).
pub fn i11_closed_form(g: f64, t: f64, r_earth: f64, e_dv2: f64, e_phi2: f64, e_eps2: f64) -> (f64, f64) {
    let l2 = e_phi2 * g * g * t * t / (2.0 * e_dv2);
    let a = 1.0 / (g * t * t) + 1.0 / r_earth;
    let l3 = e_eps2 / (e_dv2 * (5.0 / (g * g * t.powi(4)) + a * a));
    (l2, l3)
}

// ---------------------------------------------------------------------------------------------
// piecewise-constant systems: stripped observability matrix

/// One piece of a piecewise-constant system: `ẋ = A x`, `z = H x` for `duration_s`.
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    pub a: DMatrix<f64>,
    pub h: DMatrix<f64>,
    pub duration_s: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SomReport {
    pub segments: usize,
    /// Kalman rank of each segment alone.
    pub segment_ranks: Vec<usize>,
    /// SOM = [Q₁; Q₂; …; Q_r], Qⱼ = [Hⱼ; HⱼĀⱼ; …; HⱼĀⱼⁿ⁻¹] (scaled, common time normalisation).
    pub stripped: RankReport,
    /// TOM = [Q₁; Q₂Φ₁; Q₃Φ₂Φ₁; …], Φⱼ = e^(Aⱼ·durationⱼ): the exact test.
    pub total: RankReport,
    /// Goshen-Meskin & Bar-Itzhack's condition null(Qⱼ) ⊂ null(Aⱼ) for every segment (checked as
    /// ‖Āⱼv‖ ≤ 1e-8 for the null vectors v of Qⱼ); when it holds rank SOM = rank TOM is a theorem,
    /// otherwise SOM is only the customary approximation and TOM decides.
    pub null_condition_holds: bool,
}

/// `e^X` by scaling and squaring with a degree-16 Taylor core on ‖X/2ˢ‖₁ ≤ 1/4 (the inputs here
/// are scaled and time-normalised, so no balancing is needed).
pub(crate) fn expm_dyn(x: &DMatrix<f64>) -> Result<DMatrix<f64>, AnalysisError> {
    let n = x.nrows();
    let norm1 = (0..n).map(|j| x.column(j).iter().map(|v| v.abs()).sum::<f64>()).fold(0.0, f64::max);
    if !norm1.is_finite() {
        return Err(AnalysisError::NonFinite { what: "matrix exponential argument".into() });
    }
    let s = if norm1 > 0.25 { (norm1 / 0.25).log2().ceil() as i32 } else { 0 };
    if s > 1000 {
        return Err(invalid("matrix exponential", format!("‖A·t‖₁ = {norm1:.3e} is too large (segment too long)")));
    }
    let xs = x / 2f64.powi(s);
    let i = DMatrix::<f64>::identity(n, n);
    let mut acc = &i + &xs / 16.0;
    for k in (1..16).rev() {
        acc = &i + (&xs * acc) / k as f64;
    }
    for _ in 0..s {
        acc = &acc * &acc;
    }
    check_finite("matrix exponential (overflow)", &acc)?;
    Ok(acc)
}

/// Observability of a piecewise-constant system over `segments` (same state dimension, any
/// measurement per segment). The rank decisions use `opts` like the Kalman test; the common
/// time scale is the largest ‖A_s,ⱼ‖₂ unless given.
pub fn stripped_observability(segments: &[Segment], opts: &RankOptions) -> Result<SomReport, AnalysisError> {
    let first = segments.first().ok_or_else(|| invalid("stripped observability", "no segments".into()))?;
    let n = check_square("segment system matrix A", &first.a)?;
    for (j, sg) in segments.iter().enumerate() {
        let what = format!("segment {j}");
        if sg.a.shape() != (n, n) {
            return Err(AnalysisError::Dimension {
                what,
                expected: format!("A {n}×{n}"),
                got: format!("{}×{}", sg.a.nrows(), sg.a.ncols()),
            });
        }
        check_finite(&what, &sg.a)?;
        check_cols(&format!("{what} measurement matrix H"), &sg.h, n)?;
        if !(sg.duration_s.is_finite() && sg.duration_s > 0.0) {
            return Err(invalid(&what, format!("duration must be finite and > 0, got {}", sg.duration_s)));
        }
    }
    let d = scale_of(opts.scale.as_deref(), n)?;
    let a_s: Vec<DMatrix<f64>> = segments.iter().map(|sg| scale_a(&sg.a, &d)).collect();
    let rho = match opts.time_scale {
        Some(t) => time_scale_of(&a_s[0], Some(t))?,
        None => {
            let mut r = 0.0f64;
            for a in &a_s {
                r = r.max(time_scale_of(a, None)?);
            }
            r
        }
    };
    let mut q_blocks = Vec::new();
    let mut t_blocks = Vec::new();
    let mut seg_ranks = Vec::new();
    let mut null_ok = true;
    let mut phi_acc = DMatrix::<f64>::identity(n, n);
    for (sg, a) in segments.iter().zip(&a_s) {
        let abar = a / rho;
        let q = stack_obs(&abar, &scale_h(&sg.h, &d), n);
        let rep = rank_report("segment observability matrix", &q, &vec![1.0; n], opts.rel_tol, rho)?;
        seg_ranks.push(rep.rank);
        for w in rep.weak_directions.iter().filter(|w| w.below_tolerance) {
            let v = nalgebra::DVector::from_column_slice(&w.scaled_direction);
            if (&abar * v).norm() > 1e-8 {
                null_ok = false;
            }
        }
        t_blocks.push(&q * &phi_acc);
        q_blocks.push(q);
        phi_acc = expm_dyn(&(a * sg.duration_s))? * phi_acc;
    }
    let som = vstack(&q_blocks, n);
    let tom = vstack(&t_blocks, n);
    Ok(SomReport {
        segments: segments.len(),
        segment_ranks: seg_ranks,
        stripped: rank_report("stripped observability matrix", &som, &d, opts.rel_tol, rho)?,
        total: rank_report("total observability matrix", &tom, &d, opts.rel_tol, rho)?,
        null_condition_holds: null_ok,
    })
}

// ---------------------------------------------------------------------------------------------
// covariance-based degree (Ham & Brown)

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CovarianceDegree {
    /// Eigenvalues of P' = D^(−1/2) P D^(−1/2), D = diag(P₀), ascending. P' = I means nothing was
    /// learned; an eigenvalue ≪ 1 is a well-observed direction, ≈ 1 an unobserved one.
    pub eigenvalues: Vec<f64>,
    /// The matching unit eigenvectors of P' (normalised coordinates xᵢ/√P₀ᵢ).
    pub eigenvectors: Vec<Vec<f64>>,
    /// State with the largest |component| of each eigenvector.
    pub dominant_state: Vec<usize>,
    /// Per state: 1 − √(Pᵢᵢ/P₀ᵢᵢ), the fraction of the prior σ removed (1 = perfectly observed,
    /// 0 = nothing learned, negative = the error grew beyond the prior).
    pub per_state: Vec<f64>,
}

/// Ham & Brown's covariance-based degree of observability from an error covariance `p` (e.g. a
/// running filter's) and the prior variances `p0_diag`.
pub fn covariance_degree(p: &DMatrix<f64>, p0_diag: &[f64]) -> Result<CovarianceDegree, AnalysisError> {
    let n = check_square("covariance P", p)?;
    check_positive("prior variances P₀", p0_diag, n)?;
    let scale = p.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    for i in 0..n {
        if p[(i, i)] < 0.0 {
            return Err(invalid("covariance P", format!("negative variance P[{i},{i}] = {}", p[(i, i)])));
        }
        for j in 0..i {
            if (p[(i, j)] - p[(j, i)]).abs() > 1e-9 * scale {
                return Err(invalid("covariance P", format!("not symmetric at ({i},{j})")));
            }
        }
    }
    let s: Vec<f64> = p0_diag.iter().map(|v| 1.0 / v.sqrt()).collect();
    let pn = DMatrix::from_fn(n, n, |i, j| 0.5 * (p[(i, j)] + p[(j, i)]) * s[i] * s[j]);
    let eig = pn.clone().try_symmetric_eigen(f64::EPSILON, 20_000).ok_or_else(|| AnalysisError::NoConvergence {
        what: "normalised covariance".into(),
        detail: "symmetric eigen iteration cap".into(),
    })?;
    let mut idx: Vec<usize> = (0..n).collect();
    idx.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let eigenvectors: Vec<Vec<f64>> = idx.iter().map(|&k| eig.eigenvectors.column(k).iter().copied().collect()).collect();
    let dominant_state = eigenvectors
        .iter()
        .map(|v: &Vec<f64>| v.iter().enumerate().fold(0, |b, (i, x)| if x.abs() > v[b].abs() { i } else { b }))
        .collect();
    Ok(CovarianceDegree {
        eigenvalues: idx.iter().map(|&k| eig.eigenvalues[k]).collect(),
        eigenvectors,
        dominant_state,
        per_state: (0..n).map(|i| 1.0 - (p[(i, i)] / p0_diag[i]).sqrt()).collect(),
    })
}

/// Covariance of a Kalman filter after measuring at x₁ and then at every step of
/// `steps = [(Φₖ, Qₖ)]` (predict P⁻ = ΦPΦᵀ + Q, Joseph-form update with z = Hx + v, R = diag(r)),
/// from P₀ = diag(p0_diag). Used to feed [`covariance_degree`] for a planned trajectory.
pub fn filter_covariance(
    steps: &[(DMatrix<f64>, DMatrix<f64>)],
    h: &DMatrix<f64>,
    meas_var: &[f64],
    p0_diag: &[f64],
) -> Result<DMatrix<f64>, AnalysisError> {
    let n = p0_diag.len();
    check_positive("prior variances P₀", p0_diag, n)?;
    check_cols("measurement matrix H", h, n)?;
    check_positive("measurement noise variances", meas_var, h.nrows())?;
    let r = DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(meas_var));
    let i = DMatrix::<f64>::identity(n, n);
    let update = |p: &DMatrix<f64>| -> Result<DMatrix<f64>, AnalysisError> {
        let s = h * p * h.transpose() + &r;
        let chol = s
            .cholesky()
            .ok_or_else(|| AnalysisError::Singular { what: "innovation covariance".into(), detail: "not positive definite".into() })?;
        let k = (chol.solve(&(h * p))).transpose();
        let ikh = &i - &k * h;
        let out = &ikh * p * ikh.transpose() + &k * &r * k.transpose();
        check_finite("filter covariance", &out)?;
        Ok(out)
    };
    let mut p = update(&DMatrix::from_diagonal(&nalgebra::DVector::from_column_slice(p0_diag)))?;
    for (k, (phi, q)) in steps.iter().enumerate() {
        if phi.shape() != (n, n) || q.shape() != (n, n) {
            return Err(AnalysisError::Dimension {
                what: format!("step {k}"),
                expected: format!("Φ, Q {n}×{n}"),
                got: format!("{:?}, {:?}", phi.shape(), q.shape()),
            });
        }
        check_finite("transition matrix Φ", phi)?;
        check_finite("process noise Q", q)?;
        p = update(&(phi * &p * phi.transpose() + q))?;
    }
    Ok(p)
}

// ---------------------------------------------------------------------------------------------
// det S² (4.6.1)

#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DetS2 {
    pub blocks: usize,
    pub stacked_rows: usize,
    /// det S when S is square (sign kept), else None.
    pub det_s: Option<f64>,
    /// I = det(SᵀS) (= (det S)² for a square S). Unit-dependent: compare only candidate models
    /// with identical state units and scaling, and the same sample period (DIGEST §11.3).
    pub det_s2: f64,
}

/// The model-selection criterion (4.6.1) over `blocks` samples (default ⌈n/m⌉, the square case
/// for a scalar measurement): larger is "more observable" in the seed's sense, because
/// (S⁻¹)ᵢⱼ = cofactorⱼᵢ/det S. For the 3-state model with H = [1 0 0], det S = g²T³.
pub fn det_s_squared(phi: &DMatrix<f64>, h: &DMatrix<f64>, blocks: Option<usize>) -> Result<DetS2, AnalysisError> {
    let n = check_square("transition matrix Φ", phi)?;
    check_cols("measurement matrix H", h, n)?;
    let m = h.nrows();
    let blocks = match blocks {
        Some(b) if b >= 1 => b,
        Some(b) => return Err(invalid("blocks", format!("must be ≥ 1, got {b}"))),
        None => n.div_ceil(m),
    };
    let s = stack_obs(phi, h, blocks);
    check_finite("stacked observability matrix S (overflow)", &s)?;
    let det_s = if s.nrows() == n { Some(s.clone().determinant()) } else { None };
    let det_s2 = match det_s {
        Some(v) => v * v,
        None if s.nrows() < n => 0.0,
        None => svd_right("stacked observability matrix S", &s)?.sv.iter().map(|v| v * v).product(),
    };
    if !det_s2.is_finite() {
        return Err(AnalysisError::NonFinite { what: "det S² (overflow)".into() });
    }
    Ok(DetS2 { blocks, stacked_rows: s.nrows(), det_s, det_s2 })
}
