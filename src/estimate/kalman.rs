//! The one Kalman update every estimator uses, and the numeric guards around it.
//!
//! Joseph form `P = (I − KH)P⁻(I − KH)ᵀ + K R Kᵀ`, evaluated as rank-M corrections
//! (`A = P⁻ − K(HP⁻)`, `P = A − (AHᵀ)Kᵀ + (KR)Kᵀ`: the same product, without forming the N×N
//! `I − KH`), then symmetrised. It is valid for any gain, which is what lets the adaptive gain
//! rules be expressed as an effective `R` (DIGEST §6.2).

use super::EstimateError;
use nalgebra::{SMatrix, SVector};

/// Result of one update.
#[derive(Clone, Debug, PartialEq)]
pub struct Posterior<const N: usize, const M: usize> {
    pub x: SVector<f64, N>,
    pub p: SMatrix<f64, N, N>,
    /// Gain K.
    pub k: SMatrix<f64, N, M>,
    /// Innovation covariance `S = HP⁻Hᵀ + R`.
    pub s: SMatrix<f64, M, M>,
    /// Normalised innovation squared `νᵀS⁻¹ν`.
    pub nis: f64,
    /// `ln det S` (from the Cholesky factor), for likelihoods.
    pub log_det_s: f64,
    /// P⁺ missed positive semi-definiteness by rounding and was projected back ([`ensure_psd`]).
    pub repaired: bool,
}

/// `HP⁻`, `S`, `S⁻¹`, NIS and `ln det S` of one innovation.
pub struct InnovationStats<const N: usize, const M: usize> {
    pub hp: SMatrix<f64, M, N>,
    pub s: SMatrix<f64, M, M>,
    pub s_inv: SMatrix<f64, M, M>,
    pub nis: f64,
    pub log_det_s: f64,
}

/// Innovation covariance, its inverse and the NIS; `S` must be positive definite.
pub fn innovation_stats<const N: usize, const M: usize>(
    p_prior: &SMatrix<f64, N, N>,
    h: &SMatrix<f64, M, N>,
    r: &SMatrix<f64, M, M>,
    innovation: &SVector<f64, M>,
) -> Result<InnovationStats<N, M>, EstimateError> {
    innovation_stats_hp(h * p_prior, h, r, innovation)
}

/// [`innovation_stats`] from a precomputed `HP⁻`.
pub fn innovation_stats_hp<const N: usize, const M: usize>(
    hp: SMatrix<f64, M, N>,
    h: &SMatrix<f64, M, N>,
    r: &SMatrix<f64, M, M>,
    innovation: &SVector<f64, M>,
) -> Result<InnovationStats<N, M>, EstimateError> {
    let mut s = hp * h.transpose() + r;
    symmetrise(&mut s);
    let chol = s.cholesky().ok_or(EstimateError::InnovationCovarianceNotPd)?;
    let log_det_s = 2.0 * chol.l_dirty().diagonal().iter().map(|d| d.ln()).sum::<f64>();
    let s_inv = chol.inverse();
    let nis = (innovation.transpose() * s_inv * innovation)[(0, 0)];
    if !nis.is_finite() || !log_det_s.is_finite() {
        return Err(EstimateError::InnovationCovarianceNotPd);
    }
    Ok(InnovationStats { hp, s, s_inv, nis, log_det_s })
}

/// `x⁺ = x⁻ + Kν`, Joseph-form `P⁺`, with `K = P⁻HᵀS⁻¹` from [`innovation_stats`].
pub fn joseph_update<const N: usize, const M: usize>(
    x_prior: &SVector<f64, N>,
    p_prior: &SMatrix<f64, N, N>,
    innovation: &SVector<f64, M>,
    h: &SMatrix<f64, M, N>,
    r: &SMatrix<f64, M, M>,
) -> Result<Posterior<N, M>, EstimateError> {
    joseph_update_hp(x_prior, p_prior, h * p_prior, innovation, h, r)
}

/// [`joseph_update`] from a precomputed `HP⁻` (the estimator needs `HP⁻Hᵀ` before the gain).
pub fn joseph_update_hp<const N: usize, const M: usize>(
    x_prior: &SVector<f64, N>,
    p_prior: &SMatrix<f64, N, N>,
    hp: SMatrix<f64, M, N>,
    innovation: &SVector<f64, M>,
    h: &SMatrix<f64, M, N>,
    r: &SMatrix<f64, M, M>,
) -> Result<Posterior<N, M>, EstimateError> {
    joseph_update_masked_hp(x_prior, p_prior, hp, innovation, h, r, None)
}

