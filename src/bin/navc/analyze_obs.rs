//! `navc analyze observability|controllability`: the ch. 4 criteria on the error models
//! (docs/analysis.md). All inputs and outputs are SI (m, s, rad); the seed's minute-unit numbers
//! are dimensionless where they are compared (λ, scaled γ, ranks).
//!
//! Trajectory: constant conditions from the flags (one segment), `--s-manoeuvre` (segments with
//! the horizontal acceleration alternating in sign), or `--log` (a simulator log: conditions per
//! INS sample as the pipeline builds them, averaged over windows of `--sample-period`). The
//! continuous-time criteria (Kalman, Cramer, modal) use the first segment; the stripped
//! observability matrix and the discrete degrees use all of them.

use clap::ValueEnum;
use nalgebra::DMatrix;
use nav_correction::analysis::criteria::{
    controllability_rank, cramer_controllability, cramer_observability, modal_controllability, modal_observability, observability_rank,
    CramerReport, ModalReport, RankOptions, RankReport,
};
use nav_correction::analysis::degree::{
    covariance_degree, det_s_squared, filter_covariance, numerical_degree, stripped_observability, CovarianceDegree, DegreeInputs,
    DegreeReport, DetS2, Segment, SomReport,
};
use nav_correction::model::{
    transition, Channel3, Channel3Params, Discretisation, ErrorModel, FlightConditions, ModelError, Platform10, Platform14, Platform8,
    PlatformParams, Test4, Test4Params, EARTH_RADIUS_M, GRAVITY_MPS2,
};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    Channel3,
    Test4,
    Platform8,
    Platform10,
    /// platform10 + the DISS scale factor `diss_k` + the pick-off reference `ref_alpha`,
    /// `ref_beta`, `ref_psi` (random constants): the autonomous mode's model, measured with
    /// `--measure pickoff`.
    Platform14,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum DiscArg {
    FirstOrder,
    Taylor4,
    Exact,
}

/// Flags shared by both commands.
#[derive(clap::Args, Debug)]
pub struct CommonArgs {
    /// Error model.
    #[arg(long, value_enum)]
    pub model: ModelKind,
    /// Print one JSON object instead of tables.
    #[arg(long)]
    pub json: bool,
    /// East horizontal acceleration (specific force), m/s².
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub accel_east: f64,
    /// North horizontal acceleration, m/s².
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub accel_north: f64,
    /// Latitude, degrees.
    #[arg(long, default_value_t = 55.0, allow_negative_numbers = true)]
    pub lat_deg: f64,
    /// East ground speed, m/s.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub speed_east: f64,
    /// North ground speed, m/s.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub speed_north: f64,
    /// Leave out the trihedron rates (Earth rate, transport rate): the seed's (1.3.4) with f = 0.
    #[arg(long)]
    pub no_rates: bool,
    /// S-manoeuvre: the acceleration (default 0.1 g east if none is given) alternates in sign
    /// over `--segments` pieces of `--segment-duration` s.
    #[arg(long)]
    pub s_manoeuvre: bool,
    #[arg(long, default_value_t = 4)]
    pub segments: usize,
    #[arg(long, default_value_t = 300.0)]
    pub segment_duration: f64,
    /// Simulator log (`navc simulate --out`): conditions from its INS records.
    #[arg(long)]
    pub log: Option<PathBuf>,
    /// Log segment start, s (default: the first INS sample).
    #[arg(long)]
    pub from: Option<f64>,
    /// Log segment end, s (default: the last INS sample).
    #[arg(long)]
    pub to: Option<f64>,
    /// Sample period T of the discrete model, s (the seed's T = 1 min).
    #[arg(long, default_value_t = 60.0)]
    pub sample_period: f64,
    /// Discretisation of Φ = e^(AT): default first-order for channel3 (the seed's (4.3.10)),
    /// exact for the others.
    #[arg(long, value_enum)]
    pub discretisation: Option<DiscArg>,
    /// Nominal state magnitudes (comma-separated, raw SI units) for the scaling; default per model.
    #[arg(long, value_delimiter = ',', allow_negative_numbers = true)]
    pub scale: Option<Vec<f64>>,
    /// Relative singular-value tolerance of the rank tests (default max(rows, cols)·ε).
    #[arg(long)]
    pub rel_tol: Option<f64>,
    /// Drift Markov parameter μ, 1/s (default: the model's, 0.01/min).
    #[arg(long)]
    pub mu_per_s: Option<f64>,
}

#[derive(clap::Args, Debug)]
pub struct ObsArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    /// Measurement rows, comma-separated: a state name (H row = e_state), `dv` (the velocity
    /// errors), a difference `a-b` (H row = e_a − e_b), or `pickoff` (platform14: the angles
    /// reconstructed from the precession angles from zero initial conditions,
    /// `alpha-ref_alpha,beta-ref_beta,psi-ref_psi`).
    #[arg(long, default_value = "dv")]
    pub measure: String,
    /// Measurement-noise variance per measured state (SI units²); default 1 each (λ depends only
    /// on their ratios).
    #[arg(long, value_delimiter = ',')]
    pub meas_var: Option<Vec<f64>>,
    /// Prior variances P₀ per state for (4.3.8) and the covariance degree; default scale².
    #[arg(long, value_delimiter = ',')]
    pub p0: Option<Vec<f64>>,
}

