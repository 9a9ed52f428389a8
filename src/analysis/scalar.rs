//! The scalar (Salychev) filter with reduced measurements (monograph §4.3 (4.3.1)–(4.3.7), §4.6
//! (4.6.1)–(4.6.4); DIGEST §7, §11.3, V6; typo fixes T59–T63).
//!
//! **Reduced measurements.** For `x_{k+1} = Φ x_k + w_k`, `z_k = H x_k + v_k` with a scalar
//! measurement (H is 1×n), n consecutive samples stack to `z* = S x_1 + v*` with
//! `S = [H; HΦ; …; HΦ^(n−1)]` (T59: the third row of v* is `HΦw₁ + Hw₂ + v₃`). When S is
//! invertible, `y = S⁻¹ z* = x_1 + S⁻¹v*` "measures the whole state after n samples"; row i of
//! S⁻¹ is the combination `aᵢ` of (4.3.5)/(4.7.2) and `rᵢ* = (Σⱼ aᵢⱼ²) r` (4.3.7) is the reduced
//! noise (measurement part only, as in the seed). (S⁻¹)ᵢⱼ = Aⱼᵢ/det S (T62: transposed
//! cofactors), hence the det S² criterion (4.6.1). Nonstationary systems use
//! `S_k = [H; HΦ_{k+1,k}; HΦ_{k+2,k+1}Φ_{k+1,k}; …]` (T63).
//!
//! **Blocks.** Reduced measurements are formed over *non-overlapping* blocks of n samples (V6):
//! only then are the reduced noises of successive blocks independent, which the scalar Kalman
//! filter below assumes (sliding windows would give one estimate per sample but correlated noise).
//!
//! **Scalar filter** for component i (4.6.3)/(4.6.4), block to block: with `B = Φⁿ`,
//! `x^i_{j+1} = b x^i_j + Σ_{l≠i} B_il y^l_j + noise`, `b = B_ii` (T60: the sum is over l ≠ i); the
//! other components' reduced measurements of the previous block are known inputs. Then
//! `P⁻_j = b²(1 − K_{j−1})P⁻_{j−1} + q` (T61), `K_j = P⁻_j/(P⁻_j + r*)`, and the adaptive
//! process-noise variance `q̂ = max{0, mean(ν²) − b²(1 − K_{j−1})P⁻_{j−1} − r*}` from the
//! innovations ν (T61: the seed's "W_j" in the sample mean is the innovation).
//!
//! All math is on `nalgebra::DMatrix` (any n). Every entry point validates its input and returns
//! [`ScalarError`] instead of panicking; a refused step leaves the filter as it was.

use super::AnalysisError;
use crate::linalg::svd_right;
use nalgebra::{DMatrix, DVector};
use serde::Serialize;
use std::collections::VecDeque;
use thiserror::Error;

/// Largest column-equilibrated condition number of S accepted by [`ReducedInverse`]: beyond it
/// S⁻¹ amplifies rounding (~1e-16·cond) into the reduced measurements beyond any use.
pub const MAX_CONDITION: f64 = 1e12;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum ScalarError {
    #[error("{what}: expected {expected}, got {got}")]
    Dimension { what: String, expected: String, got: String },
    #[error("{what} is not finite (NaN or infinite)")]
    NonFinite { what: String },
    #[error(
        "reduced-measurement matrix S ({n}×{n}) is singular or ill-conditioned: column-equilibrated condition number {cond:.3e} \
         exceeds {limit:.1e}, so the state is not (numerically) observable from {n} samples of this measurement"
    )]
    Singular { n: usize, cond: f64, limit: f64 },
    #[error("{what}: {detail}")]
    Invalid { what: String, detail: String },
    #[error("series of {got} samples is too short: one block needs {need}")]
    TooShort { got: usize, need: usize },
    #[error(transparent)]
    Analysis(#[from] AnalysisError),
}

fn dim(what: &str, expected: String, got: String) -> ScalarError {
    ScalarError::Dimension { what: what.to_string(), expected, got }
}

fn check_finite(what: &str, v: &[f64]) -> Result<(), ScalarError> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(ScalarError::NonFinite { what: what.to_string() })
    }
}

fn check_h_phi(h: &DMatrix<f64>, phi: &DMatrix<f64>) -> Result<usize, ScalarError> {
    let n = phi.nrows();
    if n == 0 || phi.ncols() != n {
        return Err(dim("transition matrix Φ", "a non-empty square matrix".into(), format!("{}×{}", phi.nrows(), phi.ncols())));
    }
    if h.shape() != (1, n) {
        return Err(dim("measurement matrix H", format!("1×{n} (a scalar measurement)"), format!("{}×{}", h.nrows(), h.ncols())));
    }
    check_finite("transition matrix Φ", phi.as_slice())?;
    check_finite("measurement matrix H", h.as_slice())?;
    Ok(n)
}

