//! The monograph's adaptive filter, literally: (3.1.30) with (3.1.32), and with (3.1.31).
//!
//! `P⁻ = ΦPΦᵀ + K_prev Ĉ K_prevᵀ` (3.1.30), `K_prev` the previous step's gain (K₀ = 0, DIGEST
//! T23), `Ĉ` the innovation covariance estimated from the innovation sequence including the current
//! one — a growing 1/k mean (3.1.32, the seed) or a sliding window. With a known R the gain is the
//! ordinary one; with neither Q nor R the gain switch (3.1.31): branch `innovation`
//! `K = P⁻HᵀĈ⁻¹` if every `Ĉ_ii > (HP⁻Hᵀ)_ii`, else branch `prior` `K = P⁻Hᵀ(HP⁻Hᵀ)⁻¹`. Both are
//! Kalman gains with an effective `R̂ = Ĉ − HP⁻Hᵀ` or `R̂ = 0`, so the one Joseph update serves.
//!
//! What (3.1.30) injects ([`Injection`]): `whole` is the printed `K_prev Ĉ K_prevᵀ`. Ĉ estimates
//! the whole innovation covariance `HΦPΦᵀHᵀ + HQHᵀ + R`, so the injection also re-adds what P
//! already holds: when Ĉ matches that, `P⁻_{k+1} = P⁺_k + K S Kᵀ = P⁻_k` for any P (a scalar
//! random walk shows it), and P forgets its prior only through the innovations' shortfall — at
//! 20 Hz in the pipeline 2.5–4.6× Kalman's error. `excess` starts from the model's own process
//! noise `GQGᵀ` and injects on top only what the prior, that noise and R do not explain,
//! `K_prev·diag(Ĉ − Ŝ₀)₊·K_prevᵀ` with Ŝ₀ the mean of `H(ΦPΦᵀ + GQGᵀ)Hᵀ + R` over the same
//! innovations (clipped per component at 0): the model's Q while the innovations are as predicted,
//! more where they are not (a manoeuvre, a Q configured too small). The model's Q is kept because
//! a lag-0 statistic cannot see slow drift noise (it reaches the velocity only through the
//! Schuler loop, docs/estimation.md): without it the drift's σ collapses and the estimate cannot
//! follow a Markov drift.
//!
//! DIGEST §6.2 (reference check e): with (3.1.30), `HP⁻Hᵀ ≥ (HK)²Ĉ`; once the prior branch fires
//! (HK = I) it cannot leave, and the estimate latches onto the raw measurement. The branch
//! counts expose it; `GainRule::PerComponent` (T24, R̂_ii = max(Ĉ_ii − (HP⁻Hᵀ)_ii, 0)) is the same
//! rule for scalar measurements and exists for vector ones.

use super::{GainBranch, NoiseAdapter, NoiseKnowledge, PriorContext, ProcessNoise};
use nalgebra::SMatrix;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// How Ĉ remembers the innovations.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CovarianceMemory {
    /// (3.1.32): the 1/k mean of all innovations so far (the seed; forgets nothing).
    Growing,
    /// Mean of the last `window` innovations (follows the window source, so it can shrink in manoeuvres).
    Sliding,
}

/// What (3.1.30) injects as process noise (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Injection {
    /// `K_prev Ĉ K_prevᵀ` as printed.
    Whole,
    /// The model's `GQGᵀ` plus `K_prev diag(Ĉ − Ŝ₀)₊ K_prevᵀ`: the innovations' excess over
    /// the prior, that noise and R.
    Excess,
}

/// Gain rule when R is unknown.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GainRule {
    /// Known R: ordinary Kalman gain.
    KnownR,
    /// (3.1.31) as printed: the innovation branch only if every diagonal element is larger.
    Literal,
    /// DIGEST T24: per-component clipped R̂ (diagonal).
    PerComponent,
}

