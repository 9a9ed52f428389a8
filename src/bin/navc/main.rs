//! `navc` — the nav_correction command line: `evaluate` (seeded Monte-Carlo comparison of
//! estimators against an oracle).

use anyhow::Context;
use clap::{Parser, Subcommand};
use nav_correction::evaluate::{evaluate, EvalConfig};
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(name = "navc", version, about = "INS error estimation: evaluation and tools")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Simulate a model with its true noise and compare estimators over seeded Monte-Carlo runs.
    Evaluate(EvaluateArgs),
}

#[derive(clap::Args, Debug)]
struct EvaluateArgs {
    /// Evaluation config (YAML), e.g. config/evaluate/channel3_low_noise.yaml.
    #[arg(long)]
    config: String,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
    /// Override the config's Monte-Carlo seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Override the number of runs.
    #[arg(long)]
    runs: Option<usize>,
    /// Worker threads (default: available cores). The output does not depend on it.
    #[arg(long)]
    threads: Option<usize>,
}

fn run_evaluate(args: &EvaluateArgs) -> Result<(), ExitCode> {
    let mut cfg = EvalConfig::from_file(&args.config).map_err(|e| {
        eprintln!("navc evaluate: {e}");
        ExitCode::from(2)
    })?;
    if let Some(s) = args.seed {
        cfg.seed = s;
    }
    if let Some(r) = args.runs {
        if r == 0 {
            eprintln!("navc evaluate: --runs must be ≥ 1");
            return Err(ExitCode::from(2));
        }
        cfg.runs = r;
    }
    let threads = args.threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()));
    let report = evaluate(&cfg, threads).map_err(|e| {
        eprintln!("navc evaluate: {}: {e}", args.config);
        ExitCode::from(2)
    })?;
    let out = if args.json {
        serde_json::to_string_pretty(&report).context("serialising the report").map_err(|e| {
            eprintln!("navc evaluate: {e:#}");
            ExitCode::FAILURE
        })?
    } else {
        report.table()
    };
    print_stdout(&out);
    Ok(())
}

/// Print to stdout; a closed pipe (`navc … | head`) ends quietly instead of panicking.
fn print_stdout(text: &str) {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{text}").and_then(|_| out.flush());
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let r = match &cli.command {
        Command::Evaluate(a) => run_evaluate(a),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(code) => code,
    }
}