/// The one update, with an optional set of **frozen** states whose gain rows are zeroed (monograph
/// 4.5: leave weakly observable components out of the update). The frozen states keep their
/// estimate; their variance and correlations still follow the Joseph form, which is exact for any
/// gain, so P stays the true covariance of the (suboptimal) estimate — the Schmidt "consider" update.
pub fn joseph_update_masked_hp<const N: usize, const M: usize>(
    x_prior: &SVector<f64, N>,
    p_prior: &SMatrix<f64, N, N>,
    hp: SMatrix<f64, M, N>,
    innovation: &SVector<f64, M>,
    h: &SMatrix<f64, M, N>,
    r: &SMatrix<f64, M, M>,
    frozen: Option<&[bool; N]>,
) -> Result<Posterior<N, M>, EstimateError> {
    let InnovationStats { hp, s, s_inv, nis, log_det_s } = innovation_stats_hp(hp, h, r, innovation)?;
    let mut k = hp.transpose() * s_inv;
    if let Some(f) = frozen {
        for (i, _) in f.iter().enumerate().filter(|(_, &fz)| fz) {
            k.row_mut(i).fill(0.0);
        }
    }
    let x = x_prior + k * innovation;
    let a = p_prior - k * hp;
    let mut p = a - (a * h.transpose()) * k.transpose() + (k * r) * k.transpose();
    symmetrise(&mut p);
    // A gain with HK = I (the seed's branch with R̂ = 0, or an R far below HP⁻Hᵀ) makes a measured
    // state exactly known: its variance is zero in theory, rounding leaves ±1e-32 next to
    // covariances of 1e-20, which is indefinite. A variance the update cut below 1e-12 of its
    // prior is that zero: clear its row and column so P stays positive semi-definite.
    for i in 0..N {
        if p[(i, i)] <= 1e-12 * p_prior[(i, i)].abs() {
            for j in 0..N {
                p[(i, j)] = 0.0;
                p[(j, i)] = 0.0;
            }
        }
    }
    let repaired = ensure_psd(&mut p)?;
    if !all_finite(x.as_slice()) {
        return Err(EstimateError::Diverged { what: "state estimate" });
    }
    Ok(Posterior { x, p, k, s, nis, log_det_s, repaired })
}

/// `(P + Pᵀ)/2` in place.
pub fn symmetrise<const N: usize>(p: &mut SMatrix<f64, N, N>) {
    for i in 0..N {
        for j in (i + 1)..N {
            let v = 0.5 * (p[(i, j)] + p[(j, i)]);
            p[(i, j)] = v;
            p[(j, i)] = v;
        }
    }
}

/// Every element finite. Scans the whole slice (no early exit) so that it vectorises: on the
/// per-step path that is several times cheaper than `iter().all(..)`.
#[inline]
pub fn all_finite(values: &[f64]) -> bool {
    values.iter().fold(true, |acc, v| acc & v.is_finite())
}

/// Health check of every covariance before it is committed: finite, symmetric, positive
/// semi-definite ([`is_psd`]). A full check (a Cholesky factor of the correlation matrix, ~0.1 µs
/// at N = 8) because adaptive noise terms fed by extreme innovations can leave P indefinite with a
/// perfectly healthy diagonal; such a step is refused (`Diverged`) and rolled back.
pub fn check_covariance_result<const N: usize>(p: &SMatrix<f64, N, N>) -> Result<(), EstimateError> {
    if !is_psd(p) {
        return Err(EstimateError::Diverged { what: "covariance" });
    }
    Ok(())
}

/// Cheap check of an intermediate covariance (the prior before its update, whose result gets
/// the full check): finite with a non-negative diagonal.
pub fn check_finite_diagonal<const N: usize>(p: &SMatrix<f64, N, N>) -> Result<(), EstimateError> {
    let diag_ok = (0..N).fold(true, |acc, i| acc & (p[(i, i)] >= 0.0));
    if !diag_ok || !all_finite(p.as_slice()) {
        return Err(EstimateError::Diverged { what: "covariance" });
    }
    Ok(())
}

/// Most negative correlation-matrix eigenvalue that [`ensure_psd`] treats as rounding.
pub const PSD_REPAIR_TOLERANCE: f64 = 1e-6;

