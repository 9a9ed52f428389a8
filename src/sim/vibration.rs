//! Platform vibration under harmonic disturbing moments and the systematic drift that the
//! nonlinear gyroscopic moments "detect" from it (DIGEST §4, monograph §3.2, (3.2.1)–(3.2.10)).
//!
//! Reduced horizontal-channel model (3.2.2) with DIGEST T34's fixes (`k δ` → k₁δ, and the
//! Schuler-stable sign `+Hα̇ + Hω₀²∫α` of the δ-gyro; the printed `−Hα̇` makes the loop diverge,
//! see the test `printed_sign_of_3_2_2_is_unstable`), and the nonlinear moments with the sign
//! of the gyro equations (2.2.1) (`+HΦ̇₂δ`, `+HΦ̇₁λ`) rather than the printed `−Hβ̇δ`, `−Hα̇λ`:
//! (2.2.1) and (3.2.2) describe the same gyros with opposite signs, and the online reconstruction
//! (2.2.4) — whose second approximation integrates exactly these terms — is built on (2.2.1)
//! (the magnitude (3.2.6) is the same either way, only the drift's direction flips; the history
//! of the sign is in docs/simulator.md):
//!
//! ```text
//! J_x α̈ + D_x α̇ − H δ̇ − k₁ δ = M_x                         α, β  platform (stabilization) angles
//! J_y β̈ + D_y β̇ + H λ̇ + k₁ λ = M_y                         δ, λ  precession angles of the gyros
//! J_Γ δ̈ + h δ̇ + H α̇ + H ω₀² ∫α dt = +H β̇ δ + M_δ
//! J_Γ λ̈ + h λ̇ − H β̇ − H ω₀² ∫β dt = +H α̇ λ + M_λ
//! ```
//!
//! driven by (3.2.3) `M_x = M_x0 sin ωt`, `M_y = M_y0 sin ωt` (and, optionally, harmonic gyro
//! moments `M_δ = M_δ0 sin ωt`, `M_λ = M_λ0 sin ωt`; zero by default, as in the monograph).
//!
//! First approximation (J_x = D_x = 0, nonlinear terms dropped, ω ≫ ω₀), `D = k₁² + H²ω²`:
//!
//! ```text
//! δ(t) = −(M_x0/D)(k₁ sin ωt − Hω cos ωt)                                        (3.2.4), (3.2.5)
//! α(t) = M_x0/(H D) · [(J_Γ H ω² + h k₁) sin ωt + (J_Γ k₁ − H h) ω cos ωt]           (3.2.5), T36/T37
//! λ(t) = +(M_y0/D)(k₁ sin ωt − Hω cos ωt),   β(t) = the α form with M_y0
//! (β̇δ)* = M_x0 M_y0 J_Γ ω² / (2H(k₁² + H²ω²)),   (α̇λ)* = −(β̇δ)*                    (3.2.6)
//! ```
//!
//! (β̇δ)* is the systematic drift ε* of the platform (T38: the text's "ε = βδ" means β̇δ): the
//! mean of the nonlinear moment Hβ̇δ on the δ-gyro is balanced by Hα̇, so α drifts at +(β̇δ)*
//! (and β at −(α̇λ)*, the same rate); over hours the integral correction turns this into the
//! Schuler response (3.2.7)–(3.2.8), which is not simulated here.
//!
//! Compensation (3.2.9)–(3.2.10), DIGEST §16 V1 steps 1–2: from the precession angles alone,
//! `α̂ = −(J_Γ δ̇ + h δ)/H`, `β̂ = (J_Γ λ̇ + h λ)/H`, `α̂̇ = −(J_Γ δ̈ + h δ̇)/H`,
//! `β̂̇ = (J_Γ λ̈ + h λ̇)/H`, and the drift estimates `ε̂_δ = β̂̇ δ`, `ε̂_λ = α̂̇ λ`
//! ([`reconstruct_3_2_9`] with known derivatives; from samples of δ, λ the node's online
//! formation, [`crate::measure::precession::Reconstructor`]).
//!
//! [`PlatformVibration`] integrates the full nonlinear model (platform inertia and damping,
//! Schuler term and both nonlinear couplings kept) by classical RK4 with a step that resolves
//! both the vibration period and the fast nutation mode `ω_n ≈ H/√(J_x J_Γ)`, and averages the
//! instantaneous nonlinear drifts over whole vibration periods after a settling time.
//! [`linear_steady_state`] gives the exact periodic solution of the linearised full model, so
//! the first-approximation error of the closed forms can be quantified ([`systematic_drift_linear`]).

use crate::measure::precession::{first_approximation, GyroConstants};
use crate::model::{EARTH_RADIUS_M, GRAVITY_MPS2};
use nalgebra::Complex;
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use thiserror::Error;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum VibrationError {
    #[error("vibration parameter `{key}` = {value} is invalid: {why}")]
    BadParameter { key: &'static str, value: f64, why: &'static str },
    /// Routh–Hurwitz for the fast (nutation + unloading) modes of one channel fails:
    /// `(J h + D J_Γ)(D h + H²) > J J_Γ H k₁` is needed.
    #[error(
        "vibration channel {axis}: the nutation mode is unstable ((J·h + D·J_Γ)(D·h + H²) = {lhs:e} must exceed J·J_Γ·H·k₁ = {rhs:e}); \
         raise `vibration.gyro_damping_nms` or lower `vibration.unloading_gain_nm_per_rad`"
    )]
    UnstableNutation { axis: &'static str, lhs: f64, rhs: f64 },
}

