//! Flight trajectory over a spherical Earth from timed segments (issue 3, item 1).
//!
//! Point-mass kinematics in the local-level ENU frame, yaw per REP-103 (0 = east, positive
//! counter-clockwise, so heading north is yaw = π/2). The state is position (latitude, longitude,
//! altitude), ground speed V, flight-path angle γ and yaw; each segment commands the rates:
//!
//! - `straight`: hold; `speed_change`: V̇ = accel; `climb`: γ → target with a first-order
//!   transition (time constant `tau_s`), so vertical acceleration stays finite;
//! - `turn` (coordinated, level): yaw rate = g·tan(bank)/V, load factor n = 1/cos(bank);
//!   by `bank_deg` or `load_factor`;
//! - `pull_up`: vertical-plane manoeuvre at load factor n: γ̇ = g(n − cos γ)/V;
//! - `s_turns`: coordinated turns alternating direction every `half_period_s`;
//! - `evasive`: a level turn at the given load factor (≤ 9 g), reversing every `reversal_s`.
//!
//! Integration is RK4 at the truth rate; the outputs are the ENU velocity and acceleration, the
//! trihedron rates (ω_E = −V_N/R, ω_N = u cos φ + V_E/R, ω_U = u sin φ + V_E tan φ/R), attitude
//! (roll = bank, pitch = γ, yaw) and the load factor n = |a − g⃗|/g.

use crate::model::{EARTH_RADIUS_M, EARTH_RATE_RPS, GRAVITY_MPS2};
use serde::{Deserialize, Serialize};
use thiserror::Error;

/// Largest load factor a segment may command.
pub const MAX_LOAD_FACTOR: f64 = 9.0;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum TrajectoryError {
    #[error("`{key}` = {value}: {why}")]
    Invalid { key: String, value: f64, why: String },
}

fn invalid(key: impl Into<String>, value: f64, why: impl Into<String>) -> TrajectoryError {
    TrajectoryError::Invalid { key: key.into(), value, why: why.into() }
}

/// Where and how the flight starts (`start:`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartSpec {
    pub lat_deg: f64,
    pub lon_deg: f64,
    /// Altitude above the sphere, m.
    pub alt_m: f64,
    /// Heading, degrees clockwise from north (the pilot's convention; yaw = 90° − heading).
    pub heading_deg: f64,
    /// Ground speed, m/s.
    pub speed_mps: f64,
}

/// Turn direction.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Direction {
    Left,
    Right,
}

impl Direction {
    fn sign(self) -> f64 {
        match self {
            Direction::Left => 1.0, // counter-clockwise yaw
            Direction::Right => -1.0,
        }
    }
}

/// One timed segment (`segments: [- kind: …]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Segment {
    Straight {
        duration_s: f64,
    },
    SpeedChange {
        duration_s: f64,
        accel_mps2: f64,
    },
    Climb {
        duration_s: f64,
        /// Target flight-path angle, degrees (negative: descent).
        path_angle_deg: f64,
        /// Time constant of the transition to it, s. Default 5.
        #[serde(default = "d_tau")]
        tau_s: f64,
    },
    Turn {
        duration_s: f64,
        #[serde(default)]
        bank_deg: Option<f64>,
        #[serde(default)]
        load_factor: Option<f64>,
        #[serde(default = "d_dir")]
        direction: Direction,
    },
    PullUp {
        duration_s: f64,
        load_factor: f64,
    },
    STurns {
        duration_s: f64,
        bank_deg: f64,
        half_period_s: f64,
    },
    Evasive {
        duration_s: f64,
        load_factor: f64,
        /// Time between reversals of the turn, s. Default 10.
        #[serde(default = "d_reversal")]
        reversal_s: f64,
    },
}

fn d_tau() -> f64 {
    5.0
}
fn d_dir() -> Direction {
    Direction::Right
}
fn d_reversal() -> f64 {
    10.0
}

impl Segment {
    pub fn duration_s(&self) -> f64 {
        match self {
            Segment::Straight { duration_s }
            | Segment::SpeedChange { duration_s, .. }
            | Segment::Climb { duration_s, .. }
            | Segment::Turn { duration_s, .. }
            | Segment::PullUp { duration_s, .. }
            | Segment::STurns { duration_s, .. }
            | Segment::Evasive { duration_s, .. } => *duration_s,
        }
    }

