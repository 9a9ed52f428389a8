//! The synchronous per-message pipeline shared by the ROS node and `navc replay`: what is tested
//! offline is what flies.
//!
//! Inputs are INS solutions, GNSS velocities and DISS samples, each with its measurement stamp.
//! They are re-ordered by stamp within a bounded lateness window (an input older than what was
//! already released is counted late and dropped); aiding measurements wait for the INS sample
//! at or after their stamp so that the INS velocity is interpolated to the measurement time.
//! The estimator runs the `platform10` error model (velocity errors, platform angles, drifts,
//! latitude/longitude errors) with z = V_INS − V_aid (horizontal ENU):
//! - GNSS: `z = [δVx, δVy] + v`, R from the message's covariance;
//! - DISS: the body-frame ground speed and drift angle rotated with the INS heading, so the
//!   azimuth error enters: `z = [δVx + ψ V_N, δVy − ψ V_E] + v` — this is what makes ψ
//!   observable from Doppler (§4.7).
//!
//! The mode (GNSS, DISS, both, INS only) follows which aids are fresh; without aids the estimate
//! is propagated (predict-only) once per `predict_period_s`. Every INS sample yields a corrected
//! navigation output (INS minus the estimated errors) as soon as it arrives — not after the
//! lateness window — so the node's latency is one step, not `lateness_s`.

use crate::analysis::live::LiveObservability;
use crate::estimate::{
    BankConfig, Estimate, EstimateError, Estimator, FixedNoise, Jazwinski, Measurement, MovingBank, OverloadWindow, OverloadWindowConfig,
    Prior, StepReport, WindowSource,
};
use crate::model::platform::{ALPHA, BETA, DLAT, DLON, DVX, DVY, PSI};
use crate::model::{transition, Discretisation, ErrorModel, FlightConditions, Platform10, PlatformParams};
use crate::sim::log::InsSample;
use crate::sim::sensors::{DissSample, GnssFixSample, GnssVelocitySample};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};
use std::cmp::Ordering;
use std::collections::{BinaryHeap, VecDeque};
use thiserror::Error;

const N: usize = 10;

/// Inputs held for re-ordering at most (aids piling up while no INS arrives are shed beyond it).
const MAX_QUEUED: usize = 10_000;

#[derive(Debug, Error)]
pub enum PipelineError {
    #[error("pipeline setting `{key}`: {why}")]
    Config { key: String, why: String },
    #[error(transparent)]
    Estimate(#[from] EstimateError),
}

/// Which estimator runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EstimatorKind {
    Kalman,
    Jazwinski,
    Bank,
}

/// Pipeline settings (SI). Every key has a default.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PipelineConfig {
    /// `kalman` (configured Q), `jazwinski` (q̂ × configured Q shape) or `bank` (learns Q). Default kalman.
    pub estimator: EstimatorKind,
    /// Jazwinski window, samples (ignored with `overload_window`). Default 50.
    pub window: usize,
    /// Overload-driven window for Jazwinski / the bank's memory. Default none.
    pub overload_window: Option<OverloadWindowConfig>,
    pub discretisation: Discretisation,
    /// Re-ordering window: inputs are processed once the newest stamp is this much later, s. Default 0.2.
    pub lateness_s: f64,
    /// An aid is fresh for this long after its last sample, s. Default 2.
    pub aid_timeout_s: f64,
    pub use_gnss: bool,
    pub use_diss: bool,
    /// Use GNSS position fixes (`Input::GnssFix`, the node's `/gnss/fix`): they correct the
    /// latitude/longitude errors, which velocity aiding leaves to drift. Default false.
    pub use_gnss_fix: bool,
    /// Fading time constant of the live observability degree published with every estimate, s
    /// (`analysis::live`); 0 = off (the degrees are then empty). Default 10 (rises within a turn, fades within a minute of level flight).
    pub observability_window_s: f64,
    /// Freeze (leave out of the update, Schmidt-style) every state whose live observability
    /// degree is below this, 0–1; 0 = off. Default 0 (monograph 4.5; needs the degree on).
    pub freeze_below_degree: f64,
    /// 1σ of the DISS ground-speed scale-factor error (not estimated: added to the along-track
    /// noise as (σ·V)²), dimensionless. Default 1e-3 (0.1 %).
    pub diss_scale_factor_std: f64,
    /// Predict-only period without aids, s. Default 1.
    pub predict_period_s: f64,
    /// Accelerometer noise held over a filter step, m/s² (the model's noise convention). Default 2e-3.
    pub accel_noise_std_mps2: f64,
    /// Stationary RMS of the Markov gyro drift, rad/s. Default 1.7e-7 (0.035 °/h).
    pub drift_std_rps: f64,
    /// Drift Markov parameter μ, 1/s. Default 1.667e-4.
    pub drift_markov_per_s: f64,
    /// Initial std: velocity (m/s), tilt (rad), azimuth (rad), drift (rad/s), position (rad).
    pub initial_velocity_std_mps: f64,
    pub initial_tilt_std_rad: f64,
    pub initial_azimuth_std_rad: f64,
    pub initial_drift_std_rps: f64,
    pub initial_position_std_rad: f64,
}

