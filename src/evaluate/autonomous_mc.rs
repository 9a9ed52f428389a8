//! The autonomous mode over draws (issue 21, item 3; `navc analyze autonomous-mc`): a seeded
//! Monte-Carlo of the cold-start flight (no external velocity from the start, the INS errors
//! unknown to the filter) and of aided → outage → aided, through the simulator and the pipeline
//! the node runs.
//!
//! Each draw is an ordinary [`Scenario`] (its errors, heading and manoeuvres drawn from the
//! seed; [`draw_scenario`] gives it, so any draw can be flown again with `navc simulate` and
//! `navc replay`). The simulator's records go, in the order the log would hold them, straight into
//! [`Pipeline::push_into`] — what `navc replay` does with the log, without the file — and every
//! corrected output is scored against the truth of its tick.
//!
//! Two distributions of the errors ([`ErrorDraws`]):
//! - `prior`: what the pipeline's settings state (initial σ of velocity, tilt, azimuth and drift;
//!   the drift a first-order Markov process with the filter's μ and stationary σ, started from
//!   the initial σ; the accelerometer noise as the filter's white noise over one autonomous
//!   step; the DISS scale factor from its prior σ). A filter whose model is the truth's must
//!   then be consistent: this is the consistency test of the published σ;
//! - `scenario`: the magnitudes of the shipped `autonomous` flight, each component a zero-mean
//!   normal with that magnitude as σ (constant drifts, accelerometer biases, the initial angles;
//!   no accelerometer noise), and an initial velocity error of 0.1 m/s per axis (`cruise`'s: the
//!   shipped `autonomous` has none).
//!
//! The heading is uniform on [0°, 360°) in both. With `manoeuvres`, the flight is legs of
//! 4–10 min joined by coordinated turns of 60°–180° (bank 25°, direction drawn); the
//! manoeuvres come from a stream of their own, so a draw has the same errors with and without
//! them.
//!
//! Draw `k` uses the ChaCha8 streams `2k` (errors, heading, simulator seed) and `2k + 1`
//! (manoeuvres) of the seed, so the numbers depend on the seed and the settings only, not on the
//! number of threads.

use crate::fusion::{Mode, Output, Pipeline, PipelineConfig, Step};
use crate::measure::wrap_pi;
use crate::model::EARTH_RADIUS_M;
use crate::sim::log::Record;
use crate::sim::sensors::Interval;
use crate::sim::trajectory::{Direction, Segment, StartSpec};
use crate::sim::{Scenario, Simulator};
use crate::stats::standard_normal as normal;
use rand::{Rng, RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use thiserror::Error;

#[derive(Debug, Error)]
pub enum McError {
    #[error("{0}")]
    Invalid(String),
    #[error("draw {draw}: {detail}")]
    Draw { draw: usize, detail: String },
}

/// Which flight.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Profile {
    /// No external velocity at any time: the autonomous mode from the first samples, the INS
    /// errors unknown to the filter (its prior only).
    Cold,
    /// GNSS velocity and DISS for `aided_s`, then none for `outage_s` (the autonomous mode
    /// carries on), then both again for `after_s`.
    AidedOutage,
}

/// Where the draws' errors come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ErrorDraws {
    /// The distribution the pipeline's prior and noise settings state.
    Prior,
    /// The shipped `autonomous` scenario's magnitudes.
    Scenario,
}

/// The Monte-Carlo's settings.
#[derive(Clone, Debug, Serialize)]
pub struct McConfig {
    pub profile: Profile,
    pub errors: ErrorDraws,
    pub draws: usize,
    pub seed: u64,
    pub manoeuvres: bool,
    /// Truth / INS / precession rate, Hz (≥ 10: the formation needs samples ≤ 0.1 s apart).
    pub rate_hz: f64,
    /// Cold: the flight, s.
    pub duration_s: f64,
    /// Aided → outage → aided: the three stretches, s.
    pub aided_s: f64,
    pub outage_s: f64,
    pub after_s: f64,
    pub lat_deg: f64,
    pub speed_mps: f64,
    /// The pipeline (the node's settings; the `prior` draws read their σ from it).
    #[serde(skip)]
    pub pipeline: PipelineConfig,
    /// The σ to draw with instead of `errors`' (an ablation: one error source at a time).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub sigmas: Option<DrawSigmas>,
    /// Worker threads (the numbers do not depend on it).
    #[serde(skip)]
    pub threads: usize,
}

impl Default for McConfig {
    fn default() -> Self {
        McConfig {
            profile: Profile::Cold,
            errors: ErrorDraws::Prior,
            draws: 50,
            seed: 2101,
            manoeuvres: false,
            rate_hz: 10.0,
            duration_s: 3600.0,
            aided_s: 3600.0,
            outage_s: 1200.0,
            after_s: 300.0,
            lat_deg: 55.75,
            speed_mps: 200.0,
            pipeline: PipelineConfig::default(),
            sigmas: None,
            threads: 1,
        }
    }
}

