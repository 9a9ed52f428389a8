//! INS error models and their discretisation (no I/O, no clock).
//!
//! Every model is a linear(ised) error model `ẋ = A(t)·x + noise` in SI units (m, s, rad, m/s).
//! The monograph states its numbers in minutes; the conversions live in the configs and tests that
//! reproduce them, never in the models.
//!
//! Noise convention (the seed's, eq. (1.3.4)–(1.3.5)): one step is `x_k = Φ x_{k−1} + G_d w_{k−1}`
//! with `w ~ N(0, Q)`, `Q = diag(q_j)` over the model's named noise channels. `G_d(dt)` is the
//! discrete noise input: accelerometer noise enters velocity errors as `B·dt` (DIGEST T9 (a)), a
//! first-order Gauss–Markov drift enters with the exact gain `√(1 − e^(−2μ dt))` (T11), so that
//! `q_drift` is the drift's stationary variance.

pub mod channel3;
pub mod platform;
pub mod test4;

pub use channel3::{Channel3, Channel3Params};
pub use platform::{Platform10, Platform11, Platform14, Platform8, PlatformParams};
pub use test4::{Test4, Test4Params};

use nalgebra::SMatrix;
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Earth rotation rate, rad/s.
pub const EARTH_RATE_RPS: f64 = 7.292_115e-5;
/// Standard gravity used by the seed's numbers (DIGEST §0 assumes 9.81), m/s².
pub const GRAVITY_MPS2: f64 = 9.81;
/// Spherical-Earth radius, m (DIGEST §0: 6.371e6 gives the 84.4 min Schuler period).
pub const EARTH_RADIUS_M: f64 = 6.371e6;

/// Model errors: a parameter or a condition the model cannot use.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ModelError {
    #[error("model parameter `{name}` = {value} is invalid: {why}")]
    BadParameter { name: &'static str, value: f64, why: &'static str },
    #[error("flight condition `{name}` = {value} is not finite")]
    NonFiniteCondition { name: &'static str, value: f64 },
    #[error("time step {dt_s} s is not positive and finite")]
    BadStep { dt_s: f64 },
    #[error("latitude {lat_rad} rad is too close to a pole for this model (|lat| must be < 89.9°)")]
    PolarLatitude { lat_rad: f64 },
}

/// Trajectory-dependent inputs of the time-varying models; the constant models ignore them.
///
/// The seed uses `f_x, f_y` for two different things (DIGEST §0): here the horizontal specific
/// force is `accel_*` and the angular rate of the navigation trihedron is `rate_*`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FlightConditions {
    /// a_x, east component of the horizontal acceleration (specific force), m/s².
    pub accel_east_mps2: f64,
    /// a_y, north component of the horizontal acceleration, m/s².
    pub accel_north_mps2: f64,
    /// f_x = ω_E = −V_N/R, rate of the navigation trihedron about east, rad/s.
    pub rate_east_rps: f64,
    /// f_y = ω_N = u·cos φ + V_E/R, rad/s.
    pub rate_north_rps: f64,
    /// f_z = ω_U = u·sin φ + (V_E/R)·tan φ, rad/s.
    pub rate_up_rps: f64,
    /// Geodetic latitude φ, rad.
    pub lat_rad: f64,
    /// East ground speed V_x, m/s (platform10's position-error couplings).
    pub vel_east_mps: f64,
    /// North ground speed V_y, m/s.
    pub vel_north_mps: f64,
}

impl FlightConditions {
    /// Conditions of a vehicle moving with `vel_east/north_mps` at `lat_rad` on a spherical
    /// Earth of radius `radius_m`: trihedron rates from DIGEST §2.1, accelerations as given.
    pub fn level(lat_rad: f64, vel_east_mps: f64, vel_north_mps: f64, radius_m: f64) -> Self {
        FlightConditions {
            accel_east_mps2: 0.0,
            accel_north_mps2: 0.0,
            rate_east_rps: -vel_north_mps / radius_m,
            rate_north_rps: EARTH_RATE_RPS * lat_rad.cos() + vel_east_mps / radius_m,
            rate_up_rps: EARTH_RATE_RPS * lat_rad.sin() + vel_east_mps / radius_m * lat_rad.tan(),
            lat_rad,
            vel_east_mps,
            vel_north_mps,
        }
    }

