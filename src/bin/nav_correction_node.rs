//! `nav_correction_node` — run it `ros2 run`-style:
//! `nav_correction_node --ros-args --params-file config/nav_correction_node.yaml -p filter.estimator:=jazwinski`.
//! See README.md for topics and docs/ros.md for parameters, remaps and runtime switching.

use nav_correction::params::settings::NodeSettings;
use nav_correction::ros::{nav_node, rcl::main_support, rcl::parameters};
use std::process::ExitCode;

fn main() -> ExitCode {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    if main_support::wants_help(&argv) {
        let s = NodeSettings::default();
        let defaults = parameters::flatten(&serde_yaml_ng::to_value(&s).unwrap_or(serde_yaml_ng::Value::Null));
        let what = "estimates the INS errors from GNSS, DISS and the gyros' precession angles and publishes the corrected navigation";
        let mut all = s.clone();
        (all.filter.gnss_fix.enabled, all.use_sim_time) = (true, true);
        let on = s.endpoints(|t| t.to_string());
        let topics: Vec<_> = all
            .endpoints(|t| t.to_string())
            .into_iter()
            .map(|(t, r)| {
                let when = if on.iter().any(|(o, _)| *o == t) {
                    ""
                } else if t == "/clock" {
                    "use_sim_time"
                } else {
                    "filter.gnss_fix.enabled"
                };
                (t, r, when)
            })
            .collect();
        print!("{}", main_support::usage("nav_correction_node", what, &defaults, &parameters::descriptions(), &topics));
        return ExitCode::SUCCESS;
    }
    let run = || -> Result<(), nav_correction::ros::RosError> {
        let st = main_support::startup("nav_correction_node", argv)?;
        let settings = NodeSettings::at_start(&st.params)?;
        main_support::runtime()?.block_on(nav_node::run(st.args, st.name, st.namespace, settings, st.params))
    };
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("nav_correction_node: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