/// Parameters of the vibration scenario (`vibration:` in a scenario). All SI.
///
/// Defaults — a medium aircraft gyro-stabilized platform on power gyros shaken at 1.6 Hz:
/// J_x = J_y = 0.02 kg·m², D_x = D_y = 0.01 N·m·s, J_Γ = 1e-3 kg·m², H = 2 N·m·s, h = 0.05 N·m·s,
/// k₁ = 20 N·m/rad (so Hω = k₁: the δ lag arctg(Hω/k₁) is 45°), ω₀² = 9.81/6.371e6 s⁻²,
/// M_x0 = M_y0 = 0.05 N·m, ω = 10 rad/s (ω/ω₀ ≈ 8000). Then |δ| = 1.8e-3 rad, |α| = 4.5e-5 rad,
/// (β̇δ)* = 7.8e-8 rad/s ≈ 0.016 °/h (the size of an INS's other systematic drifts, as §3.2 says),
/// the nutation mode is at ≈ 446 rad/s damped at 20 /s, the slow unloading mode decays at
/// k₁/H = 10 /s, and the first approximation (3.2.6) differs from the exact linear mean by 0.3 %.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VibrationParams {
    /// J_x, platform inertia about the x stabilization axis, kg·m². Default 0.02.
    pub platform_inertia_x_kgm2: f64,
    /// J_y, kg·m². Default 0.02.
    pub platform_inertia_y_kgm2: f64,
    /// D_x, viscous damping about the x stabilization axis, N·m·s/rad. Default 0.01.
    pub platform_damping_x_nms: f64,
    /// D_y, N·m·s/rad. Default 0.01.
    pub platform_damping_y_nms: f64,
    /// J_Γ, gyro inertia about its precession axis, kg·m². Default 1e-3.
    pub gyro_inertia_kgm2: f64,
    /// H, gyro angular momentum (all gyros alike), N·m·s = kg·m²/s. Default 2.
    pub angular_momentum_nms: f64,
    /// h, viscous damping about the precession axis, N·m·s/rad. Default 0.05.
    pub gyro_damping_nms: f64,
    /// k₁, static gain of the stabilization (unloading) loop, W₁(s) = k₁, N·m/rad. Default 20.
    pub unloading_gain_nm_per_rad: f64,
    /// ω₀² = g/R, the Schuler tuning of the integral correction, s⁻². Default 9.81/6.371e6.
    pub schuler_omega0_sq_per_s2: f64,
    /// M_x0, amplitude of the disturbing moment about x, N·m. Default 0.05.
    pub moment_x_amplitude_nm: f64,
    /// M_y0, N·m. Default 0.05.
    pub moment_y_amplitude_nm: f64,
    /// M_δ0, amplitude of a harmonic moment about the δ-gyro's precession axis, N·m. Default 0.
    pub moment_delta_amplitude_nm: f64,
    /// M_λ0, N·m. Default 0.
    pub moment_lambda_amplitude_nm: f64,
    /// ω, angular frequency of the vehicle's oscillation, rad/s. Default 10.
    pub omega_rps: f64,
    /// Time before the drift averaging starts (rounded up to whole periods), s. Default 3
    /// (30 time constants of the slowest transient, k₁/H, at the defaults).
    pub settle_s: f64,
    /// Largest integration step, s; `None` (default) picks min(T/200, 0.2/fastest rate).
    /// The actual step divides the vibration period T = 2π/ω exactly.
    pub step_s: Option<f64>,
}

impl Default for VibrationParams {
    fn default() -> Self {
        VibrationParams {
            platform_inertia_x_kgm2: 0.02,
            platform_inertia_y_kgm2: 0.02,
            platform_damping_x_nms: 0.01,
            platform_damping_y_nms: 0.01,
            gyro_inertia_kgm2: 1e-3,
            angular_momentum_nms: 2.0,
            gyro_damping_nms: 0.05,
            unloading_gain_nm_per_rad: 20.0,
            schuler_omega0_sq_per_s2: GRAVITY_MPS2 / EARTH_RADIUS_M,
            moment_x_amplitude_nm: 0.05,
            moment_y_amplitude_nm: 0.05,
            moment_delta_amplitude_nm: 0.0,
            moment_lambda_amplitude_nm: 0.0,
            omega_rps: 10.0,
            settle_s: 3.0,
            step_s: None,
        }
    }
}

/// Most integration steps per vibration period accepted (guards absurd ω or step settings).
pub const MAX_STEPS_PER_PERIOD: f64 = 1e8;

impl VibrationParams {
    /// Every value finite; inertias, H and ω positive; dampings, k₁, ω₀², settle time
    /// non-negative; the fast modes of both channels stable; the step count per period bounded.
    pub fn validate(&self) -> Result<(), VibrationError> {
        let bad = |key, value, why| Err(VibrationError::BadParameter { key, value, why });
        let positive = [
            ("vibration.platform_inertia_x_kgm2", self.platform_inertia_x_kgm2),
            ("vibration.platform_inertia_y_kgm2", self.platform_inertia_y_kgm2),
            ("vibration.gyro_inertia_kgm2", self.gyro_inertia_kgm2),
            ("vibration.angular_momentum_nms", self.angular_momentum_nms),
            ("vibration.omega_rps", self.omega_rps),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return bad(key, v, "must be finite and > 0");
            }
        }
        let non_negative = [
            ("vibration.platform_damping_x_nms", self.platform_damping_x_nms),
            ("vibration.platform_damping_y_nms", self.platform_damping_y_nms),
            ("vibration.gyro_damping_nms", self.gyro_damping_nms),
            ("vibration.unloading_gain_nm_per_rad", self.unloading_gain_nm_per_rad),
            ("vibration.schuler_omega0_sq_per_s2", self.schuler_omega0_sq_per_s2),
            ("vibration.settle_s", self.settle_s),
        ];
        for (key, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return bad(key, v, "must be finite and ≥ 0");
            }
        }
        let finite = [
            ("vibration.moment_x_amplitude_nm", self.moment_x_amplitude_nm),
            ("vibration.moment_y_amplitude_nm", self.moment_y_amplitude_nm),
            ("vibration.moment_delta_amplitude_nm", self.moment_delta_amplitude_nm),
            ("vibration.moment_lambda_amplitude_nm", self.moment_lambda_amplitude_nm),
        ];
        for (key, v) in finite {
            if !v.is_finite() {
                return bad(key, v, "must be finite");
            }
        }
        if let Some(dt) = self.step_s {
            if !(dt.is_finite() && dt > 0.0) {
                return bad("vibration.step_s", dt, "must be finite and > 0");
            }
        }
        let (jg, hb, h, k1) = (self.gyro_inertia_kgm2, self.angular_momentum_nms, self.gyro_damping_nms, self.unloading_gain_nm_per_rad);
        let channels = [
            ("x", self.platform_inertia_x_kgm2, self.platform_damping_x_nms),
            ("y", self.platform_inertia_y_kgm2, self.platform_damping_y_nms),
        ];
        for (axis, j, d) in channels {
            // Characteristic polynomial with ω₀ → 0: s²·[J J_Γ s³ + (J h + D J_Γ) s² + (D h + H²) s + H k₁].
            let (lhs, rhs) = ((j * h + d * jg) * (d * h + hb * hb), j * jg * hb * k1);
            if !(lhs > rhs) {
                return Err(VibrationError::UnstableNutation { axis, lhs, rhs });
            }
        }
        let n = self.period_s() / self.max_step_s();
        if !(n.is_finite() && n <= MAX_STEPS_PER_PERIOD) {
            return bad("vibration.omega_rps", self.omega_rps, "the vibration period needs more than 1e8 integration steps");
        }
        Ok(())
    }

    /// Vibration period T = 2π/ω, s.
    pub fn period_s(&self) -> f64 {
        2.0 * PI / self.omega_rps
    }

    /// Fastest natural rate of the model, rad/s: the nutation frequency H/√(J J_Γ), the
    /// damping rates h/J_Γ and D/J, and ω itself.
    pub fn fastest_rate_rps(&self) -> f64 {
        let j_min = self.platform_inertia_x_kgm2.min(self.platform_inertia_y_kgm2);
        let nutation = self.angular_momentum_nms / (j_min * self.gyro_inertia_kgm2).sqrt();
        let damping = [
            self.gyro_damping_nms / self.gyro_inertia_kgm2,
            self.platform_damping_x_nms / self.platform_inertia_x_kgm2,
            self.platform_damping_y_nms / self.platform_inertia_y_kgm2,
        ];
        damping.into_iter().fold(nutation.max(self.omega_rps), f64::max)
    }

    /// Largest step allowed: `step_s` or min(T/200, 0.2/fastest rate), s.
    fn max_step_s(&self) -> f64 {
        self.step_s.unwrap_or_else(|| (self.period_s() / 200.0).min(0.2 / self.fastest_rate_rps()))
    }

    /// D = k₁² + H²ω², (N·m)².
    fn d_big(&self) -> f64 {
        let (k1, hw) = (self.unloading_gain_nm_per_rad, self.angular_momentum_nms * self.omega_rps);
        k1 * k1 + hw * hw
    }
}

