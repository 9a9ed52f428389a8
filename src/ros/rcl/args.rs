//! The `ros2 run` command line: `--ros-args` sections (`-p name:=value`, `--params-file FILE`,
//! `-r from:=to`, `-r __node:=`, `-r __ns:=`, `--log-level`), and the parameters they give a node:
//! its parameter files then its `-p` overrides, read by [`crate::params::file`] (the same reader
//! `navc` uses). Pure: no middleware, so it is tested alone.
//!
//! Precedence is rcl's: parameter files in command-line order, then `-p` overrides in order.

use crate::params::file::{assignment, params_from_file_text, parse_override, resolve, valid_token};
use crate::params::ParamError;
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
    /// A parameter file, a `-p` or a parameter value refused.
    #[error(transparent)]
    Params(#[from] ParamError),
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

fn assign(s: &str) -> Result<(&str, &str), ArgsError> {
    assignment(s).ok_or_else(|| ArgsError::NotAssignment(s.to_string()))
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
                    out.overrides.push(parse_override(&v)?);
                }
                "--params-file" => out.params_files.push(value(&a)?),
                "-r" | "--remap" => {
                    let v = value(&a)?;
                    let (lhs, to) = assign(&v)?;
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
    if valid_token(s) {
        Ok(s.to_string())
    } else {
        Err(ArgsError::Remap(format!("__node:={s}"), "a node name is letters, digits and _, not starting with a digit".into()))
    }
}

fn valid_namespace(s: &str) -> Result<String, ArgsError> {
    let ns = if s.starts_with('/') { s.to_string() } else { format!("/{s}") };
    let ns = if ns.len() > 1 { ns.trim_end_matches('/').to_string() } else { ns };
    let ok = ns == "/" || ns[1..].split('/').all(valid_token);
    if ok {
        Ok(ns)
    } else {
        Err(ArgsError::Remap(format!("__ns:={s}"), "a namespace is /-separated tokens of letters, digits and _".into()))
    }
}

/// All parameters for `node_fqn`: files in order, then `-p` overrides.
pub fn resolve_params(args: &RosArgs, node_fqn: &str) -> Result<BTreeMap<String, Value>, ArgsError> {
    let mut out = BTreeMap::new();
    for path in &args.params_files {
        let text = std::fs::read_to_string(path).map_err(|e| ParamError::ParamFile { path: path.clone(), why: e.to_string() })?;
        params_from_file_text(&text, path, node_fqn, &mut out)?;
    }
    for (k, v) in &args.overrides {
        out.insert(k.clone(), v.clone());
    }
    Ok(out)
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
        assert!(matches!(RosArgs::parse(s(&["--ros-args", "-p", "x=1"])), Err(ArgsError::Params(ParamError::NotAssignment(_)))));
        assert!(matches!(RosArgs::parse(s(&["--ros-args", "-r", "x=1"])), Err(ArgsError::NotAssignment(_))));
        assert!(matches!(RosArgs::parse(s(&["--ros-args", "--bogus"])), Err(ArgsError::Unknown(_))));
        assert!(matches!(RosArgs::parse(s(&["--ros-args", "-r", "__node:=9x"])), Err(ArgsError::Remap(..))));
        assert!(matches!(RosArgs::parse(s(&["--ros-args", "--log-level", "loud"])), Err(ArgsError::LogLevel(_))));
    }

    #[test]
    fn node_specific_remaps_apply_to_their_node_only() {
        let a = RosArgs::parse(s(&["--ros-args", "-r", "other:/ins:=/nope", "-r", "navc:ins:=/yes"])).unwrap();
        assert_eq!(a.remap("navc", "/navc", "/ins"), "/yes");
    }
}
