//! Platform angles from the gyros' precession angles, formed online from sampled pick-offs
//! (monograph §2.2, DIGEST §3), and the instantaneous nonlinear gyroscopic drifts of §3.2
//! (DIGEST §4, §16 V1). The one implementation of the formulas: the simulator's reference
//! reconstruction ([`crate::sim::gyro`]) calls the same functions with the true derivatives.
//!
//! Formulas (DIGEST T13/T14 signs; δ, λ, ϑ the precession angles of gyros 1–3, J the gyro inertia
//! about the precession axis, H the angular momentum, h the viscous damping):
//!
//! ```text
//! Φ₁⁽¹⁾ = −(Jδ̇ + hδ)/H,  Φ₂⁽¹⁾ = (Jλ̇ + hλ)/H,  Φ₃⁽¹⁾ = −(Jϑ̇ + hϑ)/H                 (2.2.3)
//! Φᵢ⁽²⁾ = Φᵢ⁽¹⁾ + ∫ gᵢ dt   (integrands in [`second_integrands`], trapezoidal rule)   (2.2.4)
//! Φ̇ᵢ⁽¹⁾: the same form one derivative up (3.2.10);  drifts Φ̇₂ δ on α, −Φ̇₁ λ on β   (§3.2)
//! ```
//!
//! **Zero initial conditions.** (2.2.3) integrates the gyro equations from rest, so the
//! reconstruction is the platform's angle *change* since the gyros' integration began, not the
//! absolute misalignment: `Θ_rec(t) = Θ(t) − Θ(t₀)`. The autonomous source measures it as such
//! (a reference state, [`crate::model::Platform14`]).
//!
//! **Online form** ([`Reconstructor`]): each channel goes through a second-order Butterworth
//! state-variable filter `ÿ = ω_c²(u − y) − √2 ω_c ẏ` with the input linear between samples, which
//! gives the band-limited angle, first and second derivative in phase with each other (so products
//! such as β̇δ keep their mean); bandwidth `bandwidth_hz`. Samples must come at least at twice the
//! bandwidth (Nyquist for the differentiator); slower, stuck (bit-identical), non-finite or
//! backwards samples are refused with the reason.

use crate::config::ConfigError;
use serde::{Deserialize, Serialize};
use std::f64::consts::SQRT_2;
use thiserror::Error;

/// Gyro constants (SI). Defaults: J = 1e-3 kg·m², H = 1 kg·m²/s, h = 0.1 kg·m²/s (so the
/// precession angles are ≈ H/h = 10 × the platform angles, the regime of DIGEST check j).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GyroConstants {
    /// J, inertia about the precession axis, kg·m², > 0.
    pub inertia_kgm2: f64,
    /// H, angular momentum, kg·m²/s (N·m·s), > 0.
    pub angular_momentum: f64,
    /// h, viscous damping about the precession axis, N·m·s, > 0.
    pub damping: f64,
}

impl Default for GyroConstants {
    fn default() -> Self {
        GyroConstants { inertia_kgm2: 1e-3, angular_momentum: 1.0, damping: 0.1 }
    }
}

impl GyroConstants {
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        for (k, v) in [("inertia_kgm2", self.inertia_kgm2), ("angular_momentum", self.angular_momentum), ("damping", self.damping)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(ConfigError::new(format!("{prefix}.{k}"), format!("must be finite and > 0, got {v}")));
            }
        }
        Ok(())
    }
}

/// (2.2.3) from the precession angles `x` and their rates `v` (gyro order δ, λ, ϑ). Called with
/// (rates, accelerations) it is (3.2.10), the platform rates.
pub fn first_approximation(c: &GyroConstants, x: [f64; 3], v: [f64; 3]) -> [f64; 3] {
    let GyroConstants { inertia_kgm2: j, angular_momentum: hb, damping: h } = *c;
    [-(j * v[0] + h * x[0]) / hb, (j * v[1] + h * x[1]) / hb, -(j * v[2] + h * x[2]) / hb]
}

/// Integrands of (2.2.4): the first approximation put back into the neglected right-hand sides.
pub fn second_integrands(c: &GyroConstants, x: [f64; 3], v: [f64; 3], a: [f64; 3]) -> [f64; 3] {
    let GyroConstants { inertia_kgm2: j, angular_momentum: hb, damping: h } = *c;
    // J·(second derivative) + h·(first) for each gyro, and J·(first) + h·(angle)
    let m = |i: usize| j * a[i] + h * v[i];
    let n = |i: usize| j * v[i] + h * x[i];
    [(m(1) * x[0] - m(2) * n(1) / hb) / hb, (m(0) * x[1] + m(2) * n(0) / hb) / hb, (m(1) * x[2] + m(0) * n(1) / hb) / hb]
}

