//! The synchronous per-message pipeline shared by the ROS node and `navc replay`: what is tested
//! offline is what flies.
//!
//! **Inputs** ([`Input`], from [`crate::measure`]) are INS solutions and aiding samples, each with
//! its measurement stamp. **Aiding sources** ([`crate::aid`]) validate, form and gate their own
//! measurements of the `platform11` error state (velocity errors, platform angles, drifts,
//! latitude/longitude errors, DISS scale factor) and keep their own status.
//!
//! **Delayed fusion horizon** (after PX4 EKF2): the estimator runs `max_latency_s` behind the
//! newest INS stamp. Inputs wait in a stamp-ordered buffer until they fall behind the horizon, so
//! an aid that arrives up to `max_latency_s` after its stamp is fused at its own stamp, with the
//! INS solution interpolated to that stamp. An aid older than the horizon is dropped, counted,
//! and named once in a notice that says which setting to raise. Every INS sample still yields a
//! corrected output *on arrival*: the delayed estimate propagated to the INS stamp through the
//! error model (state and covariance), so the output's latency is one step, not the horizon.
//!
//! **Time faults.** INS stamps define the time base. An INS stamp more than `max_gap_s` ahead of
//! the newest or `time_jump_s` behind it is *off the base*: it is held, and if
//! `time_jump_confirm_samples` consecutive INS samples agree on the new base (a source restarted,
//! sim time → wall time) the estimator restarts on it (a [`Output::Reset`]); if the old base
//! resumes first, the held samples were outliers and are dropped, counted. The estimator's clock
//! starts at the first released INS stamp (aids never anchor it). Exact duplicates (same source,
//! same stamp) are taken once. INS samples outside the physical bounds of
//! [`crate::measure::ins_bounds`] never reach the estimator or an output.
//!
//! **Mode** (GNSS, DISS, both, INS only) follows which aids were *fused* (not merely received)
//! within `aid_timeout_s`; without aids the estimate is propagated once per `predict_period_s`.

use crate::aid::{self, Aid, AidStatus, Build, Rejection, SharedEstimate, UpdateReport, N, W};
use crate::compensation::{Apply, Compensator};
use crate::estimate::observability::LiveObservability;
use crate::estimate::{AdaptiveParams, BankParams, EstimateError, EstimatorKind, EstimatorSpec, JazwinskiParams, KalmanParams, Prior};
use crate::forecast::{Bridging, BridgingConfig, BridgingStatus, Executor, Forecaster, CORRECTED};
use crate::measure::precession::{FormationError, Reconstructor};
use crate::measure::{wrap_pi, InsSample, PlatformAngleSample, PrecessionSample};
use crate::model::platform::{ALPHA, BETA, DLAT, DLON, DVX, DVY, PSI};
use crate::model::{transition, Discretisation, ErrorModel, FlightConditions, Platform11, PlatformParams};
use nalgebra::{SMatrix, SVector};
use serde::{Deserialize, Serialize};
use std::cmp::Ordering;
use std::collections::{BinaryHeap, VecDeque};
use thiserror::Error;

pub use crate::aid::diss::DissConfig;
pub use crate::aid::gnss_fix::GnssFixConfig;
pub use crate::aid::gnss_velocity::GnssVelocityConfig;
pub use crate::aid::precession::AutonomousConfig;
pub use crate::compensation::CompensationConfig;
pub use crate::measure::Input;

/// Inputs held in the buffer at most (aids piling up while no INS arrives are shed beyond it).
const MAX_QUEUED: usize = 100_000;
/// Precession health stamps kept at most (the horizon prunes them long before, at any rate).
const MAX_HEALTH: usize = 4096;
/// Precession samples held ahead of the INS at most (≈ 10 s of 400 Hz pick-offs; the INS has
/// stopped if they pile up further).
const MAX_PRECESSION_HELD: usize = 4096;
/// Recent stamps remembered per source for duplicate detection.
const RECENT: usize = 32;
/// Stamps this close are one instant when the pipeline decides *when* something happens (the
/// buffer's order, the horizon's release, an aid at an INS stamp and the INS pair it is
/// interpolated between, the predict and fuse periods, the mode's timeouts).
/// Why: the node gets stamps as builtin_interfaces/Time (whole nanoseconds) and a replay gets the
/// log's float seconds, so the same instant differs in the last bits (4.15 against
/// 4.149999999999993), and an exact comparison flipped ties between them: the node then took an
/// update one INS sample before the replay did (up to 0.23 m in the autonomous mode). 1 µs is far
/// below any sensor period and above the rounding of either (one ulp is 0.24 µs at epoch times).
pub const STAMP_TOL_S: f64 = 1e-6;

#[derive(Debug, Error)]
pub enum PipelineError {
    #[error("pipeline setting `{key}`: {why}")]
    Config { key: String, why: String },
    #[error(transparent)]
    Estimate(#[from] EstimateError),
}

/// Pipeline settings (SI). Every key has a default; see `config/nav_correction_node.yaml`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PipelineConfig {
    /// `kalman` | `adaptive` | `jazwinski` | `bank`; each takes its parameters from its own key
    /// below. Default kalman.
    pub estimator: EstimatorKind,
    pub kalman: KalmanParams,
    pub adaptive: AdaptiveParams,
    pub jazwinski: JazwinskiParams,
    pub bank: BankParams,
    pub discretisation: Discretisation,
    /// Fusion horizon: the estimator runs this far behind the newest INS stamp, and an aid that
    /// arrives up to this late (after its stamp) is fused at its stamp, s. Default 1.0.
    pub max_latency_s: f64,
    /// Longest INS gap bridged by prediction, s; a stamp further ahead is a new time base
    /// (confirmed, then a restart). Default 300.
    pub max_gap_s: f64,
    /// An INS stamp this far behind the newest is off the time base, s (within it: late). Default 10.
    pub time_jump_s: f64,
    /// Consecutive off-base INS samples that confirm a new time base. Default 5.
    pub time_jump_confirm_samples: usize,
    /// An aid not fused for this long (by stamp) no longer sets the mode, s. Default 2.
    pub aid_timeout_s: f64,
    pub gnss_velocity: GnssVelocityConfig,
    pub diss: DissConfig,
    pub gnss_fix: GnssFixConfig,
    /// The autonomous mode: correction from the precession angles when external velocity is gone.
    pub autonomous: AutonomousConfig,
    /// Compensation of the systematic nonlinear gyroscopic drift (§3.2).
    pub compensation: CompensationConfig,
    /// What corrects the output while no external velocity is fused and the autonomous mode is
    /// not running: `gmdh` (the prediction corrected by the GMDH forecast of what the model
    /// misses, [`crate::forecast`]) | `predict` (the prediction alone). Default gmdh.
    pub outage_bridging: Bridging,
    /// The forecaster's settings.
    pub bridging: BridgingConfig,
    /// Fading time constant of the live observability degree published with every estimate, s
    /// (`analysis::live`); 0 = off. Default 10.
    pub observability_window_s: f64,
    /// Freeze (leave out of the update, Schmidt-style) every state whose live observability
    /// degree is below this, 0–1; 0 = off. Default 0 (monograph 4.5; needs the degree on).
    pub freeze_below_degree: f64,
    /// Predict-only period without aids, s. Default 1.
    pub predict_period_s: f64,
    /// Accelerometer noise held over a filter step, m/s². Default 2e-3.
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
            kalman: KalmanParams::default(),
            adaptive: AdaptiveParams::default(),
            jazwinski: JazwinskiParams::default(),
            bank: BankParams::default(),
            discretisation: Discretisation::Taylor4,
            max_latency_s: 1.0,
            max_gap_s: 300.0,
            time_jump_s: 10.0,
            time_jump_confirm_samples: 5,
            aid_timeout_s: 2.0,
            gnss_velocity: GnssVelocityConfig::default(),
            diss: DissConfig::default(),
            gnss_fix: GnssFixConfig::default(),
            autonomous: AutonomousConfig::default(),
            compensation: CompensationConfig::default(),
            outage_bridging: Bridging::Gmdh,
            bridging: BridgingConfig::default(),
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
    /// The estimator `estimator` names, with its parameters.
    pub fn spec(&self) -> EstimatorSpec {
        self.spec_of(self.estimator)
    }

