//! `navc` — the nav_correction command line: `evaluate` (seeded Monte-Carlo comparison of
//! estimators against an oracle), `simulate` (play a scenario into a log) and `bench` (ns per
//! estimator step; see docs/benchmarks.md).

mod analyze;
mod bench;
mod bench_live;
mod gmdh_cli;
mod params_cli;
mod replay;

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
    /// Play a scenario and write the log (truth, INS, precession angles, DISS, GNSS; JSON Lines).
    Simulate(SimulateArgs),
    /// Run a recorded log through the pipeline the node uses; write its outputs (JSON Lines).
    Replay(replay::ReplayArgs),
    /// Observability / controllability analysis and LQR (monograph ch. 4; docs/analysis.md).
    Analyze(analyze::AnalyzeArgs),
    /// Fit the GMDH forecaster to a CSV series and forecast past it (JSON; docs/bridging.md).
    Gmdh(gmdh_cli::GmdhArgs),
}

#[derive(clap::Args, Debug)]
struct SimulateArgs {
    /// Scenario file, e.g. config/scenarios/manoeuvres.yaml. Default: platform_sim's `scenario`
    /// parameter (a built-in name or a file) when parameters are given.
    #[arg(long)]
    scenario: Option<String>,
    /// Override the scenario's seed (and the `seed` parameter).
    #[arg(long)]
    seed: Option<u64>,
    /// Override the simulated duration, s (and the `duration_s` parameter).
    #[arg(long)]
    duration: Option<f64>,
    /// Override the truth rate, Hz (and the `truth_rate_hz` parameter).
    #[arg(long)]
    rate: Option<f64>,
    /// platform_sim's parameters (e.g. `--params config/platform_sim.yaml -p seed:=7`): its
    /// `scenario`, `seed`, `duration_s` and `truth_rate_hz` drive the simulation; the others
    /// (rate factor, QoS, frames, waits) are checked as platform_sim checks them and otherwise
    /// concern only the live simulator.
    #[command(flatten)]
    params: params_cli::ParamArgs,
    /// Output log (JSON Lines; written to a temporary file and renamed when complete).
    #[arg(long, required_unless_present = "bag")]
    out: Option<std::path::PathBuf>,
    /// Output bag (a rosbag2 directory, MCAP): the simulator's topics (the inputs, `/sim/truth`,
    /// `/clock`), each message received at its release time.
    #[arg(long)]
    bag: Option<std::path::PathBuf>,
}