    /// The fields as (name, value) pairs, for validation messages.
    pub fn fields(&self) -> [(&'static str, f64); 8] {
        [
            ("accel_east_mps2", self.accel_east_mps2),
            ("accel_north_mps2", self.accel_north_mps2),
            ("rate_east_rps", self.rate_east_rps),
            ("rate_north_rps", self.rate_north_rps),
            ("rate_up_rps", self.rate_up_rps),
            ("lat_rad", self.lat_rad),
            ("vel_east_mps", self.vel_east_mps),
            ("vel_north_mps", self.vel_north_mps),
        ]
    }

    /// Every field finite, else the first offender.
    pub fn validate(&self) -> Result<(), ModelError> {
        for (name, value) in self.fields() {
            if !value.is_finite() {
                return Err(ModelError::NonFiniteCondition { name, value });
            }
        }
        Ok(())
    }
}

/// How `Φ = e^(A·dt)` is formed for one step.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Discretisation {
    /// The seed's `Φ = I + A·dt` (first order; Schuler loop grows, DIGEST T10) with the seed's
    /// Markov noise gain `√(2μ·dt)`.
    FirstOrder,
    /// Truncated Taylor series of `e^(A·dt)` to order 4 (relative error ~ (ρ·dt)⁴/120 for spectral
    /// radius ρ: 3·10⁻⁷ for the Schuler loop at dt = 60 s),
    /// fast enough for per-step time-varying models.
    Taylor4,
    /// Matrix exponential by balancing, scaling and squaring with a degree-16 Taylor core on
    /// ‖A·dt/2ˢ‖₁ ≤ 1/4 (truncation < 1e-20 relative): exact to rounding.
    #[default]
    Exact,
}

/// `Φ` for one step of length `dt_s` from the continuous system matrix. The caller has checked
/// that `a` and `dt_s` are finite (Padé's LU would otherwise fail).
pub fn transition<const N: usize>(a: &SMatrix<f64, N, N>, dt_s: f64, method: Discretisation) -> SMatrix<f64, N, N> {
    let ad = a * dt_s;
    match method {
        Discretisation::FirstOrder => SMatrix::<f64, N, N>::identity() + ad,
        Discretisation::Taylor4 => {
            // Horner: I + Ad(I + Ad/2(I + Ad/3(I + Ad/4)))
            let i = SMatrix::<f64, N, N>::identity();
            let mut acc = i + ad / 4.0;
            acc = i + (ad * acc) / 3.0;
            acc = i + (ad * acc) / 2.0;
            i + ad * acc
        }
        Discretisation::Exact => expm(&ad),
    }
}

/// `e^X` by balancing, scaling and squaring: `B = D⁻¹XD` (D powers of two, so exact) evens out
/// the INS models' mixed units (g·dt ≈ 600 next to 1/R ≈ 1e-7), then `B/2ˢ` with ‖·‖₁ ≤ 1/4,
/// degree-16 Taylor, `s` squarings, and `e^X = D e^B D⁻¹`. The caller guarantees a finite X.
pub fn expm<const N: usize>(x: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    let (b, d) = balance(x);
    let eb = expm_core(&b);
    let mut out = eb;
    for i in 0..N {
        for j in 0..N {
            out[(i, j)] = eb[(i, j)] * d[i] / d[j];
        }
    }
    out
}

/// Parlett–Reinsch balancing with powers of two: returns `B = D⁻¹XD` and diag(D).
fn balance<const N: usize>(x: &SMatrix<f64, N, N>) -> (SMatrix<f64, N, N>, [f64; N]) {
    let mut b = *x;
    let mut d = [1.0f64; N];
    for _ in 0..32 {
        let mut converged = true;
        for i in 0..N {
            let c: f64 = (0..N).filter(|&k| k != i).map(|k| b[(k, i)].abs()).sum();
            let r: f64 = (0..N).filter(|&k| k != i).map(|k| b[(i, k)].abs()).sum();
            if c == 0.0 || r == 0.0 {
                continue;
            }
            // f = 2^round(½·log2(r/c)) makes column and row sums meet
            let f = 2f64.powi((0.5 * (r / c).log2()).round() as i32);
            if f != 1.0 && (c * f + r / f) < 0.95 * (c + r) {
                converged = false;
                d[i] *= f;
                for k in 0..N {
                    b[(k, i)] *= f;
                    b[(i, k)] /= f;
                }
            }
        }
        if converged {
            break;
        }
    }
    (b, d)
}

