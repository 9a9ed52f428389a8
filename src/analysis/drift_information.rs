//! What the DISS data can tell about the azimuth drift εz, whatever estimator uses them (issue 21,
//! item 4): the Fisher information of a set of linear measurements of the initial state, the
//! Cramér–Rao bound of one component with every other state a free nuisance, the Bayesian
//! (van Trees) bound with a Gaussian prior, and the exact error of the §4.7 estimate of
//! `analysis::azimuth_drift` averaged over blocks.
//!
//! **Model.** With constant drifts and no process noise (the truth of the azimuth-drift flights),
//! every DISS difference is `z_i = h_i·x₀ + v_i`, h_i = the sample's model row propagated back to
//! the flight's start, x₀ = [`INFO_STATES`] unknowns at t = 0: the 8 INS error states, the latitude
//! error δφ (it feeds δV̇, β̇ and ψ̇; the pipeline's platform11 has it, the 8-state §4.7 model
//! does not) and the DISS scale factor k (the pipeline's `diss_k`, since the along-track
//! difference is δV_x − kV). The rows come from the sampler's extended propagation
//! (`SamplerConfig::extended`). Then:
//!
//! - the Fisher information is `J = Σ h_iᵀh_i / r_i`;
//! - an unbiased estimator of x₀,c exists iff e_c is in the range of J (no null direction of the
//!   stacked rows has a c component), and its variance is at least `[J⁺]_cc` (Cramér–Rao; the
//!   weighted least squares attains it, so for a square S it is the (4.3.7) reduced noise r*);
//!   otherwise the component's information with the others free is 0 and no unbiased estimator
//!   of any variance exists;
//! - with the prior x₀ ~ N(0, P₀), every estimator (biased or not) has a mean squared error of at
//!   least `[(P₀⁻¹ + J)⁻¹]_cc` (the Bayesian bound; for a linear Gaussian model the Kalman filter
//!   with Q = 0 attains it: it is the filter's P).
//!
//! A reduced measurement (a block's 7 numbers) is a linear function of the DISS samples, so an
//! estimator built from blocks sees a J that is at most the full data's (data processing): its
//! time to a given σ can only be later than the full data's bound.
//!
//! **Numerics.** Rows are accumulated as a square-root information matrix of the scaled state
//! (x/D, D the nominal magnitudes): R upper triangular with RᵀR = DJD, updated by QR of [R; new
//! whitened rows]. The rank and the null directions come from the SVD of R (tolerance
//! n·ε·σ₁ on R, i.e. on the whitened rows themselves, not on their squares in J).

use super::azimuth_drift::{
    model_coefficients, stack_block, Axis, AzimuthDriftError, DriftSample, BLOCK_SAMPLES, ESTIMATE_OFFSET, EXT_STATES, STATES, TERMS,
};
use crate::model::platform::EZ;
use nalgebra::{DMatrix, DVector, SMatrix};
use serde::Serialize;

/// Unknowns of the information analysis: the 8 INS states (platform8 layout), the latitude error
/// δφ and the DISS scale factor k.
pub const INFO_STATES: usize = EXT_STATES + 1;
/// Index of the latitude error δφ among them.
pub const DLAT_STATE: usize = 8;
/// Index of the DISS scale factor k among them.
pub const K_STATE: usize = EXT_STATES;
/// A null direction whose c share is above this makes component c not unbiasedly estimable.
pub const NULL_SHARE_TOL: f64 = 1e-6;
/// Rows folded into R at a time.
const BATCH: usize = 64;

fn invalid(what: &str, detail: String) -> AzimuthDriftError {
    AzimuthDriftError::Invalid { what: what.to_string(), detail }
}

/// Fisher information of the initial state from linear scalar measurements, kept as a
/// square-root information matrix of the scaled state; with the measured values it is also the
/// square-root information filter of the batch (least-squares / Bayesian) estimate.
#[derive(Clone, Debug)]
pub struct Information {
    scale: Vec<f64>,
    /// (n+1)×(n+1) upper triangular: [R b; 0 ρ] of the augmented whitened rows [h·D | z].
    r: DMatrix<f64>,
    pending: Vec<f64>,
    rows: usize,
}

