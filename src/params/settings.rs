//! The nodes' parameters as typed settings. Every key is documented here with its default and
//! unit (and annotated in `config/*.yaml`); unknown keys are refused, and every error names the
//! parameter (`filter.estimator`).

use super::file::nest;
use super::qos::{QosOverrides, Role};
use super::ParamError;
use crate::fusion::PipelineConfig;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use serde_yaml_ng::Value;
use std::collections::BTreeMap;

/// `nav_correction_node` parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NodeSettings {
    /// Follow `/clock` (rosgraph_msgs/Clock) instead of the system clock. Default false.
    pub use_sim_time: bool,
    /// Keep-last depth of every endpoint, samples. Default 1000: RustDDS keeps at most
    /// max(64, depth) unread samples per reader, evicting the oldest, so the depth is how long
    /// the node may stall without losing input; it is a cap, not a delay (docs/ros.md, "Depth").
    pub qos_depth: u32,
    /// Per-topic QoS, the ROS 2 way: `qos_overrides.<topic>.<subscription|publisher>.<policy>`
    /// with `reliability` (reliable | best_effort | system_default), `durability` (volatile |
    /// transient_local | system_default), `history` (keep_last | keep_all | system_default) and
    /// `depth`, by the topic's final name. Defaults: each sensor input a reliable reader plus a
    /// best-effort companion that fuses the publishers the reliable one cannot match (setting the
    /// input's reliability removes the companion); `/clock` best effort; everything else
    /// reliable; all volatile, keep-last `qos_depth`. Default: none.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub qos_overrides: QosOverrides,
    /// Frame of the published navigation (REP-105 world-fixed ENU). Default `map`.
    pub frame_id: String,
    /// Body frame of `/nav/odometry`'s twist. Default `base_link`.
    pub child_frame_id: String,
    /// `/diagnostics` period, s. Default 1.0.
    pub diagnostics_period_s: f64,
    /// A sensor with no message for this long (node clock) is reported stale, s. Default 2.0.
    pub sensor_timeout_s: f64,
    /// Two publishers on one input topic: the node follows the first and ignores the others'
    /// samples (counted, WARN in /diagnostics); it follows another only once the followed one has
    /// been silent this long, s (wall clock). Default 0.5.
    pub publisher_timeout_s: f64,
    /// Managed lifecycle (REP-2006): at start, go configure → activate by itself (what a plain
    /// `ros2 run` expects); false = start unconfigured and wait for `~/change_state`. Read-only
    /// while running. Default true (docs/ros.md, "Lifecycle").
    pub autostart: bool,
    /// The estimation pipeline (shared with `navc replay`); see `PipelineConfig` for every key.
    /// `/gnss/fix` is subscribed exactly when `filter.gnss_fix.enabled`; time jumps (a source
    /// restarting, sim → wall time) are `filter.max_gap_s` / `filter.time_jump_s`.
    pub filter: PipelineConfig,
}

impl Default for NodeSettings {
    fn default() -> Self {
        NodeSettings {
            use_sim_time: false,
            qos_depth: 1000,
            qos_overrides: QosOverrides::new(),
            frame_id: "map".into(),
            child_frame_id: "base_link".into(),
            diagnostics_period_s: 1.0,
            sensor_timeout_s: 2.0,
            publisher_timeout_s: 0.5,
            autostart: true,
            filter: PipelineConfig::default(),
        }
    }
}

