//! The node's health policy: from a plain snapshot of what the inputs, the QoS watch and the
//! pipeline report to the statuses of /diagnostics (OK, WARN, ERROR or STALE, with a message and
//! key/values). Pure, so every decision is unit-tested without DDS.

use crate::aid::{AidHealth, AidId, AidStatus};
use crate::estimate::EstimatorKind;
use crate::forecast::{Bridging, BridgingStatus};
use crate::fusion::{Counters, Mode, Pipeline, PipelineConfig};
use crate::params::qos::Role;
use crate::ros::qos::Mismatch;
use std::time::Duration;

/// How long an estimator restart keeps the filter at WARN.
const RESTART_WARN: Duration = Duration::from_secs(10);

/// A status's level, as diagnostic_msgs/DiagnosticStatus numbers it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub(super) enum Level {
    Ok = 0,
    Warn = 1,
    Error = 2,
    Stale = 3,
}

/// One status of /diagnostics.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Status {
    pub(super) level: Level,
    pub(super) name: String,
    pub(super) message: String,
    pub(super) hardware_id: String,
    pub(super) values: Vec<(String, String)>,
}

/// One input topic at the report.
#[derive(Clone, Debug, Default, PartialEq)]
pub(super) struct InputSnapshot {
    pub(super) topic: String,
    /// The INS: without it there is nothing to correct.
    pub(super) ins: bool,
    /// Node time since the last message, s; none before the first.
    pub(super) age_s: Option<f64>,
    /// Publishers heard from within `sensor_timeout_s`.
    pub(super) publishers: usize,
    pub(super) received: u64,
    pub(super) malformed: u64,
    pub(super) rejected: u64,
    pub(super) late: u64,
    pub(super) lost: u64,
    pub(super) ignored: u64,
    pub(super) switches: u64,
    pub(super) rate_hz: f64,
}

/// The QoS watch at the report.
#[derive(Clone, Debug, Default, PartialEq)]
pub(super) struct QosSnapshot {
    /// Peers present that cannot match one of our endpoints.
    pub(super) mismatches: Vec<Mismatch>,
    /// Every mismatch ever seen.
    pub(super) total: u64,
    /// Publishers the best-effort companions serve, per topic.
    pub(super) served: Vec<(String, usize)>,
}

#[derive(Clone, Debug, PartialEq)]
pub(super) struct AidSnapshot {
    pub(super) kind: AidId,
    pub(super) status: AidStatus,
}

/// What the pipeline reports, its strings read into typed fields.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct FilterSnapshot {
    pub(super) estimator: String,
    pub(super) mode: Mode,
    pub(super) mode_reason: String,
    /// Time in the mode, s.
    pub(super) mode_time_s: f64,
    /// The precession angles are what keeps the autonomous mode off (refused, never received,
    /// stale).
    pub(super) precession_refused: bool,
    /// The fusion horizon, s.
    pub(super) horizon_s: f64,
    pub(super) counters: Counters,
    pub(super) aids: Vec<AidSnapshot>,
    pub(super) bridging: BridgingStatus,
    /// The outage bridging is configured to use the GMDH forecast.
    pub(super) bridging_by_forecast: bool,
}

impl FilterSnapshot {
    pub(super) fn from_pipeline(p: &Pipeline) -> Self {
        let (reason, since) = p.mode_reason();
        let bridging = p.bridging();
        FilterSnapshot {
            estimator: p.estimator_name(),
            mode: p.mode(),
            mode_reason: reason.to_string(),
            mode_time_s: (p.released_s() - since).max(0.0),
            precession_refused: reason.precession_unusable(),
            horizon_s: p.estimate_time_s(),
            counters: p.counters(),
            aids: p.aid_statuses().map(|a| AidSnapshot { kind: a.id, status: a.clone() }).collect(),
            bridging_by_forecast: p.config().outage_bridging == Bridging::Gmdh,
            bridging,
        }
    }
}

