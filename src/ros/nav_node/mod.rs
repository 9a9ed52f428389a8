//! `nav_correction_node`: sensor topics in, the shared [`Pipeline`] in the middle, corrected
//! navigation, error estimates and diagnostics out. One task handles every message in arrival
//! order (the pipeline re-orders by stamp), so the node is as deterministic as its input.
//!
//! Runtime reconfiguration: `~/parameter_request` (std_msgs/String holding a YAML mapping of
//! `filter.*` parameters, e.g. `{filter.estimator: jazwinski, filter.window: 20}`) switches the
//! estimator and its window while running; the outcome goes to `~/parameter_result`
//! (std_msgs/String, `ok: …` or `error: …`) and the next ErrorEstimate carries the new estimator.
//! The same changes, and list/get/describe, through the `rcl_interfaces` parameter services
//! (`ros2 param`, rclpy's parameter client; [`super::rcl::param_services`]); every change is
//! announced on `/parameter_events`. `~/reset` (std_srvs/Trigger) restarts the estimate.
//!
//! This file holds the node's state and the loop that hands every stream to its handler:
//! `endpoints` opens the topics, `inputs` books what arrives, `health` judges it, `publish` sends
//! the outputs and `params` serves the parameters.

mod endpoints;
mod health;
mod inputs;
mod lifecycle;
mod params;
mod publish;

use super::qos::{self, QosWatch};
use super::rcl::args::RosArgs;
use super::rcl::{main_support, parameters};
use super::RosError;
use crate::fusion::{Counters, Pipeline};
use crate::params::settings::NodeSettings;
use crate::wire::msg::Clock;
use endpoints::{Opened, Publishers, Sources};
use futures::{FutureExt, Stream, StreamExt};
use inputs::{InputStats, Latency, Turn, DISS, FIX, GNSS, INS, PRECESSION};
use ros2_client::dds::rustdds::dds::statusevents::StatusEvented;
use ros2_client::dds::rustdds::DomainParticipantStatusEvent;
use ros2_client::dds::{Node, RosoutRaw};
use ros2_client::log::LogLevel;
use serde_yaml_ng::Value;
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

pub struct NavNode {
    node: Node,
    name: String,
    fqn: String,
    settings: NodeSettings,
    params: BTreeMap<String, Value>,
    /// The estimation pipeline, built by the lifecycle's configure (none while unconfigured).
    pipeline: Option<Pipeline>,
    life: lifecycle::Life,
    pubs: Publishers,
    inputs: Vec<InputStats>,
    sim_time_s: Option<f64>,
    /// Outputs → messages (and the odometry's origin).
    messages: crate::wire::outputs::OutputMessages,
    /// Reused buffer of one output's messages.
    out_msgs: Vec<crate::wire::outputs::OutMsg>,
    publish_failures: u64,
    /// NIS of the last error estimate.
    last_nis: Option<f64>,
    last_report: Instant,
    last_report_node_s: Option<f64>,
    latency: Latency,
    /// Pipeline counters at the last diagnostics report (for the filter's health over the period).
    counters_at_report: Counters,
    /// Wall time of the last estimator restart.
    last_reset: Option<Instant>,
    /// Parameter service requests that did not decode, per mapping (as `param_services::MAPPINGS`):
    /// normally the requests of the other RMW's clients.
    bad_requests: [u64; 2],
    /// Parameter descriptions (from the annotated parameter file), by name.
    descriptions: BTreeMap<String, String>,
    /// The option parameters (null by default): settable to null or field by field.
    options: Vec<String>,
    /// Our endpoints and the peers whose QoS cannot match them.
    qos_watch: QosWatch,
}

/// Run the node until SIGINT/SIGTERM.
pub async fn run(
    args: RosArgs,
    name: String,
    namespace: String,
    settings: NodeSettings,
    params: BTreeMap<String, Value>,
) -> Result<(), RosError> {
    let (opened, sources) = endpoints::open(&args, &name, &namespace, &settings)?;
    let mut me = NavNode::new(opened, name, settings, params)?;
    if me.settings.autostart {
        me.autostart().map_err(RosError::Lifecycle)?;
    }
    me.serve(&sources).await?;
    // everything is published: whatever RustDDS's drop does from here, exit within 1 s
    main_support::arm_exit_watchdog(Duration::from_secs(1));
    me.say_shutdown();
    me.finalize();
    Ok(())
}

fn system_now_s() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs_f64()).unwrap_or(0.0)
}

/// The next item of a stream that may not exist (an input not subscribed: never).
async fn maybe<S: Stream + Unpin>(s: &mut Option<S>) -> Option<S::Item> {
    match s {
        Some(s) => s.next().await,
        None => std::future::pending().await,
    }
}

