//! `navc analyze azimuth-drift` — issue 11: on a simulated DISS-aided flight, the time until the
//! azimuth-drift estimate stays within 20 % of the truth, the §4.7 reduced-measurement method
//! against the pipeline's Kalman filter (`evaluate::azimuth_drift::compare_on_flight`).

use nav_correction::evaluate::azimuth_drift::{compare_on_flight, default_scenario, Comparison, FlightConfig, ReferenceKind};
use nav_correction::sim::Scenario;
use std::process::ExitCode;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum RefArg {
    /// The calibration flight's known εz.
    Calibration,
    /// The pipeline's long-run εz estimate on the calibration flight.
    Filter,
}

#[derive(clap::Args, Debug)]
pub struct AzimuthArgs {
    /// `azimuth_drift` (built in: DISS only, 90° turns every 15 min, εz = 3e-7 rad/s), a built-in
    /// scenario name (e.g. `doppler_only`) or a scenario file.
    #[arg(long, default_value = "azimuth_drift")]
    pub scenario: String,
    /// Flight duration, h (a scenario shorter than this flies straight on).
    #[arg(long, default_value_t = 4.0)]
    pub hours: f64,
    /// Seed (default: the scenario's).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Candidate sample periods T of the §4.7 method, s, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "60,120,300,600,1200")]
    pub periods: Vec<f64>,
    /// Reference εz of the refinement on the calibration flight.
    #[arg(long, value_enum, default_value = "calibration")]
    pub reference: RefArg,
    /// Leave out the refinement on a calibration flight.
    #[arg(long)]
    pub no_calibration: bool,
    /// Leave out the runs with the drift modelled as a random constant.
    #[arg(long)]
    pub no_constant_model: bool,
    /// Print one JSON document instead of the table.
    #[arg(long)]
    pub json: bool,
}

fn fail(code: u8, msg: impl std::fmt::Display) -> ExitCode {
    eprintln!("navc analyze azimuth-drift: {msg}");
    ExitCode::from(code)
}

fn minutes(t: Option<f64>) -> String {
    t.map_or("–".into(), |t| format!("{:.1} min", t / 60.0))
}

fn settle(t: Option<f64>) -> String {
    t.map_or("never".into(), |t| format!("{:.2} h", t / 3600.0))
}

fn print_table(name: &str, c: &Comparison) {
    println!(
        "azimuth drift εz on `{name}` (seed {}, {} h): truth εz = {:+.3e} rad/s; settles = time from which |ε̂z − εz| ≤ {:.0} % of |εz| to the end",
        c.seed,
        c.hours,
        c.truth_ez,
        100.0 * c.tolerance
    );
    println!("{:<48} {:<9} {:>9} {:>8} {:>11} {:>9} {:>10}", "method", "drift", "T", "settles", "final ε̂z", "error", "degree εz");
    for r in &c.rows {
        let mark = if r.selected && r.method.contains("model") { " *" } else { "" };
        println!(
            "{:<48} {:<9} {:>9} {:>8} {:>+11.3e} {:>+8.1}% {:>10}",
            format!("{}{mark}", r.method),
            r.drift_model,
            minutes(r.period_s),
            settle(r.settle_s),
            r.final_estimate,
            r.final_error_pct,
            r.degree.map_or("–".into(), |d| format!("{d:.2e}"))
        );
    }
    println!("* = the period the a-priori selection keeps (highest degree of εz with the S⁺ bias counted; trajectory only)");
    for model in ["markov", "constant"] {
        let kf = c.rows.iter().find(|r| r.drift_model == model && r.period_s.is_none());
        let red = c
            .rows
            .iter()
            .filter(|r| r.drift_model == model && r.period_s.is_some())
            .filter_map(|r| r.settle_s)
            .fold(None, |m: Option<f64>, t| Some(m.map_or(t, |m| m.min(t))));
        let Some(kf) = kf else { continue };
        let verdict = match (kf.settle_s, red) {
            (Some(k), Some(r)) => format!("§4.7 best {} vs filter {}: {:.2}× faster", settle(Some(r)), settle(Some(k)), k / r),
            (Some(k), None) => format!("filter settles at {}, no §4.7 variant settles: the filter wins", settle(Some(k))),
            (None, Some(r)) => format!("§4.7 settles at {}, the filter does not", settle(Some(r))),
            (None, None) => "neither settles".into(),
        };
        println!("{model} drift model: {verdict}");
    }
}

pub fn run(a: &AzimuthArgs) -> Result<(), ExitCode> {
    let sc: Scenario = if a.scenario == "azimuth_drift" {
        default_scenario().map_err(|e| fail(1, e))?
    } else {
        Scenario::builtin_or_file(&a.scenario).map_err(|e| fail(2, e))?
    };
    if !(a.hours.is_finite() && a.hours > 0.0 && a.hours <= 48.0) {
        return Err(fail(2, format!("--hours {} must be in (0, 48]", a.hours)));
    }
    if let Some(p) = a.periods.iter().find(|p| !(p.is_finite() && **p > 0.0)) {
        return Err(fail(2, format!("--periods: {p} is not a positive number of seconds")));
    }
    let mut cfg = FlightConfig::new(sc, a.hours);
    if let Some(s) = a.seed {
        cfg.seed = s;
    }
    cfg.periods_s = a.periods.clone();
    cfg.constant_drift_model = !a.no_constant_model;
    match (&mut cfg.calibration, a.no_calibration) {
        (_, true) => cfg.calibration = None,
        (Some(c), false) => {
            c.reference = match a.reference {
                RefArg::Calibration => ReferenceKind::Calibration,
                RefArg::Filter => ReferenceKind::Filter,
            }
        }
        (None, false) => {}
    }
    let c = compare_on_flight(&cfg).map_err(|e| fail(1, e))?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&c).map_err(|e| fail(1, e))?);
    } else {
        print_table(&a.scenario, &c);
    }
    Ok(())
}
