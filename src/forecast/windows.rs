//! The forecaster with measured arguments (issue 21): GMDH models of the error `predict` makes
//! over an outage as a function of the time τ since its start and of the model's responses to
//! inputs the INS measures (specific force, τ, ground velocity), which stay known through an
//! outage.
//!
//! **Why windows.** A g-sensitive drift acts only while the aircraft manoeuvres: a model of it
//! cannot show its worth on a pseudo-outage without manoeuvres, nor be selected on one. So the
//! data are the errors `predict` made over pseudo-outage *windows* of `test_s` starting every
//! `window_step_s` in the history: from each window's anchor t_a, the forward residual
//! r(t) = x̂(t) − Φ(t, t_a)·x̂(t_a) (exactly what `predict` got wrong there) and, per argument, the
//! model's response from zero at t_a to a unit input: z(t) = ∫ Φ(t, s)·b·g(s) ds with b the state
//! the input enters and g the measured signal. If the model misses Σ θ_j b_j g_j, the residual is
//! Σ θ_j z_j (plus what no argument explains), linear in θ: GMDH selects which z_j (and functions
//! of τ) and fits θ.
//!
//! - **Selection.** GMDH's training (A) and held-out (B) parts are alternate windows among those
//!   that end before the newest pseudo-outage.
//! - **Validation.** Each of `validation_origins` pseudo-outages (anchored `o·test_s` before the
//!   newest sample) is forecast by the structure re-estimated on the windows that end before it.
//!   A component is used only if the pooled Δ² (Σ error² / Σ predict's error² over them) is below
//!   `accept_regularity` *and* it is below 1 on each: never worse than `predict` on any.
//! - **Use.** The accepted structure is re-estimated on every window; during an outage from t_o
//!   the arguments are integrated from zero with the measured signals as they come
//!   ([`super::Forecaster::outage_step`]), and the correction is m(τ, z) − m(0, 0).

use super::{Argument, Channel, ComponentModel, Job, COMPONENTS, N};
use crate::forecast::gmdh::{self, Basis, BasisFn, Family, Model};
use crate::model::{FlightConditions, EARTH_RATE_RPS, GRAVITY_MPS2};
use nalgebra::{SMatrix, SVector};

/// A window's rows are taken this often, s (the residual is smooth; 1 Hz rows add cost only).
const ROW_PERIOD_S: f64 = 5.0;

/// On a pseudo-outage where the arguments are not excited (no manoeuvre) a model of them corrects
/// almost nothing, and its Δ² is 1 within the noise: up to this it is neutral there, not worse.
const NEUTRAL_REGULARITY: f64 = 1.05;

/// The signals of the channels at one sample.
pub(super) fn signals(chans: &[Channel], cond: &FlightConditions, f_up_mps2: f64, tau_s: f64) -> Vec<f64> {
    chans.iter().map(|c| c.signal.value(cond, f_up_mps2, tau_s)).collect()
}

/// The channel responses over one step (trapezoid): z ← Φ(z + ½dt·b·g₀) + ½dt·b·g₁.
pub(super) fn step_channels(z: &mut [SVector<f64, N>], phi: &SMatrix<f64, N, N>, chans: &[Channel], g0: &[f64], g1: &[f64], dt: f64) {
    for (j, c) in chans.iter().enumerate() {
        let mut v = z[j];
        v[c.state] += 0.5 * dt * g0[j];
        let mut w = phi * v;
        w[c.state] += 0.5 * dt * g1[j];
        z[j] = w;
    }
}

/// The model's arguments for component `c` from the channel responses.
pub(super) fn arguments(z: &[SVector<f64, N>], c: usize) -> Vec<f64> {
    z.iter().map(|v| v[COMPONENTS[c]]).collect()
}

/// The correction m(τ, z) − m(0, 0) of an accepted component.
pub(super) fn correction(m: &Model, tau_s: f64, z: &[SVector<f64, N>], c: usize) -> f64 {
    m.eval_with(tau_s, &arguments(z, c)) - m.eval_with(0.0, &vec![0.0; z.len()])
}

/// One pseudo-outage window: its anchor and rows (τ; per component, the arguments and the
/// forward residual).
struct Window {
    t_a: f64,
    tau: Vec<f64>,
    /// args[c][j][row].
    args: [Vec<Vec<f64>>; 2],
    y: [Vec<f64>; 2],
}

