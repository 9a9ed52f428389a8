//! Observability and controllability analysis (monograph ch. 4.1–4.5; DIGEST §8–§11): Kalman rank
//! tests with a numerically honest rank, the adjoint system, the Cramer-determinant and canonical
//! (modal) criteria with numerical degrees, the numerical observability degree of discrete models,
//! piecewise-constant (stripped) observability and a covariance-based degree, the det S² model
//! selection criterion, and LQR with a controllability-degree parameter study. Pure and
//! synchronous, on `nalgebra::DMatrix` (any size); every entry point validates its input and
//! returns [`AnalysisError`] rather than panicking.
//!
//! Layout: `criteria` (rank tests, adjoint, Cramer, modal degrees) · `degree` (numerical
//! observability degree (4.3.x), stripped observability matrix, covariance degree, det S²) ·
//! `lqr` (continuous and discrete Riccati, Bryson weights, the lateral model (4.4.1), sweeps) ·
//! `scalar` (reduced measurements and the scalar (Salychev) filter, §4.3/§4.6) · `azimuth_drift`
//! (the §4.7 reduced-measurement model of the azimuth drift) · `drift_information` (what any
//! estimator can learn about it: Fisher information, Cramér–Rao and Bayesian bounds). The sliding-window degree the node
//! publishes is a run-time accumulator and lives in `estimate::observability`.

pub mod azimuth_drift;
pub mod criteria;
pub mod degree;
pub mod drift_information;
pub mod lqr;
pub mod scalar;

use thiserror::Error;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum AnalysisError {
    #[error("{what}: expected {expected}, got {got}")]
    Dimension { what: String, expected: String, got: String },
    #[error("{what}: non-finite entry (NaN or infinite)")]
    NonFinite { what: String },
    #[error("{what}: singular or ill-conditioned ({detail})")]
    Singular { what: String, detail: String },
    #[error("{what}: repeated eigenvalues ({detail}); the canonical criterion needs distinct ones (Jordan form) — use the rank test")]
    RepeatedEigenvalues { what: String, detail: String },
    #[error("{what}: {detail}")]
    Invalid { what: String, detail: String },
    #[error("{what}: did not converge ({detail})")]
    NoConvergence { what: String, detail: String },
}

/// One to one: the linear-algebra helpers' errors carry the same messages as these variants.
impl From<crate::linalg::LinalgError> for AnalysisError {
    fn from(e: crate::linalg::LinalgError) -> Self {
        use crate::linalg::LinalgError as L;
        match e {
            L::Dimension { what, expected, got } => AnalysisError::Dimension { what, expected, got },
            L::NonFinite { what } => AnalysisError::NonFinite { what },
            L::NoConvergence { what, detail } => AnalysisError::NoConvergence { what, detail },
        }
    }
}
