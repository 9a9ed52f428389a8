//! What each source did with its samples: the source's identity, why a sample was not used, and
//! the per-source status that the slot (the only writer) keeps (PX4's `estimator_aid_source`).

use crate::estimate::EstimateError;
use crate::measure::precession::FormationError;
use serde::{Deserialize, Serialize, Serializer};
use std::fmt;
use thiserror::Error;

/// The aiding sources, in their fixed order (the order of their status everywhere).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AidId {
    GnssVelocity,
    Diss,
    GnssFix,
    /// The platform angles formed from the precession angles (the autonomous mode).
    Precession,
}

impl AidId {
    pub const ALL: [AidId; 4] = [AidId::GnssVelocity, AidId::Diss, AidId::GnssFix, AidId::Precession];

    /// The key and diagnostics name (`gnss_velocity`, `diss`, `gnss_fix`, `precession`).
    pub fn name(self) -> &'static str {
        match self {
            AidId::GnssVelocity => "gnss_velocity",
            AidId::Diss => "diss",
            AidId::GnssFix => "gnss_fix",
            AidId::Precession => "precession",
        }
    }

    /// Position in [`AidId::ALL`] (and in the pipeline's list of sources).
    pub fn index(self) -> usize {
        self as usize
    }

    /// External velocity: what the mode machine calls aided.
    pub fn is_external_velocity(self) -> bool {
        matches!(self, AidId::GnssVelocity | AidId::Diss)
    }
}

impl fmt::Display for AidId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The autonomous mode's plausibility check tripped: the angles would move the velocity-error
/// estimate further since the hand-over than a platform INS's error can change.
#[derive(Clone, Debug, PartialEq)]
pub struct Implausible {
    /// Movement of the (east, north) velocity-error estimate since the hand-over, m/s.
    pub moved_mps: [f64; 2],
    /// The bound per axis: the larger of `autonomous.max_velocity_error_mps` and
    /// `max_velocity_error_sigma` × the σ of the change prediction alone allows, m/s.
    pub limit_mps: [f64; 2],
}

impl fmt::Display for Implausible {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "implausible: the updates would move the velocity error by ({:.2}, {:.2}) m/s from what prediction alone gives since the hand-over, beyond ({:.2}, {:.2}) m/s (max_velocity_error_mps, or max_velocity_error_sigma × the σ prediction alone allows) — the pick-offs see motion that is not INS error",
            self.moved_mps[0], self.moved_mps[1], self.limit_mps[0], self.limit_mps[1]
        )
    }
}