/// The instantaneous nonlinear drifts of §3.2 as they move the platform axes of gyros 1 and 2:
/// `[Φ̇₂·δ, −Φ̇₁·λ]` (β̂̇δ and −α̂̇λ in the monograph's names; the signs are those of (2.2.1), whose
/// second approximation (2.2.4) integrates exactly these terms), rad/s, from the platform rates
/// `rate` (gyro order) and the angles `x`.
pub fn nonlinear_drifts(rate: [f64; 3], x: [f64; 3]) -> [f64; 2] {
    [rate[1] * x[0], -rate[0] * x[1]]
}

/// Which gyro channel gives which platform axis, with its sign (DIGEST T16: hardware-specific).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AxisMap {
    /// Gyro channel (0 = δ, 1 = λ, 2 = ϑ) of α (about east), β (about north), ψ (azimuth).
    /// Default [0, 1, 2] (the simulator's wiring).
    pub gyro_of_axis: [usize; 3],
    /// Sign of each axis' reconstruction, ±1. Default [1, 1, 1].
    pub sign_of_axis: [f64; 3],
}

impl Default for AxisMap {
    fn default() -> Self {
        AxisMap { gyro_of_axis: [0, 1, 2], sign_of_axis: [1.0; 3] }
    }
}

impl AxisMap {
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        let g = self.gyro_of_axis;
        if g.iter().any(|&i| i > 2) || g[0] == g[1] || g[1] == g[2] || g[0] == g[2] {
            return Err(ConfigError::new(format!("{prefix}.gyro_of_axis"), format!("must be a permutation of [0, 1, 2], got {g:?}")));
        }
        if self.sign_of_axis.iter().any(|&s| s != 1.0 && s != -1.0) {
            return Err(ConfigError::new(
                format!("{prefix}.sign_of_axis"),
                format!("each sign must be 1 or -1, got {:?}", self.sign_of_axis),
            ));
        }
        Ok(())
    }

    /// Gyro-ordered values to (α, β, ψ).
    pub fn to_axes(&self, g: [f64; 3]) -> [f64; 3] {
        std::array::from_fn(|k| self.sign_of_axis[k] * g[self.gyro_of_axis[k]])
    }
}

/// Settings of the online formation (`filter.precession.formation`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FormationConfig {
    pub gyro: GyroConstants,
    pub axes: AxisMap,
    /// Bandwidth of the differentiator, Hz (> 0). The pick-offs must be sampled at ≥ 2× this.
    /// Default 5 (passes the §3.2 vibration band of a few rad/s with < 0.1 % amplitude loss).
    pub bandwidth_hz: f64,
    /// This many consecutive bit-identical samples mean a stuck pick-off. Default 50.
    pub stuck_samples: usize,
    /// A gap longer than this restarts the formation (derivatives and integral from scratch), s.
    /// Default 1.
    pub max_gap_s: f64,
    /// Largest |precession angle| a pick-off can give, rad (the gyros' stops); beyond it a sample
    /// is refused. Default 0.5.
    pub max_abs_angle_rad: f64,
}

impl Default for FormationConfig {
    fn default() -> Self {
        FormationConfig {
            gyro: GyroConstants::default(),
            axes: AxisMap::default(),
            bandwidth_hz: 5.0,
            stuck_samples: 50,
            max_gap_s: 1.0,
            max_abs_angle_rad: 0.5,
        }
    }
}

impl FormationConfig {
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        self.gyro.validate(&format!("{prefix}.gyro"))?;
        self.axes.validate(&format!("{prefix}.axes"))?;
        if !(self.bandwidth_hz.is_finite() && self.bandwidth_hz > 0.0 && self.bandwidth_hz <= 1000.0) {
            return Err(ConfigError::new(format!("{prefix}.bandwidth_hz"), "must be in (0, 1000] Hz"));
        }
        if !(self.max_abs_angle_rad.is_finite() && self.max_abs_angle_rad > 0.0 && self.max_abs_angle_rad <= std::f64::consts::PI) {
            return Err(ConfigError::new(format!("{prefix}.max_abs_angle_rad"), "must be in (0, π]"));
        }
        if self.stuck_samples < 2 {
            return Err(ConfigError::new(format!("{prefix}.stuck_samples"), "must be ≥ 2"));
        }
        if !(self.max_gap_s.is_finite() && self.max_gap_s > 0.0) {
            return Err(ConfigError::new(format!("{prefix}.max_gap_s"), "must be finite and > 0"));
        }
        if self.max_gap_s < self.max_interval_s() {
            return Err(ConfigError::new(
                format!("{prefix}.max_gap_s"),
                format!("must be ≥ the longest usable sample interval {} s", self.max_interval_s()),
            ));
        }
        Ok(())
    }

    /// The longest sample interval the differentiator can use, s (Nyquist at the bandwidth).
    pub fn max_interval_s(&self) -> f64 {
        0.5 / self.bandwidth_hz
    }
}

