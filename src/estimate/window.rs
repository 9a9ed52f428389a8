//! Innovation-window sizing from the overload (g-load) seen in GNSS velocity (DIGEST §16 V4).
//!
//! End of §3.1: during a sharp manoeuvre the real system stops matching its model, so the window
//! of innovations that an adaptive estimator averages must shrink. The load factor is
//! `n = |a − g⃗|/g` with `a` the local-level (ENU) acceleration from differences of GNSS velocity,
//! n low-pass filtered; `n = 1` in unaccelerated level flight. The window `N(n)` is monotone
//! non-increasing in the excess `|n − 1|`, bounded by `[n_min, n_max]`, and held at its smallest
//! value for `hold_s` after the excess was last seen (hysteresis against chatter).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use std::cell::RefCell;
use std::rc::Rc;
use thiserror::Error;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum WindowError {
    #[error("window setting `{key}` = {value} is invalid: {why}")]
    BadSetting { key: &'static str, value: f64, why: &'static str },
    #[error("GNSS velocity sample is not finite")]
    NonFiniteVelocity,
    #[error("GNSS velocity time {got_s} s does not follow the previous sample at {prev_s} s")]
    TimeNotIncreasing { prev_s: f64, got_s: f64 },
}

/// How the window follows the overload excess `e = |n − 1|`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum WindowShape {
    /// Two levels: `n_min` while `e > on_excess` (and `hold_s` after `e` fell below
    /// `off_excess`), else `n_max`. `off_excess ≤ on_excess` is the hysteresis band.
    Switch { on_excess: f64, off_excess: f64 },
    /// Linear ramp: `n_max` for `e ≤ lo_excess`, `n_min` for `e ≥ hi_excess`, linear between,
    /// applied to the peak of `e` held over `hold_s`.
    Ramp { lo_excess: f64, hi_excess: f64 },
}

/// Overload-driven window settings (all keys of `window: {policy: overload, …}`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OverloadWindowConfig {
    /// Smallest window (during manoeuvres), samples. Default 3.
    #[serde(default = "d_n_min")]
    pub n_min: usize,
    /// Largest window (steady flight), samples. Default 50.
    #[serde(default = "d_n_max")]
    pub n_max: usize,
    /// Two-level switch or continuous ramp. Default switch at e > 0.5 on, < 0.3 off.
    #[serde(default = "d_shape")]
    pub shape: WindowShape,
    /// Time the small window is held after the manoeuvre, s. Default 120.
    #[serde(default = "d_hold")]
    pub hold_s: f64,
    /// Time constant of the low-pass filter on the GNSS-derived load factor, s. Default 2.
    #[serde(default = "d_tau")]
    pub filter_tau_s: f64,
    /// g used for the load factor, m/s². Default 9.81.
    #[serde(default = "d_g")]
    pub gravity_mps2: f64,
}

fn d_n_min() -> usize {
    3
}
fn d_n_max() -> usize {
    50
}
fn d_shape() -> WindowShape {
    WindowShape::Switch { on_excess: 0.5, off_excess: 0.3 }
}
fn d_hold() -> f64 {
    120.0
}
fn d_tau() -> f64 {
    2.0
}
fn d_g() -> f64 {
    crate::model::GRAVITY_MPS2
}

impl Default for OverloadWindowConfig {
    fn default() -> Self {
        OverloadWindowConfig {
            n_min: d_n_min(),
            n_max: d_n_max(),
            shape: d_shape(),
            hold_s: d_hold(),
            filter_tau_s: d_tau(),
            gravity_mps2: d_g(),
        }
    }
}

