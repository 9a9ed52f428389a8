//! `navc analyze azimuth-drift` — issue 11: on a simulated DISS-aided flight, the time until the
//! azimuth-drift estimate stays within 20 % of the truth, the §4.7 reduced-measurement method
//! against the pipeline's Kalman filter (`evaluate::azimuth_drift::compare_on_flight`); with
//! `--bound` (issue 21), the information each has about εz and the time to a target σ: the full
//! data's Cramér–Rao and Bayesian bounds, the filter's σ from P and its actual error, and per
//! candidate T the §4.7 block alone, the blocks jointly, and the §4.7 estimate's exact RMS error
//! (`evaluate::azimuth_bound::bound_on_flight`).

use nav_correction::evaluate::azimuth_bound::{bound_on_flight, BoundConfig, BoundReport};
use nav_correction::evaluate::azimuth_drift::{
    compare_on_flight, default_scenario, racetrack_scenario, Comparison, FlightConfig, ReferenceKind,
};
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
    /// `azimuth_drift` (built in: DISS only, 90° turns every 15 min, εz = 3e-7 rad/s),
    /// `azimuth_drift_racetrack` (built in, issue 21: 33.9° S, heading 225°, 25-min legs and 180°
    /// turns, εz = −2.2e-7 rad/s), a built-in scenario name (e.g. `doppler_only`) or a scenario file.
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
    /// Instead of the settling table: the information comparison (issue 21) — time to
    /// σ(εz) ≤ the target for the full data's bounds, the filter and every §4.7 variant; the
    /// lower bound on any estimator built from the blocks; the verdict.
    #[arg(long)]
    pub bound: bool,
    /// The σ(εz) the comparison asks for, rad/s (default 20 % of the prior σ, 6e-8).
    #[arg(long)]
    pub target_sigma: Option<f64>,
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

fn opt_h(t: Option<f64>) -> String {
    t.map_or("never".into(), |t| format!("{:.2} h", t / 3600.0))
}

fn sig(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.2e}")
    } else {
        "∞".into()
    }
}

fn kmin(d: f64) -> String {
    if d == 0.0 {
        ", k always estimated".into()
    } else {
        String::new()
    }
}