/// Why a pick-off sample was refused.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum FormationError {
    #[error("precession angle {channel} is not finite")]
    NonFinite { channel: usize },
    #[error("precession angle {channel} = {value} rad is beyond the pick-off's ±{max} rad")]
    OutOfRange { channel: usize, value: f64, max: f64 },
    #[error("stamp {t_s} s is not after the previous {previous_s} s")]
    NotIncreasing { t_s: f64, previous_s: f64 },
    #[error(
        "sampled too slowly for the differentiator: {interval_s:.4} s between samples, at most {max_s:.4} s at bandwidth_hz = {bandwidth_hz} (lower the bandwidth or raise the rate)"
    )]
    TooSlow { interval_s: f64, max_s: f64, bandwidth_hz: f64 },
    #[error("pick-off stuck: {samples} bit-identical samples in a row")]
    Stuck { samples: usize },
}

/// One channel of the band-limited differentiator.
#[derive(Clone, Copy, Debug, Default)]
struct Svf {
    y: f64,
    dy: f64,
    u: f64,
}

impl Svf {
    fn accel(&self, wc: f64, u: f64, y: f64, dy: f64) -> f64 {
        wc * wc * (u - y) - SQRT_2 * wc * dy
    }

    /// Advance over `dt` with the input going linearly from the last sample to `u1` (RK4 in
    /// sub-steps of ω_c·h ≤ 0.5).
    fn step(&mut self, wc: f64, dt: f64, u1: f64) {
        let n = ((wc * dt / 0.5).ceil() as usize).clamp(1, 10_000);
        let h = dt / n as f64;
        let u0 = self.u;
        let u_at = |s: f64| u0 + (u1 - u0) * (s / dt);
        let (mut y, mut v) = (self.y, self.dy);
        for k in 0..n {
            let s = k as f64 * h;
            let (ua, um, ub) = (u_at(s), u_at(s + 0.5 * h), u_at(s + h));
            let (k1y, k1v) = (v, self.accel(wc, ua, y, v));
            let (k2y, k2v) = (v + 0.5 * h * k1v, self.accel(wc, um, y + 0.5 * h * k1y, v + 0.5 * h * k1v));
            let (k3y, k3v) = (v + 0.5 * h * k2v, self.accel(wc, um, y + 0.5 * h * k2y, v + 0.5 * h * k2v));
            let (k4y, k4v) = (v + h * k3v, self.accel(wc, ub, y + h * k3y, v + h * k3v));
            y += h / 6.0 * (k1y + 2.0 * k2y + 2.0 * k3y + k4y);
            v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v);
        }
        self.y = y;
        self.dy = v;
        self.u = u1;
    }
}

/// What the formation gives at one pick-off sample.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Formed {
    pub t_s: f64,
    /// (2.2.3) on the platform axes (α, β, ψ), rad.
    pub first_rad: [f64; 3],
    /// (2.2.4) on the platform axes, rad.
    pub second_rad: [f64; 3],
    /// Platform rates (3.2.10) on the platform axes, rad/s.
    pub rate_rps: [f64; 3],
    /// Instantaneous nonlinear drifts `[ε̂_δ, ε̂_λ]` (§3.2), rad/s, as they act on the axes of
    /// gyros 1 and 2 (α, β with the default map).
    pub nonlinear_drift_rps: [f64; 2],
    /// Time since the formation (re)started, s: the filter's settling is ≈ 3/ω_c.
    pub age_s: f64,
    /// Group delay of the differentiator at low frequency, √2/ω_c, s: the formed values are the
    /// angles of `t_s − delay_s` (45 ms at 5 Hz; what a fast vibration's phase must account for).
    pub delay_s: f64,
}

