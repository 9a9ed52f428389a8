//! Per-endpoint QoS: the nodes' defaults, the profiles the per-topic overrides make (their keys,
//! `qos_overrides.<topic>.<publisher|subscription>.<policy>`, are [`crate::params::qos`]'s), and a watch over the
//! participant's status events that names every peer whose QoS cannot match, with the
//! parameter that fixes it. A mismatch is never silent: DDS simply does not connect the two.

use crate::params::qos::{DurabilityKind, EndpointOverride, HistoryKind, ReliabilityKind, Role};
use ros2_client::dds::rustdds;
use ros2_client::qos::{Durability, History, Reliability, WhenFull};
use ros2_client::QosProfile;
use std::collections::BTreeMap;
use std::time::Duration;

/// How long a reliable publisher waits for a full send window before the sample counts as dropped.
const WHEN_FULL: WhenFull = WhenFull::Wait(Duration::from_millis(100));

/// A reliable, volatile, keep-last(depth) profile: what every output and the request/response
/// topics use by default (a reliable writer serves reliable and best-effort readers alike).
pub fn reliable(depth: u32) -> QosProfile {
    QosProfile::subscription_default()
        .reliability(Reliability::Reliable { when_full: WHEN_FULL })
        .durability(Durability::Volatile)
        .history(History::KeepLast { depth: depth as usize })
}

/// A best-effort, volatile, keep-last(depth) profile: the sensor inputs' companion readers and
/// /clock (a best-effort reader matches reliable and `qos_profile_sensor_data` writers alike).
pub fn best_effort(depth: u32) -> QosProfile {
    reliable(depth).reliability(Reliability::BestEffort)
}

/// `base` with the override's policies applied.
pub fn apply(base: &QosProfile, o: Option<&EndpointOverride>, default_depth: u32) -> QosProfile {
    let Some(o) = o else { return base.clone() };
    let mut p = base.clone();
    match o.reliability {
        Some(ReliabilityKind::Reliable) => p.reliability = Reliability::Reliable { when_full: WHEN_FULL },
        Some(ReliabilityKind::BestEffort) => p.reliability = Reliability::BestEffort,
        Some(ReliabilityKind::SystemDefault) | None => {}
    }
    match o.durability {
        Some(DurabilityKind::Volatile) => p.durability = Durability::Volatile,
        Some(DurabilityKind::TransientLocal) => p.durability = Durability::TransientLocal,
        Some(DurabilityKind::SystemDefault) | None => {}
    }
    let depth = o.depth.unwrap_or(match base.history {
        History::KeepLast { depth } => depth as u32,
        History::KeepAll => default_depth,
    });
    p.history = match (o.history, base.history) {
        (Some(HistoryKind::KeepAll), _) => History::KeepAll,
        (Some(HistoryKind::KeepLast), _) | (Some(HistoryKind::SystemDefault) | None, History::KeepLast { .. }) => {
            History::KeepLast { depth: depth as usize }
        }
        (Some(HistoryKind::SystemDefault) | None, History::KeepAll) => History::KeepAll,
    };
    p
}

/// The profile in ROS 2's words: `best_effort/volatile/keep_last(1000)`.
pub fn describe(p: &QosProfile) -> String {
    describe_with(p, true)
}

/// A peer's profile as discovery announces it: without history, which DDS does not announce.
pub fn describe_remote(p: &QosProfile) -> String {
    describe_with(p, false)
}

fn describe_with(p: &QosProfile, with_history: bool) -> String {
    let r = match p.reliability {
        Reliability::Reliable { .. } => "reliable",
        Reliability::BestEffort => "best_effort",
    };
    let d = match p.durability {
        Durability::Volatile => "volatile",
        Durability::TransientLocal => "transient_local",
    };
    let h = match p.history {
        History::KeepLast { depth } => format!("keep_last({depth})"),
        History::KeepAll => "keep_all".into(),
    };
    let mut s = if with_history { format!("{r}/{d}/{h}") } else { format!("{r}/{d}") };
    if let Some(x) = p.deadline {
        s.push_str(&format!("/deadline {:.3} s", x.as_secs_f64()));
    }
    if let Some(x) = p.liveliness_lease {
        s.push_str(&format!("/liveliness lease {:.3} s", x.as_secs_f64()));
    }
    s
}