#[derive(clap::Args, Debug)]
pub struct CtrlArgs {
    #[command(flatten)]
    pub common: CommonArgs,
    /// Inputs: comma-separated noise-channel names of the model (default all). B is the model's
    /// noise input G_d(T)/√T (unit-intensity white noise per channel).
    #[arg(long)]
    pub input: Option<String>,
    /// Or an explicit input matrix, rows separated by `;`, entries by `,` (n rows).
    #[arg(long, allow_hyphen_values = true)]
    pub input_matrix: Option<String>,
}

// ---------------------------------------------------------------------------------------------

type AFn = Box<dyn Fn(&FlightConditions) -> DMatrix<f64>>;
type GFn = Box<dyn Fn(f64, Discretisation) -> DMatrix<f64>>;
type CFn = Box<dyn Fn(&FlightConditions) -> Result<(), ModelError>>;

/// A model behind one dynamic interface (the trait is const-generic).
struct DynModel {
    name: &'static str,
    states: Vec<&'static str>,
    noises: Vec<&'static str>,
    a: AFn,
    g: GFn,
    check: CFn,
    scale: Vec<f64>,
    disc: Discretisation,
}

fn to_dyn<const R: usize, const C: usize>(m: &nalgebra::SMatrix<f64, R, C>) -> DMatrix<f64> {
    DMatrix::from_fn(R, C, |i, j| m[(i, j)])
}

fn wrap<const N: usize, const W: usize, M: ErrorModel<N, W> + Copy + 'static>(m: M, scale: Vec<f64>, disc: Discretisation) -> DynModel {
    DynModel {
        name: m.name(),
        states: m.state_names().to_vec(),
        noises: m.noise_names().to_vec(),
        a: Box::new(move |c| to_dyn(&m.system_matrix(c))),
        g: Box::new(move |dt, meth| to_dyn(&m.noise_input(dt, meth))),
        check: Box::new(move |c| m.check_conditions(c)),
        scale,
        disc,
    }
}

/// `writeln!` into the report string (formatting into a String cannot fail).
macro_rules! outln {
    ($w:expr) => {{
        $w.push('\n');
    }};
    ($w:expr, $($arg:tt)*) => {{
        use std::fmt::Write as _;
        let _ = writeln!($w, $($arg)*);
    }};
}

/// Writes the report; a closed pipe (`| head`) is not an error, other write failures are.
fn emit(text: &str) -> Result<(), ExitCode> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        Err(e) => {
            eprintln!("navc analyze: writing the report: {e}");
            Err(ExitCode::from(1))
        }
    }
}

fn fail(msg: impl std::fmt::Display) -> ExitCode {
    eprintln!("navc analyze: {msg}");
    ExitCode::from(2)
}

fn build_model(c: &CommonArgs) -> Result<DynModel, ExitCode> {
    // every number given is checked, whether or not this model uses it: a NaN flag is a mistake
    for (flag, v) in [
        ("--accel-east", c.accel_east),
        ("--accel-north", c.accel_north),
        ("--lat-deg", c.lat_deg),
        ("--speed-east", c.speed_east),
        ("--speed-north", c.speed_north),
        ("--segment-duration", c.segment_duration),
        ("--sample-period", c.sample_period),
    ] {
        if !v.is_finite() {
            return Err(fail(format!("{flag} {v}: must be a finite number")));
        }
    }
    for (flag, v) in [("--from", c.from), ("--to", c.to), ("--rel-tol", c.rel_tol), ("--mu-per-s", c.mu_per_s)] {
        if let Some(v) = v {
            if !v.is_finite() {
                return Err(fail(format!("{flag} {v}: must be a finite number")));
            }
        }
    }
    if let Some(sc) = &c.scale {
        if sc.iter().any(|v| !v.is_finite()) {
            return Err(fail("--scale: every value must be a finite number"));
        }
    }
    let eps = 1e-5 / 60.0; // 1e-5 rad/min, the I-11 drift
    let disc = |default: Discretisation| match c.discretisation {
        None => default,
        Some(DiscArg::FirstOrder) => Discretisation::FirstOrder,
        Some(DiscArg::Taylor4) => Discretisation::Taylor4,
        Some(DiscArg::Exact) => Discretisation::Exact,
    };
    let pp =
        PlatformParams { drift_markov_per_s: c.mu_per_s.unwrap_or(PlatformParams::default().drift_markov_per_s), ..Default::default() };
    let m = match c.model {
        ModelKind::Channel3 => {
            let p = Channel3Params {
                drift_markov_per_s: c.mu_per_s.unwrap_or(Channel3Params::default().drift_markov_per_s),
                ..Default::default()
            };
            // I-11 nominal values (4.3.10)–(4.3.15): δV 60 m/min, φ 2e-4 rad, ε 1e-5 rad/min
            wrap(Channel3::new(p).map_err(fail)?, vec![1.0, 2e-4, eps], disc(Discretisation::FirstOrder))
        }
        ModelKind::Test4 => {
            wrap(Test4::new(Test4Params::default()).map_err(fail)?, vec![100.0, 1.0, 2e-4, eps], disc(Discretisation::Exact))
        }
        ModelKind::Platform8 => {
            wrap(Platform8::new(pp).map_err(fail)?, vec![1.0, 1.0, 2e-4, 2e-4, 1e-3, eps, eps, eps], disc(Discretisation::Exact))
        }
        ModelKind::Platform10 => {
            let pos = 1000.0 / EARTH_RADIUS_M; // 1 km of latitude / longitude error
            wrap(Platform10::new(pp).map_err(fail)?, vec![1.0, 1.0, 2e-4, 2e-4, 1e-3, eps, eps, eps, pos, pos], disc(Discretisation::Exact))
        }
        ModelKind::Platform14 => {
            let pos = 1000.0 / EARTH_RADIUS_M;
            // diss_k: the node's prior 1σ (1e-3); the reference c: the angles' own magnitudes
            let scale = vec![1.0, 1.0, 2e-4, 2e-4, 1e-3, eps, eps, eps, pos, pos, 1e-3, 2e-4, 2e-4, 1e-3];
            wrap(Platform14::new(pp).map_err(fail)?, scale, disc(Discretisation::Exact))
        }
    };
    let mut m = m;
    if let Some(s) = &c.scale {
        if s.len() != m.states.len() {
            return Err(fail(format!("--scale needs {} values ({}), got {}", m.states.len(), m.states.join(","), s.len())));
        }
        m.scale = s.clone();
    }
    Ok(m)
}