impl OverloadWindowConfig {
    pub fn validate(&self) -> Result<(), WindowError> {
        let bad = |key, value: f64, why| Err(WindowError::BadSetting { key, value, why });
        if self.n_min < 1 {
            return bad("n_min", self.n_min as f64, "must be ≥ 1");
        }
        if self.n_max < self.n_min {
            return bad("n_max", self.n_max as f64, "must be ≥ n_min");
        }
        if !(self.hold_s.is_finite() && self.hold_s >= 0.0) {
            return bad("hold_s", self.hold_s, "must be finite and ≥ 0");
        }
        if !(self.filter_tau_s.is_finite() && self.filter_tau_s >= 0.0) {
            return bad("filter_tau_s", self.filter_tau_s, "must be finite and ≥ 0");
        }
        if !(self.gravity_mps2.is_finite() && self.gravity_mps2 > 0.0) {
            return bad("gravity_mps2", self.gravity_mps2, "must be finite and > 0");
        }
        match self.shape {
            WindowShape::Switch { on_excess, off_excess } => {
                if !(on_excess.is_finite() && on_excess > 0.0) {
                    return bad("shape.on_excess", on_excess, "must be finite and > 0");
                }
                if !(off_excess.is_finite() && off_excess >= 0.0 && off_excess <= on_excess) {
                    return bad("shape.off_excess", off_excess, "must be in [0, on_excess]");
                }
            }
            WindowShape::Ramp { lo_excess, hi_excess } => {
                if !(lo_excess.is_finite() && lo_excess >= 0.0) {
                    return bad("shape.lo_excess", lo_excess, "must be finite and ≥ 0");
                }
                if !(hi_excess.is_finite() && hi_excess > lo_excess) {
                    return bad("shape.hi_excess", hi_excess, "must be finite and > lo_excess");
                }
            }
        }
        Ok(())
    }
}

/// Load-factor monitor and window rule. Feed it every GNSS velocity sample; ask it for the window
/// at each filter step.
#[derive(Clone, Debug, PartialEq)]
pub struct OverloadWindow {
    cfg: OverloadWindowConfig,
    last: Option<(f64, Vector3<f64>)>,
    n_filt: Option<f64>,
    load_factor: f64,
    /// Switch: whether the excess is above the off level; ramp: the held peak excess.
    manoeuvring: bool,
    /// Time the excess was last above the off level (switch) or of the held peak (ramp).
    mark_s: Option<f64>,
    peak_excess: f64,
}

impl OverloadWindow {
    pub fn new(cfg: OverloadWindowConfig) -> Result<Self, WindowError> {
        cfg.validate()?;
        Ok(OverloadWindow { cfg, last: None, n_filt: None, load_factor: 1.0, manoeuvring: false, mark_s: None, peak_excess: 0.0 })
    }

    pub fn config(&self) -> &OverloadWindowConfig {
        &self.cfg
    }

    /// Current filtered load factor n (1 before two samples were seen).
    pub fn load_factor(&self) -> f64 {
        self.load_factor
    }

    /// One GNSS velocity sample (ENU, m/s) at `t_s`. Bad samples are rejected without changing state.
    pub fn observe_velocity(&mut self, t_s: f64, vel_enu_mps: [f64; 3]) -> Result<(), WindowError> {
        if !t_s.is_finite() || !vel_enu_mps.iter().all(|v| v.is_finite()) {
            return Err(WindowError::NonFiniteVelocity);
        }
        let v = Vector3::from(vel_enu_mps);
        if let Some((t_prev, v_prev)) = self.last {
            if t_s <= t_prev {
                return Err(WindowError::TimeNotIncreasing { prev_s: t_prev, got_s: t_s });
            }
            let dt = t_s - t_prev;
            let a = (v - v_prev) / dt;
            let g = self.cfg.gravity_mps2;
            // a − g⃗ with g⃗ = (0, 0, −g) in ENU. The scalar n is filtered, not the vector: in a
            // turn the vector rotates and a vector low-pass would shrink it.
            let n_raw = Vector3::new(a.x, a.y, a.z + g).norm() / g;
            let n = match self.n_filt {
                None => n_raw,
                Some(f) => {
                    let alpha = if self.cfg.filter_tau_s == 0.0 { 1.0 } else { -(-dt / self.cfg.filter_tau_s).exp_m1() };
                    f + (n_raw - f) * alpha
                }
            };
            self.n_filt = Some(n);
            self.load_factor = n;
            let excess = (self.load_factor - 1.0).abs();
            match self.cfg.shape {
                WindowShape::Switch { on_excess, off_excess } => {
                    if excess > on_excess || (self.manoeuvring && excess > off_excess) {
                        self.manoeuvring = true;
                        self.mark_s = Some(t_s);
                    } else {
                        self.manoeuvring = false;
                    }
                }
                WindowShape::Ramp { .. } => {
                    let expired = self.mark_s.is_none_or(|m| t_s - m > self.cfg.hold_s);
                    if excess >= self.peak_excess || expired {
                        self.peak_excess = excess;
                        self.mark_s = Some(t_s);
                    }
                }
            }
        }
        self.last = Some((t_s, v));
        Ok(())
    }