/// `S = [H; HΦ; …; HΦ^(n−1)]` for a scalar measurement H (1×n) and a constant Φ (n×n).
pub fn reduced_matrix(h: &DMatrix<f64>, phi: &DMatrix<f64>) -> Result<DMatrix<f64>, ScalarError> {
    let n = check_h_phi(h, phi)?;
    stack(h, (0..n.saturating_sub(1)).map(|_| phi))
}

/// The nonstationary form of T63: `S_k = [H; HΦ_{k+1,k}; HΦ_{k+2,k+1}Φ_{k+1,k}; …]`, where
/// `phis[j]` is the transition from sample k+j to k+j+1 (n − 1 of them).
pub fn reduced_matrix_nonstationary(h: &DMatrix<f64>, phis: &[DMatrix<f64>]) -> Result<DMatrix<f64>, ScalarError> {
    let first = phis.first().ok_or_else(|| ScalarError::Invalid {
        what: "nonstationary S".into(),
        detail: "no transition matrix given (n − 1 are needed)".into(),
    })?;
    let n = check_h_phi(h, first)?;
    if phis.len() != n - 1 {
        return Err(dim("transitions Φ_{k+j+1,k+j}", format!("{} (n − 1)", n - 1), phis.len().to_string()));
    }
    for p in phis {
        check_h_phi(h, p)?;
    }
    stack(h, phis.iter())
}

fn stack<'a>(h: &DMatrix<f64>, phis: impl Iterator<Item = &'a DMatrix<f64>>) -> Result<DMatrix<f64>, ScalarError> {
    let n = h.ncols();
    let mut s = DMatrix::zeros(n, n);
    s.row_mut(0).copy_from(&h.row(0));
    // x_{k+j} = Φ_{k+j,k+j−1}···Φ_{k+1,k} x_k: the later transition multiplies from the left
    let mut trans = DMatrix::<f64>::identity(n, n);
    for (k, phi) in phis.enumerate() {
        trans = phi * trans;
        s.row_mut(k + 1).copy_from(&(h * &trans).row(0));
    }
    check_finite("reduced-measurement matrix S (overflow)", s.as_slice())?;
    Ok(s)
}

/// det S of (4.6.1) for a scalar H and constant Φ, from `analysis::degree::det_s_squared` (the
/// one implementation of the criterion). For the 3-state model (4.3.10) with H = [1 0 0] it is
/// g²T³ (DIGEST §11.3).
pub fn det_s(h: &DMatrix<f64>, phi: &DMatrix<f64>) -> Result<f64, ScalarError> {
    check_h_phi(h, phi)?;
    let d = super::degree::det_s_squared(phi, h, None)?;
    d.det_s
        .ok_or_else(|| ScalarError::Invalid { what: "det S".into(), detail: format!("S is {}×{}, not square", d.stacked_rows, h.ncols()) })
}

/// S with its inverse, checked for conditioning.
#[derive(Clone, Debug, PartialEq)]
pub struct ReducedInverse {
    stacked: DMatrix<f64>,
    inverse: DMatrix<f64>,
    det: f64,
    cond: f64,
}

impl ReducedInverse {
    /// Inverts S (square, finite) unless its column-equilibrated condition number exceeds
    /// [`MAX_CONDITION`].
    pub fn new(s: &DMatrix<f64>) -> Result<Self, ScalarError> {
        Self::with_limit(s, MAX_CONDITION)
    }

