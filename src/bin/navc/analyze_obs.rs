//! (being written)

#[derive(clap::Args, Debug)]
pub struct ObsArgs {}

#[derive(clap::Args, Debug)]
pub struct CtrlArgs {}

pub fn run_observability(_: &ObsArgs) -> Result<(), std::process::ExitCode> {
    eprintln!("navc analyze observability: not built yet");
    Err(std::process::ExitCode::from(1))
}

pub fn run_controllability(_: &CtrlArgs) -> Result<(), std::process::ExitCode> {
    eprintln!("navc analyze controllability: not built yet");
    Err(std::process::ExitCode::from(1))
}
