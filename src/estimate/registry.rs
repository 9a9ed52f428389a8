//! The one estimator registry: every estimator the project offers, with one set of defaults,
//! built for any model and measurement dimension. The node, `navc replay`, `navc evaluate` and
//! the benchmarks all build through [`build`].
//!
//! | kind | what | parameters (key) |
//! |---|---|---|
//! | `kalman` | (3.1.27): configured Q × `q_scale`, the measurement's R | [`KalmanParams`] |
//! | `adaptive` | the seed's adaptive filter (3.1.30) with (3.1.32) or (3.1.31); by default the configured Q plus the innovations' excess | [`AdaptiveParams`] |
//! | `jazwinski` | (3.1.38)–(3.1.41): q̂ × the configured Q shape from the innovation window; by default thresholded against the configured scale | [`JazwinskiParams`] |
//! | `bank` | moving-bank multiple-model filter that learns Q (and R if asked) | [`BankParams`] |

use super::{
    BankConfig, CovarianceMemory, Estimate, EstimateError, Estimator, FixedNoise, GainRule, Gaussian, Injection, Jazwinski,
    MonographAdaptive, MovingBank, OverloadFeed, OverloadWindowConfig, ScaleConfig, WindowSource,
};
use crate::config::ConfigError;
use crate::model::{Discretisation, ErrorModel};
use nalgebra::SMatrix;
use serde::{Deserialize, Serialize};

/// Which estimator runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EstimatorKind {
    Kalman,
    /// The seed's adaptive filter (`seed_adaptive` is accepted as an older name).
    #[serde(alias = "seed_adaptive")]
    Adaptive,
    Jazwinski,
    Bank,
}

impl EstimatorKind {
    pub fn name(self) -> &'static str {
        match self {
            EstimatorKind::Kalman => "kalman",
            EstimatorKind::Adaptive => "adaptive",
            EstimatorKind::Jazwinski => "jazwinski",
            EstimatorKind::Bank => "bank",
        }
    }
}

/// `kalman`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct KalmanParams {
    /// Multiplies the configured Q. Default 1.
    pub q_scale: f64,
}

impl Default for KalmanParams {
    fn default() -> Self {
        KalmanParams { q_scale: 1.0 }
    }
}

/// `adaptive`: (3.1.30) `P⁻ = ΦPΦᵀ + K_prev Ĉ K_prevᵀ` with Ĉ from the innovations.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AdaptiveParams {
    /// `growing` (the seed's 1/k mean, forgets nothing) or `sliding` (the last `window`).
    /// Default sliding: a flight's noise changes (manoeuvres), a mean over all of it does not follow.
    pub memory: CovarianceMemory,
    /// `known_r` (3.1.32: the measurement's R), `literal` (3.1.31 as printed), `per_component`
    /// (DIGEST T24). Default known_r: the aids state their R, and the literal switch latches
    /// onto the measurement (DIGEST §6.2 e).
    pub gain_rule: GainRule,
    /// What (3.1.30) injects: `excess` (the configured Q plus the innovations' excess over the
    /// prior, that Q and R; needs `gain_rule: known_r`) or `whole` (`K Ĉ Kᵀ` as printed; P then
    /// keeps its prior). Default (null): `excess` with `known_r`, `whole` otherwise.
    pub injection: Option<Injection>,
    /// Sliding window, samples (≥ 1). Default 50.
    pub window: usize,
    /// Overload-driven window instead of the fixed one. Default none.
    pub overload_window: Option<OverloadWindowConfig>,
}

impl AdaptiveParams {
    /// The injection in force (the default follows the gain rule).
    pub fn injection(&self) -> Injection {
        self.injection.unwrap_or(if self.gain_rule == GainRule::KnownR { Injection::Excess } else { Injection::Whole })
    }
}

impl Default for AdaptiveParams {
    fn default() -> Self {
        AdaptiveParams {
            memory: CovarianceMemory::Sliding,
            gain_rule: GainRule::KnownR,
            injection: None,
            window: 50,
            overload_window: None,
        }
    }
}

/// `jazwinski`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct JazwinskiParams {
    /// Innovation window, samples; 1 = the single-step (3.1.40). Default 50.
    pub window: usize,
    /// Overload-driven window instead of the fixed one. Default none.
    pub overload_window: Option<OverloadWindowConfig>,
    /// How the window's samples make q̂, and its prior ([`ScaleConfig`]; defaults there).
    pub scale: ScaleConfig,
}

impl Default for JazwinskiParams {
    fn default() -> Self {
        JazwinskiParams { window: 50, overload_window: None, scale: ScaleConfig::default() }
    }
}

/// `bank`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct BankParams {
    /// Grid and learning settings ([`BankConfig`]; defaults there).
    pub bank: BankConfig,
    /// Likelihood memory in steps (forgetting 1 − 1/N); none = infinite. Default none.
    pub window: Option<usize>,
    /// Overload-driven memory instead. Default none.
    pub overload_window: Option<OverloadWindowConfig>,
}

/// A chosen estimator with its parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub enum EstimatorSpec {
    Kalman(KalmanParams),
    Adaptive(AdaptiveParams),
    Jazwinski(JazwinskiParams),
    Bank(BankParams),
}

impl EstimatorSpec {
    pub fn kind(&self) -> EstimatorKind {
        match self {
            EstimatorSpec::Kalman(_) => EstimatorKind::Kalman,
            EstimatorSpec::Adaptive(_) => EstimatorKind::Adaptive,
            EstimatorSpec::Jazwinski(_) => EstimatorKind::Jazwinski,
            EstimatorSpec::Bank(_) => EstimatorKind::Bank,
        }
    }