    /// The estimator `kind` with its parameters from this configuration.
    pub fn spec_of(&self, kind: EstimatorKind) -> EstimatorSpec {
        match kind {
            EstimatorKind::Kalman => EstimatorSpec::Kalman(self.kalman),
            EstimatorKind::Adaptive => EstimatorSpec::Adaptive(self.adaptive),
            EstimatorKind::Jazwinski => EstimatorSpec::Jazwinski(self.jazwinski),
            EstimatorKind::Bank => EstimatorSpec::Bank(self.bank),
        }
    }

    pub fn validate(&self) -> Result<(), PipelineError> {
        let bad = |key: &str, why: &str| Err(PipelineError::Config { key: key.into(), why: why.into() });
        for (k, v) in [
            ("max_latency_s", self.max_latency_s),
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
        for (k, v) in [("predict_period_s", self.predict_period_s), ("max_gap_s", self.max_gap_s), ("time_jump_s", self.time_jump_s)] {
            if !(v.is_finite() && v > 0.0) {
                return bad(k, "must be finite and > 0");
            }
        }
        if self.max_gap_s > crate::estimate::DEFAULT_MAX_STEP_S {
            return bad("max_gap_s", "must not exceed the estimator's longest step (3600 s)");
        }
        if self.time_jump_s <= self.max_latency_s {
            return bad("time_jump_s", "must exceed max_latency_s (a late sample is not a time jump)");
        }
        if self.time_jump_confirm_samples == 0 {
            return bad("time_jump_confirm_samples", "must be ≥ 1");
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
        let keyed = |r: Result<(), (String, String)>| r.map_err(|(key, why)| PipelineError::Config { key, why });
        // every estimator's parameters, not only the running one's: a run-time switch must not
        // be the first to find a bad value
        for spec in [
            EstimatorSpec::Kalman(self.kalman),
            EstimatorSpec::Adaptive(self.adaptive),
            EstimatorSpec::Jazwinski(self.jazwinski),
            EstimatorSpec::Bank(self.bank),
        ] {
            keyed(spec.validate(spec.kind().name()))?;
        }
        keyed(self.gnss_velocity.validate("gnss_velocity"))?;
        keyed(self.diss.validate("diss"))?;
        keyed(self.gnss_fix.validate("gnss_fix"))?;
        keyed(self.autonomous.validate("autonomous"))?;
        keyed(self.compensation.validate("compensation"))?;
        self.bridging
            .validate("bridging")
            .map_err(|crate::forecast::BridgingError::Config { key, why }| PipelineError::Config { key, why })?;
        Ok(())
    }

    fn initial_std(&self) -> [f64; N] {
        [
            self.initial_velocity_std_mps,
            self.initial_velocity_std_mps,
            self.initial_tilt_std_rad,
            self.initial_tilt_std_rad,
            self.initial_azimuth_std_rad,
            self.initial_drift_std_rps,
            self.initial_drift_std_rps,
            self.initial_drift_std_rps,
            self.initial_position_std_rad,
            self.initial_position_std_rad,
            self.diss.scale_factor_std,
        ]
    }

    fn q(&self) -> SMatrix<f64, W, W> {
        let a2 = self.accel_noise_std_mps2.powi(2);
        let d2 = self.drift_std_rps.powi(2);
        SMatrix::<f64, W, W>::from_diagonal(&nalgebra::Vector5::new(a2, a2, d2, d2, d2))
    }

    fn model(&self) -> Result<Platform11, PipelineError> {
        let params = PlatformParams { drift_markov_per_s: self.drift_markov_per_s, ..Default::default() };
        Platform11::new(params).map_err(|e| PipelineError::Config { key: "drift_markov_per_s".into(), why: e.to_string() })
    }
}

/// Aiding mode, from which aids were fused recently.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    InsOnly,
    Gnss,
    Diss,
    GnssDiss,
    /// No external velocity: corrected from the precession angles.
    Autonomous,
}

impl Mode {
    pub fn name(self) -> &'static str {
        match self {
            Mode::InsOnly => "ins_only",
            Mode::Gnss => "gnss",
            Mode::Diss => "diss",
            Mode::GnssDiss => "gnss_diss",
            Mode::Autonomous => "autonomous",
        }
    }
}

/// Corrected navigation at an INS sample.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CorrectedNav {
    pub t_s: f64,
    pub mode: Mode,
    pub lat_rad: f64,
    /// [−π, π).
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

/// The error estimate after an update (fused or gated).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ErrorEstimate {
    pub t_s: f64,
    pub estimator: String,
    pub mode: Mode,
    /// Why the pipeline is in this mode.
    pub mode_reason: String,
    /// Time in this mode, s.
    pub mode_time_s: f64,
    /// The aid of this update (`gnss_velocity`, `diss`, `gnss_fix`, `precession`).
    pub source: &'static str,
    /// The outage forecaster's model in force (or why there is none), its age (s, NaN without
    /// one) and held-out regularity Δ²(B) per component (dvx, dvy; NaN where none).
    pub bridging: String,
    /// (Options, not NaN, so that estimates compare equal: replay's golden tests.)
    pub bridging_model_age_s: Option<f64>,
    pub bridging_regularity: [Option<f64>; 2],
    pub state_names: [&'static str; N],
    pub values: [f64; N],
    pub std: [f64; N],
    pub report: UpdateReport,
}

/// Counters for diagnostics (per-source counts are in each [`AidStatus`]).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct Counters {
    /// Inputs taken into the buffer.
    pub accepted: u64,
    /// Inputs older than the fusion horizon (INS: still corrected, not used).
    pub late: u64,
    /// Inputs refused as invalid (INS outside its bounds, aids that do not validate).
    pub rejected_input: u64,
    /// Steps the estimator refused (its state kept).
    pub refused_steps: u64,
    pub gated: u64,
    /// Exact duplicates (same source and stamp) dropped.
    pub duplicates: u64,
    /// Off-base INS samples that turned out to be outliers, and aids stamped far off the base.
    pub time_outliers: u64,
    /// Estimator restarts on a new time base.
    pub resets: u64,
    /// Fused updates.
    pub fused: u64,
}

/// Severity of a notice.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Level {
    Info,
    Warn,
}

/// What one input produced.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Output {
    Corrected(CorrectedNav),
    Estimate(ErrorEstimate),
    Mode {
        t_s: f64,
        mode: Mode,
        reason: String,
    },
    /// The estimator restarted (a new time base).
    Reset {
        t_s: f64,
        reason: String,
    },
    /// Something worth a log line.
    Notice {
        t_s: f64,
        level: Level,
        text: String,
    },
}

struct Queued {
    stamp: f64,
    /// The stamp in whole [`STAMP_TOL_S`]: the order key, so that one instant written two ways
    /// (0.8 and 0.7999999999999999) is one instant here too and `rank` decides.
    tick: i64,
    /// Tie-break at equal stamps, independent of arrival: INS first, then the aids in order.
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
    // min-heap by (stamp to the µs, rank, arrival order)
    fn cmp(&self, o: &Self) -> Ordering {
        o.tick.cmp(&self.tick).then(o.rank.cmp(&self.rank)).then(o.seq.cmp(&self.seq))
    }
}