/// Component c of the state against the information: what an unbiased estimator can reach.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Marginal {
    /// Rank of the stacked, whitened rows.
    pub rank: usize,
    /// ‖projection of e_c on the null space‖ (scaled state): 0 = c is unbiasedly estimable.
    pub null_share: f64,
    /// 1/[J⁺]_cc in raw units (0 when not estimable): the information about x_c with every other
    /// state a free nuisance (the Schur complement).
    pub information: f64,
    /// The Cramér–Rao σ, 1/√information (∞ when not estimable).
    pub sigma: f64,
}

impl Information {
    /// `scale` = nominal magnitudes D of the states (> 0), used for the numerics and the rank.
    pub fn new(scale: &[f64]) -> Result<Self, AzimuthDriftError> {
        if scale.is_empty() || scale.iter().any(|d| !(d.is_finite() && *d > 0.0)) {
            return Err(invalid("information scale", format!("needs ≥ 1 finite value > 0, got {scale:?}")));
        }
        let n = scale.len();
        Ok(Information { scale: scale.to_vec(), r: DMatrix::zeros(n + 1, n + 1), pending: Vec::new(), rows: 0 })
    }

    pub fn n(&self) -> usize {
        self.scale.len()
    }

    /// Measurements added.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// One measurement row `h` with noise variance `var` (> 0), value unknown (information
    /// only; the estimates are then meaningless); nothing changes on an error.
    pub fn add(&mut self, h: &[f64], var: f64) -> Result<(), AzimuthDriftError> {
        self.add_measured(h, 0.0, var)
    }

    /// One measurement `z = h·x + v`, var(v) = `var` (> 0); nothing changes on an error.
    pub fn add_measured(&mut self, h: &[f64], z: f64, var: f64) -> Result<(), AzimuthDriftError> {
        if h.len() != self.n() {
            return Err(invalid("information row", format!("{} entries for {} states", h.len(), self.n())));
        }
        if !(var.is_finite() && var > 0.0) || !z.is_finite() || h.iter().any(|v| !v.is_finite()) {
            return Err(AzimuthDriftError::NonFinite { what: "information row, its value or its variance (> 0)".into() });
        }
        let w = 1.0 / var.sqrt();
        self.pending.extend(h.iter().zip(&self.scale).map(|(v, d)| v * d * w));
        self.pending.push(z * w);
        self.rows += 1;
        if self.pending.len() >= BATCH * (self.n() + 1) {
            self.fold();
        }
        Ok(())
    }

    /// Adds all of another accumulator's information (same scale).
    pub fn merge(&mut self, other: &Information) -> Result<(), AzimuthDriftError> {
        if other.scale != self.scale {
            return Err(invalid("information merge", "the two accumulators have different scales".into()));
        }
        let mut o = other.clone();
        o.fold();
        for i in 0..=self.n() {
            self.pending.extend(o.r.row(i).iter());
        }
        self.rows += other.rows;
        self.fold();
        Ok(())
    }

    fn fold(&mut self) {
        let n1 = self.n() + 1;
        let p = self.pending.len() / n1;
        if p == 0 {
            return;
        }
        let mut m = DMatrix::zeros(n1 + p, n1);
        m.view_mut((0, 0), (n1, n1)).copy_from(&self.r);
        for i in 0..p {
            for j in 0..n1 {
                m[(n1 + i, j)] = self.pending[i * n1 + j];
            }
        }
        self.r = m.qr().r();
        self.pending.clear();
    }

    /// R of the scaled state (n×n).
    fn r_nn(&self) -> DMatrix<f64> {
        let n = self.n();
        self.r.view((0, 0), (n, n)).into_owned()
    }

    /// J in raw units.
    pub fn matrix(&mut self) -> DMatrix<f64> {
        self.fold();
        let r = self.r_nn();
        let rtr = r.transpose() * &r;
        DMatrix::from_fn(self.n(), self.n(), |i, j| rtr[(i, j)] / (self.scale[i] * self.scale[j]))
    }

