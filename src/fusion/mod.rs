//! The synchronous per-message pipeline shared by the ROS node and `navc replay`: what is tested
//! offline is what flies.
//!
//! **Inputs** ([`Input`]) are INS solutions and aiding samples, each with its measurement stamp.
//! **Aiding sources** ([`crate::aid`]) validate, form and gate their own measurements of the
//! `platform11` error state and keep their own status. Every input gets a typed [`Verdict`].
//!
//! **Delayed fusion horizon** (after PX4 EKF2): the estimator runs `max_latency_s` behind the
//! newest INS stamp. Inputs wait in a stamp-ordered buffer ([`buffer`]) until they fall behind the
//! horizon, so an aid that arrives up to `max_latency_s` after its stamp is fused at its own
//! stamp, with the INS solution interpolated to that stamp. Every INS sample still yields a
//! corrected output on arrival ([`output`]).
//!
//! **Time faults** ([`timebase`]): INS stamps define the time base; a confirmed new base restarts
//! the estimator ([`Output::Reset`]); off-base samples that the old base outlives are outliers.
//! Exact duplicates are taken once; INS samples outside the physical bounds of
//! [`crate::measure::ins_bounds`] never reach the estimator or an output.
//!
//! **Mode** ([`mode`]) follows which aids were *fused* within `aid_timeout_s`, then the precession
//! angles ([`precession`]) for the autonomous mode; without aids the estimate is propagated once
//! per `predict_period_s`, and the outage forecaster ([`bridging`]) corrects the output. The
//! compensation of the nonlinear drift ([`compensation`]) corrects the INS or feeds the model.
//!
//! Layout: this file owns the parts and routes inputs between them (`angles` routes the
//! precession angles); [`admin`] holds the settings switch, the restart, and what is read off
//! the state (outputs, views).

pub mod admin;
mod angles;
pub mod bridging;
pub mod buffer;
pub mod compensation;
pub mod config;
pub mod mode;
pub mod output;
pub mod precession;
pub mod timebase;
mod types;

pub use crate::measure::Input;
pub use config::{AutonomousConfig, CompensationConfig, DissConfig, GnssFixConfig, GnssVelocityConfig, PipelineConfig, PipelineError};
pub use mode::{Mode, ModeReason, Unaided};
pub use types::{CorrectedNav, Counters, ErrorEstimate, InputKind, Level, Outcome, Output, Step, Verdict};

use crate::aid::{Aid, AidId, AidSample, EstimatorSetup, Rejection, SampleError, SharedEstimate, W};
use crate::measure::InsSample;
use crate::model::{FlightConditions, Platform11};
use bridging::Bridge;
use buffer::{Buffered, ObsBuffer};
use compensation::Compensator;
use mode::{ModeInputs, ModeMachine};
use nalgebra::{SMatrix, SVector};
use output::OutputPredictor;
use precession::PrecessionFeed;
use std::collections::VecDeque;
use timebase::{BaseVerdict, TimeBase};

/// Stamps this close are one instant when the pipeline decides *when* something happens (the
/// buffer's order, the horizon's release, an aid at an INS stamp and the INS pair it is
/// interpolated between, the predict and fuse periods, the mode's timeouts).
/// Why: the node gets stamps as builtin_interfaces/Time (whole nanoseconds) and a replay gets the
/// log's float seconds, so the same instant differs in the last bits (4.15 against
/// 4.149999999999993), and an exact comparison would flip ties between them. 1 µs is far below
/// any sensor period and above the rounding of either (one ulp is 0.24 µs at epoch times).
pub const STAMP_TOL_S: f64 = 1e-6;

