//! What the pipeline gives back: outputs (corrected navigation, error estimates, mode changes,
//! restarts, notices) and a typed verdict on every input, so a caller never infers what
//! happened to a message from counters.

use super::mode::Mode;
use crate::aid::{AidId, Rejection, SampleError, UpdateReport};
use crate::measure::Input;
use crate::model::platform::PLATFORM11_STATES as N;
use serde::{Deserialize, Serialize};

/// Corrected navigation at an INS sample.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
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
    /// Covariance of the corrected pose's errors on the axes east m, north m, roll rad, pitch
    /// rad, yaw rad (m², m·rad, rad²), the filter's P mapped to these
    /// axes (its diagonal is the σ above squared). What /nav/odometry and /nav/fix carry.
    pub pose_covariance: [[f64; 5]; 5],
    /// Covariance of the corrected east/north velocity, (m/s)².
    pub vel_covariance_m2ps2: [[f64; 2]; 2],
}

/// The error estimate after an update (fused or gated).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ErrorEstimate {
    pub t_s: f64,
    pub estimator: String,
    pub mode: Mode,
    /// Why the pipeline is in this mode.
    pub mode_reason: String,
    /// Time in this mode, s.
    pub mode_time_s: f64,
    /// The aid of this update.
    pub source: AidId,
    /// The outage forecaster's model in force (or why there is none), its age (s, NaN without
    /// one) and held-out regularity Δ²(B) per component (dvx, dvy; NaN where none).
    pub bridging: String,
    /// (Options, not NaN, so that estimates compare equal: replay's golden tests.)
    pub bridging_model_age_s: Option<f64>,
    pub bridging_regularity: [Option<f64>; 2],
    #[serde(deserialize_with = "platform11_names")]
    pub state_names: [&'static str; N],
    pub values: [f64; N],
    pub std: [f64; N],
    pub report: UpdateReport,
}

/// The state names read back: they must be `platform11`'s, in order (the names are `'static`).
fn platform11_names<'de, D: serde::Deserializer<'de>>(d: D) -> Result<[&'static str; N], D::Error> {
    use crate::model::platform::PLATFORM11_STATE_NAMES;
    let names = Vec::<String>::deserialize(d)?;
    if names.iter().map(String::as_str).ne(PLATFORM11_STATE_NAMES) {
        return Err(serde::de::Error::custom(format!("state_names {names:?} are not platform11's {PLATFORM11_STATE_NAMES:?}")));
    }
    Ok(PLATFORM11_STATE_NAMES)
}

/// Counters for diagnostics (per-source counts are in each [`crate::aid::AidStatus`]).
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
    /// Aid and precession samples held out as stamped ahead of the INS time base by more than
    /// `max_lead_s` (an offset clock).
    pub clock_ahead: u64,
    /// Estimator restarts on a new time base.
    pub resets: u64,
    /// Fused updates.
    pub fused: u64,
    /// Settings applied while running ([`super::Pipeline::reconfigure`]; issue 23).
    pub reconfigurations: u64,
    /// Estimate resets on request ([`super::Pipeline::reset_estimate`], the node's `~/reset`).
    pub requested_resets: u64,
}

/// Severity of a notice.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Level {
    Info,
    Warn,
}

/// What one input produced (`navc replay` writes one per line; `navc plot` reads them back).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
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

/// Which input a verdict is about.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum InputKind {
    Ins,
    GnssVelocity,
    Diss,
    GnssFix,
    /// The precession angles (and the platform angles formed from them).
    Precession,
}

impl InputKind {
    pub fn of(input: &Input) -> Self {
        match input {
            Input::Ins(_) => InputKind::Ins,
            Input::GnssVelocity(_) => InputKind::GnssVelocity,
            Input::Diss(_) => InputKind::Diss,
            Input::GnssFix(_) => InputKind::GnssFix,
            Input::Precession(_) => InputKind::Precession,
        }
    }

    pub fn of_aid(id: AidId) -> Self {
        match id {
            AidId::GnssVelocity => InputKind::GnssVelocity,
            AidId::Diss => InputKind::Diss,
            AidId::GnssFix => InputKind::GnssFix,
            AidId::Precession => InputKind::Precession,
        }
    }
}

/// What became of an input.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// Buffered for fusion at its stamp (an INS sample is also corrected on arrival).
    Accepted,
    /// Held: precession angles waiting for the INS of their time, or an INS sample off the time
    /// base waiting for confirmation. A later verdict judges it.
    Held,
    /// Precession angles formed into platform angles (whose own verdict follows when a sample
    /// goes to the autonomous source).
    Formed,
    /// Older than the fusion horizon (an INS sample is still corrected, not used).
    Late,
    /// The same stamp as one already taken from this source.
    Duplicate,
    /// Stamped off the time base.
    TimeOutlier,
    /// Stamped ahead of the INS time base by more than `max_lead_s` (an offset clock): held out,
    /// the source's stamp memory untouched.
    ClockAhead,
    /// Not usable (outside its bounds, not finite, refused by the formation): why.
    Invalid(SampleError),
    /// Its source is disabled.
    Disabled,
    /// Released and refused at fusion by its source's estimator (why); for an INS sample, the
    /// prediction to its stamp was refused (the state kept).
    Refused(Rejection),
}

/// The verdict on one input.
#[derive(Clone, Debug, PartialEq)]
pub struct Verdict {
    pub input: InputKind,
    /// The input's stamp, s.
    pub t_s: f64,
    pub outcome: Outcome,
}

/// What one call gave back.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Step {
    pub outputs: Vec<Output>,
    pub verdicts: Vec<Verdict>,
}

impl Counters {
    /// Count a verdict.
    pub(super) fn count(&mut self, outcome: &Outcome) {
        match outcome {
            Outcome::Accepted => self.accepted += 1,
            Outcome::Late => self.late += 1,
            Outcome::Duplicate => self.duplicates += 1,
            Outcome::TimeOutlier => self.time_outliers += 1,
            Outcome::ClockAhead => self.clock_ahead += 1,
            Outcome::Invalid(_) => self.rejected_input += 1,
            Outcome::Refused(_) => self.refused_steps += 1,
            Outcome::Held | Outcome::Formed | Outcome::Disabled => {}
        }
    }
}