    /// Window length at time `t_s` (≥ the last sample's time for the hold to be meaningful).
    pub fn window_at(&self, t_s: f64) -> usize {
        let (lo, hi) = (self.cfg.n_min, self.cfg.n_max);
        match self.cfg.shape {
            WindowShape::Switch { .. } => {
                let held = self.mark_s.is_some_and(|m| self.manoeuvring || t_s - m <= self.cfg.hold_s);
                if held {
                    lo
                } else {
                    hi
                }
            }
            WindowShape::Ramp { lo_excess, hi_excess } => {
                let e =
                    if self.mark_s.is_some_and(|m| t_s - m <= self.cfg.hold_s) { self.peak_excess } else { (self.load_factor - 1.0).abs() };
                let frac = ((e - lo_excess) / (hi_excess - lo_excess)).clamp(0.0, 1.0);
                let n = hi as f64 - (hi - lo) as f64 * frac;
                (n.round() as usize).clamp(lo, hi)
            }
        }
    }
}

/// The GNSS-overload observer: the load factor from GNSS velocity and the window rule on it. It
/// is fed by whoever has the GNSS velocity (the pipeline, evaluate) and read by the estimator
/// whose window it drives. `clone` copies it (a cloned estimator gets its own); `share` hands out
/// the same observer.
#[derive(Debug)]
pub struct OverloadFeed(Rc<RefCell<OverloadWindow>>);

impl Clone for OverloadFeed {
    fn clone(&self) -> Self {
        OverloadFeed(Rc::new(RefCell::new(self.0.borrow().clone())))
    }
}

impl PartialEq for OverloadFeed {
    fn eq(&self, o: &Self) -> bool {
        *self.0.borrow() == *o.0.borrow()
    }
}

impl OverloadFeed {
    pub fn new(cfg: OverloadWindowConfig) -> Result<Self, WindowError> {
        Ok(OverloadFeed(Rc::new(RefCell::new(OverloadWindow::new(cfg)?))))
    }

    /// The same observer (feeding one feeds both).
    pub fn share(&self) -> Self {
        OverloadFeed(Rc::clone(&self.0))
    }

    /// [`OverloadWindow::observe_velocity`].
    pub fn observe_velocity(&self, t_s: f64, vel_enu_mps: [f64; 3]) -> Result<(), WindowError> {
        self.0.borrow_mut().observe_velocity(t_s, vel_enu_mps)
    }

    pub fn load_factor(&self) -> f64 {
        self.0.borrow().load_factor()
    }

    pub fn window_at(&self, t_s: f64) -> usize {
        self.0.borrow().window_at(t_s)
    }

    pub fn config(&self) -> OverloadWindowConfig {
        self.0.borrow().cfg
    }
}

/// Where an estimator's window length comes from.
#[derive(Clone, Debug, PartialEq)]
pub enum WindowSource {
    Fixed(usize),
    Overload(OverloadFeed),
}