/// The model's flight conditions at an INS sample, about the trajectory the estimate `x` says is
/// the true one (the INS less its estimated latitude and velocity errors).
///
/// Why not the INS as it stands: the error model is linear in the errors only about the true
/// trajectory; taken about the INS's own latitude and velocity, its coefficients (transport and
/// Earth rates, 1/cos φ) are off by the INS errors themselves, a second-order error. It is
/// invisible while the INS is aided (cm/s), but an INS left free for an hour is metres per second
/// and kilometres off: then the longitude integration drifts tens of metres from the truth within
/// a σ of 4 m, and on the precession angles alone the filter reads a signature of the azimuth
/// into that error (issue 21, docs/autonomous.md, "Over draws").
pub(crate) fn conditions(
    ins: &InsSample,
    x: &SVector<f64, { crate::model::platform::PLATFORM11_STATES }>,
    model: &Platform11,
) -> FlightConditions {
    use crate::model::platform::{DLAT, DVX, DVY};
    let (lat, ve, vn) = (ins.lat_rad - x[DLAT], ins.vel_enu_mps[0] - x[DVX], ins.vel_enu_mps[1] - x[DVY]);
    let mut c = FlightConditions::level(lat, ve, vn, model.earth_radius_m());
    c.accel_east_mps2 = ins.specific_force_enu_mps2[0];
    c.accel_north_mps2 = ins.specific_force_enu_mps2[1];
    c
}

/// The pipeline.
pub struct Pipeline {
    cfg: PipelineConfig,
    setup: EstimatorSetup,
    shared: SharedEstimate,
    /// In [`AidId::ALL`] order.
    aids: Vec<Box<dyn Aid>>,
    /// The source whose noise model predicts between updates (the last one that fused).
    predictor: AidId,
    buffer: ObsBuffer,
    base: TimeBase,
    output: OutputPredictor,
    mode: ModeMachine,
    feed: PrecessionFeed,
    compensator: Compensator,
    bridge: Bridge,
    /// The last released INS sample (the INS at the horizon).
    prev_ins: Option<InsSample>,
    /// Released aids waiting for the INS sample after their stamp.
    pending: VecDeque<AidSample>,
    anchored: bool,
    counters: Counters,
    warned_late: [bool; AidId::ALL.len()],
    q: SMatrix<f64, W, W>,
}

impl Pipeline {
    /// Offer one input; returns the outputs that became ready and the verdicts reached.
    pub fn push(&mut self, input: Input) -> Step {
        let mut out = Step::default();
        self.push_into(input, &mut out);
        out
    }

    /// [`Pipeline::push`] appending to `out` (a caller that reuses one `Step` allocates nothing
    /// per input).
    pub fn push_into(&mut self, input: Input, out: &mut Step) {
        match self.at_measurement_time(input) {
            Input::Ins(ins) => {
                self.push_ins(ins, out);
                self.release_precession(out, false);
            }
            Input::Precession(p) => self.push_precession(p, out),
            aid => {
                if let Some(s) = AidSample::from_input(aid) {
                    self.push_aid(s, out);
                }
            }
        }
    }

    /// The input with its source's known latency (`<source>.delay_s`) taken off its stamp: the
    /// time it was measured, which is what every later step (the lead check, the buffer, the
    /// fusion) works with.
    fn at_measurement_time(&self, input: Input) -> Input {
        let d = |id: AidId| self.cfg.delay_s(id);
        match input {
            Input::GnssVelocity(mut g) if d(AidId::GnssVelocity) != 0.0 => {
                g.stamp_s -= d(AidId::GnssVelocity);
                Input::GnssVelocity(g)
            }
            Input::Diss(mut s) if d(AidId::Diss) != 0.0 => {
                s.stamp_s -= d(AidId::Diss);
                Input::Diss(s)
            }
            Input::GnssFix(mut f) if d(AidId::GnssFix) != 0.0 => {
                f.stamp_s -= d(AidId::GnssFix);
                Input::GnssFix(f)
            }
            Input::Precession(mut p) if d(AidId::Precession) != 0.0 => {
                p.t_s -= d(AidId::Precession);
                Input::Precession(p)
            }
            other => other,
        }
    }