    /// Checks values; `key` is the segment's path (e.g. `segments[2]`).
    pub fn validate(&self, key: &str) -> Result<(), TrajectoryError> {
        let d = self.duration_s();
        if !(d.is_finite() && d > 0.0) {
            return Err(invalid(format!("{key}.duration_s"), d, "must be finite and > 0"));
        }
        let load = |k: &str, n: f64| -> Result<(), TrajectoryError> {
            if !(n.is_finite() && n >= 1.0 && n <= MAX_LOAD_FACTOR) {
                return Err(invalid(format!("{key}.{k}"), n, format!("must be in [1, {MAX_LOAD_FACTOR}]")));
            }
            Ok(())
        };
        let bank = |k: &str, b: f64| -> Result<(), TrajectoryError> {
            let n = 1.0 / b.to_radians().cos();
            if !(b.is_finite() && b.abs() < 90.0) || n > MAX_LOAD_FACTOR {
                return Err(invalid(
                    format!("{key}.{k}"),
                    b,
                    format!("|bank| must give a load factor ≤ {MAX_LOAD_FACTOR} (|bank| ≤ 83.6°)"),
                ));
            }
            Ok(())
        };
        match self {
            Segment::Straight { .. } => Ok(()),
            Segment::SpeedChange { accel_mps2, .. } => {
                if !(accel_mps2.is_finite() && accel_mps2.abs() <= 50.0) {
                    return Err(invalid(format!("{key}.accel_mps2"), *accel_mps2, "must be finite, |a| ≤ 50 m/s²"));
                }
                Ok(())
            }
            Segment::Climb { path_angle_deg, tau_s, .. } => {
                if !(path_angle_deg.is_finite() && path_angle_deg.abs() <= 60.0) {
                    return Err(invalid(format!("{key}.path_angle_deg"), *path_angle_deg, "must be within ±60°"));
                }
                if !(tau_s.is_finite() && *tau_s > 0.0) {
                    return Err(invalid(format!("{key}.tau_s"), *tau_s, "must be finite and > 0"));
                }
                Ok(())
            }
            Segment::Turn { bank_deg, load_factor, .. } => match (bank_deg, load_factor) {
                (Some(b), None) => bank("bank_deg", *b),
                (None, Some(n)) => load("load_factor", *n),
                _ => Err(invalid(format!("{key}.bank_deg"), f64::NAN, "give exactly one of bank_deg or load_factor")),
            },
            Segment::PullUp { load_factor, .. } => load("load_factor", *load_factor),
            Segment::STurns { bank_deg, half_period_s, .. } => {
                bank("bank_deg", *bank_deg)?;
                if !(half_period_s.is_finite() && *half_period_s > 0.0) {
                    return Err(invalid(format!("{key}.half_period_s"), *half_period_s, "must be finite and > 0"));
                }
                Ok(())
            }
            Segment::Evasive { load_factor, reversal_s, .. } => {
                load("load_factor", *load_factor)?;
                if !(reversal_s.is_finite() && *reversal_s > 0.0) {
                    return Err(invalid(format!("{key}.reversal_s"), *reversal_s, "must be finite and > 0"));
                }
                Ok(())
            }
        }
    }
}

/// True navigation at one instant.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthSample {
    pub t_s: f64,
    pub lat_rad: f64,
    pub lon_rad: f64,
    pub alt_m: f64,
    /// ENU velocity, m/s.
    pub vel_enu_mps: [f64; 3],
    /// ENU acceleration (of the velocity above), m/s².
    pub accel_enu_mps2: [f64; 3],
    /// Specific force in ENU, `a − g⃗` (transport and Coriolis terms neglected), m/s².
    pub specific_force_enu_mps2: [f64; 3],
    /// Roll (= bank), pitch (= γ), yaw (REP-103, from east, CCW), rad.
    pub roll_rad: f64,
    pub pitch_rad: f64,
    pub yaw_rad: f64,
    /// Angular rate of the navigation trihedron (ω_E, ω_N, ω_U), rad/s.
    pub trihedron_rate_rps: [f64; 3],
    /// Load factor n = |a − g⃗|/g.
    pub load_factor: f64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct State {
    lat: f64,
    lon: f64,
    alt: f64,
    speed: f64,
    gamma: f64,
    yaw: f64,
}

/// The commanded rates of one instant.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
struct Command {
    speed_rate: f64,
    gamma_rate: f64,
    yaw_rate: f64,
    bank: f64,
}