/// `x(t) = sin·sin ωt + cos·cos ωt`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Harmonic {
    pub sin: f64,
    pub cos: f64,
}

impl Harmonic {
    /// Value at `t_s` for the angular frequency `omega_rps`.
    pub fn at(&self, omega_rps: f64, t_s: f64) -> f64 {
        let (s, c) = (omega_rps * t_s).sin_cos();
        self.sin * s + self.cos * c
    }

    /// A in `x = A sin(ωt + φ)`.
    pub fn amplitude(&self) -> f64 {
        self.sin.hypot(self.cos)
    }

    /// φ in `x = A sin(ωt + φ)`, rad, in (−π, π].
    pub fn phase_rad(&self) -> f64 {
        self.cos.atan2(self.sin)
    }

    /// The derivative's harmonic.
    pub fn rate(&self, omega_rps: f64) -> Harmonic {
        Harmonic { sin: -omega_rps * self.cos, cos: omega_rps * self.sin }
    }

    /// Mean over a period of the product of two harmonics of the same frequency.
    pub fn mean_product(&self, other: &Harmonic) -> f64 {
        0.5 * (self.sin * other.sin + self.cos * other.cos)
    }

    /// From the phasor X of `x = Im(X e^{jωt})`.
    fn from_phasor(x: Complex<f64>) -> Harmonic {
        Harmonic { sin: x.re, cos: x.im }
    }
}

/// Steady-state harmonics of the four angles.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct SteadyState {
    pub alpha: Harmonic,
    pub beta: Harmonic,
    pub delta: Harmonic,
    pub lambda: Harmonic,
}

/// (3.2.6): the systematic drift (β̇δ)* = M_x0 M_y0 J_Γ ω² / (2H(k₁² + H²ω²)), rad/s.
/// (α̇λ)* is its negative. Call [`VibrationParams::validate`] first (bad input gives NaN or ∞).
pub fn systematic_drift_3_2_6(p: &VibrationParams) -> f64 {
    let w = p.omega_rps;
    p.moment_x_amplitude_nm * p.moment_y_amplitude_nm * p.gyro_inertia_kgm2 * w * w / (2.0 * p.angular_momentum_nms * p.d_big())
}

/// (3.2.5): δ(t) = −(M_x0/D)(k₁ sin ωt − Hω cos ωt), D = k₁² + H²ω² (first approximation).
pub fn delta_3_2_5(p: &VibrationParams) -> Harmonic {
    precession_first(p, p.moment_x_amplitude_nm, -1.0)
}

/// λ(t) = +(M_y0/D)(k₁ sin ωt − Hω cos ωt) ("identical expressions" for the y channel).
pub fn lambda_3_2_5(p: &VibrationParams) -> Harmonic {
    precession_first(p, p.moment_y_amplitude_nm, 1.0)
}

fn precession_first(p: &VibrationParams, m0: f64, sign: f64) -> Harmonic {
    let f = sign * m0 / p.d_big();
    Harmonic { sin: f * p.unloading_gain_nm_per_rad, cos: -f * p.angular_momentum_nms * p.omega_rps }
}

/// (3.2.5) with T36/T37's `h k₁`: α(t) = M_x0/(HD)·[(J_Γ H ω² + h k₁) sin ωt + (J_Γ k₁ − H h) ω cos ωt].
pub fn alpha_3_2_5(p: &VibrationParams) -> Harmonic {
    platform_first(p, p.moment_x_amplitude_nm)
}

/// β(t): the α form of (3.2.5) with M_y0.
pub fn beta_3_2_5(p: &VibrationParams) -> Harmonic {
    platform_first(p, p.moment_y_amplitude_nm)
}

fn platform_first(p: &VibrationParams, m0: f64) -> Harmonic {
    let (jg, hb, h, k1, w) = (p.gyro_inertia_kgm2, p.angular_momentum_nms, p.gyro_damping_nms, p.unloading_gain_nm_per_rad, p.omega_rps);
    let f = m0 / (hb * p.d_big());
    Harmonic { sin: f * (jg * hb * w * w + h * k1), cos: f * (jg * k1 - hb * h) * w }
}

/// (3.2.4) in polar form: δ = −M_x0/√(H²ω² + k₁²) · sin(ωt − arctg(Hω/k₁)) → (A, φ) of
/// `δ = A sin(ωt + φ)`.
pub fn delta_3_2_4_polar(p: &VibrationParams) -> (f64, f64) {
    let (hw, k1) = (p.angular_momentum_nms * p.omega_rps, p.unloading_gain_nm_per_rad);
    let a = p.moment_x_amplitude_nm / p.d_big().sqrt();
    // −A sin(ωt − θ) = A sin(ωt − θ + π); θ = arctg(Hω/k₁) ∈ [0, π/2] (atan2 covers k₁ = 0).
    let phase = PI - hw.atan2(k1);
    (a, if phase > PI { phase - 2.0 * PI } else { phase })
}

/// (3.2.4) in polar form for α, forced term only (the Schuler-frequency term dropped, as the
/// text does for ω² ≫ ω₀²), with the Schuler factor ω²/(ω² − ω₀²) and T36's `h k₁`:
/// `α = ω²/(ω²−ω₀²) · M_x0 √(J_Γ²ω² + h²)/(H√(H²ω² + k₁²)) · sin(ωt + arctg[(J_Γk₁ − Hh)ω/(J_Γ Hω² + h k₁)])`
/// → (A, φ).
pub fn alpha_3_2_4_polar(p: &VibrationParams) -> (f64, f64) {
    let (jg, hb, h, k1, w) = (p.gyro_inertia_kgm2, p.angular_momentum_nms, p.gyro_damping_nms, p.unloading_gain_nm_per_rad, p.omega_rps);
    let schuler = w * w / (w * w - p.schuler_omega0_sq_per_s2);
    let a = schuler * p.moment_x_amplitude_nm * (jg * jg * w * w + h * h).sqrt() / (hb * p.d_big().sqrt());
    // The denominator J_Γ H ω² + h k₁ is positive for valid parameters, so arctg = atan2.
    (a, ((jg * k1 - hb * h) * w).atan2(jg * hb * w * w + h * k1))
}

