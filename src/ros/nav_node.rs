//! `nav_correction_node`: sensor topics in, the shared [`Pipeline`] in the middle, corrected
//! navigation, error estimates and diagnostics out. One task handles every message in arrival
//! order (the pipeline re-orders by stamp), so the node is as deterministic as its input.
//!
//! Runtime reconfiguration: `~/parameter_request` (std_msgs/String holding a YAML mapping of
//! `filter.*` parameters, e.g. `{filter.estimator: jazwinski, filter.window: 20}`) switches the
//! estimator and its window while running; the outcome goes to `~/parameter_result`
//! (std_msgs/String, `ok: …` or `error: …`) and the next ErrorEstimate carries the new estimator.
//! The same changes, and list/get/describe, through the `rcl_interfaces` parameter services
//! (`ros2 param`, rclpy's parameter client; [`super::param_services`]); every change is announced
//! on `/parameter_events`.

use super::args::RosArgs;
use super::context::{self, make_context, new_node};
use super::convert::*;
use super::msg::*;
use super::param_services::{self, ParamServers};
use super::parameters;
use super::qos::{self, QosWatch, Role};
use super::settings::NodeSettings;
use super::RosError;
use crate::aid::AidId;
use crate::fusion::{Counters, Input, InputKind, Outcome, Output, Pipeline, Verdict};
use futures::{FutureExt, StreamExt};
use ros2_client::dds::rustdds::dds::statusevents::StatusEvented;
use ros2_client::dds::{Node, Publisher, RosoutRaw, Subscription};
use ros2_client::log::LogLevel;
use ros2_client::parameters::raw;
use ros2_client::rcl_interfaces::*;
use serde_yaml_ng::Value;
use std::collections::{BTreeMap, VecDeque};
use std::time::{Duration, Instant};

/// Per-input-topic bookkeeping for /diagnostics.
#[derive(Clone, Debug, Default)]
struct InputStats {
    topic: String,
    received: u64,
    malformed: u64,
    rejected: u64,
    late: u64,
    /// Node clock at the last message, s.
    last_rx_s: Option<f64>,
    /// Messages since the last diagnostics report (for a rate).
    since_report: u64,
    /// Samples a publisher sent that never reached us (gaps in its sequence numbers: a writer
    /// history or reader queue overflowed; a publisher restarting mid-stream is not counted).
    lost: u64,
    last_seq: std::collections::HashMap<ros2_client::Gid, i64>,
    /// Every publisher seen on the topic, with the wall time of its last sample.
    publishers: std::collections::HashMap<ros2_client::Gid, Instant>,
    /// The publisher the node follows (policy: the first; another only after it fell silent).
    followed: Option<ros2_client::Gid>,
    /// Samples from publishers not followed, dropped.
    ignored: u64,
    /// Publisher switches after the followed one fell silent.
    switches: u64,
}

impl InputStats {
    fn sequence(&mut self, info: &ros2_client::MessageInfo) {
        let seq = info.sequence_number();
        if let Some(prev) = self.last_seq.insert(info.publisher_gid(), seq) {
            if seq > prev + 1 {
                self.lost += (seq - prev - 1) as u64;
            }
        }
    }

    /// Two sources on one input topic corrupt the estimate (two INS clocks, two receivers'
    /// samples with one stamp). Policy: follow one publisher — the first seen — and drop the
    /// others' samples (counted, reported); follow another only when the followed one has been
    /// silent for `silence`. Returns whether this sample is from the followed publisher.
    fn admit(&mut self, info: &ros2_client::MessageInfo, silence: Duration) -> (bool, Option<String>) {
        let gid = info.publisher_gid();
        let now = Instant::now();
        self.publishers.insert(gid, now);
        match self.followed {
            Some(f) if f == gid => (true, None),
            Some(f) => {
                let silent = self.publishers.get(&f).is_none_or(|t| now.duration_since(*t) > silence);
                if silent {
                    self.followed = Some(gid);
                    self.switches += 1;
                    (
                        true,
                        Some(format!(
                            "{}: the followed publisher fell silent; now following another ({} publishers seen)",
                            self.topic,
                            self.publishers.len()
                        )),
                    )
                } else {
                    self.ignored += 1;
                    let note = self.ignored.is_power_of_two().then(|| {
                        format!(
                            "{}: {} publishers on one input topic; following the first, ignoring the others ({} samples so far)",
                            self.topic,
                            self.active(silence),
                            self.ignored
                        )
                    });
                    (false, note)
                }
            }
            None => {
                self.followed = Some(gid);
                (true, None)
            }
        }
    }

    /// Publishers heard from within `window`.
    fn active(&self, window: Duration) -> usize {
        let now = Instant::now();
        self.publishers.values().filter(|t| now.duration_since(**t) <= window).count()
    }
}

struct Publishers {
    corrected: Publisher<CorrectedNavigation>,
    odometry: Publisher<Odometry>,
    estimate: Publisher<ErrorEstimate>,
    diagnostics: Publisher<DiagnosticArray>,
    param_result: Publisher<StringMsg>,
}

/// Inputs in the order of `InputStats` in [`NavNode::inputs`].
const INS: usize = 0;
const GNSS: usize = 1;
const DISS: usize = 2;
const PRECESSION: usize = 3;
const FIX: usize = 4;
const SENSORS: usize = 5;
/// Messages taken from one reader per loop turn at most (the rest wait for the next turn).
const DRAIN_MAX: usize = 256;

/// A sensor message as taken from its reader: the pipeline input, or why it could not be decoded.
type Taken = Result<(Input, ros2_client::MessageInfo), String>;

/// Sensor messages taken from the readers in one loop turn, fed in the order they were written.
/// When the node falls behind, every reader holds a backlog, and an unbiased select takes them in
/// random order across topics: an INS sample could go in dozens of samples ahead of the
/// precession angles written before it. Each topic keeps its own order (a source's stamps going
/// backwards are its fault, diagnosed as such); across topics the oldest source timestamp goes
/// first (the receive time without one, then arrival).
#[derive(Default)]
struct Inbox {
    queues: [VecDeque<(i64, u64, Taken)>; SENSORS],
    arrivals: u64,
}

impl Inbox {
    fn push(&mut self, which: usize, m: Taken) {
        let written = match &m {
            Ok((_, info)) => info.source_timestamp().or(info.received_timestamp()).map(|t| t.to_nanos()),
            Err(_) => None,
        };
        // undecodable: no stamp to order by; taken before the decodable ones of the turn
        let key = written.unwrap_or(i64::MIN);
        self.arrivals += 1;
        self.queues[which].push_back((key, self.arrivals, m));
    }

    fn pop(&mut self) -> Option<(usize, Taken)> {
        let which = (0..SENSORS).filter(|&k| !self.queues[k].is_empty()).min_by_key(|&k| {
            let (key, arrival, _) = &self.queues[k][0];
            (*key, *arrival)
        })?;
        self.queues[which].pop_front().map(|(_, _, m)| (which, m))
    }
}

/// An input's reliable reader and its best-effort companion (none when an override fixes the
/// reliability).
type Readers<M> = (Subscription<M>, Option<Subscription<M>>);