impl McConfig {
    fn validate(&self) -> Result<(), McError> {
        let bad = |m: String| Err(McError::Invalid(m));
        if self.draws == 0 {
            return bad("draws must be ≥ 1".into());
        }
        if !(self.rate_hz.is_finite() && self.rate_hz >= 10.0 && self.rate_hz <= 1000.0) {
            return bad(format!("rate {} Hz: must be in [10, 1000] (the formation needs samples at most 0.1 s apart)", self.rate_hz));
        }
        for (k, v) in [("duration_s", self.duration_s), ("aided_s", self.aided_s), ("outage_s", self.outage_s)] {
            if !(60.0..=48.0 * 3600.0).contains(&v) {
                return bad(format!("{k} = {v}: must be in [60 s, 48 h]"));
            }
        }
        if !(self.after_s.is_finite() && self.after_s >= 0.0) {
            return bad(format!("after_s = {}: must be ≥ 0", self.after_s));
        }
        if !(self.lat_deg.is_finite() && self.lat_deg.abs() <= 80.0) {
            return bad(format!("lat_deg = {}: must be within ±80°", self.lat_deg));
        }
        if !(self.speed_mps.is_finite() && self.speed_mps >= 50.0 && self.speed_mps <= 400.0) {
            return bad(format!("speed_mps = {}: must be in [50, 400]", self.speed_mps));
        }
        self.pipeline.validate().map_err(|e| McError::Invalid(e.to_string()))
    }

    /// The σ the draws use.
    pub fn draw_sigmas(&self) -> DrawSigmas {
        self.sigmas.clone().unwrap_or_else(|| DrawSigmas::of(self.errors, self.profile, &self.pipeline))
    }

    /// The whole flight, s.
    pub fn flight_s(&self) -> f64 {
        match self.profile {
            Profile::Cold => self.duration_s,
            Profile::AidedOutage => self.aided_s + self.outage_s + self.after_s,
        }
    }

    /// The scored window: the whole cold flight, or the outage.
    pub fn window(&self) -> (f64, f64) {
        match self.profile {
            Profile::Cold => (0.0, self.duration_s),
            Profile::AidedOutage => (self.aided_s, self.aided_s + self.outage_s),
        }
    }
}

/// The σ the errors of a draw were drawn with (the report says which distribution it was).
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DrawSigmas {
    pub initial_velocity_mps: [f64; 2],
    /// α, β, ψ.
    pub initial_angles_rad: [f64; 3],
    /// Constant part (east, north, up).
    pub drift_constant_rps: [f64; 3],
    /// Markov part: initial σ, stationary σ, μ.
    pub drift_markov_initial_rps: f64,
    pub drift_markov_stationary_rps: f64,
    pub drift_markov_per_s: f64,
    pub accel_bias_mps2: [f64; 2],
    /// White accelerometer noise, m/s²/√Hz.
    pub accel_noise_mps2_per_rthz: f64,
    pub diss_scale_factor: f64,
    /// The pick-offs' white noise and quantum, rad (not drawn: the shipped `autonomous` flight's).
    pub pickoff_noise_rad: f64,
    pub pickoff_quantum_rad: f64,
}

impl DrawSigmas {
    pub fn of(errors: ErrorDraws, profile: Profile, cfg: &PipelineConfig) -> Self {
        match errors {
            ErrorDraws::Prior => DrawSigmas {
                initial_velocity_mps: [cfg.initial_velocity_std_mps; 2],
                initial_angles_rad: [cfg.initial_tilt_std_rad, cfg.initial_tilt_std_rad, cfg.initial_azimuth_std_rad],
                drift_constant_rps: [0.0; 3],
                drift_markov_initial_rps: cfg.initial_drift_std_rps,
                drift_markov_stationary_rps: cfg.drift_std_rps,
                drift_markov_per_s: cfg.drift_markov_per_s,
                accel_bias_mps2: [0.0; 2],
                // the filter holds a white accelerometer error of σ over each step, a PSD of σ²·T
                // for steps of T: the autonomous steps (fuse_period_s) from a cold start; in
                // aided flight the steps are the DISS's (10 Hz), and the outage's then state more
                accel_noise_mps2_per_rthz: cfg.accel_noise_std_mps2
                    * match profile {
                        Profile::Cold => cfg.autonomous.fuse_period_s.sqrt(),
                        Profile::AidedOutage => 0.1f64.sqrt(),
                    },
                diss_scale_factor: cfg.diss.scale_factor_std,
                pickoff_noise_rad: 1e-6,
                pickoff_quantum_rad: 1e-7,
            },
            ErrorDraws::Scenario => {
                // config/scenarios/autonomous.yaml's magnitudes (cruise.yaml's initial velocity
                // error: the shipped autonomous flight has none; the DISS the simulator's default)
                let sc = Scenario::builtin_or_file("autonomous").expect("built-in scenario");
                let e = &sc.ins_errors;
                DrawSigmas {
                    initial_velocity_mps: [0.1, 0.1],
                    initial_angles_rad: e.initial_angles_rad.map(f64::abs),
                    drift_constant_rps: e.drift_constant_rps.map(f64::abs),
                    drift_markov_initial_rps: 0.0,
                    drift_markov_stationary_rps: 0.0,
                    drift_markov_per_s: 0.0,
                    accel_bias_mps2: e.accel_bias_mps2.map(f64::abs),
                    accel_noise_mps2_per_rthz: 0.0,
                    diss_scale_factor: 1e-3,
                    pickoff_noise_rad: sc.sensors.pickoff.noise_std_rad,
                    pickoff_quantum_rad: sc.sensors.pickoff.quantum_rad,
                }
            }
        }
    }
}

