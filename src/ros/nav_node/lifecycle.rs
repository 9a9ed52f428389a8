//! The node as a managed node (REP-2006): the callbacks of each transition, what each state
//! means here, and the answers of the lifecycle services ([`crate::ros::rcl::lifecycle`]).
//!
//! - unconfigured: every endpoint exists (readers, publishers, services), no pipeline. Sensor
//!   messages are read and dropped, counted; nothing is published but the service replies,
//!   `~/parameter_result`, `/parameter_events`, `~/transition_event` and the log.
//! - configure: the parameters in force validated (`filter.*` included) and the pipeline built
//!   from them: the estimator and its aid slots, the time base and buffers, the outage
//!   forecaster's worker thread, the output messages' odometry origin.
//! - inactive: as unconfigured, but configured: the estimate waits at its prior (or where
//!   deactivate left it); messages read and dropped, counted; no outputs, /diagnostics neither.
//! - active: today's node: every sensor message fused, every output published.
//! - deactivate: outputs stop; the estimate is kept (activate resumes it; a long pause is a gap
//!   in the INS, bridged or restarted by `filter.max_gap_s` as any gap is).
//! - cleanup: the pipeline dropped (the estimate discarded) → unconfigured.
//! - shutdown (from any primary state, and on SIGINT/SIGTERM): the pipeline dropped →
//!   finalized; the node stays up, answering the services, until SIGINT/SIGTERM.
//! - a configure that fails (a setting `configure` refuses) is the callback's error:
//!   errorprocessing drops whatever was built and returns the node to unconfigured.
//!
//! The parameter services answer in every state.

use super::inputs::SENSORS;
use super::NavNode;
use crate::fusion::{Counters, Pipeline};
use crate::lifecycle::{CallbackReturn, Machine, State, Transition};
use crate::params::settings::NodeSettings;
use crate::wire::lifecycle::*;
use ros2_client::dds::Publisher;
use ros2_client::log::LogLevel;
use std::time::Instant;

/// The node's lifecycle: the machine, its event publisher and what was dropped outside the
/// active state.
pub(super) struct Life {
    pub(super) machine: Machine,
    /// `~/transition_event`.
    events: Publisher<TransitionEvent>,
    /// Sensor messages read and dropped while not active, per input (`inputs::INS`, …).
    dropped: [u64; SENSORS],
    /// The same since the last transition (said at the next one).
    dropped_since: u64,
}

impl Life {
    pub(super) fn new(events: Publisher<TransitionEvent>) -> Self {
        Life { machine: Machine::default(), events, dropped: [0; SENSORS], dropped_since: 0 }
    }

    pub(super) fn dropped_total(&self) -> u64 {
        self.dropped.iter().sum()
    }
}

impl NavNode {
    pub(super) fn is_active(&self) -> bool {
        self.life.machine.state() == State::Active
    }

    /// A sensor message of input `which` outside the active state: read (so the DDS queue does
    /// not back up) and dropped, counted. Whether it was.
    pub(super) fn dropped_unless_active(&mut self, which: usize) -> bool {
        if self.is_active() && self.pipeline.is_some() {
            return false;
        }
        self.life.dropped[which] += 1;
        self.life.dropped_since += 1;
        true
    }

    /// The estimator running, or the one configured when there is no pipeline.
    pub(super) fn estimator_name(&self) -> String {
        match &self.pipeline {
            Some(p) => p.estimator_name(),
            None => format!("{} (not configured)", self.settings.filter.estimator.name()),
        }
    }

    /// Run transition `t`, publishing each step on `~/transition_event`; whether its callback
    /// succeeded. Refused (false, state unchanged) when `t` does not start from the current state.
    pub(super) fn transition(&mut self, t: Transition) -> bool {
        let mut m = self.life.machine;
        let change = m.change(t, |during, from| self.on_transition(during, from));
        self.life.machine = m;
        let change = match change {
            Ok(c) => c,
            Err(e) => {
                self.say(LogLevel::Warn, &format!("lifecycle: {} refused: {e}", t.label()));
                return false;
            }
        };
        let stamp_ns = (self.now_s() * 1e9).max(0.0) as u64;
        for step in &change.steps {
            // a failure counts with the outputs' (`publish_failures` in /diagnostics)
            if self.life.events.publish(TransitionEvent::of(step, stamp_ns)).is_err() {
                self.publish_failures += 1;
            }
        }
        let path: Vec<&str> = std::iter::once(t.start().label()).chain(change.steps.iter().map(|s| s.goal.label())).collect();
        let dropped = match std::mem::take(&mut self.life.dropped_since) {
            0 => String::new(),
            n => format!(" ({n} sensor messages read and dropped while not active before it)"),
        };
        let level = if change.success { LogLevel::Info } else { LogLevel::Warn };
        let outcome = if change.success { "done" } else { "failed" };
        self.say(level, &format!("lifecycle: {} {outcome}: {}{dropped}", t.label(), path.join(" → ")));
        change.success
    }

