//! `navc` — the nav_correction command line: `evaluate` (seeded Monte-Carlo comparison of
//! estimators against an oracle), `simulate` (play a scenario into a log) and `bench` (ns per
//! estimator step; see docs/benchmarks.md).

mod analyze;
mod bench;
mod bench_live;
mod gmdh_cli;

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
    Replay(ReplayArgs),
    /// Observability / controllability analysis and LQR (monograph ch. 4; docs/analysis.md).
    Analyze(analyze::AnalyzeArgs),
    /// Fit the GMDH forecaster to a CSV series and forecast past it (JSON; docs/bridging.md).
    Gmdh(gmdh_cli::GmdhArgs),
}

#[derive(clap::Args, Debug)]
struct ReplayArgs {
    /// Simulator log (`navc simulate --out`).
    #[arg(long)]
    log: std::path::PathBuf,
    /// Pipeline settings (YAML, keys of `PipelineConfig`); default: all defaults.
    #[arg(long)]
    params: Option<String>,
    /// Output (JSON Lines: corrected navigation, error estimates, mode changes).
    #[arg(long)]
    out: std::path::PathBuf,
}

fn replay_fail(code: u8, msg: String) -> ExitCode {
    eprintln!("navc replay: {msg}");
    ExitCode::from(code)
}

fn run_replay(a: &ReplayArgs) -> Result<(), ExitCode> {
    use nav_correction::fusion::Pipeline;
    use nav_correction::sim::log::LogReader;
    use std::io::Write;
    let cfg = replay_config(a.params.as_deref())?;
    let reader = LogReader::open(&a.log).map_err(|e| replay_fail(2, e.to_string()))?;
    let mut pipe = Pipeline::new(cfg).map_err(|e| replay_fail(2, e.to_string()))?;
    let tmp = a.out.with_extension("partial");
    let file = std::fs::File::create(&tmp).map_err(|e| replay_fail(1, format!("{}: {e}", tmp.display())))?;
    let mut w = std::io::BufWriter::new(file);
    let mut score = VelocityScore::default();
    play(reader, &mut pipe, &mut w, &mut score)?;
    w.flush().map_err(|e| replay_fail(1, e.to_string()))?;
    drop(w);
    std::fs::rename(&tmp, &a.out).map_err(|e| replay_fail(1, e.to_string()))?;
    print_replay_summary(&pipe, &a.log, &score);
    Ok(())
}

/// `--params` (YAML, keys of `PipelineConfig`), or the defaults.
fn replay_config(params: Option<&str>) -> Result<nav_correction::fusion::PipelineConfig, ExitCode> {
    match params {
        None => Ok(nav_correction::fusion::PipelineConfig::default()),
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| replay_fail(2, format!("{p}: {e}")))?;
            nav_correction::yaml::parse(&text).map_err(|e| replay_fail(2, format!("{p}: at `{}`: {}", e.key, e.message)))
        }
    }
}

/// Every record of the log through the pipeline, its outputs written as they come (and the
/// flush's at the end); truth and INS velocities go to the score.
fn play(
    reader: nav_correction::sim::log::LogReader,
    pipe: &mut nav_correction::fusion::Pipeline,
    w: &mut impl std::io::Write,
    score: &mut VelocityScore,
) -> Result<(), ExitCode> {
    use nav_correction::fusion::Input;
    use nav_correction::sim::log::Record;
    // one step buffer for the whole replay: no allocation per input
    let mut step = nav_correction::fusion::Step::default();
    for rec in reader {
        let rec = rec.map_err(|e| replay_fail(2, e.to_string()))?;
        if let Record::Truth { nav, .. } = &rec {
            score.truth.push_back((nav.t_s, nav.vel_enu_mps));
            continue;
        }
        let Some(input) = rec.input() else { continue };
        if let Input::Ins(i) = &input {
            score.ins_vel.push_back((i.t_s, i.vel_enu_mps));
        }
        step.verdicts.clear();
        pipe.push_into(input, &mut step);
        write_outputs(w, step.outputs.drain(..), score).map_err(|e| replay_fail(1, e))?;
    }
    let outs = pipe.flush().outputs;
    write_outputs(w, outs, score).map_err(|e| replay_fail(1, e))
}

/// Outputs as JSON Lines; each corrected output is scored against the truth first.
fn write_outputs(
    w: &mut impl std::io::Write,
    outs: impl IntoIterator<Item = nav_correction::fusion::Output>,
    score: &mut VelocityScore,
) -> Result<(), String> {
    for o in outs {
        if let nav_correction::fusion::Output::Corrected(c) = &o {
            score.add(c.t_s, &c.vel_enu_mps);
        }
        serde_json::to_writer(&mut *w, &o).map_err(|e| e.to_string())?;
        w.write_all(b"\n").map_err(|e| e.to_string())?;
    }
    Ok(())
}

/// Horizontal velocity error of the raw INS and of the corrected output against the truth, at
/// the stamps all three share after the first 60 s.
#[derive(Default)]
struct VelocityScore {
    /// (stamp, ENU velocity) not yet matched, oldest first.
    truth: std::collections::VecDeque<(f64, [f64; 3])>,
    ins_vel: std::collections::VecDeque<(f64, [f64; 3])>,
    raw_sq: f64,
    cor_sq: f64,
    n: u64,
}