    /// As [`ReducedInverse::new`] with another limit (≥ 1).
    pub fn with_limit(s: &DMatrix<f64>, limit: f64) -> Result<Self, ScalarError> {
        let n = s.nrows();
        if n == 0 || s.ncols() != n {
            return Err(dim("reduced-measurement matrix S", "a non-empty square matrix".into(), format!("{}×{}", s.nrows(), s.ncols())));
        }
        check_finite("reduced-measurement matrix S", s.as_slice())?;
        if !(limit.is_finite() && limit >= 1.0) {
            return Err(ScalarError::Invalid { what: "condition limit".into(), detail: format!("must be finite and ≥ 1, got {limit}") });
        }
        // equilibrate the columns: a change of state units rescales them, and must not change
        // the verdict (the INS states mix m/s, rad and rad/s)
        let norms: Vec<f64> = (0..n).map(|j| s.column(j).norm()).collect();
        let cond = if norms.contains(&0.0) {
            f64::INFINITY
        } else {
            let eq = DMatrix::from_fn(n, n, |i, j| s[(i, j)] / norms[j]);
            let sv = svd_right("reduced-measurement matrix S", &eq).map_err(AnalysisError::from)?.sv;
            let (hi, lo) = (sv[0], sv[n - 1]);
            if lo > 0.0 {
                hi / lo
            } else {
                f64::INFINITY
            }
        };
        if !(cond <= limit) {
            return Err(ScalarError::Singular { n, cond, limit });
        }
        let s_inv = s.clone().try_inverse().ok_or(ScalarError::Singular { n, cond, limit })?;
        check_finite("S⁻¹", s_inv.as_slice())?;
        Ok(ReducedInverse { stacked: s.clone(), inverse: s_inv, det: s.determinant(), cond })
    }

    pub fn n(&self) -> usize {
        self.stacked.nrows()
    }
    /// S.
    pub fn stacked(&self) -> &DMatrix<f64> {
        &self.stacked
    }
    /// S⁻¹: row i is `aᵢ` of (4.3.5), `yⁱ = Σⱼ aᵢⱼ z_{k+j−1}`.
    pub fn inverse(&self) -> &DMatrix<f64> {
        &self.inverse
    }
    pub fn det(&self) -> f64 {
        self.det
    }
    /// Column-equilibrated 2-norm condition number.
    pub fn condition(&self) -> f64 {
        self.cond
    }

    /// `rᵢ* = (Σⱼ aᵢⱼ²) r` (4.3.7) for a measurement-noise variance r > 0.
    pub fn reduced_noise(&self, r: f64) -> Result<DVector<f64>, ScalarError> {
        if !(r.is_finite() && r > 0.0) {
            return Err(ScalarError::Invalid {
                what: "measurement-noise variance r".into(),
                detail: format!("must be finite and > 0, got {r}"),
            });
        }
        Ok(DVector::from_fn(self.n(), |i, _| self.inverse.row(i).norm_squared() * r))
    }

    /// `y = S⁻¹ z*` for exactly n samples.
    pub fn reduce(&self, z: &[f64]) -> Result<DVector<f64>, ScalarError> {
        if z.len() != self.n() {
            return Err(dim("block of samples z*", format!("{} samples", self.n()), z.len().to_string()));
        }
        check_finite("measurement z", z)?;
        Ok(&self.inverse * DVector::from_column_slice(z))
    }

    /// Reduced measurements of the non-overlapping blocks `z[jn .. jn+n]`; a trailing partial
    /// block is left out (it has no reduced measurement).
    pub fn reduce_blocks(&self, z: &[f64]) -> Result<Vec<DVector<f64>>, ScalarError> {
        let n = self.n();
        if z.len() < n {
            return Err(ScalarError::TooShort { got: z.len(), need: n });
        }
        z.chunks_exact(n).map(|b| self.reduce(b)).collect()
    }
}

// ---------------------------------------------------------------------------------------------
// the scalar Kalman filter of one component

/// Process-noise variance of a scalar filter.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ProcessNoiseMode {
    /// A known reduced process-noise variance q* ≥ 0.
    Fixed(f64),
    /// The adaptive q̂ of (V6, T61) from the mean of the squared innovations: over all of them
    /// (`window: None`, the seed's 1/k Σ) or over the last `window` ones.
    Adaptive { window: Option<usize> },
}

/// What one scalar update did.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ScalarStep {
    /// x̂ after the update.
    pub estimate: f64,
    /// P⁺ = (1 − K)P⁻.
    pub variance: f64,
    /// P⁻ used for the gain.
    pub prior_variance: f64,
    pub gain: f64,
    /// ν = y − (b x̂ + u).
    pub innovation: f64,
    /// q* in P⁻ of this update (q̂ for the adaptive mode; 0 at the first update, which has no
    /// prediction).
    pub q: f64,
}

/// One component's scalar Kalman filter, block to block: `x_{j+1} = b x_j + u_j + noise`,
/// `y_j = x_j + noise(r*)`. `b`, `u` and `r*` are given per update, so the same filter serves a
/// constant model (the whole-state [`ScalarFilter`]) and a trajectory-dependent one (the azimuth
/// drift of §4.7).
#[derive(Clone, Debug, PartialEq)]
pub struct ScalarKalman {
    x: f64,
    /// P⁺ of the last update (P₀ before the first).
    p: f64,
    updates: u64,
    mode: ProcessNoiseMode,
    nu2: VecDeque<f64>,
    nu2_sum: f64,
}