/// `platform_sim` parameters.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimSettings {
    /// Accepted for launch-file symmetry; the simulator is the clock source. Default false.
    pub use_sim_time: bool,
    /// A built-in scenario name (`cruise`, `manoeuvres`, `gnss_outage`, `doppler_only`,
    /// `autonomous`, `vibration`) or a scenario file path. Default `manoeuvres`.
    pub scenario: String,
    /// Overrides the scenario's seed. Default: the scenario's.
    pub seed: Option<u64>,
    /// Simulated time, s. Default: the scenario's.
    pub duration_s: Option<f64>,
    /// Simulated seconds per wall second (1 = real time). Default 1.0; (0, 10000].
    pub rate_factor: f64,
    /// Truth and INS rate, Hz. Default: the scenario's (100).
    pub truth_rate_hz: Option<f64>,
    /// Publish `/sim/truth` every this many truth ticks (the INS goes out every tick). Default 1.
    pub truth_decimation: u32,
    /// Keep-last depth of every endpoint (all reliable, volatile), samples. Default 10.
    pub qos_depth: u32,
    /// Per-topic QoS of the simulator's publishers (`qos_overrides.<topic>.publisher.<policy>`,
    /// as the node's). Default: none.
    #[serde(skip_serializing_if = "BTreeMap::is_empty")]
    pub qos_overrides: QosOverrides,
    /// Header frame of the sensor topics. Default `map` (ENU); DISS uses `child_frame_id`.
    pub frame_id: String,
    /// Body frame (DISS). Default `base_link`.
    pub child_frame_id: String,
    /// Before playing, wait up to this long for a subscriber of every topic in
    /// `wait_for_topics`, s (wall). Default 10.0; 0 = do not wait.
    pub wait_for_subscriber_s: f64,
    /// The topics that must each have a matched subscriber before the flight starts (names as
    /// published, after remapping; each one of the simulator's). Why more than the INS: the
    /// topics are volatile, so a judge whose `/sim/truth` subscription matches after the start
    /// (Fast DDS discovery takes 0.1–2.7 s here) never sees the first seconds. Default
    /// `[/ins/solution]`; `[]` = do not wait.
    pub wait_for_topics: Vec<String>,
    /// Wall time to keep publishing `/clock` after the scenario ends, so late readers drain, s.
    /// Default 0.5.
    pub linger_s: f64,
}

impl Default for SimSettings {
    fn default() -> Self {
        SimSettings {
            use_sim_time: false,
            scenario: "manoeuvres".into(),
            seed: None,
            duration_s: None,
            rate_factor: 1.0,
            truth_rate_hz: None,
            truth_decimation: 1,
            qos_depth: 10,
            qos_overrides: QosOverrides::new(),
            frame_id: "map".into(),
            child_frame_id: "base_link".into(),
            wait_for_subscriber_s: 10.0,
            wait_for_topics: vec!["/ins/solution".into()],
            linger_s: 0.5,
        }
    }
}

/// `nav_correction_node`'s topics by their names before remapping (`~/` is under the node).
pub mod node_topics {
    pub const INS: &str = "/ins/solution";
    pub const GNSS_VELOCITY: &str = "/gnss/velocity";
    pub const DISS: &str = "/doppler/velocity";
    pub const PRECESSION: &str = "/gyro/precession_angles";
    pub const GNSS_FIX: &str = "/gnss/fix";
    pub const CLOCK: &str = "/clock";
    pub const PARAMETER_REQUEST: &str = "~/parameter_request";
    pub const CORRECTED: &str = "/nav/corrected";
    pub const ODOMETRY: &str = "/nav/odometry";
    pub const ERROR_ESTIMATE: &str = "/nav/error_estimate";
    pub const DIAGNOSTICS: &str = "/diagnostics";
    pub const PARAMETER_RESULT: &str = "~/parameter_result";
}

/// `platform_sim`'s topics (all published) by their names before remapping: INS, precession
/// angles, DISS, GNSS velocity, GNSS fix, truth, clock.
pub const SIM_TOPICS: [&str; 7] =
    ["/ins/solution", "/gyro/precession_angles", "/doppler/velocity", "/gnss/velocity", "/gnss/fix", "/sim/truth", "/clock"];