    /// The unbiased bound of component `c` (see [`Marginal`]).
    pub fn marginal(&mut self, c: usize) -> Result<Marginal, AzimuthDriftError> {
        let n = self.n();
        if c >= n {
            return Err(invalid("information component", format!("{c} is not one of {n} states")));
        }
        self.fold();
        let svd = crate::linalg::svd_right("square-root information", &self.r_nn()).map_err(super::AnalysisError::from)?;
        let smax = svd.sv.first().copied().unwrap_or(0.0);
        let tol = n as f64 * f64::EPSILON * smax;
        let (mut null2, mut var, mut rank) = (0.0, 0.0, 0);
        for (i, s) in svd.sv.iter().enumerate() {
            let v = svd.v[(c, i)];
            if *s > tol && *s > 0.0 {
                rank += 1;
                var += v * v / (s * s);
            } else {
                null2 += v * v;
            }
        }
        let null_share = null2.sqrt();
        if null_share > NULL_SHARE_TOL || rank == 0 {
            return Ok(Marginal { rank, null_share, information: 0.0, sigma: f64::INFINITY });
        }
        let var = var * self.scale[c] * self.scale[c];
        Ok(Marginal { rank, null_share, information: 1.0 / var, sigma: var.sqrt() })
    }

    /// The Bayesian bound of component `c`: √[(P₀⁻¹ + J)⁻¹]_cc with P₀ = diag(prior_sd²).
    pub fn posterior_sigma(&mut self, prior_sd: &[f64], c: usize) -> Result<f64, AzimuthDriftError> {
        Ok(self.posterior(prior_sd, c)?.1)
    }

    /// The posterior mean (prior mean 0, P₀ = diag(prior_sd²); what a Kalman filter with Q = 0
    /// estimates) and σ of component `c`.
    pub fn posterior(&mut self, prior_sd: &[f64], c: usize) -> Result<(f64, f64), AzimuthDriftError> {
        let n = self.n();
        if c >= n || prior_sd.len() != n || prior_sd.iter().any(|p| !(p.is_finite() && *p > 0.0)) {
            return Err(invalid("posterior", format!("component {c}, prior σ {prior_sd:?} for {n} states (finite, > 0)")));
        }
        self.fold();
        let mut m = DMatrix::zeros(2 * n + 1, n + 1);
        for j in 0..n {
            m[(j, j)] = self.scale[j] / prior_sd[j];
        }
        m.view_mut((n, 0), (n + 1, n + 1)).copy_from(&self.r);
        let rp = m.qr().r();
        let rnn = rp.view((0, 0), (n, n)).into_owned();
        let b = rp.view((0, n), (n, 1)).into_owned();
        let mut e = DVector::zeros(n);
        e[c] = 1.0;
        let y = rnn.transpose().solve_lower_triangular(&e).ok_or_else(|| invalid("posterior", "singular prior".into()))?;
        let x = rnn.solve_upper_triangular(&b).ok_or_else(|| invalid("posterior", "singular prior".into()))?;
        let var = y.norm_squared() * self.scale[c] * self.scale[c];
        let mean = x[(c, 0)] * self.scale[c];
        if !(var.is_finite() && mean.is_finite()) {
            return Err(AzimuthDriftError::NonFinite { what: "posterior mean or variance".into() });
        }
        Ok((mean, var.sqrt()))
    }

    /// The least-squares (unbiased, no prior) estimate of component `c` when it is estimable
    /// ([`Marginal`]), else `None`.
    pub fn unbiased_estimate(&mut self, c: usize) -> Result<Option<f64>, AzimuthDriftError> {
        if self.marginal(c)?.information == 0.0 {
            return Ok(None);
        }
        let n = self.n();
        let r = self.r_nn();
        let b = self.r.view((0, n), (n, 1)).into_owned();
        let p = crate::linalg::pinv("square-root information", &r, n as f64 * f64::EPSILON).map_err(super::AnalysisError::from)?;
        let x = p * b;
        Ok(Some(x[(c, 0)] * self.scale[c]))
    }
}

/// Earliest time from which every value of the time-ordered `series` (t, σ) is ≤ `target`, to
/// its end; `None` if the last one is above it.
pub fn time_to(series: &[(f64, f64)], target: f64) -> Option<f64> {
    let mut start = None;
    for &(t, v) in series {
        if v <= target {
            start.get_or_insert(t);
        } else {
            start = None;
        }
    }
    start
}