/// The truth tick nearest a stamp (an error estimate is stamped at its formed sample's time, the
/// formation's group delay before a tick; ψ and the drifts move by < 1e-8 of themselves in it).
fn tick(t_s: f64, rate_hz: f64) -> i64 {
    (t_s * rate_hz).round() as i64
}

fn stream(seed: u64, s: u64) -> ChaCha8Rng {
    let mut r = ChaCha8Rng::seed_from_u64(seed);
    r.set_stream(s);
    r
}

/// Legs of 4–10 min joined by coordinated turns of 60°–180° at 25° bank (direction drawn),
/// filling `duration_s`.
fn manoeuvre_segments(rng: &mut impl Rng, duration_s: f64, speed_mps: f64) -> Vec<Segment> {
    let bank = 25.0f64;
    let rate = crate::model::GRAVITY_MPS2 * bank.to_radians().tan() / speed_mps;
    let mut segs = Vec::new();
    let mut t = 0.0;
    loop {
        let leg = rng.random_range(240.0..600.0);
        if t + leg >= duration_s {
            segs.push(Segment::Straight { duration_s: duration_s - t });
            return segs;
        }
        segs.push(Segment::Straight { duration_s: leg });
        t += leg;
        let angle = rng.random_range(60.0f64..180.0).to_radians();
        let direction = if rng.random_bool(0.5) { Direction::Left } else { Direction::Right };
        let turn = (angle / rate).min(duration_s - t);
        if turn <= 0.0 {
            return segs;
        }
        segs.push(Segment::Turn { duration_s: turn, bank_deg: Some(bank), load_factor: None, direction });
        t += turn;
        if t >= duration_s {
            return segs;
        }
    }
}

/// Draw `k`'s scenario: errors, heading, manoeuvres and simulator seed from the seed.
pub fn draw_scenario(cfg: &McConfig, k: usize) -> Result<Scenario, McError> {
    let s = cfg.draw_sigmas();
    let mut rng = stream(cfg.seed, 2 * k as u64);
    let mut rng_m = stream(cfg.seed, 2 * k as u64 + 1);
    let mut g = |sigma: f64| sigma * normal(&mut rng);
    let v0 = s.initial_velocity_mps.map(&mut g);
    let th0 = s.initial_angles_rad.map(&mut g);
    let drift = s.drift_constant_rps.map(&mut g);
    let markov0: [f64; 3] = std::array::from_fn(|_| g(s.drift_markov_initial_rps));
    let bias = s.accel_bias_mps2.map(&mut g);
    let k_diss = g(s.diss_scale_factor);
    let heading_deg = rng.random_range(0.0..360.0);
    let sim_seed: u64 = rng.random();
    let total = cfg.flight_s();
    let segments =
        if cfg.manoeuvres { manoeuvre_segments(&mut rng_m, total, cfg.speed_mps) } else { vec![Segment::Straight { duration_s: total }] };
    let mut sc = Scenario::builtin_or_file("autonomous").map_err(|e| McError::Draw { draw: k, detail: e.to_string() })?;
    sc.seed = sim_seed;
    sc.description = format!(
        "autonomous-mc draw {k} (seed {}, {:?}, errors {:?}{})",
        cfg.seed,
        cfg.profile,
        cfg.errors,
        if cfg.manoeuvres { ", manoeuvres" } else { "" }
    );
    sc.duration_s = Some(total);
    sc.truth_rate_hz = cfg.rate_hz;
    sc.start = StartSpec { lat_deg: cfg.lat_deg, lon_deg: 37.62, alt_m: 9000.0, heading_deg, speed_mps: cfg.speed_mps };
    sc.segments = segments;
    let e = &mut sc.ins_errors;
    e.initial_velocity_error_mps = v0;
    e.initial_angles_rad = th0;
    e.drift_constant_rps = drift;
    e.accel_bias_mps2 = bias;
    e.accel_noise_mps2_per_rthz = [s.accel_noise_mps2_per_rthz; 2];
    if s.drift_markov_stationary_rps > 0.0 || s.drift_markov_initial_rps > 0.0 {
        e.drift_markov_std_rps = [s.drift_markov_stationary_rps; 3];
        e.drift_markov_per_s = s.drift_markov_per_s;
        e.drift_markov_initial_rps = Some(markov0);
    }
    let se = &mut sc.sensors;
    se.diss.scale_factor_error = k_diss.clamp(-0.5, 0.5);
    se.pickoff.noise_std_rad = s.pickoff_noise_rad;
    se.pickoff.quantum_rad = s.pickoff_quantum_rad;
    match cfg.profile {
        Profile::Cold => {
            se.gnss_velocity.enabled = false;
            se.diss.enabled = false;
        }
        Profile::AidedOutage => {
            let outage = Interval { start_s: cfg.aided_s, end_s: cfg.aided_s + cfg.outage_s };
            se.gnss_velocity.enabled = true;
            se.gnss_velocity.outages = vec![outage];
            se.diss.enabled = true;
            se.diss.dropouts = vec![outage];
        }
    }
    sc.validate(&format!("(autonomous-mc draw {k})")).map_err(|e| McError::Draw { draw: k, detail: e.to_string() })?;
    Ok(sc)
}

