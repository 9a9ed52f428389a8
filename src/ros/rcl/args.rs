//! The `ros2 run` command line: `--ros-args` sections (`-p name:=value`, `--params-file FILE`,
//! `-r from:=to`, `-r __node:=`, `-r __ns:=`, `--log-level`), and ROS 2 parameter files
//! (`node_name:` / `/ns/node_name:` / `/**:` with `ros__parameters:`), resolved into one flat map of
//! dotted parameter names → YAML values. Pure: no middleware, so it is tested alone.
//!
//! Precedence is rcl's: parameter files in command-line order, then `-p` overrides in order.

use serde_yaml_ng::Value;
use std::collections::BTreeMap;
use thiserror::Error;

#[derive(Debug, Error, PartialEq)]
pub enum ArgsError {
    #[error("--ros-args: `{arg}` needs a value")]
    MissingValue { arg: String },
    #[error("--ros-args: unknown argument `{0}` (known: -p/--param, -r/--remap, --params-file, --log-level, --enable-rosout-logs, --disable-rosout-logs, --disable-stdout-logs, -e/--enclave)")]
    Unknown(String),
    #[error("--ros-args: `{0}` is not of the form name:=value")]
    NotAssignment(String),
    #[error("parameter file {path}: {why}")]
    ParamFile { path: String, why: String },
    #[error("parameter `{name}`: {why}")]
    Param { name: String, why: String },
    #[error("remap `{0}`: {1}")]
    Remap(String, String),
    #[error("log level `{0}`: expected debug, info, warn, error or fatal")]
    LogLevel(String),
}

/// Everything `--ros-args` said, plus the arguments outside it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct RosArgs {
    /// Arguments outside `--ros-args … [--]` (program name excluded).
    pub user_args: Vec<String>,
    pub params_files: Vec<String>,
    /// `-p` overrides in order: (name, value).
    pub overrides: Vec<(String, Value)>,
    /// Topic remaps (from, to), node-specific ones (`node:from:=to`) included with their node.
    pub remaps: Vec<Remap>,
    pub node_name: Option<String>,
    pub namespace: Option<String>,
    pub log_level: Option<log::LevelFilter>,
    pub rosout: bool,
    pub stdout_logs: bool,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Remap {
    /// Only for this node name, when given as `node:from:=to`.
    pub node: Option<String>,
    pub from: String,
    pub to: String,
}

fn assignment(s: &str) -> Result<(&str, &str), ArgsError> {
    s.split_once(":=").filter(|(a, _)| !a.is_empty()).ok_or_else(|| ArgsError::NotAssignment(s.to_string()))
}

/// A `-p` value is a YAML scalar or flow collection, as with `ros2 run`.
pub fn parse_value(name: &str, text: &str) -> Result<Value, ArgsError> {
    serde_yaml_ng::from_str::<Value>(text).map_err(|e| ArgsError::Param { name: name.to_string(), why: e.to_string() })
}

impl RosArgs {
    /// Parse `argv` without the program name.
    pub fn parse<I: IntoIterator<Item = String>>(args: I) -> Result<RosArgs, ArgsError> {
        let mut out = RosArgs { rosout: true, stdout_logs: true, ..Default::default() };
        let mut it = args.into_iter();
        let mut in_ros = false;
        while let Some(a) = it.next() {
            if a == "--ros-args" {
                in_ros = true;
                continue;
            }
            if !in_ros {
                out.user_args.push(a);
                continue;
            }
            let mut value = |arg: &str| it.next().ok_or_else(|| ArgsError::MissingValue { arg: arg.to_string() });
            match a.as_str() {
                "--" => in_ros = false,
                "-p" | "--param" => {
                    let v = value(&a)?;
                    let (name, text) = assignment(&v)?;
                    out.overrides.push((name.to_string(), parse_value(name, text)?));
                }
                "--params-file" => out.params_files.push(value(&a)?),
                "-r" | "--remap" => {
                    let v = value(&a)?;
                    let (lhs, to) = assignment(&v)?;
                    let (node, from) = match lhs.split_once(':') {
                        Some((n, f)) => (Some(n.to_string()), f),
                        None => (None, lhs),
                    };
                    match from {
                        "__node" | "__name" => out.node_name = Some(valid_node_name(to)?),
                        "__ns" => out.namespace = Some(valid_namespace(to)?),
                        _ => out.remaps.push(Remap { node, from: from.to_string(), to: to.to_string() }),
                    }
                }
                "--log-level" => {
                    let v = value(&a)?;
                    // `logger:=level` sets one logger in rcl; we have one, so take the level
                    let level = v.rsplit_once(":=").map(|(_, l)| l).unwrap_or(&v);
                    out.log_level = Some(match level.to_ascii_lowercase().as_str() {
                        "debug" => log::LevelFilter::Debug,
                        "info" => log::LevelFilter::Info,
                        "warn" | "warning" => log::LevelFilter::Warn,
                        "error" | "fatal" => log::LevelFilter::Error,
                        _ => return Err(ArgsError::LogLevel(level.to_string())),
                    });
                }
                "--enable-rosout-logs" => out.rosout = true,
                "--disable-rosout-logs" => out.rosout = false,
                "--disable-stdout-logs" => out.stdout_logs = false,
                "--enable-stdout-logs" => out.stdout_logs = true,
                "-e" | "--enclave" => {
                    value(&a)?; // security enclaves are not supported; accepted so launch files work
                }
                _ => return Err(ArgsError::Unknown(a)),
            }
        }
        Ok(out)
    }

