//! Multi-row GMDH (the group method of data handling, Ivakhnenko's self-organisation; monograph
//! §4.5–§4.6, DIGEST §11.2 and §16 V7) for forecasting a time series from functions of time.
//!
//! - **Basis** ([`Basis`]): functions of the time τ relative to an anchor, grouped in families
//!   (polynomial in τ/τ_scale, the Schuler and Earth-rate harmonics, the Foucault side bands).
//!   Every model built from them is a function of τ alone, so it extrapolates past the data.
//! - **Partial descriptions**: every pair of the row's inputs (u_i, u_j) gives the candidates
//!   y = a₀ + a₁u_i + a₂u_j and y = a₀ + a₁u_i + a₂u_j + a₃u_iu_j, least squares on the training
//!   part. Row 1's inputs are the basis functions, a later row's the survivors of the row before.
//! - **External criteria** ([`Criterion`]), on data the fit has not seen: regularity Δ²(B) (the
//!   error on the held-out part, normalised by its energy), unbiasedness n_bs (the disagreement
//!   of the fits on the two parts), and their combination; each may carry an observability
//!   factor (1 + w·(1 − det)), det of the normalised Gram matrix of the candidate's design — the det S² of (4.6.1) for
//!   the candidate's coefficients as its state (1 = orthogonal columns, every coefficient
//!   observable; 0 = collinear, some combination unobservable). Candidates whose det falls
//!   below `min_observability` are dropped (the "weakly observable components excluded at each
//!   row" of §4.5).
//! - **Selection intensity** K = l/N (4.5.5): the best `ceil(K·N)` of the N candidates survive
//!   (within `[min_survivors, max_survivors]`).
//! - **Stop rule**: when the best criterion of a row does not improve on the best so far by
//!   `improvement_tol` (relative), or the selection differential D_Σ of (4.5.4) — the
//!   population's mean criterion minus the survivors' mean, relative to the population's — falls
//!   below `min_differential` ("the resource of the trait is exhausted").
//! - **Trend reservation**: at each row the best non-surviving candidates whose basis families
//!   differ from every survivor's are set aside (`reserve` of them) and re-injected as inputs
//!   `reinject_after_rows` rows later, so a model that specialised early (e.g. purely harmonic)
//!   can still take up a trend of another family when the data ask for it. Switch it off with
//!   `reservation: false` to compare.
//!
//! The model is a DAG of partial descriptions over the basis ([`Model`]); [`Model::refit`]
//! re-estimates its coefficients on new data with the structure kept (the usual final step of
//! GMDH: the structure is chosen by the external criterion, the coefficients from all the data).

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use thiserror::Error;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum GmdhError {
    #[error("gmdh setting `{key}`: {why}")]
    Config { key: &'static str, why: String },
    #[error("series too short: {got} training and {test} held-out samples, need at least {need} and {need_test}")]
    TooShort { got: usize, test: usize, need: usize, need_test: usize },
    #[error("series has a non-finite value at sample {index} (τ = {tau_s} s)")]
    NonFinite { index: usize, tau_s: f64 },
    #[error("series is constant ({value}) over the training part: nothing to model")]
    Constant { value: f64 },
    #[error("τ must increase strictly: sample {index} (τ = {tau_s} s) does not")]
    NotIncreasing { index: usize, tau_s: f64 },
    #[error("no candidate of row 1 could be fitted (every design rank-deficient on the training part: {why})")]
    RankDeficient { why: String },
    #[error("the basis is empty")]
    EmptyBasis,
    #[error("argument {index} of the basis is not given at each of the {samples} samples")]
    MissingArgument { index: usize, samples: usize },
}

/// Which family a basis function belongs to (the unit of trend reservation).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Family {
    Polynomial,
    Schuler,
    Earth,
    Foucault,
    /// The model's response to a tilt-rate input proportional to a specific-force component (a
    /// g-sensitive drift): an argument measured by the INS, not a function of τ.
    SpecificForce,
    /// The model's response to a tilt-rate input growing with τ (a drift ramp).
    DriftRamp,
    /// The model's response to an input proportional to a ground-velocity component (a
    /// speed-proportional error).
    GroundSpeed,
}

impl Family {
    fn bit(self) -> u8 {
        match self {
            Family::Polynomial => 1,
            Family::Schuler => 2,
            Family::Earth => 4,
            Family::Foucault => 8,
            Family::SpecificForce => 16,
            Family::DriftRamp => 32,
            Family::GroundSpeed => 64,
        }
    }

    /// Every family, in report order.
    pub const ALL: [Family; 7] = [
        Family::Polynomial,
        Family::Schuler,
        Family::Earth,
        Family::Foucault,
        Family::SpecificForce,
        Family::DriftRamp,
        Family::GroundSpeed,
    ];
}

/// One basis function of τ (s).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum BasisFn {
    /// (τ/scale_s)^power.
    Power {
        power: i32,
        scale_s: f64,
        family: Family,
    },
    Sin {
        omega_rps: f64,
        family: Family,
    },
    Cos {
        omega_rps: f64,
        family: Family,
    },
    /// Argument `index` of the series (a quantity the INS measures, given with the data): not a
    /// function of τ, so it has no value from τ alone.
    Argument {
        index: usize,
        family: Family,
    },
}

impl BasisFn {
    /// The value at τ (NaN for an argument: it needs [`Self::eval_with`]).
    pub fn eval(&self, tau_s: f64) -> f64 {
        self.eval_with(tau_s, &[])
    }

    /// The value at τ with the arguments `args` there (NaN for an argument not given).
    pub fn eval_with(&self, tau_s: f64, args: &[f64]) -> f64 {
        match *self {
            BasisFn::Power { power, scale_s, .. } => (tau_s / scale_s).powi(power),
            BasisFn::Sin { omega_rps, .. } => (omega_rps * tau_s).sin(),
            BasisFn::Cos { omega_rps, .. } => (omega_rps * tau_s).cos(),
            BasisFn::Argument { index, .. } => args.get(index).copied().unwrap_or(f64::NAN),
        }
    }

    /// An antiderivative of the function at τ.
    pub fn antiderivative(&self, tau_s: f64) -> f64 {
        match *self {
            BasisFn::Power { power, scale_s, .. } => scale_s / (power + 1) as f64 * (tau_s / scale_s).powi(power + 1),
            BasisFn::Sin { omega_rps, .. } => -(omega_rps * tau_s).cos() / omega_rps,
            BasisFn::Cos { omega_rps, .. } => (omega_rps * tau_s).sin() / omega_rps,
            BasisFn::Argument { .. } => f64::NAN,
        }
    }