/// An input's readers as one stream of `(from the companion, sample)`.
fn input_stream<M>(
    r: &Readers<M>,
) -> futures::stream::Fuse<futures::stream::BoxStream<'_, (bool, Result<(M, ros2_client::MessageInfo), ros2_client::ReadError>)>>
where
    M: 'static + serde::de::DeserializeOwned + Send + Sync,
{
    let primary = r.0.async_stream().map(|m| (false, m));
    match &r.1 {
        Some(c) => futures::stream::select(primary, c.async_stream().map(|m| (true, m))).boxed().fuse(),
        None => primary.boxed().fuse(),
    }
}

pub struct NavNode {
    node: Node,
    name: String,
    fqn: String,
    settings: NodeSettings,
    params: BTreeMap<String, Value>,
    pipeline: Pipeline,
    pubs: Publishers,
    inputs: Vec<InputStats>,
    sim_time_s: Option<f64>,
    origin: Option<(f64, f64, f64)>,
    r_earth_m: f64,
    publish_failures: u64,
    last_estimate: Option<(f64, f64, bool)>,
    last_report: Instant,
    last_report_node_s: Option<f64>,
    /// INS received → corrected published, µs: the last `LATENCY_WINDOW` samples.
    ins_latency_us: VecDeque<f64>,
    /// Pipeline counters at the last diagnostics report (for the filter's health over the period).
    counters_at_report: Counters,
    /// Wall time of the last estimator restart.
    last_reset: Option<Instant>,
    /// Parameter service requests that did not decode, per mapping (as `param_services::MAPPINGS`):
    /// normally the requests of the other RMW's clients.
    bad_requests: [u64; 2],
    /// `/parameter_events`.
    param_events: Publisher<raw::ParameterEvent>,
    /// Parameter descriptions (from the annotated parameter file), by name.
    descriptions: BTreeMap<String, String>,
    /// The option parameters (null by default): settable to null or field by field.
    options: Vec<String>,
    /// Our endpoints and the peers whose QoS cannot match them.
    qos_watch: QosWatch,
}

/// INS latencies kept for the percentiles in /diagnostics (a rolling window, so the figures are
/// there at any rate, not only when a message fell in the last period).
const LATENCY_WINDOW: usize = 4096;
/// Parameters one request may set: each is validated with the whole configuration, inline with
/// the INS path, so a request's cost is bounded (the annotated file has 108).
const MAX_PARAMETERS_PER_REQUEST: usize = 512;
/// Consecutive rejections of one source that turn its status to WARN.
const REJECTIONS_WARN: u64 = 5;

fn system_now_s() -> f64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_secs_f64()).unwrap_or(0.0)
}

impl NavNode {
    fn now_s(&self) -> f64 {
        if self.settings.use_sim_time {
            self.sim_time_s.unwrap_or(0.0)
        } else {
            system_now_s()
        }
    }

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

    fn publish<M: serde::Serialize>(failures: &mut u64, p: &Publisher<M>, m: M) {
        if p.publish(m).is_err() {
            *failures += 1;
        }
    }

    /// One input through the pipeline; per-topic counters from the pipeline's deltas.
    fn feed(&mut self, which: usize, input: Input, info: &ros2_client::MessageInfo) {
        let taken = Instant::now();
        self.inputs[which].sequence(info);
        let now = self.now_s();
        let silence = Duration::from_secs_f64(self.settings.publisher_timeout_s);
        let st = &mut self.inputs[which];
        st.received += 1;
        st.since_report += 1;
        st.last_rx_s = Some(now);
        let (admitted, note) = st.admit(info, silence);
        if let Some(n) = note {
            self.say(LogLevel::Warn, &n);
        }
        if !admitted {
            return;
        }
        let step = self.pipeline.push(input);
        self.attribute(&step.verdicts);
        let outs = step.outputs;
        self.emit(outs);
        // the node's own share of the latency: datagram received by RustDDS (or, without that
        // stamp, the message taken from the reader) → outputs published
        if which == INS {
            let now_ns = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map(|d| d.as_nanos() as i64).unwrap_or(0);
            let us = match info.received_timestamp() {
                Some(rx) if now_ns >= rx.to_nanos() => (now_ns - rx.to_nanos()) as f64 * 1e-3,
                _ => taken.elapsed().as_secs_f64() * 1e6,
            };
            if self.ins_latency_us.len() == LATENCY_WINDOW {
                self.ins_latency_us.pop_front();
            }
            self.ins_latency_us.push_back(us);
        }
    }

    /// Count the pipeline's verdicts on the inputs' topics (a held precession sample is judged
    /// when an INS sample releases it: on its own topic, whichever input released it).
    fn attribute(&mut self, verdicts: &[Verdict]) {
        let mut warn = None;
        for v in verdicts {
            let topic = match v.input {
                InputKind::Ins => INS,
                InputKind::GnssVelocity => GNSS,
                InputKind::Diss => DISS,
                InputKind::GnssFix => FIX,
                InputKind::Precession => PRECESSION,
            };
            let st = &mut self.inputs[topic];
            match v.outcome {
                Outcome::Invalid(_) | Outcome::TimeOutlier => {
                    st.rejected += 1;
                    if st.rejected.is_power_of_two() {
                        warn = Some(format!("{}: rejected a message with non-finite or invalid values ({} so far)", st.topic, st.rejected));
                    }
                }
                Outcome::Late => {
                    st.late += 1;
                    if st.late.is_power_of_two() {
                        warn = Some(format!(
                            "{}: dropped a message older than the fusion horizon (filter.max_latency_s = {} s; {} so far)",
                            st.topic, self.settings.filter.max_latency_s, st.late
                        ));
                    }
                }
                Outcome::Refused(_) => {
                    let n = self.pipeline.counters().refused_steps;
                    if n.is_power_of_two() {
                        warn = Some(format!("the estimator refused a step ({n} so far; state kept)"));
                    }
                }
                _ => {}
            }
        }
        if let Some(w) = warn {
            self.say(LogLevel::Warn, &w);
        }
    }

    fn emit(&mut self, outs: Vec<Output>) {
        let s = &self.settings;
        for o in outs {
            match o {
                Output::Corrected(c) => {
                    let origin = *self.origin.get_or_insert((c.lat_rad, c.lon_rad, c.alt_m));
                    Self::publish(&mut self.publish_failures, &self.pubs.corrected, corrected_msg(&c, &s.frame_id));
                    let odo = odometry_msg(&c, origin, self.r_earth_m, &s.frame_id, &s.child_frame_id);
                    Self::publish(&mut self.publish_failures, &self.pubs.odometry, odo);
                }
                Output::Estimate(e) => {
                    self.last_estimate = Some((e.t_s, e.report.nis, e.report.gated));
                    Self::publish(&mut self.publish_failures, &self.pubs.estimate, estimate_msg(&e, &s.frame_id));
                }
                Output::Mode { t_s, mode, reason } => {
                    let msg = format!("mode → {} at t = {t_s:.3} s: {reason}", mode_name(mode));
                    self.say(LogLevel::Info, &msg);
                }
                Output::Reset { t_s, reason } => {
                    self.origin = None;
                    self.last_reset = Some(Instant::now());
                    self.say(LogLevel::Warn, &format!("{}: {reason} (t = {t_s:.3} s)", self.inputs[INS].topic));
                }
                Output::Notice { level, text, .. } => {
                    self.say(if level == crate::fusion::Level::Warn { LogLevel::Warn } else { LogLevel::Info }, &text);
                }
            }
        }
    }

