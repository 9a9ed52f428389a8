//! Jazwinski's adaptive filter (3.1.33)–(3.1.41), single step or windowed (DIGEST §6.3, §16 V3).
//!
//! Process noise `Q = q·Q_s` with a known shape `Q_s` and an unknown scale q; R known. Maximum
//! likelihood of the innovation γ = z − HΦx̂ (independent of q) gives, per step,
//! `q̂_k = (γ² − HΦPΦᵀHᵀ − R)/(H G Q_s Gᵀ Hᵀ)` (3.1.40) clipped at 0 (3.1.41), and
//! `P⁻ = ΦPΦᵀ + q̂·G Q_s Gᵀ`. The windowed form averages the per-step values over the last N steps
//! before clipping (unbiased for a q constant over the window). Vector measurements use the trace
//! form `(γᵀγ − tr HΦPΦᵀHᵀ − tr R)/tr(H G Q_s Gᵀ Hᵀ)` per step (DIGEST V3), which is the scalar
//! formula for M = 1.

use super::{GainBranch, NoiseAdapter, NoiseKnowledge, PriorContext, ProcessNoise};
use nalgebra::SMatrix;
use std::collections::VecDeque;

#[derive(Clone, Debug, PartialEq)]
pub struct Jazwinski<const W: usize> {
    q_shape: SMatrix<f64, W, W>,
    /// Diagonal of the shape, found once (G Q_s Gᵀ is formed every step).
    q_shape_diag: Option<[f64; W]>,
    capacity: usize,
    samples: VecDeque<f64>,
    q_last: f64,
}

impl<const W: usize> Jazwinski<W> {
    /// `q_shape`: PSD W×W (checked by the caller's config validation); `capacity`: largest window.
    pub fn new(q_shape: SMatrix<f64, W, W>, capacity: usize) -> Self {
        Jazwinski {
            q_shape,
            q_shape_diag: super::kalman::diagonal_of(&q_shape),
            capacity: capacity.max(1),
            samples: VecDeque::new(),
            q_last: 0.0,
        }
    }
    pub fn q_hat(&self) -> f64 {
        self.q_last
    }

    fn gqgt<const N: usize>(&self, g: &SMatrix<f64, N, W>) -> SMatrix<f64, N, N> {
        super::kalman::gqgt(g, &self.q_shape, self.q_shape_diag.as_ref())
    }
}

/// The new per-step sample (None when the noise does not reach the measurement) and q̂.
pub struct JazPending {
    sample: Option<f64>,
    q_hat: f64,
}

impl<const N: usize, const W: usize, const M: usize> NoiseAdapter<N, W, M> for Jazwinski<W> {
    type Pending = JazPending;
    fn knowledge(&self) -> NoiseKnowledge {
        NoiseKnowledge { knows_q: false, knows_r: true }
    }
    fn params(&self) -> serde_json::Value {
        serde_json::json!({ "q_shape_diag": (0..W).map(|i| self.q_shape[(i, i)]).collect::<Vec<_>>(), "capacity": self.capacity, "vector_form": "trace" })
    }
    fn process_noise_predict_only(&self, _t_s: f64, g: &SMatrix<f64, N, W>) -> SMatrix<f64, N, N> {
        self.gqgt(g) * self.q_last
    }
    fn process_noise(&self, ctx: &PriorContext<N, W, M>) -> (ProcessNoise<N>, JazPending) {
        let gqg = self.gqgt(ctx.g);
        let den = (ctx.h * gqg * ctx.h.transpose()).trace();
        let sample = if den > 0.0 && den.is_finite() {
            let hph = (ctx.h * ctx.phi_p_phit * ctx.h.transpose()).trace();
            let s = (ctx.innovation.norm_squared() - hph - ctx.r_nominal.trace()) / den;
            s.is_finite().then_some(s)
        } else {
            None
        };
        let take = ctx.window.min(self.capacity);
        let q_hat = match sample {
            Some(s) => {
                let prev = take.saturating_sub(1).min(self.samples.len());
                let sum: f64 = self.samples.iter().rev().take(prev).sum::<f64>() + s;
                (sum / (prev + 1) as f64).max(0.0)
            }
            None => self.q_last,
        };
        (ProcessNoise { qd: gqg * q_hat, q_hat: Some(q_hat) }, JazPending { sample, q_hat })
    }
    fn measurement_noise(
        &self,
        _: &JazPending,
        _hph: &SMatrix<f64, M, M>,
        r_nominal: &SMatrix<f64, M, M>,
    ) -> (SMatrix<f64, M, M>, Option<GainBranch>) {
        (*r_nominal, None)
    }
    fn commit(&mut self, pending: JazPending, gain: Option<&SMatrix<f64, N, M>>, _: Option<GainBranch>) {
        if gain.is_none() {
            return; // a gated outlier must not inflate q̂
        }
        if let Some(s) = pending.sample {
            if self.samples.len() == self.capacity {
                self.samples.pop_front();
            }
            self.samples.push_back(s);
        }
        self.q_last = pending.q_hat;
    }
}