    pub fn family(&self) -> Family {
        match *self {
            BasisFn::Power { family, .. }
            | BasisFn::Sin { family, .. }
            | BasisFn::Cos { family, .. }
            | BasisFn::Argument { family, .. } => family,
        }
    }

    pub fn name(&self) -> String {
        match *self {
            BasisFn::Power { power, .. } => format!("s^{power}"),
            BasisFn::Sin { omega_rps, .. } => format!("sin({omega_rps:.4e}τ)"),
            BasisFn::Cos { omega_rps, .. } => format!("cos({omega_rps:.4e}τ)"),
            BasisFn::Argument { index, family } => format!("{family:?}[{index}]"),
        }
    }
}

/// The basis functions offered to row 1 (the constant is in every partial description).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Basis {
    pub functions: Vec<BasisFn>,
}

impl Basis {
    /// The basis for INS errors over a history of `span_s`: τ/span, (τ/span)², (τ/span)³; the
    /// Schuler harmonics (ω₀ = √(g/R)); the Earth-rate harmonics (u); the Foucault side bands
    /// ω₀ ± u·sin φ (the Schuler oscillation's modulation at latitude φ).
    pub fn ins_errors(span_s: f64, schuler_rps: f64, earth_rate_rps: f64, lat_rad: f64) -> Self {
        let p = |power| BasisFn::Power { power, scale_s: span_s.max(1.0), family: Family::Polynomial };
        let h = |omega_rps: f64, family| [BasisFn::Sin { omega_rps, family }, BasisFn::Cos { omega_rps, family }];
        let mut functions = vec![p(1), p(2), p(3)];
        functions.extend(h(schuler_rps, Family::Schuler));
        functions.extend(h(earth_rate_rps, Family::Earth));
        let wf = earth_rate_rps * lat_rad.sin();
        if wf.abs() > 1e-9 {
            functions.extend(h(schuler_rps + wf.abs(), Family::Foucault));
            functions.extend(h((schuler_rps - wf.abs()).max(1e-9), Family::Foucault));
        }
        Basis { functions }
    }
}

/// External criterion of selection.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Criterion {
    /// Δ²(B): the error on the held-out part / its energy.
    Regularity,
    /// n_bs: the fits on the two parts disagree by this much (over all samples, / energy).
    Unbiasedness,
    /// Δ²(B) + unbiasedness_weight·n_bs.
    Combined,
}

/// GMDH settings (all dimensionless unless named).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GmdhConfig {
    /// Rows of selection at most. Default 20 (a short-term forecast takes 10–20, §4.5).
    pub max_rows: usize,
    /// Selection intensity K = l/N (4.5.5), 0–1. Default 0.15.
    pub selection_intensity: f64,
    /// Survivors per row at least / at most. Defaults 4 / 12.
    pub min_survivors: usize,
    pub max_survivors: usize,
    /// `regularity` | `unbiasedness` | `combined`. Default combined.
    pub criterion: Criterion,
    /// Weight of n_bs in `combined`. Default 0.5.
    pub unbiasedness_weight: f64,
    /// Weight w of the observability term: value = criterion × (1 + w·(1 − det(normalised Gram))).
    /// Default 0.01.
    pub observability_weight: f64,
    /// Candidates whose design's normalised Gram determinant is below this are dropped. Default 1e-10.
    pub min_observability: f64,
    /// Stop when the best criterion improves by less than this (relative). Default 0.01.
    pub improvement_tol: f64,
    /// Stop when the selection differential D_Σ (relative) falls below this. Default 1e-3.
    pub min_differential: f64,
    /// Trend reservation on/off. Default true.
    pub reservation: bool,
    /// Reserve trends per row. Default 4.
    pub reserve: usize,
    /// Reserves are re-injected this many rows later. Default 2.
    pub reinject_after_rows: usize,
    /// Offer u_i·u_j in the partial descriptions. Default false: over 20 rows the products build
    /// high-degree terms that fit the history and diverge in a 20-minute forecast (measured on
    /// `gnss_outage`: 1.4× predict's error with them, 0.55× without; docs/bridging.md).
    pub products: bool,
    /// Offer the basis functions again at every row beside the survivors (a node can then take up
    /// a function it lacks in one step, y = a₀ + a₁·node + a₂·f). Default false (classic MIA:
    /// a row sees only the row before, and the reserves).
    pub basis_every_row: bool,
    /// Training samples at least, held-out samples at least. Defaults 60 / 20.
    pub min_train: usize,
    pub min_test: usize,
}

impl Default for GmdhConfig {
    fn default() -> Self {
        GmdhConfig {
            max_rows: 20,
            selection_intensity: 0.15,
            min_survivors: 4,
            max_survivors: 12,
            criterion: Criterion::Combined,
            unbiasedness_weight: 0.5,
            observability_weight: 0.01,
            min_observability: 1e-10,
            improvement_tol: 0.01,
            min_differential: 1e-3,
            reservation: true,
            reserve: 4,
            reinject_after_rows: 2,
            products: false,
            basis_every_row: false,
            min_train: 60,
            min_test: 20,
        }
    }
}

impl GmdhConfig {
    pub fn validate(&self) -> Result<(), GmdhError> {
        let bad = |key, why: &str| Err(GmdhError::Config { key, why: why.into() });
        if !(1..=100).contains(&self.max_rows) {
            return bad("max_rows", "must be in 1..=100");
        }
        if !(self.selection_intensity > 0.0 && self.selection_intensity <= 1.0) {
            return bad("selection_intensity", "must be in (0, 1]");
        }
        if self.min_survivors < 2 || self.max_survivors < self.min_survivors || self.max_survivors > 64 {
            return bad("max_survivors", "need 2 ≤ min_survivors ≤ max_survivors ≤ 64");
        }
        for (key, v) in [
            ("unbiasedness_weight", self.unbiasedness_weight),
            ("observability_weight", self.observability_weight),
            ("min_observability", self.min_observability),
            ("improvement_tol", self.improvement_tol),
            ("min_differential", self.min_differential),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return bad(key, "must be finite and ≥ 0");
            }
        }
        if self.min_observability >= 1.0 {
            return bad("min_observability", "must be < 1 (1 would drop every candidate)");
        }
        if self.reserve > 32 {
            return bad("reserve", "must be ≤ 32");
        }
        if self.reinject_after_rows == 0 {
            return bad("reinject_after_rows", "must be ≥ 1");
        }
        if self.min_train < 8 || self.min_test < 4 {
            return bad("min_train", "need min_train ≥ 8 and min_test ≥ 4");
        }
        Ok(())
    }
}

