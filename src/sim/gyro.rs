//! Precession angles of the platform's two-degree-of-freedom gyros (2.2.1) and the platform
//! angles reconstructed from them, first (2.2.3) and second (2.2.4) approximation.
//!
//! Gyro dynamics with DIGEST T13's sign fix (Φ₁, Φ₂, Φ₃ the platform angles relative to the
//! accompanying trihedron; δ, λ, ϑ the precession angles; J inertia about the precession axis,
//! H angular momentum, h viscous damping):
//!
//! ```text
//! J δ̈ + h δ̇ + H Φ̇₁ = H Φ̇₂ δ + H Φ̇₃ Φ₂
//! J λ̈ + h λ̇ − H Φ̇₂ = H Φ̇₁ λ − H Φ̇₃ Φ₁
//! J ϑ̈ + h ϑ̇ + H Φ̇₃ = H Φ̇₂ ϑ − H Φ̇₁ Φ₂
//! ```
//!
//! Reconstruction from zero initial conditions (the formulas live in [`crate::measure::precession`]):
//! `Φ₁⁽¹⁾ = −(Jδ̇ + hδ)/H`, `Φ₂⁽¹⁾ = (Jλ̇ + hλ)/H`, `Φ₃⁽¹⁾ = −(Jϑ̇ + hϑ)/H`, and the second
//! approximation adds the integrals of (2.2.4) (trapezoidal rule), which put the first
//! approximation back into the neglected right-hand sides.

use crate::measure::precession::{first_approximation, second_integrands};
use serde::Serialize;

/// The gyro constants (one definition, in the core: [`crate::measure::precession::GyroConstants`]).
pub use crate::measure::precession::GyroConstants as GyroParams;

/// Platform angles and their rates at one instant, rad and rad/s.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlatformMotion {
    pub angle_rad: [f64; 3],
    pub rate_rps: [f64; 3],
}

/// Precession angles with their first and second derivatives.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Precession {
    /// δ, λ, ϑ, rad.
    pub angle_rad: [f64; 3],
    pub rate_rps: [f64; 3],
    pub accel_rps2: [f64; 3],
}

/// The three gyros, integrated by RK4.
#[derive(Clone, Debug)]
pub struct PrecessionGyros {
    p: GyroParams,
    /// [δ, λ, ϑ, δ̇, λ̇, ϑ̇]
    y: [f64; 6],
    t_s: f64,
}

impl PrecessionGyros {
    pub fn new(p: GyroParams, t0_s: f64) -> Self {
        PrecessionGyros { p, y: [0.0; 6], t_s: t0_s }
    }

    fn second_derivatives(&self, y: &[f64; 6], m: &PlatformMotion) -> [f64; 3] {
        let GyroParams { inertia_kgm2: j, angular_momentum: h_big, damping: h } = self.p;
        let (phi, dphi) = (m.angle_rad, m.rate_rps);
        let (d, l, th) = (y[0], y[1], y[2]);
        let (dd, dl, dth) = (y[3], y[4], y[5]);
        [
            (h_big * dphi[1] * d + h_big * dphi[2] * phi[1] - h * dd - h_big * dphi[0]) / j,
            (h_big * dphi[0] * l - h_big * dphi[2] * phi[0] - h * dl + h_big * dphi[1]) / j,
            (h_big * dphi[1] * th - h_big * dphi[0] * phi[1] - h * dth - h_big * dphi[2]) / j,
        ]
    }

    /// Current precession angles and their derivatives under the motion `m` at this instant.
    pub fn output(&self, m: &PlatformMotion) -> Precession {
        Precession {
            angle_rad: [self.y[0], self.y[1], self.y[2]],
            rate_rps: [self.y[3], self.y[4], self.y[5]],
            accel_rps2: self.second_derivatives(&self.y, m),
        }
    }

