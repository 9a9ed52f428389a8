//! The precession feed: the gyros' precession angles held until the INS reaches their stamps,
//! formed online into platform angles (and the compensation's drift), decimated to one sample
//! per `fuse_period_s` for the autonomous source, and their health as of any stamp for the mode.

use super::{Level, Output, STAMP_TOL_S};
use crate::aid::precession::{Approximation, AutonomousConfig, PlatformAngleSample};
use crate::measure::precession::{FormationConfig, FormationError, Formed, Reconstructor};
use crate::measure::PrecessionSample;
use crate::model::platform::{ALPHA, PLATFORM11_STATES as N};
use nalgebra::SVector;
use std::collections::VecDeque;

/// Health stamps kept at most (the horizon prunes them long before, at any rate).
const MAX_HEALTH: usize = 4096;
/// Samples held ahead of the INS at most (≈ 10 s of 400 Hz pick-offs; the INS has stopped if
/// they pile up further).
pub const MAX_HELD: usize = 4096;

/// What the formation made of one precession sample.
pub enum Taken {
    /// The same stamp as the previous sample.
    Duplicate,
    /// Refused by the formation (why), with a notice at the start of a run of refusals.
    Refused { why: FormationError, notice: Option<Output> },
    /// Formed; `settled` once the differentiator has settled. A notice when the angles are usable
    /// again after a run of refusals.
    Formed { formed: Formed, settled: bool, notice: Option<Output> },
}

pub struct PrecessionFeed {
    /// Online formation of the platform angles (arrival order).
    recon: Reconstructor,
    /// Samples stamped ahead of the newest INS, in arrival order, until the INS reaches them: the
    /// formation and the compensation then take each with the INS conditions of its own time,
    /// exactly as in stamp (log) order, so pick-offs that arrive before the INS of the same time
    /// (another topic, another device) do not change the output.
    held: VecDeque<PrecessionSample>,
    /// Stamps of settled formed samples and of refusals (arrival ≈ stamp order), so the mode is
    /// judged on the precession angles as of the horizon's stamp; the newest good one pruned.
    good: VecDeque<f64>,
    good_before: f64,
    bad: VecDeque<(f64, String)>,
    /// The current run of refusals (since, why), and the stamp of the last notice.
    error: Option<(f64, String)>,
    notice_s: f64,
    /// The next stamp a formed sample goes to the autonomous source.
    next_angles_s: f64,
    /// The newest stamp of the samples taken on arrival (not held out as stamped ahead): the
    /// course of the stream a new sample is judged against (−∞ before the first).
    course_s: f64,
}

impl PrecessionFeed {
    pub fn new(formation: FormationConfig) -> Self {
        PrecessionFeed {
            recon: Reconstructor::new(formation),
            held: VecDeque::new(),
            good: VecDeque::new(),
            good_before: f64::NEG_INFINITY,
            bad: VecDeque::new(),
            error: None,
            notice_s: f64::NEG_INFINITY,
            next_angles_s: f64::NEG_INFINITY,
            course_s: f64::NEG_INFINITY,
        }
    }

    /// Whether a sample stamped `t_s` jumps ahead of the stream's course by more than `bound_s`
    /// (a pick-off stream that runs ahead of the INS by itself — a device with less latency —
    /// follows its course; one sample stamped in the future leaves it). Never for the first.
    pub fn leaves_course(&self, t_s: f64, bound_s: f64) -> bool {
        self.course_s.is_finite() && t_s > self.course_s + bound_s + STAMP_TOL_S
    }

    /// A sample taken on arrival: the course follows it.
    pub fn follow_course(&mut self, t_s: f64) {
        self.course_s = self.course_s.max(t_s);
    }

    /// New formation settings: the formation starts over.
    pub fn restart_formation(&mut self, formation: FormationConfig) {
        self.recon = Reconstructor::new(formation);
    }

    pub fn formation(&self) -> &Reconstructor {
        &self.recon
    }

    /// Hold a sample (arrival order is kept: a sample never overtakes another).
    pub fn hold(&mut self, p: PrecessionSample) {
        self.held.push_back(p);
    }