impl NavNode {
    /// The node on its endpoints, unconfigured (no pipeline); says the start-up line.
    fn new(o: Opened, name: String, settings: NodeSettings, params: BTreeMap<String, Value>) -> Result<Self, RosError> {
        let up = o.startup_line(settings.filter.estimator.name(), &settings);
        let n = &o.names;
        let defaults = parameters::flatten(&serde_yaml_ng::to_value(NodeSettings::default()).unwrap_or(Value::Null));
        let messages = crate::wire::outputs::OutputMessages::for_node(&settings, &n.ins);
        let me = NavNode {
            name,
            fqn: o.fqn,
            inputs: [&n.ins, &n.gnss, &n.diss, &n.prec, &n.fix].map(|t| InputStats::new(t)).to_vec(),
            settings,
            params,
            pipeline: None,
            life: lifecycle::Life::new(o.life_events),
            pubs: o.pubs,
            sim_time_s: None,
            messages,
            out_msgs: Vec::new(),
            publish_failures: 0,
            last_nis: None,
            last_report: Instant::now(),
            last_report_node_s: None,
            latency: Latency::default(),
            counters_at_report: Counters::default(),
            last_reset: None,
            bad_requests: [0; 2],
            descriptions: parameters::descriptions(),
            options: parameters::options(&defaults),
            qos_watch: o.watch,
            node: o.node,
        };
        me.say(LogLevel::Info, &up);
        Ok(me)
    }

    fn now_s(&self) -> f64 {
        if self.settings.use_sim_time {
            self.sim_time_s.unwrap_or(0.0)
        } else {
            system_now_s()
        }
    }

    /// A log line, to stderr and /rosout.
    fn say(&self, level: LogLevel, msg: &str) {
        match level {
            LogLevel::Debug => log::debug!(target: "nav_correction", "{msg}"),
            LogLevel::Info => log::info!(target: "nav_correction", "{msg}"),
            LogLevel::Warn => log::warn!(target: "nav_correction", "{msg}"),
            _ => log::error!(target: "nav_correction", "{msg}"),
        }
        let stamp = ros2_client::builtin_interfaces::Time::from_nanos((self.now_s() * 1e9) as i64);
        self.node.rosout_raw(stamp, level, &self.name, msg, file!(), "nav_node", line!());
    }

    fn say_shutdown(&self) {
        let c = self.pipeline.as_ref().map(|p| p.counters()).unwrap_or_default();
        let malformed = self.inputs.iter().map(|s| s.malformed).sum::<u64>();
        let dropped = match self.life.dropped_total() {
            0 => String::new(),
            n => format!("; {n} sensor messages read and dropped while not active"),
        };
        self.say(
            LogLevel::Info,
            &format!(
                "shutting down: {} inputs accepted, {} late, {} rejected, {malformed} malformed, {} refused steps{dropped}",
                c.accepted, c.late, c.rejected_input, c.refused_steps
            ),
        );
    }

    /// `/clock` (under use_sim_time): the node's time.
    fn on_clock(&mut self, c: &Clock) {
        let t = c.clock.as_secs_f64();
        if t.is_finite() {
            self.sim_time_s = Some(t);
        }
    }

    /// A participant status event: a QoS mismatch is logged at WARN, a publisher the companion
    /// serves at INFO.
    fn on_status(&mut self, ev: &DomainParticipantStatusEvent) {
        match self.qos_watch.on_event(ev) {
            Some(n @ qos::Notice::Mismatch(_)) => self.say(LogLevel::Warn, &n.explain()),
            Some(n) => self.say(LogLevel::Info, &n.explain()),
            None => {}
        }
    }