/// An input of a partial description: a basis function or an earlier node.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Term {
    Basis(usize),
    Node(usize),
}

/// One partial description y = a₀ + a₁u + a₂v (+ a₃uv).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Node {
    pub u: Term,
    pub v: Term,
    pub product: bool,
    pub coef: Vec<f64>,
    /// The row that made it.
    pub row: usize,
}

/// Criterion values of a model (or a candidate).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Scores {
    /// Δ²(B): held-out error / held-out energy (1 = no better than zero).
    pub regularity: f64,
    /// n_bs.
    pub unbiasedness: f64,
    /// det of the normalised Gram matrix of the design, 0–1.
    pub observability: f64,
    /// The selection value (the configured criterion).
    pub value: f64,
}

/// Statistics of one selection row.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct RowStats {
    pub row: usize,
    pub inputs: usize,
    pub candidates: usize,
    /// Candidates dropped: rank-deficient or below `min_observability`.
    pub dropped: usize,
    pub survivors: usize,
    pub reserved: usize,
    pub reinjected: usize,
    pub best: f64,
    pub best_regularity: f64,
    /// D_Σ relative (4.5.4).
    pub differential: f64,
}

/// A GMDH model: the nodes in topological order, the last one the output.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Model {
    pub basis: Basis,
    pub nodes: Vec<Node>,
    pub scores: Scores,
    pub rows: Vec<RowStats>,
    /// Why selection stopped.
    pub stop: String,
}

impl Model {
    /// The model's value at τ (NaN if it has an argument: see [`Self::eval_with`]).
    pub fn eval(&self, tau_s: f64) -> f64 {
        self.eval_with(tau_s, &[])
    }

    /// The model's value at τ with the arguments `args` there.
    pub fn eval_with(&self, tau_s: f64, args: &[f64]) -> f64 {
        let mut vals = Vec::with_capacity(self.nodes.len());
        let basis: Vec<f64> = self.basis.functions.iter().map(|f| f.eval_with(tau_s, args)).collect();
        for n in &self.nodes {
            let get = |t: Term| match t {
                Term::Basis(k) => basis[k],
                Term::Node(k) => vals[k],
            };
            let (u, v) = (get(n.u), get(n.v));
            let mut y = n.coef[0] + n.coef[1] * u + n.coef[2] * v;
            if n.product {
                y += n.coef[3] * u * v;
            }
            vals.push(y);
        }
        vals.last().copied().unwrap_or(0.0)
    }

    /// Without products the DAG of partial descriptions is a linear combination of the basis:
    /// [c₀, c₁ … c_B] with y = c₀ + Σ c_k f_k(τ). None when a node has a product.
    pub fn linear_form(&self) -> Option<Vec<f64>> {
        let b = self.basis.functions.len();
        let mut forms: Vec<Vec<f64>> = Vec::with_capacity(self.nodes.len());
        for n in &self.nodes {
            if n.product {
                return None;
            }
            let form = |t: Term, forms: &Vec<Vec<f64>>| match t {
                Term::Basis(k) => {
                    let mut e = vec![0.0; b + 1];
                    e[k + 1] = 1.0;
                    e
                }
                Term::Node(k) => forms[k].clone(),
            };
            let (u, v) = (form(n.u, &forms), form(n.v, &forms));
            let mut f: Vec<f64> = (0..=b).map(|k| n.coef[1] * u[k] + n.coef[2] * v[k]).collect();
            f[0] += n.coef[0];
            forms.push(f);
        }
        forms.pop()
    }

    /// ∫ from τ₁ to τ₂ of the model (linear form of functions of τ only; None with products or
    /// an argument, which has no closed form).
    pub fn integral(&self, tau1_s: f64, tau2_s: f64) -> Option<f64> {
        if self.basis.functions.iter().any(|f| matches!(f, BasisFn::Argument { .. })) {
            return None;
        }
        let c = self.linear_form()?;
        let mut s = c[0] * (tau2_s - tau1_s);
        for (k, f) in self.basis.functions.iter().enumerate() {
            s += c[k + 1] * (f.antiderivative(tau2_s) - f.antiderivative(tau1_s));
        }
        Some(s)
    }

    /// Which basis families the model uses.
    pub fn families(&self) -> Vec<Family> {
        let mask = self.nodes.last().map_or(0, |_| family_mask(&self.basis, &self.nodes, Term::Node(self.nodes.len() - 1)));
        Family::ALL.into_iter().filter(|f| mask & f.bit() != 0).collect()
    }

    /// Rows of selection the model took.
    pub fn depth(&self) -> usize {
        self.nodes.iter().map(|n| n.row).max().unwrap_or(0)
    }

    /// The coefficients re-estimated on (τ, y), structure kept (bottom-up, each node's least
    /// squares on the new data). Errors as [`fit`]'s for bad data.
    pub fn refit(&self, tau_s: &[f64], y: &[f64]) -> Result<Model, GmdhError> {
        check_series(tau_s, y, 8, true)?;
        self.refit_columns(&columns(&self.basis, tau_s, &[]), y)
    }

    /// [`Self::refit`] on a series with arguments (`args[i][k]`: argument i at sample k), whose τ
    /// need not increase (pseudo-outage windows one after another).
    pub fn refit_with(&self, tau_s: &[f64], args: &[Vec<f64>], y: &[f64]) -> Result<Model, GmdhError> {
        check_series(tau_s, y, 8, false)?;
        check_args(&self.basis, args, y.len())?;
        self.refit_columns(&columns(&self.basis, tau_s, args), y)
    }

    fn refit_columns(&self, cols: &[Vec<f64>], y: &[f64]) -> Result<Model, GmdhError> {
        let mut vals: Vec<Vec<f64>> = Vec::with_capacity(self.nodes.len());
        let mut nodes = Vec::with_capacity(self.nodes.len());
        for n in &self.nodes {
            let (u, v) = {
                let get = |t: Term| match t {
                    Term::Basis(k) => &cols[k],
                    Term::Node(k) => &vals[k],
                };
                (get(n.u).clone(), get(n.v).clone())
            };
            let (m, _) = moments(&u, &v, y, &vec![false; y.len()]);
            let coef = solve_moments(&m, if n.product { 4 } else { 3 })
                .ok_or_else(|| GmdhError::RankDeficient { why: format!("refit of a row-{} node", n.row) })?;
            let out: Vec<f64> = (0..y.len()).map(|k| predict(&coef, n.product, u[k], v[k])).collect();
            vals.push(out);
            nodes.push(Node { coef, ..n.clone() });
        }
        Ok(Model { nodes, ..self.clone() })
    }
}