impl Default for PipelineConfig {
    fn default() -> Self {
        PipelineConfig {
            estimator: EstimatorKind::Kalman,
            window: 50,
            overload_window: None,
            discretisation: Discretisation::Taylor4,
            lateness_s: 0.2,
            aid_timeout_s: 2.0,
            use_gnss: true,
            use_diss: true,
            diss_scale_factor_std: 1e-3,
            use_gnss_fix: false,
            observability_window_s: 10.0,
            freeze_below_degree: 0.0,
            predict_period_s: 1.0,
            accel_noise_std_mps2: 2e-3,
            drift_std_rps: 1.7e-7,
            drift_markov_per_s: 0.01 / 60.0,
            initial_velocity_std_mps: 1.0,
            initial_tilt_std_rad: 3e-4,
            initial_azimuth_std_rad: 2e-3,
            initial_drift_std_rps: 3e-7,
            initial_position_std_rad: 1e-6,
        }
    }
}

impl PipelineConfig {
    pub fn validate(&self) -> Result<(), PipelineError> {
        let bad = |key: &str, why: &str| Err(PipelineError::Config { key: key.into(), why: why.into() });
        for (k, v) in [
            ("lateness_s", self.lateness_s),
            ("diss_scale_factor_std", self.diss_scale_factor_std),
            ("aid_timeout_s", self.aid_timeout_s),
            ("accel_noise_std_mps2", self.accel_noise_std_mps2),
            ("drift_std_rps", self.drift_std_rps),
            ("drift_markov_per_s", self.drift_markov_per_s),
            ("initial_velocity_std_mps", self.initial_velocity_std_mps),
            ("initial_tilt_std_rad", self.initial_tilt_std_rad),
            ("initial_azimuth_std_rad", self.initial_azimuth_std_rad),
            ("initial_drift_std_rps", self.initial_drift_std_rps),
            ("initial_position_std_rad", self.initial_position_std_rad),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(k, "must be finite and ≥ 0");
            }
        }
        if !(self.predict_period_s.is_finite() && self.predict_period_s > 0.0) {
            return bad("predict_period_s", "must be finite and > 0");
        }
        if self.window == 0 {
            return bad("window", "must be ≥ 1");
        }
        if !(self.observability_window_s.is_finite() && self.observability_window_s >= 0.0) {
            return bad("observability_window_s", "must be finite and ≥ 0");
        }
        if !(0.0..1.0).contains(&self.freeze_below_degree) {
            return bad("freeze_below_degree", "must be in [0, 1)");
        }
        if self.freeze_below_degree > 0.0 && self.observability_window_s == 0.0 {
            return bad("freeze_below_degree", "needs the live degree: set observability_window_s > 0");
        }
        if let Some(o) = &self.overload_window {
            o.validate().map_err(|e| PipelineError::Config { key: "overload_window".into(), why: e.to_string() })?;
        }
        Ok(())
    }
}