/// Why a sample itself is unusable.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum SampleError {
    #[error("{field} is not finite")]
    NotFinite { field: String },
    #[error("{field} = {value} {unit} is beyond {limit} {unit}")]
    Beyond { field: String, value: f64, limit: f64, unit: &'static str },
    #[error("{field} {value} {unit} is outside {range}")]
    OutOfRange { field: &'static str, value: f64, unit: &'static str, range: String },
    #[error("{field} {value} {unit} is {why}")]
    Absurd { field: &'static str, value: f64, unit: &'static str, why: &'static str },
    /// A stated covariance that cannot weight the sample.
    #[error("{what} is {fault}")]
    Covariance { what: &'static str, fault: &'static str },
    /// What the sample would have to state, and does not.
    #[error("{0}")]
    Unstated(&'static str),
    #[error("stamp is not finite")]
    StampNotFinite,
    #[error("stamp {stamp_s:.3} s is far ahead of the INS ({ins_s:.3} s)")]
    FarAhead { stamp_s: f64, ins_s: f64 },
    #[error("held ahead of the INS when its time base changed")]
    HeldAcrossRestart,
    /// The precession angles refused by the online formation.
    #[error(transparent)]
    Formation(#[from] FormationError),
    /// The INS solution outside its physical bounds.
    #[error("{} {}", .0.field, .0.why)]
    Ins(crate::measure::Invalid),
    #[error("not a {0} sample")]
    NotThisSource(AidId),
}

/// Why a sample is not used.
#[derive(Clone, Debug, PartialEq)]
pub enum Rejection {
    /// The sample itself is unusable (non-finite, outside its documented range, a covariance
    /// that is not positive definite or not stated).
    Invalid(SampleError),
    /// The normalised innovation exceeded the gate.
    Gated,
    /// The estimator refused the step (its state kept).
    Refused(EstimateError),
    /// The autonomous update was refused as implausible (the mode is abandoned).
    Implausible(Implausible),
    /// Older than the fusion horizon.
    Late,
    /// The same stamp as a sample already taken from this source.
    Duplicate,
    /// The source is disabled in the configuration.
    Disabled,
    /// Stamped further ahead of the INS time base (the newest INS stamp) than `filter.max_lead_s`
    /// on arrival: the source's clock runs ahead of the INS's. Held out before any memory of the
    /// source's stamps is touched, so its honest samples that follow are taken normally.
    ClockAhead {
        /// How far the stamp (less the source's `delay_s`) led the newest INS stamp, s.
        lead_s: f64,
        max_lead_s: f64,
    },
    /// Not used in this mode (the precession angles while external velocity is fresh).
    Standby,
    /// Used up to seat the autonomous reference (no update of its own).
    Seated,
}

impl Rejection {
    pub fn describe(&self) -> String {
        match self {
            Rejection::Invalid(w) => format!("invalid: {w}"),
            Rejection::Gated => "gated by the innovation test".into(),
            Rejection::Refused(e) => format!("refused by the estimator: {e}"),
            Rejection::Implausible(i) => format!("refused by the estimator: {i}"),
            Rejection::Late => "older than the fusion horizon".into(),
            Rejection::Duplicate => "duplicate stamp".into(),
            Rejection::Disabled => "source disabled".into(),
            Rejection::ClockAhead { lead_s, max_lead_s } => {
                format!("clock ahead: stamped {lead_s:.3} s ahead of the INS time base (filter.max_lead_s = {max_lead_s} s), held out")
            }
            Rejection::Standby => "not used in this mode".into(),
            Rejection::Seated => "seated the pick-off reference".into(),
        }
    }

    /// Whether it speaks against the sensor (what makes a run of rejections).
    fn is_verdict_on_sensor(&self) -> bool {
        matches!(self, Rejection::Invalid(_) | Rejection::Gated | Rejection::Refused(_) | Rejection::Implausible(_))
    }
}

impl Serialize for Rejection {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&self.describe())
    }
}

/// The last sample a source saw, as judged.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct LastSample {
    pub stamp_s: f64,
    /// `z − H x̄`, SI.
    pub innovation: Vec<f64>,
    /// Diagonal of `S = H P⁻ Hᵀ + R`.
    pub innovation_var: Vec<f64>,
    pub nis: f64,
    /// NIS over the gate threshold (< 1 passes); NaN without a gate.
    pub test_ratio: f64,
    pub fused: bool,
}

/// What a source has done (PX4's `estimator_aid_source` in spirit).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct AidStatus {
    pub id: AidId,
    pub name: &'static str,
    pub enabled: bool,
    /// Samples offered to the source.
    pub received: u64,
    pub fused: u64,
    pub rejected_gate: u64,
    pub rejected_invalid: u64,
    pub refused: u64,
    pub late: u64,
    pub duplicate: u64,
    /// Samples held out as stamped ahead of the INS time base ([`Rejection::ClockAhead`]).
    pub clock_ahead: u64,
    /// Of those, how many in a row up to now (0 once a sample of this source arrives on time).
    pub clock_ahead_run: u64,
    /// Samples whose stated covariance was below the source's floor (raised to it).
    pub floored: u64,
    /// Lock-out recoveries (`gate.recovery_s`).
    pub gate_resets: u64,
    /// Samples rejected (gate or estimator) since the last fused one.
    pub consecutive_rejections: u64,
    /// Stamp of the last fused sample, s (−∞ before the first).
    pub last_fused_s: f64,
    /// Stamp of the first rejection of the current run of rejections, s.
    pub rejecting_since_s: f64,
    pub last: Option<LastSample>,
    pub last_rejection: Option<Rejection>,
}

/// How a source is doing, as /diagnostics reports it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AidHealth {
    Ok,
    Warn,
    /// No sample yet.
    Stale,
}

/// Consecutive rejections of one source that turn its status to WARN.
pub const REJECTIONS_WARN: u64 = 5;

impl AidStatus {
    /// Rejecting: `REJECTIONS_WARN` samples or more in a row.
    pub fn rejecting(&self) -> bool {
        self.consecutive_rejections >= REJECTIONS_WARN
    }