fn expm_core<const N: usize>(x: &SMatrix<f64, N, N>) -> SMatrix<f64, N, N> {
    let norm1 = (0..N).map(|j| x.column(j).iter().map(|v| v.abs()).sum::<f64>()).fold(0.0, f64::max);
    if !norm1.is_finite() {
        // nothing finite to compute; the callers check the result and refuse the step
        return SMatrix::from_element(f64::NAN);
    }
    let mut s = 0i32;
    if norm1 > 0.25 {
        s = (norm1 / 0.25).log2().ceil() as i32;
    }
    let xs = x / 2f64.powi(s);
    let i = SMatrix::<f64, N, N>::identity();
    let mut acc = i + xs / 16.0;
    for k in (1..16).rev() {
        acc = i + (xs * acc) / k as f64;
    }
    for _ in 0..s {
        acc = acc * acc;
    }
    acc
}

/// Gain of a first-order Gauss–Markov process's driving noise per step, for a process with
/// stationary variance 1 and inverse correlation time `mu_per_s`.
pub fn markov_noise_gain(mu_per_s: f64, dt_s: f64, method: Discretisation) -> f64 {
    match method {
        // the seed's A·T·√(2β) with the time unit absorbed (DIGEST T11): √(2 μ dt)
        Discretisation::FirstOrder => (2.0 * mu_per_s * dt_s).sqrt(),
        _ => (-(-2.0 * mu_per_s * dt_s).exp_m1()).sqrt(),
    }
}

