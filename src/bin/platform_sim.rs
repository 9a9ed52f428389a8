//! `platform_sim` — plays a simulator scenario onto the sensor topics, with `/sim/truth` and
//! `/clock`: `platform_sim --ros-args -p scenario:=manoeuvres -p rate_factor:=20`.

use nav_correction::params::settings::SimSettings;
use nav_correction::ros::{rcl::main_support, sim_node};
use std::process::ExitCode;

fn main() -> ExitCode {
    let run = || -> Result<(), nav_correction::ros::RosError> {
        let st = main_support::startup("platform_sim", std::env::args().skip(1).collect())?;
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
