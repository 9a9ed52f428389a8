//! The precession angles' route: from the hold, through the formation, to the compensation and
//! (one per fuse period) the autonomous source.

use super::precession::Taken;
use super::{conditions, InputKind, Outcome, Pipeline, Step, STAMP_TOL_S};
use crate::aid::{AidId, AidSample, Rejection, SampleError};
use crate::measure::PrecessionSample;
use crate::model::ErrorModel;

impl Pipeline {
    /// Whether a source uses the precession angles (the autonomous one, or the compensation).
    fn precession_used(&self) -> bool {
        self.aids[AidId::Precession.index()].status().enabled || self.compensator.enabled()
    }

    /// A precession sample on arrival: held out if stamped in the future — more than
    /// `max_lead_s` ahead of the INS time base *and* of the pick-off stream's own course — before
    /// the formation takes its stamp (one sample stamped 1 s ahead would otherwise make the next
    /// second of good samples go backwards in time); else held until the INS reaches it. (A
    /// stream ahead of the INS as a whole is a pick-off device with less latency than the INS:
    /// it follows its course and waits for the INS as before.)
    pub(super) fn push_precession(&mut self, p: PrecessionSample, out: &mut Step) {
        // (far ahead, off the time base, it stays the time outlier it is when released)
        if self.precession_used() && p.t_s.is_finite() && !self.base.far_ahead(p.t_s) {
            if self.feed.leaves_course(p.t_s, self.cfg.max_lead_s) {
                if let Some(why) = self.clock_ahead(p.t_s) {
                    return self.hold_out_ahead(out, AidId::Precession, p.t_s, why);
                }
            }
            self.feed.follow_course(p.t_s);
            self.on_time(AidId::Precession, p.t_s, out);
        }
        self.feed.hold(p);
        self.release_precession(out, false);
        // held ones leave in arrival order: if any is left, this one is (judged when released)
        if self.feed.held() > 0 {
            self.judge(out, InputKind::Precession, p.t_s, Outcome::Held);
        }
    }

    /// Take the held precession angles the INS has reached, in arrival order (all of them at the
    /// end of the stream). They may wait if used and ahead of the newest INS by at most
    /// `max_gap_s` (further ahead they are refused as outliers), or no INS has come yet (no
    /// flight conditions to take them with).
    pub(super) fn release_precession(&mut self, out: &mut Step, all: bool) {
        let (used, newest, gap) = (self.precession_used(), self.base.newest_s(), self.cfg.max_gap_s);
        let waits = |p: &PrecessionSample| {
            used && p.t_s.is_finite() && (!newest.is_finite() || (p.t_s > newest + STAMP_TOL_S && p.t_s <= newest + gap))
        };
        while let Some(p) = self.feed.next_due(all, waits) {
            self.take_precession(p, out);
        }
    }

    /// A precession sample, once the INS has reached it (or as it stands): the formation (and
    /// the compensation) take it now; one formed sample per `fuse_period_s` goes to the
    /// autonomous source at its stamp.
    fn take_precession(&mut self, p: PrecessionSample, out: &mut Step) {
        let id = AidId::Precession;
        if !self.precession_used() {
            return self.refuse(out, id, p.t_s, Rejection::Disabled);
        }
        if p.t_s.is_finite() && self.base.far_ahead(p.t_s) {
            let why = SampleError::FarAhead { stamp_s: p.t_s, ins_s: self.base.newest_s() };
            return self.refuse(out, id, p.t_s, Rejection::Invalid(why));
        }
        let (f, settled, notice) = match self.feed.form(&p, self.buffer.released_s(), &self.cfg.autonomous) {
            Taken::Duplicate => return self.refuse(out, id, p.t_s, Rejection::Duplicate),
            Taken::Refused { why, notice } => {
                out.outputs.extend(notice);
                let why = SampleError::Formation(why);
                return self.refuse(out, id, p.t_s, Rejection::Invalid(why));
            }
            Taken::Formed { formed, settled, notice } => (formed, settled, notice),
        };
        out.outputs.extend(notice);
        self.judge(out, InputKind::Precession, p.t_s, Outcome::Formed);
        if self.compensator.enabled() {
            let model = self.shared.model;
            // the flight of the sample's own time, however late it came behind the INS
            let cond = match self.output.at_or_before(f.t_s) {
                Some((ins, x)) => Some(conditions(ins, x, &model)),
                None => self.output.newest().or(self.prev_ins.as_ref()).map(|s| conditions(s, &self.shared.estimate.x, &model)),
            };
            if let Some(c) = cond.filter(|c| model.check_conditions(c).is_ok()) {
                self.compensator.update(f.t_s, f.nonlinear_drift_rps, &model.system_matrix(&c));
            }
        }
        if self.aids[id.index()].status().enabled && settled {
            let forced = self.compensator.applies_to_output().then(|| *self.compensator.response());
            if let Some(sample) = self.feed.angle_sample(&f, &self.cfg.autonomous, forced.as_ref()) {
                self.push_aid(AidSample::PlatformAngles(sample), out);
            }
        }
    }
}