impl WindowSource {
    pub fn window_at(&self, t_s: f64) -> usize {
        match self {
            WindowSource::Fixed(n) => *n,
            WindowSource::Overload(o) => o.window_at(t_s),
        }
    }
    pub fn max_window(&self) -> usize {
        match self {
            WindowSource::Fixed(n) => *n,
            WindowSource::Overload(o) => o.config().n_max,
        }
    }
    pub fn load_factor(&self) -> Option<f64> {
        match self {
            WindowSource::Fixed(_) => None,
            WindowSource::Overload(o) => Some(o.load_factor()),
        }
    }
    /// The overload observer driving this window (shared), if it is overload-driven.
    pub fn overload(&self) -> Option<OverloadFeed> {
        match self {
            WindowSource::Fixed(_) => None,
            WindowSource::Overload(o) => Some(o.share()),
        }
    }
    pub fn describe(&self) -> serde_json::Value {
        match self {
            WindowSource::Fixed(n) => serde_json::json!({"policy": "fixed", "n": n}),
            WindowSource::Overload(o) => serde_json::json!({"policy": "overload", "config": o.config()}),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Level coordinated turn at load factor n: horizontal acceleration g·√(n² − 1).
    fn turn_velocity(t: f64, n: f64, speed: f64) -> [f64; 3] {
        let a = 9.81 * (n * n - 1.0).sqrt();
        let w = a / speed;
        [speed * (w * t).cos(), speed * (w * t).sin(), 0.0]
    }

    #[test]
    fn load_factor_of_a_3g_turn_is_3() {
        let mut o = OverloadWindow::new(OverloadWindowConfig::default()).unwrap();
        for i in 0..200 {
            let t = i as f64 * 0.1;
            o.observe_velocity(t, turn_velocity(t, 3.0, 200.0)).unwrap();
        }
        assert!((o.load_factor() - 3.0).abs() < 0.01, "n = {}", o.load_factor());
        assert_eq!(o.window_at(19.9), 3);
    }

    #[test]
    fn switch_holds_then_releases() {
        let cfg = OverloadWindowConfig { hold_s: 10.0, filter_tau_s: 0.0, ..Default::default() };
        let mut o = OverloadWindow::new(cfg).unwrap();
        let mut t = 0.0;
        for _ in 0..10 {
            o.observe_velocity(t, [100.0, 0.0, 0.0]).unwrap();
            t += 1.0;
        }
        assert_eq!(o.window_at(t), 50);
        // vertical pull-up at 2 g: az = +g
        for _ in 0..5 {
            o.observe_velocity(t, [100.0, 0.0, 9.81 * (t - 9.0)]).unwrap();
            t += 1.0;
        }
        assert!((o.load_factor() - 2.0).abs() < 1e-9);
        assert_eq!(o.window_at(t), 3);
        let vz = 9.81 * (t - 10.0);
        let t_end = t;
        for _ in 0..30 {
            o.observe_velocity(t, [100.0, 0.0, vz]).unwrap();
            t += 1.0;
        }
        assert_eq!(o.window_at(t_end + 5.0), 3, "held");
        assert_eq!(o.window_at(t_end + 11.5), 50, "released after hold");
    }

    #[test]
    fn ramp_is_monotone_and_bounded() {
        let cfg = OverloadWindowConfig {
            shape: WindowShape::Ramp { lo_excess: 0.2, hi_excess: 2.0 },
            hold_s: 0.0,
            filter_tau_s: 0.0,
            ..Default::default()
        };
        let mut prev = usize::MAX;
        for k in 0..40 {
            let n = 1.0 + 0.1 * k as f64;
            let mut o = OverloadWindow::new(cfg).unwrap();
            o.observe_velocity(0.0, [0.0, 0.0, 0.0]).unwrap();
            o.observe_velocity(1.0, [0.0, 0.0, 9.81 * (n - 1.0)]).unwrap();
            let w = o.window_at(1.0);
            assert!((3..=50).contains(&w));
            assert!(w <= prev, "non-increasing in n");
            prev = w;
        }
        assert_eq!(prev, 3);
    }

    #[test]
    fn bad_samples_leave_state_untouched() {
        let mut o = OverloadWindow::new(OverloadWindowConfig::default()).unwrap();
        o.observe_velocity(1.0, [1.0, 2.0, 3.0]).unwrap();
        let before = o.clone();
        assert!(o.observe_velocity(0.5, [1.0, 2.0, 3.0]).is_err());
        assert!(o.observe_velocity(2.0, [f64::NAN, 2.0, 3.0]).is_err());
        assert_eq!(o, before);
        assert!(OverloadWindow::new(OverloadWindowConfig { n_min: 10, n_max: 5, ..Default::default() }).is_err());
    }

    #[test]
    fn a_shared_feed_is_one_observer_and_a_clone_is_another() {
        let a = OverloadFeed::new(OverloadWindowConfig::default()).unwrap();
        let (shared, copy) = (a.share(), a.clone());
        for k in 0..40 {
            let t = k as f64 * 0.5;
            a.observe_velocity(t, turn_velocity(t, 3.0, 200.0)).unwrap();
        }
        assert!(a.load_factor() > 2.5);
        assert_eq!(shared.load_factor(), a.load_factor(), "the estimator reads what its holder fed");
        assert_eq!(copy.load_factor(), 1.0, "a cloned estimator's observer is its own");
        assert_eq!(WindowSource::Overload(a.share()).overload().map(|o| o.window_at(20.0)), Some(a.window_at(20.0)));
        assert!(WindowSource::Fixed(5).overload().is_none());
    }
}