// ---------------------------------------------------------------------------------------------
// the §4.7 samples and blocks against the flight's initial state

/// Transition over the 8 INS states and δφ.
pub type Phi9 = SMatrix<f64, EXT_STATES, EXT_STATES>;

fn ext_of(s: &DriftSample) -> Result<&super::azimuth_drift::ExtSample, AzimuthDriftError> {
    s.ext.as_ref().ok_or_else(|| invalid("drift sample", "has no extended rows (SamplerConfig::extended = false)".into()))
}

/// Φ₉(t_start, t_start of the first) of every sample of a consecutive series.
pub fn origin_transitions(samples: &[DriftSample]) -> Result<Vec<Phi9>, AzimuthDriftError> {
    let mut phi = Phi9::identity();
    let mut out = Vec::with_capacity(samples.len());
    for s in samples {
        out.push(phi);
        let t = &ext_of(s)?.transition;
        phi = Phi9::from_fn(|i, j| t[i][j]) * phi;
    }
    Ok(out)
}

/// A row over the 9 states at some time t, with the DISS scale factor's coefficient, taken to
/// another time through `phi` = Φ₉(t, t_ref): `[row·Φ, k]` over the [`INFO_STATES`] unknowns.
pub fn row_at(row: &[f64; EXT_STATES], k: f64, phi: &Phi9) -> [f64; INFO_STATES] {
    let mut out = [0.0; INFO_STATES];
    for (j, o) in out.iter_mut().take(EXT_STATES).enumerate() {
        *o = (0..EXT_STATES).map(|l| row[l] * phi[(l, j)]).sum();
    }
    out[K_STATE] = k;
    out
}

/// One measured term: the row over the unknowns, the value, its noise variance.
pub type Term = ([f64; INFO_STATES], f64, f64);

/// The sample's two differences (along, across) as terms at the reference time of `phi` =
/// Φ₉(t_start, t_ref); none when the period had no DISS sample.
pub fn sample_terms(s: &DriftSample, phi: &Phi9) -> Result<Vec<Term>, AzimuthDriftError> {
    let e = ext_of(s)?;
    if s.diss_samples == 0 || !(s.var_along > 0.0 && s.var_cross > 0.0) {
        return Ok(Vec::new());
    }
    Ok(vec![(row_at(&e.row_along, s.k_along, phi), s.z_along, s.var_along), (row_at(&e.row_cross, s.k_cross, phi), s.z_cross, s.var_cross)])
}

/// The 7 terms of a block ([`TERMS`] order) over the unknowns at the reference time of `phi` =
/// Φ₉(t of the block's first sample, t_ref) (the identity: at the block's first sample).
pub fn block_terms(chunk: &[DriftSample], phi: &Phi9) -> Result<Vec<Term>, AzimuthDriftError> {
    if chunk.len() != BLOCK_SAMPLES {
        return Err(invalid("block", format!("needs exactly {BLOCK_SAMPLES} samples, got {}", chunk.len())));
    }
    let mut within = vec![*phi];
    for s in chunk {
        let t = &ext_of(s)?.transition;
        let next = Phi9::from_fn(|i, j| t[i][j]) * within[within.len() - 1];
        within.push(next);
    }
    TERMS
        .iter()
        .map(|term| {
            let m = (term.offset - ESTIMATE_OFFSET) as usize;
            let s = &chunk[m];
            let e = ext_of(s)?;
            Ok(match term.axis {
                Axis::Along => (row_at(&e.row_along, s.k_along, &within[m]), s.z_along, s.var_along),
                Axis::Cross => (row_at(&e.row_cross, s.k_cross, &within[m]), s.z_cross, s.var_cross),
            })
        })
        .collect()
}

/// One block on its own: what its 7 numbers can tell about εz with the other unknowns free
/// (the §4.7 structure estimates εz from each block alone).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct BlockAlone {
    /// The unbiased bound of εz from this block (information 0 when εz is not estimable).
    pub marginal: Marginal,
    /// The Bayesian σ of εz from this block and the prior (what the block adds to the prior),
    /// rad/s; with noise-free samples it tends to d_εz times the εz share of the null space.
    pub posterior_sigma: f64,
}