    /// The remapped name of `topic` (absolute, as the node resolved it) for node `node_name`.
    pub fn remap(&self, node_name: &str, node_fqn: &str, topic: &str) -> String {
        let mut name = topic.to_string();
        for r in &self.remaps {
            if r.node.as_deref().is_some_and(|n| n != node_name) {
                continue;
            }
            if resolve(node_fqn, &r.from) == name {
                name = resolve(node_fqn, &r.to);
            }
        }
        name
    }
}

fn valid_node_name(s: &str) -> Result<String, ArgsError> {
    let ok = !s.is_empty() && !s.starts_with(|c: char| c.is_ascii_digit()) && s.chars().all(|c| c.is_ascii_alphanumeric() || c == '_');
    if ok {
        Ok(s.to_string())
    } else {
        Err(ArgsError::Remap(format!("__node:={s}"), "a node name is letters, digits and _, not starting with a digit".into()))
    }
}

fn valid_namespace(s: &str) -> Result<String, ArgsError> {
    let ns = if s.starts_with('/') { s.to_string() } else { format!("/{s}") };
    let ns = if ns.len() > 1 { ns.trim_end_matches('/').to_string() } else { ns };
    let ok = ns == "/"
        || ns[1..].split('/').all(|t| {
            !t.is_empty() && !t.starts_with(|c: char| c.is_ascii_digit()) && t.chars().all(|c| c.is_ascii_alphanumeric() || c == '_')
        });
    if ok {
        Ok(ns)
    } else {
        Err(ArgsError::Remap(format!("__ns:={s}"), "a namespace is /-separated tokens of letters, digits and _".into()))
    }
}

/// Resolve a topic name against a node's fully qualified name: `/abs` stays, `~/x` is under the
/// node, `rel` is under the node's namespace.
pub fn resolve(node_fqn: &str, name: &str) -> String {
    if name.starts_with('/') {
        return name.to_string();
    }
    if let Some(rest) = name.strip_prefix("~/") {
        return format!("{node_fqn}/{rest}");
    }
    let ns = node_fqn.rsplit_once('/').map(|(ns, _)| ns).unwrap_or("");
    format!("{ns}/{name}")
}

/// Fully qualified node name from namespace and name.
pub fn fqn(namespace: &str, name: &str) -> String {
    if namespace == "/" || namespace.is_empty() {
        format!("/{name}")
    } else {
        format!("{namespace}/{name}")
    }
}

/// Does a parameter-file node key (`/**`, `/ns/*`, `name`, `/ns/name`) match `node_fqn`?
/// rcl's rules: a key without a leading `/` is absolute from the root; `*` matches one token,
/// `**` any number of tokens.
pub fn node_key_matches(key: &str, node_fqn: &str) -> bool {
    let key = if key.starts_with('/') { key.to_string() } else { format!("/{key}") };
    let pat: Vec<&str> = key[1..].split('/').collect();
    let name: Vec<&str> = node_fqn.trim_start_matches('/').split('/').collect();
    fn m(p: &[&str], n: &[&str]) -> bool {
        match (p.first(), n.first()) {
            (None, None) => true,
            (Some(&"**"), _) => m(&p[1..], n) || (!n.is_empty() && m(p, &n[1..])),
            (Some(_), None) | (None, Some(_)) => false,
            (Some(&"*"), Some(_)) => m(&p[1..], &n[1..]),
            (Some(a), Some(b)) => a == b && m(&p[1..], &n[1..]),
        }
    }
    m(&pat, &name)
}

/// Flatten nested mappings under `ros__parameters` into dotted names.
fn flatten(prefix: &str, v: &Value, out: &mut BTreeMap<String, Value>, path: &str) -> Result<(), ArgsError> {
    match v {
        Value::Mapping(m) => {
            for (k, v) in m {
                let k = k
                    .as_str()
                    .ok_or_else(|| ArgsError::ParamFile { path: path.into(), why: format!("non-string key under `{prefix}`") })?;
                let name = if prefix.is_empty() { k.to_string() } else { format!("{prefix}.{k}") };
                flatten(&name, v, out, path)?;
            }
            Ok(())
        }
        _ => {
            out.insert(prefix.to_string(), v.clone());
            Ok(())
        }
    }
}

