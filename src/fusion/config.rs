//! The pipeline's settings (`filter.*` in the node's parameter file): one serde struct with every
//! key defaulted and unknown keys refused, validated as a whole before anything is built.

pub use super::compensation::CompensationConfig;
pub use crate::aid::diss::DissConfig;
pub use crate::aid::gnss_fix::GnssFixConfig;
pub use crate::aid::gnss_velocity::GnssVelocityConfig;
pub use crate::aid::precession::AutonomousConfig;
use crate::aid::{AidsConfig, W};
use crate::config::ConfigError;
use crate::estimate::{AdaptiveParams, BankParams, EstimateError, EstimatorKind, EstimatorSpec, JazwinskiParams, KalmanParams};
use crate::forecast::{Bridging, BridgingConfig};
use crate::model::platform::PLATFORM11_STATES as N;
use crate::model::{Discretisation, Platform11, PlatformParams};
use nalgebra::SMatrix;
use serde::{Deserialize, Serialize};
use thiserror::Error;

#[derive(Debug, Error)]
pub enum PipelineError {
    #[error("pipeline setting `{}`: {}", .0.key, .0.why)]
    Config(#[from] ConfigError),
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
    /// An aid or precession sample stamped (less its source's `delay_s`) further ahead of the
    /// newest INS stamp than this on arrival is held out as an offset clock
    /// ([`crate::aid::Rejection::ClockAhead`], counted, a notice, the source's status WARN),
    /// without touching the source's stamp memory, so its honest samples that follow are taken.
    /// It also bounds how long the INS may fall silent while the aids go on (longer: their
    /// samples are held out the same way), s. Default 0.5.
    pub max_lead_s: f64,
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
    /// Fading time constant of the live observability degree published with every estimate, s;
    /// 0 = off. Default 10.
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
            max_lead_s: 0.5,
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

    /// The sources' settings.
    pub fn aids(&self) -> AidsConfig {
        AidsConfig { gnss_velocity: self.gnss_velocity, diss: self.diss, gnss_fix: self.gnss_fix, autonomous: self.autonomous }
    }

    pub fn validate(&self) -> Result<(), PipelineError> {
        let bad = |key: &str, why: &str| Err(PipelineError::Config(ConfigError::new(key, why)));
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
        if !(self.max_lead_s.is_finite() && self.max_lead_s > 0.0 && self.max_lead_s <= self.max_gap_s) {
            return bad("max_lead_s", "must be finite, > 0 and ≤ max_gap_s");
        }
        for id in crate::aid::AidId::ALL {
            let d = self.delay_s(id);
            let key = format!("{}.delay_s", self.source_key(id));
            if !(d.is_finite() && d >= 0.0) {
                return bad(&key, "must be finite and ≥ 0");
            }
            if d > self.max_latency_s {
                return bad(&key, "must not exceed max_latency_s (a sample older than the fusion horizon is dropped as late)");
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
        // every estimator's parameters, not only the running one's: a run-time switch must not
        // be the first to find a bad value
        for spec in [
            EstimatorSpec::Kalman(self.kalman),
            EstimatorSpec::Adaptive(self.adaptive),
            EstimatorSpec::Jazwinski(self.jazwinski),
            EstimatorSpec::Bank(self.bank),
        ] {
            spec.validate(spec.kind().name())?;
        }
        self.gnss_velocity.validate("gnss_velocity")?;
        self.diss.validate("diss")?;
        self.gnss_fix.validate("gnss_fix")?;
        self.autonomous.validate("autonomous")?;
        self.compensation.validate("compensation")?;
        self.bridging.validate("bridging")?;
        Ok(())
    }

    /// The key of a source's settings (`gnss_velocity`, `diss`, `gnss_fix`; the precession
    /// angles' are `autonomous`).
    pub fn source_key(&self, id: crate::aid::AidId) -> &'static str {
        match id {
            crate::aid::AidId::Precession => "autonomous",
            other => other.name(),
        }
    }

    /// A source's known fixed latency, `<source>.delay_s`: its samples were measured this long
    /// before their stamps, s.
    pub fn delay_s(&self, id: crate::aid::AidId) -> f64 {
        match id {
            crate::aid::AidId::GnssVelocity => self.gnss_velocity.delay_s,
            crate::aid::AidId::Diss => self.diss.delay_s,
            crate::aid::AidId::GnssFix => self.gnss_fix.delay_s,
            crate::aid::AidId::Precession => self.autonomous.delay_s,
        }
    }

    pub(super) fn initial_std(&self) -> [f64; N] {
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

    pub(super) fn q(&self) -> SMatrix<f64, W, W> {
        let a2 = self.accel_noise_std_mps2.powi(2);
        let d2 = self.drift_std_rps.powi(2);
        SMatrix::<f64, W, W>::from_diagonal(&nalgebra::Vector5::new(a2, a2, d2, d2, d2))
    }

    pub(super) fn model(&self) -> Result<Platform11, PipelineError> {
        let params = PlatformParams { drift_markov_per_s: self.drift_markov_per_s, ..Default::default() };
        Platform11::new(params).map_err(|e| PipelineError::Config(ConfigError::new("drift_markov_per_s", e.to_string())))
    }
}