    /// A `~/change_state` request: the transition by label (when given) or id, from the current
    /// state; success as rclcpp answers it (the callback succeeded).
    pub(super) fn change_state(&mut self, req: &ChangeStateRequest) -> ChangeStateResponse {
        let t = match self.life.machine.lookup(req.transition.id, &req.transition.label) {
            Ok(t) => t,
            Err(e) => {
                self.say(LogLevel::Warn, &format!("lifecycle: change_state refused: {e}"));
                return ChangeStateResponse { success: false };
            }
        };
        ChangeStateResponse { success: self.transition(t) }
    }

    /// At start under `autostart`: configure, then activate (the events go out as for a
    /// request). Why it did not get there, if it did not.
    pub(super) fn autostart(&mut self) -> Result<(), String> {
        for t in [Transition::Configure, Transition::Activate] {
            if !self.transition(t) {
                return Err(format!("autostart: {} failed (see the log above)", t.label()));
            }
        }
        Ok(())
    }

    /// On SIGINT/SIGTERM: through shutdown to finalized from whatever primary state the node is
    /// in (the events go out), unless it is there already.
    pub(super) fn finalize(&mut self) {
        if let Ok(t) = self.life.machine.lookup(0, "shutdown") {
            self.transition(t);
        }
    }

    pub(super) fn get_state(&self, _: &EmptyRequest) -> GetStateResponse {
        GetStateResponse { current_state: self.life.machine.state().into() }
    }

    pub(super) fn get_available_transitions(&self, _: &EmptyRequest) -> GetAvailableTransitionsResponse {
        available_transitions(self.life.machine.state())
    }

    /// The callback of transition state `during` (entered from primary state `from`).
    fn on_transition(&mut self, during: State, from: State) -> CallbackReturn {
        match during {
            State::Configuring => match self.configure() {
                Ok(()) => CallbackReturn::Success,
                Err(e) => {
                    // rclcpp: a parameter its node cannot use throws in on_configure → error
                    self.say(LogLevel::Error, &format!("lifecycle: configure: {e}"));
                    CallbackReturn::Error
                }
            },
            State::Activating => {
                // the first diagnostics period starts now
                self.last_report = Instant::now();
                self.last_report_node_s = None;
                CallbackReturn::Success
            }
            State::Deactivating => CallbackReturn::Success,
            State::CleaningUp | State::ShuttingDown | State::ErrorProcessing => {
                self.discard(&format!("{} (from {})", during.label(), from.label()));
                CallbackReturn::Success
            }
            _ => CallbackReturn::Error,
        }
    }

    /// `configure`: the parameters in force validated, the pipeline built from them.
    fn configure(&mut self) -> Result<(), String> {
        self.settings.validate().map_err(|e| e.to_string())?;
        let mut pipeline = Pipeline::new(self.settings.filter.clone()).map_err(|e| e.to_string())?;
        // the outage forecaster's models are built on a worker thread, off the INS→corrected path
        match crate::forecast::Threaded::spawn() {
            Ok(worker) => pipeline.set_bridging_executor(Box::new(worker)),
            Err(e) => self.say(LogLevel::Warn, &format!("outage forecaster: no worker thread ({e}); models are built inline")),
        }
        let s: &NodeSettings = &self.settings;
        self.messages = crate::wire::outputs::OutputMessages::new(&s.frame_id, &s.child_frame_id, &self.inputs[super::inputs::INS].topic);
        self.pipeline = Some(pipeline);
        self.counters_at_report = Counters::default();
        self.last_nis = None;
        self.last_reset = None;
        Ok(())
    }

    /// Drop the pipeline (the estimate with it), saying what it had done.
    fn discard(&mut self, why: &str) {
        if let Some(p) = self.pipeline.take() {
            let c = p.counters();
            self.say(
                LogLevel::Info,
                &format!("lifecycle: {why}: estimate discarded after {} inputs accepted, {} fused", c.accepted, c.fused),
            );
        }
    }
}