fn remember(recent: &mut VecDeque<f64>, stamp: f64) -> bool {
    if recent.contains(&stamp) {
        return false;
    }
    if recent.len() == RECENT {
        recent.pop_front();
    }
    recent.push_back(stamp);
    true
}

/// The pipeline.
pub struct Pipeline {
    cfg: PipelineConfig,
    build: Build,
    shared: SharedEstimate,
    aids: Vec<Box<dyn Aid>>,
    /// The slot whose noise model predicts between updates (the last one that fused).
    predictor: usize,
    heap: BinaryHeap<Queued>,
    seq: u64,
    newest_ins: f64,
    released: f64,
    prev_ins: Option<InsSample>,
    pending_aids: VecDeque<(usize, Input)>,
    anchored: bool,
    mode: Mode,
    counters: Counters,
    recent_ins: VecDeque<f64>,
    recent_aid: Vec<VecDeque<f64>>,
    /// Off-base INS samples waiting for confirmation.
    candidates: Vec<InsSample>,
    /// Accepted INS samples not yet released, in arrival order (≈ stamp order): the output
    /// predictor's view of the flight between the horizon and now.
    ins_window: VecDeque<InsSample>,
    warned_late: Vec<bool>,
    state_names: [&'static str; N],
    q: SMatrix<f64, W, W>,
    /// Online formation of the platform angles from the precession angles (arrival order).
    recon: Reconstructor,
    compensator: Compensator,
    /// Index of the autonomous source in `aids`.
    auto_idx: usize,
    /// Precession: stamp of the last formed sample, the last refusal (stamp, why), the next
    /// stamp a formed sample is queued for fusion.
    precession_error: Option<(f64, String)>,
    precession_notice_s: f64,
    /// Stamps of settled formed samples and of refusals (arrival ≈ stamp order), so the mode
    /// machine judges the precession angles as of the horizon's stamp.
    precession_good: VecDeque<f64>,
    precession_good_before: f64,
    precession_bad: VecDeque<(f64, String)>,
    /// Precession angles stamped ahead of the newest INS, in arrival order, until the INS reaches
    /// them: the formation and the compensation then take each with the INS conditions of its
    /// own time, exactly as in stamp (log) order, so pick-offs that arrive before the INS of the
    /// same time (another topic, another device) do not change the output.
    precession_held: VecDeque<PrecessionSample>,
    /// Of `counters.rejected_input + counters.time_outliers`, those that were precession angles
    /// (a held one is judged when an INS releases it: the node must not count it on the INS).
    precession_rejected: u64,
    /// The autonomous source found its estimate implausible: no autonomous mode until external
    /// velocity is fused again.
    autonomous_abandoned: Option<String>,
    next_angles_s: f64,
    mode_since_s: f64,
    mode_reason: String,
    first_ins_s: f64,
    /// The outage forecaster, and the mode it last saw (to catch the start of an outage).
    forecaster: Forecaster,
    bridge_mode: Mode,
}

fn live_of(cfg: &PipelineConfig, sd: &[f64; N]) -> Option<LiveObservability<N>> {
    (cfg.observability_window_s > 0.0)
        .then(|| LiveObservability::new(&SVector::<f64, N>::from_fn(|i, _| sd[i] * sd[i]), cfg.observability_window_s))
}

impl Pipeline {
    pub fn new(cfg: PipelineConfig) -> Result<Self, PipelineError> {
        cfg.validate()?;
        let model = cfg.model()?;
        let sd = cfg.initial_std();
        let prior = Prior { t_s: 0.0, x: SVector::zeros(), p: SMatrix::from_diagonal(&SVector::<f64, N>::from_fn(|i, _| sd[i] * sd[i])) };
        let build = Build { model, disc: cfg.discretisation, prior: prior.clone(), q: cfg.q() };
        let aids = aid::build_aids(&cfg, &cfg.spec(), &build)?;
        let shared = SharedEstimate {
            estimate: prior,
            live: live_of(&cfg, &sd),
            live_t_s: f64::NAN,
            freeze_below_degree: cfg.freeze_below_degree,
            disc: cfg.discretisation,
            model,
            initial_var: sd.map(|s| s * s),
            accel_std_mps2: cfg.accel_noise_std_mps2,
        };
        let n = aids.len();
        let auto_idx = aids.iter().position(|a| a.name() == "precession").expect("the autonomous source is built");
        Ok(Pipeline {
            recon: Reconstructor::new(cfg.autonomous.formation),
            compensator: Compensator::new(cfg.compensation, cfg.autonomous.formation.axes),
            auto_idx,
            precession_error: None,
            precession_notice_s: f64::NEG_INFINITY,
            precession_good: VecDeque::new(),
            precession_good_before: f64::NEG_INFINITY,
            precession_bad: VecDeque::new(),
            precession_held: VecDeque::new(),
            precession_rejected: 0,
            autonomous_abandoned: None,
            next_angles_s: f64::NEG_INFINITY,
            mode_since_s: f64::NAN,
            mode_reason: "no aid fused yet".into(),
            first_ins_s: f64::NAN,
            forecaster: Forecaster::new(cfg.bridging.clone(), cfg.outage_bridging),
            bridge_mode: Mode::InsOnly,
            q: cfg.q(),
            state_names: model.state_names(),
            cfg,
            build,
            shared,
            aids,
            predictor: 0,
            heap: BinaryHeap::new(),
            seq: 0,
            newest_ins: f64::NEG_INFINITY,
            released: f64::NEG_INFINITY,
            prev_ins: None,
            pending_aids: VecDeque::new(),
            anchored: false,
            mode: Mode::InsOnly,
            counters: Counters::default(),
            recent_ins: VecDeque::new(),
            recent_aid: vec![VecDeque::new(); n],
            candidates: Vec::new(),
            ins_window: VecDeque::new(),
            warned_late: vec![false; n],
        })
    }

    /// Switch estimator or settings while running: the new estimators start from the running
    /// estimate (state, covariance, time), so a switch costs no re-convergence. On any error the
    /// pipeline is left exactly as it was.
    pub fn reconfigure(&mut self, cfg: PipelineConfig) -> Result<(), PipelineError> {
        cfg.validate()?;
        let model = cfg.model()?;
        let build = Build { model, disc: cfg.discretisation, prior: self.shared.estimate.clone(), q: cfg.q() };
        let mut aids = aid::build_aids(&cfg, &cfg.spec(), &build)?;
        for (new, old) in aids.iter_mut().zip(&self.aids) {
            let enabled = new.status().enabled;
            *new.status_mut() = old.status().clone();
            new.status_mut().enabled = enabled;
        }
        if cfg.observability_window_s != self.cfg.observability_window_s {
            self.shared.live = live_of(&cfg, &cfg.initial_std());
            self.shared.live_t_s = f64::NAN;
        }
        if cfg.autonomous.formation != self.cfg.autonomous.formation {
            self.recon = Reconstructor::new(cfg.autonomous.formation);
        }
        // the compensation keeps what it has accumulated (a new setting must not make the output
        // jump); where its response stops being taken out of the INS, or starts to be, the
        // estimate takes it over or gives it back, so the corrected output stays where it was
        let out_old = self.cfg.compensation.enabled && self.cfg.compensation.apply == Apply::Output;
        let out_new = cfg.compensation.enabled && cfg.compensation.apply == Apply::Output;
        let axes_changed = cfg.autonomous.formation.axes != self.cfg.autonomous.formation.axes;
        if self.compensator.time_s().is_finite() {
            // the response at the estimate's time (the horizon), not at the newest pick-off
            let cond = self.prev_ins.as_ref().map(|s| self.conditions(s)).unwrap_or_default();
            let r = self.compensation_response_at(self.shared.estimate.t_s, &cond);
            if out_old && (!out_new || axes_changed) {
                self.shared.estimate.x += r;
            } else if out_new && !out_old && !axes_changed {
                self.shared.estimate.x -= r;
            }
        }
        if axes_changed {
            self.compensator = Compensator::new(cfg.compensation, cfg.autonomous.formation.axes);
        } else {
            self.compensator.set_config(cfg.compensation);
        }
        self.forecaster.set_config(cfg.bridging.clone(), cfg.outage_bridging);
        // new settings: the autonomous mode may be tried again
        self.autonomous_abandoned = None;
        let auto = self.mode == Mode::Autonomous;
        if let Some(a) = aids[self.auto_idx].as_autonomous() {
            a.set_active(auto);
        }
        self.shared.freeze_below_degree = cfg.freeze_below_degree;
        self.shared.accel_std_mps2 = cfg.accel_noise_std_mps2;
        self.shared.disc = cfg.discretisation;
        self.shared.model = model;
        self.q = cfg.q();
        self.aids = aids;
        self.build = build;
        self.cfg = cfg;
        Ok(())
    }