    /// `ClockAhead` when `stamp_s` leads the newest INS stamp by more than `max_lead_s` (never
    /// before the first INS: there is no time base to lead).
    fn clock_ahead(&self, stamp_s: f64) -> Option<Rejection> {
        let (newest, max_lead_s) = (self.base.newest_s(), self.cfg.max_lead_s);
        let lead_s = stamp_s - newest;
        (newest.is_finite() && lead_s > max_lead_s + STAMP_TOL_S).then_some(Rejection::ClockAhead { lead_s, max_lead_s })
    }

    /// A sample stamped ahead of the INS time base: held out before the buffer or the formation
    /// remember its stamp (so the honest samples that follow are no duplicates of it), counted,
    /// and said once per run of them.
    fn hold_out_ahead(&mut self, out: &mut Step, id: AidId, stamp_s: f64, why: Rejection) {
        let starts = self.aids[id.index()].status().clock_ahead_run == 0;
        let newest = self.base.newest_s();
        self.refuse(out, id, stamp_s, why);
        if starts {
            let text = format!(
                "{id}: sample stamped {:.3} s ahead of the INS time base ({stamp_s:.3} s, newest INS {newest:.3} s; filter.max_lead_s = {} s): its clock runs ahead of the INS's; its samples are held out until their stamps are back on the INS time base",
                stamp_s - newest,
                self.cfg.max_lead_s
            );
            out.outputs.push(Output::Notice { t_s: stamp_s, level: Level::Warn, text });
        }
    }

    /// A sample of source `id` arrived within `max_lead_s` of the INS: a run of samples held out
    /// as clock-ahead, if any, is over (said once).
    fn on_time(&mut self, id: AidId, stamp_s: f64, out: &mut Step) {
        let run = self.aids[id.index()].status().clock_ahead_run;
        if run > 0 {
            self.aids[id.index()].on_time();
            let text = format!("{id}: stamps back on the INS time base ({run} samples held out as stamped ahead of it)");
            out.outputs.push(Output::Notice { t_s: stamp_s, level: Level::Info, text });
        }
    }

    /// Process everything still buffered (end of a replay).
    pub fn flush(&mut self) -> Step {
        let mut out = Step::default();
        // the end of the stream: no INS will reach the held precession angles, take them as they are
        self.release_precession(&mut out, true);
        while let Some(b) = self.buffer.pop_any() {
            self.process(b, &mut out);
        }
        out
    }

    fn judge(&mut self, out: &mut Step, input: InputKind, t_s: f64, outcome: Outcome) {
        self.counters.count(&outcome);
        out.verdicts.push(Verdict { input, t_s, outcome });
    }

    /// An aid sample refused before its source's estimator: the source records why, and the
    /// verdict follows from it (a stamp far ahead of the INS is a time outlier).
    fn refuse(&mut self, out: &mut Step, id: AidId, t_s: f64, why: Rejection) {
        let outcome = match &why {
            Rejection::Invalid(SampleError::FarAhead { .. }) => Outcome::TimeOutlier,
            Rejection::Invalid(e) => Outcome::Invalid(e.clone()),
            Rejection::Late => Outcome::Late,
            Rejection::Duplicate => Outcome::Duplicate,
            Rejection::Disabled => Outcome::Disabled,
            Rejection::ClockAhead { .. } => Outcome::ClockAhead,
            refused => Outcome::Refused(refused.clone()),
        };
        self.aids[id.index()].refuse(why, t_s);
        self.judge(out, InputKind::of_aid(id), t_s, outcome);
    }