#[derive(Clone, Debug, Serialize)]
struct SegmentInfo {
    duration_s: f64,
    conditions: FlightConditions,
}

fn conditions_from_flags(c: &CommonArgs, ae: f64, an: f64) -> FlightConditions {
    let lat = c.lat_deg.to_radians();
    let mut fc = if c.no_rates {
        FlightConditions { lat_rad: lat, vel_east_mps: c.speed_east, vel_north_mps: c.speed_north, ..Default::default() }
    } else {
        FlightConditions::level(lat, c.speed_east, c.speed_north, EARTH_RADIUS_M)
    };
    fc.accel_east_mps2 = ae;
    fc.accel_north_mps2 = an;
    fc
}

/// Conditions per INS sample as `pipeline` builds them, averaged over windows of `period` s.
fn segments_from_log(c: &CommonArgs, path: &Path, period: f64) -> Result<Vec<SegmentInfo>, ExitCode> {
    use nav_correction::sim::log::{LogReader, Record};
    let reader = LogReader::open(path).map_err(fail)?;
    let (from, to) = (c.from.unwrap_or(f64::NEG_INFINITY), c.to.unwrap_or(f64::INFINITY));
    if from.is_nan() || to.is_nan() || from >= to {
        return Err(fail(format!("--from {from} must be < --to {to}")));
    }
    let mut out = Vec::new();
    let mut acc: Option<(f64, f64, [f64; 8], usize)> = None; // (t_start, t_last, sums, count)
    let flush = |acc: &mut Option<(f64, f64, [f64; 8], usize)>, out: &mut Vec<SegmentInfo>, t_end: f64| {
        if let Some((t0, _, s, k)) = acc.take() {
            let k = k as f64;
            let fc = FlightConditions {
                accel_east_mps2: s[0] / k,
                accel_north_mps2: s[1] / k,
                rate_east_rps: s[2] / k,
                rate_north_rps: s[3] / k,
                rate_up_rps: s[4] / k,
                lat_rad: s[5] / k,
                vel_east_mps: s[6] / k,
                vel_north_mps: s[7] / k,
            };
            let d = t_end - t0;
            if d > 0.0 {
                out.push(SegmentInfo { duration_s: d, conditions: fc });
            }
        }
    };
    let mut last_t = f64::NAN;
    for rec in reader {
        let rec = rec.map_err(fail)?;
        let Record::Ins(ins) = rec else { continue };
        if !(ins.t_s >= from && ins.t_s <= to) {
            continue;
        }
        let mut fc = FlightConditions::level(ins.lat_rad, ins.vel_enu_mps[0], ins.vel_enu_mps[1], EARTH_RADIUS_M);
        fc.accel_east_mps2 = ins.specific_force_enu_mps2[0];
        fc.accel_north_mps2 = ins.specific_force_enu_mps2[1];
        if fc.validate().is_err() {
            return Err(fail(format!("{}: non-finite INS record at t = {} s", path.display(), ins.t_s)));
        }
        if let Some((t0, _, _, _)) = acc {
            if ins.t_s - t0 >= period {
                flush(&mut acc, &mut out, ins.t_s);
            }
        }
        let f = fc.fields();
        let entry = acc.get_or_insert((ins.t_s, ins.t_s, [0.0; 8], 0));
        for (s, (_, v)) in entry.2.iter_mut().zip(f.iter()) {
            *s += v;
        }
        entry.1 = ins.t_s;
        entry.3 += 1;
        last_t = ins.t_s;
    }
    // the last window ends one mean sample spacing after its last sample
    if let Some((t0, t1, _, k)) = acc {
        let dt = if k > 1 { (t1 - t0) / (k - 1) as f64 } else { period };
        flush(&mut acc, &mut out, last_t + dt);
    }
    if out.is_empty() {
        return Err(fail(format!("{}: no INS samples in [{from}, {to}] s", path.display())));
    }
    Ok(out)
}

