//! `navc` — the nav_correction command line: `evaluate` (seeded Monte-Carlo comparison of
//! estimators against an oracle) and `bench` (ns per estimator step; see docs/benchmarks.md).

mod bench;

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
    /// Time one platform8 predict + 2-D update per estimator (see docs/benchmarks.md).
    Bench(bench::BenchArgs),
}

#[derive(clap::Args, Debug)]
struct EvaluateArgs {
    /// Evaluation config (YAML), e.g. config/evaluate/channel3_high_noise.yaml. Default: the
    /// embedded config/evaluate/channel3_low_noise.yaml.
    #[arg(long)]
    config: Option<String>,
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

/// The default evaluation, compiled in so that `navc evaluate` runs anywhere.
const EMBEDDED_CONFIG: &str = include_str!("../../../config/evaluate/channel3_low_noise.yaml");
const EMBEDDED_NAME: &str = "(embedded) config/evaluate/channel3_low_noise.yaml";

fn run_evaluate(args: &EvaluateArgs) -> Result<(), ExitCode> {
    let parsed = match &args.config {
        Some(path) => EvalConfig::from_file(path),
        None => EvalConfig::from_yaml(EMBEDDED_CONFIG, EMBEDDED_NAME),
    };
    let name = args.config.as_deref().unwrap_or(EMBEDDED_NAME);
    let mut cfg = parsed.map_err(|e| {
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
        eprintln!("navc evaluate: {name}: {e}");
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
        Command::Bench(a) => bench::run(a).map_err(|e| {
            eprintln!("navc bench: {e:#}");
            ExitCode::FAILURE
        }),
    };
    match r {
        Ok(()) => ExitCode::SUCCESS,
        Err(code) => code,
    }
}
