//! `navc replay` and `navc simulate` take the nodes' own parameter files and `-p` overrides
//! (issue 22, item 6: one configuration for the node and the tools), checked by the node's code.

use nav_correction::params::file::{params_from_file_text, parse_value};
use nav_correction::params::settings::NodeSettings;
use serde_yaml_ng::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const NODE_FILE: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/config/nav_correction_node.yaml");

fn navc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_navc")).args(args).output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// A scratch directory with a short simulated log in it.
struct Work {
    dir: PathBuf,
}

impl Work {
    fn new(tag: &str) -> Work {
        let dir = std::env::temp_dir().join(format!("navc_params_{tag}_{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let scenario = format!("{}/config/scenarios/manoeuvres.yaml", env!("CARGO_MANIFEST_DIR"));
        let o = navc(&["simulate", "--scenario", &scenario, "--duration", "90", "--rate", "10", "--out", &s(&dir.join("log.jsonl"))]);
        assert!(o.status.success(), "{}", stderr(&o));
        Work { dir }
    }

    fn path(&self, name: &str) -> String {
        s(&self.dir.join(name))
    }

    fn file(&self, name: &str, text: &str) -> String {
        let p = self.path(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    /// `navc replay` of the log with `params`; the output's bytes when it succeeds.
    fn replay(&self, params: &[&str]) -> (Output, Vec<u8>) {
        let out = self.path("out.jsonl");
        let _ = std::fs::remove_file(&out);
        let log = self.path("log.jsonl");
        let mut args = vec!["replay", "--log", &log, "--out", &out];
        args.extend_from_slice(params);
        let o = navc(&args);
        let bytes = if o.status.success() { std::fs::read(&out).unwrap() } else { Vec::new() };
        (o, bytes)
    }
}

impl Drop for Work {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

fn s(p: &Path) -> String {
    p.to_string_lossy().into_owned()
}

/// The estimators named by the output's error estimates.
fn estimators(out: &[u8]) -> std::collections::BTreeSet<String> {
    String::from_utf8_lossy(out)
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter_map(|v| v.get("estimator").and_then(|e| e.as_str()).map(str::to_string))
        .collect()
}

/// What the node itself says of these parameters (file text for `/nav_correction_node`, then `-p`s).
fn node_error(text: &str, overrides: &[(&str, &str)]) -> String {
    let mut m = BTreeMap::new();
    params_from_file_text(text, "t.yaml", "/nav_correction_node", &mut m).unwrap();
    for (k, v) in overrides {
        m.insert(k.to_string(), parse_value(k, v).unwrap());
    }
    NodeSettings::from_params(&m).unwrap_err().to_string()
}

/// issue 22: the node's own file replays to the very bytes of the same settings in the shorthand
/// (its `filter:` group at the top level), and `-p` changes the estimator in both shapes alike.
#[test]
fn the_node_file_and_the_shorthand_replay_to_the_same_bytes() {
    let w = Work::new("same");
    let text = std::fs::read_to_string(NODE_FILE).unwrap();
    let doc: Value = serde_yaml_ng::from_str(&text).unwrap();
    let filter = &doc["nav_correction_node"]["ros__parameters"]["filter"];
    assert!(filter.is_mapping(), "the node file has a filter group");
    let shorthand = w.file("shorthand.yaml", &serde_yaml_ng::to_string(filter).unwrap());

    let (o, node) = w.replay(&["--params", NODE_FILE]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(node.len() > 10_000);
    let (o, short) = w.replay(&["--params", &shorthand]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(node == short, "the node file and the shorthand gave different outputs");
    assert_eq!(estimators(&node), ["kalman".to_string()].into());

    let (o, jaz) = w.replay(&["--params", NODE_FILE, "-p", "filter.estimator:=jazwinski"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(estimators(&jaz), ["jazwinski".to_string()].into());
    assert!(stderr(&o).contains("navc replay: jazwinski"), "{}", stderr(&o));
    let (o, jaz_short) = w.replay(&["--params", &shorthand, "--param", "filter.estimator:=jazwinski"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(jaz == jaz_short, "-p on the shorthand differs from -p on the node file");
}

/// issue 22: an unknown key and a wrong-typed value are refused with the node's own text, naming
/// the file (or the `-p`) and the key path; exit code 2, no output written.
#[test]
fn unknown_keys_and_wrong_types_are_refused_in_the_nodes_words() {
    let w = Work::new("refused");
    let unknown = "nav_correction_node:\n  ros__parameters:\n    qos_depth: 20\n    filter:\n      estimatr: bank\n";
    let f = w.file("unknown.yaml", unknown);
    let (o, out) = w.replay(&["--params", &f]);
    assert_eq!(o.status.code(), Some(2));
    assert!(out.is_empty() && !Path::new(&w.path("out.jsonl")).exists());
    let want = node_error(unknown, &[]);
    assert!(want.contains("`filter.estimatr`"), "{want}");
    assert!(
        stderr(&o).contains(&format!("{f} (read as the node's parameter file, section `nav_correction_node`): {want}")),
        "{}",
        stderr(&o)
    );

    let typed = "/**:\n  ros__parameters:\n    filter:\n      jazwinski: {window: many}\n";
    let f = w.file("typed.yaml", typed);
    let (o, _) = w.replay(&["--params", &f]);
    assert_eq!(o.status.code(), Some(2));
    let want = node_error(typed, &[]);
    assert!(want.contains("`filter.jazwinski.window`"), "{want}");
    assert!(stderr(&o).contains(&format!("{f} (")) && stderr(&o).contains(&want), "{}", stderr(&o));

    let (o, _) = w.replay(&["--params", NODE_FILE, "-p", "qos_depth:=deep"]);
    assert_eq!(o.status.code(), Some(2));
    let want = node_error("{}", &[("qos_depth", "deep")]);
    assert!(stderr(&o).contains(&format!("-p `qos_depth:=deep`: {want}")), "{}", stderr(&o));

    // the node's non-pipeline keys are checked too, as the node checks them
    let (o, _) = w.replay(&["--params", NODE_FILE, "-p", "qos_overrides./imu.subscription.depth:=5"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("parameter `qos_overrides./imu.subscription`: this node has no subscription on `/imu`"), "{}", stderr(&o));
    let (o, _) = w.replay(&["-p", "qos_depth=5"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("-p `qos_depth=5`: not of the form name:=value"), "{}", stderr(&o));
}

/// issue 22: a file whose sections are all for another node configures nothing, and says so;
/// `--node-name` selects the sections as `__node:=`/`__ns:=` would.
#[test]
fn a_file_for_another_node_is_refused_until_the_node_is_named() {
    let w = Work::new("other");
    let f = w.file("other.yaml", "/fleet:\n  other_node:\n    ros__parameters:\n      filter: {estimator: jazwinski}\n");
    let (o, _) = w.replay(&["--params", &f]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(
        e.contains(&f) && e.contains("`/nav_correction_node`") && e.contains("`/fleet/other_node`") && e.contains("--node-name"),
        "{e}"
    );
    let (o, _) = w.replay(&["--params", &f, "--node-name", "other_node"]);
    assert_eq!(o.status.code(), Some(2), "other_node is not /fleet/other_node");
    let (o, out) = w.replay(&["--params", &f, "--node-name", "/fleet/other_node"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(estimators(&out), ["jazwinski".to_string()].into());
    let (o, _) = w.replay(&["--params", &f, "--node-name", "9bad"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--node-name: node name `9bad`"), "{}", stderr(&o));
}

/// issue 22: malformed parameter files are refused naming the file, never a panic.
#[test]
fn malformed_files_are_refused_naming_the_file() {
    let w = Work::new("malformed");
    for (name, text) in
        [("flow.yaml", "a: [1\n"), ("list.yaml", "- 1\n- 2\n"), ("scalar.yaml", "nav_correction_node:\n  ros__parameters: 3\n")]
    {
        let f = w.file(name, text);
        let (o, _) = w.replay(&["--params", &f]);
        assert_eq!(o.status.code(), Some(2), "{name}: {}", stderr(&o));
        assert!(stderr(&o).contains(&format!("parameter file {f}: ")), "{name}: {}", stderr(&o));
        assert!(!stderr(&o).contains("panicked"), "{}", stderr(&o));
    }
    let (o, _) = w.replay(&["--params", &w.path("missing.yaml")]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("missing.yaml"), "{}", stderr(&o));
}

/// issue 22: `navc simulate` takes platform_sim's file: its scenario, seed, duration and truth
/// rate drive the log, and the command-line flags override them.
#[test]
fn simulate_takes_the_simulators_parameter_file() {
    let w = Work::new("sim");
    let sim_file = concat!(env!("CARGO_MANIFEST_DIR"), "/config/platform_sim.yaml");
    let out = w.path("sim.jsonl");
    let o = navc(&["simulate", "--params", sim_file, "-p", "seed:=11", "-p", "duration_s:=20", "-p", "truth_rate_hz:=10", "--out", &out]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(&out).unwrap();
    let header: serde_json::Value = serde_json::from_str(text.lines().next().unwrap()).unwrap();
    assert_eq!(
        (header["seed"].as_u64(), header["duration_s"].as_f64(), header["truth_rate_hz"].as_f64()),
        (Some(11), Some(20.0), Some(10.0))
    );
    let o = navc(&["simulate", "--params", sim_file, "-p", "duration_s:=20", "-p", "truth_rate_hz:=10", "--seed", "12", "--out", &out]);
    assert!(o.status.success(), "{}", stderr(&o));
    let header: serde_json::Value = serde_json::from_str(std::fs::read_to_string(&out).unwrap().lines().next().unwrap()).unwrap();
    assert_eq!(header["seed"].as_u64(), Some(12));
    let o = navc(&["simulate", "--params", sim_file, "-p", "rate_factor:=0", "--out", &out]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("-p `rate_factor:=0`: parameter `rate_factor`: must be finite and > 0"), "{}", stderr(&o));
    let o = navc(&["simulate", "--out", &out]);
    assert_eq!(o.status.code(), Some(2), "no scenario and no parameters");
}