/// A linear INS error model with `N` states driven by `W` noise channels.
pub trait ErrorModel<const N: usize, const W: usize> {
    /// Short identifier used in configs and reports (`channel3`, `platform8`, …).
    fn name(&self) -> &'static str;
    /// State names in state order (units in the model's docs).
    fn state_names(&self) -> [&'static str; N];
    /// Noise-channel names in channel order.
    fn noise_names(&self) -> [&'static str; W];
    /// Noise channels that share one unknown intensity for estimators that learn `Q`
    /// (e.g. both accelerometers, all three drifts): the group index of each channel.
    fn noise_groups(&self) -> [usize; W];
    /// Continuous system matrix `A(t)` at the given conditions (validated by the caller).
    fn system_matrix(&self, cond: &FlightConditions) -> SMatrix<f64, N, N>;
    /// Discrete noise input `G_d(dt)`.
    fn noise_input(&self, dt_s: f64, method: Discretisation) -> SMatrix<f64, N, W>;
    /// Checks the conditions this model depends on (finite; latitude off the pole where used).
    fn check_conditions(&self, cond: &FlightConditions) -> Result<(), ModelError> {
        cond.validate()
    }
}

/// Number of distinct noise groups.
pub fn group_count<const W: usize>(groups: &[usize; W]) -> usize {
    groups.iter().copied().max().map_or(0, |g| g + 1)
}

/// Checks a model parameter: finite and strictly positive.
pub(crate) fn positive(name: &'static str, value: f64) -> Result<f64, ModelError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(ModelError::BadParameter { name, value, why: "must be finite and > 0" })
    }
}

/// Checks a model parameter: finite and ≥ 0.
pub(crate) fn non_negative(name: &'static str, value: f64) -> Result<f64, ModelError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(ModelError::BadParameter { name, value, why: "must be finite and ≥ 0" })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Matrix2;

    /// DIGEST T10: the first-order Schuler block has |eig| = √(1 + ω₀²T²), so an oscillation
    /// grows ×5.25 over 10 h at T = 1 min; the exact transition keeps it bounded.
    #[test]
    fn first_order_schuler_growth_matches_digest_t10() {
        let w0_sq = GRAVITY_MPS2 / EARTH_RADIUS_M;
        let a = Matrix2::new(0.0, -GRAVITY_MPS2, 1.0 / EARTH_RADIUS_M, 0.0);
        let dt = 60.0;
        let steps = 600; // 10 h
        let grow = |m: Discretisation| {
            let phi = transition(&a, dt, m);
            let mut x = nalgebra::Vector2::new(1.0, 0.0);
            // energy-like invariant of the Schuler loop: δV² + (gφ)²/ω₀²·… use δV² + g R φ²
            let norm = |x: &nalgebra::Vector2<f64>| (x[0] * x[0] + GRAVITY_MPS2 * EARTH_RADIUS_M * x[1] * x[1]).sqrt();
            let n0 = norm(&x);
            for _ in 0..steps {
                x = phi * x;
            }
            norm(&x) / n0
        };
        let g_first = grow(Discretisation::FirstOrder);
        let expected = (1.0 + w0_sq * dt * dt).powf(steps as f64 / 2.0);
        assert!((g_first - expected).abs() / expected < 1e-9, "first order {g_first} vs {expected}");
        assert!((g_first - 5.25).abs() < 0.02, "DIGEST T10 says ×5.25, got {g_first}");
        let g_exact = grow(Discretisation::Exact);
        assert!((g_exact - 1.0).abs() < 1e-9, "exact transition must conserve the Schuler energy, got {g_exact}");
        let g_taylor = grow(Discretisation::Taylor4);
        assert!((g_taylor - 1.0).abs() < 1e-4, "Taylor-4 growth {g_taylor}");
    }

    /// expm against closed forms: rotation (skew) and a diagonal with a large norm.
    #[test]
    fn expm_closed_forms() {
        let th = 2.5;
        let r = expm(&Matrix2::new(0.0, -th, th, 0.0));
        assert!((r - Matrix2::new(th.cos(), -th.sin(), th.sin(), th.cos())).abs().max() < 1e-14);
        let d = expm(&Matrix2::new(-30.0, 0.0, 0.0, 3.0));
        assert!(((d[(0, 0)] - (-30f64).exp()) / (-30f64).exp()).abs() < 1e-12);
        assert!(((d[(1, 1)] - 3f64.exp()) / 3f64.exp()).abs() < 1e-13);
    }

    #[test]
    fn taylor4_matches_exact_for_small_steps() {
        let a = Matrix2::new(-1e-4, -GRAVITY_MPS2, 1.0 / EARTH_RADIUS_M, -2e-4);
        let e = transition(&a, 60.0, Discretisation::Exact);
        let t = transition(&a, 60.0, Discretisation::Taylor4);
        for (x, y) in e.iter().zip(t.iter()) {
            assert!((x - y).abs() <= 1e-6 * x.abs().max(1e-3), "{e} vs {t}");
        }
    }

    #[test]
    fn markov_gain_exact_and_seed_forms_agree_at_small_mu_dt() {
        let mu = 0.01 / 60.0;
        let exact = markov_noise_gain(mu, 60.0, Discretisation::Exact);
        let seed = markov_noise_gain(mu, 60.0, Discretisation::FirstOrder);
        assert!((exact - (1.0f64 - (-0.02f64).exp()).sqrt()).abs() < 1e-15);
        assert!((exact / seed - 1.0).abs() < 0.006);
    }

    #[test]
    fn level_conditions_are_earth_rate_at_rest() {
        let c = FlightConditions::level(0.5, 0.0, 0.0, EARTH_RADIUS_M);
        assert_eq!(c.rate_east_rps, 0.0);
        assert!((c.rate_north_rps - EARTH_RATE_RPS * 0.5f64.cos()).abs() < 1e-18);
        assert!((c.rate_up_rps - EARTH_RATE_RPS * 0.5f64.sin()).abs() < 1e-18);
        let bad = FlightConditions { lat_rad: f64::NAN, ..c };
        assert!(matches!(bad.validate(), Err(ModelError::NonFiniteCondition { name: "lat_rad", .. })));
    }
}