fn family_mask(basis: &Basis, nodes: &[Node], t: Term) -> u8 {
    match t {
        Term::Basis(k) => basis.functions[k].family().bit(),
        Term::Node(k) => family_mask(basis, nodes, nodes[k].u) | family_mask(basis, nodes, nodes[k].v),
    }
}

fn predict(coef: &[f64], product: bool, u: f64, v: f64) -> f64 {
    let mut y = coef[0] + coef[1] * u + coef[2] * v;
    if product {
        y += coef[3] * u * v;
    }
    y
}

/// Raw moments of z = [1, u, v, uv, y] (upper triangle of Σ zzᵀ) over the training (A) and
/// held-out (B) samples: everything a candidate's fit and criteria need, in one pass.
type Moments = [[f64; 5]; 5];

fn moments(u: &[f64], v: &[f64], y: &[f64], is_test: &[bool]) -> (Moments, Moments) {
    let (mut ma, mut mb) = ([[0.0; 5]; 5], [[0.0; 5]; 5]);
    for k in 0..y.len() {
        let z = [1.0, u[k], v[k], u[k] * v[k], y[k]];
        let m = if is_test[k] { &mut mb } else { &mut ma };
        for i in 0..5 {
            for j in i..5 {
                m[i][j] += z[i] * z[j];
            }
        }
    }
    (ma, mb)
}

fn sym(m: &Moments, i: usize, j: usize) -> f64 {
    if i <= j {
        m[i][j]
    } else {
        m[j][i]
    }
}

/// Least squares of y on the first `p` of [1, u, v, uv] from the moments; None when
/// rank-deficient (equilibrated Cholesky pivot below 1e-7: collinear columns).
fn solve_moments(m: &Moments, p: usize) -> Option<Vec<f64>> {
    let d: Vec<f64> = (0..p).map(|i| m[i][i].sqrt()).collect();
    if d.iter().any(|&x| !(x > 0.0) || !x.is_finite()) {
        return None;
    }
    let scaled = DMatrix::from_fn(p, p, |i, j| sym(m, i, j) / (d[i] * d[j]));
    let chol = scaled.cholesky()?;
    let min_pivot = (0..p).map(|i| chol.l_dirty()[(i, i)]).fold(f64::INFINITY, f64::min);
    if !(min_pivot > 1e-7) {
        return None;
    }
    let z = chol.solve(&DVector::from_fn(p, |i, _| m[i][4] / d[i]));
    let coef: Vec<f64> = (0..p).map(|i| z[i] / d[i]).collect();
    coef.iter().all(|c| c.is_finite()).then_some(coef)
}

/// Σ (y − c·z)² from the moments.
fn sse(m: &Moments, c: &[f64]) -> f64 {
    let p = c.len();
    let mut e = m[4][4];
    for i in 0..p {
        e -= 2.0 * c[i] * m[i][4];
        for j in 0..p {
            e += c[i] * c[j] * sym(m, i, j);
        }
    }
    e.max(0.0)
}

/// Σ (Δc·z)² over the samples of both moment sets.
fn quad(ma: &Moments, mb: &Moments, dc: &[f64]) -> f64 {
    let p = dc.len();
    let mut e = 0.0;
    for i in 0..p {
        for j in 0..p {
            e += dc[i] * dc[j] * (sym(ma, i, j) + sym(mb, i, j));
        }
    }
    e.max(0.0)
}

/// det of the normalised (centred) Gram matrix of the non-constant columns 1..p, 0–1.
fn gram_det(m: &Moments, p: usize) -> f64 {
    let n = m[0][0];
    if !(n > 0.0) {
        return 0.0;
    }
    let q = p - 1;
    let cov = |i: usize, j: usize| sym(m, i, j) / n - (m[0][i] / n) * (m[0][j] / n);
    let d: Vec<f64> = (1..p).map(|i| cov(i, i).max(0.0).sqrt()).collect();
    if d.iter().any(|&x| !(x > 0.0)) {
        return 0.0;
    }
    DMatrix::from_fn(q, q, |i, j| cov(i + 1, j + 1) / (d[i] * d[j])).determinant().clamp(0.0, 1.0)
}

/// Each basis function's values at the samples (`args[i][k]`: argument i at sample k).
fn columns(basis: &Basis, tau_s: &[f64], args: &[Vec<f64>]) -> Vec<Vec<f64>> {
    basis
        .functions
        .iter()
        .map(|f| match *f {
            BasisFn::Argument { index, .. } => args[index].clone(),
            _ => tau_s.iter().map(|&t| f.eval(t)).collect(),
        })
        .collect()
}

/// Every argument the basis names is given, finite, at every sample.
fn check_args(basis: &Basis, args: &[Vec<f64>], n: usize) -> Result<(), GmdhError> {
    for f in &basis.functions {
        if let BasisFn::Argument { index, .. } = *f {
            let Some(a) = args.get(index).filter(|a| a.len() == n) else {
                return Err(GmdhError::MissingArgument { index, samples: n });
            };
            if let Some(k) = a.iter().position(|v| !v.is_finite()) {
                return Err(GmdhError::NonFinite { index: k, tau_s: f64::NAN });
            }
        }
    }
    Ok(())
}

fn check_series(tau_s: &[f64], y: &[f64], need: usize, increasing: bool) -> Result<(), GmdhError> {
    if tau_s.len() != y.len() || y.len() < need {
        return Err(GmdhError::TooShort { got: y.len().min(tau_s.len()), test: 0, need, need_test: 0 });
    }
    for (k, (&t, &v)) in tau_s.iter().zip(y).enumerate() {
        if !t.is_finite() || !v.is_finite() {
            return Err(GmdhError::NonFinite { index: k, tau_s: t });
        }
        if increasing && k > 0 && !(t > tau_s[k - 1]) {
            return Err(GmdhError::NotIncreasing { index: k, tau_s: t });
        }
    }
    Ok(())
}

