//! The per-topic QoS override keys of both nodes, the ROS 2 way
//! (`qos_overrides.<topic>.<publisher|subscription>.<policy>`), and their check against the
//! endpoints a node has. Pure: the profiles they make are `ros::qos`'s.

use super::ParamError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// `reliability` of an override, spelled as in ROS 2.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ReliabilityKind {
    Reliable,
    BestEffort,
    /// The node's default for this endpoint.
    SystemDefault,
}

/// `durability` of an override, spelled as in ROS 2.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DurabilityKind {
    Volatile,
    TransientLocal,
    SystemDefault,
}

/// `history` of an override, spelled as in ROS 2.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HistoryKind {
    KeepLast,
    KeepAll,
    SystemDefault,
}

/// The policies one endpoint overrides; an unset policy keeps the node's default.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EndpointOverride {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub reliability: Option<ReliabilityKind>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub durability: Option<DurabilityKind>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub history: Option<HistoryKind>,
    /// Keep-last depth, samples (1..=10000).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub depth: Option<u32>,
}

/// `qos_overrides.<topic>`: the topic's subscription and/or publisher of this node.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TopicOverride {
    #[serde(skip_serializing_if = "Option::is_none")]
    pub subscription: Option<EndpointOverride>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub publisher: Option<EndpointOverride>,
}

/// By fully qualified topic name after remapping (`/ins/solution`, `/nav_correction_node/parameter_request`).
pub type QosOverrides = BTreeMap<String, TopicOverride>;

/// Which side of a topic an endpoint of ours is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Role {
    Subscription,
    Publisher,
}

impl Role {
    pub fn key(self) -> &'static str {
        match self {
            Role::Subscription => "subscription",
            Role::Publisher => "publisher",
        }
    }
}

/// Refuse overrides of topics this node has no such endpoint on, and depths out of range; the
/// error names the parameter (`qos_overrides./ins/solution.subscription.depth`).
pub fn validate(overrides: &QosOverrides, endpoints: &[(String, Role)]) -> Result<(), ParamError> {
    for (topic, t) in overrides {
        for (role, o) in [(Role::Subscription, &t.subscription), (Role::Publisher, &t.publisher)] {
            let Some(o) = o else { continue };
            let key = format!("qos_overrides.{topic}.{}", role.key());
            if !endpoints.iter().any(|(n, r)| n == topic && *r == role) {
                let mine: Vec<&str> = endpoints.iter().filter(|(_, r)| *r == role).map(|(n, _)| n.as_str()).collect();
                return Err(ParamError::Param {
                    name: key,
                    why: format!("this node has no {} on `{topic}` (its {}s: {})", role.key(), role.key(), mine.join(", ")),
                });
            }
            if let Some(d) = o.depth {
                if !(1..=10_000).contains(&d) {
                    return Err(ParamError::Param { name: format!("{key}.depth"), why: format!("must be in 1..=10000 (got {d})") });
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn o(yaml: &str) -> EndpointOverride {
        serde_yaml_ng::from_str(yaml).unwrap()
    }

    // See issue 19.
    #[test]
    fn unknown_policies_and_values_are_refused() {
        assert!(serde_yaml_ng::from_str::<EndpointOverride>("reliabilty: reliable").is_err());
        assert!(serde_yaml_ng::from_str::<EndpointOverride>("reliability: sometimes").is_err());
        assert!(serde_yaml_ng::from_str::<TopicOverride>("subscriber: {depth: 1}").is_err());
    }

    // See issue 19.
    #[test]
    fn validation_names_the_parameter() {
        let eps = vec![("/ins/solution".to_string(), Role::Subscription), ("/nav/corrected".to_string(), Role::Publisher)];
        let mut ov = QosOverrides::new();
        ov.insert("/ins/solution".into(), TopicOverride { subscription: Some(o("depth: 10")), publisher: None });
        assert!(validate(&ov, &eps).is_ok());
        ov.insert("/ins/solution".into(), TopicOverride { subscription: None, publisher: Some(o("depth: 10")) });
        let e = validate(&ov, &eps).unwrap_err().to_string();
        assert!(e.contains("qos_overrides./ins/solution.publisher") && e.contains("/nav/corrected"), "{e}");
        let mut ov = QosOverrides::new();
        ov.insert("/nav/corrected".into(), TopicOverride { subscription: None, publisher: Some(o("depth: 0")) });
        let e = validate(&ov, &eps).unwrap_err().to_string();
        assert!(e.contains("qos_overrides./nav/corrected.publisher.depth"), "{e}");
        let mut ov = QosOverrides::new();
        ov.insert("/imu".into(), TopicOverride { subscription: Some(o("depth: 5")), publisher: None });
        assert!(validate(&ov, &eps).unwrap_err().to_string().contains("qos_overrides./imu.subscription"));
    }
}