    fn malformed(&mut self, which: usize, e: &dyn std::fmt::Display) {
        let st = &mut self.inputs[which];
        st.received += 1;
        st.malformed += 1;
        if st.malformed.is_power_of_two() {
            let msg = format!("{}: could not decode a message ({} so far): {e}", st.topic, st.malformed);
            let _ = st;
            self.say(LogLevel::Warn, &msg);
        }
    }

    /// The parameters in force, flat (`filter.jazwinski.window`): what the services list and get.
    fn in_force(&self) -> BTreeMap<String, Value> {
        parameters::flatten(&serde_yaml_ng::to_value(&self.settings).unwrap_or(Value::Null))
    }

    /// Change parameters while running, all or none. Only `filter.*` can change (read-only
    /// otherwise); the request is merged into the start-up parameters and validated exactly as a
    /// parameter file is; the pipeline is reconfigured from the running estimate; the change goes
    /// out on `/parameter_events`. Returns what changed, or why nothing did.
    fn apply(&mut self, req: BTreeMap<String, Value>) -> Result<String, String> {
        if req.is_empty() {
            return Err("empty request".into());
        }
        if req.len() > MAX_PARAMETERS_PER_REQUEST {
            return Err(format!("{} parameters in one request; at most {MAX_PARAMETERS_PER_REQUEST}", req.len()));
        }
        if let Some(why) = req.keys().find_map(|k| parameters::read_only_reason(k)) {
            return Err(why);
        }
        let before = self.in_force();
        if let Some(why) = req.keys().find_map(|k| parameters::settable(k, &before, &self.options).err()) {
            return Err(why);
        }
        let req: BTreeMap<String, Value> = req
            .into_iter()
            .map(|(k, v)| {
                let v = parameters::coerce(before.get(&k), v);
                (k, v)
            })
            .collect();
        // the start-up parameters as leaves, so a group-valued `-p filter:="{…}"` keeps its other
        // members when one of them changes (nest() is what from_params reads them with)
        let mut params = parameters::flatten(&super::args::nest(&self.params).map_err(|e| e.to_string())?);
        parameters::merge(&mut params, &req);
        let s = NodeSettings::from_params(&params).map_err(|e| e.to_string())?;
        if s.filter.gnss_fix.enabled != self.settings.filter.gnss_fix.enabled {
            return Err("`filter.gnss_fix.enabled` decides the subscription of /gnss/fix: restart the node to change it".into());
        }
        // the same configuration again (`ros2 param load` of the file in force) keeps the running
        // estimator's state: windows, q̂, the bank's learnt weights
        if s.filter != self.settings.filter {
            self.pipeline.reconfigure(s.filter.clone()).map_err(|e| e.to_string())?;
        }
        self.settings = s;
        self.params = params;
        let event = parameters::diff(&before, &self.in_force());
        self.announce(&event);
        Ok(req
            .iter()
            .map(|(k, v)| format!("{k}={}", serde_yaml_ng::to_string(v).unwrap_or_default().trim()))
            .collect::<Vec<_>>()
            .join(", "))
    }

    /// A change on `/parameter_events` (rcl_interfaces/msg/ParameterEvent), as rclcpp sends it.
    fn announce(&mut self, e: &parameters::Event) {
        if e.is_empty() {
            return;
        }
        let ps = |v: &[(String, Value)]| v.iter().map(|(n, x)| raw::Parameter { name: n.clone(), value: parameters::to_ros(x) }).collect();
        let m = raw::ParameterEvent {
            stamp: ros2_client::builtin_interfaces::Time::from_nanos((self.now_s() * 1e9) as i64),
            node: self.fqn.clone(),
            new_parameters: ps(&e.new),
            changed_parameters: ps(&e.changed),
            deleted_parameters: ps(&e.deleted),
        };
        Self::publish(&mut self.publish_failures, &self.param_events, m);
    }

    /// Log the outcome of a change and say it in the `~/parameter_result` form (`ok: …`/`error: …`).
    fn outcome(&self, via: &str, r: &Result<String, String>) -> String {
        match r {
            Ok(applied) => {
                let m = format!("ok: {applied} (estimator now {})", self.pipeline.estimator_name());
                self.say(LogLevel::Info, &format!("{via}: {m}"));
                m
            }
            Err(e) => {
                self.say(LogLevel::Warn, &format!("{via} refused: {e}"));
                format!("error: {e}")
            }
        }
    }

    /// `~/parameter_request`: a YAML mapping of parameters, applied all or none.
    fn on_parameter_request(&mut self, text: &str) {
        let result = (|| -> Result<BTreeMap<String, Value>, String> {
            let v: Value = serde_yaml_ng::from_str(text).map_err(|e| format!("not YAML: {e}"))?;
            if !matches!(v, Value::Mapping(_)) {
                return Err("expected a mapping of parameter names to values".into());
            }
            Ok(parameters::flatten(&v).into_iter().filter(|(k, _)| !k.is_empty()).collect())
        })()
        .and_then(|req| self.apply(req));
        let msg = self.outcome("parameter request", &result);
        Self::publish(&mut self.publish_failures, &self.pubs.param_result, StringMsg { data: msg });
    }

    fn list_parameters(&self, req: &ListParametersRequest) -> ListParametersResponse {
        let f = self.in_force();
        let (names, prefixes) = parameters::list(f.keys(), &req.prefixes, req.depth);
        ListParametersResponse { result: ListParametersResult { names, prefixes } }
    }

    fn get_parameters(&self, req: &GetParametersRequest) -> GetParametersResponse {
        let f = self.in_force();
        // an unknown name is NOT_SET, as rclpy answers (`ros2 param get` prints "Parameter not set")
        GetParametersResponse { values: req.names.iter().map(|n| parameters::to_ros(f.get(n).unwrap_or(&Value::Null))).collect() }
    }

    fn get_parameter_types(&self, req: &GetParameterTypesRequest) -> GetParameterTypesResponse {
        let f = self.in_force();
        GetParameterTypesResponse { values: req.names.iter().map(|n| f.get(n).map(parameters::type_of).unwrap_or(0)).collect() }
    }

    fn describe_parameters(&self, req: &DescribeParametersRequest) -> DescribeParametersResponse {
        let f = self.in_force();
        DescribeParametersResponse {
            values: req.names.iter().map(|n| parameters::descriptor(&self.descriptions, &self.options, n, f.get(n))).collect(),
        }
    }

    /// A reply that could not be sent (the client is gone): counted, said once per power of two.
    fn reply<E: std::fmt::Debug>(&mut self, service: &str, r: Result<(), E>) {
        if let Err(e) = r {
            self.publish_failures += 1;
            if self.publish_failures.is_power_of_two() {
                self.say(LogLevel::Warn, &format!("{service}: reply not sent: {e:?}"));
            }
        }
    }