    /// Start over on a new time base: buffer, estimate and modes from scratch; the counters and
    /// the sources' cumulative counts are kept.
    pub fn reset(&mut self) -> Result<(), PipelineError> {
        let held = self.precession_held.len() as u64;
        let mut statuses: Vec<AidStatus> = self.aids.iter().map(|a| a.status().clone()).collect();
        if held > 0 {
            // stamped on the old time base: never fused, so counted, not silently dropped
            let st = &mut statuses[self.auto_idx];
            st.received += held;
            for _ in 0..held {
                st.reject(Rejection::Invalid("held ahead of the INS when its time base changed".into()), self.newest_ins);
            }
            self.counters.rejected_input += held;
        }
        let counters = self.counters;
        let precession_rejected = self.precession_rejected + held;
        let fresh = Pipeline::new(self.cfg.clone())?;
        // the forecaster keeps its executor (the node's worker thread), not its history
        let mut forecaster = std::mem::replace(&mut self.forecaster, Forecaster::new(BridgingConfig::default(), Bridging::Predict));
        forecaster.reset();
        *self = fresh;
        self.forecaster = forecaster;
        self.counters = counters;
        self.precession_rejected = precession_rejected;
        for (a, mut s) in self.aids.iter_mut().zip(statuses) {
            s.last_fused_s = f64::NEG_INFINITY;
            s.consecutive_rejections = 0;
            s.rejecting_since_s = f64::NAN;
            *a.status_mut() = s;
        }
        Ok(())
    }

    /// Build the outage forecaster's models with `e` (the node: a worker thread; default inline).
    pub fn set_bridging_executor(&mut self, e: Box<dyn Executor>) {
        self.forecaster.set_executor(e);
    }

    /// The outage forecaster's status.
    pub fn bridging(&self) -> BridgingStatus {
        self.forecaster.status()
    }

    /// The outage forecaster (its models, for analysis).
    pub fn forecaster(&self) -> &Forecaster {
        &self.forecaster
    }

    /// The build job the forecaster would submit now (benchmarks, analysis).
    pub fn bridging_job(&self) -> crate::forecast::Job {
        self.forecaster.job_now(&self.shared.model, self.cfg.discretisation)
    }

    /// The newest stamp released to the estimator (−∞ before the first).
    pub fn released_s(&self) -> f64 {
        self.released
    }

    /// The estimator's time (the fusion horizon), s.
    pub fn estimate_time_s(&self) -> f64 {
        self.shared.estimate.t_s
    }

    pub fn config(&self) -> &PipelineConfig {
        &self.cfg
    }

    pub fn mode(&self) -> Mode {
        self.mode
    }

    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// Of the counters' `rejected_input + time_outliers`, how many were precession angles (those
    /// held ahead of the INS are judged when an INS sample releases them).
    pub fn precession_rejected(&self) -> u64 {
        self.precession_rejected
    }

    /// Precession samples waiting for the INS to reach their stamps.
    pub fn precession_held(&self) -> usize {
        self.precession_held.len()
    }

    /// Every aid source's status, in a fixed order.
    pub fn aid_statuses(&self) -> impl Iterator<Item = &AidStatus> {
        self.aids.iter().map(|a| a.status())
    }

    pub fn estimator_name(&self) -> String {
        self.aids[self.predictor].estimator_name()
    }

    /// The current estimate at the fusion horizon.
    pub fn estimate(&self) -> &Prior<N> {
        &self.shared.estimate
    }

    pub fn state_names(&self) -> [&'static str; N] {
        self.state_names
    }

    /// Offer one input; returns what became ready.
    pub fn push(&mut self, input: Input) -> Vec<Output> {
        let mut out = Vec::new();
        match input {
            Input::Ins(ins) => {
                self.push_ins(ins, &mut out);
                self.release_precession(&mut out, false);
            }
            Input::Precession(p) => {
                // arrival order is kept among the held ones: a sample never overtakes another
                self.precession_held.push_back(p);
                self.release_precession(&mut out, false);
            }
            Input::PlatformAngles(a) => {
                // formed here, never taken from outside
                self.counters.rejected_input += 1;
                let st = self.aids[self.auto_idx].status_mut();
                st.received += 1;
                st.reject(Rejection::Invalid("platform angles are formed by the pipeline, not an input".into()), a.t_s);
            }
            aid => self.push_aid(aid, &mut out),
        }
        out
    }

    fn on_base(&self, stamp: f64) -> bool {
        !self.newest_ins.is_finite() || (stamp <= self.newest_ins + self.cfg.max_gap_s && stamp >= self.newest_ins - self.cfg.time_jump_s)
    }

    fn push_ins(&mut self, ins: InsSample, out: &mut Vec<Output>) {
        if let Err(e) = ins.check() {
            self.counters.rejected_input += 1;
            if self.counters.rejected_input.is_power_of_two() {
                out.push(Output::Notice {
                    t_s: ins.t_s,
                    level: Level::Warn,
                    text: format!("INS sample refused: {} {} ({} so far)", e.field, e.why, self.counters.rejected_input),
                });
            }
            return;
        }
        // the compact compensation corrects the INS before anything else sees it
        let ins = if self.cfg.compensation.enabled && self.cfg.compensation.apply == Apply::Output && self.compensator.time_s().is_finite()
        {
            remove_errors(&ins, &self.compensation_at(&ins))
        } else {
            ins
        };
        let stamp = ins.t_s;
        if !self.on_base(stamp) {
            self.candidates.push(ins);
            let n = self.candidates.len();
            // a new base: consecutive samples, increasing, within the gap of each other
            let consistent = self.candidates.windows(2).all(|w| w[1].t_s > w[0].t_s && w[1].t_s - w[0].t_s <= self.cfg.max_gap_s);
            if !consistent {
                // the held ones disagree among themselves: keep only the newest as a start
                self.counters.time_outliers += (n - 1) as u64;
                self.candidates.drain(..n - 1);
            } else if n >= self.cfg.time_jump_confirm_samples {
                let held = std::mem::take(&mut self.candidates);
                let reason = format!(
                    "INS time base changed: {} samples from {:.3} s after {:.3} s (jump {:+.3} s): estimator restarted",
                    held.len(),
                    held[0].t_s,
                    self.newest_ins,
                    held[0].t_s - self.newest_ins
                );
                if self.reset().is_ok() {
                    self.counters.resets += 1;
                    out.push(Output::Reset { t_s: held[0].t_s, reason });
                }
                for h in held {
                    self.push_ins(h, out);
                }
            }
            return;
        }
        if !self.candidates.is_empty() {
            let n = self.candidates.len() as u64;
            self.counters.time_outliers += n;
            out.push(Output::Notice {
                t_s: stamp,
                level: Level::Warn,
                text: format!(
                    "dropped {n} INS sample(s) stamped off the time base (first {:.3} s, base {:.3} s): outliers",
                    self.candidates[0].t_s, self.newest_ins
                ),
            });
            self.candidates.clear();
        }
        if !remember(&mut self.recent_ins, stamp) {
            self.counters.duplicates += 1;
            return;
        }
        if stamp <= self.released {
            self.counters.late += 1;
            // too late for the estimator, not for the user: corrected with the estimate as it stands
            out.push(Output::Corrected(self.correct(&ins)));
            return;
        }
        self.counters.accepted += 1;
        self.enqueue(stamp, 0, Input::Ins(ins));
        self.ins_window.push_back(ins);
        self.newest_ins = self.newest_ins.max(stamp);
        self.release(out);
        while self.ins_window.front().is_some_and(|s| s.t_s <= self.released) {
            self.ins_window.pop_front();
        }
        out.push(Output::Corrected(self.correct(&ins)));
    }