fn trajectory(c: &CommonArgs, m: &DynModel, n: usize) -> Result<Vec<SegmentInfo>, ExitCode> {
    if !(c.sample_period.is_finite() && c.sample_period > 0.0) {
        return Err(fail(format!("--sample-period must be finite and > 0, got {}", c.sample_period)));
    }
    let segs = if let Some(p) = &c.log {
        segments_from_log(c, p, c.sample_period)?
    } else if c.s_manoeuvre {
        if c.segments < 2 || !(c.segment_duration.is_finite() && c.segment_duration > 0.0) {
            return Err(fail("--s-manoeuvre needs --segments ≥ 2 and a positive --segment-duration"));
        }
        let (ae, an) = if c.accel_east == 0.0 && c.accel_north == 0.0 { (0.1 * GRAVITY_MPS2, 0.0) } else { (c.accel_east, c.accel_north) };
        (0..c.segments)
            .map(|k| {
                let s = if k % 2 == 0 { 1.0 } else { -1.0 };
                SegmentInfo { duration_s: c.segment_duration, conditions: conditions_from_flags(c, s * ae, s * an) }
            })
            .collect()
    } else {
        vec![SegmentInfo { duration_s: c.sample_period * n as f64, conditions: conditions_from_flags(c, c.accel_east, c.accel_north) }]
    };
    for s in &segs {
        (m.check)(&s.conditions).map_err(fail)?;
    }
    Ok(segs)
}

fn rank_opts(c: &CommonArgs, m: &DynModel) -> RankOptions {
    RankOptions { scale: Some(m.scale.clone()), rel_tol: c.rel_tol, time_scale: None }
}

/// Φ for every sample period of every segment (at least one per segment).
fn phi_sequence(m: &DynModel, segs: &[SegmentInfo], t: f64) -> Vec<DMatrix<f64>> {
    let mut out = Vec::new();
    for s in segs {
        let phi = dyn_transition(&(m.a)(&s.conditions), t, m.disc);
        let k = ((s.duration_s / t).round() as usize).clamp(1, 100_000);
        out.extend(std::iter::repeat_n(phi, k));
    }
    out
}

fn dyn_transition(a: &DMatrix<f64>, t: f64, d: Discretisation) -> DMatrix<f64> {
    // the models' `transition` is const-generic; dispatch on the sizes the models have
    macro_rules! fixed {
        ($n:literal) => {{
            let s = nalgebra::SMatrix::<f64, $n, $n>::from_fn(|i, j| a[(i, j)]);
            to_dyn(&transition(&s, t, d))
        }};
    }
    match a.nrows() {
        3 => fixed!(3),
        4 => fixed!(4),
        8 => fixed!(8),
        10 => fixed!(10),
        14 => fixed!(14),
        _ => DMatrix::from_element(a.nrows(), a.ncols(), f64::NAN), // not reached: only these models exist
    }
}

fn disc_name(d: Discretisation) -> &'static str {
    match d {
        Discretisation::FirstOrder => "first_order",
        Discretisation::Taylor4 => "taylor4",
        Discretisation::Exact => "exact",
    }
}

fn split<T>(r: Result<T, nav_correction::analysis::AnalysisError>) -> (Option<T>, Option<String>) {
    match r {
        Ok(v) => (Some(v), None),
        Err(e) => (None, Some(e.to_string())),
    }
}

// ---------------------------------------------------------------------------------------------
// observability

#[derive(Serialize)]
struct ObsOutput {
    command: &'static str,
    model: &'static str,
    states: Vec<&'static str>,
    /// One label per measurement row: a state name or `a-b`.
    measured: Vec<String>,
    /// H (rows = measured, columns = states).
    measurement_matrix: Vec<Vec<f64>>,
    meas_var: Vec<f64>,
    scale: Vec<f64>,
    sample_period_s: f64,
    discretisation: &'static str,
    segments: Vec<SegmentInfo>,
    /// Kalman rank test (4.1.2) of the first segment (continuous time).
    kalman: RankReport,
    /// Its null space as independent combinations (echelon form, raw units, pivot = 1).
    kalman_null_basis: Vec<Vec<f64>>,
    /// Stripped / total observability matrices over the segments (more than one segment only).
    piecewise: Option<SomReport>,
    piecewise_error: Option<String>,
    cramer: Option<CramerReport>,
    cramer_error: Option<String>,
    modal: Option<ModalReport>,
    modal_error: Option<String>,
    /// Numerical degree (4.3.8)/(4.3.9) of the discrete model over the trajectory.
    degree: Option<DegreeReport>,
    degree_error: Option<String>,
    det_s2: Option<DetS2>,
    det_s2_error: Option<String>,
    /// Ham & Brown degree after a filter without process noise has run over the trajectory.
    covariance: Option<CovarianceDegree>,
    covariance_error: Option<String>,
}

/// One measurement row: its label and H row (`e_plus − e_minus`, or `e_plus` alone).
#[derive(Clone, Debug, PartialEq)]
struct MeasRow {
    label: String,
    plus: usize,
    minus: Option<usize>,
}

/// The pick-off rows of the autonomous mode: Θ_rec = Θ − c (DIGEST §3; `Platform14`).
const PICKOFF_ROWS: [(&str, &str); 3] = [("alpha", "ref_alpha"), ("beta", "ref_beta"), ("psi", "ref_psi")];

