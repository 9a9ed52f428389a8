//! `navc gmdh`: fit the crate's GMDH to a series from a CSV file and forecast past its history —
//! the command `scripts/bench_gmdh.py` times against the PyPI `gmdh` package and a least-squares
//! harmonic fit (docs/bridging.md).

use nav_correction::forecast::gmdh::{self, Basis, Criterion, GmdhConfig};
use nav_correction::model::{EARTH_RADIUS_M, EARTH_RATE_RPS, GRAVITY_MPS2};
use std::process::ExitCode;

#[derive(clap::Args, Debug)]
pub struct GmdhArgs {
    /// CSV with a header `t_s,y` (more columns are ignored); t increasing.
    #[arg(long)]
    csv: std::path::PathBuf,
    /// The history ends here (τ = 0 of the model), s; later rows are forecast. Default: the last row.
    #[arg(long)]
    train_until: Option<f64>,
    /// The held-out part at the history's end (GMDH's external criterion), s.
    #[arg(long, default_value_t = 600.0)]
    test_s: f64,
    /// `regularity` | `unbiasedness` | `combined`.
    #[arg(long, default_value = "combined")]
    criterion: String,
    /// Switch trend reservation off.
    #[arg(long)]
    no_reservation: bool,
    /// Offer u_i·u_j in the partial descriptions.
    #[arg(long)]
    products: bool,
    /// Latitude for the Foucault side bands, degrees.
    #[arg(long, default_value_t = 55.0)]
    lat_deg: f64,
    /// Fit this many times and report the fastest (timing).
    #[arg(long, default_value_t = 1)]
    repeat: usize,
}

fn read_csv(path: &std::path::Path) -> Result<(Vec<f64>, Vec<f64>), String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().ok_or("empty file")?.split(',').map(str::trim).collect();
    let col = |name: &str| header.iter().position(|h| *h == name).ok_or(format!("no column `{name}` in the header {header:?}"));
    let (it, iy) = (col("t_s")?, col("y")?);
    let (mut t, mut y) = (Vec::new(), Vec::new());
    for (n, line) in lines.enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let f: Vec<&str> = line.split(',').collect();
        let num = |i: usize| -> Result<f64, String> {
            f.get(i).ok_or(format!("line {}: too few columns", n + 2))?.trim().parse::<f64>().map_err(|e| format!("line {}: {e}", n + 2))
        };
        t.push(num(it)?);
        y.push(num(iy)?);
    }
    Ok((t, y))
}

pub fn run(a: &GmdhArgs) -> Result<(), ExitCode> {
    let fail = |msg: String| {
        eprintln!("navc gmdh: {msg}");
        ExitCode::from(2)
    };
    let (t, y) = read_csv(&a.csv).map_err(fail)?;
    let end = a.train_until.unwrap_or_else(|| t.last().copied().unwrap_or(0.0));
    let n = t.partition_point(|&x| x <= end);
    if n < 2 {
        return Err(fail(format!("no history before --train-until {end}")));
    }
    let tau: Vec<f64> = t[..n].iter().map(|x| x - end).collect();
    let is_test: Vec<bool> = tau.iter().map(|&x| x > -a.test_s).collect();
    let criterion = match a.criterion.as_str() {
        "regularity" => Criterion::Regularity,
        "unbiasedness" => Criterion::Unbiasedness,
        "combined" => Criterion::Combined,
        other => return Err(fail(format!("--criterion {other}: expected regularity | unbiasedness | combined"))),
    };
    let cfg = GmdhConfig { criterion, reservation: !a.no_reservation, products: a.products, ..Default::default() };
    let basis = Basis::ins_errors(tau[n - 1] - tau[0], (GRAVITY_MPS2 / EARTH_RADIUS_M).sqrt(), EARTH_RATE_RPS, a.lat_deg.to_radians());
    let mut best_us = u128::MAX;
    let mut model = None;
    for _ in 0..a.repeat.max(1) {
        let start = std::time::Instant::now();
        // select on the held-out end, then re-estimate the structure on the whole history
        let m = gmdh::fit(&basis, &tau, &y[..n], &is_test, &cfg).and_then(|m| m.refit(&tau, &y[..n]).map(|f| (m.scores, f)));
        best_us = best_us.min(start.elapsed().as_micros());
        model = Some(m.map_err(|e| fail(e.to_string()))?);
    }
    let (scores, m) = model.expect("fitted at least once");
    let forecast: Vec<[f64; 2]> = t[n..].iter().map(|&x| [x, m.eval(x - end)]).collect();
    let out = serde_json::json!({
        "fit_ms": best_us as f64 / 1e3,
        "samples": n,
        "rows": m.depth(),
        "rows_run": m.rows.len(),
        "families": m.families(),
        "regularity": scores.regularity,
        "unbiasedness": scores.unbiasedness,
        "criterion": scores.value,
        "stop": m.stop,
        "row_stats": m.rows,
        "forecast": forecast,
    });
    crate::print_stdout(&out.to_string());
    Ok(())
}
