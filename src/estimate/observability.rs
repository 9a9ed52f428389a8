//! The observability degree the node publishes live: per state, how much the aiding measurements
//! of the recent past (a fading window) tell about it, on a 0–1 scale.
//!
//! Definition (a windowed, covariance-based degree in the sense of Ham & Brown): the information
//! the measurements carry about the state *now*, with fading memory,
//!
//! ```text
//! I_k = α · Φ_k⁻ᵀ I_{k−1} Φ_k⁻¹ + H_kᵀ R_k⁻¹ H_k,      α = exp(−Δt / τ)
//! ```
//!
//! is combined with the prior `P₀` (the configured initial uncertainties) into the covariance the
//! window alone would leave, `P_w = (P₀⁻¹ + I_k)⁻¹`, and the degree of state i is
//! `d_i = 1 − P_w,ii / P₀,ii`. 0: the window says nothing about state i; → 1: it is pinned down.
//! Dividing by `P₀` makes the number unit-free and comparable across states (DIGEST V9/V10).
//! Process noise is left out on purpose: the degree measures what the geometry of the motion and
//! the measurements make observable, not how fast the state wanders. With velocity aiding only,
//! the azimuth error ψ enters the velocity errors through the horizontal acceleration
//! (δV̇ ∋ ∓a·ψ), so its degree rises in turns and fades (with τ) in level flight.
//!
//! The forgetting is what makes it a *current* degree; the pipeline's `observability_window_s` is
//! τ. Cost per update: two 10×10 products, one transition of −A·dt, one 10×10 Cholesky.
//!
//! It sits with the estimators rather than in `analysis` because it runs on the hot path: the aids
//! and the pipeline update it with every fused measurement.

use nalgebra::{SMatrix, SVector};

/// Fading-memory information about the current state, and the degrees from it.
#[derive(Clone, Debug)]
pub struct LiveObservability<const N: usize> {
    info: SMatrix<f64, N, N>,
    p0_inv: SVector<f64, N>,
    tau_s: f64,
}

impl<const N: usize> LiveObservability<N> {
    /// `p0_diag`: the prior variances (must be > 0 and finite; a non-positive one is treated as
    /// "unknown" with variance 1). `tau_s`: the fading time constant, s (> 0).
    pub fn new(p0_diag: &SVector<f64, N>, tau_s: f64) -> Self {
        let p0_inv = p0_diag.map(|v| if v.is_finite() && v > 0.0 { 1.0 / v } else { 1.0 });
        LiveObservability { info: SMatrix::zeros(), p0_inv, tau_s }
    }

    /// Move the information to the next update time: `phi_inv` = Φ⁻¹ over `dt_s` (from the model as
    /// `e^(−A·dt)`, so nothing is inverted numerically).
    pub fn propagate(&mut self, phi_inv: &SMatrix<f64, N, N>, dt_s: f64) {
        let alpha = if dt_s > 0.0 && self.tau_s > 0.0 { (-dt_s / self.tau_s).exp() } else { 1.0 };
        let moved = phi_inv.transpose() * self.info * phi_inv;
        if moved.iter().all(|v| v.is_finite()) {
            self.info = moved * alpha;
            // keep it exactly symmetric against rounding drift
            self.info = (self.info + self.info.transpose()) * 0.5;
        }
    }

    /// Add one measurement `z = Hx + v`, `v ~ N(0, R)`; a singular or non-finite R adds nothing.
    pub fn add<const M: usize>(&mut self, h: &SMatrix<f64, M, N>, r: &SMatrix<f64, M, M>) {
        if let Some(r_inv) = r.cholesky().map(|c| c.inverse()) {
            let add = h.transpose() * r_inv * h;
            if add.iter().all(|v| v.is_finite()) {
                self.info += add;
            }
        }
    }

    /// `d_i = 1 − P_w,ii / P₀,ii` per state, in [0, 1].
    pub fn degrees(&self) -> [f64; N] {
        let a = SMatrix::<f64, N, N>::from_diagonal(&self.p0_inv) + self.info;
        match a.cholesky() {
            Some(c) => {
                let pw = c.inverse();
                std::array::from_fn(|i| (1.0 - pw[(i, i)] * self.p0_inv[i]).clamp(0.0, 1.0))
            }
            None => [0.0; N],
        }
    }

    /// Forget everything (a restart).
    pub fn clear(&mut self) {
        self.info = SMatrix::zeros();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_directly_measured_state_approaches_one_an_unmeasured_one_stays_zero() {
        let mut lo = LiveObservability::<2>::new(&SVector::<f64, 2>::new(1.0, 1.0), 1e9);
        let h = SMatrix::<f64, 1, 2>::new(1.0, 0.0);
        let r = SMatrix::<f64, 1, 1>::new(0.01);
        lo.add(&h, &r);
        let d = lo.degrees();
        // closed form: P_w = 1/(1 + 100) → d = 100/101
        assert!((d[0] - 100.0 / 101.0).abs() < 1e-12, "{d:?}");
        assert_eq!(d[1], 0.0);
    }

    #[test]
    fn dynamics_carry_information_to_coupled_states_and_forgetting_fades_it() {
        // x1' = x2 (position from velocity): measuring x1 twice, dt apart, reveals x2
        let dt = 1.0;
        let phi_inv = SMatrix::<f64, 2, 2>::new(1.0, -dt, 0.0, 1.0);
        let h = SMatrix::<f64, 1, 2>::new(1.0, 0.0);
        let r = SMatrix::<f64, 1, 1>::new(0.01);
        let mut lo = LiveObservability::<2>::new(&SVector::<f64, 2>::new(1.0, 1.0), 1e9);
        lo.add(&h, &r);
        lo.propagate(&phi_inv, dt);
        lo.add(&h, &r);
        let d = lo.degrees();
        assert!(d[1] > 0.9, "velocity seen through two positions: {d:?}");
        let mut fading = LiveObservability::<2>::new(&SVector::<f64, 2>::new(1.0, 1.0), 5.0);
        fading.add(&h, &r);
        fading.propagate(&phi_inv, dt);
        fading.add(&h, &r);
        let d0 = fading.degrees()[1];
        for _ in 0..60 {
            fading.propagate(&SMatrix::identity(), dt);
        }
        assert!(fading.degrees()[1] < 0.1 * d0, "τ = 5 s, 60 s later: {} vs {d0}", fading.degrees()[1]);
    }

    #[test]
    fn garbage_adds_nothing_and_never_panics() {
        let mut lo = LiveObservability::<2>::new(&SVector::<f64, 2>::new(f64::NAN, -1.0), 10.0);
        lo.add(&SMatrix::<f64, 1, 2>::new(f64::NAN, 1.0), &SMatrix::<f64, 1, 1>::new(1.0));
        lo.add(&SMatrix::<f64, 1, 2>::new(1.0, 1.0), &SMatrix::<f64, 1, 1>::new(-1.0));
        lo.propagate(&SMatrix::<f64, 2, 2>::from_element(f64::INFINITY), 1.0);
        let d = lo.degrees();
        assert!(d.iter().all(|v| v.is_finite() && (0.0..=1.0).contains(v)), "{d:?}");
    }
}