/// The online reconstruction of the platform angles from sampled precession angles.
#[derive(Clone, Debug)]
pub struct Reconstructor {
    cfg: FormationConfig,
    wc: f64,
    ch: [Svf; 3],
    integral: [f64; 3],
    last_integrand: [f64; 3],
    last_t_s: Option<f64>,
    start_t_s: f64,
    last_raw: [f64; 3],
    same: usize,
    /// Restarts after a gap.
    pub restarts: u64,
}

impl Reconstructor {
    /// `cfg` must have passed [`FormationConfig::validate`].
    pub fn new(cfg: FormationConfig) -> Self {
        Reconstructor {
            wc: 2.0 * std::f64::consts::PI * cfg.bandwidth_hz,
            cfg,
            ch: [Svf::default(); 3],
            integral: [0.0; 3],
            last_integrand: [0.0; 3],
            last_t_s: None,
            start_t_s: f64::NAN,
            last_raw: [f64::NAN; 3],
            same: 0,
            restarts: 0,
        }
    }

    pub fn config(&self) -> &FormationConfig {
        &self.cfg
    }

    /// Forget everything (the next sample starts from rest).
    pub fn restart(&mut self) {
        let restarts = self.restarts + u64::from(self.last_t_s.is_some());
        *self = Reconstructor::new(self.cfg);
        self.restarts = restarts;
    }

    /// Band-limited angle, rate and acceleration of each gyro channel (gyro order).
    fn channels(&self, u: [f64; 3]) -> ([f64; 3], [f64; 3], [f64; 3]) {
        let x = self.ch.map(|c| c.y);
        let v = self.ch.map(|c| c.dy);
        let a = std::array::from_fn(|i| self.ch[i].accel(self.wc, u[i], self.ch[i].y, self.ch[i].dy));
        (x, v, a)
    }