    fn push_ins(&mut self, ins: InsSample, out: &mut Step) {
        if let Err(e) = ins.check() {
            self.judge(out, InputKind::Ins, ins.t_s, Outcome::Invalid(SampleError::Ins(e.clone())));
            if self.counters.rejected_input.is_power_of_two() {
                let text = format!("INS sample refused: {} {} ({} so far)", e.field, e.why, self.counters.rejected_input);
                out.outputs.push(Output::Notice { t_s: ins.t_s, level: Level::Warn, text });
            }
            return;
        }
        // the compact compensation corrects the INS before anything else sees it
        let response = self.compensator.applies_to_output().then(|| {
            let cond = conditions(&ins, &self.shared.estimate.x, &self.shared.model);
            self.compensator.response_from_horizon(ins.t_s, self.cfg.max_latency_s, &cond, &self.shared.model)
        });
        let ins = match response.flatten() {
            Some(r) => output::remove_errors(&ins, &r),
            None => ins,
        };
        match self.base.offer(ins) {
            BaseVerdict::OnBase { outliers } => self.drop_outliers(outliers, ins.t_s, out),
            BaseVerdict::Held { outliers } => {
                for o in outliers {
                    self.judge(out, InputKind::Ins, o.t_s, Outcome::TimeOutlier);
                }
                return self.judge(out, InputKind::Ins, ins.t_s, Outcome::Held);
            }
            BaseVerdict::NewBase(held) => return self.restart_on(held, out),
        }
        self.take_ins(ins, out);
    }

    /// Held INS samples the time base outlived: outliers, dropped with a notice.
    fn drop_outliers(&mut self, outliers: Vec<InsSample>, t_s: f64, out: &mut Step) {
        let Some(first) = outliers.first().map(|o| o.t_s) else { return };
        let n = outliers.len();
        for o in &outliers {
            self.judge(out, InputKind::Ins, o.t_s, Outcome::TimeOutlier);
        }
        let base = self.base.newest_s();
        let text = format!("dropped {n} INS sample(s) stamped off the time base (first {first:.3} s, base {base:.3} s): outliers");
        out.outputs.push(Output::Notice { t_s, level: Level::Warn, text });
    }

    /// A confirmed new time base: the estimator restarts on it and the held samples replay.
    fn restart_on(&mut self, held: Vec<InsSample>, out: &mut Step) {
        let (first, newest) = (held[0].t_s, self.base.newest_s());
        let reason = format!(
            "INS time base changed: {} samples from {first:.3} s after {newest:.3} s (jump {:+.3} s): estimator restarted",
            held.len(),
            first - newest
        );
        if self.restart(out).is_err() {
            // (cannot happen with settings that built this pipeline) not replayed: they would
            // confirm the same base again
            return held.iter().for_each(|h| self.judge(out, InputKind::Ins, h.t_s, Outcome::TimeOutlier));
        }
        self.counters.resets += 1;
        out.outputs.push(Output::Reset { t_s: first, reason });
        for h in held {
            self.push_ins(h, out);
        }
    }

    /// An INS sample on the base: buffered and corrected (or, too late, corrected only).
    fn take_ins(&mut self, ins: InsSample, out: &mut Step) {
        let stamp = ins.t_s;
        if !self.buffer.first_ins_at(stamp) {
            return self.judge(out, InputKind::Ins, stamp, Outcome::Duplicate);
        }
        if self.buffer.is_late(stamp) {
            self.judge(out, InputKind::Ins, stamp, Outcome::Late);
            // too late for the estimator, not for the user: corrected with the estimate as it stands
            return out.outputs.push(Output::Corrected(self.correct(&ins)));
        }
        self.judge(out, InputKind::Ins, stamp, Outcome::Accepted);
        self.buffer.push(Buffered::Ins(ins));
        self.output.push(ins);
        self.base.advance(stamp);
        self.release(out);
        self.output.set_newest_state(&self.shared.estimate.x);
        self.output.release_to(self.buffer.released_s());
        self.compensator.forget_before(self.buffer.released_s() - 1.0);
        out.outputs.push(Output::Corrected(self.correct(&ins)));
    }