struct Cand {
    /// (position among the row's inputs, the input).
    u: (usize, Term),
    v: (usize, Term),
    product: bool,
    coef: Vec<f64>,
    scores: Scores,
    mask: u8,
}

/// Select a model of y(τ) by GMDH. `is_test[k]` marks the held-out samples (criterion B); the
/// rest train (A). The data must be finite, τ increasing, the training part not constant.
pub fn fit(basis: &Basis, tau_s: &[f64], y: &[f64], is_test: &[bool], cfg: &GmdhConfig) -> Result<Model, GmdhError> {
    fit_data(basis, Data::new(basis, tau_s, &[], y, is_test, cfg, true)?, cfg)
}

/// [`fit`] on a series with arguments (`args[i][k]`: argument i at sample k, named in the basis
/// by [`BasisFn::Argument`]), whose τ need not increase (pseudo-outage windows one after another).
pub fn fit_with(
    basis: &Basis,
    tau_s: &[f64],
    args: &[Vec<f64>],
    y: &[f64],
    is_test: &[bool],
    cfg: &GmdhConfig,
) -> Result<Model, GmdhError> {
    fit_data(basis, Data::new(basis, tau_s, args, y, is_test, cfg, false)?, cfg)
}

fn fit_data<'a>(basis: &'a Basis, data: Data<'a>, cfg: &'a GmdhConfig) -> Result<Model, GmdhError> {
    let mut sel = Selection::new(basis, cfg, data);
    let mut stop = format!("max_rows ({}) reached", cfg.max_rows);
    for row in 1..=cfg.max_rows {
        if let Some(why) = sel.row(row)? {
            stop = why;
            break;
        }
    }
    let (scores, out_idx) = sel.best.expect("row 1 produced candidates");
    Ok(Model { basis: basis.clone(), nodes: prune(&sel.dag.nodes, out_idx), scores, rows: sel.rows, stop })
}

/// The series as selection sees it: checked, split into training (A) and held-out (B) samples.
struct Data<'a> {
    y: &'a [f64],
    is_test: Vec<bool>,
    /// Energy of y on B and on all samples (≥ the smallest positive f64).
    e_b: f64,
    e_all: f64,
    /// Each basis function's values at the samples.
    cols: Vec<Vec<f64>>,
}

impl<'a> Data<'a> {
    fn new(
        basis: &Basis,
        tau_s: &[f64],
        args: &[Vec<f64>],
        y: &'a [f64],
        is_test: &[bool],
        cfg: &GmdhConfig,
        increasing: bool,
    ) -> Result<Self, GmdhError> {
        cfg.validate()?;
        if basis.functions.is_empty() {
            return Err(GmdhError::EmptyBasis);
        }
        check_series(tau_s, y, 1, increasing)?;
        check_args(basis, args, y.len())?;
        let a: Vec<usize> = (0..y.len()).filter(|&k| !is_test.get(k).copied().unwrap_or(false)).collect();
        let b: Vec<usize> = (0..y.len()).filter(|&k| is_test.get(k).copied().unwrap_or(false)).collect();
        if a.len() < cfg.min_train || b.len() < cfg.min_test {
            return Err(GmdhError::TooShort { got: a.len(), test: b.len(), need: cfg.min_train, need_test: cfg.min_test });
        }
        let (lo, hi) = a.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &k| (l.min(y[k]), h.max(y[k])));
        if hi - lo <= 1e-12 * hi.abs().max(lo.abs()).max(f64::MIN_POSITIVE) {
            return Err(GmdhError::Constant { value: lo });
        }
        let energy = |idx: &[usize]| idx.iter().map(|&k| y[k] * y[k]).sum::<f64>().max(f64::MIN_POSITIVE);
        let (e_b, e_all) = (energy(&b), energy(&(0..y.len()).collect::<Vec<_>>()));
        let is_test = (0..y.len()).map(|k| is_test.get(k).copied().unwrap_or(false)).collect();
        let cols = columns(basis, tau_s, args);
        Ok(Data { y, is_test, e_b, e_all, cols })
    }
}

/// The basis functions as inputs, with their family bits (row 1's inputs).
fn basis_inputs(basis: &Basis) -> impl Iterator<Item = (Term, u8)> + '_ {
    (0..basis.functions.len()).map(|k| (Term::Basis(k), basis.functions[k].family().bit()))
}

/// The selection in progress: the nodes made so far and what the next row starts from.
struct Selection<'a> {
    basis: &'a Basis,
    cfg: &'a GmdhConfig,
    data: Data<'a>,
    dag: Dag,
    /// The next row's inputs with their family masks.
    inputs: Vec<(Term, u8)>,
    /// (row to re-inject at, reserves).
    pending: Vec<(usize, Vec<(Term, u8)>)>,
    /// The best node so far.
    best: Option<(Scores, usize)>,
    rows: Vec<RowStats>,
    /// Rows since the criterion last improved.
    stale: usize,
}

impl<'a> Selection<'a> {
    fn new(basis: &'a Basis, cfg: &'a GmdhConfig, data: Data<'a>) -> Self {
        let inputs = basis_inputs(basis).collect();
        Selection { basis, cfg, data, dag: Dag::default(), inputs, pending: Vec::new(), best: None, rows: Vec::new(), stale: 0 }
    }

    /// One row of selection: every pair of inputs gives candidates; the survivors and the reserves
    /// become nodes. Some(why) when selection stops at this row.
    fn row(&mut self, row: usize) -> Result<Option<String>, GmdhError> {
        let reinjected = reinject(&mut self.pending, &mut self.inputs, row);
        let vals = self.dag.values(&self.inputs, &self.data.cols);
        let (mut cands, dropped, total) = self.candidates(&vals);
        if cands.is_empty() {
            if row == 1 {
                return Err(GmdhError::RankDeficient { why: format!("{dropped} of {total} candidates dropped") });
            }
            return Ok(Some(format!("row {row}: no candidate could be fitted")));
        }
        cands.sort_by(|p, q| p.scores.value.total_cmp(&q.scores.value));
        let keep = survivors(self.cfg, cands.len());
        let differential = selection_differential(&cands, keep);
        let row_best = cands[0].scores;
        let reserves = reserves(&cands, keep, self.cfg);
        let n = self.data.y.len();
        let mut next: Vec<(Term, u8)> = Vec::with_capacity(keep);
        for c in &cands[..keep] {
            next.push((self.dag.push(c, row, &vals, n), c.mask));
        }
        let best_idx = match next[0].0 {
            Term::Node(k) => k,
            Term::Basis(_) => unreachable!("survivors are nodes"),
        };
        let mut reserved = Vec::new();
        for c in &reserves {
            reserved.push((self.dag.push(c, row, &vals, n), c.mask));
        }
        let n_reserved = reserved.len();
        if !reserved.is_empty() {
            self.pending.push((row + self.cfg.reinject_after_rows, reserved));
        }
        self.rows.push(RowStats {
            row,
            inputs: self.inputs.len(),
            candidates: total,
            dropped,
            survivors: keep,
            reserved: n_reserved,
            reinjected,
            best: row_best.value,
            best_regularity: row_best.regularity,
            differential,
        });
        if let Some(why) = self.stop_rule(row, row_best, best_idx, differential) {
            return Ok(Some(why));
        }
        if self.cfg.basis_every_row {
            next.extend(basis_inputs(self.basis));
        }
        self.inputs = next;
        Ok(None)
    }