fn parse_measure(spec: &str, states: &[&'static str]) -> Result<Vec<MeasRow>, ExitCode> {
    let unknown = |part: &str| {
        fail(format!(
            "--measure: unknown state `{part}` (states: {}; `dv` = the velocity errors, `a-b` = a difference, `pickoff` = {})",
            states.join(", "),
            PICKOFF_ROWS.iter().map(|(a, b)| format!("{a}-{b}")).collect::<Vec<_>>().join(",")
        ))
    };
    let state = |name: &str| states.iter().position(|s| *s == name).ok_or_else(|| unknown(name));
    let single = |i: usize| MeasRow { label: states[i].to_string(), plus: i, minus: None };
    let diff = |a: &str, b: &str| -> Result<MeasRow, ExitCode> {
        let (p, m) = (state(a)?, state(b)?);
        if p == m {
            return Err(fail(format!("--measure: `{a}-{b}` is identically zero")));
        }
        Ok(MeasRow { label: format!("{a}-{b}"), plus: p, minus: Some(m) })
    };
    let mut rows = Vec::new();
    for part in spec.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        if part == "dv" {
            rows.extend(states.iter().enumerate().filter(|(_, s)| s.starts_with("dv")).map(|(i, _)| single(i)));
        } else if part == "pickoff" {
            if !PICKOFF_ROWS.iter().all(|(_, r)| states.contains(r)) {
                return Err(fail("--measure pickoff needs the pick-off reference states (--model platform14)"));
            }
            for (a, b) in PICKOFF_ROWS {
                rows.push(diff(a, b)?);
            }
        } else if let Some((a, b)) = part.split_once('-') {
            rows.push(diff(a.trim(), b.trim())?);
        } else {
            rows.push(single(state(part)?));
        }
    }
    rows.dedup();
    if rows.is_empty() {
        return Err(fail("--measure names no state"));
    }
    Ok(rows)
}

pub fn run_observability(a: &ObsArgs) -> Result<(), ExitCode> {
    let c = &a.common;
    let m = build_model(c)?;
    let n = m.states.len();
    let meas = parse_measure(&a.measure, &m.states)?;
    let mut h = DMatrix::zeros(meas.len(), n);
    for (r, row) in meas.iter().enumerate() {
        h[(r, row.plus)] = 1.0;
        if let Some(m) = row.minus {
            h[(r, m)] = -1.0;
        }
    }
    let meas_var = a.meas_var.clone().unwrap_or_else(|| vec![1.0; meas.len()]);
    if meas_var.len() != meas.len() {
        return Err(fail(format!("--meas-var needs {} values, got {}", meas.len(), meas_var.len())));
    }
    let p0 = a.p0.clone().unwrap_or_else(|| m.scale.iter().map(|s| s * s).collect());
    if p0.len() != n {
        return Err(fail(format!("--p0 needs {n} values, got {}", p0.len())));
    }
    let segs = trajectory(c, &m, n)?;
    let opts = rank_opts(c, &m);
    let a0 = (m.a)(&segs[0].conditions);
    let kalman = observability_rank(&a0, &h, &opts).map_err(fail)?;
    let (piecewise, piecewise_error) = if segs.len() > 1 {
        let pieces: Vec<Segment> =
            segs.iter().map(|s| Segment { a: (m.a)(&s.conditions), h: h.clone(), duration_s: s.duration_s }).collect();
        split(stripped_observability(&pieces, &opts))
    } else {
        (None, None)
    };
    let (cramer, cramer_error) = split(cramer_observability(&a0, &h, &opts));
    let (modal, modal_error) = split(modal_observability(&a0, &h, &RankOptions { rel_tol: None, ..opts.clone() }));
    let phis = phi_sequence(&m, &segs, c.sample_period);
    let second: Vec<f64> = m.scale.iter().map(|s| s * s).collect();
    let inp = DegreeInputs {
        meas_var: meas_var.clone(),
        prior_var: Some(p0.clone()),
        second_moment: Some(second),
        reference_row: 0,
        scale: Some(m.scale.clone()),
        rel_tol: c.rel_tol,
        max_blocks: None,
    };
    let (degree, degree_error) = split(numerical_degree(&phis, &h, &inp));
    let (det_s2, det_s2_error) = split(det_s_squared(&phis[0], &h, None));
    let steps: Vec<(DMatrix<f64>, DMatrix<f64>)> = phis.iter().map(|p| (p.clone(), DMatrix::zeros(n, n))).collect();
    let (covariance, covariance_error) = split(filter_covariance(&steps, &h, &meas_var, &p0).and_then(|p| covariance_degree(&p, &p0)));
    let out = ObsOutput {
        command: "observability",
        model: m.name,
        states: m.states.clone(),
        measured: meas.into_iter().map(|r| r.label).collect(),
        measurement_matrix: (0..h.nrows()).map(|i| h.row(i).iter().copied().collect()).collect(),
        meas_var,
        scale: m.scale.clone(),
        sample_period_s: c.sample_period,
        discretisation: disc_name(m.disc),
        segments: segs,
        kalman_null_basis: null_basis(&kalman),
        kalman,
        piecewise,
        piecewise_error,
        cramer,
        cramer_error,
        modal,
        modal_error,
        degree,
        degree_error,
        det_s2,
        det_s2_error,
        covariance,
        covariance_error,
    };
    let mut w = String::new();
    if c.json {
        w = serde_json::to_string_pretty(&out).map_err(fail)? + "\n";
    } else {
        print_obs(&mut w, &out);
    }
    emit(&w)
}