    fn push_aid(&mut self, input: Input, out: &mut Vec<Output>) {
        let Some(i) = self.aids.iter().position(|a| a.accepts(&input)) else { return };
        let stamp = input.stamp_s();
        let reject = |me: &mut Self, why: Rejection| {
            me.aids[i].status_mut().received += 1;
            me.aids[i].status_mut().reject(why, stamp);
        };
        if !stamp.is_finite() {
            self.counters.rejected_input += 1;
            return reject(self, Rejection::Invalid("stamp is not finite".into()));
        }
        if !self.aids[i].status().enabled {
            return reject(self, Rejection::Disabled);
        }
        if let Err(why) = self.aids[i].check(&input) {
            self.counters.rejected_input += 1;
            return reject(self, Rejection::Invalid(why));
        }
        if self.newest_ins.is_finite() && stamp > self.newest_ins + self.cfg.max_gap_s {
            self.counters.time_outliers += 1;
            return reject(self, Rejection::Invalid(format!("stamp {stamp:.3} s is far ahead of the INS ({:.3} s)", self.newest_ins)));
        }
        if stamp <= self.released {
            self.counters.late += 1;
            reject(self, Rejection::Late);
            if !self.warned_late[i] && stamp >= self.released - self.cfg.time_jump_s {
                self.warned_late[i] = true;
                out.push(Output::Notice {
                    t_s: stamp,
                    level: Level::Warn,
                    text: format!(
                        "{}: a sample arrived {:.3} s after the fusion horizon (max_latency_s = {} s) and was dropped; raise filter.max_latency_s if the receiver is this slow",
                        self.aids[i].name(),
                        self.released - stamp,
                        self.cfg.max_latency_s
                    ),
                });
            }
            return;
        }
        if !remember(&mut self.recent_aid[i], stamp) {
            self.counters.duplicates += 1;
            return reject(self, Rejection::Duplicate);
        }
        self.counters.accepted += 1;
        self.enqueue(stamp, 1 + i as u8, input);
        if self.heap.len() > MAX_QUEUED {
            // no INS for a long while: shed the oldest queued input rather than grow without bound
            if let Some(q) = self.heap.pop() {
                self.released = q.stamp;
                self.counters.late += 1;
            }
        }
    }

    fn enqueue(&mut self, stamp: f64, rank: u8, input: Input) {
        self.seq += 1;
        // finite (checked on entry); `as` saturates beyond ±9.2e12 s
        let tick = (stamp / STAMP_TOL_S).round() as i64;
        self.heap.push(Queued { stamp, tick, rank, seq: self.seq, input });
    }

    /// Process what fell behind the horizon. The INS stream drives it: aids wait for the INS
    /// sample after them anyway, and a stalled INS stream must delay the aids, not make the INS
    /// samples late when they arrive.
    fn release(&mut self, out: &mut Vec<Output>) {
        while let Some(top) = self.heap.peek() {
            if top.stamp > self.newest_ins - self.cfg.max_latency_s + STAMP_TOL_S {
                break;
            }
            let q = self.heap.pop().expect("peeked");
            self.released = q.stamp;
            self.process(q.rank, q.input, out);
        }
    }

    /// Process everything still buffered (end of a replay).
    pub fn flush(&mut self) -> Vec<Output> {
        let mut out = Vec::new();
        // the end of the stream: no INS will reach the held precession angles, take them as they are
        self.release_precession(&mut out, true);
        while let Some(q) = self.heap.pop() {
            self.released = q.stamp;
            self.process(q.rank, q.input, &mut out);
        }
        out
    }

    fn process(&mut self, rank: u8, input: Input, out: &mut Vec<Output>) {
        match input {
            Input::Ins(ins) => {
                if !self.anchored {
                    // the estimator's clock starts at the first INS stamp, whatever the time base
                    self.shared.estimate.t_s = ins.t_s;
                    self.anchored = true;
                    self.first_ins_s = ins.t_s;
                    self.mode_since_s = ins.t_s;
                }
                self.on_ins(ins, out);
            }
            aid => {
                let i = (rank - 1) as usize;
                if !self.anchored {
                    // before the first INS: nothing to measure against
                    self.counters.late += 1;
                    self.aids[i].status_mut().received += 1;
                    self.aids[i].status_mut().reject(Rejection::Late, aid.stamp_s());
                } else {
                    self.pending_aids.push_back((i, aid));
                }
            }
        }
    }

    fn conditions(&self, ins: &InsSample) -> FlightConditions {
        let mut c = FlightConditions::level(ins.lat_rad, ins.vel_enu_mps[0], ins.vel_enu_mps[1], self.shared.model.earth_radius_m());
        c.accel_east_mps2 = ins.specific_force_enu_mps2[0];
        c.accel_north_mps2 = ins.specific_force_enu_mps2[1];
        c
    }

    fn on_ins(&mut self, ins: InsSample, out: &mut Vec<Output>) {
        // aids stamped up to this INS sample: interpolate the INS between the previous and this one
        while let Some((_, aid)) = self.pending_aids.front() {
            if aid.stamp_s() > ins.t_s + STAMP_TOL_S {
                break;
            }
            let (i, aid) = self.pending_aids.pop_front().expect("front");
            let t = aid.stamp_s();
            let at = match &self.prev_ins {
                // (an aid on the previous INS's instant, written a few ulps before it, is at it)
                Some(p) if p.t_s < ins.t_s && t >= p.t_s - STAMP_TOL_S => p.interpolate(&ins, t),
                _ => InsSample { t_s: t, ..ins },
            };
            self.fuse(i, aid, &at, out);
        }
        self.set_mode(ins.t_s, out);
        self.bridge(&ins);
        if matches!(self.mode, Mode::InsOnly | Mode::Autonomous)
            && ins.t_s - self.shared.estimate.t_s >= self.cfg.predict_period_s - STAMP_TOL_S
        {
            let cond = self.conditions(&ins);
            self.apply_known_input(ins.t_s, &cond);
            if self.aids[self.predictor].predict(&mut self.shared, ins.t_s, &cond).is_err() {
                self.counters.refused_steps += 1;
            }
        }
        self.prev_ins = Some(ins);
    }