    /// The candidates of every pair of inputs (`vals`: the inputs' values), with the number dropped
    /// and the number tried.
    fn candidates(&self, vals: &[Vec<f64>]) -> (Vec<Cand>, usize, usize) {
        let (cfg, inputs) = (self.cfg, &self.inputs);
        let mut cands: Vec<Cand> = Vec::new();
        let mut dropped = 0;
        let mut total = 0;
        for i in 0..inputs.len() {
            for j in (i + 1)..inputs.len() {
                let (ma, mb) = moments(&vals[i], &vals[j], self.data.y, &self.data.is_test);
                for product in [false, true] {
                    if product && !cfg.products {
                        continue;
                    }
                    total += 1;
                    let p = if product { 4 } else { 3 };
                    let Some((coef, scores)) = score(&ma, &mb, p, cfg, self.data.e_b, self.data.e_all) else {
                        dropped += 1;
                        continue;
                    };
                    cands.push(Cand { u: (i, inputs[i].0), v: (j, inputs[j].0), product, coef, scores, mask: inputs[i].1 | inputs[j].1 });
                }
            }
        }
        (cands, dropped, total)
    }

    /// Keeps the best node so far and applies the stop rule; Some(why) when selection stops.
    fn stop_rule(&mut self, row: usize, row_best: Scores, best_idx: usize, differential: f64) -> Option<String> {
        let cfg = self.cfg;
        let improved = match &self.best {
            None => true,
            Some((s, _)) => row_best.value < s.value * (1.0 - cfg.improvement_tol),
        };
        if improved || self.best.as_ref().is_some_and(|(s, _)| row_best.value < s.value) {
            self.best = Some((row_best, best_idx));
        }
        self.stale = if improved { 0 } else { self.stale + 1 };
        let stale = self.stale;
        // with reservation, the reserves of the last improving row get their chance first
        let patience = if cfg.reservation { cfg.reinject_after_rows } else { 0 };
        if stale > patience {
            return Some(format!("row {row}: the criterion improved by less than {} for {stale} row(s)", cfg.improvement_tol));
        }
        if row > 1 && differential < cfg.min_differential {
            return Some(format!("row {row}: selection differential {differential:.2e} < {}", cfg.min_differential));
        }
        None
    }
}

/// A candidate's coefficients (least squares on A, the first `p` of [1, u, v, uv]) and criteria;
/// None when it is dropped: below `min_observability`, rank-deficient, or a non-finite value.
fn score(ma: &Moments, mb: &Moments, p: usize, cfg: &GmdhConfig, e_b: f64, e_all: f64) -> Option<(Vec<f64>, Scores)> {
    let det = gram_det(ma, p);
    let coef = (det >= cfg.min_observability).then(|| solve_moments(ma, p)).flatten()?;
    let reg = sse(mb, &coef) / e_b;
    let nbs = match solve_moments(mb, p) {
        Some(cb) => quad(ma, mb, &coef.iter().zip(&cb).map(|(x, z)| x - z).collect::<Vec<_>>()) / e_all,
        // the held-out part cannot fix the coefficients alone: as bad as no model
        None => 1.0,
    };
    let base = match cfg.criterion {
        Criterion::Regularity => reg,
        Criterion::Unbiasedness => nbs,
        Criterion::Combined => reg + cfg.unbiasedness_weight * nbs,
    };
    // multiplicative: a tie-breaker in proportion to the error, never a floor under it
    let value = base * (1.0 + cfg.observability_weight * (1.0 - det));
    if !value.is_finite() {
        return None;
    }
    Some((coef, Scores { regularity: reg, unbiasedness: nbs, observability: det, value }))
}

/// The reserves due at `row` join the inputs (those not there already); returns how many did.
fn reinject(pending: &mut Vec<(usize, Vec<(Term, u8)>)>, inputs: &mut Vec<(Term, u8)>, row: usize) -> usize {
    let mut reinjected = 0;
    pending.retain(|(at, res)| {
        if *at == row {
            for r in res {
                if !inputs.iter().any(|i| i.0 == r.0) {
                    inputs.push(*r);
                    reinjected += 1;
                }
            }
            false
        } else {
            true
        }
    });
    reinjected
}

/// Survivors of `n` candidates: ceil(K·N) within the configured bounds (4.5.5).
fn survivors(cfg: &GmdhConfig, n: usize) -> usize {
    ((cfg.selection_intensity * n as f64).ceil() as usize).clamp(cfg.min_survivors, cfg.max_survivors).min(n)
}

/// D_Σ of (4.5.4), relative: the population's mean criterion minus the best `keep`'s mean (`cands` sorted).
fn selection_differential(cands: &[Cand], keep: usize) -> f64 {
    let n = cands.len();
    let mean_pop = cands.iter().map(|c| c.scores.value).sum::<f64>() / n as f64;
    let mean_sel = cands[..keep].iter().map(|c| c.scores.value).sum::<f64>() / keep as f64;
    if mean_pop > 0.0 {
        (mean_pop - mean_sel) / mean_pop
    } else {
        0.0
    }
}

/// Trend reservation: the best of the non-survivors whose families differ from every survivor's
/// (and from each other's), at most `reserve` of them.
fn reserves<'c>(cands: &'c [Cand], keep: usize, cfg: &GmdhConfig) -> Vec<&'c Cand> {
    let mut reserves = Vec::new();
    if cfg.reservation {
        let masks: Vec<u8> = cands[..keep].iter().map(|c| c.mask).collect();
        for c in cands[keep..].iter() {
            if reserves.len() >= cfg.reserve {
                break;
            }
            if !masks.contains(&c.mask) && !reserves.iter().any(|r: &&Cand| r.mask == c.mask) {
                reserves.push(c);
            }
        }
    }
    reserves
}

