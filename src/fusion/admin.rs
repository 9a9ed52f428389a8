//! Building the pipeline, switching its settings while running, restarting it on a new time
//! base, and what is read off its state: the corrected navigation and error estimate outputs,
//! and the views its callers (node diagnostics, replay summary, tests) use.

use super::bridging::Bridge;
use super::buffer::ObsBuffer;
use super::compensation::{Apply, Compensator};
use super::config::{AutonomousConfig, DissConfig, GnssFixConfig, GnssVelocityConfig};
use super::mode::{ModeMachine, ModeReason};
use super::output::{self, OutputPredictor, Propagation};
use super::precession::PrecessionFeed;
use super::timebase::TimeBase;
use super::{
    conditions, CorrectedNav, Counters, ErrorEstimate, InputKind, Level, Mode, Outcome, Output, Pipeline, PipelineConfig, PipelineError,
    Step,
};
use crate::aid::{self, AidId, AidStatus, EstimatorSetup, Rejection, SampleError, SharedEstimate};
use crate::estimate::observability::LiveObservability;
use crate::estimate::Gaussian;
use crate::forecast::{BridgingStatus, Executor, Forecaster, Job};
use crate::measure::precession::Reconstructor;
use crate::measure::InsSample;
use crate::model::platform::PLATFORM11_STATES as N;
use crate::model::ErrorModel;
use nalgebra::{SMatrix, SVector};
use std::collections::VecDeque;

/// The configured prior (zero error, the initial standard deviations) at `t_s`.
fn configured_prior(cfg: &PipelineConfig, t_s: f64) -> Gaussian<N> {
    let sd = cfg.initial_std();
    Gaussian { t_s, x: SVector::zeros(), p: SMatrix::from_diagonal(&SVector::<f64, N>::from_fn(|i, _| sd[i] * sd[i])) }
}

