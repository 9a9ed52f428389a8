//! The node's outputs, one function per topic (PX4's `PublishX()`): what the pipeline produced
//! goes out as corrected navigation, odometry, error estimates and log lines, and the health
//! statuses as /diagnostics.

use super::health::{self, FilterSnapshot, Level, QosSnapshot, Snapshot, Status};
use super::inputs::{FIX, INS};
use super::NavNode;
use crate::fusion::Output;
use crate::wire::convert::*;
use crate::wire::msg::*;
use crate::wire::outputs::OutMsg;
use ros2_client::dds::Publisher;
use ros2_client::log::LogLevel;
use std::time::{Duration, Instant};

/// Publish `m`; a failure is counted (in /diagnostics).
pub(super) fn send<M: serde::Serialize>(failures: &mut u64, p: &Publisher<M>, m: M) {
    if p.publish(m).is_err() {
        *failures += 1;
    }
}

impl NavNode {
    /// What one input produced, out (the messages as `wire::outputs` makes them for the node
    /// and for `navc replay --out-bag`).
    pub(super) fn emit(&mut self, outs: Vec<Output>) {
        for o in outs {
            if matches!(o, Output::Reset { .. }) {
                self.last_reset = Some(Instant::now());
            }
            if let Output::Estimate(e) = &o {
                self.last_nis = Some(e.report.nis);
            }
            let mut msgs = std::mem::take(&mut self.out_msgs);
            self.messages.messages(&o, |m| msgs.push(m));
            for m in msgs.drain(..) {
                self.publish(m);
            }
            self.out_msgs = msgs;
        }
    }

    fn publish(&mut self, m: OutMsg) {
        let f = &mut self.publish_failures;
        match m {
            OutMsg::Corrected(c) => send(f, &self.pubs.corrected, c),
            OutMsg::Odometry(o) => send(f, &self.pubs.odometry, o),
            OutMsg::Estimate(e) => send(f, &self.pubs.estimate, e),
            OutMsg::Log { level, text } => self.say(if level >= Log::WARN { LogLevel::Warn } else { LogLevel::Info }, &text),
        }
    }

    /// `/diagnostics`: the health statuses of the period since the last report.
    pub(super) fn publish_diagnostics(&mut self) {
        // an output as the others: only while active (docs/ros.md, "Lifecycle")
        let Some(filter) = self.pipeline.as_ref().filter(|_| self.is_active()).map(FilterSnapshot::from_pipeline) else { return };
        let now = self.now_s();
        let statuses = health::statuses(&self.health_snapshot(now, filter));
        let d = DiagnosticArray { header: header(now, ""), status: statuses.into_iter().map(diagnostic_status).collect() };
        send(&mut self.publish_failures, &self.pubs.diagnostics, d);
    }

    /// What the report is decided from; starts the next period.
    fn health_snapshot(&mut self, now: f64, filter: FilterSnapshot) -> Snapshot {
        let dt = self.report_period(now);
        let window = Duration::from_secs_f64(self.settings.sensor_timeout_s);
        let fix = self.settings.filter.gnss_fix.enabled;
        let inputs =
            self.inputs.iter_mut().enumerate().filter(|(i, _)| *i != FIX || fix).map(|(i, st)| st.report(i == INS, now, window, dt));
        let inputs = inputs.collect();
        let counters_at_report = std::mem::replace(&mut self.counters_at_report, filter.counters);
        let f = &self.settings.filter;
        Snapshot {
            node: self.name.clone(),
            fqn: self.fqn.clone(),
            sensor_timeout_s: self.settings.sensor_timeout_s,
            aid_timeout_s: f.aid_timeout_s,
            autonomous_enabled: f.autonomous.enabled,
            window: health::estimator_window(f),
            inputs,
            qos: self.qos_snapshot(),
            filter,
            counters_at_report,
            since_reset: self.last_reset.map(|t| t.elapsed()),
            last_nis: self.last_nis,
            publish_failures: self.publish_failures,
            bad_requests: self.bad_requests,
            latency_us: self.latency.percentiles(),
        }
    }

    /// Seconds since the last report: of the node's clock (sim time under use_sim_time), or of
    /// the wall clock if that stood still.
    fn report_period(&mut self, now: f64) -> f64 {
        let wall_dt = self.last_report.elapsed().as_secs_f64().max(1e-3);
        self.last_report = Instant::now();
        let node_dt = self.last_report_node_s.map(|t| now - t).unwrap_or(0.0);
        self.last_report_node_s = Some(now);
        if node_dt > 1e-3 {
            node_dt
        } else {
            wall_dt
        }
    }

    fn qos_snapshot(&self) -> QosSnapshot {
        let w = &self.qos_watch;
        QosSnapshot {
            mismatches: w.current().cloned().collect(),
            total: w.total,
            served: w.served().into_iter().map(|(t, n)| (t.to_string(), n)).collect(),
        }
    }
}

pub(super) fn diagnostic_status(s: Status) -> DiagnosticStatus {
    let level = match s.level {
        Level::Ok => DiagnosticStatus::OK,
        Level::Warn => DiagnosticStatus::WARN,
        Level::Error => DiagnosticStatus::ERROR,
        Level::Stale => DiagnosticStatus::STALE,
    };
    let values = s.values.into_iter().map(|(key, value)| KeyValue { key, value }).collect();
    DiagnosticStatus { level, name: s.name, message: s.message, hardware_id: s.hardware_id, values }
}
