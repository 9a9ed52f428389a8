//! Jazwinski's adaptive filter (3.1.33)–(3.1.41), single step or windowed (DIGEST §6.3, §16 V3).
//!
//! Process noise `Q = q·Q_s` with a known shape `Q_s` and an unknown scale q; R known. Maximum
//! likelihood of the innovation γ = z − HΦx̂ (independent of q) gives, per step,
//! `q̂_k = (γ² − HΦPΦᵀHᵀ − R)/(H G Q_s Gᵀ Hᵀ)` (3.1.40) clipped at 0 (3.1.41), and
//! `P⁻ = ΦPΦᵀ + q̂·G Q_s Gᵀ`. Vector measurements use the trace form
//! `(γᵀγ − tr HΦPΦᵀHᵀ − tr R)/tr(H G Q_s Gᵀ Hᵀ)` per step (DIGEST V3), which is the scalar formula
//! for M = 1.
//!
//! How the window's samples become q̂ ([`ScaleRule`]):
//! - `literal`: their mean, clipped at 0 — the printed estimator, unbiased for a q constant over
//!   the window. A sample's standard deviation is `√2·tr S/tr(HGQ_sGᵀHᵀ)`; when one step's process
//!   noise is invisible against R (20 Hz DISS: the ratio is ~1e6) the mean is noise, and clipping
//!   that noise at 0 makes q̂ zero most of the time with spikes of 1e13 — each spike inflating the
//!   drift and tilt states, which the measurement does not see directly, far beyond their σ.
//! - `thresholded`: the window's innovation excess over what the configured scale predicts,
//!   `x = Σ(γᵀγ − tr S₀) − prior·Σ tr(HGQ_sGᵀHᵀ)` (S₀ = HΦPΦᵀHᵀ + R), counts only beyond
//!   `threshold_sigma` of its own standard deviation `√(Σ 2 tr S²)` (Gaussian γ, S at the prior
//!   scale): `q̂ = prior + sign(x)·max(|x| − t, 0)/Σ tr(HGQ_sGᵀHᵀ)`, clipped at 0. The configured Q
//!   is the model's own statement of its noise; the innovations move q̂ from it only where they
//!   are significantly larger or smaller than it predicts. While the overload window is shortened
//!   (a manoeuvre seen in GNSS velocity) the threshold is `manoeuvre_threshold_sigma` (default 0):
//!   the manoeuvre is itself the evidence. With a threshold of 0 this is the literal estimate with
//!   the samples weighted by their denominators.

use super::{GainBranch, NoiseAdapter, NoiseKnowledge, PriorContext, ProcessNoise};
use crate::config::ConfigError;
use nalgebra::SMatrix;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// How the window's per-step samples make q̂.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ScaleRule {
    /// (3.1.40)–(3.1.41) as printed: the mean, clipped at 0.
    Literal,
    /// The configured scale, moved only by a significant innovation excess (the module docs).
    Thresholded,
}

/// q̂'s rule and prior (`filter.jazwinski.scale`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScaleConfig {
    /// `thresholded` (default: stays meaningful when one step's process noise is invisible
    /// against R) or `literal` (the printed mean).
    pub rule: ScaleRule,
    /// The scale the innovations move q̂ from, dimensionless (× the configured Q). Default 1:
    /// the configured Q. `thresholded` only.
    pub prior: f64,
    /// How many standard deviations of its own the window's innovation excess must exceed before
    /// it moves q̂ (≥ 0). Default 4. `thresholded` only.
    pub threshold_sigma: f64,
    /// The same while the overload window is shortened (a manoeuvre seen in GNSS velocity), ≥ 0.
    /// Default 0: the manoeuvre itself is the evidence. `thresholded` only.
    pub manoeuvre_threshold_sigma: f64,
}

impl Default for ScaleConfig {
    fn default() -> Self {
        ScaleConfig { rule: ScaleRule::Thresholded, prior: 1.0, threshold_sigma: 4.0, manoeuvre_threshold_sigma: 0.0 }
    }
}

impl ScaleConfig {
    /// The printed estimator (the evaluation's reproductions of the reference).
    pub const LITERAL: ScaleConfig =
        ScaleConfig { rule: ScaleRule::Literal, prior: 1.0, threshold_sigma: 3.0, manoeuvre_threshold_sigma: 0.0 };

