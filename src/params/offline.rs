//! What an offline tool (`navc replay`, `navc simulate`) makes of the parameters it is given: the
//! node's own parameter files (`/**:` or node-name sections with `ros__parameters:`, matched as
//! rcl matches them), or the shorthand (a file with no `ros__parameters` anywhere: the tool's keys
//! at its top level), then `-p name:=value` overrides; validated exactly as the node validates its
//! start-up parameters ([`NodeSettings::from_params`], then the `qos_overrides` against the
//! node's endpoints under its default topic names).
//!
//! Every error names where the refused value came from (the file and the shape it was read as, or
//! the `-p`) and the parameter's dotted name, in the node's words (`parameter
//! `filter.estimator`: …`).

use super::file::{flatten, has_ros_parameters, params_from_doc, parse_file, parse_override, resolve, sections};
use super::settings::{NodeSettings, SimSettings};
use super::ParamError;
use serde_yaml_ng::Value;
use std::collections::BTreeMap;
use std::fmt;
use thiserror::Error;

/// How a parameter file was read.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Shape {
    /// The node's own file; the keys of the sections that matched the node.
    NodeFile { sections: Vec<String> },
    /// No `ros__parameters` anywhere: the top level is the node's group `group` (`filter` for
    /// `navc replay`: the `PipelineConfig` keys), or the node's parameters when `group` is empty.
    Shorthand { group: String },
}

impl fmt::Display for Shape {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Shape::NodeFile { sections } => {
                let s: Vec<String> = sections.iter().map(|s| format!("`{s}`")).collect();
                write!(f, "read as the node's parameter file, section {}", s.join(", "))
            }
            Shape::Shorthand { group } if group.is_empty() => {
                write!(f, "read as the shorthand: no `ros__parameters` in it, so its top-level keys are the node's parameters")
            }
            Shape::Shorthand { group } => {
                write!(f, "read as the shorthand: no `ros__parameters` in it, so its top-level keys are the node's `{group}.*`")
            }
        }
    }
}

/// A refused parameter file, `-p` or value.
#[derive(Clone, Debug, Error, PartialEq)]
pub enum OfflineError {
    /// Malformed YAML, a file of the wrong structure, a `-p` without `:=`, a bad node name.
    #[error(transparent)]
    Syntax(ParamError),
    /// A node-shaped file none of whose sections is for this node: rcl would ignore it, so it
    /// would configure nothing.
    #[error(
        "{path}: no section of this parameter file is for the node `{node}` (its sections: {sections}); rcl ignores such a file, so it would configure nothing (name the node with --node-name)"
    )]
    NoSection { path: String, node: String, sections: String },
    /// A value the node refuses; `origin` is the file (and its shape) or the `-p` that gave it.
    #[error("{origin}: {error}")]
    Param { origin: String, error: ParamError },
}

/// The parameters given to one node, as the node would gather them, with where each came from.
#[derive(Clone, Debug)]
pub struct Params {
    node_fqn: String,
    values: BTreeMap<String, Value>,
    /// Parameter → the source that set it last.
    origin: BTreeMap<String, String>,
    /// Every source, in the order given.
    sources: Vec<String>,
}

impl Params {
    /// No parameters yet, for the node `node_fqn` (`/nav_correction_node`).
    pub fn new(node_fqn: &str) -> Self {
        Params { node_fqn: node_fqn.to_string(), values: BTreeMap::new(), origin: BTreeMap::new(), sources: Vec::new() }
    }

    pub fn node_fqn(&self) -> &str {
        &self.node_fqn
    }

    /// The flat parameters (`filter.estimator` → value), files then overrides.
    pub fn values(&self) -> &BTreeMap<String, Value> {
        &self.values
    }

    /// Whether no file or `-p` was given.
    pub fn is_empty(&self) -> bool {
        self.sources.is_empty()
    }

