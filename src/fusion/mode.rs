//! The aiding mode and why: aided (GNSS and/or DISS fused within `aid_timeout_s`) → autonomous
//! (no external velocity fused for `autonomous.after_s`, precession angles fresh) → aided again;
//! INS only when neither, with a typed reason. Decided by stamp, so node and replay agree.

use super::STAMP_TOL_S;
use crate::aid::precession::AutonomousConfig;
use crate::aid::Implausible;
use serde::{Deserialize, Serialize};
use std::fmt;

/// Aiding mode, from which aids were fused recently.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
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
    /// The serialised name (`ins_only`, `gnss`, …).
    pub fn name(self) -> &'static str {
        match self {
            Mode::InsOnly => "ins_only",
            Mode::Gnss => "gnss",
            Mode::Diss => "diss",
            Mode::GnssDiss => "gnss_diss",
            Mode::Autonomous => "autonomous",
        }
    }

    /// Corrected by external velocity.
    pub fn is_aided(self) -> bool {
        matches!(self, Mode::Gnss | Mode::Diss | Mode::GnssDiss)
    }
}

/// Why the pipeline is in its mode.
#[derive(Clone, Debug, PartialEq)]
pub enum ModeReason {
    /// Before the first INS sample was released.
    NoAidFusedYet,
    /// External velocity fused within `aid_timeout_s`.
    Fused { gnss: bool, diss: bool },
    /// No external velocity fused within `aid_timeout_s`; `last_fused_s` is when it last was
    /// (−∞: never).
    NoExternalVelocity { last_fused_s: f64, why: Unaided },
}

/// Without external velocity: why the mode is (or is not) autonomous.
#[derive(Clone, Debug, PartialEq)]
pub enum Unaided {
    AutonomousDisabled,
    /// The autonomous source refused an update as implausible; no autonomous mode until
    /// external velocity is fused again.
    AutonomousAbandoned(Implausible),
    /// The newest precession sample by the horizon's stamp was refused (the formation's reason).
    PrecessionRefused(String),
    PrecessionNeverReceived,
    PrecessionStale {
        last_usable_s: f64,
        stale_s: f64,
    },
    /// Waiting `after_s` before switching.
    AutonomousAfter {
        after_s: f64,
    },
    /// Autonomous: the precession angles are fresh.
    PrecessionFresh,
}

impl ModeReason {
    /// The precession angles are what keeps the autonomous mode off (refused, never received,
    /// stale) — a fault of that input, not a setting.
    pub fn precession_unusable(&self) -> bool {
        matches!(
            self,
            ModeReason::NoExternalVelocity {
                why: Unaided::PrecessionRefused(_) | Unaided::PrecessionNeverReceived | Unaided::PrecessionStale { .. },
                ..
            }
        )
    }
}

impl fmt::Display for ModeReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ModeReason::NoAidFusedYet => f.write_str("no aid fused yet"),
            ModeReason::Fused { gnss: true, diss: true } => f.write_str("GNSS velocity and DISS fused"),
            ModeReason::Fused { gnss: true, diss: false } => f.write_str("GNSS velocity fused"),
            ModeReason::Fused { gnss: false, .. } => f.write_str("DISS fused"),
            ModeReason::NoExternalVelocity { last_fused_s, why } => {
                if last_fused_s.is_finite() {
                    write!(f, "external velocity last fused at {last_fused_s:.3} s; ")?;
                } else {
                    f.write_str("no external velocity fused yet; ")?;
                }
                match why {
                    Unaided::AutonomousDisabled => f.write_str("autonomous mode disabled"),
                    Unaided::AutonomousAbandoned(i) => write!(f, "autonomous mode abandoned until external velocity returns: {i}"),
                    Unaided::PrecessionRefused(w) => write!(f, "precession angles refused: {w}"),
                    Unaided::PrecessionNeverReceived => f.write_str("precession angles never received (or not settled)"),
                    Unaided::PrecessionStale { last_usable_s, stale_s } => {
                        write!(f, "precession angles stale (last usable sample stamped {last_usable_s:.3} s, stale_s = {stale_s} s)")
                    }
                    Unaided::AutonomousAfter { after_s } => write!(f, "autonomous after {after_s} s"),
                    Unaided::PrecessionFresh => f.write_str("precession angles fresh"),
                }
            }
        }
    }
}