/// Everything one diagnostics report is decided from.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct Snapshot {
    pub(super) node: String,
    pub(super) fqn: String,
    pub(super) sensor_timeout_s: f64,
    pub(super) aid_timeout_s: f64,
    pub(super) autonomous_enabled: bool,
    /// The estimator's window parameter, as reported (`none` without one).
    pub(super) window: String,
    /// The inputs subscribed, in topic order.
    pub(super) inputs: Vec<InputSnapshot>,
    pub(super) qos: QosSnapshot,
    pub(super) filter: FilterSnapshot,
    /// The pipeline's counters at the previous report: the period's health is the difference.
    pub(super) counters_at_report: Counters,
    /// Wall time since the last estimator restart.
    pub(super) since_reset: Option<Duration>,
    pub(super) last_nis: Option<f64>,
    pub(super) publish_failures: u64,
    /// Parameter requests that did not decode, per mapping (rmw_fastrtps_cpp's, rmw_cyclonedds_cpp's).
    pub(super) bad_requests: [u64; 2],
    /// INS → corrected p50, p99 and max, µs.
    pub(super) latency_us: Option<[f64; 3]>,
}

/// The estimator's window parameter in force, for the filter status.
pub(super) fn estimator_window(f: &PipelineConfig) -> String {
    match f.estimator {
        EstimatorKind::Jazwinski => f.jazwinski.window.to_string(),
        EstimatorKind::Adaptive => f.adaptive.window.to_string(),
        _ => "none".into(),
    }
}

/// What makes the filter's own status other than healthy.
type Problems = Vec<(Level, String)>;

fn kv(k: impl Into<String>, v: impl Into<String>) -> (String, String) {
    (k.into(), v.into())
}

/// The statuses of one report: one per input, the QoS, one per enabled aid, the bridging, and
/// the filter (which names every problem found in the others, worst first).
pub(super) fn statuses(s: &Snapshot) -> Vec<Status> {
    let mut problems = Problems::new();
    let mut out: Vec<Status> = Vec::new();
    for i in &s.inputs {
        out.push(input_status(s, i, &mut problems));
    }
    out.push(qos_status(s, &mut problems));
    for a in s.filter.aids.iter().filter(|a| a.status.enabled) {
        out.push(aid_status(s, a, &mut problems));
    }
    period_problems(s, &mut problems);
    mode_problems(s, &mut problems);
    out.push(bridging_status(s));
    out.push(filter_status(s, problems));
    out
}

/// Fresh, stale or silent; WARN with more than one publisher; the INS's problems are the filter's.
fn input_status(s: &Snapshot, i: &InputSnapshot, problems: &mut Problems) -> Status {
    let timeout = s.sensor_timeout_s;
    let (level, mut message) = match i.age_s {
        None => (Level::Stale, "no message yet".to_string()),
        Some(a) if a > timeout => (if i.ins { Level::Error } else { Level::Warn }, format!("stale: no message for {a:.1} s")),
        Some(a) => (Level::Ok, format!("fresh ({a:.2} s)")),
    };
    let level = if level == Level::Ok && i.publishers > 1 {
        message =
            format!("{message}; {} publishers on this topic: following one, ignoring {} samples of the others", i.publishers, i.ignored);
        Level::Warn
    } else {
        level
    };
    if i.ins {
        ins_problems(i, timeout, problems);
    }
    let bad = i.malformed + i.rejected + i.late + i.lost;
    if level == Level::Ok && bad > 0 {
        message = format!("{message}; {bad} refused so far");
    }
    Status { level, name: format!("{}: input {}", s.node, i.topic), message, hardware_id: i.topic.clone(), values: input_values(i) }
}

fn ins_problems(i: &InputSnapshot, timeout: f64, problems: &mut Problems) {
    match i.age_s {
        Some(a) if a > timeout => problems.push((Level::Error, format!("no INS for {a:.1} s: nothing to correct"))),
        None => problems.push((Level::Error, "no INS yet".into())),
        _ => {}
    }
    if i.publishers > 1 {
        problems.push((Level::Warn, format!("{} INS publishers on {}", i.publishers, i.topic)));
    }
}