fn fmt_dir(names: &[&str], d: &[f64]) -> String {
    let mut parts: Vec<String> = names.iter().zip(d).filter(|(_, v)| v.abs() > 1e-9).map(|(s, v)| format!("{s} {v:+.4e}")).collect();
    if parts.is_empty() {
        parts.push("0".into());
    }
    parts.join(", ")
}

/// The null space of a rank test (its below-tolerance directions) as independent combinations
/// of states, instead of the arbitrary SVD rotation of them: the sparsest basis in reduced
/// echelon form, each vector with one pivot state of raw coefficient 1 and 0 on the other pivots.
///
/// Over every set P of k pivot states (k = null-space dimension; at most C(14, 7) = 3432 sets
/// here), with B the k×n orthonormal null basis in scaled coordinates: skip P if σ_min(B_P) < 0.25
/// (a pivot that is not really there), else X = B_P⁻¹B with entries below 1e-9 of their row's
/// largest set to 0; keep the X with the fewest non-zeros, the first such P in lexicographic
/// order (the velocity errors and angles come before the drifts). If no P passes, the best
/// conditioned one. Empty if the test has full rank.
fn null_basis(r: &RankReport) -> Vec<Vec<f64>> {
    let dirs: Vec<&Vec<f64>> = r.weak_directions.iter().filter(|d| d.below_tolerance).map(|d| &d.scaled_direction).collect();
    let (k, n) = (dirs.len(), r.n);
    if k == 0 || k > n || r.scale.len() != n {
        return Vec::new();
    }
    let b = DMatrix::from_fn(k, n, |i, j| dirs[i][j]);
    let mut best: Option<(usize, Vec<usize>, DMatrix<f64>)> = None; // (non-zeros, pivots, X)
    let mut fallback: Option<(f64, Vec<usize>, DMatrix<f64>)> = None; // (σ_min, pivots, X)
    let mut p: Vec<usize> = (0..k).collect();
    let mut tried = 0usize;
    loop {
        tried += 1;
        let bp = DMatrix::from_fn(k, k, |i, j| b[(i, p[j])]);
        let smin = bp.singular_values().iter().copied().fold(f64::INFINITY, f64::min);
        if let Some(inv) = bp.try_inverse().filter(|_| smin > 0.0) {
            let mut x = inv * &b;
            let mut nnz = 0;
            for i in 0..k {
                let top = x.row(i).iter().fold(0.0f64, |a, v| a.max(v.abs()));
                for j in 0..n {
                    if x[(i, j)].abs() <= 1e-9 * top {
                        x[(i, j)] = 0.0;
                    } else {
                        nnz += 1;
                    }
                }
            }
            if smin >= 0.25 && best.as_ref().is_none_or(|(m, _, _)| nnz < *m) {
                best = Some((nnz, p.clone(), x.clone()));
            }
            if fallback.as_ref().is_none_or(|(s, _, _)| smin > *s) {
                fallback = Some((smin, p.clone(), x));
            }
        }
        // next k-subset of 0..n in lexicographic order
        let Some(i) = (0..k).rev().find(|&i| p[i] < n - k + i) else { break };
        if tried >= 100_000 {
            break;
        }
        p[i] += 1;
        for j in i + 1..k {
            p[j] = p[j - 1] + 1;
        }
    }
    let Some((pivots, x)) = best.map(|(_, p, x)| (p, x)).or(fallback.map(|(_, p, x)| (p, x))) else { return Vec::new() };
    (0..k)
        .map(|i| {
            let raw: Vec<f64> = (0..n).map(|j| x[(i, j)] * r.scale[j]).collect();
            let pj = raw[pivots[i]];
            raw.iter().map(|v| v / pj).collect()
        })
        .collect()
}

fn print_rank(w: &mut String, title: &str, r: &RankReport, names: &[&str]) {
    outln!(w, "{title}: rank {}/{}{}", r.rank, r.n, if r.full_rank { " (full)" } else { "" });
    let sv: Vec<String> = r.relative_singular_values.iter().map(|v| format!("{v:.3e}")).collect();
    outln!(w, "  σ/σ₁ (scaled, time-normalised by ρ = {:.3e} 1/s): {}", r.time_scale, sv.join(" "));
    outln!(w, "  tolerance σ/σ₁ > {:.2e}", r.rel_tolerance);
    for wd in &r.weak_directions {
        let kind = if wd.below_tolerance { "unobservable/unreachable" } else { "weakest" };
        outln!(w, "  {kind} direction (σ/σ₁ = {:.2e}, raw units, largest = 1): {}", wd.relative_sigma, fmt_dir(names, &wd.direction));
    }
    let basis = null_basis(r);
    if basis.len() > 1 {
        outln!(w, "  null space, echelon basis (raw units, pivot state = 1):");
        for b in &basis {
            outln!(w, "    {}", fmt_dir(names, b));
        }
    }
}