    /// A request that does not decode in mapping `m`: counted. Every request reaches both mappings'
    /// servers and decodes in one, so this is normal (no log): a request in neither shows as a
    /// client that gets no reply, and as both counters rising.
    fn bad_request(&mut self, m: usize, service: &str, e: &dyn std::fmt::Display) {
        self.bad_requests[m] += 1;
        log::debug!(target: "nav_correction", "{service}: a request did not decode in the {} mapping: {e}", param_services::mapping_name(param_services::MAPPINGS[m]));
    }

    fn one_change(p: &raw::Parameter) -> Result<BTreeMap<String, Value>, String> {
        let v = parameters::from_ros(&p.value).map_err(|e| format!("`{}`: {e}", p.name))?;
        Ok(BTreeMap::from([(p.name.clone(), v)]))
    }

    /// `set_parameters`: each parameter on its own, in order (rclcpp's semantics).
    fn set_parameters(&mut self, req: &SetParametersRequest) -> SetParametersResponse {
        let results = req
            .parameter
            .iter()
            .enumerate()
            .map(|(i, p)| {
                if i >= MAX_PARAMETERS_PER_REQUEST {
                    let reason = format!("more than {MAX_PARAMETERS_PER_REQUEST} parameters in one request: not applied");
                    return raw::SetParametersResult { successful: false, reason };
                }
                let r = Self::one_change(p).and_then(|c| self.apply(c));
                self.outcome("set_parameters", &r);
                raw::SetParametersResult { successful: r.is_ok(), reason: r.err().unwrap_or_default() }
            })
            .collect();
        SetParametersResponse { results }
    }

    /// `set_parameters_atomically`: all or none.
    fn set_parameters_atomically(&mut self, req: &SetParametersRequest) -> SetParametersAtomicallyResponse {
        if req.parameter.is_empty() {
            // rclcpp: nothing to set is a success
            return SetParametersAtomicallyResponse { result: raw::SetParametersResult { successful: true, reason: String::new() } };
        }
        let mut all = BTreeMap::new();
        let r = req.parameter.iter().try_for_each(|p| Self::one_change(p).map(|c| all.extend(c))).and_then(|_| self.apply(all));
        self.outcome("set_parameters_atomically", &r);
        SetParametersAtomicallyResponse { result: raw::SetParametersResult { successful: r.is_ok(), reason: r.err().unwrap_or_default() } }
    }

    /// A participant status event: a QoS mismatch is logged at WARN, a publisher the companion
    /// serves at INFO.
    fn on_status(&mut self, ev: &ros2_client::dds::rustdds::DomainParticipantStatusEvent) {
        match self.qos_watch.on_event(ev) {
            Some(n @ qos::Notice::Mismatch(_)) => self.say(LogLevel::Warn, &n.explain()),
            Some(n) => self.say(LogLevel::Info, &n.explain()),
            None => {}
        }
    }

    /// Whether a companion reader's sample is fused: it comes from a publisher the reliable reader
    /// cannot match (a reliable publisher's samples reach both readers; the reliable one's count).
    /// An undecodable one has no publisher to tell: counted only while the companion serves one.
    fn companion_admits(&self, which: usize, m: &Taken) -> bool {
        match m {
            Ok((_, info)) => self.qos_watch.served_by_companion(info.publisher_gid().into()),
            Err(_) => self.qos_watch.served().contains_key(self.inputs[which].topic.as_str()),
        }
    }

    /// Peers that cannot match one of our endpoints: WARN with the topic, both QoS and the
    /// parameter that fixes it; an input affected is also a problem of the filter's.
    fn qos_status(&self, problems: &mut Vec<(u8, String)>) -> DiagnosticStatus {
        let kv = |k: String, v: String| KeyValue { key: k, value: v };
        let current: Vec<_> = self.qos_watch.current().collect();
        for m in current.iter().filter(|m| m.role == Role::Subscription) {
            problems.push((DiagnosticStatus::WARN, format!("a publisher on {} cannot match this node's QoS", m.topic)));
        }
        let mut values = vec![
            kv("incompatible_now".into(), current.len().to_string()),
            kv("incompatible_total".into(), self.qos_watch.total.to_string()),
        ];
        values.extend(self.qos_watch.served().into_iter().map(|(t, n)| kv(format!("{t} best_effort_publishers"), n.to_string())));
        values.extend(current.iter().map(|m| kv(format!("{} {}", m.topic, m.role.key()), m.explain())));
        let (level, message) = match current.as_slice() {
            [] => (DiagnosticStatus::OK, "every matched peer's QoS is compatible".to_string()),
            [m] => (DiagnosticStatus::WARN, m.explain()),
            [m, rest @ ..] => (DiagnosticStatus::WARN, format!("{} (and {} more)", m.explain(), rest.len())),
        };
        DiagnosticStatus { level, name: format!("{}: qos", self.name), message, hardware_id: self.fqn.clone(), values }
    }

