//! `platform_sim` — plays a simulator scenario onto the sensor topics, with `/sim/truth` and
//! `/clock`: `platform_sim --ros-args -p scenario:=manoeuvres -p rate_factor:=20`.

use nav_correction::params::settings::SimSettings;
use nav_correction::ros::{rcl::main_support, rcl::parameters, sim_node};
use std::process::ExitCode;

fn main() -> ExitCode {
    let argv: Vec<String> = std::env::args().skip(1).collect();
    if main_support::wants_help(&argv) {
        let defaults = parameters::flatten(&serde_yaml_ng::to_value(SimSettings::default()).unwrap_or(serde_yaml_ng::Value::Null));
        let what = "plays a simulator scenario onto the sensor topics, with /sim/truth and /clock";
        print!(
            "{}",
            main_support::usage(
                "platform_sim",
                what,
                &defaults,
                &parameters::sim_descriptions(),
                &SimSettings::endpoints(|t| t.to_string()).into_iter().map(|(t, r)| (t, r, "")).collect::<Vec<_>>()
            )
        );
        return ExitCode::SUCCESS;
    }
    let run = || -> Result<(), nav_correction::ros::RosError> {
        let st = main_support::startup("platform_sim", argv)?;
        let settings = SimSettings::from_params(&st.params)?;
        main_support::runtime()?.block_on(sim_node::run(st.args, st.name, st.namespace, settings))
    };
    match run() {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("platform_sim: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}