/// Like [`check_covariance_result`], but a covariance that misses positive semi-definiteness by
/// rounding only — the smallest eigenvalue of its correlation matrix in [−1e-6, 0) — is projected
/// back onto the PSD cone (negative eigenvalues set to zero) instead of refused. This happens when
/// a near-exact measurement collapses some directions of P by cancellation (the seed's latched
/// (3.1.31) filter: |ρ| = 1 + 2.6e-7 between tilt and drift). Returns whether P was repaired.
pub fn ensure_psd<const N: usize>(p: &mut SMatrix<f64, N, N>) -> Result<bool, EstimateError> {
    if is_psd(p) {
        return Ok(false);
    }
    let diverged = Err(EstimateError::Diverged { what: "covariance" });
    if !all_finite(p.as_slice()) || (0..N).any(|i| p[(i, i)] < 0.0) {
        return diverged;
    }
    // rare path: dynamic eigen-decomposition of the correlation matrix
    let scale: Vec<f64> = (0..N).map(|i| p[(i, i)].sqrt()).collect();
    let c = nalgebra::DMatrix::from_fn(N, N, |i, j| if scale[i] > 0.0 && scale[j] > 0.0 { p[(i, j)] / (scale[i] * scale[j]) } else { 0.0 });
    let eig = c.symmetric_eigen();
    if eig.eigenvalues.min() < -PSD_REPAIR_TOLERANCE {
        return diverged;
    }
    let clipped = eig.eigenvalues.map(|v| v.max(0.0));
    let c = &eig.eigenvectors * nalgebra::DMatrix::from_diagonal(&clipped) * eig.eigenvectors.transpose();
    for i in 0..N {
        for j in 0..N {
            p[(i, j)] = c[(i, j)] * scale[i] * scale[j];
        }
    }
    symmetrise(p);
    if !is_psd(p) {
        return diverged;
    }
    Ok(true)
}

/// `ΦPΦᵀ` for symmetric P, computing one triangle of the second product: symmetric by
/// construction.
#[inline]
pub fn sandwich<const N: usize>(phi: &SMatrix<f64, N, N>, p: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    let t = phi * p;
    let mut out = SMatrix::<f64, N, N>::zeros();
    for j in 0..N {
        for i in 0..=j {
            let mut acc = 0.0;
            for k in 0..N {
                acc += t[(i, k)] * phi[(j, k)];
            }
            out[(i, j)] = acc;
            out[(j, i)] = acc;
        }
    }
    out
}

/// The diagonal of `q` when every off-diagonal element is zero (the usual noise covariance),
/// so that [`gqgt`] can take the sparse path.
pub fn diagonal_of<const W: usize>(q: &SMatrix<f64, W, W>) -> Option<[f64; W]> {
    let is_diag = (0..W).all(|i| (0..W).all(|j| i == j || q[(i, j)] == 0.0));
    is_diag.then(|| std::array::from_fn(|i| q[(i, i)]))
}

/// `G·Q·Gᵀ`: the sparse [`gqgt_diag`] when `q_diag` (from [`diagonal_of`]) is known, else dense.
#[inline]
pub fn gqgt<const N: usize, const W: usize>(
    g: &SMatrix<f64, N, W>,
    q: &SMatrix<f64, W, W>,
    q_diag: Option<&[f64; W]>,
) -> SMatrix<f64, N, N> {
    match q_diag {
        Some(d) => gqgt_diag(g, d),
        None => g * q * g.transpose(),
    }
}

/// `G·diag(q)·Gᵀ`, skipping the zeros of G (noise inputs are sparse: one or two states per
/// channel). Symmetric by construction.
#[inline]
pub fn gqgt_diag<const N: usize, const W: usize>(g: &SMatrix<f64, N, W>, q: &[f64; W]) -> SMatrix<f64, N, N> {
    let mut out = SMatrix::<f64, N, N>::zeros();
    let mut idx = [0usize; N];
    for j in 0..W {
        if q[j] == 0.0 {
            continue;
        }
        let mut n = 0;
        for i in 0..N {
            if g[(i, j)] != 0.0 {
                idx[n] = i;
                n += 1;
            }
        }
        for &a in &idx[..n] {
            let ga = q[j] * g[(a, j)];
            for &b in &idx[..n] {
                out[(a, b)] += ga * g[(b, j)];
            }
        }
    }
    out
}

