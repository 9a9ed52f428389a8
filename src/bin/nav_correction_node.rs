//! `nav_correction_node` — run it `ros2 run`-style:
//! `nav_correction_node --ros-args --params-file config/nav_correction_node.yaml -p filter.estimator:=jazwinski`.
//! See README.md for topics and docs/ros.md for parameters, remaps and runtime switching.

use nav_correction::params::settings::NodeSettings;
use nav_correction::ros::{nav_node, rcl::main_support};
use std::process::ExitCode;

fn main() -> ExitCode {
    let run = || -> Result<(), nav_correction::ros::RosError> {
        let st = main_support::startup("nav_correction_node", std::env::args().skip(1).collect())?;
        let settings = NodeSettings::from_params(&st.params)?;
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