    fn diagnostics(&mut self) -> DiagnosticArray {
        let now = self.now_s();
        // rates per second of the node's clock (sim time under use_sim_time), wall time if it stood still
        let wall_dt = self.last_report.elapsed().as_secs_f64().max(1e-3);
        self.last_report = Instant::now();
        let node_dt = self.last_report_node_s.map(|t| now - t).unwrap_or(0.0);
        self.last_report_node_s = Some(now);
        let dt = if node_dt > 1e-3 { node_dt } else { wall_dt };
        let timeout = self.settings.sensor_timeout_s;
        let window = Duration::from_secs_f64(timeout);
        let kv = |k: &str, v: String| KeyValue { key: k.to_string(), value: v };
        let (ok, warn, error, stale) = (DiagnosticStatus::OK, DiagnosticStatus::WARN, DiagnosticStatus::ERROR, DiagnosticStatus::STALE);
        let mut status = Vec::new();
        // what makes the filter's own status other than healthy, worst first
        let mut problems: Vec<(u8, String)> = Vec::new();
        for (i, st) in self.inputs.iter_mut().enumerate() {
            if i == FIX && !self.settings.filter.gnss_fix.enabled {
                continue;
            }
            let age = st.last_rx_s.map(|t| now - t);
            let active = st.active(window);
            let (level, mut message) = match age {
                None => (stale, "no message yet".to_string()),
                Some(a) if a > timeout => (if i == INS { error } else { warn }, format!("stale: no message for {a:.1} s")),
                Some(a) => (ok, format!("fresh ({a:.2} s)")),
            };
            let level = if level == ok && active > 1 {
                message =
                    format!("{message}; {active} publishers on this topic: following one, ignoring {} samples of the others", st.ignored);
                warn
            } else {
                level
            };
            if i == INS {
                match age {
                    Some(a) if a > timeout => problems.push((error, format!("no INS for {a:.1} s: nothing to correct"))),
                    None => problems.push((error, "no INS yet".into())),
                    _ => {}
                }
                if active > 1 {
                    problems.push((warn, format!("{active} INS publishers on {}", st.topic)));
                }
            }
            let bad = st.malformed + st.rejected + st.late + st.lost;
            if level == ok && bad > 0 {
                message = format!("{message}; {bad} refused so far");
            }
            status.push(DiagnosticStatus {
                level,
                name: format!("{}: input {}", self.name, st.topic),
                message,
                hardware_id: st.topic.clone(),
                values: vec![
                    kv("received", st.received.to_string()),
                    kv("malformed", st.malformed.to_string()),
                    kv("rejected", st.rejected.to_string()),
                    kv("late", st.late.to_string()),
                    kv("lost", st.lost.to_string()),
                    kv("publishers", active.to_string()),
                    kv("ignored", st.ignored.to_string()),
                    kv("publisher_switches", st.switches.to_string()),
                    kv("age_s", age.map(|a| format!("{a:.3}")).unwrap_or_else(|| "inf".into())),
                    kv("rate_hz", format!("{:.1}", st.since_report as f64 / dt)),
                ],
            });
            st.since_report = 0;
        }
        status.push(self.qos_status(&mut problems));
        // one status per aid source (PX4's aid-source status): what it fused, what it rejected, why
        let horizon = self.pipeline.estimate_time_s();
        let mode = self.pipeline.mode();
        for a in self.pipeline.aid_statuses() {
            if !a.enabled {
                continue;
            }
            let standby = a.id == AidId::Precession && mode != crate::fusion::Mode::Autonomous;
            let (level, message) = if standby && a.consecutive_rejections < REJECTIONS_WARN {
                (ok, format!("standby ({} fused while autonomous so far)", a.fused))
            } else if a.received == 0 {
                (stale, "no sample yet".to_string())
            } else if a.consecutive_rejections >= REJECTIONS_WARN {
                let why = a.last_rejection.as_ref().map(|r| r.describe()).unwrap_or_default();
                problems.push((warn, format!("{} rejected {} samples in a row ({why})", a.name, a.consecutive_rejections)));
                (warn, format!("rejecting: {} in a row, last {why}", a.consecutive_rejections))
            } else if a.fused == 0 {
                (warn, "nothing fused yet".to_string())
            } else {
                (ok, format!("fusing (last fused {:.2} s behind the horizon)", (horizon - a.last_fused_s).max(0.0)))
            };
            let last = a.last.as_ref();
            let list =
                |v: Option<&Vec<f64>>| v.map(|v| v.iter().map(|x| format!("{x:.4e}")).collect::<Vec<_>>().join(",")).unwrap_or_default();
            status.push(DiagnosticStatus {
                level,
                name: format!("{}: aid {}", self.name, a.name),
                message,
                hardware_id: a.name.to_string(),
                values: vec![
                    kv("received", a.received.to_string()),
                    kv("fused", a.fused.to_string()),
                    kv("rejected_gate", a.rejected_gate.to_string()),
                    kv("rejected_invalid", a.rejected_invalid.to_string()),
                    kv("refused", a.refused.to_string()),
                    kv("late", a.late.to_string()),
                    kv("duplicate", a.duplicate.to_string()),
                    kv("floored", a.floored.to_string()),
                    kv("gate_resets", a.gate_resets.to_string()),
                    kv("consecutive_rejections", a.consecutive_rejections.to_string()),
                    kv("last_fused_s", if a.last_fused_s.is_finite() { format!("{:.3}", a.last_fused_s) } else { "never".into() }),
                    kv("test_ratio", last.map(|l| format!("{:.3}", l.test_ratio)).unwrap_or_else(|| "none".into())),
                    kv("nis", last.map(|l| format!("{:.3}", l.nis)).unwrap_or_else(|| "none".into())),
                    kv("innovation", list(last.map(|l| &l.innovation))),
                    kv("innovation_var", list(last.map(|l| &l.innovation_var))),
                    kv("last_rejection", a.last_rejection.as_ref().map(|r| r.describe()).unwrap_or_else(|| "none".into())),
                ],
            });
        }
        let lat: Vec<f64> = self.ins_latency_us.iter().copied().collect();
        let mut lat = lat;
        lat.sort_by(|a, b| a.total_cmp(b));
        let pct = |q: f64| -> String {
            if lat.is_empty() {
                return "none".into();
            }
            format!("{:.1}", lat[((lat.len() - 1) as f64 * q).round() as usize])
        };
        let (lat50, lat99, latmax) = (pct(0.5), pct(0.99), pct(1.0));
        let c = self.pipeline.counters();
        let p = self.counters_at_report;
        self.counters_at_report = c;
        if c.refused_steps > p.refused_steps && c.fused == p.fused {
            problems.push((
                error,
                format!("every update refused in the last period ({} steps; state kept)", c.refused_steps - p.refused_steps),
            ));
        } else if c.refused_steps > p.refused_steps {
            problems.push((warn, format!("{} estimator steps refused in the last period (state kept)", c.refused_steps - p.refused_steps)));
        }
        if c.time_outliers > p.time_outliers {
            problems.push((
                warn,
                format!("{} inputs stamped off the INS time base dropped in the last period", c.time_outliers - p.time_outliers),
            ));
        }
        if self.last_reset.is_some_and(|t| t.elapsed() < Duration::from_secs(10)) {
            problems.push((warn, "estimator restarted on a new INS time base within the last 10 s".into()));
        }
        // the mode must name only aids that are being fused
        let fresh = |id: AidId| horizon - self.pipeline.aid_status(id).last_fused_s <= self.settings.filter.aid_timeout_s + 1e-6;
        let claims = match mode {
            crate::fusion::Mode::Gnss => vec![AidId::GnssVelocity],
            crate::fusion::Mode::Diss => vec![AidId::Diss],
            crate::fusion::Mode::GnssDiss => vec![AidId::GnssVelocity, AidId::Diss],
            crate::fusion::Mode::Autonomous => vec![AidId::Precession],
            crate::fusion::Mode::InsOnly => vec![],
        };
        let (mode_reason, mode_since) = self.pipeline.mode_reason();
        let precession_unusable = mode_reason.precession_unusable();
        let mode_reason = mode_reason.to_string();
        if mode == crate::fusion::Mode::InsOnly && self.settings.filter.autonomous.enabled && precession_unusable {
            problems.push((warn, format!("autonomous mode unavailable: {mode_reason}")));
        }
        for name in claims {
            if !fresh(name) {
                problems.push((warn, format!("mode {} claims {name}, which has not been fused within aid_timeout_s", mode_name(mode))));
            }
        }
        problems.sort_by(|a, b| b.0.cmp(&a.0));
        let level = problems.first().map_or(ok, |p| p.0);
        let message =
            if problems.is_empty() { "healthy".to_string() } else { problems.iter().map(|p| p.1.clone()).collect::<Vec<_>>().join("; ") };
        let f = &self.settings.filter;
        let window = match f.estimator {
            crate::estimate::EstimatorKind::Jazwinski => f.jazwinski.window.to_string(),
            crate::estimate::EstimatorKind::Adaptive => f.adaptive.window.to_string(),
            _ => "none".into(),
        };
        let b = self.pipeline.bridging();
        let (b_level, b_message) = if mode == crate::fusion::Mode::InsOnly && b.method == "gmdh" && !b.active {
            (warn, format!("outage bridged by prediction alone: {}", b.summary))
        } else if b.active {
            (ok, format!("outage bridged by the GMDH forecast: {}", b.summary))
        } else {
            (ok, b.summary.clone())
        };
        let reg = |c: usize| format!("{:.4}", b.regularity[c]);
        status.push(DiagnosticStatus {
            level: b_level,
            name: format!("{}: bridging", self.name),
            message: b_message,
            hardware_id: self.fqn.clone(),
            values: vec![
                kv("method", b.method.to_string()),
                kv("active", b.active.to_string()),
                kv("model_age_s", format!("{:.1}", b.model_age_s)),
                kv("regularity_dvx", reg(0)),
                kv("regularity_dvy", reg(1)),
                kv("builds", b.builds.to_string()),
                kv("components_refused", b.refused.to_string()),
                kv("last_build_us", b.last_build_us.to_string()),
                kv("history_s", format!("{:.0}", b.history_s)),
            ],
        });
        status.push(DiagnosticStatus {
            level,
            name: format!("{}: filter", self.name),
            message,
            hardware_id: self.fqn.clone(),
            values: vec![
                kv("estimator", self.pipeline.estimator_name().to_string()),
                kv("mode", mode_name(mode).to_string()),
                kv("mode_reason", mode_reason),
                kv("mode_time_s", format!("{:.3}", (self.pipeline.released_s() - mode_since).max(0.0))),
                kv("window", window),
                kv("inputs_accepted", c.accepted.to_string()),
                kv("fused", c.fused.to_string()),
                kv("late", c.late.to_string()),
                kv("rejected_input", c.rejected_input.to_string()),
                kv("refused_steps", c.refused_steps.to_string()),
                kv("gated", c.gated.to_string()),
                kv("duplicates", c.duplicates.to_string()),
                kv("time_outliers", c.time_outliers.to_string()),
                kv("resets", c.resets.to_string()),
                kv("estimate_time_s", format!("{horizon:.3}")),
                kv("last_nis", self.last_estimate.map(|e| format!("{:.3}", e.1)).unwrap_or_else(|| "none".into())),
                kv("publish_failures", self.publish_failures.to_string()),
                kv("parameter_requests_not_fastrtps", self.bad_requests[0].to_string()),
                kv("parameter_requests_not_cyclonedds", self.bad_requests[1].to_string()),
                kv("ins_to_corrected_p50_us", lat50),
                kv("ins_to_corrected_p99_us", lat99),
                kv("ins_to_corrected_max_us", latmax),
            ],
        });
        DiagnosticArray { header: header(now, ""), status }
    }
}