/// The nodes made so far, in order, with their values at the samples.
#[derive(Default)]
struct Dag {
    nodes: Vec<Node>,
    out: Vec<Vec<f64>>,
}

impl Dag {
    /// The values of `inputs` at the samples.
    fn values(&self, inputs: &[(Term, u8)], cols: &[Vec<f64>]) -> Vec<Vec<f64>> {
        inputs
            .iter()
            .map(|(t, _)| match *t {
                Term::Basis(i) => cols[i].clone(),
                Term::Node(i) => self.out[i].clone(),
            })
            .collect()
    }

    /// Candidate `c` of `row` as a node (`vals`: the row's input values at the `n` samples).
    fn push(&mut self, c: &Cand, row: usize, vals: &[Vec<f64>], n: usize) -> Term {
        self.nodes.push(Node { u: c.u.1, v: c.v.1, product: c.product, coef: c.coef.clone(), row });
        let (u, v) = (&vals[c.u.0], &vals[c.v.0]);
        self.out.push((0..n).map(|k| predict(&c.coef, c.product, u[k], v[k])).collect());
        Term::Node(self.nodes.len() - 1)
    }
}

/// Only the nodes node `out_idx` depends on, renumbered in order (it is the last).
fn prune(nodes: &[Node], out_idx: usize) -> Vec<Node> {
    let mut need = vec![false; nodes.len()];
    need[out_idx] = true;
    for k in (0..=out_idx).rev() {
        if need[k] {
            for t in [nodes[k].u, nodes[k].v] {
                if let Term::Node(i) = t {
                    need[i] = true;
                }
            }
        }
    }
    let mut map = vec![usize::MAX; nodes.len()];
    let mut kept = Vec::new();
    for k in 0..=out_idx {
        if need[k] {
            let re = |t: Term| match t {
                Term::Node(i) => Term::Node(map[i]),
                b => b,
            };
            let n = &nodes[k];
            kept.push(Node { u: re(n.u), v: re(n.v), ..n.clone() });
            map[k] = kept.len() - 1;
        }
    }
    kept
}

#[cfg(test)]
mod tests {
    use super::*;

    const W0: f64 = 1.240_9e-3; // √(9.81/6.371e6)

    fn basis(span: f64) -> Basis {
        Basis::ins_errors(span, W0, 7.292115e-5, 0.97)
    }

    fn series(f: impl Fn(f64) -> f64, n: usize, test_s: f64) -> (Vec<f64>, Vec<f64>, Vec<bool>) {
        let tau: Vec<f64> = (0..n).map(|k| k as f64 - (n - 1) as f64).collect();
        let y = tau.iter().map(|&t| f(t)).collect();
        let is_test = tau.iter().map(|&t| t > -test_s).collect();
        (tau, y, is_test)
    }

    /// A noise-free Schuler oscillation plus a line is inside the model class. With the basis
    /// offered at every row the held-out part is fitted to Δ²(B) < 1e-7, yet the forecast drifts
    /// off as it goes (measured 0.05 % of the amplitude at τ = 0, 1 % at 10 min): the selected
    /// structure is a near-exact combination with the Earth-rate pair — over an hour nearly a
    /// polynomial — not the generating one (4.9 % at 20 min). Classic MIA (each row sees only
    /// the row before; every row-1 node omits a term, so its ratios are biased) does about as
    /// well. Both bounded here at 10 % of the amplitude up to 20 minutes.
    #[test]
    fn recovers_and_extrapolates_a_model_in_its_class() {
        let f = |t: f64| 0.7 * (W0 * t).sin() - 0.2 * (W0 * t).cos() + 0.1 + 3e-5 * t;
        let (tau, y, is_test) = series(f, 3600, 600.0);
        let every = GmdhConfig { basis_every_row: true, ..Default::default() };
        let m = fit(&basis(3600.0), &tau, &y, &is_test, &every).unwrap();
        assert!(m.scores.regularity < 1e-7, "{:?}", m.scores);
        let m = m.refit(&tau, &y).unwrap();
        for t in [0.0, 300.0, 600.0, 1200.0] {
            eprintln!("every row, τ = {t}: error {:.2e}", m.eval(t) - f(t));
            assert!((m.eval(t) - f(t)).abs() < 0.1 * 0.73, "τ = {t}: {} vs {}", m.eval(t), f(t));
        }
        assert!(m.families().contains(&Family::Schuler), "{:?}", m.families());
        let mia = fit(&basis(3600.0), &tau, &y, &is_test, &GmdhConfig::default()).unwrap().refit(&tau, &y).unwrap();
        for t in [0.0, 600.0, 1200.0] {
            eprintln!("MIA, τ = {t}: error {:.2e}", mia.eval(t) - f(t));
            assert!((mia.eval(t) - f(t)).abs() < 0.1 * 0.73, "MIA τ = {t}: {} vs {}", mia.eval(t), f(t));
        }
        // the closed-form integral of the linear form agrees with the trapezoid
        let exact = m.integral(0.0, 1200.0).unwrap();
        let trap: f64 = (0..1200).map(|k| 0.5 * (m.eval(k as f64) + m.eval(k as f64 + 1.0))).sum();
        assert!((exact - trap).abs() < 1e-3 * trap.abs().max(1.0), "{exact} vs {trap}");
    }