/// The external sources' settings with `enabled` left out (it switches a source, never rebuilds it).
fn external_aids(cfg: &PipelineConfig) -> (GnssVelocityConfig, DissConfig, GnssFixConfig) {
    (
        GnssVelocityConfig { enabled: true, ..cfg.gnss_velocity },
        DissConfig { enabled: true, ..cfg.diss },
        GnssFixConfig { enabled: true, ..cfg.gnss_fix },
    )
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
        let prior = configured_prior(&cfg, 0.0);
        let setup = EstimatorSetup { model, disc: cfg.discretisation, prior: prior.clone(), q: cfg.q(), handover_r: None };
        let aids = aid::build_aids(&cfg.aids(), &cfg.spec(), &cfg.spec_of(cfg.autonomous.estimator), &setup)?;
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
        Ok(Pipeline {
            feed: PrecessionFeed::new(cfg.autonomous.formation),
            compensator: Compensator::new(cfg.compensation, cfg.autonomous.formation.axes),
            bridge: Bridge::new(cfg.bridging.clone(), cfg.outage_bridging),
            base: TimeBase::new(cfg.max_gap_s, cfg.time_jump_s, cfg.time_jump_confirm_samples),
            q: cfg.q(),
            cfg,
            setup,
            shared,
            aids,
            predictor: AidId::GnssVelocity,
            buffer: ObsBuffer::default(),
            output: OutputPredictor::default(),
            mode: ModeMachine::default(),
            prev_ins: None,
            pending: VecDeque::new(),
            anchored: false,
            counters: Counters::default(),
            warned_late: [false; AidId::ALL.len()],
        })
    }

    /// Switch estimator or settings while running. The running estimate (state, covariance,
    /// time) is the pipeline's and stays; a source whose estimator and settings are unchanged is
    /// kept as it is (its estimator's learnt noise, its gate state), and `enabled` alone only
    /// turns a source on or off. A source that needs a new estimator gets one built as at start —
    /// from the configured prior, which the bank sizes its noise grid from (built from the running
    /// covariance, already small, the grid took the INS noise and R for a fraction of themselves
    /// and gated honest samples: issue 23) — and it takes the running estimate over at its first
    /// step; its status and gate memory carry over. On any error the pipeline is left exactly as
    /// it was.
    pub fn reconfigure(&mut self, cfg: PipelineConfig) -> Result<(), PipelineError> {
        cfg.validate()?;
        let model = cfg.model()?;
        // the variance the GNSS velocity innovations showed last (S ≈ R once converged)
        let r_seen = self
            .aid_status(AidId::GnssVelocity)
            .last
            .as_ref()
            .map_or(f64::NAN, |l| l.innovation_var.iter().sum::<f64>() / l.innovation_var.len().max(1) as f64);
        let setup = EstimatorSetup {
            model,
            disc: cfg.discretisation,
            prior: configured_prior(&cfg, self.shared.estimate.t_s),
            q: cfg.q(),
            handover_r: Some(r_seen),
        };
        let same_setup = self.cfg.discretisation == cfg.discretisation
            && self.cfg.q() == cfg.q()
            && self.cfg.drift_markov_per_s == cfg.drift_markov_per_s
            && self.cfg.initial_std() == cfg.initial_std();
        let keep_external = same_setup && self.cfg.spec() == cfg.spec() && external_aids(&self.cfg) == external_aids(&cfg);
        let keep_autonomous = same_setup
            && self.cfg.spec_of(self.cfg.autonomous.estimator) == cfg.spec_of(cfg.autonomous.estimator)
            && AutonomousConfig { enabled: true, ..self.cfg.autonomous } == AutonomousConfig { enabled: true, ..cfg.autonomous };
        let mut aids = if keep_external && keep_autonomous {
            Vec::new()
        } else {
            aid::build_aids(&cfg.aids(), &cfg.spec(), &cfg.spec_of(cfg.autonomous.estimator), &setup)?
        };
        // nothing fails from here on
        let old = std::mem::take(&mut self.aids);
        if aids.is_empty() {
            aids = old;
        } else {
            for (i, (new, old)) in aids.iter_mut().zip(old).enumerate() {
                let keep = if i == AidId::Precession.index() { keep_autonomous } else { keep_external };
                if keep {
                    *new = old;
                } else {
                    new.carry_status(old.status().clone());
                    new.carry_gate(old.gate_memory());
                }
            }
        }
        let enabled = [cfg.gnss_velocity.enabled, cfg.diss.enabled, cfg.gnss_fix.enabled, cfg.autonomous.enabled];
        for (a, on) in aids.iter_mut().zip(enabled) {
            a.set_enabled(on);
        }
        if cfg.observability_window_s != self.cfg.observability_window_s {
            self.shared.live = live_of(&cfg, &cfg.initial_std());
            self.shared.live_t_s = f64::NAN;
        }
        if cfg.autonomous.formation != self.cfg.autonomous.formation {
            self.feed.restart_formation(cfg.autonomous.formation);
        }
        self.hand_over_compensation(&cfg);
        self.bridge.forecaster.set_config(cfg.bridging.clone(), cfg.outage_bridging);
        // new settings: the autonomous mode may be tried again
        self.mode.forgive();
        aids[AidId::Precession.index()].set_active(self.mode.mode() == Mode::Autonomous);
        self.shared.freeze_below_degree = cfg.freeze_below_degree;
        self.shared.accel_std_mps2 = cfg.accel_noise_std_mps2;
        self.shared.initial_var = cfg.initial_std().map(|s| s * s);
        self.shared.disc = cfg.discretisation;
        self.shared.model = model;
        self.base.set_limits(cfg.max_gap_s, cfg.time_jump_s, cfg.time_jump_confirm_samples);
        self.q = cfg.q();
        self.aids = aids;
        self.setup = setup;
        self.cfg = cfg;
        self.counters.reconfigurations += 1;
        Ok(())
    }

    /// Restart the estimate (`~/reset`): the error state from the configured prior at the fusion
    /// horizon, so the corrected output starts over from the INS as it stands, with fresh
    /// estimators (their learnt noise forgotten), a fresh observability degree and outage
    /// forecaster history. The inputs queued within the horizon, the time base, the modes and
    /// every count stay: nothing received is lost. Counted (`requested_resets`) and announced by
    /// an INFO notice that says what was reset.
    pub fn reset_estimate(&mut self) -> Result<Step, PipelineError> {
        let t = self.shared.estimate.t_s;
        let prior = configured_prior(&self.cfg, t);
        let setup = EstimatorSetup { prior: prior.clone(), handover_r: None, ..self.setup.clone() };
        let mut aids = aid::build_aids(&self.cfg.aids(), &self.cfg.spec(), &self.cfg.spec_of(self.cfg.autonomous.estimator), &setup)?;
        for (new, old) in aids.iter_mut().zip(&self.aids) {
            new.carry_status(old.status().clone());
        }
        aids[AidId::Precession.index()].set_active(self.mode.mode() == Mode::Autonomous);
        if self.predictor == AidId::Precession && self.mode.mode() != Mode::Autonomous {
            self.predictor = AidId::GnssVelocity;
        }
        self.aids = aids;
        self.setup = setup;
        self.shared.estimate = prior;
        self.shared.live = live_of(&self.cfg, &self.cfg.initial_std());
        self.shared.live_t_s = f64::NAN;
        self.bridge.forecaster.reset();
        self.mode.forgive();
        self.counters.requested_resets += 1;
        let mut out = Step::default();
        let text = format!(
            "estimate reset on request ({} so far): the INS error state restarted from the configured prior at {t:.3} s (the fusion horizon), the {} estimators, the observability degree and the outage forecaster's history started over; queued inputs, the time base, the mode ({}) and the counters were kept",
            self.counters.requested_resets,
            self.estimator_name(),
            self.mode.mode().name()
        );
        out.outputs.push(Output::Notice { t_s: t, level: Level::Info, text });
        Ok(out)
    }

    /// The compensation keeps what it has accumulated (a new setting must not make the output
    /// jump); where its response stops being taken out of the INS, or starts to be, the estimate
    /// takes it over or gives it back, so the corrected output stays where it was.
    fn hand_over_compensation(&mut self, cfg: &PipelineConfig) {
        let out_old = self.cfg.compensation.enabled && self.cfg.compensation.apply == Apply::Output;
        let out_new = cfg.compensation.enabled && cfg.compensation.apply == Apply::Output;
        let axes_changed = cfg.autonomous.formation.axes != self.cfg.autonomous.formation.axes;
        if self.compensator.time_s().is_finite() {
            // the response at the estimate's time (the horizon), not at the newest pick-off
            let cond = self.prev_ins.as_ref().map(|s| conditions(s, &self.shared.estimate.x, &self.shared.model)).unwrap_or_default();
            let r = self.compensator.response_at(self.shared.estimate.t_s, &cond, &self.shared.model, self.cfg.max_latency_s);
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
    }

    /// Start over on a new time base: buffer, estimate and modes from scratch; the counters and
    /// the sources' cumulative counts are kept, and precession angles held on the old base are
    /// refused (never fused, so counted, not silently dropped).
    pub(super) fn restart(&mut self, out: &mut Step) -> Result<(), PipelineError> {
        let mut fresh = Pipeline::new(self.cfg.clone())?;
        let newest = self.base.newest_s();
        for p in self.feed.drop_held() {
            self.aids[AidId::Precession.index()].refuse(Rejection::Invalid(SampleError::HeldAcrossRestart), newest);
            self.judge(out, InputKind::Precession, p.t_s, Outcome::Invalid(SampleError::HeldAcrossRestart));
        }
        for (a, old) in fresh.aids.iter_mut().zip(&self.aids) {
            a.carry_status(old.status().clone().restarted());
        }
        fresh.counters = self.counters;
        // the forecaster keeps its executor (the node's worker thread), not its history
        std::mem::swap(&mut fresh.bridge.forecaster, &mut self.bridge.forecaster);
        fresh.bridge.forecaster.reset();
        *self = fresh;
        Ok(())
    }

    /// Build the outage forecaster's models with `e` (the node: a worker thread; default inline).
    pub fn set_bridging_executor(&mut self, e: Box<dyn Executor>) {
        self.bridge.forecaster.set_executor(e);
    }

    /// The outage forecaster's status.
    pub fn bridging(&self) -> BridgingStatus {
        self.bridge.forecaster.status()
    }

    /// The outage forecaster (its models, for analysis).
    pub fn forecaster(&self) -> &Forecaster {
        &self.bridge.forecaster
    }

    /// The build job the forecaster would submit now (benchmarks, analysis).
    pub fn bridging_job(&self) -> Job {
        self.bridge.forecaster.job_now(&self.shared.model, self.cfg.discretisation)
    }

    /// The newest stamp released to the estimator (−∞ before the first).
    pub fn released_s(&self) -> f64 {
        self.buffer.released_s()
    }

    /// The estimator's time (the fusion horizon), s.
    pub fn estimate_time_s(&self) -> f64 {
        self.shared.estimate.t_s
    }

    pub fn config(&self) -> &PipelineConfig {
        &self.cfg
    }

    pub fn mode(&self) -> Mode {
        self.mode.mode()
    }

    /// Why the pipeline is in its mode, and since when (stamp, s).
    pub fn mode_reason(&self) -> (&ModeReason, f64) {
        (self.mode.reason(), self.mode.since_s())
    }

    pub fn counters(&self) -> Counters {
        self.counters
    }

    /// Precession samples waiting for the INS to reach their stamps.
    pub fn precession_held(&self) -> usize {
        self.feed.held()
    }

    /// Every aid source's status, in [`AidId::ALL`] order.
    pub fn aid_statuses(&self) -> impl Iterator<Item = &AidStatus> {
        self.aids.iter().map(|a| a.status())
    }

    /// One source's status.
    pub fn aid_status(&self, id: AidId) -> &AidStatus {
        self.aids[id.index()].status()
    }

    pub fn estimator_name(&self) -> String {
        self.aids[self.predictor.index()].estimator_name()
    }

    /// The current estimate at the fusion horizon.
    pub fn estimate(&self) -> &Gaussian<N> {
        &self.shared.estimate
    }

    pub fn state_names(&self) -> [&'static str; N] {
        self.shared.model.state_names()
    }

    /// The compensation's systematic drift estimate on (α, β, ψ), rad/s, and its forced response.
    pub fn compensation(&self) -> &Compensator {
        &self.compensator
    }

    /// What the pipeline holds: queued inputs, and precession health stamps (good, refused) —
    /// for diagnostics and the tests that memory stays bounded.
    pub fn buffered(&self) -> (usize, usize, usize) {
        let (good, bad) = self.feed.health_len();
        (self.buffer.len(), good, bad)
    }

    /// The online formation of the platform angles.
    pub fn formation(&self) -> &Reconstructor {
        self.feed.formation()
    }

    /// INS minus the estimated errors, at the INS stamp: the estimate propagated from the horizon,
    /// bridged by the forecaster while INS only.
    pub(super) fn correct(&self, ins: &InsSample) -> CorrectedNav {
        let e = &self.shared.estimate;
        let (mut x, p) = if self.anchored {
            let known_drift_rps = self.compensator.applies_to_filter().then(|| self.compensator.drift_at(e.t_s));
            let how = Propagation {
                model: &self.shared.model,
                q: &self.q,
                disc: self.cfg.discretisation,
                max_gap_s: self.cfg.max_gap_s,
                known_drift_rps,
            };
            self.output.propagated(e, self.prev_ins.as_ref(), ins, &how)
        } else {
            (e.x, e.p)
        };
        self.bridge.correct(self.mode.mode(), ins.t_s, &mut x, &p, &self.shared.model);
        output::corrected_nav(ins, &x, &p, self.mode.mode(), self.shared.model.earth_radius_m())
    }

    pub(super) fn error_estimate(&self, t: f64, id: AidId, report: crate::aid::UpdateReport) -> ErrorEstimate {
        let e = &self.shared.estimate;
        let b = self.bridge.forecaster.status();
        ErrorEstimate {
            t_s: t,
            estimator: self.aids[id.index()].estimator_name(),
            mode: self.mode.mode(),
            mode_reason: self.mode.reason_text().to_string(),
            mode_time_s: t - self.mode.since_s(),
            source: report.source,
            bridging: format!("{}: {}", b.method, b.summary),
            bridging_model_age_s: Some(b.model_age_s).filter(|v| v.is_finite()),
            bridging_regularity: b.regularity.map(|v| Some(v).filter(|v| v.is_finite())),
            state_names: self.shared.model.state_names(),
            values: std::array::from_fn(|k| e.x[k]),
            std: std::array::from_fn(|k| e.p[(k, k)].max(0.0).sqrt()),
            report,
        }
    }
}