fn policy_name(p: PolicyId) -> &'static str {
    use rustdds::qos::QosPolicyId as Q;
    match p {
        Q::Durability => "durability",
        Q::Presentation => "presentation",
        Q::Deadline => "deadline",
        Q::LatencyBudget => "latency_budget",
        Q::Ownership => "ownership",
        Q::Liveliness => "liveliness",
        Q::TimeBasedFilter => "time_based_filter",
        Q::Reliability => "reliability",
        Q::DestinationOrder => "destination_order",
        Q::History => "history",
        Q::ResourceLimits => "resource_limits",
        Q::Lifespan => "lifespan",
        Q::Representation => "data_representation",
        Q::Property => "property",
    }
}

type PolicyId = rustdds::qos::QosPolicyId;

/// What to set so our endpoint matches the peer: the parameter and value, or `None` when only
/// the peer can change (a policy this node does not override).
pub fn fix(topic: &str, role: Role, policy: PolicyId) -> Option<String> {
    use rustdds::qos::QosPolicyId as Q;
    let value = match (role, policy) {
        // a reader asks at most what the writer offers: reliable > best_effort, transient_local > volatile
        (Role::Subscription, Q::Reliability) => "best_effort",
        (Role::Subscription, Q::Durability) => "volatile",
        (Role::Publisher, Q::Reliability) => "reliable",
        (Role::Publisher, Q::Durability) => "transient_local",
        _ => return None,
    };
    Some(format!("qos_overrides.{topic}.{}.{}: {value}", role.key(), policy_name(policy)))
}

/// One peer endpoint that cannot match one of ours.
#[derive(Clone, Debug, PartialEq)]
pub struct Mismatch {
    pub topic: String,
    pub role: Role,
    pub policy: &'static str,
    pub ours: String,
    pub theirs: String,
    /// `qos_overrides.…: value`, or `None` when the peer must change.
    pub fix: Option<String>,
}

impl Mismatch {
    /// The sentence the log and /diagnostics give.
    pub fn explain(&self) -> String {
        let (peer, we) = match self.role {
            Role::Subscription => ("a publisher", "this node's subscription requests"),
            Role::Publisher => ("a subscription", "this node's publisher offers"),
        };
        let how = match &self.fix {
            Some(f) => format!("set {f} (parameter file, or -p {})", f.replacen(": ", ":=", 1)),
            None => format!("this node does not override {}: change the peer's QoS", self.policy),
        };
        let offers = if self.role == Role::Subscription { "offers" } else { "requests" };
        format!(
            "{}: {peer} {offers} {} but {we} {} — incompatible {}, no data flows; {how}",
            self.topic, self.theirs, self.ours, self.policy
        )
    }
}

/// What a status event tells about a peer, to be logged once.
#[derive(Clone, Debug, PartialEq)]
pub enum Notice {
    /// A peer that cannot match one of our endpoints: no data flows.
    Mismatch(Mismatch),
    /// A publisher the reliable reader cannot match but its best-effort companion does: its
    /// samples are fused through the companion.
    Companion { topic: String, theirs: String },
}

impl Notice {
    pub fn explain(&self) -> String {
        match self {
            Notice::Mismatch(m) => m.explain(),
            Notice::Companion { topic, theirs } => {
                format!("{topic}: a publisher offers {theirs}; its samples are taken by the best-effort companion reader")
            }
        }
    }
}

