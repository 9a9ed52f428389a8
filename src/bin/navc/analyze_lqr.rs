//! `navc analyze lqr` — continuous / discrete LQR (monograph §4.4) on the lateral model (4.4.1) or on a
//! system given in a JSON file, and the controllability-degree parameter sweep. Tables for a
//! flight-control engineer, or `--json` (matrices as arrays of rows, eigenvalues as [re, im]).

use nalgebra::{Complex, DMatrix};
use nav_correction::analysis::lqr::{self, Design, LateralParams, RiccatiSign, Stability};
use nav_correction::analysis::AnalysisError;
use serde_json::{json, Value};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(clap::Args, Debug)]
pub struct LqrArgs {
    /// Built-in model: `lateral` ((4.4.1), x = [Z, V_z, ψ, ψ̇], u = δ; invented coefficients, see
    /// docs/analysis.md). Ignored with --system.
    #[arg(long, default_value = "lateral")]
    pub model: String,
    /// Override a lateral-model parameter, NAME=VALUE (repeatable). Names: thrust [N], mass [kg],
    /// cz-beta [1/rad], dynamic-pressure [Pa], area [m²], a1, a3, a4, a5, a6.
    #[arg(long = "set", value_name = "NAME=VALUE")]
    pub set: Vec<String>,
    /// System file (JSON): {"a": [[…]], "b": [[…]], "q": [[…]], "r": [[…]], optional "s": [[…]] and
    /// "horizon" (T − t₀ [s], for the finite-horizon Γ(t₀)), optional "discrete": true when a, b are
    /// already Φ, B_d (then --discrete is implied and --dt unused).
    #[arg(long, value_name = "FILE.json")]
    pub system: Option<PathBuf>,
    /// Discrete design: ZOH-discretise with --dt; Q_d = Q·dt, R_d = R·dt (rectangle rule of the cost).
    #[arg(long)]
    pub discrete: bool,
    /// Sample period for --discrete [s].
    #[arg(long, default_value_t = 0.05, allow_hyphen_values = true)]
    pub dt: f64,
    /// Bryson horizon T − t₀ [s] for the lateral model's weights (and the finite-horizon Γ(t₀)).
    #[arg(long, default_value_t = lqr::LATERAL_HORIZON_S)]
    pub horizon: f64,
    /// Sweep one lateral parameter (thrust, mass, cz-beta, dynamic-pressure, area, a1, a3…a6).
    #[arg(long, value_name = "PARAM")]
    pub sweep: Option<String>,
    /// Sweep start value (the parameter's units).
    #[arg(long, allow_hyphen_values = true)]
    pub from: Option<f64>,
    /// Sweep end value.
    #[arg(long, allow_hyphen_values = true)]
    pub to: Option<f64>,
    /// Number of sweep points (inclusive of both ends).
    #[arg(long, default_value_t = 11)]
    pub steps: usize,
    /// Print one JSON document instead of tables.
    #[arg(long)]
    pub json: bool,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct SystemFile {
    a: Vec<Vec<f64>>,
    b: Vec<Vec<f64>>,
    q: Vec<Vec<f64>>,
    r: Vec<Vec<f64>>,
    #[serde(default)]
    s: Option<Vec<Vec<f64>>>,
    #[serde(default)]
    horizon: Option<f64>,
    #[serde(default)]
    discrete: bool,
}

fn fail(code: u8, msg: impl std::fmt::Display) -> ExitCode {
    eprintln!("navc analyze lqr: {msg}");
    ExitCode::from(code)
}

fn analysis(e: AnalysisError) -> ExitCode {
    fail(1, e)
}

fn matrix_from_rows(name: &str, rows: &[Vec<f64>]) -> Result<DMatrix<f64>, String> {
    let nr = rows.len();
    let nc = rows.first().map_or(0, |r| r.len());
    if nr == 0 || nc == 0 {
        return Err(format!("`{name}` is empty"));
    }
    if let Some((i, r)) = rows.iter().enumerate().find(|(_, r)| r.len() != nc) {
        return Err(format!("`{name}` row {i} has {} entries, row 0 has {nc}", r.len()));
    }
    Ok(DMatrix::from_fn(nr, nc, |i, j| rows[i][j]))
}

fn rows(m: &DMatrix<f64>) -> Value {
    Value::Array((0..m.nrows()).map(|i| json!((0..m.ncols()).map(|j| m[(i, j)]).collect::<Vec<f64>>())).collect())
}

fn eigs_json(e: &[Complex<f64>]) -> Value {
    json!(e.iter().map(|l| [l.re, l.im]).collect::<Vec<_>>())
}

fn fmt_c(l: &Complex<f64>) -> String {
    if l.im == 0.0 {
        format!("{:.6e}", l.re)
    } else {
        format!("{:.6e} {} {:.6e}i", l.re, if l.im < 0.0 { '-' } else { '+' }, l.im.abs())
    }
}

fn print_matrix(title: &str, m: &DMatrix<f64>, row_names: &[String], col_names: &[String]) {
    println!("{title}");
    print!("{:>10}", "");
    for c in col_names {
        print!(" {c:>13}");
    }
    println!();
    for i in 0..m.nrows() {
        print!("{:>10}", row_names.get(i).map_or("", |s| s.as_str()));
        for j in 0..m.ncols() {
            print!(" {:>13.6e}", m[(i, j)]);
        }
        println!();
    }
}

/// The system the command works on, as given (continuous A or discrete Φ) with its weights.
struct System {
    model: String,
    discrete: bool,
    dt_s: Option<f64>,
    a: DMatrix<f64>,
    b: DMatrix<f64>,
    q: DMatrix<f64>,
    r: DMatrix<f64>,
    s: Option<DMatrix<f64>>,
    horizon_s: Option<f64>,
    states: Vec<String>,
    lateral: Option<LateralParams>,
    /// The continuous weights (before ×dt) for the sweep.
    weights: Option<lqr::BrysonWeights>,
}

fn build_system(a: &LqrArgs) -> Result<System, ExitCode> {
    if a.discrete && !(a.dt.is_finite() && a.dt > 0.0) {
        return Err(fail(2, format!("--dt must be finite and > 0, got {}", a.dt)));
    }
    match &a.system {
        Some(path) => file_system(a, path),
        None => lateral_system(a),
    }
}

/// The system of a `--system` file: as given, or ZOH-discretised with `--discrete`.
fn file_system(a: &LqrArgs, path: &std::path::Path) -> Result<System, ExitCode> {
    if a.sweep.is_some() || !a.set.is_empty() {
        return Err(fail(2, "--sweep and --set apply to the lateral model, not to --system"));
    }
    let text = std::fs::read_to_string(path).map_err(|e| fail(2, format!("{}: {e}", path.display())))?;
    let f: SystemFile = serde_json::from_str(&text).map_err(|e| fail(2, format!("{}: {e}", path.display())))?;
    let m = |n: &str, r: &[Vec<f64>]| matrix_from_rows(n, r).map_err(|e| fail(2, format!("{}: {e}", path.display())));
    let (am, bm, qm, rm) = (m("a", &f.a)?, m("b", &f.b)?, m("q", &f.q)?, m("r", &f.r)?);
    let sm = match &f.s {
        Some(s) => Some(m("s", s)?),
        None => None,
    };
    let states = (1..=am.nrows()).map(|i| format!("x{i}")).collect();
    let (discrete, dt_s, am, bm, qm, rm) = if f.discrete {
        (true, None, am, bm, qm, rm)
    } else if a.discrete {
        let (phi, bd) = lqr::discretize_zoh(&am, &bm, a.dt).map_err(analysis)?;
        (true, Some(a.dt), phi, bd, qm * a.dt, rm * a.dt)
    } else {
        (false, None, am, bm, qm, rm)
    };
    Ok(System {
        model: "file".into(),
        discrete,
        dt_s,
        a: am,
        b: bm,
        q: qm,
        r: rm,
        s: sm,
        horizon_s: f.horizon,
        states,
        lateral: None,
        weights: None,
    })
}

/// The lateral model (4.4.1) with the `--set` overrides and Bryson weights over `--horizon`.
fn lateral_system(a: &LqrArgs) -> Result<System, ExitCode> {
    if a.model != "lateral" {
        return Err(fail(2, format!("unknown --model `{}` (known: lateral; or give --system FILE.json)", a.model)));
    }
    let p = lateral_params(&a.set)?;
    let (am, bm) = p.matrices().map_err(|e| fail(2, e))?;
    let w = lqr::bryson_weights(&lqr::LATERAL_X_MAX, None, &lqr::LATERAL_U_MAX, a.horizon).map_err(|e| fail(2, e))?;
    let states = lqr::LATERAL_STATES.iter().map(|s| s.to_string()).collect();
    let (am, bm, q, r, dt_s) = if a.discrete {
        let (phi, bd) = lqr::discretize_zoh(&am, &bm, a.dt).map_err(analysis)?;
        (phi, bd, &w.q * a.dt, &w.r * a.dt, Some(a.dt))
    } else {
        (am, bm, w.q.clone(), w.r.clone(), None)
    };
    Ok(System {
        model: "lateral".into(),
        discrete: a.discrete,
        dt_s,
        a: am,
        b: bm,
        q,
        r,
        s: Some(w.s.clone()),
        horizon_s: Some(a.horizon),
        states,
        lateral: Some(p),
        weights: Some(w),
    })
}

/// The default lateral parameters with each `NAME=VALUE` applied in turn.
fn lateral_params(set: &[String]) -> Result<LateralParams, ExitCode> {
    let mut p = LateralParams::default();
    for kv in set {
        let (k, v) = kv.split_once('=').ok_or_else(|| fail(2, format!("--set {kv}: expected NAME=VALUE")))?;
        let v: f64 = v.trim().parse().map_err(|e| fail(2, format!("--set {kv}: {e}")))?;
        p.set(k.trim(), v).map_err(|e| fail(2, e))?;
    }
    Ok(p)
}

/// Eigenvalues with their stability verdict and margin (max Re λ, or ρ for a discrete system).
struct Spectrum {
    eigs: Vec<Complex<f64>>,
    stability: Stability,
    margin: f64,
}

/// The infinite-horizon Riccati solution (CARE or DARE).
struct Riccati {
    gamma: DMatrix<f64>,
    gain: DMatrix<f64>,
    closed_loop: Spectrum,
    residual: f64,
    method: &'static str,
}

/// Everything the command computed, in the order the tables show it.
struct Results {
    open_loop: Spectrum,
    rank: usize,
    singular_values: Vec<f64>,
    riccati: Riccati,
    /// (horizon, solution, relative difference to the CARE's Γ).
    finite: Option<(f64, lqr::FiniteHorizon, f64)>,
    /// (corrected recursion, its relative difference to the DARE's Γ, the recursion as printed).
    recursion: Option<(lqr::Recursion, f64, lqr::Recursion)>,
    modal: Option<Result<lqr::ModalControllability, AnalysisError>>,
    sweep: Option<(String, Vec<lqr::SweepPoint>)>,
}

pub fn run(args: &LqrArgs) -> Result<(), ExitCode> {
    if args.sweep.is_some() != (args.from.is_some() && args.to.is_some()) || args.from.is_some() != args.to.is_some() {
        return Err(fail(2, "--sweep needs --from and --to (and they need --sweep)"));
    }
    let sys = build_system(args)?;
    let mut doc = describe(&sys);
    let res = analyse(args, &sys, &mut doc)?;
    if args.json {
        let s = serde_json::to_string_pretty(&Value::Object(doc)).map_err(|e| fail(1, e))?;
        println!("{s}");
        return Ok(());
    }
    print_tables(args, &sys, &res);
    Ok(())
}

/// Every computation, each adding its section to the JSON document; nothing is printed before
/// all of them have succeeded.
fn analyse(args: &LqrArgs, sys: &System, doc: &mut serde_json::Map<String, Value>) -> Result<Results, ExitCode> {
    let open_loop = open_loop(sys, doc)?;
    let (rank, singular_values) = controllability(sys, doc)?;
    let riccati = riccati(sys, doc)?;
    let (finite, recursion) =
        if !sys.discrete { (finite_horizon(sys, &riccati.gamma, doc)?, None) } else { (None, Some(recursion(sys, &riccati.gamma, doc)?)) };
    let modal = modal(sys, doc);
    let sweep = sweep(args, sys, doc)?;
    Ok(Results { open_loop, rank, singular_values, riccati, finite, recursion, modal, sweep })
}

/// The JSON document's head: the model, its kind, parameters and matrices.
fn describe(sys: &System) -> serde_json::Map<String, Value> {
    let mut doc = serde_json::Map::new();
    doc.insert("model".into(), json!(sys.model));
    doc.insert("kind".into(), json!(if sys.discrete { "discrete" } else { "continuous" }));
    doc.insert("dt_s".into(), json!(sys.dt_s));
    doc.insert("states".into(), json!(sys.states));
    if let Some(p) = &sys.lateral {
        let params: serde_json::Map<String, Value> =
            lqr::LATERAL_PARAM_NAMES.iter().map(|(k, _)| (k.to_string(), json!(p.get(k).unwrap_or(f64::NAN)))).collect();
        doc.insert("parameters".into(), Value::Object(params));
        let c = p.coefficients();
        doc.insert("coefficients".into(), json!({"a1": c[0], "a2": c[1], "a3": c[2], "a4": c[3], "a5": c[4], "a6": c[5]}));
        // DIGEST §10: the λ = 0 (Z) mode is uncontrollable iff a₃a₅ = a₂a₆.
        doc.insert("a3a5_minus_a2a6".into(), json!(c[2] * c[4] - c[1] * c[5]));
    }
    let mut system = json!({"a": rows(&sys.a), "b": rows(&sys.b), "q": rows(&sys.q), "r": rows(&sys.r)});
    if let Some(s) = &sys.s {
        system["s"] = rows(s);
    }
    doc.insert("system".into(), system);
    doc
}

/// Hurwitz (continuous) or Schur (discrete) verdict on `eigs`.
fn spectrum(sys: &System, eigs: Vec<Complex<f64>>) -> Spectrum {
    let (stability, margin) = if sys.discrete { lqr::schur_stable(&eigs) } else { lqr::hurwitz(&eigs) };
    Spectrum { eigs, stability, margin }
}

fn open_loop(sys: &System, doc: &mut serde_json::Map<String, Value>) -> Result<Spectrum, ExitCode> {
    let ol = lqr::eigenvalues(if sys.discrete { "Φ" } else { "A" }, &sys.a).map_err(analysis)?;
    let ol = spectrum(sys, ol);
    doc.insert(
        "open_loop".into(),
        json!({"eigenvalues": eigs_json(&ol.eigs), "stability": ol.stability.as_str(),
               (if sys.discrete { "spectral_radius" } else { "max_real_part" }): ol.margin}),
    );
    Ok(ol)
}

/// Rank of the balanced Kalman matrix and its relative singular values.
fn controllability(sys: &System, doc: &mut serde_json::Map<String, Value>) -> Result<(usize, Vec<f64>), ExitCode> {
    let n = sys.a.nrows();
    let (rank, sv) = lqr::balanced_controllability_rank(&sys.a, &sys.b, 1e-10).map_err(analysis)?;
    doc.insert("controllability".into(), json!({"rank": rank, "n": n, "relative_singular_values": sv, "tolerance": 1e-10}));
    Ok((rank, sv))
}

fn riccati(sys: &System, doc: &mut serde_json::Map<String, Value>) -> Result<Riccati, ExitCode> {
    let (gamma, gain, cl, residual, method, iters) = if sys.discrete {
        let d = lqr::solve_dare(&sys.a, &sys.b, &sys.q, &sys.r).map_err(analysis)?;
        let it = json!({"doubling": d.iterations, "hewer": d.hewer_steps});
        (d.gamma, d.gain, d.closed_loop_eigenvalues, d.residual_rel, "structure-preserving doubling + Hewer", it)
    } else {
        let c = lqr::solve_care(&sys.a, &sys.b, &sys.q, &sys.r).map_err(analysis)?;
        let it = json!({"sign": c.sign_iterations, "newton_kleinman": c.newton_steps});
        (c.gamma, c.gain, c.closed_loop_eigenvalues, c.residual_rel, "Hamiltonian sign function + Newton-Kleinman", it)
    };
    let cl = spectrum(sys, cl);
    doc.insert(
        "riccati".into(),
        json!({"equation": if sys.discrete { "DARE" } else { "CARE" }, "method": method, "iterations": iters,
               "gamma": rows(&gamma), "gain": rows(&gain), "residual_rel": residual,
               "closed_loop_eigenvalues": eigs_json(&cl.eigs), "closed_loop_stability": cl.stability.as_str(),
               (if sys.discrete { "closed_loop_spectral_radius" } else { "closed_loop_max_real_part" }): cl.margin}),
    );
    Ok(Riccati { gamma, gain, closed_loop: cl, residual, method })
}

/// Γ(t₀) of the finite horizon (continuous systems with S and a horizon), against the CARE's Γ.
fn finite_horizon(
    sys: &System,
    gamma: &DMatrix<f64>,
    doc: &mut serde_json::Map<String, Value>,
) -> Result<Option<(f64, lqr::FiniteHorizon, f64)>, ExitCode> {
    let (Some(s), Some(t)) = (&sys.s, sys.horizon_s) else { return Ok(None) };
    let fh = lqr::finite_horizon_care(&sys.a, &sys.b, &sys.q, &sys.r, s, t, None).map_err(analysis)?;
    let rel = (&fh.gamma_t0 - gamma).norm() / gamma.norm().max(f64::MIN_POSITIVE);
    doc.insert(
        "finite_horizon".into(),
        json!({"horizon_s": t, "rk4_steps": fh.steps, "min_step_s": fh.min_step_s, "gamma_t0": rows(&fh.gamma_t0),
               "gain_t0": rows(&fh.gain_t0), "rel_diff_to_care": rel}),
    );
    Ok(Some((t, fh, rel)))
}

/// The recursion (4.4.9) from S (or Q) with the corrected sign, against the DARE's Γ, and as printed.
fn recursion(
    sys: &System,
    gamma: &DMatrix<f64>,
    doc: &mut serde_json::Map<String, Value>,
) -> Result<(lqr::Recursion, f64, lqr::Recursion), ExitCode> {
    let s0 = sys.s.clone().unwrap_or_else(|| sys.q.clone());
    let cor = lqr::riccati_recursion(&sys.a, &sys.b, &sys.q, &sys.r, &s0, RiccatiSign::Corrected, 1_000_000, lqr::RECURSION_TOL)
        .map_err(analysis)?;
    let rel = (&cor.gamma - gamma).norm() / gamma.norm().max(f64::MIN_POSITIVE);
    let pr =
        lqr::riccati_recursion(&sys.a, &sys.b, &sys.q, &sys.r, &s0, RiccatiSign::Printed, 1000, lqr::RECURSION_TOL).map_err(analysis)?;
    doc.insert(
        "recursion".into(),
        json!({"start": if sys.s.is_some() { "S" } else { "Q" }, "tolerance": lqr::RECURSION_TOL,
               "corrected": {"steps": cor.steps, "converged": cor.converged, "rel_diff_to_dare": rel},
               "printed": {"steps": pr.steps, "converged": pr.converged, "blew_up_at": pr.blew_up_at,
                           "last_norm": pr.norms.last().copied(), "blow_up_norm": lqr::BLOW_UP_NORM}}),
    );
    Ok((cor, rel, pr))
}

/// Canonical (modal) controllability of the lateral model's dominant state; a failure is a result.
fn modal(sys: &System, doc: &mut serde_json::Map<String, Value>) -> Option<Result<lqr::ModalControllability, AnalysisError>> {
    sys.lateral.as_ref()?;
    let n = sys.a.nrows();
    match lqr::modal_controllability(&sys.a, &sys.b, lqr::LATERAL_DOMINANT_STATE) {
        Ok(m) => {
            doc.insert(
                "modal".into(),
                json!({"dominant_state": lqr::LATERAL_STATES[lqr::LATERAL_DOMINANT_STATE],
                       "eigenvalues": eigs_json(&m.eigenvalues), "b_star_abs": m.b_star_norm,
                       "participation_of_dominant_state": (0..n).map(|j| m.participation[(lqr::LATERAL_DOMINANT_STATE, j)]).collect::<Vec<_>>(),
                       "dominant_mode": m.dominant_mode, "degree": m.degree, "eigenvector_condition": m.eigenvector_condition,
                       "eigenvector_normalisation": "unit 2-norm, raw units"}),
            );
            Some(Ok(m))
        }
        Err(e) => {
            doc.insert("modal".into(), json!({"error": e.to_string()}));
            Some(Err(e))
        }
    }
}

/// The `--sweep` of a lateral parameter, when asked for.
fn sweep(
    args: &LqrArgs,
    sys: &System,
    doc: &mut serde_json::Map<String, Value>,
) -> Result<Option<(String, Vec<lqr::SweepPoint>)>, ExitCode> {
    let (Some(param), Some(from), Some(to), Some(p), Some(w)) = (&args.sweep, args.from, args.to, &sys.lateral, &sys.weights) else {
        return Ok(None);
    };
    let design = if sys.discrete { Design::Discrete { dt_s: args.dt } } else { Design::Continuous };
    let pts = lqr::sweep(p, param, from, to, args.steps, w, lqr::LATERAL_DOMINANT_STATE, design).map_err(|e| fail(2, e))?;
    let arr: Vec<Value> = pts.iter().map(sweep_point_json).collect();
    doc.insert(
        "sweep".into(),
        json!({"parameter": param, "dominant_state": lqr::LATERAL_STATES[lqr::LATERAL_DOMINANT_STATE], "points": arr}),
    );
    Ok(Some((param.clone(), pts)))
}

fn sweep_point_json(pt: &lqr::SweepPoint) -> Value {
    json!({"value": pt.value, "a2": pt.a2, "open_loop": pt.open_loop.as_str(), "open_loop_margin": pt.open_loop_margin,
           "controllability_rank": pt.controllability_rank,
           "modal": match &pt.modal { Ok(m) => json!({"mode": [m.mode.re, m.mode.im], "b_star_abs": m.b_star_abs, "degree": m.degree}),
                                      Err(e) => json!({"error": e.to_string()}) },
           "lqr": match &pt.lqr { Ok(l) => json!({"gain": l.gain, "closed_loop": l.closed_loop.as_str(), "closed_loop_margin": l.closed_loop_margin}),
                                  Err(e) => json!({"error": e.to_string()}) }})
}

fn print_tables(args: &LqrArgs, sys: &System, res: &Results) {
    let ins: Vec<String> = (1..=sys.b.ncols()).map(|i| format!("u{i}")).collect();
    print_header(args, sys);
    println!();
    print_open_loop(sys, res);
    println!();
    print_riccati(sys, &res.riccati, &ins);
    if let Some((t, fh, rel)) = &res.finite {
        println!();
        print_finite_horizon(sys, *t, fh, *rel, &ins);
    }
    if let Some((cor, rel, pr)) = &res.recursion {
        println!();
        print_recursion(cor, *rel, pr);
    }
    if let Some(m) = &res.modal {
        println!();
        print_modal(sys, m);
    }
    if let Some((param, pts)) = &res.sweep {
        println!();
        print_sweep(sys, param, pts);
    }
}

/// The model line, and the lateral model's parameters, coefficients and weights.
fn print_header(args: &LqrArgs, sys: &System) {
    let n = sys.a.nrows();
    let kind = if sys.discrete {
        format!("discrete, dt = {} s", sys.dt_s.map_or("(given Φ)".into(), |d| d.to_string()))
    } else {
        "continuous".into()
    };
    println!("LQR — model {} ({kind}), n = {n}, m = {}", sys.model, sys.b.ncols());
    if let Some(p) = &sys.lateral {
        let c = p.coefficients();
        println!(
            "lateral (4.4.1): P = {} N, m = {} kg, C_z^β = {} /rad, q = {} Pa, S = {} m²  (invented values, docs/analysis.md)",
            p.thrust_n, p.mass_kg, p.side_force_derivative_per_rad, p.dynamic_pressure_pa, p.reference_area_m2
        );
        println!(
            "  a1 = {:.4} 1/s, a2 = {:.4} m/s²/rad, a3 = {:.4} m/s²/rad, a4 = {:.4}, a5 = {:.4} 1/s², a6 = {:.4} 1/s²;  a3·a5 − a2·a6 = {:.4e}",
            c[0], c[1], c[2], c[3], c[4], c[5], c[2] * c[4] - c[1] * c[5]
        );
        println!(
            "  Bryson: x_max = {:?}, u_max = {:?} rad, T − t0 = {} s{}",
            lqr::LATERAL_X_MAX,
            lqr::LATERAL_U_MAX,
            args.horizon,
            if sys.discrete { "; Q_d = Q·dt, R_d = R·dt" } else { "" }
        );
    }
}

fn print_open_loop(sys: &System, res: &Results) {
    let n = sys.a.nrows();
    let ol = &res.open_loop;
    println!("open loop: {} ({} = {:.6e})", ol.stability.as_str(), if sys.discrete { "ρ(Φ)" } else { "max Re λ" }, ol.margin);
    for l in &ol.eigs {
        println!("  λ = {}", fmt_c(l));
    }
    println!(
        "controllability rank {}/{n} (balanced Kalman matrix, σ/σmax > 1e-10); σ/σmax = {}",
        res.rank,
        res.singular_values.iter().map(|s| format!("{s:.2e}")).collect::<Vec<_>>().join(", ")
    );
}

fn print_riccati(sys: &System, ric: &Riccati, ins: &[String]) {
    let (method, residual) = (ric.method, ric.residual);
    print_matrix(
        &format!("Γ ({}; {method}; relative residual {residual:.2e})", if sys.discrete { "DARE" } else { "CARE" }),
        &ric.gamma,
        &sys.states,
        &sys.states,
    );
    print_matrix(if sys.discrete { "K = (R + BᵀΓB)⁻¹BᵀΓΦ, u = −Kx" } else { "K = R⁻¹BᵀΓ, u = −Kx" }, &ric.gain, ins, &sys.states);
    let cl = &ric.closed_loop;
    println!("closed loop: {} ({} = {:.6e})", cl.stability.as_str(), if sys.discrete { "ρ(Φ − BK)" } else { "max Re λ" }, cl.margin);
    for l in &cl.eigs {
        println!("  λ = {}", fmt_c(l));
    }
}

fn print_finite_horizon(sys: &System, t: f64, fh: &lqr::FiniteHorizon, rel: f64, ins: &[String]) {
    println!(
        "finite horizon T − t0 = {t} s, Γ(T) = S, backward RK4 ({} steps, min step {:.2e} s): ‖Γ(t0) − Γ_CARE‖/‖Γ_CARE‖ = {rel:.2e}",
        fh.steps, fh.min_step_s
    );
    print_matrix("K(t0)", &fh.gain_t0, ins, &sys.states);
}

fn print_recursion(cor: &lqr::Recursion, rel: f64, pr: &lqr::Recursion) {
    println!(
        "recursion (4.4.9), corrected sign (T55): {} after {} steps, ‖Γ − Γ_DARE‖/‖Γ_DARE‖ = {rel:.2e}",
        if cor.converged { "converged" } else { "NOT converged" },
        cor.steps
    );
    match pr.blew_up_at {
        Some(k) => println!("recursion (4.4.9) as printed (−ΦᵀΓΦ): diverges, ‖Γ‖ > {:.0e} at step {k}", lqr::BLOW_UP_NORM),
        None => println!("recursion (4.4.9) as printed (−ΦᵀΓΦ): no blow-up in {} steps (converged: {})", pr.steps, pr.converged),
    }
}

fn print_modal(sys: &System, m: &Result<lqr::ModalControllability, AnalysisError>) {
    let n = sys.a.nrows();
    match m {
        Ok(m) => {
            println!("canonical controllability B* = V⁻¹B (unit-norm eigenvectors, raw units); dominant state V_z:");
            println!("  {:>32} {:>13} {:>13}", "mode λ", "|B*|", "V_z particip.");
            for j in 0..n {
                println!(
                    "  {:>32} {:>13.6e} {:>13.4}{}",
                    fmt_c(&m.eigenvalues[j]),
                    m.b_star_norm[j],
                    m.participation[(lqr::LATERAL_DOMINANT_STATE, j)],
                    if j == m.dominant_mode { "  ← V_z mode" } else { "" }
                );
            }
            println!("  degree γ(V_z) = |B*_Vz| / max|B*| = {:.6}   (cond V = {:.2e})", m.degree, m.eigenvector_condition);
        }
        Err(e) => println!("canonical controllability: {e}"),
    }
}

fn print_sweep(sys: &System, param: &str, pts: &[lqr::SweepPoint]) {
    let unit = lqr::LATERAL_PARAM_NAMES.iter().find(|(k, _)| *k == param).map_or("", |(_, u)| u);
    println!(
        "sweep of {param} [{unit}] ({}; open loop / LQR closed loop: {}; γ = degree of the V_z mode)",
        if sys.discrete { "discrete" } else { "continuous" },
        if sys.discrete { "Schur" } else { "Hurwitz" }
    );
    println!(
        "{:>12} {:>9} {:>9} {:>11} {:>4} {:>24} {:>11} {:>9} {:>9} {:>11}  K = [Z, V_z, ψ, ψ̇]",
        param,
        "a2",
        "open",
        if sys.discrete { "ρ(Φ)" } else { "maxReλ" },
        "rank",
        "V_z mode λ",
        "|B*_Vz|",
        "γ(V_z)",
        "closed",
        if sys.discrete { "ρ(Φ−BK)" } else { "maxReλcl" }
    );
    for pt in pts {
        print_sweep_point(pt);
    }
    let stable = pts.iter().filter(|p| matches!(&p.lqr, Ok(l) if l.closed_loop == Stability::Stable)).count();
    println!("{stable}/{} points with a stabilising LQR", pts.len());
}

fn print_sweep_point(pt: &lqr::SweepPoint) {
    let (mode, babs, deg) = match &pt.modal {
        Ok(m) => (fmt_c(&m.mode), format!("{:.4e}", m.b_star_abs), format!("{:.5}", m.degree)),
        Err(_) => ("(error)".into(), "-".into(), "-".into()),
    };
    let (cls, clm, k) = match &pt.lqr {
        Ok(l) => (
            l.closed_loop.as_str().to_string(),
            format!("{:.4e}", l.closed_loop_margin),
            l.gain.iter().map(|g| format!("{g:.4e}")).collect::<Vec<_>>().join(", "),
        ),
        Err(e) => ("-".into(), "-".into(), format!("LQR: {e}")),
    };
    println!(
        "{:>12.4e} {:>9.4} {:>9} {:>11.4e} {:>4} {:>24} {:>11} {:>9} {:>9} {:>11}  [{k}]",
        pt.value,
        pt.a2,
        pt.open_loop.as_str(),
        pt.open_loop_margin,
        pt.controllability_rank,
        mode,
        babs,
        deg,
        cls,
        clm
    );
    if let Err(e) = &pt.modal {
        println!("{:>12}   modal: {e}", "");
    }
}
