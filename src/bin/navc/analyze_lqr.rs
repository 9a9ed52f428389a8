//! (being written)

#[derive(clap::Args, Debug)]
pub struct LqrArgs {}

pub fn run(_: &LqrArgs) -> Result<(), std::process::ExitCode> {
    eprintln!("navc analyze lqr: not built yet");
    Err(std::process::ExitCode::from(1))
}