#[derive(Clone, Debug, PartialEq)]
pub struct MonographAdaptive<const N: usize, const W: usize, const M: usize> {
    memory: CovarianceMemory,
    rule: GainRule,
    injection: Injection,
    /// The model's process noise (`excess` only) and its diagonal, found once.
    q_model: SMatrix<f64, W, W>,
    q_model_diag: Option<[f64; W]>,
    capacity: usize,
    /// Per innovation: ννᵀ and the predicted `H(ΦPΦᵀ + GQGᵀ)Hᵀ + R` (Ŝ₀'s term).
    outer: VecDeque<(SMatrix<f64, M, M>, SMatrix<f64, M, M>)>,
    sum: (SMatrix<f64, M, M>, SMatrix<f64, M, M>),
    count: u64,
    k_prev: SMatrix<f64, N, M>,
    branches: [u64; 2],
}

impl<const N: usize, const W: usize, const M: usize> MonographAdaptive<N, W, M> {
    /// (3.1.30) as printed (`whole`). `capacity`: the largest sliding window (ignored for `Growing`).
    pub fn new(memory: CovarianceMemory, rule: GainRule, capacity: usize) -> Self {
        MonographAdaptive {
            memory,
            rule,
            injection: Injection::Whole,
            q_model: SMatrix::zeros(),
            q_model_diag: None,
            capacity: capacity.max(1),
            outer: VecDeque::new(),
            sum: (SMatrix::zeros(), SMatrix::zeros()),
            count: 0,
            k_prev: SMatrix::zeros(),
            branches: [0, 0],
        }
    }

    /// The `excess` injection over the model's process noise `q_model` (PSD, checked by the
    /// caller); meaningful with a known R only (the registry refuses it otherwise).
    pub fn with_excess_over(mut self, q_model: SMatrix<f64, W, W>) -> Self {
        self.injection = Injection::Excess;
        self.q_model = q_model;
        self.q_model_diag = super::kalman::diagonal_of(&q_model);
        self
    }

    fn model_noise(&self, g: &SMatrix<f64, N, W>) -> SMatrix<f64, N, N> {
        match self.injection {
            Injection::Whole => SMatrix::zeros(),
            Injection::Excess => super::kalman::gqgt(g, &self.q_model, self.q_model_diag.as_ref()),
        }
    }

    /// (Ĉ, Ŝ₀) over the memory, `current` included.
    fn means(&self, current: &(SMatrix<f64, M, M>, SMatrix<f64, M, M>), window: usize) -> (SMatrix<f64, M, M>, SMatrix<f64, M, M>) {
        match self.memory {
            CovarianceMemory::Growing => {
                let n = (self.count + 1) as f64;
                ((self.sum.0 + current.0) / n, (self.sum.1 + current.1) / n)
            }
            CovarianceMemory::Sliding => {
                let take = window.min(self.capacity).saturating_sub(1).min(self.outer.len());
                let mut acc = *current;
                for m in self.outer.iter().rev().take(take) {
                    acc.0 += m.0;
                    acc.1 += m.1;
                }
                let n = (take + 1) as f64;
                (acc.0 / n, acc.1 / n)
            }
        }
    }

    /// The matrix (3.1.30) carries through the previous gain.
    fn injected(&self, c_hat: &SMatrix<f64, M, M>, s0_hat: &SMatrix<f64, M, M>) -> SMatrix<f64, M, M> {
        match self.injection {
            Injection::Whole => *c_hat,
            Injection::Excess => SMatrix::from_fn(|i, j| if i == j { (c_hat[(i, i)] - s0_hat[(i, i)]).max(0.0) } else { 0.0 }),
        }
    }
}

/// Ĉ and the current outer product, carried to the commit.
pub struct SeedPending<const M: usize> {
    c_hat: SMatrix<f64, M, M>,
    outer: (SMatrix<f64, M, M>, SMatrix<f64, M, M>),
}