    /// The source's health and a line saying why; `standby`: the source is not meant to fuse
    /// now, `horizon_s`: the estimator's time.
    pub fn health(&self, standby: bool, horizon_s: f64) -> (AidHealth, String) {
        if self.clock_ahead_run > 0 {
            // a clock fault whatever the mode: nothing of this source is being taken
            let why = self.last_rejection.as_ref().map(|r| r.describe()).unwrap_or_default();
            (AidHealth::Warn, format!("{} samples in a row held out, last {why}", self.clock_ahead_run))
        } else if standby && !self.rejecting() {
            (AidHealth::Ok, format!("standby ({} fused while autonomous so far)", self.fused))
        } else if self.received == 0 {
            (AidHealth::Stale, "no sample yet".to_string())
        } else if self.rejecting() {
            let why = self.last_rejection.as_ref().map(|r| r.describe()).unwrap_or_default();
            (AidHealth::Warn, format!("rejecting: {} in a row, last {why}", self.consecutive_rejections))
        } else if self.fused == 0 {
            (AidHealth::Warn, "nothing fused yet".to_string())
        } else {
            (AidHealth::Ok, format!("fusing (last fused {:.2} s behind the horizon)", (horizon_s - self.last_fused_s).max(0.0)))
        }
    }

    /// The counters and the last sample as /diagnostics key/values.
    pub fn key_values(&self) -> Vec<(String, String)> {
        let kv = |k: &str, v: String| (k.to_string(), v);
        let last = self.last.as_ref();
        let list = |v: Option<&Vec<f64>>| v.map(|v| v.iter().map(|x| format!("{x:.4e}")).collect::<Vec<_>>().join(",")).unwrap_or_default();
        let none = || "none".to_string();
        vec![
            kv("received", self.received.to_string()),
            kv("fused", self.fused.to_string()),
            kv("rejected_gate", self.rejected_gate.to_string()),
            kv("rejected_invalid", self.rejected_invalid.to_string()),
            kv("refused", self.refused.to_string()),
            kv("late", self.late.to_string()),
            kv("duplicate", self.duplicate.to_string()),
            kv("clock_ahead", self.clock_ahead.to_string()),
            kv("clock_ahead_run", self.clock_ahead_run.to_string()),
            kv("floored", self.floored.to_string()),
            kv("gate_resets", self.gate_resets.to_string()),
            kv("consecutive_rejections", self.consecutive_rejections.to_string()),
            kv("last_fused_s", if self.last_fused_s.is_finite() { format!("{:.3}", self.last_fused_s) } else { "never".into() }),
            kv("test_ratio", last.map(|l| format!("{:.3}", l.test_ratio)).unwrap_or_else(none)),
            kv("nis", last.map(|l| format!("{:.3}", l.nis)).unwrap_or_else(none)),
            kv("innovation", list(last.map(|l| &l.innovation))),
            kv("innovation_var", list(last.map(|l| &l.innovation_var))),
            kv("last_rejection", self.last_rejection.as_ref().map(|r| r.describe()).unwrap_or_else(none)),
        ]
    }

    pub(crate) fn new(id: AidId, enabled: bool) -> Self {
        AidStatus {
            id,
            name: id.name(),
            enabled,
            received: 0,
            fused: 0,
            rejected_gate: 0,
            rejected_invalid: 0,
            refused: 0,
            late: 0,
            duplicate: 0,
            clock_ahead: 0,
            clock_ahead_run: 0,
            floored: 0,
            gate_resets: 0,
            consecutive_rejections: 0,
            last_fused_s: f64::NEG_INFINITY,
            rejecting_since_s: f64::NAN,
            last: None,
            last_rejection: None,
        }
    }

    /// Record a rejection of the sample stamped `stamp_s`. Invalid, gated and refused samples
    /// make a run of rejections (what turns the source's status to WARN, and what a lock-out
    /// recovery measures); late, duplicate and disabled ones say nothing about the sensor, nor
    /// do samples held out for clock offset (they have their own run: a clock fault is not a
    /// reason to widen the estimate when the honest samples come back).
    pub(crate) fn reject(&mut self, why: Rejection, stamp_s: f64) {
        if let Rejection::ClockAhead { .. } = why {
            self.clock_ahead += 1;
            self.clock_ahead_run += 1;
        }
        match &why {
            Rejection::Invalid(_) => self.rejected_invalid += 1,
            Rejection::Gated => self.rejected_gate += 1,
            Rejection::Refused(_) | Rejection::Implausible(_) => self.refused += 1,
            Rejection::Late => self.late += 1,
            Rejection::Duplicate => self.duplicate += 1,
            Rejection::Disabled | Rejection::Standby | Rejection::Seated | Rejection::ClockAhead { .. } => {}
        }
        if why.is_verdict_on_sensor() {
            self.consecutive_rejections += 1;
            if self.consecutive_rejections == 1 {
                self.rejecting_since_s = stamp_s;
            }
        }
        // standing by is not a verdict on the sensor: the last real rejection stays visible
        if why != Rejection::Standby {
            self.last_rejection = Some(why);
        }
    }