fn print_modal(w: &mut String, m: &Option<ModalReport>, err: &Option<String>, names: &[&str]) {
    match (m, err) {
        (Some(m), _) => {
            outln!(w, "Canonical (modal) criterion — {}", m.criterion);
            outln!(w, "  {:>26}  {:>10} {:>10}  {:>9}  {:>9}", "eigenvalue λ [1/s]", "γ raw", "γ scaled", "dominant", "excited");
            for md in &m.modes {
                outln!(
                    w,
                    "  {:>12.4e} {:>+12.4e}i  {:>10.4} {:>10.4}  {:>9}  {:>9}",
                    md.eigenvalue_re,
                    md.eigenvalue_im,
                    md.gamma_raw,
                    md.gamma_scaled,
                    names.get(md.dominant_state).copied().unwrap_or("?"),
                    if md.not_excited { "NO" } else { "yes" }
                );
            }
            outln!(w, "  eigenvector condition (scaled) {:.2e}; modes sorted by |λ|", m.eigvec_condition_scaled);
        }
        (None, Some(e)) => outln!(w, "Canonical (modal) criterion: not applicable — {e}"),
        _ => {}
    }
}

fn print_cramer(w: &mut String, c: &Option<CramerReport>, err: &Option<String>, names: &[&str]) {
    match (c, err) {
        (Some(c), _) => {
            outln!(
                w,
                "Cramer criterion — {}: rank {}/{} of the {}×{} coefficient matrix (tol {:.0e})",
                c.criterion,
                c.rank,
                c.n,
                c.n,
                c.n * c.inputs,
                c.rel_tolerance
            );
            let zero: Vec<&str> = (0..c.n).filter(|&i| c.identically_zero[i]).map(|i| names[i]).collect();
            if !zero.is_empty() {
                outln!(w, "  Δ ≡ 0 for: {}", zero.join(", "));
            }
            if c.n <= 4 {
                for (name, row) in names.iter().zip(&c.numerators).take(c.n) {
                    for (j, num) in row.iter().enumerate().take(c.inputs) {
                        let terms: Vec<String> =
                            num.iter().enumerate().rev().filter(|(_, v)| **v != 0.0).map(|(k, v)| format!("{v:+.6e}·s^{k}")).collect();
                        outln!(w, "  Δ[{}][input {j}] = {}", name, if terms.is_empty() { "0".into() } else { terms.join(" ") });
                    }
                }
            }
        }
        (None, Some(e)) => outln!(w, "Cramer criterion: failed — {e}"),
        _ => {}
    }
}

fn print_obs(w: &mut String, o: &ObsOutput) {
    let names = &o.states;
    outln!(w, "navc analyze observability — model {} (states {}), measured: {}", o.model, names.join(" "), o.measured.join(", "));
    outln!(
        w,
        "  scale (nominal magnitudes, SI): {}",
        names.iter().zip(&o.scale).map(|(n, s)| format!("{n}={s:.3e}")).collect::<Vec<_>>().join(" ")
    );
    let c0 = &o.segments[0].conditions;
    outln!(
        w,
        "  {} segment(s); first: a = ({:.3}, {:.3}) m/s², rates = ({:.3e}, {:.3e}, {:.3e}) rad/s, lat {:.3}°; T = {} s, Φ {}",
        o.segments.len(),
        c0.accel_east_mps2,
        c0.accel_north_mps2,
        c0.rate_east_rps,
        c0.rate_north_rps,
        c0.rate_up_rps,
        c0.lat_rad.to_degrees(),
        o.sample_period_s,
        o.discretisation
    );
    outln!(w);
    print_rank(w, "Kalman observability (4.1.2), first segment", &o.kalman, names);
    if let Some(p) = &o.piecewise {
        outln!(w);
        outln!(w, "Piecewise-constant over {} segments (segment ranks {:?}):", p.segments, p.segment_ranks);
        print_rank(w, "  stripped observability matrix (SOM)", &p.stripped, names);
        print_rank(w, "  total observability matrix (TOM)", &p.total, names);
        outln!(w, "  null(Qj) ⊂ null(Aj) for all segments: {} (if true, rank SOM = rank TOM by theorem)", p.null_condition_holds);
    }
    if let Some(e) = &o.piecewise_error {
        outln!(w, "Piecewise-constant test failed: {e}");
    }
    outln!(w);
    print_cramer(w, &o.cramer, &o.cramer_error, names);
    outln!(w);
    print_modal(w, &o.modal, &o.modal_error, names);
    outln!(w);
    match (&o.degree, &o.degree_error) {
        (Some(d), _) => {
            outln!(
                w,
                "Numerical observability degree (4.3.x): {} samples stacked ({} rows{}), reference = measured {}",
                d.blocks,
                d.stacked_rows,
                if d.square { ", S square" } else { ", weighted least squares" },
                o.measured[d.reference_row]
            );
            outln!(w, "  {:>8}  {:>12}  {:>12}  {:>12}", "state", "r*/r_ref", "λ (4.3.8) P₀", "λ (4.3.9) E[x²]");
            for i in 0..d.n {
                let lp = d.lambda_prior.as_ref().map_or(f64::NAN, |v| v[i]);
                let lm = d.lambda_moment.as_ref().map_or(f64::NAN, |v| v[i]);
                outln!(w, "  {:>8}  {:>12.4e}  {:>12.4e}  {:>12.4e}", names[i], d.reduced_noise_ratio[i], lp, lm);
            }
        }
        (None, Some(e)) => outln!(w, "Numerical observability degree: not defined — {e}"),
        _ => {}
    }
    if let Some(d) = &o.det_s2 {
        outln!(w, "det S² (4.6.1) over {} samples: {:.6e} (compare only models with the same units and T)", d.blocks, d.det_s2);
    }
    outln!(w);
    match (&o.covariance, &o.covariance_error) {
        (Some(cd), _) => {
            outln!(w, "Covariance degree (Ham & Brown) after a Q = 0 filter over the trajectory, P₀ = diag(p0):");
            let per: Vec<String> = names.iter().zip(&cd.per_state).map(|(n, v)| format!("{n} {v:.3}")).collect();
            outln!(w, "  1 − √(Pii/P0ii): {}", per.join("  "));
            let ev: Vec<String> = cd.eigenvalues.iter().zip(&cd.dominant_state).map(|(e, &k)| format!("{e:.2e}({})", names[k])).collect();
            outln!(w, "  eig of P₀^(−½)PP₀^(−½) (small = well observed; dominant state): {}", ev.join(" "));
        }
        (None, Some(e)) => outln!(w, "Covariance degree: failed — {e}"),
        _ => {}
    }
}