    /// Advance by `dt_s`; `motion(t)` gives the platform motion at any time in the step.
    pub fn step(&mut self, dt_s: f64, motion: impl Fn(f64) -> PlatformMotion) {
        let t = self.t_s;
        let f = |y: &[f64; 6], m: &PlatformMotion| {
            let a = self.second_derivatives(y, m);
            [y[3], y[4], y[5], a[0], a[1], a[2]]
        };
        let add = |y: &[f64; 6], k: &[f64; 6], h: f64| std::array::from_fn::<f64, 6, _>(|i| y[i] + k[i] * h);
        let (m0, mh, m1) = (motion(t), motion(t + 0.5 * dt_s), motion(t + dt_s));
        let k1 = f(&self.y, &m0);
        let k2 = f(&add(&self.y, &k1, 0.5 * dt_s), &mh);
        let k3 = f(&add(&self.y, &k2, 0.5 * dt_s), &mh);
        let k4 = f(&add(&self.y, &k3, dt_s), &m1);
        self.y = std::array::from_fn(|i| self.y[i] + dt_s / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
        self.t_s = t + dt_s;
    }
}

/// Platform angles from the precession angles: first and second approximation.
#[derive(Clone, Debug)]
pub struct AngleReconstructor {
    p: GyroParams,
    integral: [f64; 3],
    last: Option<(f64, [f64; 3])>,
}

impl AngleReconstructor {
    pub fn new(p: GyroParams) -> Self {
        AngleReconstructor { p, integral: [0.0; 3], last: None }
    }

    /// (2.2.3) ([`first_approximation`]).
    pub fn first(&self, s: &Precession) -> [f64; 3] {
        first_approximation(&self.p, s.angle_rad, s.rate_rps)
    }

    /// Feed the sample at `t_s` (in time order); returns the second approximation (2.2.4).
    pub fn second(&mut self, t_s: f64, s: &Precession) -> [f64; 3] {
        let g = second_integrands(&self.p, s.angle_rad, s.rate_rps, s.accel_rps2);
        if let Some((t_prev, g_prev)) = self.last {
            let dt = t_s - t_prev;
            for i in 0..3 {
                self.integral[i] += 0.5 * dt * (g[i] + g_prev[i]);
            }
        }
        self.last = Some((t_s, g));
        let first = self.first(s);
        std::array::from_fn(|i| first[i] + self.integral[i])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// DIGEST §3 check j: platform angles ~1e-3 rad, precession angles ~1e-2 rad: the first
    /// approximation errs by ~1e-5 rad, the second by ~1e-7 (≈ 100× better) — with T13's sign.
    #[test]
    fn second_approximation_is_about_100x_better() {
        let p = GyroParams::default();
        let amp = [1.0e-3, 0.8e-3, 1.2e-3];
        let w = [0.7, 1.1, 0.9];
        let motion = move |t: f64| PlatformMotion {
            angle_rad: std::array::from_fn(|i| amp[i] * (w[i] * t).sin()),
            rate_rps: std::array::from_fn(|i| amp[i] * w[i] * (w[i] * t).cos()),
        };
        let mut gyros = PrecessionGyros::new(p, 0.0);
        let mut rec = AngleReconstructor::new(p);
        let dt = 1e-3;
        let (mut e1, mut e2, mut pmax): ([f64; 3], [f64; 3], f64) = ([0.0; 3], [0.0; 3], 0.0);
        for k in 0..=30_000 {
            let t = k as f64 * dt;
            let m = motion(t);
            let s = gyros.output(&m);
            let first = rec.first(&s);
            let second = rec.second(t, &s);
            for i in 0..3 {
                e1[i] = e1[i].max((first[i] - m.angle_rad[i]).abs());
                e2[i] = e2[i].max((second[i] - m.angle_rad[i]).abs());
                pmax = pmax.max(s.angle_rad[i].abs());
            }
            gyros.step(dt, motion);
        }
        eprintln!("precession max {pmax:.2e} rad; first-approximation error {e1:?}, second {e2:?}");
        assert!(pmax > 5e-3 && pmax < 5e-2, "precession angles ~1e-2: {pmax}");
        for i in 0..3 {
            assert!(e1[i] > 1e-6 && e1[i] < 1e-4, "first approximation error {e1:?}");
            assert!(e2[i] < e1[i] / 50.0, "axis {i}: second {} vs first {}", e2[i], e1[i]);
        }
    }
}