/// Parameters a parameter file gives `node_fqn` (every matching section, in file order).
pub fn params_from_file_text(text: &str, path: &str, node_fqn: &str, out: &mut BTreeMap<String, Value>) -> Result<usize, ArgsError> {
    let doc: Value = serde_yaml_ng::from_str(text).map_err(|e| ArgsError::ParamFile { path: path.into(), why: e.to_string() })?;
    let Value::Mapping(top) = doc else {
        return Err(ArgsError::ParamFile { path: path.into(), why: "top level must map node names to `ros__parameters`".into() });
    };
    let mut matched = 0;
    // a section is `key: {ros__parameters: {...}}`; keys may nest namespaces (`/ns: {node: {...}}`)
    fn walk(
        key: &str,
        v: &Value,
        node_fqn: &str,
        path: &str,
        out: &mut BTreeMap<String, Value>,
        matched: &mut usize,
    ) -> Result<(), ArgsError> {
        let Value::Mapping(m) = v else {
            return Err(ArgsError::ParamFile { path: path.into(), why: format!("`{key}` must be a mapping with `ros__parameters`") });
        };
        for (k, v) in m {
            let k = k.as_str().ok_or_else(|| ArgsError::ParamFile { path: path.into(), why: format!("non-string key under `{key}`") })?;
            if k == "ros__parameters" {
                if node_key_matches(key, node_fqn) {
                    *matched += 1;
                    if !matches!(v, Value::Mapping(_)) {
                        return Err(ArgsError::ParamFile { path: path.into(), why: format!("`{key}.ros__parameters` must be a mapping") });
                    }
                    flatten("", v, out, path)?;
                }
            } else {
                let sub =
                    if key.is_empty() { k.to_string() } else { format!("{}/{}", key.trim_end_matches('/'), k.trim_start_matches('/')) };
                walk(&sub, v, node_fqn, path, out, matched)?;
            }
        }
        Ok(())
    }
    walk("", &Value::Mapping(top), node_fqn, path, out, &mut matched)?;
    Ok(matched)
}

/// All parameters for `node_fqn`: files in order, then `-p` overrides.
pub fn resolve_params(args: &RosArgs, node_fqn: &str) -> Result<BTreeMap<String, Value>, ArgsError> {
    let mut out = BTreeMap::new();
    for path in &args.params_files {
        let text = std::fs::read_to_string(path).map_err(|e| ArgsError::ParamFile { path: path.clone(), why: e.to_string() })?;
        params_from_file_text(&text, path, node_fqn, &mut out)?;
    }
    for (k, v) in &args.overrides {
        out.insert(k.clone(), v.clone());
    }
    Ok(out)
}