/// One pipeline's (or the free INS's) errors over a draw.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Track {
    /// Horizontal position error at the window's end, m.
    pub pos_m: f64,
    /// Its east/north components (estimate − truth), m, and the published 1σ (NaN for the
    /// free INS).
    pub pos_en_m: [f64; 2],
    pub pos_std_en_m: [f64; 2],
    /// Velocity error (east, north) at the window's end, m/s, and its published 1σ.
    pub vel_en_mps: [f64; 2],
    pub vel_std_en_mps: [f64; 2],
    /// Largest horizontal position error in the window, m.
    pub max_pos_m: f64,
    /// Horizontal velocity error RMS per axis over the window (from 60 s on), m/s.
    pub vel_rms_mps: f64,
    /// Of the samples on whole seconds in the window, the fraction with both position (and both
    /// velocity) components inside ±3σ.
    pub pos_in_3sigma_time: f64,
    pub vel_in_3sigma_time: f64,
    /// The mode at the window's end.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub mode_at_end: Option<Mode>,
    /// The autonomous mode was abandoned as implausible at some point.
    pub abandoned: bool,
    /// The azimuth and the drifts of the last error estimate in the window against the truth.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub states: Option<StateErrors>,
    #[serde(skip)]
    acc: Acc,
    #[serde(skip)]
    last_estimate: Option<(f64, [f64; 4], [f64; 4])>,
}

/// Estimate − truth and the published 1σ of ψ (rad) and εx, εy, εz (rad/s), at one stamp.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct StateErrors {
    pub t_s: f64,
    /// ψ, εx, εy, εz.
    pub error: [f64; 4],
    pub std: [f64; 4],
}

#[derive(Clone, Debug, Default)]
struct Acc {
    vel_sq: f64,
    n_vel: u64,
    n_sec: u64,
    pos_in: u64,
    vel_in: u64,
}

/// One sample's horizontal errors (east, north) and their published 1σ.
struct Errors {
    pos: [f64; 2],
    pos_std: [f64; 2],
    vel: [f64; 2],
    vel_std: [f64; 2],
}

impl Track {
    fn add(&mut self, t: f64, window: (f64, f64), e: Errors, mode: Option<Mode>) {
        let Errors { pos, pos_std, vel, vel_std } = e;
        if t < window.0 - 1e-9 || t > window.1 + 1e-9 {
            return;
        }
        let h = pos[0].hypot(pos[1]);
        self.max_pos_m = self.max_pos_m.max(h);
        if t >= window.0.max(60.0) - 1e-9 {
            self.acc.vel_sq += vel[0] * vel[0] + vel[1] * vel[1];
            self.acc.n_vel += 1;
        }
        if (t - t.round()).abs() < 1e-6 {
            let inside = |e: [f64; 2], s: [f64; 2]| (0..2).all(|i| e[i].abs() <= 3.0 * s[i]);
            self.acc.n_sec += 1;
            self.acc.pos_in += u64::from(inside(pos, pos_std));
            self.acc.vel_in += u64::from(inside(vel, vel_std));
        }
        // the last sample at or before the window's end
        self.pos_m = h;
        self.pos_en_m = pos;
        self.pos_std_en_m = pos_std;
        self.vel_en_mps = vel;
        self.vel_std_en_mps = vel_std;
        self.mode_at_end = mode;
    }

    fn finish(&mut self, truth_states: &std::collections::HashMap<i64, [f64; 4]>, rate: f64) {
        if let Some((t, v, sd)) = self.last_estimate {
            if let Some(tr) = truth_states.get(&tick(t, rate)) {
                self.states = Some(StateErrors { t_s: t, error: std::array::from_fn(|i| v[i] - tr[i]), std: sd });
            }
        }
        let a = &self.acc;
        self.vel_rms_mps = if a.n_vel > 0 { (a.vel_sq / (2 * a.n_vel) as f64).sqrt() } else { f64::NAN };
        let n = a.n_sec.max(1) as f64;
        self.pos_in_3sigma_time = a.pos_in as f64 / n;
        self.vel_in_3sigma_time = a.vel_in as f64 / n;
    }

    /// Both position components inside ±3σ at the window's end.
    pub fn pos_inside_3sigma(&self) -> bool {
        (0..2).all(|i| self.pos_en_m[i].abs() <= 3.0 * self.pos_std_en_m[i])
    }

    pub fn vel_inside_3sigma(&self) -> bool {
        (0..2).all(|i| self.vel_en_mps[i].abs() <= 3.0 * self.vel_std_en_mps[i])
    }
}

