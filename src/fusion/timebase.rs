//! The INS time base: INS stamps define it, and a stamp far off it is held until enough
//! consecutive samples confirm a new base (a source restarted, sim time → wall time) or the old
//! base resumes and shows the held ones to be outliers.

use crate::measure::InsSample;

/// Where an INS sample stands against the time base.
#[derive(Debug, PartialEq)]
pub enum BaseVerdict {
    /// On the base. `outliers`: held samples that the base's return shows to be outliers.
    OnBase { outliers: Vec<InsSample> },
    /// Off the base and held for confirmation. `outliers`: older held samples that disagree
    /// with the newest among themselves (dropped; the newest starts a new candidate run).
    Held { outliers: Vec<InsSample> },
    /// A new base confirmed: the held samples, this one last, to replay on it.
    NewBase(Vec<InsSample>),
}

/// The newest INS stamp and the off-base candidates.
pub struct TimeBase {
    newest_s: f64,
    candidates: Vec<InsSample>,
    max_gap_s: f64,
    time_jump_s: f64,
    confirm_samples: usize,
}

impl TimeBase {
    /// `max_gap_s` ahead or `time_jump_s` behind the newest stamp is off the base;
    /// `confirm_samples` consecutive off-base samples confirm a new one.
    pub fn new(max_gap_s: f64, time_jump_s: f64, confirm_samples: usize) -> Self {
        TimeBase { newest_s: f64::NEG_INFINITY, candidates: Vec::new(), max_gap_s, time_jump_s, confirm_samples }
    }

    /// New limits (a settings switch), the base and the candidates kept.
    pub fn set_limits(&mut self, max_gap_s: f64, time_jump_s: f64, confirm_samples: usize) {
        self.max_gap_s = max_gap_s;
        self.time_jump_s = time_jump_s;
        self.confirm_samples = confirm_samples;
    }

    /// The newest INS stamp taken (−∞ before the first).
    pub fn newest_s(&self) -> f64 {
        self.newest_s
    }

    /// Whether a stamp is on the base (every stamp is, before the first INS).
    pub fn on_base(&self, stamp_s: f64) -> bool {
        !self.newest_s.is_finite() || (stamp_s <= self.newest_s + self.max_gap_s && stamp_s >= self.newest_s - self.time_jump_s)
    }

    /// Further ahead of the newest INS than a gap the estimator bridges (an aid or precession
    /// stamp off the base).
    pub fn far_ahead(&self, stamp_s: f64) -> bool {
        self.newest_s.is_finite() && stamp_s > self.newest_s + self.max_gap_s
    }

    /// Judge an INS sample (physically valid, already corrected as the output will be).
    pub fn offer(&mut self, ins: InsSample) -> BaseVerdict {
        if self.on_base(ins.t_s) {
            return BaseVerdict::OnBase { outliers: std::mem::take(&mut self.candidates) };
        }
        self.candidates.push(ins);
        let n = self.candidates.len();
        // a new base: consecutive samples, increasing, within the gap of each other
        let consistent = self.candidates.windows(2).all(|w| w[1].t_s > w[0].t_s && w[1].t_s - w[0].t_s <= self.max_gap_s);
        if !consistent {
            return BaseVerdict::Held { outliers: self.candidates.drain(..n - 1).collect() };
        }
        if n >= self.confirm_samples {
            return BaseVerdict::NewBase(std::mem::take(&mut self.candidates));
        }
        BaseVerdict::Held { outliers: Vec::new() }
    }

    /// An INS sample on the base was taken: the base follows it.
    pub fn advance(&mut self, stamp_s: f64) {
        self.newest_s = self.newest_s.max(stamp_s);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ins(t_s: f64) -> InsSample {
        crate::measure::test_ins(t_s)
    }

    fn started() -> TimeBase {
        let mut b = TimeBase::new(300.0, 10.0, 3);
        assert_eq!(b.offer(ins(100.0)), BaseVerdict::OnBase { outliers: vec![] });
        b.advance(100.0);
        b
    }

    #[test]
    fn consecutive_samples_off_the_base_confirm_a_new_one() {
        let mut b = started();
        assert_eq!(b.offer(ins(5000.0)), BaseVerdict::Held { outliers: vec![] });
        assert_eq!(b.offer(ins(5000.1)), BaseVerdict::Held { outliers: vec![] });
        assert_eq!(b.offer(ins(5000.2)), BaseVerdict::NewBase(vec![ins(5000.0), ins(5000.1), ins(5000.2)]));
    }

    #[test]
    fn the_old_base_resuming_shows_the_held_samples_to_be_outliers() {
        let mut b = started();
        b.offer(ins(5000.0));
        b.offer(ins(5000.1));
        assert_eq!(b.offer(ins(100.1)), BaseVerdict::OnBase { outliers: vec![ins(5000.0), ins(5000.1)] });
    }

    #[test]
    fn held_samples_that_disagree_are_dropped_but_the_newest() {
        let mut b = started();
        b.offer(ins(5000.0));
        assert_eq!(b.offer(ins(-9000.0)), BaseVerdict::Held { outliers: vec![ins(5000.0)] });
    }

    #[test]
    fn a_late_sample_within_the_jump_is_on_the_base_and_far_ahead_is_judged_against_the_gap() {
        let b = started();
        assert!(b.on_base(95.0) && !b.on_base(89.0) && b.on_base(400.0) && !b.on_base(400.1));
        assert!(b.far_ahead(400.1) && !b.far_ahead(400.0));
        assert!(TimeBase::new(1.0, 1.0, 1).on_base(1e9) && !TimeBase::new(1.0, 1.0, 1).far_ahead(1e9));
    }
}
