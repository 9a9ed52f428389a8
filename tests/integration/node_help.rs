//! `nav_correction_node --help` and `platform_sim --help` print their usage, every parameter with
//! its default, and their topics, and exit 0, like a ROS executable (issue 23, item 8; before: an
//! error about an unknown argument). Nothing here starts DDS: help is printed before the node is.
#![cfg(feature = "ros")]

use nav_correction::params::settings::{NodeSettings, SimSettings};
use nav_correction::ros::rcl::parameters::flatten;
use std::process::Command;

fn help(bin: &str, flag: &str) -> String {
    let o = Command::new(bin).arg(flag).output().unwrap();
    assert!(o.status.success(), "{bin} {flag}: exit {:?}\n{}", o.status.code(), String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).unwrap()
}

#[test]
fn node_help_lists_every_parameter_with_its_default_and_every_topic() {
    let bin = env!("CARGO_BIN_EXE_nav_correction_node");
    let text = help(bin, "--help");
    assert!(text.starts_with("nav_correction_node — ") && text.contains("Usage: nav_correction_node [--ros-args"), "{text}");
    let defaults = flatten(&serde_yaml_ng::to_value(NodeSettings::default()).unwrap());
    assert!(defaults.len() > 100);
    for k in defaults.keys() {
        assert!(text.lines().any(|l| l.trim_start().starts_with(&format!("{k} "))), "parameter {k} missing from --help");
    }
    assert!(text.contains("  filter.estimator ") && text.contains("kalman; "), "a default and its description");
    for t in [
        "/ins/solution",
        "/gnss/velocity",
        "/doppler/velocity",
        "/gyro/precession_angles",
        "/nav/corrected",
        "/nav/odometry",
        "/diagnostics",
    ] {
        assert!(text.contains(t), "topic {t} missing");
    }
    assert!(text.contains("/gnss/fix  (with filter.gnss_fix.enabled)") && text.contains("/clock  (with use_sim_time)"), "{text}");
    assert_eq!(help(bin, "-h"), text);
    // an unknown argument is still an error, and says how to ask for help
    let o = Command::new(bin).arg("--bogus").output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("nav_correction_node --help"));
}

#[test]
fn sim_help_lists_every_parameter_and_its_topics() {
    let bin = env!("CARGO_BIN_EXE_platform_sim");
    let text = help(bin, "--help");
    assert!(text.starts_with("platform_sim — ") && text.contains("Usage: platform_sim [--ros-args"), "{text}");
    for k in flatten(&serde_yaml_ng::to_value(SimSettings::default()).unwrap()).keys() {
        assert!(text.lines().any(|l| l.trim_start().starts_with(&format!("{k} "))), "parameter {k} missing from --help");
    }
    for t in ["/ins/solution", "/sim/truth", "/clock"] {
        assert!(text.contains(&format!("publishes    {t}")), "topic {t} missing:\n{text}");
    }
}