    /// Every stream to its handler until SIGINT/SIGTERM.
    async fn serve(&mut self, src: &Sources) -> Result<(), RosError> {
        let mut sensors = src.sensor_streams();
        let mut status_s = Box::pin(src.status.as_async_status_stream());
        let mut preq_s = Box::pin(src.preq.async_stream());
        let mut clock_s = src.clock.as_ref().map(|s| s.async_stream().boxed());
        let sv = &src.servers;
        let mut list_s = endpoints::both(sv, |s| &s.list);
        let mut get_s = endpoints::both(sv, |s| &s.get);
        let mut types_s = endpoints::both(sv, |s| &s.get_types);
        let mut set_s = endpoints::both(sv, |s| &s.set);
        let mut atomic_s = endpoints::both(sv, |s| &s.set_atomically);
        let mut describe_s = endpoints::both(sv, |s| &s.describe);
        let mut reset_s = endpoints::pair(&src.reset);
        let lv = &src.lifecycle;
        let mut change_state_s = endpoints::both(lv, |s| &s.change_state);
        let mut get_state_s = endpoints::both(lv, |s| &s.get_state);
        let mut states_s = endpoints::both(lv, |s| &s.get_available_states);
        let mut transitions_s = endpoints::both(lv, |s| &s.get_available_transitions);
        let mut graph_s = endpoints::both(lv, |s| &s.get_transition_graph);
        let mut diag_timer = tokio::time::interval(Duration::from_secs_f64(self.settings.diagnostics_period_s));
        diag_timer.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
        let signal = |k| tokio::signal::unix::signal(k).map_err(|e| RosError::Io(e.to_string()));
        let mut sigterm = signal(tokio::signal::unix::SignalKind::terminate())?;
        let mut sigint = signal(tokio::signal::unix::SignalKind::interrupt())?;
        let mut turn = Turn::default();
        let mut change = None;
        loop {
            // unbiased: at kHz INS rates a biased select would starve the 10 Hz aids until they fall
            // out of the lateness window; what else is ready is taken below and fed in write order
            futures::select! {
                _ = sigint.recv().fuse() => break,
                _ = sigterm.recv().fuse() => break,
                m = sensors.ins.select_next_some() => turn.take(INS, m),
                m = sensors.gnss.select_next_some() => turn.take(GNSS, m),
                m = sensors.diss.select_next_some() => turn.take(DISS, m),
                m = sensors.prec.select_next_some() => turn.take(PRECESSION, m),
                m = maybe(&mut sensors.fix).fuse() => if let Some(m) = m {
                    turn.take(FIX, m);
                },
                m = maybe(&mut clock_s).fuse() => if let Some(Ok((c, _))) = m {
                    self.on_clock(&c);
                },
                m = preq_s.select_next_some() => match m {
                    Ok((m, _)) => self.on_parameter_request(&m.data),
                    Err(e) => self.say(LogLevel::Warn, &format!("parameter request: could not decode: {e}")),
                },
                (m, r) = list_s.select_next_some() => self.answer(m, "list_parameters", &sv[m].list, r, |me, q| me.list_parameters(q)),
                (m, r) = get_s.select_next_some() => self.answer(m, "get_parameters", &sv[m].get, r, |me, q| me.get_parameters(q)),
                (m, r) = types_s.select_next_some() => {
                    self.answer(m, "get_parameter_types", &sv[m].get_types, r, |me, q| me.get_parameter_types(q))
                },
                (m, r) = set_s.select_next_some() => self.answer(m, "set_parameters", &sv[m].set, r, |me, q| me.set_parameters(q)),
                (m, r) = atomic_s.select_next_some() => {
                    self.answer(m, "set_parameters_atomically", &sv[m].set_atomically, r, |me, q| me.set_parameters_atomically(q))
                },
                (m, r) = describe_s.select_next_some() => {
                    self.answer(m, "describe_parameters", &sv[m].describe, r, |me, q| me.describe_parameters(q))
                },
                (m, r) = reset_s.select_next_some() => self.answer(m, "reset", &src.reset[m], r, |me, _| me.reset()),
                // taken after the loop turn: what the readers hold first
                c = change_state_s.select_next_some() => change = Some(c),
                (m, r) = get_state_s.select_next_some() => self.answer(m, "get_state", &lv[m].get_state, r, |me, q| me.get_state(q)),
                (m, r) = states_s.select_next_some() => {
                    self.answer(m, "get_available_states", &lv[m].get_available_states, r, |_, _| crate::wire::lifecycle::available_states())
                },
                (m, r) = transitions_s.select_next_some() => {
                    self.answer(m, "get_available_transitions", &lv[m].get_available_transitions, r, |me, q| me.get_available_transitions(q))
                },
                (m, r) = graph_s.select_next_some() => {
                    self.answer(m, "get_transition_graph", &lv[m].get_transition_graph, r, |_, _| crate::wire::lifecycle::transition_graph())
                },
                ev = status_s.select_next_some() => self.on_status(&ev),
                _ = diag_timer.tick().fuse() => self.publish_diagnostics(),
            }
            if !turn.is_empty() || change.is_some() {
                self.finish_turn(&mut turn, &mut sensors, &mut status_s);
            }
            // a transition takes effect after every sensor message that reached the node before
            // its request (fused if active, dropped if not), not at a random point among them
            if let Some((m, r)) = change.take() {
                self.answer(m, "change_state", &lv[m].change_state, r, |me, q| me.change_state(q));
            }
        }
        Ok(())
    }
}