    /// `prefix`: the key path of this group (`filter.jazwinski.scale`).
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        if !(self.prior.is_finite() && self.prior >= 0.0) {
            return Err(ConfigError::new(format!("{prefix}.prior"), "must be finite and ≥ 0"));
        }
        for (key, v) in [("threshold_sigma", self.threshold_sigma), ("manoeuvre_threshold_sigma", self.manoeuvre_threshold_sigma)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ConfigError::new(format!("{prefix}.{key}"), "must be finite and ≥ 0"));
            }
        }
        Ok(())
    }
}

/// One step: the innovation excess `γᵀγ − tr S₀`, the noise it sees `tr(HGQ_sGᵀHᵀ)`, and the
/// excess's variance at the prior scale.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Sample {
    excess: f64,
    seen: f64,
    var: f64,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Jazwinski<const W: usize> {
    q_shape: SMatrix<f64, W, W>,
    /// Diagonal of the shape, found once (G Q_s Gᵀ is formed every step).
    q_shape_diag: Option<[f64; W]>,
    scale: ScaleConfig,
    capacity: usize,
    samples: VecDeque<Sample>,
    q_last: f64,
}

impl<const W: usize> Jazwinski<W> {
    /// `q_shape`: PSD W×W (checked by the caller's config validation); `capacity`: largest
    /// window (a shorter window in force is the overload's manoeuvre); `scale`: validated.
    pub fn new(q_shape: SMatrix<f64, W, W>, capacity: usize, scale: ScaleConfig) -> Self {
        let q_last = match scale.rule {
            ScaleRule::Literal => 0.0,
            ScaleRule::Thresholded => scale.prior,
        };
        Jazwinski {
            q_shape,
            q_shape_diag: super::kalman::diagonal_of(&q_shape),
            scale,
            capacity: capacity.max(1),
            samples: VecDeque::new(),
            q_last,
        }
    }
    pub fn q_hat(&self) -> f64 {
        self.q_last
    }

    fn gqgt<const N: usize>(&self, g: &SMatrix<f64, N, W>) -> SMatrix<f64, N, N> {
        super::kalman::gqgt(g, &self.q_shape, self.q_shape_diag.as_ref())
    }

    /// q̂ from the window's last `take − 1` samples and `current`.
    fn combine(&self, current: Sample, take: usize) -> f64 {
        let prev = take.saturating_sub(1).min(self.samples.len());
        let window = self.samples.iter().rev().take(prev).chain(std::iter::once(&current));
        let q = match self.scale.rule {
            ScaleRule::Literal => window.map(|s| s.excess / s.seen).sum::<f64>() / (prev + 1) as f64,
            ScaleRule::Thresholded => {
                let (excess, seen, var) = window.fold((0.0, 0.0, 0.0), |a, s| (a.0 + s.excess, a.1 + s.seen, a.2 + s.var));
                let x = excess - self.scale.prior * seen;
                let beyond = (x.abs() - self.threshold_sigma(take) * var.sqrt()).max(0.0);
                self.scale.prior + beyond.copysign(x) / seen
            }
        };
        q.max(0.0)
    }

    /// The significance asked of the innovations: lower while the overload has shortened the
    /// window, since the GNSS-seen manoeuvre is a second witness of a larger process noise.
    fn threshold_sigma(&self, take: usize) -> f64 {
        if take < self.capacity {
            self.scale.manoeuvre_threshold_sigma
        } else {
            self.scale.threshold_sigma
        }
    }
}

/// The new per-step sample (None when the noise does not reach the measurement) and q̂.
pub struct JazPending {
    sample: Option<Sample>,
    q_hat: f64,
}