impl ScalarKalman {
    /// Prior `x₀`, its variance `p₀ ≥ 0` (the first update has no prediction).
    pub fn new(x0: f64, p0: f64, mode: ProcessNoiseMode) -> Result<Self, ScalarError> {
        if !x0.is_finite() {
            return Err(ScalarError::NonFinite { what: "prior x₀".into() });
        }
        if !(p0.is_finite() && p0 >= 0.0) {
            return Err(ScalarError::Invalid { what: "prior variance P₀".into(), detail: format!("must be finite and ≥ 0, got {p0}") });
        }
        match mode {
            ProcessNoiseMode::Fixed(q) if !(q.is_finite() && q >= 0.0) => {
                return Err(ScalarError::Invalid {
                    what: "process-noise variance q*".into(),
                    detail: format!("must be finite and ≥ 0, got {q}"),
                })
            }
            ProcessNoiseMode::Adaptive { window: Some(0) } => {
                return Err(ScalarError::Invalid { what: "adaptive q window".into(), detail: "must be ≥ 1 innovation".into() })
            }
            _ => {}
        }
        Ok(ScalarKalman { x: x0, p: p0, updates: 0, mode, nu2: VecDeque::new(), nu2_sum: 0.0 })
    }

    pub fn estimate(&self) -> f64 {
        self.x
    }
    pub fn variance(&self) -> f64 {
        self.p
    }
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// One block: predict with `b`, known input `u`, update with the reduced measurement `y` of
    /// reduced noise variance `r_star > 0`. Nothing changes when it fails.
    pub fn update(&mut self, b: f64, u: f64, y: f64, r_star: f64) -> Result<ScalarStep, ScalarError> {
        for (what, v) in [("transition b", b), ("known input u", u), ("reduced measurement y", y)] {
            if !v.is_finite() {
                return Err(ScalarError::NonFinite { what: what.into() });
            }
        }
        if !(r_star.is_finite() && r_star > 0.0) {
            return Err(ScalarError::Invalid {
                what: "reduced noise variance r*".into(),
                detail: format!("must be finite and > 0, got {r_star}"),
            });
        }
        let first = self.updates == 0;
        let (x_bar, base) = if first { (self.x, self.p) } else { (b * self.x + u, b * b * self.p) };
        let nu = y - x_bar;
        // the first innovation measures the prior, not q: the adaptive mean starts after it
        let mut nu2 = self.nu2.clone();
        let mut nu2_sum = self.nu2_sum;
        let q = match self.mode {
            _ if first => 0.0,
            ProcessNoiseMode::Fixed(q) => q,
            ProcessNoiseMode::Adaptive { window } => {
                nu2.push_back(nu * nu);
                nu2_sum += nu * nu;
                if let Some(w) = window {
                    while nu2.len() > w {
                        nu2_sum -= nu2.pop_front().unwrap_or(0.0);
                    }
                }
                let mean = nu2_sum.max(0.0) / nu2.len() as f64;
                // E[ν²] = b²(1 − K_{j−1})P⁻_{j−1} + q + r*  (T61)
                (mean - base - r_star).max(0.0)
            }
        };
        let p_prior = base + q;
        let k = p_prior / (p_prior + r_star);
        let x = x_bar + k * nu;
        let p = (1.0 - k) * p_prior;
        if !(x.is_finite() && p.is_finite() && p >= 0.0 && k.is_finite()) {
            return Err(ScalarError::NonFinite { what: "scalar filter update (overflow)".into() });
        }
        self.x = x;
        self.p = p;
        self.updates += 1;
        self.nu2 = nu2;
        self.nu2_sum = nu2_sum;
        Ok(ScalarStep { estimate: x, variance: p, prior_variance: p_prior, gain: k, innovation: nu, q })
    }
}

// ---------------------------------------------------------------------------------------------
// the whole-state scalar filter

/// Settings of a [`ScalarFilter`] on a constant model.
#[derive(Clone, Debug, PartialEq)]
pub struct ScalarFilterConfig {
    /// Scalar measurement matrix H, 1×n.
    pub measurement: DMatrix<f64>,
    /// Transition Φ from one sample to the next, n×n.
    pub transition: DMatrix<f64>,
    /// Measurement-noise variance r > 0.
    pub meas_var: f64,
    /// Prior of each component and its variance (n values each).
    pub prior: Vec<f64>,
    pub prior_var: Vec<f64>,
    /// Process noise of every component's scalar filter.
    pub process_noise: ProcessNoiseMode,
}