/// Exact periodic solution of the *linearised* full model (3.2.2) — platform inertia and
/// damping and the Schuler term kept, the nonlinear terms dropped — for the harmonic moments
/// (3.2.3) including M_δ0, M_λ0 (phasors at s = jω, Cramer's rule per channel).
pub fn linear_steady_state(p: &VibrationParams) -> SteadyState {
    let s = Complex::new(0.0, p.omega_rps);
    let (jg, hb, h, k1, w02) =
        (p.gyro_inertia_kgm2, p.angular_momentum_nms, p.gyro_damping_nms, p.unloading_gain_nm_per_rad, p.schuler_omega0_sq_per_s2);
    let gyro = s * s * jg + s * h;
    let correction = (s + w02 / s) * hb;
    let unload = s * hb + k1;
    // x channel: (J_x s² + D_x s) α − (H s + k₁) δ = M_x;  H(s + ω₀²/s) α + (J_Γ s² + h s) δ = M_δ.
    let px = s * s * p.platform_inertia_x_kgm2 + s * p.platform_damping_x_nms;
    let (mx, md) = (Complex::from(p.moment_x_amplitude_nm), Complex::from(p.moment_delta_amplitude_nm));
    let det_x = px * gyro + unload * correction;
    let alpha = (mx * gyro + unload * md) / det_x;
    let delta = (px * md - correction * mx) / det_x;
    // y channel: (J_y s² + D_y s) β + (H s + k₁) λ = M_y;  −H(s + ω₀²/s) β + (J_Γ s² + h s) λ = M_λ.
    let py = s * s * p.platform_inertia_y_kgm2 + s * p.platform_damping_y_nms;
    let (my, ml) = (Complex::from(p.moment_y_amplitude_nm), Complex::from(p.moment_lambda_amplitude_nm));
    let det_y = py * gyro + unload * correction;
    let beta = (my * gyro - unload * ml) / det_y;
    let lambda = (py * ml + correction * my) / det_y;
    SteadyState {
        alpha: Harmonic::from_phasor(alpha),
        beta: Harmonic::from_phasor(beta),
        delta: Harmonic::from_phasor(delta),
        lambda: Harmonic::from_phasor(lambda),
    }
}

/// Mean nonlinear drifts (β̇δ)*, (α̇λ)* of the linearised full model's steady state, rad/s —
/// what (3.2.6) approximates; their ratio to (3.2.6) measures the first approximation.
pub fn systematic_drift_linear(p: &VibrationParams) -> NonlinearDrift {
    let ss = linear_steady_state(p);
    let w = p.omega_rps;
    NonlinearDrift { delta_rps: ss.beta.rate(w).mean_product(&ss.delta), lambda_rps: ss.alpha.rate(w).mean_product(&ss.lambda) }
}

/// The nonlinear drift terms: `delta_rps` = ε_δ = β̇δ (the moment Hβ̇δ on the δ-gyro over H;
/// α drifts at +ε_δ) and `lambda_rps` = ε_λ = α̇λ (β drifts at −ε_λ), rad/s.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct NonlinearDrift {
    pub delta_rps: f64,
    pub lambda_rps: f64,
}

/// Mean nonlinear drifts over whole vibration periods.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct MeanDrift {
    pub drift: NonlinearDrift,
    /// Whole periods averaged.
    pub periods: usize,
}

/// Model state at one instant (with the accelerations the equations give there).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct VibrationState {
    pub t_s: f64,
    pub alpha_rad: f64,
    pub alpha_rate_rps: f64,
    pub alpha_accel_rps2: f64,
    pub beta_rad: f64,
    pub beta_rate_rps: f64,
    pub beta_accel_rps2: f64,
    pub delta_rad: f64,
    pub delta_rate_rps: f64,
    pub delta_accel_rps2: f64,
    pub lambda_rad: f64,
    pub lambda_rate_rps: f64,
    pub lambda_accel_rps2: f64,
    /// ∫α dt, rad·s.
    pub alpha_integral_rad_s: f64,
    /// ∫β dt, rad·s.
    pub beta_integral_rad_s: f64,
}

impl VibrationState {
    /// The instantaneous nonlinear drifts ε_δ = β̇δ, ε_λ = α̇λ.
    pub fn drift(&self) -> NonlinearDrift {
        NonlinearDrift { delta_rps: self.beta_rate_rps * self.delta_rad, lambda_rps: self.alpha_rate_rps * self.lambda_rad }
    }

    /// What the gyros' pick-offs would give: precession angles and their derivatives.
    pub fn precession(&self) -> PrecessionSample {
        PrecessionSample {
            delta_rad: self.delta_rad,
            delta_rate_rps: self.delta_rate_rps,
            delta_accel_rps2: self.delta_accel_rps2,
            lambda_rad: self.lambda_rad,
            lambda_rate_rps: self.lambda_rate_rps,
            lambda_accel_rps2: self.lambda_accel_rps2,
        }
    }
}

// State vector indices.
const A: usize = 0; // α
const DA: usize = 1; // α̇
const B: usize = 2; // β
const DB: usize = 3; // β̇
const D: usize = 4; // δ
const DD: usize = 5; // δ̇
const L: usize = 6; // λ
const DL: usize = 7; // λ̇
const IA: usize = 8; // ∫α
const IB: usize = 9; // ∫β

/// The full nonlinear model (3.2.2) under the moments (3.2.3), RK4, from rest at t = 0
/// ([`Self::new`]) or from the linear periodic solution ([`Self::from_steady_state`]).
#[derive(Clone, Debug)]
pub struct PlatformVibration {
    p: VibrationParams,
    y: [f64; 10],
    /// Steps taken; t = k·dt.
    k: u64,
    dt_s: f64,
    steps_per_period: u64,
    /// First step index of the averaging (a whole number of periods ≥ settle_s).
    start_step: u64,
    /// Sums over the completed periods and over the current partial one.
    done: (f64, f64, usize),
    partial: (f64, f64),
}

impl PlatformVibration {
    pub fn new(p: VibrationParams) -> Result<Self, VibrationError> {
        p.validate()?;
        let period = p.period_s();
        let steps_per_period = (period / p.max_step_s()).ceil().max(1.0) as u64;
        let settle_periods = (p.settle_s / period).ceil() as u64;
        Ok(PlatformVibration {
            p,
            y: [0.0; 10],
            k: 0,
            dt_s: period / steps_per_period as f64,
            steps_per_period,
            start_step: settle_periods * steps_per_period,
            done: (0.0, 0.0, 0),
            partial: (0.0, 0.0),
        })
    }

    /// Start at t = 0 on the periodic solution of the linearised model ([`linear_steady_state`])
    /// instead of at rest: no start-up transient, in particular no Schuler oscillation of the
    /// platform is excited (from rest it is, with an amplitude comparable to the forced α), so
    /// the only non-periodic motion left is the systematic drift caused by the nonlinear terms.
    pub fn from_steady_state(p: VibrationParams) -> Result<Self, VibrationError> {
        let mut sim = Self::new(p)?;
        let ss = linear_steady_state(&p);
        let w = p.omega_rps;
        // x = s·sin ωt + c·cos ωt at t = 0: x = c, ẋ = ωs, periodic ∫x = (c sin ωt − s cos ωt)/ω = −s/ω.
        let set = |h: &Harmonic| (h.cos, w * h.sin, -h.sin / w);
        let ((a, da, ia), (b, db, ib)) = (set(&ss.alpha), set(&ss.beta));
        let ((d, dd, _), (l, dl, _)) = (set(&ss.delta), set(&ss.lambda));
        sim.y = [a, da, b, db, d, dd, l, dl, ia, ib];
        Ok(sim)
    }