impl<const N: usize, const W: usize, const M: usize> NoiseAdapter<N, W, M> for Jazwinski<W> {
    type Pending = JazPending;
    fn knowledge(&self) -> NoiseKnowledge {
        NoiseKnowledge { knows_q: false, knows_r: true }
    }
    fn params(&self) -> serde_json::Value {
        serde_json::json!({
            "q_shape_diag": (0..W).map(|i| self.q_shape[(i, i)]).collect::<Vec<_>>(),
            "capacity": self.capacity,
            "vector_form": "trace",
            "scale": self.scale,
        })
    }
    fn process_noise_predict_only(&self, _t_s: f64, g: &SMatrix<f64, N, W>) -> SMatrix<f64, N, N> {
        self.gqgt(g) * self.q_last
    }
    fn process_noise(&self, ctx: &PriorContext<N, W, M>) -> (ProcessNoise<N>, JazPending) {
        let gqg = self.gqgt(ctx.g);
        let seen_m = ctx.h * gqg * ctx.h.transpose();
        let seen = seen_m.trace();
        let sample = if seen > 0.0 && seen.is_finite() {
            let s0 = ctx.h * ctx.phi_p_phit * ctx.h.transpose() + ctx.r_nominal;
            let excess = ctx.innovation.norm_squared() - s0.trace();
            // var(γᵀγ) = 2 tr S² for a Gaussian γ with covariance S (at the prior scale)
            let s = s0 + seen_m * self.scale.prior;
            let var = 2.0 * (s * s).trace();
            (excess.is_finite() && (excess / seen).is_finite() && var.is_finite()).then_some(Sample { excess, seen, var })
        } else {
            None
        };
        let take = ctx.window.min(self.capacity);
        let q_hat = match sample {
            Some(s) => self.combine(s, take),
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

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{SMatrix, SVector};

    /// One scalar step: P (ΦPΦᵀ), G (so HGQ_sGᵀHᵀ = G² with Q_s = H = 1), R; returns q̂.
    fn step(adapter: &mut Jazwinski<1>, innovation: f64, p: f64, g: f64, r: f64, window: usize) -> f64 {
        let phi_p_phit = SMatrix::<f64, 1, 1>::new(p);
        let g = SMatrix::<f64, 1, 1>::new(g);
        let h = SMatrix::<f64, 1, 1>::new(1.0);
        let innovation = SVector::<f64, 1>::new(innovation);
        let r = SMatrix::<f64, 1, 1>::new(r);
        let ctx = PriorContext { t_s: 0.0, phi_p_phit: &phi_p_phit, g: &g, h: &h, innovation: &innovation, r_nominal: &r, window };
        let (noise, pending) = NoiseAdapter::<1, 1, 1>::process_noise(adapter, &ctx);
        let q = noise.q_hat.unwrap();
        NoiseAdapter::<1, 1, 1>::commit(adapter, pending, Some(&SMatrix::<f64, 1, 1>::new(0.5)), None);
        q
    }

    fn jaz(scale: ScaleConfig) -> Jazwinski<1> {
        jaz_capacity(scale, 50)
    }

    fn jaz_capacity(scale: ScaleConfig, capacity: usize) -> Jazwinski<1> {
        Jazwinski::<1>::new(SMatrix::<f64, 1, 1>::new(1.0), capacity, scale)
    }

    #[test]
    fn literal_scale_is_the_clipped_window_mean_of_3_1_40() {
        let mut j = jaz(ScaleConfig::LITERAL);
        let g = 0.5f64.sqrt(); // HGQGᵀHᵀ = 0.5; HΦPΦᵀHᵀ = 1, R = 1
        assert!((step(&mut j, 2.0, 1.0, g, 1.0, 50) - 4.0).abs() < 1e-12); // (4 − 2)/0.5
        assert!(step(&mut j, 0.0, 1.0, g, 1.0, 50).abs() < 1e-12); // mean(4, −4) = 0
        assert!((step(&mut j, 3.0, 1.0, g, 1.0, 50) - (4.0 - 4.0 + 14.0) / 3.0).abs() < 1e-12);
    }

    #[test]
    fn thresholded_scale_counts_only_the_excess_beyond_its_own_sigma() {
        let mut j = jaz(ScaleConfig { threshold_sigma: 2.0, ..ScaleConfig::default() });
        // S₀ = 2, seen = 0.5, S at the prior = 2.5, var = 12.5; γ² = 16: x = 14 − 0.5 = 13.5,
        // t = 2·√12.5 = 7.071…, q̂ = 1 + (13.5 − 7.071)/0.5
        let q = step(&mut j, 4.0, 1.0, 0.5f64.sqrt(), 1.0, 50);
        let expect = 1.0 + (13.5 - 2.0 * 12.5f64.sqrt()) / 0.5;
        assert!((q - expect).abs() < 1e-12, "{q} vs {expect}");
        // a second, ordinary step: the window's excess 13.5 + (2.5 − 2 − 0.5) = 13.5 against
        // t = 2·√25 = 10: q̂ = 1 + 3.5/1
        let q = step(&mut j, 2.5f64.sqrt(), 1.0, 0.5f64.sqrt(), 1.0, 50);
        assert!((q - 4.5).abs() < 1e-12, "{q}");
    }

    #[test]
    fn thresholded_scale_with_zero_threshold_is_the_denominator_weighted_literal_mean() {
        let mut t = jaz(ScaleConfig { threshold_sigma: 0.0, ..ScaleConfig::default() });
        let mut l = jaz(ScaleConfig::LITERAL);
        for (k, gamma) in [2.0, 0.3, 1.7, 2.2].into_iter().enumerate() {
            let (qt, ql) = (step(&mut t, gamma, 1.0, 0.6, 1.0, 50), step(&mut l, gamma, 1.0, 0.6, 1.0, 50));
            assert!((qt - ql).abs() < 1e-12, "step {k}: {qt} vs {ql}");
        }
    }

    /// Issue 21: where one step's process noise is 1e-8 of R, the literal q̂ is clipped noise
    /// (zero or huge); the thresholded rule stays at the configured scale.
    #[test]
    fn thresholded_scale_stays_at_the_prior_when_the_noise_is_invisible_against_r() {
        let seen = 1e-8_f64;
        let (mut lit, mut thr) = (jaz(ScaleConfig::LITERAL), jaz(ScaleConfig::default()));
        let (mut lit_q, mut thr_q) = (Vec::new(), Vec::new());
        // innovations at 1.1σ and 0.8σ of S = R = 0.01 in turn: a consistent filter
        for k in 0..200 {
            let gamma = if k % 2 == 0 { 1.1 } else { 0.8 } * 0.1;
            lit_q.push(step(&mut lit, gamma, 0.0, seen.sqrt(), 0.01, 50));
            thr_q.push(step(&mut thr, gamma, 0.0, seen.sqrt(), 0.01, 50));
        }
        assert!(lit_q.iter().any(|&q| q > 1e4) && lit_q.iter().any(|&q| q == 0.0), "{:?}", &lit_q[..4]);
        assert!(thr_q.iter().all(|&q| q == 1.0), "{:?}", &thr_q[..4]);
    }

    /// Issue 21: a burst of innovations far beyond S (a manoeuvre the model did not predict)
    /// moves the thresholded q̂ up within the short window, as the literal one does.
    #[test]
    fn thresholded_scale_follows_a_significant_burst() {
        let mut j = jaz_capacity(ScaleConfig::default(), 3);
        for _ in 0..20 {
            assert_eq!(step(&mut j, 1.0, 0.0, 1.0, 1.0, 3), 1.0); // x = −1 per step, well within the threshold
        }
        // γ² = 50 three times: x = 3·(50 − 1) − 3 = 144, t = z·√(3·2·4)
        let mut q = 0.0;
        for _ in 0..3 {
            q = step(&mut j, 50f64.sqrt(), 0.0, 1.0, 1.0, 3);
        }
        let z = ScaleConfig::default().threshold_sigma;
        assert!((q - (1.0 + (144.0 - z * 24f64.sqrt()) / 3.0)).abs() < 1e-9, "{q}");
    }

    /// Issue 21: while the overload window is shortened the manoeuvre threshold applies.
    #[test]
    fn shortened_window_takes_the_manoeuvre_threshold() {
        let scale = ScaleConfig { threshold_sigma: 3.0, manoeuvre_threshold_sigma: 0.0, ..ScaleConfig::default() };
        let (mut steady, mut manoeuvre) = (jaz_capacity(scale, 3), jaz_capacity(scale, 50));
        // γ² = 4 against S₀ = 1, seen = 1: x = 3 − 1 = 2, t = 3·√(2·4) = 8.5 in steady flight
        assert_eq!(step(&mut steady, 2.0, 0.0, 1.0, 1.0, 3), 1.0);
        assert_eq!(step(&mut manoeuvre, 2.0, 0.0, 1.0, 1.0, 3), 3.0);
    }

    #[test]
    fn scale_config_errors_name_the_key() {
        let bad = ScaleConfig { manoeuvre_threshold_sigma: f64::INFINITY, ..ScaleConfig::default() };
        assert_eq!(bad.validate("s").unwrap_err().key, "s.manoeuvre_threshold_sigma");
        let bad = ScaleConfig { threshold_sigma: -1.0, ..ScaleConfig::default() };
        assert_eq!(bad.validate("filter.jazwinski.scale").unwrap_err().key, "filter.jazwinski.scale.threshold_sigma");
        let bad = ScaleConfig { prior: f64::NAN, ..ScaleConfig::default() };
        assert_eq!(bad.validate("filter.jazwinski.scale").unwrap_err().key, "filter.jazwinski.scale.prior");
    }
}