/// The estimate after a block.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct BlockEstimate {
    /// Block number (0 = samples 0..n).
    pub block: usize,
    /// Index of the block's first sample: the estimate is of the state at that sample (x₁ of
    /// (4.6.2)).
    pub first_sample: usize,
    /// The reduced measurements y = S⁻¹z* of this block.
    pub reduced: Vec<f64>,
    pub estimate: Vec<f64>,
    pub variance: Vec<f64>,
    /// q* of each component in this update (q̂ when adaptive).
    pub q: Vec<f64>,
}

/// Consumes scalar measurements one at a time; after every n of them (a block) it forms the
/// reduced measurements and updates one scalar Kalman filter per component, and returns the
/// estimate of the whole state at the block's first sample.
#[derive(Clone, Debug)]
pub struct ScalarFilter {
    inv: ReducedInverse,
    /// Φⁿ: block-to-block transition.
    phi_n: DMatrix<f64>,
    r_star: DVector<f64>,
    comps: Vec<ScalarKalman>,
    buf: Vec<f64>,
    prev_reduced: Option<DVector<f64>>,
    blocks: usize,
}

impl ScalarFilter {
    pub fn new(cfg: &ScalarFilterConfig) -> Result<Self, ScalarError> {
        let s = reduced_matrix(&cfg.measurement, &cfg.transition)?;
        let n = s.nrows();
        let inv = ReducedInverse::new(&s)?;
        let r_star = inv.reduced_noise(cfg.meas_var)?;
        for (what, v) in [("prior x₀", &cfg.prior), ("prior variances P₀", &cfg.prior_var)] {
            if v.len() != n {
                return Err(dim(what, format!("{n} values"), v.len().to_string()));
            }
        }
        let comps = cfg
            .prior
            .iter()
            .zip(&cfg.prior_var)
            .map(|(x, p)| ScalarKalman::new(*x, *p, cfg.process_noise))
            .collect::<Result<Vec<_>, _>>()?;
        let phi_n = cfg.transition.pow(n as u32);
        check_finite("Φⁿ (overflow)", phi_n.as_slice())?;
        Ok(ScalarFilter { inv, phi_n, r_star, comps, buf: Vec::with_capacity(n), prev_reduced: None, blocks: 0 })
    }

    pub fn reduced_inverse(&self) -> &ReducedInverse {
        &self.inv
    }
    /// rᵢ* of (4.3.7) used by the component filters.
    pub fn reduced_noise(&self) -> &DVector<f64> {
        &self.r_star
    }
    pub fn components(&self) -> &[ScalarKalman] {
        &self.comps
    }

    /// One scalar measurement; `Some` when it completed a block. A non-finite z is refused and
    /// the filter left as it was.
    pub fn push(&mut self, z: f64) -> Result<Option<BlockEstimate>, ScalarError> {
        if !z.is_finite() {
            return Err(ScalarError::NonFinite { what: "measurement z".into() });
        }
        self.buf.push(z);
        let n = self.inv.n();
        if self.buf.len() < n {
            return Ok(None);
        }
        let block = std::mem::take(&mut self.buf);
        let y = match self.inv.reduce(&block) {
            Ok(y) => y,
            Err(e) => {
                self.buf = block[..n - 1].to_vec();
                return Err(e);
            }
        };
        let mut comps = self.comps.clone();
        let mut q = vec![0.0; n];
        for (i, c) in comps.iter_mut().enumerate() {
            // (4.6.3) with T60: the other components' reduced measurements of the previous block
            let u = match &self.prev_reduced {
                Some(prev) => (0..n).filter(|&l| l != i).map(|l| self.phi_n[(i, l)] * prev[l]).sum(),
                None => 0.0,
            };
            match c.update(self.phi_n[(i, i)], u, y[i], self.r_star[i]) {
                Ok(st) => q[i] = st.q,
                Err(e) => {
                    self.buf = block[..n - 1].to_vec();
                    return Err(e);
                }
            }
        }
        self.comps = comps;
        let out = BlockEstimate {
            block: self.blocks,
            first_sample: self.blocks * n,
            reduced: y.iter().copied().collect(),
            estimate: self.comps.iter().map(|c| c.estimate()).collect(),
            variance: self.comps.iter().map(|c| c.variance()).collect(),
            q,
        };
        self.prev_reduced = Some(y);
        self.blocks += 1;
        Ok(Some(out))
    }
}