/// A trajectory played forward in time.
#[derive(Clone, Debug)]
pub struct Trajectory {
    segments: Vec<Segment>,
    /// Segment start times.
    starts: Vec<f64>,
    end_s: f64,
    state: State,
    t_s: f64,
    g: f64,
    radius: f64,
    earth_rate: f64,
}

impl Trajectory {
    pub fn new(start: &StartSpec, segments: Vec<Segment>) -> Result<Self, TrajectoryError> {
        for (key, v) in [
            ("start.lat_deg", start.lat_deg),
            ("start.lon_deg", start.lon_deg),
            ("start.alt_m", start.alt_m),
            ("start.heading_deg", start.heading_deg),
        ] {
            if !v.is_finite() {
                return Err(invalid(key, v, "must be finite"));
            }
        }
        if start.lat_deg.abs() > 85.0 {
            return Err(invalid("start.lat_deg", start.lat_deg, "must be within ±85°"));
        }
        if !(start.speed_mps.is_finite() && start.speed_mps >= 10.0 && start.speed_mps <= 1000.0) {
            return Err(invalid("start.speed_mps", start.speed_mps, "must be in [10, 1000] m/s"));
        }
        if !(start.alt_m >= -500.0 && start.alt_m <= 30_000.0) {
            return Err(invalid("start.alt_m", start.alt_m, "must be in [-500, 30000] m"));
        }
        if segments.is_empty() {
            return Err(invalid("segments", 0.0, "at least one segment"));
        }
        let mut starts = Vec::with_capacity(segments.len());
        let mut t = 0.0;
        for (i, s) in segments.iter().enumerate() {
            s.validate(&format!("segments[{i}]"))?;
            starts.push(t);
            t += s.duration_s();
        }
        let state = State {
            lat: start.lat_deg.to_radians(),
            lon: start.lon_deg.to_radians(),
            alt: start.alt_m,
            speed: start.speed_mps,
            gamma: 0.0,
            yaw: (90.0 - start.heading_deg).to_radians(),
        };
        Ok(Trajectory { segments, starts, end_s: t, state, t_s: 0.0, g: GRAVITY_MPS2, radius: EARTH_RADIUS_M, earth_rate: EARTH_RATE_RPS })
    }

    /// Total duration of the segments, s.
    pub fn duration_s(&self) -> f64 {
        self.end_s
    }

    pub fn time_s(&self) -> f64 {
        self.t_s
    }

    fn command(&self, t: f64, s: &State) -> Command {
        let idx = match self.starts.binary_search_by(|a| a.total_cmp(&t)) {
            Ok(i) => i,
            Err(i) => i.saturating_sub(1),
        };
        let Some(seg) = self.segments.get(idx) else { return Command::default() };
        let local = t - self.starts[idx];
        let v = s.speed.max(1.0);
        let g = self.g;
        let turn = |bank: f64| Command { yaw_rate: g * bank.tan() / v, bank, ..Default::default() };
        match *seg {
            Segment::Straight { .. } => Command::default(),
            Segment::SpeedChange { accel_mps2, .. } => Command { speed_rate: accel_mps2, ..Default::default() },
            Segment::Climb { path_angle_deg, tau_s, .. } => {
                Command { gamma_rate: (path_angle_deg.to_radians() - s.gamma) / tau_s, ..Default::default() }
            }
            Segment::Turn { bank_deg, load_factor, direction, .. } => {
                let bank = match (bank_deg, load_factor) {
                    (Some(b), _) => b.to_radians() * direction.sign(),
                    (None, Some(n)) => (1.0 / n).acos() * direction.sign(),
                    _ => 0.0,
                };
                turn(bank)
            }
            Segment::PullUp { load_factor, .. } => Command { gamma_rate: g * (load_factor - s.gamma.cos()) / v, ..Default::default() },
            Segment::STurns { bank_deg, half_period_s, .. } => {
                let sign = if ((local / half_period_s).floor() as i64) % 2 == 0 { 1.0 } else { -1.0 };
                turn(sign * bank_deg.to_radians())
            }
            Segment::Evasive { load_factor, reversal_s, .. } => {
                let sign = if ((local / reversal_s).floor() as i64) % 2 == 0 { 1.0 } else { -1.0 };
                turn(sign * (1.0 / load_factor).acos())
            }
        }
    }

    fn deriv(&self, t: f64, s: &State) -> ([f64; 6], Command) {
        let c = self.command(t, s);
        let r = self.radius + s.alt;
        let (ve, vn, vu) = (s.speed * s.gamma.cos() * s.yaw.cos(), s.speed * s.gamma.cos() * s.yaw.sin(), s.speed * s.gamma.sin());
        ([vn / r, ve / (r * s.lat.cos()), vu, c.speed_rate, c.gamma_rate, c.yaw_rate], c)
    }