    /// The outage forecaster's turn at each released INS sample: history from the aided
    /// estimate; an outage starts when the mode leaves the aided ones for INS only (at the last
    /// aided estimate's stamp: no prediction has run since); the autonomous mode supersedes it.
    fn bridge(&mut self, ins: &InsSample) {
        let aided = |m: Mode| matches!(m, Mode::Gnss | Mode::Diss | Mode::GnssDiss);
        match self.mode {
            m if aided(m) => {
                let e = &self.shared.estimate;
                let x: [f64; N] = std::array::from_fn(|k| e.x[k]);
                // the conditions at the estimate's stamp (the last fusion), not at this INS
                let at = match &self.prev_ins {
                    Some(p) if p.t_s < ins.t_s && e.t_s >= p.t_s - STAMP_TOL_S && e.t_s < ins.t_s => p.interpolate(ins, e.t_s),
                    _ => *ins,
                };
                let cond = self.conditions(&at);
                self.forecaster.observe(e.t_s, &x, cond, &self.shared.model, self.cfg.discretisation);
            }
            Mode::InsOnly if aided(self.bridge_mode) => self.forecaster.start_outage(self.shared.estimate.t_s),
            Mode::Autonomous => self.forecaster.cancel_outage(),
            _ => {}
        }
        self.bridge_mode = self.mode;
        self.forecaster.poll(ins.t_s);
    }

    fn fuse(&mut self, i: usize, input: Input, at: &InsSample, out: &mut Vec<Output>) {
        if let Some((t, v)) = self.aids[i].overload_velocity(&input) {
            for a in self.aids.iter_mut() {
                a.observe_velocity(t, v);
            }
        }
        // two aids with one stamp: the second is applied 1 µs later (the model barely moves)
        let now = self.shared.estimate.t_s;
        let t = if at.t_s <= now { now + 1e-6 } else { at.t_s };
        let cond = self.conditions(at);
        self.apply_known_input(t, &cond);
        match self.aids[i].fuse(&mut self.shared, &input, at, t, &cond) {
            Ok(report) => {
                if report.fused {
                    self.counters.fused += 1;
                    self.predictor = i;
                } else if report.gated {
                    self.counters.gated += 1;
                }
                self.set_mode(at.t_s, out);
                let e = &self.shared.estimate;
                let b = self.forecaster.status();
                out.push(Output::Estimate(ErrorEstimate {
                    t_s: t,
                    estimator: self.aids[i].estimator_name(),
                    mode: self.mode,
                    mode_reason: self.mode_reason.clone(),
                    mode_time_s: t - self.mode_since_s,
                    source: report.source,
                    bridging: format!("{}: {}", b.method, b.summary),
                    bridging_model_age_s: Some(b.model_age_s).filter(|v| v.is_finite()),
                    bridging_regularity: b.regularity.map(|v| Some(v).filter(|v| v.is_finite())),
                    state_names: self.state_names,
                    values: std::array::from_fn(|k| e.x[k]),
                    std: std::array::from_fn(|k| e.p[(k, k)].max(0.0).sqrt()),
                    report,
                }));
            }
            Err(Rejection::Refused(why)) => {
                self.counters.refused_steps += 1;
                if i == self.auto_idx && why.starts_with("implausible") && self.autonomous_abandoned.is_none() {
                    out.push(Output::Notice {
                        t_s: t,
                        level: Level::Warn,
                        text: format!("autonomous mode abandoned (back to the hand-over estimate, propagated): {why}"),
                    });
                    self.autonomous_abandoned = Some(why);
                    self.set_mode(at.t_s, out);
                }
            }
            Err(Rejection::Invalid(_)) => self.counters.rejected_input += 1,
            Err(_) => {}
        }
    }

    /// The mode machine: aided (GNSS and/or DISS fused within `aid_timeout_s`) → autonomous (no
    /// external velocity fused for `autonomous.after_s`, precession angles fresh) → aided again;
    /// INS only when neither (with the reason). By stamp, so node and replay agree.
    fn set_mode(&mut self, t: f64, out: &mut Vec<Output>) {
        let last = |name: &str| {
            self.aids.iter().find(|a| a.name() == name && a.status().enabled).map_or(f64::NEG_INFINITY, |a| a.status().last_fused_s)
        };
        let (g, d) = (last("gnss_velocity"), last("diss"));
        let fresh = |l: f64| t - l <= self.cfg.aid_timeout_s + STAMP_TOL_S;
        let ac = &self.cfg.autonomous;
        let aided = fresh(g) || fresh(d);
        if aided {
            // external velocity is back: a later outage may try the autonomous mode again
            self.autonomous_abandoned = None;
        }
        let (mode, reason) = match (fresh(g), fresh(d)) {
            (true, true) => (Mode::GnssDiss, "GNSS velocity and DISS fused".to_string()),
            (true, false) => (Mode::Gnss, "GNSS velocity fused".to_string()),
            (false, true) => (Mode::Diss, "DISS fused".to_string()),
            (false, false) => {
                let last_ext = g.max(d);
                let lost = if last_ext.is_finite() {
                    format!("external velocity last fused at {last_ext:.3} s")
                } else {
                    "no external velocity fused yet".to_string()
                };
                let since = t - last_ext.max(self.first_ins_s);
                let (good, bad) = self.precession_health_at(t);
                if !ac.enabled || !self.aids[self.auto_idx].status().enabled {
                    (Mode::InsOnly, format!("{lost}; autonomous mode disabled"))
                } else if let Some(why) = &self.autonomous_abandoned {
                    (Mode::InsOnly, format!("{lost}; autonomous mode abandoned until external velocity returns: {why}"))
                } else if good < t - ac.stale_s - STAMP_TOL_S {
                    let why = match bad {
                        Some((_, why)) => format!("refused: {why}"),
                        None if good == f64::NEG_INFINITY => "never received (or not settled)".to_string(),
                        None => format!("stale (last usable sample stamped {good:.3} s, stale_s = {} s)", ac.stale_s),
                    };
                    (Mode::InsOnly, format!("{lost}; precession angles {why}"))
                } else if since < ac.after_s - STAMP_TOL_S {
                    (Mode::InsOnly, format!("{lost}; autonomous after {} s", ac.after_s))
                } else {
                    (Mode::Autonomous, format!("{lost}; precession angles fresh"))
                }
            }
        };
        if mode != self.mode {
            let auto = mode == Mode::Autonomous;
            if let Some(a) = self.aids[self.auto_idx].as_autonomous() {
                a.set_active(auto);
            }
            if auto {
                self.predictor = self.auto_idx;
            } else if self.predictor == self.auto_idx {
                self.predictor = 0;
            }
            self.mode = mode;
            self.mode_since_s = t;
            self.mode_reason = reason.clone();
            out.push(Output::Mode { t_s: t, mode, reason });
        } else if reason != self.mode_reason {
            // the cause can change within a mode (stale, then stuck): the published reason follows
            self.mode_reason = reason;
        }
    }

    /// The precession angles as of stamp `t` (the fusion horizon), not as of their arrival: the
    /// newest settled sample stamped ≤ t, and the newest refusal after it (stamp, why).
    fn precession_health_at(&self, t: f64) -> (f64, Option<&(f64, String)>) {
        let k = self.precession_good.partition_point(|s| *s <= t + STAMP_TOL_S);
        // (a pruned stamp newer than t — pruned by the cap while no INS moved the horizon — says
        // nothing about t)
        let good = if k > 0 {
            self.precession_good[k - 1]
        } else if self.precession_good_before <= t + STAMP_TOL_S {
            self.precession_good_before
        } else {
            f64::NEG_INFINITY
        };
        let j = self.precession_bad.partition_point(|b| b.0 <= t + STAMP_TOL_S);
        let bad = if j > 0 { Some(&self.precession_bad[j - 1]).filter(|b| b.0 > good) } else { None };
        (good, bad)
    }