impl NodeSettings {
    /// Every endpoint the node has with these settings, each topic by its final name
    /// (`name(default)`: resolved against the node, remapped). `qos_overrides` are checked
    /// against these ([`super::qos::validate`]).
    pub fn endpoints(&self, name: impl Fn(&str) -> String) -> Vec<(String, Role)> {
        use node_topics::*;
        let mut e: Vec<(String, Role)> = [INS, GNSS_VELOCITY, DISS, PRECESSION].map(|t| (name(t), Role::Subscription)).into();
        if self.filter.gnss_fix.enabled {
            e.push((name(GNSS_FIX), Role::Subscription));
        }
        if self.use_sim_time {
            e.push((name(CLOCK), Role::Subscription));
        }
        e.push((name(PARAMETER_REQUEST), Role::Subscription));
        e.extend([CORRECTED, ODOMETRY, ERROR_ESTIMATE, DIAGNOSTICS, PARAMETER_RESULT].map(|t| (name(t), Role::Publisher)));
        e
    }
}

impl SimSettings {
    /// The simulator's endpoints, each topic by its final name (`name(default)`).
    pub fn endpoints(name: impl Fn(&str) -> String) -> Vec<(String, Role)> {
        SIM_TOPICS.iter().map(|t| (name(t), Role::Publisher)).collect()
    }
}

fn positive(name: &str, v: f64) -> Result<(), ParamError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ParamError::Param { name: name.into(), why: format!("must be finite and > 0 (got {v})") })
    }
}

fn depth(d: u32) -> Result<(), ParamError> {
    if (1..=10_000).contains(&d) {
        Ok(())
    } else {
        Err(ParamError::Param { name: "qos_depth".into(), why: format!("must be in 1..=10000 (got {d})") })
    }
}

/// Deserialise flat dotted parameters into `T`, naming the parameter of the first error.
pub fn from_params<T: DeserializeOwned>(params: &BTreeMap<String, Value>) -> Result<T, ParamError> {
    let v = nest(params)?;
    serde_path_to_error::deserialize(v).map_err(|e| {
        let path = e.path().to_string();
        ParamError::Param { name: if path == "." { "(all)".into() } else { path }, why: e.into_inner().to_string() }
    })
}

impl NodeSettings {
    pub fn from_params(params: &BTreeMap<String, Value>) -> Result<Self, ParamError> {
        let s: NodeSettings = from_params(params)?;
        s.validate()?;
        Ok(s)
    }

    /// The settings a node process starts with: all validated under `autostart` (an error stops
    /// the node before any DDS participant, as ever); without it all but `filter.*`, which the
    /// lifecycle's `configure` validates (as an rclcpp lifecycle node reads its parameters in
    /// `on_configure`), so a bad pipeline setting is a refused configure, not an exit.
    pub fn at_start(params: &BTreeMap<String, Value>) -> Result<Self, ParamError> {
        let s: NodeSettings = from_params(params)?;
        if s.autostart {
            s.validate()?;
        } else {
            s.validate_node()?;
        }
        Ok(s)
    }

    /// Everything but the pipeline (`filter.*`).
    fn validate_node(&self) -> Result<(), ParamError> {
        depth(self.qos_depth)?;
        positive("diagnostics_period_s", self.diagnostics_period_s)?;
        positive("sensor_timeout_s", self.sensor_timeout_s)?;
        positive("publisher_timeout_s", self.publisher_timeout_s)
    }

    pub fn validate(&self) -> Result<(), ParamError> {
        self.validate_node()?;
        self.filter.validate().map_err(|e| match e {
            crate::fusion::PipelineError::Config(crate::config::ConfigError { key, why }) => {
                ParamError::Param { name: format!("filter.{key}"), why }
            }
            other => ParamError::Param { name: "filter".into(), why: other.to_string() },
        })
    }
}