/// One draw's outcome.
#[derive(Clone, Debug, Serialize)]
pub struct DrawResult {
    pub draw: usize,
    pub heading_deg: f64,
    pub initial_velocity_error_mps: [f64; 2],
    pub initial_angles_rad: [f64; 3],
    /// Drift at t = 0 (constant + Markov), rad/s.
    pub initial_drift_rps: [f64; 3],
    pub accel_bias_mps2: [f64; 2],
    /// The pipeline as configured (autonomous mode on).
    pub corrected: Track,
    /// Aided → outage: the same pipeline with the autonomous mode off and `outage_bridging:
    /// predict` (prediction alone).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub prediction: Option<Track>,
    pub free_ins: Track,
    /// free INS / corrected, horizontal position at the window's end.
    pub ratio: f64,
    /// Aided → outage: prediction / corrected at the end and for the largest error.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ratio_vs_prediction: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_ratio_vs_prediction: Option<f64>,
    pub max_ratio_vs_free: f64,
    /// The truth of ψ, εx, εy, εz at the last error estimate in the window.
    pub truth_states_at_end: [f64; 4],
}

struct Runner {
    pipe: Pipeline,
    step: Step,
    track: Track,
}

impl Runner {
    fn new(cfg: PipelineConfig) -> Result<Self, String> {
        Ok(Runner { pipe: Pipeline::new(cfg).map_err(|e| e.to_string())?, step: Step::default(), track: Track::default() })
    }

    /// One input; its corrected outputs scored against `truth` (the tick's).
    fn push(&mut self, input: crate::measure::Input, truth: &crate::sim::TruthSample, window: (f64, f64)) {
        self.step.verdicts.clear();
        self.pipe.push_into(input, &mut self.step);
        for o in self.step.outputs.drain(..) {
            match o {
                Output::Corrected(c) if (c.t_s - truth.t_s).abs() < 1e-9 => {
                    let r = EARTH_RADIUS_M;
                    let pos = [wrap_pi(c.lon_rad - truth.lon_rad) * r * truth.lat_rad.cos(), (c.lat_rad - truth.lat_rad) * r];
                    let vel = [c.vel_enu_mps[0] - truth.vel_enu_mps[0], c.vel_enu_mps[1] - truth.vel_enu_mps[1]];
                    self.track.add(c.t_s, window, Errors { pos, pos_std: c.pos_std_m, vel, vel_std: c.vel_std_mps }, Some(c.mode));
                }
                Output::Mode { mode: Mode::InsOnly, reason, .. } if reason.contains("abandoned") => self.track.abandoned = true,
                Output::Estimate(e) if e.t_s >= window.0 && e.t_s <= window.1 + 1e-9 => {
                    use crate::model::platform::{EX, EY, EZ, PSI};
                    let pick = |a: &[f64]| [a[PSI], a[EX], a[EY], a[EZ]];
                    self.track.last_estimate = Some((e.t_s, pick(&e.values), pick(&e.std)));
                }
                _ => {}
            }
        }
    }
}

/// Fly draw `k` and score it.
pub fn run_draw(cfg: &McConfig, k: usize) -> Result<DrawResult, McError> {
    let fail = |detail: String| McError::Draw { draw: k, detail };
    let sc = draw_scenario(cfg, k)?;
    let window = cfg.window();
    let mut runners = vec![Runner::new(cfg.pipeline.clone()).map_err(fail)?];
    if cfg.profile == Profile::AidedOutage {
        let mut p = cfg.pipeline.clone();
        p.autonomous.enabled = false;
        p.outage_bridging = crate::forecast::Bridging::Predict;
        runners.push(Runner::new(p).map_err(fail)?);
    }
    let mut free = Track::default();
    let mut sim = Simulator::new(&sc, sc.seed, sc.duration(), sc.truth_rate_hz).map_err(|e| fail(e.to_string()))?;
    let mut truth: Option<crate::sim::TruthSample> = None;
    let mut initial_drift = None;
    let mut truth_states = std::collections::HashMap::new();
    let rate = sc.truth_rate_hz;
    let mut sink = |r: Record| {
        if let Record::Truth { nav, errors } = &r {
            let d = errors.drift_rps;
            truth_states.insert(tick(nav.t_s, rate), [errors.x[crate::sim::ins_errors::truth_idx::PSI], d[0], d[1], d[2]]);
            let x = &errors.x;
            let r = EARTH_RADIUS_M;
            use crate::sim::ins_errors::truth_idx::{DLAT, DLON, DVX, DVY};
            let nan = [f64::NAN; 2];
            let e = Errors { pos: [x[DLON] * r * nav.lat_rad.cos(), x[DLAT] * r], pos_std: nan, vel: [x[DVX], x[DVY]], vel_std: nan };
            free.add(nav.t_s, window, e, None);
            initial_drift.get_or_insert(errors.drift_rps);
            truth = Some(*nav);
            return Ok(());
        }
        let (Some(input), Some(t)) = (r.input(), truth.as_ref()) else { return Ok(()) };
        for run in runners.iter_mut() {
            run.push(input, t, window);
        }
        Ok(())
    };
    while sim.step(&mut sink).map_err(|e| fail(e.to_string()))? {}
    free.finish(&truth_states, rate);
    let mut tracks: Vec<Track> = runners
        .into_iter()
        .map(|mut r| {
            r.pipe.flush();
            r.track.finish(&truth_states, rate);
            r.track
        })
        .collect();
    let prediction = (tracks.len() > 1).then(|| tracks.pop().unwrap());
    let corrected = tracks.pop().unwrap();
    let truth_states_at_end = corrected.states.and_then(|st| truth_states.get(&tick(st.t_s, rate)).copied()).unwrap_or([f64::NAN; 4]);
    let e = &sc.ins_errors;
    Ok(DrawResult {
        draw: k,
        heading_deg: sc.start.heading_deg,
        initial_velocity_error_mps: e.initial_velocity_error_mps,
        initial_angles_rad: e.initial_angles_rad,
        initial_drift_rps: initial_drift.unwrap_or([f64::NAN; 3]),
        accel_bias_mps2: e.accel_bias_mps2,
        ratio: free.pos_m / corrected.pos_m,
        ratio_vs_prediction: prediction.as_ref().map(|p| p.pos_m / corrected.pos_m),
        max_ratio_vs_prediction: prediction.as_ref().map(|p| p.max_pos_m / corrected.max_pos_m),
        max_ratio_vs_free: free.max_pos_m / corrected.max_pos_m,
        truth_states_at_end,
        corrected,
        prediction,
        free_ins: free,
    })
}