    /// Forget precession health older than the horizon needs (keeping the newest of each).
    fn prune_precession_health(&mut self) {
        let keep_from = self.released - self.cfg.autonomous.stale_s - 1.0;
        // bounded too, for a precession stream with no INS to move the horizon
        while self.precession_good.len() > 1 && (self.precession_good[1] < keep_from || self.precession_good.len() > MAX_HEALTH) {
            self.precession_good_before = self.precession_good.pop_front().unwrap_or(self.precession_good_before);
        }
        while self.precession_bad.len() > 1 && (self.precession_bad[1].0 < keep_from || self.precession_bad.len() > MAX_HEALTH) {
            self.precession_bad.pop_front();
        }
    }

    /// Why the pipeline is in its mode, and since when (stamp, s).
    pub fn mode_reason(&self) -> (&str, f64) {
        (&self.mode_reason, self.mode_since_s)
    }

    /// The compensation's systematic drift estimate on (α, β, ψ), rad/s, and its forced response.
    pub fn compensation(&self) -> &Compensator {
        &self.compensator
    }

    /// What the pipeline holds: queued inputs, and precession health stamps (good, refused) —
    /// for diagnostics and the tests that memory stays bounded.
    pub fn buffered(&self) -> (usize, usize, usize) {
        (self.heap.len(), self.precession_good.len(), self.precession_bad.len())
    }

    /// The online formation of the platform angles.
    pub fn formation(&self) -> &Reconstructor {
        &self.recon
    }

    /// The compensation's response at this INS sample's stamp: carried from the last precession
    /// sample to the stamp by the model (either way, up to `max_interval`), so the correction does
    /// not depend on whether the INS or the precession sample of a stamp arrived first (node and
    /// replay agree to rounding).
    fn compensation_at(&self, ins: &InsSample) -> SVector<f64, N> {
        self.compensation_response_at(ins.t_s, &self.conditions(ins))
    }

    /// The compensation's response carried to `t` (within 1 s of its last update) under `cond`.
    fn compensation_response_at(&self, t: f64, cond: &FlightConditions) -> SVector<f64, N> {
        let c = &self.compensator;
        let dt = t - c.time_s();
        let cond = *cond;
        if dt == 0.0 || dt.abs() > self.cfg.max_latency_s + 1.0 || self.shared.model.check_conditions(&cond).is_err() {
            return *c.response();
        }
        let a = self.shared.model.system_matrix(&cond);
        let r = crate::compensation::forced_step(&a, c.response(), c.drift_rps(), dt);
        if r.iter().all(|v| v.is_finite()) {
            r
        } else {
            *c.response()
        }
    }

    /// `filter_input` compensation: the known drift's effect over the estimator step to `t`.
    fn apply_known_input(&mut self, t: f64, cond: &FlightConditions) {
        let c = &self.cfg.compensation;
        if !(c.enabled && c.apply == Apply::FilterInput && self.compensator.time_s().is_finite()) {
            return;
        }
        let dt = t - self.shared.estimate.t_s;
        if dt > 0.0 && self.shared.model.check_conditions(cond).is_ok() {
            let a = self.shared.model.system_matrix(cond);
            // added before the estimator's step, which then carries it by Φ: Φ⁻¹ of the step's
            // input, B·u·dt − ½·A·B·u·dt², so that after the step it is B·u·dt + ½·A·B·u·dt²
            self.shared.estimate.x -= crate::compensation::known_input(&a, self.compensator.drift_rps(), -dt);
        }
    }

    /// Precession angles may wait for the INS of their time if a source uses them and they are
    /// ahead of the newest INS by at most `max_gap_s` (further ahead they are refused as
    /// outliers), or no INS has come yet.
    fn precession_waits(&self, p: &PrecessionSample) -> bool {
        let used = self.aids[self.auto_idx].status().enabled || self.cfg.compensation.enabled;
        // before the first INS there are no flight conditions to take them with: they wait too
        used && p.t_s.is_finite()
            && (!self.newest_ins.is_finite() || (p.t_s > self.newest_ins + STAMP_TOL_S && p.t_s <= self.newest_ins + self.cfg.max_gap_s))
    }

    /// Take the held precession angles the INS has reached, in arrival order; beyond
    /// [`MAX_PRECESSION_HELD`] the oldest is taken as it stands (bounded memory when the INS
    /// stops), and at the end of the stream (`all`) every one.
    fn release_precession(&mut self, out: &mut Vec<Output>, all: bool) {
        while let Some(p) = self.precession_held.front().copied() {
            if !all && self.precession_waits(&p) && self.precession_held.len() <= MAX_PRECESSION_HELD {
                break;
            }
            self.precession_held.pop_front();
            let before = self.counters.rejected_input + self.counters.time_outliers;
            self.push_precession(p, out);
            self.precession_rejected += self.counters.rejected_input + self.counters.time_outliers - before;
        }
    }

    /// A precession sample, once the INS has reached it (or as it stands, see
    /// [`Self::release_precession`]): the formation (and the compensation) take it now; one
    /// formed sample per `fuse_period_s` goes to the autonomous source at its stamp.
    fn push_precession(&mut self, p: PrecessionSample, out: &mut Vec<Output>) {
        let i = self.auto_idx;
        let reject = |me: &mut Self, why: Rejection| {
            let st = me.aids[i].status_mut();
            st.received += 1;
            st.reject(why, p.t_s);
        };
        let used = self.aids[i].status().enabled || self.cfg.compensation.enabled;
        if !used {
            return reject(self, Rejection::Disabled);
        }
        if p.t_s.is_finite() && self.newest_ins.is_finite() && p.t_s > self.newest_ins + self.cfg.max_gap_s {
            self.counters.time_outliers += 1;
            return reject(self, Rejection::Invalid(format!("stamp {:.3} s is far ahead of the INS ({:.3} s)", p.t_s, self.newest_ins)));
        }
        match self.recon.push(p.t_s, p.angles_rad) {
            Err(FormationError::NotIncreasing { t_s, previous_s }) if t_s == previous_s => {
                self.counters.duplicates += 1;
                reject(self, Rejection::Duplicate);
            }
            Err(e) => {
                self.counters.rejected_input += 1;
                let why = e.to_string();
                // one notice per run of refusals, at most one per 10 s
                if self.precession_error.is_none() && !(p.t_s - self.precession_notice_s < 10.0) {
                    self.precession_notice_s = p.t_s;
                    out.push(Output::Notice { t_s: p.t_s, level: Level::Warn, text: format!("precession angles refused: {why}") });
                }
                let since = self.precession_error.as_ref().map_or(p.t_s, |e| e.0);
                self.precession_error = Some((since, why.clone()));
                if p.t_s.is_finite() {
                    self.precession_bad.push_back((p.t_s, why.clone()));
                }
                self.prune_precession_health();
                reject(self, Rejection::Invalid(why));
            }
            Ok(f) => {
                if let Some((since, _)) = self.precession_error.take().filter(|e| f.t_s - e.0 >= self.cfg.autonomous.stale_s - STAMP_TOL_S)
                {
                    out.push(Output::Notice {
                        t_s: f.t_s,
                        level: Level::Info,
                        text: format!("precession angles usable again (refused from {since:.3} s)"),
                    });
                }
                // the differentiator settles in ≈ 3/ω_c
                let settle = 3.0 / (2.0 * std::f64::consts::PI * self.cfg.autonomous.formation.bandwidth_hz);
                if f.age_s >= settle {
                    self.precession_good.push_back(f.t_s);
                    self.prune_precession_health();
                }
                let cond = self.ins_window.back().or(self.prev_ins.as_ref()).map(|s| self.conditions(s));
                if self.cfg.compensation.enabled {
                    if let Some(c) = cond.filter(|c| self.shared.model.check_conditions(c).is_ok()) {
                        let a = self.shared.model.system_matrix(&c);
                        self.compensator.update(f.t_s, f.nonlinear_drift_rps, &a);
                    }
                }
                let ac = &self.cfg.autonomous;
                if self.aids[i].status().enabled && f.age_s >= settle && f.t_s >= self.next_angles_s {
                    self.next_angles_s = f.t_s + ac.fuse_period_s - STAMP_TOL_S;
                    let mut z = match ac.approximation {
                        crate::aid::precession::Approximation::First => f.first_rad,
                        crate::aid::precession::Approximation::Second => f.second_rad,
                    };
                    if self.cfg.compensation.enabled && self.cfg.compensation.apply == Apply::Output {
                        // the estimator sees the compensated INS: its angles lack the forced part
                        let r = self.compensator.response();
                        for (k, zk) in z.iter_mut().enumerate() {
                            *zk -= r[ALPHA + k];
                        }
                    }
                    // stamped at the time the formed angles are of (the differentiator's delay)
                    let sample = PlatformAngleSample {
                        t_s: f.t_s - f.delay_s,
                        angles_rad: z,
                        std_rad: ac.angle_std_rad,
                        epoch: self.recon.restarts,
                    };
                    self.push_aid(Input::PlatformAngles(sample), out);
                }
            }
        }
    }