    #[test]
    fn bad_series_are_clear_errors() {
        let cfg = GmdhConfig::default();
        let b = basis(3600.0);
        let (tau, y, is_test) = series(|t| (W0 * t).sin(), 50, 10.0);
        assert!(matches!(fit(&b, &tau, &y, &is_test, &cfg), Err(GmdhError::TooShort { .. })));
        let (tau, y, is_test) = series(|_| 0.25, 600, 100.0);
        assert_eq!(fit(&b, &tau, &y, &is_test, &cfg), Err(GmdhError::Constant { value: 0.25 }));
        let (tau, mut y, is_test) = series(|t| (W0 * t).sin(), 600, 100.0);
        y[17] = f64::NAN;
        assert!(matches!(fit(&b, &tau, &y, &is_test, &cfg), Err(GmdhError::NonFinite { index: 17, .. })));
        let (mut tau, y, is_test) = series(|t| (W0 * t).sin(), 600, 100.0);
        tau[30] = tau[29];
        assert!(matches!(fit(&b, &tau, &y, &is_test, &cfg), Err(GmdhError::NotIncreasing { index: 30, .. })));
        // a basis that is one function, twice: every pair collinear, nothing observable
        let one = Basis { functions: vec![BasisFn::Sin { omega_rps: W0, family: Family::Schuler }; 3] };
        let (tau, y, is_test) = series(|t| (W0 * t).sin() + 1e-3 * t, 600, 100.0);
        assert!(matches!(fit(&one, &tau, &y, &is_test, &cfg), Err(GmdhError::RankDeficient { .. })));
        assert_eq!(fit(&Basis { functions: vec![] }, &tau, &y, &is_test, &cfg), Err(GmdhError::EmptyBasis));
        let bad = GmdhConfig { selection_intensity: 0.0, ..cfg };
        assert!(matches!(fit(&b, &tau, &y, &is_test, &bad), Err(GmdhError::Config { key: "selection_intensity", .. })));
    }

    /// Selection intensity K (4.5.5) sets the survivors, within the bounds; the selection
    /// differential is reported per row; more rows never make the best criterion worse.
    #[test]
    fn selection_intensity_and_the_stop_rule_bound_the_rows() {
        let f = |t: f64| 0.5 * (W0 * t + 0.4).sin() + 2e-8 * t * t;
        let (tau, y, is_test) = series(f, 2400, 400.0);
        for k in [0.05, 0.3, 1.0] {
            let cfg = GmdhConfig { selection_intensity: k, max_survivors: 20, ..Default::default() };
            let m = fit(&basis(2400.0), &tau, &y, &is_test, &cfg).unwrap();
            for r in &m.rows {
                let want = ((k * (r.candidates - r.dropped) as f64).ceil() as usize).clamp(4, 20).min(r.candidates - r.dropped);
                assert_eq!(r.survivors, want, "K = {k}, {r:?}");
                assert!(r.differential.is_finite() && r.differential >= 0.0, "{r:?}");
            }
            let best = m.rows.iter().map(|r| r.best).fold(f64::INFINITY, f64::min);
            assert!((m.scores.value - best).abs() <= 1e-12 * best.max(1e-300), "{} vs {best}", m.scores.value);
            assert!(!m.stop.is_empty());
        }
    }

    /// Trend reservation keeps trends of other families and re-injects them: rows with
    /// reservation report reserves and re-injections, without none.
    #[test]
    fn reservation_reserves_and_reinjects() {
        let f = |t: f64| 0.5 * (W0 * t).sin() + 0.3 * (t / 3600.0).powi(2) + 0.05 * (7.292115e-5 * t).cos();
        let (tau, y, is_test) = series(f, 3600, 600.0);
        let on = fit(&basis(3600.0), &tau, &y, &is_test, &GmdhConfig::default()).unwrap();
        let off = fit(&basis(3600.0), &tau, &y, &is_test, &GmdhConfig { reservation: false, ..Default::default() }).unwrap();
        assert!(on.rows.iter().any(|r| r.reserved > 0), "{:?}", on.rows);
        if on.rows.len() > 2 {
            assert!(on.rows.iter().any(|r| r.reinjected > 0), "{:?}", on.rows);
        }
        assert!(off.rows.iter().all(|r| r.reserved == 0 && r.reinjected == 0), "{:?}", off.rows);
    }

    /// Issue 21: an argument given with the data (not a function of τ) that the series is a
    /// linear function of is selected over every function of τ and recovered; windows one after
    /// another (τ restarting) are accepted by `fit_with`; a missing argument is a clear error.
    #[test]
    fn an_argument_the_series_follows_is_selected_over_functions_of_time() {
        let n = 1200;
        // two windows of 600 samples, τ restarting: the argument a slow chirp unrelated to τ's basis
        let tau: Vec<f64> = (0..n).map(|k| (k % 600) as f64 + 1.0).collect();
        let arg: Vec<f64> = (0..n).map(|k| ((k as f64 / 37.0).powf(1.3)).sin()).collect();
        let y: Vec<f64> = arg.iter().map(|a| 0.3 * a + 0.01).collect();
        let is_test: Vec<bool> = (0..n).map(|k| k >= 600).collect();
        let mut b = basis(600.0);
        b.functions.push(BasisFn::Argument { index: 0, family: Family::SpecificForce });
        let m = fit_with(&b, &tau, std::slice::from_ref(&arg), &y, &is_test, &GmdhConfig::default()).unwrap();
        assert!(m.scores.regularity < 1e-9, "{:?}", m.scores);
        assert!(m.families().contains(&Family::SpecificForce), "{:?}", m.families());
        let m = m.refit_with(&tau, std::slice::from_ref(&arg), &y).unwrap();
        assert!((m.eval_with(5.0, &[0.7]) - (0.3 * 0.7 + 0.01)).abs() < 1e-9);
        assert!(m.eval(5.0).is_nan(), "without its argument the model has no value");
        assert!(m.integral(0.0, 1.0).is_none(), "an argument has no closed-form integral");
        assert!(matches!(fit_with(&b, &tau, &[], &y, &is_test, &GmdhConfig::default()), Err(GmdhError::MissingArgument { index: 0, .. })));
        // `fit` (functions of τ) still wants τ increasing
        assert!(matches!(fit(&basis(600.0), &tau, &y, &is_test, &GmdhConfig::default()), Err(GmdhError::NotIncreasing { .. })));
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig { cases: 48, ..Default::default() })]
        /// Any series: a model or a clear error, never a panic; a model's values are finite on
        /// its data.
        #[test]
        fn fit_never_panics(ys in proptest::collection::vec(proptest::prelude::any::<f64>(), 0..150), split in 0usize..150) {
            let n = ys.len();
            let tau: Vec<f64> = (0..n).map(|k| k as f64 * 10.0).collect();
            let is_test: Vec<bool> = (0..n).map(|k| k >= split).collect();
            let cfg = GmdhConfig { min_train: 8, min_test: 4, ..Default::default() };
            if let Ok(m) = fit(&basis(1500.0), &tau, &ys, &is_test, &cfg) {
                for &t in &tau {
                    proptest::prop_assert!(m.eval(t).is_finite() || ys.iter().any(|y| y.abs() > 1e150));
                }
            }
        }
    }
}