    fn velocity(s: &State) -> [f64; 3] {
        [s.speed * s.gamma.cos() * s.yaw.cos(), s.speed * s.gamma.cos() * s.yaw.sin(), s.speed * s.gamma.sin()]
    }

    /// ENU acceleration of the kinematic velocity for a state and its rates.
    fn accel(s: &State, c: &Command) -> [f64; 3] {
        let (cg, sg, cy, sy) = (s.gamma.cos(), s.gamma.sin(), s.yaw.cos(), s.yaw.sin());
        let v = s.speed;
        [
            c.speed_rate * cg * cy - v * sg * c.gamma_rate * cy - v * cg * sy * c.yaw_rate,
            c.speed_rate * cg * sy - v * sg * c.gamma_rate * sy + v * cg * cy * c.yaw_rate,
            c.speed_rate * sg + v * cg * c.gamma_rate,
        ]
    }

    /// Truth at the current time.
    pub fn sample(&self) -> TruthSample {
        let s = &self.state;
        let c = self.command(self.t_s, s);
        let v = Self::velocity(s);
        let a = Self::accel(s, &c);
        let f = [a[0], a[1], a[2] + self.g];
        let r = self.radius + s.alt;
        let (sl, cl, tl) = (s.lat.sin(), s.lat.cos(), s.lat.tan());
        TruthSample {
            t_s: self.t_s,
            lat_rad: s.lat,
            // the state integrates longitude continuously; what leaves the simulator is in [−π, π)
            lon_rad: crate::measure::wrap_pi(s.lon),
            alt_m: s.alt,
            vel_enu_mps: v,
            accel_enu_mps2: a,
            specific_force_enu_mps2: f,
            roll_rad: c.bank,
            pitch_rad: s.gamma,
            yaw_rad: s.yaw.rem_euclid(2.0 * std::f64::consts::PI),
            trihedron_rate_rps: [-v[1] / r, self.earth_rate * cl + v[0] / r, self.earth_rate * sl + v[0] * tl / r],
            load_factor: (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt() / self.g,
        }
    }

    /// Advance by `dt_s` (RK4). Past the last segment the aircraft flies straight.
    pub fn step(&mut self, dt_s: f64) -> Result<TruthSample, TrajectoryError> {
        if !(dt_s.is_finite() && dt_s > 0.0 && dt_s <= 10.0) {
            return Err(invalid("dt_s", dt_s, "must be finite and in (0, 10]"));
        }
        let add = |s: &State, d: &[f64; 6], h: f64| State {
            lat: s.lat + d[0] * h,
            lon: s.lon + d[1] * h,
            alt: s.alt + d[2] * h,
            speed: s.speed + d[3] * h,
            gamma: s.gamma + d[4] * h,
            yaw: s.yaw + d[5] * h,
        };
        let t = self.t_s;
        let s0 = self.state;
        let (k1, _) = self.deriv(t, &s0);
        let (k2, _) = self.deriv(t + 0.5 * dt_s, &add(&s0, &k1, 0.5 * dt_s));
        let (k3, _) = self.deriv(t + 0.5 * dt_s, &add(&s0, &k2, 0.5 * dt_s));
        let (k4, _) = self.deriv(t + dt_s, &add(&s0, &k3, dt_s));
        let mut d = [0.0; 6];
        for i in 0..6 {
            d[i] = (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]) / 6.0;
        }
        let next = add(&s0, &d, dt_s);
        if next.speed < 10.0 || next.lat.abs() > 85f64.to_radians() || next.gamma.abs() > 1.2 {
            return Err(invalid("segments", t, "the flight left the simulator's envelope (speed ≥ 10 m/s, |lat| ≤ 85°, |γ| ≤ 69°)"));
        }
        self.state = next;
        self.t_s = t + dt_s;
        Ok(self.sample())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn start() -> StartSpec {
        StartSpec { lat_deg: 55.75, lon_deg: 37.6, alt_m: 5000.0, heading_deg: 0.0, speed_mps: 200.0 }
    }

    /// Coordinated level turn: n = 1/cos(bank) within 0.1 %, both from the model and from finite
    /// differences of the velocity (as the overload window will see it in GNSS).
    #[test]
    fn coordinated_turn_load_factor() {
        for bank in [15.0f64, 30.0, 45.0, 60.0, 80.0] {
            let seg = vec![Segment::Turn { duration_s: 60.0, bank_deg: Some(bank), load_factor: None, direction: Direction::Left }];
            let mut tr = Trajectory::new(&start(), seg).unwrap();
            let dt = 0.01;
            let mut prev = tr.sample();
            let mut n_fd = Vec::new();
            for _ in 0..2000 {
                let s = tr.step(dt).unwrap();
                let a: Vec<f64> = (0..3).map(|i| (s.vel_enu_mps[i] - prev.vel_enu_mps[i]) / dt).collect();
                n_fd.push((a[0] * a[0] + a[1] * a[1] + (a[2] + 9.81).powi(2)).sqrt() / 9.81);
                prev = s;
            }
            let expect = 1.0 / bank.to_radians().cos();
            let s = tr.sample();
            assert!((s.load_factor - expect).abs() / expect < 1e-3, "bank {bank}: n {} vs {expect}", s.load_factor);
            let mean_fd = n_fd[100..].iter().sum::<f64>() / (n_fd.len() - 100) as f64;
            assert!((mean_fd - expect).abs() / expect < 1e-3, "bank {bank}: finite-difference n {mean_fd} vs {expect}");
            assert!(s.vel_enu_mps[2].abs() < 1e-9, "level");
        }
    }

    #[test]
    fn straight_flight_north_moves_latitude() {
        let mut tr = Trajectory::new(&start(), vec![Segment::Straight { duration_s: 100.0 }]).unwrap();
        for _ in 0..1000 {
            tr.step(0.1).unwrap();
        }
        let s = tr.sample();
        let dlat = s.lat_rad - 55.75f64.to_radians();
        assert!((dlat * (EARTH_RADIUS_M + 5000.0) - 20_000.0).abs() < 1e-3, "{}", dlat * (EARTH_RADIUS_M + 5000.0));
        assert!((s.yaw_rad - std::f64::consts::FRAC_PI_2).abs() < 1e-12, "heading north is yaw 90°");
        assert!((s.load_factor - 1.0).abs() < 1e-12);
    }

    #[test]
    fn pull_up_holds_its_load_factor_at_the_bottom() {
        let mut tr = Trajectory::new(&start(), vec![Segment::PullUp { duration_s: 2.0, load_factor: 4.0 }]).unwrap();
        let s = tr.step(0.001).unwrap();
        assert!((s.load_factor - 4.0).abs() < 1e-3, "{}", s.load_factor);
    }

    #[test]
    fn bad_segments_name_their_key() {
        let e = Trajectory::new(
            &start(),
            vec![Segment::Straight { duration_s: 10.0 }, Segment::Evasive { duration_s: 5.0, load_factor: 9.5, reversal_s: 2.0 }],
        )
        .unwrap_err();
        assert!(e.to_string().contains("segments[1].load_factor"), "{e}");
        let e = Trajectory::new(&start(), vec![Segment::Straight { duration_s: -1.0 }]).unwrap_err();
        assert!(e.to_string().contains("segments[0].duration_s"), "{e}");
        let e = Trajectory::new(
            &start(),
            vec![Segment::Turn { duration_s: 5.0, bank_deg: Some(30.0), load_factor: Some(2.0), direction: Direction::Left }],
        )
        .unwrap_err();
        assert!(e.to_string().contains("segments[0]"), "{e}");
        let e = Trajectory::new(&StartSpec { speed_mps: f64::NAN, ..start() }, vec![Segment::Straight { duration_s: 1.0 }]).unwrap_err();
        assert!(e.to_string().contains("start.speed_mps"), "{e}");
        let mut tr = Trajectory::new(&start(), vec![Segment::Straight { duration_s: 1.0 }]).unwrap();
        assert!(tr.step(0.0).is_err());
    }

    #[test]
    fn evasive_9g_is_accepted_and_reverses() {
        let mut tr = Trajectory::new(&start(), vec![Segment::Evasive { duration_s: 20.0, load_factor: 9.0, reversal_s: 5.0 }]).unwrap();
        let mut rates = Vec::new();
        for _ in 0..2000 {
            let s = tr.step(0.01).unwrap();
            assert!((s.load_factor - 9.0).abs() < 1e-6, "{}", s.load_factor);
            rates.push(s.roll_rad.signum());
        }
        assert!(rates.contains(&1.0) && rates.contains(&-1.0));
    }
}