    pub fn held(&self) -> usize {
        self.held.len()
    }

    /// Take every held sample out (a new time base: they never reach the estimator).
    pub fn drop_held(&mut self) -> Vec<PrecessionSample> {
        self.held.drain(..).collect()
    }

    /// The oldest held sample if it is due: the INS has reached it, or it cannot wait
    /// (`waits` false), or the hold is full, or `all` (the end of the stream).
    pub fn next_due(&mut self, all: bool, waits: impl Fn(&PrecessionSample) -> bool) -> Option<PrecessionSample> {
        let p = *self.held.front()?;
        if !all && waits(&p) && self.held.len() <= MAX_HELD {
            return None;
        }
        self.held.pop_front()
    }

    /// Health stamps held (good, refused): bounded memory.
    pub fn health_len(&self) -> (usize, usize) {
        (self.good.len(), self.bad.len())
    }

    /// The precession angles as of stamp `t` (the fusion horizon), not as of their arrival: the
    /// newest settled sample stamped ≤ t, and the newest refusal after it (why).
    pub fn health_at(&self, t: f64) -> (f64, Option<&str>) {
        let k = self.good.partition_point(|s| *s <= t + STAMP_TOL_S);
        // (a pruned stamp newer than t — pruned by the cap while no INS moved the horizon — says
        // nothing about t)
        let good = if k > 0 {
            self.good[k - 1]
        } else if self.good_before <= t + STAMP_TOL_S {
            self.good_before
        } else {
            f64::NEG_INFINITY
        };
        let j = self.bad.partition_point(|b| b.0 <= t + STAMP_TOL_S);
        let bad = if j > 0 { Some(&self.bad[j - 1]).filter(|b| b.0 > good) } else { None };
        (good, bad.map(|b| b.1.as_str()))
    }

    /// Forget health older than the horizon needs (keeping the newest of each).
    fn prune(&mut self, released_s: f64, stale_s: f64) {
        let keep_from = released_s - stale_s - 1.0;
        // bounded too, for a precession stream with no INS to move the horizon
        while self.good.len() > 1 && (self.good[1] < keep_from || self.good.len() > MAX_HEALTH) {
            self.good_before = self.good.pop_front().unwrap_or(self.good_before);
        }
        while self.bad.len() > 1 && (self.bad[1].0 < keep_from || self.bad.len() > MAX_HEALTH) {
            self.bad.pop_front();
        }
    }

    /// Form one sample (the INS has reached it, or it is taken as it stands).
    pub fn form(&mut self, p: &PrecessionSample, released_s: f64, cfg: &AutonomousConfig) -> Taken {
        match self.recon.push(p.t_s, p.angles_rad) {
            Err(FormationError::NotIncreasing { t_s, previous_s }) if t_s == previous_s => Taken::Duplicate,
            Err(e) => {
                let why = e.to_string();
                let error = e;
                let mut notice = None;
                // one notice per run of refusals, at most one per 10 s
                if self.error.is_none() && !(p.t_s - self.notice_s < 10.0) {
                    self.notice_s = p.t_s;
                    notice = Some(Output::Notice { t_s: p.t_s, level: Level::Warn, text: format!("precession angles refused: {why}") });
                }
                let since = self.error.as_ref().map_or(p.t_s, |e| e.0);
                self.error = Some((since, why.clone()));
                if p.t_s.is_finite() {
                    self.bad.push_back((p.t_s, why.clone()));
                }
                self.prune(released_s, cfg.stale_s);
                Taken::Refused { why: error, notice }
            }
            Ok(f) => {
                let notice = self.error.take().filter(|e| f.t_s - e.0 >= cfg.stale_s - STAMP_TOL_S).map(|(since, _)| Output::Notice {
                    t_s: f.t_s,
                    level: Level::Info,
                    text: format!("precession angles usable again (refused from {since:.3} s)"),
                });
                // the differentiator settles in ≈ 3/ω_c
                let settle = 3.0 / (2.0 * std::f64::consts::PI * cfg.formation.bandwidth_hz);
                let settled = f.age_s >= settle;
                if settled {
                    self.good.push_back(f.t_s);
                    self.prune(released_s, cfg.stale_s);
                }
                Taken::Formed { formed: f, settled, notice }
            }
        }
    }