/// One input message.
#[derive(Clone, Debug, PartialEq)]
pub enum Input {
    Ins(InsSample),
    GnssVelocity(GnssVelocitySample),
    Diss(DissSample),
    /// A GNSS position fix (used when `use_gnss_fix`): corrects the latitude/longitude errors.
    GnssFix(GnssFixSample),
}

impl Input {
    pub fn stamp_s(&self) -> f64 {
        match self {
            Input::Ins(i) => i.t_s,
            Input::GnssVelocity(g) => g.stamp_s,
            Input::Diss(d) => d.stamp_s,
            Input::GnssFix(f) => f.stamp_s,
        }
    }
}

/// Aiding mode, from which aids are fresh.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    InsOnly,
    Gnss,
    Diss,
    GnssDiss,
}

/// Corrected navigation at an INS sample.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CorrectedNav {
    pub t_s: f64,
    pub mode: Mode,
    pub lat_rad: f64,
    pub lon_rad: f64,
    pub alt_m: f64,
    pub vel_enu_mps: [f64; 3],
    pub roll_rad: f64,
    pub pitch_rad: f64,
    pub yaw_rad: f64,
    /// 1σ of the corrected east/north velocity, m/s.
    pub vel_std_mps: [f64; 2],
    /// 1σ of the corrected east/north position, m.
    pub pos_std_m: [f64; 2],
    /// 1σ of the corrected roll, pitch, yaw, rad.
    pub att_std_rad: [f64; 3],
}

/// The error estimate after an update.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ErrorEstimate {
    pub t_s: f64,
    pub estimator: String,
    pub mode: Mode,
    /// `gnss` or `diss`: the aid of this update.
    pub source: &'static str,
    pub state_names: [&'static str; N],
    pub values: [f64; N],
    pub std: [f64; N],
    pub report: StepReport<2>,
    /// Live observability degree per state (0–1, `analysis::live`), when on.
    pub observability: Option<[f64; N]>,
    /// States left out of this update (`freeze_below_degree`).
    pub frozen: [bool; N],
}

/// Counters for diagnostics.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Counters {
    pub accepted: u64,
    pub late: u64,
    pub rejected_input: u64,
    pub refused_steps: u64,
    pub gated: u64,
}

/// What one input produced.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Output {
    Corrected(CorrectedNav),
    Estimate(ErrorEstimate),
    Mode { t_s: f64, mode: Mode },
}

struct Queued {
    stamp: f64,
    /// Tie-break at equal stamps, independent of arrival: INS, then GNSS, then DISS.
    rank: u8,
    seq: u64,
    input: Input,
}

impl PartialEq for Queued {
    fn eq(&self, o: &Self) -> bool {
        self.cmp(o) == Ordering::Equal
    }
}
impl Eq for Queued {}
impl PartialOrd for Queued {
    fn partial_cmp(&self, o: &Self) -> Option<Ordering> {
        Some(self.cmp(o))
    }
}
impl Ord for Queued {
    // min-heap by (stamp, arrival order)
    fn cmp(&self, o: &Self) -> Ordering {
        o.stamp.total_cmp(&self.stamp).then(o.rank.cmp(&self.rank)).then(o.seq.cmp(&self.seq))
    }
}

