//! The pipeline's outputs as the messages the node publishes: one definition for the node and
//! for `navc replay --out-bag`, so a replay's bag is what the node would have sent.

use super::convert::{corrected_msg, estimate_msg, mode_name, odometry_msg};
use super::msg::{CorrectedNavigation, ErrorEstimate, Log, Odometry};
use crate::fusion::{Level, Output};

/// One message from one output.
#[derive(Clone, Debug, PartialEq)]
#[allow(clippy::large_enum_variant)] // one at a time, moved on at once: boxing would only add an allocation
pub enum OutMsg {
    Corrected(CorrectedNavigation),
    Odometry(Odometry),
    Estimate(ErrorEstimate),
    /// A line for `/rosout` (`Log::INFO` or `Log::WARN`).
    Log {
        level: u8,
        text: String,
    },
}

/// Outputs → messages, keeping the odometry's origin: the first corrected fix since the start
/// or the estimator's last restart.
#[derive(Clone, Debug)]
pub struct OutputMessages {
    pub frame_id: String,
    pub child_frame_id: String,
    /// Name of the INS topic, for the restart's log line.
    pub ins_topic: String,
    r_earth_m: f64,
    origin: Option<(f64, f64, f64)>,
}

impl OutputMessages {
    pub fn new(frame_id: &str, child_frame_id: &str, ins_topic: &str) -> Self {
        OutputMessages {
            frame_id: frame_id.into(),
            child_frame_id: child_frame_id.into(),
            ins_topic: ins_topic.into(),
            r_earth_m: crate::model::PlatformParams::default().earth_radius_m,
            origin: None,
        }
    }

    /// The messages of one output, in publishing order.
    pub fn messages(&mut self, o: &Output, mut out: impl FnMut(OutMsg)) {
        match o {
            Output::Corrected(c) => {
                out(OutMsg::Corrected(corrected_msg(c, &self.frame_id)));
                let origin = *self.origin.get_or_insert((c.lat_rad, c.lon_rad, c.alt_m));
                out(OutMsg::Odometry(odometry_msg(c, origin, self.r_earth_m, &self.frame_id, &self.child_frame_id)));
            }
            Output::Estimate(e) => out(OutMsg::Estimate(estimate_msg(e, &self.frame_id))),
            Output::Mode { t_s, mode, reason } => {
                out(OutMsg::Log { level: Log::INFO, text: format!("mode → {} at t = {t_s:.3} s: {reason}", mode_name(*mode)) })
            }
            Output::Reset { t_s, reason } => {
                self.origin = None;
                out(OutMsg::Log { level: Log::WARN, text: format!("{}: {reason} (t = {t_s:.3} s)", self.ins_topic) });
            }
            Output::Notice { level, text, .. } => {
                out(OutMsg::Log { level: if *level == Level::Warn { Log::WARN } else { Log::INFO }, text: text.clone() })
            }
        }
    }
}
