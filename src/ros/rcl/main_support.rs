//! What both node binaries do before their node runs: parse `--ros-args`, resolve the node name
//! and namespace, gather parameters (files, then `-p`), install the logger.

use crate::params::file::fqn;
use crate::ros::rcl::args::{resolve_params, RosArgs};
use crate::ros::RosError;
use serde_yaml_ng::Value;
use std::collections::BTreeMap;

pub struct Startup {
    pub args: RosArgs,
    pub name: String,
    pub namespace: String,
    pub params: BTreeMap<String, Value>,
}

/// `default_name` unless `-r __node:=`; `/` unless `-r __ns:=` (or env `ROS_NAMESPACE`).
pub fn startup(default_name: &str, argv: Vec<String>) -> Result<Startup, RosError> {
    let args = RosArgs::parse(argv)?;
    if let Some(a) = args.user_args.first() {
        return Err(RosError::Args(crate::ros::rcl::args::ArgsError::Unknown(format!(
            "{a} (outside --ros-args; usage: {default_name} [--ros-args -p name:=value --params-file FILE -r from:=to ...]; see {default_name} --help)"
        ))));
    }
    let name = args.node_name.clone().unwrap_or_else(|| default_name.to_string());
    let namespace = args.namespace.clone().unwrap_or_else(|| "/".to_string());
    let params = resolve_params(&args, &fqn(&namespace, &name))?;
    crate::ros::rcl::context::init_logging(&name, args.log_level.unwrap_or(log::LevelFilter::Info), args.stdout_logs);
    Ok(Startup { args, name, namespace, params })
}

/// `--help` or `-h` before `--ros-args` (after it, every argument is ROS's).
pub fn wants_help(argv: &[String]) -> bool {
    argv.iter().take_while(|a| *a != "--ros-args").any(|a| a == "--help" || a == "-h")
}

/// A ROS executable's `--help`: how to run it, every parameter with its default and what it is
/// (from the annotated parameter file), and the topics by their default names (each with the
/// parameter that turns it on, if one does).
pub fn usage(
    name: &str,
    what: &str,
    defaults: &BTreeMap<String, Value>,
    descriptions: &BTreeMap<String, String>,
    topics: &[(String, crate::params::qos::Role, &str)],
) -> String {
    use std::fmt::Write;
    let mut out = format!(
        "{name} — {what}\n\nUsage: {name} [--ros-args [-p NAME:=VALUE]... [--params-file FILE]... [-r FROM:=TO]... \
         [-r __node:=NAME] [-r __ns:=/NS] [--log-level LEVEL]]\n       {name} --help\n\nParameters (default; what):\n"
    );
    let width = defaults.keys().map(|k| k.len()).max().unwrap_or(0);
    for (k, v) in defaults {
        let shown = match v {
            Value::Sequence(_) | Value::Mapping(_) => serde_json::to_string(v).unwrap_or_default(),
            _ => serde_yaml_ng::to_string(v).map(|t| t.trim().to_string()).unwrap_or_default(),
        };
        let about = descriptions.get(k).map(String::as_str).unwrap_or("");
        let _ = writeln!(out, "  {k:<width$}  {shown}{}{about}", if about.is_empty() { "" } else { "; " });
    }
    out.push_str("\nTopics (default names; remap with -r FROM:=TO):\n");
    for (t, role, when) in topics {
        let verb = if *role == crate::params::qos::Role::Publisher { "publishes" } else { "subscribes" };
        let _ = writeln!(out, "  {verb:<12} {t}{}", if when.is_empty() { String::new() } else { format!("  (with {when})") });
    }
    out.push_str("\nDiscovery stays on loopback unless widened (docs/ros.md, \"Discovery\"); parameters: docs/ros.md.\n");
    out
}

/// A current-thread runtime: one task handles every message in order, and nothing waits on a
/// second worker thread (RustDDS has its own threads for the network).
pub fn runtime() -> Result<tokio::runtime::Runtime, RosError> {
    tokio::runtime::Builder::new_current_thread().enable_all().build().map_err(|e| RosError::Io(format!("tokio runtime: {e}")))
}

/// After the node's loop: exit within `deadline`, or at once on another SIGINT/SIGTERM, however
/// RustDDS's teardown goes. Its participant drop joins two threads without a time limit and its
/// endpoint drops make blocking sends to discovery; one of those once hung for 40 minutes after
/// ROS 2 tools had queried the node. Everything the node had to publish is out by now; a forced
/// exit only skips the discovery disposes (peers then drop the node when its lease ends).
pub fn arm_exit_watchdog(deadline: std::time::Duration) {
    crate::ros::rcl::context::begin_teardown();
    let spawned = std::thread::Builder::new().name("exit-watchdog".into()).spawn(move || {
        let code = match tokio::runtime::Builder::new_current_thread().enable_all().build() {
            Ok(rt) => rt.block_on(async move {
                use tokio::signal::unix::{signal, SignalKind};
                let (Ok(mut int), Ok(mut term)) = (signal(SignalKind::interrupt()), signal(SignalKind::terminate())) else {
                    tokio::time::sleep(deadline).await;
                    return 0;
                };
                tokio::select! {
                    _ = tokio::time::sleep(deadline) => {
                        log::warn!(target: "nav_correction", "teardown did not finish within {deadline:?}; exiting anyway");
                        0
                    }
                    _ = int.recv() => {
                        log::warn!(target: "nav_correction", "second SIGINT during teardown; exiting now");
                        130
                    }
                    _ = term.recv() => {
                        log::warn!(target: "nav_correction", "SIGTERM during teardown; exiting now");
                        143
                    }
                }
            }),
            Err(_) => {
                std::thread::sleep(deadline);
                0
            }
        };
        std::process::exit(code);
    });
    if spawned.is_err() {
        log::error!(target: "nav_correction", "could not start the exit watchdog");
    }
}