    pub fn params(&self) -> &VibrationParams {
        &self.p
    }

    /// Integration step, s (T divided by [`Self::steps_per_period`]).
    pub fn step_s(&self) -> f64 {
        self.dt_s
    }

    pub fn steps_per_period(&self) -> u64 {
        self.steps_per_period
    }

    /// Steps taken so far (the current state is at `steps()·step_s()`).
    pub fn steps(&self) -> u64 {
        self.k
    }

    /// Step index at which the drift averaging starts.
    pub fn averaging_start_step(&self) -> u64 {
        self.start_step
    }

    pub fn t_s(&self) -> f64 {
        self.k as f64 * self.dt_s
    }

    /// M_x, M_y, M_δ, M_λ at `t_s`.
    fn moments(&self, t_s: f64) -> [f64; 4] {
        let s = (self.p.omega_rps * t_s).sin();
        let p = &self.p;
        [p.moment_x_amplitude_nm * s, p.moment_y_amplitude_nm * s, p.moment_delta_amplitude_nm * s, p.moment_lambda_amplitude_nm * s]
    }

    /// Second derivatives [α̈, β̈, δ̈, λ̈] of (3.2.2) with T34's signs.
    fn accelerations(&self, y: &[f64; 10], m: &[f64; 4]) -> [f64; 4] {
        let p = &self.p;
        let (jg, hb, h, k1, w02) =
            (p.gyro_inertia_kgm2, p.angular_momentum_nms, p.gyro_damping_nms, p.unloading_gain_nm_per_rad, p.schuler_omega0_sq_per_s2);
        [
            (m[0] + hb * y[DD] + k1 * y[D] - p.platform_damping_x_nms * y[DA]) / p.platform_inertia_x_kgm2,
            (m[1] - hb * y[DL] - k1 * y[L] - p.platform_damping_y_nms * y[DB]) / p.platform_inertia_y_kgm2,
            (hb * y[DB] * y[D] + m[2] - h * y[DD] - hb * y[DA] - hb * w02 * y[IA]) / jg,
            (hb * y[DA] * y[L] + m[3] - h * y[DL] + hb * y[DB] + hb * w02 * y[IB]) / jg,
        ]
    }

    fn derivative(&self, y: &[f64; 10], t_s: f64) -> [f64; 10] {
        let a = self.accelerations(y, &self.moments(t_s));
        [y[DA], a[0], y[DB], a[1], y[DD], a[2], y[DL], a[3], y[A], y[B]]
    }

    /// The current state.
    pub fn state(&self) -> VibrationState {
        let t = self.t_s();
        let y = &self.y;
        let a = self.accelerations(y, &self.moments(t));
        VibrationState {
            t_s: t,
            alpha_rad: y[A],
            alpha_rate_rps: y[DA],
            alpha_accel_rps2: a[0],
            beta_rad: y[B],
            beta_rate_rps: y[DB],
            beta_accel_rps2: a[1],
            delta_rad: y[D],
            delta_rate_rps: y[DD],
            delta_accel_rps2: a[2],
            lambda_rad: y[L],
            lambda_rate_rps: y[DL],
            lambda_accel_rps2: a[3],
            alpha_integral_rad_s: y[IA],
            beta_integral_rad_s: y[IB],
        }
    }

    /// The instantaneous nonlinear drifts ε_δ = β̇δ, ε_λ = α̇λ now.
    pub fn drift(&self) -> NonlinearDrift {
        NonlinearDrift { delta_rps: self.y[DB] * self.y[D], lambda_rps: self.y[DA] * self.y[L] }
    }

    /// Mean of the drifts over the whole periods completed after the settling time (uniform
    /// samples at every step: exact for the harmonics below the step rate); `None` before the
    /// first period is complete.
    pub fn mean_drift(&self) -> Option<MeanDrift> {
        let (sd, sl, periods) = self.done;
        (periods > 0).then(|| {
            let n = (periods as u64 * self.steps_per_period) as f64;
            MeanDrift { drift: NonlinearDrift { delta_rps: sd / n, lambda_rps: sl / n }, periods }
        })
    }

    /// Advance one step (sampling the current state into the drift mean first).
    pub fn step(&mut self) {
        if self.k >= self.start_step {
            let e = self.drift();
            self.partial.0 += e.delta_rps;
            self.partial.1 += e.lambda_rps;
            if (self.k - self.start_step + 1) % self.steps_per_period == 0 {
                self.done = (self.done.0 + self.partial.0, self.done.1 + self.partial.1, self.done.2 + 1);
                self.partial = (0.0, 0.0);
            }
        }
        let (t, h) = (self.t_s(), self.dt_s);
        let add = |y: &[f64; 10], k: &[f64; 10], c: f64| std::array::from_fn::<f64, 10, _>(|i| y[i] + k[i] * c);
        let k1 = self.derivative(&self.y, t);
        let k2 = self.derivative(&add(&self.y, &k1, 0.5 * h), t + 0.5 * h);
        let k3 = self.derivative(&add(&self.y, &k2, 0.5 * h), t + 0.5 * h);
        let k4 = self.derivative(&add(&self.y, &k3, h), t + h);
        self.y = std::array::from_fn(|i| self.y[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
        self.k += 1;
    }

    /// Step until `periods` whole periods have been averaged; returns the mean.
    pub fn run_periods(&mut self, periods: usize) -> Option<MeanDrift> {
        let end = self.start_step + periods as u64 * self.steps_per_period;
        while self.k < end {
            self.step();
        }
        self.mean_drift()
    }
}

/// Precession angles and their derivatives (the inputs of (3.2.9)–(3.2.10)).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct PrecessionSample {
    pub delta_rad: f64,
    pub delta_rate_rps: f64,
    pub delta_accel_rps2: f64,
    pub lambda_rad: f64,
    pub lambda_rate_rps: f64,
    pub lambda_accel_rps2: f64,
}

/// Platform angles and rates reconstructed by (3.2.9)–(3.2.10) and the drift estimates
/// ε̂_δ = β̂̇δ, ε̂_λ = α̂̇λ (H·ε̂ are the compensating torques of §3.2).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Reconstruction {
    pub alpha_rad: f64,
    pub beta_rad: f64,
    pub alpha_rate_rps: f64,
    pub beta_rate_rps: f64,
    pub drift: NonlinearDrift,
}

impl VibrationParams {
    /// The vibration model's gyro constants, as the core's formulas take them.
    pub fn gyro_constants(&self) -> GyroConstants {
        GyroConstants { inertia_kgm2: self.gyro_inertia_kgm2, angular_momentum: self.angular_momentum_nms, damping: self.gyro_damping_nms }
    }
}