fn print_bound(name: &str, r: &BoundReport) {
    println!(
        "azimuth drift εz on `{name}` (seed {}, {} h): truth εz = {:+.3e} rad/s, prior σ {:.1e}; target σ(εz) ≤ {:.2e} rad/s",
        r.seed, r.hours, r.truth_ez, r.prior_sigma, r.target_sigma
    );
    println!();
    println!("time to the target σ (the full data: every DISS sample, averaged over 1 s; actual errors held ≥ 30 min to the end):");
    println!("  {:<72} {:>9}", "full data, Bayesian bound (prior; = P of a KF with the truth's model)", opt_h(r.full_time_bayes_s));
    println!("  {:<72} {:>9}", "full data, Cramér–Rao bound of an unbiased estimator (no prior)", opt_h(r.full_time_unbiased_s));
    println!(
        "  {:<72} {:>9}   (end: error {:+.2e})",
        "full data, batch estimator (posterior mean, square-root information), actual |error|",
        opt_h(r.full_estimator.time_to_error_s),
        r.full_estimator.final_error
    );
    for f in &r.filters {
        println!(
            "  {:<72} {:>9}   (end: σ {:.2e}, error {:+.2e})",
            format!("pipeline Kalman filter, {} drift model{}, σ from P", f.drift_model, kmin(f.scale_factor_min_degree)),
            opt_h(f.time_to_sigma_s),
            f.final_sigma,
            f.final_error
        );
        println!(
            "  {:<72} {:>9}",
            format!("pipeline Kalman filter, {} drift model{}, actual |error|", f.drift_model, kmin(f.scale_factor_min_degree)),
            opt_h(f.time_to_error_s)
        );
    }
    println!("  full data: information about εz grows as t^{:.2} over the second half of the flight", r.information_exponent);
    println!();
    println!("§4.7 blocks (5 cross-track + 2 along-track samples) per period T; 10 unknowns (8 INS states, δφ, DISS scale factor):");
    println!(
        "{:>7} {:>6} {:>10} {:>7} {:>9} {:>10} {:>11} {:>10} {:>10} {:>11} {:>10} {:>10} {:>10} {:>10}",
        "T",
        "blocks",
        "λ εz",
        "|n̂_εz|",
        "alone:",
        "alone Σ I",
        "alone σ",
        "joint:",
        "joint:",
        "joint σ",
        "joint est",
        "§4.7 S⁺",
        "§4.7",
        "§4.7"
    );
    println!(
        "{:>7} {:>6} {:>10} {:>7} {:>9} {:>10} {:>11} {:>10} {:>10} {:>11} {:>10} {:>10} {:>10} {:>10}",
        "",
        "",
        "(4.3.9)",
        "",
        "estim.",
        "(rad/s)⁻²",
        "(1 blk+pr)",
        "t unbiased",
        "t Bayes",
        "end Bayes",
        "t |error|",
        "RMS end",
        "t target",
        "end error"
    );
    for p in &r.periods {
        println!(
            "{:>7} {:>6} {:>10.2e} {:>7.3} {:>9} {:>10.2e} {:>11.2e} {:>10} {:>10} {:>11} {:>10} {:>10.2e} {:>10} {:>+10.2e}",
            format!("{:.0} min", p.period_s / 60.0),
            p.blocks,
            p.lambda_with_bias,
            p.mean_null_share,
            format!("{}/{}", p.alone_estimable_blocks, p.blocks),
            p.alone_information,
            p.alone_posterior_sigma_median,
            opt_h(p.joint_time_unbiased_s),
            opt_h(p.joint_time_bayes_s),
            sig(p.joint_final.bayes),
            opt_h(p.joint_estimator.time_to_error_s),
            p.s47_final_rms,
            opt_h(p.s47_time_s),
            p.s47_final_error
        );
    }
    println!();
    println!("independent windows of the full data (every sample of the window, all unknowns free; information summed):");
    for w in &r.windows {
        println!(
            "  {:>4.0} min windows: εz estimable in {}/{}, σ at the end {}, time to the target {}",
            w.window_s / 60.0,
            w.estimable,
            w.windows,
            sig(w.final_sigma),
            opt_h(w.time_s)
        );
    }
    println!();
    println!("σ(εz) over the flight, rad/s:");
    println!(
        "{:>6} {:>12} {:>12} {:>14} {:>12} {:>12} {:>12} {:>14}",
        "t", "full Bayes", "full CR", "blocks jointly", "§4.7 RMS", "filter σ", "filter |err|", "filter k |err|"
    );
    for c in &r.checkpoints {
        println!(
            "{:>6} {:>12} {:>12} {:>14} {:>12} {:>12} {:>12} {:>14}",
            format!("{:.1} h", c.t_s / 3600.0),
            sig(c.full.bayes),
            sig(c.full.unbiased),
            sig(c.best_joint_bayes),
            sig(c.best_s47_rms),
            sig(c.filter_sigma),
            sig(c.filter_error),
            sig(c.filter_k_error)
        );
    }
    println!("(blocks jointly and §4.7 RMS: the best T at that time; filter: constant drift model; filter k: with k always estimated)");
    println!();
    println!("verdict:");
    for line in r.verdict.lines() {
        println!("  {line}");
    }
}

pub fn run(a: &AzimuthArgs) -> Result<(), ExitCode> {
    let sc: Scenario = match a.scenario.as_str() {
        "azimuth_drift" => default_scenario().map_err(|e| fail(1, e))?,
        "azimuth_drift_racetrack" => racetrack_scenario().map_err(|e| fail(1, e))?,
        other => Scenario::builtin_or_file(other).map_err(|e| fail(2, e))?,
    };
    if !(a.hours.is_finite() && a.hours > 0.0 && a.hours <= 48.0) {
        return Err(fail(2, format!("--hours {} must be in (0, 48]", a.hours)));
    }
    if let Some(p) = a.periods.iter().find(|p| !(p.is_finite() && **p > 0.0)) {
        return Err(fail(2, format!("--periods: {p} is not a positive number of seconds")));
    }
    if a.bound {
        let mut cfg = BoundConfig::new(sc, a.hours);
        if let Some(s) = a.seed {
            cfg.seed = s;
        }
        cfg.periods_s = a.periods.clone();
        if let Some(t) = a.target_sigma {
            if !(t.is_finite() && t > 0.0) {
                return Err(fail(2, format!("--target-sigma {t} must be finite and > 0")));
            }
            cfg.target_sigma = t;
        }
        let r = bound_on_flight(&cfg).map_err(|e| fail(1, e))?;
        if a.json {
            println!("{}", serde_json::to_string_pretty(&r).map_err(|e| fail(1, e))?);
        } else {
            print_bound(&a.scenario, &r);
        }
        return Ok(());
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