    fn push_aid(&mut self, s: AidSample, out: &mut Step) {
        let (id, stamp) = (s.id(), s.stamp_s());
        let kind = InputKind::of_aid(id);
        if !stamp.is_finite() {
            return self.refuse(out, id, stamp, Rejection::Invalid(SampleError::StampNotFinite));
        }
        if !self.aids[id.index()].status().enabled {
            return self.refuse(out, id, stamp, Rejection::Disabled);
        }
        if let Err(why) = self.aids[id.index()].check(&s) {
            return self.refuse(out, id, stamp, Rejection::Invalid(why));
        }
        if self.base.far_ahead(stamp) {
            let why = SampleError::FarAhead { stamp_s: stamp, ins_s: self.base.newest_s() };
            return self.refuse(out, id, stamp, Rejection::Invalid(why));
        }
        if let Some(why) = self.clock_ahead(stamp) {
            return self.hold_out_ahead(out, id, stamp, why);
        }
        self.on_time(id, stamp, out);
        if self.buffer.is_late(stamp) {
            self.refuse(out, id, stamp, Rejection::Late);
            return self.warn_late_once(id, stamp, out);
        }
        if !self.buffer.first_aid_at(id, stamp) {
            return self.refuse(out, id, stamp, Rejection::Duplicate);
        }
        self.judge(out, kind, stamp, Outcome::Accepted);
        self.buffer.push(Buffered::Aid(s));
        // no INS for a long while: shed the oldest queued input rather than grow without bound
        if let Some(shed) = self.buffer.shed() {
            self.judge(out, shed.kind(), shed.stamp_s(), Outcome::Late);
        }
    }

    fn warn_late_once(&mut self, id: AidId, stamp: f64, out: &mut Step) {
        let released = self.buffer.released_s();
        if self.warned_late[id.index()] || stamp < released - self.cfg.time_jump_s {
            return;
        }
        self.warned_late[id.index()] = true;
        let text = format!(
            "{id}: a sample arrived {:.3} s after the fusion horizon (max_latency_s = {} s) and was dropped; raise filter.max_latency_s if the receiver is this slow",
            released - stamp,
            self.cfg.max_latency_s
        );
        out.outputs.push(Output::Notice { t_s: stamp, level: Level::Warn, text });
    }

    /// Process what fell behind the horizon. The INS stream drives it: aids wait for the INS
    /// sample after them anyway, and a stalled INS stream must delay the aids, not make the INS
    /// samples late when they arrive.
    fn release(&mut self, out: &mut Step) {
        while let Some(b) = self.buffer.pop_ready(self.base.newest_s() - self.cfg.max_latency_s) {
            self.process(b, out);
        }
    }

    fn process(&mut self, b: Buffered, out: &mut Step) {
        match b {
            Buffered::Ins(ins) => {
                if !self.anchored {
                    // the estimator's clock starts at the first INS stamp, whatever the time base
                    self.shared.estimate.t_s = ins.t_s;
                    self.anchored = true;
                    self.mode.start(ins.t_s);
                }
                self.on_ins(ins, out);
            }
            // before the first INS: nothing to measure against
            Buffered::Aid(s) if !self.anchored => self.refuse(out, s.id(), s.stamp_s(), Rejection::Late),
            Buffered::Aid(s) => self.pending.push_back(s),
        }
    }

    fn on_ins(&mut self, ins: InsSample, out: &mut Step) {
        // aids stamped up to this INS sample: interpolate the INS between the previous and this one
        while self.pending.front().is_some_and(|a| a.stamp_s() <= ins.t_s + STAMP_TOL_S) {
            let s = self.pending.pop_front().expect("front");
            let t = s.stamp_s();
            let at = match &self.prev_ins {
                // (an aid on the previous INS's instant, written a few ulps before it, is at it)
                Some(p) if p.t_s < ins.t_s && t >= p.t_s - STAMP_TOL_S => p.interpolate(&ins, t),
                _ => InsSample { t_s: t, ..ins },
            };
            self.fuse(s, &at, out);
        }
        self.set_mode(ins.t_s, out);
        self.bridge.on_ins(
            self.mode.mode(),
            &self.shared.estimate,
            self.prev_ins.as_ref(),
            &ins,
            &self.shared.model,
            self.cfg.discretisation,
        );
        let unaided = matches!(self.mode.mode(), Mode::InsOnly | Mode::Autonomous);
        if unaided && ins.t_s - self.shared.estimate.t_s >= self.cfg.predict_period_s - STAMP_TOL_S {
            let cond = conditions(&ins, &self.shared.estimate.x, &self.shared.model);
            self.apply_known_input(ins.t_s, &cond);
            if let Err(e) = self.aids[self.predictor.index()].predict(&mut self.shared, ins.t_s, &cond) {
                // the prediction to this INS sample's stamp: its verdict
                self.judge(out, InputKind::Ins, ins.t_s, Outcome::Refused(Rejection::Refused(e)));
            }
        }
        self.prev_ins = Some(ins);
    }