    /// The autonomous source's sample from a settled formed one, one per `fuse_period_s`;
    /// `forced` is the compensation's response the estimator does not see (`apply: output`).
    pub fn angle_sample(&mut self, f: &Formed, cfg: &AutonomousConfig, forced: Option<&SVector<f64, N>>) -> Option<PlatformAngleSample> {
        if f.t_s < self.next_angles_s {
            return None;
        }
        self.next_angles_s = f.t_s + cfg.fuse_period_s - STAMP_TOL_S;
        let mut z = match cfg.approximation {
            Approximation::First => f.first_rad,
            Approximation::Second => f.second_rad,
        };
        if let Some(r) = forced {
            // the estimator sees the compensated INS: its angles lack the forced part
            for (k, zk) in z.iter_mut().enumerate() {
                *zk -= r[ALPHA + k];
            }
        }
        // stamped at the time the formed angles are of (the differentiator's delay)
        Some(PlatformAngleSample { t_s: f.t_s - f.delay_s, angles_rad: z, std_rad: cfg.angle_std_rad, epoch: self.recon.restarts })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(t_s: f64, a: f64) -> PrecessionSample {
        PrecessionSample { t_s, angles_rad: [a, -a, 0.5 * a] }
    }

    /// A feed that has formed 4 s of clean 100 Hz angles.
    fn fed(cfg: &AutonomousConfig) -> (PrecessionFeed, Vec<PlatformAngleSample>) {
        let mut feed = PrecessionFeed::new(cfg.formation);
        let mut out = Vec::new();
        for k in 0..400 {
            let t = k as f64 * 0.01;
            if let Taken::Formed { formed, settled: true, .. } = feed.form(&sample(t, 1e-6 * t), t, cfg) {
                out.extend(feed.angle_sample(&formed, cfg, None));
            }
        }
        (feed, out)
    }

    #[test]
    fn settled_samples_go_to_the_source_once_per_fuse_period() {
        let cfg = AutonomousConfig::default();
        let (feed, out) = fed(&cfg);
        assert!((2..=4).contains(&out.len()), "{}", out.len());
        assert!(out.windows(2).all(|w| w[1].t_s - w[0].t_s > cfg.fuse_period_s - 0.02));
        let (good, bad) = feed.health_at(3.99);
        assert!(good > 3.9 && bad.is_none());
    }

    #[test]
    fn a_repeated_stamp_is_a_duplicate_and_a_refusal_is_the_health_after_the_last_good_sample() {
        let cfg = AutonomousConfig::default();
        let (mut feed, _) = fed(&cfg);
        assert!(matches!(feed.form(&sample(3.99, 0.0), 3.99, &cfg), Taken::Duplicate));
        let Taken::Refused { notice, .. } = feed.form(&sample(4.0, f64::NAN), 4.0, &cfg) else { panic!("NaN formed") };
        assert!(notice.is_some(), "the first refusal of a run is announced");
        let (good, bad) = feed.health_at(4.0);
        assert!(good < 4.0 && bad.is_some());
        assert!(feed.health_at(3.995).1.is_none(), "as of an earlier stamp the refusal had not happened");
    }

    #[test]
    fn held_samples_wait_for_the_ins_in_arrival_order_up_to_the_cap() {
        let mut feed = PrecessionFeed::new(FormationConfig::default());
        feed.hold(sample(2.0, 0.0));
        feed.hold(sample(1.0, 0.0));
        assert!(feed.next_due(false, |p| p.t_s > 1.5).is_none(), "the first waits, so the second does too");
        assert_eq!(feed.next_due(false, |p| p.t_s > 2.5).map(|p| p.t_s), Some(2.0));
        assert_eq!(feed.next_due(true, |_| true).map(|p| p.t_s), Some(1.0));
        for k in 0..=MAX_HELD {
            feed.hold(sample(k as f64, 0.0));
        }
        assert!(feed.next_due(false, |_| true).is_some(), "beyond the cap the oldest is taken as it stands");
    }
}