/// The pipeline.
pub struct Pipeline {
    cfg: PipelineConfig,
    est: Box<dyn Estimate<N, 2>>,
    heap: BinaryHeap<Queued>,
    seq: u64,
    newest: f64,
    released: f64,
    prev_ins: Option<InsSample>,
    pending_aids: VecDeque<Input>,
    last_gnss: f64,
    last_diss: f64,
    mode: Mode,
    counters: Counters,
    r_earth: f64,
    state_names: [&'static str; N],
    /// The estimator's clock has been set to the first input's stamp.
    anchored: bool,
    model: Platform10,
    live: Option<LiveObservability<N>>,
    /// Time of the last update the live degree saw.
    live_t: f64,
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn live_of(cfg: &PipelineConfig, sd: &[f64; N]) -> Option<LiveObservability<N>> {
    (cfg.observability_window_s > 0.0)
        .then(|| LiveObservability::new(&SVector::<f64, N>::from_fn(|i, _| sd[i] * sd[i]), cfg.observability_window_s))
}

fn initial_std(cfg: &PipelineConfig) -> [f64; N] {
    [
        cfg.initial_velocity_std_mps,
        cfg.initial_velocity_std_mps,
        cfg.initial_tilt_std_rad,
        cfg.initial_tilt_std_rad,
        cfg.initial_azimuth_std_rad,
        cfg.initial_drift_std_rps,
        cfg.initial_drift_std_rps,
        cfg.initial_drift_std_rps,
        cfg.initial_position_std_rad,
        cfg.initial_position_std_rad,
    ]
}

fn model_of(cfg: &PipelineConfig) -> Result<(PlatformParams, Platform10), PipelineError> {
    let params = PlatformParams { drift_markov_per_s: cfg.drift_markov_per_s, ..Default::default() };
    let model = Platform10::new(params).map_err(|e| PipelineError::Config { key: "model".into(), why: e.to_string() })?;
    Ok((params, model))
}

/// The estimator `cfg` names, started from `prior` (a fresh start or the running estimate).
fn build_estimator(cfg: &PipelineConfig, model: Platform10, prior: Prior<N>) -> Result<Box<dyn Estimate<N, 2>>, PipelineError> {
    let a2 = cfg.accel_noise_std_mps2.powi(2);
    let d2 = cfg.drift_std_rps.powi(2);
    let q = SMatrix::<f64, 5, 5>::from_diagonal(&nalgebra::Vector5::new(a2, a2, d2, d2, d2));
    let window = || -> Result<WindowSource, PipelineError> {
        Ok(match &cfg.overload_window {
            Some(o) => WindowSource::Overload(OverloadWindow::new(*o).map_err(EstimateError::from)?),
            None => WindowSource::Fixed(cfg.window),
        })
    };
    Ok(match cfg.estimator {
        EstimatorKind::Kalman => {
            Box::new(Estimator::new("kalman", model, cfg.discretisation, FixedNoise::<5, 2>::new(q, None)?, WindowSource::Fixed(1), prior)?)
        }
        EstimatorKind::Jazwinski => {
            Box::new(Estimator::new("jazwinski", model, cfg.discretisation, Jazwinski::<5>::new(q, cfg.window.max(50)), window()?, prior)?)
        }
        EstimatorKind::Bank => {
            let mut h = SMatrix::<f64, 2, N>::zeros();
            h[(0, DVX)] = 1.0;
            h[(1, DVY)] = 1.0;
            let bank = BankConfig { points: 3, learn_r: false, ..Default::default() };
            let mem = cfg.overload_window.as_ref().map(|_| window()).transpose()?;
            Box::new(MovingBank::<Platform10, N, 5, 2>::new("bank", model, cfg.discretisation, bank, mem, prior, &h, 0.2)?)
        }
    })
}

impl Pipeline {
    /// The estimator's clock starts at the stamp of the first input released to it, whatever the
    /// time base (sim time from 0, or wall-clock epoch stamps).
    pub fn new(cfg: PipelineConfig) -> Result<Self, PipelineError> {
        let t0_s = 0.0;
        cfg.validate()?;
        let (params, model) = model_of(&cfg)?;
        let state_names = model.state_names();
        let sd = initial_std(&cfg);
        let prior = Prior { t_s: t0_s, x: SVector::zeros(), p: SMatrix::from_diagonal(&SVector::<f64, N>::from_fn(|i, _| sd[i] * sd[i])) };
        let est = build_estimator(&cfg, model, prior)?;
        let live = live_of(&cfg, &sd);
        let r_earth = params.earth_radius_m;
        Ok(Pipeline {
            cfg,
            est,
            heap: BinaryHeap::new(),
            seq: 0,
            newest: f64::NEG_INFINITY,
            released: f64::NEG_INFINITY,
            prev_ins: None,
            pending_aids: VecDeque::new(),
            last_gnss: f64::NEG_INFINITY,
            last_diss: f64::NEG_INFINITY,
            mode: Mode::InsOnly,
            counters: Counters::default(),
            r_earth,
            state_names,
            anchored: false,
            model,
            live,
            live_t: f64::NAN,
        })
    }

    /// Switch estimator or settings while running: the new estimator starts from the running
    /// estimate (state, covariance, time), so a switch costs no re-convergence. On any error the
    /// pipeline is left exactly as it was.
    pub fn reconfigure(&mut self, cfg: PipelineConfig) -> Result<(), PipelineError> {
        cfg.validate()?;
        let (_, model) = model_of(&cfg)?;
        let prior = Prior { t_s: self.est.time_s(), x: *self.est.state(), p: *self.est.covariance() };
        self.est = build_estimator(&cfg, model, prior)?;
        if cfg.observability_window_s != self.cfg.observability_window_s {
            self.live = live_of(&cfg, &initial_std(&cfg));
            self.live_t = f64::NAN;
        }
        self.model = model;
        self.cfg = cfg;
        Ok(())
    }

    /// Start over (a time jump backwards, a new flight): queue, estimate and modes from scratch;
    /// the counters are kept.
    pub fn reset(&mut self) -> Result<(), PipelineError> {
        let counters = self.counters;
        *self = Pipeline::new(self.cfg.clone())?;
        self.counters = counters;
        Ok(())
    }

    /// The newest stamp released to the estimator (−∞ before the first).
    pub fn released_s(&self) -> f64 {
        self.released
    }

    pub fn config(&self) -> &PipelineConfig {
        &self.cfg
    }

    /// Current aiding mode.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    pub fn counters(&self) -> Counters {
        self.counters
    }

    pub fn estimator_name(&self) -> &str {
        self.est.name()
    }

    /// Offer one input; returns what became ready.
    pub fn push(&mut self, input: Input) -> Vec<Output> {
        let stamp = input.stamp_s();
        let ok = stamp.is_finite()
            && match &input {
                Input::Ins(i) => {
                    finite(&[i.lat_rad, i.lon_rad, i.alt_m, i.roll_rad, i.pitch_rad, i.yaw_rad])
                        && finite(&i.vel_enu_mps)
                        && finite(&i.specific_force_enu_mps2)
                }
                Input::GnssVelocity(g) => {
                    finite(&g.vel_enu_mps) && finite(&g.covariance_m2ps2) && g.covariance_m2ps2[0] > 0.0 && g.covariance_m2ps2[4] > 0.0
                }
                Input::Diss(d) => {
                    finite(&[d.ground_speed_mps, d.drift_angle_rad, d.speed_std_mps, d.drift_angle_std_rad]) && d.speed_std_mps > 0.0
                }
                Input::GnssFix(f) => {
                    finite(&[f.lat_rad, f.lon_rad, f.alt_m])
                        && finite(&f.position_covariance_m2)
                        && f.position_covariance_m2[0] > 0.0
                        && f.position_covariance_m2[4] > 0.0
                        && f.lat_rad.abs() < 1.5
                }
            };
        if !ok {
            self.counters.rejected_input += 1;
            return Vec::new();
        }
        if stamp <= self.released {
            self.counters.late += 1;
            // too late for the estimator, not for the user: the INS sample is still corrected
            // with the estimate as it stands
            return match &input {
                Input::Ins(i) => vec![Output::Corrected(self.correct(i))],
                _ => Vec::new(),
            };
        }
        self.seq += 1;
        let arrived_ins = match &input {
            Input::Ins(i) => Some(*i),
            _ => None,
        };
        let rank = match &input {
            Input::Ins(_) => 0,
            Input::GnssVelocity(_) => 1,
            Input::Diss(_) => 2,
            Input::GnssFix(_) => 3,
        };
        self.heap.push(Queued { stamp, rank, seq: self.seq, input });
        // The INS stream drives the release: aids wait for the INS sample after them anyway, and a
        // stalled INS stream (a backlog in the middleware) must delay the aids, not make the INS
        // samples late when they arrive.
        let mut out = Vec::new();
        if rank == 0 {
            self.newest = self.newest.max(stamp);
        } else if self.heap.len() > MAX_QUEUED {
            // no INS for a long while: shed the oldest queued input rather than grow without bound
            if let Some(q) = self.heap.pop() {
                self.released = q.stamp;
                self.counters.late += 1;
            }
        }
        while let Some(top) = self.heap.peek() {
            if top.stamp > self.newest - self.cfg.lateness_s {
                break;
            }
            let q = self.heap.pop().expect("peeked");
            self.released = q.stamp;
            self.process(q.input, &mut out);
        }
        // Corrected navigation goes out on arrival, with the estimate as it stands: waiting for the
        // lateness window would delay it by `lateness_s`, while the errors move on the Schuler
        // time scale (84 min) — the estimate a fraction of a second old is as good.
        if let Some(ins) = arrived_ins {
            out.push(Output::Corrected(self.correct(&ins)));
        }
        out
    }

    /// Process everything still queued (end of a replay).
    pub fn flush(&mut self) -> Vec<Output> {
        let mut out = Vec::new();
        while let Some(q) = self.heap.pop() {
            self.released = q.stamp;
            self.process(q.input, &mut out);
        }
        out
    }

    fn process(&mut self, input: Input, out: &mut Vec<Output>) {
        if !self.anchored {
            // nothing has happened yet: the same prior, at the first stamp
            // (built the same way at construction, so this cannot fail; if it did, the old clock stays)
            let prior = Prior { t_s: input.stamp_s(), x: *self.est.state(), p: *self.est.covariance() };
            if let Ok(est) = model_of(&self.cfg).and_then(|(_, model)| build_estimator(&self.cfg, model, prior)) {
                self.est = est;
            }
            self.anchored = true;
        }
        self.counters.accepted += 1;
        match input {
            Input::Ins(ins) => self.on_ins(ins, out),
            aid => self.pending_aids.push_back(aid),
        }
    }

    fn conditions(&self, ins: &InsSample) -> FlightConditions {
        let mut c = FlightConditions::level(ins.lat_rad, ins.vel_enu_mps[0], ins.vel_enu_mps[1], self.r_earth);
        c.accel_east_mps2 = ins.specific_force_enu_mps2[0];
        c.accel_north_mps2 = ins.specific_force_enu_mps2[1];
        c
    }

    fn on_ins(&mut self, ins: InsSample, out: &mut Vec<Output>) {
        // aids stamped up to this INS sample: interpolate the INS between the previous and this one
        while let Some(aid) = self.pending_aids.front() {
            if aid.stamp_s() > ins.t_s {
                break;
            }
            let aid = self.pending_aids.pop_front().expect("front");
            let t = aid.stamp_s();
            let at = match &self.prev_ins {
                Some(p) if p.t_s < ins.t_s && t >= p.t_s => interpolate(p, &ins, t),
                _ => ins,
            };
            self.update(aid, &at, out);
        }
        self.set_mode(ins.t_s, out);
        if self.mode == Mode::InsOnly && ins.t_s - self.est.time_s() >= self.cfg.predict_period_s {
            let cond = self.conditions(&ins);
            if self.est.step(ins.t_s, &cond, None).is_err() {
                self.counters.refused_steps += 1;
            }
        }
        self.prev_ins = Some(ins);
    }

    fn set_mode(&mut self, t: f64, out: &mut Vec<Output>) {
        let fresh = |last: f64| t - last <= self.cfg.aid_timeout_s;
        let mode = match (self.cfg.use_gnss && fresh(self.last_gnss), self.cfg.use_diss && fresh(self.last_diss)) {
            (true, true) => Mode::GnssDiss,
            (true, false) => Mode::Gnss,
            (false, true) => Mode::Diss,
            (false, false) => Mode::InsOnly,
        };
        if mode != self.mode {
            self.mode = mode;
            out.push(Output::Mode { t_s: t, mode });
        }
    }

    fn update(&mut self, aid: Input, ins: &InsSample, out: &mut Vec<Output>) {
        let mut h = SMatrix::<f64, 2, N>::zeros();
        h[(0, DVX)] = 1.0;
        h[(1, DVY)] = 1.0;
        let (z, r, source) = match aid {
            Input::GnssVelocity(g) => {
                if !self.cfg.use_gnss {
                    return;
                }
                self.last_gnss = g.stamp_s;
                let _ = self.est.observe_velocity(g.stamp_s, g.vel_enu_mps);
                let c = &g.covariance_m2ps2;
                let z = SVector::<f64, 2>::new(ins.vel_enu_mps[0] - g.vel_enu_mps[0], ins.vel_enu_mps[1] - g.vel_enu_mps[1]);
                (z, SMatrix::<f64, 2, 2>::new(c[0], c[1], c[3], c[4]), "gnss")
            }
            Input::Diss(d) => {
                if !self.cfg.use_diss {
                    return;
                }
                self.last_diss = d.stamp_s;
                let v = d.velocity_enu_mps(ins.yaw_rad);
                // the INS heading rotates the Doppler velocity: its azimuth error ψ enters z
                h[(0, PSI)] = v[1];
                h[(1, PSI)] = -v[0];
                let track = ins.yaw_rad + d.drift_angle_rad;
                let (ct, st) = (track.cos(), track.sin());
                // the DISS scale-factor error is not a state: its along-track share enters as noise
                // so that the covariance stays honest about it
                let s_along = d.speed_std_mps.powi(2) + (self.cfg.diss_scale_factor_std * d.ground_speed_mps).powi(2);
                let s_cross = (d.ground_speed_mps * d.drift_angle_std_rad).powi(2);
                let r = SMatrix::<f64, 2, 2>::new(
                    s_along * ct * ct + s_cross * st * st,
                    (s_along - s_cross) * ct * st,
                    (s_along - s_cross) * ct * st,
                    s_along * st * st + s_cross * ct * ct,
                );
                (SVector::<f64, 2>::new(ins.vel_enu_mps[0] - v[0], ins.vel_enu_mps[1] - v[1]), r, "diss")
            }
            Input::GnssFix(f) => {
                if !self.cfg.use_gnss_fix {
                    return;
                }
                // z = INS position − fix, as latitude/longitude errors (rad); R from the ENU
                // covariance (m²) over the radii of the sphere the model uses
                h[(0, DVX)] = 0.0;
                h[(1, DVY)] = 0.0;
                h[(0, DLAT)] = 1.0;
                h[(1, DLON)] = 1.0;
                let (rn, re) = (self.r_earth, self.r_earth * ins.lat_rad.cos());
                let c = &f.position_covariance_m2;
                let r = SMatrix::<f64, 2, 2>::new(c[4] / (rn * rn), c[1] / (rn * re), c[3] / (rn * re), c[0] / (re * re));
                let dlon = (ins.lon_rad - f.lon_rad + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI;
                (SVector::<f64, 2>::new(ins.lat_rad - f.lat_rad, dlon), r, "gnss_fix")
            }
            Input::Ins(_) => return,
        };
        self.set_mode(ins.t_s, out);
        // two aids with one stamp: the second is applied 1 µs later (the model barely moves)
        let t = if ins.t_s <= self.est.time_s() { self.est.time_s() + 1e-6 } else { ins.t_s };
        let cond = self.conditions(ins);
        // the live degree over the fading window, this measurement included; it also picks the
        // states to freeze for this update
        let mut frozen = [false; N];
        let observability = match &mut self.live {
            Some(live) => {
                let dt = if self.live_t.is_finite() { (t - self.live_t).max(0.0) } else { 0.0 };
                if dt > 0.0 {
                    let a = self.model.system_matrix(&cond);
                    live.propagate(&transition(&(-a), dt, self.cfg.discretisation), dt);
                }
                self.live_t = t;
                live.add(&h, &r);
                let d = live.degrees();
                if self.cfg.freeze_below_degree > 0.0 {
                    frozen = std::array::from_fn(|i| d[i] < self.cfg.freeze_below_degree);
                }
                Some(d)
            }
            None => None,
        };
        self.est.set_frozen(frozen.iter().any(|&f| f).then_some(frozen));
        match self.est.step(t, &cond, Some(&Measurement { z, h, r })) {
            Ok(report) => {
                if report.gated {
                    self.counters.gated += 1;
                }
                let x = self.est.state();
                let p = self.est.covariance();
                out.push(Output::Estimate(ErrorEstimate {
                    t_s: t,
                    estimator: self.est.name().to_string(),
                    mode: self.mode,
                    source,
                    state_names: self.state_names,
                    values: std::array::from_fn(|i| x[i]),
                    std: std::array::from_fn(|i| p[(i, i)].max(0.0).sqrt()),
                    report,
                    observability,
                    frozen,
                }));
            }
            Err(_) => self.counters.refused_steps += 1,
        }
    }

    /// INS minus the estimated errors.
    fn correct(&self, ins: &InsSample) -> CorrectedNav {
        let x = self.est.state();
        let p = self.est.covariance();
        let (cy, sy) = (ins.yaw_rad.cos(), ins.yaw_rad.sin());
        let sd = |i: usize| p[(i, i)].max(0.0).sqrt();
        CorrectedNav {
            t_s: ins.t_s,
            mode: self.mode,
            lat_rad: ins.lat_rad - x[DLAT],
            lon_rad: ins.lon_rad - x[DLON],
            alt_m: ins.alt_m,
            vel_enu_mps: [ins.vel_enu_mps[0] - x[DVX], ins.vel_enu_mps[1] - x[DVY], ins.vel_enu_mps[2]],
            roll_rad: ins.roll_rad - (x[ALPHA] * cy + x[BETA] * sy),
            pitch_rad: ins.pitch_rad - (-x[ALPHA] * sy + x[BETA] * cy),
            yaw_rad: ins.yaw_rad - x[PSI],
            vel_std_mps: [sd(DVX), sd(DVY)],
            pos_std_m: [sd(DLON) * self.r_earth * ins.lat_rad.cos(), sd(DLAT) * self.r_earth],
            // roll/pitch errors are the tilts rotated into the body axes (heading only)
            att_std_rad: [
                (p[(ALPHA, ALPHA)] * cy * cy + 2.0 * p[(ALPHA, BETA)] * cy * sy + p[(BETA, BETA)] * sy * sy).max(0.0).sqrt(),
                (p[(ALPHA, ALPHA)] * sy * sy - 2.0 * p[(ALPHA, BETA)] * cy * sy + p[(BETA, BETA)] * cy * cy).max(0.0).sqrt(),
                sd(PSI),
            ],
        }
    }
}

/// Linear interpolation of the INS solution to `t` between `a` and `b`.
fn interpolate(a: &InsSample, b: &InsSample, t: f64) -> InsSample {
    let f = ((t - a.t_s) / (b.t_s - a.t_s)).clamp(0.0, 1.0);
    let l = |x: f64, y: f64| x + (y - x) * f;
    let l3 = |x: [f64; 3], y: [f64; 3]| std::array::from_fn(|i| l(x[i], y[i]));
    let dyaw = (b.yaw_rad - a.yaw_rad + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI) - std::f64::consts::PI;
    InsSample {
        t_s: t,
        lat_rad: l(a.lat_rad, b.lat_rad),
        lon_rad: l(a.lon_rad, b.lon_rad),
        alt_m: l(a.alt_m, b.alt_m),
        vel_enu_mps: l3(a.vel_enu_mps, b.vel_enu_mps),
        specific_force_enu_mps2: l3(a.specific_force_enu_mps2, b.specific_force_enu_mps2),
        roll_rad: l(a.roll_rad, b.roll_rad),
        pitch_rad: l(a.pitch_rad, b.pitch_rad),
        yaw_rad: a.yaw_rad + dyaw * f,
        platform_rate_rps: l3(a.platform_rate_rps, b.platform_rate_rps),
    }
}