    /// Feed the next sample (in stamp order). A refused sample leaves the formation as it was,
    /// except a stuck run and a too-slow interval, which restart it (from that sample).
    pub fn push(&mut self, t_s: f64, angles_rad: [f64; 3]) -> Result<Formed, FormationError> {
        if let Some(channel) = angles_rad.iter().position(|a| !a.is_finite()) {
            return Err(FormationError::NonFinite { channel });
        }
        if let Some(channel) = angles_rad.iter().position(|a| a.abs() > self.cfg.max_abs_angle_rad) {
            return Err(FormationError::OutOfRange { channel, value: angles_rad[channel], max: self.cfg.max_abs_angle_rad });
        }
        if !t_s.is_finite() {
            return Err(FormationError::NotIncreasing { t_s, previous_s: self.last_t_s.unwrap_or(f64::NAN) });
        }
        if angles_rad == self.last_raw {
            self.same += 1;
            if self.same + 1 >= self.cfg.stuck_samples {
                let samples = self.same + 1;
                self.restart();
                self.last_raw = angles_rad;
                self.same = samples - 1;
                return Err(FormationError::Stuck { samples });
            }
        } else {
            self.same = 0;
        }
        self.last_raw = angles_rad;
        let c = self.cfg.gyro;
        match self.last_t_s {
            Some(prev) if t_s <= prev => return Err(FormationError::NotIncreasing { t_s, previous_s: prev }),
            Some(prev) if t_s - prev > self.cfg.max_gap_s => {
                self.restart();
                return self.push(t_s, angles_rad);
            }
            // (a relative tolerance for stamps accumulated in floating point at exactly 2× bandwidth)
            Some(prev) if t_s - prev > self.cfg.max_interval_s() * (1.0 + 1e-6) => {
                // refused, and the formation starts over from this sample: the samples after a
                // short gap are usable again, a slow stream stays refused sample by sample
                let e = FormationError::TooSlow {
                    interval_s: t_s - prev,
                    max_s: self.cfg.max_interval_s(),
                    bandwidth_hz: self.cfg.bandwidth_hz,
                };
                self.restart();
                self.push(t_s, angles_rad)?;
                return Err(e);
            }
            Some(prev) => {
                let dt = t_s - prev;
                for i in 0..3 {
                    self.ch[i].step(self.wc, dt, angles_rad[i]);
                }
                let (x, v, a) = self.channels(angles_rad);
                let g = second_integrands(&c, x, v, a);
                for i in 0..3 {
                    self.integral[i] += 0.5 * dt * (g[i] + self.last_integrand[i]);
                }
                self.last_integrand = g;
            }
            None => {
                for i in 0..3 {
                    self.ch[i] = Svf { y: angles_rad[i], dy: 0.0, u: angles_rad[i] };
                }
                self.start_t_s = t_s;
                let (x, v, a) = self.channels(angles_rad);
                self.last_integrand = second_integrands(&c, x, v, a);
            }
        }
        self.last_t_s = Some(t_s);
        let (x, v, a) = self.channels(angles_rad);
        let first = first_approximation(&c, x, v);
        let rate = first_approximation(&c, v, a);
        let second: [f64; 3] = std::array::from_fn(|i| first[i] + self.integral[i]);
        let map = &self.cfg.axes;
        Ok(Formed {
            t_s,
            first_rad: map.to_axes(first),
            second_rad: map.to_axes(second),
            rate_rps: map.to_axes(rate),
            nonlinear_drift_rps: nonlinear_drifts(rate, x),
            age_s: t_s - self.start_t_s,
            delay_s: SQRT_2 / self.wc,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> FormationConfig {
        FormationConfig::default()
    }

    /// A sinusoid well inside the band comes out with its derivatives (after the settling), with
    /// the filter's delay √2/ω_c accounted for.
    #[test]
    fn differentiator_passes_the_band() {
        let mut c = cfg();
        c.bandwidth_hz = 20.0;
        let mut r = Reconstructor::new(c);
        let (amp, w, dt) = (1e-2, 2.0, 1e-3);
        let delay = SQRT_2 / (2.0 * std::f64::consts::PI * 20.0);
        let mut worst = [0.0f64; 2];
        for k in 0..5000 {
            let t = k as f64 * dt;
            r.push(t, [amp * (w * t).sin(), 0.0, 0.0]).unwrap();
            if t > 1.0 {
                let x = r.ch[0];
                let td = t - delay;
                worst[0] = worst[0].max((x.y - amp * (w * td).sin()).abs() / amp);
                worst[1] = worst[1].max((x.dy - amp * w * (w * td).cos()).abs() / (amp * w));
            }
        }
        assert!(worst[0] < 2e-3 && worst[1] < 2e-3, "relative errors {worst:?}");
    }

    #[test]
    fn refuses_bad_samples_with_the_reason() {
        let mut r = Reconstructor::new(cfg());
        assert!(matches!(r.push(0.0, [f64::NAN, 0.0, 0.0]), Err(FormationError::NonFinite { channel: 0 })));
        r.push(0.0, [1e-3, 2e-3, 3e-3]).unwrap();
        assert!(matches!(r.push(0.0, [1e-3, 2e-3, 3.1e-3]), Err(FormationError::NotIncreasing { .. })));
        assert!(matches!(r.push(0.5, [1e-3, 2e-3, 3.2e-3]), Err(FormationError::TooSlow { .. })));
        // the formation restarted from the refused sample: the stream after the gap is usable
        assert!(r.push(0.51, [1e-3, 2e-3, 3.25e-3]).is_ok());
        assert!(matches!(r.push(0.9, [1e-3, 2e-3, 3.2e-3]), Err(FormationError::TooSlow { .. })));
        assert!(matches!(r.push(1.3, [1e-3, 2e-3, 3.1e-3]), Err(FormationError::TooSlow { .. })));
        // a gap beyond max_gap_s restarts without a refusal
        assert!(r.push(2.5, [1e-3, 2e-3, 3.3e-3]).is_ok());
        assert_eq!(r.restarts, 4);
        let mut stuck = None;
        for k in 1..100 {
            if let Err(e) = r.push(2.5 + k as f64 * 0.01, [1e-3, 2e-3, 3.3e-3]) {
                stuck = Some((k, e));
                break;
            }
        }
        let (k, e) = stuck.expect("stuck detected");
        assert_eq!(e, FormationError::Stuck { samples: 50 });
        assert_eq!(k, 49);
    }

    #[test]
    fn axis_map_validates_and_maps() {
        let m = AxisMap { gyro_of_axis: [1, 0, 2], sign_of_axis: [1.0, -1.0, 1.0] };
        assert!(m.validate("x").is_ok());
        assert_eq!(m.to_axes([1.0, 2.0, 3.0]), [2.0, -1.0, 3.0]);
        assert!(AxisMap { gyro_of_axis: [0, 0, 2], ..m }.validate("x").unwrap_err().key.ends_with("gyro_of_axis"));
        assert!(AxisMap { sign_of_axis: [1.0, 0.5, 1.0], ..m }.validate("x").unwrap_err().key.ends_with("sign_of_axis"));
        let mut c = cfg();
        c.gyro.damping = 0.0;
        assert_eq!(c.validate("f").unwrap_err().key, "f.gyro.damping");
    }
}