/// 10th, 50th and 90th percentile (linear between order statistics), and the mean.
#[derive(Clone, Copy, Debug, Serialize, PartialEq)]
pub struct Spread {
    pub p10: f64,
    pub median: f64,
    pub p90: f64,
    pub min: f64,
    pub max: f64,
}

/// Percentile `q` (0–1) of sorted values, linear between order statistics.
pub fn percentile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let h = q * (sorted.len() - 1) as f64;
    let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

impl Spread {
    pub fn of(values: impl IntoIterator<Item = f64>) -> Self {
        let mut v: Vec<f64> = values.into_iter().collect();
        v.sort_by(f64::total_cmp);
        Spread {
            p10: percentile(&v, 0.1),
            median: percentile(&v, 0.5),
            p90: percentile(&v, 0.9),
            min: v.first().copied().unwrap_or(f64::NAN),
            max: v.last().copied().unwrap_or(f64::NAN),
        }
    }
}

/// ±3σ coverage and the normalised errors of one track over the draws.
#[derive(Clone, Debug, Serialize)]
pub struct Coverage {
    /// Fraction of draws with both position components inside ±3σ at the window's end.
    pub pos_3sigma: f64,
    pub vel_3sigma: f64,
    /// Mean over draws of the fraction of whole seconds in the window inside ±3σ.
    pub pos_3sigma_time: f64,
    pub vel_3sigma_time: f64,
    /// RMS over draws of error/σ at the window's end (east, north): 1 for a σ that tells the
    /// truth, above 1 for an overconfident one.
    pub pos_nees_rms: [f64; 2],
    pub vel_nees_rms: [f64; 2],
    /// The largest |error|/σ over draws and components at the window's end.
    pub pos_worst_sigma: f64,
    pub vel_worst_sigma: f64,
}

impl Coverage {
    fn of<'a>(tracks: impl Iterator<Item = &'a Track> + Clone) -> Self {
        let n = tracks.clone().count().max(1) as f64;
        let frac = |f: &dyn Fn(&Track) -> bool| tracks.clone().filter(|t| f(t)).count() as f64 / n;
        let mean = |f: &dyn Fn(&Track) -> f64| tracks.clone().map(f).sum::<f64>() / n;
        let rms = |f: &dyn Fn(&Track) -> f64| (tracks.clone().map(|t| f(t).powi(2)).sum::<f64>() / n).sqrt();
        let worst = |f: &dyn Fn(&Track, usize) -> f64| tracks.clone().flat_map(|t| [f(t, 0), f(t, 1)]).fold(0.0, f64::max);
        Coverage {
            pos_3sigma: frac(&|t| t.pos_inside_3sigma()),
            vel_3sigma: frac(&|t| t.vel_inside_3sigma()),
            pos_3sigma_time: mean(&|t| t.pos_in_3sigma_time),
            vel_3sigma_time: mean(&|t| t.vel_in_3sigma_time),
            pos_nees_rms: [rms(&|t| t.pos_en_m[0] / t.pos_std_en_m[0]), rms(&|t| t.pos_en_m[1] / t.pos_std_en_m[1])],
            vel_nees_rms: [rms(&|t| t.vel_en_mps[0] / t.vel_std_en_mps[0]), rms(&|t| t.vel_en_mps[1] / t.vel_std_en_mps[1])],
            pos_worst_sigma: worst(&|t, i| (t.pos_en_m[i] / t.pos_std_en_m[i]).abs()),
            vel_worst_sigma: worst(&|t, i| (t.vel_en_mps[i] / t.vel_std_en_mps[i]).abs()),
        }
    }
}

/// What the filter learnt about the azimuth and the drifts by the window's end, over the draws.
#[derive(Clone, Debug, Serialize)]
pub struct StateSummary {
    pub names: [&'static str; 4],
    /// The pipeline's prior 1σ.
    pub prior_std: [f64; 4],
    /// RMS over draws of the published 1σ at the end, and of the actual error.
    pub rms_std: [f64; 4],
    pub rms_error: [f64; 4],
    /// RMS of error/σ (1: the σ tells the truth).
    pub nees_rms: [f64; 4],
    /// RMS of the truth itself at the end (what an estimate of zero would miss).
    pub rms_truth: [f64; 4],
}

/// A draw's state errors at the end and the truth of the states then.
type StateAtEnd<'a> = (&'a StateErrors, [f64; 4]);