impl<const N: usize, const W: usize, const M: usize> NoiseAdapter<N, W, M> for MonographAdaptive<N, W, M> {
    type Pending = SeedPending<M>;
    fn knowledge(&self) -> NoiseKnowledge {
        NoiseKnowledge { knows_q: self.injection == Injection::Excess, knows_r: self.rule == GainRule::KnownR }
    }
    fn params(&self) -> serde_json::Value {
        serde_json::json!({ "memory": self.memory, "gain_rule": self.rule, "injection": self.injection, "capacity": self.capacity })
    }
    fn process_noise_predict_only(&self, _t_s: f64, g: &SMatrix<f64, N, W>) -> SMatrix<f64, N, N> {
        if self.injection == Injection::Excess {
            return self.model_noise(g); // the excess belongs to the steps that measured it
        }
        // (3.1.30) needs an innovation; without one, carry the last Ĉ through the last gain.
        if self.count == 0 {
            return SMatrix::zeros();
        }
        let (c, s0) = match self.memory {
            CovarianceMemory::Growing => (self.sum.0 / self.count as f64, self.sum.1 / self.count as f64),
            CovarianceMemory::Sliding => {
                let n = self.outer.len().max(1) as f64;
                let (c, s0) = self.outer.iter().fold((SMatrix::zeros(), SMatrix::zeros()), |a, m| (a.0 + m.0, a.1 + m.1));
                (c / n, s0 / n)
            }
        };
        self.k_prev * self.injected(&c, &s0) * self.k_prev.transpose()
    }
    fn process_noise(&self, ctx: &PriorContext<N, W, M>) -> (ProcessNoise<N>, SeedPending<M>) {
        let model = self.model_noise(ctx.g);
        let outer = (ctx.innovation * ctx.innovation.transpose(), ctx.h * (ctx.phi_p_phit + model) * ctx.h.transpose() + ctx.r_nominal);
        let (c_hat, s0_hat) = self.means(&outer, ctx.window);
        let qd = model + self.k_prev * self.injected(&c_hat, &s0_hat) * self.k_prev.transpose();
        (ProcessNoise { qd, q_hat: None }, SeedPending { c_hat, outer })
    }
    fn measurement_noise(
        &self,
        pending: &SeedPending<M>,
        hph: &SMatrix<f64, M, M>,
        r_nominal: &SMatrix<f64, M, M>,
    ) -> (SMatrix<f64, M, M>, Option<GainBranch>) {
        let c = &pending.c_hat;
        match self.rule {
            GainRule::KnownR => (*r_nominal, None),
            GainRule::Literal => {
                // For M = 1 this is the printed `Ĉ > HP⁻Hᵀ`. For M > 1 "greater" is read as a matrix
                // inequality: the innovation branch needs R̂ = Ĉ − HP⁻Hᵀ positive semi-definite (a
                // diagonal test alone accepts an indefinite R̂ and a singular S = Ĉ, e.g. the rank-1
                // Ĉ = ννᵀ of the first step, whose gain is unbounded).
                let r_hat = c - hph;
                let greater = (0..M).all(|i| c[(i, i)] > hph[(i, i)]) && (M == 1 || super::kalman::is_psd(&r_hat));
                if greater {
                    (r_hat, Some(GainBranch::Innovation))
                } else {
                    (SMatrix::zeros(), Some(GainBranch::Prior))
                }
            }
            GainRule::PerComponent => {
                let mut r = SMatrix::zeros();
                let mut any = false;
                for i in 0..M {
                    let d = c[(i, i)] - hph[(i, i)];
                    if d > 0.0 {
                        r[(i, i)] = d;
                        any = true;
                    }
                }
                (r, Some(if any { GainBranch::Innovation } else { GainBranch::Prior }))
            }
        }
    }
    fn commit(&mut self, pending: SeedPending<M>, gain: Option<&SMatrix<f64, N, M>>, branch: Option<GainBranch>) {
        let Some(k) = gain else { return };
        self.count += 1;
        match self.memory {
            CovarianceMemory::Growing => {
                self.sum.0 += pending.outer.0;
                self.sum.1 += pending.outer.1;
            }
            CovarianceMemory::Sliding => {
                if self.outer.len() == self.capacity {
                    self.outer.pop_front();
                }
                self.outer.push_back(pending.outer);
            }
        }
        self.k_prev = *k;
        match branch {
            Some(GainBranch::Innovation) => self.branches[0] += 1,
            Some(GainBranch::Prior) => self.branches[1] += 1,
            None => {}
        }
    }
    fn branch_counts(&self) -> Option<[u64; 2]> {
        (self.rule != GainRule::KnownR).then_some(self.branches)
    }
}
