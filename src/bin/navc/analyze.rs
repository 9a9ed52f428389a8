//! `navc analyze observability|controllability|lqr|azimuth-drift|autonomous-mc` — the analysis
//! tools of ch. 4 on the models (channel3, test4, platform8, platform10, lateral), and the flight
//! experiments above the simulator and the pipeline, as tables or `--json`.

#[path = "analyze_autonomous.rs"]
mod analyze_autonomous;
#[path = "analyze_azimuth.rs"]
mod analyze_azimuth;
#[path = "analyze_lqr.rs"]
mod analyze_lqr;
#[path = "analyze_obs.rs"]
mod analyze_obs;

use clap::Subcommand;
use std::process::ExitCode;

#[derive(clap::Args, Debug)]
pub struct AnalyzeArgs {
    #[command(subcommand)]
    pub what: AnalyzeWhat,
}

#[derive(Subcommand, Debug)]
pub enum AnalyzeWhat {
    /// Rank tests, Cramer and modal criteria, numerical observability degrees.
    Observability(analyze_obs::ObsArgs),
    /// Rank test, Cramer and modal criteria, degrees of controllability.
    Controllability(analyze_obs::CtrlArgs),
    /// LQR (continuous / discrete Riccati) and the controllability-degree parameter sweep.
    Lqr(analyze_lqr::LqrArgs),
    /// Issue 11: time to a 20 % azimuth-drift estimate on a DISS-aided flight, §4.7 vs the filter.
    AzimuthDrift(analyze_azimuth::AzimuthArgs),
    /// Issue 21: the autonomous mode over seeded draws of the INS errors, headings and
    /// manoeuvres (cold start, or aided → outage → aided): percentiles and ±3σ coverage.
    AutonomousMc(analyze_autonomous::McArgs),
}

pub fn run(a: &AnalyzeArgs) -> Result<(), ExitCode> {
    match &a.what {
        AnalyzeWhat::Observability(o) => analyze_obs::run_observability(o),
        AnalyzeWhat::Controllability(c) => analyze_obs::run_controllability(c),
        AnalyzeWhat::Lqr(l) => analyze_lqr::run(l),
        AnalyzeWhat::AzimuthDrift(z) => analyze_azimuth::run(z),
        AnalyzeWhat::AutonomousMc(m) => analyze_autonomous::run(m),
    }
}