impl StateSummary {
    fn of(draws: &[DrawResult], cfg: &PipelineConfig) -> Option<Self> {
        let s: Vec<StateAtEnd> = draws.iter().filter_map(|d| d.corrected.states.as_ref().map(|e| (e, d.truth_states_at_end))).collect();
        if s.is_empty() {
            return None;
        }
        let n = s.len() as f64;
        let rms = |f: &dyn Fn(&StateAtEnd, usize) -> f64, i: usize| (s.iter().map(|x| f(x, i).powi(2)).sum::<f64>() / n).sqrt();
        Some(StateSummary {
            names: ["psi", "ex", "ey", "ez"],
            prior_std: [cfg.initial_azimuth_std_rad, cfg.initial_drift_std_rps, cfg.initial_drift_std_rps, cfg.initial_drift_std_rps],
            rms_std: std::array::from_fn(|i| rms(&|x, i| x.0.std[i], i)),
            rms_error: std::array::from_fn(|i| rms(&|x, i| x.0.error[i], i)),
            nees_rms: std::array::from_fn(|i| rms(&|x, i| x.0.error[i] / x.0.std[i], i)),
            rms_truth: std::array::from_fn(|i| rms(&|x, i| x.1[i], i)),
        })
    }
}

/// The Monte-Carlo's report (`--json` prints it).
#[derive(Clone, Debug, Serialize)]
pub struct McReport {
    pub config: McConfig,
    pub sigmas: DrawSigmas,
    /// The scored window, s: the whole cold flight, or the outage.
    pub window_s: [f64; 2],
    /// free INS / corrected, horizontal position at the window's end.
    pub ratio: Spread,
    pub corrected_pos_m: Spread,
    pub free_pos_m: Spread,
    pub corrected_max_pos_m: Spread,
    pub corrected_vel_rms_mps: Spread,
    /// Fraction of draws where the corrected error at the end is below the free INS's.
    pub better_than_free: f64,
    pub coverage: Coverage,
    /// Aided → outage: prediction alone, and the ratios against it.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub prediction_pos_m: Option<Spread>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub prediction_max_pos_m: Option<Spread>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ratio_vs_prediction: Option<Spread>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_ratio_vs_prediction: Option<Spread>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub prediction_coverage: Option<Coverage>,
    pub max_ratio_vs_free: Spread,
    pub free_max_pos_m: Spread,
    /// Draws whose autonomous mode was abandoned as implausible.
    pub abandoned: usize,
    /// The azimuth and the drifts at the end (corrected pipeline).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub states: Option<StateSummary>,
    pub draws: Vec<DrawResult>,
}

/// Every draw (over `cfg.threads` threads, merged in draw order), and the summary.
pub fn run(cfg: &McConfig) -> Result<McReport, McError> {
    cfg.validate()?;
    let next = std::sync::atomic::AtomicUsize::new(0);
    let threads = cfg.threads.clamp(1, cfg.draws);
    let mut results: Vec<Option<Result<DrawResult, McError>>> = (0..cfg.draws).map(|_| None).collect();
    std::thread::scope(|s| {
        let hs: Vec<_> = (0..threads)
            .map(|_| {
                s.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        if k >= cfg.draws {
                            return mine;
                        }
                        mine.push((k, run_draw(cfg, k)));
                    }
                })
            })
            .collect();
        for h in hs {
            for (k, r) in h.join().expect("autonomous-mc thread panicked") {
                results[k] = Some(r);
            }
        }
    });
    let draws: Vec<DrawResult> = results.into_iter().map(|r| r.expect("every draw run")).collect::<Result<_, _>>()?;
    Ok(summarise(cfg, draws))
}

fn summarise(cfg: &McConfig, draws: Vec<DrawResult>) -> McReport {
    let w = cfg.window();
    let n = draws.len() as f64;
    let pred: Vec<&Track> = draws.iter().filter_map(|d| d.prediction.as_ref()).collect();
    let has_pred = !pred.is_empty();
    McReport {
        config: cfg.clone(),
        sigmas: cfg.draw_sigmas(),
        window_s: [w.0, w.1],
        ratio: Spread::of(draws.iter().map(|d| d.ratio)),
        corrected_pos_m: Spread::of(draws.iter().map(|d| d.corrected.pos_m)),
        free_pos_m: Spread::of(draws.iter().map(|d| d.free_ins.pos_m)),
        corrected_max_pos_m: Spread::of(draws.iter().map(|d| d.corrected.max_pos_m)),
        corrected_vel_rms_mps: Spread::of(draws.iter().map(|d| d.corrected.vel_rms_mps)),
        better_than_free: draws.iter().filter(|d| d.corrected.pos_m < d.free_ins.pos_m).count() as f64 / n,
        coverage: Coverage::of(draws.iter().map(|d| &d.corrected)),
        prediction_pos_m: has_pred.then(|| Spread::of(pred.iter().map(|p| p.pos_m))),
        prediction_max_pos_m: has_pred.then(|| Spread::of(pred.iter().map(|p| p.max_pos_m))),
        ratio_vs_prediction: has_pred.then(|| Spread::of(draws.iter().filter_map(|d| d.ratio_vs_prediction))),
        max_ratio_vs_prediction: has_pred.then(|| Spread::of(draws.iter().filter_map(|d| d.max_ratio_vs_prediction))),
        prediction_coverage: has_pred.then(|| Coverage::of(pred.iter().copied())),
        max_ratio_vs_free: Spread::of(draws.iter().map(|d| d.max_ratio_vs_free)),
        free_max_pos_m: Spread::of(draws.iter().map(|d| d.free_ins.max_pos_m)),
        abandoned: draws.iter().filter(|d| d.corrected.abandoned).count(),
        states: StateSummary::of(&draws, &cfg.pipeline),
        draws,
    }
}

