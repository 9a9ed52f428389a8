//! Dense linear-algebra helpers shared above it (the observability criteria, the degrees, the
//! reduced-measurement filters): singular values with the right singular vectors, and the
//! Moore–Penrose pseudo-inverse, both on `nalgebra::DMatrix` (any size).
//!
//! Why a module of its own: these are plain numerics, not monograph criteria. Below `estimate` and
//! `analysis` in the layering, they can serve either without one importing the other. The
//! iteration cap turns a pathological input into an error instead of a hang; every function
//! checks for non-finite input and output and returns [`LinalgError`] rather than panicking
//! (`what` names the matrix in the message).

use nalgebra::DMatrix;
use thiserror::Error;

/// Iteration cap of the SVD / Schur iterations (they converge in a few per value; the cap only
/// turns a pathological input into an error instead of a hang).
pub(crate) const MAX_ITER: usize = 20_000;

/// Why a decomposition was refused. The messages are those of the matching `AnalysisError`
/// variants, into which `analysis` converts them one to one.
#[derive(Debug, Error, Clone, PartialEq)]
pub(crate) enum LinalgError {
    #[error("{what}: expected {expected}, got {got}")]
    Dimension { what: String, expected: String, got: String },
    #[error("{what}: non-finite entry (NaN or infinite)")]
    NonFinite { what: String },
    #[error("{what}: did not converge ({detail})")]
    NoConvergence { what: String, detail: String },
}

fn check_finite(what: &str, m: &DMatrix<f64>) -> Result<(), LinalgError> {
    if m.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(LinalgError::NonFinite { what: what.to_string() })
    }
}

/// Singular values (descending) and the matching right singular vectors (columns of `v`, all
/// `cols` of them: the matrix is padded with zero rows when it is wide, which changes neither).
pub(crate) struct SvdRight {
    pub sv: Vec<f64>,
    pub v: DMatrix<f64>,
}

pub(crate) fn svd_right(what: &str, m: &DMatrix<f64>) -> Result<SvdRight, LinalgError> {
    check_finite(what, m)?;
    let (r, c) = m.shape();
    if c == 0 {
        return Err(LinalgError::Dimension { what: what.to_string(), expected: "at least one column".into(), got: format!("{r}×{c}") });
    }
    let padded = if r < c {
        let mut p = DMatrix::zeros(c, c);
        p.view_mut((0, 0), (r, c)).copy_from(m);
        p
    } else {
        m.clone()
    };
    let svd = nalgebra::SVD::try_new_unordered(padded, false, true, f64::EPSILON, MAX_ITER)
        .ok_or_else(|| LinalgError::NoConvergence { what: what.to_string(), detail: "SVD iteration cap reached".into() })?;
    let vt = svd.v_t.ok_or_else(|| LinalgError::NoConvergence { what: what.to_string(), detail: "SVD gave no V".into() })?;
    let s = svd.singular_values;
    if s.iter().any(|v| !v.is_finite()) || vt.iter().any(|v| !v.is_finite()) {
        return Err(LinalgError::NonFinite { what: format!("{what} (SVD result)") });
    }
    let mut idx: Vec<usize> = (0..s.len()).collect();
    idx.sort_by(|&i, &j| s[j].total_cmp(&s[i]));
    let sv: Vec<f64> = idx.iter().map(|&i| s[i]).collect();
    let mut v = DMatrix::zeros(c, c);
    for (k, &i) in idx.iter().enumerate() {
        for j in 0..c {
            v[(j, k)] = vt[(i, j)];
        }
    }
    Ok(SvdRight { sv, v })
}

/// Moore–Penrose pseudo-inverse by SVD, treating σ ≤ rel_tol·σ₁ as zero.
pub(crate) fn pinv(what: &str, m: &DMatrix<f64>, rel_tol: f64) -> Result<DMatrix<f64>, LinalgError> {
    check_finite(what, m)?;
    let svd = nalgebra::SVD::try_new_unordered(m.clone(), true, true, f64::EPSILON, MAX_ITER)
        .ok_or_else(|| LinalgError::NoConvergence { what: what.to_string(), detail: "SVD iteration cap reached".into() })?;
    let (u, vt) = match (svd.u, svd.v_t) {
        (Some(u), Some(vt)) => (u, vt),
        _ => return Err(LinalgError::NoConvergence { what: what.to_string(), detail: "SVD gave no U/V".into() }),
    };
    let s = svd.singular_values;
    let smax = s.iter().cloned().fold(0.0, f64::max);
    let mut out = DMatrix::zeros(m.ncols(), m.nrows());
    for (k, &sk) in s.iter().enumerate() {
        if sk > rel_tol * smax && sk > 0.0 {
            out += (vt.row(k).transpose() * u.column(k).transpose()) / sk;
        }
    }
    check_finite(what, &out)?;
    Ok(out)
}