/// Dotted names → nested mapping, for deserialising into a settings struct.
pub fn nest(params: &BTreeMap<String, Value>) -> Result<Value, ArgsError> {
    let mut root = serde_yaml_ng::Mapping::new();
    for (name, v) in params {
        let parts: Vec<&str> = name.split('.').collect();
        let mut cur = &mut root;
        for (i, p) in parts.iter().enumerate() {
            let key = Value::String(p.to_string());
            if i + 1 == parts.len() {
                if cur.get(&key).is_some_and(|x| x.is_mapping()) {
                    return Err(ArgsError::Param { name: name.clone(), why: "is a group of parameters, not a value".into() });
                }
                cur.insert(key, v.clone());
            } else {
                let e = cur.entry(key).or_insert_with(|| Value::Mapping(Default::default()));
                cur = match e {
                    Value::Mapping(m) => m,
                    _ => {
                        return Err(ArgsError::Param {
                            name: name.clone(),
                            why: format!("`{}` is a value, not a group", parts[..=i].join(".")),
                        })
                    }
                };
            }
        }
    }
    Ok(Value::Mapping(root))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(v: &[&str]) -> Vec<String> {
        v.iter().map(|x| x.to_string()).collect()
    }

    #[test]
    fn ros_args_sections_and_values() {
        let a = RosArgs::parse(s(&[
            "user1",
            "--ros-args",
            "-p",
            "filter.estimator:=jazwinski",
            "-p",
            "qos_depth:=20",
            "--params-file",
            "a.yaml",
            "-r",
            "/ins/solution:=/x/ins",
            "-r",
            "__node:=navc2",
            "-r",
            "__ns:=/fleet",
            "--log-level",
            "debug",
            "--",
            "user2",
        ]))
        .unwrap();
        assert_eq!(a.user_args, s(&["user1", "user2"]));
        assert_eq!(a.overrides[0], ("filter.estimator".to_string(), Value::String("jazwinski".into())));
        assert_eq!(a.overrides[1].1, Value::Number(20.into()));
        assert_eq!(a.params_files, s(&["a.yaml"]));
        assert_eq!(a.node_name.as_deref(), Some("navc2"));
        assert_eq!(a.namespace.as_deref(), Some("/fleet"));
        assert_eq!(a.log_level, Some(log::LevelFilter::Debug));
        assert_eq!(a.remap("navc2", "/fleet/navc2", "/ins/solution"), "/x/ins");
        assert_eq!(a.remap("navc2", "/fleet/navc2", "/gnss/velocity"), "/gnss/velocity");
    }

    #[test]
    fn bad_ros_args_are_errors_not_panics() {
        assert!(matches!(RosArgs::parse(s(&["--ros-args", "-p"])), Err(ArgsError::MissingValue { .. })));
        assert!(matches!(RosArgs::parse(s(&["--ros-args", "-p", "x=1"])), Err(ArgsError::NotAssignment(_))));
        assert!(matches!(RosArgs::parse(s(&["--ros-args", "--bogus"])), Err(ArgsError::Unknown(_))));
        assert!(matches!(RosArgs::parse(s(&["--ros-args", "-r", "__node:=9x"])), Err(ArgsError::Remap(..))));
        assert!(matches!(RosArgs::parse(s(&["--ros-args", "--log-level", "loud"])), Err(ArgsError::LogLevel(_))));
    }

    #[test]
    fn relative_and_private_names_resolve() {
        assert_eq!(resolve("/fleet/navc", "ins"), "/fleet/ins");
        assert_eq!(resolve("/fleet/navc", "~/cmd"), "/fleet/navc/cmd");
        assert_eq!(resolve("/navc", "ins"), "/ins");
        assert_eq!(resolve("/navc", "/a/b"), "/a/b");
        let a = RosArgs::parse(s(&["--ros-args", "-r", "other:/ins:=/nope", "-r", "navc:ins:=/yes"])).unwrap();
        assert_eq!(a.remap("navc", "/navc", "/ins"), "/yes");
    }

    #[test]
    fn node_keys_match_like_rcl() {
        assert!(node_key_matches("/**", "/a/b/node"));
        assert!(node_key_matches("node", "/node"));
        assert!(node_key_matches("/node", "/node"));
        assert!(!node_key_matches("node", "/ns/node"));
        assert!(node_key_matches("/ns/*", "/ns/node"));
        assert!(!node_key_matches("/ns/*", "/node"));
        assert!(node_key_matches("/**/node", "/a/b/node"));
        assert!(node_key_matches("/**/node", "/node"));
        assert!(!node_key_matches("/other", "/node"));
    }

    #[test]
    fn parameter_files_flatten_and_overrides_win() {
        let text = "/**:\n  ros__parameters:\n    use_sim_time: true\n    qos_depth: 5\nnav_correction_node:\n  ros__parameters:\n    qos_depth: 7\n    filter:\n      estimator: bank\n      lateness_s: 0.3\n/fleet:\n  nav_correction_node:\n    ros__parameters:\n      qos_depth: 99\nother:\n  ros__parameters:\n    qos_depth: 1\n";
        let mut m = BTreeMap::new();
        assert_eq!(params_from_file_text(text, "t.yaml", "/nav_correction_node", &mut m).unwrap(), 2);
        assert_eq!(m["qos_depth"], Value::Number(7.into()));
        assert_eq!(m["filter.estimator"], Value::String("bank".into()));
        assert_eq!(m["use_sim_time"], Value::Bool(true));
        let mut m2 = BTreeMap::new();
        params_from_file_text(text, "t.yaml", "/fleet/nav_correction_node", &mut m2).unwrap();
        assert_eq!(m2["qos_depth"], Value::Number(99.into()));
        let nested = nest(&m).unwrap();
        assert_eq!(nested["filter"]["lateness_s"], serde_yaml_ng::from_str::<Value>("0.3").unwrap());
    }

    #[test]
    fn malformed_parameter_files_name_the_problem() {
        let mut m = BTreeMap::new();
        assert!(matches!(params_from_file_text("- 1\n- 2\n", "l.yaml", "/n", &mut m), Err(ArgsError::ParamFile { .. })));
        assert!(matches!(params_from_file_text("n:\n  ros__parameters: 3\n", "l.yaml", "/n", &mut m), Err(ArgsError::ParamFile { .. })));
        assert!(matches!(params_from_file_text("n: [1\n", "l.yaml", "/n", &mut m), Err(ArgsError::ParamFile { .. })));
        let mut clash = BTreeMap::new();
        clash.insert("filter".to_string(), Value::Bool(true));
        clash.insert("filter.estimator".to_string(), Value::String("bank".into()));
        assert!(matches!(nest(&clash), Err(ArgsError::Param { .. })));
    }
}