impl Window {
    /// The window anchored at sample `a`, to `t_a + len_s`.
    fn new(job: &Job, fw: &[SMatrix<f64, N, N>], chans: &[Channel], a: usize, len_s: f64, stride: usize) -> Self {
        let s = &job.samples;
        let t_a = s[a].t_s;
        let mut p = SVector::<f64, N>::from_column_slice(&s[a].x);
        let mut z = vec![SVector::<f64, N>::zeros(); chans.len()];
        let mut g0 = signals(chans, &s[a].cond, s[a].f_up_mps2, 0.0);
        let mut w =
            Window { t_a, tau: Vec::new(), args: std::array::from_fn(|_| vec![Vec::new(); chans.len()]), y: [Vec::new(), Vec::new()] };
        for k in a + 1..s.len() {
            let tau = s[k].t_s - t_a;
            if tau > len_s + 1e-6 {
                break;
            }
            p = fw[k] * p;
            let g1 = signals(chans, &s[k].cond, s[k].f_up_mps2, tau);
            step_channels(&mut z, &fw[k], chans, &g0, &g1, s[k].t_s - s[k - 1].t_s);
            g0 = g1;
            if (k - a) % stride == 0 {
                w.tau.push(tau);
                for c in 0..2 {
                    for (j, v) in z.iter().enumerate() {
                        w.args[c][j].push(v[COMPONENTS[c]]);
                    }
                    w.y[c].push(s[k].x[COMPONENTS[c]] - p[COMPONENTS[c]]);
                }
            }
        }
        w
    }
}

/// The rows of `windows` for component `c`, one after another: τ, arguments, residual, held out.
type Rows = (Vec<f64>, Vec<Vec<f64>>, Vec<f64>, Vec<bool>);

fn rows(windows: &[(&Window, bool)], c: usize, n_args: usize) -> Rows {
    let (mut tau, mut args, mut y, mut test) = (Vec::new(), vec![Vec::new(); n_args], Vec::new(), Vec::new());
    for (w, held_out) in windows {
        tau.extend(&w.tau);
        for (j, a) in args.iter_mut().enumerate() {
            a.extend(&w.args[c][j]);
        }
        y.extend(&w.y[c]);
        test.extend(std::iter::repeat(*held_out).take(w.tau.len()));
    }
    (tau, args, y, test)
}

/// Σ (r − (m(τ, z) − m(0, 0)))² and Σ r² over a window: the error of the correction as applied
/// and the error of `predict` alone.
fn applied(m: &Model, w: &Window, c: usize, n_args: usize) -> (f64, f64) {
    let m0 = m.eval_with(0.0, &vec![0.0; n_args]);
    let mut a = vec![0.0; n_args];
    let (mut num, mut den) = (0.0, 0.0);
    for (k, (&tau, &y)) in w.tau.iter().zip(&w.y[c]).enumerate() {
        for (j, v) in a.iter_mut().enumerate() {
            *v = w.args[c][j][k];
        }
        num += (y - (m.eval_with(tau, &a) - m0)).powi(2);
        den += y * y;
    }
    (num, den)
}

/// The basis: functions of τ over `test_s` (with `time`) and the channels as arguments.
fn basis_of(job: &Job, chans: &[Channel]) -> Basis {
    let cfg = &job.cfg;
    let mut functions = Vec::new();
    if cfg.arguments.contains(&Argument::Time) {
        let lat = job.samples[job.samples.len() - 1].cond.lat_rad;
        let r = job.model.earth_radius_m();
        let mut b = Basis::ins_errors(cfg.test_s, (GRAVITY_MPS2 / r).sqrt(), EARTH_RATE_RPS, lat);
        if !cfg.foucault_bands {
            b.functions.retain(|f| f.family() != Family::Foucault);
        }
        functions = b.functions;
    }
    functions.extend(chans.iter().enumerate().map(|(index, c)| BasisFn::Argument { index, family: c.family.gmdh_family() }));
    Basis { functions }
}