/// Our endpoints and the peers that cannot match them, kept from the participant's status events.
#[derive(Default)]
pub struct QosWatch {
    endpoints: BTreeMap<GuidKey, (String, Role, QosProfile)>,
    /// Reliable input readers that have a best-effort companion: the companion's profile.
    companions: BTreeMap<GuidKey, QosProfile>,
    /// The companion readers themselves (their events repeat the reliable reader's).
    companion_readers: std::collections::BTreeSet<GuidKey>,
    /// Remote writers the companions serve, by the topic.
    served: BTreeMap<GuidKey, String>,
    mismatches: BTreeMap<(GuidKey, GuidKey), Mismatch>,
    /// Every mismatch ever seen (a peer that left included).
    pub total: u64,
}

/// A GUID as a sortable key.
type GuidKey = [u8; 16];

fn key(g: rustdds::GUID) -> GuidKey {
    g.to_bytes()
}

impl QosWatch {
    /// Register one of our endpoints.
    pub fn endpoint(&mut self, guid: rustdds::GUID, topic: &str, role: Role, profile: &QosProfile) {
        self.endpoints.insert(key(guid), (topic.to_string(), role, profile.clone()));
    }

    /// Register the best-effort companion of the reliable reader `primary`.
    pub fn companion(&mut self, primary: rustdds::GUID, companion: rustdds::GUID, profile: &QosProfile) {
        self.companions.insert(key(primary), profile.clone());
        self.companion_readers.insert(key(companion));
    }

    /// Whether a companion reader's sample from `writer` is to be fused: the writer is one the
    /// reliable reader cannot match (the reliable reader takes everyone else's samples).
    pub fn served_by_companion(&self, writer: rustdds::GUID) -> bool {
        self.served.contains_key(&key(writer))
    }

    /// Publishers served by the companions now, per topic.
    pub fn served(&self) -> BTreeMap<&str, usize> {
        let mut n = BTreeMap::new();
        for t in self.served.values() {
            *n.entry(t.as_str()).or_insert(0) += 1;
        }
        n
    }

    /// Take one participant status event; what is new is returned (to be logged once).
    pub fn on_event(&mut self, ev: &rustdds::DomainParticipantStatusEvent) -> Option<Notice> {
        use rustdds::DomainParticipantStatusEvent as E;
        let (local, remote, requested, offered) = match ev {
            E::RemoteWriterQosIncompatible { local_reader, remote_writer, requested_qos, offered_qos } => {
                (*local_reader, *remote_writer, requested_qos, offered_qos)
            }
            E::RemoteReaderQosIncompatible { local_writer, remote_reader, requested_qos, offered_qos } => {
                (*local_writer, *remote_reader, requested_qos, offered_qos)
            }
            E::ReaderLost { guid, .. } | E::WriterLost { guid, .. } => {
                let g = key(*guid);
                self.mismatches.retain(|(_, r), _| *r != g);
                self.served.remove(&g);
                return None;
            }
            E::ParticipantLost { id, .. } => {
                let prefix: &[u8] = id.as_ref();
                self.mismatches.retain(|(_, r), _| &r[..12] != prefix);
                self.served.retain(|r, _| &r[..12] != prefix);
                return None;
            }
            _ => return None,
        };
        if self.companion_readers.contains(&key(local)) {
            return None;
        }
        let (topic, role, ours) = self.endpoints.get(&key(local))?.clone();
        let theirs_policies = if role == Role::Subscription { offered } else { requested };
        let theirs = QosProfile::from(theirs_policies.as_ref());
        if let Some(c) = self.companions.get(&key(local)) {
            if first_incompatible(role, c, theirs_policies.as_ref()).is_none() {
                let new = self.served.insert(key(remote), topic.clone()).is_none();
                return new.then(|| Notice::Companion { topic, theirs: describe_remote(&theirs) });
            }
        }
        let policy = first_incompatible(role, &ours, theirs_policies.as_ref());
        let m = Mismatch {
            topic: topic.clone(),
            role,
            policy: policy.map(policy_name).unwrap_or("policy"),
            ours: describe(&ours),
            theirs: describe_remote(&theirs),
            fix: policy.and_then(|p| fix(&topic, role, p)),
        };
        let new = self.mismatches.insert((key(local), key(remote)), m.clone()).is_none();
        if new {
            self.total += 1;
        }
        new.then_some(Notice::Mismatch(m))
    }