fn input_values(i: &InputSnapshot) -> Vec<(String, String)> {
    vec![
        kv("received", i.received.to_string()),
        kv("malformed", i.malformed.to_string()),
        kv("rejected", i.rejected.to_string()),
        kv("late", i.late.to_string()),
        kv("lost", i.lost.to_string()),
        kv("publishers", i.publishers.to_string()),
        kv("ignored", i.ignored.to_string()),
        kv("publisher_switches", i.switches.to_string()),
        kv("age_s", i.age_s.map(|a| format!("{a:.3}")).unwrap_or_else(|| "inf".into())),
        kv("rate_hz", format!("{:.1}", i.rate_hz)),
    ]
}

/// Peers that cannot match one of our endpoints: WARN with the topic, both QoS and the
/// parameter that fixes it; an input affected is also a problem of the filter's.
fn qos_status(s: &Snapshot, problems: &mut Problems) -> Status {
    let current = &s.qos.mismatches;
    for m in current.iter().filter(|m| m.role == Role::Subscription) {
        problems.push((Level::Warn, format!("a publisher on {} cannot match this node's QoS", m.topic)));
    }
    let mut values = vec![kv("incompatible_now", current.len().to_string()), kv("incompatible_total", s.qos.total.to_string())];
    values.extend(s.qos.served.iter().map(|(t, n)| kv(format!("{t} best_effort_publishers"), n.to_string())));
    values.extend(current.iter().map(|m| kv(format!("{} {}", m.topic, m.role.key()), m.explain())));
    let (level, message) = match current.as_slice() {
        [] => (Level::Ok, "every matched peer's QoS is compatible".to_string()),
        [m] => (Level::Warn, m.explain()),
        [m, rest @ ..] => (Level::Warn, format!("{} (and {} more)", m.explain(), rest.len())),
    };
    Status { level, name: format!("{}: qos", s.node), message, hardware_id: s.fqn.clone(), values }
}

/// One status per aid source (PX4's aid-source status): what it fused, what it rejected, why.
fn aid_status(s: &Snapshot, aid: &AidSnapshot, problems: &mut Problems) -> Status {
    let a = &aid.status;
    let standby = aid.kind == AidId::Precession && s.filter.mode != Mode::Autonomous;
    let (health, message) = a.health(standby, s.filter.horizon_s);
    let level = match health {
        AidHealth::Ok => Level::Ok,
        AidHealth::Warn => Level::Warn,
        AidHealth::Stale => Level::Stale,
    };
    if a.rejecting() {
        let why = a.last_rejection.as_ref().map(|r| r.describe()).unwrap_or_default();
        problems.push((Level::Warn, format!("{} rejected {} samples in a row ({why})", a.name, a.consecutive_rejections)));
    }
    if a.clock_ahead_run > 0 {
        problems
            .push((Level::Warn, format!("{} stamped ahead of the INS time base: {} samples in a row held out", a.name, a.clock_ahead_run)));
    }
    Status { level, name: format!("{}: aid {}", s.node, a.name), message, hardware_id: a.name.to_string(), values: a.key_values() }
}

/// The filter over the last period: refused steps, dropped outliers, a recent restart.
fn period_problems(s: &Snapshot, problems: &mut Problems) {
    let (c, p) = (&s.filter.counters, &s.counters_at_report);
    if c.refused_steps > p.refused_steps && c.fused == p.fused {
        problems.push((
            Level::Error,
            format!("every update refused in the last period ({} steps; state kept)", c.refused_steps - p.refused_steps),
        ));
    } else if c.refused_steps > p.refused_steps {
        problems
            .push((Level::Warn, format!("{} estimator steps refused in the last period (state kept)", c.refused_steps - p.refused_steps)));
    }
    if c.time_outliers > p.time_outliers {
        problems.push((
            Level::Warn,
            format!("{} inputs stamped off the INS time base dropped in the last period", c.time_outliers - p.time_outliers),
        ));
    }
    if s.since_reset.is_some_and(|t| t < RESTART_WARN) {
        problems.push((Level::Warn, "estimator restarted on a new INS time base within the last 10 s".into()));
    }
}

/// The aids a mode says it is fusing.
fn claims(mode: Mode) -> &'static [AidId] {
    match mode {
        Mode::Gnss => &[AidId::GnssVelocity],
        Mode::Diss => &[AidId::Diss],
        Mode::GnssDiss => &[AidId::GnssVelocity, AidId::Diss],
        Mode::Autonomous => &[AidId::Precession],
        Mode::InsOnly => &[],
    }
}