impl SimSettings {
    pub fn from_params(params: &BTreeMap<String, Value>) -> Result<Self, ParamError> {
        let s: SimSettings = from_params(params)?;
        depth(s.qos_depth)?;
        positive("rate_factor", s.rate_factor)?;
        if s.rate_factor > 10_000.0 {
            return Err(ParamError::Param { name: "rate_factor".into(), why: "must be ≤ 10000".into() });
        }
        if let Some(d) = s.duration_s {
            positive("duration_s", d)?;
        }
        if let Some(r) = s.truth_rate_hz {
            positive("truth_rate_hz", r)?;
        }
        if s.truth_decimation == 0 {
            return Err(ParamError::Param { name: "truth_decimation".into(), why: "must be ≥ 1".into() });
        }
        for (k, v) in [("wait_for_subscriber_s", s.wait_for_subscriber_s), ("linger_s", s.linger_s)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ParamError::Param { name: k.into(), why: "must be finite and ≥ 0".into() });
            }
        }
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(yaml: &str) -> BTreeMap<String, Value> {
        let mut m = BTreeMap::new();
        crate::params::file::params_from_file_text(yaml, "t.yaml", "/nav_correction_node", &mut m).unwrap();
        m
    }

    /// The parameters a shipped file under config/ gives the node `fqn`.
    fn shipped_file(name: &str, fqn: &str) -> BTreeMap<String, Value> {
        let path = format!("{}/config/{name}", env!("CARGO_MANIFEST_DIR"));
        let text = std::fs::read_to_string(&path).unwrap();
        let mut m = BTreeMap::new();
        crate::params::file::params_from_file_text(&text, &path, fqn, &mut m).unwrap();
        m
    }

    #[test]
    fn defaults_and_nested_filter_keys() {
        let s = NodeSettings::from_params(&BTreeMap::new()).unwrap();
        assert_eq!(s, NodeSettings::default());
        let s = NodeSettings::from_params(&params(
            "nav_correction_node:\n  ros__parameters:\n    qos_depth: 20\n    filter:\n      estimator: jazwinski\n      jazwinski:\n        window: 30\n",
        ))
        .unwrap();
        assert_eq!(s.qos_depth, 20);
        assert_eq!(s.filter.estimator, crate::estimate::EstimatorKind::Jazwinski);
        assert_eq!(s.filter.jazwinski.window, 30);
    }

    // See issue 9.
    #[test]
    fn the_annotated_parameter_file_is_exactly_the_defaults() {
        let m = shipped_file("nav_correction_node.yaml", "/nav_correction_node");
        assert_eq!(
            NodeSettings::from_params(&m).unwrap(),
            NodeSettings::default(),
            "config/nav_correction_node.yaml drifted from the defaults"
        );
        // and it names every key: the parameter count equals the defaults' leaf count
        let defaults = serde_yaml_ng::to_value(NodeSettings::default()).unwrap();
        fn leaves(v: &Value) -> usize {
            match v {
                Value::Mapping(m) => m.values().map(leaves).sum(),
                _ => 1,
            }
        }
        assert_eq!(m.len(), leaves(&defaults), "keys in the file: {:?}", m.keys().collect::<Vec<_>>());
    }

    #[test]
    fn the_annotated_simulator_parameter_file_is_exactly_the_defaults() {
        let m = shipped_file("platform_sim.yaml", "/platform_sim");
        assert_eq!(SimSettings::from_params(&m).unwrap(), SimSettings::default(), "config/platform_sim.yaml drifted from the defaults");
        let s = SimSettings::from_params(&params("/**:\n  ros__parameters:\n    wait_for_topics: [/ins/solution, /sim/truth]\n")).unwrap();
        assert_eq!(s.wait_for_topics, vec!["/ins/solution".to_string(), "/sim/truth".to_string()]);
    }

    /// issue 22: the endpoint list both the node and `navc` check `qos_overrides` against.
    #[test]
    fn the_node_has_the_optional_endpoints_its_settings_ask_for() {
        let name = |t: &str| crate::params::file::resolve("/fleet/navc", t);
        let base = NodeSettings::default().endpoints(name);
        assert_eq!(base.len(), 10);
        assert_eq!(base[4], ("/fleet/navc/parameter_request".to_string(), Role::Subscription));
        assert_eq!(base[9], ("/fleet/navc/parameter_result".to_string(), Role::Publisher));
        let mut s = NodeSettings { use_sim_time: true, ..Default::default() };
        s.filter.gnss_fix.enabled = true;
        let all = s.endpoints(name);
        assert_eq!(all.len(), 12);
        assert_eq!(all[4..6], [("/gnss/fix".to_string(), Role::Subscription), ("/clock".to_string(), Role::Subscription)]);
        let sim = SimSettings::endpoints(|t| t.to_string());
        assert_eq!(sim.len(), SIM_TOPICS.len());
        assert!(sim.iter().all(|(_, r)| *r == Role::Publisher));
    }

    #[test]
    fn errors_name_the_parameter() {
        let e = NodeSettings::from_params(&params("/**:\n  ros__parameters:\n    filter:\n      estimatr: bank\n")).unwrap_err();
        assert!(matches!(&e, ParamError::Param { name, .. } if name == "filter.estimatr" || name == "filter"), "{e}");
        assert!(e.to_string().contains("estimatr"), "{e}");
        let e = NodeSettings::from_params(&params("/**:\n  ros__parameters:\n    filter:\n      estimator: best\n")).unwrap_err();
        assert!(matches!(&e, ParamError::Param { name, .. } if name == "filter.estimator"), "{e}");
        let e = NodeSettings::from_params(&params("/**:\n  ros__parameters:\n    qos_depth: 0\n")).unwrap_err();
        assert!(matches!(&e, ParamError::Param { name, .. } if name == "qos_depth"), "{e}");
        let e = NodeSettings::from_params(&params("/**:\n  ros__parameters:\n    filter:\n      max_latency_s: -1.0\n")).unwrap_err();
        assert!(matches!(&e, ParamError::Param { name, .. } if name == "filter.max_latency_s"), "{e}");
        let e =
            NodeSettings::from_params(&params("/**:\n  ros__parameters:\n    filter:\n      jazwinski:\n        window: 0\n")).unwrap_err();
        assert!(matches!(&e, ParamError::Param { name, .. } if name == "filter.jazwinski.window"), "{e}");
        let e = NodeSettings::from_params(&params(
            "/**:\n  ros__parameters:\n    filter:\n      estimator: jazwinski\n      jazwinski:\n        window: 0\n",
        ))
        .unwrap_err();
        assert!(matches!(&e, ParamError::Param { name, .. } if name == "filter.jazwinski.window"), "{e}");
        let e = NodeSettings::from_params(&params(
            "/**:\n  ros__parameters:\n    filter:\n      gnss_velocity:\n        gate:\n          probability: 1.5\n",
        ))
        .unwrap_err();
        assert!(matches!(&e, ParamError::Param { name, .. } if name == "filter.gnss_velocity.gate.probability"), "{e}");
        // the flat key of before the `gate:` group is refused naming its new place (issue 20)
        let e = NodeSettings::from_params(&params("/**:\n  ros__parameters:\n    filter:\n      diss:\n        gate_probability: 0.99\n"))
            .unwrap_err();
        assert!(
            matches!(&e, ParamError::Param { name, why } if name == "filter.diss.gate_probability" && why.contains("`gate.probability` in the same group")),
            "{e}"
        );
        // without autostart a bad pipeline setting waits for `configure`; the rest is refused at start
        let bad_filter = params("/**:\n  ros__parameters:\n    autostart: false\n    filter:\n      max_latency_s: -1.0\n");
        let s = NodeSettings::at_start(&bad_filter).unwrap();
        assert!(matches!(s.validate(), Err(ParamError::Param { name, .. }) if name == "filter.max_latency_s"));
        let e = NodeSettings::at_start(&params("/**:\n  ros__parameters:\n    autostart: false\n    qos_depth: 0\n")).unwrap_err();
        assert!(matches!(&e, ParamError::Param { name, .. } if name == "qos_depth"), "{e}");
        let e = NodeSettings::at_start(&params("/**:\n  ros__parameters:\n    filter:\n      max_latency_s: -1.0\n")).unwrap_err();
        assert!(matches!(&e, ParamError::Param { name, .. } if name == "filter.max_latency_s"), "{e}");
        let e = SimSettings::from_params(&params("/**:\n  ros__parameters:\n    rate_factor: 0\n")).unwrap_err();
        assert!(matches!(&e, ParamError::Param { name, .. } if name == "rate_factor"), "{e}");
    }
}