/// The components' models from the windows of a job's history (`fw`: its step transitions).
pub(super) fn components(job: &Job, fw: &[SMatrix<f64, N, N>], chans: &[Channel]) -> Vec<ComponentModel> {
    let (s, cfg) = (&job.samples, &job.cfg);
    let refuse = |why: String| (0..2).map(|_| ComponentModel::Refused { why: why.clone(), test_regularity: f64::NAN }).collect();
    let (t0, t_b) = (s[0].t_s, s[s.len() - 1].t_s);
    let len = cfg.test_s;
    let stride = ((ROW_PERIOD_S / cfg.sample_period_s).round() as usize).max(1);
    // the windows of the grid that start before `t_end` (at least a quarter of `test_s` before),
    // cut there: the data a pseudo-outage from `t_end` has not seen
    let grid_before = |t_end: f64| {
        let mut out = Vec::new();
        for m in 0.. {
            let t = t0 + m as f64 * cfg.window_step_s;
            if t > t_end - 0.25 * len + 1e-6 {
                break;
            }
            let a = s.partition_point(|h| h.t_s < t - 1e-6).min(s.len() - 1);
            out.push(Window::new(job, fw, chans, a, len.min(t_end - s[a].t_s), stride));
        }
        out
    };
    let grid: Vec<Window> = grid_before(t_b).into_iter().filter(|w| w.t_a + len <= t_b + 1e-6).collect();
    let mut origins = Vec::new();
    for o in 1..=cfg.validation_origins {
        let t = t_b - o as f64 * len;
        if t < t0 {
            return refuse(format!("the history of {:.0} s holds no pseudo-outage {o} of {len} s before its end", t_b - t0));
        }
        let a = s.partition_point(|h| h.t_s <= t).saturating_sub(1);
        origins.push(Window::new(job, fw, chans, a, len, stride));
    }
    let selection: Vec<(&Window, bool)> =
        grid.iter().filter(|w| w.t_a + len <= origins[0].t_a + 1e-6).enumerate().map(|(i, w)| (w, i % 2 == 1)).collect();
    if selection.len() < 2 {
        return refuse(format!("{} pseudo-outage windows end before the newest one: too few to select on", selection.len()));
    }
    let training: Vec<Vec<Window>> = origins.iter().map(|o| grid_before(o.t_a)).collect();
    let basis = basis_of(job, chans);
    let n_args = chans.len();
    let all: Vec<(&Window, bool)> = grid.iter().chain(&origins).map(|w| (w, false)).collect();
    (0..2)
        .map(|c| {
            let (tau, args, y, test) = rows(&selection, c, n_args);
            let m = match gmdh::fit_with(&basis, &tau, &args, &y, &test, &cfg.gmdh) {
                Ok(m) => m,
                Err(e) => return ComponentModel::Refused { why: e.to_string(), test_regularity: f64::NAN },
            };
            // each pseudo-outage forecast by the structure re-estimated on the windows before it
            let (mut num, mut den, mut worst, mut each) = (0.0, 0.0, 0.0f64, Vec::new());
            for (o, before) in origins.iter().zip(&training) {
                let train: Vec<(&Window, bool)> = before.iter().map(|w| (w, false)).collect();
                let (tau, args, y, _) = rows(&train, c, n_args);
                let fitted = match m.refit_with(&tau, &args, &y) {
                    Ok(f) => f,
                    Err(e) => {
                        return ComponentModel::Refused {
                            why: format!("the pseudo-outage at {:.0} s: re-estimation on the windows before it: {e}", o.t_a),
                            test_regularity: f64::INFINITY,
                        }
                    }
                };
                let (n, d) = applied(&fitted, o, c, n_args);
                num += n;
                den += d;
                worst = worst.max(n / d.max(f64::MIN_POSITIVE));
                each.push(format!("{:.3}", n / d.max(f64::MIN_POSITIVE)));
            }
            let pooled = num / den.max(f64::MIN_POSITIVE);
            if !(pooled < cfg.accept_regularity && worst < NEUTRAL_REGULARITY) {
                return ComponentModel::Refused {
                    why: format!(
                        "held-out regularity {pooled:.3} pooled over {} pseudo-outages of {len} s ({}; {:?}) is not below accept_regularity {} (and {NEUTRAL_REGULARITY} on each)",
                        cfg.validation_origins,
                        each.join(", "),
                        m.families(),
                        cfg.accept_regularity
                    ),
                    test_regularity: pooled,
                };
            }
            let (tau, args, y, _) = rows(&all, c, n_args);
            match m.refit_with(&tau, &args, &y) {
                Ok(model) => ComponentModel::Accepted { model, test_regularity: pooled },
                Err(e) => ComponentModel::Refused { why: format!("re-estimation on every window: {e}"), test_regularity: pooled },
            }
        })
        .collect()
}
