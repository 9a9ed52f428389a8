//! `navc analyze autonomous-mc` — issue 21, item 3: the autonomous mode over seeded draws
//! (`evaluate::autonomous_mc`): the cold-start flight, or aided → outage → aided, with the
//! position ratio's percentiles against the free INS (and prediction alone) and the ±3σ coverage
//! of the published σ. docs/autonomous.md ("Over draws") has the measured numbers.

use nav_correction::evaluate::autonomous_mc::{self as mc, draw_scenario, ErrorDraws, McConfig, Profile};
use std::process::ExitCode;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ProfileArg {
    /// No external velocity at any time (the autonomous mode from a cold start, 1 h by default).
    Cold,
    /// GNSS velocity + DISS for `--aided-s`, none for `--outage-s`, both again for `--after-s`.
    AidedOutage,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ErrorsArg {
    /// Drawn from what the pipeline's prior and noise settings state (the consistency test).
    Prior,
    /// The shipped `autonomous` scenario's magnitudes as σ (constant drifts, biases, angles).
    Scenario,
}

#[derive(clap::Args, Debug)]
pub struct McArgs {
    /// Number of draws.
    #[arg(long, default_value_t = 50)]
    pub draws: usize,
    /// Seed of the draws (same seed and settings, same numbers).
    #[arg(long, default_value_t = 2101)]
    pub seed: u64,
    /// Legs of 4–10 min joined by turns of 60°–180° at 25° bank (drawn per draw) instead of
    /// straight flight; a draw's errors are the same either way.
    #[arg(long)]
    pub manoeuvres: bool,
    #[arg(long, value_enum, default_value = "cold")]
    pub profile: ProfileArg,
    #[arg(long, value_enum, default_value = "prior")]
    pub errors: ErrorsArg,
    /// Pipeline settings (YAML, the keys of `navc replay --params`); the `prior` draws take their
    /// σ from them. Default: all defaults.
    #[arg(long)]
    pub params: Option<String>,
    /// Truth / INS / precession rate, Hz (≥ 10).
    #[arg(long, default_value_t = 10.0)]
    pub rate: f64,
    /// Cold: the flight, s.
    #[arg(long, default_value_t = 3600.0)]
    pub duration_s: f64,
    /// Aided → outage → aided: the aided hour, the outage and the aided stretch after it, s.
    #[arg(long, default_value_t = 3600.0)]
    pub aided_s: f64,
    #[arg(long, default_value_t = 1200.0)]
    pub outage_s: f64,
    #[arg(long, default_value_t = 300.0)]
    pub after_s: f64,
    #[arg(long, default_value_t = 55.75)]
    pub lat_deg: f64,
    #[arg(long, default_value_t = 200.0)]
    pub speed_mps: f64,
    /// Draw with these σ instead (YAML, any keys of the report's `sigmas`; the others those of
    /// `--errors`): an ablation, one error source at a time.
    #[arg(long)]
    pub sigmas: Option<String>,
    /// Worker threads (default: available cores). The numbers do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print one JSON document (settings, σ drawn with, summary, every draw) instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Write draw K's scenario (YAML) to FILE and stop: `navc simulate --scenario FILE` and
    /// `navc replay` fly the same draw.
    #[arg(long, num_args = 2, value_names = ["K", "FILE"])]
    pub scenario_out: Option<Vec<String>>,
}

fn fail(code: u8, msg: impl std::fmt::Display) -> ExitCode {
    eprintln!("navc analyze autonomous-mc: {msg}");
    ExitCode::from(code)
}

pub fn run(a: &McArgs) -> Result<(), ExitCode> {
    let pipeline = match &a.params {
        None => Default::default(),
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| fail(2, format!("{p}: {e}")))?;
            nav_correction::yaml::parse(&text).map_err(|e| fail(2, format!("{p}: at `{}`: {}", e.key, e.message)))?
        }
    };
    let mut cfg = McConfig {
        profile: match a.profile {
            ProfileArg::Cold => Profile::Cold,
            ProfileArg::AidedOutage => Profile::AidedOutage,
        },
        errors: match a.errors {
            ErrorsArg::Prior => ErrorDraws::Prior,
            ErrorsArg::Scenario => ErrorDraws::Scenario,
        },
        draws: a.draws,
        seed: a.seed,
        manoeuvres: a.manoeuvres,
        rate_hz: a.rate,
        duration_s: a.duration_s,
        aided_s: a.aided_s,
        outage_s: a.outage_s,
        after_s: a.after_s,
        lat_deg: a.lat_deg,
        speed_mps: a.speed_mps,
        pipeline,
        sigmas: None,
        threads: a.threads.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())),
    };
    if let Some(p) = &a.sigmas {
        let text = std::fs::read_to_string(p).map_err(|e| fail(2, format!("{p}: {e}")))?;
        let over: serde_json::Value =
            nav_correction::yaml::parse(&text).map_err(|e| fail(2, format!("{p}: at `{}`: {}", e.key, e.message)))?;
        let mut base = serde_json::to_value(cfg.draw_sigmas()).map_err(|e| fail(1, e))?;
        let Some(o) = over.as_object() else { return Err(fail(2, format!("{p}: a mapping of the `sigmas` keys"))) };
        for (k, v) in o {
            base[k] = v.clone();
        }
        cfg.sigmas = Some(serde_json::from_value(base).map_err(|e| fail(2, format!("{p}: {e}")))?);
    }
    if let Some(v) = &a.scenario_out {
        let k: usize = v[0].parse().map_err(|e| fail(2, format!("--scenario-out K: {e}")))?;
        let sc = draw_scenario(&cfg, k).map_err(|e| fail(2, e))?;
        let text = serde_yaml_ng::to_string(&sc).map_err(|e| fail(1, e))?;
        std::fs::write(&v[1], text).map_err(|e| fail(1, format!("{}: {e}", v[1])))?;
        eprintln!("navc analyze autonomous-mc: draw {k}'s scenario → {}", v[1]);
        return Ok(());
    }
    let report = mc::run(&cfg).map_err(|e| fail(2, e))?;
    let out = if a.json { serde_json::to_string_pretty(&report).map_err(|e| fail(1, e))? } else { report.table() };
    use std::io::Write;
    let mut o = std::io::stdout().lock();
    let _ = writeln!(o, "{out}").and_then(|_| o.flush());
    Ok(())
}