    /// A parameter file's text (`path` names it in errors): the node's shape when a
    /// `ros__parameters` key is anywhere in it, else the shorthand for the node's group
    /// `shorthand_group` (`""`: the node's parameters themselves). Returns the shape read.
    pub fn add_file(&mut self, path: &str, text: &str, shorthand_group: &str) -> Result<Shape, OfflineError> {
        let doc = parse_file(text, path).map_err(OfflineError::Syntax)?;
        let mut got = BTreeMap::new();
        let shape = if has_ros_parameters(&doc) {
            let matched = params_from_doc(&doc, path, &self.node_fqn, &mut got).map_err(OfflineError::Syntax)?;
            if matched.is_empty() {
                let all: Vec<String> =
                    sections(&doc, path).map_err(OfflineError::Syntax)?.into_iter().map(|s| format!("`{}`", s.key)).collect();
                return Err(OfflineError::NoSection { path: path.into(), node: self.node_fqn.clone(), sections: all.join(", ") });
            }
            Shape::NodeFile { sections: matched }
        } else {
            if !matches!(doc, Value::Mapping(_)) {
                return Err(OfflineError::Syntax(ParamError::ParamFile {
                    path: path.into(),
                    why: "top level must be a mapping: the node's sections with `ros__parameters`, or the shorthand's keys".into(),
                }));
            }
            flatten(shorthand_group, &doc, &mut got, path).map_err(OfflineError::Syntax)?;
            Shape::Shorthand { group: shorthand_group.to_string() }
        };
        let source = format!("{path} ({shape})");
        for (k, v) in got {
            self.origin.insert(k.clone(), source.clone());
            self.values.insert(k, v);
        }
        self.sources.push(source);
        Ok(shape)
    }

    /// One `-p name:=value` (without the `-p`), parsed as the node parses it; after the files.
    pub fn add_override(&mut self, arg: &str) -> Result<(), OfflineError> {
        let source = format!("-p `{arg}`");
        let (name, value) = parse_override(arg).map_err(|e| match e {
            e @ ParamError::Param { .. } => OfflineError::Param { origin: source.clone(), error: e },
            e => OfflineError::Syntax(e),
        })?;
        self.origin.insert(name.clone(), source.clone());
        self.values.insert(name, value);
        self.sources.push(source);
        Ok(())
    }

    /// Where the parameter `name` (or the group it names, or the group holding it) came from.
    fn origin_of(&self, name: &str) -> String {
        if let Some(o) = self.origin.get(name) {
            return o.clone();
        }
        let mut found: Vec<&String> = Vec::new();
        for (k, o) in &self.origin {
            let below = k.strip_prefix(name).is_some_and(|r| r.starts_with('.'));
            let above = name.strip_prefix(k.as_str()).is_some_and(|r| r.starts_with('.'));
            if (below || above) && !found.contains(&o) {
                found.push(o);
            }
        }
        if found.is_empty() {
            found = self.sources.iter().collect();
        }
        match found.len() {
            0 => "(defaults)".into(),
            _ => found.iter().map(|s| s.as_str()).collect::<Vec<_>>().join("; "),
        }
    }

    fn refused(&self, e: ParamError) -> OfflineError {
        match e {
            ParamError::Param { ref name, .. } => OfflineError::Param { origin: self.origin_of(name), error: e },
            e => OfflineError::Syntax(e),
        }
    }

    /// `nav_correction_node`'s settings, checked as the node checks them at start (with its
    /// default topic names: an offline tool has no remaps).
    pub fn node_settings(&self) -> Result<NodeSettings, OfflineError> {
        let s = NodeSettings::from_params(&self.values).map_err(|e| self.refused(e))?;
        super::qos::validate(&s.qos_overrides, &s.endpoints(|t| resolve(&self.node_fqn, t))).map_err(|e| self.refused(e))?;
        Ok(s)
    }