    /// The mismatches with peers still present.
    pub fn current(&self) -> impl Iterator<Item = &Mismatch> {
        self.mismatches.values()
    }
}

/// The policy that breaks the match, as DDS's request/offer rules decide it (RustDDS reports it
/// too, but only in its per-endpoint status, which ros2-client does not expose).
fn first_incompatible(role: Role, ours: &QosProfile, theirs: &rustdds::QosPolicies) -> Option<PolicyId> {
    use rustdds::qos::QosPolicyId as Q;
    let theirs = QosProfile::from(theirs);
    let (reader, writer) = if role == Role::Subscription { (ours, &theirs) } else { (&theirs, ours) };
    let reliable = |p: &QosProfile| matches!(p.reliability, Reliability::Reliable { .. });
    let durable = |p: &QosProfile| matches!(p.durability, Durability::TransientLocal);
    if reliable(reader) && !reliable(writer) {
        Some(Q::Reliability)
    } else if durable(reader) && !durable(writer) {
        Some(Q::Durability)
    } else if matches!((reader.deadline, writer.deadline), (Some(r), w) if w.is_none_or(|w| w > r)) {
        Some(Q::Deadline)
    } else if matches!((reader.liveliness_lease, writer.liveliness_lease), (Some(r), w) if w.is_none_or(|w| w > r)) {
        Some(Q::Liveliness)
    } else {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn o(yaml: &str) -> EndpointOverride {
        serde_yaml_ng::from_str(yaml).unwrap()
    }

    // See issue 19.
    #[test]
    fn overrides_replace_only_the_policies_they_name() {
        let base = best_effort(1000);
        assert_eq!(apply(&base, None, 1000), base);
        let p = apply(&base, Some(&o("reliability: reliable\ndepth: 50")), 1000);
        assert_eq!(describe(&p), "reliable/volatile/keep_last(50)");
        let p = apply(&base, Some(&o("durability: transient_local\nhistory: keep_all")), 1000);
        assert_eq!(describe(&p), "best_effort/transient_local/keep_all");
        let p = apply(&base, Some(&o("reliability: system_default\nhistory: system_default")), 1000);
        assert_eq!(p, base);
        // keep_last after keep_all takes the node's depth
        let all = apply(&base, Some(&o("history: keep_all")), 1000);
        assert_eq!(describe(&apply(&all, Some(&o("history: keep_last")), 7)), "best_effort/volatile/keep_last(7)");
    }

    // See issue 19.
    #[test]
    fn the_incompatible_policy_and_its_fix_follow_the_request_offer_rules() {
        use rustdds::{qos::QosPolicyId as Q, QosPolicies};
        let pol = |p: &QosProfile| QosPolicies::from(p);
        // a reliable reader (an override) and a sensor-data writer
        let ours = reliable(10);
        assert_eq!(first_incompatible(Role::Subscription, &ours, &pol(&best_effort(5))), Some(Q::Reliability));
        assert_eq!(
            fix("/ins/solution", Role::Subscription, Q::Reliability).unwrap(),
            "qos_overrides./ins/solution.subscription.reliability: best_effort"
        );
        // our best-effort default reader matches both
        assert_eq!(first_incompatible(Role::Subscription, &best_effort(10), &pol(&reliable(5))), None);
        assert_eq!(first_incompatible(Role::Subscription, &best_effort(10), &pol(&best_effort(5))), None);
        // a transient-local subscriber of a volatile output of ours
        let latched = reliable(1).durability(Durability::TransientLocal);
        assert_eq!(first_incompatible(Role::Publisher, &reliable(1000), &pol(&latched)), Some(Q::Durability));
        assert_eq!(
            fix("/diagnostics", Role::Publisher, Q::Durability).unwrap(),
            "qos_overrides./diagnostics.publisher.durability: transient_local"
        );
        // a deadline we cannot promise: only the peer can change
        let strict = best_effort(1).deadline(Some(Duration::from_millis(10)));
        assert_eq!(first_incompatible(Role::Publisher, &reliable(1000), &pol(&strict)), Some(Q::Deadline));
        assert_eq!(fix("/nav/corrected", Role::Publisher, Q::Deadline), None);
    }

    // See issue 19.
    #[test]
    fn a_mismatch_says_topic_both_qos_and_the_parameter() {
        let m = Mismatch {
            topic: "/ins/solution".into(),
            role: Role::Subscription,
            policy: "reliability",
            ours: describe(&reliable(1000)),
            theirs: describe_remote(&best_effort(5)),
            fix: Some("qos_overrides./ins/solution.subscription.reliability: best_effort".into()),
        };
        let s = m.explain();
        for want in [
            "/ins/solution",
            "offers best_effort/volatile but",
            "reliable/volatile/keep_last(1000)",
            "-p qos_overrides./ins/solution.subscription.reliability:=best_effort",
        ] {
            assert!(s.contains(want), "{want} not in {s}");
        }
    }

    // See issue 19.
    #[test]
    fn a_best_effort_writer_is_served_by_the_companion_and_a_durability_mismatch_is_not() {
        use rustdds::{DomainParticipantStatusEvent as E, QosPolicies, GUID};
        let g = |b: u8| GUID::from_bytes([b; 16]);
        let (primary, companion, be_writer, latched_reader, publisher) = (g(1), g(2), g(3), g(4), g(5));
        let mut w = QosWatch::default();
        w.endpoint(primary, "/ins/solution", Role::Subscription, &reliable(1000));
        w.endpoint(companion, "/ins/solution", Role::Subscription, &best_effort(1000));
        w.companion(primary, companion, &best_effort(1000));
        w.endpoint(publisher, "/nav/corrected", Role::Publisher, &reliable(1000));
        let incompatible_writer = |local: GUID, remote: GUID, offered: &QosProfile| E::RemoteWriterQosIncompatible {
            local_reader: local,
            remote_writer: remote,
            requested_qos: Box::new(QosPolicies::from(&reliable(1000))),
            offered_qos: Box::new(QosPolicies::from(offered)),
        };
        // the reliable reader cannot match a sensor-data writer: the companion serves it, no mismatch
        let n = w.on_event(&incompatible_writer(primary, be_writer, &best_effort(5))).unwrap();
        assert!(matches!(&n, Notice::Companion { topic, .. } if topic == "/ins/solution"), "{n:?}");
        assert!(w.served_by_companion(be_writer) && !w.served_by_companion(g(9)));
        assert_eq!(w.current().count(), 0);
        assert_eq!(w.on_event(&incompatible_writer(primary, be_writer, &best_effort(5))), None, "told once");
        // an output's transient-local subscriber is a mismatch
        let latched = reliable(1).durability(Durability::TransientLocal);
        let ev = E::RemoteReaderQosIncompatible {
            local_writer: publisher,
            remote_reader: latched_reader,
            requested_qos: Box::new(QosPolicies::from(&latched)),
            offered_qos: Box::new(QosPolicies::from(&reliable(1000))),
        };
        assert!(matches!(w.on_event(&ev), Some(Notice::Mismatch(m)) if m.policy == "durability"));
        assert_eq!((w.current().count(), w.total), (1, 1));
        // gone writers are forgotten
        w.on_event(&E::WriterLost { guid: be_writer, reason: rustdds::LostReason::Disposed });
        assert!(!w.served_by_companion(be_writer));
    }
}