    fn fuse(&mut self, s: AidSample, at: &InsSample, out: &mut Step) {
        if let AidSample::GnssVelocity(g) = &s {
            // GNSS velocity feeds the overload-driven windows of every estimator
            if g.vel_enu_mps.iter().all(|v| v.is_finite()) {
                self.aids.iter_mut().for_each(|a| a.observe_velocity(g.stamp_s, g.vel_enu_mps));
            }
        }
        // two aids with one stamp: the second is applied 1 µs later (the model barely moves)
        let now = self.shared.estimate.t_s;
        let t = if at.t_s <= now { now + 1e-6 } else { at.t_s };
        let cond = conditions(at, &self.shared.estimate.x, &self.shared.model);
        self.apply_known_input(t, &cond);
        let id = s.id();
        match self.aids[id.index()].fuse(&mut self.shared, &s, at, t, &cond) {
            Ok(report) => {
                if report.fused {
                    self.counters.fused += 1;
                    self.predictor = id;
                } else if report.gated {
                    self.counters.gated += 1;
                }
                self.set_mode(at.t_s, out);
                out.outputs.push(Output::Estimate(self.error_estimate(t, id, report)));
            }
            Err(why @ (Rejection::Refused(_) | Rejection::Implausible(_) | Rejection::Invalid(_))) => {
                if let Rejection::Implausible(i) = &why {
                    if self.mode.abandon(i) {
                        let text = format!("autonomous mode abandoned (back to the hand-over estimate, propagated): {i}");
                        out.outputs.push(Output::Notice { t_s: t, level: Level::Warn, text });
                        self.set_mode(at.t_s, out);
                    }
                }
                let outcome = match why {
                    Rejection::Invalid(w) => Outcome::Invalid(w),
                    refused => Outcome::Refused(refused),
                };
                self.judge(out, InputKind::of_aid(id), s.stamp_s(), outcome);
            }
            Err(_) => {}
        }
    }

    fn set_mode(&mut self, t: f64, out: &mut Step) {
        let last = |id: AidId| {
            let st = self.aids[id.index()].status();
            if st.enabled {
                st.last_fused_s
            } else {
                f64::NEG_INFINITY
            }
        };
        let (good, refused) = self.feed.health_at(t);
        let inputs = ModeInputs {
            last_gnss_s: last(AidId::GnssVelocity),
            last_diss_s: last(AidId::Diss),
            aid_timeout_s: self.cfg.aid_timeout_s,
            autonomous: &self.cfg.autonomous,
            autonomous_enabled: self.aids[AidId::Precession.index()].status().enabled,
            precession_good_s: good,
            precession_refused: refused,
        };
        let Some(change) = self.mode.decide(t, &inputs) else { return };
        let auto = change.mode == Mode::Autonomous;
        self.aids[AidId::Precession.index()].set_active(auto);
        if auto {
            self.predictor = AidId::Precession;
        } else if self.predictor == AidId::Precession {
            self.predictor = AidId::GnssVelocity;
        }
        out.outputs.push(Output::Mode { t_s: change.t_s, mode: change.mode, reason: change.reason });
    }

    /// `filter_input` compensation: the known drift's effect over the estimator step to `t`.
    fn apply_known_input(&mut self, t: f64, cond: &FlightConditions) {
        if let Some(d) = self.compensator.before_filter_step(self.shared.estimate.t_s, t, cond, &self.shared.model) {
            self.shared.estimate.x -= d;
        }
    }
}

#[cfg(test)]
mod tests;