    /// `platform_sim`'s settings, checked as the simulator checks them at start.
    pub fn sim_settings(&self) -> Result<SimSettings, OfflineError> {
        let s = SimSettings::from_params(&self.values).map_err(|e| self.refused(e))?;
        super::qos::validate(&s.qos_overrides, &SimSettings::endpoints(|t| resolve(&self.node_fqn, t))).map_err(|e| self.refused(e))?;
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimate::EstimatorKind;

    const NODE: &str = "/nav_correction_node";

    fn node(files: &[&str], overrides: &[&str]) -> Result<NodeSettings, OfflineError> {
        let mut p = Params::new(NODE);
        for (k, f) in files.iter().enumerate() {
            p.add_file(&format!("f{k}.yaml"), f, "filter")?;
        }
        for o in overrides {
            p.add_override(o)?;
        }
        p.node_settings()
    }

    /// The node's own error for the same parameters, as `nav_correction_node` would print it.
    fn node_error(text: &str, overrides: &[(&str, &str)]) -> String {
        let mut m = BTreeMap::new();
        crate::params::file::params_from_file_text(text, "t.yaml", NODE, &mut m).unwrap();
        for (k, v) in overrides {
            m.insert(k.to_string(), crate::params::file::parse_value(k, v).unwrap());
        }
        NodeSettings::from_params(&m).unwrap_err().to_string()
    }

    /// issue 22: the node's file, the `/**` form and the shorthand give the same settings.
    #[test]
    fn the_node_file_its_wildcard_form_and_the_shorthand_agree() {
        let named = "nav_correction_node:\n  ros__parameters:\n    qos_depth: 20\n    filter:\n      estimator: jazwinski\n      jazwinski: {window: 30}\n";
        let wildcard = "/**:\n  ros__parameters:\n    filter:\n      estimator: jazwinski\n      jazwinski: {window: 30}\n";
        let shorthand = "estimator: jazwinski\njazwinski: {window: 30}\n";
        let a = node(&[named], &[]).unwrap();
        assert_eq!((a.qos_depth, a.filter.estimator, a.filter.jazwinski.window), (20, EstimatorKind::Jazwinski, 30));
        assert_eq!(node(&[wildcard], &[]).unwrap().filter, a.filter);
        assert_eq!(node(&[shorthand], &[]).unwrap().filter, a.filter);
        assert_eq!(node(&[], &[]).unwrap(), NodeSettings::default());
    }

    #[test]
    fn shapes_are_told_apart_and_said() {
        let mut p = Params::new(NODE);
        let s = p
            .add_file(
                "a.yaml",
                "/**:\n  ros__parameters: {qos_depth: 5}\nnav_correction_node:\n  ros__parameters: {frame_id: odom}\n",
                "filter",
            )
            .unwrap();
        assert_eq!(s, Shape::NodeFile { sections: vec!["/**".into(), "nav_correction_node".into()] });
        assert_eq!(s.to_string(), "read as the node's parameter file, section `/**`, `nav_correction_node`");
        let s = p.add_file("b.yaml", "estimator: bank\n", "filter").unwrap();
        assert!(s.to_string().contains("shorthand") && s.to_string().contains("`filter.*`"), "{s}");
        assert_eq!(p.values()["filter.estimator"], Value::String("bank".into()));
        assert_eq!(p.values()["qos_depth"], Value::Number(5.into()));
    }

    #[test]
    fn namespaced_sections_match_the_named_node_only() {
        let text = "/fleet:\n  nav_correction_node:\n    ros__parameters: {qos_depth: 99}\n";
        let mut p = Params::new("/fleet/nav_correction_node");
        p.add_file("ns.yaml", text, "filter").unwrap();
        assert_eq!(p.node_settings().unwrap().qos_depth, 99);
        let e = Params::new(NODE).add_file("ns.yaml", text, "filter").unwrap_err();
        assert_eq!(
            e,
            OfflineError::NoSection { path: "ns.yaml".into(), node: NODE.into(), sections: "`/fleet/nav_correction_node`".into() }
        );
        assert!(e.to_string().contains("--node-name"), "{e}");
    }

    #[test]
    fn overrides_come_after_every_file() {
        let s =
            node(&["/**:\n  ros__parameters: {filter: {estimator: bank}}\n"], &["filter.estimator:=jazwinski", "qos_depth:=7"]).unwrap();
        assert_eq!((s.filter.estimator, s.qos_depth), (EstimatorKind::Jazwinski, 7));
        // a later file wins over an earlier one, key by key
        let s =
            node(&["/**:\n  ros__parameters: {qos_depth: 3, frame_id: a}\n", "/**:\n  ros__parameters: {qos_depth: 4}\n"], &[]).unwrap();
        assert_eq!((s.qos_depth, s.frame_id.as_str()), (4, "a"));
    }

    /// issue 22: refusals name the file, its shape and the key path, in the node's own words.
    #[test]
    fn errors_name_the_source_and_the_key_path_as_the_node_does() {
        let unknown = "/**:\n  ros__parameters:\n    filter:\n      estimatr: bank\n";
        let e = node(&[unknown], &[]).unwrap_err();
        let want = node_error(unknown, &[]);
        assert!(want.contains("estimatr"), "{want}");
        assert_eq!(e.to_string(), format!("f0.yaml (read as the node's parameter file, section `/**`): {want}"));
        let typed = "/**:\n  ros__parameters:\n    qos_depth: deep\n";
        let e = node(&[typed], &[]).unwrap_err().to_string();
        assert!(e.starts_with("f0.yaml (") && e.ends_with(&node_error(typed, &[])), "{e}");
        assert!(e.contains("parameter `qos_depth`"), "{e}");
        // a -p is named as given
        let e = node(&[], &["filter.estimator:=best"]).unwrap_err().to_string();
        assert_eq!(e, format!("-p `filter.estimator:=best`: {}", node_error("{}", &[("filter.estimator", "best")])));
        // the shorthand's keys are the node's `filter.*`, and the error says the shorthand was assumed
        let e = node(&["estimatr: bank\n"], &[]).unwrap_err().to_string();
        assert!(e.contains("shorthand") && e.contains("parameter `filter.estimatr`"), "{e}");
        // a node file mistyped as `ros_parameters` is read as the shorthand, which says so
        let e = node(&["nav_correction_node:\n  ros_parameters: {qos_depth: 5}\n"], &[]).unwrap_err().to_string();
        assert!(e.contains("shorthand") && e.contains("filter.nav_correction_node"), "{e}");
        // validation, not only deserialisation, and the QoS overrides against the node's endpoints
        let e = node(&["/**:\n  ros__parameters: {qos_depth: 0}\n"], &[]).unwrap_err().to_string();
        assert!(e.ends_with("parameter `qos_depth`: must be in 1..=10000 (got 0)"), "{e}");
        let e = node(&[], &["qos_overrides./imu.subscription.depth:=5"]).unwrap_err().to_string();
        assert!(e.starts_with("-p `qos_overrides./imu.subscription.depth:=5`: parameter `qos_overrides./imu.subscription`"), "{e}");
        assert!(node(&[], &["qos_overrides./ins/solution.subscription.depth:=5"]).is_ok());
        assert!(node(&[], &["qos_overrides./nav_correction_node/parameter_request.subscription.depth:=5"]).is_ok());
    }

    #[test]
    fn syntax_errors_name_the_file_or_the_argument() {
        let e = node(&["a: [1\n"], &[]).unwrap_err();
        assert!(matches!(&e, OfflineError::Syntax(ParamError::ParamFile { path, .. }) if path == "f0.yaml"), "{e}");
        let e = node(&["- 1\n"], &[]).unwrap_err().to_string();
        assert!(e.starts_with("parameter file f0.yaml: top level must be a mapping"), "{e}");
        let e = Params::new("/n").add_file("n.yaml", "n:\n  ros__parameters: 3\n", "filter").unwrap_err().to_string();
        assert_eq!(e, "parameter file n.yaml: `n.ros__parameters` must be a mapping");
        let e = node(&["n:\n  ros__parameters: 3\n"], &[]).unwrap_err().to_string();
        assert!(
            e.starts_with("f0.yaml: no section of this parameter file is for the node `/nav_correction_node` (its sections: `n`)"),
            "{e}"
        );
        assert_eq!(node(&[], &["qos_depth=5"]).unwrap_err().to_string(), "-p `qos_depth=5`: not of the form name:=value");
        let e = node(&[], &["w:=[1"]).unwrap_err().to_string();
        assert!(e.starts_with("-p `w:=[1`: parameter `w`: "), "{e}");
    }

    #[test]
    fn the_simulator_reads_its_own_file_and_shorthand() {
        let path = format!("{}/config/platform_sim.yaml", env!("CARGO_MANIFEST_DIR"));
        let text = std::fs::read_to_string(&path).unwrap();
        let mut p = Params::new("/platform_sim");
        p.add_file(&path, &text, "").unwrap();
        p.add_override("seed:=7").unwrap();
        let s = p.sim_settings().unwrap();
        assert_eq!((s.scenario.as_str(), s.seed), ("manoeuvres", Some(7)));
        let mut p = Params::new("/platform_sim");
        p.add_file("s.yaml", "scenario: cruise\nduration_s: 30\n", "").unwrap();
        assert_eq!(p.sim_settings().unwrap().duration_s, Some(30.0));
        let mut p = Params::new("/platform_sim");
        p.add_override("duration_s:=-1").unwrap();
        assert!(p.sim_settings().unwrap_err().to_string().ends_with("parameter `duration_s`: must be finite and > 0 (got -1)"));
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig { cases: 512, ..Default::default() })]
        /// No text as a parameter file and no `-p` string panics: each is read or refused.
        #[test]
        fn arbitrary_files_and_overrides_never_panic(
            text in "([a-z_/*]{0,8}(:|: |:=| ros__parameters:|\\n  |\\n    |- |\\[|\\]|\\{|\\}|,|[0-9.e-]{0,5}| null| true|&a |\\*a |!!str )){0,24}",
            any in ".{0,64}",
            arg in "[a-z_./]{0,12}(:=|=|:)?.{0,24}",
        ) {
            for t in [&text, &any] {
                let mut p = Params::new(NODE);
                if p.add_file("p.yaml", t, "filter").is_ok() {
                    let _ = p.node_settings();
                }
                let mut p = Params::new("/platform_sim");
                if p.add_file("p.yaml", t, "").is_ok() {
                    let _ = p.sim_settings();
                }
            }
            let mut p = Params::new(NODE);
            if p.add_override(&arg).is_ok() {
                let _ = p.node_settings();
                let _ = p.sim_settings();
            }
        }
    }
}