/// What the mode is decided from, at a stamp.
pub struct ModeInputs<'a> {
    /// Stamps of the last fused GNSS velocity and DISS samples (−∞: never, or disabled).
    pub last_gnss_s: f64,
    pub last_diss_s: f64,
    pub aid_timeout_s: f64,
    pub autonomous: &'a AutonomousConfig,
    /// The autonomous source is enabled (its own setting).
    pub autonomous_enabled: bool,
    /// The newest settled precession sample by the stamp, and the newest refusal after it.
    pub precession_good_s: f64,
    pub precession_refused: Option<&'a str>,
}

/// A change of mode.
#[derive(Clone, Debug, PartialEq)]
pub struct ModeChange {
    pub t_s: f64,
    pub mode: Mode,
    pub reason: String,
}

/// The mode, its reason, since when, and the abandonment of the autonomous mode.
pub struct ModeMachine {
    mode: Mode,
    reason: ModeReason,
    /// `reason` as published, written when it changes (every estimate carries it).
    text: String,
    since_s: f64,
    first_ins_s: f64,
    abandoned: Option<Implausible>,
}

impl Default for ModeMachine {
    fn default() -> Self {
        let reason = ModeReason::NoAidFusedYet;
        ModeMachine { mode: Mode::InsOnly, text: reason.to_string(), reason, since_s: f64::NAN, first_ins_s: f64::NAN, abandoned: None }
    }
}

impl ModeMachine {
    pub fn mode(&self) -> Mode {
        self.mode
    }

    pub fn reason(&self) -> &ModeReason {
        &self.reason
    }

    /// The reason as published.
    pub fn reason_text(&self) -> &str {
        &self.text
    }

    /// Since when the mode holds (stamp, s; NaN before the first INS).
    pub fn since_s(&self) -> f64 {
        self.since_s
    }

    /// The estimator's clock started at this INS stamp: the mode counts from it.
    pub fn start(&mut self, t_s: f64) {
        self.first_ins_s = t_s;
        self.since_s = t_s;
    }

    /// The autonomous source refused an update as implausible: `true` the first time (until
    /// external velocity returns or the settings change).
    pub fn abandon(&mut self, why: &Implausible) -> bool {
        if self.abandoned.is_some() {
            return false;
        }
        self.abandoned = Some(why.clone());
        true
    }

    /// New settings: the autonomous mode may be tried again.
    pub fn forgive(&mut self) {
        self.abandoned = None;
    }

    /// Decide the mode at stamp `t`; `Some` when it changed.
    pub fn decide(&mut self, t: f64, i: &ModeInputs) -> Option<ModeChange> {
        let fresh = |l: f64| t - l <= i.aid_timeout_s + STAMP_TOL_S;
        let (g, d) = (fresh(i.last_gnss_s), fresh(i.last_diss_s));
        if g || d {
            // external velocity is back: a later outage may try the autonomous mode again
            self.abandoned = None;
        }
        let (mode, reason) = match (g, d) {
            (true, true) => (Mode::GnssDiss, ModeReason::Fused { gnss: true, diss: true }),
            (true, false) => (Mode::Gnss, ModeReason::Fused { gnss: true, diss: false }),
            (false, true) => (Mode::Diss, ModeReason::Fused { gnss: false, diss: true }),
            (false, false) => self.unaided(t, i),
        };
        // the cause can change within a mode (stale, then stuck): the published reason follows
        if reason != self.reason {
            self.text = reason.to_string();
            self.reason = reason;
        }
        if mode != self.mode {
            self.mode = mode;
            self.since_s = t;
            return Some(ModeChange { t_s: t, mode, reason: self.text.clone() });
        }
        None
    }

    fn unaided(&self, t: f64, i: &ModeInputs) -> (Mode, ModeReason) {
        let ac = i.autonomous;
        let last_fused_s = i.last_gnss_s.max(i.last_diss_s);
        let since = t - last_fused_s.max(self.first_ins_s);
        let good = i.precession_good_s;
        let why = if !ac.enabled || !i.autonomous_enabled {
            Unaided::AutonomousDisabled
        } else if let Some(a) = &self.abandoned {
            Unaided::AutonomousAbandoned(a.clone())
        } else if good < t - ac.stale_s - STAMP_TOL_S {
            match i.precession_refused {
                Some(w) => Unaided::PrecessionRefused(w.to_string()),
                None if good == f64::NEG_INFINITY => Unaided::PrecessionNeverReceived,
                None => Unaided::PrecessionStale { last_usable_s: good, stale_s: ac.stale_s },
            }
        } else if since < ac.after_s - STAMP_TOL_S {
            Unaided::AutonomousAfter { after_s: ac.after_s }
        } else {
            Unaided::PrecessionFresh
        };
        let mode = if why == Unaided::PrecessionFresh { Mode::Autonomous } else { Mode::InsOnly };
        (mode, ModeReason::NoExternalVelocity { last_fused_s, why })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inputs(ac: &AutonomousConfig) -> ModeInputs<'_> {
        ModeInputs {
            last_gnss_s: f64::NEG_INFINITY,
            last_diss_s: f64::NEG_INFINITY,
            aid_timeout_s: 2.0,
            autonomous: ac,
            autonomous_enabled: true,
            precession_good_s: f64::NEG_INFINITY,
            precession_refused: None,
        }
    }