    /// The estimate propagated from the horizon to the INS stamp through the error model (no
    /// update): what the output predictor publishes. A(t) changes within the horizon — across a
    /// 6 g turn reversal the specific force flips sign inside a second, and an A taken at either
    /// end alone mispredicts the velocity error by 0.15 m/s — so the state goes through two
    /// segments, horizon → the buffered INS nearest the middle → this INS, each with the mean A
    /// of its ends (mat-vec Taylor series: cheap), and the covariance through one step with A's
    /// Simpson mean.
    fn propagated(&self, ins: &InsSample) -> (SVector<f64, N>, SMatrix<f64, N, N>) {
        let e = &self.shared.estimate;
        let dt = ins.t_s - e.t_s;
        if !(dt > 0.0 && dt <= self.cfg.max_gap_s) || !self.anchored {
            return (e.x, e.p);
        }
        let model = &self.shared.model;
        let a_of = |s: &InsSample| {
            let c = self.conditions(s);
            model.check_conditions(&c).is_ok().then(|| model.system_matrix(&c))
        };
        let Some(a_now) = a_of(ins) else { return (e.x, e.p) };
        let a_h = self.prev_ins.as_ref().and_then(a_of).unwrap_or(a_now);
        let t_mid = e.t_s + 0.5 * dt;
        let k = self.ins_window.partition_point(|s| s.t_s < t_mid);
        let mid = [k.checked_sub(1), Some(k)]
            .into_iter()
            .flatten()
            .filter_map(|i| self.ins_window.get(i))
            .filter(|s| s.t_s > e.t_s && s.t_s < ins.t_s)
            .min_by(|a, b| (a.t_s - t_mid).abs().total_cmp(&(b.t_s - t_mid).abs()));
        let (tm, a_mid) = match mid.and_then(|s| a_of(s).map(|a| (s.t_s, a))) {
            Some(m) => m,
            None => (t_mid, (a_h + a_now) * 0.5),
        };
        let series = |a: &SMatrix<f64, N, N>, h: f64, x: SVector<f64, N>| {
            // e^(A h) x by Taylor-4 in mat-vec form
            let mut term = x;
            let mut sum = x;
            for n in 1..=4 {
                term = a * term * (h / n as f64);
                sum += term;
            }
            sum
        };
        let mut x = series(&((a_mid + a_now) * 0.5), ins.t_s - tm, series(&((a_h + a_mid) * 0.5), tm - e.t_s, e.x));
        let c = &self.cfg.compensation;
        if c.enabled && c.apply == Apply::FilterInput && self.compensator.time_s().is_finite() {
            x += crate::compensation::known_input(&a_now, self.compensator.drift_rps(), dt);
        }
        let a_cov = (a_h + a_mid * 4.0 + a_now) / 6.0;
        let phi = transition(&a_cov, dt, self.cfg.discretisation);
        let g = model.noise_input(dt, self.cfg.discretisation);
        let p = phi * e.p * phi.transpose() + g * self.q * g.transpose();
        if x.iter().all(|v| v.is_finite()) && p.iter().all(|v| v.is_finite()) {
            (x, p)
        } else {
            (e.x, e.p)
        }
    }

    /// INS minus the estimated errors, at the INS stamp.
    fn correct(&self, ins: &InsSample) -> CorrectedNav {
        let (mut x, p) = self.propagated(ins);
        if self.mode == Mode::InsOnly {
            let std = CORRECTED.map(|i| p[(i, i)].max(0.0).sqrt());
            if let Some(d) = self.forecaster.correction(ins.t_s, self.shared.model.earth_radius_m(), &std) {
                for (c, &i) in CORRECTED.iter().enumerate() {
                    x[i] += d[c];
                }
            }
        }
        let (cy, sy) = (ins.yaw_rad.cos(), ins.yaw_rad.sin());
        let sd = |i: usize| p[(i, i)].max(0.0).sqrt();
        let r = self.shared.model.earth_radius_m();
        let c = remove_errors(ins, &x);
        CorrectedNav {
            t_s: ins.t_s,
            mode: self.mode,
            lat_rad: c.lat_rad,
            lon_rad: c.lon_rad,
            alt_m: c.alt_m,
            vel_enu_mps: c.vel_enu_mps,
            roll_rad: c.roll_rad,
            pitch_rad: c.pitch_rad,
            yaw_rad: c.yaw_rad,
            vel_std_mps: [sd(DVX), sd(DVY)],
            pos_std_m: [sd(DLON) * r * ins.lat_rad.cos(), sd(DLAT) * r],
            // roll/pitch errors are the tilts rotated into the body axes (heading only)
            att_std_rad: [
                (p[(ALPHA, ALPHA)] * cy * cy + 2.0 * p[(ALPHA, BETA)] * cy * sy + p[(BETA, BETA)] * sy * sy).max(0.0).sqrt(),
                (p[(ALPHA, ALPHA)] * sy * sy - 2.0 * p[(ALPHA, BETA)] * cy * sy + p[(BETA, BETA)] * cy * cy).max(0.0).sqrt(),
                sd(PSI),
            ],
        }
    }
}

/// The INS with the errors `x` (`platform11` order) taken out: position, velocity, and the
/// platform angles resolved on the body axes (heading only).
fn remove_errors(ins: &InsSample, x: &SVector<f64, N>) -> InsSample {
    let (cy, sy) = (ins.yaw_rad.cos(), ins.yaw_rad.sin());
    InsSample {
        lat_rad: ins.lat_rad - x[DLAT],
        lon_rad: wrap_pi(ins.lon_rad - x[DLON]),
        vel_enu_mps: [ins.vel_enu_mps[0] - x[DVX], ins.vel_enu_mps[1] - x[DVY], ins.vel_enu_mps[2]],
        roll_rad: ins.roll_rad - (x[ALPHA] * cy + x[BETA] * sy),
        pitch_rad: ins.pitch_rad - (-x[ALPHA] * sy + x[BETA] * cy),
        yaw_rad: ins.yaw_rad - x[PSI],
        ..*ins
    }
}