impl McReport {
    /// The human-readable summary.
    pub fn table(&self) -> String {
        use std::fmt::Write;
        let c = &self.config;
        let mut s = String::new();
        let sp = |x: &Spread, unit: &str, prec: usize| {
            format!("{:.p$} / {:.p$} / {:.p$} {unit} (min {:.p$}, max {:.p$})", x.p10, x.median, x.p90, x.min, x.max, p = prec)
        };
        let _ = writeln!(
            s,
            "autonomous-mc: {:?}, errors {:?}{}, {} draws, seed {}, {} Hz, {:.0}° latitude, {:.0} m/s; window {:.0}–{:.0} s",
            c.profile,
            c.errors,
            if c.manoeuvres { ", manoeuvres" } else { ", straight" },
            c.draws,
            c.seed,
            c.rate_hz,
            c.lat_deg,
            c.speed_mps,
            self.window_s[0],
            self.window_s[1]
        );
        let _ = writeln!(s, "percentiles p10 / median / p90 over the draws:");
        let _ = writeln!(s, "  position ratio free INS / corrected at the window's end: {}", sp(&self.ratio, "×", 2));
        let _ = writeln!(s, "  corrected position error at the end:                    {}", sp(&self.corrected_pos_m, "m", 1));
        let _ = writeln!(s, "  free INS position error at the end:                     {}", sp(&self.free_pos_m, "m", 1));
        let _ = writeln!(s, "  corrected largest position error in the window:         {}", sp(&self.corrected_max_pos_m, "m", 1));
        let _ = writeln!(s, "  free INS largest position error in the window:          {}", sp(&self.free_max_pos_m, "m", 1));
        let _ = writeln!(s, "  largest-error ratio free INS / corrected:               {}", sp(&self.max_ratio_vs_free, "×", 2));
        let _ = writeln!(s, "  corrected velocity error RMS (per axis, from 60 s):     {}", sp(&self.corrected_vel_rms_mps, "m/s", 3));
        if let (Some(p), Some(pm), Some(r), Some(rm)) =
            (&self.prediction_pos_m, &self.prediction_max_pos_m, &self.ratio_vs_prediction, &self.max_ratio_vs_prediction)
        {
            let _ = writeln!(s, "  prediction alone, position error at the end:            {}", sp(p, "m", 1));
            let _ = writeln!(s, "  prediction alone, largest position error:               {}", sp(pm, "m", 1));
            let _ = writeln!(s, "  ratio prediction / corrected at the end:                {}", sp(r, "×", 2));
            let _ = writeln!(s, "  ratio prediction / corrected, largest error:            {}", sp(rm, "×", 2));
        }
        let _ = writeln!(s, "  corrected below the free INS at the end in {:.0} % of the draws", 100.0 * self.better_than_free);
        let cov = |s: &mut String, name: &str, v: &Coverage| {
            let _ = writeln!(
                s,
                "{name}: inside ±3σ at the end: position {:.0} % of draws, velocity {:.0} %; over the window's seconds {:.1} % / {:.1} %; RMS error/σ at the end: position E {:.2} N {:.2}, velocity E {:.2} N {:.2}; worst {:.1}σ / {:.1}σ",
                100.0 * v.pos_3sigma,
                100.0 * v.vel_3sigma,
                100.0 * v.pos_3sigma_time,
                100.0 * v.vel_3sigma_time,
                v.pos_nees_rms[0],
                v.pos_nees_rms[1],
                v.vel_nees_rms[0],
                v.vel_nees_rms[1],
                v.pos_worst_sigma,
                v.vel_worst_sigma
            );
        };
        cov(&mut s, "published σ (corrected)", &self.coverage);
        if let Some(p) = &self.prediction_coverage {
            cov(&mut s, "published σ (prediction alone)", p);
        }
        if let Some(st) = &self.states {
            let _ = writeln!(s, "at the end (corrected): state, prior σ, RMS σ, RMS error, RMS error/σ, RMS truth:");
            for i in 0..4 {
                let _ = writeln!(
                    s,
                    "  {:<4} {:.3e} {:.3e} {:.3e} {:.2} {:.3e}",
                    st.names[i], st.prior_std[i], st.rms_std[i], st.rms_error[i], st.nees_rms[i], st.rms_truth[i]
                );
            }
        }
        if self.abandoned > 0 {
            let _ = writeln!(s, "autonomous mode abandoned as implausible in {} draws", self.abandoned);
        }
        s
    }
}