    fn started() -> ModeMachine {
        let mut m = ModeMachine::default();
        m.start(0.0);
        m
    }

    #[test]
    fn fused_external_velocity_sets_the_aided_modes_and_their_timeout_ends_them() {
        let ac = AutonomousConfig { enabled: false, ..Default::default() };
        let mut m = started();
        let i = ModeInputs { last_gnss_s: 10.0, last_diss_s: 10.0, ..inputs(&ac) };
        assert_eq!(m.decide(11.0, &i).map(|c| c.mode), Some(Mode::GnssDiss));
        assert_eq!(m.reason().to_string(), "GNSS velocity and DISS fused");
        assert_eq!(m.reason_text(), "GNSS velocity and DISS fused");
        let i = ModeInputs { last_gnss_s: 10.0, last_diss_s: 13.0, ..inputs(&ac) };
        assert_eq!(m.decide(14.0, &i).map(|c| c.mode), Some(Mode::Diss));
        assert_eq!(m.decide(14.9, &i), None, "within the timeout");
        let c = m.decide(15.1 + 2.0, &i).expect("timed out");
        assert_eq!((c.mode, c.reason.as_str()), (Mode::InsOnly, "external velocity last fused at 13.000 s; autonomous mode disabled"));
        assert_eq!(m.since_s(), 17.1);
    }

    #[test]
    fn the_autonomous_mode_waits_after_s_and_needs_fresh_precession_angles() {
        let ac = AutonomousConfig::default();
        let mut m = started();
        let i = ModeInputs { precession_good_s: 1.0, ..inputs(&ac) };
        assert_eq!(m.decide(1.0, &i), None);
        assert_eq!(
            *m.reason(),
            ModeReason::NoExternalVelocity { last_fused_s: f64::NEG_INFINITY, why: Unaided::AutonomousAfter { after_s: 2.0 } }
        );
        let i = ModeInputs { precession_good_s: 2.2, ..inputs(&ac) };
        assert_eq!(m.decide(2.2, &i).map(|c| c.mode), Some(Mode::Autonomous));
        let i = ModeInputs { precession_good_s: 2.2, precession_refused: Some("stuck"), ..inputs(&ac) };
        let c = m.decide(3.0, &i).expect("stale");
        assert_eq!(c.reason, "no external velocity fused yet; precession angles refused: stuck");
        assert!(m.reason().precession_unusable());
        let i = ModeInputs { precession_good_s: 2.2, ..inputs(&ac) };
        m.decide(3.0, &i);
        assert_eq!(
            m.reason().to_string(),
            "no external velocity fused yet; precession angles stale (last usable sample stamped 2.200 s, stale_s = 0.5 s)"
        );
    }

    #[test]
    fn an_abandoned_autonomous_mode_stays_off_until_external_velocity_returns() {
        let ac = AutonomousConfig::default();
        let mut m = started();
        let why = Implausible { moved_mps: [6.0, 0.0], limit_mps: [5.0, 5.0] };
        assert!(m.abandon(&why) && !m.abandon(&why), "abandoned once");
        let i = ModeInputs { precession_good_s: 10.0, ..inputs(&ac) };
        m.decide(10.0, &i);
        assert!(matches!(m.reason(), ModeReason::NoExternalVelocity { why: Unaided::AutonomousAbandoned(_), .. }));
        assert!(!m.reason().precession_unusable(), "a refusal of the mode, not of the input");
        let i = ModeInputs { last_gnss_s: 11.0, precession_good_s: 11.0, ..inputs(&ac) };
        m.decide(11.0, &i);
        let i = ModeInputs { last_gnss_s: 11.0, precession_good_s: 20.0, ..inputs(&ac) };
        assert_eq!(m.decide(20.0, &i).map(|c| c.mode), Some(Mode::Autonomous), "tried again after external velocity");
    }
}