/// (3.2.9)–(3.2.10) with known derivatives — the core's one implementation
/// ([`first_approximation`], the same formula one derivative up for the rates): α̂ = −(J_Γδ̇ + hδ)/H,
/// β̂ = (J_Γλ̇ + hλ)/H, α̂̇ = −(J_Γδ̈ + hδ̇)/H, β̂̇ = (J_Γλ̈ + hλ̇)/H; products ε̂_δ = β̂̇δ,
/// ε̂_λ = α̂̇λ. Valid for ω ≫ ω₀ (the Schuler term and the nonlinear moments of the gyro equations
/// are neglected). From sampled angles the online form is [`crate::measure::precession::Reconstructor`].
pub fn reconstruct_3_2_9(p: &VibrationParams, s: &PrecessionSample) -> Reconstruction {
    let c = p.gyro_constants();
    let angle = first_approximation(&c, [s.delta_rad, s.lambda_rad, 0.0], [s.delta_rate_rps, s.lambda_rate_rps, 0.0]);
    let rate = first_approximation(&c, [s.delta_rate_rps, s.lambda_rate_rps, 0.0], [s.delta_accel_rps2, s.lambda_accel_rps2, 0.0]);
    Reconstruction {
        alpha_rad: angle[0],
        beta_rad: angle[1],
        alpha_rate_rps: rate[0],
        beta_rate_rps: rate[1],
        drift: NonlinearDrift { delta_rps: rate[1] * s.delta_rad, lambda_rps: rate[0] * s.lambda_rad },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{SMatrix, SVector};

    const PERIODS: usize = 20;

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    /// Least-squares fit of x(t) = c₀ + c₁(t − t̄) + s sin ωt + c cos ωt (the offset and ramp
    /// absorb the Schuler-mode remainder of the start and the systematic platform drift).
    fn fit(ts: &[f64], xs: &[f64], w: f64) -> Harmonic {
        let t_mid = 0.5 * (ts[0] + ts[ts.len() - 1]);
        let mut n = SMatrix::<f64, 4, 4>::zeros();
        let mut r = SVector::<f64, 4>::zeros();
        for (&t, &x) in ts.iter().zip(xs) {
            let phi = SVector::<f64, 4>::new(1.0, t - t_mid, (w * t).sin(), (w * t).cos());
            n += phi * phi.transpose();
            r += phi * x;
        }
        let c = n.lu().solve(&r).expect("regular normal equations");
        Harmonic { sin: c[2], cos: c[3] }
    }

    /// As [`fit`] with the 2ω harmonic (from the nonlinear terms) in the basis too; returns
    /// (offset at t̄, slope).
    fn fit_full(ts: &[f64], xs: &[f64], w: f64) -> (f64, f64) {
        let t_mid = 0.5 * (ts[0] + ts[ts.len() - 1]);
        let mut n = SMatrix::<f64, 6, 6>::zeros();
        let mut r = SVector::<f64, 6>::zeros();
        for (&t, &x) in ts.iter().zip(xs) {
            let phi = SVector::<f64, 6>::from_column_slice(&[
                1.0,
                t - t_mid,
                (w * t).sin(),
                (w * t).cos(),
                (2.0 * w * t).sin(),
                (2.0 * w * t).cos(),
            ]);
            n += phi * phi.transpose();
            r += phi * x;
        }
        let c = n.lu().solve(&r).expect("regular normal equations");
        (c[0], c[1])
    }

    fn phase_diff(a: f64, b: f64) -> f64 {
        let d = (a - b).rem_euclid(2.0 * PI);
        if d > PI {
            d - 2.0 * PI
        } else {
            d
        }
    }

    /// Issue requirement: "Vibration scenario: the mean nonlinear drift matches (3.2.6) within 2 %".
    #[test]
    fn mean_nonlinear_drift_matches_3_2_6() {
        let p = VibrationParams::default();
        let t0 = std::time::Instant::now();
        let mut sim = PlatformVibration::new(p).unwrap();
        let mean = sim.run_periods(PERIODS).unwrap();
        let closed = systematic_drift_3_2_6(&p);
        let linear = systematic_drift_linear(&p);
        let (ed, el) = (rel(mean.drift.delta_rps, closed), rel(-mean.drift.lambda_rps, closed));
        eprintln!(
            "dt = {:.3e} s ({} steps/period), averaging from t = {:.3} s over {} periods, {:.1} ms",
            sim.step_s(),
            sim.steps_per_period(),
            sim.averaging_start_step() as f64 * sim.step_s(),
            mean.periods,
            t0.elapsed().as_secs_f64() * 1e3
        );
        eprintln!(
            "(β̇δ)* simulated {:.6e} rad/s, (3.2.6) {closed:.6e}, rel. error {ed:.3e}; exact linear {:.6e} (sim vs linear {:.2e})",
            mean.drift.delta_rps,
            linear.delta_rps,
            rel(mean.drift.delta_rps, linear.delta_rps)
        );
        eprintln!(
            "(α̇λ)* simulated {:.6e} rad/s, −(3.2.6) {:.6e}, rel. error {el:.3e}; exact linear {:.6e}",
            mean.drift.lambda_rps, -closed, linear.lambda_rps
        );
        assert_eq!(mean.periods, PERIODS);
        assert!(ed < 0.02, "(β̇δ)* off (3.2.6) by {ed}");
        assert!(el < 0.02, "(α̇λ)* off −(3.2.6) by {el}");
        // The integration itself is far better than the first approximation.
        assert!(rel(mean.drift.delta_rps, linear.delta_rps) < 1e-3);
        assert!(rel(mean.drift.lambda_rps, linear.lambda_rps) < 1e-3);
    }

    /// The mean moment H(β̇δ)* on the δ-gyro is balanced by Hα̇: started on the periodic
    /// solution (no Schuler oscillation excited), the platform drifts at α̇ = +(β̇δ)*; likewise
    /// Hα̇λ on the λ-gyro gives β̇ = −(α̇λ)* (= +(β̇δ)* too) — the systematic drift of §3.2 is a
    /// real platform motion.
    #[test]
    fn platform_drifts_at_the_systematic_rate() {
        let p = VibrationParams::default();
        let w = p.omega_rps;
        let mut sim = PlatformVibration::from_steady_state(p).unwrap();
        let (mut ts, mut alpha, mut beta) = (Vec::new(), Vec::new(), Vec::new());
        while sim.mean_drift().map_or(0, |m| m.periods) < PERIODS {
            let s = sim.state();
            if sim.steps() >= sim.averaging_start_step() {
                ts.push(s.t_s);
                alpha.push(s.alpha_rad);
                beta.push(s.beta_rad);
            }
            sim.step();
        }
        let mean = sim.mean_drift().unwrap().drift;
        let (fa, fb) = (fit_full(&ts, &alpha, w), fit_full(&ts, &beta, w));
        let closed = systematic_drift_3_2_6(&p);
        eprintln!(
            "from the periodic start: α̇ trend {:.4e} rad/s vs +(β̇δ)* = {:.4e} (rel {:.2e}); β̇ trend {:.4e} vs −(α̇λ)* = {:.4e} (rel {:.2e}); (3.2.6) {closed:.4e}",
            fa.1,
            mean.delta_rps,
            rel(fa.1, mean.delta_rps),
            fb.1,
            -mean.lambda_rps,
            rel(fb.1, -mean.lambda_rps)
        );
        eprintln!("mean (β̇δ)* from the periodic start {:.6e} rad/s (rel. to (3.2.6) {:.3e})", mean.delta_rps, rel(mean.delta_rps, closed));
        assert!(rel(mean.delta_rps, closed) < 0.02);
        assert!(rel(fa.1, mean.delta_rps) < 0.01 && rel(fb.1, -mean.lambda_rps) < 0.01);
        // From rest, the start-up transient leaves a Schuler oscillation of the platform instead.
        let mut rest = PlatformVibration::new(p).unwrap();
        rest.run_periods(PERIODS);
        let r = rest.state();
        eprintln!("from rest: α(t = {:.2} s) = {:.3e} rad (Schuler-mode offset) vs −ε*·t = {:.3e}", r.t_s, r.alpha_rad, -closed * r.t_s);
    }

    /// (3.2.4)/(3.2.5): amplitude and phase of the simulated δ and α (and λ, β) against the
    /// closed forms — validating T34 (sign of Hα̇), T36/T37 (h k₁, not H k₁).
    #[test]
    fn steady_state_angles_match_3_2_4_and_3_2_5() {
        let p = VibrationParams::default();
        let w = p.omega_rps;
        let mut sim = PlatformVibration::new(p).unwrap();
        while sim.steps() < sim.averaging_start_step() {
            sim.step();
        }
        let n = PERIODS as u64 * sim.steps_per_period();
        let (mut ts, mut xs) = (Vec::new(), [Vec::new(), Vec::new(), Vec::new(), Vec::new()]);
        for _ in 0..n {
            let s = sim.state();
            ts.push(s.t_s);
            for (v, x) in xs.iter_mut().zip([s.delta_rad, s.alpha_rad, s.lambda_rad, s.beta_rad]) {
                v.push(x);
            }
            sim.step();
        }
        let lin = linear_steady_state(&p);
        let cases = [
            ("δ", fit(&ts, &xs[0], w), delta_3_2_5(&p), lin.delta),
            ("α", fit(&ts, &xs[1], w), alpha_3_2_5(&p), lin.alpha),
            ("λ", fit(&ts, &xs[2], w), lambda_3_2_5(&p), lin.lambda),
            ("β", fit(&ts, &xs[3], w), beta_3_2_5(&p), lin.beta),
        ];
        for (name, sim_h, closed, linear) in cases {
            let (ea, ep) = (rel(sim_h.amplitude(), closed.amplitude()), phase_diff(sim_h.phase_rad(), closed.phase_rad()));
            eprintln!(
                "{name}: simulated A = {:.5e} rad, φ = {:+.5} rad; (3.2.5) A = {:.5e}, φ = {:+.5} → amplitude err {ea:.2e}, phase err {ep:+.2e} rad; \
                 vs exact linear: {:.1e}, {:+.1e}",
                sim_h.amplitude(),
                sim_h.phase_rad(),
                closed.amplitude(),
                closed.phase_rad(),
                rel(sim_h.amplitude(), linear.amplitude()),
                phase_diff(sim_h.phase_rad(), linear.phase_rad())
            );
            assert!(ea < 0.01 && ep.abs() < 0.01, "{name}: amplitude {ea}, phase {ep}");
            assert!(rel(sim_h.amplitude(), linear.amplitude()) < 1e-4);
            assert!(phase_diff(sim_h.phase_rad(), linear.phase_rad()).abs() < 1e-4);
        }
        // The polar forms of (3.2.4) agree with the Cartesian (3.2.5) (α: only by the Schuler factor).
        let (ad, pd) = delta_3_2_4_polar(&p);
        let (aa, pa) = alpha_3_2_4_polar(&p);
        let (d5, a5) = (delta_3_2_5(&p), alpha_3_2_5(&p));
        eprintln!(
            "(3.2.4) polar: δ A = {ad:.5e}, φ = {pd:+.5} (lag arctg(Hω/k₁) = {:.4} rad); α A = {aa:.5e}, φ = {pa:+.5}",
            (p.angular_momentum_nms * w).atan2(p.unloading_gain_nm_per_rad)
        );
        assert!(rel(ad, d5.amplitude()) < 1e-12 && phase_diff(pd, d5.phase_rad()).abs() < 1e-12);
        assert!(rel(aa, a5.amplitude()) < 1e-6 && phase_diff(pa, a5.phase_rad()).abs() < 1e-12);
        // The printed `H k₁` (T36/T37) would predict a very different α.
        let (jg, hb, h, k1) = (p.gyro_inertia_kgm2, p.angular_momentum_nms, p.gyro_damping_nms, p.unloading_gain_nm_per_rad);
        let f = p.moment_x_amplitude_nm / (hb * p.d_big());
        let printed = Harmonic { sin: f * (jg * hb * w * w + hb * k1), cos: f * (jg * k1 - hb * h) * w };
        let alpha_sim = cases[1].1;
        eprintln!("α with the printed H·k₁: A = {:.3e} (simulated {:.3e})", printed.amplitude(), alpha_sim.amplitude());
        assert!(rel(alpha_sim.amplitude(), printed.amplitude()) > 0.5);
    }

    /// T34: the linearised x channel is Schuler-neutral and fast-stable with `+Hα̇`, and
    /// diverges with the printed `−Hα̇`.
    #[test]
    fn printed_sign_of_3_2_2_is_unstable() {
        let p = VibrationParams::default();
        let (jx, dx, jg, hb, h, k1, w02) = (
            p.platform_inertia_x_kgm2,
            p.platform_damping_x_nms,
            p.gyro_inertia_kgm2,
            p.angular_momentum_nms,
            p.gyro_damping_nms,
            p.unloading_gain_nm_per_rad,
            p.schuler_omega0_sq_per_s2,
        );
        let max_re = |sign: f64| {
            // [α, α̇, δ, δ̇, ∫α]
            #[rustfmt::skip]
            let a = SMatrix::<f64, 5, 5>::from_row_slice(&[
                0.0, 1.0, 0.0, 0.0, 0.0,
                0.0, -dx / jx, k1 / jx, hb / jx, 0.0,
                0.0, 0.0, 0.0, 1.0, 0.0,
                0.0, -sign * hb / jg, 0.0, -h / jg, -hb * w02 / jg,
                1.0, 0.0, 0.0, 0.0, 0.0,
            ]);
            let ev = a.complex_eigenvalues();
            eprintln!("sign {sign:+}: eigenvalues {:?}", ev.iter().map(|z| (z.re, z.im)).collect::<Vec<_>>());
            ev.iter().map(|z| z.re).fold(f64::NEG_INFINITY, f64::max)
        };
        let (fixed, printed) = (max_re(1.0), max_re(-1.0));
        eprintln!("largest real part: fixed sign {fixed:.3e} /s, printed sign {printed:.3e} /s");
        assert!(fixed < 1e-6, "fixed sign must be Schuler-neutral: {fixed}");
        assert!(printed > 1.0, "printed sign must diverge: {printed}");
    }

    /// (3.2.9)–(3.2.10): the drift estimate from the precession angles has the simulated mean.
    #[test]
    fn reconstruction_3_2_9_matches_simulated_mean() {
        let p = VibrationParams::default();
        let w = p.omega_rps;
        let mut sim = PlatformVibration::new(p).unwrap();
        // the node's online formation, fed the sampled δ, λ (its differentiator at 20 Hz)
        let bw = 20.0;
        let cfg = crate::measure::precession::FormationConfig {
            gyro: p.gyro_constants(),
            bandwidth_hz: bw,
            max_gap_s: 1.0,
            ..Default::default()
        };
        let mut comp = crate::measure::precession::Reconstructor::new(cfg);
        let (start, n) = (sim.averaging_start_step(), PERIODS as u64 * sim.steps_per_period());
        let (mut exact_sum, mut sampled_sum) = ((0.0, 0.0), (0.0, 0.0));
        let (mut ts, mut alpha_true, mut alpha_hat) = (Vec::new(), Vec::new(), Vec::new());
        while sim.steps() < start + n {
            let k = sim.steps();
            let s = sim.state();
            let formed = comp.push(s.t_s, [s.delta_rad, s.lambda_rad, 0.0]).unwrap();
            if (start..start + n).contains(&k) {
                let r = reconstruct_3_2_9(&p, &s.precession());
                exact_sum.0 += r.drift.delta_rps;
                exact_sum.1 += r.drift.lambda_rps;
                // the formation's drifts act on the axes: [+β̇δ, −α̇λ]
                sampled_sum.0 += formed.nonlinear_drift_rps[0];
                sampled_sum.1 -= formed.nonlinear_drift_rps[1];
                ts.push(s.t_s);
                alpha_true.push(s.alpha_rad);
                alpha_hat.push(formed.first_rad[0]);
            }
            sim.step();
        }
        let mean = sim.mean_drift().unwrap();
        let nf = n as f64;
        let exact = (exact_sum.0 / nf, exact_sum.1 / nf);
        let sampled = (sampled_sum.0 / nf, sampled_sum.1 / nf);
        let closed = systematic_drift_3_2_6(&p);
        eprintln!(
            "mean ε̂_δ: from (3.2.9)–(3.2.10) with exact derivatives {:.6e}, from sampled δ, λ {:.6e}; simulated β̇δ {:.6e}; (3.2.6) {closed:.6e}",
            exact.0, sampled.0, mean.drift.delta_rps
        );
        eprintln!("mean ε̂_λ: exact derivatives {:.6e}, sampled {:.6e}; simulated α̇λ {:.6e}", exact.1, sampled.1, mean.drift.lambda_rps);
        let errs = [
            rel(exact.0, mean.drift.delta_rps),
            rel(sampled.0, mean.drift.delta_rps),
            rel(exact.1, mean.drift.lambda_rps),
            rel(sampled.1, mean.drift.lambda_rps),
        ];
        eprintln!(
            "relative errors vs simulated mean [ε̂_δ exact, ε̂_δ sampled, ε̂_λ exact, ε̂_λ sampled] = {:?}",
            errs.map(|e| format!("{e:.2e}"))
        );
        assert!(errs.iter().all(|&e| e < 0.05), "{errs:?}");
        let (ht, hh) = (fit(&ts, &alpha_true, w), fit(&ts, &alpha_hat, w));
        // the differentiator's own phase lag at ω (second-order Butterworth at ω_c)
        let r = w / (2.0 * PI * bw);
        let lag = (std::f64::consts::SQRT_2 * r).atan2(1.0 - r * r);
        let (ea, ep) = (rel(hh.amplitude(), ht.amplitude()), phase_diff(hh.phase_rad() + lag, ht.phase_rad()));
        eprintln!("α̂ harmonic vs α: amplitude err {ea:.2e}, phase err {ep:+.2e} rad (after the filter's lag {lag:.4} rad)");
        assert!(ea < 0.01 && ep.abs() < 0.01);
    }

    #[test]
    fn bad_parameters_give_typed_errors() {
        let d = VibrationParams::default();
        let key_of = |p: VibrationParams| match PlatformVibration::new(p) {
            Err(VibrationError::BadParameter { key, .. }) => key,
            Err(VibrationError::UnstableNutation { axis, .. }) => axis,
            Ok(_) => "ok",
        };
        let cases: [(VibrationParams, &str); 12] = [
            (VibrationParams { omega_rps: 0.0, ..d }, "vibration.omega_rps"),
            (VibrationParams { omega_rps: -3.0, ..d }, "vibration.omega_rps"),
            (VibrationParams { omega_rps: f64::NAN, ..d }, "vibration.omega_rps"),
            (VibrationParams { omega_rps: 1e-12, ..d }, "vibration.omega_rps"),
            (VibrationParams { angular_momentum_nms: 0.0, ..d }, "vibration.angular_momentum_nms"),
            (VibrationParams { angular_momentum_nms: -1.0, ..d }, "vibration.angular_momentum_nms"),
            (VibrationParams { gyro_damping_nms: f64::NAN, ..d }, "vibration.gyro_damping_nms"),
            (VibrationParams { platform_inertia_y_kgm2: f64::INFINITY, ..d }, "vibration.platform_inertia_y_kgm2"),
            (VibrationParams { moment_x_amplitude_nm: f64::NAN, ..d }, "vibration.moment_x_amplitude_nm"),
            (VibrationParams { step_s: Some(-1e-3), ..d }, "vibration.step_s"),
            (VibrationParams { settle_s: -1.0, ..d }, "vibration.settle_s"),
            // Too little gyro damping for this unloading gain: the nutation mode grows.
            (VibrationParams { gyro_damping_nms: 0.005, platform_damping_x_nms: 0.0, platform_damping_y_nms: 0.0, ..d }, "x"),
        ];
        for (p, want) in cases {
            let got = key_of(p);
            eprintln!("{want:>40} ← {}", PlatformVibration::new(p).err().map(|e| e.to_string()).unwrap_or_default());
            assert_eq!(got, want);
        }
        // Closed forms never panic on bad input (they return non-finite values instead).
        let nan = VibrationParams { omega_rps: f64::NAN, angular_momentum_nms: 0.0, ..d };
        let _ = (systematic_drift_3_2_6(&nan), alpha_3_2_5(&nan), delta_3_2_4_polar(&nan), linear_steady_state(&nan));
        // Scenario files: defaults fill in, unknown keys are refused, `.nan` is caught by validate.
        let p: VibrationParams = serde_yaml_ng::from_str("omega_rps: 12.0\nstep_s: 1.0e-4\n").unwrap();
        assert_eq!((p.omega_rps, p.step_s, p.angular_momentum_nms), (12.0, Some(1e-4), d.angular_momentum_nms));
        assert!(serde_yaml_ng::from_str::<VibrationParams>("omega: 12.0\n").is_err());
        let p: VibrationParams = serde_yaml_ng::from_str("gyro_inertia_kgm2: .nan\n").unwrap();
        assert!(matches!(p.validate(), Err(VibrationError::BadParameter { key: "vibration.gyro_inertia_kgm2", .. })));
    }
}