fn run_simulate(a: &SimulateArgs) -> Result<(), ExitCode> {
    use nav_correction::sim::log::{LogHeader, LogWriter, SCHEMA, VERSION};
    use nav_correction::sim::{Scenario, Simulator};
    use std::io::IsTerminal;
    let fail = |code: u8, msg: String| {
        eprintln!("navc simulate: {msg}");
        ExitCode::from(code)
    };
    let settings = params_cli::sim_settings(&a.params).map_err(|e| fail(2, e))?;
    let (name, sc) = match (&a.scenario, &settings) {
        (Some(path), _) => (path.clone(), Scenario::from_file(path)),
        (None, Some(s)) => (s.scenario.clone(), Scenario::builtin_or_file(&s.scenario)),
        (None, None) => {
            return Err(fail(2, "give --scenario FILE, or platform_sim's parameters (--params FILE, -p scenario:=NAME)".into()))
        }
    };
    let mut sc = sc.map_err(|e| fail(2, e.to_string()))?;
    if let Some(s) = &settings {
        sc.seed = s.seed.unwrap_or(sc.seed);
        sc.duration_s = s.duration_s.or(sc.duration_s);
        sc.truth_rate_hz = s.truth_rate_hz.unwrap_or(sc.truth_rate_hz);
    }
    if let Some(d) = a.duration {
        sc.duration_s = Some(d);
    }
    if let Some(r) = a.rate {
        sc.truth_rate_hz = r;
    }
    if let Some(s) = a.seed {
        sc.seed = s;
    }
    sc.validate(&name).map_err(|e| fail(2, format!("after command-line overrides: {e}")))?;
    let duration = sc.duration();
    let mut sim = Simulator::new(&sc, sc.seed, duration, sc.truth_rate_hz).map_err(|e| fail(2, e.to_string()))?;
    let header = LogHeader {
        schema: SCHEMA.into(),
        version: VERSION,
        seed: sc.seed,
        truth_rate_hz: sc.truth_rate_hz,
        duration_s: duration,
        scenario: serde_json::to_value(&sc).map_err(|e| fail(1, e.to_string()))?,
    };
    let mut w = match &a.out {
        Some(out) => Some(LogWriter::create(out, &header).map_err(|e| fail(1, e.to_string()))?),
        None => None,
    };
    let mut bag = flight_bag(a.bag.as_deref()).map_err(|e| fail(1, e))?;
    let progress = std::io::stderr().is_terminal();
    let total = sim.ticks().max(1);
    let started = std::time::Instant::now();
    let mut records = 0u64;
    let mut sink = |r: nav_correction::sim::log::Record| {
        records += 1;
        if let Some(b) = &mut bag {
            b.record(&r)?;
        }
        match &mut w {
            Some(w) => w.write(&r).map_err(|e| e.to_string()),
            None => Ok(()),
        }
    };
    loop {
        match sim.step(&mut sink) {
            Ok(true) => {}
            Ok(false) => break,
            Err(e) => return Err(fail(1, e.to_string())), // the writer's Drop removes the partial file
        }
        if progress && sim.tick_index() % 10_000 == 0 {
            eprint!(
                "\r{:5.1} % ({:.0} s of {:.0} s)",
                100.0 * sim.tick_index() as f64 / total as f64,
                sim.tick_index() as f64 / sc.truth_rate_hz,
                duration
            );
        }
    }
    if let Some(w) = w {
        w.finish().map_err(|e| fail(1, e.to_string()))?;
    }
    if let Some(b) = bag {
        b.finish().map_err(|e| fail(1, e))?;
    }
    let written: Vec<String> = a.out.iter().chain(&a.bag).map(|p| p.display().to_string()).collect();
    let wall = started.elapsed().as_secs_f64();
    if progress {
        eprintln!();
    }
    eprintln!(
        "navc simulate: {} records, {duration:.0} s simulated in {wall:.2} s ({:.0}× real time) → {}",
        records,
        duration / wall.max(1e-9),
        written.join(" and ")
    );
    Ok(())
}

/// `--bag`: the flight as a bag too.
#[cfg(feature = "bag")]
fn flight_bag(dir: Option<&std::path::Path>) -> Result<Option<FlightSink>, String> {
    dir.map(|d| nav_correction::bag::flight::FlightBag::create(d, "map", "base_link").map(FlightSink))
        .transpose()
        .map_err(|e| e.to_string())
}

#[cfg(not(feature = "bag"))]
fn flight_bag(dir: Option<&std::path::Path>) -> Result<Option<FlightSink>, String> {
    match dir {
        Some(_) => Err("--bag: this navc was built without the `bag` feature".into()),
        None => Ok(None),
    }
}

#[cfg(feature = "bag")]
struct FlightSink(nav_correction::bag::flight::FlightBag);

#[cfg(feature = "bag")]
impl FlightSink {
    fn record(&mut self, r: &nav_correction::sim::log::Record) -> Result<(), String> {
        self.0.record(r).map_err(|e| e.to_string())
    }
    fn finish(self) -> Result<u64, String> {
        self.0.finish().map_err(|e| e.to_string())
    }
}

#[cfg(not(feature = "bag"))]
enum FlightSink {}

#[cfg(not(feature = "bag"))]
impl FlightSink {
    fn record(&mut self, _: &nav_correction::sim::log::Record) -> Result<(), String> {
        match *self {}
    }
    fn finish(self) -> Result<u64, String> {
        match self {}
    }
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
        Command::Simulate(a) => run_simulate(a),
        Command::Replay(a) => replay::run(a),
        Command::Analyze(a) => analyze::run(a),
        Command::Gmdh(a) => gmdh_cli::run(a),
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