/// Run the node until SIGINT/SIGTERM.
pub async fn run(
    args: RosArgs,
    name: String,
    namespace: String,
    settings: NodeSettings,
    params: BTreeMap<String, Value>,
) -> Result<(), RosError> {
    let fqn = super::args::fqn(&namespace, &name);
    let name_of = |default: &str| context::topic_name(&args, &name, &fqn, default);
    let [ins_n, gnss_n, diss_n, prec_n, fix_n, clock_n, preq_n, cor_n, odo_n, est_n, diag_n, pres_n] = [
        "/ins/solution",
        "/gnss/velocity",
        "/doppler/velocity",
        "/gyro/precession_angles",
        "/gnss/fix",
        "/clock",
        "~/parameter_request",
        "/nav/corrected",
        "/nav/odometry",
        "/nav/error_estimate",
        "/diagnostics",
        "~/parameter_result",
    ]
    .map(name_of);
    let sensors = [&ins_n, &gnss_n, &diss_n, &prec_n];
    let mut endpoints: Vec<(String, Role)> = sensors.iter().map(|n| (n.to_string(), Role::Subscription)).collect();
    if settings.filter.gnss_fix.enabled {
        endpoints.push((fix_n.clone(), Role::Subscription));
    }
    if settings.use_sim_time {
        endpoints.push((clock_n.clone(), Role::Subscription));
    }
    endpoints.push((preq_n.clone(), Role::Subscription));
    endpoints.extend([&cor_n, &odo_n, &est_n, &diag_n, &pres_n].map(|n| (n.to_string(), Role::Publisher)));
    qos::validate(&settings.qos_overrides, &endpoints)?;
    // the participant only once the overrides are known to be valid
    let (ctx, domain, range) = make_context()?;
    // listen before any endpoint exists so no QoS mismatch is missed
    let status = ctx.domain_participant().status_listener();
    let mut status_s = Box::pin(status.as_async_status_stream());
    let mut node = new_node(&ctx, &args, &namespace, &name)?;
    let depth = settings.qos_depth;
    // Each sensor input has a reliable reader (lossless from reliable publishers: repaired, flow
    // controlled) and, unless an override sets its reliability, a best-effort companion that fuses
    // the publishers the reliable one cannot match (sensor-data QoS). /clock is best effort.
    // docs/ros.md, "QoS".
    let override_of = |n: &str, role: Role| {
        let o = settings.qos_overrides.get(n);
        o.and_then(|t| if role == Role::Subscription { t.subscription.as_ref() } else { t.publisher.as_ref() })
    };
    let profile = |n: &str, role: Role| {
        let base = if role == Role::Subscription && n == clock_n { qos::best_effort(depth) } else { qos::reliable(depth) };
        qos::apply(&base, override_of(n, role), depth)
    };
    let companion_profile = |n: &str| {
        let o = override_of(n, Role::Subscription);
        let fixed = o.and_then(|o| o.reliability).is_some_and(|r| r != qos::ReliabilityKind::SystemDefault);
        (!fixed).then(|| qos::apply(&qos::best_effort(depth), o, depth))
    };
    let mut watch = QosWatch::default();
    let dds = |what: &str, e: ros2_client::CreateError| RosError::Dds(format!("{what}: {e}"));
    // one endpoint of ours with QoS `q`, registered with the QoS watch
    macro_rules! endpoint {
        ($create:ident, $what:literal, $role:expr, $n:expr, $pkg:expr, $ty:expr, $q:expr) => {{
            let q = $q;
            let t = context::topic(&node, &$n, ($pkg, $ty), &q)?;
            let e = node.$create(&t, Some(q.clone())).map_err(|e| dds($what, e))?;
            watch.endpoint(e.guid(), &$n, $role, &q);
            e
        }};
    }
    macro_rules! subscription {
        ($n:expr, $pkg:expr, $ty:expr) => {
            endpoint!(create_subscription, "subscription", Role::Subscription, $n, $pkg, $ty, profile(&$n, Role::Subscription))
        };
    }
    macro_rules! publisher {
        ($n:expr, $pkg:expr, $ty:expr) => {
            endpoint!(create_publisher, "publisher", Role::Publisher, $n, $pkg, $ty, profile(&$n, Role::Publisher))
        };
    }
    // an input's reliable reader and its best-effort companion, if any
    macro_rules! input {
        ($n:expr, $pkg:expr, $ty:expr) => {{
            let primary = subscription!($n, $pkg, $ty);
            let companion = match companion_profile(&$n) {
                Some(q) => {
                    let c = endpoint!(create_subscription, "subscription", Role::Subscription, $n, $pkg, $ty, q.clone());
                    watch.companion(primary.guid(), c.guid(), &q);
                    Some(c)
                }
                None => None,
            };
            (primary, companion)
        }};
    }
    let ins_sub: Readers<InsSolution> = input!(ins_n, "nav_correction_msgs", "InsSolution");
    let gnss_sub: Readers<TwistWithCovarianceStamped> = input!(gnss_n, "geometry_msgs", "TwistWithCovarianceStamped");
    let diss_sub: Readers<DopplerVelocity> = input!(diss_n, "nav_correction_msgs", "DopplerVelocity");
    let prec_sub: Readers<PrecessionAngles> = input!(prec_n, "nav_correction_msgs", "PrecessionAngles");
    let fix_sub: Option<Readers<NavSatFix>> =
        if settings.filter.gnss_fix.enabled { Some(input!(fix_n, "sensor_msgs", "NavSatFix")) } else { None };
    let clock_sub: Option<Subscription<Clock>> =
        if settings.use_sim_time { Some(subscription!(clock_n, "rosgraph_msgs", "Clock")) } else { None };
    let preq_sub: Subscription<StringMsg> = subscription!(preq_n, "std_msgs", "String");
    let pubs = Publishers {
        corrected: publisher!(cor_n, "nav_correction_msgs", "CorrectedNavigation"),
        odometry: publisher!(odo_n, "nav_msgs", "Odometry"),
        estimate: publisher!(est_n, "nav_correction_msgs", "ErrorEstimate"),
        diagnostics: publisher!(diag_n, "diagnostic_msgs", "DiagnosticArray"),
        param_result: publisher!(pres_n, "std_msgs", "String"),
    };
    let qos_summary = endpoints
        .iter()
        .map(|(n, r)| {
            let c = if *r == Role::Subscription && (sensors.contains(&n) || *n == fix_n) { companion_profile(n) } else { None };
            let c = c.map(|c| format!(" + companion {}", qos::describe(&c))).unwrap_or_default();
            format!("{n} {}{c}", qos::describe(&profile(n, *r)))
        })
        .collect::<Vec<_>>()
        .join(", ");
    let servers = [
        ParamServers::create(&mut node, &fqn, param_services::MAPPINGS[0])?,
        ParamServers::create(&mut node, &fqn, param_services::MAPPINGS[1])?,
    ];
    let param_events = node
        .create_publisher(&ctx.get_parameter_events_topic(), Some(param_services::parameter_events_qos()))
        .map_err(|e| dds("publisher", e))?;
    let mut pipeline = Pipeline::new(settings.filter.clone())?;
    // the outage forecaster's models are built on a worker thread, off the INS→corrected path
    match crate::forecast::Threaded::spawn() {
        Ok(worker) => pipeline.set_bridging_executor(Box::new(worker)),
        Err(e) => log::warn!("outage forecaster: no worker thread ({e}); models are built inline"),
    }
    let mk = |t: &str| InputStats { topic: t.to_string(), ..Default::default() };
    let mut me = NavNode {
        name: name.clone(),
        fqn: fqn.clone(),
        inputs: vec![mk(&ins_n), mk(&gnss_n), mk(&diss_n), mk(&prec_n), mk(&fix_n)],
        settings,
        params,
        pipeline,
        pubs,
        sim_time_s: None,
        origin: None,
        r_earth_m: crate::model::PlatformParams::default().earth_radius_m,
        publish_failures: 0,
        last_estimate: None,
        last_report: Instant::now(),
        last_report_node_s: None,
        ins_latency_us: VecDeque::with_capacity(LATENCY_WINDOW),
        counters_at_report: Counters::default(),
        last_reset: None,
        param_events,
        bad_requests: [0; 2],
        descriptions: parameters::descriptions(),
        options: parameters::options(&parameters::flatten(&serde_yaml_ng::to_value(NodeSettings::default()).unwrap_or(Value::Null))),
        qos_watch: watch,
        node,
    };
    me.say(
        LogLevel::Info,
        &format!(
            "{fqn} up: domain {domain}, discovery {range:?}, estimator {}, sim time {}; in: {ins_n} {gnss_n} {diss_n} {prec_n}{}; out: {cor_n} {odo_n} {est_n} {diag_n}; qos: {qos_summary}; parameter services for {}",
            me.pipeline.estimator_name(),
            me.settings.use_sim_time,
            if me.settings.filter.gnss_fix.enabled { format!(" {fix_n}") } else { String::new() },
            param_services::MAPPINGS.map(param_services::mapping_name).join(" and "),
        ),
    );

    let mut ins_s = input_stream(&ins_sub);
    let mut gnss_s = input_stream(&gnss_sub);
    let mut diss_s = input_stream(&diss_sub);
    let mut prec_s = input_stream(&prec_sub);
    let mut preq_s = Box::pin(preq_sub.async_stream());
    // each service's two servers (one per mapping) as one stream of (mapping index, request)
    macro_rules! both {
        ($srv:ident) => {
            futures::stream::select(
                servers[0].$srv.receive_request_stream().map(|r| (0usize, r)),
                servers[1].$srv.receive_request_stream().map(|r| (1usize, r)),
            )
        };
    }
    let mut list_s = both!(list);
    let mut get_s = both!(get);
    let mut types_s = both!(get_types);
    let mut set_s = both!(set);
    let mut atomic_s = both!(set_atomically);
    let mut describe_s = both!(describe);
    let mut fix_s = fix_sub.as_ref().map(input_stream);
    let mut clock_s = clock_sub.as_ref().map(|s| s.async_stream().boxed());
    let mut diag_timer = tokio::time::interval(Duration::from_secs_f64(me.settings.diagnostics_period_s));
    diag_timer.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    let mut sigterm = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()).map_err(|e| RosError::Io(e.to_string()))?;
    let mut sigint = tokio::signal::unix::signal(tokio::signal::unix::SignalKind::interrupt()).map_err(|e| RosError::Io(e.to_string()))?;
    async fn maybe<S: futures::Stream + Unpin>(s: &mut Option<S>) -> Option<S::Item> {
        match s {
            Some(s) => s.next().await,
            None => std::future::pending().await,
        }
    }
    fn taken<M>(m: Result<(M, ros2_client::MessageInfo), ros2_client::ReadError>, input: impl Fn(&M) -> Input) -> Taken {
        m.map(|(m, info)| (input(&m), info)).map_err(|e| e.to_string())
    }
    let as_ins = |m| taken(m, |m: &InsSolution| Input::Ins(ins_sample(m)));
    let as_gnss = |m| taken(m, |m: &TwistWithCovarianceStamped| Input::GnssVelocity(gnss_sample(m)));
    let as_diss = |m| taken(m, |m: &DopplerVelocity| Input::Diss(diss_sample(m)));
    let as_precession = |m| taken(m, |m: &PrecessionAngles| Input::Precession(precession_sample(m)));
    let as_fix = |m| taken(m, |m: &NavSatFix| Input::GnssFix(fix_sample(m)));
    let mut inbox = Inbox::default();
    // companion samples of this turn, admitted once the status events so far are taken
    let mut from_companion: Vec<(usize, Taken)> = Vec::new();
    macro_rules! take {
        ($which:expr, $m:expr, $as:expr) => {{
            let (companion, m) = $m;
            if companion {
                from_companion.push(($which, $as(m)));
            } else {
                inbox.push($which, $as(m));
            }
        }};
    }
    loop {
        // unbiased: at kHz INS rates a biased select would starve the 10 Hz aids until they fall
        // out of the lateness window; what else is ready is taken below and fed in write order
        futures::select! {
            _ = sigint.recv().fuse() => break,
            _ = sigterm.recv().fuse() => break,
            m = ins_s.select_next_some() => take!(INS, m, as_ins),
            m = gnss_s.select_next_some() => take!(GNSS, m, as_gnss),
            m = diss_s.select_next_some() => take!(DISS, m, as_diss),
            m = prec_s.select_next_some() => take!(PRECESSION, m, as_precession),
            m = maybe(&mut fix_s).fuse() => if let Some(m) = m {
                take!(FIX, m, as_fix);
            },
            m = maybe(&mut clock_s).fuse() => if let Some(Ok((c, _))) = m {
                let t = c.clock.as_secs_f64();
                if t.is_finite() {
                    me.sim_time_s = Some(t);
                }
            },
            m = preq_s.select_next_some() => match m {
                Ok((m, _)) => me.on_parameter_request(&m.data),
                Err(e) => me.say(LogLevel::Warn, &format!("parameter request: could not decode: {e}")),
            },
            (m, r) = list_s.select_next_some() => match r {
                Ok((id, req)) => { let a = me.list_parameters(&req); me.reply("list_parameters", servers[m].list.send_response(id, a)); }
                Err(e) => me.bad_request(m, "list_parameters", &e),
            },
            (m, r) = get_s.select_next_some() => match r {
                Ok((id, req)) => { let a = me.get_parameters(&req); me.reply("get_parameters", servers[m].get.send_response(id, a)); }
                Err(e) => me.bad_request(m, "get_parameters", &e),
            },
            (m, r) = types_s.select_next_some() => match r {
                Ok((id, req)) => { let a = me.get_parameter_types(&req); me.reply("get_parameter_types", servers[m].get_types.send_response(id, a)); }
                Err(e) => me.bad_request(m, "get_parameter_types", &e),
            },
            (m, r) = set_s.select_next_some() => match r {
                Ok((id, req)) => { let a = me.set_parameters(&req); me.reply("set_parameters", servers[m].set.send_response(id, a)); }
                Err(e) => me.bad_request(m, "set_parameters", &e),
            },
            (m, r) = atomic_s.select_next_some() => match r {
                Ok((id, req)) => {
                    let a = me.set_parameters_atomically(&req);
                    me.reply("set_parameters_atomically", servers[m].set_atomically.send_response(id, a));
                }
                Err(e) => me.bad_request(m, "set_parameters_atomically", &e),
            },
            (m, r) = describe_s.select_next_some() => match r {
                Ok((id, req)) => { let a = me.describe_parameters(&req); me.reply("describe_parameters", servers[m].describe.send_response(id, a)); }
                Err(e) => me.bad_request(m, "describe_parameters", &e),
            },
            ev = status_s.select_next_some() => me.on_status(&ev),
            _ = diag_timer.tick().fuse() => {
                let d = me.diagnostics();
                NavNode::publish(&mut me.publish_failures, &me.pubs.diagnostics, d);
            },
        }
        if inbox.queues.iter().any(|q| !q.is_empty()) || !from_companion.is_empty() {
            // the backlog, if the node fell behind: whatever the readers hold now, then in write order
            macro_rules! drain {
                ($s:expr, $which:expr, $as:expr) => {
                    for _ in 0..DRAIN_MAX {
                        match $s.next().now_or_never() {
                            Some(Some(m)) => take!($which, m, $as),
                            _ => break,
                        }
                    }
                };
            }
            drain!(ins_s, INS, as_ins);
            drain!(gnss_s, GNSS, as_gnss);
            drain!(diss_s, DISS, as_diss);
            drain!(prec_s, PRECESSION, as_precession);
            if let Some(s) = fix_s.as_mut() {
                drain!(s, FIX, as_fix);
            }
            if !from_companion.is_empty() {
                // a sensor-data publisher's first samples may come before its discovery event is taken
                while let Some(Some(ev)) = status_s.next().now_or_never() {
                    me.on_status(&ev);
                }
                for (which, m) in from_companion.drain(..) {
                    if me.companion_admits(which, &m) {
                        inbox.push(which, m);
                    }
                }
            }
            while let Some((which, m)) = inbox.pop() {
                match m {
                    Ok((input, info)) => me.feed(which, input, &info),
                    Err(e) => me.malformed(which, &e),
                }
            }
        }
    }
    // everything is published: whatever RustDDS's drop does from here, exit within 1 s
    super::main_support::arm_exit_watchdog(Duration::from_secs(1));
    let c = me.pipeline.counters();
    me.say(
        LogLevel::Info,
        &format!(
            "shutting down: {} inputs accepted, {} late, {} rejected, {} malformed, {} refused steps",
            c.accepted,
            c.late,
            c.rejected_input,
            me.inputs.iter().map(|s| s.malformed).sum::<u64>(),
            c.refused_steps
        ),
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::measure::PrecessionSample;
    use ros2_client::{Gid, MessageInfo, ROSTime};

    fn msg(id: f64, source_ns: Option<i64>, received_ns: Option<i64>) -> Taken {
        let info = MessageInfo::new(received_ns.map(ROSTime::from_nanos), source_ns.map(ROSTime::from_nanos), 1, Gid::default(), None);
        Ok((Input::Precession(PrecessionSample { t_s: id, angles_rad: [0.0; 3] }), info))
    }

    fn id(m: &Taken) -> f64 {
        match m {
            Ok((Input::Precession(p), _)) => p.t_s,
            Ok(_) => unreachable!(),
            Err(_) => f64::NAN,
        }
    }

    /// Issue 12: a backlog is fed in the order it was written across topics, each topic in its own
    /// order (a stamp going backwards within a topic stays where its source put it).
    #[test]
    fn issue12_inbox_feeds_a_backlog_in_write_order_keeping_each_topic_order() {
        let mut b = Inbox::default();
        // taken topic by topic, as the drain does
        b.push(INS, msg(1.0, Some(10), Some(100)));
        b.push(INS, msg(2.0, Some(30), Some(101)));
        b.push(INS, msg(3.0, Some(20), Some(102))); // written before 2.0's time: its own source's fault
        b.push(PRECESSION, msg(4.0, Some(15), Some(90)));
        b.push(PRECESSION, msg(5.0, Some(25), Some(91)));
        b.push(GNSS, msg(6.0, None, Some(22))); // no source timestamp: its receive time
        b.push(DISS, Err("bad CDR".into()));
        b.push(FIX, msg(7.0, Some(25), None)); // a tie with 5.0: arrival breaks it
        let mut order = Vec::new();
        while let Some((which, m)) = b.pop() {
            order.push((which, id(&m)));
        }
        let want = [(DISS, f64::NAN), (INS, 1.0), (PRECESSION, 4.0), (GNSS, 6.0), (PRECESSION, 5.0), (FIX, 7.0), (INS, 2.0), (INS, 3.0)];
        assert_eq!(order.len(), want.len());
        for (got, want) in order.iter().zip(want) {
            assert_eq!(got.0, want.0, "{order:?}");
            assert!(got.1 == want.1 || (got.1.is_nan() && want.1.is_nan()), "{order:?}");
        }
        assert!(b.pop().is_none());
    }
}