impl VelocityScore {
    /// A corrected velocity at `t_s`: the older truth and INS samples are dropped, a matching
    /// pair scored.
    #[allow(clippy::needless_range_loop)] // the two axes of three, as the score has always summed them
    fn add(&mut self, t_s: f64, vel_enu_mps: &[f64; 3]) {
        while self.truth.front().is_some_and(|t| t.0 < t_s - 1e-9) {
            self.truth.pop_front();
        }
        while self.ins_vel.front().is_some_and(|t| t.0 < t_s - 1e-9) {
            self.ins_vel.pop_front();
        }
        if let (Some(t), Some(i)) = (self.truth.front(), self.ins_vel.front()) {
            if (t.0 - t_s).abs() < 1e-9 && t_s > 60.0 {
                for k in 0..2 {
                    self.raw_sq += (i.1[k] - t.1[k]).powi(2);
                    self.cor_sq += (vel_enu_mps[k] - t.1[k]).powi(2);
                }
                self.n += 1;
            }
        }
    }

    /// RMS per axis of a sum of squares over both axes.
    fn rms(&self, s: f64) -> f64 {
        if self.n > 0 {
            (s / (2 * self.n) as f64).sqrt()
        } else {
            f64::NAN
        }
    }
}

/// The replay's summary on stderr: velocity error, input counters, and each aid's line.
fn print_replay_summary(pipe: &nav_correction::fusion::Pipeline, log: &std::path::Path, score: &VelocityScore) {
    let c = pipe.counters();
    eprintln!(
        "navc replay: {} ({}): horizontal velocity error RMS after 60 s: raw INS {:.4} m/s, corrected {:.4} m/s; inputs {} accepted, {} late, {} rejected, {} duplicates, {} time outliers; {} refused steps, {} resets",
        pipe.estimator_name(),
        log.display(),
        score.rms(score.raw_sq),
        score.rms(score.cor_sq),
        c.accepted,
        c.late,
        c.rejected_input,
        c.duplicates,
        c.time_outliers,
        c.refused_steps,
        c.resets
    );
    for s in pipe.aid_statuses().filter(|s| s.received > 0) {
        eprintln!(
            "  {:<14} received {:>7}  fused {:>7} ({:.2} %)  gated {:>5}  invalid {:>5}  late {:>5}  duplicate {:>4}  refused {:>4}  floored {:>5}  lock-out recoveries {}",
            s.name,
            s.received,
            s.fused,
            100.0 * s.fused as f64 / s.received as f64,
            s.rejected_gate,
            s.rejected_invalid,
            s.late,
            s.duplicate,
            s.refused,
            s.floored,
            s.gate_resets
        );
    }
}

#[derive(clap::Args, Debug)]
struct SimulateArgs {
    /// Scenario file, e.g. config/scenarios/manoeuvres.yaml.
    #[arg(long)]
    scenario: String,
    /// Override the scenario's seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Override the simulated duration, s.
    #[arg(long)]
    duration: Option<f64>,
    /// Override the truth rate, Hz.
    #[arg(long)]
    rate: Option<f64>,
    /// Output log (JSON Lines; written to a temporary file and renamed when complete).
    #[arg(long)]
    out: std::path::PathBuf,
}

fn run_simulate(a: &SimulateArgs) -> Result<(), ExitCode> {
    use nav_correction::sim::log::{LogHeader, LogWriter, SCHEMA, VERSION};
    use nav_correction::sim::{Scenario, Simulator};
    use std::io::IsTerminal;
    let fail = |code: u8, msg: String| {
        eprintln!("navc simulate: {msg}");
        ExitCode::from(code)
    };
    let mut sc = Scenario::from_file(&a.scenario).map_err(|e| fail(2, e.to_string()))?;
    if let Some(d) = a.duration {
        sc.duration_s = Some(d);
    }
    if let Some(r) = a.rate {
        sc.truth_rate_hz = r;
    }
    if let Some(s) = a.seed {
        sc.seed = s;
    }
    sc.validate(&a.scenario).map_err(|e| fail(2, format!("after command-line overrides: {e}")))?;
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
    let mut w = LogWriter::create(&a.out, &header).map_err(|e| fail(1, e.to_string()))?;
    let progress = std::io::stderr().is_terminal();
    let total = sim.ticks().max(1);
    let started = std::time::Instant::now();
    let mut sink = |r| w.write(&r).map_err(|e| e.to_string());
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
    let records = w.finish().map_err(|e| fail(1, e.to_string()))?;
    let wall = started.elapsed().as_secs_f64();
    if progress {
        eprintln!();
    }
    eprintln!(
        "navc simulate: {} records, {duration:.0} s simulated in {wall:.2} s ({:.0}× real time) → {}",
        records,
        duration / wall.max(1e-9),
        a.out.display()
    );
    Ok(())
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
        Command::Replay(a) => run_replay(a),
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