    /// A sample of this source arrived stamped within `max_lead_s` of the INS time base: a run
    /// of samples held out as clock-ahead is over.
    pub(crate) fn on_time(&mut self) {
        self.clock_ahead_run = 0;
    }

    /// A sample offered and refused before its estimator saw it.
    pub(crate) fn refuse(&mut self, why: Rejection, stamp_s: f64) {
        self.received += 1;
        self.reject(why, stamp_s);
    }

    /// `old`'s counts with this status's `enabled` (a source rebuilt with new settings).
    pub(crate) fn carried(&self, old: AidStatus) -> AidStatus {
        AidStatus { enabled: self.enabled, ..old }
    }

    /// A sample stamped `stamp_s` was fused (or seated the reference): the run of rejections ends.
    pub(crate) fn fused_at(&mut self, stamp_s: f64) {
        self.last_fused_s = stamp_s;
        self.consecutive_rejections = 0;
        self.rejecting_since_s = f64::NAN;
    }

    /// The run of rejections has lasted `recovery_s` by the stamp `stamp_s` (a lock-out).
    pub(crate) fn locked_out(&self, stamp_s: f64, recovery_s: f64) -> bool {
        recovery_s > 0.0 && self.consecutive_rejections > 0 && stamp_s - self.rejecting_since_s >= recovery_s
    }

    /// The cumulative counts carried over a restart on a new time base: the stamps of the old
    /// base mean nothing on the new one.
    pub(crate) fn restarted(mut self) -> Self {
        self.last_fused_s = f64::NEG_INFINITY;
        self.consecutive_rejections = 0;
        self.rejecting_since_s = f64::NAN;
        self.clock_ahead_run = 0;
        self
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_of_rejections_starts_at_the_first_verdict_on_the_sensor_and_ends_at_a_fusion() {
        let mut s = AidStatus::new(AidId::Diss, true);
        s.reject(Rejection::Late, 1.0);
        s.reject(Rejection::Duplicate, 1.5);
        assert_eq!(s.consecutive_rejections, 0, "late and duplicate say nothing about the sensor");
        s.reject(Rejection::Gated, 2.0);
        s.reject(Rejection::Invalid(SampleError::StampNotFinite), 3.0);
        assert_eq!((s.consecutive_rejections, s.rejecting_since_s), (2, 2.0));
        assert!(s.locked_out(32.0, 30.0) && !s.locked_out(31.9, 30.0) && !s.locked_out(99.0, 0.0));
        s.fused_at(4.0);
        assert_eq!((s.consecutive_rejections, s.last_fused_s), (0, 4.0));
        assert!(s.rejecting_since_s.is_nan());
        assert_eq!((s.rejected_gate, s.rejected_invalid, s.late, s.duplicate), (1, 1, 1, 1));
    }

    #[test]
    fn standing_by_keeps_the_last_real_rejection_visible() {
        let mut s = AidStatus::new(AidId::Precession, true);
        s.reject(Rejection::Gated, 1.0);
        s.reject(Rejection::Standby, 2.0);
        assert_eq!(s.last_rejection, Some(Rejection::Gated));
    }

    #[test]
    fn an_implausible_update_counts_as_refused_and_says_why() {
        let mut s = AidStatus::new(AidId::Precession, true);
        let why = Rejection::Implausible(Implausible { moved_mps: [6.0, 0.5], limit_mps: [5.0, 5.0] });
        s.reject(why.clone(), 1.0);
        assert_eq!(s.refused, 1);
        assert!(why
            .describe()
            .starts_with("refused by the estimator: implausible: the updates would move the velocity error by (6.00, 0.50) m/s"));
    }

    #[test]
    fn ids_name_and_index_the_fixed_order() {
        for (k, id) in AidId::ALL.iter().enumerate() {
            assert_eq!(id.index(), k);
        }
        assert_eq!(AidId::GnssFix.name(), "gnss_fix");
        assert!(AidId::Diss.is_external_velocity() && !AidId::GnssFix.is_external_velocity());
    }
}