/// [`BlockAlone`] of one block (its 5 samples).
pub fn block_alone(chunk: &[DriftSample], prior_sd: &[f64; INFO_STATES]) -> Result<BlockAlone, AzimuthDriftError> {
    let mut info = Information::new(prior_sd)?;
    for (h, z, v) in block_terms(chunk, &Phi9::identity())? {
        info.add_measured(&h, z, v)?;
    }
    Ok(BlockAlone { marginal: info.marginal(EZ)?, posterior_sigma: info.posterior_sigma(prior_sd, EZ)? })
}

/// The exact error of the §4.7 estimate averaged over blocks: each block's S⁺ value
/// `y_b = a_b·z_b` (the 8-state least-squares row of `model_coefficients`) weighted by
/// 1/(r*_b + bias_b) together with the prior (ε̂z = 0, variance d²_εz): the `DriftFilter` with
/// μ = 0 and q = 0. With x₀ ~ N(0, diag(prior_sd²)), the error `ε̂z − εz = g·x₀ + Σ w_b a_b·v_b`
/// has mean square `Σ_j (g_j σ_j)² + Σ w_b² r*_b`, where `g = Σ w_b a_b S_b − e_εz` and S_b are the
/// block's true rows over the [`INFO_STATES`] unknowns at t = 0 (the along-track terms see kV and
/// every term sees δφ, which the 8-state a_b does not model). It also keeps the estimate itself.
#[derive(Clone, Debug)]
pub struct AveragedS47 {
    prior_sd: [f64; INFO_STATES],
    nominal8: [f64; STATES],
    g_num: [f64; INFO_STATES],
    weight: f64,
    noise_num: f64,
    value_num: f64,
    blocks: usize,
}

impl AveragedS47 {
    pub fn new(prior_sd: [f64; INFO_STATES], nominal8: [f64; STATES]) -> Result<Self, AzimuthDriftError> {
        if prior_sd.iter().chain(&nominal8).any(|p| !(p.is_finite() && *p > 0.0)) {
            return Err(invalid("averaged §4.7 error", "prior σ and nominal magnitudes must be finite and > 0".into()));
        }
        Ok(AveragedS47 {
            weight: 1.0 / (prior_sd[EZ] * prior_sd[EZ]),
            prior_sd,
            nominal8,
            g_num: [0.0; INFO_STATES],
            noise_num: 0.0,
            value_num: 0.0,
            blocks: 0,
        })
    }

    /// One more block (its 5 samples), `phi` = Φ₉(t of its first sample, 0).
    pub fn add(&mut self, chunk: &[DriftSample], phi: &Phi9) -> Result<(), AzimuthDriftError> {
        let b = stack_block(chunk)?;
        let m = model_coefficients(&b, &self.nominal8)?;
        let v = m.degree.r_star + m.degree.bias_var;
        if !(v.is_finite() && v > 0.0) {
            return Err(AzimuthDriftError::NonFinite { what: "block variance r* + bias".into() });
        }
        let w = 1.0 / v;
        for (t, (h, _, _)) in block_terms(chunk, phi)?.iter().enumerate() {
            for j in 0..INFO_STATES {
                self.g_num[j] += w * m.a[t] * h[j];
            }
        }
        self.value_num += w * m.a.iter().zip(&b.z).map(|(a, z)| a * z).sum::<f64>();
        self.noise_num += w * w * m.degree.r_star;
        self.weight += w;
        self.blocks += 1;
        Ok(())
    }

    pub fn blocks(&self) -> usize {
        self.blocks
    }

    /// The averaged estimate so far, rad/s.
    pub fn estimate(&self) -> f64 {
        self.value_num / self.weight
    }

    /// RMS error of the averaged estimate after the blocks so far, rad/s.
    pub fn rms_error(&self) -> f64 {
        let bias: f64 = (0..INFO_STATES)
            .map(|j| {
                let g = self.g_num[j] / self.weight - if j == EZ { 1.0 } else { 0.0 };
                (g * self.prior_sd[j]).powi(2)
            })
            .sum();
        (bias + self.noise_num / (self.weight * self.weight)).sqrt()
    }
}