    /// Settings checked; `prefix` is the key path of the parameters (`filter.jazwinski`).
    pub fn validate(&self, prefix: &str) -> Result<(), ConfigError> {
        let key = |k: &str| format!("{prefix}.{k}");
        let ow = |o: &Option<OverloadWindowConfig>| -> Result<(), ConfigError> {
            match o {
                Some(o) => o.validate().map_err(|e| ConfigError::new(key("overload_window"), e.to_string())),
                None => Ok(()),
            }
        };
        match self {
            EstimatorSpec::Kalman(k) => {
                if !(k.q_scale.is_finite() && k.q_scale >= 0.0) {
                    return Err(ConfigError::new(key("q_scale"), "must be finite and ≥ 0"));
                }
            }
            EstimatorSpec::Adaptive(a) => {
                if a.window == 0 {
                    return Err(ConfigError::new(key("window"), "must be ≥ 1"));
                }
                if a.injection == Some(Injection::Excess) && a.gain_rule != GainRule::KnownR {
                    return Err(ConfigError::new(key("injection"), "`excess` compares with R, so it needs `gain_rule: known_r`"));
                }
                ow(&a.overload_window)?;
            }
            EstimatorSpec::Jazwinski(j) => {
                if j.window == 0 {
                    return Err(ConfigError::new(key("window"), "must be ≥ 1"));
                }
                ow(&j.overload_window)?;
                j.scale.validate(&key("scale"))?;
            }
            EstimatorSpec::Bank(b) => {
                b.bank.validate().map_err(|e| ConfigError::new(key("bank"), e.to_string()))?;
                if b.window == Some(0) {
                    return Err(ConfigError::new(key("window"), "must be ≥ 1"));
                }
                ow(&b.overload_window)?;
            }
        }
        Ok(())
    }
}

/// What an estimator is built for, besides its spec.
pub struct BuildContext<'a, Mdl, const N: usize, const W: usize, const M: usize> {
    /// Name in reports (`kalman`, or an evaluation's label).
    pub name: String,
    pub model: &'a Mdl,
    pub disc: Discretisation,
    pub prior: Gaussian<N>,
    /// The configured process noise Q (the shape for `jazwinski`, the grid centre for `bank`).
    pub q: SMatrix<f64, W, W>,
    /// A typical H of this measurement (the bank sizes its R grid from it).
    pub h: SMatrix<f64, M, N>,
    /// Typical step, s (the bank's R grid).
    pub dt_hint_s: f64,
    /// Chi-square gate on the NIS (`None`: no gate).
    pub gate_nis: Option<f64>,
    /// Known changes of Q `(from, until, factor)` (the evaluation's oracle); `kalman` only.
    pub q_schedule: Vec<(f64, f64, f64)>,
    /// `Some(r)`: the estimator takes over from a running one (a switch while running) whose
    /// source showed innovations of variance `r` (NaN: none yet); the `bank` then centres its
    /// grid on `q` and `r` ([`MovingBank::handed_over`]). `None`: a fresh start.
    pub handover_r: Option<f64>,
}

fn window_source(window: usize, overload: Option<&OverloadWindowConfig>) -> Result<WindowSource, EstimateError> {
    Ok(match overload {
        Some(cfg) => WindowSource::Overload(OverloadFeed::new(*cfg)?),
        None => WindowSource::Fixed(window.max(1)),
    })
}

/// Build the estimator `spec` names.
pub fn build<Mdl, const N: usize, const W: usize, const M: usize>(
    spec: &EstimatorSpec,
    cx: BuildContext<'_, Mdl, N, W, M>,
) -> Result<Box<dyn Estimate<N, M>>, EstimateError>
where
    Mdl: ErrorModel<N, W> + Clone + 'static,
{
    let model = cx.model.clone();
    Ok(match spec {
        EstimatorSpec::Kalman(k) => {
            let mut adapter = FixedNoise::<W, M>::new(cx.q * k.q_scale, None)?;
            if !cx.q_schedule.is_empty() {
                adapter = adapter.with_schedule(cx.q_schedule)?;
            }
            Box::new(Estimator::new(cx.name, model, cx.disc, adapter, WindowSource::Fixed(1), cx.prior)?.with_gate(cx.gate_nis))
        }
        EstimatorSpec::Adaptive(a) => {
            let src = window_source(a.window, a.overload_window.as_ref())?;
            let adapter = MonographAdaptive::<N, W, M>::new(a.memory, a.gain_rule, src.max_window());
            let adapter = match a.injection() {
                Injection::Whole => adapter,
                Injection::Excess => adapter.with_excess_over(cx.q),
            };
            Box::new(Estimator::new(cx.name, model, cx.disc, adapter, src, cx.prior)?.with_gate(cx.gate_nis))
        }
        EstimatorSpec::Jazwinski(j) => {
            let src = window_source(j.window, j.overload_window.as_ref())?;
            let adapter = Jazwinski::<W>::new(cx.q, src.max_window(), j.scale);
            Box::new(Estimator::new(cx.name, model, cx.disc, adapter, src, cx.prior)?.with_gate(cx.gate_nis))
        }
        EstimatorSpec::Bank(b) => {
            let src = match (b.window, &b.overload_window) {
                (None, None) => None,
                (w, o) => Some(window_source(w.unwrap_or(1), o.as_ref())?),
            };
            let bank = MovingBank::<Mdl, N, W, M>::new(cx.name, model, cx.disc, b.bank, src, cx.prior, &cx.h, cx.dt_hint_s)?;
            let bank = match cx.handover_r {
                Some(r) => bank.handed_over(&cx.q, r),
                None => bank,
            };
            Box::new(bank.with_gate(cx.gate_nis))
        }
    })
}