/// Autonomous mode refused for the precession angles; a mode naming an aid that is not being fused.
fn mode_problems(s: &Snapshot, problems: &mut Problems) {
    let f = &s.filter;
    if f.mode == Mode::InsOnly && s.autonomous_enabled && f.precession_refused {
        problems.push((Level::Warn, format!("autonomous mode unavailable: {}", f.mode_reason)));
    }
    let fresh = |k: AidId| f.aids.iter().any(|a| a.kind == k && f.horizon_s - a.status.last_fused_s <= s.aid_timeout_s + 1e-6);
    for &k in claims(f.mode) {
        if !fresh(k) {
            let msg = format!("mode {} claims {}, which has not been fused within aid_timeout_s", f.mode.name(), k.name());
            problems.push((Level::Warn, msg));
        }
    }
}

/// The outage bridging: WARN when an outage is bridged by prediction although GMDH is configured.
fn bridging_status(s: &Snapshot) -> Status {
    let b = &s.filter.bridging;
    let (level, message) = if s.filter.mode == Mode::InsOnly && s.filter.bridging_by_forecast && !b.active {
        (Level::Warn, format!("outage bridged by prediction alone: {}", b.summary))
    } else if b.active {
        (Level::Ok, format!("outage bridged by the GMDH forecast: {}", b.summary))
    } else {
        (Level::Ok, b.summary.clone())
    };
    let reg = |c: usize| format!("{:.4}", b.regularity[c]);
    let values = vec![
        kv("method", b.method),
        kv("active", b.active.to_string()),
        kv("model_age_s", format!("{:.1}", b.model_age_s)),
        kv("regularity_dvx", reg(0)),
        kv("regularity_dvy", reg(1)),
        kv("builds", b.builds.to_string()),
        kv("components_refused", b.refused.to_string()),
        kv("last_build_us", b.last_build_us.to_string()),
        kv("history_s", format!("{:.0}", b.history_s)),
    ];
    Status { level, name: format!("{}: bridging", s.node), message, hardware_id: s.fqn.clone(), values }
}

/// The filter: the worst problem's level, every problem named (worst first), or healthy.
fn filter_status(s: &Snapshot, mut problems: Problems) -> Status {
    problems.sort_by_key(|p| std::cmp::Reverse(p.0));
    let level = problems.first().map_or(Level::Ok, |p| p.0);
    let message =
        if problems.is_empty() { "healthy".to_string() } else { problems.iter().map(|p| p.1.clone()).collect::<Vec<_>>().join("; ") };
    Status { level, name: format!("{}: filter", s.node), message, hardware_id: s.fqn.clone(), values: filter_values(s) }
}