// ---------------------------------------------------------------------------------------------
// controllability

#[derive(Serialize)]
struct CtrlOutput {
    command: &'static str,
    model: &'static str,
    states: Vec<&'static str>,
    inputs: Vec<String>,
    input_matrix: Vec<Vec<f64>>,
    scale: Vec<f64>,
    segments: Vec<SegmentInfo>,
    kalman: RankReport,
    cramer: Option<CramerReport>,
    cramer_error: Option<String>,
    modal: Option<ModalReport>,
    modal_error: Option<String>,
}

fn parse_matrix(spec: &str, n: usize) -> Result<DMatrix<f64>, ExitCode> {
    let rows: Vec<Vec<f64>> = spec
        .split(';')
        .map(|r| r.split(',').map(|v| v.trim().parse::<f64>().map_err(|e| fail(format!("--input-matrix: `{v}`: {e}")))).collect())
        .collect::<Result<_, _>>()?;
    let cols = rows.first().map_or(0, |r| r.len());
    if rows.len() != n || cols == 0 || rows.iter().any(|r| r.len() != cols) {
        return Err(fail(format!("--input-matrix must have {n} rows of equal length (rows `;`, entries `,`)")));
    }
    Ok(DMatrix::from_fn(n, cols, |i, j| rows[i][j]))
}

pub fn run_controllability(a: &CtrlArgs) -> Result<(), ExitCode> {
    let c = &a.common;
    let m = build_model(c)?;
    let n = m.states.len();
    let segs = trajectory(c, &m, n)?;
    let (b, inputs) = if let Some(spec) = &a.input_matrix {
        let b = parse_matrix(spec, n)?;
        let names = (0..b.ncols()).map(|j| format!("u{j}")).collect();
        (b, names)
    } else {
        // unit-intensity white noise per channel: G_d(T) ≈ B·√T to first order (docs/analysis.md)
        let g = (m.g)(c.sample_period, m.disc) / c.sample_period.sqrt();
        let cols: Vec<usize> = match &a.input {
            None => (0..m.noises.len()).collect(),
            Some(spec) => spec
                .split(',')
                .map(str::trim)
                .filter(|s| !s.is_empty())
                .map(|s| {
                    m.noises
                        .iter()
                        .position(|x| *x == s)
                        .ok_or_else(|| fail(format!("--input: unknown channel `{s}` (channels: {})", m.noises.join(", "))))
                })
                .collect::<Result<_, _>>()?,
        };
        if cols.is_empty() {
            return Err(fail("--input names no channel"));
        }
        let b = DMatrix::from_fn(n, cols.len(), |i, j| g[(i, cols[j])]);
        (b, cols.iter().map(|&k| m.noises[k].to_string()).collect())
    };
    if b.iter().any(|v| !v.is_finite()) {
        return Err(fail("input matrix has non-finite entries"));
    }
    let opts = rank_opts(c, &m);
    let a0 = (m.a)(&segs[0].conditions);
    let kalman = controllability_rank(&a0, &b, &opts).map_err(fail)?;
    let (cramer, cramer_error) = split(cramer_controllability(&a0, &b, &opts));
    let (modal, modal_error) = split(modal_controllability(&a0, &b, &RankOptions { rel_tol: None, ..opts.clone() }));
    let out = CtrlOutput {
        command: "controllability",
        model: m.name,
        states: m.states.clone(),
        inputs,
        input_matrix: (0..n).map(|i| b.row(i).iter().copied().collect()).collect(),
        scale: m.scale.clone(),
        segments: segs,
        kalman,
        cramer,
        cramer_error,
        modal,
        modal_error,
    };
    if c.json {
        return emit(&(serde_json::to_string_pretty(&out).map_err(fail)? + "\n"));
    }
    let mut w = String::new();
    let w = &mut w;
    let names = &out.states;
    outln!(w, "navc analyze controllability — model {} (states {}), inputs: {}", out.model, names.join(" "), out.inputs.join(", "));
    outln!(w);
    print_rank(w, "Kalman controllability (4.1.4), first segment", &out.kalman, names);
    outln!(w);
    print_cramer(w, &out.cramer, &out.cramer_error, names);
    outln!(w);
    print_modal(w, &out.modal, &out.modal_error, names);
    emit(w)
}