/// Full check of a covariance supplied from outside (P₀, Q, R): finite, symmetric to 1e-9
/// relative, and positive semi-definite — tested scale-free on the correlation matrix
/// (`D^-½ P D^-½ + 1e-9·I` must have a Cholesky factor; a zero-variance row must be all zero).
pub fn is_psd<const N: usize>(p: &SMatrix<f64, N, N>) -> bool {
    if !all_finite(p.as_slice()) {
        return false;
    }
    let mut scale = [0.0f64; N];
    for i in 0..N {
        let d = p[(i, i)];
        if d < 0.0 {
            return false;
        }
        scale[i] = d.sqrt();
    }
    // correlation matrix (lower triangle, row-major in a stack array) with the symmetry check
    let mut c = [[0.0f64; N]; N];
    for i in 0..N {
        for j in 0..i {
            let (a, b) = (p[(i, j)], p[(j, i)]);
            let denom = scale[i] * scale[j];
            if (a - b).abs() > (1e-9 * denom).max(1e-300) {
                return false;
            }
            if denom == 0.0 {
                if a != 0.0 {
                    return false;
                }
            } else {
                c[i][j] = a / denom;
            }
        }
        c[i][i] = 1.0 + 1e-9;
    }
    // in-place Cholesky of C + 1e-9·I: every pivot must be positive
    for j in 0..N {
        let mut d = c[j][j];
        for k in 0..j {
            d -= c[j][k] * c[j][k];
        }
        if !(d > 0.0) {
            return false;
        }
        let l = d.sqrt();
        c[j][j] = l;
        for i in (j + 1)..N {
            let mut v = c[i][j];
            for k in 0..j {
                v -= c[i][k] * c[j][k];
            }
            c[i][j] = v / l;
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix1, Matrix2, Vector1, Vector2};

    /// Scalar closed form: K = P/(P+R), P⁺ = PR/(P+R).
    #[test]
    fn scalar_update_closed_form() {
        let post =
            joseph_update(&Vector1::new(1.0), &Matrix1::new(4.0), &Vector1::new(2.0), &Matrix1::new(1.0), &Matrix1::new(1.0)).unwrap();
        assert!((post.k[(0, 0)] - 0.8).abs() < 1e-15);
        assert!((post.x[0] - 2.6).abs() < 1e-15);
        assert!((post.p[(0, 0)] - 0.8).abs() < 1e-15);
        assert!((post.nis - 0.8).abs() < 1e-15);
    }

    /// For the optimal gain Joseph equals (I − KH)P⁻; for any other gain it stays PSD.
    #[test]
    fn joseph_equals_simple_form_at_optimal_gain() {
        let p = Matrix2::new(2.0, 0.3, 0.3, 1.0);
        let h = nalgebra::Matrix1x2::new(1.0, 0.5);
        let r = Matrix1::new(0.7);
        let post = joseph_update(&Vector2::zeros(), &p, &Vector1::new(0.1), &h, &r).unwrap();
        let simple = (Matrix2::identity() - post.k * h) * p;
        assert!((post.p - simple).abs().max() < 1e-14);
        assert_eq!(post.p, post.p.transpose());
    }

    #[test]
    fn non_pd_innovation_covariance_is_an_error() {
        let e = joseph_update(&Vector1::new(0.0), &Matrix1::new(0.0), &Vector1::new(1.0), &Matrix1::new(1.0), &Matrix1::new(0.0));
        assert_eq!(e.unwrap_err(), EstimateError::InnovationCovarianceNotPd);
    }

    #[test]
    fn structured_products_match_dense() {
        let phi = nalgebra::Matrix3::new(1.0, 2.0, 0.0, 0.5, 1.0, 3.0, 0.0, -1.0, 1.0);
        let p = nalgebra::Matrix3::new(2.0, 0.3, 0.1, 0.3, 1.0, -0.2, 0.1, -0.2, 0.5);
        assert!((sandwich(&phi, &p) - phi * p * phi.transpose()).abs().max() < 1e-14);
        let g = nalgebra::Matrix3x2::new(0.0, 1.0, 2.0, 0.0, 0.0, 3.0);
        let q = [0.7, 0.2];
        let dense = g * nalgebra::Matrix2::new(0.7, 0.0, 0.0, 0.2) * g.transpose();
        assert!((gqgt_diag(&g, &q) - dense).abs().max() < 1e-15);
    }

    #[test]
    fn psd_check() {
        assert!(is_psd(&Matrix2::new(1.0, 0.5, 0.5, 1.0)));
        assert!(is_psd(&Matrix2::new(1.0, 1.0, 1.0, 1.0))); // singular PSD
        assert!(is_psd(&Matrix2::new(0.0, 0.0, 0.0, 1.0)));
        assert!(!is_psd(&Matrix2::new(1.0, 2.0, 2.0, 1.0)));
        assert!(!is_psd(&Matrix2::new(1.0, 0.5, 0.4, 1.0))); // not symmetric
        assert!(!is_psd(&Matrix2::new(-1.0, 0.0, 0.0, 1.0)));
        assert!(!is_psd(&Matrix2::new(0.0, 0.1, 0.1, 1.0)));
        assert!(!is_psd(&Matrix2::new(f64::NAN, 0.0, 0.0, 1.0)));
        assert!(is_psd(&Matrix2::new(1e-30, 0.0, 0.0, 1e12))); // scale-free
    }
}