fn filter_values(s: &Snapshot) -> Vec<(String, String)> {
    let (f, c) = (&s.filter, &s.filter.counters);
    let lat = |k: usize| s.latency_us.map(|l| format!("{:.1}", l[k])).unwrap_or_else(|| "none".into());
    vec![
        kv("estimator", f.estimator.clone()),
        kv("mode", f.mode.name()),
        kv("mode_reason", f.mode_reason.clone()),
        kv("mode_time_s", format!("{:.3}", f.mode_time_s)),
        kv("window", s.window.clone()),
        kv("inputs_accepted", c.accepted.to_string()),
        kv("fused", c.fused.to_string()),
        kv("late", c.late.to_string()),
        kv("rejected_input", c.rejected_input.to_string()),
        kv("refused_steps", c.refused_steps.to_string()),
        kv("gated", c.gated.to_string()),
        kv("duplicates", c.duplicates.to_string()),
        kv("time_outliers", c.time_outliers.to_string()),
        kv("clock_ahead", c.clock_ahead.to_string()),
        kv("resets", c.resets.to_string()),
        kv("requested_resets", c.requested_resets.to_string()),
        kv("reconfigurations", c.reconfigurations.to_string()),
        kv("estimate_time_s", format!("{:.3}", f.horizon_s)),
        kv("last_nis", s.last_nis.map(|e| format!("{e:.3}")).unwrap_or_else(|| "none".into())),
        kv("publish_failures", s.publish_failures.to_string()),
        kv("parameter_requests_not_fastrtps", s.bad_requests[0].to_string()),
        kv("parameter_requests_not_cyclonedds", s.bad_requests[1].to_string()),
        kv("ins_to_corrected_p50_us", lat(0)),
        kv("ins_to_corrected_p99_us", lat(1)),
        kv("ins_to_corrected_max_us", lat(2)),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::aid::Rejection;

    /// An enabled aid that last fused at `last_fused_s` (never: −∞, nothing received).
    fn aid(kind: AidId, last_fused_s: f64) -> AidSnapshot {
        let mut status = AidStatus::new(kind, true);
        if last_fused_s.is_finite() {
            (status.received, status.fused, status.last_fused_s) = (50, 50, last_fused_s);
        }
        AidSnapshot { kind, status }
    }

    fn input(topic: &str, ins: bool) -> InputSnapshot {
        InputSnapshot { topic: topic.into(), ins, age_s: Some(0.01), publishers: 1, received: 100, rate_hz: 100.0, ..Default::default() }
    }

    /// GNSS-aided, every input fresh, the precession aid on standby.
    fn healthy() -> Snapshot {
        let bridging = BridgingStatus { method: "predict", summary: "no model yet".into(), ..Default::default() };
        Snapshot {
            node: "nav_correction_node".into(),
            fqn: "/nav_correction_node".into(),
            sensor_timeout_s: 2.0,
            aid_timeout_s: 1.0,
            autonomous_enabled: true,
            window: "none".into(),
            inputs: vec![input("/ins/solution", true), input("/gnss/velocity", false), input("/gyro/precession_angles", false)],
            qos: QosSnapshot::default(),
            filter: FilterSnapshot {
                estimator: "kalman".into(),
                mode: Mode::Gnss,
                mode_reason: "gnss_velocity fused".into(),
                mode_time_s: 3.0,
                precession_refused: false,
                horizon_s: 10.0,
                counters: Counters { accepted: 1000, fused: 100, ..Default::default() },
                aids: vec![aid(AidId::GnssVelocity, 9.9), aid(AidId::Diss, f64::NEG_INFINITY), aid(AidId::Precession, f64::NEG_INFINITY)],
                bridging,
                bridging_by_forecast: false,
            },
            counters_at_report: Counters { accepted: 900, fused: 90, ..Default::default() },
            since_reset: None,
            last_nis: Some(1.5),
            publish_failures: 0,
            bad_requests: [0; 2],
            latency_us: Some([10.0, 20.0, 30.0]),
        }
    }

    fn find<'a>(v: &'a [Status], suffix: &str) -> &'a Status {
        v.iter().find(|s| s.name.ends_with(suffix)).unwrap_or_else(|| panic!("no status `{suffix}` in {v:#?}"))
    }

    fn value<'a>(s: &'a Status, key: &str) -> &'a str {
        &s.values.iter().find(|(k, _)| k == key).unwrap_or_else(|| panic!("no `{key}` in {s:?}")).1
    }

    fn filter(s: &Snapshot) -> Status {
        find(&statuses(s), ": filter").clone()
    }

    fn mismatch(topic: &str, role: Role) -> Mismatch {
        let fix = Some(format!("qos_overrides.{topic}.{}.reliability: best_effort", role.key()));
        Mismatch {
            topic: topic.into(),
            role,
            policy: "reliability",
            ours: "reliable/volatile".into(),
            theirs: "best_effort/volatile".into(),
            fix,
        }
    }

    #[test]
    fn the_report_reads_every_aid_counter_the_node_publishes() {
        // what /diagnostics carries, read as `navc plot` reads it (report::AID_COUNTER_KEYS)
        let status = statuses(&healthy()).into_iter().map(super::super::publish::diagnostic_status).collect();
        let msg = crate::wire::msg::DiagnosticArray { header: crate::wire::convert::header(12.0, ""), status };
        let mut f = crate::report::Flight::default();
        f.push_diagnostics(&msg).unwrap();
        let aids: Vec<&str> = healthy().filter.aids.iter().filter(|a| a.status.enabled).map(|a| a.status.name).collect();
        assert_eq!(f.diagnostics.iter().map(|d| d.source.as_str()).collect::<Vec<_>>(), aids);
        for d in &f.diagnostics {
            assert!(
                d.counters.iter().all(Option::is_some),
                "{}: a counter key the report reads is not published: {:?}",
                d.source,
                d.counters
            );
        }
    }

    #[test]
    fn a_healthy_node_is_ok_everywhere_in_a_fixed_order() {
        let v = statuses(&healthy());
        let names: Vec<&str> = v.iter().map(|s| s.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "nav_correction_node: input /ins/solution",
                "nav_correction_node: input /gnss/velocity",
                "nav_correction_node: input /gyro/precession_angles",
                "nav_correction_node: qos",
                "nav_correction_node: aid gnss_velocity",
                "nav_correction_node: aid diss",
                "nav_correction_node: aid precession",
                "nav_correction_node: bridging",
                "nav_correction_node: filter",
            ]
        );
        let f = find(&v, ": filter");
        assert_eq!((f.level, f.message.as_str()), (Level::Ok, "healthy"));
        assert_eq!(find(&v, "input /ins/solution").message, "fresh (0.01 s)");
        assert_eq!(find(&v, "aid gnss_velocity").message, "fusing (last fused 0.10 s behind the horizon)");
        assert_eq!(find(&v, "aid precession").message, "standby (0 fused while autonomous so far)");
        // an aid that never received a sample is stale, not a problem of the filter's
        assert_eq!(find(&v, "aid diss").level, Level::Stale);
        assert_eq!(value(f, "mode"), "gnss");
        assert_eq!(value(f, "ins_to_corrected_p99_us"), "20.0");
        assert_eq!(value(f, "last_nis"), "1.500");
    }

    #[test]
    fn no_ins_yet_is_a_stale_input_and_a_filter_error() {
        let mut s = healthy();
        s.inputs[0].age_s = None;
        let v = statuses(&s);
        let ins = find(&v, "input /ins/solution");
        assert_eq!((ins.level, ins.message.as_str(), value(ins, "age_s")), (Level::Stale, "no message yet", "inf"));
        let f = find(&v, ": filter");
        assert_eq!((f.level, f.message.as_str()), (Level::Error, "no INS yet"));
    }

    #[test]
    fn a_stale_ins_is_an_error_and_a_stale_aid_input_a_warning_of_its_own() {
        let mut s = healthy();
        s.inputs[0].age_s = Some(3.04);
        s.inputs[1].age_s = Some(2.5);
        let v = statuses(&s);
        let ins = find(&v, "input /ins/solution");
        assert_eq!((ins.level, ins.message.as_str()), (Level::Error, "stale: no message for 3.0 s"));
        let gnss = find(&v, "input /gnss/velocity");
        assert_eq!((gnss.level, gnss.message.as_str()), (Level::Warn, "stale: no message for 2.5 s"));
        let f = find(&v, ": filter");
        assert_eq!((f.level, f.message.as_str()), (Level::Error, "no INS for 3.0 s: nothing to correct"));
        // at the timeout exactly an input is still fresh
        s.inputs[0].age_s = Some(2.0);
        assert_eq!(filter(&s).level, Level::Ok);
    }

    #[test]
    fn refusals_are_named_on_a_fresh_input_and_two_publishers_warn() {
        let mut s = healthy();
        (s.inputs[1].malformed, s.inputs[1].late, s.inputs[1].lost) = (1, 2, 3);
        s.inputs[0].publishers = 2;
        s.inputs[0].ignored = 7;
        let v = statuses(&s);
        assert_eq!(find(&v, "input /gnss/velocity").message, "fresh (0.01 s); 6 refused so far");
        let ins = find(&v, "input /ins/solution");
        assert_eq!(
            (ins.level, ins.message.as_str()),
            (Level::Warn, "fresh (0.01 s); 2 publishers on this topic: following one, ignoring 7 samples of the others")
        );
        let f = find(&v, ": filter");
        assert_eq!((f.level, f.message.as_str()), (Level::Warn, "2 INS publishers on /ins/solution"));
    }

    #[test]
    fn refused_precession_angles_make_autonomous_mode_unavailable() {
        let mut s = healthy();
        s.filter.mode = Mode::InsOnly;
        s.filter.mode_reason = "external velocity lost; precession angles refused: tilted".into();
        s.filter.precession_refused = true;
        let f = filter(&s);
        assert_eq!(
            (f.level, f.message.as_str()),
            (Level::Warn, "autonomous mode unavailable: external velocity lost; precession angles refused: tilted")
        );
        // not a problem with the autonomous mode disabled, nor for another reason
        s.autonomous_enabled = false;
        assert_eq!(filter(&s).message, "healthy");
        s.autonomous_enabled = true;
        s.filter.precession_refused = false;
        assert_eq!(filter(&s).message, "healthy");
        // nor in an aided mode
        s.filter.precession_refused = true;
        s.filter.mode = Mode::Gnss;
        assert_eq!(filter(&s).message, "healthy");
    }

    #[test]
    fn an_aid_locked_out_by_rejections_warns_and_says_why() {
        let mut s = healthy();
        let gnss = &mut s.filter.aids[0].status;
        gnss.consecutive_rejections = 5;
        gnss.last_rejection = Some(Rejection::Gated);
        let v = statuses(&s);
        let a = find(&v, "aid gnss_velocity");
        assert_eq!((a.level, a.message.as_str()), (Level::Warn, "rejecting: 5 in a row, last gated by the innovation test"));
        assert_eq!(value(a, "last_rejection"), "gated by the innovation test");
        let f = find(&v, ": filter");
        assert_eq!(
            (f.level, f.message.as_str()),
            (Level::Warn, "gnss_velocity rejected 5 samples in a row (gated by the innovation test)")
        );
        // one short of the lock-out: still fusing
        s.filter.aids[0].status.consecutive_rejections = 4;
        assert_eq!(find(&statuses(&s), "aid gnss_velocity").level, Level::Ok);
    }

    #[test]
    fn the_precession_aid_is_on_standby_outside_autonomous_mode_unless_locked_out() {
        let mut s = healthy();
        s.filter.aids[2].status.received = 10;
        s.filter.aids[2].status.consecutive_rejections = 5;
        assert_eq!(find(&statuses(&s), "aid precession").level, Level::Warn);
        // in autonomous mode it is judged as any aid: received, nothing fused
        s.filter.aids[2].status.consecutive_rejections = 0;
        s.filter.mode = Mode::Autonomous;
        let v = statuses(&s);
        let p = find(&v, "aid precession");
        assert_eq!((p.level, p.message.as_str()), (Level::Warn, "nothing fused yet"));
        assert_eq!(find(&v, ": filter").message, "mode autonomous claims precession, which has not been fused within aid_timeout_s");
    }

    #[test]
    fn a_mode_claiming_an_aid_not_fused_within_the_timeout_warns() {
        let mut s = healthy();
        s.filter.mode = Mode::GnssDiss;
        let f = filter(&s);
        assert_eq!(
            (f.level, f.message.as_str()),
            (Level::Warn, "mode gnss_diss claims diss, which has not been fused within aid_timeout_s")
        );
        // fused exactly aid_timeout_s behind the horizon still counts
        s.filter.aids[1] = aid(AidId::Diss, 9.0);
        assert_eq!(filter(&s).message, "healthy");
        s.filter.aids[0].status.last_fused_s = 8.9;
        assert_eq!(filter(&s).message, "mode gnss_diss claims gnss_velocity, which has not been fused within aid_timeout_s");
        // an aid disabled gives no status, yet the claim is still checked against it
        s.filter.aids[0].status.enabled = false;
        let v = statuses(&s);
        assert!(v.iter().all(|x| !x.name.ends_with("aid gnss_velocity")));
        assert_eq!(find(&v, ": filter").level, Level::Warn);
    }

    #[test]
    fn a_qos_mismatch_warns_and_an_input_affected_is_a_problem_of_the_filter() {
        let mut s = healthy();
        s.qos.mismatches = vec![mismatch("/nav/corrected", Role::Publisher)];
        s.qos.total = 3;
        let v = statuses(&s);
        let q = find(&v, ": qos");
        assert_eq!(q.level, Level::Warn);
        assert_eq!(q.message, s.qos.mismatches[0].explain());
        assert_eq!((value(q, "incompatible_now"), value(q, "incompatible_total")), ("1", "3"));
        assert_eq!(value(q, "/nav/corrected publisher"), s.qos.mismatches[0].explain());
        // an output's subscriber that cannot match is not the filter's problem
        assert_eq!(find(&v, ": filter").message, "healthy");
        s.qos.mismatches.push(mismatch("/ins/solution", Role::Subscription));
        s.qos.served = vec![("/gnss/velocity".into(), 2)];
        let v = statuses(&s);
        let q = find(&v, ": qos");
        assert_eq!(q.message, format!("{} (and 1 more)", s.qos.mismatches[0].explain()));
        assert_eq!(value(q, "/gnss/velocity best_effort_publishers"), "2");
        let f = find(&v, ": filter");
        assert_eq!((f.level, f.message.as_str()), (Level::Warn, "a publisher on /ins/solution cannot match this node's QoS"));
        s.qos.mismatches.clear();
        assert_eq!(find(&statuses(&s), ": qos").message, "every matched peer's QoS is compatible");
    }

    #[test]
    fn refused_steps_over_the_period_warn_or_error_and_the_worst_problem_comes_first() {
        let mut s = healthy();
        s.filter.counters.refused_steps = 3;
        s.filter.counters.time_outliers = 2;
        let f = filter(&s);
        assert_eq!(
            (f.level, f.message.as_str()),
            (Level::Warn, "3 estimator steps refused in the last period (state kept); 2 inputs stamped off the INS time base dropped in the last period")
        );
        // nothing fused over the period: every update refused, an ERROR named before the WARNs
        s.filter.counters.fused = s.counters_at_report.fused;
        s.inputs[0].publishers = 2;
        let f = filter(&s);
        assert_eq!(f.level, Level::Error);
        assert_eq!(
            f.message,
            "every update refused in the last period (3 steps; state kept); 2 INS publishers on /ins/solution; \
             2 inputs stamped off the INS time base dropped in the last period"
        );
        // what the previous report already counted is not a problem again
        s.counters_at_report = s.filter.counters;
        s.inputs[0].publishers = 1;
        assert_eq!(filter(&s).message, "healthy");
    }

    #[test]
    fn a_restart_warns_for_ten_seconds() {
        let mut s = healthy();
        s.since_reset = Some(Duration::from_secs(9));
        let f = filter(&s);
        assert_eq!((f.level, f.message.as_str()), (Level::Warn, "estimator restarted on a new INS time base within the last 10 s"));
        s.since_reset = Some(Duration::from_secs(10));
        assert_eq!(filter(&s).message, "healthy");
    }

    #[test]
    fn an_outage_bridged_by_prediction_alone_while_gmdh_is_configured_warns() {
        let mut s = healthy();
        s.filter.mode = Mode::InsOnly;
        s.filter.bridging_by_forecast = true;
        let v = statuses(&s);
        let b = find(&v, ": bridging");
        assert_eq!((b.level, b.message.as_str()), (Level::Warn, "outage bridged by prediction alone: no model yet"));
        s.filter.bridging.active = true;
        let b = find(&statuses(&s), ": bridging").clone();
        assert_eq!((b.level, b.message.as_str()), (Level::Ok, "outage bridged by the GMDH forecast: no model yet"));
        s.filter.bridging_by_forecast = false;
        s.filter.bridging.active = false;
        assert_eq!(find(&statuses(&s), ": bridging").level, Level::Ok);
    }

    #[test]
    fn the_window_is_the_estimators_own() {
        let mut f = PipelineConfig::default();
        assert_eq!(estimator_window(&f), "none");
        f.estimator = EstimatorKind::Jazwinski;
        f.jazwinski.window = 30;
        assert_eq!(estimator_window(&f), "30");
    }
}
